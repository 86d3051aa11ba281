//! The Fig. 12 maze: dimensions, effective distance, clearance, collision,
//! free space, exit and start poses.

use approx::assert_abs_diff_eq;
use maze::{
    EXIT_EFFECTIVE_DISTANCE, FIRST_TUNNEL_WIDTH, FIRST_TURN_EFFECTIVE_DISTANCE, Maze, MazeError,
    MazeSpec, Point, Rect, START_AREA_HEIGHT, START_AREA_WIDTH, TUNNEL_WIDTH,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The paper's robot radius (Sec. V-E); the maze itself does not know it.
const R: f64 = 0.41;

fn p(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

#[test]
fn paper_spec_is_valid_and_path_length_matches() {
    assert!(Maze::new(Maze::paper_spec()).is_ok());
    let m = Maze::paper();
    assert_abs_diff_eq!(m.exit_distance(), 55.386, epsilon = 1e-3);
    assert_abs_diff_eq!(m.exit_distance(), EXIT_EFFECTIVE_DISTANCE, epsilon = 1e-9);
    assert_eq!(m.walls().len(), 7);
    // The first turn is the second path vertex.
    assert_abs_diff_eq!(
        m.path().arc_length_at_vertex(1).unwrap(),
        FIRST_TURN_EFFECTIVE_DISTANCE,
        epsilon = 1e-12
    );
}

#[test]
fn dimensions_match_fig12() {
    let m = Maze::paper();
    let a = m.start_area();
    assert_abs_diff_eq!(a.width(), START_AREA_WIDTH);
    assert_abs_diff_eq!(a.height(), START_AREA_HEIGHT);
    // Path starts in the start area, at its centre.
    assert_eq!(m.path().points()[0], a.centre());
    // First arm: a point on the path before the turn sees walls 2.5 above and below.
    assert_abs_diff_eq!(m.clearance(p(10.0, 0.0)), FIRST_TUNNEL_WIDTH / 2.0);
    // Connector and return arm: 1.25 either side of the path.
    assert_abs_diff_eq!(
        m.clearance(p(20.0, 8.0)),
        TUNNEL_WIDTH / 2.0,
        epsilon = 1e-12
    );
    assert_abs_diff_eq!(
        m.clearance(p(10.0, 15.386)),
        TUNNEL_WIDTH / 2.0,
        epsilon = 1e-9
    );
    // Widths measured across the corridors.
    let across = |x: f64, y0: f64, y1: f64| {
        let lo = (0..=10000)
            .map(|i| y0 + (y1 - y0) * f64::from(i) / 10000.0)
            .filter(|&y| m.is_free(p(x, y)))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
                (a.min(y), b.max(y))
            });
        lo.1 - lo.0
    };
    assert_abs_diff_eq!(across(10.0, -5.0, 5.0), 5.0, epsilon = 3e-3);
    assert_abs_diff_eq!(across(10.0, 12.0, 18.0), 2.5, epsilon = 3e-3);
}

#[test]
fn every_path_point_is_free_and_clear() {
    let m = Maze::paper();
    let len = m.exit_distance();
    for i in 0..=1000 {
        let s = len * f64::from(i) / 1000.0;
        let q = m.path().point_at(s);
        if i < 1000 {
            assert!(m.is_free(q), "path point at {s} not free");
        }
        assert!(m.clearance(q) >= TUNNEL_WIDTH / 2.0 - 1e-9, "at {s}");
        assert!(!m.point_collides(q, R));
    }
}

#[test]
fn effective_distance_is_monotone_along_the_path() {
    let m = Maze::paper();
    let len = m.exit_distance();
    let mut last = -1.0;
    for i in 0..=5000 {
        let s = len * f64::from(i) / 5000.0;
        let e = m.effective_distance(m.path().point_at(s));
        assert!(e >= last, "not monotone at {s}: {e} < {last}");
        assert_abs_diff_eq!(e, s, epsilon = 1e-9);
        last = e;
    }
}

#[test]
fn effective_distance_of_off_path_points() {
    let m = Maze::paper();
    // Lateral offset does not change progress.
    assert_abs_diff_eq!(m.effective_distance(p(7.0, 2.0)), 7.0, epsilon = 1e-12);
    assert_abs_diff_eq!(m.effective_distance(p(7.0, -2.0)), 7.0, epsilon = 1e-12);
    // Behind the start: 0.
    assert_eq!(m.effective_distance(p(-1.0, 0.3)), 0.0);
    // In the first arm near the turn, upper side: projects onto the connector.
    assert_abs_diff_eq!(m.effective_distance(p(19.5, 2.0)), 22.0, epsilon = 1e-12);
    // Past the exit: the exit's value.
    assert_abs_diff_eq!(m.effective_distance(p(-0.5, 15.0)), m.exit_distance());
    // Return arm.
    assert_abs_diff_eq!(
        m.effective_distance(p(5.0, 15.0)),
        m.exit_distance() - 5.0,
        epsilon = 1e-9
    );
}

