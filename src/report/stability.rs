//! Stability on the stiff chain: a map over `(ks, dt)` per fixed-step
//! integrator, with the theoretical limit.
//!
//! The chain (shared/scenes §3): `n` free particles of `m = 10⁻³` kg below
//! a fixed anchor, springs of eq. 1 with `kd = 10` N·s/m and rest length
//! 0.05 m, gravity along `−x`, every spring at rest and the bottom particle
//! moving at `−1` m/s. A cell is *stable* when 2000 steps keep the state
//! finite and every speed below 100 m/s (a hundred times the initial one).
//!
//! # The theoretical limit
//!
//! The chain is linear; its stiffness matrix is `ks/m` times the
//! fixed–free second-difference matrix, whose largest eigenvalue gives
//!
//! ```text
//! ω_max = 2 √(ks/m) sin((2n − 1) π / (4n + 2))
//! ```
//!
//! and spring damping acts on the same modes (`C = (kd/ks) K`), so the
//! fastest mode is `ẍ = −ω² x − (kd/ks) ω² ẋ`. A method is stable on it
//! while the spectral radius of its one-step map `M(h)` is at most 1. `M(h)`
//! is obtained by applying the integrator itself to that single mode (a
//! unit-mass oscillator, columns from the unit states), and the limit `h*`
//! is the largest `h` of a fine logarithmic scan with `ρ(M(h')) ≤ 1` for
//! every `h' ≤ h`. The map's line is `h*(ks)`, the binding limit with the
//! damping; [`undamped_limit`] is the same scan with `kd = 0` (e.g. `2/ω`
//! for symplectic Euler and Verlet, `2√2/ω` for RK4).
//!
//! # The measured boundary
//!
//! Per `ks` row, [`measured_limit`] bisects `log dt` between a stable and
//! an unstable step of the simulated chain ([`stable`]) until they are
//! within 2 % of each other, so the map and the theory can be compared row
//! by row (`measured / theory`).

use phasespace_sim::integrate::by_name;
use phasespace_sim::scenes::oscillator::Oscillator;
use phasespace_sim::{DampedSpring, Gravity, ParticleSystem, Vec3};

/// Mass of a chain particle (kg).
pub const MASS: f64 = 1e-3;
/// Spring damping (N·s/m).
pub const KD: f64 = 10.0;
const REST: f64 = 0.05;
const STEPS: usize = 2000;

/// The chain of `n` particles with stiffness `ks`.
pub fn chain(n: usize, ks: f64) -> ParticleSystem {
    let mut s = ParticleSystem::new();
    s.add_particle(MASS, Vec3::zeros(), Vec3::zeros())
        .expect("valid");
    s.fix(0).expect("valid");
    for i in 1..=n {
        let v = if i == n { -1.0 } else { 0.0 };
        s.add_particle(
            MASS,
            Vec3::new(-REST * i as f64, 0.0, 0.0),
            Vec3::new(v, 0.0, 0.0),
        )
        .expect("valid");
        s.add_force(DampedSpring::new(i - 1, i, REST, ks, KD))
            .expect("valid");
    }
    s.add_force(Gravity::new(Vec3::new(-9.81, 0.0, 0.0)))
        .expect("valid");
    s
}

/// Whether `integrator` with step `dt` is stable on the chain.
pub fn stable(integrator: &str, n: usize, ks: f64, dt: f64) -> Option<bool> {
    let mut s = chain(n, ks);
    let mut m = by_name(integrator)?;
    for _ in 0..STEPS {
        if m.step(&mut s, dt).is_err() {
            return Some(false);
        }
    }
    Some(s.velocities().iter().all(|v| v.norm() < 100.0))
}

/// `ω_max` of the chain.
pub fn omega_max(n: usize, ks: f64) -> f64 {
    let n = n as f64;
    2.0 * (ks / MASS).sqrt() * ((2.0 * n - 1.0) * std::f64::consts::PI / (4.0 * n + 2.0)).sin()
}

fn spectral_radius(integrator: &str, omega: f64, c: f64, h: f64) -> Option<f64> {
    let mut cols = [[0.0; 2]; 2];
    for (j, (x0, v0)) in [(1.0, 0.0), (0.0, 1.0)].into_iter().enumerate() {
        let o = Oscillator {
            m: 1.0,
            k: omega * omega,
            c,
            x0,
            v0,
        };
        let mut s = o.system();
        let mut m = by_name(integrator)?;
        if m.step(&mut s, h).is_err() {
            return Some(f64::INFINITY);
        }
        cols[j] = [s.positions()[0].x, s.velocities()[0].x];
    }
    let (a, b, c2, d) = (cols[0][0], cols[1][0], cols[0][1], cols[1][1]);
    let tr = a + d;
    let det = a * d - b * c2;
    let disc = tr * tr / 4.0 - det;
    Some(if disc >= 0.0 {
        (tr / 2.0).abs() + disc.sqrt()
    } else {
        det.abs().sqrt()
    })
}

/// The theoretical stability limit `h*` (s) of `integrator` on the chain's
/// fastest mode, with its damping.
pub fn limit(integrator: &str, n: usize, ks: f64) -> Option<f64> {
    let w = omega_max(n, ks);
    scan(integrator, w, KD / ks * w * w)
}

/// The same limit without damping (`kd = 0`); `None` when the method has
/// no stable interval on the undamped mode (the scan, which starts at
/// `h ω = 10⁻⁶`, stops before `h ω = 10⁻²`: explicit Euler and midpoint,
/// whose amplification exceeds 1 by `O((hω)²)` and `O((hω)⁴)`).
pub fn undamped_limit(integrator: &str, n: usize, ks: f64) -> Option<f64> {
    let w = omega_max(n, ks);
    scan(integrator, w, 0.0).filter(|h| h * w >= 1e-2)
}

/// The measured stability boundary of the simulated chain at `ks`: the
/// largest stable step found by bisection on `log dt` to 2 %, starting
/// from the bracket `[h*/4, 4 h*]` around the theoretical limit `h*`
/// (widened by factors of 4, up to 10 times, until it brackets). `None`
/// when the theory has no limit (A-stable methods: not bisected), or no
/// bracket is found.
pub fn measured_limit(integrator: &str, n: usize, ks: f64) -> Option<f64> {
    let guess = limit(integrator, n, ks)?;
    let (mut lo, mut hi) = (guess / 4.0, guess * 4.0);
    let mut widen = 0;
    while !stable(integrator, n, ks, lo)? {
        lo /= 4.0;
        widen += 1;
        if widen > 10 {
            return None;
        }
    }
    while stable(integrator, n, ks, hi)? {
        hi *= 4.0;
        widen += 1;
        if widen > 10 {
            return None;
        }
    }
    while hi / lo > 1.02 {
        let mid = (lo * hi).sqrt();
        if stable(integrator, n, ks, mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(lo)
}

/// The largest `h` of the scan `h ω ∈ [10⁻⁶, 10³]` with `ρ(M(h')) ≤ 1` for
/// every `h' ≤ h`; `None` when the scan ends without an unstable step
/// (no limit below `h ω = 10³`: the A-stable implicit methods).
fn scan(integrator: &str, w: f64, c: f64) -> Option<f64> {
    let mut best = None;
    for k in 0..=600 {
        let h = (10f64).powf(-9.0 + 9.0 * k as f64 / 600.0) / w.max(1e-300) * 1e3;
        let r = spectral_radius(integrator, w, c, h)?;
        if r <= 1.0 + 1e-12 {
            best = Some(h);
        } else {
            return best;
        }
    }
    None
}
