//! Service names: the one place that says what each service is called.
//!
//! Every name is `<namespace>/robot/<id>/<topic>`; a wake-up event beside a
//! topic is `<topic name>/wake`. The namespace separates concurrent runs (a
//! test or a benchmark puts its pid in it); the live pipeline uses
//! [`DEFAULT_NAMESPACE`].

/// The namespace of the live pipeline.
pub const DEFAULT_NAMESPACE: &str = "colearn";

/// A publish-subscribe topic of the live pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Topic {
    /// [`crate::RobotState`], simulator -> planner, learner.
    RobotState,
    /// [`crate::Interaction`], simulator -> learner, planner.
    Interaction,
    /// [`crate::Command`], planner -> simulator.
    Command,
    /// [`crate::PredictionTableHeader`] + `[GaitPrediction]`, learner -> planner.
    PredictionTable,
    /// [`crate::Health`], every process -> supervisor.
    Health,
    /// [`crate::MixtureWeightsHeader`] + `[f64]`, a mixture learner -> any
    /// reader (beside every prediction table).
    MixtureWeights,
}

impl Topic {
    /// Every topic.
    pub const ALL: [Self; 6] = [
        Self::RobotState,
        Self::Interaction,
        Self::Command,
        Self::PredictionTable,
        Self::Health,
        Self::MixtureWeights,
    ];

    /// The last part of the topic's service name.
    pub fn suffix(self) -> &'static str {
        match self {
            Self::RobotState => "state",
            Self::Interaction => "interaction",
            Self::Command => "command",
            Self::PredictionTable => "prediction-table",
            Self::Health => "health",
            Self::MixtureWeights => "mixture-weights",
        }
    }
}

/// The service names of one robot's pipeline.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ServiceNames {
    namespace: String,
    robot_id: u32,
}

impl ServiceNames {
    /// The live pipeline's names for `robot_id`.
    pub fn for_robot(robot_id: u32) -> Self {
        Self::new(DEFAULT_NAMESPACE, robot_id)
    }

    /// Names for `robot_id` under `namespace` (for example one holding a
    /// test's pid, so parallel runs do not meet).
    pub fn new(namespace: &str, robot_id: u32) -> Self {
        Self {
            namespace: namespace.to_owned(),
            robot_id,
        }
    }

    /// The robot these names are for.
    pub fn robot_id(&self) -> u32 {
        self.robot_id
    }

    /// The publish-subscribe service of `topic`.
    pub fn topic(&self, topic: Topic) -> String {
        format!(
            "{}/robot/{}/{}",
            self.namespace,
            self.robot_id,
            topic.suffix()
        )
    }

    /// The event service that wakes `topic`'s subscribers.
    pub fn wake(&self, topic: Topic) -> String {
        format!("{}/wake", self.topic(topic))
    }

    /// The request-response service robots upload finished episodes to
    /// (shared by the fleet: not per robot).
    pub fn episode_upload(&self) -> String {
        format!("{}/archive/episode-upload", self.namespace)
    }

    /// The event service that wakes the archive when an upload is sent.
    pub fn archive_wake(&self) -> String {
        format!("{}/archive/wake", self.namespace)
    }

    /// The request-response service on which the supervisor of a running
    /// robot's pipeline takes swap requests (`colearn swap`): one per
    /// robot, since a fleet runs several in one namespace.
    pub fn supervisor_control(&self) -> String {
        format!(
            "{}/robot/{}/supervisor/control",
            self.namespace, self.robot_id
        )
    }

    /// The namespace.
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// The publish-subscribe service of the latest adaptation system (shared
    /// by the fleet).
    pub fn adaptation_system(&self) -> String {
        format!("{}/archive/adaptation-system", self.namespace)
    }
}
