//! A mutation fuzzer over scene files: parse, build, and a few steps.
//!
//! Seeds are every `examples/scenes/*.ron` and the reproducers of bugs
//! found in scene files ([`REPRODUCERS`]). Each case applies one to three
//! mutations to a seed — a flipped bit, a truncation, a number replaced
//! by NaN, ±inf, a huge, overflowing or subnormal value, an index
//! replaced by a huge one, an element line duplicated, a random character
//! inserted (multi-byte ones and RON's quotes and brackets included), the
//! integrator replaced by another — and checks what every scene file must
//! satisfy:
//!
//! - loading never panics and never hangs (a watchdog fails the test when
//!   one case takes longer than [`CASE_LIMIT`]);
//! - every error carries a position inside the file: a line from 1 to the
//!   number of lines and a column from 1 to one past the line's last
//!   character, printed as `file:line:column: …`;
//! - a system that builds steps a few times, each step either fine or a
//!   typed error, and its state stays finite either way.
//!
//! The run is bounded in time: [`budget`] gives 60 s when `CI=true` and 3 s
//! otherwise (`PHASESPACE_FUZZ_SECONDS` overrides both). The seed of the
//! random stream is printed; `PHASESPACE_FUZZ_SEED` replays one, and a
//! failing input is written to `target/fuzz_scene_failure.ron`.

use phasespace::scene::{self, SceneError, SceneErrorKind};
use phasespace::stepper::Stepper;
use phasespace::Integrator;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Longest one case may take before it counts as a hang.
const CASE_LIMIT: Duration = Duration::from_secs(60);

/// Steps taken on every system that builds.
const STEPS: usize = 3;

/// Longest step taken (s): the scene's `dt`, but never more than its
/// duration or this. An adaptive method's output step of `1e300` s on a
/// scene with a 1 s period needs ~`1e300` internal steps; refusing those is
/// the runtime's step limit, tested with the runtime, not a property of
/// the file.
const MAX_STEP: f64 = 1.0;

/// The bugs found in scene files, as the files that showed them.
const REPRODUCERS: &[&str] = &[
    // A raw string ending in a backslash after an error of meaning, and a
    // file ending in a multi-byte character with no final newline (the
    // locator sliced inside `é`).
    "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: -1.0, x: (0.0, 0.0, 0.0)),\n  ],\n  name: r\"\\\",\n)\n// \u{e9}",
    // A raw string with a quote inside before the error (placed at 1:1).
    "Scene(name: r#\"x\"y\"#, duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: -1.0, x: (0.0, 0.0, 0.0)),\n])\n",
    // A subnormal mass (1/m infinite) with an implicit integrator.
    "Scene(duration: 1.0, integrator: (name: \"backward-euler\", dt: 0.01), elements: [\n  Particle(mass: 5e-324, x: (0.0, 0.0, 0.0)),\n  Particle(mass: 1.0, x: (1.0, 0.0, 0.0)),\n  Spring(a: 0, b: 1, ks: 10.0, kd: 0.1),\n  Gravity(g: (0.0, -9.81, 0.0)),\n])\n",
    // A spring and a constraint on one particle twice.
    "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n  Spring(a: 0, b: 0, ks: 10.0, kd: 0.1),\n])\n",
    "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n  Particle(mass: 1.0, x: (1.0, 0.0, 0.0)),\n  Constraint(name: \"distance\", particles: [0, 0], ks: 10.0, kd: 0.1),\n])\n",
    // Two controllers on one particle.
    "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n  Fixed(particle: 0),\n  Fixed(particle: 0, at: (1.0, 0.0, 0.0)),\n  Motor(particle: 0, center: (0.0, 0.0, 0.0), radius: 0.5, omega: 6.0),\n])\n",
    // Optional fields without Some(…).
    "Scene(duration: 1.0, integrator: (name: \"dopri5\", dt: 0.01, rtol: 1e-8, atol: 1e-10), elements: [\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n  Particle(mass: 1.0, x: (1.0, 0.0, 0.0)),\n  Fixed(particle: 0, at: (0.0, 0.5, 0.0)),\n  Spring(a: 0, b: 1, ks: 10.0, kd: 0.1, rest: 1.0),\n  Gravity(g: (0.0, -9.81, 0.0)),\n])\n",
    // A velocity whose kinetic energy overflows.
    "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0), v: (1e160, 0.0, 0.0)),\n  Gravity(g: (0.0, -9.81, 0.0)),\n])\n",
    // Coincident particles under a pair force (a singular direction).
    "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.001), elements: [\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n  Particle(mass: 1.0, x: (0.005, 0.0, 0.0)),\n  Pair(laws: [SoftRepulsion(stiffness: 20.0, radius: 0.01), ShortRangeAttraction(strength: 4e-5, range: 0.015)], damping: 4e-3),\n])\n",
    // A step far larger than the run, with an adaptive method.
    "Scene(duration: 0.5, integrator: (name: \"dopri5\", dt: 1e300), elements: [\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n  Particle(mass: 1.0, x: (0.1, 0.0, 0.0)),\n  Motor(particle: 0, center: (0.0, 0.0, 0.0), radius: 0.1, omega: 6.283185307179586, normal: (0.0, 1.0, 0.0)),\n  Spring(a: 0, b: 1, ks: 100.0, kd: 0.1),\n])\n",
    // Indices that overflow, a huge motor, a non-finite anchor.
    "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n  Spring(a: 0, b: 18446744073709551616, ks: 1.0, kd: 0.0),\n])\n",
    "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),\n  Particle(mass: 1.0, x: (1.0, 0.0, 0.0)),\n  Motor(particle: 0, center: (1e308, 0.0, 0.0), radius: 1e308, omega: 1.0, phase: 1.5707963267948966),\n  Fixed(particle: 1, at: (NaN, 0.0, 0.0)),\n])\n",
    // Empty and whitespace-only files.
    "",
    "\n  \n",
];

