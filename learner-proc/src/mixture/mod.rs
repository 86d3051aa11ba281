//! The infinite mixture of GPs online (Sec. IV-E; Eq. 48, 52-53, 58), in
//! either representation: `dpmm-xy` (displacement) and `dpmm-arc`.
//!
//! Each cluster of the adaptation system is, per output (dx, dy; or v,
//! omega, phi), a GP over the kept repertoire's coordinates X_d with the
//! cluster's parameters: prior mean X_d w (Eq. 31) for the distortion,
//! Matern 3/2, noise sigma_n^2 times the interaction's D (Eq. 43, the
//! clustering's [`dpmm::observation::NoiseScales`]). Every interaction
//! conditions every cluster's GPs on the observed distortion (the O(n^2 +
//! P n) online GP). The mixture weights (Eq. 53) are each cluster's episode
//! count times its running marginal likelihood, and the new-situation term
//! alpha times a learner's of the same quantities: RTE's of (dx, dy) (the
//! clusters' density is of the distortion, the observed displacement less
//! the gait's baseline, a shift of it), or [`ArcRte`]'s of the arc
//! distortions. Before any interaction the weights are Eq. 48's prior, n_j
//! : alpha.
//!
//! sigma_n^2 is the fitted noise, not the clustering's calibrated one (a
//! project choice; the paper has one noise for both). The system's noise
//! variances carry the prior's calibration factor (`offline::calibration`,
//! x12 for displacement and x16 for arc with the paper preset), which keeps
//! the *clustering* from splitting every environment: there an episode is
//! weighed against the best of 128 prior samples, a choice that rewards
//! overconfident noise. The weights here are each component's predictive
//! likelihood of the interactions as they come, over a handful of
//! components, and for predicting held-out interactions the fitted noise is
//! the most likely one (measured in the calibration). With the calibrated
//! noise, measured on Table I (paper preset, `colearn experiment
//! dynamics`), every cluster stayed plausible for longer: the weight of env
//! 3's cluster at step 5 was 0.83, and in the unseen environment the
//! clusters of other damaged legs kept the weight from the new situation
//! (0.13 at step 20); with the fitted noise, 0.978 and 0.97.
//!
//! The prediction is the weighted mean of the components in displacement
//! space (Eq. 58), its variance the mixture's: an arc component is turned
//! into a displacement first (Eq. 37), since mixing angles across clusters
//! is unsafe near +-pi. The path turn: xy follows RTE's rule (the last
//! observed turn of an executed gait, else the simulated one); arc mixes
//! the components' predicted omega.

mod arc;

use dpmm::observation::{self, NoiseScales, Observed, outputs_of};
use dynamics::{
    AdaptationSystem, ArcParams, Baseline, DistortionBasis, NoiseEpsilons, PriorSamples,
    Repertoire, RepertoireId, Representation, content_id, stats,
};
use gp::{
    Kernel, KernelKind, MeanFunction, NoiseModel, OnlineConfig, OnlineGp, Points,
    normalize_log_weights,
};

pub use arc::{ARC_RTE_NOISE_FACTOR, ArcRte};
use arc::{Predicted, arc_prediction};

use crate::rte::{RteConfig, RteLearner};
use crate::{Interaction, LearnError, Learner, PredictionTable, check_observation};

/// A weight below this leaves its component out of the prediction.
const NEGLIGIBLE_WEIGHT: f64 = 1e-12;

/// What a mixture learner needs of the offline directory, besides the
/// adaptation system: the same for every system clustered over its priors.
#[derive(Clone, Debug)]
pub struct MixtureContext {
    /// The distortion basis (the gaits' coordinates).
    pub basis: DistortionBasis,
    /// The id of the prior samples ([`dynamics::content_id`]): a system
    /// clustered over other priors has another noise model and is refused.
    pub priors: u64,
    /// Eq. 40's epsilons of the priors: the arc noise scales D.
    pub noise_epsilons: NoiseEpsilons,
    /// Per arc parameter (v, omega, phi), the variance of its distortions
    /// over the prior environments' interactions: [`ArcRte`]'s signal
    /// variances.
    pub arc_distortion_variance: [f64; 3],
    /// The factor the priors' noise variances were calibrated by
    /// (displacement, arc; [`PriorSamples::noise_calibration`]): a
    /// system's noise variances are divided by it back to the fitted noise.
    pub noise_calibration: [f64; 2],
}

