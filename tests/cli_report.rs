//! The report's numbers are the numbers: the oscillator's error values in
//! the report match the closed form recomputed here from the
//! specification (shared/scenes §2) on an independently stepped solution;
//! the measured orders are the methods' orders; the stiff chain's
//! theoretical limit for symplectic Euler is `2/ω_max` (undamped limit
//! reduced by damping), the extreme-scene table agrees with the stability
//! theory, and a tiny report is written with every file.

use phasespace::prelude::{Integrator, Rk4};
use phasespace::report::{self, extreme, problems, stability, study};
use phasespace::sim::scenes::oscillator::Oscillator;

/// The closed form, written out again from the specification.
fn closed_form(t: f64) -> f64 {
    let (m, k, c, x0, v0) = (1.0f64, 100.0f64, 0.5f64, 1.0f64, 0.0f64);
    let w0 = (k / m).sqrt();
    let zeta = c / (2.0 * (k * m).sqrt());
    let wd = w0 * (1.0 - zeta * zeta).sqrt();
    (-zeta * w0 * t).exp() * (x0 * (wd * t).cos() + (v0 + zeta * w0 * x0) / wd * (wd * t).sin())
}

#[test]
fn oscillator_errors_match_the_closed_form() {
    let problem = problems::oscillator();
    for per_output in [1usize, 3, 8] {
        let setting = study::Setting::Fixed {
            name: "rk4".into(),
            per_output,
        };
        let point = study::measure(&problem, &setting, 1);
        // Independently: step RK4 999·m times and compare at every m-th step.
        let mut sys = Oscillator::damped().system();
        let mut rk4 = Rk4::new();
        let dt = 10.0 / (999 * per_output) as f64;
        let mut err: f64 = (sys.positions()[0].x - closed_form(0.0)).abs();
        for k in 1..=999 {
            for _ in 0..per_output {
                rk4.step(&mut sys, dt).unwrap();
            }
            let t = 10.0 * k as f64 / 999.0;
            err = err.max((sys.positions()[0].x - closed_form(t)).abs());
        }
        assert!(
            (point.error - err).abs() <= 1e-12 * err,
            "m = {per_output}: report {} vs recomputed {err}",
            point.error
        );
        assert_eq!(point.evaluations, 4 * 999 * per_output as u64);
    }
}

#[test]
fn measured_orders_are_the_methods_orders() {
    let problem = problems::oscillator();
    for (name, order) in [
        ("euler", 1.0),
        ("midpoint", 2.0),
        ("rk4", 4.0),
        ("verlet", 2.0),
    ] {
        let pts: Vec<study::Point> = [4usize, 8, 16, 32]
            .iter()
            .map(|&m| {
                study::measure(
                    &problem,
                    &study::Setting::Fixed {
                        name: name.into(),
                        per_output: m,
                    },
                    1,
                )
            })
            .collect();
        let p = study::measured_order(&pts).unwrap();
        assert!(
            (p - order).abs() < 0.15,
            "{name}: measured {p}, expected {order}"
        );
    }
}

/// Symplectic Euler on the damped mode `ẍ = −ω²x − cẋ` has the one-step
/// map `[[1 − h²ω², h(1 − hc)], [−hω², 1 − hc]]`, with determinant
/// `1 − hc` and trace `2 − hc − h²ω²`. The Jury conditions give stability
/// for `h²ω² + 2hc ≤ 4` (and `hc ≤ 2`), so the limit is
/// `h* = (√(c² + 4ω²) − c)/ω²` — `2/ω` without damping.
#[test]
fn symplectic_euler_limit_matches_its_closed_form() {
    for ks in [1e3, 1e5, 1e7] {
        let w = stability::omega_max(20, ks);
        let c = stability::KD / ks * w * w;
        let exact = ((c * c + 4.0 * w * w).sqrt() - c) / (w * w);
        let h = stability::limit("symplectic-euler", 20, ks).unwrap();
        // The scan's resolution is a factor 10^(9/600) ≈ 1.035.
        assert!(h <= exact && h > exact / 1.04, "ks {ks}: h* {h} vs {exact}");
        // The simulated chain agrees on both sides of the line.
        assert_eq!(
            stability::stable("symplectic-euler", 20, ks, 0.8 * exact),
            Some(true)
        );
        assert_eq!(
            stability::stable("symplectic-euler", 20, ks, 1.25 * exact),
            Some(false)
        );
        // The bisected boundary of the simulated chain meets the damped
        // closed form to a few per cent, and lies below the undamped 2/ω
        // where the damping matters.
        let measured = stability::measured_limit("symplectic-euler", 20, ks).unwrap();
        assert!(
            (measured / exact - 1.0).abs() < 0.05,
            "ks {ks}: measured {measured} vs {exact}"
        );
        let undamped = stability::undamped_limit("symplectic-euler", 20, ks).unwrap();
        assert!(
            (undamped * w - 2.0).abs() < 0.03,
            "ks {ks}: h ω = {}",
            undamped * w
        );
        assert!(exact < undamped);
    }
}

