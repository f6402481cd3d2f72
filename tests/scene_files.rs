//! Scene files: every example loads, round-trips and runs; every malformed
//! file is an error naming the right line (and, for errors of meaning, the
//! column of the offending value); checkpoints resume bit-identically.

use phasespace::run::{self, RunOptions};
use phasespace::scene::{self, SceneErrorKind};
use phasespace::stepper::Stepper;
use phasespace::Integrator;
use std::path::{Path, PathBuf};

fn examples() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    v.sort();
    v
}

#[test]
fn there_are_the_six_example_scenes() {
    let names: Vec<String> = examples()
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    for want in [
        "cloth",
        "rope_motor",
        "bridge",
        "mechanism",
        "bouncing_box",
        "blob",
    ] {
        assert!(names.iter().any(|n| n == want), "missing {want}: {names:?}");
    }
}

#[test]
fn every_example_scene_round_trips() {
    for f in examples() {
        let src = std::fs::read_to_string(&f).unwrap();
        let a = scene::parse(&src, &f).unwrap();
        let text = scene::to_string(&a);
        let b = scene::parse(&text, "saved.ron").unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(a, b, "{} changed in a save/load round trip", f.display());
        assert_eq!(scene::to_string(&b), text);
    }
}

#[test]
fn every_example_scene_loads_and_runs_100_steps() {
    for f in examples() {
        let mut l = scene::load(&f).unwrap_or_else(|e| panic!("{e}"));
        let mut stepper = Stepper::new(&l.scene.integrator, &l.system).unwrap();
        assert_eq!(stepper.collides(), !l.system.planes().is_empty());
        let dt = l.scene.integrator.dt;
        for k in 0..100 {
            stepper
                .step(&mut l.system, dt)
                .unwrap_or_else(|e| panic!("{} step {k}: {e}", f.display()));
        }
        assert!((l.system.time() - 100.0 * dt).abs() < 1e-12);
        assert!(l
            .system
            .positions()
            .iter()
            .all(|p| p.iter().all(|c| c.is_finite())));
    }
}

/// A scene whose line 7 is replaced by `bad`.
fn with_line(bad: &str) -> String {
    let lines = [
        "// a test scene",
        "Scene(",
        "    duration: 1.0,",
        "    integrator: (name: \"rk4\", dt: 0.01),",
        "    elements: [",
        "        Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),",
        "        Particle(mass: 1.0, x: (1.0, 0.0, 0.0)),",
        "        Gravity(g: (0.0, -9.81, 0.0)),",
        "    ],",
        ")",
    ];
    let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    v[6] = bad.to_string();
    v.join("\n")
}

/// Check that `src` fails with an error on `line`, at the column of
/// `token`'s first character in that line when given, and that the message
/// contains `words`.
fn check(src: &str, line: usize, token: Option<&str>, words: &str) {
    let err = scene::from_str(src, "case.ron").expect_err("the file is malformed");
    let text = err.to_string();
    assert_eq!(err.line(), line, "wrong line for: {text}");
    if let Some(t) = token {
        let l = src.lines().nth(line - 1).unwrap();
        let col = l[..l.find(t).unwrap()].chars().count() + 1;
        assert_eq!(err.column(), col, "wrong column for: {text}");
    }
    assert!(text.starts_with(&format!("case.ron:{line}:")), "{text}");
    assert!(text.contains(words), "`{text}` should mention `{words}`");
}

#[test]
fn malformed_syntax_is_an_error_with_its_line() {
    check(
        &with_line("        Particle(mass: 1.0 x: (1.0, 0.0, 0.0)),"),
        7,
        None,
        "",
    );
}

#[test]
fn unknown_field_is_an_error_with_its_line() {
    check(
        &with_line("        Particle(mass: 1.0, x: (1.0, 0.0, 0.0), colour: 3),"),
        7,
        None,
        "colour",
    );
}

#[test]
fn unknown_element_is_an_error_with_its_line() {
    check(
        &with_line("        Sprng(a: 0, b: 1, ks: 1.0, kd: 0.0),"),
        7,
        None,
        "Sprng",
    );
}

#[test]
fn wrong_type_is_an_error_with_its_line() {
    check(
        &with_line("        Particle(mass: \"heavy\", x: (1.0, 0.0, 0.0)),"),
        7,
        None,
        "",
    );
}

#[test]
fn negative_mass_names_the_mass() {
    let src = with_line("        Particle(mass: -2.0, x: (1.0, 0.0, 0.0)),");
    check(&src, 7, Some("-2.0"), "mass");
    let e = scene::from_str(&src, "case.ron").unwrap_err();
    assert_eq!(e.kind, SceneErrorKind::Invalid);
    assert!(e.expected.as_deref().unwrap().contains("positive"));
}

#[test]
fn nan_position_names_the_component() {
    check(
        &with_line("        Particle(mass: 1.0, x: (1.0, NaN, 0.0)),"),
        7,
        Some("NaN"),
        "not finite",
    );
}

