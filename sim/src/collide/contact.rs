//! Resting contact and friction forces (reference §7.3), added inside every
//! force evaluation after all force objects, so that every integrator, at
//! every stage, sees them.
//!
//! A free particle is *in contact* with plane `(P, N)` when it is on the
//! plane and not moving through it,
//!
//! ```text
//! |d| = |(X − P)·N| ≤ tolerance   and   |vₙ| = |N·v| ≤ rest_speed,
//! ```
//!
//! and the contact is *active* when the applied force `f` (the sum of every
//! force object) pushes it into the plane, `N·f < 0`. An active contact
//! exerts the normal force `f_c = −(N·f) N = λ N` with load `λ = −N·f > 0`,
//! which cancels the normal part of `f`; when `f` points away no force is
//! exerted and the particle leaves (contact breaks by itself).
//!
//! With several planes (corners), the loads `λ_k ≥ 0` solve the small
//! complementarity problem `N_k·(f + Σ_q λ_q N_q) ≥ 0`, `λ_k ≥ 0`, one of
//! them zero, by projected Gauss–Seidel (`λ_k ← max(0, λ_k − N_k·f̃)`): exact
//! after one sweep for mutually orthogonal planes, geometric convergence
//! otherwise ([`MAX_SWEEPS`] sweeps at most).
//!
//! Friction of each active contact, with `vₜ = v − (N·v)N` and `f̃` the
//! force after the normal loads:
//!
//! ```text
//! Linear { k_f }  f̃ += −k_f λ vₜ                          (reference §7.3)
//! NonSlip         f̃ = 0                                    (stays put)
//! Coulomb sliding, |vₜ| > v_s:  f̃ += −μ_k λ vₜ/|vₜ|
//! Coulomb sticking, |vₜ| ≤ v_s: f̃ = 0            if |f̃ₜ| ≤ μ_s λ (static)
//!                               f̃ += −μ_k λ f̃ₜ/|f̃ₜ|  otherwise (breaks away)
//! ```
//!
//! The Coulomb law is regularised at `vₜ = 0` in two ways.
//!
//! * Below the stick speed `v_s`
//!   ([`ContactSettings::stick_speed`](super::ContactSettings::stick_speed))
//!   the direction `vₜ/|vₜ|` (undefined at 0, flipping with rounding) is not
//!   used: the particle sticks, and the collision stepper zeroes `vₜ` of
//!   sticking contacts between steps, so a held particle is exactly at rest.
//! * A particle that stops *within* a step would, at the trial states of
//!   the stages past the stop, see its `vₜ` reversed and the friction
//!   flipped: the stages disagree and the step lands anywhere (for RK4 it
//!   creeps back and forth, never reaching `vₜ = 0`). So during a step of
//!   the collision stepper, a contact that started the step sliding along
//!   `û₀` keeps its friction along `−û₀` at any trial state where `vₜ·û₀ ≤ 0`
//!   (past the stop): the deceleration continues smoothly through zero, the
//!   stepper sees `vₜ·û₀` change sign, locates that instant like an impact,
//!   and stops the particle there. Where `vₜ·û₀ > 0` the exact law
//!   `vₜ/|vₜ|` is used, so curved sliding keeps the integrator's order.

use super::plane::Friction;
use super::set::ColliderSet;
use crate::Vec3;

/// At most this many planes are resolved at once for one particle (a
/// corner of three planes needs three); contacts beyond it are ignored in
/// that evaluation.
pub const MAX_CONTACTS: usize = 8;

/// Projected Gauss–Seidel sweeps for the loads of several contacts.
pub const MAX_SWEEPS: usize = 16;

impl ColliderSet {
    /// Add the contact and friction forces of every active contact to the
    /// accumulators `f`, at positions `x` and velocities `v`. Controlled
    /// particles (`inv_mass = 0`) are skipped.
    pub(crate) fn add_contact_forces(
        &self,
        x: &[Vec3],
        v: &[Vec3],
        inv_mass: &[f64],
        f: &mut [Vec3],
    ) {
        let s = &self.settings;
        let mut contacts = [0usize; MAX_CONTACTS];
        let slip = |i: usize| self.slip.get(i).copied().flatten();
        for (i, fi) in f.iter_mut().enumerate() {
            // Fast path: off every plane (the common case), one dot product
            // per plane.
            let near = |pl: &super::PlaneCollider| pl.distance(&x[i]).abs() <= s.tolerance;
            if inv_mass[i] == 0.0 || !self.planes.iter().any(near) {
                continue;
            }
            let mut count = 0;
            for (k, plane) in self.planes.iter().enumerate() {
                if plane.distance(&x[i]).abs() <= s.tolerance
                    && plane.normal().dot(&v[i]).abs() <= s.rest_speed
                    && count < MAX_CONTACTS
                {
                    contacts[count] = k;
                    count += 1;
                }
            }
            if count > 0 {
                *fi = self.contact_force(&contacts[..count], *fi, &v[i], slip(i));
            }
        }
    }

    /// The force on one particle with applied force `f` and velocity `v`
    /// touching the planes `contacts`, after contact and friction; `slip`
    /// is the Coulomb plane it started the step sliding on, with `û₀`.
    fn contact_force(
        &self,
        contacts: &[usize],
        f: Vec3,
        v: &Vec3,
        slip: Option<(usize, Vec3)>,
    ) -> Vec3 {
        let mut load = [0.0f64; MAX_CONTACTS];
        let mut fc = f;
        let scale = f.norm() * 1e-15;
        for _ in 0..MAX_SWEEPS {
            let mut change = 0.0f64;
            for (k, &p) in contacts.iter().enumerate() {
                let n = self.planes[p].normal();
                let new = (load[k] - n.dot(&fc)).max(0.0);
                fc += n * (new - load[k]);
                change = change.max((new - load[k]).abs());
                load[k] = new;
            }
            if contacts.len() == 1 || change <= scale {
                break;
            }
        }
        for (k, &p) in contacts.iter().enumerate() {
            let lambda = load[k];
            if lambda <= 0.0 {
                continue;
            }
            let plane = &self.planes[p];
            let n = plane.normal();
            let vt = v - n * n.dot(v);
            match plane.friction() {
                Friction::None => {}
                Friction::Linear { k_f } => fc -= vt * (k_f * lambda),
                Friction::NonSlip => return Vec3::zeros(),
                Friction::Coulomb { mu_s, mu_k } => {
                    let speed = vt.norm();
                    let start = slip.and_then(|(q, dir)| (q == p).then_some(dir));
                    if let Some(dir) = start.filter(|dir| vt.dot(dir) <= 0.0) {
                        fc -= dir * (mu_k * lambda);
                    } else if speed > self.settings.stick_speed {
                        fc -= vt * (mu_k * lambda / speed);
                    } else {
                        let ft = fc - n * n.dot(&fc);
                        let push = ft.norm();
                        if push <= mu_s * lambda {
                            return Vec3::zeros();
                        }
                        fc -= ft * (mu_k * lambda / push);
                    }
                }
            }
        }
        fc
    }
}
