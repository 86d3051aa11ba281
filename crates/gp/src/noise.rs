//! Observation noise: one variance for all points (Eq. 2), optionally scaled
//! per point by the data set's noise scales (the diagonal `D` of Eq. 43).

use serde::{Deserialize, Serialize};

use crate::error::{Result, check_positive};

/// The noise model: point `i` has noise variance `variance * s_i`, where
/// `s_i` is the point's noise scale ([`crate::Dataset::with_noise_scale`],
/// or per candidate in [`crate::OnlineConfig`]), 1 when none is given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    /// `sigma_n^2`, > 0. Use a small value rather than 0 for noise-free data;
    /// see [`crate::JitterPolicy`] for what keeps that well posed.
    pub variance: f64,
}

impl NoiseModel {
    /// Noise with variance `variance`.
    pub fn new(variance: f64) -> Result<Self> {
        let n = Self { variance };
        n.validate()?;
        Ok(n)
    }

    /// Checks the variance is finite and positive.
    pub fn validate(&self) -> Result<()> {
        check_positive(self.variance, "noise variance")
    }

    /// Noise variance of a point with noise scale `scale` (Eq. 43).
    #[inline]
    pub fn variance_at(&self, scale: f64) -> f64 {
        self.variance * scale
    }
}
