//! The solver of the filtered implicit system, choosing between a sparse
//! direct factorisation and a Krylov iteration.
//!
//! # Which solve pays
//!
//! Block-Jacobi preconditioned CG needs about `√κ` iterations, and on a
//! stiff scene `κ ≈ 1 + h² k/m · λ_max(graph Laplacian)` is huge: on the
//! 1,000-particle chain at `ks = 10⁶`, `h = 10⁻²` it is ~10⁸, and CG takes
//! ~n iterations (block-Jacobi cannot carry information along a chain
//! faster than one particle per iteration). A direct factorisation costs
//! the same whatever the stiffness: its work depends only on the pattern
//! and the ordering, and is known before the first numerical factorisation
//! ([`FactorCost`]). So [`Strategy::Auto`] compares
//!
//! ```text
//! break-even = (factor flops + 2 · solve flops) / (flops of one Krylov iteration)
//! ```
//!
//! the number of Krylov iterations one factorisation is worth, with the
//! iterations it expects: [`AUTO_EXPECTED_ITERATIONS`] before it has seen
//! any, then the mean it observed on this pattern. The direct solve is
//! used when it is cheaper and its factor fits [`AUTO_MAX_FACTOR_BLOCKS`]
//! (a chain: break-even ≈ 2, always direct; a cloth: ≈ 10–60, direct once
//! CG needs more than that, which a stiff cloth does; a scene whose
//! factor would fill in almost completely, say long-range interactions:
//! iterative). [`Strategy::Direct`] and [`Strategy::Iterative`] force one.
//!
//! # Accuracy of the direct solve
//!
//! The factor is exact up to roundoff; the residual `S (b − A Δv)` is
//! recomputed from `A` and, while above the tolerance, reduced by
//! iterative refinement (`Δv ← Δv + Ã⁻¹ S r`, up to
//! [`MAX_REFINEMENTS`] times), each costing one product and one solve.
//! A breakdown (singular pivot) or a residual that refinement cannot bring
//! down falls back to the Krylov method, warm-started from the direct
//! solution, so the result is never worse than the iteration's.

use super::krylov::Krylov;
use super::ordering::Ordering;
use super::{BlockSparse, DirectSolver, Filter, Method};
use crate::Vec3;
use std::time::{Duration, Instant};

/// Which kind of solve [`Solver`] uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Strategy {
    /// The direct solve where its cost model says it pays (module docs),
    /// the Krylov method otherwise (default).
    #[default]
    Auto,
    /// Always the sparse direct solve (falls back to the Krylov method
    /// only on a breakdown).
    Direct,
    /// Always the Krylov method of [`SolverSettings::method`].
    Iterative,
}

/// Krylov iterations [`Strategy::Auto`] expects per solve before it has
/// observed any: a factorisation worth fewer is used from the first step.
pub const AUTO_EXPECTED_ITERATIONS: f64 = 30.0;

/// The largest factor (off-diagonal 3×3 blocks; 72 bytes each, twice for a
/// non-symmetric system) [`Strategy::Auto`] builds: 4·10⁶, about 290 MB.
pub const AUTO_MAX_FACTOR_BLOCKS: usize = 4_000_000;

/// Iterative refinement steps of a direct solve at most.
pub const MAX_REFINEMENTS: usize = 3;

/// Settings of the linear solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverSettings {
    /// The Krylov method (used by [`Strategy::Iterative`], by
    /// [`Strategy::Auto`] where the direct solve does not pay, and as the
    /// fallback of a direct breakdown).
    pub method: Method,
    /// Stop when the filtered residual is below `tolerance · |S b|`.
    /// Default `1e-10`.
    pub tolerance: f64,
    /// Give up a Krylov solve after this many iterations. Default 5000.
    pub max_iterations: usize,
    /// Direct, iterative, or chosen by cost. Default [`Strategy::Auto`].
    pub strategy: Strategy,
    /// The direct solver's fill-reducing ordering. Default [`Ordering::Auto`].
    pub ordering: Ordering,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            method: Method::ConjugateGradient,
            tolerance: 1e-10,
            max_iterations: 5000,
            strategy: Strategy::Auto,
            ordering: Ordering::Auto,
        }
    }
}

impl SolverSettings {
    /// The Krylov method alone (the solver before direct solves existed).
    pub fn iterative(method: Method) -> Self {
        Self {
            method,
            strategy: Strategy::Iterative,
            ..Self::default()
        }
    }

    /// The direct solve always.
    pub fn direct() -> Self {
        Self {
            strategy: Strategy::Direct,
            ..Self::default()
        }
    }
}

