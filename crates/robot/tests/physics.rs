//! Tests that fail if the Ant's physics is wrong (issue: the simulated Ant).

use dynamics::stats::median;
use robot::ant::{JOINTS_PER_LEG, joint_range};
use robot::execute::ExecutionConfig;
use robot::{
    AntSimulation, Damage, Environment, Execution, GENE_COUNT, Genes, SimError, execute,
    execute_with, random_genes,
};

fn distance(e: &Execution) -> f64 {
    e.displacement[0].hypot(e.displacement[1])
}

fn quiet() -> Environment {
    Environment::default().with_perturbation(0.0)
}

#[test]
fn a_holding_robot_drifts_less_than_2_cm_in_4_s() {
    for (env, seed) in [
        (quiet(), 0),
        (Environment::default(), 1),
        (Environment::default(), 2),
    ] {
        let e = execute(&Genes::hold(), &env, seed).unwrap();
        assert!(distance(&e) < 0.02, "{env}: drifted {:.4} m", distance(&e));
        assert!(
            e.yaw_change.abs() < 5f64.to_radians(),
            "{env}: turned {:.2} deg",
            e.yaw_change.to_degrees()
        );
        assert_eq!(
            e.lifespan, e.steps,
            "a standing robot never touches the ground"
        );
        // Little sag: the torso stays within 2 cm of its reset height.
        let reset = robot::ant::reset_height();
        assert!(
            (reset - e.final_height).abs() < 0.02,
            "height {} vs {reset}",
            e.final_height
        );
    }
}

#[test]
fn joint_angles_stay_within_their_limits() {
    // Rapier's limits are stiff but soft constraints: allow 2 deg.
    let tolerance = 2f64.to_radians();
    let envs = [
        Environment::default(),
        Environment::default().with_damage(Damage::Leg(2)),
    ];
    for (i, env) in envs.iter().enumerate() {
        for seed in 0..10 {
            let genes = random_genes(100 + seed);
            let mut worst: f64 = 0.0;
            execute_with(&ExecutionConfig::default(), &genes, env, seed, |sim| {
                for (motor, angle) in sim.joint_angles().iter().enumerate() {
                    let [lo, hi] = joint_range(motor % JOINTS_PER_LEG);
                    worst = worst.max(lo - angle).max(angle - hi);
                }
            })
            .unwrap();
            assert!(
                worst < tolerance,
                "env {i} gait {seed}: a joint left its range by {:.2} deg",
                worst.to_degrees()
            );
        }
    }
}

#[test]
fn the_robot_starts_inside_its_joint_limits_standing_on_its_feet() {
    let sim = AntSimulation::new(&Genes::hold(), &quiet(), 0).unwrap();
    for (motor, angle) in sim.joint_angles().iter().enumerate() {
        let [lo, hi] = joint_range(motor % JOINTS_PER_LEG);
        assert!((lo..=hi).contains(angle), "motor {motor} at {angle}");
    }
    assert!(!sim.torso_touches_ground());
}

#[test]
fn random_gaits_move_the_robot() {
    let d: Vec<f64> = (0..50)
        .map(|i| distance(&execute(&random_genes(i), &Environment::default(), i).unwrap()))
        .collect();
    let m = median(&d).expect("50 gaits");
    assert!(m > 0.3, "median |displacement| of 50 random gaits is {m}");
}

#[test]
fn the_same_call_is_bit_identical() {
    let genes = random_genes(42);
    let env = Environment::default()
        .with_friction(0.8)
        .with_damage(Damage::Leg(3));
    let a = execute(&genes, &env, 9).unwrap();
    let b = execute(&genes, &env, 9).unwrap();
    assert_eq!(
        a.displacement.map(f64::to_bits),
        b.displacement.map(f64::to_bits)
    );
    assert_eq!(a.yaw_change.to_bits(), b.yaw_change.to_bits());
    assert_eq!(a.electrical_cost.to_bits(), b.electrical_cost.to_bits());
    assert_eq!(a, b);
    // A different seed perturbs the execution a little, not wholesale.
    let c = execute(&genes, &env, 10).unwrap();
    assert_ne!(a.displacement, c.displacement);
}

