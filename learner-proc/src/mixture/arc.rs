//! What the arc mixture (`dpmm-arc`) adds: a component's arc turned into a
//! displacement (Eq. 37), and the arc RTE, the new-situation term that
//! models the same quantities as the clusters' GPs.

use dynamics::{ArcParams, Baseline, EXECUTION_DURATION};
use gp::{Kernel, KernelKind, MeanFunction, NoiseModel, OnlineConfig, OnlineGp, Points};

use dpmm::observation::execution_noise_variance;

use super::MixtureContext;
use crate::LearnError;
use crate::rte::RTE_LENGTH_SCALE;

/// A component's prediction for one gait in the displacement space the
/// planner works in: mean, variance per axis, and the path's turn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Predicted {
    pub mean: [f64; 2],
    pub variance: [f64; 2],
    pub turn: f64,
}

/// The displacement of a gait whose arc is its baseline's plus the
/// predicted distortion `mean` (variances `variance`), by Eq. 37.
///
/// The end point of the predicted arc is taken relative to the end point
/// of the baseline's arc and added to the baseline's measured displacement:
/// an arc fit does not pass exactly through a path's end (Eq. 33's loss), and
/// this keeps a zero distortion at the baseline the other models predict (a
/// project choice; the paper converts the arc alone). The variance follows
/// Eq. 38 (the arc's Jacobian), the turn is the predicted omega over the
/// execution.
pub(crate) fn arc_prediction(baseline: &Baseline, mean: [f64; 3], variance: [f64; 3]) -> Predicted {
    let b = baseline.arc;
    let arc = ArcParams::new(b.v + mean[0], b.omega + mean[1], b.phi + mean[2]);
    let (end, base_end) = (arc.endpoint(), b.endpoint());
    let jac = arc.position_jacobian(EXECUTION_DURATION);
    let axis = |a: usize| -> f64 { (0..3).map(|k| jac[k][a] * jac[k][a] * variance[k]).sum() };
    Predicted {
        mean: [
            baseline.displacement[0] + end[0] - base_end[0],
            baseline.displacement[1] + end[1] - base_end[1],
        ],
        variance: [axis(0), axis(1)],
        turn: arc.omega * EXECUTION_DURATION,
    }
}

/// RTE for arcs: the new-situation term of `dpmm-arc` (a project design;
/// the issue's: both sides of Eq. 53 must be densities of the same
/// quantities). Three GPs, one per arc parameter (v, omega, phi), of the
/// distortion from the gait's baseline arc (so the prior mean is the
/// baseline arc), over the gaits' simulated displacements as RTE, Matern
/// 1/2 with RTE's length scale, each with the signal variance of that
/// parameter's distortions over the prior environments and the noise it is
/// given (`dpmm-arc`: [`ARC_RTE_NOISE_FACTOR`] times what the gaits'
/// execution scatter implies), times the interaction's D (Eq. 43).
/// The arc RTE's noise in `dpmm-arc`, in units of the gaits' execution
/// scatter ([`ArcRte::scatter_noise`]): chosen by the rule RTE's length
/// scale and noise were chosen by, the evidence of the prior environments'
/// interactions (`cargo run --release -p learner-proc --example
/// arc_rte_evidence -- OFFLINE_DIR`), which reads only offline data: of x1
/// ... x512 it picks x32 on the paper preset's priors (log evidence -19,217
/// against -104,154 at x1) and on the quick preset's. Until 2026-12-22 the
/// scatter itself (x1) was used, kept after looking at Table I's dynamics
/// experiment, a test set (`docs/method.md`).
pub const ARC_RTE_NOISE_FACTOR: f64 = 32.0;

#[derive(Clone, Debug)]
pub struct ArcRte {
    gps: Vec<OnlineGp>,
}

impl ArcRte {
    /// The noise variance per arc parameter that `dpmm-arc` gives its arc
    /// RTE: what the execution scatter of the gaits of `baselines` implies
    /// (as RTE's is the end point's scatter); a hundredth of the signal
    /// variance when no scatter was measured (a hand-made repertoire).
    pub fn scatter_noise(baselines: &[Baseline], context: &MixtureContext) -> [f64; 3] {
        [0, 1, 2].map(|k| {
            let v = execution_noise_variance(baselines, 2 + k, &context.noise_epsilons);
            if v > 0.0 && v.is_finite() {
                v
            } else {
                0.01 * context.arc_distortion_variance[k]
            }
        })
    }

