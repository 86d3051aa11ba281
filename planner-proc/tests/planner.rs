//! The planner on hand-made prediction tables in the Fig. 12 maze.

use approx::assert_abs_diff_eq;
use planner_proc::{
    Maze, Observation, Outcome, Penalty, PlanError, Planner, PlannerConfig, Point, Pose,
};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

fn planner() -> Planner {
    Planner::new(Maze::paper(), PlannerConfig::default()).unwrap()
}

#[test]
fn eq57_rotation() {
    let q = Planner::predict_position(Pose::new(1.0, 2.0, FRAC_PI_2), [1.0, 0.0]);
    assert_abs_diff_eq!(q.x, 1.0, epsilon = 1e-12);
    assert_abs_diff_eq!(q.y, 3.0, epsilon = 1e-12);
    // Robot-frame +y (left) maps to world -x when facing +y.
    let q = Planner::predict_position(Pose::new(1.0, 2.0, FRAC_PI_2), [0.0, 1.0]);
    assert_abs_diff_eq!(q.x, 0.0, epsilon = 1e-12);
    assert_abs_diff_eq!(q.y, 2.0, epsilon = 1e-12);
    let q = Planner::predict_position(Pose::new(0.0, 0.0, FRAC_PI_4), [2f64.sqrt(), 0.0]);
    assert_abs_diff_eq!(q.x, 1.0, epsilon = 1e-12);
    assert_abs_diff_eq!(q.y, 1.0, epsilon = 1e-12);
    let q = Planner::predict_position(Pose::new(3.0, -1.0, PI), [1.0, 2.0]);
    assert_abs_diff_eq!(q.x, 2.0, epsilon = 1e-12);
    assert_abs_diff_eq!(q.y, -3.0, epsilon = 1e-12);
    // choose() reports the same position.
    let pose = Pose::new(5.0, 0.5, 0.3);
    let c = planner().choose(pose, &[[1.0, 0.2]]).unwrap();
    assert_eq!(c.predicted, Planner::predict_position(pose, [1.0, 0.2]));
}

#[test]
fn penalty_matches_the_paper() {
    let p = Penalty::PAPER;
    assert_abs_diff_eq!(p.value(0.41), 5.0, epsilon = 1e-9);
    assert_abs_diff_eq!(p.slope(0.91), -1.0, epsilon = 0.05);
    // Finite and ordered at and below the pole.
    assert!(p.value(0.23).is_finite() && p.value(0.0).is_finite());
    assert!(p.value(0.0) > p.value(0.23) && p.value(0.23) > p.value(0.41));
}

#[test]
fn score_is_eq56() {
    let pl = planner();
    let m = pl.maze();
    let pose = Pose::new(5.0, 0.0, 0.0);
    let e = pl.evaluate(pose, [2.0, 1.0]).unwrap().unwrap();
    let q = Point::new(7.0, 1.0);
    assert_eq!(e.predicted, q);
    assert!(!e.collides);
    assert_abs_diff_eq!(e.heading, 7.0, epsilon = 1e-12);
    assert_abs_diff_eq!(e.clearance, 1.5, epsilon = 1e-12);
    let g = m.effective_distance(q) - Penalty::PAPER.value(m.clearance(q));
    assert_abs_diff_eq!(e.score, g, epsilon = 1e-12);
    // A colliding move pays k = 100 on top.
    let e = pl.evaluate(pose, [2.0, 2.3]).unwrap().unwrap();
    assert!(e.collides);
    let q = e.predicted;
    let g = m.effective_distance(q) - Penalty::PAPER.value(m.clearance(q)) - 100.0;
    assert_abs_diff_eq!(e.score, g, epsilon = 1e-12);
}

#[test]
fn turns_where_the_maze_turns() {
    let pl = planner();
    // Facing along the first corridor, near its end (the turn is at x = 20).
    let pose = Pose::new(17.0, 0.0, 0.0);
    let table = [
        [3.0, 0.0],  // 0: straight on, to the turn point
        [3.0, -1.0], // 1: slightly right
        [1.0, -3.0], // 2: hard right
        [-2.0, 0.0], // 3: back
        [2.5, 2.5],  // 4: forward-left, into the connector
        [4.2, 0.0],  // 5: straight into the far wall
    ];
    let c = pl.choose(pose, &table).unwrap();
    assert_eq!(c.gait, 4, "{c:?}");
    assert!(!c.collides);
    assert!(c.heading > 20.0);
    // Same situation with the robot already turned left: "forward" now goes up.
    let pose = Pose::new(19.5, 0.0, FRAC_PI_2);
    let table = [[0.0, -2.0], [3.0, 0.0], [0.0, 2.0]]; // right (+x), forward (+y), left (-x)
    assert_eq!(pl.choose(pose, &table).unwrap().gait, 1);
}

