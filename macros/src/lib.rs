//! # phasespace-macros — the constraint compiler
//!
//! `#[constraint]` reads a *behaviour function* `C(x₁, …, x_N, p, t)`
//! (reference §6) written in plain Rust and emits, at compile time, straight
//! `f64` code for `C`, its Jacobian `J = ∂C/∂x`, `Ċ = J·v + ∂C/∂t`, the
//! second derivatives `H = ∂²C/∂x∂x` and `∂Ċ/∂x`, implementing the runtime's
//! `Constraint` trait, and a `.spring(ks, kd)` that makes it the damped
//! energy force of eq. 2, `fᵢ = (−ks C − kd Ċ) ∂C/∂xᵢ`.
//!
//! ```text
//! parse.rs      syn AST → IR, rejecting the rest with spanned errors (signature.rs, attr.rs)
//! ir.rs         the hash-consed scalar DAG (vectors scalarised)
//! simplify.rs   constant folding and algebraic identities, at construction
//! diff.rs       derivative rules; reverse mode for J, forward over reverse for H
//! derive.rs     C, J, Ċ, H, ∂Ċ/∂x as nodes of one graph
//! force.rs      the damped force's terms s J as nodes too: J's common factor out, the scale expanded over its roots
//! factor.rs     common factors out of sums: the value program's, and J's and Ċ's late ones
//! reassoc.rs    the second derivatives' products re-formed, earliest-ready factors first
//! emit.rs       topologically ordered `let`s of the live nodes, each computed once
//! lanes.rs      the same program over a lane type (eval on 8 forces per AVX-512 register, 4 per AVX2)
//! expand.rs     the struct, the trait impls, the error fallback;  dump.rs  #[constraint(dump)]
//! helper.rs     #[constraint::helper]: a helper's body handed to #[constraint] through a macro_rules! macro
//! ```
//!
//! The input language and what is generated are documented on the
//! [`constraint`](macro@constraint) attribute itself (shown by
//! `cargo doc -p phasespace` through the facade's re-export).

mod attr;
mod ctxt;
mod derive;
mod diff;
mod dump;
mod emit;
mod expand;
mod factor;
mod force;
mod helper;
mod ir;
mod lanes;
mod parse;
mod reassoc;
mod signature;
mod simplify;

use proc_macro::TokenStream;

#[doc = include_str!("reference.md")]
#[proc_macro_attribute]
pub fn constraint(args: TokenStream, input: TokenStream) -> TokenStream {
    expand::expand(args.into(), input.into()).into()
}

/// Mark a function whose body behaviour functions inline at their calls
/// (`#[constraint::helper] fn sq(x: f64) -> f64 { x * x }`). See the
/// `constraint` attribute's documentation, section *Helpers*.
#[proc_macro_attribute]
pub fn helper(args: TokenStream, input: TokenStream) -> TokenStream {
    helper::expand(args.into(), input.into()).into()
}
