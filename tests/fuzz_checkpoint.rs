//! A fuzz harness over checkpoint parsing, run by `cargo test` for a
//! bounded time: 60 s when `CI=true` is set, about 3 s otherwise.
//!
//! Seeds: real checkpoints written by runs of three scenes (springs and a
//! motor; energy constraints; planes) with fixed-step, symplectic,
//! adaptive and implicit integrators, and the corrupt cases the checks
//! exist for (a flipped digit, a short hex number, a negative time, a NaN
//! step size, `step = 2⁶⁴ − 1`, `steps = 0`). Mutations: byte flips,
//! truncation, deleted and duplicated spans, hex digits and numbers
//! replaced by extreme values; half of the mutants get their checksum
//! recomputed, so the checks behind the checksum are reached too.
//!
//! Asserts: parsing never panics; every accepted checkpoint passes its own
//! validation, writes back to text that parses to an equal checkpoint, and
//! resumes (a few steps) without a panic and with a finite state or a
//! typed error.

use phasespace::run::{self, checkpoint, Checkpoint, Exact, RunOptions};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phasespace-fuzz-ckpt-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/scenes")
        .join(name)
}

/// Real checkpoints of several scenes and integrators.
fn real_checkpoints() -> Vec<String> {
    let mut seeds = Vec::new();
    for (file, integrators, every) in [
        ("rope_motor.ron", &["rk4", "dopri5", "verlet"][..], 20),
        ("mechanism.ron", &["dop853", "backward-euler"][..], 20),
        ("bouncing_box.ron", &["symplectic-euler", "dopri5"][..], 20),
    ] {
        for integrator in integrators {
            let out = dir(&format!("seed-{file}-{integrator}"));
            let opts = RunOptions {
                integrator: Some((*integrator).into()),
                checkpoint_every: Some(every),
                stop_after: Some(2 * every + 1),
                out: out.clone(),
                ..RunOptions::default()
            };
            let r = run::run_file(&scene(file), &opts)
                .unwrap_or_else(|e| panic!("{file} {integrator}: {e}"));
            for c in &r.checkpoints {
                seeds.push(std::fs::read_to_string(c).unwrap());
            }
        }
    }
    assert!(seeds.len() >= 10, "{} seeds", seeds.len());
    seeds
}

/// The text with its checksum recomputed for its (changed) content.
fn rechecksum(text: &str) -> String {
    let mut offset = 0;
    let mut at = None;
    for line in text.split_inclusive('\n') {
        if line.trim_start().starts_with("checksum:") {
            at = Some(offset + line.len() - line.trim_start().len());
        }
        offset += line.len();
    }
    let Some(at) = at else {
        return text.to_string();
    };
    let rest = &text[at..];
    let end = rest.find('\n').map_or(text.len(), |e| at + e);
    let sum = checkpoint::fnv1a(&text.as_bytes()[..at]);
    format!("{}checksum: \"{sum:016x}\",{}", &text[..at], &text[end..])
}

/// The corrupt cases of the checks, from a valid checkpoint.
fn corrupt_cases(seed: &str) -> Vec<String> {
    let p = Path::new("seed.ron");
    let good = Checkpoint::from_text(seed, p).unwrap();
    let mut out = Vec::new();
    let at = seed.find("time: \"").unwrap() + 7;
    out.push(format!("{}{}", &seed[..at], &seed[at + 1..]));
    let mut flipped = seed.as_bytes().to_vec();
    flipped[at + 5] = if flipped[at + 5] == b'a' { b'b' } else { b'a' };
    out.push(String::from_utf8(flipped).unwrap());
    let changes: [fn(&mut Checkpoint); 4] = [
        |c| {
            c.time = Exact(-1.0);
            c.time_s = -1.0;
        },
        |c| {
            if let Some(h) = c.memory.first_mut() {
                *h = Exact(f64::NAN);
            }
        },
        |c| c.step = u64::MAX,
        |c| c.steps = 0,
    ];
    for change in changes {
        let mut c = good.clone();
        change(&mut c);
        // (A method without memory has no step size to corrupt.)
        if c.to_text().unwrap() != good.to_text().unwrap() {
            out.push(c.to_text().unwrap());
        }
    }
    out
}

