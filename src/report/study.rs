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
//! error       = max_k max_i |x_i(t_k) − x_i^ref(t_k)|     (m)
//! final error = max_i |x_i(T) − x_i^ref(T)|               (m)
//! cost        = wall time (minimum and median over the repeats; s), and
//!               force evaluations
//! ```
//!
//! Every point then gets a [`Status`] from its error, the problem's scale,
//! the reference's stated accuracy and its neighbours in the sweep
//! ([`classify`]), and the order of a method is judged from its `ok`
//! points alone ([`order_verdict`]: local orders per halving, settled or
//! not; adaptive methods against evaluations and rtol, or
//! `stability-bound`). [`measured_order`] is the plain least-squares slope
//! of `log error` against `log dt` over points with error in
//! `[1e-11, 1e-1]` (against `log evaluations`, as `−p`, for adaptive
//! methods).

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
    /// What the reference is: method and settings.
    pub reference_kind: String,
    /// The second, independent method the reference was checked against,
    /// and its settings.
    pub reference_check: String,
    /// The reference's stated accuracy (m): the largest difference between
    /// the reference and the independent check over the output times
    /// (at least `10⁻¹⁵ · scale`).
    pub reference_accuracy: f64,
    /// The problem's scale (m): the largest extent of the reference's
    /// positions over the run (at least 1 mm). An error above it is a
    /// divergence.
    pub scale: f64,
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
    /// A fixed-step method with step `dt` not tied to the output grid:
    /// each output interval takes steps of `dt` and one shorter last step
    /// (the largest-stable-step bisection).
    FixedDt {
        /// Name from `integrate::NAMES`.
        name: String,
        /// Step (s).
        dt: f64,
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
            Setting::Fixed { name, .. }
            | Setting::FixedDt { name, .. }
            | Setting::Adaptive { name, .. } => name,
            Setting::Dop853Fixed { .. } => "dop853-fixed",
        }
    }

    /// Build the integrator for output intervals of `interval` seconds.
    pub fn integrator(&self, interval: f64) -> Option<Box<dyn Integrator>> {
        match self {
            Setting::Fixed { name, .. } | Setting::FixedDt { name, .. } => by_name(name),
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
    /// Minimum wall time over the repeats (s).
    pub wall_min: f64,
    /// Force evaluations of one run.
    pub evaluations: u64,
    /// Whether the run finished with a finite state.
    pub finished: bool,
    /// Position error at the final output time (m); infinite when failed.
    pub final_error: f64,
    /// Position error at each output time (max over particles; m); empty
    /// when the run failed.
    pub errors: Vec<f64>,
    /// The run's status ([`classify`]); `Ok` until classified.
    pub status: Status,
    /// Why the status is not `ok` (empty when it is).
    pub reason: String,
}

/// What a run's error can be trusted to say ([`classify`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Finite, below the problem's scale, converging, above the
    /// reference's floor.
    Ok,
    /// Non-finite, failed, or an error above the problem's scale.
    Diverged,
    /// The error does not fall (by at least 10 %) when the step halves or
    /// the tolerance tightens by 100×.
    NotConverging,
    /// The error is within 10× of the reference's stated accuracy: it
    /// measures the reference as much as the method.
    BelowReference,
}

impl Status {
    /// The name written in CSVs and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Diverged => "diverged",
            Status::NotConverging => "not-converging",
            Status::BelowReference => "below-reference",
        }
    }

    /// Whether a plot draws the point (`ok`, `below-reference`).
    pub fn plotted(self) -> bool {
        matches!(self, Status::Ok | Status::BelowReference)
    }
}

