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
//! * [`Solver`] solves the filtered system, choosing per pattern between
//!   a sparse direct factorisation ([`DirectSolver`]: block `L D Lᵀ`, or
//!   `L D U` for non-symmetric systems, after a fill-reducing
//!   [`Ordering`], the [`Symbolic`] analysis reused while the pattern
//!   stays) and the [`Krylov`] methods (block-Jacobi preconditioned
//!   conjugate gradients for symmetric positive definite `A`, BiCGSTAB
//!   otherwise); see [`Strategy`].

mod block_sparse;
mod factor;
mod filter;
mod krylov;
mod ordering;
mod solver;
mod symbolic;

pub use block_sparse::{BlockSparse, JacobianAssembly};
pub use factor::{Breakdown, DirectSolver};
pub use filter::{Filter, Projection};
pub use krylov::{Krylov, Method, ROUNDOFF_RESIDUAL};
pub use ordering::{Graph, Ordering};
pub use solver::{SolveStats, Solver, SolverSettings, SolverWork, Strategy};
pub use symbolic::{FactorCost, Symbolic};
