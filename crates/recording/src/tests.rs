use std::collections::BTreeMap;

use super::*;

/// Counts what is logged where, and on which timelines.
#[derive(Debug, Default)]
struct Counting {
    /// (path, static) -> calls.
    logged: BTreeMap<(String, bool), usize>,
    /// The last values logged per scalar path.
    scalars: BTreeMap<String, Vec<f64>>,
    texts: Vec<(String, Level)>,
    /// The timeline position of the last call.
    at: Option<(u64, u64)>,
    fleet_time: Option<f64>,
    steps_seen: Vec<u64>,
    flushed: bool,
}

impl Counting {
    fn count(&mut self, path: &str, fixed: bool) {
        *self.logged.entry((path.to_owned(), fixed)).or_default() += 1;
    }
    fn calls(&self, path: &str) -> usize {
        self.logged
            .get(&(path.to_owned(), false))
            .copied()
            .unwrap_or(0)
    }
}

impl Sink for Counting {
    type Error = std::io::Error;
    fn set_step(&mut self, run_step: u64, episode: u64) {
        self.at = Some((run_step, episode));
        self.fleet_time = None;
        self.steps_seen.push(run_step);
    }
    fn set_fleet_time(&mut self, seconds: f64) {
        self.at = None;
        self.fleet_time = Some(seconds);
    }
    fn strips(
        &mut self,
        path: &str,
        strips: &[&[Xy]],
        _: Rgba,
        _: f32,
        fixed: bool,
    ) -> std::io::Result<()> {
        assert!(fixed || self.at.is_some(), "{path} on no timeline");
        assert!(
            strips.iter().all(|s| !s.is_empty()),
            "{path}: an empty strip"
        );
        self.count(path, fixed);
        Ok(())
    }
    fn points(&mut self, path: &str, _: &[Xy], _: Rgba, _: f32) -> std::io::Result<()> {
        self.count(path, false);
        Ok(())
    }
    fn arrow(&mut self, path: &str, _: Xy, _: Xy, _: Rgba) -> std::io::Result<()> {
        self.count(path, false);
        Ok(())
    }
    fn scalar(&mut self, path: &str, value: f64) -> std::io::Result<()> {
        self.count(path, false);
        self.scalars.entry(path.to_owned()).or_default().push(value);
        Ok(())
    }
    fn text(&mut self, path: &str, text: &str, level: Level) -> std::io::Result<()> {
        self.count(path, false);
        self.texts.push((text.to_owned(), level));
        Ok(())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.flushed = true;
        Ok(())
    }
}

fn maze() -> MazeView {
    MazeView {
        walls: vec![[[0.0, 0.0], [10.0, 0.0]], [[10.0, 0.0], [10.0, 10.0]]],
        exit: [[9.0, 10.0], [10.0, 10.0]],
        suggested_path: vec![[1.0, 1.0], [9.5, 9.5]],
    }
}

fn step<'a>(episode: u64, step: u32, run_step: u64, path: &'a [Xy]) -> StepView<'a> {
    StepView {
        robot: 3,
        episode,
        step,
        run_step,
        gait: 7,
        pose: [path[path.len() - 1][0], path[path.len() - 1][1], 0.5],
        executed: path,
        predicted: path,
        collided: false,
        weights: Some(&[0.7, 0.2, 0.1]),
        system_version: Some(2),
    }
}

