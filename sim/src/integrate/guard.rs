//! Blow-up detection for any integrator.
//!
//! [`Guarded`] wraps an [`Integrator`] and refuses a step that
//!
//! * makes the state non-finite (the runtime's commit already refuses it;
//!   the guard turns the refusal into [`SimError::BlowUp`] with cause
//!   [`BlowUpCause::NonFinite`]; so too a force that is non-finite at a
//!   stage of the step but finite at its start, the usual way an overflowing
//!   multi-stage method fails), or
//! * makes the total energy grow past a user-set bound on a conservative
//!   (or dissipative) scene:
//!
//! ```text
//! refuse when  E(t_{n+1}) > E_ref + bound,   E = T + V_g + V_e
//! ```
//!
//! with `E_ref` the energy when the guard first steps the system (or one
//! the user gives). A refused step leaves the system in its last good
//! state: the guard snapshots `y = [x, v]` and `t` before each step and
//! restores them if the step must be undone.
//!
//! **The worst particle.** The error names the particle whose kinetic
//! energy `½ mᵢ |vᵢ|²` grew the most: in the refused step for an energy
//! violation, and in the last accepted step for a non-finite one (whose
//! non-finite state is gone; the first non-finite index is an accident of
//! numbering, while the fastest-growing particle is where the instability
//! lives — for an explicit method beyond its limit, where the highest mode
//! is largest).
//!
//! Cost: one copy of the state and one energy evaluation per step.

pub use crate::error::BlowUpCause;

use super::Integrator;
use crate::{ParticleSystem, SimError};

/// An integrator with blow-up detection (see the module docs).
///
/// ```
/// use phasespace_sim::integrate::{Guarded, Integrator, SymplecticEuler};
/// use phasespace_sim::{DampedSpring, ParticleSystem, SimError, Vec3};
///
/// let mut sys = ParticleSystem::new();
/// let a = sys.add_particle(1.0, Vec3::zeros(), Vec3::zeros())?;
/// let b = sys.add_particle(1.0, Vec3::new(1.1, 0.0, 0.0), Vec3::zeros())?;
/// sys.fix(a)?;
/// sys.add_force(DampedSpring::new(a, b, 1.0, 100.0, 0.0))?; // ω = 10
/// // h ω = 2.5 > 2: symplectic Euler is unstable.
/// let mut guarded = Guarded::new(SymplecticEuler::new()).with_energy_bound(1.0);
/// let err = guarded.run(&mut sys, 0.25, 1000).unwrap_err();
/// assert!(matches!(err, SimError::BlowUp { particle: 1, .. }));
/// # Ok::<(), SimError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Guarded<I> {
    inner: I,
    bound: Option<f64>,
    reference: Option<f64>,
    snapshot: Vec<f64>,
    kinetic: Vec<f64>,
    growth: Vec<f64>,
}

impl<I: Integrator> Guarded<I> {
    /// Guard `inner` against non-finite steps (no energy bound).
    pub fn new(inner: I) -> Self {
        Self {
            inner,
            bound: None,
            reference: None,
            snapshot: Vec::new(),
            kinetic: Vec::new(),
            growth: Vec::new(),
        }
    }

    /// Also refuse a step whose total energy exceeds the reference by more
    /// than `bound` (J). Use it on scenes without energy sources (no
    /// motors, no time-dependent forces).
    pub fn with_energy_bound(mut self, bound: f64) -> Self {
        self.bound = Some(bound);
        self
    }

    /// Use `energy` (J) as the reference instead of the energy at the
    /// first step.
    pub fn with_energy_reference(mut self, energy: f64) -> Self {
        self.reference = Some(energy);
        self
    }

    /// The energy reference in use (set at the first step unless given).
    pub fn energy_reference(&self) -> Option<f64> {
        self.reference
    }

    /// The wrapped integrator.
    pub fn inner(&self) -> &I {
        &self.inner
    }

