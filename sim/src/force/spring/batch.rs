//! The batched kernel of the damped-spring group.
//!
//! Each spring's force is the law of
//! [`DampedSpring::force_on_a`](super::DampedSpring::force_on_a); the kernel
//! changes only how it is computed and summed:
//!
//! * **Runs.** [`SpringCache::prepare`] splits the group into maximal
//!   stretches of consecutive springs `k` whose particles advance together,
//!   `a_k = a₀ + k`, `b_k = b₀ + k`, with equal constants (the rows and
//!   columns of a grid: a cloth's structural, shear and bend springs form
//!   runs of length `N − 1` to `N(N − 1)`). Groups that do not form runs
//!   (random networks) use the scalar loop.
//! * **Structure of arrays.** Positions and velocities are transposed once
//!   per evaluation into `x, y, z` arrays; inside a run every load is then
//!   a contiguous slice and the loop over a chunk of 8 springs has no
//!   dependence between lanes, so it vectorises (explicit AVX-512 or AVX2
//!   code chosen at run time, portable code otherwise).
//! * **Scatter.** A piece's forces (at most 64 springs) are added to its
//!   `a` particles, then subtracted from its `b` particles, in two
//!   contiguous updates. Within a chunk the `a` indices are distinct and so
//!   are the `b` indices; the updates run one after the other, so they are
//!   correct even when the two ranges overlap.
//! * **Threads.** The pieces (or, for the scalar loop, the springs) are
//!   put on a [`SlabSchedule`]: slabs of particles at least as wide as
//!   any piece's span, even slabs in parallel, then odd slabs, then the
//!   few wider pieces on one thread. Every accumulator receives its terms
//!   in an order fixed by the schedule, which depends on the springs only,
//!   so the forces are the same bits on any number of threads (see
//!   [`crate::parallel`]).
//! * **One pass.** Without wider pieces (a grid), the particles are cut
//!   into one part per thread and each part is *swept*
//!   ([`SlabSchedule::sweep_part`]): slabs in an order that keeps the
//!   schedule's order per accumulator, each block of particles transposed
//!   just before its first piece and added back right after its last, on a
//!   window of eight slabs of coordinate arrays that stays in the cache.
//!   Memory traffic per evaluation is then one read of `x`, `v` and one
//!   read-modify-write of `f`, instead of three passes over the whole
//!   system and its coordinate arrays. [`SpringCache::parts`] exposes the
//!   parts so that an integrator can update each block of particles right
//!   behind the sweep (`ParticleSystem::forces_then`). With wider pieces
//!   the transposition, the pieces and the add-back are three passes
//!   (swept on one thread).
//! * **Inverse length.** On AVX-512, `1/|l|` comes from the hardware
//!   estimate `rsqrt14` refined by two Newton steps
//!   `y ← y (3 − |l|² y²)/2` (relative error `2⁻¹⁴ → 2⁻²⁸ → ≈ 2⁻⁵³`),
//!   instead of a square root and a division, which would bound the kernel
//!   by their latency. On AVX2 (no double-precision estimate) the law is
//!   rearranged so that the square root and the division run side by side
//!   (see [`super::avx2`]). The force then agrees with the scalar law to a
//!   few units in the last place, not bit for bit; the portable path uses
//!   `1/√|l|²` exactly as the scalar law. Either way the order of summation
//!   into a particle differs from the scalar loop's.

//!
//! **Other laws.** The kernel is generic over its law ([`Law`]; the AVX2
//! chunks over [`super::avx2::PairLaw`]): a generated constraint of two
//! mirrored particles (`f_b = −f_a` exactly) runs on it too, with its runs
//! from [`SpringCache::from_runs`] (see `force::energy::pairs`).

use super::DampedSpring;
#[cfg(target_arch = "x86_64")]
use super::{avx2, avx512};
use crate::force::ForceContext;
use crate::parallel::{self, Par, SlabSchedule, Sweep};
use crate::Vec3;
use std::ops::Range;
use std::sync::{Mutex, PoisonError};

/// A stretch of `len` springs with `a = a0 + k`, `b = b0 + k` and the same
/// constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Run {
    pub(crate) len: usize,
    pub(crate) a0: usize,
    pub(crate) b0: usize,
    pub(crate) rest: f64,
    pub(crate) ks: f64,
    pub(crate) kd: f64,
    /// For a law other than the spring's ([`Law`]): the position in its
    /// group of a force that holds the run's constants.
    pub(crate) id: u32,
    /// Whether [`SpringCache::order_for_locality`] swapped `a0` and `b0`
    /// (to orient the piece `a0 < b0`): exact for the symmetric spring
    /// law; another law evaluates its pair the other way round and
    /// negates the result.
    pub(crate) flip: bool,
}

impl Run {
    /// The particles the run writes to.
    fn span(&self) -> std::ops::Range<usize> {
        self.a0.min(self.b0)..self.a0.max(self.b0) + self.len
    }
}

/// Runs shorter than this on average are not worth the layout change.
const MIN_MEAN_RUN: usize = 8;

