//! Force objects (reference §4).
//!
//! The particle system keeps a list of force objects, each of which knows how
//! to add its own contribution into the force accumulators. They come in the
//! reference's three categories:
//!
//! * unary forces acting on every particle: [`Gravity`] (`f = m g`),
//!   [`Drag`] (`f = −k v`), and per-particle [`ParticleDrag`];
//! * n-ary forces over a fixed set of particles: the hand-written
//!   [`DampedSpring`] of eq. 1, the [`MouseSpring`] for interaction, and the
//!   compiler's [`EnergyForce`] of eq. 2;
//! * spatial interaction forces (pairs found through buckets).
//!
//! The set is open: any type implementing [`Force`] can be added to a
//! [`ParticleSystem`](crate::ParticleSystem). Forces are stored grouped by
//! type ([`ForceSet`]): one homogeneous `Vec` per type, one dynamic call per
//! group per evaluation, and a monomorphized inner loop
//! ([`Force::apply_all`]) that a type may specialise with its own data
//! layout (its [`Force::Cache`]).

mod drag;
mod energy;
mod gravity;
mod mouse;
mod set;
mod spring;

pub use drag::{Drag, ParticleDrag};
pub use energy::EnergyForce;
pub use gravity::Gravity;
pub use mouse::MouseSpring;
pub(crate) use set::Culprit;
pub use set::{ForceHandle, ForceSet};
pub use spring::DampedSpring;

use crate::{SimError, Singularity, Vec3};
use nalgebra::Matrix3;

/// What a force may read during an evaluation: the state and the clock.
#[derive(Clone, Copy, Debug)]
pub struct ForceContext<'a> {
    /// Positions of every particle.
    pub x: &'a [Vec3],
    /// Velocities of every particle.
    pub v: &'a [Vec3],
    /// Masses of every particle (controlled ones included).
    pub mass: &'a [f64],
    /// The simulation clock.
    pub t: f64,
}

/// Which energy account a force's potential belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PotentialKind {
    /// The force stores no potential energy (drag, or not conservative).
    None,
    /// Uniform gravity: `−m g·x`.
    Gravitational,
    /// Springs and energy forces: `ks/2 C·C`.
    Elastic,
}

/// Receives the blocks `∂fᵢ/∂xⱼ` and `∂fᵢ/∂vⱼ` of a force's Jacobian, for
/// implicit integrators (Baraff & Witkin 1998).
pub trait JacobianSink {
    /// Add `dfdx = ∂fᵢ/∂xⱼ` and `dfdv = ∂fᵢ/∂vⱼ` to the block `(i, j)`.
    fn add_block(&mut self, i: usize, j: usize, dfdx: &Matrix3<f64>, dfdv: &Matrix3<f64>);
}

/// How a force should linearise its stiffness for an implicit solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Stiffness {
    /// The exact `∂f/∂x`, indefinite where springs are compressed.
    Exact,
    /// A negative semi-definite approximation of `∂f/∂x` (the `C·H` terms
    /// kept only where they do not make the block indefinite), so that
    /// `M − h ∂f/∂v − h² ∂f/∂x` stays symmetric positive definite.
    #[default]
    Definite,
}

/// A force object. Implement it to add a new kind of force to the runtime.
///
/// ```
/// use phasespace_sim::{force::{Force, ForceContext}, ParticleSystem, SimError, Vec3};
///
/// /// A constant push on one particle.
/// #[derive(Clone)]
/// struct Push { particle: usize, f: Vec3 }
///
/// impl Force for Push {
///     type Cache = ();
///     fn kind(&self) -> &'static str { "push" }
///     fn particles(&self) -> &[usize] { std::slice::from_ref(&self.particle) }
///     fn apply(&self, _ctx: &ForceContext, f: &mut [Vec3]) { f[self.particle] += self.f; }
/// }
///
/// let mut sys = ParticleSystem::new();
/// let p = sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros())?;
/// sys.add_force(Push { particle: p, f: Vec3::new(1.0, 0.0, 0.0) })?;
/// # Ok::<(), SimError>(())
/// ```
pub trait Force: Clone + Send + Sync + 'static {
    /// Data a whole group of this type derives from its members (a faster
    /// layout, scratch buffers). Use `()` when there is none.
    type Cache: Default + Send + Sync;

    /// A short name of the force's type ("spring", "gravity", or the
    /// behaviour function's name), used in errors.
    fn kind(&self) -> &'static str;

    /// The particles this force acts on; empty for forces on every particle.
    fn particles(&self) -> &[usize];

    /// Check the force's own parameters (finite, in range). Particle indices
    /// are checked by the system from [`particles`](Force::particles).
    fn validate(&self) -> Result<(), SimError> {
        Ok(())
    }

    /// Add this force into the accumulators `f`.
    fn apply(&self, ctx: &ForceContext, f: &mut [Vec3]);

    /// Rebuild the group's cache after its members changed.
    fn prepare(_forces: &[Self], _cache: &mut Self::Cache) {}

    /// Add every force of the group. The default loops over
    /// [`apply`](Force::apply); a type may override it with a batched kernel,
    /// which must compute the same forces.
    fn apply_all(forces: &[Self], _cache: &mut Self::Cache, ctx: &ForceContext, f: &mut [Vec3]) {
        for force in forces {
            force.apply(ctx, f);
        }
    }

    /// Which energy account [`potential_energy`](Force::potential_energy) feeds.
    fn potential_kind(&self) -> PotentialKind {
        PotentialKind::None
    }

    /// The potential energy stored by this force (0 for non-conservative forces).
    fn potential_energy(&self, _ctx: &ForceContext) -> f64 {
        0.0
    }

    /// Add this force's Jacobian blocks to `sink`. Forces without a
    /// dependence on state add nothing (the default).
    fn add_jacobians(&self, _ctx: &ForceContext, _mode: Stiffness, _sink: &mut dyn JacobianSink) {}

    /// Why this force's contribution at `ctx` is not finite; called only
    /// after [`apply`](Force::apply) gave a non-finite force (a slow path
    /// for the error message). Returns the particles to name (`None`: the
    /// force's own [`particles`](Force::particles); a pair force names the
    /// pair) and what is known of the cause. The default knows nothing.
    fn singularity(&self, _ctx: &ForceContext) -> (Option<Vec<usize>>, Singularity) {
        (None, Singularity::Unknown)
    }

    /// Whether [`add_jacobians`](Force::add_jacobians) is implemented. An
    /// implicit integrator refuses a scene holding a state-dependent force
    /// without Jacobians only when asked to be strict.
    fn has_jacobians(&self) -> bool {
        false
    }
}
