//! The mouse spring (reference §5): a damped zero-rest-length spring from a
//! particle to a point the caller moves.
//!
//! ```text
//! f = −ks (x − p) − kd (v − ṗ),   E = ks/2 |x − p|²
//! ∂f/∂x = −ks I,  ∂f/∂v = −kd I
//! ```
//!
//! Grabbing a particle through a spring, instead of setting its position,
//! keeps a fast mouse from injecting arbitrary energy (the notes' warning).

use super::{Force, ForceContext, JacobianSink, PotentialKind, Stiffness};
use crate::{error, SimError, Vec3};
use nalgebra::Matrix3;

/// A damped spring pulling `particle` toward a movable `target`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MouseSpring {
    /// The grabbed particle.
    pub particle: usize,
    /// The point the particle is pulled toward (the cursor), in m.
    pub target: Vec3,
    /// The target's velocity `ṗ` (m/s); damping acts on `v − ṗ`.
    pub target_velocity: Vec3,
    /// Stiffness `ks` (N/m).
    pub ks: f64,
    /// Damping `kd` (N·s/m).
    pub kd: f64,
    /// Whether the spring pulls; a released mouse spring is inactive.
    pub active: bool,
}

impl MouseSpring {
    /// An active mouse spring on `particle` toward `target`, target at rest.
    pub fn new(particle: usize, target: Vec3, ks: f64, kd: f64) -> Self {
        Self {
            particle,
            target,
            target_velocity: Vec3::zeros(),
            ks,
            kd,
            active: true,
        }
    }
}

impl Force for MouseSpring {
    type Cache = ();

    fn kind(&self) -> &'static str {
        "mouse spring"
    }

    fn particles(&self) -> &[usize] {
        std::slice::from_ref(&self.particle)
    }

    fn validate(&self) -> Result<(), SimError> {
        error::check_vector("mouse spring", "target", &self.target)?;
        error::check_vector("mouse spring", "target velocity", &self.target_velocity)?;
        error::check_non_negative("mouse spring", "ks", self.ks)?;
        error::check_non_negative("mouse spring", "kd", self.kd)
    }

    #[inline]
    fn apply(&self, ctx: &ForceContext, f: &mut [Vec3]) {
        if self.active {
            let i = self.particle;
            f[i] -=
                (ctx.x[i] - self.target) * self.ks + (ctx.v[i] - self.target_velocity) * self.kd;
        }
    }

    fn potential_kind(&self) -> PotentialKind {
        PotentialKind::Elastic
    }

    fn potential_energy(&self, ctx: &ForceContext) -> f64 {
        if self.active {
            0.5 * self.ks * (ctx.x[self.particle] - self.target).norm_squared()
        } else {
            0.0
        }
    }

    fn add_jacobians(&self, _ctx: &ForceContext, _mode: Stiffness, sink: &mut dyn JacobianSink) {
        if self.active {
            let i = self.particle;
            sink.add_block(
                i,
                i,
                &(Matrix3::identity() * -self.ks),
                &(Matrix3::identity() * -self.kd),
            );
        }
    }

    fn has_jacobians(&self) -> bool {
        true
    }
}
