//! What the checks report when a derivative, a fused evaluation or a force
//! disagrees with its reference, and why a check could not run.

use super::sample::Degeneracy;
use crate::{SimError, Vec3};
use std::fmt;
use thiserror::Error;

/// The state a check ran at: positions and velocities of the constraint's
/// (or the system's) particles, the time and the parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct StateDump {
    /// Positions, one per particle.
    pub x: Vec<Vec3>,
    /// Velocities, one per particle.
    pub v: Vec<Vec3>,
    /// The time.
    pub t: f64,
    /// The parameters by name.
    pub parameters: Vec<(&'static str, f64)>,
    /// The state's index among those drawn and its configuration, when it
    /// was drawn by a [`Checker`](super::Checker).
    pub drawn: Option<(usize, Option<Degeneracy>)>,
}

impl fmt::Display for StateDump {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let list = |v: &[Vec3]| {
            v.iter()
                .map(|p| format!("({:?}, {:?}, {:?})", p.x, p.y, p.z))
                .collect::<Vec<_>>()
                .join(", ")
        };
        match self.drawn {
            Some((i, Some(kind))) => writeln!(f, "  state {i} ({kind}):")?,
            Some((i, None)) => writeln!(f, "  state {i}:")?,
            None => writeln!(f, "  state:")?,
        }
        writeln!(f, "    x = [{}]", list(&self.x))?;
        writeln!(f, "    v = [{}]", list(&self.v))?;
        write!(f, "    t = {:?}", self.t)?;
        for (name, value) in &self.parameters {
            write!(f, ", {name} = {value:?}")?;
        }
        Ok(())
    }
}

/// One entry that disagrees with its reference.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch {
    /// The constraint's or force's name.
    pub owner: &'static str,
    /// The entry, for example `J[0][2].y` (component 0, particle slot 2,
    /// axis y), `H[0][1][2].xz`, `Ċ[0]`, `∂Ċ/∂x[0][1].z`, `f[3].x`.
    pub entry: String,
    /// The value the code under test gave.
    pub value: f64,
    /// What it was compared with ("central differences of C", "eval", "the law").
    pub reference: &'static str,
    /// The reference value.
    pub expected: f64,
    /// The largest difference accepted.
    pub tolerance: f64,
    /// For a finite-difference reference, the smallest step used and the
    /// bound on the reference's own error.
    pub step: Option<(f64, f64)>,
    /// Where.
    pub state: StateDump,
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "`{}`: {} = {:e}, against {:e} from {} (difference {:.3e} > tolerance {:.3e}",
            self.owner,
            self.entry,
            self.value,
            self.expected,
            self.reference,
            (self.value - self.expected).abs(),
            self.tolerance,
        )?;
        if let Some((h, e)) = self.step {
            write!(f, "; step {h:.3e}, reference error ≤ {e:.3e}")?;
        }
        write!(f, ")\n{}", self.state)
    }
}

/// Why a check failed.
#[derive(Clone, Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum CheckError {
    /// An entry disagrees with its reference.
    #[error("{0}")]
    Mismatch(Box<Mismatch>),
    /// Too few of the drawn states could be compared: the others were
    /// singular (a non-finite value) or no step resolved a derivative
    /// (a kink or branch switch inside every stencil).
    #[error(
        "`{owner}`: only {checked} of {drawn} states could be checked ({singular} singular, \
         {unresolved} unresolved by finite differences, {filtered} excluded by the filter); \
         at least {needed} are needed"
    )]
    TooFewStates {
        /// The constraint's or force's name.
        owner: &'static str,
        /// States drawn.
        drawn: usize,
        /// States compared.
        checked: usize,
        /// States where the code gave a non-finite value.
        singular: usize,
        /// States where some derivative did not converge.
        unresolved: usize,
        /// States the user's filter excluded.
        filtered: usize,
        /// The least number of states compared that the check accepts.
        needed: usize,
    },
    /// The state given does not fit the force: lengths differ, or a
    /// position or velocity is not finite.
    #[error("state: {0}")]
    State(String),
    /// The force refused itself or its particles (the runtime's own error).
    #[error(transparent)]
    Force(#[from] SimError),
}

impl From<Mismatch> for CheckError {
    fn from(m: Mismatch) -> Self {
        CheckError::Mismatch(Box::new(m))
    }
}

impl From<Box<Mismatch>> for CheckError {
    fn from(m: Box<Mismatch>) -> Self {
        CheckError::Mismatch(m)
    }
}
