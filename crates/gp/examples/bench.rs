//! Benchmark of the gp crate: `cargo run --release -p gp --example bench`.
//!
//! - online step: append one observation and update the posterior mean and
//!   variance of P = 753 candidates, for 2 outputs, at n = 10, 30, 100
//!   (n = the number of observations after the append). Two shapes:
//!   * mixture cluster: 5-D inputs, linear mean, Matern 3/2, each output its
//!     own kernel (two `OnlineGp`s) - the headline figure;
//!   * RTE: 2-D inputs, table mean, Matern 1/2 variance 4, both outputs
//!     sharing one kernel (one `OnlineGp` with 2 outputs).
//! - batch refit of the same work (mixture shape): condition on all n points
//!   from scratch and predict the 753 candidates, both outputs.
//! - one MLE fit: 64 points, 5 dimensions, Matern 3/2, linear mean, 2 outputs
//!   (each output: 12 parameters; default `MleConfig`, 3 starts per output;
//!   and a single start, like scikit-learn's default).
//! - the Gibbs-sampler path: log likelihood of small episodes, reused workspace.
//! - dense algebra, baseline vs nalgebra (issue 10, item 5), in the same run:
//!   the hand-written kernels `gp::numerics` had before it moved onto
//!   nalgebra (kept verbatim in [`baseline`] below, for this comparison only)
//!   against the crate's nalgebra kernels, at n = 16, 64, 128, 256, 512:
//!   Cholesky, the two triangular solves, the inverse from the factor, and
//!   the end-to-end log likelihood and likelihood + gradient (the very same
//!   crate code, parametrised by the kernels through
//!   `gp::numerics::DenseAlgebra`). Ratios are old/new (> 1: nalgebra is
//!   faster). The online step uses none of these kernels (its packed
//!   triangular solve lives in `online.rs`), so it is the same code before
//!   and after.
//!
//! Every figure is a median over repeated runs; the ratio online/batch is
//! measured in the same run. The last line is `online step n=100: N us`.

use std::hint::black_box;
use std::time::Instant;

