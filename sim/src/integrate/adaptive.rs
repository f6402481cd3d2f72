//! Adaptive embedded Runge–Kutta pairs: tolerances, the error norm, the
//! step-size controller, dense output, and the driver shared by
//! [`Dopri5`](super::Dopri5) and [`Dop853`](super::Dop853).
//!
//! # Theory
//!
//! An embedded pair computes, from the same stages `kⱼ`, a solution
//! `y₁ = y₀ + h Σ bⱼ kⱼ` of order `p` and an error estimate `e` of order
//! `q + 1` (the difference with a lower-order solution). The error is
//! measured in the mixed relative/absolute root-mean-square norm of Hairer,
//! Nørsett & Wanner (*Solving ODEs I*, §II.4, eq. 4.11):
//!
//! ```text
//! skᵢ = atol + rtol · max(|y₀ᵢ|, |y₁ᵢ|)
//! err = √( (1/n) Σ_{i moving} (eᵢ / skᵢ)² )   (n = number of moving components)
//! ```
//!
//! The sum and the count run over the components that can move: those of
//! controlled particles (fixed, motors) are set by their controllers
//! whatever the step, and are left out ([`ErrorNorm`]), so a fixed particle
//! neither loosens the norm (by counting in `n`) nor changes the steps.
//! `HINIT`'s norms below leave them out too.
//!
//! A step is accepted when `err ≤ 1`. The next step size is
//!
//! ```text
//! h_new = h · clamp( safety · err^(−α) · err_prev^β,  min_factor, max_factor )
//! α = 1/(q + 1) − 0.75 β
//! ```
//!
//! with `err_prev` the error of the previous accepted step (floored at
//! 10⁻⁴). `β = 0` is the standard controller; `β > 0` (≤ 0.1) the PI
//! ("Lund-stabilised") controller of HNW §IV.2, which damps step-size
//! oscillations. After a rejection the step is shrunk by
//! `max(min_factor, safety · err^(−1/(q+1)))`, and the next accepted step may
//! not grow. The first step size comes from Hairer's `HINIT` (HNW §II.4):
//! an explicit Euler step estimates the second derivative, and
//! `h₀ = min(100 h_euler, (0.01 / max(‖f₀‖, ‖f′‖))^(1/p))`; the norms are the
//! RMS norm above (with `skᵢ = atol + rtol |y₀ᵢ|`), as in the step control.
//! When the `100 h_euler` cap is what binds (typically a system starting at
//! rest with a small `atol`: `h_euler = 0.01 ‖y₀‖/‖f₀‖` is then tiny), the
//! Euler probe is repeated from the capped step, up to
//! [`StepControl::initial_probes`] probes of one evaluation each (default 3;
//! 1 is `HINIT` exactly). On the oscillator scene this saves four tiny
//! start-up steps (≈ 45 evaluations) for two probes.
//!
//! A step below `max(min_step, 10 u |t|)` (`u` the unit roundoff) that still
//! fails the tolerance stops the integration with
//! [`SimError::StepSizeUnderflow`].
//!
//! # Round-off floor
//!
//! The stages are evaluated at rounded states: each component carries an
//! error of about one ulp, which the derivative amplifies (by `ks/m` for a
//! spring's velocity components) and the error estimate `e = h Σⱼ Eⱼ kⱼ`
//! passes on, linearly in `h`. Below some tolerance this noise, not the
//! method's truncation error, sets the step, and shrinking `h` only
//! crawls. Every 4,096 accepted steps (one evaluation) the driver measures
//! it: with `δfᵢ = f(y + δy)ᵢ − f(y)ᵢ` for `δy` one ulp per component (its
//! sign alternating by particle),
//!
//! ```text
//! η = √( (1/n) Σ_{i moving} (c δfᵢ / skᵢ)² ),   c = Σⱼ |Eⱼ|
//! ```
//!
//! is the error norm the rounding of the state alone adds per unit step.
//! When `h η ≥ 1` on 16 consecutive probes (65,536 steps), the rounding
//! alone fills the tolerance: the integration stops with [`SimError::StepBelowRoundoff`],
//! naming the time, the step and the component of largest `c δfᵢ / skᵢ`
//! (the role of the `h < 10 u |t|` test of Hairer's codes and scipy,
//! for a floor that comes from the state rather than the clock). The model
//! takes the rounding as coherent, so it errs on the side of stopping.
//!
//! # Dense output
//!
//! Each accepted step carries a continuous extension ([`DenseStep`]) in the
//! nested form of Hairer's `CONTD5`/`CONTD8`, with `θ = (t − t₀)/h`:
//!
//! ```text
//! u(θ) = c₀ + θ (c₁ + (1−θ) (c₂ + θ (c₃ + (1−θ) (c₄ + θ (c₅ + …)))))
//! c₀ = y₀,  c₁ = y₁ − y₀,  c₂ = h f₀ − c₁,  c₃ = c₁ − h f₁ − c₂
//! ```
//!
//! (`c₀…c₃` are the cubic Hermite interpolant; the pair adds the higher
//! coefficients). Observers of [`AdaptiveRk::solve`] sample it at any time
//! inside the step without new evaluations.
//!
//! # Memory between steps
//!
//! The controller remembers the next trial step `h`, the previous error
//! `err_prev` and whether the last attempt was rejected; all three shape
//! the next step. [`Integrator::save`] / [`Integrator::restore`] carry
//! them across a checkpoint, so a resumed run takes the same steps.
//!
//! # FSAL and the system's revision
//!
//! Both pairs are "first same as last": the derivative at the end of an
//! accepted step is the first stage of the next one. It is reused only
//! while [`ParticleSystem::revision`] equals the revision recorded when the
//! integrator committed its last step; any change to the system from outside
//! (a collision response, a moved mouse spring) costs one fresh evaluation.

use std::fmt;
use std::marker::PhantomData;
use std::ops::ControlFlow;

use super::{check_dt, Integrator};
use crate::{ParticleSystem, SimError};

/// Relative and absolute tolerances of an adaptive method.
///
/// Component `i` of a step is accepted when its estimated local error is
/// below `atol + rtol · |yᵢ|` (in the RMS sense of the module docs). The
/// state mixes positions (m) and velocities (m/s); `atol` applies to both.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerances {
    rtol: f64,
    atol: f64,
}

