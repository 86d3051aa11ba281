//! The distortion basis (Sec. IV-A, V-C; Eq. 23-25, 55), the error filter
//! and the basis recomputed on the kept gaits.
//!
//! For each output d the distortions of the N gaits in the n basis
//! environments form A_d (N x n). Its right singular vectors U (the
//! eigenvectors of A^T A, Eq. 24) give the rank-s reconstruction
//! A U_s U_s^T and the basis A_d U_s (Eq. 25 prints its operands in the
//! wrong order; the basis vectors are A U D^(-1/2), the same directions).
//! The arc parameters are reconstructed as A U P (Eq. 55), with U and P
//! refined by gradient descent on the mean squared distance between the
//! Eq. 37 endpoint of (baseline + reconstruction) and the measured endpoint,
//! starting from the SVD (U, U^T).
//!
//! The basis size s is chosen at the elbow of the error curve by the rule of
//! [`elbow`]; a gait whose mean squared endpoint error over the environments
//! exceeds the threshold in either representation is dropped, and the basis
//! is recomputed on the rest (Fig. 10).

use dynamics::{
    ArcParams, Baseline, DistortionBasis, DistortionData, EXECUTION_DURATION, OutputCoordinates,
    Repertoire, RepertoireId, Representation, RepresentationBasis, wrap_angle,
};
use nalgebra::DMatrix;

use crate::error::{OfflineError, Result};
use crate::pca;

/// Sec. V-C: "we filter out the policies with squared errors larger than 3".
pub const ERROR_THRESHOLD: f64 = 3.0;
/// Sec. V-C: "We then ran the gradient descent for 2000 iterations".
pub const REFINE_ITERATIONS: usize = 2000;
/// Sec. V-C: "with a learning rate of 0.0005" (on the mean loss).
pub const REFINE_LEARNING_RATE: f64 = 0.0005;
/// Largest basis size on the error curves (Fig. 9 and 10); the elbow is
/// chosen among 1..=this (and at most the number of environments).
pub const MAX_BASIS_SIZE: usize = 10;

/// How to compute the basis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BasisSettings {
    /// Largest basis size considered.
    pub max_size: usize,
    /// The error filter's threshold, m^2.
    pub error_threshold: f64,
    /// Gradient-descent iterations of the arc refinement.
    pub refine_iterations: usize,
    /// Its learning rate.
    pub learning_rate: f64,
    /// Threads (the error curves are computed in parallel over sizes).
    pub threads: usize,
}

impl Default for BasisSettings {
    fn default() -> Self {
        Self {
            max_size: MAX_BASIS_SIZE,
            error_threshold: ERROR_THRESHOLD,
            refine_iterations: REFINE_ITERATIONS,
            learning_rate: REFINE_LEARNING_RATE,
            threads: 1,
        }
    }
}

/// The elbow of a decreasing error curve `curve[k]` (basis size k + 1), by
/// the Kneedle rule: with sizes and errors each scaled to [0, 1], the size
/// whose point lies farthest below the chord from the first point to the
/// last. A flat or straight curve gives 1. Documented choice: the paper says only
/// "elbow method [42]".
pub fn elbow(curve: &[f64]) -> usize {
    let k = curve.len();
    if k < 3 {
        return 1;
    }
    let (lo, hi) = curve
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &c| {
            (l.min(c), h.max(c))
        });
    if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
        return 1;
    }
    let below_chord = |i: usize| {
        let x = i as f64 / (k - 1) as f64;
        let y = (curve[i] - lo) / (hi - lo);
        (1.0 - x) - y
    };
    // A straight line has no elbow: every point is on the chord (to rounding).
    (0..k)
        .max_by(|&a, &b| below_chord(a).total_cmp(&below_chord(b)))
        .filter(|&i| below_chord(i) > 1e-9)
        .map_or(1, |i| i + 1)
}

/// The distortion matrices of a set of gaits (rows) over the environments.
struct Matrices {
    /// dx, dy distortions.
    xy: [DMatrix<f64>; 2],
    /// v, omega, phi distortions (phi wrapped).
    arc: [DMatrix<f64>; 3],
    /// Baseline arcs of the rows.
    base_arc: Vec<ArcParams>,
    /// Baseline displacement of the rows.
    base_xy: Vec<[f64; 2]>,
    /// Measured endpoints, `measured[i * n + j]`.
    measured: Vec<[f64; 2]>,
}

