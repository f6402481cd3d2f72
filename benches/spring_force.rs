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
//! * **Same kernel, where it applies.** On a CPU with AVX2 and without
//!   AVX-512 the generated distance group runs on the hand-written
//!   spring's batched kernel with its own lane program as the law
//!   (`sim/src/force/energy/pairs.rs`), so `spring_force` then compares
//!   the two laws alone. With the compiler's force program
//!   (`Constraint::force_lanes`) as the law: 1.00–1.055 (median 1.03 of 12
//!   runs) on the Zen 3 VM (1.16–1.21 with the lane program's `C`, `J`,
//!   `Ċ`, then `s J`).
//!
//! `SPRING_RATIO=ROUNDS cargo bench --bench spring_force` measures the
//! ratio generated / hand-written in one run instead: `ROUNDS` rounds of
//! about 0.4 s, each alternating batches of about 10 ms of the two forms,
//! and prints every round's ratio and the medians. On a VM whose speed
//! swings within a fraction of a second this is far steadier than two
//! separate criterion estimates. (Alternating single evaluations would be
//! steadier still but measures something else: each form would start
//! every evaluation from the other's cache contents.)
//!
//! Both are timed by the CPU time of the benchmark thread
//! ([`ThreadTime`]): the work is single-threaded, so on an idle machine
//! this is the wall time, and on a loaded one (a shared 2-core VM) it
//! leaves out the time the thread waits for a core.

use criterion::measurement::Measurement;
use criterion::{criterion_group, Criterion, Throughput};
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
    if let Some(rounds) = ratio_rounds() {
        let mut eval = |generated_form: bool| {
            f.iter_mut().for_each(|e| *e = Vec3::zeros());
            if generated_form {
                EnergyForce::apply_all(black_box(&generated), &mut gen_cache, &ctx, &mut f);
            } else {
                DampedSpring::apply_all(black_box(&hand), &mut hand_cache, &ctx, &mut f);
            }
            black_box(&f);
        };
        return parallel::scoped(Par::SEQUENTIAL, || ratio(name, rounds, &mut eval));
    }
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

/// `SPRING_RATIO`, when set: the number of rounds of [`ratio`].
fn ratio_rounds() -> Option<usize> {
    let rounds = std::env::var("SPRING_RATIO").ok()?;
    Some(rounds.parse::<usize>().expect("SPRING_RATIO=ROUNDS").max(1))
}

/// Rounds of alternating short batches of `eval(false)` (hand-written)
/// and `eval(true)` (generated), each timed by the thread's CPU time: each
/// round's ratio of the total times, generated / hand-written, and the
/// medians. A batch is about 10 ms of evaluations of one form, the first of
/// them untimed (it finds the other form's data in the caches); which form
/// goes first alternates. Short batches expose both forms to the same
/// swings of the machine's speed, and each is timed as it runs in a
/// simulation, one evaluation after another.
fn ratio(name: &str, rounds: usize, eval: &mut dyn FnMut(bool)) {
    let clock = ThreadTime;
    let mut time = |generated_form: bool, batch: usize| {
        eval(generated_form);
        let start = clock.start();
        for _ in 0..batch {
            eval(generated_form);
        }
        clock.to_f64(&clock.end(start))
    };
    // Batches of about 10 ms, rounds of about 0.4 s (best of 3 probes of
    // the hand-written form).
    let per = (0..3).map(|_| time(false, 1)).fold(f64::INFINITY, f64::min);
    let batch = ((1e7 / per) as usize).clamp(2, 10_000);
    let pairs = 20;
    let (mut th, mut tg, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for round in 0..rounds {
        let (mut h, mut g) = (0.0, 0.0);
        for k in 0..pairs {
            let first = (round + k) % 2 == 1;
            let t = time(first, batch);
            let u = time(!first, batch);
            let (hk, gk) = if first { (u, t) } else { (t, u) };
            h += hk;
            g += gk;
        }
        let (h, g) = (h / (pairs * batch) as f64, g / (pairs * batch) as f64);
        println!(
            "{name} round {round:2}: handwritten {:8.1} us, generated {:8.1} us, ratio {:.3}",
            h * 1e-3,
            g * 1e-3,
            g / h
        );
        th.push(h);
        tg.push(g);
        ratios.push(g / h);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "{name}: {pairs} pairs of batches of {batch} per round, {rounds} rounds: median handwritten \
         {:.1} us, generated {:.1} us, median ratio generated/handwritten {:.3} (target <= 1.05)",
        median(&mut th) * 1e-3,
        median(&mut tg) * 1e-3,
        median(&mut ratios)
    );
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
fn main() {
    benches();
    if ratio_rounds().is_none() {
        Criterion::default().configure_from_args().final_summary();
    }
}
