//! Stiff and extreme scenes (issue 6), shared by tests, benchmarks and the
//! stability reports.
//!
//! * [`StiffChain`]: a 1-D chain of springs hanging from a fixed anchor,
//!   `ks` from 10² to 10⁸ N/m, masses 10⁻³ kg; with [`StiffChain::chain20`]
//!   the `chain-20` scene of `shared/scenes/README.md` §3 (with its
//!   closed-form reference [`StiffChain::reference`]), and with
//!   [`StiffChain::mass_ratio`] neighbours whose masses differ by up to 10⁶.
//! * [`stiff_cloth`]: the cloth-N scene with every spring ×1000.
//! * [`near_zero_spring`]: a spring of rest length 1 µm swinging about its
//!   anchor, through the singular point `L = 0` of eq. 1's direction.
//! * [`coincident_distance`]: two particles 1 nm apart held by a distance
//!   behaviour function of rest length 0.1 m — the Hessian `P/L` of
//!   `C = |a − b| − r` is 10⁹ times the stiffness, and indefinite.
//! * [`large_dt`]: `chain-20` at a step ~200× beyond every explicit limit.
//!
//! # The chain's theory
//!
//! The chain is linear as long as no spring changes sign (it moves along
//! its own axis). With `u` the displacements of the `n` free particles from
//! equilibrium,
//!
//! ```text
//! M ü + C u̇ + K u = 0,   K = ks T,  C = kd T + c_drag I,
//! T = tridiag(−1, 2, −1) with T_nn = 1          (anchor at one end, free at the other)
//! ```
//!
//! The frequencies are `ω_k² = eig(M^{−½} K M^{−½})` (computed with
//! nalgebra, [`StiffChain::highest_frequency`]); for equal masses
//! `ω_k = 2 √(ks/m) sin((2k − 1)π / (4n + 2))`. An explicit method with a
//! stability interval `|hω| < β` on the imaginary axis is stable on the
//! undamped chain for `h < β / ω_max` ([`StiffChain::explicit_limit`]):
//! `β = 2` for symplectic Euler and velocity Verlet, `β = 2√2` for RK4.
//! Explicit Euler and midpoint have `β = 0`; for them the limit exists only
//! with damping and follows from the eigenvalues `λ` of the first-order
//! system ([`StiffChain::first_order_matrix`]) and the method's stability
//! polynomial `R` ([`polynomial_limit`]): the largest `h` with
//! `|R(hλ)| ≤ 1` for every `λ`.

use crate::constraint::Distance;
use crate::force::{JacobianSink, Stiffness};
use crate::linalg::JacobianAssembly;
use crate::scenes::cloth::Cloth;
use crate::{DampedSpring, Drag, Gravity, ParticleDrag, ParticleSystem, SimError, Vec3};
use nalgebra::{Complex, DMatrix, DVector, SymmetricEigen};

/// The 1-D stiff chain: a fixed anchor at the origin and `free` particles
/// below it along −x, joined by damped springs (eq. 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StiffChain {
    /// Number of free particles.
    pub free: usize,
    /// Spring stiffness (N/m).
    pub ks: f64,
    /// Spring damping (N·s/m).
    pub kd: f64,
    /// Mass of the even-numbered free particles (kg).
    pub mass: f64,
    /// Mass ratio: odd-numbered free particles weigh `mass · ratio`.
    pub ratio: f64,
    /// Viscous drag on each particle, as a rate: `c = drag · mᵢ` (1/s).
    pub drag: f64,
    /// Spring rest length (m).
    pub rest: f64,
    /// Gravity along x (m/s²), e.g. −9.81; 0 for none.
    pub gravity: f64,
    /// Initial velocity of the last particle along x (m/s); the others start at rest.
    pub tip_velocity: f64,
}

impl StiffChain {
    /// An undamped chain of `free` particles of 10⁻³ kg, stiffness `ks`,
    /// rest length 0.05 m, no gravity, every spring at rest, the tip moving
    /// at −1 m/s (which excites every mode).
    pub fn new(free: usize, ks: f64) -> Self {
        Self {
            free,
            ks,
            kd: 0.0,
            mass: 1e-3,
            ratio: 1.0,
            drag: 0.0,
            rest: 0.05,
            gravity: 0.0,
            tip_velocity: -1.0,
        }
    }

    /// The `chain-20` scene (shared/scenes §3): 20 particles, `ks = 10⁶`,
    /// `kd = 10`, gravity −9.81 along x, `v₂₀ = −1` m/s; integrate to t = 1 s.
    pub fn chain20() -> Self {
        Self {
            kd: 10.0,
            gravity: -9.81,
            ..Self::new(20, 1e6)
        }
    }

