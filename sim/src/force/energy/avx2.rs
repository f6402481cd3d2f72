//! The AVX2 form of the batched energy-force kernel ([`super::batch`]):
//! four forces of a piece per 256-bit register, through the force program
//! the compiler generates ([`Constraint::force_lanes`]; a constraint
//! without one takes the portable kernel), for CPUs without AVX-512 (AMD
//! Zen 1–4, Intel client cores).
//!
//! # The lanes
//!
//! [`F64x4`] is the [`Lanes`] type of four `f64` in a `__m256d`, with the
//! arithmetic of the scalar program lane by lane, correctly rounded `√`
//! and `/`, except that the sums the compiler writes as fused
//! multiply-adds ([`Lanes::mul_add`]: where that does not lengthen the
//! dependence chain) are fused. For a norm and a division by it the lane
//! program asks for `(√s, 1/√s)` ([`Lanes::sqrt_rsqrt`]), which here is
//!
//! ```text
//! q = √s,   w = 1/s,   1/√s = q · w        for 2⁻¹⁰⁰⁰ ≤ s ≤ 2¹⁰⁰⁰ in every lane
//! q = √s,   1/√s = 1/q                    otherwise (exactly the f64 lane program)
//! ```
//!
//! so that the square root and the division both start from `s` and run
//! side by side, as in the hand-written spring kernel, instead of the
//! division waiting for the root. The kernel is bound by the latency of
//! a chunk's dependence chain (a chunk is some 150 operations, so few
//! chunks are in flight at once), and this takes the division's latency
//! off it (see the measurements under *Scatter*). Three correctly rounded
//! operations put `1/√s` within 1.5 units in the last place of the exact
//! value (the `f64` program's `1/q` is within 1); `√s` is correctly
//! rounded, so `C = |l| − r` has the `f64` program's bits. A test measures
//! both programs against the lane program on double-double numbers: the
//! lanes' largest error stays within twice the scalar program's. (One
//! correction by the residual `1 − q·y` with fused multiply-adds makes
//! `y` the `f64` program's `1/q` to rounding, but puts eight cycles back
//! on the chain: `spring_force` measured 1.18–1.21× the hand-written time
//! with it against 1.09–1.10× without, two runs each in turn.)
//! Inside the range `1/s` and the product are normal numbers; a chunk with
//! a lane outside it — zero, subnormal, huge, infinite or NaN: the
//! singular points — takes the exact operations, so a zero-length spring
//! gives the scalar program's `inf`/`NaN`, which the system refuses with
//! [`SimError::SingularForce`](crate::SimError::SingularForce).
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
//! transposed by blends and shuffles into `[x, y, z]` lanes
//! ([`layout::avx2::load_soa4`]). The force program gives the terms of the
//! four forces,
//!
//! ```text
//! s_k = −ks C_k − kd Ċ_k,    T_i = Σ_k s_k J_ki          (the terms of EnergyForce::terms)
//! ```
//!
//! as the compiler simplified them, each
//! interleaved back into storage order ([`layout::avx2::interleave4`]) and
//! stored in the piece's term buffer. `ks`, `kd` and the parameters are splatted from
//! the piece's copy of its first force when the piece is uniform, gathered
//! lane by lane from the group otherwise. A partial last chunk is copied
//! into a small buffer whose unused lanes repeat the first lane's state
//! (nothing past the piece is read); those lanes' terms are never added.
//!
//! # Scatter
//!
//! After the piece its terms are added into the accumulators, by slots
//! sorted by first particle and cut into *clusters* of slots whose first
//! particles are at most [`MERGE`] apart (a chain's or a grid row's `a` and
//! `b = a + d`, `d ≤ 16`; slots farther apart are clusters of their own).
//! A cluster is one sweep over its particles, `p₀ … p_last + len − 1`, each
//! accumulator read, added the sum of the cluster's terms at that particle
//! (the term buffers are padded with zeros, so a slot without a term there
//! adds zero) and written once. Adding slot by slot instead, a second
//! sweep would load, a few particles on, what the first had just stored:
//! loads that straddle two stores of another alignment, which the store
//! buffer does not forward.
//!
//! Measured with `SPRING_RATIO=5 cargo bench --bench spring_force` (thread
//! CPU time, batches of about 10 ms of each form alternating, medians of
//! the rounds' ratios; two builds run in turn, four times each, on an AMD
//! EPYC Zen 3 VM at load 1–1.5): generated / hand-written was 1.17–1.23
//! (median 1.19) before, with the exact `1/q` and slot-by-slot sweeps, and
//! 1.08–1.21 (median 1.13) with the clusters and `√s · (1/s)`. The ratio
//! follows the VM's speed, which swings by 1.7× within minutes: 1.08–1.10
//! when the hand-written kernel took 0.84–0.86 ms, 1.16–1.21 when it took
//! 0.53 ms, and 1.21–1.26 in three later runs at 0.48–0.51 ms. (Computing
//! `s = −ks C − kd Ċ` by one fused multiply-add instead, a step shorter on
//! the chain, measured 1.30 against 1.23 in alternation: the kernel is
//! sensitive to code layout beyond what the chain predicts.) Still short
//! of the 1.05 target. (Two chunks per iteration of the chunk loop, to
//! interleave two dependence chains, measured 1.21–1.24 against 1.24
//! without: not kept. Written with closures instead of inline code it took
//! 1.58: a closure does not get the enclosing function's target features,
//! so the lane arithmetic inside it is not inlined.) What is left is mostly
//! the per-slot transposition of the loads and the term buffer, where the
//! hand-written kernel reads coordinate arrays transposed once per
//! particle and sums near slots in registers.
//!
//! A slot whose Jacobian is exactly the negation of another's
//! ([`Constraint::MIRRORS`]: `b` of `|a − b| − r`) gets no terms of its
//! own: the sweep subtracts the other slot's terms at its particles, which
//! is exactly what adding its own would add (`−T_j` computed as
//! `Σ s (−J_j)` is the same number, up to the sign of a zero term). That
//! saves a quarter of the per-chunk term work of a distance spring (its
//! products, interleaving and stores): `spring_force` went from 1.32, 1.27,
//! 1.25 to 1.25, 1.25, 1.19 (three runs of each build in turn,
//! `SPRING_RATIO=5`), forces bit-identical on a chain test.
//!
//! Within a cluster the order of the terms is fixed (by slot), so the result does
//! not depend on the threads. A piece writes only its own particles and
//! those between them (adding zero), all inside its slab's window.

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

