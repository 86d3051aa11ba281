//! The arc RTE's noise by its evidence on the prior environments'
//! interactions, the rule RTE's length scale and noise were chosen by
//! (`rte_evidence.rs`): the noise the gaits' execution scatter implies,
//! multiplied by each factor of a grid. `dpmm-arc` uses the factor it
//! picks (`learner_proc::ARC_RTE_NOISE_FACTOR`).
//!
//! `cargo run --release -p learner-proc --example arc_rte_evidence -- DIR`
//!
//! DIR is an offline directory (`colearn offline --out DIR`). For each
//! factor, a fresh arc RTE per prior environment observes its interactions
//! in order (each one's predictive density given the earlier ones, the
//! learner's own use); the printed log evidence is the sum over
//! environments, per arc parameter and in all.

use dpmm::observation::{NoiseScales, Observed, distortion};
use dynamics::{OfflinePaths, PriorSamples, Repertoire};
use learner_proc::{ArcRte, MixtureContext};

const FACTORS: [f64; 10] = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0, 512.0];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .ok_or("usage: arc_rte_evidence OFFLINE_DIR")?;
    let dir = std::path::Path::new(&dir);
    let paths = OfflinePaths::in_dir(dir);
    let kept = Repertoire::load(&paths.kept)?;
    let baselines = kept.baselines()?;
    let priors: PriorSamples = dynamics::artifact::load(&paths.priors)?;
    let context = MixtureContext::load(dir)?;
    let scales = NoiseScales::new(&baselines, &context.noise_epsilons);
    let noise = ArcRte::scatter_noise(&baselines, &context);
    println!(
        "arc RTE log evidence over {} prior environments; signal variances {:?}, execution noise {:?}",
        priors.samples.len(),
        context.arc_distortion_variance,
        noise
    );
    println!("factor | v | omega | phi | all");
    let mut best = (f64::NEG_INFINITY, 0.0);
    for f in FACTORS {
        let mut per = [0.0; 3];
        for sample in &priors.samples {
            let mut rte = ArcRte::new(
                &baselines,
                context.arc_distortion_variance,
                noise.map(|n| n * f),
                sample.interactions.len(),
            )?;
            for i in &sample.interactions {
                let o = Observed::from(i);
                let b = &baselines[o.gait];
                rte.observe(
                    o.gait,
                    [0, 1, 2].map(|k| distortion(2 + k, &o, b)),
                    [0, 1, 2].map(|k| scales.of(2 + k, &o)),
                )?;
            }
            for (k, p) in per.iter_mut().enumerate() {
                *p += rte.log_marginal_likelihood_of(k);
            }
        }
        let all: f64 = per.iter().sum();
        if all > best.0 {
            best = (all, f);
        }
        println!(
            "{f} | {:.1} | {:.1} | {:.1} | {all:.1}",
            per[0], per[1], per[2]
        );
    }
    println!("best: x{} (log evidence {:.1})", best.1, best.0);
    Ok(())
}
