//! The brute-force pair finder: every pair tested, `O(n²)`.
//!
//! It is the reference the grid is tested against, and the faster finder
//! for small systems (the crossover is measured by `benches/spatial.rs`).
//! It applies the same pair test as the grid, bit for bit:
//! `d = x_a − x_b` for `a < b`, `dx² + dy² + dz² < h²` summed in that
//! order, so the two finders agree on every pair, even on pairs exactly at
//! the cutoff.

use crate::Vec3;

/// Which pair finder a [`PairForce`](super::PairForce) uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PairFinder {
    /// The uniform grid ([`SpatialGrid`](super::SpatialGrid)): `O(n)` at
    /// bounded density, parallel. The default.
    #[default]
    Grid,
    /// Every pair tested: `O(n²)`, on the calling thread; faster for a few
    /// hundred particles, and the reference for tests.
    BruteForce,
}

/// Call `visit(a, b, d, r²)` for every pair of the selection closer than
/// `cutoff`, with `a < b` (indices into `x`), `d = x_a − x_b`, `r² = |d|²`.
/// The selection is `subset` (each index once), or every particle when
/// `subset` is empty. Pairs come in the order of the selection: for each
/// selected particle, the later ones.
pub fn for_each_pair_brute(
    x: &[Vec3],
    subset: &[usize],
    cutoff: f64,
    mut visit: impl FnMut(usize, usize, Vec3, f64),
) {
    let h2 = cutoff * cutoff;
    let n = if subset.is_empty() {
        x.len()
    } else {
        subset.len()
    };
    let index = |k: usize| if subset.is_empty() { k } else { subset[k] };
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (index(i).min(index(j)), index(i).max(index(j)));
            let d = x[a] - x[b];
            let r2 = d.x * d.x + d.y * d.y + d.z * d.z;
            if r2 < h2 {
                visit(a, b, d, r2);
            }
        }
    }
}

/// The pairs `(a, b)`, `a < b`, of the selection closer than `cutoff`,
/// sorted (see [`for_each_pair_brute`]).
pub fn brute_force_pairs(x: &[Vec3], subset: &[usize], cutoff: f64) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for_each_pair_brute(x, subset, cutoff, |a, b, _, _| pairs.push((a, b)));
    pairs.sort_unstable();
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_close_pairs_only() {
        let x = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.9, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0), // exactly at the cutoff from 0: excluded
            Vec3::new(5.0, 5.0, 5.0),
        ];
        assert_eq!(brute_force_pairs(&x, &[], 1.0), [(0, 1)]);
        assert_eq!(brute_force_pairs(&x, &[2, 1, 3], 1.5), [(1, 2)]);
    }
}
