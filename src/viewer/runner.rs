//! The live simulation: a particle system built from the model, stepped on
//! a fixed `dt` decoupled from the frame rate, with a mouse spring for
//! grabbing and an energy history for the plot.
//!
//! # Fixed step, bounded work per frame
//!
//! Each frame adds the frame's wall-clock duration `Δ` (clamped to
//! [`MAX_FRAME`]) to an accumulator `a` and takes `n = ⌊a/dt⌋` steps, at
//! most `max_substeps`; what is left over stays for the next frame. When the
//! cap is hit the remainder is dropped (the simulation runs slower than
//! real time, and [`FrameStats::behind`] says so) instead of being carried:
//! carrying it would make every later frame longer, which makes the next
//! `Δ` longer still — the "spiral of death". The work per frame is thus at
//! most `max_substeps` steps whatever happens. The default cap
//! ([`default_substeps`]) covers 1/20 s of simulated time, so the simulation
//! keeps real time down to 20 frames per second and degrades to slow motion
//! below.
//!
//! # Grabbing (reference §5)
//!
//! The system always holds [`MAX_GRABBED`] [`MouseSpring`]s, inactive
//! until a grab. A grab attaches them to the grabbed particle and its
//! neighbourhood with the constants of [`grab`](super::grab) (critically
//! damped, scaled to the particle's mass and springs, capped for an
//! explicit integrator's stability) and moves their targets with the
//! cursor, target velocity included, so the springs damp the relative
//! motion `v − ṗ`. No particle is ever moved directly (the notes warn that
//! doing so is unstable): the grab is a force.
//!
//! # Blow-ups
//!
//! A step that fails (the runtime's [`SimError`]: a non-finite state or
//! force), or a jump of the energy or the extent past the
//! [`guard`](super::guard)'s bound, pauses the runner, which goes back to
//! the guard's oldest checkpoint (from before the jump) and keeps the
//! error for the UI to show.

use super::error::ViewerError;
use super::format::quantity;
use super::grab::{self, MAX_GRABBED};
use super::guard::{BlowUpGuard, Jump};
use super::model::Model;
use crate::integrate::Integrator;
use crate::scene::IntegratorSettings;
use crate::sim::{ForceHandle, MouseSpring, ParticleSystem, SimError, Vec3};
use crate::stepper::Stepper;
use std::collections::VecDeque;

/// The longest frame duration counted (s): after a stall (a window drag,
/// a breakpoint) the simulation does not try to catch up.
pub const MAX_FRAME: f64 = 0.1;

/// Samples kept in the energy history.
pub const HISTORY: usize = 2000;

/// One sample of the energy plot (J) at time `t` (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergySample {
    /// Simulation time (s).
    pub t: f64,
    /// Kinetic energy.
    pub kinetic: f64,
    /// Potential energy (gravity, springs, the mouse spring).
    pub potential: f64,
}

impl EnergySample {
    /// Kinetic plus potential.
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential
    }
}

/// What the last frame did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// Steps taken in the last frame.
    pub substeps: usize,
    /// Whether the last frame hit the substep cap and dropped time.
    pub behind: bool,
    /// Wall-clock time spent stepping in the last frame (s).
    pub step_seconds: f64,
}

/// The running simulation.
pub struct Runner {
    sys: ParticleSystem,
    stepper: Stepper,
    settings: IntegratorSettings,
    mouse: Vec<ForceHandle<MouseSpring>>,
    /// Each grabbed particle's offset from the cursor's target.
    offsets: Vec<Vec3>,
    guard: BlowUpGuard,
    accumulator: f64,
    /// The most steps one frame may take.
    pub max_substeps: usize,
    /// Whether the simulation advances with the frames.
    pub running: bool,
    error: Option<ViewerError>,
    history: VecDeque<EnergySample>,
    /// Total energy at the start of the present run (J), for the drift.
    energy_origin: Option<f64>,
    stats: FrameStats,
}

