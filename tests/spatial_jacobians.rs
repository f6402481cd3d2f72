//! Jacobians of the spatial forces, and bad input.
//!
//! Invariant: the blocks `∂fᵢ/∂xⱼ`, `∂fᵢ/∂vⱼ` a spatial force reports in
//! `Stiffness::Exact` mode are the derivatives of the forces it applies:
//! checked against central finite differences of `compute_forces` on
//! small random clouds, for each law, the line-of-centres damping, a
//! one-sided constraint pair and mutual gravity. In `Stiffness::Definite`
//! mode the position Jacobian is negative semi-definite (largest eigenvalue
//! of its symmetric part `≤ 0` up to rounding), as implicit solvers need.

use nalgebra::DMatrix;
use phasespace::prelude::*;
use phasespace::sim::constraint::Distance;
use phasespace::sim::force::{JacobianSink, Stiffness};
use phasespace::sim::spatial::scene::XorShift64Star;
use phasespace::sim::spatial::{
    ConstraintPair, LennardJones, MutualGravity, PairForce, PairLaw, ShortRangeAttraction,
    SoftRepulsion,
};

struct Dense {
    dx: DMatrix<f64>,
    dv: DMatrix<f64>,
}

impl JacobianSink for Dense {
    fn add_block(&mut self, i: usize, j: usize, dfdx: &Matrix3, dfdv: &Matrix3) {
        for a in 0..3 {
            for b in 0..3 {
                self.dx[(3 * i + a, 3 * j + b)] += dfdx[(a, b)];
                self.dv[(3 * i + a, 3 * j + b)] += dfdv[(a, b)];
            }
        }
    }
}

type Matrix3 = nalgebra::Matrix3<f64>;

fn cloud(n: usize, side: f64, seed: u64) -> ParticleSystem {
    let mut rng = XorShift64Star::new(seed);
    let mut sys = ParticleSystem::new();
    let mut u = || rng.uniform();
    for _ in 0..n {
        let x = Vec3::new(u(), u(), u()) * side;
        let v = Vec3::new(u(), u(), u()) - Vec3::repeat(0.5);
        sys.add_particle(0.5 + u(), x, v).unwrap();
    }
    sys
}

fn forces_at(sys: &mut ParticleSystem) -> Vec<f64> {
    sys.compute_forces().unwrap();
    sys.force_accumulators()
        .iter()
        .flat_map(|f| [f.x, f.y, f.z])
        .collect()
}

/// Compare the reported Jacobian with central differences (step `h`).
fn check(mut sys: ParticleSystem, what: &str) {
    let n = sys.len();
    let mut jac = Dense {
        dx: DMatrix::zeros(3 * n, 3 * n),
        dv: DMatrix::zeros(3 * n, 3 * n),
    };
    sys.add_force_jacobians(Stiffness::Exact, &mut jac);
    let h = 1e-7;
    let mut worst: f64 = 0.0;
    let scale = jac.dx.amax().max(jac.dv.amax()).max(1e-12);
    for j in 0..n {
        for c in 0..3 {
            for velocity in [false, true] {
                let base = if velocity {
                    sys.velocities()[j]
                } else {
                    sys.positions()[j]
                };
                let mut at = |s: f64| {
                    let mut p = base;
                    p[c] += s;
                    if velocity {
                        sys.set_velocity(j, p).unwrap();
                    } else {
                        sys.set_position(j, p).unwrap();
                    }
                    forces_at(&mut sys)
                };
                let (plus, minus) = (at(h), at(-h));
                at(0.0);
                let m = if velocity { &jac.dv } else { &jac.dx };
                for i in 0..3 * n {
                    let fd = (plus[i] - minus[i]) / (2.0 * h);
                    worst = worst.max((fd - m[(i, 3 * j + c)]).abs());
                }
            }
        }
    }
    assert!(
        worst <= 2e-5 * scale,
        "{what}: max |J − FD| = {worst:e}, scale {scale:e}"
    );

    let mut definite = Dense {
        dx: DMatrix::zeros(3 * n, 3 * n),
        dv: DMatrix::zeros(3 * n, 3 * n),
    };
    sys.add_force_jacobians(Stiffness::Definite, &mut definite);
    let sym = (&definite.dx + definite.dx.transpose()) * 0.5;
    let top = sym.symmetric_eigenvalues().max();
    assert!(
        top <= 1e-10 * scale,
        "{what}: Definite ∂f/∂x has eigenvalue {top:e}"
    );
}

