//! Viscous drag (reference §4.1): `f = −k v`.
//!
//! [`Drag`] acts on every particle with one coefficient; [`ParticleDrag`] on
//! one particle. Drag dissipates energy and has `∂f/∂v = −k I`, `∂f/∂x = 0`.
//! The notes recommend a little drag on every particle for stability.

use super::{Force, ForceContext, JacobianSink, Stiffness};
use crate::{SimError, Vec3};
use nalgebra::Matrix3;

/// Global viscous drag `fᵢ = −k vᵢ` on every particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drag {
    /// Drag coefficient `k` (N·s/m), `k ≥ 0`.
    pub k: f64,
}

impl Drag {
    /// Drag with coefficient `k` on every particle.
    pub fn new(k: f64) -> Self {
        Self { k }
    }
}

impl Force for Drag {
    type Cache = ();

    fn kind(&self) -> &'static str {
        "drag"
    }

    fn particles(&self) -> &[usize] {
        &[]
    }

    fn validate(&self) -> Result<(), SimError> {
        crate::error::check_non_negative("drag", "k", self.k)
    }

    fn apply(&self, ctx: &ForceContext, f: &mut [Vec3]) {
        for (fi, vi) in f.iter_mut().zip(ctx.v) {
            *fi -= vi * self.k;
        }
    }

    fn add_jacobians(&self, ctx: &ForceContext, _mode: Stiffness, sink: &mut dyn JacobianSink) {
        let dv = Matrix3::identity() * -self.k;
        for i in 0..ctx.x.len() {
            sink.add_block(i, i, &Matrix3::zeros(), &dv);
        }
    }

    fn has_jacobians(&self) -> bool {
        true
    }
}

/// Viscous drag `f = −k v` on one particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleDrag {
    /// The particle.
    pub particle: usize,
    /// Drag coefficient `k` (N·s/m), `k ≥ 0`.
    pub k: f64,
}

impl ParticleDrag {
    /// Drag with coefficient `k` on `particle`.
    pub fn new(particle: usize, k: f64) -> Self {
        Self { particle, k }
    }
}

impl Force for ParticleDrag {
    type Cache = ();

    fn kind(&self) -> &'static str {
        "particle drag"
    }

    fn particles(&self) -> &[usize] {
        std::slice::from_ref(&self.particle)
    }

    fn validate(&self) -> Result<(), SimError> {
        crate::error::check_non_negative("particle drag", "k", self.k)
    }

    fn apply(&self, ctx: &ForceContext, f: &mut [Vec3]) {
        f[self.particle] -= ctx.v[self.particle] * self.k;
    }

    fn add_jacobians(&self, _ctx: &ForceContext, _mode: Stiffness, sink: &mut dyn JacobianSink) {
        let dv = Matrix3::identity() * -self.k;
        sink.add_block(self.particle, self.particle, &Matrix3::zeros(), &dv);
    }

    fn has_jacobians(&self) -> bool {
        true
    }
}
