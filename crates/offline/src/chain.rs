//! The offline stages as one chain over a directory of artifacts, each a
//! content-checked stage of the caller's [`Stages`] (the workspace's one
//! resume mechanism, `progress::stages`): a stage is skipped when its
//! output is current, i.e. it exists, loads, and records the ids of the
//! inputs it would be made from now (and the same settings). A stopped
//! chain redoes only the stage it stopped in, and the distortion stage, the
//! longest, resumes at the environment it stopped in (its data is saved
//! after every one).

use std::path::Path;

pub use dynamics::OfflinePaths as StagePaths;
use dynamics::{
    DistortionBasis, DistortionData, PriorSamples, Repertoire, RepertoireId, artifact, content_id,
};
use progress::{Progress, Stages};

use crate::basis::{self, BasisSettings};
use crate::error::{OfflineError, Result};
use crate::heldout::{self, HeldOut};
use crate::{baseline, distortions, environments, priors};

/// A named set of offline settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// The same stages in minutes on 2 cores: fewer executions and
    /// environments.
    Quick,
    /// The paper's sizes (Sec. V-C, V-D).
    Paper,
}

/// Everything that determines the offline artifacts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OfflineSettings {
    /// Perturbed executions per gait for its baseline.
    pub baseline_evaluations: u32,
    /// Basis environments per damage state (x 5).
    pub basis_environments_per_damage: usize,
    /// The basis computation.
    pub basis: BasisSettings,
    /// Prior environments.
    pub prior_environments: usize,
    /// Interactions per prior environment.
    pub prior_interactions: usize,
    /// Held-out environments (the first of the prior ones).
    pub heldout_environments: usize,
    /// Held-out gaits per environment.
    pub heldout_gaits: usize,
    /// Seed of every stage.
    pub seed: u64,
    /// Threads.
    pub threads: usize,
}

impl OfflineSettings {
    /// The settings of `preset`.
    pub fn preset(preset: Preset, seed: u64, threads: usize) -> Self {
        let threads = threads.max(1);
        match preset {
            Preset::Paper => Self {
                baseline_evaluations: dynamics::BASELINE_EVALUATIONS,
                basis_environments_per_damage: 6,
                basis: BasisSettings {
                    threads,
                    ..BasisSettings::default()
                },
                prior_environments: priors::PRIOR_ENVIRONMENTS,
                prior_interactions: priors::PRIOR_INTERACTIONS,
                heldout_environments: heldout::HELD_OUT_ENVIRONMENTS,
                heldout_gaits: heldout::HELD_OUT_GAITS,
                seed,
                threads,
            },
            Preset::Quick => Self {
                baseline_evaluations: 4,
                basis_environments_per_damage: 2,
                basis: BasisSettings {
                    threads,
                    refine_iterations: 500,
                    ..BasisSettings::default()
                },
                prior_environments: 32,
                prior_interactions: 32,
                heldout_environments: 4,
                heldout_gaits: 32,
                seed,
                threads,
            },
        }
    }
}

/// What the chain produced.
#[derive(Clone, Debug)]
pub struct OfflineSummary {
    /// Basis size of the displacement representation.
    pub s_xy: usize,
    /// Basis size of the arc representation.
    pub s_arc: usize,
    /// Gaits kept.
    pub kept: usize,
    /// Gaits in the repertoire.
    pub gaits: usize,
    /// Prior samples.
    pub priors: usize,
    /// The held-out test.
    pub heldout: Vec<HeldOut>,
}

impl std::fmt::Display for OfflineSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "offline: s_xy={} s_arc={} kept={}/{} priors={}",
            self.s_xy, self.s_arc, self.kept, self.gaits, self.priors
        )
    }
}

/// The progress of `len` steps of `stage`: a bar on a terminal, a line at
/// least every 30 s otherwise.
pub fn bar(stage: &str, len: u64) -> Progress {
    Progress::new(stage, "", len)
}