fn with<F: Force>(mut sys: ParticleSystem, force: F) -> ParticleSystem {
    sys.add_force(force).unwrap();
    sys
}

#[test]
fn pair_force_jacobians_match_finite_differences() {
    let law = SoftRepulsion::new(30.0, 0.3)
        .unwrap()
        .and(ShortRangeAttraction::new(0.2, 0.45).unwrap());
    check(
        with(cloud(14, 0.6, 1), PairForce::new(law).with_damping(0.7)),
        "repulsion + attraction + damping",
    );
    check(
        with(
            cloud(14, 0.8, 2),
            PairForce::new(LennardJones::new(0.01, 0.15, 0.4).unwrap()),
        ),
        "Lennard-Jones",
    );
    let barrier = ConstraintPair::new(
        Distance {
            particles: [0, 0],
            r: 0.3,
        },
        40.0,
        0.3,
        0.35,
    )
    .one_sided();
    check(
        with(cloud(14, 0.6, 3), PairForce::new(barrier)),
        "one-sided distance pair",
    );
    check(
        with(cloud(10, 1.0, 4), MutualGravity::new(0.3, 0.05).unwrap()),
        "mutual gravity",
    );
}

#[test]
fn subsets_act_only_on_their_particles() {
    let mut sys = cloud(200, 1.0, 5);
    let subset: Vec<usize> = (0..200).step_by(2).collect();
    sys.add_force(PairForce::new(ShortRangeAttraction::new(1.0, 0.3).unwrap()).on(subset))
        .unwrap();
    sys.compute_forces().unwrap();
    let f = sys.force_accumulators();
    assert!(f.iter().skip(1).step_by(2).all(|f| *f == Vec3::zeros()));
    assert!(f.iter().step_by(2).any(|f| f.norm() > 0.0));
}

#[test]
fn bad_input_is_refused_with_a_typed_error() {
    let mut sys = cloud(10, 1.0, 6);
    let e = SoftRepulsion::new(1.0, -0.5).unwrap_err();
    assert!(
        matches!(
            e,
            SimError::InvalidParameter {
                parameter: "cutoff",
                ..
            }
        ),
        "{e}"
    );
    assert!(LennardJones::new(1.0, 0.0, 2.5).is_err());
    let law = ShortRangeAttraction::new(1.0, 0.3).unwrap();
    let e = sys
        .add_force(PairForce::new(law).on(vec![1, 2, 1]))
        .unwrap_err();
    assert!(
        matches!(e, SimError::RepeatedParticle { particle: 1, .. }),
        "{e}"
    );
    let e = sys
        .add_force(PairForce::new(law).on(vec![3, 99]))
        .unwrap_err();
    assert!(
        matches!(e, SimError::ParticleOutOfRange { index: 99, .. }),
        "{e}"
    );
    assert!(sys
        .add_force(PairForce::new(law).with_damping(f64::NAN))
        .is_err());
    let bad = ConstraintPair::new(
        Distance {
            particles: [0, 0],
            r: f64::NAN,
        },
        1.0,
        0.0,
        1.0,
    );
    assert!(sys.add_force(PairForce::new(bad)).is_err());
    assert!(MutualGravity::new(-1.0, 0.0).is_err());
    // Two particles at the same place under a law singular there: the
    // evaluation is refused, naming the law, and the state is kept.
    let mut sys = ParticleSystem::new();
    sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
    sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
    sys.add_force(PairForce::new(SoftRepulsion::new(1.0, 0.1).unwrap()))
        .unwrap();
    let e = sys.compute_forces().unwrap_err();
    assert!(
        matches!(
            e,
            SimError::SingularForce {
                force: "soft repulsion",
                ..
            }
        ),
        "{e}"
    );
    let _ = law.cutoff();
}
