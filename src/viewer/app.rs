//! The viewer's state and its edits: the model, the running simulation, the
//! undo history, the camera and the tool settings.
//!
//! Every edit goes through [`ViewerApp::edit`]: snapshot the present for
//! undo, change the model, rebuild the system carrying the live state over.
//! A rebuild the runtime refuses (a bad value) undoes the edit and shows
//! the runtime's error, so a bad edit never leaves a half-built scene.

use super::camera::Camera;
use super::error::ViewerError;
use super::history::{History, Snapshot};
use super::model::{Control, Model, Plane, Spring};
use super::runner::Runner;
use super::tools::{Gesture, Hit, Tool};
use crate::scene::IntegratorSettings;
use crate::sim::Vec3;
use std::path::PathBuf;

/// Parameters of the things the tools create.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolSettings {
    /// Mass of a new particle (kg).
    pub mass: f64,
    /// Stiffness of new springs, and of all springs when changed (N/m).
    pub ks: f64,
    /// Damping of new springs, and of all springs when changed (N·s/m).
    pub kd: f64,
    /// Angular frequency `ω` of the grabbed particle on the mouse spring
    /// (rad/s): `ks = m ω²`, `kd = 2 m ω`.
    pub grab_omega: f64,
    /// Angular speed of new circle motors (rad/s).
    pub motor_omega: f64,
    /// Restitution of new planes.
    pub restitution: f64,
    /// Linear friction coefficient of new planes (s/m).
    pub friction: f64,
}

impl Default for ToolSettings {
    fn default() -> Self {
        Self {
            mass: 1.0,
            ks: 200.0,
            kd: 1.0,
            grab_omega: 20.0,
            motor_omega: 2.0,
            restitution: 0.5,
            friction: 0.0,
        }
    }
}

/// The interactive viewer: everything the window shows, driven by
/// [`ViewerApp::ui`] (one call per frame), the same code in the eframe
/// window and in the headless tests.
pub struct ViewerApp {
    /// The scene being edited.
    pub model: Model,
    /// The running simulation.
    pub runner: Runner,
    /// Undo and redo.
    pub history: History,
    /// The scene view's camera.
    pub camera: Camera,
    /// The active tool.
    pub tool: Tool,
    /// Parameters of new objects.
    pub settings: ToolSettings,
    /// The scene file path (the text field of the file section).
    pub path: String,
    /// The last message for the user (errors of edits and files, "saved").
    pub status: Option<String>,
    /// The directory a scene without a file is saved to (the working
    /// directory by default).
    pub default_dir: PathBuf,
    /// Whether the help overlay is shown (F1, `?`).
    pub show_help: bool,
    /// What the pointer is over in the scene view (for the inspector).
    pub hovered: Option<Hit>,
    /// The particle or spring last clicked (for the inspector).
    pub selected: Option<Hit>,
    /// The scene files of the scene picker (`examples/scenes/*.ron`).
    pub example_scenes: Vec<PathBuf>,
    pub(crate) gesture: Option<Gesture>,
    pub(crate) fit_pending: bool,
    /// The view rectangle of the last frame (for tests and camera fitting).
    pub(crate) view_rect: Option<egui::Rect>,
    /// Whether the host clears the frame to [`BACKGROUND`](super::draw::BACKGROUND)
    /// (the window does), so that the scene view needs no background
    /// rectangle: under software rendering a full-window quad costs
    /// several milliseconds a frame.
    pub(crate) host_clears_background: bool,
    /// Whether the host fills the control panel's background itself (the
    /// window does, with a clear of [`panel_rect`](Self::panel_rect)), so
    /// that the panel's frame draws no fill: egui's fill is a textured,
    /// blended quad over a quarter of the window, shaded pixel by pixel
    /// under software rendering.
    pub(crate) host_fills_panel: bool,
    /// The control panel's background rectangle (its frame) in the last
    /// frame.
    pub(crate) panel_rect: Option<egui::Rect>,
    /// The host's direct painter of large scenes' springs and particles
    /// (the window's GL lines); `None`: everything goes through egui meshes.
    pub(crate) flat_painter: Option<super::draw::FlatPainter>,
}

