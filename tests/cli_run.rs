//! The `phasespace` command end to end: `run` writes well-formed outputs
//! (the SVG parses as XML, the CSV files have their columns and one row
//! per sample and particle, the GIF decodes into frames of the stated
//! size), `--resume` reproduces the uninterrupted run's final state
//! exactly, `scenes` checks every example, and bad input is an error
//! naming the file and line, with a failing exit status.

use std::path::PathBuf;

mod common;
use common::{bin, scene};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phasespace-cli-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn last_rows(csv: &str) -> Vec<String> {
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    let t = rows.last().unwrap().split(',').next().unwrap();
    rows.iter()
        .filter(|r| r.split(',').next() == Some(t))
        .map(|r| r.to_string())
        .collect()
}

#[test]
fn run_writes_well_formed_outputs() {
    let out = tmp("run");
    let o = bin()
        .args(["run"])
        .arg(scene("mechanism.ron"))
        .args(["--duration", "0.5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("1000 steps"), "{stdout}");

    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for field in [
        "final time",
        "steps",
        "force evaluations",
        "wall time",
        "energy drift",
    ] {
        assert!(summary.contains(field), "summary lacks {field}");
    }

    let svg = std::fs::read_to_string(out.join("energy.svg")).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("energy.svg is XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    assert!(doc.descendants().any(|n| n.has_tag_name("polyline")));

    let traj = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = traj.lines();
    assert_eq!(lines.next().unwrap(), "t,particle,x,y,z,vx,vy,vz");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert!(rows.iter().all(|r| r.len() == 8));
    assert_eq!(rows.len() % 5, 0, "5 particles per sample");
    assert!((rows.last().unwrap()[0] - 0.5).abs() < 1e-9);

    let energy = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    assert_eq!(
        energy.lines().next().unwrap(),
        "t,kinetic,gravitational,elastic,total"
    );
    assert_eq!(energy.lines().count() - 1, rows.len() / 5);

    let file = std::fs::File::open(out.join("animation.gif")).unwrap();
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::Indexed);
    let mut dec = opts.read_info(file).expect("a GIF");
    let (w, h) = (dec.width(), dec.height());
    let mut frames = 0;
    while let Some(f) = dec.read_next_frame().unwrap() {
        assert_eq!((f.width, f.height), (w, h));
        frames += 1;
    }
    assert!(frames > 10, "{frames} frames");
}

#[test]
fn resume_reproduces_the_uninterrupted_run() {
    let out = tmp("resume");
    let o = bin()
        .arg("run")
        .arg(scene("rope_motor.ron"))
        .args([
            "--duration",
            "0.3",
            "--checkpoint-every",
            "100",
            "--no-pictures",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ck = out.join("checkpoint-00000100.ron");
    assert!(ck.exists());
    let out2 = tmp("resume-2");
    let o = bin()
        .args(["run", "--resume"])
        .arg(&ck)
        .arg("--out")
        .arg(&out2)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Compare the trajectories of a full run and of its resumption.
    let full = tmp("resume-full");
    let resumed = tmp("resume-resumed");
    let o = bin()
        .arg("run")
        .arg(scene("rope_motor.ron"))
        .args(["--duration", "0.3", "--checkpoint-every", "100", "--out"])
        .arg(&full)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin()
        .args(["run", "--resume"])
        .arg(full.join("checkpoint-00000100.ron"))
        .arg("--out")
        .arg(&resumed)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a = std::fs::read_to_string(full.join("trajectory.csv")).unwrap();
    let b = std::fs::read_to_string(resumed.join("trajectory.csv")).unwrap();
    // Shortest round-trip formatting: equal text is equal bits.
    assert_eq!(last_rows(&a), last_rows(&b));
}

#[test]
fn scenes_lists_and_checks_every_example() {
    let o = bin().arg("scenes").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    for n in [
        "cloth",
        "rope_motor",
        "bridge",
        "mechanism",
        "bouncing_box",
        "blob",
    ] {
        assert!(s.contains(&format!("{n}.ron")), "{s}");
    }
}

#[test]
fn a_bad_scene_fails_with_file_and_line() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.ron");
    std::fs::write(
        &f,
        "Scene(\n  duration: 1.0,\n  integrator: (name: \"rk4\", dt: 0.01),\n  elements: [\n    Particle(mass: 0.0, x: (0.0, 0.0, 0.0)),\n  ],\n)\n",
    )
    .unwrap();
    let o = bin()
        .arg("run")
        .arg(&f)
        .arg("--out")
        .arg(dir.join("o"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("bad.ron:5:20: invalid mass 0"), "{e}");
    let o = bin()
        .args([
            "run",
            "examples/scenes/bridge.ron",
            "--integrator",
            "rk5",
            "--out",
        ])
        .arg(dir.join("o"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown integrator"));
}
