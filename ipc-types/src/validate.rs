//! Checks a receiver runs on every message before it acts on it.
//!
//! A message from shared memory is untrusted input: another process wrote it,
//! possibly a dying one or a predecessor of a swap. Each check returns a
//! [`ValidationError`] describing what is wrong; none panics.

use crate::header::MessageHeader;
use crate::messages::{
    Command, GaitPrediction, Health, Interaction, MixtureWeightsHeader, PredictionTableHeader,
    ProcessRole, ProcessState, RobotState, TableVariance,
};

/// What a receiver expects of the messages it accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Expected {
    /// The receiver's robot.
    pub robot_id: u32,
    /// The current episode: messages of earlier episodes are stale.
    pub episode: u64,
    /// The earliest step of the current episode still of interest: messages
    /// for earlier steps are stale.
    pub min_step: u32,
    /// Gaits in the repertoire: valid gait indices are `0..gait_count`.
    pub gait_count: u32,
}

/// Why a received message is refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ValidationError {
    /// The message is about another robot.
    #[error("message for robot {got}, this is robot {expected}")]
    WrongRobot {
        /// The receiver's robot.
        expected: u32,
        /// The message's robot.
        got: u32,
    },
    /// The message belongs to an earlier episode, or an earlier step of this one.
    #[error(
        "stale message for episode {episode} step {step}; expected episode {expected_episode} from step {min_step}"
    )]
    Stale {
        /// The message's episode.
        episode: u64,
        /// The message's step.
        step: u32,
        /// The receiver's episode.
        expected_episode: u64,
        /// The receiver's earliest step of interest.
        min_step: u32,
    },
    /// A floating-point field is NaN or infinite.
    #[error("{field} is not finite ({value})")]
    NotFinite {
        /// Which field (for a table entry, its gait is in `UnknownGait` or the field name says so).
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A prediction's variance is negative.
    #[error("gait {gait}: negative variance {value}")]
    NegativeVariance {
        /// The gait whose prediction is wrong.
        gait: usize,
        /// The variance.
        value: f64,
    },
    /// A gait index outside the repertoire.
    #[error("unknown gait {gait}: the repertoire has {gait_count}")]
    UnknownGait {
        /// The index received.
        gait: u32,
        /// Gaits in the repertoire.
        gait_count: u32,
    },
    /// A prediction table whose length is not the repertoire's.
    #[error(
        "prediction table of {slice_len} entries (header says {header_count}), the repertoire has {gait_count}"
    )]
    TableLength {
        /// The slice's length.
        slice_len: usize,
        /// The header's `gait_count`.
        header_count: u32,
        /// Gaits in the repertoire.
        gait_count: u32,
    },
    /// A value outside the range it must lie in.
    #[error("{field} is {value}, outside {range}")]
    OutOfRange {
        /// Which value.
        field: &'static str,
        /// The value.
        value: f64,
        /// Where it must lie.
        range: &'static str,
    },
    /// A flag, enumeration or reserved field with a value it cannot have.
    #[error("{field} has the invalid value {value}")]
    InvalidValue {
        /// Which field.
        field: &'static str,
        /// Its wire value.
        value: u64,
    },
}

fn finite(field: &'static str, value: f64) -> Result<(), ValidationError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ValidationError::NotFinite { field, value })
    }
}

fn known_gait(gait: u32, expected: &Expected) -> Result<(), ValidationError> {
    if gait < expected.gait_count {
        Ok(())
    } else {
        Err(ValidationError::UnknownGait {
            gait,
            gait_count: expected.gait_count,
        })
    }
}

fn zero(field: &'static str, value: u64) -> Result<(), ValidationError> {
    if value == 0 {
        Ok(())
    } else {
        Err(ValidationError::InvalidValue { field, value })
    }
}

impl MessageHeader {
    /// Refuses another robot's message and a stale one (an earlier episode,
    /// or a step before `expected.min_step` of the current one). A later
    /// episode is accepted: the receiver is the one behind.
    pub fn validate(&self, expected: &Expected) -> Result<(), ValidationError> {
        if self.robot_id != expected.robot_id {
            return Err(ValidationError::WrongRobot {
                expected: expected.robot_id,
                got: self.robot_id,
            });
        }
        let stale = self.episode < expected.episode
            || (self.episode == expected.episode && self.step < expected.min_step);
        if stale {
            return Err(ValidationError::Stale {
                episode: self.episode,
                step: self.step,
                expected_episode: expected.episode,
                min_step: expected.min_step,
            });
        }
        Ok(())
    }
}

impl RobotState {
    /// Header checks, and a finite pose.
    pub fn validate(&self, expected: &Expected) -> Result<(), ValidationError> {
        self.header.validate(expected)?;
        finite("x", self.x)?;
        finite("y", self.y)?;
        finite("theta", self.theta)
    }
}