impl Runner {
    /// A paused runner for `model` at `t = 0`.
    pub fn new(model: &Model) -> Result<Self, ViewerError> {
        let (sys, mouse) = build(model)?;
        let settings = model.integrator().clone();
        let settings_dt = settings.dt;
        let mut runner = Self {
            stepper: Stepper::new(&settings, &sys)?,
            sys,
            settings,
            mouse,
            offsets: Vec::new(),
            guard: BlowUpGuard::new(model.gravity().norm()),
            accumulator: 0.0,
            max_substeps: default_substeps(settings_dt),
            running: false,
            error: None,
            history: VecDeque::new(),
            energy_origin: None,
            stats: FrameStats::default(),
        };
        runner.sample();
        Ok(runner)
    }

    /// The live system.
    pub fn system(&self) -> &ParticleSystem {
        &self.sys
    }

    /// The step size (s).
    pub fn dt(&self) -> f64 {
        self.settings.dt
    }

    /// The integrator settings in use (name, step, collision policy).
    pub fn settings(&self) -> &IntegratorSettings {
        &self.settings
    }

    /// Whether the collision pass runs (the scene has planes).
    pub fn collides(&self) -> bool {
        self.stepper.collides()
    }

    /// The error that paused the simulation, if any.
    pub fn error(&self) -> Option<&ViewerError> {
        self.error.as_ref()
    }

    /// Forget a shown error (the state is already a good one).
    pub fn clear_error(&mut self) {
        self.error = None;
    }

    /// The drift of the total energy since the start of the run, `E − E₀`
    /// (J), `None` before the first step of a run.
    pub fn energy_drift(&self) -> Option<f64> {
        let e0 = self.energy_origin?;
        Some(self.history.back()?.total() - e0)
    }

    /// The energy history, oldest first.
    pub fn history(&self) -> &VecDeque<EnergySample> {
        &self.history
    }

    /// What the last frame did.
    pub fn stats(&self) -> FrameStats {
        self.stats
    }

    /// The mouse spring on the grabbed particle (the one pressed), when a
    /// grab is pulling.
    pub fn grabbed(&self) -> Option<&MouseSpring> {
        self.mouse
            .first()
            .and_then(|&h| self.sys.force(h))
            .filter(|m| m.active)
    }

    /// Every active mouse spring of the grab (the pressed particle first,
    /// then its neighbourhood).
    pub fn grabbed_all(&self) -> Vec<MouseSpring> {
        self.mouse
            .iter()
            .filter_map(|&h| self.sys.force(h).copied())
            .filter(|m| m.active)
            .collect()
    }

    /// Rebuild the system from `model` after an edit, keeping the clock and
    /// carrying the live state over: `origin[i]` is the index particle `i`
    /// had before the edit (`None` for a new particle, which starts from
    /// the model). A grab survives if its particle does.
    pub fn rebuild(&mut self, model: &Model, origin: &[Option<usize>]) -> Result<(), ViewerError> {
        let (mut sys, mouse) = build(model)?;
        let stepper = Stepper::new(&self.settings, &sys)?;
        for (i, o) in origin.iter().enumerate().take(sys.len()) {
            if let Some(&old) = o.as_ref().filter(|&&o| o < self.sys.len()) {
                if !sys.is_controlled(i) {
                    sys.set_position(i, self.sys.positions()[old])?;
                    sys.set_velocity(i, self.sys.velocities()[old])?;
                }
            }
        }
        sys.set_time(self.sys.time())?;
        let grabs = self.grabbed_all();
        let mut slots = mouse.iter();
        for g in grabs {
            let Some(moved) = origin.iter().position(|o| *o == Some(g.particle)) else {
                continue;
            };
            if sys.is_controlled(moved) {
                continue;
            }
            if let Some(&handle) = slots.next() {
                sys.update_force(handle, |m| {
                    *m = g;
                    m.particle = moved;
                })?;
            }
        }
        self.sys = sys;
        self.mouse = mouse;
        self.stepper = stepper;
        self.guard.gravity = model.gravity().norm();
        self.guard.clear();
        Ok(())
    }

