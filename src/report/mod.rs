//! Reports of error against run time and of stability: `phasespace report`.
//!
//! * [`general`] — the built-in study: work-precision diagrams (maximum
//!   position error against wall time and against force evaluations,
//!   log–log, one line per integrator) on problems whose references state
//!   their method and accuracy, checked by a second, independent method
//!   ([`problems`]); every run's status ([`study::classify`]: `ok`,
//!   `diverged`, `not-converging`, `below-reference`), only `ok` and
//!   `below-reference` runs drawn; the order verdict of every integrator
//!   on every problem ([`study::order_verdict`]); each problem's
//!   conditioning ([`conditioning`]); the stability map of the stiff chain
//!   with its damped theoretical limit and the boundary bisected per row
//!   ([`stability`]); the survival table of the extreme scenes
//!   ([`extreme`]); and what each example scene leaves out
//!   ([`leaves_out`]). Timings come from interleaved rounds ([`sweep`]),
//!   with the machine and its load in the report ([`machine`]).
//! * [`user`] — the same study on a user's scene file, whose reference is
//!   computed and checked ([`user::reference`]), ending with a
//!   recommendation refined by bisection, confirmed by a fresh run and
//!   written to `recommendation.json`.
//!
//! Everything goes into one folder: `report.md`, one SVG per plot and a CSV
//! of every measured point.

pub mod conditioning;
pub mod extreme;
pub mod leaves_out;
pub mod machine;
pub mod problems;
pub mod stability;
pub mod study;
pub mod user;

use crate::plot::{self, LineChart, Series, StabilityMap};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use study::{Point, Problem, Setting};

/// Sizes of a report.
#[derive(Clone, Debug)]
pub struct Config {
    /// Steps per output interval swept by fixed-step methods.
    pub per_output: Vec<usize>,
    /// Tolerances swept by adaptive methods.
    pub rtols: Vec<f64>,
    /// Timed runs per point (median).
    pub repeats: usize,
    /// Cloth size, duration and reference resolution.
    pub cloth: (usize, f64, usize),
    /// Steps per output swept on the cloth (it needs small steps).
    pub cloth_per_output: Vec<usize>,
    /// Stiffness values of the stability map.
    pub ks: Vec<f64>,
    /// Step sizes of the stability map.
    pub dts: Vec<f64>,
    /// Particles of the stiff chain.
    pub chain: usize,
    /// Steps and repeats of the "leaves out" timing.
    pub cost_steps: (usize, usize),
    /// Fraction of each extreme scene's duration simulated (1 in the
    /// reports; tests take less).
    pub extreme_time: f64,
    /// Random draws of the conditioning study ([`conditioning`]).
    pub conditioning_draws: usize,
}

fn logspace(a: f64, b: f64, per_decade: usize) -> Vec<f64> {
    let n = ((b / a).log10() * per_decade as f64).round() as usize;
    (0..=n)
        .map(|k| a * 10f64.powf(k as f64 / per_decade as f64))
        .collect()
}

impl Config {
    /// `--quick`: the small sweep (cloth-8, half a decade per stability
    /// cell, 3 timing rounds).
    pub fn quick() -> Self {
        Self {
            per_output: vec![1, 2, 4, 8, 16, 32],
            rtols: vec![1e-3, 1e-5, 1e-7, 1e-9],
            repeats: 3,
            cloth: (8, 0.2, 2048),
            cloth_per_output: vec![16, 32, 64, 128, 256],
            ks: logspace(1e3, 1e7, 1),
            dts: logspace(1e-6, 1e-2, 2),
            chain: 20,
            cost_steps: (300, 3),
            extreme_time: 1.0,
            conditioning_draws: 3,
        }
    }

    /// The full report: the large sweep (cloth-32, a quarter decade per
    /// stability cell, 5 timing rounds).
    pub fn full() -> Self {
        Self {
            per_output: vec![1, 2, 4, 8, 16, 32, 64, 128, 256],
            rtols: logspace(1e-12, 1e-3, 1).into_iter().rev().collect(),
            repeats: 5,
            cloth: (32, 0.5, 4096),
            cloth_per_output: vec![16, 32, 64, 128, 256, 512],
            ks: logspace(1e3, 1e7, 2),
            dts: logspace(1e-6, 1e-2, 4),
            chain: 20,
            cost_steps: (2000, 5),
            extreme_time: 1.0,
            conditioning_draws: 3,
        }
    }