impl Interaction {
    /// Header checks, a known gait, finite motion, a 0/1 collision flag,
    /// zero reserved bytes.
    pub fn validate(&self, expected: &Expected) -> Result<(), ValidationError> {
        self.header.validate(expected)?;
        known_gait(self.gait, expected)?;
        finite("dx", self.dx)?;
        finite("dy", self.dy)?;
        finite("yaw_change", self.yaw_change)?;
        finite("arc_v", self.arc_v)?;
        finite("arc_omega", self.arc_omega)?;
        finite("arc_phi", self.arc_phi)?;
        if self.collided().is_none() {
            return Err(ValidationError::InvalidValue {
                field: "collided",
                value: u64::from(self.collided),
            });
        }
        // Reserved bytes are zero, so a later version can give them a
        // meaning that an old receiver does not silently misread.
        zero(
            "reserved",
            u64::from(u32::from_le_bytes([
                self.reserved[0],
                self.reserved[1],
                self.reserved[2],
                0,
            ])),
        )
    }
}

impl Command {
    /// Header checks and a known gait.
    pub fn validate(&self, expected: &Expected) -> Result<(), ValidationError> {
        self.header.validate(expected)?;
        known_gait(self.gait, expected)?;
        zero("reserved", u64::from(self.reserved))
    }
}

impl GaitPrediction {
    /// Finite values and non-negative variances; `gait` names the entry in errors.
    pub fn validate(&self, gait: usize) -> Result<(), ValidationError> {
        finite("mean_dx", self.mean_dx)?;
        finite("mean_dy", self.mean_dy)?;
        finite("var_dx", self.var_dx)?;
        finite("var_dy", self.var_dy)?;
        finite("turn", self.turn)?;
        for value in [self.var_dx, self.var_dy] {
            if value < 0.0 {
                return Err(ValidationError::NegativeVariance { gait, value });
            }
        }
        Ok(())
    }
}

impl PredictionTableHeader {
    /// Header checks, one entry per gait of the repertoire, every entry
    /// valid. Reads every entry: O(repertoire).
    pub fn validate(
        &self,
        entries: &[GaitPrediction],
        expected: &Expected,
    ) -> Result<(), ValidationError> {
        self.header.validate(expected)?;
        let matches_repertoire =
            entries.len() == expected.gait_count as usize && self.gait_count == expected.gait_count;
        if !matches_repertoire {
            return Err(ValidationError::TableLength {
                slice_len: entries.len(),
                header_count: self.gait_count,
                gait_count: expected.gait_count,
            });
        }
        if self.variance_kind().is_none() {
            return Err(ValidationError::InvalidValue {
                field: "table variance kind",
                value: u64::from(self.variance),
            });
        }
        zero("reserved", u64::from(self.reserved))?;
        entries
            .iter()
            .enumerate()
            .try_for_each(|(gait, entry)| entry.validate(gait))
    }

    /// What the entries' variances are (`None` for a kind this build does
    /// not know, which [`PredictionTableHeader::validate`] refuses).
    pub fn variance_kind(&self) -> Option<TableVariance> {
        TableVariance::from_u32(self.variance)
    }
}

/// How far the weights of a mixture may sum from 1 (rounding only).
pub const WEIGHT_SUM_TOLERANCE: f64 = 1e-6;

impl MixtureWeightsHeader {
    /// Header checks, at least one weight, every weight in [0, 1] and the
    /// sum 1 (within [`WEIGHT_SUM_TOLERANCE`]).
    pub fn validate(&self, weights: &[f64], expected: &Expected) -> Result<(), ValidationError> {
        self.header.validate(expected)?;
        if weights.is_empty() {
            return Err(ValidationError::InvalidValue {
                field: "mixture weight count",
                value: 0,
            });
        }
        for &w in weights {
            finite("mixture weight", w)?;
            if !(0.0..=1.0).contains(&w) {
                return Err(ValidationError::OutOfRange {
                    field: "mixture weight",
                    value: w,
                    range: "[0, 1]",
                });
            }
        }
        let sum: f64 = weights.iter().sum();
        if (sum - 1.0).abs() > WEIGHT_SUM_TOLERANCE {
            return Err(ValidationError::OutOfRange {
                field: "the mixture weights' sum",
                value: sum,
                range: "1 +- 1e-6",
            });
        }
        Ok(())
    }
}

impl Health {
    /// Header checks, a known role and state, a last step not after the current one.
    pub fn validate(&self, expected: &Expected) -> Result<(), ValidationError> {
        self.header.validate(expected)?;
        let role: Option<ProcessRole> = self.role();
        if role.is_none() {
            return Err(ValidationError::InvalidValue {
                field: "role",
                value: u64::from(self.role),
            });
        }
        let state: Option<ProcessState> = self.state();
        if state.is_none() {
            return Err(ValidationError::InvalidValue {
                field: "state",
                value: u64::from(self.state),
            });
        }
        if self.last_step > self.header.step {
            return Err(ValidationError::InvalidValue {
                field: "last_step",
                value: u64::from(self.last_step),
            });
        }
        Ok(())
    }
}
