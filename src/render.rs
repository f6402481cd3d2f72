//! Pictures of a run: a camera that fits the scene, a small rasteriser,
//! and the animated GIF (the `gif` crate's LZW encoder).
//!
//! # Camera
//!
//! The bounding box of every sampled position is fitted into the frame with
//! a margin, keeping the aspect ratio. A *planar* scene (every `z` equal,
//! to `10⁻⁹` of the box size) is seen straight along `−z` (the x–y
//! projection); any other is seen obliquely, orthographic, after turning by
//! the yaw `ψ = 35°` about `y` and the pitch `φ = 25°` about `x`:
//!
//! ```text
//! x' = cos ψ x + sin ψ z,   z' = −sin ψ x + cos ψ z
//! u  = x',                  w  = cos φ y − sin φ z'
//! ```
//!
//! (`y` is up, as in every example scene's gravity.) Planes are drawn as
//! their intersection with the view: a line across the frame for a planar
//! scene, the outline of a square patch under the box otherwise.
//!
//! # Frames
//!
//! White background; springs and constraints dark grey, free particles
//! blue, controlled particles red, planes light grey, and a bar at the
//! bottom that fills with simulated time.

use crate::run::RunResult;
use phasespace_sim::Vec3;
use std::path::Path;

const W: u16 = 480;
const H: u16 = 360;
const PALETTE: [u8; 18] = [
    255, 255, 255, // 0 background
    190, 190, 190, // 1 planes, time bar
    90, 90, 90, // 2 edges
    31, 119, 180, // 3 free particles
    214, 39, 40, // 4 controlled particles
    40, 40, 40, // 5 frame
];

/// Projection from the scene to pixels.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    planar: bool,
    yaw: f64,
    pitch: f64,
    /// Projected box: min u, min w, scale (pixels per m).
    u0: f64,
    w0: f64,
    scale: f64,
    /// Pixel offsets that centre the box.
    ox: f64,
    oy: f64,
}

impl Camera {
    /// A camera fitting every point of `frames`.
    pub fn fit<'a>(frames: impl Iterator<Item = &'a [Vec3]> + Clone) -> Self {
        let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
        for p in frames.clone().flatten() {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if !lo.x.is_finite() {
            lo = Vec3::zeros();
            hi = Vec3::zeros();
        }
        let size = (hi - lo).norm().max(1e-12);
        let planar = hi.z - lo.z <= 1e-9 * size;
        let mut cam = Camera {
            planar,
            yaw: 35f64.to_radians(),
            pitch: 25f64.to_radians(),
            u0: 0.0,
            w0: 0.0,
            scale: 1.0,
            ox: 0.0,
            oy: 0.0,
        };
        let (mut ulo, mut uhi, mut wlo, mut whi) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in frames.flatten() {
            let (u, w) = cam.project_raw(p);
            ulo = ulo.min(u);
            uhi = uhi.max(u);
            wlo = wlo.min(w);
            whi = whi.max(w);
        }
        if !ulo.is_finite() {
            (ulo, uhi, wlo, whi) = (-1.0, 1.0, -1.0, 1.0);
        }
        let (du, dw) = ((uhi - ulo).max(1e-9), (whi - wlo).max(1e-9));
        let margin = 0.08;
        let (aw, ah) = (
            f64::from(W) * (1.0 - 2.0 * margin),
            f64::from(H - 14) * (1.0 - 2.0 * margin),
        );
        cam.scale = (aw / du).min(ah / dw);
        cam.u0 = ulo;
        cam.w0 = wlo;
        cam.ox = (f64::from(W) - du * cam.scale) / 2.0;
        cam.oy = (f64::from(H - 14) - dw * cam.scale) / 2.0;
        cam
    }

    /// Whether the scene is seen along `−z` (x–y projection).
    pub fn is_planar(&self) -> bool {
        self.planar
    }

    fn project_raw(&self, p: &Vec3) -> (f64, f64) {
        if self.planar {
            return (p.x, p.y);
        }
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let x = cy * p.x + sy * p.z;
        let z = -sy * p.x + cy * p.z;
        (x, cp * p.y - sp * z)
    }

    /// Pixel coordinates of `p` (y down).
    pub fn project(&self, p: &Vec3) -> (f64, f64) {
        let (u, w) = self.project_raw(p);
        (
            self.ox + (u - self.u0) * self.scale,
            f64::from(H - 14) - (self.oy + (w - self.w0) * self.scale),
        )
    }
}

/// An indexed-colour frame.
struct Canvas {
    px: Vec<u8>,
}

impl Canvas {
    fn new() -> Self {
        Self {
            px: vec![0; usize::from(W) * usize::from(H)],
        }
    }

    fn set(&mut self, x: i64, y: i64, c: u8) {
        if x >= 0 && y >= 0 && x < i64::from(W) && y < i64::from(H) {
            self.px[y as usize * usize::from(W) + x as usize] = c;
        }
    }

