//! Group `derivatives`: ns per evaluation of the three behaviour functions
//! of `scenes/README.md` §4 (distance, triangle area, dihedral angle), in the
//! variants `val` (C), `val+grad` (C, J) and `val+grad+hess` (C, J, H), and
//! also the runtime's fused `eval` (C, J, Ċ) and `eval_second` (+ H, ∂Ċ/∂x).
//! Inputs: coordinates uniform in [-1, 1], the parameter uniform in [0, 1],
//! from xorshift64* seeded 0x9E3779B97F4A7C15; 256 input sets cycled;
//! outputs written to a ring buffer through `black_box`. Timed by the CPU
//! time of the benchmark thread (`support/thread_time.rs`), as
//! `spring_force` is: the wall time on an idle machine, without the time
//! spent waiting for a core on a loaded one.
//!
//! Targets: no slower than the best of CasADi- and SymPy-generated C
//! (gcc -O3 -march=native) on every variant, and 1.5× faster on
//! `val+grad+hess`. Issue 3 quotes them from the earlier Intel/AVX-512
//! machine: distance 2.8 / 5.5 / 18 ns, area 3.9 / 9.6 / 59 ns, dihedral
//! 28 / 43 / 254 ns. On the 2-core AMD Zen 3 (AVX2) VM, whose speed swings
//! by up to 2.4× between runs of separate programs, the comparison to quote
//! is `benches/external/run_derivatives_interleaved.sh`: the same functions,
//! inputs and timing loop (`support/derivatives_scene.rs`, linked into the C
//! harness as a static library) timed batch after batch with the SymPy and
//! CasADi code in one process (results in `benches/external/README.md`).

// The behaviour functions are benchmarked through their generated structs.
#![allow(dead_code)]

use criterion::{criterion_group, criterion_main, Criterion};
use phasespace::prelude::*;
use std::hint::black_box;
use thread_time::ThreadTime;

#[path = "support/thread_time.rs"]
mod thread_time;

#[path = "support/derivatives_scene.rs"]
mod scene;
use scene::{inputs, Area, Dihedral, Dist, SETS};

macro_rules! bench_function_of {
    ($group:expr, $label:literal, $ty:ident, $n:literal, $param:ident) => {{
        let sets = inputs::<$n>();
        let cs: Vec<$ty> = sets
            .iter()
            .map(|(_, p)| $ty {
                particles: std::array::from_fn(|i| i),
                $param: *p,
            })
            .collect();
        let v = [Vec3::zeros(); $n];
        let mut k = 0usize;
        let mut ring_c = vec![[0.0; 1]; SETS];
        $group.bench_function(concat!($label, "/val"), |b| {
            b.iter(|| {
                k = (k + 1) % SETS;
                ring_c[k] = cs[k].value(&sets[k].0, 0.0);
                black_box(&ring_c[k]);
            })
        });
        let mut ring_g = vec![([0.0; 1], [[Vec3::zeros(); $n]; 1]); SETS];
        $group.bench_function(concat!($label, "/val+grad"), |b| {
            b.iter(|| {
                k = (k + 1) % SETS;
                cs[k].value_gradient_into(&sets[k].0, 0.0, &mut ring_g[k]);
                black_box(&ring_g[k]);
            })
        });
        let mut ring_h = vec![cs[0].value_gradient_hessian(&sets[0].0, 0.0); SETS];
        $group.bench_function(concat!($label, "/val+grad+hess"), |b| {
            b.iter(|| {
                k = (k + 1) % SETS;
                cs[k].value_gradient_hessian_into(&sets[k].0, 0.0, &mut ring_h[k]);
                black_box(&ring_h[k]);
            })
        });
        let mut ring_e = vec![cs[0].eval(&sets[0].0, &v, 0.0); SETS];
        $group.bench_function(concat!($label, "/eval"), |b| {
            b.iter(|| {
                k = (k + 1) % SETS;
                ring_e[k] = cs[k].eval(&sets[k].0, &v, 0.0);
                black_box(&ring_e[k]);
            })
        });
        let mut ring_s = vec![cs[0].eval_second(&sets[0].0, &v, 0.0); SETS];
        $group.bench_function(concat!($label, "/eval_second"), |b| {
            b.iter(|| {
                k = (k + 1) % SETS;
                ring_s[k] = cs[k].eval_second(&sets[k].0, &v, 0.0);
                black_box(&ring_s[k]);
            })
        });
    }};
}

fn derivatives(c: &mut Criterion<ThreadTime>) {
    let mut group = c.benchmark_group("derivatives");
    bench_function_of!(group, "dist", Dist, 2, r);
    bench_function_of!(group, "area", Area, 3, a0);
    bench_function_of!(group, "dihedral", Dihedral, 4, theta0);
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadTime);
    targets = derivatives
}
criterion_main!(benches);
