//! The checker catches wrong derivatives and names them.
//!
//! `Bent` is a hand-written constraint, `C = |a − b| + |c − b| − r(t)` with
//! `r(t) = r₀ + ρ t`, with its derivatives written out:
//!
//! ```text
//! u = a − b, w = c − b, û = u/|u|, ŵ = w/|w|
//! J_a = û,  J_c = ŵ,  J_b = −û − ŵ,  Ċ = Σ J_i·v_i − ρ
//! P_u = (I − û ûᵀ)/|u|,  P_w = (I − ŵ ŵᵀ)/|w|
//! H_aa = P_u, H_ab = H_ba = −P_u, H_cc = P_w, H_cb = H_bc = −P_w,
//! H_bb = P_u + P_w, H_ac = H_ca = 0;   ∂Ċ/∂x_j = Σ_i H_ij v_i
//! ```
//!
//! and each test corrupts one entry (`Fault`) and expects the checker to
//! report exactly that entry.

use super::*;
use crate::constraint::{Constraint, ConstraintEval, ConstraintSecond};
use crate::force::DampedSpring;
use crate::{Gravity, Matrix3, SimError, Vec3};

#[derive(Clone, Copy, Debug, PartialEq)]
enum Fault {
    None,
    /// `J[0][i].a += δ` (in `eval` and `eval_second` alike).
    Jacobian(usize, usize, f64),
    /// `H[0][i][j].ab += δ` and its transpose entry, keeping `H` symmetric.
    Hessian(usize, usize, usize, usize, f64),
    /// `H[0][i][j].ab += δ` alone.
    HessianOneSide(usize, usize, usize, usize, f64),
    /// `Ċ` without its `∂C/∂t = −ρ`.
    NoTimeTerm,
    /// `∂Ċ/∂x[0][i].a += δ`.
    DcdotDx(usize, usize, f64),
}

#[derive(Clone, Debug)]
struct Bent {
    r0: f64,
    rho: f64,
    fault: Fault,
}

impl Bent {
    fn new(fault: Fault) -> Self {
        Self {
            r0: 0.8,
            rho: 0.5,
            fault,
        }
    }

    fn first(
        &self,
        x: &[Vec3; 3],
        v: &[Vec3; 3],
        t: f64,
    ) -> (ConstraintEval<3, 1>, [[Matrix3<f64>; 3]; 3]) {
        let (u, w) = (x[0] - x[1], x[2] - x[1]);
        let (nu, nw) = (u.norm(), w.norm());
        let (uh, wh) = (u / nu, w / nw);
        let mut jac = [uh, -uh - wh, wh];
        if let Fault::Jacobian(i, a, d) = self.fault {
            jac[i][a] += d;
        }
        let mut cdot = jac.iter().zip(v).map(|(j, v)| j.dot(v)).sum::<f64>();
        if self.fault != Fault::NoTimeTerm {
            cdot -= self.rho;
        }
        let pu = (Matrix3::identity() - uh * uh.transpose()) / nu;
        let pw = (Matrix3::identity() - wh * wh.transpose()) / nw;
        let z = Matrix3::zeros();
        let h = [[pu, -pu, z], [-pu, pu + pw, -pw], [z, -pw, pw]];
        let e = ConstraintEval {
            c: [nu + nw - self.r0 - self.rho * t],
            jac: [jac],
            cdot: [cdot],
        };
        (e, h)
    }
}