    /// The arc RTE over gaits of `baselines`, with per-parameter
    /// `signal_variance` and `noise_variance`, for `capacity` interactions.
    pub fn new(
        baselines: &[Baseline],
        signal_variance: [f64; 3],
        noise_variance: [f64; 3],
        capacity: usize,
    ) -> Result<Self, LearnError> {
        let rows: Vec<[f64; 2]> = baselines.iter().map(|b| b.displacement).collect();
        let candidates = Points::from_rows(&rows)?;
        let gps = (0..3)
            .map(|k| {
                let kernel = Kernel::isotropic(
                    KernelKind::Matern12,
                    2,
                    RTE_LENGTH_SCALE,
                    signal_variance[k],
                )?;
                let config = OnlineConfig::shared(
                    kernel,
                    NoiseModel::new(noise_variance[k])?,
                    vec![MeanFunction::zero()],
                    capacity,
                );
                OnlineGp::new(config, candidates.clone())
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { gps })
    }

    /// Observes gait `gait`'s arc distortion `distortion` with noise scales
    /// `scale` (one per parameter). On failure nothing is kept.
    pub fn observe(
        &mut self,
        gait: usize,
        distortion: [f64; 3],
        scale: [f64; 3],
    ) -> Result<(), LearnError> {
        let n = self.len();
        for k in 0..3 {
            if let Err(e) = self.gps[k].observe_scaled(gait, &[distortion[k]], scale[k]) {
                self.truncate(n);
                return Err(e.into());
            }
        }
        Ok(())
    }

    /// The running log marginal likelihood of the observed arc
    /// distortions, summed over the parameters (Eq. 53's new situation).
    pub fn log_marginal_likelihood(&self) -> f64 {
        (0..self.gps.len())
            .map(|k| self.log_marginal_likelihood_of(k))
            .sum()
    }

    /// The running log marginal likelihood of arc parameter `k`'s
    /// distortions (0 v, 1 omega, 2 phi; panics for another k, as indexing
    /// does).
    pub fn log_marginal_likelihood_of(&self, k: usize) -> f64 {
        self.gps[k].total_log_marginal_likelihood()
    }

    /// Every gait's prediction (`baselines[i]` is gait i's), through
    /// [`arc_prediction`].
    pub(crate) fn predictions(&self, baselines: &[Baseline]) -> Result<Vec<Predicted>, LearnError> {
        let mean = [
            self.gps[0].mean(0)?,
            self.gps[1].mean(0)?,
            self.gps[2].mean(0)?,
        ];
        let var = [
            self.gps[0].variance(),
            self.gps[1].variance(),
            self.gps[2].variance(),
        ];
        Ok(baselines
            .iter()
            .enumerate()
            .map(|(i, b)| {
                arc_prediction(
                    b,
                    [mean[0][i], mean[1][i], mean[2][i]],
                    [var[0][i], var[1][i], var[2][i]],
                )
            })
            .collect())
    }

    /// Interactions observed.
    pub fn len(&self) -> usize {
        self.gps[0].len()
    }

    /// Whether nothing was observed.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Keeps the first `n` interactions.
    pub fn truncate(&mut self, n: usize) {
        for gp in &mut self.gps {
            gp.truncate(n);
        }
    }

    /// Back to the prior.
    pub fn reset(&mut self) {
        for gp in &mut self.gps {
            gp.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_zero_distortion_predicts_the_baseline() {
        let arc = ArcParams::new(0.4, 0.2, 0.3);
        let b = Baseline::single([1.7, 0.6], arc, 0.01);
        let p = arc_prediction(&b, [0.0; 3], [0.0; 3]);
        assert!((p.mean[0] - 1.7).abs() < 1e-12 && (p.mean[1] - 0.6).abs() < 1e-12);
        assert_eq!(p.variance, [0.0, 0.0]);
        assert!((p.turn - 0.2 * EXECUTION_DURATION).abs() < 1e-12);
    }

    #[test]
    fn a_distortion_moves_the_end_point_along_the_arc() {
        // A straight arc along x at 0.5 m/s: its end at (2, 0) over 4 s.
        let arc = ArcParams::new(0.5, 1e-9, 0.0);
        let b = Baseline::single(arc.endpoint(), arc, 0.0);
        // Slower by 0.25 m/s: half as far. Turned by pi/2: along y.
        let slower = arc_prediction(&b, [-0.25, 0.0, 0.0], [0.0; 3]);
        assert!((slower.mean[0] - 1.0).abs() < 1e-6, "{slower:?}");
        let turned = arc_prediction(&b, [0.0, 0.0, std::f64::consts::FRAC_PI_2], [0.0; 3]);
        assert!(turned.mean[0].abs() < 1e-6 && (turned.mean[1] - 2.0).abs() < 1e-6);
        // The speed's variance shows along the motion only.
        let uncertain = arc_prediction(&b, [0.0; 3], [0.01, 0.0, 0.0]);
        assert!((uncertain.variance[0] - 0.16).abs() < 1e-6, "{uncertain:?}");
        assert!(uncertain.variance[1].abs() < 1e-9);
    }
}