/// What one solve did.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SolveStats {
    /// Krylov iterations, or for a direct solve the refinement steps.
    pub iterations: usize,
    /// The final relative residual `|S (b − A Δv)| / |S b|`, recomputed
    /// from the solution (not the recursively updated one).
    pub residual: f64,
    /// Whether the residual reached the tolerance.
    pub converged: bool,
    /// Whether the result came from the direct solve.
    pub direct: bool,
}

/// Work counters of a [`Solver`] since its creation.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SolverWork {
    /// Symbolic analyses (orderings): one per new pattern.
    pub analyses: u64,
    /// Numerical factorisations.
    pub factorisations: u64,
    /// Solves answered by the direct solver.
    pub direct_solves: u64,
    /// Refinement steps of direct solves.
    pub refinements: u64,
    /// Solves answered by the Krylov method.
    pub krylov_solves: u64,
    /// Krylov iterations in total.
    pub krylov_iterations: u64,
    /// Direct solves that broke down or did not reach the tolerance and
    /// fell back to the Krylov method.
    pub fallbacks: u64,
    /// Time spent in symbolic analyses.
    pub analysis_time: Duration,
    /// Time spent in numerical factorisations.
    pub factor_time: Duration,
    /// Off-diagonal blocks of the current factor (0 before any analysis).
    pub factor_blocks: usize,
    /// The break-even iteration count of the current pattern (module docs).
    pub break_even: f64,
}

/// The solver of the filtered system: a [`DirectSolver`] and the
/// [`Krylov`] methods, chosen by [`SolverSettings::strategy`].
#[derive(Clone, Debug, Default)]
pub struct Solver {
    /// The settings.
    pub settings: SolverSettings,
    krylov: Krylov,
    direct: DirectSolver,
    work: SolverWork,
    /// Mean Krylov iterations observed on the current pattern, if any.
    observed: Option<f64>,
    /// Whether the last solve used a numerical factor that is still valid.
    last_direct: bool,
    /// A direct solve of the current pattern broke down: [`Strategy::Auto`]
    /// stops trying it until the pattern changes.
    direct_failed: bool,
    /// Checkpoint hook (issue 7): strategy memory to adopt when the first
    /// pattern is analysed, and whether one has been.
    adopted: Option<(Option<f64>, bool)>,
    analysed: bool,
    r: Vec<Vec3>,
    q: Vec<Vec3>,
}

impl Solver {
    /// A solver with `settings`.
    pub fn new(settings: SolverSettings) -> Self {
        Self {
            settings,
            ..Self::default()
        }
    }

    /// The work counters.
    pub fn work(&self) -> &SolverWork {
        &self.work
    }

    /// Zero the work counters (the analysis and the cost model are kept).
    pub fn reset_work(&mut self) {
        self.work = SolverWork {
            factor_blocks: self.work.factor_blocks,
            break_even: self.work.break_even,
            ..SolverWork::default()
        };
    }

    // Checkpoint hook (issue 7, exact resume of the implicit methods):
    // what `Strategy::Auto` has learnt about the current pattern.

    /// The strategy's memory of the current pattern: the running mean of
    /// Krylov iterations it observed, and whether a direct solve broke down.
    pub(crate) fn strategy_memory(&self) -> (Option<f64>, bool) {
        (self.observed, self.direct_failed)
    }

    /// Take `memory` (from [`strategy_memory`](Self::strategy_memory)) as
    /// what is known of the pattern: now if one has been analysed, else
    /// when the first one is (a resumed run analyses its pattern afresh).
    pub(crate) fn adopt_strategy_memory(&mut self, memory: (Option<f64>, bool)) {
        if self.analysed {
            (self.observed, self.direct_failed) = memory;
        } else {
            self.adopted = Some(memory);
        }
    }

    /// Solve `A Δv = b` under `filter`, with the prescribed part `z` (its
    /// constrained components are used; `x` receives `Δv`). `x` may hold
    /// an initial guess of the free part, used by the Krylov methods (its
    /// constrained part is replaced by `z`); zero it for none.
    pub fn solve(
        &mut self,
        a: &BlockSparse,
        filter: &Filter,
        b: &[Vec3],
        z: &[Vec3],
        x: &mut [Vec3],
    ) -> SolveStats {
        self.last_direct = false;
        if self.wants_direct(a, filter) {
            let t = Instant::now();
            let factored = self.direct.factor(a, filter);
            self.work.factor_time += t.elapsed();
            self.work.factorisations += 1;
            if factored.is_ok() {
                self.last_direct = true;
                if let Some(st) = self.direct_solve(a, filter, b, z, x) {
                    return st;
                }
            }
            self.work.fallbacks += 1;
            self.last_direct = false;
            self.direct_failed = true;
        }
        self.iterate(a, filter, b, z, x)
    }

