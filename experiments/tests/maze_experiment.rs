//! The in-process maze experiment: deterministic for a seed whatever the
//! thread count, and its bookkeeping (steps, collisions) is consistent.

use experiments::episode::COLLISION_STEPS;
use experiments::experiment::{self, MazeExperiment, Model};
use experiments::report;
use robot::Environment;
use tests::tiny_repertoire;

#[test]
fn the_same_seed_gives_the_same_episodes_on_any_thread_count() {
    let repertoire = tiny_repertoire();
    let mut exp = MazeExperiment {
        environment: Environment::default().with_damage(robot::Damage::Leg(1)),
        models: vec![Model::Rte, Model::None],
        starts: 3,
        max_steps: 8,
        seed: 3,
        threads: 1,
        mixtures: Vec::new(),
        rte: learner_proc::RteConfig::default(),
        planner: planner_proc::PlannerConfig::default(),
        variance_scales: Vec::new(),
    };
    let one = experiment::run(&exp, &repertoire, &|| {}).unwrap();
    exp.threads = 3;
    let three = experiment::run(&exp, &repertoire, &|| {}).unwrap();
    let maze = maze::Maze::paper();
    assert_eq!(report::table(&one, &maze), report::table(&three, &maze));
    for (a, b) in one.iter().zip(&three) {
        for (x, y) in a.episodes.iter().zip(&b.episodes) {
            assert_eq!(x.start, y.start);
            let gaits = |e: &experiments::episode::EpisodeRecord| {
                e.steps
                    .iter()
                    .map(|s| (s.gait, s.observed))
                    .collect::<Vec<_>>()
            };
            assert_eq!(gaits(x), gaits(y));
        }
    }
    // Both models start from the same poses.
    let starts = |r: &report::ModelResults| r.episodes.iter().map(|e| e.start).collect::<Vec<_>>();
    assert_eq!(starts(&one[0]), starts(&one[1]));

    for r in &one {
        assert_eq!(r.episodes.len(), 3);
        for e in &r.episodes {
            // Steps used = moves + 2 per collision; the budget is respected
            // up to the last step's collision.
            let moves = e.steps.len() - e.collisions();
            assert_eq!(e.steps_used(), moves + COLLISION_STEPS * e.collisions());
            assert!(e.steps_used() <= exp.max_steps + 1);
            assert!(e.prediction_rmse().is_finite() && e.travelled(&maze) >= 0.0);
            // A collision leaves the robot where it was.
            let mut at = e.start;
            for s in &e.steps {
                if s.collided {
                    assert_eq!(s.pose, at);
                }
                at = s.pose;
            }
        }
    }
    // RTE learns: its prediction of an executed gait is the simulated one
    // only at the first step.
    let rte = &one[0].episodes[0];
    let first = &rte.steps[0];
    assert_eq!(
        Some(first.predicted),
        repertoire.gaits()[first.gait]
            .baseline
            .map(|b| b.displacement)
    );
}

#[test]
fn the_table_reports_mean_and_spread() {
    let m = report::MeanStd::of(&[1.0, 2.0, 3.0]);
    assert_eq!((m.mean, m.std, m.count), (2.0, 1.0, 3));
    assert_eq!(report::MeanStd::of(&[4.0]).std, 0.0);
}
