//! Block-sparse matrices of 3×3 blocks, and their assembly from force
//! Jacobians.
//!
//! A particle system's force Jacobians `∂f/∂x` and `∂f/∂v` are `n × n`
//! matrices of 3×3 blocks, block `(i, j)` non-zero only when some force
//! couples particles `i` and `j` (Baraff & Witkin 1998, §5: "the matrix is
//! sparse, with a block structure"). They are stored in compressed sparse
//! row form over blocks:
//!
//! ```text
//! row i holds blocks  cols[row_start[i] .. row_start[i+1]],  sorted by column,
//!                     with the values in blocks[same range]
//! (A x)_i = Σ_{k in row i} blocks[k] · x[cols[k]]
//! ```
//!
//! Every diagonal block is present (the mass matrix of the implicit system
//! lives there), so the matrix of `M − α ∂f/∂v − β ∂f/∂x` shares the
//! pattern of the Jacobians.
//!
//! [`JacobianAssembly`] is the [`JacobianSink`] that receives the blocks of
//! every force. Forces add blocks in the same order on every call as long as
//! the scene does not change, so the assembly remembers the order of the
//! last call and then scatters the values straight into place (no sort,
//! no search); a change of order rebuilds the pattern.

use crate::force::JacobianSink;
use crate::Vec3;
use nalgebra::{DMatrix, Matrix3};

/// A square matrix of `n × n` blocks of 3×3, in block compressed-row form.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BlockSparse {
    n: usize,
    row_start: Vec<usize>,
    cols: Vec<usize>,
    blocks: Vec<Matrix3<f64>>,
    diag: Vec<usize>,
}

impl BlockSparse {
    /// An `n × n`-block matrix with only zero diagonal blocks.
    pub fn diagonal(n: usize) -> Self {
        Self::from_pattern(n, (0..n).map(|i| (i, i)).collect())
    }

    /// The matrix with the given (unsorted, possibly repeated) block
    /// positions, all values zero; every diagonal block is added.
    fn from_pattern(n: usize, mut entries: Vec<(usize, usize)>) -> Self {
        entries.extend((0..n).map(|i| (i, i)));
        entries.sort_unstable();
        entries.dedup();
        let mut row_start = vec![0; n + 1];
        for &(i, _) in &entries {
            row_start[i + 1] += 1;
        }
        for i in 0..n {
            row_start[i + 1] += row_start[i];
        }
        let cols: Vec<usize> = entries.iter().map(|&(_, j)| j).collect();
        let diag = (0..n)
            .map(|i| {
                row_start[i] + cols[row_start[i]..row_start[i + 1]].partition_point(|&j| j < i)
            })
            .collect();
        Self {
            n,
            row_start,
            blocks: vec![Matrix3::zeros(); cols.len()],
            cols,
            diag,
        }
    }

    /// Number of block rows (particles).
    pub fn block_rows(&self) -> usize {
        self.n
    }

    /// Number of stored blocks.
    pub fn stored_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// The slot of block `(i, j)`, if stored.
    pub fn slot(&self, i: usize, j: usize) -> Option<usize> {
        let range = self.row_start[i]..self.row_start[i + 1];
        let cols = &self.cols[range.clone()];
        cols.binary_search(&j).ok().map(|k| range.start + k)
    }

    /// Block `(i, j)` (zero when not stored).
    pub fn block(&self, i: usize, j: usize) -> Matrix3<f64> {
        self.slot(i, j).map_or(Matrix3::zeros(), |k| self.blocks[k])
    }

    /// Diagonal block `(i, i)`.
    pub fn diagonal_block(&self, i: usize) -> &Matrix3<f64> {
        &self.blocks[self.diag[i]]
    }

    /// Mutable diagonal block `(i, i)`.
    pub fn diagonal_block_mut(&mut self, i: usize) -> &mut Matrix3<f64> {
        &mut self.blocks[self.diag[i]]
    }

