//! The generated derivatives agree with finite differences, checked by
//! the public checker `phasespace::testing`.
//!
//! For every standard constraint and several test functions mixing the
//! intrinsics:
//!
//! * on 1,000 random states each (proptest, kept a fixed distance away from
//!   singular points), `testing::check_state`: `J`, `H` and `∂Ċ/∂x` against
//!   central differences of the generated `value`, `J` and `Ċ`; `Ċ` against
//!   the time derivative of `C` along the moving state `x(s) = x + s v`,
//!   `t(s) = t + s`; the fused functions (`value`, `eval`, `eval_second`,
//!   the lane programs) against each other; every state must be resolved
//!   by the differences and agree;
//! * on 256 states of a seeded `testing::Checker` each, one in four
//!   near-degenerate (particles nearly coincident, collinear or coplanar),
//!   the same comparisons; states at a singular point or with a kink or
//!   branch switch inside every stencil are skipped, and at least half of
//!   them must be compared;
//! * `value_gradient`, `value_gradient_hessian` and their `_into` forms
//!   against `eval` and `eval_second`.
//!
//! The checker chooses the steps (from `10⁻³` of the state's feature size,
//! halved until three central differences converge at second order) and
//! the tolerance (twice the Richardson estimate's measured error), and
//! prints them in its report.

// The behaviour functions themselves are only used through their structs;
// index loops run over J, H and the FD stencils together.
#![allow(dead_code, clippy::needless_range_loop)]

use phasespace::prelude::*;
use phasespace::sim::constraint::{
    Angle, Coincidence, Distance, MovingPin, PointOnCircle, PointOnPlane, TetrahedronVolume,
    TriangleArea,
};
use phasespace::testing::{check_state, Checker, Outcome, Report};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Dihedral angle of the benchmark (scenes/README.md §4).
#[constraint]
fn dihedral(a: Vec3, b: Vec3, c: Vec3, d: Vec3, theta0: f64) -> f64 {
    let b1 = b - a;
    let b2 = c - b;
    let b3 = d - c;
    let n1 = b1.cross(&b2);
    let n2 = b2.cross(&b3);
    let m1 = n1.cross(&(b2 / b2.norm()));
    m1.dot(&n2).atan2(n1.dot(&n2)) - theta0
}

/// Logs, exponentials, trigonometry and a parameter in an exponent.
#[constraint]
fn mix_transcendental(a: Vec3, b: Vec3, k: f64) -> f64 {
    let d = a - b;
    (d.norm_squared() + 1.0).ln() * k.exp() + d.x.sin() * d.y.cos() - (0.5 * d.z).tan()
        + (d.x * d.x + 2.0).powf(k)
}

/// Normalisation, a branch, integer and real powers, `abs` and `sqrt`.
#[constraint]
fn mix_piecewise(a: Vec3, b: Vec3, c: Vec3) -> f64 {
    let u = (b - a).normalize();
    let w = c - a;
    let s = u.dot(&w);
    if s > 0.0 {
        s.powi(3) + w.norm().sqrt() - 1.0 / (1.0 + w.y.powi(-2))
    } else {
        (s * s + 1.0).sqrt().powf(1.5) - w.z.abs()
    }
}

/// Time, `atan2`, `asin`, `acos`, `atan`, `min`, `max`, a cross product.
#[constraint]
fn mix_timed(a: Vec3, b: Vec3, #[time] t: f64, w: f64) -> f64 {
    let d = a - b;
    let e = Vec3::new(t, 1.0, 2.0);
    (d.x * t.cos() + d.y * (w * t).sin()).atan2(1.0 + d.z * d.z)
        + (0.3 * d.norm()).min(0.6).asin()
        + e.cross(&d).norm().max(0.05) * (0.2 * d.x).acos()
        + (d.y * t).atan()
}

/// A vector function with a time dependence.
#[constraint]
fn mix_vector(a: Vec3, b: Vec3, #[time] t: f64) -> Vec3 {
    let d = a - b;
    d.cross(&Vec3::new(1.0, 2.0, 3.0)) * d.norm()
        + Vec3::new(d.x.exp(), d.y.atan(), (t * d.z).sin())
}

