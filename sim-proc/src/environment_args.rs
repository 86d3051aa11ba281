//! The environment options every command that runs the robot takes, with one
//! set of flag names: `sim-proc serve` and `colearn execute|plot|maze|run`.

use robot::SimError;
use robot::environment::{
    DEFAULT_FRICTION, DEFAULT_PERTURBATION, DEFAULT_TORQUE_SCALE, Damage, Environment,
};

/// The robot's environment and the seed of its random processes.
#[derive(clap::Args, Clone, Copy, Debug, PartialEq)]
pub struct EnvironmentArgs {
    /// Damage: intact or leg1..leg4 (that leg's knee held at 30 deg).
    #[arg(long, alias = "env", default_value = "intact")]
    pub damage: Damage,
    /// Ground friction coefficient.
    #[arg(long, default_value_t = DEFAULT_FRICTION)]
    pub friction: f64,
    /// Torque scale (payload): multiplies every motor's torque.
    #[arg(long, default_value_t = DEFAULT_TORQUE_SCALE)]
    pub torque: f64,
    /// Std (rad) of the per-step motor-target noise; 0 for none.
    #[arg(long, default_value_t = DEFAULT_PERTURBATION)]
    pub perturbation: f64,
    /// Seed of the random processes: the perturbation (and, for the maze
    /// commands, the episodes' starts).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl EnvironmentArgs {
    /// The checked environment.
    pub fn environment(&self) -> Result<Environment, SimError> {
        let env = Environment::default()
            .with_damage(self.damage)
            .with_friction(self.friction)
            .with_torque_scale(self.torque)
            .with_perturbation(self.perturbation);
        env.validate()?;
        Ok(env)
    }

    /// The options of `environment`, with `seed`.
    pub fn of(environment: &Environment, seed: u64) -> Self {
        Self {
            damage: environment.damage,
            friction: environment.friction,
            torque: environment.torque_scale,
            perturbation: environment.perturbation,
            seed,
        }
    }

    /// The flags that give these same options to another process.
    pub fn to_flags(&self) -> Vec<String> {
        vec![
            "--damage".into(),
            self.damage.to_string(),
            "--friction".into(),
            self.friction.to_string(),
            "--torque".into(),
            self.torque.to_string(),
            "--perturbation".into(),
            self.perturbation.to_string(),
            "--seed".into(),
            self.seed.to_string(),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        env: EnvironmentArgs,
    }

    #[test]
    fn flags_given_to_another_process_parse_back_to_the_same_options() {
        let a = Cli::parse_from(["x", "--env", "leg2", "--friction", "0.85", "--seed", "4"]).env;
        assert_eq!(a.damage, Damage::Leg(2));
        let flags = a.to_flags();
        let b = Cli::parse_from(std::iter::once("x".to_string()).chain(flags)).env;
        assert_eq!(a, b);
        // Parsed, then refused by the environment's own check.
        let negative = Cli::try_parse_from(["x", "--friction=-1"]).unwrap();
        assert!(negative.env.environment().is_err());
    }
}
