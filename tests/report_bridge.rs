//! Why the implicit methods do not converge on `examples/scenes/bridge.ron`:
//! a defect of the implicit path, or round-off amplified by a real
//! instability of the scene?
//!
//! The bridge is a pin-jointed planar truss in the plane `z = 0`. Its
//! members give no out-of-plane stiffness beyond `T/l` per member (tension
//! `T`), negative for the compressed ones: under its own weight the truss
//! has out-of-plane modes that grow (buckling). The explicit methods keep
//! `z ≡ 0` exactly, so they never see them. The tests tell the two
//! explanations apart:
//!
//! 1. one implicit step from the exactly planar state moves no particle
//!    out of the plane by more than round-off (a defect in the solve, the
//!    Jacobians or the controlled particles would give `O(h²)`, like the
//!    in-plane motion). With the default definite stiffness the
//!    eigen-projection `K̃ = Q min(Λ, 0) Qᵀ` of each member's 6 × 6 block
//!    leaves out-of-plane entries of relative size ~1e-16 where `K` has
//!    exact zeros: that is the seed. With the exact Jacobians the plane is
//!    kept exactly;
//! 2. the same implicit methods with the out-of-plane components of the
//!    state projected out after every step converge to the reference at
//!    their order in their settings, while unprojected they do not
//!    converge at all;
//! 3. the scene itself amplifies a tiny perturbation of its initial state
//!    by more than 10³ (measured with DOP853 at rtol 1e-12, no implicit
//!    method involved), so a round-off seed grows to the errors observed;
//! 4. the report says so: `recommendation.json` carries
//!    `conditioning.growth ≥ 1e3` and a horizon, `report.md` calls the
//!    scene ill-conditioned, and over `[0, horizon]` the backward Euler
//!    runs are `ok`.

use phasespace::report::{conditioning, study, user};
use phasespace::sim::integrate::{BackwardEuler, ImplicitMidpoint, ImplicitSettings, Integrator};
use phasespace::sim::{ParticleSystem, SimError};
use std::path::Path;

fn bridge() -> phasespace::scene::LoadedScene {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/bridge.ron");
    phasespace::scene::load(f).expect("the bridge loads")
}

/// The bridge as a problem over `t_end` with outputs every 8 ms and the
/// DOP853 (rtol 1e-12) reference.
fn problem(t_end: f64) -> study::Problem {
    let sys = bridge().system;
    let intervals = (t_end / 0.008).round() as usize;
    let mut p = study::Problem {
        name: "bridge".into(),
        reference_kind: "DOP853, rtol 1e-12".into(),
        reference_check: String::new(),
        reference_accuracy: 1e-12,
        scale: 4.0,
        build: Box::new(move || sys.clone()),
        t_end,
        intervals,
        reference: Vec::new(),
        collisions: None,
    };
    p.reference = study::trajectory(
        &p,
        &study::Setting::Adaptive {
            name: "dop853".into(),
            rtol: 1e-12,
        },
    )
    .0
    .expect("the reference runs");
    p
}

fn max_abs_z(sys: &ParticleSystem) -> f64 {
    sys.positions()
        .iter()
        .map(|p| p.z.abs())
        .fold(0.0, f64::max)
}

/// An integrator followed by the projection onto the plane `z = 0`
/// (positions and velocities): the planar-constrained bridge.
struct Planar<I>(I);

impl<I: Integrator> Integrator for Planar<I> {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn order(&self) -> u32 {
        self.0.order()
    }
    fn step(&mut self, sys: &mut ParticleSystem, dt: f64) -> Result<(), SimError> {
        self.0.step(sys, dt)?;
        let mut y = vec![0.0; sys.dims()];
        sys.get_state(&mut y)?;
        for c in y.chunks_exact_mut(6) {
            c[2] = 0.0;
            c[5] = 0.0;
        }
        sys.set_state(&y)
    }
}

