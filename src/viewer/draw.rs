//! Painting the scene: grid, planes, springs, particles, motors, the mouse
//! spring and the gesture in progress.
//!
//! Springs are coloured by strain `ε = (l − r)/r`: grey at rest, red when
//! stretched, blue when compressed (full colour at `|ε| = 10 %`). Free
//! particles are filled discs, fixed ones dark squares, motors orange discs
//! with their circle drawn. The whole scene is a few thousand line and
//! circle shapes; cloth-32 (1 024 particles, 5 826 springs) is the
//! interactive benchmark (see the README's "Viewer" section for the frame
//! time under software rendering).

use super::app::ViewerApp;
use super::model::Control;
use super::tools::{Hit, Tool};
use crate::sim::Vec3;
use egui::{Color32, Painter, Pos2, Rect, Shape, Stroke};
use std::sync::Arc;

/// A vertex of a [`FlatBatch`]: a screen position (points) and an opaque
/// colour (`repr(C)`: 8 bytes of position, 4 of colour, no padding, so
/// that a host can hand the slice to the GPU as it is).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatVertex {
    /// Screen position in points.
    pub pos: [f32; 2],
    /// Opaque colour, sRGB bytes `[r, g, b, 255]`.
    pub color: [u8; 4],
}

/// Flat-coloured, opaque geometry in screen points: 1-pixel line segments
/// (two vertices each) and triangles (three each). A large scene's springs
/// and free particles go into one batch when the host can draw it directly
/// ([`FlatPainter`]), and so do the 2-D grid's lines (a batch of their own,
/// painted before the scene): the window draws it with `GL_LINES` and a shader
/// without texture, blending or anti-aliasing, which under software
/// rendering costs a fraction of the same lines as egui quads.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlatBatch {
    /// Line segments: vertices `2k`, `2k + 1`.
    pub lines: Vec<FlatVertex>,
    /// Triangles: vertices `3k`, `3k + 1`, `3k + 2`.
    pub triangles: Vec<FlatVertex>,
}

impl FlatBatch {
    fn line(&mut self, a: Pos2, b: Pos2, color: Color32) {
        let c = [color.r(), color.g(), color.b(), 255];
        self.lines.push(FlatVertex {
            pos: [a.x, a.y],
            color: c,
        });
        self.lines.push(FlatVertex {
            pos: [b.x, b.y],
            color: c,
        });
    }

    fn square(&mut self, center: Pos2, half: f32, color: Color32) {
        let c = [color.r(), color.g(), color.b(), 255];
        let v = |dx: f32, dy: f32| FlatVertex {
            pos: [center.x + dx, center.y + dy],
            color: c,
        };
        let (a, b, d, e) = (
            v(-half, -half),
            v(half, -half),
            v(half, half),
            v(-half, half),
        );
        self.triangles.extend([a, b, d, a, d, e]);
    }
}

/// A host's direct painter of [`FlatBatch`]es: adds to the painter's layer
/// (at its place in the paint order, clipped to its clip rectangle)
/// whatever draws the batch, e.g. a paint callback.
pub type FlatPainter = Arc<dyn Fn(&Painter, FlatBatch) + Send + Sync>;

/// Scenes with more springs than this are drawn with 1-pixel springs and
/// small square particles (through the [`FlatPainter`] when there is one).
const MANY_SPRINGS: usize = 2000;

/// The scene view's background colour (the window's clear colour).
pub const BACKGROUND: Color32 = Color32::from_gray(248);
const PARTICLE: Color32 = Color32::from_rgb(70, 130, 220);
const FIXED: Color32 = Color32::from_rgb(40, 40, 40);
const MOTOR: Color32 = Color32::from_rgb(235, 140, 30);
const PLANE: Color32 = Color32::from_rgb(90, 150, 90);
const CONSTRAINT: Color32 = Color32::from_rgb(150, 80, 200);
const GRAB: Color32 = Color32::from_rgb(220, 40, 160);

/// The colour of a spring at strain `strain` (grey at rest, red stretched,
/// blue compressed, full colour at `|ε| = 10 %`).
pub(crate) fn strain_color(strain: f64) -> Color32 {
    let s = (strain / 0.1).clamp(-1.0, 1.0) as f32;
    let base = [150.0, 150.0, 150.0];
    let to = if s >= 0.0 {
        [220.0, 40.0, 40.0]
    } else {
        [40.0, 80.0, 230.0]
    };
    let a = s.abs();
    let c = |k: usize| (base[k] + (to[k] - base[k]) * a) as u8;
    Color32::from_rgb(c(0), c(1), c(2))
}

