//! What the models see of an interaction: the distortion of each output
//! (outcome minus the gait's baseline, angles wrapped) at the gait's
//! coordinates X_d, with Eq. 43's noise scale for the arc outputs.
//!
//! Outputs are numbered across both representations: 0 dx, 1 dy (the
//! displacement representation), 2 v, 3 omega, 4 phi (arc).

use std::ops::Range;

use dynamics::{
    ArcParams, Baseline, DistortionBasis, EXECUTION_DURATION, EpisodeInteraction, GpParams,
    NoiseEpsilons, PriorInteraction, Representation, stats, wrap_angle,
};
use gp::{Dataset, GpModel, Kernel, KernelKind, MeanFunction, NoiseModel, Points};

use crate::{Result, gp_error};

/// Outputs of both representations.
pub const OUTPUTS: usize = 5;

/// The kernel of every prior sample and cluster (Sec. V-D: "Matern 3/2
/// fits better to our data").
pub const KERNEL: KernelKind = KernelKind::Matern32;

/// The outputs of `representation`.
pub fn outputs_of(representation: Representation) -> Range<usize> {
    match representation {
        Representation::Displacement => 0..2,
        Representation::Arc => 2..5,
    }
}

/// The representation of output `output` and its index within it.
pub fn split_output(output: usize) -> (Representation, usize) {
    if output < 2 {
        (Representation::Displacement, output)
    } else {
        (Representation::Arc, output - 2)
    }
}

/// One interaction as the models see it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observed {
    /// Index into the kept repertoire.
    pub gait: usize,
    /// Observed final displacement.
    pub displacement: [f64; 2],
    /// The arc fitted to the observed trajectory.
    pub arc: ArcParams,
}

impl From<&PriorInteraction> for Observed {
    fn from(i: &PriorInteraction) -> Self {
        Self {
            gait: i.gait as usize,
            displacement: i.displacement,
            arc: i.arc,
        }
    }
}

impl From<&EpisodeInteraction> for Observed {
    fn from(i: &EpisodeInteraction) -> Self {
        Self {
            gait: i.gait as usize,
            displacement: i.displacement,
            arc: i.arc,
        }
    }
}

/// The distortion of output `output` of `observed` against `baseline`.
pub fn distortion(output: usize, observed: &Observed, baseline: &Baseline) -> f64 {
    match output {
        0 => observed.displacement[0] - baseline.displacement[0],
        1 => observed.displacement[1] - baseline.displacement[1],
        2 => observed.arc.v - baseline.arc.v,
        3 => observed.arc.omega - baseline.arc.omega,
        _ => wrap_angle(observed.arc.phi - baseline.arc.phi),
    }
}

/// The coordinates of output `output` for `gaits`.
pub fn inputs(basis: &DistortionBasis, output: usize, gaits: &[usize]) -> Result<Points> {
    let (repr, k) = split_output(output);
    let coords = &basis.of(repr).coordinates[k];
    if let Some(&g) = gaits.iter().find(|&&g| g >= coords.len()) {
        return Err(crate::DpmmError::Invalid(format!(
            "gait {g} is outside the basis's {} gaits",
            coords.len()
        )));
    }
    let rows: Vec<&[f64]> = gaits.iter().map(|&g| coords.row(g)).collect();
    Points::from_rows(&rows).map_err(gp_error(format!("inputs of {}", coords.output)))
}

/// The median of Eq. 40's relative noise of arc parameter `k` over the
/// repertoire's baselines: the fixed unit of D, so that sigma_n^2 means the
/// same in every environment and episode (1 if there is none).
pub fn arc_noise_median(baselines: &[Baseline], k: usize, eps: &NoiseEpsilons) -> f64 {
    let raw: Vec<f64> = baselines
        .iter()
        .map(|b| relative_noise(&b.arc, k, eps))
        .collect();
    stats::median(&raw)
        .filter(|m| m.is_finite() && *m > 0.0)
        .unwrap_or(1.0)
}

