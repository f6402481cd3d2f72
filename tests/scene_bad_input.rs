//! Bad scene files: every one is a typed error at a line and column inside
//! the file that names the culprit — never a panic, a hang, a stack
//! overflow or a system built from a value the runtime cannot use.
//!
//! Each test states the file's defect; where a check could wrongly refuse
//! a good file, the good neighbour is loaded too.

use phasespace::scene::{self, SceneError, SceneErrorKind};
use phasespace::stepper::Stepper;
use phasespace::Integrator;
use std::path::Path;

/// Whether the error's position is inside `src`: a line from 1 to the
/// number of lines (`\n`-separated, so a final newline opens an empty last
/// line), a column from 1 to one past the line's last character.
fn inside(src: &str, e: &SceneError) -> bool {
    let lines: Vec<&str> = src.split('\n').collect();
    let (line, column) = (e.line(), e.column());
    line >= 1 && line <= lines.len() && column >= 1 && column <= lines[line - 1].chars().count() + 1
}

/// The error of `src`, checked to be inside it and to print its position.
fn error_of(src: &str) -> SceneError {
    let e = scene::from_str(src, "case.ron").expect_err("the file is malformed");
    assert!(inside(src, &e), "{e} is outside the file");
    assert!(
        e.to_string()
            .starts_with(&format!("case.ron:{}:{}: ", e.line(), e.column())),
        "{e}"
    );
    e
}

/// The (line, column) of the first `token` at or after line `from` (1-based),
/// columns in characters.
fn where_is(src: &str, from: usize, token: &str) -> (usize, usize) {
    for (i, l) in src.lines().enumerate().skip(from - 1) {
        if let Some(b) = l.find(token) {
            return (i + 1, l[..b].chars().count() + 1);
        }
    }
    panic!("`{token}` not in the file after line {from}");
}

/// Assert that `src` fails at the first `token` from line `from` with a
/// message containing `words`.
fn fails_at(src: &str, from: usize, token: &str, words: &str) -> SceneError {
    let e = error_of(src);
    assert_eq!((e.line(), e.column()), where_is(src, from, token), "{e}");
    assert!(e.to_string().contains(words), "`{e}` should say `{words}`");
    e
}

/// A two-particle scene with `extra` elements after the particles.
fn scene_with(extra: &str) -> String {
    format!(
        "Scene(\n    duration: 1.0,\n    integrator: (name: \"rk4\", dt: 0.01),\n    elements: [\n        Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n        Particle(mass: 1.0, x: (1.0, 0.0, 0.0)),\n{extra}\n    ],\n)\n"
    )
}

// ----- text: encoding, raw strings, multi-byte characters, truncation ----

