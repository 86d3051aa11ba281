//! Rerun recordings of colearn's runs: a maze run or a fleet you can watch
//! in the Rerun viewer, step by step.
//!
//! [`Recorder`] decides what is logged where: the maze's walls, exit and
//! suggested path (static); per robot its pose and heading, its trail
//! through the episode, the executed path of each step against the arc the
//! planner predicted for the gait, collisions as events, the mixture's
//! weights and the adaptation-system version behind each step's table; for
//! a fleet the archive's system versions over time. It writes through a
//! [`Sink`]: [`RerunSink`] (feature `rerun`) streams to an `.rrd` file, and
//! tests use one that counts.
//!
//! Timelines: `step`, a robot's gaits executed over the run (a robot's own
//! clock: robots of a fleet are not in lock step), `episode`, and for the
//! archive `fleet_time`, seconds since the fleet started.
//!
//! This crate knows only plain numbers in the maze frame (metres, radians).
//! It must not know the simulator, the learners, their files or IPC: the
//! `colearn` binary converts its runs' records into [`StepView`]s.

#[cfg(feature = "rerun")]
mod rerun_sink;
#[cfg(feature = "rerun")]
pub use rerun_sink::RerunSink;

/// A point in the maze frame, metres.
pub type Xy = [f64; 2];

/// An RGBA colour.
pub type Rgba = [u8; 4];

/// The maze, logged once (static).
#[derive(Clone, Debug, PartialEq)]
pub struct MazeView {
    /// Every wall, as its two ends.
    pub walls: Vec<[Xy; 2]>,
    /// The exit line.
    pub exit: [Xy; 2],
    /// The suggested path from the start area to the exit.
    pub suggested_path: Vec<Xy>,
}

/// One executed step of one robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepView<'a> {
    /// The robot.
    pub robot: u32,
    /// Its episode, from 0.
    pub episode: u64,
    /// The step in the episode, from 0.
    pub step: u32,
    /// The robot's steps executed over the run before this one: the `step`
    /// timeline.
    pub run_step: u64,
    /// The gait executed.
    pub gait: usize,
    /// The pose after the step (x, y, heading); after a collision the one
    /// before it.
    pub pose: [f64; 3],
    /// The executed path, in the maze frame.
    pub executed: &'a [Xy],
    /// The arc the planner predicted for the gait, in the maze frame
    /// (empty: the step had no prediction).
    pub predicted: &'a [Xy],
    /// The motion hit a wall.
    pub collided: bool,
    /// The mixture weights behind the step's table (clusters, then the new
    /// situation), if the learner is a mixture and they were kept.
    pub weights: Option<&'a [f64]>,
    /// The adaptation-system version behind the step's table, if known.
    pub system_version: Option<u64>,
}

/// An adaptation system the archive published.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SystemView {
    /// When, seconds since the fleet started.
    pub at_seconds: f64,
    /// Its version.
    pub version: u64,
    /// Its clusters.
    pub clusters: usize,
    /// The episodes it clustered.
    pub episodes: usize,
}

/// How a text event is flagged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// Something that happened.
    Info,
    /// Something that went wrong (a collision).
    Warn,
}

/// Where a recording's data go: one call per logged entity.
pub trait Sink {
    /// The error of the sink.
    type Error: std::error::Error + Send + Sync + 'static;
    /// Sets the `step` and `episode` timelines for what follows.
    fn set_step(&mut self, run_step: u64, episode: u64);
    /// Sets the `fleet_time` timeline for what follows (and clears the others).
    fn set_fleet_time(&mut self, seconds: f64);
    /// Line strips at `path`; `fixed`: logged once, on no timeline.
    fn strips(
        &mut self,
        path: &str,
        strips: &[&[Xy]],
        color: Rgba,
        radius: f32,
        fixed: bool,
    ) -> Result<(), Self::Error>;
    /// Points at `path`.
    fn points(
        &mut self,
        path: &str,
        points: &[Xy],
        color: Rgba,
        radius: f32,
    ) -> Result<(), Self::Error>;
    /// An arrow from `origin` along `vector` at `path`.
    fn arrow(&mut self, path: &str, origin: Xy, vector: Xy, color: Rgba)
    -> Result<(), Self::Error>;
    /// A value of a time series at `path`.
    fn scalar(&mut self, path: &str, value: f64) -> Result<(), Self::Error>;
    /// A text event at `path`.
    fn text(&mut self, path: &str, text: &str, level: Level) -> Result<(), Self::Error>;
    /// Writes out what is buffered.
    fn flush(&mut self) -> Result<(), Self::Error>;
}

