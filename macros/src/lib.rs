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
//! expand.rs     the struct, the trait impl, the error fallback;  dump.rs  #[constraint(dump)]
//! ```
//!
//! ## The input language
//!
//! Arguments: any number (≥ 1) of `Vec3` particle positions, `f64`
//! parameters, and optionally one `f64` argument marked `#[time]`, which
//! makes `C` time dependent (`Ċ` then includes `∂C/∂t`). The marker is an
//! attribute so that a parameter that happens to be called `t` is never
//! mistaken for time. Returns `f64` (`D = 1`) or `Vec3` (`D = 3`).
//!
//! Body: `let` (immutable), `+ - * /`, unary `-`, float literals, constants
//! (`std::f64::consts::*` are folded; other UPPER_CASE names and paths are
//! read at run time), `Vec3::new`, `Vec3::zeros`, `.x/.y/.z`, `dot cross norm
//! norm_squared normalize`, `sqrt powi powf exp ln sin cos tan asin acos atan
//! atan2 abs min max`, and `if/else` on one comparison. Anything else is a
//! compile error on its span saying what is supported.
//!
//! ## Singular points of the intrinsics
//!
//! The emitted code is the plain `f64` formula of each derivative, so at a
//! singular point it produces `inf` or `NaN` exactly where the mathematics
//! is undefined; it never hides one. The runtime checks every force it
//! evaluates and refuses a non-finite one with `SimError::SingularForce`
//! (naming the behaviour function, its particles and the time), leaving the
//! state unchanged.
//!
//! ```text
//! a.norm()         at a = 0: value 0, derivative a/|a| = 0/0 = NaN
//! a.normalize()    at a = 0: NaN (value and derivative)
//! x.sqrt()         x < 0: NaN; x = 0: value 0, derivative 1/(2√x) = inf
//! x / y            y = 0: ±inf or NaN (value and derivatives)
//! x.ln()           x = 0: −inf, derivative inf; x < 0: NaN
//! x.asin(), acos   |x| > 1: NaN; |x| = 1: finite value, derivative 1/√(1−x²) = inf
//! x.tan()          at π/2 + kπ: huge (not exactly inf in f64), derivative 1 + tan² likewise
//! y.atan2(x)       x = y = 0: value 0 (f64 convention), derivative (x, −y)/(x²+y²) = NaN;
//!                  computed inline (`constraint::math::atan2`, within 2 units in the last
//!                  place of the C library's, with its special values)
//! x.powf(y)        x < 0: NaN unless y is an integer; x = 0: derivative in y has ln 0 = −inf
//!                  (a constant exponent has no y-derivative and so no ln)
//! x.powi(n)        n < 0 at x = 0: inf
//! x.abs()          at 0: derivative taken as +1 (the branch x >= 0)
//! x.min(y), max    at x = y: the derivative of the first argument; NaN propagates
//! if a < b {…}     at a = b the derivative of the branch chosen; the jump itself is not
//!                  differentiated (a piecewise function's derivative is the branch's)
//! exp, sin, cos    no singular points (exp overflows to inf past ≈ 709.78)
//! ```
//!
//! Identities applied symbolically (`0·x = 0`, `x − x = 0`) hold for finite
//! `x`; they prune terms that are structurally zero, never a singular term.
//!
//! ## Attribute arguments
//!
//! `#[constraint(crate = "path")]` names runtime items through `path`
//! (default `::phasespace::__private`); `#[constraint(dump)]` or
//! `#[constraint(dump = "file")]` shows the generated code and its operation
//! counts (see `dump.rs`).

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

/// Compile a behaviour function into a `Constraint` and a damped energy
/// force. See the crate documentation for the language and the output.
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
