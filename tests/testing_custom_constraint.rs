//! The README's own constraint, end to end: `examples/custom_constraint.rs`
//! (the README's program and test, verbatim) compiled here with its test
//! module, so `bend_derivatives_match_finite_differences` runs the checker
//! on it; the README's Rust blocks are checked to be that file's text; and
//! the flap's sag is compared with the torque balance the example states.

#[allow(dead_code)] // the example's `main` is run by its own binary
#[path = "../examples/custom_constraint.rs"]
mod custom_constraint;

use custom_constraint::{bend, Bend};
use phasespace::prelude::*;
use phasespace::testing::Checker;

/// Every ```rust block of README.md appears verbatim in the example, so
/// the code the README shows is the code compiled and tested here.
#[test]
fn readme_blocks_are_the_example() {
    let readme = include_str!("../README.md");
    let example = include_str!("../examples/custom_constraint.rs");
    let blocks: Vec<&str> = readme
        .split("```rust\n")
        .skip(1)
        .map(|b| b.split("```").next().unwrap_or(""))
        .collect();
    assert_eq!(blocks.len(), 2, "the README's program and its test");
    for b in &blocks {
        assert!(example.contains(b), "README block not in the example:\n{b}");
    }
    // The crate's entry page shows the same program.
    let lib: String = include_str!("../src/lib.rs")
        .lines()
        .filter_map(|l| l.strip_prefix("//!"))
        .map(|l| format!("{}\n", l.strip_prefix(' ').unwrap_or(l)))
        .collect();
    assert!(
        lib.contains(blocks[0]),
        "src/lib.rs's entry example is not the README's program"
    );
}

/// Near-degenerate states only: the checker still compares most of them.
#[test]
fn bend_derivatives_near_degenerate() {
    let r = Checker::new(2)
        .states(512)
        .check_with(|rng| Bend::new([0, 1, 2, 3], rng.uniform(-3.0, 3.0)))
        .unwrap_or_else(|e| panic!("{e}"));
    println!("{r}");
    assert!(
        r.near_degenerate >= 100 && r.checked * 4 >= r.drawn * 3,
        "{r}"
    );
}

/// The flap settles where the bend spring's torque `ks θ` balances the
/// weight's `m g L cos θ` (the hinge is the z axis, the flap's particle
/// 1 m from it): θ solves `5 θ = 0.981 cos θ`, by Newton's method here.
#[test]
fn flap_sags_to_the_torque_balance() -> Result<(), SimError> {
    let (ks, mgl) = (5.0, 0.1 * 9.81 * 1.0);
    let mut theta: f64 = 0.0;
    for _ in 0..50 {
        theta -= (ks * theta - mgl * theta.cos()) / (ks + mgl * theta.sin());
    }
    let mut sys = ParticleSystem::new();
    for x in [
        [-1.0, 0.0, 0.5],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 0.5],
    ] {
        sys.add_particle(0.1, Vec3::from(x), Vec3::zeros())?;
    }
    let x = sys.positions().to_vec();
    for (i, j) in [(1, 3), (2, 3)] {
        sys.add_force(DampedSpring::new(i, j, (x[i] - x[j]).norm(), 1e3, 1.0))?;
    }
    sys.add_force(Bend::at_rest([0, 1, 2, 3], &x)?.spring(ks, 0.5))?;
    sys.add_force(Gravity::earth())?;
    (0..3).try_for_each(|i| sys.fix(i))?;
    SymplecticEuler::new().run(&mut sys, 1e-4, 40_000)?;
    let p = sys.positions();
    let sag = bend(p[0], p[1], p[2], p[3], 0.0).abs();
    // The stiff hinge springs stretch by m g / (2·10³) ≈ 5·10⁻⁴ m: well
    // inside 1 %; the damped swing has decayed to below 10⁻⁵ rad by 4 s.
    assert!(
        (sag - theta).abs() < 0.01 * theta,
        "sag {sag}, torque balance {theta}"
    );
    Ok(())
}
