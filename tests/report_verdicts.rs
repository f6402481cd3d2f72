//! The report's verdicts, each on a case where it could be false:
//!
//! * a deliberately broken integrator (explicit Euler with its derivative
//!   scaled by 1.1, so it converges to the wrong solution) is
//!   `not-converging`, while the correct method on the same problem is `ok`;
//! * runs that blew up are `diverged`, listed under the plot and absent
//!   from it: no axis tick reaches their size;
//! * order labels: DOP853 on the cloth is `stability-bound` (evaluations
//!   flat across decades of rtol) while on the oscillator it is not; a
//!   settled fixed-step order is the method's order; no unlabelled order
//!   lies outside [0.5, 12];
//! * an inverted pendulum at its unstable equilibrium is ill-conditioned,
//!   with the finite-time Lyapunov estimate of the closed form `√(g/l)`,
//!   while a hanging chain is well-conditioned;
//! * on that chain the recommendation for `E = 1e-4` and `1e-6` meets `E`
//!   against a reference computed here by a different method.

use phasespace::report::{self, conditioning, problems, study, user};
use phasespace::sim::constraint::Distance;
use phasespace::sim::integrate::Integrator;
use phasespace::sim::{EnergyForce, Gravity, ParticleSystem, SimError, Vec3};

/// Explicit Euler with the wrong coefficient: `y ← y + 1.1 h f(y)`.
struct BrokenEuler;

impl Integrator for BrokenEuler {
    fn name(&self) -> &'static str {
        "broken-euler"
    }
    fn order(&self) -> u32 {
        1
    }
    fn step(&mut self, sys: &mut ParticleSystem, h: f64) -> Result<(), SimError> {
        let mut y = vec![0.0; sys.dims()];
        let mut k = vec![0.0; sys.dims()];
        sys.get_state(&mut y)?;
        let t = sys.time();
        sys.derivative_at(t, &y, &mut k)?;
        for (yi, ki) in y.iter_mut().zip(&k) {
            *yi += 1.1 * h * ki;
        }
        sys.commit_state(&y, t + h, "broken-euler")
    }
}

#[test]
fn a_broken_integrator_is_not_converging_and_a_correct_one_is_ok() {
    let p = problems::projectile();
    let mut pts: Vec<study::Point> = [4usize, 8, 16, 32]
        .iter()
        .map(|&m| study::measure_custom(&p, "broken-euler", m, &|| Box::new(BrokenEuler)))
        .collect();
    for m in [4usize, 8, 16, 32] {
        pts.push(study::measure(
            &p,
            &study::Setting::Fixed {
                name: "euler".into(),
                per_output: m,
            },
            1,
        ));
    }
    study::classify(&mut pts, p.scale, p.reference_accuracy);
    for q in &pts {
        let expected = if q.integrator == "broken-euler" {
            study::Status::NotConverging
        } else {
            study::Status::Ok
        };
        assert_eq!(
            q.status, expected,
            "{} dt {:?}: error {}",
            q.integrator, q.dt, q.error
        );
    }
}

