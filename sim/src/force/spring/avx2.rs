//! The AVX2 form of the batched spring kernel ([`super::batch`]): explicit
//! 256-bit code for the pieces, for CPUs without AVX-512 (AMD Zen 1–4,
//! Intel client cores).
//!
//! # A chunk
//!
//! Four consecutive springs `a + i`, `b + i` of a piece load their
//! particles as whole registers from the coordinate arrays and compute the
//! law of eq. 1 rearranged so that its only long operations — a square
//! root and a division — both start from `q = |l|²` and run side by side:
//!
//! ```text
//! l = x_a − x_b,  q = |l|²,  L = √q,  w = 1/q
//! c = −ks + (ks r L − kd l̇·l) w        (= −[ks (L − r) + kd l̇·l/L] / L)
//! s = c l                                (the force on a)
//! ```
//!
//! with fused multiply-adds. The rounding differs from the scalar law's by
//! a few units in the last place of `ks |l|` (the cancellation in
//! `−ks + ks r/L` near rest is the one of `L − r` in the law). At `q = 0`
//! the product `0 · ∞` makes the force NaN, as the law's, and the system
//! refuses it. There is no double-precision `1/√q` estimate in AVX2; the
//! single-precision one (`rsqrtps`) widened and refined by three Newton
//! steps was measured slower on Zen 3 than the square root and the
//! division (its dependent chain is longer), and so was a mix of the two
//! that shares the work between the divider and the multiply-add ports.
//!
//! A piece's chunks are computed first, into a buffer of registers, and
//! scattered after: the computing loop has no memory updates, so the
//! processor overlaps several chunks' square roots (the alternatives
//! measured are in `docs/performance.md`). Lanes past the end of a piece
//! are computed from whatever particles follow (the coordinate arrays are
//! padded) and zeroed with a lane mask.
//!
//! # Scatter
//!
//! * **Near springs**, `b = a + d` with `1 ≤ d < 4` (a grid's row springs:
//!   `d = 1` structural, `d = 2` bend): particle `a + m` gets
//!   `S[m] − S[m − d]`, each chunk of four particles in one
//!   read-modify-write of `s − shift_d(s_prev, s)`, the shift one or two
//!   in-register shuffles of this chunk's and the previous chunk's forces.
//! * **Far springs**, `d ≥ 4`: `+s` into the `a` particles and `−s` into
//!   the `b` particles.
//!
//! The last, partial chunk of particles is written lane by lane, so a piece
//! never touches an accumulator outside its particles (another thread may
//! own it). The pieces were oriented `a < b` by [`super::batch`].

use super::batch::{Out, Run, State, PIECE};
use crate::layout::{self, avx2 as aos};
use crate::Vec3;
use std::arch::x86_64::*;
use std::mem::MaybeUninit;

/// Springs per chunk: one 256-bit register of `f64`.
const W: usize = 4;

/// Four numbers of `s` from index `i`.
///
/// # Safety
/// AVX2, and `i + 4 ≤ s.len()` (the state arrays are padded).
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn load(s: &[f64], i: usize) -> __m256d {
    debug_assert!(i + W <= s.len());
    // SAFETY: the caller guarantees 4 numbers from i.
    unsafe { _mm256_loadu_pd(s.as_ptr().add(i)) }
}

/// All ones in the first `n` lanes (all four for `n ≥ 4`), zero above.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn lanes(n: usize) -> __m256d {
    let n = n.min(W) as i64;
    let ramp = _mm256_set_epi64x(3, 2, 1, 0);
    _mm256_castsi256_pd(_mm256_cmpgt_epi64(_mm256_set1_epi64x(n), ramp))
}

/// What the chunks of a piece compute: the forces on the `a` particles of
/// four consecutive pairs of a run, `a0 + k + i` and `b0 + k + i`, lanes
/// outside `keep` exactly zero (the `b` particles get their negation). The
/// hand-written spring law is [`Spring`]; a generated constraint of two
/// mirrored particles ([`crate::constraint::Constraint::MIRRORS`]) is the
/// energy group's law.
pub(crate) trait PairLaw {
    /// What every chunk of a piece shares (its run's constants, splatted),
    /// made once per piece so that the chunks find it in registers.
    type Piece;

    /// The constants of `run`'s chunks.
    ///
    /// # Safety
    /// AVX2 and FMA (as [`forces`](Self::forces)).
    unsafe fn piece(&self, run: &Run) -> Self::Piece;

