//! Group `parallel`: one step of the cloth-128 scene (shared/scenes §1,
//! semi-implicit Euler) on one thread and on two, and the two-thread
//! speedup (issue 5, item 3; target ≥ 1.7× on 2 cores):
//! `cargo bench --bench parallel`.
//!
//! The two runs compute the same bits (tests/parallel_determinism.rs); only
//! the time differs. The speedup line after the group is the median of the
//! ratios of 21 rounds, each a timed batch of 50 steps on one thread and
//! one on two (which goes first alternates), so that a noisy neighbour or
//! a swing of the VM's speed hits both alike (`PARALLEL_BATCH=S` sets the
//! steps per batch; `cargo bench --bench parallel -- nomatch` runs only the
//! rounds). The two-thread steps run on the system's hot team
//! (`sim/src/parallel/team.rs`). On the 2-core Zen 3 VM the ratio follows
//! the VM's phase: five runs gave 1.76–1.84 when one thread took
//! 0.46–0.50 ms per step and 1.34–1.36 when it took 0.33–0.35 ms; with the
//! rayon pool entered for every step (before the team) the same
//! alternation gave 1.48–1.76 and 1.17–1.2. With the parts cut to the
//! threads' speeds (`Executor::shares`), five runs gave 1.52–1.56 while
//! the one-thread step took 0.34–0.37 ms (2 threads 223–244 µs against
//! 275–308 with even parts), and 1.73–1.85 while both cores ran at full
//! speed. A last line prints the calling thread's share of the particles:
//! far from 0.5, the cores ran at different speeds.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use phasespace::prelude::*;
use phasespace::scenes::cloth::{self, Cloth};
use phasespace::sim::Threads;
use std::time::Instant;

const N: usize = 128;

fn system(threads: Threads) -> ParticleSystem {
    let mut sys = Cloth::new(N).expect("valid size").system();
    sys.set_threads(threads).expect("valid setting");
    // Warm up: the spring group derives its layout and schedule, the pool
    // starts its threads.
    SymplecticEuler::new()
        .step(&mut sys, cloth::DT)
        .expect("stable");
    sys
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn parallel_cloth(c: &mut Criterion) {
    let scene = Cloth::new(N).expect("valid size");
    let mut group = c.benchmark_group("parallel");
    group.throughput(Throughput::Elements(scene.spring_count() as u64));
    for (name, threads) in [
        ("threads=1", Threads::Single),
        ("threads=2", Threads::Count(2)),
    ] {
        let mut sys = system(threads);
        let mut integrator = SymplecticEuler::new();
        group.bench_function(format!("cloth-{N}/{name}"), |b| {
            b.iter(|| integrator.step(&mut sys, cloth::DT).expect("stable"))
        });
    }
    group.finish();

    let mut one = system(Threads::Single);
    let mut two = system(Threads::Count(2));
    let mut integrator = SymplecticEuler::new();
    let steps: usize = std::env::var("PARALLEL_BATCH")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let mut batch = |sys: &mut ParticleSystem| {
        let start = Instant::now();
        integrator.run(sys, cloth::DT, steps).expect("stable");
        start.elapsed().as_secs_f64() / steps as f64
    };
    let (mut t1, mut t2, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    let mut share = Vec::new();
    for round in 0..21 {
        // Which goes first alternates, so that neither always follows the
        // other.
        let (a, b) = if round % 2 == 0 {
            let a = batch(&mut one);
            (a, batch(&mut two))
        } else {
            let b = batch(&mut two);
            (batch(&mut one), b)
        };
        t1.push(a);
        t2.push(b);
        ratios.push(a / b);
        share.extend(two.thread_shares().first().copied());
    }
    let (m1, m2) = (median(t1), median(t2));
    println!(
        "parallel/cloth-{N}: 1 thread {:.1} µs/step, 2 threads {:.1} µs/step (medians), \
         speedup {:.2}x (median of the 21 rounds' ratios; ratio of the medians {:.2}x)",
        m1 * 1e6,
        m2 * 1e6,
        median(ratios),
        m1 / m2
    );
    // The team cuts the particles to its threads' speeds: a share far from
    // 0.5 means the two cores ran at different speeds, which bounds the
    // speed-up below 2 whatever the schedule (1 + the slower one's speed
    // relative to the faster one).
    if !share.is_empty() {
        println!(
            "parallel/cloth-{N}: the calling thread's share of the particles, median {:.3} \
             (range {:.3}-{:.3})",
            median(share.clone()),
            share.iter().copied().fold(f64::INFINITY, f64::min),
            share.iter().copied().fold(0.0, f64::max)
        );
    }
}

criterion_group!(benches, parallel_cloth);
criterion_main!(benches);
