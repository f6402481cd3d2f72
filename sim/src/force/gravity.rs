//! Uniform gravity (reference §4.1): `fᵢ = mᵢ g` on every particle.
//!
//! Its potential is `E = −Σᵢ mᵢ g·xᵢ`; its Jacobians `∂f/∂x` and `∂f/∂v`
//! are zero, so it adds no block to an implicit solve.

use super::{Force, ForceContext, PotentialKind};
use crate::{SimError, Vec3};

/// Uniform gravitational acceleration `g` (m/s²) acting on every particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gravity {
    /// The acceleration, for example `(0, −9.81, 0)`.
    pub g: Vec3,
}

impl Gravity {
    /// Gravity with acceleration `g`.
    pub fn new(g: Vec3) -> Self {
        Self { g }
    }

    /// Earth gravity along `−y`: `g = (0, −9.81, 0)` m/s².
    pub fn earth() -> Self {
        Self::new(Vec3::new(0.0, -9.81, 0.0))
    }
}

impl Force for Gravity {
    type Cache = ();

    fn kind(&self) -> &'static str {
        "gravity"
    }

    fn particles(&self) -> &[usize] {
        &[]
    }

    fn validate(&self) -> Result<(), SimError> {
        crate::error::check_vector("gravity", "g", &self.g)
    }

    fn apply(&self, ctx: &ForceContext, f: &mut [Vec3]) {
        for (fi, &m) in f.iter_mut().zip(ctx.mass) {
            *fi += self.g * m;
        }
    }

    fn potential_kind(&self) -> PotentialKind {
        PotentialKind::Gravitational
    }

    /// The Jacobians are zero (the default `add_jacobians`, which adds no
    /// block, is exact).
    fn has_jacobians(&self) -> bool {
        true
    }

    fn potential_energy(&self, ctx: &ForceContext) -> f64 {
        -ctx.x
            .iter()
            .zip(ctx.mass)
            .map(|(x, &m)| m * self.g.dot(x))
            .sum::<f64>()
    }
}