#[test]
fn refuses_a_colliding_move_when_a_safe_one_exists() {
    let pl = planner();
    let m = pl.maze();
    // In the connector below the second turn, facing +y. Cutting the corner
    // (18.75, 14.136) would gain the most effective distance and ends in clear
    // space, but the straight move grazes the corner.
    let pose = Pose::new(20.0, 13.0, FRAC_PI_2);
    let cut = [2.4, 2.4]; // forward 2.4, left 2.4 -> (17.6, 15.4)
    let safe = [2.4, 1.0]; // -> (19.0, 15.4)
    let e_cut = pl.evaluate(pose, cut).unwrap().unwrap();
    assert!(m.clearance(e_cut.predicted) > 1.0, "end point is clear");
    assert!(e_cut.collides, "the move itself is not");
    let e_safe = pl.evaluate(pose, safe).unwrap().unwrap();
    assert!(!e_safe.collides);
    assert!(e_cut.heading > e_safe.heading);
    let c = pl.choose(pose, &[cut, safe]).unwrap();
    assert_eq!(c.gait, 1);
    assert!(!c.collides);
    // Only colliding moves: the least bad is chosen and flagged.
    let c = pl.choose(pose, &[cut, [5.0, 0.0]]).unwrap();
    assert!(c.collides);
}

#[test]
fn nan_entries_are_skipped_and_reported() {
    let pl = planner();
    let pose = Pose::new(0.0, 0.0, 0.0);
    let table = [
        [f64::NAN, 0.0],
        [1.0, 0.0],
        [f64::INFINITY, 1.0],
        [0.5, 0.0],
    ];
    let c = pl.choose(pose, &table).unwrap();
    assert_eq!(c.gait, 1);
    assert_eq!(c.skipped, 2);
    assert_eq!(c.first_skipped, Some(0));
    let c = pl.choose(pose, &[[1.0, 0.0]]).unwrap();
    assert_eq!((c.skipped, c.first_skipped), (0, None));
    assert_eq!(
        pl.choose(pose, &[[f64::NAN, f64::NAN], [0.0, f64::NEG_INFINITY]]),
        Err(PlanError::NoUsablePrediction { total: 2 })
    );
    assert_eq!(pl.choose(pose, &[]), Err(PlanError::EmptyTable));
    let bad = Pose::new(f64::NAN, 0.0, 0.0);
    assert!(matches!(
        pl.choose(bad, &[[1.0, 0.0]]),
        Err(PlanError::BadPose(_))
    ));
    assert_eq!(pl.evaluate(pose, [f64::NAN, 0.0]), Ok(None));
    // Absurdly large predictions are unusable too.
    let c = pl
        .choose(pose, &[[1e300, 1e300], [1.0, 0.0], [2e6, 0.0]])
        .unwrap();
    assert!(c.score.is_finite());
    assert_eq!((c.gait, c.skipped, c.first_skipped), (1, 2, Some(0)));
}

#[test]
fn ties_go_to_the_lowest_index() {
    let pl = planner();
    let pose = Pose::new(2.0, 0.0, 0.0);
    let c = pl.choose(pose, &[[0.5, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0]]);
    assert_eq!(c.unwrap().gait, 1);
    // Mirror-symmetric moves in the symmetric first arm score the same.
    let c = pl.choose(pose, &[[1.0, -0.5], [1.0, 0.5]]).unwrap();
    assert_eq!(c.gait, 0);
}

#[test]
fn config_is_checked() {
    let bad = PlannerConfig {
        robot_radius: -1.0,
        ..PlannerConfig::default()
    };
    assert!(matches!(
        Planner::new(Maze::paper(), bad),
        Err(PlanError::BadConfig(_))
    ));
    let bad = PlannerConfig {
        penalty: Penalty {
            knee: 0.1,
            ..Penalty::PAPER
        },
        ..PlannerConfig::default()
    };
    assert!(Planner::new(Maze::paper(), bad).is_err());
    let bad = PlannerConfig {
        collision_weight: f64::NAN,
        ..PlannerConfig::default()
    };
    assert!(Planner::new(Maze::paper(), bad).is_err());
}

