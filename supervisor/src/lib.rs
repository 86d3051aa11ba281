//! colearn's supervisor: spawns one robot's processes (simulator, learner,
//! planner and, unless shared, the archive), watches them, restarts one that
//! dies and swaps one on request ([`live`]), and measures the latency of the
//! control loop they form ([`latency`]).
//!
//! It knows the processes by their command lines and their iceoryx2
//! services, not by their logic; it must not know the experiments, the
//! fleet or the paper, which are built on it.

pub mod latency;
pub mod live;