/// Give every point its [`Status`]:
///
/// ```text
/// diverged         not finished, error non-finite, or error > scale
/// below-reference  error ≤ 10 · reference_accuracy
/// not-converging   e(h/2) > 0.9 e(h)   (fixed step, consecutive halvings)
///                  e(rtol/100) > 0.9 e(rtol)  (adaptive)
///                  both points of such a pair, when neither is below the
///                  reference nor diverged
/// ok               otherwise
/// ```
pub fn classify(points: &mut [Point], scale: f64, reference_accuracy: f64) {
    for p in points.iter_mut() {
        (p.status, p.reason) = if !p.finished || !p.error.is_finite() {
            (
                Status::Diverged,
                "the state turned non-finite or a step failed".into(),
            )
        } else if p.error > scale {
            (
                Status::Diverged,
                format!(
                    "error {:.2e} m above the problem's scale {scale:.2e} m",
                    p.error
                ),
            )
        } else if p.error <= 10.0 * reference_accuracy {
            (
                Status::BelowReference,
                format!(
                    "error {:.2e} m within 10× of the reference's accuracy {reference_accuracy:.1e} m",
                    p.error
                ),
            )
        } else {
            (Status::Ok, String::new())
        };
    }
    let mut names: Vec<String> = Vec::new();
    for p in points.iter() {
        if !names.contains(&p.integrator) {
            names.push(p.integrator.clone());
        }
    }
    for name in names {
        // Coarse to fine: dt descending, or rtol descending.
        let mut idx: Vec<usize> = (0..points.len())
            .filter(|&i| points[i].integrator == name)
            .collect();
        let key = |p: &Point| p.dt.or(p.rtol).unwrap_or(0.0);
        idx.sort_by(|&a, &b| key(&points[b]).total_cmp(&key(&points[a])));
        let adaptive = idx.iter().any(|&i| points[i].rtol.is_some());
        let mut pairs = Vec::new();
        for (k, &a) in idx.iter().enumerate() {
            let next = if adaptive {
                let ra = key(&points[a]);
                idx[k + 1..]
                    .iter()
                    .copied()
                    .find(|&b| key(&points[b]) <= ra / 99.0)
            } else {
                idx.get(k + 1).copied()
            };
            if let Some(b) = next {
                pairs.push((a, b));
            }
        }
        for (a, b) in pairs {
            let (pa, pb) = (&points[a], &points[b]);
            let judged = |s: Status| matches!(s, Status::Ok | Status::NotConverging);
            if judged(pa.status) && judged(pb.status) && pb.error > 0.9 * pa.error {
                let what = if adaptive {
                    "rtol tightens 100×"
                } else {
                    "dt halves"
                };
                let reason = format!(
                    "error {:.2e} → {:.2e} m when {what} ({} → {})",
                    pa.error,
                    pb.error,
                    setting_label(pa),
                    setting_label(pb)
                );
                for i in [a, b] {
                    if points[i].status == Status::Ok {
                        points[i].status = Status::NotConverging;
                        points[i].reason = reason.clone();
                    }
                }
            }
        }
    }
}

/// `dt = …` or `rtol = …` of a point.
pub fn setting_label(p: &Point) -> String {
    match (p.dt, p.rtol) {
        (Some(dt), _) => format!("dt {dt:.2e}"),
        (_, Some(r)) => format!("rtol {r:.0e}"),
        _ => String::new(),
    }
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
    let interval = problem.t_end / problem.intervals as f64;
    let Some(integ) = setting.integrator(interval) else {
        return (None, 0, 0.0);
    };
    stepped(problem, setting, integ)
}

