//! [`PairForce`]: a pair law applied to every pair of particles closer than
//! its cutoff, found by the [`SpatialGrid`] (reference §4.3).
//!
//! # One evaluation
//!
//! 1. Rebuild the grid from the current positions (all particles, or the
//!    force's subset): `O(n)` ([`grid`](super::grid)).
//! 2. Gather positions (and velocities, when the law or the damping reads
//!    them) in the grid's sorted order, for locality, in the same pass.
//! 3. For every pair within the cutoff, with `a` the lower particle index,
//!    compute `[f_a, f_b]` from the law, plus the optional damping along
//!    the line of centres,
//!
//!    ```text
//!    f_a += −c (w·d) d / |d|²,   f_b −= the same,   w = v_a − v_b,  d = x_a − x_b
//!    ```
//!
//!    (the dissipative part of dissipative-particle-dynamics, without its
//!    noise), and add them into accumulators in sorted order: the layer
//!    accumulator, or the carry of a particle in the next layer (see the
//!    grid's "Slabs"). The slabs write to disjoint accumulators and all run
//!    in parallel.
//! 4. Add each particle's layer sum plus carry into the system's forces (in
//!    parallel: the sorted order is a permutation of the particles).
//!
//! Every accumulator receives its terms in an order fixed by the positions,
//! so the forces are bit-identical whatever the number of threads (the
//! system's [`Threads`](crate::parallel::Threads) setting). Each pair is
//! evaluated once and `f_b = −f_a` holds exactly for radial laws: the total
//! force is zero up to the rounding of the sums, and momentum is conserved.
//!
//! Buffers live in the group's cache ([`PairCache`]); after the first
//! evaluation nothing is allocated unless the scene grows. The energy and
//! the Jacobians ([`Force::potential_energy`], [`Force::add_jacobians`])
//! rebuild a grid kept in the force itself, which allocates nothing once
//! warm either. A scene without a `PairForce` has no such group and builds
//! no grid.
//!
//! # Bounded work
//!
//! A visit tests [`SpatialGrid::candidate_tests`] pairs, `m²/2` for a cell
//! of `m` particles: particles piled up on one point cost a quadratic
//! search that no cell size avoids (they all interact). Before visiting,
//! the force compares the count with its budget,
//!
//! ```text
//! tests ≤ max(PAIR_TESTS_FLOOR, PAIR_TESTS_PER_PARTICLE · n)     (2²⁷, 512 n)
//! ```
//!
//! (a scene at bounded density tests about `14 m̄` pairs per particle, `m̄`
//! the mean occupancy of a cell); over it, the evaluation is refused with
//! [`SimError::CrowdedGrid`] naming the count and the crowded cell.

use super::brute::{for_each_pair_brute, PairFinder};
use super::grid::{check_cutoff, Slab, SpatialGrid};
use super::pair::{Pair, PairJacobian, PairLaw};
use super::threads::{self, BLOCK, PARALLEL_MIN};
use crate::force::{Force, ForceContext, JacobianSink, PotentialKind, Stiffness};
use crate::parallel::{self, Par};
use crate::{error, SimError, Singularity, Vec3};
use nalgebra::Matrix3;
use std::sync::Mutex;

/// Candidate pair tests per particle a [`PairForce`] accepts before it
/// refuses an evaluation (module docs, "Bounded work").
pub const PAIR_TESTS_PER_PARTICLE: u64 = 512;

/// Candidate pair tests a [`PairForce`] always accepts, whatever the
/// number of particles: 2²⁷, a fraction of a second.
pub const PAIR_TESTS_FLOOR: u64 = 1 << 27;

/// The budget of candidate tests for `n` particles.
fn pair_budget(n: usize) -> u64 {
    PAIR_TESTS_FLOOR.max(PAIR_TESTS_PER_PARTICLE.saturating_mul(n as u64))
}

/// `Some((tests, budget))` when the grid's search is over its budget.
fn over_budget(grid: &SpatialGrid) -> Option<(u64, u64)> {
    let budget = pair_budget(grid.order.len());
    let tests = grid.candidate_tests();
    (tests > budget).then_some((tests, budget))
}

