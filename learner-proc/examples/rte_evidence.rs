//! RTE's length scale and noise by their evidence on the prior
//! environments' interactions (`RteConfig::log_evidence`): a rule that does
//! not look at the maze, since the paper gives neither value.
//!
//! `cargo run --release -p learner-proc --example rte_evidence -- DIR`
//!
//! DIR is an offline directory (`colearn offline --out DIR`): its kept
//! repertoire's baselines are RTE's prior and its prior samples' 64
//! interactions per environment the data. Prints the log evidence over a
//! grid of length scales (m) and noise variances (m^2), the signal variance
//! fixed at the paper's 4, and the best cell.

use dynamics::{OfflinePaths, PriorSamples, Repertoire};
use learner_proc::RteConfig;

const LENGTH_SCALES: [f64; 14] = [
    0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0,
];
const NOISE_VARIANCES: [f64; 8] = [0.003, 0.01, 0.03, 0.05, 0.1, 0.2, 0.3, 1.0];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .ok_or("usage: rte_evidence OFFLINE_DIR")?;
    let paths = OfflinePaths::in_dir(std::path::Path::new(&dir));
    let kept = Repertoire::load(&paths.kept)?;
    let baselines = kept.baselines()?;
    let priors: PriorSamples = dynamics::artifact::load(&paths.priors)?;
    let groups: Vec<Vec<(usize, [f64; 2])>> = priors
        .samples
        .iter()
        .map(|s| {
            s.interactions
                .iter()
                .map(|i| (i.gait as usize, i.displacement))
                .collect()
        })
        .collect();
    println!(
        "RTE log evidence over {} prior environments x {} interactions (signal variance {})",
        groups.len(),
        groups.first().map_or(0, Vec::len),
        RteConfig::default().signal_variance
    );
    print!("length \\ noise");
    for n in NOISE_VARIANCES {
        print!(" | {n}");
    }
    println!();
    let mut best = (f64::NEG_INFINITY, 0.0, 0.0);
    for l in LENGTH_SCALES {
        print!("{l}");
        for n in NOISE_VARIANCES {
            let config = RteConfig {
                length_scale: l,
                noise_variance: n,
                ..RteConfig::default()
            };
            let e = config.log_evidence(&baselines, &groups)?;
            if e > best.0 {
                best = (e, l, n);
            }
            print!(" | {e:.1}");
        }
        println!();
    }
    let default = RteConfig::default();
    println!(
        "best: length scale {} m, noise variance {} m^2 (log evidence {:.1}); the default {} m, {} m^2: {:.1}",
        best.1,
        best.2,
        best.0,
        default.length_scale,
        default.noise_variance,
        default.log_evidence(&baselines, &groups)?
    );
    Ok(())
}
