//! Implicit midpoint, linearly implicit by default, with the force
//! Jacobians.
//!
//! # Theory
//!
//! The implicit midpoint rule evaluates the forces at the midpoint of the
//! step:
//!
//! ```text
//! M Δv = h f( (x₀ + x₁)/2, (v₀ + v₁)/2, t₀ + h/2 )
//! v₁ = v₀ + Δv,   x₁ = x₀ + h (v₀ + v₁)/2
//! ```
//!
//! It is the θ-method of [`BackwardEuler`](super::BackwardEuler)'s module
//! with θ = ½; linearising about `(x₀, v₀)` at `t₀ + h/2` gives
//!
//! ```text
//! (M − h/2 D − h²/4 K) Δv = h ( f₀ + h/2 K v₀ )
//! ```
//!
//! with the same filtered solve of controlled particles and the same
//! optional Newton iterations.
//!
//! # Order and stability
//!
//! Order 2 (Gauss–Legendre with one stage), symmetric and symplectic when
//! solved exactly; A-stable with `R(z) = (1 + z/2)/(1 − z/2)`, `|R(iy)| = 1`:
//! undamped oscillations of every frequency neither grow nor decay (energy
//! of a linear conservative system is conserved exactly), where backward
//! Euler damps them. Not L-stable: the stiffest modes are not damped, they
//! alternate sign (`R → −1`), so a stiff scene keeps ringing at its highest
//! frequency unless it has physical damping — the stability/accuracy
//! trade-off against backward Euler.
//!
//! The linearised step is second order only with the exact Jacobians of
//! the forces (for a linear force they are, in either
//! [`Stiffness`](crate::force::Stiffness) mode); with an approximate
//! `K̃` (the definite form, where springs are compressed or damped) its
//! local error has a term `h²/2 (K − K̃) v`, first order globally, unless
//! the Newton iteration is run to convergence.

use super::backward_euler::{ImplicitSettings, ImplicitStats, ThetaMethod};
use super::Integrator;
use crate::{ParticleSystem, SimError};

/// Implicit midpoint (order 2, A-stable, symplectic).
#[derive(Clone, Debug)]
pub struct ImplicitMidpoint {
    method: ThetaMethod,
}

impl Default for ImplicitMidpoint {
    fn default() -> Self {
        Self::new()
    }
}

impl ImplicitMidpoint {
    /// Implicit midpoint with the default settings ([`ImplicitSettings::new`]).
    pub fn new() -> Self {
        Self::with_settings(ImplicitSettings::new())
    }

    /// Implicit midpoint with `settings`.
    pub fn with_settings(settings: ImplicitSettings) -> Self {
        Self {
            method: ThetaMethod::new(0.5, "implicit-midpoint", settings),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &ImplicitSettings {
        &self.method.settings
    }

    /// Change the settings.
    pub fn settings_mut(&mut self) -> &mut ImplicitSettings {
        &mut self.method.settings
    }

    /// Work counters since creation or [`reset_stats`](Self::reset_stats).
    pub fn stats(&self) -> &ImplicitStats {
        &self.method.stats
    }

    /// Zero the work counters.
    pub fn reset_stats(&mut self) {
        self.method.reset_stats();
    }
}

impl Integrator for ImplicitMidpoint {
    fn name(&self) -> &'static str {
        "implicit-midpoint"
    }

    fn order(&self) -> u32 {
        2
    }

    fn step(&mut self, sys: &mut ParticleSystem, dt: f64) -> Result<(), SimError> {
        self.method.step(sys, dt)
    }

    /// The warm start `Δv` and the solver strategy's memory.
    fn save(&self, sys: &ParticleSystem) -> Vec<f64> {
        self.method.save(sys)
    }

    fn restore(&mut self, sys: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        self.method.restore(sys, saved)
    }
}