/// Stage 1: `input` with every gait's baseline measured, at `out`. Current
/// when `out` holds the same gaits measured with as many executions.
pub fn baseline_stage(
    stages: &mut Stages,
    input: &Path,
    out: &Path,
    s: &OfflineSettings,
) -> Result<Repertoire> {
    let source = Repertoire::load_unmeasured(input)?;
    let current = Repertoire::load(out).ok().filter(|r| {
        r.len() == source.len()
            && r.gaits().iter().zip(source.gaits()).all(|(a, b)| {
                a.genes == b.genes
                    && a.baseline
                        .is_some_and(|x| x.evaluations == s.baseline_evaluations)
            })
    });
    stages.run_checked("baseline", current, || {
        let mut repertoire = source.clone();
        let total = repertoire.len() * s.baseline_evaluations as usize;
        let bar = bar("baseline", total as u64);
        let baselines = baseline::measure(
            &repertoire,
            s.baseline_evaluations,
            s.seed,
            s.threads,
            &|done| bar.set_position(done as u64),
        )?;
        bar.finish();
        repertoire.set_baselines(baselines)?;
        repertoire.save(out)?;
        Ok(repertoire)
    })
}

/// Stage 2: the measured repertoire's outcomes in the basis environments,
/// at `out` (resumed if partial).
pub fn distortions_stage(
    stages: &mut Stages,
    measured: &Repertoire,
    out: &Path,
    s: &OfflineSettings,
) -> Result<DistortionData> {
    let envs = environments::basis_environments(s.basis_environments_per_damage, s.seed);
    let id = RepertoireId::of(measured);
    let current = artifact::load::<DistortionData>(out).ok().filter(|d| {
        d.is_complete() && d.repertoire == id && d.seed == s.seed && d.environments == envs
    });
    stages.run_checked("distortions", current, || {
        let bar = bar("distortions", (envs.len() * measured.len()) as u64);
        let n = measured.len();
        let data = distortions::evaluate(measured, &envs, s.seed, s.threads, out, &|e, g| {
            bar.set_position((e * n + g) as u64);
            bar.set_message(format!(
                "environment {}/{}",
                (e + 1).min(envs.len()),
                envs.len()
            ));
        })?;
        bar.finish();
        Ok(data)
    })
}

/// Stage 3: the basis and the kept repertoire, at `out` and `kept_out`.
pub fn basis_stage(
    stages: &mut Stages,
    measured: &Repertoire,
    data: &DistortionData,
    out: &Path,
    kept_out: &Path,
    s: &OfflineSettings,
) -> Result<(DistortionBasis, Repertoire)> {
    let current = artifact::load::<DistortionBasis>(out).ok().and_then(|b| {
        let kept = Repertoire::load(kept_out).ok()?;
        (b.distortions == content_id(data)
            && b.repertoire == RepertoireId::of(measured)
            && b.error_threshold == s.basis.error_threshold
            && b.kept_repertoire == RepertoireId::of(&kept))
        .then_some((b, kept))
    });
    stages.run_checked("basis", current, || {
        let (basis, kept) = basis::compute(measured, data, &s.basis)?;
        if let [first, last] = basis.arc.refinement_loss[..] {
            progress::line(&format!(
                "basis: arc refinement (Eq. 55, {} iterations at s = {}): mean loss {first:.5} -> {last:.5} m^2",
                s.basis.refine_iterations, basis.arc.size
            ));
        }
        artifact::save(&basis, out)?;
        kept.save(kept_out)?;
        Ok((basis, kept))
    })
}