#[test]
fn observed_outcome_moves_the_robot() {
    let pl = planner();
    let pose = Pose::new(5.0, 0.0, FRAC_PI_2);
    let obs = Observation {
        displacement: [1.0, 0.5],
        yaw_change: 0.3,
        trajectory: &[[0.5, 0.2], [0.8, 0.4]],
    };
    let out = pl.observe(pose, &obs).unwrap();
    let Outcome::Moved {
        pose: p,
        reached_exit,
    } = out
    else {
        panic!("expected a move, got {out:?}");
    };
    assert!(!reached_exit);
    assert_abs_diff_eq!(p.x, 4.5, epsilon = 1e-12);
    assert_abs_diff_eq!(p.y, 1.0, epsilon = 1e-12);
    assert_abs_diff_eq!(p.theta, FRAC_PI_2 + 0.3, epsilon = 1e-12);
    // The heading wraps into (-pi, pi].
    let obs = Observation {
        displacement: [0.0, 0.0],
        yaw_change: 1.0,
        trajectory: &[],
    };
    let p = pl.observe(Pose::new(0.0, 0.0, 3.0), &obs).unwrap().pose();
    assert_abs_diff_eq!(p.theta, 4.0 - 2.0 * PI, epsilon = 1e-12);
}

#[test]
fn observed_collision_returns_the_robot() {
    let pl = planner();
    let pose = Pose::new(10.0, 0.0, 0.0);
    // Ends safely, but the trajectory swings within 0.41 of the upper wall.
    let obs = Observation {
        displacement: [2.0, 0.0],
        yaw_change: 0.1,
        trajectory: &[[0.5, 1.0], [1.0, 2.2], [1.5, 1.0]],
    };
    let out = pl.observe(pose, &obs).unwrap();
    assert!(out.collided());
    assert_eq!(out.pose(), pose);
    let Outcome::Collided {
        attempted, piece, ..
    } = out
    else {
        unreachable!()
    };
    assert_eq!(piece, 2);
    assert_abs_diff_eq!(attempted.x, 12.0);
    // A displacement that jumps through a wall, with no trajectory samples.
    let obs = Observation {
        displacement: [0.0, 10.0],
        yaw_change: 0.0,
        trajectory: &[],
    };
    assert!(pl.observe(pose, &obs).unwrap().collided());
    // Bad input is an error, not a panic.
    let obs = Observation {
        displacement: [0.0, f64::NAN],
        yaw_change: 0.0,
        trajectory: &[],
    };
    assert_eq!(pl.observe(pose, &obs), Err(PlanError::BadObservation));
}

#[test]
fn observed_exit() {
    let pl = planner();
    let pose = Pose::new(1.0, 15.386, PI);
    let obs = Observation {
        displacement: [2.0, 0.0],
        yaw_change: 0.0,
        trajectory: &[[1.0, 0.0]],
    };
    let out = pl.observe(pose, &obs).unwrap();
    assert!(out.reached_exit(), "{out:?}");
    assert!(!out.collided());
    let obs = Observation {
        displacement: [0.5, 0.0],
        yaw_change: 0.0,
        trajectory: &[],
    };
    assert!(!pl.observe(pose, &obs).unwrap().reached_exit());
}

/// A repertoire of displacements on a grid over [-4.8, 4.8]^2 (753 of them).
fn grid_repertoire() -> Vec<[f64; 2]> {
    let n = 28;
    let mut v = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let f = |k: usize| -4.8 + 9.6 * (k as f64) / ((n - 1) as f64);
            v.push([f(i), f(j)]);
        }
    }
    v.truncate(753);
    v
}

#[test]
fn perfect_predictions_reach_the_exit_without_collisions() {
    let pl = planner();
    let table = grid_repertoire();
    for start in [Pose::new(0.0, 0.0, 0.0), Pose::new(-0.4, 0.9, -0.5)] {
        let mut pose = start;
        let mut steps = 0;
        loop {
            let c = pl.choose(pose, &table).unwrap();
            assert!(!c.collides, "step {steps}: {c:?}");
            let obs = Observation {
                displacement: table[c.gait],
                yaw_change: 0.0,
                trajectory: &[],
            };
            let out = pl.observe(pose, &obs).unwrap();
            assert!(!out.collided());
            pose = out.pose();
            steps += 1;
            if out.reached_exit() {
                break;
            }
            assert!(steps < 60, "stuck at {pose:?}");
        }
    }
}

