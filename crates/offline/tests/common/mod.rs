//! What the offline chain's integration tests share: a synthetic basis.

use dynamics::{
    DistortionBasis, OutputCoordinates, RepertoireId, Representation, RepresentationBasis,
};

/// A basis of `rows.len()` gaits whose every output (dx, dy; v, omega, phi)
/// has the coordinates `rows` (one row of `dims` per gait), all gaits kept.
pub fn synthetic_basis(rows: &[Vec<f64>], dims: usize) -> DistortionBasis {
    let coordinates = |name: &str| OutputCoordinates {
        output: name.into(),
        dims,
        values: rows.iter().flatten().copied().collect(),
    };
    let repr = |representation: Representation, names: &[&str]| RepresentationBasis {
        representation,
        size: dims,
        error_all: vec![],
        error_kept: vec![],
        size_all: dims,
        refinement_loss: vec![],
        coordinates: names.iter().map(|n| coordinates(n)).collect(),
    };
    let gaits = u32::try_from(rows.len()).expect("a test's gaits fit in u32");
    DistortionBasis {
        repertoire: RepertoireId(1),
        distortions: 2,
        kept_repertoire: RepertoireId(3),
        kept: (0..gaits).collect(),
        gaits,
        error_threshold: 3.0,
        displacement: repr(Representation::Displacement, &["dx", "dy"]),
        arc: repr(Representation::Arc, &["v", "omega", "phi"]),
    }
}
