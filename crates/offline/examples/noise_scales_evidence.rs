//! Which noise model predicts held-out interactions best? The offline
//! evidence that decides `docs/method.md` items 2 (displacement D per gait),
//! 3-arc (the arc fits' noise floor), 4 (Eq. 40 times the end-point
//! execution variance) and 6 (the mixture's fitted noise against the
//! calibrated one), on the prior environments alone.
//!
//! `cargo run --release -p offline --example noise_scales_evidence -- DIR [--environments N] [--gaits N] [--threads N]`
//!
//! DIR is an offline directory (`colearn offline --out DIR`). The data are
//! the held-out test's (`offline::heldout`): in each of the first N prior
//! environments (default: the preset's, 16 for paper-size priors and 4 for
//! quick ones), the sample's own interactions are the training set and the
//! same held-out gaits, executed there by the same seeds, the test set. Each
//! output is refitted by `offline::priors::fit` (Eq. 41-43, uncalibrated)
//! under every variant of its noise model; a variant's score is the summed
//! log predictive density of the test interactions, N(y; mean, latent
//! variance + sigma_n^2 D), over the environments and its outputs. RMSE of
//! the mean is printed beside it. The rules (written in `docs/method.md`
//! before this was run): a departure from the paper is kept iff its summed
//! log predictive density is higher than the paper's variant; the end-point
//! factor is decided with the floor as it is, the floor with the end-point
//! choice so made.
//!
//! The fixed unit of the arc's D (item 4) is not tested: a constant factor
//! on D is absorbed by the fitted sigma_n^2 wherever the noise floor does not
//! bind, so single-environment fits cannot tell it apart.

mod common;

use dpmm::observation::{self, NoiseScales, Observed};
use offline::heldout::{self, PredictiveScore};
use offline::{priors, seeds};

/// One noise model of one output.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Variant {
    /// D per gait (displacement); the paper's I when false.
    spread: bool,
    /// Eq. 40 times the end-point variance (arc); Eq. 40 alone when false.
    endpoint: bool,
    /// The fits' noise floor, in units of the execution noise.
    floor: f64,
}