/// The time the fuzzer runs.
fn budget() -> Duration {
    if let Some(s) = std::env::var("PHASESPACE_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
    {
        return Duration::from_secs_f64(s.max(0.0));
    }
    let ci = std::env::var("CI").is_ok_and(|v| v == "true" || v == "1");
    Duration::from_secs(if ci { 60 } else { 3 })
}

/// SplitMix64: a small, seedable stream of random numbers.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Byte ranges of the numbers in `text`: runs of digits, `.`, `e`, `E`,
/// `_`, with a leading sign, starting with a digit.
fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let prev_ident = i > 0 && (text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_');
        if text[i].is_ascii_digit() && !prev_ident {
            let start = if i > 0 && matches!(text[i - 1], b'-' | b'+') {
                i - 1
            } else {
                i
            };
            let mut end = i;
            while end < text.len()
                && (text[end].is_ascii_digit()
                    || matches!(text[end], b'.' | b'e' | b'E' | b'_')
                    || (matches!(text[end], b'-' | b'+') && matches!(text[end - 1], b'e' | b'E')))
            {
                end += 1;
            }
            out.push((start, end));
            i = end;
        } else {
            i += 1;
        }
    }
    out
}

/// Replacements for a number: non-finite, huge, overflowing, subnormal,
/// signed zeros, and a few ordinary values.
const NUMBERS: &[&str] = &[
    "NaN", "inf", "-inf", "1e308", "-1e308", "1e400", "-1e400", "5e-324", "1e-310", "0.0", "-0.0",
    "-1.0", "1e160", "1e-300", "2.5", "1",
];

/// Replacements for an index: huge, overflowing `u64`, at the boundary.
const INDICES: &[&str] = &[
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999999",
    "4294967296",
    "0",
    "1",
    "3",
    "-1",
];

/// Characters inserted at random: RON's punctuation and multi-byte text.
const INSERTS: &[&str] = &[
    "\"", "r\"", "r#\"", "\"#", "'", "\\", "(", ")", "[", "]", "{", "}", ",", ":", "/*", "*/",
    "//", "\n", "é", "€", "😀", "Some(", "None", "#", "\r",
];

/// One mutation of `text`.
fn mutate(rng: &mut Rng, text: &mut Vec<u8>) {
    let len = text.len();
    match rng.below(8) {
        // A flipped bit.
        0 if len > 0 => {
            let i = rng.below(len);
            text[i] ^= 1 << rng.below(8);
        }
        // Truncation.
        1 if len > 0 => text.truncate(rng.below(len)),
        // A number replaced (integers are often indices).
        2 | 3 => {
            let nums = numbers(text);
            if nums.is_empty() {
                return;
            }
            let (a, b) = *rng.pick(&nums);
            let integer = text[a..b].iter().all(|c| c.is_ascii_digit());
            let with = if integer && rng.below(2) == 0 {
                rng.pick(INDICES)
            } else {
                rng.pick(NUMBERS)
            };
            text.splice(a..b, with.bytes());
        }
        // An element (a line that opens a variant) duplicated.
        4 => {
            let lines: Vec<(usize, usize)> = line_ranges(text)
                .into_iter()
                .filter(|&(a, b)| {
                    let l = &text[a..b];
                    let t = l
                        .iter()
                        .position(|c| !c.is_ascii_whitespace())
                        .unwrap_or(l.len());
                    l.get(t).is_some_and(|c| c.is_ascii_uppercase()) && l.contains(&b'(')
                })
                .collect();
            if lines.is_empty() {
                return;
            }
            let (a, b) = *rng.pick(&lines);
            let copy: Vec<u8> = text[a..b].to_vec();
            let copy = [copy.as_slice(), b"\n"].concat();
            text.splice(a..a, copy);
        }
        // A character inserted.
        5 => {
            let i = rng.below(len + 1);
            text.splice(i..i, rng.pick(INSERTS).bytes());
        }
        // Another integrator.
        6 => {
            let Some(at) = find(text, b"name: \"") else {
                return;
            };
            let from = at + 7;
            let to = text[from..]
                .iter()
                .position(|&c| c == b'"')
                .map_or(text.len(), |e| from + e);
            let name = rng.pick(phasespace::integrate::NAMES);
            text.splice(from..to, name.bytes());
        }
        // A line removed.
        _ => {
            let lines = line_ranges(text);
            if lines.is_empty() {
                return;
            }
            let (a, b) = *rng.pick(&lines);
            text.drain(a..(b + 1).min(text.len()));
        }
    }
}

