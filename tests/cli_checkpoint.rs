//! Checkpoints are accepted only when they are what a run wrote: a changed
//! byte fails the checksum, a value out of range fails validation even
//! with a recomputed checksum, a foreign scene is refused, and resuming
//! leaves every counter where the uninterrupted run has it (the adaptive
//! methods used to gain one evaluation per resume).

use phasespace::run::{Checkpoint, Exact};
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{bin, scene};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phasespace-ckpt-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run_ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The `force evaluations` row of a summary.
fn evaluations(dir: &Path) -> u64 {
    let s = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    let row = s
        .lines()
        .find(|l| l.starts_with("| force evaluations |"))
        .unwrap();
    row.trim_end_matches(" |")
        .rsplit(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// Run `scene` with `integrator` for 0.3 s writing checkpoints every 100
/// steps; return the output folder.
fn full_run(scene_file: &str, integrator: &str, name: &str) -> PathBuf {
    let out = tmp(name);
    run_ok(
        bin()
            .arg("run")
            .arg(scene(scene_file))
            .args([
                "--integrator",
                integrator,
                "--duration",
                "0.3",
                "--checkpoint-every",
                "100",
                "--no-pictures",
                "--out",
            ])
            .arg(&out),
    );
    out
}

#[test]
fn resuming_changes_no_counter() {
    for integrator in ["dopri5", "dop853", "rk4"] {
        let full = full_run("rope_motor.ron", integrator, &format!("full-{integrator}"));
        // Resume from 100, and from the 200 that resumed run writes again.
        let once = tmp(&format!("once-{integrator}"));
        run_ok(
            bin()
                .args(["run", "--resume"])
                .arg(full.join("checkpoint-00000100.ron"))
                .args(["--checkpoint-every", "100", "--no-pictures", "--out"])
                .arg(&once),
        );
        let twice = tmp(&format!("twice-{integrator}"));
        run_ok(
            bin()
                .args(["run", "--resume"])
                .arg(once.join("checkpoint-00000200.ron"))
                .args(["--no-pictures", "--out"])
                .arg(&twice),
        );
        let n = evaluations(&full);
        assert_eq!(evaluations(&once), n, "{integrator}: resumed once");
        assert_eq!(evaluations(&twice), n, "{integrator}: resumed twice");
        let last = |d: &Path| {
            let csv = std::fs::read_to_string(d.join("trajectory.csv")).unwrap();
            csv.lines().last().unwrap().to_string()
        };
        assert_eq!(last(&full), last(&twice), "{integrator}: final state");
    }
}

/// A checkpoint at step 100 of a run of its own (`test` names its folder).
fn a_checkpoint(integrator: &str, test: &str) -> (PathBuf, String) {
    let out = full_run("rope_motor.ron", integrator, &format!("src-{test}"));
    let p = out.join("checkpoint-00000100.ron");
    let text = std::fs::read_to_string(&p).unwrap();
    (p, text)
}

#[test]
fn a_changed_byte_fails_the_checksum() {
    let (p, text) = a_checkpoint("dopri5", "flip");
    assert!(Checkpoint::from_text(&text, &p).is_ok());
    // Flip one hex digit of the state.
    let at = text.find("state: [\"").unwrap() + 12;
    let mut bytes = text.into_bytes();
    bytes[at] = if bytes[at] == b'0' { b'1' } else { b'0' };
    let bad = String::from_utf8(bytes).unwrap();
    let e = Checkpoint::from_text(&bad, &p).unwrap_err();
    assert!(e.contains("checksum"), "{e}");
    // Through the command: refused, naming the file.
    let f = p.with_file_name("flipped.ron");
    std::fs::write(&f, &bad).unwrap();
    let o = bin()
        .args(["run", "--resume"])
        .arg(&f)
        .arg("--out")
        .arg(tmp("flipped-out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("flipped.ron") && err.contains("checksum"),
        "{err}"
    );
}

#[test]
fn a_short_hex_number_is_refused_for_its_digit_count() {
    let (p, text) = a_checkpoint("rk4", "short");
    let at = text.find("time: \"").unwrap() + 7;
    let bad = format!("{}{}", &text[..at], &text[at + 1..]);
    let e = Checkpoint::from_text(&bad, &p).unwrap_err();
    assert!(e.contains("exactly 16 hex digits, found 15"), "{e}");
}

/// Each value out of range is refused even with a valid checksum.
#[test]
fn values_out_of_range_are_refused() {
    let (p, text) = a_checkpoint("dopri5", "range");
    let good = Checkpoint::from_text(&text, &p).unwrap();
    type Change = Box<dyn Fn(&mut Checkpoint)>;
    let cases: Vec<(&str, Change)> = vec![
        (
            "time = -1",
            Box::new(|c| {
                c.time = Exact(-1.0);
                c.time_s = -1.0;
            }),
        ),
        (
            "memory[0] = NaN",
            Box::new(|c| c.memory[0] = Exact(f64::NAN)),
        ),
        ("memory[0] = -", Box::new(|c| c.memory[0] = Exact(-1e-3))),
        ("exceeds the run's", Box::new(|c| c.step = u64::MAX)),
        ("steps = 0", Box::new(|c| c.steps = 0)),
        ("give 300", Box::new(|c| c.steps = 1000)),
        ("dt = 0", Box::new(|c| c.dt = Exact(0.0))),
        ("state[3] = NaN", Box::new(|c| c.state[3] = Exact(f64::NAN))),
        (
            "scene_identity",
            Box::new(|c| c.scene.elements.pop().map(|_| ()).unwrap()),
        ),
        ("time_s", Box::new(|c| c.time_s += 1.0)),
    ];
    for (words, change) in cases {
        let mut c = good.clone();
        change(&mut c);
        let t = c.to_text().unwrap();
        let e = Checkpoint::from_text(&t, &p).unwrap_err();
        assert!(e.contains(words), "{words}: {e}");
    }
    // The state's length is checked against the built scene.
    let mut c = good.clone();
    c.state.pop();
    let t = c.to_text().unwrap();
    let f = p.with_file_name("short-state.ron");
    std::fs::write(&f, t).unwrap();
    let o = bin()
        .args(["run", "--resume"])
        .arg(&f)
        .arg("--out")
        .arg(tmp("short-out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("the state has 119 numbers"), "{err}");
}

#[test]
fn resume_with_a_scene_requires_the_same_scene() {
    let (p, _) = a_checkpoint("rk4", "foreign");
    let o = bin()
        .arg("run")
        .arg(scene("bridge.ron"))
        .arg("--resume")
        .arg(&p)
        .arg("--out")
        .arg(tmp("foreign-out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("bridge.ron is not the scene of checkpoint"),
        "{err}"
    );
    run_ok(
        bin()
            .arg("run")
            .arg(scene("rope_motor.ron"))
            .arg("--resume")
            .arg(&p)
            .args(["--no-pictures", "--out"])
            .arg(tmp("same-out")),
    );
}
