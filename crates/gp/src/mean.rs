//! Prior mean functions: `m(x, i) = constant + table[i] + x . weights`.
//!
//! The three parts cover every mean in colearn: zero or a constant; a
//! per-point table (RTE: each gait's simulated outcome, looked up by the
//! point's table index); and a linear mean in the input coordinates,
//! `mu = X w` (Eq. 31), whose features are the GP inputs themselves. Parts
//! combine freely (e.g. a table plus a linear correction).

use serde::{Deserialize, Serialize};

use crate::error::{GpError, Result, check_finite, check_len};

/// A prior mean function (see the module documentation).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MeanFunction {
    /// Added everywhere.
    pub constant: f64,
    /// A value per table index (e.g. per candidate).
    pub table: Option<Vec<f64>>,
    /// Linear weights on the input coordinates (Eq. 31); `dim` of them.
    pub weights: Option<Vec<f64>>,
}

impl MeanFunction {
    /// The zero mean.
    pub fn zero() -> Self {
        Self::default()
    }

    /// A constant mean.
    pub fn constant(c: f64) -> Self {
        Self {
            constant: c,
            ..Self::default()
        }
    }

    /// A per-point table, looked up by each point's table index.
    pub fn table(values: Vec<f64>) -> Self {
        Self {
            table: Some(values),
            ..Self::default()
        }
    }

    /// A linear mean `x . w` (Eq. 31).
    pub fn linear(weights: Vec<f64>) -> Self {
        Self {
            weights: Some(weights),
            ..Self::default()
        }
    }

    /// Number of linear weights (0 without a linear part).
    pub fn n_weights(&self) -> usize {
        self.weights.as_ref().map_or(0, Vec::len)
    }

    /// True when the mean needs a table index for each point.
    pub fn uses_table(&self) -> bool {
        self.table.is_some()
    }

    /// Checks values are finite and the weights fit inputs of dimension `dim`.
    pub fn validate(&self, dim: usize) -> Result<()> {
        if !self.constant.is_finite() {
            return Err(GpError::NonFinite {
                what: "mean constant",
            });
        }
        if let Some(t) = &self.table {
            check_finite(t, "mean table")?;
        }
        if let Some(w) = &self.weights {
            check_len(w.len(), dim, "mean weights (one per input dimension)")?;
            check_finite(w, "mean weights")?;
        }
        Ok(())
    }

    /// `m(x, index)`. Errors if a table is used and `index` is missing or out
    /// of range. Assumes `validate` passed for `x.len()`.
    #[inline]
    pub fn value(&self, x: &[f64], index: Option<usize>) -> Result<f64> {
        let mut m = self.constant;
        if let Some(t) = &self.table {
            let i = index.ok_or(GpError::MissingTableIndex)?;
            m += *t.get(i).ok_or(GpError::IndexOutOfRange {
                index: i,
                len: t.len(),
            })?;
        }
        if let Some(w) = &self.weights {
            m += x.iter().zip(w).map(|(a, b)| a * b).sum::<f64>();
        }
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_add_up_and_table_needs_index() {
        let m = MeanFunction {
            constant: 1.0,
            table: Some(vec![10.0, 20.0]),
            weights: Some(vec![2.0, -1.0]),
        };
        m.validate(2).unwrap();
        assert_eq!(
            m.value(&[1.0, 3.0], Some(1)).unwrap(),
            1.0 + 20.0 + 2.0 - 3.0
        );
        assert_eq!(m.value(&[1.0, 3.0], None), Err(GpError::MissingTableIndex));
        assert!(m.value(&[1.0, 3.0], Some(2)).is_err());
        assert!(m.validate(3).is_err());
        assert!(MeanFunction::constant(f64::NAN).validate(1).is_err());
        assert_eq!(MeanFunction::zero().value(&[5.0], None).unwrap(), 0.0);
    }
}
