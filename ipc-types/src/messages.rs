//! The message types, exactly as they lie in shared memory.
//!
//! Each is `#[repr(C)]` with no implicit padding (reserved fields fill the
//! gaps and are written as zero), so its bytes mean the same in every
//! process, and its size and alignment are asserted at compile time.

use crate::header::MessageHeader;
use iceoryx2::prelude::ZeroCopySend;

#[cfg(feature = "serde")]
use serde::{Deserialize, Serialize};

/// The robot's pose at the start of a control step (world frame), published
/// by the simulator.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[repr(C)]
#[type_name("colearn.RobotState.v1")]
pub struct RobotState {
    /// Robot, episode, step, time, sequence.
    pub header: MessageHeader,
    /// Position, metres.
    pub x: f64,
    /// Position, metres.
    pub y: f64,
    /// Heading, radians, anticlockwise from +x.
    pub theta: f64,
}

const _: () = assert!(size_of::<RobotState>() == 56);
const _: () = assert!(align_of::<RobotState>() == 8);

/// One executed gait and what it did (robot frame at the gait's start),
/// published by the simulator after each step.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[repr(C)]
#[type_name("colearn.Interaction.v2")]
pub struct Interaction {
    /// Robot, episode, step (the step this gait was executed in), time, sequence.
    pub header: MessageHeader,
    /// Forward displacement, metres.
    pub dx: f64,
    /// Leftward displacement, metres.
    pub dy: f64,
    /// Change of heading over the execution, radians.
    pub yaw_change: f64,
    /// The arc fitted to the path (Eq. 32-35): tangential speed v, m/s.
    /// (Version 1 carried only the path's turn, omega x duration.)
    pub arc_v: f64,
    /// The arc's angular velocity omega, rad/s, anticlockwise positive.
    pub arc_omega: f64,
    /// The arc's initial direction phi, radians.
    pub arc_phi: f64,
    /// Index of the gait executed, into the repertoire.
    pub gait: u32,
    /// 1 if the robot hit a wall during the execution, else 0 (see
    /// [`Interaction::collided`]).
    pub collided: u8,
    /// Zero; fills the layout to a multiple of 8 bytes.
    pub reserved: [u8; 3],
}

const _: () = assert!(size_of::<Interaction>() == 88);
const _: () = assert!(align_of::<Interaction>() == 8);

impl Interaction {
    /// Whether the robot collided; `None` if the flag is neither 0 nor 1.
    pub fn collided(&self) -> Option<bool> {
        match self.collided {
            0 => Some(false),
            1 => Some(true),
            _ => None,
        }
    }
}

/// The gait the simulator must execute next, published by the planner.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[repr(C)]
#[type_name("colearn.Command.v1")]
pub struct Command {
    /// Robot, episode, step (the step the gait is for), time, sequence.
    pub header: MessageHeader,
    /// Index of the gait, into the repertoire.
    pub gait: u32,
    /// Zero.
    pub reserved: u32,
}

const _: () = assert!(size_of::<Command>() == 40);
const _: () = assert!(align_of::<Command>() == 8);

/// What the learner predicts one gait does now (robot frame): one element of
/// the prediction table's slice, indexed by gait.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[repr(C)]
#[type_name("colearn.GaitPrediction.v1")]
pub struct GaitPrediction {
    /// Predicted forward displacement, metres.
    pub mean_dx: f64,
    /// Predicted leftward displacement, metres.
    pub mean_dy: f64,
    /// Predictive variance of dx, square metres.
    pub var_dx: f64,
    /// Predictive variance of dy, square metres.
    pub var_dy: f64,
    /// Predicted turn of the gait's path, radians.
    pub turn: f64,
}

const _: () = assert!(size_of::<GaitPrediction>() == 40);
const _: () = assert!(align_of::<GaitPrediction>() == 8);

/// The user header of a prediction table sample; the payload is a
/// `[GaitPrediction]` slice with one element per gait of the repertoire.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[repr(C)]
#[type_name("colearn.PredictionTableHeader.v3")]
pub struct PredictionTableHeader {
    /// Robot, episode, step (the step the predictions are for: they include
    /// every interaction before it), time, sequence.
    pub header: MessageHeader,
    /// Elements of the slice (the repertoire's size).
    pub gait_count: u32,
    /// Weights of the mixture of GPs behind the table (its clusters and the
    /// new situation); 0 for a learner that is no mixture (RTE, none).
    pub mixture_weight_count: u32,
    /// The version of the adaptation system behind the predictions (0: none;
    /// a mixture learner takes a newer one at an episode boundary).
    pub system_version: u64,
    /// What the entries' `var_dx` and `var_dy` are, a [`TableVariance`] as
    /// its `u32` (version 2 of this header had no such field, and its
    /// variances were whatever the learner left there: a planner that
    /// plans with them must know they are the model's).
    pub variance: u32,
    /// Zero; fills the layout to a multiple of 8 bytes.
    pub reserved: u32,
}

const _: () = assert!(size_of::<PredictionTableHeader>() == 56);
const _: () = assert!(align_of::<PredictionTableHeader>() == 8);

