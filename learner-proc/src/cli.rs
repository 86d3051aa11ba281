//! `learner-proc`'s command line, typed: the supervisor builds a
//! [`LearnerArgs`] and spawns the process with [`LearnerArgs::to_args`].

use std::path::PathBuf;

use ipc_ports::argv::Argv;

use crate::Model;

/// Learns the robot's dynamics from its interactions and publishes a
/// prediction table after every one (spawned by `colearn run`).
#[derive(clap::Parser, Clone, Debug, PartialEq)]
#[command(name = "learner-proc", version)]
pub struct LearnerArgs {
    /// The repertoire file.
    #[arg(long)]
    pub repertoire: PathBuf,
    /// The model.
    #[arg(long, value_enum, default_value = "rte")]
    pub model: Model,
    /// Most interactions one episode may have.
    #[arg(long, default_value_t = 1024)]
    pub capacity: usize,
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
    /// For dpmm-xy and dpmm-arc: a CSV file to append the mixture weights
    /// behind every published table to (`episode,step,system_version,w...`).
    #[arg(long, value_name = "FILE")]
    pub weights_log: Option<PathBuf>,
    /// Poll for the next interaction from shortly before it is due instead
    /// of sleeping until woken: only for a learner with a CPU it does not
    /// share with the simulator (`colearn run --cpus poll` decides).
    #[arg(long)]
    pub poll: bool,
    /// For dpmm-xy and dpmm-arc: the offline directory whose basis and priors the adaptation
    /// systems use (the repertoire must be its kept repertoire).
    #[arg(long, value_name = "DIR")]
    pub offline: Option<PathBuf>,
    /// For dpmm-xy and dpmm-arc: the adaptation system to start with. Without
    /// it the learner is RTE until the archive publishes one; a newer one
    /// (of the model's representation) on the adaptation-system service is
    /// taken at the next episode either way.
    #[arg(long, value_name = "SYSTEM", requires = "offline")]
    pub system: Option<PathBuf>,
    /// Multiply the table's variances by this (positive) factor; the means
    /// are untouched, so only a planner that reads variances (risk) sees
    /// it. The supervisor passes the method's factor for the risk planner
    /// (`learner_proc::calibration::RISK_VARIANCE_FACTORS`).
    #[arg(long, default_value_t = 1.0, value_parser = positive_factor)]
    pub variance_scale: f64,
}

/// A positive, finite factor.
fn positive_factor(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(f) if f.is_finite() && f > 0.0 => Ok(f),
        _ => Err(format!("{s:?} is not a positive, finite factor")),
    }
}

impl LearnerArgs {
    /// The command line that parses back to `self`.
    pub fn to_args(&self) -> Vec<String> {
        Argv::new()
            .path("--repertoire", &self.repertoire)
            .value("--model", self.model.name())
            .value("--capacity", self.capacity)
            .value("--robot", self.robot)
            .value("--namespace", &self.namespace)
            .option_path("--timings", self.timings.as_deref())
            .option_path("--weights-log", self.weights_log.as_deref())
            .switch("--poll", self.poll)
            .option_path("--offline", self.offline.as_deref())
            .option_path("--system", self.system.as_deref())
            .value("--variance-scale", self.variance_scale)
            .into_vec()
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    fn round_trip(args: &LearnerArgs) {
        let argv = std::iter::once("learner-proc".to_owned()).chain(args.to_args());
        assert_eq!(&LearnerArgs::parse_from(argv), args);
    }

    #[test]
    fn the_command_line_parses_back_to_the_arguments() {
        let mut args = LearnerArgs {
            repertoire: "out/kept.rep".into(),
            model: Model::Rte,
            capacity: 100,
            robot: 7,
            namespace: "ns".into(),
            timings: None,
            weights_log: None,
            poll: false,
            offline: None,
            system: None,
            variance_scale: 1.0,
        };
        round_trip(&args);
        for model in [Model::None, Model::DpmmXy, Model::DpmmArc] {
            args.model = model;
            round_trip(&args);
        }
        args.timings = Some("out/timings".into());
        args.weights_log = Some("out/weights.csv".into());
        args.poll = true;
        args.offline = Some("out/offline".into());
        args.system = Some("out/system-v1.sys".into());
        args.variance_scale = 2.0;
        round_trip(&args);
    }

    #[test]
    fn a_variance_scale_that_is_not_positive_is_refused() {
        for bad in ["0", "-1", "nan", "inf", "x"] {
            let argv = [
                "learner-proc",
                "--repertoire",
                "r.rep",
                "--variance-scale",
                bad,
            ];
            assert!(LearnerArgs::try_parse_from(argv).is_err(), "{bad}");
        }
    }
}