/// The reproducer of the locate panic: a raw string ending in a backslash
/// after an error of meaning, and a file ending in a multi-byte character
/// with no final newline. The error is at the mass.
#[test]
fn a_raw_string_ending_in_a_backslash_and_a_final_e_acute() {
    let src = "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: -1.0, x: (0.0, 0.0, 0.0)),\n  ],\n  name: r\"\\\",\n)\n// \u{e9}";
    assert!(src.ends_with("// é") && src.contains(r#"name: r"\","#));
    let e = fails_at(src, 2, "-1.0", "invalid mass -1");
    assert_eq!((e.line(), e.column()), (2, 18));
}

/// A raw string with a quote inside (`r#"x"y"#`) before the error does not
/// move the error to 1:1.
#[test]
fn a_raw_string_with_a_quote_before_the_error() {
    let src = "Scene(\n  name: r#\"x\"y\"#,\n  description: r##\"a \"# (\"##,\n  duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: -1.0, x: (0.0, 0.0, 0.0)),\n  ],\n)";
    let l = scene::parse(src, "case.ron").unwrap();
    assert_eq!(
        (l.name.as_str(), l.description.as_str()),
        ("x\"y", "a \"# (")
    );
    fails_at(src, 5, "-1.0", "invalid mass");
}

/// Columns count characters: two-byte, three-byte and four-byte characters
/// before an error on the same line, in strings and comments.
#[test]
fn multibyte_characters_before_an_error_on_its_line() {
    let src = scene_with(
        "        /* é€😀 */ Spring(a: 0, b: 1, ks: -3.0, kd: 0.0), // ü\n        Drag(k: 0.1),",
    )
    .replace("duration: 1.0", "description: \"Köln 😀\", duration: 1.0");
    let e = fails_at(&src, 7, "-3.0", "ks");
    // `-3.0` is at byte 47 of its line but character 42.
    assert_eq!(e.column(), 42, "{e}");
}

/// A file that is not UTF-8 is an error at its first invalid byte, through
/// `from_bytes` and through `load`.
#[test]
fn non_utf8_bytes_are_an_error_at_the_byte() {
    let good = scene_with("        Drag(k: 0.1),");
    scene::from_str(&good, "good.ron").unwrap();
    let mut bytes = good.clone().into_bytes();
    // Line 6 is "        Particle(mass: 1.0, x: (1.0, 0.0, 0.0)),"; put a
    // lone continuation byte after `é` at its column 10.
    let line6 = bytes
        .split(|&b| b == b'\n')
        .take(5)
        .map(|l| l.len() + 1)
        .sum::<usize>();
    bytes.splice(line6 + 8..line6 + 8, "é".bytes().chain([0x80]));
    let e = scene::from_bytes(&bytes, "case.ron").unwrap_err();
    assert_eq!((e.line(), e.column()), (6, 10), "{e}");
    assert_eq!(e.kind, SceneErrorKind::Syntax);
    assert!(e.to_string().contains("0x80) is not UTF-8"), "{e}");

    let path = std::env::temp_dir().join("phasespace-non-utf8.ron");
    std::fs::write(
        &path,
        [b"// latin-1 \xe9t\xe9\n".as_slice(), &bytes].concat(),
    )
    .unwrap();
    let e = scene::load(&path).unwrap_err();
    assert_eq!((e.line(), e.column()), (1, 12), "{e}");
    assert!(e.to_string().contains("0xe9) is not UTF-8"), "{e}");
}

/// An empty file, or one of whitespace only, says it holds no scene.
#[test]
fn empty_files_hold_no_scene() {
    for src in ["", "\n", "   \n\t\n  ", "\r\n"] {
        let e = error_of(src);
        assert!(e.to_string().contains("holds no scene"), "{src:?}: {e}");
        assert_eq!(e.kind, SceneErrorKind::Syntax);
    }
    // Comments only: RON's own error, also inside the file.
    let e = error_of("// nothing here\n/* still nothing */");
    assert_eq!(e.line(), 2, "{e}");
}

/// Every truncation of an example scene (each line end and every 7th byte)
/// is an error inside the file, except the whole file.
#[test]
fn truncated_example_files_are_errors_inside_the_file() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes");
    for name in ["bridge.ron", "mechanism.ron", "rope_motor.ron"] {
        let src = std::fs::read_to_string(dir.join(name)).unwrap();
        let end = src.trim_end().len();
        let mut cuts: Vec<usize> = src.match_indices('\n').map(|(i, _)| i).collect();
        cuts.extend((0..end).step_by(7));
        let mut errors = 0;
        for cut in cuts
            .into_iter()
            .filter(|&c| c < end && src.is_char_boundary(c))
        {
            let text = &src[..cut];
            match scene::from_str(text, "case.ron") {
                Err(e) => {
                    assert!(inside(text, &e), "{name} cut at {cut}: {e}");
                    errors += 1;
                }
                Ok(_) => panic!("{name} cut at byte {cut} of {end} loaded"),
            }
        }
        assert!(errors > 100, "{name}: {errors} truncations");
        scene::from_str(&src, name).unwrap();
    }
}

// ----- numbers and indices ----------------------------------------------

/// An index that does not fit `usize` is RON's error at its line; one that
/// fits but exceeds the particles is ours, at the index itself.
#[test]
fn integer_overflow_in_indices() {
    let huge = "123456789012345678901234567890";
    for el in [
        format!("        Spring(a: 0, b: {huge}, ks: 1.0, kd: 0.0),"),
        format!("        Fixed(particle: {huge}),"),
        format!(
            "        Constraint(name: \"distance\", particles: [0, {huge}], ks: 1.0, kd: 0.0),"
        ),
        format!("        Pair(laws: [SoftRepulsion(stiffness: 1.0, radius: 0.1)], on: [{huge}]),"),
        "        Spring(a: -1, b: 0, ks: 1.0, kd: 0.0),".to_string(),
    ] {
        let e = error_of(&scene_with(&el));
        assert_eq!(e.line(), 7, "{el}: {e}");
        assert_eq!(e.kind, SceneErrorKind::Syntax, "{el}: {e}");
    }
    let max = usize::MAX.to_string();
    for el in [
        format!("        Spring(a: 0, b: {max}, ks: 1.0, kd: 0.0),"),
        format!("        Fixed(particle: {max}),"),
        format!(
            "        Motor(particle: {max}, center: (0.0, 0.0, 0.0), radius: 1.0, omega: 1.0),"
        ),
        format!("        Constraint(name: \"distance\", particles: [0, {max}], ks: 1.0, kd: 0.0),"),
        format!(
            "        Pair(laws: [SoftRepulsion(stiffness: 1.0, radius: 0.1)], on: [0, {max}]),"
        ),
    ] {
        fails_at(&scene_with(&el), 7, &max, "out of range");
    }
}

/// Numbers that overflow to infinity (`1e400`) or are NaN are refused at
/// the number.
#[test]
fn overflowing_and_nan_numbers_are_refused_at_the_number() {
    fails_at(
        &scene_with("        Spring(a: 0, b: 1, ks: 1e400, kd: 0.0),"),
        7,
        "1e400",
        "ks",
    );
    fails_at(
        &scene_with("        Particle(mass: 1.0, x: (0.0, -1e999, 0.0)),"),
        7,
        "-1e999",
        "not finite",
    );
    fails_at(&scene_with("        Drag(k: NaN),"), 7, "NaN", "drag");
}

/// A mass whose inverse is infinite (subnormal, `5e-324`) is refused at
/// the mass, up to the last one below the bound; the first mass with a
/// finite inverse loads, and so does `1e-300`.
#[test]
fn subnormal_masses_are_refused() {
    for m in ["5e-324", "1e-310", "5.562684646268003e-309"] {
        let el = format!("        Particle(mass: {m}, x: (2.0, 0.0, 0.0)),");
        let e = fails_at(
            &scene_with(&el),
            7,
            m,
            &format!("invalid mass {m}: its inverse 1/m is not finite"),
        );
        assert_eq!(e.kind, SceneErrorKind::Invalid);
        assert!(e.expected.unwrap().contains("above 5.6e-309 kg"));
    }
    for m in ["5.56268464626801e-309", "1e-300"] {
        let el = format!("        Particle(mass: {m}, x: (2.0, 0.0, 0.0)),");
        let l = scene::from_str(&scene_with(&el), "ok.ron").unwrap_or_else(|e| panic!("{m}: {e}"));
        assert!(l.system.inverse_masses()[2].is_finite());
    }
}

// ----- elements that refer to one particle twice -----------------------

/// A spring from a particle to itself is refused at load, at `b`.
#[test]
fn a_spring_on_one_particle_is_refused_at_load() {
    // The error is on the value of `b`.
    let e = fails_at(
        &scene_with("        Spring(a: 1, b: 1, ks: 1.0, kd: 0.0),"),
        7,
        "1, ks",
        "particle 1 is listed twice in this spring",
    );
    assert_eq!(e.kind, SceneErrorKind::Invalid);
}

/// A constraint on one particle twice is refused at load, on the second
/// occurrence; distinct particles load.
#[test]
fn a_constraint_on_a_repeated_particle_is_refused_at_load() {
    fails_at(
        &scene_with("        Constraint(name: \"distance\", particles: [0, 0], ks: 1.0, kd: 0.0),"),
        7,
        "0]",
        "particle 0 is listed twice in this `distance` constraint",
    );
    let three = "        Particle(mass: 1.0, x: (0.0, 1.0, 0.0)),\n";
    fails_at(
        &scene_with(&format!(
            "{three}        Constraint(name: \"angle\", particles: [1, 0, 1], ks: 1.0, kd: 0.0),"
        )),
        8,
        "1],",
        "particle 1 is listed twice",
    );
    let l = scene::from_str(
        &scene_with(&format!(
            "{three}        Constraint(name: \"angle\", particles: [1, 0, 2], ks: 1.0, kd: 0.0),"
        )),
        "ok.ron",
    )
    .unwrap();
    assert_eq!(l.system.forces().len(), 1);
}

/// Two controllers on one particle (two `Fixed`, `Fixed` and `Motor`, in
/// either order) are refused on the second; controllers on different
/// particles load.
#[test]
fn two_controllers_on_one_particle_are_refused_on_the_second() {
    let motor = "Motor(particle: 1, center: (0.0, 0.0, 0.0), radius: 1.0, omega: 1.0)";
    for (first, second, kind) in [
        (
            "Fixed(particle: 1)",
            "Fixed(particle: 1, at: (0.0, 2.0, 0.0))",
            "Fixed",
        ),
        ("Fixed(particle: 1)", motor, "Fixed"),
        (motor, "Fixed(particle: 1)", "Motor"),
    ] {
        let src = scene_with(&format!(
            "        {first},\n        Drag(k: 0.1),\n        {second},"
        ));
        let e = fails_at(
            &src,
            9,
            "1",
            &format!("particle 1 is already controlled by the {kind} of elements[2]"),
        );
        assert!(e.expected.unwrap().contains("at most one controller"));
    }
    let l = scene::from_str(
        &scene_with("        Fixed(particle: 0),\n        Motor(particle: 1, center: (0.0, 0.0, 0.0), radius: 1.0, omega: 1.0),"),
        "ok.ron",
    )
    .unwrap();
    assert!(l.system.is_controlled(0) && l.system.is_controlled(1));
}

/// Controllers are validated at load: a non-finite `Fixed.at` at `at`, a
/// motor whose circle or speed overflows at its radius or omega.
#[test]
fn fixed_at_and_motor_values_are_validated() {
    fails_at(
        &scene_with("        Fixed(particle: 1, at: (0.0, NaN, 0.0)),"),
        7,
        "(0.0, NaN",
        "position",
    );
    fails_at(
        &scene_with(
            "        Motor(particle: 1, center: (1e308, 0.0, 0.0), radius: 1e308, omega: 1.0, phase: 1.5707963267948966),",
        ),
        7,
        "1e308, omega",
        "beyond the finite range",
    );
    fails_at(
        &scene_with(
            "        Motor(particle: 1, center: (0.0, 0.0, 0.0), radius: 1e200, omega: 1e200),",
        ),
        7,
        "1e200)",
        "speed",
    );
    fails_at(
        &scene_with(
            "        Motor(particle: 1, center: (0.0, 0.0, 0.0), radius: -1.0, omega: 1.0),",
        ),
        7,
        "-1.0",
        "radius",
    );
    // A large but finite circle loads.
    scene::from_str(
        &scene_with(
            "        Motor(particle: 1, center: (1e300, 0.0, 0.0), radius: 1e300, omega: 1e7),",
        ),
        "ok.ron",
    )
    .unwrap();
}

// ----- optional fields without Some(…) ---------------------------------

/// `rest: 1.0`, `at: (…)`, `rtol`, `atol` are read as plain values and
/// take effect; `Some(…)` is read the same.
#[test]
fn optional_fields_need_no_some() {
    // Particles 1 m apart, rest 0.5: elastic energy ks/2 (1 − 0.5)².
    let plain = scene_with(
        "        Spring(a: 0, b: 1, ks: 8.0, kd: 0.0, rest: 0.5),\n        Fixed(particle: 0, at: (0.0, 2.0, 0.0)),",
    )
    .replace("dt: 0.01)", "dt: 0.01, rtol: 1e-8, atol: 1e-11)");
    let wrapped = plain
        .replace("rest: 0.5", "rest: Some(0.5)")
        .replace("at: (0.0, 2.0, 0.0)", "at: Some((0.0, 2.0, 0.0))")
        .replace("rtol: 1e-8", "rtol: Some(1e-8)")
        .replace("atol: 1e-11", "atol: Some(1e-11)");
    let a = scene::from_str(&plain, "plain.ron").unwrap_or_else(|e| panic!("{e}"));
    let b = scene::from_str(&wrapped, "wrapped.ron").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(a.scene.elements, b.scene.elements);
    assert_eq!(a.scene.integrator, b.scene.integrator);
    assert_eq!(a.scene.integrator.rtol, Some(1e-8));
    assert_eq!(a.scene.integrator.atol, Some(1e-11));
    assert_eq!(
        a.system.positions()[0],
        phasespace::Vec3::new(0.0, 2.0, 0.0)
    );
    // The spring's rest length is 0.5, not the initial distance 1: with
    // particle 0 moved to (0, 2, 0), |l| = √5.
    let stretch = 5f64.sqrt() - 0.5;
    let elastic = a.system.energy().elastic;
    assert!(
        (elastic - 4.0 * stretch * stretch).abs() < 1e-12,
        "{elastic}"
    );
    // Errors inside Some(…) and plain values are placed alike.
    let nan = wrapped.replace("(0.0, 2.0, 0.0)", "(0.0, NaN, 0.0)");
    fails_at(&nan, 8, "(0.0, NaN", "position");
}

/// Tolerances in a scene file reach the adaptive integrator: on an
/// undamped spring oscillator (closed form `x(t) = A cos ωt`), dopri5 at
/// `rtol = 1e-10` is far closer to the closed form than at `rtol = 1e-3`.
/// Bad tolerances are refused at their value.
#[test]
fn tolerances_in_scene_files_control_the_adaptive_error() {
    let osc = |tol: &str| {
        format!(
            "Scene(duration: 4.0, integrator: (name: \"dopri5\", dt: 0.5, {tol}), elements: [\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n  Particle(mass: 1.0, x: (1.5, 0.0, 0.0)),\n  Fixed(particle: 0),\n  Spring(a: 0, b: 1, ks: 4.0, kd: 0.0, rest: 1.0),\n])"
        )
    };
    let error = |tol: &str| {
        let mut l = scene::from_str(&osc(tol), "osc.ron").unwrap_or_else(|e| panic!("{e}"));
        let mut stepper = Stepper::new(&l.scene.integrator, &l.system).unwrap();
        for _ in 0..4 {
            stepper.step(&mut l.system, 0.5).unwrap();
        }
        // ω = √(ks/m) = 2, amplitude 0.5 about the rest length.
        let exact = 1.0 + 0.5 * (2.0f64 * 2.0).cos();
        (l.system.positions()[1].x - exact).abs()
    };
    let loose = error("rtol: 1e-3, atol: 1e-6");
    let tight = error("rtol: 1e-10, atol: 1e-13");
    assert!(tight < 1e-8, "rtol 1e-10: error {tight:e}");
    assert!(
        loose > 100.0 * tight,
        "rtol 1e-3: {loose:e}, rtol 1e-10: {tight:e}"
    );

    for (tol, token, words) in [
        ("rtol: 2.0", "2.0", "invalid tolerance rtol = 2"),
        ("rtol: 0.0", "0.0)", "invalid tolerance rtol = 0"),
        ("atol: -1e-9", "-1e-9", "invalid tolerance atol"),
        ("rtol: NaN", "NaN", "invalid tolerance rtol = NaN"),
        ("rtol: 5e-324", "5e-324", "invalid tolerance rtol = 5e-324"),
        (
            "rtol: 2.2e-15",
            "2.2e-15",
            "invalid tolerance rtol = 2.2e-15",
        ),
    ] {
        fails_at(&osc(tol), 1, token, words);
    }
    // Just above ten units of round-off is accepted.
    let min = phasespace::scene::build::RTOL_MIN;
    assert_eq!(min, 10.0 * f64::EPSILON);
    scene::from_str(&osc(&format!("rtol: {:e}", min * 1.01)), "ok.ron").unwrap();
}

// ----- size and depth ---------------------------------------------------

/// 100,000 levels of nesting in any place — the element list, a vector, a
/// parameter map, the top level — is an error at the first bracket the
/// scene's types do not allow, not a stack overflow: on a thread with a
/// 1 MiB stack, to show that neither parsing nor locating recurses with
/// the depth.
#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    const DEPTH: usize = 100_000;
    let cases = [
        scene_with(&format!("        {}", "[".repeat(DEPTH))),
        scene_with(&format!(
            "        Particle(mass: 1.0, x: {}1.0{}),",
            "(".repeat(DEPTH),
            ")".repeat(DEPTH)
        )),
        scene_with(&format!(
            "        Constraint(name: \"distance\", particles: [0, 1], params: {}, ks: 1.0, kd: 0.0),",
            "{\"r\": ".repeat(DEPTH) + &"}".repeat(DEPTH)
        )),
        "Some(".repeat(DEPTH),
    ];
    std::thread::Builder::new()
        .stack_size(1 << 20)
        .spawn(move || {
            for src in &cases {
                let e = error_of(src);
                assert!(e.line() <= 7, "{e}");
            }
        })
        .unwrap()
        .join()
        .unwrap();
}

/// A 50 MB file: a million particles whose last has a negative mass is an
/// error at that last particle's line and column; 50 MB of one unbroken
/// line of garbage after a valid start is an error inside that line.
#[test]
fn fifty_megabyte_files_are_located_errors() {
    let line = "        Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n";
    let n = 50_000_000 / line.len();
    let body = line.repeat(n) + "        Particle(mass: -7.5, x: (0.0, 0.0, 0.0)),";
    let src = scene_with(&body);
    assert!(src.len() > 50_000_000);
    let e = error_of(&src);
    assert_eq!((e.line(), e.column()), (7 + n, 24), "{e}");
    assert!(e.to_string().contains("invalid mass -7.5"), "{e}");

    let src = format!(
        "Scene(name: \"big\", duration: 1.0, {}",
        "x".repeat(50_000_000)
    );
    let e = error_of(&src);
    assert_eq!(e.line(), 1, "{e}");
    let src = format!("Scene(duration: {}", "9".repeat(50_000_000));
    let e = error_of(&src);
    assert_eq!(e.line(), 1, "{e}");
}
