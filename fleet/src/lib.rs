//! `colearn fleet`: robots that learn together. Each robot is its own
//! simulator, learner and planner processes (a [`supervisor::live::run`] whose archive
//! is shared), all in one namespace with one `archive-proc serve` that
//! stores every upload at once and re-clusters off the upload path
//! (`archive_proc::recluster`'s rule), publishing each new adaptation
//! system; every learner takes the newest where its next episode starts.
//!
//! `--transport zenoh` runs the sharing robots as if each were on a host
//! of its own: its own iceoryx2 namespace and `uplink-proc`, the archive
//! reached over zenoh on loopback with mutual TLS (certificates made for
//! the run), so only the robot <-> archive traffic crosses the "network".
//! `--hosts netns` makes that network real: each robot's processes in a
//! network namespace of their own, a veth link to the archive, and
//! `--link-faults` cutting those links during the run.
//!
//! `--share off` runs the same robots, seeds and starts with an archive
//! each (its own namespace, its own re-clustering): a mixture over its own
//! past episodes only, RTE until it has one. Comparing the two is the gain
//! of sharing. This crate owns the fleet's layout and its report; running
//! one robot is [`supervisor::live`]'s, clustering the archive's.
//!
//! It knows the supervisor (one robot's processes), the archive's files and
//! the offline inputs; it must not know the in-process experiments.

mod args;
mod hosts;
mod net;
pub mod report;
mod run;
mod runs;
mod watch;

pub use args::{
    FINAL_CLUSTERING_WAIT, FIRST_ROBOT, FleetArgs, HostsChoice, LINK_DOWN, Share, Transport,
};
pub use run::run;
pub use runs::{ArchiveEnd, FleetOutcome, RobotRun, WayRun};
