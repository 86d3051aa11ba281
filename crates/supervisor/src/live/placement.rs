//! Where the pipeline's processes run: the control loop's processes
//! (simulator, learner, planner) together on one CPU, everything else (the
//! archive, the supervisor itself) on the others.
//!
//! Why one CPU for the loop: its three processes never compute at the same
//! time (each waits for the one before it), so sharing a CPU costs nothing,
//! while handing a message to a process on another, idle CPU means waking
//! that CPU, which on a virtual machine costs tens to hundreds of
//! microseconds per hop. On one CPU a hop is a context switch. The archive's
//! commits and the supervisor's watching then never take the loop's CPU: real
//! time control does not wait for analysis.

use std::str::FromStr;

use ipc_ports::cpu::allowed_cpus;

/// Where the processes of a run go.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Placement {
    /// Wherever the OS puts them.
    Free,
    /// The control loop on `control`, the rest on `analysis`.
    Split {
        /// CPUs of the simulator, learner and planner.
        control: Vec<usize>,
        /// CPUs of the archive and the supervisor.
        analysis: Vec<usize>,
    },
}

/// How the user chooses the placement (`colearn run --cpus`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlacementChoice {
    /// The last CPU this process may use for the control loop, the others
    /// for the rest; [`Placement::Free`] with fewer than two CPUs.
    Auto,
    /// No pinning.
    Free,
}

impl FromStr for PlacementChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "auto" => Ok(Self::Auto),
            "none" => Ok(Self::Free),
            other => Err(format!("expected auto or none, not {other:?}")),
        }
    }
}

impl PlacementChoice {
    /// The placement on this machine.
    pub fn resolve(self) -> Placement {
        match (self, allowed_cpus().as_slice()) {
            (Self::Auto, [rest @ .., last]) if !rest.is_empty() => Placement::Split {
                control: vec![*last],
                analysis: rest.to_vec(),
            },
            _ => Placement::Free,
        }
    }
}

impl Placement {
    /// CPUs of the control loop's processes (empty: free).
    pub fn control(&self) -> &[usize] {
        match self {
            Self::Free => &[],
            Self::Split { control, .. } => control,
        }
    }

    /// CPUs of the other processes (empty: free).
    pub fn analysis(&self) -> &[usize] {
        match self {
            Self::Free => &[],
            Self::Split { analysis, .. } => analysis,
        }
    }
}

impl std::fmt::Display for Placement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Free => write!(f, "processes placed by the OS"),
            Self::Split { control, analysis } => write!(
                f,
                "control loop on CPU {control:?}, archive and supervisor on CPU {analysis:?}"
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_keeps_the_control_loop_apart_when_it_can() {
        let cpus = allowed_cpus();
        match PlacementChoice::Auto.resolve() {
            Placement::Free => assert!(cpus.len() < 2),
            Placement::Split { control, analysis } => {
                assert_eq!(control.len(), 1);
                assert!(!analysis.contains(&control[0]));
                assert_eq!(control.len() + analysis.len(), cpus.len());
            }
        }
        assert_eq!(PlacementChoice::Free.resolve(), Placement::Free);
        assert!("sometimes".parse::<PlacementChoice>().is_err());
    }
}
