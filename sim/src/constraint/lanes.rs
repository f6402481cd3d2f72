//! Lane-parallel evaluation: one behaviour function on several states at
//! once.
//!
//! `#[constraint]` emits, besides the scalar [`Constraint::eval`], the same
//! straight-line program generic over a number type `L: Lanes`
//! ([`Constraint::eval_lanes`]): every `f64` of the program becomes an `L`
//! holding that quantity for `L::WIDTH` independent states (forces), and
//! every operation acts lane by lane. The batched energy-force kernel
//! ([`crate::force::EnergyForce`]) runs it on eight forces per AVX-512
//! register, or, on CPUs with AVX2 but not AVX-512, on four forces per
//! 256-bit register (`F64x4` in `force/energy/avx2.rs`: correctly rounded
//! square root and division, with `1/√s` as `√s · (1/s)`; see there).
//!
//! The arithmetic is the scalar program's (the same operations in the same
//! order, no fused multiply-adds), with one exception, the inverse square
//! root. Where the program needs both `√s` and `1/√s` (a norm and a
//! division by it: `l/|l|`, the direction of a spring), or `1/√s` alone,
//! the lanes ask for [`Lanes::sqrt_rsqrt`] / [`Lanes::rsqrt`], which on
//! AVX2 are `√s` and `√s · (1/s)` (the root and the division side by side;
//! the single-precision estimate and its extra Newton step measured
//! slower), and on AVX-512 the
//! hardware estimate `y₀ = rsqrt14(s)` (relative error
//! `≤ 2⁻¹⁴`) refined by two Newton steps
//!
//! ```text
//! y ← y (3/2 − (s/2 · y) · y)      (one fused multiply-add) relative error e → 3/2 e² + rounding:  2⁻¹⁴ → 2⁻²⁷ → 2⁻⁵²
//! √s = s · y
//! ```
//!
//! instead of a square root and a division, which would bound the kernel by
//! their latency and throughput. The result agrees with the correctly
//! rounded `1/√s` to about one unit in the last place (a few in the
//! quantities computed from it), not bit for bit — the accuracy of the
//! hand-written spring kernel, which does the same. The product is formed
//! as `(s/2 · y) · y`, never `y²`, so no intermediate overflows for tiny
//! `s`. Lanes whose `s` is outside `[2⁻¹⁰⁰⁰, 2¹⁰⁰⁰]` — zero, subnormal,
//! negative, huge, infinite or NaN, the singular points — take the exact
//! `√s` and `1/√s` instead, so a singular lane gives exactly the scalar
//! program's `inf`/`NaN` (which the system then refuses with
//! [`SimError::SingularForce`](crate::SimError::SingularForce)).
//!
//! The `f64` implementation is the scalar program exactly (`1/√s` by a
//! square root and a division): it is what the tests compare against
//! `eval`, and the lane program for one state.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The comparison of an `if a op b { … } else { … }` of a behaviour
/// function, for [`Lanes::select`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cmp {
    /// `a < b`
    Lt,
    /// `a <= b`
    Le,
    /// `a > b`
    Gt,
    /// `a >= b`
    Ge,
    /// `a == b`
    Eq,
    /// `a != b`
    Ne,
}

impl Cmp {
    /// The comparison on two numbers (false when either is NaN, except `Ne`).
    #[inline(always)]
    pub fn holds(self, a: f64, b: f64) -> bool {
        match self {
            Cmp::Lt => a < b,
            Cmp::Le => a <= b,
            Cmp::Gt => a > b,
            Cmp::Ge => a >= b,
            Cmp::Eq => a == b,
            Cmp::Ne => a != b,
        }
    }
}

