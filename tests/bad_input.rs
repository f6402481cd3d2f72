//! Every bad input gets its typed error naming the culprit, and a step that
//! would blow up leaves the previous state intact.

use phasespace::prelude::*;
use phasespace::sim::control::Fixed;

fn two() -> ParticleSystem {
    let mut sys = ParticleSystem::new();
    sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
    sys.add_particle(1.0, Vec3::x(), Vec3::zeros()).unwrap();
    sys
}

#[test]
fn negative_zero_and_non_finite_masses_are_refused() {
    let mut sys = two();
    for m in [-1.0, 0.0, f64::NAN, f64::INFINITY] {
        let err = sys
            .add_particle(m, Vec3::zeros(), Vec3::zeros())
            .unwrap_err();
        assert!(
            matches!(err, SimError::InvalidMass { particle: 2, mass } if mass.to_bits() == m.to_bits()),
            "{err}"
        );
    }
    assert!(matches!(
        sys.set_mass(1, -2.0),
        Err(SimError::InvalidMass { particle: 1, .. })
    ));
    assert_eq!(sys.len(), 2, "nothing was added");
}

#[test]
fn non_finite_positions_and_velocities_are_refused() {
    let mut sys = two();
    let err = sys
        .add_particle(1.0, Vec3::new(0.0, f64::NAN, 0.0), Vec3::zeros())
        .unwrap_err();
    assert!(
        matches!(
            err,
            SimError::NonFiniteState {
                particle: 2,
                quantity: "position",
                ..
            }
        ),
        "{err}"
    );
    let err = sys
        .add_particle(1.0, Vec3::zeros(), Vec3::new(f64::INFINITY, 0.0, 0.0))
        .unwrap_err();
    assert!(
        matches!(
            err,
            SimError::NonFiniteState {
                quantity: "velocity",
                ..
            }
        ),
        "{err}"
    );
    let err = sys
        .set_position(1, Vec3::new(f64::NAN, 0.0, 0.0))
        .unwrap_err();
    assert!(
        matches!(err, SimError::NonFiniteState { particle: 1, .. }),
        "{err}"
    );
    let mut y = vec![0.0; sys.dims()];
    sys.get_state(&mut y).unwrap();
    y[10] = f64::NAN; // particle 1, velocity y
    let err = sys.set_state(&y).unwrap_err();
    assert!(
        matches!(
            err,
            SimError::NonFiniteState {
                particle: 1,
                quantity: "velocity",
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(sys.positions()[1], Vec3::x(), "state untouched");
}

#[test]
fn non_finite_force_parameters_are_refused() {
    let mut sys = two();
    let err = sys
        .add_force(DampedSpring::new(0, 1, 1.0, f64::NAN, 0.0))
        .unwrap_err();
    assert!(
        matches!(
            err,
            SimError::InvalidParameter {
                owner: "spring",
                parameter: "ks",
                ..
            }
        ),
        "{err}"
    );
    let err = sys
        .add_force(Gravity::new(Vec3::new(0.0, f64::INFINITY, 0.0)))
        .unwrap_err();
    assert!(
        matches!(
            err,
            SimError::InvalidParameter {
                owner: "gravity",
                ..
            }
        ),
        "{err}"
    );
    let err = sys.add_force(Drag::new(-0.1)).unwrap_err();
    assert!(
        matches!(err, SimError::InvalidParameter { owner: "drag", .. }),
        "{err}"
    );
    let err = sys
        .add_force(MouseSpring::new(0, Vec3::new(f64::NAN, 0.0, 0.0), 1.0, 0.1))
        .unwrap_err();
    assert!(
        matches!(
            err,
            SimError::InvalidParameter {
                owner: "mouse spring",
                parameter: "target",
                ..
            }
        ),
        "{err}"
    );
    assert!(sys.forces().is_empty());
}

#[test]
fn bad_step_sizes_are_refused() {
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        for name in phasespace::integrate::NAMES {
            let mut sys = two();
            let mut integrator = phasespace::integrate::by_name(name).unwrap();
            let err = integrator.step(&mut sys, dt).unwrap_err();
            assert!(matches!(err, SimError::InvalidStep { .. }), "{name}: {err}");
        }
    }
}

#[test]
fn particle_indices_out_of_range_are_refused() {
    let mut sys = two();
    let err = sys
        .add_force(DampedSpring::new(0, 7, 1.0, 1.0, 0.0))
        .unwrap_err();
    assert_eq!(
        err,
        SimError::ParticleOutOfRange {
            owner: "spring",
            index: 7,
            len: 2
        }
    );
    let err = sys.add_force(ParticleDrag::new(2, 0.1)).unwrap_err();
    assert!(
        matches!(err, SimError::ParticleOutOfRange { index: 2, .. }),
        "{err}"
    );
    let err = sys.control(5, Fixed::new(Vec3::zeros())).unwrap_err();
    assert!(
        matches!(
            err,
            SimError::ParticleOutOfRange {
                owner: "fixed",
                index: 5,
                ..
            }
        ),
        "{err}"
    );
    assert!(matches!(
        sys.set_velocity(9, Vec3::zeros()),
        Err(SimError::ParticleOutOfRange { .. })
    ));
}

#[test]
fn a_negative_rest_length_is_refused() {
    let mut sys = two();
    let err = sys
        .add_force(DampedSpring::new(0, 1, -0.5, 1.0, 0.0))
        .unwrap_err();
    assert!(
        matches!(err, SimError::InvalidParameter { owner: "spring", parameter: "rest length", value, .. } if value == -0.5),
        "{err}"
    );
}

#[test]
fn wrong_state_lengths_are_refused() {
    let mut sys = two();
    let mut short = vec![0.0; 5];
    assert_eq!(
        sys.get_state(&mut short),
        Err(SimError::StateLength {
            expected: 12,
            found: 5
        })
    );
    assert!(matches!(
        sys.derivative(&mut short),
        Err(SimError::StateLength { .. })
    ));
}

#[test]
fn a_singular_force_is_refused_and_names_the_force() {
    // Two coincident particles: the spring's direction l/|l| is 0/0.
    let mut sys = ParticleSystem::new();
    sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
    sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
    sys.add_force(Gravity::earth()).unwrap();
    sys.add_force(DampedSpring::new(0, 1, 0.5, 10.0, 0.1))
        .unwrap();
    for name in phasespace::integrate::NAMES {
        let mut s = sys.clone();
        let err = phasespace::integrate::by_name(name)
            .unwrap()
            .step(&mut s, 1e-3)
            .unwrap_err();
        // The error names the force, its particles, and the time of the
        // evaluation that failed: the step's start, or a later stage
        // (implicit methods evaluate at the end of the step).
        match err {
            SimError::SingularForce {
                force,
                particles,
                time,
                ..
            } => {
                assert_eq!((force, particles), ("spring", vec![0, 1]), "{name}");
                assert!((0.0..=1e-3).contains(&time), "{name}: time {time}");
            }
            other => panic!("{name}: {other}"),
        }
        assert_eq!(s.positions(), sys.positions());
        assert_eq!(s.time(), 0.0);
    }
}

#[test]
fn a_blown_up_step_is_refused_and_keeps_the_last_finite_state() {
    // A huge spring constant and step: the state overflows to infinity
    // within a few explicit Euler steps.
    let mut sys = ParticleSystem::new();
    sys.add_particle(1e-300, Vec3::zeros(), Vec3::zeros())
        .unwrap();
    sys.add_particle(1e-300, Vec3::new(1.0, 0.0, 0.0), Vec3::zeros())
        .unwrap();
    sys.add_force(DampedSpring::new(0, 1, 0.5, 1e300, 0.0))
        .unwrap();
    // Implicit methods are unconditionally stable: they may go on without
    // error, but must then stay finite.
    let implicit = ["backward-euler", "implicit-midpoint"];
    for name in phasespace::integrate::NAMES {
        let mut s = sys.clone();
        let mut integrator = phasespace::integrate::by_name(name).unwrap();
        let mut last = (s.positions().to_vec(), s.velocities().to_vec(), s.time());
        let mut outcome = None;
        for _ in 0..100 {
            match integrator.step(&mut s, 1.0) {
                Ok(()) => last = (s.positions().to_vec(), s.velocities().to_vec(), s.time()),
                Err(e) => {
                    outcome = Some(e);
                    break;
                }
            }
        }
        let Some(err) = outcome else {
            assert!(
                implicit.contains(name),
                "{name}: an explicit method never blew up"
            );
            assert!(
                s.positions()
                    .iter()
                    .all(|p| p.iter().all(|e| e.is_finite())),
                "{name}"
            );
            continue;
        };
        assert!(
            matches!(
                err,
                SimError::NonFiniteStep { .. } | SimError::SingularForce { .. }
            ),
            "{name}: {err}"
        );
        if let SimError::NonFiniteStep { time, particle, .. } = err {
            assert_eq!(
                time, last.2,
                "{name}: the error names the step's start time"
            );
            assert!(particle < 2);
        }
        assert_eq!(s.positions(), &last.0[..], "{name}: positions kept");
        assert_eq!(s.velocities(), &last.1[..], "{name}: velocities kept");
        assert_eq!(s.time(), last.2);
        assert!(s
            .positions()
            .iter()
            .all(|p| p.iter().all(|e| e.is_finite())));
    }
}
