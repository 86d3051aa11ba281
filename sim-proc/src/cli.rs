//! The options of a run of maze episodes, with one set of flag names for
//! every command that runs them (`sim-proc serve` and `colearn maze|run`),
//! and `sim-proc serve`'s command line, typed: the supervisor builds a
//! [`ServeArgs`] and spawns the process with [`ServeArgs::to_args`].

use std::path::PathBuf;

use ipc_ports::argv::Argv;

pub use crate::environment_args::EnvironmentArgs;

use crate::world::DEFAULT_MAX_STEPS;

/// The repertoire, the environment and the episodes of a run.
#[derive(clap::Args, Clone, Debug, PartialEq)]
pub struct EpisodeArgs {
    /// The repertoire (from `colearn map-elites`).
    #[arg(long)]
    pub repertoire: PathBuf,
    /// The environment; the seed drives the starts and the perturbation.
    #[command(flatten)]
    pub env: EnvironmentArgs,
    /// Random starts (episodes).
    #[arg(long, default_value_t = 10)]
    pub starts: usize,
    /// Step budget per episode.
    #[arg(long, default_value_t = DEFAULT_MAX_STEPS)]
    pub max_steps: usize,
}

impl EpisodeArgs {
    /// The checked environment (and at least one start).
    pub fn environment(&self) -> anyhow::Result<robot::Environment> {
        anyhow::ensure!(self.starts > 0, "--starts must be at least 1");
        Ok(self.env.environment()?)
    }

    /// The repertoire and the checked environment.
    pub fn load(&self) -> anyhow::Result<(dynamics::Repertoire, robot::Environment)> {
        let environment = self.environment()?;
        Ok((dynamics::Repertoire::load(&self.repertoire)?, environment))
    }
}

impl EpisodeArgs {
    /// The flags that parse back to `self`.
    pub fn to_args(&self) -> Vec<String> {
        Argv::new()
            .path("--repertoire", &self.repertoire)
            .extend(self.env.to_flags())
            .value("--starts", self.starts)
            .value("--max-steps", self.max_steps)
            .into_vec()
    }
}

/// `sim-proc serve`: the robot's world in the live pipeline.
#[derive(clap::Args, Clone, Debug, PartialEq)]
pub struct ServeArgs {
    /// The repertoire, the environment and the episodes (as `colearn maze`).
    #[command(flatten)]
    pub episodes: EpisodeArgs,
    /// Robot id.
    #[arg(long, default_value_t = 1)]
    pub robot: u32,
    /// Service namespace (one per run).
    #[arg(long, default_value = ipc_types::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// Where to write the episode records.
    #[arg(long)]
    pub results: PathBuf,
    /// The run's journal (every executed step, written before it is
    /// published): if the file holds this same run, the run resumes at the
    /// step it was in (a restarted simulator), else it is started. Without
    /// it a restarted simulator cannot resume.
    #[arg(long, value_name = "FILE")]
    pub journal: Option<PathBuf>,
    /// A directory to write per-step timestamps to, for latency (sim-PID.csv).
    #[arg(long)]
    pub timings: Option<PathBuf>,
    /// Where finished episodes wait until the archive has stored them
    /// (default: `spool` beside --results). Episodes an earlier run left
    /// there are uploaded first.
    #[arg(long, value_name = "DIR")]
    pub spool: Option<PathBuf>,
    /// Keep the episodes local: no upload to the archive.
    #[arg(long)]
    pub no_upload: bool,
    /// Session number of this run's episode ids (default: seconds since
    /// 1970; moved past any session still waiting in the spool). Two runs
    /// of a robot uploading to one archive must not share a session.
    #[arg(long)]
    pub session: Option<u32>,
    /// Seconds to wait after the last episode for the archive to answer the
    /// uploads still due; what is left stays in the spool.
    #[arg(long, default_value = "30", value_parser = parse_seconds)]
    pub upload_wait: std::time::Duration,
    /// Write one CSV row per answered upload here.
    #[arg(long, value_name = "FILE.csv")]
    pub upload_log: Option<PathBuf>,
    /// CPUs for the upload thread, comma-separated (default: where the
    /// process runs); keep it off the control loop's CPU.
    #[arg(long, value_delimiter = ',', value_name = "CPU,...")]
    pub upload_cpus: Vec<usize>,
    /// Poll for each command for up to this many microseconds before
    /// sleeping until woken: only for a simulator on a CPU of its own
    /// (`colearn run --cpus poll` decides).
    #[arg(long, value_name = "US")]
    pub command_poll_us: Option<u64>,
}

