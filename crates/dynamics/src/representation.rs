//! Dynamics representations (Sec. IV-C, V-C): what an execution's outcome is
//! measured as, and distortions = outcome - baseline.
//!
//! - Displacement-based: the final (dx, dy) in the start frame.
//! - Arc-based: (v, omega, phi) of the fitted arc; the distortion of phi is
//!   wrapped into (-pi, pi] (Sec. V-C: 330 deg against a 30 deg baseline is a
//!   distortion of -60 deg, not 300 deg).
//!
//! The baseline of a gait is its outcome in the default environment, recorded
//! during MAP-Elites (Sec. V-B).

use crate::arc::{ArcParams, EXECUTION_DURATION, wrap_angle};
use serde::{Deserialize, Serialize};
use std::fmt;
use thiserror::Error;

/// A displacement distortion: outcome minus baseline of (dx, dy), metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DisplacementDistortion {
    /// Change of the forward displacement.
    pub dx: f64,
    /// Change of the leftward displacement.
    pub dy: f64,
}

impl DisplacementDistortion {
    /// `outcome - baseline`.
    pub fn between(outcome: [f64; 2], baseline: [f64; 2]) -> Self {
        Self {
            dx: outcome[0] - baseline[0],
            dy: outcome[1] - baseline[1],
        }
    }

    /// The outcome this distortion gives from `baseline`.
    pub fn apply(&self, baseline: [f64; 2]) -> [f64; 2] {
        [baseline[0] + self.dx, baseline[1] + self.dy]
    }
}

/// An arc distortion: outcome minus baseline of (v, omega, phi), with the
/// phi difference wrapped into (-pi, pi].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArcDistortion {
    /// Change of the tangential speed, m/s.
    pub dv: f64,
    /// Change of the angular velocity, rad/s.
    pub domega: f64,
    /// Change of the direction, radians in (-pi, pi].
    pub dphi: f64,
}

impl ArcDistortion {
    /// `outcome - baseline`, phi wrapped.
    pub fn between(outcome: &ArcParams, baseline: &ArcParams) -> Self {
        Self {
            dv: outcome.v - baseline.v,
            domega: outcome.omega - baseline.omega,
            dphi: wrap_angle(outcome.phi - baseline.phi),
        }
    }

    /// The arc this distortion gives from `baseline` (phi wrapped). v and omega
    /// are added as they are: a prediction may need clamping by its user.
    pub fn apply(&self, baseline: &ArcParams) -> ArcParams {
        ArcParams::new(
            baseline.v + self.dv,
            baseline.omega + self.domega,
            wrap_angle(baseline.phi + self.dphi),
        )
    }
}

/// Which representation a model works in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Representation {
    /// (dx, dy).
    Displacement,
    /// (v, omega, phi).
    Arc,
}

/// Number of components of the displacement representation.
pub const DISPLACEMENT_DIMENSION: usize = 2;
/// Number of components of the arc representation.
pub const ARC_DIMENSION: usize = 3;
/// Index of phi, the angular component, in an arc vector.
pub const ARC_PHI_INDEX: usize = 2;

/// A vector given to a [`Representation`] has the wrong number of components.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
#[error("{representation} vectors have {expected} components, got {found}")]
pub struct WrongDimension {
    /// The representation.
    pub representation: Representation,
    /// Its dimension.
    pub expected: usize,
    /// The length given.
    pub found: usize,
}

impl fmt::Display for Representation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Displacement => "displacement",
            Self::Arc => "arc",
        })
    }
}

impl Representation {
    /// Both representations.
    pub const ALL: [Self; 2] = [Self::Displacement, Self::Arc];

