//! Algorithm 3 (Sec. V-B): the crossover that makes offspring from parents.

use rand::Rng;
use rand_distr::{Distribution, Normal};

use robot::ant::LEGS;
use robot::controller::{GENE_COUNT, GENES_PER_LEG};

/// Variation operators of Algorithm 3, with the paper's rates as defaults.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Crossover {
    /// Chance that a leg takes its 6-gene segment from another parent (Sec. V-B: 20%).
    pub leg_swap_probability: f64,
    /// Fraction of offspring that get the large mutation (Sec. V-B: 60%).
    pub large_mutation_fraction: f64,
    /// Per-gene chance of the large mutation: redrawn uniformly in [0, 1] (Sec. V-B: 10%).
    pub large_mutation_rate: f64,
    /// Standard deviation of the small noise added to every gene (Algorithm 3: 0.1).
    pub noise_sigma: f64,
}

/// Sec. V-B: "each leg has 20% chance to use the corresponding gene segment
/// from another controller".
pub const LEG_SWAP_PROBABILITY: f64 = 0.2;
/// Sec. V-B: "we apply this large mutation to only 60% of off-springs".
pub const LARGE_MUTATION_FRACTION: f64 = 0.6;
/// Sec. V-B: "each parameter has 10% of probability to mutate into any possible value".
pub const LARGE_MUTATION_RATE: f64 = 0.1;
/// Algorithm 3: small noise N(0, 0.1) on every gene.
pub const NOISE_SIGMA: f64 = 0.1;

impl Default for Crossover {
    fn default() -> Self {
        Self {
            leg_swap_probability: LEG_SWAP_PROBABILITY,
            large_mutation_fraction: LARGE_MUTATION_FRACTION,
            large_mutation_rate: LARGE_MUTATION_RATE,
            noise_sigma: NOISE_SIGMA,
        }
    }
}

impl Crossover {
    /// Checks that every rate is a probability and the noise is non-negative.
    pub fn validate(&self) -> Result<(), String> {
        for (name, p) in [
            ("leg swap probability", self.leg_swap_probability),
            ("large mutation fraction", self.large_mutation_fraction),
            ("large mutation rate", self.large_mutation_rate),
        ] {
            if !(p.is_finite() && (0.0..=1.0).contains(&p)) {
                return Err(format!("{name} must be in [0, 1], got {p}"));
            }
        }
        if !(self.noise_sigma.is_finite() && self.noise_sigma >= 0.0) {
            return Err(format!(
                "noise sigma must be >= 0, got {}",
                self.noise_sigma
            ));
        }
        Ok(())
    }

    /// Makes `count` offspring from `parents` (at least one). Offspring `i`
    /// starts from parent `i mod len`; each leg swaps in another parent's
    /// segment with [`Crossover::leg_swap_probability`]; then the large
    /// mutation and the clipped noise of Algorithm 3.
    pub fn offspring(
        &self,
        parents: &[[f64; GENE_COUNT]],
        count: usize,
        rng: &mut impl Rng,
    ) -> Vec<[f64; GENE_COUNT]> {
        assert!(!parents.is_empty(), "crossover needs at least one parent");
        let noise = Normal::new(0.0, self.noise_sigma).expect("validated sigma");
        (0..count)
            .map(|i| {
                let base = i % parents.len();
                let mut child = parents[base];
                // swap_leg_genes(G, 0.2)
                if parents.len() > 1 {
                    for leg in 0..LEGS {
                        if rng.random::<f64>() < self.leg_swap_probability {
                            // Another parent, uniformly among the others.
                            let mut donor = rng.random_range(0..parents.len() - 1);
                            if donor >= base {
                                donor += 1;
                            }
                            let segment = leg * GENES_PER_LEG..(leg + 1) * GENES_PER_LEG;
                            child[segment.clone()].copy_from_slice(&parents[donor][segment]);
                        }
                    }
                }
                // large_mutation(theta, 0.1) on 60% of offspring
                if rng.random::<f64>() < self.large_mutation_fraction {
                    for g in child.iter_mut() {
                        if rng.random::<f64>() < self.large_mutation_rate {
                            *g = rng.random::<f64>();
                        }
                    }
                }
                // clip(theta + N(0, 0.1), 0, 1) on all offspring
                for g in child.iter_mut() {
                    *g = (*g + noise.sample(rng)).clamp(0.0, 1.0);
                }
                child
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn offspring_are_valid_and_inherit_legs() {
        let parents = [[0.0; GENE_COUNT], [1.0; GENE_COUNT]];
        let quiet = Crossover {
            large_mutation_fraction: 0.0,
            noise_sigma: 0.0,
            ..Crossover::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let kids = quiet.offspring(&parents, 2000, &mut rng);
        let mut swapped_legs = 0;
        for (i, kid) in kids.iter().enumerate() {
            let base = parents[i % 2][0];
            for leg in 0..LEGS {
                let seg = &kid[leg * GENES_PER_LEG..(leg + 1) * GENES_PER_LEG];
                // A segment is whole: all from one parent.
                assert!(seg.iter().all(|&g| g == seg[0]));
                swapped_legs += usize::from(seg[0] != base);
            }
        }
        let rate = swapped_legs as f64 / (2000.0 * LEGS as f64);
        assert!(
            (rate - LEG_SWAP_PROBABILITY).abs() < 0.02,
            "swap rate {rate}"
        );

        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for kid in Crossover::default().offspring(&parents, 500, &mut rng) {
            assert!(kid.iter().all(|g| (0.0..=1.0).contains(g)));
        }
    }

    #[test]
    fn the_large_mutation_hits_the_stated_fraction() {
        let parents = [[0.5; GENE_COUNT]];
        let no_noise = Crossover {
            noise_sigma: 0.0,
            ..Crossover::default()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let kids = no_noise.offspring(&parents, 4000, &mut rng);
        let mutated = kids.iter().filter(|k| k.iter().any(|&g| g != 0.5)).count();
        // 60% get the operator; of those, 1 - 0.9^24 = 92% change some gene.
        let expected = LARGE_MUTATION_FRACTION * (1.0 - (1.0 - LARGE_MUTATION_RATE).powi(24));
        let rate = mutated as f64 / 4000.0;
        assert!((rate - expected).abs() < 0.03, "{rate} vs {expected}");
    }
}
