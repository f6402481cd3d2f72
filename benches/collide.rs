//! What collision handling costs a scene that does not collide (DESIGN:
//! "leave out what a scene does not need").
//!
//! Group `collide_overhead`, cloth-32 under semi-implicit Euler, 20 steps
//! of `dt = 1/2000` s per iteration:
//!
//! * `plain` — the bare integrator on the scene as it is;
//! * `wrapped_no_planes` — the same integrator inside the collision stepper
//!   ([`Colliding`]) but no planes: one branch per step and per evaluation;
//! * `far_floor` — the stepper and one floor 100 m below: the contact test
//!   in every force evaluation and the detection passes of every step.
//!
//! The first two must be indistinguishable.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use phasespace::prelude::*;
use phasespace::scenes::cloth::{self, Cloth};
use phasespace::sim::collide::{Colliding, PlaneCollider, Policy};

const STEPS: usize = 20;

fn bench(c: &mut Criterion) {
    let scene = Cloth::new(32).unwrap();
    let base = scene.system();
    let mut with_floor = base.clone();
    with_floor.add_plane(PlaneCollider::floor(-100.0, 0.5).unwrap());

    let mut group = c.benchmark_group("collide_overhead");
    group.bench_function("plain", |b| {
        let mut integrator = SymplecticEuler::new();
        b.iter_batched_ref(
            || base.clone(),
            |sys| integrator.run(sys, cloth::DT, STEPS).unwrap(),
            BatchSize::LargeInput,
        )
    });
    group.bench_function("wrapped_no_planes", |b| {
        let mut stepper = Colliding::new(SymplecticEuler::new(), Policy::Rollback);
        b.iter_batched_ref(
            || base.clone(),
            |sys| stepper.run(sys, cloth::DT, STEPS).unwrap(),
            BatchSize::LargeInput,
        )
    });
    group.bench_function("far_floor", |b| {
        let mut stepper = Colliding::new(SymplecticEuler::new(), Policy::Rollback);
        b.iter_batched_ref(
            || with_floor.clone(),
            |sys| stepper.run(sys, cloth::DT, STEPS).unwrap(),
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
