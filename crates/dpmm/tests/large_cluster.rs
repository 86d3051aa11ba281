//! The sampler's large-cluster branch (Eq. 46-47) and its Eq. 16 posterior,
//! against a brute force written from the equations with the gp crate's
//! own GLS and likelihood, on a small archive whose clusters are large:
//! five episodes of two environments, every partition enumerated.

mod common;
use common::{log_sum_exp, partitions};
use dpmm::gibbs::{Clustering, GibbsConfig};
use dpmm::likelihood::{EpisodeData, LikelihoodTable};
use dpmm::observation::model;
use dynamics::GpParams;
use gp::{Dataset, Points};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Interactions per episode; two episodes make a large cluster.
const INTERACTIONS: usize = 12;
const THRESHOLD: usize = 20;

/// Two environments' mean weights, on two outputs of two dimensions.
const WEIGHTS: [[[f64; 2]; 2]; 2] = [[[1.0, -0.5], [0.3, 0.8]], [[-0.6, 0.9], [1.1, -0.2]]];

fn params(weights: [f64; 2], length: f64, noise: f64) -> GpParams {
    GpParams {
        weights: weights.to_vec(),
        length_scales: vec![length, length * 1.5],
        signal_variance: 0.05,
        noise_variance: noise,
    }
}

/// Episodes 0-2 of environment 0, 3-4 of environment 1; prior samples near
/// each environment's weights (but not at them, so the GLS refit matters)
/// and one between.
fn archive() -> (Vec<EpisodeData>, Vec<Vec<GpParams>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let envs = [0, 0, 0, 1, 1];
    let episodes = envs
        .iter()
        .map(|&e| {
            let x: Vec<[f64; 2]> = (0..INTERACTIONS)
                .map(|_| [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)])
                .collect();
            let datasets = (0..2)
                .map(|d| {
                    let w = WEIGHTS[e][d];
                    let y = x
                        .iter()
                        .map(|p| w[0] * p[0] + w[1] * p[1] + 0.1 * rng.random_range(-1.0..1.0))
                        .collect();
                    Dataset::new(Points::from_rows(&x).unwrap(), y).unwrap()
                })
                .collect();
            EpisodeData {
                interactions: INTERACTIONS,
                datasets,
            }
        })
        .collect();
    let near = |e: usize, shift: f64, length: f64| {
        (0..2)
            .map(|d| {
                let w = WEIGHTS[e][d];
                params([w[0] + shift, w[1] - shift], length, 0.01)
            })
            .collect::<Vec<_>>()
    };
    let between: Vec<GpParams> = (0..2)
        .map(|d| {
            let (a, b) = (WEIGHTS[0][d], WEIGHTS[1][d]);
            params([(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0], 0.8, 0.02)
        })
        .collect();
    let samples = vec![
        near(0, 0.15, 0.7),
        near(0, -0.1, 1.2),
        near(1, 0.12, 0.9),
        near(1, -0.2, 0.6),
        between,
    ];
    (episodes, samples)
}

/// log p(y_i | the cluster of `members`) from the equations: a new cluster
/// averages over the samples (Eq. 44); a small one weighs them by how well
/// they explain its members (Eq. 44-45); a large one (members' interactions
/// at least the threshold) takes the sample that explains it best and the
/// GLS weights refitted over its members (Eq. 46-47), by the gp crate.
fn predictive(
    i: usize,
    members: &[usize],
    episodes: &[EpisodeData],
    samples: &[Vec<GpParams>],
    table: &LikelihoodTable,
) -> f64 {
    let row = table.row(i);
    if members.is_empty() {
        return log_sum_exp(row) - (row.len() as f64).ln();
    }
    let sum: Vec<f64> = (0..samples.len())
        .map(|l| members.iter().map(|&k| table.row(k)[l]).sum())
        .collect();
    let interactions: usize = members.iter().map(|&k| episodes[k].interactions).sum();
    if interactions >= THRESHOLD {
        let best = (0..sum.len())
            .max_by(|&a, &b| sum[a].total_cmp(&sum[b]))
            .unwrap();
        return (0..samples[best].len())
            .map(|d| {
                let mut m = model(&samples[best][d]).unwrap();
                let data: Vec<Dataset> = members
                    .iter()
                    .map(|&k| episodes[k].datasets[d].clone())
                    .collect();
                m.mean.weights = Some(gp::gls_weights(&m, &data).unwrap());
                m.log_marginal_likelihood(&episodes[i].datasets[d]).unwrap()
            })
            .sum();
    }
    let joint: Vec<f64> = row.iter().zip(&sum).map(|(a, b)| a + b).collect();
    log_sum_exp(&joint) - log_sum_exp(&sum)
}

