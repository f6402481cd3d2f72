//! `phasespace`: run scene files headless, with pictures, and report which
//! integrator gives the accuracy you need for the least time.
//!
//! ```text
//! phasespace scenes                      list the example scenes (and check them)
//! phasespace run SCENE --out out/run     simulate; write summary, plots, CSV, GIF
//! phasespace report --quick --out out    error against run time, stability, costs
//! phasespace report SCENE --tolerance E  the same study on your own scene
//! phasespace view [SCENE]                the interactive viewer (feature `viewer`)
//! ```

use clap::{Args, Parser, Subcommand};
use phasespace::run::{self, RunOptions};
use phasespace::scene;
use std::path::PathBuf;
use std::process::ExitCode;

/// Simulate particle systems from scene files, headless, and report the
/// error, cost and stability of every integrator on them.
#[derive(Parser)]
#[command(name = "phasespace", version, about, long_about = None)]
#[command(
    after_help = "Start with:\n  phasespace scenes\n  phasespace run examples/scenes/cloth.ron --out out/cloth\n  phasespace report --quick --out out/report"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List scene files (default: examples/scenes) and check that each loads.
    Scenes {
        /// A folder of `.ron` scene files, or scene files.
        paths: Vec<PathBuf>,
    },
    /// Simulate a scene headless and write summary.md, energy.svg,
    /// energy.csv, trajectory.csv and animation.gif into --out.
    Run(RunArgs),
    /// Report error against run time and stability (Markdown + SVG + CSV):
    /// the built-in study, or with SCENE the same study on your scene,
    /// ending with a recommendation.
    Report(ReportArgs),
    /// Open the interactive viewer (build with `--features viewer`): click
    /// particles, drag springs, grab with the mouse, watch the energy.
    View {
        /// A scene file to open (default: an empty scene); Ctrl+S saves to it.
        scene: Option<PathBuf>,
    },
}

// `phasespace view` (issue 8): the viewer window, compiled only with the
// `viewer` feature so that headless users never build a GUI.
#[cfg(feature = "viewer")]
fn view_command(scene: Option<PathBuf>) -> Result<(), String> {
    phasespace::viewer::run_window(scene).map_err(|e| e.to_string())
}

#[cfg(not(feature = "viewer"))]
fn view_command(_scene: Option<PathBuf>) -> Result<(), String> {
    Err("this phasespace was built without the viewer: \
         cargo run --release --features viewer -- view [SCENE]"
        .into())
}

#[derive(Args)]
struct ReportArgs {
    /// A scene file to study instead of the built-in problems.
    scene: Option<PathBuf>,
    /// Smaller sweeps: the built-in report in under 2 minutes on 2 cores.
    #[arg(long)]
    quick: bool,
    /// Output folder.
    #[arg(long, default_value = "out/report")]
    out: PathBuf,
    /// With SCENE: the position error (m) the recommendation must reach.
    #[arg(long, default_value_t = 1e-3)]
    tolerance: f64,
    /// Folder of the example scenes measured by "what a scene leaves out".
    #[arg(long, default_value = "examples/scenes")]
    scenes: PathBuf,
}

fn report_command(a: ReportArgs) -> Result<(), String> {
    let path = match &a.scene {
        Some(s) => {
            if !(a.tolerance.is_finite() && a.tolerance > 0.0) {
                return Err(format!(
                    "--tolerance {}: expected a positive error in metres",
                    a.tolerance
                ));
            }
            let loaded = scene::load(s).map_err(|e| e.to_string())?;
            phasespace::report::user::report(&loaded, a.tolerance, &a.out, a.quick, true)?
        }
        None => {
            let config = if a.quick {
                phasespace::report::Config::quick()
            } else {
                phasespace::report::Config::full()
            };
            phasespace::report::general(&a.out, &config, &a.scenes, true)?
        }
    };
    println!(
        "report written: {} (plots and CSV beside it)",
        path.display()
    );
    Ok(())
}

