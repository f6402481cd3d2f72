//! Empirical order of convergence, tolerance proportionality and energy
//! behaviour of the integrators, against the closed form of the `oscillator`
//! scene (`shared/scenes/README.md` §2: `m = 1, k = 100, c = 0.5`,
//! `x₀ = 1, v₀ = 0`, `t ∈ [0, 10]`).
//!
//! Error measure (the scene's): `max |x_num(t_k) − x(t_k)|` over the 1000
//! sample times `t_k = 10 k/999`. Fixed-step runs use `n_steps` a multiple
//! of 999 so that the samples are grid points; the adaptive methods sample
//! their dense output. The order is the least-squares slope of `ln error`
//! against `ln dt` over a sweep in the asymptotic regime (`hω` small enough
//! that the leading error term dominates, large enough to stay above
//! rounding), and must be within ±0.15 of theory (±0.5 for DOP853).

use std::ops::ControlFlow;

use phasespace::prelude::*;
use phasespace::sim::scenes::oscillator::{sample_times, Oscillator, DURATION};

/// Max error over the sample times of a fixed-step run of `n_steps` steps.
fn fixed_step_error(integrator: &mut dyn Integrator, n_steps: usize) -> f64 {
    assert_eq!(n_steps % 999, 0, "samples must be grid points");
    let scene = Oscillator::damped();
    let mut sys = scene.system();
    let dt = DURATION / n_steps as f64;
    let stride = n_steps / 999;
    let mut worst: f64 = 0.0;
    for s in 1..=n_steps {
        integrator.step(&mut sys, dt).expect("stable step");
        if s % stride == 0 {
            let t_k = DURATION * (s / stride) as f64 / 999.0;
            worst = worst.max((sys.positions()[0].x - scene.position(t_k)).abs());
        }
    }
    worst
}

/// Integrate the damped scene with `solve` and sample the dense output at
/// the 1000 sample times: (max error, evaluations, accepted, rejected).
fn dense_run<P: EmbeddedPair>(integrator: &mut AdaptiveRk<P>) -> (f64, u64, StepStats) {
    let scene = Oscillator::damped();
    let mut sys = scene.system();
    let times = sample_times();
    let mut next = 0;
    let mut worst: f64 = 0.0;
    integrator
        .solve(&mut sys, DURATION, |step| {
            while next < times.len() && times[next] <= step.t1() {
                let x = step.component(0, times[next]).expect("component 0 is x");
                worst = worst.max((x - scene.position(times[next])).abs());
                next += 1;
            }
            ControlFlow::Continue(())
        })
        .expect("the scene integrates");
    assert_eq!(next, times.len(), "every sample time was covered");
    assert_eq!(sys.time(), DURATION);
    (worst, sys.evaluations(), integrator.stats())
}

/// The same through `sample` (scipy's `t_eval`): dense-output stages only
/// for steps that contain a sample time.
fn sampled_run<P: EmbeddedPair>(integrator: &mut AdaptiveRk<P>) -> (f64, u64, StepStats) {
    let scene = Oscillator::damped();
    let mut sys = scene.system();
    let times = sample_times();
    let mut count = 0;
    let mut worst: f64 = 0.0;
    integrator
        .sample(&mut sys, &times, |k, t, y| {
            assert_eq!((k, t), (count, times[count]));
            worst = worst.max((y[0] - scene.position(t)).abs());
            count += 1;
            ControlFlow::Continue(())
        })
        .expect("the scene integrates");
    assert_eq!(count, times.len(), "every sample time was reported");
    assert_eq!(sys.time(), DURATION);
    (worst, sys.evaluations(), integrator.stats())
}

