//! The scene view's mouse handling: tools, picking and gestures.
//!
//! | input | Build (default) | Grab | Fix | Motor | Plane | Delete |
//! |---|---|---|---|---|---|---|
//! | click empty space | add particle | – | – | – | – | – |
//! | click particle | – | – | toggle fixed | free it again | – | delete it |
//! | Ctrl/Shift-click particle | toggle fixed | toggle fixed | toggle fixed | toggle fixed | – | – |
//! | drag particle → particle | spring (rest = current distance) | grab | – | motor around the release point | – | – |
//! | drag particle → empty | new particle + spring | grab | – | motor around the release point | – | – |
//! | drag in empty space | pan (orbit in 3D) | pan (orbit in 3D) | – | – | plane along the drag | – |
//! | click spring / plane | – | – | – | – | – | delete it |
//!
//! In every tool: right-button press on a particle grabs it (mouse spring to
//! the cursor until release); right-drag in empty space pans (orbits in
//! 3D); middle-drag pans; the wheel zooms about the cursor.
//!
//! A drag released outside the scene view is cancelled.
//!
//! Presses are read from the raw pointer state, and a drag starts from the
//! pointer's *press origin*, not from where egui decides a drag began
//! (which is already past the drag threshold).

use super::app::ViewerApp;
use crate::sim::Vec3;
use egui::{Modifiers, PointerButton, Pos2, Rect, Response, Vec2};

/// Distance (px) the pointer must move from its press origin to be a drag.
pub const DRAG_THRESHOLD: f32 = 5.0;

/// The tools of the scene view.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tool {
    /// Click to add particles, drag between particles to add springs.
    Build,
    /// Press on a particle to pull it with a mouse spring.
    Grab,
    /// Click a particle to fix or free it.
    Fix,
    /// Drag from a particle to a centre to make it a circle motor.
    Motor,
    /// Drag a line to add a plane (normal to the left of the drag).
    Plane,
    /// Click a particle, spring or plane to delete it.
    Delete,
}

impl Tool {
    /// Every tool, in toolbar order.
    pub const ALL: [Tool; 6] = [
        Tool::Build,
        Tool::Grab,
        Tool::Fix,
        Tool::Motor,
        Tool::Plane,
        Tool::Delete,
    ];

    /// The toolbar label.
    pub fn label(self) -> &'static str {
        match self {
            Tool::Build => "Build",
            Tool::Grab => "Grab",
            Tool::Fix => "Fix",
            Tool::Motor => "Motor",
            Tool::Plane => "Plane",
            Tool::Delete => "Delete",
        }
    }

    /// One line of help for the tool.
    pub fn help(self) -> &'static str {
        match self {
            Tool::Build => "click: particle · drag particle to particle: spring · Ctrl-click: fix",
            Tool::Grab => "press a particle and drag: pull it with a mouse spring",
            Tool::Fix => "click a particle: fix / free it",
            Tool::Motor => "drag from a particle to the centre of its circle",
            Tool::Plane => "drag a line: plane, solid side to the right of the drag",
            Tool::Delete => "click a particle, spring or plane to delete it",
        }
    }
}

/// What is under the cursor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Hit {
    /// Nothing.
    Empty,
    /// Particle `i`.
    Particle(usize),
    /// Spring `k` of the model.
    Spring(usize),
    /// Plane `k` of the model.
    Plane(usize),
}

/// A press in progress.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gesture {
    /// The button held.
    pub button: PointerButton,
    /// Where it was pressed (px).
    pub origin: Pos2,
    /// What was under the press.
    pub hit: Hit,
    /// Modifiers at the press.
    pub modifiers: Modifiers,
    /// Whether the pointer has moved past [`DRAG_THRESHOLD`].
    pub dragging: bool,
    /// Whether this press is a grab (mouse spring active).
    pub grabbing: bool,
    /// Where the pointer is now (px).
    pub current: Pos2,
    /// Whether the pointer is outside the scene view (or the window) now.
    pub outside: bool,
}

const PICK_RADIUS: f32 = 9.0;

