//! Controlled particles (reference §5): a motor's particle follows its path
//! exactly, with the path's velocity, and a damped spring attached to it
//! sees that velocity (the notes' "subtle point").

use phasespace::prelude::*;
use phasespace::sim::control::Kinematics;

fn motor() -> CircleMotor {
    CircleMotor::new(Vec3::new(1.0, 2.0, 0.0), 0.5, 3.0, 0.25)
}

fn path(t: f64) -> Kinematics {
    let m = motor();
    let th = 0.25 + 3.0 * t;
    Kinematics {
        x: Vec3::new(1.0 + 0.5 * th.cos(), 2.0 + 0.5 * th.sin(), 0.0),
        v: Vec3::new(-1.5 * th.sin(), 1.5 * th.cos(), 0.0),
        a: -(m.at(t).x - m.center) * 9.0,
    }
}

#[test]
fn a_motor_follows_its_circle_exactly_under_every_integrator() {
    for name in phasespace::integrate::NAMES {
        let mut sys = ParticleSystem::new();
        let m = sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
        let free = sys
            .add_particle(0.2, Vec3::new(1.0, 1.0, 0.0), Vec3::zeros())
            .unwrap();
        sys.control(m, motor()).unwrap();
        sys.add_force(DampedSpring::new(m, free, 0.7, 30.0, 0.5))
            .unwrap();
        sys.add_force(Gravity::earth()).unwrap();
        let mut integrator = phasespace::integrate::by_name(name).unwrap();
        for step in 1..=500 {
            integrator.step(&mut sys, 2e-3).unwrap();
            let t = step as f64 * 2e-3;
            let want = path(t);
            let (x, v) = (sys.positions()[m], sys.velocities()[m]);
            assert!(
                (x - want.x).norm() < 1e-13,
                "{name}: position off the path at t = {t}"
            );
            assert!(
                (v - want.v).norm() < 1e-13,
                "{name}: velocity is not the path's at t = {t}"
            );
        }
    }
}

#[test]
fn a_damped_spring_from_a_motor_sees_the_motor_velocity() {
    let mut sys = ParticleSystem::new();
    let m = sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
    let free = sys
        .add_particle(0.2, Vec3::new(2.0, 1.5, 0.3), Vec3::new(0.1, -0.2, 0.4))
        .unwrap();
    sys.control(m, motor()).unwrap();
    let (ks, kd, r) = (30.0, 0.5, 0.7);
    sys.add_force(DampedSpring::new(m, free, r, ks, kd))
        .unwrap();
    sys.set_time(0.4).unwrap();
    let mut dydt = vec![0.0; sys.dims()];
    sys.derivative(&mut dydt).unwrap();

    // The hand computation of eq. 1 with the path's position and velocity.
    let k = path(0.4);
    let l = k.x - Vec3::new(2.0, 1.5, 0.3);
    let ldot = k.v - Vec3::new(0.1, -0.2, 0.4);
    let len = l.norm();
    let f_motor = -(l / len) * (ks * (len - r) + kd * ldot.dot(&l) / len);
    let f_free = -f_motor;
    let a_free = Vec3::new(dydt[9], dydt[10], dydt[11]);
    assert!(
        ((a_free * 0.2) - f_free).norm() < 1e-12,
        "{a_free:?} vs {f_free:?}"
    );
    // The motor's own derivative is its path's, not its forces.
    assert!((Vec3::new(dydt[0], dydt[1], dydt[2]) - k.v).norm() < 1e-14);
    assert!((Vec3::new(dydt[3], dydt[4], dydt[5]) - k.a).norm() < 1e-12);
    // The damping term matters: without the motor's velocity the force differs.
    let wrong = -(l / len) * (ks * (len - r) + kd * (-Vec3::new(0.1, -0.2, 0.4)).dot(&l) / len);
    assert!((wrong - f_motor).norm() > 1e-3);
}

#[test]
fn a_fixed_particle_never_moves() {
    let mut sys = ParticleSystem::new();
    let a = sys
        .add_particle(1.0, Vec3::new(0.0, 1.0, 0.0), Vec3::zeros())
        .unwrap();
    let b = sys
        .add_particle(1.0, Vec3::new(0.5, 0.0, 0.0), Vec3::zeros())
        .unwrap();
    sys.fix(a).unwrap();
    sys.add_force(DampedSpring::new(a, b, 0.3, 100.0, 1.0))
        .unwrap();
    sys.add_force(Gravity::earth()).unwrap();
    let mut rk4 = Rk4::new();
    rk4.run(&mut sys, 1e-3, 1000).unwrap();
    assert_eq!(sys.positions()[a], Vec3::new(0.0, 1.0, 0.0));
    assert_eq!(sys.velocities()[a], Vec3::zeros());
    assert!(
        (sys.positions()[b] - Vec3::new(0.5, 0.0, 0.0)).norm() > 0.1,
        "the free end moved"
    );
    assert!(sys.release(a));
    assert!(!sys.is_controlled(a));
}
