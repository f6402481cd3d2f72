//! The mouse spring's constants, scaled to what it grabs (reference §5:
//! the mouse spring is a force, never a position override).
//!
//! # Radius grab
//!
//! A press on particle `i` grabs `i` and every free particle `j` within
//! `R = 1.5 r_max` of it, `r_max` the longest rest length among `i`'s
//! springs (none: `i` alone), as in Taichi's cloth demos: each gets its
//! own mouse spring to the cursor plus its offset from `i` at the press,
//! so that the grabbed patch keeps its shape.
//!
//! # Stiffness and damping
//!
//! For a grabbed particle of mass `m` whose own springs have stiffnesses
//! summing to `K` (its neighbourhood), with `ω` the grab setting:
//!
//! ```text
//! ks = m ω² + K                     the spring beats the springs holding it:
//!                                   static follow fraction ks/(ks + K) ≥ ½
//! kd = 2 √(ks m)                    critically damped on the particle
//! ```
//!
//! For an explicit integrator `ks` is then capped for stability. Semi-
//! implicit Euler on `ẍ = −Ω² x − c ẋ` is stable iff `h c < 2` and
//! `h² Ω² < 4 − 2 h c`; with `Ω² = (K + ks)/m`, `c = kd/m = 2 a/h`,
//! `a = h √(ks/m)`, `b² = h² K/m` that is `b² + a² + 4a < 4`. The cap
//! keeps a margin of ¾ of it:
//!
//! ```text
//! a² + 4a ≤ 3 − b²   ⇒   a ≤ −2 + √(7 − b²),   ks ≤ m (a/h)²
//! ```
//!
//! (`ks = 0` when the particle's own springs already use up the budget,
//! `b² ≥ 3`). Implicit integrators are not capped.

use super::model::Model;
use crate::sim::{MouseSpring, Vec3};

/// Radius of the grab as a multiple of the grabbed particle's longest
/// spring.
pub const RADIUS_FACTOR: f64 = 1.5;

/// The most particles one grab holds.
pub const MAX_GRABBED: usize = 32;

/// Mouse spring constants `(ks, kd)` for a particle of mass `m` whose
/// springs sum to `k_neighbourhood` (N/m), grab setting `omega` (rad/s),
/// step `dt`; `explicit`: cap for an explicit integrator's stability.
pub fn constants(m: f64, k_neighbourhood: f64, omega: f64, dt: f64, explicit: bool) -> (f64, f64) {
    let mut ks = m * omega * omega + k_neighbourhood;
    if explicit {
        let b2 = dt * dt * k_neighbourhood / m;
        let a = (-2.0 + (7.0 - b2).max(4.0).sqrt()).max(0.0);
        ks = ks.min(m * (a / dt) * (a / dt));
    }
    (ks, 2.0 * (ks * m).sqrt())
}

/// Whether the integrator named `name` is explicit (its stability limited
/// by `h Ω`): every method but the implicit ones.
pub fn is_explicit(name: &str) -> bool {
    !name.contains("implicit") && name != "backward-euler"
}

/// The particles a press on `i` grabs (with `i` first) and, for each,
/// the sum of its springs' stiffnesses (N/m). `x` are the live positions,
/// `free[j]` whether particle `j` is integrated.
pub fn neighbourhood(model: &Model, x: &[Vec3], free: &[bool], i: usize) -> Vec<(usize, f64)> {
    let n = x.len();
    let mut stiffness = vec![0.0; n];
    let mut reach: f64 = 0.0;
    for s in model.springs() {
        if s.a < n && s.b < n {
            stiffness[s.a] += s.ks;
            stiffness[s.b] += s.ks;
            if s.a == i || s.b == i {
                reach = reach.max(s.rest);
            }
        }
    }
    let mut grabbed = vec![(i, stiffness[i])];
    if reach > 0.0 {
        let radius = RADIUS_FACTOR * reach;
        let mut near: Vec<(f64, usize)> = (0..n)
            .filter(|&j| j != i && free[j])
            .map(|j| ((x[j] - x[i]).norm(), j))
            .filter(|&(d, _)| d <= radius)
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        grabbed.extend(
            near.into_iter()
                .take(MAX_GRABBED - 1)
                .map(|(_, j)| (j, stiffness[j])),
        );
    }
    grabbed
}

/// Energy stored in the active mouse springs `springs` with the particles
/// at `x` (J): `Σ ½ ks |x − p|²`.
pub fn stored_energy<'a>(springs: impl Iterator<Item = &'a MouseSpring>, x: &[Vec3]) -> f64 {
    springs
        .filter(|s| s.active && s.particle < x.len())
        .map(|s| 0.5 * s.ks * (x[s.particle] - s.target).norm_squared())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The capped constants keep semi-implicit Euler stable on the
    /// particle's linear model: the amplification matrix's spectral
    /// radius stays below 1, and the cap is active near the limit.
    #[test]
    fn cap_keeps_semi_implicit_euler_stable() {
        let (m, dt) = (1.0 / 1024.0, 1.0 / 2000.0);
        for k in [0.0, 500.0, 1500.0, 2500.0, 3000.0] {
            let (ks, kd) = constants(m, k, 1e4, dt, true);
            let w2 = (k + ks) / m;
            let c = kd / m;
            // [[1 − h²Ω², h(1 − hc)], [−hΩ², 1 − hc]]
            let (a11, a12, a21, a22) = (
                1.0 - dt * dt * w2,
                dt * (1.0 - dt * c),
                -dt * w2,
                1.0 - dt * c,
            );
            let tr = a11 + a22;
            let det = a11 * a22 - a12 * a21;
            let disc = tr * tr - 4.0 * det;
            let rho = if disc >= 0.0 {
                ((tr.abs() + disc.sqrt()) / 2.0).abs()
            } else {
                det.sqrt()
            };
            assert!(
                rho < 1.0,
                "K = {k}: ks {ks}, kd {kd}, spectral radius {rho}"
            );
        }
        // Uncapped (implicit): m ω² + K exactly.
        let (ks, kd) = constants(2.0, 10.0, 3.0, 0.01, false);
        assert_eq!(ks, 28.0);
        assert!((kd - 2.0 * 56f64.sqrt()).abs() < 1e-12);
    }
}