#[test]
fn a_tiny_report_writes_every_file() {
    let dir = std::env::temp_dir().join("phasespace-report-tiny");
    let _ = std::fs::remove_dir_all(&dir);
    let scenes = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes");
    let md = report::general(&dir, &report::Config::tiny(), &scenes, false).unwrap();
    let text = std::fs::read_to_string(md).unwrap();
    for part in [
        "Error against run time",
        "Measured order",
        "Stability",
        "Extreme scenes",
        "Survivors per scene",
        "leaves out",
    ] {
        assert!(text.contains(part), "report lacks {part}");
    }
    for f in [
        "work-precision.csv",
        "orders.csv",
        "stability.csv",
        "leaves-out.csv",
        "extreme.csv",
        "work-precision-oscillator-time.svg",
        "work-precision-oscillator-evaluations.svg",
        "stability-rk4.svg",
        "stability-limits.csv",
        "conditioning.csv",
    ] {
        assert!(dir.join(f).exists(), "missing {f}");
    }
    let svg = std::fs::read_to_string(dir.join("stability-rk4.svg")).unwrap();
    roxmltree::Document::parse(&svg).expect("the stability map is XML");
    // The CSV's oscillator row for rk4, m = 1, is the closed-form error.
    let csv = std::fs::read_to_string(dir.join("work-precision.csv")).unwrap();
    let row = csv
        .lines()
        .find(|l| l.starts_with("oscillator,rk4,"))
        .unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let err: f64 = row
        .split(',')
        .nth(col("max_error"))
        .unwrap()
        .parse()
        .unwrap();
    // Every run has one of the four statuses.
    for line in csv.lines().skip(1) {
        let status = line.split(',').nth(col("status")).unwrap();
        assert!(
            ["ok", "diverged", "not-converging", "below-reference"].contains(&status),
            "{line}"
        );
    }
    let direct = study::measure(
        &problems::oscillator(),
        &study::Setting::Fixed {
            name: "rk4".into(),
            per_output: 1,
        },
        1,
    );
    assert_eq!(err, direct.error);
}

/// The survival table against the theory of its scenes: on the undamped
/// stiff chain at `h ω_max = 0.6`, inside every explicit interval on the
/// imaginary axis, symplectic Euler, Verlet and RK4 survive, while explicit
/// Euler (`|1 + iy|² = 1 + y²`) and midpoint (`1 + y⁴/4`) grow without
/// bound; at the large step (`h ω_max ≈ 600`) every explicit fixed-step
/// method blows up and L-stable backward Euler survives, losing energy.
#[test]
fn the_extreme_table_agrees_with_the_stability_theory() {
    let cases = extreme::cases(1.0).unwrap();
    let find = |name: &str| cases.iter().find(|c| c.name == name).unwrap();
    let chain = find("stiff chain");
    assert!((chain.h_omega - 0.6).abs() < 1e-9, "{}", chain.h_omega);
    for name in ["symplectic-euler", "verlet", "rk4"] {
        let cell = extreme::run(chain, name).unwrap();
        assert!(cell.survived(), "{name}: {:?}", cell.outcome);
    }
    for name in ["euler", "midpoint"] {
        let cell = extreme::run(chain, name).unwrap();
        let extreme::Outcome::Failed { what, .. } = &cell.outcome else {
            panic!("{name} survived the undamped chain");
        };
        assert_eq!(what, "energy growth", "{name}");
    }
    let large = find("large dt");
    assert!(large.h_omega > 500.0, "{}", large.h_omega);
    for name in ["euler", "midpoint", "rk4", "symplectic-euler", "verlet"] {
        let cell = extreme::run(large, name).unwrap();
        assert!(!cell.survived(), "{name} survived h ω = {}", large.h_omega);
    }
    let be = extreme::run(large, "backward-euler").unwrap();
    let extreme::Outcome::Survived { energy_change } = be.outcome else {
        panic!("backward Euler: {:?}", be.outcome);
    };
    assert!(energy_change < 0.0, "{energy_change}");
}
