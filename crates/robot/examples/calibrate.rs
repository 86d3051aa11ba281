//! The figures the motor calibration is judged by (see the crate README):
//! standing sag, how far random gaits go, how torque scale, friction and
//! damage slow them, and how much the perturbation spreads one gait.
//!
//! `cargo run --release -p robot --example calibrate -- [GAITS] [TORQUE_PER_ACTION ARMATURE] [substeps=N,M,...] [pgs=N,M,...] [model=multibody,jointed] [multibody=dense,ancestors,sparse,explicit]`
//! (defaults: 200 gaits, the calibrated motors and solver settings). With
//! several substep or PGS iteration counts or multibody algorithms (the
//! vendored rapier's: `dense` is rapier 0.36.1's, `ancestors`, `sparse` and
//! `explicit` the patch's stages 1, 2 and 3), the same figures are printed for each
//! combination, in one run, with the time they took, and each setting's
//! endpoints are compared gait by gait with the first setting's.

use dynamics::stats::median;
use robot::ant::reset_height;
use robot::{
    BodyModel, Damage, Environment, ExecutionConfig, Genes, MotorCalibration, execute_with,
    random_genes,
};

/// Nearest-rank percentile of a non-empty sample, `p` in [0, 1].
fn percentile(v: &[f64], p: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() -> anyhow::Result<()> {
    let (settings, args): (Vec<String>, Vec<String>) =
        std::env::args().skip(1).partition(|a| a.contains('='));
    let mut substeps = vec![robot::simulation::SOLVER_SUBSTEPS];
    let mut pgs = vec![robot::simulation::PGS_ITERATIONS];
    let mut bodies = vec![BodyModel::Multibody];
    let mut algorithms = vec![robot::simulation::MULTIBODY_ALGORITHM];
    for setting in &settings {
        match setting.split_once('=') {
            Some(("substeps", list)) => {
                substeps = list.split(',').map(str::parse).collect::<Result<_, _>>()?
            }
            Some(("pgs", list)) => {
                pgs = list.split(',').map(str::parse).collect::<Result<_, _>>()?
            }
            Some(("model", list)) => {
                bodies = list
                    .split(',')
                    .map(|m| match m {
                        "multibody" => Ok(BodyModel::Multibody),
                        "jointed" => Ok(BodyModel::Jointed),
                        other => Err(anyhow::anyhow!("model {other:?}: multibody or jointed")),
                    })
                    .collect::<Result<_, _>>()?
            }
            Some(("multibody", list)) => {
                algorithms = list
                    .split(',')
                    .map(robot::multibody_algorithm_named)
                    .collect::<Result<_, _>>()?
            }
            _ => anyhow::bail!(
                "unknown setting {setting:?}: substeps=N,..., pgs=N,..., model=multibody,jointed \
                 or multibody=dense,ancestors,sparse,explicit"
            ),
        }
    }
    let n: usize = args.first().map_or(Ok(200), |s| s.parse())?;
    anyhow::ensure!(n > 0, "GAITS must be at least 1");
    let mut calibration = MotorCalibration::default();
    if let [_, t, a] = args.as_slice() {
        calibration.torque_per_action = t.parse()?;
        calibration.armature = a.parse()?;
    }
    let mut reference = None;
    for &body in &bodies {
        for &substeps in &substeps {
            for &pgs_iterations in &pgs {
                for &multibody in &algorithms {
                    let started = std::time::Instant::now();
                    println!(
                        "== {body:?} ({multibody:?}), {substeps} solver substep(s) per step, {pgs_iterations} PGS iteration(s) per substep"
                    );
                    let endpoints = figures(
                        &ExecutionConfig {
                            calibration,
                            solver: robot::SolverSettings {
                                substeps,
                                pgs_iterations,
                                multibody,
                            },
                            body,
                            ..ExecutionConfig::default()
                        },
                        n,
                    )?;
                    let seconds = started.elapsed().as_secs_f64();
                    match &reference {
                        None => reference = Some(endpoints),
                        Some(r) => println!("{}", paired(r, &endpoints)),
                    }
                    println!("   ({seconds:.1} s)");
                }
            }
        }
    }
    Ok(())
}

/// Prints the calibration figures of `config` over `n` random gaits; returns
/// every gait's endpoint in the default environment.
fn figures(config: &ExecutionConfig, n: usize) -> anyhow::Result<Vec<[f64; 2]>> {
    let calibration = config.calibration;
    let run = |g: &Genes, env: &Environment, seed: u64| execute_with(config, g, env, seed, |_| {});
    println!(
        "motors: {} N m per action unit, armature {} kg m^2; {n} random gaits",
        calibration.torque_per_action, calibration.armature
    );

    let hold = run(
        &Genes::hold(),
        &Environment::default().with_perturbation(0.0),
        0,
    )?;
    println!(
        "hold: drift {:.4} m, height {:.4} m of {:.4} at reset (sag {:.1} mm incl. the 5 mm reset gap)",
        hold.displacement[0].hypot(hold.displacement[1]),
        hold.final_height,
        reset_height(),
        (reset_height() - hold.final_height) * 1e3
    );
    let genes: Vec<Genes> = (0..n as u64).map(random_genes).collect();
    let envs = [
        ("default", Environment::default()),
        ("torque 0.7", Environment::default().with_torque_scale(0.7)),
        ("friction 0.7", Environment::default().with_friction(0.7)),
        (
            "leg1 damaged",
            Environment::default().with_damage(Damage::Leg(1)),
        ),
    ];
    let mut baseline = None;
    let mut endpoints = Vec::new();
    for (name, env) in envs {
        let mut dist = Vec::new();
        let mut fell = 0;
        for (i, g) in genes.iter().enumerate() {
            let e = run(g, &env, i as u64)?;
            dist.push(e.displacement[0].hypot(e.displacement[1]));
            fell += usize::from(e.lifespan < e.steps);
            if baseline.is_none() {
                endpoints.push(e.displacement);
            }
        }
        let m = median(&dist).expect("n >= 1 gaits");
        let base = *baseline.get_or_insert(m);
        println!(
            "{name:>13}: |d| median {m:.3} ({:+.0}%) p90 {:.3} max {:.3}; {fell} of {n} touched the ground",
            100.0 * (m / base - 1.0),
            percentile(&dist, 0.9),
            percentile(&dist, 1.0)
        );
    }

    // Repeatability: the spread of one gait's endpoint over perturbation seeds.
    let mut spreads = Vec::new();
    for g in genes.iter().take(10) {
        let ends: Vec<[f64; 2]> = (0..10)
            .map(|seed| run(g, &Environment::default(), seed).map(|e| e.displacement))
            .collect::<Result<_, _>>()?;
        let mean = ends
            .iter()
            .fold([0.0, 0.0], |m, d| [m[0] + d[0] / 10.0, m[1] + d[1] / 10.0]);
        let var = ends
            .iter()
            .map(|d| (d[0] - mean[0]).powi(2) + (d[1] - mean[1]).powi(2))
            .sum::<f64>()
            / 9.0;
        spreads.push(var.sqrt());
    }
    println!(
        "repeatability: endpoint spread over 10 perturbation seeds, median of 10 gaits {:.3} m, max {:.3} m",
        median(&spreads).expect("n >= 1 gaits"),
        percentile(&spreads, 1.0)
    );
    Ok(endpoints)
}

/// Per gait, how far its default-environment endpoint under one setting
/// lies from the same gait's (same seed) under the reference: a paired
/// figure, far less noisy than comparing the medians of two samples.
fn paired(reference: &[[f64; 2]], endpoints: &[[f64; 2]]) -> String {
    let d: Vec<f64> = reference
        .iter()
        .zip(endpoints)
        .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
        .collect();
    format!(
        "against the first setting, per gait (same seed, default environment): endpoint distance median {:.3} m, p90 {:.3} m",
        median(&d).expect("n >= 1 gaits"),
        percentile(&d, 0.9)
    )
}
