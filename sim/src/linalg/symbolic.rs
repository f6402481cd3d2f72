//! Symbolic analysis of the block factorisation: elimination tree, the
//! pattern of `L`, and the work it will take.
//!
//! For a matrix with a symmetric block pattern, renumbered by a
//! fill-reducing [`Ordering`], the pattern of the factor `L` of
//! `A = L D U` (`U = Lᵀ` when `A` is symmetric) follows from the
//! **elimination tree** (Schreiber 1982; Liu 1990, "The role of elimination
//! trees in sparse factorization"): `parent(j) = min { i > j : L_ij ≠ 0 }`.
//! Row `k` of `L` is then the set of nodes met when walking up the tree
//! from every `i < k` with `A_ik ≠ 0` until `k` is reached (the *row
//! subtree*; Davis, *Direct Methods for Sparse Linear Systems*, 2006, §4):
//!
//! ```text
//! etree (Liu):   for k, for i in pattern(A_{·k}), i < k:
//!                    climb from i with path compression; the root r met
//!                    (no ancestor yet) gets parent(r) = k
//! row k of L:    { j : j on the tree path from some i (A_ik ≠ 0) to k, j ≠ k }
//! ```
//!
//! The analysis depends only on the pattern (and on which particles are
//! fixed), so it is done once and reused by every numerical factorisation
//! until the pattern changes. It also counts the floating-point work, so
//! that the solver can choose between the direct and the iterative solve,
//! and between orderings, before allocating anything.

use super::ordering::{Graph, Ordering};

const NONE: usize = usize::MAX;

/// The size of a factorisation, known before it is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct FactorCost {
    /// Off-diagonal 3×3 blocks of `L`.
    pub blocks: usize,
    /// Block operations (3×3 products) of one numerical factorisation of a
    /// symmetric matrix (a non-symmetric one takes about twice as many).
    pub block_products: usize,
}

impl FactorCost {
    /// Floating-point operations of one symmetric factorisation (a 3×3
    /// product with accumulation is 54 flops).
    pub fn factor_flops(&self) -> f64 {
        54.0 * self.block_products as f64
    }

    /// Floating-point operations of one solve with the factor (forward,
    /// diagonal and backward substitutions: 18 flops per block each way).
    pub fn solve_flops(&self) -> f64 {
        36.0 * self.blocks as f64
    }
}

/// The symbolic factor: the elimination order and the pattern of `L`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Symbolic {
    /// `perm[k]` is the graph node eliminated `k`-th.
    pub perm: Vec<usize>,
    /// `inv[node]` is the position of `node` in `perm`.
    pub inv: Vec<usize>,
    /// Column `j` of `L` is `row_index[col_start[j] .. col_start[j + 1]]`,
    /// increasing.
    pub col_start: Vec<usize>,
    /// The row of every stored block of `L`, column by column.
    pub row_index: Vec<usize>,
    /// Row `k` of `L`: columns `row_cols[row_start[k] .. row_start[k + 1]]`
    /// (increasing), stored at `row_slot[…]` in column order.
    pub row_start: Vec<usize>,
    /// Columns of the rows of `L`.
    pub row_cols: Vec<usize>,
    /// Where each entry of a row lives in the column-ordered storage.
    pub row_slot: Vec<usize>,
    /// The cost of the factorisation.
    pub cost: FactorCost,
}

/// The upper pattern of the permuted graph: for each position `k`, the
/// positions `i < k` of its neighbours.
fn upper_pattern(g: &Graph, perm: &[usize], inv: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let m = perm.len();
    let mut start = Vec::with_capacity(m + 1);
    let mut idx = Vec::new();
    start.push(0);
    for (k, &node) in perm.iter().enumerate() {
        idx.extend(
            g.neighbours(node)
                .iter()
                .map(|&u| inv[u])
                .filter(|&i| i < k),
        );
        start.push(idx.len());
    }
    (start, idx)
}