/// Longest piece of a run after [`SpringCache::order_for_locality`], a
/// multiple of [`LANES`].
pub(super) const PIECE: usize = 64;

/// Springs per chunk: one AVX-512 register of `f64`.
pub(super) const LANES: usize = 8;

/// Particles per block of the per-particle passes (transposition, add-back)
/// when they are split over threads.
const BLOCK: usize = 1024;

/// Narrowest slab of the thread schedule (particles).
const MIN_SLAB: usize = 64;

/// The spring group's derived layout and its buffers.
#[derive(Debug, Default)]
pub struct SpringCache {
    runs: Vec<Run>,
    /// Positions, velocities and force accumulators as structure of arrays:
    /// `[x, y, z, vx, vy, vz, fx, fy, fz]`, one buffer (see
    /// [`soa_arrays`]) per part of the particles being swept at once (or one
    /// for the whole system).
    soa: Vec<Mutex<Vec<f64>>>,
    batched: bool,
    /// The slabs and the particles of each part of the last
    /// [`parts`](Self::parts), and the particle count they were made for;
    /// the next cut, compared with the last before it replaces it.
    parts: Vec<Range<usize>>,
    part_particles: Vec<Range<usize>>,
    parts_for: Option<usize>,
    next_parts: Vec<Range<usize>>,
    /// Which pieces (batched) or springs (scalar) run together on one
    /// thread, for the particle count the schedule was built for.
    schedule: Option<SlabSchedule>,
}

impl SpringCache {
    /// Derive the runs from the group.
    pub fn prepare(&mut self, springs: &[DampedSpring]) {
        self.runs.clear();
        self.schedule = None;
        self.parts_for = None;
        let mut k = 0;
        while k < springs.len() {
            let first = springs[k];
            let [a0, b0] = first.particles;
            let mut len = 1;
            while let Some(s) = springs.get(k + len) {
                let same = s.particles == [a0 + len, b0 + len]
                    && (s.rest, s.ks, s.kd) == (first.rest, first.ks, first.kd);
                if !same {
                    break;
                }
                len += 1;
            }
            self.runs.push(Run {
                len,
                a0,
                b0,
                rest: first.rest,
                ks: first.ks,
                kd: first.kd,
                id: 0,
                flip: false,
            });
            k += len;
        }
        self.batched = !springs.is_empty() && springs.len() >= MIN_MEAN_RUN * self.runs.len();
        if self.batched {
            self.order_for_locality();
        }
    }

    /// The cache of another law's group ([`Law`]) from its runs: batched
    /// when they are long enough on average, as for springs; `None`
    /// otherwise.
    pub(crate) fn from_runs(runs: Vec<Run>, forces: usize) -> Option<Self> {
        if forces == 0 || forces < MIN_MEAN_RUN * runs.len() {
            return None;
        }
        let mut cache = SpringCache {
            runs,
            batched: true,
            ..Default::default()
        };
        cache.order_for_locality();
        Some(cache)
    }

    /// Add the forces of a batched group with the pair law `law` into `f`
    /// (a cache from [`from_runs`](Self::from_runs)), as
    /// [`apply`](Self::apply) does for springs: split over threads as
    /// [`parallel::current`] allows, the same bits either way.
    pub(crate) fn apply_law(&mut self, law: &impl Law, ctx: &ForceContext, f: &mut [Vec3]) {
        debug_assert!(self.batched, "a law's cache is batched");
        self.schedule(&[], ctx.x.len());
        self.evaluate_runs(parallel::current(), (law, Isa::best()), ctx, f);
    }

    /// [`evaluate`] on the runs, schedule (built) and windows of this cache.
    fn evaluate_runs(
        &mut self,
        par: Par,
        law: (&impl Law, Isa),
        ctx: &ForceContext,
        f: &mut [Vec3],
    ) {
        let Self {
            runs,
            soa,
            schedule,
            ..
        } = self;
        let schedule = schedule.as_ref().expect("built before");
        evaluate(par, law, runs, schedule, ctx, soa, f);
    }

    /// Cut runs into pieces of at most [`PIECE`] springs and sort the
    /// pieces by the lowest particle they touch, so that the kernel sweeps
    /// the particles once, with every kind of spring of a neighbourhood
    /// processed while its particles are in the L1 cache (instead of one
    /// sweep of the whole system per kind of spring).
    fn order_for_locality(&mut self) {
        let mut pieces = Vec::with_capacity(self.runs.len());
        for run in &self.runs {
            let mut k = 0;
            // Oriented a < b (exact: see the AVX-512 kernel's docs).
            let (a0, b0) = (run.a0.min(run.b0), run.a0.max(run.b0));
            while k < run.len {
                let len = PIECE.min(run.len - k);
                pieces.push(Run {
                    len,
                    a0: a0 + k,
                    b0: b0 + k,
                    flip: run.flip != (run.b0 < run.a0),
                    ..*run
                });
                k += len;
            }
        }
        pieces.sort_by_key(|r| r.a0.min(r.b0));
        self.runs = pieces;
    }

