//! Iterative (Krylov) solves of the filtered implicit system `A Δv = b`.
//!
//! **Preconditioned conjugate gradients** (Hestenes & Stiefel 1952) in the
//! filtered form of Baraff & Witkin (1998, §5.3): with the filter `S`, the
//! prescribed part `z` and the block-Jacobi preconditioner `P`,
//!
//! ```text
//! Δv = z,  r = S (b − A Δv),  c = S P⁻¹ r,  δ = r·c
//! repeat:  q = S A c,  α = δ / (c·q),  Δv += α c,  r −= α q
//!          stop when |r| ≤ tol · |S b|
//!          s = S P⁻¹ r,  δ' = r·s,  c = s + (δ'/δ) c,  δ = δ'
//! ```
//!
//! Every iterate keeps `(I − S) Δv = z`, and the iteration is CG on the free
//! subspace, so it needs `S A S` symmetric positive definite there: true
//! for `A = M − h ∂f/∂v − h² ∂f/∂x` when both Jacobians are symmetric and
//! negative semi-definite, which is what
//! [`Stiffness::Definite`](crate::force::Stiffness::Definite) provides. A
//! non-positive curvature `c·q ≤ 0` (an indefinite or non-symmetric `A`) is
//! reported as a breakdown instead of returning garbage.
//!
//! **BiCGSTAB** (van der Vorst 1992), filtered and right-preconditioned the
//! same way, for the exact Jacobians ([`Stiffness::Exact`](crate::force::Stiffness::Exact)),
//! whose damping terms make `A` non-symmetric and whose compressed springs
//! make it indefinite. Two products by `A` per iteration.
//!
//! **Block-Jacobi preconditioner**: `P = blockdiag(Aᵢᵢ)`, each 3×3 diagonal
//! block inverted exactly (for a partly constrained particle,
//! `(S Aᵢᵢ S + I − S)⁻¹` restricted by `S`). On a mass-spring system it
//! removes the scale of the masses, which is what makes mass ratios of 10⁶
//! between neighbours solvable: the iteration count then depends on the
//! stiffness ratio alone.

use super::{BlockSparse, Filter, Projection, SolveStats, SolverSettings};
use crate::Vec3;
use nalgebra::Matrix3;

/// Which Krylov method solves the system.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Method {
    /// Conjugate gradients: symmetric positive definite systems.
    #[default]
    ConjugateGradient,
    /// BiCGSTAB: non-symmetric or indefinite systems.
    BiCgStab,
}

/// The true residual a solve may keep when its recursive residual met the
/// tolerance: on an ill-conditioned system (condition number `κ`) the two
/// drift apart by roundoff, about `κ ε`; below this the solution is still
/// accepted.
pub const ROUNDOFF_RESIDUAL: f64 = 1e-6;

/// The Krylov solvers: keep their work vectors between solves.
#[derive(Clone, Debug, Default)]
pub struct Krylov {
    settings: SolverSettings,
    precond: Vec<Matrix3<f64>>,
    r: Vec<Vec3>,
    c: Vec<Vec3>,
    q: Vec<Vec3>,
    s: Vec<Vec3>,
    r_hat: Vec<Vec3>,
    t: Vec<Vec3>,
}

