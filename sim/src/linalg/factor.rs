//! Sparse direct solve of the filtered implicit system: block `L D Lᵀ`
//! (symmetric) or block `L D U` (non-symmetric) factorisation of 3×3
//! blocks, after a fill-reducing reordering.
//!
//! # The filtered system
//!
//! With the constraint filter `S` of [`Filter`] and the prescribed part
//! `z_c = (I − S) z`, the solve of Baraff & Witkin §5.3 asks for `Δv` with
//! `(I − S) Δv = z_c` and `S (A Δv − b) = 0`. Writing `Δv = z_c + y`,
//!
//! ```text
//! Ã y = b̃,    Ã = S A S + (I − S),    b̃ = S (b − A z_c)
//! ```
//!
//! (blockwise: `Ã_ij = S_i A_ij S_j`, `I − S_i` added on the diagonal).
//! `Ã` is the free part of `A` with identity on the prescribed directions,
//! so it is symmetric positive definite when `A` is, and the prescribed
//! part is met exactly. Fixed particles (`S = 0`) drop out of the
//! factorisation altogether.
//!
//! # The factorisation
//!
//! Up-looking, row by row (Davis 2006, §4.8, blockwise): with `D_j` the
//! 3×3 pivot blocks, row `k` of `L` and column `k` of `U` come from the
//! sparse triangular solves
//!
//! ```text
//! L Y = Ã_{0:k, k}     →  U_jk = D_j⁻¹ Y_j
//! Uᵀ Z = Ã_{k, 0:k}ᵀ   →  L_kj = Z_jᵀ D_j⁻¹
//! D_k = Ã_kk − Σ_j L_kj Y_j
//! ```
//!
//! visiting only the pattern of row `k` ([`Symbolic`]). For a symmetric
//! `Ã` the two solves coincide (`Z = Y`, `U = Lᵀ`): half the work and
//! storage, the `L D Lᵀ` of a symmetric positive definite matrix, stable
//! without pivoting. The non-symmetric form (the exact Jacobians of
//! [`Stiffness::Exact`](crate::force::Stiffness::Exact)) pivots only
//! inside each 3×3 block; it is exact where `A` is near definite (a mass
//! matrix plus `h`-scaled Jacobians), and a vanishing or non-finite pivot
//! is reported as a breakdown (the caller then falls back to BiCGSTAB).
//!
//! Which form is used is decided from the values: `Ã` is treated as
//! symmetric when `|Ã_ik − Ã_kiᵀ| ≤ 10⁻¹³ max|Ã|` over every block.
//!
//! # Why hand-written
//!
//! The matrix is block-structured (3×3 per particle pair) and filtered per
//! particle; a scalar sparse Cholesky crate (faer's, for one) would need a
//! scalar copy of it at every step and a heavy dependency (minutes of
//! compile time on a two-core CI). The block form keeps the particle
//! structure, works on the assembled [`BlockSparse`] in place, and on the
//! scenes it serves (chains: tridiagonal; cloths: banded, fill
//! `O(N² log N)` blocks under minimum degree) it is a few hundred lines.

use super::ordering::{Graph, Ordering};
use super::symbolic::{FactorCost, Symbolic};
use super::{BlockSparse, Filter, Projection};
use crate::Vec3;
use nalgebra::Matrix3;

const NONE: usize = usize::MAX;

/// Why a numerical factorisation failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Breakdown {
    /// The particle whose pivot block was singular or not finite.
    pub particle: usize,
}

/// The analysis of one pattern: which particles take part, the symbolic
/// factor, and where each block of `Ã` is read from `A`.
#[derive(Clone, Debug, Default)]
struct Analysis {
    /// The pattern it was made for.
    key_rows: Vec<usize>,
    key_cols: Vec<usize>,
    key_fixed: Vec<bool>,
    /// `particle[k]`: the particle at elimination position `k`.
    particle: Vec<usize>,
    symbolic: Symbolic,
    /// Upper column `k` of `Ã`: rows `a_rows[a_start[k] .. a_start[k + 1]]`
    /// (positions `< k`), read from slot `a_up` (`A_ik`) and `a_low`
    /// (`A_ki`) of `A`, `NONE` where not stored.
    a_start: Vec<usize>,
    a_rows: Vec<usize>,
    a_up: Vec<usize>,
    a_low: Vec<usize>,
    /// Slot of the diagonal block of each position.
    a_diag: Vec<usize>,
}

