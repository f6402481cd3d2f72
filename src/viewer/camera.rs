//! Cameras: a flat x–y view with pan and zoom, and an orbit camera for 3D
//! scenes.
//!
//! # Flat view
//!
//! ```text
//! screen = c_px + s (x − c_x, −(y − c_y))        (y up on screen)
//! ```
//!
//! with `s` pixels per metre and `c` the world point at the centre of the
//! view. Zooming about the cursor keeps the world point under it fixed.
//!
//! # Orbit camera
//!
//! The eye sits on a sphere of radius `d` around the target `T`, at yaw
//! `ψ` (about +y) and pitch `φ`:
//!
//! ```text
//! e = T + d (cos φ sin ψ, sin φ, cos φ cos ψ)
//! f = (T − e)/|T − e|,  r = f × ŷ / |f × ŷ|,  u = r × f
//! (x_c, y_c, z_c) = ((x − e)·r, (x − e)·u, (x − e)·f)
//! screen = c_px + F (x_c / z_c, −y_c / z_c),   F = (h/2) / tan(fov/2)
//! ```
//!
//! # Unprojection
//!
//! A 2D cursor names a line of world points. The viewer resolves it on the
//! plane through a reference point (the grabbed particle, the target)
//! facing the camera: in the flat view that keeps the reference's `z`; in
//! the orbit view it is the ray `e + z_ref (f + (Δx/F) r − (Δy/F) u)`,
//! where `z_ref` is the reference's depth.

use crate::sim::Vec3;
use egui::{Pos2, Rect, Vec2};

/// The flat view's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Flat {
    /// World point at the centre of the view (m).
    pub center: Vec3,
    /// Pixels per metre.
    pub scale: f64,
}

/// The orbit camera's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    /// The point the camera looks at and turns around (m).
    pub target: Vec3,
    /// Yaw `ψ` about +y (rad).
    pub yaw: f64,
    /// Pitch `φ` (rad), kept inside ±89°.
    pub pitch: f64,
    /// Distance from the target (m).
    pub distance: f64,
    /// Vertical field of view (rad).
    pub fov: f64,
}

/// The camera of the scene view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Camera {
    /// The x–y plane, y up.
    Flat(Flat),
    /// Perspective, orbiting a target.
    Orbit(Orbit),
}

impl Default for Camera {
    fn default() -> Self {
        Camera::Flat(Flat {
            center: Vec3::zeros(),
            scale: 200.0,
        })
    }
}

struct Basis {
    eye: Vec3,
    f: Vec3,
    r: Vec3,
    u: Vec3,
    focal: f64,
}

impl Orbit {
    fn basis(&self, rect: Rect) -> Basis {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let eye = self.target + Vec3::new(cp * sy, sp, cp * cy) * self.distance;
        let f = (self.target - eye).normalize();
        let r = f.cross(&Vec3::y()).normalize();
        let u = r.cross(&f);
        let focal = 0.5 * rect.height() as f64 / (0.5 * self.fov).tan();
        Basis {
            eye,
            f,
            r,
            u,
            focal,
        }
    }
}

impl Camera {
    /// The orbit camera looking at `target` from `distance`, slightly
    /// from above and the side.
    pub fn orbit(target: Vec3, distance: f64) -> Self {
        Camera::Orbit(Orbit {
            target,
            yaw: 0.6,
            pitch: 0.35,
            distance,
            fov: 50f64.to_radians(),
        })
    }

    /// Whether this is the 3D orbit camera.
    pub fn is_orbit(&self) -> bool {
        matches!(self, Camera::Orbit(_))
    }

    /// Screen position of world point `x` in the view `rect`, with its
    /// depth (m in front of the eye; `None` behind it).
    pub fn project(&self, rect: Rect, x: Vec3) -> Option<(Pos2, f64)> {
        let c = rect.center();
        match self {
            Camera::Flat(v) => {
                let d = (x - v.center) * v.scale;
                Some((Pos2::new(c.x + d.x as f32, c.y - d.y as f32), 1.0))
            }
            Camera::Orbit(o) => {
                let b = o.basis(rect);
                let q = x - b.eye;
                let z = q.dot(&b.f);
                if z <= 1e-6 {
                    return None;
                }
                let sx = b.focal * q.dot(&b.r) / z;
                let sy = b.focal * q.dot(&b.u) / z;
                Some((Pos2::new(c.x + sx as f32, c.y - sy as f32), z))
            }
        }
    }