/// Stage 4: the prior samples, at `out`.
pub fn priors_stage(
    stages: &mut Stages,
    kept: &Repertoire,
    basis: &DistortionBasis,
    out: &Path,
    s: &OfflineSettings,
) -> Result<PriorSamples> {
    if basis.kept_repertoire != RepertoireId::of(kept) {
        return Err(OfflineError::Invalid(format!(
            "the basis belongs to kept repertoire {}, not this one ({}); run the basis stage again",
            basis.kept_repertoire,
            RepertoireId::of(kept)
        )));
    }
    let basis_id = content_id(basis);
    let current = artifact::load::<PriorSamples>(out).ok().filter(|p| {
        p.basis == basis_id
            && p.seed == s.seed
            && p.samples.len() == s.prior_environments
            && p.samples
                .iter()
                .all(|x| x.interactions.len() == s.prior_interactions.min(kept.len()))
    });
    stages.run_checked("priors", current, || {
        let envs = environments::prior_environments(s.prior_environments, s.seed);
        let draws = priors::draw_gaits(envs.len(), s.prior_interactions, kept.len(), s.seed);
        let total: usize = draws.iter().map(Vec::len).sum();
        let bar = bar("priors", total as u64);
        bar.set_message("executing");
        let data = priors::collect(kept, &envs, &draws, 0, s.seed, s.threads, &|d| {
            bar.set_position(d as u64)
        })?;
        bar.finish();
        let eps = priors::noise_epsilons(kept)?;
        let baselines = priors::baselines(kept)?;
        let bar = self::bar("fits", envs.len() as u64);
        let done = std::sync::atomic::AtomicUsize::new(0);
        let jobs: Vec<(usize, Vec<dynamics::PriorInteraction>)> =
            data.into_iter().enumerate().collect();
        let samples = parallel::map_ordered(
            &jobs,
            s.threads,
            || Ok(()),
            |(), _, (e, interactions)| {
                let sample = priors::fit_sample(
                    basis,
                    &baselines,
                    envs[*e],
                    interactions.clone(),
                    &eps,
                    crate::seeds::derive(s.seed, crate::seeds::Stage::Fits, &[*e as u64]),
                )?;
                bar.set_position(
                    done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) as u64 + 1,
                );
                Ok::<_, OfflineError>(sample)
            },
        )?;
        bar.finish();
        let mut samples = samples;
        let mut noise_calibration = [1.0; 2];
        for (k, repr) in [
            dynamics::Representation::Displacement,
            dynamics::Representation::Arc,
        ]
        .into_iter()
        .enumerate()
        {
            let c = crate::calibration::calibrate(
                basis, &baselines, &samples, repr, &eps, s.seed, s.threads,
            )?;
            progress::line(&format!(
                "priors: {repr:?} noise calibration: validation score {:?} at x{:?}",
                c.scores,
                crate::calibration::FACTORS
            ));
            crate::calibration::apply(&mut samples, repr, c.factor);
            noise_calibration[k] = c.factor;
        }
        progress::line(&format!(
            "priors: noise variances calibrated x{} (displacement), x{} (arc)",
            noise_calibration[0], noise_calibration[1]
        ));
        let priors = PriorSamples {
            basis: basis_id,
            kept_repertoire: basis.kept_repertoire,
            seed: s.seed,
            noise_epsilons: eps,
            dims: [basis.displacement.size, basis.arc.size],
            samples,
            noise_calibration,
        };
        artifact::save(&priors, out)?;
        Ok(priors)
    })
}

/// The held-out test of the priors, written to `out` as CSV (its first line
/// names the priors it tested and the settings, so a current table is
/// reused).
pub fn heldout_stage(
    stages: &mut Stages,
    kept: &Repertoire,
    basis: &DistortionBasis,
    priors: &PriorSamples,
    out: &Path,
    s: &OfflineSettings,
) -> Result<Vec<HeldOut>> {
    // Everything the table depends on, so a changed setting reruns it.
    let header = format!(
        "# priors {:016x} environments {} gaits {} seed {}",
        content_id(priors),
        s.heldout_environments,
        s.heldout_gaits,
        s.seed
    );
    let current = std::fs::read_to_string(out)
        .ok()
        .filter(|t| t.lines().next() == Some(header.as_str()))
        .and_then(|t| parse_heldout(&t));
    stages.run_checked("held-out", current, || {
        let n = s.heldout_environments.min(priors.samples.len()) * s.heldout_gaits;
        let bar = bar("held-out", n as u64);
        let results = heldout::evaluate(
            kept,
            basis,
            &priors.samples,
            &priors.noise_epsilons,
            s.heldout_environments,
            s.heldout_gaits,
            s.seed,
            s.threads,
            &|d| bar.set_position(d as u64),
        )?;
        bar.finish();
        let mut text = format!(
            "{header}\ndamaged_leg,friction,torque_scale,gaits,baseline_rmse,displacement_rmse,arc_rmse\n"
        );
        for r in &results {
            text += &format!(
                "{},{},{},{},{},{},{}\n",
                r.environment.damaged_leg.map_or(0, u32::from),
                r.environment.friction,
                r.environment.torque_scale,
                r.gaits,
                r.baseline_rmse,
                r.displacement_rmse,
                r.arc_rmse
            );
        }
        std::fs::write(out, text)
            .map_err(|e| OfflineError::Invalid(format!("writing {}: {e}", out.display())))?;
        Ok(results)
    })
}