impl Tolerances {
    /// Tolerances `rtol` (dimensionless) and `atol` (state units), each
    /// finite and `≥ 0`, not both zero.
    pub fn new(rtol: f64, atol: f64) -> Result<Self, SimError> {
        crate::error::check_non_negative("tolerances", "rtol", rtol)?;
        crate::error::check_non_negative("tolerances", "atol", atol)?;
        if rtol == 0.0 && atol == 0.0 {
            return Err(SimError::InvalidParameter {
                owner: "tolerances",
                parameter: "rtol + atol",
                expected: "> 0 (rtol and atol cannot both be zero)",
                value: 0.0,
            });
        }
        Ok(Self { rtol, atol })
    }

    /// The defaults of the adaptive methods: `rtol = 10⁻⁶`, `atol = 10⁻⁹`
    /// (the scene files' `atol = rtol · 10⁻³`).
    pub const DEFAULT: Self = Self {
        rtol: 1e-6,
        atol: 1e-9,
    };

    /// The relative tolerance.
    pub fn rtol(&self) -> f64 {
        self.rtol
    }

    /// The absolute tolerance.
    pub fn atol(&self) -> f64 {
        self.atol
    }

    /// The error scale `skᵢ = atol + rtol · max(|y₀ᵢ|, |y₁ᵢ|)`.
    #[inline]
    pub fn scale(&self, y0: f64, y1: f64) -> f64 {
        self.atol + self.rtol * y0.abs().max(y1.abs())
    }

    /// The RMS error norm `√((1/n) Σ (eᵢ/skᵢ)²)` of an error vector `e`
    /// between states `y0` and `y1` (0 for an empty state).
    pub fn error_norm(&self, e: &[f64], y0: &[f64], y1: &[f64]) -> f64 {
        rms(e
            .iter()
            .zip(y0)
            .zip(y1)
            .map(|((e, a), b)| e / self.scale(*a, *b)))
    }
}

impl Default for Tolerances {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The root mean square of the scaled components (0 when there are none).
#[inline]
pub(crate) fn rms(scaled: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = scaled.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt()
    }
}

/// The error norm of a step: the tolerances and which components take
/// part. Components of controlled particles cannot move (their state is
/// the controller's, whatever the step), so they are left out of the sum
/// and of the count `n` of the RMS norm (module docs).
#[derive(Clone, Copy, Debug)]
pub struct ErrorNorm<'a> {
    /// The tolerances.
    pub tol: &'a Tolerances,
    /// `moving[i]`: whether component `i` takes part.
    pub moving: &'a [bool],
    /// The number of components that take part.
    pub count: usize,
}

impl ErrorNorm<'_> {
    /// `eᵢ / skᵢ` for a moving component, 0 for one left out.
    #[inline(always)]
    pub fn scaled(&self, i: usize, e: f64, y0: f64, y1: f64) -> f64 {
        if self.moving[i] {
            e / self.tol.scale(y0, y1)
        } else {
            0.0
        }
    }

    /// `√(sum / n)` over the moving components (0 when there are none).
    #[inline]
    pub fn root_mean(&self, sum: f64) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            (sum / self.count as f64).sqrt()
        }
    }
}

/// Parameters of the step-size controller (see the module docs).
///
/// Each method has its own defaults, Hairer's: [`Dopri5`](super::Dopri5)
/// uses `safety 0.9, factors [0.2, 10], β = 0.04` (dopri5.f) and
/// [`Dop853`](super::Dop853) `safety 0.9, factors [0.333, 6], β = 0`
/// (dop853.f).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepControl {
    /// Safety factor on the predicted step, in `(0, 1)`.
    pub safety: f64,
    /// Smallest ratio `h_new/h`, in `(0, 1]`.
    pub min_factor: f64,
    /// Largest ratio `h_new/h`, `≥ 1`.
    pub max_factor: f64,
    /// The PI exponent `β` on the previous error, in `[0, 0.2]`; 0 is the
    /// standard controller.
    pub beta: f64,
    /// Largest step (s); `f64::INFINITY` for none.
    pub max_step: f64,
    /// Smallest step (s) before [`SimError::StepSizeUnderflow`]; the
    /// roundoff floor `10 u |t|` applies in any case.
    pub min_step: f64,
    /// Explicit Euler probes of the initial step selection, `≥ 1`: 1 is
    /// Hairer's `HINIT` exactly; each further probe (one evaluation,
    /// taken only while `HINIT`'s `h ≤ 100 h_euler` cap binds) repeats it
    /// from the larger step. Default 3.
    pub initial_probes: u32,
}

impl StepControl {
    /// Check every parameter is in its domain.
    pub fn validate(&self) -> Result<(), SimError> {
        let checks: [(&'static str, f64, bool, &'static str); 7] = [
            (
                "safety",
                self.safety,
                self.safety > 0.0 && self.safety < 1.0,
                "in (0, 1)",
            ),
            (
                "min_factor",
                self.min_factor,
                self.min_factor > 0.0 && self.min_factor <= 1.0,
                "in (0, 1]",
            ),
            ("max_factor", self.max_factor, self.max_factor >= 1.0, "≥ 1"),
            (
                "beta",
                self.beta,
                (0.0..=0.2).contains(&self.beta),
                "in [0, 0.2]",
            ),
            ("max_step", self.max_step, self.max_step > 0.0, "> 0"),
            (
                "min_step",
                self.min_step,
                self.min_step.is_finite() && self.min_step >= 0.0,
                "finite and ≥ 0",
            ),
            (
                "initial_probes",
                f64::from(self.initial_probes),
                self.initial_probes >= 1,
                "≥ 1",
            ),
        ];
        for (parameter, value, ok, expected) in checks {
            if !ok || value.is_nan() {
                return Err(SimError::InvalidParameter {
                    owner: "step control",
                    parameter,
                    expected,
                    value,
                });
            }
        }
        Ok(())
    }
}

/// Counts of adaptive steps (the evaluations are counted by the system,
/// [`ParticleSystem::evaluations`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepStats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected attempts (error above tolerance).
    pub rejected: u64,
}

/// The continuous extension of one accepted step on `[t0, t1]`: a
/// polynomial in `θ = (t − t0)/(t1 − t0)` per phase-space component, in the
/// nested form of the module docs.
#[derive(Clone, Default, PartialEq)]
pub struct DenseStep {
    t0: f64,
    t1: f64,
    dims: usize,
    order: u32,
    /// `terms` blocks of `dims` numbers: `coeffs[j·dims + i]` is `cⱼ` of component `i`.
    coeffs: Vec<f64>,
}

