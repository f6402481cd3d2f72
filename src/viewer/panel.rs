//! One frame of the viewer: the control panel (file, simulation, forces,
//! tools, energy plot), the scene view and the keyboard shortcuts.
//!
//! Shortcuts ([`SHORTCUTS`], listed in the help overlay): Ctrl+S save and
//! F1 help work everywhere, a text field with focus included; the others
//! only when no text field has focus (it takes the keys): Space run/pause,
//! `.` single step, R reset, Ctrl+Z undo, Ctrl+Shift+Z or Ctrl+Y redo,
//! F fit view, 1–6 choose a tool, `?` help, Esc close the help.
//!
//! The energy plot's axes are set by [`energy_bounds`] (the whole history,
//! a margin above the highest value) and ticked by [`ticks`]; its legend
//! sits below it, with the live values.

use super::app::ViewerApp;
use super::camera::Camera;
use super::format::{number, quantity};
use super::runner::EnergySample;
use super::tools::Hit;
use super::tools::Tool;
use crate::integrate::NAMES;
use crate::scene::CollisionPolicy;
use egui::{Color32, Key, RichText, Sense};
use egui_plot::{AxisHints, GridMark, Line, Plot, PlotBounds, PlotPoints};
use std::collections::VecDeque;

/// Every keyboard shortcut and what it does (the help overlay's table).
pub const SHORTCUTS: &[(&str, &str)] = &[
    ("Space", "run / pause"),
    (".", "one step"),
    ("R", "reset to the start state"),
    ("Ctrl+Z", "undo (edits, New, Load, scene picker)"),
    ("Ctrl+Shift+Z, Ctrl+Y", "redo"),
    (
        "Ctrl+S",
        "save (to <scene>.ron when the file field is empty)",
    ),
    ("F", "fit the view to the scene"),
    ("1 … 6", "Build, Grab, Fix, Motor, Plane, Delete"),
    ("F1, ?", "this help (Esc closes it)"),
];

/// Mouse gestures in every tool (the help overlay's list).
pub const GESTURES: &[(&str, &str)] = &[
    (
        "right-press a particle",
        "grab it and its neighbours (a mouse spring, any tool)",
    ),
    ("right-drag empty space", "pan (orbit in 3D; Shift: pan)"),
    ("middle-drag", "pan"),
    ("wheel", "zoom about the cursor"),
    ("Ctrl/Shift-click a particle", "fix / free it"),
    ("hover, click", "inspect a particle or spring (left panel)"),
    ("release outside the view", "cancel the drag"),
];

/// Strain at which a spring's colour is saturated (±10 %).
pub const STRAIN_FULL: f64 = 0.1;

