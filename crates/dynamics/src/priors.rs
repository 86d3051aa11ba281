//! The Monte Carlo prior samples (Sec. IV-D, V-D; Eq. 41-43): GP parameters
//! fitted by maximum likelihood in many random simulated environments, the
//! prior H of the Dirichlet-process mixture.

use serde::{Deserialize, Serialize};

use crate::arc::{ArcParams, NoiseEpsilons};
use crate::artifact::{Artifact, ArtifactKind};
use crate::environment::EnvironmentLabel;
use crate::episode::RepertoireId;
use crate::representation::Representation;

/// The parameters of one output's GP: mean `X_d w` (Eq. 31), Matern 3/2
/// with one length scale per basis dimension, signal variance and noise
/// variance (times Eq. 40's relative noise for arc, Eq. 43).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GpParams {
    /// Linear mean weights w_d, one per basis dimension.
    pub weights: Vec<f64>,
    /// Kernel length scales, one per basis dimension.
    pub length_scales: Vec<f64>,
    /// Kernel signal variance.
    pub signal_variance: f64,
    /// Noise variance sigma_n^2.
    pub noise_variance: f64,
}

impl GpParams {
    pub(crate) fn check(&self, dims: usize) -> Result<(), String> {
        if self.weights.len() != dims || self.length_scales.len() != dims {
            return Err(format!(
                "{} weights and {} length scales for {dims} dimensions",
                self.weights.len(),
                self.length_scales.len()
            ));
        }
        let positive = self
            .length_scales
            .iter()
            .chain([&self.signal_variance, &self.noise_variance])
            .all(|v| v.is_finite() && *v > 0.0);
        if !positive || self.weights.iter().any(|w| !w.is_finite()) {
            return Err(format!("non-finite or non-positive parameters {self:?}"));
        }
        Ok(())
    }
}

/// One interaction of a prior environment: a gait of the kept repertoire
/// executed once there.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PriorInteraction {
    /// Index into the kept repertoire.
    pub gait: u32,
    /// Observed final displacement, metres.
    pub displacement: [f64; 2],
    /// The arc fitted to the observed trajectory.
    pub arc: ArcParams,
}

/// One prior sample: an environment, its interactions and the parameters
/// fitted to them, per representation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PriorSample {
    /// Where the interactions were simulated (never read by the models).
    pub environment: EnvironmentLabel,
    /// The interactions the parameters were fitted to.
    pub interactions: Vec<PriorInteraction>,
    /// Parameters for dx and dy.
    pub displacement: Vec<GpParams>,
    /// Parameters for v, omega and phi.
    pub arc: Vec<GpParams>,
    /// Log marginal likelihood of the fit, per output, displacement then arc
    /// (of the fitted parameters, before the noise calibration).
    pub log_likelihood: Vec<f64>,
}

impl PriorSample {
    /// The parameters of `representation`, one per output.
    pub fn params(&self, representation: Representation) -> &[GpParams] {
        match representation {
            Representation::Displacement => &self.displacement,
            Representation::Arc => &self.arc,
        }
    }

    /// [`Self::params`], mutable.
    pub fn params_mut(&mut self, representation: Representation) -> &mut [GpParams] {
        match representation {
            Representation::Displacement => &mut self.displacement,
            Representation::Arc => &mut self.arc,
        }
    }
}

/// The prior samples of one distortion basis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PriorSamples {
    /// The distortion basis whose coordinates are the inputs
    /// ([`crate::artifact::content_id`]).
    pub basis: u64,
    /// The kept repertoire the gait indices refer to.
    pub kept_repertoire: RepertoireId,
    /// Seed of the environments, gait draws, executions and fits.
    pub seed: u64,
    /// Eq. 40's epsilons used for the arc noise (D of Eq. 43).
    pub noise_epsilons: NoiseEpsilons,
    /// Basis sizes (displacement, arc): the dimensions of the parameters.
    pub dims: [usize; 2],
    /// The samples.
    pub samples: Vec<PriorSample>,
    /// The factor each representation's fitted noise variances were
    /// multiplied by (displacement, arc): `offline::calibration`.
    pub noise_calibration: [f64; 2],
}

impl PriorSamples {
    /// The factor `representation`'s noise variances were calibrated by.
    pub fn noise_factor(&self, representation: Representation) -> f64 {
        noise_factor_of(&self.noise_calibration, representation)
    }
}

/// `representation`'s factor in a `noise_calibration` pair (displacement,
/// arc) such as [`PriorSamples::noise_calibration`].
pub fn noise_factor_of(calibration: &[f64; 2], representation: Representation) -> f64 {
    match representation {
        Representation::Displacement => calibration[0],
        Representation::Arc => calibration[1],
    }
}

impl Artifact for PriorSamples {
    const KIND: ArtifactKind = ArtifactKind::PriorSamples;
    /// Version 3: the fields of [`PriorSamples`] in order. Version 1 had
    /// no noise calibration; version 2 has the same fields, but its arc
    /// parameters were fitted under the earlier arc noise model (D without
    /// the gait's execution variance, no noise floor), which no longer
    /// matches the data sets the clustering builds, so it is refused and
    /// the priors stage runs again.
    const FORMAT_VERSION: u32 = 3;

    fn validate(&self) -> Result<(), String> {
        if !self
            .noise_calibration
            .iter()
            .all(|f| f.is_finite() && *f > 0.0)
        {
            return Err(format!(
                "noise calibration {:?} is not positive",
                self.noise_calibration
            ));
        }
        for (l, sample) in self.samples.iter().enumerate() {
            if sample.displacement.len() != 2 || sample.arc.len() != 3 {
                return Err(format!("sample {l}: wrong number of outputs"));
            }
            for p in &sample.displacement {
                p.check(self.dims[0])
                    .map_err(|r| format!("sample {l}: {r}"))?;
            }
            for p in &sample.arc {
                p.check(self.dims[1])
                    .map_err(|r| format!("sample {l}: {r}"))?;
            }
        }
        Ok(())
    }
}
