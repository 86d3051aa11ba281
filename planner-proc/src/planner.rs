//! Scoring every gait's predicted next position (Eq. 56-57) and choosing one.

use crate::arc::{STRAIGHT_TURN, arc_polyline};
use crate::penalty::Penalty;
use crate::risk::{self, PathUncertainty};
use maze::{Maze, Point, Pose};
use serde::{Deserialize, Serialize};

/// Collision weight `k` of Eq. 56 (Sec. V-E: "set to 100").
pub const COLLISION_WEIGHT: f64 = 100.0;

/// Predictions longer than this are treated as unusable, like NaN: no gait
/// moves that far (the repertoire spans +-4.8 per step, Sec. V-B), and it keeps
/// the geometry far from overflow.
pub const MAX_PREDICTION_NORM: f64 = 1e6;

/// Planner parameters; [`Default`] is the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlannerConfig {
    /// Robot radius: closer than this to a wall is a collision
    /// ([`maze::PAPER_ROBOT_RADIUS`], 0.41, Sec. V-E).
    pub robot_radius: f64,
    /// `k` in Eq. 56 (100).
    pub collision_weight: f64,
    /// The clearance penalty (Eq. 59).
    pub penalty: Penalty,
    /// This project's two departures from the paper (`src/arc.rs`): each
    /// gait's path tested as the arc of its predicted turn (else the straight
    /// chord to its predicted end), and a gait seen to collide from the
    /// current pose counted as colliding. Off: the paper's planner.
    pub departures: bool,
    /// With `departures`, whether a gait seen to collide from the current
    /// pose counts as colliding (the second departure). Off with
    /// `departures` on: the arcs alone, the ablation that decides the
    /// memory offline (`docs/method.md` item 12 (b)).
    #[serde(default = "remembers_collisions")]
    pub remember_collisions: bool,
    /// The collision term in expectation over the predicted outcome
    /// ([`crate::risk`]): each gait's path perturbed by the table's
    /// variances, `k` times its probability of coming within the radius
    /// of a wall, instead of `k` times whether the mean path does. Needs a
    /// table with the model's variances ([`Hints::variances`]). Off: the
    /// means only, as the paper.
    #[serde(default)]
    pub risk: bool,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            robot_radius: maze::PAPER_ROBOT_RADIUS,
            collision_weight: COLLISION_WEIGHT,
            penalty: Penalty::PAPER,
            departures: true,
            remember_collisions: true,
            risk: false,
        }
    }
}

/// [`PlannerConfig::remember_collisions`]'s default, for configurations
/// written before the field existed.
fn remembers_collisions() -> bool {
    true
}

impl PlannerConfig {
    /// The paper's planner: chords, no memory of collisions (the ablation
    /// of the departures).
    pub fn paper() -> Self {
        Self {
            departures: false,
            ..Self::default()
        }
    }

    /// This project's planner with the collision term in expectation over
    /// the predicted outcome (`--planner risk`, [`crate::risk`]).
    pub fn risk() -> Self {
        Self {
            risk: true,
            ..Self::default()
        }
    }
}

/// Why the planner could not answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The configuration is not usable.
    #[error("invalid planner config: {0}")]
    BadConfig(&'static str),
    /// The robot pose has a NaN or infinite component.
    #[error("robot pose is not finite: {0:?}")]
    BadPose(Pose),
    /// The prediction table has no entries.
    #[error("prediction table is empty")]
    EmptyTable,
    /// Every entry was NaN/infinite (or scored non-finite).
    #[error("none of the {total} predictions is usable")]
    NoUsablePrediction {
        /// Number of entries in the table.
        total: usize,
    },
    /// The observed outcome has a NaN or infinite value.
    #[error("observed outcome is not finite")]
    BadObservation,
    /// The turns given to [`Planner::choose_along_arcs`] do not match the table.
    #[error("{turns} turns for {predictions} predictions")]
    TurnsLength {
        /// Turns given.
        turns: usize,
        /// Predictions given.
        predictions: usize,
    },
    /// The risk planner was given no variances, or not one pair per gait.
    #[error(
        "the risk planner needs the model's variance of every prediction: {given} given for {predictions} predictions (a learner without a predictive distribution, such as none, cannot feed it)"
    )]
    NoVariances {
        /// Variances given (0: none, or a table whose variances are not the model's).
        given: usize,
        /// Predictions given.
        predictions: usize,
    },
}

