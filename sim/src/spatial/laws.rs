//! The hand-written radial pair laws (reference §4.3, "spatial interaction
//! forces"), each as `U(q)` and `φ(q) = −2 dU/dq` with `q = r²` (see
//! [`pair`](super::pair)): the force on `a` is `φ (x_a − x_b)`.
//!
//! | law | `U(r)` for `r < r_c` | force magnitude `F(r) = φ r` |
//! |-----|-----------------------|------------------------------|
//! | [`SoftRepulsion`] | `k/2 (R − r)²` | `k (R − r)`, repulsive |
//! | [`LennardJones`] | `U_LJ(r) − U_LJ(r_c) − (r − r_c) U_LJ'(r_c)` | `F_LJ(r) − F_LJ(r_c)` |
//! | [`ShortRangeAttraction`] | `−ε (1 − r²/r_c²)²` | `−4ε r/r_c² (1 − r²/r_c²)`, attractive |
//!
//! Every law has `F(r_c) = 0` and `U(r_c) = 0`: force and potential are
//! continuous where a pair enters or leaves the cutoff, so an integrator
//! sees no kick there and energy is conserved to the integrator's accuracy.

use super::grid::check_cutoff;
use super::pair::RadialLaw;
use crate::{error, SimError};

/// A soft, linear repulsion between spheres of diameter `R`: `U = k/2 (R − r)²`
/// for `r < R`, the harmonic contact of granular and soft-matter models.
/// The force `k (R − r)` is finite at contact and grows linearly with the
/// overlap; it vanishes continuously at `r = R` (the cutoff).
///
/// Singular only at `r = 0`, where the direction is undefined (the
/// evaluation is then refused as non-finite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftRepulsion {
    /// Stiffness `k` (N/m), `k ≥ 0`.
    pub stiffness: f64,
    /// Contact distance `R` (m), also the cutoff.
    pub radius: f64,
}

impl SoftRepulsion {
    /// A soft repulsion of stiffness `stiffness` (N/m) within `radius` (m).
    pub fn new(stiffness: f64, radius: f64) -> Result<Self, SimError> {
        let law = Self { stiffness, radius };
        RadialLaw::validate(&law)?;
        Ok(law)
    }
}

impl RadialLaw for SoftRepulsion {
    const NAME: &'static str = "soft repulsion";

    fn cutoff(&self) -> f64 {
        self.radius
    }

    fn validate(&self) -> Result<(), SimError> {
        error::check_non_negative(Self::NAME, "stiffness", self.stiffness)?;
        check_cutoff(Self::NAME, self.radius)
    }

    #[inline(always)]
    fn phi(&self, q: f64) -> f64 {
        // k (R − r)/r = k (R/r − 1)
        self.stiffness * (self.radius / q.sqrt() - 1.0)
    }

    fn phi_derivative(&self, q: f64) -> (f64, f64) {
        let r = q.sqrt();
        let phi = self.stiffness * (self.radius / r - 1.0);
        (phi, -0.5 * self.stiffness * self.radius / (q * r))
    }

    fn energy(&self, q: f64) -> f64 {
        let overlap = self.radius - q.sqrt();
        0.5 * self.stiffness * overlap * overlap
    }
}

/// The Lennard-Jones 12-6 law with a cutoff, *shifted-force* form (Allen &
/// Tildesley, *Computer Simulation of Liquids*, §5.2.3):
///
/// ```text
/// U_LJ(r) = 4ε [(σ/r)¹² − (σ/r)⁶],   F_LJ(r) = −U_LJ'(r) = 24ε/r [2(σ/r)¹² − (σ/r)⁶]
/// U(r) = U_LJ(r) − U_LJ(r_c) + (r − r_c) F_LJ(r_c)      for r < r_c, else 0
/// F(r) = F_LJ(r) − F_LJ(r_c)
/// ```
///
/// Truncating `U_LJ` alone would leave a jump of `F_LJ(r_c)` in the force
/// (and of `U_LJ(r_c)` in the energy) at the cutoff; shifting the force
/// makes both continuous, at the price of a small, smooth change of the
/// law inside the cutoff (about 1 % of the well depth at `r_c = 2.5σ`).
/// Repulsive below `2^{1/6} σ` (slightly beyond it after the shift, since
/// `F_LJ(r_c) < 0`), attractive further out. Singular at `r = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LennardJones {
    epsilon: f64,
    sigma: f64,
    cutoff: f64,
    /// `F_LJ(r_c)` (N).
    force_shift: f64,
    /// `U_LJ(r_c)` (J).
    energy_shift: f64,
}

