//! The periodic open-loop controller of Sec. V-A (after Cully et al., the
//! controller RTE uses): each of the 8 motors follows a smoothed square wave.
//!
//! # Genes and their mapping
//!
//! A genotype is 24 numbers in [0, 1], laid out leg by leg (so that Algorithm 3
//! can swap a leg's 6-gene segment): for leg `l` (0..4) and joint `j`
//! (0 = hip, 1 = knee), genes `6 l + 3 j + {0, 1, 2}` are the amplitude `a`,
//! phase `p` and duty cycle `d` of that motor.
//!
//! Over one period of [`STEPS_PER_PERIOD`] steps the raw signal is `+a` while
//! the period fraction `(k / 100 - p) mod 1` is below `d`, and `-a` otherwise.
//! It is then smoothed by a Gaussian kernel of [`SMOOTHING_SIGMA_STEPS`]
//! (100 ms), circularly, since the signal repeats every period. The smoothed
//! value `s` in [-1, 1] is mapped onto the joint's range as
//! `angle = centre + half_width * s`: amplitude 0 holds the joint at the middle
//! of its range; amplitude 1 with duty 0.5 swings it from end to end.

use crate::SimError;
use crate::ant::{JOINTS_PER_LEG, LEGS, MOTORS, joint_range};

/// Genes per motor: amplitude, phase, duty cycle (Sec. V-A).
pub const GENES_PER_MOTOR: usize = 3;
/// Genes per leg: the segment Algorithm 3 swaps between parents.
pub const GENES_PER_LEG: usize = GENES_PER_MOTOR * JOINTS_PER_LEG;
/// The genotype length, 24: 8 motors x 3 parameters (Sec. V-A).
///
/// Defined once, in `dynamics`, because the repertoire file stores genotypes
/// (`[f64; GENE_COUNT]`, columns `gene_0..gene_23`) and `dynamics` cannot
/// depend on the robot. The layout above is the robot's and must fill it
/// exactly; the assertions below stop the build if a leg, joint or parameter
/// is added without the file format following.
pub use dynamics::GENE_COUNT;
const _: () = assert!(
    GENES_PER_LEG * LEGS == GENE_COUNT,
    "the controller's genome layout (GENES_PER_LEG x LEGS) must be dynamics::GENE_COUNT"
);
const _: () = assert!(GENES_PER_MOTOR * MOTORS == GENE_COUNT);
/// One control period, 1 s at dt 0.01 (Sec. V-A).
pub const STEPS_PER_PERIOD: usize = 100;
/// The smoothing kernel's standard deviation: 100 ms = 10 steps (Fig. 5).
pub const SMOOTHING_SIGMA_STEPS: f64 = 10.0;

/// A validated genotype: 24 finite numbers in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Genes([f64; GENE_COUNT]);

impl Genes {
    /// Checks that every gene is finite and within [0, 1].
    pub fn new(values: [f64; GENE_COUNT]) -> Result<Self, SimError> {
        for (i, &g) in values.iter().enumerate() {
            if !(g.is_finite() && (0.0..=1.0).contains(&g)) {
                return Err(SimError::InvalidGenes(format!(
                    "gene {i} must be in [0, 1], got {g}"
                )));
            }
        }
        Ok(Self(values))
    }

    /// Parses genes from a slice, checking its length as well.
    pub fn from_slice(values: &[f64]) -> Result<Self, SimError> {
        let array: [f64; GENE_COUNT] = values.try_into().map_err(|_| {
            SimError::InvalidGenes(format!(
                "a genotype has {GENE_COUNT} genes, got {}",
                values.len()
            ))
        })?;
        Self::new(array)
    }

    /// The genes that hold every joint at the middle of its range (all
    /// amplitudes zero): the robot stands still.
    pub fn hold() -> Self {
        let mut values = [0.5; GENE_COUNT];
        for motor in 0..MOTORS {
            values[motor * GENES_PER_MOTOR] = 0.0;
        }
        Self(values)
    }

    /// The raw values.
    pub fn values(&self) -> &[f64; GENE_COUNT] {
        &self.0
    }

    /// Amplitude, phase and duty cycle of `motor` (leg-major, hip before knee).
    pub fn motor(&self, motor: usize) -> [f64; GENES_PER_MOTOR] {
        let i = motor * GENES_PER_MOTOR;
        [self.0[i], self.0[i + 1], self.0[i + 2]]
    }
}

/// Motor targets over one period, precomputed from the genes so the control
/// loop only looks them up.
#[derive(Clone, Debug)]
pub struct PeriodicController {
    /// `angles[motor][k]`: target joint angle (radians) at step `k` of the period.
    angles: [[f64; STEPS_PER_PERIOD]; MOTORS],
}