/// A reusable sparse direct solver of the filtered system: the symbolic
/// analysis is kept while the pattern and the fixed particles stay the
/// same, the numerical factor is recomputed by [`factor`](Self::factor).
#[derive(Clone, Debug, Default)]
pub struct DirectSolver {
    analysis: Option<Analysis>,
    lx: Vec<Matrix3<f64>>,
    ux: Vec<Matrix3<f64>>,
    dinv: Vec<Matrix3<f64>>,
    symmetric: bool,
    factored: bool,
    y: Vec<Matrix3<f64>>,
    z: Vec<Matrix3<f64>>,
    w: Vec<Vec3>,
    zc: Vec<Vec3>,
    az: Vec<Vec3>,
    dx: Vec<Vec3>,
}

fn same_key(an: &Analysis, a: &BlockSparse, filter: &Filter) -> bool {
    let (rows, cols) = a.pattern();
    an.key_rows == rows
        && an.key_cols == cols
        && an.key_fixed.len() == filter.len()
        && an
            .key_fixed
            .iter()
            .enumerate()
            .all(|(i, &f)| f == (*filter.get(i) == Projection::Fixed))
}

/// `S_i B S_j` for projections `si`, `sj`.
#[inline]
fn project(si: &Projection, b: &Matrix3<f64>, sj: &Projection) -> Matrix3<f64> {
    match (si, sj) {
        (Projection::Free, Projection::Free) => *b,
        _ => si.matrix() * b * sj.matrix(),
    }
}

impl DirectSolver {
    /// A solver with nothing analysed.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether the analysis must be (re)done for `a` under `filter`.
    pub fn needs_analysis(&self, a: &BlockSparse, filter: &Filter) -> bool {
        self.analysis
            .as_ref()
            .is_none_or(|an| !same_key(an, a, filter))
    }

    /// The cost of the factor of the current analysis.
    pub fn cost(&self) -> Option<FactorCost> {
        self.analysis.as_ref().map(|an| an.symbolic.cost)
    }

    /// Whether the last factorisation was symmetric (`L D Lᵀ`).
    pub fn is_symmetric(&self) -> bool {
        self.symmetric
    }

    /// Order and analyse the pattern of `a` under `filter` (fixed
    /// particles removed); returns the cost of the factor.
    pub fn analyse(&mut self, a: &BlockSparse, filter: &Filter, ordering: Ordering) -> FactorCost {
        let n = a.block_rows();
        let (rows, cols) = a.pattern();
        let fixed: Vec<bool> = (0..n)
            .map(|i| *filter.get(i) == Projection::Fixed)
            .collect();
        let mut node_of = vec![NONE; n];
        let mut nodes = Vec::new();
        for i in (0..n).filter(|&i| !fixed[i]) {
            node_of[i] = nodes.len();
            nodes.push(i);
        }
        let edges = (0..n).filter(|&i| !fixed[i]).flat_map(|i| {
            let node_of = &node_of;
            cols[rows[i]..rows[i + 1]]
                .iter()
                .filter(move |&&j| node_of[j] != NONE)
                .map(move |&j| (node_of[i], node_of[j]))
        });
        let graph = Graph::from_edges(nodes.len(), edges);
        let symbolic = Symbolic::analyse(&graph, ordering);
        let particle: Vec<usize> = symbolic.perm.iter().map(|&c| nodes[c]).collect();
        let mut position = vec![NONE; n];
        for (k, &p) in particle.iter().enumerate() {
            position[p] = k;
        }
        let (mut a_start, mut a_rows, mut a_up, mut a_low) = (vec![0], vec![], vec![], vec![]);
        let mut a_diag = Vec::with_capacity(particle.len());
        for (k, &pk) in particle.iter().enumerate() {
            for &c in graph.neighbours(node_of[pk]) {
                let pi = nodes[c];
                if position[pi] < k {
                    a_rows.push(position[pi]);
                    a_up.push(a.slot(pi, pk).unwrap_or(NONE));
                    a_low.push(a.slot(pk, pi).unwrap_or(NONE));
                }
            }
            a_start.push(a_rows.len());
            a_diag.push(a.slot(pk, pk).expect("every diagonal block is stored"));
        }
        let cost = symbolic.cost;
        self.analysis = Some(Analysis {
            key_rows: rows.to_vec(),
            key_cols: cols.to_vec(),
            key_fixed: fixed,
            particle,
            symbolic,
            a_start,
            a_rows,
            a_up,
            a_low,
            a_diag,
        });
        self.factored = false;
        cost
    }