    /// Back to the model's state at `t = 0`: clears the error, the
    /// history and any grab; the runner stays paused.
    pub fn reset(&mut self, model: &Model) -> Result<(), ViewerError> {
        let (sys, mouse) = build(model)?;
        self.stepper = Stepper::new(&self.settings, &sys)?;
        self.sys = sys;
        self.mouse = mouse;
        self.accumulator = 0.0;
        self.running = false;
        self.error = None;
        self.history.clear();
        self.energy_origin = None;
        self.guard.gravity = model.gravity().norm();
        self.guard.clear();
        self.sample();
        Ok(())
    }

    /// Replace the whole system (undo restores a snapshot this way) with
    /// the integrator settings of `model`: clears a shown error, and the
    /// energy history after the restored time, so that the plot never
    /// runs back in time.
    pub fn restore(
        &mut self,
        model: &Model,
        sys: ParticleSystem,
        mouse: Vec<ForceHandle<MouseSpring>>,
    ) {
        let settings = model.integrator().clone();
        if let Ok(stepper) = Stepper::new(&settings, &sys) {
            self.stepper = stepper;
            if settings.dt != self.settings.dt {
                self.max_substeps = default_substeps(settings.dt);
            }
            self.settings = settings;
        }
        self.sys = sys;
        self.mouse = mouse;
        self.error = None;
        self.accumulator = 0.0;
        self.guard.gravity = model.gravity().norm();
        self.guard.clear();
        let t = self.sys.time();
        while self.history.back().is_some_and(|s| s.t >= t) {
            self.history.pop_back();
        }
        if self.history.is_empty() {
            self.energy_origin = None;
        }
        self.sample();
    }

    /// Where the scene goes in the next `seconds` (s) of simulated time:
    /// the current positions and the two corners of the bounding box of
    /// the positions along a trial run on a copy (grabs off), stopped
    /// early after `budget` of wall-clock time, at an error, or when the
    /// extent grows past [`EXTENT_FACTOR`](super::guard::EXTENT_FACTOR)
    /// times its start (a blow-up is not worth framing). The camera fit
    /// frames these, so that a scene's motion stays in view.
    pub fn lookahead(&self, seconds: f64, budget: std::time::Duration) -> Vec<Vec3> {
        let mut points = self.sys.positions().to_vec();
        let mut sys = self.sys.clone();
        for &h in &self.mouse {
            let _ = sys.update_force(h, |s| s.active = false);
        }
        let Ok(mut stepper) = Stepper::new(&self.settings, &sys) else {
            return points;
        };
        let start = std::time::Instant::now();
        let limit = super::guard::EXTENT_FACTOR * super::guard::extent(&points).max(1.0);
        let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
        let steps = (seconds / self.settings.dt).ceil() as usize;
        for k in 0..steps {
            if stepper.step(&mut sys, self.settings.dt).is_err() {
                break;
            }
            if k % 8 == 0 {
                if super::guard::extent(sys.positions()) > limit || start.elapsed() > budget {
                    break;
                }
                for p in sys.positions() {
                    lo = lo.inf(p);
                    hi = hi.sup(p);
                }
            }
        }
        if lo.iter().chain(hi.iter()).all(|e| e.is_finite()) {
            points.push(lo);
            points.push(hi);
        }
        points
    }

    /// The system and the mouse spring handles, for a snapshot.
    pub fn snapshot(&self) -> (ParticleSystem, Vec<ForceHandle<MouseSpring>>) {
        (self.sys.clone(), self.mouse.clone())
    }

