//! The trajectory of one execution, as the simulator records it.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// One sample of a robot's planar trajectory during an execution.
///
/// `t` is the time in seconds since the start of the execution; `(x, y)` is the
/// torso position in metres in the start frame (x forward, y left). The first
/// sample of a trajectory is `(0, 0, 0)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    /// Seconds since the start of the execution.
    pub t: f64,
    /// Forward position in the start frame, metres.
    pub x: f64,
    /// Leftward position in the start frame, metres.
    pub y: f64,
}

impl TrajectoryPoint {
    /// The start of every trajectory.
    pub const ORIGIN: Self = Self {
        t: 0.0,
        x: 0.0,
        y: 0.0,
    };

    /// A sample at time `t` and position `(x, y)`.
    pub const fn new(t: f64, x: f64, y: f64) -> Self {
        Self { t, x, y }
    }
}

/// How far (metres, seconds) the first sample may be from `(0, 0, 0)` and still
/// count as the origin: absorbs rounding in the simulator's frame change.
pub const ORIGIN_TOLERANCE: f64 = 1e-9;

/// The fewest samples a trajectory may have: the origin plus two more, the
/// least that pins down a circle through the origin (Eq. 32).
pub const MIN_TRAJECTORY_POINTS: usize = 3;

/// Why a trajectory cannot be used.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum TrajectoryError {
    /// Fewer samples than [`MIN_TRAJECTORY_POINTS`].
    #[error("trajectory has {found} samples; at least {MIN_TRAJECTORY_POINTS} are needed")]
    TooFewPoints {
        /// Number of samples given.
        found: usize,
    },
    /// A sample has a NaN or infinite coordinate or time.
    #[error("trajectory sample {index} is not finite: t {t}, x {x}, y {y}")]
    NonFinite {
        /// Index of the offending sample.
        index: usize,
        /// Its time.
        t: f64,
        /// Its x.
        x: f64,
        /// Its y.
        y: f64,
    },
    /// The first sample is not `(0, 0, 0)`.
    #[error("trajectory must start at t 0, (0, 0); it starts at t {t}, ({x}, {y})")]
    NotStartingAtOrigin {
        /// Time of the first sample.
        t: f64,
        /// x of the first sample.
        x: f64,
        /// y of the first sample.
        y: f64,
    },
    /// Times are not strictly increasing.
    #[error("trajectory time does not increase at sample {index}: {previous} then {t}")]
    TimeNotIncreasing {
        /// Index of the offending sample.
        index: usize,
        /// Time of the sample before it.
        previous: f64,
        /// Its time.
        t: f64,
    },
}

/// Checks that `points` is a usable trajectory: enough samples, all finite,
/// starting at the origin, with strictly increasing times.
pub fn validate_trajectory(points: &[TrajectoryPoint]) -> Result<(), TrajectoryError> {
    if points.len() < MIN_TRAJECTORY_POINTS {
        return Err(TrajectoryError::TooFewPoints {
            found: points.len(),
        });
    }
    for (index, p) in points.iter().enumerate() {
        if !(p.t.is_finite() && p.x.is_finite() && p.y.is_finite()) {
            return Err(TrajectoryError::NonFinite {
                index,
                t: p.t,
                x: p.x,
                y: p.y,
            });
        }
    }
    let first = points[0];
    if first.t.abs() > ORIGIN_TOLERANCE
        || first.x.abs() > ORIGIN_TOLERANCE
        || first.y.abs() > ORIGIN_TOLERANCE
    {
        return Err(TrajectoryError::NotStartingAtOrigin {
            t: first.t,
            x: first.x,
            y: first.y,
        });
    }
    for (index, pair) in points.windows(2).enumerate() {
        if pair[1].t <= pair[0].t {
            return Err(TrajectoryError::TimeNotIncreasing {
                index: index + 1,
                previous: pair[0].t,
                t: pair[1].t,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line() -> Vec<TrajectoryPoint> {
        (0..5)
            .map(|i| TrajectoryPoint::new(i as f64 * 0.1, i as f64 * 0.05, 0.0))
            .collect()
    }

    #[test]
    fn accepts_a_plain_trajectory() {
        assert_eq!(validate_trajectory(&line()), Ok(()));
    }

    #[test]
    fn rejects_bad_trajectories() {
        assert!(matches!(
            validate_trajectory(&line()[..2]),
            Err(TrajectoryError::TooFewPoints { found: 2 })
        ));
        let mut nan = line();
        nan[3].y = f64::NAN;
        assert!(matches!(
            validate_trajectory(&nan),
            Err(TrajectoryError::NonFinite { index: 3, .. })
        ));
        let mut inf = line();
        inf[2].t = f64::INFINITY;
        assert!(matches!(
            validate_trajectory(&inf),
            Err(TrajectoryError::NonFinite { index: 2, .. })
        ));
        let mut shifted = line();
        shifted[0].x = 0.01;
        assert!(matches!(
            validate_trajectory(&shifted),
            Err(TrajectoryError::NotStartingAtOrigin { .. })
        ));
        let mut repeated = line();
        repeated[3].t = repeated[2].t;
        assert!(matches!(
            validate_trajectory(&repeated),
            Err(TrajectoryError::TimeNotIncreasing { index: 3, .. })
        ));
    }
}
