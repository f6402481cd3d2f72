//! Resting contact and friction (reference §7.3), against closed forms.
//!
//! * A particle resting on a floor, or on a 30° ramp that holds it
//!   (non-slip, or Coulomb with `μ_s > tan 30°`), stays exactly put: the
//!   contact force `−(N·f)N` and the friction are part of every force
//!   evaluation, so every integrator sees a zero net force.
//! * Linear friction `−k_f (−f·N) vₜ` on a floor under gravity is a drag
//!   `−k_f m g vₜ`: `v(t) = v₀ e^{−k_f g t}`, `x(t) = v₀ (1 − e^{−k_f g t})/(k_f g)`.
//! * Kinetic Coulomb friction decelerates at `μ_k g` and stops the particle
//!   after `v₀²/(2 μ_k g)`; on a ramp steeper than `atan μ_s` the particle
//!   slides down with `a = g (sin θ − μ_k cos θ)`.

use phasespace::prelude::*;
use phasespace::sim::collide::{Colliding, Friction, PlaneCollider, Policy};

const G: f64 = 9.81;

fn particle_on(plane: PlaneCollider, x: Vec3, v: Vec3) -> ParticleSystem {
    let mut sys = ParticleSystem::new();
    sys.add_particle(0.5, x, v).unwrap();
    sys.add_force(Gravity::new(Vec3::new(0.0, -G, 0.0)))
        .unwrap();
    sys.add_plane(plane);
    sys
}

/// A plane through the origin tilted by `deg` about `z`: its downhill
/// direction is `(−cos θ, −sin θ, 0)`.
fn ramp(deg: f64, friction: Friction) -> PlaneCollider {
    let th = deg.to_radians();
    PlaneCollider::new(Vec3::zeros(), Vec3::new(-th.sin(), th.cos(), 0.0), 0.0)
        .unwrap()
        .with_friction(friction)
        .unwrap()
}

/// Step 100 000 times and return the largest distance from the start.
fn largest_drift(sys: &mut ParticleSystem, name: &str, dt: f64) -> f64 {
    let x0 = sys.positions()[0];
    let mut stepper = Colliding::new(by_name(name).unwrap(), Policy::Rollback);
    let mut worst: f64 = 0.0;
    for _ in 0..100_000 {
        stepper.step(sys, dt).unwrap();
        worst = worst.max((sys.positions()[0] - x0).norm());
    }
    worst
}

#[test]
fn a_particle_resting_on_a_floor_stays_put_for_100000_steps_under_every_integrator() {
    for name in phasespace::integrate::NAMES {
        let floor = PlaneCollider::floor(0.0, 0.5).unwrap();
        let mut sys = particle_on(floor, Vec3::new(0.3, 0.0, -0.2), Vec3::zeros());
        let drift = largest_drift(&mut sys, name, 1e-3);
        println!("{name}: largest drift on the floor {drift:.2e} m");
        assert!(drift <= 1e-9, "{name}: moved {drift:.3e} m");
        assert!(sys.velocities()[0].norm() <= 1e-9, "{name}: still moving");
    }
}

#[test]
fn a_particle_on_a_30_degree_ramp_that_holds_it_stays_put_for_100000_steps() {
    let holds = [
        ("non-slip", Friction::NonSlip),
        (
            "Coulomb μ_s = 0.7",
            Friction::Coulomb {
                mu_s: 0.7,
                mu_k: 0.5,
            },
        ),
    ];
    for (label, friction) in holds {
        for name in phasespace::integrate::NAMES {
            let mut sys = particle_on(ramp(30.0, friction), Vec3::zeros(), Vec3::zeros());
            let drift = largest_drift(&mut sys, name, 1e-3);
            println!("{label}, {name}: largest drift on the ramp {drift:.2e} m");
            assert!(drift <= 1e-9, "{label}, {name}: moved {drift:.3e} m");
        }
    }
}

