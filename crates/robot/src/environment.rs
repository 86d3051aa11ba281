//! The conditions an execution runs in: ground friction, torque scale (the
//! paper's stand-in for payload), leg damage and a random perturbation.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::SimError;

/// Default ground friction coefficient (Sec. V-B: "friction coefficient equal to 1.0").
pub const DEFAULT_FRICTION: f64 = 1.0;
/// Default torque scale: full torque, no payload (Sec. V-B).
pub const DEFAULT_TORQUE_SCALE: f64 = 1.0;
/// Default standard deviation of the per-step motor-target noise, in radians.
///
/// Chosen so that repeated executions of one gait end a few centimetres to a
/// few decimetres apart (measured: see the crate README), like a real robot,
/// without drowning the differences between gaits.
pub const DEFAULT_PERTURBATION: f64 = 0.05;

/// Friction values accepted; outside this the contact model is meaningless.
pub const FRICTION_RANGE: [f64; 2] = [0.05, 3.0];
/// Torque scales accepted.
pub const TORQUE_SCALE_RANGE: [f64; 2] = [0.05, 2.0];
/// Perturbation standard deviations accepted, in radians.
pub const PERTURBATION_RANGE: [f64; 2] = [0.0, 0.5];

/// Which leg, if any, is damaged. A damaged leg's knee is held at its most
/// raised flexion (30 deg) and ignores the controller (Sec. V-A, Fig. 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Damage {
    /// All four legs work.
    #[default]
    Intact,
    /// Leg `k` (1..=4, in the order of [`crate::ant::LEG_DIRECTIONS`]) is damaged.
    Leg(u8),
}

impl Damage {
    /// The damaged leg's index 0..4, if any.
    pub fn leg_index(self) -> Option<usize> {
        match self {
            Damage::Intact => None,
            Damage::Leg(k) => Some(usize::from(k) - 1),
        }
    }

    /// All five damage states of Sec. V-C: intact, then legs 1 to 4.
    pub const ALL: [Damage; 5] = [
        Damage::Intact,
        Damage::Leg(1),
        Damage::Leg(2),
        Damage::Leg(3),
        Damage::Leg(4),
    ];
}

impl fmt::Display for Damage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Damage::Intact => write!(f, "intact"),
            Damage::Leg(k) => write!(f, "leg{k}"),
        }
    }
}

impl FromStr for Damage {
    type Err = SimError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim().to_ascii_lowercase();
        if s == "intact" || s == "none" {
            return Ok(Damage::Intact);
        }
        let digits = s.strip_prefix("leg").unwrap_or(&s);
        match digits.parse::<u8>() {
            Ok(k @ 1..=4) => Ok(Damage::Leg(k)),
            _ => Err(SimError::InvalidEnvironment(format!(
                "damage must be intact, none or leg1..leg4, not {s:?}"
            ))),
        }
    }
}

/// The environment of one execution. Build it with [`Environment::default`]
/// and the `with_*` methods, then [`Environment::validate`] (execution
/// validates it too).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Environment {
    /// Ground friction coefficient (Coulomb).
    pub friction: f64,
    /// Multiplies every motor's torque (payload model, Sec. V-A).
    pub torque_scale: f64,
    /// Leg damage.
    pub damage: Damage,
    /// Standard deviation (radians) of the Gaussian noise added to every
    /// motor target at every step; 0 makes executions independent of the seed.
    pub perturbation: f64,
}

impl Default for Environment {
    fn default() -> Self {
        Self {
            friction: DEFAULT_FRICTION,
            torque_scale: DEFAULT_TORQUE_SCALE,
            damage: Damage::Intact,
            perturbation: DEFAULT_PERTURBATION,
        }
    }
}

impl Environment {
    /// The simulated environment of a labelled one (Table I's, the basis
    /// environments'): its damage, friction and torque, with the default
    /// perturbation of a deployment.
    pub fn of_label(label: &dynamics::EnvironmentLabel) -> Self {
        let damage = label.damaged_leg.map_or(Damage::Intact, Damage::Leg);
        Self::default()
            .with_damage(damage)
            .with_friction(label.friction)
            .with_torque_scale(label.torque_scale)
    }

    /// This environment with another ground friction.
    pub fn with_friction(mut self, friction: f64) -> Self {
        self.friction = friction;
        self
    }

    /// This environment with another torque scale.
    pub fn with_torque_scale(mut self, torque_scale: f64) -> Self {
        self.torque_scale = torque_scale;
        self
    }

    /// This environment with another damage state.
    pub fn with_damage(mut self, damage: Damage) -> Self {
        self.damage = damage;
        self
    }

    /// This environment with another perturbation strength.
    pub fn with_perturbation(mut self, perturbation: f64) -> Self {
        self.perturbation = perturbation;
        self
    }

    /// Checks every field, naming the first one out of range.
    pub fn validate(&self) -> Result<(), SimError> {
        check_range("friction", self.friction, FRICTION_RANGE)?;
        check_range("torque scale", self.torque_scale, TORQUE_SCALE_RANGE)?;
        check_range("perturbation", self.perturbation, PERTURBATION_RANGE)?;
        if let Damage::Leg(k) = self.damage
            && !(1..=4).contains(&k)
        {
            return Err(SimError::InvalidEnvironment(format!(
                "damaged leg must be 1..4, got {k}"
            )));
        }
        Ok(())
    }
}

fn check_range(name: &str, value: f64, [lo, hi]: [f64; 2]) -> Result<(), SimError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(SimError::InvalidEnvironment(format!(
            "{name} must be in [{lo}, {hi}], got {value}"
        )))
    }
}

impl fmt::Display for Environment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} friction {} torque {} perturbation {}",
            self.damage, self.friction, self.torque_scale, self.perturbation
        )
    }
}