use gp::numerics::{DenseAlgebra, Nalgebra, cholesky_in_place};
use gp::{
    Dataset, GpModel, Kernel, KernelKind, MeanFunction, MleConfig, NoiseModel, OnlineConfig,
    OnlineGp, Points, fit_mle,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const P: usize = 753;
const DIM: usize = 5;
const SIZES: [usize; 3] = [10, 30, 100];
/// Sizes of the dense-algebra comparison: episodes (16), prior-sample
/// episodes (64), online conditioning sets (128) and clusters (256, 512).
const DENSE_SIZES: [usize; 5] = [16, 64, 128, 256, 512];

/// The median of a bench's repetitions (there is always at least one).
fn median(v: Vec<f64>) -> f64 {
    dynamics::stats::median(&v).expect("at least one repetition")
}

fn points(rng: &mut ChaCha8Rng, n: usize, dim: usize, half: f64) -> Points {
    Points::new(
        dim,
        (0..n * dim)
            .map(|_| rng.random_range(-half..half))
            .collect(),
    )
    .unwrap()
}

fn cluster_models() -> [GpModel; 2] {
    let make = |ls: Vec<f64>, w: Vec<f64>| {
        GpModel::new(
            Kernel::new(KernelKind::Matern32, ls, 1.2).unwrap(),
            MeanFunction::linear(w),
            NoiseModel::new(0.05).unwrap(),
        )
        .unwrap()
    };
    [
        make(
            vec![0.9, 1.1, 1.4, 0.8, 1.7],
            vec![0.5, -0.3, 0.2, 0.1, -0.4],
        ),
        make(
            vec![1.3, 0.7, 1.0, 1.5, 0.9],
            vec![-0.2, 0.4, 0.3, -0.1, 0.2],
        ),
    ]
}

/// Times `op` after `prepare`, `reps` times; returns the median in microseconds.
fn time_us<S>(
    reps: usize,
    state: &mut S,
    mut prepare: impl FnMut(&mut S),
    mut op: impl FnMut(&mut S),
) -> f64 {
    let mut t = Vec::with_capacity(reps);
    for _ in 0..reps {
        prepare(state);
        let start = Instant::now();
        op(state);
        t.push(start.elapsed().as_secs_f64() * 1e6);
    }
    median(t)
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let candidates = points(&mut rng, P, DIM, 2.0);
    let models = cluster_models();
    let max_n = *SIZES.iter().max().unwrap();
    let obs: Vec<usize> = (0..max_n).map(|_| rng.random_range(0..P)).collect();
    let ys: Vec<[f64; 2]> = (0..max_n)
        .map(|_| [rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)])
        .collect();

    // RTE shape: 2-D simulated displacements, table means, shared Matern 1/2 (variance 4).
    let rte_cand = points(&mut rng, P, 2, 4.8);
    let tables: Vec<MeanFunction> = (0..2)
        .map(|o| MeanFunction::table((0..P).map(|c| rte_cand.row(c)[o]).collect()))
        .collect();
    let rte_config = OnlineConfig::shared(
        Kernel::isotropic(KernelKind::Matern12, 2, 1.0, 4.0).unwrap(),
        NoiseModel::new(0.01).unwrap(),
        tables,
        max_n,
    );

    println!("gp bench: P = {P} candidates, 2 outputs; medians over repeated runs");
    let mut headline = 0.0;
    for &n in &SIZES {
        // Online, mixture shape: two GPs, one per output.
        let mut gps: Vec<OnlineGp> = models
            .iter()
            .map(|m| OnlineGp::new(OnlineConfig::from_model(m, max_n), candidates.clone()).unwrap())
            .collect();
        for k in 0..n - 1 {
            for (o, g) in gps.iter_mut().enumerate() {
                g.observe(obs[k], &[ys[k][o]]).unwrap();
            }
        }
        let online = time_us(
            3000,
            &mut gps,
            |g| g.iter_mut().for_each(|g| g.truncate(n - 1)),
            |g| {
                for (o, g) in g.iter_mut().enumerate() {
                    g.observe(obs[n - 1], &[ys[n - 1][o]]).unwrap();
                }
                black_box(g[0].mean(0).unwrap()[0] + g[1].variance()[0]);
            },
        );

        // Online, RTE shape: one GP, two outputs sharing the kernel.
        let mut rte = OnlineGp::new(rte_config.clone(), rte_cand.clone()).unwrap();
        for k in 0..n - 1 {
            rte.observe(obs[k], &ys[k]).unwrap();
        }
        let online_rte = time_us(
            3000,
            &mut rte,
            |g| g.truncate(n - 1),
            |g| {
                g.observe(obs[n - 1], &ys[n - 1]).unwrap();
                black_box(g.mean(1).unwrap()[0]);
            },
        );

        // Batch refit of the same work: condition from scratch + predict all candidates.
        let x = candidates.select(&obs[..n]).unwrap();
        let sets: Vec<Dataset> = (0..2)
            .map(|o| Dataset::new(x.clone(), ys[..n].iter().map(|y| y[o]).collect()).unwrap())
            .collect();
        let reps = if n >= 100 { 40 } else { 200 };
        let batch = time_us(
            reps,
            &mut (),
            |_| {},
            |_| {
                for (m, s) in models.iter().zip(&sets) {
                    let pred = m.condition(s).unwrap().predict(&candidates, None).unwrap();
                    black_box(pred.mean[0] + pred.variance[0]);
                }
            },
        );
        println!(
            "n={n:>3}: online step (mixture, 2 kernels) {online:8.2} us | online step (RTE, shared kernel) {online_rte:8.2} us | batch refit {batch:9.1} us | online/batch {:.5} (batch {:.0}x slower)",
            online / batch,
            batch / online
        );
        if n == 100 {
            headline = online;
        }
    }

    // One MLE fit: 64 points, 5-D, Matern 3/2, 2 outputs.
    let x = points(&mut rng, 64, DIM, 2.0);
    let sets: Vec<Dataset> = models
        .iter()
        .map(|m| {
            let y = sample(&mut rng, m, &x);
            Dataset::new(x.clone(), y).unwrap()
        })
        .collect();
    let start = GpModel::new(
        Kernel::isotropic(KernelKind::Matern32, DIM, 1.0, 1.0).unwrap(),
        MeanFunction::linear(vec![0.0; DIM]),
        NoiseModel::new(0.1).unwrap(),
    )
    .unwrap();
    let mut ws = gp::Workspace::new();
    let lml_only = time_us(
        2000,
        &mut ws,
        |_| {},
        |ws| {
            black_box(
                models[0]
                    .log_marginal_likelihood_with(&sets[0], ws)
                    .unwrap(),
            );
        },
    );
    let lml_grad = time_us(
        2000,
        &mut (),
        |_| {},
        |_| {
            black_box(
                models[0]
                    .log_marginal_likelihood_gradient(&sets[0])
                    .unwrap(),
            );
        },
    );
    println!(
        "log likelihood (64 points, 5-D, workspace reused): {lml_only:.2} us | with gradient: {lml_grad:.2} us"
    );
    // The Gibbs sampler's inner loop: episodes of 6..20 interactions under
    // fixed hyperparameters, one reused workspace.
    let episodes: Vec<Dataset> = (6..=20)
        .map(|n| {
            let x = points(&mut rng, n, DIM, 2.0);
            let y = sample(&mut rng, &models[0], &x);
            Dataset::new(x, y).unwrap()
        })
        .collect();
    let per_sweep = time_us(
        2000,
        &mut ws,
        |_| {},
        |ws| {
            for e in &episodes {
                black_box(models[0].log_marginal_likelihood_with(e, ws).unwrap());
            }
        },
    );
    println!(
        "episode log likelihood (Gibbs path, 6..20 points, 5-D): {:.2} us per episode on average",
        per_sweep / episodes.len() as f64
    );
    let config = MleConfig::default();
    for (config, label) in [
        (config.clone(), "default MleConfig"),
        (
            MleConfig {
                restarts: 0,
                ..config
            },
            "single start, like scikit-learn's default",
        ),
    ] {
        let mut evals = 0;
        let mut t = Vec::new();
        for _ in 0..9 {
            let s = Instant::now();
            evals = 0;
            for set in &sets {
                let fit = fit_mle(&start, std::slice::from_ref(set), &config).unwrap();
                evals += fit.evaluations;
                black_box(fit.log_marginal_likelihood);
            }
            t.push(s.elapsed().as_secs_f64() * 1e3);
        }
        println!(
            "MLE fit (64 points, 5-D, Matern 3/2, linear mean, 2 outputs; {label}: {} start(s) per output, {evals} likelihood+gradient evaluations): {:.2} ms",
            config.restarts + 1,
            median(t)
        );
    }
    dense_algebra(&mut rng, &models[0]);
    println!("online step n=100: {headline:.0} us");
}