#[test]
fn clearance_on_known_points() {
    let m = Maze::paper();
    assert_abs_diff_eq!(m.clearance(p(0.0, 0.0)), 1.5); // back wall at x = -1.5
    assert_abs_diff_eq!(m.clearance(p(10.0, 2.0)), 0.5);
    assert_abs_diff_eq!(m.clearance(p(21.0, -2.0)), 0.25);
    // Below and right of the inner corner (18.75, 2.5): the corner is nearest.
    assert_abs_diff_eq!(m.clearance(p(19.05, 2.1)), 0.5, epsilon = 1e-12);
    // Beyond the exit the nearest walls are the ends of the return arm.
    assert_abs_diff_eq!(m.clearance(p(-0.3, 14.136 - 0.4)), 0.5, epsilon = 1e-9);
    assert!(m.point_collides(p(10.0, 2.2), R));
    assert!(!m.point_collides(p(10.0, 2.0), R));
    assert!(m.point_collides(p(10.0, 2.5), 0.0)); // touching always collides
}

#[test]
fn segment_collision() {
    let m = Maze::paper();
    // Along the first arm centre: safe.
    assert!(!m.segment_collides(p(0.0, 0.0), p(15.0, 0.0), R));
    // Straight through the top wall of the first arm: both ends far from walls
    // would not matter, the crossing is caught.
    assert!(m.segment_collides(p(10.0, 1.0), p(10.0, 8.0), R));
    // Ending too close to the wall.
    assert!(m.segment_collides(p(5.0, 1.5), p(9.0, 2.3), R));
    assert_abs_diff_eq!(
        m.segment_clearance(p(5.0, 1.0), p(9.0, 2.0)),
        0.5,
        epsilon = 1e-12
    );
}

#[test]
fn segment_past_a_wall_corner() {
    let m = Maze::paper();
    // The inner corner of the first turn is (18.75, 2.5). A move from the first
    // arm up into the connector, cutting the corner: both ends are well clear
    // and samples at its ends and middle are clear, but it passes 0.3 from the
    // corner.
    let d = 0.3 / 2f64.sqrt(); // offset along the normal (1, -1)/sqrt(2)
    let c = p(18.75 + d, 2.5 - d); // closest point, 0.3 from the corner
    let dir = p(1.0, 1.0) * (1.0 / 2f64.sqrt());
    let a = c - dir * 2.0;
    let b = c + dir * 2.0;
    assert!(m.clearance(a) > 0.8 && m.clearance(b) > 0.8);
    assert_abs_diff_eq!(m.segment_clearance(a, b), 0.3, epsilon = 1e-12);
    assert!(m.segment_collides(a, b, R));
    // Shift the closest point to 1/4 of the way so no end or mid sample is near.
    let a2 = c - dir * 0.7;
    let b2 = c + dir * 2.1;
    for t in [0.0, 0.5, 1.0] {
        let q = a2 + (b2 - a2) * t;
        assert!(m.clearance(q) >= R, "sample {t} should be clear");
    }
    assert!(m.segment_collides(a2, b2, R));
    // The same move 0.5 from the corner is safe.
    let d5 = 0.5 / 2f64.sqrt();
    let c5 = p(18.75 + d5, 2.5 - d5);
    assert!(!m.segment_collides(c5 - dir * 2.0, c5 + dir * 2.0, R));
    assert_abs_diff_eq!(
        m.segment_clearance(c5 - dir * 2.0, c5 + dir * 2.0),
        0.5,
        epsilon = 1e-12
    );
}

#[test]
fn trajectory_collision() {
    let m = Maze::paper();
    let safe = [p(0.0, 0.0), p(1.0, 0.5), p(2.0, -0.5), p(3.0, 0.0)];
    assert_eq!(m.first_collision(safe, R), None);
    let bad = [p(0.0, 0.0), p(1.0, 0.5), p(2.0, 2.3), p(3.0, 0.0)];
    assert_eq!(m.first_collision(bad, R), Some(2));
    assert!(m.trajectory_collides(bad, R));
    // A first point already too close.
    assert_eq!(m.first_collision([p(10.0, 2.4)], R), Some(0));
    assert_eq!(m.first_collision(std::iter::empty(), R), None);
}

