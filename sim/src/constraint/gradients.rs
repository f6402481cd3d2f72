//! Derivatives of `C` without `Ċ`: the value, the Jacobian blocks and the
//! second derivatives of a behaviour function at positions `x` and time `t`,
//! for solvers, projections and benchmarks that need no velocities.
//!
//! ```text
//! value_gradient           C_k,  J_ki = ∂C_k/∂x_i
//! value_gradient_hessian   C_k,  J_ki,  H_kij = ∂²C_k/∂x_i∂x_j   (3×3 blocks, H_kji = H_kijᵀ)
//! ```
//!
//! `#[constraint]` implements [`Gradients`] for every constraint it
//! generates, as straight-line code of its own (not through
//! [`eval`](super::Constraint::eval)), so generic code can ask for them.

use super::Constraint;
use crate::Vec3;
use nalgebra::Matrix3;

/// `C` and `J`: `(c, jac)` with `c[k] = C_k`, `jac[k][i] = ∂C_k/∂x_i`.
pub type ValueGradient<const N: usize, const D: usize> = ([f64; D], [[Vec3; N]; D]);

/// `C`, `J` and `H`: `(c, jac, hess)` with
/// `hess[k][i][j][(a, b)] = ∂²C_k/∂x_{i,a}∂x_{j,b}`.
pub type ValueGradientHessian<const N: usize, const D: usize> =
    ([f64; D], [[Vec3; N]; D], [[[Matrix3<f64>; N]; N]; D]);

/// The value, gradient and Hessian of a behaviour function at fixed time,
/// reachable through a generic bound.
///
/// ```
/// use phasespace_sim::constraint::{Distance, Gradients};
/// use phasespace_sim::Vec3;
///
/// fn gradient_norm<C: Gradients<2, 1>>(c: &C, x: &[Vec3; 2]) -> f64 {
///     c.value_gradient(x, 0.0).1[0][0].norm()
/// }
/// let d = Distance::new([0, 1], 1.0);
/// let x = [Vec3::zeros(), Vec3::new(2.0, 0.0, 0.0)];
/// assert!((gradient_norm(&d, &x) - 1.0).abs() < 1e-15);
/// ```
pub trait Gradients<const N: usize, const D: usize>: Constraint<N, D> {
    /// `C` and its Jacobian blocks `J[k][i] = ∂C_k/∂x_i`.
    fn value_gradient(&self, x: &[Vec3; N], t: f64) -> ValueGradient<N, D>;

    /// `C`, `J` and the second derivatives
    /// `H[k][i][j][(a, b)] = ∂²C_k/∂x_{i,a}∂x_{j,b}`.
    fn value_gradient_hessian(&self, x: &[Vec3; N], t: f64) -> ValueGradientHessian<N, D>;

    /// [`value_gradient`](Gradients::value_gradient) written into `out` (a
    /// caller's buffer, for example a slot of an output array).
    fn value_gradient_into(&self, x: &[Vec3; N], t: f64, out: &mut ValueGradient<N, D>) {
        *out = self.value_gradient(x, t);
    }

    /// [`value_gradient_hessian`](Gradients::value_gradient_hessian) written
    /// into `out`.
    fn value_gradient_hessian_into(
        &self,
        x: &[Vec3; N],
        t: f64,
        out: &mut ValueGradientHessian<N, D>,
    ) {
        *out = self.value_gradient_hessian(x, t);
    }
}