/// Repetitions for an `O(n^3)` operation of size `n`.
fn reps_for(n: usize) -> usize {
    ((4e8 / (n as f64).powi(3)) as usize).clamp(31, 3000)
}

/// Times `old` and `new` alternately (each after `prepare`), `reps` times
/// each, so that a change of machine load hits both alike; returns both
/// medians in microseconds.
fn time_pair<S>(
    reps: usize,
    state: &mut S,
    mut prepare: impl FnMut(&mut S),
    mut old: impl FnMut(&mut S),
    mut new: impl FnMut(&mut S),
) -> (f64, f64) {
    let (mut t_old, mut t_new) = (Vec::with_capacity(reps), Vec::with_capacity(reps));
    for _ in 0..reps {
        for (t, op) in [
            (&mut t_old, &mut old as &mut dyn FnMut(&mut S)),
            (&mut t_new, &mut new),
        ] {
            prepare(state);
            let start = Instant::now();
            op(state);
            t.push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    (median(t_old), median(t_new))
}

/// Largest `|a - b| / (1 + |b|)`.
fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / (1.0 + y.abs()))
        .fold(0.0, f64::max)
}

/// Upper triangle (row-major) of a factor `u`.
fn upper(u: &[f64], n: usize) -> Vec<f64> {
    (0..n)
        .flat_map(|i| (i..n).map(move |j| u[i * n + j]))
        .collect()
}