#[test]
fn blown_up_runs_are_diverged_and_not_plotted() {
    let p = problems::pendulum();
    let mut pts: Vec<study::Point> = ["euler", "rk4"]
        .iter()
        .flat_map(|n| {
            [1usize, 2, 4, 8].map(|m| {
                study::measure(
                    &p,
                    &study::Setting::Fixed {
                        name: (*n).into(),
                        per_output: m,
                    },
                    1,
                )
            })
        })
        .collect();
    study::classify(&mut pts, p.scale, p.reference_accuracy);
    let worst = pts
        .iter()
        .filter(|q| q.finished)
        .map(|q| q.error)
        .fold(0.0, f64::max);
    let blown: Vec<&study::Point> = pts
        .iter()
        .filter(|q| q.integrator == "euler" && (q.error > 1e3 || !q.finished))
        .collect();
    assert!(!blown.is_empty(), "euler did not blow up: worst {worst}");
    for q in &blown {
        assert_eq!(q.status, study::Status::Diverged, "{:?}", q.dt);
    }
    let dir = std::env::temp_dir().join("phasespace-report-blown");
    std::fs::create_dir_all(&dir).unwrap();
    let ([time, _], text) =
        report::work_precision_plots(&dir, "pendulum", &pts, p.reference_accuracy).unwrap();
    for q in &blown {
        assert!(
            text.contains(&format!("euler {}: **diverged**", study::setting_label(q))),
            "{text}"
        );
    }
    // The y axis is clipped to the plotted points: no tick label at or
    // above the scale of the blown-up runs (ticks read `1eN`).
    let svg = std::fs::read_to_string(dir.join(time)).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let top = doc
        .descendants()
        .filter_map(|n| n.text())
        .filter_map(|t| {
            t.trim()
                .strip_prefix("1e")
                .and_then(|e| e.parse::<i32>().ok())
        })
        .max()
        .unwrap();
    let plotted_max = pts
        .iter()
        .filter(|q| q.status.plotted())
        .map(|q| q.error)
        .fold(0.0, f64::max);
    assert!(
        10f64.powi(top) <= 10.0 * plotted_max.max(p.reference_accuracy * 10.0),
        "tick 1e{top} above the plotted maximum {plotted_max}"
    );
}

fn adaptive(p: &study::Problem, name: &str, rtols: &[f64]) -> Vec<study::Point> {
    rtols
        .iter()
        .map(|&rtol| {
            study::measure(
                p,
                &study::Setting::Adaptive {
                    name: name.into(),
                    rtol,
                },
                1,
            )
        })
        .collect()
}

fn fixed(p: &study::Problem, name: &str, ms: &[usize]) -> Vec<study::Point> {
    ms.iter()
        .map(|&m| {
            study::measure(
                p,
                &study::Setting::Fixed {
                    name: name.into(),
                    per_output: m,
                },
                1,
            )
        })
        .collect()
}

fn verdict(p: &study::Problem, mut pts: Vec<study::Point>) -> study::OrderVerdict {
    study::classify(&mut pts, p.scale, p.reference_accuracy);
    let v = study::order_verdict(&pts);
    if let Some(o) = v.order {
        assert!(
            (0.5..=12.0).contains(&o) || !v.label.is_empty(),
            "unlabelled order {o}"
        );
    }
    v
}

#[test]
fn order_labels_on_the_listed_cases() {
    let rtols = [1e-3, 1e-5, 1e-7, 1e-9];
    let cloth = problems::cloth(8, 0.2, 2048);
    let v = verdict(&cloth, adaptive(&cloth, "dop853", &rtols));
    println!("dop853 cloth-8: {}", v.cell());
    assert_eq!(v.label, "stability-bound");
    assert_eq!(v.order, None);
    let osc = problems::oscillator();
    let v = verdict(&osc, adaptive(&osc, "dop853", &rtols));
    println!("dop853 oscillator: {}", v.cell());
    assert_ne!(v.label, "stability-bound");
    // Fixed step: a settled order is the method's order; otherwise the
    // label says it has not settled.
    for (p, name, order, ms) in [
        (&osc, "rk4", 4.0, vec![4usize, 8, 16, 32]),
        (&cloth, "backward-euler", 1.0, vec![16, 32, 64, 128, 256]),
    ] {
        let v = verdict(p, fixed(p, name, &ms));
        println!("{name} {}: {}", p.name, v.cell());
        match v.label.as_str() {
            "settled" => {
                let o = v.order.unwrap();
                assert!((o - order).abs() <= 0.3, "{name}: settled at {o}");
            }
            "not settled" | "too few ok points" => assert_eq!(v.order, None),
            other => panic!("{name}: label {other}"),
        }
    }
    let pend = problems::pendulum();
    let v = verdict(
        &pend,
        fixed(&pend, "implicit-midpoint", &[1, 2, 4, 8, 16, 32]),
    );
    println!("implicit-midpoint pendulum: {}", v.cell());
    if v.label == "settled" {
        assert!((v.order.unwrap() - 2.0).abs() <= 0.3, "{}", v.cell());
    }
    let proj = problems::projectile();
    let v = verdict(&proj, fixed(&proj, "rk4", &[1, 2, 4, 8, 16, 32]));
    println!("rk4 projectile-drag: {}", v.cell());
    if v.order.is_none() {
        assert!(!v.label.is_empty(), "no order and no reason");
    }
}