    /// # Safety
    /// AVX2 and FMA (the implementation is inlined into this module's
    /// kernels, which are compiled with them), and the state arrays padded
    /// by 4 numbers past the run; `piece` from [`piece`](Self::piece) of
    /// the same `run`.
    unsafe fn forces(
        &self,
        piece: &Self::Piece,
        run: &Run,
        st: &State,
        k: usize,
        keep: __m256d,
    ) -> [__m256d; 3];
}

/// The damped spring of eq. 1, rearranged as the module docs say.
pub(super) struct Spring;

impl PairLaw for Spring {
    type Piece = ();

    #[inline(always)]
    unsafe fn piece(&self, _: &Run) {}

    #[inline(always)]
    unsafe fn forces(
        &self,
        _: &(),
        run: &Run,
        st: &State,
        k: usize,
        keep: __m256d,
    ) -> [__m256d; 3] {
        // SAFETY: AVX2 and FMA, padded state (caller).
        unsafe { forces(run, st, k, keep) }
    }
}

/// Four numbers of each coordinate array from index `i`: a particle
/// chunk's `[x, y, z]` lanes.
///
/// # Safety
/// AVX2, and `i + 4 ≤` every array's length (the state arrays are padded).
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn load3(s: [&[f64]; 3], i: usize) -> [__m256d; 3] {
    // SAFETY: the caller guarantees 4 numbers from i.
    unsafe { [load(s[0], i), load(s[1], i), load(s[2], i)] }
}

/// The forces on the `a` particles of the 4 springs of `run` from its
/// `k`-th, lanes outside `keep` exactly zero.
///
/// # Safety
/// AVX2 and FMA, and the state arrays padded by 4 numbers past the run.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn forces(run: &Run, st: &State, k: usize, keep: __m256d) -> [__m256d; 3] {
    let (a, b) = (run.a0 - st.origin + k, run.b0 - st.origin + k);
    // SAFETY: a + 4 and b + 4 are within the padding (caller).
    let (l, ldot) = unsafe {
        let l = [0, 1, 2].map(|c| _mm256_sub_pd(load(st.x[c], a), load(st.x[c], b)));
        let d = [0, 1, 2].map(|c| _mm256_sub_pd(load(st.v[c], a), load(st.v[c], b)));
        (l, d)
    };
    let q = _mm256_fmadd_pd(
        l[2],
        l[2],
        _mm256_fmadd_pd(l[1], l[1], _mm256_mul_pd(l[0], l[0])),
    );
    let ldot_l = _mm256_fmadd_pd(
        ldot[2],
        l[2],
        _mm256_fmadd_pd(ldot[1], l[1], _mm256_mul_pd(ldot[0], l[0])),
    );
    // c = −ks + [ks r L − kd l̇·l] / q with L = √q (the law's
    // −[ks (L − r) + kd l̇·l / L] / L): the square root and the division
    // both start from q.
    let length = _mm256_sqrt_pd(q);
    let inv_q = _mm256_div_pd(_mm256_set1_pd(1.0), q);
    let t = _mm256_fmsub_pd(
        _mm256_set1_pd(run.ks * run.rest),
        length,
        _mm256_mul_pd(_mm256_set1_pd(run.kd), ldot_l),
    );
    let c = _mm256_fmadd_pd(t, inv_q, _mm256_set1_pd(-run.ks));
    let c = _mm256_and_pd(c, keep);
    l.map(|l| _mm256_mul_pd(l, c))
}

/// `acc[at + i] += t[i]` for the first `n` lanes (`n ≤ 4`): one vector
/// update for a whole chunk, lane by lane otherwise.
///
/// # Safety
/// AVX2, and `acc[at .. at + n]` valid and not shared with another thread.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn add(acc: *mut f64, at: usize, n: usize, t: __m256d) {
    // SAFETY: the caller guarantees the n numbers from at.
    unsafe {
        let p = acc.add(at);
        if n >= W {
            _mm256_storeu_pd(p, _mm256_add_pd(_mm256_loadu_pd(p), t));
        } else {
            let mut lane = [0.0; W];
            _mm256_storeu_pd(lane.as_mut_ptr(), t);
            for (i, t) in lane.iter().enumerate().take(n) {
                *p.add(i) += t;
            }
        }
    }
}

