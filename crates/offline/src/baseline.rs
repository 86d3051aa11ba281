//! The deployment baseline of every gait (issue 12, item 1): K perturbed
//! executions in the default environment, averaged.

use dynamics::{Baseline, EnvironmentLabel, Repertoire, TrajectoryPoint, fit_arc};

use crate::error::{OfflineError, Result};
use crate::execution;
use crate::seeds::{Stage, derive};

/// The default environment (Sec. V-B: friction 1, full torque, no damage),
/// where baselines are measured, with the deployment's perturbation.
pub const DEFAULT_ENVIRONMENT: EnvironmentLabel = EnvironmentLabel {
    damaged_leg: None,
    friction: robot::environment::DEFAULT_FRICTION,
    torque_scale: robot::environment::DEFAULT_TORQUE_SCALE,
};

/// Measures the baseline of every gait of `repertoire`: `evaluations`
/// executions each, on `threads` threads, `progress(done)` after each.
/// The mean endpoint, the arc fitted to the mean trajectory (the
/// trajectories share their sample times) and the endpoints' spread.
pub fn measure(
    repertoire: &Repertoire,
    evaluations: u32,
    seed: u64,
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<Baseline>> {
    if evaluations == 0 {
        return Err(OfflineError::Invalid(
            "a baseline needs at least one execution".into(),
        ));
    }
    let k = evaluations as usize;
    let jobs: Vec<(usize, usize)> = (0..repertoire.len())
        .flat_map(|g| (0..k).map(move |r| (g, r)))
        .collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let runs = parallel::map_ordered(
        &jobs,
        threads,
        || Ok(()),
        |(), _, &(g, r)| {
            let s = derive(seed, Stage::Baseline, &[g as u64, r as u64]);
            let gait = &repertoire.gaits()[g];
            let (outcome, trajectory) = execution::run(gait, g, &DEFAULT_ENVIRONMENT, s)?;
            progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
            Ok::<_, OfflineError>((outcome.displacement, trajectory))
        },
    )?;
    runs.chunks(k)
        .enumerate()
        .map(|(g, runs)| average(g, runs))
        .collect()
}

fn average(gait: usize, runs: &[([f64; 2], Vec<TrajectoryPoint>)]) -> Result<Baseline> {
    let n = runs.len() as f64;
    let mean = |d: usize| runs.iter().map(|(e, _)| e[d]).sum::<f64>() / n;
    let displacement = [mean(0), mean(1)];
    let spread = std::array::from_fn(|d| {
        let var = runs
            .iter()
            .map(|(e, _)| (e[d] - displacement[d]).powi(2))
            .sum::<f64>()
            / (n - 1.0).max(1.0);
        var.sqrt()
    });
    let samples = runs[0].1.len();
    let trajectory: Vec<TrajectoryPoint> = (0..samples)
        .map(|i| {
            let (x, y) = runs.iter().fold((0.0, 0.0), |(x, y), (_, t)| {
                (x + t[i].x / n, y + t[i].y / n)
            });
            TrajectoryPoint::new(runs[0].1[i].t, x, y)
        })
        .collect();
    let fit = fit_arc(&trajectory).map_err(|source| OfflineError::ArcFit { gait, source })?;
    Ok(Baseline {
        displacement,
        arc: fit.params,
        arc_fit_loss: fit.loss,
        spread,
        evaluations: runs.len() as u32,
    })
}
