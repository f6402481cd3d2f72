//! Frame-time measurement of the real window (how the README's frame time
//! is measured; never used by the tests, which have no window).
//!
//! Set in the environment of `phasespace view`:
//!
//! * `PHASESPACE_VIEWER_BENCH=N`: start the simulation, let 30 frames
//!   settle, measure `N` frames at continuous repaint, print the summary to
//!   stderr and close the window.
//! * `PHASESPACE_VIEWER_FPS=1`: print a summary once a second while the
//!   simulation runs (the window stays open).
//! * `PHASESPACE_VIEWER_SPLIT=1` (with either): also split the GPU side of
//!   the frame by `glFinish` fences (see below). The fences serialise the
//!   renderer with the CPU, so the frame with them can be a little slower
//!   than without; run once with and once without.
//!
//! One frame of eframe's glow backend is: winit input → `App::ui` (ours:
//! the UI and the simulation steps) → tessellation of the shapes into
//! meshes → the GL draw calls → `swap_buffers` → the next frame. With
//! Mesa's llvmpipe the draw calls only record work; the rasterisation runs
//! when the frame is flushed (at the swap, or at a `glFinish`). The split
//! mode puts a paint callback at the bottom of the frame (first primitive
//! drawn: `glFinish`, then a time stamp) and one at the top (last
//! primitive: `glFinish`, time stamp), so that per frame:
//!
//! * `ui` = our `App::ui` (of which `steps` is the simulation);
//! * `tess` = end of `ui` → first callback: tessellation, texture upload,
//!   the framebuffer clear (rasterised by the first fence);
//! * `raster` = first → last callback: drawing and rasterising egui's
//!   meshes;
//! * `present` = last callback → start of the next `ui`: `swap_buffers`
//!   (llvmpipe copies the frame to the X server), event handling;
//! * `frame` = start of one `ui` to the next (wall clock, repaint
//!   continuous while the simulation runs).
//!
//! `PHASESPACE_VIEWER_MSAA=N` (window option, any mode) asks for N-sample
//! multisampling, off by default; `PHASESPACE_VIEWER_VSYNC=0` swaps without
//! waiting for vertical sync; `PHASESPACE_VIEWER_FEATHER=0` turns egui's
//! anti-aliasing feather off (on by default);
//! `PHASESPACE_VIEWER_EGUI_ONLY=1` draws
//! large scenes and the grid through egui meshes instead of the GL lines;
//! `PHASESPACE_VIEWER_PANEL_FILL=egui` fills the control panel with egui's
//! rectangle instead of a scissored clear.
//!
//! `cpu` is eframe's own `frame.info().cpu_usage` (ui + tessellation + GL
//! calls, without the swap) of the previous frame.

use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Time stamps written by the paint callbacks (the painter runs them on
/// the UI thread after `ui` returns, within the same frame).
#[derive(Default, Clone, Copy)]
struct Fences {
    first: Option<Instant>,
    last: Option<Instant>,
}

/// CPU time (s) of this process's threads by name (`/proc/self/task`;
/// Linux only, empty elsewhere): the main thread runs the UI, the
/// simulation and eframe; llvmpipe's rasteriser threads are `llvmpipe-N`.
fn thread_cpu_seconds() -> Vec<(String, f64)> {
    // The clock tick of /proc is USER_HZ, 100 on every Linux platform.
    const TICK: f64 = 0.01;
    let mut out: Vec<(String, f64)> = Vec::new();
    let main = std::process::id().to_string();
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return out;
    };
    for task in tasks.flatten() {
        let Ok(stat) = std::fs::read_to_string(task.path().join("stat")) else {
            continue;
        };
        // pid (comm) state … utime stime: fields 14 and 15, counted after
        // the closing parenthesis of comm (which may contain spaces).
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let name = stat[open + 1..close].to_string();
        let fields: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        let ticks = |k: usize| fields.get(k).and_then(|f| f.parse::<f64>().ok());
        if let (Some(u), Some(s)) = (ticks(11), ticks(12)) {
            let name = if name.starts_with("llvmpipe") {
                "llvmpipe".to_string()
            } else if task.file_name().to_str() == Some(main.as_str()) {
                "main".to_string()
            } else {
                "other".to_string()
            };
            match out.iter_mut().find(|(n, _)| *n == name) {
                Some((_, t)) => *t += (u + s) * TICK,
                None => out.push((name, (u + s) * TICK)),
            }
        }
    }
    out
}

