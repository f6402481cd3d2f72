//! The batched evaluation of an energy-force group: runs, lanes, scatter.
//!
//! Every force is the law of eq. 2 as
//! [`EnergyForce::apply`](crate::force::Force::apply) computes it,
//! `fᵢ = Σ_k (−ks C_k − kd Ċ_k) J_ki`, with the generated straight-line
//! program; the kernel changes only how the group is walked and summed,
//! and (on AVX-512) how `1/√s` is computed:
//!
//! * **Runs.** [`Layout::new`] sorts the group by *shape* (the offsets
//!   `p_i − p_0` of a force's particles) and first particle, and cuts it
//!   into maximal stretches of forces `k = 0, 1, …` whose particles advance
//!   together, `p_i(k) = p_i(0) + k` for every `i`, and whose positions in
//!   the group form an arithmetic progression `first + k · stride` (forces
//!   added row by row, or interleaved kind by kind as a cloth adds its
//!   structural and shear springs per particle, or in reverse). Parameters,
//!   `ks` and `kd` may differ from force to force. Runs are cut into pieces
//!   of at most [`PIECE`] forces; forces in no run of at least
//!   [`MIN_RUN`] are evaluated one by one, in group order. Each piece keeps
//!   a copy of its first force, so the kernel reads the pieces as one
//!   sequential stream.
//! * **Lanes, AVX-512** ([`super::avx512`]). Eight forces of a piece per
//!   register through the lane program the compiler generates
//!   ([`Constraint::eval_lanes`]): the same operations as the scalar
//!   [`Constraint::eval`], except that a norm and a division by it use
//!   `rsqrt14` and Newton steps, as the hand-written spring kernel does
//!   (about one unit in the last place; exact at singular points: see
//!   [`Lanes`](crate::constraint::Lanes)). The terms of slots less than 8
//!   particles apart are summed in registers and added once (see
//!   [`super::avx512::piece_add`]).
//! * **Lanes, AVX2** ([`super::avx2`]). Four forces of a piece per
//!   register through the force program ([`Constraint::force_lanes`]: the
//!   terms as the compiler simplified them, as the scalar
//!   `EnergyForce::terms` computes them; measured as fast as the lane
//!   program's `C`, `J`, `Ċ` then `s J` on chains of areas, angles and
//!   volumes), with correctly rounded `√`
//!   and `/`, and `1/√s` as `√s · (1/s)` (within 1.5 units in the last
//!   place; on the AMD Zen 3 it was measured on, faster than the
//!   single-precision estimate and Newton steps: see that module). The
//!   terms go through a zero-padded buffer; slots less than 16 particles
//!   apart are added in one sweep, each accumulator once.
//! * **Lanes, elsewhere.** Inside a piece every load is from a contiguous
//!   slice (`x[p_i(0) + k]`, `v[p_i(0) + k]`) and the loop over `k` calls
//!   the inlined generated force program (or `eval`) with no dependence
//!   between iterations, so the compiler vectorises it. The generated code
//!   is plain `f64` arithmetic without fused multiply-adds (unless the
//!   target has them), and vector square roots and divisions are correctly
//!   rounded, so a lane computes the same bits as the scalar
//!   `EnergyForce::terms`. The
//!   terms are kept in a small buffer and added afterwards in `N` sweeps,
//!   one per particle slot (the `a`-ends, then the `b`-ends, …): within a
//!   sweep the particles are distinct and consecutive, and the sweeps run
//!   one after the other, so they are correct when the ranges overlap (a
//!   chain's `b` is the next link's `a`). A constraint without a force
//!   program (a hand-written [`Constraint`]) takes this path on AVX-512
//!   and AVX2 too. On x86-64, where the lane kernels serve every generated
//!   constraint, the loop calls the one out-of-line scalar program instead
//!   of inlining its own copy (a copy per constraint of what a CPU with
//!   AVX2 never runs), and is not vectorised.
//! * **What a constraint instantiates.** The kernels are generic in the
//!   constraint, so every constraint type used as a force compiles its own
//!   copy of them; they are written so that each of its programs is
//!   inlined once: the force program on AVX2 lanes, the lane program on
//!   AVX-512 lanes, the scalar force program (out of line, for the
//!   force-by-force paths), `eval` (out of line, for a constraint without a
//!   force program), `value` and `eval_second`. The slab schedule runs a
//!   `dyn` body, and the Jacobian assembly is generic in `N` and `D` only,
//!   so neither is compiled again per constraint. `benches/compile_cost.sh`
//!   measures what a constraint costs to build.
//! * **Threads.** Pieces are the items of a [`SlabSchedule`] (see
//!   [`crate::parallel`]). A particle receives its terms in an order fixed
//!   by the layout and the schedule, both functions of the forces alone,
//!   and every piece is evaluated by the same kernel on any thread, so the
//!   group's forces are the same bits on any number of threads. The order
//!   differs from a plain loop over [`apply`](crate::force::Force::apply),
//!   so the sums agree with it to rounding, not bit for bit; for `D > 1`
//!   the components' terms are summed before they are added.
//!
//! [`SlabSchedule`]: crate::parallel::SlabSchedule

