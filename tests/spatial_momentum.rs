//! Pair forces conserve momentum; pair laws match independent references.
//!
//! Invariant: every pair force of an isolated system is equal and opposite
//! (`f_b = −f_a`), so the total momentum `P = Σ mᵢ vᵢ` is constant: each
//! step changes it only by the rounding of the sums. Checked over 300
//! steps of the `cloud-2000` scene (soft repulsion + cohesion + damping),
//! of a cloud under shifted-force Lennard-Jones, one-sided distance
//! constraints as pair barriers, and mutual gravity, with the change of
//! `P` relative to `Σ mᵢ |vᵢ|` (the scale of the momenta being summed).
//!
//! References: the one-sided `Distance` pair (`C = |a − b| − r`, eq. 2)
//! is the same law as `SoftRepulsion(k = ks, R = r)`; two-body gravity is
//! `G m₁ m₂ / r²`.

use phasespace::prelude::*;
use phasespace::sim::constraint::Distance;
use phasespace::sim::spatial::scene::{Cloud, XorShift64Star, DT};
use phasespace::sim::spatial::{
    ConstraintPair, LennardJones, MutualGravity, PairForce, SoftRepulsion,
};

/// Step `sys` `steps` times with symplectic Euler and return the largest
/// `|P(t) − P(0)| / Σ mᵢ |vᵢ(0)|` seen.
fn momentum_drift(sys: &mut ParticleSystem, steps: usize, dt: f64) -> f64 {
    let p0 = sys.momentum();
    let scale: f64 = sys
        .masses()
        .iter()
        .zip(sys.velocities())
        .map(|(m, v)| m * v.norm())
        .sum();
    let mut integrator = SymplecticEuler::new();
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        integrator.step(sys, dt).expect("stable");
        worst = worst.max((sys.momentum() - p0).norm() / scale);
    }
    worst
}

#[test]
fn cloud_with_pair_forces_conserves_momentum() {
    let mut sys = Cloud::new(2000).system().unwrap();
    let drift = momentum_drift(&mut sys, 300, DT);
    assert!(drift < 1e-12, "relative momentum drift {drift:e}");
    // The cloud did interact: its kinetic energy changed.
    let ke0: f64 = Cloud::new(2000)
        .state()
        .1
        .iter()
        .map(|v| 0.5e-3 * v.norm_squared())
        .sum();
    assert!((sys.energy().kinetic - ke0).abs() > 1e-3 * ke0);
}

/// A cloud of `n` unit masses with random velocities, on a jittered
/// lattice of spacing `a`.
fn lattice(n: usize, a: f64, seed: u64) -> ParticleSystem {
    let mut rng = XorShift64Star::new(seed);
    let side = (n as f64).cbrt().ceil() as usize;
    let mut sys = ParticleSystem::new();
    for i in 0..n {
        let site = Vec3::new(
            (i % side) as f64,
            ((i / side) % side) as f64,
            (i / (side * side)) as f64,
        );
        let jitter =
            Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 0.3 - Vec3::repeat(0.15);
        let v = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) - Vec3::repeat(0.5);
        sys.add_particle(1.0 + rng.uniform(), (site + jitter) * a, v * 0.1)
            .unwrap();
    }
    sys
}

#[test]
fn lennard_jones_and_constraint_barriers_conserve_momentum() {
    let mut sys = lattice(1000, 1.0, 3);
    sys.add_force(PairForce::new(LennardJones::new(0.05, 0.9, 2.5).unwrap()))
        .unwrap();
    let drift = momentum_drift(&mut sys, 300, 1e-3);
    assert!(
        drift < 1e-12,
        "Lennard-Jones: relative momentum drift {drift:e}"
    );

    let mut sys = lattice(1000, 1.0, 4);
    let barrier = ConstraintPair::new(
        Distance {
            particles: [0, 0],
            r: 0.95,
        },
        50.0,
        0.5,
        1.0,
    )
    .one_sided();
    sys.add_force(PairForce::new(barrier)).unwrap();
    let drift = momentum_drift(&mut sys, 300, 1e-3);
    assert!(
        drift < 1e-12,
        "distance barrier: relative momentum drift {drift:e}"
    );
}

#[test]
fn mutual_gravity_conserves_momentum() {
    let mut sys = lattice(300, 1.0, 5);
    sys.add_force(MutualGravity::new(0.01, 0.1).unwrap())
        .unwrap();
    let drift = momentum_drift(&mut sys, 300, 1e-3);
    assert!(drift < 1e-12, "gravity: relative momentum drift {drift:e}");
}

#[test]
fn one_sided_distance_pair_is_soft_repulsion() {
    let (ks, r) = (40.0, 0.3);
    let build = |barrier: bool| {
        let mut sys = lattice(400, 0.25, 9);
        if barrier {
            let c = ConstraintPair::new(
                Distance {
                    particles: [0, 0],
                    r,
                },
                ks,
                0.0,
                0.5,
            )
            .one_sided();
            sys.add_force(PairForce::new(c)).unwrap();
        } else {
            sys.add_force(PairForce::new(SoftRepulsion::new(ks, r).unwrap()))
                .unwrap();
        }
        sys.compute_forces().unwrap();
        sys
    };
    let (a, b) = (build(true), build(false));
    let scale = b
        .force_accumulators()
        .iter()
        .map(|f| f.norm())
        .fold(0.0, f64::max);
    assert!(scale > 1.0, "the particles overlap");
    for (fa, fb) in a.force_accumulators().iter().zip(b.force_accumulators()) {
        assert!((fa - fb).norm() <= 1e-12 * scale, "{fa} vs {fb}");
    }
    let (ea, eb) = (a.energy().elastic, b.energy().elastic);
    assert!(
        (ea - eb).abs() <= 1e-12 * eb.abs() && eb > 0.0,
        "energies {ea} vs {eb}"
    );
}

#[test]
fn two_body_gravity_is_newtons_law() {
    let mut sys = ParticleSystem::new();
    let (m1, m2, g, r) = (2.0, 5.0, 0.7, 1.3);
    sys.add_particle(m1, Vec3::new(0.2, -0.1, 0.4), Vec3::zeros())
        .unwrap();
    sys.add_particle(m2, Vec3::new(0.2, -0.1 + r, 0.4), Vec3::zeros())
        .unwrap();
    sys.add_force(MutualGravity::new(g, 0.0).unwrap()).unwrap();
    sys.compute_forces().unwrap();
    let f = sys.force_accumulators();
    let expected = g * m1 * m2 / (r * r);
    assert!(
        (f[0].y - expected).abs() < 1e-14 * expected
            && (f[1].y + expected).abs() < 1e-14 * expected
    );
    let u = sys.energy().gravitational;
    assert!((u + g * m1 * m2 / r).abs() < 1e-14 * expected);
}
