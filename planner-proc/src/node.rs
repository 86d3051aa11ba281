//! The planner process as plain state fed plain messages: [`PlannerNode`]
//! takes prediction tables, robot states and interactions as they arrive and
//! says, once it holds the state and the table of the same step, which gait
//! to command. [`crate::serve`] only moves messages between it and iceoryx2,
//! so every rule here is tested without IPC.

use ipc_types::{
    Expected, GaitPrediction, Interaction, PredictionTableHeader, RobotState, TableVariance,
    ValidationError,
};
use maze::Pose;

use crate::{Hints, KnownCollisions, PlanError, Planner};

/// What became of a prediction table offered to the node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableTaken {
    /// The first table of its step: the node now plans from it.
    NewStep,
    /// Another table of the step already held (a second learner during a
    /// swap): it replaces the held one.
    SameStep,
    /// Older than the table held (a swapped-in learner's first tables, which
    /// replay the episode): ignored, so the node never goes back in time.
    Older,
}

/// The gait to command now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Decision {
    /// The episode it is for.
    pub episode: u64,
    /// The step it is for.
    pub step: u32,
    /// The gait.
    pub gait: u32,
}

/// One robot's planner between messages.
#[derive(Clone, Debug)]
pub struct PlannerNode {
    robot: u32,
    gait_count: u32,
    /// The robot's latest state: (episode, step, pose).
    state: Option<(u64, u32, Pose)>,
    /// The (episode, step) of the table held.
    table_step: Option<(u64, u32)>,
    means: Vec<[f64; 2]>,
    turns: Vec<f64>,
    variances: Vec<[f64; 2]>,
    /// Whether the table held carries the model's variances.
    has_variances: bool,
    known: KnownCollisions,
    /// The last (episode, step) commanded: one command per step.
    commanded: Option<(u64, u32)>,
}

impl PlannerNode {
    /// A planner for `robot` with a repertoire of `gaits` gaits.
    pub fn new(robot: u32, gaits: usize) -> Result<Self, PlanError> {
        let gait_count = u32::try_from(gaits)
            .ok()
            .filter(|&g| g > 0)
            .ok_or(PlanError::BadConfig("a repertoire of 1 to u32::MAX gaits"))?;
        Ok(Self {
            robot,
            gait_count,
            state: None,
            table_step: None,
            means: vec![[0.0; 2]; gaits],
            turns: vec![0.0; gaits],
            variances: vec![[0.0; 2]; gaits],
            has_variances: false,
            known: KnownCollisions::new(),
            commanded: None,
        })
    }

    /// The episode of the latest state (0 before any).
    pub fn episode(&self) -> u64 {
        self.state.map_or(0, |s| s.0)
    }

    /// What a message must be to be taken: this robot, this repertoire, not
    /// an earlier episode.
    fn expected(&self) -> Expected {
        Expected {
            robot_id: self.robot,
            episode: self.episode(),
            min_step: 0,
            gait_count: self.gait_count,
        }
    }

    /// Offers a prediction table. A refused one (wrong robot, length, NaN,
    /// an earlier episode) changes nothing.
    pub fn on_table(
        &mut self,
        header: &PredictionTableHeader,
        entries: &[GaitPrediction],
    ) -> Result<TableTaken, ValidationError> {
        header.validate(entries, &self.expected())?;
        let step = (header.header.episode, header.header.step);
        if self.table_step.is_some_and(|held| step < held) {
            return Ok(TableTaken::Older);
        }
        for (((mean, turn), variance), entry) in self
            .means
            .iter_mut()
            .zip(&mut self.turns)
            .zip(&mut self.variances)
            .zip(entries)
        {
            *mean = [entry.mean_dx, entry.mean_dy];
            *turn = entry.turn;
            *variance = [entry.var_dx, entry.var_dy];
        }
        self.has_variances = header.variance_kind() == Some(TableVariance::Model);
        let taken = if self.table_step == Some(step) {
            TableTaken::SameStep
        } else {
            TableTaken::NewStep
        };
        self.table_step = Some(step);
        Ok(taken)
    }

    /// Takes the robot's state; a new episode forgets the collisions seen.
    pub fn on_state(&mut self, state: &RobotState) -> Result<(), ValidationError> {
        state.validate(&self.expected())?;
        if self.state.is_none_or(|s| s.0 != state.header.episode) {
            self.known.clear();
        }
        self.state = Some((
            state.header.episode,
            state.header.step,
            Pose::new(state.x, state.y, state.theta),
        ));
        Ok(())
    }