#[test]
fn choose_equals_brute_force_argmax() {
    use rand::{Rng, SeedableRng};
    let pl = planner();
    let m = pl.maze();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut checked = 0;
    while checked < 300 {
        let q = Point::new(rng.random_range(-2.0..22.0), rng.random_range(-3.0..17.0));
        if !m.is_free(q) {
            continue;
        }
        let pose = Pose::new(q.x, q.y, rng.random_range(-PI..PI));
        let n = rng.random_range(1..120);
        let mut table: Vec<[f64; 2]> = (0..n)
            .map(|_| [rng.random_range(-4.8..4.8), rng.random_range(-4.8..4.8)])
            .collect();
        // Some exact duplicates, to exercise the tie-break.
        if n > 4 {
            table[n / 2] = table[1];
        }
        let mut best: Option<(usize, f64)> = None;
        for (i, &d) in table.iter().enumerate() {
            let e = pl.evaluate(pose, d).unwrap().unwrap();
            if best.is_none_or(|(_, b)| e.score > b) {
                best = Some((i, e.score));
            }
        }
        let c = pl.choose(pose, &table).unwrap();
        let (gait, score) = best.unwrap();
        assert_eq!((c.gait, c.score), (gait, score), "pose {pose:?}");
        assert_eq!(
            c.collides,
            pl.evaluate(pose, table[gait]).unwrap().unwrap().collides
        );
        checked += 1;
    }
}

#[test]
fn an_arc_into_a_wall_is_refused_where_its_chord_is_clear() {
    let p = planner();
    // In the first tunnel (y in [-2.5, 2.5]) facing +x at y = 1.2: a 4 m
    // step straight ahead is clear, but turning -100 deg it first swings
    // left, up into the wall at y = 2.5 (bulge about 1.3 m).
    let pose = Pose::new(5.0, 1.2, 0.0);
    let table = [[4.0, 0.0], [3.0, 0.0]];
    let turns = [-100f64.to_radians(), 0.0];
    let straight = p.choose(pose, &table).unwrap();
    assert_eq!(straight.gait, 0);
    assert!(!straight.collides);
    let along_arcs = p.choose_along_arcs(pose, &table, &turns).unwrap();
    assert_eq!(along_arcs.gait, 1, "the curving gait would hit the wall");
    assert!(!along_arcs.collides);
    // A turn of zero is the straight move; a length mismatch is an error.
    let zero = p.choose_along_arcs(pose, &table, &[0.0, 0.0]).unwrap();
    assert_eq!(zero.gait, straight.gait);
    assert!(p.choose_along_arcs(pose, &table, &[0.0]).is_err());
}

#[test]
fn a_gait_seen_to_collide_from_here_is_not_chosen_again() {
    let p = planner();
    let pose = Pose::new(5.0, 0.0, 0.0);
    let table = [[4.0, 0.0], [3.0, 0.0]];
    assert_eq!(p.choose(pose, &table).unwrap().gait, 0);
    let hints = planner_proc::Hints {
        turns: None,
        known_collisions: &[0],
        variances: None,
    };
    let choice = p.choose_with(pose, &table, &hints).unwrap();
    assert_eq!(choice.gait, 1);
    assert!(!choice.collides);
    // If every gait is known to collide, the least bad is still named, flagged.
    let all = planner_proc::Hints {
        turns: None,
        known_collisions: &[0, 1],
        variances: None,
    };
    let choice = p.choose_with(pose, &table, &all).unwrap();
    assert!(choice.collides);
}

#[test]
fn without_the_memory_a_gait_seen_to_collide_is_chosen_again() {
    let forgetful = Planner::new(
        Maze::paper(),
        PlannerConfig {
            remember_collisions: false,
            ..PlannerConfig::default()
        },
    )
    .unwrap();
    let pose = Pose::new(5.0, 0.0, 0.0);
    let table = [[4.0, 0.0], [3.0, 0.0]];
    let hints = planner_proc::Hints {
        turns: None,
        known_collisions: &[0],
        variances: None,
    };
    assert_eq!(planner().choose_with(pose, &table, &hints).unwrap().gait, 1);
    let choice = forgetful.choose_with(pose, &table, &hints).unwrap();
    assert_eq!(choice.gait, 0);
    assert!(!choice.collides);
}