/// What a prediction table's variances are ([`PredictionTableHeader::variance`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum TableVariance {
    /// None: the learner has no predictive distribution (the repertoire's
    /// own displacements), the entries' variances are zero and mean nothing.
    Absent = 0,
    /// The model's predictive variance of each output's mean (the GP's
    /// latent variance; for a mixture of GPs the mixture's total variance,
    /// its components' variances plus their means' spread, Eq. 58), without
    /// the execution noise.
    Model = 1,
}

impl TableVariance {
    /// The kind a header's `variance` field names, if any.
    pub fn from_u32(value: u32) -> Option<Self> {
        match value {
            0 => Some(Self::Absent),
            1 => Some(Self::Model),
            _ => None,
        }
    }
}

/// The user header of a mixture-weights sample; the payload is an `[f64]`
/// slice: the weights of the mixture of GPs behind one prediction table
/// (Eq. 53), one per cluster of the adaptation system, then the new
/// situation's, summing to 1. A mixture learner publishes it beside every
/// table, with that table's header (robot, episode, step, sequence) and
/// system version, so a reader pairs the two; the table's
/// `mixture_weight_count` is the slice's length.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[repr(C)]
#[type_name("colearn.MixtureWeightsHeader.v1")]
pub struct MixtureWeightsHeader {
    /// The prediction table's header.
    pub header: MessageHeader,
    /// The table's adaptation-system version.
    pub system_version: u64,
}

const _: () = assert!(size_of::<MixtureWeightsHeader>() == 40);
const _: () = assert!(align_of::<MixtureWeightsHeader>() == 8);

/// The user header of an adaptation-system sample; the payload is a `[u8]`
/// slice holding the system's artifact bytes (`dynamics::artifact`: its own
/// header and checksum, so a receiver checks what it decodes). Published by
/// the archive after each clustering, kept for late joiners.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[repr(C)]
#[type_name("colearn.AdaptationSystemHeader.v1")]
pub struct AdaptationSystemHeader {
    /// Time and sequence (robot 0: the fleet's; episode and step 0).
    pub header: MessageHeader,
    /// The system's version.
    pub version: u64,
    /// Bytes in the slice.
    pub byte_len: u32,
    /// Clusters in the system.
    pub clusters: u32,
}

const _: () = assert!(size_of::<AdaptationSystemHeader>() == 48);
const _: () = assert!(align_of::<AdaptationSystemHeader>() == 8);

/// The role of a pipeline process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum ProcessRole {
    /// sim-proc: the robot.
    Simulator = 1,
    /// learner-proc: prediction tables.
    Learner = 2,
    /// planner-proc: commands.
    Planner = 3,
    /// archive-proc: the episode store.
    Archive = 4,
    /// colearn: the supervisor.
    Supervisor = 5,
}

impl ProcessRole {
    /// Every role.
    pub const ALL: [Self; 5] = [
        Self::Simulator,
        Self::Learner,
        Self::Planner,
        Self::Archive,
        Self::Supervisor,
    ];

    /// The role with this wire value, if any.
    pub fn from_wire(value: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|r| *r as u32 == value)
    }
}

/// Where a pipeline process is in its life.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum ProcessState {
    /// Setting up its ports.
    Starting = 1,
    /// Rebuilding its state for the current episode (after a restart or as a
    /// swap's successor); not yet publishing.
    CatchingUp = 2,
    /// Serving.
    Running = 3,
    /// Asked to stop; finishing the current step.
    Stopping = 4,
    /// Failed; about to exit.
    Failed = 5,
}

impl ProcessState {
    /// Every state.
    pub const ALL: [Self; 5] = [
        Self::Starting,
        Self::CatchingUp,
        Self::Running,
        Self::Stopping,
        Self::Failed,
    ];

    /// The state with this wire value, if any.
    pub fn from_wire(value: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|s| *s as u32 == value)
    }
}

/// A process's heartbeat, published to the supervisor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[repr(C)]
#[type_name("colearn.Health.v1")]
pub struct Health {
    /// Robot, episode, step (current when sent), time, sequence.
    pub header: MessageHeader,
    /// The OS process id.
    pub pid: u32,
    /// A [`ProcessRole`] as `u32` (see [`Health::role`]).
    pub role: u32,
    /// A [`ProcessState`] as `u32` (see [`Health::state`]).
    pub state: u32,
    /// The last step the process finished its work for.
    pub last_step: u32,
}

const _: () = assert!(size_of::<Health>() == 48);
const _: () = assert!(align_of::<Health>() == 8);

impl Health {
    /// A heartbeat for `role` in `state`.
    pub fn new(
        header: MessageHeader,
        pid: u32,
        role: ProcessRole,
        state: ProcessState,
        last_step: u32,
    ) -> Self {
        Self {
            header,
            pid,
            role: role as u32,
            state: state as u32,
            last_step,
        }
    }

    /// The sender's role; `None` if the wire value is unknown.
    pub fn role(&self) -> Option<ProcessRole> {
        ProcessRole::from_wire(self.role)
    }

    /// The sender's state; `None` if the wire value is unknown.
    pub fn state(&self) -> Option<ProcessState> {
        ProcessState::from_wire(self.state)
    }
}
