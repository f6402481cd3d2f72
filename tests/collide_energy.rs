//! With `r ≤ 1` a collision never adds energy (reference §7.2: the normal
//! velocity is multiplied by `−r`, friction only removes tangential speed).
//!
//! Property test over random drops onto random planes (tilted up to 60°,
//! random restitution and friction model, random start height and
//! velocity). Under rollback with RK4 — exact for constant gravity, so any
//! gain would be the collision code's — the total energy `T + V_g` sampled
//! after every step never rises above its value before, and every recorded
//! response has `|v⁺| ≤ |v⁻|`. Displacement is checked on the responses
//! only: moving a particle onto the plane changes its potential energy by
//! up to `m |g| depth`, which is that policy's documented cost.

use phasespace::prelude::*;
use phasespace::sim::collide::{Colliding, Friction, PlaneCollider, Policy};
use proptest::prelude::*;

const CASES: u32 = 64;

fn friction_from(kind: u8, a: f64, b: f64) -> Friction {
    match kind % 4 {
        0 => Friction::None,
        1 => Friction::Linear { k_f: a },
        2 => Friction::NonSlip,
        _ => Friction::Coulomb {
            mu_s: a.max(b),
            mu_k: a.min(b),
        },
    }
}

fn scene(
    tilt: f64,
    azimuth: f64,
    r: f64,
    friction: Friction,
    height: f64,
    v: Vec3,
) -> ParticleSystem {
    let n = Vec3::new(
        tilt.sin() * azimuth.cos(),
        tilt.cos(),
        tilt.sin() * azimuth.sin(),
    );
    let mut sys = ParticleSystem::new();
    sys.add_particle(0.7, Vec3::new(0.0, height, 0.0), v)
        .unwrap();
    sys.add_force(Gravity::earth()).unwrap();
    let plane = PlaneCollider::new(Vec3::zeros(), n, r)
        .unwrap()
        .with_friction(friction)
        .unwrap();
    sys.add_plane(plane);
    sys
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: CASES,
        // A fixed seed: CI runs the same cases every time.
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5EED_0002),
        ..ProptestConfig::default()
    })]

    #[test]
    fn energy_never_increases_across_a_collision(
        tilt in 0.0f64..1.05,
        azimuth in 0.0f64..std::f64::consts::TAU,
        r in 0.0f64..=1.0,
        kind in 0u8..4,
        a in 0.0f64..1.0,
        b in 0.0f64..1.0,
        height in 0.05f64..3.0,
        vx in -2.0f64..2.0,
        vy in -3.0f64..1.0,
        vz in -2.0f64..2.0,
        dt in prop::sample::select(vec![1e-3, 4e-3, 1e-2]),
    ) {
        let friction = friction_from(kind, a, b);
        for policy in [Policy::Rollback, Policy::Displace] {
            let mut sys = scene(tilt, azimuth, r, friction, height, Vec3::new(vx, vy, vz));
            let mut stepper = Colliding::new(Rk4::new(), policy);
            let mut e_before = sys.energy().total();
            let scale = 1.0 + e_before.abs();
            let mut collisions = 0;
            for _ in 0..(2.0 / dt) as usize {
                stepper.step(&mut sys, dt).unwrap();
                for ev in stepper.events() {
                    collisions += 1;
                    prop_assert!(
                        ev.v_after.norm() <= ev.v_before.norm() * (1.0 + 1e-12),
                        "{:?}: speed rose from {} to {} at t = {}",
                        policy, ev.v_before.norm(), ev.v_after.norm(), ev.time
                    );
                }
                let e = sys.energy().total();
                if policy == Policy::Rollback {
                    prop_assert!(
                        e <= e_before + 1e-9 * scale,
                        "energy rose from {} to {} (by {:.3e}) at t = {}",
                        e_before, e, e - e_before, sys.time()
                    );
                }
                e_before = e;
            }
            prop_assert!(collisions > 0 || vy > 0.0, "no collision recorded");
        }
    }
}
