//! The grid finds exactly the pairs the brute-force finder finds.
//!
//! Invariant: for any cloud and cutoff `h`, [`SpatialGrid::pairs`] is the
//! set `{(a, b) : a < b, |x_a − x_b|² < h²}` computed by testing every pair
//! ([`brute_force_pairs`]), each pair once. Checked by proptest over four
//! kinds of cloud that stress different parts of the grid:
//!
//! * uniform in a box (the ordinary case, many cells, several slabs);
//! * clustered: most points within a tenth of a cell (one crowded cell);
//! * on cell boundaries: every coordinate a multiple of `h` or one ulp off,
//!   so that many pairs sit exactly at distance `h` (excluded) or one ulp
//!   inside it (included), and points lie exactly on cell faces;
//! * far outliers: a uniform cloud plus points at 10⁶, 10¹⁵, 2⁵² h, 10³⁰⁰
//!   (where cell coordinates saturate), some of them in close pairs.
//!
//! And the forces a [`PairForce`] computes through the grid equal those
//! through brute force to 1e-12 relative (only the order of summation
//! differs).

use phasespace::prelude::*;
use phasespace::sim::spatial::scene::XorShift64Star;
use phasespace::sim::spatial::{
    brute_force_pairs, LennardJones, PairFinder, PairForce, PairLaw, ShortRangeAttraction,
    SoftRepulsion, SpatialGrid,
};
use proptest::prelude::*;

/// Cases per property (each builds a cloud of up to 1,500 points).
const CASES: u32 = 96;

#[derive(Clone, Copy, Debug)]
enum Kind {
    Uniform,
    Clustered,
    Boundaries,
    Outliers,
}

fn next_up(x: f64) -> f64 {
    if x == 0.0 {
        return f64::from_bits(1);
    }
    f64::from_bits(if x > 0.0 {
        x.to_bits() + 1
    } else {
        x.to_bits() - 1
    })
}

fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

fn cloud(kind: Kind, n: usize, h: f64, seed: u64) -> Vec<Vec3> {
    let mut rng = XorShift64Star::new(seed);
    let mut u = move |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    let side = h * (n as f64).cbrt() * 0.8;
    match kind {
        Kind::Uniform => (0..n)
            .map(|_| Vec3::new(u(-side, side), u(-side, side), u(0.0, side)))
            .collect(),
        Kind::Clustered => (0..n)
            .map(|i| {
                if i % 10 == 9 {
                    Vec3::new(u(-side, side), u(-side, side), u(-side, side))
                } else {
                    Vec3::new(u(0.3, 0.35), u(0.3, 0.35), u(0.3, 0.35)) * h + Vec3::repeat(2.0 * h)
                }
            })
            .collect(),
        Kind::Boundaries => (0..n)
            .map(|_| {
                let mut c = || {
                    let k = (u(-4.0, 4.0)).round();
                    let x = k * h;
                    match (u(0.0, 3.0)) as u32 {
                        0 => next_down(x),
                        1 => x,
                        _ => next_up(x),
                    }
                };
                Vec3::new(c(), c(), c())
            })
            .collect(),
        Kind::Outliers => {
            let mut x: Vec<Vec3> = (0..n)
                .map(|_| Vec3::new(u(-side, side), u(-side, side), u(-side, side)))
                .collect();
            let huge = 4_503_599_627_370_496.0 * h; // 2⁵² h
            let far = [
                Vec3::new(1e6, 0.0, 0.0),
                Vec3::new(1e6 + 0.3 * h, 0.0, 0.0),
                Vec3::new(-1e15, 1e15, 0.0),
                Vec3::new(-1e15 + 0.125, 1e15, 0.0),
                Vec3::new(huge, 0.0, 0.0),
                Vec3::new(huge - 0.5 * h, 0.0, 0.0),
                Vec3::new(next_down(huge), 0.0, 0.0),
                Vec3::new(1e300, -1e300, 1e300),
                Vec3::new(1e300, -1e300, 1e300),
                Vec3::new(-1e300, 0.0, 0.0),
            ];
            for (i, p) in far.into_iter().enumerate() {
                let at = (i * 7919) % (x.len() + 1);
                x.insert(at, p);
            }
            x
        }
    }
}

