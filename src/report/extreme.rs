//! Survival on the extreme scenes (`sim::scenes::stiff`): which
//! integrators get through each, at one step size per scene.
//!
//! # The scenes and their steps
//!
//! | scene | system | step | run |
//! |---|---|---|---|
//! | stiff chain | [`StiffChain::new`]`(20, 10⁶)`, undamped | `h ω_max = 0.6`, inside every explicit interval (≈ 9.5 µs) | 0.05 s |
//! | mass-ratio chain | [`StiffChain::mass_ratio`]`(20, 10⁶)`: 1 g and 1 t neighbours | 1 ms, about twice the symplectic limit `2/ω_max` of its light particles | 1 s |
//! | very stiff cloth | [`stiff::stiff_cloth`]`(10)`: cloth-10, springs ×1000 | 1 ms, far beyond every explicit limit | 0.5 s |
//! | nearly zero-length spring | [`stiff::near_zero_spring`] | 0.1 ms | 0.1 s |
//! | almost coincident particles | [`stiff::coincident_distance`] | 1 ms | 2 s |
//! | large dt | [`stiff::large_dt`]: `chain-20` | 10 ms, about 220× the RK4 limit | 1 s |
//!
//! `ω_max` is each scene's highest frequency at its initial state
//! ([`stiff::highest_frequency_of`]); the report prints `h ω_max` beside
//! every step. The adaptive methods take the step as their output
//! interval and choose their own internal steps (tolerance `rtol = 10⁻⁶`).
//!
//! # Survival
//!
//! Every run is wrapped in [`Guarded`] with an energy bound: none of these
//! scenes has an energy source (no motor, no time-dependent force), so the
//! total energy `E = T + V_g + V_e` may only fall. A method *survives* when
//! every step is accepted: the state stays finite and `E` never exceeds
//! `E₀ + 10 · max(|E₀|, T₀, V_e₀)`. The slack of ten times the energy
//! scale lets a stable symplectic method's bounded energy oscillation pass
//! (at `hω = 0.6` the highest mode's energy swings by a factor below 2)
//! while any instability — geometric growth by `|R(hλ)| > 1` per step —
//! crosses it within a few dozen steps. A failure is reported as the
//! runtime's typed error: [`SimError::BlowUp`] (non-finite or energy
//! growth, with the time and the worst particle), a singular force, a
//! linear solve or step-size underflow.

use phasespace_sim::integrate::{by_name, BlowUpCause, Guarded, Integrator};
use phasespace_sim::scenes::stiff::{self, StiffChain};
use phasespace_sim::{ParticleSystem, SimError};
use std::time::Instant;

/// One extreme scene at its step.
#[derive(Clone, Debug)]
pub struct Case {
    /// Short name (the table's row).
    pub name: &'static str,
    /// What it is.
    pub what: &'static str,
    /// The system at `t = 0`.
    pub system: ParticleSystem,
    /// The step (s); the output interval of adaptive methods.
    pub dt: f64,
    /// Simulated time (s).
    pub duration: f64,
    /// `h ω_max` at the initial state.
    pub h_omega: f64,
}

fn case(
    name: &'static str,
    what: &'static str,
    system: ParticleSystem,
    dt: Option<f64>,
    h_omega: Option<f64>,
    duration: f64,
) -> Case {
    let w = stiff::highest_frequency_of(&system);
    let dt = dt.unwrap_or_else(|| h_omega.unwrap_or(0.1) / w);
    Case {
        name,
        what,
        system,
        dt,
        duration,
        h_omega: dt * w,
    }
}

