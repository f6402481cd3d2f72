//! One frame of the viewer: the control panel (file, simulation, forces,
//! tools, energy plot), the scene view and the keyboard shortcuts.
//!
//! Shortcuts (when no text field has focus): Space run/pause, `.` single
//! step, R reset, Ctrl+Z undo, Ctrl+Shift+Z or Ctrl+Y redo, Ctrl+S save,
//! F fit view, 1–6 choose a tool.

use super::app::ViewerApp;
use super::camera::Camera;
use super::tools::Tool;
use crate::integrate::NAMES;
use crate::scene::CollisionPolicy;
use egui::{Color32, Key, RichText, Sense};
use egui_plot::{Legend, Line, Plot, PlotPoints};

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
        let frame = ui.input(|i| i.stable_dt) as f64;
        self.runner.advance(frame);
        if self.wants_repaint() {
            ui.ctx().request_repaint();
        }
    }

    fn shortcuts(&mut self, ui: &mut egui::Ui) {
        if ui.ctx().memory(|m| m.focused().is_some()) {
            return;
        }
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
                Key::S if m.command => {
                    let _ = self.save();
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
            let points: Vec<_> = self.runner.system().positions().to_vec();
            self.camera.fit(rect, points.into_iter());
            self.fit_pending = false;
        }
        self.handle_pointer(ui, rect, &response);
        let painter = ui.painter_at(rect);
        self.paint(&painter, rect);
        painter.text(
            rect.left_top() + egui::vec2(8.0, 6.0),
            egui::Align2::LEFT_TOP,
            format!("{} — {}", self.tool.label(), self.tool.help()),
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
        self.energy_plot(ui);
    }

    fn file_section(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let label = ui.label("Scene file");
            ui.add(egui::TextEdit::singleline(&mut self.path).desired_width(150.0))
                .labelled_by(label.id);
        });
        ui.horizontal(|ui| {
            if ui.button("Load").clicked() {
                let _ = self.load();
            }
            if ui.button("Save").clicked() {
                let _ = self.save();
            }
            if ui.button("New").clicked() {
                let _ = self.replace(super::model::Model::new());
            }
            if ui.button("Cloth 32").clicked() {
                if let Ok(m) = super::model::Model::cloth(32) {
                    let _ = self.replace(m);
                }
            }
        });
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
            ui.label(RichText::new(s).color(Color32::from_rgb(40, 90, 160)));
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
            ui.label("The last finite state is kept: lower dt, raise damping, or Reset.");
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
            "t = {:.3} s · {} particles · {} steps/frame · {:.1} ms stepping",
            sys.time(),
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
        let a = ui.add(egui::Slider::new(&mut g, -20.0..=20.0).text("gravity (m/s²)"));
        let b = ui.add(
            egui::Slider::new(&mut drag, 0.0..=10.0)
                .logarithmic(true)
                .smallest_positive(1e-4)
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
                .text("spring ks (N/m)"),
        );
        let d = ui.add(
            egui::Slider::new(&mut kd, 0.0..=100.0)
                .logarithmic(true)
                .smallest_positive(1e-4)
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
            for t in Tool::ALL {
                ui.selectable_value(&mut self.tool, t, t.label());
            }
        });
        ui.label(RichText::new(self.tool.help()).small());
        let s = &mut self.settings;
        ui.add(
            egui::Slider::new(&mut s.mass, 1e-4..=100.0)
                .logarithmic(true)
                .text("new particle mass (kg)"),
        );
        ui.add(
            egui::Slider::new(&mut s.grab_omega, 1.0..=200.0)
                .logarithmic(true)
                .text("grab ω (rad/s)"),
        );
        ui.add(egui::Slider::new(&mut s.motor_omega, -20.0..=20.0).text("motor ω (rad/s)"));
        ui.add(egui::Slider::new(&mut s.restitution, 0.0..=1.0).text("plane restitution"));
        ui.add(egui::Slider::new(&mut s.friction, 0.0..=10.0).text("plane friction k_f"));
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
            if ui.button("Fit view").clicked() {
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
        let series = |f: &dyn Fn(&super::runner::EnergySample) -> f64| -> PlotPoints<'static> {
            h.iter()
                .step_by(stride)
                .map(|s| [s.t, f(s)])
                .collect::<Vec<[f64; 2]>>()
                .into()
        };
        let kinetic = series(&|s| s.kinetic);
        let potential = series(&|s| s.potential);
        let total = series(&|s| s.total());
        Plot::new("energy")
            .height(180.0)
            .legend(Legend::default())
            .allow_scroll(false)
            .show(ui, |p| {
                p.line(Line::new("kinetic", kinetic));
                p.line(Line::new("potential", potential));
                p.line(Line::new("total", total).width(2.0));
            });
    }
}