    /// Use the integrator settings `settings` (name, step, tolerances,
    /// collision policy) from the next step on; refused (and nothing
    /// changed) for an unknown name or a step that is not positive.
    pub fn configure(&mut self, settings: &IntegratorSettings) -> Result<(), ViewerError> {
        if !(settings.dt.is_finite() && settings.dt > 0.0) {
            return Err(SimError::InvalidStep { dt: settings.dt }.into());
        }
        if crate::integrate::by_name(&settings.name).is_none() {
            return Err(ViewerError::UnknownIntegrator {
                name: settings.name.clone(),
            });
        }
        self.stepper = Stepper::new(settings, &self.sys)?;
        self.guard.clear();
        if settings.dt != self.settings.dt {
            self.max_substeps = default_substeps(settings.dt);
        }
        self.settings = settings.clone();
        Ok(())
    }

    /// Start or continue; clears a shown error (the state is the last good one).
    pub fn run(&mut self) {
        self.error = None;
        self.running = true;
        if self.energy_origin.is_none() {
            self.energy_origin = Some(self.sys.energy().total());
        }
    }

    /// Stop advancing with the frames.
    pub fn pause(&mut self) {
        self.running = false;
        self.accumulator = 0.0;
    }

    /// Take exactly one step (whether running or not).
    pub fn single_step(&mut self) {
        self.error = None;
        self.take_steps(1);
        self.sample();
    }

    /// Advance by a frame of wall-clock duration `frame_seconds`: the
    /// fixed-step accumulator, capped at `max_substeps` steps.
    pub fn advance(&mut self, frame_seconds: f64) {
        self.stats = FrameStats::default();
        if !self.running {
            return;
        }
        self.accumulator += frame_seconds.clamp(0.0, MAX_FRAME);
        let wanted = (self.accumulator / self.settings.dt).floor() as usize;
        let n = wanted.min(self.max_substeps);
        let taken = self.take_steps(n);
        self.accumulator -= taken as f64 * self.settings.dt;
        if wanted > self.max_substeps || self.error.is_some() {
            self.stats.behind = wanted > self.max_substeps;
            self.accumulator = 0.0;
        }
        if taken > 0 {
            self.sample();
        }
    }

    fn take_steps(&mut self, n: usize) -> usize {
        let start = std::time::Instant::now();
        let mut taken = 0;
        if n > 0 && self.guard.oldest().is_none() {
            self.guard.record(&self.sys);
        }
        let dt = self.settings.dt;
        for _ in 0..n {
            let failure = match self.stepper.step(&mut self.sys, dt) {
                Err(e) => Some(e.to_string()),
                Ok(()) => {
                    let (sys, handles) = (&self.sys, &self.mouse);
                    let mouse = || {
                        let springs = handles.iter().filter_map(|&h| sys.force(h));
                        grab::stored_energy(springs, sys.positions())
                    };
                    match self.guard.after_step(sys, dt, mouse) {
                        Ok(()) => None,
                        Err(Jump::Energy { energy, bound }) => Some(format!(
                            "kinetic + elastic energy {} passed {}",
                            quantity(energy, "J"),
                            quantity(bound, "J")
                        )),
                        Err(Jump::Extent { extent, bound }) => Some(format!(
                            "the scene's extent {} passed {}",
                            quantity(extent, "m"),
                            quantity(bound, "m")
                        )),
                    }
                }
            };
            if let Some(cause) = failure {
                self.halt(cause);
                break;
            }
            taken += 1;
        }
        self.stats.substeps = taken;
        self.stats.step_seconds = start.elapsed().as_secs_f64();
        taken
    }

    /// Pause on a blow-up: back to the guard's oldest checkpoint, the
    /// energy history cut there, the error kept.
    fn halt(&mut self, cause: String) {
        let time = self.sys.time();
        self.running = false;
        self.accumulator = 0.0;
        let mut restored_t = time;
        if let Some(c) = self.guard.oldest().cloned() {
            if self.sys.set_state(&c.state).is_ok() && self.sys.set_time(c.t).is_ok() {
                restored_t = c.t;
                if let Ok(stepper) = Stepper::new(&self.settings, &self.sys) {
                    self.stepper = stepper;
                }
            }
        }
        self.guard.clear();
        while self.history.back().is_some_and(|s| s.t > restored_t) {
            self.history.pop_back();
        }
        self.error = Some(ViewerError::BlowUp {
            time,
            cause,
            restored_t,
        });
    }

