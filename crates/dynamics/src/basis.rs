//! The distortion basis and the gaits' coordinates (Sec. IV-A/B, V-C;
//! Eq. 23-31, 55): the input space of every model and the basis of its
//! linear prior mean.
//!
//! The numerics that compute it live in the `offline` crate; this is what
//! it produces, as every consumer (prior fitting, clustering, the mixture
//! learners) reads it.

use serde::{Deserialize, Serialize};

use crate::artifact::{Artifact, ArtifactKind};
use crate::episode::RepertoireId;
use crate::representation::Representation;

/// A gait's coordinates for one output d (one row of X_d, Eq. 31), for every
/// gait of the kept repertoire, row-major.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputCoordinates {
    /// The output's name (`dx`, `dy`, `v`, `omega`, `phi`).
    pub output: String,
    /// Coordinates per gait (the basis size s).
    pub dims: usize,
    /// `values[i * dims + k]`: gait `i`'s coordinate `k`.
    pub values: Vec<f64>,
}

impl OutputCoordinates {
    /// Gait `i`'s row of X_d.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.values[i * self.dims..(i + 1) * self.dims]
    }

    /// Gaits covered.
    pub fn len(&self) -> usize {
        self.values.len().checked_div(self.dims).unwrap_or(0)
    }

    /// Whether no gait is covered.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The basis of one representation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RepresentationBasis {
    /// Which representation.
    pub representation: Representation,
    /// The basis size chosen at the elbow of the kept gaits' error curve.
    pub size: usize,
    /// Mean squared endpoint error (m^2) against the basis size 1, 2, ...
    /// over every gait of the repertoire (Fig. 9).
    pub error_all: Vec<f64>,
    /// The same over the kept gaits, basis recomputed on them (Fig. 10).
    pub error_kept: Vec<f64>,
    /// The basis size at the elbow of `error_all` (the filter's size).
    pub size_all: usize,
    /// For arc: the mean loss of Eq. 55 at the start and the end of the
    /// gradient descent on the kept gaits (empty for displacement).
    pub refinement_loss: Vec<f64>,
    /// X_d for each output, over the kept gaits.
    pub coordinates: Vec<OutputCoordinates>,
}

/// The distortion basis: which gaits survived the error filter and their
/// coordinates in both representations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DistortionBasis {
    /// The repertoire the distortions were measured on.
    pub repertoire: RepertoireId,
    /// The distortion data it was computed from ([`crate::artifact::content_id`]).
    pub distortions: u64,
    /// The kept repertoire (the gaits at `kept`, in order), which every model
    /// shares.
    pub kept_repertoire: RepertoireId,
    /// Indices into the full repertoire of the kept gaits.
    pub kept: Vec<u32>,
    /// Gaits in the full repertoire.
    pub gaits: u32,
    /// A gait is dropped when its mean squared endpoint error over the
    /// environments exceeds this in either representation, m^2.
    pub error_threshold: f64,
    /// Displacement-based basis (outputs dx, dy).
    pub displacement: RepresentationBasis,
    /// Arc-based basis (outputs v, omega, phi).
    pub arc: RepresentationBasis,
}

impl DistortionBasis {
    /// The basis of `representation`.
    pub fn of(&self, representation: Representation) -> &RepresentationBasis {
        match representation {
            Representation::Displacement => &self.displacement,
            Representation::Arc => &self.arc,
        }
    }
}

impl Artifact for DistortionBasis {
    const KIND: ArtifactKind = ArtifactKind::DistortionBasis;
    /// Version 1: the fields of [`DistortionBasis`] in order.
    const FORMAT_VERSION: u32 = 1;

    fn validate(&self) -> Result<(), String> {
        for basis in [&self.displacement, &self.arc] {
            let outputs = basis.representation.dimension();
            if basis.coordinates.len() != outputs {
                return Err(format!(
                    "{:?} basis has {} outputs, expected {outputs}",
                    basis.representation,
                    basis.coordinates.len()
                ));
            }
            for c in &basis.coordinates {
                if c.dims != basis.size
                    || c.values.len() != c.dims * self.kept.len()
                    || c.values.iter().any(|v| !v.is_finite())
                {
                    return Err(format!(
                        "coordinates of {} are not {} finite values per kept gait",
                        c.output, basis.size
                    ));
                }
            }
        }
        if self.kept.iter().any(|&i| i >= self.gaits) {
            return Err("a kept gait index is outside the repertoire".into());
        }
        Ok(())
    }
}
