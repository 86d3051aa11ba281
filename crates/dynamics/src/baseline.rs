//! A gait's deployment baseline: what it does, on average, in the default
//! environment under the deployment's perturbation (issue 12, item 1).
//!
//! MAP-Elites evaluates each elite once, without perturbation (Sec. V-B), but
//! every deployment perturbs the motor targets, so a single noise-free draw
//! is a biased, noisy stand-in for "the outcome in default settings". The
//! baseline is the mean over several perturbed executions: the mean endpoint
//! and the arc fitted to the mean trajectory, with the endpoints' spread.
//! Every model's prior mean and every distortion (outcome - baseline) uses it.

use serde::{Deserialize, Serialize};

use crate::arc::ArcParams;

/// Perturbed executions per gait of the paper preset's baseline (issue 12:
/// "K times (default 8)").
pub const BASELINE_EVALUATIONS: u32 = 8;

/// One gait's deployment baseline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// Mean final displacement (dx, dy) over the executions, metres.
    pub displacement: [f64; 2],
    /// The arc fitted (Eq. 32-35) to the mean trajectory.
    pub arc: ArcParams,
    /// Loss of Eq. 33 of that fit, m^2.
    pub arc_fit_loss: f64,
    /// Standard deviation of dx and of dy over the executions, metres.
    pub spread: [f64; 2],
    /// Executions averaged.
    pub evaluations: u32,
}

impl Baseline {
    /// The baseline of one execution (no spread): for tests and for
    /// repertoires built by hand, where there is nothing to average.
    pub fn single(displacement: [f64; 2], arc: ArcParams, arc_fit_loss: f64) -> Self {
        Self {
            displacement,
            arc,
            arc_fit_loss,
            spread: [0.0; 2],
            evaluations: 1,
        }
    }

    /// The first non-finite or out-of-range field, if any.
    pub fn check(&self) -> Result<(), String> {
        let fields = [
            ("baseline dx", self.displacement[0]),
            ("baseline dy", self.displacement[1]),
            ("baseline v", self.arc.v),
            ("baseline omega", self.arc.omega),
            ("baseline phi", self.arc.phi),
            ("baseline arc fit loss", self.arc_fit_loss),
            ("baseline spread dx", self.spread[0]),
            ("baseline spread dy", self.spread[1]),
        ];
        if let Some((name, value)) = fields.iter().find(|(_, v)| !v.is_finite()) {
            return Err(format!("{name} is {value}"));
        }
        if self.evaluations == 0 {
            return Err("baseline averages no executions".into());
        }
        if self.spread.iter().any(|s| *s < 0.0) || self.arc.v < 0.0 {
            return Err("baseline spread or speed is negative".into());
        }
        Ok(())
    }
}

/// An execution variance below this fraction of the repertoire's median is
/// taken as this fraction: a spread measured from a few executions can be
/// near zero by chance.
pub const SPREAD_FLOOR: f64 = 0.25;

/// The relative noise of displacement output `k` (0 dx, 1 dy) of every gait
/// (a project choice; the paper has one noise for all gaits): its measured
/// execution variance (the baseline's spread squared, floored at
/// [`SPREAD_FLOOR`] of the median) over the repertoire's median, so that
/// sigma_n^2 D keeps the units of sigma_n^2. All 1 when no spread was
/// measured.
pub fn displacement_noise_scales(baselines: &[Baseline], k: usize) -> Vec<f64> {
    relative_variances(baselines.iter().map(|b| b.spread[k].powi(2)).collect())
}

/// The relative execution variance of every gait's end point (the dx and
/// dy variances summed, floored and over the median as in
/// [`displacement_noise_scales`]): Eq. 39's 2 sigma_eps^2 measured per gait.
/// The paper takes sigma_eps to be the same for every policy; this robot's
/// gaits differ tenfold in repeatability, and a gait that scatters its end
/// point scatters its fitted arc too, so the arc outputs' D (Eq. 43) is
/// Eq. 40's sensitivity term times this (a project choice).
pub fn endpoint_noise_scales(baselines: &[Baseline]) -> Vec<f64> {
    relative_variances(endpoint_variances(baselines))
}

/// The median over the repertoire of the end point's execution variance
/// (dx and dy summed): the unit of [`endpoint_noise_scales`] (the variance
/// of the gait whose scale is 1); 0 when none was measured.
pub fn median_endpoint_variance(baselines: &[Baseline]) -> f64 {
    crate::stats::median(&endpoint_variances(baselines)).unwrap_or(0.0)
}

fn endpoint_variances(baselines: &[Baseline]) -> Vec<f64> {
    baselines
        .iter()
        .map(|b| b.spread[0].powi(2) + b.spread[1].powi(2))
        .collect()
}

/// Each variance over the median, floored at [`SPREAD_FLOOR`]; all 1 when
/// the median is not positive (nothing measured).
fn relative_variances(variances: Vec<f64>) -> Vec<f64> {
    let m = crate::stats::median(&variances).unwrap_or(0.0);
    if !(m > 0.0 && m.is_finite()) {
        return vec![1.0; variances.len()];
    }
    variances
        .iter()
        .map(|v| v.max(SPREAD_FLOOR * m) / m)
        .collect()
}

/// The median over the repertoire of displacement output `k`'s execution
/// variance (a baseline's spread squared): the unit of
/// [`displacement_noise_scales`]; 0 when none was measured.
pub fn median_execution_variance(baselines: &[Baseline], k: usize) -> f64 {
    let var: Vec<f64> = baselines.iter().map(|b| b.spread[k].powi(2)).collect();
    crate::stats::median(&var).unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ArcParams;

    fn with_spread(dx: f64) -> Baseline {
        Baseline {
            spread: [dx, 0.1],
            evaluations: 8,
            ..Baseline::single([1.0, 0.0], ArcParams::new(0.25, 0.0, 0.0), 0.0)
        }
    }

    #[test]
    fn noise_scales_are_variances_over_their_median_floored() {
        let b: Vec<Baseline> = [0.1, 0.2, 0.4, 0.0].map(with_spread).to_vec();
        let s = displacement_noise_scales(&b, 0);
        // Variances 0.01, 0.04, 0.16, 0: median 0.025.
        let m = 0.025;
        assert!((s[0] - 0.01 / m).abs() < 1e-12, "{s:?}");
        assert!((s[2] - 0.16 / m).abs() < 1e-12, "{s:?}");
        assert!((s[3] - SPREAD_FLOOR).abs() < 1e-12, "{s:?}");
        // dy: every spread equal.
        assert!(
            displacement_noise_scales(&b, 1)
                .iter()
                .all(|v| (v - 1.0).abs() < 1e-12)
        );
    }

    #[test]
    fn without_measured_spreads_every_scale_is_one() {
        let b = vec![Baseline::single([1.0, 0.0], ArcParams::new(0.25, 0.0, 0.0), 0.0); 3];
        assert_eq!(displacement_noise_scales(&b, 0), vec![1.0; 3]);
        assert_eq!(endpoint_noise_scales(&b), vec![1.0; 3]);
    }

    #[test]
    fn endpoint_scales_sum_both_axes() {
        let b: Vec<Baseline> = [0.1, 0.2, 0.4].map(with_spread).to_vec();
        // Variances 0.01 + 0.01, 0.04 + 0.01, 0.16 + 0.01: median 0.05.
        let s = endpoint_noise_scales(&b);
        for (got, want) in s.iter().zip([0.02 / 0.05, 1.0, 0.17 / 0.05]) {
            assert!((got - want).abs() < 1e-12, "{s:?}");
        }
    }
}
