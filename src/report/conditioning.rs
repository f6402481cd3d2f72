//! Conditioning: how much a problem amplifies a tiny change of its initial
//! state, and so what any integrator can promise over the run.
//!
//! The free particles' initial positions are perturbed by independent
//! uniform random offsets in `[−δ, δ]` per component (scaled so that the
//! largest offset of a particle is `δ`, default `10⁻¹⁰` m), a few draws, and
//! each perturbed run is compared with the unperturbed one, both by the
//! same tight integrator:
//!
//! ```text
//! s(t_k)  = max over draws and particles of |x_pert(t_k) − x(t_k)|
//! G(t_k)  = s(t_k) / δ                       growth of the separation
//! growth  = max_k G(t_k)
//! λ       = ln G(t_L) / t_L                  finite-time Lyapunov estimate
//! ```
//!
//! `t_L` is the last output time at which the separation is still in the
//! linear regime (`s < 10⁻³ · scale`; beyond it the separation saturates at
//! the scene's size). Every method starts from round-off, `δ_r = ε · L`
//! (`ε = 2.2 · 10⁻¹⁶`, `L` the largest initial coordinate or the scale),
//! so the **horizon** for a tolerance `E` is the first time at which
//!
//! ```text
//! δ_r · G(t) > E,    G(t) = G(t_L) · e^{λ (t − t_L)} for t > t_L
//! ```
//!
//! (none when it stays below `E` over the run). Past the horizon no method
//! can be held to `E`; a problem whose horizon lies inside the run is
//! **ill-conditioned** for that tolerance.

use super::study::{trajectory, Problem, Setting, Trajectory};
use phasespace_sim::Vec3;

/// Machine epsilon of `f64`.
const EPS: f64 = f64::EPSILON;

/// The measured conditioning of one problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Conditioning {
    /// Size of the initial perturbation `δ` (m).
    pub perturbation: f64,
    /// Random draws.
    pub draws: usize,
    /// What integrated the perturbed runs.
    pub method: String,
    /// `(t_k, s(t_k))`: the largest separation at each output time (m).
    pub separation: Vec<(f64, f64)>,
    /// The largest separation over the run divided by `δ`.
    pub growth: f64,
    /// Finite-time Lyapunov estimate `λ` (1/s) over `[0, t_L]`.
    pub lyapunov: f64,
    /// `t_L`: end of the linear regime (s).
    pub linear_until: f64,
    /// The round-off seed `δ_r = ε · L` (m).
    pub roundoff: f64,
    /// Duration of the run (s).
    pub t_end: f64,
}

/// A small deterministic generator (SplitMix64), uniform in `[−1, 1]`.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Measure the conditioning of `problem` with `draws` perturbations of
/// size `delta` (m), every run by `setting`.
pub fn measure(problem: &Problem, setting: &Setting, delta: f64, draws: usize) -> Conditioning {
    let base_sys = (problem.build)();
    let base = run_from(problem, setting, base_sys.clone());
    let times: Vec<f64> = (0..=problem.intervals)
        .map(|k| problem.t_end * k as f64 / problem.intervals as f64)
        .collect();
    let mut sep = vec![0.0f64; times.len()];
    let mut rng = SplitMix(0x5EED_0FC0_D1E5);
    let mut used = 0;
    for _ in 0..draws {
        let mut sys = base_sys.clone();
        let x: Vec<Vec3> = sys.positions().to_vec();
        let mut state = vec![0.0; sys.dims()];
        if sys.get_state(&mut state).is_err() {
            continue;
        }
        for i in 0..x.len() {
            if sys.is_controlled(i) {
                continue;
            }
            let d = Vec3::new(rng.next(), rng.next(), rng.next());
            let m = d.amax().max(1e-300);
            for c in 0..3 {
                state[6 * i + c] += d[c] / m * delta;
            }
        }
        if sys.set_state(&state).is_err() {
            continue;
        }
        let pert = run_from(problem, setting, sys);
        for (k, s) in sep.iter_mut().enumerate() {
            let d = match (base.get(k), pert.get(k)) {
                (Some(a), Some(b)) => a
                    .iter()
                    .zip(b)
                    .map(|(p, q)| (p - q).norm())
                    .fold(0.0, f64::max),
                // A perturbed run that failed has separated without bound.
                _ => f64::INFINITY,
            };
            *s = s.max(d);
        }
        used += 1;
    }
    let scale = problem.scale.max(1e-3);
    let growth = sep.iter().copied().fold(0.0, f64::max) / delta;
    let linear = sep
        .iter()
        .enumerate()
        .take_while(|(_, s)| s.is_finite() && **s < 1e-3 * scale)
        .last()
        .map_or(0, |(k, _)| k);
    let linear_until = times[linear];
    let lyapunov = if linear > 0 && sep[linear] > 0.0 {
        (sep[linear] / delta).ln() / linear_until
    } else {
        0.0
    };
    let size = base_sys
        .positions()
        .iter()
        .map(|p| p.amax())
        .fold(scale, f64::max);
    Conditioning {
        perturbation: delta,
        draws: used,
        method: setting_text(setting),
        separation: times.into_iter().zip(sep).collect(),
        growth,
        lyapunov,
        linear_until,
        roundoff: EPS * size,
        t_end: problem.t_end,
    }
}

