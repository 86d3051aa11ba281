//! The robot's world in a live run, and the simulator process.
//!
//! The robot itself (the Ant, its controller, environments, execution) is the
//! `robot` crate; this crate is what surrounds it in the pipeline: [`world`]
//! places each execution in the maze and keeps the episode's record (the
//! in-process experiment runs the same code), [`node`] is the simulator
//! process as plain state fed plain messages, [`serve`] the thin pump between
//! it and iceoryx2, [`journal`] what lets a restarted simulator resume the
//! run at the step it was in, and [`uploads`] with the [`spool`] crate's
//! spool hand each finished episode to the archive without ever losing one.
//! It must not know GPs, clustering
//! or planning: it only executes the gaits it is commanded.

pub mod cli;
mod environment_args;
pub mod intake;
pub mod journal;
pub mod node;
pub mod serve;
/// The robot's spool (its own crate, which the uplink shares).
pub mod spool {
    pub use ::spool::Spool;
}
pub mod uploads;
pub mod world;
