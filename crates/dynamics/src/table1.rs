//! Table I's environments (Sec. V-D) and Sec. VI-B's unseen one: the
//! built-in scenario ([`crate::scenario::Scenario::table1`]) that both
//! sides use unless told another, the archive side to generate the
//! labelled episodes (`offline::table1`) and the online side to put robots
//! in them (the fleet, Table II, the dynamics experiment).

use std::borrow::Cow;

use crate::environment::EnvironmentLabel;

/// One environment of a scenario (Table I's, or one from a file).
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioEnvironment {
    /// Its label (`env 1` ...).
    pub name: Cow<'static, str>,
    /// Nominal damage, friction and torque.
    pub nominal: EnvironmentLabel,
    /// Episodes drawn from it.
    pub episodes: usize,
    /// The robot id of its episodes (and of their seeds).
    pub robot: u32,
    /// Every episode's length, or `None` for Table I's uniform 6..20.
    pub length: Option<usize>,
}

/// Table I: env 1 intact, friction 0.95, torque 0.95, 20 episodes; env 2
/// leg 1, 0.85, 0.92, 10; env 3 leg 2, 0.73, 0.90, 5; env 4 leg 3, 0.88,
/// 0.76, 15.
pub const TABLE_I: [ScenarioEnvironment; 4] = [
    env("env 1", None, 0.95, 0.95, 20, 0),
    env("env 2", Some(1), 0.85, 0.92, 10, 1),
    env("env 3", Some(2), 0.73, 0.90, 5, 2),
    env("env 4", Some(3), 0.88, 0.76, 15, 3),
];

/// Sec. VI-B's unseen environment (leg 4 damaged, friction 0.77, torque
/// 0.82) as Fig. 17 adds it to the archive: one episode of 35
/// interactions.
pub const UNSEEN: ScenarioEnvironment = ScenarioEnvironment {
    name: Cow::Borrowed("unseen"),
    nominal: EnvironmentLabel {
        damaged_leg: Some(4),
        friction: 0.77,
        torque_scale: 0.82,
    },
    episodes: 1,
    robot: FIRST_ROBOT + 4,
    length: Some(35),
};

const fn env(
    name: &'static str,
    damaged_leg: Option<u8>,
    friction: f64,
    torque_scale: f64,
    episodes: usize,
    index: u32,
) -> ScenarioEnvironment {
    ScenarioEnvironment {
        name: Cow::Borrowed(name),
        nominal: EnvironmentLabel {
            damaged_leg,
            friction,
            torque_scale,
        },
        episodes,
        robot: FIRST_ROBOT + index,
        length: None,
    }
}

/// Robot id of env k's episodes (k from 0): 101 + k (they are no live
/// robot's).
pub const FIRST_ROBOT: u32 = 101;
