//! The damped energy force of a behaviour function (reference §6, eq. 2).
//!
//! ```text
//! E  = ks/2 C·C
//! fᵢ = Σ_k (−ks C_k − kd Ċ_k) ∂C_k/∂xᵢ          (Jᵀ times the scalar factors)
//! ```
//!
//! Jacobians (Baraff & Witkin 1998), with `s_k = −ks C_k − kd Ċ_k`:
//!
//! ```text
//! ∂fᵢ/∂xⱼ = Σ_k [ −J_ki (ks J_kj + kd ∂Ċ_k/∂xⱼ)ᵀ + s_k H_kij ]
//! ∂fᵢ/∂vⱼ = −kd Σ_k J_ki J_kjᵀ
//! ```
//!
//! [`Stiffness::Definite`] drops the non-symmetric damping term
//! `kd J ∂Ċ/∂x` and replaces the symmetric rest, the force's whole
//! `3N × 3N` stiffness block `K = Σ_k (−ks J_kᵀ J_k + s_k H_k)`, by its
//! projection onto the negative semi-definite matrices: with the
//! eigen-decomposition `K = Q Λ Qᵀ` (nalgebra `SymmetricEigen`),
//! `K̃ = Q min(Λ, 0) Qᵀ`, the nearest negative semi-definite matrix in the
//! Frobenius norm (Higham 1988; the per-element projection of Teran et al.
//! 2005). A block that is already semi-definite is kept exactly; the
//! `−ks JᵀJ` part is never lost, as a per-term test on `s_k H_k` would do.
//! (Issue 6: this replaced a heuristic that kept `s_k H_k` when its
//! diagonal entries were non-positive, which does not prove definiteness.)
//!
//! A group is evaluated by the batched kernel of [`batch`]: runs of forces
//! whose particles advance together are vectorised across forces. A group
//! of two-particle constraints whose second slot mirrors the first
//! ([`Constraint::MIRRORS`], as for `|a − b| − r`) runs instead on the
//! hand-written spring's kernel with the constraint's lane program as its
//! law ([`pairs`]), on CPUs with AVX2 and without AVX-512.

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
mod batch;
mod pairs;

use super::{Force, ForceContext, JacobianSink, PotentialKind, Stiffness};
use crate::constraint::{Constraint, ConstraintEval, ConstraintSecond};
use crate::parallel::{self, SlabSchedule};
use crate::{error, SimError, Vec3};
use nalgebra::Matrix3;

/// A behaviour function `C` made into a damped energy-based force.
#[derive(Clone, Debug, PartialEq)]
pub struct EnergyForce<C, const N: usize, const D: usize> {
    constraint: C,
    particles: [usize; N],
    /// Generalised stiffness `ks`.
    pub ks: f64,
    /// Generalised damping `kd`.
    pub kd: f64,
}

impl<C: Constraint<N, D>, const N: usize, const D: usize> EnergyForce<C, N, D> {
    /// The energy force of `constraint` with stiffness `ks` and damping `kd`.
    pub fn new(constraint: C, ks: f64, kd: f64) -> Self {
        let particles = constraint.particles();
        Self {
            constraint,
            particles,
            ks,
            kd,
        }
    }

    /// The behaviour function.
    pub fn constraint(&self) -> &C {
        &self.constraint
    }

    #[inline(always)]
    fn gather(&self, ctx: &ForceContext) -> ([Vec3; N], [Vec3; N]) {
        (
            self.particles.map(|i| ctx.x[i]),
            self.particles.map(|i| ctx.v[i]),
        )
    }
}