impl Constraint<3, 1> for Bent {
    const NAME: &'static str = "bent";
    const PARAMETERS: &'static [&'static str] = &["r0", "rho"];
    const TIME_DEPENDENT: bool = true;

    fn particles(&self) -> [usize; 3] {
        [0, 1, 2]
    }
    fn parameters(&self) -> Vec<f64> {
        vec![self.r0, self.rho]
    }
    fn from_parts(_: [usize; 3], p: &[f64]) -> Option<Self> {
        match p {
            &[r0, rho] => Some(Self {
                r0,
                rho,
                fault: Fault::None,
            }),
            _ => None,
        }
    }
    fn value(&self, x: &[Vec3; 3], t: f64) -> [f64; 1] {
        [(x[0] - x[1]).norm() + (x[2] - x[1]).norm() - self.r0 - self.rho * t]
    }
    fn eval(&self, x: &[Vec3; 3], v: &[Vec3; 3], t: f64) -> ConstraintEval<3, 1> {
        self.first(x, v, t).0
    }
    fn eval_second(
        &self,
        x: &[Vec3; 3],
        v: &[Vec3; 3],
        t: f64,
    ) -> (ConstraintEval<3, 1>, ConstraintSecond<3, 1>) {
        let (e, mut h) = self.first(x, v, t);
        let mut dcdot = [Vec3::zeros(); 3];
        for (j, d) in dcdot.iter_mut().enumerate() {
            for i in 0..3 {
                *d += h[i][j].transpose() * v[i];
            }
        }
        match self.fault {
            Fault::Hessian(i, j, a, b, d) => {
                h[i][j][(a, b)] += d;
                h[j][i][(b, a)] += d;
            }
            Fault::HessianOneSide(i, j, a, b, d) => h[i][j][(a, b)] += d,
            Fault::DcdotDx(i, a, d) => dcdot[i][a] += d,
            _ => {}
        }
        (
            e,
            ConstraintSecond {
                hess: [h],
                dcdot_dx: [dcdot],
            },
        )
    }
}

fn mismatch(fault: Fault) -> Box<Mismatch> {
    match Checker::new(11).check(&Bent::new(fault)) {
        Err(CheckError::Mismatch(m)) => m,
        other => panic!("{fault:?} not reported as a mismatch: {other:?}"),
    }
}

/// The correct hand-written derivatives pass, every quantity compared.
#[test]
fn correct_derivatives_pass() {
    let r = Checker::new(11)
        .check(&Bent::new(Fault::None))
        .expect("correct");
    assert!(r.checked >= 200 && r.near_degenerate >= 40, "{r}");
    for q in ["J", "H", "Ċ", "∂Ċ/∂x", "fused evaluations", "H symmetry"] {
        let s = r
            .quantities
            .iter()
            .find(|s| s.name == q)
            .unwrap_or_else(|| panic!("{q} missing: {r}"));
        assert!(s.entries > 0 && s.worst < 1.0, "{r}");
    }
    // The tolerances chosen are far below the errors the tests below plant.
    let j = r.quantities.iter().find(|s| s.name == "J").unwrap();
    assert!(j.max_relative_tolerance < 1e-4, "{r}");
}

/// A wrong Jacobian entry is reported by name, with both values.
#[test]
fn wrong_jacobian_entry_is_named() {
    let m = mismatch(Fault::Jacobian(2, 1, 1e-3));
    assert_eq!(m.entry, "J[0][2].y", "{m}");
    assert_eq!(m.reference, "central differences of C");
    assert!((m.value - m.expected - 1e-3).abs() < 1e-6, "{m}");
    // The message carries the entry, both values and the state.
    let text = m.to_string();
    for part in [
        "`bent`",
        "J[0][2].y",
        &format!("{:e}", m.value),
        &format!("{:e}", m.expected),
        "x = [(",
        "v = [(",
        "r0 = 0.8",
    ] {
        assert!(text.contains(part), "`{part}` missing from:\n{text}");
    }
}

/// A wrong (symmetric) Hessian entry is reported by its finite difference.
#[test]
fn wrong_hessian_entry_is_named() {
    let m = mismatch(Fault::Hessian(1, 2, 0, 2, 1e-3));
    assert!(
        m.entry == "H[0][1][2].xz" || m.entry == "H[0][2][1].zx",
        "{m}"
    );
    assert_eq!(m.reference, "central differences of J");
}

/// A one-sided Hessian error breaks the symmetry `H_ij = H_jiᵀ`.
#[test]
fn asymmetric_hessian_is_named() {
    let m = mismatch(Fault::HessianOneSide(0, 0, 1, 2, 1e-3));
    assert_eq!(m.entry, "H[0][0][0].yz", "{m}");
}

/// `Ċ` without `∂C/∂t` is off by `ρ` along the motion.
#[test]
fn missing_time_term_is_named() {
    let m = mismatch(Fault::NoTimeTerm);
    assert_eq!(m.entry, "Ċ[0]", "{m}");
    assert!((m.value - m.expected - 0.5).abs() < 1e-6, "{m}");
}

