//! How well the prior samples predict: in a prior environment, the GP of
//! each output with the sample's parameters, conditioned on that
//! environment's interactions, predicts the final positions of other gaits
//! executed there; compared with the bare baselines (issue 12, "Held out").

use dynamics::{
    ArcParams, Baseline, DistortionBasis, EnvironmentLabel, NoiseEpsilons, PriorInteraction,
    PriorSample, Repertoire,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::{OfflineError, Result};
use crate::priors::{self, OUTPUTS};
use crate::seeds::{Stage, derive};

/// Sec. V-D has no held-out test; issue 12 asks for 16 environments.
pub const HELD_OUT_ENVIRONMENTS: usize = 16;
/// Held-out gaits per environment (issue 12: 64).
pub const HELD_OUT_GAITS: usize = 64;

/// The result in one environment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeldOut {
    /// The environment.
    pub environment: EnvironmentLabel,
    /// Held-out gaits predicted.
    pub gaits: usize,
    /// RMSE (m) of the final position predicted by the bare baselines.
    pub baseline_rmse: f64,
    /// RMSE (m) of the displacement model's prediction.
    pub displacement_rmse: f64,
    /// RMSE (m) of the arc model's prediction (Eq. 37 of the predicted arc).
    pub arc_rmse: f64,
}

/// Final positions predicted for a list of gaits.
pub type Endpoints = Vec<[f64; 2]>;

/// Predicted final positions of `test` gaits by the displacement model and
/// by the arc model, each output's GP (parameters of `sample`) conditioned
/// on `train`.
pub fn predict_endpoints(
    basis: &DistortionBasis,
    baselines: &[Baseline],
    sample: &PriorSample,
    train: &[PriorInteraction],
    test: &[usize],
    eps: &NoiseEpsilons,
) -> Result<(Endpoints, Endpoints)> {
    let mut means: Vec<Vec<f64>> = Vec::with_capacity(OUTPUTS);
    for output in 0..OUTPUTS {
        let params = if output < 2 {
            &sample.displacement[output]
        } else {
            &sample.arc[output - 2]
        };
        let data = priors::dataset(basis, baselines, train, output, eps)?;
        let gp_error = |source| OfflineError::Gp {
            what: format!("held-out prediction of output {output}"),
            source,
        };
        let posterior = dpmm::observation::model(params)?
            .condition(&data)
            .map_err(gp_error)?;
        let points = dpmm::observation::inputs(basis, output, test)?;
        means.push(posterior.predict(&points, None).map_err(gp_error)?.mean);
    }
    let xy = test
        .iter()
        .enumerate()
        .map(|(k, &g)| {
            let b = baselines[g].displacement;
            [b[0] + means[0][k], b[1] + means[1][k]]
        })
        .collect();
    let arc = test
        .iter()
        .enumerate()
        .map(|(k, &g)| {
            let b = baselines[g].arc;
            ArcParams::new(
                b.v + means[2][k],
                b.omega + means[3][k],
                b.phi + means[4][k],
            )
            .endpoint()
        })
        .collect();
    Ok((xy, arc))
}

/// Root mean squared distance between two lists of points.
pub fn rmse(predicted: &[[f64; 2]], actual: &[[f64; 2]]) -> f64 {
    let sum: f64 = predicted
        .iter()
        .zip(actual)
        .map(|(p, a)| (p[0] - a[0]).powi(2) + (p[1] - a[1]).powi(2))
        .sum();
    (sum / predicted.len().max(1) as f64).sqrt()
}

/// The held-out gaits of each of `samples`: `per_env` gaits of the `gaits`
/// kept ones that the sample did not see, drawn without replacement (seeded
/// per environment, so every consumer of the held-out test sees the same
/// gaits).
pub fn draw_gaits(
    gaits: usize,
    samples: &[PriorSample],
    per_env: usize,
    seed: u64,
) -> Vec<Vec<usize>> {
    samples
        .iter()
        .enumerate()
        .map(|(e, s)| {
            let seen: std::collections::HashSet<u32> =
                s.interactions.iter().map(|i| i.gait).collect();
            let unseen: Vec<usize> = (0..gaits)
                .filter(|g| !seen.contains(&(*g as u32)))
                .collect();
            let mut rng = ChaCha8Rng::seed_from_u64(derive(seed, Stage::HeldOut, &[e as u64]));
            rand::seq::index::sample(&mut rng, unseen.len(), per_env.min(unseen.len()))
                .into_iter()
                .map(|k| unseen[k])
                .collect()
        })
        .collect()
}

/// The executions of the held-out test: stage 1 of [`priors::collect`].
pub const EXECUTION_STAGE: u64 = 1;

/// The held-out test's data: per environment, its held-out gaits and their
/// executions there.
#[derive(Clone, Debug, PartialEq)]
pub struct HeldOutData {
    /// Per environment, the held-out gaits ([`draw_gaits`]).
    pub gaits: Vec<Vec<usize>>,
    /// Per environment, their executions, in the same order.
    pub interactions: Vec<Vec<PriorInteraction>>,
}

/// The held-out gaits of each of `samples` ([`draw_gaits`]) and their
/// executions in the sample's environment: the held-out test's data, which
/// the offline evidence for the method's noise choices reads too
/// (`docs/method.md` items 5 and 18).
pub fn observe(
    kept: &Repertoire,
    samples: &[PriorSample],
    per_env: usize,
    seed: u64,
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<HeldOutData> {
    let draws = draw_gaits(kept.len(), samples, per_env, seed);
    let labels: Vec<EnvironmentLabel> = samples.iter().map(|s| s.environment).collect();
    let observed = priors::collect(
        kept,
        &labels,
        &draws,
        EXECUTION_STAGE,
        seed,
        threads,
        progress,
    )?;
    Ok(HeldOutData {
        gaits: draws,
        interactions: observed,
    })
}

/// A held-out score: the summed log predictive density, the summed squared
/// error of the mean, and the number of test points.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PredictiveScore {
    /// Sum of ln N(y; mean, latent variance + sigma_n^2 D).
    pub log_density: f64,
    /// Sum of (y - mean)^2.
    pub squared_error: f64,
    /// Test points.
    pub points: usize,
}

