//! Synthetic archives of many environments, for the clustering at a
//! fleet's scale (issue 29): [`Generator`] draws episodes, and
//! [`write_archive`] stores them as an archive robots could have uploaded
//! (`archive-proc synth-archive`, a fleet's seed archive at scale without
//! simulating its executions).
//!
//! How an archive is made ([`Generator`]): each environment is one GP per
//! output (mean X_d w, Matern 3/2 kernel, noise sigma_n^2 D per gait), and
//! an episode is 6-20 gaits drawn uniformly, its distortions one draw of
//! that GP at the gaits' coordinates. With `--offline DIR` the environments
//! are the simulator's: every other prior sample of `colearn offline` (each
//! the model fitted to one simulated environment's interactions) generates
//! episodes on the real basis coordinates and noise scales of the kept
//! repertoire, and the remaining samples are the clustering's prior, so no
//! episode's environment is a prior sample (as Table I's are not). Without
//! it, environments have random weights on 5-D coordinates of 400 gaits and
//! 128 prior samples lie near them.
//!

use anyhow::Result;
use dpmm::likelihood::EpisodeData;
use dynamics::GpParams;
use gp::{Dataset, Points};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::cluster::OfflineInputs;

/// Gaits of the synthetic repertoire.
const SYNTHETIC_GAITS: usize = 400;
/// Coordinates of the synthetic basis.
const SYNTHETIC_DIMS: usize = 5;
/// Prior samples of the synthetic prior.
const SYNTHETIC_SAMPLES: usize = 128;
/// Outputs (the displacement representation: dx, dy).
const OUTPUTS: usize = 2;

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(rand_distr::StandardNormal)
}

/// What generates a synthetic archive.
#[derive(Clone, Debug)]
pub struct Generator {
    /// Per output, every gait's coordinates.
    coordinates: Vec<Points>,
    /// Per output, every gait's noise scale D.
    scales: Vec<Vec<f64>>,
    /// Each environment's GP per output.
    environments: Vec<Vec<GpParams>>,
    /// Each environment's simulated setting, where it is one of the
    /// simulator's (a prior sample's).
    labels: Vec<Option<dynamics::EnvironmentLabel>>,
    /// The clustering's prior samples.
    pub samples: Vec<Vec<GpParams>>,
    /// What the archive is made of, for the report.
    pub description: String,
}

