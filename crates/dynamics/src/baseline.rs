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
