//! Stiff scenes (issue 6): wall time to simulate the 1,000-particle stiff
//! chain (`ks = 10⁶` N/m, `kd = 10` N·s/m, 10⁻³ kg, gravity, the
//! `chain-20` constants with 1,000 particles) for 1 s, and the stiff cloth
//! (cloth-16, springs ×1000) for 0.1 s, with backward Euler at large steps
//! versus the fastest explicit integrator at its largest stable step:
//! `cargo bench --bench stiff`. One thread.
//!
//! Backward Euler runs with its default linear solver
//! ([`Strategy::Auto`](phasespace::sim::linalg::Strategy)): the sparse
//! direct factorisation on both scenes. The same runs with block-Jacobi CG
//! (the solver before the direct one existed) are timed once and printed,
//! not benchmarked (5 s an iteration on the chain), with their CG counts;
//! the direct runs print their factorisation counts and times.
//!
//! The explicit step is 0.95 × symplectic Euler's limit on the damped
//! scene. The spring damping of both scenes is stiffness-proportional
//! (`kd/ks` the same for every spring), so each mode is a damped
//! oscillator of ratio `ζ = kd ω / (2 ks)`, on which symplectic Euler's map
//! has trace `2 − h²ω² − 2ζωh` and determinant `1 − 2ζωh`; the Jury
//! conditions give `hω < 2(√(1 + ζ²) − ζ)`, binding at `ω_max` (from the
//! scene's stiffness matrix; on the chain ζ ≈ 0.32, a limit 0.73 of the
//! undamped `2/ω_max`; on the stiff cloth ζ ≈ 9 and the limit is ≈ 1/(ζω)).
//! Per simulated second this step needs the fewest force evaluations of
//! the explicit methods (RK4's interval is √2 wider on the undamped axis
//! but costs four evaluations a step).

use criterion::{criterion_group, criterion_main, Criterion};
use phasespace::prelude::*;
use phasespace::scenes::stiff::{self, StiffChain};
use phasespace::sim::linalg::{Method, SolverSettings};
use phasespace::sim::Threads;
use std::time::Instant;

/// A scene of the benchmark: a name, a system builder, its simulated time,
/// and its spring constants for the damped explicit limit.
struct Scene {
    name: &'static str,
    build: fn() -> ParticleSystem,
    duration: f64,
    kd_over_ks: f64,
    implicit_dts: &'static [f64],
}

fn chain() -> ParticleSystem {
    let mut sys = StiffChain {
        free: 1000,
        ..StiffChain::chain20()
    }
    .system()
    .expect("valid scene");
    sys.set_threads(Threads::Single).expect("valid setting");
    sys
}

fn cloth() -> ParticleSystem {
    let mut sys = stiff::stiff_cloth(16).expect("valid scene");
    sys.set_threads(Threads::Single).expect("valid setting");
    sys
}

fn backward_euler(solver: SolverSettings) -> BackwardEuler {
    let mut settings = ImplicitSettings::new();
    settings.solver = SolverSettings {
        max_iterations: 20_000,
        ..solver
    };
    BackwardEuler::with_settings(settings)
}

fn bench_scene(c: &mut Criterion, scene: &Scene) {
    let probe = (scene.build)();
    let w = stiff::highest_frequency_of(&probe);
    let zeta = scene.kd_over_ks * w / 2.0;
    let explicit_dt = 0.95 * 2.0 * ((1.0 + zeta * zeta).sqrt() - zeta) / w;
    let explicit_steps = (scene.duration / explicit_dt).ceil() as usize;
    let explicit_dt = scene.duration / explicit_steps as f64;
    let mut group = c.benchmark_group("stiff");
    group.sample_size(10);
    for &dt in scene.implicit_dts {
        let steps = (scene.duration / dt).round() as usize;
        // Once with CG (block-Jacobi), the solver before the direct one.
        let mut sys = (scene.build)();
        let mut be = backward_euler(SolverSettings::iterative(Method::ConjugateGradient));
        let t = Instant::now();
        be.run(&mut sys, dt, steps).expect("stable");
        let cg_time = t.elapsed().as_secs_f64();
        let s = be.stats();
        eprintln!(
            "{}: backward Euler + CG, dt = {dt} s ({:.0}× the explicit step), {steps} steps: {cg_time:.3} s (one run); CG iterations mean {:.1}, max {}, total {}",
            scene.name,
            dt / explicit_dt,
            s.mean_linear_iterations(),
            s.max_linear_iterations,
            s.linear_iterations
        );
        // The default (automatic) solver.
        let mut sys = (scene.build)();
        let mut be = backward_euler(SolverSettings::default());
        let t = Instant::now();
        be.run(&mut sys, dt, steps).expect("stable");
        let direct_time = t.elapsed().as_secs_f64();
        let s = be.stats();
        let work = s.solver;
        eprintln!(
            "{}: backward Euler (auto: {} direct solves of {}), dt = {dt} s: {direct_time:.4} s (one run), {:.1}× faster than with CG; factor: {} blocks, break-even {:.1} CG iterations, {} analysis ({:.3} ms), {} factorisations ({:.1} µs each), {} refinements, {} fallbacks",
            scene.name,
            s.direct_solves,
            s.solves,
            cg_time / direct_time,
            work.factor_blocks,
            work.break_even,
            work.analyses,
            work.analysis_time.as_secs_f64() * 1e3,
            work.factorisations,
            work.factor_time.as_secs_f64() * 1e6 / work.factorisations.max(1) as f64,
            work.refinements,
            work.fallbacks
        );
        group.bench_function(format!("{} backward-euler dt={dt}", scene.name), |b| {
            b.iter(|| {
                let mut sys = (scene.build)();
                let mut be = backward_euler(SolverSettings::default());
                be.run(&mut sys, dt, steps).expect("stable");
                sys.positions()[sys.len() - 1]
            })
        });
    }
    eprintln!(
        "{}: symplectic Euler: ω_max = {w:.4e} 1/s, ζ = {zeta:.3}, dt = {explicit_dt:.4e} s, {explicit_steps} steps",
        scene.name
    );
    group.bench_function(
        format!("{} symplectic-euler at 0.95 of its limit", scene.name),
        |b| {
            b.iter(|| {
                let mut sys = (scene.build)();
                let mut se = SymplecticEuler::new();
                se.run(&mut sys, explicit_dt, explicit_steps)
                    .expect("stable");
                sys.positions()[sys.len() - 1]
            })
        },
    );
    group.finish();
}

fn stiff_scenes(c: &mut Criterion) {
    let chain_scene = StiffChain::chain20();
    bench_scene(
        c,
        &Scene {
            name: "chain-1000",
            build: chain,
            duration: 1.0,
            kd_over_ks: chain_scene.kd / chain_scene.ks,
            implicit_dts: &[1e-2, 1e-3],
        },
    );
    let cloth_scene = phasespace::scenes::cloth::Cloth::new(16).expect("valid size");
    bench_scene(
        c,
        &Scene {
            name: "stiff-cloth-16",
            build: cloth,
            duration: 0.1,
            kd_over_ks: cloth_scene.kd() / cloth_scene.ks(),
            implicit_dts: &[1e-2, 1e-3],
        },
    );
}

criterion_group!(benches, stiff_scenes);
criterion_main!(benches);
