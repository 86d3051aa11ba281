//! How long one hop of colearn's live pipeline takes, per message type, over
//! iceoryx2 and over a copying baseline measured in the same run.
//!
//! [`run`] sends every message type of `ipc-types` (and prediction tables of
//! 753 and 10,000 gaits) from this process to a receiver (by default a second
//! process: this executable re-run in receiver mode), over
//!
//! - iceoryx2 publish-subscribe, each message written in place into a loaned
//!   sample (a table through the slice API, so nothing is copied), and
//! - a Unix-domain stream socket carrying postcard-encoded, length-prefixed
//!   messages (the baseline),
//!
//! with the receiver either polling (spinning on `receive()` / a non-blocking
//! read) or woken (an iceoryx2 event the sender notifies after each send / a
//! blocking read). A message is stamped (CLOCK_MONOTONIC) when it is complete
//! and handed to the transport; the receiver records `now - stamp` when it
//! holds the message, into an hdrhistogram: over iceoryx2 once it has copied
//! the message out of shared memory (a table: every entry's fields, into
//! buffers it reuses, as the planner does), over the baseline once it has
//! decoded it. Each transport's `bytes` column is what it moved per message:
//! over iceoryx2 the shared-memory sample (iceoryx2's header, the user
//! header, the payload), written once; over the baseline the length-prefixed
//! postcard frame written to the socket. Sends are paced so queues stay empty; the first messages of
//! each case are a warm-up and not recorded.
//!
//! **Scheduling.** On a small machine busy with other work, the tails are the
//! scheduler's, not the transport's: a receiver preempted for a time slice
//! (~4 ms) delays every message sent meanwhile. [`BenchConfig::standard`]
//! therefore pins the sender and the receiver to different CPUs and asks for
//! nice -20; [`BenchConfig::realtime`] adds SCHED_FIFO. All best effort; the
//! report's `scheduling:` line says what was granted.
//!
//! The entry point is one call: `ipc_bench::run(&BenchConfig::standard())`,
//! whose [`BenchReport`] prints (Display) as a table ending with one line per
//! message type: `TYPE: iceoryx2 p99 N us, baseline p99 M us` (polling).
//!
//! **Receiver process.** With [`ReceiverKind::Process`], `run` re-executes
//! the current executable with the same arguments and the environment
//! variable [`RECEIVER_ENV`] set; in that child, `run` serves as the receiver
//! and exits the process instead of returning. So call `run` from a binary's
//! main path, before anything that must not happen twice; in a libtest
//! harness (which would re-run every test in the child) use
//! [`ReceiverKind::Thread`].
//!
//! This crate measures transports; it knows the message types and names of
//! `ipc-types` and nothing of the robot, learning or planning.

mod cases;
mod control;
mod iox;
mod pacing;
mod report;
mod scheduling;
mod session;
mod uds;

pub use cases::{MessageKind, Transport, Wake};
pub use report::{BenchReport, CaseResult, ReceiverKind};
pub use session::RECEIVER_ENV;

use std::time::Duration;

/// What [`run`] measures and for how long.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchConfig {
    /// Latencies recorded per case of a fixed-size message.
    pub samples: usize,
    /// Latencies recorded per prediction-table case.
    pub table_samples: usize,
    /// Messages sent first in each case and not recorded (connection set-up,
    /// page faults, cold caches).
    pub warmup: usize,
    /// Time between sends of fixed-size messages; tables are sent at least
    /// 100 ns per gait apart, so the baseline's receiver keeps up.
    pub pace: Duration,
    /// Gaits of the prediction tables measured.
    pub table_gaits: Vec<u32>,
    /// Where the receiver runs.
    pub receiver: ReceiverKind,
    /// Pin the sender and the receiver to different CPUs (best effort).
    pub pin_cpus: bool,
    /// Raise the sender's and the receiver's priority to nice -20 (best
    /// effort: needs CAP_SYS_NICE). On a machine busy with other work this
    /// keeps the scheduler's time slices of other processes out of the
    /// figures; the report says whether it took effect.
    pub raise_priority: bool,
    /// Run the sender and the receiver under SCHED_FIFO (best effort: needs
    /// CAP_SYS_NICE). Off by default: a polling receiver then holds its CPU
    /// (up to the kernel's real-time throttle) for the whole case.
    pub realtime: bool,
}

impl BenchConfig {
    /// A few thousand samples per case; about eight seconds on two cores.
    pub fn standard() -> Self {
        Self {
            samples: 3000,
            table_samples: 600,
            warmup: 200,
            pace: Duration::from_micros(50),
            table_gaits: vec![753, 10_000],
            receiver: ReceiverKind::Process,
            pin_cpus: true,
            raise_priority: true,
            realtime: false,
        }
    }

    /// Every case, with few samples: for tests and smoke runs.
    pub fn quick() -> Self {
        Self {
            samples: 200,
            table_samples: 50,
            warmup: 20,
            pin_cpus: false,
            raise_priority: false,
            ..Self::standard()
        }
    }

    /// The message kinds measured, in order.
    pub fn kinds(&self) -> Vec<MessageKind> {
        let mut kinds = vec![
            MessageKind::RobotState,
            MessageKind::Interaction,
            MessageKind::Command,
            MessageKind::Health,
        ];
        kinds.extend(
            self.table_gaits
                .iter()
                .map(|&gaits| MessageKind::PredictionTable { gaits }),
        );
        kinds
    }
}

/// Runs every case and returns the report. In the receiver child (see the
/// crate docs) it serves as the receiver and exits the process.
pub fn run(config: &BenchConfig) -> anyhow::Result<BenchReport> {
    session::run(config)
}