impl fmt::Debug for DenseStep {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("DenseStep")
            .field("t0", &self.t0)
            .field("t1", &self.t1)
            .field("dims", &self.dims)
            .field("order", &self.order)
            .finish_non_exhaustive()
    }
}

impl DenseStep {
    /// Start of the step (s).
    pub fn t0(&self) -> f64 {
        self.t0
    }

    /// End of the step (s).
    pub fn t1(&self) -> f64 {
        self.t1
    }

    /// Whether `t` lies in `[t0, t1]`.
    pub fn contains(&self, t: f64) -> bool {
        self.t0 <= t && t <= self.t1
    }

    /// Order of the interpolant (its error is `O(h^(order+1))` inside the step).
    pub fn order(&self) -> u32 {
        self.order
    }

    /// Length of the state it interpolates (6 per particle).
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// The state at the step's start, `y(t0)`.
    pub fn start(&self) -> &[f64] {
        &self.coeffs[..self.dims]
    }

    fn terms(&self) -> usize {
        self.coeffs.len().checked_div(self.dims).unwrap_or(0)
    }

    fn theta(&self, t: f64) -> f64 {
        let h = self.t1 - self.t0;
        if h > 0.0 {
            (t - self.t0) / h
        } else {
            0.0
        }
    }

    /// Interpolated state at time `t` into `out` (length [`dims`](Self::dims)).
    /// Accurate inside `[t0, t1]`; outside it extrapolates. Allocates nothing.
    pub fn eval(&self, t: f64, out: &mut [f64]) -> Result<(), SimError> {
        if out.len() != self.dims {
            return Err(SimError::StateLength {
                expected: self.dims,
                found: out.len(),
            });
        }
        let theta = self.theta(t);
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.nested(theta, i);
        }
        Ok(())
    }

    /// One interpolated component `yᵢ(t)`; `None` if `i ≥ dims`. For
    /// particle `p`, position `x, y, z` are components `6p..6p+3` and the
    /// velocity `6p+3..6p+6`.
    pub fn component(&self, i: usize, t: f64) -> Option<f64> {
        (i < self.dims).then(|| self.nested(self.theta(t), i))
    }

    #[inline]
    fn nested(&self, theta: f64, i: usize) -> f64 {
        let n = self.dims;
        let m = self.terms();
        let mut u = self.coeffs[(m - 1) * n + i];
        for j in (0..m - 1).rev() {
            let w = if j % 2 == 0 { theta } else { 1.0 - theta };
            u = self.coeffs[j * n + i] + w * u;
        }
        u
    }

    /// A dense step from its parts (for the tableau tests).
    #[cfg(test)]
    pub(crate) fn from_parts(t0: f64, t1: f64, dims: usize, order: u32, coeffs: Vec<f64>) -> Self {
        Self {
            t0,
            t1,
            dims,
            order,
            coeffs,
        }
    }

    /// Size for `dims` components and `terms` coefficients (reallocates only
    /// on a change of size).
    fn resize(&mut self, dims: usize, terms: usize, order: u32) {
        self.dims = dims;
        self.order = order;
        self.coeffs.resize(dims * terms, 0.0);
    }
}

/// The stage kernel of an embedded pair, which [`AdaptiveRk`] drives. Only
/// the pairs of this crate implement it (it is sealed).
pub trait EmbeddedPair: sealed::Sealed + Clone + fmt::Debug + Default + Send + 'static {
    /// The name [`by_name`](super::by_name) accepts.
    const NAME: &'static str;
    /// Order `p` of the propagated solution.
    const ORDER: u32;
    /// Order `q` of the error estimate; the controller exponent is `1/(q+1)`.
    const ERROR_ORDER: u32;
    /// Order of the dense output.
    const DENSE_ORDER: u32;
    /// Number of dense-output coefficient vectors.
    const DENSE_TERMS: usize;
    /// Number of stage buffers.
    const STAGES: usize;
    /// Index of the stage holding `f(t + h, y₁)` after [`finish`](Self::finish).
    const FSAL: usize;

    /// The method's default controller parameters.
    fn default_control() -> StepControl;

    /// One trial step of size `h` from `(t, y)` with `k[0] = f(t, y)`:
    /// fills the stages, writes `y₁` into `y1`, and returns the error norm
    /// (0 when `estimate` is false).
    #[allow(clippy::too_many_arguments)] // the kernel's work buffers, passed apart for the borrow checker
    fn attempt(
        sys: &mut ParticleSystem,
        t: f64,
        h: f64,
        y: &[f64],
        k: &mut [Vec<f64>],
        y1: &mut [f64],
        tmp: &mut [f64],
        norm: &ErrorNorm<'_>,
        estimate: bool,
    ) -> Result<f64, SimError>;

    /// `Σⱼ |Eⱼ|`, the weights of the stages in the error estimate
    /// `e = h Σⱼ Eⱼ kⱼ`: the factor by which rounding in the stage
    /// derivatives reaches the estimate (module docs, "Round-off floor").
    fn noise_weight() -> f64;

    /// After acceptance: make sure `k[FSAL] = f(t + h, y₁)`.
    fn finish(
        sys: &mut ParticleSystem,
        t: f64,
        h: f64,
        y1: &[f64],
        k: &mut [Vec<f64>],
    ) -> Result<(), SimError>;

    /// Dense-output coefficients of the accepted step (`DENSE_TERMS` blocks
    /// of `y.len()` numbers), evaluating extra stages if the pair needs them.
    #[allow(clippy::too_many_arguments)] // as for `attempt`
    fn dense(
        sys: &mut ParticleSystem,
        t: f64,
        h: f64,
        y: &[f64],
        y1: &[f64],
        k: &mut [Vec<f64>],
        tmp: &mut [f64],
        coeffs: &mut [f64],
    ) -> Result<(), SimError>;
}

pub(crate) mod sealed {
    /// Keeps [`EmbeddedPair`](super::EmbeddedPair) implemented only here.
    pub trait Sealed {}
}

/// `out = y + h Σⱼ aⱼ kⱼ`, skipping zero coefficients.
#[inline]
pub(crate) fn combine(out: &mut [f64], y: &[f64], h: f64, a: &[f64], k: &[Vec<f64>]) {
    let par = super::flat_par(out.len());
    crate::parallel::for_chunks(par, [out], super::FLAT_BLOCK, &|base, [out]| {
        let r = base..base + out.len();
        out.copy_from_slice(&y[r.clone()]);
        for (aj, kj) in a.iter().zip(k) {
            if *aj != 0.0 {
                let s = h * aj;
                for (o, kv) in out.iter_mut().zip(&kj[r.clone()]) {
                    *o += s * kv;
                }
            }
        }
    });
}

