//! Particles dropped into boxes of planes (reference §7): a floor and four
//! walls, each box with its own floor restitution and friction.
//!
//! ```text
//! cargo run --release --example bounce -- [--policy rollback|displace] [--dt 0.001] [--integrator rk4]
//! ```
//!
//! For every box it prints the apex of each flight next to the closed form
//! `h_k = r^{2k} h₀` (walls are elastic and frictionless, so they do not
//! change the vertical motion), the total energy after each bounce, and
//! where the particle ends: resting, sliding to a stop or held by friction.
//! Run it with `--policy displace` to see what displacement costs.

use phasespace::prelude::*;
use phasespace::sim::collide::{Colliding, EventKind, Friction, PlaneCollider, Policy};

const G: f64 = 9.81;
const H0: f64 = 1.0;
const HALF_WIDTH: f64 = 0.5;

struct Options {
    policy: Policy,
    dt: f64,
    integrator: String,
}

fn options() -> Result<Options, String> {
    let mut o = Options {
        policy: Policy::Rollback,
        dt: 1e-3,
        integrator: "rk4".into(),
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args.next().ok_or(format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--policy" => {
                o.policy = match value.as_str() {
                    "rollback" => Policy::Rollback,
                    "displace" => Policy::Displace,
                    _ => return Err(format!("unknown policy {value}")),
                }
            }
            "--dt" => o.dt = value.parse().map_err(|e| format!("--dt: {e}"))?,
            "--integrator" => o.integrator = value,
            _ => return Err(format!("unknown option {flag}")),
        }
    }
    Ok(o)
}

/// A box: floor `y = 0` with restitution `r` and `friction`, elastic
/// frictionless walls at `x, z = ±HALF_WIDTH`; one particle dropped from
/// `H0` with a sideways velocity.
fn boxed_drop(r: f64, friction: Friction) -> Result<ParticleSystem, SimError> {
    let mut sys = ParticleSystem::new();
    sys.add_particle(1.0, Vec3::new(0.1, H0, -0.2), Vec3::new(0.8, 0.0, 0.5))?;
    sys.add_force(Gravity::new(Vec3::new(0.0, -G, 0.0)))?;
    sys.add_plane(PlaneCollider::floor(0.0, r)?.with_friction(friction)?);
    for n in [Vec3::x(), -Vec3::x(), Vec3::z(), -Vec3::z()] {
        sys.add_plane(PlaneCollider::new(-n * HALF_WIDTH, n, 1.0)?);
    }
    Ok(sys)
}

fn run(o: &Options, r: f64, friction: Friction) -> Result<(), SimError> {
    let mut sys = boxed_drop(r, friction)?;
    let inner = by_name(&o.integrator).ok_or(SimError::InvalidParameter {
        owner: "bounce example",
        parameter: "integrator",
        expected: "a name from phasespace::integrate::NAMES",
        value: f64::NAN,
    })?;
    let mut stepper = Colliding::new(inner, o.policy);
    let e0 = sys.energy().total();
    println!("\nfloor r = {r}, friction {friction:?}: E₀ = {e0:.6} J");
    println!("  bounce      apex (m)   r^2k h0 (m)   rel. error   energy (J)");
    let mut bounce = 0;
    let steps = (4.0 / o.dt).round() as usize;
    for _ in 0..steps {
        let vy_before = sys.velocities()[0].y;
        stepper.step(&mut sys, o.dt)?;
        let floor_hit = stepper
            .events()
            .iter()
            .any(|e| e.plane == 0 && e.kind != EventKind::Stop);
        let (y, vy) = (sys.positions()[0].y, sys.velocities()[0].y);
        if floor_hit && vy_before <= 0.0 && vy > 0.0 && bounce < 8 {
            bounce += 1;
            // Apex of the flight that follows, from the ballistic closed form.
            let apex = y + vy * vy / (2.0 * G);
            let exact = r.powi(2 * bounce) * H0;
            let energy = sys.energy().total();
            println!(
                "  {bounce:>6} {apex:>13.9} {exact:>13.9} {:>12.2e} {energy:>12.6}",
                (apex - exact) / exact
            );
        }
    }
    let (x, v) = (sys.positions()[0], sys.velocities()[0]);
    let stats = stepper.stats();
    println!(
        "  after 4 s: x = ({:.4}, {:.2e}, {:.4}), |v| = {:.3e} m/s, E = {:.6} J",
        x.x,
        x.y,
        x.z,
        v.norm(),
        sys.energy().total()
    );
    println!(
        "  {} impacts, {} displacements, {} stops, {} inner steps for {steps} steps",
        stats.impacts, stats.displaced, stats.stops, stats.inner_steps
    );
    Ok(())
}

fn main() {
    let o = match options() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("bounce: {e}");
            std::process::exit(2);
        }
    };
    println!(
        "policy {:?}, integrator {}, dt = {} s, dropped from h0 = {H0} m",
        o.policy, o.integrator, o.dt
    );
    let boxes = [
        (0.9, Friction::None),
        (0.7, Friction::Linear { k_f: 0.5 }),
        (
            0.5,
            Friction::Coulomb {
                mu_s: 0.5,
                mu_k: 0.3,
            },
        ),
        (0.8, Friction::NonSlip),
    ];
    for (r, friction) in boxes {
        if let Err(e) = run(&o, r, friction) {
            eprintln!("bounce: {e}");
            std::process::exit(1);
        }
    }
}