/// Eq. 16 of a partition (each term with i in its cluster; the constant
/// dropped, as the sampler drops it), alpha 1.
fn log_posterior(
    partition: &[usize],
    episodes: &[EpisodeData],
    samples: &[Vec<GpParams>],
    table: &LikelihoodTable,
) -> f64 {
    let clusters = partition.iter().max().map_or(0, |m| m + 1);
    (0..clusters)
        .map(|j| {
            let members: Vec<usize> = (0..partition.len())
                .filter(|&i| partition[i] == j)
                .collect();
            let ln_gamma: f64 = (1..members.len()).map(|k| (k as f64).ln()).sum();
            ln_gamma
                + members
                    .iter()
                    .map(|&i| predictive(i, &members, episodes, samples, table))
                    .sum::<f64>()
        })
        .sum()
}

fn setup() -> (Vec<EpisodeData>, Vec<Vec<GpParams>>, LikelihoodTable) {
    let (episodes, samples) = archive();
    let table = LikelihoodTable::compute(&episodes, &samples, 1).unwrap();
    (episodes, samples, table)
}

fn config(seed: u64, sweeps: usize) -> GibbsConfig {
    GibbsConfig {
        sweeps,
        seed,
        large_threshold: THRESHOLD,
        ..GibbsConfig::default()
    }
}

#[test]
fn a_large_clusters_predictive_is_its_best_samples_kernel_with_gls_weights() {
    let (episodes, samples, table) = setup();
    let mut c = Clustering::new(&table, &episodes, &samples, config(0, 1)).unwrap();
    let mut large = 0;
    for i in 0..episodes.len() {
        let others: Vec<usize> = (0..episodes.len()).filter(|&k| k != i).collect();
        // Every subset of the other episodes.
        for mask in 0..(1u32 << others.len()) {
            let members: Vec<usize> = others
                .iter()
                .enumerate()
                .filter(|(b, _)| mask & (1 << b) != 0)
                .map(|(_, &k)| k)
                .collect();
            large += usize::from(members.len() * INTERACTIONS >= THRESHOLD);
            let sampler = c.log_predictive_given(i, &members).unwrap();
            let brute = predictive(i, &members, &episodes, &samples, &table);
            assert!(
                (sampler - brute).abs() <= 1e-8 * brute.abs().max(1.0),
                "episode {i}, cluster {members:?}: sampler {sampler}, equations {brute}"
            );
        }
    }
    // Most of the clusters checked took the large branch.
    assert!(large > 40, "{large}");
}

#[test]
fn the_sampler_finds_the_best_partition_of_the_brute_force_posterior() {
    let (episodes, samples, table) = setup();
    let all = partitions(episodes.len());
    assert_eq!(all.len(), 52); // Bell(5)
    let scored: Vec<(f64, &Vec<usize>)> = all
        .iter()
        .map(|p| (log_posterior(p, &episodes, &samples, &table), p))
        .collect();
    let (best, best_partition) = scored.iter().max_by(|a, b| a.0.total_cmp(&b.0)).unwrap();
    // The environments, as the data were drawn.
    assert_eq!(**best_partition, [0, 0, 0, 1, 1]);
    for seed in 0..3 {
        let run = Clustering::new(&table, &episodes, &samples, config(seed, 60))
            .unwrap()
            .run()
            .unwrap();
        assert_eq!(run.assignment, **best_partition, "seed {seed}");
        assert!(
            (run.log_posterior - best).abs() <= 1e-8 * best.abs(),
            "seed {seed}: sampler {} against {best}",
            run.log_posterior
        );
    }
}

#[test]
fn cluster_models_refit_a_large_cluster_and_keep_a_small_ones_best_sample() {
    let (episodes, samples, table) = setup();
    let factor = 4.0;
    let assignment = [0, 0, 0, 1, 2];
    let models = dpmm::system::cluster_models(
        &assignment,
        &table,
        &episodes,
        &samples,
        THRESHOLD,
        &dpmm::system::Refit::new(&gp::MleConfig::default(), factor),
    )
    .unwrap();
    assert_eq!(models.len(), 3);
    for (j, m) in models.iter().enumerate() {
        let members: Vec<usize> = (0..5).filter(|&i| assignment[i] == j).collect();
        assert_eq!(m.episodes as usize, members.len());
        assert_eq!(m.interactions as usize, members.len() * INTERACTIONS);
        // The sample that explains the members best.
        let score = |l: usize| members.iter().map(|&k| table.row(k)[l]).sum::<f64>();
        let best = (0..samples.len())
            .max_by(|&a, &b| score(a).total_cmp(&score(b)))
            .unwrap();
        assert_eq!(m.prior_sample as usize, best, "cluster {j}");
        assert_eq!(m.refitted, members.len() * INTERACTIONS >= THRESHOLD);
        if !m.refitted {
            assert_eq!(m.params, samples[best], "cluster {j}");
            continue;
        }
        for d in 0..2 {
            let (fit, start) = (&m.params[d], &samples[best][d]);
            // The refit's weights are nearer the environment's than its
            // sample's, and its noise, calibrated as the samples' are, no
            // lower than the sample's.
            let off = |w: &[f64]| {
                w.iter()
                    .zip(WEIGHTS[0][d])
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
            };
            assert!(
                off(&fit.weights) < off(&start.weights),
                "output {d}: {:?} against {:?}",
                fit.weights,
                start.weights
            );
            assert!(fit.noise_variance >= start.noise_variance * (1.0 - 1e-9));
        }
    }
}

