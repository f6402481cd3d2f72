//! The generated distance spring is the hand-written damped spring.
//!
//! Invariant: for `C = |a − b| − r`, the energy force of eq. 2,
//! `fᵢ = (−ks C − kd Ċ) ∂C/∂xᵢ`, is the spring of eq. 1 on both particles,
//! damping included. Checked on 20,000 random states from a fixed seed, a
//! quarter of them with near-coincident particles (lengths down to 1e-9),
//! to a relative difference of 1e-12 of the force's magnitude.

use phasespace::prelude::*;
use phasespace::sim::constraint::Distance;

/// xorshift64*: a small deterministic generator.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn vec(&mut self, scale: f64) -> Vec3 {
        Vec3::new(
            self.uniform(-scale, scale),
            self.uniform(-scale, scale),
            self.uniform(-scale, scale),
        )
    }
}

fn forces<F: Force>(force: &F, x: &[Vec3], v: &[Vec3]) -> Vec<Vec3> {
    let mass = vec![1.0; x.len()];
    let ctx = ForceContext {
        x,
        v,
        mass: &mass,
        t: 0.0,
    };
    let mut f = vec![Vec3::zeros(); x.len()];
    force.apply(&ctx, &mut f);
    f
}

#[test]
fn generated_distance_spring_equals_eq_1_on_random_states() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut worst = 0.0f64;
    let cases = 20_000;
    for case in 0..cases {
        let a = rng.vec(2.0);
        // A quarter of the states have nearly coincident particles.
        let offset = if case % 4 == 0 {
            rng.vec(1.0) * 10f64.powf(rng.uniform(-9.0, -3.0))
        } else {
            rng.vec(2.0)
        };
        let b = a + offset;
        let x = [a, b];
        let v = [rng.vec(3.0), rng.vec(3.0)];
        let r = rng.uniform(0.0, 2.0);
        let ks = rng.uniform(0.0, 1000.0);
        let kd = rng.uniform(0.0, 10.0);
        let hand = forces(&DampedSpring::new(0, 1, r, ks, kd), &x, &v);
        let generated = forces(
            &Distance {
                particles: [0, 1],
                r,
            }
            .spring(ks, kd),
            &x,
            &v,
        );
        for i in 0..2 {
            let scale = hand[i].norm().max(f64::MIN_POSITIVE);
            let rel = (hand[i] - generated[i]).norm() / scale;
            worst = worst.max(rel);
            assert!(
                rel <= 1e-12,
                "case {case}, particle {i}: hand {:?} generated {:?} (rel {rel:e}, |l| = {:e})",
                hand[i],
                generated[i],
                offset.norm()
            );
        }
    }
    println!("worst relative difference over {cases} states: {worst:e}");
}

/// The state of `Rng` case `case` as in the test above: a pair of
/// positions (a quarter nearly coincident, down to 1e-9 apart), velocities
/// and constants.
fn case(rng: &mut Rng, case: usize) -> ([Vec3; 2], [Vec3; 2], f64, f64, f64) {
    let a = rng.vec(2.0);
    let offset = if case.is_multiple_of(4) {
        rng.vec(1.0) * 10f64.powf(rng.uniform(-9.0, -3.0))
    } else {
        rng.vec(2.0)
    };
    let v = [rng.vec(3.0), rng.vec(3.0)];
    let (r, ks, kd) = (
        rng.uniform(0.0, 2.0),
        rng.uniform(0.0, 1000.0),
        rng.uniform(0.0, 10.0),
    );
    ([a, a + offset], v, r, ks, kd)
}