    /// The thread schedule for `n` particles, built on first use.
    fn schedule(&mut self, springs: &[DampedSpring], n: usize) -> &SlabSchedule {
        if self.schedule.as_ref().map(SlabSchedule::len) != Some(n) {
            let spans: Vec<_> = if self.batched {
                self.runs.iter().map(Run::span).collect()
            } else {
                springs
                    .iter()
                    .map(|s| {
                        let [a, b] = s.particles;
                        a.min(b)..a.max(b) + 1
                    })
                    .collect()
            };
            self.schedule = Some(SlabSchedule::new(n, &spans, MIN_SLAB));
        }
        self.schedule.as_ref().expect("just built")
    }

    /// Cut the particles `0..n` into consecutive parts, part `k` about
    /// `shares[k]` of them ([`SlabSchedule::parts_weighted`]), whose forces
    /// [`apply_part`](Self::apply_part) computes on their own (at once, on
    /// different threads), each with exactly the bits of
    /// [`apply`](Self::apply) whatever the cut; `None` when the group's
    /// layout does not allow it (no runs, or pieces wider than a slab).
    pub(crate) fn parts(
        &mut self,
        springs: &[DampedSpring],
        n: usize,
        shares: &[f64],
    ) -> Option<&[Range<usize>]> {
        if !self.batched {
            return None;
        }
        let fresh = self.schedule.as_ref().map(SlabSchedule::len) == Some(n);
        if !fresh {
            self.schedule(springs, n);
            self.parts_for = None;
        }
        let schedule = self.schedule.as_ref().expect("built above");
        schedule.parts_weighted(shares, &mut self.next_parts);
        if self.parts_for != Some(n) || self.next_parts != self.parts {
            std::mem::swap(&mut self.parts, &mut self.next_parts);
            self.part_particles.clear();
            self.part_particles
                .extend(self.parts.iter().map(|s| schedule.part_particles(s)));
            self.parts_for = Some(n);
            self.soa
                .resize_with(self.parts.len().max(self.soa.len()), Default::default);
        }
        (!self.parts.is_empty()).then_some(&self.part_particles[..])
    }

    /// Add the forces of the group on the particles of part `k` of the last
    /// [`parts`](Self::parts) into `f`, the accumulators of those particles
    /// only (`f[0]` is the part's first particle).
    ///
    /// # Panics
    /// Without a preceding `parts` for this system size.
    ///
    /// `done(r, &f[r])` is called as soon as the particles `r` (indices
    /// into `f`) have all their forces, in increasing order, covering the
    /// whole part: a caller can finish them while they are in the cache.
    pub(crate) fn apply_part(&self, k: usize, ctx: &ForceContext, f: &mut [Vec3], done: Done) {
        let schedule = self.schedule.as_ref().expect("parts() first");
        assert_eq!(
            schedule.len(),
            ctx.x.len(),
            "parts() for another system size"
        );
        let mut buf = self.soa[k].lock().unwrap_or_else(PoisonError::into_inner);
        let part = Some(self.parts[k].clone());
        let kernel = ((&SpringLaw, Isa::best()), &self.runs[..], schedule);
        sweep(kernel, ctx, part, &mut buf, f, Some(done));
    }

    /// Add the forces of every spring of the group into `f`, splitting the
    /// work over threads as [`parallel::current`] allows (bit-identical
    /// results either way).
    pub fn apply(&mut self, springs: &[DampedSpring], ctx: &ForceContext, f: &mut [Vec3]) {
        self.apply_with(Isa::best(), springs, ctx, f);
    }

    /// [`apply`](Self::apply) with the kernel compiled for `isa` (which the
    /// CPU must have: see [`Isa::available`]).
    fn apply_with(
        &mut self,
        isa: Isa,
        springs: &[DampedSpring],
        ctx: &ForceContext,
        f: &mut [Vec3],
    ) {
        let n = ctx.x.len();
        let par = parallel::current();
        if !self.batched {
            let schedule = self.schedule(springs, n);
            schedule.run(par, [f], &|items, base, [f]| {
                for &i in items {
                    let s = &springs[i as usize];
                    let [a, b] = s.particles;
                    let fa = s.force_on_a(&ctx.x[a], &ctx.x[b], &ctx.v[a], &ctx.v[b]);
                    f[a - base] += fa;
                    f[b - base] -= fa;
                }
            });
            return;
        }
        self.schedule(springs, n);
        self.evaluate_runs(par, (&SpringLaw, isa), ctx, f);
    }
}

/// The instruction sets the kernel is compiled for, chosen at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Isa {
    /// Explicit 512-bit code ([`super::avx512`]): `rsqrt14` and Newton
    /// steps, fused multiply-adds, masked tails, scatter in registers.
    #[cfg(target_arch = "x86_64")]
    Avx512,
    /// Explicit 256-bit code ([`super::avx2`]): square root and division
    /// side by side, fused multiply-adds, register shifts for the near
    /// springs, transposition by in-register shuffles.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// The portable code for the baseline instruction set.
    Portable,
}

