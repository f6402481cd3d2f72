//! The AVX-512 form of the batched energy-force kernel ([`super::batch`]):
//! eight forces of a piece per register, through the lane program the
//! compiler generates ([`Constraint::eval_lanes`]).
//!
//! # A chunk
//!
//! Forces `k … k + 7` of a piece read particles `p_i(0) + k … + 7` for
//! every slot `i`: 24 consecutive numbers of the position (and velocity)
//! array, loaded as three registers and transposed by permutations into
//! `[x, y, z]` lanes. The lane program computes `C`, `J` and `Ċ` of the
//! eight forces (eq. 2 of the reference, as the scalar
//! [`eval`](Constraint::eval); `1/√s` by `rsqrt14` and two Newton steps,
//! see [`Lanes`](crate::constraint::Lanes)), then
//!
//! ```text
//! s_k = −ks C_k − kd Ċ_k,    T_i = Σ_k s_k J_ki          (the terms of EnergyForce::terms)
//! ```
//!
//! and the terms are interleaved back into vectors in the piece's term
//! buffer, which [`super::batch`] adds into the accumulators in its
//! sweeps. `ks`, `kd` and the parameters are splatted from the piece's copy
//! of its first force when the piece is uniform, and gathered lane by lane
//! from the group otherwise.
//!
//! The last chunk of a piece is usually partial (a cloth's rows give
//! pieces of `N − 1` forces): its particles are copied into a small buffer
//! whose unused lanes repeat the first lane's (nothing past the piece is
//! read, and no made-up state reaches the exact fallback of the inverse
//! square root), and the unused lanes' terms are never added.

use super::batch::{Piece, LANES, PIECE};
use super::EnergyForce;
use crate::constraint::{Constraint, F64x8, Lanes};
use crate::layout::{self, avx512 as aos};
use crate::Vec3;
use std::arch::x86_64::*;

/// The 8 vectors from `p` (24 numbers) as `[x, y, z]` lanes; of a partial
/// chunk (`m < 8`) only the first `m` are read, the rest repeat the first.
///
/// # Safety
/// AVX-512F, and `p` valid for reading `3 m` numbers.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn load8(p: *const f64, m: usize) -> [F64x8; 3] {
    let [x, y, z] = if m >= LANES {
        // SAFETY: 24 readable numbers (caller).
        unsafe { aos::load_soa8(p) }
    } else {
        let mut buf = [0.0; 3 * LANES];
        for j in 0..LANES {
            let from = if j < m { 3 * j } else { 0 };
            for c in 0..3 {
                // SAFETY: from + c < 3 m (caller).
                buf[3 * j + c] = unsafe { *p.add(from + c) };
            }
        }
        // SAFETY: buf holds 24 numbers.
        unsafe { aos::load_soa8(buf.as_ptr()) }
    };
    [F64x8(x), F64x8(y), F64x8(z)]
}

/// Eight per-lane numbers, lane `j` from `f(j)`.
#[inline(always)]
fn gather(f: impl Fn(usize) -> f64) -> F64x8 {
    let mut a = [0.0; LANES];
    for (j, a) in a.iter_mut().enumerate() {
        *a = f(j);
    }
    // SAFETY: only called from this module's AVX-512F code.
    unsafe { F64x8::from_array(a) }
}

/// The mask of the first `n` of 8 lanes.
#[inline(always)]
fn first(n: usize) -> __mmask8 {
    if n >= LANES {
        0xFF
    } else {
        (1u8 << n) - 1
    }
}

/// `f[at + i] += t[i]` for the first `m` of the 8 vectors stored from `at`
/// (the registers in storage order, as [`aos::interleave8`] gives them).
///
/// # Safety
/// AVX-512F, and `3 m` numbers from `at` valid and not shared with
/// another thread.
#[inline(always)]
unsafe fn add_vectors(at: *mut f64, m: usize, t: [__m512d; 3]) {
    for (r, t) in t.into_iter().enumerate() {
        let mask = first((3 * m).saturating_sub(8 * r));
        if mask != 0 {
            // SAFETY: the lanes of `mask` are among the 3 m numbers (caller).
            unsafe {
                let p = at.add(8 * r);
                let cur = _mm512_maskz_loadu_pd(mask, p);
                _mm512_mask_storeu_pd(p, mask, _mm512_add_pd(cur, t));
            }
        }
    }
}

/// Eight vectors of a stream of vectors shifted by `S < 8` places: the
/// vectors `8b − S … 8b − S + 7` when `prev` holds `8b − 8 …` and `cur`
/// holds `8b …` (both in storage order, three registers each).
#[inline(always)]
fn shift<const S: usize>(prev: &[__m512d; 3], cur: &[__m512d; 3]) -> [__m512d; 3] {
    let stream = [prev[0], prev[1], prev[2], cur[0], cur[1], cur[2]];
    let mut out = *cur;
    for (r, out) in out.iter_mut().enumerate() {
        // Number 8r of the output is number 24 + 8r − 3S of the stream.
        let u = 24 + 8 * r - 3 * S;
        let (reg, off) = (u / 8, (u % 8) as i64);
        *out = if off == 0 {
            stream[reg]
        } else {
            // SAFETY: only called from this module's AVX-512F code.
            unsafe {
                let idx = _mm512_add_epi64(
                    _mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0),
                    _mm512_set1_epi64(off),
                );
                _mm512_permutex2var_pd(stream[reg], idx, stream[reg + 1])
            }
        };
    }
    out
}