/// One gait's evaluation by Eq. 56.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// The objective G.
    pub score: f64,
    /// Predicted next position (Eq. 57).
    pub predicted: Point,
    /// heading(ŝ'): effective distance of the predicted position.
    pub heading: f64,
    /// Clearance of the predicted position.
    pub clearance: f64,
    /// The straight move s -> ŝ' collides.
    pub collides: bool,
    /// The collision term's factor: 1 or 0 by the mean path (as
    /// `collides`), or with [`PlannerConfig::risk`] the probability that the
    /// perturbed path comes within the radius of a wall.
    pub collision_probability: f64,
}

/// The planner's answer for one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    /// Index of the chosen gait in the prediction table.
    pub gait: usize,
    /// Its score G (Eq. 56).
    pub score: f64,
    /// Its predicted next position (Eq. 57).
    pub predicted: Point,
    /// Whether the predicted move collides (only when every usable gait does).
    pub collides: bool,
    /// Its collision term's factor ([`Evaluation::collision_probability`]).
    pub collision_probability: f64,
    /// Effective distance of the predicted position.
    pub heading: f64,
    /// Clearance of the predicted position.
    pub clearance: f64,
    /// Number of entries skipped as unusable (NaN, infinite, or longer than
    /// [`MAX_PREDICTION_NORM`]).
    pub skipped: usize,
    /// The first skipped entry, if any.
    pub first_skipped: Option<usize>,
}

/// What a planner may know beyond the predicted displacements.
#[derive(Debug, Clone, Copy, Default)]
pub struct Hints<'a> {
    /// Predicted turn of each gait's path (radians), or `None` for straight moves.
    pub turns: Option<&'a [f64]>,
    /// Gaits seen to collide from the current pose.
    pub known_collisions: &'a [usize],
    /// The model's variance of each gait's predicted (dx, dy), robot frame
    /// (the table's `var_dx`, `var_dy`), or `None` if the table has none.
    /// Read only by the risk planner, which refuses `None`.
    pub variances: Option<&'a [[f64; 2]]>,
}

/// The gait chooser of Sec. V-E, a dynamic-window-like planner. It reads only a
/// prediction table (displacement of each gait in the robot frame) and the
/// robot pose.
#[derive(Debug, Clone)]
pub struct Planner {
    maze: Maze,
    config: PlannerConfig,
}

/// One gait's fate in [`Planner::choose`].
#[derive(Debug, Clone, Copy)]
enum Eval {
    /// NaN, infinite or too long.
    Unusable,
    /// Cannot beat the best so far.
    Pruned,
    /// Fully evaluated.
    Scored(Evaluation),
}

/// The pose, prepared once per step.
#[derive(Debug, Clone, Copy)]
struct Frame {
    s: Point,
    sin: f64,
    cos: f64,
    /// Square of (clearance of the current position minus the radius), or
    /// -1 if that is not positive: a move shorter than it cannot collide.
    free_reach_sq: f64,
}

impl Planner {
    /// A planner for `maze` with `config`.
    pub fn new(maze: Maze, config: PlannerConfig) -> Result<Self, PlanError> {
        if !(config.robot_radius.is_finite() && config.robot_radius >= 0.0) {
            return Err(PlanError::BadConfig("robot_radius must be finite and >= 0"));
        }
        if !(config.collision_weight.is_finite() && config.collision_weight >= 0.0) {
            return Err(PlanError::BadConfig(
                "collision_weight must be finite and >= 0",
            ));
        }
        if !config.penalty.is_valid() {
            return Err(PlanError::BadConfig(
                "penalty must be finite with scale >= 0 and knee > offset",
            ));
        }
        Ok(Self { maze, config })
    }

