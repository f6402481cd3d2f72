//! How the spatial forces run in parallel: on the deterministic building
//! blocks of [`crate::parallel`], under the system's thread setting
//! ([`ParticleSystem::set_threads`](crate::ParticleSystem::set_threads)).
//!
//! Every parallel step of a spatial force is arranged so that its result
//! does not depend on how the work is split between threads:
//!
//! * maps (`out[k] = g(k)`, `map_into`) write each output once, from one
//!   task ([`parallel::for_chunks`]);
//! * integer reductions (bounding boxes, `reduce_blocks`) are exact, so
//!   their order is free;
//! * scatters through a permutation (a radix sort pass, sorted forces
//!   added back to their particles, `Scatter`) write each element from
//!   one task, at a place fixed by the data;
//! * floating-point accumulators are never shared between threads: each is
//!   owned by one task for a whole evaluation, and the order in which it
//!   receives its terms is fixed by the data (the grid's cell order and
//!   slabs, see [`grid`](super::grid)), never by the schedule;
//! * long sums (potential energy, `tree_sum`) use a fixed binary tree
//!   over fixed-size blocks, whose shape depends only on the number of
//!   terms.
//!
//! Hence one thread, two threads or the whole machine produce the same bits
//! (`tests/spatial_determinism.rs`). Without the cargo feature `parallel`
//! everything runs on the calling thread, with the same results.

use crate::parallel::{self, Par};
use std::marker::PhantomData;
use std::ops::Range;

/// Below this many particles a spatial force runs on the calling thread:
/// the work would not pay for waking other threads. The result is the same.
pub const PARALLEL_MIN: usize = 4096;

/// Size of the blocks of parallel maps and of the summation tree.
pub(crate) const BLOCK: usize = 2048;

/// `out[k] = g(k)` for every `k`, in parallel blocks of `block` when `par`
/// is parallel (small blocks for an expensive `g`).
pub(crate) fn map_blocks<T: Send>(
    par: Par,
    out: &mut [T],
    block: usize,
    g: impl Fn(usize) -> T + Sync,
) {
    parallel::for_chunks(par, [out], block, &|base, [chunk]| {
        for (k, o) in chunk.iter_mut().enumerate() {
            *o = g(base + k);
        }
    });
}

/// `out[k] = g(k)` for every `k`, in parallel blocks of [`BLOCK`].
pub(crate) fn map_into<T: Send>(par: Par, out: &mut [T], g: impl Fn(usize) -> T + Sync) {
    map_blocks(par, out, BLOCK, g);
}

/// `body(b, range)` for the blocks `range = b·block .. min((b + 1)·block, len)`
/// of `0..len`, in parallel when `par` is. The body must not depend on the
/// order in which blocks run (each writes only what it owns).
pub(crate) fn for_blocks(
    par: Par,
    len: usize,
    block: usize,
    body: &(impl Fn(usize, Range<usize>) + Sync),
) {
    let block = block.max(1);
    parallel::all_chunks(par, len, block, &|range| {
        body(range.start / block, range);
        true
    });
}

/// `combine` over `map(range)` of the blocks of `0..len` (a fixed binary
/// tree over the blocks), in parallel when `par` is; `None` when `len = 0`.
/// For exact reductions (integer bounds): any tree gives the same answer.
pub(crate) fn reduce_blocks<T: Send>(
    par: Par,
    len: usize,
    block: usize,
    map: &(impl Fn(Range<usize>) -> T + Sync),
    combine: &(impl Fn(T, T) -> T + Sync),
) -> Option<T> {
    fn rec<T: Send>(
        par: Par,
        blocks: Range<usize>,
        block: usize,
        len: usize,
        map: &(impl Fn(Range<usize>) -> T + Sync),
        combine: &(impl Fn(T, T) -> T + Sync),
    ) -> T {
        if blocks.len() == 1 {
            let b = blocks.start;
            return map(b * block..((b + 1) * block).min(len));
        }
        let mid = blocks.start + blocks.len() / 2;
        let (a, b) = parallel::join(
            par,
            || rec(par, blocks.start..mid, block, len, map, combine),
            || rec(par, mid..blocks.end, block, len, map, combine),
        );
        combine(a, b)
    }
    let block = block.max(1);
    (len > 0).then(|| rec(par, 0..len.div_ceil(block), block, len, map, combine))
}

