//! The input language's newer forms, each checked end to end against
//! finite differences of the *original Rust function* (compiled by rustc
//! with the standard library's functions, independently of the macro's
//! differentiator):
//!
//! * calls of `#[constraint::helper]` functions, from the same module and
//!   from another, a helper calling a helper, `f64` and `Vec3` arguments;
//! * `#[param] anchor: Vec3` parameters (struct fields, not particles);
//! * `&&`, `||` and `!` in the condition of an `if`;
//! * `sinh cosh tanh hypot powi`;
//! * `a.dot(b)` and `a.cross(b)` without `&`;
//! * the generated constructors `new` and `at_rest` (`C = 0` at the given
//!   positions, for a rest slope other than −1 and with time), and their
//!   typed errors;
//! * `#[constraint(name = "…")]`, `ConstraintType` and `Gradients` through
//!   generic bounds.
//!
//! For each: `C` equals the function; `J` equals central differences of the
//! function (step `h = 10⁻⁶·(1 + |x|)`, error `O(h²)` plus rounding
//! `ε|C|/h`, tolerance `10⁻⁶·(1 + |J|)`); `H` equals central differences of
//! `J`; `Ċ = J·v + ∂C/∂t` with `∂C/∂t` by differences in `t`; `∂Ċ/∂x`
//! equals differences of `Ċ` at fixed `v`; the fused evaluations agree.

// The checks index J and H by particle and axis to name the entry in
// their messages; `!(d.y < w)` is the negation the language must accept.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use phasespace::prelude::*;
use phasespace::sim::constraint::ConstraintKind;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

#[constraint::helper]
fn sq(s: f64) -> f64 {
    s * s
}

#[constraint::helper]
fn mid(a: Vec3, b: Vec3) -> Vec3 {
    (a + b) * 0.5
}

/// A helper calling a helper.
#[constraint::helper]
fn dist_sq(a: Vec3, b: Vec3) -> f64 {
    let d = a - b;
    sq(d.x) + sq(d.y) + sq(d.z)
}

mod geometry {
    use phasespace::prelude::*;

    /// The cotangent of the angle between `u` and `w`, a helper of another module.
    #[constraint::helper]
    pub fn cot(u: Vec3, w: Vec3) -> f64 {
        u.dot(w) / u.cross(w).norm()
    }
}
use geometry::cot;

/// Helpers from this module: the distance from `c` to the midpoint of `ab`.
#[constraint]
fn midpoint_gap(a: Vec3, b: Vec3, c: Vec3, #[rest] s0: f64) -> f64 {
    dist_sq(mid(a, b), c).sqrt() - s0
}

/// A helper from another module, imported with `use`.
#[constraint]
fn cotangent(a: Vec3, b: Vec3, c: Vec3, k: f64) -> f64 {
    k * cot(a - b, c - b)
}

/// A `Vec3` parameter.
#[constraint]
fn tether(a: Vec3, #[param] anchor: Vec3, #[rest] len: f64) -> f64 {
    (a - anchor).norm() - len
}

/// `&&`, `||` and `!` in conditions.
#[constraint]
fn piecewise(a: Vec3, b: Vec3, w: f64) -> f64 {
    let d = a - b;
    if d.x > -w && d.x < w || !(d.y < w) {
        d.x * d.y + d.z
    } else {
        d.norm_squared()
    }
}

/// The hyperbolic functions, `hypot` and `powi`.
#[constraint]
fn hyperbolic(a: Vec3, b: Vec3) -> f64 {
    let d = (a - b) * 0.5;
    d.x.tanh() * d.y.cosh() + d.z.sinh() + d.x.hypot(d.y) + d.z.powi(3)
}

/// `dot` and `cross` without `&`.
#[constraint]
fn unborrowed(a: Vec3, b: Vec3, c: Vec3) -> f64 {
    (b - a).dot(c - a) + a.cross(b).dot(c)
}

/// A renamed struct (a dihedral bending constraint over four particles).
#[constraint(name = "Bend4")]
fn bend(a: Vec3, b: Vec3, c: Vec3, d: Vec3, #[rest] theta0: f64) -> f64 {
    let e = c - b;
    let n1 = (a - b).cross(e);
    let n2 = (d - b).cross(e);
    n1.cross(n2).dot(e / e.norm()).atan2(n1.dot(n2)) - theta0
}