fn mutate(rng: &mut Rng, text: &str) -> Vec<u8> {
    let mut b = text.as_bytes().to_vec();
    let n = b.len();
    match rng.below(7) {
        0 => {
            let i = rng.below(n);
            b[i] ^= 1 << rng.below(8);
        }
        1 => b.truncate(rng.below(n)),
        2 => {
            let i = rng.below(n);
            let len = rng.below(40).min(n - i);
            b.drain(i..i + len);
        }
        3 => {
            let i = rng.below(n);
            let len = rng.below(60).min(n - i);
            let span: Vec<u8> = b[i..i + len].to_vec();
            let j = rng.below(b.len());
            b.splice(j..j, span);
        }
        4 => {
            // A hex digit replaced by another character.
            let digits: Vec<usize> = (0..n).filter(|&i| b[i].is_ascii_hexdigit()).collect();
            if let Some(&i) = digits.get(rng.below(digits.len())) {
                b[i] = b"0123456789abcdefgG-+ "[rng.below(21)];
            }
        }
        5 => {
            // A decimal number replaced by an extreme one.
            let starts: Vec<usize> = (1..n)
                .filter(|&i| b[i].is_ascii_digit() && !b[i - 1].is_ascii_alphanumeric())
                .collect();
            if let Some(&i) = starts.get(rng.below(starts.len())) {
                let mut j = i;
                while j < n && (b[j].is_ascii_digit() || b[j] == b'.') {
                    j += 1;
                }
                let v: &[u8] = [
                    &b"18446744073709551615"[..],
                    b"18446744073709551616",
                    b"0",
                    b"1e308",
                    b"-1",
                    b"NaN",
                    b"inf",
                    b"4294967296",
                ][rng.below(8)];
                b.splice(i..j, v.iter().copied());
            }
        }
        _ => {
            // A 16-digit bit pattern replaced by NaN, inf, -0 or a subnormal.
            let quotes: Vec<usize> = (0..n.saturating_sub(17))
                .filter(|&i| b[i] == b'"' && b[i + 17] == b'"')
                .collect();
            if let Some(&i) = quotes.get(rng.below(quotes.len())) {
                let v = [f64::NAN, f64::INFINITY, -0.0, 5e-324, -1.0, 1e300][rng.below(6)];
                let hex = format!("{:016x}", v.to_bits());
                b[i + 1..i + 17].copy_from_slice(hex.as_bytes());
            }
        }
    }
    b
}

/// Parse `bytes` as a checkpoint file; check what an accepted one must be.
fn check(bytes: &[u8], file: &Path, scratch: &Path, resumed: &mut usize) {
    std::fs::write(file, bytes).unwrap();
    let loaded = std::panic::catch_unwind(|| Checkpoint::load(file));
    let Ok(loaded) = loaded else {
        panic!(
            "Checkpoint::load panicked on:\n{}",
            String::from_utf8_lossy(bytes)
        );
    };
    let Ok(c) = loaded else { return };
    c.check()
        .expect("an accepted checkpoint passes its own checks");
    assert_eq!(c.version, checkpoint::VERSION);
    assert!(c.step <= c.steps && c.steps > 0);
    assert!(c.time.0.is_finite() && c.time.0 >= 0.0);
    let again = Checkpoint::from_text(&c.to_text().unwrap(), file).unwrap();
    assert_eq!(again.to_text().unwrap(), c.to_text().unwrap());
    if *resumed < 40 {
        *resumed += 1;
        let opts = RunOptions {
            stop_after: Some(c.step + 3),
            out: scratch.to_path_buf(),
            ..RunOptions::default()
        };
        let r = std::panic::catch_unwind(|| run::resume(file, &opts));
        match r {
            Err(_) => panic!("resume panicked on:\n{}", String::from_utf8_lossy(bytes)),
            Ok(Ok(r)) => assert!(
                r.state.iter().all(|v| v.is_finite()),
                "a resumed run kept a non-finite state"
            ),
            Ok(Err(_)) => {}
        }
    }
}

#[test]
fn checkpoint_parsing_survives_mutation() {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true" || v == "1");
    let budget = Duration::from_secs(if ci { 60 } else { 3 });
    let seeds = real_checkpoints();
    let work = dir("work");
    let file = work.join("mutant.ron");
    let mut corpus: Vec<String> = seeds.clone();
    for s in seeds.iter().step_by(3) {
        corpus.extend(corrupt_cases(s));
    }
    let mut resumed = 0;
    // Every seed and corrupt case once, then mutants until the budget.
    let mut accepted_seeds = 0;
    for s in &corpus {
        std::fs::write(&file, s).unwrap();
        if Checkpoint::load(&file).is_ok() {
            accepted_seeds += 1;
        }
        check(s.as_bytes(), &file, &work, &mut resumed);
    }
    assert_eq!(
        accepted_seeds,
        seeds.len(),
        "only the real checkpoints are accepted"
    );
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let start = Instant::now();
    let (mut cases, mut accepted) = (0u64, 0u64);
    while start.elapsed() < budget {
        let seed = &corpus[rng.below(corpus.len())];
        let mut bytes = mutate(&mut rng, seed);
        if rng.below(2) == 0 {
            if let Ok(t) = String::from_utf8(bytes.clone()) {
                bytes = rechecksum(&t).into_bytes();
            }
        }
        std::fs::write(&file, &bytes).unwrap();
        if Checkpoint::load(&file).is_ok() {
            accepted += 1;
        }
        check(&bytes, &file, &work, &mut resumed);
        cases += 1;
    }
    eprintln!("{cases} mutants, {accepted} accepted, {resumed} resumed");
    assert!(cases > 100, "{cases} mutants in {budget:?}");
}
