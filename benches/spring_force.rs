//! Group `spring_force`: the force of 100,000 distance springs on the same
//! storage, hand-written (eq. 1, `DampedSpring`) against generated
//! (`#[constraint]` distance, `EnergyForce<Distance, 2, 1>`). Target: the
//! generated force within 1.05× of the hand-written one.
//!
//! The comparison is kept even:
//!
//! * **Same storage and work.** Both read the same positions and
//!   velocities and add into the same accumulators, zeroed inside the timed
//!   loop for both; each group's layout (`prepare`) is derived once,
//!   outside the timing, as a particle system does when the forces change.
//! * **Same threads.** Both run under `parallel::scoped(Par::SEQUENTIAL)`:
//!   one thread, whatever the machine.
//! * **Same layout opportunities.** In `spring_force` the springs form
//!   runs, as a chain's or a cloth's rows and columns do: springs
//!   `(a, a + 1)` for every particle, then `(a, a + 8)`, each family with
//!   one rest length, so that the hand-written kernel's runs (which need
//!   equal constants) and the generated group's runs both apply.
//!   `spring_force_scattered` is the other extreme: random pairs with
//!   random rest lengths, where neither can batch and both run their
//!   force-by-force loops.
//!
//! Both are timed by the CPU time of the benchmark thread
//! ([`ThreadTime`]): the work is single-threaded, so on an idle machine
//! this is the wall time, and on a loaded one (a shared 2-core VM) it
//! leaves out the time the thread waits for a core.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use phasespace::prelude::*;
use phasespace::sim::constraint::Distance;
use phasespace::sim::parallel::{self, Par};
use std::hint::black_box;
use thread_time::ThreadTime;

#[path = "support/thread_time.rs"]
mod thread_time;

const SPRINGS: usize = 100_000;
const PARTICLES: usize = 50_000;
const KS: f64 = 100.0;
const KD: f64 = 0.5;

/// xorshift64*: a small deterministic generator.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Time both forms of the springs `pairs` (a, b, rest) in group `name`.
fn compare(
    c: &mut Criterion<ThreadTime>,
    name: &str,
    pairs: &[(usize, usize, f64)],
    rng: &mut Rng,
) {
    let x: Vec<Vec3> = (0..PARTICLES)
        .map(|_| Vec3::new(rng.unit(), rng.unit(), rng.unit()))
        .collect();
    let v: Vec<Vec3> = (0..PARTICLES)
        .map(|_| Vec3::new(rng.unit(), rng.unit(), rng.unit()))
        .collect();
    let mass = vec![1.0; PARTICLES];
    let hand: Vec<DampedSpring> = pairs
        .iter()
        .map(|&(a, b, r)| DampedSpring::new(a, b, r, KS, KD))
        .collect();
    let generated: Vec<EnergyForce<Distance, 2, 1>> = pairs
        .iter()
        .map(|&(a, b, r)| {
            Distance {
                particles: [a, b],
                r,
            }
            .spring(KS, KD)
        })
        .collect();
    let ctx = ForceContext {
        x: &x,
        v: &v,
        mass: &mass,
        t: 0.0,
    };
    let mut f = vec![Vec3::zeros(); PARTICLES];
    let mut group = c.benchmark_group(name);
    group.throughput(Throughput::Elements(pairs.len() as u64));
    // The layouts, derived once (and used once, so that the schedules
    // built on first use are not timed).
    let mut hand_cache = Default::default();
    DampedSpring::prepare(&hand, &mut hand_cache);
    DampedSpring::apply_all(&hand, &mut hand_cache, &ctx, &mut f);
    let mut gen_cache = Default::default();
    EnergyForce::prepare(&generated, &mut gen_cache);
    EnergyForce::apply_all(&generated, &mut gen_cache, &ctx, &mut f);
    group.bench_function("handwritten", |bench| {
        let cache = &mut hand_cache;
        parallel::scoped(Par::SEQUENTIAL, || {
            bench.iter(|| {
                f.iter_mut().for_each(|e| *e = Vec3::zeros());
                DampedSpring::apply_all(black_box(&hand), cache, &ctx, &mut f);
                black_box(&f);
            })
        })
    });
    group.bench_function("generated", |bench| {
        let cache = &mut gen_cache;
        parallel::scoped(Par::SEQUENTIAL, || {
            bench.iter(|| {
                f.iter_mut().for_each(|e| *e = Vec3::zeros());
                EnergyForce::apply_all(black_box(&generated), cache, &ctx, &mut f);
                black_box(&f);
            })
        })
    });
    group.finish();
}

fn spring_force(c: &mut Criterion<ThreadTime>) {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    // Neighbouring pairs, like a chain or a cloth's rows and columns: every
    // particle to the next (rest 0.5), then to the eighth next (rest 0.75).
    let runs: Vec<(usize, usize, f64)> = (0..SPRINGS)
        .map(|s| {
            let family = s / PARTICLES;
            let a = s % PARTICLES;
            let b = (a + 1 + family * 7) % PARTICLES;
            (a, b, [0.5, 0.75][family % 2])
        })
        .collect();
    compare(c, "spring_force", &runs, &mut rng);
    // Random pairs with random rest lengths: no runs for either.
    let scattered: Vec<(usize, usize, f64)> = (0..SPRINGS)
        .map(|_| {
            let a = (rng.next() % PARTICLES as u64) as usize;
            let b = (a + 1 + (rng.next() % (PARTICLES as u64 - 1)) as usize) % PARTICLES;
            (a, b, 0.5 + 0.25 * rng.unit())
        })
        .collect();
    compare(c, "spring_force_scattered", &scattered, &mut rng);
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadTime);
    targets = spring_force
}
criterion_main!(benches);
