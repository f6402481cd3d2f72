//! Dormand–Prince 5(4), "DOPRI5": the adaptive explicit Runge–Kutta pair
//! of J. R. Dormand & P. J. Prince, *A family of embedded Runge–Kutta
//! formulae*, J. Comp. Appl. Math. 6 (1980) 19–26, in the form of Hairer,
//! Nørsett & Wanner, *Solving ODEs I* (2nd ed.), §II.5, Table 5.2, and
//! Hairer's code `dopri5.f`.
//!
//! ```text
//!  c  |  a
//!  0  |
//! 1/5 | 1/5
//! 3/10| 3/40        9/40
//! 4/5 | 44/45      −56/15      32/9
//! 8/9 | 19372/6561 −25360/2187 64448/6561 −212/729
//!  1  | 9017/3168  −355/33     46732/5247  49/176  −5103/18656
//!  1  | 35/384      0          500/1113    125/192 −2187/6784  11/84
//! ----+------------------------------------------------------------------
//!  b  | 35/384      0          500/1113    125/192 −2187/6784  11/84   0
//!  b̂  | 5179/57600  0          7571/16695  393/640 −92097/339200 187/2100 1/40
//! ```
//!
//! - **Order** 5 for the propagated solution (local extrapolation), 4 for
//!   the embedded one; the error estimate `e = h Σ (bⱼ − b̂ⱼ) kⱼ` is
//!   `O(h⁵)`, so the controller exponent is `1/5`.
//! - **Cost**: 7 stages, FSAL (the last stage is `f(t + h, y₁)`, the next
//!   step's first): 6 new evaluations per step, accepted or rejected.
//! - **Stability**: explicit. With `R(z) = 1 + z bᵀ(I − zA)⁻¹𝟙`, the
//!   region `|R| ≤ 1` reaches `hλ ≈ −3.31` on the negative real axis; on
//!   the imaginary axis `|R(iy)| ≤ 1` only for `|y| ≲ 1`, and beyond it
//!   grows slowly (`|R(1.5i)| − 1 ≈ 3·10⁻³`), so undamped oscillations are
//!   kept in check by the error control, not by the region (values computed
//!   from the tableau; compare HNW Fig. IV.2.1). Stiff problems make it take
//!   tiny steps, not blow up: the controller keeps `hλ` inside the region.
//! - **Dense output**: order 4, Shampine's continuous extension
//!   (L. F. Shampine, *Some practical Runge–Kutta formulas*, Math. Comp. 46
//!   (1986) 135–150; HNW §II.6, eq. 6.12 and `CONTD5`), free of extra
//!   evaluations:
//!
//! ```text
//! c₄ = h (d₁k₁ + d₃k₃ + d₄k₄ + d₅k₅ + d₆k₆ + d₇k₇)
//! d₁ = −12715105075/11282082432   d₃ = 87487479700/32700410799
//! d₄ = −10690763975/1880347072    d₅ = 701980252875/199316789632
//! d₆ = −1453857185/822651844      d₇ = 69997945/29380423
//! ```
//!
//! Controller defaults (dopri5.f): safety 0.9, `h_new/h ∈ [0.2, 10]`, PI
//! exponent `β = 0.04`.

use super::adaptive::{
    combine, hermite_terms, sealed, stage, AdaptiveRk, EmbeddedPair, ErrorNorm, StepControl,
};
use crate::{ParticleSystem, SimError};

/// The adaptive Dormand–Prince 5(4) integrator (see the module docs; all
/// methods are those of [`AdaptiveRk`]).
///
/// ```
/// use phasespace_sim::integrate::{Dopri5, Integrator};
/// use phasespace_sim::scenes::oscillator::Oscillator;
///
/// let scene = Oscillator::damped();
/// let mut sys = scene.system();
/// let mut dopri = Dopri5::with_tolerances(1e-8, 1e-11)?;
/// dopri.step(&mut sys, 1.0)?;
/// assert!((sys.positions()[0].x - scene.position(1.0)).abs() < 1e-6);
/// # Ok::<(), phasespace_sim::SimError>(())
/// ```
pub type Dopri5 = AdaptiveRk<Dopri5Pair>;

/// The Dormand–Prince 5(4) tableau and stage kernel behind [`Dopri5`].
#[derive(Clone, Copy, Debug, Default)]
pub struct Dopri5Pair;

impl sealed::Sealed for Dopri5Pair {}

/// Number of stages.
const S: usize = 7;

/// Nodes `cᵢ`.
pub(crate) const C: [f64; S] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];

/// Coefficients `aᵢⱼ` (row `i`, `j < i`); row 7 equals `b`.
pub(crate) const A: [[f64; S]; S] = [
    [0.0; S],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
        0.0,
    ],
];

/// Weights `bᵢ` of the fifth-order solution.
pub(crate) const B: [f64; S] = A[6];