#[test]
fn a_particle_landing_on_a_non_slip_ramp_stays_where_it_landed() {
    let mut sys = particle_on(
        ramp(30.0, Friction::NonSlip),
        Vec3::new(0.0, 0.5, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
    );
    let mut stepper = Colliding::new(Rk4::new(), Policy::Rollback);
    stepper.run(&mut sys, 1e-3, 1000).unwrap();
    let x = sys.positions()[0];
    stepper.run(&mut sys, 1e-3, 10_000).unwrap();
    let moved = (sys.positions()[0] - x).norm();
    assert!(moved <= 1e-9, "moved {moved:.3e} m after landing");
    let d = ramp(30.0, Friction::NonSlip).distance(&sys.positions()[0]);
    assert!(d.abs() <= 1e-9, "off the ramp by {d:.3e} m");
}

#[test]
fn linear_friction_decelerates_exponentially_as_the_closed_form_predicts() {
    let (v0, k_f, t_end, dt) = (2.0, 0.3, 1.0, 1e-3);
    let rate = k_f * G;
    let x_exact = v0 * (1.0 - (-rate * t_end).exp()) / rate;
    let v_exact = v0 * (-rate * t_end).exp();
    for name in phasespace::integrate::NAMES {
        let floor = PlaneCollider::floor(0.0, 0.0)
            .unwrap()
            .with_friction(Friction::Linear { k_f })
            .unwrap();
        let mut sys = particle_on(floor, Vec3::zeros(), Vec3::new(v0, 0.0, 0.0));
        let mut stepper = Colliding::new(by_name(name).unwrap(), Policy::Rollback);
        stepper
            .run(&mut sys, dt, (t_end / dt).round() as usize)
            .unwrap();
        let (x, v) = (sys.positions()[0], sys.velocities()[0]);
        let ex = (x.x - x_exact).abs() / x_exact;
        let ev = (v.x - v_exact).abs() / v_exact;
        // Global error O(dtᵖ): rate·dt = 3·10⁻³. The implicit methods get
        // the contact forces in every evaluation but not in their force
        // Jacobians, so they treat the friction drag explicitly: first
        // order.
        let implicit = matches!(*name, "backward-euler" | "implicit-midpoint");
        let order = if implicit { 1 } else { stepper.order() };
        let bound = match order {
            1 => 5e-3,
            2 => 1e-4,
            _ => 1e-9,
        };
        println!("{name}: x error {ex:.2e}, v error {ev:.2e}");
        assert!(
            ex < bound && ev < bound,
            "{name}: x error {ex:.3e}, v error {ev:.3e}"
        );
        assert!(
            x.y.abs() <= 1e-9 && v.y.abs() <= 1e-9,
            "{name}: left the floor"
        );
    }
}

#[test]
fn coulomb_friction_stops_a_sliding_particle_at_v_squared_over_2_mu_k_g() {
    let (v0, mu_k, dt) = (2.0, 0.4, 1e-3);
    let exact = v0 * v0 / (2.0 * mu_k * G);
    for name in phasespace::integrate::NAMES {
        let floor = PlaneCollider::floor(0.0, 0.0)
            .unwrap()
            .with_friction(Friction::Coulomb { mu_s: 0.6, mu_k })
            .unwrap();
        let mut sys = particle_on(floor, Vec3::zeros(), Vec3::new(v0, 0.0, 0.0));
        let mut stepper = Colliding::new(by_name(name).unwrap(), Policy::Rollback);
        stepper.run(&mut sys, dt, 1000).unwrap();
        let stopped_at = sys.positions()[0].x;
        stepper.run(&mut sys, dt, 1000).unwrap();
        let e = (stopped_at - exact).abs() / exact;
        let bound = if stepper.order() == 1 { 5e-3 } else { 1e-4 };
        println!("{name}: stopped at {stopped_at:.9} m, closed form {exact:.9} m, relative error {e:.2e}");
        assert!(
            e < bound,
            "{name}: stopped at {stopped_at}, expected {exact}"
        );
        assert_eq!(sys.velocities()[0], Vec3::zeros(), "{name}: still sliding");
        assert_eq!(
            sys.positions()[0].x,
            stopped_at,
            "{name}: crept after stopping"
        );
    }
}

#[test]
fn coulomb_friction_too_weak_for_the_ramp_lets_it_slide_with_g_sin_minus_mu_cos() {
    let (deg, mu_s, mu_k, t_end) = (30.0f64, 0.4, 0.3, 1.0);
    let th = deg.to_radians();
    let a = G * (th.sin() - mu_k * th.cos());
    let exact = 0.5 * a * t_end * t_end;
    let mut sys = particle_on(
        ramp(deg, Friction::Coulomb { mu_s, mu_k }),
        Vec3::zeros(),
        Vec3::zeros(),
    );
    let mut stepper = Colliding::new(Rk4::new(), Policy::Rollback);
    stepper.run(&mut sys, 1e-3, 1000).unwrap();
    let travelled = sys.positions()[0].norm();
    let e = (travelled - exact).abs() / exact;
    println!("slid {travelled:.12} m, closed form {exact:.12} m");
    assert!(e < 1e-6, "slid {travelled}, expected {exact}");
}
