//! The runtime refuses bad systems when they are built, and names the
//! culprit when a run fails.
//!
//! Each test is a reproducer that failed before its fix: a subnormal mass
//! (whose inverse is infinite) was accepted; a spring from a particle to
//! itself, or a distance on `[1, 1]`, failed only at the first step; a
//! second controller silently replaced the first; a pair-force
//! singularity named no particle (`particles []`); an energy force did not
//! say which of `C`, `J`, `Ċ` was not finite; plain Euler's overflow read
//! as a singular force at `t = 7.19999999999999`; 602,800 coincident
//! particles made one evaluation of a pair force take minutes.

use phasespace::prelude::*;
use phasespace::sim::constraint::Distance;
use phasespace::sim::spatial::{PairForce, SoftRepulsion, PAIR_TESTS_FLOOR};
use phasespace::sim::{Secs, Singularity, MIN_MASS};

/// `1/m` is finite exactly from [`MIN_MASS`] up: every subnormal mass and
/// the normal masses just below the bound are refused, naming the
/// particle and the value; `MIN_MASS` itself is accepted.
#[test]
fn a_mass_whose_inverse_is_not_finite_is_refused() {
    assert!((1.0 / MIN_MASS).is_finite());
    let below = f64::from_bits(MIN_MASS.to_bits() - 1);
    assert!((1.0 / below).is_infinite(), "MIN_MASS is the bound");
    let mut sys = ParticleSystem::new();
    sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
    for m in [5e-324, f64::MIN_POSITIVE / 8.0, below] {
        let err = sys
            .add_particle(m, Vec3::zeros(), Vec3::zeros())
            .unwrap_err();
        assert!(
            matches!(err, SimError::InvalidMass { particle: 1, mass } if mass == m),
            "{err}"
        );
        assert!(err.to_string().contains("particle 1"), "{err}");
        let err = sys.set_mass(0, m).unwrap_err();
        assert!(matches!(err, SimError::InvalidMass { particle: 0, .. }));
    }
    assert_eq!(sys.len(), 1);
    assert_eq!(sys.masses()[0], 1.0, "set_mass refused: mass kept");
    sys.add_particle(MIN_MASS, Vec3::zeros(), Vec3::zeros())
        .unwrap();
    assert!(sys.inverse_masses()[1].is_finite());
}

fn line(n: usize) -> ParticleSystem {
    let mut sys = ParticleSystem::new();
    for i in 0..n {
        sys.add_particle(1.0, Vec3::new(i as f64, 0.0, 0.0), Vec3::zeros())
            .unwrap();
    }
    sys
}

/// A force that lists one particle twice is refused when added, naming
/// the force and the particle; nothing is added.
#[test]
fn a_force_on_one_particle_twice_is_refused_when_added() {
    let mut sys = line(3);
    let err = sys
        .add_force(DampedSpring::new(0, 0, 1.0, 10.0, 0.0))
        .unwrap_err();
    assert_eq!(
        err,
        SimError::RepeatedParticle {
            force: "spring",
            particle: 0
        }
    );
    let err = sys
        .add_force(
            Distance {
                particles: [1, 1],
                r: 0.5,
            }
            .spring(10.0, 0.0),
        )
        .unwrap_err();
    assert_eq!(
        err,
        SimError::RepeatedParticle {
            force: "distance",
            particle: 1
        }
    );
    let law = SoftRepulsion::new(1.0, 0.1).unwrap();
    let err = sys
        .add_force(PairForce::new(law).on(vec![2, 0, 2]))
        .unwrap_err();
    assert!(
        matches!(err, SimError::RepeatedParticle { particle: 2, .. }),
        "{err}"
    );
    assert!(sys.forces().is_empty(), "nothing was added");
    // Distinct particles are fine.
    sys.add_force(DampedSpring::new(0, 1, 1.0, 10.0, 0.0))
        .unwrap();
    sys.compute_forces().unwrap();
}

