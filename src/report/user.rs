//! The work-precision study on a user's scene: `phasespace report SCENE`.
//!
//! # The reference
//!
//! A user's scene has no closed form, so the reference is computed:
//! DOP853 with `rtol = 10⁻¹²`, `atol = 10⁻¹⁵` (adaptive), sampled at the
//! output times. It is checked by a step-halving sequence of DOP853
//! *without* error control at `h, h/2, h/4, …` (`h` the scene's step): for
//! an eighth-order method the differences between successive levels should
//! fall by about `2⁸ = 256` per halving until rounding stops them. The
//! report prints the sequence, and the *trust level* of the reference is
//! the larger of the last halving difference and the distance between the
//! finest fixed-step solution and the adaptive reference. Errors of the
//! swept integrators below that level are not resolved; the report says so.
//!
//! Scenes with collisions are non-smooth: a located impact is accurate to
//! the collision stepper's tolerance (1 nm by default), which also bounds
//! what the reference can resolve.
//!
//! An independent second method checks it: RK4 at `dt/16` and `dt/32`,
//! Richardson-extrapolated (`(16 x_{h/2} − x_h)/15`). The reference's
//! **stated accuracy** is the largest of the trust level and the distance
//! to that check; a run within 10× of it is `below-reference`.
//!
//! # Conditioning
//!
//! The scene's initial positions are perturbed ([`conditioning`]); the
//! growth of the separation bounds what any method can promise, and the
//! report states the horizon for the requested error.
//!
//! # The sweep and the recommendation
//!
//! Output interval `Δ = 16 dt` (the scene's step); fixed-step methods take
//! `m` steps per interval (`dt_m = Δ / m`, from `16 dt` down); adaptive
//! methods sweep `rtol`. Every run gets a status ([`study::classify`]).
//! For a target error `E`, each method's cheapest `ok` (or
//! `below-reference`) setting with error `≤ E/2` is refined by bisection
//! (fixed step: integer `m` between the coarser failing and the passing
//! sweep point; adaptive: `log rtol` between the passing and the next
//! looser one, three halvings) toward the largest step or tolerance that
//! still keeps the error `≤ E/2`. The refined candidates of the three
//! cheapest methods are timed in interleaved rounds (`ABCABC…`); the
//! fastest by minimum wall time wins unless its `[min, median]` range
//! overlaps another's, in which case the one with fewer counted operations
//! (force evaluations, plus linear solves and Jacobian assemblies for the
//! implicit methods) wins. The winner is confirmed by a fresh run against
//! the reference, and written to `recommendation.json`.
//!
//! The largest stable step of a fixed-step method is found by bisection on
//! `log dt` (to 5 %) above its largest `ok` sweep point, where a probe step
//! is stable when its run and the run at half its step classify as `ok` or
//! `below-reference`.

use super::study::{self, Point, Problem, Setting, Trajectory};
use super::{conditioning, fixed_methods, machine, work_precision_plots, ADAPTIVE};
use crate::scene::{CollisionPolicy, LoadedScene};
use phasespace_sim::collide::Policy;
use phasespace_sim::integrate::{BackwardEuler, ImplicitMidpoint, ImplicitStats, Integrator};
use phasespace_sim::{ParticleSystem, SimError};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The computed reference and how far it can be trusted.
#[derive(Clone, Debug)]
pub struct Reference {
    /// Positions at the output times.
    pub trajectory: Trajectory,
    /// `(h, max difference to the previous level)` of the halving sequence.
    pub halving: Vec<(f64, f64)>,
    /// Distance between the finest fixed-step level and the adaptive reference.
    pub adaptive_vs_fixed: f64,
    /// The trust level (m).
    pub trust: f64,
    /// The independent check (RK4 Richardson-extrapolated) at the output times.
    pub check: Trajectory,
    /// Distance between the reference and the check (m).
    pub check_difference: f64,
    /// The stated accuracy: `max(trust, check_difference)` (m).
    pub accuracy: f64,
    /// Evaluations of the adaptive reference.
    pub evaluations: u64,
}