impl ViewerApp {
    /// Draw one frame into `ui` and advance the simulation by the frame's
    /// duration. The eframe window calls this every frame; the headless
    /// tests call it through egui_kittest.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        self.shortcuts(ui);
        let mut frame = egui::Frame::side_top_panel(ui.style());
        if self.host_fills_panel {
            frame = frame.fill(Color32::TRANSPARENT);
        }
        let margin = frame.inner_margin;
        egui::Panel::left("controls")
            .resizable(true)
            .default_size(280.0)
            .frame(frame)
            .show(ui, |ui| {
                // The frame's fill covers the contents and the inner margin.
                self.panel_rect = Some(ui.max_rect() + margin);
                egui::ScrollArea::vertical().show(ui, |ui| self.controls(ui));
            });
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| self.scene_view(ui));
        self.help_overlay(ui);
        let frame = ui.input(|i| i.stable_dt) as f64;
        self.runner.advance(frame);
        if self.wants_repaint() {
            ui.ctx().request_repaint();
        }
    }

    fn shortcuts(&mut self, ui: &mut egui::Ui) {
        // A text field with focus takes the plain keys and its own undo;
        // Ctrl+S and F1 still work.
        let typing = ui.ctx().egui_wants_keyboard_input();
        // Each key with the modifiers it was pressed with (a fast Ctrl+Z may
        // press and release Ctrl within one frame).
        let keys: Vec<(Key, egui::Modifiers)> = ui.input(|i| {
            i.events
                .iter()
                .filter_map(|e| match e {
                    egui::Event::Key {
                        key,
                        pressed: true,
                        modifiers,
                        ..
                    } => Some((*key, *modifiers)),
                    _ => None,
                })
                .collect()
        });
        for (key, m) in keys {
            match key {
                Key::S if m.command => {
                    if typing {
                        // Commit the field being edited first.
                        ui.ctx().memory_mut(|mem| mem.stop_text_input());
                    }
                    let _ = self.save();
                    continue;
                }
                Key::F1 => {
                    self.show_help = !self.show_help;
                    continue;
                }
                _ if typing => continue,
                Key::Questionmark => self.show_help = !self.show_help,
                Key::Slash if m.shift => self.show_help = !self.show_help,
                Key::Escape => self.show_help = false,
                Key::Space => self.toggle_run(),
                Key::Period => self.runner.single_step(),
                Key::R if !m.command => self.reset(),
                Key::Z if m.command && m.shift => {
                    self.redo();
                }
                Key::Z if m.command => {
                    self.undo();
                }
                Key::Y if m.command => {
                    self.redo();
                }
                Key::F => self.fit_pending = true,
                Key::Num1 => self.tool = Tool::Build,
                Key::Num2 => self.tool = Tool::Grab,
                Key::Num3 => self.tool = Tool::Fix,
                Key::Num4 => self.tool = Tool::Motor,
                Key::Num5 => self.tool = Tool::Plane,
                Key::Num6 => self.tool = Tool::Delete,
                _ => {}
            }
        }
    }

    fn toggle_run(&mut self) {
        if self.runner.running {
            self.runner.pause();
        } else {
            self.runner.run();
        }
    }

    fn scene_view(&mut self, ui: &mut egui::Ui) {
        let (rect, response) = ui.allocate_exact_size(ui.available_size(), Sense::click_and_drag());
        self.view_rect = Some(rect);
        if self.fit_pending && rect.width() > 10.0 {
            // Frame where the scene will be in its first seconds, not only
            // where it starts (a bouncing box, a swinging cloth).
            let points = self
                .runner
                .lookahead(2.0, std::time::Duration::from_millis(80));
            self.camera.fit(rect, points.into_iter());
            self.fit_pending = false;
        }
        self.handle_pointer(ui, rect, &response);
        let painter = ui.painter_at(rect);
        self.paint(&painter, rect);
        painter.text(
            rect.left_top() + egui::vec2(8.0, 6.0),
            egui::Align2::LEFT_TOP,
            format!("{} — {}   (F1: help)", self.tool.label(), self.tool.help()),
            egui::FontId::proportional(13.0),
            Color32::from_gray(90),
        );
    }

    fn controls(&mut self, ui: &mut egui::Ui) {
        ui.heading("phasespace viewer");
        self.file_section(ui);
        ui.separator();
        self.simulation_section(ui);
        ui.separator();
        self.forces_section(ui);
        ui.separator();
        self.tools_section(ui);
        ui.separator();
        self.inspector(ui);
        ui.separator();
        self.energy_plot(ui);
    }

    fn file_section(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let label = ui.label("Scene file");
            ui.add(egui::TextEdit::singleline(&mut self.path).desired_width(150.0))
                .labelled_by(label.id);
        });
        ui.horizontal(|ui| {
            if ui
                .button("Load")
                .on_hover_text("load the file of the field (Ctrl+Z brings this scene back)")
                .clicked()
            {
                let _ = self.load();
            }
            if ui
                .button("Save")
                .on_hover_text("Ctrl+S · to the file of the field (type another path to save as)")
                .clicked()
            {
                let _ = self.save();
            }
            if ui
                .button("New")
                .on_hover_text("an empty scene (undoable)")
                .clicked()
            {
                let _ = self.replace("new scene", super::model::Model::new());
            }
            if ui
                .button("Cloth 32")
                .on_hover_text("the cloth-32 benchmark (undoable)")
                .clicked()
            {
                if let Ok(m) = super::model::Model::cloth(32) {
                    let _ = self.replace("cloth 32", m);
                }
            }
        });
        if !self.example_scenes.is_empty() {
            let mut chosen = None;
            egui::ComboBox::from_label("Example scenes")
                .selected_text("open…")
                .show_ui(ui, |ui| {
                    for path in &self.example_scenes {
                        let name = path.file_stem().map(|s| s.to_string_lossy().to_string());
                        if ui
                            .selectable_label(false, name.unwrap_or_default())
                            .clicked()
                        {
                            chosen = Some(path.clone());
                        }
                    }
                });
            if let Some(path) = chosen {
                let _ = self.open_file(&path);
            }
        }
        ui.horizontal(|ui| {
            let undo = self.history.undo_label().map(|l| format!("Undo {l}"));
            if ui
                .add_enabled(undo.is_some(), egui::Button::new("Undo"))
                .on_hover_text(undo.unwrap_or_default())
                .clicked()
            {
                self.undo();
            }
            let redo = self.history.redo_label().map(|l| format!("Redo {l}"));
            if ui
                .add_enabled(redo.is_some(), egui::Button::new("Redo"))
                .on_hover_text(redo.unwrap_or_default())
                .clicked()
            {
                self.redo();
            }
        });
        if let Some(s) = &self.status {
            ui.add(egui::Label::new(RichText::new(s).color(Color32::from_rgb(40, 90, 160))).wrap());
        }
    }

    fn simulation_section(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let label = if self.runner.running { "Pause" } else { "Run" };
            if ui.button(label).clicked() {
                self.toggle_run();
            }
            if ui.button("Step").clicked() {
                self.runner.single_step();
            }
            if ui.button("Reset").clicked() {
                self.reset();
            }
        });
        if let Some(e) = self.runner.error() {
            ui.label(
                RichText::new(format!("Paused: {e}"))
                    .color(Color32::from_rgb(200, 30, 30))
                    .strong(),
            );
            ui.label(
                "The state from before the jump is kept: lower dt, raise damping, undo, or Reset.",
            );
        }
        let mut name = self.runner.settings().name.clone();
        egui::ComboBox::from_label("Integrator")
            .selected_text(&name)
            .show_ui(ui, |ui| {
                for n in NAMES {
                    ui.selectable_value(&mut name, n.to_string(), *n);
                }
            });
        if name != self.runner.settings().name {
            let _ = self.set_integrator(&name);
        }
        let mut dt = self.runner.dt();
        let dt_response = ui.add(
            egui::Slider::new(&mut dt, 1e-5..=0.05)
                .logarithmic(true)
                .update_while_editing(false)
                .text("dt (s)"),
        );
        if dt_response.changed() && dt != self.runner.dt() {
            let _ = self.set_dt(dt);
        }
        let mut policy = self.runner.settings().collisions;
        egui::ComboBox::from_label("Collisions")
            .selected_text(format!("{policy:?}"))
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut policy, CollisionPolicy::Displace, "Displace");
                ui.selectable_value(&mut policy, CollisionPolicy::Rollback, "Rollback");
            });
        if policy != self.runner.settings().collisions {
            let mut s = self.model.integrator().clone();
            s.collisions = policy;
            let _ = self.configure(s);
        }
        ui.add(
            egui::Slider::new(&mut self.runner.max_substeps, 1..=2000)
                .logarithmic(true)
                .text("max steps/frame"),
        );
        let stats = self.runner.stats();
        let sys = self.runner.system();
        ui.label(format!(
            "t = {} · {} particles · {} steps/frame · {:.1} ms stepping",
            quantity(sys.time(), "s"),
            sys.len(),
            stats.substeps,
            stats.step_seconds * 1e3
        ));
        if stats.behind {
            ui.label(
                RichText::new("slower than real time (step cap reached)")
                    .color(Color32::from_rgb(190, 120, 0)),
            );
        }
    }

    fn forces_section(&mut self, ui: &mut egui::Ui) {
        let gravity = self.model.gravity();
        let mut g = -gravity.y;
        let mut drag = self.model.drag();
        let a = ui.add(
            egui::Slider::new(&mut g, -20.0..=20.0)
                .update_while_editing(false)
                .text("gravity (m/s²)"),
        );
        let b = ui.add(
            egui::Slider::new(&mut drag, 0.0..=10.0)
                .logarithmic(true)
                .smallest_positive(1e-4)
                .update_while_editing(false)
                .text("drag (N·s/m)"),
        );
        if (a.changed() || b.changed()) && (g != -gravity.y || drag != self.model.drag()) {
            if (a.dragged() && !a.drag_started()) || (b.dragged() && !b.drag_started()) {
                self.history.merge_next();
            }
            let _ = self.set_forces(g, drag);
        }
        let (mut ks, mut kd) = (self.settings.ks, self.settings.kd);
        let c = ui.add(
            egui::Slider::new(&mut ks, 0.0..=1e5)
                .logarithmic(true)
                .smallest_positive(0.1)
                .update_while_editing(false)
                .text("spring ks (N/m)"),
        );
        let d = ui.add(
            egui::Slider::new(&mut kd, 0.0..=100.0)
                .logarithmic(true)
                .smallest_positive(1e-4)
                .update_while_editing(false)
                .text("spring kd (N·s/m)"),
        );
        if (c.changed() || d.changed()) && (ks != self.settings.ks || kd != self.settings.kd) {
            if (c.dragged() && !c.drag_started()) || (d.dragged() && !d.drag_started()) {
                self.history.merge_next();
            }
            let _ = self.set_spring_constants(ks, kd);
        }
    }

    fn tools_section(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            for (k, t) in Tool::ALL.into_iter().enumerate() {
                ui.selectable_value(&mut self.tool, t, format!("{} {}", k + 1, t.label()))
                    .on_hover_text(format!("key {}: {}", k + 1, t.help()));
            }
        });
        ui.label(RichText::new(self.tool.help()).small());
        let s = &mut self.settings;
        ui.add(
            egui::Slider::new(&mut s.mass, 1e-4..=100.0)
                .logarithmic(true)
                .update_while_editing(false)
                .text("new particle mass (kg)"),
        );
        ui.add(
            egui::Slider::new(&mut s.grab_omega, 1.0..=200.0)
                .logarithmic(true)
                .update_while_editing(false)
                .text("grab ω (rad/s)"),
        );
        ui.add(
            egui::Slider::new(&mut s.motor_omega, -20.0..=20.0)
                .update_while_editing(false)
                .text("motor ω (rad/s)"),
        );
        ui.add(
            egui::Slider::new(&mut s.restitution, 0.0..=1.0)
                .update_while_editing(false)
                .text("plane restitution"),
        );
        ui.add(
            egui::Slider::new(&mut s.friction, 0.0..=10.0)
                .update_while_editing(false)
                .text("plane friction k_f"),
        );
        ui.horizontal(|ui| {
            if ui.button("Add floor").clicked() {
                let y = self
                    .runner
                    .system()
                    .positions()
                    .iter()
                    .map(|p| p.y)
                    .fold(f64::INFINITY, f64::min);
                let y = if y.is_finite() { y - 0.2 } else { -1.0 };
                let _ = self.add_plane(crate::sim::Vec3::new(0.0, y, 0.0), crate::sim::Vec3::y());
            }
            let mut is_3d = self.camera.is_orbit();
            if ui.checkbox(&mut is_3d, "3D orbit").changed() {
                self.camera = if is_3d {
                    Camera::orbit(self.camera.focus(), 3.0)
                } else {
                    Camera::default()
                };
                self.fit_pending = true;
            }
            if ui.button("Fit view").on_hover_text("key F").clicked() {
                self.fit_pending = true;
            }
        });
    }

    fn energy_plot(&mut self, ui: &mut egui::Ui) {
        ui.label("Energy (J)");
        let h = self.runner.history();
        // At most ~400 points a line: the plot's cost stays flat however
        // long the history.
        let stride = h.len().div_ceil(400).max(1);
        let series = |f: &dyn Fn(&EnergySample) -> f64| -> PlotPoints<'static> {
            h.iter()
                .step_by(stride)
                .chain(h.back())
                .map(|s| [s.t, f(s)])
                .collect::<Vec<[f64; 2]>>()
                .into()
        };
        let kinetic = series(&|s| s.kinetic);
        let potential = series(&|s| s.potential);
        let total = series(&|s| s.total());
        let [[x0, y0], [x1, y1]] = energy_bounds(h);
        let axis_x = AxisHints::new_x()
            .label_spacing(30.0..=40.0)
            .formatter(|m: GridMark, _: &std::ops::RangeInclusive<f64>| number(m.value, 3));
        let axis_y = AxisHints::new_y()
            .label_spacing(14.0..=20.0)
            .formatter(|m: GridMark, _: &std::ops::RangeInclusive<f64>| number(m.value, 3));
        Plot::new("energy")
            .height(160.0)
            .allow_scroll(false)
            .allow_zoom(false)
            .allow_drag(false)
            .allow_boxed_zoom(false)
            .custom_x_axes(vec![axis_x])
            .custom_y_axes(vec![axis_y])
            .x_grid_spacer(|g| grid_marks(g.bounds))
            .y_grid_spacer(|g| grid_marks(g.bounds))
            .show(ui, |p| {
                p.set_plot_bounds(PlotBounds::from_min_max([x0, y0], [x1, y1]));
                p.line(Line::new("kinetic", kinetic).color(KINETIC));
                p.line(Line::new("potential", potential).color(POTENTIAL));
                p.line(Line::new("total", total).color(TOTAL).width(2.0));
            });
        if let Some(last) = h.back() {
            ui.horizontal_wrapped(|ui| {
                ui.spacing_mut().item_spacing.x = 10.0;
                for (name, value, color) in [
                    ("kinetic", last.kinetic, KINETIC),
                    ("potential", last.potential, POTENTIAL),
                    ("total", last.total(), TOTAL),
                ] {
                    ui.label(RichText::new(format!("— {name} {}", number(value, 4))).color(color));
                }
            });
        }
        let drift = match self.runner.energy_drift() {
            Some(d) => quantity(d, "J"),
            None => "– (not run yet)".into(),
        };
        ui.label(format!("energy drift E − E₀ since Run: {drift}"));
    }

    fn inspector(&mut self, ui: &mut egui::Ui) {
        let sys = self.runner.system();
        let x = sys.positions();
        let max_c = self
            .model
            .springs()
            .filter(|s| s.a < x.len() && s.b < x.len())
            .map(|s| ((x[s.a] - x[s.b]).norm() - s.rest).abs())
            .fold(None, |m: Option<f64>, c| Some(m.map_or(c, |m| m.max(c))));
        ui.label(format!(
            "max |C| over springs (|l| − r): {}",
            max_c.map_or("– (no springs)".into(), |c| quantity(c, "m"))
        ));
        self.strain_legend(ui);
        let shown = self.hovered.or(self.selected);
        let title = if self.hovered.is_some() {
            "Under the cursor"
        } else {
            "Selected"
        };
        match shown {
            Some(Hit::Particle(i)) if i < x.len() => {
                let p = self.model.particles()[i];
                let v = sys.velocities()[i];
                let how = match p.control {
                    super::model::Control::Free => "free".to_string(),
                    super::model::Control::Fixed => "fixed".to_string(),
                    super::model::Control::Circle { radius, .. } => {
                        format!("motor, circle of radius {}", quantity(radius, "m"))
                    }
                };
                ui.label(format!("{title}: particle {i} ({how})"));
                ui.label(format!("mass {}", quantity(p.mass, "kg")));
                ui.label(format!("x ({}) m", vec3(&x[i])));
                ui.label(format!("v ({}) m/s", vec3(&v)));
            }
            Some(Hit::Spring(k)) => {
                if let Some(s) = self.model.springs().nth(k) {
                    let l = (x[s.a] - x[s.b]).norm();
                    let strain = if s.rest > 0.0 {
                        (l - s.rest) / s.rest
                    } else {
                        0.0
                    };
                    ui.label(format!("{title}: spring {k} ({} – {})", s.a, s.b));
                    ui.label(format!(
                        "rest {} · length {} · C {}",
                        quantity(s.rest, "m"),
                        quantity(l, "m"),
                        quantity(l - s.rest, "m")
                    ));
                    ui.label(format!(
                        "strain {} % · ks {} · kd {}",
                        number(100.0 * strain, 3),
                        quantity(s.ks, "N/m"),
                        quantity(s.kd, "N·s/m")
                    ));
                }
            }
            Some(Hit::Plane(k)) => {
                if let Some(p) = self.model.planes().nth(k) {
                    ui.label(format!("{title}: plane {k}, normal ({})", vec3(&p.normal)));
                    ui.label(format!(
                        "restitution {} · friction {}",
                        number(p.restitution, 3),
                        number(p.friction, 3)
                    ));
                }
            }
            _ => {
                ui.label(
                    RichText::new("hover or click a particle or spring to inspect it").small(),
                );
            }
        }
    }

    fn strain_legend(&self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.label(
                RichText::new(format!("strain −{} %", number(100.0 * STRAIN_FULL, 2))).small(),
            );
            let (rect, _) = ui.allocate_exact_size(egui::vec2(90.0, 10.0), Sense::hover());
            let mut mesh = egui::Mesh::default();
            let n = 16;
            for k in 0..=n {
                let f = k as f32 / n as f32;
                let c = super::draw::strain_color(STRAIN_FULL * (2.0 * f as f64 - 1.0));
                let xk = rect.left() + f * rect.width();
                mesh.colored_vertex(egui::pos2(xk, rect.top()), c);
                mesh.colored_vertex(egui::pos2(xk, rect.bottom()), c);
                if k > 0 {
                    let b = 2 * k as u32;
                    mesh.add_triangle(b - 2, b - 1, b);
                    mesh.add_triangle(b - 1, b, b + 1);
                }
            }
            ui.painter().add(egui::Shape::mesh(mesh));
            ui.label(
                RichText::new(format!("+{} % (stretched)", number(100.0 * STRAIN_FULL, 2))).small(),
            );
        });
    }

    fn help_overlay(&mut self, ui: &mut egui::Ui) {
        if !self.show_help {
            return;
        }
        let mut open = true;
        egui::Window::new("Help")
            .open(&mut open)
            .collapsible(false)
            .resizable(false)
            .anchor(egui::Align2::CENTER_CENTER, egui::Vec2::ZERO)
            .show(ui.ctx(), |ui| {
                ui.heading("Tools (left button)");
                egui::Grid::new("help-tools").striped(true).show(ui, |ui| {
                    for (k, t) in Tool::ALL.into_iter().enumerate() {
                        ui.label(format!("{} {}", k + 1, t.label()));
                        ui.label(t.help());
                        ui.end_row();
                    }
                });
                ui.heading("Gestures");
                egui::Grid::new("help-gestures")
                    .striped(true)
                    .show(ui, |ui| {
                        for (g, what) in GESTURES {
                            ui.label(*g);
                            ui.label(*what);
                            ui.end_row();
                        }
                    });
                ui.heading("Keys");
                egui::Grid::new("help-keys").striped(true).show(ui, |ui| {
                    for (k, what) in SHORTCUTS {
                        ui.label(*k);
                        ui.label(*what);
                        ui.end_row();
                    }
                });
            });
        self.show_help &= open;
    }
}