impl Isa {
    /// The best this CPU has.
    pub(crate) fn best() -> Isa {
        Self::available()[0]
    }

    /// Every kernel this CPU can run, best first.
    pub(super) fn available() -> Vec<Isa> {
        let mut isas = Vec::with_capacity(3);
        #[cfg(target_arch = "x86_64")]
        {
            if crate::layout::avx512::available() {
                isas.push(Isa::Avx512);
            }
            if crate::layout::avx2::available() {
                isas.push(Isa::Avx2);
            }
        }
        isas.push(Isa::Portable);
        isas
    }
}

/// The nine coordinate arrays of `n` particles in `buf`, each padded by
/// [`LANES`] numbers (so that a run's tail can be computed as a full chunk)
/// and starting on a 64-byte boundary (so that whole-register loads and
/// stores at multiples of 8 particles never split a cache line).
fn soa_arrays(buf: &mut Vec<f64>, n: usize) -> [&mut [f64]; 9] {
    const ALIGN: usize = 64 / std::mem::size_of::<f64>();
    // One extra line per array keeps the strides off powers of two.
    let stride = (n + LANES).next_multiple_of(ALIGN) + ALIGN;
    buf.resize(9 * stride + ALIGN, 0.0);
    let skip = buf.as_ptr().align_offset(64).min(ALIGN);
    let mut rest = &mut buf[skip..];
    [(); 9].map(|_| {
        let (array, tail) = std::mem::take(&mut rest).split_at_mut(stride);
        rest = tail;
        &mut array[..n + LANES]
    })
}

/// The whole batched evaluation: transpose (and zero the SoA
/// accumulators), every piece on the thread schedule, add back into `f`.
///
/// Without pieces wider than a slab (a grid's springs) the particles are
/// cut into one part per thread, each swept in one pass on its own window of
/// coordinate arrays ([`sweep`], [`SlabSchedule::sweep_part`]); the result
/// is the same bits for any number of parts. With wide pieces the passes
/// run one after the other over the whole system (on one thread, also in
/// one sweep).
fn evaluate<L: Law>(
    par: Par,
    (law, isa): (&L, Isa),
    runs: &[Run],
    schedule: &SlabSchedule,
    ctx: &ForceContext,
    windows: &mut Vec<Mutex<Vec<f64>>>,
    f: &mut [Vec3],
) {
    let n = ctx.x.len();
    let par = par.at_least(n, 2 * BLOCK);
    if let Some(parts) = schedule.parts(par.threads()) {
        windows.resize_with(parts.len(), Default::default);
        let job = |part: Range<usize>, buf: &mut Vec<f64>, f: &mut [Vec3]| {
            sweep(((law, isa), runs, schedule), ctx, Some(part), buf, f, None)
        };
        return sweep_parts(par, schedule, &parts, windows, f, &job);
    }
    windows.resize_with(1, Default::default);
    let buf = windows[0].get_mut().unwrap_or_else(PoisonError::into_inner);
    if !par.is_parallel() {
        return sweep(((law, isa), runs, schedule), ctx, None, buf, f, None);
    }
    let mut soa = soa_arrays(buf, n);
    {
        let bufs = soa.each_mut().map(|b| &mut b[..n]);
        parallel::for_chunks(par, bufs, BLOCK, &|base, bufs| {
            let len = bufs[0].len();
            let (x, v) = (&ctx.x[base..base + len], &ctx.v[base..base + len]);
            transpose_block(isa, x, v, bufs);
        });
    }
    let [px, py, pz, vx, vy, vz, fx, fy, fz] = soa;
    let state = State {
        x: [px, py, pz],
        v: [vx, vy, vz],
        origin: 0,
    };
    schedule.run(
        par,
        [&mut fx[..n], &mut fy[..n], &mut fz[..n]],
        &|items, base, out| law.tile(isa, runs, items, &state, base, out),
    );
    let (fx, fy, fz) = (&fx[..n], &fy[..n], &fz[..n]);
    parallel::for_chunks(par, [f], BLOCK, &|base, [f]| {
        let r = base..base + f.len();
        add_back_block(isa, f, [&fx[r.clone()], &fy[r.clone()], &fz[r]]);
    });
}

/// Run `job(part, window, f)` for every part at once (when `par` is), each
/// with its own window buffer and the forces of its own particles.
fn sweep_parts(
    par: Par,
    schedule: &SlabSchedule,
    parts: &[Range<usize>],
    windows: &mut [Mutex<Vec<f64>>],
    f: &mut [Vec3],
    job: &(impl Fn(Range<usize>, &mut Vec<f64>, &mut [Vec3]) + Sync),
) {
    if let ([part], [buf]) = (parts, &mut *windows) {
        let buf = buf.get_mut().unwrap_or_else(PoisonError::into_inner);
        return job(part.clone(), buf, f);
    }
    let mid = parts.len() / 2;
    let base = schedule.part_particles(&parts[0]).start;
    let cut = schedule.part_particles(&parts[mid]).start - base;
    let (fl, fr) = f.split_at_mut(cut);
    let (wl, wr) = windows.split_at_mut(mid);
    parallel::join(
        par,
        || sweep_parts(par, schedule, &parts[..mid], wl, fl, job),
        || sweep_parts(par, schedule, &parts[mid..], wr, fr, job),
    );
}

