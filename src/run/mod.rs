//! Headless runs of a scene: `phasespace run`.
//!
//! A run builds the scene's system and [`Stepper`], takes
//! `round(duration / dt)` steps of `dt` (adaptive methods take their own
//! internal steps inside each), records samples of the state and energy,
//! optionally writes [`Checkpoint`]s, and writes its outputs
//! ([`output`]): `summary.md`, `energy.svg`, `energy.csv`,
//! `trajectory.csv` and `animation.gif`.
//!
//! Energy drift is `E(t) − E(0)` with `E = T + V_g + V_e`
//! ([`Energy`]); it is an error measure only for conservative scenes
//! (drag, damping and collisions remove energy physically).

pub mod checkpoint;
pub mod output;

pub use checkpoint::{Checkpoint, Exact};

use crate::scene::{self, Scene, SceneError};
use crate::stepper::Stepper;
use phasespace_sim::integrate::Integrator;
use phasespace_sim::{Energy, ParticleSystem, SimError, Vec3};
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to change in the scene's settings, and where outputs go.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Integrator name, instead of the scene's.
    pub integrator: Option<String>,
    /// Step (s), instead of the scene's.
    pub dt: Option<f64>,
    /// Duration (s), instead of the scene's.
    pub duration: Option<f64>,
    /// Write a checkpoint every this many steps (into the output folder).
    pub checkpoint_every: Option<u64>,
    /// Where checkpoints go.
    pub out: PathBuf,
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
    /// The simulation refused a step; the state before it is kept.
    Step {
        /// The step that failed.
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

/// The state at one sample time.
#[derive(Clone, Debug)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Energy by account (J).
    pub energy: Energy,
    /// Positions (m).
    pub x: Vec<Vec3>,
    /// Velocities (m/s).
    pub v: Vec<Vec3>,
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
    /// Force evaluations in total.
    pub evaluations: u64,
    /// Wall time of the step loop in total (s).
    pub wall_seconds: f64,
    /// Energy at `t = 0` (J).
    pub initial_energy: f64,
    /// Samples of this process's part of the run.
    pub samples: Vec<Sample>,
    /// The final phase-space state.
    pub state: Vec<f64>,
    /// Which passes the scene runs (see [`passes`]).
    pub passes: Vec<(String, String)>,
    /// Checkpoints written.
    pub checkpoints: Vec<PathBuf>,
    /// Controlled particles (drawn differently).
    pub controlled: Vec<bool>,
}

impl RunResult {
    /// `max |E(t) − E(0)|` over the samples (J).
    pub fn max_drift(&self) -> f64 {
        self.samples
            .iter()
            .map(|s| (s.energy.total() - self.initial_energy).abs())
            .fold(0.0, f64::max)
    }

    /// `E(end) − E(0)` (J).
    pub fn final_drift(&self) -> f64 {
        self.samples
            .last()
            .map_or(0.0, |s| s.energy.total() - self.initial_energy)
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
        if !(dt.is_finite() && dt > 0.0) {
            return Err(RunError::Option(format!(
                "--dt {dt}: expected a positive, finite step (s)"
            )));
        }
        scene.integrator.dt = dt;
    }
    if let Some(d) = opts.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(RunError::Option(format!(
                "--duration {d}: expected a positive, finite time (s)"
            )));
        }
        scene.duration = d;
    }
    Ok(scene)
}

fn build(scene: &Scene) -> Result<(ParticleSystem, Stepper), RunError> {
    let sys = scene
        .build()
        .map_err(|b| RunError::Option(format!("scene after overrides: {b}")))?;
    let stepper = Stepper::new(&scene.integrator, &sys)
        .map_err(|e| RunError::Option(format!("integrator: {e}")))?;
    Ok((sys, stepper))
}

/// Number of steps of a run: `round(duration / dt)`, at least 1.
pub fn step_count(scene: &Scene) -> u64 {
    ((scene.duration / scene.integrator.dt).round() as u64).max(1)
}

/// Run the scene file at `path` from `t = 0`.
pub fn run_file(path: &Path, opts: &RunOptions) -> Result<RunResult, RunError> {
    let loaded = scene::load(path)?;
    let scene = apply_overrides(loaded.scene, opts)?;
    let (sys, stepper) = build(&scene)?;
    let e0 = sys.energy().total();
    let total = step_count(&scene);
    simulate(scene, sys, stepper, 0, total, e0, 0, 0.0, opts)
}

