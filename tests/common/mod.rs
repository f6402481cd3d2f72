//! Helpers shared by the command-line tests.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The `phasespace` binary, run from the checkout with `CI=true` (no
/// progress bars).
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_phasespace"));
    c.current_dir(env!("CARGO_MANIFEST_DIR")).env("CI", "true");
    c
}

/// The example scene file `name` (`examples/scenes/NAME`).
pub fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/scenes")
        .join(name)
}
