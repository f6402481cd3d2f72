//! Spatial interaction forces (`cargo bench --bench spatial`), criterion
//! group `spatial`, on the `cloud-N` scene (`phasespace::sim::spatial::scene`:
//! fixed density, soft repulsion + cohesion + damping, cutoff 1.5 spacings,
//! about 14 neighbours per particle):
//!
//! * `per_particle/N`: one force evaluation, one thread, N = 10³ … 10⁶,
//!   timed by the CPU time of the benchmark thread (the work is
//!   single-threaded: on an idle machine this is the wall time, on a loaded
//!   one it leaves out the time spent waiting for a core). Throughput in
//!   particles: criterion prints the time per particle; the target is flat
//!   within 2× across the range;
//! * `crossover/{grid,brute}/N`: grid against brute force for small N, to
//!   find where the grid starts to win;
//! * `threads/{1,2}`: one evaluation of `cloud-100000` on 1 and on 2
//!   threads, wall time (target speed-up ≥ 1.7× on 2 cores).
//!
//! Two quick modes skip criterion (set the variable, run the bench):
//!
//! * `SPATIAL_RATIO=ROUNDS` measures the 2-thread over 1-thread speed-up of
//!   `cloud-100000` in one run: `ROUNDS` rounds, each timing a batch of
//!   evaluations on 1 thread and then on 2 (interleaved, so that a change of
//!   the machine's load hits both alike), and prints every round's ratio
//!   and the median (`SPATIAL_RATIO_N` changes the particle count);
//! * `SPATIAL_DRIVER=N` runs `SPATIAL_ITERS` (default 50) evaluations of
//!   `cloud-N` on `SPATIAL_THREADS` (default 1) threads and prints the CPU
//!   time per particle: a small workload for `perf stat` / `perf record`.
//!
//! The 10⁶ case takes a few seconds to set up and about a second per
//! sample; benches do not run in CI. `SPATIAL_BENCH_MAX=100000` caps N.

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_group, BenchmarkId, Criterion, Throughput};
use phasespace::prelude::*;
use phasespace::sim::parallel::Threads;
use phasespace::sim::spatial::scene::Cloud;
use phasespace::sim::spatial::PairFinder;
use std::time::{Duration, Instant};

fn cloud(n: usize, threads: Threads) -> ParticleSystem {
    let mut sys = Cloud::new(n).system().expect("valid scene");
    sys.set_threads(threads).expect("valid setting");
    // Warm up: the grid's buffers are allocated by the first evaluation.
    sys.compute_forces().expect("finite");
    sys
}

/// The CPU time of the calling thread (`CLOCK_THREAD_CPUTIME_ID`; the wall
/// clock where that clock is not available), reported like wall time.
struct ThreadTime;

#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
fn thread_time() -> Duration {
    /// `struct timespec` on 64-bit Linux.
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is Linux's.
    let ok = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0;
    assert!(ok, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

#[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
fn thread_time() -> Duration {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START.get_or_init(std::time::Instant::now).elapsed()
}

impl Measurement for ThreadTime {
    type Intermediate = Duration;
    type Value = Duration;
    fn start(&self) -> Duration {
        thread_time()
    }
    fn end(&self, start: Duration) -> Duration {
        thread_time().saturating_sub(start)
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, d: &Duration) -> f64 {
        d.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        const WALL: WallTime = WallTime;
        WALL.formatter()
    }
}

fn bench_max() -> usize {
    env_usize("SPATIAL_BENCH_MAX").unwrap_or(1_000_000)
}

fn env_usize(name: &str) -> Option<usize> {
    std::env::var(name).ok().and_then(|s| s.parse().ok())
}

fn per_particle(c: &mut Criterion<ThreadTime>) {
    let max = bench_max();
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

/// `SPATIAL_RATIO`: interleaved rounds of 1-thread and 2-thread batches.
fn ratio(rounds: usize) {
    let n = env_usize("SPATIAL_RATIO_N").unwrap_or(100_000);
    let mut one = cloud(n, Threads::Count(1));
    let mut two = cloud(n, Threads::Count(2));
    // About 0.2 s of work per batch on one thread (best of 3 probes).
    let per = (0..3)
        .map(|_| {
            let probe = Instant::now();
            one.compute_forces().expect("finite");
            probe.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    let batch = ((0.2 / per) as usize).clamp(3, 1000);
    let time = |sys: &mut ParticleSystem| {
        let start = Instant::now();
        for _ in 0..batch {
            sys.compute_forces().expect("finite");
        }
        start.elapsed().as_secs_f64() / batch as f64
    };
    let (mut t1s, mut t2s, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    for round in 0..rounds {
        // Alternate which goes first, so that neither always follows the other.
        let (t1, t2) = if round % 2 == 0 {
            let t1 = time(&mut one);
            (t1, time(&mut two))
        } else {
            let t2 = time(&mut two);
            (time(&mut one), t2)
        };
        println!(
            "round {round:2}: 1 thread {:8.3} ms, 2 threads {:8.3} ms, ratio {:.3}",
            t1 * 1e3,
            t2 * 1e3,
            t1 / t2
        );
        t1s.push(t1);
        t2s.push(t2);
        ratios.push(t1 / t2);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "cloud-{n}, {batch} evaluations per batch, {rounds} rounds: median 1 thread {:.3} ms, \
         2 threads {:.3} ms, median ratio {:.3} (target >= 1.7)",
        median(&mut t1s) * 1e3,
        median(&mut t2s) * 1e3,
        median(&mut ratios)
    );
}

/// `SPATIAL_DRIVER`: a plain loop for profilers.
fn driver(n: usize) {
    let iters = env_usize("SPATIAL_ITERS").unwrap_or(50);
    let threads = env_usize("SPATIAL_THREADS").unwrap_or(1);
    let mut sys = cloud(n, Threads::Count(threads));
    let (cpu, wall) = (thread_time(), Instant::now());
    for _ in 0..iters {
        sys.compute_forces().expect("finite");
    }
    let cpu = thread_time() - cpu;
    let wall = wall.elapsed();
    let per = |d: Duration| d.as_secs_f64() / (iters * n) as f64 * 1e6;
    println!(
        "cloud-{n}, {iters} evaluations on {threads} thread(s): {:.3} us/particle CPU of this \
         thread, {:.3} us/particle wall",
        per(cpu),
        per(wall)
    );
}

criterion_group! {
    name = cpu;
    config = Criterion::default().with_measurement(ThreadTime);
    targets = per_particle
}
criterion_group!(wall, crossover, threads);

fn main() {
    if let Some(rounds) = env_usize("SPATIAL_RATIO") {
        return ratio(rounds.max(1));
    }
    if let Some(n) = env_usize("SPATIAL_DRIVER") {
        return driver(n);
    }
    cpu();
    wall();
    Criterion::default().configure_from_args().final_summary();
}
