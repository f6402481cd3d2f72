//! The command never panics, hangs or loses a run on hostile but fair
//! input: a closed or full stdout, absurd steps, a step longer than the
//! duration, `--checkpoint-every 0`, a blow-up (outputs up to the last
//! finite state, a checkpoint of it, a summary saying where and why, a
//! failing status), a non-finite energy (said in the summary, never
//! folded into the drift), `--no-pictures` (summary and CSV), a write that
//! fails (the file named, nothing truncated left behind), streamed
//! outputs whose kept pictures are bounded, and `--rtol`/`--atol`.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{bin, scene};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phasespace-robust-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run with a limit: a hang is a failure, not a stuck test.
fn output_within(mut c: Command, limit: Duration) -> Output {
    let mut child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("the command did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn write_scene(dir: &Path, name: &str, src: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, src).unwrap();
    p
}

/// Explicit Euler on an undamped stiff spring: ω·dt ≈ 14, the amplitude
/// grows ~14× per step until the spring force overflows.
const BLOW_UP: &str = r#"Scene(
    name: "blow",
    duration: 100.0,
    integrator: (name: "euler", dt: 0.1),
    elements: [
        Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),
        Particle(mass: 1.0, x: (1.0, 0.0, 0.0), v: (1.0, 0.0, 0.0)),
        Spring(a: 0, b: 1, ks: 10000.0, kd: 0.0),
    ],
)"#;

#[test]
fn a_closed_stdout_ends_quietly() {
    let mut child = bin()
        .arg("scenes")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the reading end before the command writes anything.
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(status.code(), Some(0), "{err}");
}

#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    let out = tmp("full");
    let o = bin()
        .arg("run")
        .arg(scene("mechanism.ron"))
        .args(["--duration", "0.05", "--no-pictures", "--out"])
        .arg(&out)
        .stdout(std::fs::File::create("/dev/full").unwrap())
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("stdout") && err.contains("No space left"),
        "{err}"
    );
}

#[test]
fn absurd_steps_are_refused_up_front_with_the_count() {
    for integrator in ["dopri5", "dop853"] {
        let mut c = bin();
        c.arg("run")
            .arg(scene("rope_motor.ron"))
            .args(["--integrator", integrator, "--dt", "1e300", "--out"])
            .arg(tmp("dt-huge"));
        let o = output_within(c, Duration::from_secs(60));
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("exceeds the duration 4 s"), "{err}");
    }
    let mut c = bin();
    c.arg("run")
        .arg(scene("rope_motor.ron"))
        .args(["--dt", "1e-300", "--out"])
        .arg(tmp("dt-tiny"));
    let o = output_within(c, Duration::from_secs(60));
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    // 4 s / 1e-300 s = 4e300 steps, given in the message.
    assert!(err.contains("4.0000e300 steps"), "{err}");
    assert!(err.contains("1000000000"), "{err}");
    // Just above the limit: 4 s / 3.9e-9 s ≈ 1.03e9 steps.
    let mut c = bin();
    c.arg("run")
        .arg(scene("rope_motor.ron"))
        .args(["--dt", "3.9e-9", "--out"])
        .arg(tmp("dt-limit"));
    let o = output_within(c, Duration::from_secs(60));
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("1.0256e9 steps"), "{err}");
}

#[test]
fn the_duration_is_never_overrun() {
    // A step longer than the duration would end the run at t = dt.
    let o = bin()
        .arg("run")
        .arg(scene("mechanism.ron"))
        .args(["--dt", "10", "--duration", "2", "--out"])
        .arg(tmp("dt-long"))
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("step 10 s exceeds the duration 2 s"), "{err}");
    // A step equal to the duration is one step, ending at the duration.
    let out = tmp("dt-equal");
    let o = bin()
        .arg("run")
        .arg(scene("mechanism.ron"))
        .args([
            "--dt",
            "0.002",
            "--duration",
            "0.002",
            "--no-pictures",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        stdout.contains("1 steps of 0.002 s") && stdout.contains("t = 0.002000 s"),
        "{stdout}"
    );
}

#[test]
fn zero_intervals_are_refused() {
    for flag in ["--checkpoint-every", "--sample-every"] {
        let o = bin()
            .arg("run")
            .arg(scene("mechanism.ron"))
            .args([flag, "0", "--out"])
            .arg(tmp("zero"))
            .output()
            .unwrap();
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(&format!("{flag} 0")), "{err}");
    }
}

#[test]
fn a_blow_up_writes_its_outputs_up_to_the_last_finite_state() {
    let dir = tmp("blow");
    let f = write_scene(&dir, "blow.ron", BLOW_UP);
    let out = dir.join("out");
    let o = bin()
        .arg("run")
        .arg(&f)
        .args(["--sample-every", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("the run stopped at step"), "{err}");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("**Stopped at step"), "{summary}");
    assert!(summary.contains("spring"), "{summary}");
    // The trajectory holds every step taken, all finite, up to the state
    // the checkpoint holds.
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 100, "{} rows", rows.len());
    assert!(rows.iter().flatten().all(|v| v.is_finite()));
    let ck = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().contains("checkpoint-stopped-"))
        .expect("a checkpoint of the last finite state");
    let c = phasespace::run::Checkpoint::load(&ck).unwrap();
    let steps_taken = (rows.len() / 2 - 1) as u64;
    assert_eq!(c.step, steps_taken);
    let last = &rows[rows.len() - 1];
    assert_eq!(
        c.state()[6..9],
        last[2..5],
        "the checkpoint is the last row's state"
    );
    assert!(
        summary.contains(&format!("| steps | {steps_taken} of 1000 |")),
        "{summary}"
    );
    assert!(
        std::fs::read_to_string(out.join("energy.csv"))
            .unwrap()
            .lines()
            .count()
            > 100
    );
    assert!(out.join("energy.svg").exists() && out.join("animation.gif").exists());
}