#[test]
fn a_refit_on_a_sample_started_warm_reaches_the_cold_refits_maximum() {
    let (episodes, samples, table) = setup();
    let factor = 4.0;
    let mle = gp::MleConfig::default();
    let assignment = [0, 0, 0, 1, 1];
    let models = |refit: &dpmm::system::Refit| {
        dpmm::system::cluster_models(&assignment, &table, &episodes, &samples, THRESHOLD, refit)
            .unwrap()
    };
    // Kernels fitted on a sample of 2 of a cluster's episodes, so that
    // cluster 0 (3 episodes) is refitted on a sample and may start warm.
    let cold_refit = dpmm::system::Refit {
        max_episodes: 2,
        ..dpmm::system::Refit::new(&mle, factor)
    };
    let cold = models(&cold_refit);
    let objective = |params: &[GpParams]| {
        let mut total = (0.0, 0);
        for (d, p) in params.iter().enumerate() {
            let data: Vec<Dataset> = (0..3).map(|i| episodes[i].datasets[d].clone()).collect();
            let (o, n) = dpmm::system::refit_objective(0, p, &data, &cold_refit).unwrap();
            total = (total.0 + o, total.1 + n);
        }
        total.0 / total.1 as f64
    };
    let best = objective(&cold[0].params);
    // Warm from the cold maximum itself, and from a kernel twice as long
    // with twice the noise: both end at it (per interaction).
    let far: Vec<GpParams> = cold[0]
        .params
        .iter()
        .map(|p| GpParams {
            length_scales: p.length_scales.iter().map(|l| 2.0 * l).collect(),
            noise_variance: 2.0 * p.noise_variance,
            ..p.clone()
        })
        .collect();
    for start in [cold[0].params.clone(), far.clone()] {
        let warm = models(&dpmm::system::Refit {
            warm: vec![Some(start.clone()), Some(start)],
            ..cold_refit.clone()
        });
        let reached = objective(&warm[0].params);
        assert!(
            reached > best - 1e-3,
            "warm {reached} against cold {best} per interaction"
        );
        // The noise floor holds, and cluster 1 (2 episodes, fitted whole)
        // ignores its warm start.
        for (w, sample) in warm[0]
            .params
            .iter()
            .zip(&samples[cold[0].prior_sample as usize])
        {
            assert!(w.noise_variance >= sample.noise_variance * (1.0 - 1e-9));
        }
        assert_eq!(warm[1], cold[1]);
    }
    assert!(
        objective(&far) < best - 1e-3,
        "the far start is not the maximum"
    );
}

#[test]
fn refit_output_is_the_published_refit_and_its_box_floor_lets_the_noise_below_the_sample() {
    let (episodes, samples, table) = setup();
    // A calibration factor below 1 puts the sample's uncalibrated noise (the
    // floor) far above the data's scatter (0.1 U(-1, 1): variance 0.0033).
    let factor = 0.1;
    let assignment = [0, 0, 0, 1, 1];
    let mle = gp::MleConfig::default();
    let published = dpmm::system::cluster_models(
        &assignment,
        &table,
        &episodes,
        &samples,
        THRESHOLD,
        &dpmm::system::Refit::new(&mle, factor),
    )
    .unwrap();
    let best = published[0].prior_sample as usize;
    for (d, start) in samples[best].iter().enumerate() {
        let data: Vec<Dataset> = (0..3).map(|i| episodes[i].datasets[d].clone()).collect();
        let floor = start.noise_variance / factor;
        let sample =
            dpmm::system::refit_output(0, start, &data, &dpmm::system::Refit::new(&mle, factor))
                .unwrap();
        assert_eq!(sample, published[0].params[d], "output {d}");
        assert!(sample.noise_variance / factor >= floor * (1.0 - 1e-9));
        let free = dpmm::system::refit_output(
            0,
            start,
            &data,
            &dpmm::system::Refit {
                noise_floor: dpmm::system::RefitNoiseFloor::Box,
                ..dpmm::system::Refit::new(&mle, factor)
            },
        )
        .unwrap();
        assert!(
            free.noise_variance / factor < 0.5 * floor,
            "output {d}: {} against the floor {floor}",
            free.noise_variance / factor
        );
    }
}
