//! The PCA transform of a basis into the gaits' coordinates (Eq. 28-30).
//!
//! Columns are scaled to unit root mean square without centring them:
//! centring would remove Eq. 21's constant column, so the linear mean X w
//! could no longer express a distortion shared by every gait. Then
//! Sigma = X^T X / N = U D U^T (Eq. 28-29) and the coordinates are
//! X U D^(-1/2) (Eq. 30): decorrelated, each with unit mean square, so
//! length-scale bounds mean the same in every dimension.

use nalgebra::DMatrix;

/// Eigenvalues below this fraction of the largest make the basis rank
/// deficient: its directions carry no information.
const RANK_TOLERANCE: f64 = 1e-12;

/// The whitened coordinates of `basis` (N x s), N x s.
pub fn whiten(basis: &DMatrix<f64>) -> Result<DMatrix<f64>, String> {
    let n = basis.nrows() as f64;
    if basis.nrows() < 2 || basis.ncols() == 0 {
        return Err(format!("a {}x{} basis", basis.nrows(), basis.ncols()));
    }
    if basis.iter().any(|v| !v.is_finite()) {
        return Err("non-finite basis".into());
    }
    let mut x = basis.clone();
    for mut col in x.column_iter_mut() {
        let rms = (col.norm_squared() / n).sqrt();
        if rms > 0.0 {
            col /= rms;
        }
    }
    let sigma = (x.transpose() * &x) / n;
    let eig = sigma.symmetric_eigen();
    let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let largest = eig.eigenvalues[order[0]];
    let s = x.ncols();
    let mut transform = DMatrix::zeros(s, s);
    for (c, &k) in order.iter().enumerate() {
        let lambda = eig.eigenvalues[k];
        if lambda.is_nan() || lambda <= RANK_TOLERANCE * largest {
            return Err(format!(
                "the basis has rank {c} < {s}: choose a smaller basis size"
            ));
        }
        let scale = lambda.sqrt().recip();
        for r in 0..s {
            transform[(r, c)] = eig.eigenvectors[(r, k)] * scale;
        }
    }
    Ok(x * transform)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordinates_are_decorrelated_with_unit_mean_square() {
        let basis = DMatrix::from_fn(50, 3, |i, j| {
            let t = i as f64 * 0.37;
            [t.sin() + 1.0, t.sin() + 0.3 * t.cos(), (2.0 * t).cos()][j]
        });
        let x = whiten(&basis).unwrap();
        let gram = (x.transpose() * &x) / 50.0;
        for r in 0..3 {
            for c in 0..3 {
                let want = if r == c { 1.0 } else { 0.0 };
                assert!((gram[(r, c)] - want).abs() < 1e-9, "{gram}");
            }
        }
    }

    #[test]
    fn a_rank_deficient_basis_is_refused() {
        let basis = DMatrix::from_fn(10, 2, |i, _| i as f64);
        assert!(whiten(&basis).is_err());
    }
}