const KINETIC: Color32 = Color32::from_rgb(40, 110, 210);
const POTENTIAL: Color32 = Color32::from_rgb(220, 120, 20);
const TOTAL: Color32 = Color32::from_rgb(30, 30, 30);

fn vec3(v: &crate::sim::Vec3) -> String {
    format!("{}, {}, {}", number(v.x, 4), number(v.y, 4), number(v.z, 4))
}

/// The energy plot's bounds `[[t₀, E_min], [t₁, E_max]]`: the history's
/// time span (at least 1 s, ending at its last sample) and the range of
/// its kinetic, potential and total energy with 10 % of margin above and
/// below (at least 1 mJ tall), so that every sample is inside.
pub fn energy_bounds(h: &VecDeque<EnergySample>) -> [[f64; 2]; 2] {
    let t1 = h.back().map_or(1.0, |s| s.t);
    let t0 = h.front().map_or(0.0, |s| s.t).min(t1 - 1.0);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in h {
        for e in [s.kinetic, s.potential, s.total()] {
            if e.is_finite() {
                lo = lo.min(e);
                hi = hi.max(e);
            }
        }
    }
    // No finite sample: lo = ∞ > hi = −∞.
    if lo > hi {
        (lo, hi) = (0.0, 1.0);
    }
    let span = (hi - lo).max(1e-3);
    [[t0, lo - 0.1 * span], [t1, hi + 0.1 * span]]
}

