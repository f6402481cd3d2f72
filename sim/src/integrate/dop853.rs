//! DOP853: the eighth-order Dormand–Prince pair 8(5,3) with its 7th-order
//! dense output. Method of P. J. Prince & J. R. Dormand, *High order embedded
//! Runge–Kutta formulae*, J. Comp. Appl. Math. 7 (1981) 67–75, in the form of
//! Hairer, Nørsett & Wanner, *Solving ODEs I* (2nd ed.), §II.5 and §II.10,
//! with the coefficients of Hairer's code `dop853.f` (version of 2002),
//! typed here to their 30 published digits and checked by Butcher's order
//! conditions in this file's tests (all 200 rooted trees up to order 8).
//!
//! - **Order** 8 for the propagated solution. The error estimate combines
//!   a 5th-order embedded solution (weights `b − er`) and a 3rd-order one
//!   (weights `bhh` on stages 1, 9, 12), as in HNW §II.10, eq. 10.17:
//!
//! ```text
//! e₅ = h Σ erⱼ kⱼ,   e₃ = h (Σ bⱼ kⱼ − bhh₁k₁ − bhh₂k₉ − bhh₃k₁₂)
//! err = ‖e₅‖² / √(‖e₅‖² + 0.01 ‖e₃‖²)      (RMS norms of the module `adaptive`)
//! ```
//!
//!   which behaves like `O(h⁸)`, so the controller exponent is `1/8`.
//! - **Cost**: 12 stages; the 13th, `f(t + h, y₁)`, is the next step's
//!   first (FSAL): 12 evaluations per accepted step, 11 per rejected one.
//!   Dense output needs 3 more stages (14–16) per step where it is asked
//!   for ([`solve`](super::AdaptiveRk::solve),
//!   [`try_step`](super::AdaptiveRk::try_step)); plain
//!   [`Integrator::step`](super::Integrator::step) never pays them.
//! - **Stability**: explicit. The region `|R(z)| ≤ 1` reaches
//!   `hλ ≈ −6.39` on the negative real axis and contains the imaginary axis
//!   up to `|hω| ≈ 5.96` (slightly dissipative there: `|R(4i)| ≈ 0.977`);
//!   values computed from the tableau, compare HNW Fig. IV.2.2. For tight
//!   tolerances on smooth problems it is the most efficient explicit method
//!   here.
//! - **Dense output**: order 7 (HNW §II.6, `CONTD8`): the nested form of
//!   the module `adaptive` with eight coefficients, the last four
//!   `cₘ = h Σⱼ dₘⱼ kⱼ` over all 16 stages.
//!
//! Controller defaults (dop853.f): safety 0.9, `h_new/h ∈ [0.333, 6]`,
//! `β = 0` (the standard controller).
#![allow(clippy::excessive_precision)] // coefficients as published (30 digits), checkable against dop853.f

use super::adaptive::{
    combine, hermite_terms, sealed, stage, AdaptiveRk, EmbeddedPair, ErrorNorm, StepControl,
};
use crate::{ParticleSystem, SimError};

/// The adaptive DOP853 integrator (see the module docs; all methods are
/// those of [`AdaptiveRk`]).
///
/// ```
/// use phasespace_sim::integrate::{Dop853, Integrator};
/// use phasespace_sim::scenes::oscillator::Oscillator;
///
/// let scene = Oscillator::damped();
/// let mut sys = scene.system();
/// let mut dop = Dop853::with_tolerances(1e-10, 1e-13)?;
/// dop.step(&mut sys, 1.0)?;
/// assert!((sys.positions()[0].x - scene.position(1.0)).abs() < 1e-8);
/// # Ok::<(), phasespace_sim::SimError>(())
/// ```
pub type Dop853 = AdaptiveRk<Dop853Pair>;

/// The DOP853 tableau and stage kernel behind [`Dop853`].
#[derive(Clone, Copy, Debug, Default)]
pub struct Dop853Pair;

impl sealed::Sealed for Dop853Pair {}

