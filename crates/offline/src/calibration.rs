//! The prior samples' noise, calibrated on the prior's own data (a project
//! choice; the paper is silent).
//!
//! Each sample's noise is fitted by maximum likelihood to 32-64 executions
//! in one environment. The clustering then uses a sample to explain
//! episodes of *other* environments, and compares joining a cluster with
//! starting a new one, whose term (Eq. 44) is dominated by the one nearest
//! sample: with the fitted noise, an episode is explained by its own
//! nearest sample so much better than by its environment's cluster that
//! every environment splits. Measured on Table I's data (paper preset,
//! displacement): 11-13 clusters at the fitted noise, 5 at 4 times it, 4
//! (no episode misclassified) at 8 times it. Scoring how well a sample set
//! *predicts* an environment's episodes picks the fitted noise (it is the
//! most likely), so the factor is chosen by the clustering itself:
//!
//! the samples are split in two halves (even and odd); one half is the
//! prior, and the other's interactions, cut into episodes of [`CHUNK`]
//! interactions, are clustered by the sampler ([`VALIDATION_SWEEPS`]
//! sweeps) over that prior, once for every factor of [`FACTORS`]; then the
//! halves swap (two folds). The factor whose clusters best keep each
//! environment's episodes together and different damage states apart
//! ([`pair_score`], the mean of the two folds; ties to the smaller factor)
//! is applied to every sample's noise variance, per representation. None of the
//! clustering's own data is used, and no validation environment has its own
//! sample in the prior, as an environment in the field never has. (Scoring
//! by the adjusted Rand index against the damage states instead asks the
//! clustering to merge environments of one damage across the whole friction
//! and torque range, which arc, sensitive to torque, never does: it chose
//! x6 for arc and Table I's arc clustering stayed at ARI 0.32-0.41; with the
//! pair score, x24 and 0.62-0.68. Those were Table I's figures, a test
//! set; the score and the grid's end were decided again on validation
//! archives of held-out prior environments, by rules stated first:
//! `docs/method.md` item 19, `examples/clustering_evidence.rs`.)

use dpmm::gibbs::{Clustering, GibbsConfig};
use dpmm::likelihood::{EpisodeData, LikelihoodTable};
use dpmm::observation::Observed;
use dynamics::{Baseline, DistortionBasis, GpParams, NoiseEpsilons, PriorSample, Representation};

use crate::error::Result;

/// The factors tried. The grid ends at x16: on validation archives of
/// held-out prior environments the picks of the grid to x32 clustered
/// worse than those of this one (`docs/method.md` item 19, the rule stated
/// before the test; `clustering_evidence` example).
pub const FACTORS: [f64; 9] = [1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0];
/// Interactions per validation episode: Table I's mean length (6-20).
pub const CHUNK: usize = 13;
/// A last, shorter piece of an environment's interactions is an episode
/// when it has at least this many (Table I's shortest).
pub const SHORTEST: usize = 6;
/// Sweeps of each validation clustering.
pub const VALIDATION_SWEEPS: usize = 50;

/// What the calibration found for one representation.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The factor chosen.
    pub factor: f64,
    /// The validation clusterings' [`pair_score`], the mean of the two
    /// folds, at every factor of [`FACTORS`].
    pub scores: Vec<f64>,
}

/// Chooses the noise factor of `representation` for `samples`, seeded.
pub fn calibrate(
    basis: &DistortionBasis,
    baselines: &[Baseline],
    samples: &[PriorSample],
    representation: Representation,
    eps: &NoiseEpsilons,
    seed: u64,
    threads: usize,
) -> Result<Calibration> {
    let (even, odd) = halves(samples);
    if even.is_empty() || odd.is_empty() || distinct_damage(&even) < 2 || distinct_damage(&odd) < 2
    {
        return Ok(Calibration {
            factor: 1.0,
            scores: Vec::new(),
        });
    }
    // Two folds, each half the prior of the other's episodes: one half's
    // score is noisy (at the paper's preset the two best factors of one
    // fold were 0.005 apart).
    let mut folds = Vec::with_capacity(2);
    for (prior, validation) in [(&even, &odd), (&odd, &even)] {
        let v = ValidationEpisodes::of(basis, baselines, validation, representation, eps)?;
        let prior: Vec<Vec<GpParams>> = prior
            .iter()
            .map(|s| s.params(representation).to_vec())
            .collect();
        let runs = factor_clusterings(&v.episodes, &prior, &FACTORS, seed, threads)?;
        folds.push(
            runs.iter()
                .map(|found| pair_score(&v.damage, &v.environment, found))
                .collect::<Vec<f64>>(),
        );
    }
    let scores: Vec<f64> = (0..FACTORS.len())
        .map(|k| 0.5 * (folds[0][k] + folds[1][k]))
        .collect();
    Ok(Calibration {
        factor: FACTORS[best_factor(&scores, FACTORS.len())],
        scores,
    })
}

/// The two folds' halves of `samples`: the even and the odd ones.
pub fn halves(samples: &[PriorSample]) -> (Vec<&PriorSample>, Vec<&PriorSample>) {
    (
        samples.iter().step_by(2).collect(),
        samples.iter().skip(1).step_by(2).collect(),
    )
}