/// A rest slope of −2 and time: `C = |a − p(t)| − 2 r₀`.
#[constraint]
fn orbit_gap(a: Vec3, #[time] t: f64, w: f64, #[rest] r0: f64) -> f64 {
    (a - Vec3::new(t.cos(), (w * t).sin(), 0.0)).norm() - 2.0 * r0
}

const H: f64 = 1e-6;

fn close(what: &str, got: f64, want: f64, tol: f64) -> Result<(), TestCaseError> {
    let ok = (got - want).abs() <= tol * (1.0 + want.abs());
    prop_assert!(
        ok,
        "{what}: generated {got:e}, reference {want:e} (tolerance {tol:e})"
    );
    Ok(())
}

/// Check `c` against the original function `f(x, t)` at `(x, v, t)`.
fn check<C: Gradients<N, 1>, const N: usize>(
    c: &C,
    f: impl Fn(&[Vec3; N], f64) -> f64,
    x: [Vec3; N],
    v: [Vec3; N],
    t: f64,
) -> Result<(), TestCaseError> {
    let value = f(&x, t);
    close("C", c.value(&x, t)[0], value, 1e-12)?;
    let (cg, jac) = c.value_gradient(&x, t);
    close("value_gradient C", cg[0], value, 1e-12)?;
    let shifted = |i: usize, a: usize, h: f64| {
        let mut y = x;
        y[i][a] += h;
        y
    };
    let step = |i: usize, a: usize| H * (1.0 + x[i][a].abs());
    // J against differences of the function.
    for i in 0..N {
        for a in 0..3 {
            let h = step(i, a);
            let fd = (f(&shifted(i, a, h), t) - f(&shifted(i, a, -h), t)) / (2.0 * h);
            close(&format!("J[{i}][{a}]"), jac[0][i][a], fd, 1e-6)?;
        }
    }
    // H against differences of J, and against eval_second's.
    let (_, _, hess) = c.value_gradient_hessian(&x, t);
    let (e, second) = c.eval_second(&x, &v, t);
    for j in 0..N {
        for b in 0..3 {
            let h = step(j, b);
            let up = c.value_gradient(&shifted(j, b, h), t).1;
            let down = c.value_gradient(&shifted(j, b, -h), t).1;
            for i in 0..N {
                for a in 0..3 {
                    let fd = (up[0][i][a] - down[0][i][a]) / (2.0 * h);
                    close(
                        &format!("H[{i}][{j}][({a}, {b})]"),
                        hess[0][i][j][(a, b)],
                        fd,
                        1e-5,
                    )?;
                    close(
                        "eval_second H",
                        second.hess[0][i][j][(a, b)],
                        hess[0][i][j][(a, b)],
                        1e-12,
                    )?;
                }
            }
            let cdot_up = c.eval(&shifted(j, b, h), &v, t).cdot[0];
            let cdot_down = c.eval(&shifted(j, b, -h), &v, t).cdot[0];
            let fd = (cdot_up - cdot_down) / (2.0 * h);
            close(
                &format!("dĊ/dx[{j}][{b}]"),
                second.dcdot_dx[0][j][b],
                fd,
                1e-5,
            )?;
        }
    }
    // Ċ = J·v + ∂C/∂t.
    let ht = H * (1.0 + t.abs());
    let dcdt = (f(&x, t + ht) - f(&x, t - ht)) / (2.0 * ht);
    let jv: f64 = (0..N).map(|i| jac[0][i].dot(&v[i])).sum();
    close("Ċ", e.cdot[0], jv + dcdt, 1e-6)?;
    close("eval C", e.c[0], value, 1e-12)?;
    Ok(())
}

fn vec3() -> impl Strategy<Value = Vec3> {
    prop::array::uniform3(-2.0..2.0f64).prop_map(Vec3::from)
}

fn states<const N: usize>() -> impl Strategy<Value = ([Vec3; N], [Vec3; N], f64)> {
    (
        prop::collection::vec(vec3(), N),
        prop::collection::vec(vec3(), N),
        -3.0..3.0f64,
    )
        .prop_map(|(x, v, t)| {
            let arr = |s: Vec<Vec3>| -> [Vec3; N] { std::array::from_fn(|i| s[i]) };
            (arr(x), arr(v), t)
        })
}

