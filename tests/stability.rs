//! Stability on stiff and extreme scenes (issue 6).
//!
//! **Theory.** On the undamped stiff chain (`scenes::stiff::StiffChain`),
//! `M ü = −K u` has frequencies `ω_k² = eig(M^{−½} K M^{−½})`. A method
//! whose stability interval on the imaginary axis is `|hω| < β` is stable
//! for `h < β/ω_max`: `β = 2` for symplectic Euler and velocity Verlet
//! (the eigenvalues of their one-step map leave the unit circle when
//! `hω > 2`), `β = 2√2` for RK4 (`|R(iy)| ≤ 1` up to `y = 2√2`). Explicit
//! Euler (`|1 + iy| > 1`) and midpoint (`|1 + iy − y²/2| > 1`) are unstable
//! for every undamped oscillation, so for them "stable" is defined on the
//! chain with mass-proportional drag `c = γ m` (`γ = ω_max`, damping ratio ½ in the highest mode, so that beyond the limit it grows fast): the
//! first-order system's eigenvalues `λ` (nalgebra, from the same matrices)
//! and the stability polynomial `R` give the limit as the largest `h` with
//! `|R(hλ)| ≤ 1` for all `λ`.
//!
//! **Measurement.** A step is "stable" when `STEPS` steps keep the
//! energy (kinetic + elastic) below `GROWTH` times its initial value
//! without an error; bisection on `h` finds the boundary. Below the limit
//! the energy stays bounded (for symplectic Euler it oscillates by the
//! factor `(1 + hω/2)/(1 − hω/2)`, which `GROWTH = 10⁶` allows up to
//! `hω = 2 − 4·10⁻⁶`); above it grows geometrically, past `GROWTH` well
//! within `STEPS`. The chain's tip starts at 1 mm/s so that the motion
//! stays linear through that growth (at 1 m/s, the ks = 10² chain reaches
//! amplitudes of its rest length first, and the nonlinear springs cap the
//! growth of an unstable RK4 at ~10⁴).

use phasespace::prelude::*;
use phasespace::scenes::cloth::Cloth;
use phasespace::scenes::stiff::{self, StiffChain};
use phasespace::sim::integrate::{BlowUpCause, Guarded};

const STEPS: usize = 4000;
const GROWTH: f64 = 1e6;

fn energy(sys: &ParticleSystem) -> f64 {
    let e = sys.energy();
    e.kinetic + e.elastic
}

fn is_stable(chain: &StiffChain, name: &str, dt: f64) -> bool {
    // A tip speed of 1 mm/s keeps the motion linear (amplitudes far below
    // the rest length) through the growth factor GROWTH.
    let chain = StiffChain {
        tip_velocity: -1e-3,
        ..*chain
    };
    let mut sys = chain.system().unwrap();
    let e0 = energy(&sys);
    let mut integrator = phasespace::integrate::by_name(name).unwrap();
    for _ in 0..STEPS {
        // A NaN energy counts as growth: `<=` is false for it.
        let bounded = energy(&sys) <= GROWTH * e0;
        if integrator.step(&mut sys, dt).is_err() || !bounded {
            return false;
        }
    }
    true
}

