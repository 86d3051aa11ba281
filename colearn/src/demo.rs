//! `colearn demo`: the story of the system in a few minutes. A small fleet
//! of damaged robots runs the maze through the live multi-process pipeline,
//! once sharing an archive that already holds other robots' episodes
//! (Table I's) and re-clusters while they upload, once each robot alone;
//! the demo prints how many fewer steps sharing took.
//!
//! The artifacts (the quick repertoire, the quick offline chain, Table I's
//! archive) are the stages `colearn paper` starts with
//! ([`crate::paper::artifact_stages`]): built once, then skipped while
//! current. This module owns only the demo's choices; the fleet is
//! [`fleet`]'s.

use std::path::PathBuf;

use anyhow::Result;
use learner_proc::Model;

use crate::paper::{PaperPaths, PaperPreset};
use fleet::{FleetArgs, Share};
use progress::{Stages, human};

/// The options of `colearn demo`.
#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// Where the artifacts, the fleet's records, logs and figures go.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Robots in the fleet.
    #[arg(long, default_value_t = 3)]
    pub robots: usize,
    /// Maze episodes per robot.
    #[arg(long, default_value_t = 3)]
    pub episodes: usize,
    /// The robots' environments, Table I's by name, given to robots in
    /// turn: by default the three damaged ones, each met before by a robot
    /// whose episodes the archive holds.
    #[arg(long, value_delimiter = ',', default_value = "env2,env3,env4")]
    pub envs: Vec<String>,
    /// Seed of the artifacts and of the runs.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Runs `colearn demo`.
pub fn run(args: &DemoArgs) -> Result<()> {
    let started = std::time::Instant::now();
    let threads = parallel::default_threads();
    let paths = PaperPaths::in_dir(&args.out, None);
    let mut stages = Stages::new(&args.out, "demo", crate::paper::ARTIFACT_STAGES + 1)?;
    crate::paper::artifact_stages(
        &mut stages,
        &paths,
        PaperPreset::Quick,
        false,
        &dynamics::Scenario::table1(),
        args.seed,
        threads,
    )?;
    let fleet_out = args.out.join("fleet");
    let tag = stages.begin("fleet");
    progress::line(&format!(
        "{tag}: {} robots x {} episodes through the live pipeline (each robot its own simulator, learner and planner processes over iceoryx2), dpmm-xy learners; first sharing one archive seeded with Table I's {} episodes of other robots, then each robot alone...",
        args.robots,
        args.episodes,
        dynamics::table1::TABLE_I
            .iter()
            .map(|e| e.episodes)
            .sum::<usize>()
    ));
    let fleet_started = std::time::Instant::now();
    let outcome = fleet::run(&FleetArgs {
        offline: paths.offline.clone(),
        robots: args.robots,
        episodes: args.episodes,
        envs: args.envs.clone(),
        share: Share::Both,
        transport: fleet::Transport::Shm,
        insecure: false,
        hosts: fleet::HostsChoice::Loopback,
        link_faults: Vec::new(),
        link_down: fleet::LINK_DOWN,
        archive: Some(paths.archive.clone()),
        model: Model::DpmmXy,
        recluster_every: dpmm::gibbs::LARGE_THRESHOLD as u64,
        max_steps: experiments::episode::DEFAULT_MAX_STEPS,
        clustering_nice: archive_proc::recluster::CLUSTERING_NICE,
        split_merge: 0,
        kill_archive_after: Vec::new(),
        archive_down: 0.0,
        kill_robot_process: Vec::new(),
        final_clustering_wait: fleet::FINAL_CLUSTERING_WAIT,
        scenario: None,
        seeds: vec![args.seed],
        out: fleet_out.clone(),
        record: None,
    })?;
    progress::line(&format!(
        "{tag}: done in {}",
        human(fleet_started.elapsed().as_secs_f64())
    ));
    let budget = experiments::episode::DEFAULT_MAX_STEPS;
    println!(
        "The gain of sharing: steps to the exit in each robot's first episode (mean over the robots of an environment)\n"
    );
    print!(
        "{}",
        fleet::report::gain_table(&fleet::report::gain(&outcome.runs, budget))
    );
    println!();
    print!(
        "{}",
        fleet::report::thirds_text(&fleet::report::thirds(&outcome.runs, budget))
    );
    println!(
        "\nrepertoire, offline artifacts, Table I's archive: {} (figures/ holds Fig. 7-11)\nfleet: {} (fleet.md: per episode steps, collisions, adaptation-system versions, control-loop latencies; fleet.png; each robot's records and process logs under share-on/ and share-off/)\ndemo: {}",
        args.out.display(),
        fleet_out.display(),
        human(started.elapsed().as_secs_f64())
    );
    Ok(())
}