/// Advance `integ` one output interval at a time under `setting`'s steps.
fn stepped(
    problem: &Problem,
    setting: &Setting,
    mut integ: Box<dyn Integrator>,
) -> (Option<Trajectory>, u64, f64) {
    let mut sys = (problem.build)();
    let interval = problem.t_end / problem.intervals as f64;
    if let Some(policy) = problem.collisions {
        integ = Box::new(Colliding::new(integ, policy));
    }
    let mut out = Vec::with_capacity(problem.intervals + 1);
    out.push(sys.positions().to_vec());
    let start = Instant::now();
    for k in 0..problem.intervals {
        let ok = match setting {
            Setting::Fixed { per_output, .. } => {
                let dt = interval / *per_output as f64;
                (0..*per_output).try_for_each(|_| integ.step(&mut sys, dt))
            }
            Setting::FixedDt { dt, .. } => {
                let end = interval * (k + 1) as f64;
                let mut r = Ok(());
                while r.is_ok() && end - sys.time() > 1e-9 * dt {
                    let h = dt.min(end - sys.time());
                    r = integ.step(&mut sys, h);
                }
                r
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

/// Measure a caller's integrator (`make` builds a fresh one per run) with
/// `per_output` steps per output interval, labelled `label`; classified
/// like the sweep's points by [`classify`].
pub fn measure_custom(
    problem: &Problem,
    label: &str,
    per_output: usize,
    make: &dyn Fn() -> Box<dyn Integrator>,
) -> Point {
    let setting = Setting::Fixed {
        name: label.into(),
        per_output,
    };
    let run = stepped(problem, &setting, make());
    point_of(problem, &setting, run, vec![0.0])
}

/// The diagonal of the bounding box of every position over `t` (all
/// output times and particles; at least 1 mm).
pub fn extent(t: &Trajectory) -> f64 {
    let mut all = t.iter().flatten();
    let Some(first) = all.next() else {
        return 1e-3;
    };
    let (mut lo, mut hi) = (*first, *first);
    for p in all {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (hi - lo).norm().max(1e-3)
}

impl Problem {
    /// Set the reference check: `check` computed by `what`, and from it the
    /// stated accuracy and the scale.
    pub fn checked_by(mut self, what: String, check: &Trajectory) -> Self {
        self.scale = extent(&self.reference);
        let d = if check.len() == self.reference.len() {
            max_error(&self.reference, check)
        } else {
            f64::INFINITY
        };
        self.reference_accuracy = d.max(1e-15 * self.scale);
        self.reference_check = what;
        self
    }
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
    point_of(problem, setting, last, walls)
}

/// The point of one run `(trajectory, evaluations, wall)` with the wall
/// times of all its repeats.
fn point_of(
    problem: &Problem,
    setting: &Setting,
    run: (Option<Trajectory>, u64, f64),
    mut walls: Vec<f64>,
) -> Point {
    walls.sort_by(f64::total_cmp);
    let (traj, evaluations, _) = run;
    let error = traj
        .as_ref()
        .map_or(f64::INFINITY, |t| max_error(t, &problem.reference));
    let final_error = traj
        .as_ref()
        .and_then(|t| {
            Some(max_error(
                &vec![t.last()?.clone()],
                &vec![problem.reference.last()?.clone()],
            ))
        })
        .unwrap_or(f64::INFINITY);
    let interval = problem.t_end / problem.intervals as f64;
    Point {
        problem: problem.name.clone(),
        integrator: setting.name().to_string(),
        dt: match setting {
            Setting::Fixed { per_output, .. } => Some(interval / *per_output as f64),
            Setting::Dop853Fixed { per_output } => Some(interval / *per_output as f64),
            Setting::FixedDt { dt, .. } => Some(*dt),
            Setting::Adaptive { .. } => None,
        },
        rtol: match setting {
            Setting::Adaptive { rtol, .. } => Some(*rtol),
            _ => None,
        },
        error: if error.is_finite() {
            error
        } else {
            f64::INFINITY
        },
        wall: walls[walls.len() / 2],
        wall_min: walls[0],
        evaluations,
        finished: traj.is_some() && error.is_finite(),
        final_error: if final_error.is_finite() {
            final_error
        } else {
            f64::INFINITY
        },
        status: Status::Ok,
        reason: String::new(),
        errors: traj.as_ref().map_or(Vec::new(), |t| {
            t.iter()
                .zip(&problem.reference)
                .map(|(x, y)| max_error(&vec![x.clone()], &vec![y.clone()]))
                .collect()
        }),
    }
}

impl Point {
    /// This point with its error taken over the output times `t_k ≤ until`
    /// only (`interval` apart), unclassified.
    pub fn until(&self, until: f64, interval: f64) -> Point {
        let mut p = self.clone();
        let k = ((until / interval) + 1e-9).floor() as usize;
        if !p.errors.is_empty() {
            p.error = p.errors[..=k.min(p.errors.len() - 1)]
                .iter()
                .copied()
                .fold(0.0, f64::max);
        }
        p.status = Status::Ok;
        p.reason.clear();
        p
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

/// The order verdict of one integrator on one problem, from its `ok`
/// points only.
///
/// ```text
/// fixed step:  p_k = ln(e_k / e_{k+1}) / ln(h_k / h_{k+1})   per halving
///              settled when the last two p_k differ by ≤ 0.3
///              (the order is then their mean)
/// adaptive:    s = d ln e / d ln rtol (least squares), and
///              p = −d ln e / d ln evaluations;
///              stability-bound when the evaluations of the finished runs
///              stay within 2× across two or more decades of rtol and
///              grow at most half as fast as accuracy would make them
///              (`evaluations ∝ rtol^(−1/q)`, `q` the method's order:
///              5 for dopri5, 8 for dop853)
/// ```
///
/// An order outside `[0.5, 12]` is never given without a label.
#[derive(Clone, Debug, PartialEq)]
pub struct OrderVerdict {
    /// Local orders per halving (fixed step), coarse to fine.
    pub local: Vec<f64>,
    /// The settled order (fixed step) or the order against work (adaptive)
    /// when it is one to print unlabelled.
    pub order: Option<f64>,
    /// Error against rtol slope (adaptive).
    pub rtol_slope: Option<f64>,
    /// `settled`, `not settled`, `stability-bound`, `outside [0.5, 12]`,
    /// `too few ok points`, or empty for an adaptive order.
    pub label: String,
}

impl OrderVerdict {
    /// The table cell: order (or `—`), label, and the local orders.
    pub fn cell(&self) -> String {
        let local = if self.local.is_empty() {
            String::new()
        } else {
            format!(
                " ({})",
                self.local
                    .iter()
                    .map(|p| format!("{p:.2}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        let head = self.order.map_or("—".to_string(), |o| format!("{o:.2}"));
        let rt = self
            .rtol_slope
            .map_or(String::new(), |s| format!(", error ∝ rtol^{s:.2}"));
        if self.label.is_empty() {
            format!("{head}{rt}{local}")
        } else {
            format!("{head} {}{rt}{local}", self.label)
        }
    }
}

/// The [`OrderVerdict`] of one integrator's points (already classified).
pub fn order_verdict(points: &[Point]) -> OrderVerdict {
    let adaptive = points.iter().any(|p| p.rtol.is_some());
    let mut ok: Vec<&Point> = points.iter().filter(|p| p.status == Status::Ok).collect();
    let key = |p: &Point| p.dt.or(p.rtol).unwrap_or(0.0);
    ok.sort_by(|a, b| key(b).total_cmp(&key(a)));
    if !adaptive {
        let local: Vec<f64> = ok
            .windows(2)
            .filter_map(|w| {
                let (a, b) = (w[0], w[1]);
                let r = (a.dt? / b.dt?).ln();
                (r > 0.0).then(|| (a.error / b.error).ln() / r)
            })
            .collect();
        let n = local.len();
        let (order, label) = if n < 2 {
            (None, "too few ok points".to_string())
        } else if (local[n - 1] - local[n - 2]).abs() <= 0.3 {
            let o = 0.5 * (local[n - 1] + local[n - 2]);
            if (0.5..=12.0).contains(&o) {
                (Some(o), "settled".to_string())
            } else {
                (Some(o), "outside [0.5, 12]".to_string())
            }
        } else {
            (None, "not settled".to_string())
        };
        return OrderVerdict {
            local,
            order,
            rtol_slope: None,
            label,
        };
    }
    // Adaptive.
    let finished: Vec<&Point> = points.iter().filter(|p| p.finished).collect();
    let mut stability_bound = false;
    for a in &finished {
        for b in &finished {
            let (ra, rb) = (a.rtol.unwrap_or(0.0), b.rtol.unwrap_or(0.0));
            if ra >= 99.0 * rb && rb > 0.0 {
                // Every run with rtol in [rb, ra] within 2× of each other.
                let inside: Vec<u64> = finished
                    .iter()
                    .filter(|p| p.rtol.is_some_and(|r| r <= ra && r >= rb))
                    .map(|p| p.evaluations)
                    .collect();
                let (lo, hi) = (
                    inside.iter().copied().min().unwrap_or(0),
                    inside.iter().copied().max().unwrap_or(0),
                );
                let q = if a.integrator == "dop853" { 8.0 } else { 5.0 };
                let slow = (hi as f64 / lo.max(1) as f64).ln() <= 0.5 * (ra / rb).ln() / q;
                if lo > 0 && hi <= 2 * lo && slow {
                    stability_bound = true;
                }
            }
        }
    }
    let rtol_slope = (ok.len() >= 2)
        .then(|| {
            slope(
                &ok.iter()
                    .map(|p| (p.rtol.unwrap_or(0.0), p.error))
                    .collect::<Vec<_>>(),
            )
        })
        .flatten();
    let work = (ok.len() >= 3)
        .then(|| {
            slope(
                &ok.iter()
                    .map(|p| (p.evaluations as f64, p.error))
                    .collect::<Vec<_>>(),
            )
        })
        .flatten()
        .map(|s| -s);
    let (order, label) = match work {
        _ if stability_bound => (None, "stability-bound".to_string()),
        Some(o) if (0.5..=12.0).contains(&o) => (Some(o), String::new()),
        Some(o) => (Some(o), "outside [0.5, 12]".to_string()),
        None => (None, "too few ok points".to_string()),
    };
    OrderVerdict {
        local: Vec::new(),
        order,
        rtol_slope,
        label,
    }
}