impl ViewerApp {
    /// What is under screen position `p` (particles first, then springs, then planes).
    pub fn hit_test(&self, rect: Rect, p: Pos2, pick_springs: bool) -> Hit {
        let sys = self.runner.system();
        let mut best: Option<(usize, f32)> = None;
        for (i, x) in sys.positions().iter().enumerate() {
            if let Some((s, _)) = self.camera.project(rect, *x) {
                let d = s.distance(p);
                if d <= PICK_RADIUS && best.is_none_or(|(_, b)| d < b) {
                    best = Some((i, d));
                }
            }
        }
        if let Some((i, _)) = best {
            return Hit::Particle(i);
        }
        if pick_springs {
            for (k, s) in self.model.springs().enumerate() {
                let ends = (
                    self.camera.project(rect, sys.positions()[s.a]),
                    self.camera.project(rect, sys.positions()[s.b]),
                );
                if let (Some((a, _)), Some((b, _))) = ends {
                    if segment_distance(p, a, b) <= 4.0 {
                        return Hit::Spring(k);
                    }
                }
            }
            for (k, plane) in self.model.planes().enumerate() {
                let x = self.camera.unproject(rect, p, plane.point);
                let n = plane.normal.normalize();
                let ppm = self.camera.pixels_per_metre(rect, x) as f32;
                if ((x - plane.point).dot(&n) as f32 * ppm).abs() <= 5.0 && !self.camera.is_orbit()
                {
                    return Hit::Plane(k);
                }
            }
        }
        Hit::Empty
    }

    /// Handle the pointer over the scene view for this frame.
    pub(crate) fn handle_pointer(&mut self, ui: &egui::Ui, rect: Rect, response: &Response) {
        let (pos, origin, delta, modifiers, scroll, velocity) = ui.input(|i| {
            (
                i.pointer.latest_pos(),
                i.pointer.press_origin(),
                i.pointer.delta(),
                i.modifiers,
                i.smooth_scroll_delta.y,
                i.pointer.velocity(),
            )
        });
        if response.hovered() && scroll != 0.0 {
            if let Some(p) = pos {
                self.camera.zoom(rect, (scroll as f64 / 200.0).exp(), p);
            }
        }
        // The press of this frame, from its own event: its position and
        // modifiers. (A quick click presses and releases within one frame,
        // after which egui has already forgotten the press origin; a quick
        // Ctrl-click may release Ctrl within the frame too.)
        let press = ui.input(|i| {
            i.events.iter().find_map(|e| match e {
                egui::Event::PointerButton {
                    pos,
                    button,
                    pressed: true,
                    modifiers,
                } => Some((*button, *pos, *modifiers)),
                _ => None,
            })
        });
        self.hovered = match pos {
            Some(p) if response.hovered() && rect.contains(p) => {
                Some(self.hit_test(rect, p, true)).filter(|h| *h != Hit::Empty)
            }
            _ => None,
        };
        if let (Some((button, at, with)), None) = (press, self.gesture) {
            let origin = origin.unwrap_or(at);
            let on_view = ui.ctx().layer_id_at(origin) == Some(response.layer_id);
            if on_view && rect.contains(origin) {
                self.begin(rect, button, origin, with | modifiers);
            }
        }
        let Some(mut g) = self.gesture else {
            return;
        };
        if let Some(p) = pos {
            g.current = p;
        }
        g.outside = pos.is_none_or(|p| !rect.contains(p));
        if !g.dragging && g.current.distance(g.origin) > DRAG_THRESHOLD {
            g.dragging = true;
        }
        self.gesture = Some(g);
        if g.grabbing {
            self.move_grab(rect, g.current, velocity);
        } else if g.dragging && self.drags_camera(&g) {
            if g.button == PointerButton::Middle || !self.camera.is_orbit() || modifiers.shift {
                self.camera.pan(rect, delta);
            } else {
                self.camera.orbit_by(delta);
            }
        }
        if ui.input(|i| i.pointer.button_released(g.button)) {
            self.gesture = None;
            self.finish(rect, g);
        }
    }

    fn drags_camera(&self, g: &Gesture) -> bool {
        match g.button {
            PointerButton::Middle => true,
            PointerButton::Secondary => !g.grabbing,
            _ => {
                matches!(g.hit, Hit::Empty | Hit::Spring(_))
                    && matches!(self.tool, Tool::Build | Tool::Grab | Tool::Fix)
            }
        }
    }

    fn begin(&mut self, rect: Rect, button: PointerButton, origin: Pos2, modifiers: Modifiers) {
        let hit = self.hit_test(rect, origin, self.tool == Tool::Delete);
        let grab_tool = self.tool == Tool::Grab && button == PointerButton::Primary;
        let grabbing = matches!(hit, Hit::Particle(_))
            && !(modifiers.command || modifiers.shift)
            && (grab_tool || button == PointerButton::Secondary);
        self.gesture = Some(Gesture {
            button,
            origin,
            hit,
            modifiers,
            dragging: false,
            grabbing,
            current: origin,
            outside: false,
        });
        if let (true, Hit::Particle(i)) = (grabbing, hit) {
            let target = self.cursor_world(rect, origin, i);
            if let Err(e) = self
                .runner
                .grab(&self.model, i, target, self.settings.grab_omega)
            {
                self.status = Some(format!("grab: {e}"));
            }
        }
    }