/// A particle has one controller: a second `Fixed`, or a motor on a fixed
/// particle, is refused naming the particle and both controllers; the
/// first controller stays in charge. After `release` a new one is taken.
#[test]
fn a_second_controller_on_one_particle_is_refused() {
    let mut sys = line(2);
    sys.fix(0).unwrap();
    let err = sys.fix(0).unwrap_err();
    assert_eq!(
        err,
        SimError::AlreadyControlled {
            particle: 0,
            existing: "fixed",
            controller: "fixed"
        }
    );
    let motor = CircleMotor::new(Vec3::zeros(), 0.5, 1.0, 0.0);
    let err = sys.control(0, motor).unwrap_err();
    assert!(
        matches!(err, SimError::AlreadyControlled { particle: 0, existing: "fixed", controller } if controller != "fixed"),
        "{err}"
    );
    assert_eq!(sys.controls().count(), 1);
    assert_eq!(sys.positions()[0], Vec3::zeros(), "still fixed in place");
    assert!(sys.release(0));
    sys.control(0, motor).unwrap();
    assert_eq!(sys.controls().count(), 1);
}

/// A pair-force singularity names the pair, the law and the distance:
/// particles 2 and 4 of five share a point (soft repulsion divides by the
/// distance); the others are apart.
#[test]
fn a_pair_force_singularity_names_the_pair_and_its_distance() {
    let mut sys = ParticleSystem::new();
    for x in [0.0, 0.3, 0.6, 0.9, 0.6] {
        sys.add_particle(1.0, Vec3::new(x, 0.0, 0.0), Vec3::zeros())
            .unwrap();
    }
    sys.add_force(PairForce::new(SoftRepulsion::new(1.0, 0.1).unwrap()))
        .unwrap();
    let err = sys.compute_forces().unwrap_err();
    match &err {
        SimError::SingularForce {
            force,
            particles,
            detail,
            ..
        } => {
            assert_eq!(*force, "soft repulsion");
            assert_eq!(particles, &vec![2, 4]);
            assert_eq!(*detail, Singularity::Pair { distance: 0.0 });
        }
        other => panic!("{other}"),
    }
    let message = err.to_string();
    assert!(
        message.contains("[2, 4]") && message.contains("0e0 m apart"),
        "{message}"
    );
}