/// Whether the CPU has AVX2 and FMA, which [`F64x4`] and [`piece_add`] use
/// (cached by the standard library).
#[inline]
pub(crate) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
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
    fn mul_add(self, b: Self, c: Self) -> Self {
        // SAFETY: as above (the kernels check FMA with AVX2: `available`).
        F64x4(unsafe { _mm256_fmadd_pd(self.0, b.0, c.0) })
    }
    #[inline(always)]
    fn mul_sub(self, b: Self, c: Self) -> Self {
        // SAFETY: as above.
        F64x4(unsafe { _mm256_fmsub_pd(self.0, b.0, c.0) })
    }
    #[inline(always)]
    fn neg_mul_add(self, b: Self, c: Self) -> Self {
        // SAFETY: as above.
        F64x4(unsafe { _mm256_fnmadd_pd(self.0, b.0, c.0) })
    }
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
        self.sqrt_rsqrt().1
    }
    #[inline(always)]
    fn sqrt_rsqrt(self) -> (Self, Self) {
        // √s and 1/s side by side, 1/√s = √s · (1/s) (module docs); the
        // exact 1/√s when a lane is outside [2⁻¹⁰⁰⁰, 2¹⁰⁰⁰].
        let q = self.sqrt();
        // SAFETY: as above.
        let regular = unsafe {
            let above = _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, _mm256_set1_pd(RSQRT_MIN));
            let below = _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, _mm256_set1_pd(RSQRT_MAX));
            _mm256_movemask_pd(_mm256_and_pd(above, below)) == 0b1111
        };
        if regular {
            (q, q * (F64x4::splat(1.0) / self))
        } else {
            (q, F64x4::splat(1.0) / q)
        }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        // SAFETY: as above. Clearing the sign bit is `f64::abs`.
        F64x4(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        // SAFETY: as above. The magnitude bits of `self`, the sign bit of
        // `sign`.
        unsafe {
            let bit = _mm256_set1_pd(-0.0);
            F64x4(_mm256_or_pd(
                _mm256_andnot_pd(bit, self.0),
                _mm256_and_pd(bit, sign.0),
            ))
        }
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

/// Where [`Lanes::sqrt_rsqrt`] forms `1/√s` as `√s · (1/s)`: `1/s` and
/// the product are normal numbers (`2⁻¹⁰⁰⁰ … 2¹⁰⁰⁰` and `2⁻⁵⁰⁰ … 2⁵⁰⁰`).
const RSQRT_MIN: f64 = 9.332636185032189e-302; // 2⁻¹⁰⁰⁰
const RSQRT_MAX: f64 = 1.0715086071862673e301; // 2¹⁰⁰⁰

/// The 4 vectors from `p` (12 numbers) as `[x, y, z]` lanes; of a partial
/// chunk (`m < 4`) only the first `m` are read, the rest repeat the first.
///
/// # Safety
/// AVX2, and `p` valid for reading `3 m` numbers.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn load4(p: *const f64, m: usize) -> [F64x4; 3] {
    let regs = if m >= W {
        // SAFETY: AVX2 and 12 readable numbers (caller).
        unsafe { layout::avx2::load_soa4(p) }
    } else {
        let mut buf = [0.0; 3 * W];
        for j in 0..W {
            let from = if j < m { 3 * j } else { 0 };
            for c in 0..3 {
                // SAFETY: from + c < 3 m (caller).
                buf[3 * j + c] = unsafe { *p.add(from + c) };
            }
        }
        // SAFETY: AVX2 (caller); buf holds 12 numbers.
        unsafe { layout::avx2::load_soa4(buf.as_ptr()) }
    };
    regs.map(F64x4)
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
#[target_feature(enable = "avx2,fma")]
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
    // The terms T_i of the piece's forces, in storage order, between
    // zeros: chunk k writes numbers PAD + 3k … PAD + 3k + 11 of each slot
    // (all of PAD … PAD + 3 len − 1 are written before the sweeps read
    // them; the pads are written after the chunks).
    let mut terms = [[MaybeUninit::<f64>::uninit(); TERMS]; N];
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
        let (ks, kd) = if piece.uniform {
            (F64x4::splat(head.ks), F64x4::splat(head.kd))
        } else {
            let lane = |j: usize| &forces[piece.at(k + j.min(m - 1))];
            (gather(|j| lane(j).ks), gather(|j| lane(j).kd))
        };
        let param = |p: usize| {
            if piece.uniform {
                F64x4::splat(head.constraint.parameter(p))
            } else {
                gather(|j| forces[piece.at(k + j.min(m - 1))].constraint.parameter(p))
            }
        };
        // The force program (EnergyForce::terms' arithmetic). A constraint
        // without one goes to the portable kernel: no second lane program
        // is compiled here for it.
        let Some(lane_terms) = C::force_lanes(param, ks, kd, &xs, &vs, time) else {
            return false;
        };
        // Back in storage order.
        for (i, terms) in terms.iter_mut().enumerate() {
            if C::MIRRORS[i].is_some() {
                // −T_j, read from slot j's terms by the sweep.
                continue;
            }
            let t = lane_terms[i].map(|t| t.0);
            let out = terms.as_mut_ptr().cast::<f64>();
            for (r, t) in layout::avx2::interleave4(t).into_iter().enumerate() {
                // SAFETY: PAD + 3k + 4r + 4 ≤ PAD + 3 (PIECE + W) (k < len
                // ≤ PIECE), inside TERMS.
                unsafe { _mm256_storeu_pd(out.add(PAD + 3 * k + W * r), t) };
            }
        }
        k += W;
    }
    // Zeros around each slot's terms (over a partial last chunk's unused
    // lanes too: PAD ≥ 9).
    for (i, terms) in terms.iter_mut().enumerate() {
        if C::MIRRORS[i].is_none() {
            terms[..PAD].fill(MaybeUninit::new(0.0));
            terms[PAD + 3 * len..2 * PAD + 3 * len].fill(MaybeUninit::new(0.0));
        }
    }
    // A mirrored slot's terms are its mirror's, negated in the sweep.
    let own = |i: usize| C::MIRRORS[i].unwrap_or(i);
    // SAFETY: every number of 0 … 2 PAD + 3 len − 1 of a slot that is not
    // mirrored is now written.
    let terms: [&[f64]; N] = std::array::from_fn(|i| unsafe {
        std::slice::from_raw_parts(terms[own(i)].as_ptr().cast::<f64>(), 2 * PAD + 3 * len)
    });
    let negated: [bool; N] = std::array::from_fn(|i| C::MIRRORS[i].is_some());
    // The slots by first particle, cut into clusters of slots at most
    // MERGE particles from the cluster's first; one sweep per cluster.
    let mut order: [usize; N] = std::array::from_fn(|i| i);
    order.sort_unstable_by_key(|&i| p0[i]);
    let acc = layout::flat_mut(f).as_mut_ptr();
    let mut c = 0;
    while c < N {
        let lo = p0[order[c]];
        let mut e = c + 1;
        while e < N && p0[order[e]] - lo <= MERGE {
            e += 1;
        }
        // SAFETY: AVX2 (caller); the cluster's particles lo … p0[last] +
        // len − 1 lie in the window (asserted above).
        unsafe {
            sweep(
                &order[c..e],
                &p0,
                (&terms, &negated),
                len,
                acc.add(3 * (lo - base)),
            )
        };
        c = e;
    }
    true
}

