//! Pair laws: what two particles closer than a cutoff do to each other.
//!
//! A [`PairLaw`] gives the forces on both particles of a pair `(a, b)`
//! from their positions and velocities; [`PairForce`](super::PairForce)
//! applies it to every pair the grid finds. Radial laws — a potential of the
//! distance alone — implement the smaller [`RadialLaw`] and get the rest:
//!
//! ```text
//! d = x_a − x_b,  q = |d|² = r²
//! U(q)                      pair potential, U = 0 at the cutoff
//! f_a = −∇_a U = φ(q) d,    φ = −2 dU/dq = F(r)/r,     f_b = −f_a
//! ```
//!
//! where `F(r)` is the force magnitude along `u = d/r` (positive: repulsive).
//! Writing the force as `φ(q) d` needs no square root for laws of `r²` and
//! no division by `r` where `φ` is finite at `r = 0`; `f_b = −f_a` holds
//! bit for bit, so the pair forces conserve momentum up to the rounding of
//! the sums. The Jacobian (Baraff & Witkin 1998, the spring of eq. 1 being
//! the special case `φ = −ks (1 − r₀/r)`):
//!
//! ```text
//! K = ∂f_a/∂x_a = φ I + 2 φ'(q) d dᵀ          (φ' = dφ/dq)
//! ∂f_a/∂x_b = ∂f_b/∂x_a = −K,   ∂f_b/∂x_b = K,   ∂f/∂v = 0
//! ```
//!
//! `K` has eigenvalue `φ` across the line of centres (twice) and
//! `φ + 2φ' q = F'(r)` along it. The pair's stiffness `[[K, −K], [−K, K]]`
//! is negative semi-definite exactly when `K` is, so
//! [`Stiffness::Definite`] clamps both eigenvalues to `≤ 0`.

use crate::force::Stiffness;
use crate::{SimError, Vec3};
use nalgebra::Matrix3;

/// The state of one pair `(a, b)` handed to a [`PairLaw`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
    /// Position of `a` (m).
    pub xa: Vec3,
    /// Position of `b` (m).
    pub xb: Vec3,
    /// Velocity of `a` (m/s); zero when the law does not
    /// [use velocities](PairLaw::USES_VELOCITY).
    pub va: Vec3,
    /// Velocity of `b` (m/s); zero when the law does not use velocities.
    pub vb: Vec3,
    /// `d = x_a − x_b` (m), exactly as the pair finder computed it.
    pub d: Vec3,
    /// `|d|²` (m²), below the cutoff squared.
    pub r2: f64,
    /// The simulation clock (s).
    pub t: f64,
}

impl Pair {
    /// The pair of `a` at `xa` and `b` at `xb`, at rest, at `t = 0`.
    pub fn at(xa: Vec3, xb: Vec3) -> Self {
        let d = xa - xb;
        Self {
            xa,
            xb,
            va: Vec3::zeros(),
            vb: Vec3::zeros(),
            d,
            r2: d.x * d.x + d.y * d.y + d.z * d.z,
            t: 0.0,
        }
    }
}

/// The Jacobian blocks of a pair's forces: `dfdx[i][j] = ∂f_i/∂x_j` and
/// `dfdv[i][j] = ∂f_i/∂v_j`, index 0 for `a`, 1 for `b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairJacobian {
    /// Position blocks.
    pub dfdx: [[Matrix3<f64>; 2]; 2],
    /// Velocity blocks.
    pub dfdv: [[Matrix3<f64>; 2]; 2],
}

impl PairJacobian {
    /// All blocks zero.
    pub fn zeros() -> Self {
        Self {
            dfdx: [[Matrix3::zeros(); 2]; 2],
            dfdv: [[Matrix3::zeros(); 2]; 2],
        }
    }

    /// The blocks `[[K, −K], [−K, K]]` of a translation-invariant pair,
    /// for positions (`kx`) and velocities (`kv`).
    pub fn symmetric(kx: Matrix3<f64>, kv: Matrix3<f64>) -> Self {
        Self {
            dfdx: [[kx, -kx], [-kx, kx]],
            dfdv: [[kv, -kv], [-kv, kv]],
        }
    }
}

/// What two particles within the cutoff do to each other.
///
/// The pair is always presented with the lower particle index as `a`, so a
/// law that is not symmetric in its arguments still gives one answer.
pub trait PairLaw: Clone + Send + Sync + 'static {
    /// Whether [`forces`](PairLaw::forces) reads the velocities (they are
    /// gathered only then).
    const USES_VELOCITY: bool;
    /// Whether the law stores potential energy.
    const HAS_POTENTIAL: bool;
    /// Whether [`jacobian`](PairLaw::jacobian) is implemented.
    const HAS_JACOBIAN: bool;

    /// A short name, used in errors ("soft repulsion", the constraint's name).
    fn kind(&self) -> &'static str;

    /// The interaction range (m): pairs at `r ≥ cutoff` do not interact.
    fn cutoff(&self) -> f64;

    /// Check the parameters (finite, in range, a positive cutoff).
    fn validate(&self) -> Result<(), SimError>;

    /// The forces `[f_a, f_b]` (N) of a pair within the cutoff.
    fn forces(&self, pair: &Pair) -> [Vec3; 2];

    /// The pair's potential energy (J), zero at and beyond the cutoff.
    fn potential(&self, _pair: &Pair) -> f64 {
        0.0
    }

    /// The pair's Jacobian blocks, or `None` when not implemented.
    fn jacobian(&self, _pair: &Pair, _mode: Stiffness) -> Option<PairJacobian> {
        None
    }

    /// This law and `other` over the same grid (cutoff the larger of the
    /// two; each acts within its own cutoff).
    fn and<B: PairLaw>(self, other: B) -> Combined<Self, B> {
        Combined(self, other)
    }
}

