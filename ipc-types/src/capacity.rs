//! Capacities of the live pipeline's services: how many ports, how deep the
//! queues, how large the prediction table is expected to be.

/// Publishers one service admits: per publishing role, the serving process,
/// a swap's successor running beside it, and a restarted one before its dead
/// predecessor is cleaned up; the health service has two such roles (learner
/// and planner).
pub const MAX_PUBLISHERS: usize = 6;

/// Subscribers one service admits: the consuming process, a swap's successor,
/// the supervisor's monitor, and spares.
pub const MAX_SUBSCRIBERS: usize = 6;

/// Samples a subscriber's queue holds before the oldest is overwritten (safe
/// overflow): one control step produces one message per service, so a few
/// steps of slack.
pub const SUBSCRIBER_BUFFER_SIZE: usize = 8;

/// Samples a subscriber may hold at once.
pub const SUBSCRIBER_MAX_BORROWED_SAMPLES: usize = 2;

/// Samples a publisher may loan at once.
pub const PUBLISHER_MAX_LOANED_SAMPLES: usize = 2;

/// Samples a late joiner (a restarted or swapped-in process) receives on
/// connecting: the latest, so it knows where the robot is.
pub const HISTORY_SIZE: usize = 1;

/// Gaits the prediction table's publisher sizes its samples for when it does
/// not know the repertoire yet: MAP-Elites' 32 x 32 grid holds at most 1024.
/// A publisher that knows the repertoire passes its size instead, and a
/// larger table still fits (the publisher's memory grows by powers of two).
pub const PREDICTION_TABLE_DEFAULT_GAITS: usize = 1024;

/// Event ids a wake-up service distinguishes (one per topic is enough).
pub const WAKE_EVENT_ID_MAX: usize = 16;

/// Subscribers the adaptation-system service admits: every learner of a
/// fleet (and a supervisor or two), unlike a robot's own services.
pub const ADAPTATION_SYSTEM_MAX_SUBSCRIBERS: usize = 64;
/// Bytes an adaptation-system sample starts with; larger systems grow the
/// publisher's memory (power-of-two reallocation).
pub const ADAPTATION_SYSTEM_INITIAL_BYTES: usize = 64 * 1024;
/// Weights a mixture-weights sample starts with (clusters plus the new
/// situation); more clusters grow the publisher's memory (power-of-two
/// reallocation).
pub const MIXTURE_WEIGHTS_INITIAL: usize = 16;
