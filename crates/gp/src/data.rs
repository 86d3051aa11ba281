//! Plain data: point sets (row-major, validated once) and training data sets.

use serde::{Deserialize, Serialize};

use crate::error::{GpError, Result, check_finite, check_len, check_positive};

/// A set of points in `dim` dimensions, stored row-major (point `i` is
/// `data[i*dim .. (i+1)*dim]`). Every coordinate is finite (checked on
/// construction), so the hot paths never re-validate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawPoints")]
pub struct Points {
    dim: usize,
    data: Vec<f64>,
}

impl Points {
    /// Wraps row-major `data` holding `data.len() / dim` points.
    pub fn new(dim: usize, data: Vec<f64>) -> Result<Self> {
        if dim == 0 {
            return Err(GpError::Empty {
                what: "point dimension",
            });
        }
        if !data.len().is_multiple_of(dim) {
            return Err(GpError::DimensionMismatch {
                what: "row-major point data (length must be a multiple of dim)",
                expected: data.len().div_ceil(dim) * dim,
                got: data.len(),
            });
        }
        check_finite(&data, "point coordinates")?;
        Ok(Self { dim, data })
    }

    /// Builds a point set from rows that must all have the same length.
    pub fn from_rows<R: AsRef<[f64]>>(rows: &[R]) -> Result<Self> {
        let dim = rows.first().map_or(0, |r| r.as_ref().len());
        let mut data = Vec::with_capacity(rows.len() * dim);
        for r in rows {
            check_len(r.as_ref().len(), dim, "point row")?;
            data.extend_from_slice(r.as_ref());
        }
        Self::new(dim, data)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.data.len() / self.dim
    }

    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Dimension of every point.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Point `i` (panics if out of range, like slice indexing; see [`Self::get`]).
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Point `i`, or `None` if out of range.
    pub fn get(&self, i: usize) -> Option<&[f64]> {
        (i < self.len()).then(|| self.row(i))
    }

    /// The row-major coordinates.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// The points at `indices`, in that order (repeats allowed).
    pub fn select(&self, indices: &[usize]) -> Result<Self> {
        let mut data = Vec::with_capacity(indices.len() * self.dim);
        for &i in indices {
            if i >= self.len() {
                return Err(GpError::IndexOutOfRange {
                    index: i,
                    len: self.len(),
                });
            }
            data.extend_from_slice(self.row(i));
        }
        Ok(Self {
            dim: self.dim,
            data,
        })
    }
}

/// One training set for one output: inputs, targets, and optionally
///
/// - a table index per point, used by a [`crate::MeanFunction`] holding a
///   per-point table (e.g. the candidate index of each observed gait);
/// - a noise scale per point: point `i` has noise variance
///   `noise.variance * noise_scale[i]` (the diagonal `D` of Eq. 43).
///   Without it every scale is 1 (Eq. 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawDataset")]
pub struct Dataset {
    inputs: Points,
    targets: Vec<f64>,
    table_index: Option<Vec<usize>>,
    noise_scale: Option<Vec<f64>>,
}

impl Dataset {
    /// Pairs inputs with finite targets (one per point, at least one point).
    pub fn new(inputs: Points, targets: Vec<f64>) -> Result<Self> {
        if inputs.is_empty() {
            return Err(GpError::Empty { what: "data set" });
        }
        check_len(targets.len(), inputs.len(), "targets")?;
        check_finite(&targets, "targets")?;
        Ok(Self {
            inputs,
            targets,
            table_index: None,
            noise_scale: None,
        })
    }

    /// Attaches a mean-table index to every point.
    pub fn with_table_index(mut self, index: Vec<usize>) -> Result<Self> {
        check_len(index.len(), self.len(), "table index")?;
        self.table_index = Some(index);
        Ok(self)
    }

    /// Attaches a positive, finite noise scale to every point (Eq. 43).
    pub fn with_noise_scale(mut self, scale: Vec<f64>) -> Result<Self> {
        check_len(scale.len(), self.len(), "noise scale")?;
        for &s in &scale {
            check_positive(s, "noise scale")?;
        }
        self.noise_scale = Some(scale);
        Ok(self)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.targets.len()
    }

    /// Always false: a data set holds at least one point.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// The inputs.
    pub fn inputs(&self) -> &Points {
        &self.inputs
    }

    /// The targets.
    pub fn targets(&self) -> &[f64] {
        &self.targets
    }

    /// The mean-table index of each point, if any.
    pub fn table_index(&self) -> Option<&[usize]> {
        self.table_index.as_deref()
    }

    /// The noise scale of each point, if any.
    pub fn noise_scale(&self) -> Option<&[f64]> {
        self.noise_scale.as_deref()
    }

    /// Noise scale of point `i` (1 without per-point scales).
    #[inline]
    pub(crate) fn scale_at(&self, i: usize) -> f64 {
        self.noise_scale.as_ref().map_or(1.0, |s| s[i])
    }

    /// Table index of point `i`, if any.
    #[inline]
    pub(crate) fn index_at(&self, i: usize) -> Option<usize> {
        self.table_index.as_ref().map(|t| t[i])
    }
}

/// Unvalidated mirror of [`Points`]: deserialisation goes through the
/// validating constructor.
#[derive(Deserialize)]
struct RawPoints {
    dim: usize,
    data: Vec<f64>,
}

impl TryFrom<RawPoints> for Points {
    type Error = GpError;
    fn try_from(r: RawPoints) -> Result<Self> {
        Self::new(r.dim, r.data)
    }
}

/// Unvalidated mirror of [`Dataset`].
#[derive(Deserialize)]
struct RawDataset {
    inputs: Points,
    targets: Vec<f64>,
    table_index: Option<Vec<usize>>,
    noise_scale: Option<Vec<f64>>,
}

impl TryFrom<RawDataset> for Dataset {
    type Error = GpError;
    fn try_from(r: RawDataset) -> Result<Self> {
        let mut d = Self::new(r.inputs, r.targets)?;
        if let Some(t) = r.table_index {
            d = d.with_table_index(t)?;
        }
        if let Some(s) = r.noise_scale {
            d = d.with_noise_scale(s)?;
        }
        Ok(d)
    }
}