#[test]
fn free_space() {
    let m = Maze::paper();
    assert!(m.is_free(p(0.0, 0.0)));
    assert!(m.is_free(p(20.0, 10.0)));
    assert!(m.is_free(p(5.0, 15.0)));
    assert!(!m.is_free(p(10.0, 8.0))); // solid block between the arms
    assert!(!m.is_free(p(-2.0, 0.0))); // behind the back wall
    assert!(!m.is_free(p(-0.5, 15.0))); // past the exit
    assert!(!m.is_free(p(10.0, 2.5))); // on a wall
    assert!(!m.is_free(p(f64::NAN, 0.0)));
}

#[test]
fn exit_test() {
    let m = Maze::paper();
    assert!(!m.reached_exit(p(0.5, 15.386)));
    assert!(m.reached_exit(p(0.0, 15.386)));
    assert!(m.reached_exit(p(-0.5, 15.0)));
    assert!(!m.reached_exit(p(0.0, 0.0)));
    assert!(m.crosses_exit(p(1.0, 15.0), p(-1.0, 15.5)));
    assert!(!m.crosses_exit(p(3.0, 15.0), p(1.0, 15.5)));
    // A move along the return arm that crosses the exit line does not collide.
    assert!(!m.segment_collides(p(2.0, 15.386), p(-2.0, 15.386), R));
}

#[test]
fn start_sampler_stays_inside_and_is_deterministic() {
    let m = Maze::paper();
    let a = m.start_area();
    let poses: Vec<_> = m.start_sampler(7).take(2000).collect();
    for q in &poses {
        assert!(a.contains(q.position()), "{q:?}");
        assert!(m.is_free(q.position()));
        assert!(q.theta > -std::f64::consts::PI && q.theta <= std::f64::consts::PI);
    }
    let again: Vec<_> = m.start_sampler(7).take(2000).collect();
    assert_eq!(poses, again);
    let other: Vec<_> = m.start_sampler(8).take(2000).collect();
    assert_ne!(poses, other);
    // Heading spread: mean ~ 0, std ~ 30 deg.
    let n = poses.len() as f64;
    let mean = poses.iter().map(|q| q.theta).sum::<f64>() / n;
    let std = (poses.iter().map(|q| (q.theta - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!(mean.abs() < 0.05, "mean {mean}");
    assert!(
        (std.to_degrees() - 30.0).abs() < 2.0,
        "std {}",
        std.to_degrees()
    );
    // Positions spread over the area.
    let xs = poses.iter().map(|q| q.x);
    let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
        (l.min(x), h.max(x))
    });
    assert!(lo < -0.45 && hi > 0.45);
    // The generic sampler with a caller's RNG is deterministic too.
    let mut r1 = ChaCha8Rng::seed_from_u64(3);
    let mut r2 = ChaCha8Rng::seed_from_u64(3);
    assert_eq!(m.sample_start(&mut r1), m.sample_start(&mut r2));
}

#[test]
fn bad_specs_are_rejected() {
    let good = Maze::paper_spec();
    let mut s = good.clone();
    s.path.truncate(1);
    assert_eq!(Maze::new(s).unwrap_err(), MazeError::PathTooShort(1));
    let mut s = good.clone();
    s.exit_edge = 8;
    assert!(matches!(
        Maze::new(s),
        Err(MazeError::ExitEdgeOutOfRange { .. })
    ));
    let mut s = good.clone();
    s.boundary[2].x = f64::NAN;
    assert!(matches!(Maze::new(s), Err(MazeError::NonFinite(_))));
    let mut s = good.clone();
    s.start_area = Rect::new(p(-2.0, -1.0), p(0.0, 1.0)); // crosses the back wall
    assert_eq!(Maze::new(s).unwrap_err(), MazeError::BadStartArea);
    let mut s = good.clone();
    s.path.pop(); // now ends at the second turn
    assert!(matches!(Maze::new(s), Err(MazeError::PathEndNotOnExit(_))));
    let mut s = good.clone();
    s.path[0] = p(3.0, 0.0);
    assert_eq!(
        Maze::new(s).unwrap_err(),
        MazeError::PathStartOutsideStartArea
    );
    let mut s = good;
    s.path.insert(1, p(0.0, 0.0));
    assert!(matches!(Maze::new(s), Err(MazeError::DegenerateSegment(_))));
}

#[test]
fn spec_round_trips_through_serde() {
    // Encoded (postcard, as the pipeline's files and messages are) and
    // decoded, the spec is the same, to the bit, and builds the same maze.
    let spec: MazeSpec = Maze::paper_spec();
    let bytes = postcard::to_allocvec(&spec).unwrap();
    let decoded: MazeSpec = postcard::from_bytes(&bytes).unwrap();
    assert_eq!(decoded, spec);
    assert_eq!(Maze::new(decoded).unwrap(), Maze::paper());
    // A truncated encoding is an error, not a different maze.
    assert!(postcard::from_bytes::<MazeSpec>(&bytes[..bytes.len() - 1]).is_err());
}