impl ViewerApp {
    /// A viewer of `model`; its scene file is `path` (for save).
    pub fn new(model: Model, path: Option<PathBuf>) -> Result<Self, ViewerError> {
        let runner = Runner::new(&model)?;
        let mut settings = ToolSettings::default();
        if let Some(s) = model.springs().next() {
            settings.ks = s.ks;
            settings.kd = s.kd;
        }
        if let Some(p) = model.particles().first() {
            settings.mass = p.mass;
        }
        let camera = Self::camera_for(&model);
        Ok(Self {
            model,
            runner,
            history: History::default(),
            camera,
            tool: Tool::Build,
            settings,
            path: path.map(|p| p.display().to_string()).unwrap_or_default(),
            status: None,
            default_dir: PathBuf::from("."),
            show_help: false,
            hovered: None,
            selected: None,
            example_scenes: example_scenes(),
            gesture: None,
            fit_pending: true,
            view_rect: None,
            host_clears_background: false,
            host_fills_panel: false,
            panel_rect: None,
            flat_painter: None,
        })
    }

    /// An empty scene.
    pub fn empty() -> Self {
        Self::new(Model::new(), None).expect("the empty scene builds")
    }

    /// The viewer of the scene file at `path`.
    pub fn open(path: PathBuf) -> Result<Self, ViewerError> {
        let model = Model::load(&path)?;
        Self::new(model, Some(path))
    }

    // ----- edits ---------------------------------------------------------

    fn present(&self, label: &str) -> Snapshot {
        let (system, mouse) = self.runner.snapshot();
        Snapshot {
            label: label.to_string(),
            model: self.model.clone(),
            system,
            mouse,
        }
    }

    /// Apply an edit to the model: `change` edits it and returns, for each
    /// particle after the edit, its index before (`None`: new). On a
    /// refused rebuild the edit is undone and the error shown.
    pub fn edit(
        &mut self,
        label: &str,
        change: impl FnOnce(&mut Model) -> Vec<Option<usize>>,
    ) -> Result<(), ViewerError> {
        let before = self.present(label);
        let origin = change(&mut self.model);
        match self.runner.rebuild(&self.model, &origin) {
            Ok(()) => {
                self.history.push(before);
                self.status = None;
                Ok(())
            }
            Err(e) => {
                self.model = before.model;
                self.runner
                    .restore(&self.model, before.system, before.mouse);
                self.status = Some(format!("{label}: {e}"));
                Err(e)
            }
        }
    }

    fn same(n: usize) -> Vec<Option<usize>> {
        (0..n).map(Some).collect()
    }

    /// Add a particle at `x` (the tool's mass); returns its index.
    pub fn add_particle(&mut self, x: Vec3) -> Result<usize, ViewerError> {
        let mass = self.settings.mass;
        let mut index = 0;
        self.edit("add particle", |m| {
            let n = m.particles().len();
            index = m.add_particle(mass, x);
            let mut o = Self::same(n);
            o.push(None);
            o
        })?;
        Ok(index)
    }

    /// Connect `a` and `b` with a spring whose rest length is their
    /// current distance in the running system.
    pub fn add_spring(&mut self, a: usize, b: usize) -> Result<(), ViewerError> {
        let x = self.runner.system().positions();
        if a == b || a >= x.len() || b >= x.len() {
            return Ok(());
        }
        let rest = (x[a] - x[b]).norm();
        let (ks, kd) = (self.settings.ks, self.settings.kd);
        self.edit("add spring", |m| {
            m.add_spring(Spring { a, b, rest, ks, kd });
            Self::same(m.particles().len())
        })
    }

    /// Toggle particle `i` between free and fixed (where it is now).
    pub fn toggle_fixed(&mut self, i: usize) -> Result<(), ViewerError> {
        let Some(p) = self.model.particles().get(i) else {
            return Ok(());
        };
        let at = self.runner.system().positions()[i];
        if p.control == Control::Free {
            self.edit("fix particle", |m| {
                m.set_fixed(i, at);
                Self::same(m.particles().len())
            })
        } else {
            self.edit("free particle", |m| {
                m.set_free(i);
                Self::same(m.particles().len())
            })
        }
    }

    /// Make particle `i` a circle motor around `center`, starting where it
    /// is now (the phase is chosen so that it does not jump).
    pub fn make_motor(&mut self, i: usize, center: Vec3) -> Result<(), ViewerError> {
        let sys = self.runner.system();
        let Some(&x) = sys.positions().get(i) else {
            return Ok(());
        };
        let d = x - center;
        let radius = (d.x * d.x + d.y * d.y).sqrt();
        let omega = self.settings.motor_omega;
        let phase = d.y.atan2(d.x) - omega * sys.time();
        let center = Vec3::new(center.x, center.y, x.z);
        self.edit("make motor", |m| {
            m.set_motor(i, center, radius, omega, phase);
            Self::same(m.particles().len())
        })
    }

