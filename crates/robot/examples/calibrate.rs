//! The figures the motor calibration is judged by (see the crate README):
//! standing sag, how far random gaits go, how torque scale, friction and
//! damage slow them, and how much the perturbation spreads one gait.
//!
//! `cargo run --release -p robot --example calibrate -- [GAITS] [TORQUE_PER_ACTION ARMATURE] [substeps=N,M,...] [model=multibody,jointed]`
//! (defaults: 200 gaits, the calibrated motors and solver substeps). With
//! several substep counts, the same figures are printed for each, in one run,
//! with the time they took.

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
    let mut bodies = vec![BodyModel::Multibody];
    for setting in &settings {
        match setting.split_once('=') {
            Some(("substeps", list)) => {
                substeps = list.split(',').map(str::parse).collect::<Result<_, _>>()?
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
            _ => anyhow::bail!(
                "unknown setting {setting:?}: substeps=N,... or model=multibody,jointed"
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
    for &body in &bodies {
        for &solver_substeps in &substeps {
            let started = std::time::Instant::now();
            println!("== {body:?}, {solver_substeps} solver substep(s) per step");
            figures(
                &ExecutionConfig {
                    calibration,
                    solver_substeps,
                    body,
                    ..ExecutionConfig::default()
                },
                n,
            )?;
            println!("   ({:.1} s)", started.elapsed().as_secs_f64());
        }
    }
    Ok(())
}

/// Prints the calibration figures of `config` over `n` random gaits.
fn figures(config: &ExecutionConfig, n: usize) -> anyhow::Result<()> {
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
    for (name, env) in envs {
        let mut dist = Vec::new();
        let mut fell = 0;
        for (i, g) in genes.iter().enumerate() {
            let e = run(g, &env, i as u64)?;
            dist.push(e.displacement[0].hypot(e.displacement[1]));
            fell += usize::from(e.lifespan < e.steps);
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
    Ok(())
}