use super::EnergyForce;
use crate::constraint::Constraint;
use crate::force::ForceContext;
use crate::Vec3;

/// Longest piece (forces); bounds the term buffer of the scatter.
pub(super) const PIECE: usize = 64;

/// Forces per chunk of the AVX-512 kernel: one register of `f64`.
pub(super) const LANES: usize = 8;

/// The term buffer of a piece: `PIECE` vectors per particle slot, and a
/// chunk of slack for the unused lanes of a partial last chunk.
pub(super) type Terms<const N: usize> = [[Vec3; PIECE + LANES]; N];

/// Runs shorter than this are evaluated force by force.
pub(super) const MIN_RUN: usize = 4;

/// Forces `first + k · stride`, `k < len`, of a group whose particles are
/// those of the first force plus `k`.
///
/// The piece keeps a copy of its first force (`head`: its particles, and
/// for a uniform piece everything every lane needs), so that the kernel
/// reads the pieces as one sequential stream: the first forces of the
/// pieces, taken from the group, would be a read of a random cache line
/// (and often a random page) per piece, which no prefetcher follows.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Piece<C, const N: usize, const D: usize> {
    /// A copy of the piece's first force.
    pub(super) head: EnergyForce<C, N, D>,
    /// Position of the piece's first force in the group.
    pub(super) first: u32,
    /// Step between the group positions of consecutive forces.
    pub(super) stride: i32,
    /// Number of forces, `2 ..= PIECE`.
    pub(super) len: u32,
    /// Whether every force of the piece has the same parameters, `ks` and
    /// `kd` (bit for bit): then the first force's constraint serves every
    /// lane, with nothing loaded per force.
    pub(super) uniform: bool,
}

impl<C, const N: usize, const D: usize> Piece<C, N, D> {
    /// Group position of the `k`-th force.
    #[inline(always)]
    pub(super) fn at(&self, k: usize) -> usize {
        (self.first as isize + k as isize * self.stride as isize) as usize
    }
}

/// The pieces of a group, in the order of the lowest particle they touch,
/// and the forces in no run, in group order.
///
/// The items of the thread schedule are `0..pieces.len()` for the pieces,
/// then `pieces.len() + j` for `singles[j]`.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Layout<C, const N: usize, const D: usize> {
    pub(super) pieces: Vec<Piece<C, N, D>>,
    pub(super) singles: Vec<u32>,
    /// The number of forces the layout was derived from.
    pub(super) forces: usize,
    /// False when the group is too large for the compact indices (then
    /// the caller loops over the forces).
    pub(super) usable: bool,
}

impl<C, const N: usize, const D: usize> Default for Layout<C, N, D> {
    fn default() -> Self {
        Self {
            pieces: Vec::new(),
            singles: Vec::new(),
            forces: 0,
            usable: false,
        }
    }
}