    /// Takes an executed step: whether its gait collided from the pose the
    /// robot is (back) at.
    pub fn on_interaction(&mut self, interaction: &Interaction) -> Result<(), ValidationError> {
        interaction.validate(&self.expected())?;
        if let (Some(collided), true) = (
            interaction.collided(),
            self.state
                .is_some_and(|s| s.0 == interaction.header.episode),
        ) {
            self.known.observe(interaction.gait as usize, collided);
        }
        Ok(())
    }

    /// The gait to command, once the state and the table of one step are
    /// held and that step has not been commanded yet. The risk planner
    /// refuses a table without the model's variances
    /// ([`PlanError::NoVariances`]).
    pub fn decide(&mut self, planner: &Planner) -> Result<Option<Decision>, PlanError> {
        let Some((episode, step, pose)) = self.state else {
            return Ok(None);
        };
        if self.table_step != Some((episode, step)) || self.commanded == Some((episode, step)) {
            return Ok(None);
        }
        let choice = planner.choose_with(
            pose,
            &self.means,
            &Hints {
                turns: Some(&self.turns),
                known_collisions: self.known.gaits(),
                variances: self.has_variances.then_some(&self.variances[..]),
            },
        )?;
        self.commanded = Some((episode, step));
        Ok(Some(Decision {
            episode,
            step,
            // Below gait_count, which is a u32.
            gait: choice.gait as u32,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PlannerConfig;
    use ipc_types::MessageHeader;
    use maze::Maze;

    const ROBOT: u32 = 1;
    const GAITS: usize = 3;

    fn planner() -> Planner {
        Planner::new(Maze::paper(), PlannerConfig::default()).unwrap()
    }

    fn state(episode: u64, step: u32) -> RobotState {
        RobotState {
            header: MessageHeader::new(ROBOT, episode, step, 0),
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        }
    }

    /// A table for (episode, step) in which gait `best` goes furthest forward.
    fn table(episode: u64, step: u32, best: usize) -> (PredictionTableHeader, Vec<GaitPrediction>) {
        let entries = (0..GAITS)
            .map(|i| GaitPrediction {
                mean_dx: if i == best { 1.0 } else { 0.2 },
                mean_dy: 0.0,
                var_dx: 0.0,
                var_dy: 0.0,
                turn: 0.0,
            })
            .collect();
        let header = PredictionTableHeader {
            header: MessageHeader::new(ROBOT, episode, step, 0),
            gait_count: GAITS as u32,
            mixture_weight_count: 0,
            system_version: 0,
            variance: ipc_types::TableVariance::Model as u32,
            reserved: 0,
        };
        (header, entries)
    }

    fn interaction(episode: u64, step: u32, gait: u32, collided: bool) -> Interaction {
        Interaction {
            header: MessageHeader::new(ROBOT, episode, step, 0),
            dx: 0.0,
            dy: 0.0,
            yaw_change: 0.0,
            arc_v: 0.0,
            arc_omega: 0.0,
            arc_phi: 0.0,
            gait,
            collided: u8::from(collided),
            reserved: [0; 3],
        }
    }

    fn node() -> PlannerNode {
        PlannerNode::new(ROBOT, GAITS).unwrap()
    }

    #[test]
    fn commands_once_per_step_when_state_and_table_agree() {
        let (p, mut n) = (planner(), node());
        n.on_state(&state(0, 0)).unwrap();
        assert_eq!(n.decide(&p).unwrap(), None, "no table yet");
        let (h, e) = table(0, 0, 2);
        assert_eq!(n.on_table(&h, &e).unwrap(), TableTaken::NewStep);
        let d = n.decide(&p).unwrap().unwrap();
        assert_eq!((d.episode, d.step, d.gait), (0, 0, 2));
        assert_eq!(n.decide(&p).unwrap(), None, "the step is commanded");
        // The next state without its table: nothing to do yet.
        n.on_state(&state(0, 1)).unwrap();
        assert_eq!(n.decide(&p).unwrap(), None);
        let (h, e) = table(0, 1, 1);
        n.on_table(&h, &e).unwrap();
        assert_eq!(n.decide(&p).unwrap().map(|d| d.gait), Some(1));
    }

    #[test]
    fn the_risk_planner_refuses_a_table_without_the_models_variances() {
        let risk = Planner::new(Maze::paper(), PlannerConfig::risk()).unwrap();
        let mut n = node();
        n.on_state(&state(0, 0)).unwrap();
        let (mut h, e) = table(0, 0, 2);
        h.variance = TableVariance::Absent as u32;
        n.on_table(&h, &e).unwrap();
        assert!(
            matches!(
                n.decide(&risk),
                Err(PlanError::NoVariances { given: 0, .. })
            ),
            "a table without variances"
        );
        // The mean planner takes it; with the model's variances so does risk.
        assert_eq!(n.decide(&planner()).unwrap().map(|d| d.gait), Some(2));
        let mut n = node();
        n.on_state(&state(0, 0)).unwrap();
        h.variance = TableVariance::Model as u32;
        n.on_table(&h, &e).unwrap();
        assert_eq!(n.decide(&risk).unwrap().map(|d| d.gait), Some(2));
        // A kind this build does not know is refused with the table.
        h.variance = 7;
        assert!(n.on_table(&h, &e).is_err());
    }

    #[test]
    fn an_older_table_never_replaces_the_one_held() {
        let (p, mut n) = (planner(), node());
        n.on_state(&state(0, 5)).unwrap();
        let (h, e) = table(0, 5, 2);
        n.on_table(&h, &e).unwrap();
        // A swapped-in learner replays the episode: its table of step 3
        // arrives after the step-5 table and must not be planned from.
        let (h, e) = table(0, 3, 0);
        assert_eq!(n.on_table(&h, &e).unwrap(), TableTaken::Older);
        assert_eq!(n.decide(&p).unwrap().map(|d| d.gait), Some(2));
    }

    #[test]
    fn a_table_of_an_earlier_episode_or_another_robot_is_refused() {
        let mut n = node();
        n.on_state(&state(2, 0)).unwrap();
        let (h, e) = table(1, 9, 0);
        assert!(matches!(
            n.on_table(&h, &e),
            Err(ValidationError::Stale { .. })
        ));
        let (mut h, e) = table(2, 0, 0);
        h.header.robot_id = ROBOT + 1;
        assert!(matches!(
            n.on_table(&h, &e),
            Err(ValidationError::WrongRobot { .. })
        ));
        let (h, mut e) = table(2, 0, 0);
        e[1].mean_dx = f64::NAN;
        assert!(n.on_table(&h, &e).is_err());
    }

    #[test]
    fn a_gait_seen_to_collide_is_not_chosen_again_from_the_same_pose() {
        let (p, mut n) = (planner(), node());
        n.on_state(&state(0, 0)).unwrap();
        let (h, e) = table(0, 0, 2);
        n.on_table(&h, &e).unwrap();
        assert_eq!(n.decide(&p).unwrap().map(|d| d.gait), Some(2));
        // Gait 2 collided: the robot is back where it was, two steps later.
        n.on_state(&state(0, 2)).unwrap();
        n.on_interaction(&interaction(0, 0, 2, true)).unwrap();
        let (h, e) = table(0, 2, 2);
        n.on_table(&h, &e).unwrap();
        let again = n.decide(&p).unwrap().unwrap();
        assert_ne!(again.gait, 2, "gait 2 is known to collide from here");
    }

    #[test]
    fn an_episode_boundary_forgets_the_collisions_seen() {
        let (p, mut n) = (planner(), node());
        n.on_state(&state(0, 3)).unwrap();
        n.on_interaction(&interaction(0, 2, 2, true)).unwrap();
        n.on_state(&state(1, 0)).unwrap();
        let (h, e) = table(1, 0, 2);
        n.on_table(&h, &e).unwrap();
        assert_eq!(n.decide(&p).unwrap().map(|d| d.gait), Some(2));
    }

    #[test]
    fn a_planner_joining_mid_episode_commands_the_current_step() {
        // A restarted or swapped-in planner gets the last state and table
        // from the services' history, and the episode's interactions.
        let (p, mut n) = (planner(), node());
        let (h, e) = table(0, 7, 1);
        n.on_table(&h, &e).unwrap();
        n.on_state(&state(0, 7)).unwrap();
        for step in 0..7 {
            n.on_interaction(&interaction(0, step, 0, false)).unwrap();
        }
        n.on_interaction(&interaction(0, 6, 1, true)).unwrap();
        let d = n.decide(&p).unwrap().unwrap();
        assert_eq!((d.episode, d.step), (0, 7));
        assert_ne!(d.gait, 1, "the replayed collision is remembered");
    }
}
