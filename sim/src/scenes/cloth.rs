//! The `cloth-N` scene: a hanging mass-spring cloth (shared/scenes §1).
//!
//! `N × N` particles on a grid of spacing `h = 1/(N − 1)`, particle
//! `(i, j)` (row `i` from the top) at `(j h, −i h, 0)` with mass `1/N²`; the
//! two top corners fixed. Springs of eq. 1 in the canonical order:
//! structural right and down, the two shears, bend right and down, each
//! group row-major; `ks = 2000 (16/N)²`, `kd = 2·10⁻⁴ ks`. Gravity
//! `(0, −9.81, 0)` and drag `−(1/N²) v` on every particle. Semi-implicit
//! Euler with `dt = 1/2000` s, 2000 steps by default.

use crate::{DampedSpring, Drag, Gravity, ParticleSystem, SimError, Vec3};

/// The scene's time step (s).
pub const DT: f64 = 1.0 / 2000.0;

/// The scene's default number of steps (one simulated second).
pub const STEPS: usize = 2000;

/// The cloth-N scene's parameters, derived from `n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cloth {
    /// Particles per side, `n ≥ 3`.
    pub n: usize,
}

impl Cloth {
    /// The cloth with `n × n` particles. Errors for `n < 3`.
    pub fn new(n: usize) -> Result<Self, SimError> {
        if n < 3 {
            return Err(SimError::InvalidParameter {
                owner: "cloth scene",
                parameter: "n",
                expected: "≥ 3",
                value: n as f64,
            });
        }
        Ok(Self { n })
    }

    /// Grid spacing `h = 1/(N − 1)` (m).
    pub fn spacing(&self) -> f64 {
        1.0 / (self.n - 1) as f64
    }

    /// Spring constant `ks = 2000 (16/N)²` (N/m).
    pub fn ks(&self) -> f64 {
        let r = 16.0 / self.n as f64;
        2000.0 * r * r
    }

    /// Spring damping `kd = 2·10⁻⁴ s · ks` (N·s/m).
    pub fn kd(&self) -> f64 {
        2e-4 * self.ks()
    }

    /// Particle mass `1/N²` (kg).
    pub fn mass(&self) -> f64 {
        1.0 / (self.n * self.n) as f64
    }

    /// Number of springs `S(N) = 2N(N−1) + 2(N−1)² + 2N(N−2)`.
    pub fn spring_count(&self) -> usize {
        let n = self.n;
        2 * n * (n - 1) + 2 * (n - 1) * (n - 1) + 2 * n * (n - 2)
    }

    /// The springs in the canonical order, with the scene's constants
    /// scaled by `stiffness` (1 for the scene itself).
    pub fn springs(&self, stiffness: f64) -> Vec<DampedSpring> {
        let n = self.n;
        let h = self.spacing();
        let (ks, kd) = (self.ks() * stiffness, self.kd() * stiffness);
        let p = |i: usize, j: usize| i * n + j;
        let mut s = Vec::with_capacity(self.spring_count());
        let mut add = |a, b, r| s.push(DampedSpring::new(a, b, r, ks, kd));
        for i in 0..n {
            for j in 0..n - 1 {
                add(p(i, j), p(i, j + 1), h);
            }
        }
        for i in 0..n - 1 {
            for j in 0..n {
                add(p(i, j), p(i + 1, j), h);
            }
        }
        let diag = h * 2f64.sqrt();
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                add(p(i, j), p(i + 1, j + 1), diag);
            }
        }
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                add(p(i, j + 1), p(i + 1, j), diag);
            }
        }
        for i in 0..n {
            for j in 0..n - 2 {
                add(p(i, j), p(i, j + 2), 2.0 * h);
            }
        }
        for i in 0..n - 2 {
            for j in 0..n {
                add(p(i, j), p(i + 2, j), 2.0 * h);
            }
        }
        s
    }

    /// The scene as a particle system (springs scaled by `stiffness`, 1 for
    /// the scene itself).
    pub fn system_with_stiffness(&self, stiffness: f64) -> Result<ParticleSystem, SimError> {
        let n = self.n;
        let h = self.spacing();
        let mut sys = ParticleSystem::new();
        for i in 0..n {
            for j in 0..n {
                sys.add_particle(
                    self.mass(),
                    Vec3::new(j as f64 * h, -(i as f64) * h, 0.0),
                    Vec3::zeros(),
                )?;
            }
        }
        sys.fix(0)?;
        sys.fix(n - 1)?;
        for s in self.springs(stiffness) {
            sys.add_force(s)?;
        }
        sys.add_force(Gravity::new(Vec3::new(0.0, -9.81, 0.0)))?;
        sys.add_force(Drag::new(self.mass()))?;
        Ok(sys)
    }

    /// The scene as a particle system.
    pub fn system(&self) -> ParticleSystem {
        self.system_with_stiffness(1.0)
            .expect("the scene's constants are valid")
    }

    /// Index of the bottom-left particle `(N − 1, 0)`.
    pub fn corner(&self) -> usize {
        (self.n - 1) * self.n
    }
}

/// The scene's checksum: `Σ (x + y + z)` over all particles.
pub fn checksum(sys: &ParticleSystem) -> f64 {
    sys.positions().iter().map(|p| p.x + p.y + p.z).sum()
}
