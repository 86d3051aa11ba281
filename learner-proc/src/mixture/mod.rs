//! The infinite mixture of GPs online (Sec. IV-E; Eq. 48, 52-53, 58), in the
//! displacement representation (`dpmm-xy`).
//!
//! Each cluster of the adaptation system is, per output (dx, dy), a GP over
//! the kept repertoire's coordinates X_d with the cluster's parameters:
//! prior mean X_d w (Eq. 31) for the distortion, Matern 3/2, noise. Every
//! interaction conditions every cluster's GPs on the observed distortion
//! (the O(n^2 + P n) online GP). The mixture weights (Eq. 53) are each
//! cluster's episode count times its running marginal likelihood, and the
//! new-situation term alpha times RTE's: both are densities of the observed
//! (dx, dy), the clusters' of the distortion (the observed displacement
//! less the gait's baseline, a shift), RTE's of the displacement itself.
//! Before any interaction the weights are Eq. 48's prior, n_j : alpha.
//! The prediction is the weighted mean of the components (Eq. 58), its
//! variance the mixture's; the path turn follows RTE's rule.

use dynamics::{AdaptationSystem, DistortionBasis, RepertoireId, Representation, content_id};
use gp::{
    Kernel, KernelKind, MeanFunction, NoiseModel, OnlineConfig, OnlineGp, Points,
    normalize_log_weights,
};

use crate::rte::{RteConfig, RteLearner};
use crate::{Interaction, LearnError, Learner, PredictionTable, check_observation};

/// What a mixture learner is built from.
#[derive(Clone, Debug)]
pub struct MixtureInputs {
    /// The adaptation system.
    pub system: AdaptationSystem,
    /// The distortion basis (the gaits' coordinates).
    pub basis: DistortionBasis,
}

/// `dpmm-xy`: the mixture over the system's clusters and RTE.
#[derive(Debug)]
pub struct MixtureLearner {
    /// Per cluster, one GP per output.
    clusters: Vec<[OnlineGp; 2]>,
    /// ln n_j, per cluster.
    ln_counts: Vec<f64>,
    ln_alpha: f64,
    rte: RteLearner,
    baselines: Vec<[f64; 2]>,
    table: PredictionTable,
    weights: Vec<f64>,
}

fn gp_error(e: gp::GpError) -> LearnError {
    LearnError::Gp(e)
}

impl MixtureLearner {
    /// The mixture of `inputs` over `repertoire` (the kept repertoire the
    /// system belongs to), for episodes of at most `capacity` interactions.
    pub fn new(
        repertoire: &dynamics::Repertoire,
        inputs: &MixtureInputs,
        capacity: usize,
    ) -> Result<Self, LearnError> {
        let system = &inputs.system;
        let refuse = |why: String| Err(LearnError::Repertoire(why));
        if system.representation != Representation::Displacement {
            return refuse(
                "the adaptation system models arcs; dpmm-xy needs a displacement one".into(),
            );
        }
        if system.kept_repertoire != RepertoireId::of(repertoire) {
            return refuse(format!(
                "the adaptation system belongs to repertoire {}, not {}",
                system.kept_repertoire,
                RepertoireId::of(repertoire)
            ));
        }
        if system.basis != content_id(&inputs.basis) {
            return refuse("the adaptation system was made with another basis".into());
        }
        let baselines = repertoire
            .baselines()
            .map_err(|e| LearnError::Repertoire(e.to_string()))?;
        let coords = &inputs.basis.displacement.coordinates;
        let candidates = |d: usize| -> Result<Points, LearnError> {
            let rows: Vec<&[f64]> = (0..repertoire.len()).map(|i| coords[d].row(i)).collect();
            Points::from_rows(&rows).map_err(gp_error)
        };
        let points = [candidates(0)?, candidates(1)?];
        // The clustering's noise model: sigma_n^2 times each gait's relative
        // execution variance (`dynamics::displacement_noise_scales`).
        let scales = [
            dynamics::displacement_noise_scales(&baselines, 0),
            dynamics::displacement_noise_scales(&baselines, 1),
        ];
        let mut clusters = Vec::with_capacity(system.clusters.len());
        for c in &system.clusters {
            let gps: Vec<OnlineGp> = (0..2)
                .map(|d| {
                    let p = &c.params[d];
                    let config = OnlineConfig {
                        kernel: Kernel::new(
                            KernelKind::Matern32,
                            p.length_scales.clone(),
                            p.signal_variance,
                        )?,
                        noise: NoiseModel::new(p.noise_variance)?,
                        jitter: gp::JitterPolicy::default(),
                        means: vec![MeanFunction::linear(p.weights.clone())],
                        capacity,
                        candidate_noise_scale: Some(scales[d].clone()),
                    };
                    OnlineGp::new(config, points[d].clone())
                })
                .collect::<Result<_, _>>()?;
            let [x, y]: [OnlineGp; 2] = gps.try_into().expect("two outputs");
            clusters.push([x, y]);
        }
        let rte = RteLearner::new(
            repertoire,
            RteConfig {
                capacity,
                ..RteConfig::default()
            },
        )?;
        let mut learner = Self {
            ln_counts: system
                .clusters
                .iter()
                .map(|c| f64::from(c.episodes.max(1)).ln())
                .collect(),
            ln_alpha: system.alpha.ln(),
            clusters,
            table: rte.predictions().clone(),
            rte,
            baselines: baselines.iter().map(|b| b.displacement).collect(),
            weights: Vec::new(),
        };
        learner.refresh()?;
        Ok(learner)
    }

