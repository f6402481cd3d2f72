//! The viewer's blow-up guard: pause as soon as the scene's energy or its
//! extent jumps, and keep a state from before the jump to go back to.
//!
//! # The test
//!
//! Every few steps (a *checkpoint*, about every 10 ms of simulated time)
//! the guard measures the scene:
//!
//! ```text
//! A = T + V_e                  kinetic plus elastic energy (J), both ≥ 0
//! L = |x_max − x_min|          diagonal of the particles' bounding box (m)
//! ```
//!
//! and compares them with the oldest checkpoint it keeps (the last
//! [`KEPT`] checkpoints, a reference from a fixed number of checks ago,
//! not the previous check) and with the *anchor*, the first checkpoint
//! after the last change the user made (run, edit, undo), which catches a
//! steady exponential growth of a few percent a step too slow for the
//! window:
//!
//! ```text
//! trip when  A > F_E (A_ref + A_0)   or   A > F_A (A_anchor + A_0)
//!        or  L > F_L max(L_ref, 1 m)
//! A_0 = M (|g| max(L_ref, 1 m) + 1 m²/s²) + 2 W_mouse
//! ```
//!
//! `M` is the total mass and `W_mouse` the energy stored in the mouse
//! spring, so that a particle starting to fall or a yank of the mouse is
//! not a blow-up; `F_E` = [`ENERGY_FACTOR`], `F_A` = [`ANCHOR_FACTOR`],
//! `F_L` = [`EXTENT_FACTOR`].
//! A non-finite state is a blow-up too (the runtime refuses it).
//!
//! On a trip the guard hands back the oldest checkpoint's state `[x, v]`
//! and time (from before the jump), which the runner restores.

use crate::sim::{ParticleSystem, Vec3};
use std::collections::VecDeque;

/// Energy growth factor between the oldest kept checkpoint and now that
/// counts as a blow-up.
pub const ENERGY_FACTOR: f64 = 100.0;

/// Energy growth factor between the anchor (the first checkpoint after
/// the user's last change) and now that counts as a blow-up.
pub const ANCHOR_FACTOR: f64 = 1000.0;

/// Extent growth factor between the oldest kept checkpoint and now that
/// counts as a blow-up.
pub const EXTENT_FACTOR: f64 = 10.0;

/// Checkpoints kept; the oldest is the reference and the way back.
pub const KEPT: usize = 10;

/// Simulated time between checkpoints (s), at most [`MAX_EVERY`] steps.
pub const CHECK_INTERVAL: f64 = 0.01;

/// The most steps between two checkpoints.
pub const MAX_EVERY: usize = 16;

/// What was measured at a checkpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measure {
    /// Kinetic plus elastic energy `A` (J).
    pub energy: f64,
    /// Bounding-box diagonal `L` (m).
    pub extent: f64,
}

impl Measure {
    /// Measure `sys`.
    pub fn of(sys: &ParticleSystem) -> Self {
        let e = sys.energy();
        Self {
            energy: e.kinetic + e.elastic,
            extent: extent(sys.positions()),
        }
    }
}

/// Diagonal of the bounding box of `x` (0 for no points; ∞ if one is not
/// finite).
pub fn extent(x: &[Vec3]) -> f64 {
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for p in x {
        if !p.iter().all(|e| e.is_finite()) {
            return f64::INFINITY;
        }
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    if x.is_empty() {
        0.0
    } else {
        (hi - lo).norm()
    }
}

/// A state to go back to.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// Simulation time (s).
    pub t: f64,
    /// The phase-space state `[x, v]` ([`ParticleSystem::get_state`]).
    pub state: Vec<f64>,
    /// What was measured there.
    pub measure: Measure,
}

/// Why the guard tripped.
#[derive(Clone, Debug, PartialEq)]
pub enum Jump {
    /// `A` grew past its bound.
    Energy {
        /// The energy now (J).
        energy: f64,
        /// The bound it passed (J).
        bound: f64,
    },
    /// `L` grew past its bound.
    Extent {
        /// The extent now (m).
        extent: f64,
        /// The bound it passed (m).
        bound: f64,
    },
}

/// The guard (see the module docs).
#[derive(Clone, Debug, Default)]
pub struct BlowUpGuard {
    kept: VecDeque<Checkpoint>,
    anchor: Option<Measure>,
    since: usize,
    /// `|g|` of the scene (m/s²), for the energy floor `A_0`.
    pub gravity: f64,
}

impl BlowUpGuard {
    /// A guard with no checkpoints for a scene of gravity `|g|` (m/s²).
    pub fn new(gravity: f64) -> Self {
        Self {
            gravity,
            ..Self::default()
        }
    }

    /// Forget every checkpoint (after a rebuild, reset or restore).
    pub fn clear(&mut self) {
        self.kept.clear();
        self.anchor = None;
        self.since = 0;
    }

    /// Steps between checkpoints at step `dt`.
    pub fn every(dt: f64) -> usize {
        ((CHECK_INTERVAL / dt).ceil() as usize).clamp(1, MAX_EVERY)
    }

    /// The oldest checkpoint kept: the way back on a trip.
    pub fn oldest(&self) -> Option<&Checkpoint> {
        self.kept.front()
    }

    /// Record the state of `sys` as a checkpoint without testing it (the
    /// first one after a change the user made).
    pub fn record(&mut self, sys: &ParticleSystem) {
        let mut state = vec![0.0; sys.dims()];
        if sys.get_state(&mut state).is_err() {
            return;
        }
        let measure = Measure::of(sys);
        self.anchor.get_or_insert(measure);
        if self.kept.len() == KEPT {
            self.kept.pop_front();
        }
        self.kept.push_back(Checkpoint {
            t: sys.time(),
            state,
            measure,
        });
        self.since = 0;
    }

    /// Called after every accepted step: at a checkpoint, test `sys`
    /// against the oldest checkpoint and record it if it passes.
    /// `mouse_energy` gives the energy in the mouse springs now (J),
    /// evaluated at checkpoints only.
    pub fn after_step(
        &mut self,
        sys: &ParticleSystem,
        dt: f64,
        mouse_energy: impl FnOnce() -> f64,
    ) -> Result<(), Jump> {
        self.since += 1;
        if self.since < Self::every(dt) && !self.kept.is_empty() {
            return Ok(());
        }
        self.check(sys, mouse_energy())?;
        self.record(sys);
        Ok(())
    }

    /// Test `sys` against the oldest checkpoint (passes with none).
    pub fn check(&self, sys: &ParticleSystem, mouse_energy: f64) -> Result<(), Jump> {
        let Some(reference) = self.kept.front().map(|c| c.measure) else {
            return Ok(());
        };
        let now = Measure::of(sys);
        let length = reference.extent.max(1.0);
        let extent_bound = EXTENT_FACTOR * length;
        if now.extent.is_nan() || now.extent > extent_bound {
            return Err(Jump::Extent {
                extent: now.extent,
                bound: extent_bound,
            });
        }
        let mass: f64 = sys.masses().iter().sum();
        let floor = mass * (self.gravity * length + 1.0) + 2.0 * mouse_energy.max(0.0);
        let anchor = self.anchor.unwrap_or(reference).energy.max(0.0);
        let energy_bound = (ENERGY_FACTOR * (reference.energy.max(0.0) + floor))
            .min(ANCHOR_FACTOR * (anchor + floor));
        if now.energy.is_nan() || now.energy > energy_bound {
            return Err(Jump::Energy {
                energy: now.energy,
                bound: energy_bound,
            });
        }
        Ok(())
    }
}