/// A wrong `∂Ċ/∂x` entry is reported by name.
#[test]
fn wrong_dcdot_dx_is_named() {
    let m = mismatch(Fault::DcdotDx(1, 0, 1e-3));
    assert_eq!(m.entry, "∂Ċ/∂x[0][1].x", "{m}");
}

/// The check is sensitive: an error of 10⁻⁶ in one Jacobian entry (of
/// size about 1) is still found.
#[test]
fn small_errors_are_found() {
    let m = mismatch(Fault::Jacobian(0, 2, 1e-6));
    assert_eq!(m.entry, "J[0][0].z", "{m}");
}

/// At a singular point (two particles coincide) nothing is compared.
#[test]
fn singular_state_is_skipped() {
    let x = [Vec3::zeros(), Vec3::zeros(), Vec3::x()];
    let v = [Vec3::zeros(); 3];
    assert_eq!(
        check_state(&Bent::new(Fault::None), &x, &v, 0.0),
        Ok(Outcome::Singular("C, J or Ċ"))
    );
}

/// `C = |a_x|`, written out: `J = (sign a_x, 0, 0)`, `H = 0`; a kink at 0.
#[derive(Clone, Debug)]
struct Kinked;

impl Constraint<1, 1> for Kinked {
    const NAME: &'static str = "kinked";
    const PARAMETERS: &'static [&'static str] = &[];
    const TIME_DEPENDENT: bool = false;
    fn particles(&self) -> [usize; 1] {
        [0]
    }
    fn parameters(&self) -> Vec<f64> {
        vec![]
    }
    fn from_parts(_: [usize; 1], _: &[f64]) -> Option<Self> {
        Some(Kinked)
    }
    fn value(&self, x: &[Vec3; 1], _: f64) -> [f64; 1] {
        [x[0].x.abs()]
    }
    fn eval(&self, x: &[Vec3; 1], v: &[Vec3; 1], t: f64) -> ConstraintEval<1, 1> {
        self.eval_second(x, v, t).0
    }
    fn eval_second(
        &self,
        x: &[Vec3; 1],
        v: &[Vec3; 1],
        t: f64,
    ) -> (ConstraintEval<1, 1>, ConstraintSecond<1, 1>) {
        let _ = t;
        let j = Vec3::new(x[0].x.signum(), 0.0, 0.0);
        let e = ConstraintEval {
            c: [x[0].x.abs()],
            jac: [[j]],
            cdot: [j.dot(&v[0])],
        };
        (e, ConstraintSecond::default())
    }
}

/// A kink inside every stencil is unresolved, not a mismatch (nor a pass).
#[test]
fn kink_is_unresolved() {
    let x = [Vec3::new(1e-9, 0.3, -0.2)];
    let v = [Vec3::new(0.5, 0.0, 0.0)];
    let out = check_state(&Kinked, &x, &v, 0.0).expect("no mismatch");
    assert_eq!(out, Outcome::Unresolved("J[0][0].x".to_string()));
    // Away from the kink the same constraint is checked in full.
    let x = [Vec3::new(0.4, 0.3, -0.2)];
    assert!(matches!(
        check_state(&Kinked, &x, &v, 0.0),
        Ok(Outcome::Checked(_))
    ));
}

/// Opting out of near-degenerate states draws none; the default draws
/// one in four, and the same seed draws the same report.
#[test]
fn near_degenerate_opt_out() {
    let c = Bent::new(Fault::None);
    let off = Checker::new(5)
        .states(64)
        .near_degenerate(false)
        .check(&c)
        .unwrap();
    assert_eq!(off.near_degenerate, 0);
    let on = Checker::new(5).states(64).check(&c).unwrap();
    assert!(on.near_degenerate > 0 && on.near_degenerate <= 16, "{on}");
    assert_eq!(on, Checker::new(5).states(64).check(&c).unwrap());
}