    /// The mixture weights: one per cluster, then the new situation's.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    fn refresh(&mut self) -> Result<(), LearnError> {
        let mut log_w: Vec<f64> = self
            .clusters
            .iter()
            .zip(&self.ln_counts)
            .map(|(gps, ln_n)| {
                ln_n + gps[0].total_log_marginal_likelihood()
                    + gps[1].total_log_marginal_likelihood()
            })
            .collect();
        log_w.push(self.ln_alpha + self.rte.log_marginal_likelihood());
        // In place: log weights become probabilities.
        normalize_log_weights(&mut log_w)?;
        self.weights = log_w;
        let rte = self.rte.predictions();
        let n = self.baselines.len();
        let w_new = self.weights[self.clusters.len()];
        let mut mean = vec![[0.0; 2]; n];
        let mut second = vec![[0.0; 2]; n];
        for i in 0..n {
            for d in 0..2 {
                let m = rte.mean[i][d];
                mean[i][d] = w_new * m;
                second[i][d] = w_new * (rte.variance[i][d] + m * m);
            }
        }
        for (gps, &w) in self.clusters.iter().zip(&self.weights) {
            if w < 1e-12 {
                continue;
            }
            for (d, gp) in gps.iter().enumerate() {
                let mu = gp.mean(0)?;
                let var = gp.variance();
                for i in 0..n {
                    let m = self.baselines[i][d] + mu[i];
                    mean[i][d] += w * m;
                    second[i][d] += w * (var[i] + m * m);
                }
            }
        }
        for i in 0..n {
            self.table.mean[i] = mean[i];
            for d in 0..2 {
                self.table.variance[i][d] = (second[i][d] - mean[i][d] * mean[i][d]).max(0.0);
            }
        }
        self.table.turn.clone_from(&rte.turn);
        self.table.weights.clone_from(&self.weights);
        Ok(())
    }
}