/// Colours, so every recording looks the same.
pub mod palette {
    use super::Rgba;
    /// Walls.
    pub const WALL: Rgba = [90, 90, 90, 255];
    /// The exit line.
    pub const EXIT: Rgba = [30, 160, 60, 255];
    /// The suggested path.
    pub const SUGGESTED: Rgba = [150, 150, 220, 160];
    /// A step's executed path.
    pub const EXECUTED: Rgba = [20, 90, 200, 255];
    /// The planner's predicted arc.
    pub const PREDICTED: Rgba = [240, 140, 20, 255];
    /// A collision.
    pub const COLLISION: Rgba = [220, 30, 30, 255];
    /// A robot's colour by its id (a small cycle, distinct on white).
    pub fn robot(robot: u32) -> Rgba {
        const CYCLE: [Rgba; 6] = [
            [31, 119, 180, 255],
            [214, 39, 40, 255],
            [44, 160, 44, 255],
            [148, 103, 189, 255],
            [255, 127, 14, 255],
            [23, 190, 207, 255],
        ];
        CYCLE[robot as usize % CYCLE.len()]
    }
}

/// The entity paths of a recording (one place, for the writer and the
/// tests that read recordings back).
pub mod paths {
    /// The maze's walls.
    pub const WALLS: &str = "maze/walls";
    /// The maze's exit line.
    pub const EXIT: &str = "maze/exit";
    /// The suggested path.
    pub const SUGGESTED_PATH: &str = "maze/suggested_path";
    /// The archive's newest system version.
    pub const SYSTEM_VERSION: &str = "archive/system_version";
    /// The archive's newest system's clusters.
    pub const SYSTEM_CLUSTERS: &str = "archive/clusters";
    /// The archive's events (a system published).
    pub const ARCHIVE_EVENTS: &str = "archive/events";
    /// Notes on the run (which robot runs which model).
    pub const NOTES: &str = "notes";

    /// Robot `robot`'s entity `leaf`: `robots/<robot>/<leaf>`.
    pub fn robot(robot: u32, leaf: &str) -> String {
        format!("robots/{robot}/{leaf}")
    }

    /// Robot `robot`'s weight of cluster `k` (`None`: the new situation).
    pub fn weight(robot: u32, k: Option<usize>) -> String {
        match k {
            Some(k) => self::robot(robot, &format!("weights/cluster_{k}")),
            None => self::robot(robot, "weights/new_situation"),
        }
    }

    /// A robot's leaves.
    pub const POSE: &str = "pose";
    /// Its heading, an arrow from the pose.
    pub const HEADING: &str = "heading";
    /// Its path through the episode so far (pose to pose).
    pub const TRAIL: &str = "trail";
    /// The step's executed path.
    pub const EXECUTED: &str = "executed";
    /// The step's predicted arc.
    pub const PREDICTED: &str = "predicted";
    /// Collisions, as points where the robot was sent back.
    pub const COLLISIONS: &str = "collisions";
    /// Events: episodes' starts, collisions.
    pub const EVENTS: &str = "events";
    /// The system version behind the step's table.
    pub const VERSION: &str = "system_version";
}

/// What a recording holds, counted as it is written (the command's summary).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Robots seen.
    pub robots: usize,
    /// Steps logged.
    pub steps: usize,
    /// Collisions logged.
    pub collisions: usize,
    /// Steps that had mixture weights.
    pub weighted_steps: usize,
    /// Archive systems logged.
    pub systems: usize,
}