impl MixtureContext {
    /// The context of `basis` and `priors` over the kept repertoire `kept`
    /// (whose baselines the distortions are measured from).
    pub fn new(
        basis: DistortionBasis,
        priors: &PriorSamples,
        kept: &Repertoire,
    ) -> Result<Self, LearnError> {
        let baselines = repertoire_baselines(kept)?;
        let mut variance = [1.0; 3];
        for (k, v) in variance.iter_mut().enumerate() {
            let d: Vec<f64> = priors
                .samples
                .iter()
                .flat_map(|s| &s.interactions)
                .filter(|i| (i.gait as usize) < baselines.len())
                .map(|i| {
                    let o = Observed::from(i);
                    observation::distortion(2 + k, &o, &baselines[o.gait])
                })
                .collect();
            if let Some(var) = stats::variance(&d).filter(|v| v.is_finite() && *v > 0.0) {
                *v = var;
            }
        }
        Ok(Self {
            basis,
            priors: content_id(priors),
            noise_epsilons: priors.noise_epsilons,
            arc_distortion_variance: variance,
            noise_calibration: priors.noise_calibration,
        })
    }

    /// The context of the offline directory `dir` (`colearn offline --out
    /// DIR`): its basis, priors and kept repertoire.
    pub fn load(dir: &std::path::Path) -> Result<Self, LearnError> {
        let paths = dynamics::OfflinePaths::in_dir(dir);
        let refuse = |e: &dyn std::fmt::Display| LearnError::Repertoire(e.to_string());
        let basis = dynamics::artifact::load(&paths.basis).map_err(|e| refuse(&e))?;
        let priors: PriorSamples =
            dynamics::artifact::load(&paths.priors).map_err(|e| refuse(&e))?;
        let kept = Repertoire::load(&paths.kept).map_err(|e| refuse(&e))?;
        Self::new(basis, &priors, &kept)
    }
}

/// What a mixture learner is built from.
#[derive(Clone, Debug)]
pub struct MixtureInputs {
    /// The adaptation system.
    pub system: AdaptationSystem,
    /// What the offline directory gives.
    pub context: MixtureContext,
}

fn repertoire_baselines(repertoire: &Repertoire) -> Result<Vec<Baseline>, LearnError> {
    repertoire
        .baselines()
        .map_err(|e| LearnError::Repertoire(e.to_string()))
}

/// The term of an unseen situation (Eq. 53's alpha).
#[derive(Debug)]
enum NewSituation {
    /// RTE: a density of (dx, dy).
    Rte(Box<RteLearner>),
    /// The arc RTE: a density of the arc distortions.
    Arc(ArcRte),
}

/// `dpmm-xy` or `dpmm-arc`: the mixture over the system's clusters and a
/// new situation.
#[derive(Debug)]
pub struct MixtureLearner {
    representation: Representation,
    /// Per cluster, one GP per output of the representation.
    clusters: Vec<Vec<OnlineGp>>,
    /// ln n_j, per cluster.
    ln_counts: Vec<f64>,
    ln_alpha: f64,
    new_situation: NewSituation,
    baselines: Vec<Baseline>,
    scales: NoiseScales,
    /// Interactions learned since the last reset.
    observations: usize,
    capacity: usize,
    table: PredictionTable,
    weights: Vec<f64>,
}

impl MixtureLearner {
    /// The mixture of `inputs` over `repertoire` (the kept repertoire the
    /// system belongs to), for episodes of at most `capacity` interactions;
    /// `dpmm-xy` or `dpmm-arc` as the system's representation says. Its
    /// new situation (xy) is RTE with the default hyperparameters.
    pub fn new(
        repertoire: &Repertoire,
        inputs: &MixtureInputs,
        capacity: usize,
    ) -> Result<Self, LearnError> {
        Self::with_rte(
            repertoire,
            inputs,
            RteConfig {
                capacity,
                ..RteConfig::default()
            },
        )
    }