/// One measured frame (seconds).
#[derive(Clone, Copy, Default)]
struct Sample {
    frame: f64,
    ui: f64,
    steps: f64,
    cpu: f64,
    tess: f64,
    raster: f64,
    present: f64,
}

/// The frame of the previous `ui` call, completed at the next one.
struct Pending {
    ui_start: Instant,
    ui_end: Instant,
    ui: f64,
    steps: f64,
    counted: bool,
}

/// How the measurement reports.
enum Mode {
    /// Measure `n` frames after `warmup`, print, close the window.
    Bench { warmup: usize, n: usize },
    /// Print once a second, forever.
    Live { since: Instant },
}

/// The frame timer of the window (see the module documentation).
pub(crate) struct FrameTiming {
    mode: Mode,
    split: bool,
    fences: Arc<Mutex<Fences>>,
    pending: Option<Pending>,
    samples: Vec<Sample>,
    renderer: Arc<Mutex<Option<String>>>,
    started: bool,
    running_frames: usize,
    /// Thread CPU times at the first measured frame.
    cpu_at_start: Option<Vec<(String, f64)>>,
}

impl FrameTiming {
    /// The timer the environment asks for, if any.
    pub(crate) fn from_env() -> Option<Self> {
        let split = std::env::var_os("PHASESPACE_VIEWER_SPLIT").is_some_and(|v| v != "0");
        let mode = if let Some(n) = std::env::var("PHASESPACE_VIEWER_BENCH")
            .ok()
            .and_then(|v| v.trim().parse::<usize>().ok())
        {
            Mode::Bench {
                warmup: 30,
                n: n.max(1),
            }
        } else if std::env::var_os("PHASESPACE_VIEWER_FPS").is_some() {
            Mode::Live {
                since: Instant::now(),
            }
        } else {
            return None;
        };
        Some(Self {
            mode,
            split,
            fences: Arc::default(),
            pending: None,
            samples: Vec::new(),
            renderer: Arc::default(),
            started: false,
            running_frames: 0,
            cpu_at_start: None,
        })
    }

    /// Whether the timer starts the simulation itself (bench mode).
    pub(crate) fn autostart(&mut self) -> bool {
        let first = !self.started;
        self.started = true;
        first && matches!(self.mode, Mode::Bench { .. })
    }

    /// Call at the start of `ui`: completes the previous frame's sample
    /// and places this frame's bottom fence.
    pub(crate) fn begin(&mut self, ctx: &egui::Context, cpu_usage: Option<f32>) -> Instant {
        let now = Instant::now();
        if let Some(p) = self.pending.take() {
            let fences = std::mem::take(&mut *self.fences.lock().expect("fence lock"));
            let secs = |a: Instant, b: Instant| b.saturating_duration_since(a).as_secs_f64();
            let mut s = Sample {
                frame: secs(p.ui_start, now),
                ui: p.ui,
                steps: p.steps,
                cpu: cpu_usage.map_or(f64::NAN, f64::from),
                tess: f64::NAN,
                raster: f64::NAN,
                present: f64::NAN,
            };
            if let (Some(a), Some(b)) = (fences.first, fences.last) {
                s.tess = secs(p.ui_end, a);
                s.raster = secs(a, b);
                s.present = secs(b, now);
            }
            if p.counted {
                // The CPU times count from the end of the first measured
                // frame, the frames from the second.
                if self.cpu_at_start.is_none() {
                    self.cpu_at_start = Some(thread_cpu_seconds());
                } else {
                    self.samples.push(s);
                }
            }
        }
        if self.split {
            self.fence(ctx, egui::LayerId::background(), true);
        }
        now
    }

    /// Call at the end of `ui` (`running`: the simulation ran this frame,
    /// the only frames measured): places the top fence, reports.
    pub(crate) fn end(&mut self, ctx: &egui::Context, start: Instant, steps: f64, running: bool) {
        let ui_end = Instant::now();
        if self.split {
            self.fence(ctx, egui::LayerId::debug(), false);
        }
        if running {
            self.running_frames += 1;
        }
        let counted = running
            && match self.mode {
                Mode::Bench { warmup, .. } => self.running_frames > warmup,
                Mode::Live { .. } => true,
            };
        self.pending = Some(Pending {
            ui_start: start,
            ui_end,
            ui: (ui_end - start).as_secs_f64(),
            steps,
            counted,
        });
        self.report(ctx);
        if running {
            ctx.request_repaint();
        }
    }

