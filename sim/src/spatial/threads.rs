//! How the spatial forces run in parallel: on the deterministic building
//! blocks of [`crate::parallel`], under the system's thread setting
//! ([`ParticleSystem::set_threads`](crate::ParticleSystem::set_threads)).
//!
//! Every parallel step of a spatial force is arranged so that its result
//! does not depend on how the work is split between threads:
//!
//! * maps (`out[k] = g(k)`, [`map_into`]) write each output once, from one
//!   task ([`parallel::for_chunks`]);
//! * integer reductions (bounding boxes) are exact, so their order is free;
//! * floating-point accumulators are never shared between threads: each is
//!   owned by one task for a whole phase, and the order in which it
//!   receives its terms is fixed by the data (the grid's cell order and
//!   slabs, see [`grid`](super::grid)), never by the schedule;
//! * long sums (potential energy, [`tree_sum`]) use a fixed binary tree
//!   over fixed-size blocks, whose shape depends only on the number of
//!   terms.
//!
//! Hence one thread, two threads or the whole machine produce the same bits
//! (`tests/spatial_determinism.rs`). Without the cargo feature `parallel`
//! everything runs on the calling thread, with the same results.

use crate::parallel::{self, Par};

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