/// A number type holding [`WIDTH`](Lanes::WIDTH) `f64` lanes, with the
/// operations of the compiler's programs acting lane by lane.
///
/// Every method is meant to be inlined into the caller (the vector kernels
/// are compiled with the instruction set they use, and the methods are
/// `#[inline(always)]` so that the intrinsics inline into them).
pub trait Lanes:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Number of lanes.
    const WIDTH: usize;
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// `√x`, correctly rounded.
    fn sqrt(self) -> Self;
    /// `1/√x` (see the module docs for the accuracy).
    fn rsqrt(self) -> Self;
    /// `(√x, 1/√x)` (see the module docs for the accuracy).
    fn sqrt_rsqrt(self) -> (Self, Self);
    /// `|x|`.
    fn abs(self) -> Self;
    /// `|x|` with the sign bit of `sign` ([`f64::copysign`], signed zeros
    /// and NaN included). The default goes lane by lane.
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        self.zip(sign, f64::copysign)
    }
    /// `f` on every lane (the transcendental functions).
    fn map(self, f: impl Fn(f64) -> f64) -> Self;
    /// `f` on every pair of lanes.
    fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self;
    /// Lane by lane, `then` where `a op b` holds and `otherwise` elsewhere.
    fn select(op: Cmp, a: Self, b: Self, then: Self, otherwise: Self) -> Self;
    /// `self · b + c`. The compiler writes a sum of a product of its own
    /// this way. The AVX2 lanes fuse it (one rounding); the default, which
    /// `f64` (the scalar program's arithmetic) and the AVX-512 lanes keep,
    /// rounds twice.
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        self * b + c
    }
    /// `self · b − c`, as [`mul_add`](Lanes::mul_add).
    #[inline(always)]
    fn mul_sub(self, b: Self, c: Self) -> Self {
        self * b - c
    }
    /// `c − self · b`, as [`mul_add`](Lanes::mul_add).
    #[inline(always)]
    fn neg_mul_add(self, b: Self, c: Self) -> Self {
        c - self * b
    }
}

impl Lanes for f64 {
    const WIDTH: usize = 1;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn rsqrt(self) -> Self {
        1.0 / f64::sqrt(self)
    }
    #[inline(always)]
    fn sqrt_rsqrt(self) -> (Self, Self) {
        let s = f64::sqrt(self);
        (s, 1.0 / s)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        f(self)
    }
    #[inline(always)]
    fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        f(self, other)
    }
    #[inline(always)]
    fn select(op: Cmp, a: Self, b: Self, then: Self, otherwise: Self) -> Self {
        if op.holds(a, b) {
            then
        } else {
            otherwise
        }
    }
}

/// The lane-parallel counterpart of [`ConstraintEval`](super::ConstraintEval):
/// `c[k]`, `jac[k][i][a] = ∂C_k/∂x_{i,a}` and `cdot[k]`, each holding
/// `L::WIDTH` states.
#[derive(Clone, Copy, Debug)]
pub struct LaneEval<L, const N: usize, const D: usize> {
    /// `C_k`.
    pub c: [L; D],
    /// `∂C_k/∂x_{i,a}`, by component `k`, particle `i` and axis `a`.
    pub jac: [[[L; 3]; N]; D],
    /// `Ċ_k`.
    pub cdot: [L; D],
}

impl<L: Lanes, const N: usize, const D: usize> LaneEval<L, N, D> {
    /// The damped energy force's terms lane by lane (reference eq. 2,
    /// `EnergyForce::terms`' arithmetic): `s_k = −ks C_k − kd Ċ_k`,
    /// `T_ia = Σ_k s_k J_kia`, summed in `k` order.
    #[inline(always)]
    pub fn terms(&self, ks: L, kd: L) -> [[L; 3]; N] {
        let s: [L; D] = std::array::from_fn(|k| -ks * self.c[k] - kd * self.cdot[k]);
        std::array::from_fn(|i| {
            std::array::from_fn(|a| {
                let mut sum = self.jac[0][i][a] * s[0];
                for (jac, s) in self.jac.iter().zip(&s).skip(1) {
                    sum = sum + jac[i][a] * *s;
                }
                sum
            })
        })
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx512::F64x8;

/// Eight lanes in one AVX-512 register.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{Cmp, Lanes};
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Neg, Sub};