    /// A chain whose neighbours' masses differ by `ratio` (10⁻³ kg and
    /// `ratio · 10⁻³` kg alternating), `ks = 10⁴`, lightly damped, under gravity.
    pub fn mass_ratio(free: usize, ratio: f64) -> Self {
        Self {
            ratio,
            kd: 0.1,
            gravity: -9.81,
            ..Self::new(free, 1e4)
        }
    }

    /// This chain with spring damping `kd`.
    pub fn with_damping(self, kd: f64) -> Self {
        Self { kd, ..self }
    }

    /// This chain with mass-proportional drag `c = rate · m` on every particle.
    pub fn with_drag(self, rate: f64) -> Self {
        Self { drag: rate, ..self }
    }

    /// This chain with gravity `g` along x.
    pub fn with_gravity(self, g: f64) -> Self {
        Self { gravity: g, ..self }
    }

    /// Masses of the free particles (particle `i + 1` of the system).
    pub fn masses(&self) -> Vec<f64> {
        (0..self.free)
            .map(|i| {
                if i % 2 == 1 {
                    self.mass * self.ratio
                } else {
                    self.mass
                }
            })
            .collect()
    }

    /// The particle system: particle 0 the anchor, 1..=free the chain.
    pub fn system(&self) -> Result<ParticleSystem, SimError> {
        let mut sys = ParticleSystem::new();
        sys.add_particle(self.mass, Vec3::zeros(), Vec3::zeros())?;
        for (i, m) in self.masses().into_iter().enumerate() {
            let v = if i + 1 == self.free {
                self.tip_velocity
            } else {
                0.0
            };
            let x = -self.rest * (i + 1) as f64;
            sys.add_particle(m, Vec3::new(x, 0.0, 0.0), Vec3::new(v, 0.0, 0.0))?;
        }
        sys.fix(0)?;
        for i in 0..self.free {
            sys.add_force(DampedSpring::new(i, i + 1, self.rest, self.ks, self.kd))?;
        }
        if self.gravity != 0.0 {
            sys.add_force(Gravity::new(Vec3::new(self.gravity, 0.0, 0.0)))?;
        }
        if self.drag != 0.0 {
            for (i, m) in self.masses().into_iter().enumerate() {
                sys.add_force(ParticleDrag::new(i + 1, self.drag * m))?;
            }
        }
        Ok(sys)
    }

    /// The stiffness matrix `K = ks T` of the free particles (1-D, N/m).
    pub fn stiffness_matrix(&self) -> DMatrix<f64> {
        let n = self.free;
        DMatrix::from_fn(n, n, |i, j| {
            let t = if i == j {
                if i + 1 == n {
                    1.0
                } else {
                    2.0
                }
            } else if i.abs_diff(j) == 1 {
                -1.0
            } else {
                0.0
            };
            self.ks * t
        })
    }

    /// The highest angular frequency `ω_max` (rad/s): the square root of the
    /// largest eigenvalue of `M^{−½} K M^{−½}` (nalgebra `SymmetricEigen`).
    pub fn highest_frequency(&self) -> f64 {
        let w = DVector::from_vec(self.masses()).map(|m| 1.0 / m.sqrt());
        let k = self.stiffness_matrix();
        let scaled = DMatrix::from_fn(self.free, self.free, |i, j| w[i] * k[(i, j)] * w[j]);
        SymmetricEigen::new(scaled).eigenvalues.max().sqrt()
    }

    /// `ω_max` in closed form for equal masses:
    /// `2 √(ks/m) sin((2n − 1)π / (4n + 2))`.
    pub fn highest_frequency_closed_form(&self) -> f64 {
        let n = self.free as f64;
        2.0 * (self.ks / self.mass).sqrt()
            * ((2.0 * n - 1.0) * std::f64::consts::PI / (4.0 * n + 2.0)).sin()
    }

    /// The theoretical largest stable step of an explicit integrator on the
    /// undamped chain, `β / ω_max` (`β` from [`imaginary_axis_interval`]);
    /// `None` for methods with no interval.
    pub fn explicit_limit(&self, integrator: &str) -> Option<f64> {
        imaginary_axis_interval(integrator).map(|b| b / self.highest_frequency())
    }

    /// The first-order system `ẏ = A y` of the deviations `y = [u, u̇]`
    /// (`2n × 2n`): `A = [[0, I], [−M⁻¹K, −M⁻¹C]]`.
    pub fn first_order_matrix(&self) -> DMatrix<f64> {
        let n = self.free;
        let k = self.stiffness_matrix();
        let c = k.clone() * (self.kd / self.ks)
            + DMatrix::from_diagonal(&DVector::from_vec(self.masses()).map(|m| m * self.drag));
        let m = self.masses();
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        for i in 0..n {
            a[(i, n + i)] = 1.0;
            for j in 0..n {
                a[(n + i, j)] = -k[(i, j)] / m[i];
                a[(n + i, n + j)] = -c[(i, j)] / m[i];
            }
        }
        a
    }

