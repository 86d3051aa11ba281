//! The vendored rapier's multibody algorithms held against each other on the
//! Ant (`vendor/README.md`): stage 1 (`DenseAncestors`) gives rapier 0.36.1's
//! (`Dense`) executions to the last bit; stage 2 (`SparseTree`) gives stage
//! 1's mass matrices, bias forces, accelerations and solves on random
//! configurations, to the precision of rapier3d's `f32`; stage 3
//! (`SparseTreeExplicit`, the robot's) gives stage 2's matrix and forces to
//! the bit and solves them with the plain matrix; none allocates in the
//! multibody's per-substep update; the robot's executions are fingerprinted.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;
use robot::ant::{ARMATURE, MOTORS};
use robot::{
    Damage, Environment, ExecutionConfig, MultibodyAlgorithm, SolverSettings, execute_with,
    random_genes,
};

/// Counts this thread's allocations (the test harness runs tests on threads
/// of its own, so each test counts only itself).
struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: defers to the system allocator; the counter is a thread-local Cell.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

fn config(multibody: MultibodyAlgorithm) -> ExecutionConfig {
    ExecutionConfig {
        solver: SolverSettings {
            multibody,
            ..SolverSettings::default()
        },
        ..ExecutionConfig::default()
    }
}

#[test]
fn stage_one_executes_as_rapier_does_to_the_last_bit() {
    let envs = [
        Environment::default(),
        Environment::default()
            .with_damage(Damage::Leg(2))
            .with_friction(0.75),
        Environment::default().with_torque_scale(0.7),
    ];
    for (e, env) in envs.iter().enumerate() {
        for g in 0..3 {
            let genes = random_genes(100 + g);
            let seed = 7 * g + e as u64;
            let run =
                |algorithm| execute_with(&config(algorithm), &genes, env, seed, |_| {}).unwrap();
            // `Execution`'s PartialEq compares every f64: the same bits.
            assert_eq!(
                run(MultibodyAlgorithm::Dense),
                run(MultibodyAlgorithm::DenseAncestors),
                "gait {g} in environment {e}"
            );
        }
    }
}

/// The Ant in a world, at a random configuration and velocity, its
/// multibody's dynamics updated once by `algorithm`.
struct Configured {
    multibody: Multibody,
}

/// The Ant at its reset pose in a world of its own, its multibody built by
/// `algorithm`.
fn ant_world(algorithm: MultibodyAlgorithm) -> (PhysicsWorld, robot::ant::AntHandles) {
    let mut world = PhysicsWorld::new();
    let ant = robot::ant::build(&mut world, 1.0, ARMATURE, algorithm);
    (world, ant)
}

fn configured(seed: u64, algorithm: MultibodyAlgorithm) -> Configured {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut world, ant) = ant_world(algorithm);
    let multibody = robot::ant::randomize_configuration(&mut world, &ant, &mut rng);
    let n = multibody.ndofs();
    let mut multibody = multibody.clone();
    multibody.update_dynamics(0.005, &mut world.bodies);
    assert_eq!(MOTORS + 6, n);
    Configured { multibody }
}

