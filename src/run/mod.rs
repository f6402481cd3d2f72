//! Headless runs of a scene: `phasespace run`.
//!
//! A run builds the scene's system and [`Stepper`], takes
//! `N = round(duration / dt)` steps of `dt` (adaptive methods take their own
//! internal steps inside each), records a sample of the state and energy
//! every `sample_every` steps (default `max(1, N / 400)`) and at the end,
//! optionally writes [`Checkpoint`]s, and writes its outputs ([`output`]).
//!
//! # Refused up front
//!
//! `dt` and the duration finite and `> 0`, `dt ≤ duration` (a run takes
//! whole steps and would otherwise end past its duration), and
//! `N ≤ 10⁹` ([`MAX_STEPS`]; the message gives `N`); `sample_every` and
//! `checkpoint_every` `≥ 1`; `rtol`, `atol` only for an adaptive method.
//!
//! # Streaming
//!
//! Samples are written as they are produced ([`record`]):
//! `trajectory.csv` and `energy.csv` grow row by row, and only what the
//! pictures need stays in memory — at most [`PLOT_POINTS`] energies for
//! `energy.svg` and at most 120 frames of positions for the GIF, fewer for
//! big scenes (≤ [`FRAME_POSITIONS`] positions in all) — so memory is
//! `O(particles)`, not `O(particles × samples)`.
//!
//! # A run that stops
//!
//! A step the runtime refuses (a blow-up: a state that turned non-finite,
//! a singular force) leaves the last finite state in the system. The run
//! then stops there: the result carries [`Stopped`] (step, time, error),
//! the sample of that state is recorded, and a checkpoint of it is
//! written; the command writes every output and exits non-zero.
//!
//! Energy drift is `E(t) − E(0)` with `E = T + V_g + V_e` ([`Energy`]);
//! it is an error measure only for conservative scenes (drag, damping and
//! collisions remove energy physically). A non-finite energy is never
//! folded into the drift: [`Drift::not_finite_at`] gives the first time it
//! was not finite.

pub mod atomic;
pub mod checkpoint;
pub mod output;
pub mod record;

pub use checkpoint::{Checkpoint, Exact};
pub use record::{Drift, EnergySample, Frame, FRAME_POSITIONS, PLOT_POINTS};

use crate::scene::constraints::Registry;
use crate::scene::{self, Scene, SceneError};
use crate::stepper::Stepper;
use phasespace_sim::integrate::Integrator;
use phasespace_sim::{Energy, ParticleSystem, SimError};
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Most steps a run may take.
pub const MAX_STEPS: u64 = 1_000_000_000;

/// What to change in the scene's settings, and where outputs go.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Integrator name, instead of the scene's.
    pub integrator: Option<String>,
    /// Step (s), instead of the scene's.
    pub dt: Option<f64>,
    /// Duration (s), instead of the scene's.
    pub duration: Option<f64>,
    /// Relative tolerance of an adaptive method, instead of the scene's.
    pub rtol: Option<f64>,
    /// Absolute tolerance of an adaptive method, instead of the scene's.
    pub atol: Option<f64>,
    /// Write a checkpoint every this many steps (into the output folder).
    pub checkpoint_every: Option<u64>,
    /// Record a sample every this many steps (default `max(1, N / 400)`).
    pub sample_every: Option<u64>,
    /// Where checkpoints and streamed files go.
    pub out: PathBuf,
    /// Stream `trajectory.csv` and `energy.csv` into [`out`](Self::out)
    /// (and a checkpoint of the last finite state if the run stops).
    pub write_csv: bool,
    /// Show a progress bar (only on a terminal and outside CI).
    pub progress: bool,
    /// Stop after this many steps in total (for tests of interruption).
    pub stop_after: Option<u64>,
}