/// The layout and thread schedule of an energy-force group (see
/// [`batch`] and [`crate::parallel`]): runs of forces cut into pieces, and
/// the pieces put on slabs by the particles they touch, so that the group
/// adds its forces on any number of threads with the same bits.
#[derive(Debug)]
pub struct EnergyCache<C, const N: usize, const D: usize> {
    /// The pieces, derived by [`Force::prepare`] (or on first use).
    layout: batch::Layout<C, N, D>,
    /// Built for the particle count it holds; rebuilt when it changes.
    schedule: Option<SlabSchedule>,
    /// For a group of mirrored pairs on an AVX2 CPU, the spring kernel's
    /// layout, which then evaluates the group ([`pairs`]).
    pairs: Option<crate::force::spring::SpringCache>,
}

impl<C, const N: usize, const D: usize> Default for EnergyCache<C, N, D> {
    fn default() -> Self {
        Self {
            layout: batch::Layout::default(),
            schedule: None,
            pairs: None,
        }
    }
}

/// Narrowest slab of the thread schedule (particles).
const MIN_SLAB: usize = 64;

/// Groups smaller than this run on the calling thread (same result).
const PARALLEL_MIN_FORCES: usize = 1024;

impl<C: Constraint<N, D>, const N: usize, const D: usize> EnergyForce<C, N, D> {
    /// Add this force into a window of the accumulators that starts at
    /// particle `base`.
    #[inline]
    fn add_into(&self, ctx: &ForceContext, f: &mut [Vec3], base: usize) {
        let (x, v) = self.gather(ctx);
        let t = self.terms_out_of_line(&x, &v, ctx.t);
        for (t, &p) in t.iter().zip(&self.particles) {
            f[p - base] += t;
        }
    }

    /// The terms `Σ_k (−ks C_k − kd Ċ_k) J_ki` this force adds to each of
    /// its particles `i`, at positions `x` and velocities `v`: the
    /// constraint's force program ([`Constraint::force_lanes`] on one
    /// `f64` lane) where it has one, else from [`Constraint::eval`].
    #[inline(always)]
    fn terms(&self, x: &[Vec3; N], v: &[Vec3; N], t: f64) -> [Vec3; N] {
        let arr = |s: &[Vec3; N]| s.map(|p| [p.x, p.y, p.z]);
        let param = |p: usize| self.constraint.parameter(p);
        match C::force_lanes(param, self.ks, self.kd, &arr(x), &arr(v), t) {
            Some(terms) => terms.map(|[a, b, c]| Vec3::new(a, b, c)),
            None => self.terms_by_eval(x, v, t),
        }
    }

    /// [`terms`](Self::terms), not inlined: the one scalar copy of the
    /// force program that the force-by-force paths of a group call.
    #[inline(never)]
    fn terms_out_of_line(&self, x: &[Vec3; N], v: &[Vec3; N], t: f64) -> [Vec3; N] {
        self.terms(x, v, t)
    }

    /// [`terms`](Self::terms) from [`Constraint::eval`], for a constraint
    /// without a force program (out of line: the generated constraints
    /// never take it).
    #[inline(never)]
    fn terms_by_eval(&self, x: &[Vec3; N], v: &[Vec3; N], t: f64) -> [Vec3; N] {
        let e = self.constraint.eval(x, v, t);
        let mut out = [Vec3::zeros(); N];
        for k in 0..D {
            let s = -self.ks * e.c[k] - self.kd * e.cdot[k];
            for (o, j) in out.iter_mut().zip(&e.jac[k]) {
                *o += j * s;
            }
        }
        out
    }
}

impl<C: Constraint<N, D>, const N: usize, const D: usize> Force for EnergyForce<C, N, D> {
    type Cache = EnergyCache<C, N, D>;

