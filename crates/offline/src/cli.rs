//! The command-line arguments of the offline stages: `colearn baseline`,
//! `distortions`, `basis` and `priors` (one stage each) and `colearn
//! offline` (the whole chain).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use dynamics::{DistortionBasis, DistortionData, Repertoire, artifact};

use progress::Stages;

use crate::chain::{self, OfflineSettings, Preset};

/// A stage run on its own: skipped when its output is current, recording
/// nothing else.
fn alone() -> Stages {
    Stages::unrecorded("offline", 1)
}

/// Settings every stage takes.
#[derive(Args, Debug, Clone)]
pub struct CommonArgs {
    /// quick: the same stages in minutes on 2 cores (fewer executions and
    /// environments); paper: the paper's sizes (Sec. V-C, V-D)
    #[arg(long, value_enum, default_value_t = Preset::Quick)]
    pub preset: Preset,
    /// Seed of every random draw (environments, gaits, perturbations, fits)
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Threads (default: all cores). The results do not depend on it
    #[arg(long)]
    pub threads: Option<usize>,
}

impl CommonArgs {
    /// The settings these arguments name.
    pub fn settings(&self) -> OfflineSettings {
        let threads = self.threads.unwrap_or_else(parallel::default_threads);
        OfflineSettings::preset(self.preset, self.seed, threads)
    }
}

/// `baseline`: measure every gait's deployment baseline.
#[derive(Args, Debug, Clone)]
pub struct BaselineArgs {
    /// The repertoire (any format version; its gaits need no baselines)
    #[arg(long)]
    pub repertoire: PathBuf,
    /// Where to write the repertoire with its baselines (may be the input)
    #[arg(long)]
    pub out: PathBuf,
    /// Perturbed executions per gait (default: the preset's; paper 8)
    #[arg(long)]
    pub evaluations: Option<u32>,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// `distortions`: every gait in the basis environments.
#[derive(Args, Debug, Clone)]
pub struct DistortionsArgs {
    /// The repertoire with its baselines (from `baseline`)
    #[arg(long)]
    pub repertoire: PathBuf,
    /// Where to write (and resume) the distortion data
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// `basis`: the distortion basis, the error filter and the coordinates.
#[derive(Args, Debug, Clone)]
pub struct BasisArgs {
    /// The repertoire with its baselines
    #[arg(long)]
    pub repertoire: PathBuf,
    /// Its distortion data (from `distortions`)
    #[arg(long)]
    pub distortions: PathBuf,
    /// Where to write the basis
    #[arg(long)]
    pub out: PathBuf,
    /// Where to write the kept repertoire, which every model then uses
    #[arg(long)]
    pub kept_out: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// `priors`: the prior samples and their held-out test.
#[derive(Args, Debug, Clone)]
pub struct PriorsArgs {
    /// The kept repertoire (from `basis`)
    #[arg(long)]
    pub kept: PathBuf,
    /// The basis (from `basis`)
    #[arg(long)]
    pub basis: PathBuf,
    /// Where to write the prior samples
    #[arg(long)]
    pub out: PathBuf,
    /// Where to write the held-out test's table (default: beside OUT)
    #[arg(long)]
    pub heldout_out: Option<PathBuf>,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// The whole chain.
#[derive(Args, Debug, Clone)]
pub struct ChainArgs {
    /// The MAP-Elites repertoire (any format version)
    #[arg(long)]
    pub repertoire: PathBuf,
    /// Directory of the artifacts and figures; stages whose output there is
    /// current are skipped
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// Runs `baseline`.
pub fn baseline(args: &BaselineArgs) -> Result<()> {
    let mut s = args.common.settings();
    if let Some(k) = args.evaluations {
        s.baseline_evaluations = k;
    }
    let r = chain::baseline_stage(&mut alone(), &args.repertoire, &args.out, &s)?;
    println!(
        "{} gaits measured ({} executions each) -> {}",
        r.len(),
        s.baseline_evaluations,
        args.out.display()
    );
    Ok(())
}

/// Runs `distortions`.
pub fn distortions(args: &DistortionsArgs) -> Result<()> {
    let r = Repertoire::load(&args.repertoire)?;
    let d = chain::distortions_stage(&mut alone(), &r, &args.out, &args.common.settings())?;
    println!(
        "{} gaits x {} environments -> {}",
        d.gaits,
        d.environments.len(),
        args.out.display()
    );
    Ok(())
}

/// Runs `basis`.
pub fn basis(args: &BasisArgs) -> Result<()> {
    let r = Repertoire::load(&args.repertoire)?;
    let d: DistortionData = artifact::load(&args.distortions)?;
    let (b, kept) = chain::basis_stage(
        &mut alone(),
        &r,
        &d,
        &args.out,
        &args.kept_out,
        &args.common.settings(),
    )?;
    println!(
        "s_xy={} s_arc={} kept={}/{} -> {}, {}",
        b.displacement.size,
        b.arc.size,
        kept.len(),
        r.len(),
        args.out.display(),
        args.kept_out.display()
    );
    Ok(())
}

/// Runs `priors` and the held-out test.
pub fn priors(args: &PriorsArgs) -> Result<()> {
    let s = args.common.settings();
    let kept = Repertoire::load(&args.kept)?;
    let b: DistortionBasis = artifact::load(&args.basis)?;
    let mut stages = Stages::unrecorded("offline", 2);
    let p = chain::priors_stage(&mut stages, &kept, &b, &args.out, &s)?;
    let heldout_out = args
        .heldout_out
        .clone()
        .unwrap_or_else(|| args.out.with_extension("heldout.csv"));
    let h = chain::heldout_stage(&mut stages, &kept, &b, &p, &heldout_out, &s)?;
    let (xy, arc) = chain::heldout_ratios(&h);
    println!(
        "{} prior samples -> {}; held-out median RMSE ratio to the baseline: displacement {xy:.3}, arc {arc:.3} ({})",
        p.samples.len(),
        args.out.display(),
        heldout_out.display()
    );
    Ok(())
}

/// Runs the chain; prints its summary line last.
pub fn run_chain(args: &ChainArgs) -> Result<()> {
    let mut stages = Stages::new(&args.out, "offline", chain::STAGES)?;
    let summary = chain::run(
        &mut stages,
        &args.repertoire,
        &args.out,
        &args.common.settings(),
    )
    .with_context(|| format!("offline chain into {}", args.out.display()))?;
    println!("{summary}");
    Ok(())
}
