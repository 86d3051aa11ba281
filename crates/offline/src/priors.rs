//! The Monte Carlo prior samples (Sec. IV-D, V-D; Eq. 41-43): in each of many
//! random environments, a few random gaits of the kept repertoire are
//! executed and one GP per output is fitted to their distortions by bounded
//! maximum likelihood.
//!
//! Each output's GP: input the gait's coordinates X_d, mean X_d w_d
//! (Eq. 31), Matern 3/2 with one length scale per basis dimension (Sec. V-D:
//! "Matern 3/2 fits better to our data"), signal variance, and noise
//! sigma_n^2 D: for arc (Eq. 43) D holds the relative noises of Eq. 40 of
//! each observed arc over their median on the repertoire's baselines, times
//! the gait's end-point execution variance over the repertoire's median
//! (`dynamics::endpoint_noise_scales`); for displacement (where the paper
//! has sigma_n^2 I) each gait's measured execution variance over the
//! repertoire's median (`dynamics::displacement_noise_scales`), since this
//! robot's gaits differ tenfold in how repeatable they are. Every noise is
//! bounded below by what the execution scatter implies
//! ([`NOISE_FLOOR_FACTOR`], `dpmm::observation::execution_noise_variance`),
//! and after the fits every noise variance is calibrated
//! (`crate::calibration`).

