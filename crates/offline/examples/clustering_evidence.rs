//! The clustering's choices decided on validation archives of held-out
//! prior environments (`docs/method.md` item 19, whose rules were written
//! before this example first ran): the noise calibration's score
//! (`pair_score` or the ARI against the damage states) and grid end (x32
//! or x16), and the arc D's unit (the repertoire's median or each group's
//! own).
//!
//! `cargo run --release -p offline --example clustering_evidence --
//! OFFLINE_DIR [--archives N] [--threads N]`
//!
//! The first prior environments (as many as the preset's held-out test
//! uses) are the validation environments: the calibration under test runs
//! on the other samples, which are also the prior of every validation
//! clustering. Each archive is 4 validation environments of distinct damage
//! with Table I's episode counts, executed fresh.

mod common;

use std::collections::HashMap;

use dpmm::gibbs::{Clustering, GibbsConfig};
use dpmm::likelihood::{EpisodeData, LikelihoodTable};
use dpmm::metrics::{adjusted_rand_index, misclassified};
use dpmm::observation::{NoiseScales, Observed, outputs_of, split_output};
use dynamics::{GpParams, PriorSample, Representation};
use offline::calibration::{
    ValidationEpisodes, best_factor, damage, factor_clusterings, halves, pair_score,
};
use offline::seeds::{Stage, derive};
use offline::table1::{FIRST_ROBOT, ScenarioEnvironment};
use rand::SeedableRng;
use rand::seq::{IndexedRandom, SliceRandom};
use rand_chacha::ChaCha8Rng;

/// Table I's episode counts, in a drawn order per archive.
const EPISODE_COUNTS: [usize; 4] = [20, 10, 5, 15];
/// Environments per archive, of distinct damage.
const PER_ARCHIVE: usize = 4;
/// The grids under test: the calibration's before this test (to x32, from
/// commit f53c70c), and its first 9 factors (to x16, the grid before that
/// commit and, by this test, since).
const FACTORS: [f64; 11] = [1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0];
const OLD_GRID: usize = 9;

