//! Any two-particle behaviour function used as a pair interaction.
//!
//! A `#[constraint]` over two particles, `C(a, b)` (a type implementing
//! [`Constraint<2, 1>`]), becomes the damped energy force of eq. 2 acting
//! between every pair closer than a cutoff, not just between two fixed
//! particles:
//!
//! ```text
//! s = −ks C − kd Ċ,    f_a = s ∂C/∂x_a,    f_b = s ∂C/∂x_b,    E = ks/2 C²
//! ```
//!
//! *One-sided* ([`ConstraintPair::one_sided`]), the force acts only while
//! `C < 0`: with the standard [`Distance`](crate::constraint::Distance),
//! `C = |a − b| − r`, it keeps particles at least `r` apart and never pulls
//! them together (the damping term may still resist separation briefly
//! while the pair overlaps, as eq. 2's damping does). Force and energy are
//! then continuous at `C = 0` provided `r` lies within the cutoff.
//! *Two-sided*, the behaviour acts on every pair within the cutoff; for a
//! distance the force then jumps from `ks (r_c − r)` to zero where a pair
//! leaves the cutoff, which explicit integrators feel as a kick: prefer a
//! cutoff where `C = 0` or a one-sided law.
//!
//! The pair is presented with the lower particle index as `a`. The stored
//! particle indices of the constraint value are ignored: only its
//! parameters (for example `r`) are used. When `C` depends on `a − b` only
//! (translation invariance, as every pair interaction should), `∂C/∂x_b =
//! −∂C/∂x_a` and the forces are equal and opposite.
//!
//! Jacobians follow [`EnergyForce`](crate::EnergyForce) (Baraff & Witkin
//! 1998) with the generated second derivatives; an inactive one-sided pair
//! contributes nothing.

use super::grid::check_cutoff;
use super::pair::{Pair, PairJacobian, PairLaw};
use crate::constraint::Constraint;
use crate::force::Stiffness;
use crate::{error, SimError, Vec3};
use nalgebra::Matrix3;

/// A two-particle behaviour function `C` acting on every pair within a
/// cutoff, as the damped force of eq. 2.
///
/// ```
/// use phasespace_sim::constraint::Distance;
/// use phasespace_sim::spatial::{ConstraintPair, PairForce};
/// use phasespace_sim::{ParticleSystem, SimError, Vec3};
///
/// let mut sys = ParticleSystem::new();
/// sys.add_particle(1.0, Vec3::new(0.0, 0.0, 0.0), Vec3::zeros())?;
/// sys.add_particle(1.0, Vec3::new(0.05, 0.0, 0.0), Vec3::zeros())?;
/// // Particles closer than r = 0.1 m are pushed apart (ks = 100 N/m).
/// let apart = Distance { particles: [0, 0], r: 0.1 };
/// sys.add_force(PairForce::new(ConstraintPair::new(apart, 100.0, 0.0, 0.1).one_sided()))?;
/// sys.compute_forces()?;
/// assert!((sys.force_accumulators()[0].x + 5.0).abs() < 1e-12); // −ks (r − |l|)
/// # Ok::<(), SimError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct ConstraintPair<C> {
    constraint: C,
    /// Stiffness `ks` of eq. 2.
    pub ks: f64,
    /// Damping `kd` of eq. 2.
    pub kd: f64,
    /// Interaction range (m).
    pub cutoff: f64,
    /// Act only while `C < 0`.
    pub one_sided: bool,
}

impl<C: Constraint<2, 1>> ConstraintPair<C> {
    /// The behaviour of `constraint` (its parameters; its particle indices
    /// are ignored) with stiffness `ks`, damping `kd`, between every pair
    /// closer than `cutoff` (m). Two-sided; see [`one_sided`](Self::one_sided).
    pub fn new(constraint: C, ks: f64, kd: f64, cutoff: f64) -> Self {
        Self {
            constraint,
            ks,
            kd,
            cutoff,
            one_sided: false,
        }
    }