    fn kind(&self) -> &'static str {
        C::NAME
    }

    fn particles(&self) -> &[usize] {
        &self.particles
    }

    /// The first of `C`, `J`, `Ċ` (the force's factors) that is not
    /// finite, else of the second derivatives `H` and `∂Ċ/∂x`.
    fn singularity(&self, ctx: &ForceContext) -> (Option<Vec<usize>>, crate::Singularity) {
        let (x, v) = self.gather(ctx);
        let e = self.constraint.eval(&x, &v, ctx.t);
        let finite = |s: &[f64]| s.iter().all(|e| e.is_finite());
        let jac_finite = e
            .jac
            .iter()
            .all(|row| row.iter().all(|g| finite(g.as_slice())));
        let quantity = if !finite(&e.c) {
            Some("C")
        } else if !jac_finite {
            Some("J")
        } else if !finite(&e.cdot) {
            Some("Ċ")
        } else {
            let (_, second) = self.constraint.eval_second(&x, &v, ctx.t);
            let hess_finite = second
                .hess
                .iter()
                .flatten()
                .flatten()
                .all(|m| finite(m.as_slice()));
            if !hess_finite {
                Some("H")
            } else if !second.is_finite() {
                Some("∂Ċ/∂x")
            } else {
                None
            }
        };
        let detail = quantity.map_or(crate::Singularity::Unknown, crate::Singularity::Quantity);
        (None, detail)
    }

    fn validate(&self) -> Result<(), SimError> {
        error::check_non_negative(C::NAME, "ks", self.ks)?;
        error::check_non_negative(C::NAME, "kd", self.kd)?;
        for (name, value) in C::PARAMETERS.iter().zip(self.constraint.parameters()) {
            error::check_finite(C::NAME, name, value)?;
        }
        Ok(())
    }

    fn apply(&self, ctx: &ForceContext, f: &mut [Vec3]) {
        self.add_into(ctx, f, 0);
    }

    fn prepare(forces: &[Self], cache: &mut EnergyCache<C, N, D>) {
        cache.layout = batch::Layout::new(forces);
        cache.schedule = None;
        cache.pairs = if const { pairs::MirroredPair::<C, N, D>::IS } {
            pairs::cache(forces)
        } else {
            None
        };
    }

    /// The group by the batched kernel of `batch`, its pieces on a
    /// [`SlabSchedule`]: in parallel when [`parallel::current`] allows,
    /// with the same bits on any number of threads. Each force is
    /// [`apply`](Force::apply)'s arithmetic; only the order in which a
    /// particle receives its terms is the layout's and the schedule's.
    fn apply_all(
        forces: &[Self],
        cache: &mut EnergyCache<C, N, D>,
        ctx: &ForceContext,
        f: &mut [Vec3],
    ) {
        if cache.layout.forces != forces.len() {
            // Not prepared for this group (a direct call): derive it now.
            Self::prepare(forces, cache);
        }
        // A constant condition: only mirrored pairs instantiate the spring
        // kernel with their law.
        if const { pairs::MirroredPair::<C, N, D>::IS } {
            if let Some(springs) = cache.pairs.as_mut() {
                let law = pairs::Pairs { forces, t: ctx.t };
                return law.apply(springs, ctx, f);
            }
        }
        if !cache.layout.usable {
            // Too large for the compact layout: the plain loop.
            forces.iter().for_each(|force| force.add_into(ctx, f, 0));
            return;
        }
        let n = ctx.x.len();
        if cache.schedule.as_ref().map(SlabSchedule::len) != Some(n) {
            let spans = cache.layout.spans(forces);
            cache.schedule = Some(SlabSchedule::new(n, &spans, MIN_SLAB));
        }
        let schedule = cache.schedule.as_ref().expect("built above");
        let layout = &cache.layout;
        let par = parallel::current().at_least(forces.len(), PARALLEL_MIN_FORCES);
        let body = |items: &[u32], base: usize, [f]: [&mut [Vec3]; 1]| {
            batch::tile(forces, layout, items, ctx, base, f);
        };
        // Through `dyn`: the schedule (and the thread pool's jobs under it)
        // is instantiated once, not once per constraint.
        let body: &Tile<'_> = &body;
        schedule.run(par, [f], &body);
    }

    fn potential_kind(&self) -> PotentialKind {
        PotentialKind::Elastic
    }

    fn potential_energy(&self, ctx: &ForceContext) -> f64 {
        let (x, _) = self.gather(ctx);
        let c = self.constraint.value(&x, ctx.t);
        0.5 * self.ks * c.iter().map(|c| c * c).sum::<f64>()
    }

    fn add_jacobians(&self, ctx: &ForceContext, mode: Stiffness, sink: &mut dyn JacobianSink) {
        let (x, v) = self.gather(ctx);
        let (e, h) = self.constraint.eval_second(&x, &v, ctx.t);
        jacobian_blocks(&self.particles, self.ks, self.kd, &e, &h, mode, sink);
    }

    fn has_jacobians(&self) -> bool {
        true
    }
}