/// Stages of a step (the 13th, FSAL, is `f(t + h, y₁)`).
const S: usize = 12;
/// All stages including FSAL and the three dense-output stages.
const S_ALL: usize = 16;

/// A row of coefficients from `(stage, value)` pairs, stages numbered from
/// 1 as in HNW and dop853.f.
const fn row(entries: &[(usize, f64)]) -> [f64; S_ALL] {
    let mut r = [0.0; S_ALL];
    let mut i = 0;
    while i < entries.len() {
        r[entries[i].0 - 1] = entries[i].1;
        i += 1;
    }
    r
}

/// Nodes `c₁ … c₁₆` (stage 13 is the FSAL stage at `c = 1`).
pub(crate) const C: [f64; S_ALL] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510e+00,
    0.281649658092772603273242802490e+00,
    0.333333333333333333333333333333e+00,
    0.25e+00,
    0.307692307692307692307692307692e+00,
    0.651282051282051282051282051282e+00,
    0.6e+00,
    0.857142857142857142857142857142e+00,
    1.0,
    1.0,
    0.1e+00,
    0.2e+00,
    0.777777777777777777777777777778e+00,
];

/// Weights `bⱼ` of the eighth-order solution.
pub(crate) const B: [f64; S_ALL] = row(&[
    (1, 5.42937341165687622380535766363e-2),
    (6, 4.45031289275240888144113950566e0),
    (7, 1.89151789931450038304281599044e0),
    (8, -5.8012039600105847814672114227e0),
    (9, 3.1116436695781989440891606237e-1),
    (10, -1.52160949662516078556178806805e-1),
    (11, 2.01365400804030348374776537501e-1),
    (12, 4.47106157277725905176885569043e-2),
]);

/// Coefficients `aᵢⱼ`, rows 1–16 (row 13 is `b`: the FSAL stage).
pub(crate) const A: [[f64; S_ALL]; S_ALL] = [
    [0.0; S_ALL],
    row(&[(1, 5.26001519587677318785587544488e-2)]),
    row(&[
        (1, 1.97250569845378994544595329183e-2),
        (2, 5.91751709536136983633785987549e-2),
    ]),
    row(&[
        (1, 2.95875854768068491816892993775e-2),
        (3, 8.87627564304205475450678981324e-2),
    ]),
    row(&[
        (1, 2.41365134159266685502369798665e-1),
        (3, -8.84549479328286085344864962717e-1),
        (4, 9.24834003261792003115737966543e-1),
    ]),
    row(&[
        (1, 3.7037037037037037037037037037e-2),
        (4, 1.70828608729473871279604482173e-1),
        (5, 1.25467687566822425016691814123e-1),
    ]),
    row(&[
        (1, 3.7109375e-2),
        (4, 1.70252211019544039314978060272e-1),
        (5, 6.02165389804559606850219397283e-2),
        (6, -1.7578125e-2),
    ]),
    row(&[
        (1, 3.70920001185047927108779319836e-2),
        (4, 1.70383925712239993810214054705e-1),
        (5, 1.07262030446373284651809199168e-1),
        (6, -1.53194377486244017527936158236e-2),
        (7, 8.27378916381402288758473766002e-3),
    ]),
    row(&[
        (1, 6.24110958716075717114429577812e-1),
        (4, -3.36089262944694129406857109825e0),
        (5, -8.68219346841726006818189891453e-1),
        (6, 2.75920996994467083049415600797e1),
        (7, 2.01540675504778934086186788979e1),
        (8, -4.34898841810699588477366255144e1),
    ]),
    row(&[
        (1, 4.77662536438264365890433908527e-1),
        (4, -2.48811461997166764192642586468e0),
        (5, -5.90290826836842996371446475743e-1),
        (6, 2.12300514481811942347288949897e1),
        (7, 1.52792336328824235832596922938e1),
        (8, -3.32882109689848629194453265587e1),
        (9, -2.03312017085086261358222928593e-2),
    ]),
    row(&[
        (1, -9.3714243008598732571704021658e-1),
        (4, 5.18637242884406370830023853209e0),
        (5, 1.09143734899672957818500254654e0),
        (6, -8.14978701074692612513997267357e0),
        (7, -1.85200656599969598641566180701e1),
        (8, 2.27394870993505042818970056734e1),
        (9, 2.49360555267965238987089396762e0),
        (10, -3.0467644718982195003823669022e0),
    ]),
    row(&[
        (1, 2.27331014751653820792359768449e0),
        (4, -1.05344954667372501984066689879e1),
        (5, -2.00087205822486249909675718444e0),
        (6, -1.79589318631187989172765950534e1),
        (7, 2.79488845294199600508499808837e1),
        (8, -2.85899827713502369474065508674e0),
        (9, -8.87285693353062954433549289258e0),
        (10, 1.23605671757943030647266201528e1),
        (11, 6.43392746015763530355970484046e-1),
    ]),
    B,
    row(&[
        (1, 5.61675022830479523392909219681e-2),
        (7, 2.53500210216624811088794765333e-1),
        (8, -2.46239037470802489917441475441e-1),
        (9, -1.24191423263816360469010140626e-1),
        (10, 1.5329179827876569731206322685e-1),
        (11, 8.20105229563468988491666602057e-3),
        (12, 7.56789766054569976138603589584e-3),
        (13, -8.298e-3),
    ]),
    row(&[
        (1, 3.18346481635021405060768473261e-2),
        (6, 2.83009096723667755288322961402e-2),
        (7, 5.35419883074385676223797384372e-2),
        (8, -5.49237485713909884646569340306e-2),
        (11, -1.08347328697249322858509316994e-4),
        (12, 3.82571090835658412954920192323e-4),
        (13, -3.40465008687404560802977114492e-4),
        (14, 1.41312443674632500278074618366e-1),
    ]),
    row(&[
        (1, -4.28896301583791923408573538692e-1),
        (6, -4.69762141536116384314449447206e0),
        (7, 7.68342119606259904184240953878e0),
        (8, 4.06898981839711007970213554331e0),
        (9, 3.56727187455281109270669543021e-1),
        (13, -1.39902416515901462129418009734e-3),
        (14, 2.9475147891527723389556272149e0),
        (15, -9.15095847217987001081870187138e0),
    ]),
];