/// Error weights `eᵢ = bᵢ − b̂ᵢ` (b̂ the fourth-order solution).
pub(crate) const E: [f64; S] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// Shampine's dense-output weights `dᵢ` (the fifth coefficient).
pub(crate) const D: [f64; S] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

impl EmbeddedPair for Dopri5Pair {
    const NAME: &'static str = "dopri5";
    const ORDER: u32 = 5;
    const ERROR_ORDER: u32 = 4;
    const DENSE_ORDER: u32 = 4;
    const DENSE_TERMS: usize = 5;
    const STAGES: usize = S;
    const FSAL: usize = 6;

    fn default_control() -> StepControl {
        StepControl {
            safety: 0.9,
            min_factor: 0.2,
            max_factor: 10.0,
            beta: 0.04,
            max_step: f64::INFINITY,
            min_step: 0.0,
            initial_probes: 3,
        }
    }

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
    ) -> Result<f64, SimError> {
        for i in 1..S - 1 {
            stage(sys, t, h, C[i], &A[i], y, k, i, tmp)?;
        }
        // The last stage is evaluated at the solution itself (FSAL).
        combine(y1, y, h, &B[..S - 1], &k[..S - 1]);
        sys.derivative_at(t + h, y1, &mut k[S - 1])?;
        if !estimate {
            return Ok(0.0);
        }
        let k = &*k;
        let sum: f64 = (0..y.len())
            .map(|i| {
                let e: f64 = (0..S).map(|j| E[j] * k[j][i]).sum();
                let r = norm.scaled(i, h * e, y[i], y1[i]);
                r * r
            })
            .sum();
        Ok(norm.root_mean(sum))
    }

    fn noise_weight() -> f64 {
        E.iter().map(|e| e.abs()).sum()
    }

    fn finish(
        _sys: &mut ParticleSystem,
        _t: f64,
        _h: f64,
        _y1: &[f64],
        _k: &mut [Vec<f64>],
    ) -> Result<(), SimError> {
        // `attempt` already evaluated f(t + h, y₁) as its seventh stage.
        Ok(())
    }

    fn dense(
        _sys: &mut ParticleSystem,
        _t: f64,
        h: f64,
        y: &[f64],
        y1: &[f64],
        k: &mut [Vec<f64>],
        _tmp: &mut [f64],
        coeffs: &mut [f64],
    ) -> Result<(), SimError> {
        let n = y.len();
        hermite_terms(coeffs, y, y1, &k[0], &k[S - 1], h);
        let c4 = &mut coeffs[4 * n..5 * n];
        for (i, c) in c4.iter_mut().enumerate() {
            *c = h * (0..S).map(|j| D[j] * k[j][i]).sum::<f64>();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::adaptive::DenseStep;
    use super::super::order_conditions::{check_dense, check_tableau, row_sum_defect};
    use super::*;

    fn a_rows() -> Vec<Vec<f64>> {
        A.iter().map(|r| r.to_vec()).collect()
    }

    #[test]
    fn nodes_are_row_sums() {
        assert!(row_sum_defect(&a_rows(), &C) < 1e-15);
    }

    #[test]
    fn fifth_order_solution_satisfies_all_order_conditions_to_order_5() {
        let worst = check_tableau(&a_rows(), &B, 5);
        assert!(worst < 1e-14, "worst order-condition residual {worst:e}");
        // …and is not of order 6.
        assert!(check_tableau(&a_rows(), &B, 6) > 1e-4);
    }

    #[test]
    fn embedded_solution_is_fourth_order() {
        let bhat: Vec<f64> = B.iter().zip(&E).map(|(b, e)| b - e).collect();
        let worst = check_tableau(&a_rows(), &bhat, 4);
        assert!(worst < 1e-14, "worst residual {worst:e}");
        assert!(check_tableau(&a_rows(), &bhat, 5) > 1e-5);
    }

    #[test]
    fn shampine_dense_output_is_fourth_order_for_every_theta() {
        // The dense weights bⱼ(θ): the interpolant applied to unit stages.
        let weights = |theta: f64| -> Vec<f64> {
            let mut k: Vec<Vec<f64>> = (0..S)
                .map(|j| (0..S).map(|i| f64::from(u8::from(i == j))).collect())
                .collect();
            let y0 = vec![0.0; S];
            let y1: Vec<f64> = B.to_vec();
            let mut coeffs = vec![0.0; 5 * S];
            let mut sys = ParticleSystem::new();
            Dopri5Pair::dense(
                &mut sys,
                0.0,
                1.0,
                &y0,
                &y1,
                &mut k,
                &mut [0.0; S],
                &mut coeffs,
            )
            .unwrap();
            let mut out = vec![0.0; S];
            DenseStep::from_parts(0.0, 1.0, S, 4, coeffs)
                .eval(theta, &mut out)
                .unwrap();
            out
        };
        let worst = check_dense(&a_rows(), &weights, 4);
        assert!(worst < 1e-13, "worst dense residual {worst:e}");
    }
}