/// The batched group evaluation (`apply_all`: runs of forces vectorised
/// across forces, on AVX-512 with `1/|l|` from the hardware estimate and
/// Newton steps) is eq. 1 as well, on the same 20,000 kinds of states.
///
/// Force `k` joins particle `k` to particle `M + k`, so the forces form one
/// run (pieces of consecutive forces) and every particle has exactly one
/// force: the first half of the forces have per-force constants (pieces
/// that gather them lane by lane), the second half equal constants within
/// each block of 64 (uniform pieces), and the count is not a multiple of
/// 8 (a partial last chunk). Each force is compared with eq. 1 to 1e-12
/// of its magnitude.
#[test]
fn batched_generated_springs_equal_eq_1_on_random_states() {
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    let m = 20_003;
    let mut x = vec![Vec3::zeros(); 2 * m];
    let mut v = vec![Vec3::zeros(); 2 * m];
    let mut hand = Vec::with_capacity(m);
    let mut generated = Vec::with_capacity(m);
    let mut block = (0.0, 0.0, 0.0);
    for k in 0..m {
        let ([a, b], [va, vb], r, ks, kd) = case(&mut rng, k);
        let (r, ks, kd) = if k < m / 2 {
            (r, ks, kd)
        } else {
            if k % 64 == 0 || block.1 == 0.0 {
                block = (r, ks, kd);
            }
            block
        };
        (x[k], x[m + k], v[k], v[m + k]) = (a, b, va, vb);
        hand.push(DampedSpring::new(k, m + k, r, ks, kd));
        generated.push(
            Distance {
                particles: [k, m + k],
                r,
            }
            .spring(ks, kd),
        );
    }
    let mass = vec![1.0; 2 * m];
    let ctx = ForceContext {
        x: &x,
        v: &v,
        mass: &mass,
        t: 0.0,
    };
    let mut f = vec![Vec3::zeros(); 2 * m];
    let mut cache = Default::default();
    EnergyForce::prepare(&generated, &mut cache);
    EnergyForce::apply_all(&generated, &mut cache, &ctx, &mut f);
    let mut worst = 0.0f64;
    for (k, s) in hand.iter().enumerate() {
        let fa = s.force_on_a(&x[k], &x[m + k], &v[k], &v[m + k]);
        for (i, expected) in [(k, fa), (m + k, -fa)] {
            let scale = expected.norm().max(f64::MIN_POSITIVE);
            let rel = (f[i] - expected).norm() / scale;
            worst = worst.max(rel);
            assert!(
                rel <= 1e-12,
                "force {k}, particle {i}: eq. 1 {expected:?}, batched {:?} (rel {rel:e}, |l| = {:e})",
                f[i],
                (x[k] - x[m + k]).norm()
            );
        }
    }
    println!("worst relative difference of the batched forces over {m} states: {worst:e}");
}

/// Runs whose forces share particles (a chain `k → k + d`, `d < 8`, the
/// neighbours the AVX-512 kernel sums in registers before adding them, and
/// `d = 8, 11`, added separately): every particle's force is the sum of
/// the eq. 1 forces of its springs, to 1e-12 of the sum of their
/// magnitudes.
#[test]
fn batched_generated_chains_equal_eq_1() {
    let mut rng = Rng(0x0123_4567_89AB_CDEF);
    let n = 3_001;
    let x: Vec<Vec3> = (0..n)
        .map(|k| {
            // Near-coincident neighbours now and then.
            let jitter = if k % 5 == 0 { 1e-7 } else { 0.3 };
            Vec3::new(k as f64 * 1e-6, 0.0, 0.0) + rng.vec(jitter)
        })
        .collect();
    let v: Vec<Vec3> = (0..n).map(|_| rng.vec(3.0)).collect();
    let mass = vec![1.0; n];
    let ctx = ForceContext {
        x: &x,
        v: &v,
        mass: &mass,
        t: 0.0,
    };
    for d in [1, 2, 3, 5, 7, 8, 11] {
        let mut hand = Vec::new();
        let mut generated = Vec::new();
        for k in 0..n - d {
            let (r, ks, kd) = if k % 3 == 0 {
                (0.2, 50.0, 0.5)
            } else {
                (
                    rng.uniform(0.0, 1.0),
                    rng.uniform(0.0, 100.0),
                    rng.uniform(0.0, 1.0),
                )
            };
            hand.push(DampedSpring::new(k, k + d, r, ks, kd));
            generated.push(
                Distance {
                    particles: [k, k + d],
                    r,
                }
                .spring(ks, kd),
            );
        }
        let mut expected = vec![Vec3::zeros(); n];
        let mut magnitude = vec![0.0; n];
        for s in &hand {
            let [a, b] = s.particles;
            let fa = s.force_on_a(&x[a], &x[b], &v[a], &v[b]);
            expected[a] += fa;
            expected[b] -= fa;
            magnitude[a] += fa.norm();
            magnitude[b] += fa.norm();
        }
        let mut f = vec![Vec3::zeros(); n];
        let mut cache = Default::default();
        EnergyForce::prepare(&generated, &mut cache);
        EnergyForce::apply_all(&generated, &mut cache, &ctx, &mut f);
        for i in 0..n {
            let err = (f[i] - expected[i]).norm();
            assert!(
                err <= 1e-12 * magnitude[i].max(f64::MIN_POSITIVE),
                "d = {d}, particle {i}: eq. 1 {:?}, batched {:?}",
                expected[i],
                f[i]
            );
        }
    }
}
