//! A fixed particle: an anchor or a pivot, `x(t) = p`, `v(t) = 0`.

use super::{Controller, Kinematics};
use crate::{error, SimError, Vec3};

/// Holds a particle at a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fixed {
    /// Where the particle is held (m).
    pub at: Vec3,
}

impl Fixed {
    /// Hold a particle at `at`.
    pub fn new(at: Vec3) -> Self {
        Self { at }
    }
}

impl Controller for Fixed {
    fn kind(&self) -> &'static str {
        "fixed"
    }

    fn at(&self, _t: f64) -> Kinematics {
        Kinematics {
            x: self.at,
            v: Vec3::zeros(),
            a: Vec3::zeros(),
        }
    }

    fn validate(&self) -> Result<(), SimError> {
        error::check_vector("fixed", "position", &self.at)
    }

    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(*self)
    }
}
