//! Inline elementary functions of the generated code.
//!
//! # `atan2`
//!
//! The generated programs compute `y.atan2(x)` with [`atan2`], a
//! straight-line function the compiler inlines, instead of a call into the
//! C library. In a fused value-gradient-Hessian program the call would make
//! every live register be saved around it and its branches would not
//! overlap with the rest of the program; inline, its thirty-odd operations
//! run beside the derivatives, which do not need it. The lane programs
//! call [`atan2_lanes`], the same arithmetic on whole registers (its table
//! lookups as selects), instead of one scalar call per lane.
//!
//! Measured on the 2-core Zen 3 VM (`target-cpu=native`): 7 ns per call
//! in a loop of independent calls against the C library's 18 (about 22
//! against 27 when each call waits for the last); a `dihedral`
//! value-gradient-Hessian went from 1.39× to 1.8× the speed of the best of
//! SymPy's and CasADi's generated C, and a chain of angle energy forces
//! from 33 to 15 ns per force.
//!
//! ```text
//! n = min(|x|, |y|),  d = max(|x|, |y|),  a = n/d ∈ [0, 1]
//! centre c_k for a:  k = 0 (c₀ = 0) for a ≤ tan(π/16),  k = 1 (c₁ = tan 0.29)
//!                    for a ≤ tan 0.48,  k = 2 (c₂ = tan 0.66) above
//! t = (a − c_k)/(1 + a c_k) = (n − c_k d)/(d + c_k n),  |t| ≤ tan(π/16) ≈ 0.199
//! atan a = atan c_k + atan t,      atan t = t + t³ P(t²)
//! ```
//!
//! The identity holds for any `c_k`, so the centres are the doubles
//! nearest `tan 0.29` and `tan 0.66` and the offsets their exact arc
//! tangents. The centres sit in the lower part of their intervals: where
//! `t < 0`, `atan c_k` and `atan t` partly cancel, and the cancellation
//! magnifies the rounding of `t` by `|atan t|/atan a`, which these centres
//! keep below one half (centres in the middle of equal intervals made it
//! one, and three units of error without fused multiply-adds).
//!
//! `P` has seven coefficients, fitted by weighted least squares to the
//! relative error of `atan t` on `t² ∈ [0, tan²(π/16)]` (in 60-digit
//! arithmetic; its own error is below `1.1·10⁻¹⁷`, a tenth of a unit in
//! the last place), and is evaluated in Estrin's form. The quadrant then
//! maps `atan a` to the result, `atan a`, `π/2 − atan a`, `π − atan a` or
//! `π/2 + atan a` (for `|y| > |x|` and the sign bit of `x`), with the sign
//! of `y`; the constant `A ± atan c_k` of each case is a double-double
//! `hi + lo`, so the result is `hi + (lo ± atan t)` rounded once.
//!
//! **Accuracy.** Within 2 units in the last place of the C library's
//! `atan2` (the reference of the tests; glibc's). The test
//! `atan2_is_within_two_units_of_libm` checks 3·10⁶ arguments of every
//! size and direction: with fused multiply-adds (`-C target-cpu=native`)
//! 4.3 % of them differ, 9 of them by two units; without, 7.5 % and 649.
//!
//! **Special values** are the C library's (IEEE 754): `atan2(±0, +0) = ±0`,
//! `atan2(±0, −0) = ±π`, `atan2(±0, x < 0) = ±π`, `atan2(y ≠ 0, ±0) = ±π/2`,
//! `atan2(±y, ±∞)` for finite `y` is `±0` or `±π`, `atan2(±∞, x)` for
//! finite `x` is `±π/2`, `atan2(±∞, +∞) = ±π/4`, `atan2(±∞, −∞) = ±3π/4`,
//! and NaN in either argument gives NaN.

use super::fma::{mul_add, neg_mul_add};
use super::{Cmp, Lanes};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// `P(s)`, `atan t = t + t³ P(t²)` for `|t| ≤ tan(π/16)`.
const P: [f64; 7] = [
    -0.333_333_333_333_312_66,
    0.199_999_999_986_624_13,
    -0.142_857_139_926_802_32,
    0.111_110_806_284_335_98,
    -0.090_892_085_708_352_42,
    0.076_398_826_440_683_03,
    -0.058_173_316_678_272_635,
];

