//! Your own constraint in scene files, run by the `phasespace` command.
//!
//! `bend` below is a behaviour function of this program, not of the
//! library; registering it gives this binary the whole command — `run`,
//! `report`, `scenes` (and `view` with the `viewer` feature) — over scenes
//! that name it, such as `examples/custom_scenes/custom_bend.ron`:
//!
//! ```text
//! cargo run --release --example custom_command -- scenes examples/custom_scenes/custom_bend.ron
//! cargo run --release --example custom_command -- run examples/custom_scenes/custom_bend.ron --out out/bend
//! cargo run --release --example custom_command -- report examples/custom_scenes/custom_bend.ron --quick
//! ```
//!
//! As for the standard constraints, a rest parameter (`#[rest]`) a scene
//! leaves out is the function's value at the initial positions.

use phasespace::prelude::*;

/// The dihedral angle of the hinge `b–c` between the triangles `(a, b, c)`
/// and `(b, c, d)` wants to be `theta0`: `C = atan2(m·n₂, n₁·n₂) − θ₀` with
/// `e = c − b`, `n₁ = (b − a) × e`, `n₂ = e × (d − c)`, `m = n₁ × e/|e|`.
///
/// Singular where a triangle is degenerate (`n₁ = 0` or `n₂ = 0`).
#[constraint]
pub fn bend(a: Vec3, b: Vec3, c: Vec3, d: Vec3, #[rest] theta0: f64) -> f64 {
    let e = c - b;
    let n1 = (b - a).cross(&e);
    let n2 = e.cross(&(d - c));
    let m = n1.cross(&(e / e.norm()));
    m.dot(&n2).atan2(n1.dot(&n2)) - theta0
}

/// The command with `bend` registered.
pub fn command() -> phasespace::cli::Command {
    phasespace::cli::Command::new().constraint::<Bend>("bend")
}

fn main() {
    command().run()
}
