//! The sampler at a fleet's scale against the exact one (issue 29): the
//! large clusters' running GLS sums against sums recomputed from the
//! members; the incremental sweeps' stationary distribution against the
//! exact posterior, enumerated; the result on one thread and on several.

mod common;
use common::{log_sum_exp, partitions};
use dpmm::gibbs::{Clustering, GibbsConfig, Visits};
use dpmm::likelihood::{EpisodeData, LikelihoodTable};
use dpmm::stats::StatsColumns;
use dynamics::GpParams;
use gp::{Dataset, Points};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `n` episodes of two environments on 3-D coordinates, two outputs.
fn archive(n: usize, seed: u64) -> (Vec<EpisodeData>, Vec<Vec<GpParams>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let weights = [
        [[0.8, -0.4, 0.2], [0.1, 0.5, -0.3]],
        [[-0.5, 0.6, 0.1], [0.7, -0.2, 0.4]],
    ];
    let episodes = (0..n)
        .map(|i| {
            let env = i % 2;
            let m = rng.random_range(6..=14);
            let x: Vec<[f64; 3]> = (0..m)
                .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
                .collect();
            let datasets = (0..2)
                .map(|d| {
                    let w = weights[env][d];
                    let y = x
                        .iter()
                        .map(|p| {
                            p.iter().zip(w).map(|(a, b)| a * b).sum::<f64>()
                                + 0.1 * rng.random_range(-1.0..1.0)
                        })
                        .collect();
                    let scale = (0..m).map(|_| rng.random_range(0.5..2.0)).collect();
                    Dataset::new(Points::from_rows(&x).unwrap(), y)
                        .unwrap()
                        .with_noise_scale(scale)
                        .unwrap()
                })
                .collect();
            EpisodeData {
                interactions: m,
                datasets,
            }
        })
        .collect();
    let samples = (0..6)
        .map(|l| {
            (0..2)
                .map(|d| GpParams {
                    weights: weights[l % 2][d]
                        .iter()
                        .map(|w| w + 0.1 * (l as f64 - 2.5))
                        .collect(),
                    length_scales: vec![0.6 + 0.1 * l as f64, 1.0, 1.4],
                    signal_variance: 0.03,
                    noise_variance: 0.01 + 0.002 * l as f64,
                })
                .collect()
        })
        .collect();
    (episodes, samples)
}

#[test]
fn running_gls_sums_equal_the_sums_recomputed_from_the_members() {
    let (episodes, samples) = archive(40, 1);
    let mut stats = StatsColumns::new(&samples, 2);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let sample = 3;
    // A cluster that 2000 episodes join and leave at random.
    let mut members: Vec<usize> = Vec::new();
    let mut running = stats.zero_sums();
    for _ in 0..2000 {
        let i = rng.random_range(0..episodes.len());
        if let Some(at) = members.iter().position(|&k| k == i) {
            members.swap_remove(at);
            stats
                .accumulate(i, sample, -1.0, &mut running, &episodes, &samples)
                .unwrap();
        } else {
            members.push(i);
            stats
                .accumulate(i, sample, 1.0, &mut running, &episodes, &samples)
                .unwrap();
        }
    }
    assert!(members.len() > 5);
    // The unpooled model: the gp crate's GLS over the members' data sets.
    for d in 0..2 {
        let model = dpmm::observation::model(&samples[sample][d]).unwrap();
        let data: Vec<Dataset> = members
            .iter()
            .map(|&k| episodes[k].datasets[d].clone())
            .collect();
        let want = gp::gls_weights(&model, &data).unwrap();
        let got = running.weights().unwrap();
        for (a, b) in got[d].iter().zip(&want) {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "output {d}: {a} vs {b}"
            );
        }
    }
    // And each member's likelihood under the pooled weights, packed,
    // against the gp crate's.
    let weights = running.weights().unwrap();
    for &k in &members {
        let got = stats
            .log_likelihood(k, sample, &weights, &episodes, &samples)
            .unwrap();
        let want: f64 = (0..2)
            .map(|d| {
                let mut p = samples[sample][d].clone();
                p.weights = weights[d].iter().copied().collect();
                dpmm::observation::model(&p)
                    .unwrap()
                    .log_marginal_likelihood(&episodes[k].datasets[d])
                    .unwrap()
            })
            .sum();
        assert!(
            (got - want).abs() <= 1e-9 * want.abs().max(1.0),
            "{got} vs {want}"
        );
    }
}

/// The exact posterior of the small-cluster model (Eq. 9, 13, 44-45):
/// p(c) proportional to alpha^K prod_j Gamma(n_j) (1/L) sum_l prod_{i in j}
/// p(y_i | theta_l), which the collapsed Gibbs sampler leaves invariant.
fn exact_posterior(table: &LikelihoodTable, all: &[Vec<usize>]) -> Vec<f64> {
    let samples = table.samples();
    let log: Vec<f64> = all
        .iter()
        .map(|p| {
            let k = p.iter().max().unwrap() + 1;
            (0..k)
                .map(|j| {
                    let members: Vec<usize> = (0..p.len()).filter(|&i| p[i] == j).collect();
                    let ln_gamma: f64 = (1..members.len()).map(|m| (m as f64).ln()).sum();
                    let s: Vec<f64> = (0..samples)
                        .map(|l| members.iter().map(|&i| table.row(i)[l]).sum())
                        .collect();
                    ln_gamma + log_sum_exp(&s) - (samples as f64).ln()
                })
                .sum::<f64>()
        })
        .collect();
    let z = log_sum_exp(&log);
    log.iter().map(|l| (l - z).exp()).collect()
}