/// The noise variance sigma_n^2 of output `output` that the gaits' measured
/// execution scatter implies, in the units of that output's D (a project
/// choice; the paper fits the noise freely, which on 32-64 points lets an
/// ARD kernel interpolate them and the noise reach its lower bound).
///
/// Displacement: the median execution variance of that axis. Arc: Eq. 39
/// with Eq. 40's assumption: each parameter's term S_k sigma_k^2 is the same
/// share of the end point's 2 sigma_eps^2, so sigma_k^2 = (2/3) sigma_eps^2
/// / (S_k + eps_k), which at a gait of median sensitivity and median
/// end-point scatter (D = 1) is (2/3) sigma_eps^2 times
/// [`arc_noise_median`], with 2 sigma_eps^2 that gait's end-point variance
/// ([`dynamics::median_endpoint_variance`]). 0 when no scatter was
/// measured.
pub fn execution_noise_variance(baselines: &[Baseline], output: usize, eps: &NoiseEpsilons) -> f64 {
    match split_output(output) {
        (Representation::Displacement, k) => dynamics::median_execution_variance(baselines, k),
        (Representation::Arc, k) => {
            let per_axis = 0.5 * dynamics::median_endpoint_variance(baselines);
            2.0 / 3.0 * per_axis * arc_noise_median(baselines, k, eps)
        }
    }
}

/// Eq. 40's relative noise of arc parameter `k` (0 v, 1 omega, 2 phi).
fn relative_noise(arc: &ArcParams, k: usize, eps: &NoiseEpsilons) -> f64 {
    let r = arc.relative_noise(EXECUTION_DURATION, eps);
    [r.v, r.omega, r.phi][k]
}

/// The relative noise scale D of every interaction (Eq. 43), per output:
/// for displacement the gait's measured execution variance over the
/// repertoire's median ([`dynamics::displacement_noise_scales`]); for arc
/// Eq. 40's sensitivity term of the observed arc over its median on the
/// repertoire's baselines (a fixed unit, so sigma_n^2 keeps its units) times
/// the gait's end-point execution variance
/// ([`dynamics::endpoint_noise_scales`]). One rule for the prior fits, the
/// clustering and the online mixture (which computes it once).
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseScales {
    displacement: [Vec<f64>; 2],
    endpoint: Vec<f64>,
    arc_median: [f64; 3],
    eps: NoiseEpsilons,
}

impl NoiseScales {
    /// The scales of a repertoire with `baselines`, Eq. 40's epsilons `eps`.
    pub fn new(baselines: &[Baseline], eps: &NoiseEpsilons) -> Self {
        Self {
            displacement: [0, 1].map(|k| dynamics::displacement_noise_scales(baselines, k)),
            endpoint: dynamics::endpoint_noise_scales(baselines),
            arc_median: [0, 1, 2].map(|k| arc_noise_median(baselines, k, eps)),
            eps: *eps,
        }
    }

    /// These scales with D = 1 for every gait's displacement: the paper's
    /// sigma_n^2 I ("the same for all policies", Sec. IV-D). Only for the
    /// offline evidence that decides between the two (`docs/method.md`
    /// item 2; `offline`'s `noise_scales_evidence` example).
    pub fn with_uniform_displacement(mut self) -> Self {
        for d in &mut self.displacement {
            d.fill(1.0);
        }
        self
    }

    /// These scales with the arc's D Eq. 40's relative noise alone (one
    /// sigma_eps for every policy, as the paper has it), without the gait's
    /// end-point execution variance. Only for the offline evidence
    /// (`docs/method.md` item 4).
    pub fn without_endpoint_factor(mut self) -> Self {
        self.endpoint.fill(1.0);
        self
    }

    /// These scales with the arc's unit the median of Eq. 40's relative
    /// noise over `observed` (one group's interactions: an episode's, or a
    /// prior environment's) instead of over the repertoire's baselines:
    /// the unit before commit c52b6a2. Only for the offline evidence that
    /// decides between the two (`docs/method.md` item 19; `offline`'s
    /// `clustering_evidence` example). An empty group keeps the repertoire's.
    pub fn with_arc_unit_of(mut self, observed: &[Observed]) -> Self {
        if !observed.is_empty() {
            for k in 0..3 {
                let raw: Vec<f64> = observed
                    .iter()
                    .map(|o| relative_noise(&o.arc, k, &self.eps))
                    .collect();
                if let Some(m) = stats::median(&raw).filter(|m| m.is_finite() && *m > 0.0) {
                    self.arc_median[k] = m;
                }
            }
        }
        self
    }

