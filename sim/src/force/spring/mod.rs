//! The hand-written damped spring of the reference, eq. 1.
//!
//! ```text
//! l = x_a − x_b,  l̇ = v_a − v_b,  L = |l|,  u = l / L
//! f_a = −[ ks (L − r) + kd (l̇·l)/L ] u,     f_b = −f_a
//! E   = ks/2 (L − r)²
//! ```
//!
//! Jacobians (Baraff & Witkin 1998, §5), with `s = l̇·u` and `P = I − u uᵀ`:
//!
//! ```text
//! ∂f_a/∂x_a = −ks u uᵀ − (ks (L − r) + kd s)/L · P − kd/L · u (P l̇)ᵀ
//! ∂f_a/∂v_a = −kd u uᵀ
//! ∂f_a/∂x_b = −∂f_a/∂x_a,  ∂f_b/∂x_a = −∂f_a/∂x_a,  ∂f_b/∂x_b = ∂f_a/∂x_a  (same for v)
//! ```
//!
//! [`Stiffness::Definite`] keeps only the symmetric part
//! `−ks u uᵀ − ks max(0, 1 − r/L) P`, negative semi-definite: the geometric
//! term of a compressed spring (which would make the implicit system
//! indefinite) and the non-symmetric damping terms are dropped.
//!
//! At `L = 0` the direction is undefined; the force is then non-finite and
//! the evaluation is refused by the system with
//! [`SimError::SingularForce`](crate::SimError::SingularForce).

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
mod batch;

/// The spring kernel's test grid, for the laws that share the kernel.
#[cfg(test)]
pub(crate) use batch::tests::grid as test_grid;
pub use batch::SpringCache;
pub(crate) use batch::{Isa, Law, Out, Run, State};

use super::{Force, ForceContext, JacobianSink, PotentialKind, Stiffness};
use crate::{error, SimError, Vec3};
use nalgebra::Matrix3;

/// A damped spring between particles `a` and `b` (reference eq. 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DampedSpring {
    /// The two particles `[a, b]`.
    pub particles: [usize; 2],
    /// Rest length `r` (m), `r ≥ 0`.
    pub rest: f64,
    /// Spring constant `ks` (N/m), `ks ≥ 0`.
    pub ks: f64,
    /// Damping constant `kd` (N·s/m), `kd ≥ 0`.
    pub kd: f64,
}

impl DampedSpring {
    /// A spring between `a` and `b` with rest length `rest`, stiffness `ks`
    /// and damping `kd`.
    pub fn new(a: usize, b: usize, rest: f64, ks: f64, kd: f64) -> Self {
        Self {
            particles: [a, b],
            rest,
            ks,
            kd,
        }
    }

    /// The force on `a` (the force on `b` is its negative).
    #[inline(always)]
    pub fn force_on_a(&self, xa: &Vec3, xb: &Vec3, va: &Vec3, vb: &Vec3) -> Vec3 {
        let l = xa - xb;
        let ldot = va - vb;
        let len = l.norm();
        let inv = 1.0 / len;
        let mag = self.ks * (len - self.rest) + self.kd * ldot.dot(&l) * inv;
        l * (-mag * inv)
    }
}

impl Force for DampedSpring {
    type Cache = SpringCache;

    fn kind(&self) -> &'static str {
        "spring"
    }

    fn particles(&self) -> &[usize] {
        &self.particles
    }

    /// Eq. 1 divides by `|l|`: name the distance.
    fn singularity(&self, ctx: &ForceContext) -> (Option<Vec<usize>>, crate::Singularity) {
        let [a, b] = self.particles;
        let distance = (ctx.x[a] - ctx.x[b]).norm();
        (None, crate::Singularity::Pair { distance })
    }

    fn validate(&self) -> Result<(), SimError> {
        error::check_non_negative("spring", "rest length", self.rest)?;
        error::check_non_negative("spring", "ks", self.ks)?;
        error::check_non_negative("spring", "kd", self.kd)
    }

    #[inline]
    fn apply(&self, ctx: &ForceContext, f: &mut [Vec3]) {
        let [a, b] = self.particles;
        let fa = self.force_on_a(&ctx.x[a], &ctx.x[b], &ctx.v[a], &ctx.v[b]);
        f[a] += fa;
        f[b] -= fa;
    }

    fn prepare(forces: &[Self], cache: &mut SpringCache) {
        cache.prepare(forces);
    }

    fn apply_all(forces: &[Self], cache: &mut SpringCache, ctx: &ForceContext, f: &mut [Vec3]) {
        cache.apply(forces, ctx, f);
    }

    fn potential_kind(&self) -> PotentialKind {
        PotentialKind::Elastic
    }

    fn potential_energy(&self, ctx: &ForceContext) -> f64 {
        let [a, b] = self.particles;
        let stretch = (ctx.x[a] - ctx.x[b]).norm() - self.rest;
        0.5 * self.ks * stretch * stretch
    }

    fn add_jacobians(&self, ctx: &ForceContext, mode: Stiffness, sink: &mut dyn JacobianSink) {
        let [a, b] = self.particles;
        let l = ctx.x[a] - ctx.x[b];
        let ldot = ctx.v[a] - ctx.v[b];
        let len = l.norm();
        let u = l / len;
        let uut = u * u.transpose();
        let p = Matrix3::identity() - uut;
        let kx = match mode {
            Stiffness::Exact => {
                let s = ldot.dot(&u);
                -uut * self.ks
                    - p * ((self.ks * (len - self.rest) + self.kd * s) / len)
                    - u * (p * ldot).transpose() * (self.kd / len)
            }
            Stiffness::Definite => {
                -uut * self.ks - p * (self.ks * (1.0 - self.rest / len).max(0.0))
            }
        };
        let kv = -uut * self.kd;
        sink.add_block(a, a, &kx, &kv);
        sink.add_block(b, b, &kx, &kv);
        sink.add_block(a, b, &-kx, &-kv);
        sink.add_block(b, a, &-kx, &-kv);
    }

    fn has_jacobians(&self) -> bool {
        true
    }
}