/// Stage `i` of an explicit tableau: `k[i] = f(t + cᵢh, y + h Σ_{j<i} aᵢⱼ kⱼ)`.
#[allow(clippy::too_many_arguments)] // one stage's inputs; a struct would only rename them
#[inline]
pub(crate) fn stage(
    sys: &mut ParticleSystem,
    t: f64,
    h: f64,
    c: f64,
    a: &[f64],
    y: &[f64],
    k: &mut [Vec<f64>],
    i: usize,
    tmp: &mut [f64],
) -> Result<(), SimError> {
    let (done, rest) = k.split_at_mut(i);
    combine(tmp, y, h, &a[..i], done);
    sys.derivative_at(t + c * h, tmp, &mut rest[0])
}

/// The first four dense coefficients (the cubic Hermite part):
/// `c₀ = y₀, c₁ = y₁ − y₀, c₂ = h f₀ − c₁, c₃ = c₁ − h f₁ − c₂`.
pub(crate) fn hermite_terms(
    coeffs: &mut [f64],
    y0: &[f64],
    y1: &[f64],
    f0: &[f64],
    f1: &[f64],
    h: f64,
) {
    let n = y0.len();
    let (c0, rest) = coeffs.split_at_mut(n);
    let (c1, rest) = rest.split_at_mut(n);
    let (c2, rest) = rest.split_at_mut(n);
    let c3 = &mut rest[..n];
    for i in 0..n {
        let diff = y1[i] - y0[i];
        let bspl = h * f0[i] - diff;
        c0[i] = y0[i];
        c1[i] = diff;
        c2[i] = bspl;
        c3[i] = diff - h * f1[i] - bspl;
    }
}