    /// Add a plane through `point` with inward normal `normal` (the tool's
    /// restitution and friction).
    pub fn add_plane(&mut self, point: Vec3, normal: Vec3) -> Result<(), ViewerError> {
        let plane = Plane {
            point,
            normal,
            restitution: self.settings.restitution,
            friction: self.settings.friction,
        };
        self.edit("add plane", |m| {
            m.add_plane(plane);
            Self::same(m.particles().len())
        })
    }

    /// Delete particle `i` and its springs.
    pub fn delete_particle(&mut self, i: usize) -> Result<(), ViewerError> {
        if i >= self.model.particles().len() {
            return Ok(());
        }
        self.edit("delete particle", |m| {
            m.remove_particle(i).into_iter().map(Some).collect()
        })
    }

    /// Delete spring `k`.
    pub fn delete_spring(&mut self, k: usize) -> Result<(), ViewerError> {
        self.edit("delete spring", |m| {
            m.remove_spring(k);
            Self::same(m.particles().len())
        })
    }

    /// Delete plane `k`.
    pub fn delete_plane(&mut self, k: usize) -> Result<(), ViewerError> {
        self.edit("delete plane", |m| {
            m.remove_plane(k);
            Self::same(m.particles().len())
        })
    }

    /// Set the global forces: gravity along −y (m/s²) and drag (N·s/m).
    pub fn set_forces(&mut self, gravity: f64, drag: f64) -> Result<(), ViewerError> {
        self.edit("change forces", |m| {
            m.set_forces(Vec3::new(0.0, -gravity, 0.0), drag);
            Self::same(m.particles().len())
        })
    }

    /// Set every spring's `ks` and `kd` (and those of new springs).
    pub fn set_spring_constants(&mut self, ks: f64, kd: f64) -> Result<(), ViewerError> {
        self.settings.ks = ks;
        self.settings.kd = kd;
        self.edit("change springs", |m| {
            m.set_spring_constants(ks, kd);
            Self::same(m.particles().len())
        })
    }

    /// Revert the last edit; returns whether there was one.
    pub fn undo(&mut self) -> bool {
        let present = self.present("");
        match self.history.undo(present) {
            Some(back) => {
                self.restore(back);
                true
            }
            None => false,
        }
    }

    /// Repeat the last undone edit; returns whether there was one.
    pub fn redo(&mut self) -> bool {
        let present = self.present("");
        match self.history.redo(present) {
            Some(forward) => {
                self.restore(forward);
                true
            }
            None => false,
        }
    }

    /// Put a snapshot back: the model, the live system, the integrator
    /// settings and the tool's spring constants (those of the model's
    /// first spring); clears a blow-up's error.
    fn restore(&mut self, s: Snapshot) {
        let other_kind = s.model.is_3d() != self.model.is_3d();
        self.model = s.model;
        self.runner.restore(&self.model, s.system, s.mouse);
        if let Some(first) = self.model.springs().next() {
            self.settings.ks = first.ks;
            self.settings.kd = first.kd;
        }
        if other_kind {
            self.camera = Self::camera_for(&self.model);
            self.fit_pending = true;
        }
        self.gesture = None;
        self.status = None;
    }

    fn camera_for(model: &Model) -> Camera {
        if model.is_3d() {
            Camera::orbit(Vec3::zeros(), 3.0)
        } else {
            Camera::default()
        }
    }

    // ----- simulation ------------------------------------------------------

    /// Back to the model's start state (paused; clears a blow-up's error).
    pub fn reset(&mut self) {
        match self.runner.reset(&self.model) {
            Ok(()) => self.status = None,
            Err(e) => self.status = Some(format!("reset: {e}")),
        }
        self.gesture = None;
    }

    /// Choose the integrator settings live (name, step, collision policy);
    /// stored in the scene, so saved with it. Refused settings change
    /// nothing and are shown.
    pub fn configure(&mut self, settings: IntegratorSettings) -> Result<(), ViewerError> {
        let result = self.runner.configure(&settings);
        match &result {
            Ok(()) => self.model.set_integrator(settings),
            Err(e) => self.status = Some(e.to_string()),
        }
        result
    }

    /// Choose the integrator by name.
    pub fn set_integrator(&mut self, name: &str) -> Result<(), ViewerError> {
        let mut s = self.model.integrator().clone();
        s.name = name.to_string();
        self.configure(s)
    }

    /// Choose the step (s).
    pub fn set_dt(&mut self, dt: f64) -> Result<(), ViewerError> {
        let mut s = self.model.integrator().clone();
        s.dt = dt;
        self.configure(s)
    }

    // ----- files -------------------------------------------------------------