use dpmm::observation::{self, Observed};
use dynamics::{
    Baseline, DistortionBasis, EXECUTION_DURATION, EnvironmentLabel, GpParams, NoiseEpsilons,
    PriorInteraction, PriorSample, Repertoire, stats,
};
use gp::{Dataset, MleConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::{OfflineError, Result};
use crate::execution;
use crate::seeds::{Stage, derive};

/// Sec. V-D: "we randomly sampled 128 environments".
pub const PRIOR_ENVIRONMENTS: usize = 128;
/// Sec. V-D: "with 64 interaction data for each environment".
pub const PRIOR_INTERACTIONS: usize = 64;
/// Eq. 40's epsilon for each parameter, as a fraction of that parameter's
/// median endpoint sensitivity over the kept repertoire's baselines: large
/// enough that a gait that hardly moves (sensitivity ~0 to omega and phi)
/// gets a finite, large relative noise, small enough not to touch typical
/// gaits. The paper says only "a positive small constant".
pub const EPSILON_FRACTION: f64 = 0.01;
/// Every fit's noise variance is at least this many times the noise the
/// repertoire's execution scatter implies for that output
/// (`dpmm::observation::execution_noise_variance`: for displacement the
/// median execution variance, a baseline's spread squared): the executions
/// the fits see are that noisy, and an unbounded fit on 32-64 points sets
/// the noise near zero and explains everything with the kernel. Chosen for
/// displacement by the held-out test before the noise calibration existed
/// (quick preset, factors 0, 0.5, 1, 2, 4, 8: median RMSE ratio 0.258,
/// 0.249, 0.243, 0.236, 0.238, 0.243); the arc outputs had no floor until
/// their fitted omega noise was seen at the 1e-6 bound.
pub const NOISE_FLOOR_FACTOR: f64 = 2.0;
/// The outputs of both representations, in the order the samples store
/// their log likelihoods: dx, dy, v, omega, phi.
pub use dpmm::OUTPUTS;

/// Eq. 40's epsilons for `kept` (see [`EPSILON_FRACTION`]).
pub fn noise_epsilons(kept: &Repertoire) -> Result<NoiseEpsilons> {
    let sens: Vec<_> = baselines(kept)?
        .iter()
        .map(|b| b.arc.endpoint_sensitivity(EXECUTION_DURATION))
        .collect();
    let median = |f: &dyn Fn(&dynamics::arc::EndpointSensitivity) -> f64| {
        let v: Vec<f64> = sens.iter().map(f).collect();
        stats::median(&v).unwrap_or(1.0).max(f64::MIN_POSITIVE) * EPSILON_FRACTION
    };
    Ok(NoiseEpsilons {
        v: median(&|s| s.v),
        omega: median(&|s| s.omega),
        phi: median(&|s| s.phi),
    })
}

/// Every gait's baseline, or the error naming the command that measures it.
pub fn baselines(repertoire: &Repertoire) -> Result<Vec<Baseline>> {
    Ok(repertoire.baselines()?)
}

/// `per_env` distinct gaits of `gaits` for each of `envs` environments
/// (without replacement within an environment), seeded.
pub fn draw_gaits(envs: usize, per_env: usize, gaits: usize, seed: u64) -> Vec<Vec<usize>> {
    (0..envs)
        .map(|e| {
            let mut rng =
                ChaCha8Rng::seed_from_u64(derive(seed, Stage::PriorEnvironments, &[e as u64]));
            rand::seq::index::sample(&mut rng, gaits, per_env.min(gaits)).into_vec()
        })
        .collect()
}

/// Executes the drawn gaits of `kept` in their environments, in parallel
/// over every (environment, gait) pair; `progress(done)`.
pub fn collect(
    kept: &Repertoire,
    environments: &[EnvironmentLabel],
    draws: &[Vec<usize>],
    stage: u64,
    seed: u64,
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<Vec<PriorInteraction>>> {
    let jobs: Vec<(usize, usize)> = draws
        .iter()
        .enumerate()
        .flat_map(|(e, gaits)| gaits.iter().map(move |&g| (e, g)))
        .collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let results = parallel::map_ordered(
        &jobs,
        threads,
        || Ok(()),
        |(), _, &(e, g)| {
            let s = derive(seed, Stage::PriorExecutions, &[stage, e as u64, g as u64]);
            let (o, _) = execution::run(&kept.gaits()[g], g, &environments[e], s)?;
            progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
            Ok::<_, OfflineError>(PriorInteraction {
                gait: g as u32,
                displacement: o.displacement,
                arc: o.arc,
            })
        },
    )?;
    let mut out = Vec::with_capacity(draws.len());
    let mut it = results.into_iter();
    for gaits in draws {
        out.push(it.by_ref().take(gaits.len()).collect());
    }
    Ok(out)
}

/// The data set of output `output` of one environment's interactions
/// (`dpmm::observation::dataset`: the distortions at the gaits'
/// coordinates, Eq. 43's noise scale for arc).
pub fn dataset(
    basis: &DistortionBasis,
    baselines: &[Baseline],
    interactions: &[PriorInteraction],
    output: usize,
    eps: &NoiseEpsilons,
) -> Result<Dataset> {
    let observed: Vec<Observed> = interactions.iter().map(Observed::from).collect();
    Ok(observation::dataset(
        basis, baselines, &observed, output, eps,
    )?)
}

/// The bounds of the fits: length scales in the unit-variance coordinates
/// from a twentieth of the coordinates' spread to far beyond it (a
/// dimension the data ignore); variances from negligible to far above the
/// distortions' (m^2, (m/s)^2, (rad/s)^2, rad^2: all below 10 here).
pub fn mle_config(seed: u64) -> MleConfig {
    MleConfig {
        length_scale_bounds: (0.05, 100.0),
        signal_variance_bounds: (1e-6, 1e2),
        noise_variance_bounds: (1e-6, 1e2),
        restarts: 2,
        seed,
        ..MleConfig::default()
    }
}

/// Fits one output's GP to `data` (Eq. 41-43).
pub fn fit(data: &Dataset, dims: usize, seed: u64, noise_floor: f64) -> Result<(GpParams, f64)> {
    let y = data.targets();
    let mean = y.iter().sum::<f64>() / y.len().max(1) as f64;
    let var = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / y.len().max(1) as f64).max(1e-4);
    let start = GpParams {
        weights: vec![0.0; dims],
        length_scales: vec![1.0; dims],
        signal_variance: var,
        noise_variance: (0.1 * var).max(noise_floor * 1.5),
    };
    let mut config = mle_config(seed);
    config.noise_variance_bounds.0 = config.noise_variance_bounds.0.max(noise_floor);
    let fit = gp::fit_mle(
        &observation::model(&start)?,
        std::slice::from_ref(data),
        &config,
    )
    .map_err(|source| OfflineError::Gp {
        what: "maximum-likelihood fit".into(),
        source,
    })?;
    Ok((
        observation::params_of(&fit.model),
        fit.log_marginal_likelihood,
    ))
}

/// Fits every output of one environment's interactions: a prior sample.
pub fn fit_sample(
    basis: &DistortionBasis,
    baselines: &[Baseline],
    environment: EnvironmentLabel,
    interactions: Vec<PriorInteraction>,
    eps: &NoiseEpsilons,
    seed: u64,
) -> Result<PriorSample> {
    let mut params = Vec::with_capacity(OUTPUTS);
    let mut log_likelihood = Vec::with_capacity(OUTPUTS);
    for output in 0..OUTPUTS {
        let data = dataset(basis, baselines, &interactions, output, eps)?;
        let dims = basis.of(observation::split_output(output).0).size;
        let floor =
            observation::execution_noise_variance(baselines, output, eps) * NOISE_FLOOR_FACTOR;
        let (p, lml) = fit(
            &data,
            dims,
            derive(seed, Stage::Fits, &[output as u64]),
            floor,
        )?;
        params.push(p);
        log_likelihood.push(lml);
    }
    let arc = params.split_off(2);
    Ok(PriorSample {
        environment,
        interactions,
        displacement: params,
        arc,
        log_likelihood,
    })
}
