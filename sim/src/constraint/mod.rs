//! Behaviour functions (reference §6, "Energy Functions").
//!
//! A behaviour function `C(x₁, …, x_N, t)` is zero when its particles are
//! "happy". It may be a scalar (`D = 1`) or a vector with `D` components
//! (coincidence, `C = a − b`, has `D = 3`). The compiler (`#[constraint]`)
//! reads such a function and emits, as straight-line `f64` code:
//!
//! ```text
//! C_k                      k = 0..D          the value
//! J_ki  = ∂C_k/∂x_i        i = 0..N          a 3-vector per particle (a Jacobian block row)
//! Ċ_k   = Σ_i J_ki · v_i + ∂C_k/∂t           the time derivative along the motion
//! H_kij = ∂²C_k/∂x_i∂x_j                     3×3 blocks, H_kji = H_kijᵀ
//! ∂Ċ_k/∂x_j = Σ_i H_kijᵀ v_i + ∂²C_k/∂t∂x_j
//! ```
//!
//! The particle count `N` and the dimension `D` are const generic parameters
//! of the trait, so every per-constraint buffer is a fixed-size array on the
//! stack (no allocation per evaluation on stable Rust).
//!
//! [`EnergyForce`](crate::force::EnergyForce) turns any constraint into the
//! damped energy force of eq. 2, `fᵢ = (−ks C − kd Ċ) ∂C/∂xᵢ`.
//!
//! # Lane-parallel evaluation
//!
//! The compiler also emits `eval` generic over a number type holding
//! several states ([`Lanes`], [`Constraint::eval_lanes`]), which the
//! batched energy-force kernel runs on eight forces per AVX-512 register.
//! It is the same program, except that `1/√s` comes from the hardware
//! estimate and two Newton steps (about one unit in the last place; exact
//! at singular points; see [`Lanes`]).

mod gradients;
mod kind;
mod lanes;
#[doc(hidden)]
pub mod math;
mod standard;

pub use gradients::{Gradients, ValueGradient, ValueGradientHessian};
pub use kind::{ConstraintKind, ConstraintType};
/// The `#[constraint]` attribute by a path that generated code can name
/// (a helper's macro hands its body back through it).
#[doc(hidden)]
pub use phasespace_macros::constraint as __constraint;
/// `#[constraint::helper]`: a function that behaviour functions inline at their calls.
pub use phasespace_macros::helper;

#[cfg(target_arch = "x86_64")]
pub(crate) use lanes::F64x8;
pub use lanes::{Cmp, LaneEval, Lanes};

/// The fused multiply-adds of the generated scalar code: a sum of a product
/// of its own (`a · b + c`, `a · b − c`, `c − a · b`) is one instruction,
/// rounded once, where the code is compiled for a target with FMA (for
/// example with `RUSTFLAGS="-C target-cpu=native"` on a current x86-64),
/// and a product and a sum, rounded twice, elsewhere (a library call for a
/// fused one would be far slower). The result may therefore differ by
/// rounding between such builds, never within one.
#[doc(hidden)]
pub mod fma {
    /// `a · b + c`.
    #[inline(always)]
    pub fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        if cfg!(target_feature = "fma") {
            a.mul_add(b, c)
        } else {
            a * b + c
        }
    }

    /// `a · b − c`.
    #[inline(always)]
    pub fn mul_sub(a: f64, b: f64, c: f64) -> f64 {
        if cfg!(target_feature = "fma") {
            a.mul_add(b, -c)
        } else {
            a * b - c
        }
    }

    /// `c − a · b`.
    #[inline(always)]
    pub fn neg_mul_add(a: f64, b: f64, c: f64) -> f64 {
        if cfg!(target_feature = "fma") {
            (-a).mul_add(b, c)
        } else {
            c - a * b
        }
    }
}
pub use standard::*;

use crate::Vec3;
use nalgebra::Matrix3;

/// First-order evaluation of a behaviour function: `C`, `J = ∂C/∂x`, `Ċ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstraintEval<const N: usize, const D: usize> {
    /// `c[k] = C_k`.
    pub c: [f64; D],
    /// `jac[k][i] = ∂C_k/∂x_i`, the gradient of component `k` with respect to
    /// the position of the constraint's `i`-th particle.
    pub jac: [[Vec3; N]; D],
    /// `cdot[k] = Ċ_k = Σ_i jac[k][i]·v_i + ∂C_k/∂t`.
    pub cdot: [f64; D],
}

