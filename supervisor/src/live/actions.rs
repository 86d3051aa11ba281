//! What a run can be told to do to its processes: kill one (fault
//! injection, optionally keeping it down for a while) or swap one for a fresh
//! process, once the robot has sent so many states.

use std::str::FromStr;
use std::time::Duration;

use ipc_types::ProcessRole;

/// A process role the supervisor restarts, kills or swaps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Role {
    /// `sim-proc serve`: the robot (restarted on its journal, never swapped).
    Simulator,
    /// `learner-proc`.
    Learner,
    /// `planner-proc`.
    Planner,
    /// `archive-proc serve`.
    Archive,
}

impl Role {
    /// The role's name in logs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Role::Simulator => "simulator",
            Role::Learner => "learner",
            Role::Planner => "planner",
            Role::Archive => "archive",
        }
    }

    /// The role as the wire knows it.
    pub fn process_role(self) -> ProcessRole {
        match self {
            Role::Simulator => ProcessRole::Simulator,
            Role::Learner => ProcessRole::Learner,
            Role::Planner => ProcessRole::Planner,
            Role::Archive => ProcessRole::Archive,
        }
    }

    /// The role of a wire value, if the supervisor manages it.
    pub fn from_process_role(role: ProcessRole) -> Option<Self> {
        match role {
            ProcessRole::Simulator => Some(Role::Simulator),
            ProcessRole::Learner => Some(Role::Learner),
            ProcessRole::Planner => Some(Role::Planner),
            ProcessRole::Archive => Some(Role::Archive),
            ProcessRole::Supervisor => None,
        }
    }

    /// Whether a running process of this role can be replaced by a fresh one
    /// without missing a step: the learner and the planner rebuild their
    /// state from the services' history and report it in their heartbeat.
    /// The archive is stateless between requests and needs no swap (a kill
    /// and restart loses nothing); the simulator holds the robot: killed, it
    /// is restarted and resumes from its journal, but two cannot run at once.
    pub fn swappable(self) -> bool {
        matches!(self, Role::Learner | Role::Planner)
    }
}

impl FromStr for Role {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "sim" | "simulator" => Ok(Role::Simulator),
            "learner" => Ok(Role::Learner),
            "planner" => Ok(Role::Planner),
            "archive" => Ok(Role::Archive),
            other => Err(format!(
                "role must be sim, learner, planner or archive, not {other:?}"
            )),
        }
    }
}

fn role_and_count(s: &str, example: &str) -> Result<(Role, usize, Option<String>), String> {
    let (role, rest) = s
        .split_once('@')
        .ok_or_else(|| format!("expected {example}, got {s:?}"))?;
    let role = role.parse()?;
    let (count, extra) = match rest.split_once('+') {
        Some((count, extra)) => (count, Some(extra.to_owned())),
        None => (rest, None),
    };
    let count = count
        .parse()
        .map_err(|_| format!("{count:?} is not a number of states"))?;
    Ok((role, count, extra))
}

/// Kill a process with SIGKILL once the run has seen `after_states` robot
/// states (one per step, across episodes), and start it again after
/// `down_for`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kill {
    /// Which process.
    pub role: Role,
    /// After how many robot states.
    pub after_states: usize,
    /// How long it stays down before the supervisor restarts it.
    pub down_for: Duration,
}

impl FromStr for Kill {
    type Err = String;

    /// `learner@12`, `planner@5`, `sim@9`, or `archive@30+2.5` (down for 2.5 s).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (role, after_states, extra) = role_and_count(s, "ROLE@STATES[+SECONDS]")?;
        let down_for = match extra {
            None => Duration::ZERO,
            Some(secs) => secs
                .parse::<f64>()
                .ok()
                .and_then(|s| Duration::try_from_secs_f64(s).ok())
                .ok_or_else(|| format!("{secs:?} is not a number of seconds"))?,
        };
        Ok(Self {
            role,
            after_states,
            down_for,
        })
    }
}

/// Swap a process for a fresh one once the run has seen `after_states`
/// robot states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Swap {
    /// Which process: the learner or the planner.
    pub role: Role,
    /// After how many robot states.
    pub after_states: usize,
}

impl FromStr for Swap {
    type Err = String;

    /// `learner@12` or `planner@5`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (role, after_states, extra) = role_and_count(s, "ROLE@STATES")?;
        if extra.is_some() {
            return Err(format!("a swap takes no duration: {s:?}"));
        }
        if !role.swappable() {
            return Err(format!(
                "only the learner and the planner can be swapped, not the {}",
                role.name()
            ));
        }
        Ok(Self { role, after_states })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kills_and_swaps_parse_and_bad_ones_say_why() {
        assert_eq!(
            "archive@30+2.5".parse::<Kill>(),
            Ok(Kill {
                role: Role::Archive,
                after_states: 30,
                down_for: Duration::from_millis(2500),
            })
        );
        assert_eq!(
            "learner@4".parse::<Kill>().map(|k| k.down_for),
            Ok(Duration::ZERO)
        );
        assert_eq!(
            "planner@7".parse::<Swap>(),
            Ok(Swap {
                role: Role::Planner,
                after_states: 7
            })
        );
        for bad in [
            "learner",
            "robot@3",
            "learner@x",
            "learner@3+-1",
            "learner@3+nan",
        ] {
            assert!(bad.parse::<Kill>().is_err(), "{bad}");
        }
        assert!("archive@3".parse::<Swap>().unwrap_err().contains("only"));
        assert!("learner@3+1".parse::<Swap>().is_err());
    }
}