    /// The eigenvalues of [`first_order_matrix`](Self::first_order_matrix).
    pub fn eigenvalues(&self) -> Vec<Complex<f64>> {
        self.first_order_matrix()
            .complex_eigenvalues()
            .iter()
            .copied()
            .collect()
    }

    /// Equilibrium positions (x) of the free particles under gravity.
    pub fn equilibrium(&self) -> Vec<f64> {
        // Spring i (above particle i) carries the weight of everything below.
        let m = self.masses();
        let mut x = Vec::with_capacity(self.free);
        let mut pos = 0.0;
        for i in 0..self.free {
            let below: f64 = m[i..].iter().sum();
            pos += -self.rest + below * self.gravity / self.ks;
            x.push(pos);
        }
        x
    }

    /// The exact state at time `t`: `y(t) = y_eq + expm(A t) (y₀ − y_eq)`
    /// (the §3 reference); returns `(x, v)` of the free particles along x.
    pub fn reference(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        let n = self.free;
        let eq = self.equilibrium();
        let mut y0 = DVector::zeros(2 * n);
        for i in 0..n {
            y0[i] = -self.rest * (i + 1) as f64 - eq[i];
        }
        y0[2 * n - 1] = self.tip_velocity;
        let y = (self.first_order_matrix() * t).exp() * y0;
        (
            (0..n).map(|i| eq[i] + y[i]).collect(),
            (0..n).map(|i| y[n + i]).collect(),
        )
    }
}

/// The stability interval `β` of an explicit method on the imaginary axis
/// (`|R(iy)| ≤ 1` for `|y| ≤ β`; for the partitioned symplectic methods,
/// the oscillation condition `hω < β`): symplectic Euler and Verlet 2,
/// RK4 2√2; `None` for Euler and midpoint, which have none.
pub fn imaginary_axis_interval(integrator: &str) -> Option<f64> {
    match integrator {
        "symplectic-euler" | "verlet" => Some(2.0),
        "rk4" => Some(2.0 * 2f64.sqrt()),
        _ => None,
    }
}

/// The stability polynomial `R(z) = Σ cₖ zᵏ` of an explicit Runge–Kutta
/// method, as coefficients: Euler `1 + z`, midpoint `1 + z + z²/2`, RK4 to `z⁴/24`.
pub fn stability_polynomial(integrator: &str) -> Option<Vec<f64>> {
    Some(match integrator {
        "euler" => vec![1.0, 1.0],
        "midpoint" => vec![1.0, 1.0, 0.5],
        "rk4" => vec![1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0],
        _ => return None,
    })
}