/// Why a run failed.
#[derive(Debug)]
pub enum RunError {
    /// The scene (or a command-line override) is invalid.
    Scene(SceneError),
    /// A command-line value is invalid.
    Option(String),
    /// The state of a checkpoint could not be restored.
    Step {
        /// The step of the checkpoint.
        step: u64,
        /// The runtime's error.
        error: SimError,
    },
    /// A file could not be written or read.
    Io(String),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Scene(e) => write!(f, "{e}"),
            RunError::Option(e) => write!(f, "{e}"),
            RunError::Step { step, error } => write!(f, "step {step}: {error}"),
            RunError::Io(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<SceneError> for RunError {
    fn from(e: SceneError) -> Self {
        RunError::Scene(e)
    }
}

/// Where and why a run stopped before its last step.
#[derive(Clone, Debug)]
pub struct Stopped {
    /// The step the runtime refused (steps before it were taken).
    pub step: u64,
    /// The clock of the last finite state (s).
    pub time: f64,
    /// The runtime's error.
    pub error: SimError,
    /// The checkpoint of the last finite state, if one was written.
    pub checkpoint: Option<PathBuf>,
}

/// A finished (or stopped) run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// The scene as run (overrides applied).
    pub scene: Scene,
    /// Steps taken in total (including those before a resume).
    pub steps: u64,
    /// Steps of the whole run.
    pub total_steps: u64,
    /// Step at which this process started (0, or the checkpoint's).
    pub first_step: u64,
    /// Final clock (s).
    pub time: f64,
    /// Force evaluations in total (a resumed run counts what the
    /// uninterrupted run would).
    pub evaluations: u64,
    /// Wall time of the step loop in total (s).
    pub wall_seconds: f64,
    /// Energy at `t = 0` (J).
    pub initial_energy: f64,
    /// Energy at the last sample (J).
    pub final_energy: Energy,
    /// Drift of the total energy over every sample.
    pub drift: Drift,
    /// Steps between samples.
    pub sample_every: u64,
    /// Samples recorded by this process.
    pub samples: u64,
    /// Energies for the plot (at most [`PLOT_POINTS`], evenly spaced).
    pub energy: Vec<EnergySample>,
    /// Positions for the animation (evenly spaced samples, the last one included).
    pub frames: Vec<Frame>,
    /// The final phase-space state.
    pub state: Vec<f64>,
    /// Which passes the scene runs (see [`passes`]).
    pub passes: Vec<(String, String)>,
    /// Checkpoints written.
    pub checkpoints: Vec<PathBuf>,
    /// Files streamed into the output folder (`trajectory.csv`, `energy.csv`).
    pub streamed: Vec<PathBuf>,
    /// Controlled particles (drawn differently).
    pub controlled: Vec<bool>,
    /// Set when the run stopped before its last step.
    pub stopped: Option<Stopped>,
}

impl RunResult {
    /// `max |E(t) − E(0)|` over the samples with a finite energy (J).
    pub fn max_drift(&self) -> f64 {
        self.drift.max_abs
    }

    /// `E(end) − E(0)` (J); not finite when either energy is not.
    pub fn final_drift(&self) -> f64 {
        self.final_energy.total() - self.initial_energy
    }
}

/// The passes the system of `scene` runs with a stepper, for summaries and
/// reports: `(pass, what runs)`.
pub fn passes(scene: &Scene, sys: &ParticleSystem, stepper: &Stepper) -> Vec<(String, String)> {
    let groups = sys
        .forces()
        .summary()
        .iter()
        .map(|(k, n)| format!("{k} ×{n}"))
        .collect::<Vec<_>>()
        .join(", ");
    let planes = sys.planes().len();
    vec![
        (
            "force groups".into(),
            if groups.is_empty() {
                "none".into()
            } else {
                groups
            },
        ),
        (
            "collisions".into(),
            if stepper.collides() {
                format!("on ({planes} plane{})", if planes == 1 { "" } else { "s" })
            } else {
                "off (no planes)".into()
            },
        ),
        ("spatial grid".into(), {
            let grids = crate::scene::pair::grids(scene);
            match grids.len() {
                0 => "off (no pair interactions)".into(),
                1 => format!("on (1 grid: {})", grids[0]),
                g => format!("on ({g} grids: {})", grids.join("; ")),
            }
        }),
        (
            "second derivatives".into(),
            // The implicit methods assemble the force Jacobians every step.
            if matches!(stepper.name(), "backward-euler" | "implicit-midpoint") {
                format!("on ({} assembles ∂f/∂x, ∂f/∂v)", stepper.name())
            } else {
                format!("off ({} is explicit)", stepper.name())
            },
        ),
        ("controllers".into(), format!("{}", sys.controls().count())),
    ]
}

fn positive(flag: &str, v: f64, what: &str) -> Result<f64, RunError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(RunError::Option(format!(
            "{flag} {v}: expected a positive, finite {what}"
        )))
    }
}