/// The subcommand of [`ServeArgs`].
pub const SERVE: &str = "serve";

impl ServeArgs {
    /// The command line (`serve` and its flags) that parses back to `self`.
    pub fn to_args(&self) -> Vec<String> {
        Argv::new()
            .word(SERVE)
            .extend(self.episodes.to_args())
            .value("--robot", self.robot)
            .value("--namespace", &self.namespace)
            .path("--results", &self.results)
            .option_path("--journal", self.journal.as_deref())
            .option_path("--timings", self.timings.as_deref())
            .option_path("--spool", self.spool.as_deref())
            .switch("--no-upload", self.no_upload)
            .option("--session", self.session)
            .value("--upload-wait", self.upload_wait.as_secs_f64())
            .option_path("--upload-log", self.upload_log.as_deref())
            .list("--upload-cpus", &self.upload_cpus)
            .option("--command-poll-us", self.command_poll_us)
            .into_vec()
    }

    /// What the serve loop runs: the checked environment, the episodes'
    /// plan and the upload settings (the repertoire is loaded by the loop).
    pub fn config(&self) -> anyhow::Result<crate::serve::ServeConfig> {
        let environment = self.episodes.environment()?;
        let e = &self.episodes;
        let plan = crate::world::episode_plan(&maze::Maze::paper(), e.env.seed, e.starts);
        Ok(crate::serve::ServeConfig {
            repertoire: e.repertoire.clone(),
            environment,
            plan,
            max_steps: e.max_steps,
            robot_radius: maze::PAPER_ROBOT_RADIUS,
            journal: self.journal.clone(),
            names: ipc_types::ServiceNames::new(&self.namespace, self.robot),
            results: self.results.clone(),
            startup_timeout: std::time::Duration::from_secs(30),
            command_timeout: std::time::Duration::from_secs(30),
            timings: self
                .timings
                .as_ref()
                .map(|dir| dir.join(format!("sim-{}.csv", std::process::id()))),
            upload: (!self.no_upload).then(|| crate::uploads::UploadConfig {
                spool: self.spool.clone().unwrap_or_else(|| {
                    self.results
                        .parent()
                        .unwrap_or(std::path::Path::new("."))
                        .join("spool")
                }),
                session: self.session.unwrap_or_else(crate::uploads::default_session),
                resumed: false,
                final_wait: self.upload_wait,
                log: self.upload_log.clone(),
                cpus: self.upload_cpus.clone(),
            }),
            command_poll: self.command_poll_us.map(std::time::Duration::from_micros),
        })
    }
}

/// Seconds (a non-negative, finite number) as a duration.
fn parse_seconds(s: &str) -> Result<std::time::Duration, String> {
    let secs: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    std::time::Duration::try_from_secs_f64(secs)
        .map_err(|_| format!("{s:?}: seconds must be finite and not negative"))
}

#[cfg(test)]
mod tests {
    use clap::Parser;
    use robot::Damage;

    use super::*;

    #[derive(Parser, Debug)]
    enum Probe {
        Serve(ServeArgs),
    }

    fn round_trip(args: &ServeArgs) {
        let argv = std::iter::once("sim-proc".to_owned()).chain(args.to_args());
        let Probe::Serve(parsed) = Probe::parse_from(argv);
        assert_eq!(&parsed, args);
    }

    #[test]
    fn the_command_line_parses_back_to_the_arguments() {
        let mut args = ServeArgs {
            episodes: EpisodeArgs {
                repertoire: "out/kept.rep".into(),
                env: EnvironmentArgs {
                    damage: Damage::Leg(2),
                    friction: 0.73,
                    torque: 0.85,
                    perturbation: 0.01,
                    seed: 9,
                },
                starts: 4,
                max_steps: 80,
            },
            robot: 201,
            namespace: "ns".into(),
            results: "out/records.bin".into(),
            journal: None,
            timings: None,
            spool: None,
            no_upload: false,
            session: None,
            upload_wait: std::time::Duration::from_secs(30),
            upload_log: None,
            upload_cpus: Vec::new(),
            command_poll_us: None,
        };
        round_trip(&args);
        args.journal = Some("out/journal.bin".into());
        args.timings = Some("out/timings".into());
        args.spool = Some("out/spool".into());
        args.no_upload = true;
        args.session = Some(12);
        args.upload_wait = std::time::Duration::from_millis(1500);
        args.upload_log = Some("out/uploads.csv".into());
        args.upload_cpus = vec![0, 1];
        args.command_poll_us = Some(300);
        round_trip(&args);
    }
}
