//! `--record FILE.rrd` of `colearn run`, `maze` and `fleet`: the run's
//! records turned into the plain views of the `recording` crate, written as
//! a Rerun recording.
//!
//! The recording is made from what the run keeps, once it has ended: the
//! simulator's step records (poses, executed paths, predictions,
//! collisions), the learner's weights log (`learner_proc::weights_log`) and,
//! for a fleet, the archive's saved systems (their versions, and when their
//! files were written). The writer needs the Rerun SDK, a large build: it is
//! in this binary only with `--features record`; without it `--record` is
//! refused before the run starts.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Result;
use experiments::report::ModelResults;
use learner_proc::weights_log::StepWeights;
use maze::{Maze, Point};
use recording::{MazeView, Recorder, Sink, StepView, SystemView, Xy};
use sim_proc::world::EpisodeRecord;

/// Refuses `--record` in a binary built without the writer, before any
/// work is done.
pub fn check_available(record: Option<&Path>) -> Result<()> {
    if record.is_some() && !cfg!(feature = "record") {
        anyhow::bail!(
            "--record needs colearn built with Rerun: cargo build --release --features record \
             (the Rerun SDK is a large build, so it is left out by default)"
        );
    }
    Ok(())
}

/// The maze as the recording draws it.
pub fn maze_view(maze: &Maze) -> MazeView {
    let xy = |p: Point| [p.x, p.y];
    let exit = maze.exit();
    MazeView {
        walls: maze.walls().iter().map(|w| [xy(w.a), xy(w.b)]).collect(),
        exit: [xy(exit.a), xy(exit.b)],
        suggested_path: maze.path().points().iter().map(|&p| xy(p)).collect(),
    }
}

/// One robot's run, as the recording reads it.
pub struct RobotTrack<'a> {
    /// Its id in the recording.
    pub robot: u32,
    /// Its episodes in order.
    pub episodes: &'a [EpisodeRecord],
    /// Its mixture's weights by step (may be empty).
    pub weights: &'a [StepWeights],
    /// Per episode, the system version behind it, where the weights do not
    /// say (a fleet's robots).
    pub versions: &'a [Option<u64>],
}

/// Logs `track`'s episodes step by step.
pub fn log_track<S: Sink>(
    recorder: &mut Recorder<S>,
    track: &RobotTrack<'_>,
) -> Result<(), S::Error> {
    let weights: BTreeMap<(u64, u32), &StepWeights> = track
        .weights
        .iter()
        .map(|w| ((w.episode, w.step), w))
        .collect();
    let mut run_step = 0u64;
    for (episode, record) in track.episodes.iter().enumerate() {
        let episode = episode as u64;
        let start = record.start;
        recorder.episode_start(
            track.robot,
            episode,
            run_step,
            [start.x, start.y, start.theta],
        )?;
        let mut from = start;
        for (k, s) in record.steps.iter().enumerate() {
            let executed: Vec<Xy> = s.path.iter().map(|p| [p.x, p.y]).collect();
            let predicted: Vec<Xy> = if s.predicted.iter().all(|v| v.is_finite()) {
                let turn = if s.predicted_turn.is_finite() {
                    s.predicted_turn
                } else {
                    0.0
                };
                planner_proc::arc::arc_polyline(Point::new(s.predicted[0], s.predicted[1]), turn)
                    .iter()
                    .map(|&p| {
                        let w = from.to_world(p);
                        [w.x, w.y]
                    })
                    .collect()
            } else {
                Vec::new()
            };
            let step_weights = weights.get(&(episode, k as u32));
            recorder.step(&StepView {
                robot: track.robot,
                episode,
                step: k as u32,
                run_step,
                gait: s.gait,
                pose: [s.pose.x, s.pose.y, s.pose.theta],
                executed: &executed,
                predicted: &predicted,
                collided: s.collided,
                weights: step_weights.map(|w| &w.weights[..]),
                system_version: step_weights
                    .map(|w| w.system_version)
                    .or_else(|| track.versions.get(episode as usize).copied().flatten()),
            })?;
            run_step += 1;
            from = s.pose;
        }
    }
    Ok(())
}

