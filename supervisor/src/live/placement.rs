//! Where the pipeline's processes run, and whether they poll.
//!
//! The control loop is sequential: the simulator executes a gait, the
//! learner learns from it, the planner chooses the next, the simulator
//! executes it. Handing a message to a sleeping process on another, idle CPU
//! of a virtual machine means waking that CPU, which costs far more than the
//! hop itself. Two placements avoid it:
//!
//! - [`Placement::Shared`] (`--cpus one`, the default): all three on one
//!   CPU, woken by events; every hop is a context switch, and a sender
//!   hands the CPU straight to the receiver.
//! - [`Placement::Split`] (`--cpus poll`, two CPUs or more): the simulator
//!   and the planner on one CPU, the learner on another, each polling for
//!   what it is due: the simulator for the command after its interaction,
//!   the learner and the planner from shortly before their message is
//!   predicted to arrive (one gait execution after their own last send).
//!   Every hop then crosses to a process that is already polling; the two
//!   sharing a CPU yield it to each other at every poll. Its median is
//!   lower than `one`'s, but on a shared virtual machine its tail can be
//!   worse (a gait execution that runs long, or CPU time taken by the
//!   host, ends a poll in the usual wake-up), and polling costs CPU time and
//!   slows the physics; see the README's figures and
//!   `docs/measurements.md`.
//!
//! Either way the archive, the supervisor and the simulator's upload thread
//! keep off the learner's CPU (on two CPUs they share the simulator's, whose
//! physics they barely slow; with three or more they have their own): the
//! learner, which later issues make the heaviest computation, never waits
//! for analysis.

use std::str::FromStr;

use ipc_ports::cpu::allowed_cpus;

/// Where the processes of a run go.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Placement {
    /// Wherever the OS puts them; nobody polls.
    Free,
    /// The simulator, learner and planner on `control`, the rest on
    /// `analysis`; nobody polls.
    Shared {
        /// CPUs of the simulator, learner and planner.
        control: Vec<usize>,
        /// CPUs of the archive, the supervisor and the upload thread.
        analysis: Vec<usize>,
    },
    /// The simulator and the planner on `robot`, the learner on `learning`,
    /// the rest on `analysis`; all three poll.
    Split {
        /// CPUs of the simulator and the planner.
        robot: Vec<usize>,
        /// CPUs of the learner.
        learning: Vec<usize>,
        /// CPUs of the archive, the supervisor and the upload thread.
        analysis: Vec<usize>,
    },
}

/// How the user chooses the placement (`colearn run --cpus`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlacementChoice {
    /// [`Placement::Shared`] with two CPUs or more, else [`Placement::Free`].
    One,
    /// [`Placement::Split`] with two CPUs or more, else [`Placement::Free`].
    Poll,
    /// [`Placement::Free`].
    Free,
}

impl FromStr for PlacementChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "one" => Ok(Self::One),
            "poll" => Ok(Self::Poll),
            "none" => Ok(Self::Free),
            other => Err(format!("expected one, poll or none, not {other:?}")),
        }
    }
}

impl PlacementChoice {
    /// The placement on this machine.
    pub fn resolve(self) -> Placement {
        Self::place(self, &allowed_cpus())
    }

    fn place(self, cpus: &[usize]) -> Placement {
        match (self, cpus) {
            (Self::Free, _) | (_, [] | [_]) => Placement::Free,
            (Self::One, [rest @ .., last]) => Placement::Shared {
                control: vec![*last],
                analysis: rest.to_vec(),
            },
            (Self::Poll, [first, second]) => Placement::Split {
                robot: vec![*first],
                learning: vec![*second],
                analysis: vec![*first],
            },
            (Self::Poll, [rest @ .., learning, robot]) => Placement::Split {
                robot: vec![*robot],
                learning: vec![*learning],
                analysis: rest.to_vec(),
            },
        }
    }
}

impl Placement {
    /// CPUs of the simulator (empty: anywhere).
    pub fn simulator(&self) -> &[usize] {
        match self {
            Self::Free => &[],
            Self::Shared { control, .. } => control,
            Self::Split { robot, .. } => robot,
        }
    }

    /// CPUs of the planner (empty: anywhere).
    pub fn planner(&self) -> &[usize] {
        self.simulator()
    }

    /// CPUs of the learner (empty: anywhere).
    pub fn learner(&self) -> &[usize] {
        match self {
            Self::Free => &[],
            Self::Shared { control, .. } => control,
            Self::Split { learning, .. } => learning,
        }
    }

    /// CPUs of the archive, the supervisor and the upload thread (empty:
    /// anywhere).
    pub fn analysis(&self) -> &[usize] {
        match self {
            Self::Free => &[],
            Self::Shared { analysis, .. } | Self::Split { analysis, .. } => analysis,
        }
    }

    /// Whether the simulator, learner and planner poll for what is due.
    pub fn polls(&self) -> bool {
        matches!(self, Self::Split { .. })
    }
}

impl std::fmt::Display for Placement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Free => write!(f, "processes placed by the OS, woken by events"),
            Self::Shared { control, analysis } => write!(
                f,
                "simulator, learner and planner on CPU {control:?}, woken by events; archive and supervisor on CPU {analysis:?}"
            ),
            Self::Split {
                robot,
                learning,
                analysis,
            } => write!(
                f,
                "simulator and planner on CPU {robot:?}, learner on CPU {learning:?}, polling for what is due; archive and supervisor on CPU {analysis:?}"
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placements_keep_the_learner_apart_from_the_rest() {
        assert_eq!(PlacementChoice::Poll.place(&[0]), Placement::Free);
        assert_eq!(PlacementChoice::One.place(&[]), Placement::Free);
        assert_eq!(
            PlacementChoice::Poll.place(&[0, 1]),
            Placement::Split {
                robot: vec![0],
                learning: vec![1],
                analysis: vec![0],
            }
        );
        let four = PlacementChoice::Poll.place(&[0, 1, 2, 3]);
        assert_eq!(four.simulator(), &[3]);
        assert_eq!(four.planner(), &[3]);
        assert_eq!(four.learner(), &[2]);
        assert_eq!(four.analysis(), &[0, 1]);
        assert!(four.polls());
        let one = PlacementChoice::One.place(&[0, 1]);
        assert_eq!(one.simulator(), &[1]);
        assert_eq!(one.learner(), &[1]);
        assert_eq!(one.analysis(), &[0]);
        assert!(!one.polls());
        assert_eq!(PlacementChoice::Free.place(&[0, 1]), Placement::Free);
        assert!("sometimes".parse::<PlacementChoice>().is_err());
    }
}
