//! Particle/plane collisions and contact (reference §7, with the corrected
//! formulas of DESIGN.md).
//!
//! # Theory
//!
//! A plane ([`PlaneCollider`]) is a point `P` and an inward unit normal `N`.
//! For a particle at `X` with velocity `v` and applied force `f`:
//!
//! ```text
//! d  = (X − P)·N        > 0 inside, < 0 penetrating, = 0 in contact   (§7.1)
//! xₙ = (N·x) N,  xₜ = x − xₙ     normal / tangential part of a vector  (§7.2)
//! impact (d = 0, vₙ < 0):  vₙ ← −r vₙ,  0 ≤ r ≤ 1                     (§7.2)
//! resting contact (d ≈ 0, vₙ ≈ 0, N·f < 0):  f_c = −(N·f) N           (§7.3)
//! linear friction in contact:  f_fr = −k_f (−f·N) vₜ                  (§7.3)
//! non-slip surface:  vₜ ← 0 (and the tangential force cancelled at rest)
//! Coulomb: sliding −μ_k |fₙ| vₜ/|vₜ|; sticking while |f_t| ≤ μ_s |fₙ|
//! ```
//!
//! "≈" is decided by [`ContactSettings`]: `|d| ≤ tolerance` (default
//! 1 nm) and `|vₙ| ≤ rest_speed` (default 1 mm/s).
//!
//! # Where each part runs
//!
//! * **Contact forces are part of the force evaluation**
//!   ([`contact`]): after every force object has added its
//!   force, the system adds the contact and friction forces of particles in
//!   resting contact. Every integrator, at every stage, sees a resting
//!   particle's forces cancelled, so it stays exactly put, whatever the
//!   method; contact breaks by itself when `f` points away from the plane.
//! * **Impacts are handled between steps** by [`Colliding`] (see
//!   [`stepper`]), an [`Integrator`](crate::Integrator)
//!   wrapping any other — so every integrator of the runtime, and any user
//!   integrator, gets collisions without knowing about them. The user picks
//!   the [`Policy`] per scene: [`Policy::Rollback`] locates the instant of
//!   contact and rolls the whole system back to it (accurate: apex heights
//!   follow `h_k = r^{2k} h₀` to the integrator's accuracy),
//!   [`Policy::Displace`] moves penetrating particles onto the plane (no
//!   extra work, an `O(dt)` error per bounce).
//!
//! A wrapper rather than a method taking `&mut dyn Integrator`: it keeps its
//! buffers and statistics between steps, composes (`Colliding<Rk4>`,
//! `Colliding<Box<dyn Integrator>>`), and anything that takes an
//! `Integrator` (reports, benches) takes it unchanged.
//!
//! # No planes, no collision code
//!
//! A system holds its colliders as `Option<Box<ColliderSet>>`, `None`
//! until the first [`ParticleSystem::add_plane`](crate::ParticleSystem::add_plane):
//! the force evaluation tests it once, and [`Colliding::step`](crate::Integrator::step)
//! on a system without planes is one branch and the inner step
//! (`benches/collide.rs` measures it).
//!
//! ```
//! use phasespace_sim::collide::{Colliding, Friction, PlaneCollider, Policy};
//! use phasespace_sim::integrate::{Integrator, Rk4};
//! use phasespace_sim::{Gravity, ParticleSystem, SimError, Vec3};
//!
//! // A ball dropped from 1 m onto a floor with r = 0.5: the first apex is
//! // r² h₀ = 0.25 m.
//! let mut sys = ParticleSystem::new();
//! sys.add_particle(1.0, Vec3::new(0.0, 1.0, 0.0), Vec3::zeros())?;
//! sys.add_force(Gravity::earth())?;
//! sys.add_plane(PlaneCollider::floor(0.0, 0.5)?.with_friction(Friction::NonSlip)?);
//! let mut stepper = Colliding::new(Rk4::new(), Policy::Rollback);
//! let mut apex: f64 = 0.0;
//! for _ in 0..800 {
//!     stepper.step(&mut sys, 1e-3)?;
//!     if sys.velocities()[0].y > 0.0 {
//!         apex = apex.max(sys.positions()[0].y);
//!     }
//! }
//! assert!((apex - 0.25).abs() < 1e-5, "apex {apex}");
//! # Ok::<(), SimError>(())
//! ```

pub mod contact;
pub mod locate;
mod plane;
pub mod response;
mod set;
pub mod stepper;

pub use plane::{Friction, PlaneCollider};
pub use response::{CollisionEvent, EventKind, Policy};
pub use set::{ColliderSet, ContactSettings};
pub use stepper::{Colliding, CollisionStats};
