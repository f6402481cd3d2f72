//! A hanging rope whose top end is driven around a circle by a motor
//! (reference §5, controlled particles), printing its energy over time.
//!
//! ```text
//! cargo run --release --example rope
//! ```
//!
//! The rope is 20 particles joined by damped springs, under gravity with a
//! little drag. Its top particle is a [`CircleMotor`]: the solver never
//! integrates it, its position and velocity come from the path, so the
//! damped spring to the next particle acts correctly. The motor pumps
//! energy in; drag and spring damping take it out, and the rope settles
//! into a steady swirl.

use phasespace::prelude::*;

fn main() -> Result<(), SimError> {
    let (count, spacing, mass) = (20, 0.05, 0.01);
    let mut sys = ParticleSystem::new();
    for i in 0..count {
        sys.add_particle(
            mass,
            Vec3::new(0.1, -(i as f64) * spacing, 0.0),
            Vec3::zeros(),
        )?;
    }
    for i in 0..count - 1 {
        sys.add_force(DampedSpring::new(i, i + 1, spacing, 200.0, 0.05))?;
    }
    sys.add_force(Gravity::earth())?;
    sys.add_force(Drag::new(0.002))?;
    // The motor: radius 0.1 m around the origin in the x–z plane, 1 turn/s.
    let motor = CircleMotor::in_plane(Vec3::zeros(), Vec3::y(), 0.1, std::f64::consts::TAU, 0.0)
        .expect("the normal is not zero");
    sys.control(0, motor)?;

    let mut integrator = Rk4::new();
    let dt = 1e-4;
    println!(
        "{:>6} {:>12} {:>12} {:>12} {:>12} {:>10}",
        "t (s)", "kinetic", "gravity", "elastic", "total", "tip y (m)"
    );
    for frame in 0..=20 {
        if frame > 0 {
            integrator.run(&mut sys, dt, 2_500)?;
        }
        let e = sys.energy();
        let tip = sys.positions()[count - 1];
        println!(
            "{:>6.2} {:>12.6} {:>12.6} {:>12.6} {:>12.6} {:>10.4}",
            sys.time(),
            e.kinetic,
            e.gravitational,
            e.elastic,
            e.total(),
            tip.y
        );
    }
    println!("force evaluations: {}", sys.evaluations());
    Ok(())
}