/// The elimination tree of the permuted pattern (Liu's algorithm).
fn elimination_tree(m: usize, up_start: &[usize], up: &[usize]) -> Vec<usize> {
    let mut parent = vec![NONE; m];
    let mut ancestor = vec![NONE; m];
    for k in 0..m {
        for &i in &up[up_start[k]..up_start[k + 1]] {
            let mut r = i;
            while ancestor[r] != NONE && ancestor[r] != k {
                let next = ancestor[r];
                ancestor[r] = k;
                r = next;
            }
            if ancestor[r] == NONE {
                ancestor[r] = k;
                parent[r] = k;
            }
        }
    }
    parent
}

/// Walk the row subtrees: call `visit(k, j)` for every off-diagonal `L_kj`,
/// rows in increasing order (columns within a row unordered).
fn row_subtrees(
    m: usize,
    up_start: &[usize],
    up: &[usize],
    parent: &[usize],
    mut visit: impl FnMut(usize, usize),
) {
    let mut flag = vec![NONE; m];
    for k in 0..m {
        flag[k] = k;
        for &i in &up[up_start[k]..up_start[k + 1]] {
            let mut j = i;
            while flag[j] != k {
                visit(k, j);
                flag[j] = k;
                j = parent[j];
            }
        }
    }
}

fn inverse(perm: &[usize]) -> Vec<usize> {
    let mut inv = vec![0; perm.len()];
    for (k, &node) in perm.iter().enumerate() {
        inv[node] = k;
    }
    inv
}

/// The cost of factoring `g` in the order `perm`, without building the
/// pattern (memory `O(m)`).
pub fn count(g: &Graph, perm: &[usize]) -> FactorCost {
    let m = perm.len();
    let inv = inverse(perm);
    let (up_start, up) = upper_pattern(g, perm, &inv);
    let parent = elimination_tree(m, &up_start, &up);
    let mut col_count = vec![0usize; m];
    let mut cost = FactorCost::default();
    row_subtrees(m, &up_start, &up, &parent, |_, j| {
        // Row k meets column j holding col_count[j] earlier rows: that many
        // updates, plus L_kj = y_jᵀ D_j⁻¹ and D_k −= L_kj y_j.
        cost.block_products += col_count[j] + 2;
        col_count[j] += 1;
        cost.blocks += 1;
    });
    cost
}

impl Symbolic {
    /// The analysis of `g` under `ordering`; [`Ordering::Auto`] counts
    /// minimum degree and reverse Cuthill–McKee and keeps the cheaper.
    pub fn analyse(g: &Graph, ordering: Ordering) -> Self {
        let perm = match ordering {
            Ordering::Auto => {
                let md = g.order(Ordering::MinimumDegree);
                let rcm = g.order(Ordering::ReverseCuthillMcKee);
                if count(g, &rcm).block_products < count(g, &md).block_products {
                    rcm
                } else {
                    md
                }
            }
            o => g.order(o),
        };
        Self::with_order(g, perm)
    }

    /// The analysis of `g` eliminated in the order `perm`.
    pub fn with_order(g: &Graph, perm: Vec<usize>) -> Self {
        let m = perm.len();
        let inv = inverse(&perm);
        let (up_start, up) = upper_pattern(g, &perm, &inv);
        let parent = elimination_tree(m, &up_start, &up);
        // Pass 1: column counts and the rows' lengths.
        let mut col_count = vec![0usize; m];
        let mut row_len = vec![0usize; m];
        row_subtrees(m, &up_start, &up, &parent, |k, j| {
            col_count[j] += 1;
            row_len[k] += 1;
        });
        let mut col_start = vec![0; m + 1];
        let mut row_start = vec![0; m + 1];
        for j in 0..m {
            col_start[j + 1] = col_start[j] + col_count[j];
            row_start[j + 1] = row_start[j] + row_len[j];
        }
        let nnz = col_start[m];
        // Pass 2: fill the rows in increasing k, so that every column
        // receives its rows in increasing order.
        let mut row_index = vec![0; nnz];
        let mut row_cols = vec![0; nnz];
        let mut row_slot = vec![0; nnz];
        let mut next_in_col = col_start[..m].to_vec();
        let mut next_in_row = row_start[..m].to_vec();
        let mut cost = FactorCost::default();
        row_subtrees(m, &up_start, &up, &parent, |k, j| {
            let slot = next_in_col[j];
            next_in_col[j] += 1;
            row_index[slot] = k;
            cost.block_products += slot - col_start[j] + 2;
            cost.blocks += 1;
            row_cols[next_in_row[k]] = j;
            next_in_row[k] += 1;
        });
        // Columns within a row in increasing order: the numerical phase
        // needs a topological order of the row subtree, and every update
        // goes from a column to a later one.
        for k in 0..m {
            let range = row_start[k]..row_start[k + 1];
            row_cols[range.clone()].sort_unstable();
            for p in range {
                let j = row_cols[p];
                // The slot of (k, j): rows of column j are increasing.
                let col = &row_index[col_start[j]..col_start[j + 1]];
                row_slot[p] = col_start[j] + col.partition_point(|&r| r < k);
            }
        }
        Self {
            perm,
            inv,
            col_start,
            row_index,
            row_start,
            row_cols,
            row_slot,
            cost,
        }
    }