fn problem_of(loaded: &LoadedScene, intervals: usize, interval: f64) -> Problem {
    let sys = loaded.system.clone();
    Problem {
        name: loaded.scene.name.clone(),
        reference_kind: "computed".into(),
        build: Box::new(move || sys.clone()),
        t_end: interval * intervals as f64,
        intervals,
        reference: Vec::new(),
        reference_check: String::new(),
        reference_accuracy: 0.0,
        scale: 1.0,
        collisions: (!loaded.system.planes().is_empty()).then_some(
            match loaded.scene.integrator.collisions {
                CollisionPolicy::Rollback => Policy::Rollback,
                CollisionPolicy::Displace => Policy::Displace,
            },
        ),
    }
}

/// Compute the reference of `problem` with `levels` halving levels starting
/// at `per_output` steps per interval.
pub fn reference(problem: &Problem, per_output: usize, levels: usize) -> Reference {
    let tight = Setting::Adaptive {
        name: "dop853".into(),
        rtol: 1e-12,
    };
    let (traj, evaluations, _) = study::trajectory(problem, &tight);
    let traj = traj.unwrap_or_default();
    let interval = problem.t_end / problem.intervals as f64;
    let mut halving = Vec::new();
    let mut prev: Option<Trajectory> = None;
    let mut finest = None;
    for k in 0..levels {
        let m = per_output << k;
        let (t, _, _) = study::trajectory(problem, &Setting::Dop853Fixed { per_output: m });
        let Some(t) = t else { continue };
        if let Some(p) = &prev {
            halving.push((interval / m as f64, study::max_error(p, &t)));
        }
        prev = Some(t.clone());
        finest = Some(t);
    }
    let adaptive_vs_fixed = finest
        .as_ref()
        .map_or(f64::INFINITY, |f| study::max_error(f, &traj));
    let last = halving.last().map_or(f64::INFINITY, |h| h.1);
    let trust = last.max(adaptive_vs_fixed);
    // The independent check: RK4 at h/16 and h/32 (h = the output interval
    // over `per_output`), Richardson-extrapolated.
    let rk = |m: usize| {
        study::trajectory(
            problem,
            &Setting::Fixed {
                name: "rk4".into(),
                per_output: m,
            },
        )
        .0
    };
    let check: Trajectory = match (rk(per_output * 16), rk(per_output * 32)) {
        (Some(a), Some(b)) => a
            .iter()
            .zip(&b)
            .map(|(xa, xb)| {
                xa.iter()
                    .zip(xb)
                    .map(|(p, q)| (q * 16.0 - p) / 15.0)
                    .collect()
            })
            .collect(),
        _ => Vec::new(),
    };
    let check_difference = if check.len() == traj.len() && !traj.is_empty() {
        study::max_error(&traj, &check)
    } else {
        f64::INFINITY
    };
    Reference {
        trajectory: traj,
        halving,
        adaptive_vs_fixed,
        trust,
        accuracy: if check_difference.is_finite() {
            trust.max(check_difference)
        } else {
            trust
        },
        check,
        check_difference,
        evaluations,
    }
}

/// Counted operations of one run: force evaluations, and for the implicit
/// methods their linear solves and Jacobian assemblies.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counted {
    /// Force evaluations.
    pub evaluations: u64,
    /// Linear solves (implicit methods).
    pub solves: u64,
    /// Jacobian assemblies (implicit methods).
    pub assemblies: u64,
}

impl Counted {
    /// The tie-break key: every counted operation as one unit.
    pub fn total(&self) -> u64 {
        self.evaluations + self.solves + self.assemblies
    }
}

/// An implicit integrator whose work counters are copied out after every
/// step.
struct Counting<I> {
    inner: I,
    stats: fn(&I) -> ImplicitStats,
    out: Arc<Mutex<ImplicitStats>>,
}

