//! `colearn experiment dynamics`: how fast each learner's predictions of the
//! whole repertoire approach what the gaits actually do (Sec. VI-B, Fig.
//! 14-17).
//!
//! In each environment every gait is executed once, seeded: the "actual"
//! final displacements. A repetition then feeds a learner one random
//! interaction per step (a gait drawn without replacement and a fresh
//! seeded execution of it) and, before the first and after every step,
//! measures the error: the mean over the repertoire of the squared distance
//! between the predicted and the actual final positions. Every model sees
//! the same gaits and executions in a repetition, so the curves differ only
//! by the model. The mixtures' weights are recorded for Fig. 15.

use dynamics::{EnvironmentLabel, Repertoire};
use learner_proc::{Interaction, Learner, MixtureInputs, Model};
use offline::seeds::{Stage, derive};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Sec. VI-B: "20 steps" of one random interaction each.
pub const STEPS: usize = 20;
/// Sec. VI-B: the experiment is repeated 100 times.
pub const REPETITIONS: usize = 100;

/// One environment of the experiment.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedEnvironment {
    /// Its name in tables and figures (`env 1`, `unseen`).
    pub name: String,
    /// The key of its seeds: an environment gets the same actual outcomes
    /// and interactions whatever else the experiment holds (Fig. 17 runs
    /// the unseen one alone and must see what Fig. 16 saw).
    pub key: u64,
    /// The environment.
    pub label: EnvironmentLabel,
}

/// One adaptation experiment.
#[derive(Clone, Debug)]
pub struct AdaptationExperiment {
    /// The environments, each its own set of curves.
    pub environments: Vec<NamedEnvironment>,
    /// The learners compared.
    pub models: Vec<Model>,
    /// Repetitions per environment.
    pub repetitions: usize,
    /// Interactions per repetition.
    pub steps: usize,
    /// Seed of the actual outcomes, the gaits drawn and their executions.
    pub seed: u64,
    /// Threads (the results do not depend on it).
    pub threads: usize,
}

/// The error curves of one model in one environment.
#[derive(Clone, Debug, PartialEq)]
pub struct ErrorCurves {
    /// The environment's name.
    pub environment: String,
    /// The model's name.
    pub model: String,
    /// Per repetition, the error before the first step and after each.
    pub errors: Vec<Vec<f64>>,
}

impl ErrorCurves {
    /// Mean and standard deviation over the repetitions at each step.
    pub fn summary(&self) -> Vec<(f64, f64)> {
        let steps = self.errors.first().map_or(0, Vec::len);
        (0..steps)
            .map(|t| {
                let v: Vec<f64> = self.errors.iter().map(|e| e[t]).collect();
                let n = v.len().max(1) as f64;
                let mean = v.iter().sum::<f64>() / n;
                let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
                (mean, var.sqrt())
            })
            .collect()
    }
}

/// A mixture's weights in one environment.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightTraces {
    /// The environment's name.
    pub environment: String,
    /// The mixture model's name.
    pub model: String,
    /// Per repetition, per step (before the first and after each), the
    /// weights: one per cluster, then the new situation's.
    pub weights: Vec<Vec<Vec<f64>>>,
}

impl WeightTraces {
    /// The mean weight of every component at each step.
    pub fn mean(&self) -> Vec<Vec<f64>> {
        let Some(first) = self.weights.first() else {
            return Vec::new();
        };
        let n = self.weights.len() as f64;
        (0..first.len())
            .map(|t| {
                (0..first[t].len())
                    .map(|c| self.weights.iter().map(|r| r[t][c]).sum::<f64>() / n)
                    .collect()
            })
            .collect()
    }
}

/// What the experiment measured.
#[derive(Clone, Debug, PartialEq)]
pub struct AdaptationResults {
    /// Per environment and model.
    pub curves: Vec<ErrorCurves>,
    /// Per environment and mixture model.
    pub weights: Vec<WeightTraces>,
}

impl AdaptationResults {
    /// The weights of mixture model `model` in environment `environment`.
    pub fn weights_of(&self, environment: &str, model: &str) -> Option<&WeightTraces> {
        self.weights
            .iter()
            .find(|w| w.environment == environment && w.model == model)
    }
}

/// One repetition: per model its error curve, and its weights per step
/// (empty for a model that is no mixture).
type Repetition = (Vec<Vec<f64>>, Vec<Vec<Vec<f64>>>);

/// The mixture inputs of `model` among `mixtures`: the one whose system
/// has the model's representation (none for a model that is no mixture).
pub fn mixture_for(model: Model, mixtures: &[MixtureInputs]) -> Option<&MixtureInputs> {
    let representation = model.representation()?;
    mixtures
        .iter()
        .find(|m| m.system.representation == representation)
}

/// The error of a table of predicted means against the actual outcomes:
/// the mean over gaits of the squared distance.
pub fn prediction_error(mean: &[[f64; 2]], actual: &[[f64; 2]]) -> f64 {
    let sum: f64 = mean
        .iter()
        .zip(actual)
        .map(|(p, a)| (p[0] - a[0]).powi(2) + (p[1] - a[1]).powi(2))
        .sum();
    sum / actual.len().max(1) as f64
}

