//! Times the vendored rapier's per-substep multibody work on the Ant, piece
//! by piece, for each algorithm: forward kinematics, `update_dynamics` (the
//! mass matrices, their factorisations and the free accelerations) and one
//! solve against the plain mass matrix (what each constraint row costs).
//! `colearn bench sim` times whole steps; this isolates the multibody so a
//! change to it can be measured without the contacts' noise.
//!
//! `cargo run --release -p robot --example multibody_bench -- [REPEATS]
//! [ALGORITHMS]` prints, per algorithm and piece, the median over REPEATS
//! (default 15) of the mean nanoseconds per call over 8 random
//! configurations; ALGORITHMS is a comma-separated subset of
//! `dense,ancestors,sparse,explicit` (default all, so a profiler can see one
//! alone).

use std::hint::black_box;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use robot::MultibodyAlgorithm;
use robot::ant::ARMATURE;

const CONFIGURATIONS: usize = 8;
const CALLS: usize = 2000;
const DT: f32 = 0.005;

struct Configured {
    world: PhysicsWorld,
    multibody: Multibody,
}

/// The Ant at a random pose and velocity (as the algorithms' tests draw them).
fn configured(seed: u64, algorithm: MultibodyAlgorithm) -> Configured {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut world = PhysicsWorld::new();
    let ant = robot::ant::build(&mut world, 1.0, ARMATURE, algorithm);
    let multibody = robot::ant::randomize_configuration(&mut world, &ant, &mut rng);
    let mut multibody = multibody.clone();
    multibody.update_dynamics(DT, &mut world.bodies);
    Configured { world, multibody }
}

/// Mean nanoseconds per call of `f` over every configuration.
fn time(configs: &mut [Configured], mut f: impl FnMut(&mut Configured)) -> f64 {
    let start = Instant::now();
    for c in configs.iter_mut() {
        for _ in 0..CALLS {
            f(c);
        }
    }
    start.elapsed().as_nanos() as f64 / (configs.len() * CALLS) as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let repeats: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("REPEATS is a count"))
        .unwrap_or(15);
    let chosen = std::env::args()
        .nth(2)
        .unwrap_or_else(|| "dense,ancestors,sparse,explicit".into());
    let algorithms: Vec<_> = chosen
        .split(',')
        .map(|name| match robot::multibody_algorithm_named(name) {
            Ok(algorithm) => (name, algorithm),
            Err(e) => panic!("{e}"),
        })
        .collect();
    println!(
        "ns per call, median of {repeats} (each the mean over {CONFIGURATIONS} configurations x {CALLS} calls)"
    );
    println!(
        "{:<10} {:>20} {:>16} {:>8}",
        "algorithm", "forward kinematics", "update_dynamics", "solve"
    );
    for (name, algorithm) in algorithms {
        let mut configs: Vec<_> = (0..CONFIGURATIONS as u64)
            .map(|s| configured(s, algorithm))
            .collect();
        let n = configs[0].multibody.ndofs();
        let mut rhs = DVector::from_fn(n, |i, _| (i as f32 * 0.37).sin());
        let (mut fk, mut dynamics, mut solve) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..repeats {
            fk.push(time(&mut configs, |c| {
                c.multibody.forward_kinematics(&c.world.bodies, false);
                black_box(&c.multibody);
            }));
            dynamics.push(time(&mut configs, |c| {
                c.multibody.update_dynamics(DT, &mut c.world.bodies);
                black_box(&c.multibody);
            }));
            solve.push(time(&mut configs, |c| {
                rhs.iter_mut()
                    .enumerate()
                    .for_each(|(i, x)| *x = (i as f32 * 0.37).sin());
                c.multibody.inv_augmented_mass().solve_mut(&mut rhs);
                black_box(&rhs);
            }));
        }
        println!(
            "{name:<10} {:>20.0} {:>16.0} {:>8.0}",
            median(fk),
            median(dynamics),
            median(solve)
        );
    }
}
