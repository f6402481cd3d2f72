//! # phasespace-sim — the runtime
//!
//! Particle systems in phase space (reference §2–3), force objects (§4),
//! controlled particles (§5), the damped energy forces of behaviour
//! functions (§6) and the integrators that advance them.
//!
//! The particle system has two views. From outside it is one point in
//! `6n`-dimensional phase space, `y = [x₁, v₁, …, xₙ, vₙ]`, with
//! `ẏ = [v₁, f₁/m₁, …]`; generic integrators see only
//! [`ParticleSystem::dims`], [`get_state`](ParticleSystem::get_state),
//! [`set_state`](ParticleSystem::set_state) and
//! [`derivative`](ParticleSystem::derivative). From inside it is structured:
//! particles with mass, position, velocity and a force accumulator, the
//! clock, force objects grouped by type, and controllers.
#![warn(missing_docs)]

pub mod collide;
pub mod constraint;
pub mod control;
mod energy;
pub(crate) mod error;
pub mod force;
pub mod integrate;
mod layout;
pub mod linalg;
pub mod parallel;
pub mod scenes;
// Spatial interaction forces on spatial buckets (issue 5).
pub mod spatial;
mod system;
// Derivative and force-law checks for tests (`phasespace::testing`).
pub mod testing;

pub use collide::{Colliding, ContactSettings, Friction, PlaneCollider, Policy};
pub use constraint::{Constraint, ConstraintEval, ConstraintSecond};
pub use control::{CircleMotor, Controller, Fixed};
pub use energy::Energy;
pub use error::{Secs, SimError, Singularity, MIN_MASS};
pub use force::{
    DampedSpring, Drag, EnergyForce, Force, ForceContext, ForceHandle, Gravity, MouseSpring,
    ParticleDrag,
};
pub use integrate::Integrator;
pub use nalgebra::Matrix3;
pub use parallel::Threads;
pub use system::{ParticleSystem, PARALLEL_MIN_PARTICLES};

/// A 3-vector of `f64`: positions, velocities, forces (m, m/s, N).
pub type Vec3 = nalgebra::Vector3<f64>;