/// The centres `c_k`: `0`, `fl(tan 0.29)`, `fl(tan 0.66)`.
const CENTRE: [f64; 3] = [0.0, 0.298_412_786_569_431_65, 0.776_104_912_843_663_6];

/// The bounds between the centres: `fl(tan(π/16))`, `fl(tan 0.48)`.
const BOUND: [f64; 2] = [0.198_912_367_379_658, 0.520_610_844_191_258];

/// `A + σ atan c_k` as `(hi, lo)`, by quadrant case `q` (below) and `k`;
/// column 3 is `A + σ π/4`, for `|x| = |y|` (`t = 0`, so `±π/4` and
/// `±3π/4` are exact, also for two infinities).
///
/// `q = 0`: `|y| ≤ |x|`, `x` positive: `atan a` (`A = 0`, `σ = +1`);
/// `q = 1`: `|y| > |x|`, `x` positive: `π/2 − atan a`;
/// `q = 2`: `|y| ≤ |x|`, `x` negative: `π − atan a`;
/// `q = 3`: `|y| > |x|`, `x` negative: `π/2 + atan a`.
const OFFSET: [[(f64, f64); 4]; 4] = [
    [
        (0.0, 0.0),
        (0.29, 2.239178604232637e-17),
        (0.66, -2.512187235484997e-18),
        (FRAC_PI_4, 3.061_616_997_868_383e-17),
    ],
    [
        (FRAC_PI_2, 6.123233995736766e-17),
        (1.2807963267948965, 9.435170514629912e-17),
        (0.9107963267948966, -4.7277775269663e-17),
        (FRAC_PI_4, 3.061_616_997_868_383e-17),
    ],
    [
        (PI, 1.2246467991473532e-16),
        (2.851592653589793, 1.5558404510366677e-16),
        (2.4815926535897934, -2.0809004023732665e-16),
        (2.356_194_490_192_345, 9.184_850_993_605_148e-17),
    ],
    [
        (FRAC_PI_2, 6.123233995736766e-17),
        (1.8607963267948966, 2.81129747684362e-17),
        (2.2307963267948967, -5.2302149740632995e-17),
        (2.356_194_490_192_345, 9.184_850_993_605_148e-17),
    ],
];

/// The four-quadrant arc tangent of `y/x`, in `[−π, π]`, as
/// [`f64::atan2`] to within 2 units in the last place, with its special
/// values (see the module docs).
#[inline(always)]
pub fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay > ax;
    let (n, d) = if swap { (ax, ay) } else { (ay, ax) };
    // n = d: a = 1 (also ∞/∞: π/4), or 0/0 (the result is A alone).
    let same = n == d;
    let k = if same {
        if n == 0.0 {
            0
        } else {
            3
        }
    } else {
        usize::from(n > BOUND[0] * d) + usize::from(n > BOUND[1] * d)
    };
    let t = if same {
        0.0
    } else if k == 0 {
        // Also d = ∞ with n finite (c₀ d would be 0 · ∞).
        n / d
    } else {
        let c = CENTRE[k];
        neg_mul_add(c, d, n) / mul_add(c, n, d)
    };
    let s = t * t;
    let s2 = s * s;
    let p01 = mul_add(P[1], s, P[0]);
    let p23 = mul_add(P[3], s, P[2]);
    let p45 = mul_add(P[5], s, P[4]);
    let p03 = mul_add(p23, s2, p01);
    let p46 = mul_add(P[6], s2, p45);
    let p = mul_add(p46, s2 * s2, p03);
    let atan_t = mul_add(t * s, p, t);
    let q = 2 * usize::from(x.is_sign_negative()) + usize::from(swap);
    let (hi, lo) = OFFSET[q][k];
    let signed = if q == 1 || q == 2 { -atan_t } else { atan_t };
    (hi + (lo + signed)).copysign(y)
}

