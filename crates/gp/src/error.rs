//! The crate's error type: every failure is an error value, never a NaN or a panic.

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GpError {
    /// An input, target or parameter was NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Which quantity held the bad value.
        what: &'static str,
    },
    /// Two lengths that must agree do not.
    #[error("dimension mismatch in {what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// Which quantity has the wrong length.
        what: &'static str,
        /// The length that was required.
        expected: usize,
        /// The length that was given.
        got: usize,
    },
    /// A parameter is outside its domain (e.g. a non-positive length scale).
    #[error("invalid {what}: {reason}")]
    InvalidParameter {
        /// Which parameter.
        what: &'static str,
        /// Why it is rejected.
        reason: String,
    },
    /// The covariance matrix stayed numerically singular after the jitter policy ran out.
    #[error("covariance matrix is not positive definite (last jitter tried: {jitter:e})")]
    NotPositiveDefinite {
        /// The largest diagonal jitter that was tried (absolute, same units as the kernel).
        jitter: f64,
    },
    /// The online model already holds as many observations as it was built for.
    #[error("online model is full: capacity is {capacity} observations")]
    CapacityExceeded {
        /// The capacity given at construction.
        capacity: usize,
    },
    /// An index into the candidate set or the mean table is out of range.
    #[error("index {index} out of range (length {len})")]
    IndexOutOfRange {
        /// The offending index.
        index: usize,
        /// The length of the indexed collection.
        len: usize,
    },
    /// The mean function holds a per-point table but the point has no table index.
    #[error("the mean function uses a per-point table but the point has no table index")]
    MissingTableIndex,
    /// A data set, point set or parameter list that must not be empty is empty.
    #[error("{what} is empty")]
    Empty {
        /// What is empty.
        what: &'static str,
    },
    /// Every restart of the optimiser failed.
    #[error("optimisation failed: {0}")]
    Optimisation(String),
}

/// Shorthand for `Result<T, GpError>`.
pub type Result<T> = std::result::Result<T, GpError>;

/// Errors unless every value is finite.
pub(crate) fn check_finite(values: &[f64], what: &'static str) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(GpError::NonFinite { what })
    }
}

/// Errors unless `value` is finite and strictly positive.
pub(crate) fn check_positive(value: f64, what: &'static str) -> Result<()> {
    if !value.is_finite() {
        return Err(GpError::NonFinite { what });
    }
    if value <= 0.0 {
        return Err(GpError::InvalidParameter {
            what,
            reason: format!("must be > 0, got {value}"),
        });
    }
    Ok(())
}

/// Errors unless `got == expected`.
pub(crate) fn check_len(got: usize, expected: usize, what: &'static str) -> Result<()> {
    if got == expected {
        Ok(())
    } else {
        Err(GpError::DimensionMismatch {
            what,
            expected,
            got,
        })
    }
}