impl Matrices {
    fn new(baselines: &[Baseline], data: &DistortionData, rows: &[usize]) -> Self {
        let (n_rows, n) = (rows.len(), data.outcomes.len());
        let at =
            |f: &dyn Fn(usize, usize) -> f64| DMatrix::from_fn(n_rows, n, |r, j| f(rows[r], j));
        let o = |i: usize, j: usize| &data.outcomes[j][i];
        Self {
            xy: [
                at(&|i, j| o(i, j).displacement[0] - baselines[i].displacement[0]),
                at(&|i, j| o(i, j).displacement[1] - baselines[i].displacement[1]),
            ],
            arc: [
                at(&|i, j| o(i, j).arc.v - baselines[i].arc.v),
                at(&|i, j| o(i, j).arc.omega - baselines[i].arc.omega),
                at(&|i, j| wrap_angle(o(i, j).arc.phi - baselines[i].arc.phi)),
            ],
            base_arc: rows.iter().map(|&i| baselines[i].arc).collect(),
            base_xy: rows.iter().map(|&i| baselines[i].displacement).collect(),
            measured: rows
                .iter()
                .flat_map(|&i| (0..n).map(move |j| o(i, j).displacement))
                .collect(),
        }
    }

    fn rows(&self) -> usize {
        self.xy[0].nrows()
    }

    fn envs(&self) -> usize {
        self.xy[0].ncols()
    }
}

/// The right singular vectors of `a`, by decreasing singular value: the
/// eigenvectors of A^T A (Eq. 24).
fn right_singular_vectors(a: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = (a.transpose() * a).symmetric_eigen();
    let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
    order.sort_by(|&x, &y| eig.eigenvalues[y].total_cmp(&eig.eigenvalues[x]));
    DMatrix::from_fn(a.ncols(), a.ncols(), |r, c| eig.eigenvectors[(r, order[c])])
}

/// Per-gait mean squared endpoint error of the rank-`s` displacement
/// reconstruction (the distortion error is the endpoint error, the baseline
/// being common).
fn xy_errors(m: &Matrices, u: &[DMatrix<f64>; 2], s: usize) -> Vec<f64> {
    let n = m.envs() as f64;
    let residual = |d: usize| {
        let us = u[d].columns(0, s);
        &m.xy[d] - (&m.xy[d] * us) * us.transpose()
    };
    let (rx, ry) = (residual(0), residual(1));
    (0..m.rows())
        .map(|i| (rx.row(i).norm_squared() + ry.row(i).norm_squared()) / n)
        .collect()
}

/// An arc basis: U (n x s) and P (s x n) for each of v, omega, phi (Eq. 55).
#[derive(Clone)]
struct ArcBasis {
    u: [DMatrix<f64>; 3],
    p: [DMatrix<f64>; 3],
}

impl ArcBasis {
    /// The SVD start: U the first `s` right singular vectors, P = U^T.
    fn from_svd(svd: &[DMatrix<f64>; 3], s: usize) -> Self {
        let u = svd.clone().map(|v| v.columns(0, s).into_owned());
        let p = u.clone().map(|u| u.transpose());
        Self { u, p }
    }

    /// The reconstructed distortions A U P of each parameter.
    fn reconstruct(&self, m: &Matrices) -> [DMatrix<f64>; 3] {
        std::array::from_fn(|k| (&m.arc[k] * &self.u[k]) * &self.p[k])
    }
}

/// The reconstructed endpoint of row `i`, environment `j`.
fn arc_at(m: &Matrices, recon: &[DMatrix<f64>; 3], i: usize, j: usize) -> ArcParams {
    let b = m.base_arc[i];
    ArcParams::new(
        b.v + recon[0][(i, j)],
        b.omega + recon[1][(i, j)],
        b.phi + recon[2][(i, j)],
    )
}

/// Per-gait mean squared endpoint error of an arc reconstruction.
fn arc_errors(m: &Matrices, basis: &ArcBasis) -> Vec<f64> {
    let recon = basis.reconstruct(m);
    let n = m.envs();
    (0..m.rows())
        .map(|i| {
            (0..n)
                .map(|j| {
                    let e = arc_at(m, &recon, i, j).endpoint();
                    let t = m.measured[i * n + j];
                    (e[0] - t[0]).powi(2) + (e[1] - t[1]).powi(2)
                })
                .sum::<f64>()
                / n as f64
        })
        .collect()
}

/// The mean error; 0 for none (no gait kept).
fn mean(v: &[f64]) -> f64 {
    dynamics::stats::mean(v).unwrap_or(0.0)
}

