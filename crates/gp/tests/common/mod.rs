//! Shared helpers for the integration tests: seeded synthetic data.
#![allow(dead_code)]

use gp::numerics::cholesky_in_place;
use gp::{Dataset, GpModel, Points};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// `n` points uniform in `[-half, half]^dim`.
pub fn uniform_points(rng: &mut ChaCha8Rng, n: usize, dim: usize, half: f64) -> Points {
    let data = (0..n * dim)
        .map(|_| rng.random_range(-half..half))
        .collect();
    Points::new(dim, data).unwrap()
}

/// Draws targets at `inputs` from the GP prior of `model` (mean + kernel + noise).
pub fn sample_targets(
    rng: &mut ChaCha8Rng,
    model: &GpModel,
    inputs: &Points,
    noise_scale: Option<&[f64]>,
) -> Vec<f64> {
    let n = inputs.len();
    let mut k = vec![0.0; n * n];
    for i in 0..n {
        for j in i..n {
            k[i * n + j] = model.kernel.eval(inputs.row(i), inputs.row(j));
        }
        k[i * n + i] *= 1.0 + 1e-9;
    }
    assert!(cholesky_in_place(&mut k, n));
    let z: Vec<f64> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
    (0..n)
        .map(|i| {
            let f: f64 = (0..=i).map(|j| k[j * n + i] * z[j]).sum();
            let s = noise_scale.map_or(1.0, |s| s[i]);
            let e: f64 = StandardNormal.sample(rng);
            model.mean.value(inputs.row(i), Some(i)).unwrap()
                + f
                + (model.noise.variance * s).sqrt() * e
        })
        .collect()
}

/// A data set drawn from `model` at `n` uniform points.
pub fn synthetic(rng: &mut ChaCha8Rng, model: &GpModel, n: usize, half: f64) -> Dataset {
    let x = uniform_points(rng, n, model.dim(), half);
    let y = sample_targets(rng, model, &x, None);
    Dataset::new(x, y).unwrap()
}
