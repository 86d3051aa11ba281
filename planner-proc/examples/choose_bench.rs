//! How long one gait choice takes over a 753-gait table (the paper's
//! repertoire size) in the Fig. 12 maze, straight moves, along arcs, and
//! along arcs with the risk planner's collision term in expectation over
//! the model's variances (the same 0.05 m^2 for every gait: sigma 0.22 m,
//! what a mixture's table holds a few steps into an episode).
//!
//! `cargo run --release -p planner-proc --example choose_bench [-- CALLS]`
//!
//! Prints the mean time per call of each; CALLS (default 2000) choices are
//! timed after a warm-up of a tenth as many.

use std::hint::black_box;
use std::time::{Duration, Instant};

use planner_proc::{Hints, Maze, Planner, PlannerConfig, Pose};

/// Gaits of the paper's repertoire.
const GAITS: usize = 753;

/// Predicted displacements on a regular grid over [-4.8, 4.8]^2, the first
/// [`GAITS`] of a 28 x 28 grid.
fn grid_repertoire() -> Vec<[f64; 2]> {
    let n = 28;
    let f = |k: usize| -4.8 + 9.6 * (k as f64) / ((n - 1) as f64);
    let mut v: Vec<[f64; 2]> = (0..n)
        .flat_map(|i| (0..n).map(move |j| [f(i), f(j)]))
        .collect();
    v.truncate(GAITS);
    v
}

/// Mean time per call of `choose` over `calls` calls, after a warm-up.
fn time_per_call(calls: u32, mut choose: impl FnMut() -> usize) -> (Duration, usize) {
    let mut acc = 0;
    for _ in 0..calls / 10 {
        acc += black_box(choose());
    }
    let start = Instant::now();
    for _ in 0..calls {
        acc += black_box(choose());
    }
    (start.elapsed() / calls, acc)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let calls: u32 = match std::env::args().nth(1) {
        Some(n) => n.parse()?,
        None => 2000,
    };
    let calls = calls.max(1);
    let planner = Planner::new(Maze::paper(), PlannerConfig::default())?;
    let table = grid_repertoire();
    let turns: Vec<f64> = (0..table.len())
        .map(|g| (g as f64 / table.len() as f64 - 0.5) * 0.6)
        .collect();
    let pose = Pose::new(15.0, 0.5, 0.2);

    let (straight, a) = time_per_call(calls, || {
        planner
            .choose(black_box(pose), black_box(&table))
            .expect("a valid table")
            .gait
    });
    let (arcs, b) = time_per_call(calls, || {
        planner
            .choose_along_arcs(black_box(pose), black_box(&table), black_box(&turns))
            .expect("a valid table")
            .gait
    });
    let risk = Planner::new(Maze::paper(), PlannerConfig::risk())?;
    let variances = vec![[0.05, 0.05]; table.len()];
    let (risky, c) = time_per_call(calls, || {
        risk.choose_with(
            black_box(pose),
            black_box(&table),
            &Hints {
                turns: Some(black_box(&turns)),
                known_collisions: &[],
                variances: Some(black_box(&variances)),
            },
        )
        .expect("a valid table")
        .gait
    });
    println!("choose() over {} gaits: {straight:?} per call", table.len());
    println!(
        "choose_along_arcs() over {} gaits: {arcs:?} per call",
        table.len()
    );
    println!(
        "choose_with() risk along arcs over {} gaits: {risky:?} per call",
        table.len()
    );
    // The chosen gaits, summed: keeps the work observable.
    println!("({calls} calls each; checksum {})", a + b + c);
    Ok(())
}
