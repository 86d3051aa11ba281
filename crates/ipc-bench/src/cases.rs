//! What is measured: message kinds, transports, wake-ups, and the messages
//! each case sends.

use iceoryx2::prelude::ZeroCopySend;
use ipc_types::{
    Command, Expected, GaitPrediction, Health, Interaction, MessageHeader, ProcessRole,
    ProcessState, RobotState, Topic, ValidationError,
};
use serde::{Deserialize, Serialize, de::DeserializeOwned};
use std::fmt;
use std::time::Duration;

/// The robot every benchmark message is about.
pub const BENCH_ROBOT: u32 = 1;
/// The episode every benchmark message belongs to.
pub const BENCH_EPISODE: u64 = 1;
/// The repertoire size fixed-size messages are checked against (the paper's).
pub const BENCH_GAITS: u32 = 753;

/// A message type of the live pipeline, as one benchmark row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum MessageKind {
    /// [`RobotState`].
    RobotState,
    /// [`Interaction`].
    Interaction,
    /// [`Command`].
    Command,
    /// [`Health`].
    Health,
    /// A prediction table of this many gaits.
    PredictionTable {
        /// Entries of the slice.
        gaits: u32,
    },
}

impl MessageKind {
    /// The pipeline topic the kind travels on.
    pub fn topic(self) -> Topic {
        match self {
            Self::RobotState => Topic::RobotState,
            Self::Interaction => Topic::Interaction,
            Self::Command => Topic::Command,
            Self::Health => Topic::Health,
            Self::PredictionTable { .. } => Topic::PredictionTable,
        }
    }

    /// Bytes of the message as laid out in memory (its header and payload;
    /// a table's header and entries), without iceoryx2's own sample header:
    /// what sizes a benchmark subscriber's queue.
    pub fn shared_memory_bytes(self) -> usize {
        match self {
            Self::RobotState => size_of::<RobotState>(),
            Self::Interaction => size_of::<Interaction>(),
            Self::Command => size_of::<Command>(),
            Self::Health => size_of::<Health>(),
            Self::PredictionTable { gaits } => {
                size_of::<ipc_types::PredictionTableHeader>()
                    + gaits as usize * size_of::<GaitPrediction>()
            }
        }
    }

    /// The repertoire size receivers check the message against.
    pub fn gait_count(self) -> u32 {
        match self {
            Self::PredictionTable { gaits } => gaits,
            _ => BENCH_GAITS,
        }
    }
}

impl fmt::Display for MessageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::RobotState => write!(f, "RobotState"),
            Self::Interaction => write!(f, "Interaction"),
            Self::Command => write!(f, "Command"),
            Self::Health => write!(f, "Health"),
            Self::PredictionTable { gaits } => write!(f, "PredictionTable[{gaits}]"),
        }
    }
}

/// How a message travels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Transport {
    /// iceoryx2 publish-subscribe, written in place into a loaned sample.
    Iceoryx2,
    /// The baseline: postcard-encoded, length-prefixed, over a Unix-domain
    /// stream socket.
    UnixSocketPostcard,
}

impl fmt::Display for Transport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Iceoryx2 => write!(f, "iceoryx2"),
            Self::UnixSocketPostcard => write!(f, "baseline"),
        }
    }
}

/// How the receiver learns a message arrived.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Wake {
    /// It spins: iceoryx2 `receive()`, or a non-blocking socket read, in a loop.
    Polling,
    /// It sleeps until woken: an iceoryx2 event the sender notifies after
    /// each send, or a blocking socket read.
    Event,
}

impl fmt::Display for Wake {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Polling => write!(f, "polling"),
            Self::Event => write!(f, "event"),
        }
    }
}

/// One measured case, as the sender tells the receiver.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CaseSpec {
    /// What is sent.
    pub kind: MessageKind,
    /// Over what.
    pub transport: Transport,
    /// How the receiver waits.
    pub wake: Wake,
    /// Messages sent (warm-up included).
    pub messages: u64,
    /// Service-name namespace of this case (unique per run and case).
    pub namespace: String,
    /// The baseline's socket path for this case.
    pub socket_path: String,
}

impl CaseSpec {
    /// What receivers check each message against.
    pub fn expected(&self) -> Expected {
        Expected {
            robot_id: BENCH_ROBOT,
            episode: BENCH_EPISODE,
            min_step: 0,
            gait_count: self.kind.gait_count(),
        }
    }