/// The systems an archive saved in `dir`, in version order, each with the
/// time its file was written (seconds after `started`).
pub fn saved_systems(dir: &Path, started: std::time::SystemTime) -> Vec<SystemView> {
    let mut systems = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return systems;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.extension().is_none_or(|e| e != "sys") {
            continue;
        }
        let written = entry
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.duration_since(started).ok())
            .map_or(0.0, |d| d.as_secs_f64());
        match dynamics::artifact::load::<dynamics::AdaptationSystem>(&path) {
            Ok(s) => systems.push(SystemView {
                at_seconds: written,
                version: s.version,
                clusters: s.clusters.len(),
                episodes: s.assignment.len(),
            }),
            Err(e) => tracing::warn!("recording: skipping {}: {e}", path.display()),
        }
    }
    systems.sort_by_key(|s| s.version);
    systems
}

/// Logs a `colearn run` or `maze`: each model's episodes as robot 1, 2, ...
/// (one robot for `run`), under `maze`.
pub fn log_results<S: Sink>(
    recorder: &mut Recorder<S>,
    maze: &Maze,
    results: &[ModelResults],
) -> Result<(), S::Error> {
    recorder.maze(&maze_view(maze))?;
    for (i, r) in results.iter().enumerate() {
        recorder.note(&format!("robot {} runs model {}", i + 1, r.model))?;
        log_track(
            recorder,
            &RobotTrack {
                robot: i as u32 + 1,
                episodes: &r.episodes,
                weights: &r.weights,
                versions: &[],
            },
        )?;
    }
    Ok(())
}

/// Logs a fleet: each way (sharing on, off) under a scope of its own, its
/// robots, and its archives' systems over the fleet's time.
pub fn log_fleet<S: Sink>(
    recorder: &mut Recorder<S>,
    maze: &Maze,
    outcome: &fleet::FleetOutcome,
    started: std::time::SystemTime,
) -> Result<()>
where
    S::Error: Into<anyhow::Error>,
{
    recorder.maze(&maze_view(maze)).map_err(Into::into)?;
    for way in &outcome.runs {
        recorder.scope(Some(if way.share {
            "sharing_on"
        } else {
            "sharing_off"
        }));
        for robot in &way.robots {
            let weights = learner_proc::weights_log::read_weights(
                &robot.dir.join(supervisor::live::WEIGHTS_LOG),
            )?;
            log_track(
                recorder,
                &RobotTrack {
                    robot: robot.robot,
                    episodes: &robot.episodes,
                    weights: &weights,
                    versions: &robot.versions,
                },
            )
            .map_err(Into::into)?;
        }
        // Without sharing every robot has an archive: only the shared one
        // is the fleet's.
        if way.share {
            for archive in &way.archives {
                let dir = archive_proc::recluster::default_systems_dir(&archive.db);
                for system in saved_systems(&dir, started) {
                    recorder.system(&system).map_err(Into::into)?;
                }
            }
        }
    }
    recorder.scope(None);
    Ok(())
}