/// An inverted pendulum (a stiff rod of length `l` above a fixed anchor,
/// at rest at its unstable equilibrium): a horizontal perturbation grows
/// as `e^{√(g/l) t}`.
fn inverted(l: f64, t_end: f64) -> study::Problem {
    let build = move || {
        let mut s = ParticleSystem::new();
        s.add_particle(1.0, Vec3::zeros(), Vec3::zeros()).unwrap();
        s.add_particle(0.1, Vec3::new(0.0, l, 0.0), Vec3::zeros())
            .unwrap();
        s.fix(0).unwrap();
        s.add_force(EnergyForce::new(
            Distance {
                particles: [0, 1],
                r: l,
            },
            1e5,
            0.0,
        ))
        .unwrap();
        s.add_force(Gravity::earth()).unwrap();
        s
    };
    let mut p = study::Problem {
        name: "inverted-pendulum".into(),
        reference_kind: "DOP853, rtol 1e-12".into(),
        reference_check: String::new(),
        reference_accuracy: 0.0,
        scale: l,
        build: Box::new(build),
        t_end,
        intervals: (t_end / 0.01).round() as usize,
        reference: Vec::new(),
        collisions: None,
    };
    p.reference = study::trajectory(&p, &tight()).0.unwrap();
    p.scale = study::extent(&p.reference);
    p
}

fn tight() -> study::Setting {
    study::Setting::Adaptive {
        name: "dop853".into(),
        rtol: 1e-12,
    }
}

const CHAIN: &str = r#"Scene(
    name: "hanging-chain",
    description: "six beads on stiff distance links below a fixed anchor, released from a small tilt",
    duration: 1.0,
    integrator: (name: "rk4", dt: 0.001),
    elements: [
        Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),
        Particle(mass: 0.05, x: (0.01, -0.1, 0.005)),
        Particle(mass: 0.05, x: (0.02, -0.2, 0.01)),
        Particle(mass: 0.05, x: (0.03, -0.3, 0.015)),
        Particle(mass: 0.05, x: (0.04, -0.4, 0.02)),
        Particle(mass: 0.05, x: (0.05, -0.5, 0.025)),
        Particle(mass: 0.05, x: (0.06, -0.6, 0.03)),
        Fixed(particle: 0),
        Constraint(name: "distance", particles: [0, 1], ks: 2000.0, kd: 1.0),
        Constraint(name: "distance", particles: [1, 2], ks: 2000.0, kd: 1.0),
        Constraint(name: "distance", particles: [2, 3], ks: 2000.0, kd: 1.0),
        Constraint(name: "distance", particles: [3, 4], ks: 2000.0, kd: 1.0),
        Constraint(name: "distance", particles: [4, 5], ks: 2000.0, kd: 1.0),
        Constraint(name: "distance", particles: [5, 6], ks: 2000.0, kd: 1.0),
        Gravity(g: (0.0, -9.81, 0.0)),
        Drag(k: 0.02),
    ],
)
"#;

fn chain() -> phasespace::scene::LoadedScene {
    let dir = std::env::temp_dir().join("phasespace-report-chain");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("hanging-chain.ron");
    std::fs::write(&f, CHAIN).unwrap();
    phasespace::scene::load(&f).unwrap()
}