/// Fifth-order error weights `erⱼ = bⱼ − b̂ⱼ`.
pub(crate) const ER: [f64; S_ALL] = row(&[
    (1, 0.1312004499419488073250102996e-1),
    (6, -0.1225156446376204440720569753e1),
    (7, -0.4957589496572501915214079952e0),
    (8, 0.1664377182454986536961530415e1),
    (9, -0.3503288487499736816886487290e0),
    (10, 0.3341791187130174790297318841e0),
    (11, 0.8192320648511571246570742613e-1),
    (12, -0.2235530786388629525884427845e-1),
]);

/// Weights of the third-order solution (stages 1, 9, 12).
pub(crate) const BHH: [f64; S_ALL] = row(&[
    (1, 0.244094488188976377952755905512e0),
    (9, 0.733846688281611857341361741547e0),
    (12, 0.220588235294117647058823529412e-1),
]);

/// Dense-output weights `dₘⱼ` of the coefficients `c₄ … c₇`.
pub(crate) const D: [[f64; S_ALL]; 4] = [
    row(&[
        (1, -0.84289382761090128651353491142e1),
        (6, 0.56671495351937776962531783590e0),
        (7, -0.30689499459498916912797304727e1),
        (8, 0.23846676565120698287728149680e1),
        (9, 0.21170345824450282767155149946e1),
        (10, -0.87139158377797299206789907490e0),
        (11, 0.22404374302607882758541771650e1),
        (12, 0.63157877876946881815570249290e0),
        (13, -0.88990336451333310820698117400e-1),
        (14, 0.18148505520854727256656404962e2),
        (15, -0.91946323924783554000451984436e1),
        (16, -0.44360363875948939664310572000e1),
    ]),
    row(&[
        (1, 0.10427508642579134603413151009e2),
        (6, 0.24228349177525818288430175319e3),
        (7, 0.16520045171727028198505394887e3),
        (8, -0.37454675472269020279518312152e3),
        (9, -0.22113666853125306036270938578e2),
        (10, 0.77334326684722638389603898808e1),
        (11, -0.30674084731089398182061213626e2),
        (12, -0.93321305264302278729567221706e1),
        (13, 0.15697238121770843886131091075e2),
        (14, -0.31139403219565177677282850411e2),
        (15, -0.93529243588444783865713862664e1),
        (16, 0.35816841486394083752465898540e2),
    ]),
    row(&[
        (1, 0.19985053242002433820987653617e2),
        (6, -0.38703730874935176555105901742e3),
        (7, -0.18917813819516756882830838328e3),
        (8, 0.52780815920542364900561016686e3),
        (9, -0.11573902539959630126141871134e2),
        (10, 0.68812326946963000169666922661e1),
        (11, -0.10006050966910838403183860980e1),
        (12, 0.77771377980534432092869265740e0),
        (13, -0.27782057523535084065932004339e1),
        (14, -0.60196695231264120758267380846e2),
        (15, 0.84320405506677161018159903784e2),
        (16, 0.11992291136182789328035130030e2),
    ]),
    row(&[
        (1, -0.25693933462703749003312586129e2),
        (6, -0.15418974869023643374053993627e3),
        (7, -0.23152937917604549567536039109e3),
        (8, 0.35763911791061412378285349910e3),
        (9, 0.93405324183624310003907691704e2),
        (10, -0.37458323136451633156875139351e2),
        (11, 0.10409964950896230045147246184e3),
        (12, 0.29840293426660503123344363579e2),
        (13, -0.43533456590011143754432175058e2),
        (14, 0.96324553959188282948394950600e2),
        (15, -0.39177261675615439165231486172e2),
        (16, -0.14972683625798562581422125276e3),
    ]),
];

