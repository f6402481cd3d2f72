//! The AVX2 form of the batched energy-force kernel ([`super::batch`]):
//! four forces of a piece per 256-bit register, through the lane program
//! the compiler generates ([`Constraint::eval_lanes`]), for CPUs without
//! AVX-512 (AMD Zen 1–4, Intel client cores).
//!
//! # The lanes
//!
//! [`F64x4`] is the [`Lanes`] type of four `f64` in a `__m256d`, with the
//! arithmetic of the scalar program lane by lane: no fused multiply-adds,
//! correctly rounded `√` and `/`. For a norm and a division by it the lane
//! program asks for `(√s, 1/√s)` ([`Lanes::sqrt_rsqrt`]), which here is
//! `q = √s, 1/q` exactly, so four lanes compute the same bits as the lane
//! program on `f64` (the scalar `eval` up to the products by `1/q` it has
//! in place of divisions by `q`), singular points included: a zero-length
//! spring gives the scalar program's `inf`/`NaN`, which the system refuses
//! with [`SimError::SingularForce`](crate::SimError::SingularForce).
//!
//! Why not the single-precision estimate `rsqrtps` and Newton steps, as the
//! AVX-512 lanes use `rsqrt14`: on the AMD Zen 3 this was written on, with
//! the estimate (`f32(s)`, `rsqrtps`, two Newton steps, Heron's correction
//! of the root and of its inverse by fused multiply-adds, an exact fallback
//! outside `f32`'s normal range) the benchmark `spring_force` took 1.39–1.57×
//! the hand-written kernel's time, and with the exact `√` and `/` 1.19–1.33×
//! (thread CPU time, medians of 21 interleaved repetitions each, two runs,
//! load 3.7). The square root and the division run in their own unit,
//! beside the multiply and add pipes that the loads' transpositions and the
//! program keep busy; the estimate adds about twenty operations to those
//! pipes and a longer dependence chain.
//!
//! # A chunk
//!
//! Forces `k … k + 3` of a piece read particles `p_i(0) + k … + 3` for
//! every slot `i`: 12 consecutive numbers of the position (and velocity)
//! array, three registers `[x₀ y₀ z₀ x₁] [y₁ z₁ x₂ y₂] [z₂ x₃ y₃ z₃]`,
//! transposed by blends and shuffles into `[x, y, z]` lanes ([`soa4`]).
//! The lane program gives `C`, `J` and `Ċ` of the four forces, then
//!
//! ```text
//! s_k = −ks C_k − kd Ċ_k,    T_i = Σ_k s_k J_ki          (the terms of EnergyForce::terms)
//! ```
//!
//! interleaved back into storage order ([`interleave4`]) and stored in the
//! piece's term buffer. `ks`, `kd` and the parameters are splatted from
//! the piece's copy of its first force when the piece is uniform, gathered
//! lane by lane from the group otherwise. A partial last chunk is copied
//! into a small buffer whose unused lanes repeat the first lane's state
//! (nothing past the piece is read); those lanes' terms are never added.
//!
//! # Scatter
//!
//! After the piece, its terms are added into the accumulators in `N`
//! contiguous sweeps, one per particle slot, as the portable kernel does
//! ([`super::batch`]): within a sweep the particles are distinct and
//! consecutive, and the sweeps run one after the other, so they are correct
//! when the ranges overlap (a chain's `b` is the next link's `a`). (Summing
//! the near slots in registers by shifts, as on AVX-512, measured 1.9–2.2×
//! the hand-written time here against 1.5–1.6× for the sweeps, both with
//! the estimate.) A piece writes only its own particles.

use super::batch::{Piece, PIECE};
use super::EnergyForce;
use crate::constraint::{Cmp, Constraint, Lanes};
use crate::layout;
use crate::Vec3;
use std::arch::x86_64::*;
use std::mem::MaybeUninit;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Forces per chunk: one 256-bit register of `f64`.
pub(super) const W: usize = 4;