fn kind() -> impl Strategy<Value = Kind> {
    prop_oneof![
        Just(Kind::Uniform),
        Just(Kind::Clustered),
        Just(Kind::Boundaries),
        Just(Kind::Outliers)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: CASES,
        // A fixed seed: CI runs the same cases every time.
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5EED_0001),
        ..ProptestConfig::default()
    })]

    /// Grid pairs = brute-force pairs, each once, for all particles and a subset.
    #[test]
    fn grid_pairs_equal_brute_force_pairs(kind in kind(), n in 2usize..1500, seed in any::<u64>(), h in 0.01f64..3.0) {
        let x = cloud(kind, n, h, seed);
        let mut grid = SpatialGrid::new();
        grid.build(&x, h).unwrap();
        let mut found = grid.pairs();
        let in_order = found.len();
        found.sort_unstable();
        found.dedup();
        prop_assert_eq!(found.len(), in_order, "a pair was visited twice");
        let expected = brute_force_pairs(&x, &[], h);
        prop_assert_eq!(&found, &expected, "{:?} cloud of {} points, h = {}", kind, x.len(), h);

        // Every third particle, in reverse order.
        let subset: Vec<usize> = (0..x.len()).rev().step_by(3).collect();
        grid.build_subset(&x, &subset, h).unwrap();
        let mut found = grid.pairs();
        found.sort_unstable();
        prop_assert_eq!(found, brute_force_pairs(&x, &subset, h));
    }

    /// Forces through the grid equal forces through brute force.
    #[test]
    fn grid_forces_equal_brute_force_forces(kind in kind(), n in 2usize..800, seed in any::<u64>()) {
        let h = 0.1;
        let x = cloud(kind, n, h, seed);
        // The attraction has no singular point (coincident points are fine);
        // the repulsion and Lennard-Jones need distinct points.
        let distinct = {
            let mut k: Vec<[u64; 3]> = x.iter().map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]).collect();
            k.sort_unstable();
            k.windows(2).all(|w| w[0] != w[1])
        };
        let attraction = ShortRangeAttraction::new(0.3, h).unwrap();
        check_forces(&x, PairForce::new(attraction.and(ShortRangeAttraction::new(0.1, 0.5 * h).unwrap())).with_damping(0.2))?;
        if distinct && !matches!(kind, Kind::Boundaries) {
            check_forces(&x, PairForce::new(SoftRepulsion::new(5.0, h).unwrap()))?;
            check_forces(&x, PairForce::new(LennardJones::new(1e-3, 0.4 * h, h).unwrap()))?;
        }
    }
}

/// The forces of `force` on unit masses at `x`, with pseudo-random
/// velocities (the same for every call), found by `finder`.
fn forces<L: PairLaw>(x: &[Vec3], force: &PairForce<L>, finder: PairFinder) -> Vec<Vec3> {
    let mut rng = XorShift64Star::new(7);
    let mut sys = ParticleSystem::new();
    for p in x {
        let v = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform());
        sys.add_particle(1.0, *p, v).unwrap();
    }
    sys.add_force(force.clone().with_finder(finder)).unwrap();
    sys.compute_forces().unwrap();
    sys.force_accumulators().to_vec()
}

/// Compare `force` evaluated through the grid and through brute force.
fn check_forces<L: PairLaw>(x: &[Vec3], force: PairForce<L>) -> Result<(), TestCaseError> {
    let grid = forces(x, &force, PairFinder::Grid);
    let brute = forces(x, &force, PairFinder::BruteForce);
    let scale = brute
        .iter()
        .map(|f| f.norm())
        .fold(0.0, f64::max)
        .max(1e-300);
    let worst = grid
        .iter()
        .zip(&brute)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    prop_assert!(
        worst <= 1e-12 * scale,
        "{}: max |Δf| = {worst:e}, max |f| = {scale:e}",
        force.law().kind()
    );
    Ok(())
}

/// A hand-made case: points exactly on cell faces, edges and corners, with
/// neighbours at exactly `h` (excluded) and one ulp inside (included).
#[test]
fn points_on_cell_boundaries() {
    let h = 0.5; // exact in binary: cell faces at multiples of 0.5
    let x = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(0.5, 0.0, 0.0),            // exactly h from 0: no pair
        Vec3::new(next_down(0.5), 0.0, 0.0), // one ulp inside: pair with 0
        Vec3::new(0.5, 0.5, 0.5),            // corner
        Vec3::new(1.0, 0.5, 0.5),            // h from 3
        Vec3::new(next_down(1.0), 0.5, 0.5), // h − 2⁻⁵³ from 3: pair
        Vec3::new(-0.25, -0.25, -0.25),
    ];
    let mut grid = SpatialGrid::new();
    grid.build(&x, h).unwrap();
    let mut pairs = grid.pairs();
    pairs.sort_unstable();
    assert_eq!(pairs, brute_force_pairs(&x, &[], h));
    assert!(pairs.contains(&(0, 2)) && !pairs.contains(&(0, 1)) && !pairs.contains(&(3, 4)));
    assert!(pairs.contains(&(3, 5)));
}