impl<C: Constraint<N, D>, const N: usize, const D: usize> Layout<C, N, D> {
    /// Derive the runs of `forces` (see the module docs).
    pub(super) fn new(forces: &[EnergyForce<C, N, D>]) -> Self {
        let fits = forces.len() <= i32::MAX as usize
            && forces
                .iter()
                .all(|f| f.particles.iter().all(|&p| p < isize::MAX as usize));
        if !fits {
            // Too many forces for the compact pieces: one force per piece
            // would not fit either; the caller falls back to the plain loop.
            return Self {
                forces: forces.len(),
                ..Self::default()
            };
        }
        let shape = |f: &EnergyForce<C, N, D>| -> [isize; N] {
            let p0 = f.particles.first().copied().unwrap_or(0) as isize;
            f.particles.map(|p| p as isize - p0)
        };
        let first_particle = |f: &EnergyForce<C, N, D>| f.particles.first().copied().unwrap_or(0);
        let mut order: Vec<u32> = (0..forces.len() as u32).collect();
        order.sort_by_cached_key(|&i| {
            let f = &forces[i as usize];
            (shape(f), first_particle(f), i)
        });
        let mut pieces = Vec::with_capacity(forces.len() / PIECE + 1);
        let mut singles = Vec::new();
        let mut j = 0;
        while j < order.len() {
            let head = &forces[order[j] as usize];
            let (s0, p0) = (shape(head), first_particle(head));
            let stride = order
                .get(j + 1)
                .map_or(1, |&next| next as i64 - order[j] as i64);
            let mut len = 1;
            while let Some(&next) = order.get(j + len) {
                let f = &forces[next as usize];
                let follows = shape(f) == s0
                    && first_particle(f) == p0 + len
                    && next as i64 - order[j + len - 1] as i64 == stride;
                if !follows {
                    break;
                }
                len += 1;
            }
            if len < MIN_RUN || N == 0 {
                singles.extend_from_slice(&order[j..j + len]);
            } else {
                let mut k = 0;
                while k < len {
                    let here = PIECE.min(len - k);
                    let members = &order[j + k..j + k + here];
                    let key = constants(&forces[members[0] as usize]);
                    let uniform = members
                        .iter()
                        .all(|&m| constants(&forces[m as usize]) == key);
                    pieces.push(Piece {
                        head: forces[members[0] as usize].clone(),
                        first: members[0],
                        stride: stride as i32,
                        len: here as u32,
                        uniform,
                    });
                    k += here;
                }
            }
            j += len;
        }
        // Sorted through a key vector of plain tuples: a sort over the
        // pieces themselves would instantiate the sort for every constraint.
        let lowest = |p: &Piece<C, N, D>| p.head.particles.iter().copied().min();
        let mut keys: Vec<(Option<usize>, u32, usize)> = (pieces.iter().enumerate())
            .map(|(j, p)| (lowest(p), p.first, j))
            .collect();
        keys.sort_unstable();
        let mut slots: Vec<Option<Piece<C, N, D>>> = pieces.into_iter().map(Some).collect();
        let pieces: Vec<Piece<C, N, D>> = (keys.iter())
            .map(|&(_, _, j)| slots[j].take().expect("each piece once"))
            .collect();
        singles.sort_unstable();
        Self {
            pieces,
            singles,
            forces: forces.len(),
            usable: true,
        }
    }

    /// The particles each piece writes to (for the slab schedule).
    pub(super) fn spans(&self, forces: &[EnergyForce<C, N, D>]) -> Vec<std::ops::Range<usize>> {
        let span = |p: &[usize; N], len: usize| {
            let lo = p.iter().copied().min().unwrap_or(0);
            let hi = p.iter().copied().max().map_or(0, |p| p + len);
            lo..hi
        };
        let pieces = self
            .pieces
            .iter()
            .map(|p| span(&p.head.particles, p.len as usize));
        pieces
            .chain(
                self.singles
                    .iter()
                    .map(|&i| span(&forces[i as usize].particles, 1)),
            )
            .collect()
    }
}