    /// Factor `Ã` of `a` under `filter` numerically (analysing first if
    /// the pattern changed, with minimum degree / RCM chosen
    /// automatically).
    pub fn factor(&mut self, a: &BlockSparse, filter: &Filter) -> Result<(), Breakdown> {
        if self.needs_analysis(a, filter) {
            self.analyse(a, filter, Ordering::Auto);
        }
        self.factored = false;
        let an = self.analysis.as_ref().expect("analysed");
        let sym = &an.symbolic;
        let m = an.particle.len();
        let nnz = sym.row_index.len();
        // Symmetric? Compare every upper block with its mirror.
        let block = |slot: usize| {
            if slot == NONE {
                Matrix3::zeros()
            } else {
                *a.block_at(slot)
            }
        };
        let (mut asym, mut scale) = (0.0f64, 0.0f64);
        for k in 0..m {
            let d = a.block_at(an.a_diag[k]);
            scale = scale.max(d.amax());
            asym = asym.max((d - d.transpose()).amax());
            for e in an.a_start[k]..an.a_start[k + 1] {
                let (up, low) = (block(an.a_up[e]), block(an.a_low[e]));
                scale = scale.max(up.amax()).max(low.amax());
                asym = asym.max((up - low.transpose()).amax());
            }
        }
        self.symmetric = asym <= 1e-13 * scale;
        let symmetric = self.symmetric;
        self.lx.clear();
        self.lx.resize(nnz, Matrix3::zeros());
        self.ux.clear();
        if !symmetric {
            self.ux.resize(nnz, Matrix3::zeros());
        }
        self.dinv.clear();
        self.dinv.resize(m, Matrix3::zeros());
        for buf in [&mut self.y, &mut self.z] {
            buf.clear();
            buf.resize(m, Matrix3::zeros());
        }
        let (lx, ux, dinv, y, z) = (
            &mut self.lx,
            &mut self.ux,
            &mut self.dinv,
            &mut self.y,
            &mut self.z,
        );
        for k in 0..m {
            let pk = an.particle[k];
            let sk = filter.get(pk);
            // Scatter column k of Ã's upper part into y, row k into z.
            for e in an.a_start[k]..an.a_start[k + 1] {
                let i = an.a_rows[e];
                let si = filter.get(an.particle[i]);
                y[i] = project(si, &block(an.a_up[e]), sk);
                if !symmetric {
                    z[i] = project(sk, &block(an.a_low[e]), si).transpose();
                }
            }
            let mut d = project(sk, a.block_at(an.a_diag[k]), sk);
            if let Projection::Partial(s) = sk {
                d += Matrix3::identity() - s;
            }
            for p in sym.row_start[k]..sym.row_start[k + 1] {
                let j = sym.row_cols[p];
                let slot = sym.row_slot[p];
                let yj = std::mem::replace(&mut y[j], Matrix3::zeros());
                let col = sym.col_start[j]..slot;
                if symmetric {
                    for q in col {
                        y[sym.row_index[q]] -= lx[q] * yj;
                    }
                    let lkj = yj.transpose() * dinv[j];
                    d -= lkj * yj;
                    lx[slot] = lkj;
                } else {
                    let zj = std::mem::replace(&mut z[j], Matrix3::zeros());
                    for q in col {
                        let r = sym.row_index[q];
                        y[r] -= lx[q] * yj;
                        z[r] -= ux[q].transpose() * zj;
                    }
                    let lkj = zj.transpose() * dinv[j];
                    ux[slot] = dinv[j] * yj;
                    d -= lkj * yj;
                    lx[slot] = lkj;
                }
            }
            dinv[k] = invert_pivot(&d).ok_or(Breakdown { particle: pk })?;
        }
        self.factored = true;
        Ok(())
    }

