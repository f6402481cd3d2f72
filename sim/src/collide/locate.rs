//! Locating the instant of an event inside a step.
//!
//! The first guess comes from interpolating between the states at the
//! start and the end of the step. Positions have their derivatives in the
//! state (`ẋ = v`), so the signed distance `d = (X − P)·N` is interpolated
//! by the cubic Hermite polynomial of its end values and slopes
//! `ḋ = vₙ = N·v`, with `s = (t − t₀)/h ∈ [0, 1]`:
//!
//! ```text
//! d(s) = h₀₀(s) d₀ + h₁₀(s) h ḋ₀ + h₀₁(s) d₁ + h₁₁(s) h ḋ₁
//! h₀₀ = 2s³ − 3s² + 1,  h₁₀ = s³ − 2s² + s,  h₀₁ = −2s³ + 3s²,  h₁₁ = s³ − s²
//! ```
//!
//! which is exact for the parabola of free fall. A velocity event (a
//! sliding contact stopping) is interpolated linearly. The guess is then
//! refined on the integrator's own trajectory by the Illinois variant of
//! regula falsi (see [`Colliding`](super::Colliding)), so the rolled-back
//! state is the integrator's, not the interpolant's.

/// The cubic Hermite interpolant of a scalar with values `d0`, `d1` and
/// derivatives `r0`, `r1` (per unit time) over a step of length `h`, at
/// fraction `s`.
#[inline]
pub(crate) fn hermite(d0: f64, r0: f64, d1: f64, r1: f64, h: f64, s: f64) -> f64 {
    let s2 = s * s;
    let s3 = s2 * s;
    (2.0 * s3 - 3.0 * s2 + 1.0) * d0
        + (s3 - 2.0 * s2 + s) * h * r0
        + (-2.0 * s3 + 3.0 * s2) * d1
        + (s3 - s2) * h * r1
}

/// Number of samples scanned for the first sign change of the interpolant.
const SAMPLES: usize = 16;

/// The first `s ∈ [0, 1]` where the cubic Hermite interpolant of the
/// distance falls to zero, given `d0 > 0 > d1` (it has a root). Samples
/// the cubic for the first sign change, then bisects to full precision.
pub(crate) fn first_root(d0: f64, r0: f64, d1: f64, r1: f64, h: f64) -> f64 {
    let d = |s: f64| hermite(d0, r0, d1, r1, h, s);
    let (mut lo, mut hi) = (0.0, 1.0);
    for k in 1..=SAMPLES {
        let s = k as f64 / SAMPLES as f64;
        if d(s) <= 0.0 {
            hi = s;
            break;
        }
        lo = s;
    }
    // Bisection: 60 halvings reach the spacing of doubles in [0, 1].
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if d(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_interpolates_free_fall_exactly() {
        // y(t) = 1 − g t²/2 over [0.4, 0.5].
        let g = 9.81;
        let (t0, h) = (0.4, 0.1);
        let y = |t: f64| 1.0 - 0.5 * g * t * t;
        let v = |t: f64| -g * t;
        for k in 0..=10 {
            let s = k as f64 / 10.0;
            let t = t0 + s * h;
            let e = hermite(y(t0), v(t0), y(t0 + h), v(t0 + h), h, s) - y(t);
            assert!(e.abs() < 1e-15, "s = {s}: error {e}");
        }
    }

    #[test]
    fn first_root_finds_the_free_fall_contact_instant() {
        let g = 9.81;
        let (t0, h) = (0.4, 0.1);
        let y = |t: f64| 1.0 - 0.5 * g * t * t;
        let v = |t: f64| -g * t;
        let s = first_root(y(t0), v(t0), y(t0 + h), v(t0 + h), h);
        let t = t0 + s * h;
        assert!((t - (2.0 / g).sqrt()).abs() < 1e-15, "t = {t}");
    }
}
