//! Random states for the checks: positions, velocities, time, and the
//! near-degenerate configurations where derivatives grow large.
//!
//! A near-degenerate state puts, at a distance `δ = 10^u` (`u` uniform in
//! `[−4, −2)`, times the box size), one particle next to another, next to
//! the line through two others, or next to the plane through three others:
//! the configurations where distances, normals and angles become singular.
//!
//! The *feature size* `L` of a state is the smallest of the same distances
//! over every pair, triple and quadruple of its particles (point–point,
//! point–line, point–plane); derivatives vary on that length, so the
//! finite-difference steps are taken in proportion to it.

use super::rng::Rng;
use crate::Vec3;

/// Which near-degenerate configuration a state was drawn in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Degeneracy {
    /// Two particles a distance `δ` apart.
    NearlyCoincident,
    /// A particle at a distance `δ` from the line through two others.
    NearlyCollinear,
    /// A particle at a distance `δ` from the plane through three others.
    NearlyCoplanar,
}

impl std::fmt::Display for Degeneracy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Degeneracy::NearlyCoincident => "two particles nearly coincident",
            Degeneracy::NearlyCollinear => "three particles nearly collinear",
            Degeneracy::NearlyCoplanar => "four particles nearly coplanar",
        })
    }
}

/// `k` distinct indices out of `0..n` (`k ≤ n`).
fn distinct(rng: &mut Rng, n: usize, k: usize) -> Vec<usize> {
    let mut pool: Vec<usize> = (0..n).collect();
    (0..k)
        .map(|j| {
            let i = j + rng.below(n - j);
            pool.swap(j, i);
            pool[j]
        })
        .collect()
}

/// A unit vector perpendicular to every vector of `span` (one or two
/// non-parallel vectors), drawn at random.
fn perpendicular(rng: &mut Rng, span: &[Vec3]) -> Vec3 {
    loop {
        let mut d = rng.direction();
        for s in span {
            let s = s.normalize();
            d -= s * s.dot(&d);
        }
        let n = d.norm();
        if n > 0.1 {
            return d / n;
        }
    }
}

/// Make the positions of the slots `on` (at least two) near-degenerate in
/// one of the ways that fit their number; `scale` is the box half-width.
pub(crate) fn degenerate(rng: &mut Rng, x: &mut [Vec3], on: &[usize], scale: f64) -> Degeneracy {
    let n = on.len();
    let kinds = n.min(4) - 1; // 1: coincident; 2: + collinear; 3: + coplanar
    let delta = rng.log_uniform(-4.0, -2.0) * scale;
    let pick: Vec<usize> = distinct(rng, n, n.min(4)).iter().map(|&i| on[i]).collect();
    match rng.below(kinds) {
        0 => {
            x[pick[1]] = x[pick[0]] + rng.direction() * delta;
            Degeneracy::NearlyCoincident
        }
        1 => {
            let (a, b) = (x[pick[0]], x[pick[1]]);
            let s = rng.uniform(-0.5, 1.5);
            x[pick[2]] = a + (b - a) * s + perpendicular(rng, &[b - a]) * delta;
            Degeneracy::NearlyCollinear
        }
        _ => {
            let (a, b, c) = (x[pick[0]], x[pick[1]], x[pick[2]]);
            let (s, r) = (rng.uniform(-0.5, 1.0), rng.uniform(-0.5, 1.0));
            let normal = (b - a).cross(&(c - a));
            let off = if normal.norm() > 0.0 {
                normal.normalize()
            } else {
                rng.direction()
            };
            x[pick[3]] = a + (b - a) * s + (c - a) * r + off * delta;
            Degeneracy::NearlyCoplanar
        }
    }
}

/// The feature size `L` of the positions `x` (see the module docs), at
/// most `cap`, and never below `cap · 10⁻⁹`.
pub(crate) fn feature_size(x: &[Vec3], cap: f64) -> f64 {
    let n = x.len();
    let mut l = cap;
    for i in 0..n {
        for j in 0..n {
            if j == i {
                continue;
            }
            let ab = x[j] - x[i];
            l = l.min(ab.norm());
            for k in 0..n {
                if k == i || k == j {
                    continue;
                }
                // Distance from x[k] to the line through x[i], x[j].
                let ac = x[k] - x[i];
                let cross = ab.cross(&ac);
                if ab.norm() > 0.0 {
                    l = l.min(cross.norm() / ab.norm());
                }
                for m in 0..n {
                    if m == i || m == j || m == k || cross.norm() == 0.0 {
                        continue;
                    }
                    // Distance from x[m] to the plane through x[i], x[j], x[k].
                    l = l.min((x[m] - x[i]).dot(&cross).abs() / cross.norm());
                }
            }
        }
    }
    l.max(cap * 1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each configuration is degenerate at the drawn distance: the
    /// feature size falls to `δ ≤ 10⁻²` while a generic state's is O(1).
    #[test]
    fn degenerate_states_have_small_feature_size() {
        let mut rng = Rng::new(3);
        let mut seen = [false; 3];
        for _ in 0..300 {
            let mut x: Vec<Vec3> = (0..4).map(|_| rng.vec3(1.0)).collect();
            let kind = degenerate(&mut rng, &mut x, &[0, 1, 2, 3], 1.0);
            seen[kind as usize] = true;
            let l = feature_size(&x, 1.0);
            assert!(l <= 1.0001e-2, "{kind}: feature size {l}");
        }
        assert_eq!(seen, [true; 3], "every configuration is drawn");
    }

    /// The feature size of a unit right tetrahedron is the distance from
    /// the origin corner to the opposite face, `1/√3`.
    #[test]
    fn feature_size_of_a_tetrahedron() {
        let x = [Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()];
        let l = feature_size(&x, 10.0);
        assert!((l - 1.0 / 3f64.sqrt()).abs() < 1e-15, "{l}");
    }
}
