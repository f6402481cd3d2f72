//! A behaviour function evaluated at a singular point never puts NaN into
//! the state: a distance spring between coincident particles makes
//! `(a − b)/|a − b| = 0/0`, and the step is refused with
//! `SimError::SingularForce` naming the function, its particles and the
//! time, the state left as it was. So is a spring whose squared length is
//! below the normal range, where the force program's `1/|l|²` overflows.

use phasespace::prelude::*;
use phasespace::sim::constraint::Distance;

#[test]
fn stepping_a_singular_distance_spring_is_refused_and_keeps_the_state() {
    refused_at(Vec3::new(0.5, -1.0, 2.0), Vec3::zeros());
}

/// The force program divides by `|l|²` (as the hand-written spring kernel
/// does): below `|l|² ≈ 2.2·10⁻³⁰⁸` that overflows, and the step is refused
/// as at `|l| = 0`, not taken with an infinite force.
#[test]
fn a_distance_spring_below_the_normal_range_of_its_squared_length_is_refused() {
    // Near the origin, where 1e-160 is representable as an offset.
    refused_at(Vec3::zeros(), Vec3::new(1e-160, 0.0, 0.0));
}

/// A distance spring between particles at `p` and `p + offset`, stepped
/// once: refused with `SingularForce`, the state unchanged.
fn refused_at(p: Vec3, offset: Vec3) {
    let mut sys = ParticleSystem::new();
    assert!(
        offset == Vec3::zeros() || p + offset != p,
        "the offset is lost"
    );
    let a = sys.add_particle(1.0, p, Vec3::zeros()).unwrap();
    let b = sys
        .add_particle(2.0, p + offset, Vec3::new(0.0, 1.0, 0.0))
        .unwrap();
    sys.add_force(
        Distance {
            particles: [a, b],
            r: 0.3,
        }
        .spring(10.0, 0.5),
    )
    .unwrap();
    let before: Vec<Vec3> = sys.positions().to_vec();
    let vbefore: Vec<Vec3> = sys.velocities().to_vec();
    let t0 = sys.time();
    let mut integrator = SymplecticEuler::new();
    let err = integrator.step(&mut sys, 0.01).unwrap_err();
    match err {
        SimError::SingularForce {
            force,
            particles,
            time,
            ..
        } => {
            assert_eq!(force, "distance");
            assert_eq!(particles, vec![a, b]);
            assert_eq!(time, t0);
        }
        other => panic!("expected SingularForce, got {other:?}"),
    }
    assert_eq!(sys.positions(), &before[..]);
    assert_eq!(sys.velocities(), &vbefore[..]);
    assert_eq!(sys.time(), t0);
}