/// `body(b, a_b, c_b)` for the pieces `a_b = a[bounds[b] − bounds[0] ..
/// bounds[b + 1] − bounds[0]]` (and alike of `c`) of two arrays cut at the
/// non-decreasing `bounds`, in parallel when `par` is.
pub(crate) fn for_ranges<A: Send, C: Send>(
    par: Par,
    bounds: &[u32],
    a: &mut [A],
    c: &mut [C],
    body: &(impl Fn(usize, &mut [A], &mut [C]) + Sync),
) {
    fn rec<A: Send, C: Send>(
        par: Par,
        first: usize,
        bounds: &[u32],
        a: &mut [A],
        c: &mut [C],
        body: &(impl Fn(usize, &mut [A], &mut [C]) + Sync),
    ) {
        match bounds.len() {
            0 | 1 => {}
            2 => body(first, a, c),
            len => {
                let mid = len / 2;
                let cut = (bounds[mid] - bounds[0]) as usize;
                let (a0, a1) = a.split_at_mut(cut);
                let (c0, c1) = c.split_at_mut(cut);
                parallel::join(
                    par,
                    || rec(par, first, &bounds[..=mid], a0, c0, body),
                    || rec(par, first + mid, &bounds[mid..], a1, c1, body),
                );
            }
        }
    }
    rec(par, 0, bounds, a, c, body);
}

/// A slice that parallel tasks write at *distinct* indices, each index
/// from one task only: the destinations of a permutation (a radix sort's
/// scatter, the scatter of sorted forces back to particles). Writes are
/// bounds-checked; that no index is written twice is the caller's promise.
pub(crate) struct Scatter<'a, T> {
    ptr: *mut T,
    len: usize,
    _slice: PhantomData<&'a mut [T]>,
}

// SAFETY: a `Scatter` only hands out writes to distinct elements (the
// contract of `write`/`add`), so sharing it between threads is sharing
// disjoint parts of one `&mut [T]`, which is `Send` for `T: Send`.
unsafe impl<T: Send> Sync for Scatter<'_, T> {}
unsafe impl<T: Send> Send for Scatter<'_, T> {}

impl<'a, T: Copy> Scatter<'a, T> {
    /// Borrow `slice` for scattered writes.
    pub(crate) fn new(slice: &'a mut [T]) -> Self {
        Self {
            ptr: slice.as_mut_ptr(),
            len: slice.len(),
            _slice: PhantomData,
        }
    }

    /// `slice[i] = value`.
    ///
    /// # Safety
    ///
    /// No other task reads or writes element `i` while the `Scatter` lives.
    #[inline(always)]
    pub(crate) unsafe fn write(&self, i: usize, value: T) {
        assert!(i < self.len, "scatter index {i} out of range {}", self.len);
        // SAFETY: in bounds (checked), and element `i` is this task's alone
        // (the caller's contract).
        unsafe { self.ptr.add(i).write(value) }
    }

    /// `slice[i] = op(slice[i])`.
    ///
    /// # Safety
    ///
    /// As for [`write`](Scatter::write).
    #[inline(always)]
    pub(crate) unsafe fn update(&self, i: usize, op: impl FnOnce(T) -> T) {
        assert!(i < self.len, "scatter index {i} out of range {}", self.len);
        // SAFETY: as in `write`.
        unsafe {
            let p = self.ptr.add(i);
            p.write(op(p.read()));
        }
    }
}

/// `Σ_{k < len} term(k)`: blocks of [`BLOCK`] terms each summed in order,
/// the block sums combined by a fixed binary tree. The rounding depends on
/// `len` only, not on the threads.
pub(crate) fn tree_sum(par: Par, len: usize, term: &(impl Fn(usize) -> f64 + Sync)) -> f64 {
    fn blocks(
        par: Par,
        lo: usize,
        hi: usize,
        len: usize,
        term: &(impl Fn(usize) -> f64 + Sync),
    ) -> f64 {
        if hi - lo == 1 {
            let start = lo * BLOCK;
            return (start..(start + BLOCK).min(len)).map(term).sum();
        }
        let mid = lo + (hi - lo) / 2;
        let (a, b) = parallel::join(
            par,
            || blocks(par, lo, mid, len, term),
            || blocks(par, mid, hi, len, term),
        );
        a + b
    }
    if len == 0 {
        return 0.0;
    }
    blocks(par, 0, len.div_ceil(BLOCK), len, term)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tree_sum_does_not_depend_on_the_threads() {
        let term = |k: usize| 1.0 / (k as f64 + 1.0).powi(2) + 1e-17 * k as f64;
        let one = tree_sum(Par::SEQUENTIAL, 100_003, &term);
        let many = tree_sum(Par::new(true), 100_003, &term);
        assert_eq!(one.to_bits(), many.to_bits());
        let direct: f64 = (0..100_003).map(term).sum();
        assert!((one - direct).abs() < 1e-12);
    }

    #[test]
    fn map_covers_every_element_once() {
        let mut out = vec![0usize; 5000];
        map_blocks(Par::new(true), &mut out, 7, |k| k * 3);
        assert!(out.iter().enumerate().all(|(k, &v)| v == 3 * k));
    }
}