/// `acc[at + i] −= t[i]` for the first `n` lanes, as [`add`].
///
/// # Safety
/// As [`add`].
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn sub(acc: *mut f64, at: usize, n: usize, t: __m256d) {
    // SAFETY: the caller guarantees the n numbers from at.
    unsafe {
        let p = acc.add(at);
        if n >= W {
            _mm256_storeu_pd(p, _mm256_sub_pd(_mm256_loadu_pd(p), t));
        } else {
            let mut lane = [0.0; W];
            _mm256_storeu_pd(lane.as_mut_ptr(), t);
            for (i, t) in lane.iter().enumerate().take(n) {
                *p.add(i) -= t;
            }
        }
    }
}

/// The pieces `items` of one slab (see [`super::batch`]): their forces
/// added into `out`, the accumulators from particle `base`.
///
/// # Safety
/// AVX2 and FMA, and the state arrays padded by 4 numbers past the last
/// particle.
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn tile<L: PairLaw>(
    law: &L,
    runs: &[Run],
    items: &[u32],
    st: &State,
    base: usize,
    out: Out,
) {
    let avail = out.iter().map(|o| o.len()).min().unwrap_or(0);
    let acc = out.map(|o| o.as_mut_ptr());
    for &i in items {
        let run = &runs[i as usize];
        let (a, b) = (run.a0 - base, run.b0 - base);
        // The schedule hands each piece a window holding its span; checked
        // here because the writes below go through raw pointers.
        assert!(a <= b && b + run.len <= avail, "piece outside its window");
        // SAFETY: AVX2 and FMA (caller); the piece's particles a..b + len
        // are inside the window (checked above), which no other thread
        // touches.
        unsafe {
            match b - a {
                1 => near::<1, L>(law, run, st, acc, a),
                2 => near::<2, L>(law, run, st, acc, a),
                3 => near::<3, L>(law, run, st, acc, a),
                _ => far(law, run, st, acc, a, b),
            }
        }
    }
}

/// Lane `i` of `s` moved to lane `i + D`, the lanes below filled from the
/// top of `prev`: `[prev, s]` shifted by `D` (`1 ≤ D ≤ 3`).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn shift<const D: usize>(prev: __m256d, s: __m256d) -> __m256d {
    // mid = [p₂ p₃ s₀ s₁]
    let mid = _mm256_permute2f128_pd::<0x21>(prev, s);
    match D {
        // [p₃ s₀ s₁ s₂]
        1 => _mm256_shuffle_pd::<0b0101>(mid, s),
        2 => mid,
        // [p₁ p₂ p₃ s₀]
        _ => _mm256_shuffle_pd::<0b0101>(prev, mid),
    }
}

/// Chunks in the longest piece.
const CHUNKS: usize = PIECE / W;

/// The forces on the `a` particles of a whole piece, chunk by chunk into
/// `s` (lanes past the piece zero); the chunks written, `s[..chunks]`.
///
/// Computing the piece before scattering it keeps the loop free of memory
/// updates, so the processor overlaps the long latency of several chunks'
/// square roots and divisions. The buffer is not initialised beforehand:
/// zeroing its 1.5 KB for every piece took about 4 % of a cloth step.
///
/// # Safety
/// As [`forces`].
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn piece<'s, L: PairLaw>(
    law: &L,
    run: &Run,
    st: &State,
    s: &'s mut [MaybeUninit<[__m256d; 3]>; CHUNKS],
) -> &'s [[__m256d; 3]] {
    debug_assert!(run.len <= PIECE);
    let chunks = run.len.div_ceil(W).min(CHUNKS);
    // SAFETY: AVX2 and FMA (caller).
    let shared = unsafe { law.piece(run) };
    for (j, s) in s.iter_mut().enumerate().take(chunks) {
        let k = j * W;
        // SAFETY: padded state (caller).
        s.write(unsafe { law.forces(&shared, run, st, k, lanes(run.len - k)) });
    }
    // SAFETY: the first `chunks` entries were written just above.
    unsafe { std::slice::from_raw_parts(s.as_ptr().cast(), chunks) }
}

