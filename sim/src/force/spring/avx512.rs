//! The AVX-512 form of the batched spring kernel ([`super::batch`]):
//! explicit 512-bit code for the transposition, the pieces and the
//! add-back.
//!
//! # A chunk
//!
//! Eight consecutive springs `a + i`, `b + i` of a piece load their
//! particles as whole registers from the coordinate arrays and compute
//! (Witkin eq. 1, every line one to three instructions)
//!
//! ```text
//! l = x_a − x_b,  q = |l|²,  y ≈ 1/√q     (rsqrt14, then twice y ← y (1.5 − ½ q y²))
//! s = [ −ks (q y) + ks r − kd (l̇·l) y ] y · l          (the force on a)
//! ```
//!
//! with fused multiply-adds for `|l|²`, `l̇·l`, the Newton steps and the
//! magnitude. Lanes past the end of a piece (its last chunk is usually
//! partial: a cloth's rows give pieces of `N − 1` or `N − 2` springs) are
//! computed from whatever particles follow and then *zeroed* by the mask of
//! the multiplication that forms `s`, so that no value of theirs (possibly
//! NaN) escapes; loads and stores of the accumulators are masked to the
//! piece's own particles, which keeps a thread inside its slab's window.
//!
//! # Scatter
//!
//! * **Near springs**, `b = a + d` with `1 ≤ d < 8` (a grid's row springs,
//!   `d = 1` structural and `d = 2` bend): the piece's forces `S[m]` move
//!   particle `a + m` by `S[m] − S[m − d]`, so each chunk of particles gets
//!   `s − shift_d(s_prev, s)` in one masked read-modify-write, with the
//!   shift a single two-source permutation of this chunk's and the previous
//!   chunk's forces, done in registers. The `a` and `b` ranges of a chunk
//!   overlap there, so two separate updates would reload values stored a few
//!   cycles before (a store-forwarding stall) — this form has none.
//! * **Far springs**, `d ≥ 8` (columns, shear, bend columns): `+s` into the
//!   `a` particles and `−s` into the `b` particles, straight into the
//!   accumulators.
//!
//! The pieces were oriented `a < b` by [`super::batch`] (exact: swapping the
//! ends negates `l`, `l̇` and `s` exactly and leaves `q`, `y` and the
//! magnitude unchanged).
//!
//! # Transposition and add-back
//!
//! Eight particles at a time with the permutations of
//! [`crate::layout::avx512`]: positions and velocities into coordinate
//! arrays, the coordinate accumulators zeroed in the same pass; at the end
//! the accumulators are interleaved back and added into the caller's
//! forces.

use super::batch::{Out, Run, State, LANES};
use crate::layout::{self, avx512 as aos};
use crate::Vec3;
use std::arch::x86_64::*;

/// The mask of the first `n` lanes (all eight for `n ≥ 8`).
#[inline]
fn lanes(n: usize) -> __mmask8 {
    if n >= LANES {
        0xFF
    } else {
        (1u8 << n) - 1
    }
}

/// Eight numbers of `s` from index `i` (the arrays are padded, see
/// [`State`]).
///
/// # Safety
/// AVX-512F, and `i + 8 ≤ s.len()`.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn load(s: &[f64], i: usize) -> __m512d {
    debug_assert!(i + LANES <= s.len());
    // SAFETY: the caller guarantees 8 numbers from i.
    unsafe { _mm512_loadu_pd(s.as_ptr().add(i)) }
}