    fn sample(&mut self) {
        let e = self.sys.energy();
        if self.history.len() == HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(EnergySample {
            t: self.sys.time(),
            kinetic: e.kinetic,
            potential: e.potential(),
        });
    }

    // ----- grabbing --------------------------------------------------------

    /// Grab particle `i` with a mouse spring to `target`, and the free
    /// particles of its neighbourhood ([`grab::neighbourhood`]) with
    /// springs to `target` plus their offsets from `i`; `omega` is the
    /// grab setting `ω` (rad/s) of [`grab::constants`].
    pub fn grab(
        &mut self,
        model: &Model,
        i: usize,
        target: Vec3,
        omega: f64,
    ) -> Result<(), SimError> {
        if i >= self.sys.len() || self.sys.is_controlled(i) || self.mouse.is_empty() {
            return Ok(());
        }
        self.release();
        let x = self.sys.positions().to_vec();
        let free: Vec<bool> = (0..x.len()).map(|j| !self.sys.is_controlled(j)).collect();
        let explicit = grab::is_explicit(&self.settings.name);
        self.offsets.clear();
        let handles = self.mouse.clone();
        for (&handle, (j, k)) in handles.iter().zip(grab::neighbourhood(model, &x, &free, i)) {
            let m = self.sys.masses()[j];
            let (ks, kd) = grab::constants(m, k, omega, self.settings.dt, explicit);
            let offset = x[j] - x[i];
            self.offsets.push(offset);
            self.sys.update_force(handle, |s| {
                *s = MouseSpring::new(j, target + offset, ks, kd);
            })?;
        }
        Ok(())
    }

    /// Move the grab's target to `target`, moving at `velocity`.
    pub fn drag_to(&mut self, target: Vec3, velocity: Vec3) -> Result<(), SimError> {
        if self.grabbed().is_none() {
            return Ok(());
        }
        let handles = self.mouse.clone();
        for (k, &handle) in handles.iter().enumerate() {
            let offset = self.offsets.get(k).copied().unwrap_or_else(Vec3::zeros);
            if self.sys.force(handle).is_some_and(|s| s.active) {
                self.sys.update_force(handle, |s| {
                    s.target = target + offset;
                    s.target_velocity = velocity;
                })?;
            }
        }
        Ok(())
    }

    /// Let go.
    pub fn release(&mut self) {
        for &handle in &self.mouse {
            // Switching a spring off is always valid.
            let _ = self.sys.update_force(handle, |s| s.active = false);
        }
    }
}

/// The default cap on steps per frame: enough to keep real time down to
/// 20 frames per second ([`REAL_TIME_FLOOR`] of simulated time per frame),
/// at least 1 and at most 2 000 steps.
pub fn default_substeps(dt: f64) -> usize {
    ((REAL_TIME_FLOOR / dt).ceil() as usize).clamp(1, 2000)
}

/// Simulated time one frame may cover at most by default (s): 1/20 s.
pub const REAL_TIME_FLOOR: f64 = 0.05;

/// The system of `model` plus [`MAX_GRABBED`] inactive mouse springs
/// (none for a scene without particles: a spring needs a particle index
/// in range).
fn build(model: &Model) -> Result<(ParticleSystem, Vec<ForceHandle<MouseSpring>>), ViewerError> {
    let mut sys = model.build()?;
    let mut mouse = Vec::new();
    if !sys.is_empty() {
        for _ in 0..MAX_GRABBED {
            let mut spring = MouseSpring::new(0, Vec3::zeros(), 0.0, 0.0);
            spring.active = false;
            mouse.push(sys.add_force(spring)?);
        }
    }
    Ok((sys, mouse))
}