    /// Whether a numerical factor is ready.
    pub fn is_factored(&self) -> bool {
        self.factored
    }

    /// Solve the filtered system `(I − S) Δv = z`, `S (A Δv − b) = 0` with
    /// the factor of the last [`factor`](Self::factor) (which must have been
    /// of this `a` and `filter`); `x` receives `Δv`.
    pub fn solve(
        &mut self,
        a: &BlockSparse,
        filter: &Filter,
        b: &[Vec3],
        z: &[Vec3],
        x: &mut [Vec3],
    ) {
        let n = a.block_rows();
        // z_c = (I − S) z and b̃ = S (b − A z_c).
        self.zc.clear();
        self.zc
            .extend((0..n).map(|i| z[i] - filter.get(i).apply(&z[i])));
        self.az.resize(n, Vec3::zeros());
        a.mul_vec(&self.zc, &mut self.az);
        for (r, bi) in self.az.iter_mut().zip(b) {
            *r = bi - *r;
        }
        filter.apply(&mut self.az);
        self.solve_reduced(filter, x);
        for (xi, zi) in x.iter_mut().zip(&self.zc) {
            *xi += zi;
        }
    }

    /// `x ← x + S Ã⁻¹ (S r)` for a residual `r` (a correction of
    /// iterative refinement: the prescribed part of `x` is left unchanged).
    pub fn correct(&mut self, filter: &Filter, r: &[Vec3], x: &mut [Vec3]) {
        self.az.clear();
        self.az.extend_from_slice(r);
        filter.apply(&mut self.az);
        let mut dx = std::mem::take(&mut self.dx);
        dx.resize(r.len(), Vec3::zeros());
        self.solve_reduced(filter, &mut dx);
        for (xi, di) in x.iter_mut().zip(&dx) {
            *xi += di;
        }
        self.dx = dx;
    }

    /// `x ← S Ã⁻¹ self.az` (zero on fixed particles).
    fn solve_reduced(&mut self, filter: &Filter, x: &mut [Vec3]) {
        let an = self.analysis.as_ref().expect("analysed");
        let sym = &an.symbolic;
        let m = an.particle.len();
        let w = &mut self.w;
        w.clear();
        w.extend(an.particle.iter().map(|&p| self.az[p]));
        for j in 0..m {
            let wj = w[j];
            for q in sym.col_start[j]..sym.col_start[j + 1] {
                w[sym.row_index[q]] -= self.lx[q] * wj;
            }
        }
        for (wj, d) in w.iter_mut().zip(&self.dinv) {
            *wj = d * *wj;
        }
        for j in (0..m).rev() {
            let mut acc = w[j];
            for q in sym.col_start[j]..sym.col_start[j + 1] {
                let u = if self.symmetric {
                    self.lx[q].transpose()
                } else {
                    self.ux[q]
                };
                acc -= u * w[sym.row_index[q]];
            }
            w[j] = acc;
        }
        x.fill(Vec3::zeros());
        for (k, &p) in an.particle.iter().enumerate() {
            x[p] = filter.get(p).apply(&w[k]);
        }
    }
}

/// The inverse of a pivot block, if it is regular and finite.
fn invert_pivot(d: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let scale = d.amax();
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    // Relative determinant test: a pivot whose columns are dependent to
    // roundoff is singular, whatever its scale.
    let det = d.determinant();
    let regular = det.abs() > 1e-14 * scale * scale * scale;
    if !regular {
        return None;
    }
    d.try_inverse()
        .filter(|inv| inv.iter().all(|e| e.is_finite()))
}