/// Length of the heading arrow, metres.
const HEADING_LENGTH: f64 = 0.6;
/// Drawn radius of the robot, metres (about the Ant's; the maze's
/// collision radius is the planner's).
const ROBOT_RADIUS: f32 = 0.25;

fn scoped(scope: Option<&str>, path: &str) -> String {
    match scope {
        Some(scope) => format!("{scope}/{path}"),
        None => path.to_owned(),
    }
}

fn robot_path(scope: Option<&str>, robot: u32, leaf: &str) -> String {
    scoped(scope, &paths::robot(robot, leaf))
}

/// Writes a run's recording into a [`Sink`].
#[derive(Debug)]
pub struct Recorder<S: Sink> {
    sink: S,
    counts: Counts,
    /// Prefixes the robots' and the archive's paths (a fleet's two ways).
    scope: Option<String>,
    /// Per (scope, robot): the episode being drawn and its trail.
    trails: std::collections::BTreeMap<(Option<String>, u32), (u64, Vec<Xy>)>,
}

impl<S: Sink> Recorder<S> {
    /// A recorder writing into `sink`.
    pub fn new(sink: S) -> Self {
        Self {
            sink,
            counts: Counts::default(),
            scope: None,
            trails: Default::default(),
        }
    }

    /// Puts the robots and the archive logged from now on under `scope`
    /// (`sharing_on/robots/1/...`); `None`: at the root.
    pub fn scope(&mut self, scope: Option<&str>) {
        self.scope = scope.map(str::to_owned);
    }

    /// A note on the run, at [`paths::NOTES`].
    pub fn note(&mut self, text: &str) -> Result<(), S::Error> {
        self.sink.text(paths::NOTES, text, Level::Info)
    }

    /// Logs the maze (once, static).
    pub fn maze(&mut self, maze: &MazeView) -> Result<(), S::Error> {
        let walls: Vec<&[Xy]> = maze.walls.iter().map(|w| &w[..]).collect();
        self.sink
            .strips(paths::WALLS, &walls, palette::WALL, 0.05, true)?;
        self.sink
            .strips(paths::EXIT, &[&maze.exit[..]], palette::EXIT, 0.08, true)?;
        self.sink.strips(
            paths::SUGGESTED_PATH,
            &[&maze.suggested_path],
            palette::SUGGESTED,
            0.03,
            true,
        )
    }

    /// Robot `robot`'s episode `episode` starts at `start` (x, y, heading).
    pub fn episode_start(
        &mut self,
        robot: u32,
        episode: u64,
        run_step: u64,
        start: [f64; 3],
    ) -> Result<(), S::Error> {
        let key = (self.scope.clone(), robot);
        if !self.trails.contains_key(&key) {
            self.counts.robots += 1;
        }
        let trail = vec![[start[0], start[1]]];
        self.sink.set_step(run_step, episode);
        self.pose(robot, start)?;
        self.sink.strips(
            &robot_path(self.scope.as_deref(), robot, paths::TRAIL),
            &[&trail],
            palette::robot(robot),
            0.04,
            false,
        )?;
        self.trails.insert(key, (episode, trail));
        self.sink.text(
            &robot_path(self.scope.as_deref(), robot, paths::EVENTS),
            &format!("episode {episode} starts"),
            Level::Info,
        )
    }

    fn pose(&mut self, robot: u32, pose: [f64; 3]) -> Result<(), S::Error> {
        let at = [pose[0], pose[1]];
        self.sink.points(
            &robot_path(self.scope.as_deref(), robot, paths::POSE),
            &[at],
            palette::robot(robot),
            ROBOT_RADIUS,
        )?;
        self.sink.arrow(
            &robot_path(self.scope.as_deref(), robot, paths::HEADING),
            at,
            [
                HEADING_LENGTH * pose[2].cos(),
                HEADING_LENGTH * pose[2].sin(),
            ],
            palette::robot(robot),
        )
    }