/// The bits of what a force's evaluation depends on besides its
/// particles: parameters, `ks`, `kd`. (The constraint trait's contract:
/// particles and parameters are the whole constraint, see
/// [`Constraint::from_parts`]; the particle indices only say where `x`
/// comes from, so a constraint with equal parameters evaluates any lane.)
fn constants<C: Constraint<N, D>, const N: usize, const D: usize>(
    force: &EnergyForce<C, N, D>,
) -> Vec<u64> {
    let mut key: Vec<u64> = force
        .constraint
        .parameters()
        .iter()
        .map(|p| p.to_bits())
        .collect();
    key.extend([force.ks.to_bits(), force.kd.to_bits()]);
    key
}

/// The kernels of the pieces, chosen at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kernel {
    /// Eight forces per register by the lane program ([`super::avx512`]).
    #[cfg(target_arch = "x86_64")]
    Avx512,
    /// Four forces per register by the lane program ([`super::avx2`]).
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// The inlined scalar `eval` in a loop the compiler vectorises.
    Portable,
}

impl Kernel {
    /// The best this CPU has.
    #[inline]
    pub(super) fn best() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::layout::avx512::available() {
                return Kernel::Avx512;
            }
            if super::avx2::available() {
                return Kernel::Avx2;
            }
        }
        Kernel::Portable
    }

    /// Every kernel this CPU can run, best first (for the tests).
    #[cfg(test)]
    pub(super) fn available() -> Vec<Kernel> {
        let mut kernels = Vec::with_capacity(3);
        #[cfg(target_arch = "x86_64")]
        {
            if crate::layout::avx512::available() {
                kernels.push(Kernel::Avx512);
            }
            if super::avx2::available() {
                kernels.push(Kernel::Avx2);
            }
        }
        kernels.push(Kernel::Portable);
        kernels
    }
}

/// The items `items` of one slab (singles first, in the plain loop, then
/// pieces) into the window `f` of the accumulators
/// that starts at particle `base`, with the kernel compiled for the best
/// instruction set this CPU has.
pub(super) fn tile<C: Constraint<N, D>, const N: usize, const D: usize>(
    forces: &[EnergyForce<C, N, D>],
    layout: &Layout<C, N, D>,
    items: &[u32],
    ctx: &ForceContext,
    base: usize,
    f: &mut [Vec3],
) {
    tile_on(Kernel::best(), forces, layout, items, ctx, base, f)
}

/// [`tile`] with `kernel`, which the CPU must have (see [`Kernel::best`]).
pub(super) fn tile_on<C: Constraint<N, D>, const N: usize, const D: usize>(
    kernel: Kernel,
    forces: &[EnergyForce<C, N, D>],
    layout: &Layout<C, N, D>,
    items: &[u32],
    ctx: &ForceContext,
    base: usize,
    f: &mut [Vec3],
) {
    // A slab's items are in increasing order: its pieces, then its singles.
    let pieces = layout.pieces.len();
    let (runs, singles) = items.split_at(items.partition_point(|&i| (i as usize) < pieces));
    for &j in singles {
        forces[layout.singles[j as usize - pieces] as usize].add_into(ctx, f, base);
    }
    if runs.is_empty() {
        return;
    }
    match kernel {
        // SAFETY: Kernel::Avx512 is only chosen with AVX-512F present.
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx512 => unsafe { tile_avx512(forces, layout, runs, ctx, base, f) },
        // SAFETY: Kernel::Avx2 is only chosen with AVX2 present.
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2 => unsafe { tile_avx2(forces, layout, runs, ctx, base, f) },
        Kernel::Portable => tile_with(forces, layout, runs, ctx, base, f),
    }
}