/// `a` and `b` agree to rounding (they may factor differently).
fn close(what: &str, analytic: f64, other: f64) -> Result<(), TestCaseError> {
    let tol = 1e-12 * (1.0 + analytic.abs());
    prop_assert!(
        (analytic - other).abs() <= tol,
        "{what}: {analytic:e} against {other:e}, diff {:e} > {tol:e}",
        (analytic - other).abs()
    );
    Ok(())
}

/// Every check of `testing::check_state` for one constraint at one state,
/// which must be compared in full (no singular or unresolved entry).
fn check<C: Constraint<N, D>, const N: usize, const D: usize>(
    c: &C,
    x: [Vec3; N],
    v: [Vec3; N],
    t: f64,
) -> Result<(), TestCaseError> {
    match check_state(c, &x, &v, t) {
        Ok(Outcome::Checked(_)) => Ok(()),
        Ok(other) => Err(TestCaseError::fail(format!(
            "`{}` not compared at x = {x:?}, v = {v:?}, t = {t}: {other:?}",
            C::NAME
        ))),
        Err(m) => Err(TestCaseError::fail(m.to_string())),
    }
}

fn vecs<const N: usize>(c: &[f64]) -> [Vec3; N] {
    std::array::from_fn(|i| Vec3::new(c[3 * i], c[3 * i + 1], c[3 * i + 2]))
}

/// The `_into` forms of a generated struct (inherent methods, so a macro
/// per type) write exactly the by-value results into a caller's buffer,
/// every number of it: the buffers start as NaN.
macro_rules! into_forms {
    ($($ty:ident: $n:literal, $d:literal;)*) => {$(
        impl IntoForms<$n, $d> for $ty {
            fn check(&self, x: &[Vec3; $n], t: f64) -> Result<(), TestCaseError> {
                let nan = Vec3::repeat(f64::NAN);
                let m = phasespace::sim::Matrix3::repeat(f64::NAN);
                let mut g = ([f64::NAN; $d], [[nan; $n]; $d]);
                self.value_gradient_into(x, t, &mut g);
                let want = self.value_gradient(x, t);
                let none = None::<std::iter::Empty<&phasespace::sim::Matrix3<f64>>>;
                prop_assert_eq!(bits(&g.0, &g.1, none.clone()), bits(&want.0, &want.1, none));
                let mut gh = ([f64::NAN; $d], [[nan; $n]; $d], [[[m; $n]; $n]; $d]);
                self.value_gradient_hessian_into(x, t, &mut gh);
                let want = self.value_gradient_hessian(x, t);
                prop_assert_eq!(
                    bits(&gh.0, &gh.1, Some(gh.2.iter().flatten().flatten())),
                    bits(&want.0, &want.1, Some(want.2.iter().flatten().flatten()))
                );
                Ok(())
            }
        }
    )*};
}

trait IntoForms<const N: usize, const D: usize> {
    fn check(&self, x: &[Vec3; N], t: f64) -> Result<(), TestCaseError>;
}

into_forms! {
    Distance: 2, 1;
    Coincidence: 2, 3;
    TriangleArea: 3, 1;
    Angle: 3, 1;
    TetrahedronVolume: 4, 1;
    MovingPin: 1, 3;
}

/// Every number of `C`, `J` (and `H`) as bits, NaN included.
fn bits<'a, const N: usize, const D: usize>(
    c: &[f64; D],
    j: &[[Vec3; N]; D],
    h: Option<impl Iterator<Item = &'a phasespace::sim::Matrix3<f64>>>,
) -> Vec<u64> {
    let mut b: Vec<u64> = c.iter().map(|x| x.to_bits()).collect();
    b.extend(
        j.iter()
            .flatten()
            .flat_map(|v| v.iter().map(|x| x.to_bits())),
    );
    if let Some(h) = h {
        b.extend(h.flat_map(|m| m.iter().map(|x| x.to_bits())));
    }
    b
}

fn same_into<const N: usize, const D: usize>(
    c: &impl IntoForms<N, D>,
    x: &[Vec3; N],
    t: f64,
) -> Result<(), TestCaseError> {
    c.check(x, t)
}

fn coords(n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>, f64, f64)> {
    (
        prop::collection::vec(-1.0f64..1.0, 3 * n),
        prop::collection::vec(-1.0f64..1.0, 3 * n),
        -2.0f64..2.0,
        0.0f64..1.0,
    )
}

