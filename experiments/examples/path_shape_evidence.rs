//! Which path does a gait sweep: the chord from its start to its end (the
//! paper's transition s -> s', Eq. 56-57) or the arc of its turn that the
//! planner tests (`planner_proc::arc`)? The offline evidence for
//! `docs/method.md` item 12 (a); its rule is written there, before the
//! first run. It reads the repertoire only, no maze.
//!
//! `cargo run --release -p experiments --example path_shape_evidence -- KEPT.rep [--seed S] [--threads N]`
//!
//! Every gait is executed once in the default environment (seeded), and its
//! trajectory, in its start frame, is compared with both paths from its
//! start to its end point: a path's deviation is the largest distance of a
//! trajectory point from it (the path as the planner's polyline of
//! `ARC_PIECES` pieces). Printed: the quantiles of both deviations over the
//! gaits, and the rule's verdict.

use dynamics::Repertoire;
use maze::{Point, Segment};
use offline::baseline::DEFAULT_ENVIRONMENT;
use offline::execution;
use planner_proc::arc::arc_polyline;

fn deviation(trajectory: &[dynamics::TrajectoryPoint], path: &[Point]) -> f64 {
    trajectory
        .iter()
        .map(|p| {
            let q = Point::new(p.x, p.y);
            path.windows(2)
                .map(|w| Segment { a: w[0], b: w[1] }.distance_sq_to_point(q))
                .fold(f64::INFINITY, f64::min)
                .sqrt()
        })
        .fold(0.0, f64::max)
}

fn quantiles(mut v: Vec<f64>, unit: &str) -> String {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!(
        "median {:.3} {unit}, 75% {:.3}, 90% {:.3}, max {:.3}",
        q(0.5),
        q(0.75),
        q(0.9),
        q(1.0)
    )
}

fn main() -> anyhow::Result<()> {
    let usage = "usage: path_shape_evidence KEPT.rep [--seed S] [--threads N]";
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or_else(|| anyhow::anyhow!(usage))?;
    let (mut seed, mut threads) = (1_u64, 2_usize);
    while let Some(flag) = args.next() {
        let value: u64 = args
            .next()
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| anyhow::anyhow!("{flag} needs a number\n{usage}"))?;
        match flag.as_str() {
            "--seed" => seed = value,
            "--threads" => threads = (value as usize).max(1),
            _ => anyhow::bail!("unknown option {flag}\n{usage}"),
        }
    }
    let kept = Repertoire::load(std::path::Path::new(&path))?;
    let gaits: Vec<usize> = (0..kept.len()).collect();
    eprintln!("executing {} gaits in the default environment", gaits.len());
    let deviations = parallel::map_ordered(
        &gaits,
        threads,
        || Ok(()),
        |(), _, &g| -> anyhow::Result<(f64, f64, f64)> {
            let s = offline::seeds::derive(seed, offline::seeds::Stage::Baseline, &[g as u64]);
            let (_, trajectory, turn) =
                execution::run_with_yaw(&kept.gaits()[g], g, &DEFAULT_ENVIRONMENT, s)?;
            let (first, last) = match (trajectory.first(), trajectory.last()) {
                (Some(a), Some(b)) => (a, b),
                _ => anyhow::bail!("gait {g}: an empty trajectory"),
            };
            let start = Point::new(first.x, first.y);
            let chord = Point::new(last.x - first.x, last.y - first.y);
            let relative: Vec<dynamics::TrajectoryPoint> = trajectory
                .iter()
                .map(|p| dynamics::TrajectoryPoint {
                    x: p.x - start.x,
                    y: p.y - start.y,
                    ..*p
                })
                .collect();
            let straight = [Point::new(0.0, 0.0), chord];
            let arc = arc_polyline(chord, turn);
            Ok((
                deviation(&relative, &straight),
                deviation(&relative, &arc),
                turn.abs(),
            ))
        },
    )?;
    let chord: Vec<f64> = deviations.iter().map(|d| d.0).collect();
    let arc: Vec<f64> = deviations.iter().map(|d| d.1).collect();
    let arc_closer = deviations.iter().filter(|d| d.1 < d.0).count();
    let turns: Vec<f64> = deviations.iter().map(|d| d.2.to_degrees()).collect();
    println!(
        "{} gaits, default environment, seed {seed}; |turn| over an execution: {}",
        deviations.len(),
        quantiles(turns, "deg")
    );
    println!(
        "trajectory's largest distance from the chord: {}",
        quantiles(chord.clone(), "m")
    );
    println!(
        "trajectory's largest distance from the arc:   {}",
        quantiles(arc.clone(), "m")
    );
    println!(
        "the arc is closer for {arc_closer} of {} gaits",
        deviations.len()
    );
    let median = |v: &[f64]| dynamics::stats::median(v).unwrap_or(f64::NAN);
    let (c, a) = (median(&chord), median(&arc));
    println!(
        "item 12 (a) (the arc against the chord, median deviation): {a:.3} m against {c:.3} m -> {}",
        if a < c {
            "keep the arc"
        } else {
            "revert to the chord"
        }
    );
    Ok(())
}