    /// A tiny configuration for tests.
    pub fn tiny() -> Self {
        Self {
            per_output: vec![1, 2, 4],
            rtols: vec![1e-4, 1e-6],
            repeats: 1,
            cloth: (4, 0.05, 64),
            cloth_per_output: vec![16, 32],
            ks: vec![1e3, 1e5],
            dts: vec![1e-5, 1e-3],
            chain: 5,
            cost_steps: (10, 1),
            extreme_time: 0.02,
            conditioning_draws: 2,
        }
    }
}

/// Fixed-step integrators (every runtime name without error control).
pub fn fixed_methods() -> Vec<&'static str> {
    crate::integrator_names()
        .filter(|n| !matches!(*n, "dopri5" | "dop853"))
        .collect()
}

/// Adaptive integrators.
pub const ADAPTIVE: [&str; 2] = ["dopri5", "dop853"];

/// Every setting of the sweep.
pub fn settings(per_output: &[usize], rtols: &[f64]) -> Vec<Setting> {
    let mut s = Vec::new();
    for name in fixed_methods() {
        for &m in per_output {
            s.push(Setting::Fixed {
                name: name.into(),
                per_output: m,
            });
        }
    }
    for name in ADAPTIVE {
        for &rtol in rtols {
            s.push(Setting::Adaptive {
                name: name.into(),
                rtol,
            });
        }
    }
    s
}

/// A progress bar over `n` tasks (hidden off a terminal and in CI).
pub(crate) fn progress(show: bool, n: u64) -> Option<indicatif::ProgressBar> {
    crate::run::progress_bar(show, n, 0)
}

/// Run the whole sweep on `problem` in `rounds` interleaved rounds
/// (`ABCABC…`, so that a change of the machine's load hits every setting
/// alike): the point of each setting carries the minimum and median wall
/// time over its rounds. A setting whose run failed, or cost over a
/// second, is not repeated (its timing noise is small next to its cost).
pub fn sweep(
    problem: &Problem,
    settings: &[Setting],
    rounds: usize,
    bar: &Option<indicatif::ProgressBar>,
) -> Vec<Point> {
    let mut points: Vec<Point> = settings
        .iter()
        .map(|s| {
            let p = study::measure(problem, s, 1);
            if let Some(b) = bar {
                b.inc(1);
            }
            p
        })
        .collect();
    let mut walls: Vec<Vec<f64>> = points.iter().map(|p| vec![p.wall]).collect();
    for _ in 1..rounds.max(1) {
        for (k, s) in settings.iter().enumerate() {
            if points[k].finished && points[k].wall <= 1.0 {
                walls[k].push(study::trajectory(problem, s).2);
            }
        }
    }
    for (p, w) in points.iter_mut().zip(walls.iter_mut()) {
        w.sort_by(f64::total_cmp);
        p.wall_min = w[0];
        p.wall = w[w.len() / 2];
    }
    points
}

/// CSV of points: one row per run, with its status and why.
pub fn points_csv(points: &[Point]) -> String {
    let mut s = String::from(
        "problem,integrator,dt,rtol,atol,max_error,final_error,median_wall_s,min_wall_s,evaluations,finished,status,reason\n",
    );
    for p in points {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            p.problem,
            p.integrator,
            p.dt.map_or(String::new(), |d| d.to_string()),
            p.rtol.map_or(String::new(), |d| d.to_string()),
            p.rtol.map_or(String::new(), |d| (d * 1e-3).to_string()),
            p.error,
            p.final_error,
            p.wall,
            p.wall_min,
            p.evaluations,
            p.finished,
            p.status.as_str(),
            p.reason.replace(',', ";")
        );
    }
    s
}

