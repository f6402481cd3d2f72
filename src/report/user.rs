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
//! # The sweep and the recommendation
//!
//! Output interval `Δ = 16 dt` (the scene's step); fixed-step methods take
//! `m` steps per interval (`dt_m = Δ / m`, from `16 dt` down); adaptive
//! methods sweep `rtol`. The recommendation is the setting of least median
//! wall time whose error is at most the requested `E`, and for each
//! fixed-step method the largest step of the sweep that stays stable (the
//! run finishes and its error stays below the size of the scene).

use super::study::{self, Point, Problem, Setting, Trajectory};
use super::{fixed_methods, work_precision_plots, ADAPTIVE};
use crate::scene::{CollisionPolicy, LoadedScene};
use phasespace_sim::collide::Policy;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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
    Reference {
        trajectory: traj,
        halving,
        adaptive_vs_fixed,
        trust: last.max(adaptive_vs_fixed),
        evaluations,
    }
}

/// The study on `loaded` into `dir`, for target error `tolerance` (m);
/// returns the path of `report.md`.
pub fn report(
    loaded: &LoadedScene,
    tolerance: f64,
    dir: &Path,
    quick: bool,
    show_progress: bool,
) -> Result<PathBuf, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let started = std::time::Instant::now();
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
    let points = super::sweep(&problem, &settings, if quick { 1 } else { 3 }, &bar);
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let [time, evals] = work_precision_plots(dir, &scene.name, &points)?;
    std::fs::write(dir.join("work-precision.csv"), super::points_csv(&points))
        .map_err(|e| e.to_string())?;

    let size = {
        let x = loaded.system.positions();
        let (mut lo, mut hi) = (x[0], x[0]);
        for p in x {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (hi - lo).norm().max(1e-3)
    };
    let mut md = String::new();
    let _ = writeln!(md, "# Which integrator for `{}`?\n", scene.name);
    let _ = writeln!(
        md,
        "Scene file `{}`: {} particles, {} force objects, {} planes; {} s simulated, outputs every {} s ({} steps of the scene's dt = {} s). \
         Error: max over the {} output times and all particles of `|x − x_ref|` (m).\n",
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
        "\nFinest halving level against the adaptive reference: {:.3e} m. **The reference is trusted to {:.1e} m**: errors below that are not resolved{}.\n",
        r.adaptive_vs_fixed,
        r.trust,
        if problem.collisions.is_some() {
            "; the scene has collisions, whose instants are located to the collision stepper's tolerance"
        } else {
            ""
        }
    );
    let _ = writeln!(
        md,
        "## Error against run time\n\n![]({time})\n![]({evals})\n"
    );
    let _ = writeln!(
        md,
        "Measured order per integrator:\n\n| integrator | order |\n|---|---|"
    );
    for (n, o) in super::orders(&points) {
        let _ = writeln!(
            md,
            "| {n} | {} |",
            o.map_or("—".into(), |o| format!("{o:.2}"))
        );
    }
    // Recommendation.
    let target = tolerance.max(r.trust);
    let _ = writeln!(md, "\n## Recommendation for error ≤ {tolerance:.1e} m\n");
    if tolerance < r.trust {
        let _ = writeln!(
            md,
            "The requested error is below what the reference resolves ({:.1e} m); the recommendation uses {target:.1e} m.\n",
            r.trust
        );
    }
    let describe = |p: &Point| match (p.dt, p.rtol) {
        (Some(dt), _) => format!("`{}` with dt = {dt:.3e} s", p.integrator),
        (_, Some(rtol)) => format!("`{}` with rtol = {rtol:.0e}", p.integrator),
        _ => p.integrator.clone(),
    };
    let reaching: Vec<&Point> = points
        .iter()
        .filter(|p| p.finished && p.error <= target)
        .collect();
    match reaching.iter().min_by(|a, b| a.wall.total_cmp(&b.wall)) {
        Some(best) => {
            let _ = writeln!(
                md,
                "**Use {}**: error {:.2e} m in {:.3e} s ({} force evaluations), the cheapest of the sweep that reaches it.\n",
                describe(best),
                best.error,
                best.wall,
                best.evaluations
            );
        }
        None => {
            let _ = writeln!(
                md,
                "No setting of the sweep reaches it; use a smaller step or tolerance than swept.\n"
            );
        }
    }
    let _ = writeln!(
        md,
        "| integrator | cheapest setting reaching the error | its error (m) | wall (s) | largest stable step of the sweep (s) |\n|---|---|---|---|---|"
    );
    for name in fixed_methods().into_iter().chain(ADAPTIVE) {
        let mine: Vec<&Point> = points.iter().filter(|p| p.integrator == name).collect();
        let best = mine
            .iter()
            .filter(|p| p.finished && p.error <= target)
            .min_by(|a, b| a.wall.total_cmp(&b.wall));
        let stable = mine
            .iter()
            .filter(|p| p.finished && p.error < size && p.dt.is_some())
            .filter_map(|p| p.dt)
            .fold(None, |acc: Option<f64>, d| {
                Some(acc.map_or(d, |a| a.max(d)))
            });
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {} | {} |",
            best.map_or("not reached".into(), |p| describe(p)),
            best.map_or("—".into(), |p| format!("{:.2e}", p.error)),
            best.map_or("—".into(), |p| format!("{:.3e}", p.wall)),
            if ADAPTIVE.contains(&name) {
                "adaptive".to_string()
            } else {
                stable.map_or("none in the sweep".into(), |d| {
                    if (d - interval).abs() < 1e-15 {
                        format!("≥ {d:.3e} (the largest swept)")
                    } else {
                        format!("{d:.3e}")
                    }
                })
            }
        );
    }
    let _ = writeln!(
        md,
        "\nStable: the run finishes and its error stays below the scene's size ({size:.2} m); steps are swept by factors of 2, so the limit lies below twice the step shown.\n\nReport computed in {:.1} s.",
        started.elapsed().as_secs_f64()
    );
    let p = dir.join("report.md");
    std::fs::write(&p, md).map_err(|e| e.to_string())?;
    Ok(p)
}