/// Whether the CPU has AVX2, which [`F64x4`] and [`piece_add`] use
/// (cached by the standard library).
#[inline]
pub(crate) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// Four `f64` lanes (AVX2).
///
/// Crate-private on purpose: its operations execute AVX instructions, so a
/// value may only exist where the CPU has AVX2 (the kernels check
/// [`available`] first), and they are fast only inlined into a function
/// compiled with the feature.
#[derive(Clone, Copy, Debug)]
pub(crate) struct F64x4(pub(crate) __m256d);

macro_rules! binary {
    ($tr:ident, $m:ident, $op:ident) => {
        impl $tr for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $m(self, o: F64x4) -> F64x4 {
                // SAFETY: an F64x4 exists only where AVX2 is present.
                F64x4(unsafe { $op(self.0, o.0) })
            }
        }
    };
}
binary!(Add, add, _mm256_add_pd);
binary!(Sub, sub, _mm256_sub_pd);
binary!(Mul, mul, _mm256_mul_pd);
binary!(Div, div, _mm256_div_pd);

impl Neg for F64x4 {
    type Output = F64x4;
    #[inline(always)]
    fn neg(self) -> F64x4 {
        // SAFETY: as above. Flipping the sign bit is the scalar `-x` (also
        // for zeros and NaN).
        F64x4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
}

impl F64x4 {
    /// The lanes as an array.
    #[inline(always)]
    pub(crate) fn to_array(self) -> [f64; W] {
        let mut out = [0.0; W];
        // SAFETY: as above; `out` holds 4 numbers.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), self.0) };
        out
    }