    /// A line by Bresenham's algorithm, clipped to a sane length.
    fn line(&mut self, a: (f64, f64), b: (f64, f64), c: u8) {
        let lim = 4.0 * f64::from(W.max(H));
        if !(a.0.abs() < lim && a.1.abs() < lim && b.0.abs() < lim && b.1.abs() < lim) {
            return;
        }
        let (mut x0, mut y0) = (a.0.round() as i64, a.1.round() as i64);
        let (x1, y1) = (b.0.round() as i64, b.1.round() as i64);
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let mut e = dx + dy;
        loop {
            self.set(x0, y0, c);
            if x0 == x1 && y0 == y1 {
                break;
            }
            let e2 = 2 * e;
            if e2 >= dy {
                e += dy;
                x0 += sx;
            }
            if e2 <= dx {
                e += dx;
                y0 += sy;
            }
        }
    }

    fn dot(&mut self, p: (f64, f64), r: i64, c: u8) {
        if !(p.0.is_finite() && p.1.is_finite()) {
            return;
        }
        let (cx, cy) = (p.0.round() as i64, p.1.round() as i64);
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.set(cx + dx, cy + dy, c);
                }
            }
        }
    }
}

/// Draw the planes of the scene: lines (planar view) or patch outlines.
fn draw_planes(
    canvas: &mut Canvas,
    cam: &Camera,
    planes: &[(Vec3, Vec3)],
    center: Vec3,
    size: f64,
) {
    for (p, n) in planes {
        let n = n.normalize();
        // Foot of the box centre on the plane, and two tangents.
        let foot = center - n * (center - p).dot(&n);
        let helper = if n.x.abs() < 0.9 {
            Vec3::x()
        } else {
            Vec3::y()
        };
        let t1 = (helper - n * n.dot(&helper)).normalize();
        let t2 = n.cross(&t1);
        if cam.is_planar() {
            let d = Vec3::new(n.y, -n.x, 0.0).normalize() * (4.0 * size);
            canvas.line(cam.project(&(foot - d)), cam.project(&(foot + d)), 1);
        } else {
            let s = 0.75 * size;
            let corners = [
                foot + (t1 + t2) * s,
                foot + (t1 - t2) * s,
                foot - (t1 + t2) * s,
                foot - (t1 - t2) * s,
            ];
            for k in 0..4 {
                canvas.line(
                    cam.project(&corners[k]),
                    cam.project(&corners[(k + 1) % 4]),
                    1,
                );
            }
        }
    }
}

/// Write the run's frames ([`RunResult::frames`]) as an animated GIF of
/// at most `max_frames` frames to `path`.
pub fn write_gif(path: &Path, run: &RunResult, max_frames: usize) -> Result<usize, String> {
    let samples = &run.frames;
    if samples.is_empty() {
        return Err("no samples to draw".into());
    }
    let cam = Camera::fit(samples.iter().map(|s| s.x.as_slice()));
    let edges = run.scene.edges();
    let planes: Vec<(Vec3, Vec3)> = run
        .scene
        .elements
        .iter()
        .filter_map(|e| match e {
            crate::scene::Element::Plane { point, normal, .. } => Some((
                Vec3::new(point[0], point[1], point[2]),
                Vec3::new(normal[0], normal[1], normal[2]),
            )),
            _ => None,
        })
        .collect();
    let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
    for p in samples.iter().flat_map(|s| &s.x) {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let center = (lo + hi) * 0.5;
    let size = (hi - lo).norm().max(1e-3);
    let stride = samples.len().div_ceil(max_frames.max(1)).max(1);
    let picked: Vec<&crate::run::Frame> = samples.iter().step_by(stride).collect();
    let t0 = samples[0].t;
    let t_end = samples[samples.len() - 1].t.max(t0 + 1e-12);
    let span = t_end - t0;
    // Real-time playback where the GIF format's 1/100 s allows it.
    let delay = ((100.0 * span / picked.len() as f64).round() as u16).clamp(2, 50);
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut enc = gif::Encoder::new(std::io::BufWriter::new(file), W, H, &PALETTE)
        .map_err(|e| e.to_string())?;
    enc.set_repeat(gif::Repeat::Infinite)
        .map_err(|e| e.to_string())?;
    let radius = if run.controlled.len() > 400 { 1 } else { 2 };
    for s in &picked {
        let mut c = Canvas::new();
        draw_planes(&mut c, &cam, &planes, center, size);
        for &(a, b) in &edges {
            if let (Some(pa), Some(pb)) = (s.x.get(a), s.x.get(b)) {
                c.line(cam.project(pa), cam.project(pb), 2);
            }
        }
        for (i, p) in s.x.iter().enumerate() {
            let controlled = run.controlled.get(i).copied().unwrap_or(false);
            c.dot(
                cam.project(p),
                if controlled { radius + 1 } else { radius },
                if controlled { 4 } else { 3 },
            );
        }
        // Time bar.
        let filled = ((s.t - t0) / span * f64::from(W - 20)).round() as i64;
        for x in 10..i64::from(W) - 10 {
            let col = if x - 10 <= filled { 2 } else { 1 };
            for y in i64::from(H) - 9..i64::from(H) - 5 {
                c.set(x, y, col);
            }
        }
        let frame = gif::Frame {
            width: W,
            height: H,
            delay,
            buffer: std::borrow::Cow::Owned(c.px),
            ..gif::Frame::default()
        };
        enc.write_frame(&frame).map_err(|e| e.to_string())?;
    }
    enc.into_inner()
        .map_err(|e| e.to_string())?
        .into_inner()
        .map_err(|e| e.into_error().to_string())?
        .sync_all()
        .map_err(|e| e.to_string())?;
    Ok(picked.len())
}
