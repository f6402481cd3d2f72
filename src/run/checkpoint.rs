//! Checkpoints: the full state of a run, written so that resuming it gives
//! a result bit-identical to the run that was not interrupted.
//!
//! Every `f64` that the continuation depends on — positions, velocities,
//! the clock, the step, the integrator's memory, the initial energy the
//! drift is measured against — is stored as the hexadecimal bit pattern of
//! its IEEE 754 representation ([`Exact`]), so it reads back to the same
//! bits by construction, whatever the text formatting of floats (NaN
//! markers included). The scene (with any command-line overrides applied)
//! is embedded, so a checkpoint is all `phasespace run --resume` needs.
//!
//! The integrator's memory is what the runtime's
//! [`Integrator::save`](phasespace_sim::integrate::Integrator::save) hands
//! out and [`Integrator::restore`](phasespace_sim::integrate::Integrator::restore)
//! takes back: velocity Verlet's cached acceleration (evaluated at the
//! *predicted* velocity, which a fresh evaluation would not reproduce),
//! the adaptive methods' next step, previous error and rejection flag,
//! the implicit methods' warm start `Δv` and their solver's strategy
//! memory. Stateless methods store nothing. Every method in
//! `integrate::NAMES` resumes bit-identically (tested for each, with and
//! without collisions, and for Verlet on a damped scene).
//!
//! What is *not* stored because it is re-derived exactly: the forces of the
//! first evaluation after resuming (a first-same-as-last method evaluates
//! the derivative at the committed state, which is the value it would have
//! reused), controlled particles' positions (functions of time).

use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// An `f64` written as the 16 hex digits of its bit pattern.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Exact(pub f64);

impl From<Exact> for String {
    fn from(e: Exact) -> String {
        format!("{:016x}", e.0.to_bits())
    }
}

impl TryFrom<String> for Exact {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        u64::from_str_radix(&s, 16)
            .map(|b| Exact(f64::from_bits(b)))
            .map_err(|e| format!("`{s}` is not a 16-digit hex float bit pattern: {e}"))
    }
}

/// Format of checkpoint files written by this version (2: the integrator's
/// memory as a list; 1 stored only an adaptive step size).
pub const VERSION: u32 = 2;

/// Everything needed to continue a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// [`VERSION`].
    pub version: u32,
    /// The scene, with the run's integrator, step and duration.
    pub scene: Scene,
    /// Steps taken so far.
    pub step: u64,
    /// Steps of the whole run.
    pub steps: u64,
    /// The clock (s), for reading; [`time`](Self::time) is exact.
    pub time_s: f64,
    /// The clock, exact.
    pub time: Exact,
    /// The step (s), exact.
    pub dt: Exact,
    /// The integrator's memory ([`Integrator::save`](phasespace_sim::integrate::Integrator::save)), exact.
    pub memory: Vec<Exact>,
    /// Energy at `t = 0` (J), exact.
    pub initial_energy: Exact,
    /// Force evaluations so far.
    pub evaluations: u64,
    /// Wall time so far (s).
    pub wall_seconds: f64,
    /// The phase-space state `[x₁, v₁, x₂, v₂, …]`, exact.
    pub state: Vec<Exact>,
}

impl Checkpoint {
    /// The integrator's memory as numbers.
    pub fn memory(&self) -> Vec<f64> {
        self.memory.iter().map(|e| e.0).collect()
    }

    /// The state as numbers.
    pub fn state(&self) -> Vec<f64> {
        self.state.iter().map(|e| e.0).collect()
    }

    /// Write to `path` (RON).
    pub fn save(&self, path: &Path) -> Result<(), String> {
        let config = ron::ser::PrettyConfig::new().depth_limit(1);
        let text = ron::ser::to_string_pretty(self, config).map_err(|e| e.to_string())?;
        std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Read from `path`; errors name the file and position.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let c: Checkpoint = ron::from_str(&text).map_err(|e| {
            format!(
                "{}:{}:{}: {} (expected a checkpoint written by `phasespace run --checkpoint-every`)",
                path.display(),
                e.position.line,
                e.position.col,
                e.code
            )
        })?;
        if c.version != VERSION {
            return Err(format!(
                "{}: checkpoint format {} (expected {VERSION})",
                path.display(),
                c.version
            ));
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_round_trips_every_bit() {
        for x in [
            0.1,
            -0.0,
            f64::MIN_POSITIVE / 3.0,
            1e308,
            -1.0 / 3.0,
            f64::NAN,
        ] {
            let s: String = Exact(x).into();
            assert_eq!(Exact::try_from(s).unwrap().0.to_bits(), x.to_bits());
        }
    }
}