    /// Its short name in reports, file names and command lines (`xy` or
    /// `arc`).
    pub const fn short_name(self) -> &'static str {
        match self {
            Self::Displacement => "xy",
            Self::Arc => "arc",
        }
    }

    /// Number of components.
    pub const fn dimension(self) -> usize {
        match self {
            Self::Displacement => DISPLACEMENT_DIMENSION,
            Self::Arc => ARC_DIMENSION,
        }
    }

    /// Names of the components, in order.
    pub const fn component_names(self) -> &'static [&'static str] {
        match self {
            Self::Displacement => &["dx", "dy"],
            Self::Arc => &["v", "omega", "phi"],
        }
    }

    /// Whether component `index` is an angle (its differences wrap).
    pub const fn is_angular(self, index: usize) -> bool {
        matches!(self, Self::Arc) && index == ARC_PHI_INDEX
    }

    /// The outcome vector of an execution in this representation.
    pub fn outcome(self, displacement: [f64; 2], arc: &ArcParams) -> Vec<f64> {
        match self {
            Self::Displacement => displacement.to_vec(),
            Self::Arc => vec![arc.v, arc.omega, arc.phi],
        }
    }

    fn check(self, values: &[f64]) -> Result<(), WrongDimension> {
        if values.len() == self.dimension() {
            Ok(())
        } else {
            Err(WrongDimension {
                representation: self,
                expected: self.dimension(),
                found: values.len(),
            })
        }
    }

    /// `outcome - baseline`, angular components wrapped into (-pi, pi].
    pub fn distortion(self, outcome: &[f64], baseline: &[f64]) -> Result<Vec<f64>, WrongDimension> {
        self.check(outcome)?;
        self.check(baseline)?;
        Ok(outcome
            .iter()
            .zip(baseline)
            .enumerate()
            .map(|(i, (o, b))| {
                if self.is_angular(i) {
                    wrap_angle(o - b)
                } else {
                    o - b
                }
            })
            .collect())
    }

    /// `baseline + distortion`, angular components wrapped into (-pi, pi].
    pub fn apply_distortion(
        self,
        baseline: &[f64],
        distortion: &[f64],
    ) -> Result<Vec<f64>, WrongDimension> {
        self.check(baseline)?;
        self.check(distortion)?;
        Ok(baseline
            .iter()
            .zip(distortion)
            .enumerate()
            .map(|(i, (b, d))| {
                if self.is_angular(i) {
                    wrap_angle(b + d)
                } else {
                    b + d
                }
            })
            .collect())
    }

    /// The final displacement an outcome vector stands for: itself for
    /// displacement, Eq. 37 at `duration` for arc.
    pub fn to_displacement(
        self,
        values: &[f64],
        duration: f64,
    ) -> Result<[f64; 2], WrongDimension> {
        self.check(values)?;
        Ok(match self {
            Self::Displacement => [values[0], values[1]],
            Self::Arc => ArcParams::new(values[0], values[1], values[2]).position_at(duration),
        })
    }

    /// [`Self::to_displacement`] at the standard execution duration.
    pub fn to_endpoint(self, values: &[f64]) -> Result<[f64; 2], WrongDimension> {
        self.to_displacement(values, EXECUTION_DURATION)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn displacement_distortion_round_trips() {
        let d = DisplacementDistortion::between([1.0, -2.0], [0.5, 0.5]);
        assert_eq!(d, DisplacementDistortion { dx: 0.5, dy: -2.5 });
        assert_eq!(d.apply([0.5, 0.5]), [1.0, -2.0]);
    }

    #[test]
    fn arc_distortion_wraps_phi() {
        let baseline = ArcParams::new(0.5, 0.2, 30f64.to_radians());
        let outcome = ArcParams::new(0.4, 0.3, 330f64.to_radians());
        let d = ArcDistortion::between(&outcome, &baseline);
        assert_relative_eq!(d.dv, -0.1, epsilon = 1e-12);
        assert_relative_eq!(d.domega, 0.1, epsilon = 1e-12);
        assert_relative_eq!(d.dphi, -60f64.to_radians(), epsilon = 1e-12);
        let back = d.apply(&baseline);
        assert_relative_eq!(back.v, outcome.v, epsilon = 1e-12);
        assert_relative_eq!(back.omega, outcome.omega, epsilon = 1e-12);
        assert_relative_eq!(back.phi, wrap_angle(outcome.phi), epsilon = 1e-12);
        // Across the +-180 deg seam.
        let d = ArcDistortion::between(
            &ArcParams::new(1.0, 0.1, (-170f64).to_radians()),
            &ArcParams::new(1.0, 0.1, 170f64.to_radians()),
        );
        assert_relative_eq!(d.dphi, 20f64.to_radians(), epsilon = 1e-12);
    }

    #[test]
    fn vector_forms_agree_with_typed_forms() {
        let baseline = ArcParams::new(0.5, 0.2, 3.0);
        let outcome = ArcParams::new(0.6, -0.1, -3.0);
        let r = Representation::Arc;
        let d = r
            .distortion(
                &r.outcome([0.0; 2], &outcome),
                &r.outcome([0.0; 2], &baseline),
            )
            .unwrap();
        let typed = ArcDistortion::between(&outcome, &baseline);
        assert_relative_eq!(d[0], typed.dv);
        assert_relative_eq!(d[1], typed.domega);
        assert_relative_eq!(d[2], typed.dphi);
        let back = r
            .apply_distortion(&r.outcome([0.0; 2], &baseline), &d)
            .unwrap();
        assert_relative_eq!(back[2], outcome.phi, epsilon = 1e-12);
        let end = r.to_endpoint(&back).unwrap();
        let expected = outcome.endpoint();
        assert_relative_eq!(end[0], expected[0], epsilon = 1e-12);
        assert_relative_eq!(end[1], expected[1], epsilon = 1e-12);

        let x = Representation::Displacement;
        assert_eq!(
            x.distortion(&[1.0, 2.0], &[3.0, 5.0]).unwrap(),
            vec![-2.0, -3.0]
        );
        assert_eq!(x.to_endpoint(&[1.0, 2.0]).unwrap(), [1.0, 2.0]);
        assert!(!x.is_angular(1) && r.is_angular(2) && !r.is_angular(1));
    }

    #[test]
    fn wrong_length_is_an_error() {
        let e = Representation::Arc
            .distortion(&[1.0, 2.0], &[1.0, 2.0, 3.0])
            .unwrap_err();
        assert_eq!(e.expected, 3);
        assert_eq!(e.found, 2);
        assert!(e.to_string().contains("arc vectors have 3 components"));
        assert!(Representation::Displacement.to_endpoint(&[1.0]).is_err());
    }
}