    /// The wrapped integrator, mutable.
    pub fn inner_mut(&mut self) -> &mut I {
        &mut self.inner
    }

    /// Unwrap.
    pub fn into_inner(self) -> I {
        self.inner
    }

    fn kinetic_of(sys: &ParticleSystem, out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            sys.masses()
                .iter()
                .zip(sys.velocities())
                .map(|(m, v)| 0.5 * m * v.norm_squared()),
        );
    }

    fn worst(growth: &[f64]) -> usize {
        growth
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |(bi, bg), (i, &g)| {
                if g > bg || (g.is_nan() && !bg.is_nan()) {
                    (i, g)
                } else {
                    (bi, bg)
                }
            })
            .0
    }

    fn roll_back(&self, sys: &mut ParticleSystem, t0: f64) -> Result<(), SimError> {
        sys.set_time(t0)?;
        sys.set_state(&self.snapshot)
    }
}

impl<I: Integrator> Integrator for Guarded<I> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn order(&self) -> u32 {
        self.inner.order()
    }

    fn step(&mut self, sys: &mut ParticleSystem, dt: f64) -> Result<(), SimError> {
        let t0 = sys.time();
        self.snapshot.resize(sys.dims(), 0.0);
        sys.get_state(&mut self.snapshot)?;
        if self.bound.is_some() && self.reference.is_none() {
            self.reference = Some(sys.energy().total());
        }
        if self.growth.len() != sys.len() {
            self.growth = vec![0.0; sys.len()];
        }
        let mut before = std::mem::take(&mut self.kinetic);
        Self::kinetic_of(sys, &mut before);
        match self.inner.step(sys, dt) {
            Err(SimError::NonFiniteStep { time, .. }) => {
                self.kinetic = before;
                return Err(SimError::BlowUp {
                    integrator: self.inner.name(),
                    time,
                    particle: Self::worst(&self.growth),
                    cause: BlowUpCause::NonFinite,
                });
            }
            // A force that is singular at a stage of this step but finite
            // at the step's start: the step's stages overflowed.
            Err(e @ SimError::SingularForce { .. }) => {
                self.kinetic = before;
                if sys.compute_forces().is_err() {
                    return Err(e); // singular at the committed state itself
                }
                return Err(SimError::BlowUp {
                    integrator: self.inner.name(),
                    time: t0,
                    particle: Self::worst(&self.growth),
                    cause: BlowUpCause::NonFinite,
                });
            }
            Err(e) => {
                self.kinetic = before;
                return Err(e);
            }
            Ok(()) => {}
        }
        let mut after = Vec::with_capacity(sys.len());
        Self::kinetic_of(sys, &mut after);
        for ((g, a), b) in self.growth.iter_mut().zip(&after).zip(&before) {
            *g = a - b;
        }
        self.kinetic = before;
        if let (Some(bound), Some(reference)) = (self.bound, self.reference) {
            let energy = sys.energy().total();
            if energy.is_nan() || energy > reference + bound {
                let particle = Self::worst(&self.growth);
                self.roll_back(sys, t0)?;
                return Err(SimError::BlowUp {
                    integrator: self.inner.name(),
                    time: t0,
                    particle,
                    cause: BlowUpCause::EnergyGrowth {
                        energy,
                        reference,
                        bound,
                    },
                });
            }
        }
        Ok(())
    }

    /// `[E_ref, inner memory…]`: the energy reference (NaN while unset),
    /// then the wrapped integrator's memory.
    fn save(&self, sys: &ParticleSystem) -> Vec<f64> {
        let mut out = vec![self.reference.unwrap_or(f64::NAN)];
        out.extend(self.inner.save(sys));
        out
    }

    fn restore(&mut self, sys: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        let Some((&reference, inner)) = saved.split_first() else {
            self.inner.restore(sys, &[])?;
            self.reference = None;
            return Ok(());
        };
        self.inner.restore(sys, inner)?;
        self.reference = (!reference.is_nan()).then_some(reference);
        Ok(())
    }
}