impl<I: Integrator> Integrator for Counting<I> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn order(&self) -> u32 {
        self.inner.order()
    }
    fn step(&mut self, system: &mut ParticleSystem, dt: f64) -> Result<(), SimError> {
        let r = self.inner.step(system, dt);
        if let Ok(mut o) = self.out.lock() {
            *o = (self.stats)(&self.inner);
        }
        r
    }
}

/// The counted operations of `setting` on `problem` (one run).
pub fn counted(problem: &Problem, setting: &Setting) -> Counted {
    let out = Arc::new(Mutex::new(ImplicitStats::default()));
    let per_output = match setting {
        Setting::Fixed { per_output, .. } => Some(*per_output),
        _ => None,
    };
    let point = match (setting.name(), per_output) {
        ("backward-euler", Some(m)) => {
            let o = out.clone();
            study::measure_custom(problem, "backward-euler", m, &move || {
                Box::new(Counting {
                    inner: BackwardEuler::new(),
                    stats: |i: &BackwardEuler| *i.stats(),
                    out: o.clone(),
                })
            })
        }
        ("implicit-midpoint", Some(m)) => {
            let o = out.clone();
            study::measure_custom(problem, "implicit-midpoint", m, &move || {
                Box::new(Counting {
                    inner: ImplicitMidpoint::new(),
                    stats: |i: &ImplicitMidpoint| *i.stats(),
                    out: o.clone(),
                })
            })
        }
        _ => study::measure(problem, setting, 1),
    };
    let st = out.lock().map(|s| *s).unwrap_or_default();
    Counted {
        evaluations: point.evaluations,
        solves: st.solves,
        assemblies: st.assemblies,
    }
}

/// A setting's text: `` `rk4` with dt = … s `` or `` `dop853` with rtol = … ``.
pub fn describe(setting: &Setting, interval: f64) -> String {
    match setting {
        Setting::Fixed { name, per_output } => {
            format!("`{name}` with dt = {:.4e} s", interval / *per_output as f64)
        }
        Setting::FixedDt { name, dt } => format!("`{name}` with dt = {dt:.4e} s"),
        Setting::Adaptive { name, rtol } => {
            format!(
                "`{name}` with rtol = {rtol:.3e}, atol = {:.3e}",
                rtol * 1e-3
            )
        }
        Setting::Dop853Fixed { per_output } => {
            format!(
                "DOP853 without error control, dt = {:.4e} s",
                interval / *per_output as f64
            )
        }
    }
}

/// Whether a refined run meets the target with its margin.
fn meets(p: &Point, problem: &Problem, limit: f64) -> bool {
    p.finished && p.error <= limit && p.error <= problem.scale
}

