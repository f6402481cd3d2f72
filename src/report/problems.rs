//! The report's problems with independent references.
//!
//! | problem | reference | independent check |
//! |---|---|---|
//! | `oscillator` | closed form, 1000 output times on `[0, 10]` | DOP853, `rtol = 10⁻¹³` |
//! | `projectile-drag` | closed form `x(t) = x₀ + v∞ t + (v₀ − v∞) τ (1 − e^{−t/τ})`, `τ = m/k`, `v∞ = g τ` | DOP853, `rtol = 10⁻¹³` |
//! | `pendulum` | the standard `distance` constraint (`ks = 10⁴`), DOP853 at `rtol = 10⁻¹³` | RK4 at `h` and `h/2` Richardson-extrapolated |
//! | `cloth-N` | the cloth-N scene, RK4 at a fine step | DOP853, `rtol = 10⁻¹²` |
//!
//! Richardson extrapolation of RK4 (order 4) from steps `h` and `h/2`:
//! `x* = (16 x_{h/2} − x_h) / 15`, which cancels the `h⁴` term of the
//! global error. Each problem's stated accuracy is the largest difference
//! between its reference and its check ([`Problem::checked_by`]).

use super::study::{trajectory, Problem, Setting, Trajectory};
use phasespace_sim::constraint::Distance;
use phasespace_sim::scenes::cloth::Cloth;
use phasespace_sim::scenes::oscillator::{self, Oscillator};
use phasespace_sim::{Drag, EnergyForce, Gravity, ParticleSystem, Vec3};

/// The damped oscillator of the benchmark specification, with its closed form.
pub fn oscillator() -> Problem {
    let o = Oscillator::damped();
    let times = oscillator::sample_times();
    let p = Problem {
        name: "oscillator".into(),
        reference_kind: "closed form".into(),
        build: Box::new(move || Oscillator::damped().system()),
        t_end: oscillator::DURATION,
        intervals: times.len() - 1,
        reference: times
            .iter()
            .map(|&t| vec![Vec3::new(o.position(t), 0.0, 0.0)])
            .collect(),
        collisions: None,
        reference_check: String::new(),
        reference_accuracy: 0.0,
        scale: 1.0,
    };
    let check = trajectory(&p, &tight_dop853()).0.unwrap_or_default();
    p.checked_by(TIGHT.into(), &check)
}

const TIGHT: &str = "DOP853, rtol 1e-13, atol 1e-16";

fn tight_dop853() -> Setting {
    Setting::Adaptive {
        name: "dop853".into(),
        rtol: 1e-13,
    }
}

/// RK4 at `per_output` and `2·per_output` steps per output interval,
/// Richardson-extrapolated: `(16 x_{h/2} − x_h) / 15`.
fn richardson_rk4(p: &Problem, per_output: usize) -> Trajectory {
    let run = |m: usize| {
        trajectory(
            p,
            &Setting::Fixed {
                name: "rk4".into(),
                per_output: m,
            },
        )
        .0
        .unwrap_or_default()
    };
    let (a, b) = (run(per_output), run(2 * per_output));
    a.iter()
        .zip(&b)
        .map(|(xa, xb)| {
            xa.iter()
                .zip(xb)
                .map(|(pa, pb)| (pb * 16.0 - pa) / 15.0)
                .collect()
        })
        .collect()
}

/// A projectile with linear drag: `m = 0.5`, `k = 0.2`, from the origin at
/// `(8, 12, 0)` m/s under `g = (0, −9.81, 0)`, for 2 s.
pub fn projectile() -> Problem {
    let (m, k) = (0.5, 0.2);
    let v0 = Vec3::new(8.0, 12.0, 0.0);
    let g = Vec3::new(0.0, -9.81, 0.0);
    let tau = m / k;
    let vinf = g * tau;
    let (t_end, intervals) = (2.0, 200);
    let p = Problem {
        name: "projectile-drag".into(),
        reference_kind: "closed form".into(),
        build: Box::new(move || {
            let mut s = ParticleSystem::new();
            s.add_particle(m, Vec3::zeros(), v0).expect("valid");
            s.add_force(Gravity::new(g)).expect("valid");
            s.add_force(Drag::new(k)).expect("valid");
            s
        }),
        t_end,
        intervals,
        reference: (0..=intervals)
            .map(|i| {
                let t = t_end * i as f64 / intervals as f64;
                vec![vinf * t + (v0 - vinf) * (tau * (1.0 - (-t / tau).exp()))]
            })
            .collect(),
        collisions: None,
        reference_check: String::new(),
        reference_accuracy: 0.0,
        scale: 1.0,
    };
    let check = trajectory(&p, &tight_dop853()).0.unwrap_or_default();
    p.checked_by(TIGHT.into(), &check)
}

/// The problem of `build` over `[0, t_end]` with its reference computed by
/// `setting`.
fn numeric_problem(
    name: String,
    kind: String,
    build: impl Fn() -> ParticleSystem + Sync + 'static,
    t_end: f64,
    intervals: usize,
    setting: &Setting,
) -> Problem {
    let mut p = Problem {
        name,
        reference_kind: kind,
        build: Box::new(build),
        t_end,
        intervals,
        reference: Vec::new(),
        collisions: None,
        reference_check: String::new(),
        reference_accuracy: 0.0,
        scale: 1.0,
    };
    p.reference = trajectory(&p, setting).0.unwrap_or_default();
    p
}

/// A pendulum of length 1 m built from the generated `distance`
/// constraint (`ks = 10⁴`, `kd = 0`) from horizontal, for 2 s.
pub fn pendulum() -> Problem {
    fn build() -> ParticleSystem {
        let mut s = ParticleSystem::new();
        s.add_particle(1.0, Vec3::zeros(), Vec3::zeros())
            .expect("valid");
        s.add_particle(1.0, Vec3::new(1.0, 0.0, 0.0), Vec3::zeros())
            .expect("valid");
        s.fix(0).expect("valid");
        let d = Distance {
            particles: [0, 1],
            r: 1.0,
        };
        s.add_force(EnergyForce::new(d, 1e4, 0.0)).expect("valid");
        s.add_force(Gravity::earth()).expect("valid");
        s
    }
    let p = numeric_problem(
        "pendulum".into(),
        TIGHT.into(),
        build,
        2.0,
        200,
        &tight_dop853(),
    );
    let check = richardson_rk4(&p, 1024);
    p.checked_by(
        "RK4 at dt 9.77e-6 s and 4.88e-6 s, Richardson-extrapolated".into(),
        &check,
    )
}

/// The cloth-N scene for `t_end` seconds, against RK4 with
/// `fine_per_output` steps per output interval of 0.01 s.
pub fn cloth(n: usize, t_end: f64, fine_per_output: usize) -> Problem {
    let c = Cloth::new(n).expect("n ≥ 3");
    let intervals = (t_end / 0.01).round() as usize;
    let p = numeric_problem(
        format!("cloth-{n}"),
        format!("RK4, dt = {:.2e} s", 0.01 / fine_per_output as f64),
        move || c.system(),
        t_end,
        intervals,
        &Setting::Fixed {
            name: "rk4".into(),
            per_output: fine_per_output,
        },
    );
    let check = trajectory(
        &p,
        &Setting::Adaptive {
            name: "dop853".into(),
            rtol: 1e-12,
        },
    )
    .0
    .unwrap_or_default();
    p.checked_by("DOP853, rtol 1e-12, atol 1e-15".into(), &check)
}