    /// The maze.
    #[must_use]
    pub fn maze(&self) -> &Maze {
        &self.maze
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// Eq. 57: the position reached from `pose` by a displacement `(dx, dy)` in
    /// the robot frame: `s + R(theta) (dx, dy)`.
    #[must_use]
    pub fn predict_position(pose: Pose, displacement: [f64; 2]) -> Point {
        pose.to_world(Point::from(displacement))
    }

    fn frame(&self, pose: Pose) -> Result<Frame, PlanError> {
        if !pose.is_finite() {
            return Err(PlanError::BadPose(pose));
        }
        let s = pose.position();
        let (sin, cos) = pose.theta.sin_cos();
        let reach = self.maze.clearance(s) - self.config.robot_radius;
        Ok(Frame {
            s,
            sin,
            cos,
            free_reach_sq: if reach > 0.0 { reach * reach } else { -1.0 },
        })
    }

    /// Evaluate `d` in frame `f`. With `bar` = the best score so far, a gait
    /// that cannot score strictly above it is `Pruned` before the expensive
    /// parts: the penalty and the collision term are never negative, so
    /// `G <= heading` and `G <= heading - penalty`. Pass `-inf` to evaluate fully.
    fn evaluate_in(
        &self,
        f: &Frame,
        d: [f64; 2],
        turn: f64,
        known_collision: bool,
        variance: Option<[f64; 2]>,
        bar: f64,
    ) -> Eval {
        let local = Point::from(d);
        let len_sq = local.norm_sq(); // NaN or infinite if a component is
        if len_sq.is_nan() || len_sq > MAX_PREDICTION_NORM * MAX_PREDICTION_NORM {
            return Eval::Unusable;
        }
        let predicted = f.s + local.rotated_sc(f.sin, f.cos);
        let heading = self.maze.effective_distance(predicted);
        if heading <= bar {
            return Eval::Pruned;
        }
        let clearance = self.maze.clearance(predicted);
        let without_collision = heading - self.config.penalty.value(clearance);
        if without_collision <= bar {
            return Eval::Pruned;
        }
        let r = self.config.robot_radius;
        let collides = if known_collision || clearance <= 0.0 || clearance < r {
            true
        } else if len_sq < f.free_reach_sq {
            // Every point of the move is within |d| of s, so at least
            // clearance(s) - |d| > r from any wall.
            false
        } else if turn.is_nan() || turn.abs() <= STRAIGHT_TURN {
            // Straight (or an unusable turn, treated as straight).
            self.maze.segment_collides(f.s, predicted, r)
        } else {
            let arc = arc_polyline(local, turn);
            arc.windows(2).any(|w| {
                let a = f.s + w[0].rotated_sc(f.sin, f.cos);
                let b = f.s + w[1].rotated_sc(f.sin, f.cos);
                self.maze.segment_collides(a, b, r)
            })
        };
        let collision_probability = match variance {
            _ if collides => 1.0,
            None => 0.0,
            Some(variance) => risk::collision_probability(
                &self.maze,
                &PathUncertainty {
                    start: f.s,
                    sin: f.sin,
                    cos: f.cos,
                    local: d,
                    turn,
                    variance,
                    free_reach: if f.free_reach_sq > 0.0 {
                        f.free_reach_sq.sqrt() - len_sq.sqrt()
                    } else {
                        0.0
                    },
                },
                r,
            ),
        };
        let score = if collision_probability > 0.0 {
            without_collision - self.config.collision_weight * collision_probability
        } else {
            without_collision
        };
        if !score.is_finite() {
            // Not reachable for bounded finite predictions; kept as a guard.
            return Eval::Unusable;
        }
        Eval::Scored(Evaluation {
            score,
            predicted,
            heading,
            clearance,
            collides,
            collision_probability,
        })
    }

    /// Evaluate one gait's predicted displacement from `pose` by Eq. 56
    /// (`None` if the prediction is unusable: NaN, infinite, or longer than
    /// [`MAX_PREDICTION_NORM`]).
    pub fn evaluate(
        &self,
        pose: Pose,
        displacement: [f64; 2],
    ) -> Result<Option<Evaluation>, PlanError> {
        let f = self.frame(pose)?;
        Ok(
            match self.evaluate_in(&f, displacement, 0.0, false, None, f64::NEG_INFINITY) {
                Eval::Scored(e) => Some(e),
                Eval::Unusable | Eval::Pruned => None,
            },
        )
    }

    /// Choose the gait with the highest G (Eq. 56) from `predictions[i]` =
    /// predicted `(dx, dy)` of gait `i` in the robot frame. Ties go to the
    /// lowest index. Unusable entries (NaN, infinite, or longer than
    /// [`MAX_PREDICTION_NORM`]) are skipped and counted; a usable entry always
    /// scores finite, so the count does not depend on pruning.
    /// Allocation-free; the straight move `s -> ŝ'` stands in for the unknown
    /// trajectory in the collision term.
    /// The risk planner refuses it ([`PlanError::NoVariances`]): use
    /// [`Planner::choose_with`].
    pub fn choose(&self, pose: Pose, predictions: &[[f64; 2]]) -> Result<Choice, PlanError> {
        self.choose_with(pose, predictions, &Hints::default())
    }

    /// [`Planner::choose`] with each gait's predicted path an arc turning by
    /// `turns[i]` radians over the execution (see [`crate::arc`]) instead of
    /// the straight move, in the collision term. `turns` must be as long as
    /// `predictions`.
    pub fn choose_along_arcs(
        &self,
        pose: Pose,
        predictions: &[[f64; 2]],
        turns: &[f64],
    ) -> Result<Choice, PlanError> {
        self.choose_with(
            pose,
            predictions,
            &Hints {
                turns: Some(turns),
                ..Hints::default()
            },
        )
    }

    /// [`Planner::choose`] with what else is known about the moves: each
    /// gait's predicted turn, and the gaits already seen to collide from this
    /// very pose (the robot was returned here), whose collision term is then
    /// 1 by observation rather than by prediction.
    pub fn choose_with(
        &self,
        pose: Pose,
        predictions: &[[f64; 2]],
        hints: &Hints<'_>,
    ) -> Result<Choice, PlanError> {
        if let Some(turns) = hints.turns
            && turns.len() != predictions.len()
        {
            return Err(PlanError::TurnsLength {
                turns: turns.len(),
                predictions: predictions.len(),
            });
        }
        if self.config.risk {
            let given = hints.variances.map_or(0, <[_]>::len);
            if given != predictions.len() {
                return Err(PlanError::NoVariances {
                    given,
                    predictions: predictions.len(),
                });
            }
        }
        self.choose_inner(pose, predictions, hints)
    }

    fn choose_inner(
        &self,
        pose: Pose,
        predictions: &[[f64; 2]],
        hints: &Hints<'_>,
    ) -> Result<Choice, PlanError> {
        let f = self.frame(pose)?;
        if predictions.is_empty() {
            return Err(PlanError::EmptyTable);
        }
        let mut best: Option<(usize, Evaluation)> = None;
        let mut skipped = 0;
        let mut first_skipped = None;
        for (i, &d) in predictions.iter().enumerate() {
            let bar = best.map_or(f64::NEG_INFINITY, |(_, b)| b.score);
            let turn = if self.config.departures {
                hints.turns.map_or(0.0, |t| t[i])
            } else {
                0.0
            };
            let known = self.config.departures
                && self.config.remember_collisions
                && hints.known_collisions.contains(&i);
            let variance = if self.config.risk {
                hints.variances.map(|v| v[i])
            } else {
                None
            };
            match self.evaluate_in(&f, d, turn, known, variance, bar) {
                // Strictly above the bar: ties keep the lower index.
                Eval::Scored(e) if e.score > bar => best = Some((i, e)),
                Eval::Scored(_) | Eval::Pruned => {}
                Eval::Unusable => {
                    skipped += 1;
                    first_skipped.get_or_insert(i);
                }
            }
        }
        let (gait, e) = best.ok_or(PlanError::NoUsablePrediction {
            total: predictions.len(),
        })?;
        Ok(Choice {
            gait,
            score: e.score,
            predicted: e.predicted,
            collides: e.collides,
            collision_probability: e.collision_probability,
            heading: e.heading,
            clearance: e.clearance,
            skipped,
            first_skipped,
        })
    }
}
