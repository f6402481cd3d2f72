//! Spatial interaction forces (`cargo bench --bench spatial`), criterion
//! group `spatial`, on the `cloud-N` scene (`phasespace::sim::spatial::scene`:
//! fixed density, soft repulsion + cohesion + damping, cutoff 1.5 spacings,
//! about 14 neighbours per particle):
//!
//! * `per_particle/N`: one force evaluation, one thread, N = 10³ … 10⁶
//!   (throughput in particles: criterion prints the time per particle; the
//!   target is flat within 2× across the range);
//! * `crossover/{grid,brute}/N`: grid against brute force for small N, to
//!   find where the grid starts to win;
//! * `threads/{1,2}`: one evaluation of `cloud-100000` on 1 and on 2
//!   threads (target speed-up ≥ 1.7× on 2 cores).
//!
//! The 10⁶ case takes a few seconds to set up and about a second per
//! sample; benches do not run in CI. `SPATIAL_BENCH_MAX=100000` caps N.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use phasespace::prelude::*;
use phasespace::sim::parallel::Threads;
use phasespace::sim::spatial::scene::Cloud;
use phasespace::sim::spatial::PairFinder;
use std::time::Duration;

fn cloud(n: usize, threads: Threads) -> ParticleSystem {
    let mut sys = Cloud::new(n).system().expect("valid scene");
    sys.set_threads(threads).expect("valid setting");
    // Warm up: the grid's buffers are allocated by the first evaluation.
    sys.compute_forces().expect("finite");
    sys
}

fn per_particle(c: &mut Criterion) {
    let max: usize = std::env::var("SPATIAL_BENCH_MAX")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let mut group = c.benchmark_group("spatial/per_particle");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(4));
    for n in [1_000, 10_000, 100_000, 1_000_000]
        .into_iter()
        .filter(|&n| n <= max)
    {
        let mut sys = cloud(n, Threads::Single);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| sys.compute_forces().expect("finite"))
        });
    }
    group.finish();
}

fn crossover(c: &mut Criterion) {
    let mut group = c.benchmark_group("spatial/crossover");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(2));
    for n in [25, 50, 100, 200, 400, 800, 1600] {
        for (name, finder) in [
            ("grid", PairFinder::Grid),
            ("brute", PairFinder::BruteForce),
        ] {
            let scene = Cloud::new(n);
            let (x, v) = scene.state();
            let mut sys = ParticleSystem::new();
            for (x, v) in x.into_iter().zip(v) {
                sys.add_particle(phasespace::sim::spatial::scene::MASS, x, v)
                    .expect("valid");
            }
            sys.add_force(scene.force().expect("valid").with_finder(finder))
                .expect("valid");
            sys.set_threads(Threads::Single).expect("valid");
            sys.compute_forces().expect("finite");
            group.bench_function(BenchmarkId::new(name, n), |b| {
                b.iter(|| sys.compute_forces().expect("finite"))
            });
        }
    }
    group.finish();
}

fn threads(c: &mut Criterion) {
    let mut group = c.benchmark_group("spatial/threads");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(4));
    for t in [1, 2] {
        let mut sys = cloud(100_000, Threads::Count(t));
        group.bench_function(BenchmarkId::new("cloud-100000", t), |b| {
            b.iter(|| sys.compute_forces().expect("finite"))
        });
    }
    group.finish();
}

criterion_group!(spatial, per_particle, crossover, threads);
criterion_main!(spatial);
