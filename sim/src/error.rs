//! Typed errors. Each variant names the culprit: the particle, the force and
//! its parameter, the step, the time.

use crate::Vec3;
use thiserror::Error;

/// Everything the runtime refuses, and why.
#[derive(Clone, Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// A particle's mass is zero, negative, not finite, or so small that
    /// its inverse `1/m` is not finite (below `1/f64::MAX ≈ 5.6e-309` kg:
    /// the smaller half of the subnormals).
    #[error("particle {particle}: mass must be positive, finite and at least {min:e} kg (so that 1/mass is finite), got {mass:e}", min = MIN_MASS)]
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
    #[error("force `{force}` on particles {particles:?} is not finite at t = {} s{detail}", Secs(*.time))]
    SingularForce {
        /// The force's kind (for generated forces, the behaviour function's name).
        force: &'static str,
        /// The particles it acts on: for a pair force, the two particles
        /// of the first non-finite pair; empty for a global force.
        particles: Vec<usize>,
        /// The time of the evaluation (s).
        time: f64,
        /// What is known of the cause.
        detail: Singularity,
    },
    /// The pair search of a spatial force would test more candidate pairs
    /// than its budget: particles piled up within one cutoff of each other
    /// (the search costs `m²/2` tests for `m` particles in one cell).
    #[error("{force}: the spatial grid would test {tests} candidate pairs at t = {} s, over its budget of {budget}; its most crowded cell holds {occupancy} particles within one cutoff ({cutoff:e} m) of each other: spread the particles or shorten the cutoff", Secs(*.time))]
    CrowdedGrid {
        /// The spatial force's kind.
        force: &'static str,
        /// Candidate pairs the search would test.
        tests: u64,
        /// The budget (see [`spatial::PAIR_TESTS_PER_PARTICLE`](crate::spatial::PAIR_TESTS_PER_PARTICLE)).
        budget: u64,
        /// Particles in the most crowded cell.
        occupancy: usize,
        /// The cutoff, the cell size (m).
        cutoff: f64,
        /// The time of the evaluation (s).
        time: f64,
    },
    /// A force's particle list names one particle twice (a spring from a
    /// particle to itself, a distance on `[1, 1]`).
    #[error("{force}: particle {particle} is listed twice; a force acts on distinct particles")]
    RepeatedParticle {
        /// The force's kind.
        force: &'static str,
        /// The particle listed twice.
        particle: usize,
    },
    /// A particle already under a controller was given another one.
    #[error("particle {particle} is already controlled by a {existing} controller; it cannot also take a {controller} controller (release it first)")]
    AlreadyControlled {
        /// The particle.
        particle: usize,
        /// The kind of the controller it has.
        existing: &'static str,
        /// The kind of the controller refused.
        controller: &'static str,
    },
    /// A step produced a non-finite state and was refused; the system keeps
    /// its last finite state.
    #[error(
        "{integrator}: blow-up: step from t = {} s refused, particle {particle} would become non-finite", Secs(*.time)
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
    #[error("{integrator}: step size underflow at t = {} s (h = {h:e} s)", Secs(*.time))]
    StepSizeUnderflow {
        /// The integrator's name.
        integrator: &'static str,
        /// Where it got stuck (s).
        time: f64,
        /// The last step size tried (s).
        h: f64,
    },
    /// An adaptive step fell below the round-off floor of the state: on
    /// the component that limits it, the step's change is at the level of
    /// the rounding of that component, so no smaller step can meet the
    /// tolerance (Hairer's codes and scipy stop here too). The system keeps
    /// its last accepted state.
    #[error("{integrator}: step size h = {h:e} s at t = {} s is below the round-off floor of the state (limited by component {component}: particle {}, {}); the tolerances cannot be met in double precision, loosen rtol/atol", Secs(*.time), .component / 6, component_name(*.component))]
    StepBelowRoundoff {
        /// The integrator's name.
        integrator: &'static str,
        /// Where it stopped: the last accepted time (s).
        time: f64,
        /// The step size it would have had to take (s).
        h: f64,
        /// The phase-space component whose error limits the step (particle
        /// `component / 6`; `x, y, z, vx, vy, vz` by `component % 6`).
        component: usize,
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
    #[error("{integrator}: blow-up: step from t = {} s refused, {cause} (worst particle {particle})", Secs(*.time))]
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
    #[error("{integrator}: linear solve at t = {} s stopped after {iterations} iterations with relative residual {residual:e}", Secs(*.time))]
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
    #[error("{integrator}: Newton iteration at t = {} s did not converge in {iterations} iterations (last relative update {update:e})", Secs(*.time))]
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

/// The smallest mass accepted (kg): the smallest positive `m` whose
/// inverse `1/m` is finite, `1/f64::MAX` rounded up.
pub const MIN_MASS: f64 = 5.56268464626801e-309;

/// What is known of why a force was not finite (see
/// [`SimError::SingularForce`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Singularity {
    /// Nothing more than that the force is not finite.
    Unknown,
    /// A pair law at the given distance of its two particles (m).
    Pair {
        /// `|x_a − x_b|` (m).
        distance: f64,
    },
    /// A quantity of the force's behaviour function: `"C"`, `"J"` (its
    /// Jacobian), `"Ċ"`, or of its second derivatives `"H"` and `"∂Ċ/∂x"`.
    Quantity(&'static str),
    /// Not a singularity: the pair search refused a crowded grid (turned
    /// into [`SimError::CrowdedGrid`] by the system).
    Crowded {
        /// Candidate pairs the search would test.
        tests: u64,
        /// The budget.
        budget: u64,
        /// Particles in the most crowded cell.
        occupancy: usize,
        /// The cutoff (m).
        cutoff: f64,
    },
    /// The inputs of the force are finite but so large (beyond `2⁵⁰⁰`)
    /// that the force overflowed: the state is blowing up, not at a
    /// singular point of the law.
    Overflow {
        /// The largest `|xᵢ|` or `|vᵢ|` component among the force's
        /// particles.
        magnitude: f64,
    },
}

impl std::fmt::Display for Singularity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Unknown => Ok(()),
            Self::Pair { distance } => write!(f, " (the pair is {distance:e} m apart)"),
            Self::Quantity(q) => write!(f, " ({q} is not finite)"),
            Self::Crowded { tests, budget, .. } => {
                write!(
                    f,
                    " (the pair search refused {tests} tests, budget {budget})"
                )
            }
            Self::Overflow { magnitude } => write!(
                f,
                ": blow-up, the state reached {magnitude:e} and the force overflowed"
            ),
        }
    }
}

/// A time in seconds shown in messages: rounded to 10 significant digits,
/// then printed in the shortest form (`7.2`, not `7.19999999999999`).
#[derive(Clone, Copy, Debug)]
pub struct Secs(pub f64);

impl std::fmt::Display for Secs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = self.0;
        if !t.is_finite() || t == 0.0 {
            return write!(f, "{t}");
        }
        let rounded: f64 = format!("{t:.9e}").parse().unwrap_or(t);
        let a = rounded.abs();
        if (1e-4..1e9).contains(&a) {
            write!(f, "{rounded}")
        } else {
            write!(f, "{rounded:e}")
        }
    }
}

/// `"x"`, `"vy"`, … for a phase-space component.
fn component_name(component: usize) -> &'static str {
    ["x", "y", "z", "vx", "vy", "vz"][component % 6]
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