impl Learner for MixtureLearner {
    fn name(&self) -> &'static str {
        "dpmm-xy"
    }

    fn reset(&mut self) {
        for gps in &mut self.clusters {
            for gp in gps.iter_mut() {
                gp.reset();
            }
        }
        self.rte.reset();
        self.refresh()
            .expect("the prior's weights and means are finite");
    }

    fn observe(&mut self, interaction: &Interaction) -> Result<(), LearnError> {
        check_observation(interaction, self.table.len())?;
        if self.rte.observations()
            >= self
                .clusters
                .first()
                .map_or(usize::MAX, |g| g[0].capacity())
        {
            return Err(LearnError::Full(self.rte.observations()));
        }
        let g = interaction.gait;
        for gps in &mut self.clusters {
            for (d, gp) in gps.iter_mut().enumerate() {
                gp.observe(g, &[interaction.displacement[d] - self.baselines[g][d]])?;
            }
        }
        self.rte.observe(interaction)?;
        self.refresh()
    }

    fn predictions(&self) -> &PredictionTable {
        &self.table
    }

    fn observations(&self) -> usize {
        self.rte.observations()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::{
        ArcParams, Baseline, ClusterModel, Gait, GpParams, Grid, OutputCoordinates, Repertoire,
        RepresentationBasis,
    };

    const GAITS: usize = 30;

    /// Gaits on a line; their 1-D coordinate is their index, scaled.
    fn setup() -> (Repertoire, MixtureInputs) {
        let grid = Grid::default();
        let gaits = (0..GAITS)
            .map(|i| {
                let d = [-4.4 + 0.3 * i as f64, 0.5];
                Gait {
                    genes: [0.5; 24],
                    cell: grid.cell_of(d).unwrap(),
                    fitness: 1.0,
                    displacement: d,
                    yaw_change: 0.0,
                    arc: ArcParams::new(0.5, 0.01, 0.0),
                    arc_fit_loss: 0.0,
                    lifespan_steps: 400,
                    electrical_cost: 1.0,
                    baseline: Some(Baseline::single(d, ArcParams::new(0.5, 0.01, 0.0), 0.0)),
                }
            })
            .collect();
        let repertoire = Repertoire::new(grid, gaits).unwrap();
        let coords = |name: &str| OutputCoordinates {
            output: name.into(),
            dims: 1,
            values: (0..GAITS).map(|i| i as f64 / 10.0 - 2.0).collect(),
        };
        let repr = |representation, names: &[&str]| RepresentationBasis {
            representation,
            size: 1,
            error_all: vec![],
            error_kept: vec![],
            size_all: 1,
            refinement_loss: vec![],
            coordinates: names.iter().map(|n| coords(n)).collect(),
        };
        let basis = DistortionBasis {
            repertoire: RepertoireId(1),
            distortions: 2,
            kept_repertoire: RepertoireId::of(&repertoire),
            kept: (0..GAITS as u32).collect(),
            gaits: GAITS as u32,
            error_threshold: 3.0,
            displacement: repr(Representation::Displacement, &["dx", "dy"]),
            arc: repr(Representation::Arc, &["v", "omega", "phi"]),
        };
        // Cluster 0 shifts dx by +0.5 x coordinate, cluster 1 by -0.5 x.
        let cluster = |episodes, w: f64| ClusterModel {
            episodes,
            interactions: 30,
            refitted: true,
            prior_sample: 0,
            params: vec![
                GpParams {
                    weights: vec![w],
                    length_scales: vec![1.0],
                    signal_variance: 0.01,
                    noise_variance: 0.01,
                },
                GpParams {
                    weights: vec![0.0],
                    length_scales: vec![1.0],
                    signal_variance: 0.01,
                    noise_variance: 0.01,
                },
            ],
        };
        let system = AdaptationSystem {
            version: 1,
            representation: Representation::Displacement,
            alpha: 1.0,
            kept_repertoire: RepertoireId::of(&repertoire),
            basis: content_id(&basis),
            priors: 0,
            large_threshold: 30,
            clusters: vec![cluster(3, 0.5), cluster(6, -0.5)],
            assignment: vec![],
            log_posterior: 0.0,
            sweeps: 0,
            seed: 0,
        };
        (repertoire, MixtureInputs { system, basis })
    }

    #[test]
    fn the_weights_start_at_the_crp_prior_and_follow_the_evidence() {
        let (repertoire, inputs) = setup();
        let mut m = MixtureLearner::new(&repertoire, &inputs, 32).unwrap();
        // Eq. 48: n_j / (n + alpha) and alpha / (n + alpha).
        let w = m.weights().to_vec();
        for (got, want) in w.iter().zip([0.3, 0.6, 0.1]) {
            assert!((got - want).abs() < 1e-12, "{w:?}");
        }
        // The robot is in cluster 0's situation.
        for g in [2, 7, 12, 17, 22, 28] {
            let x = g as f64 / 10.0 - 2.0;
            let b = repertoire.gaits()[g].baseline.unwrap().displacement;
            m.observe(&Interaction::displacement_only(g, [b[0] + 0.5 * x, b[1]]))
                .unwrap();
        }
        let w = m.weights();
        assert!(w[0] > 0.95, "{w:?}");
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // An unseen gait is predicted with cluster 0's distortion.
        let g = 5;
        let x = g as f64 / 10.0 - 2.0;
        let b = repertoire.gaits()[g].baseline.unwrap().displacement;
        let p = m.predictions().mean[g];
        assert!(
            (p[0] - (b[0] + 0.5 * x)).abs() < 0.1,
            "{p:?} vs {}",
            b[0] + 0.5 * x
        );
        // Reset: back to the prior.
        m.reset();
        assert!((m.weights()[1] - 0.6).abs() < 1e-12);
    }

    #[test]
    fn a_system_of_another_repertoire_is_refused() {
        let (repertoire, mut inputs) = setup();
        inputs.system.kept_repertoire = RepertoireId(99);
        let err = MixtureLearner::new(&repertoire, &inputs, 8).unwrap_err();
        assert!(err.to_string().contains("belongs to repertoire"), "{err}");
    }
}