/// Continue the run saved in the checkpoint at `path`.
pub fn resume(path: &Path, opts: &RunOptions) -> Result<RunResult, RunError> {
    let c = Checkpoint::load(path).map_err(RunError::Io)?;
    if opts.integrator.is_some() || opts.dt.is_some() || opts.duration.is_some() {
        return Err(RunError::Option(
            "--resume continues the checkpoint's run: --integrator, --dt and --duration cannot change it"
                .into(),
        ));
    }
    let (mut sys, mut stepper) = build(&c.scene)?;
    let step_err = |error| RunError::Step {
        step: c.step,
        error,
    };
    sys.set_state(&c.state()).map_err(step_err)?;
    sys.set_time(c.time.0).map_err(step_err)?;
    stepper.restore(&sys, &c.memory()).map_err(step_err)?;
    simulate(
        c.scene.clone(),
        sys,
        stepper,
        c.step,
        c.steps,
        c.initial_energy.0,
        c.evaluations,
        c.wall_seconds,
        opts,
    )
}

fn sample(sys: &ParticleSystem) -> Sample {
    Sample {
        t: sys.time(),
        energy: sys.energy(),
        x: sys.positions().to_vec(),
        v: sys.velocities().to_vec(),
    }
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

#[allow(clippy::too_many_arguments)] // the run's whole starting point, from a scene or a checkpoint
fn simulate(
    scene: Scene,
    mut sys: ParticleSystem,
    mut stepper: Stepper,
    first: u64,
    total: u64,
    e0: f64,
    evaluations0: u64,
    wall0: f64,
    opts: &RunOptions,
) -> Result<RunResult, RunError> {
    let dt = scene.integrator.dt;
    let every = (total / 400).max(1);
    let mut samples = vec![sample(&sys)];
    let mut checkpoints = Vec::new();
    let bar = progress_bar(opts.progress, total, first);
    sys.reset_evaluations();
    let mut wall = 0.0;
    let end = opts.stop_after.map_or(total, |s| s.min(total));
    let mut step = first;
    while step < end {
        let started = Instant::now();
        stepper
            .step(&mut sys, dt)
            .map_err(|error| RunError::Step { step, error })?;
        wall += started.elapsed().as_secs_f64();
        step += 1;
        if step.is_multiple_of(every) || step == end {
            samples.push(sample(&sys));
            if let Some(b) = &bar {
                b.set_position(step);
            }
        }
        if let Some(n) = opts.checkpoint_every.filter(|&n| n > 0) {
            if step.is_multiple_of(n) && step < total {
                let path = opts.out.join(format!("checkpoint-{step:08}.ron"));
                write_checkpoint(
                    &scene,
                    &sys,
                    &stepper,
                    step,
                    total,
                    e0,
                    evaluations0,
                    wall0 + wall,
                )
                .save(&path)
                .map_err(RunError::Io)?;
                checkpoints.push(path);
            }
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let mut state = vec![0.0; sys.dims()];
    sys.get_state(&mut state)
        .map_err(|error| RunError::Step { step, error })?;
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
        samples,
        state,
        checkpoints,
        controlled,
    })
}

#[allow(clippy::too_many_arguments)] // one field each of the checkpoint
fn write_checkpoint(
    scene: &Scene,
    sys: &ParticleSystem,
    stepper: &Stepper,
    step: u64,
    total: u64,
    e0: f64,
    evaluations0: u64,
    wall: f64,
) -> Checkpoint {
    let mut state = vec![0.0; sys.dims()];
    sys.get_state(&mut state)
        .expect("the buffer has the system's size");
    Checkpoint {
        version: checkpoint::VERSION,
        scene: scene.clone(),
        step,
        steps: total,
        time_s: sys.time(),
        time: Exact(sys.time()),
        dt: Exact(scene.integrator.dt),
        memory: stepper.save(sys).into_iter().map(Exact).collect(),
        initial_energy: Exact(e0),
        evaluations: evaluations0 + sys.evaluations(),
        wall_seconds: wall,
        state: state.into_iter().map(Exact).collect(),
    }
}