#[test]
fn a_non_finite_energy_is_said_not_folded_into_the_drift() {
    let dir = tmp("fast");
    let f = write_scene(
        &dir,
        "fast.ron",
        r#"Scene(duration: 1.0, integrator: (name: "rk4", dt: 0.01), elements: [
            Particle(mass: 1.0, x: (0.0, 0.0, 0.0), v: (1e160, 0.0, 0.0)),
            Particle(mass: 1.0, x: (0.0, 1.0, 0.0)),
        ])"#,
    );
    let o = bin()
        .arg("run")
        .arg(&f)
        .args(["--no-pictures", "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(stdout.contains("energy not finite"), "{stdout}");
    let summary = std::fs::read_to_string(dir.join("out/summary.md")).unwrap();
    // ½·1·(1e160)² overflows: said, and no drift pretends to be a number.
    assert!(
        summary.contains("| energy not finite | at t = 0 s first"),
        "{summary}"
    );
    assert!(
        summary.contains("| max |E(t) − E(0)| (J) | not finite"),
        "{summary}"
    );
    assert!(!summary.contains("| 0.000e0 |"), "{summary}");
}

#[test]
fn no_pictures_writes_the_summary_and_the_csv() {
    let out = tmp("nopics");
    let o = bin()
        .arg("run")
        .arg(scene("mechanism.ron"))
        .args(["--duration", "0.05", "--no-pictures", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o).1);
    for f in ["summary.md", "energy.csv", "trajectory.csv"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    for f in ["energy.svg", "animation.gif"] {
        assert!(!out.join(f).exists(), "{f} written");
    }
}

#[test]
fn a_failed_write_names_the_file_and_leaves_nothing_truncated() {
    // A file-size limit makes writes fail with EFBIG (SIGXFSZ ignored),
    // like a disk that fills up in the middle of trajectory.csv.
    let out = tmp("efbig");
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f 64; exec '{}' run '{}' --duration 1 --no-pictures --out '{}'",
            env!("CARGO_BIN_EXE_phasespace"),
            scene("cloth.ron").display(),
            out.display()
        ))
        .env("CI", "true")
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("trajectory.csv") && err.contains("too large"),
        "{err}"
    );
    let left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        !left
            .iter()
            .any(|f| f.contains("trajectory") || f.ends_with(".tmp")),
        "{left:?}"
    );
}

#[test]
fn outputs_stream_and_keep_only_what_the_pictures_need() {
    use phasespace::run::{self, RunOptions, FRAME_POSITIONS, PLOT_POINTS};
    let out = tmp("stream");
    let opts = RunOptions {
        duration: Some(6.0),
        sample_every: Some(1),
        write_csv: true,
        out: out.clone(),
        ..RunOptions::default()
    };
    let r = run::run_file(&scene("mechanism.ron"), &opts).unwrap();
    let n = r.controlled.len();
    assert_eq!(r.samples, r.steps + 1);
    assert!(r.samples > PLOT_POINTS, "{} samples", r.samples);
    // Every sample is in the files, only a bounded subset in memory.
    let rows = std::fs::read_to_string(out.join("trajectory.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(rows as u64, r.samples * n as u64);
    assert!(
        r.energy.len() as u64 <= PLOT_POINTS + 1,
        "{}",
        r.energy.len()
    );
    assert!(r.frames.len() <= 121, "{}", r.frames.len());
    assert!((r.frames.len() * n) as u64 <= FRAME_POSITIONS + n as u64);
    assert_eq!(
        r.frames.last().unwrap().t,
        r.time,
        "the last frame is the end"
    );
    let help = bin().args(["run", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(
        help.contains("Outputs stream") && help.contains("--sample-every"),
        "{help}"
    );
}

#[test]
fn tolerances_on_the_command_line_reach_the_adaptive_methods() {
    let evaluations = |rtol: &str| {
        let o = bin()
            .arg("run")
            .arg(scene("mechanism.ron"))
            .args([
                "--integrator",
                "dopri5",
                "--duration",
                "0.5",
                "--rtol",
                rtol,
                "--atol",
                "1e-12",
                "--no-pictures",
                "--out",
            ])
            .arg(tmp(&format!("rtol{rtol}")))
            .output()
            .unwrap();
        let (stdout, err) = text(&o);
        assert!(o.status.success(), "{err}");
        let s = stdout.split(" force evaluations").next().unwrap();
        s.rsplit(' ').next().unwrap().parse::<u64>().unwrap()
    };
    let (loose, tight) = (evaluations("1e-3"), evaluations("1e-10"));
    assert!(
        tight > loose,
        "rtol 1e-10: {tight} evaluations, 1e-3: {loose}"
    );
    let o = bin()
        .arg("run")
        .arg(scene("mechanism.ron"))
        .args(["--integrator", "rk4", "--rtol", "1e-6", "--out"])
        .arg(tmp("rtol-rk4"))
        .output()
        .unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("rk4 takes fixed steps"), "{err}");
}