/// The two work-precision plots of one problem; returns their file names
/// and the markdown under them. Only `ok` (filled) and `below-reference`
/// (hollow) points are drawn, over the reference's floor (shaded, the
/// reference's stated accuracy × 10); the axes span them alone. The other
/// runs are listed under the plot with their reason, and a method with no
/// `ok` point is named.
pub fn work_precision_plots(
    dir: &Path,
    problem: &str,
    points: &[Point],
    reference_accuracy: f64,
) -> Result<([String; 2], String), String> {
    let mut names: Vec<&str> = Vec::new();
    for p in points {
        if !names.contains(&p.integrator.as_str()) {
            names.push(&p.integrator);
        }
    }
    let drawn = |n: &str| -> Vec<&Point> {
        points
            .iter()
            .filter(|p| p.integrator == n && p.status.plotted())
            .collect()
    };
    let series = |cost: &dyn Fn(&Point) -> f64| -> Vec<Series> {
        names
            .iter()
            .map(|n| Series {
                label: n.to_string(),
                points: drawn(n).iter().map(|p| (cost(p), p.error)).collect(),
                markers: true,
            })
            .collect()
    };
    let marks = plot::Marks {
        hollow: names
            .iter()
            .map(|n| {
                drawn(n)
                    .iter()
                    .map(|p| p.status == study::Status::BelowReference)
                    .collect()
            })
            .collect(),
        floor: Some(10.0 * reference_accuracy),
        floor_label: "reference floor (10× its accuracy)".into(),
    };
    let time = format!("work-precision-{problem}-time.svg");
    let evals = format!("work-precision-{problem}-evaluations.svg");
    plot::line_chart_marked(
        &dir.join(&time),
        &LineChart {
            title: format!("{problem}: max position error against median wall time"),
            x_label: "median wall time (s)".into(),
            y_label: "max position error (m)".into(),
            log_x: true,
            log_y: true,
            series: series(&|p| p.wall.max(1e-7)),
        },
        &marks,
    )?;
    plot::line_chart_marked(
        &dir.join(&evals),
        &LineChart {
            title: format!("{problem}: max position error against force evaluations"),
            x_label: "force evaluations".into(),
            y_label: "max position error (m)".into(),
            log_x: true,
            log_y: true,
            series: series(&|p| p.evaluations as f64),
        },
        &marks,
    )?;
    Ok(([time, evals], excluded_text(points)))
}

/// The markdown list of the runs a plot leaves out, and of the methods
/// without an `ok` run.
pub fn excluded_text(points: &[Point]) -> String {
    let mut md = String::new();
    let left: Vec<&Point> = points.iter().filter(|p| !p.status.plotted()).collect();
    if !left.is_empty() {
        let _ = writeln!(md, "Not plotted ({} runs):\n", left.len());
        for p in left {
            let _ = writeln!(
                md,
                "- {} {}: **{}**, {}",
                p.integrator,
                study::setting_label(p),
                p.status.as_str(),
                p.reason
            );
        }
        let _ = writeln!(md);
    }
    let mut names: Vec<&str> = Vec::new();
    for p in points {
        if !names.contains(&p.integrator.as_str()) {
            names.push(&p.integrator);
        }
    }
    for n in names {
        if !points
            .iter()
            .any(|p| p.integrator == n && p.status == study::Status::Ok)
        {
            let _ = writeln!(md, "**{n} has no `ok` run on this problem.**\n");
        }
    }
    md
}

/// The order verdict per integrator of one problem's (classified) points.
pub fn orders(points: &[Point]) -> Vec<(String, study::OrderVerdict)> {
    let mut names: Vec<String> = Vec::new();
    for p in points {
        if !names.contains(&p.integrator) {
            names.push(p.integrator.clone());
        }
    }
    names
        .into_iter()
        .map(|n| {
            let mine: Vec<Point> = points
                .iter()
                .filter(|p| p.integrator == n)
                .cloned()
                .collect();
            (n, study::order_verdict(&mine))
        })
        .collect()
}