/// Particles between the first particles of two slots summed in one sweep.
const MERGE: usize = 16;

/// Zeros on each side of a slot's terms (numbers): a sweep reads a slot's
/// terms up to `MERGE` particles (and a partial register) outside them.
const PAD: usize = 3 * (MERGE + 1);

/// Numbers of a slot's term buffer.
const TERMS: usize = 2 * PAD + 3 * (PIECE + W);

/// Add the terms of the slots `cluster` (sorted by first particle, all
/// within [`MERGE`] of the first) into the accumulators from `acc`, which
/// is the cluster's first particle, `lo = p0[cluster[0]]`, up to the last
/// one's `p0 + len`: each accumulator once, with the sum of the slots'
/// terms at that particle (zero where a slot has none).
///
/// One read-modify-write per accumulator instead of one per slot: the
/// slots of a piece overlap (a chain's `b` is the next link's `a`), and a
/// second sweep would load, a few particles on, what the first just
/// stored — a load that straddles two stores of another alignment, which
/// the store buffer does not forward (a stall per register).
///
/// # Safety
/// AVX2, and `acc` valid for `3 (p0[last] + len − lo)` numbers.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn sweep<const N: usize>(
    cluster: &[usize],
    p0: &[usize; N],
    (terms, negated): (&[&[f64]; N], &[bool; N]),
    len: usize,
    acc: *mut f64,
) {
    let lo = p0[cluster[0]];
    let n = 3 * (p0[cluster[cluster.len() - 1]] + len - lo);
    // Number j of the sweep is number PAD + j − 3 (p0[s] − lo) of slot s.
    let from: [usize; N] =
        std::array::from_fn(|i| cluster.get(i).map_or(0, |&s| PAD - 3 * (p0[s] - lo)));
    let slots = cluster.len();
    let mut j = 0;
    while j + W <= n {
        // SAFETY: from[i] + j + 4 ≤ 2 PAD + 3 len (module constants), and
        // j + 4 ≤ n (caller).
        unsafe {
            let mut sum = _mm256_loadu_pd(terms[cluster[0]].as_ptr().add(from[0] + j));
            if negated[cluster[0]] {
                sum = _mm256_xor_pd(sum, _mm256_set1_pd(-0.0));
            }
            for i in 1..slots {
                let t = _mm256_loadu_pd(terms[cluster[i]].as_ptr().add(from[i] + j));
                sum = if negated[cluster[i]] {
                    _mm256_sub_pd(sum, t)
                } else {
                    _mm256_add_pd(sum, t)
                };
            }
            let a = acc.add(j);
            _mm256_storeu_pd(a, _mm256_add_pd(_mm256_loadu_pd(a), sum));
        }
        j += W;
    }
    while j < n {
        let mut sum = terms[cluster[0]][from[0] + j];
        if negated[cluster[0]] {
            sum = -sum;
        }
        for i in 1..slots {
            let t = terms[cluster[i]][from[i] + j];
            sum = if negated[cluster[i]] {
                sum - t
            } else {
                sum + t
            };
        }
        // SAFETY: j < n (caller).
        unsafe { *acc.add(j) += sum };
        j += 1;
    }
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

    /// A lane program's output on one lane of type `L` as a
    /// [`ConstraintEval`].
    fn lane_of<L: Lanes, const N: usize, const D: usize>(
        e: &crate::constraint::LaneEval<L, N, D>,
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

    /// A lane program's output on `f64` as a [`ConstraintEval`].
    fn lane_f64<const N: usize, const D: usize>(
        e: &crate::constraint::LaneEval<f64, N, D>,
    ) -> ConstraintEval<N, D> {
        lane_of(e, |x| x)
    }

    /// Every number of an evaluation as bits (NaN as one value).
    fn bits<const N: usize, const D: usize>(e: &ConstraintEval<N, D>) -> Vec<u64> {
        let mut v: Vec<f64> = e.c.iter().chain(&e.cdot).copied().collect();
        v.extend(e.jac.iter().flatten().flat_map(|j| j.iter().copied()));
        v.into_iter()
            .map(|x| if x.is_nan() { 0 } else { x.to_bits() })
            .collect()
    }

    /// One `f64` lane with the AVX2 lanes' arithmetic: correctly rounded
    /// operations and fused multiply-adds (`f64::mul_add`), the reference
    /// of the exact path (where `1/√s` is `1/√s`, not `√s · (1/s)`).
    #[derive(Clone, Copy, Debug)]
    struct Fused(f64);

    macro_rules! fused_binary {
        ($tr:ident, $m:ident) => {
            impl $tr for Fused {
                type Output = Fused;
                fn $m(self, o: Fused) -> Fused {
                    Fused($tr::$m(self.0, o.0))
                }
            }
        };
    }
    fused_binary!(Add, add);
    fused_binary!(Sub, sub);
    fused_binary!(Mul, mul);
    fused_binary!(Div, div);

    impl Neg for Fused {
        type Output = Fused;
        fn neg(self) -> Fused {
            Fused(-self.0)
        }
    }

    impl Lanes for Fused {
        const WIDTH: usize = 1;
        fn splat(x: f64) -> Self {
            Fused(x)
        }
        fn sqrt(self) -> Self {
            Fused(self.0.sqrt())
        }
        fn rsqrt(self) -> Self {
            Fused(1.0 / self.0.sqrt())
        }
        fn sqrt_rsqrt(self) -> (Self, Self) {
            let q = self.0.sqrt();
            (Fused(q), Fused(1.0 / q))
        }
        fn abs(self) -> Self {
            Fused(self.0.abs())
        }
        fn map(self, f: impl Fn(f64) -> f64) -> Self {
            Fused(f(self.0))
        }
        fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
            Fused(f(self.0, other.0))
        }
        fn select(op: Cmp, a: Self, b: Self, then: Self, otherwise: Self) -> Self {
            Fused(f64::select(op, a.0, b.0, then.0, otherwise.0))
        }
        fn mul_add(self, b: Self, c: Self) -> Self {
            Fused(self.0.mul_add(b.0, c.0))
        }
        fn mul_sub(self, b: Self, c: Self) -> Self {
            Fused(self.0.mul_add(b.0, -c.0))
        }
        fn neg_mul_add(self, b: Self, c: Self) -> Self {
            Fused((-self.0).mul_add(b.0, c.0))
        }
    }

    /// Double-double numbers (about 106 bits, `twofloat`) as lanes: the
    /// exact value the accuracy test measures the lanes and the scalar
    /// program against. The transcendental functions (`map`, `zip`) are
    /// taken in `f64` of the rounded argument, as both programs take them:
    /// the reference is then exact for everything after them.
    #[derive(Clone, Copy, Debug)]
    struct Dd(twofloat::TwoFloat);

    macro_rules! dd_binary {
        ($tr:ident, $m:ident) => {
            impl $tr for Dd {
                type Output = Dd;
                fn $m(self, o: Dd) -> Dd {
                    Dd($tr::$m(self.0, o.0))
                }
            }
        };
    }
    dd_binary!(Add, add);
    dd_binary!(Sub, sub);
    dd_binary!(Mul, mul);
    dd_binary!(Div, div);

    impl Neg for Dd {
        type Output = Dd;
        fn neg(self) -> Dd {
            Dd(-self.0)
        }
    }

    impl Dd {
        fn f64(self) -> f64 {
            self.0.hi() + self.0.lo()
        }
    }

    impl Lanes for Dd {
        const WIDTH: usize = 1;
        fn splat(x: f64) -> Self {
            Dd(x.into())
        }
        fn sqrt(self) -> Self {
            Dd(self.0.sqrt())
        }
        fn rsqrt(self) -> Self {
            Dd(self.0.sqrt().recip())
        }
        fn sqrt_rsqrt(self) -> (Self, Self) {
            let q = self.0.sqrt();
            (Dd(q), Dd(q.recip()))
        }
        fn abs(self) -> Self {
            Dd(self.0.abs())
        }
        fn map(self, f: impl Fn(f64) -> f64) -> Self {
            Dd::splat(f(self.f64()))
        }
        fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
            Dd::splat(f(self.f64(), other.f64()))
        }
        fn select(op: Cmp, a: Self, b: Self, then: Self, otherwise: Self) -> Self {
            let holds = match op {
                Cmp::Lt => a.0 < b.0,
                Cmp::Le => a.0 <= b.0,
                Cmp::Gt => a.0 > b.0,
                Cmp::Ge => a.0 >= b.0,
                Cmp::Eq => a.0 == b.0,
                Cmp::Ne => a.0 != b.0,
            };
            if holds {
                then
            } else {
                otherwise
            }
        }
    }

    /// The largest error of `got` against the exact `reference`, each
    /// number relative to the largest magnitude of the same quantity (the
    /// value, a Jacobian row, `Ċ`) or 1, whichever is larger.
    fn error<const N: usize, const D: usize>(
        reference: &ConstraintEval<N, D>,
        got: &ConstraintEval<N, D>,
    ) -> f64 {
        let rel = |x: f64, y: f64, scale: f64| (x - y).abs() / scale.max(1.0);
        let mut worst = 0.0f64;
        for k in 0..D {
            worst = worst.max(rel(reference.c[k], got.c[k], reference.c[k].abs()));
            worst = worst.max(rel(reference.cdot[k], got.cdot[k], reference.cdot[k].abs()));
            let row = reference.jac[k]
                .iter()
                .map(|j| j.amax())
                .fold(0.0, f64::max);
            for i in 0..N {
                for c in 0..3 {
                    worst = worst.max(rel(reference.jac[k][i][c], got.jac[k][i][c], row));
                }
            }
        }
        worst
    }

    /// The lane program on four AVX2 lanes of different constraints and
    /// states, the scalar `eval` and the lane program on `f64`, each
    /// against the lane program on double-double numbers (exact to far
    /// below `f64` rounding). The AVX2 lanes differ from the scalar program
    /// by products by `1/q` for divisions by `q` and `1/√s` as `√s · (1/s)`
    /// (1.5 units in the last place, against the scalar program's 1): their
    /// largest error over 2,000 states, relative to the scale of each
    /// quantity, must be within twice the scalar program's plus four units
    /// of rounding (`4 ε`). (Both can be far above `ε`: `point_on_circle`
    /// near its axis loses digits in either, about `7e-13`.)
    fn check<C: Constraint<N, D>, const N: usize, const D: usize>(
        make: impl Fn(&mut dyn FnMut() -> f64) -> C,
        scale: f64,
    ) {
        let mut rnd = rng(0x9E37_79B9_7F4A_7C15);
        let (mut worst_lanes, mut worst_scalar) = (0.0f64, 0.0f64);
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
                let exact = {
                    let dd = |s: &[Vec3; N]| s.map(|p| [p.x, p.y, p.z].map(Dd::splat));
                    let e = C::eval_lanes(
                        |p| Dd::splat(cs[j].parameter(p)),
                        &dd(&xs[j]),
                        &dd(&vs[j]),
                        Dd::splat(t),
                    )
                    .expect("a lane program");
                    let mut out = ConstraintEval::<N, D>::default();
                    for k in 0..D {
                        out.c[k] = e.c[k].f64();
                        out.cdot[k] = e.cdot[k].f64();
                        for i in 0..N {
                            let [a, b, c] = e.jac[k][i].map(Dd::f64);
                            out.jac[k][i] = Vec3::new(a, b, c);
                        }
                    }
                    out
                };
                let got = lane(&e, j);
                let scalar = cs[j].eval(&xs[j], &vs[j], t);
                let arr = |s: &[Vec3; N]| -> [[f64; 3]; N] { s.map(|p| [p.x, p.y, p.z]) };
                let one = C::eval_lanes(|p| cs[j].parameter(p), &arr(&xs[j]), &arr(&vs[j]), t)
                    .expect("a lane program");
                worst_lanes = worst_lanes.max(error(&exact, &got));
                worst_scalar = worst_scalar
                    .max(error(&exact, &scalar))
                    .max(error(&exact, &lane_f64(&one)));
            }
        }
        assert!(
            worst_lanes <= 2.0 * worst_scalar + 4.0 * f64::EPSILON,
            "{}: AVX2 lanes' largest error {worst_lanes:e}, the scalar program's {worst_scalar:e}",
            C::NAME
        );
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
    /// lane as finite as the scalar `eval`; a chunk with a lane outside
    /// `[2⁻¹⁰⁰⁰, 2¹⁰⁰⁰]` the same bits as the lane program on one fused
    /// `f64` lane ([`Fused`]: the exact operations and the fused
    /// multiply-adds), a chunk
    /// inside it (extreme but regular lengths, both ends of the range) the
    /// same numbers to rounding.
    /// The lane `atan2` on four lanes: each lane the bits of the fused
    /// scalar lane (`Fused`, the AVX2 lanes' arithmetic on one number),
    /// which is within 2 units of libm with its special values; the lanes
    /// of one register take different paths (centres, quadrants, zeros).
    #[test]
    fn atan2_lanes_are_the_fused_scalar_lanes() {
        use crate::constraint::math::{atan2_lanes, check};
        let fused = |y: f64, x: f64| atan2_lanes(Fused(y), Fused(x)).0;
        check::random(fused, 300_000);
        check::bounds(fused);
        check::special(fused);
        if !available() {
            return;
        }
        // Lane i of a register holds argument k + i: the neighbours of a
        // register come from other sizes, directions and special values.
        let lanes = |y: f64, x: f64| {
            let rot = |v: f64, i: usize| match i % 4 {
                0 => v,
                1 => -v * 0.75,
                2 => 1.0 / v,
                _ => v * 1e-3 + 0.5,
            };
            // Lane 0 is (y, x); the others pair different variations.
            let (yi, xi) = (|i: usize| rot(y, i), |i: usize| rot(x, [0, 2, 3, 1][i]));
            // SAFETY: AVX2 (checked above).
            let (ys, xs) = unsafe {
                (
                    F64x4::from_array(std::array::from_fn(yi)),
                    F64x4::from_array(std::array::from_fn(xi)),
                )
            };
            let got = atan2_lanes(ys, xs).to_array();
            for (i, g) in got.iter().enumerate() {
                let want = fused(yi(i), xi(i));
                assert!(
                    g.to_bits() == want.to_bits() || (g.is_nan() && want.is_nan()),
                    "lane {i}: {g:e} against {want:e}"
                );
            }
            got[0]
        };
        check::random(lanes, 300_000);
        check::bounds(lanes);
        check::special(lanes);
    }

    #[test]
    fn singular_and_extreme_lanes_match_the_scalar_program() {
        assert_eq!((RSQRT_MIN, RSQRT_MAX), (2f64.powi(-1000), 2f64.powi(1000)));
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
            [1e-150, 1e150, 0.3, -1e-120],
            [RSQRT_MIN.sqrt(), RSQRT_MAX.sqrt(), 1e-3, 1e3],
            [0.999 * RSQRT_MIN.sqrt(), 1.0, 1.0, 1.0],
            [1.0, 1.0, 1.001 * RSQRT_MAX.sqrt(), 1.0],
        ];
        for offsets in sets {
            let exact = offsets
                .iter()
                .any(|o| !(RSQRT_MIN..=RSQRT_MAX).contains(&(o * o)));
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
                let f = |p: Vec3| [p.x, p.y, p.z].map(Fused);
                let one =
                    Distance::eval_lanes(|_| Fused(c.r), &[f(a), f(xb)], &v.map(f), Fused(0.0))
                        .expect("a lane program");
                let one = lane_of(&one, |l: Fused| l.0);
                if exact {
                    assert_eq!(bits(&got), bits(&one), "offset {offset}");
                } else {
                    let err = error(&one, &got);
                    assert!(err <= 4.0 * f64::EPSILON, "offset {offset}: {err:e}");
                }
            }
        }
    }
}
