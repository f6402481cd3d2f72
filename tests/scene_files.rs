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
    let src = with_line("        Particle(mass: 1.0, x: (1.0, 0.0, 0.0)),").replace(
        "Gravity(g: (0.0, -9.81, 0.0))",
        "Spring(a: 0, b: 1, ks: -1.0, kd: 0.1)",
    );
    check(&src, 8, Some("-1.0"), "ks");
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

const PAIR_OK: &str = "SoftRepulsion(stiffness: 10.0, radius: 1.5)";

#[test]
fn unknown_pair_law_is_an_error_with_its_line() {
    check(
        &with_line("        Pair(laws: [Repulsion(stiffness: 1.0, radius: 0.1)]),"),
        7,
        None,
        "Repulsion",
    );
}

#[test]
fn bad_pair_law_values_name_the_field() {
    check(
        &with_line("        Pair(laws: [SoftRepulsion(stiffness: 10.0, radius: -0.01)]),"),
        7,
        Some("-0.01"),
        "invalid radius -0.01",
    );
    check(
        &with_line(&format!(
            "        Pair(laws: [{PAIR_OK}, ShortRangeAttraction(strength: 1e-5, range: NaN)]),"
        )),
        7,
        Some("NaN"),
        "invalid range NaN",
    );
    check(
        &with_line("        Pair(laws: [LennardJones(epsilon: -1.0, sigma: 0.1, cutoff: 0.25)]),"),
        7,
        Some("-1.0"),
        "invalid epsilon",
    );
    check(
        &with_line(&format!("        Pair(laws: [{PAIR_OK}], damping: -2.0),")),
        7,
        Some("-2.0"),
        "invalid damping",
    );
}

#[test]
fn pair_subset_indices_are_checked() {
    let src = with_line(&format!("        Pair(laws: [{PAIR_OK}], on: [0, 7]),"));
    check(&src, 7, Some("7]"), "particle index 7 is out of range");
    check(
        &with_line(&format!("        Pair(laws: [{PAIR_OK}], on: [0, 0]),")),
        7,
        Some("0]"),
        "particle 0 is listed twice",
    );
}

#[test]
fn pair_law_count_is_one_or_two() {
    check(
        &with_line("        Pair(laws: []),"),
        7,
        Some("[]"),
        "a Pair has 0 laws",
    );
    check(
        &with_line(&format!(
            "        Pair(laws: [{PAIR_OK}, {PAIR_OK}, {PAIR_OK}]),"
        )),
        7,
        Some("[Soft"),
        "a Pair has 3 laws",
    );
}

#[test]
fn pair_constraints_must_be_two_particle_scalar_functions_with_parameters() {
    check(
        &with_line(
            "        Pair(laws: [Constraint(name: \"angle\", params: {\"theta0\": 1.0}, ks: 1.0, kd: 0.0, cutoff: 0.1)]),",
        ),
        7,
        Some("\"angle\""),
        "`angle` takes 3 particles",
    );
    check(
        &with_line(
            "        Pair(laws: [Constraint(name: \"distanse\", ks: 1.0, kd: 0.0, cutoff: 0.1)]),",
        ),
        7,
        Some("\"distanse\""),
        "expected one of distance",
    );
    check(
        &with_line(
            "        Pair(laws: [Constraint(name: \"distance\", ks: 1.0, kd: 0.0, cutoff: 0.1)]),",
        ),
        7,
        Some("\"distance\""),
        "needs parameter `r`",
    );
    check(
        &with_line(
            "        Pair(laws: [Constraint(name: \"distance\", params: {\"r\": 0.05}, ks: 1.0, kd: -1.0, cutoff: 0.1)]),",
        ),
        7,
        Some("-1.0"),
        "invalid kd",
    );
}

/// A `Pair` element is one `PairForce` on one grid, with the laws' forces
/// summed: for the two particles 1 m apart, soft repulsion `k (R − r)`
/// plus the attraction `−4ε r/r_c² (1 − r²/r_c²)` (closed forms), equal
/// and opposite; a one-sided distance pushes apart with `ks (r₀ − r)`.
#[test]
fn pair_element_forces_match_the_closed_forms() {
    let (k, big_r, eps, rc) = (10.0, 1.5, 0.3, 2.0);
    // Two particles (0, 0, 0) and (1, 0, 0), the pair instead of gravity.
    let two = |pair: &str| {
        with_line("        Particle(mass: 1.0, x: (1.0, 0.0, 0.0)),")
            .replace("Gravity(g: (0.0, -9.81, 0.0))", pair)
    };
    let src = two(&format!(
        "Pair(laws: [SoftRepulsion(stiffness: {k:?}, radius: {big_r:?}), ShortRangeAttraction(strength: {eps:?}, range: {rc:?})])"
    ));
    let mut l = scene::from_str(&src, "pair.ron").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(l.system.forces().group_count(), 1, "one force group");
    assert_eq!(l.system.forces().len(), 1, "one force (one grid)");
    l.system.compute_forces().unwrap();
    let f = l.system.force_accumulators();
    let r: f64 = 1.0;
    let along = k * (big_r - r) - 4.0 * eps * r / (rc * rc) * (1.0 - r * r / (rc * rc));
    assert!((f[1].x - along).abs() < 1e-12, "{} vs {along}", f[1].x);
    assert!((f[0].x + along).abs() < 1e-12 && f[0].y == 0.0);

    let src = two(
        "Pair(laws: [Constraint(name: \"distance\", params: {\"r\": 1.25}, ks: 8.0, kd: 0.5, cutoff: 1.5, one_sided: true)], on: [0, 1])",
    );
    let mut l = scene::from_str(&src, "pair.ron").unwrap_or_else(|e| panic!("{e}"));
    l.system.compute_forces().unwrap();
    let f = l.system.force_accumulators();
    assert!((f[1].x - 8.0 * 0.25).abs() < 1e-12, "{}", f[1].x);
    assert!((f[0].x + 8.0 * 0.25).abs() < 1e-12);
}