/// Bisect between a stable and an unstable step to 0.1 %.
fn measured_limit(chain: &StiffChain, name: &str, guess: f64) -> f64 {
    let (mut lo, mut hi) = (guess / 10.0, guess * 10.0);
    assert!(is_stable(chain, name, lo), "{name} unstable at {lo}");
    assert!(!is_stable(chain, name, hi), "{name} stable at {hi}");
    while hi - lo > 1e-3 * lo {
        let mid = 0.5 * (lo + hi);
        if is_stable(chain, name, mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

#[test]
fn explicit_stability_limits_match_the_chain_frequency() {
    for ks in [1e2, 1e5, 1e8] {
        let chain = StiffChain::new(20, ks);
        let w = chain.highest_frequency();
        for name in ["symplectic-euler", "verlet", "rk4"] {
            let theory = chain.explicit_limit(name).unwrap();
            let measured = measured_limit(&chain, name, theory);
            let ratio = measured / theory;
            println!("ks {ks:e}: {name:17} h ω_max = {:.4}, limit {measured:.4e} s, theory {theory:.4e} s, ratio {ratio:.4}", measured * w);
            assert!(
                (ratio - 1.0).abs() < 0.1,
                "{name} at ks {ks:e}: ratio {ratio}"
            );
        }
        // Euler and midpoint need damping: drag γ = ω_max.
        let damped = chain.with_drag(w);
        let eigenvalues = damped.eigenvalues();
        for name in ["euler", "midpoint"] {
            let poly = stiff::stability_polynomial(name).unwrap();
            let theory = stiff::polynomial_limit(&poly, &eigenvalues);
            let undamped = stiff::polynomial_limit(&poly, &chain.eigenvalues());
            assert!(undamped < 1e-3 * theory, "{name} must be unstable undamped");
            let measured = measured_limit(&damped, name, theory);
            let ratio = measured / theory;
            println!("ks {ks:e}: {name:17} (drag) limit {measured:.4e} s, theory {theory:.4e} s, ratio {ratio:.4}");
            assert!(
                (ratio - 1.0).abs() < 0.1,
                "{name} at ks {ks:e}: ratio {ratio}"
            );
        }
    }
}

/// Backward Euler contracts the energy norm on a linear conservative
/// system, `|(I − hA)⁻¹| ≤ 1`: at 1000× the largest explicit limit the
/// undamped chain's energy must fall at every step, and the chain stay near
/// its rest shape.
#[test]
fn backward_euler_is_bounded_and_dissipative_at_1000_times_the_explicit_limit() {
    for ks in [1e2, 1e5, 1e8] {
        let chain = StiffChain::new(20, ks);
        let explicit = chain.explicit_limit("rk4").unwrap();
        let dt = 1000.0 * explicit;
        let mut sys = chain.system().unwrap();
        let rest: Vec<Vec3> = sys.positions().to_vec();
        let e0 = energy(&sys);
        let mut be = BackwardEuler::new();
        let mut last = e0;
        for step in 0..200 {
            be.step(&mut sys, dt).unwrap();
            let e = energy(&sys);
            assert!(
                e <= last + 1e-12 * e0,
                "ks {ks:e} step {step}: energy {e} after {last}"
            );
            last = e;
            let drift = sys
                .positions()
                .iter()
                .zip(&rest)
                .map(|(x, r)| (x - r).norm())
                .fold(0.0, f64::max);
            // The tip's kinetic energy could stretch the chain at most by
            // √(2 E₀ / ks) (all of it in one spring).
            assert!(
                drift <= (2.0 * e0 / ks).sqrt() * 1.0001,
                "ks {ks:e}: drift {drift}"
            );
        }
        assert!(
            last < 1e-6 * e0,
            "ks {ks:e}: the stiff modes decay, E = {last}"
        );
        println!(
            "ks {ks:e}: BE at dt = {dt:.3e} s, energy {e0:.3e} -> {last:.3e} J, mean CG iterations {:.1}",
            be.stats().mean_linear_iterations()
        );
    }
}

/// Energy of a dissipative scene must not grow, step by step, within a
/// relative `slack` of its scale.
fn run_without_growth(
    name: &str,
    sys: &mut ParticleSystem,
    be: &mut BackwardEuler,
    dt: f64,
    t_end: f64,
    slack: f64,
) -> (f64, f64) {
    let e0 = sys.energy().total();
    let scale = e0.abs().max(sys.energy().kinetic).max(1e-300);
    let mut last = e0;
    let steps = (t_end / dt).round() as usize;
    for step in 0..steps {
        be.step(sys, dt)
            .unwrap_or_else(|e| panic!("{name}: step {step}: {e}"));
        assert!(
            sys.positions()
                .iter()
                .chain(sys.velocities())
                .all(|p| p.iter().all(|e| e.is_finite())),
            "{name}: non-finite at step {step}"
        );
        let e = sys.energy().total();
        assert!(
            e <= last + slack * scale,
            "{name}: energy grew at step {step}: {last} -> {e}"
        );
        last = e;
    }
    (e0, last)
}

#[test]
fn the_mass_ratio_chain_runs_ten_seconds_under_backward_euler() {
    let chain = StiffChain::mass_ratio(20, 1e6);
    let mut sys = chain.system().unwrap();
    let dt = 1e-2;
    let explicit = chain.explicit_limit("symplectic-euler").unwrap();
    let mut be = BackwardEuler::new();
    let (e0, e1) = run_without_growth("mass-ratio chain", &mut sys, &mut be, dt, 10.0, 1e-12);
    println!(
        "mass-ratio chain: dt = {dt} s = {:.1}× the explicit limit, E {e0:.6} -> {e1:.6} J, CG mean {:.1} max {}",
        dt / explicit,
        be.stats().mean_linear_iterations(),
        be.stats().max_linear_iterations
    );
    assert!(e1 < e0);
}

#[test]
fn the_stiff_cloth_runs_ten_seconds_under_backward_euler() {
    let n = 10;
    let mut sys = stiff::stiff_cloth(n).unwrap();
    let w = stiff::highest_frequency_of(&sys);
    let dt = 1e-2;
    let mut be = BackwardEuler::new();
    let (e0, e1) = run_without_growth("stiff cloth", &mut sys, &mut be, dt, 10.0, 1e-9);
    println!(
        "stiff cloth-{n}: ω_max = {w:.3e} 1/s, dt = {dt} s = {:.0}× the symplectic limit, E {e0:.6} -> {e1:.6} J, CG mean {:.1} max {}",
        dt * w / 2.0,
        be.stats().mean_linear_iterations(),
        be.stats().max_linear_iterations
    );
    assert!(e1 < e0);
    let corner = sys.positions()[Cloth::new(n).unwrap().corner()];
    assert!(
        corner.y < -0.9 && corner.y > -1.1,
        "hangs at its length: {corner:?}"
    );
}

/// Blow-up detection on an explicit integrator beyond its limit: the energy
/// bound fires with the typed error, and the kept state is the one after
/// the last accepted step (compared with an unguarded run of the same steps).
#[test]
fn blow_up_detection_refuses_energy_growth_and_keeps_the_last_good_state() {
    let chain = StiffChain::new(20, 1e6);
    let dt = 1.2 * chain.explicit_limit("symplectic-euler").unwrap();
    let mut sys = chain.system().unwrap();
    let e0 = sys.energy().total();
    let bound = 100.0 * e0;
    let mut guarded = Guarded::new(SymplecticEuler::new()).with_energy_bound(bound);
    let mut accepted = 0;
    let err = loop {
        match guarded.step(&mut sys, dt) {
            Ok(()) => accepted += 1,
            Err(e) => break e,
        }
        assert!(accepted < 10_000, "never blew up");
    };
    let SimError::BlowUp {
        integrator,
        time,
        particle,
        cause,
    } = err
    else {
        panic!("wrong error {err:?}");
    };
    assert_eq!(integrator, "symplectic-euler");
    assert!((time - accepted as f64 * dt).abs() < 1e-12, "{time}");
    let BlowUpCause::EnergyGrowth { energy, .. } = cause else {
        panic!("{cause:?}")
    };
    assert!(energy > e0 + bound);
    assert!(sys.energy().total() <= e0 + bound);
    // The same steps without the guard, and one more.
    let mut bare = chain.system().unwrap();
    let mut se = SymplecticEuler::new();
    se.run(&mut bare, dt, accepted).unwrap();
    assert_eq!(sys.positions(), bare.positions());
    assert_eq!(sys.velocities(), bare.velocities());
    assert_eq!(sys.time(), bare.time());
    let before: Vec<f64> = kinetic(&bare);
    se.step(&mut bare, dt).unwrap();
    let growth: Vec<f64> = kinetic(&bare)
        .iter()
        .zip(&before)
        .map(|(a, b)| a - b)
        .collect();
    let worst = (0..growth.len())
        .max_by(|&a, &b| growth[a].total_cmp(&growth[b]))
        .unwrap();
    assert_eq!(particle, worst);
    assert!(particle > 0, "the anchor cannot be the worst");
}

fn kinetic(sys: &ParticleSystem) -> Vec<f64> {
    sys.masses()
        .iter()
        .zip(sys.velocities())
        .map(|(m, v)| 0.5 * m * v.norm_squared())
        .collect()
}

/// Without an energy bound, RK4 beyond its limit runs until the state
/// overflows; the guard reports a non-finite blow-up and the system keeps
/// the last finite state.
#[test]
fn blow_up_detection_reports_a_non_finite_step_and_keeps_the_last_finite_state() {
    let chain = StiffChain::new(20, 1e6);
    let dt = 1.5 * chain.explicit_limit("rk4").unwrap();
    let mut sys = chain.system().unwrap();
    let mut guarded = Guarded::new(Rk4::new());
    let mut accepted = 0;
    let err = loop {
        match guarded.step(&mut sys, dt) {
            Ok(()) => accepted += 1,
            Err(e) => break e,
        }
        assert!(accepted < 100_000, "never blew up");
    };
    assert!(
        matches!(
            err,
            SimError::BlowUp {
                integrator: "rk4",
                cause: BlowUpCause::NonFinite,
                ..
            }
        ),
        "{err:?}"
    );
    let finite = |s: &ParticleSystem| {
        s.positions()
            .iter()
            .chain(s.velocities())
            .all(|p| p.iter().all(|e| e.is_finite()))
    };
    assert!(finite(&sys));
    let mut bare = chain.system().unwrap();
    Rk4::new().run(&mut bare, dt, accepted).unwrap();
    assert_eq!(sys.positions(), bare.positions());
    assert_eq!(sys.velocities(), bare.velocities());
    println!("rk4 at 1.5× its limit: {accepted} steps before the overflow; {err}");
}

/// The extreme scenes: nothing panics and no NaN enters the state; a
/// singular point is refused with a typed error naming the force.
#[test]
fn extreme_scenes_stay_finite_or_fail_with_a_typed_error() {
    let (mut sys, dt) = stiff::large_dt().unwrap();
    let mut be = BackwardEuler::new();
    be.run(&mut sys, dt, 100).unwrap();
    let (x, _) = StiffChain::chain20().reference(1.0);
    let err = (sys.positions()[20].x - x[19]).abs();
    assert!(err < 1e-3, "chain-20 at dt = {dt}: tip error {err}");

    let mut sys = stiff::coincident_distance().unwrap();
    let mut be = BackwardEuler::new();
    be.run(&mut sys, 1e-3, 2000).unwrap();
    let d = (sys.positions()[0] - sys.positions()[1]).norm();
    assert!(
        (d - 0.1).abs() < 1e-3,
        "pushed apart to the rest distance: {d}"
    );

    for name in ["backward-euler", "implicit-midpoint", "rk4"] {
        let mut sys = stiff::near_zero_spring().unwrap();
        let mut integrator = phasespace::integrate::by_name(name).unwrap();
        match integrator.run(&mut sys, 1e-4, 1000) {
            Ok(()) => {}
            Err(SimError::SingularForce { force, .. }) => assert_eq!(force, "spring"),
            Err(SimError::NonFiniteStep { .. } | SimError::LinearSolve { .. }) => {}
            Err(e) => panic!("{name}: {e}"),
        }
        assert!(sys
            .positions()
            .iter()
            .all(|p| p.iter().all(|e| e.is_finite())));
    }
}