/// What a recording is of.
pub enum Run<'a> {
    /// A `colearn run` or `maze`: each model's results.
    Results(&'a [ModelResults]),
    /// A fleet, started at that time.
    Fleet(&'a fleet::FleetOutcome, std::time::SystemTime),
}

/// Writes the recording of `run` in the paper's maze to `path`, and says
/// what it holds.
#[cfg(feature = "record")]
pub fn write(path: &Path, run: Run<'_>) -> Result<()> {
    let maze = Maze::paper();
    let sink = recording::RerunSink::create("colearn", path)?;
    let mut recorder = Recorder::new(sink);
    match run {
        Run::Results(results) => log_results(&mut recorder, &maze, results)?,
        Run::Fleet(outcome, started) => log_fleet(&mut recorder, &maze, outcome, started)?,
    }
    let (counts, _) = recorder.finish()?;
    println!(
        "recorded {} steps of {} robots ({} collisions, {} with mixture weights, {} archive systems) to {}; open it with `rerun {}`",
        counts.steps,
        counts.robots,
        counts.collisions,
        counts.weighted_steps,
        counts.systems,
        path.display(),
        path.display()
    );
    Ok(())
}

/// Without the writer: refused (as [`check_available`] refused it before
/// the run).
#[cfg(not(feature = "record"))]
pub fn write(path: &Path, _run: Run<'_>) -> Result<()> {
    check_available(Some(path))
}

#[cfg(test)]
mod tests {
    use super::*;
    use maze::Pose;
    use sim_proc::world::StepRecord;

    /// Keeps every strip logged at a path ending in `predicted`.
    #[derive(Debug, Default)]
    struct Arcs(Vec<Vec<Xy>>);

    impl Sink for Arcs {
        type Error = std::io::Error;
        fn set_step(&mut self, _: u64, _: u64) {}
        fn set_fleet_time(&mut self, _: f64) {}
        fn strips(
            &mut self,
            path: &str,
            strips: &[&[Xy]],
            _: recording::Rgba,
            _: f32,
            _: bool,
        ) -> std::io::Result<()> {
            if path.ends_with(recording::paths::PREDICTED) {
                self.0.push(strips[0].to_vec());
            }
            Ok(())
        }
        fn points(&mut self, _: &str, _: &[Xy], _: recording::Rgba, _: f32) -> std::io::Result<()> {
            Ok(())
        }
        fn arrow(&mut self, _: &str, _: Xy, _: Xy, _: recording::Rgba) -> std::io::Result<()> {
            Ok(())
        }
        fn scalar(&mut self, _: &str, _: f64) -> std::io::Result<()> {
            Ok(())
        }
        fn text(&mut self, _: &str, _: &str, _: recording::Level) -> std::io::Result<()> {
            Ok(())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn step(predicted: [f64; 2], turn: f64, pose: Pose) -> StepRecord {
        StepRecord {
            gait: 1,
            predicted,
            predicted_turn: turn,
            observed: predicted,
            yaw_change: 0.0,
            arc: dynamics::ArcParams::new(0.0, 0.0, 0.0),
            collided: false,
            collision_piece: None,
            pose,
            steps_used: 1,
            effective_distance: 0.0,
            path: vec![pose.position()],
        }
    }

    #[test]
    fn the_predicted_arc_starts_at_the_pose_before_the_step_and_ends_at_the_prediction() {
        let start = Pose::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
        let after = Pose::new(1.0, 3.0, std::f64::consts::FRAC_PI_2);
        let record = EpisodeRecord {
            start,
            steps: vec![
                step([1.0, 0.0], 0.5, after),
                // No table came: no arc.
                step([f64::NAN; 2], f64::NAN, after),
                step([0.0, 2.0], 0.0, after),
            ],
            steps_to_exit: None,
        };
        let weights = [StepWeights {
            episode: 0,
            step: 2,
            system_version: 4,
            weights: vec![0.5, 0.5],
        }];
        let mut recorder = Recorder::new(Arcs::default());
        log_track(
            &mut recorder,
            &RobotTrack {
                robot: 1,
                episodes: std::slice::from_ref(&record),
                weights: &weights,
                versions: &[],
            },
        )
        .unwrap();
        assert_eq!(recorder.counts().weighted_steps, 1);
        let (_, Arcs(arcs)) = recorder.finish().unwrap();
        assert_eq!(arcs.len(), 2);
        let close = |a: Xy, b: Xy| (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12;
        // Heading +y: forward 1 m from (1, 2) is (1, 3).
        assert!(close(arcs[0][0], [1.0, 2.0]) && close(*arcs[0].last().unwrap(), [1.0, 3.0]));
        // The third step starts where the second left the robot; 2 m left
        // of heading +y is -x.
        assert!(close(arcs[1][0], [1.0, 3.0]) && close(*arcs[1].last().unwrap(), [-1.0, 3.0]));
    }
}
