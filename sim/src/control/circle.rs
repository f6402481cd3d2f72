//! A motor: a particle driven on a circle at constant angular speed.
//!
//! ```text
//! θ(t) = θ₀ + ω t
//! x(t) = c + R (cos θ e₁ + sin θ e₂)
//! v(t) = R ω (−sin θ e₁ + cos θ e₂)
//! a(t) = −R ω² (cos θ e₁ + sin θ e₂)
//! ```
//!
//! `e₁, e₂` span the circle's plane; by default the x–y plane.

use super::{Controller, Kinematics};
use crate::{error, SimError, Vec3};

/// Drives a particle around a circle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CircleMotor {
    /// Centre `c` (m).
    pub center: Vec3,
    /// Radius `R` (m), `R ≥ 0`.
    pub radius: f64,
    /// Angular speed `ω` (rad/s), positive counter-clockwise from `e₁` to `e₂`.
    pub omega: f64,
    /// Phase `θ₀` at `t = 0` (rad).
    pub phase: f64,
    /// First in-plane unit axis `e₁`.
    pub e1: Vec3,
    /// Second in-plane unit axis `e₂`, orthogonal to `e₁`.
    pub e2: Vec3,
}

impl CircleMotor {
    /// A motor in the x–y plane.
    pub fn new(center: Vec3, radius: f64, omega: f64, phase: f64) -> Self {
        Self {
            center,
            radius,
            omega,
            phase,
            e1: Vec3::x(),
            e2: Vec3::y(),
        }
    }

    /// A motor in the plane with unit normal `normal` (through `center`).
    /// Returns `None` for a zero or non-finite normal.
    pub fn in_plane(
        center: Vec3,
        normal: Vec3,
        radius: f64,
        omega: f64,
        phase: f64,
    ) -> Option<Self> {
        let n = normal.try_normalize(1e-300)?;
        let helper = if n.x.abs() < 0.9 {
            Vec3::x()
        } else {
            Vec3::y()
        };
        let e1 = (helper - n * n.dot(&helper)).normalize();
        let e2 = n.cross(&e1);
        Some(Self {
            center,
            radius,
            omega,
            phase,
            e1,
            e2,
        })
    }

    /// The angle at time `t`.
    pub fn angle(&self, t: f64) -> f64 {
        self.phase + self.omega * t
    }
}

impl Controller for CircleMotor {
    fn kind(&self) -> &'static str {
        "circle motor"
    }

    fn at(&self, t: f64) -> Kinematics {
        let (s, c) = self.angle(t).sin_cos();
        let radial = self.e1 * c + self.e2 * s;
        let tangent = self.e2 * c - self.e1 * s;
        Kinematics {
            x: self.center + radial * self.radius,
            v: tangent * (self.radius * self.omega),
            a: radial * (-self.radius * self.omega * self.omega),
        }
    }

    fn validate(&self) -> Result<(), SimError> {
        error::check_vector("circle motor", "center", &self.center)?;
        error::check_non_negative("circle motor", "radius", self.radius)?;
        error::check_finite("circle motor", "omega", self.omega)?;
        error::check_finite("circle motor", "phase", self.phase)?;
        error::check_vector("circle motor", "e1", &self.e1)?;
        error::check_vector("circle motor", "e2", &self.e2)?;
        let orthonormal = (self.e1.norm() - 1.0).abs() < 1e-9
            && (self.e2.norm() - 1.0).abs() < 1e-9
            && self.e1.dot(&self.e2).abs() < 1e-9;
        if orthonormal {
            Ok(())
        } else {
            Err(SimError::InvalidParameter {
                owner: "circle motor",
                parameter: "axes e1, e2",
                expected: "orthonormal",
                value: self.e1.dot(&self.e2),
            })
        }
    }

    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(*self)
    }
}