#[test]
fn an_inverted_pendulum_is_ill_conditioned_and_a_hanging_chain_is_not() {
    let (l, g) = (0.1, 9.81);
    let p = inverted(l, 3.0);
    let c = conditioning::measure(&p, &tight(), 1e-10, 3);
    let lambda = (g / l).sqrt();
    println!(
        "inverted: growth {:e}, λ {} (closed form {lambda}), horizon {:?}",
        c.growth,
        c.lyapunov,
        c.horizon(1e-6)
    );
    assert!(
        (c.lyapunov - lambda).abs() < 0.2 * lambda,
        "λ {} vs √(g/l) {lambda}",
        c.lyapunov
    );
    assert!(c.ill_conditioned(1e-6));
    let h = c.horizon(1e-6).unwrap();
    assert!(h < 3.0);
    assert!(c.describe(1e-6).contains("ill-conditioned"));

    let loaded = chain();
    let sys = loaded.system.clone();
    let mut q = study::Problem {
        name: "hanging-chain".into(),
        reference_kind: String::new(),
        reference_check: String::new(),
        reference_accuracy: 0.0,
        scale: 1.0,
        build: Box::new(move || sys.clone()),
        t_end: 1.0,
        intervals: 100,
        reference: Vec::new(),
        collisions: None,
    };
    q.reference = study::trajectory(&q, &tight()).0.unwrap();
    q.scale = study::extent(&q.reference);
    let c = conditioning::measure(&q, &tight(), 1e-10, 3);
    println!("chain: growth {:e}, λ {}", c.growth, c.lyapunov);
    assert!(!c.ill_conditioned(1e-6), "{}", c.describe(1e-6));
}

fn json_field(json: &str, name: &str) -> Option<f64> {
    let at = json.find(&format!("\"{name}\": "))?;
    let rest = &json[at + name.len() + 4..];
    let end = rest.find([',', '}', '\n'])?;
    rest[..end].trim().parse().ok()
}

fn json_text(json: &str, name: &str) -> Option<String> {
    let at = json.find(&format!("\"{name}\": \""))?;
    let rest = &json[at + name.len() + 5..];
    Some(rest[..rest.find('"')?].to_string())
}

#[test]
fn the_chain_recommendation_meets_its_tolerance_against_an_independent_reference() {
    let loaded = chain();
    // Independent reference: RK4 at 0.625 ms and 0.3125 ms,
    // Richardson-extrapolated, at the report's output times (16 dt).
    let sys = loaded.system.clone();
    let interval = 16.0 * loaded.scene.integrator.dt;
    let intervals = (loaded.scene.duration / interval).round() as usize;
    let mut p = study::Problem {
        name: "hanging-chain".into(),
        reference_kind: String::new(),
        reference_check: String::new(),
        reference_accuracy: 0.0,
        scale: 1.0,
        build: Box::new(move || sys.clone()),
        t_end: interval * intervals as f64,
        intervals,
        reference: Vec::new(),
        collisions: None,
    };
    let rk = |m: usize| {
        study::trajectory(
            &p,
            &study::Setting::Fixed {
                name: "rk4".into(),
                per_output: m,
            },
        )
        .0
        .unwrap()
    };
    let (a, b) = (rk(256), rk(512));
    let reference: study::Trajectory = a
        .iter()
        .zip(&b)
        .map(|(xa, xb)| {
            xa.iter()
                .zip(xb)
                .map(|(u, w)| (w * 16.0 - u) / 15.0)
                .collect()
        })
        .collect();
    p.reference = reference;
    for tol in [1e-4, 1e-6] {
        let dir = std::env::temp_dir().join(format!("phasespace-report-chain-{tol:e}"));
        let _ = std::fs::remove_dir_all(&dir);
        user::report(&loaded, tol, &dir, true, false).unwrap();
        let json = std::fs::read_to_string(dir.join("recommendation.json")).unwrap();
        println!("{json}");
        let confirmed = json_field(&json, "confirmed_error").expect("a recommendation");
        assert!(confirmed <= tol, "{json}");
        assert!(json_field(&json, "growth").unwrap() < 1e6, "{json}");
        // Run the recommendation as written, against the independent
        // reference.
        let name = json_text(&json, "integrator").unwrap();
        let setting = match json_field(&json, "dt") {
            Some(dt) => study::Setting::FixedDt { name, dt },
            None => study::Setting::Adaptive {
                name,
                rtol: json_field(&json, "rtol").unwrap(),
            },
        };
        let run = study::measure(&p, &setting, 1);
        println!("{setting:?}: independent error {:e}", run.error);
        assert!(run.error <= tol, "{setting:?}: {} > {tol}", run.error);
    }
}
