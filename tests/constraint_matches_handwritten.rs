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