/// Least-squares slope of `ln e` against `ln h`.
fn slope(h: &[f64], e: &[f64]) -> f64 {
    let n = h.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = h.iter().zip(e).map(|(h, e)| (h.ln(), e.ln())).unzip();
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

/// `(h, error)` pairs in scientific notation.
fn show(runs: &[(f64, f64)]) -> String {
    let pairs: Vec<String> = runs
        .iter()
        .map(|(h, e)| format!("({h:.3e}, {e:.3e})"))
        .collect();
    pairs.join(" ")
}

/// Measure the order of `make()` over `n_steps = 999·m` for each `m`.
fn measured_order(
    make: fn() -> Box<dyn Integrator>,
    multiples: &[usize],
) -> (f64, Vec<(f64, f64)>) {
    let runs: Vec<(f64, f64)> = multiples
        .iter()
        .map(|&m| {
            let n = 999 * m;
            (DURATION / n as f64, fixed_step_error(make().as_mut(), n))
        })
        .collect();
    let (h, e): (Vec<f64>, Vec<f64>) = runs.iter().copied().unzip();
    (slope(&h, &e), runs)
}

fn assert_order(name: &str, make: fn() -> Box<dyn Integrator>, multiples: &[usize], theory: f64) {
    let (p, runs) = measured_order(make, multiples);
    println!(
        "{name}: measured order {p:.3} (theory {theory}); (dt, error) = {}",
        show(&runs)
    );
    assert!(
        (p - theory).abs() <= 0.15,
        "{name}: measured order {p:.3}, theory {theory}; runs (dt, error) = {runs:?}"
    );
}

// Sweeps: Euler's amplitude error grows like exp(Tω²h/2) = exp(500 h), so it
// needs h ≲ 10⁻⁴ to be asymptotic; the others are asymptotic from h ≈ 10⁻²
// (RK4: error ≈ 10⁴ h⁴, 10⁻⁵ … 10⁻⁹ over the sweep, far above rounding).

#[test]
fn explicit_euler_is_first_order() {
    assert_order(
        "euler",
        || Box::new(Euler::new()),
        &[128, 256, 512, 1024],
        1.0,
    );
}

#[test]
fn midpoint_is_second_order() {
    assert_order(
        "midpoint",
        || Box::new(Midpoint::new()),
        &[4, 8, 16, 32, 64],
        2.0,
    );
}

#[test]
fn rk4_is_fourth_order() {
    assert_order("rk4", || Box::new(Rk4::new()), &[1, 2, 4, 8, 16], 4.0);
}

#[test]
fn symplectic_euler_is_first_order() {
    assert_order(
        "symplectic-euler",
        || Box::new(SymplecticEuler::new()),
        &[8, 16, 32, 64, 128],
        1.0,
    );
}

#[test]
fn velocity_verlet_is_second_order() {
    assert_order(
        "verlet",
        || Box::new(VelocityVerlet::new()),
        &[4, 8, 16, 32, 64],
        2.0,
    );
}

/// DOP853 on fixed steps (no error control), sampled through its dense
/// output: the global error at the grid is `O(h⁸)` and the interpolant adds
/// a local `O(h⁸)`, so the slope is 8. The sweep `hω ∈ [0.16, 0.4]` keeps the
/// error between ~10⁻⁶ and ~10⁻¹⁰, well above rounding (~10⁻¹⁴).
#[test]
fn dop853_is_eighth_order_on_fixed_steps() {
    let runs: Vec<(f64, f64)> = [250usize, 300, 360, 430, 520, 625]
        .iter()
        .map(|&n| {
            let h = DURATION / n as f64;
            let mut dop = Dop853::fixed_step(h).expect("valid step");
            let (err, evals, stats) = dense_run(&mut dop);
            assert_eq!(stats.accepted as usize, n, "one step of h each");
            assert_eq!(stats.rejected, 0);
            // FSAL: the first derivative once, then 12 + 3 (dense) per step.
            assert_eq!(evals, 1 + 15 * n as u64);
            (h, err)
        })
        .collect();
    let (h, e): (Vec<f64>, Vec<f64>) = runs.iter().copied().unzip();
    let p = slope(&h, &e);
    println!(
        "dop853 fixed steps: measured order {p:.3}; (h, error) = {}",
        show(&runs)
    );
    assert!(
        (p - 8.0).abs() <= 0.5,
        "dop853: measured order {p:.3}; runs {runs:?}"
    );
}

/// The same through `Integrator::step` (no dense output), with the error
/// taken at every grid point against the closed form (with n a multiple of
/// 999 the error would already sit at the rounding floor).
#[test]
fn dop853_fixed_step_grid_error_is_eighth_order() {
    let scene = Oscillator::damped();
    let runs: Vec<(f64, f64)> = [200usize, 240, 290, 350]
        .iter()
        .map(|&n| {
            let h = DURATION / n as f64;
            let mut dop = Dop853::fixed_step(h).expect("valid step");
            let mut sys = scene.system();
            let mut worst: f64 = 0.0;
            for s in 1..=n {
                dop.step(&mut sys, h).expect("stable step");
                let t = DURATION * s as f64 / n as f64;
                worst = worst.max((sys.positions()[0].x - scene.position(t)).abs());
            }
            assert_eq!(
                sys.evaluations(),
                1 + 12 * n as u64,
                "12 evaluations per step (FSAL)"
            );
            (h, worst)
        })
        .collect();
    let (h, e): (Vec<f64>, Vec<f64>) = runs.iter().copied().unzip();
    let p = slope(&h, &e);
    println!(
        "dop853 fixed steps at grid points: measured order {p:.3}; (h, error) = {}",
        show(&runs)
    );
    assert!(
        (p - 8.0).abs() <= 0.5,
        "dop853 grid: measured order {p:.3}; runs {runs:?}"
    );
}

/// DOPRI5 with `rtol = 10⁻¹¹`, `atol = rtol · 10⁻³` reaches a max error
/// below 10⁻⁹ at all 1000 sample times through its 4th-order dense output.
#[test]
fn dopri5_tight_tolerance_reaches_1e9_with_dense_output() {
    let mut dopri = Dopri5::with_tolerances(1e-11, 1e-14).expect("valid tolerances");
    let (err, evals, stats) = dense_run(&mut dopri);
    println!(
        "dopri5 rtol 1e-11: max error {err:.3e}, {evals} evaluations, {} accepted, {} rejected",
        stats.accepted, stats.rejected
    );
    assert!(err < 1e-9, "dopri5: max error {err:e} ≥ 1e-9");
    // FSAL: 6 per attempt, plus f(t₀) and 1–3 probes of the initial step.
    let overhead = evals - 6 * (stats.accepted + stats.rejected);
    assert!(
        (2..=4).contains(&overhead),
        "{overhead} evaluations outside the steps"
    );
}

/// The work-precision sweep of the scene (`rtol = 10⁻³ … 10⁻¹³`,
/// `atol = rtol · 10⁻³`), printed as a table next to scipy's DOP853 on the
/// same problem (scipy 1.17.1, `solve_ivp(method="DOP853", t_eval=…)`).
#[test]
fn dop853_tolerance_sweep_table() {
    // (rtol, scipy max error, scipy evaluations)
    const SCIPY: [(f64, f64, u64); 11] = [
        (1e-3, 1.18e-3, 701),
        (1e-4, 1.29e-4, 911),
        (1e-5, 1.32e-5, 1166),
        (1e-6, 1.21e-6, 1526),
        (1e-7, 1.59e-7, 2006),
        (1e-8, 1.35e-8, 2666),
        (1e-9, 1.35e-9, 3533),
        (1e-10, 1.36e-10, 4688),
        (1e-11, 1.25e-11, 6263),
        (1e-12, 1.37e-12, 8360),
        (1e-13, 1.45e-13, 11195),
    ];
    println!("| rtol | max error | evaluations | accepted | rejected | scipy error | scipy evaluations |");
    println!("|---|---|---|---|---|---|---|");
    let mut last_err = f64::INFINITY;
    for (rtol, s_err, s_evals) in SCIPY {
        let mut dop = Dop853::with_tolerances(rtol, rtol * 1e-3).expect("valid tolerances");
        let (err, evals, stats) = sampled_run(&mut dop);
        println!(
            "| {rtol:.0e} | {err:.3e} | {evals} | {} | {} | {s_err:.2e} | {s_evals} |",
            stats.accepted, stats.rejected
        );
        // Tolerance proportionality: the error falls with every decade.
        assert!(err < last_err, "rtol {rtol:e}: error {err:e} did not fall");
        last_err = err;
    }
}

/// scipy's DOP853 reaches 1.4·10⁻⁹ with 3,533 evaluations and
/// 1.4·10⁻¹² with 8,360. Our state has 6 components per particle and the
/// oscillator moves along x only, so 4 of the 6 components are identically
/// zero; the RMS norm over 6 components is √3 smaller than scipy's over 2,
/// and the tolerance equivalent to scipy's `rtol` is `rtol/√3`.
#[test]
fn dop853_matches_or_beats_scipy_at_equal_error() {
    for (rtol_scipy, max_err, max_evals) in [(1e-9, 1.4e-9, 3533u64), (1e-12, 1.4e-12, 8360)] {
        let rtol = rtol_scipy / 3f64.sqrt();
        let mut dop = Dop853::with_tolerances(rtol, rtol * 1e-3).expect("valid tolerances");
        let (err, evals, stats) = sampled_run(&mut dop);
        println!(
            "dop853 rtol {rtol:.3e}: max error {err:.3e} (≤ {max_err:e}), {evals} evaluations (≤ {max_evals}), {} accepted, {} rejected",
            stats.accepted, stats.rejected
        );
        assert!(err <= max_err, "rtol {rtol:e}: error {err:e} > {max_err:e}");
        assert!(
            evals <= max_evals,
            "rtol {rtol:e}: {evals} evaluations > scipy's {max_evals}"
        );
        // 12 per accepted step (+3 where a sample falls), 11 per rejected,
        // f(t₀) and 1–3 probes of the initial step.
        let steps = 12 * stats.accepted + 11 * stats.rejected;
        assert!(evals >= steps + 2 && evals <= steps + 4 + 3 * stats.accepted);
        // For the record: Hairer's HINIT exactly (one Euler probe).
        let literal = StepControl {
            initial_probes: 1,
            ..dop.control()
        };
        let mut hairer = Dop853::with_tolerances(rtol, rtol * 1e-3)
            .and_then(|d| d.with_control(literal))
            .expect("valid settings");
        let (err1, evals1, stats1) = sampled_run(&mut hairer);
        println!(
            "  with one HINIT probe: max error {err1:.3e}, {evals1} evaluations, {} accepted",
            stats1.accepted
        );
    }
}

/// `sample` (dense stages only for steps holding a sample) and `solve`
/// (dense stages for every step) take the same steps and report the same
/// values; `sample` saves exactly 3 evaluations per step without a sample.
#[test]
fn sample_and_solve_agree() {
    let mut a = Dop853::with_tolerances(1e-9, 1e-12).expect("valid tolerances");
    let mut b = a.clone();
    let (err_solve, evals_solve, stats_solve) = dense_run(&mut a);
    let (err_sample, evals_sample, stats_sample) = sampled_run(&mut b);
    assert_eq!(stats_solve, stats_sample);
    assert_eq!(err_solve, err_sample);
    let saved = evals_solve - evals_sample;
    println!("dop853 rtol 1e-9: solve {evals_solve}, sample {evals_sample} evaluations");
    assert_eq!(saved % 3, 0);
    assert!(
        saved / 3 < stats_solve.accepted / 10,
        "only the first tiny steps hold no sample"
    );
}

/// The undamped oscillator (`c = 0`, `E = v²/2 + 50x² = 50` conserved),
/// 10⁶ steps of `dt = 10⁻³` (`hω = 0.01`, 1592 periods). A symplectic
/// method's energy error oscillates with bounded amplitude: the max over the
/// second half of the run is within a small factor of the max over the
/// first half. Explicit Euler's energy grows by `(1 + h²ω²)` per step:
/// `e^{100}` over the run.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "10⁶ steps: run with `cargo test --release`"
)]
fn symplectic_energy_error_is_bounded_while_euler_grows() {
    const STEPS: usize = 1_000_000;
    const DT: f64 = 1e-3;
    let scene = Oscillator::undamped();
    let e0 = scene.energy(scene.x0, scene.v0);
    let halves = |integrator: &mut dyn Integrator| -> (f64, f64) {
        let mut sys = scene.system();
        let (mut first, mut second): (f64, f64) = (0.0, 0.0);
        for s in 0..STEPS {
            integrator.step(&mut sys, DT).expect("finite step");
            let (x, v) = (sys.positions()[0].x, sys.velocities()[0].x);
            let de = (scene.energy(x, v) - e0).abs();
            if s < STEPS / 2 {
                first = first.max(de);
            } else {
                second = second.max(de);
            }
        }
        (first, second)
    };
    let mut report = Vec::new();
    for (name, integrator) in [
        (
            "symplectic-euler",
            Box::new(SymplecticEuler::new()) as Box<dyn Integrator>,
        ),
        ("verlet", Box::new(VelocityVerlet::new())),
        ("euler", Box::new(Euler::new())),
    ] {
        let mut integrator = integrator;
        let (first, second) = halves(integrator.as_mut());
        let ratio = second / first;
        println!(
            "{name}: max |ΔE| first half {first:.3e}, second half {second:.3e}, ratio {ratio:.3e}"
        );
        report.push((name, first, second, ratio));
    }
    for &(name, first, second, ratio) in &report[..2] {
        assert!(
            ratio < 1.1,
            "{name}: energy error grew by {ratio} (first {first:e}, second {second:e})"
        );
        assert!(
            first / e0 < 0.01,
            "{name}: relative energy error {} too large",
            first / e0
        );
    }
    let (_, first, second, ratio) = report[2];
    assert!(
        ratio > 1e10,
        "euler: energy error should grow, ratio {ratio} (first {first:e}, second {second:e})"
    );
}