/// Add the segment `a b` of `width` px as one quad (two triangles).
fn push_segment(mesh: &mut egui::Mesh, a: Pos2, b: Pos2, width: f32, color: Color32) {
    let d = b - a;
    let len = d.length();
    if len <= 0.0 || !len.is_finite() {
        return;
    }
    let n = egui::vec2(-d.y, d.x) * (0.5 * width / len);
    let base = mesh.vertices.len() as u32;
    for p in [a + n, a - n, b - n, b + n] {
        mesh.colored_vertex(p, color);
    }
    mesh.add_triangle(base, base + 1, base + 2);
    mesh.add_triangle(base, base + 2, base + 3);
}

impl ViewerApp {
    /// Paint the scene into `rect`.
    pub(crate) fn paint(&self, painter: &Painter, rect: Rect) {
        if !self.host_clears_background {
            painter.rect_filled(rect, 0.0, BACKGROUND);
        }
        if !self.camera.is_orbit() {
            self.paint_grid(painter, rect);
        }
        self.paint_planes(painter, rect);
        let sys = self.runner.system();
        let x = sys.positions();
        let screen: Vec<Option<Pos2>> = x
            .iter()
            .map(|p| self.camera.project(rect, *p).map(|(s, _)| s))
            .collect();
        let mut shapes = Vec::new();
        // Springs and free particles go into one mesh of plain quads: no
        // per-shape tessellation or anti-aliasing feathering, which for
        // cloth-32 (5 826 springs) costs more than the simulation itself;
        // or, for a large scene in a host with a flat painter, into one
        // flat batch of lines and squares.
        let mut mesh = egui::Mesh::default();
        for &(a, b) in self.model.constraint_edges() {
            if let (Some(Some(a)), Some(Some(b))) = (screen.get(a), screen.get(b)) {
                push_segment(&mut mesh, *a, *b, 2.0, CONSTRAINT);
            }
        }
        let many_springs = self.model.spring_count() > MANY_SPRINGS;
        let many = x.len() > 400;
        let mut flat = self
            .flat_painter
            .as_ref()
            .filter(|_| many_springs)
            .map(|_| FlatBatch::default());
        let width = if many_springs { 1.0 } else { 2.0 };
        for s in self.model.springs() {
            if let (Some(Some(a)), Some(Some(b))) = (screen.get(s.a), screen.get(s.b)) {
                let l = (x[s.a] - x[s.b]).norm();
                let strain = if s.rest > 0.0 {
                    (l - s.rest) / s.rest
                } else {
                    0.0
                };
                match &mut flat {
                    Some(f) => f.line(*a, *b, strain_color(strain)),
                    None => push_segment(&mut mesh, *a, *b, width, strain_color(strain)),
                }
            }
        }
        let radius = if many { 2.5 } else { 5.0 };
        for (i, p) in self.model.particles().iter().enumerate() {
            let Some(Some(s)) = screen.get(i) else {
                continue;
            };
            match p.control {
                Control::Free if many => match &mut flat {
                    Some(f) => f.square(*s, radius, PARTICLE),
                    None => mesh.add_colored_rect(
                        Rect::from_center_size(*s, egui::vec2(2.0 * radius, 2.0 * radius)),
                        PARTICLE,
                    ),
                },
                Control::Free => shapes.push(Shape::circle_filled(*s, radius, PARTICLE)),
                Control::Fixed => shapes.push(Shape::rect_filled(
                    Rect::from_center_size(*s, egui::vec2(2.6 * radius, 2.6 * radius)),
                    1.0,
                    FIXED,
                )),
                Control::Circle { center, radius: r } => {
                    self.push_circle(&mut shapes, rect, center, r);
                    shapes.push(Shape::circle_filled(*s, radius * 1.3, MOTOR));
                }
            }
        }
        painter.add(Shape::mesh(mesh));
        if let (Some(f), Some(draw)) = (flat, &self.flat_painter) {
            draw(painter, f);
        }
        painter.extend(shapes);
        self.paint_grab(painter, rect);
        self.paint_gesture(painter, rect);
    }

