//! A blob of a few thousand particles falls into a box and settles
//! (reference §4.3, spatial interaction forces; §7, plane collisions),
//! printing its energy and the time per step.
//!
//! ```text
//! cargo run --release --example blob              # 3,000 particles, 2 s
//! cargo run --release --example blob -- 8000 4000 # particles, steps
//! ```
//!
//! Every pair closer than `d = 1 cm` repels softly (`SoftRepulsion`, like
//! elastic spheres of diameter `d`), every pair closer than `1.5 d` attracts
//! weakly (`ShortRangeAttraction`, cohesion), both on one grid, with damping
//! along the line of centres. The box is a floor and four walls
//! (`PlaneCollider`s, restitution 0.3, linear friction): impacts are handled
//! by `Colliding` with the displacement policy, resting contact inside the
//! force evaluation. The blob hits the floor, splashes against the walls and
//! comes to rest as a cohesive puddle; the total energy only decreases
//! (damping, friction, inelastic impacts).
//!
//! The forces are evaluated on all cores (rayon), with bit-identical
//! results whatever the number of threads; `RAYON_NUM_THREADS=1` runs it on
//! one.

use phasespace::prelude::*;
use phasespace::sim::collide::{Colliding, Friction, PlaneCollider, Policy};
use phasespace::sim::spatial::scene::XorShift64Star;
use phasespace::sim::spatial::{PairForce, PairLaw, ShortRangeAttraction, SoftRepulsion};
use std::time::Instant;

fn main() -> Result<(), SimError> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let count = args.first().copied().unwrap_or(3000);
    let steps = args.get(1).copied().unwrap_or(4000);
    let (d, mass, dt) = (0.01, 1e-3, 5e-4);

    // A ball of particles at the lattice density 1/d³, 25 cm above the floor.
    let radius = 1.05 * d * (3.0 * count as f64 / (4.0 * std::f64::consts::PI)).cbrt();
    let centre = Vec3::new(0.0, 0.25 + radius, 0.0);
    let mut rng = XorShift64Star::new(0x9E37_79B9_7F4A_7C15);
    let mut sys = ParticleSystem::new();
    let side = (2.0 * radius / d).ceil() as i64 + 1;
    'fill: for k in -side..=side {
        for j in -side..=side {
            for i in -side..=side {
                let jitter = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 0.2 * d;
                let p = Vec3::new(i as f64, j as f64, k as f64) * d + jitter;
                if p.norm() <= radius {
                    sys.add_particle(mass, centre + p, Vec3::new(0.3, 0.0, 0.1))?;
                    if sys.len() == count {
                        break 'fill;
                    }
                }
            }
        }
    }

    let law = SoftRepulsion::new(20.0, d)?.and(ShortRangeAttraction::new(4e-5, 1.5 * d)?);
    sys.add_force(PairForce::new(law).with_damping(4e-3))?;
    sys.add_force(Gravity::earth())?;
    let half = 0.12;
    let wall = |p: Vec3, n: Vec3| -> Result<PlaneCollider, SimError> {
        PlaneCollider::new(p, n, 0.3)?.with_friction(Friction::Linear { k_f: 0.5 })
    };
    sys.add_plane(wall(Vec3::zeros(), Vec3::y())?);
    sys.add_plane(wall(Vec3::new(-half, 0.0, 0.0), Vec3::x())?);
    sys.add_plane(wall(Vec3::new(half, 0.0, 0.0), -Vec3::x())?);
    sys.add_plane(wall(Vec3::new(0.0, 0.0, -half), Vec3::z())?);
    sys.add_plane(wall(Vec3::new(0.0, 0.0, half), -Vec3::z())?);

    let mut stepper = Colliding::new(SymplecticEuler::new(), Policy::Displace);
    println!("blob: {} particles, dt = {dt} s, {steps} steps", sys.len());
    println!(
        "{:>7} {:>11} {:>11} {:>11} {:>11} {:>9} {:>10}",
        "t (s)", "kinetic", "gravity", "pair", "total (J)", "min y", "ms/step"
    );
    let report = |sys: &ParticleSystem, ms: f64| {
        let e = sys.energy();
        let low = sys
            .positions()
            .iter()
            .map(|p| p.y)
            .fold(f64::INFINITY, f64::min);
        println!(
            "{:7.3} {:11.4e} {:11.4e} {:11.4e} {:11.4e} {:9.4} {:10.3}",
            sys.time(),
            e.kinetic,
            e.gravitational,
            e.elastic,
            e.total(),
            low,
            ms
        );
    };
    report(&sys, 0.0);
    let every = (steps / 20).max(1);
    let mut clock = Instant::now();
    for step in 1..=steps {
        stepper.step(&mut sys, dt)?;
        if step % every == 0 {
            let ms = clock.elapsed().as_secs_f64() * 1e3 / every as f64;
            report(&sys, ms);
            clock = Instant::now();
        }
    }
    Ok(())
}