/// [`atan2`] lane by lane, with the same arithmetic on every lane: for the
/// lane programs ([`Lanes`]), whose `mul_add` fuses or not as the type
/// does (`f64` and the AVX-512 lanes round twice, like the scalar function
/// without FMA; the AVX2 lanes fuse, like it with FMA), so the accuracy
/// and the special values are those of [`atan2`]. The table lookups become
/// selects on the lanes' comparisons.
#[inline(always)]
pub fn atan2_lanes<L: Lanes>(y: L, x: L) -> L {
    let s = L::splat;
    let (ax, ay) = (x.abs(), y.abs());
    let n = L::select(Cmp::Gt, ay, ax, ax, ay);
    let d = L::select(Cmp::Gt, ay, ax, ay, ax);
    let (b0, b1) = (s(BOUND[0]) * d, s(BOUND[1]) * d);
    // Where n > b0 (k ≥ 1): the centre, and t's numerator and denominator.
    let c = L::select(Cmp::Gt, n, b1, s(CENTRE[2]), s(CENTRE[1]));
    let num = L::select(Cmp::Gt, n, b0, c.neg_mul_add(d, n), n);
    let den = L::select(Cmp::Gt, n, b0, c.mul_add(n, d), d);
    let t = L::select(Cmp::Eq, n, d, s(0.0), num / den);
    let t2 = t * t;
    let t4 = t2 * t2;
    let p01 = s(P[1]).mul_add(t2, s(P[0]));
    let p23 = s(P[3]).mul_add(t2, s(P[2]));
    let p45 = s(P[5]).mul_add(t2, s(P[4]));
    let p03 = p23.mul_add(t4, p01);
    let p46 = s(P[6]).mul_add(t4, p45);
    let p = p46.mul_add(t4 * t4, p03);
    let atan_t = (t * t2).mul_add(p, t);
    // OFFSET[q][k]: q from the swap and the sign bit of x, k from the
    // bounds (3 where n = d ≠ 0, 0 where n = d = 0).
    let sign_x = s(1.0).copysign(x);
    let offset = |part: fn(&(f64, f64)) -> f64| {
        let by_k = |k: usize| {
            let q = |q: usize| s(part(&OFFSET[q][k]));
            let positive = L::select(Cmp::Gt, ay, ax, q(1), q(0));
            let negative_x = L::select(Cmp::Gt, ay, ax, q(3), q(2));
            L::select(Cmp::Lt, sign_x, s(0.0), negative_x, positive)
        };
        let k0 = by_k(0);
        let above = L::select(Cmp::Gt, n, b1, by_k(2), by_k(1));
        let k = L::select(Cmp::Gt, n, b0, above, k0);
        let same = L::select(Cmp::Eq, n, s(0.0), k0, by_k(3));
        L::select(Cmp::Eq, n, d, same, k)
    };
    let (hi, lo) = (offset(|o| o.0), offset(|o| o.1));
    // σ = −1 for q = 1, 2: swapped with x positive, or not with x
    // negative (a product of ±1, exact).
    let sigma = L::select(Cmp::Gt, ay, ax, s(-1.0), s(1.0)) * sign_x;
    let signed = sigma * atan_t;
    (hi + (lo + signed)).copysign(y)
}

/// The checks of an `atan2` implementation against the C library's, for
/// this module's tests and the vector lanes' (`force::energy::avx2`).
#[cfg(test)]
pub(crate) mod check {
    /// `|a − b|` in units in the last place of `b`.
    fn ulps(a: f64, b: f64) -> f64 {
        if a == b || (a.is_nan() && b.is_nan()) {
            return 0.0;
        }
        let m = b.abs();
        let ulp = f64::from_bits(m.to_bits() + 1) - m;
        (a - b).abs() / ulp
    }