    fn push_circle(&self, shapes: &mut Vec<Shape>, rect: Rect, center: Vec3, r: f64) {
        let points: Vec<Pos2> = (0..=48)
            .filter_map(|k| {
                let a = k as f64 / 48.0 * std::f64::consts::TAU;
                let p = center + Vec3::new(a.cos(), a.sin(), 0.0) * r;
                self.camera.project(rect, p).map(|(s, _)| s)
            })
            .collect();
        shapes.push(Shape::line(points, Stroke::new(1.0, MOTOR)));
        if let Some((c, _)) = self.camera.project(rect, center) {
            shapes.push(Shape::circle_stroke(c, 3.0, Stroke::new(1.0, MOTOR)));
        }
    }

    fn paint_grid(&self, painter: &Painter, rect: Rect) {
        let ppm = self.camera.pixels_per_metre(rect, Vec3::zeros());
        // The spacing: a power of ten giving lines 40–400 px apart.
        let spacing = 10f64.powf((40.0 / ppm).log10().ceil());
        let lo = self
            .camera
            .unproject(rect, rect.left_bottom(), Vec3::zeros());
        let hi = self.camera.unproject(rect, rect.right_top(), Vec3::zeros());
        let stroke = Stroke::new(1.0, Color32::from_gray(228));
        let axis = Stroke::new(1.0, Color32::from_gray(200));
        // With a host's flat painter the lines go to it as one batch of
        // 1-pixel lines on the pixel centres egui would round them to (the
        // same pixels); egui's own line is a feathered, textured strip
        // whose every 4×4 block across the scene is shaded under software
        // rendering.
        let mut flat = self.flat_painter.as_ref().map(|_| FlatBatch::default());
        let ppp = painter.pixels_per_point();
        let mut line = |a: Pos2, b: Pos2, st: Stroke| match &mut flat {
            Some(f) => {
                let c = |v: f32| ((v * ppp - 0.5).round() + 0.5) / ppp;
                if a.x == b.x {
                    let x = c(a.x);
                    f.line(Pos2::new(x, a.y), Pos2::new(x, b.y), st.color);
                } else {
                    let y = c(a.y);
                    f.line(Pos2::new(a.x, y), Pos2::new(b.x, y), st.color);
                }
            }
            None => {
                painter.line_segment([a, b], st);
            }
        };
        let mut k = (lo.x / spacing).floor();
        while k * spacing <= hi.x && k < 1e6 {
            let sx = self.camera.project(rect, Vec3::new(k * spacing, 0.0, 0.0));
            if let Some((s, _)) = sx {
                let st = if k == 0.0 { axis } else { stroke };
                line(
                    Pos2::new(s.x, rect.top()),
                    Pos2::new(s.x, rect.bottom()),
                    st,
                );
            }
            k += 1.0;
        }
        let mut k = (lo.y / spacing).floor();
        while k * spacing <= hi.y && k < 1e6 {
            let sy = self.camera.project(rect, Vec3::new(0.0, k * spacing, 0.0));
            if let Some((s, _)) = sy {
                let st = if k == 0.0 { axis } else { stroke };
                line(
                    Pos2::new(rect.left(), s.y),
                    Pos2::new(rect.right(), s.y),
                    st,
                );
            }
            k += 1.0;
        }
        if let (Some(f), Some(draw)) = (flat, &self.flat_painter) {
            draw(painter, f);
        }
        painter.text(
            rect.left_bottom() + egui::vec2(6.0, -6.0),
            egui::Align2::LEFT_BOTTOM,
            format!("grid {}", super::format::quantity(spacing, "m")),
            egui::FontId::proportional(11.0),
            Color32::from_gray(140),
        );
    }