/// Whether the three points are far enough from collinear for the
/// singular points (a zero cross product) to stay away from the differences.
fn spread(a: Vec3, b: Vec3, c: Vec3) -> bool {
    (a - b).cross(&(c - b)).norm() > 0.1 && (a - b).norm() > 0.1 && (c - b).norm() > 0.1
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn helpers_are_inlined((x, v, t) in states::<3>(), s0 in -1.0..1.0f64) {
        prop_assume!((((x[0] + x[1]) * 0.5) - x[2]).norm() > 0.1);
        let c = MidpointGap::new([0, 1, 2], s0);
        check(&c, |x, _| midpoint_gap(x[0], x[1], x[2], s0), x, v, t)?;
    }

    #[test]
    fn helpers_of_another_module_are_inlined((x, v, t) in states::<3>(), k in -2.0..2.0f64) {
        prop_assume!(spread(x[0], x[1], x[2]));
        let c = Cotangent::new([0, 1, 2], k);
        check(&c, |x, _| cotangent(x[0], x[1], x[2], k), x, v, t)?;
    }

    #[test]
    fn vec3_parameters_are_fields((x, v, t) in states::<1>(), anchor in vec3(), len in 0.0..1.0f64) {
        prop_assume!((x[0] - anchor).norm() > 0.1);
        let c = Tether::new([0], anchor, len);
        prop_assert_eq!(c.anchor, anchor);
        prop_assert_eq!(Tether::PARAMETERS, &["anchor.x", "anchor.y", "anchor.z", "len"][..]);
        prop_assert_eq!(c.parameters(), vec![anchor.x, anchor.y, anchor.z, len]);
        prop_assert_eq!(Tether::from_parts([0], &c.parameters()), Some(c));
        check(&c, |x, _| tether(x[0], anchor, len), x, v, t)?;
    }

    #[test]
    fn conditions_join_comparisons((x, v, t) in states::<2>(), w in 0.1..1.5f64) {
        let d = x[0] - x[1];
        // Away from the switching surfaces, where differences cross a branch.
        prop_assume!((d.x.abs() - w).abs() > 0.01 && (d.y - w).abs() > 0.01);
        let c = Piecewise::new([0, 1], w);
        check(&c, |x, _| piecewise(x[0], x[1], w), x, v, t)?;
    }

    #[test]
    fn hyperbolic_functions_hypot_and_powi((x, v, t) in states::<2>()) {
        let d = (x[0] - x[1]) * 0.5;
        prop_assume!(d.x.hypot(d.y) > 0.1);
        check(&Hyperbolic::new([0, 1]), |x, _| hyperbolic(x[0], x[1]), x, v, t)?;
    }

    #[test]
    fn dot_and_cross_take_values((x, v, t) in states::<3>()) {
        check(&Unborrowed::new([0, 1, 2]), |x, _| unborrowed(x[0], x[1], x[2]), x, v, t)?;
    }

    #[test]
    fn a_renamed_dihedral((x, v, t) in states::<4>(), theta0 in -3.0..3.0f64) {
        prop_assume!(spread(x[0], x[1], x[2]) && spread(x[3], x[1], x[2]));
        let c = Bend4::new([0, 1, 2, 3], theta0);
        check(&c, |x, _| bend(x[0], x[1], x[2], x[3], theta0), x, v, t)?;
    }

    #[test]
    fn time_and_a_rest_slope_of_two((x, v, t) in states::<1>(), w in -2.0..2.0f64, r0 in 0.0..1.0f64) {
        let p = Vec3::new(t.cos(), (w * t).sin(), 0.0);
        prop_assume!((x[0] - p).norm() > 0.1);
        let c = OrbitGap::new([0], w, r0);
        check(&c, |x, t| orbit_gap(x[0], t, w, r0), x, v, t)?;
    }

    /// `at_rest` makes `C = 0` at the given positions: for slope −1
    /// (`midpoint_gap`, `bend`), −2 with time (`orbit_gap`), and through
    /// `ConstraintKind::rest_value`.
    #[test]
    fn at_rest_is_at_rest((x, _v, t) in states::<4>(), w in -2.0..2.0f64) {
        let positions = [x[3], x[0], x[1], x[2], Vec3::zeros()];
        let m = MidpointGap::at_rest([1, 2, 3], &positions).expect("in range");
        prop_assert!(m.value(&[x[0], x[1], x[2]], 0.0)[0].abs() <= 1e-14 * (1.0 + m.s0.abs()));
        prop_assume!(spread(x[0], x[1], x[2]) && spread(x[3], x[1], x[2]));
        let b = Bend4::at_rest([1, 2, 3, 0], &positions).expect("in range");
        prop_assert!(b.value(&[x[0], x[1], x[2], x[3]], 0.0)[0].abs() <= 1e-14);
        prop_assert!((b.theta0 - bend(x[0], x[1], x[2], x[3], 0.0)).abs() <= 1e-15);
        let o = OrbitGap::at_rest([0], &positions, t, w).expect("in range");
        prop_assert_eq!(o.w, w);
        let c = o.value(&[positions[0]], t)[0];
        prop_assert!(c.abs() <= 1e-14 * (1.0 + o.r0.abs()), "C = {c:e} at rest (r0 = {})", o.r0);
        prop_assert_eq!(OrbitGap::REST_SLOPE, -2.0);
        let kind = OrbitGap::kind();
        prop_assert_eq!(kind.rest, Some("r0"));
        // The kind evaluates at t = 0.
        let r = kind.rest_value(&[0], &[w, 123.0], &positions).expect("a rest value");
        let at_zero = OrbitGap::at_rest([0], &positions, 0.0, w).expect("in range").r0;
        prop_assert!((r - at_zero).abs() <= 1e-15 * (1.0 + r.abs()), "{r} vs {at_zero}");
    }
}