/// The index of the best of the first `up_to` `scores`, the first (the
/// smallest factor's) of equal ones.
pub fn best_factor(scores: &[f64], up_to: usize) -> usize {
    let mut best = 0;
    for (k, s) in scores.iter().enumerate().take(up_to) {
        if *s > scores[best] {
            best = k;
        }
    }
    best
}

/// The damage of a sample's environment (0 intact, else the leg).
pub fn damage(s: &PriorSample) -> usize {
    s.environment.damaged_leg.map_or(0, usize::from)
}

/// Distinct damage states among `samples`.
fn distinct_damage(samples: &[&PriorSample]) -> usize {
    let mut d: Vec<usize> = samples.iter().map(|s| damage(s)).collect();
    d.sort_unstable();
    d.dedup();
    d.len()
}

/// A fold's validation episodes: its samples' interactions cut into
/// episodes of [`CHUNK`], with each episode's damage and environment.
#[derive(Clone, Debug)]
pub struct ValidationEpisodes {
    /// The episodes as the clustering sees them.
    pub episodes: Vec<EpisodeData>,
    /// Each episode's damage ([`damage`]).
    pub damage: Vec<usize>,
    /// Each episode's environment (its sample's index in the fold).
    pub environment: Vec<usize>,
}

impl ValidationEpisodes {
    /// The episodes of `validation` in `representation`.
    pub fn of(
        basis: &DistortionBasis,
        baselines: &[Baseline],
        validation: &[&PriorSample],
        representation: Representation,
        eps: &NoiseEpsilons,
    ) -> Result<Self> {
        Self::with(validation, |observed| {
            EpisodeData::new(basis, baselines, observed, representation, eps).map_err(Into::into)
        })
    }

    /// The episodes of `validation`, each made by `data` from its
    /// interactions (a noise model's variant, for the offline evidence).
    pub fn with(
        validation: &[&PriorSample],
        mut data: impl FnMut(&[Observed]) -> Result<EpisodeData>,
    ) -> Result<Self> {
        let mut v = Self {
            episodes: Vec::new(),
            damage: Vec::new(),
            environment: Vec::new(),
        };
        for (e, s) in validation.iter().enumerate() {
            for c in s.interactions.chunks(CHUNK).filter(|c| c.len() >= SHORTEST) {
                let observed: Vec<Observed> = c.iter().map(Observed::from).collect();
                v.episodes.push(data(&observed)?);
                v.damage.push(damage(s));
                v.environment.push(e);
            }
        }
        Ok(v)
    }
}

/// The assignment of `episodes` clustered by the sampler
/// ([`VALIDATION_SWEEPS`], `seed`) over `prior` (each sample's parameters
/// per output) with every noise variance times each of `factors`
/// ([`FACTORS`] but for the offline evidence).
pub fn factor_clusterings(
    episodes: &[EpisodeData],
    prior: &[Vec<GpParams>],
    factors: &[f64],
    seed: u64,
    threads: usize,
) -> Result<Vec<Vec<usize>>> {
    factors
        .iter()
        .map(|&f| {
            let scaled = scaled_noise(prior, f);
            let table = LikelihoodTable::compute(episodes, &scaled, threads)?;
            let config = GibbsConfig {
                sweeps: VALIDATION_SWEEPS,
                seed,
                ..GibbsConfig::default()
            };
            let run = Clustering::new(&table, episodes, &scaled, config)?.run()?;
            Ok(run.assignment)
        })
        .collect()
}

/// `prior` with every noise variance times `factor`.
pub fn scaled_noise(prior: &[Vec<GpParams>], factor: f64) -> Vec<Vec<GpParams>> {
    prior
        .iter()
        .map(|outputs| {
            outputs
                .iter()
                .cloned()
                .map(|mut p| {
                    p.noise_variance *= factor;
                    p
                })
                .collect()
        })
        .collect()
}

/// How well `found` keeps each environment's episodes together and
/// different damage states apart: the mean of the fraction of same-
/// environment pairs in one cluster and the fraction of different-damage
/// pairs in different clusters. Pairs of two environments with the same
/// damage do not count: whether such neighbours merge is the data's to say
/// (Table I's environments differ by their damage).
pub fn pair_score(damage: &[usize], environment: &[usize], found: &[usize]) -> f64 {
    let (mut together, mut same, mut apart, mut different) = (0usize, 0usize, 0usize, 0usize);
    for a in 0..found.len() {
        for b in a + 1..found.len() {
            if environment[a] == environment[b] {
                same += 1;
                together += usize::from(found[a] == found[b]);
            } else if damage[a] != damage[b] {
                different += 1;
                apart += usize::from(found[a] != found[b]);
            }
        }
    }
    let frac = |n: usize, d: usize| if d == 0 { 1.0 } else { n as f64 / d as f64 };
    0.5 * (frac(together, same) + frac(apart, different))
}

/// Multiplies every sample's noise variance of `representation` by `factor`.
pub fn apply(samples: &mut [PriorSample], representation: Representation, factor: f64) {
    for s in samples {
        for p in s.params_mut(representation) {
            p.noise_variance *= factor;
        }
    }
}
