//! The desktop window: a thin eframe (glow backend) wrapper around
//! [`ViewerApp::ui`]. Nothing here but opening the window and forwarding
//! frames, so the tests of `ViewerApp` cover what the window does.
//!
//! eframe repaints only on input unless the app asks for more;
//! [`ViewerApp::ui`] asks only while the simulation runs or a gesture is
//! in progress, so an idle viewer costs no CPU (under software rendering a
//! constant repaint would take most of both cores).
//!
//! The frame-time measurement ([`super::timing`], environment variables
//! `PHASESPACE_VIEWER_BENCH`, `PHASESPACE_VIEWER_FPS`,
//! `PHASESPACE_VIEWER_SPLIT`) wraps `ui` here, outside the tested app code.

use super::app::ViewerApp;
use super::error::ViewerError;
use super::timing::FrameTiming;
use std::path::PathBuf;

struct Window {
    app: ViewerApp,
    timing: Option<FrameTiming>,
}

impl eframe::App for Window {
    fn clear_color(&self, _visuals: &egui::Visuals) -> [f32; 4] {
        super::draw::BACKGROUND.to_normalized_gamma_f32()
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let Some(t) = &mut self.timing else {
            app_ui(&mut self.app, ui);
            return;
        };
        if t.autostart() {
            self.app.runner.run();
        }
        let start = t.begin(ui.ctx(), frame.info().cpu_usage);
        app_ui(&mut self.app, ui);
        let steps = self.app.runner.stats().step_seconds;
        t.end(ui.ctx(), start, steps, self.app.runner.running);
    }
}

/// The app's frame, with the control panel's background put below the
/// panel (a placeholder first in the paint order, set once the panel knows
/// its rectangle) as a scissored clear.
fn app_ui(app: &mut ViewerApp, ui: &mut egui::Ui) {
    let below = ui.painter().add(egui::Shape::Noop);
    app.ui(ui);
    if let (true, Some(rect)) = (app.host_fills_panel, app.panel_rect) {
        let fill = ui.visuals().panel_fill;
        ui.painter()
            .with_clip_rect(rect)
            .set(below, super::gl_flat::clear_shape(rect, fill));
    }
}

/// Open the viewer window on the scene file `scene` (an empty scene when
/// `None`) and run until it is closed.
pub fn run_window(scene: Option<PathBuf>) -> Result<(), ViewerError> {
    let mut app = match scene {
        // A file that does not exist yet: a new scene, saved there.
        Some(path) if !path.exists() => {
            let mut app = ViewerApp::empty();
            app.path = path.display().to_string();
            app.status = Some(format!("new scene: Ctrl+S saves it to {}", path.display()));
            app
        }
        Some(path) => ViewerApp::open(path)?,
        None => ViewerApp::empty(),
    };
    app.host_clears_background = true;
    // PHASESPACE_VIEWER_PANEL_FILL=egui: egui's own fill of the control
    // panel instead of the clear (to compare).
    app.host_fills_panel =
        std::env::var_os("PHASESPACE_VIEWER_PANEL_FILL").is_none_or(|v| v != "egui");
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("phasespace viewer")
            .with_inner_size([1200.0, 800.0]),
        renderer: eframe::Renderer::Glow,
        // egui's dithering adds a noise function to every fragment: under
        // software rendering ~15 % of the rasterisation of cloth-32, for
        // no visible difference in a scene of flat colours.
        dithering: false,
        // Off by default (eframe's default too); PHASESPACE_VIEWER_MSAA=N
        // asks for N samples, to measure what multisampling costs.
        multisampling: std::env::var("PHASESPACE_VIEWER_MSAA")
            .ok()
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or(0),
        // PHASESPACE_VIEWER_VSYNC=0 swaps without waiting for the display
        // (to measure the frame time without a cap).
        glow_options: eframe::egui_glow::GlowConfiguration {
            vsync: std::env::var_os("PHASESPACE_VIEWER_VSYNC").is_none_or(|v| v != "0"),
            ..Default::default()
        },
        ..Default::default()
    };
    eframe::run_native(
        "phasespace viewer",
        options,
        Box::new(move |cc| {
            // The GL lines of large scenes (`PHASESPACE_VIEWER_EGUI_ONLY=1`
            // draws them through egui instead, to compare).
            let egui_only =
                std::env::var_os("PHASESPACE_VIEWER_EGUI_ONLY").is_some_and(|v| v != "0");
            if let (Some(gl), false) = (&cc.gl, egui_only) {
                match super::gl_flat::flat_painter(gl) {
                    Ok(p) => app.set_flat_painter(Some(p)),
                    Err(e) => eprintln!("viewer: GL lines unavailable ({e}), drawing with egui"),
                }
            }
            // egui's anti-aliasing feather (a thin extra strip of
            // triangles along every shape edge) costs ~20 % of cloth-32's
            // CPU per frame under llvmpipe (main 11.3 vs 9.6 ms, llvmpipe
            // 16.9 vs 13.8 ms, medians of 7 runs at load 6-9), but without
            // it egui's thin lines (the energy plot's) break up into dots
            // at every sharp turn: it stays on; PHASESPACE_VIEWER_FEATHER=0
            // turns it off on a slow machine.
            if std::env::var_os("PHASESPACE_VIEWER_FEATHER").is_some_and(|v| v == "0") {
                cc.egui_ctx
                    .tessellation_options_mut(|o| o.feathering = false);
            }
            let timing = FrameTiming::from_env();
            Ok(Box::new(Window { app, timing }))
        }),
    )
    .map_err(|e| ViewerError::Window {
        message: e.to_string(),
    })
}
