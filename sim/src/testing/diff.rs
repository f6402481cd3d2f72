//! Central differences with a measured truncation error.
//!
//! For a smooth `f`, the central difference
//!
//! ```text
//! D(h) = [f(x + h) − f(x − h)] / 2h = f′(x) + c h² + O(h⁴)
//! ```
//!
//! is taken at the steps `h₀, h₀/2, h₀/4, …`. Three consecutive ones give
//! `d₁ = D(h) − D(h/2)` and `d₂ = D(h/2) − D(h/4)`; where the `h²` term
//! dominates, `d₁/d₂ = 4`, and the Richardson value `R = D(h/4) − d₂/3`
//! removes it. Any ratio `2 ≤ d₁/d₂ ≤ 8` is accepted as converging, and
//! then `|R − f′| ≤ |d₂|` (the error left in `D(h/4)` is `d₂/(r − 1)` for a
//! geometric tail of ratio `r`). Rounding adds about `κ ε F / h`, with `F`
//! the magnitude of the values differenced (and of the terms they are made
//! of, passed in as a scale) and `κ = 256` ulps of working error; where
//! both differences are below it, the derivative has converged to rounding.
//! Any other ratio means the stencil straddles a kink, a branch switch or a
//! singular point: the next, smaller triple is tried, and after
//! [`LEVELS`] steps the entry is reported as unresolved rather than
//! compared.

/// Steps tried: `h₀ … h₀/2⁷`.
pub(crate) const LEVELS: usize = 8;

/// Working error of one evaluation, in units of `ε |F|`.
pub(crate) const ROUNDING_ULPS: f64 = 256.0;

/// A derivative from central differences: the Richardson value, a bound
/// on its error and the smallest step it used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Estimate {
    /// The extrapolated derivative `R`.
    pub value: f64,
    /// Bound on `|R − f′|`: truncation (`|d₂|`) plus rounding.
    pub error: f64,
    /// The smallest step of the triple used.
    pub step: f64,
}

/// The values of `f(x ± h)` at each step, computed as needed.
pub(crate) struct Stencil<F: FnMut(f64) -> Vec<f64>> {
    f: F,
    h0: f64,
    /// `(h₊, h₋, f(x + h₊), f(x − h₋))` per level, `h₊`, `h₋` as realised.
    levels: Vec<(f64, f64, Vec<f64>, Vec<f64>)>,
}

impl<F: FnMut(f64) -> Vec<f64>> Stencil<F> {
    /// `f(s)` evaluates every output at the offset `s` from the base point
    /// and returns them with the offset actually realised in floating
    /// point (see [`Stencil::with_realised`]).
    pub(crate) fn new(f: F, h0: f64) -> Self {
        Self {
            f,
            h0,
            levels: Vec::with_capacity(LEVELS),
        }
    }

    fn level(&mut self, k: usize) -> &(f64, f64, Vec<f64>, Vec<f64>) {
        while self.levels.len() <= k {
            let h = self.h0 / (1u64 << self.levels.len()) as f64;
            let mut plus = (self.f)(h);
            let mut minus = (self.f)(-h);
            // The last output is the realised offset.
            let hp = plus.pop().unwrap_or(h);
            let hm = -minus.pop().unwrap_or(-h);
            self.levels.push((hp, hm, plus, minus));
        }
        &self.levels[k]
    }

    fn central(&mut self, k: usize, i: usize, scale: f64) -> (f64, f64, f64) {
        let (hp, hm, plus, minus) = self.level(k);
        let d = (plus[i] - minus[i]) / (hp + hm);
        let mag = plus[i].abs().max(minus[i].abs()) + scale;
        let noise = ROUNDING_ULPS * f64::EPSILON * mag / (hp + hm);
        (d, noise, hp.min(*hm))
    }

    /// The derivative of output `i`, or `None` where no triple of steps
    /// converges. `scale` is the magnitude of the terms output `i` is
    /// computed from (it sets the rounding level).
    pub(crate) fn derivative(&mut self, i: usize, scale: f64) -> Option<Estimate> {
        for k in 0..LEVELS - 2 {
            let (d0, n0, _) = self.central(k, i, scale);
            let (d1, n1, _) = self.central(k + 1, i, scale);
            let (d2, n2, step) = self.central(k + 2, i, scale);
            if !(d0.is_finite() && d1.is_finite() && d2.is_finite()) {
                return None;
            }
            let (e1, e2) = (d0 - d1, d1 - d2);
            if e1.abs() <= 2.0 * (n0 + n1) && e2.abs() <= 2.0 * (n1 + n2) {
                return Some(Estimate {
                    value: d2,
                    error: e2.abs() + 2.0 * (n1 + n2),
                    step,
                });
            }
            if e2 != 0.0 {
                let r = e1 / e2;
                if (2.0..=8.0).contains(&r) {
                    return Some(Estimate {
                        value: d2 - e2 / 3.0,
                        error: e2.abs() + 2.0 * n2,
                        step,
                    });
                }
            }
        }
        None
    }
}

/// `base + s` and the offset it realises, `(base + s) − base`.
pub(crate) fn shift(base: f64, s: f64) -> (f64, f64) {
    let y = base + s;
    (y, y - base)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stencil_of(f: impl Fn(f64) -> f64, x: f64, h0: f64) -> Option<Estimate> {
        let mut s = Stencil::new(
            |s| {
                let (y, real) = shift(x, s);
                vec![f(y), real]
            },
            h0,
        );
        s.derivative(0, f(x).abs())
    }

    /// The extrapolated derivative of `sin` at 0.7 is `cos 0.7` within the
    /// stated error, and the stated error is small.
    #[test]
    fn smooth_derivative_within_its_bound() {
        let e = stencil_of(f64::sin, 0.7, 1e-3).expect("smooth");
        let exact = 0.7f64.cos();
        assert!((e.value - exact).abs() <= e.error, "{e:?} vs {exact}");
        // The bound is |d₂| ≈ cos(0.7) (h₀/2)²·(3/4)/6 = 2.4e-8; the
        // extrapolated value itself is far closer (its error is O(h⁴)).
        assert!(e.error < 3e-8, "{e:?}");
        assert!((e.value - exact).abs() < 1e-11, "{e:?} vs {exact}");
    }

    /// Straddling the kink of `|x|` never converges: unresolved, not a
    /// value between the two slopes.
    #[test]
    fn kink_is_unresolved() {
        assert_eq!(stencil_of(f64::abs, 1e-9, 1e-3), None);
    }

    /// A linear function converges to rounding at the first triple.
    #[test]
    fn linear_converges_to_rounding() {
        let e = stencil_of(|x| 3.0 * x - 1.0, 0.25, 1e-3).expect("linear");
        assert!((e.value - 3.0).abs() <= e.error, "{e:?}");
        assert!((e.step - 0.25e-3).abs() < 1e-15, "{e:?}");
    }
}