    /// Number of block rows.
    pub fn len(&self) -> usize {
        self.perm.len()
    }

    /// True for an empty system.
    pub fn is_empty(&self) -> bool {
        self.perm.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// The pattern of L from a dense symbolic elimination.
    fn dense_fill(g: &Graph, perm: &[usize]) -> DMatrix<u8> {
        let m = g.len();
        let inv = inverse(perm);
        let mut a = DMatrix::<u8>::zeros(m, m);
        for i in 0..m {
            for &j in g.neighbours(i) {
                a[(inv[i], inv[j])] = 1;
            }
        }
        for j in 0..m {
            for i in j + 1..m {
                if a[(i, j)] == 1 {
                    for k in j + 1..m {
                        if a[(k, j)] == 1 {
                            a[(i, k)] = 1;
                            a[(k, i)] = 1;
                        }
                    }
                }
            }
        }
        a
    }

    #[test]
    fn the_pattern_of_l_equals_dense_symbolic_elimination() {
        let edges = [
            (0, 5),
            (1, 5),
            (1, 2),
            (2, 7),
            (3, 4),
            (4, 8),
            (5, 6),
            (6, 9),
            (7, 9),
            (8, 9),
            (0, 3),
        ];
        let g = Graph::from_edges(10, edges);
        for o in [
            Ordering::Natural,
            Ordering::MinimumDegree,
            Ordering::ReverseCuthillMcKee,
        ] {
            let s = Symbolic::analyse(&g, o);
            let want = dense_fill(&g, &s.perm);
            let mut blocks = 0;
            for j in 0..10 {
                let col = &s.row_index[s.col_start[j]..s.col_start[j + 1]];
                assert!(col.windows(2).all(|w| w[0] < w[1]), "{o:?} sorted");
                for i in j + 1..10 {
                    assert_eq!(col.contains(&i), want[(i, j)] == 1, "{o:?} L[{i},{j}]");
                }
                blocks += col.len();
            }
            assert_eq!(s.cost, count(&g, &s.perm), "{o:?}");
            assert_eq!(s.cost.blocks, blocks);
            for k in 0..10 {
                for p in s.row_start[k]..s.row_start[k + 1] {
                    assert_eq!(s.row_index[s.row_slot[p]], k);
                }
            }
        }
    }

    #[test]
    fn a_chain_factors_without_fill_and_an_arrow_fills_unless_reordered() {
        let chain = Graph::from_edges(50, (0..49).map(|i| (i, i + 1)));
        for o in [
            Ordering::Auto,
            Ordering::MinimumDegree,
            Ordering::ReverseCuthillMcKee,
        ] {
            assert_eq!(Symbolic::analyse(&chain, o).cost.blocks, 49, "{o:?}");
        }
        // Node 0 coupled to everyone: eliminated first it fills L completely.
        let arrow = Graph::from_edges(30, (1..30).map(|i| (0, i)));
        assert_eq!(
            Symbolic::analyse(&arrow, Ordering::Natural).cost.blocks,
            29 * 30 / 2
        );
        assert_eq!(Symbolic::analyse(&arrow, Ordering::Auto).cost.blocks, 29);
    }
}
