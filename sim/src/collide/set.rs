//! The colliders of a system: its planes and the contact thresholds.
//!
//! A [`ParticleSystem`] holds them as `Option<Box<ColliderSet>>`: `None`
//! until the first plane is added, so a scene without planes pays one
//! branch on `None` per force evaluation and nothing else.

use super::plane::PlaneCollider;
use crate::error::SimError;
use crate::{ParticleSystem, Vec3};

/// Thresholds that decide when a particle is *on* a plane and *resting*
/// on it (reference §7.3: "on the collision surface, with zero normal
/// velocity").
///
/// The defaults suit scenes in metres and seconds with coordinates of order
/// 1–100: well above rounding (`10⁻¹⁶ × |x|`), well below anything visible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactSettings {
    /// A particle with `|d| ≤ tolerance` is on the plane (m). Default `1e-9`.
    pub tolerance: f64,
    /// A particle on a plane with `|vₙ| ≤ rest_speed` is in resting contact
    /// (m/s); an impact slower than this, or a bounce that would leave
    /// slower than this, ends at rest (`vₙ = 0`), which also ends the
    /// infinite bounce sequence of `r < 1` after finitely many bounces.
    /// Default `1e-3`.
    pub rest_speed: f64,
    /// A Coulomb contact sliding slower than this sticks (m/s): `vₜ` is
    /// zeroed and static friction holds while `|f_t| ≤ μ_s |fₙ|`. Default
    /// `1e-6`.
    pub stick_speed: f64,
}

impl Default for ContactSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-9,
            rest_speed: 1e-3,
            stick_speed: 1e-6,
        }
    }
}

impl ContactSettings {
    /// Check that every threshold is finite and positive.
    pub fn validate(&self) -> Result<(), SimError> {
        for (parameter, value) in [
            ("tolerance", self.tolerance),
            ("rest_speed", self.rest_speed),
            ("stick_speed", self.stick_speed),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::InvalidParameter {
                    owner: "contact settings",
                    parameter,
                    expected: "positive and finite",
                    value,
                });
            }
        }
        Ok(())
    }
}

/// The planes of a system and its contact thresholds.
#[derive(Clone, Debug, Default)]
pub struct ColliderSet {
    pub(crate) planes: Vec<PlaneCollider>,
    pub(crate) settings: ContactSettings,
    /// Per particle, during a step of the collision stepper: the Coulomb
    /// plane it slides on and the direction `û₀` of its sliding velocity at
    /// the start of the step (see [`contact`](super::contact)). Empty
    /// outside such steps.
    pub(crate) slip: Vec<Option<(usize, Vec3)>>,
}

impl ColliderSet {
    /// The planes, in the order they were added.
    pub fn planes(&self) -> &[PlaneCollider] {
        &self.planes
    }

    /// The contact thresholds.
    pub fn settings(&self) -> &ContactSettings {
        &self.settings
    }
}

/// Plane colliders on the structured view of the system.
impl ParticleSystem {
    /// Add a plane collider; returns its index among [`planes`](Self::planes).
    ///
    /// Planes act in two places: the contact force of resting contact is
    /// part of every force evaluation (so every integrator sees it), and
    /// impacts are handled between steps by a
    /// [`Colliding`](crate::collide::Colliding) integrator.
    pub fn add_plane(&mut self, plane: PlaneCollider) -> usize {
        let set = self.colliders.get_or_insert_with(Default::default);
        set.planes.push(plane);
        let index = set.planes.len() - 1;
        self.touch();
        index
    }

    /// The plane colliders (empty for a scene without planes).
    pub fn planes(&self) -> &[PlaneCollider] {
        self.colliders.as_deref().map_or(&[], |c| &c.planes)
    }

    /// Replace plane `index` (for example to move a wall). Errors with
    /// [`SimError::PlaneOutOfRange`] for an unknown index.
    pub fn set_plane(&mut self, index: usize, plane: PlaneCollider) -> Result<(), SimError> {
        let len = self.planes().len();
        match self
            .colliders
            .as_deref_mut()
            .and_then(|c| c.planes.get_mut(index))
        {
            Some(slot) => *slot = plane,
            None => return Err(SimError::PlaneOutOfRange { index, len }),
        }
        self.touch();
        Ok(())
    }

    /// Remove every plane: the system goes back to running no collision
    /// code at all.
    pub fn clear_planes(&mut self) {
        self.colliders = None;
        self.touch();
    }

    /// The contact thresholds (defaults when no plane was added yet).
    pub fn contact_settings(&self) -> ContactSettings {
        self.colliders
            .as_deref()
            .map_or_else(ContactSettings::default, |c| c.settings)
    }

    /// Set the contact thresholds (checked: positive and finite).
    pub fn set_contact_settings(&mut self, settings: ContactSettings) -> Result<(), SimError> {
        settings.validate()?;
        self.colliders.get_or_insert_with(Default::default).settings = settings;
        self.touch();
        Ok(())
    }
}