/// What a sweep calls when particles are finished: `done(r, &f[r])`.
pub(crate) type Done<'a> = &'a mut dyn FnMut(Range<usize>, &[Vec3]);

/// Slabs of particles a sweep keeps as coordinate arrays.
const WINDOW_SLABS: usize = 8;

/// The batched evaluation of one part of the particles (`Some(slabs)`, see
/// [`SlabSchedule::sweep_part`]; `f` holds that part's forces) or of all of
/// them (`None`), on the calling thread, in one pass (calling
/// `done(r, &f[r])`, `r` relative to `f`, as soon as particles are
/// finished): each block of
/// particles is transposed just before the first piece that reads it and
/// added back right after the last piece that writes it, so a large system
/// streams through the cache once instead of three times. The pieces run
/// in an order that gives every accumulator its terms in the same order as
/// the parallel schedule, so both compute the same bits.
///
/// The coordinate arrays hold only a window of [`WINDOW_SLABS`] slabs,
/// from particle `origin` on: when the next block does not fit, the live
/// particles (entered, not yet left: at most three slabs) move to the
/// front. The arrays then stay in the cache instead of being written back
/// to memory on every evaluation. With wide pieces (which may touch any
/// particle, so nothing leaves before the end) the window is the whole
/// system.
fn sweep<L: Law>(
    ((law, isa), runs, schedule): ((&L, Isa), &[Run], &SlabSchedule),
    ctx: &ForceContext,
    part: Option<Range<usize>>,
    buf: &mut Vec<f64>,
    f: &mut [Vec3],
    mut done: Option<Done>,
) {
    let n = ctx.x.len();
    let cap = if schedule.wide_items() == 0 {
        (WINDOW_SLABS * schedule.width()).min(n)
    } else {
        n
    };
    let f_base = part
        .as_ref()
        .map_or(0, |p| schedule.part_particles(p).start);
    let mut soa = soa_arrays(buf, cap);
    // The window starts at the first particle entered.
    let (mut origin, mut left) = (None::<usize>, 0);
    let stage = |stage: Sweep| match stage {
        Sweep::Enter(r) => {
            let mut at = *origin.get_or_insert_with(|| {
                left = r.start;
                r.start
            });
            if r.end - at > cap {
                for array in soa.iter_mut() {
                    array.copy_within(left - at..r.start - at, 0);
                }
                at = left;
                origin = Some(at);
            }
            let w = r.start - at..r.end - at;
            let bufs = soa.each_mut().map(|b| &mut b[w.clone()]);
            transpose_block(isa, &ctx.x[r.clone()], &ctx.v[r], bufs);
        }
        Sweep::Items(items) => {
            let at = origin.expect("entered before items");
            let [px, py, pz, vx, vy, vz, fx, fy, fz] = soa.each_mut();
            let state = State {
                x: [px, py, pz].map(|a| &**a),
                v: [vx, vy, vz].map(|a| &**a),
                origin: at,
            };
            let out = [&mut fx[..cap], &mut fy[..cap], &mut fz[..cap]];
            law.tile(isa, runs, items, &state, at, out);
        }
        Sweep::Leave(r) => {
            let at = origin.expect("entered before leaving");
            let w = r.start - at..r.end - at;
            let acc = [6, 7, 8].map(|c| &soa[c][w.clone()]);
            let own = r.start - f_base..r.end - f_base;
            add_back_block(isa, &mut f[own.clone()], acc);
            if let Some(done) = done.as_mut() {
                done(own.clone(), &f[own]);
            }
            left = r.end;
        }
    };
    match part {
        Some(slabs) => schedule.sweep_part(slabs, stage),
        None => schedule.sweep(stage),
    }
}

/// Positions and velocities of a block of particles into the first six
/// coordinate arrays, the last three (the accumulators) zeroed.
#[inline]
fn transpose_block(isa: Isa, x: &[Vec3], v: &[Vec3], mut bufs: [&mut [f64]; 9]) {
    // The explicit kernels do whole chunks of particles, the portable code
    // the rest (or everything).
    let whole = bufs.each_mut().map(|b| &mut **b);
    let done = match isa {
        // SAFETY: Isa::Avx512 is only chosen with AVX-512F present.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { avx512::transpose(x, v, whole) },
        // SAFETY: Isa::Avx2 is only chosen with AVX2 and FMA present.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { avx2::transpose(x, v, whole) },
        Isa::Portable => 0,
    };
    let [px, py, pz, vx, vy, vz, fx, fy, fz] = bufs.map(|b| &mut b[done..]);
    transpose(&x[done..], [px, py, pz]);
    transpose(&v[done..], [vx, vy, vz]);
    fx.fill(0.0);
    fy.fill(0.0);
    fz.fill(0.0);
}