/// [`shift`] by a run-time `s < 8`.
#[inline(always)]
fn shift_by(s: usize, prev: &[__m512d; 3], cur: &[__m512d; 3]) -> [__m512d; 3] {
    match s {
        0 => *cur,
        1 => shift::<1>(prev, cur),
        2 => shift::<2>(prev, cur),
        3 => shift::<3>(prev, cur),
        4 => shift::<4>(prev, cur),
        5 => shift::<5>(prev, cur),
        6 => shift::<6>(prev, cur),
        _ => shift::<7>(prev, cur),
    }
}

/// Add the forces of `piece` (positions `x`, velocities `v` of the whole
/// system as flat numbers, time `t`) into the window `f` of the
/// accumulators that starts at particle `base`. False, with nothing
/// written, when the constraint has no lane program (a hand-written
/// [`Constraint`]); then the caller evaluates the piece force by force.
///
/// # Scatter
///
/// Slot `i` of the piece's forces touches particles `p_i + k`. The slots
/// within 8 particles of the lowest, `p_i = p + d_i` with `d_i < 8` (a
/// chain's or a grid row's neighbours), are *near*: they are summed in
/// registers into 8-particle blocks of the window `p … p + len + max d_i`,
/// block `b` taking slot `i`'s terms of chunks `b − 1` and `b` shifted by
/// `d_i` places (one permutation per register), and each block is added
/// into the accumulators once. Two slots' overlapping ranges are then never
/// written one after the other at addresses a few vectors apart, which
/// would make the second read wait for the first write (a failed store
/// forward). The other (*far*) slots add their chunk of terms straight
/// into their own particles.
///
/// # Safety
/// AVX-512F, and the piece's particles `p_i(0) + k`, `k < len`, within
/// `x` and `v`, and within the window (not shared with another thread).
#[target_feature(enable = "avx512f")]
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
    let low = p0.iter().copied().min().unwrap_or(0);
    let mut near_span = 0;
    for &p in &p0 {
        // The reads and writes below go through raw pointers: the piece
        // must lie in the state and in the window.
        assert!(
            3 * (p + len) <= x.len().min(v.len()) && p >= base && p - base + len <= f.len(),
            "piece outside the state or the window"
        );
        if p - low < LANES {
            near_span = near_span.max(p - low);
        }
    }
    // Window of the near slots: particles low .. low + width.
    let width = len + near_span;
    let acc = layout::flat_mut(f).as_mut_ptr();
    let time = F64x8::splat(t);
    let zero = F64x8::splat(0.0);
    let mut prev = [[zero.0; 3]; N];
    let mut k = 0;
    while k < len {
        let m = (len - k).min(LANES);
        let (mut xs, mut vs) = ([[zero; 3]; N], [[zero; 3]; N]);
        for i in 0..N {
            let at = 3 * (p0[i] + k);
            // SAFETY: AVX-512F (caller); 3 m numbers from particle
            // p0[i] + k are inside x and v (asserted above).
            unsafe {
                xs[i] = load8(x.as_ptr().add(at), m);
                vs[i] = load8(v.as_ptr().add(at), m);
            }
        }
        // One call of the lane program (one inlined copy) for uniform and
        // per-force constants alike.
        let lane = |j: usize| &forces[piece.at(k + j.min(m - 1))];
        let (ks, kd) = if piece.uniform {
            (F64x8::splat(head.ks), F64x8::splat(head.kd))
        } else {
            (gather(|j| lane(j).ks), gather(|j| lane(j).kd))
        };
        let param = |p: usize| {
            if piece.uniform {
                F64x8::splat(head.constraint.parameter(p))
            } else {
                gather(|j| lane(j).constraint.parameter(p))
            }
        };
        let Some(e) = C::eval_lanes(param, &xs, &vs, time) else {
            return false;
        };
        // EnergyForce::terms, lane by lane, back in storage order. The
        // unused lanes of a partial chunk are zeroed: shifted, they would
        // land on the window's last particles.
        let terms = e.terms(ks, kd);
        let keep = first(m);
        let cur: [[__m512d; 3]; N] = std::array::from_fn(|i| {
            aos::interleave8(terms[i].map(|t| _mm512_maskz_mov_pd(keep, t.0)))
        });
        // Block k / 8 of the near window, then the far slots' chunks.
        let mut block = [zero.0; 3];
        for i in 0..N {
            let d = p0[i] - low;
            if d < LANES {
                let t = shift_by(d, &prev[i], &cur[i]);
                for r in 0..3 {
                    block[r] = _mm512_add_pd(block[r], t[r]);
                }
            }
        }
        // SAFETY: the block's particles low + k … below low + width are
        // the piece's (asserted above).
        unsafe { add_vectors(acc.add(3 * (low - base + k)), (width - k).min(LANES), block) };
        for i in 0..N {
            if p0[i] - low >= LANES {
                // SAFETY: particles p0[i] + k … + m are the piece's.
                unsafe { add_vectors(acc.add(3 * (p0[i] - base + k)), m, cur[i]) };
            }
        }
        prev = cur;
        k += LANES;
    }
    // The near window's last block: the last chunk's terms shifted past
    // the end of the piece.
    if k < width {
        let mut block = [zero.0; 3];
        for i in 0..N {
            let d = p0[i] - low;
            if d < LANES {
                let t = shift_by(d, &prev[i], &[zero.0; 3]);
                for r in 0..3 {
                    block[r] = _mm512_add_pd(block[r], t[r]);
                }
            }
        }
        // SAFETY: as for the blocks above.
        unsafe { add_vectors(acc.add(3 * (low - base + k)), width - k, block) };
    }
    true
}