#[test]
fn a_run_is_logged_entity_by_entity_on_the_robots_clock() {
    let mut recorder = Recorder::new(Counting::default());
    recorder.maze(&maze()).unwrap();
    let path = [[1.0, 1.0], [1.5, 1.2], [2.0, 1.5]];
    recorder.episode_start(3, 0, 0, [1.0, 1.0, 0.0]).unwrap();
    recorder.step(&step(0, 0, 0, &path)).unwrap();
    let mut collided = step(0, 1, 1, &path);
    collided.collided = true;
    collided.predicted = &[];
    collided.weights = None;
    recorder.step(&collided).unwrap();
    recorder.episode_start(3, 1, 3, [1.0, 1.0, 0.0]).unwrap();
    recorder.step(&step(1, 0, 3, &path)).unwrap();
    recorder
        .system(&SystemView {
            at_seconds: 12.5,
            version: 2,
            clusters: 4,
            episodes: 30,
        })
        .unwrap();
    let (counts, sink) = recorder.finish().unwrap();
    assert_eq!(
        counts,
        Counts {
            robots: 1,
            steps: 3,
            collisions: 1,
            weighted_steps: 2,
            systems: 1
        }
    );
    assert!(sink.flushed);
    // The maze once, static.
    for p in [paths::WALLS, paths::EXIT, paths::SUGGESTED_PATH] {
        assert_eq!(sink.logged[&(p.to_owned(), true)], 1, "{p}");
    }
    let robot = |leaf| paths::robot(3, leaf);
    assert_eq!(sink.calls(&robot(paths::EXECUTED)), 3);
    // No prediction, no predicted arc.
    assert_eq!(sink.calls(&robot(paths::PREDICTED)), 2);
    // Poses at both starts and after every step.
    assert_eq!(sink.calls(&robot(paths::POSE)), 5);
    assert_eq!(sink.calls(&robot(paths::HEADING)), 5);
    assert_eq!(sink.calls(&robot(paths::TRAIL)), 5);
    assert_eq!(sink.calls(&robot(paths::COLLISIONS)), 1);
    // Two episode starts and the collision.
    assert_eq!(sink.calls(&robot(paths::EVENTS)), 3);
    assert_eq!(
        sink.texts.iter().filter(|(_, l)| *l == Level::Warn).count(),
        1
    );
    // Two clusters and the new situation, for the two weighted steps.
    assert_eq!(sink.scalars[&paths::weight(3, Some(0))], [0.7, 0.7]);
    assert_eq!(sink.scalars[&paths::weight(3, Some(1))], [0.2, 0.2]);
    assert_eq!(sink.scalars[&paths::weight(3, None)], [0.1, 0.1]);
    assert_eq!(sink.scalars[&robot(paths::VERSION)].len(), 3);
    // The archive on its own timeline.
    assert_eq!(sink.scalars[paths::SYSTEM_VERSION], [2.0]);
    assert_eq!(sink.scalars[paths::SYSTEM_CLUSTERS], [4.0]);
    assert_eq!(sink.fleet_time, Some(12.5));
    // A step is drawn where it ends: run steps 1, 2 and 4.
    assert_eq!(sink.steps_seen, [0, 1, 2, 3, 4]);
}

#[test]
fn the_trail_follows_the_moves_and_starts_again_each_episode() {
    #[derive(Debug, Default)]
    struct Trails(Vec<usize>);
    impl Sink for Trails {
        type Error = std::io::Error;
        fn set_step(&mut self, _: u64, _: u64) {}
        fn set_fleet_time(&mut self, _: f64) {}
        fn strips(
            &mut self,
            p: &str,
            s: &[&[Xy]],
            _: Rgba,
            _: f32,
            _: bool,
        ) -> std::io::Result<()> {
            if p.ends_with(paths::TRAIL) {
                self.0.push(s[0].len());
            }
            Ok(())
        }
        fn points(&mut self, _: &str, _: &[Xy], _: Rgba, _: f32) -> std::io::Result<()> {
            Ok(())
        }
        fn arrow(&mut self, _: &str, _: Xy, _: Xy, _: Rgba) -> std::io::Result<()> {
            Ok(())
        }
        fn scalar(&mut self, _: &str, _: f64) -> std::io::Result<()> {
            Ok(())
        }
        fn text(&mut self, _: &str, _: &str, _: Level) -> std::io::Result<()> {
            Ok(())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let mut recorder = Recorder::new(Trails::default());
    let path = [[0.0, 0.0], [1.0, 0.0]];
    recorder.episode_start(3, 0, 0, [0.0, 0.0, 0.0]).unwrap();
    recorder.step(&step(0, 0, 0, &path)).unwrap();
    let mut collided = step(0, 1, 1, &path);
    collided.collided = true;
    recorder.step(&collided).unwrap();
    recorder.step(&step(0, 2, 3, &path)).unwrap();
    recorder.episode_start(3, 1, 4, [0.0, 0.0, 0.0]).unwrap();
    recorder.step(&step(1, 0, 4, &path)).unwrap();
    let (_, trails) = recorder.finish().unwrap();
    // A collision adds no point; a new episode starts from its start.
    assert_eq!(trails.0, [1, 2, 2, 3, 1, 2]);
}