    /// The arc's unit per parameter (v, omega, phi): the median relative
    /// noise that D is measured in.
    pub fn arc_unit(&self) -> [f64; 3] {
        self.arc_median
    }

    /// D of output `output` for `observed` (whose gait must be covered).
    pub fn of(&self, output: usize, observed: &Observed) -> f64 {
        let g = observed.gait;
        match split_output(output) {
            (Representation::Displacement, k) => self.displacement[k][g],
            (Representation::Arc, k) => {
                relative_noise(&observed.arc, k, &self.eps) / self.arc_median[k] * self.endpoint[g]
            }
        }
    }
}

/// The data set of output `output` of a group of interactions (one
/// environment's, one episode's): the distortions at the gaits'
/// coordinates, with each interaction's noise scale ([`NoiseScales`]).
pub fn dataset(
    basis: &DistortionBasis,
    baselines: &[Baseline],
    observed: &[Observed],
    output: usize,
    eps: &NoiseEpsilons,
) -> Result<Dataset> {
    dataset_with(
        basis,
        baselines,
        &NoiseScales::new(baselines, eps),
        observed,
        output,
    )
}

/// [`dataset`] with the repertoire's noise scales computed once.
pub fn dataset_with(
    basis: &DistortionBasis,
    baselines: &[Baseline],
    scales: &NoiseScales,
    observed: &[Observed],
    output: usize,
) -> Result<Dataset> {
    if let Some(o) = observed.iter().find(|o| o.gait >= baselines.len()) {
        return Err(crate::DpmmError::Invalid(format!(
            "gait {} is outside the repertoire's {} gaits",
            o.gait,
            baselines.len()
        )));
    }
    let gaits: Vec<usize> = observed.iter().map(|o| o.gait).collect();
    let targets = observed
        .iter()
        .map(|o| distortion(output, o, &baselines[o.gait]))
        .collect();
    let what = format!("data set of output {output}");
    let scale = observed.iter().map(|o| scales.of(output, o)).collect();
    Dataset::new(inputs(basis, output, &gaits)?, targets)
        .and_then(|d| d.with_noise_scale(scale))
        .map_err(gp_error(what))
}

/// The GP of one output with parameters `params`: mean X_d w (Eq. 31),
/// [`KERNEL`] with one length scale per dimension, noise sigma_n^2.
pub fn model(params: &GpParams) -> Result<GpModel> {
    let what = "GP of a parameter set";
    GpModel::new(
        Kernel::new(KERNEL, params.length_scales.clone(), params.signal_variance)
            .map_err(gp_error(what))?,
        MeanFunction::linear(params.weights.clone()),
        NoiseModel::new(params.noise_variance).map_err(gp_error(what))?,
    )
    .map_err(gp_error(what))
}

