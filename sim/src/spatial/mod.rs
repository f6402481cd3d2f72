//! Spatial interaction forces (reference §4.3): forces between any two
//! particles that come close, made efficient with spatial buckets; and
//! long-range attraction between all pairs.
//!
//! # Theory
//!
//! A pair interaction acts between particles `a` and `b` only while
//! `r = |x_a − x_b| < r_c`, the cutoff. Testing all `n(n − 1)/2` pairs costs
//! `O(n²)` ([`brute`]); the notes' remedy is to bucket particles in space
//! so that each one is tested only against those in nearby buckets. With
//! cubic buckets of side `r_c` ([`SpatialGrid`]), the partners of a particle
//! lie in its own cell and the 26 around it; at number density `ρ` that is
//! `27 ρ r_c³` candidates per particle, independent of `n`, so a whole
//! evaluation is `O(n)`.
//!
//! A pair law ([`PairLaw`]) gives the forces on both particles; a radial
//! law ([`RadialLaw`]) derives them from a potential of the distance,
//!
//! ```text
//! f_a = −∇_a U(|x_a − x_b|²) = φ(r²) (x_a − x_b),    f_b = −f_a,
//! ```
//!
//! so every pair's forces are equal and opposite and the total momentum is
//! conserved. The laws provided ([`laws`]): [`SoftRepulsion`],
//! [`LennardJones`] (shifted-force, continuous at the cutoff),
//! [`ShortRangeAttraction`]; any two-particle behaviour function
//! ([`ConstraintPair`], optionally one-sided); sums of laws over one grid
//! ([`PairLaw::and`]). [`PairForce`] applies a law to all particles or a
//! subset, with optional damping along the line of centres, and is a
//! [`Force`](crate::force::Force) like any other:
//!
//! ```
//! use phasespace_sim::spatial::{PairForce, PairLaw, ShortRangeAttraction, SoftRepulsion};
//! use phasespace_sim::{ParticleSystem, SimError, Vec3};
//!
//! let mut sys = ParticleSystem::new();
//! for i in 0..100 {
//!     let p = Vec3::new((i % 10) as f64, (i / 10) as f64, 0.0) * 0.01;
//!     sys.add_particle(1e-3, p, Vec3::zeros())?;
//! }
//! // Repel within 1 cm, attract weakly out to 1.5 cm, one grid for both.
//! let law = SoftRepulsion::new(10.0, 0.01)?.and(ShortRangeAttraction::new(2e-5, 0.015)?);
//! sys.add_force(PairForce::new(law).with_damping(1e-3))?;
//! sys.compute_forces()?;
//! let total: Vec3 = sys.force_accumulators().iter().sum();
//! assert!(total.norm() < 1e-15);
//! # Ok::<(), SimError>(())
//! ```
//!
//! Long-range attraction ([`MutualGravity`], `f ∝ m_a m_b / r²`) has no
//! cutoff and is summed directly over all pairs, `O(n²)` (see
//! [`long_range`]).
//!
//! # Parallel and deterministic
//!
//! With the cargo feature `parallel` (on by default) evaluations use rayon,
//! under the system's setting
//! ([`ParticleSystem::set_threads`](crate::ParticleSystem::set_threads);
//! [`Threads::Single`](crate::parallel::Threads::Single) runs on the calling
//! thread). No floating-point sum is ever shared between threads,
//! and every sum's order is fixed by the positions, so results are
//! bit-identical for any number of threads ([`threads`] and
//! [`SpatialGrid`]'s "slabs").
//!
//! # Leave out what a scene does not need
//!
//! Nothing here runs unless a [`PairForce`] or [`MutualGravity`] is added:
//! the grid and its buffers belong to the force group's cache.

pub mod brute;
mod constraint_pair;
mod force;
pub mod grid;
pub mod laws;
pub mod long_range;
pub mod pair;
pub mod scene;
pub mod threads;

pub use brute::{brute_force_pairs, for_each_pair_brute, PairFinder};
pub use constraint_pair::ConstraintPair;
pub use force::{PairCache, PairForce, PAIR_TESTS_FLOOR, PAIR_TESTS_PER_PARTICLE};
pub use grid::{GridStats, SpatialGrid};
pub use laws::{LennardJones, ShortRangeAttraction, SoftRepulsion};
pub use long_range::{GravityCache, MutualGravity};
pub use pair::{Combined, Pair, PairJacobian, PairLaw, RadialLaw};
