//! The predicted path of a gait as a circular arc, for the collision term.
//!
//! The paper's planner tests the transition `s -> ŝ'` (Eq. 56) and gives no
//! path shape. The Ant's gaits turn a lot, though (a quick repertoire's
//! median turn over an execution is in `docs/measurements.md`), and an arc's
//! bulge from its chord is about `L tau / 8`: 0.5 m for a 4 m step turning
//! 60 deg, as much as a fifth of the 2.5 m tunnel. A planner that knows a
//! gait's turn tests the arc with that turn through `s` and `ŝ'` instead of
//! the chord.

use maze::Point;

/// Pieces of the polyline that stands in for an arc.
pub const ARC_PIECES: usize = 8;
/// Turns are clamped to this magnitude (radians, just under pi): beyond it the
/// arc through the two ends would loop back, and every point of an arc turning
/// at most pi stays within the chord length of its start (which the planner's
/// quick no-collision test relies on).
pub const MAX_TURN: f64 = 3.0;
/// Below this turn (radians) the arc is the chord.
pub const STRAIGHT_TURN: f64 = 1e-3;

/// `sin(x) / x`, 1 at 0.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-8 { 1.0 } else { x.sin() / x }
}

/// The point at fraction `u` in [0, 1] of the arc from the origin to `chord`
/// that turns by `turn` radians (positive anticlockwise).
pub fn arc_point(chord: Point, turn: f64, u: f64) -> Point {
    let turn = turn.clamp(-MAX_TURN, MAX_TURN);
    let length = chord.norm();
    let direction = chord.y.atan2(chord.x);
    // Arc length S with chord L: L = S sinc(turn / 2).
    let arc_length = length / sinc(turn / 2.0);
    let heading = direction - turn / 2.0 + turn * u / 2.0;
    let r = arc_length * u * sinc(turn * u / 2.0);
    Point::new(r * heading.cos(), r * heading.sin())
}

/// [`ARC_PIECES`] + 1 points from the origin to `chord` along the arc.
pub fn arc_polyline(chord: Point, turn: f64) -> [Point; ARC_PIECES + 1] {
    std::array::from_fn(|k| {
        if k == ARC_PIECES {
            chord
        } else {
            arc_point(chord, turn, k as f64 / ARC_PIECES as f64)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_arc_ends_on_the_chord_and_bulges_to_the_outside() {
        let chord = Point::new(4.0, 0.0);
        for turn in [-2.5, -1.0, -0.01, 0.0, 0.3, 1.0, 2.9] {
            let end = arc_point(chord, turn, 1.0);
            assert!(
                (end.x - 4.0).abs() < 1e-9 && end.y.abs() < 1e-9,
                "{turn}: {end:?}"
            );
            let start = arc_point(chord, turn, 0.0);
            assert!(start.norm() < 1e-12);
        }
        // Turning left (anticlockwise) the path starts to the right of the chord.
        let mid = arc_point(chord, 1.0, 0.5);
        assert!(mid.y < 0.0);
        // Bulge of a circular arc: R (1 - cos(turn / 2)), R = L / (2 sin(turn / 2)).
        let turn: f64 = 1.0;
        let radius = 4.0 / (2.0 * (turn / 2.0).sin());
        assert!((mid.y.abs() - radius * (1.0 - (turn / 2.0).cos())).abs() < 1e-9);
        assert!((mid.x - 2.0).abs() < 1e-9);
        // Points of an arc turning at most pi stay within the chord length of the start.
        for k in 0..=ARC_PIECES {
            let p = arc_polyline(chord, 2.9)[k];
            assert!(p.norm() <= 4.0 + 1e-9);
        }
    }
}