/// The parameters of a fitted or refitted model.
pub fn params_of(model: &GpModel) -> GpParams {
    GpParams {
        weights: model
            .mean
            .weights
            .clone()
            .unwrap_or_else(|| vec![0.0; model.dim()]),
        length_scales: model.kernel.length_scales.clone(),
        signal_variance: model.kernel.signal_variance,
        noise_variance: model.noise.variance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn baseline(spread: [f64; 2], v: f64) -> Baseline {
        Baseline {
            spread,
            evaluations: 8,
            ..Baseline::single([v * 4.0, 0.0], ArcParams::new(v, 0.01, 0.0), 0.0)
        }
    }

    #[test]
    fn the_execution_noise_follows_the_measured_scatter() {
        let eps = NoiseEpsilons::default();
        // dx spreads 0.1, 0.2, 0.3; dy 0.3, 0.1, 0.2: the median of the
        // summed variances (0.1) is not the sum of the medians (0.08).
        let b: Vec<Baseline> = [(0.1, 0.3), (0.2, 0.1), (0.3, 0.2)]
            .iter()
            .zip([0.1, 0.2, 0.3])
            .map(|(&(x, y), v)| baseline([x, y], v))
            .collect();
        assert!((execution_noise_variance(&b, 0, &eps) - 0.04).abs() < 1e-12);
        assert!((execution_noise_variance(&b, 1, &eps) - 0.04).abs() < 1e-12);
        // Arc: (2/3) of half the median end-point variance (0.01 + 0.09,
        // 0.04 + 0.01, 0.09 + 0.04: median 0.1), in units of D.
        for k in 0..3 {
            let want = 2.0 / 3.0 * 0.05 * arc_noise_median(&b, k, &eps);
            let got = execution_noise_variance(&b, 2 + k, &eps);
            assert!((got - want).abs() < 1e-12 * want, "{got} vs {want}");
        }
        // Twice the scatter, four times the noise.
        let wide: Vec<Baseline> = b
            .iter()
            .map(|x| Baseline {
                spread: x.spread.map(|s| 2.0 * s),
                ..*x
            })
            .collect();
        let ratio =
            execution_noise_variance(&wide, 4, &eps) / execution_noise_variance(&b, 4, &eps);
        assert!((ratio - 4.0).abs() < 1e-9, "{ratio}");
    }

    /// Three gaits whose spreads and speeds differ.
    fn three_gaits() -> Vec<Baseline> {
        [(0.1, 0.3), (0.2, 0.1), (0.4, 0.2)]
            .iter()
            .zip([0.1, 0.2, 0.3])
            .map(|(&(x, y), v)| baseline([x, y], v))
            .collect()
    }

    #[test]
    fn the_papers_variants_drop_the_per_gait_factors_and_nothing_else() {
        let eps = NoiseEpsilons::default();
        let b = three_gaits();
        let full = NoiseScales::new(&b, &eps);
        let observed = |gait: usize| Observed {
            gait,
            displacement: [0.5, 0.1],
            arc: ArcParams::new(0.12, 0.05, 0.1),
        };
        let uniform = full.clone().with_uniform_displacement();
        let eq40 = full.clone().without_endpoint_factor();
        let endpoint = dynamics::endpoint_noise_scales(&b);
        for (g, factor) in endpoint.iter().enumerate() {
            let o = observed(g);
            for output in 0..2 {
                assert_eq!(uniform.of(output, &o), 1.0);
                assert_eq!(eq40.of(output, &o), full.of(output, &o));
            }
            for output in 2..OUTPUTS {
                assert_eq!(uniform.of(output, &o), full.of(output, &o));
                let want = full.of(output, &o) / factor;
                assert!((eq40.of(output, &o) - want).abs() <= 1e-12 * want);
            }
        }
        // The gaits' spreads differ, so the method's D does too.
        assert_ne!(full.of(0, &observed(0)), full.of(0, &observed(2)));
    }

    #[test]
    fn a_groups_own_arc_unit_is_the_median_of_its_relative_noise() {
        let eps = NoiseEpsilons::default();
        let b = three_gaits();
        let full = NoiseScales::new(&b, &eps);
        let group: Vec<Observed> = [0.05, 0.3, 0.12]
            .iter()
            .enumerate()
            .map(|(gait, &v)| Observed {
                gait,
                displacement: [0.5, 0.1],
                arc: ArcParams::new(v, 0.05, 0.1),
            })
            .collect();
        let own = full.clone().with_arc_unit_of(&group);
        for k in 0..3 {
            let raw: Vec<f64> = group
                .iter()
                .map(|o| relative_noise(&o.arc, k, &eps))
                .collect();
            let want = stats::median(&raw).unwrap();
            assert!((own.arc_unit()[k] - want).abs() <= 1e-12 * want, "{k}");
            // D in the group's unit is D in the repertoire's times the ratio
            // of the units; displacement is untouched.
            for o in &group {
                let ratio = full.arc_unit()[k] / own.arc_unit()[k];
                let want = full.of(2 + k, o) * ratio;
                assert!((own.of(2 + k, o) - want).abs() <= 1e-12 * want);
                assert_eq!(own.of(0, o), full.of(0, o));
            }
        }
        // The group's relative noise differs from the baselines', so the
        // units differ; an empty group keeps the repertoire's.
        assert_ne!(own.arc_unit(), full.arc_unit());
        assert_eq!(full.clone().with_arc_unit_of(&[]), full);
    }
}
