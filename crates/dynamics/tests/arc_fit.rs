//! The arc fit (Sec. IV-C) on synthetic arcs sampled like the simulator
//! samples an execution: 10 Hz over 4 s, 41 samples from (0, 0, 0).

use dynamics::TrajectoryError;
use dynamics::arc_fit::{
    ArcFit, ArcFitError, ArcShape, DEFAULT_CENTRE_BOUND, DEFAULT_STATIONARY_OMEGA, fit_arc,
    geometric_loss, geometric_loss_gradient, kasa_centre,
};
use dynamics::{ArcParams, EXECUTION_DURATION, TrajectoryPoint, wrap_angle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const SAMPLE_RATE_HZ: f64 = 10.0;

/// Samples `arc` at 10 Hz over 4 s, adding Gaussian noise of `sigma` metres to
/// every sample but the first (which is the origin by definition).
fn sample(arc: &ArcParams, sigma: f64, seed: u64) -> Vec<TrajectoryPoint> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma.max(f64::MIN_POSITIVE)).unwrap();
    let steps = (EXECUTION_DURATION * SAMPLE_RATE_HZ).round() as usize;
    (0..=steps)
        .map(|i| {
            let t = i as f64 / SAMPLE_RATE_HZ;
            let [x, y] = arc.position_at(t);
            if i == 0 || sigma == 0.0 {
                TrajectoryPoint::new(t, x, y)
            } else {
                TrajectoryPoint::new(t, x + noise.sample(&mut rng), y + noise.sample(&mut rng))
            }
        })
        .collect()
}