#[derive(Args)]
struct RunArgs {
    /// The scene file (`.ron`); not needed with --resume.
    scene: Option<PathBuf>,
    /// Integrator instead of the scene's (euler, midpoint, rk4,
    /// symplectic-euler, verlet, dopri5, dop853, …).
    #[arg(long)]
    integrator: Option<String>,
    /// Step in seconds instead of the scene's.
    #[arg(long)]
    dt: Option<f64>,
    /// Simulated duration in seconds instead of the scene's.
    #[arg(long)]
    duration: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out/run")]
    out: PathBuf,
    /// Write a checkpoint (the full state, exact) every N steps into --out.
    #[arg(long, value_name = "N")]
    checkpoint_every: Option<u64>,
    /// Continue the run saved in this checkpoint; the result is
    /// bit-identical to the run that was not interrupted.
    #[arg(long, value_name = "FILE")]
    resume: Option<PathBuf>,
    /// Skip the GIF and SVG (numbers and CSV only).
    #[arg(long)]
    no_pictures: bool,
}

fn scenes(paths: Vec<PathBuf>) -> Result<(), String> {
    let paths = if paths.is_empty() {
        vec![PathBuf::from("examples/scenes")]
    } else {
        paths
    };
    let mut files = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(&p)
                .map_err(|e| format!("{}: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| f.extension().is_some_and(|x| x == "ron"))
                .collect();
            found.sort();
            files.extend(found);
        } else {
            files.push(p);
        }
    }
    if files.is_empty() {
        return Err("no .ron scene files found".into());
    }
    println!(
        "{:<34} {:>9} {:>8} {:>7} {:<18} {:>9} {:>8}",
        "file", "particles", "forces", "planes", "integrator", "dt (s)", "T (s)"
    );
    let mut bad = 0;
    for f in &files {
        match scene::load(f) {
            Ok(l) => {
                let springs = l.system.forces().len();
                println!(
                    "{:<34} {:>9} {:>8} {:>7} {:<18} {:>9} {:>8}",
                    f.display(),
                    l.system.len(),
                    springs,
                    l.system.planes().len(),
                    l.scene.integrator.name,
                    l.scene.integrator.dt,
                    l.scene.duration
                );
                if !l.scene.description.is_empty() {
                    println!("    {}", l.scene.description);
                }
            }
            Err(e) => {
                bad += 1;
                println!("{e}");
            }
        }
    }
    if bad > 0 {
        return Err(format!("{bad} of {} scene files have errors", files.len()));
    }
    Ok(())
}

fn run_command(a: RunArgs) -> Result<(), String> {
    let opts = RunOptions {
        integrator: a.integrator,
        dt: a.dt,
        duration: a.duration,
        checkpoint_every: a.checkpoint_every,
        out: a.out.clone(),
        progress: true,
        stop_after: None,
    };
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let result = match (&a.resume, &a.scene) {
        (Some(c), _) => run::resume(c, &opts),
        (None, Some(s)) => run::run_file(s, &opts),
        (None, None) => return Err("give a scene file, or --resume CHECKPOINT".into()),
    }
    .map_err(|e| e.to_string())?;
    let files = if a.no_pictures {
        let p = a.out.join("summary.md");
        std::fs::write(&p, run::output::summary(&result)).map_err(|e| e.to_string())?;
        vec![p]
    } else {
        run::output::write_all(&result, &a.out)?
    };
    println!(
        "{}: {} steps of {} s with {} to t = {:.6} s; {} force evaluations; {:.3} s wall; energy drift {:.3e} J",
        result.scene.name,
        result.steps,
        result.scene.integrator.dt,
        result.scene.integrator.name,
        result.time,
        result.evaluations,
        result.wall_seconds,
        result.final_drift()
    );
    println!("wrote:");
    for f in files.iter().chain(&result.checkpoints) {
        println!("  {}", f.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Scenes { paths } => scenes(paths),
        Command::Run(a) => run_command(a),
        Command::Report(a) => report_command(a),
        Command::View { scene } => view_command(scene),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