/// Refine `start` (a sweep point meeting `limit`) by bisection toward the
/// largest step or tolerance that still meets `limit`; returns the refined
/// setting, its measured point, and the predicted error there from the
/// sweep (log–log interpolation between the bracketing sweep points).
pub fn refine(
    problem: &Problem,
    start: &Point,
    sweep: &[Point],
    limit: f64,
    repeats: usize,
) -> (Setting, Point, f64) {
    let interval = problem.t_end / problem.intervals as f64;
    let interp = |x: f64, (x0, e0): (f64, f64), (x1, e1): (f64, f64)| -> f64 {
        if x0 == x1 || e0 <= 0.0 || e1 <= 0.0 || !e0.is_finite() || !e1.is_finite() {
            return e1;
        }
        let s = (e1 / e0).ln() / (x1 / x0).ln();
        e0 * (x / x0).powf(s)
    };
    match (start.dt, start.rtol) {
        (Some(dt), _) => {
            let mut m_pass = (interval / dt).round().max(1.0) as usize;
            let coarser = sweep
                .iter()
                .filter(|p| p.integrator == start.integrator)
                .filter_map(|p| Some((p.dt?, p)))
                .filter(|(d, _)| *d > dt * 1.01)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let setting = |m: usize| Setting::Fixed {
                name: start.integrator.clone(),
                per_output: m,
            };
            let mut best = start.clone();
            if let Some((dc, pc)) = coarser {
                let mut m_fail = (interval / dc).round().max(1.0) as usize;
                while m_pass > m_fail + 1 && m_pass as f64 / m_fail as f64 > 1.05 {
                    let mid = (m_pass + m_fail) / 2;
                    let p = study::measure(problem, &setting(mid), repeats);
                    if meets(&p, problem, limit) {
                        m_pass = mid;
                        best = p;
                    } else {
                        m_fail = mid;
                    }
                }
                let predicted = interp(interval / m_pass as f64, (dc, pc.error), (dt, start.error));
                (setting(m_pass), best, predicted)
            } else {
                (setting(m_pass), best, start.error)
            }
        }
        (_, Some(rtol)) => {
            let looser = sweep
                .iter()
                .filter(|p| p.integrator == start.integrator)
                .filter_map(|p| Some((p.rtol?, p)))
                .filter(|(r, _)| *r > rtol * 1.01)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let setting = |r: f64| Setting::Adaptive {
                name: start.integrator.clone(),
                rtol: r,
            };
            let mut best = start.clone();
            let mut r_pass = rtol;
            if let Some((rl, pl)) = looser {
                let mut r_fail = rl;
                for _ in 0..3 {
                    let mid = (r_pass * r_fail).sqrt();
                    let p = study::measure(problem, &setting(mid), repeats);
                    if meets(&p, problem, limit) {
                        r_pass = mid;
                        best = p;
                    } else {
                        r_fail = mid;
                    }
                }
                let predicted = interp(r_pass, (rl, pl.error), (rtol, start.error));
                (setting(r_pass), best, predicted)
            } else {
                (setting(r_pass), best, start.error)
            }
        }
        _ => (
            Setting::Fixed {
                name: start.integrator.clone(),
                per_output: 1,
            },
            start.clone(),
            start.error,
        ),
    }
}

/// Wall times of `settings` on `problem` in `rounds` interleaved rounds
/// (`ABCABC…`): per setting, `(min, median)` (s).
pub fn interleaved(problem: &Problem, settings: &[Setting], rounds: usize) -> Vec<(f64, f64)> {
    let mut walls = vec![Vec::new(); settings.len()];
    for _ in 0..rounds.max(1) {
        for (s, w) in settings.iter().zip(walls.iter_mut()) {
            w.push(study::trajectory(problem, s).2);
        }
    }
    walls
        .into_iter()
        .map(|mut w| {
            w.sort_by(f64::total_cmp);
            (w[0], w[w.len() / 2])
        })
        .collect()
}

