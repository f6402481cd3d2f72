//! Spatial forces give the same bits whatever the number of threads.
//!
//! Invariant: the pair-force evaluation never shares a floating-point
//! accumulator between threads and fixes every summation order by the
//! positions alone (grid cell order and slabs), so a scene stepped 1,000
//! times on 1 thread and on 2 threads reaches byte-identical states. The
//! scene is `cloud-6000` under gravity (large enough to be split: several
//! slabs per phase, above the parallel threshold), compared through an
//! FNV-1a hash of the state's bytes and then byte by byte. Mutual gravity
//! (direct summation) is checked the same way on a smaller cloud.

use phasespace::prelude::*;
use phasespace::sim::parallel::Threads;
use phasespace::sim::spatial::scene::{Cloud, DT};
use phasespace::sim::spatial::{MutualGravity, SpatialGrid};

/// FNV-1a over the bytes of the state.
fn hash(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

fn state_bytes(sys: &ParticleSystem) -> Vec<u8> {
    let mut y = vec![0.0; sys.dims()];
    sys.get_state(&mut y).unwrap();
    y.iter().flat_map(|e| e.to_le_bytes()).collect()
}

fn run(mut sys: ParticleSystem, threads: Threads, steps: usize, dt: f64) -> Vec<u8> {
    sys.set_threads(threads).unwrap();
    let mut integrator = SymplecticEuler::new();
    for _ in 0..steps {
        integrator.step(&mut sys, dt).expect("stable");
    }
    state_bytes(&sys)
}

#[test]
fn cloud_is_bit_identical_on_one_and_two_threads_after_1000_steps() {
    let scene = Cloud::new(6000);
    let mut sys = scene.system().unwrap();
    sys.add_force(Gravity::earth()).unwrap();

    // The scene is split: more than two slabs, so both phases have work to share.
    let mut grid = SpatialGrid::new();
    grid.build(
        sys.positions(),
        1.5 * phasespace::sim::spatial::scene::SPACING,
    )
    .unwrap();
    assert!(grid.stats().slabs >= 4, "{:?}", grid.stats());

    let start = state_bytes(&sys);
    let one = run(sys.clone(), Threads::Count(1), 1000, DT);
    let two = run(sys.clone(), Threads::Count(2), 1000, DT);
    assert_ne!(one, start, "the scene moved");
    assert_eq!(hash(&one), hash(&two), "state hashes differ");
    assert!(one == two, "state bytes differ");
}

#[test]
fn mutual_gravity_is_bit_identical_on_one_and_two_threads() {
    let (x, v) = Cloud::new(2500).state(); // above the system's parallel threshold (2048)
    let mut sys = ParticleSystem::new();
    for (x, v) in x.into_iter().zip(v) {
        sys.add_particle(1e-3, x, v).unwrap();
    }
    sys.add_force(MutualGravity::new(1e-3, 0.005).unwrap())
        .unwrap();
    let one = run(sys.clone(), Threads::Count(1), 20, 1e-3);
    let two = run(sys, Threads::Count(2), 20, 1e-3);
    assert_eq!(hash(&one), hash(&two));
    assert!(one == two);
}