#[test]
fn out_of_range_index_names_the_index() {
    let src = with_line("        Spring(a: 0, b: 5, ks: 10.0, kd: 0.1),");
    check(&src, 7, Some("5"), "out of range");
    let e = scene::from_str(&src, "case.ron").unwrap_err();
    assert!(
        e.expected.unwrap().contains("below 1"),
        "one particle remains"
    );
}

#[test]
fn out_of_range_constraint_particle_names_the_item() {
    let src =
        with_line("        Constraint(name: \"distance\", particles: [0, 9], ks: 10.0, kd: 0.1),");
    check(&src, 7, Some("9"), "index 9");
}

#[test]
fn unknown_constraint_names_the_name_and_the_choices() {
    check(
        &with_line("        Constraint(name: \"distanse\", particles: [0, 0], ks: 1.0, kd: 0.0),"),
        7,
        Some("\"distanse\""),
        "expected one of distance, coincidence",
    );
}

#[test]
fn wrong_particle_count_names_the_list() {
    check(
        &with_line("        Constraint(name: \"angle\", particles: [0, 0], ks: 1.0, kd: 0.0),"),
        7,
        Some("[0, 0]"),
        "takes 3 particles",
    );
}

#[test]
fn unknown_constraint_parameter_names_it() {
    check(
        &with_line(
            "        Constraint(name: \"distance\", particles: [0, 0], params: {\"rest\": 1.0}, ks: 1.0, kd: 0.0),",
        ),
        7,
        Some("1.0}"),
        "no parameter `rest`",
    );
}

#[test]
fn zero_plane_normal_names_the_normal() {
    check(
        &with_line(
            "        Plane(point: (0.0, 0.0, 0.0), normal: (0.0, 0.0, 0.0), restitution: 0.5),",
        ),
        7,
        Some("(0.0, 0.0, 0.0), rest"),
        "defines no plane",
    );
}

#[test]
fn restitution_out_of_range_names_it() {
    check(
        &with_line(
            "        Plane(point: (0.0, 0.0, 0.0), normal: (0.0, 1.0, 0.0), restitution: 1.5),",
        ),
        7,
        Some("1.5"),
        "restitution",
    );
}

#[test]
fn bad_friction_names_the_coefficient() {
    check(
        &with_line(
            "        Plane(point: (0.0, 0.0, 0.0), normal: (0.0, 1.0, 0.0), restitution: 0.5, friction: Coulomb(mu_s: 0.2, mu_k: 0.4)),",
        ),
        7,
        Some("0.4"),
        "mu_k",
    );
}

#[test]
fn negative_stiffness_names_it() {
    check(
        &with_line("        Spring(a: 0, b: 0, ks: -1.0, kd: 0.1),"),
        7,
        Some("-1.0"),
        "ks",
    );
}

#[test]
fn unknown_integrator_and_bad_step_name_the_setting() {
    let src = with_line("        Drag(k: 0.1),").replace("\"rk4\"", "\"rk5\"");
    check(&src, 4, Some("\"rk5\""), "unknown integrator");
    let src = with_line("        Drag(k: 0.1),").replace("dt: 0.01", "dt: -0.01");
    check(&src, 4, Some("-0.01"), "invalid step");
}

#[test]
fn rest_lengths_default_to_the_initial_configuration() {
    let src = with_line("        Particle(mass: 1.0, x: (1.0, 0.5, 0.0)),").replace(
        "Gravity(g: (0.0, -9.81, 0.0))",
        "Constraint(name: \"distance\", particles: [0, 1], ks: 10.0, kd: 0.0)",
    );
    let l = scene::from_str(&src, "ok.ron").unwrap();
    // At rest length the elastic energy is zero, and r is the distance.
    assert_eq!(l.system.energy().elastic, 0.0);
    assert_eq!(l.system.forces().len(), 1);
    assert_eq!(l.scene.name, "ok");
}

fn resume_matches(file: &str, integrator: &str, total: f64, dt: f64, every: u64) {
    let dir = std::env::temp_dir().join(format!("phasespace-ckpt-{file}-{integrator}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/scenes")
        .join(file);
    let opts = RunOptions {
        integrator: Some(integrator.into()),
        dt: Some(dt),
        duration: Some(total),
        checkpoint_every: Some(every),
        out: dir.clone(),
        ..Default::default()
    };
    let whole = run::run_file(&path, &opts).unwrap();
    assert!(!whole.checkpoints.is_empty());
    let resumed = run::resume(
        &whole.checkpoints[0],
        &RunOptions {
            out: dir.join("resumed"),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(resumed.steps, whole.steps);
    assert_eq!(resumed.time.to_bits(), whole.time.to_bits());
    let bits = |s: &[f64]| s.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(&resumed.state),
        bits(&whole.state),
        "{file} with {integrator}: resumed state differs"
    );
}

#[test]
fn checkpoint_resume_is_bit_identical() {
    resume_matches("bridge.ron", "rk4", 0.2, 1e-3, 80);
    resume_matches("bridge.ron", "dop853", 0.2, 1e-2, 7);
    resume_matches("rope_motor.ron", "symplectic-euler", 0.2, 1e-3, 50);
    resume_matches("bouncing_box.ron", "rk4", 0.5, 1e-3, 150);
}
