//! Long-range attraction between all pairs (Newtonian gravity between the
//! particles), by direct summation.
//!
//! ```text
//! d_ij = x_j − x_i,   s_ij = (|d_ij|² + ε²)^{1/2}
//! f_i  = Σ_{j≠i} G m_i m_j d_ij / s_ij³
//! U    = −Σ_{i<j} G m_i m_j / s_ij
//! ```
//!
//! `ε` is the Plummer softening length (Aarseth, *Gravitational N-Body
//! Simulations*, §2.2): it bounds the force at close encounters (`ε = 0` is
//! exact gravity, singular at coincidence, where the evaluation is refused
//! as non-finite).
//!
//! # Cost: O(n²)
//!
//! There is no cutoff, so no grid helps: every evaluation visits all
//! `n (n − 1)` ordered pairs, about `n² × 1 ns` on one core — a millisecond
//! at 1 000 particles, a second at 30 000. Each particle sums its own
//! force over all others in index order, so particles are independent:
//! they are split over threads with bit-identical results, at twice the
//! arithmetic of visiting each pair once (which would need a shared
//! reduction). For large `n` a tree code or fast multipole method
//! (`O(n log n)`, `O(n)`) is the known answer; it is not implemented here.
//!
//! The Jacobian (for implicit integrators) is dense, `n²` blocks:
//!
//! ```text
//! A_ij = ∂f_i/∂x_j = G m_i m_j (I/s³ − 3 d dᵀ/s⁵)   (j ≠ i),   ∂f_i/∂x_i = −Σ_j A_ij
//! ```
//!
//! `A_ij` has eigenvalues `G m_i m_j/s³ · (1, 1, 1 − 3r²/s²)`; each pair's
//! stiffness is negative semi-definite when `A_ij` is positive
//! semi-definite, so [`Stiffness::Definite`] clamps the radial eigenvalue
//! to `≥ 0`.

use super::threads;
use crate::force::{Force, ForceContext, JacobianSink, PotentialKind, Stiffness};
use crate::parallel::{self, Par};
use crate::{error, SimError, Vec3};
use nalgebra::Matrix3;

/// Mutual gravitational attraction of all particles (or a subset), by
/// direct `O(n²)` summation.
///
/// ```
/// use phasespace_sim::spatial::MutualGravity;
/// use phasespace_sim::{ParticleSystem, SimError, Vec3};
///
/// let mut sys = ParticleSystem::new();
/// sys.add_particle(2.0, Vec3::zeros(), Vec3::zeros())?;
/// sys.add_particle(3.0, Vec3::new(2.0, 0.0, 0.0), Vec3::zeros())?;
/// sys.add_force(MutualGravity::new(1.0, 0.0)?)?;
/// sys.compute_forces()?;
/// // G m₁ m₂ / r² = 6/4.
/// assert!((sys.force_accumulators()[0].x - 1.5).abs() < 1e-15);
/// # Ok::<(), SimError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct MutualGravity {
    /// Gravitational constant `G` (N·m²/kg²), `G ≥ 0`.
    pub g: f64,
    /// Softening length `ε` (m), `ε ≥ 0`.
    pub softening: f64,
    particles: Vec<usize>,
}

impl MutualGravity {
    /// Attraction with constant `g` and softening `softening` between
    /// every pair of particles.
    pub fn new(g: f64, softening: f64) -> Result<Self, SimError> {
        let force = Self {
            g,
            softening,
            particles: Vec::new(),
        };
        force.check_parameters()?;
        Ok(force)
    }

    /// Act only among `particles` (each once; empty means all).
    pub fn on(mut self, particles: impl Into<Vec<usize>>) -> Self {
        self.particles = particles.into();
        self
    }

    fn check_parameters(&self) -> Result<(), SimError> {
        error::check_non_negative("mutual gravity", "g", self.g)?;
        error::check_non_negative("mutual gravity", "softening", self.softening)
    }

    fn count(&self, ctx: &ForceContext) -> usize {
        if self.particles.is_empty() {
            ctx.x.len()
        } else {
            self.particles.len()
        }
    }

    fn index(&self, k: usize) -> usize {
        if self.particles.is_empty() {
            k
        } else {
            self.particles[k]
        }
    }

    /// The force on local particle `k`: `G m_k Σ_{j≠k} m_j d / s³`.
    #[inline]
    fn force_on(&self, k: usize, pos: &[Vec3], mass: &[f64]) -> Vec3 {
        let eps2 = self.softening * self.softening;
        let xk = pos[k];
        let mut sum = Vec3::zeros();
        for (j, (xj, &mj)) in pos.iter().zip(mass).enumerate() {
            if j == k {
                continue;
            }
            let d = xj - xk;
            let s2 = d.x * d.x + d.y * d.y + d.z * d.z + eps2;
            let inv = 1.0 / s2.sqrt();
            sum += d * (mj * inv * inv * inv);
        }
        sum * (self.g * mass[k])
    }