    /// The stored blocks of row `i`, as `(column, block)`.
    pub fn row(&self, i: usize) -> impl Iterator<Item = (usize, &Matrix3<f64>)> {
        let range = self.row_start[i]..self.row_start[i + 1];
        self.cols[range.clone()]
            .iter()
            .copied()
            .zip(&self.blocks[range])
    }

    /// The block stored at `slot` (see [`slot`](Self::slot)).
    pub fn block_at(&self, slot: usize) -> &Matrix3<f64> {
        &self.blocks[slot]
    }

    /// The pattern: row `i` holds the columns
    /// `cols[row_start[i] .. row_start[i + 1]]`; returns `(row_start, cols)`.
    pub fn pattern(&self) -> (&[usize], &[usize]) {
        (&self.row_start, &self.cols)
    }

    /// Set every value to zero, keeping the pattern.
    pub fn clear_values(&mut self) {
        self.blocks.fill(Matrix3::zeros());
    }

    /// Whether `other` has the same pattern.
    pub fn same_pattern(&self, other: &Self) -> bool {
        self.n == other.n && self.row_start == other.row_start && self.cols == other.cols
    }

    /// `self = c · I_mass + a · A + b · B` blockwise, for matrices of the
    /// same pattern as `a_mat` and `b_mat`: block `(i, i)` gets
    /// `mass[i] · I` added. This forms `M − h ∂f/∂v − h² ∂f/∂x`.
    pub fn combine(
        &mut self,
        mass: &[f64],
        a: f64,
        a_mat: &BlockSparse,
        b: f64,
        b_mat: &BlockSparse,
    ) {
        debug_assert!(a_mat.same_pattern(b_mat));
        if !self.same_pattern(a_mat) {
            *self = a_mat.clone();
        }
        for ((out, x), y) in self.blocks.iter_mut().zip(&a_mat.blocks).zip(&b_mat.blocks) {
            *out = x * a + y * b;
        }
        for (i, m) in mass.iter().enumerate() {
            let d = self.diag[i];
            for k in 0..3 {
                self.blocks[d][(k, k)] += m;
            }
        }
    }

    /// `y = A x`.
    pub fn mul_vec(&self, x: &[Vec3], y: &mut [Vec3]) {
        for (i, yi) in y.iter_mut().enumerate().take(self.n) {
            let mut acc = Vec3::zeros();
            for k in self.row_start[i]..self.row_start[i + 1] {
                acc += self.blocks[k] * x[self.cols[k]];
            }
            *yi = acc;
        }
    }

    /// The matrix as a dense `3n × 3n` nalgebra matrix (for tests and small
    /// direct solves).
    pub fn to_dense(&self) -> DMatrix<f64> {
        let mut d = DMatrix::zeros(3 * self.n, 3 * self.n);
        for i in 0..self.n {
            for (j, b) in self.row(i) {
                d.fixed_view_mut::<3, 3>(3 * i, 3 * j).copy_from(b);
            }
        }
        d
    }
}

/// The [`JacobianSink`] that assembles `K = ∂f/∂x` and `D = ∂f/∂v` of every
/// force into two block-sparse matrices of one pattern.
///
/// Use: [`begin`](Self::begin), let the forces add their blocks (for
/// example [`ParticleSystem::add_force_jacobians`](crate::ParticleSystem::add_force_jacobians)),
/// then [`finish`](Self::finish).
#[derive(Clone, Debug, Default)]
pub struct JacobianAssembly {
    n: usize,
    /// `(i, j)` of every block added since `begin`, in call order.
    keys: Vec<(usize, usize)>,
    values: Vec<(Matrix3<f64>, Matrix3<f64>)>,
    /// The call order of the last assembly and the slot each call went to.
    cached_keys: Vec<(usize, usize)>,
    cached_slots: Vec<usize>,
    /// `∂f/∂x`.
    pub dfdx: BlockSparse,
    /// `∂f/∂v`.
    pub dfdv: BlockSparse,
    rebuilds: usize,
}