    fn fence(&self, ctx: &egui::Context, layer: egui::LayerId, first: bool) {
        let fences = Arc::clone(&self.fences);
        let renderer = Arc::clone(&self.renderer);
        let callback = eframe::egui_glow::CallbackFn::new(move |_info, painter| {
            use eframe::glow::HasContext as _;
            let gl = painter.gl();
            // SAFETY: plain GL queries on the painter's current context.
            unsafe {
                gl.finish();
                if first {
                    let mut r = renderer.lock().expect("renderer lock");
                    if r.is_none() {
                        *r = Some(gl.get_parameter_string(eframe::glow::RENDERER));
                    }
                }
            }
            let now = Instant::now();
            let mut f = fences.lock().expect("fence lock");
            if first {
                f.first = Some(now);
            } else {
                f.last = Some(now);
            }
        });
        let rect = ctx.content_rect();
        ctx.layer_painter(layer).add(egui::PaintCallback {
            rect,
            callback: Arc::new(callback),
        });
    }

    fn report(&mut self, ctx: &egui::Context) {
        match &mut self.mode {
            Mode::Bench { n, .. } => {
                if self.samples.len() >= *n {
                    eprintln!("{}", self.summary(ctx));
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                    self.samples.clear();
                }
            }
            Mode::Live { since } => {
                if since.elapsed().as_secs_f64() >= 1.0 && !self.samples.is_empty() {
                    *since = Instant::now();
                    eprintln!("{}", self.summary(ctx));
                    self.samples.clear();
                    self.cpu_at_start = Some(thread_cpu_seconds());
                }
            }
        }
    }

    fn summary(&self, ctx: &egui::Context) -> String {
        let column = |f: fn(&Sample) -> f64| -> Vec<f64> {
            let mut v: Vec<f64> = self
                .samples
                .iter()
                .map(f)
                .filter(|x| x.is_finite())
                .collect();
            v.sort_by(f64::total_cmp);
            v
        };
        let median = |v: &[f64]| {
            if v.is_empty() {
                f64::NAN
            } else {
                v[v.len() / 2] * 1e3
            }
        };
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64 * 1e3;
        let frames = column(|s| s.frame);
        let mut out = format!(
            "viewer timing: {} frames, frame median {:.2} ms (mean {:.2}, p10 {:.2}, p90 {:.2}) = {:.1} frames/s",
            frames.len(),
            median(&frames),
            mean(&frames),
            frames[frames.len() / 10] * 1e3,
            frames[frames.len() * 9 / 10] * 1e3,
            1e3 / median(&frames),
        );
        type Part = (&'static str, fn(&Sample) -> f64);
        let parts: [Part; 6] = [
            ("ui", |s| s.ui),
            ("steps", |s| s.steps),
            ("cpu", |s| s.cpu),
            ("tess", |s| s.tess),
            ("raster", |s| s.raster),
            ("present", |s| s.present),
        ];
        for (name, f) in parts {
            let v = column(f);
            if !v.is_empty() {
                out += &format!("; {name} {:.2}", median(&v));
            }
        }
        if let Some(start) = &self.cpu_at_start {
            let frames = self.samples.len() as f64;
            out += " (medians, ms); CPU per frame";
            for (name, t) in thread_cpu_seconds() {
                let t0 = start
                    .iter()
                    .find(|(n, _)| *n == name)
                    .map_or(0.0, |(_, t)| *t);
                out += &format!(" {name} {:.1}", (t - t0) / frames * 1e3);
            }
            out += " ms";
        }
        let size = ctx.content_rect().size() * ctx.pixels_per_point();
        out += &format!("; {}x{} px", size.x, size.y);
        if let Some(r) = &*self.renderer.lock().expect("renderer lock") {
            out += &format!("; {r}");
        }
        if let Ok(load) = std::fs::read_to_string("/proc/loadavg") {
            let load: Vec<&str> = load.split_whitespace().take(3).collect();
            out += &format!("; load {}", load.join(" "));
        }
        out
    }
}
