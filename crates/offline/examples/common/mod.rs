//! What the offline evidence examples share: their arguments, the offline
//! directory's artifacts and the held-out test's data.

// Each example uses part of this module.
#![allow(dead_code)]

use dynamics::{
    Baseline, DistortionBasis, OfflinePaths, PriorInteraction, PriorSamples, Repertoire, artifact,
};

/// An evidence example's inputs.
pub struct Inputs {
    pub basis: DistortionBasis,
    pub priors: PriorSamples,
    /// The kept gaits' baselines.
    pub baselines: Vec<Baseline>,
    /// Held-out environments (the first prior samples).
    pub environments: usize,
    /// Held-out gaits per environment.
    pub gaits: usize,
    /// Per held-out environment, its held-out gaits executed there
    /// (`offline::heldout::observe`).
    pub observed: Vec<Vec<PriorInteraction>>,
    pub threads: usize,
}

/// Reads `OFFLINE_DIR [--environments N] [--gaits N] [--threads N]` and
/// the directory's kept repertoire, basis and priors, and executes the
/// held-out test's gaits. The held-out test's
/// size defaults to the preset's: 16 x 64 for paper-size priors, 4 x 32 for
/// quick ones (`offline::OfflineSettings::preset`).
pub fn inputs(example: &str) -> Result<Inputs, Box<dyn std::error::Error>> {
    let usage =
        format!("usage: {example} OFFLINE_DIR [--environments N] [--gaits N] [--threads N]");
    let (dir, flags) = positive_flags(&usage)?;
    let (mut environments, mut gaits) = (None, None);
    let mut threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    for (flag, value) in flags {
        match flag.as_str() {
            "--environments" => environments = Some(value),
            "--gaits" => gaits = Some(value),
            "--threads" => threads = value,
            _ => return Err(format!("unknown option {flag}\n{usage}").into()),
        }
    }
    let Artifacts {
        kept,
        basis,
        priors,
        baselines,
        settings,
    } = artifacts(&dir, threads)?;
    let environments = environments
        .unwrap_or(settings.heldout_environments)
        .min(priors.samples.len());
    let gaits = gaits.unwrap_or(settings.heldout_gaits);
    eprintln!("executing the held-out test in {environments} prior environments");
    let observed = offline::heldout::observe(
        &kept,
        &priors.samples[..environments],
        gaits,
        priors.seed,
        threads,
        &progress,
    )?
    .interactions;
    Ok(Inputs {
        basis,
        baselines,
        priors,
        environments,
        gaits,
        observed,
        threads,
    })
}

/// Prints the held-out executions' progress every 256.
fn progress(done: usize) {
    if done.is_multiple_of(256) {
        eprintln!("  {done} held-out interactions executed");
    }
}

/// An offline directory's artifacts, with the settings of the preset its
/// priors were made by.
pub struct Artifacts {
    pub kept: Repertoire,
    pub basis: DistortionBasis,
    pub priors: PriorSamples,
    /// The kept gaits' baselines.
    pub baselines: Vec<Baseline>,
    pub settings: offline::OfflineSettings,
}

/// Loads the kept repertoire, basis and priors of `dir`.
pub fn artifacts(
    dir: &std::path::Path,
    threads: usize,
) -> Result<Artifacts, Box<dyn std::error::Error>> {
    let paths = OfflinePaths::in_dir(dir);
    let kept = Repertoire::load(&paths.kept)?;
    let basis: DistortionBasis = artifact::load(&paths.basis)?;
    let priors: PriorSamples = artifact::load(&paths.priors)?;
    let settings = offline::OfflineSettings::preset(
        if priors.samples.len() >= offline::priors::PRIOR_ENVIRONMENTS {
            offline::Preset::Paper
        } else {
            offline::Preset::Quick
        },
        priors.seed,
        threads,
    );
    Ok(Artifacts {
        baselines: offline::priors::baselines(&kept)?,
        kept,
        basis,
        priors,
        settings,
    })
}

/// A command line's directory and its flags, each with its value.
pub type CommandLine = (std::path::PathBuf, Vec<(String, usize)>);

/// The command line `DIR [--FLAG N]...`: the directory and each flag with
/// its positive integer, in order (an error naming `usage` otherwise).
pub fn positive_flags(usage: &str) -> Result<CommandLine, Box<dyn std::error::Error>> {
    let mut it = std::env::args().skip(1);
    let dir: std::path::PathBuf = it.next().ok_or(usage.to_string())?.into();
    let mut flags = Vec::new();
    while let Some(flag) = it.next() {
        let value: usize = it
            .next()
            .and_then(|v| v.parse().ok())
            .filter(|v| *v > 0)
            .ok_or_else(|| format!("{flag} needs a positive integer\n{usage}"))?;
        flags.push((flag, value));
    }
    Ok((dir, flags))
}
