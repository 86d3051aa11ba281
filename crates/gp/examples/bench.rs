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
//!
//! Every figure is a median over repeated runs; the ratio online/batch is
//! measured in the same run. The last line is `online step n=100: N us`.

use std::hint::black_box;
use std::time::Instant;

use gp::numerics::cholesky_in_place;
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

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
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
    println!("online step n=100: {headline:.0} us");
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
