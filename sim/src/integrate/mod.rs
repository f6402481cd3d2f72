//! Integrators: advance a [`ParticleSystem`] in time.
//!
//! All integrators implement one trait, [`Integrator`]: `step(system, dt)`
//! advances the system by exactly `dt` (adaptive methods take as many
//! internal steps as their tolerance needs). Every force evaluation is
//! counted by the system ([`ParticleSystem::evaluations`]), the "work" of
//! work-precision reports.
//!
//! | integrator | order | evaluations / step | stability (on `ẏ = λ y`) |
//! |---|---|---|---|
//! | [`Euler`] | 1 | 1 | `|1 + hλ| ≤ 1`: unstable for every undamped oscillation |
//! | [`Midpoint`] | 2 | 2 | `|1 + z + z²/2| ≤ 1`: marginally unstable on the imaginary axis |
//! | [`Rk4`] | 4 | 4 | reaches `|hω| ≤ 2√2` on the imaginary axis |
//! | [`SymplecticEuler`] | 1 | 1 | symplectic; oscillation stable for `hω < 2` |
//! | [`VelocityVerlet`] | 2 | 1 (2 with velocity-dependent forces) | symplectic; `hω < 2` |
//! | [`Dopri5`] | 5 (4), dense 4 | 6 per attempt (FSAL), adaptive | real axis to `hλ ≈ −3.3`, imaginary axis only to `|hω| ≈ 1`; error control keeps `h` inside |
//! | [`Dop853`] | 8 (5, 3), dense 7 | 12 per accepted step (+3 for dense output), adaptive | real axis to `hλ ≈ −6.4`, imaginary axis to `|hω| ≈ 6` |
//! | [`BackwardEuler`] | 1 | 1 + a sparse solve (+1 of each per Newton iteration) | implicit, L-stable: every oscillation decays, the stiffest fastest |
//! | [`ImplicitMidpoint`] | 2 | 1 + a sparse solve (+1 of each per Newton iteration) | implicit, A-stable and symplectic: `|R(iω h)| = 1`, oscillations neither grow nor decay |
//!
//! Each method's file states its update formula.
//!
//! A step that would make the state non-finite is refused with
//! [`SimError::NonFiniteStep`] and the system keeps its previous state.

mod adaptive;
mod backward_euler;
mod dop853;
mod dopri5;
mod euler;
mod guard;
mod implicit_midpoint;
mod midpoint;
#[cfg(test)]
mod order_conditions;
mod rk4;
mod symplectic_euler;
mod verlet;

pub use adaptive::{
    AdaptiveRk, DenseStep, EmbeddedPair, ErrorNorm, StepControl, StepStats, Tolerances,
};
pub use backward_euler::{BackwardEuler, ImplicitSettings, ImplicitStats, NewtonSettings};
pub use dop853::{Dop853, Dop853Pair};
pub use dopri5::{Dopri5, Dopri5Pair};
pub use euler::Euler;
pub use guard::{BlowUpCause, Guarded};
pub use implicit_midpoint::ImplicitMidpoint;
pub use midpoint::Midpoint;
pub use rk4::Rk4;
pub use symplectic_euler::SymplecticEuler;
pub use verlet::VelocityVerlet;

use crate::{ParticleSystem, SimError};

/// A time-stepping method.
pub trait Integrator: Send {
    /// The method's name, as accepted by [`by_name`].
    fn name(&self) -> &'static str;

    /// The order of accuracy `p` (global error `O(hᵖ)`).
    fn order(&self) -> u32;

    /// Advance `system` by exactly `dt` seconds.
    ///
    /// Errors: [`SimError::InvalidStep`] for `dt ≤ 0` or non-finite,
    /// [`SimError::SingularForce`] from an evaluation,
    /// [`SimError::NonFiniteStep`] for a step that blew up. On error the
    /// system keeps the state it had before the call.
    fn step(&mut self, system: &mut ParticleSystem, dt: f64) -> Result<(), SimError>;

    /// Advance `steps` steps of `dt`.
    fn run(&mut self, system: &mut ParticleSystem, dt: f64, steps: usize) -> Result<(), SimError> {
        for _ in 0..steps {
            self.step(system, dt)?;
        }
        Ok(())
    }

