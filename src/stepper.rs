//! Integrators by name, with collisions when a scene has planes.
//!
//! [`Stepper`] is what runs a scene: the method named by the scene's
//! [`IntegratorSettings`] — wrapped in a
//! [`Colliding`] stepper only when the
//! system has planes, so a scene without planes runs no collision pass.
//! Adaptive methods get the file's tolerances.
//!
//! For checkpoints, a [`Stepper`] forwards the runtime's
//! [`Integrator::save`] / [`Integrator::restore`]: the memory a method
//! carries from one step to the next beyond the particle system (Verlet's
//! cached acceleration, an adaptive controller's step and error history,
//! an implicit method's warm start).

use crate::scene::{CollisionPolicy, IntegratorSettings};
use phasespace_sim::collide::{Colliding, Policy};
use phasespace_sim::integrate::{self, Dop853, Dopri5, Integrator};
use phasespace_sim::{ParticleSystem, SimError};

/// The integrator names a scene file may use.
pub fn integrator_names() -> impl Iterator<Item = &'static str> {
    integrate::NAMES.iter().copied()
}

/// A method: one of the runtime's, by name.
pub enum Method {
    /// A fixed-step method, with the runtime's default settings.
    Fixed(Box<dyn Integrator>),
    /// Dormand–Prince 5(4).
    Dopri5(Dopri5),
    /// DOP853.
    Dop853(Dop853),
}

impl Method {
    /// The method named `name` with the settings' tolerances.
    pub fn new(settings: &IntegratorSettings) -> Result<Self, SimError> {
        let rtol = settings.rtol.unwrap_or(1e-6);
        let atol = settings.atol.unwrap_or(rtol * 1e-3);
        Ok(match settings.name.as_str() {
            "dopri5" => Method::Dopri5(Dopri5::with_tolerances(rtol, atol)?),
            "dop853" => Method::Dop853(Dop853::with_tolerances(rtol, atol)?),
            name => Method::Fixed(integrate::by_name(name).ok_or(SimError::InvalidParameter {
                owner: "integrator",
                parameter: "name",
                expected: "a name of integrate::NAMES",
                value: f64::NAN,
            })?),
        })
    }

    fn as_dyn(&mut self) -> &mut dyn Integrator {
        match self {
            Method::Fixed(m) => m.as_mut(),
            Method::Dopri5(m) => m,
            Method::Dop853(m) => m,
        }
    }

    fn as_ref_dyn(&self) -> &dyn Integrator {
        match self {
            Method::Fixed(m) => m.as_ref(),
            Method::Dopri5(m) => m,
            Method::Dop853(m) => m,
        }
    }
}

impl Integrator for Method {
    fn name(&self) -> &'static str {
        self.as_ref_dyn().name()
    }

    fn order(&self) -> u32 {
        self.as_ref_dyn().order()
    }

    fn step(&mut self, system: &mut ParticleSystem, dt: f64) -> Result<(), SimError> {
        self.as_dyn().step(system, dt)
    }

    fn save(&self, system: &ParticleSystem) -> Vec<f64> {
        self.as_ref_dyn().save(system)
    }

    fn restore(&mut self, system: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        self.as_dyn().restore(system, saved)
    }
}

/// The method of a scene, with a collision pass only when it has planes.
pub enum Stepper {
    /// No planes: the method alone.
    Plain(Method),
    /// Planes: the method inside a collision stepper.
    Colliding(Colliding<Method>),
}

impl Stepper {
    /// The stepper for `settings` on `system`.
    pub fn new(settings: &IntegratorSettings, system: &ParticleSystem) -> Result<Self, SimError> {
        let method = Method::new(settings)?;
        Ok(if system.planes().is_empty() {
            Stepper::Plain(method)
        } else {
            let policy = match settings.collisions {
                CollisionPolicy::Rollback => Policy::Rollback,
                CollisionPolicy::Displace => Policy::Displace,
            };
            Stepper::Colliding(Colliding::new(method, policy))
        })
    }

    /// The method.
    pub fn method(&self) -> &Method {
        match self {
            Stepper::Plain(m) => m,
            Stepper::Colliding(c) => c.inner(),
        }
    }

    /// Whether the collision pass runs.
    pub fn collides(&self) -> bool {
        matches!(self, Stepper::Colliding(_))
    }

    /// Whether the next step would reuse the derivative the last one ended
    /// with (the adaptive methods' "first same as last" stage), which a
    /// checkpoint does not store.
    pub fn reuses_derivative(&self, system: &ParticleSystem) -> bool {
        match self.method() {
            Method::Dopri5(m) => m.reuses_derivative(system),
            Method::Dop853(m) => m.reuses_derivative(system),
            Method::Fixed(_) => false,
        }
    }

    /// Whether the method chooses its own internal steps (`rtol`, `atol`
    /// apply).
    pub fn is_adaptive(&self) -> bool {
        !matches!(self.method(), Method::Fixed(_))
    }
}

impl Integrator for Stepper {
    fn name(&self) -> &'static str {
        self.method().name()
    }

    fn order(&self) -> u32 {
        self.method().order()
    }

    fn step(&mut self, system: &mut ParticleSystem, dt: f64) -> Result<(), SimError> {
        match self {
            Stepper::Plain(m) => m.step(system, dt),
            Stepper::Colliding(c) => c.step(system, dt),
        }
    }

    fn save(&self, system: &ParticleSystem) -> Vec<f64> {
        match self {
            Stepper::Plain(m) => m.save(system),
            Stepper::Colliding(c) => c.save(system),
        }
    }

    fn restore(&mut self, system: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        match self {
            Stepper::Plain(m) => m.restore(system, saved),
            Stepper::Colliding(c) => c.restore(system, saved),
        }
    }
}
