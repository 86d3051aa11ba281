//! colearn's in-process experiments: the maze (`colearn maze`, [`experiment`];
//! with `colearn run` through the live pipeline, [`maze_cli`]),
//! how fast each learner adapts (`colearn experiment dynamics`,
//! [`adaptation`]) and Table II (`colearn experiment table2`, [`table2`];
//! its planners compared, [`planners`]),
//! with their reports and figures.
//!
//! They link the process crates' libraries directly: each process crate is a
//! library with a thin `main`, so the same logic runs here without IPC. They
//! must not reimplement any of it: planning is `planner-proc`'s, learning
//! `learner-proc`'s, the robot's world `sim-proc`'s. Table II's `--live`
//! runs through the supervisor; nothing here knows the fleet or the paper.

pub mod adaptation;
pub mod adaptation_cli;
pub mod adaptation_figures;
pub mod episode;
pub mod experiment;
pub mod figures;
pub mod generalization;
pub mod labelled_archive;
pub mod maze_cli;
pub mod planners;
pub mod report;
pub mod table2;
