//! Vector behaviour functions and time-dependent ones.
//!
//! * `C = a − b` (reference §6) gives `J_a = I`, `J_b = −I`, `Ċ = v_a − v_b`,
//!   and so exactly the damped zero-rest-length spring
//!   `f_a = −ks (x_a − x_b) − kd (v_a − v_b)`, `f_b = −f_a`.
//! * A time-dependent `C` (a pin to a moving point) has `Ċ = J v + ∂C/∂t`.

// The generated constants are what is tested; component loops index J, Ċ and v alike.
// The generated structs' solver methods are not all called here.
#![allow(
    dead_code,
    clippy::assertions_on_constants,
    clippy::needless_range_loop
)]

use phasespace::prelude::*;
use phasespace::sim::constraint::{Coincidence, MovingPin};

fn apply<F: Force>(force: &F, x: &[Vec3], v: &[Vec3], t: f64) -> Vec<Vec3> {
    let mass = vec![1.0; x.len()];
    let ctx = ForceContext {
        x,
        v,
        mass: &mass,
        t,
    };
    let mut f = vec![Vec3::zeros(); x.len()];
    force.apply(&ctx, &mut f);
    f
}

#[test]
fn coincidence_is_the_zero_rest_length_spring_exactly() {
    let (ks, kd) = (7.5, 0.25);
    let states = [
        (
            [1.0, -2.0, 0.5],
            [0.25, 3.0, -1.0],
            [0.1, 0.2, 0.3],
            [-0.4, 0.5, 0.0],
        ),
        (
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, -1.0, 0.0],
        ),
        (
            [1e-9, 3.0, -7.0],
            [2.0, 1e8, 0.125],
            [-3.0, 0.0, 9.0],
            [1.5, 2.5, -0.5],
        ),
    ];
    for (xa, xb, va, vb) in states {
        let x = [Vec3::from(xa), Vec3::from(xb)];
        let v = [Vec3::from(va), Vec3::from(vb)];
        let f = apply(
            &Coincidence { particles: [0, 1] }.spring(ks, kd),
            &x,
            &v,
            0.0,
        );
        let expected = -(x[0] - x[1]) * ks - (v[0] - v[1]) * kd;
        assert_eq!(f[0], expected, "force on a");
        assert_eq!(f[1], -expected, "force on b");
    }
}

#[test]
fn coincidence_jacobian_is_plus_and_minus_identity() {
    let c = Coincidence { particles: [0, 1] };
    let x = [Vec3::new(1.0, 2.0, 3.0), Vec3::new(-1.0, 0.0, 4.0)];
    let v = [Vec3::new(0.5, 0.0, 0.0), Vec3::new(0.0, 0.25, 0.0)];
    let (e, s) = c.eval_second(&x, &v, 0.0);
    for k in 0..3 {
        assert_eq!(e.jac[k][0], Vec3::ith(k, 1.0));
        assert_eq!(e.jac[k][1], Vec3::ith(k, -1.0));
        assert_eq!(e.cdot[k], v[0][k] - v[1][k]);
        assert!(s.hess[k]
            .iter()
            .flatten()
            .all(|m| m.iter().all(|&h| h == 0.0)));
    }
}

#[test]
fn a_time_dependent_cdot_includes_the_partial_time_derivative() {
    // C = a − p(t), p(t) = c + r (cos ωt, sin ωt, 0): Ċ = v_a − ṗ(t),
    // ṗ(t) = r ω (−sin ωt, cos ωt, 0).
    let (r, omega) = (0.75, 3.0);
    let pin = MovingPin {
        particles: [0],
        cx: 1.0,
        cy: -1.0,
        cz: 0.5,
        r,
        omega,
    };
    assert!(<MovingPin as Constraint<1, 3>>::TIME_DEPENDENT);
    let x = [Vec3::new(0.3, 0.1, -0.2)];
    let v = [Vec3::new(0.5, -0.25, 2.0)];
    for t in [0.0, 0.4, 1.7, 10.0] {
        let e = pin.eval(&x, &v, t);
        let pdot = Vec3::new(-(omega * t).sin(), (omega * t).cos(), 0.0) * (r * omega);
        let expected = v[0] - pdot;
        for k in 0..3 {
            assert!(
                (e.cdot[k] - expected[k]).abs() <= 1e-14,
                "t = {t}, k = {k}: {} vs {}",
                e.cdot[k],
                expected[k]
            );
        }
        // With the particle at rest, Ċ is ∂C/∂t alone, and it is not zero.
        let at_rest = pin.eval(&x, &[Vec3::zeros()], t);
        assert!((at_rest.cdot[0] + pdot[0]).abs() <= 1e-14 && pdot.norm() > 0.0);
    }
    // A static constraint says so.
    assert!(!<Coincidence as Constraint<2, 3>>::TIME_DEPENDENT);
}

/// `|b − a|`: translation invariant, like `distance`.
#[constraint]
fn reversed_length(a: Vec3, b: Vec3) -> f64 {
    (b - a).norm()
}

/// Not translation invariant: the slots' Jacobians are unrelated.
#[constraint]
fn two_norms(a: Vec3, b: Vec3) -> f64 {
    a.norm() + b.norm()
}

#[test]
fn mirrored_slots_are_found_where_the_jacobians_are_exact_negations() {
    use phasespace::sim::constraint::{Angle, Distance, TriangleArea};
    assert_eq!(Distance::MIRRORS, [None, Some(0)]);
    assert_eq!(ReversedLength::MIRRORS, [None, Some(0)]);
    assert_eq!(TwoNorms::MIRRORS, [None, None]);
    // Three slots: J_a = −(J_b + J_c), no single mirror.
    assert_eq!(TriangleArea::MIRRORS, [None; 3]);
    assert_eq!(Angle::MIRRORS, [None; 3]);
    // C = a − b: J_b = −J_a, but with zero entries, whose negation is not
    // the same bits (−0): not claimed.
    assert_eq!(Coincidence::MIRRORS, [None, None]);
    // The claim holds numerically at random states.
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let c = ReversedLength { particles: [0, 1] };
    for _ in 0..1000 {
        let x = [0, 1].map(|_| Vec3::new(rnd(), rnd(), rnd()));
        let e = c.eval(&x, &[Vec3::zeros(); 2], 0.0);
        let bits = |v: Vec3| v.map(f64::to_bits);
        assert_eq!(bits(e.jac[0][1]), bits(-e.jac[0][0]));
    }
}