/// Largest entry-wise difference over the largest entry.
fn relative_difference(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    let scale = a.iter().fold(1.0e-6f32, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// rapier3d computes in `f32` (epsilon 1.2e-7), so the 1e-9 is below
/// its resolution: the same quantities computed in another order differ by a
/// few epsilon of the largest entry (at most 4.1e-7 measured over these 20
/// configurations). This tolerance leaves a margin of 25 over that; a wrong
/// term (a missing body, a stale centre of mass) shows as 1e-3 or more.
const F32_TOLERANCE: f32 = 1.0e-5;

#[test]
fn stage_two_matrices_forces_and_solves_are_stage_ones() {
    let mut worst = [0.0f32; 5];
    for seed in 0..20 {
        let dense = configured(seed, MultibodyAlgorithm::DenseAncestors).multibody;
        let sparse = configured(seed, MultibodyAlgorithm::SparseTree).multibody;
        let pairs = [
            (dense.augmented_mass(), sparse.augmented_mass()),
            (
                dense.implicit_augmented_mass(),
                sparse.implicit_augmented_mass(),
            ),
        ];
        for (k, (a, b)) in pairs.into_iter().enumerate() {
            worst[k] = worst[k].max(relative_difference(a.as_slice(), b.as_slice()));
        }
        worst[2] = worst[2].max(relative_difference(
            dense.generalized_forces().as_slice(),
            sparse.generalized_forces().as_slice(),
        ));
        worst[3] = worst[3].max(relative_difference(
            dense.generalized_acceleration().as_slice(),
            sparse.generalized_acceleration().as_slice(),
        ));
        // M x = b for a few right-hand sides.
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
        for _ in 0..3 {
            let b = DVector::from_fn(dense.ndofs(), |_, _| rng.random_range(-1.0f32..1.0));
            let (mut x, mut y) = (b.clone(), b.clone());
            assert!(dense.inv_augmented_mass().solve_mut(&mut x));
            assert!(sparse.inv_augmented_mass().solve_mut(&mut y));
            worst[4] = worst[4].max(relative_difference(x.as_slice(), y.as_slice()));
        }
        // The implicit matrix is not symmetric (the test would not see its
        // Coriolis and gyroscopic parts if they were zero).
        let acc = sparse.implicit_augmented_mass();
        assert!((acc - acc.transpose()).amax() > 1.0e-4 * acc.amax());
    }
    for (what, w) in [
        "mass matrix",
        "implicit mass matrix",
        "generalized forces",
        "free accelerations",
        "solves",
    ]
    .iter()
    .zip(worst)
    {
        println!("{what}: largest relative difference {w:.1e}");
        assert!(w < F32_TOLERANCE, "{what}: relative difference {w:e}");
    }
}

/// Stage 3 is stage 2 but for the free accelerations: the same mass matrix
/// and generalized forces to the bit, and the accelerations the plain
/// matrix's solve of those forces (stage 1's LU, to `f32` precision), not the
/// linearly implicit one's.
#[test]
fn stage_three_solves_stage_twos_forces_with_the_plain_matrix() {
    let (mut worst_plain, mut least_implicit) = (0.0f32, f32::INFINITY);
    for seed in 0..20 {
        let plain = configured(seed, MultibodyAlgorithm::DenseAncestors).multibody;
        let sparse = configured(seed, MultibodyAlgorithm::SparseTree).multibody;
        let explicit = configured(seed, MultibodyAlgorithm::SparseTreeExplicit).multibody;
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(sparse.augmented_mass().as_slice()),
            bits(explicit.augmented_mass().as_slice()),
            "mass matrix, configuration {seed}"
        );
        assert_eq!(
            bits(sparse.generalized_forces().as_slice()),
            bits(explicit.generalized_forces().as_slice()),
            "generalized forces, configuration {seed}"
        );
        let mut a = plain.generalized_forces().clone();
        assert!(plain.inv_augmented_mass().solve_mut(&mut a));
        let accelerations = explicit.generalized_acceleration();
        worst_plain = worst_plain.max(relative_difference(a.as_slice(), accelerations.as_slice()));
        least_implicit = least_implicit.min(relative_difference(
            sparse.generalized_acceleration().as_slice(),
            accelerations.as_slice(),
        ));
    }
    println!(
        "stage 3 against the plain solve: {worst_plain:.1e}; against stage 2, at least {least_implicit:.1e}"
    );
    assert!(worst_plain < F32_TOLERANCE, "plain solve: {worst_plain:e}");
    // The implicit terms are O(dt) at these velocities (1.2e-3 at the least
    // over these configurations): far above rounding.
    assert!(
        least_implicit > 10.0 * F32_TOLERANCE,
        "implicit: {least_implicit:e}"
    );
}

#[test]
fn stages_one_to_three_do_not_allocate_in_a_substep() {
    for algorithm in [
        MultibodyAlgorithm::Dense,
        MultibodyAlgorithm::DenseAncestors,
        MultibodyAlgorithm::SparseTree,
        MultibodyAlgorithm::SparseTreeExplicit,
    ] {
        let (mut world, ant) = ant_world(algorithm);
        let multibody = world
            .multibody_joints
            .get_multibody_mut(ant.multibody)
            .unwrap();
        for v in multibody.generalized_velocity_mut().iter_mut() {
            *v = 1.0; // Fast enough that the energy guard runs too.
        }
        // The first update sizes the buffers.
        multibody.update_dynamics(0.005, &mut world.bodies);
        let before = allocations();
        for _ in 0..100 {
            multibody.forward_kinematics(&world.bodies, false);
            multibody.update_dynamics(0.005, &mut world.bodies);
            let mut b = DVector::from_element(multibody.ndofs(), 1.0f32);
            multibody.inv_augmented_mass().solve_mut(&mut b);
        }
        let made = allocations() - before;
        // The right-hand side of the solve above is the test's own: 100.
        let in_the_multibody = made - 100;
        if algorithm == MultibodyAlgorithm::Dense {
            assert!(in_the_multibody >= 100, "rapier 0.36.1 allocates ({made})");
        } else {
            assert_eq!(in_the_multibody, 0, "{algorithm:?}");
        }
    }
}

/// Stages 2 and 3 run the same seed to the same bits twice, with a damaged
/// leg, and their gaits end above ground with finite displacements.
#[test]
fn stages_two_and_three_are_deterministic() {
    let env = Environment::default().with_damage(Damage::Leg(1));
    for algorithm in [
        MultibodyAlgorithm::SparseTree,
        MultibodyAlgorithm::SparseTreeExplicit,
    ] {
        let config = config(algorithm);
        for g in 0..3 {
            let genes = random_genes(200 + g);
            let run = || execute_with(&config, &genes, &env, g, |_| {}).unwrap();
            let a = run();
            assert_eq!(a, run(), "{algorithm:?}");
            assert!(a.final_height > 0.0 && a.displacement.iter().all(|d| d.is_finite()));
        }
    }
}

/// 12 executions by `algorithm` in 3 environments hashed to one number:
/// FNV-1a over each execution's `Debug` text, whose floats print to the
/// shortest string that reads back to the same bits.
fn executions_fingerprint(algorithm: MultibodyAlgorithm) -> u64 {
    let envs = [
        Environment::default(),
        Environment::default()
            .with_damage(Damage::Leg(3))
            .with_friction(0.8),
        Environment::default().with_torque_scale(0.7),
    ];
    let config = config(algorithm);
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for (e, env) in envs.iter().enumerate() {
        for g in 0..4 {
            let genes = random_genes(300 + g);
            let run = execute_with(&config, &genes, env, 11 * g + e as u64, |_| {}).unwrap();
            for byte in format!("{run:?}").bytes() {
                hash = (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    }
    hash
}

/// The committed physics: the robot's algorithm (stage 3 since 2026-12-25)
/// fingerprinted. Every artifact of the repository (repertoires, priors,
/// tables, figures) is built on these bits, so a change to the vendored
/// rapier that moves them must rebuild those artifacts too (issue 25, item
/// 5). A speed-up meant to keep the physics keeps this.
#[test]
fn the_robots_algorithm_executes_the_committed_physics() {
    assert_eq!(
        SolverSettings::default().multibody,
        MultibodyAlgorithm::SparseTreeExplicit,
        "stage 3 is the robot's algorithm"
    );
    let hash = executions_fingerprint(MultibodyAlgorithm::SparseTreeExplicit);
    assert_eq!(
        hash,
        robot::PHYSICS_FINGERPRINT,
        "the robot's executions changed (got {hash:#018x}): rebuild what depends on them, then update robot::PHYSICS_FINGERPRINT"
    );
}

/// Stage 2 keeps the physics the artifacts before 2026-12-25 were built on
/// (the benchmarks still time it beside stage 3).
#[test]
fn stage_two_executes_the_physics_before_stage_three() {
    let hash = executions_fingerprint(MultibodyAlgorithm::SparseTree);
    assert_eq!(
        hash, STAGE_TWO_FINGERPRINT,
        "stage 2 changed (got {hash:#018x})"
    );
}

/// Stage 2's, measured at ae5fc81 (whose physics is 10ea5b9's, the
/// artifacts' build before stage 3).
const STAGE_TWO_FINGERPRINT: u64 = 0x4aaa_901c_2eb5_cb5f;
