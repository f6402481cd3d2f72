//! Library users get no command-line stack.
//!
//! `phasespace` with `default-features = false` must build the library,
//! scene files and the checker without clap, indicatif, plotters, gif (the
//! `cli` feature) or the viewer's egui and eframe. This test reads the
//! dependency graph with `cargo tree` (offline, normal dependencies only)
//! and fails if one of them is back; the default graph must hold the four
//! command-line crates, which shows the search finds them when present.

use std::process::Command;

const CLI_STACK: [&str; 4] = ["clap", "indicatif", "plotters", "gif"];
const VIEWER_STACK: [&str; 3] = ["egui", "egui_plot", "eframe"];

/// The crate names in `phasespace`'s normal dependency graph.
fn dependency_names(extra: &[&str]) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml");
    let out = Command::new(cargo)
        .args([
            "tree",
            "--offline",
            "-p",
            "phasespace",
            "-e",
            "normal",
            "--prefix",
            "none",
        ])
        .args(["--manifest-path", manifest])
        .args(extra)
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo tree failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("UTF-8");
    let mut names: Vec<String> = text
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect();
    names.sort();
    names.dedup();
    names
}

#[test]
fn no_default_features_has_no_cli_or_viewer_stack() {
    let names = dependency_names(&["--no-default-features"]);
    let found: Vec<&String> = names
        .iter()
        .filter(|n| CLI_STACK.contains(&n.as_str()) || VIEWER_STACK.contains(&n.as_str()))
        .collect();
    assert!(
        found.is_empty(),
        "`default-features = false` pulls in {found:?}; graph: {names:?}"
    );
    // The library's own crates are there.
    for needed in [
        "phasespace-sim",
        "phasespace-macros",
        "nalgebra",
        "ron",
        "serde",
    ] {
        assert!(
            names.iter().any(|n| n == needed),
            "{needed} missing: {names:?}"
        );
    }
}

#[test]
fn default_features_have_the_cli_stack() {
    let names = dependency_names(&[]);
    for crate_name in CLI_STACK {
        assert!(
            names.iter().any(|n| n == crate_name),
            "{crate_name} not found in the default graph: {names:?}"
        );
    }
}