/// How often each partition is visited after every sweep of `sweeps`.
fn visited(
    table: &LikelihoodTable,
    episodes: &[EpisodeData],
    samples: &[Vec<GpParams>],
    start: &[Option<usize>],
    visits: Visits,
    sweeps: usize,
    all: &[Vec<usize>],
) -> Vec<f64> {
    let config = GibbsConfig {
        seed: 5,
        large_threshold: usize::MAX,
        ..GibbsConfig::default()
    };
    let mut sampler = Clustering::new(table, episodes, samples, config).unwrap();
    let mut chain = sampler.chain(start, visits).unwrap();
    let mut counts = vec![0.0; all.len()];
    for _ in 0..sweeps {
        chain.sweep().unwrap();
        let a = chain.assignment();
        let k = all.iter().position(|p| *p == a).unwrap();
        counts[k] += 1.0 / sweeps as f64;
    }
    counts
}

#[test]
fn incremental_sweeps_sample_the_exact_posterior_of_a_small_archive() {
    // Five episodes, three prior samples, a likelihood table with some
    // structure (two groups) and some noise.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let values: Vec<f64> = (0..5)
        .flat_map(|i| {
            (0..3)
                .map(|l| if (i % 2) == (l % 2) { -3.0 } else { -5.0 } + rng.random_range(-1.0..1.0))
                .collect::<Vec<_>>()
        })
        .collect();
    let table = LikelihoodTable::from_values(5, 3, values).unwrap();
    let episodes: Vec<EpisodeData> = (0..5)
        .map(|_| EpisodeData {
            interactions: 1,
            datasets: Vec::new(),
        })
        .collect();
    let samples = vec![Vec::new(); 3];
    let all = partitions(5);
    let exact = exact_posterior(&table, &all);
    let sweeps = 60_000;
    let every: Vec<Option<usize>> = (0..5).map(Some).collect();
    // Episodes 3 and 4 are new; one old episode revisited per sweep.
    let fresh: Vec<Option<usize>> = vec![Some(0), Some(0), Some(1), None, None];
    let incremental = Visits::Incremental {
        neighbours: 1,
        random: 1,
        split_merge: 0,
    };
    // Split-merge moves only, beside the new episodes' visits.
    let split_merge = Visits::Incremental {
        neighbours: 0,
        random: 0,
        split_merge: 2,
    };
    for (name, start, visits) in [
        ("exact", &every, Visits::All),
        ("incremental", &fresh, incremental),
        ("split-merge", &fresh, split_merge),
    ] {
        let got = visited(&table, &episodes, &samples, start, visits, sweeps, &all);
        let tv: f64 = 0.5
            * got
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .sum::<f64>();
        assert!(tv < 0.05, "{name}: total variation {tv}");
        // Co-clustering probabilities of every pair.
        for i in 0..5 {
            for j in i + 1..5 {
                let p = |w: &[f64]| {
                    all.iter()
                        .zip(w)
                        .filter(|(c, _)| c[i] == c[j])
                        .map(|(_, w)| w)
                        .sum::<f64>()
                };
                let (a, b) = (p(&got), p(&exact));
                assert!((a - b).abs() < 0.03, "{name}: P({i} with {j}) {a} vs {b}");
            }
        }
    }
}

#[test]
fn a_seed_gives_the_same_clustering_on_one_thread_and_on_several() {
    let (episodes, samples) = archive(60, 4);
    let table = LikelihoodTable::compute(&episodes, &samples, 2).unwrap();
    let config = GibbsConfig {
        sweeps: 8,
        seed: 3,
        ..GibbsConfig::default()
    };
    let run = |threads, visits| {
        let start: Vec<Option<usize>> = (0..60).map(|i| (i < 50).then_some(i % 2)).collect();
        let mut c = Clustering::new(&table, &episodes, &samples, config)
            .unwrap()
            .with_threads(threads);
        let incremental = c.run_with(&start, 8, visits).unwrap();
        (c.run().unwrap(), incremental)
    };
    for visits in [Visits::All, Visits::INCREMENTAL] {
        let (one, four) = (run(1, visits), run(4, visits));
        assert_eq!(one, four, "{visits:?}");
        // Large clusters were formed (Eq. 46-47 ran).
        assert!(one.1.clusters() <= 4, "{:?}", one.1.assignment);
    }
}

#[test]
fn a_large_cluster_of_two_environments_splits_by_split_merge_moves_only() {
    let (episodes, samples) = archive(40, 6);
    let table = LikelihoodTable::compute(&episodes, &samples, 2).unwrap();
    let truth: Vec<usize> = (0..40).map(|i| i % 2).collect();
    // Every old episode in one cluster; two new ones.
    let start: Vec<Option<usize>> = (0..40).map(|i| (i < 38).then_some(0)).collect();
    let config = GibbsConfig {
        seed: 1,
        ..GibbsConfig::default()
    };
    let ari = |split_merge| {
        // Gibbs visits only the two new episodes.
        let visits = Visits::Incremental {
            neighbours: 0,
            random: 0,
            split_merge,
        };
        let mut sampler = Clustering::new(&table, &episodes, &samples, config).unwrap();
        let mut chain = sampler.chain(&start, visits).unwrap();
        for _ in 0..100 {
            chain.sweep().unwrap();
        }
        (
            dpmm::metrics::adjusted_rand_index(&truth, &chain.assignment()),
            chain.accepted_split_merges(),
        )
    };
    let (stuck, none) = ari(0);
    assert_eq!(none, 0);
    assert!(stuck < 0.5, "without split-merge moves: ARI {stuck}");
    let (split, accepted) = ari(4);
    assert!(accepted >= 1);
    assert!(split > 0.99, "with them: ARI {split} ({accepted} accepted)");
}
