//! The work-precision study: one problem, many integrator settings, error
//! against cost.
//!
//! A [`Problem`] is a system builder, an end time `T`, `S` output
//! intervals and a reference trajectory at the output times
//! `t_k = k T / S`, `k = 0..=S`. A [`Setting`] is a fixed-step method with
//! `m` steps per output interval (`dt = T / (S m)`, so every output time is
//! a grid point and no interpolation enters the error), or an adaptive
//! method with a relative tolerance (`atol = rtol · 10⁻³`, as in the
//! benchmark specification), stepping at its own pace and read at the
//! output times from its dense output (with collisions: advanced one
//! output interval per call, since impacts are handled between steps).
//!
//! Measured per setting ([`Point`]):
//!
//! ```text
//! error = max_k max_i |x_i(t_k) − x_i^ref(t_k)|        (m)
//! cost  = median wall time of `repeats` runs (s; fewer once they add up to
//!         over a second), and force evaluations
//! ```
//!
//! The measured order of a fixed-step method is the least-squares slope of
//! `log error` against `log dt` over its points with error in
//! `[1e-11, 1e-1]` (outside, roundoff or the pre-asymptotic range bend the
//! line); for an adaptive method the slope against `log(evaluations)` is
//! reported as `−p` ("error ∝ work^−p"), from at least three points.

use phasespace_sim::collide::{Colliding, Policy};
use phasespace_sim::integrate::{by_name, AdaptiveRk, Dop853, Dopri5, EmbeddedPair, Integrator};
use phasespace_sim::{ParticleSystem, Vec3};
use std::ops::ControlFlow;
use std::time::Instant;

/// Positions at the output times.
pub type Trajectory = Vec<Vec<Vec3>>;

/// A problem with a reference solution.
pub struct Problem {
    /// Short name.
    pub name: String,
    /// What the reference is.
    pub reference_kind: String,
    /// Builds the system at `t = 0`.
    pub build: Box<dyn Fn() -> ParticleSystem + Sync>,
    /// End time (s).
    pub t_end: f64,
    /// Output intervals `S`.
    pub intervals: usize,
    /// Reference positions at `t_k`, `k = 0..=S`.
    pub reference: Trajectory,
    /// Run inside a collision stepper with this policy (scenes with planes).
    pub collisions: Option<Policy>,
}

/// One integrator setting.
#[derive(Clone, Debug, PartialEq)]
pub enum Setting {
    /// A fixed-step method with `per_output` steps per output interval.
    Fixed {
        /// Name from `integrate::NAMES`.
        name: String,
        /// Steps per output interval.
        per_output: usize,
    },
    /// DOP853 without error control, `per_output` equal steps per output
    /// interval (the step-halving check of a reference).
    Dop853Fixed {
        /// Steps per output interval.
        per_output: usize,
    },
    /// An adaptive method with relative tolerance `rtol`.
    Adaptive {
        /// `"dopri5"` or `"dop853"`.
        name: String,
        /// Relative tolerance (`atol = rtol · 1e-3`).
        rtol: f64,
    },
}

impl Setting {
    /// The integrator's name.
    pub fn name(&self) -> &str {
        match self {
            Setting::Fixed { name, .. } | Setting::Adaptive { name, .. } => name,
            Setting::Dop853Fixed { .. } => "dop853-fixed",
        }
    }

    /// Build the integrator for output intervals of `interval` seconds.
    pub fn integrator(&self, interval: f64) -> Option<Box<dyn Integrator>> {
        match self {
            Setting::Fixed { name, .. } => by_name(name),
            Setting::Dop853Fixed { per_output } => Some(Box::new(
                Dop853::fixed_step(interval / *per_output as f64).ok()?,
            )),
            Setting::Adaptive { name, rtol } => {
                let atol = rtol * 1e-3;
                match name.as_str() {
                    "dopri5" => Some(Box::new(Dopri5::with_tolerances(*rtol, atol).ok()?)),
                    "dop853" => Some(Box::new(Dop853::with_tolerances(*rtol, atol).ok()?)),
                    _ => None,
                }
            }
        }
    }
}

/// The result of one setting on one problem.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// Problem name.
    pub problem: String,
    /// Integrator name.
    pub integrator: String,
    /// Fixed step `dt` (s), or `None` for adaptive.
    pub dt: Option<f64>,
    /// Tolerance of an adaptive run.
    pub rtol: Option<f64>,
    /// Max position error (m); infinite when the run failed.
    pub error: f64,
    /// Median wall time (s).
    pub wall: f64,
    /// Force evaluations of one run.
    pub evaluations: u64,
    /// Whether the run finished with a finite state.
    pub finished: bool,
}

