//! Bouncing on a plane, against closed forms (reference §7.2).
//!
//! A ball dropped from rest at height `h₀` onto a floor of restitution `r`
//! reaches the floor at `t₁ = √(2h₀/g)` with speed `√(2gh₀)` and leaves it
//! with `r` times that speed, so the apex of the `k`-th flight is
//! `h_k = r^{2k} h₀`. Rollback (locating the instant of contact) must
//! reproduce this to the integrator's accuracy; displacement (moving the
//! ball back onto the floor after the step) is late by up to a step per
//! bounce, and must be measurably worse at the same step size.
//!
//! The apex of a flight is read from the state right after the bounce as
//! `y + v_y²/(2g)`, the closed form of the ballistic arc, so that sampling
//! the trajectory at step boundaries adds no error of its own.

use phasespace::prelude::*;
use phasespace::sim::collide::{Colliding, EventKind, PlaneCollider, Policy};

const G: f64 = 9.81;

fn drop_scene(h0: f64, r: f64) -> ParticleSystem {
    let mut sys = ParticleSystem::new();
    sys.add_particle(1.0, Vec3::new(0.0, h0, 0.0), Vec3::zeros())
        .unwrap();
    sys.add_force(Gravity::new(Vec3::new(0.0, -G, 0.0)))
        .unwrap();
    sys.add_plane(PlaneCollider::floor(0.0, r).unwrap());
    sys
}

/// The apex heights of the first `bounces` flights after bounces.
fn apexes<I: Integrator>(
    stepper: &mut Colliding<I>,
    sys: &mut ParticleSystem,
    dt: f64,
    bounces: usize,
) -> Vec<f64> {
    let mut out = Vec::new();
    let mut steps = 0;
    while out.len() < bounces {
        let before = sys.velocities()[0].y;
        stepper.step(sys, dt).unwrap();
        let (y, vy) = (sys.positions()[0].y, sys.velocities()[0].y);
        if before <= 0.0 && vy > 0.0 {
            out.push(y + vy * vy / (2.0 * G));
        }
        steps += 1;
        assert!(steps < 1_000_000, "no bounce found");
    }
    out
}

fn worst_relative_error(apex: &[f64], h0: f64, r: f64) -> f64 {
    apex.iter()
        .enumerate()
        .map(|(k, h)| {
            let exact = r.powi(2 * (k as i32 + 1)) * h0;
            ((h - exact) / exact).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn apex_heights_follow_r_to_the_2k_and_rollback_beats_displacement() {
    let (h0, r, dt) = (1.0, 0.9, 1e-2);
    let mut errors = Vec::new();
    for policy in [Policy::Rollback, Policy::Displace] {
        let mut sys = drop_scene(h0, r);
        let mut stepper = Colliding::new(Rk4::new(), policy);
        let apex = apexes(&mut stepper, &mut sys, dt, 10);
        let e = worst_relative_error(&apex, h0, r);
        println!("{policy:?}: worst relative apex error over 10 bounces {e:.3e}");
        errors.push(e);
    }
    let (rollback, displace) = (errors[0], errors[1]);
    assert!(rollback < 1e-6, "rollback apex error {rollback:.3e}");
    assert!(
        rollback < displace && displace > 1e-3,
        "rollback {rollback:.3e} must beat displacement {displace:.3e}, visibly"
    );
}

#[test]
fn apex_heights_hold_for_every_second_order_or_better_integrator() {
    // Methods of order ≥ 2 integrate constant gravity exactly; the
    // first-order ones (Euler, semi-implicit Euler) drift by O(dt) between
    // bounces and are checked against that bound.
    let (h0, r, dt) = (1.0, 0.8, 1e-3);
    for name in phasespace::integrate::NAMES {
        let mut sys = drop_scene(h0, r);
        let mut stepper = Colliding::new(by_name(name).unwrap(), Policy::Rollback);
        let apex = apexes(&mut stepper, &mut sys, dt, 5);
        let e = worst_relative_error(&apex, h0, r);
        let bound = if stepper.order() >= 2 { 1e-6 } else { 0.05 };
        println!("{name}: worst relative apex error {e:.3e}");
        assert!(e < bound, "{name}: apex error {e:.3e} above {bound:.0e}");
    }
}

#[test]
fn rollback_locates_the_first_contact_at_sqrt_2h_over_g() {
    let h0 = 1.0;
    let exact = (2.0 * h0 / G).sqrt();
    for name in ["rk4", "dopri5", "dop853"] {
        let Some(inner) = by_name(name) else {
            continue;
        };
        let mut sys = drop_scene(h0, 0.5);
        let mut stepper = Colliding::new(inner, Policy::Rollback);
        let mut first = None;
        while first.is_none() {
            stepper.step(&mut sys, 0.01).unwrap();
            first = stepper
                .events()
                .iter()
                .find(|e| e.kind == EventKind::Impact)
                .map(|e| e.time);
        }
        let t = first.unwrap();
        println!(
            "{name}: contact at {t:.15}, closed form {exact:.15}, error {:.2e}",
            t - exact
        );
        assert!(
            (t - exact).abs() < 1e-9,
            "{name}: contact at {t}, expected {exact}"
        );
    }
}