fn min_pair_distance(x: &[Vec3]) -> f64 {
    let mut m = f64::INFINITY;
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            m = m.min((x[i] - x[j]).norm());
        }
    }
    m
}

proptest! {
    // 1,000 accepted cases per test; rejections (states near a singular
    // point) are redrawn.
    #![proptest_config(ProptestConfig {
        cases: 1000,
        max_global_rejects: 1_000_000,
        // A fixed seed: CI runs the same cases every time.
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5EED_0003),
        ..ProptestConfig::default()
    })]

    #[test]
    fn distance((x, v, t, p) in coords(2)) {
        let x: [Vec3; 2] = vecs(&x);
        prop_assume!(min_pair_distance(&x) > 0.1);
        check(&Distance { particles: [0, 1], r: p }, x, vecs(&v), t)?;
    }

    #[test]
    fn coincidence((x, v, t, _p) in coords(2)) {
        check(&Coincidence { particles: [0, 1] }, vecs(&x), vecs(&v), t)?;
    }

    #[test]
    fn angle((x, v, t, p) in coords(3)) {
        let x: [Vec3; 3] = vecs(&x);
        let (u, w) = (x[0] - x[1], x[2] - x[1]);
        // Away from degenerate edges and from θ = 0, π (|u × w| = 0).
        prop_assume!(u.norm() > 0.1 && w.norm() > 0.1 && u.cross(&w).norm() > 0.05 * u.norm() * w.norm());
        check(&Angle { particles: [0, 1, 2], theta0: p }, x, vecs(&v), t)?;
    }

    #[test]
    fn triangle_area((x, v, t, p) in coords(3)) {
        let x: [Vec3; 3] = vecs(&x);
        prop_assume!((x[1] - x[0]).cross(&(x[2] - x[0])).norm() > 0.02);
        check(&TriangleArea { particles: [0, 1, 2], a0: p }, x, vecs(&v), t)?;
    }

    #[test]
    fn tetrahedron_volume((x, v, t, p) in coords(4)) {
        check(&TetrahedronVolume { particles: [0, 1, 2, 3], v0: p }, vecs(&x), vecs(&v), t)?;
    }

    #[test]
    fn point_on_plane((x, v, t, p) in coords(1), n in prop::array::uniform3(-1.0f64..1.0)) {
        prop_assume!(Vec3::from(n).norm() > 0.1);
        let c = PointOnPlane { particles: [0], px: p, py: -p, pz: 0.5, nx: n[0], ny: n[1], nz: n[2] };
        check(&c, vecs(&x), vecs(&v), t)?;
    }

    #[test]
    fn point_on_circle((x, v, t, p) in coords(1), n in prop::array::uniform3(-1.0f64..1.0)) {
        let n = Vec3::from(n);
        prop_assume!(n.norm() > 0.1);
        let x: [Vec3; 1] = vecs(&x);
        let d = x[0] - Vec3::new(0.1, 0.2, -0.1);
        let nn = n.normalize();
        // Away from the axis, where the nearest point of the circle is undefined.
        prop_assume!((d - nn * d.dot(&nn)).norm() > 0.1);
        let c = PointOnCircle { particles: [0], cx: 0.1, cy: 0.2, cz: -0.1, nx: n.x, ny: n.y, nz: n.z, r: p };
        check(&c, x, vecs(&v), t)?;
    }

    #[test]
    fn moving_pin((x, v, t, p) in coords(1)) {
        let c = MovingPin { particles: [0], cx: 0.5, cy: -0.5, cz: 0.25, r: p, omega: 2.5 };
        check(&c, vecs(&x), vecs(&v), t)?;
    }

    #[test]
    fn dihedral_angle((x, v, t, p) in coords(4)) {
        let x: [Vec3; 4] = vecs(&x);
        let (b1, b2, b3) = (x[1] - x[0], x[2] - x[1], x[3] - x[2]);
        // Both triangles away from degenerate (the angle is undefined there).
        prop_assume!(b2.norm() > 0.1 && b1.cross(&b2).norm() > 0.05 && b2.cross(&b3).norm() > 0.05);
        // Away from the branch cut of atan2 at ±π, where the angle jumps by
        // 2π inside the finite-difference stencil (its derivative is smooth
        // there, the difference quotient is not).
        let (n1, n2) = (b1.cross(&b2), b2.cross(&b3));
        let phi = n1.cross(&b2.normalize()).dot(&n2).atan2(n1.dot(&n2));
        prop_assume!(phi.abs() < std::f64::consts::PI - 0.05);
        check(&Dihedral { particles: [0, 1, 2, 3], theta0: p }, x, vecs(&v), t)?;
    }

    #[test]
    fn transcendental_mix((x, v, t, p) in coords(2)) {
        check(&MixTranscendental { particles: [0, 1], k: p }, vecs(&x), vecs(&v), t)?;
    }

    #[test]
    fn piecewise_mix((x, v, t, _p) in coords(3)) {
        let x: [Vec3; 3] = vecs(&x);
        let u = x[1] - x[0];
        let w = x[2] - x[0];
        // Away from the branch switch (s = 0), the kink of |w_z| and the pole of w_y⁻².
        prop_assume!(u.norm() > 0.1 && u.normalize().dot(&w).abs() > 0.01 && w.z.abs() > 0.01 && w.y.abs() > 0.05);
        check(&MixPiecewise { particles: [0, 1, 2] }, x, vecs(&v), t)?;
    }

    #[test]
    fn timed_mix((x, v, t, p) in coords(2)) {
        let x: [Vec3; 2] = vecs(&x);
        let d = x[0] - x[1];
        let e = Vec3::new(t, 1.0, 2.0);
        // Away from the kinks of min and max.
        prop_assume!((0.3 * d.norm() - 0.6).abs() > 0.01 && (e.cross(&d).norm() - 0.05).abs() > 0.01);
        check(&MixTimed { particles: [0, 1], w: p }, x, vecs(&v), t)?;
    }

    #[test]
    fn vector_mix((x, v, t, _p) in coords(2)) {
        let x: [Vec3; 2] = vecs(&x);
        prop_assume!(min_pair_distance(&x) > 0.1);
        check(&MixVector { particles: [0, 1] }, x, vecs(&v), t)?;
    }

    #[test]
    fn into_forms_write_the_by_value_results((x, _v, t, p) in coords(4)) {
        let x4: [Vec3; 4] = vecs(&x);
        let (x2, x3) = ([x4[0], x4[1]], [x4[0], x4[1], x4[2]]);
        same_into(&Distance { particles: [0, 1], r: p }, &x2, t)?;
        same_into(&Coincidence { particles: [0, 1] }, &x2, t)?;
        same_into(&TriangleArea { particles: [0, 1, 2], a0: p }, &x3, t)?;
        same_into(&Angle { particles: [0, 1, 2], theta0: p }, &x3, t)?;
        same_into(&TetrahedronVolume { particles: [0, 1, 2, 3], v0: p }, &x4, t)?;
        let pin = MovingPin { particles: [0], cx: p, cy: 0.5, cz: -0.25, r: 0.75, omega: 3.0 };
        same_into(&pin, &[x4[0]], t)?;
    }

    #[test]
    fn gradient_and_hessian_functions_match_eval((x, v, t, p) in coords(4)) {
        let x: [Vec3; 4] = vecs(&x);
        let (b1, b2, b3) = (x[1] - x[0], x[2] - x[1], x[3] - x[2]);
        prop_assume!(b2.norm() > 0.1 && b1.cross(&b2).norm() > 0.05 && b2.cross(&b3).norm() > 0.05);
        // Away from the branch cut of atan2 at ±π, where the angle jumps by
        // 2π inside the finite-difference stencil (its derivative is smooth
        // there, the difference quotient is not).
        let (n1, n2) = (b1.cross(&b2), b2.cross(&b3));
        let phi = n1.cross(&b2.normalize()).dot(&n2).atan2(n1.dot(&n2));
        prop_assume!(phi.abs() < std::f64::consts::PI - 0.05);
        let c = Dihedral { particles: [0, 1, 2, 3], theta0: p };
        let (e, s) = c.eval_second(&x, &vecs(&v), t);
        let (c1, j1) = c.value_gradient(&x, t);
        let (c2, j2, h2) = c.value_gradient_hessian(&x, t);
        prop_assert_eq!(c1, c2);
        // The `_into` forms write the same bits into a caller's buffer
        // (filled with NaN first, so that a number left unwritten shows).
        let nan = Vec3::repeat(f64::NAN);
        let mut g = ([f64::NAN], [[nan; 4]]);
        c.value_gradient_into(&x, t, &mut g);
        prop_assert_eq!(g, (c1, j1));
        let mut gh = ([f64::NAN], [[nan; 4]], [[[phasespace::sim::Matrix3::repeat(f64::NAN); 4]; 4]]);
        c.value_gradient_hessian_into(&x, t, &mut gh);
        prop_assert_eq!(gh, (c2, j2, h2));
        close("value_gradient C", c1[0], e.c[0])?;
        for i in 0..4 {
            prop_assert!((j1[0][i] - e.jac[0][i]).norm() <= 1e-12 * (1.0 + e.jac[0][i].norm()));
            prop_assert_eq!(j1[0][i], j2[0][i]);
            for j in 0..4 {
                prop_assert!((h2[0][i][j] - s.hess[0][i][j]).norm() <= 1e-12 * (1.0 + s.hess[0][i][j].norm()));
                prop_assert_eq!(h2[0][i][j], h2[0][j][i].transpose());
            }
        }
    }
}