/// A filter that excludes every state leaves nothing checked: an error,
/// not a pass.
#[test]
fn nothing_checked_is_an_error() {
    let r = Checker::new(1)
        .states(10)
        .only(|_, _, _| false)
        .check(&Bent::new(Fault::None));
    assert!(
        matches!(
            r,
            Err(CheckError::TooFewStates {
                checked: 0,
                filtered: 10,
                ..
            })
        ),
        "{r:?}"
    );
}

/// The hand-written spring (eq. 1) against eq. 1 written out here passes;
/// with the damping term's sign flipped it fails, naming a component.
#[test]
fn law_check_passes_and_fails() {
    let (ks, kd, r) = (40.0, 0.7, 0.6);
    let spring = DampedSpring::new(0, 2, r, ks, kd);
    let law = |sign: f64| {
        move |s: &State| {
            let l = s.x[0] - s.x[2];
            let ld = s.v[0] - s.v[2];
            let fa = -(l / l.norm()) * (ks * (l.norm() - r) + sign * kd * ld.dot(&l) / l.norm());
            vec![fa, Vec3::zeros(), -fa]
        }
    };
    let report = assert_matches_law(&spring, law(1.0));
    assert!(report.checked >= 200, "{report}");
    let err = Checker::new(0).check_law(&spring, law(-1.0)).unwrap_err();
    let CheckError::Mismatch(m) = err else {
        panic!("{err:?}")
    };
    assert!(
        m.entry.starts_with("f[0].") || m.entry.starts_with("f[2]."),
        "{m}"
    );
    assert_eq!(m.reference, "the law");
}

/// Gravity through `force_at_state` is `m g` per particle.
#[test]
fn force_at_reads_masses() {
    let g = Vec3::new(0.0, 0.0, -9.81);
    let s =
        State::new(vec![Vec3::zeros(); 2], vec![Vec3::zeros(); 2], 0.0).with_mass(vec![2.0, 0.5]);
    assert_eq!(
        force_at_state(&Gravity::new(g), &s).unwrap(),
        vec![g * 2.0, g * 0.5]
    );
}

/// Bad states and forces get typed errors naming the culprit.
#[test]
fn force_at_refuses_bad_input() {
    let spring = DampedSpring::new(0, 3, 1.0, 1.0, 0.0);
    let x = [Vec3::zeros(); 2];
    let err = force_at(&spring, &x, &x, 0.0).unwrap_err();
    assert_eq!(
        err,
        CheckError::Force(SimError::ParticleOutOfRange {
            owner: "spring",
            index: 3,
            len: 2
        })
    );
    let err = force_at(&DampedSpring::new(0, 1, 1.0, 1.0, 0.0), &x, &x[..1], 0.0).unwrap_err();
    assert!(
        err.to_string().contains("2 positions, 1 velocities"),
        "{err}"
    );
    let bad = [Vec3::zeros(), Vec3::new(f64::NAN, 0.0, 0.0)];
    let err = force_at(&DampedSpring::new(0, 1, 1.0, 1.0, 0.0), &bad, &x, 0.0).unwrap_err();
    assert!(
        err.to_string().contains("position 1 is not finite"),
        "{err}"
    );
}

/// The hand-written spring's exact Jacobians pass; the generated energy
/// force's too; a spring whose stiffness block is off by a constant fails
/// naming a block entry.
#[test]
fn force_jacobians_checked() {
    let spring = DampedSpring::new(0, 1, 0.5, 40.0, 0.3);
    let r = Checker::new(4)
        .check_force_jacobians(&spring)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(r.checked >= 200, "{r}");
    let bent = crate::force::EnergyForce::new(Bent::new(Fault::None), 7.0, 0.4);
    let r = Checker::new(4)
        .check_force_jacobians(&bent)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(r.checked >= 200, "{r}");
    // The energy force of a Bent whose H is wrong has a wrong ∂f/∂x.
    let wrong =
        crate::force::EnergyForce::new(Bent::new(Fault::Hessian(1, 2, 0, 2, 1e-2)), 7.0, 0.4);
    match Checker::new(4).check_force_jacobians(&wrong) {
        Err(CheckError::Mismatch(m)) => assert!(m.entry.starts_with("∂f/∂x["), "{m}"),
        other => panic!("not refused: {other:?}"),
    }
}