/// A grid kept inside a force for the evaluations that cannot reach the
/// group's cache (energy and Jacobians take `&self`). Cloning gives an
/// empty one; it takes no part in comparisons.
#[derive(Default)]
struct GridScratch(Mutex<SpatialGrid>);

impl Clone for GridScratch {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl PartialEq for GridScratch {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for GridScratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("GridScratch")
    }
}

/// A pair law acting on every pair of particles (or of a subset) closer
/// than the law's cutoff.
///
/// ```
/// use phasespace_sim::spatial::{PairForce, SoftRepulsion};
/// use phasespace_sim::{ParticleSystem, SimError, Vec3};
///
/// let mut sys = ParticleSystem::new();
/// for i in 0..3 {
///     sys.add_particle(1.0, Vec3::new(0.15 * i as f64, 0.0, 0.0), Vec3::zeros())?;
/// }
/// // k = 100 N/m within R = 0.2 m: only neighbours 0.15 m apart interact.
/// sys.add_force(PairForce::new(SoftRepulsion::new(100.0, 0.2)?))?;
/// sys.compute_forces()?;
/// let f = sys.force_accumulators();
/// assert!((f[0].x + 5.0).abs() < 1e-12 && f[1].x.abs() < 1e-12 && (f[2].x - 5.0).abs() < 1e-12);
/// # Ok::<(), SimError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct PairForce<L> {
    law: L,
    particles: Vec<usize>,
    /// Damping `c` along the line of centres (N·s/m), `c ≥ 0`; 0 by default.
    pub damping: f64,
    /// How pairs are found: the grid (default) or brute force.
    pub finder: PairFinder,
    scratch: GridScratch,
}

impl<L: PairLaw> PairForce<L> {
    /// `law` between every pair of particles of the system.
    pub fn new(law: L) -> Self {
        Self {
            law,
            particles: Vec::new(),
            damping: 0.0,
            finder: PairFinder::default(),
            scratch: GridScratch::default(),
        }
    }

    /// Act only among `particles` (each listed once); an empty list means
    /// every particle.
    pub fn on(mut self, particles: impl Into<Vec<usize>>) -> Self {
        self.particles = particles.into();
        self
    }

    /// Add damping `c` (N·s/m) along the line of centres of every
    /// interacting pair.
    pub fn with_damping(mut self, damping: f64) -> Self {
        self.damping = damping;
        self
    }

    /// Find pairs with `finder` ([`PairFinder::BruteForce`] is `O(n²)`,
    /// single-threaded: for small systems and reference runs).
    pub fn with_finder(mut self, finder: PairFinder) -> Self {
        self.finder = finder;
        self
    }

    /// The pair law.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// The interaction range (m).
    pub fn cutoff(&self) -> f64 {
        self.law.cutoff()
    }

    fn subset(&self) -> Option<&[usize]> {
        (!self.particles.is_empty()).then_some(&self.particles[..])
    }

    fn reads_velocity(&self) -> bool {
        L::USES_VELOCITY || self.damping > 0.0
    }

    /// Every pair within the cutoff as a [`Pair`] (with `a < b`), in the
    /// finder's order (for energy, Jacobians and diagnosis), on the grid
    /// kept in the force (a fresh one if another thread holds it).
    /// Returns `Err((tests, budget))`, visiting nothing, when the grid's
    /// search is over its budget.
    fn for_each_pair(
        &self,
        ctx: &ForceContext,
        mut visit: impl FnMut(usize, usize, &Pair),
    ) -> Result<(), (u64, u64)> {
        let read_v = self.reads_velocity();
        let to_pair = |a: usize, b: usize, d: Vec3, r2: f64| {
            let pair = Pair {
                xa: ctx.x[a],
                xb: ctx.x[b],
                va: if read_v { ctx.v[a] } else { Vec3::zeros() },
                vb: if read_v { ctx.v[b] } else { Vec3::zeros() },
                d,
                r2,
                t: ctx.t,
            };
            visit(a, b, &pair);
        };
        match self.finder {
            PairFinder::Grid => {
                let mut fresh = None;
                let mut held = self.scratch.0.try_lock();
                let grid = match held.as_deref_mut() {
                    Ok(grid) => grid,
                    Err(_) => fresh.insert(SpatialGrid::new()),
                };
                grid.rebuild(Par::SEQUENTIAL, ctx.x, None, self.subset(), self.cutoff());
                if let Some(over) = over_budget(grid) {
                    return Err(over);
                }
                grid.for_each_pair(to_pair);
            }
            PairFinder::BruteForce => {
                for_each_pair_brute(ctx.x, &self.particles, self.cutoff(), to_pair)
            }
        }
        Ok(())
    }