/// Apply the command line's overrides to a scene and check them.
pub fn apply_overrides(mut scene: Scene, opts: &RunOptions) -> Result<Scene, RunError> {
    if let Some(name) = &opts.integrator {
        if crate::integrator_names().all(|n| n != name) {
            return Err(RunError::Option(format!(
                "--integrator {name}: unknown integrator (expected one of {})",
                crate::integrator_names().collect::<Vec<_>>().join(", ")
            )));
        }
        scene.integrator.name = name.clone();
    }
    if let Some(dt) = opts.dt {
        scene.integrator.dt = positive("--dt", dt, "step (s)")?;
    }
    if let Some(d) = opts.duration {
        scene.duration = positive("--duration", d, "time (s)")?;
    }
    let adaptive = matches!(scene.integrator.name.as_str(), "dopri5" | "dop853");
    for (flag, value) in [("--rtol", opts.rtol), ("--atol", opts.atol)] {
        let Some(v) = value else { continue };
        if !adaptive {
            return Err(RunError::Option(format!(
                "{flag} {v}: {} takes fixed steps; tolerances apply to the adaptive integrators (dopri5, dop853)",
                scene.integrator.name
            )));
        }
        let ok = v.is_finite()
            && if flag == "--rtol" {
                v > 0.0 && v < 1.0
            } else {
                v >= 0.0
            };
        if !ok {
            return Err(RunError::Option(format!(
                "{flag} {v}: expected {}",
                if flag == "--rtol" {
                    "a relative tolerance in (0, 1)"
                } else {
                    "an absolute tolerance ≥ 0"
                }
            )));
        }
    }
    if opts.rtol.is_some() {
        scene.integrator.rtol = opts.rtol;
    }
    if opts.atol.is_some() {
        scene.integrator.atol = opts.atol;
    }
    if opts.checkpoint_every == Some(0) {
        return Err(RunError::Option(
            "--checkpoint-every 0: expected a number of steps ≥ 1".into(),
        ));
    }
    if opts.sample_every == Some(0) {
        return Err(RunError::Option(
            "--sample-every 0: expected a number of steps ≥ 1".into(),
        ));
    }
    step_count(&scene)?;
    Ok(scene)
}

fn build(scene: &Scene, registry: &Registry) -> Result<(ParticleSystem, Stepper), RunError> {
    let sys = scene
        .build_with(registry)
        .map_err(|b| RunError::Option(format!("scene after overrides: {b}")))?;
    let stepper = Stepper::new(&scene.integrator, &sys)
        .map_err(|e| RunError::Option(format!("integrator: {e}")))?;
    Ok((sys, stepper))
}

/// Number of steps of a run, `N = round(duration / dt)`; refused when
/// `dt > duration` (the run would end at `dt`, past its duration), or
/// when `N` overflows or exceeds [`MAX_STEPS`].
pub fn step_count(scene: &Scene) -> Result<u64, RunError> {
    let (d, dt) = (scene.duration, scene.integrator.dt);
    let (ds, dts) = (seconds(d), seconds(dt));
    if !(d.is_finite() && d > 0.0 && dt.is_finite() && dt > 0.0) {
        return Err(RunError::Option(format!(
            "duration {ds} s and step {dts} s: expected both positive and finite"
        )));
    }
    if dt > d {
        return Err(RunError::Option(format!(
            "step {dts} s exceeds the duration {ds} s: a run takes whole steps, so it would end at t = {dts} s; give a step ≤ {ds} s"
        )));
    }
    let n = (d / dt).round();
    if n > MAX_STEPS as f64 {
        return Err(RunError::Option(format!(
            "duration {ds} s with step {dts} s is {n:.4e} steps, more than the limit of {MAX_STEPS}: take a larger step or a shorter duration"
        )));
    }
    Ok((n as u64).max(1))
}