/// Gradient descent on Eq. 55's mean squared endpoint distance; returns the
/// refined basis and the loss before and after.
fn refine(m: &Matrices, start: ArcBasis, iterations: usize, rate: f64) -> (ArcBasis, [f64; 2]) {
    let (rows, n) = (m.rows(), m.envs());
    let scale = 2.0 / (rows * n) as f64;
    let mut basis = start;
    let first = mean(&arc_errors(m, &basis));
    for _ in 0..iterations {
        let au: [DMatrix<f64>; 3] = std::array::from_fn(|k| &m.arc[k] * &basis.u[k]);
        let recon: [DMatrix<f64>; 3] = std::array::from_fn(|k| &au[k] * &basis.p[k]);
        let mut g: [DMatrix<f64>; 3] = std::array::from_fn(|_| DMatrix::zeros(rows, n));
        for i in 0..rows {
            for j in 0..n {
                let arc = arc_at(m, &recon, i, j);
                let e = arc.endpoint();
                let t = m.measured[i * n + j];
                let r = [e[0] - t[0], e[1] - t[1]];
                let jac = arc.position_jacobian(EXECUTION_DURATION);
                for k in 0..3 {
                    g[k][(i, j)] = scale * (r[0] * jac[k][0] + r[1] * jac[k][1]);
                }
            }
        }
        for k in 0..3 {
            let dp = au[k].transpose() * &g[k];
            let du = m.arc[k].transpose() * (&g[k] * basis.p[k].transpose());
            basis.p[k] -= dp * rate;
            basis.u[k] -= du * rate;
        }
    }
    let last = mean(&arc_errors(m, &basis));
    (basis, [first, last])
}

/// Error curves and per-size results of one set of rows.
struct Curves {
    xy: Vec<f64>,
    arc: Vec<f64>,
    svd_xy: [DMatrix<f64>; 2],
    arc_bases: Vec<(ArcBasis, [f64; 2])>,
}

fn curves(m: &Matrices, settings: &BasisSettings) -> Result<Curves> {
    let max = settings.max_size.min(m.envs()).max(1);
    let svd_xy = [
        right_singular_vectors(&m.xy[0]),
        right_singular_vectors(&m.xy[1]),
    ];
    let svd_arc = [
        right_singular_vectors(&m.arc[0]),
        right_singular_vectors(&m.arc[1]),
        right_singular_vectors(&m.arc[2]),
    ];
    let sizes: Vec<usize> = (1..=max).collect();
    let xy = sizes
        .iter()
        .map(|&s| mean(&xy_errors(m, &svd_xy, s)))
        .collect();
    let arc_bases = parallel::map_ordered(
        &sizes,
        settings.threads,
        || Ok(()),
        |(), _, &s| {
            Ok::<_, OfflineError>(refine(
                m,
                ArcBasis::from_svd(&svd_arc, s),
                settings.refine_iterations,
                settings.learning_rate,
            ))
        },
    )?;
    let arc = arc_bases.iter().map(|(_, loss)| loss[1]).collect();
    Ok(Curves {
        xy,
        arc,
        svd_xy,
        arc_bases,
    })
}

/// Computes the basis of `repertoire` (with baselines) from its distortion
/// data: curves on every gait, the filter, curves and bases on the kept
/// gaits, and the kept gaits' coordinates (Eq. 28-30).
pub fn compute(
    repertoire: &Repertoire,
    data: &DistortionData,
    settings: &BasisSettings,
) -> Result<(DistortionBasis, Repertoire)> {
    if !data.is_complete() || data.outcomes.is_empty() {
        return Err(OfflineError::Invalid(format!(
            "the distortion data holds {} of {} environments; finish it first",
            data.outcomes.len(),
            data.environments.len()
        )));
    }
    if data.repertoire != RepertoireId::of(repertoire) {
        return Err(OfflineError::Invalid(format!(
            "the distortion data was measured on repertoire {}, not this one ({})",
            data.repertoire,
            RepertoireId::of(repertoire)
        )));
    }
    let baselines = repertoire.baselines()?;
    let all_rows: Vec<usize> = (0..repertoire.len()).collect();
    let all = Matrices::new(&baselines, data, &all_rows);
    let c_all = curves(&all, settings)?;
    let (s_all_xy, s_all_arc) = (elbow(&c_all.xy), elbow(&c_all.arc));
    let err_xy = xy_errors(&all, &c_all.svd_xy, s_all_xy);
    let err_arc = arc_errors(&all, &c_all.arc_bases[s_all_arc - 1].0);
    let kept: Vec<usize> = all_rows
        .iter()
        .copied()
        .filter(|&i| {
            err_xy[i] <= settings.error_threshold && err_arc[i] <= settings.error_threshold
        })
        .collect();
    if kept.len() < 2 {
        return Err(OfflineError::Invalid(format!(
            "only {} gaits pass the error filter ({} m^2); nothing to build a basis on",
            kept.len(),
            settings.error_threshold
        )));
    }

    let m = Matrices::new(&baselines, data, &kept);
    let c = curves(&m, settings)?;
    let (s_xy, s_arc) = (elbow(&c.xy), elbow(&c.arc));
    let names = Representation::Displacement.component_names();
    let xy_coords = (0..2)
        .map(|d| {
            let b = &m.xy[d] * c.svd_xy[d].columns(0, s_xy);
            coordinates(names[d], &b)
        })
        .collect::<Result<Vec<_>>>()?;
    let (arc_basis, arc_loss) = &c.arc_bases[s_arc - 1];
    let names = Representation::Arc.component_names();
    let arc_coords = (0..3)
        .map(|k| coordinates(names[k], &(&m.arc[k] * &arc_basis.u[k])))
        .collect::<Result<Vec<_>>>()?;
    let kept_repertoire = repertoire.subset(&kept)?;
    debug_assert_eq!(m.base_xy.len(), kept.len());
    let basis = DistortionBasis {
        repertoire: data.repertoire,
        distortions: dynamics::content_id(data),
        kept_repertoire: RepertoireId::of(&kept_repertoire),
        kept: kept.iter().map(|&i| i as u32).collect(),
        gaits: repertoire.len() as u32,
        error_threshold: settings.error_threshold,
        displacement: RepresentationBasis {
            representation: Representation::Displacement,
            size: s_xy,
            error_all: c_all.xy,
            error_kept: c.xy,
            size_all: s_all_xy,
            refinement_loss: Vec::new(),
            coordinates: xy_coords,
        },
        arc: RepresentationBasis {
            representation: Representation::Arc,
            size: s_arc,
            error_all: c_all.arc,
            error_kept: c.arc,
            size_all: s_all_arc,
            refinement_loss: arc_loss.to_vec(),
            coordinates: arc_coords,
        },
    };
    Ok((basis, kept_repertoire))
}