/// The pieces `items` with the AVX-512 lane kernel ([`super::avx512`]),
/// or force by force where the constraint has no lane program.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn tile_avx512<C: Constraint<N, D>, const N: usize, const D: usize>(
    forces: &[EnergyForce<C, N, D>],
    layout: &Layout<C, N, D>,
    items: &[u32],
    ctx: &ForceContext,
    base: usize,
    f: &mut [Vec3],
) {
    tile_lanes(forces, layout, items, ctx, base, f, |piece, state, f| {
        // SAFETY: AVX-512F (caller); the layout's pieces lie in the state,
        // and the schedule gives each its window.
        unsafe { super::avx512::piece_add(piece, forces, state, base, f) }
    })
}

/// The pieces `items` with the AVX2 lane kernel ([`super::avx2`]), or
/// force by force (vectorised by the compiler for AVX2) where the
/// constraint has no lane program.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn tile_avx2<C: Constraint<N, D>, const N: usize, const D: usize>(
    forces: &[EnergyForce<C, N, D>],
    layout: &Layout<C, N, D>,
    items: &[u32],
    ctx: &ForceContext,
    base: usize,
    f: &mut [Vec3],
) {
    tile_lanes(forces, layout, items, ctx, base, f, |piece, state, f| {
        // SAFETY: AVX2 (caller); the layout's pieces lie in the state, and
        // the schedule gives each its window.
        unsafe { super::avx2::piece_add(piece, forces, state, base, f) }
    })
}

/// The pieces `items` through one instruction set's `piece_add` (inlined
/// into that set's `tile_*`), or force by force from the first piece it
/// declines (a constraint without a lane program declines every piece).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn tile_lanes<C: Constraint<N, D>, const N: usize, const D: usize>(
    forces: &[EnergyForce<C, N, D>],
    layout: &Layout<C, N, D>,
    items: &[u32],
    ctx: &ForceContext,
    base: usize,
    f: &mut [Vec3],
    piece_add: impl Fn(&Piece<C, N, D>, (&[f64], &[f64], f64), &mut [Vec3]) -> bool,
) {
    let state = (
        crate::layout::flat(ctx.x),
        crate::layout::flat(ctx.v),
        ctx.t,
    );
    for (j, &i) in items.iter().enumerate() {
        if !piece_add(&layout.pieces[i as usize], state, f) {
            return tile_with(forces, layout, &items[j..], ctx, base, f);
        }
    }
}

/// The pieces `items` by the portable kernel: each force's terms by the
/// scalar force program in a loop the compiler vectorises, then the
/// scatter. Out of line, one copy per constraint for every instruction set
/// (a lane kernel falls back to it for a constraint without a lane
/// program).
#[inline(never)]
fn tile_with<C: Constraint<N, D>, const N: usize, const D: usize>(
    forces: &[EnergyForce<C, N, D>],
    layout: &Layout<C, N, D>,
    items: &[u32],
    ctx: &ForceContext,
    base: usize,
    f: &mut [Vec3],
) {
    let mut terms: Terms<N> = [[Vec3::zeros(); PIECE + LANES]; N];
    for &i in items {
        let piece = &layout.pieces[i as usize];
        piece_terms(forces, piece, ctx, &mut terms);
        scatter(piece.head.particles, piece.len as usize, &terms, base, f);
    }
}

/// The terms of the forces of `piece` into `terms[i][k]`, each by the
/// inlined scalar `EnergyForce::terms` (the force program
/// [`Constraint::force_lanes`] on one `f64` lane, or [`Constraint::eval`]).
#[inline(always)]
fn piece_terms<C: Constraint<N, D>, const N: usize, const D: usize>(
    forces: &[EnergyForce<C, N, D>],
    piece: &Piece<C, N, D>,
    ctx: &ForceContext,
    terms: &mut Terms<N>,
) {
    // Each lane reads its own force (a uniform piece's are all equal to
    // its head): one copy of the inlined program, not one per way of
    // reading the constants.
    let len = piece.len as usize;
    run_terms(
        len,
        piece.head.particles,
        ctx,
        |k| &forces[piece.at(k)],
        terms,
    );
}