    /// The world point under the cursor at the depth of particle `i`.
    fn cursor_world(&self, rect: Rect, p: Pos2, i: usize) -> Vec3 {
        let through = self.runner.system().positions()[i];
        self.camera.unproject(rect, p, through)
    }

    fn move_grab(&mut self, rect: Rect, p: Pos2, velocity: Vec2) {
        let Some(m) = self.runner.grabbed().copied() else {
            return;
        };
        let target = self.camera.unproject(rect, p, m.target);
        let ahead = self.camera.unproject(rect, p + velocity * 0.01, m.target);
        let v = (ahead - target) / 0.01;
        let v = if v.iter().all(|e| e.is_finite()) {
            v
        } else {
            Vec3::zeros()
        };
        if let Err(e) = self.runner.drag_to(target, v) {
            self.status = Some(format!("grab: {e}"));
        }
    }

    fn finish(&mut self, rect: Rect, g: Gesture) {
        if g.grabbing {
            self.runner.release();
            return;
        }
        let result = if g.dragging {
            self.finish_drag(rect, g)
        } else {
            self.finish_click(rect, g)
        };
        // The error is already shown in the status line by `edit`.
        let _ = result;
    }

    fn finish_click(&mut self, rect: Rect, g: Gesture) -> Result<(), super::ViewerError> {
        if g.button != PointerButton::Primary {
            return Ok(());
        }
        let toggle = g.modifiers.command || g.modifiers.shift;
        let under = self.hit_test(rect, g.origin, true);
        self.selected = Some(under).filter(|h| *h != Hit::Empty);
        match (self.tool, g.hit) {
            (Tool::Plane, _) => Ok(()),
            (_, Hit::Particle(i)) if toggle => self.toggle_fixed(i),
            (Tool::Fix, Hit::Particle(i)) => self.toggle_fixed(i),
            // A click on a motor frees it (toggling a controlled particle frees it).
            (Tool::Motor, Hit::Particle(i))
                if matches!(
                    self.model.particles()[i].control,
                    super::model::Control::Circle { .. }
                ) =>
            {
                self.toggle_fixed(i)
            }
            (Tool::Delete, Hit::Particle(i)) => self.delete_particle(i),
            (Tool::Delete, Hit::Spring(k)) => self.delete_spring(k),
            (Tool::Delete, Hit::Plane(k)) => self.delete_plane(k),
            (Tool::Build, Hit::Empty | Hit::Spring(_)) => {
                let x = self.camera.unproject(rect, g.origin, self.camera.focus());
                let x = if self.camera.is_orbit() {
                    x
                } else {
                    Vec3::new(x.x, x.y, 0.0)
                };
                self.add_particle(x).map(|_| ())
            }
            _ => Ok(()),
        }
    }

    fn finish_drag(&mut self, rect: Rect, g: Gesture) -> Result<(), super::ViewerError> {
        // A drag released outside the scene view (over the panel, outside
        // the window) is cancelled: nothing is built where nobody can see.
        if g.button != PointerButton::Primary || g.outside {
            return Ok(());
        }
        match (self.tool, g.hit) {
            (Tool::Build, Hit::Particle(a)) => match self.hit_test(rect, g.current, false) {
                Hit::Particle(b) if b != a => self.add_spring(a, b),
                Hit::Particle(_) => Ok(()),
                _ => {
                    let x = self.cursor_world(rect, g.current, a);
                    let b = self.add_particle(x)?;
                    self.add_spring(a, b)
                }
            },
            (Tool::Motor, Hit::Particle(i)) => {
                let center = self.cursor_world(rect, g.current, i);
                self.make_motor(i, center)
            }
            (Tool::Plane, _) => {
                let z = self.camera.focus();
                let a = self.camera.unproject(rect, g.origin, z);
                let b = self.camera.unproject(rect, g.current, z);
                let d = b - a;
                let normal = Vec3::new(-d.y, d.x, 0.0);
                if normal.norm() > 0.0 {
                    self.add_plane(a, normal)
                } else {
                    Ok(())
                }
            }
            _ => Ok(()),
        }
    }
}

/// Distance (px) from `p` to the segment `a b`.
pub fn segment_distance(p: Pos2, a: Pos2, b: Pos2) -> f32 {
    let ab = b - a;
    let len2 = ab.length_sq();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + ab * t)
}