/// Baseline (the pre-nalgebra hand-written kernels) against nalgebra, in the
/// same run: the kernels alone, then the crate's end-to-end likelihood and
/// gradient code with each set of kernels.
fn dense_algebra(rng: &mut ChaCha8Rng, model: &GpModel) {
    use baseline::Baseline as Old;
    use nalgebra::{Cholesky, DMatrix};
    type Kernel3 = fn(&[f64], usize, &mut [f64]);

    println!(
        "dense algebra (Matern 3/2 covariance, 5-D), medians in us; old = hand-written baseline (pre-nalgebra), new = gp::numerics (nalgebra); old/new > 1: nalgebra faster"
    );
    println!(
        "   n | cholesky  old      new old/new | solve L, L^T old   new old/new | inverse  old      new old/new | plain Cholesky::inverse (old/it) | max rel diff chol/solve/inv"
    );
    let mut sets = Vec::new();
    for &n in &DENSE_SIZES {
        let x = points(rng, n, DIM, 2.0);
        let y = sample(rng, model, &x);
        let mut k = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                k[i * n + j] = model.kernel.eval(x.row(i), x.row(j));
            }
            k[i * n + i] = k[i * n + i] * (1.0 + model.jitter.base) + model.noise.variance;
        }
        sets.push(Dataset::new(x, y.clone()).unwrap());
        let reps = reps_for(n);
        let (chol_old, chol_new) = time_pair(
            reps,
            &mut k.clone(),
            |b| b.copy_from_slice(&k),
            |b| assert!(Old::cholesky(b, n)),
            |b| assert!(Nalgebra::cholesky(b, n)),
        );
        let mut u_old = k.clone();
        assert!(Old::cholesky(&mut u_old, n));
        let mut u_new = k.clone();
        assert!(Nalgebra::cholesky(&mut u_new, n));
        let solve = |u: &[f64], lower: Kernel3, upper: Kernel3, b: &mut Vec<f64>| {
            lower(u, n, b);
            upper(u, n, b);
        };
        let mut xs = (y.clone(), y.clone());
        let (solve_old, solve_new) = time_pair(
            4 * reps,
            &mut xs,
            |(a, b)| {
                a.copy_from_slice(&y);
                b.copy_from_slice(&y);
            },
            |(a, _)| solve(&u_old, Old::solve_lower, Old::solve_upper_transposed, a),
            |(_, b)| {
                solve(
                    &u_new,
                    Nalgebra::solve_lower,
                    Nalgebra::solve_upper_transposed,
                    b,
                )
            },
        );
        let mut x_old = y.clone();
        solve(
            &u_old,
            Old::solve_lower,
            Old::solve_upper_transposed,
            &mut x_old,
        );
        let mut x_new = y.clone();
        solve(
            &u_new,
            Nalgebra::solve_lower,
            Nalgebra::solve_upper_transposed,
            &mut x_new,
        );
        let mut bufs = (vec![0.0; n * n], vec![0.0; n * n], vec![0.0; n * n]);
        let (inv_old, inv_new) = time_pair(
            reps,
            &mut bufs,
            |_| {},
            |(tmp, old, _)| Old::inverse(&u_old, n, tmp, old),
            |(tmp, _, new)| Nalgebra::inverse(&u_new, n, tmp, new),
        );
        // nalgebra's own Cholesky::inverse (allocates its result), for reference.
        let chol = Cholesky::pack_dirty(DMatrix::from_column_slice(n, n, &u_new));
        let inv_plain = time_us(
            reps,
            &mut (),
            |_| {},
            |_| {
                black_box(chol.inverse());
            },
        );
        println!(
            "{n:>4} | {chol_old:11.2} {chol_new:8.2} {:7.2} | {solve_old:9.2} {solve_new:6.2} {:7.2} | {inv_old:8.1} {inv_new:8.1} {:7.2} | {inv_plain:23.1} ({:4.2}) | {:.1e} {:.1e} {:.1e}",
            chol_old / chol_new,
            solve_old / solve_new,
            inv_old / inv_new,
            inv_old / inv_plain,
            max_rel_diff(&upper(&u_new, n), &upper(&u_old, n)),
            max_rel_diff(&x_new, &x_old),
            max_rel_diff(&bufs.2, &bufs.1),
        );
    }

    println!(
        "(the online step above uses none of these kernels: its packed one-row-at-a-time factor is online.rs's own, unchanged)"
    );
    // End to end: the crate's likelihood and gradient code, once with each
    // set of kernels (`GpModel::*_with_algebra`). Episodes of 6..20 points
    // are the Gibbs sampler's; 64 the prior samples'; 256, 512 clusters.
    let episodes: Vec<Dataset> = (6..=20)
        .map(|n| {
            let x = points(rng, n, DIM, 2.0);
            let y = sample(rng, model, &x);
            Dataset::new(x, y).unwrap()
        })
        .collect();
    println!(
        "end to end (Matern 3/2, 5-D, linear mean, workspace reused), medians in us per data set; old/new > 1: nalgebra faster"
    );
    println!(
        "     n | likelihood old    new old/new | lik.+gradient old     new old/new | max rel diff lik/grad"
    );
    let mut rows: Vec<(String, &[Dataset])> = vec![("6..20".into(), &episodes[..])];
    for set in &sets {
        rows.push((set.len().to_string(), std::slice::from_ref(set)));
    }
    let mut ws = gp::Workspace::new();
    for (label, sets) in rows {
        let n = sets.iter().map(Dataset::len).max().unwrap();
        let reps = 2 * reps_for(n);
        let lik = |ws: &mut gp::Workspace, old: bool| -> Vec<f64> {
            sets.iter()
                .map(|s| {
                    if old {
                        model.log_marginal_likelihood_with_algebra::<Old>(s, ws)
                    } else {
                        model.log_marginal_likelihood_with_algebra::<Nalgebra>(s, ws)
                    }
                    .unwrap()
                })
                .collect()
        };
        let grad = |ws: &mut gp::Workspace, old: bool| -> Vec<f64> {
            let mut g = vec![0.0; model.n_parameters()];
            for s in sets {
                if old {
                    model.lml_gradient_with_algebra::<Old>(s, ws, &mut g)
                } else {
                    model.lml_gradient_with_algebra::<Nalgebra>(s, ws, &mut g)
                }
                .unwrap();
            }
            g
        };
        let per = sets.len() as f64;
        let (lik_old, lik_new) = time_pair(
            reps,
            &mut ws,
            |_| {},
            |ws| drop(black_box(lik(ws, true))),
            |ws| drop(black_box(lik(ws, false))),
        );
        let (grad_old, grad_new) = time_pair(
            reps,
            &mut ws,
            |_| {},
            |ws| drop(black_box(grad(ws, true))),
            |ws| drop(black_box(grad(ws, false))),
        );
        let (l_old, l_new) = (lik(&mut ws, true), lik(&mut ws, false));
        let (g_old, g_new) = (grad(&mut ws, true), grad(&mut ws, false));
        println!(
            "{label:>6} | {:10.2} {:7.2} {:7.2} | {:13.2} {:7.2} {:7.2} | {:.1e} {:.1e}",
            lik_old / per,
            lik_new / per,
            lik_old / lik_new,
            grad_old / per,
            grad_new / per,
            grad_old / grad_new,
            max_rel_diff(&l_new, &l_old),
            max_rel_diff(&g_new, &g_old),
        );
    }
}

