//! The options of a run of maze episodes, with one set of flag names for
//! every command that runs them: `sim-proc serve` and `colearn maze|run`.

use std::path::PathBuf;

use robot::cli::EnvironmentArgs;

use crate::world::DEFAULT_MAX_STEPS;

/// The repertoire, the environment and the episodes of a run.
#[derive(clap::Args, Clone, Debug)]
pub struct EpisodeArgs {
    /// The repertoire (from `sim-proc map-elites`).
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