/// The largest `h` such that `|R(hλ)| ≤ 1` for every `λ` in `eigenvalues`,
/// `R` the polynomial of coefficients `poly` (found by bisection between a
/// stable and an unstable step, to a relative 10⁻¹²). 0 when no step is
/// stable (an eigenvalue on or right of the imaginary axis that `R` cannot hold).
pub fn polynomial_limit(poly: &[f64], eigenvalues: &[Complex<f64>]) -> f64 {
    let stable = |h: f64| {
        eigenvalues.iter().all(|&l| {
            let z = l * h;
            let r = poly
                .iter()
                .rev()
                .fold(Complex::new(0.0, 0.0), |acc, &c| acc * z + c);
            r.norm() <= 1.0 + 1e-12
        })
    };
    let scale = eigenvalues.iter().map(|l| l.norm()).fold(0.0, f64::max);
    if scale == 0.0 {
        return f64::INFINITY;
    }
    // March up from a tiny step to the first unstable one, then bisect.
    let mut lo = 1e-6 / scale;
    if !stable(lo) {
        return 0.0;
    }
    let mut hi = lo * 2.0;
    while stable(hi) {
        lo = hi;
        hi *= 2.0;
        if hi > 1e6 / scale {
            return f64::INFINITY;
        }
    }
    while (hi - lo) > 1e-12 * hi {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The highest angular frequency (rad/s) of any system, linearised at its
/// committed state: `√ max eig(−M^{−½} K M^{−½})` over the free particles,
/// with `K = ∂f/∂x` the exact Jacobian of every force (dense; for small
/// scenes and reports).
pub fn highest_frequency_of(sys: &ParticleSystem) -> f64 {
    let mut asm = JacobianAssembly::new();
    asm.begin(sys.len());
    sys.add_force_jacobians(Stiffness::Exact, &mut asm as &mut dyn JacobianSink);
    asm.finish();
    let k = asm.dfdx.to_dense();
    let free: Vec<usize> = (0..sys.len()).filter(|&i| !sys.is_controlled(i)).collect();
    let dofs: Vec<usize> = free
        .iter()
        .flat_map(|&i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    let m = sys.masses();
    let n = dofs.len();
    let s = DMatrix::from_fn(n, n, |a, b| {
        let (p, q) = (dofs[a], dofs[b]);
        let kk = -(k[(p, q)] + k[(q, p)]) * 0.5;
        kk / (m[p / 3] * m[q / 3]).sqrt()
    });
    SymmetricEigen::new(s).eigenvalues.max().max(0.0).sqrt()
}

/// The cloth-N scene with every spring ×1000 (`ks`, `kd` both scaled).
pub fn stiff_cloth(n: usize) -> Result<ParticleSystem, SimError> {
    Cloth::new(n)?.system_with_stiffness(1000.0)
}

/// A spring of rest length 1 µm from a fixed anchor to a 10⁻³ kg particle
/// 10 µm away moving sideways at 1 mm/s: `ks = 10³` N/m, `kd = 10⁻³`, no
/// gravity. The particle swings about the anchor, passing close to `L = 0`
/// where the direction `l/|l|` of eq. 1 is undefined.
pub fn near_zero_spring() -> Result<ParticleSystem, SimError> {
    let mut sys = ParticleSystem::new();
    let a = sys.add_particle(1e-3, Vec3::zeros(), Vec3::zeros())?;
    let b = sys.add_particle(1e-3, Vec3::new(1e-5, 0.0, 0.0), Vec3::new(0.0, 1e-3, 0.0))?;
    sys.fix(a)?;
    sys.add_force(DampedSpring::new(a, b, 1e-6, 1e3, 1e-3))?;
    Ok(sys)
}

/// Two free 10⁻³ kg particles 1 nm apart (along (1, 2, 2)/3) held by the
/// distance behaviour function `C = |a − b| − 0.1` with `ks = 10³`,
/// `kd = 1`: the constraint pushes them apart from an almost singular
/// start, where its Hessian `P/L` is 10⁹ per metre and, compressed, makes
/// the exact stiffness indefinite.
pub fn coincident_distance() -> Result<ParticleSystem, SimError> {
    let mut sys = ParticleSystem::new();
    let d = Vec3::new(1.0, 2.0, 2.0) / 3.0;
    let a = sys.add_particle(1e-3, Vec3::zeros(), Vec3::zeros())?;
    let b = sys.add_particle(1e-3, d * 1e-9, Vec3::zeros())?;
    sys.add_force(
        Distance {
            particles: [a, b],
            r: 0.1,
        }
        .spring(1e3, 1.0),
    )?;
    sys.add_force(Drag::new(1e-4))?;
    Ok(sys)
}

/// The step of the large-dt case (s): 10 ms on `chain-20`, about 220× the
/// RK4 limit `2√2/ω_max` and 320× the symplectic one.
pub const LARGE_DT: f64 = 1e-2;

/// The large-dt case: `chain-20` and [`LARGE_DT`].
pub fn large_dt() -> Result<(ParticleSystem, f64), SimError> {
    Ok((StiffChain::chain20().system()?, LARGE_DT))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chain_frequency_matches_its_closed_form() {
        for (n, ks) in [(1, 1e2), (5, 1e4), (20, 1e6), (200, 1e8)] {
            let c = StiffChain::new(n, ks);
            let (num, exact) = (c.highest_frequency(), c.highest_frequency_closed_form());
            assert!(
                (num - exact).abs() < 1e-10 * exact,
                "n {n}: {num} vs {exact}"
            );
        }
        // The §3 figure |λ|max = 6.3e4 1/s.
        let w = StiffChain::chain20().highest_frequency();
        assert!((w - 6.3e4).abs() < 0.05e4, "{w}");
    }

    #[test]
    fn the_generic_frequency_agrees_with_the_chain_matrix() {
        let c = StiffChain::mass_ratio(6, 1e3);
        let sys = c.system().unwrap();
        let (a, b) = (highest_frequency_of(&sys), c.highest_frequency());
        assert!((a - b).abs() < 1e-9 * b, "{a} vs {b}");
    }

    #[test]
    fn the_reference_starts_at_the_initial_state_and_ends_at_rest() {
        let c = StiffChain::chain20();
        let (x, v) = c.reference(0.0);
        assert!((x[19] + 1.0).abs() < 1e-12 && (v[19] + 1.0).abs() < 1e-9);
        let (x, v) = c.reference(5.0);
        let eq = c.equilibrium();
        assert!(x.iter().zip(&eq).all(|(a, b)| (a - b).abs() < 1e-9));
        assert!(v.iter().all(|v| v.abs() < 1e-7));
    }
}