/// Draws targets at `x` from the prior of `model`.
fn sample(rng: &mut ChaCha8Rng, model: &GpModel, x: &Points) -> Vec<f64> {
    let n = x.len();
    let mut k = vec![0.0; n * n];
    for i in 0..n {
        for j in i..n {
            k[i * n + j] = model.kernel.eval(x.row(i), x.row(j));
        }
        k[i * n + i] += model.noise.variance;
    }
    assert!(cholesky_in_place(&mut k, n));
    let z: Vec<f64> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
    (0..n)
        .map(|i| {
            model.mean.value(x.row(i), None).unwrap()
                + (0..=i).map(|j| k[j * n + i] * z[j]).sum::<f64>()
        })
        .collect()
}

/// BASELINE ONLY: the hand-written dense kernels of `gp/src/numerics.rs` as
/// they were before the crate moved onto nalgebra (issue 10, item 5), copied
/// verbatim (AVX2 dispatch included) so that one run of this bench measures
/// them against the crate's nalgebra kernels. Nothing in the crate uses them.
#[allow(dead_code)]
mod baseline {
    // The vector helpers did not change: the crate's own are the baseline's.
    use gp::numerics::{DenseAlgebra, axpy, dot};

    /// The pre-nalgebra kernels, for `GpModel::*_with_algebra`.
    #[derive(Debug)]
    pub struct Baseline;