/// Hairer's `HINIT`: a first step size for a method of order `order`, from
/// `f0 = f(t, y)` and explicit Euler probes (one evaluation each, into `f1`).
/// With `probes = 1` this is `HINIT` as in dop853.f; with more, the probe is
/// repeated from the new trial step while `HINIT`'s `100 h` cap is what
/// limits it, so that a tiny first guess (a system starting at rest with a
/// small `atol`) does not cost several tiny steps.
#[allow(clippy::too_many_arguments)] // HINIT's inputs and two scratch vectors
fn initial_step(
    sys: &mut ParticleSystem,
    t: f64,
    y: &[f64],
    f0: &[f64],
    y1: &mut [f64],
    f1: &mut [f64],
    norm: &ErrorNorm<'_>,
    order: u32,
    h_max: f64,
    probes: u32,
) -> Result<f64, SimError> {
    let tol = norm.tol;
    let sk = |yi: f64| tol.atol + tol.rtol * yi.abs();
    let moving = |i: &usize| norm.moving[*i];
    let masked = |v: &dyn Fn(usize) -> f64| {
        norm.root_mean((0..y.len()).filter(moving).map(|i| v(i) * v(i)).sum())
    };
    let dnf = masked(&|i| f0[i] / sk(y[i]));
    let dny = masked(&|i| y[i] / sk(y[i]));
    let mut h = if dnf <= 1e-5 || dny <= 1e-5 {
        1e-6
    } else {
        0.01 * dny / dnf
    };
    h = h.min(h_max);
    for probe in 1..=probes.max(1) {
        for i in 0..y.len() {
            y1[i] = y[i] + h * f0[i];
        }
        sys.derivative_at(t + h, y1, f1)?;
        let der2 = masked(&|i| (f1[i] - f0[i]) / sk(y[i])) / h;
        let der12 = der2.abs().max(dnf);
        let h1 = if der12 <= 1e-15 {
            (h * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(1.0 / f64::from(order))
        };
        let next = (100.0 * h).min(h1).min(h_max);
        if next < 100.0 * h || probe == probes.max(1) {
            return Ok(next);
        }
        h = next;
    }
    unreachable!("the last probe returns")
}

/// Accepted steps between two round-off probes (one evaluation each).
const PROBE_EVERY: u32 = 4096;
/// Consecutive probes with `h η ≥ 1` before the driver stops (module docs,
/// "Round-off floor"): the truss bridge at `rtol = 10⁻¹²` shows `h η ≈ 4.7`
/// on one probe and still meets its tolerance (checked against RK4 with
/// Richardson extrapolation), so one probe is no proof.
const NOISY_PROBES: u32 = 16;

/// An adaptive embedded Runge–Kutta integrator (the driver of the pair `P`).
///
/// Use it through its aliases [`Dopri5`](super::Dopri5) and
/// [`Dop853`](super::Dop853). Three ways to advance:
///
/// - [`Integrator::step`]`(sys, dt)` reaches exactly `t + dt` with as many
///   internal steps as the tolerance needs, the last one clipped; the
///   step-size estimate is kept across calls. The system is committed once,
///   at the end, so a failure leaves it where it was.
/// - [`solve`](Self::solve)`(sys, t_end, observer)` integrates to `t_end`
///   at the method's own pace and hands every accepted step's
///   [`DenseStep`] to the observer (sample it at any times: no extra
///   evaluations beyond the pair's dense-output stages).
/// - [`try_step`](Self::try_step)`(sys, t_max)` takes one accepted step and
///   returns its dense output, for event location (collisions).
///
/// Nothing is allocated per step once the buffers have the system's size.
#[derive(Clone, Debug)]
pub struct AdaptiveRk<P: EmbeddedPair> {
    tol: Tolerances,
    control: StepControl,
    /// Constant step size (no error control) when set.
    fixed: Option<f64>,
    /// Step-size estimate for the next step.
    h: Option<f64>,
    /// Error of the last accepted step (PI control), floored at 10⁻⁴.
    err_prev: f64,
    rejected_last: bool,
    stats: StepStats,
    /// The integrator's copy of the state, its time, and the stages
    /// (`k[0] = f(t, y)` between steps).
    t: f64,
    y: Vec<f64>,
    y1: Vec<f64>,
    tmp: Vec<f64>,
    k: Vec<Vec<f64>>,
    /// The system revision at which `y`, `t` and `k[0]` match the committed
    /// state; `None` when they may not.
    synced: Option<u64>,
    dense: DenseStep,
    /// Buffer of [`sample`](Self::sample)'s interpolated states.
    sample: Vec<f64>,
    /// Which components take part in the error norm (not those of
    /// controlled particles), and how many; set with `y`.
    moving: Vec<bool>,
    n_moving: usize,
    /// Accepted steps since the last round-off probe.
    since_probe: u32,
    noisy_probes: u32,
    pair: PhantomData<P>,
}

impl<P: EmbeddedPair> Default for AdaptiveRk<P> {
    fn default() -> Self {
        Self::new()
    }
}

impl<P: EmbeddedPair> AdaptiveRk<P> {
    /// With the default tolerances [`Tolerances::DEFAULT`] and the method's
    /// default controller.
    pub fn new() -> Self {
        Self {
            tol: Tolerances::DEFAULT,
            control: P::default_control(),
            fixed: None,
            h: None,
            err_prev: 1e-4,
            rejected_last: false,
            stats: StepStats::default(),
            t: 0.0,
            y: Vec::new(),
            y1: Vec::new(),
            tmp: Vec::new(),
            k: Vec::new(),
            synced: None,
            dense: DenseStep::default(),
            sample: Vec::new(),
            moving: Vec::new(),
            n_moving: 0,
            since_probe: 0,
            noisy_probes: 0,
            pair: PhantomData,
        }
    }

    /// With relative tolerance `rtol` and absolute tolerance `atol` (see
    /// [`Tolerances::new`] for their domain).
    pub fn with_tolerances(rtol: f64, atol: f64) -> Result<Self, SimError> {
        let mut s = Self::new();
        s.tol = Tolerances::new(rtol, atol)?;
        Ok(s)
    }

    /// Fixed-step mode: every step has size `h` (s) with no error control
    /// (for measuring the method's order). [`Integrator::step`]`(dt)` takes
    /// `⌈dt/h⌉` equal steps; [`solve`](Self::solve) and
    /// [`try_step`](Self::try_step) take steps of `h`, the last one clipped.
    pub fn fixed_step(h: f64) -> Result<Self, SimError> {
        check_dt(h)?;
        let mut s = Self::new();
        s.fixed = Some(h);
        Ok(s)
    }

    /// Replace the controller parameters (checked).
    pub fn with_control(mut self, control: StepControl) -> Result<Self, SimError> {
        control.validate()?;
        self.control = control;
        Ok(self)
    }

    /// The tolerances.
    pub fn tolerances(&self) -> Tolerances {
        self.tol
    }

    /// The controller parameters.
    pub fn control(&self) -> StepControl {
        self.control
    }

    /// Accepted and rejected step counts since creation or
    /// [`reset_stats`](Self::reset_stats).
    pub fn stats(&self) -> StepStats {
        self.stats
    }

    /// Reset the step counts.
    pub fn reset_stats(&mut self) {
        self.stats = StepStats::default();
    }

    /// The step size the next adaptive step will try (`None` before the
    /// first step, when it is chosen by Hairer's `HINIT`).
    pub fn step_size(&self) -> Option<f64> {
        self.fixed.or(self.h)
    }

    /// Whether the next step would reuse the last step's final derivative
    /// as its first stage (FSAL): `sys` is unchanged since the last commit.
    pub fn reuses_derivative(&self, sys: &ParticleSystem) -> bool {
        self.synced == Some(sys.revision())
    }

    /// Set the next step's trial size (s), skipping `HINIT`.
    pub fn set_step_size(&mut self, h: f64) -> Result<(), SimError> {
        check_dt(h)?;
        self.h = Some(h);
        Ok(())
    }

    /// The dense output of the last accepted step taken by
    /// [`solve`](Self::solve) or [`try_step`](Self::try_step).
    pub fn last_dense(&self) -> &DenseStep {
        &self.dense
    }

    /// Integrate to `t_end` (s), committing every accepted step to `sys`
    /// and passing its dense output to `observer`; the observer stops the
    /// integration early by returning [`ControlFlow::Break`]. Steps are
    /// chosen by the tolerance only (the last one clipped to `t_end`), never
    /// to hit output times.
    ///
    /// On error the system is at the last accepted step, which the
    /// observer has seen.
    pub fn solve<F>(
        &mut self,
        sys: &mut ParticleSystem,
        t_end: f64,
        mut observer: F,
    ) -> Result<(), SimError>
    where
        F: FnMut(&DenseStep) -> ControlFlow<()>,
    {
        crate::error::check_finite(P::NAME, "t_end", t_end)?;
        if t_end <= sys.time() {
            return if t_end == sys.time() {
                Ok(())
            } else {
                Err(SimError::InvalidStep {
                    dt: t_end - sys.time(),
                })
            };
        }
        self.sync(sys, t_end)?;
        loop {
            let reached = self.advance(sys, t_end, |_, _| true)?;
            self.commit(sys)?;
            if observer(&self.dense).is_break() || reached {
                return Ok(());
            }
        }
    }

    /// Integrate to the last of `times` (s; sorted, none before the
    /// current time) and hand each sample to `out(k, t_k, y(t_k))`, read
    /// from the dense output (scipy's `t_eval`). Steps are chosen by the
    /// tolerance only; a step's dense-output stages are computed only when
    /// a sample time falls inside it. `out` stops early by returning
    /// [`ControlFlow::Break`]. Every accepted step is committed.
    pub fn sample<F>(
        &mut self,
        sys: &mut ParticleSystem,
        times: &[f64],
        mut out: F,
    ) -> Result<(), SimError>
    where
        F: FnMut(usize, f64, &[f64]) -> ControlFlow<()>,
    {
        let mut prev = sys.time();
        for &t in times {
            if !(t.is_finite() && t >= prev) {
                return Err(SimError::InvalidParameter {
                    owner: P::NAME,
                    parameter: "sample time",
                    expected: "finite, sorted, not before the current time",
                    value: t,
                });
            }
            prev = t;
        }
        let Some(&t_end) = times.last() else {
            return Ok(());
        };
        self.sync(sys, t_end)?;
        let mut buf = std::mem::take(&mut self.sample);
        buf.resize(self.y.len(), 0.0);
        let result = self.sample_into(sys, times, &mut buf, &mut out);
        self.sample = buf;
        result
    }

    fn sample_into(
        &mut self,
        sys: &mut ParticleSystem,
        times: &[f64],
        buf: &mut [f64],
        out: &mut impl FnMut(usize, f64, &[f64]) -> ControlFlow<()>,
    ) -> Result<(), SimError> {
        let mut next = 0;
        while next < times.len() && times[next] <= self.t {
            if out(next, times[next], &self.y).is_break() {
                return Ok(());
            }
            next += 1;
        }
        let t_end = times[times.len() - 1];
        while next < times.len() {
            let first = times[next];
            self.advance(sys, t_end, |_, t1| first <= t1)?;
            self.commit(sys)?;
            while next < times.len() && times[next] <= self.t {
                self.dense.eval(times[next], buf)?;
                if out(next, times[next], buf).is_break() {
                    return Ok(());
                }
                next += 1;
            }
        }
        Ok(())
    }

    /// Take one accepted step from the committed state, ending at most at
    /// `t_max` (s; `f64::INFINITY` for no limit, and exactly at `t_max` when
    /// the step would reach it), commit it, and return its dense output.
    pub fn try_step(
        &mut self,
        sys: &mut ParticleSystem,
        t_max: f64,
    ) -> Result<&DenseStep, SimError> {
        if t_max.is_nan() || t_max <= sys.time() {
            return Err(SimError::InvalidStep {
                dt: t_max - sys.time(),
            });
        }
        self.sync(sys, t_max)?;
        self.advance(sys, t_max, |_, _| true)?;
        self.commit(sys)?;
        Ok(&self.dense)
    }

    /// Bring `y`, `t`, `k[0]` (and the first step size) in line with the
    /// committed state, unless they already are.
    fn sync(&mut self, sys: &mut ParticleSystem, t_stop: f64) -> Result<(), SimError> {
        let n = sys.dims();
        if self.y.len() != n || self.k.len() != P::STAGES {
            if !self.k.is_empty() {
                // The system changed size: the old estimate means nothing.
                self.h = None;
            }
            self.y = vec![0.0; n];
            self.y1 = vec![0.0; n];
            self.tmp = vec![0.0; n];
            self.k = vec![vec![0.0; n]; P::STAGES];
            self.synced = None;
        }
        self.dense.resize(n, P::DENSE_TERMS, P::DENSE_ORDER);
        if self.synced != Some(sys.revision()) || !self.matches(sys)? {
            sys.get_state(&mut self.y)?;
            self.t = sys.time();
            self.moving.clear();
            self.moving
                .extend((0..n).map(|i| !sys.is_controlled(i / 6)));
            self.n_moving = self.moving.iter().filter(|m| **m).count();
            sys.derivative_at(self.t, &self.y, &mut self.k[0])?;
            self.synced = Some(sys.revision());
        }
        if self.h.is_none() && self.fixed.is_none() {
            let span = t_stop - self.t;
            let h_max = if span > 0.0 {
                self.control.max_step.min(span)
            } else {
                self.control.max_step
            };
            let (k0, rest) = self.k.split_at_mut(1);
            let norm = ErrorNorm {
                tol: &self.tol,
                moving: &self.moving,
                count: self.n_moving,
            };
            let h = initial_step(
                sys,
                self.t,
                &self.y,
                &k0[0],
                &mut self.y1,
                &mut rest[0],
                &norm,
                P::ORDER,
                h_max,
                self.control.initial_probes,
            )?;
            self.h = Some(h);
        }
        Ok(())
    }

    /// Whether the committed state is our `y` at our `t` (so that a revision
    /// number that happens to match on another system is not trusted).
    fn matches(&mut self, sys: &ParticleSystem) -> Result<bool, SimError> {
        sys.get_state(&mut self.tmp)?;
        Ok(sys.time() == self.t && self.tmp == self.y)
    }

    /// Commit `y` at `t`, then re-read the state (controlled particles take
    /// their prescribed values) and record the revision for FSAL reuse.
    fn commit(&mut self, sys: &mut ParticleSystem) -> Result<(), SimError> {
        self.synced = None;
        sys.commit_state(&self.y, self.t, P::NAME)?;
        sys.get_state(&mut self.y)?;
        self.synced = Some(sys.revision());
        Ok(())
    }

    /// One accepted step from `(t, y)` toward `t_stop`, without committing.
    /// Returns whether it reached `t_stop`.
    ///
    /// `wants_dense(t0, t1)` says whether the accepted step on `[t0, t1]`
    /// needs its dense output (DOP853 pays 3 evaluations for it).
    fn advance(
        &mut self,
        sys: &mut ParticleSystem,
        t_stop: f64,
        wants_dense: impl Fn(f64, f64) -> bool,
    ) -> Result<bool, SimError> {
        // From here on `y` runs ahead of the committed state.
        self.synced = None;
        let tiny = 4.0 * f64::EPSILON * self.t.abs().max(t_stop.abs());
        if t_stop.is_finite() && t_stop - self.t <= tiny {
            // Nothing left to integrate: a constant "step" of zero length.
            self.t = t_stop;
            if wants_dense(t_stop, t_stop) {
                let n = self.y.len();
                self.dense.coeffs.fill(0.0);
                self.dense.coeffs[..n].copy_from_slice(&self.y);
                self.dense.t0 = t_stop;
                self.dense.t1 = t_stop;
            }
            return Ok(true);
        }
        let q1 = f64::from(P::ERROR_ORDER + 1);
        loop {
            let h_est = self
                .fixed
                .or(self.h)
                .expect("sync chooses the first step size")
                .min(self.control.max_step);
            let clipped = self.t + 1.01 * h_est >= t_stop;
            let h = if clipped { t_stop - self.t } else { h_est };
            if self.fixed.is_none()
                && (h < self.control.min_step || 0.1 * h <= f64::EPSILON * self.t.abs())
                && !clipped
            {
                return Err(SimError::StepSizeUnderflow {
                    integrator: P::NAME,
                    time: self.t,
                    h,
                });
            }
            let norm = ErrorNorm {
                tol: &self.tol,
                moving: &self.moving,
                count: self.n_moving,
            };
            let err = P::attempt(
                sys,
                self.t,
                h,
                &self.y,
                &mut self.k,
                &mut self.y1,
                &mut self.tmp,
                &norm,
                self.fixed.is_none(),
            )?;
            if err <= 1.0 || self.fixed.is_some() {
                P::finish(sys, self.t, h, &self.y1, &mut self.k)?;
                let t1 = if clipped { t_stop } else { self.t + h };
                if wants_dense(self.t, t1) {
                    P::dense(
                        sys,
                        self.t,
                        h,
                        &self.y,
                        &self.y1,
                        &mut self.k,
                        &mut self.tmp,
                        &mut self.dense.coeffs,
                    )?;
                    self.dense.t0 = self.t;
                    self.dense.t1 = t1;
                }
                if self.fixed.is_none() {
                    self.h = Some(self.next_step(h, h_est, clipped, err, q1));
                    self.err_prev = err.max(1e-4);
                }
                self.rejected_last = false;
                self.stats.accepted += 1;
                let t0 = self.t;
                std::mem::swap(&mut self.y, &mut self.y1);
                self.k.swap(0, P::FSAL);
                self.t = t1;
                if self.fixed.is_none() {
                    self.since_probe += 1;
                    if self.since_probe >= PROBE_EVERY && !clipped {
                        self.since_probe = 0;
                        self.check_roundoff(sys, t0, h)?;
                    }
                }
                return Ok(clipped);
            }
            // Rejected: shrink (a non-finite error shrinks by the most allowed).
            let c = &self.control;
            let shrink = if err.is_finite() {
                (c.safety * err.powf(-1.0 / q1)).max(c.min_factor)
            } else {
                c.min_factor
            };
            let h_new = h * shrink;
            self.h = Some(h_new);
            self.rejected_last = true;
            self.stats.rejected += 1;
            if h_new < self.control.min_step || 0.1 * h_new <= f64::EPSILON * self.t.abs() {
                return Err(SimError::StepSizeUnderflow {
                    integrator: P::NAME,
                    time: self.t,
                    h: h_new,
                });
            }
        }
    }

    /// The round-off probe (module docs, "Round-off floor"), after an
    /// accepted step of size `h` from `t0` to `self.t`: with `k[0] = f(y)`,
    /// evaluate `f` at `y` moved by one ulp per component (alternating
    /// sign by particle) into `k[1]` (a stage buffer, free between steps),
    /// and refuse to go on when `h η ≥ 1`.
    fn check_roundoff(
        &mut self,
        sys: &mut ParticleSystem,
        t0: f64,
        h: f64,
    ) -> Result<(), SimError> {
        for (i, (out, y)) in self.tmp.iter_mut().zip(&self.y).enumerate() {
            *out = if (i / 6) % 2 == 0 {
                y.next_up()
            } else {
                y.next_down()
            };
        }
        let (k0, rest) = self.k.split_at_mut(1);
        sys.derivative_at(self.t, &self.tmp, &mut rest[0])?;
        let c = P::noise_weight();
        let (mut sum, mut worst, mut component) = (0.0, 0.0, 0);
        for i in 0..self.y.len() {
            if !self.moving[i] {
                continue;
            }
            let r = c * (rest[0][i] - k0[0][i]).abs() / self.tol.scale(self.y[i], self.y[i]);
            sum += r * r;
            if r > worst {
                (worst, component) = (r, i);
            }
        }
        let eta = if self.n_moving == 0 {
            0.0
        } else {
            (sum / self.n_moving as f64).sqrt()
        };
        if h * eta < 1.0 {
            self.noisy_probes = 0;
            return Ok(());
        }
        self.noisy_probes += 1;
        if self.noisy_probes >= NOISY_PROBES {
            return Err(SimError::StepBelowRoundoff {
                integrator: P::NAME,
                time: t0,
                h,
                component,
            });
        }
        Ok(())
    }

    /// The step size after an accepted step of size `h` with error `err`.
    /// A step clipped to an end time keeps the estimate `h_est` it was
    /// clipped from, unless its own error asks for a smaller step (a tiny
    /// clipped step's error estimate is mostly rounding: it says nothing
    /// about the step it was clipped from).
    fn next_step(&self, h: f64, h_est: f64, clipped: bool, err: f64, q1: f64) -> f64 {
        let c = &self.control;
        let alpha = 1.0 / q1 - 0.75 * c.beta;
        let raw = if err > 0.0 {
            c.safety * err.powf(-alpha) * self.err_prev.powf(c.beta)
        } else {
            f64::INFINITY
        };
        let mut h_new = h * raw.clamp(c.min_factor, c.max_factor);
        if clipped && raw >= 1.0 {
            // The clipped step could have been longer: keep the estimate.
            h_new = h_new.max(h_est);
        }
        if self.rejected_last {
            h_new = h_new.min(h.max(if clipped { h_est } else { h }));
        }
        h_new.min(c.max_step)
    }
}

impl<P: EmbeddedPair> Integrator for AdaptiveRk<P> {
    fn name(&self) -> &'static str {
        P::NAME
    }

    fn order(&self) -> u32 {
        P::ORDER
    }

    fn step(&mut self, sys: &mut ParticleSystem, dt: f64) -> Result<(), SimError> {
        check_dt(dt)?;
        let t0 = sys.time();
        let t_end = t0 + dt;
        // One entry into the thread pool for all the stages of all the
        // steps taken.
        sys.with_threads(|sys, _| -> Result<(), SimError> {
            self.sync(sys, t_end)?;
            match self.fixed {
                Some(h) => {
                    let n = (dt / h * (1.0 - 1e-12)).ceil().max(1.0) as u64;
                    for i in 1..=n {
                        let t_i = if i == n {
                            t_end
                        } else {
                            t0 + dt * (i as f64 / n as f64)
                        };
                        self.advance(sys, t_i, |_, _| false)?;
                    }
                }
                None => while !self.advance(sys, t_end, |_, _| false)? {},
            }
            Ok(())
        })?;
        self.commit(sys)
    }

    /// The controller's memory: `[h, err_prev, rejected_last]` — the next
    /// trial step (NaN before the first step), the previous accepted
    /// error of the PI controller, and whether the last attempt was
    /// rejected (1) or not (0). The FSAL derivative is not saved: it is
    /// re-evaluated at the committed state, to the same bits.
    fn save(&self, _sys: &ParticleSystem) -> Vec<f64> {
        vec![
            self.h.unwrap_or(f64::NAN),
            self.err_prev,
            f64::from(u8::from(self.rejected_last)),
        ]
    }

    fn restore(&mut self, _sys: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        let bad = || SimError::IntegratorMemory {
            integrator: P::NAME,
            expected: "3 numbers (next step, previous error, last rejected) or none",
            found: saved.len(),
        };
        if saved.is_empty() {
            (self.h, self.err_prev, self.rejected_last) = (None, 1e-4, false);
            return Ok(());
        }
        let &[h, err_prev, rejected] = saved else {
            return Err(bad());
        };
        let h_ok = h.is_nan() || (h.is_finite() && h > 0.0);
        let err_ok = err_prev.is_finite() && err_prev > 0.0;
        let flag_ok = rejected == 0.0 || rejected == 1.0;
        if !(h_ok && err_ok && flag_ok) {
            return Err(bad());
        }
        self.h = (!h.is_nan()).then_some(h);
        self.err_prev = err_prev;
        self.rejected_last = rejected == 1.0;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::{Dop853, Dopri5};
    use super::*;
    use crate::scenes::oscillator::Oscillator;
    use crate::Vec3;

    #[test]
    fn tolerances_and_control_are_checked() {
        assert!(Tolerances::new(1e-6, 1e-9).is_ok());
        for (r, a) in [
            (-1.0, 1e-9),
            (1e-6, f64::NAN),
            (0.0, 0.0),
            (f64::INFINITY, 0.0),
        ] {
            assert!(matches!(
                Tolerances::new(r, a),
                Err(SimError::InvalidParameter {
                    owner: "tolerances",
                    ..
                })
            ));
        }
        let bad = StepControl {
            safety: 1.5,
            ..Dopri5::new().control()
        };
        assert!(matches!(
            Dopri5::new().with_control(bad),
            Err(SimError::InvalidParameter {
                parameter: "safety",
                ..
            })
        ));
        assert!(Dop853::fixed_step(0.0).is_err());
    }

    #[test]
    fn fsal_is_reused_only_while_the_revision_holds() {
        let mut sys = Oscillator::damped().system();
        let mut dopri = Dopri5::new();
        dopri.step(&mut sys, 1e-3).unwrap();
        let first = sys.evaluations();
        // f(t₀), 1–3 probes, one clipped step of 6 evaluations.
        assert!((8..=10).contains(&first), "{first}");
        dopri.step(&mut sys, 1e-3).unwrap();
        assert_eq!(sys.evaluations() - first, 6, "FSAL: 6 per step");
        sys.set_velocity(0, Vec3::new(0.1, 0.0, 0.0)).unwrap();
        let before = sys.evaluations();
        dopri.step(&mut sys, 1e-3).unwrap();
        assert_eq!(
            sys.evaluations() - before,
            7,
            "changed system: fresh f(t, y)"
        );
    }

    #[test]
    fn the_estimate_survives_clipped_steps() {
        let mut sys = Oscillator::damped().system();
        let mut dop = Dop853::new();
        dop.step(&mut sys, 1.0).unwrap();
        let h = dop.step_size().unwrap();
        assert!(h > 0.05, "natural step {h}");
        for _ in 0..10 {
            dop.step(&mut sys, 1e-4).unwrap();
        }
        let after = dop.step_size().unwrap();
        assert!(after >= 0.9 * h, "estimate {h} became {after}");
        assert!((sys.time() - 1.001).abs() < 1e-12);
    }

    #[test]
    fn underflow_is_an_error_and_the_state_is_kept() {
        let mut sys = Oscillator::damped().system();
        let control = StepControl {
            min_step: 0.5,
            ..Dop853::new().control()
        };
        let mut dop = Dop853::with_tolerances(1e-12, 1e-15)
            .unwrap()
            .with_control(control)
            .unwrap();
        dop.set_step_size(1.0).unwrap();
        let err = dop.step(&mut sys, 5.0).unwrap_err();
        assert!(
            matches!(err, SimError::StepSizeUnderflow { integrator: "dop853", time, h } if time == 0.0 && h < 0.5),
            "{err:?}"
        );
        assert_eq!(sys.time(), 0.0);
        assert_eq!(sys.positions()[0], Vec3::new(1.0, 0.0, 0.0));
        assert!(dop.stats().rejected > 0);
    }

    #[test]
    fn try_step_returns_the_dense_output_of_one_committed_step() {
        let scene = Oscillator::damped();
        let mut sys = scene.system();
        let mut dopri = Dopri5::with_tolerances(1e-9, 1e-12).unwrap();
        let mut prev = 0.0;
        for _ in 0..5 {
            let step = dopri.try_step(&mut sys, 1.0).unwrap();
            assert_eq!(step.t0(), prev);
            let (t0, t1) = (step.t0(), step.t1());
            assert!(t1 > t0 && t1 <= 1.0);
            let mid = 0.5 * (t0 + t1);
            let x = step.component(0, mid).unwrap();
            assert!((x - scene.position(mid)).abs() < 1e-7);
            let mut end = vec![0.0; 6];
            step.eval(t1, &mut end).unwrap();
            assert!(step.eval(t1, &mut [0.0; 5]).is_err());
            assert_eq!(sys.time(), t1);
            assert!((end[0] - sys.positions()[0].x).abs() < 1e-14);
            prev = t1;
        }
        // No limit: the step is the controller's own.
        let step = dopri.try_step(&mut sys, f64::INFINITY).unwrap();
        assert!(step.t1() > step.t0());
        prev = step.t1();
        // A step is clipped to t_max.
        let step = dopri.try_step(&mut sys, prev + 1e-6).unwrap();
        assert_eq!(step.t1(), prev + 1e-6);
        let now = sys.time();
        assert!(dopri.try_step(&mut sys, now).is_err());
    }

    #[test]
    fn fixed_step_mode_takes_equal_substeps() {
        let mut sys = Oscillator::damped().system();
        let mut dop = Dop853::fixed_step(0.1).unwrap();
        dop.step(&mut sys, 0.25).unwrap();
        assert_eq!(dop.stats().accepted, 3);
        assert_eq!(sys.evaluations(), 1 + 3 * 12);
        assert!((sys.time() - 0.25).abs() < 1e-15);
    }

    #[test]
    fn buffers_are_not_reallocated_per_step() {
        let mut sys = Oscillator::damped().system();
        let mut dop = Dop853::new();
        let run = |dop: &mut Dop853, sys: &mut ParticleSystem| {
            dop.solve(sys, sys.time() + 1.0, |_| ControlFlow::Continue(()))
                .unwrap();
            let mut p: Vec<usize> = dop.k.iter().map(|k| k.as_ptr() as usize).collect();
            p.extend([dop.y.as_ptr(), dop.y1.as_ptr(), dop.tmp.as_ptr()].map(|q| q as usize));
            p.push(dop.dense.coeffs.as_ptr() as usize);
            p.sort_unstable();
            p
        };
        let a = run(&mut dop, &mut sys);
        let b = run(&mut dop, &mut sys);
        assert_eq!(a, b, "the same buffers serve every step");
    }
}
