//! The uplink (issue 28; `docs/architecture.md`, "Across hosts"): on a
//! robot's host whose archive is on another host, the process that offers
//! the robot's simulator and learner the archive's iceoryx2 services
//! (episode upload, adaptation systems) and carries them over zenoh, so
//! that neither knows where its archive is.
//!
//! - [`outbox`]: what the uplink owes the archive and when to send it again,
//!   as plain state (the exactly-once rule on this side).
//! - [`link`]: the zenoh client on its own thread: forwarding, the
//!   archive's liveliness, the systems.
//! - [`serve`]: the pump between the robot's iceoryx2 services, the spool
//!   and the link.
//! - [`cli`]: its command line, typed.
//!
//! It knows the link's keys and messages, the spool and the iceoryx2
//! services; it must not know the archive's store, clustering, or what the
//! robot does with a system.

pub mod cli;
pub mod link;
pub mod outbox;
pub mod serve;

pub use cli::UplinkArgs;
pub use serve::{UplinkConfig, UplinkSummary, serve};