/// A time for messages: plain between 10⁻⁴ and 10⁶, in exponent form otherwise.
fn seconds(v: f64) -> String {
    if v == 0.0 || (1e-4..1e6).contains(&v.abs()) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Run the scene file at `path` from `t = 0`, with the process's
/// constraints ([`Registry::global`]).
pub fn run_file(path: &Path, opts: &RunOptions) -> Result<RunResult, RunError> {
    run_file_with(path, opts, &Registry::global())
}

/// [`run_file`] with the constraints of `registry`.
pub fn run_file_with(
    path: &Path,
    opts: &RunOptions,
    registry: &Registry,
) -> Result<RunResult, RunError> {
    let loaded = scene::load_with(path, registry)?;
    let scene = apply_overrides(loaded.scene, opts)?;
    let (sys, stepper) = build(&scene, registry)?;
    let e0 = sys.energy().total();
    let total = step_count(&scene)?;
    simulate(
        Start {
            scene,
            sys,
            stepper,
            first: 0,
            total,
            e0,
            evaluations0: 0,
            wall0: 0.0,
        },
        opts,
    )
}

/// Continue the run saved in the checkpoint at `path`.
pub fn resume(path: &Path, opts: &RunOptions) -> Result<RunResult, RunError> {
    resume_with(path, None, opts, &Registry::global())
}

/// Continue the run saved in the checkpoint at `path`; with `scene`, only
/// if that scene file has the checkpoint's elements (its identity).
pub fn resume_with(
    path: &Path,
    scene: Option<&Path>,
    opts: &RunOptions,
    registry: &Registry,
) -> Result<RunResult, RunError> {
    let c = Checkpoint::load(path).map_err(RunError::Io)?;
    if opts.integrator.is_some()
        || opts.dt.is_some()
        || opts.duration.is_some()
        || opts.rtol.is_some()
        || opts.atol.is_some()
    {
        return Err(RunError::Option(
            "--resume continues the checkpoint's run: --integrator, --dt, --duration, --rtol and --atol cannot change it"
                .into(),
        ));
    }
    if let Some(s) = scene {
        let given = scene::load_with(s, registry)?;
        let id = checkpoint::scene_identity(&given.scene);
        if id != c.scene_identity {
            return Err(RunError::Option(format!(
                "{} is not the scene of checkpoint {} (scene identity {id}, the checkpoint's {}): resume with the checkpoint alone, or run the scene from the start",
                s.display(),
                path.display(),
                c.scene_identity
            )));
        }
    }
    if opts.checkpoint_every == Some(0) || opts.sample_every == Some(0) {
        return Err(RunError::Option(
            "--checkpoint-every and --sample-every: expected a number of steps ≥ 1".into(),
        ));
    }
    let (mut sys, mut stepper) = build(&c.scene, registry)?;
    c.check_against(&sys)
        .map_err(|e| RunError::Io(format!("{}: {e}", path.display())))?;
    let step_err = |error| RunError::Step {
        step: c.step,
        error,
    };
    sys.set_state(&c.state()).map_err(step_err)?;
    sys.set_time(c.time.0).map_err(step_err)?;
    stepper.restore(&sys, &c.memory()).map_err(step_err)?;
    // The resumed process evaluates the first-same-as-last derivative the
    // checkpoint does not store; the uninterrupted run had reused it.
    let evaluations0 = c.evaluations.saturating_sub(u64::from(c.reused_derivative));
    simulate(
        Start {
            scene: c.scene.clone(),
            sys,
            stepper,
            first: c.step,
            total: c.steps,
            e0: c.initial_energy.0,
            evaluations0,
            wall0: c.wall_seconds,
        },
        opts,
    )
}

pub(crate) fn progress_bar(show: bool, total: u64, first: u64) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    let quiet = !show
        || std::env::var_os("CI").is_some_and(|v| v != "false" && v != "0")
        || !std::io::stderr().is_terminal();
    if quiet {
        return None;
    }
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} steps ({eta} left)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_position(first);
    Some(bar)
}

/// The starting point of a run, from a scene or a checkpoint.
struct Start {
    scene: Scene,
    sys: ParticleSystem,
    stepper: Stepper,
    first: u64,
    total: u64,
    e0: f64,
    evaluations0: u64,
    wall0: f64,
}