/// The largest stable step of fixed-step `name` on `problem`: bisection on
/// `log dt` between `lo` (stable) and `hi` (not), to 5 %. A probe `dt` is
/// stable when the runs at `dt` and `dt/2` classify as `ok` or
/// `below-reference` ([`study::classify`]).
pub fn largest_stable_step(problem: &Problem, name: &str, mut lo: f64, mut hi: f64) -> f64 {
    let probe = |dt: f64| {
        let mut pts: Vec<Point> = [dt, dt / 2.0]
            .iter()
            .map(|&d| {
                study::measure(
                    problem,
                    &Setting::FixedDt {
                        name: name.into(),
                        dt: d,
                    },
                    1,
                )
            })
            .collect();
        study::classify(&mut pts, problem.scale, problem.reference_accuracy);
        pts[0].status.plotted()
    };
    while hi / lo > 1.05 {
        let mid = (lo * hi).sqrt();
        if probe(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The recommendation, as written to `recommendation.json`.
#[derive(Clone, Debug)]
pub struct Recommendation {
    /// The setting.
    pub setting: Setting,
    /// Its step (fixed-step methods; s).
    pub dt: Option<f64>,
    /// Error predicted from the sweep at the refined setting (m).
    pub predicted_error: f64,
    /// Error of a fresh run of the setting against the reference (m).
    pub confirmed_error: f64,
    /// Counted operations of that run.
    pub counted: Counted,
    /// Wall time `(min, median)` over the interleaved rounds (s).
    pub wall: (f64, f64),
}

fn json_number(v: f64) -> String {
    if v.is_finite() {
        format!("{v:e}")
    } else {
        "null".into()
    }
}

/// `recommendation.json`: the recommended setting, predicted and confirmed
/// errors, the reference's accuracy, the conditioning and the cost.
pub fn recommendation_json(
    rec: Option<&Recommendation>,
    tolerance: f64,
    r: &Reference,
    c: &conditioning::Conditioning,
) -> String {
    let cond = format!(
        "{{\"growth\": {}, \"horizon\": {}, \"lyapunov\": {}, \"perturbation\": {}, \"draws\": {}, \"ill_conditioned\": {}}}",
        json_number(c.growth),
        c.horizon(tolerance).map_or("null".into(), json_number),
        json_number(c.lyapunov),
        json_number(c.perturbation),
        c.draws,
        c.ill_conditioned(tolerance)
    );
    let Some(rec) = rec else {
        return format!(
            "{{\n  \"tolerance\": {},\n  \"integrator\": null,\n  \"reference_accuracy\": {},\n  \"conditioning\": {cond}\n}}\n",
            json_number(tolerance),
            json_number(r.accuracy)
        );
    };
    let setting = match &rec.setting {
        Setting::Adaptive { rtol, .. } => format!(
            "\"rtol\": {}, \"atol\": {}",
            json_number(*rtol),
            json_number(rtol * 1e-3)
        ),
        _ => format!("\"dt\": {}", rec.dt.map_or("null".into(), json_number)),
    };
    format!(
        "{{\n  \"tolerance\": {},\n  \"integrator\": \"{}\",\n  {setting},\n  \"predicted_error\": {},\n  \"confirmed_error\": {},\n  \"reference_accuracy\": {},\n  \"conditioning\": {cond},\n  \"cost\": {{\"evaluations\": {}, \"linear_solves\": {}, \"jacobian_assemblies\": {}, \"wall_min_s\": {}, \"wall_median_s\": {}}}\n}}\n",
        json_number(tolerance),
        rec.setting.name(),
        json_number(rec.predicted_error),
        json_number(rec.confirmed_error),
        json_number(r.accuracy),
        rec.counted.evaluations,
        rec.counted.solves,
        rec.counted.assemblies,
        json_number(rec.wall.0),
        json_number(rec.wall.1)
    )
}

/// The study on `loaded` into `dir`, for target error `tolerance` (m);
/// returns the path of `report.md` (`recommendation.json` and the CSVs
/// beside it).
pub fn report(
    loaded: &LoadedScene,
    tolerance: f64,
    dir: &Path,
    quick: bool,
    show_progress: bool,
) -> Result<PathBuf, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let started = std::time::Instant::now();
    let load_before = machine::load_average();
    let scene = &loaded.scene;
    let dt = scene.integrator.dt;
    let interval = 16.0 * dt;
    let intervals = ((scene.duration / interval).round() as usize).clamp(1, 400);
    let mut problem = problem_of(loaded, intervals, interval);
    let levels = if quick { 3 } else { 4 };
    let r = reference(&problem, 16, levels);
    if r.trajectory.is_empty() {
        return Err(format!(
            "{}: the reference run (DOP853, rtol 1e-12) failed on this scene",
            scene.name
        ));
    }
    problem.reference = r.trajectory.clone();
    problem.scale = study::extent(&problem.reference);
    problem.reference_accuracy = r.accuracy;
    problem.reference_kind = "DOP853, rtol 1e-12, atol 1e-15".into();
    problem.reference_check = format!(
        "RK4 at dt = {:.3e} s and {:.3e} s, Richardson-extrapolated",
        interval / 256.0,
        interval / 512.0
    );
    let cond = conditioning::measure(
        &problem,
        &Setting::Adaptive {
            name: "dop853".into(),
            rtol: 1e-12,
        },
        1e-10,
        if quick { 2 } else { 3 },
    );
    let per_output: Vec<usize> = if quick {
        vec![1, 2, 4, 8, 16, 32, 64]
    } else {
        vec![1, 2, 4, 8, 16, 32, 64, 128]
    };
    let rtols: Vec<f64> = if quick {
        vec![1e-3, 1e-5, 1e-7, 1e-9]
    } else {
        vec![1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
    };
    let settings = super::settings(&per_output, &rtols);
    let bar = super::progress(show_progress, settings.len() as u64);
    let repeats = if quick { 3 } else { 5 };
    let mut points = super::sweep(&problem, &settings, repeats, &bar);
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    study::classify(&mut points, problem.scale, problem.reference_accuracy);
    let ([time, evals], excluded) =
        work_precision_plots(dir, &scene.name, &points, problem.reference_accuracy)?;
    std::fs::write(dir.join("work-precision.csv"), super::points_csv(&points))
        .map_err(|e| e.to_string())?;
    let mut cond_csv = String::from("t,separation,growth\n");
    for (t, sep) in &cond.separation {
        let _ = writeln!(cond_csv, "{t},{sep},{}", sep / cond.perturbation);
    }
    std::fs::write(dir.join("conditioning.csv"), cond_csv).map_err(|e| e.to_string())?;

    let mut md = String::new();
    let _ = writeln!(md, "# Which integrator for `{}`?\n", scene.name);
    let _ = writeln!(
        md,
        "Scene file `{}`: {} particles, {} force objects, {} planes; {} s simulated, outputs every {} s ({} steps of the scene's dt = {} s). \
         Error: max over the {} output times and all particles of `|x − x_ref|` (m); the CSV also has the error at the final time.\n",
        loaded.file.display(),
        loaded.system.len(),
        loaded.system.forces().len(),
        loaded.system.planes().len(),
        problem.t_end,
        interval,
        16,
        dt,
        intervals + 1
    );
    let _ = writeln!(md, "## The reference, and how far to trust it\n");
    let _ = writeln!(
        md,
        "DOP853, rtol 1e-12, atol 1e-15 ({} force evaluations), checked by DOP853 without error control at halved steps:\n\n| h (s) | max difference to the level with 2h (m) |\n|---|---|",
        r.evaluations
    );
    for (h, d) in &r.halving {
        let _ = writeln!(md, "| {h:.3e} | {d:.3e} |");
    }
    let _ = writeln!(
        md,
        "\nFinest halving level against the adaptive reference: {:.3e} m. Independent check, {}: it differs from the reference by **{:.3e} m**. \
         **The reference's stated accuracy is {:.1e} m**: errors within 10× of it are `below-reference`{}.\n",
        r.adaptive_vs_fixed,
        problem.reference_check,
        r.check_difference,
        r.accuracy,
        if problem.collisions.is_some() {
            "; the scene has collisions, whose instants are located to the collision stepper's tolerance"
        } else {
            ""
        }
    );
    let _ = writeln!(md, "## Conditioning\n\n{}\n", cond.describe(tolerance));
    let _ = writeln!(md, "| t (s) | separation (m) | growth |\n|---|---|---|");
    let step = (cond.separation.len() / 10).max(1);
    for (t, sep) in cond.separation.iter().step_by(step) {
        let _ = writeln!(
            md,
            "| {t:.3} | {sep:.3e} | {:.3e} |",
            sep / cond.perturbation
        );
    }
    let _ = writeln!(
        md,
        "\n## Error against run time\n\n![]({time})\n![]({evals})\n\nFilled: `ok`; hollow: `below-reference`; grey band: the reference's floor (10× its stated accuracy). \
         Statuses: `diverged` (failed, non-finite, or error above the scene's scale {:.2} m), `not-converging` (the error does not fall by 10 % when dt halves or rtol tightens 100×), \
         `below-reference`, `ok`.\n\n{excluded}",
        problem.scale
    );
    if let Some(h) = cond.horizon(tolerance) {
        // The same runs judged over [0, horizon]: what a method can be held to.
        let mut within: Vec<Point> = points.iter().map(|p| p.until(h, interval)).collect();
        study::classify(&mut within, problem.scale, problem.reference_accuracy);
        let _ = writeln!(
            md,
            "### Within the horizon\n\nThe same runs with the error taken over [0, {h:.3}] s only (the horizon for {tolerance:.1e} m), where a method can be held to the reference:\n\n| integrator | status over [0, {h:.3}] s | error over [0, {h:.3}] s per setting, coarse to fine (m) | order |\n|---|---|---|---|"
        );
        for (n, o) in super::orders(&within) {
            let mine: Vec<&Point> = within.iter().filter(|p| p.integrator == n).collect();
            let ok = mine
                .iter()
                .filter(|p| p.status == study::Status::Ok)
                .count();
            let errs = mine
                .iter()
                .map(|p| {
                    if p.finished {
                        format!("{:.2e}", p.error)
                    } else {
                        "failed".into()
                    }
                })
                .collect::<Vec<_>>()
                .join(", ");
            let _ = writeln!(
                md,
                "| {n} | {ok} of {} `ok` | {errs} | {} |",
                mine.len(),
                o.cell()
            );
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(
        md,
        "Order per integrator (from `ok` runs; local orders per halving in brackets; `settled` when the last two agree within ±0.3; adaptive: against evaluations, and error against rtol):\n\n| integrator | order |\n|---|---|"
    );
    for (n, o) in super::orders(&points) {
        let _ = writeln!(md, "| {n} | {} |", o.cell());
    }

    // Recommendation.
    let target = tolerance.max(r.accuracy);
    let limit = 0.5 * target;
    let _ = writeln!(md, "\n## Recommendation for error ≤ {tolerance:.1e} m\n");
    if tolerance < r.accuracy {
        let _ = writeln!(
            md,
            "The requested error is below what the reference resolves ({:.1e} m); the recommendation uses {target:.1e} m.\n",
            r.accuracy
        );
    }
    if let Some(h) = cond.horizon(target) {
        let _ = writeln!(
            md,
            "The scene is ill-conditioned for this error: beyond t ≈ {h:.3} s round-off alone grows past {target:.1e} m, so the errors below measure agreement with the reference under its symmetries, not a guarantee.\n"
        );
    }
    let reaching = |name: &str| -> Option<&Point> {
        points
            .iter()
            .filter(|p| p.integrator == name && p.status.plotted() && p.error <= limit)
            .min_by(|a, b| a.wall_min.total_cmp(&b.wall_min))
    };
    let mut firsts: Vec<&Point> = fixed_methods()
        .into_iter()
        .chain(ADAPTIVE)
        .filter_map(reaching)
        .collect();
    firsts.sort_by(|a, b| a.wall_min.total_cmp(&b.wall_min));
    firsts.truncate(3);
    let refined: Vec<(Setting, Point, f64)> = firsts
        .iter()
        .map(|p| refine(&problem, p, &points, limit, 1))
        .collect();
    let rounds = if quick { 3 } else { 5 };
    let timed = interleaved(
        &problem,
        &refined.iter().map(|r| r.0.clone()).collect::<Vec<_>>(),
        rounds,
    );
    let counts: Vec<Counted> = refined.iter().map(|r| counted(&problem, &r.0)).collect();
    let winner = (0..refined.len()).min_by(|&a, &b| timed[a].0.total_cmp(&timed[b].0));
    let winner = winner.map(|w| {
        // Overlapping [min, median] ranges: the fewer counted operations win.
        (0..refined.len())
            .filter(|&j| timed[j].0 <= timed[w].1 && timed[w].0 <= timed[j].1)
            .min_by_key(|&j| counts[j].total())
            .unwrap_or(w)
    });
    let _ = writeln!(
        md,
        "Candidates (each method's cheapest `ok` sweep setting with error ≤ {limit:.1e} m, the target with a margin of 2, refined by bisection), timed in {rounds} interleaved rounds:\n\n| candidate | error (m) | predicted from the sweep (m) | wall min / median (s) | evaluations | linear solves | Jacobian assemblies |\n|---|---|---|---|---|---|---|"
    );
    for (k, (s, p, pred)) in refined.iter().enumerate() {
        let _ = writeln!(
            md,
            "| {} | {:.3e} | {pred:.3e} | {:.3e} / {:.3e} | {} | {} | {} |",
            describe(s, interval),
            p.error,
            timed[k].0,
            timed[k].1,
            counts[k].evaluations,
            counts[k].solves,
            counts[k].assemblies
        );
    }
    let rec = winner.map(|w| {
        let (s, _, pred) = &refined[w];
        // The confirmation: a fresh run of the setting against the reference.
        let confirm = study::measure(&problem, s, 1);
        Recommendation {
            setting: s.clone(),
            dt: confirm.dt,
            predicted_error: *pred,
            confirmed_error: confirm.error,
            counted: counts[w],
            wall: timed[w],
        }
    });
    match &rec {
        Some(rec) => {
            let _ = writeln!(
                md,
                "\n**Use {}**: confirmed error {:.3e} m (predicted {:.3e} m) in {:.3e} s (min of {rounds} rounds; median {:.3e} s), {} force evaluations. \
                 Run it as written: `phasespace run {} --integrator {}{}`.\n",
                describe(&rec.setting, interval),
                rec.confirmed_error,
                rec.predicted_error,
                rec.wall.0,
                rec.wall.1,
                rec.counted.evaluations,
                loaded.file.display(),
                rec.setting.name(),
                match &rec.setting {
                    Setting::Adaptive { rtol, .. } =>
                        format!(" --rtol {rtol:e} --atol {:e}", rtol * 1e-3),
                    _ => format!(" --dt {:e}", rec.dt.unwrap_or(dt)),
                }
            );
        }
        None => {
            let _ = writeln!(
                md,
                "\nNo `ok` setting of the sweep reaches {limit:.1e} m; use a smaller step or tolerance than swept.\n"
            );
        }
    }
    std::fs::write(
        dir.join("recommendation.json"),
        recommendation_json(rec.as_ref(), tolerance, &r, &cond),
    )
    .map_err(|e| e.to_string())?;

    let _ = writeln!(
        md,
        "| integrator | cheapest `ok` sweep setting with error ≤ {limit:.1e} m | its error (m) | min wall (s) | largest stable step (s) |\n|---|---|---|---|---|"
    );
    for name in fixed_methods().into_iter().chain(ADAPTIVE) {
        let mine: Vec<&Point> = points.iter().filter(|p| p.integrator == name).collect();
        let best = reaching(name);
        let stable = if ADAPTIVE.contains(&name) {
            "adaptive".to_string()
        } else {
            let ok_dt = mine
                .iter()
                .filter(|p| p.status.plotted())
                .filter_map(|p| p.dt)
                .fold(None, |acc: Option<f64>, d| {
                    Some(acc.map_or(d, |a| a.max(d)))
                });
            match ok_dt {
                None => {
                    let why = mine
                        .iter()
                        .find(|p| !p.status.plotted())
                        .map_or(String::new(), |p| {
                            format!(" (e.g. {}: {})", p.status.as_str(), p.reason)
                        });
                    format!("none: no `ok` run{why}")
                }
                Some(d) if (d - interval).abs() < 1e-12 * interval => {
                    format!("≥ {d:.3e} (the output interval, the largest swept)")
                }
                Some(d) => format!("{:.3e}", largest_stable_step(&problem, name, d, 2.0 * d)),
            }
        };
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {} | {stable} |",
            best.map_or("not reached".into(), study::setting_label),
            best.map_or("—".into(), |p| format!("{:.2e}", p.error)),
            best.map_or("—".into(), |p| format!("{:.3e}", p.wall_min)),
        );
    }
    let _ = writeln!(
        md,
        "\nLargest stable step: bisection on dt (to 5 %) above the largest `ok` sweep step; a step is stable when its run and the run at half of it are `ok` or `below-reference`.\n\n{}\n\nReport computed in {:.1} s.",
        machine::header(&load_before),
        started.elapsed().as_secs_f64()
    );
    let p = dir.join("report.md");
    std::fs::write(&p, md).map_err(|e| e.to_string())?;
    Ok(p)
}
