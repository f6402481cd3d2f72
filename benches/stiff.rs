//! Stiff chain (issue 6): wall time to simulate 1 s of the 1,000-particle
//! stiff chain (`ks = 10⁶` N/m, `kd = 10` N·s/m, 10⁻³ kg, gravity, the
//! `chain-20` constants with 1,000 particles) with backward Euler at large
//! steps versus the fastest explicit integrator at its largest stable step:
//! `cargo bench --bench stiff`.
//!
//! The explicit step is 0.95 × symplectic Euler's limit on the damped
//! chain. Its spring damping is stiffness-proportional, so each mode is a
//! damped oscillator of ratio `ζ = kd ω / (2 ks)`, on which symplectic
//! Euler's map has trace `2 − h²ω² − 2ζωh` and determinant `1 − 2ζωh`;
//! the Jury conditions give `hω < 2(√(1 + ζ²) − ζ)`, binding at `ω_max`
//! (from the chain's stiffness matrix; ζ ≈ 0.32, so the limit is 0.73 of
//! the undamped `2/ω_max`). Per simulated second this step
//! needs the fewest force evaluations of the explicit methods (RK4's
//! interval is √2 wider but costs four evaluations a step). The CG
//! iteration counts of backward Euler are printed before the timings.

use criterion::{criterion_group, criterion_main, Criterion};
use phasespace::prelude::*;
use phasespace::scenes::stiff::StiffChain;

fn chain() -> StiffChain {
    StiffChain {
        free: 1000,
        ..StiffChain::chain20()
    }
}

fn stiff(c: &mut Criterion) {
    let scene = chain();
    let w = scene.highest_frequency();
    let zeta = scene.kd * w / (2.0 * scene.ks);
    let explicit_dt = 0.95 * 2.0 * ((1.0 + zeta * zeta).sqrt() - zeta) / w;
    let explicit_steps = (1.0 / explicit_dt).ceil() as usize;
    let explicit_dt = 1.0 / explicit_steps as f64;
    let mut group = c.benchmark_group("stiff");
    group.sample_size(10);
    for be_dt in [1e-2f64, 1e-3] {
        let steps = (1.0 / be_dt).round() as usize;
        let mut sys = scene.system().expect("valid scene");
        let mut be = BackwardEuler::new();
        be.run(&mut sys, be_dt, steps).expect("stable");
        let s = be.stats();
        eprintln!(
            "backward Euler, dt = {be_dt} s ({:.0}× the explicit step): {steps} steps, CG iterations mean {:.1}, max {}, total {}",
            be_dt / explicit_dt,
            s.mean_linear_iterations(),
            s.max_linear_iterations,
            s.linear_iterations
        );
        group.bench_function(format!("backward-euler dt={be_dt}"), |b| {
            b.iter(|| {
                let mut sys = scene.system().expect("valid scene");
                let mut be = BackwardEuler::new();
                be.run(&mut sys, be_dt, steps).expect("stable");
                sys.positions()[1000]
            })
        });
    }
    eprintln!(
        "symplectic Euler: ω_max = {w:.4e} 1/s, dt = {explicit_dt:.4e} s, {explicit_steps} steps"
    );
    group.bench_function("symplectic-euler at 0.95 of its limit", |b| {
        b.iter(|| {
            let mut sys = scene.system().expect("valid scene");
            let mut se = SymplecticEuler::new();
            se.run(&mut sys, explicit_dt, explicit_steps)
                .expect("stable");
            sys.positions()[1000]
        })
    });
    group.finish();
}

criterion_group!(benches, stiff);
criterion_main!(benches);