/// The byte ranges of the lines of `text` (without their `\n`).
fn line_ranges(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &c) in text.iter().enumerate() {
        if c == b'\n' {
            out.push((start, i));
            start = i + 1;
        }
    }
    out.push((start, text.len()));
    out
}

fn find(text: &[u8], what: &[u8]) -> Option<usize> {
    text.windows(what.len()).position(|w| w == what)
}

/// Whether the error's position is inside `text` (see the module docs).
fn inside(text: &str, e: &SceneError) -> bool {
    let lines: Vec<&str> = text.split('\n').collect();
    let (line, column) = (e.line(), e.column());
    line >= 1 && line <= lines.len() && column >= 1 && column <= lines[line - 1].chars().count() + 1
}

/// Load `bytes` and step what builds; `Err` says what property failed.
fn check(bytes: &[u8]) -> Result<Outcome, String> {
    let loaded = match scene::from_bytes(bytes, "fuzz.ron") {
        Err(e) => {
            if matches!(e.kind, SceneErrorKind::Io(_)) || e.position.is_none() {
                return Err(format!("an error without a position: {e}"));
            }
            // A non-UTF-8 byte shows as one U+FFFD character.
            let text = String::from_utf8_lossy(bytes);
            if !inside(&text, &e) {
                return Err(format!("the position of `{e}` is outside the file"));
            }
            let head = format!("fuzz.ron:{}:{}: ", e.line(), e.column());
            if !e.to_string().starts_with(&head) {
                return Err(format!("`{e}` does not start with {head}"));
            }
            return Ok(Outcome::Error);
        }
        Ok(l) => l,
    };
    let mut sys = loaded.system;
    let finite = |s: &phasespace::ParticleSystem| {
        s.time().is_finite()
            && s.positions()
                .iter()
                .chain(s.velocities())
                .all(|v| v.iter().all(|c| c.is_finite()))
    };
    if !finite(&sys) {
        return Err("a built system holds a non-finite state".into());
    }
    let Ok(mut stepper) = Stepper::new(&loaded.scene.integrator, &sys) else {
        return Ok(Outcome::Built);
    };
    // A run never takes a step longer than itself.
    let dt = loaded
        .scene
        .integrator
        .dt
        .min(loaded.scene.duration)
        .min(MAX_STEP);
    for k in 0..STEPS {
        let result = stepper.step(&mut sys, dt);
        if !finite(&sys) {
            return Err(format!(
                "step {k} ({result:?}) left a non-finite state at t = {}",
                sys.time()
            ));
        }
        if result.is_err() {
            return Ok(Outcome::StepError);
        }
    }
    Ok(Outcome::Stepped)
}

/// What became of a case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Outcome {
    Error,
    Built,
    StepError,
    Stepped,
}

fn seeds() -> Vec<(String, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    files.sort();
    let mut out: Vec<(String, Vec<u8>)> = files
        .iter()
        .map(|f| {
            (
                f.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(f).unwrap(),
            )
        })
        .collect();
    out.extend(
        REPRODUCERS
            .iter()
            .enumerate()
            .map(|(i, r)| (format!("reproducer {i}"), r.as_bytes().to_vec())),
    );
    // Text that is not UTF-8, and nesting far past any limit.
    out.push((
        "latin-1".into(),
        b"// \xe9t\xe9\nScene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [])"
            .to_vec(),
    ));
    out.push((
        "deep".into(),
        format!(
            "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [{}])",
            "[".repeat(100_000)
        )
        .into_bytes(),
    ));
    out
}

