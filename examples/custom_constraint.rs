//! A constraint of your own, end to end: the README's program.
//!
//! ```text
//! cargo run --release --example custom_constraint
//! cargo test --release --test testing_custom_constraint   # its test, below
//! ```
//!
//! `bend` is the fold (dihedral) angle about the edge `b–c` between the
//! triangles `(a, b, c)` and `(b, c, d)`, `atan2` of the sine and cosine
//! parts: with `e = c − b`, `n₁ = (b − a) × e`, `n₂ = (d − c) × e`,
//!
//! ```text
//! C = atan2((n₁ × e/|e|)·n₂, n₁·n₂) − θ₀
//! ```
//!
//! singular where a triangle is degenerate (`n₁ = 0`, `n₂ = 0` or `e = 0`)
//! and with a branch cut at `±π`. A flap `d` hinged on the edge of the
//! fixed triangle `(a, b, c)`, held flat by the bend spring, sags under
//! gravity until the spring's torque `ks θ` balances the weight's
//! `m g L cos θ` (`ks = 5`, `m g L = 0.981`: θ ≈ 0.19).

use phasespace::prelude::*;

/// The fold angle about the edge b–c between triangles (a, b, c) and
/// (b, c, d) wants to be `theta0` (0 when they lie flat).
#[constraint]
pub fn bend(a: Vec3, b: Vec3, c: Vec3, d: Vec3, #[rest] theta0: f64) -> f64 {
    let e = c - b;
    let n1 = (b - a).cross(&e);
    let n2 = (d - c).cross(&e);
    n1.cross(&(e / e.norm())).dot(&n2).atan2(n1.dot(&n2)) - theta0
}

fn main() -> Result<(), SimError> {
    let mut sys = ParticleSystem::new();
    for (x, z) in [(-1.0, 0.5), (0.0, 0.0), (0.0, 1.0), (1.0, 0.5)] {
        sys.add_particle(0.1, Vec3::new(x, 0.0, z), Vec3::zeros())?;
    }
    let x = sys.positions().to_vec();
    for (i, j) in [(1, 3), (2, 3)] {
        sys.add_force(DampedSpring::new(i, j, (x[i] - x[j]).norm(), 1e3, 1.0))?;
    }
    // theta0 from the initial positions (flat: 0), then a damped spring.
    sys.add_force(Bend::at_rest([0, 1, 2, 3], &x)?.spring(5.0, 0.5))?;
    sys.add_force(Gravity::earth())?;
    (0..3).try_for_each(|i| sys.fix(i))?;
    SymplecticEuler::new().run(&mut sys, 1e-4, 20_000)?;
    let p = sys.positions();
    let sag = bend(p[0], p[1], p[2], p[3], 0.0).abs();
    println!("the flap sags by {sag:.3} rad");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use phasespace::testing::Checker;

    #[test]
    fn bend_derivatives_match_finite_differences() {
        let report = Checker::new(1)
            .check_with(|rng| Bend::new([0, 1, 2, 3], rng.uniform(-3.0, 3.0)))
            .unwrap_or_else(|e| panic!("{e}"));
        println!("{report}"); // states compared, steps and tolerances per quantity
    }
}
