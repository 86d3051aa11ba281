//! Generalised-least-squares weights of a linear mean under a fixed kernel,
//! summed over independent data sets (Eq. 47):
//!
//! `w* = (sum_i X_i^T Sigma_i^{-1} X_i)^{-1} sum_i X_i^T Sigma_i^{-1} y_i`.
//!
//! The features `X_i` are the inputs of data set `i` (Eq. 31). Any constant
//! or table part of the model's mean is subtracted from the targets first,
//! and the model's own weights are ignored. With independent data sets
//! (episodes) the joint covariance is block diagonal, so the cost is linear
//! in the number of sets.

use crate::data::Dataset;
use crate::error::{GpError, Result};
use crate::likelihood::{GpModel, Workspace};
use crate::numerics::{
    Nalgebra, cholesky_buffer, solve_lower_in_place, solve_upper_transposed_in_place,
};

/// Eq. 47 (allocates a workspace).
pub fn gls_weights(model: &GpModel, data: &[Dataset]) -> Result<Vec<f64>> {
    gls_weights_with(model, data, &mut Workspace::new())
}

/// Eq. 47 using `ws` for scratch.
pub fn gls_weights_with(model: &GpModel, data: &[Dataset], ws: &mut Workspace) -> Result<Vec<f64>> {
    if data.is_empty() {
        return Err(GpError::Empty { what: "data sets" });
    }
    let q = model.dim();
    let mut a = vec![0.0; q * q];
    let mut b = vec![0.0; q];
    let mut z = Vec::new();
    for set in data {
        // ws.alpha = L^{-1} (y - constant - table), the weights left out.
        model.factorise_mean::<Nalgebra>(set, ws, false)?;
        let n = set.len();
        // Z = L^{-1} X, column by column (q columns of length n).
        z.resize(q * n, 0.0);
        let inputs = set.inputs();
        for c in 0..q {
            let col = &mut z[c * n..(c + 1) * n];
            for (i, v) in col.iter_mut().enumerate() {
                *v = inputs.row(i)[c];
            }
            solve_lower_in_place(&ws.l, n, col);
        }
        for r in 0..q {
            let zr = &z[r * n..(r + 1) * n];
            b[r] += crate::numerics::dot(zr, &ws.alpha[..n]);
            for c in r..q {
                a[r * q + c] += crate::numerics::dot(zr, &z[c * n..(c + 1) * n]);
            }
        }
    }
    crate::error::check_finite(&a, "GLS normal matrix")?;
    if !cholesky_buffer(&mut a, q) {
        return Err(GpError::NotPositiveDefinite { jitter: 0.0 });
    }
    solve_lower_in_place(&a, q, &mut b);
    solve_upper_transposed_in_place(&a, q, &mut b);
    Ok(b)
}