    /// Lanes from an array.
    ///
    /// # Safety
    /// The CPU has AVX2.
    #[inline(always)]
    pub(crate) unsafe fn from_array(a: [f64; W]) -> F64x4 {
        // SAFETY: AVX (caller); `a` holds 4 numbers.
        F64x4(unsafe { _mm256_loadu_pd(a.as_ptr()) })
    }
}

impl Lanes for F64x4 {
    const WIDTH: usize = W;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        // SAFETY: as above.
        F64x4(unsafe { _mm256_set1_pd(x) })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: as above.
        F64x4(unsafe { _mm256_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn rsqrt(self) -> Self {
        F64x4::splat(1.0) / self.sqrt()
    }
    #[inline(always)]
    fn sqrt_rsqrt(self) -> (Self, Self) {
        // Exactly as `f64` lanes (module docs: measured faster here than
        // the estimate and Newton steps).
        let q = self.sqrt();
        (q, F64x4::splat(1.0) / q)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        // SAFETY: as above. Clearing the sign bit is `f64::abs`.
        F64x4(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        // SAFETY: as above.
        unsafe { F64x4::from_array(self.to_array().map(f)) }
    }
    #[inline(always)]
    fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let (a, b) = (self.to_array(), other.to_array());
        // SAFETY: as above.
        unsafe { F64x4::from_array(std::array::from_fn(|i| f(a[i], b[i]))) }
    }
    #[inline(always)]
    fn select(op: Cmp, a: Self, b: Self, then: Self, otherwise: Self) -> Self {
        // SAFETY: as above. The predicates are the scalar operators':
        // ordered (false on NaN) except `!=`, which is unordered.
        unsafe {
            let m = match op {
                Cmp::Lt => _mm256_cmp_pd::<_CMP_LT_OQ>(a.0, b.0),
                Cmp::Le => _mm256_cmp_pd::<_CMP_LE_OQ>(a.0, b.0),
                Cmp::Gt => _mm256_cmp_pd::<_CMP_GT_OQ>(a.0, b.0),
                Cmp::Ge => _mm256_cmp_pd::<_CMP_GE_OQ>(a.0, b.0),
                Cmp::Eq => _mm256_cmp_pd::<_CMP_EQ_OQ>(a.0, b.0),
                Cmp::Ne => _mm256_cmp_pd::<_CMP_NEQ_UQ>(a.0, b.0),
            };
            F64x4(_mm256_blendv_pd(otherwise.0, then.0, m))
        }
    }
}

/// `[x, y, z]` of the 4 vectors stored in `r = [x₀ y₀ z₀ x₁] [y₁ z₁ x₂ y₂]
/// [z₂ x₃ y₃ z₃]`.
#[inline]
#[target_feature(enable = "avx2")]
fn soa4([r0, r1, r2]: [__m256d; 3]) -> [__m256d; 3] {
    // By 128-bit halves: r₀ = A₀A₁, r₁ = B₀B₁, r₂ = C₀C₁.
    let a0b1 = _mm256_blend_pd::<0b1100>(r0, r1); // x₀ y₀ x₂ y₂
    let a1c0 = _mm256_permute2f128_pd::<0x21>(r0, r2); // z₀ x₁ z₂ x₃
    let b0c1 = _mm256_blend_pd::<0b1100>(r1, r2); // y₁ z₁ y₃ z₃
    [
        _mm256_shuffle_pd::<0b1010>(a0b1, a1c0),
        _mm256_shuffle_pd::<0b0101>(a0b1, b0c1),
        _mm256_shuffle_pd::<0b1010>(a1c0, b0c1),
    ]
}

/// The inverse of [`soa4`]: the 4 vectors `[x, y, z]` in storage order.
#[inline]
#[target_feature(enable = "avx2")]
fn interleave4([x, y, z]: [__m256d; 3]) -> [__m256d; 3] {
    let xy = _mm256_shuffle_pd::<0b0000>(x, y); // x₀ y₀ x₂ y₂
    let zx = _mm256_shuffle_pd::<0b1010>(z, x); // z₀ x₁ z₂ x₃
    let yz = _mm256_shuffle_pd::<0b1111>(y, z); // y₁ z₁ y₃ z₃
    [
        _mm256_permute2f128_pd::<0x20>(xy, zx),
        _mm256_blend_pd::<0b1100>(yz, xy),
        _mm256_permute2f128_pd::<0x31>(zx, yz),
    ]
}

/// The 4 vectors from `p` (12 numbers) as `[x, y, z]` lanes; of a partial
/// chunk (`m < 4`) only the first `m` are read, the rest repeat the first.
///
/// # Safety
/// AVX2, and `p` valid for reading `3 m` numbers.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn load4(p: *const f64, m: usize) -> [F64x4; 3] {
    let regs = if m >= W {
        // SAFETY: 12 readable numbers (caller).
        unsafe { [0, 4, 8].map(|o| _mm256_loadu_pd(p.add(o))) }
    } else {
        let mut buf = [0.0; 3 * W];
        for j in 0..W {
            let from = if j < m { 3 * j } else { 0 };
            for c in 0..3 {
                // SAFETY: from + c < 3 m (caller).
                buf[3 * j + c] = unsafe { *p.add(from + c) };
            }
        }
        // SAFETY: buf holds 12 numbers.
        unsafe { [0, 4, 8].map(|o| _mm256_loadu_pd(buf.as_ptr().add(o))) }
    };
    soa4(regs).map(F64x4)
}

/// Four per-lane numbers, lane `j` from `f(j)`.
#[inline(always)]
fn gather(f: impl Fn(usize) -> f64) -> F64x4 {
    // SAFETY: only called from this module's AVX2 code.
    unsafe { F64x4::from_array(std::array::from_fn(f)) }
}

/// Add the forces of `piece` (positions `x`, velocities `v` of the whole
/// system as flat numbers, time `t`) into the window `f` of the
/// accumulators that starts at particle `base`. False, with nothing
/// written, when the constraint has no lane program (a hand-written
/// [`Constraint`]); then the caller evaluates the piece force by force.
/// The chunks and the scatter are described in the module docs.
///
/// # Safety
/// AVX2, and the piece's particles `p_i(0) + k`, `k < len`, within `x`
/// and `v`, and within the window (not shared with another thread).
#[target_feature(enable = "avx2")]
pub(super) unsafe fn piece_add<C: Constraint<N, D>, const N: usize, const D: usize>(
    piece: &Piece<C, N, D>,
    forces: &[EnergyForce<C, N, D>],
    (x, v, t): (&[f64], &[f64], f64),
    base: usize,
    f: &mut [Vec3],
) -> bool {
    let len = (piece.len as usize).min(PIECE);
    let head = &piece.head;
    let p0 = head.particles;
    for &p in &p0 {
        // The reads and writes below go through raw pointers: the piece
        // must lie in the state and in the window.
        assert!(
            3 * (p + len) <= x.len().min(v.len()) && p >= base && p - base + len <= f.len(),
            "piece outside the state or the window"
        );
    }
    let time = F64x4::splat(t);
    let zero = F64x4::splat(0.0);
    // The terms T_i of the piece's forces, in storage order; chunk k
    // writes numbers 3k … 3k + 11 of each slot (all of 0 … 3 len − 1 are
    // written before the sweeps read them).
    let mut terms = [[MaybeUninit::<f64>::uninit(); 3 * (PIECE + W)]; N];
    let mut k = 0;
    while k < len {
        let m = (len - k).min(W);
        let (mut xs, mut vs) = ([[zero; 3]; N], [[zero; 3]; N]);
        for i in 0..N {
            let at = 3 * (p0[i] + k);
            // SAFETY: AVX2 (caller); 3 m numbers from particle p0[i] + k
            // are inside x and v (asserted above).
            unsafe {
                xs[i] = load4(x.as_ptr().add(at), m);
                vs[i] = load4(v.as_ptr().add(at), m);
            }
        }
        let (ks, kd, e) = if piece.uniform {
            let c = &head.constraint;
            let e = C::eval_lanes(|p| F64x4::splat(c.parameter(p)), &xs, &vs, time);
            (F64x4::splat(head.ks), F64x4::splat(head.kd), e)
        } else {
            let lane = |j: usize| &forces[piece.at(k + j.min(m - 1))];
            let e = C::eval_lanes(
                |p| gather(|j| lane(j).constraint.parameter(p)),
                &xs,
                &vs,
                time,
            );
            (gather(|j| lane(j).ks), gather(|j| lane(j).kd), e)
        };
        let Some(e) = e else {
            return false;
        };
        // EnergyForce::terms, lane by lane: s_k = −ks C_k − kd Ċ_k,
        // T_i = Σ_k s_k J_ki, back in storage order.
        let mut s = [zero; D];
        for (s, (c, cdot)) in s.iter_mut().zip(e.c.iter().zip(&e.cdot)) {
            *s = -ks * *c - kd * *cdot;
        }
        for (i, terms) in terms.iter_mut().enumerate() {
            let mut t = [zero.0; 3];
            for (a, t) in t.iter_mut().enumerate() {
                let mut sum = e.jac[0][i][a] * s[0];
                #[allow(clippy::needless_range_loop)] // (zip + skip: not inlined)
                for c in 1..D {
                    sum = sum + e.jac[c][i][a] * s[c];
                }
                *t = sum.0;
            }
            let out = terms.as_mut_ptr().cast::<f64>();
            for (r, t) in interleave4(t).into_iter().enumerate() {
                // SAFETY: 3k + 4r + 4 ≤ 3 (PIECE + W) (k < len ≤ PIECE).
                unsafe { _mm256_storeu_pd(out.add(3 * k + W * r), t) };
            }
        }
        k += W;
    }
    // One contiguous sweep per slot, the sweeps one after the other.
    let acc = layout::flat_mut(f);
    for (p, terms) in p0.iter().zip(&terms) {
        let at = 3 * (p - base);
        // SAFETY: the first 3 len numbers were written above.
        let terms = unsafe { std::slice::from_raw_parts(terms.as_ptr().cast::<f64>(), 3 * len) };
        for (a, t) in acc[at..at + 3 * len].iter_mut().zip(terms) {
            *a += t;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraint::{
        Angle, ConstraintEval, Distance, MovingPin, PointOnCircle, TetrahedronVolume, TriangleArea,
    };

    /// xorshift64: a small deterministic generator in [−1, 1).
    fn rng(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    fn pack(f: impl Fn(usize) -> f64) -> F64x4 {
        assert!(available());
        // SAFETY: AVX2 is present (asserted).
        unsafe { F64x4::from_array(std::array::from_fn(f)) }
    }

    /// Lane `j` of a lane program's output as a [`ConstraintEval`].
    fn lane<const N: usize, const D: usize>(
        e: &crate::constraint::LaneEval<F64x4, N, D>,
        j: usize,
    ) -> ConstraintEval<N, D> {
        let get = |l: F64x4| l.to_array()[j];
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

    /// A lane program's output on `f64` as a [`ConstraintEval`].
    fn lane_f64<const N: usize, const D: usize>(
        e: &crate::constraint::LaneEval<f64, N, D>,
    ) -> ConstraintEval<N, D> {
        let mut out = ConstraintEval::<N, D>::default();
        for k in 0..D {
            out.c[k] = e.c[k];
            out.cdot[k] = e.cdot[k];
            for i in 0..N {
                out.jac[k][i] = Vec3::new(e.jac[k][i][0], e.jac[k][i][1], e.jac[k][i][2]);
            }
        }
        out
    }

    /// Every number of an evaluation as bits (NaN as one value).
    fn bits<const N: usize, const D: usize>(e: &ConstraintEval<N, D>) -> Vec<u64> {
        let mut v: Vec<f64> = e.c.iter().chain(&e.cdot).copied().collect();
        v.extend(e.jac.iter().flatten().flat_map(|j| j.iter().copied()));
        v.into_iter()
            .map(|x| if x.is_nan() { 0 } else { x.to_bits() })
            .collect()
    }

    /// `a` against `b`, each number to `tol` of the largest magnitude of
    /// the same quantity (the value, a Jacobian row, `Ċ`; see the
    /// AVX-512 lanes' test in `constraint::lanes`: a few roundings differ,
    /// and a later difference may cancel them against a small entry).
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

    /// The lane program on four AVX2 lanes of different constraints and
    /// states against the scalar `eval` of each (to rounding: products by
    /// `1/q` for divisions by `q`) and against the lane program on `f64`
    /// (bit for bit).
    fn check<C: Constraint<N, D>, const N: usize, const D: usize>(
        make: impl Fn(&mut dyn FnMut() -> f64) -> C,
        scale: f64,
    ) {
        let mut rnd = rng(0x9E37_79B9_7F4A_7C15);
        for _ in 0..500 {
            let cs: Vec<C> = (0..W).map(|_| make(&mut rnd)).collect();
            let mut state =
                || -> [Vec3; N] { std::array::from_fn(|_| Vec3::new(rnd(), rnd(), rnd()) * scale) };
            let xs: Vec<[Vec3; N]> = (0..W).map(|_| state()).collect();
            let vs: Vec<[Vec3; N]> = (0..W).map(|_| state()).collect();
            let t = 0.7;
            let x: [[F64x4; 3]; N] =
                std::array::from_fn(|i| [0, 1, 2].map(|c| pack(|j| xs[j][i][c])));
            let v: [[F64x4; 3]; N] =
                std::array::from_fn(|i| [0, 1, 2].map(|c| pack(|j| vs[j][i][c])));
            let e = C::eval_lanes(|p| pack(|j| cs[j].parameter(p)), &x, &v, F64x4::splat(t))
                .expect("generated constraints have a lane program");
            for j in 0..W {
                let scalar = cs[j].eval(&xs[j], &vs[j], t);
                let got = lane(&e, j);
                close(&scalar, &got, 1e-14, C::NAME);
                // The same bits as the lane program on f64 (no estimate).
                let arr = |s: &[Vec3; N]| -> [[f64; 3]; N] { s.map(|p| [p.x, p.y, p.z]) };
                let one = C::eval_lanes(|p| cs[j].parameter(p), &arr(&xs[j]), &arr(&vs[j]), t)
                    .expect("a lane program");
                assert_eq!(bits(&got), bits(&lane_f64(&one)), "{}", C::NAME);
            }
        }
    }

    #[test]
    fn avx2_lane_programs_match_eval() {
        if !available() {
            return;
        }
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
        // Tiny and huge lengths.
        for scale in [1e-18, 1e-22, 1e18, 1e20, 1e-120, 1e140] {
            check(
                |r| Distance {
                    particles: [0, 1],
                    r: scale * r().abs(),
                },
                scale,
            );
        }
    }

    /// Singular and extreme lanes (coincident particles, lengths whose
    /// squares underflow or overflow, inf, NaN) beside regular ones: every
    /// lane the same bits as the lane program on `f64` and as finite as the
    /// scalar `eval`.
    #[test]
    fn singular_and_extreme_lanes_match_the_scalar_program() {
        if !available() {
            return;
        }
        let c = Distance {
            particles: [0, 1],
            r: 0.5,
        };
        let a = Vec3::zeros();
        let v = [Vec3::new(0.1, 0.2, 0.3), Vec3::new(-0.3, 0.1, 0.0)];
        let sets = [
            [0.3, 0.0, 1e-18, 1e-20],
            [1e-170, 1e18, 1e-160, 1e20],
            [1e160, 0.3, f64::INFINITY, f64::NAN],
            [-0.3, 1e-19, 2e19, 1e-200],
        ];
        for offsets in sets {
            let b = |j: usize| a + Vec3::new(offsets[j], 0.0, 0.0);
            let x = [
                [0, 1, 2].map(|c| pack(|_| a[c])),
                [0, 1, 2].map(|c| pack(|j| b(j)[c])),
            ];
            let vl = [0, 1].map(|i| [0, 1, 2].map(|c| pack(|_| v[i][c])));
            let e = Distance::eval_lanes(|_| F64x4::splat(c.r), &x, &vl, F64x4::splat(0.0))
                .expect("a lane program");
            for (j, offset) in offsets.iter().enumerate() {
                let scalar = c.eval(&[a, b(j)], &v, 0.0);
                let got = lane(&e, j);
                assert_eq!(got.is_finite(), scalar.is_finite(), "offset {offset}");
                let xb = b(j);
                let one = Distance::eval_lanes(
                    |_| c.r,
                    &[[a.x, a.y, a.z], [xb.x, xb.y, xb.z]],
                    &v.map(|v| [v.x, v.y, v.z]),
                    0.0,
                )
                .expect("a lane program");
                assert_eq!(bits(&got), bits(&lane_f64(&one)), "offset {offset}");
            }
        }
    }

    /// The transpositions against the storage order they stand for.
    #[test]
    fn transpositions_match_the_storage_order() {
        if !available() {
            return;
        }
        let stream: Vec<f64> = (0..24).map(|i| i as f64).collect();
        // SAFETY: AVX2 present (checked above); 12 numbers from 12.
        let cur = unsafe { [0, 4, 8].map(|r| _mm256_loadu_pd(stream.as_ptr().add(12 + r))) };
        let arr = |r: __m256d| F64x4(r).to_array();
        // SAFETY: as above.
        let soa = unsafe { soa4(cur) };
        for c in 0..3 {
            let want: [f64; 4] = std::array::from_fn(|k| stream[12 + 3 * k + c]);
            assert_eq!(arr(soa[c]), want, "coordinate {c}");
        }
        // SAFETY: as above.
        let back = unsafe { interleave4(soa) };
        for r in 0..3 {
            assert_eq!(arr(back[r]), arr(cur[r]), "register {r}");
        }
    }
}