/// `Integrator::step` of the adaptive methods lands exactly on `t + dt`,
/// keeps its step-size estimate across calls, and matches `solve`.
#[test]
fn adaptive_step_reaches_exact_times_and_keeps_its_estimate() {
    let scene = Oscillator::damped();
    for name in ["dopri5", "dop853"] {
        let mut integrator = phasespace::sim::integrate::by_name(name).expect("registered");
        let mut sys = scene.system();
        for i in 1..=1000 {
            integrator.step(&mut sys, 0.01).expect("step");
            if i % 100 == 0 {
                let t = sys.time();
                assert!((t - 0.01 * i as f64).abs() < 1e-12, "{name}: t = {t}");
                let err = (sys.positions()[0].x - scene.position(t)).abs();
                assert!(
                    err < 1e-5,
                    "{name}: error {err:e} at t = {t} with default tolerances"
                );
            }
        }
        // Frames of 0.01 s are shorter than the natural step: one clipped
        // substep each, 6 (or 12) evaluations per frame thanks to FSAL.
        let per_frame = sys.evaluations() as f64 / 1000.0;
        println!("{name}: {per_frame:.2} evaluations per 0.01 s frame");
        assert!(per_frame < if name == "dopri5" { 12.5 } else { 25.0 });
    }
}
