//! Time per step of the cloth-N scene (shared/scenes §1), semi-implicit
//! Euler, one thread: `cargo bench --bench cloth`.
//!
//! Reference figures (float64, the same scene): on the Intel/AVX-512
//! machine the issue was written on, NVIDIA Warp and Taichi on CPU took
//! 0.27–0.35 ms/step at N = 64 and 1.2–1.3 ms/step at N = 128. On a 2-core
//! AMD Zen 3 (AVX2) they were measured side by side with ours by
//! `benches/external/run_cloth.sh`; its README has the figures.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use phasespace::prelude::*;
use phasespace::scenes::cloth::{self, Cloth};
use phasespace::sim::Threads;

fn cloth_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("cloth");
    for n in [32, 64, 128] {
        let scene = Cloth::new(n).expect("valid size");
        let mut sys = scene.system();
        // The single-thread figure (issue 2); benches/parallel.rs has two.
        sys.set_threads(Threads::Single).expect("valid setting");
        let mut integrator = SymplecticEuler::new();
        // Warm up: the spring group derives its layout on the first step.
        integrator.step(&mut sys, cloth::DT).expect("stable");
        group.throughput(Throughput::Elements(scene.spring_count() as u64));
        // One step per iteration on the same system: the hanging cloth
        // settles and stays finite however many steps criterion takes.
        group.bench_function(format!("N={n}"), |b| {
            b.iter(|| integrator.step(&mut sys, cloth::DT).expect("stable"))
        });
    }
    group.finish();
}

criterion_group!(benches, cloth_step);
criterion_main!(benches);
