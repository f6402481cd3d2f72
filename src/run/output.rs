//! The files a run writes into its output folder.
//!
//! | file | contents |
//! |---|---|
//! | `summary.md` | final time, steps, force evaluations, wall time, energy drift, passes; where and why a stopped run stopped |
//! | `energy.csv` | `t,kinetic,gravitational,elastic,total` per sample (streamed, [`record`](super::record)) |
//! | `trajectory.csv` | `t,particle,x,y,z,vx,vy,vz` per sample and particle (streamed) |
//! | `energy.svg` | kinetic, potential and total energy over time |
//! | `animation.gif` | the particles and springs, from [`render::Camera`](crate::render::Camera) |
//!
//! `--no-pictures` leaves out the SVG and the GIF. Every file is written
//! under a temporary name and renamed into place ([`atomic`](super::atomic)),
//! and every error names the file.
//!
//! Numbers in the CSV files are written with Rust's shortest round-trip
//! formatting, so they read back to the same `f64`; a non-finite energy is
//! written as `inf` or `NaN` there, and the summary says from when.

use super::RunResult;
use crate::plot::{self, LineChart, Series};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A number for the summary, or what it is when it is not finite.
fn number(v: f64, precision: usize) -> String {
    if v.is_finite() {
        format!("{v:.precision$e}")
    } else {
        format!("not finite ({v})")
    }
}

/// The summary as Markdown.
pub fn summary(run: &RunResult) -> String {
    let s = &run.scene;
    let mut out = String::new();
    let _ = writeln!(out, "# Run of `{}`\n", s.name);
    if !s.description.is_empty() {
        let _ = writeln!(out, "{}\n", s.description);
    }
    if let Some(stop) = &run.stopped {
        let _ = writeln!(
            out,
            "**Stopped at step {} of {} (t = {} s): {}.** The outputs hold the run up to the last finite state{}.\n",
            stop.step + 1,
            run.total_steps,
            stop.time,
            stop.error,
            match &stop.checkpoint {
                Some(c) => format!(", saved in `{}`", c.display()),
                None => String::new(),
            }
        );
    }
    let e_end = run.final_energy.total();
    let finite = run.drift.not_finite_at.is_none() && e_end.is_finite();
    let rel = if !finite {
        "not finite".into()
    } else if run.initial_energy.abs() > 0.0 {
        format!("{:.3e}", run.final_drift() / run.initial_energy.abs())
    } else {
        "—".into()
    };
    let mut rows = vec![
        ("integrator", s.integrator.name.clone()),
        ("dt (s)", format!("{}", s.integrator.dt)),
        ("final time (s)", format!("{}", run.time)),
        ("steps", format!("{} of {}", run.steps, run.total_steps)),
        ("resumed at step", format!("{}", run.first_step)),
        ("force evaluations", format!("{}", run.evaluations)),
        (
            "samples",
            format!("{} (every {} steps)", run.samples, run.sample_every),
        ),
        (
            "wall time of the step loop (s)",
            format!("{:.4}", run.wall_seconds),
        ),
        ("energy E(0) (J)", number(run.initial_energy, 9)),
        ("energy E(end) (J)", number(e_end, 9)),
        ("energy drift E(end) − E(0) (J)", number(run.final_drift(), 3)),
        ("relative drift", rel),
        (
            "max |E(t) − E(0)| (J)",
            match run.drift.not_finite_at {
                None => number(run.max_drift(), 3),
                Some(_) if run.drift.finite_samples == 0 => {
                    "not finite (no sample has a finite energy)".into()
                }
                Some(t) => format!(
                    "{} over the {} samples with a finite energy (the first non-finite one at t = {t} s)",
                    number(run.max_drift(), 3),
                    run.drift.finite_samples
                ),
            },
        ),
    ];
    if let Some(t) = run.drift.not_finite_at {
        rows.push((
            "energy not finite",
            format!("at t = {t} s first (energy.csv holds inf or NaN there)"),
        ));
    }
    let _ = writeln!(out, "| quantity | value |\n|---|---|");
    for (k, v) in rows {
        let _ = writeln!(out, "| {k} | {v} |");
    }
    let _ = writeln!(
        out,
        "\n## Passes this scene runs\n\n| pass | runs |\n|---|---|"
    );
    for (k, v) in &run.passes {
        let _ = writeln!(out, "| {k} | {v} |");
    }
    if !run.checkpoints.is_empty() {
        let _ = writeln!(out, "\n## Checkpoints\n");
        for c in &run.checkpoints {
            let _ = writeln!(out, "- `{}`", c.display());
        }
    }
    let _ = writeln!(
        out,
        "\nEnergy is `T + V_g + V_e`; drag, damping, motors and collisions change it physically, \
         so drift measures integration error only on conservative scenes."
    );
    out
}

/// Write the summary and (unless `pictures` is false) `energy.svg` and
/// `animation.gif` of `run` into `dir` (created if needed); returns every
/// file of the run's output, the streamed CSV files included.
pub fn write_outputs(run: &RunResult, dir: &Path, pictures: bool) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut files = Vec::new();

    let p = dir.join("summary.md");
    super::atomic::write(&p, summary(run).as_bytes())?;
    files.push(p);
    files.extend(run.streamed.iter().cloned());
    if !pictures {
        return Ok(files);
    }

    let p = dir.join("energy.svg");
    let series = |label: &str, f: &dyn Fn(&super::EnergySample) -> f64| Series {
        label: label.into(),
        points: run
            .energy
            .iter()
            .map(|s| (s.t, f(s)))
            .filter(|(_, y)| y.is_finite())
            .collect(),
        markers: false,
    };
    let chart = LineChart {
        title: format!(
            "{} — energy ({}, dt = {} s)",
            run.scene.name, run.scene.integrator.name, run.scene.integrator.dt
        ),
        x_label: "t (s)".into(),
        y_label: "energy (J)".into(),
        log_x: false,
        log_y: false,
        series: vec![
            series("kinetic", &|s| s.energy.kinetic),
            series("potential", &|s| s.energy.potential()),
            series("total", &|s| s.energy.total()),
        ],
    };
    super::atomic::write_with(&p, |tmp| plot::line_chart(tmp, &chart))?;
    files.push(p);

    let p = dir.join("animation.gif");
    super::atomic::write_with(&p, |tmp| crate::render::write_gif(tmp, run, 120))?;
    files.push(p);
    Ok(files)
}

/// Every output of `run` into `dir`, pictures included ([`write_outputs`]).
pub fn write_all(run: &RunResult, dir: &Path) -> Result<Vec<PathBuf>, String> {
    write_outputs(run, dir, true)
}