fn endpoint_error(fitted: &ArcParams, truth: &ArcParams) -> f64 {
    let a = fitted.endpoint();
    let b = truth.endpoint();
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn angle_error(a: f64, b: f64) -> f64 {
    wrap_angle(a - b).abs()
}

/// Curved arcs both ways round, a long one (275 deg) and two nearly straight
/// ones (radius 120 m and 600 m), all moving.
fn moving_arcs() -> Vec<ArcParams> {
    vec![
        // Fig. 2 curve 1: v 0.5, omega 30 deg/s, phi 90 deg.
        ArcParams::new(0.5, 30f64.to_radians(), 90f64.to_radians()),
        ArcParams::new(1.0, 0.3, 0.2),
        ArcParams::new(1.0, -0.3, -2.9),
        ArcParams::new(0.6, 1.2, -1.0),
        ArcParams::new(0.8, -0.9, 2.0),
        ArcParams::new(1.2, 0.01, 1.0),
        ArcParams::new(1.2, -0.002, 3.0),
    ]
}

/// Noise-free arcs are recovered to rounding: v and omega to 1e-9 relative, phi
/// to 1e-9 rad, and Eq. 37 reproduces the last sample to 1e-9 m.
#[test]
fn recovers_noise_free_arcs() {
    for arc in moving_arcs() {
        let trajectory = sample(&arc, 0.0, 0);
        let fit = fit_arc(&trajectory).unwrap();
        let p = fit.params;
        assert_eq!(fit.shape, ArcShape::Curved, "{arc:?}");
        assert!((p.v - arc.v).abs() <= 1e-9 * arc.v, "{arc:?} -> {p:?}");
        assert!(
            (p.omega - arc.omega).abs() <= 1e-9 * arc.omega.abs(),
            "{arc:?} -> {p:?}"
        );
        assert!(angle_error(p.phi, arc.phi) <= 1e-9, "{arc:?} -> {p:?}");
        let last = trajectory.last().unwrap();
        let end = p.endpoint();
        assert!((end[0] - last.x).hypot(end[1] - last.y) <= 1e-9, "{arc:?}");
        assert!(fit.rms_residual <= 1e-9 && fit.loss <= 1e-18, "{fit:?}");
        // The fitted centre is the centre the parameters imply.
        let c = p.centre();
        assert!(
            (c[0] - fit.centre[0]).hypot(c[1] - fit.centre[1]) <= 1e-9 * (1.0 + c[0].hypot(c[1]))
        );
    }
}

/// With 5 mm of noise per sample (10 seeds per arc): the fit's loss is no
/// worse than the true centre's, the endpoint of Eq. 37 is within 2 cm of the
/// true one, v within 3 %, omega within 0.01 rad/s, phi within 2 deg.
#[test]
fn recovers_noisy_arcs() {
    let sigma = 0.005;
    for arc in moving_arcs() {
        for seed in 0..10 {
            let trajectory = sample(&arc, sigma, seed);
            let fit = fit_arc(&trajectory).unwrap();
            let p = fit.params;
            let points: Vec<[f64; 2]> = trajectory.iter().map(|q| [q.x, q.y]).collect();
            assert!(
                fit.loss <= geometric_loss(&points, arc.centre()) + 1e-12,
                "{arc:?} seed {seed}"
            );
            assert!(
                endpoint_error(&p, &arc) <= 0.02,
                "{arc:?} seed {seed} -> {p:?}"
            );
            assert!(
                (p.v - arc.v).abs() <= 0.03 * arc.v,
                "{arc:?} seed {seed} -> {p:?}"
            );
            assert!(
                (p.omega - arc.omega).abs() <= 0.01,
                "{arc:?} seed {seed} -> {p:?}"
            );
            assert!(
                angle_error(p.phi, arc.phi) <= 2f64.to_radians(),
                "{arc:?} seed {seed} -> {p:?}"
            );
            assert!(fit.rms_residual <= 3.0 * sigma, "{fit:?}");
        }
    }
}

/// An exactly straight line (omega 0) drives the centre to the bound: shape
/// Straight, omega non-zero but below v / bound, v within 1e-5 m/s, phi the
/// direction of motion within 0.005 rad (the best circle of radius >= 1000 m
/// through a 4.8 m line starts tilted by about L / 2R), the endpoint within
/// 5 mm (the sagitta the bound allows). With
/// 5 mm noise: omega below 0.01 rad/s, phi within 1 deg, endpoint within 2 cm.
#[test]
fn straight_lines_keep_omega_non_zero() {
    for direction in [0.0, 0.7, -1.9, 3.1] {
        let line = ArcParams::new(1.2, 0.0, direction);
        let fit = fit_arc(&sample(&line, 0.0, 0)).unwrap();
        let p = fit.params;
        assert_eq!(fit.shape, ArcShape::Straight, "{p:?}");
        assert!(
            p.omega != 0.0 && p.omega.abs() <= line.v / DEFAULT_CENTRE_BOUND,
            "{p:?}"
        );
        assert!(angle_error(p.phi, direction) <= 0.005, "{p:?}");
        assert!((p.v - line.v).abs() <= 1e-5, "{p:?}");
        assert!(endpoint_error(&p, &line) <= 0.005, "{p:?}");
        for seed in 0..10 {
            let p = fit_arc(&sample(&line, 0.005, seed)).unwrap().params;
            assert!(p.omega != 0.0 && p.omega.abs() <= 0.01, "{p:?}");
            assert!(angle_error(p.phi, direction) <= 1f64.to_radians(), "{p:?}");
            assert!(endpoint_error(&p, &line) <= 0.02, "{p:?}");
        }
    }
}

/// A robot that does not move, or jitters within a millimetre: shape
/// Stationary, the assigned omega, v under 1 mm/s and Eq. 37 ending exactly at
/// the last sample (1e-12 m).
#[test]
fn stationary_robot_gets_assigned_omega() {
    let still: Vec<TrajectoryPoint> = (0..=40)
        .map(|i| TrajectoryPoint::new(i as f64 / 10.0, 0.0, 0.0))
        .collect();
    let jitter: Vec<TrajectoryPoint> = (0..=40)
        .map(|i| {
            let t = i as f64 / 10.0;
            let s = if i == 0 { 0.0 } else { 4e-4 };
            TrajectoryPoint::new(t, s * (3.0 * t).cos(), s * (5.0 * t).sin())
        })
        .collect();
    for trajectory in [still, jitter] {
        let fit = fit_arc(&trajectory).unwrap();
        let p = fit.params;
        assert_eq!(fit.shape, ArcShape::Stationary);
        assert_eq!(p.omega, DEFAULT_STATIONARY_OMEGA);
        assert!(p.is_finite() && p.v >= 0.0 && p.v < 1e-3, "{p:?}");
        let last = trajectory.last().unwrap();
        let end = p.position_at(last.t);
        assert!((end[0] - last.x).hypot(end[1] - last.y) <= 1e-12, "{p:?}");
        assert!(fit.loss.is_finite() && fit.rms_residual.is_finite());
    }
}

/// A slow robot (2 cm/s) buried in 5 mm noise still gets a finite arc whose
/// endpoint is within 3 cm; omega and phi are allowed to be noisy (Sec. IV-C).
#[test]
fn barely_moving_robot_gives_a_finite_arc() {
    let slow = ArcParams::new(0.02, 0.5, 1.0);
    for seed in 0..10 {
        let fit = fit_arc(&sample(&slow, 0.005, seed)).unwrap();
        assert!(fit.params.is_finite() && fit.params.omega != 0.0, "{fit:?}");
        assert!(endpoint_error(&fit.params, &slow) <= 0.03, "{fit:?}");
    }
}

/// On a short arc (radius 3 m, 38 deg) with 3 cm noise, over 100 seeds, the
/// Kasa estimate shrinks the radius by more than 8 % on average, while the
/// geometric fit of Eq. 33 stays within 3 % (the biases this test last saw
/// are in `docs/measurements.md`).
#[test]
fn kasa_is_biased_on_short_noisy_arcs_and_the_geometric_fit_is_not() {
    let radius = 3.0;
    let omega = 0.5 / radius;
    let arc = ArcParams::new(0.5, omega, 0.0);
    let seeds = 100;
    let (mut kasa_bias, mut geometric_bias) = (0.0, 0.0);
    for seed in 0..seeds {
        let trajectory = sample(&arc, 0.03, seed);
        let points: Vec<[f64; 2]> = trajectory.iter().map(|p| [p.x, p.y]).collect();
        let kasa = kasa_centre(&points).unwrap();
        let fit = fit_arc(&trajectory).unwrap();
        kasa_bias += kasa[0].hypot(kasa[1]) / radius - 1.0;
        geometric_bias += fit.centre[0].hypot(fit.centre[1]) / radius - 1.0;
    }
    kasa_bias /= seeds as f64;
    geometric_bias /= seeds as f64;
    assert!(kasa_bias < -0.08, "Kasa bias {kasa_bias}");
    assert!(
        geometric_bias.abs() < 0.03,
        "geometric bias {geometric_bias}"
    );
    // Noise-free, Kasa is exact.
    let points: Vec<[f64; 2]> = sample(&arc, 0.0, 0).iter().map(|p| [p.x, p.y]).collect();
    let kasa = kasa_centre(&points).unwrap();
    let centre = arc.centre();
    assert!((kasa[0] - centre[0]).hypot(kasa[1] - centre[1]) < 1e-9);
    // Collinear samples have no Kasa circle.
    assert_eq!(kasa_centre(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), None);
}

#[test]
fn loss_gradient_matches_finite_differences() {
    let points: Vec<[f64; 2]> = sample(&ArcParams::new(0.7, 0.4, 0.3), 0.01, 3)
        .iter()
        .map(|p| [p.x, p.y])
        .collect();
    let h = 1e-6;
    for centre in [[-1.0, 2.0], [0.5, -0.3], [40.0, 25.0], [-3.0, -0.1]] {
        let g = geometric_loss_gradient(&points, centre);
        for axis in 0..2 {
            let (mut plus, mut minus) = (centre, centre);
            plus[axis] += h;
            minus[axis] -= h;
            let numeric =
                (geometric_loss(&points, plus) - geometric_loss(&points, minus)) / (2.0 * h);
            assert!(
                (g[axis] - numeric).abs() <= 1e-6 * (1.0 + numeric.abs()),
                "{centre:?} {axis}: {} vs {numeric}",
                g[axis]
            );
        }
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let mut trajectory = sample(&ArcParams::new(1.0, 0.3, 0.2), 0.0, 0);
    trajectory[10].x = f64::NAN;
    assert!(matches!(
        fit_arc(&trajectory),
        Err(ArcFitError::Trajectory(TrajectoryError::NonFinite {
            index: 10,
            ..
        }))
    ));
    assert!(matches!(
        fit_arc(&trajectory[..1]),
        Err(ArcFitError::Trajectory(
            TrajectoryError::TooFewPoints { .. }
        ))
    ));
    let config = ArcFit {
        centre_bound: -1.0,
        ..ArcFit::default()
    };
    assert!(matches!(
        config.fit(&sample(&ArcParams::new(1.0, 0.3, 0.2), 0.0, 0)),
        Err(ArcFitError::InvalidConfig(_))
    ));
}

/// The same trajectory gives the same fit, bit for bit.
#[test]
fn fit_is_deterministic() {
    let trajectory = sample(&ArcParams::new(0.9, -0.4, 2.2), 0.01, 11);
    assert_eq!(fit_arc(&trajectory).unwrap(), fit_arc(&trajectory).unwrap());
}

/// Sampling every simulator step (100 Hz) or at uneven times works the same:
/// noise-free arcs recovered to 1e-9.
#[test]
fn dense_and_uneven_sampling() {
    let arc = ArcParams::new(0.8, -0.45, 2.4);
    let dense: Vec<TrajectoryPoint> = (0..=400)
        .map(|i| {
            let t = i as f64 * 0.01;
            let [x, y] = arc.position_at(t);
            TrajectoryPoint::new(t, x, y)
        })
        .collect();
    let uneven: Vec<TrajectoryPoint> = (0..=30)
        .map(|i| {
            let t = 4.0 * (i as f64 / 30.0).powf(1.5);
            let [x, y] = arc.position_at(t);
            TrajectoryPoint::new(t, x, y)
        })
        .collect();
    for trajectory in [dense, uneven] {
        let p = fit_arc(&trajectory).unwrap().params;
        assert!((p.v - arc.v).abs() <= 1e-9, "{p:?}");
        assert!((p.omega - arc.omega).abs() <= 1e-9, "{p:?}");
        assert!(angle_error(p.phi, arc.phi) <= 1e-9, "{p:?}");
    }
}

/// Odd but valid trajectories (random walks, out and back, a single jump,
/// kilometre-scale and micrometre-scale motion) give finite arcs with
/// non-zero omega, never a panic.
#[test]
fn odd_trajectories_give_finite_arcs() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let step = Normal::new(0.0, 0.05).unwrap();
    let mut cases: Vec<Vec<TrajectoryPoint>> = Vec::new();
    for _ in 0..20 {
        let (mut x, mut y) = (0.0, 0.0);
        let walk = (0..=40)
            .map(|i| {
                if i > 0 {
                    x += step.sample(&mut rng);
                    y += step.sample(&mut rng);
                }
                TrajectoryPoint::new(i as f64 / 10.0, x, y)
            })
            .collect();
        cases.push(walk);
    }
    cases.push(
        (0..=40)
            .map(|i| {
                let s = 1.0 - (i as f64 / 20.0 - 1.0).abs();
                TrajectoryPoint::new(i as f64 / 10.0, s, 0.0)
            })
            .collect(),
    );
    cases.push(
        (0..=40)
            .map(|i| TrajectoryPoint::new(i as f64 / 10.0, if i == 40 { 2.0 } else { 0.0 }, 0.0))
            .collect(),
    );
    for scale in [1e3, 1e-6] {
        cases.push(
            sample(&ArcParams::new(1.0, 0.3, 0.5), 0.0, 0)
                .into_iter()
                .map(|p| TrajectoryPoint::new(p.t, p.x * scale, p.y * scale))
                .collect(),
        );
    }
    for trajectory in cases {
        let fit = fit_arc(&trajectory).unwrap();
        assert!(fit.params.is_finite() && fit.params.omega != 0.0, "{fit:?}");
        assert!(fit.params.v >= 0.0 && fit.loss.is_finite(), "{fit:?}");
        assert!(
            fit.centre.iter().all(|c| c.abs() <= DEFAULT_CENTRE_BOUND),
            "{fit:?}"
        );
    }
}