impl Generator {
    /// Random environments on a random basis.
    pub fn synthetic(environments: usize, seed: u64) -> Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let rows: Vec<Vec<f64>> = (0..SYNTHETIC_GAITS)
            .map(|_| (0..SYNTHETIC_DIMS).map(|_| normal(&mut rng)).collect())
            .collect();
        let points = Points::from_rows(&rows)?;
        let params = |w: Vec<f64>, noise: f64| GpParams {
            weights: w,
            length_scales: vec![1.5; SYNTHETIC_DIMS],
            signal_variance: 0.02,
            noise_variance: noise,
        };
        let weights: Vec<Vec<Vec<f64>>> = (0..environments)
            .map(|_| {
                (0..OUTPUTS)
                    .map(|_| {
                        (0..SYNTHETIC_DIMS)
                            .map(|_| 0.3 * normal(&mut rng))
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let envs = weights
            .iter()
            .map(|e| e.iter().map(|w| params(w.clone(), 0.01)).collect())
            .collect();
        let samples = (0..SYNTHETIC_SAMPLES)
            .map(|l| {
                let e = &weights[l % environments];
                e.iter()
                    .map(|w| {
                        let near = w.iter().map(|v| v + 0.05 * normal(&mut rng)).collect();
                        params(near, 0.01 + 0.005 * rng.random::<f64>())
                    })
                    .collect()
            })
            .collect();
        Ok(Self {
            coordinates: vec![points.clone(), points],
            scales: vec![vec![1.0; SYNTHETIC_GAITS]; OUTPUTS],
            environments: envs,
            labels: vec![None; environments],
            samples,
            description: format!(
                "synthetic: {environments} environments, random weights on {SYNTHETIC_DIMS}-D coordinates of {SYNTHETIC_GAITS} gaits, {SYNTHETIC_SAMPLES} prior samples near them"
            ),
        })
    }

    /// The simulator's environments: every other prior sample of `inputs`
    /// generates (up to `environments` of them), the others are the prior.
    pub fn offline(inputs: &OfflineInputs, environments: usize) -> Result<Self> {
        let repr = dynamics::Representation::Displacement;
        let all = inputs.sample_params(repr);
        anyhow::ensure!(
            all.len() >= 4,
            "{} prior samples: at least 4 are needed (half generate, half are the prior)",
            all.len()
        );
        let generating: Vec<Vec<GpParams>> =
            all.iter().step_by(2).take(environments).cloned().collect();
        let labels = inputs
            .priors
            .samples
            .iter()
            .step_by(2)
            .take(environments)
            .map(|s| Some(s.environment))
            .collect();
        let samples: Vec<Vec<GpParams>> = all.iter().skip(1).step_by(2).cloned().collect();
        let gaits: Vec<usize> = (0..inputs.kept.len()).collect();
        let scales =
            dpmm::observation::NoiseScales::new(&inputs.baselines, &inputs.priors.noise_epsilons);
        let mut coordinates = Vec::new();
        let mut per_gait = Vec::new();
        for output in dpmm::outputs_of(repr) {
            coordinates.push(dpmm::observation::inputs(&inputs.basis, output, &gaits)?);
            per_gait.push(
                gaits
                    .iter()
                    .map(|&g| {
                        let o = dpmm::Observed {
                            gait: g,
                            displacement: [0.0; 2],
                            arc: dynamics::ArcParams::new(0.0, 0.0, 0.0),
                        };
                        scales.of(output, &o)
                    })
                    .collect(),
            );
        }
        Ok(Self {
            description: format!(
                "the simulator's: {} environments (prior samples 0, 2, 4, ... of the offline directory), episodes on its {} kept gaits, the other {} samples as the prior",
                generating.len(),
                gaits.len(),
                samples.len()
            ),
            coordinates,
            scales: per_gait,
            environments: generating,
            labels,
            samples,
        })
    }

    /// Environments.
    pub fn environments(&self) -> usize {
        self.environments.len()
    }

    /// Environment `k`'s simulated setting, if it is one of the simulator's.
    pub fn label(&self, k: usize) -> Option<&dynamics::EnvironmentLabel> {
        self.labels.get(k).and_then(Option::as_ref)
    }

    /// `episodes` episodes, episode i from environment i mod E, and their
    /// environments.
    pub fn draw(&self, episodes: usize, seed: u64) -> Result<(Vec<EpisodeData>, Vec<usize>)> {
        let drawn = self.draw_episodes(episodes, seed)?;
        let truth = drawn.iter().map(|e| e.environment).collect();
        let data = drawn
            .iter()
            .map(|e| -> Result<EpisodeData> {
                let datasets = (0..OUTPUTS)
                    .map(|d| self.dataset(&e.gaits, d, &e.distortions[d]))
                    .collect::<Result<Vec<_>>>()?;
                Ok(EpisodeData {
                    interactions: e.gaits.len(),
                    datasets,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok((data, truth))
    }

    /// [`Self::draw`]'s episodes as gaits and distortions, the same draws.
    pub fn draw_episodes(&self, episodes: usize, seed: u64) -> Result<Vec<DrawnEpisode>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let gaits = self.coordinates[0].len();
        let mut drawn = Vec::with_capacity(episodes);
        for i in 0..episodes {
            let environment = i % self.environments.len();
            let n = rng.random_range(6..=20);
            let picked: Vec<usize> = (0..n).map(|_| rng.random_range(0..gaits)).collect();
            let distortions = (0..OUTPUTS)
                .map(|d| self.draw_output(&picked, d, &self.environments[environment][d], &mut rng))
                .collect::<Result<Vec<_>>>()?;
            drawn.push(DrawnEpisode {
                environment,
                gaits: picked,
                distortions,
            });
        }
        Ok(drawn)
    }

    /// Output `d`'s data set of distortions `y` at `gaits`.
    fn dataset(&self, gaits: &[usize], d: usize, y: &[f64]) -> Result<Dataset> {
        let coords = &self.coordinates[d];
        let rows: Vec<&[f64]> = gaits.iter().map(|&g| coords.row(g)).collect();
        let scale: Vec<f64> = gaits.iter().map(|&g| self.scales[d][g]).collect();
        Ok(Dataset::new(Points::from_rows(&rows)?, y.to_vec())?.with_noise_scale(scale)?)
    }

    /// One draw of output `d`'s GP at `gaits`: the distortions.
    fn draw_output(
        &self,
        gaits: &[usize],
        d: usize,
        params: &GpParams,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<f64>> {
        let model = dpmm::observation::model(params)?;
        let coords = &self.coordinates[d];
        let n = gaits.len();
        let scale: Vec<f64> = gaits.iter().map(|&g| self.scales[d][g]).collect();
        let cov = DMatrix::from_fn(n, n, |a, b| {
            let k = model
                .kernel
                .eval(coords.row(gaits[a]), coords.row(gaits[b]));
            if a == b {
                k + model.noise.variance_at(scale[a]) + 1e-10 * params.signal_variance
            } else {
                k
            }
        });
        let l = cov
            .cholesky()
            .ok_or_else(|| anyhow::anyhow!("an environment's covariance is not positive"))?
            .unpack();
        let z = DVector::from_fn(n, |_, _| normal(rng));
        let noise = l * z;
        Ok((0..n)
            .map(|a| {
                coords
                    .row(gaits[a])
                    .iter()
                    .zip(&params.weights)
                    .map(|(x, w)| x * w)
                    .sum::<f64>()
                    + noise[a]
            })
            .collect())
    }
}

/// One generated episode: its environment, its gaits and, per output (dx,
/// dy), its distortions (observed minus the gait's baseline).
#[derive(Clone, Debug, PartialEq)]
pub struct DrawnEpisode {
    /// The generating environment.
    pub environment: usize,
    /// The gaits executed, in order.
    pub gaits: Vec<usize>,
    /// Per output, each interaction's distortion.
    pub distortions: Vec<Vec<f64>>,
}

/// The robot id of environment `k`'s episodes in a written archive: far
/// from a fleet's robots (201, 202, ...), so a fleet seeded with it never
/// reuses an episode id.
pub const SYNTHETIC_ROBOT_BASE: u32 = 1_000_000;

/// What [`write_archive`] stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Written {
    /// Episodes stored.
    pub episodes: usize,
    /// Their interactions.
    pub interactions: usize,
    /// Generating environments.
    pub environments: usize,
}

/// Stores `episodes` episodes of `generator` (an offline one:
/// [`Generator::offline`] over `inputs`) drawn with `seed` into a new archive
/// `db` (refused if the file exists), each labelled with its generating
/// prior sample's environment (`synthetic K (LABEL)`), bound to the kept
/// repertoire; `progress(done)` after each episode.
///
/// Each interaction's (dx, dy) is the gait's baseline plus the drawn
/// distortion. The generator draws nothing else: the arc and the yaw
/// change stored are the baseline's (Sec. IV-C's arc of the default
/// environment) and no interaction collides, so the archive is for the
/// displacement representation (`dpmm-xy`) only. Episode `i` is the
/// `i`-th of robot [`SYNTHETIC_ROBOT_BASE`] + its environment, recorded at
/// `i` ms. Commits are [`crate::Durability::Normal`]: a bulk import.
pub fn write_archive(
    generator: &Generator,
    inputs: &OfflineInputs,
    episodes: usize,
    seed: u64,
    db: &std::path::Path,
    progress: &dyn Fn(usize),
) -> Result<Written> {
    anyhow::ensure!(
        generator.labels.iter().all(Option::is_some),
        "a stored archive needs the simulator's environments (--offline)"
    );
    anyhow::ensure!(
        !db.exists(),
        "{} exists: a synthetic archive is written to a new file",
        db.display()
    );
    let drawn = generator.draw_episodes(episodes, seed)?;
    let mut archive = crate::Archive::open_with(
        db,
        crate::ArchiveOptions {
            durability: crate::Durability::Normal,
            ..crate::ArchiveOptions::default()
        },
    )?;
    let kept = dynamics::RepertoireId::of(&inputs.kept);
    archive.bind_repertoire(kept, inputs.kept.len() as u32)?;
    let mut interactions = 0;
    for (i, e) in drawn.iter().enumerate() {
        let robot = SYNTHETIC_ROBOT_BASE + e.environment as u32;
        let episode = dynamics::Episode {
            id: dynamics::EpisodeId::new(robot, 0, i as u64),
            robot,
            repertoire: kept,
            recorded_at_ms: i as u64,
            interactions: e
                .gaits
                .iter()
                .enumerate()
                .map(|(k, &g)| {
                    let b = &inputs.baselines[g];
                    dynamics::EpisodeInteraction {
                        gait: g as u32,
                        displacement: [
                            b.displacement[0] + e.distortions[0][k],
                            b.displacement[1] + e.distortions[1][k],
                        ],
                        yaw_change: b.arc.omega * dynamics::EXECUTION_DURATION,
                        arc: b.arc,
                        collided: false,
                    }
                })
                .collect(),
        };
        interactions += episode.interactions.len();
        archive.store(&episode)?;
        let label = generator.labels[e.environment]
            .as_ref()
            .expect("checked above: every environment has its label");
        archive.set_label(
            episode.id,
            &format!("synthetic {} ({label})", e.environment),
            label,
        )?;
        progress(i + 1);
    }
    Ok(Written {
        episodes: drawn.len(),
        interactions,
        environments: generator.environments().min(episodes),
    })
}