/// The arc D's unit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Unit {
    /// The repertoire's median (today's).
    Repertoire,
    /// Each group's own median (before commit c52b6a2).
    OwnMedian,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let usage = "usage: clustering_evidence OFFLINE_DIR [--archives N] [--threads N]";
    let (dir, flags) = common::positive_flags(usage)?;
    let mut archives = 20;
    let mut threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    for (flag, value) in flags {
        match flag.as_str() {
            "--archives" => archives = value,
            "--threads" => threads = value,
            _ => return Err(format!("unknown option {flag}\n{usage}").into()),
        }
    }
    let a = common::artifacts(&dir, threads)?;
    let held_out = a.settings.heldout_environments.min(a.priors.samples.len());
    // The stored samples are calibrated: undo it, every variant calibrates.
    let mut raw = a.priors.samples.clone();
    for repr in [Representation::Displacement, Representation::Arc] {
        offline::calibration::apply(&mut raw, repr, 1.0 / a.priors.noise_factor(repr));
    }
    let (validation, calibration_set) = raw.split_at(held_out);
    eprintln!(
        "{} validation environments, {} calibration samples, {archives} archives",
        validation.len(),
        calibration_set.len()
    );
    let scales = NoiseScales::new(&a.baselines, &a.priors.noise_epsilons);
    let seed = a.priors.seed;

    // The validation archives, shared by every variant.
    let mut labelled = Vec::new();
    for k in 0..archives {
        let mut rng =
            ChaCha8Rng::seed_from_u64(derive(seed, Stage::ClusteringValidation, &[k as u64]));
        let mut damages: Vec<usize> = (0..5).collect();
        damages.shuffle(&mut rng);
        let mut counts = EPISODE_COUNTS;
        counts.shuffle(&mut rng);
        let mut envs = Vec::new();
        let mut members = Vec::new();
        for (slot, &d) in damages.iter().take(PER_ARCHIVE).enumerate() {
            let of_damage: Vec<usize> = (0..validation.len())
                .filter(|&e| damage(&validation[e]) == d)
                .collect();
            let Some(&e) = of_damage.choose(&mut rng) else {
                continue;
            };
            members.push(e);
            envs.push(ScenarioEnvironment {
                name: format!("validation {e}").into(),
                nominal: validation[e].environment,
                episodes: counts[slot],
                robot: FIRST_ROBOT + slot as u32,
                length: None,
            });
        }
        let episodes = offline::table1::generate(
            &a.kept,
            &envs,
            derive(seed, Stage::ClusteringValidation, &[k as u64, 1]),
            threads,
            &|_| {},
        )?;
        let truth: Vec<usize> = episodes
            .iter()
            .map(|e| envs.iter().position(|v| v.name == e.label).unwrap_or(0))
            .collect();
        let observed: Vec<Vec<Observed>> = episodes
            .iter()
            .map(|e| e.episode.interactions.iter().map(Observed::from).collect())
            .collect();
        eprintln!(
            "archive {k}: environments {members:?}, {} episodes",
            observed.len()
        );
        labelled.push((observed, truth));
    }

    let mut picks: HashMap<(Representation, Unit, &str, usize), f64> = HashMap::new();
    // Each picked factor's ARI per archive.
    let mut validation_ari: HashMap<(Representation, Unit, usize), Vec<f64>> = HashMap::new();
    for repr in [Representation::Displacement, Representation::Arc] {
        let units: &[Unit] = match repr {
            Representation::Displacement => &[Unit::Repertoire],
            Representation::Arc => &[Unit::Repertoire, Unit::OwnMedian],
        };
        for &unit in units {
            let episode_data = |observed: &[Observed]| -> offline::Result<EpisodeData> {
                let s = match unit {
                    Unit::Repertoire => scales.clone(),
                    Unit::OwnMedian => scales.clone().with_arc_unit_of(observed),
                };
                EpisodeData::with_scales(&a.basis, &a.baselines, &s, observed, repr)
                    .map_err(Into::into)
            };
            let prior_of = |samples: &[&PriorSample]| -> Vec<Vec<GpParams>> {
                samples
                    .iter()
                    .map(|s| sample_params(s, repr, unit, &scales))
                    .collect()
            };
            // The calibration on the calibration set, both scores.
            let (even, odd) = halves(calibration_set);
            let mut curves = [vec![0.0; FACTORS.len()], vec![0.0; FACTORS.len()]];
            for (prior, fold) in [(&even, &odd), (&odd, &even)] {
                let v = ValidationEpisodes::with(fold, episode_data)?;
                let runs =
                    factor_clusterings(&v.episodes, &prior_of(prior), &FACTORS, seed, threads)?;
                for (k, found) in runs.iter().enumerate() {
                    curves[0][k] += 0.5 * pair_score(&v.damage, &v.environment, found);
                    curves[1][k] += 0.5 * adjusted_rand_index(&v.damage, found);
                }
            }
            // The two scores a fold's clustering is judged by, by name.
            for (name, curve) in [("pair_score", &curves[0]), ("damage ARI", &curves[1])] {
                println!(
                    "calibration {repr:?} unit {unit:?} score {name}: {}",
                    fmt_curve(curve)
                );
                for up_to in [FACTORS.len(), OLD_GRID] {
                    let f = FACTORS[best_factor(curve, up_to)];
                    picks.insert((repr, unit, name, up_to), f);
                }
            }
            // Every factor some variant picked, on the validation archives.
            let prior = prior_of(&calibration_set.iter().collect::<Vec<_>>());
            let mut factors: Vec<usize> = picks
                .iter()
                .filter(|((r, u, _, _), _)| *r == repr && *u == unit)
                .map(|(_, &f)| FACTORS.iter().position(|&x| x == f).unwrap_or(0))
                .collect();
            factors.sort_unstable();
            factors.dedup();
            for fi in factors {
                let scaled = offline::calibration::scaled_noise(&prior, FACTORS[fi]);
                let mut aris = Vec::new();
                let mut wrong = 0.0;
                for (k, (observed, truth)) in labelled.iter().enumerate() {
                    let episodes = observed
                        .iter()
                        .map(|o| episode_data(o))
                        .collect::<offline::Result<Vec<_>>>()?;
                    let table = LikelihoodTable::compute(&episodes, &scaled, threads)?;
                    let config = GibbsConfig {
                        seed: derive(seed, Stage::ClusteringValidation, &[k as u64, 2]),
                        ..GibbsConfig::default()
                    };
                    let run = Clustering::new(&table, &episodes, &scaled, config)?.run()?;
                    aris.push(adjusted_rand_index(truth, &run.assignment));
                    wrong += misclassified(truth, &run.assignment) as f64;
                }
                let mean = aris.iter().sum::<f64>() / aris.len() as f64;
                println!(
                    "validation {repr:?} unit {unit:?} x{}: mean ARI {mean:.4}, misclassified mean {:.2}, ARIs {}",
                    FACTORS[fi],
                    wrong / aris.len() as f64,
                    fmt_curve(&aris)
                );
                validation_ari.insert((repr, unit, fi), aris);
            }
        }
    }

    // The rules of item 19, in order.
    let ari_at = |repr: Representation, unit: Unit, f: f64| -> &Vec<f64> {
        let fi = FACTORS.iter().position(|&x| x == f).unwrap_or(0);
        &validation_ari[&(repr, unit, fi)]
    };
    let both = |score: &str, up_to: usize| -> (Vec<f64>, [f64; 2]) {
        let xy = ari_at(
            Representation::Displacement,
            Unit::Repertoire,
            picks[&(Representation::Displacement, Unit::Repertoire, score, up_to)],
        );
        let arc = ari_at(
            Representation::Arc,
            Unit::Repertoire,
            picks[&(Representation::Arc, Unit::Repertoire, score, up_to)],
        );
        let sum: Vec<f64> = xy.iter().zip(arc).map(|(a, b)| a + b).collect();
        (
            sum,
            [
                picks[&(Representation::Displacement, Unit::Repertoire, score, up_to)],
                picks[&(Representation::Arc, Unit::Repertoire, score, up_to)],
            ],
        )
    };
    let full = FACTORS.len();
    let (pairs, pf) = both("pair_score", full);
    let (dari, df) = both("damage ARI", full);
    let keep_pairs = mean(&pairs) >= mean(&dari);
    println!(
        "item 1 score: pair_score picks x{:?} (xy, arc), summed mean ARI {:.4}; damage ARI picks x{:?}, {:.4}; paired difference {:.4} +- {:.4} (s.e.) -> {}",
        pf,
        mean(&pairs),
        df,
        mean(&dari),
        mean(&pairs) - mean(&dari),
        paired_se(&pairs, &dari),
        if keep_pairs {
            "pair_score kept"
        } else {
            "the ARI against the damage states"
        }
    );
    let score = if keep_pairs {
        "pair_score"
    } else {
        "damage ARI"
    };
    let (wide, wf) = both(score, full);
    let (narrow, nf) = both(score, OLD_GRID);
    let keep_wide = mean(&wide) >= mean(&narrow);
    println!(
        "item 1 grid: to x32 picks x{:?}, summed mean ARI {:.4}; to x16 picks x{:?}, {:.4} -> {}",
        wf,
        mean(&wide),
        nf,
        mean(&narrow),
        if keep_wide {
            "x32 kept"
        } else {
            "the grid ends at x16"
        }
    );
    let up_to = if keep_wide { full } else { OLD_GRID };
    let fixed_f = picks[&(Representation::Arc, Unit::Repertoire, score, up_to)];
    let own_f = picks[&(Representation::Arc, Unit::OwnMedian, score, up_to)];
    let fixed = ari_at(Representation::Arc, Unit::Repertoire, fixed_f);
    let own = ari_at(Representation::Arc, Unit::OwnMedian, own_f);
    println!(
        "item 4 unit: the repertoire's median at x{fixed_f}, arc mean ARI {:.4}; each group's own at x{own_f}, {:.4}; paired difference {:.4} +- {:.4} (s.e.) -> {}",
        mean(fixed),
        mean(own),
        mean(fixed) - mean(own),
        paired_se(fixed, own),
        if mean(fixed) >= mean(own) {
            "the repertoire's median kept"
        } else {
            "each group's own median"
        }
    );
    Ok(())
}