    /// The memory the method carries from one step to the next beyond the
    /// system's state — a cached evaluation (velocity Verlet's
    /// acceleration), a controller's history (the adaptive methods' next
    /// step size and previous error), a warm start (the implicit methods'
    /// last `Δv`) — as numbers, valid for `system` in its committed state.
    ///
    /// With the state, the clock and this, a run can stop and later go on
    /// bit-identically (checkpoints): [`restore`](Self::restore) on a fresh
    /// integrator of the same kind puts it back. Stateless methods (Euler,
    /// midpoint, RK4, symplectic Euler) carry nothing: the default is empty.
    fn save(&self, system: &ParticleSystem) -> Vec<f64> {
        let _ = system;
        Vec::new()
    }

    /// Put back what [`save`](Self::save) returned, for `system` in the
    /// state it had when saved (set it first); an empty `saved` starts the
    /// method afresh, as if it had never stepped. Errors:
    /// [`SimError::IntegratorMemory`] when `saved` does not fit this method
    /// or the system's size; the integrator is then unchanged.
    fn restore(&mut self, system: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        let _ = system;
        if saved.is_empty() {
            Ok(())
        } else {
            Err(SimError::IntegratorMemory {
                integrator: self.name(),
                expected: "nothing (the method carries no memory)",
                found: saved.len(),
            })
        }
    }
}

/// A boxed integrator (what [`by_name`] returns) is an integrator, so
/// wrappers generic over `I: Integrator` (collisions, the blow-up guard)
/// accept one chosen at run time.
impl<J: Integrator + ?Sized> Integrator for Box<J> {
    fn name(&self) -> &'static str {
        (**self).name()
    }

    fn order(&self) -> u32 {
        (**self).order()
    }

    fn step(&mut self, system: &mut ParticleSystem, dt: f64) -> Result<(), SimError> {
        (**self).step(system, dt)
    }

    fn save(&self, system: &ParticleSystem) -> Vec<f64> {
        (**self).save(system)
    }

    fn restore(&mut self, system: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        (**self).restore(system, saved)
    }
}

/// The names [`by_name`] accepts.
pub const NAMES: &[&str] = &[
    "euler",
    "midpoint",
    "rk4",
    "symplectic-euler",
    "verlet",
    "dopri5",
    "dop853",
    "backward-euler",
    "implicit-midpoint",
];

/// An integrator from its name (see [`NAMES`]), with default settings.
pub fn by_name(name: &str) -> Option<Box<dyn Integrator>> {
    Some(match name {
        "euler" => Box::new(Euler::new()),
        "midpoint" => Box::new(Midpoint::new()),
        "rk4" => Box::new(Rk4::new()),
        "symplectic-euler" => Box::new(SymplecticEuler::new()),
        "verlet" => Box::new(VelocityVerlet::new()),
        "dopri5" => Box::new(Dopri5::new()),
        "dop853" => Box::new(Dop853::new()),
        "backward-euler" => Box::new(BackwardEuler::new()),
        "implicit-midpoint" => Box::new(ImplicitMidpoint::new()),
        _ => return None,
    })
}

/// Refuse a step size that is not positive and finite.
pub(crate) fn check_dt(dt: f64) -> Result<(), SimError> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(SimError::InvalidStep { dt })
    }
}

/// Phase-space buffers of a generic explicit method, kept between steps so
/// a step allocates nothing once the system's size is stable.
#[derive(Clone, Debug, Default)]
pub(crate) struct Buffers {
    bufs: Vec<Vec<f64>>,
}

impl Buffers {
    /// `count` buffers of `dims` numbers each (reallocated only on a change of size).
    pub(crate) fn get(&mut self, count: usize, dims: usize) -> &mut [Vec<f64>] {
        if self.bufs.len() != count || self.bufs.first().is_some_and(|b| b.len() != dims) {
            self.bufs = vec![vec![0.0; dims]; count];
        }
        &mut self.bufs
    }
}

/// `out = y + h Σ cᵢ kᵢ`.
#[inline]
pub(crate) fn axpy_into(out: &mut [f64], y: &[f64], h: f64, terms: &[(f64, &[f64])]) {
    let par = flat_par(out.len());
    crate::parallel::for_chunks(par, [out], FLAT_BLOCK, &|base, [out]| {
        let r = base..base + out.len();
        out.copy_from_slice(&y[r.clone()]);
        for (c, k) in terms {
            let s = h * c;
            for (o, ki) in out.iter_mut().zip(&k[r.clone()]) {
                *o += s * ki;
            }
        }
    });
}

pub(crate) use crate::system::{flat_par, FLAT_BLOCK};
