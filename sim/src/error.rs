//! Typed errors. Each variant names the culprit: the particle, the force and
//! its parameter, the step, the time.

use crate::Vec3;
use thiserror::Error;

/// Everything the runtime refuses, and why.
#[derive(Clone, Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// A particle's mass is zero, negative or not finite.
    #[error("particle {particle}: mass must be positive and finite, got {mass}")]
    InvalidMass {
        /// The particle's index (the index it would have had, when adding).
        particle: usize,
        /// The offending mass (kg).
        mass: f64,
    },
    /// A position or velocity is not finite.
    #[error("particle {particle}: {quantity} must be finite, got {value:?}")]
    NonFiniteState {
        /// The particle's index.
        particle: usize,
        /// "position" or "velocity".
        quantity: &'static str,
        /// The offending vector.
        value: [f64; 3],
    },
    /// A parameter of a force, controller or collider is out of its domain.
    #[error("{owner}: {parameter} must be {expected}, got {value}")]
    InvalidParameter {
        /// The object owning the parameter ("spring", "gravity", …).
        owner: &'static str,
        /// The parameter's name.
        parameter: &'static str,
        /// What the domain is ("finite", "≥ 0", …).
        expected: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A force or controller refers to a particle that does not exist.
    #[error("{owner}: particle index {index} is out of range (the system has {len} particles)")]
    ParticleOutOfRange {
        /// The object holding the index.
        owner: &'static str,
        /// The offending index.
        index: usize,
        /// Number of particles in the system.
        len: usize,
    },
    /// A step size that is not positive and finite.
    #[error("step size must be positive and finite, got {dt}")]
    InvalidStep {
        /// The offending step size (s).
        dt: f64,
    },
    /// A state vector of the wrong length was passed to the phase-space view.
    #[error("state vector has length {found}, expected {expected} (6 per particle)")]
    StateLength {
        /// 6 × particles.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// A force produced a non-finite value (a singular point of its law, or
    /// overflow). The evaluation is refused; the state is untouched.
    #[error("force `{force}` on particles {particles:?} is not finite at t = {time}")]
    SingularForce {
        /// The force's kind (for generated forces, the behaviour function's name).
        force: &'static str,
        /// The particles it acts on (empty for global forces).
        particles: Vec<usize>,
        /// The time of the evaluation (s).
        time: f64,
    },
    /// A step produced a non-finite state and was refused; the system keeps
    /// its last finite state.
    #[error(
        "{integrator}: step from t = {time} refused, particle {particle} would become non-finite"
    )]
    NonFiniteStep {
        /// The integrator's name.
        integrator: &'static str,
        /// The time at the start of the refused step (s).
        time: f64,
        /// The first particle whose state became non-finite.
        particle: usize,
    },
    /// An adaptive integrator could not meet its tolerance with a step above
    /// its minimum.
    #[error("{integrator}: step size underflow at t = {time} (h = {h})")]
    StepSizeUnderflow {
        /// The integrator's name.
        integrator: &'static str,
        /// Where it got stuck (s).
        time: f64,
        /// The last step size tried (s).
        h: f64,
    },
    /// A plane collider's normal is zero-length or not finite, so it
    /// defines no plane.
    #[error("plane collider: normal must be finite and non-zero, got {normal:?}")]
    InvalidPlaneNormal {
        /// The offending normal.
        normal: [f64; 3],
    },
    /// A plane index that names no plane of the system.
    #[error("plane index {index} is out of range (the system has {len} planes)")]
    PlaneOutOfRange {
        /// The offending index.
        index: usize,
        /// Number of planes in the system.
        len: usize,
    },
    // ----- implicit integration and blow-up detection (issue 6) -----
    /// A guarded step blew up ([`Guarded`](crate::integrate::Guarded)): its
    /// state became non-finite or its energy grew past the user's bound.
    /// The step is refused and the system keeps its last good state.
    #[error("{integrator}: step from t = {time} refused, {cause} (worst particle {particle})")]
    BlowUp {
        /// The guarded integrator's name.
        integrator: &'static str,
        /// The time at the start of the refused step (s).
        time: f64,
        /// The worst particle: the one whose energy grew most in the
        /// refused step (non-finite: in the last accepted step).
        particle: usize,
        /// What was detected.
        cause: BlowUpCause,
    },
    /// The linear solve of an implicit step did not reach its tolerance.
    #[error("{integrator}: linear solve at t = {time} stopped after {iterations} iterations with relative residual {residual:e}")]
    LinearSolve {
        /// The integrator's name.
        integrator: &'static str,
        /// The time at the start of the step (s).
        time: f64,
        /// Iterations done.
        iterations: usize,
        /// Relative residual reached (non-finite on breakdown).
        residual: f64,
    },
    /// The Newton iteration of an implicit step did not converge.
    #[error("{integrator}: Newton iteration at t = {time} did not converge in {iterations} iterations (last relative update {update:e})")]
    NewtonDivergence {
        /// The integrator's name.
        integrator: &'static str,
        /// The time at the start of the step (s).
        time: f64,
        /// Iterations done.
        iterations: usize,
        /// The last relative update `|δ| / |Δv|`.
        update: f64,
    },
    /// Saved integrator memory ([`Integrator::save`](crate::integrate::Integrator::save))
    /// that does not fit the integrator or system it is restored into.
    #[error("{integrator}: saved memory of {found} numbers does not fit (expected {expected})")]
    IntegratorMemory {
        /// The integrator's name.
        integrator: &'static str,
        /// What it expected.
        expected: &'static str,
        /// How many numbers it was given.
        found: usize,
    },
}

/// What blow-up detection found (see [`SimError::BlowUp`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BlowUpCause {
    /// The state became non-finite.
    NonFinite,
    /// The total energy grew past `reference + bound`.
    EnergyGrowth {
        /// The energy the step would have reached (J).
        energy: f64,
        /// The energy at the start of the guarded run (J).
        reference: f64,
        /// The allowed growth (J).
        bound: f64,
    },
}

impl std::fmt::Display for BlowUpCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NonFinite => write!(f, "the state became non-finite"),
            Self::EnergyGrowth {
                energy,
                reference,
                bound,
            } => write!(
                f,
                "energy {energy} J grew past {reference} J + bound {bound} J"
            ),
        }
    }
}

/// Require a finite value.
pub(crate) fn check_finite(
    owner: &'static str,
    parameter: &'static str,
    value: f64,
) -> Result<(), SimError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(SimError::InvalidParameter {
            owner,
            parameter,
            expected: "finite",
            value,
        })
    }
}

/// Require a finite value `≥ 0`.
pub(crate) fn check_non_negative(
    owner: &'static str,
    parameter: &'static str,
    value: f64,
) -> Result<(), SimError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SimError::InvalidParameter {
            owner,
            parameter,
            expected: "finite and ≥ 0",
            value,
        })
    }
}

/// Require every component finite.
pub(crate) fn check_vector(
    owner: &'static str,
    parameter: &'static str,
    v: &Vec3,
) -> Result<(), SimError> {
    match v.iter().find(|e| !e.is_finite()) {
        None => Ok(()),
        Some(&value) => Err(SimError::InvalidParameter {
            owner,
            parameter,
            expected: "finite in every component",
            value,
        }),
    }
}