    /// Save the model to the path of the file field; with an empty field,
    /// to [`default_path`](Self::default_path) in the working directory
    /// (the field then shows it, so that the next save goes there too).
    pub fn save(&mut self) -> Result<(), ViewerError> {
        if self.path.trim().is_empty() {
            self.path = self.default_path().display().to_string();
        }
        let path = PathBuf::from(self.path.trim());
        let result = self.model.save(&path);
        self.status = Some(match &result {
            Ok(()) => format!("saved {}", path.display()),
            Err(e) => format!("save: {e}"),
        });
        result
    }

    /// Where a scene without a file is saved: `<scene name>.ron` in
    /// [`default_dir`](Self::default_dir), `<name>-2.ron`, `<name>-3.ron`,
    /// … when taken.
    pub fn default_path(&self) -> PathBuf {
        let name: String = self
            .model
            .scene()
            .name
            .chars()
            .map(|c| {
                if c.is_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '-'
                }
            })
            .collect();
        let name = if name.is_empty() {
            "scene".to_string()
        } else {
            name
        };
        let mut path = self.default_dir.join(format!("{name}.ron"));
        let mut k = 2;
        while path.exists() {
            path = self.default_dir.join(format!("{name}-{k}.ron"));
            k += 1;
        }
        path
    }

    /// Load the file of the file field, replacing the scene (undoable:
    /// undo brings the previous scene back).
    pub fn load(&mut self) -> Result<(), ViewerError> {
        let path = PathBuf::from(self.path.trim());
        let result =
            Model::load(&path).and_then(|m| self.replace(&format!("load {}", path.display()), m));
        self.status = Some(match &result {
            Ok(()) => format!(
                "loaded {} (Ctrl+Z: back to the previous scene)",
                path.display()
            ),
            Err(e) => e.to_string(),
        });
        result
    }

    /// Open the scene file `path` (the scene picker): load it and take it
    /// as the file field's path.
    pub fn open_file(&mut self, path: &std::path::Path) -> Result<(), ViewerError> {
        let previous = std::mem::replace(&mut self.path, path.display().to_string());
        let result = self.load();
        if result.is_err() {
            self.path = previous;
        }
        result
    }

    /// Replace the scene by `model` (paused, view refitted) as an edit
    /// labelled `label`: undo brings the previous scene back.
    pub fn replace(&mut self, label: &str, model: Model) -> Result<(), ViewerError> {
        let runner = Runner::new(&model)?;
        let before = self.present(label);
        self.history.push(before);
        self.runner = runner;
        if model.is_3d() != self.camera.is_orbit() {
            self.camera = Self::camera_for(&model);
        }
        self.model = model;
        if let Some(first) = self.model.springs().next() {
            self.settings.ks = first.ks;
            self.settings.kd = first.kd;
        }
        self.gesture = None;
        self.fit_pending = true;
        Ok(())
    }

    /// Whether the window should keep repainting: while the simulation runs
    /// or a gesture is in progress. Otherwise the window sleeps until input.
    pub fn wants_repaint(&self) -> bool {
        self.runner.running || self.gesture.is_some()
    }

    /// Let the host draw large scenes' springs and free particles itself
    /// and the grid ([`FlatBatch`](super::draw::FlatBatch)es, handed to
    /// `painter`, as the window does with GL lines); `None`: everything
    /// through egui meshes (the default).
    pub fn set_flat_painter(&mut self, painter: Option<super::draw::FlatPainter>) {
        self.flat_painter = painter;
    }

    /// The view rectangle of the last frame, once one was drawn.
    pub fn view_rect(&self) -> Option<egui::Rect> {
        self.view_rect
    }

    /// Screen position of particle `i` in the last frame's view.
    pub fn screen_of(&self, i: usize) -> Option<egui::Pos2> {
        let rect = self.view_rect?;
        let x = *self.runner.system().positions().get(i)?;
        self.camera.project(rect, x).map(|(p, _)| p)
    }

    /// World point under screen position `p` (on the plane `z = 0` facing
    /// the camera, through its focus).
    pub fn world_at(&self, p: egui::Pos2) -> Option<Vec3> {
        let rect = self.view_rect?;
        Some(self.camera.unproject(rect, p, self.camera.focus()))
    }
}

/// The scene files of `examples/scenes` (in the working directory, else
/// in this crate's source tree), sorted by name.
fn example_scenes() -> Vec<PathBuf> {
    let dirs = [
        PathBuf::from("examples/scenes"),
        PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/scenes")),
    ];
    for dir in dirs {
        if let Ok(entries) = std::fs::read_dir(&dir) {
            let mut files: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "ron"))
                .collect();
            if !files.is_empty() {
                files.sort();
                return files;
            }
        }
    }
    Vec::new()
}
