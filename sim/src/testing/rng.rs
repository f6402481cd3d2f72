//! A small seeded generator: xoshiro256** (Blackman and Vigna 2018),
//! seeded through splitmix64.
//!
//! ```text
//! splitmix64:  z ← s + 0x9E3779B97F4A7C15;  z ← (z ⊕ z≫30)·0xBF58476D1CE4E5B9;
//!              z ← (z ⊕ z≫27)·0x94D049BB133111EB;  out = z ⊕ z≫31
//! xoshiro256**: out = rotl(s₁·5, 7)·9, then the xor-shift-rotate update of s₀…s₃
//! ```
//!
//! A uniform `f64` in `[0, 1)` takes the top 53 bits of one output,
//! `(u ≫ 11)·2⁻⁵³`. The same seed gives the same numbers on every platform.

use crate::Vec3;

/// A seeded pseudo-random generator (xoshiro256**), for drawing test states.
///
/// ```
/// use phasespace_sim::testing::Rng;
///
/// let mut a = Rng::new(7);
/// let mut b = Rng::new(7);
/// let u = a.uniform(-1.0, 1.0);
/// assert!((-1.0..1.0).contains(&u));
/// assert_eq!(u, b.uniform(-1.0, 1.0)); // the same seed, the same numbers
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// The generator for `seed` (any value, zero included).
    pub fn new(seed: u64) -> Self {
        let mut sm = seed;
        let mut next = || {
            sm = sm.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = sm;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self {
            s: [next(), next(), next(), next()],
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let out = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        out
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in `0..n` (`n > 0`; 0 when `n = 0`).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            return 0;
        }
        // Multiply-shift: bias below 2⁻³² for the small n used here.
        (((self.next_u64() >> 32) * n as u64) >> 32) as usize
    }

    /// A vector with components uniform in `[−r, r)`.
    pub fn vec3(&mut self, r: f64) -> Vec3 {
        Vec3::new(
            self.uniform(-r, r),
            self.uniform(-r, r),
            self.uniform(-r, r),
        )
    }

    /// A direction uniform on the unit sphere.
    pub fn direction(&mut self) -> Vec3 {
        loop {
            let v = self.vec3(1.0);
            let n = v.norm();
            if n > 1e-3 && n <= 1.0 {
                return v / n;
            }
        }
    }

    /// `10^u` with `u` uniform in `[lo, hi)`: a magnitude spread evenly
    /// over decades.
    pub fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        10f64.powf(self.uniform(lo, hi))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first outputs of xoshiro256** from the state {1, 2, 3, 4}, as
    /// the authors' reference C code computes them.
    #[test]
    fn xoshiro_matches_the_reference_sequence() {
        let mut r = Rng { s: [1, 2, 3, 4] };
        let got: Vec<u64> = (0..4).map(|_| r.next_u64()).collect();
        assert_eq!(
            got,
            [11520, 0, 1509978240, 1215971899390074240],
            "xoshiro256** from {{1,2,3,4}}"
        );
    }

    /// splitmix64's first output for seed 0 (the published test value).
    #[test]
    fn splitmix_seeds_as_published() {
        let r = Rng::new(0);
        assert_eq!(r.s[0], 0xE220_A839_7B1D_CDAF);
    }

    /// Uniform draws have mean ½ and variance 1/12 (within 5 standard errors).
    #[test]
    fn unit_is_uniform() {
        let mut r = Rng::new(42);
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| r.unit()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let se = (1.0 / 12.0 / n as f64).sqrt();
        assert!((mean - 0.5).abs() < 5.0 * se, "mean {mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.005, "variance {var}");
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
    }
}
