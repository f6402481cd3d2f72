//! A warmed-up spatial force evaluation allocates nothing.
//!
//! Invariant: the grid, its sort buffers, the sorted positions and
//! velocities and both accumulator arrays live in the force group's cache
//! and are reused, so once a scene has been evaluated, further evaluations
//! of the same scene (particles moved, count unchanged) make no heap
//! allocation. Checked with a counting global allocator over evaluations of
//! `cloud-6000` (above the parallel threshold), warmed up by integrator
//! steps, on one thread (none at all) and on a pool of two (none of ours;
//! rayon's global job queue allocates one block per 63 entries into the
//! pool from outside it, which the check allows and no more). Fails with
//! one allocation per evaluation added anywhere in the force (checked: 200
//! of 200 on one thread, 640 of 630 on two). The energy and the Jacobians
//! of the pair force (for implicit integrators) reuse a grid kept in the
//! force: warm, they allocate nothing either.

use phasespace::prelude::*;
use phasespace::sim::force::Stiffness;
use phasespace::sim::parallel::Threads;
use phasespace::sim::spatial::scene::{Cloud, DT};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, counting allocations (on every thread).
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is the system allocator's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `evaluations` force evaluations of a warmed-up
/// `cloud-6000` on `threads`, with a step between evaluations.
fn allocations_when_warm(threads: Threads, evaluations: usize) -> usize {
    let mut sys = Cloud::new(6000).system().unwrap();
    sys.set_threads(threads).unwrap();
    let mut integrator = SymplecticEuler::new();
    // Warm up: the first evaluations size every buffer (and build the pool).
    for _ in 0..3 {
        integrator.step(&mut sys, DT).unwrap();
    }
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for _ in 0..evaluations {
        sys.compute_forces().unwrap();
    }
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

/// A Jacobian sink that only sums the blocks (allocates nothing).
#[derive(Default)]
struct Sum(f64);

impl phasespace::sim::force::JacobianSink for Sum {
    fn add_block(
        &mut self,
        _i: usize,
        _j: usize,
        dfdx: &nalgebra::Matrix3<f64>,
        dfdv: &nalgebra::Matrix3<f64>,
    ) {
        self.0 += dfdx.abs().sum() + dfdv.abs().sum();
    }
}

/// Allocations made by `calls` energy and Jacobian evaluations of a
/// warmed-up `cloud-6000` on one thread, with a step between calls (the
/// steps' own allocations are not counted).
fn energy_and_jacobian_allocations(calls: usize) -> usize {
    let mut sys = Cloud::new(6000).system().unwrap();
    sys.set_threads(Threads::Single).unwrap();
    let mut integrator = SymplecticEuler::new();
    let mut sink = Sum::default();
    for _ in 0..3 {
        integrator.step(&mut sys, DT).unwrap();
        let _ = sys.energy();
        sys.add_force_jacobians(Stiffness::Definite, &mut sink);
    }
    let mut counted = 0;
    for _ in 0..calls {
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let e = sys.energy();
        sys.add_force_jacobians(Stiffness::Definite, &mut sink);
        counted += ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert!(e.total().is_finite());
        integrator.step(&mut sys, DT).unwrap();
    }
    assert!(
        sink.0.is_finite() && sink.0 != 0.0,
        "the Jacobians were visited"
    );
    counted
}

/// Jobs pushed into rayon's global queue per block it allocates: the queue
/// (crossbeam-deque's `Injector`) is a list of blocks of 63 slots, a new
/// block allocated when the last one fills.
const INJECTED_JOBS_PER_BLOCK: usize = 63;

/// One test, not one per setting: the counter sees every thread of the
/// process, so no other test may run while it counts.
#[test]
fn warm_evaluations_do_not_allocate() {
    // The energy and the Jacobians reuse the grid kept in the force: none
    // (a fresh grid per call allocates all its buffers every time).
    assert_eq!(energy_and_jacobian_allocations(50), 0);
    // One thread: nothing at all.
    assert_eq!(allocations_when_warm(Threads::Single, 200), 0);
    // Two threads: the spatial force allocates nothing either. Each
    // evaluation, called from outside the system's pool, enters it once
    // (`ThreadPool::install`), and that pushes one job into rayon's global
    // queue, which allocates a block per 63 jobs (a 1520-byte block, seen
    // by recording the sizes): rayon's, amortised, at most one per 63
    // evaluations. One allocation per evaluation would give 630.
    let evaluations = 10 * INJECTED_JOBS_PER_BLOCK;
    let allocations = allocations_when_warm(Threads::Count(2), evaluations);
    assert!(
        allocations <= evaluations / INJECTED_JOBS_PER_BLOCK + 1,
        "{allocations} allocations in {evaluations} evaluations on 2 threads"
    );
}