/// The per-particle terms of the `len ≤ PIECE` forces `lane(k)` whose
/// particles are `p0 + k`, into `terms[i][k]`: the loop the compiler
/// vectorises (`lane` is a constant, a contiguous or a strided read).
#[inline(always)]
fn run_terms<'a, C: Constraint<N, D>, const N: usize, const D: usize>(
    len: usize,
    p0: [usize; N],
    ctx: &ForceContext,
    lane: impl Fn(usize) -> &'a EnergyForce<C, N, D>,
    terms: &mut Terms<N>,
) {
    let len = len.min(PIECE);
    let xs: [&[Vec3]; N] = p0.map(|p| &ctx.x[p..p + len]);
    let vs: [&[Vec3]; N] = p0.map(|p| &ctx.v[p..p + len]);
    for k in 0..len {
        let x: [Vec3; N] = std::array::from_fn(|i| xs[i][k]);
        let v: [Vec3; N] = std::array::from_fn(|i| vs[i][k]);
        // On x86-64 the lane kernels serve every generated constraint and
        // this loop only the others: the out-of-line scalar program, not
        // a second inlined copy of it.
        #[cfg(target_arch = "x86_64")]
        let t = lane(k).terms_out_of_line(&x, &v, ctx.t);
        #[cfg(not(target_arch = "x86_64"))]
        let t = lane(k).terms(&x, &v, ctx.t);
        for (buf, t) in terms.iter_mut().zip(t) {
            buf[k] = t;
        }
    }
}