    /// Eight `f64` lanes (AVX-512F).
    ///
    /// Crate-private on purpose: its operations execute AVX-512
    /// instructions, so a value may only exist where the CPU has AVX-512F
    /// (the kernels check [`crate::layout::avx512::available`] first), and
    /// they are fast only inlined into a function compiled with the
    /// feature.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct F64x8(pub(crate) __m512d);

    macro_rules! binary {
        ($tr:ident, $m:ident, $op:ident) => {
            impl $tr for F64x8 {
                type Output = F64x8;
                #[inline(always)]
                fn $m(self, o: F64x8) -> F64x8 {
                    // SAFETY: an F64x8 exists only where AVX-512F is present.
                    F64x8(unsafe { $op(self.0, o.0) })
                }
            }
        };
    }
    binary!(Add, add, _mm512_add_pd);
    binary!(Sub, sub, _mm512_sub_pd);
    binary!(Mul, mul, _mm512_mul_pd);
    binary!(Div, div, _mm512_div_pd);

    impl Neg for F64x8 {
        type Output = F64x8;
        #[inline(always)]
        fn neg(self) -> F64x8 {
            // SAFETY: as above. Flipping the sign bit is the scalar `-x`
            // (also for zeros and NaN).
            F64x8(unsafe {
                _mm512_castsi512_pd(_mm512_xor_si512(
                    _mm512_castpd_si512(self.0),
                    _mm512_set1_epi64(i64::MIN),
                ))
            })
        }
    }

    impl F64x8 {
        /// The lanes as an array.
        #[inline(always)]
        pub(crate) fn to_array(self) -> [f64; 8] {
            let mut out = [0.0; 8];
            // SAFETY: as above; `out` holds 8 numbers.
            unsafe { _mm512_storeu_pd(out.as_mut_ptr(), self.0) };
            out
        }

        /// Lanes from an array.
        ///
        /// # Safety
        /// The CPU has AVX-512F.
        #[inline(always)]
        pub(crate) unsafe fn from_array(a: [f64; 8]) -> F64x8 {
            // SAFETY: AVX-512F (caller); `a` holds 8 numbers.
            F64x8(unsafe { _mm512_loadu_pd(a.as_ptr()) })
        }

        /// The lanes where `lo ≤ x ≤ hi` (false for NaN).
        #[inline(always)]
        fn within(self, lo: f64, hi: f64) -> __mmask8 {
            // SAFETY: as above.
            unsafe {
                _mm512_cmp_pd_mask::<_CMP_GE_OQ>(self.0, _mm512_set1_pd(lo))
                    & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(self.0, _mm512_set1_pd(hi))
            }
        }

        /// `1/√x` by the estimate and two Newton steps (module docs); the
        /// mask of the lanes where that is valid.
        #[inline(always)]
        fn newton_rsqrt(self) -> (F64x8, __mmask8) {
            // 2^±1000: far from underflow of s/2 · y and overflow of y.
            const LO: f64 = 9.332636185032189e-302;
            const HI: f64 = 1.0715086071862673e301;
            // SAFETY: as above.
            unsafe {
                let half = _mm512_mul_pd(self.0, _mm512_set1_pd(0.5));
                let three_halves = _mm512_set1_pd(1.5);
                let mut y = _mm512_rsqrt14_pd(self.0);
                for _ in 0..2 {
                    let hy = _mm512_mul_pd(half, y);
                    y = _mm512_mul_pd(y, _mm512_fnmadd_pd(hy, y, three_halves));
                }
                (F64x8(y), self.within(LO, HI))
            }
        }
    }