    /// [`Self::new`] with RTE's configuration `rte` (its capacity is the
    /// mixture's) for the new situation of `dpmm-xy`.
    pub fn with_rte(
        repertoire: &Repertoire,
        inputs: &MixtureInputs,
        rte: RteConfig,
    ) -> Result<Self, LearnError> {
        let capacity = rte.capacity;
        let system = &inputs.system;
        let refuse = |why: String| Err(LearnError::Repertoire(why));
        let belongs = system.check_inputs(&dynamics::SystemInputs {
            kept_repertoire: RepertoireId::of(repertoire),
            basis: content_id(&inputs.context.basis),
            priors: inputs.context.priors,
        });
        if let Err(mismatch) = belongs {
            return refuse(mismatch.to_string());
        }
        let representation = system.representation;
        let calibration =
            dynamics::priors::noise_factor_of(&inputs.context.noise_calibration, representation);
        if !(calibration.is_finite() && calibration > 0.0) {
            return refuse(format!("noise calibration {calibration} is not positive"));
        }
        let baselines = repertoire_baselines(repertoire)?;
        let outputs = outputs_of(representation);
        let points = outputs
            .clone()
            .map(|o| -> Result<Points, LearnError> {
                let (_, k) = observation::split_output(o);
                let coords = &inputs.context.basis.of(representation).coordinates[k];
                let rows: Vec<&[f64]> = (0..repertoire.len()).map(|i| coords.row(i)).collect();
                Ok(Points::from_rows(&rows)?)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut clusters = Vec::with_capacity(system.clusters.len());
        for c in &system.clusters {
            if c.params.len() != points.len() {
                return refuse(format!(
                    "a cluster has {} outputs; the representation has {}",
                    c.params.len(),
                    points.len()
                ));
            }
            let gps = c
                .params
                .iter()
                .zip(&points)
                .map(|(p, x)| {
                    let config = OnlineConfig {
                        kernel: Kernel::new(
                            KernelKind::Matern32,
                            p.length_scales.clone(),
                            p.signal_variance,
                        )?,
                        // The fitted noise (the module's comment says why).
                        noise: NoiseModel::new(p.noise_variance / calibration)?,
                        jitter: gp::JitterPolicy::default(),
                        means: vec![MeanFunction::linear(p.weights.clone())],
                        capacity,
                        candidate_noise_scale: None,
                    };
                    OnlineGp::new(config, x.clone())
                })
                .collect::<Result<Vec<_>, _>>()?;
            clusters.push(gps);
        }
        let scales = NoiseScales::new(&baselines, &inputs.context.noise_epsilons);
        let new_situation = match representation {
            Representation::Displacement => {
                NewSituation::Rte(Box::new(RteLearner::new(repertoire, rte)?))
            }
            Representation::Arc => {
                let noise = ArcRte::scatter_noise(&baselines, &inputs.context)
                    .map(|n| n * arc::ARC_RTE_NOISE_FACTOR);
                NewSituation::Arc(ArcRte::new(
                    &baselines,
                    inputs.context.arc_distortion_variance,
                    noise,
                    capacity,
                )?)
            }
        };
        let mut learner = Self {
            representation,
            ln_counts: system
                .clusters
                .iter()
                .map(|c| f64::from(c.episodes.max(1)).ln())
                .collect(),
            ln_alpha: system.alpha.ln(),
            clusters,
            new_situation,
            table: PredictionTable {
                model_variance: true,
                ..PredictionTable::from_repertoire(repertoire)?
            },
            baselines,
            scales,
            observations: 0,
            capacity,
            weights: Vec::new(),
        };
        learner.refresh()?;
        Ok(learner)
    }

    /// The mixture weights: one per cluster, then the new situation's.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The representation the clusters model.
    pub fn representation(&self) -> Representation {
        self.representation
    }

    fn refresh(&mut self) -> Result<(), LearnError> {
        let mut log_w: Vec<f64> = self
            .clusters
            .iter()
            .zip(&self.ln_counts)
            .map(|(gps, ln_n)| {
                ln_n + gps
                    .iter()
                    .map(OnlineGp::total_log_marginal_likelihood)
                    .sum::<f64>()
            })
            .collect();
        log_w.push(
            self.ln_alpha
                + match &self.new_situation {
                    NewSituation::Rte(rte) => rte.log_marginal_likelihood(),
                    NewSituation::Arc(arc) => arc.log_marginal_likelihood(),
                },
        );
        // In place: log weights become probabilities.
        normalize_log_weights(&mut log_w)?;
        self.weights = log_w;
        let mut mix = Moments::new(self.baselines.len());
        let w_new = self.weights[self.clusters.len()];
        match &self.new_situation {
            NewSituation::Rte(rte) => {
                let t = rte.predictions();
                for i in 0..self.baselines.len() {
                    mix.add(
                        i,
                        w_new,
                        Predicted {
                            mean: t.mean[i],
                            variance: t.variance[i],
                            turn: t.turn[i],
                        },
                    );
                }
            }
            NewSituation::Arc(arc) => {
                for (i, p) in arc.predictions(&self.baselines)?.into_iter().enumerate() {
                    mix.add(i, w_new, p);
                }
            }
        }
        for (gps, &w) in self.clusters.iter().zip(&self.weights) {
            if w < NEGLIGIBLE_WEIGHT {
                continue;
            }
            let means = gps
                .iter()
                .map(|gp| gp.mean(0))
                .collect::<Result<Vec<_>, _>>()?;
            let vars: Vec<&[f64]> = gps.iter().map(OnlineGp::variance).collect();
            for (i, b) in self.baselines.iter().enumerate() {
                let p = match self.representation {
                    Representation::Displacement => Predicted {
                        mean: [
                            b.displacement[0] + means[0][i],
                            b.displacement[1] + means[1][i],
                        ],
                        variance: [vars[0][i], vars[1][i]],
                        turn: 0.0,
                    },
                    Representation::Arc => arc_prediction(
                        b,
                        [means[0][i], means[1][i], means[2][i]],
                        [vars[0][i], vars[1][i], vars[2][i]],
                    ),
                };
                mix.add(i, w, p);
            }
        }
        mix.write(&mut self.table);
        if let NewSituation::Rte(rte) = &self.new_situation {
            // xy: RTE's rule for the path turn.
            self.table.turn.clone_from(&rte.predictions().turn);
        }
        self.table.weights.clone_from(&self.weights);
        Ok(())
    }

    /// What the models see of `interaction`: the displacement learner does
    /// not need the arc, the arc one refuses an interaction without it.
    fn observed(&self, interaction: &Interaction) -> Result<Observed, LearnError> {
        let arc = match (self.representation, interaction.arc) {
            (_, Some(arc)) => arc,
            (Representation::Displacement, None) => ArcParams::new(0.0, 0.0, 0.0),
            (Representation::Arc, None) => return Err(LearnError::NoArc("dpmm-arc")),
        };
        Ok(Observed {
            gait: interaction.gait,
            displacement: interaction.displacement,
            arc,
        })
    }

    /// Conditions every cluster's GPs and the new situation on `observed`;
    /// on failure every GP is back where it was.
    fn condition(&mut self, interaction: &Interaction, o: &Observed) -> Result<(), LearnError> {
        let n = self.observations;
        let outputs = outputs_of(self.representation);
        let baseline = &self.baselines[o.gait];
        let targets: Vec<f64> = outputs
            .clone()
            .map(|out| observation::distortion(out, o, baseline))
            .collect();
        let scales: Vec<f64> = outputs.map(|out| self.scales.of(out, o)).collect();
        let mut result = Ok(());
        'clusters: for gps in &mut self.clusters {
            for (k, gp) in gps.iter_mut().enumerate() {
                if let Err(e) = gp.observe_scaled(o.gait, &[targets[k]], scales[k]) {
                    result = Err(e.into());
                    break 'clusters;
                }
            }
        }
        if result.is_ok() {
            result = match &mut self.new_situation {
                NewSituation::Rte(rte) => rte.observe(interaction),
                NewSituation::Arc(arc) => arc.observe(
                    o.gait,
                    [targets[0], targets[1], targets[2]],
                    [scales[0], scales[1], scales[2]],
                ),
            };
        }
        if result.is_err() {
            for gp in self.clusters.iter_mut().flatten() {
                gp.truncate(n);
            }
        }
        result
    }
}

/// The mixture's first and second moments per gait (Eq. 58 and its
/// variance), and its mean turn.
struct Moments {
    mean: Vec<[f64; 2]>,
    second: Vec<[f64; 2]>,
    turn: Vec<f64>,
}

impl Moments {
    fn new(n: usize) -> Self {
        Self {
            mean: vec![[0.0; 2]; n],
            second: vec![[0.0; 2]; n],
            turn: vec![0.0; n],
        }
    }