    /// Time between sends: long enough that the slowest transport's receiver
    /// keeps up, so queues stay empty and latency is the hop's alone.
    pub fn pace(&self, fixed_size_pace: Duration) -> Duration {
        match self.kind {
            MessageKind::PredictionTable { gaits } => {
                fixed_size_pace.max(Duration::from_nanos(u64::from(gaits) * 100))
            }
            _ => fixed_size_pace,
        }
    }
}

/// What the sender of one case sent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sent {
    /// Messages, warm-up included.
    pub messages: u64,
    /// Bytes the transport moved for them: over iceoryx2, each sample's
    /// iceoryx2 header, user header and payload, written once into shared
    /// memory (the receiver reads them in place); over the baseline, each
    /// length-prefixed postcard frame written to the socket (which the
    /// kernel copies, and the receiver reads and decodes).
    pub bytes: u64,
}

impl Sent {
    /// Counts one message of `bytes`.
    pub fn add(&mut self, bytes: usize) {
        self.messages += 1;
        self.bytes += bytes as u64;
    }

    /// Bytes per message, rounded (0 if none was sent).
    pub fn bytes_per_message(&self) -> u64 {
        (self.bytes + self.messages / 2)
            .checked_div(self.messages)
            .unwrap_or(0)
    }
}

/// The header of the `sequence`-th message of a case.
pub fn bench_header(sequence: u64) -> MessageHeader {
    MessageHeader::new(BENCH_ROBOT, BENCH_EPISODE, sequence as u32, sequence)
}

/// A fixed-size message the benchmark sends, with plausible contents.
pub trait FixedMessage:
    ZeroCopySend + Copy + fmt::Debug + Default + Serialize + DeserializeOwned + 'static
{
    /// A valid message with `header`.
    fn sample(header: MessageHeader) -> Self;
    /// Its header.
    fn header(&self) -> &MessageHeader;
    /// Its header, to stamp.
    fn header_mut(&mut self) -> &mut MessageHeader;
    /// The receiver's checks.
    fn check(&self, expected: &Expected) -> Result<(), ValidationError>;
}

macro_rules! header_access {
    () => {
        fn header(&self) -> &MessageHeader {
            &self.header
        }
        fn header_mut(&mut self) -> &mut MessageHeader {
            &mut self.header
        }
        fn check(&self, expected: &Expected) -> Result<(), ValidationError> {
            self.validate(expected)
        }
    };
}

impl FixedMessage for RobotState {
    fn sample(header: MessageHeader) -> Self {
        let t = header.sequence as f64 * 1e-3;
        Self {
            header,
            x: t.cos(),
            y: t.sin(),
            theta: t,
        }
    }
    header_access!();
}

impl FixedMessage for Interaction {
    fn sample(header: MessageHeader) -> Self {
        Self {
            gait: (header.sequence % u64::from(BENCH_GAITS)) as u32,
            dx: 0.21,
            dy: -0.03,
            yaw_change: 0.12,
            arc_v: 0.3,
            arc_omega: 0.025,
            arc_phi: 0.1,
            collided: (header.sequence % 2) as u8,
            reserved: [0; 3],
            header,
        }
    }
    header_access!();
}

impl FixedMessage for Command {
    fn sample(header: MessageHeader) -> Self {
        Self {
            gait: (header.sequence % u64::from(BENCH_GAITS)) as u32,
            reserved: 0,
            header,
        }
    }
    header_access!();
}

impl FixedMessage for Health {
    fn sample(header: MessageHeader) -> Self {
        let step = header.step;
        Health::new(
            header,
            std::process::id(),
            ProcessRole::Learner,
            ProcessState::Running,
            step,
        )
    }
    header_access!();
}

/// The prediction of `gait` in the `sequence`-th table: valid, and different
/// every time so nothing can be cached.
pub fn gait_prediction(gait: usize, sequence: u64) -> GaitPrediction {
    let g = gait as f64;
    let s = sequence as f64;
    GaitPrediction {
        mean_dx: 1e-4 * g + 1e-6 * s,
        mean_dy: -1e-4 * g,
        var_dx: 1e-3,
        var_dy: 2e-3,
        turn: 1e-5 * (g - s),
    }
}