/// A piece with `b = a + D`, `1 ≤ D < 4`: each chunk of particles
/// `a + k … a + k + 3` gets `s_k − shift_D(s_{k−4}, s_k)` in one update.
///
/// # Safety
/// As [`tile`]; `acc[c][a .. a + len + D]` valid and exclusive.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn near<const D: usize, L: PairLaw>(
    law: &L,
    run: &Run,
    st: &State,
    acc: [*mut f64; 3],
    a: usize,
) {
    let mut buf = [MaybeUninit::uninit(); CHUNKS];
    // SAFETY: padded state (caller).
    let chunks = unsafe { piece(law, run, st, &mut buf) };
    let total = run.len + D;
    let mut prev = [_mm256_setzero_pd(); 3];
    // The piece's chunks, then zeros until its last b particle.
    let padded = chunks
        .iter()
        .copied()
        .chain(std::iter::repeat([_mm256_setzero_pd(); 3]));
    for (j, s) in padded.take(total.div_ceil(W)).enumerate() {
        let k = j * W;
        let n = (total - k).min(W);
        for c in 0..3 {
            let t = _mm256_sub_pd(s[c], shift::<D>(prev[c], s[c]));
            // SAFETY: particles a + k + i, i < n, are below a + len + D.
            unsafe { add(acc[c], a + k, n, t) };
        }
        prev = s;
    }
}

/// A piece with `b ≥ a + 4` (or the degenerate `b = a`): `+s` into the
/// `a` particles, `−s` into the `b` particles.
///
/// # Safety
/// As [`tile`]; `acc[c][a .. a + len]` and `acc[c][b .. b + len]` valid
/// and exclusive.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn far<L: PairLaw>(law: &L, run: &Run, st: &State, acc: [*mut f64; 3], a: usize, b: usize) {
    let mut buf = [MaybeUninit::uninit(); CHUNKS];
    // SAFETY: padded state (caller).
    let chunks = unsafe { piece(law, run, st, &mut buf) };
    for (j, s) in chunks.iter().enumerate() {
        let k = j * W;
        let n = (run.len - k).min(W);
        // SAFETY: the first n lanes from k are particles of the piece.
        unsafe {
            for c in 0..3 {
                add(acc[c], a + k, n, s[c]);
            }
            for c in 0..3 {
                sub(acc[c], b + k, n, s[c]);
            }
        }
    }
}

/// Positions and velocities of the whole chunks of a block of particles
/// into coordinate arrays, and their coordinate accumulators zeroed; the
/// number of particles done (the caller does the rest).
///
/// # Safety
/// AVX2 and FMA; every array of `soa` at least as long as `x` and `v`.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn transpose(x: &[Vec3], v: &[Vec3], soa: [&mut [f64]; 9]) -> usize {
    let n = x.len().min(v.len());
    assert!(soa.iter().all(|s| s.len() >= n), "short coordinate arrays");
    let (xs, vs) = (layout::flat(x), layout::flat(v));
    let p = soa.map(|s| s.as_mut_ptr());
    let full = n / W * W;
    let zero = _mm256_setzero_pd();
    for k in (0..full).step_by(W) {
        // SAFETY: 12 numbers from 3k in xs and vs, 4 from k in every array
        // (k + 4 ≤ n).
        unsafe {
            let px = aos::load_soa4(xs.as_ptr().add(3 * k));
            let pv = aos::load_soa4(vs.as_ptr().add(3 * k));
            for c in 0..3 {
                _mm256_storeu_pd(p[c].add(k), px[c]);
                _mm256_storeu_pd(p[3 + c].add(k), pv[c]);
                _mm256_storeu_pd(p[6 + c].add(k), zero);
            }
        }
    }
    full
}

/// `f += (fx, fy, fz)` over the whole chunks of a block of particles; the
/// number of particles done (the caller does the rest).
///
/// # Safety
/// AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn add_back(f: &mut [Vec3], [fx, fy, fz]: [&[f64]; 3]) -> usize {
    let n = f.len().min(fx.len()).min(fy.len()).min(fz.len());
    let fs = layout::flat_mut(f);
    let full = n / W * W;
    for k in (0..full).step_by(W) {
        // SAFETY: k + 4 ≤ n: 4 numbers from k in each coordinate array and
        // 12 from 3k in fs.
        unsafe {
            let s = [fx, fy, fz].map(|a| _mm256_loadu_pd(a.as_ptr().add(k)));
            let p = fs.as_mut_ptr().add(3 * k);
            for (r, s) in aos::interleave4(s).into_iter().enumerate() {
                let p = p.add(4 * r);
                _mm256_storeu_pd(p, _mm256_add_pd(_mm256_loadu_pd(p), s));
            }
        }
    }
    full
}