    fn add(&mut self, i: usize, w: f64, p: Predicted) {
        for d in 0..2 {
            self.mean[i][d] += w * p.mean[d];
            self.second[i][d] += w * (p.variance[d] + p.mean[d] * p.mean[d]);
        }
        self.turn[i] += w * p.turn;
    }

    fn write(&self, table: &mut PredictionTable) {
        for i in 0..self.mean.len() {
            table.mean[i] = self.mean[i];
            for d in 0..2 {
                table.variance[i][d] =
                    (self.second[i][d] - self.mean[i][d] * self.mean[i][d]).max(0.0);
            }
            table.turn[i] = self.turn[i];
        }
    }
}

impl Learner for MixtureLearner {
    fn name(&self) -> &'static str {
        match self.representation {
            Representation::Displacement => "dpmm-xy",
            Representation::Arc => "dpmm-arc",
        }
    }

    fn reset(&mut self) {
        for gp in self.clusters.iter_mut().flatten() {
            gp.reset();
        }
        match &mut self.new_situation {
            NewSituation::Rte(rte) => rte.reset(),
            NewSituation::Arc(arc) => arc.reset(),
        }
        self.observations = 0;
        self.refresh()
            .expect("the prior's weights and means are finite");
    }

    fn observe(&mut self, interaction: &Interaction) -> Result<(), LearnError> {
        check_observation(interaction, self.table.len())?;
        if self.observations >= self.capacity {
            return Err(LearnError::Full(self.observations));
        }
        let o = self.observed(interaction)?;
        self.condition(interaction, &o)?;
        self.observations += 1;
        self.refresh()
    }

    fn predictions(&self) -> &PredictionTable {
        &self.table
    }

    fn observations(&self) -> usize {
        self.observations
    }
}

#[cfg(test)]
mod tests;