#[test]
fn one_implicit_step_leaves_the_plane_only_by_round_off() {
    for h in [8e-3, 2e-3, 5e-4] {
        for (name, mut integ) in [
            (
                "backward-euler",
                Box::new(BackwardEuler::new()) as Box<dyn Integrator>,
            ),
            ("implicit-midpoint", Box::new(ImplicitMidpoint::new())),
            (
                "implicit-midpoint exact",
                Box::new(ImplicitMidpoint::with_settings(ImplicitSettings::exact())),
            ),
        ] {
            let mut sys = bridge().system;
            let x0 = sys.positions().to_vec();
            assert_eq!(max_abs_z(&sys), 0.0);
            integ.step(&mut sys, h).unwrap();
            let moved = sys
                .positions()
                .iter()
                .zip(&x0)
                .map(|(a, b)| (a - b).norm())
                .fold(0.0, f64::max);
            let z = max_abs_z(&sys);
            println!("{name} h = {h:e}: in-plane motion {moved:.3e} m, |z| {z:.3e} m");
            // The in-plane motion is O(g h²) ≥ 1e-7 m; out of the plane only
            // round-off of the solve (relative 1e-12 of the motion, at most;
            // the definite stiffness's eigen-projection leaves ~1e-16).
            assert!(moved > 1e-7, "{name}: moved {moved}");
            assert!(
                z <= 1e-12 * moved.max(1e-3),
                "{name} h = {h}: |z| = {z:e} after one step (motion {moved:e})"
            );
            if name.ends_with("exact") {
                // No eigen-projection: the plane is kept exactly.
                assert_eq!(z, 0.0, "{name}");
            }
        }
    }
}

/// Which implicit method: backward Euler, implicit midpoint (default: one
/// linearised step with the definite stiffness), implicit midpoint with the
/// exact Jacobians.
#[derive(Clone, Copy, Debug)]
enum Which {
    Backward,
    Midpoint,
    MidpointExact,
}

fn implicit(which: Which) -> Box<dyn Integrator> {
    match which {
        Which::Backward => Box::new(BackwardEuler::new()),
        Which::Midpoint => Box::new(ImplicitMidpoint::new()),
        Which::MidpointExact => {
            Box::new(ImplicitMidpoint::with_settings(ImplicitSettings::exact()))
        }
    }
}

fn planar(which: Which) -> Box<dyn Integrator> {
    match which {
        Which::Backward => Box::new(Planar(BackwardEuler::new())),
        Which::Midpoint => Box::new(Planar(ImplicitMidpoint::new())),
        Which::MidpointExact => Box::new(Planar(ImplicitMidpoint::with_settings(
            ImplicitSettings::exact(),
        ))),
    }
}

/// Projected onto the plane, every implicit method converges at its order
/// in these settings: backward Euler 1; implicit midpoint 2 with the exact
/// Jacobians, and 1 with the default definite stiffness in one linearised
/// step (its local error keeps `h²/2 (K − K̃) v`, and the bridge's
/// compressed members make `K̃ ≠ K`). Unprojected, a run that does not
/// converge is one that left the plane; with the exact Jacobians the run
/// keeps `z ≡ 0` and converges unprojected.
#[test]
fn projected_onto_the_plane_the_implicit_methods_converge() {
    let p = problem(1.0);
    for (which, order) in [
        (Which::Backward, 1.0),
        (Which::Midpoint, 1.0),
        (Which::MidpointExact, 2.0),
    ] {
        let ms = [4usize, 8, 16];
        let proj: Vec<f64> = ms
            .iter()
            .map(|&m| study::measure_custom(&p, "planar", m, &move || planar(which)).error)
            .collect();
        let free: Vec<f64> = ms
            .iter()
            .map(|&m| study::measure_custom(&p, "free", m, &move || implicit(which)).error)
            .collect();
        println!("{which:?}: planar {proj:?}, free {free:?}");
        let local: Vec<f64> = proj.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        for l in &local {
            assert!(
                (l - order).abs() < 0.3,
                "{which:?}: planar local orders {local:?}, expected {order}"
            );
        }
        // Unprojected, a run either agrees with the projected one (it kept
        // the plane) or it left the plane: the non-convergence comes with
        // the out-of-plane motion and only with it.
        let z = out_of_plane(&p, which, 16);
        println!("{which:?}: free run's largest |z| {z:e} m");
        let agrees = free
            .iter()
            .zip(&proj)
            .all(|(f, q)| (f - q).abs() <= 1e-3 * q);
        assert!(
            agrees || (z > 1e-2 && free[2] > 1e-2),
            "{which:?}: free {free:?} vs planar {proj:?}, |z| {z}"
        );
        if let Which::MidpointExact = which {
            // The exact Jacobians keep the plane exactly.
            assert_eq!(z, 0.0);
        }
    }
}