/// The six scenes (module docs), each run for `fraction` of its duration.
pub fn cases(fraction: f64) -> Result<Vec<Case>, SimError> {
    let mut cases = vec![
        case(
            "stiff chain",
            "20 springs of 10⁶ N/m, 1 g particles, undamped",
            StiffChain::new(20, 1e6).system()?,
            None,
            Some(0.6),
            0.05,
        ),
        case(
            "mass-ratio chain",
            "neighbours of 1 g and 1 t (ratio 10⁶), 10⁴ N/m",
            StiffChain::mass_ratio(20, 1e6).system()?,
            Some(1e-3),
            None,
            1.0,
        ),
        case(
            "very stiff cloth",
            "cloth-10 with every spring ×1000",
            stiff::stiff_cloth(10)?,
            Some(1e-3),
            None,
            0.5,
        ),
        case(
            "nearly zero-length spring",
            "rest length 1 µm, swinging through L = 0",
            stiff::near_zero_spring()?,
            Some(1e-4),
            None,
            0.1,
        ),
        case(
            "almost coincident particles",
            "1 nm apart, held by a distance constraint of 0.1 m",
            stiff::coincident_distance()?,
            Some(1e-3),
            None,
            2.0,
        ),
        {
            let (system, dt) = stiff::large_dt()?;
            case(
                "large dt",
                "chain-20 (10⁶ N/m, damped) at 10 ms",
                system,
                Some(dt),
                None,
                1.0,
            )
        },
    ];
    for c in &mut cases {
        c.duration *= fraction;
    }
    Ok(cases)
}

/// How one integrator did on one scene.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Every step accepted; the final energy over the initial scale.
    Survived {
        /// `(E_end − E₀) / scale`.
        energy_change: f64,
    },
    /// Refused by the guard or the runtime at `time`.
    Failed {
        /// Time at the start of the refused step (s).
        time: f64,
        /// The error, short ("blow-up: non-finite", "energy growth", …).
        what: String,
        /// The runtime's message.
        error: String,
    },
}

/// One cell of the table.
#[derive(Clone, Debug)]
pub struct Cell {
    /// The integrator.
    pub integrator: &'static str,
    /// What happened.
    pub outcome: Outcome,
    /// Wall time of the run (s).
    pub wall: f64,
    /// Force evaluations.
    pub evaluations: u64,
}

impl Cell {
    /// Whether the integrator survived.
    pub fn survived(&self) -> bool {
        matches!(self.outcome, Outcome::Survived { .. })
    }
}

/// The energy scale `max(|E₀|, T₀, V_e₀)` of a system (J).
pub fn energy_scale(sys: &ParticleSystem) -> f64 {
    let e = sys.energy();
    e.total().abs().max(e.kinetic).max(e.elastic).max(1e-300)
}

fn short(err: &SimError) -> String {
    match err {
        SimError::BlowUp {
            cause: BlowUpCause::NonFinite,
            ..
        } => "blow-up (non-finite)".into(),
        SimError::BlowUp {
            cause: BlowUpCause::EnergyGrowth { .. },
            ..
        } => "energy growth".into(),
        SimError::SingularForce { force, .. } => format!("singular {force}"),
        SimError::LinearSolve { .. } => "linear solve failed".into(),
        SimError::NewtonDivergence { .. } => "Newton diverged".into(),
        SimError::StepSizeUnderflow { .. } => "step-size underflow".into(),
        other => other.to_string(),
    }
}

/// Run `integrator` on `case` under the guard.
pub fn run(case: &Case, integrator: &'static str) -> Option<Cell> {
    let mut sys = case.system.clone();
    let scale = energy_scale(&sys);
    let mut guarded = Guarded::new(by_name(integrator)?).with_energy_bound(10.0 * scale);
    let e0 = sys.energy().total();
    let steps = ((case.duration / case.dt).round() as usize).max(1);
    sys.reset_evaluations();
    let started = Instant::now();
    let mut outcome = None;
    for _ in 0..steps {
        let t = sys.time();
        if let Err(e) = guarded.step(&mut sys, case.dt) {
            let time = match &e {
                SimError::BlowUp { time, .. } => *time,
                _ => t,
            };
            outcome = Some(Outcome::Failed {
                time,
                what: short(&e),
                error: e.to_string(),
            });
            break;
        }
    }
    let wall = started.elapsed().as_secs_f64();
    let outcome = outcome.unwrap_or_else(|| Outcome::Survived {
        energy_change: (sys.energy().total() - e0) / scale,
    });
    Some(Cell {
        integrator,
        outcome,
        wall,
        evaluations: sys.evaluations(),
    })
}

/// Every integrator on `case`, in the order of `names`.
pub fn row(case: &Case, names: &[&'static str]) -> Vec<Cell> {
    names.iter().filter_map(|n| run(case, n)).collect()
}