/// A sample's parameters in `repr`, its arc noise variances carried to
/// `unit`: with each environment's own median as D's unit the fit's
/// sigma_n^2 absorbs the constant (`docs/method.md` item 19), so
/// sigma_n^2 D is unchanged when sigma_n^2 is multiplied by the
/// environment's median over the repertoire's.
fn sample_params(
    sample: &PriorSample,
    repr: Representation,
    unit: Unit,
    scales: &NoiseScales,
) -> Vec<GpParams> {
    let mut params = sample.params(repr).to_vec();
    if repr == Representation::Arc && unit == Unit::OwnMedian {
        let observed: Vec<Observed> = sample.interactions.iter().map(Observed::from).collect();
        let own = scales.clone().with_arc_unit_of(&observed).arc_unit();
        let repertoire = scales.arc_unit();
        for (p, o) in params.iter_mut().zip(outputs_of(repr)) {
            let k = split_output(o).1;
            p.noise_variance *= own[k] / repertoire[k];
        }
    }
    params
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// The standard error of the mean of `a - b`, pair by pair.
fn paired_se(a: &[f64], b: &[f64]) -> f64 {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let m = mean(&d);
    let n = d.len() as f64;
    if n < 2.0 {
        return 0.0;
    }
    (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt()
}

fn fmt_curve(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.3}"))
        .collect::<Vec<_>>()
        .join(" ")
}
