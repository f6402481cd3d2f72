//! Sparse linear algebra for implicit integration (Baraff & Witkin 1998).
//!
//! An implicit step of a particle system solves
//!
//! ```text
//! (M − α ∂f/∂v − β ∂f/∂x) Δv = b          (backward Euler: α = h, β = h²)
//! ```
//!
//! for the velocity change `Δv` of every particle. The matrix is `n × n`
//! blocks of 3×3, non-zero only where a force couples two particles:
//!
//! * [`BlockSparse`] stores such a matrix (block compressed rows) and
//!   [`JacobianAssembly`] builds `∂f/∂x` and `∂f/∂v` from every force
//!   through the runtime's [`JacobianSink`](crate::force::JacobianSink)
//!   (forces without a Jacobian contribute zero);
//! * [`Filter`] holds the constraint projection `S` of controlled particles
//!   (Baraff & Witkin §5.3): their rows are filtered out of the solve and
//!   their `Δv` is the prescribed one, instead of being pinned by huge masses;
//! * [`Solver`] solves the filtered system by block-Jacobi preconditioned
//!   conjugate gradients (symmetric positive definite `A`) or BiCGSTAB
//!   (non-symmetric or indefinite `A`).

mod block_sparse;
mod filter;
mod solve;

pub use block_sparse::{BlockSparse, JacobianAssembly};
pub use filter::{Filter, Projection};
pub use solve::{Method, SolveStats, Solver, SolverSettings, ROUNDOFF_RESIDUAL};
