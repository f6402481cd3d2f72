//! The desktop window: a thin eframe (glow backend) wrapper around
//! [`ViewerApp::ui`]. Nothing here but opening the window and forwarding
//! frames, so the tests of `ViewerApp` cover what the window does.
//!
//! eframe repaints only on input unless the app asks for more;
//! [`ViewerApp::ui`] asks only while the simulation runs or a gesture is
//! in progress, so an idle viewer costs no CPU (under software rendering a
//! constant repaint would take most of both cores).

use super::app::ViewerApp;
use super::error::ViewerError;
use std::path::PathBuf;

struct Window {
    app: ViewerApp,
    timing: Option<Timing>,
}

/// Frame-time statistics printed once a second to stderr when the
/// environment variable `PHASESPACE_VIEWER_FPS` is set (how the README's
/// frame time of cloth-32 was measured).
struct Timing {
    last: std::time::Instant,
    since: std::time::Instant,
    frames: Vec<f64>,
    ui: Vec<f64>,
    stepping: Vec<f64>,
}

impl Timing {
    fn frame(&mut self, ui_seconds: f64, stepping: f64) {
        let now = std::time::Instant::now();
        self.frames.push((now - self.last).as_secs_f64());
        self.ui.push(ui_seconds);
        self.stepping.push(stepping);
        self.last = now;
        if (now - self.since).as_secs_f64() >= 1.0 {
            let median = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v[v.len() / 2] * 1e3
            };
            let n = self.frames.len();
            eprintln!(
                "viewer: {n} frames/s, frame {:.2} ms (median), ui+sim {:.2} ms, stepping {:.2} ms",
                median(&mut self.frames),
                median(&mut self.ui),
                median(&mut self.stepping)
            );
            self.frames.clear();
            self.ui.clear();
            self.stepping.clear();
            self.since = now;
        }
    }
}

impl eframe::App for Window {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let start = std::time::Instant::now();
        self.app.ui(ui);
        if let Some(t) = &mut self.timing {
            if self.app.wants_repaint() {
                let stepping = self.app.runner.stats().step_seconds;
                t.frame(start.elapsed().as_secs_f64(), stepping);
            }
        }
    }
}

/// Open the viewer window on the scene file `scene` (an empty scene when
/// `None`) and run until it is closed.
pub fn run_window(scene: Option<PathBuf>) -> Result<(), ViewerError> {
    let app = match scene {
        Some(path) => ViewerApp::open(path)?,
        None => ViewerApp::empty(),
    };
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("phasespace viewer")
            .with_inner_size([1200.0, 800.0]),
        renderer: eframe::Renderer::Glow,
        ..Default::default()
    };
    eframe::run_native(
        "phasespace viewer",
        options,
        Box::new(|_cc| {
            let timing = std::env::var_os("PHASESPACE_VIEWER_FPS").map(|_| {
                let now = std::time::Instant::now();
                Timing {
                    last: now,
                    since: now,
                    frames: Vec::new(),
                    ui: Vec::new(),
                    stepping: Vec::new(),
                }
            });
            Ok(Box::new(Window { app, timing }))
        }),
    )
    .map_err(|e| ViewerError::Window {
        message: e.to_string(),
    })
}