impl LennardJones {
    /// Well depth `epsilon` (J), size `sigma` (m), cutoff `cutoff` (m;
    /// `2.5 σ` is customary).
    pub fn new(epsilon: f64, sigma: f64, cutoff: f64) -> Result<Self, SimError> {
        error::check_non_negative(Self::NAME, "epsilon", epsilon)?;
        check_cutoff(Self::NAME, sigma).map_err(|_| SimError::InvalidParameter {
            owner: Self::NAME,
            parameter: "sigma",
            expected: "positive and finite",
            value: sigma,
        })?;
        check_cutoff(Self::NAME, cutoff)?;
        let (u, f) = Self::unshifted(epsilon, sigma, cutoff);
        let law = Self {
            epsilon,
            sigma,
            cutoff,
            force_shift: f,
            energy_shift: u,
        };
        RadialLaw::validate(&law)?;
        Ok(law)
    }

    /// Well depth `ε` (J).
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// Size `σ` (m).
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// `(U_LJ(r), F_LJ(r))` of the plain law.
    fn unshifted(epsilon: f64, sigma: f64, r: f64) -> (f64, f64) {
        let s6 = (sigma / r).powi(6);
        (
            4.0 * epsilon * s6 * (s6 - 1.0),
            24.0 * epsilon * s6 * (2.0 * s6 - 1.0) / r,
        )
    }
}

impl RadialLaw for LennardJones {
    const NAME: &'static str = "lennard-jones";

    fn cutoff(&self) -> f64 {
        self.cutoff
    }

    fn validate(&self) -> Result<(), SimError> {
        if !(self.force_shift.is_finite() && self.energy_shift.is_finite()) {
            return Err(SimError::InvalidParameter {
                owner: Self::NAME,
                parameter: "cutoff",
                expected: "large enough for a finite U(r_c)",
                value: self.cutoff,
            });
        }
        Ok(())
    }

    #[inline(always)]
    fn phi(&self, q: f64) -> f64 {
        let inv = 1.0 / q;
        let s2 = self.sigma * self.sigma * inv;
        let s6 = s2 * s2 * s2;
        24.0 * self.epsilon * s6 * (2.0 * s6 - 1.0) * inv - self.force_shift / q.sqrt()
    }

    fn phi_derivative(&self, q: f64) -> (f64, f64) {
        let inv = 1.0 / q;
        let r = q.sqrt();
        let s2 = self.sigma * self.sigma * inv;
        let s6 = s2 * s2 * s2;
        let phi = 24.0 * self.epsilon * s6 * (2.0 * s6 - 1.0) * inv - self.force_shift / r;
        // d/dq [24ε (2σ¹² q⁻⁷ − σ⁶ q⁻⁴)] = 24ε (4 s⁶ − 14 s¹²)/q²; d/dq (−F_c q^{−½}) = F_c/(2 q r).
        let dphi = 24.0 * self.epsilon * (4.0 * s6 - 14.0 * s6 * s6) * inv * inv
            + 0.5 * self.force_shift * inv / r;
        (phi, dphi)
    }

    fn energy(&self, q: f64) -> f64 {
        let r = q.sqrt();
        let s6 = (self.sigma * self.sigma / q).powi(3);
        4.0 * self.epsilon * s6 * (s6 - 1.0) - self.energy_shift
            + (r - self.cutoff) * self.force_shift
    }
}

/// A smooth, short-range attraction (cohesion): `U = −ε (1 − r²/r_c²)²` for
/// `r < r_c`. The force `−4ε r/r_c² (1 − r²/r_c²)` is zero at `r = 0` and at
/// the cutoff, strongest (`8ε / (3√3 r_c)`) at `r = r_c/√3`; `φ` is a
/// polynomial in `r²`, so the law has no singular point — two particles at
/// the same place feel no force from it. Combine it with a shorter, stiffer
/// [`SoftRepulsion`] for particles that stick together at a preferred
/// distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShortRangeAttraction {
    /// Well depth `ε` (J), `ε ≥ 0`.
    pub strength: f64,
    /// Range `r_c` (m), the cutoff.
    pub range: f64,
}