    fn evaluate(&self, slot: &mut GravityScratch, par: Par, ctx: &ForceContext, f: &mut [Vec3]) {
        let n = self.count(ctx);
        slot.pos.resize(n, Vec3::zeros());
        slot.mass.resize(n, 0.0);
        slot.acc.resize(n, Vec3::zeros());
        for k in 0..n {
            slot.pos[k] = ctx.x[self.index(k)];
            slot.mass[k] = ctx.mass[self.index(k)];
        }
        let (pos, mass) = (&slot.pos, &slot.mass);
        threads::map_blocks(par, &mut slot.acc, 16, |k| self.force_on(k, pos, mass));
        for (k, fk) in slot.acc.iter().enumerate() {
            f[self.index(k)] += fk;
        }
    }
}

#[derive(Debug, Default)]
struct GravityScratch {
    pos: Vec<Vec3>,
    mass: Vec<f64>,
    acc: Vec<Vec3>,
}

/// The cache of a group of [`MutualGravity`] forces.
#[derive(Debug, Default)]
pub struct GravityCache {
    slots: Vec<GravityScratch>,
}

impl Force for MutualGravity {
    type Cache = GravityCache;

    fn kind(&self) -> &'static str {
        "mutual gravity"
    }

    fn particles(&self) -> &[usize] {
        &self.particles
    }

    fn validate(&self) -> Result<(), SimError> {
        self.check_parameters()?;
        let mut sorted = self.particles.clone();
        sorted.sort_unstable();
        match sorted.windows(2).find(|w| w[0] == w[1]) {
            Some(w) => Err(SimError::InvalidParameter {
                owner: "mutual gravity",
                parameter: "particles (listed twice)",
                expected: "each particle at most once",
                value: w[0] as f64,
            }),
            None => Ok(()),
        }
    }

    fn apply(&self, ctx: &ForceContext, f: &mut [Vec3]) {
        self.evaluate(&mut GravityScratch::default(), Par::SEQUENTIAL, ctx, f);
    }

    fn prepare(forces: &[Self], cache: &mut GravityCache) {
        cache
            .slots
            .resize_with(forces.len(), GravityScratch::default);
    }

    fn apply_all(forces: &[Self], cache: &mut GravityCache, ctx: &ForceContext, f: &mut [Vec3]) {
        if cache.slots.len() < forces.len() {
            Self::prepare(forces, cache);
        }
        let par = parallel::current();
        for (force, slot) in forces.iter().zip(cache.slots.iter_mut()) {
            // Parallel pays already for a few hundred particles: n² work.
            let n = force.count(ctx);
            force.evaluate(slot, par.at_least(n, 256), ctx, f);
        }
    }

    fn potential_kind(&self) -> PotentialKind {
        PotentialKind::Gravitational
    }

    /// `−Σ_{i<j} G m_i m_j / s_ij`, each particle's row summed in index
    /// order and the rows combined by a fixed tree.
    fn potential_energy(&self, ctx: &ForceContext) -> f64 {
        let n = self.count(ctx);
        let eps2 = self.softening * self.softening;
        let row = |i: usize| {
            let (xi, mi) = (ctx.x[self.index(i)], ctx.mass[self.index(i)]);
            let mut sum = 0.0;
            for j in i + 1..n {
                let d = ctx.x[self.index(j)] - xi;
                let s = (d.x * d.x + d.y * d.y + d.z * d.z + eps2).sqrt();
                sum += mi * ctx.mass[self.index(j)] / s;
            }
            sum
        };
        -self.g * threads::tree_sum(Par::SEQUENTIAL, n, &row)
    }

    fn add_jacobians(&self, ctx: &ForceContext, mode: Stiffness, sink: &mut dyn JacobianSink) {
        let n = self.count(ctx);
        let eps2 = self.softening * self.softening;
        let zero = Matrix3::zeros();
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (self.index(i), self.index(j));
                let d = ctx.x[b] - ctx.x[a];
                let r2 = d.norm_squared();
                let s2 = r2 + eps2;
                let inv3 = 1.0 / (s2 * s2.sqrt());
                let scale = self.g * ctx.mass[a] * ctx.mass[b] * inv3;
                let m = match mode {
                    Stiffness::Exact => {
                        (Matrix3::identity() - d * d.transpose() * (3.0 / s2)) * scale
                    }
                    Stiffness::Definite if r2 > 0.0 => {
                        let uu = d * d.transpose() / r2;
                        let radial = (1.0 - 3.0 * r2 / s2).max(0.0);
                        ((Matrix3::identity() - uu) + uu * radial) * scale
                    }
                    Stiffness::Definite => Matrix3::identity() * scale,
                };
                sink.add_block(a, b, &m, &zero);
                sink.add_block(b, a, &m, &zero);
                sink.add_block(a, a, &(-m), &zero);
                sink.add_block(b, b, &(-m), &zero);
            }
        }
    }

    fn has_jacobians(&self) -> bool {
        true
    }
}