    fn paint_planes(&self, painter: &Painter, rect: Rect) {
        let reach = {
            let a = self
                .camera
                .unproject(rect, rect.left_top(), self.camera.focus());
            let b = self
                .camera
                .unproject(rect, rect.right_bottom(), self.camera.focus());
            (a - b).norm().max(1.0)
        };
        for plane in self.model.planes() {
            let n = plane.normal.normalize();
            // Two unit tangents of the plane; in 2D the first lies in x–y.
            let t1 = Vec3::new(-n.y, n.x, 0.0)
                .try_normalize(1e-12)
                .unwrap_or_else(Vec3::x);
            let t2 = n.cross(&t1);
            let c = plane.point + t1 * t1.dot(&(self.camera.focus() - plane.point));
            if self.camera.is_orbit() {
                let h = reach * 0.5;
                let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
                let pts: Vec<Pos2> = corners
                    .iter()
                    .filter_map(|(a, b)| {
                        let p = c + (t1 * *a + t2 * *b) * h;
                        self.camera.project(rect, p).map(|(s, _)| s)
                    })
                    .collect();
                if pts.len() == 4 {
                    painter.add(Shape::convex_polygon(
                        pts,
                        Color32::from_rgba_unmultiplied(90, 150, 90, 50),
                        Stroke::new(1.5, PLANE),
                    ));
                }
                continue;
            }
            let ends = (
                self.camera.project(rect, c - t1 * reach),
                self.camera.project(rect, c + t1 * reach),
            );
            let (Some((a, _)), Some((b, _))) = ends else {
                continue;
            };
            painter.line_segment([a, b], Stroke::new(2.5, PLANE));
            // Hatching on the solid side, every 12 px.
            let ppm = self.camera.pixels_per_metre(rect, c);
            let step = 12.0 / ppm;
            let count = ((2.0 * reach / step) as usize).min(2000);
            for k in 0..count {
                let p = c - t1 * reach + t1 * (k as f64 * step);
                let q = p - (n + t1) * (8.0 / ppm);
                if let (Some((ps, _)), Some((qs, _))) =
                    (self.camera.project(rect, p), self.camera.project(rect, q))
                {
                    painter.line_segment([ps, qs], Stroke::new(1.0, PLANE));
                }
            }
        }
    }

    fn paint_grab(&self, painter: &Painter, rect: Rect) {
        // The hovered or selected particle: a ring around it.
        for (hit, color) in [(self.selected, FIXED), (self.hovered, GRAB)] {
            if let Some(Hit::Particle(i)) = hit {
                if let Some(p) = self.screen_of_in(rect, i) {
                    painter.circle_stroke(p, 9.0, Stroke::new(1.5, color));
                }
            }
        }
        let Some(m) = self.runner.grabbed() else {
            return;
        };
        // The rest of the grabbed patch: small rings.
        let x = self.runner.system().positions();
        for s in self.runner.grabbed_all().iter().skip(1) {
            if let Some((p, _)) = x
                .get(s.particle)
                .and_then(|&x| self.camera.project(rect, x))
            {
                painter.circle_stroke(p, 3.5, Stroke::new(1.0, GRAB));
            }
        }
        let x = self.runner.system().positions()[m.particle];
        if let (Some((a, _)), Some((b, _))) = (
            self.camera.project(rect, x),
            self.camera.project(rect, m.target),
        ) {
            painter.add(Shape::dashed_line(
                &[a, b],
                Stroke::new(1.5, GRAB),
                6.0,
                4.0,
            ));
            painter.circle_stroke(b, 5.0, Stroke::new(1.5, GRAB));
            painter.circle_stroke(a, 7.0, Stroke::new(1.5, GRAB));
        }
    }

    fn paint_gesture(&self, painter: &Painter, rect: Rect) {
        let Some(g) = self.gesture else {
            return;
        };
        if !g.dragging || g.grabbing || g.button != egui::PointerButton::Primary {
            return;
        }
        let preview = Stroke::new(1.5, Color32::from_rgb(60, 60, 60));
        match (self.tool, g.hit) {
            (Tool::Build, Hit::Particle(i)) | (Tool::Motor, Hit::Particle(i)) => {
                if let Some(a) = self.screen_of_in(rect, i) {
                    painter.add(Shape::dashed_line(&[a, g.current], preview, 5.0, 4.0));
                }
            }
            (Tool::Plane, _) => {
                painter.line_segment([g.origin, g.current], Stroke::new(2.5, PLANE));
                let d = g.current - g.origin;
                let n = egui::vec2(d.y, -d.x).normalized() * 20.0;
                let mid = g.origin + d * 0.5;
                painter.arrow(mid, n, Stroke::new(1.5, PLANE));
            }
            _ => {}
        }
    }

    fn screen_of_in(&self, rect: Rect, i: usize) -> Option<Pos2> {
        let x = *self.runner.system().positions().get(i)?;
        self.camera.project(rect, x).map(|(p, _)| p)
    }
}