fn failure_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz_scene_failure.ron")
}

/// Run the cases on a worker thread; the test thread is the watchdog.
#[test]
fn mutated_scene_files_never_panic_hang_or_lose_a_position() {
    let seed = std::env::var("PHASESPACE_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(1, |d| d.as_nanos() as u64)
        });
    let budget = budget();
    eprintln!("fuzz_scene: seed {seed} (PHASESPACE_FUZZ_SEED), {budget:?}");
    let seeds = seeds();
    // The seeds themselves first: each must satisfy the properties.
    for (name, bytes) in &seeds {
        if let Err(why) = check(bytes) {
            panic!("seed {name}: {why}");
        }
    }
    let (tx, rx) = mpsc::channel::<Report>();
    let worker = std::thread::spawn(move || {
        let mut rng = Rng(seed);
        let start = Instant::now();
        let mut case = 0u64;
        while start.elapsed() < budget {
            let (name, seed_bytes) = rng.pick(&seeds);
            let mut bytes = seed_bytes.clone();
            for _ in 0..1 + rng.below(3) {
                mutate(&mut rng, &mut bytes);
            }
            if tx.send(Report::Start(case, bytes.clone())).is_err() {
                return;
            }
            let result = panic::catch_unwind(AssertUnwindSafe(|| check(&bytes)));
            let report = match result {
                Ok(Ok(outcome)) => Report::Done(outcome),
                Ok(Err(why)) => Report::Failed(format!("case {case} (from {name}): {why}")),
                Err(p) => {
                    let msg = p
                        .downcast_ref::<String>()
                        .cloned()
                        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                        .unwrap_or_default();
                    Report::Failed(format!("case {case} (from {name}): panic: {msg}"))
                }
            };
            let failed = matches!(report, Report::Failed(_));
            if tx.send(report).is_err() || failed {
                return;
            }
            case += 1;
        }
    });
    let mut counts = [0u64; 4];
    let mut current: Option<(u64, Vec<u8>)> = None;
    let mut failure = None;
    loop {
        match rx.recv_timeout(CASE_LIMIT) {
            Ok(Report::Start(case, bytes)) => current = Some((case, bytes)),
            Ok(Report::Done(outcome)) => counts[outcome as usize] += 1,
            Ok(Report::Failed(why)) => {
                failure = Some(why);
                break;
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                let case = current.as_ref().map_or(0, |c| c.0);
                failure = Some(format!(
                    "case {case} took longer than {CASE_LIMIT:?} (a hang)"
                ));
                break;
            }
        }
    }
    if let Some(why) = failure {
        let input = current.map(|c| c.1).unwrap_or_default();
        let file = failure_file();
        let _ = std::fs::write(&file, &input);
        panic!(
            "{why}\nseed {seed}; the input is in {}:\n{}",
            file.display(),
            String::from_utf8_lossy(&input[..input.len().min(2000)])
        );
    }
    worker.join().expect("the worker reports its panics");
    let total: u64 = counts.iter().sum();
    eprintln!(
        "fuzz_scene: {total} cases: {} located errors, {} built (no stepper), {} stopped by a typed step error, {} stepped {STEPS} times",
        counts[0], counts[1], counts[2], counts[3]
    );
    assert!(total > 0, "no case ran in {budget:?}");
    // The mutations reach every stage: errors, and systems that step.
    if total >= 200 {
        assert!(counts[0] > 0 && counts[3] > 0, "{counts:?}");
    }
}

/// What the worker tells the watchdog.
enum Report {
    Start(u64, Vec<u8>),
    Done(Outcome),
    Failed(String),
}

/// The mutations do what they say: numbers are found (with signs and
/// exponents, not inside identifiers), replaced, and lines duplicated.
#[test]
fn the_mutations_find_numbers_and_elements() {
    let text = b"P(mass: -1.5e-3, x: (0.0, 2, 3)), dt2: 7, e1: 1e+5";
    let found: Vec<&str> = numbers(text)
        .iter()
        .map(|&(a, b)| std::str::from_utf8(&text[a..b]).unwrap())
        .collect();
    assert_eq!(found, ["-1.5e-3", "0.0", "2", "3", "7", "1e+5"]);
    let mut rng = Rng(7);
    let mut seen_dup = false;
    for _ in 0..200 {
        let mut t = b"Scene(elements: [\n  Particle(mass: 1.0),\n])".to_vec();
        mutate(&mut rng, &mut t);
        seen_dup |= t
            .windows(b"Particle".len())
            .filter(|w| w == b"Particle")
            .count()
            == 2;
    }
    assert!(seen_dup, "no element was duplicated in 200 mutations");
}