fn coordinates(output: &str, basis: &DMatrix<f64>) -> Result<OutputCoordinates> {
    let x = pca::whiten(basis)
        .map_err(|reason| OfflineError::Invalid(format!("PCA of {output}: {reason}")))?;
    Ok(OutputCoordinates {
        output: output.to_string(),
        dims: x.ncols(),
        values: (0..x.nrows())
            .flat_map(|i| x.row(i).iter().copied().collect::<Vec<_>>())
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_elbow_is_where_the_curve_bends() {
        assert_eq!(elbow(&[10.0, 5.0, 2.0, 1.0, 0.9, 0.85, 0.8, 0.78]), 3);
        assert_eq!(elbow(&[1.0, 1.0, 1.0]), 1);
        assert_eq!(elbow(&[4.0, 3.0, 2.0, 1.0]), 1);
    }

    #[test]
    fn the_arc_refinement_lowers_the_endpoint_loss() {
        use dynamics::{EnvironmentLabel, Outcome};
        let (gaits, envs) = (30, 6);
        let baselines: Vec<Baseline> = (0..gaits)
            .map(|i| {
                let arc = ArcParams::new(
                    0.2 + 0.02 * i as f64,
                    0.1 - 0.007 * i as f64,
                    0.2 * i as f64 - 3.0,
                );
                Baseline::single(arc.endpoint(), arc, 0.0)
            })
            .collect();
        let outcomes = (0..envs)
            .map(|j| {
                (0..gaits)
                    .map(|i| {
                        let b = baselines[i].arc;
                        let (fi, fj) = (i as f64, j as f64);
                        let arc = ArcParams::new(
                            b.v * (0.7 + 0.05 * fj),
                            b.omega + 0.02 * (fj - 2.0) * (fi / 30.0),
                            b.phi + 0.1 * (fj * 0.7 + fi * 0.3).sin(),
                        );
                        let e = arc.endpoint();
                        // The measured endpoint is off the arc's (a real
                        // trajectory is no perfect arc).
                        let wobble = 0.05 * (fi * 1.3 + fj).cos();
                        Outcome {
                            displacement: [e[0] + wobble, e[1] - wobble],
                            arc,
                        }
                    })
                    .collect()
            })
            .collect();
        let label = EnvironmentLabel {
            damaged_leg: None,
            friction: 1.0,
            torque_scale: 1.0,
        };
        let data = DistortionData {
            repertoire: RepertoireId(0),
            gaits: gaits as u32,
            seed: 0,
            environments: vec![label; envs],
            outcomes,
        };
        let rows: Vec<usize> = (0..gaits).collect();
        let m = Matrices::new(&baselines, &data, &rows);
        let svd = m.arc.clone().map(|a| right_singular_vectors(&a));
        let (_, loss) = refine(&m, ArcBasis::from_svd(&svd, 2), 300, REFINE_LEARNING_RATE);
        assert!(loss[1] < loss[0], "loss {loss:?}");
    }

    #[test]
    fn singular_vectors_are_sorted_by_importance() {
        let a = DMatrix::from_row_slice(3, 2, &[3.0, 0.0, 0.0, 0.1, 3.0, 0.0]);
        let u = right_singular_vectors(&a);
        assert!(u[(0, 0)].abs() > 0.99, "{u}");
    }
}