/// The body of an energy-force group's slab schedule, as a trait object.
type Tile<'a> = dyn Fn(&[u32], usize, [&mut [Vec3]; 1]) + Sync + 'a;

/// The blocks `∂fᵢ/∂xⱼ`, `∂fᵢ/∂vⱼ` of one energy force (module docs) from
/// its `C`, `J`, `Ċ` (`e`) and second derivatives (`h`), into `sink`.
/// Generic in `N` and `D` only, and out of line: one copy for all
/// constraints of a shape.
#[inline(never)]
fn jacobian_blocks<const N: usize, const D: usize>(
    particles: &[usize; N],
    ks: f64,
    kd: f64,
    e: &ConstraintEval<N, D>,
    h: &ConstraintSecond<N, D>,
    mode: Stiffness,
    sink: &mut dyn JacobianSink,
) {
    let mut s = [0.0; D];
    for (k, sk) in s.iter_mut().enumerate() {
        *sk = -ks * e.c[k] - kd * e.cdot[k];
    }
    // Block (i, j) of ∂f/∂x and ∂f/∂v.
    #[allow(clippy::needless_range_loop)] // k indexes four parallel arrays
    let block = |i: usize, j: usize| {
        let mut kx = Matrix3::zeros();
        let mut kv = Matrix3::zeros();
        for k in 0..D {
            let ji = e.jac[k][i];
            kx -= ji * e.jac[k][j].transpose() * ks;
            kv -= ji * e.jac[k][j].transpose() * kd;
            if mode == Stiffness::Exact {
                kx -= ji * h.dcdot_dx[k][j].transpose() * kd;
            }
            kx += h.hess[k][i][j] * s[k];
        }
        (kx, kv)
    };
    match mode {
        Stiffness::Exact => {
            for i in 0..N {
                for j in 0..N {
                    let (kx, kv) = block(i, j);
                    sink.add_block(particles[i], particles[j], &kx, &kv);
                }
            }
        }
        Stiffness::Definite => {
            // Project the symmetric 3N × 3N stiffness onto its negative
            // semi-definite part: K̃ = Q min(Λ, 0) Qᵀ.
            let mut k = nalgebra::DMatrix::<f64>::zeros(3 * N, 3 * N);
            let mut kvs = Vec::with_capacity(N * N);
            for i in 0..N {
                for j in 0..N {
                    let (kx, kv) = block(i, j);
                    k.fixed_view_mut::<3, 3>(3 * i, 3 * j).copy_from(&kx);
                    kvs.push(kv);
                }
            }
            let k = (&k + k.transpose()) * 0.5;
            let projected = if k.iter().all(|e| e.is_finite()) {
                let mut eig = nalgebra::SymmetricEigen::new(k);
                eig.eigenvalues.apply(|l| *l = l.min(0.0));
                eig.recompose()
            } else {
                k // non-finite: passed on, the solve refuses it
            };
            for i in 0..N {
                for j in 0..N {
                    let kx: Matrix3<f64> = projected.fixed_view::<3, 3>(3 * i, 3 * j).into_owned();
                    sink.add_block(particles[i], particles[j], &kx, &kvs[i * N + j]);
                }
            }
        }
    }
}
