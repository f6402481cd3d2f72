//! The files a run writes into its output folder.
//!
//! | file | contents |
//! |---|---|
//! | `summary.md` | final time, steps, force evaluations, wall time, energy drift, passes |
//! | `energy.svg` | kinetic, potential and total energy over time |
//! | `energy.csv` | `t,kinetic,gravitational,elastic,total` per sample |
//! | `trajectory.csv` | `t,particle,x,y,z,vx,vy,vz` per sample and particle |
//! | `animation.gif` | the particles and springs, from [`render::Camera`](crate::render::Camera) |
//!
//! Numbers in the CSV files are written with Rust's shortest round-trip
//! formatting, so they read back to the same `f64`.

use super::RunResult;
use crate::plot::{self, LineChart, Series};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

fn io(path: &Path) -> impl Fn(std::io::Error) -> String + '_ {
    move |e| format!("{}: {e}", path.display())
}

/// The summary as Markdown.
pub fn summary(run: &RunResult) -> String {
    let s = &run.scene;
    let mut out = String::new();
    let _ = writeln!(out, "# Run of `{}`\n", s.name);
    if !s.description.is_empty() {
        let _ = writeln!(out, "{}\n", s.description);
    }
    let e_end = run
        .samples
        .last()
        .map_or(run.initial_energy, |x| x.energy.total());
    let rel = if run.initial_energy.abs() > 0.0 {
        format!("{:.3e}", run.final_drift() / run.initial_energy.abs())
    } else {
        "—".into()
    };
    let rows = [
        ("integrator", s.integrator.name.clone()),
        ("dt (s)", format!("{}", s.integrator.dt)),
        ("final time (s)", format!("{}", run.time)),
        ("steps", format!("{} of {}", run.steps, run.total_steps)),
        ("resumed at step", format!("{}", run.first_step)),
        ("force evaluations", format!("{}", run.evaluations)),
        (
            "wall time of the step loop (s)",
            format!("{:.4}", run.wall_seconds),
        ),
        ("energy E(0) (J)", format!("{:.9e}", run.initial_energy)),
        ("energy E(end) (J)", format!("{e_end:.9e}")),
        (
            "energy drift E(end) − E(0) (J)",
            format!("{:.3e}", run.final_drift()),
        ),
        ("relative drift", rel),
        ("max |E(t) − E(0)| (J)", format!("{:.3e}", run.max_drift())),
    ];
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

/// Write every output of `run` into `dir` (created if needed); returns the
/// files written.
pub fn write_all(run: &RunResult, dir: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut files = Vec::new();

    let p = dir.join("summary.md");
    std::fs::write(&p, summary(run)).map_err(io(&p))?;
    files.push(p);

    let p = dir.join("energy.csv");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&p).map_err(io(&p))?);
    writeln!(f, "t,kinetic,gravitational,elastic,total").map_err(io(&p))?;
    for s in &run.samples {
        let e = s.energy;
        writeln!(
            f,
            "{},{},{},{},{}",
            s.t,
            e.kinetic,
            e.gravitational,
            e.elastic,
            e.total()
        )
        .map_err(io(&p))?;
    }
    f.flush().map_err(io(&p))?;
    files.push(p);

    let p = dir.join("trajectory.csv");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&p).map_err(io(&p))?);
    writeln!(f, "t,particle,x,y,z,vx,vy,vz").map_err(io(&p))?;
    for s in &run.samples {
        for (i, (x, v)) in s.x.iter().zip(&s.v).enumerate() {
            writeln!(
                f,
                "{},{i},{},{},{},{},{},{}",
                s.t, x.x, x.y, x.z, v.x, v.y, v.z
            )
            .map_err(io(&p))?;
        }
    }
    f.flush().map_err(io(&p))?;
    files.push(p);

    let p = dir.join("energy.svg");
    let series = |label: &str, f: &dyn Fn(&super::Sample) -> f64| Series {
        label: label.into(),
        points: run.samples.iter().map(|s| (s.t, f(s))).collect(),
        markers: false,
    };
    plot::line_chart(
        &p,
        &LineChart {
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
        },
    )?;
    files.push(p);

    let p = dir.join("animation.gif");
    crate::render::write_gif(&p, run, 120)?;
    files.push(p);
    Ok(files)
}
