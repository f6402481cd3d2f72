//! The `phasespace` command as a library: a program that registers its own
//! constraints gets the same `run`, `report`, `scenes` (and, with the
//! `viewer` feature, `view`) over scene files that name them.
//!
//! ```no_run
//! use phasespace::prelude::*;
//!
//! /// Two particles at distance `r`.
//! #[constraint]
//! fn tether(a: Vec3, b: Vec3, r: f64) -> f64 {
//!     (a - b).norm() - r
//! }
//!
//! fn main() {
//!     phasespace::cli::Command::new()
//!         .constraint::<Tether>("tether")
//!         .run()
//! }
//! ```
//!
//! A scene then writes `Constraint(name: "tether", particles: [0, 1], ks:
//! 100.0, kd: 0.5)`; as for the standard constraints, a rest parameter
//! left out is the function's value at the initial positions. A name no
//! registry knows is a located error listing every name it knows.
//!
//! # Output and exit status
//!
//! Everything the command prints goes through [`Stdout`], so a closed pipe
//! (`phasespace scenes | head -1`) ends the command quietly with status 0
//! and a full or failing stdout (`> /dev/full`) with a message and status
//! 1, never a panic. Errors go to stderr as `error: …` with status 1; a run
//! that stopped on a blow-up writes its outputs first ([`crate::run`]).

mod args;
mod commands;
mod stdout;

pub use stdout::{Stdout, StdoutError};

use crate::scene::constraints::Registry;
use phasespace_sim::constraint::ConstraintKind;
use std::ffi::OsString;

/// The `phasespace` command, with the constraints a program registers.
#[derive(Clone, Debug)]
pub struct Command {
    name: String,
    registry: Registry,
    problems: Vec<String>,
}

impl Default for Command {
    fn default() -> Self {
        Self::new()
    }
}

impl Command {
    /// The command with the standard constraints, named after the running
    /// program.
    pub fn new() -> Self {
        let name = std::env::args_os()
            .next()
            .and_then(|a| {
                std::path::Path::new(&a)
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
            })
            .unwrap_or_else(|| "phasespace".into());
        Self {
            name,
            registry: Registry::standard(),
            problems: Vec::new(),
        }
    }

    /// Register the constraint type `C` (a `#[constraint]` function's
    /// struct) under `name` for scene files; a name already taken is
    /// reported when the command runs.
    pub fn constraint<C: phasespace_sim::constraint::ConstraintType>(self, name: &str) -> Self {
        self.constraint_kind(name, C::kind())
    }

    /// Register a constraint by its type-erased description.
    pub fn constraint_kind(mut self, name: &str, kind: ConstraintKind) -> Self {
        if let Err(e) = self.registry.register(name, kind) {
            self.problems.push(e);
        }
        self
    }

    /// The constraints scene files can name.
    pub fn registry(&self) -> &Registry {
        &self.registry
    }

    /// Parse the process's arguments, run, and exit with the status.
    pub fn run(self) -> ! {
        let code = self.run_from(std::env::args_os());
        std::process::exit(code)
    }

    /// Parse `args` (the program name first), run, and return the exit
    /// status (0 success, 1 failure, 2 a usage error).
    pub fn run_from<I, T>(self, args: I) -> i32
    where
        I: IntoIterator<Item = T>,
        T: Into<OsString> + Clone,
    {
        let mut out = Stdout::new();
        if !self.problems.is_empty() {
            eprintln_quiet(&format!("error: {}", self.problems.join("; ")));
            return 1;
        }
        let cli = match args::parse(&self.name, args) {
            Ok(cli) => cli,
            Err(e) => {
                // Help and version go to stdout, usage errors to stderr;
                // a closed stream is no reason to panic.
                let _ = e.print();
                return e.exit_code();
            }
        };
        self.registry.install();
        let outcome = commands::dispatch(cli, &self.registry, &mut out);
        // What was printed goes out before any error message.
        let flushed = out.flush();
        match (outcome, flushed) {
            (Err(commands::Failure::Stdout(StdoutError::Closed)), _) => 0,
            (Err(e), _) => {
                eprintln_quiet(&format!("error: {e}"));
                1
            }
            (Ok(()), Ok(()) | Err(StdoutError::Closed)) => 0,
            (Ok(()), Err(e)) => {
                eprintln_quiet(&format!("error: {e}"));
                1
            }
        }
    }
}

/// Write a line to stderr, ignoring a closed stderr.
pub(crate) fn eprintln_quiet(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "{line}");
}
