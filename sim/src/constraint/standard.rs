//! The standard behaviour functions, written with the project's own compiler
//! (`#[constraint(crate = "crate")]`, since they live inside the runtime).
//!
//! Each generated struct (`Distance`, `Coincidence`, …) holds the particle
//! indices and the parameters; `.spring(ks, kd)` makes it the damped energy
//! force of eq. 2. Each function's docs state its singular points: where the
//! force is undefined, evaluation produces a non-finite value and the
//! system refuses the step with [`SimError::SingularForce`](crate::SimError::SingularForce).
// The original functions are part of the API (callable, tested), even where
// nothing in the crate calls them.
#![allow(dead_code)]

use crate::Vec3;
use phasespace_macros::constraint;

/// `a` and `b` want to be `r` apart: `C = |a − b| − r` (reference §6).
/// With `.spring(ks, kd)` this is exactly the damped spring of eq. 1.
///
/// Singular at `a = b`: the direction `(a − b)/|a − b|` is `0/0`.
#[constraint(crate = "crate")]
pub fn distance(a: Vec3, b: Vec3, #[rest] r: f64) -> f64 {
    (a - b).norm() - r
}

/// `a` and `b` want to coincide: the vector `C = a − b` (reference §6).
/// `J_a = I`, `J_b = −I`; the force is the zero-rest-length spring
/// `f_a = −ks (a − b) − kd (v_a − v_b)`. No singular points.
#[constraint(crate = "crate")]
pub fn coincidence(a: Vec3, b: Vec3) -> Vec3 {
    a - b
}

/// The angle at vertex `b` between the edges to `a` and `c` wants to be
/// `theta0` (radians, in `[0, π]`): `C = atan2(|u × w|, u·w) − θ₀` with
/// `u = a − b`, `w = c − b`.
///
/// `atan2` of the sine and cosine parts is used rather than
/// `acos(u·w / |u||w|)`: it is accurate at every angle, while `acos` loses
/// half its digits near 0 and π and has an infinite derivative there.
///
/// Singular points: a degenerate edge (`a = b` or `c = b`, both parts zero)
/// and a straight angle or a folded one (`u × w = 0`, θ = 0 or π), where the
/// magnitude `|u × w|` has no gradient; a bend constraint with `θ₀` away
/// from 0 and π keeps away from them.
#[constraint(crate = "crate")]
pub fn angle(a: Vec3, b: Vec3, c: Vec3, #[rest] theta0: f64) -> f64 {
    let u = a - b;
    let w = c - b;
    u.cross(&w).norm().atan2(u.dot(&w)) - theta0
}

/// The triangle `(a, b, c)` wants area `a0`: `C = ½ |(b − a) × (c − a)| − A₀`.
///
/// Singular for a degenerate triangle (collinear corners): the normal
/// `(b − a) × (c − a)` is zero and its direction undefined.
#[constraint(crate = "crate")]
pub fn triangle_area(a: Vec3, b: Vec3, c: Vec3, #[rest] a0: f64) -> f64 {
    0.5 * (b - a).cross(&(c - a)).norm() - a0
}

/// The tetrahedron `(a, b, c, d)` wants signed volume `v0`:
/// `C = (b − a)·((c − a) × (d − a))/6 − V₀`, positive when `d` lies on the
/// side of `(a, b, c)` that the right-hand rule points to.
///
/// A polynomial: no singular points (a flat tetrahedron passes through
/// `V = 0` smoothly, so an inverted element is pushed back).
#[constraint(crate = "crate")]
pub fn tetrahedron_volume(a: Vec3, b: Vec3, c: Vec3, d: Vec3, #[rest] v0: f64) -> f64 {
    (b - a).dot(&(c - a).cross(&(d - a))) / 6.0 - v0
}

/// Particle `a` wants to lie on the plane through `(px, py, pz)` with normal
/// `(nx, ny, nz)`: `C = (a − p)·n/|n|`, the signed distance.
///
/// Singular only for a zero normal (`n = 0`), which is a parameter error.
#[constraint(crate = "crate")]
pub fn point_on_plane(a: Vec3, px: f64, py: f64, pz: f64, nx: f64, ny: f64, nz: f64) -> f64 {
    let n = Vec3::new(nx, ny, nz);
    (a - Vec3::new(px, py, pz)).dot(&n) / n.norm()
}

/// Particle `a` wants to lie on the circle of radius `r` around `(cx, cy, cz)`
/// in the plane with normal `(nx, ny, nz)`. The vector `C` is the offset from
/// the nearest point of the circle: with `d = a − c`, `n̂ = n/|n|` and the
/// in-plane part `q = d − (d·n̂) n̂`, `C = d − r q/|q|`.
///
/// Singular on the circle's axis (`q = 0`), where every point of the circle
/// is nearest, and for a zero normal.
#[constraint(crate = "crate")]
#[allow(clippy::too_many_arguments)] // a centre, a normal and a radius, as the runtime's f64 parameters
pub fn point_on_circle(
    a: Vec3,
    cx: f64,
    cy: f64,
    cz: f64,
    nx: f64,
    ny: f64,
    nz: f64,
    r: f64,
) -> Vec3 {
    let n = Vec3::new(nx, ny, nz).normalize();
    let d = a - Vec3::new(cx, cy, cz);
    let q = d - n * d.dot(&n);
    d - q * (r / q.norm())
}

/// Particle `a` is pinned to a point moving on a circle of radius `r` around
/// `(cx, cy, cz)` in the plane `z = cz`, at angular velocity `omega` (rad/s):
/// `C = a − p(t)`, `p(t) = c + r (cos ωt, sin ωt, 0)`.
///
/// Time dependent: `Ċ = v_a − ṗ(t)` includes `∂C/∂t = −ṗ(t)`, so the damping
/// acts on the velocity *relative to the moving target*. No singular points.
#[constraint(crate = "crate")]
pub fn moving_pin(a: Vec3, #[time] t: f64, cx: f64, cy: f64, cz: f64, r: f64, omega: f64) -> Vec3 {
    let p = Vec3::new(cx + r * (omega * t).cos(), cy + r * (omega * t).sin(), cz);
    a - p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::Constraint;

    #[test]
    fn generated_value_matches_the_function() {
        let a = Vec3::new(1.0, 2.0, 3.0);
        let b = Vec3::new(-1.0, 0.5, 2.0);
        let d = Distance::new([0, 1], 0.5);
        assert!((d.value(&[a, b], 0.0)[0] - distance(a, b, 0.5)).abs() < 1e-15);
        let e = d.eval(&[a, b], &[Vec3::zeros(), Vec3::zeros()], 0.0);
        let u = (a - b).normalize();
        assert!((e.jac[0][0] - u).norm() < 1e-15);
        assert!((e.jac[0][1] + u).norm() < 1e-15);
    }
}
