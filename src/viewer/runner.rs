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
//! The system always holds one [`MouseSpring`], inactive until a grab. A
//! grab attaches it to the particle with stiffness `ks` and damping `kd`
//! and moves its target with the cursor, target velocity included, so the
//! spring damps the relative motion `v − ṗ`. The particle is never moved
//! directly (the notes warn that doing so is unstable). `ks` is capped at
//! `(ω_max)² m` with `ω_max dt = 0.5`, so that the grab cannot make an
//! explicit integrator unstable on the grabbed particle.
//!
//! # Blow-ups
//!
//! A step that fails (the runtime's [`SimError`]: a non-finite state or
//! force) leaves the system in its last finite state; the runner pauses and
//! keeps the error for the UI to show.

use super::error::ViewerError;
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
    mouse: Option<ForceHandle<MouseSpring>>,
    accumulator: f64,
    /// The most steps one frame may take.
    pub max_substeps: usize,
    /// Whether the simulation advances with the frames.
    pub running: bool,
    error: Option<SimError>,
    history: VecDeque<EnergySample>,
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
            accumulator: 0.0,
            max_substeps: default_substeps(settings_dt),
            running: false,
            error: None,
            history: VecDeque::new(),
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
    pub fn error(&self) -> Option<&SimError> {
        self.error.as_ref()
    }

    /// The energy history, oldest first.
    pub fn history(&self) -> &VecDeque<EnergySample> {
        &self.history
    }

    /// What the last frame did.
    pub fn stats(&self) -> FrameStats {
        self.stats
    }

    /// The mouse spring, when it is pulling on a particle.
    pub fn grabbed(&self) -> Option<&MouseSpring> {
        self.mouse_spring().filter(|m| m.active)
    }

    fn mouse_spring(&self) -> Option<&MouseSpring> {
        self.mouse.and_then(|h| self.sys.force(h))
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
        if let (Some(grab), Some(handle)) = (self.grabbed().copied(), mouse) {
            if let Some(moved) = origin.iter().position(|o| *o == Some(grab.particle)) {
                sys.update_force(handle, |m| {
                    *m = grab;
                    m.particle = moved;
                })?;
            }
        }
        self.sys = sys;
        self.mouse = mouse;
        self.stepper = stepper;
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
        self.sample();
        Ok(())
    }

    /// Replace the whole system (undo restores a snapshot this way).
    pub fn restore(&mut self, sys: ParticleSystem, mouse: Option<ForceHandle<MouseSpring>>) {
        if let Ok(stepper) = Stepper::new(&self.settings, &sys) {
            self.stepper = stepper;
        }
        self.sys = sys;
        self.mouse = mouse;
    }

    /// The system and the mouse spring handle, for a snapshot.
    pub fn snapshot(&self) -> (ParticleSystem, Option<ForceHandle<MouseSpring>>) {
        (self.sys.clone(), self.mouse)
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
        for _ in 0..n {
            if let Err(e) = self.stepper.step(&mut self.sys, self.settings.dt) {
                self.error = Some(e);
                self.running = false;
                break;
            }
            taken += 1;
        }
        self.stats.substeps = taken;
        self.stats.step_seconds = start.elapsed().as_secs_f64();
        taken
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

    /// Grab particle `i` with a mouse spring to `target`. `stiffness` is the
    /// requested angular frequency `ω` (rad/s) of the grabbed particle on
    /// the spring alone: `ks = m ω²`, `kd = 2 m ω` (critical damping), with
    /// `ω` capped at `0.5/dt` for stability.
    pub fn grab(&mut self, i: usize, target: Vec3, stiffness: f64) -> Result<(), SimError> {
        let Some(handle) = self.mouse else {
            return Ok(());
        };
        if i >= self.sys.len() || self.sys.is_controlled(i) {
            return Ok(());
        }
        let omega = stiffness.min(0.5 / self.settings.dt);
        let m = self.sys.masses()[i];
        self.sys.update_force(handle, |s| {
            *s = MouseSpring::new(i, target, m * omega * omega, 2.0 * m * omega);
        })
    }

    /// Move the grab's target to `target`, moving at `velocity`.
    pub fn drag_to(&mut self, target: Vec3, velocity: Vec3) -> Result<(), SimError> {
        match self.mouse {
            Some(handle) if self.grabbed().is_some() => self.sys.update_force(handle, |s| {
                s.target = target;
                s.target_velocity = velocity;
            }),
            _ => Ok(()),
        }
    }

    /// Let go.
    pub fn release(&mut self) {
        if let Some(handle) = self.mouse {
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

/// The system of `model` plus an inactive mouse spring (none for a scene
/// without particles: a spring needs a particle index in range).
fn build(model: &Model) -> Result<(ParticleSystem, Option<ForceHandle<MouseSpring>>), ViewerError> {
    let mut sys = model.build()?;
    let mouse = if sys.is_empty() {
        None
    } else {
        let mut spring = MouseSpring::new(0, Vec3::zeros(), 0.0, 0.0);
        spring.active = false;
        Some(sys.add_force(spring)?)
    };
    Ok((sys, mouse))
}