const CURRENT: Variant = Variant {
    spread: true,
    endpoint: true,
    floor: priors::NOISE_FLOOR_FACTOR,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let common::Inputs {
        basis,
        priors: prior,
        baselines,
        environments,
        gaits: per_env,
        observed,
        threads,
    } = common::inputs("noise_scales_evidence")?;
    let chosen = &prior.samples[..environments];
    let eps = prior.noise_epsilons;

    let full = NoiseScales::new(&baselines, &eps);
    let scales_of = |v: &Variant| {
        let mut s = full.clone();
        if !v.spread {
            s = s.with_uniform_displacement();
        }
        if !v.endpoint {
            s = s.without_endpoint_factor();
        }
        s
    };
    let displacement_variants = [
        CURRENT,
        Variant {
            spread: false,
            ..CURRENT
        },
    ];
    let arc_variants = [
        CURRENT,
        Variant {
            endpoint: false,
            ..CURRENT
        },
        Variant {
            floor: 0.0,
            ..CURRENT
        },
        Variant {
            endpoint: false,
            floor: 0.0,
            ..CURRENT
        },
    ];
    // (output, variant, noise factor): the factor multiplies the fitted
    // noise in the conditioning and the prediction (item 6 scores the
    // current model at the calibration's factor too).
    let mut jobs: Vec<(usize, usize, Variant, f64)> = Vec::new();
    for e in 0..chosen.len() {
        for output in 0..priors::OUTPUTS {
            let variants: &[Variant] = if output < 2 {
                &displacement_variants
            } else {
                &arc_variants
            };
            let (repr, _) = observation::split_output(output);
            for v in variants {
                jobs.push((e, output, *v, 1.0));
            }
            jobs.push((e, output, CURRENT, prior.noise_factor(repr)));
        }
    }
    eprintln!("fitting {} models", jobs.len());
    let scores = parallel::map_ordered(
        &jobs,
        threads,
        || Ok(()),
        |(), _, &(e, output, variant, factor)| -> Result<(PredictiveScore, f64), String> {
            let sample = &chosen[e];
            let scales = scales_of(&variant);
            let train: Vec<Observed> = sample.interactions.iter().map(Observed::from).collect();
            let test: Vec<Observed> = observed[e].iter().map(Observed::from).collect();
            let err = |x: &dyn std::fmt::Display| format!("env {e} output {output}: {x}");
            let data = observation::dataset_with(&basis, &baselines, &scales, &train, output)
                .map_err(|x| err(&x))?;
            let floor =
                observation::execution_noise_variance(&baselines, output, &eps) * variant.floor;
            let dims = basis.of(observation::split_output(output).0).size;
            // The seeds of `priors::fit_sample` for this environment, so the
            // current variant reproduces the stored (uncalibrated) sample.
            let seed = seeds::derive(
                seeds::derive(prior.seed, seeds::Stage::Fits, &[e as u64]),
                seeds::Stage::Fits,
                &[output as u64],
            );
            let (mut params, _) = priors::fit(&data, dims, seed, floor).map_err(|x| err(&x))?;
            let stored = if output < 2 {
                &sample.displacement[output]
            } else {
                &sample.arc[output - 2]
            };
            let (repr, _) = observation::split_output(output);
            let reproduced =
                (params.noise_variance * prior.noise_factor(repr) / stored.noise_variance - 1.0)
                    .abs();
            params.noise_variance *= factor;
            let test_data = observation::dataset_with(&basis, &baselines, &scales, &test, output)
                .map_err(|x| err(&x))?;
            let gaits: Vec<usize> = test.iter().map(|o| o.gait).collect();
            let points = observation::inputs(&basis, output, &gaits).map_err(|x| err(&x))?;
            let score = heldout::predictive_score(&params, Some(&data), &test_data, &points)
                .map_err(|x| err(&x))?;
            let current = variant == CURRENT && factor == 1.0;
            Ok((score, if current { reproduced } else { 0.0 }))
        },
    )?;

    // Summed over environments, per (output, variant, factor).
    let mut table: Vec<((usize, Variant, f64), PredictiveScore)> = Vec::new();
    let mut worst_reproduction = 0.0_f64;
    for (&(_, output, variant, factor), &(score, reproduced)) in jobs.iter().zip(&scores) {
        worst_reproduction = worst_reproduction.max(reproduced);
        match table
            .iter_mut()
            .find(|(key, _)| *key == (output, variant, factor))
        {
            Some((_, s)) => s.add(score),
            None => table.push(((output, variant, factor), score)),
        }
    }
    println!(
        "{} environments x {} held-out gaits; the current variant's refits reproduce the stored \
         noise variances to {worst_reproduction:.1e} (relative)",
        chosen.len(),
        per_env
    );
    println!(
        "| output | D per gait | end-point factor | floor | noise x | log pred. density | per point | RMSE |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let names = ["dx", "dy", "v", "omega", "phi"];
    for ((output, v, factor), s) in &table {
        println!(
            "| {} | {} | {} | {} | {} | {:.1} | {:.3} | {:.4} |",
            names[*output],
            if *output < 2 { yes(v.spread) } else { "-" },
            if *output >= 2 { yes(v.endpoint) } else { "-" },
            v.floor,
            factor,
            s.log_density,
            s.log_density / s.points.max(1) as f64,
            s.rmse()
        );
    }
    let summed = |outputs: std::ops::Range<usize>, v: Variant, factor: f64| -> f64 {
        table
            .iter()
            .filter(|((o, w, f), _)| outputs.contains(o) && *w == v && *f == factor)
            .map(|(_, s)| s.log_density)
            .sum()
    };
    let decide = |item: &str, keep: f64, paper: f64, kept: &str, reverted: &str| {
        println!(
            "{item}: {keep:.1} against {paper:.1} -> {}",
            if keep > paper { kept } else { reverted }
        );
        keep > paper
    };
    decide(
        "item 2 (dx, dy: D per gait against sigma_n^2 I)",
        summed(0..2, CURRENT, 1.0),
        summed(
            0..2,
            Variant {
                spread: false,
                ..CURRENT
            },
            1.0,
        ),
        "keep D per gait",
        "revert to the paper's sigma_n^2 I",
    );
    let endpoint = decide(
        "item 4 (arc: Eq. 40 x end-point factor against Eq. 40 alone, floor x2)",
        summed(2..5, CURRENT, 1.0),
        summed(
            2..5,
            Variant {
                endpoint: false,
                ..CURRENT
            },
            1.0,
        ),
        "keep the end-point factor",
        "revert to Eq. 40 alone",
    );
    let with_floor = Variant {
        endpoint,
        ..CURRENT
    };
    decide(
        "item 3 (arc: noise floor x2 against none)",
        summed(2..5, with_floor, 1.0),
        summed(
            2..5,
            Variant {
                floor: 0.0,
                ..with_floor
            },
            1.0,
        ),
        "keep the floor",
        "drop the floor",
    );
    for (item, outputs, repr) in [
        (
            "item 6 (dx, dy",
            0..2,
            dynamics::Representation::Displacement,
        ),
        ("item 6 (v, omega, phi", 2..5, dynamics::Representation::Arc),
    ] {
        let f = prior.noise_factor(repr);
        decide(
            &format!("{item}: the fitted noise against x{f}, the calibration's)"),
            summed(outputs.clone(), CURRENT, 1.0),
            summed(outputs, CURRENT, f),
            "the fitted noise",
            "the calibrated noise",
        );
    }
    Ok(())
}

fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}
