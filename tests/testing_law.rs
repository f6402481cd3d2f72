//! Generated springs against the hand-written law, through the public
//! checker's `assert_matches_law`.
//!
//! The distance constraint `C = |a − b| − r` made a damped energy force
//! (eq. 2) must be the damped spring of eq. 1,
//!
//! ```text
//! l = x_a − x_b,  l̇ = v_a − v_b,
//! f_a = −[ks (|l| − r) + kd (l̇·l)/|l|] l/|l|,   f_b = −f_a,
//! ```
//!
//! written out below independently of both the generated code and the
//! runtime's `DampedSpring`, on random states of a seeded checker (a
//! quarter of them with the two particles 10⁻⁴ to 10⁻² apart). A law with
//! the wrong sign on its damping term is refused, so the comparison can fail.

use phasespace::prelude::*;
use phasespace::sim::constraint::Distance;
use phasespace::testing::{assert_matches_law, force_at, CheckError, Checker, State};

/// Eq. 1 on particles `a`, `b` of a system of `n`.
fn eq1(
    a: usize,
    b: usize,
    n: usize,
    r: f64,
    ks: f64,
    kd: f64,
    sign: f64,
) -> impl Fn(&State) -> Vec<Vec3> {
    move |s: &State| {
        let l = s.x[a] - s.x[b];
        let ld = s.v[a] - s.v[b];
        let len = l.norm();
        let fa = -(l / len) * (ks * (len - r) + sign * kd * ld.dot(&l) / len);
        let mut f = vec![Vec3::zeros(); n];
        f[a] += fa;
        f[b] -= fa;
        f
    }
}

#[test]
fn generated_distance_spring_is_eq_1() {
    for (r, ks, kd) in [(0.5, 100.0, 0.5), (0.0, 3.0, 0.0), (1.3, 2e4, 5.0)] {
        let spring = Distance {
            particles: [2, 0],
            r,
        }
        .spring(ks, kd);
        let report = assert_matches_law(&spring, eq1(2, 0, 3, r, ks, kd, 1.0));
        println!("{report}");
        assert!(
            report.checked >= 250 && report.near_degenerate >= 60,
            "{report}"
        );
    }
}

#[test]
fn hand_written_spring_is_eq_1() {
    let spring = DampedSpring::new(1, 3, 0.7, 50.0, 0.3);
    let report = Checker::new(9).assert_matches_law(&spring, eq1(1, 3, 4, 0.7, 50.0, 0.3, 1.0));
    assert!(report.checked >= 250, "{report}");
}

#[test]
fn a_wrong_law_is_refused() {
    let spring = Distance {
        particles: [0, 1],
        r: 0.5,
    }
    .spring(100.0, 0.5);
    match Checker::new(0).check_law(&spring, eq1(0, 1, 2, 0.5, 100.0, 0.5, -1.0)) {
        Err(CheckError::Mismatch(m)) => {
            assert_eq!(m.owner, "distance");
            assert!(
                m.entry.starts_with("f[0].") || m.entry.starts_with("f[1]."),
                "{m}"
            );
            println!("{m}");
        }
        other => panic!("the wrong law was not refused: {other:?}"),
    }
}

/// `force_at` on a generated spring at a hand-picked state: stretched by
/// 0.5 along x and closing at 1 m/s, `f_a = −(ks·0.5 + kd·(−1)) x̂`.
#[test]
fn force_at_a_given_state() {
    let spring = Distance {
        particles: [0, 1],
        r: 1.0,
    }
    .spring(10.0, 2.0);
    let x = [Vec3::new(1.5, 0.0, 0.0), Vec3::zeros()];
    let v = [Vec3::new(-1.0, 0.0, 0.0), Vec3::zeros()];
    let f = force_at(&spring, &x, &v, 0.0).unwrap();
    assert!((f[0] - Vec3::new(-3.0, 0.0, 0.0)).norm() < 1e-12, "{f:?}");
    assert_eq!(f[1], -f[0]);
}

/// The Jacobian blocks the generated spring gives implicit integrators
/// (`∂f/∂x` exact, `∂f/∂v`) agree with central differences of its force.
#[test]
fn generated_spring_jacobians_match_its_force() {
    let spring = Distance {
        particles: [0, 1],
        r: 0.4,
    }
    .spring(60.0, 0.8);
    let report = Checker::new(5)
        .check_force_jacobians(&spring)
        .unwrap_or_else(|e| panic!("{e}"));
    println!("{report}");
    assert!(report.checked >= 200, "{report}");
}