impl PredictiveScore {
    /// Adds `other`'s sums.
    pub fn add(&mut self, other: PredictiveScore) {
        self.log_density += other.log_density;
        self.squared_error += other.squared_error;
        self.points += other.points;
    }

    /// Root mean squared error (0 with no points).
    pub fn rmse(&self) -> f64 {
        (self.squared_error / self.points.max(1) as f64).sqrt()
    }
}

/// The score of `test` (targets and noise scales D) at `points` under the
/// GP with `params`, conditioned on `train` (its prior when `None`): each
/// point's predictive density N(y; mean, latent variance + sigma_n^2 D).
pub fn predictive_score(
    params: &dynamics::GpParams,
    train: Option<&gp::Dataset>,
    test: &gp::Dataset,
    points: &gp::Points,
) -> Result<PredictiveScore> {
    let gp_error = |source| OfflineError::Gp {
        what: "held-out predictive density".into(),
        source,
    };
    let model = dpmm::observation::model(params)?;
    let (mean, latent) = match train {
        Some(data) => {
            let p = model
                .condition(data)
                .and_then(|p| p.predict(points, None))
                .map_err(gp_error)?;
            (p.mean, p.variance)
        }
        None => {
            let mean = points
                .as_slice()
                .chunks(points.dim().max(1))
                .map(|x| model.mean.value(x, None))
                .collect::<gp::Result<Vec<f64>>>()
                .map_err(gp_error)?;
            (mean, vec![params.signal_variance; points.len()])
        }
    };
    let d = test.noise_scale();
    let mut score = PredictiveScore::default();
    for (k, y) in test.targets().iter().enumerate() {
        let var = latent[k] + params.noise_variance * d.map_or(1.0, |d| d[k]);
        let r = y - mean[k];
        score.log_density += -0.5 * ((2.0 * std::f64::consts::PI * var).ln() + r * r / var);
        score.squared_error += r * r;
        score.points += 1;
    }
    Ok(score)
}

/// Evaluates the first `environments` samples on `per_env` gaits each that
/// the sample did not see, executed in its environment.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    kept: &Repertoire,
    basis: &DistortionBasis,
    samples: &[PriorSample],
    eps: &NoiseEpsilons,
    environments: usize,
    per_env: usize,
    seed: u64,
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<HeldOut>> {
    let baselines = priors::baselines(kept)?;
    let chosen = &samples[..environments.min(samples.len())];
    let HeldOutData {
        gaits: draws,
        interactions: observed,
    } = observe(kept, chosen, per_env, seed, threads, progress)?;
    chosen
        .iter()
        .zip(&draws)
        .zip(&observed)
        .map(|((sample, test), seen)| {
            if test.is_empty() {
                return Err(OfflineError::Invalid(
                    "no held-out gaits: the kept repertoire is no larger than the interactions"
                        .into(),
                ));
            }
            let actual: Vec<[f64; 2]> = seen.iter().map(|i| i.displacement).collect();
            let bare: Vec<[f64; 2]> = test.iter().map(|&g| baselines[g].displacement).collect();
            let (xy, arc) =
                predict_endpoints(basis, &baselines, sample, &sample.interactions, test, eps)?;
            Ok(HeldOut {
                environment: sample.environment,
                gaits: test.len(),
                baseline_rmse: rmse(&bare, &actual),
                displacement_rmse: rmse(&xy, &actual),
                arc_rmse: rmse(&arc, &actual),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_predictive_score_is_the_gaussian_density_of_each_point() {
        let params = dynamics::GpParams {
            weights: vec![2.0],
            length_scales: vec![1.0],
            signal_variance: 0.5,
            noise_variance: 0.1,
        };
        let points = gp::Points::from_rows(&[[0.5], [-1.0]]).unwrap();
        let test = gp::Dataset::new(points.clone(), vec![1.5, -1.0])
            .unwrap()
            .with_noise_scale(vec![1.0, 3.0])
            .unwrap();
        // The prior: mean 2 x, variance 0.5 + 0.1 D.
        let score = predictive_score(&params, None, &test, &points).unwrap();
        let density = |y: f64, m: f64, v: f64| {
            -0.5 * ((2.0 * std::f64::consts::PI * v).ln() + (y - m).powi(2) / v)
        };
        let want = density(1.5, 1.0, 0.6) + density(-1.0, -2.0, 0.8);
        assert!((score.log_density - want).abs() < 1e-12, "{score:?}");
        assert_eq!(score.points, 2);
        assert!((score.rmse() - ((0.25 + 1.0) / 2.0_f64).sqrt()).abs() < 1e-12);
        // Conditioned on a point, the prediction there is surer.
        let train = gp::Dataset::new(gp::Points::from_rows(&[[0.5]]).unwrap(), vec![1.5]).unwrap();
        let near = gp::Dataset::new(gp::Points::from_rows(&[[0.5]]).unwrap(), vec![1.5]).unwrap();
        let at = gp::Points::from_rows(&[[0.5]]).unwrap();
        let before = predictive_score(&params, None, &near, &at).unwrap();
        let after = predictive_score(&params, Some(&train), &near, &at).unwrap();
        assert!(after.log_density > before.log_density);
    }
}