    /// Logs one executed step (after [`Self::episode_start`] of its episode).
    pub fn step(&mut self, step: &StepView<'_>) -> Result<(), S::Error> {
        let robot = step.robot;
        self.counts.steps += 1;
        // The step is drawn where it ends on the robot's clock.
        self.sink.set_step(step.run_step + 1, step.episode);
        self.sink.strips(
            &robot_path(self.scope.as_deref(), robot, paths::EXECUTED),
            &[step.executed],
            palette::EXECUTED,
            0.03,
            false,
        )?;
        if !step.predicted.is_empty() {
            self.sink.strips(
                &robot_path(self.scope.as_deref(), robot, paths::PREDICTED),
                &[step.predicted],
                palette::PREDICTED,
                0.03,
                false,
            )?;
        }
        self.pose(robot, step.pose)?;
        let key = (self.scope.clone(), robot);
        if !self.trails.contains_key(&key) {
            self.counts.robots += 1;
        }
        let entry = self.trails.entry(key).or_default();
        if entry.0 != step.episode {
            // A step without its episode's start: a trail from here.
            *entry = (step.episode, Vec::new());
        }
        if !step.collided || entry.1.is_empty() {
            entry.1.push([step.pose[0], step.pose[1]]);
        }
        // Disjoint fields: the trail is lent to the sink, not copied.
        self.sink.strips(
            &robot_path(self.scope.as_deref(), robot, paths::TRAIL),
            &[&entry.1],
            palette::robot(robot),
            0.04,
            false,
        )?;
        if step.collided {
            self.counts.collisions += 1;
            let hit = step
                .executed
                .last()
                .copied()
                .unwrap_or([step.pose[0], step.pose[1]]);
            self.sink.points(
                &robot_path(self.scope.as_deref(), robot, paths::COLLISIONS),
                &[hit],
                palette::COLLISION,
                0.15,
            )?;
            self.sink.text(
                &robot_path(self.scope.as_deref(), robot, paths::EVENTS),
                &format!(
                    "episode {} step {}: gait {} hit a wall; back to ({:.2}, {:.2})",
                    step.episode, step.step, step.gait, step.pose[0], step.pose[1]
                ),
                Level::Warn,
            )?;
        }
        if let Some(weights) = step.weights {
            self.counts.weighted_steps += 1;
            let clusters = weights.len().saturating_sub(1);
            for (k, &w) in weights.iter().enumerate() {
                let which = (k < clusters).then_some(k);
                let path = scoped(self.scope.as_deref(), &paths::weight(robot, which));
                self.sink.scalar(&path, w)?;
            }
        }
        if let Some(version) = step.system_version {
            let path = robot_path(self.scope.as_deref(), robot, paths::VERSION);
            self.sink.scalar(&path, version as f64)?;
        }
        Ok(())
    }

    /// Logs an adaptation system the archive published.
    pub fn system(&mut self, system: &SystemView) -> Result<(), S::Error> {
        self.counts.systems += 1;
        self.sink.set_fleet_time(system.at_seconds);
        self.sink.scalar(
            &scoped(self.scope.as_deref(), paths::SYSTEM_VERSION),
            system.version as f64,
        )?;
        self.sink.scalar(
            &scoped(self.scope.as_deref(), paths::SYSTEM_CLUSTERS),
            system.clusters as f64,
        )?;
        self.sink.text(
            &scoped(self.scope.as_deref(), paths::ARCHIVE_EVENTS),
            &format!(
                "adaptation system v{} published: {} clusters of {} episodes",
                system.version, system.clusters, system.episodes
            ),
            Level::Info,
        )
    }

    /// Writes out what is buffered and gives back the counts and the sink.
    pub fn finish(mut self) -> Result<(Counts, S), S::Error> {
        self.sink.flush()?;
        Ok((self.counts, self.sink))
    }

    /// What has been logged so far.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }
}

#[cfg(test)]
mod tests;