fn simulate(start: Start, opts: &RunOptions) -> Result<RunResult, RunError> {
    let Start {
        scene,
        mut sys,
        mut stepper,
        first,
        total,
        e0,
        evaluations0,
        wall0,
    } = start;
    let dt = scene.integrator.dt;
    let every = opts.sample_every.unwrap_or((total / 400).max(1));
    let end = opts.stop_after.map_or(total, |s| s.min(total));
    let expected = (end.saturating_sub(first) / every).saturating_add(2);
    let mut rec = record::Recorder::new(
        opts.write_csv.then_some(opts.out.as_path()),
        e0,
        expected,
        sys.len(),
    )?;
    rec.record(&sys, false)?;
    let mut checkpoints = Vec::new();
    let bar = progress_bar(opts.progress, total, first);
    sys.reset_evaluations();
    let mut wall = 0.0;
    let mut step = first;
    let mut failure = None;
    let ck = |sys: &ParticleSystem, stepper: &Stepper, step: u64, wall: f64| Checkpoint {
        version: checkpoint::VERSION,
        scene_identity: checkpoint::scene_identity(&scene),
        scene: scene.clone(),
        step,
        steps: total,
        time_s: sys.time(),
        time: Exact(sys.time()),
        dt: Exact(dt),
        memory: stepper.save(sys).into_iter().map(Exact).collect(),
        reused_derivative: stepper.reuses_derivative(sys),
        initial_energy: Exact(e0),
        evaluations: evaluations0 + sys.evaluations(),
        wall_seconds: wall0 + wall,
        state: state_of(sys).into_iter().map(Exact).collect(),
        checksum: String::new(),
    };
    while step < end {
        let started = Instant::now();
        let taken = stepper.step(&mut sys, dt);
        wall += started.elapsed().as_secs_f64();
        if let Err(error) = taken {
            failure = Some(error);
            break;
        }
        step += 1;
        if step.is_multiple_of(every) || step == end {
            rec.record(&sys, step == end)?;
            if let Some(b) = &bar {
                b.set_position(step);
            }
        }
        if let Some(n) = opts.checkpoint_every {
            if step.is_multiple_of(n) && step < total {
                let path = opts.out.join(format!("checkpoint-{step:08}.ron"));
                ck(&sys, &stepper, step, wall)
                    .save(&path)
                    .map_err(RunError::Io)?;
                checkpoints.push(path);
            }
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let state = state_of(&sys);
    let finite = state.iter().all(|v| v.is_finite());
    let stopped = match failure {
        None => None,
        Some(error) => {
            let mut checkpoint = None;
            if finite {
                rec.record(&sys, true)?;
                if opts.write_csv {
                    let path = opts.out.join(format!("checkpoint-stopped-{step:08}.ron"));
                    ck(&sys, &stepper, step, wall)
                        .save(&path)
                        .map_err(RunError::Io)?;
                    checkpoint = Some(path);
                }
            }
            Some(Stopped {
                step,
                time: sys.time(),
                error,
                checkpoint,
            })
        }
    };
    let recorded = rec.finish()?;
    let controlled = (0..sys.len()).map(|i| sys.is_controlled(i)).collect();
    Ok(RunResult {
        passes: passes(&scene, &sys, &stepper),
        scene,
        steps: step,
        total_steps: total,
        first_step: first,
        time: sys.time(),
        evaluations: evaluations0 + sys.evaluations(),
        wall_seconds: wall0 + wall,
        initial_energy: e0,
        final_energy: recorded.last_energy,
        drift: recorded.drift,
        sample_every: every,
        samples: recorded.samples,
        energy: recorded.energy,
        frames: recorded.frames,
        state,
        checkpoints,
        streamed: recorded.files,
        controlled,
        stopped,
    })
}

/// The phase-space state of `sys`.
fn state_of(sys: &ParticleSystem) -> Vec<f64> {
    let mut state = vec![0.0; sys.dims()];
    // The buffer has the system's size, so this cannot fail.
    let _ = sys.get_state(&mut state);
    state
}
