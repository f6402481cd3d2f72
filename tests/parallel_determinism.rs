//! Parallel force evaluation gives the same bits on any number of threads.
//!
//! Invariant (issue 5, item 3): the forces of springs and energy forces are
//! summed in an order fixed by the scene, never by the schedule
//! (`phasespace::sim::parallel`), so a scene stepped 1,000 times with one
//! thread and with two (or three, more threads than cores) reaches a state
//! whose bytes are identical. Two scenes: the cloth-64 benchmark scene
//! (hand-written springs, batched kernel) and a cloth of generated energy
//! forces (`#[constraint]` distance and triangle-area behaviour functions,
//! with a few long-range members that the schedule runs last), both large
//! enough (4,096 particles) to be split over threads. The multi-stage
//! integrators (midpoint, RK4, Dormand–Prince 5(4)) are checked the same
//! way on the cloth-64 scene.
//!
//! Also checked: the threaded run really differs from nothing — the cloth
//! moved — and an invalid setting (`Count(0)`) is refused with a typed error.

use phasespace::prelude::*;
use phasespace::scenes::cloth::{self, Cloth};
use phasespace::sim::constraint::{Distance, TriangleArea};
use phasespace::sim::Threads;

const STEPS: usize = 1000;

/// The state's bytes: positions then velocities, every coordinate's bits.
fn state_bytes(sys: &ParticleSystem) -> Vec<u64> {
    sys.positions()
        .iter()
        .chain(sys.velocities())
        .flat_map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}

fn run(mut sys: ParticleSystem, threads: Threads) -> Vec<u64> {
    sys.set_threads(threads).expect("valid setting");
    let mut integrator = SymplecticEuler::new();
    integrator
        .run(&mut sys, cloth::DT, STEPS)
        .expect("the scene stays finite");
    state_bytes(&sys)
}

fn assert_same_on_any_threads(make: impl Fn() -> ParticleSystem, scene: &str) {
    let start = state_bytes(&make());
    let one = run(make(), Threads::Single);
    assert_ne!(one, start, "{scene}: the scene did not move");
    for threads in [Threads::Count(2), Threads::Count(3), Threads::Current] {
        let many = run(make(), threads);
        let differ = one.iter().zip(&many).filter(|(a, b)| a != b).count();
        assert_eq!(
            differ, 0,
            "{scene}: {differ} coordinates differ between 1 thread and {threads:?}"
        );
    }
}

#[test]
fn cloth_springs_are_bit_identical_on_one_and_two_threads() {
    let scene = Cloth::new(64).expect("valid size");
    assert_same_on_any_threads(|| scene.system(), "cloth-64");
}

/// The cloth-64 grid held by generated energy forces: distance constraints
/// on the structural and shear edges, triangle-area constraints on every
/// cell's two triangles, plus a few distance constraints across the whole
/// cloth (wider than any slab: run last, on one thread).
fn energy_cloth() -> ParticleSystem {
    let scene = Cloth::new(64).expect("valid size");
    let n = scene.n;
    let h = scene.spacing();
    let mut sys = ParticleSystem::new();
    for i in 0..n {
        for j in 0..n {
            let x = Vec3::new(j as f64 * h, -(i as f64) * h, 0.0);
            sys.add_particle(scene.mass(), x, Vec3::zeros())
                .expect("valid particle");
        }
    }
    sys.fix(0).expect("valid index");
    sys.fix(n - 1).expect("valid index");
    sys.add_force(Gravity::earth()).expect("valid force");
    sys.add_force(Drag::new(scene.mass())).expect("valid force");
    let p = |i: usize, j: usize| i * n + j;
    let (ks, kd) = (scene.ks(), scene.kd());
    let dist = |a: usize, b: usize, sys: &ParticleSystem| {
        let r = (sys.positions()[a] - sys.positions()[b]).norm();
        Distance {
            particles: [a, b],
            r,
        }
        .spring(ks, kd)
    };
    for i in 0..n {
        for j in 0..n {
            for (di, dj) in [(0, 1), (1, 0), (1, 1)] {
                if i + di < n && j + dj < n {
                    let s = dist(p(i, j), p(i + di, j + dj), &sys);
                    sys.add_force(s).expect("valid force");
                }
            }
            if i + 1 < n && j + 1 < n {
                for tri in [
                    [p(i, j), p(i + 1, j), p(i, j + 1)],
                    [p(i + 1, j + 1), p(i, j + 1), p(i + 1, j)],
                ] {
                    let area = TriangleArea {
                        particles: tri,
                        a0: 0.5 * h * h,
                    };
                    sys.add_force(area.spring(0.1 * ks, 0.1 * kd))
                        .expect("valid force");
                }
            }
        }
    }
    for (a, b) in [(0, n * n - 1), (n - 1, n * (n - 1)), (p(10, 3), p(60, 50))] {
        let s = dist(a, b, &sys);
        sys.add_force(s).expect("valid force");
    }
    sys
}

#[test]
fn energy_forces_are_bit_identical_on_one_and_two_threads() {
    assert_same_on_any_threads(energy_cloth, "energy cloth-64");
}

#[test]
fn a_thread_count_of_zero_is_refused() {
    let mut sys = Cloth::new(4).expect("valid size").system();
    let err = sys.set_threads(Threads::Count(0)).unwrap_err();
    assert!(
        matches!(
            err,
            SimError::InvalidParameter {
                parameter: "threads",
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(sys.threads(), Threads::Current);
}

/// The integrators that evaluate through the flat state (each step inside
/// one entry into the thread pool): midpoint, RK4 and adaptive
/// Dormand–Prince 5(4) step the cloth-64 scene to the same bits on one
/// thread and on two (200 steps each; the adaptive method takes its own
/// sub-steps, the same ones on any thread count since its error estimates
/// are the same bits).
#[test]
fn multi_stage_integrators_are_bit_identical_on_one_and_two_threads() {
    let scene = Cloth::new(64).expect("valid size");
    type Make = fn() -> Box<dyn Integrator>;
    let integrators: [(&str, Make); 3] = [
        ("midpoint", || Box::new(Midpoint::new())),
        ("rk4", || Box::new(Rk4::new())),
        ("dopri5", || Box::new(Dopri5::new())),
    ];
    for (name, make) in integrators {
        let start = state_bytes(&scene.system());
        let mut states = Vec::new();
        for threads in [Threads::Single, Threads::Count(2)] {
            let mut sys = scene.system();
            sys.set_threads(threads).expect("valid setting");
            make()
                .run(&mut sys, cloth::DT, 200)
                .expect("the scene stays finite");
            states.push(state_bytes(&sys));
        }
        assert_ne!(states[0], start, "{name}: the scene did not move");
        let differ = states[0]
            .iter()
            .zip(&states[1])
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(
            differ, 0,
            "{name}: {differ} coordinates differ between 1 and 2 threads"
        );
    }
}