impl ShortRangeAttraction {
    /// An attraction of depth `strength` (J) within `range` (m).
    pub fn new(strength: f64, range: f64) -> Result<Self, SimError> {
        let law = Self { strength, range };
        RadialLaw::validate(&law)?;
        Ok(law)
    }
}

impl RadialLaw for ShortRangeAttraction {
    const NAME: &'static str = "short-range attraction";

    fn cutoff(&self) -> f64 {
        self.range
    }

    fn validate(&self) -> Result<(), SimError> {
        error::check_non_negative(Self::NAME, "strength", self.strength)?;
        check_cutoff(Self::NAME, self.range)
    }

    #[inline(always)]
    fn phi(&self, q: f64) -> f64 {
        let inv = 1.0 / (self.range * self.range);
        -4.0 * self.strength * inv * (1.0 - q * inv)
    }

    fn phi_derivative(&self, q: f64) -> (f64, f64) {
        let inv = 1.0 / (self.range * self.range);
        (
            -4.0 * self.strength * inv * (1.0 - q * inv),
            4.0 * self.strength * inv * inv,
        )
    }

    fn energy(&self, q: f64) -> f64 {
        let w = 1.0 - q / (self.range * self.range);
        -self.strength * w * w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// φ = −2 dU/dq and dφ/dq against central differences of the law's own
    /// `U` and `φ`, and continuity at the cutoff.
    fn check<L: RadialLaw>(law: &L, qs: &[f64]) {
        for &q in qs {
            let h = 1e-6 * q;
            let (phi, dphi) = law.phi_derivative(q);
            assert!((phi - law.phi(q)).abs() <= 1e-12 * phi.abs().max(1.0));
            let du = (law.energy(q + h) - law.energy(q - h)) / (2.0 * h);
            assert!(
                (phi + 2.0 * du).abs() <= 1e-6 * phi.abs().max(1e-3),
                "{}: φ {phi} vs −2U' {}",
                L::NAME,
                -2.0 * du
            );
            let dp = (law.phi(q + h) - law.phi(q - h)) / (2.0 * h);
            assert!(
                (dphi - dp).abs() <= 1e-6 * dphi.abs().max(1e-3),
                "{}: φ' {dphi} vs {dp}",
                L::NAME
            );
        }
        let rc2 = law.cutoff() * law.cutoff();
        let f_at_cutoff = law.phi(rc2) * law.cutoff();
        assert!(
            f_at_cutoff.abs() < 1e-12,
            "{}: F(r_c) = {f_at_cutoff}",
            L::NAME
        );
        assert!(
            law.energy(rc2).abs() < 1e-12,
            "{}: U(r_c) = {}",
            L::NAME,
            law.energy(rc2)
        );
    }

    #[test]
    fn laws_are_consistent_and_continuous_at_the_cutoff() {
        check(&SoftRepulsion::new(50.0, 0.3).unwrap(), &[0.01, 0.04, 0.08]);
        check(
            &LennardJones::new(2.0, 0.1, 0.25).unwrap(),
            &[0.0095, 0.012, 0.02, 0.05],
        );
        check(
            &ShortRangeAttraction::new(0.5, 0.4).unwrap(),
            &[0.001, 0.05, 0.1],
        );
    }

    #[test]
    fn lennard_jones_minimum_is_near_two_to_the_sixth_sigma() {
        // Unshifted F_LJ vanishes at 2^{1/6} σ; subtracting F_LJ(r_c) < 0
        // moves the zero out by |F_LJ(r_c)| / |F_LJ'| ≈ 7·10⁻⁴ σ.
        let law = LennardJones::new(1.0, 1.0, 2.5).unwrap();
        let r_min = 2f64.powf(1.0 / 6.0);
        assert!(law.phi(r_min * r_min) > 0.0);
        assert!(law.phi((1.002 * r_min).powi(2)) < 0.0);
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(SoftRepulsion::new(-1.0, 1.0).is_err());
        assert!(SoftRepulsion::new(1.0, 0.0).is_err());
        assert!(LennardJones::new(1.0, f64::NAN, 2.5).is_err());
        assert!(ShortRangeAttraction::new(1.0, f64::INFINITY).is_err());
    }
}