/// The markdown of a problem's reference: its method, the independent
/// check, and their difference (the stated accuracy).
pub fn reference_text(problem: &Problem) -> String {
    format!(
        "Reference: {}. Independent check: {}. Largest difference over the output times: **{:.2e} m** — the reference's stated accuracy; errors within 10× of it are `below-reference`. Scale: {:.3} m (an error above it is `diverged`).\n",
        problem.reference_kind, problem.reference_check, problem.reference_accuracy, problem.scale
    )
}

fn write(dir: &Path, name: &str, text: &str) -> Result<PathBuf, String> {
    let p = dir.join(name);
    std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(p)
}

/// The survival table of the extreme scenes ([`extreme`]) into `md`, and
/// `extreme.csv`.
fn extreme_table(
    dir: &Path,
    md: &mut String,
    cases: &[extreme::Case],
    bar: &Option<indicatif::ProgressBar>,
) -> Result<(), String> {
    let names: Vec<&'static str> = crate::integrator_names().collect();
    let _ = writeln!(
        md,
        "\n### Extreme scenes\n\nThe extreme scenes (`sim::scenes::stiff`), each at one step, every integrator wrapped in the blow-up guard (`integrate::Guarded`). \
         None of them has an energy source, so a method **survives** when every step is accepted: the state stays finite and the total energy never exceeds `E₀ + 10·max(|E₀|, T₀, V_e₀)` \
         (room for a stable symplectic method's bounded oscillation; an instability grows geometrically past it). \
         ✓: survived (final energy change over that scale, wall time); ✗: the typed error and the simulated time it struck. \
         `h ω_max` is the step times the scene's highest undamped frequency at its start. The undamped explicit limits are 2 for symplectic Euler and Verlet, 2.83 for RK4, none for Euler and midpoint; damping lowers the limit of symplectic Euler and Verlet (to `(√(c² + 4ω²) − c)/ω²` for damping rate `c`) and gives Euler and midpoint one, so these are not the binding limits of a damped scene (the stiff chain's are measured against its damped theory above). Adaptive methods take the step as their output interval.\n"
    );
    let _ = write!(md, "| scene | step (h ω_max) | duration |");
    for n in &names {
        let _ = write!(md, " {n} |");
    }
    let _ = writeln!(md, "\n|---|---|---|{}", "---|".repeat(names.len()));
    let mut csv = String::from(
        "scene,integrator,dt,h_omega_max,duration,survived,outcome,time,energy_change,wall_s,evaluations,error\n",
    );
    let mut survivors = Vec::new();
    for case in cases {
        let _ = write!(
            md,
            "| {} ({}) | {:.3e} s ({:.3}) | {} s |",
            case.name, case.what, case.dt, case.h_omega, case.duration
        );
        let mut alive = Vec::new();
        for name in &names {
            let cell = extreme::run(case, name);
            if let Some(b) = bar {
                b.inc(1);
            }
            let Some(cell) = cell else {
                let _ = write!(md, " — |");
                continue;
            };
            let (text, outcome, time, change, error) = match &cell.outcome {
                extreme::Outcome::Survived { energy_change } => (
                    format!("✓ {energy_change:+.1e}, {:.2} s", cell.wall),
                    "survived".to_string(),
                    String::new(),
                    energy_change.to_string(),
                    String::new(),
                ),
                extreme::Outcome::Failed { time, what, error } => (
                    format!("✗ {what} at t = {time:.3e} s"),
                    what.clone(),
                    time.to_string(),
                    String::new(),
                    error.replace(',', ";"),
                ),
            };
            if cell.survived() {
                alive.push(*name);
            }
            let _ = write!(md, " {text} |");
            let _ = writeln!(
                csv,
                "{},{name},{},{},{},{},{outcome},{time},{change},{},{},{error}",
                case.name,
                case.dt,
                case.h_omega,
                case.duration,
                cell.survived(),
                cell.wall,
                cell.evaluations
            );
        }
        let _ = writeln!(md);
        survivors.push((case.name, alive));
    }
    let _ = writeln!(md, "\nSurvivors per scene:\n");
    for (scene, alive) in survivors {
        let _ = writeln!(
            md,
            "- {scene}: {}",
            if alive.is_empty() {
                "none".to_string()
            } else {
                alive.join(", ")
            }
        );
    }
    let _ = writeln!(md);
    write(dir, "extreme.csv", &csv)?;
    Ok(())
}

