//! The three behaviour functions of `shared/scenes/README.md` §4 and their
//! inputs, shared by `benches/derivatives.rs` and the harness library of
//! `benches/external/ffi` (`#[path]`-included; not a benchmark target
//! itself): coordinates uniform in [-1, 1], the parameter uniform in
//! [0, 1], from xorshift64* seeded 0x9E3779B97F4A7C15, drawn per set as the
//! coordinates then the parameter; 256 sets.

use phasespace::prelude::*;

#[constraint]
pub fn dist(a: Vec3, b: Vec3, r: f64) -> f64 {
    (a - b).norm() - r
}

#[constraint]
pub fn area(a: Vec3, b: Vec3, c: Vec3, a0: f64) -> f64 {
    0.5 * (b - a).cross(&(c - a)).norm() - a0
}

#[constraint]
pub fn dihedral(a: Vec3, b: Vec3, c: Vec3, d: Vec3, theta0: f64) -> f64 {
    let b1 = b - a;
    let b2 = c - b;
    let b3 = d - c;
    let n1 = b1.cross(&b2);
    let n2 = b2.cross(&b3);
    let m1 = n1.cross(&(b2 / b2.norm()));
    m1.dot(&n2).atan2(n1.dot(&n2)) - theta0
}

/// Input sets cycled through.
pub const SETS: usize = 256;

/// xorshift64*.
struct XorShift64Star(u64);

impl XorShift64Star {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The input sets of a function of `N` particles.
pub fn inputs<const N: usize>() -> Vec<([Vec3; N], f64)> {
    let mut rng = XorShift64Star(0x9E37_79B9_7F4A_7C15);
    (0..SETS)
        .map(|_| {
            let x = std::array::from_fn(|_| {
                Vec3::new(
                    rng.unit() * 2.0 - 1.0,
                    rng.unit() * 2.0 - 1.0,
                    rng.unit() * 2.0 - 1.0,
                )
            });
            (x, rng.unit())
        })
        .collect()
}