/// The largest `|z|` over a free run of `which` with `m` steps per output
/// interval.
fn out_of_plane(p: &study::Problem, which: Which, m: usize) -> f64 {
    let mut sys = (p.build)();
    let mut integ = implicit(which);
    let h = p.t_end / (p.intervals * m) as f64;
    let mut z: f64 = 0.0;
    for _ in 0..p.intervals * m {
        integ.step(&mut sys, h).unwrap();
        z = z.max(max_abs_z(&sys));
    }
    z
}

#[test]
fn the_bridge_amplifies_a_tiny_perturbation_of_its_initial_state() {
    let mut p = problem(2.0);
    p.scale = study::extent(&p.reference);
    let c = conditioning::measure(
        &p,
        &study::Setting::Adaptive {
            name: "dop853".into(),
            rtol: 1e-12,
        },
        1e-10,
        2,
    );
    println!(
        "growth {:e}, lambda {}, linear until {}, horizon(1e-4) {:?}",
        c.growth,
        c.lyapunov,
        c.linear_until,
        c.horizon(1e-4)
    );
    assert!(c.growth >= 1e3, "growth {}", c.growth);
    let h = c.horizon(1e-4).expect("a horizon inside the run");
    assert!(h > 0.0 && h < 2.0, "horizon {h}");
    // The horizon and the Lyapunov estimate agree:
    // δ_r e^{λ h} ≈ E up to the separation's pre-exponential factor.
    let predicted = (1e-4 / c.roundoff).ln() / c.lyapunov;
    assert!(
        (h - predicted).abs() < 0.25 * predicted,
        "{h} vs {predicted}"
    );
}

#[test]
fn the_bridge_report_says_it_is_ill_conditioned() {
    let dir = std::env::temp_dir().join("phasespace-report-bridge");
    let _ = std::fs::remove_dir_all(&dir);
    let md = user::report(&bridge(), 1e-4, &dir, true, false).unwrap();
    let text = std::fs::read_to_string(md).unwrap();
    assert!(text.contains("ill-conditioned"), "{text}");
    assert!(text.contains("backward-euler has no `ok` run"), "{text}");
    // Over [0, horizon] the same backward Euler runs converge.
    let within = &text[text
        .find("### Within the horizon")
        .expect("a horizon section")..];
    let row = within
        .lines()
        .find(|l| l.starts_with("| backward-euler |"))
        .unwrap();
    let ok: usize = row
        .split('|')
        .nth(2)
        .unwrap()
        .trim()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(ok >= 3, "{row}");
    let json = std::fs::read_to_string(dir.join("recommendation.json")).unwrap();
    let field = |name: &str| -> f64 {
        let at = json
            .find(&format!("\"{name}\": "))
            .unwrap_or_else(|| panic!("{name} in {json}"));
        let rest = &json[at + name.len() + 4..];
        let end = rest.find([',', '}', '\n']).unwrap();
        rest[..end].trim().parse().unwrap_or(f64::NAN)
    };
    assert!(field("growth") >= 1e3, "{json}");
    let horizon = field("horizon");
    assert!(horizon > 0.0 && horizon < 2.0, "{json}");
    assert!(field("confirmed_error") <= 1e-4, "{json}");
    let csv = std::fs::read_to_string(dir.join("work-precision.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "status").unwrap();
    for line in csv
        .lines()
        .skip(1)
        .filter(|l| l.contains(",backward-euler,"))
    {
        assert_eq!(line.split(',').nth(col), Some("not-converging"), "{line}");
    }
}