/// Every gait's final displacement from one seeded execution in `label`.
fn actual_outcomes(
    kept: &Repertoire,
    label: &EnvironmentLabel,
    seed: u64,
    env: u64,
    threads: usize,
) -> anyhow::Result<Vec<[f64; 2]>> {
    let gaits: Vec<usize> = (0..kept.len()).collect();
    Ok(parallel::map_ordered(
        &gaits,
        threads,
        || Ok(()),
        |(), _, &g| {
            let s = derive(seed, Stage::AdaptationActual, &[env, g as u64]);
            offline::execution::run(&kept.gaits()[g], g, label, s).map(|(o, _)| o.displacement)
        },
    )?)
}

/// One repetition's interactions: `steps` distinct gaits and a fresh
/// execution of each.
fn interactions(
    kept: &Repertoire,
    label: &EnvironmentLabel,
    seed: u64,
    env: u64,
    rep: usize,
    steps: usize,
) -> anyhow::Result<Vec<Interaction>> {
    let mut rng = ChaCha8Rng::seed_from_u64(derive(
        seed,
        Stage::AdaptationInteractions,
        &[env, rep as u64],
    ));
    let gaits = rand::seq::index::sample(&mut rng, kept.len(), steps.min(kept.len())).into_vec();
    gaits
        .iter()
        .enumerate()
        .map(|(k, &g)| {
            let s = derive(
                seed,
                Stage::AdaptationInteractions,
                &[env, rep as u64, k as u64 + 1],
            );
            let (o, _) = offline::execution::run(&kept.gaits()[g], g, label, s)?;
            // The turn as the simulator reports it (`sim_proc::world`).
            Ok(Interaction::with_arc(g, o.displacement, o.arc))
        })
        .collect()
}

/// Runs the experiment, each mixture model over the system of its
/// representation among `mixtures`; `progress(done, total)` after every
/// repetition.
pub fn run(
    experiment: &AdaptationExperiment,
    kept: &Repertoire,
    mixtures: &[MixtureInputs],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> anyhow::Result<AdaptationResults> {
    anyhow::ensure!(
        experiment.steps >= 1 && experiment.repetitions >= 1,
        "the experiment needs at least one step and one repetition"
    );
    let (models, steps) = (&experiment.models, experiment.steps);
    let mut curves = Vec::new();
    let mut weights = Vec::new();
    let total = experiment.environments.len() * experiment.repetitions;
    let done = std::sync::atomic::AtomicUsize::new(0);
    for env in &experiment.environments {
        let actual = actual_outcomes(
            kept,
            &env.label,
            experiment.seed,
            env.key,
            experiment.threads,
        )?;
        let reps: Vec<usize> = (0..experiment.repetitions).collect();
        // Per repetition: per model the error curve, and the mixture's weights.
        let runs = parallel::map_ordered(
            &reps,
            experiment.threads,
            || -> anyhow::Result<Vec<Box<dyn Learner + Send>>> {
                models
                    .iter()
                    .map(|&m| Ok(m.learner_with(kept, steps, mixture_for(m, mixtures))?))
                    .collect()
            },
            |learners, _, &rep| -> anyhow::Result<Repetition> {
                let seen = interactions(kept, &env.label, experiment.seed, env.key, rep, steps)?;
                let mut errors = Vec::with_capacity(learners.len());
                let mut traces = Vec::with_capacity(learners.len());
                for learner in learners.iter_mut() {
                    learner.reset();
                    let mut curve = Vec::with_capacity(steps + 1);
                    let mut trace = Vec::new();
                    let mut record = |l: &dyn Learner, curve: &mut Vec<f64>| {
                        let table = l.predictions();
                        curve.push(prediction_error(&table.mean, &actual));
                        if !table.weights.is_empty() {
                            trace.push(table.weights.clone());
                        }
                    };
                    record(learner.as_ref(), &mut curve);
                    for i in &seen {
                        learner.observe(i)?;
                        record(learner.as_ref(), &mut curve);
                    }
                    errors.push(curve);
                    traces.push(trace);
                }
                progress(
                    done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
                    total,
                );
                Ok((errors, traces))
            },
        )?;
        for (m, model) in models.iter().enumerate() {
            curves.push(ErrorCurves {
                environment: env.name.clone(),
                model: model.name().to_string(),
                errors: runs.iter().map(|(errs, _)| errs[m].clone()).collect(),
            });
        }
        for (m, model) in models.iter().enumerate() {
            if runs.iter().any(|(_, t)| !t[m].is_empty()) {
                weights.push(WeightTraces {
                    environment: env.name.clone(),
                    model: model.name().to_string(),
                    weights: runs.iter().map(|(_, t)| t[m].clone()).collect(),
                });
            }
        }
    }
    Ok(AdaptationResults { curves, weights })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_error_is_the_mean_squared_distance() {
        let actual = [[1.0, 0.0], [0.0, 2.0]];
        assert_eq!(prediction_error(&actual, &actual), 0.0);
        // (1^2 + 0) and (0 + 2^2) over two gaits.
        assert_eq!(prediction_error(&[[0.0, 0.0], [0.0, 0.0]], &actual), 2.5);
    }

    #[test]
    fn summaries_are_over_repetitions() {
        let c = ErrorCurves {
            environment: "env 1".into(),
            model: "rte".into(),
            errors: vec![vec![1.0, 3.0], vec![3.0, 3.0]],
        };
        assert_eq!(c.summary(), vec![(2.0, 1.0), (3.0, 0.0)]);
        let w = WeightTraces {
            environment: "env 1".into(),
            model: "dpmm-xy".into(),
            weights: vec![vec![vec![0.5, 0.5]], vec![vec![1.0, 0.0]]],
        };
        assert_eq!(w.mean(), vec![vec![0.75, 0.25]]);
    }
}
