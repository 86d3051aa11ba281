//! Should a large cluster's refitted noise be bounded below by its best
//! prior sample's? The offline evidence that decides `docs/method.md` item
//! 5 (its test and rule are written there, before the first run).
//!
//! `cargo run --release -p offline --example refit_floor_evidence -- DIR [--environments N] [--gaits N] [--threads N]`
//!
//! Each of the first N prior environments stands for a large cluster: its
//! interactions, cut into episodes of `calibration::CHUNK`, are the
//! cluster's episodes; its best prior sample is the most likely of the other
//! samples (`dpmm::LikelihoodTable`, calibrated noise); each output is
//! refitted by the published system's code (`dpmm::system::refit_output`)
//! with the sample's floor and with the noise fitted freely. The score is
//! the held-out test's interactions' log predictive density under the
//! refitted model with the fitted noise (as the mixture reads it), before a
//! new episode's first interaction and after its first episode's.

mod common;

use dpmm::likelihood::EpisodeData;
use dpmm::observation::{self, Observed};
use dpmm::system::{self, Refit, RefitNoiseFloor};
use dpmm::{LikelihoodTable, outputs_of};
use dynamics::Representation;
use offline::calibration;
use offline::heldout::{self, PredictiveScore};

const FLOORS: [RefitNoiseFloor; 2] = [RefitNoiseFloor::Sample, RefitNoiseFloor::Box];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let common::Inputs {
        basis,
        priors: prior,
        baselines,
        environments,
        gaits: per_env,
        observed,
        threads,
    } = common::inputs("refit_floor_evidence")?;
    let chosen = &prior.samples[..environments];
    let eps = prior.noise_epsilons;
    let mle = gp::MleConfig {
        seed: prior.seed,
        ..gp::MleConfig::default()
    };
    let representations = [Representation::Displacement, Representation::Arc];
    // Per (environment, representation): the cluster's episodes and its
    // best prior sample among the others.
    let mut clusters = Vec::new();
    for (e, sample) in chosen.iter().enumerate() {
        let all: Vec<Observed> = sample.interactions.iter().map(Observed::from).collect();
        for repr in representations {
            let episodes = all
                .chunks(calibration::CHUNK)
                .map(|c| EpisodeData::new(&basis, &baselines, c, repr, &eps))
                .collect::<Result<Vec<_>, _>>()?;
            let params: Vec<Vec<_>> = prior
                .samples
                .iter()
                .map(|s| match repr {
                    Representation::Displacement => s.displacement.clone(),
                    Representation::Arc => s.arc.clone(),
                })
                .collect();
            let table = LikelihoodTable::compute(&episodes, &params, threads)?;
            let summed = |l: usize| (0..episodes.len()).map(|i| table.row(i)[l]).sum::<f64>();
            let best = (0..params.len())
                .filter(|&l| l != e)
                .max_by(|&a, &b| summed(a).total_cmp(&summed(b)))
                .ok_or("no other prior sample to start from")?;
            clusters.push((e, repr, episodes, params[best].clone(), best));
        }
    }
    let mut jobs = Vec::new();
    for (c, (_, repr, _, _, _)) in clusters.iter().enumerate() {
        for (k, _) in outputs_of(*repr).enumerate() {
            for floor in FLOORS {
                jobs.push((c, k, floor));
            }
        }
    }
    eprintln!("refitting {} outputs", jobs.len());
    // Per job: the score before any interaction and after the first
    // episode, and the refitted noise over the sample's (uncalibrated).
    let results = parallel::map_ordered(
        &jobs,
        threads,
        || Ok(()),
        |(), _, &(c, k, floor)| -> Result<([PredictiveScore; 2], f64), String> {
            let (e, repr, episodes, start, _) = &clusters[c];
            let output = outputs_of(*repr).start + k;
            let err = |x: &dyn std::fmt::Display| format!("env {e} output {output}: {x}");
            let factor = prior.noise_factor(*repr);
            let refit = Refit {
                noise_floor: floor,
                ..Refit::new(&mle, factor)
            };
            let data: Vec<gp::Dataset> = episodes.iter().map(|x| x.datasets[k].clone()).collect();
            let mut params =
                system::refit_output(*e, &start[k], &data, &refit).map_err(|x| err(&x))?;
            // The mixture's noise: the fitted one (method item 6).
            params.noise_variance /= factor;
            let ratio = params.noise_variance / (start[k].noise_variance / factor);
            let test: Vec<Observed> = observed[*e].iter().map(Observed::from).collect();
            let scales = observation::NoiseScales::new(&baselines, &eps);
            let test_data = observation::dataset_with(&basis, &baselines, &scales, &test, output)
                .map_err(|x| err(&x))?;
            let gaits: Vec<usize> = test.iter().map(|o| o.gait).collect();
            let points = observation::inputs(&basis, output, &gaits).map_err(|x| err(&x))?;
            let before = heldout::predictive_score(&params, None, &test_data, &points)
                .map_err(|x| err(&x))?;
            let after = heldout::predictive_score(&params, Some(&data[0]), &test_data, &points)
                .map_err(|x| err(&x))?;
            Ok(([before, after], ratio))
        },
    )?;

    let names = ["dx", "dy", "v", "omega", "phi"];
    println!(
        "{} environments as large clusters ({} interactions each, episodes of {}), {} held-out gaits each",
        chosen.len(),
        chosen.first().map_or(0, |s| s.interactions.len()),
        calibration::CHUNK,
        per_env
    );
    println!(
        "| output | floor | log pred. density, no interaction | after the first episode | RMSE (no interaction / after) | refitted noise / sample's, median |"
    );
    println!("|---|---|---|---|---|---|");
    let mut totals = [0.0; 2];
    for (output, name) in names.iter().enumerate() {
        for (f, floor) in FLOORS.iter().enumerate() {
            let mut score = [PredictiveScore::default(); 2];
            let mut ratios = Vec::new();
            for (&(c, k, fl), (s, ratio)) in jobs.iter().zip(&results) {
                let repr = clusters[c].1;
                if fl == *floor && outputs_of(repr).start + k == output {
                    score[0].add(s[0]);
                    score[1].add(s[1]);
                    ratios.push(*ratio);
                }
            }
            totals[f] += score[0].log_density + score[1].log_density;
            println!(
                "| {} | {:?} | {:.1} | {:.1} | {:.4} / {:.4} | {:.3} |",
                name,
                floor,
                score[0].log_density,
                score[1].log_density,
                score[0].rmse(),
                score[1].rmse(),
                dynamics::stats::median(&ratios).unwrap_or(f64::NAN)
            );
        }
    }
    println!(
        "item 5 (the refit's noise floor: the sample's against fitted freely): {:.1} against {:.1} -> {}",
        totals[0],
        totals[1],
        if totals[0] > totals[1] {
            "keep the sample's floor"
        } else {
            "fit the noise freely"
        }
    );
    Ok(())
}
