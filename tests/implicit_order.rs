//! Convergence order of the implicit integrators (issue 6).
//!
//! **Oscillator** (shared/scenes §2, closed form in `scenes::oscillator`):
//! the error is `max |x_num(t_k) − x(t_k)|` over the scene's sample times
//! `t_k = 10k/999`, with `n_steps` a multiple of 999 so that the samples
//! are grid points. Backward Euler must show slope 1 and implicit midpoint
//! slope 2 (±0.15) in `log(error)` against `log(h)`.
//!
//! **Exact vs definite Jacobians** on a damped elastic pendulum (a spring
//! with `kd > 0` swinging in a plane under gravity), against RK4 at a 64×
//! smaller step: the definite form drops the damping terms of `∂f/∂x`, so
//! the linearised implicit midpoint step is second order only with the
//! exact Jacobians, while Newton iterated to convergence is second order
//! with either (the Jacobian then only steers the iteration). Backward
//! Euler is first order either way.

use phasespace::prelude::*;
use phasespace::scenes::oscillator::{self, Oscillator};

/// Least-squares slope of `log e` against `log h`.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|(h, e)| (h.ln(), e.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

fn oscillator_error(integrator: &mut dyn Integrator, per_sample: usize) -> (f64, f64) {
    let scene = Oscillator::damped();
    let mut sys = scene.system();
    let times = oscillator::sample_times();
    let dt = oscillator::DURATION / (999 * per_sample) as f64;
    let mut err: f64 = 0.0;
    for (k, &t) in times.iter().enumerate() {
        if k > 0 {
            integrator.run(&mut sys, dt, per_sample).unwrap();
        }
        err = err.max((sys.positions()[0].x - scene.position(t)).abs());
    }
    (dt, err)
}

/// A named integrator constructor, its expected order and the step counts.
type OrderCase = (
    &'static str,
    fn() -> Box<dyn Integrator>,
    f64,
    &'static [usize],
);

/// A named constructor from settings, the settings and the expected order.
type SettingsCase = (
    &'static str,
    fn(ImplicitSettings) -> Box<dyn Integrator>,
    ImplicitSettings,
    f64,
);

#[test]
fn backward_euler_is_first_order_and_implicit_midpoint_second_order_on_the_oscillator() {
    let cases: [OrderCase; 2] = [
        (
            "backward-euler",
            || Box::new(BackwardEuler::new()),
            1.0,
            &[8, 16, 32, 64],
        ),
        (
            "implicit-midpoint",
            || Box::new(ImplicitMidpoint::new()),
            2.0,
            &[1, 2, 4, 8],
        ),
    ];
    for (name, make, order, sizes) in cases {
        let points: Vec<(f64, f64)> = sizes
            .iter()
            .map(|&m| oscillator_error(make().as_mut(), m))
            .collect();
        let p = slope(&points);
        println!("{name}: slope {p:.3}, errors {points:.3?}");
        assert!(
            (p - order).abs() < 0.15,
            "{name}: slope {p}, expected {order}"
        );
    }
}

/// The damped elastic pendulum: a 1 kg bob on a spring (rest 1 m,
/// ks = 400 N/m, kd = 2 N·s/m) from a fixed pivot, starting horizontal and
/// stretched, swinging under gravity for 1 s.
fn pendulum() -> ParticleSystem {
    let mut sys = ParticleSystem::new();
    let pivot = sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
    let bob = sys
        .add_particle(1.0, Vec3::new(1.1, 0.0, 0.0), Vec3::new(0.0, 0.5, 0.0))
        .unwrap();
    sys.fix(pivot).unwrap();
    sys.add_force(DampedSpring::new(pivot, bob, 1.0, 400.0, 2.0))
        .unwrap();
    sys.add_force(Gravity::earth()).unwrap();
    sys
}

const T_END: f64 = 1.0;

fn pendulum_end(integrator: &mut dyn Integrator, steps: usize) -> Vec3 {
    let mut sys = pendulum();
    integrator
        .run(&mut sys, T_END / steps as f64, steps)
        .unwrap();
    sys.positions()[1]
}

#[test]
fn exact_and_definite_jacobians_change_the_order_of_the_linearised_midpoint_only() {
    let reference = pendulum_end(&mut Rk4::new(), 64 * 1280);
    let sizes = [160, 320, 640, 1280];
    let newton = |s: ImplicitSettings| s.with_newton(50, 1e-13);
    let cases: [SettingsCase; 5] = [
        (
            "BE definite",
            |s| Box::new(BackwardEuler::with_settings(s)),
            ImplicitSettings::new(),
            1.0,
        ),
        (
            "BE exact",
            |s| Box::new(BackwardEuler::with_settings(s)),
            ImplicitSettings::exact(),
            1.0,
        ),
        (
            "IM exact",
            |s| Box::new(ImplicitMidpoint::with_settings(s)),
            ImplicitSettings::exact(),
            2.0,
        ),
        (
            "IM definite + Newton",
            |s| Box::new(ImplicitMidpoint::with_settings(s)),
            newton(ImplicitSettings::new()),
            2.0,
        ),
        (
            "IM exact + Newton",
            |s| Box::new(ImplicitMidpoint::with_settings(s)),
            newton(ImplicitSettings::exact()),
            2.0,
        ),
    ];
    for (name, make, settings, order) in cases {
        let points: Vec<(f64, f64)> = sizes
            .iter()
            .map(|&n| {
                let x = pendulum_end(make(settings).as_mut(), n);
                (T_END / n as f64, (x - reference).norm())
            })
            .collect();
        let p = slope(&points);
        println!(
            "{name:22}: slope {p:.3}, errors {:.3?}",
            points.iter().map(|p| p.1).collect::<Vec<_>>()
        );
        assert!(
            (p - order).abs() < 0.15,
            "{name}: slope {p}, expected {order}"
        );
    }
    // The linearised midpoint with the definite Jacobian: its local error
    // term h²/2 (K − K̃) v makes it first order; measured and reported,
    // and it must be clearly below second order.
    let points: Vec<(f64, f64)> = sizes
        .iter()
        .map(|&n| {
            let x = pendulum_end(&mut ImplicitMidpoint::new(), n);
            (T_END / n as f64, (x - reference).norm())
        })
        .collect();
    let p = slope(&points);
    println!(
        "IM definite (1 step)  : slope {p:.3}, errors {:.3?}",
        points.iter().map(|p| p.1).collect::<Vec<_>>()
    );
    assert!(
        p < 1.6,
        "the approximate Jacobian costs the linearised midpoint its second order: {p}"
    );
}