    impl Lanes for F64x8 {
        const WIDTH: usize = 8;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: as above.
            F64x8(unsafe { _mm512_set1_pd(x) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: as above.
            F64x8(unsafe { _mm512_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn rsqrt(self) -> Self {
            self.sqrt_rsqrt().1
        }
        #[inline(always)]
        fn sqrt_rsqrt(self) -> (Self, Self) {
            let (y, ok) = self.newton_rsqrt();
            // √x ≈ x y, corrected once by the residual x − (x y)²
            // (Heron's step with fused multiply-adds): nearly correctly
            // rounded, so that C = |l| − r keeps its digits.
            let s = self * y;
            // SAFETY: as above.
            let (s, y) = unsafe {
                let residual = _mm512_fnmadd_pd(s.0, s.0, self.0);
                let s = _mm512_fmadd_pd(residual, _mm512_mul_pd(y.0, _mm512_set1_pd(0.5)), s.0);
                // And 1/√x by the residual 1 − √x y of the corrected root.
                let e = _mm512_fnmadd_pd(s, y.0, _mm512_set1_pd(1.0));
                (F64x8(s), F64x8(_mm512_fmadd_pd(y.0, e, y.0)))
            };
            if ok == 0xFF {
                return (s, y);
            }
            // A singular or extreme lane: the exact √s and 1/√s there.
            let exact = self.sqrt();
            let inv = F64x8::splat(1.0) / exact;
            // SAFETY: as above.
            unsafe {
                (
                    F64x8(_mm512_mask_blend_pd(ok, exact.0, s.0)),
                    F64x8(_mm512_mask_blend_pd(ok, inv.0, y.0)),
                )
            }
        }
        #[inline(always)]
        fn abs(self) -> Self {
            // SAFETY: as above. Clearing the sign bit is `f64::abs`.
            F64x8(unsafe {
                _mm512_castsi512_pd(_mm512_and_si512(
                    _mm512_castpd_si512(self.0),
                    _mm512_set1_epi64(i64::MAX),
                ))
            })
        }
        #[inline(always)]
        fn copysign(self, sign: Self) -> Self {
            // SAFETY: as above. The magnitude bits of `self`, the sign bit
            // of `sign` (a bitwise select: imm 0xE4 is `(a & c) | (b & !c)`
            // with `c` the magnitude mask).
            F64x8(unsafe {
                _mm512_castsi512_pd(_mm512_ternarylogic_epi64::<0xE4>(
                    _mm512_castpd_si512(self.0),
                    _mm512_castpd_si512(sign.0),
                    _mm512_set1_epi64(i64::MAX),
                ))
            })
        }
        #[inline(always)]
        fn map(self, f: impl Fn(f64) -> f64) -> Self {
            // SAFETY: as above.
            unsafe { F64x8::from_array(self.to_array().map(f)) }
        }
        #[inline(always)]
        fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
            let (a, b) = (self.to_array(), other.to_array());
            // SAFETY: as above.
            unsafe { F64x8::from_array(std::array::from_fn(|i| f(a[i], b[i]))) }
        }
        #[inline(always)]
        fn select(op: Cmp, a: Self, b: Self, then: Self, otherwise: Self) -> Self {
            // SAFETY: as above. The predicates are the scalar operators':
            // ordered (false on NaN) except `!=`, which is unordered.
            unsafe {
                let m = match op {
                    Cmp::Lt => _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a.0, b.0),
                    Cmp::Le => _mm512_cmp_pd_mask::<_CMP_LE_OQ>(a.0, b.0),
                    Cmp::Gt => _mm512_cmp_pd_mask::<_CMP_GT_OQ>(a.0, b.0),
                    Cmp::Ge => _mm512_cmp_pd_mask::<_CMP_GE_OQ>(a.0, b.0),
                    Cmp::Eq => _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(a.0, b.0),
                    Cmp::Ne => _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(a.0, b.0),
                };
                F64x8(_mm512_mask_blend_pd(m, otherwise.0, then.0))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::{
        Angle, Constraint, ConstraintEval, Distance, MovingPin, PointOnCircle, TetrahedronVolume,
        TriangleArea,
    };
    use crate::Vec3;

    /// xorshift64: a small deterministic generator in [−1, 1).
    fn rng(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    const WIDTH: usize = 8;

    /// Lane `j` of a lane program's output as a [`ConstraintEval`].
    fn lane<L: Lanes, const N: usize, const D: usize>(
        e: &LaneEval<L, N, D>,
        get: impl Fn(L) -> f64,
    ) -> ConstraintEval<N, D> {
        let mut out = ConstraintEval::<N, D>::default();
        for k in 0..D {
            out.c[k] = get(e.c[k]);
            out.cdot[k] = get(e.cdot[k]);
            for i in 0..N {
                out.jac[k][i] = Vec3::new(
                    get(e.jac[k][i][0]),
                    get(e.jac[k][i][1]),
                    get(e.jac[k][i][2]),
                );
            }
        }
        out
    }

    /// Every number of `a` against `b`, to `tol` of the largest magnitude of
    /// the same quantity (the value, a Jacobian row, `Ċ`): the lane program
    /// differs from `eval` by a few roundings (`1/√s` by Newton steps, a
    /// product by `1/q` for a division by `q`), which cancellation in a
    /// later difference may make large relative to a small entry, not to
    /// the row.
    fn close<const N: usize, const D: usize>(
        a: &ConstraintEval<N, D>,
        b: &ConstraintEval<N, D>,
        tol: f64,
        what: &str,
    ) {
        let near = |x: f64, y: f64, scale: f64| (x - y).abs() <= tol * scale.max(1.0);
        for k in 0..D {
            assert!(
                near(a.c[k], b.c[k], a.c[k].abs()),
                "{what}: C {a:?} vs {b:?}"
            );
            assert!(
                near(a.cdot[k], b.cdot[k], a.cdot[k].abs()),
                "{what}: Ċ {a:?} vs {b:?}"
            );
            let row = a.jac[k].iter().map(|j| j.amax()).fold(0.0, f64::max);
            for i in 0..N {
                for c in 0..3 {
                    assert!(
                        near(a.jac[k][i][c], b.jac[k][i][c], row),
                        "{what}: J {a:?} vs {b:?}"
                    );
                }
            }
        }
    }

    /// The force program ([`Constraint::force_lanes`] on `f64` lanes)
    /// against eq. 2 from `eval`, `T_i = Σ_k (−ks C_k − kd Ċ_k) J_ki`, for
    /// stiffness `ks` and damping `ks/20`.
    ///
    /// The force program regroups the same products (the Jacobian's common
    /// factor multiplied into the scale, the scale expanded over its roots:
    /// for a distance `−ks + (ks r |l| − kd l·l̇)/|l|²` in place of
    /// `(−ks (|l| − r) − kd l·l̇/|l|)/|l|`), so the two differ by a few
    /// roundings of the expanded monomials, whose sizes are bounded by
    /// `ks (|C| + Σ|p|) + kd |Ċ|` (the value's parts: `|l| ≤ |C| + r`)
    /// times the Jacobian row: the tolerance is 8 ε of that (2 ε was seen).
    fn force_close<C: Constraint<N, D>, const N: usize, const D: usize>(
        c: &C,
        e: &ConstraintEval<N, D>,
        (x, v, t): (&[Vec3; N], &[Vec3; N], f64),
        ks: f64,
    ) {
        let kd = ks / 20.0;
        let arr = |s: &[Vec3; N]| -> [[f64; 3]; N] { s.map(|p| [p.x, p.y, p.z]) };
        let got = C::force_lanes(|p| c.parameter(p), ks, kd, &arr(x), &arr(v), t)
            .expect("generated constraints have a force program");
        let params: f64 = c.parameters().iter().map(|p| p.abs()).sum();
        for (i, got) in got.iter().enumerate() {
            let mut want = Vec3::zeros();
            let mut size = 0.0;
            for k in 0..D {
                let s = -ks * e.c[k] - kd * e.cdot[k];
                want += e.jac[k][i] * s;
                let parts = ks * (e.c[k].abs() + params) + kd * e.cdot[k].abs();
                size += parts * e.jac[k][i].amax();
            }
            for a in 0..3 {
                let err = (got[a] - want[a]).abs();
                assert!(
                    err <= 8.0 * f64::EPSILON * size,
                    "{}: T[{i}][{a}] = {} against {} (size {size:e})",
                    C::NAME,
                    got[a],
                    want[a]
                );
            }
        }
        // The lane program's terms (`LaneEval::terms`, the kernels' path for
        // a constraint without a force program) are eq. 2's own arithmetic
        // on the lane program's C, J, Ċ.
        let le = C::eval_lanes(|p| c.parameter(p), &arr(x), &arr(v), t)
            .expect("generated constraints have a lane program");
        let lanes = le.terms(ks, kd);
        for (i, lane) in lanes.iter().enumerate() {
            let mut want = Vec3::zeros();
            for k in 0..D {
                let jac = Vec3::from(le.jac[k][i]);
                want += jac * (-ks * le.c[k] - kd * le.cdot[k]);
            }
            assert!(
                (0..3).all(|a| lane[a] == want[a]),
                "{}: LaneEval::terms {:?} against {want:?}",
                C::NAME,
                lane
            );
        }
        for (i, m) in C::MIRRORS.iter().enumerate() {
            if let Some(j) = *m {
                let neg = got[j].map(|x| (-x).to_bits());
                assert_eq!(
                    got[i].map(f64::to_bits),
                    neg,
                    "{}: slot {i} mirrors {j}",
                    C::NAME
                );
            }
        }
    }

    /// The lane program against `eval` on random states: with `f64` lanes
    /// (the scalar arithmetic) and, where the CPU has it, eight AVX-512
    /// lanes of different constraints and states.
    fn check<C: Constraint<N, D>, const N: usize, const D: usize>(
        make: impl Fn(&mut dyn FnMut() -> f64) -> C,
        scale: f64,
    ) {
        let mut rnd = rng(0x9E37_79B9_7F4A_7C15);
        for _ in 0..250 {
            let cs: Vec<C> = (0..WIDTH).map(|_| make(&mut rnd)).collect();
            let mut state =
                || -> [Vec3; N] { std::array::from_fn(|_| Vec3::new(rnd(), rnd(), rnd()) * scale) };
            let xs: Vec<[Vec3; N]> = (0..WIDTH).map(|_| state()).collect();
            let vs: Vec<[Vec3; N]> = (0..WIDTH).map(|_| state()).collect();
            let t = 0.7;
            let scalar: Vec<ConstraintEval<N, D>> =
                (0..WIDTH).map(|j| cs[j].eval(&xs[j], &vs[j], t)).collect();
            for j in 0..WIDTH {
                let arr = |s: &[Vec3; N]| -> [[f64; 3]; N] { s.map(|p| [p.x, p.y, p.z]) };
                let e = C::eval_lanes(|p| cs[j].parameter(p), &arr(&xs[j]), &arr(&vs[j]), t)
                    .expect("generated constraints have a lane program");
                close(&scalar[j], &lane(&e, |x| x), 1e-14, C::NAME);
                force_close(&cs[j], &scalar[j], (&xs[j], &vs[j], t), 1.0 + j as f64);
            }
            #[cfg(target_arch = "x86_64")]
            if crate::layout::avx512::available() {
                // SAFETY: AVX-512F is present (checked just above).
                let pack =
                    |f: &dyn Fn(usize) -> f64| unsafe { F64x8::from_array(std::array::from_fn(f)) };
                let x: [[F64x8; 3]; N] =
                    std::array::from_fn(|i| [0, 1, 2].map(|c| pack(&|j| xs[j][i][c])));
                let v: [[F64x8; 3]; N] =
                    std::array::from_fn(|i| [0, 1, 2].map(|c| pack(&|j| vs[j][i][c])));
                let e = C::eval_lanes(|p| pack(&|j| cs[j].parameter(p)), &x, &v, F64x8::splat(t))
                    .expect("generated constraints have a lane program");
                for (j, scalar) in scalar.iter().enumerate() {
                    close(scalar, &lane(&e, |l| l.to_array()[j]), 1e-13, C::NAME);
                }
            }
        }
    }

    #[test]
    fn lane_programs_match_eval() {
        check(
            |r| Distance {
                particles: [0, 1],
                r: r().abs(),
            },
            1.0,
        );
        check(
            |r| TriangleArea {
                particles: [0, 1, 2],
                a0: r().abs(),
            },
            1.0,
        );
        check(
            |r| Angle {
                particles: [0, 1, 2],
                theta0: 1.0 + r(),
            },
            1.0,
        );
        check(
            |r| TetrahedronVolume {
                particles: [0, 1, 2, 3],
                v0: 0.1 * r(),
            },
            1.0,
        );
        check(
            |r| PointOnCircle {
                particles: [0],
                cx: r(),
                cy: r(),
                cz: r(),
                nx: r(),
                ny: r(),
                nz: 1.5,
                r: 1.0 + 0.5 * r(),
            },
            2.0,
        );
        check(
            |r| MovingPin {
                particles: [0],
                cx: r(),
                cy: r(),
                cz: r(),
                r: 1.0 + 0.5 * r(),
                omega: 3.0 * r(),
            },
            1.0,
        );
        // Tiny and huge lengths: the Newton steps stay accurate over the
        // whole range where they are used.
        check(
            |r| Distance {
                particles: [0, 1],
                r: 1e-120 * r().abs(),
            },
            1e-120,
        );
        check(
            |r| Distance {
                particles: [0, 1],
                r: 1e140 * r().abs(),
            },
            1e140,
        );
    }

    /// A singular lane (coincident particles, or lengths where the
    /// estimate is not used) gives exactly the scalar program's values, the
    /// other lanes are unaffected.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn singular_and_extreme_lanes_take_the_exact_path() {
        if !crate::layout::avx512::available() {
            return;
        }
        let c = Distance {
            particles: [0, 1],
            r: 0.5,
        };
        // Offsets of b from a: regular, zero, |l|² zero, subnormal or
        // infinite, inf, NaN, and tiny but still in the range of the
        // estimate (|l|² = 1e-300 > 2⁻¹⁰⁰⁰).
        let offsets = [
            0.3,
            0.0,
            1e-170,
            1e-160,
            1e160,
            f64::INFINITY,
            f64::NAN,
            1e-150,
        ];
        let a = Vec3::zeros();
        let v = [Vec3::new(0.1, 0.2, 0.3), Vec3::new(-0.3, 0.1, 0.0)];
        // SAFETY: AVX-512F is present (checked above).
        let pack = |f: &dyn Fn(usize) -> f64| unsafe { F64x8::from_array(std::array::from_fn(f)) };
        let b = |j: usize| a + Vec3::new(offsets[j], 0.0, 0.0);
        let x = [
            [0, 1, 2].map(|c| pack(&|_| a[c])),
            [0, 1, 2].map(|c| pack(&|j| b(j)[c])),
        ];
        let vl = [0, 1].map(|i| [0, 1, 2].map(|c| pack(&|_| v[i][c])));
        let e = Distance::eval_lanes(|_| F64x8::splat(c.r), &x, &vl, F64x8::splat(0.0))
            .expect("a lane program");
        for (j, offset) in offsets.iter().enumerate() {
            let scalar = c.eval(&[a, b(j)], &v, 0.0);
            let got = lane(&e, |l| l.to_array()[j]);
            assert_eq!(got.is_finite(), scalar.is_finite(), "offset {offset}");
            if !(1e-155..=1e150).contains(&offset.abs()) {
                // The exact path: the same bits (NaN compared as NaN).
                let bits = |e: &ConstraintEval<2, 1>| {
                    let mut v = vec![e.c[0].to_bits(), e.cdot[0].to_bits()];
                    v.extend(e.jac[0].iter().flat_map(|j| j.iter().map(|x| x.to_bits())));
                    v
                };
                let canon = |v: Vec<u64>| -> Vec<u64> {
                    v.into_iter()
                        .map(|b| if f64::from_bits(b).is_nan() { 0 } else { b })
                        .collect()
                };
                assert_eq!(canon(bits(&got)), canon(bits(&scalar)), "offset {offset}");
            } else {
                close(&scalar, &got, 1e-13, "extreme lane");
            }
        }
    }
}