    /// The brute-force evaluation: pairs in selection order, added directly.
    fn evaluate_brute(&self, ctx: &ForceContext, f: &mut [Vec3]) {
        let c = self.damping;
        let _all_visited = self.for_each_pair(ctx, |a, b, pair| {
            let [mut fa, mut fb] = self.law.forces(pair);
            if c > 0.0 {
                let g = line_damping(pair, c);
                fa += g;
                fb -= g;
            }
            f[a] += fa;
            f[b] += fb;
        });
    }

    /// One evaluation into `f` with the buffers of `slot`.
    fn evaluate(&self, slot: &mut PairScratch, par: Par, ctx: &ForceContext, f: &mut [Vec3]) {
        if self.finder == PairFinder::BruteForce {
            return self.evaluate_brute(ctx, f);
        }
        let PairScratch { grid, acc, carry } = slot;
        let read_v = self.reads_velocity();
        let v = read_v.then_some(ctx.v);
        grid.rebuild(par, ctx.x, v, self.subset(), self.cutoff());
        let n = grid.order.len();
        if over_budget(grid).is_some() {
            // Refused: a non-finite force, which the system's check turns
            // into `SimError::CrowdedGrid` (see `singularity`).
            for &k in &grid.order {
                f[k as usize] = Vec3::repeat(f64::NAN);
            }
            return;
        }
        let order = &grid.order;
        acc.resize(n, Vec3::zeros());
        carry.resize(n, Vec3::zeros());
        let out = [&mut acc[..], &mut carry[..]];
        parallel::for_chunks(par, out, BLOCK, &|_, [a, c]| {
            a.fill(Vec3::zeros());
            c.fill(Vec3::zeros());
        });

        let grid = &*grid;
        let vel = &grid.vel[..];
        let (law, c, t) = (&self.law, self.damping, ctx.t);
        let kernel = |slab: &Slab, own: &mut [Vec3], next: &mut [Vec3]| {
            let (own_lo, next_lo) = (slab.own.lo as usize, slab.next.lo as usize);
            let pos = &grid.pos;
            grid.visit_slab(slab, |i, j, d, r2, in_next| {
                let swap = order[j] < order[i];
                let (a, b, d) = if swap { (j, i, -*d) } else { (i, j, *d) };
                let pair = Pair {
                    xa: pos[a],
                    xb: pos[b],
                    va: if read_v { vel[a] } else { Vec3::zeros() },
                    vb: if read_v { vel[b] } else { Vec3::zeros() },
                    d,
                    r2,
                    t,
                };
                let [mut fa, mut fb] = law.forces(&pair);
                if c > 0.0 {
                    let g = line_damping(&pair, c);
                    fa += g;
                    fb -= g;
                }
                let (fi, fj) = if swap { (fb, fa) } else { (fa, fb) };
                own[i - own_lo] += fi;
                if in_next {
                    next[j - next_lo] += fj;
                } else {
                    own[j - own_lo] += fj;
                }
            });
        };
        if let Some(first) = grid.slabs.first() {
            let next = &mut carry[first.next.lo as usize..];
            run_slabs(par, &grid.slabs, acc, next, &kernel);
        }
        let (acc, carry) = (&acc[..], &carry[..]);
        if self.subset().is_none() {
            // `order` is a permutation of the particles: each force is
            // written by one task.
            let out = threads::Scatter::new(f);
            threads::for_blocks(par, n, BLOCK, &|_, range| {
                for k in range {
                    // SAFETY: `order` holds every particle exactly once
                    // (the sorted items of `0..n`), so no two tasks touch
                    // one element.
                    unsafe { out.update(order[k] as usize, |fk| fk + (acc[k] + carry[k])) };
                }
            });
        } else {
            for k in 0..n {
                f[order[k] as usize] += acc[k] + carry[k];
            }
        }
    }
}