    /// The world point under screen position `p` on the plane through
    /// `through` facing the camera.
    pub fn unproject(&self, rect: Rect, p: Pos2, through: Vec3) -> Vec3 {
        let c = rect.center();
        let (dx, dy) = ((p.x - c.x) as f64, (p.y - c.y) as f64);
        match self {
            Camera::Flat(v) => Vec3::new(
                v.center.x + dx / v.scale,
                v.center.y - dy / v.scale,
                through.z,
            ),
            Camera::Orbit(o) => {
                let b = o.basis(rect);
                let depth = (through - b.eye).dot(&b.f).max(1e-3);
                b.eye + (b.f + b.r * (dx / b.focal) - b.u * (dy / b.focal)) * depth
            }
        }
    }

    /// The point the view is centred on.
    pub fn focus(&self) -> Vec3 {
        match self {
            Camera::Flat(v) => v.center,
            Camera::Orbit(o) => o.target,
        }
    }

    /// Pixels per metre at world point `x` (for sizes and pick radii).
    pub fn pixels_per_metre(&self, rect: Rect, x: Vec3) -> f64 {
        match self {
            Camera::Flat(v) => v.scale,
            Camera::Orbit(o) => {
                let b = o.basis(rect);
                b.focal / (x - b.eye).dot(&b.f).max(1e-3)
            }
        }
    }

    /// Move the view by `delta` pixels (the scene follows the cursor).
    pub fn pan(&mut self, rect: Rect, delta: Vec2) {
        match self {
            Camera::Flat(v) => {
                v.center.x -= delta.x as f64 / v.scale;
                v.center.y += delta.y as f64 / v.scale;
            }
            Camera::Orbit(o) => {
                let b = o.basis(rect);
                let k = o.distance / b.focal;
                o.target += (b.u * delta.y as f64 - b.r * delta.x as f64) * k;
            }
        }
    }

    /// Zoom by `factor` (> 1 zooms in) keeping the point under `about` in place
    /// (flat view), or moving the eye toward the target (orbit).
    pub fn zoom(&mut self, rect: Rect, factor: f64, about: Pos2) {
        if !(factor.is_finite() && factor > 0.0) {
            return;
        }
        match self {
            Camera::Flat(v) => {
                let before = Camera::Flat(*v).unproject(rect, about, v.center);
                v.scale = (v.scale * factor).clamp(1e-3, 1e7);
                let after = Camera::Flat(*v).unproject(rect, about, v.center);
                v.center += before - after;
                v.center.z = 0.0;
            }
            Camera::Orbit(o) => o.distance = (o.distance / factor).clamp(1e-3, 1e6),
        }
    }

    /// Turn the orbit camera by a cursor movement of `delta` pixels (no-op
    /// in the flat view).
    pub fn orbit_by(&mut self, delta: Vec2) {
        if let Camera::Orbit(o) = self {
            o.yaw -= delta.x as f64 * 0.01;
            o.pitch = (o.pitch + delta.y as f64 * 0.01).clamp(-1.55, 1.55);
        }
    }

    /// Frame the bounding box of `points` in `rect` (a 1 m box for none).
    pub fn fit(&mut self, rect: Rect, points: impl Iterator<Item = Vec3>) {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for p in points {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        if !(lo.iter().all(|e| e.is_finite()) && hi.iter().all(|e| e.is_finite())) {
            lo = Vec3::new(-0.5, -0.5, 0.0);
            hi = Vec3::new(0.5, 0.5, 0.0);
        }
        let center = (lo + hi) * 0.5;
        let size = (hi - lo).amax().max(0.5) * 1.3;
        match self {
            Camera::Flat(v) => {
                v.center = Vec3::new(center.x, center.y, 0.0);
                let px = rect.width().min(rect.height()).max(50.0) as f64;
                v.scale = px / size;
            }
            Camera::Orbit(o) => {
                o.target = center;
                o.distance = size / (0.5 * o.fov).tan();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect() -> Rect {
        Rect::from_min_size(Pos2::new(10.0, 20.0), Vec2::new(800.0, 600.0))
    }

    /// Unprojecting a projected point on the reference plane gives the point back.
    #[test]
    fn project_unproject_round_trip() {
        let x = Vec3::new(0.3, -0.7, 0.2);
        for cam in [
            Camera::default(),
            Camera::orbit(Vec3::new(0.1, 0.0, 0.0), 3.0),
        ] {
            let (p, _) = cam.project(rect(), x).unwrap();
            let back = cam.unproject(rect(), p, x);
            assert!((back - x).norm() < 1e-4, "{cam:?}: {back} vs {x}");
        }
    }

    /// Zooming the flat view keeps the world point under the cursor fixed.
    #[test]
    fn zoom_keeps_point_under_cursor() {
        let mut cam = Camera::default();
        let about = Pos2::new(100.0, 500.0);
        let before = cam.unproject(rect(), about, Vec3::zeros());
        cam.zoom(rect(), 2.5, about);
        let after = cam.unproject(rect(), about, Vec3::zeros());
        assert!((before - after).norm() < 1e-9);
    }
}