#[test]
fn the_papers_planner_tests_chords_and_forgets_collisions() {
    let paper = Planner::new(Maze::paper(), PlannerConfig::paper()).unwrap();
    let pose = Pose::new(5.0, 1.2, 0.0);
    let table = [[4.0, 0.0], [3.0, 0.0]];
    // The curving gait that colearn's planner refuses (see the arc test
    // above), and a gait seen to collide: both taken as the paper would.
    let hints = planner_proc::Hints {
        turns: Some(&[-100f64.to_radians(), 0.0]),
        known_collisions: &[0],
        variances: None,
    };
    assert_eq!(planner().choose_with(pose, &table, &hints).unwrap().gait, 1);
    let choice = paper.choose_with(pose, &table, &hints).unwrap();
    assert_eq!(choice.gait, 0);
    assert!(!choice.collides);
}

#[test]
fn a_gait_whose_mean_clears_a_wall_but_whose_spread_does_not_is_avoided_by_the_risk_planner() {
    let risk = Planner::new(Maze::paper(), PlannerConfig::risk()).unwrap();
    // Along the first tunnel, 0.65 m from its upper wall (y = 2.5): 0.24
    // more than the robot's radius.
    let pose = Pose::new(5.0, 1.85, 0.0);
    let (_, clearance) = Maze::paper().nearest_wall(pose.position()).unwrap();
    assert!((clearance - 0.65).abs() < 1e-9, "{clearance}");
    // Gait 0 goes further but the model is unsure of its sideways drift
    // (sigma 0.55 m); gait 1 is shorter and sure.
    let table = [[4.0, 0.0], [3.5, 0.0]];
    let variances = [[0.0, 0.3], [1e-4, 1e-4]];
    let hints = planner_proc::Hints {
        turns: Some(&[0.0, 0.0]),
        known_collisions: &[],
        variances: Some(&variances),
    };
    let mean = planner().choose_with(pose, &table, &hints).unwrap();
    assert_eq!(mean.gait, 0, "the mean planner takes the further gait");
    assert!(!mean.collides, "whose mean path clears the wall");
    assert_eq!(mean.collision_probability, 0.0);
    let careful = risk.choose_with(pose, &table, &hints).unwrap();
    assert_eq!(careful.gait, 1, "the risk planner the sure one");
    assert!(careful.collision_probability < 1e-9, "{careful:?}");
    // Gait 0's term: about Phi(-0.24 / 0.55), charged k times.
    let alone = planner_proc::Hints {
        turns: Some(&[0.0]),
        known_collisions: &[],
        variances: Some(&variances[..1]),
    };
    let e = risk.choose_with(pose, &table[..1], &alone).unwrap();
    assert!(
        (0.25..0.4).contains(&e.collision_probability),
        "{}",
        e.collision_probability
    );
}

#[test]
fn with_no_variance_the_risk_planner_is_the_mean_planner() {
    use rand::{Rng, SeedableRng};
    let risk = Planner::new(Maze::paper(), PlannerConfig::risk()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for _ in 0..200 {
        let pose = Pose::new(
            rng.random_range(1.0..20.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-PI..PI),
        );
        let table: Vec<[f64; 2]> = (0..20)
            .map(|_| [rng.random_range(-4.0..4.0), rng.random_range(-4.0..4.0)])
            .collect();
        let turns: Vec<f64> = (0..20).map(|_| rng.random_range(-1.0..1.0)).collect();
        let zeros = vec![[0.0; 2]; 20];
        let hints = planner_proc::Hints {
            turns: Some(&turns),
            known_collisions: &[],
            variances: Some(&zeros),
        };
        let a = planner().choose_with(pose, &table, &hints);
        let b = risk.choose_with(pose, &table, &hints);
        assert_eq!(a, b, "{pose:?}");
    }
}

#[test]
fn the_risk_planner_refuses_a_table_without_variances() {
    let risk = Planner::new(Maze::paper(), PlannerConfig::risk()).unwrap();
    let pose = Pose::new(5.0, 0.0, 0.0);
    let table = [[4.0, 0.0], [3.0, 0.0]];
    let e = risk.choose(pose, &table).unwrap_err();
    assert_eq!(
        e,
        PlanError::NoVariances {
            given: 0,
            predictions: 2
        }
    );
    assert!(e.to_string().contains("variance"), "{e}");
    let short = [[0.1, 0.1]];
    let hints = planner_proc::Hints {
        variances: Some(&short),
        ..planner_proc::Hints::default()
    };
    assert!(matches!(
        risk.choose_with(pose, &table, &hints),
        Err(PlanError::NoVariances { given: 1, .. })
    ));
}