impl JacobianAssembly {
    /// An empty assembly.
    pub fn new() -> Self {
        Self::default()
    }

    /// Start assembling the Jacobians of a system of `n` particles.
    pub fn begin(&mut self, n: usize) {
        self.n = n;
        self.keys.clear();
        self.values.clear();
    }

    /// Sum the blocks added since [`begin`](Self::begin) into
    /// [`dfdx`](Self::dfdx) and [`dfdv`](Self::dfdv).
    pub fn finish(&mut self) {
        let reuse = self.dfdx.block_rows() == self.n && self.keys == self.cached_keys;
        if !reuse {
            self.rebuilds += 1;
            self.dfdx = BlockSparse::from_pattern(self.n, self.keys.clone());
            self.dfdv = self.dfdx.clone();
            self.cached_slots = self
                .keys
                .iter()
                .map(|&(i, j)| self.dfdx.slot(i, j).expect("pattern holds every key"))
                .collect();
            self.cached_keys = self.keys.clone();
        }
        self.dfdx.clear_values();
        self.dfdv.clear_values();
        for (&slot, (kx, kv)) in self.cached_slots.iter().zip(&self.values) {
            self.dfdx.blocks[slot] += kx;
            self.dfdv.blocks[slot] += kv;
        }
    }

    /// How many times the pattern was (re)built: 1 for a scene that does
    /// not change.
    pub fn pattern_builds(&self) -> usize {
        self.rebuilds
    }
}

impl JacobianSink for JacobianAssembly {
    fn add_block(&mut self, i: usize, j: usize, dfdx: &Matrix3<f64>, dfdv: &Matrix3<f64>) {
        self.keys.push((i, j));
        self.values.push((*dfdx, *dfdv));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assembly_sums_repeated_blocks_and_keeps_the_pattern() {
        let mut asm = JacobianAssembly::new();
        let a = Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0);
        for round in 0..3 {
            asm.begin(3);
            asm.add_block(0, 2, &a, &Matrix3::identity());
            asm.add_block(0, 2, &a, &Matrix3::identity());
            asm.add_block(1, 1, &(a * 0.5), &Matrix3::zeros());
            asm.finish();
            assert_eq!(asm.dfdx.block(0, 2), a * 2.0, "round {round}");
            assert_eq!(asm.dfdv.block(0, 2), Matrix3::identity() * 2.0);
            assert_eq!(asm.dfdx.block(1, 1), a * 0.5);
            assert_eq!(asm.dfdx.block(2, 0), Matrix3::zeros());
            assert_eq!(asm.dfdx.stored_blocks(), 4, "three diagonals and (0, 2)");
        }
        assert_eq!(asm.pattern_builds(), 1);
    }

    #[test]
    fn mul_vec_matches_the_dense_product() {
        let mut asm = JacobianAssembly::new();
        asm.begin(3);
        let b = |s: f64| Matrix3::from_fn(|r, c| s + r as f64 * 0.3 - c as f64 * 0.7);
        asm.add_block(0, 1, &b(1.0), &b(0.0));
        asm.add_block(2, 0, &b(-2.0), &b(0.0));
        asm.add_block(1, 1, &b(0.5), &b(0.0));
        asm.finish();
        let x = [
            Vec3::new(1.0, -2.0, 0.5),
            Vec3::new(0.1, 0.2, 0.3),
            Vec3::new(-1.0, 4.0, 2.0),
        ];
        let mut y = [Vec3::zeros(); 3];
        asm.dfdx.mul_vec(&x, &mut y);
        let dense = asm.dfdx.to_dense();
        let xd = nalgebra::DVector::from_iterator(9, x.iter().flat_map(|v| v.iter().copied()));
        let yd = dense * xd;
        for i in 0..9 {
            assert!((y[i / 3][i % 3] - yd[i]).abs() < 1e-14);
        }
    }
}