/// `f += (fx, fy, fz)` over a block of particles.
#[inline]
fn add_back_block(isa: Isa, f: &mut [Vec3], acc: [&[f64]; 3]) {
    let done = match isa {
        // SAFETY: Isa::Avx512 is only chosen with AVX-512F present.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { avx512::add_back(f, acc) },
        // SAFETY: Isa::Avx2 is only chosen with AVX2 and FMA present.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { avx2::add_back(f, acc) },
        Isa::Portable => 0,
    };
    let [fx, fy, fz] = acc.map(|a| &a[done..]);
    for (fi, ((fx, fy), fz)) in f[done..].iter_mut().zip(fx.iter().zip(fy).zip(fz)) {
        fi.x += fx;
        fi.y += fy;
        fi.z += fz;
    }
}

/// Copy vectors into three coordinate arrays.
#[inline(always)]
fn transpose(v: &[Vec3], [x, y, z]: [&mut [f64]; 3]) {
    for (((v, x), y), z) in v
        .iter()
        .zip(x.iter_mut())
        .zip(y.iter_mut())
        .zip(z.iter_mut())
    {
        *x = v.x;
        *y = v.y;
        *z = v.z;
    }
}

/// Positions and velocities as coordinate arrays (padded by [`LANES`]).
/// Index `i` of an array holds particle `origin + i`.
pub(crate) struct State<'a> {
    pub(crate) x: [&'a [f64]; 3],
    pub(crate) v: [&'a [f64]; 3],
    pub(crate) origin: usize,
}

/// A window of the force accumulators as coordinate arrays, starting at
/// particle `base`.
pub(crate) type Out<'a> = [&'a mut [f64]; 3];

/// What the batched kernel computes for the pieces of a slab: the
/// hand-written spring law ([`SpringLaw`]), or another law of pairs whose
/// force on `b` is exactly the negated force on `a` (a generated
/// constraint with a mirrored slot, in the energy group).
pub(crate) trait Law: Sync {
    /// Add the forces of the pieces `items` (indices into `runs`) into
    /// `out`, the accumulators from particle `base`, with the kernel
    /// compiled for `isa` (which the CPU has).
    fn tile(&self, isa: Isa, runs: &[Run], items: &[u32], st: &State, base: usize, out: Out);
}

/// The damped spring of eq. 1.
struct SpringLaw;

impl Law for SpringLaw {
    fn tile(&self, isa: Isa, runs: &[Run], items: &[u32], st: &State, base: usize, out: Out) {
        tile(isa, runs, items, st, base, out);
    }
}

/// The pieces `items` of one slab, with the kernel compiled for `isa`.
fn tile(isa: Isa, runs: &[Run], items: &[u32], st: &State, base: usize, out: Out) {
    match isa {
        // SAFETY: Isa::Avx512 is only chosen with AVX-512F present; the
        // state arrays are padded by LANES (SpringCache::apply_with).
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { avx512::tile(runs, items, st, base, out) },
        // SAFETY: Isa::Avx2 is only chosen with AVX2 and FMA present; the
        // state arrays are padded by LANES ≥ 4.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { avx2::tile(&avx2::Spring, runs, items, st, base, out) },
        Isa::Portable => pieces(runs, items, st, base, out),
    }
}

/// The portable kernel: each piece computed [`LANES`] springs at a time
/// into a buffer, then added to its `a` particles and subtracted from its
/// `b` particles.
#[inline(always)]
fn pieces(runs: &[Run], items: &[u32], st: &State, base: usize, mut out: Out) {
    let mut forces = [[0.0; PIECE]; 3];
    for &i in items {
        let run = &runs[i as usize];
        piece(run, st, &mut forces);
        let len = run.len;
        let (a, b) = (run.a0 - base, run.b0 - base);
        for (f, s) in out.iter_mut().zip(&forces) {
            for (fa, s) in f[a..a + len].iter_mut().zip(&s[..len]) {
                *fa += s;
            }
        }
        for (f, s) in out.iter_mut().zip(&forces) {
            for (fb, s) in f[b..b + len].iter_mut().zip(&s[..len]) {
                *fb -= s;
            }
        }
    }
}

/// The forces on the `a` particles of one piece (at most [`PIECE`] springs),
/// computed [`LANES`] at a time into `forces`.
///
/// They are added to the `a` particles and subtracted from the `b`
/// particles only after the whole piece is computed, in two sweeps: within
/// a piece the `a` indices are distinct and so are the `b` indices, and the
/// two sweeps run one after the other, so they are correct even when the
/// ranges overlap (a structural spring's `b` is the next spring's `a`);
/// sweeping whole pieces also keeps the loads of the second sweep away from
/// the just-issued stores of the first (a store-forwarding stall when they
/// partly overlap).
#[inline(always)]
fn piece(run: &Run, st: &State, forces: &mut [[f64; PIECE]; 3]) {
    let full = run.len / LANES * LANES;
    for k in (0..full).step_by(LANES) {
        let s = chunk(run, k, st);
        for (f, s) in forces.iter_mut().zip(&s) {
            f[k..k + LANES].copy_from_slice(s);
        }
    }
    if full < run.len {
        // The tail as one more full chunk: the lanes past the run's end read
        // the particles that follow (or the buffers' padding) and their
        // results, possibly NaN, are dropped.
        let s = chunk(run, full, st);
        let rest = run.len - full;
        for (f, s) in forces.iter_mut().zip(&s) {
            f[full..run.len].copy_from_slice(&s[..rest]);
        }
    }
}

