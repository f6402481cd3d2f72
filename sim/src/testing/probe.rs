//! One force at one state, without a particle system.
//!
//! [`force_at`] evaluates a [`Force`] the way a
//! [`ParticleSystem`](crate::ParticleSystem) does, through its group path
//! ([`Force::prepare`], then [`Force::apply_all`] on a group of one), into
//! zeroed accumulators: the result is the force on every particle.

use super::error::CheckError;
use crate::force::{Force, ForceContext};
use crate::{SimError, Vec3};

/// A state of a whole system: positions, velocities, masses and the time.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// Positions (m).
    pub x: Vec<Vec3>,
    /// Velocities (m/s).
    pub v: Vec<Vec3>,
    /// Masses (kg).
    pub mass: Vec<f64>,
    /// The time (s).
    pub t: f64,
}

impl State {
    /// Positions and velocities at time `t`, every mass 1 kg.
    pub fn new(x: Vec<Vec3>, v: Vec<Vec3>, t: f64) -> Self {
        let mass = vec![1.0; x.len()];
        Self { x, v, mass, t }
    }

    /// The same state with these masses.
    pub fn with_mass(mut self, mass: Vec<f64>) -> Self {
        self.mass = mass;
        self
    }
}

/// The force `force` exerts on each particle at positions `x`, velocities
/// `v` and time `t`, every mass 1 kg (see [`force_at_state`] for others).
///
/// ```
/// use phasespace_sim::{testing::force_at, DampedSpring, Vec3};
///
/// // Stretched by 0.5 along x: f_a = −ks (|l| − r) l̂ = (−5, 0, 0).
/// let spring = DampedSpring::new(0, 1, 1.0, 10.0, 0.0);
/// let x = [Vec3::zeros(), Vec3::new(-1.5, 0.0, 0.0)];
/// let f = force_at(&spring, &x, &[Vec3::zeros(); 2], 0.0)?;
/// assert!((f[0] - Vec3::new(-5.0, 0.0, 0.0)).norm() < 1e-12);
/// assert!((f[1] + f[0]).norm() == 0.0);
/// # Ok::<(), phasespace_sim::testing::CheckError>(())
/// ```
///
/// # Errors
///
/// [`CheckError::State`] when `x` and `v` differ in length or hold a
/// non-finite value; [`CheckError::Force`] when the force refuses its
/// parameters or names a particle past the end.
pub fn force_at<F: Force>(
    force: &F,
    x: &[Vec3],
    v: &[Vec3],
    t: f64,
) -> Result<Vec<Vec3>, CheckError> {
    force_at_state(force, &State::new(x.to_vec(), v.to_vec(), t))
}

/// [`force_at`] at a whole [`State`], masses included (gravity reads them).
///
/// # Errors
///
/// As [`force_at`], and [`CheckError::State`] for a mass that is not
/// positive and finite or a mass list of the wrong length.
pub fn force_at_state<F: Force>(force: &F, state: &State) -> Result<Vec<Vec3>, CheckError> {
    let n = state.x.len();
    if state.v.len() != n || state.mass.len() != n {
        return Err(CheckError::State(format!(
            "{} positions, {} velocities and {} masses: they must be as many",
            n,
            state.v.len(),
            state.mass.len()
        )));
    }
    for (i, (x, v)) in state.x.iter().zip(&state.v).enumerate() {
        if !x.iter().all(|e| e.is_finite()) {
            return Err(CheckError::State(format!(
                "position {i} is not finite: {x:?}"
            )));
        }
        if !v.iter().all(|e| e.is_finite()) {
            return Err(CheckError::State(format!(
                "velocity {i} is not finite: {v:?}"
            )));
        }
    }
    if let Some((i, m)) = state
        .mass
        .iter()
        .enumerate()
        .find(|(_, m)| !(m.is_finite() && **m > 0.0))
    {
        return Err(CheckError::State(format!(
            "mass {i} must be positive and finite, got {m}"
        )));
    }
    if !state.t.is_finite() {
        return Err(CheckError::State(format!(
            "time must be finite, got {}",
            state.t
        )));
    }
    force.validate()?;
    if let Some(&index) = force.particles().iter().find(|&&p| p >= n) {
        return Err(SimError::ParticleOutOfRange {
            owner: force.kind(),
            index,
            len: n,
        }
        .into());
    }
    let group = std::slice::from_ref(force);
    let mut cache = F::Cache::default();
    F::prepare(group, &mut cache);
    let ctx = ForceContext {
        x: &state.x,
        v: &state.v,
        mass: &state.mass,
        t: state.t,
    };
    let mut f = vec![Vec3::zeros(); n];
    F::apply_all(group, &mut cache, &ctx, &mut f);
    Ok(f)
}
