//! `planner-proc`'s command line, typed: the supervisor builds a
//! [`PlannerArgs`] and spawns the process with [`PlannerArgs::to_args`].

use std::path::PathBuf;

use ipc_ports::argv::Argv;

use crate::PlannerConfig;

/// Which planner chooses the gaits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum PlannerKind {
    /// This project's: each gait's path tested as the arc of its predicted
    /// turn, a collision seen from the pose remembered (`src/arc.rs`).
    #[default]
    Colearn,
    /// The paper's: chords, no memory (the ablation of the departures).
    Paper,
    /// This project's with the collision term in expectation over the
    /// model's predicted variances (`src/risk.rs`); refuses a learner
    /// without them.
    Risk,
}

impl PlannerKind {
    /// The planner's configuration.
    pub fn config(self) -> PlannerConfig {
        match self {
            Self::Colearn => PlannerConfig::default(),
            Self::Paper => PlannerConfig::paper(),
            Self::Risk => PlannerConfig::risk(),
        }
    }

    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Colearn => "colearn",
            Self::Paper => "paper",
            Self::Risk => "risk",
        }
    }
}

/// Chooses the next gait from the latest prediction table and robot state,
/// and commands it (spawned by `colearn run`).
#[derive(clap::Parser, Clone, Debug, PartialEq, Eq)]
#[command(name = "planner-proc", version)]
pub struct PlannerArgs {
    /// Gaits in the repertoire (tables of any other length are refused).
    #[arg(long)]
    pub gaits: usize,
    /// Robot id.
    #[arg(long, default_value_t = 1)]
    pub robot: u32,
    /// Service namespace (one per run).
    #[arg(long, default_value = ipc_types::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// A directory to write per-step timestamps to when stopped, for
    /// latency (as ROLE-PID.csv: a restarted or swapped process has its own).
    #[arg(long)]
    pub timings: Option<PathBuf>,
    /// Poll for the next prediction table from shortly before it is due
    /// instead of sleeping until woken (`colearn run --cpus poll` decides).
    #[arg(long)]
    pub poll: bool,
    /// The planner.
    #[arg(long, value_enum, default_value = "colearn")]
    pub planner: PlannerKind,
}

impl PlannerArgs {
    /// The command line that parses back to `self`.
    pub fn to_args(&self) -> Vec<String> {
        Argv::new()
            .value("--gaits", self.gaits)
            .value("--robot", self.robot)
            .value("--namespace", &self.namespace)
            .option_path("--timings", self.timings.as_deref())
            .switch("--poll", self.poll)
            .value("--planner", self.planner.name())
            .into_vec()
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[test]
    fn the_command_line_parses_back_to_the_arguments() {
        let mut args = PlannerArgs {
            gaits: 753,
            robot: 2,
            namespace: "ns".into(),
            timings: None,
            poll: false,
            planner: PlannerKind::Colearn,
        };
        for _ in 0..2 {
            let argv = std::iter::once("planner-proc".to_owned()).chain(args.to_args());
            assert_eq!(PlannerArgs::parse_from(argv), args);
            args.timings = Some("out/timings".into());
            args.poll = true;
            args.planner = PlannerKind::Risk;
        }
    }
}