fn setting_text(s: &Setting) -> String {
    match s {
        Setting::Adaptive { name, rtol } => format!("{name}, rtol {rtol:.0e}"),
        Setting::Fixed { name, .. } | Setting::FixedDt { name, .. } => name.clone(),
        Setting::Dop853Fixed { .. } => "dop853 without error control".into(),
    }
}

/// The trajectory of `problem` by `setting` from the state `sys`.
fn run_from(
    problem: &Problem,
    setting: &Setting,
    sys: phasespace_sim::ParticleSystem,
) -> Trajectory {
    let p = Problem {
        name: problem.name.clone(),
        reference_kind: String::new(),
        reference_check: String::new(),
        reference_accuracy: 0.0,
        scale: problem.scale,
        build: Box::new(move || sys.clone()),
        t_end: problem.t_end,
        intervals: problem.intervals,
        reference: Vec::new(),
        collisions: problem.collisions,
    };
    trajectory(&p, setting).0.unwrap_or_default()
}

impl Conditioning {
    /// The amplification `G(t)` (measured up to `t_L`, extrapolated with
    /// `λ` beyond).
    pub fn amplification(&self, t: f64) -> f64 {
        if t <= self.linear_until {
            let k = self
                .separation
                .iter()
                .position(|(tk, _)| *tk >= t)
                .unwrap_or(self.separation.len() - 1);
            (self.separation[k].1 / self.perturbation).max(1.0)
        } else {
            let k = self
                .separation
                .iter()
                .position(|(tk, _)| *tk >= self.linear_until)
                .unwrap_or(0);
            let g = (self.separation[k].1 / self.perturbation).max(1.0);
            g * (self.lyapunov.max(0.0) * (t - self.linear_until)).exp()
        }
    }

    /// The horizon for `tolerance` (s): the first output time at which the
    /// round-off seed grown by `G(t)` exceeds it, or `None` when it does
    /// not within the run.
    pub fn horizon(&self, tolerance: f64) -> Option<f64> {
        self.separation
            .iter()
            .map(|(t, _)| *t)
            .find(|&t| self.roundoff * self.amplification(t) > tolerance)
    }

    /// Whether the problem amplifies round-off beyond `tolerance` within
    /// the run.
    pub fn ill_conditioned(&self, tolerance: f64) -> bool {
        self.horizon(tolerance).is_some()
    }

    /// One paragraph for a report, for target error `tolerance`.
    pub fn describe(&self, tolerance: f64) -> String {
        let head = format!(
            "{} random perturbations of the free particles' initial positions, {:.0e} m each ({}): the separation grows {:.2e}-fold over the run (largest {:.2e} m); \
             finite-time Lyapunov estimate λ = {:.3} 1/s over [0, {:.3}] s (the linear regime). Round-off ({:.1e} m) grown by that much",
            self.draws,
            self.perturbation,
            self.method,
            self.growth,
            self.growth * self.perturbation,
            self.lyapunov,
            self.linear_until,
            self.roundoff,
        );
        match self.horizon(tolerance) {
            Some(h) => format!(
                "{head} exceeds {tolerance:.1e} m at t ≈ {h:.3} s. **The problem is ill-conditioned over [0, {:.3}] s for this tolerance**: up to {h:.3} s (the horizon) a method can be held to {tolerance:.1e} m; \
                 beyond it no method can, and a method that differs from the reference there is not wrong for it.",
                self.t_end
            ),
            None => format!(
                "{head} stays below {tolerance:.1e} m over the whole run: the problem is well-conditioned for this tolerance (no horizon inside [0, {:.3}] s).",
                self.t_end
            ),
        }
    }
}
