//! The force program (`Constraint::force_lanes`, which `EnergyForce` uses)
//! against eq. 2 computed from the generated `eval`, for a behaviour
//! function whose parameters carry the names the program gives `ks` and
//! `kd` internally: they must stay apart.

use phasespace::prelude::*;

/// `C = __kd |a − b| − __ks`: parameters named like the force program's
/// own `ks` and `kd`.
#[constraint]
fn scaled_distance(a: Vec3, b: Vec3, __ks: f64, __kd: f64) -> f64 {
    (a - b).norm() * __kd - __ks
}

/// A distance whose rest length is called `__ks`: its force program is the
/// expanded `(−ks + (ks r |l| − kd l·l̇)/|l|²) l`, where `r` and `ks` meet
/// in one product.
#[constraint]
fn rest_named_ks(a: Vec3, b: Vec3, __ks: f64) -> f64 {
    (a - b).norm() - __ks
}

/// Eq. 2 from `eval` against the system's force path, to `1e-14` of the
/// force (a few roundings apart: the force program regroups the products).
fn check<C: Constraint<2, 1>>(c: C, ks: f64, kd: f64) {
    let x = [Vec3::new(0.1, -0.4, 0.9), Vec3::new(-0.5, 0.2, 0.3)];
    let v = [Vec3::new(1.0, 0.5, -0.2), Vec3::new(-0.3, 0.8, 0.1)];
    let e = c.eval(&x, &v, 0.0);
    let s = -ks * e.c[0] - kd * e.cdot[0];
    let want = [e.jac[0][0] * s, e.jac[0][1] * s];
    let mass = [1.0, 1.0];
    let ctx = ForceContext {
        x: &x,
        v: &v,
        mass: &mass,
        t: 0.0,
    };
    let mut f = [Vec3::zeros(); 2];
    EnergyForce::new(c, ks, kd).apply(&ctx, &mut f);
    for i in 0..2 {
        let tol = 1e-14 * want[i].norm();
        assert!(
            (f[i] - want[i]).norm() <= tol,
            "{i}: {:?} vs {:?}",
            f[i],
            want[i]
        );
    }
}

#[test]
fn a_rest_length_named_like_the_stiffness_keeps_its_value() {
    let c = RestNamedKs {
        particles: [0, 1],
        __ks: 0.3,
    };
    check(c, 50.0, 0.7);
}

#[test]
fn parameters_named_like_the_stiffness_keep_their_values() {
    let c = ScaledDistance {
        particles: [0, 1],
        __ks: 0.3,
        __kd: 2.0,
    };
    let x = [Vec3::new(0.1, -0.4, 0.9), Vec3::new(-0.5, 0.2, 0.3)];
    // The value itself: C = 2 |l| − 0.3.
    let len = (x[0] - x[1]).norm();
    assert!((c.value(&x, 0.0)[0] - (2.0 * len - 0.3)).abs() < 1e-15);
    check(c, 50.0, 0.7);
}
