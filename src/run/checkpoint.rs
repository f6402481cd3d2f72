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
//! # Integrity
//!
//! A checkpoint is refused unless it is exactly what a run wrote:
//!
//! - its last field, `checksum`, is the 64-bit FNV-1a hash of the file's
//!   bytes before that field (so any changed byte is detected: each step of
//!   FNV-1a is a bijection of its state, and a changed byte changes the
//!   state it enters);
//! - `scene_identity` is the FNV-1a hash of the scene's elements (its
//!   particles, forces, planes, in canonical RON): `run SCENE --resume FILE`
//!   is refused unless SCENE has the same elements;
//! - every exact number has exactly 16 hex digits; `t = time` is finite and
//!   `≥ 0`, `dt` is finite, `> 0` and the scene's step; `0 < steps`,
//!   `step ≤ steps`, and `steps` is the scene's step count; the state has
//!   `6n` finite numbers for the scene's `n` particles; the integrator's
//!   memory is finite but for the "none" (NaN) of an adaptive method's
//!   step before its first step or of an implicit method's solver strategy,
//!   and an adaptive method's next step is finite and `> 0` after step 0.
//!
//! # Counters
//!
//! The adaptive methods reuse the derivative at the end of a step as the
//! first stage of the next ("first same as last"); that derivative is not
//! stored, so the resumed process evaluates it once more. `reused_derivative`
//! records whether the uninterrupted run would have reused it, and the
//! resumed run does not count that one evaluation: the evaluation counter
//! of a resumed run is the uninterrupted run's.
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
        let digits = s.chars().count();
        if digits != 16 || !s.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(format!(
                "`{s}` is not a float bit pattern: expected exactly 16 hex digits, found {digits} characters{}",
                if s.bytes().all(|b| b.is_ascii_hexdigit()) { "" } else { " (not all hex digits)" }
            ));
        }
        u64::from_str_radix(&s, 16)
            .map(|b| Exact(f64::from_bits(b)))
            .map_err(|e| format!("`{s}` is not a 16-digit hex float bit pattern: {e}"))
    }
}

/// Format of checkpoint files written by this version (3: a checksum, the
/// scene's identity and the derivative-reuse flag; 2 had none of them; 1
/// stored only an adaptive step size).
pub const VERSION: u32 = 3;

/// The 64-bit FNV-1a hash of `bytes`.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The identity of a scene: the FNV-1a hash of its elements in canonical
/// RON, as 16 hex digits. Run settings (integrator, step, duration, name)
/// are not part of it.
pub fn scene_identity(scene: &Scene) -> String {
    let text = ron::to_string(&scene.elements).unwrap_or_default();
    format!("{:016x}", fnv1a(text.as_bytes()))
}

/// Everything needed to continue a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Checkpoint {
    /// [`VERSION`].
    pub version: u32,
    /// The scene, with the run's integrator, step and duration.
    pub scene: Scene,
    /// [`scene_identity`] of the scene.
    pub scene_identity: String,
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
    /// Whether the uninterrupted run would reuse the last derivative as
    /// the next step's first stage (see the module docs).
    pub reused_derivative: bool,
    /// Energy at `t = 0` (J), exact.
    pub initial_energy: Exact,
    /// Force evaluations so far.
    pub evaluations: u64,
    /// Wall time so far (s).
    pub wall_seconds: f64,
    /// The phase-space state `[x₁, v₁, x₂, v₂, …]`, exact.
    pub state: Vec<Exact>,
    /// FNV-1a hash of the file's bytes before this field, 16 hex digits
    /// (written by [`to_text`](Self::to_text)).
    pub checksum: String,
}