    fn rng(mut s: u64) -> impl FnMut() -> u64 {
        move || {
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            s.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
    }

    /// `cases` arguments of every size and direction: within 2 units of
    /// libm, and mostly exact (a sign or offset error would show there
    /// first). Returns how many differ, and how many by two units.
    pub(crate) fn random(atan2: impl Fn(f64, f64) -> f64, cases: usize) -> (usize, usize) {
        let mut r = rng(0x9E37_79B9_7F4A_7C15);
        let mut unit = move || (r() >> 11) as f64 / (1u64 << 53) as f64;
        let mut r2 = rng(0x1234_5678_9ABC_DEF1);
        let (mut worst, mut off_by_one, mut off_by_two) = (0.0f64, 0, 0);
        for i in 0..cases {
            let (y, x) = match i % 3 {
                // The unit square.
                0 => (2.0 * unit() - 1.0, 2.0 * unit() - 1.0),
                // Random bit patterns with exponents 2⁻¹⁰⁰ … 2¹⁰⁰ and signs.
                1 => {
                    let mut wide = || {
                        let e = (r2() % 200 + 923) << 52;
                        f64::from_bits((r2() & !(0x7ff << 52)) | e)
                    };
                    (wide(), wide())
                }
                // Every direction, on a ring.
                _ => {
                    let a = unit() * std::f64::consts::TAU;
                    let m = 1.0 + unit();
                    (m * a.sin(), m * a.cos())
                }
            };
            let e = ulps(atan2(y, x), y.atan2(x));
            worst = worst.max(e);
            off_by_one += usize::from(e > 0.0);
            off_by_two += usize::from(e > 1.0);
        }
        assert!(worst <= 2.0, "worst {worst} units");
        assert!(off_by_one < cases / 10, "{off_by_one} of {cases} differ");
        (off_by_one, off_by_two)
    }

    /// Both sides of every bound between centres, of `a = 1` and of the
    /// diagonal swap, in every quadrant: within 2 units.
    pub(crate) fn bounds(atan2: impl Fn(f64, f64) -> f64) {
        let mut worst = 0.0f64;
        for &a in &[super::BOUND[0], super::BOUND[1], 1.0, 1e-300, 1e-8] {
            let mut v = a;
            for _ in 0..200 {
                for (sy, sx) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                    for (y, x) in [(v, 1.0), (1.0, v)] {
                        let (y, x) = (sy * y, sx * x);
                        worst = worst.max(ulps(atan2(y, x), y.atan2(x)));
                    }
                }
                v = f64::from_bits(v.to_bits() + 1);
            }
            let mut v = a;
            for _ in 0..200 {
                v = f64::from_bits(v.to_bits() - 1);
                worst = worst.max(ulps(atan2(v, 1.0), v.atan2(1.0)));
            }
        }
        assert!(worst <= 2.0, "worst {worst} units");
    }

    /// Zeros, subnormals, extremes, infinities and NaN in both arguments:
    /// within 2 units, and bit for bit where libm gives a signed zero or
    /// one of the exact constants (an infinite or zero argument).
    pub(crate) fn special(atan2: impl Fn(f64, f64) -> f64) {
        let values = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e-310,
            -1e-310,
            f64::MIN_POSITIVE,
            1e308,
            -1e308,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for &y in &values {
            for &x in &values {
                let (ours, libm) = (atan2(y, x), y.atan2(x));
                let same = ours.to_bits() == libm.to_bits() || (ours.is_nan() && libm.is_nan());
                assert!(
                    same || ulps(ours, libm) <= 2.0,
                    "atan2({y:e}, {x:e}) = {ours:e}, libm {libm:e}"
                );
                if libm == 0.0 || libm.is_infinite() || x.is_infinite() || x == 0.0 || y == 0.0 {
                    assert!(same, "atan2({y:e}, {x:e}) = {ours:e}, libm {libm:e}");
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan2_is_within_two_units_of_libm() {
        let (differ, by_two) = check::random(atan2, 3_000_000);
        eprintln!("of 3e6: {differ} differ, {by_two} by two units");
    }

    #[test]
    fn atan2_near_the_centres_bounds_and_axes() {
        check::bounds(atan2);
    }

    #[test]
    fn atan2_special_values_are_the_c_librarys() {
        check::special(atan2);
    }

    /// The `f64` lanes: `mul_add` rounds twice, as the scalar function
    /// without FMA, so within the same bounds (and the same bits in a build
    /// without FMA).
    #[test]
    fn atan2_lanes_on_f64_is_within_two_units_of_libm() {
        let lane = |y: f64, x: f64| atan2_lanes::<f64>(y, x);
        check::random(lane, 300_000);
        check::bounds(lane);
        check::special(lane);
        if !cfg!(target_feature = "fma") {
            check::random(
                |y, x| {
                    let (a, b) = (lane(y, x), atan2(y, x));
                    assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
                    a
                },
                300_000,
            );
        }
    }
}