/// An adaptive method sampled at the output times through its dense
/// output (steps chosen by the tolerance alone, as the benchmark
/// specification asks), for problems without collisions.
fn dense_trajectory<P: EmbeddedPair>(
    mut m: AdaptiveRk<P>,
    problem: &Problem,
) -> (Option<Trajectory>, u64, f64) {
    let mut sys = (problem.build)();
    let times: Vec<f64> = (0..=problem.intervals)
        .map(|k| problem.t_end * k as f64 / problem.intervals as f64)
        .collect();
    let mut out = Vec::with_capacity(times.len());
    let start = Instant::now();
    let result = m.sample(&mut sys, &times, |_, _, y| {
        out.push(
            y.chunks_exact(6)
                .map(|c| Vec3::new(c[0], c[1], c[2]))
                .collect(),
        );
        ControlFlow::Continue(())
    });
    let wall = start.elapsed().as_secs_f64();
    match result {
        Ok(()) if out.len() == times.len() => (Some(out), sys.evaluations(), wall),
        _ => (None, sys.evaluations(), wall),
    }
}

/// Run `setting` once on `problem`: the trajectory at the output times, or
/// `None` when a step failed (blew up). Adaptive methods on problems
/// without collisions are read from their dense output; otherwise every
/// method is advanced one output interval at a time.
pub fn trajectory(problem: &Problem, setting: &Setting) -> (Option<Trajectory>, u64, f64) {
    if let (Setting::Adaptive { name, rtol }, None) = (setting, problem.collisions) {
        let atol = rtol * 1e-3;
        match name.as_str() {
            "dopri5" => {
                if let Ok(m) = Dopri5::with_tolerances(*rtol, atol) {
                    return dense_trajectory(m, problem);
                }
            }
            "dop853" => {
                if let Ok(m) = Dop853::with_tolerances(*rtol, atol) {
                    return dense_trajectory(m, problem);
                }
            }
            _ => {}
        }
    }
    let mut sys = (problem.build)();
    let interval = problem.t_end / problem.intervals as f64;
    let Some(mut integ) = setting.integrator(interval) else {
        return (None, 0, 0.0);
    };
    if let Some(policy) = problem.collisions {
        integ = Box::new(Colliding::new(integ, policy));
    }
    let mut out = Vec::with_capacity(problem.intervals + 1);
    out.push(sys.positions().to_vec());
    let start = Instant::now();
    for _ in 0..problem.intervals {
        let ok = match setting {
            Setting::Fixed { per_output, .. } => {
                let dt = interval / *per_output as f64;
                (0..*per_output).try_for_each(|_| integ.step(&mut sys, dt))
            }
            Setting::Adaptive { .. } | Setting::Dop853Fixed { .. } => {
                integ.step(&mut sys, interval)
            }
        };
        if ok.is_err() {
            return (None, sys.evaluations(), start.elapsed().as_secs_f64());
        }
        out.push(sys.positions().to_vec());
    }
    (Some(out), sys.evaluations(), start.elapsed().as_secs_f64())
}

/// `max_k max_i |a_ik − b_ik|`.
pub fn max_error(a: &Trajectory, b: &Trajectory) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).norm()))
        .fold(0.0, f64::max)
}

/// Measure `setting` on `problem` (`repeats` timed runs, median wall).
pub fn measure(problem: &Problem, setting: &Setting, repeats: usize) -> Point {
    let mut walls = Vec::new();
    let mut last = (None, 0, 0.0);
    let mut spent = 0.0;
    for _ in 0..repeats.max(1) {
        last = trajectory(problem, setting);
        walls.push(last.2);
        spent += last.2;
        // A failed run is not repeated, and nor is one costing over a
        // second: its timing noise is small next to its cost.
        if last.0.is_none() || spent > 1.0 {
            break;
        }
    }
    walls.sort_by(f64::total_cmp);
    let (traj, evaluations, _) = last;
    let error = traj
        .as_ref()
        .map_or(f64::INFINITY, |t| max_error(t, &problem.reference));
    let interval = problem.t_end / problem.intervals as f64;
    Point {
        problem: problem.name.clone(),
        integrator: setting.name().to_string(),
        dt: match setting {
            Setting::Fixed { per_output, .. } => Some(interval / *per_output as f64),
            Setting::Dop853Fixed { per_output } => Some(interval / *per_output as f64),
            Setting::Adaptive { .. } => None,
        },
        rtol: match setting {
            Setting::Adaptive { rtol, .. } => Some(*rtol),
            Setting::Fixed { .. } | Setting::Dop853Fixed { .. } => None,
        },
        error: if error.is_finite() {
            error
        } else {
            f64::INFINITY
        },
        wall: walls[walls.len() / 2],
        evaluations,
        finished: traj.is_some() && error.is_finite(),
    }
}

/// Least-squares slope of `log y` against `log x`.
pub fn slope(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// The measured order of one integrator's points (see the module docs).
pub fn measured_order(points: &[Point]) -> Option<f64> {
    let useful: Vec<&Point> = points
        .iter()
        .filter(|p| p.finished && p.error >= 1e-11 && p.error <= 1e-1)
        .collect();
    if useful.iter().all(|p| p.dt.is_some()) {
        slope(
            &useful
                .iter()
                .map(|p| (p.dt.unwrap_or(0.0), p.error))
                .collect::<Vec<_>>(),
        )
    } else if useful.len() >= 3 {
        slope(
            &useful
                .iter()
                .map(|p| (p.evaluations as f64, p.error))
                .collect::<Vec<_>>(),
        )
        .map(|s| -s)
    } else {
        None
    }
}