    /// Like [`solve`](Self::solve) for the same matrix and filter as the
    /// previous call (a chord Newton iteration): the factor of that call
    /// is reused when it was a direct solve.
    pub fn resolve(
        &mut self,
        a: &BlockSparse,
        filter: &Filter,
        b: &[Vec3],
        z: &[Vec3],
        x: &mut [Vec3],
    ) -> SolveStats {
        if self.last_direct && !self.direct.needs_analysis(a, filter) {
            if let Some(st) = self.direct_solve(a, filter, b, z, x) {
                return st;
            }
            self.work.fallbacks += 1;
        }
        self.solve(a, filter, b, z, x)
    }

    /// Analyse a new pattern if needed and decide by the strategy.
    fn wants_direct(&mut self, a: &BlockSparse, filter: &Filter) -> bool {
        let strategy = self.settings.strategy;
        if strategy == Strategy::Iterative {
            return false;
        }
        if self.direct.needs_analysis(a, filter) {
            let t = Instant::now();
            let cost = self.direct.analyse(a, filter, self.settings.ordering);
            self.work.analysis_time += t.elapsed();
            self.work.analyses += 1;
            self.work.factor_blocks = cost.blocks;
            // One Krylov iteration: a product (18 flops a block) and about
            // ten vector operations of 3 values per particle (twice both
            // for BiCGSTAB, whose factor may also be twice as expensive).
            let iteration = 18.0 * a.stored_blocks() as f64 + 30.0 * a.block_rows() as f64;
            self.work.break_even =
                (cost.factor_flops() + 2.0 * cost.solve_flops()) / iteration.max(1.0);
            (self.observed, self.direct_failed) = self.adopted.take().unwrap_or((None, false));
            self.analysed = true;
        }
        match strategy {
            Strategy::Direct => true,
            _ => {
                let expected = self.observed.unwrap_or(AUTO_EXPECTED_ITERATIONS);
                !self.direct_failed
                    && self.work.factor_blocks <= AUTO_MAX_FACTOR_BLOCKS
                    && self.work.break_even <= expected
            }
        }
    }

    /// The direct solve with refinement; `None` when it cannot reach the
    /// tolerance (the caller falls back to the Krylov method).
    fn direct_solve(
        &mut self,
        a: &BlockSparse,
        filter: &Filter,
        b: &[Vec3],
        z: &[Vec3],
        x: &mut [Vec3],
    ) -> Option<SolveStats> {
        self.direct.solve(a, filter, b, z, x);
        let scale = {
            self.q.clear();
            self.q.extend_from_slice(b);
            filter.apply(&mut self.q);
            norm(&self.q)
        };
        let tol = self.settings.tolerance;
        let mut refinements = 0;
        loop {
            let res = self.residual(a, filter, b, x);
            let rel = if scale > 0.0 { res / scale } else { res };
            let finite = rel.is_finite() && x.iter().all(|v| v.iter().all(|e| e.is_finite()));
            if finite && rel <= tol {
                self.work.direct_solves += 1;
                self.work.refinements += refinements as u64;
                return Some(SolveStats {
                    iterations: refinements,
                    residual: rel,
                    converged: true,
                    direct: true,
                });
            }
            if !finite || refinements == MAX_REFINEMENTS {
                return None;
            }
            refinements += 1;
            let r = std::mem::take(&mut self.r);
            self.direct.correct(filter, &r, x);
            self.r = r;
        }
    }

    /// `|S (b − A x)|`, leaving `S (b − A x)` in `self.r`.
    fn residual(&mut self, a: &BlockSparse, filter: &Filter, b: &[Vec3], x: &[Vec3]) -> f64 {
        self.r.resize(b.len(), Vec3::zeros());
        a.mul_vec(x, &mut self.r);
        for (r, bi) in self.r.iter_mut().zip(b) {
            *r = bi - *r;
        }
        filter.apply(&mut self.r);
        norm(&self.r)
    }

    /// The Krylov solve; records the iterations for [`Strategy::Auto`].
    fn iterate(
        &mut self,
        a: &BlockSparse,
        filter: &Filter,
        b: &[Vec3],
        z: &[Vec3],
        x: &mut [Vec3],
    ) -> SolveStats {
        let st = self.krylov.solve(&self.settings, a, filter, b, z, x);
        self.work.krylov_solves += 1;
        self.work.krylov_iterations += st.iterations as u64;
        // A running mean that follows the scene (weight ¼ on the newest).
        let its = st.iterations as f64;
        self.observed = Some(self.observed.map_or(its, |m| 0.75 * m + 0.25 * its));
        st
    }
}

fn norm(a: &[Vec3]) -> f64 {
    a.iter().map(|v| v.norm_squared()).sum::<f64>().sqrt()
}