fn parse_heldout(text: &str) -> Option<Vec<HeldOut>> {
    text.lines()
        .skip(2)
        .map(|line| {
            let f: Vec<f64> = line
                .split(',')
                .map(|x| x.parse().ok())
                .collect::<Option<_>>()?;
            (f.len() == 7).then(|| HeldOut {
                environment: dynamics::EnvironmentLabel {
                    damaged_leg: (f[0] > 0.0).then_some(f[0] as u8),
                    friction: f[1],
                    torque_scale: f[2],
                },
                gaits: f[3] as usize,
                baseline_rmse: f[4],
                displacement_rmse: f[5],
                arc_rmse: f[6],
            })
        })
        .collect()
}

/// The median over environments of model RMSE / baseline RMSE:
/// (displacement, arc).
pub fn heldout_ratios(results: &[HeldOut]) -> (f64, f64) {
    let ratio = |f: &dyn Fn(&HeldOut) -> f64| {
        let v: Vec<f64> = results.iter().map(|r| f(r) / r.baseline_rmse).collect();
        dynamics::stats::median(&v).unwrap_or(f64::NAN)
    };
    (ratio(&|r| r.displacement_rmse), ratio(&|r| r.arc_rmse))
}

/// The stages [`run`] takes, for the `[i/n]` of a caller's [`Stages`].
pub const STAGES: usize = 6;

/// The whole chain from `repertoire` into `dir`, then the figures, as
/// [`STAGES`] of `stages`.
pub fn run(
    stages: &mut Stages,
    repertoire: &Path,
    dir: &Path,
    s: &OfflineSettings,
) -> Result<OfflineSummary> {
    std::fs::create_dir_all(dir)
        .map_err(|e| OfflineError::Invalid(format!("creating {}: {e}", dir.display())))?;
    let p = StagePaths::in_dir(dir);
    let measured = baseline_stage(stages, repertoire, &p.repertoire, s)?;
    let data = distortions_stage(stages, &measured, &p.distortions, s)?;
    let (basis, kept) = basis_stage(stages, &measured, &data, &p.basis, &p.kept, s)?;
    let priors = priors_stage(stages, &kept, &basis, &p.priors, s)?;
    let heldout = heldout_stage(stages, &kept, &basis, &priors, &p.heldout, s)?;
    // Drawn from the artifacts above alone: current while they exist and no
    // stage before them ran. No stage reads them.
    let figures = crate::figures::FILES.map(|f| p.figures.join(f));
    let current = (!stages.any_ran() && figures.iter().all(|f| f.exists())).then_some(());
    stages.run_leaf("offline-figures", current, || {
        crate::figures::all(&measured, &basis, &p.figures, s.seed)
            .map_err(|e| OfflineError::Invalid(format!("figures: {e:#}")))
    })?;
    let (xy, arc) = heldout_ratios(&heldout);
    progress::line(&format!(
        "held-out: median RMSE / baseline RMSE over {} environments: displacement {xy:.3}, arc {arc:.3}",
        heldout.len()
    ));
    Ok(OfflineSummary {
        s_xy: basis.displacement.size,
        s_arc: basis.arc.size,
        kept: kept.len(),
        gaits: measured.len(),
        priors: priors.samples.len(),
        heldout,
    })
}