/// The seeded checker's verdict on one constraint: passed, with most
/// states compared, near-degenerate ones among them where the constraint
/// has two particles or more.
fn passes(r: Result<Report, phasespace::testing::CheckError>, degenerate: bool) {
    let r = r.unwrap_or_else(|e| panic!("{e}"));
    println!("{r}");
    assert!(
        r.checked * 4 >= r.drawn * 3,
        "fewer than 3/4 of the states compared:\n{r}"
    );
    if degenerate {
        assert!(r.near_degenerate >= r.drawn / 8, "{r}");
    }
}

#[test]
fn checker_passes_the_standard_constraints() {
    let ck = Checker::new(0x5EED_0019);
    passes(
        ck.check_with(|g| Distance {
            particles: [0, 1],
            r: g.uniform(0.0, 1.0),
        }),
        true,
    );
    passes(ck.check(&Coincidence { particles: [0, 1] }), true);
    passes(
        ck.check_with(|g| Angle {
            particles: [0, 1, 2],
            theta0: g.uniform(0.0, 3.0),
        }),
        true,
    );
    passes(
        ck.check_with(|g| TriangleArea {
            particles: [0, 1, 2],
            a0: g.uniform(0.0, 1.0),
        }),
        true,
    );
    passes(
        ck.check_with(|g| TetrahedronVolume {
            particles: [0, 1, 2, 3],
            v0: g.uniform(-0.5, 0.5),
        }),
        true,
    );
    passes(
        ck.check_with(|g| {
            let n = g.direction();
            PointOnPlane {
                particles: [0],
                px: g.uniform(-1.0, 1.0),
                py: 0.2,
                pz: -0.3,
                nx: n.x,
                ny: n.y,
                nz: n.z,
            }
        }),
        false,
    );
    passes(
        ck.check_with(|g| {
            let n = g.direction();
            let r = g.uniform(0.1, 1.0);
            PointOnCircle {
                particles: [0],
                cx: 0.1,
                cy: 0.2,
                cz: -0.1,
                nx: n.x,
                ny: n.y,
                nz: n.z,
                r,
            }
        }),
        false,
    );
    passes(
        ck.check_with(|g| MovingPin {
            particles: [0],
            cx: 0.5,
            cy: -0.5,
            cz: 0.25,
            r: g.uniform(0.0, 1.0),
            omega: 2.5,
        }),
        false,
    );
}

#[test]
fn checker_passes_the_mixed_test_functions() {
    let ck = Checker::new(0x5EED_0020);
    passes(
        ck.check_with(|g| Dihedral {
            particles: [0, 1, 2, 3],
            theta0: g.uniform(-3.0, 3.0),
        }),
        true,
    );
    passes(
        ck.check_with(|g| MixTranscendental {
            particles: [0, 1],
            k: g.uniform(0.0, 1.0),
        }),
        true,
    );
    passes(
        ck.check(&MixPiecewise {
            particles: [0, 1, 2],
        }),
        true,
    );
    passes(
        ck.check_with(|g| MixTimed {
            particles: [0, 1],
            w: g.uniform(0.0, 1.0),
        }),
        true,
    );
    passes(ck.check(&MixVector { particles: [0, 1] }), true);
}