/// The forces on the `a` particles of the 8 springs of `run` from its
/// `k`-th, lanes outside `keep` exactly zero.
///
/// # Safety
/// AVX-512F, and the state arrays padded by [`LANES`] past the run.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn forces(run: &Run, st: &State, k: usize, keep: __mmask8) -> [__m512d; 3] {
    let (a, b) = (run.a0 - st.origin + k, run.b0 - st.origin + k);
    // SAFETY: a + 8 and b + 8 are at most the particle count plus 7, within
    // the padding (caller).
    let (l, ldot) = unsafe {
        let l = [0, 1, 2].map(|c| _mm512_sub_pd(load(st.x[c], a), load(st.x[c], b)));
        let d = [0, 1, 2].map(|c| _mm512_sub_pd(load(st.v[c], a), load(st.v[c], b)));
        (l, d)
    };
    let q = _mm512_fmadd_pd(
        l[2],
        l[2],
        _mm512_fmadd_pd(l[1], l[1], _mm512_mul_pd(l[0], l[0])),
    );
    // 1/√q: 14-bit estimate, two Newton steps (2⁻²⁸, then ≈ 2⁻⁵³).
    let mut y = _mm512_rsqrt14_pd(q);
    let half_q = _mm512_mul_pd(_mm512_set1_pd(-0.5), q);
    let three_halves = _mm512_set1_pd(1.5);
    for _ in 0..2 {
        y = _mm512_mul_pd(
            y,
            _mm512_fmadd_pd(half_q, _mm512_mul_pd(y, y), three_halves),
        );
    }
    let length = _mm512_mul_pd(q, y);
    let ldot_l = _mm512_fmadd_pd(
        ldot[2],
        l[2],
        _mm512_fmadd_pd(ldot[1], l[1], _mm512_mul_pd(ldot[0], l[0])),
    );
    // −ks (L − r) − kd l̇·l / L, as −ks L + ks r − (kd l̇·l) / L.
    let elastic = _mm512_fmadd_pd(
        _mm512_set1_pd(-run.ks),
        length,
        _mm512_set1_pd(run.ks * run.rest),
    );
    let neg_mag = _mm512_fmadd_pd(_mm512_mul_pd(_mm512_set1_pd(-run.kd), ldot_l), y, elastic);
    let c = _mm512_mul_pd(neg_mag, y);
    l.map(|l| _mm512_maskz_mul_pd(keep, l, c))
}

/// Add `t` into the 8 accumulators from `p`, only the lanes of `m`.
///
/// # Safety
/// AVX-512F, and the lanes of `m` from `p` valid and not shared with
/// another thread.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn add_masked(p: *mut f64, m: __mmask8, t: __m512d) {
    // SAFETY: the caller guarantees the lanes of m.
    unsafe {
        let cur = _mm512_maskz_loadu_pd(m, p);
        _mm512_mask_storeu_pd(p, m, _mm512_add_pd(cur, t));
    }
}

/// Subtract `t` from the 8 accumulators from `p`, only the lanes of `m`.
///
/// # Safety
/// As [`add_masked`].
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn sub_masked(p: *mut f64, m: __mmask8, t: __m512d) {
    // SAFETY: the caller guarantees the lanes of m.
    unsafe {
        let cur = _mm512_maskz_loadu_pd(m, p);
        _mm512_mask_storeu_pd(p, m, _mm512_sub_pd(cur, t));
    }
}

/// The pieces `items` of one slab (see [`super::batch`]): their forces
/// added into `out`, the accumulators from particle `base`.
///
/// # Safety
/// AVX-512F, and the state arrays padded by [`LANES`] numbers past the
/// last particle.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn tile(runs: &[Run], items: &[u32], st: &State, base: usize, out: Out) {
    let avail = out.iter().map(|o| o.len()).min().unwrap_or(0);
    let acc = out.map(|o| o.as_mut_ptr());
    for &i in items {
        let run = &runs[i as usize];
        let (a, b) = (run.a0 - base, run.b0 - base);
        // The schedule hands each piece a window holding its span; checked
        // here because the writes below go through raw pointers.
        assert!(a <= b && b + run.len <= avail, "piece outside its window");
        let d = b - a;
        // SAFETY: AVX-512F (caller); the piece's particles a..b + len are
        // inside the window (checked above), which no other thread touches.
        unsafe {
            if (1..LANES).contains(&d) {
                near(run, st, acc, a, d);
            } else {
                far(run, st, acc, a, b);
            }
        }
    }
}

