//! The messages of colearn's live pipeline, as they lie in iceoryx2 shared
//! memory.
//!
//! The simulator, learner, planner, archive and supervisor processes never
//! link each other's code; this crate is the one thing they share. It holds
//! nothing but:
//!
//! - the message types ([`RobotState`], [`Interaction`], [`Command`], the
//!   prediction table as a [`PredictionTableHeader`] user header over a
//!   `[GaitPrediction]` slice, [`Health`]), each `#[repr(C)]`, deriving
//!   iceoryx2's `ZeroCopySend` under a stable `#[type_name]`, with its size
//!   and alignment checked at compile time;
//! - the request-response pairs: episode upload ([`EpisodeUploadHeader`] over
//!   a postcard `[u8]` slice, answered by an [`UploadReceipt`]) and process
//!   swap ([`SwapRequest`], [`SwapReply`]);
//! - the [`MessageHeader`] every message carries (CLOCK_MONOTONIC timestamp,
//!   sequence number, robot, episode, step) and the clock that stamps it
//!   ([`monotonic_now_ns`]);
//! - the checks a receiver runs on every message ([`validate`]): NaN, unknown
//!   gait, another robot's message, a stale step, each a typed
//!   [`ValidationError`], never a panic;
//! - the service names ([`ServiceNames`]) and the capacities ([`capacity`]).
//!
//! It must not know how a robot walks, learns or plans, nor how a process is
//! wired: no logic beyond "is this message well formed and meant for me".
//!
//! Floating-point fields are `f64`, as in the in-process code, so a run over
//! IPC sees bit-identical numbers to an in-process run with the same seed.
//! Enumerations and flags travel as integers and are decoded with checks, so a
//! corrupt value in shared memory is an error, not undefined behaviour.

pub mod capacity;
mod header;
mod messages;
mod names;
mod requests;
pub mod validate;

pub use header::{MessageHeader, monotonic_now_ns};
pub use messages::{
    AdaptationSystemHeader, Command, GaitPrediction, Health, Interaction, MixtureWeightsHeader,
    PredictionTableHeader, ProcessRole, ProcessState, RobotState, TableVariance,
};
pub use names::{DEFAULT_NAMESPACE, ServiceNames, Topic};
pub use requests::{
    EpisodeUploadHeader, SwapOutcome, SwapReply, SwapRequest, UploadOutcome, UploadReceipt,
    join_episode_id, split_episode_id,
};
pub use validate::{Expected, ValidationError, WEIGHT_SUM_TOLERANCE};
