//! Checks for behaviour functions and forces, for tests: derivatives
//! against finite differences, forces against closed-form laws, and one
//! force evaluated at one state.
//!
//! * [`Checker`] draws random states from a seed (positions, velocities,
//!   time; parameters from the constraint or from a closure; one state in
//!   four near-degenerate, see [`Degeneracy`]) and at each compares, for a
//!   [`Constraint`](crate::constraint::Constraint),
//!
//!   ```text
//!   J = ∂C/∂x,  H = ∂²C/∂x²,  ∂Ċ/∂x      with central differences of C, J and Ċ in each coordinate
//!   Ċ = J v + ∂C/∂t                      with d/ds C(x + s v, t + s)
//!   ```
//!
//!   and the fused evaluations with each other ([`check_state`] does it at
//!   one state). The step starts at `10⁻³` of the state's feature size and
//!   is halved until three successive central differences converge at
//!   second order; their Richardson extrapolation is the reference, and
//!   the tolerance is twice its measured error (the [`Report`] gives both,
//!   per quantity). Entries where no step converges (a kink or a branch
//!   switch inside the stencil) are not compared, and the state counts as
//!   unresolved.
//! * [`Checker::check_law`] and [`assert_matches_law`] compare a
//!   [`Force`](crate::force::Force) with the force law written out by hand.
//! * [`Checker::check_force_jacobians`] compares the blocks `∂f/∂x`,
//!   `∂f/∂v` a force gives implicit integrators with central differences
//!   of the force.
//! * [`force_at`] evaluates any force at given `(x, v, t)`.
//!
//! Every error names the entry (`J[0][2].y`: component 0, particle slot 2,
//! axis y), its value, the reference's, and the state.
//!
//! ```
//! use phasespace_sim::constraint::TriangleArea;
//! use phasespace_sim::testing::Checker;
//!
//! // In a test: panics with the first entry that disagrees.
//! let area = TriangleArea { particles: [0, 1, 2], a0: 0.1 };
//! let report = Checker::new(7).check(&area).unwrap_or_else(|e| panic!("{e}"));
//! assert!(report.checked > 200, "{report}");
//! ```
//!
//! The generator is [`Rng`] (xoshiro256** seeded by splitmix64): the same
//! seed draws the same states everywhere.

mod check;
mod checker;
mod diff;
mod error;
mod jacobian;
mod probe;
mod rng;
mod sample;
#[cfg(test)]
mod tests;

pub use check::{check_state, Outcome, QuantityStats};
pub use checker::{assert_matches_law, Checker, Report};
pub use error::{CheckError, Mismatch, StateDump};
pub use probe::{force_at, force_at_state, State};
pub use rng::Rng;
pub use sample::Degeneracy;