/// Tick values for the axis range `lo..hi`: multiples of a step of 1, 2
/// or 5 × 10ᵏ chosen so that there are 3 to 6 inside the range.
pub fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return Vec::new();
    }
    let raw = span / 4.0;
    let base = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * base)
        .find(|&s| span / s <= 6.0)
        .unwrap_or(10.0 * base);
    let mut k = (lo / step).ceil();
    let mut out = Vec::new();
    while k * step <= hi && out.len() < 12 {
        // Snap to the step so that labels carry no float noise.
        out.push((k * step / step).round() * step);
        k += 1.0;
    }
    out
}

fn grid_marks(bounds: (f64, f64)) -> Vec<GridMark> {
    let t = ticks(bounds.0, bounds.1);
    let step = if t.len() > 1 {
        t[1] - t[0]
    } else {
        bounds.1 - bounds.0
    };
    t.into_iter()
        .map(|value| GridMark {
            value,
            step_size: step,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every range gets 3 to 6 ticks, all inside it, evenly spaced.
    #[test]
    fn ticks_are_few_and_inside() {
        for (lo, hi) in [
            (0.0, 1.0),
            (-3.2, 17.9),
            (0.0, 0.0013),
            (1e5, 1.00002e5),
            (-1e9, 3e9),
            (13.9, 14.0),
        ] {
            let t = ticks(lo, hi);
            assert!((3..=6).contains(&t.len()), "{lo}..{hi}: {t:?}");
            assert!(
                t.iter()
                    .all(|&v| v >= lo - 1e-12 * hi.abs() && v <= hi + 1e-12 * hi.abs()),
                "{t:?}"
            );
            let d = t[1] - t[0];
            assert!(
                t.windows(2).all(|w| ((w[1] - w[0]) - d).abs() < 1e-9 * d),
                "{t:?}"
            );
        }
    }

    /// The bounds hold every sample with room above the highest.
    #[test]
    fn energy_bounds_hold_every_sample() {
        let h: VecDeque<EnergySample> = (0..100)
            .map(|k| EnergySample {
                t: k as f64 * 0.01,
                kinetic: if k == 50 { 1e4 } else { 1.0 },
                potential: -2.0,
            })
            .collect();
        let [[t0, lo], [t1, hi]] = energy_bounds(&h);
        assert!(t0 <= 0.0 && t1 >= 0.99);
        for s in &h {
            for e in [s.kinetic, s.potential, s.total()] {
                assert!(e > lo && e < hi, "{e} outside {lo}..{hi}");
            }
        }
        assert!(
            hi >= 1e4 + 0.05 * (1e4 + 2.0),
            "a margin above the spike: {hi}"
        );
    }
}
