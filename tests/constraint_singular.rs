//! A behaviour function evaluated at a singular point never puts NaN into
//! the state: a distance spring between coincident particles makes
//! `(a − b)/|a − b| = 0/0`, and the step is refused with
//! `SimError::SingularForce` naming the function, its particles and the
//! time, the state left as it was.

use phasespace::prelude::*;
use phasespace::sim::constraint::Distance;

#[test]
fn stepping_a_singular_distance_spring_is_refused_and_keeps_the_state() {
    let mut sys = ParticleSystem::new();
    let p = Vec3::new(0.5, -1.0, 2.0);
    let a = sys.add_particle(1.0, p, Vec3::zeros()).unwrap();
    let b = sys.add_particle(2.0, p, Vec3::new(0.0, 1.0, 0.0)).unwrap();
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
