//! Collision response (reference §7.2): what happens to a particle that
//! reaches a plane, and the two policies for *when* it happens.
//!
//! At an impact (on the plane, `vₙ = N·v < 0`) the normal velocity is
//! reflected and scaled by the restitution,
//!
//! ```text
//! vₙ⁺ = −r vₙ,   and vₙ⁺ = 0 when −r vₙ ≤ v_rest (the particle comes to rest),
//! v_rest = max(rest_speed, aₙ dt)
//! ```
//!
//! where `aₙ` is the particle's acceleration into the plane just before the
//! impact (estimated from its velocity change over the sub-step) and `dt`
//! the step: a rebound that would be back on the plane within about two
//! steps is below what the integrator resolves. Without this an explicit
//! method, which gains `≈ g dt` of rebound speed per flight, would bounce
//! forever at `vₙ ≈ g dt/(1 − r)` instead of coming to rest.
//!
//! and the tangential velocity `vₜ` is changed by the plane's friction:
//! unchanged for [`Friction::None`] and [`Friction::Linear`] (a force law,
//! acting only in contact), zeroed by [`Friction::NonSlip`], and for
//! [`Friction::Coulomb`] reduced by the Coulomb bound on the tangential
//! impulse, `|Δvₜ| = min(|vₜ|, μ_k |Δvₙ|)` with `Δvₙ = vₙ⁺ − vₙ`. None of them
//! increases the kinetic energy when `r ≤ 1`.
//!
//! The policy ([`Policy`]) decides where the particle is when this is
//! applied: at the located instant of contact (rollback), or wherever the
//! step left it, moved back onto the plane (displacement).

use super::plane::{Friction, PlaneCollider};
use crate::Vec3;

/// How a [`Colliding`](super::Colliding) integrator handles a particle
/// found behind a plane after a step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Policy {
    /// Locate the instant of contact between the old and the new state,
    /// roll the *whole system* back to it, apply the response there and
    /// integrate the rest of the step; several collisions within one step
    /// are handled in time order. Accurate (the bounce happens where it
    /// should, energy is only lost through `r`), at the cost of extra
    /// sub-steps of the whole system per collision.
    #[default]
    Rollback,
    /// Move each penetrating particle onto the plane (along `N`) and apply
    /// the response there. No extra evaluations, but the bounce happens up
    /// to one step late and the displacement changes the potential energy
    /// by up to `|f|·depth`.
    Displace,
}

/// What happened to a particle at a plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EventKind {
    /// An impact at the located instant of contact (rollback).
    Impact,
    /// A particle found behind the plane, moved onto it and responded to
    /// (displacement, or penetration at the start of a step).
    Displaced,
    /// A Coulomb contact stopped sliding and now sticks.
    Stop,
}

/// One response of one particle to one plane, as recorded by
/// [`Colliding::events`](super::Colliding::events).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionEvent {
    /// When it was applied (s).
    pub time: f64,
    /// The particle.
    pub particle: usize,
    /// The plane's index in [`ParticleSystem::planes`](crate::ParticleSystem::planes).
    pub plane: usize,
    /// What happened.
    pub kind: EventKind,
    /// Velocity just before (m/s).
    pub v_before: Vec3,
    /// Velocity just after (m/s).
    pub v_after: Vec3,
}

/// The velocity after an impact of a particle moving with `v` on `plane`
/// (unchanged when it is not approaching, `N·v ≥ 0`); a rebound slower than
/// `rest` ends at rest.
pub(crate) fn impact_velocity(plane: &PlaneCollider, rest: f64, v: &Vec3) -> Vec3 {
    let n = plane.normal();
    let vn = n.dot(v);
    if vn >= 0.0 {
        return *v;
    }
    let mut out = -plane.restitution() * vn;
    if out <= rest {
        out = 0.0;
    }
    let vt = v - n * vn;
    let vt = match plane.friction() {
        Friction::None | Friction::Linear { .. } => vt,
        Friction::NonSlip => Vec3::zeros(),
        Friction::Coulomb { mu_k, .. } => {
            let speed = vt.norm();
            let cut = mu_k * (out - vn);
            if speed <= cut {
                Vec3::zeros()
            } else {
                vt * (1.0 - cut / speed)
            }
        }
    };
    vt + n * out
}

/// Move `x` onto `plane` along its normal (`x ← x − d N`).
#[inline]
pub(crate) fn project(plane: &PlaneCollider, x: &Vec3) -> Vec3 {
    x - plane.normal() * plane.distance(x)
}
