//! The subcommands: `scenes`, `run`, `report`, `view`.

use super::args::{Cli, Command, ReportArgs, RunArgs};
use super::stdout::{Stdout, StdoutError};
use crate::run::{self, RunOptions};
use crate::scene::{self, constraints::Registry};
use std::fmt;
use std::path::PathBuf;

/// Why a subcommand failed.
#[derive(Debug)]
pub(super) enum Failure {
    /// A message for stderr.
    Message(String),
    /// Stdout could not be written.
    Stdout(StdoutError),
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Message(m) => write!(f, "{m}"),
            Failure::Stdout(e) => write!(f, "{e}"),
        }
    }
}

impl From<String> for Failure {
    fn from(m: String) -> Self {
        Failure::Message(m)
    }
}

impl From<&str> for Failure {
    fn from(m: &str) -> Self {
        Failure::Message(m.into())
    }
}

impl From<StdoutError> for Failure {
    fn from(e: StdoutError) -> Self {
        Failure::Stdout(e)
    }
}

pub(super) fn dispatch(cli: Cli, registry: &Registry, out: &mut Stdout) -> Result<(), Failure> {
    match cli.command {
        Command::Scenes { paths } => scenes(paths, registry, out),
        Command::Run(a) => run_command(a, registry, out),
        Command::Report(a) => report_command(a, registry, out),
        Command::View { scene } => view_command(scene),
    }
}

// `phasespace view`: the viewer window, compiled only with the `viewer`
// feature so that headless users never build a GUI. The viewer builds
// scenes with the installed registry (`Registry::global`).
#[cfg(feature = "viewer")]
fn view_command(scene: Option<PathBuf>) -> Result<(), Failure> {
    crate::viewer::run_window(scene).map_err(|e| Failure::Message(e.to_string()))
}

#[cfg(not(feature = "viewer"))]
fn view_command(_scene: Option<PathBuf>) -> Result<(), Failure> {
    Err("this phasespace was built without the viewer: \
         cargo run --release --features viewer -- view [SCENE]"
        .into())
}

fn report_command(a: ReportArgs, registry: &Registry, out: &mut Stdout) -> Result<(), Failure> {
    let path = match &a.scene {
        Some(s) => {
            if !(a.tolerance.is_finite() && a.tolerance > 0.0) {
                return Err(format!(
                    "--tolerance {}: expected a positive error in metres",
                    a.tolerance
                )
                .into());
            }
            let loaded = scene::load_with(s, registry).map_err(|e| e.to_string())?;
            crate::report::user::report(&loaded, a.tolerance, &a.out, a.quick, true)?
        }
        None => {
            let config = if a.quick {
                crate::report::Config::quick()
            } else {
                crate::report::Config::full()
            };
            crate::report::general(&a.out, &config, &a.scenes, true)?
        }
    };
    out.line(format_args!(
        "report written: {} (plots and CSV beside it)",
        path.display()
    ))?;
    Ok(())
}

fn scenes(paths: Vec<PathBuf>, registry: &Registry, out: &mut Stdout) -> Result<(), Failure> {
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
    out.line(format_args!(
        "{:<34} {:>9} {:>8} {:>7} {:<18} {:>9} {:>8}",
        "file", "particles", "forces", "planes", "integrator", "dt (s)", "T (s)"
    ))?;
    let mut bad = 0;
    for f in &files {
        match scene::load_with(f, registry) {
            Ok(l) => {
                out.line(format_args!(
                    "{:<34} {:>9} {:>8} {:>7} {:<18} {:>9} {:>8}",
                    f.display(),
                    l.system.len(),
                    l.system.forces().len(),
                    l.system.planes().len(),
                    l.scene.integrator.name,
                    l.scene.integrator.dt,
                    l.scene.duration
                ))?;
                if !l.scene.description.is_empty() {
                    out.line(format_args!("    {}", l.scene.description))?;
                }
            }
            Err(e) => {
                bad += 1;
                out.line(e)?;
            }
        }
    }
    if bad > 0 {
        return Err(format!("{bad} of {} scene files have errors", files.len()).into());
    }
    Ok(())
}

fn run_command(a: RunArgs, registry: &Registry, out: &mut Stdout) -> Result<(), Failure> {
    let opts = RunOptions {
        integrator: a.integrator,
        dt: a.dt,
        duration: a.duration,
        rtol: a.rtol,
        atol: a.atol,
        checkpoint_every: a.checkpoint_every,
        sample_every: a.sample_every,
        out: a.out.clone(),
        write_csv: true,
        progress: true,
        stop_after: None,
    };
    let result = match (&a.resume, &a.scene) {
        (Some(c), scene) => run::resume_with(c, scene.as_deref(), &opts, registry),
        (None, Some(s)) => run::run_file_with(s, &opts, registry),
        (None, None) => return Err("give a scene file, or --resume CHECKPOINT".into()),
    }
    .map_err(|e| e.to_string())?;
    let files = run::output::write_outputs(&result, &a.out, !a.no_pictures)?;
    let drift = if result.drift.not_finite_at.is_some() || !result.final_drift().is_finite() {
        "energy not finite (see summary.md)".to_string()
    } else {
        format!("energy drift {:.3e} J", result.final_drift())
    };
    out.line(format_args!(
        "{}: {} steps of {} s with {} to t = {:.6} s; {} force evaluations; {:.3} s wall; {drift}",
        result.scene.name,
        result.steps,
        result.scene.integrator.dt,
        result.scene.integrator.name,
        result.time,
        result.evaluations,
        result.wall_seconds,
    ))?;
    out.line("wrote:")?;
    let stop_ck = result.stopped.as_ref().and_then(|s| s.checkpoint.clone());
    for f in files
        .iter()
        .chain(&result.checkpoints)
        .chain(stop_ck.iter())
    {
        out.line(format_args!("  {}", f.display()))?;
    }
    if let Some(stop) = &result.stopped {
        return Err(format!(
            "the run stopped at step {} of {} (t = {} s): {}; outputs up to the last finite state are in {}",
            stop.step + 1,
            result.total_steps,
            stop.time,
            stop.error,
            a.out.display()
        )
        .into());
    }
    Ok(())
}