/// Run the `kernel` of every slab of `slabs`, in parallel when `par` is:
/// `own` holds the accumulators of the sorted particles from the first
/// slab's `own.lo` on, `next` the carry accumulators from its `next.lo` on.
/// Each slab writes only inside its own two ranges, which are disjoint from
/// every other slab's (see [`Slab`]).
fn run_slabs<K: Fn(&Slab, &mut [Vec3], &mut [Vec3]) + Sync>(
    par: Par,
    slabs: &[Slab],
    own: &mut [Vec3],
    next: &mut [Vec3],
    kernel: &K,
) {
    match slabs.len() {
        0 => {}
        1 => kernel(&slabs[0], own, next),
        len => {
            let mid = len / 2;
            let (first, split) = (&slabs[0], &slabs[mid]);
            let (own_l, own_r) = own.split_at_mut((split.own.lo - first.own.lo) as usize);
            let (next_l, next_r) = next.split_at_mut((split.next.lo - first.next.lo) as usize);
            parallel::join(
                par,
                || run_slabs(par, &slabs[..mid], own_l, next_l, kernel),
                || run_slabs(par, &slabs[mid..], own_r, next_r, kernel),
            );
        }
    }
}

/// The damping force on `a`: `−c (w·d) d / |d|²`; zero for coincident
/// particles, where the line of centres is undefined (the force has no
/// limit there; zero is the choice that keeps laws that are regular at
/// `r = 0`, like [`ShortRangeAttraction`](super::ShortRangeAttraction),
/// usable through such a state).
#[inline(always)]
fn line_damping(pair: &Pair, c: f64) -> Vec3 {
    if pair.r2 == 0.0 {
        return Vec3::zeros();
    }
    let w = pair.va - pair.vb;
    pair.d * (-c * w.dot(&pair.d) / pair.r2)
}

/// The Jacobian of [`line_damping`]: `(∂/∂d, ∂/∂w)` of the force on `a`.
fn line_damping_jacobian(pair: &Pair, c: f64) -> (Matrix3<f64>, Matrix3<f64>) {
    let (d, q) = (pair.d, pair.r2);
    if q == 0.0 {
        return (Matrix3::zeros(), Matrix3::zeros());
    }
    let w = pair.va - pair.vb;
    let wd = w.dot(&d);
    let dv = d * d.transpose() * (-c / q);
    let dx = (d * w.transpose() + Matrix3::identity() * wd - d * d.transpose() * (2.0 * wd / q))
        * (-c / q);
    (dx, dv)
}

/// The buffers of one [`PairForce`] of a group.
#[derive(Debug, Default)]
struct PairScratch {
    /// The grid, with positions and (when read) velocities in sorted order.
    grid: SpatialGrid,
    /// Accumulators of the pairs within a layer, in sorted order.
    acc: Vec<Vec3>,
    /// Accumulators of the pairs reaching into the next layer.
    carry: Vec<Vec3>,
}

/// The cache of a group of [`PairForce`]s: one grid and its buffers per
/// force.
#[derive(Debug, Default)]
pub struct PairCache {
    slots: Vec<PairScratch>,
}

impl<L: PairLaw> Force for PairForce<L> {
    type Cache = PairCache;