/// An energy force says which quantity of its behaviour function is not
/// finite: for a distance between coincident particles `C = −r` is
/// finite and `J = (a − b)/|a − b|` is not.
#[test]
fn an_energy_force_singularity_names_the_quantity() {
    let mut sys = ParticleSystem::new();
    for _ in 0..2 {
        sys.add_particle(1.0, Vec3::new(0.5, 0.5, 0.5), Vec3::zeros())
            .unwrap();
    }
    sys.add_force(
        Distance {
            particles: [0, 1],
            r: 0.3,
        }
        .spring(10.0, 0.5),
    )
    .unwrap();
    let err = sys.compute_forces().unwrap_err();
    assert!(
        matches!(
            &err,
            SimError::SingularForce {
                force: "distance",
                detail: Singularity::Quantity("J"),
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("J is not finite"), "{err}");
}

/// Explicit Euler on an undamped spring grows without bound; its failure
/// reads as a blow-up (an overflowing force, or a non-finite step), with
/// the time rounded to 10 significant digits, not as a singular law at
/// `t = 7.19999999999999`. The system keeps its last finite state.
#[test]
fn plain_eulers_overflow_is_reported_as_a_blow_up() {
    let mut sys = ParticleSystem::new();
    sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
    sys.add_particle(1.0, Vec3::new(1.5, 0.0, 0.0), Vec3::zeros())
        .unwrap();
    sys.fix(0).unwrap();
    sys.add_force(DampedSpring::new(0, 1, 1.0, 1e4, 0.0))
        .unwrap();
    let mut euler = Euler::new();
    let mut steps = 0;
    let err = loop {
        match euler.step(&mut sys, 0.1) {
            Ok(()) => steps += 1,
            Err(e) => break e,
        }
        assert!(steps < 100_000, "never blew up");
    };
    let message = err.to_string();
    assert!(message.contains("blow-up"), "{message}");
    assert!(
        matches!(
            err,
            SimError::SingularForce {
                detail: Singularity::Overflow { .. },
                ..
            } | SimError::NonFiniteStep { .. }
        ),
        "{err:?}"
    );
    assert!(
        !message.contains("9999") && !message.contains("0000001"),
        "{message}"
    );
    assert!(sys.positions()[1].iter().all(|e| e.is_finite()));
    assert!((sys.time() - 0.1 * steps as f64).abs() < 1e-9);
}

/// Times in messages: 10 significant digits, shortest form.
#[test]
fn times_in_messages_are_rounded_to_ten_digits() {
    assert_eq!(Secs(7.19999999999999).to_string(), "7.2");
    assert_eq!(Secs(0.1 + 0.2).to_string(), "0.3");
    assert_eq!(Secs(1.234567891234).to_string(), "1.234567891");
    assert_eq!(Secs(0.0).to_string(), "0");
    assert_eq!(Secs(2.5e-7).to_string(), "2.5e-7");
    assert_eq!(Secs(f64::NAN).to_string(), "NaN");
}

/// 602,800 coincident particles under a pair force: the grid's search
/// would test `n (n − 1)/2 ≈ 1.8·10¹¹` pairs (minutes); the evaluation is
/// refused at once with `CrowdedGrid`, naming the count and the cell. The
/// same scene spread out on a lattice (one particle per cell) runs.
#[test]
fn a_crowded_grid_is_refused_with_its_count() {
    let n = 602_800;
    let mut sys = ParticleSystem::new();
    for _ in 0..n {
        sys.add_particle(1.0, Vec3::new(0.25, 0.5, 0.75), Vec3::zeros())
            .unwrap();
    }
    sys.add_force(PairForce::new(SoftRepulsion::new(1.0, 0.1).unwrap()))
        .unwrap();
    let err = sys.compute_forces().unwrap_err();
    let pairs = (n as u64) * (n as u64 - 1) / 2;
    match err {
        SimError::CrowdedGrid {
            force,
            tests,
            budget,
            occupancy,
            ..
        } => {
            assert_eq!(force, "soft repulsion");
            assert_eq!(tests, pairs);
            assert_eq!(occupancy, n);
            assert!(budget < tests && budget >= PAIR_TESTS_FLOOR);
        }
        other => panic!("{other}"),
    }
    assert!(sys.positions().iter().all(|x| x.x == 0.25), "state kept");
    // Spread on a lattice of 0.2 m (twice the cutoff): no pair, no refusal.
    let side = 85; // 85³ = 614,125 ≥ n
    for i in 0..n {
        let (a, b, c) = (i % side, (i / side) % side, i / (side * side));
        let x = Vec3::new(a as f64, b as f64, c as f64) * 0.2;
        sys.set_position(i, x).unwrap();
    }
    sys.compute_forces().unwrap();
    assert!(sys.force_accumulators().iter().all(|f| *f == Vec3::zeros()));
}

/// A crowd below the budget's floor still runs: 2,000 particles in one
/// cell are `≈ 2·10⁶` tests.
#[test]
fn a_small_crowd_runs() {
    let mut sys = ParticleSystem::new();
    for i in 0..2000 {
        let x = Vec3::new(
            1e-3 * (i % 10) as f64,
            1e-3 * (i / 10 % 10) as f64,
            1e-3 * (i / 100) as f64,
        );
        sys.add_particle(1.0, x, Vec3::zeros()).unwrap();
    }
    sys.add_force(PairForce::new(SoftRepulsion::new(1.0, 0.1).unwrap()))
        .unwrap();
    sys.compute_forces().unwrap();
    let total: Vec3 = sys.force_accumulators().iter().sum();
    assert!(total.norm() < 1e-9, "momentum: {total}");
}