/// The built-in report into `dir`; returns the path of `report.md`.
pub fn general(
    dir: &Path,
    config: &Config,
    scenes_dir: &Path,
    show_progress: bool,
) -> Result<PathBuf, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let started = std::time::Instant::now();
    let load_before = machine::load_average();
    let mut md = String::new();
    let _ = writeln!(md, "# phasespace report\n");
    let _ = writeln!(
        md,
        "Error against run time, stability, and what each scene leaves out. Every number below is in a CSV beside this file.\n"
    );
    // 1. Work-precision.
    let _ = writeln!(md, "## Error against run time\n");
    let _ = writeln!(
        md,
        "Error: maximum over the output times and particles of `|x − x_ref|` (m); the CSV also has the error at the final time. Cost: wall time over {} interleaved rounds of the whole sweep (median plotted, minimum in the CSV), and force evaluations. \
         Fixed-step methods take `m` steps per output interval (`m` in {:?}); adaptive ones are swept over `rtol` in {:?} with `atol = rtol·1e-3`.\n",
        config.repeats, config.per_output, config.rtols
    );
    let problems: Vec<(Problem, Vec<Setting>)> = {
        let all = settings(&config.per_output, &config.rtols);
        let (n, t, fine) = config.cloth;
        let cloth_settings = settings(&config.cloth_per_output, &config.rtols);
        vec![
            (problems::oscillator(), all.clone()),
            (problems::projectile(), all.clone()),
            (problems::pendulum(), all.clone()),
            (problems::cloth(n, t, fine), cloth_settings),
        ]
    };
    let extreme_cases =
        extreme::cases(config.extreme_time).map_err(|e| format!("extreme scenes: {e}"))?;
    let total: u64 = problems.iter().map(|(_, s)| s.len() as u64).sum::<u64>()
        + (config.ks.len() * config.dts.len() * fixed_methods().len()) as u64
        + (extreme_cases.len() * crate::integrator_names().count()) as u64;
    let bar = progress(show_progress, total);
    let mut all_points = Vec::new();
    let mut order_rows = Vec::new();
    let mut cond_csv = String::from("problem,t,separation,growth\n");
    for (problem, s) in &problems {
        let mut points = sweep(problem, s, config.repeats, &bar);
        study::classify(&mut points, problem.scale, problem.reference_accuracy);
        let ([time, evals], excluded) =
            work_precision_plots(dir, &problem.name, &points, problem.reference_accuracy)?;
        let _ = writeln!(
            md,
            "### {}\n\n{}\n![]({time})\n![]({evals})\n\nFilled: `ok`; hollow: `below-reference`; grey band: the reference's floor.\n\n{excluded}",
            problem.name,
            reference_text(problem)
        );
        let c = conditioning::measure(
            problem,
            &Setting::Adaptive {
                name: "dop853".into(),
                rtol: 1e-12,
            },
            1e-10,
            config.conditioning_draws,
        );
        let _ = writeln!(md, "Conditioning: {}\n", c.describe(1e-6));
        for (t, sep) in &c.separation {
            let _ = writeln!(
                cond_csv,
                "{},{t},{sep},{}",
                problem.name,
                sep / c.perturbation
            );
        }
        for (name, order) in orders(&points) {
            order_rows.push((problem.name.clone(), name, order));
        }
        all_points.extend(points);
    }
    write(dir, "conditioning.csv", &cond_csv)?;
    write(dir, "work-precision.csv", &points_csv(&all_points))?;
    let _ = writeln!(md, "### Measured order of convergence\n");
    let _ = writeln!(
        md,
        "From `ok` runs only. Fixed step: the local order `ln(e(h)/e(h/2))/ln 2` of each halving (in brackets, coarse to fine), and the order when the last two agree within ±0.3 (`settled`). \
         Adaptive: minus the slope of log error against log evaluations, and the slope of log error against log rtol; `stability-bound` when the evaluations stay within 2× across two or more decades of rtol, growing at most half as fast as accuracy would make them (`rtol^(−1/q)`, q = 5 or 8) \
         (the step is set by stability, not accuracy, and no order is measured). No order outside [0.5, 12] is given without a label.\n"
    );
    let mut names: Vec<String> = Vec::new();
    for (_, n, _) in &order_rows {
        if !names.contains(n) {
            names.push(n.clone());
        }
    }
    let _ = write!(md, "| integrator |");
    for (p, _) in &problems {
        let _ = write!(md, " {} |", p.name);
    }
    let _ = writeln!(md, "\n|---|{}", "---|".repeat(problems.len()));
    let mut order_csv =
        String::from("problem,integrator,order,label,local_orders,error_vs_rtol_slope\n");
    for n in &names {
        let _ = write!(md, "| {n} |");
        for (p, _) in &problems {
            let o = order_rows
                .iter()
                .find(|(q, m, _)| *q == p.name && m == n)
                .map(|r| &r.2);
            let _ = write!(md, " {} |", o.map_or("—".into(), |o| o.cell()));
            if let Some(o) = o {
                let _ = writeln!(
                    order_csv,
                    "{},{n},{},{},{},{}",
                    p.name,
                    o.order.map_or(String::new(), |v| v.to_string()),
                    o.label,
                    o.local
                        .iter()
                        .map(|v| format!("{v:.3}"))
                        .collect::<Vec<_>>()
                        .join(" "),
                    o.rtol_slope.map_or(String::new(), |v| v.to_string())
                );
            }
        }
        let _ = writeln!(md);
    }
    write(dir, "orders.csv", &order_csv)?;

    // 2. Stability.
    let _ = writeln!(md, "\n## Stability on the stiff chain\n");
    let _ = writeln!(
        md,
        "chain of {} particles (m = 1e-3 kg, kd = 10 N·s/m); green: 2000 steps stay finite and every speed below 100 m/s; red: not. \
         Black: the theoretical limit `h*(ks)` of the fastest mode **with its damping** (`ẍ = −ω²x − (kd/ks)ω²ẋ`, the binding limit), `ω_max = 2√(ks/m) sin((2n−1)π/(4n+2))` (see `report::stability`); the undamped limit is in the table below the maps. \
         Adaptive methods are not mapped: their controller keeps the step inside the stability region (at the cost of evaluations).\n",
        config.chain
    );
    let mut stab_csv = String::from("integrator,ks,dt,stable,theoretical_limit_dt\n");
    for name in fixed_methods() {
        let mut cells = Vec::new();
        for &ks in &config.ks {
            let limit = stability::limit(name, config.chain, ks);
            let mut row = Vec::new();
            for &dt in &config.dts {
                let st = stability::stable(name, config.chain, ks, dt);
                let _ = writeln!(
                    stab_csv,
                    "{name},{ks},{dt},{},{}",
                    st.map_or("".into(), |b| b.to_string()),
                    limit.map_or(String::new(), |l| l.to_string())
                );
                row.push(st);
                if let Some(b) = &bar {
                    b.inc(1);
                }
            }
            cells.push(row);
        }
        let fine_ks = logspace(config.ks[0], config.ks[config.ks.len() - 1], 8);
        let limit: Vec<(f64, f64)> = fine_ks
            .iter()
            .filter_map(|&ks| Some((stability::limit(name, config.chain, ks)?, ks)))
            .collect();
        let file = format!("stability-{name}.svg");
        plot::stability_map(
            &dir.join(&file),
            &StabilityMap {
                title: format!("{name} on the stiff chain"),
                xs: config.dts.clone(),
                ys: config.ks.clone(),
                cells,
                limit,
                x_label: "dt (s)".into(),
                y_label: "ks (N/m)".into(),
            },
        )?;
        let _ = writeln!(md, "![]({file})");
    }
    write(dir, "stability.csv", &stab_csv)?;
    let _ = writeln!(
        md,
        "\nThe boundary per ks row, measured by bisection on dt (to 2 %) on the simulated chain, against the theoretical limit with damping (the binding one; the line of the maps) and without it:\n\n| integrator | ks (N/m) | h* with damping (s) | h* undamped (s) | measured (s) | measured / theory |\n|---|---|---|---|---|---|"
    );
    let mut limits_csv =
        String::from("integrator,ks,theory_damped_dt,theory_undamped_dt,measured_dt,ratio\n");
    for name in fixed_methods() {
        for &ks in &config.ks {
            let theory = stability::limit(name, config.chain, ks);
            let undamped = stability::undamped_limit(name, config.chain, ks);
            let measured = stability::measured_limit(name, config.chain, ks);
            let ratio = match (measured, theory) {
                (Some(m), Some(t)) => Some(m / t),
                _ => None,
            };
            let f = |v: Option<f64>| {
                v.map_or("none below h ω = 1e3".to_string(), |v| format!("{v:.3e}"))
            };
            let _ = writeln!(
                md,
                "| {name} | {ks:.0e} | {} | {} | {} | {} |",
                f(theory),
                f(undamped),
                measured.map_or(
                    if theory.is_none() {
                        "not bisected (no limit in theory)".to_string()
                    } else {
                        "no bracket found".to_string()
                    },
                    |v| format!("{v:.3e}")
                ),
                ratio.map_or("—".into(), |r| format!("{r:.3}"))
            );
            let o = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
            let _ = writeln!(
                limits_csv,
                "{name},{ks},{},{},{},{}",
                o(theory),
                o(undamped),
                o(measured),
                o(ratio)
            );
        }
    }
    write(dir, "stability-limits.csv", &limits_csv)?;
    extreme_table(dir, &mut md, &extreme_cases, &bar)?;

    // 3. What a scene leaves out.
    let _ = writeln!(md, "## What a scene leaves out\n");
    let _ = writeln!(
        md,
        "Each example scene runs only the passes it needs. Cost of a step (µs, median of {} runs of {} steps) as loaded, with a collision pass it does not need (a plane far away and the collision stepper), \
         with a spatial grid it does not need (a zero-stiffness pair force on every particle reaching the smallest initial particle distance: the grid is rebuilt and scanned every evaluation, the motion is unchanged), \
         and with the force Jacobians (second derivatives) assembled every step as an implicit integrator would. (needed): the scene uses that pass.\n",
        config.cost_steps.1, config.cost_steps.0
    );
    let _ = writeln!(
        md,
        "| scene | force groups | collisions | spatial grid | second derivatives | µs/step as loaded | + collision pass | + spatial grid | + Jacobians |\n|---|---|---|---|---|---|---|---|---|"
    );
    let mut cost_csv =
        String::from("scene,us_per_step,us_with_collisions,us_with_grid,us_with_jacobians\n");
    let mut files: Vec<PathBuf> = std::fs::read_dir(scenes_dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.retain(|f| f.extension().is_some_and(|x| x == "ron"));
    files.sort();
    for f in files {
        let loaded = crate::scene::load(&f).map_err(|e| e.to_string())?;
        let row = leaves_out::measure(&loaded, config.cost_steps.0, config.cost_steps.1);
        let get = |k: &str| {
            row.passes
                .iter()
                .find(|(p, _)| p == k)
                .map_or(String::new(), |(_, v)| v.clone())
        };
        let ratio = |v: f64| format!("{v:.1} (×{:.2})", v / row.base_us);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:.1} | {} | {} | {} |",
            row.scene,
            get("force groups"),
            get("collisions"),
            get("spatial grid"),
            get("second derivatives"),
            row.base_us,
            row.with_collisions_us.map_or("(needed)".into(), ratio),
            row.with_grid_us.map_or("(needed)".into(), ratio),
            ratio(row.with_jacobians_us)
        );
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        let _ = writeln!(
            cost_csv,
            "{},{},{},{},{}",
            row.scene,
            row.base_us,
            opt(row.with_collisions_us),
            opt(row.with_grid_us),
            row.with_jacobians_us
        );
    }
    write(dir, "leaves-out.csv", &cost_csv)?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let _ = writeln!(
        md,
        "\n{}\n\nReport computed in {:.1} s.",
        machine::header(&load_before),
        started.elapsed().as_secs_f64()
    );
    write(dir, "report.md", &md)
}