    fn kind(&self) -> &'static str {
        self.law.kind()
    }

    fn particles(&self) -> &[usize] {
        &self.particles
    }

    fn validate(&self) -> Result<(), SimError> {
        let kind = self.law.kind();
        self.law.validate()?;
        check_cutoff(kind, self.law.cutoff())?;
        error::check_non_negative(kind, "damping", self.damping)?;
        // A particle listed twice is refused by the system
        // (`SimError::RepeatedParticle`).
        if self.particles.len() > u32::MAX as usize {
            return Err(SimError::InvalidParameter {
                owner: kind,
                parameter: "particle count",
                expected: "at most 2³² − 1",
                value: self.particles.len() as f64,
            });
        }
        Ok(())
    }

    fn apply(&self, ctx: &ForceContext, f: &mut [Vec3]) {
        self.evaluate(&mut PairScratch::default(), Par::SEQUENTIAL, ctx, f);
    }

    fn prepare(forces: &[Self], cache: &mut PairCache) {
        cache.slots.resize_with(forces.len(), PairScratch::default);
    }

    fn apply_all(forces: &[Self], cache: &mut PairCache, ctx: &ForceContext, f: &mut [Vec3]) {
        if cache.slots.len() < forces.len() {
            Self::prepare(forces, cache);
        }
        // The system's thread setting (parallel.rs), for big enough work.
        let par = parallel::current();
        for (force, slot) in forces.iter().zip(cache.slots.iter_mut()) {
            let n = if force.particles.is_empty() {
                ctx.x.len()
            } else {
                force.particles.len()
            };
            force.evaluate(slot, par.at_least(n, PARALLEL_MIN), ctx, f);
        }
    }

    fn potential_kind(&self) -> PotentialKind {
        if L::HAS_POTENTIAL {
            PotentialKind::Elastic
        } else {
            PotentialKind::None
        }
    }

    /// `Σ_pairs U` in the grid's order (builds a grid: allocates).
    fn potential_energy(&self, ctx: &ForceContext) -> f64 {
        if !L::HAS_POTENTIAL {
            return 0.0;
        }
        let mut sum = 0.0;
        match self.for_each_pair(ctx, |_, _, pair| sum += self.law.potential(pair)) {
            Ok(()) => sum,
            // Refused as the forces are: not a number.
            Err(_) => f64::NAN,
        }
    }

    /// The first pair (in the finder's order) whose force is not finite,
    /// with its distance; or the refusal of a crowded grid.
    fn singularity(&self, ctx: &ForceContext) -> (Option<Vec<usize>>, Singularity) {
        let c = self.damping;
        let mut first = None;
        let visited = self.for_each_pair(ctx, |a, b, pair| {
            if first.is_some() {
                return;
            }
            let [mut fa, mut fb] = self.law.forces(pair);
            if c > 0.0 {
                let g = line_damping(pair, c);
                fa += g;
                fb -= g;
            }
            if !(fa.iter().chain(fb.iter()).all(|e| e.is_finite())) {
                first = Some((a, b, pair.r2.sqrt()));
            }
        });
        if let Err((tests, budget)) = visited {
            let mut grid = SpatialGrid::new();
            grid.rebuild(Par::SEQUENTIAL, ctx.x, None, self.subset(), self.cutoff());
            let detail = Singularity::Crowded {
                tests,
                budget,
                occupancy: grid.stats().max_occupancy,
                cutoff: self.cutoff(),
            };
            return (Some(Vec::new()), detail);
        }
        match first {
            Some((a, b, distance)) => (Some(vec![a, b]), Singularity::Pair { distance }),
            None => (Some(Vec::new()), Singularity::Unknown),
        }
    }

    fn add_jacobians(&self, ctx: &ForceContext, mode: Stiffness, sink: &mut dyn JacobianSink) {
        // A crowded grid adds nothing: its forces are refused already.
        let _all_visited = self.for_each_pair(ctx, |a, b, pair| {
            let Some(mut jac) = self.law.jacobian(pair, mode) else {
                return;
            };
            if self.damping > 0.0 {
                let (dx, dv) = line_damping_jacobian(pair, self.damping);
                let extra = PairJacobian::symmetric(
                    if mode == Stiffness::Exact {
                        dx
                    } else {
                        Matrix3::zeros()
                    },
                    dv,
                );
                for i in 0..2 {
                    for j in 0..2 {
                        jac.dfdx[i][j] += extra.dfdx[i][j];
                        jac.dfdv[i][j] += extra.dfdv[i][j];
                    }
                }
            }
            let ids = [a, b];
            for i in 0..2 {
                for j in 0..2 {
                    sink.add_block(ids[i], ids[j], &jac.dfdx[i][j], &jac.dfdv[i][j]);
                }
            }
        });
    }

    fn has_jacobians(&self) -> bool {
        L::HAS_JACOBIAN
    }
}
