//! Controlled particles (reference §5).
//!
//! A controlled particle's motion is not governed by forces: it is a
//! [`Controller`]'s function of time. The solver never integrates it. Its
//! position *and velocity* are set from the controller at every derivative
//! evaluation and after every step, so velocity-dependent forces such as
//! damped springs attached to it act correctly. Forces on it are computed
//! and thrown away.
//!
//! * [`Fixed`]: an anchor or pivot, `x(t) = p`, `v(t) = 0`.
//! * [`CircleMotor`]: a particle driven on a circle,
//!   `x(t) = c + R (cos θ e₁ + sin θ e₂)`, `θ = θ₀ + ω t`, so
//!   `v(t) = R ω (−sin θ e₁ + cos θ e₂)`.
//!
//! The set is open: implement [`Controller`] for any path.

mod circle;
mod fixed;

pub use circle::CircleMotor;
pub use fixed::Fixed;

use crate::{SimError, Vec3};

/// The kinematic state a controller prescribes at time `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Position (m).
    pub x: Vec3,
    /// Velocity (m/s), the exact time derivative of the path.
    pub v: Vec3,
    /// Acceleration (m/s²), reported to generic solvers as `v̇`.
    pub a: Vec3,
}

/// A procedural path for a controlled particle.
pub trait Controller: Send + Sync + 'static {
    /// A short name, for errors and reports.
    fn kind(&self) -> &'static str;
    /// The prescribed position, velocity and acceleration at time `t`.
    fn at(&self, t: f64) -> Kinematics;
    /// Check the controller's parameters.
    fn validate(&self) -> Result<(), SimError> {
        Ok(())
    }
    /// A boxed copy (systems are cloneable).
    fn clone_box(&self) -> Box<dyn Controller>;
}

impl Clone for Box<dyn Controller> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

impl std::fmt::Debug for dyn Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.kind())
    }
}