#[test]
fn torque_scale_0_7_lowers_the_median_speed() {
    let speed = |env: Environment| {
        let speeds: Vec<f64> = (0..50)
            .map(|i| distance(&execute(&random_genes(1000 + i), &env, i).unwrap()) / 4.0)
            .collect();
        median(&speeds).expect("50 gaits")
    };
    let full = speed(Environment::default());
    let weak = speed(Environment::default().with_torque_scale(0.7));
    assert!(
        weak < full,
        "median speed {weak} at torque 0.7 vs {full} at 1.0"
    );
}

#[test]
fn a_damaged_leg_changes_most_outcomes() {
    for leg in [1, 4] {
        let damaged = quiet().with_damage(Damage::Leg(leg));
        let changed = (0..20)
            .filter(|&i| {
                let g = random_genes(2000 + i);
                let a = execute(&g, &quiet(), 0).unwrap();
                let b = execute(&g, &damaged, 0).unwrap();
                let dx = a.displacement[0] - b.displacement[0];
                let dy = a.displacement[1] - b.displacement[1];
                dx.hypot(dy) > 0.1
            })
            .count();
        assert!(
            changed > 10,
            "leg {leg}: only {changed} of 20 gaits changed by > 0.1"
        );
    }
}

#[test]
fn no_nan_for_any_genes_in_the_unit_cube() {
    let mut extremes: Vec<[f64; GENE_COUNT]> = vec![[0.0; GENE_COUNT], [1.0; GENE_COUNT]];
    let mut alternating = [0.0; GENE_COUNT];
    alternating.iter_mut().step_by(2).for_each(|g| *g = 1.0);
    extremes.push(alternating);
    let mut corner = [1.0; GENE_COUNT];
    corner.iter_mut().skip(1).step_by(3).for_each(|g| *g = 0.0);
    extremes.push(corner);
    let genes = extremes
        .into_iter()
        .map(|v| Genes::new(v).unwrap())
        .chain((0..10).map(|i| random_genes(3000 + i)));
    for (i, g) in genes.enumerate() {
        for env in [
            Environment::default(),
            Environment::default()
                .with_friction(0.05)
                .with_torque_scale(2.0),
            Environment::default()
                .with_friction(3.0)
                .with_damage(Damage::Leg(1)),
        ] {
            let e = execute(&g, &env, i as u64).unwrap();
            assert!(
                e.displacement.iter().all(|v| v.is_finite()),
                "gait {i} in {env}"
            );
            assert!(e.yaw_change.is_finite() && e.electrical_cost.is_finite());
            assert!(
                e.trajectory
                    .iter()
                    .all(|p| p.x.is_finite() && p.y.is_finite())
            );
        }
    }
}

#[test]
fn trajectories_are_sampled_at_20_hz_from_the_origin() {
    let e = execute(&random_genes(5), &Environment::default(), 0).unwrap();
    assert_eq!(e.trajectory.len(), 81);
    assert_eq!(
        (e.trajectory[0].x, e.trajectory[0].y, e.trajectory[0].t),
        (0.0, 0.0, 0.0)
    );
    let last = e.trajectory.last().unwrap();
    assert!((last.t - 4.0).abs() < 1e-9);
    assert_eq!([last.x, last.y], e.displacement);
}

#[test]
fn bad_genes_and_environments_are_rejected_clearly() {
    let mut values = [0.5; GENE_COUNT];
    values[3] = -0.1;
    let err = Genes::new(values).unwrap_err();
    assert!(matches!(err, SimError::InvalidGenes(_)));
    assert!(err.to_string().contains("gene 3"), "{err}");

    let cases = [
        (Environment::default().with_friction(f64::NAN), "friction"),
        (Environment::default().with_friction(-1.0), "friction"),
        (Environment::default().with_torque_scale(0.0), "torque"),
        (
            Environment::default().with_torque_scale(f64::INFINITY),
            "torque",
        ),
        (
            Environment::default().with_perturbation(-0.1),
            "perturbation",
        ),
        (Environment::default().with_damage(Damage::Leg(5)), "leg"),
    ];
    for (env, word) in cases {
        let err = execute(&Genes::hold(), &env, 0).unwrap_err();
        assert!(matches!(err, SimError::InvalidEnvironment(_)), "{err}");
        assert!(err.to_string().contains(word), "{err} should name {word}");
    }
    assert!("leg7".parse::<Damage>().is_err());
    assert_eq!("leg2".parse::<Damage>().unwrap(), Damage::Leg(2));
    assert_eq!("intact".parse::<Damage>().unwrap(), Damage::Intact);
}