    impl DenseAlgebra for Baseline {
        fn cholesky(a: &mut Vec<f64>, n: usize) -> bool {
            cholesky_in_place(a, n)
        }
        fn solve_lower(u: &[f64], n: usize, b: &mut [f64]) {
            solve_lower_in_place(u, n, b);
        }
        fn solve_upper_transposed(u: &[f64], n: usize, b: &mut [f64]) {
            solve_upper_transposed_in_place(u, n, b);
        }
        fn inverse(u: &[f64], n: usize, tmp: &mut [f64], out: &mut [f64]) {
            inverse_from_cholesky(u, n, tmp, out);
        }
    }

    /// Defines a public function that runs `$imp` compiled for AVX2 when the CPU
    /// has it, and the portable build otherwise. The bodies use plain `a * b + c`
    /// (no fused multiply-add) and a fixed summation order, so both paths give
    /// bit-identical results: only the vector width differs.
    macro_rules! simd_dispatch {
        ($(#[$m:meta])* $vis:vis fn $name:ident($($arg:ident : $ty:ty),*) $(-> $ret:ty)? => $imp:path) => {
            $(#[$m])*
            $vis fn $name($($arg: $ty),*) $(-> $ret)? {
                #[cfg(target_arch = "x86_64")]
                {
                    #[target_feature(enable = "avx2")]
                    fn wide($($arg: $ty),*) $(-> $ret)? {
                        $imp($($arg),*)
                    }
                    if std::arch::is_x86_feature_detected!("avx2") {
                        // SAFETY: the CPU supports AVX2, checked just above.
                        return unsafe { wide($($arg),*) };
                    }
                }
                $imp($($arg),*)
            }
        };
    }
    simd_dispatch!(
        /// In-place Cholesky factorisation `A = L L^T = U^T U` of the symmetric
        /// row-major `n x n` matrix `a`, read from its upper triangle. On success
        /// the upper triangle holds `U = L^T` (the strict lower triangle is left
        /// untouched). Returns `false` if a pivot is not strictly positive and
        /// finite; `a` is then partly overwritten.
        pub fn cholesky_in_place(a: &mut [f64], n: usize) -> bool => cholesky_impl
    );

    simd_dispatch!(
        /// Solves `L x = b` in place (`b` becomes `x`), with `L^T` stored in the
        /// upper triangle of `u` as returned by [`cholesky_in_place`].
        pub fn solve_lower_in_place(u: &[f64], n: usize, b: &mut [f64]) => solve_lower_impl
    );

    simd_dispatch!(
        /// Writes `(L L^T)^{-1}` (full, symmetric) into `out`, using `tmp` (`n x n`)
        /// for `L^{-1}`; `u` as returned by [`cholesky_in_place`]. Cost about
        /// `n^3 / 3` multiply-adds.
        pub fn inverse_from_cholesky(u: &[f64], n: usize, tmp: &mut [f64], out: &mut [f64]) => inverse_impl
    );

    /// Right-looking (kji) Cholesky on the upper triangle: after row `k` of `U`
    /// is final, the trailing rows get contiguous axpy updates.
    #[inline(always)]
    fn cholesky_impl(a: &mut [f64], n: usize) -> bool {
        debug_assert!(a.len() >= n * n);
        for k in 0..n {
            let (head, tail) = a.split_at_mut((k + 1) * n);
            let row_k = &mut head[k * n..];
            let d = row_k[k];
            if !(d > 0.0 && d.is_finite()) {
                return false;
            }
            let piv = d.sqrt();
            row_k[k] = piv;
            let inv = 1.0 / piv;
            row_k[k + 1..].iter_mut().for_each(|v| *v *= inv);
            let row_k = &head[k * n..];
            for i in k + 1..n {
                let uki = row_k[i];
                if uki != 0.0 {
                    let row_i = &mut tail[(i - k - 1) * n..(i - k) * n];
                    axpy(-uki, &row_k[i..], &mut row_i[i..]);
                }
            }
        }
        true
    }

    #[inline(always)]
    fn solve_lower_impl(u: &[f64], n: usize, b: &mut [f64]) {
        // L = U^T: forward substitution by columns of L = rows of U.
        for j in 0..n {
            let row = &u[j * n..(j + 1) * n];
            let x = b[j] / row[j];
            b[j] = x;
            if x != 0.0 {
                axpy(-x, &row[j + 1..], &mut b[j + 1..n]);
            }
        }
    }

    #[inline(always)]
    fn inverse_impl(u: &[f64], n: usize, tmp: &mut [f64], out: &mut [f64]) {
        // M = L^{-1} (lower, rows in `tmp`), right-looking like the factorisation:
        // once row k is final, subtract U_kj * M_k from every later row j.
        // M_k is zero after column k.
        tmp[..n * n].fill(0.0);
        for k in 0..n {
            tmp[k * n + k] = 1.0;
        }
        for k in 0..n {
            let (head, tail) = tmp.split_at_mut((k + 1) * n);
            let mk = &mut head[k * n..k * n + k + 1];
            let inv = 1.0 / u[k * n + k];
            mk.iter_mut().for_each(|v| *v *= inv);
            let urow = &u[k * n..(k + 1) * n];
            for j in k + 1..n {
                let ukj = urow[j];
                if ukj != 0.0 {
                    let mj = &mut tail[(j - k - 1) * n..(j - k - 1) * n + k + 1];
                    axpy(-ukj, mk, mj);
                }
            }
        }
        // K^{-1} = M^T M = sum_k M_k^T M_k: rank-one updates of the lower
        // triangle with contiguous rows, then mirror.
        out[..n * n].fill(0.0);
        for k in 0..n {
            let mk = &tmp[k * n..k * n + k + 1];
            for i in 0..=k {
                let mki = mk[i];
                if mki != 0.0 {
                    axpy(mki, &mk[..=i], &mut out[i * n..i * n + i + 1]);
                }
            }
        }
        for i in 0..n {
            for j in 0..i {
                out[j * n + i] = out[i * n + j];
            }
        }
    }

    /// Solves `L^T x = b` in place (`b` becomes `x`), with `L^T` stored in the
    /// upper triangle of `u` as returned by [`cholesky_in_place`].
    pub fn solve_upper_transposed_in_place(u: &[f64], n: usize, b: &mut [f64]) {
        for i in (0..n).rev() {
            let row = &u[i * n..(i + 1) * n];
            let s = dot(&row[i + 1..], &b[i + 1..n]);
            b[i] = (b[i] - s) / row[i];
        }
    }
}
