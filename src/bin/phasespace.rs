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
//!
//! The command itself is [`phasespace::cli::Command`]; a program that
//! registers its own constraints runs the same command over scenes that
//! name them.

fn main() {
    phasespace::cli::Command::new().run()
}
