//! The `colearn` supervisor: the user's entry point. It runs the experiments
//! of the paper, and spawns, watches, restarts and swaps the processes of the
//! live pipeline ([`live`]).
//!
//! For the in-process maze experiment (`colearn maze`) it links the process
//! crates' libraries directly: each process crate is a library with a thin
//! `main`, so the same logic runs here without IPC. It must not reimplement
//! any of that logic: planning is `planner-proc`'s, learning `learner-proc`'s,
//! physics `sim-proc`'s.

pub mod adaptation;
pub mod adaptation_cli;
pub mod adaptation_figures;
pub mod artifacts;
pub mod demo;
pub mod episode;
pub mod experiment;
pub mod figures;
pub mod fleet;
pub mod fleet_report;
pub mod latency;
pub mod live;
pub mod paper;
pub mod paper_index;
pub mod report;
pub mod stages;
pub mod table2;