/// Index of the FSAL stage (stage 13).
const FSAL: usize = 12;

impl EmbeddedPair for Dop853Pair {
    const NAME: &'static str = "dop853";
    const ORDER: u32 = 8;
    const ERROR_ORDER: u32 = 7;
    const DENSE_ORDER: u32 = 7;
    const DENSE_TERMS: usize = 8;
    const STAGES: usize = S_ALL;
    const FSAL: usize = FSAL;

    fn default_control() -> StepControl {
        StepControl {
            safety: 0.9,
            min_factor: 0.333,
            max_factor: 6.0,
            beta: 0.0,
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
        for i in 1..S {
            stage(sys, t, h, C[i], &A[i], y, k, i, tmp)?;
        }
        combine(y1, y, h, &B[..S], &k[..S]);
        if !estimate {
            return Ok(0.0);
        }
        let k = &*k;
        let (mut e5, mut e3) = (0.0, 0.0);
        let n = y.len();
        // Both norms share the scale; the factor h is applied at the end.
        let scaled = |i: usize| -> (f64, f64) {
            if !norm.moving[i] {
                return (0.0, 0.0);
            }
            let sk = norm.tol.scale(y[i], y1[i]);
            let mut bsum = 0.0;
            let mut er = 0.0;
            for j in 0..S {
                bsum += B[j] * k[j][i];
                er += ER[j] * k[j][i];
            }
            let low = bsum - BHH[0] * k[0][i] - BHH[8] * k[8][i] - BHH[11] * k[11][i];
            (er / sk, low / sk)
        };
        for i in 0..n {
            let (a, b) = scaled(i);
            e5 += a * a;
            e3 += b * b;
        }
        if norm.count == 0 {
            return Ok(0.0);
        }
        let mut deno = e5 + 0.01 * e3;
        if deno <= 0.0 {
            deno = 1.0;
        }
        Ok(h.abs() * e5 / (norm.count as f64 * deno).sqrt())
    }

    fn noise_weight() -> f64 {
        ER.iter().map(|e| e.abs()).sum()
    }

    fn finish(
        sys: &mut ParticleSystem,
        t: f64,
        h: f64,
        y1: &[f64],
        k: &mut [Vec<f64>],
    ) -> Result<(), SimError> {
        sys.derivative_at(t + h, y1, &mut k[FSAL])
    }

    fn dense(
        sys: &mut ParticleSystem,
        t: f64,
        h: f64,
        y: &[f64],
        y1: &[f64],
        k: &mut [Vec<f64>],
        tmp: &mut [f64],
        coeffs: &mut [f64],
    ) -> Result<(), SimError> {
        for i in FSAL + 1..S_ALL {
            stage(sys, t, h, C[i], &A[i], y, k, i, tmp)?;
        }
        let n = y.len();
        hermite_terms(coeffs, y, y1, &k[0], &k[FSAL], h);
        for (m, d) in D.iter().enumerate() {
            let cm = &mut coeffs[(4 + m) * n..(5 + m) * n];
            for (i, c) in cm.iter_mut().enumerate() {
                *c = h
                    * (0..S_ALL)
                        .filter(|&j| d[j] != 0.0)
                        .map(|j| d[j] * k[j][i])
                        .sum::<f64>();
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::adaptive::DenseStep;
    use super::super::order_conditions::{check_dense, check_tableau, row_sum_defect};
    use super::*;

    /// The `s × s` leading block of `A`.
    fn block(s: usize) -> Vec<Vec<f64>> {
        A[..s].iter().map(|r| r[..s].to_vec()).collect()
    }

    #[test]
    fn nodes_are_row_sums_for_all_sixteen_stages() {
        let defect = row_sum_defect(&block(S_ALL), &C);
        assert!(defect < 1e-14, "worst |cᵢ − Σⱼ aᵢⱼ| = {defect:e}");
    }

    #[test]
    fn quadrature_conditions_hold_to_degree_seven() {
        for q in 0..8 {
            let s: f64 = (0..S).map(|i| B[i] * C[i].powi(q)).sum();
            let want = 1.0 / f64::from(q as u8 + 1);
            assert!((s - want).abs() < 1e-14, "Σ bᵢ cᵢ^{q} = {s}, want {want}");
        }
    }

    #[test]
    fn eighth_order_solution_satisfies_all_200_order_conditions() {
        let worst = check_tableau(&block(S), &B[..S], 8);
        assert!(worst < 1e-12, "worst relative residual {worst:e}");
        assert!(
            check_tableau(&block(S), &B[..S], 9) > 1e-6,
            "not of order 9"
        );
    }

    #[test]
    fn embedded_fifth_and_third_order_solutions() {
        let b5: Vec<f64> = (0..S).map(|i| B[i] - ER[i]).collect();
        let worst = check_tableau(&block(S), &b5, 5);
        assert!(
            worst < 1e-13,
            "fifth-order embedding: worst residual {worst:e}"
        );
        assert!(check_tableau(&block(S), &b5, 6) > 1e-6);
        let worst3 = check_tableau(&block(S), &BHH[..S], 3);
        assert!(
            worst3 < 1e-13,
            "third-order embedding: worst residual {worst3:e}"
        );
    }

    #[test]
    fn dense_output_is_seventh_order_for_every_theta() {
        // bⱼ(θ): the interpolant applied to unit stages kⱼ = eⱼ, h = 1.
        let weights = |theta: f64| -> Vec<f64> {
            let unit = |j: usize| -> Vec<f64> {
                (0..S_ALL).map(|i| f64::from(u8::from(i == j))).collect()
            };
            let y0 = vec![0.0; S_ALL];
            let y1 = B.to_vec();
            let mut coeffs = vec![0.0; 8 * S_ALL];
            let n = S_ALL;
            hermite_terms(&mut coeffs, &y0, &y1, &unit(0), &unit(FSAL), 1.0);
            for (m, d) in D.iter().enumerate() {
                coeffs[(4 + m) * n..(5 + m) * n].copy_from_slice(d);
            }
            let mut out = vec![0.0; S_ALL];
            DenseStep::from_parts(0.0, 1.0, S_ALL, 7, coeffs)
                .eval(theta, &mut out)
                .unwrap();
            out
        };
        let worst = check_dense(&block(S_ALL), &weights, 7);
        assert!(worst < 1e-11, "worst dense residual {worst:e}");
    }
}