#[test]
fn at_rest_refuses_bad_indices_and_non_finite_rest_values() {
    let positions = [Vec3::zeros(), Vec3::x(), Vec3::y()];
    match MidpointGap::at_rest([0, 1, 3], &positions) {
        Err(SimError::ParticleOutOfRange { owner, index, len }) => {
            assert_eq!((owner, index, len), ("midpoint_gap", 3, 3));
        }
        other => panic!("expected ParticleOutOfRange, got {other:?}"),
    }
    let bad = [Vec3::zeros(), Vec3::new(f64::NAN, 0.0, 0.0), Vec3::y()];
    match MidpointGap::at_rest([0, 1, 2], &bad) {
        Err(SimError::InvalidParameter {
            owner,
            parameter,
            value,
            ..
        }) => {
            assert_eq!((owner, parameter), ("midpoint_gap", "s0"));
            assert!(value.is_nan());
        }
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
    // An infinite position is an infinite rest length, refused.
    let far = [Vec3::new(f64::INFINITY, 0.0, 0.0)];
    assert!(matches!(
        Tether::at_rest([0], &far, Vec3::zeros()),
        Err(SimError::InvalidParameter {
            owner: "tether",
            parameter: "len",
            ..
        })
    ));
}

/// What generic code sees: `ConstraintType` without `N` and `D`, and
/// `Gradients` through a bound.
#[test]
fn generated_types_are_reachable_generically() {
    fn describe<C: ConstraintType>() -> (&'static str, usize, Option<&'static str>) {
        let k: ConstraintKind = C::kind();
        (k.name, k.particles, k.rest)
    }
    assert_eq!(describe::<Bend4>(), ("bend", 4, Some("theta0")));
    assert_eq!(describe::<Tether>(), ("tether", 1, Some("len")));
    assert_eq!(describe::<Piecewise>(), ("piecewise", 2, None));

    fn gradient_at<C: Gradients<1, 1>>(c: &C, x: Vec3) -> Vec3 {
        let mut out = ([0.0], [[Vec3::zeros()]]);
        c.value_gradient_into(&[x], 0.0, &mut out);
        out.1[0][0]
    }
    let t = Tether::new([0], Vec3::new(1.0, 2.0, 3.0), 0.5);
    let g = gradient_at(&t, Vec3::new(4.0, 6.0, 3.0));
    assert!((g - Vec3::new(0.6, 0.8, 0.0)).norm() < 1e-15, "{g}");
}

/// A generated force built at rest holds still: the system with only
/// this force and no velocity has zero acceleration.
#[test]
fn a_force_built_at_rest_is_in_equilibrium() -> Result<(), SimError> {
    let mut sys = ParticleSystem::new();
    let x = [
        Vec3::new(0.0, 1.0, 0.2),
        Vec3::zeros(),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.3, -1.0, 0.5),
    ];
    for p in x {
        sys.add_particle(1.0, p, Vec3::zeros())?;
    }
    sys.add_force(Bend4::at_rest([0, 1, 2, 3], sys.positions())?.spring(100.0, 1.0))?;
    let mut d = vec![0.0; sys.dims()];
    sys.derivative(&mut d)?;
    let worst = d.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    assert!(worst < 1e-12, "largest state derivative {worst:e}");
    Ok(())
}
