//! The hot paths do not allocate: the Gibbs sampler's likelihood evaluations
//! (with a reused workspace) and the online append (preallocated storage).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use gp::{
    Dataset, GpModel, Kernel, KernelKind, MeanFunction, NoiseModel, OnlineConfig, OnlineGp,
    Workspace, numerics::Nalgebra,
};

/// Counts allocations made by the current thread (tests run in parallel).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    // `try_with`: the thread-local may be gone while a thread shuts down.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn likelihood_with_workspace_does_not_allocate() {
    let mut rng = common::rng(31);
    let model = GpModel::new(
        Kernel::new(KernelKind::Matern32, vec![0.8, 1.1, 1.3, 0.9, 1.6], 1.2).unwrap(),
        MeanFunction::linear(vec![0.2, -0.1, 0.3, 0.0, 0.4]),
        NoiseModel::new(0.05).unwrap(),
    )
    .unwrap();
    // Episodes of 6..20 interactions (Table I), evaluated many times.
    let episodes: Vec<Dataset> = (6..=20)
        .map(|n| common::synthetic(&mut rng, &model, n, 2.0))
        .collect();
    let mut ws = Workspace::new();
    let largest = episodes.last().unwrap();
    model
        .log_marginal_likelihood_with(largest, &mut ws)
        .unwrap(); // warm-up sizes the buffers
    let before = allocations();
    let mut total = 0.0;
    for _ in 0..10 {
        for e in &episodes {
            total += model.log_marginal_likelihood_with(e, &mut ws).unwrap();
        }
    }
    assert_eq!(
        allocations() - before,
        0,
        "the Gibbs likelihood path allocated"
    );
    assert!(total.is_finite());
}

#[test]
fn gradient_with_workspace_does_not_allocate() {
    // The dense algebra of the gradient (nalgebra's solves and the inverse
    // from the factor) runs on the workspace buffers.
    let mut rng = common::rng(33);
    let model = GpModel::new(
        Kernel::new(KernelKind::Matern32, vec![0.8, 1.1, 1.3, 0.9, 1.6], 1.2).unwrap(),
        MeanFunction::linear(vec![0.2, -0.1, 0.3, 0.0, 0.4]),
        NoiseModel::new(0.05).unwrap(),
    )
    .unwrap();
    let sets: Vec<Dataset> = [64, 20, 6, 64]
        .iter()
        .map(|&n| common::synthetic(&mut rng, &model, n, 2.0))
        .collect();
    let mut ws = Workspace::new();
    let mut grad = vec![0.0; model.n_parameters()];
    model
        .lml_gradient_with_algebra::<Nalgebra>(&sets[0], &mut ws, &mut grad)
        .unwrap(); // warm-up sizes the buffers
    let before = allocations();
    for s in &sets {
        model
            .lml_gradient_with_algebra::<Nalgebra>(s, &mut ws, &mut grad)
            .unwrap();
    }
    assert_eq!(allocations() - before, 0, "the gradient path allocated");
    assert!(grad.iter().all(|g| g.is_finite()));
}

#[test]
fn online_append_does_not_allocate() {
    let mut rng = common::rng(32);
    let candidates = common::uniform_points(&mut rng, 200, 5, 2.0);
    let model = GpModel::new(
        Kernel::isotropic(KernelKind::Matern52, 5, 1.0, 1.0).unwrap(),
        MeanFunction::linear(vec![0.1; 5]),
        NoiseModel::new(0.01).unwrap(),
    )
    .unwrap();
    let mut gp = OnlineGp::new(OnlineConfig::from_model(&model, 50), candidates).unwrap();
    let before = allocations();
    for k in 0..50 {
        gp.observe((k * 37) % 200, &[k as f64 * 0.01]).unwrap();
    }
    gp.observe_point(&[0.0; 5], &[0.0], 1.0).unwrap_err(); // full: an error, not a reallocation
    gp.truncate(10);
    gp.observe(3, &[0.5]).unwrap();
    assert_eq!(allocations() - before, 0, "the online path allocated");
}