/// A pair potential of the distance alone, written as `U(q)` and
/// `φ(q) = −2 dU/dq` with `q = r²` (see the module docs).
pub trait RadialLaw: Clone + Send + Sync + 'static {
    /// The law's name, used in errors.
    const NAME: &'static str;

    /// The interaction range `r_c` (m).
    fn cutoff(&self) -> f64;

    /// Check the parameters.
    fn validate(&self) -> Result<(), SimError>;

    /// `φ(q)`: the force on `a` is `φ d` (N/m).
    fn phi(&self, q: f64) -> f64;

    /// `(φ(q), dφ/dq)`.
    fn phi_derivative(&self, q: f64) -> (f64, f64);

    /// `U(q)` (J), with `U(r_c²) = 0`.
    fn energy(&self, q: f64) -> f64;
}

impl<L: RadialLaw> PairLaw for L {
    const USES_VELOCITY: bool = false;
    const HAS_POTENTIAL: bool = true;
    const HAS_JACOBIAN: bool = true;

    fn kind(&self) -> &'static str {
        L::NAME
    }

    fn cutoff(&self) -> f64 {
        RadialLaw::cutoff(self)
    }

    fn validate(&self) -> Result<(), SimError> {
        RadialLaw::validate(self)
    }

    #[inline(always)]
    fn forces(&self, pair: &Pair) -> [Vec3; 2] {
        let fa = pair.d * self.phi(pair.r2);
        [fa, -fa]
    }

    fn potential(&self, pair: &Pair) -> f64 {
        self.energy(pair.r2)
    }

    fn jacobian(&self, pair: &Pair, mode: Stiffness) -> Option<PairJacobian> {
        let (phi, dphi) = self.phi_derivative(pair.r2);
        let d = pair.d;
        let k = match mode {
            Stiffness::Exact => Matrix3::identity() * phi + d * d.transpose() * (2.0 * dphi),
            Stiffness::Definite => {
                let along = phi + 2.0 * dphi * pair.r2;
                if pair.r2 > 0.0 {
                    let uu = d * d.transpose() / pair.r2;
                    (Matrix3::identity() - uu) * phi.min(0.0) + uu * along.min(0.0)
                } else {
                    Matrix3::identity() * phi.min(0.0)
                }
            }
        };
        Some(PairJacobian::symmetric(k, Matrix3::zeros()))
    }
}

/// Two laws applied over one grid: see [`PairLaw::and`]. Each law acts only
/// on pairs within its own cutoff.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Combined<A, B>(pub A, pub B);

impl<A: PairLaw, B: PairLaw> Combined<A, B> {
    #[inline(always)]
    fn within<L: PairLaw>(law: &L, pair: &Pair) -> bool {
        let c = law.cutoff();
        pair.r2 < c * c
    }
}

impl<A: PairLaw, B: PairLaw> PairLaw for Combined<A, B> {
    const USES_VELOCITY: bool = A::USES_VELOCITY || B::USES_VELOCITY;
    const HAS_POTENTIAL: bool = A::HAS_POTENTIAL || B::HAS_POTENTIAL;
    const HAS_JACOBIAN: bool = A::HAS_JACOBIAN && B::HAS_JACOBIAN;

    fn kind(&self) -> &'static str {
        self.0.kind()
    }

    fn cutoff(&self) -> f64 {
        self.0.cutoff().max(self.1.cutoff())
    }

    fn validate(&self) -> Result<(), SimError> {
        self.0.validate()?;
        self.1.validate()
    }

    #[inline(always)]
    fn forces(&self, pair: &Pair) -> [Vec3; 2] {
        let mut f = [Vec3::zeros(); 2];
        if Self::within(&self.0, pair) {
            f = self.0.forces(pair);
        }
        if Self::within(&self.1, pair) {
            let g = self.1.forces(pair);
            f[0] += g[0];
            f[1] += g[1];
        }
        f
    }

    fn potential(&self, pair: &Pair) -> f64 {
        let a = if Self::within(&self.0, pair) {
            self.0.potential(pair)
        } else {
            0.0
        };
        let b = if Self::within(&self.1, pair) {
            self.1.potential(pair)
        } else {
            0.0
        };
        a + b
    }

    fn jacobian(&self, pair: &Pair, mode: Stiffness) -> Option<PairJacobian> {
        let mut out = PairJacobian::zeros();
        for part in [
            Self::within(&self.0, pair).then(|| self.0.jacobian(pair, mode)),
            Self::within(&self.1, pair).then(|| self.1.jacobian(pair, mode)),
        ]
        .into_iter()
        .flatten()
        {
            let j = part?;
            for a in 0..2 {
                for b in 0..2 {
                    out.dfdx[a][b] += j.dfdx[a][b];
                    out.dfdv[a][b] += j.dfdv[a][b];
                }
            }
        }
        Some(out)
    }
}