/// The blob uses one grid, and the run's passes say so; a scene without
/// `Pair` says the grid is off.
#[test]
fn the_passes_show_the_spatial_grid_when_a_scene_uses_one() {
    let grid_of = |file: &str| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("examples/scenes")
            .join(file);
        let l = scene::load(&path).unwrap();
        let stepper = Stepper::new(&l.scene.integrator, &l.system).unwrap();
        run::passes(&l.scene, &l.system, &stepper)
            .into_iter()
            .find(|(p, _)| p == "spatial grid")
            .unwrap()
            .1
    };
    assert_eq!(
        grid_of("blob.ron"),
        "on (1 grid: soft repulsion + short-range attraction within 0.015 m among all 400 particles)"
    );
    assert_eq!(grid_of("bridge.ron"), "off (no pair interactions)");
}

/// Run `file` with `integrator` for `total` s in steps of `dt`,
/// checkpointing every `every` steps; resume from the first checkpoint
/// (with its integrator memory, or with it dropped when `forget`) and
/// return (the uninterrupted final state, the resumed one) as bits.
fn resume_pair(
    file: &str,
    integrator: &str,
    total: f64,
    dt: f64,
    every: u64,
    forget: bool,
) -> (Vec<u64>, Vec<u64>) {
    let dir = std::env::temp_dir().join(format!(
        "phasespace-ckpt-{file}-{integrator}-{}",
        if forget { "forget" } else { "keep" }
    ));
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
    let mut checkpoint = whole.checkpoints[0].clone();
    if forget {
        let mut c = run::Checkpoint::load(&checkpoint).unwrap();
        assert!(!c.memory.is_empty(), "{integrator} saved no memory");
        c.memory.clear();
        checkpoint = dir.join("forgotten.ron");
        c.save(&checkpoint).unwrap();
    }
    let resumed = run::resume(
        &checkpoint,
        &RunOptions {
            out: dir.join("resumed"),
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{file} with {integrator}: {e}"));
    assert_eq!(resumed.steps, whole.steps);
    assert_eq!(resumed.time.to_bits(), whole.time.to_bits());
    let bits = |s: &[f64]| s.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    (bits(&whole.state), bits(&resumed.state))
}

fn resume_matches(file: &str, integrator: &str, total: f64, dt: f64, every: u64) {
    let (whole, resumed) = resume_pair(file, integrator, total, dt, every, false);
    assert!(
        whole == resumed,
        "{file} with {integrator}: resumed state differs"
    );
}

/// Every integrator of `integrate::NAMES` resumes bit-identically: on the
/// bridge (damped energy forces, so velocity Verlet's cached acceleration
/// at the predicted velocity matters), with collisions on the bouncing box
/// (rollback), and with a motor.
#[test]
fn checkpoint_resume_is_bit_identical_for_every_integrator() {
    for &name in phasespace::integrate::NAMES {
        let (dt, every) = if name.starts_with("dop") {
            (1e-2, 7)
        } else {
            (1e-3, 80)
        };
        resume_matches("bridge.ron", name, 0.2, dt, every);
    }
    for name in ["rk4", "verlet", "dopri5", "backward-euler"] {
        resume_matches("bouncing_box.ron", name, 0.5, 1e-3, 150);
    }
    resume_matches("rope_motor.ron", "symplectic-euler", 0.2, 1e-3, 50);
    resume_matches("rope_motor.ron", "implicit-midpoint", 0.2, 1e-3, 50);
}

/// The memory is what makes the difference: resumed without it, velocity
/// Verlet on a damped scene (whose cached acceleration was taken at the
/// predicted velocity) and DOPRI5 (whose PI controller remembers the last
/// error) leave the uninterrupted trajectory.
#[test]
fn resuming_without_the_integrator_memory_is_not_exact() {
    let (whole, forgot) = resume_pair("bridge.ron", "verlet", 0.2, 1e-3, 80, true);
    assert!(whole != forgot, "verlet: the memory made no difference");
    // dopri5's next step is part of its memory: a checkpoint without it is
    // refused rather than resumed inexactly.
    let r = std::panic::catch_unwind(|| resume_pair("bridge.ron", "dopri5", 0.2, 2e-2, 3, true));
    let msg = r.err().and_then(|e| e.downcast::<String>().ok()).unwrap();
    assert!(
        msg.contains("memory is empty: dopri5 stores its next step"),
        "{msg}"
    );
}
