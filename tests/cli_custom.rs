//! A program's own constraint in scene files and through the command:
//! `examples/custom_command.rs` registers `bend` (a dihedral-angle
//! constraint the library does not have) and its command reports, runs
//! and lists a scene that names it; the rest value left out is the
//! initial angle (a system at rest there stays at rest, one given another
//! angle moves); an unknown name is a located error listing the
//! registered names; a taken name is refused.

#[allow(dead_code)] // the example's `main` is not called here
#[path = "../examples/custom_command.rs"]
mod example;

use phasespace::scene;
use std::path::{Path, PathBuf};

fn custom_scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/custom_scenes/custom_bend.ron")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phasespace-custom-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn run(args: &[&str]) -> i32 {
    let mut all = vec!["custom_command"];
    all.extend_from_slice(args);
    example::command().run_from(all)
}

#[test]
fn the_example_command_reports_on_a_scene_of_its_own_constraint() {
    let out = tmp("report");
    let s = custom_scene();
    let code = run(&[
        "report",
        s.to_str().unwrap(),
        "--quick",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    let md: Vec<PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    let text = std::fs::read_to_string(&md[0]).unwrap();
    assert!(text.contains("custom_bend"), "{text}");
    // The plain command does not know `bend`: the same scene is an error.
    let plain =
        phasespace::cli::Command::new().run_from(["phasespace", "scenes", s.to_str().unwrap()]);
    assert_eq!(plain, 1);
    assert_eq!(run(&["scenes", s.to_str().unwrap()]), 0);
    let out = tmp("run");
    assert_eq!(
        run(&[
            "run",
            s.to_str().unwrap(),
            "--duration",
            "0.2",
            "--no-pictures",
            "--out",
            out.to_str().unwrap(),
        ]),
        0
    );
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("| steps | 200 of 200 |"), "{summary}");
}

/// Four particles, no gravity, at rest, held by `bend` alone.
fn hinge(theta0: Option<f64>) -> String {
    let params = theta0.map_or(String::new(), |t| format!("params: {{\"theta0\": {t}}}, "));
    format!(
        r#"Scene(duration: 0.5, integrator: (name: "rk4", dt: 0.001), elements: [
    Particle(mass: 0.1, x: (1.0, 0.0, 0.5)),
    Particle(mass: 0.1, x: (0.0, 0.0, 0.0)),
    Particle(mass: 0.1, x: (0.0, 0.0, 1.0)),
    Particle(mass: 0.1, x: (-0.5, 0.866, 0.5)),
    Constraint(name: "bend", particles: [0, 1, 2, 3], {params}ks: 5.0, kd: 0.0),
])"#
    )
}

fn moved_after_steps(src: &str) -> f64 {
    let registry = example::command().registry().clone();
    let mut l = scene::from_str_with(src, "hinge.ron", &registry).unwrap();
    let x0 = l.system.positions().to_vec();
    let mut rk4 = phasespace::prelude::Rk4::new();
    for _ in 0..200 {
        phasespace::prelude::Integrator::step(&mut rk4, &mut l.system, 0.001).unwrap();
    }
    l.system
        .positions()
        .iter()
        .zip(&x0)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max)
}

#[test]
fn the_rest_angle_left_out_is_the_initial_angle() {
    // C = 0 and Ċ = 0 at the start: no force, nothing moves.
    let still = moved_after_steps(&hinge(None));
    assert!(still < 1e-12, "moved {still} m at rest");
    // The initial dihedral angle is 2π/3 (wings at 120°); asked for 1.0
    // rad, the wings move.
    let moved = moved_after_steps(&hinge(Some(1.0)));
    assert!(moved > 1e-3, "moved only {moved} m");
}

#[test]
fn an_unknown_name_is_located_and_lists_the_registered_ones() {
    let src = hinge(None).replace("\"bend\"", "\"bendy\"");
    let registry = example::command().registry().clone();
    let e = scene::from_str_with(&src, "hinge.ron", &registry).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.starts_with("hinge.ron:6:22: unknown constraint `bendy`"),
        "{msg}"
    );
    assert!(msg.contains("distance") && msg.contains("bend"), "{msg}");
    // Without the registration, `bend` itself is unknown.
    let e = scene::from_str_with(&hinge(None), "hinge.ron", &Default::default()).unwrap_err();
    assert!(e.to_string().contains("unknown constraint `bend`"), "{e}");
}

#[test]
fn a_taken_name_is_refused() {
    let code = phasespace::cli::Command::new()
        .constraint::<example::Bend>("distance")
        .run_from(["x", "scenes"]);
    assert_eq!(code, 1);
}