/// A piece with `b = a + d`, `1 ≤ d < 8`: each chunk of particles
/// `a + k … a + k + 7` gets `s_k − shift_d(s_{k−8}, s_k)` in one update.
///
/// # Safety
/// As [`tile`]; `acc[c][a .. a + len + d]` valid and exclusive.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn near(run: &Run, st: &State, acc: [*mut f64; 3], a: usize, d: usize) {
    // Lane i takes lane i − d of this chunk's forces (index ≥ 8: the second
    // source), or lane 8 + i − d of the previous chunk's (the first).
    let shift = _mm512_add_epi64(
        _mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0),
        _mm512_set1_epi64((LANES - d) as i64),
    );
    let total = run.len + d;
    let mut prev = [_mm512_setzero_pd(); 3];
    let mut k = 0;
    while k < total {
        let s = if k < run.len {
            // SAFETY: padded state (caller).
            unsafe { forces(run, st, k, lanes(run.len - k)) }
        } else {
            [_mm512_setzero_pd(); 3]
        };
        let m = lanes(total - k);
        for c in 0..3 {
            let t = _mm512_sub_pd(s[c], _mm512_permutex2var_pd(prev[c], shift, s[c]));
            // SAFETY: lanes of m are particles a + k + i < a + len + d.
            unsafe { add_masked(acc[c].add(a + k), m, t) };
        }
        prev = s;
        k += LANES;
    }
}

/// A piece with `b ≥ a + 8` (or the degenerate `b = a`): `+s` into the
/// `a` particles, `−s` into the `b` particles.
///
/// # Safety
/// As [`tile`]; `acc[c][a .. a + len]` and `acc[c][b .. b + len]` valid
/// and exclusive.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn far(run: &Run, st: &State, acc: [*mut f64; 3], a: usize, b: usize) {
    let mut k = 0;
    while k < run.len {
        let m = lanes(run.len - k);
        // SAFETY: padded state; lanes of m are particles of the piece.
        unsafe {
            let s = forces(run, st, k, m);
            for c in 0..3 {
                add_masked(acc[c].add(a + k), m, s[c]);
            }
            for c in 0..3 {
                sub_masked(acc[c].add(b + k), m, s[c]);
            }
        }
        k += LANES;
    }
}

/// Positions and velocities of the whole chunks of a block of particles
/// into coordinate arrays, and their coordinate accumulators zeroed; the
/// number of particles done (the caller does the rest).
///
/// # Safety
/// AVX-512F; every array of `soa` at least as long as `x` and `v`.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn transpose(x: &[Vec3], v: &[Vec3], soa: [&mut [f64]; 9]) -> usize {
    let n = x.len().min(v.len());
    assert!(soa.iter().all(|s| s.len() >= n), "short coordinate arrays");
    let (xs, vs) = (layout::flat(x), layout::flat(v));
    let p = soa.map(|s| s.as_mut_ptr());
    let full = n / LANES * LANES;
    let zero = _mm512_setzero_pd();
    for k in (0..full).step_by(LANES) {
        // SAFETY: 24 numbers from 3k in xs and vs, 8 from k in every array
        // (k + 8 ≤ n).
        unsafe {
            let px = aos::load_soa8(xs.as_ptr().add(3 * k));
            let pv = aos::load_soa8(vs.as_ptr().add(3 * k));
            for c in 0..3 {
                _mm512_storeu_pd(p[c].add(k), px[c]);
                _mm512_storeu_pd(p[3 + c].add(k), pv[c]);
                _mm512_storeu_pd(p[6 + c].add(k), zero);
            }
        }
    }
    full
}

/// `f += (fx, fy, fz)` over the whole chunks of a block of particles; the
/// number of particles done (the caller does the rest).
///
/// # Safety
/// AVX-512F.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn add_back(f: &mut [Vec3], [fx, fy, fz]: [&[f64]; 3]) -> usize {
    let n = f.len().min(fx.len()).min(fy.len()).min(fz.len());
    let fs = layout::flat_mut(f);
    let full = n / LANES * LANES;
    for k in (0..full).step_by(LANES) {
        // SAFETY: k + 8 ≤ n: 8 numbers from k in each coordinate array and
        // 24 from 3k in fs.
        unsafe {
            let s = [fx, fy, fz].map(|a| _mm512_loadu_pd(a.as_ptr().add(k)));
            let [s0, s1, s2] = aos::interleave8(s);
            let p = fs.as_mut_ptr().add(3 * k);
            _mm512_storeu_pd(p, _mm512_add_pd(_mm512_loadu_pd(p), s0));
            _mm512_storeu_pd(p.add(8), _mm512_add_pd(_mm512_loadu_pd(p.add(8)), s1));
            _mm512_storeu_pd(p.add(16), _mm512_add_pd(_mm512_loadu_pd(p.add(16)), s2));
        }
    }
    full
}