fn dot(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

fn norm(a: &[Vec3]) -> f64 {
    dot(a, a).sqrt()
}

impl Krylov {
    /// Krylov solvers with no work vectors yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Build the block-Jacobi preconditioner of `a` under `filter`.
    fn prepare(&mut self, a: &BlockSparse, filter: &Filter) {
        let n = a.block_rows();
        for buf in [
            &mut self.r,
            &mut self.c,
            &mut self.q,
            &mut self.s,
            &mut self.r_hat,
            &mut self.t,
        ] {
            buf.clear();
            buf.resize(n, Vec3::zeros());
        }
        self.precond.clear();
        self.precond.extend((0..n).map(|i| {
            let d = a.diagonal_block(i);
            match filter.get(i) {
                Projection::Fixed => Matrix3::zeros(),
                Projection::Free => invert_or_scale(d),
                Projection::Partial(s) => {
                    let m = s * d * s + (Matrix3::identity() - s);
                    s * invert_or_scale(&m) * s
                }
            }
        }));
    }

    /// `out = S P⁻¹ v`.
    fn precondition(precond: &[Matrix3<f64>], filter: &Filter, v: &[Vec3], out: &mut [Vec3]) {
        for ((o, p), vi) in out.iter_mut().zip(precond).zip(v) {
            *o = p * vi;
        }
        filter.apply(out);
    }

    /// Solve `A Δv = b` under `filter` with `settings.method`, with the
    /// prescribed part `z` (its constrained components are used; `x`
    /// receives `Δv`). `x` may hold an initial guess of the free part (its
    /// constrained part is replaced by `z`); zero it for none.
    pub fn solve(
        &mut self,
        settings: &SolverSettings,
        a: &BlockSparse,
        filter: &Filter,
        b: &[Vec3],
        z: &[Vec3],
        x: &mut [Vec3],
    ) -> SolveStats {
        self.settings = *settings;
        self.prepare(a, filter);
        for ((xi, zi), i) in x.iter_mut().zip(z).zip(0..) {
            let p = filter.get(i);
            *xi = p.apply(xi) + (zi - p.apply(zi));
        }
        // Reference scale |S b|.
        self.s.copy_from_slice(b);
        filter.apply(&mut self.s);
        let scale = norm(&self.s);
        // r = S (b − A x)
        a.mul_vec(x, &mut self.q);
        for ((r, bi), qi) in self.r.iter_mut().zip(b).zip(&self.q) {
            *r = bi - qi;
        }
        filter.apply(&mut self.r);
        let target = self.settings.tolerance * if scale > 0.0 { scale } else { 1.0 };
        let (iterations, reached) = if scale == 0.0 && norm(&self.r) == 0.0 {
            (0, true)
        } else {
            match self.settings.method {
                Method::ConjugateGradient => self.cg(a, filter, x, target),
                Method::BiCgStab => self.bicgstab(a, filter, x, target),
            }
        };
        // The true residual of the result.
        a.mul_vec(x, &mut self.q);
        for ((r, bi), qi) in self.r.iter_mut().zip(b).zip(&self.q) {
            *r = bi - qi;
        }
        filter.apply(&mut self.r);
        let res = norm(&self.r);
        let residual = if scale > 0.0 { res / scale } else { res };
        SolveStats {
            iterations,
            residual,
            direct: false,
            converged: residual.is_finite()
                && (residual <= self.settings.tolerance * 10.0
                    || (reached && residual <= ROUNDOFF_RESIDUAL))
                && x.iter().all(|v| v.iter().all(|e| e.is_finite())),
        }
    }

    /// Filtered PCG from the residual in `self.r`; returns the iterations
    /// and whether the recursive residual reached `target`.
    fn cg(
        &mut self,
        a: &BlockSparse,
        filter: &Filter,
        x: &mut [Vec3],
        target: f64,
    ) -> (usize, bool) {
        let Self {
            precond,
            r,
            c,
            q,
            s,
            settings,
            ..
        } = self;
        Self::precondition(precond, filter, r, c);
        let mut delta = dot(r, c);
        for it in 1..=settings.max_iterations {
            a.mul_vec(c, q);
            filter.apply(q);
            let curvature = dot(c, q);
            if curvature.is_nan() || curvature <= 0.0 || !delta.is_finite() {
                return (it, false); // breakdown: indefinite or non-symmetric system
            }
            let alpha = delta / curvature;
            for ((xi, ci), (ri, qi)) in x.iter_mut().zip(c.iter()).zip(r.iter_mut().zip(q.iter())) {
                *xi += ci * alpha;
                *ri -= qi * alpha;
            }
            if norm(r) <= target {
                return (it, true);
            }
            Self::precondition(precond, filter, r, s);
            let delta_new = dot(r, s);
            let beta = delta_new / delta;
            delta = delta_new;
            for (ci, si) in c.iter_mut().zip(s.iter()) {
                *ci = si + *ci * beta;
            }
        }
        (settings.max_iterations, false)
    }

    /// Filtered, right-preconditioned BiCGSTAB from the residual in
    /// `self.r`; returns the iterations and whether it reached `target`.
    fn bicgstab(
        &mut self,
        a: &BlockSparse,
        filter: &Filter,
        x: &mut [Vec3],
        target: f64,
    ) -> (usize, bool) {
        let Self {
            precond,
            r,
            c: p,
            q: v,
            s,
            r_hat,
            t,
            settings,
        } = self;
        r_hat.copy_from_slice(r);
        p.fill(Vec3::zeros());
        v.fill(Vec3::zeros());
        let (mut rho, mut alpha, mut omega) = (1.0, 1.0, 1.0);
        let mut y = vec![Vec3::zeros(); x.len()];
        for it in 1..=settings.max_iterations {
            let rho_new = dot(r_hat, r);
            if rho_new == 0.0 || !rho_new.is_finite() || omega == 0.0 {
                return (it, false);
            }
            let beta = (rho_new / rho) * (alpha / omega);
            rho = rho_new;
            for ((pi, ri), vi) in p.iter_mut().zip(r.iter()).zip(v.iter()) {
                *pi = ri + (*pi - vi * omega) * beta;
            }
            Self::precondition(precond, filter, p, &mut y);
            a.mul_vec(&y, v);
            filter.apply(v);
            let rv = dot(r_hat, v);
            if rv == 0.0 || !rv.is_finite() {
                return (it, false);
            }
            alpha = rho / rv;
            for ((xi, yi), (si, (ri, vi))) in x
                .iter_mut()
                .zip(&y)
                .zip(s.iter_mut().zip(r.iter().zip(v.iter())))
            {
                *xi += yi * alpha;
                *si = ri - vi * alpha;
            }
            if norm(s) <= target {
                return (it, true);
            }
            Self::precondition(precond, filter, s, &mut y);
            a.mul_vec(&y, t);
            filter.apply(t);
            let tt = dot(t, t);
            omega = if tt > 0.0 { dot(t, s) / tt } else { 0.0 };
            for ((xi, yi), (ri, (si, ti))) in x
                .iter_mut()
                .zip(&y)
                .zip(r.iter_mut().zip(s.iter().zip(t.iter())))
            {
                *xi += yi * omega;
                *ri = si - ti * omega;
            }
            if norm(r) <= target {
                return (it, true);
            }
        }
        (settings.max_iterations, false)
    }
}

/// The inverse of a diagonal block, or, where it is singular or not
/// finite, the inverse of its absolute diagonal (identity for zeros).
fn invert_or_scale(d: &Matrix3<f64>) -> Matrix3<f64> {
    match d.try_inverse() {
        Some(inv) if inv.iter().all(|e| e.is_finite()) => inv,
        _ => Matrix3::from_diagonal(&d.diagonal().map(|e| {
            if e != 0.0 && e.is_finite() {
                1.0 / e.abs()
            } else {
                1.0
            }
        })),
    }
}
