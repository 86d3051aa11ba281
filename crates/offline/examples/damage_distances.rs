//! Do the prior environments of one damage state behave alike, and those of
//! different damage states differently? The evidence, on the prior data
//! alone, for `offline::calibration::pair_score` leaving pairs of one
//! damage out of its score (`docs/method.md`).
//!
//! `cargo run --release -p offline --example damage_distances -- DIR`
//!
//! DIR is an offline directory (`colearn offline --out DIR`). For every
//! pair of prior samples: the root mean square, over the kept gaits, of the
//! difference of their GPs' mean displacement distortions (dx, dy: Eq. 31's
//! X_d w), in units of the pair's noise standard deviation (calibrated, as
//! the clustering uses it). Printed: the quantiles of that distance over the
//! pairs of one damage and over the pairs of different damage.

use dynamics::{DistortionBasis, OfflinePaths, PriorSamples, Representation, artifact};

fn quantiles(mut v: Vec<f64>) -> String {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!(
        "{} pairs: min {:.2}, 10% {:.2}, 25% {:.2}, median {:.2}, 75% {:.2}, 90% {:.2}, max {:.2}",
        v.len(),
        q(0.0),
        q(0.1),
        q(0.25),
        q(0.5),
        q(0.75),
        q(0.9),
        q(1.0)
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .ok_or("usage: damage_distances OFFLINE_DIR")?;
    let paths = OfflinePaths::in_dir(std::path::Path::new(&dir));
    let basis: DistortionBasis = artifact::load(&paths.basis)?;
    let priors: PriorSamples = artifact::load(&paths.priors)?;
    let coords = &basis.of(Representation::Displacement).coordinates;
    let gaits = coords.first().map_or(0, |c| c.len());
    // Each sample's mean distortion of every gait, per output.
    let means: Vec<Vec<[f64; 2]>> = priors
        .samples
        .iter()
        .map(|s| {
            (0..gaits)
                .map(|g| {
                    [0, 1].map(|d| {
                        coords[d]
                            .row(g)
                            .iter()
                            .zip(&s.displacement[d].weights)
                            .map(|(x, w)| x * w)
                            .sum()
                    })
                })
                .collect()
        })
        .collect();
    let noise = |k: usize| {
        let p = &priors.samples[k].displacement;
        ((p[0].noise_variance + p[1].noise_variance) / 2.0).sqrt()
    };
    let (mut same, mut different) = (Vec::new(), Vec::new());
    for a in 0..means.len() {
        for b in a + 1..means.len() {
            let ms: f64 = means[a]
                .iter()
                .zip(&means[b])
                .map(|(x, y)| (x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2))
                .sum::<f64>()
                / (2 * gaits) as f64;
            let distance = ms.sqrt() / (0.5 * (noise(a) + noise(b)));
            let damage = |k: usize| priors.samples[k].environment.damaged_leg;
            if damage(a) == damage(b) {
                same.push(distance);
            } else {
                different.push(distance);
            }
        }
    }
    println!(
        "{} prior samples over {gaits} gaits; distance: RMS difference of the mean distortions, in noise standard deviations",
        priors.samples.len()
    );
    println!("one damage:       {}", quantiles(same.clone()));
    println!("different damage: {}", quantiles(different.clone()));
    let median_different = {
        let mut d = different.clone();
        d.sort_by(f64::total_cmp);
        d[d.len() / 2]
    };
    let nearer = same.iter().filter(|&&d| d < median_different).count();
    println!(
        "pairs of one damage nearer than the median pair of different damage: {nearer} of {}",
        same.len()
    );
    Ok(())
}
