//! The command line, parsed by clap.

use clap::{Args, Parser, Subcommand};
use std::ffi::OsString;
use std::path::PathBuf;

/// Simulate particle systems from scene files, headless, and report the
/// error, cost and stability of every integrator on them.
#[derive(Parser)]
#[command(name = "phasespace", version, about, long_about = None)]
#[command(
    after_help = "Start with:\n  phasespace scenes\n  phasespace run examples/scenes/cloth.ron --out out/cloth\n  phasespace report --quick --out out/report"
)]
pub(super) struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub(super) enum Command {
    /// List scene files (default: examples/scenes) and check that each loads.
    Scenes {
        /// A folder of `.ron` scene files, or scene files.
        paths: Vec<PathBuf>,
    },
    /// Simulate a scene headless and write summary.md, energy.csv,
    /// trajectory.csv, energy.svg and animation.gif into --out.
    #[command(
        long_about = "Simulate a scene headless and write summary.md, energy.csv, trajectory.csv, energy.svg and animation.gif into --out.\n\n\
Outputs stream: trajectory.csv and energy.csv get their rows as the samples are taken, and only what the \
pictures need stays in memory (at most 2000 energies, at most 120 frames of positions), so memory grows \
with the number of particles, not with the length of the run. Use --sample-every for big scenes.\n\n\
A run that blows up writes every output up to its last finite state, a checkpoint of that state, and a \
summary saying where and why it stopped, then exits with status 1."
    )]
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

#[derive(Args)]
pub(super) struct ReportArgs {
    /// A scene file to study instead of the built-in problems.
    pub scene: Option<PathBuf>,
    /// Smaller sweeps: the built-in report in about half a minute on 2 cores.
    #[arg(long)]
    pub quick: bool,
    /// Output folder.
    #[arg(long, default_value = "out/report")]
    pub out: PathBuf,
    /// With SCENE: the position error (m) the recommendation must reach.
    #[arg(long, default_value_t = 1e-3)]
    pub tolerance: f64,
    /// Folder of the example scenes measured by "what a scene leaves out".
    #[arg(long, default_value = "examples/scenes")]
    pub scenes: PathBuf,
}

#[derive(Args)]
pub(super) struct RunArgs {
    /// The scene file (`.ron`); with --resume, only checked to be the
    /// checkpoint's scene.
    pub scene: Option<PathBuf>,
    /// Integrator instead of the scene's (euler, midpoint, rk4,
    /// symplectic-euler, verlet, dopri5, dop853, …).
    #[arg(long)]
    pub integrator: Option<String>,
    /// Step in seconds instead of the scene's (at most the duration; at
    /// most 10⁹ steps).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Simulated duration in seconds instead of the scene's.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Relative tolerance of dopri5 / dop853 instead of the scene's.
    #[arg(long)]
    pub rtol: Option<f64>,
    /// Absolute tolerance of dopri5 / dop853 instead of the scene's.
    #[arg(long)]
    pub atol: Option<f64>,
    /// Output folder.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Write a checkpoint (the full state, exact, with a checksum) every N
    /// steps into --out (N ≥ 1).
    #[arg(long, value_name = "N")]
    pub checkpoint_every: Option<u64>,
    /// Record a sample (a row per particle in trajectory.csv, a row in
    /// energy.csv) every N steps (N ≥ 1; default: 400 samples in all).
    #[arg(long, value_name = "N")]
    pub sample_every: Option<u64>,
    /// Continue the run saved in this checkpoint; the result is
    /// bit-identical to the run that was not interrupted.
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,
    /// Skip the GIF and SVG (summary and CSV only).
    #[arg(long)]
    pub no_pictures: bool,
}

/// Parse `args`, naming the program `name` in help.
pub(super) fn parse<I, T>(name: &str, args: I) -> Result<Cli, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    use clap::{CommandFactory, FromArgMatches};
    // clap names commands by `&'static str`: one short string per process.
    let name: &'static str = Box::leak(name.to_string().into_boxed_str());
    let matches = Cli::command().name(name).try_get_matches_from(args)?;
    Cli::from_arg_matches(&matches)
}