impl PeriodicController {
    /// Decodes the genes into per-step joint targets.
    pub fn new(genes: &Genes) -> Self {
        let kernel = smoothing_kernel();
        let mut angles = [[0.0; STEPS_PER_PERIOD]; MOTORS];
        for (motor, out) in angles.iter_mut().enumerate() {
            let wave = square_wave(genes.motor(motor));
            let [lo, hi] = joint_range(motor % JOINTS_PER_LEG);
            let (centre, half_width) = ((lo + hi) / 2.0, (hi - lo) / 2.0);
            let radius = kernel.len() / 2;
            for (k, target) in out.iter_mut().enumerate() {
                let mut s = 0.0;
                for (i, w) in kernel.iter().enumerate() {
                    // Circular convolution: index k + i - radius modulo the period.
                    let idx = (k + STEPS_PER_PERIOD * 2 + i - radius) % STEPS_PER_PERIOD;
                    s += w * wave[idx];
                }
                *target = centre + half_width * s;
            }
        }
        Self { angles }
    }

    /// Target angle (radians) of `motor` at simulation step `step`.
    #[inline]
    pub fn target(&self, motor: usize, step: usize) -> f64 {
        self.angles[motor][step % STEPS_PER_PERIOD]
    }

    /// Rate of change of the target (rad/s), by central difference over the
    /// circular table; the PD's derivative term tracks it (Eq. 54).
    #[inline]
    pub fn target_rate(&self, motor: usize, step: usize, dt: f64) -> f64 {
        let next = self.angles[motor][(step + 1) % STEPS_PER_PERIOD];
        let prev = self.angles[motor][(step + STEPS_PER_PERIOD - 1) % STEPS_PER_PERIOD];
        (next - prev) / (2.0 * dt)
    }
}

/// The unsmoothed square wave of one motor over a period, in [-a, a].
fn square_wave([amplitude, phase, duty]: [f64; GENES_PER_MOTOR]) -> [f64; STEPS_PER_PERIOD] {
    let mut wave = [0.0; STEPS_PER_PERIOD];
    for (k, w) in wave.iter_mut().enumerate() {
        let fraction = (k as f64 / STEPS_PER_PERIOD as f64 - phase).rem_euclid(1.0);
        *w = if fraction < duty {
            amplitude
        } else {
            -amplitude
        };
    }
    wave
}

/// A normalised Gaussian kernel truncated at 3 sigma.
fn smoothing_kernel() -> Vec<f64> {
    let radius = (3.0 * SMOOTHING_SIGMA_STEPS).ceil() as i64;
    let mut kernel: Vec<f64> = (-radius..=radius)
        .map(|i| (-0.5 * (i as f64 / SMOOTHING_SIGMA_STEPS).powi(2)).exp())
        .collect();
    let sum: f64 = kernel.iter().sum();
    kernel.iter_mut().for_each(|w| *w /= sum);
    kernel
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hold_genes_give_constant_mid_range_targets() {
        let c = PeriodicController::new(&Genes::hold());
        for motor in 0..MOTORS {
            let [lo, hi] = joint_range(motor % JOINTS_PER_LEG);
            for k in 0..STEPS_PER_PERIOD {
                assert!((c.target(motor, k) - (lo + hi) / 2.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn targets_stay_in_range_and_follow_the_duty_cycle() {
        let mut values = [0.0; GENE_COUNT];
        // Hip of leg 0: full amplitude, phase 0.2, duty 0.3.
        values[0] = 1.0;
        values[1] = 0.2;
        values[2] = 0.3;
        let c = PeriodicController::new(&Genes::new(values).unwrap());
        let [lo, hi] = joint_range(0);
        let mid = (lo + hi) / 2.0;
        for k in 0..STEPS_PER_PERIOD {
            let t = c.target(0, k);
            assert!(t >= lo - 1e-12 && t <= hi + 1e-12);
        }
        // Middle of the high phase (k = 35) is high, middle of the low phase (k = 85) is low.
        assert!(c.target(0, 35) > mid + 0.5 * (hi - mid));
        assert!(c.target(0, 85) < mid - 0.5 * (hi - mid));
        // Smoothing: no jump larger than a kernel-limited slope.
        for k in 0..STEPS_PER_PERIOD {
            let jump = (c.target(0, k + 1) - c.target(0, k)).abs();
            assert!(jump < 0.1 * (hi - lo), "step {k}: jump {jump}");
        }
        // Periodic: step 100 is step 0.
        assert_eq!(c.target(0, 0), c.target(0, STEPS_PER_PERIOD));
    }

    #[test]
    fn genes_out_of_range_are_rejected() {
        let mut values = [0.5; GENE_COUNT];
        values[7] = 1.2;
        let err = Genes::new(values).unwrap_err().to_string();
        assert!(err.contains("gene 7"), "{err}");
        values[7] = f64::NAN;
        assert!(Genes::new(values).is_err());
        assert!(Genes::from_slice(&[0.5; 23]).is_err());
    }
}
