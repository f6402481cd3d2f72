//! The `oscillator` scene: a 1-D damped harmonic oscillator.
//!
//! ```text
//! m x'' + c x' + k x = 0,   m = 1 kg, k = 100 N/m, c = 0.5 N·s/m
//! x(0) = 1 m, v(0) = 0, t ∈ [0, 10] s
//! ω₀ = √(k/m) = 10,  ζ = c / (2√(km)) = 0.025,  ω_d = ω₀ √(1 − ζ²)
//! x(t) = e^{−ζω₀t} ( x₀ cos ω_d t + (v₀ + ζω₀x₀)/ω_d sin ω_d t )
//! ```
//!
//! Built as one particle pulled toward the origin by a zero-rest-length
//! damped spring ([`MouseSpring`], `f = −k x − c v`), moving along x. The
//! undamped variant has `c = 0`, `x(t) = cos 10t` and conserves
//! `E = v²/2 + 50 x² = 50`.

use crate::{MouseSpring, ParticleSystem, Vec3};

/// Parameters of the oscillator scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Oscillator {
    /// Mass (kg).
    pub m: f64,
    /// Stiffness (N/m).
    pub k: f64,
    /// Damping (N·s/m).
    pub c: f64,
    /// Initial position (m).
    pub x0: f64,
    /// Initial velocity (m/s).
    pub v0: f64,
}

/// Duration of the scene's run (s).
pub const DURATION: f64 = 10.0;

impl Oscillator {
    /// The damped scene: `m = 1, k = 100, c = 0.5, x₀ = 1, v₀ = 0`.
    pub fn damped() -> Self {
        Self {
            m: 1.0,
            k: 100.0,
            c: 0.5,
            x0: 1.0,
            v0: 0.0,
        }
    }

    /// The undamped variant, `c = 0`.
    pub fn undamped() -> Self {
        Self {
            c: 0.0,
            ..Self::damped()
        }
    }

    /// The particle system: particle 0 on the x axis.
    pub fn system(&self) -> ParticleSystem {
        let mut sys = ParticleSystem::new();
        let p = sys
            .add_particle(
                self.m,
                Vec3::new(self.x0, 0.0, 0.0),
                Vec3::new(self.v0, 0.0, 0.0),
            )
            .expect("the scene's constants are valid");
        sys.add_force(MouseSpring::new(p, Vec3::zeros(), self.k, self.c))
            .expect("the scene's constants are valid");
        sys
    }

    /// The closed-form position `x(t)` (valid for `ζ < 1`).
    pub fn position(&self, t: f64) -> f64 {
        let w0 = (self.k / self.m).sqrt();
        let zeta = self.c / (2.0 * (self.k * self.m).sqrt());
        let wd = w0 * (1.0 - zeta * zeta).sqrt();
        let decay = (-zeta * w0 * t).exp();
        decay * (self.x0 * (wd * t).cos() + (self.v0 + zeta * w0 * self.x0) / wd * (wd * t).sin())
    }

    /// The closed-form velocity `v(t) = x'(t)`.
    pub fn velocity(&self, t: f64) -> f64 {
        let w0 = (self.k / self.m).sqrt();
        let zeta = self.c / (2.0 * (self.k * self.m).sqrt());
        let wd = w0 * (1.0 - zeta * zeta).sqrt();
        let a = self.x0;
        let b = (self.v0 + zeta * w0 * self.x0) / wd;
        let decay = (-zeta * w0 * t).exp();
        let (s, c) = (wd * t).sin_cos();
        decay * (-zeta * w0 * (a * c + b * s) + wd * (-a * s + b * c))
    }

    /// The mechanical energy `½ m v² + ½ k x²`.
    pub fn energy(&self, x: f64, v: f64) -> f64 {
        0.5 * self.m * v * v + 0.5 * self.k * x * x
    }
}

/// The scene's sample times `t_k = 10 k / 999`, `k = 0..999`.
pub fn sample_times() -> Vec<f64> {
    (0..1000).map(|k| DURATION * k as f64 / 999.0).collect()
}