/// Where the checksum field starts in a checkpoint's text: the last line
/// that starts (after indentation) with `checksum:`.
fn checksum_offset(text: &str) -> Option<usize> {
    let mut found = None;
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        if line.trim_start().starts_with("checksum:") {
            found = Some(offset + (line.len() - line.trim_start().len()));
        }
        offset += line.len();
    }
    found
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

    /// The file's text (RON), with [`checksum`](Self::checksum) set to the
    /// hash of the text before it.
    pub fn to_text(&self) -> Result<String, String> {
        let mut c = self.clone();
        c.checksum = "0000000000000000".into();
        let config = ron::ser::PrettyConfig::new().depth_limit(1);
        let text = ron::ser::to_string_pretty(&c, config).map_err(|e| e.to_string())?;
        let at = checksum_offset(&text).ok_or("the checksum field was not written")?;
        let sum = format!("{:016x}", fnv1a(&text.as_bytes()[..at]));
        let placeholder = "checksum: \"0000000000000000\"";
        if !text[at..].starts_with(placeholder) {
            return Err("the checksum field was not written as expected".into());
        }
        Ok(format!(
            "{}checksum: \"{sum}\"{}\n",
            &text[..at],
            &text[at + placeholder.len()..]
        ))
    }

    /// Write to `path` (RON) through a temporary file renamed into place,
    /// so a failed write leaves no partial checkpoint.
    pub fn save(&self, path: &Path) -> Result<(), String> {
        let text = self.to_text()?;
        super::atomic::write(path, text.as_bytes())
    }

    /// Parse a checkpoint's text and check its checksum and every value
    /// that needs no scene to be built ([`check`](Self::check)); `file`
    /// names it in errors.
    pub fn from_text(text: &str, file: &Path) -> Result<Self, String> {
        let f = file.display();
        let c: Checkpoint = ron::from_str(text).map_err(|e| {
            format!(
                "{f}:{}:{}: {} (expected a checkpoint written by `phasespace run --checkpoint-every`)",
                e.position.line, e.position.col, e.code
            )
        })?;
        if c.version != VERSION {
            return Err(format!(
                "{f}: checkpoint format {} (expected {VERSION})",
                c.version
            ));
        }
        let at = checksum_offset(text).ok_or_else(|| format!("{f}: no checksum field"))?;
        let sum = format!("{:016x}", fnv1a(&text.as_bytes()[..at]));
        if c.checksum != sum {
            return Err(format!(
                "{f}: checksum {} does not match the content (hash {sum}): the file is corrupt or was edited",
                c.checksum
            ));
        }
        c.check().map_err(|e| format!("{f}: {e}"))?;
        Ok(c)
    }

    /// Read from `path`; errors name the file and position.
    pub fn load(path: &Path) -> Result<Self, String> {
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let text = std::str::from_utf8(&bytes).map_err(|e| {
            format!(
                "{}: not UTF-8 text at byte {} (expected a checkpoint)",
                path.display(),
                e.valid_up_to()
            )
        })?;
        Self::from_text(text, path)
    }

    /// Check every value that needs no built system: identity, clock, step,
    /// counts (see the module docs). [`check_against`](Self::check_against)
    /// checks the rest once the scene is built.
    pub fn check(&self) -> Result<(), String> {
        let identity = scene_identity(&self.scene);
        if self.scene_identity != identity {
            return Err(format!(
                "scene_identity {} is not the embedded scene's ({identity})",
                self.scene_identity
            ));
        }
        let t = self.time.0;
        if !(t.is_finite() && t >= 0.0) {
            return Err(format!("time = {t}: expected a finite time ≥ 0 (s)"));
        }
        if self.time_s.to_bits() != t.to_bits() {
            return Err(format!(
                "time_s = {} differs from the exact time {t}",
                self.time_s
            ));
        }
        let dt = self.dt.0;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(format!("dt = {dt}: expected a finite step > 0 (s)"));
        }
        if dt.to_bits() != self.scene.integrator.dt.to_bits() {
            return Err(format!(
                "dt = {dt} differs from the embedded scene's step {}",
                self.scene.integrator.dt
            ));
        }
        if self.steps == 0 {
            return Err("steps = 0: a run has at least one step".into());
        }
        if self.step > self.steps {
            return Err(format!(
                "step = {} exceeds the run's {} steps",
                self.step, self.steps
            ));
        }
        let expected = super::step_count(&self.scene).map_err(|e| e.to_string())?;
        if self.steps != expected {
            return Err(format!(
                "steps = {} but the embedded scene's duration and step give {expected}",
                self.steps
            ));
        }
        if !(self.wall_seconds.is_finite() && self.wall_seconds >= 0.0) {
            return Err(format!(
                "wall_seconds = {}: expected a finite time ≥ 0",
                self.wall_seconds
            ));
        }
        if self.initial_energy.0.is_nan() {
            return Err("initial_energy is NaN".into());
        }
        if let Some((i, v)) = self
            .state
            .iter()
            .enumerate()
            .find(|(_, v)| !v.0.is_finite())
        {
            return Err(format!("state[{i}] = {} is not finite", v.0));
        }
        let name = self.scene.integrator.name.as_str();
        let adaptive = matches!(name, "dopri5" | "dop853");
        // NaN in the first place is "none": an adaptive method's step before
        // its first step, an implicit method's unobserved solver strategy.
        let none_allowed =
            (adaptive && self.step == 0) || matches!(name, "backward-euler" | "implicit-midpoint");
        if let Some((i, v)) = self
            .memory
            .iter()
            .enumerate()
            .find(|(i, v)| !(v.0.is_finite() || none_allowed && *i == 0 && v.0.is_nan()))
        {
            return Err(format!("memory[{i}] = {} is not finite", v.0));
        }
        if adaptive && self.step > 0 {
            match self.memory.first() {
                Some(h) if h.0.is_finite() && h.0 > 0.0 => {}
                Some(h) => {
                    return Err(format!(
                        "memory[0] = {}: {}'s next step must be finite and > 0 after step {}",
                        h.0, self.scene.integrator.name, self.step
                    ))
                }
                None => {
                    return Err(format!(
                        "memory is empty: {} stores its next step",
                        self.scene.integrator.name
                    ))
                }
            }
        }
        Ok(())
    }

    /// Check the checkpoint against the system built from its scene: the
    /// state's length is `6n`.
    pub fn check_against(&self, sys: &phasespace_sim::ParticleSystem) -> Result<(), String> {
        if self.state.len() != sys.dims() {
            return Err(format!(
                "the state has {} numbers; the scene's {} particles need {}",
                self.state.len(),
                sys.len(),
                sys.dims()
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_needs_sixteen_hex_digits() {
        assert!(Exact::try_from("3ff000000000000".to_string()).is_err());
        assert!(Exact::try_from("+3ff00000000000".to_string()).is_err());
        assert!(Exact::try_from("3ff00000000000000".to_string()).is_err());
        assert_eq!(
            Exact::try_from("3ff0000000000000".to_string()).unwrap().0,
            1.0
        );
    }

    #[test]
    fn fnv1a_matches_its_published_test_vectors() {
        // The FNV reference values for "" and "a" (64-bit FNV-1a).
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }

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
