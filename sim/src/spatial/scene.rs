//! The `cloud-N` reference scene of spatial forces, shared by the tests,
//! the benchmarks (`benches/spatial.rs`) and the examples.
//!
//! `N` particles of mass `m = 1 g` on a jittered cubic lattice of spacing
//! `a = 1 cm` (number density `1/a³`, whatever `N`): site `(i, j, k)` of the
//! smallest cube of `⌈N^{1/3}⌉³` sites holding `N`, filled layer by layer,
//! each coordinate displaced uniformly in `±0.3 a`, so no two particles are
//! closer than `0.4 a`. Velocities are uniform in `±v₀` per axis. Particle
//! indices are shuffled (Fisher–Yates), so that index order carries no
//! spatial order, as in a scene that has mixed for a while. Random numbers
//! come from xorshift64* seeded with `0x9E3779B97F4A7C15` (as the scenes of
//! `shared/scenes/README.md`).
//!
//! Forces: one [`PairForce`] over all particles with
//! [`SoftRepulsion`]`(k = 10 N/m, R = a)` and
//! [`ShortRangeAttraction`]`(ε = 2·10⁻⁵ J, r_c = 1.5 a)` on one grid (cutoff
//! `1.5 a`: about 14 neighbours per particle), plus line-of-centres damping
//! `c = 2·10⁻³ N·s/m`. The stiffest pair mode has `ω ≈ √(2 k z / m) ≈ 500 s⁻¹`
//! (`z` the contact count), so symplectic Euler is stable at `dt = 1 ms`.

use super::{PairForce, PairLaw, ShortRangeAttraction, SoftRepulsion};
use crate::{ParticleSystem, SimError, Vec3};

/// Lattice spacing `a` (m).
pub const SPACING: f64 = 0.01;
/// Particle mass (kg).
pub const MASS: f64 = 1e-3;
/// A stable step for symplectic Euler (s).
pub const DT: f64 = 1e-3;

/// The `cloud-N` scene (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cloud {
    /// Number of particles.
    pub n: usize,
    /// Velocity amplitude `v₀` (m/s).
    pub speed: f64,
    /// Seed of the random numbers.
    pub seed: u64,
}

impl Cloud {
    /// `cloud-n` with `v₀ = 0.05 m/s` and the standard seed.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            speed: 0.05,
            seed: 0x9E37_79B9_7F4A_7C15,
        }
    }

    /// Side of the lattice cube (sites).
    pub fn side(&self) -> usize {
        let mut s = (self.n as f64).cbrt().round() as usize;
        while s * s * s < self.n {
            s += 1;
        }
        s.max(1)
    }

    /// Initial positions and velocities, in particle-index order.
    pub fn state(&self) -> (Vec<Vec3>, Vec<Vec3>) {
        let mut rng = XorShift64Star::new(self.seed);
        let side = self.side();
        let mut sites: Vec<usize> = (0..self.n).collect();
        for i in (1..self.n).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            sites.swap(i, j);
        }
        let mut x = Vec::with_capacity(self.n);
        let mut v = Vec::with_capacity(self.n);
        for &site in &sites {
            let (i, j, k) = (site % side, (site / side) % side, site / (side * side));
            let jitter = |rng: &mut XorShift64Star| (rng.uniform() - 0.5) * 0.6 * SPACING;
            let p = Vec3::new(i as f64 * SPACING, j as f64 * SPACING, k as f64 * SPACING);
            x.push(p + Vec3::new(jitter(&mut rng), jitter(&mut rng), jitter(&mut rng)));
            let vel = |rng: &mut XorShift64Star| (rng.uniform() * 2.0 - 1.0) * self.speed;
            v.push(Vec3::new(vel(&mut rng), vel(&mut rng), vel(&mut rng)));
        }
        (x, v)
    }

    /// The scene's pair force.
    pub fn force(&self) -> Result<PairForce<impl PairLaw>, SimError> {
        let law =
            SoftRepulsion::new(10.0, SPACING)?.and(ShortRangeAttraction::new(2e-5, 1.5 * SPACING)?);
        Ok(PairForce::new(law).with_damping(2e-3))
    }

    /// The particle system: particles and the pair force.
    pub fn system(&self) -> Result<ParticleSystem, SimError> {
        let (x, v) = self.state();
        let mut sys = ParticleSystem::new();
        for (x, v) in x.into_iter().zip(v) {
            sys.add_particle(MASS, x, v)?;
        }
        sys.add_force(self.force()?)?;
        Ok(sys)
    }
}

/// xorshift64* (Vigna 2016): the scenes' shared generator.
#[derive(Clone, Debug)]
pub struct XorShift64Star(u64);

impl XorShift64Star {
    /// A generator with a non-zero `seed` (0 is replaced by the standard seed).
    pub fn new(seed: u64) -> Self {
        Self(if seed == 0 {
            0x9E37_79B9_7F4A_7C15
        } else {
            seed
        })
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `[0, 1)` (53 random bits).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}