impl<const N: usize, const D: usize> Default for ConstraintEval<N, D> {
    fn default() -> Self {
        Self {
            c: [0.0; D],
            jac: [[Vec3::zeros(); N]; D],
            cdot: [0.0; D],
        }
    }
}

impl<const N: usize, const D: usize> ConstraintEval<N, D> {
    /// True when every value, Jacobian entry and `Ċ` is finite.
    pub fn is_finite(&self) -> bool {
        self.c.iter().all(|c| c.is_finite())
            && self.cdot.iter().all(|c| c.is_finite())
            && self
                .jac
                .iter()
                .all(|row| row.iter().all(|g| g.iter().all(|e| e.is_finite())))
    }
}

/// Second-order evaluation: the blocks `H_kij = ∂²C_k/∂x_i∂x_j` and `∂Ċ_k/∂x_j`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstraintSecond<const N: usize, const D: usize> {
    /// `hess[k][i][j][(a, b)] = ∂²C_k / ∂x_{i,a} ∂x_{j,b}`.
    pub hess: [[[Matrix3<f64>; N]; N]; D],
    /// `dcdot_dx[k][j][b] = ∂Ċ_k / ∂x_{j,b}`.
    pub dcdot_dx: [[Vec3; N]; D],
}

impl<const N: usize, const D: usize> Default for ConstraintSecond<N, D> {
    fn default() -> Self {
        Self {
            hess: [[[Matrix3::zeros(); N]; N]; D],
            dcdot_dx: [[Vec3::zeros(); N]; D],
        }
    }
}

impl<const N: usize, const D: usize> ConstraintSecond<N, D> {
    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.hess
            .iter()
            .flatten()
            .flatten()
            .all(|m| m.iter().all(|e| e.is_finite()))
            && self
                .dcdot_dx
                .iter()
                .flatten()
                .all(|g| g.iter().all(|e| e.is_finite()))
    }
}