/// The forces on the `a` particles of [`LANES`] consecutive springs of a
/// run, starting at its `k`-th: the scalar law's arithmetic, lane by lane.
#[inline(always)]
fn chunk(run: &Run, k: usize, st: &State) -> [[f64; LANES]; 3] {
    const W: usize = LANES;
    let (a, b) = (run.a0 - st.origin + k, run.b0 - st.origin + k);
    let load = |s: &[f64], at: usize| -> [f64; W] { s[at..at + W].try_into().expect("W entries") };
    let (xa, ya, za) = (load(st.x[0], a), load(st.x[1], a), load(st.x[2], a));
    let (xb, yb, zb) = (load(st.x[0], b), load(st.x[1], b), load(st.x[2], b));
    let (uxa, uya, uza) = (load(st.v[0], a), load(st.v[1], a), load(st.v[2], a));
    let (uxb, uyb, uzb) = (load(st.v[0], b), load(st.v[1], b), load(st.v[2], b));
    let mut l = [[0.0; W]; 3];
    let mut q = [0.0; W];
    for i in 0..W {
        l[0][i] = xa[i] - xb[i];
        l[1][i] = ya[i] - yb[i];
        l[2][i] = za[i] - zb[i];
        q[i] = l[2][i] * l[2][i] + (l[1][i] * l[1][i] + l[0][i] * l[0][i]);
    }
    let inv = q.map(|q| 1.0 / q.sqrt());
    let mut s = [[0.0; W]; 3];
    // −ks (L − r) − kd l̇·l / L, as −ks L + ks r − (kd l̇·l) / L.
    let (nks, ksr, nkd) = (-run.ks, run.ks * run.rest, -run.kd);
    for i in 0..W {
        let length = q[i] * inv[i];
        let (dx, dy, dz) = (uxa[i] - uxb[i], uya[i] - uyb[i], uza[i] - uzb[i]);
        let ldot = dz * l[2][i] + (dy * l[1][i] + dx * l[0][i]);
        let neg_mag = nkd * ldot * inv[i] + (nks * length + ksr);
        let c = neg_mag * inv[i];
        s[0][i] = l[0][i] * c;
        s[1][i] = l[1][i] * c;
        s[2][i] = l[2][i] * c;
    }
    s
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::force::Force;

    /// Springs along rows and columns of a jittered grid, so that they form
    /// runs of every length and offset (including `b = a + d` with d < 8,
    /// where a chunk's `a` and `b` ranges overlap, and runs with b < a),
    /// plus (if `stray`) a few stray springs: one spans the whole grid, so
    /// it is run last and the one-thread sweep keeps every particle.
    pub(crate) fn grid(n: usize, stray: bool) -> (Vec<Vec3>, Vec<Vec3>, Vec<DampedSpring>) {
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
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
        let mut springs = Vec::new();
        for d in [1, 2, n - 1, n, n + 1, 2 * n] {
            for a in 0..n * n - d {
                springs.push(DampedSpring::new(a, a + d, 0.9, 30.0, 0.4));
            }
        }
        if n >= 9 {
            // Runs listed b < a (the kernel orients them), and near offsets
            // other than 1 and 2 (the register shift for every d < 8).
            for d in [3, 5, 7] {
                for a in 0..n * n - d {
                    springs.push(DampedSpring::new(a + d, a, 0.9 * d as f64, 20.0, 0.3));
                }
            }
        }
        if stray {
            springs.push(DampedSpring::new(5, 3, 1.0, 10.0, 0.0));
            springs.push(DampedSpring::new(0, n * n - 1, 2.0, 1.0, 0.1));
        }
        (x, v, springs)
    }

    #[test]
    fn the_batched_kernel_matches_the_scalar_law() {
        // Without stray springs, the sweep's window of coordinate arrays
        // slides along the larger grids.
        for (n, stray) in [
            (3, true),
            (9, true),
            (17, true),
            (40, true),
            (60, true),
            (60, false),
        ] {
            let (x, v, springs) = grid(n, stray);
            let mass = vec![1.0; x.len()];
            let ctx = ForceContext {
                x: &x,
                v: &v,
                mass: &mass,
                t: 0.0,
            };
            let mut scalar = vec![Vec3::zeros(); x.len()];
            for s in &springs {
                s.apply(&ctx, &mut scalar);
            }
            let mut cache = SpringCache::default();
            DampedSpring::prepare(&springs, &mut cache);
            assert_eq!(
                cache.batched,
                n >= 9,
                "n = {n}: only the larger grids form long runs"
            );
            // Every kernel this CPU can run (AVX-512, AVX2, portable).
            for isa in Isa::available() {
                let mut batched = vec![Vec3::zeros(); x.len()];
                cache.apply_with(isa, &springs, &ctx, &mut batched);
                if !stray {
                    let schedule = cache.schedule.as_ref().expect("built");
                    assert!(
                        schedule.wide_items() == 0 && WINDOW_SLABS * schedule.width() < x.len(),
                        "n = {n}: the sweep's window should slide"
                    );
                }
                // Split over threads: the same bits.
                let mut split = vec![Vec3::zeros(); x.len()];
                parallel::scoped(Par::new(true), || {
                    cache.apply_with(isa, &springs, &ctx, &mut split)
                });
                assert!(
                    batched.iter().zip(&split).all(|(a, b)| a
                        .iter()
                        .zip(b.iter())
                        .all(|(a, b)| a.to_bits() == b.to_bits())),
                    "n = {n}, {isa:?}: threads changed the result"
                );
                // Per-particle sums of up to ~12 terms of size ≈ 30 N,
                // computed in a different order and with 1/|l| from a
                // Newton-refined estimate: a few ulp of the terms.
                let scale = springs.iter().map(|s| s.ks).fold(0.0, f64::max) * 2.0;
                for (i, (a, b)) in scalar.iter().zip(&batched).enumerate() {
                    assert!(
                        (a - b).norm() <= 1e-13 * scale,
                        "n = {n}, {isa:?}, particle {i}: {a:?} vs {b:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn parts_cut_at_any_shares_give_the_bits_of_the_whole_evaluation() {
        // The executor moves the cut between evaluations to follow the
        // threads' speeds; every cut must give every particle the same bits.
        let (x, v, springs) = grid(60, false);
        let mass = vec![1.0; x.len()];
        let ctx = ForceContext {
            x: &x,
            v: &v,
            mass: &mass,
            t: 0.0,
        };
        let mut cache = SpringCache::default();
        DampedSpring::prepare(&springs, &mut cache);
        let mut whole = vec![Vec3::zeros(); x.len()];
        cache.apply(&springs, &ctx, &mut whole);
        let mut cuts = Vec::new();
        for shares in [
            &[1.0][..],
            &[1.0, 1.0],
            &[3.0, 1.0],
            &[1.0, 7.0],
            &[0.01, 1.0],
            &[1.0, 2.0, 1.0],
            &[5.0, 1.0, 1.0, 0.5],
        ] {
            let parts = cache
                .parts(&springs, x.len(), shares)
                .expect("a grid has parts")
                .to_vec();
            cuts.push(parts.clone());
            assert_eq!(parts.len(), shares.len(), "{shares:?}");
            let mut got = vec![Vec3::repeat(f64::NAN); x.len()];
            let mut done = vec![false; x.len()];
            for (k, r) in parts.iter().enumerate() {
                let f = &mut got[r.clone()];
                f.fill(Vec3::zeros());
                let base = r.start;
                cache.apply_part(k, &ctx, f, &mut |s, _| {
                    for i in s {
                        assert!(!done[base + i], "particle {} finished twice", base + i);
                        done[base + i] = true;
                    }
                });
            }
            assert!(
                done.iter().all(|d| *d),
                "{shares:?}: a particle was not finished"
            );
            assert!(
                whole.iter().zip(&got).all(|(a, b)| a
                    .iter()
                    .zip(b.iter())
                    .all(|(a, b)| a.to_bits() == b.to_bits())),
                "{shares:?}: the cut changed the result"
            );
        }
        // The shares move the cut: a larger first share, a longer first part.
        let first = |c: &Vec<Range<usize>>| c[0].len();
        assert!(first(&cuts[2]) > first(&cuts[1]) && first(&cuts[1]) > first(&cuts[3]));
    }

    #[test]
    fn a_zero_length_spring_gives_a_non_finite_force_on_every_kernel() {
        // The scalar law's singular point (the direction of a zero vector)
        // must not become a finite number in a fast kernel: the system
        // refuses non-finite forces (SimError::SingularForce).
        let n = 17;
        let (mut x, v, springs) = grid(n, false);
        let p = 8 * n + 8;
        x[p + 1] = x[p];
        let mass = vec![1.0; x.len()];
        let ctx = ForceContext {
            x: &x,
            v: &v,
            mass: &mass,
            t: 0.0,
        };
        let mut cache = SpringCache::default();
        DampedSpring::prepare(&springs, &mut cache);
        assert!(cache.batched);
        for isa in Isa::available() {
            let mut f = vec![Vec3::zeros(); x.len()];
            cache.apply_with(isa, &springs, &ctx, &mut f);
            for i in [p, p + 1] {
                assert!(
                    f[i].iter().any(|c| !c.is_finite()),
                    "{isa:?}: particle {i} got the finite force {:?}",
                    f[i]
                );
            }
            let finite = f.iter().filter(|f| f.iter().all(|c| c.is_finite())).count();
            assert_eq!(
                finite,
                x.len() - 2,
                "{isa:?}: only the two ends are singular"
            );
        }
    }
}
