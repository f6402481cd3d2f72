//! A plane collider (reference §7.1): a point `P` on the plane, the inward
//! unit normal `N` (pointing to the legal side), a coefficient of
//! restitution `r` and a friction model.
//!
//! ```text
//! d(X) = (X − P)·N      > 0 inside, < 0 penetrating, = 0 in contact
//! xₙ = (N·x) N,  xₜ = x − xₙ        (normal and tangential parts)
//! ```
//!
//! The normal is normalised on construction; a zero-length or non-finite
//! normal is refused with [`SimError::InvalidPlaneNormal`], a restitution
//! outside `[0, 1]` or a negative (or non-finite) friction coefficient with
//! [`SimError::InvalidParameter`].

use crate::error::{check_non_negative, check_vector};
use crate::{SimError, Vec3};

const OWNER: &str = "plane collider";

/// How a plane resists tangential motion of a particle touching it.
///
/// In resting contact the friction acts as a force inside the derivative
/// evaluation (see [`collide`](crate::collide)); at an impact it acts on the
/// velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Friction {
    /// Frictionless: only the normal velocity and force are affected.
    None,
    /// The reference's linear model (§7.3): in contact,
    /// `f_fr = −k_f (−f·N) vₜ`, a drag proportional to the normal load.
    Linear {
        /// Friction coefficient `k_f ≥ 0` (s/m: load × speed → force).
        k_f: f64,
    },
    /// A non-slip surface: `vₜ` is zeroed at contact, and in resting
    /// contact the tangential force is cancelled too, so the particle stays
    /// where it touched.
    NonSlip,
    /// Coulomb friction with a static and a kinetic coefficient,
    /// `0 ≤ μ_k ≤ μ_s`. Sliding: `f_fr = −μ_k |fₙ| vₜ/|vₜ|`; sticking (slower
    /// than the stick speed of [`ContactSettings`](crate::collide::ContactSettings)):
    /// held in place while `|f_t| ≤ μ_s |fₙ|`.
    Coulomb {
        /// Static coefficient `μ_s ≥ μ_k` (dimensionless).
        mu_s: f64,
        /// Kinetic coefficient `μ_k ≥ 0` (dimensionless).
        mu_k: f64,
    },
}

impl Friction {
    /// Check the coefficients: finite and `≥ 0`, and `μ_k ≤ μ_s` for Coulomb.
    pub fn validate(&self) -> Result<(), SimError> {
        match *self {
            Friction::None | Friction::NonSlip => Ok(()),
            Friction::Linear { k_f } => check_non_negative(OWNER, "k_f", k_f),
            Friction::Coulomb { mu_s, mu_k } => {
                check_non_negative(OWNER, "mu_s", mu_s)?;
                check_non_negative(OWNER, "mu_k", mu_k)?;
                if mu_k <= mu_s {
                    Ok(())
                } else {
                    Err(SimError::InvalidParameter {
                        owner: OWNER,
                        parameter: "mu_k",
                        expected: "≤ mu_s",
                        value: mu_k,
                    })
                }
            }
        }
    }
}

/// A plane that particles bounce off, rest and slide on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneCollider {
    point: Vec3,
    normal: Vec3,
    restitution: f64,
    friction: Friction,
}

impl PlaneCollider {
    /// The plane through `point` with inward normal `normal` (any non-zero
    /// finite length; it is normalised), restitution `0 ≤ r ≤ 1`, and no
    /// friction.
    ///
    /// ```
    /// use phasespace_sim::{collide::PlaneCollider, SimError, Vec3};
    /// let floor = PlaneCollider::new(Vec3::zeros(), Vec3::new(0.0, 2.0, 0.0), 0.5)?;
    /// assert_eq!(floor.normal(), Vec3::y());
    /// assert!(PlaneCollider::new(Vec3::zeros(), Vec3::zeros(), 0.5).is_err());
    /// # Ok::<(), SimError>(())
    /// ```
    pub fn new(point: Vec3, normal: Vec3, restitution: f64) -> Result<Self, SimError> {
        check_vector(OWNER, "point", &point)?;
        let length = normal.norm();
        if !(length.is_finite() && length > 0.0) {
            return Err(SimError::InvalidPlaneNormal {
                normal: [normal.x, normal.y, normal.z],
            });
        }
        let plane = Self {
            point,
            normal: normal / length,
            restitution,
            friction: Friction::None,
        };
        check_restitution(restitution)?;
        Ok(plane)
    }

    /// A horizontal floor at height `y` with normal `+y`.
    pub fn floor(y: f64, restitution: f64) -> Result<Self, SimError> {
        Self::new(Vec3::new(0.0, y, 0.0), Vec3::y(), restitution)
    }

    /// The same plane with friction model `friction` (checked).
    pub fn with_friction(mut self, friction: Friction) -> Result<Self, SimError> {
        friction.validate()?;
        self.friction = friction;
        Ok(self)
    }

    /// The same plane with restitution `r` (checked: `0 ≤ r ≤ 1`).
    pub fn with_restitution(mut self, r: f64) -> Result<Self, SimError> {
        check_restitution(r)?;
        self.restitution = r;
        Ok(self)
    }

    /// The point `P` on the plane (m).
    pub fn point(&self) -> Vec3 {
        self.point
    }

    /// The inward unit normal `N`.
    pub fn normal(&self) -> Vec3 {
        self.normal
    }

    /// The coefficient of restitution `r`.
    pub fn restitution(&self) -> f64 {
        self.restitution
    }

    /// The friction model.
    pub fn friction(&self) -> Friction {
        self.friction
    }

    /// Signed distance `d = (X − P)·N` (m): positive inside, negative when
    /// penetrating.
    #[inline]
    pub fn distance(&self, x: &Vec3) -> f64 {
        (x - self.point).dot(&self.normal)
    }
}

fn check_restitution(r: f64) -> Result<(), SimError> {
    if (0.0..=1.0).contains(&r) {
        Ok(())
    } else {
        Err(SimError::InvalidParameter {
            owner: OWNER,
            parameter: "restitution",
            expected: "in [0, 1]",
            value: r,
        })
    }
}