/// A behaviour function over `N` particles with `D` components.
///
/// Implemented by the code `#[constraint]` generates; a hand implementation
/// is possible but must keep the fused evaluations consistent with
/// [`value`](Constraint::value).
pub trait Constraint<const N: usize, const D: usize>: Clone + Send + Sync + 'static {
    /// The behaviour function's name (the Rust function's name), for errors.
    const NAME: &'static str;
    /// Names of the scalar parameters, in declaration order.
    const PARAMETERS: &'static [&'static str];
    /// Whether `C` depends on time explicitly (then `Ċ` includes `∂C/∂t`).
    const TIME_DEPENDENT: bool;
    /// The rest parameter, an index into [`PARAMETERS`](Constraint::PARAMETERS):
    /// the function's `#[rest]` parameter `p`, on which `C` depends as
    /// `C = g(x) + s·p` with the constant slope `s =`
    /// [`REST_SLOPE`](Constraint::REST_SLOPE) (`−1` for the usual `g(x) − p`),
    /// so that `p = −g(x₀)/s` satisfies `C = 0` at `x₀`. `None` (the
    /// default) when there is none.
    const REST: Option<usize> = None;
    /// `s = ∂C/∂p` for the [`REST`](Constraint::REST) parameter, a nonzero
    /// constant (checked by `#[constraint]`).
    const REST_SLOPE: f64 = -1.0;
    /// `MIRRORS[i] = Some(j)` (with `j < i`) when slot `i`'s Jacobian is
    /// the negation of slot `j`'s, `∂C/∂xᵢ = −∂C/∂xⱼ`, in every component
    /// and exactly (the generated code computes it as `−J_j`): a
    /// translation-invariant constraint of two particles, such as
    /// `|a − b| − r`. The force on slot `i` is then exactly the negated
    /// force on slot `j` (`Σ_k s_k (−J_jk) = −Σ_k s_k J_jk` in floating
    /// point too), and the batched kernels compute it once. `#[constraint]`
    /// finds the mirrors in its derivative graph; the default claims none.
    const MIRRORS: [Option<usize>; N] = [None; N];

    /// The particle indices, in the order of the function's `Vec3` arguments.
    fn particles(&self) -> [usize; N];

    /// The parameter values, in the order of [`PARAMETERS`](Constraint::PARAMETERS).
    fn parameters(&self) -> Vec<f64>;

    /// Build the constraint from its particles and parameter values (in the
    /// order of [`PARAMETERS`](Constraint::PARAMETERS)); `None` when the
    /// number of parameters is wrong. Used by scene files.
    fn from_parts(particles: [usize; N], parameters: &[f64]) -> Option<Self>;

    /// `C(x, t)` alone.
    fn value(&self, x: &[Vec3; N], t: f64) -> [f64; D];

    /// The fused `C`, `J`, `Ċ` evaluation: every shared subexpression once.
    fn eval(&self, x: &[Vec3; N], v: &[Vec3; N], t: f64) -> ConstraintEval<N, D>;

    /// The fused evaluation of [`eval`](Constraint::eval) together with the
    /// second derivatives, sharing work between the two orders.
    fn eval_second(
        &self,
        x: &[Vec3; N],
        v: &[Vec3; N],
        t: f64,
    ) -> (ConstraintEval<N, D>, ConstraintSecond<N, D>);

    /// Parameter `k` in the order of [`PARAMETERS`](Constraint::PARAMETERS)
    /// (NaN past the end). Generated as a plain field read; the default
    /// goes through [`parameters`](Constraint::parameters).
    #[inline]
    fn parameter(&self, k: usize) -> f64 {
        self.parameters().get(k).copied().unwrap_or(f64::NAN)
    }

    /// [`eval`](Constraint::eval) on `L::WIDTH` states at once (see
    /// [lane-parallel evaluation](crate::constraint#lane-parallel-evaluation)): positions `x[i][a]` and
    /// velocities `v[i][a]` by particle and axis, parameter `k` of every
    /// lane from `param(k)`, time `t`. `#[constraint]` generates it from
    /// the same program as `eval` (the arithmetic and accuracy are those
    /// of [`Lanes`]); the default returns `None`, and
    /// callers then use `eval` lane by lane.
    #[inline(always)]
    fn eval_lanes<L: Lanes>(
        param: impl Fn(usize) -> L,
        x: &[[L; 3]; N],
        v: &[[L; 3]; N],
        t: L,
    ) -> Option<LaneEval<L, N, D>> {
        let _ = (param, x, v, t);
        None
    }

    /// The terms of the damped energy force (reference eq. 2) on `L::WIDTH`
    /// states at once, `T_i = Σ_k (−ks C_k − kd Ċ_k) J_ki` for every slot
    /// `i`, with inputs as for [`eval_lanes`](Constraint::eval_lanes) and
    /// stiffness `ks`, damping `kd` per lane.
    ///
    /// `#[constraint]` generates it from the terms as nodes of its graph,
    /// where two rewrites apply that the separate `C`, `J`, `Ċ` hide: a
    /// factor common to the whole Jacobian (for `|a − b| − r`, `1/|l|`) is
    /// multiplied into the scale once, and the scale is expanded over its
    /// square roots and reciprocals and refactored where that is cheaper.
    /// For a distance the force becomes the hand-written spring kernel's
    /// `(−ks + (ks r |l| − kd l·l̇)/|l|²) l`: no `1/|l|`, the root and the
    /// division side by side. The values agree with eq. 2 computed from
    /// [`eval`](Constraint::eval) to rounding, the singular points stay
    /// singular (the expansion is not
    /// used where it would cancel a division: `|l| = 0` still gives a NaN;
    /// and as in the hand-written spring kernel, `1/|l|²` overflows for
    /// `|l| < 1.5·10⁻¹⁵⁴`, which the system refuses as singular too).
    /// A mirrored slot's terms are the exact negation of its mirror's.
    /// The default returns `None`.
    #[inline(always)]
    fn force_lanes<L: Lanes>(
        param: impl Fn(usize) -> L,
        ks: L,
        kd: L,
        x: &[[L; 3]; N],
        v: &[[L; 3]; N],
        t: L,
    ) -> Option<[[L; 3]; N]> {
        let _ = (param, ks, kd, x, v, t);
        None
    }
}