/// Add the terms of a piece of `len` forces on particles `p0 + k` into the
/// window `f` (from particle `base`): one contiguous sweep per particle
/// slot, the sweeps one after the other.
#[inline(always)]
fn scatter<const N: usize>(
    p0: [usize; N],
    len: usize,
    terms: &Terms<N>,
    base: usize,
    f: &mut [Vec3],
) {
    for (p, terms) in p0.iter().zip(terms) {
        let at = p - base;
        for (f, t) in f[at..at + len].iter_mut().zip(&terms[..len]) {
            *f += t;
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::constraint::{Distance, TriangleArea};
    use crate::force::Force;
    use crate::parallel::{self, Par};

    /// xorshift64: a small deterministic generator in [−½, ½).
    pub(in crate::force::energy) fn rng(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// A jittered `n × n` grid.
    fn grid(n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
        let mut rnd = rng(0x9E37_79B9_7F4A_7C15);
        let mut x = Vec::new();
        let mut v = Vec::new();
        for i in 0..n {
            for j in 0..n {
                x.push(Vec3::new(
                    j as f64 + 0.3 * rnd(),
                    i as f64 + 0.3 * rnd(),
                    0.3 * rnd(),
                ));
                v.push(Vec3::new(rnd(), rnd(), rnd()));
            }
        }
        (x, v)
    }

    /// The plain loop over `apply`, and the batched group on one and on two
    /// threads: the threads give the same bits, the loop the same forces
    /// to rounding (`tol` of the largest term).
    fn check<C: Constraint<N, D>, const N: usize, const D: usize>(
        forces: &[EnergyForce<C, N, D>],
        x: &[Vec3],
        v: &[Vec3],
        tol: f64,
    ) -> Layout<C, N, D> {
        let mass = vec![1.0; x.len()];
        let ctx = ForceContext {
            x,
            v,
            mass: &mass,
            t: 0.3,
        };
        let mut plain = vec![Vec3::zeros(); x.len()];
        let mut largest = 0.0f64;
        for force in forces {
            let mut one = vec![Vec3::zeros(); x.len()];
            force.apply(&ctx, &mut one);
            largest = one.iter().map(|f| f.amax()).fold(largest, f64::max);
            force.apply(&ctx, &mut plain);
        }
        let mut cache = super::super::EnergyCache::default();
        EnergyForce::prepare(forces, &mut cache);
        let mut one = vec![Vec3::zeros(); x.len()];
        parallel::scoped(Par::SEQUENTIAL, || {
            EnergyForce::apply_all(forces, &mut cache, &ctx, &mut one)
        });
        let mut two = vec![Vec3::zeros(); x.len()];
        parallel::scoped(Par::new(true), || {
            EnergyForce::apply_all(forces, &mut cache, &ctx, &mut two)
        });
        let bits = |f: &[Vec3]| -> Vec<u64> {
            f.iter()
                .flat_map(|f| f.iter().map(|e| e.to_bits()))
                .collect()
        };
        assert_eq!(bits(&one), bits(&two), "threads changed the result");
        for (i, (a, b)) in plain.iter().zip(&one).enumerate() {
            assert!(
                (a - b).amax() <= tol * largest,
                "particle {i}: {a:?} vs {b:?}"
            );
        }
        cache.layout
    }

    fn distance(x: &[Vec3], a: usize, b: usize, ks: f64) -> EnergyForce<Distance, 2, 1> {
        let r = 0.9 * (x[a] - x[b]).norm();
        Distance {
            particles: [a, b],
            r,
        }
        .spring(ks, 0.1 * ks)
    }

    #[test]
    fn rows_interleaved_and_reversed_runs_match_the_plain_loop() {
        let n = 40;
        let (x, v) = grid(n);
        let mut rnd = rng(7);
        // Row by row for each offset (stride 1), then interleaved per
        // particle (stride 2), all with per-force constants, then reversed
        // with equal constants, and a few strays (including one across the
        // whole grid).
        let mut forces = Vec::new();
        for d in [1, n] {
            for a in 0..n * n - d {
                forces.push(distance(&x, a, a + d, 30.0 + rnd()));
            }
        }
        for a in 0..n * n - n - 1 {
            forces.push(distance(&x, a, a + n + 1, 20.0));
            forces.push(distance(&x, a + 1, a + n, 20.0));
        }
        for a in (0..n * n - 2).rev() {
            let d = Distance {
                particles: [a + 2, a],
                r: 1.5,
            };
            forces.push(d.spring(5.0, 0.5));
        }
        forces.push(distance(&x, 0, n * n - 1, 1.0));
        forces.push(distance(&x, 7, 3, 2.0));
        let layout = check(&forces, &x, &v, 1e-14);
        let run_forces: usize = layout.pieces.iter().map(|p| p.len as usize).sum();
        assert_eq!(
            run_forces,
            forces.len() - 2,
            "every force but the strays is in a run"
        );
        assert!(layout.pieces.iter().any(|p| p.stride == 2));
        assert!(layout.pieces.iter().any(|p| p.stride == -1));
        assert!(
            layout.pieces.iter().any(|p| p.uniform) && layout.pieces.iter().any(|p| !p.uniform)
        );
        assert!(layout.pieces.iter().all(|p| (p.len as usize) <= PIECE));
    }

    #[test]
    fn triangles_and_random_pairs_match_the_plain_loop() {
        let n = 24;
        let (x, v) = grid(n);
        let p = |i: usize, j: usize| i * n + j;
        let mut tris = Vec::new();
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                for particles in [
                    [p(i, j), p(i + 1, j), p(i, j + 1)],
                    [p(i + 1, j + 1), p(i, j + 1), p(i + 1, j)],
                ] {
                    tris.push(TriangleArea { particles, a0: 0.4 }.spring(3.0, 0.2));
                }
            }
        }
        let layout = check(&tris, &x, &v, 1e-14);
        assert!(layout.pieces.iter().any(|p| p.uniform));
        // Random pairs: no runs, force by force.
        let mut rnd = rng(11);
        let m = x.len();
        let pick = |r: f64| (((r + 0.5) * m as f64) as usize).min(m - 1);
        let pairs: Vec<_> = (0..2000)
            .filter_map(|_| {
                let (a, b) = (pick(rnd()), pick(rnd()));
                (a != b).then(|| distance(&x, a, b, 10.0))
            })
            .collect();
        let layout = check(&pairs, &x, &v, 1e-14);
        assert!(layout.singles.len() > pairs.len() / 2);
    }

    /// Every kernel this CPU can run (AVX-512, AVX2, portable), chosen
    /// explicitly, on chains `k → k + d` of distance springs (near slots
    /// `d < 4` and `d < 8`, far slots, near-coincident links, per-force
    /// and uniform constants, partial last chunks) against the
    /// hand-written spring of eq. 1, the exact scalar law: every particle's
    /// force to 1e-12 of the sum of its springs' magnitudes.
    #[test]
    fn every_kernel_matches_eq_1_on_chains() {
        use crate::force::DampedSpring;
        let mut rnd = rng(0x0123_4567_89AB_CDEF);
        let n = 2_001;
        let x: Vec<Vec3> = (0..n)
            .map(|k| {
                // Runs of three particles within 1e-6 of each other.
                let jitter = if k % 7 < 3 { 1e-7 } else { 0.3 };
                Vec3::new(k as f64 * 1e-7, 0.0, 0.0) + Vec3::new(rnd(), rnd(), rnd()) * jitter
            })
            .collect();
        let v: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rnd(), rnd(), rnd()) * 3.0)
            .collect();
        let mass = vec![1.0; n];
        let ctx = ForceContext {
            x: &x,
            v: &v,
            mass: &mass,
            t: 0.0,
        };
        for d in [1, 2, 3, 4, 5, 7, 8, 11, 16, 17, 64] {
            let mut hand = Vec::new();
            let mut generated = Vec::new();
            for k in 0..n - d {
                let (r, ks, kd) = if (k / 64) % 2 == 0 {
                    (0.2, 50.0, 0.5)
                } else {
                    (rnd().abs(), 100.0 * rnd().abs(), rnd().abs())
                };
                hand.push(DampedSpring::new(k, k + d, r, ks, kd));
                generated.push(
                    Distance {
                        particles: [k, k + d],
                        r,
                    }
                    .spring(ks, kd),
                );
            }
            let mut expected = vec![Vec3::zeros(); n];
            let mut magnitude = vec![0.0; n];
            for s in &hand {
                let [a, b] = s.particles;
                let fa = s.force_on_a(&x[a], &x[b], &v[a], &v[b]);
                expected[a] += fa;
                expected[b] -= fa;
                magnitude[a] += fa.norm();
                magnitude[b] += fa.norm();
            }
            let layout = Layout::new(&generated);
            assert!(layout.pieces.iter().any(|p| p.uniform));
            assert!(layout.pieces.iter().any(|p| !p.uniform));
            let items: Vec<u32> =
                (0..(layout.pieces.len() + layout.singles.len()) as u32).collect();
            for kernel in Kernel::available() {
                let mut f = vec![Vec3::zeros(); n];
                tile_on(kernel, &generated, &layout, &items, &ctx, 0, &mut f);
                for i in 0..n {
                    let err = (f[i] - expected[i]).norm();
                    assert!(
                        err <= 1e-12 * magnitude[i].max(f64::MIN_POSITIVE),
                        "{kernel:?}, d = {d}, particle {i}: eq. 1 {:?}, batched {:?}",
                        expected[i],
                        f[i]
                    );
                }
            }
        }
    }

    #[test]
    fn a_singular_lane_gives_non_finite_forces_on_its_own_particles() {
        let n = 20;
        let (mut x, v) = grid(n);
        let forces: Vec<_> = (0..n * n - 1)
            .map(|a| distance(&x, a, a + 1, 10.0))
            .collect();
        x[101] = x[100];
        let mass = vec![1.0; x.len()];
        let ctx = ForceContext {
            x: &x,
            v: &v,
            mass: &mass,
            t: 0.0,
        };
        let mut cache = super::super::EnergyCache::default();
        EnergyForce::prepare(&forces, &mut cache);
        let mut f = vec![Vec3::zeros(); x.len()];
        EnergyForce::apply_all(&forces, &mut cache, &ctx, &mut f);
        for (i, f) in f.iter().enumerate() {
            let finite = f.iter().all(|e| e.is_finite());
            assert_eq!(finite, !(100..=101).contains(&i), "particle {i}: {f:?}");
        }
    }
}
