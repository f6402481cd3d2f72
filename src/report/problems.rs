//! The report's problems with independent references.
//!
//! | problem | reference |
//! |---|---|
//! | `oscillator` | closed form (shared/scenes §2), 1000 output times on `[0, 10]` |
//! | `projectile-drag` | closed form `x(t) = x₀ + v∞ t + (v₀ − v∞) τ (1 − e^{−t/τ})`, `τ = m/k`, `v∞ = g τ` |
//! | `pendulum` | the standard `distance` constraint (`ks = 10⁴`), against DOP853 at `rtol = 10⁻¹³` |
//! | `cloth-N` | the cloth-N scene (shared/scenes §1), against RK4 at a 16× finer step |

use super::study::{trajectory, Problem, Setting, Trajectory};
use phasespace_sim::constraint::Distance;
use phasespace_sim::scenes::cloth::Cloth;
use phasespace_sim::scenes::oscillator::{self, Oscillator};
use phasespace_sim::{Drag, EnergyForce, Gravity, ParticleSystem, Vec3};

/// The damped oscillator of the benchmark specification, with its closed form.
pub fn oscillator() -> Problem {
    let o = Oscillator::damped();
    let times = oscillator::sample_times();
    Problem {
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
    }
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
    Problem {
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
    }
}

fn numeric_reference(
    build: impl Fn() -> ParticleSystem + Sync + 'static,
    t_end: f64,
    intervals: usize,
    setting: &Setting,
) -> Trajectory {
    let p = Problem {
        name: String::new(),
        reference_kind: String::new(),
        build: Box::new(build),
        t_end,
        intervals,
        reference: Vec::new(),
        collisions: None,
    };
    trajectory(&p, setting).0.unwrap_or_default()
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
    let (t_end, intervals) = (2.0, 200);
    let reference = numeric_reference(
        build,
        t_end,
        intervals,
        &Setting::Adaptive {
            name: "dop853".into(),
            rtol: 1e-13,
        },
    );
    Problem {
        name: "pendulum".into(),
        reference_kind: "DOP853, rtol 1e-13".into(),
        build: Box::new(build),
        t_end,
        intervals,
        reference,
        collisions: None,
    }
}

/// The cloth-N scene for `t_end` seconds, against RK4 with
/// `fine_per_output` steps per output interval of 0.01 s.
pub fn cloth(n: usize, t_end: f64, fine_per_output: usize) -> Problem {
    let c = Cloth::new(n).expect("n ≥ 3");
    let intervals = (t_end / 0.01).round() as usize;
    let build = move || c.system();
    let reference = numeric_reference(
        build,
        t_end,
        intervals,
        &Setting::Fixed {
            name: "rk4".into(),
            per_output: fine_per_output,
        },
    );
    Problem {
        name: format!("cloth-{n}"),
        reference_kind: format!("RK4, dt = {:.2e} s", 0.01 / fine_per_output as f64),
        build: Box::new(build),
        t_end,
        intervals,
        reference,
        collisions: None,
    }
}