    /// The behaviour built from its parameter values (in the order of
    /// [`Constraint::PARAMETERS`]); a wrong number of values is refused.
    pub fn from_parameters(
        parameters: &[f64],
        ks: f64,
        kd: f64,
        cutoff: f64,
    ) -> Result<Self, SimError> {
        let constraint = C::from_parts([0, 0], parameters).ok_or(SimError::InvalidParameter {
            owner: C::NAME,
            parameter: "parameter count",
            expected: "one value per parameter of the behaviour function",
            value: parameters.len() as f64,
        })?;
        Ok(Self::new(constraint, ks, kd, cutoff))
    }

    /// Act only while `C < 0` (a barrier, never an attraction).
    pub fn one_sided(mut self) -> Self {
        self.one_sided = true;
        self
    }

    /// The behaviour function.
    pub fn constraint(&self) -> &C {
        &self.constraint
    }

    #[inline(always)]
    fn active(&self, c: f64) -> bool {
        !self.one_sided || c < 0.0
    }
}

impl<C: Constraint<2, 1>> PairLaw for ConstraintPair<C> {
    const USES_VELOCITY: bool = true;
    const HAS_POTENTIAL: bool = true;
    const HAS_JACOBIAN: bool = true;

    fn kind(&self) -> &'static str {
        C::NAME
    }

    fn cutoff(&self) -> f64 {
        self.cutoff
    }

    fn validate(&self) -> Result<(), SimError> {
        error::check_non_negative(C::NAME, "ks", self.ks)?;
        error::check_non_negative(C::NAME, "kd", self.kd)?;
        check_cutoff(C::NAME, self.cutoff)?;
        for (name, value) in C::PARAMETERS.iter().zip(self.constraint.parameters()) {
            error::check_finite(C::NAME, name, value)?;
        }
        Ok(())
    }

    #[inline]
    fn forces(&self, pair: &Pair) -> [Vec3; 2] {
        let e = self
            .constraint
            .eval(&[pair.xa, pair.xb], &[pair.va, pair.vb], pair.t);
        if !self.active(e.c[0]) {
            return [Vec3::zeros(); 2];
        }
        let s = -self.ks * e.c[0] - self.kd * e.cdot[0];
        [e.jac[0][0] * s, e.jac[0][1] * s]
    }

    fn potential(&self, pair: &Pair) -> f64 {
        let c = self.constraint.value(&[pair.xa, pair.xb], pair.t)[0];
        if self.active(c) {
            0.5 * self.ks * c * c
        } else {
            0.0
        }
    }

    fn jacobian(&self, pair: &Pair, mode: Stiffness) -> Option<PairJacobian> {
        let (e, h) = self
            .constraint
            .eval_second(&[pair.xa, pair.xb], &[pair.va, pair.vb], pair.t);
        let mut out = PairJacobian::zeros();
        if !self.active(e.c[0]) {
            return Some(out);
        }
        let s = -self.ks * e.c[0] - self.kd * e.cdot[0];
        // As in EnergyForce: in Definite mode the s H term is kept only when
        // no diagonal block shows it indefinite.
        let keep_h = mode == Stiffness::Exact
            || (0..2).all(|i| (h.hess[0][i][i] * s).diagonal().iter().all(|&d| d <= 0.0));
        for i in 0..2 {
            for j in 0..2 {
                let ji = e.jac[0][i];
                let jj: Matrix3<f64> = ji * e.jac[0][j].transpose();
                let mut kx = -jj * self.ks;
                if mode == Stiffness::Exact {
                    kx -= ji * h.dcdot_dx[0][j].transpose() * self.kd;
                }
                if keep_h {
                    kx += h.hess[0][i][j] * s;
                }
                out.dfdx[i][j] = kx;
                out.dfdv[i][j] = -jj * self.kd;
            }
        }
        Some(out)
    }
}
