//! Deterministic parallel evaluation: the thread setting, and the building
//! blocks whose results do not depend on the number of threads.
//!
//! Floating-point addition is not associative, so a parallel sum is
//! reproducible only if the *order* in which every accumulator receives its
//! terms is fixed by the data and never by the schedule. Every helper here
//! keeps that rule:
//!
//! * [`for_chunks`] — maps over fixed blocks of particles: each output
//!   element is written by one task, whatever the number of threads;
//! * [`all_chunks`] — boolean reductions (finiteness checks), which are
//!   exact, so their order is free;
//! * [`SlabSchedule`] — scatter-adds of n-ary forces (springs, energy forces,
//!   pairs) into per-particle accumulators, by a *colouring*: the particle
//!   index range is cut into slabs of width `w` at least the index span of
//!   every scheduled item, each item goes to the slab of its lowest
//!   particle, so it writes only inside its slab and the next one. The even
//!   slabs' windows `[2k w, (2k + 2) w)` are then disjoint, and so are the
//!   odd ones' `[(2k + 1) w, (2k + 3) w)`: all even slabs run at once, then
//!   (after a barrier) all odd slabs, then, on one thread, the few items
//!   wider than `w`. A particle therefore receives its terms in the order
//!   *even slab's items in their order, odd slab's items in their order,
//!   wide items in their order* — a property of the partition alone, which
//!   depends on the items and never on the threads.
//!
//! The partition never depends on the thread count either, so one thread
//! runs exactly the same arithmetic as many: results are bit-identical
//! (`tests/parallel_determinism.rs` steps scenes with 1 and 2 threads and
//! compares the bytes). Without the cargo feature `parallel` (on by
//! default) every helper runs on the calling thread, with the same results.
//!
//! # How the thread setting reaches a force
//!
//! [`ParticleSystem::set_threads`](crate::ParticleSystem::set_threads) takes
//! a [`Threads`] setting. Each force evaluation runs under it: the system's
//! [`Executor`] enters the thread pool (the caller's current rayon pool, or
//! a pool of its own for [`Threads::Count`]) and marks the evaluation as
//! parallel ([`scoped`]); a force group reads the mark with [`current`] and
//! passes the resulting [`Par`] token to the helpers. A force called outside
//! a system (a unit test calling `apply_all`) runs sequentially.
//!
//! The fused step of semi-implicit Euler on gravity, drag and a grid of
//! springs (`ParticleSystem::forces_then`) takes another route:
//! [`Executor::run_parts`] runs its parts on a hot [`team::Team`] of the
//! executor's own, whose threads spin between steps, with the calling
//! thread taking part. A loop of steps then wakes no thread per step:
//! entering a rayon pool from outside for each step put the caller to
//! sleep and woke a worker, which on the 2-core VM cost a large share of a
//! cloth-128 step (6,135 context switches in 3,000 steps, against 36 with
//! the team).
//!
//! The parts of the fused step are not cut evenly: the executor learns how
//! fast each participant of the team ran its own part ([`Executor::shares`])
//! and cuts the next step's parts to make them finish together. Virtual
//! CPUs do not run at one speed (on the 2-core VM this was written on, one
//! of the two often ran at 0.55 of the other's speed for seconds at a time:
//! a busy neighbour on its physical core), and with even parts every step
//! waited for the slower one. Every cut gives the same bits
//! ([`SlabSchedule::sweep_part`]), so the balance changes the speed only.
//!
//! For the lowest overhead of the other evaluations with many threads, run
//! the whole step loop inside the pool (`pool.install(|| integrator.run(...))`
//! with [`Threads::Current`]): each evaluation is then a few fork–join
//! regions of already running workers, with no thread wake-up from outside.

use std::cell::Cell;
use std::marker::PhantomData;
use std::ops::Range;

use crate::SimError;

#[cfg(feature = "parallel")]
pub mod team;

/// The threads a force evaluation may use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Threads {
    /// Run on the calling thread only.
    Single,
    /// Run on the rayon thread pool the call is made from: the global pool
    /// (one thread per core, or `RAYON_NUM_THREADS`), or the pool of an
    /// enclosing `ThreadPool::install`. The default.
    #[default]
    Current,
    /// Run on a pool of exactly this many threads, built on first use and
    /// kept (shared by clones of the system).
    Count(usize),
}

impl Threads {
    /// Check the setting: `Count(0)` is refused.
    pub fn validate(&self, owner: &'static str) -> Result<(), SimError> {
        match self {
            Threads::Count(0) => Err(SimError::InvalidParameter {
                owner,
                parameter: "threads",
                expected: "at least 1",
                value: 0.0,
            }),
            _ => Ok(()),
        }
    }
}

/// Whether a call may split its work over the current rayon pool. The
/// result of every helper is the same either way; only the speed differs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Par(bool);

impl Par {
    /// Run on the calling thread.
    pub const SEQUENTIAL: Par = Par(false);

    /// Split over the current pool when `parallel` (and the crate was
    /// built with the feature `parallel`).
    pub fn new(parallel: bool) -> Self {
        Par(parallel && cfg!(feature = "parallel"))
    }

    /// Whether the work may be split.
    pub fn is_parallel(self) -> bool {
        self.0
    }

    /// How many threads the work may be split over: those of the current
    /// pool when parallel, else 1.
    pub fn threads(self) -> usize {
        #[cfg(feature = "parallel")]
        if self.0 {
            return rayon::current_num_threads();
        }
        1
    }

    /// This token, made sequential when the work (`len` units, for example
    /// particles) is smaller than `min`: too little to pay for waking other
    /// threads. The result is the same either way.
    pub fn at_least(self, len: usize, min: usize) -> Self {
        Par(self.0 && len >= min)
    }
}

thread_local! {
    static CURRENT: Cell<bool> = const { Cell::new(false) };
}

/// The parallelism of the force evaluation running on this thread: set by
/// [`scoped`] (the system's evaluation), sequential elsewhere.
pub fn current() -> Par {
    Par(CURRENT.with(Cell::get))
}

/// Run `job` with [`current`] returning `par` on this thread (restored
/// afterwards, also on unwinding).
pub fn scoped<R>(par: Par, job: impl FnOnce() -> R) -> R {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            CURRENT.with(|c| c.set(self.0));
        }
    }
    let _restore = Restore(CURRENT.with(|c| c.replace(par.0)));
    job()
}

/// Runs jobs under a [`Threads`] setting; owns the pool of
/// [`Threads::Count`]. Clones share the pool.
#[derive(Clone, Default)]
pub struct Executor {
    #[cfg(feature = "parallel")]
    pool: Option<(usize, std::sync::Arc<rayon::ThreadPool>)>,
    /// The hot team of [`run_parts`](Self::run_parts) and its size (`None`
    /// inside when the operating system refused the threads).
    #[cfg(feature = "parallel")]
    team: Option<(usize, Option<std::sync::Arc<team::Team>>)>,
    /// What the team's participants ran, and how fast.
    balance: Balance,
}

/// The speeds of a team's participants, learnt from the parts they ran, and
/// the shares of the work that would make them finish together.
///
/// Participant `p` of a broadcast first claims part `p`
/// ([`Executor::run_parts`]); when every part was run by its own
/// participant, each part's rate `r_p = work_p / time_p` updates the
/// participant's speed `s_p ← s_p + α (r_p − s_p)` (α = [`Balance::ALPHA`],
/// the first measurement taken as it is), and the next shares are
/// `s_p / Σ s`, none below [`Balance::MIN_SHARE`] of an even share. On
/// equal cores the shares stay even; when one virtual CPU is slowed (a
/// busy neighbour on its physical core, an interrupt storm) its part
/// shrinks within a few evaluations instead of holding up every step.
#[derive(Default)]
struct Balance {
    /// Learnt speeds (work per second); empty until the first measurement.
    speed: Vec<f64>,
    /// The shares handed out by the last [`Executor::shares`].
    shares: Vec<f64>,
    /// Per part of the current broadcast.
    #[cfg(feature = "parallel")]
    records: Vec<Record>,
}

/// Who ran a part and how long it took.
#[cfg(feature = "parallel")]
#[derive(Default)]
struct Record {
    claimed: std::sync::atomic::AtomicBool,
    by: std::sync::atomic::AtomicUsize,
    nanos: std::sync::atomic::AtomicU64,
    work: std::sync::atomic::AtomicUsize,
}

impl Balance {
    /// Weight of a new measurement.
    #[cfg(feature = "parallel")]
    const ALPHA: f64 = 0.1;
    /// Smallest share, as a fraction of an even share.
    const MIN_SHARE: f64 = 0.25;

    /// The shares for `width` parts.
    fn shares(&mut self, width: usize) -> &[f64] {
        if self.speed.len() != width {
            self.speed.clear();
        }
        self.shares.clear();
        if self.speed.is_empty() {
            self.shares.resize(width, 1.0 / width.max(1) as f64);
        } else {
            let total: f64 = self.speed.iter().sum();
            let floor = Self::MIN_SHARE / width as f64;
            self.shares
                .extend(self.speed.iter().map(|s| (s / total).max(floor)));
        }
        &self.shares
    }

    /// Learn from the records of a broadcast of `parts` parts on a team of
    /// `size`: only when each part was run by its own participant.
    #[cfg(feature = "parallel")]
    fn learn(&mut self, parts: usize, size: usize) {
        use std::sync::atomic::Ordering::Relaxed;
        let records = &self.records[..parts];
        let own = parts == size
            && records
                .iter()
                .enumerate()
                .all(|(k, r)| r.by.load(Relaxed) == k);
        if !own {
            return;
        }
        let rates = records.iter().map(|r| {
            let nanos = r.nanos.load(Relaxed).max(1) as f64;
            r.work.load(Relaxed) as f64 / nanos * 1e9
        });
        if self.speed.len() != parts {
            self.speed.clear();
            self.speed.extend(rates);
        } else {
            for (s, r) in self.speed.iter_mut().zip(rates) {
                *s += Self::ALPHA * (r - *s);
            }
        }
        if !self.speed.iter().all(|s| s.is_finite() && *s > 0.0) {
            self.speed.clear();
        }
    }
}

impl Clone for Balance {
    /// The learnt speeds; the records are per broadcast.
    fn clone(&self) -> Self {
        Balance {
            speed: self.speed.clone(),
            shares: self.shares.clone(),
            #[cfg(feature = "parallel")]
            records: Vec::new(),
        }
    }
}

/// Where [`Executor::run_parts`] runs its parts.
#[cfg(feature = "parallel")]
enum Route {
    /// On the calling thread, in order.
    Sequential,
    /// On the rayon pool the caller is already in: fork–join regions of
    /// running workers.
    Rayon,
    /// On a team of the given size, the caller participating.
    Team(usize),
}

impl std::fmt::Debug for Executor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Executor")
    }
}

impl Executor {
    /// Build the pool of a [`Threads::Count`] setting now (otherwise on
    /// first use), so that clones of the executor share it.
    pub fn prepare(&mut self, threads: Threads) {
        #[cfg(feature = "parallel")]
        if let Threads::Count(n) = threads {
            if n > 1 && self.pool.as_ref().map(|(k, _)| *k) != Some(n) {
                self.pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .ok()
                    .map(|p| (n, std::sync::Arc::new(p)));
            }
        }
        #[cfg(not(feature = "parallel"))]
        let _ = threads;
    }

    /// Run `job(par)` under `threads`, with `par` parallel when the setting
    /// allows more than one thread and the work (`len` units) is at least
    /// `min`. The job must compute the same result either way.
    ///
    /// A parallel job always runs on a worker of its pool (entered once
    /// here), so that the fork–join regions inside it are cheap.
    pub fn run<R: Send>(
        &mut self,
        threads: Threads,
        len: usize,
        min: usize,
        job: impl FnOnce(Par) -> R + Send,
    ) -> R {
        let wanted = len >= min;
        #[cfg(feature = "parallel")]
        {
            match threads {
                Threads::Single => job(Par::SEQUENTIAL),
                Threads::Current if !wanted || rayon::current_num_threads() <= 1 => {
                    job(Par::SEQUENTIAL)
                }
                Threads::Current if rayon::current_thread_index().is_some() => job(Par::new(true)),
                // Enter the global pool once for the whole job.
                Threads::Current => rayon::scope(|_| job(Par::new(true))),
                Threads::Count(n) if n <= 1 || !wanted => job(Par::SEQUENTIAL),
                Threads::Count(_) => {
                    self.prepare(threads);
                    match &self.pool {
                        // Already inside this pool: no need to re-enter.
                        Some((_, pool)) if pool.current_thread_index().is_some() => {
                            job(Par::new(true))
                        }
                        Some((_, pool)) => pool.install(|| job(Par::new(true))),
                        // The operating system refused the threads: the
                        // calling thread computes the same result.
                        None => job(Par::SEQUENTIAL),
                    }
                }
            }
        }
        #[cfg(not(feature = "parallel"))]
        {
            let _ = (threads, wanted);
            job(Par::SEQUENTIAL)
        }
    }

    /// Where [`run_parts`](Self::run_parts) would run, building the team it
    /// needs: inside a rayon pool (the caller's for [`Threads::Current`],
    /// the executor's own for [`Threads::Count`]) on that pool, elsewhere on
    /// a hot [`team::Team`] of as many threads as the pool would have.
    #[cfg(feature = "parallel")]
    fn route(&mut self, threads: Threads, len: usize, min: usize) -> Route {
        let size = match threads {
            _ if len < min => return Route::Sequential,
            Threads::Single | Threads::Count(0 | 1) => return Route::Sequential,
            Threads::Current if rayon::current_thread_index().is_some() => {
                return if rayon::current_num_threads() > 1 {
                    Route::Rayon
                } else {
                    Route::Sequential
                };
            }
            Threads::Current => rayon::current_num_threads(),
            Threads::Count(n) => {
                let inside = self
                    .pool
                    .as_ref()
                    .is_some_and(|(k, pool)| *k == n && pool.current_thread_index().is_some());
                if inside {
                    return Route::Rayon;
                }
                n
            }
        };
        if size <= 1 {
            return Route::Sequential;
        }
        if self.team.as_ref().map(|(k, _)| *k) != Some(size) {
            self.team = Some((size, team::Team::shared(size)));
        }
        match &self.team {
            Some((_, Some(_))) => Route::Team(size),
            _ => Route::Sequential,
        }
    }

    /// How many threads [`run_parts`](Self::run_parts) would use under
    /// `threads` for work of `len` units (1 below `min`): the number of
    /// parts to cut the work into.
    pub fn width(&mut self, threads: Threads, len: usize, min: usize) -> usize {
        #[cfg(feature = "parallel")]
        match self.route(threads, len, min) {
            Route::Sequential => 1,
            Route::Rayon => rayon::current_num_threads(),
            Route::Team(size) => size,
        }
        #[cfg(not(feature = "parallel"))]
        {
            let _ = (threads, len, min);
            1
        }
    }

    /// The shares of the work for [`width`](Self::width) parts under
    /// `threads`: even, except on the hot team, where they follow the
    /// speeds its participants showed on their own parts of earlier calls:
    /// `s_p ← s_p + α (work_p / time_p − s_p)` with α = 0.1, shares
    /// `s_p / Σ s`, none below a quarter of an even share.
    /// Cut part `k` to about `shares[k]` of the work, and pass the parts
    /// to [`run_parts`](Self::run_parts) in that order.
    pub fn shares(&mut self, threads: Threads, len: usize, min: usize) -> &[f64] {
        let width = self.width(threads, len, min);
        #[cfg(feature = "parallel")]
        if !matches!(self.route(threads, len, min), Route::Team(_)) {
            self.balance.speed.clear();
        }
        self.balance.shares(width)
    }

    /// The shares the last [`shares`](Self::shares) handed out.
    pub fn last_shares(&self) -> &[f64] {
        &self.balance.shares
    }

    /// Run `job(k)` once for every part `k` of `0..parts`, at once on up
    /// to [`width`](Self::width) threads, and return when all have
    /// returned; `job` returns the work it did (in the units of `len`).
    /// Called from outside a rayon pool (an integrator step) it uses the
    /// executor's hot team, whose threads spin between calls, so a loop of
    /// steps pays no thread wake-up per step (see [`team`]); inside a pool
    /// it forks on that pool. The jobs run with [`current`] sequential;
    /// what each computes must not depend on which thread runs it (the
    /// parts are the caller's).
    ///
    /// On the team, participant `p` runs part `p` first, then any part not
    /// yet claimed (a participant that is late does not hold up the
    /// others); the time each took for its own part tunes the next
    /// [`shares`](Self::shares).
    pub fn run_parts(
        &mut self,
        threads: Threads,
        len: usize,
        min: usize,
        parts: usize,
        job: &(dyn Fn(usize) -> usize + Sync),
    ) {
        let sequential = |k: usize| scoped(Par::SEQUENTIAL, || job(k));
        #[cfg(feature = "parallel")]
        match self.route(threads, len, min) {
            Route::Sequential => (0..parts).for_each(|k| {
                sequential(k);
            }),
            Route::Rayon => fork(0..parts, &|k| {
                sequential(k);
            }),
            Route::Team(size) => {
                use std::sync::atomic::Ordering::{AcqRel, Relaxed};
                let Some((_, Some(team))) = &self.team else {
                    unreachable!("the route built the team")
                };
                let records = &mut self.balance.records;
                if records.len() < parts {
                    records.resize_with(parts, Record::default);
                }
                for r in &records[..parts] {
                    r.claimed.store(false, Relaxed);
                    r.by.store(usize::MAX, Relaxed);
                }
                let records = &records[..parts];
                let claim = |k: usize, p: usize| {
                    let r = &records[k];
                    if r.claimed.swap(true, AcqRel) {
                        return;
                    }
                    let start = std::time::Instant::now();
                    let work = sequential(k);
                    let nanos = u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX);
                    r.nanos.store(nanos, Relaxed);
                    r.work.store(work, Relaxed);
                    r.by.store(p, Relaxed);
                };
                team.broadcast(&|p| {
                    if p < parts {
                        claim(p, p);
                    }
                    (0..parts).for_each(|k| claim(k, p));
                });
                // The broadcast's return orders every participant's
                // records before this.
                self.balance.learn(parts, size);
            }
        }
        #[cfg(not(feature = "parallel"))]
        {
            let _ = (threads, len, min);
            (0..parts).for_each(|k| {
                sequential(k);
            });
        }
    }
}

/// `job(k)` for every `k` of `parts`, forked in halves on the current rayon
/// pool.
#[cfg(feature = "parallel")]
fn fork(parts: Range<usize>, job: &(dyn Fn(usize) + Sync)) {
    if parts.len() <= 1 {
        parts.for_each(job);
        return;
    }
    let mid = parts.start + parts.len() / 2;
    rayon::join(|| fork(parts.start..mid, job), || fork(mid..parts.end, job));
}

/// A slice lent out in disjoint ranges to several threads at once (for
/// [`Executor::run_parts`] jobs that each own a range of particles).
pub struct Disjoint<'a, T> {
    ptr: *mut T,
    len: usize,
    _slice: PhantomData<&'a mut [T]>,
}

// SAFETY: a `Disjoint` hands out `&mut [T]` to ranges that the callers of
// `range` guarantee disjoint, as `split_at_mut` would; sending those to other
// threads needs `T: Send`.
unsafe impl<T: Send> Sync for Disjoint<'_, T> {}
// SAFETY: as above.
unsafe impl<T: Send> Send for Disjoint<'_, T> {}

impl<'a, T> Disjoint<'a, T> {
    /// Lend out `slice`.
    pub fn new(slice: &'a mut [T]) -> Self {
        Disjoint {
            ptr: slice.as_mut_ptr(),
            len: slice.len(),
            _slice: PhantomData,
        }
    }

    /// The elements `r` of the slice.
    ///
    /// # Panics
    /// When `r` is not inside the slice.
    ///
    /// # Safety
    /// No two ranges obtained from the same `Disjoint` and alive at once
    /// overlap.
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn range(&self, r: Range<usize>) -> &'a mut [T] {
        assert!(
            r.start <= r.end && r.end <= self.len,
            "range outside the slice"
        );
        // SAFETY: inside the slice (checked), and not aliased (caller).
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(r.start), r.len()) }
    }
}

/// Run `a` and `b`, at once when `par` is parallel.
pub fn join<A, B, RA, RB>(par: Par, a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    B: FnOnce() -> RB + Send,
    RA: Send,
    RB: Send,
{
    #[cfg(feature = "parallel")]
    if par.is_parallel() {
        return rayon::join(a, b);
    }
    let _ = par;
    (a(), b())
}

/// Split each of `K` arrays at `mid` (an index into all of them).
fn split<T, const K: usize>(parts: [&mut [T]; K], mid: usize) -> ([&mut [T]; K], [&mut [T]; K]) {
    let mut right: [&mut [T]; K] = [(); K].map(|_| <&mut [T]>::default());
    let left = {
        let mut k = 0;
        parts.map(|p| {
            let (l, r) = p.split_at_mut(mid);
            right[k] = r;
            k += 1;
            l
        })
    };
    (left, right)
}

/// Apply `body(base, parts)` to consecutive blocks of `chunk` elements of
/// `K` arrays of equal length (the last block may be shorter): `parts[k]`
/// is `out[k][base..base + len]`. Blocks run in parallel when `par` is; a
/// body that writes only its own block computes the same result either way.
pub fn for_chunks<T: Send, const K: usize>(
    par: Par,
    out: [&mut [T]; K],
    chunk: usize,
    body: &(impl Fn(usize, [&mut [T]; K]) + Sync),
) {
    let len = out.iter().map(|o| o.len()).min().unwrap_or(0);
    let chunk = chunk.max(1);
    let blocks = len.div_ceil(chunk);
    fn rec<T: Send, const K: usize>(
        par: Par,
        blocks: Range<usize>,
        chunk: usize,
        parts: [&mut [T]; K],
        body: &(impl Fn(usize, [&mut [T]; K]) + Sync),
    ) {
        if blocks.len() <= 1 || !par.is_parallel() {
            let mut rest = parts;
            for b in blocks {
                let here = rest.iter().map(|p| p.len()).min().unwrap_or(0).min(chunk);
                let (this, tail) = split(rest, here);
                body(b * chunk, this);
                rest = tail;
            }
            return;
        }
        let mid = blocks.start + blocks.len() / 2;
        let (l, r) = split(parts, (mid - blocks.start) * chunk);
        join(
            par,
            || rec(par, blocks.start..mid, chunk, l, body),
            || rec(par, mid..blocks.end, chunk, r, body),
        );
    }
    let (out, _) = split(out, len);
    rec(par, 0..blocks, chunk, out, body);
}

/// [`for_chunks`] whose body also reports a condition (for example "every
/// value written is finite"); returns whether it held for every block.
/// Exact: the answer does not depend on the order of the blocks.
pub fn for_chunks_all<T: Send, const K: usize>(
    par: Par,
    out: [&mut [T]; K],
    chunk: usize,
    body: &(impl Fn(usize, [&mut [T]; K]) -> bool + Sync),
) -> bool {
    let ok = std::sync::atomic::AtomicBool::new(true);
    for_chunks(par, out, chunk, &|base, parts| {
        if !body(base, parts) {
            ok.store(false, std::sync::atomic::Ordering::Relaxed);
        }
    });
    ok.into_inner()
}

/// Whether `pred(range)` holds for every block `range` of `chunk` indices
/// of `0..len`, blocks in parallel when `par` is. Exact: the answer does
/// not depend on the order of the blocks.
pub fn all_chunks(
    par: Par,
    len: usize,
    chunk: usize,
    pred: &(impl Fn(Range<usize>) -> bool + Sync),
) -> bool {
    let chunk = chunk.max(1);
    fn rec(
        par: Par,
        lo: usize,
        hi: usize,
        chunk: usize,
        len: usize,
        pred: &(impl Fn(Range<usize>) -> bool + Sync),
    ) -> bool {
        if hi - lo <= 1 || !par.is_parallel() {
            return (lo..hi).all(|b| pred(b * chunk..((b + 1) * chunk).min(len)));
        }
        let mid = lo + (hi - lo) / 2;
        let (a, b) = join(
            par,
            || rec(par, lo, mid, chunk, len, pred),
            || rec(par, mid, hi, chunk, len, pred),
        );
        a && b
    }
    rec(par, 0, len.div_ceil(chunk), chunk, len, pred)
}

/// A fixed, thread-independent schedule of items that each add into the
/// accumulators of a range of particles (see the module docs: slabs of
/// width `w`, coloured even and odd).
///
/// Build it once per change of the items ([`SlabSchedule::new`], in a
/// force group's `prepare`), run it every evaluation ([`SlabSchedule::run`]).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SlabSchedule {
    /// Number of particles (the accumulators' length).
    len: usize,
    /// Slab width `w`.
    width: usize,
    /// Item indices grouped by slab, each slab's in increasing order.
    order: Vec<u32>,
    /// Slab `k`'s items are `order[starts[k]..starts[k + 1]]`.
    starts: Vec<usize>,
    /// Items wider than `w`, in increasing order: run last, sequentially.
    wide: Vec<u32>,
}

impl SlabSchedule {
    /// Schedule items over `len` particles, item `i` writing only to the
    /// particles `spans[i]` (a range `lo..hi` within `0..len`).
    ///
    /// The slab width is the widest span not above `len / 8` (so that
    /// there are at least four slabs of each colour to share), and at least
    /// `min_width`; wider items are run last on one thread. The choice
    /// depends on the items only.
    pub fn new(len: usize, spans: &[Range<usize>], min_width: usize) -> Self {
        let cap = (len / 8).max(1);
        let width = spans
            .iter()
            .map(|s| s.len())
            .filter(|&w| w <= cap)
            .max()
            .unwrap_or(0)
            .max(min_width)
            .max(1);
        let slabs = len.div_ceil(width).max(1);
        let mut counts = vec![0usize; slabs + 1];
        let mut wide = Vec::new();
        let slab_of = |s: &Range<usize>| s.start / width;
        for (i, s) in spans.iter().enumerate() {
            debug_assert!(s.end <= len, "item {i} writes past the accumulators");
            if s.len() > width {
                wide.push(i as u32);
            } else {
                counts[slab_of(s) + 1] += 1;
            }
        }
        for k in 0..slabs {
            counts[k + 1] += counts[k];
        }
        let starts = counts.clone();
        let mut order = vec![0u32; starts[slabs]];
        for (i, s) in spans.iter().enumerate() {
            if s.len() <= width {
                let k = slab_of(s);
                order[counts[k]] = i as u32;
                counts[k] += 1;
            }
        }
        Self {
            len,
            width,
            order,
            starts,
            wide,
        }
    }

    /// The slab width `w` (particles).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of particles the schedule was built for.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the schedule was built for no particle.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of items run last, sequentially (wider than `w`).
    pub fn wide_items(&self) -> usize {
        self.wide.len()
    }

    /// Run every item: `body(items, base, parts)` gets a list of item
    /// indices and the window of the `K` accumulator arrays they may write,
    /// `parts[k] = out[k][base..base + parts[k].len()]` (index it with
    /// `particle − base`). Even slabs, then odd slabs, in parallel when
    /// `par` is; then the wide items with `base = 0`.
    ///
    /// Every array of `out` must hold at least [`len`](Self::len) elements
    /// (elements past it are never handed out).
    pub fn run<T: Send, const K: usize>(
        &self,
        par: Par,
        out: [&mut [T]; K],
        body: &(impl Fn(&[u32], usize, [&mut [T]; K]) + Sync),
    ) {
        assert!(
            out.iter().all(|o| o.len() >= self.len),
            "accumulators shorter than the schedule"
        );
        let (mut out, _) = split(out, self.len);
        let slabs = self.starts.len() - 1;
        let w = self.width;
        for colour in 0..2 {
            // Slabs colour, colour + 2, …; slab k's window is [k w, (k + 2) w).
            let tiles = if colour == 0 {
                slabs.div_ceil(2)
            } else {
                slabs / 2
            };
            let reborrow: [&mut [T]; K] = out.each_mut().map(|o| &mut **o);
            let skip = (colour * w).min(self.len);
            let (_, windows) = split(reborrow, skip);
            self.tiles(par, colour, 0..tiles, windows, body);
        }
        if !self.wide.is_empty() {
            body(&self.wide, 0, out);
        }
    }

    /// Run every item on the calling thread, sweeping the particles once
    /// from the lowest index up, and tell `stage` when each particle is
    /// first needed and when it has received its last term.
    ///
    /// Step `j` runs slab `2j`, then slab `2j − 1`. A particle of slab `s`
    /// receives terms only from the items of slabs `s − 1` and `s`, one
    /// even and one odd, and in this order it gets the even slab's before
    /// the odd slab's, exactly as in [`run`](Self::run): every accumulator
    /// receives the same terms in the same order, so the results are the
    /// same bits as `run`'s on any number of threads. What the sweep adds is
    /// locality: the caller prepares particles just before their first use
    /// ([`Sweep::Enter`], two slabs ahead) and finishes them right after
    /// their last ([`Sweep::Leave`], one slab behind), while they are still
    /// in the cache, instead of in separate passes over the whole system.
    ///
    /// With wide items (which may touch any particle) every `Leave` waits
    /// until they have run, at the end. The `Enter` ranges, and the `Leave`
    /// ranges, each cover `0..len` once, in increasing order; every
    /// [`Sweep::Items`] writes only to entered, not yet left particles.
    pub fn sweep(&self, mut stage: impl FnMut(Sweep<'_>)) {
        let slabs = self.starts.len() - 1;
        let (entered, left) = self.sweep_steps(0..slabs, !self.wide.is_empty(), &mut stage);
        if entered < self.len {
            stage(Sweep::Enter(entered..self.len));
        }
        if !self.wide.is_empty() {
            stage(Sweep::Items(&self.wide));
        }
        if left < self.len {
            stage(Sweep::Leave(left..self.len));
        }
    }

    /// Cut the slabs into at most `count` parts of consecutive slabs for
    /// [`sweep_part`](Self::sweep_part), each non-empty and starting at an
    /// even slab; `None` when there are wide items (which
    /// may touch any particle, so the particles cannot be shared out).
    pub fn parts(&self, count: usize) -> Option<Vec<Range<usize>>> {
        let mut parts = Vec::new();
        let equal = vec![1.0; count.max(1)];
        self.parts_weighted(&equal, &mut parts).then_some(parts)
    }

    /// Cut the slabs into parts of consecutive slabs as [`parts`](Self::parts)
    /// does, part `k` holding about the fraction `shares[k] / Σ shares` of
    /// the slabs (at least two, cut at even slabs), into `out`; false (and
    /// `out` empty) when there are wide items. With fewer than two slabs
    /// per share the shares are ignored and the slabs cut evenly into as
    /// many parts as fit.
    ///
    /// Any cut gives every particle the same bits (see
    /// [`sweep_part`](Self::sweep_part)), so the shares may change from one
    /// evaluation to the next, to follow the speeds of the threads
    /// ([`Executor::shares`]).
    pub fn parts_weighted(&self, shares: &[f64], out: &mut Vec<Range<usize>>) -> bool {
        out.clear();
        if !self.wide.is_empty() {
            return false;
        }
        let slabs = self.starts.len() - 1;
        let total: f64 = shares.iter().sum();
        let weighted = slabs >= 2 * shares.len()
            && total > 0.0
            && shares.iter().all(|s| s.is_finite() && *s >= 0.0);
        let count = if weighted {
            shares.len()
        } else {
            shares.len().clamp(1, (slabs / 2).max(1))
        };
        let (mut start, mut sum) = (0, 0.0);
        let mut each = shares.iter();
        for k in 0..count {
            let end = if k + 1 == count {
                slabs
            } else if weighted {
                sum += each.next().copied().unwrap_or(0.0);
                let at = ((sum / total * slabs as f64).round() as usize) & !1;
                // Two slabs at least for this part and for each one after.
                at.clamp(start + 2, (slabs - 2 * (count - 1 - k)) & !1)
            } else {
                ((k + 1) * slabs / count) & !1
            };
            if end > start {
                out.push(start..end);
                start = end;
            }
        }
        true
    }

    /// The particles a part of [`parts`](Self::parts) owns: those of its
    /// slabs.
    pub fn part_particles(&self, slabs: &Range<usize>) -> Range<usize> {
        (slabs.start * self.width).min(self.len)..(slabs.end * self.width).min(self.len)
    }

    /// Sweep one part (a range of slabs from [`parts`](Self::parts)): as
    /// [`sweep`](Self::sweep), but only the part's own particles
    /// ([`part_particles`](Self::part_particles)) are left, and the items of
    /// the slab just before the part are run too. Parts may run at once,
    /// each on its own copy of the accumulators, and each gives its own
    /// particles exactly the terms, in exactly the order, of
    /// [`run`](Self::run):
    ///
    /// * a particle of the part's first slab `m` (even) receives terms from
    ///   slab `m − 1` (the previous part's last, odd) and from slab `m`:
    ///   the sweep's first step runs slab `m`, then slab `m − 1`, so this
    ///   part computes them both, in the right order, and keeps what slab
    ///   `m − 1`'s items add to the previous part's particles only in its
    ///   own copy, which it never leaves;
    /// * likewise the part's last slab's items add to the next part's first
    ///   particles only in this part's copy.
    ///
    /// The items of each slab at a cut are therefore computed twice, once
    /// by each neighbour. `Enter` ranges start one slab before the part
    /// (or at 0) and are increasing; `Leave` ranges cover the part's own
    /// particles once, in increasing order.
    ///
    /// # Panics
    /// With wide items (use [`sweep`](Self::sweep)), or a part that does
    /// not start at an even slab.
    pub fn sweep_part(&self, slabs: Range<usize>, mut stage: impl FnMut(Sweep<'_>)) {
        assert!(
            self.wide.is_empty(),
            "a schedule with wide items has no parts"
        );
        assert!(slabs.start.is_multiple_of(2), "parts start at an even slab");
        self.sweep_steps(slabs, false, &mut stage);
    }

    /// The steps of [`sweep`](Self::sweep) for the slabs `lo..hi` (`lo`
    /// even) and the slab before them; `Leave` for the particles of
    /// `lo..hi` only, unless `hold` (wide items still to come). Returns the
    /// first particle not entered and the first not left.
    fn sweep_steps(
        &self,
        slabs: Range<usize>,
        hold: bool,
        stage: &mut impl FnMut(Sweep<'_>),
    ) -> (usize, usize) {
        let w = self.width;
        let (lo, hi) = (slabs.start, slabs.end.min(self.starts.len() - 1));
        let own = self.part_particles(&(lo..hi));
        let first = lo.saturating_sub(1);
        let (mut entered, mut left) = ((first * w).min(self.len), own.start);
        let items = |k: usize| &self.order[self.starts[k]..self.starts[k + 1]];
        for j in lo / 2..=hi.div_ceil(2) {
            let (even, odd) = (2 * j, (2 * j).wrapping_sub(1));
            let reach = if even < hi { even + 2 } else { even + 1 };
            let need = (reach * w).min(self.len);
            if need > entered {
                stage(Sweep::Enter(entered..need));
                entered = need;
            }
            for k in [even, odd] {
                if (first..hi).contains(&k) && !items(k).is_empty() {
                    stage(Sweep::Items(items(k)));
                }
            }
            let done = ((2 * j + 1) * w).min(own.end);
            if !hold && done > left {
                stage(Sweep::Leave(left..done));
                left = done;
            }
        }
        (entered, left)
    }

    /// Run the tiles `range` (tile `j` is slab `2 j + colour`) on `parts`,
    /// the accumulators from the first tile's base on.
    fn tiles<T: Send, const K: usize>(
        &self,
        par: Par,
        colour: usize,
        range: Range<usize>,
        parts: [&mut [T]; K],
        body: &(impl Fn(&[u32], usize, [&mut [T]; K]) + Sync),
    ) {
        let w = self.width;
        let slabs = self.starts.len() - 1;
        if range.len() <= 1 || !par.is_parallel() {
            let mut rest = parts;
            for j in range {
                let k = 2 * j + colour;
                let here = rest.iter().map(|p| p.len()).min().unwrap_or(0).min(2 * w);
                let (window, tail) = split(rest, here);
                rest = tail;
                if k < slabs {
                    let items = &self.order[self.starts[k]..self.starts[k + 1]];
                    if !items.is_empty() {
                        body(items, k * w, window);
                    }
                }
            }
            return;
        }
        let mid = range.start + range.len() / 2;
        let here = parts.iter().map(|p| p.len()).min().unwrap_or(0);
        let (l, r) = split(parts, ((mid - range.start) * 2 * w).min(here));
        join(
            par,
            || self.tiles(par, colour, range.start..mid, l, body),
            || self.tiles(par, colour, mid..range.end, r, body),
        );
    }
}

/// A stage of [`SlabSchedule::sweep`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Sweep<'a> {
    /// These particles are about to be read or written for the first time.
    Enter(Range<usize>),
    /// Run these items (indices into the schedule's spans).
    Items(&'a [u32]),
    /// These particles have received every term.
    Leave(Range<usize>),
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Items over a line of particles; item i adds `i + 1` to the particles
    /// of its span. The sums depend on the order of addition only through
    /// rounding, so use values whose sums are exact and check them against
    /// a plain loop.
    fn spans(len: usize) -> Vec<Range<usize>> {
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let mut rnd = move |m: usize| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % m as u64) as usize
        };
        (0..500)
            .map(|i| {
                let width = if i % 50 == 0 { len / 2 } else { 1 + rnd(20) };
                let lo = rnd(len - width);
                lo..lo + width
            })
            .collect()
    }

    #[test]
    fn the_slab_schedule_runs_every_item_once_within_its_window() {
        let len = 1000;
        let spans = spans(len);
        let sched = SlabSchedule::new(len, &spans, 8);
        assert!(sched.width() >= 20 && sched.wide_items() > 0);
        let mut expected = vec![0.0; len];
        for (i, s) in spans.iter().enumerate() {
            for p in s.clone() {
                expected[p] += (i + 1) as f64;
            }
        }
        for par in [Par::SEQUENTIAL, Par::new(true)] {
            let mut got = vec![0.0; len];
            let mut runs = vec![0u32; spans.len()];
            let runs_cell = std::sync::Mutex::new(&mut runs);
            // Indexing with `p − base` panics for a write outside the window.
            sched.run(par, [&mut got[..]], &|items, base, [w]| {
                for &i in items {
                    runs_cell.lock().unwrap()[i as usize] += 1;
                    for p in spans[i as usize].clone() {
                        w[p - base] += (i + 1) as f64;
                    }
                }
            });
            assert_eq!(got, expected);
            assert!(runs.iter().all(|&r| r == 1), "every item runs once");
        }
    }

    #[test]
    fn the_sweep_adds_the_same_bits_as_the_parallel_run_within_its_stages() {
        let len = 1000;
        let all = spans(len);
        // Terms whose sums round: any change of order changes bits.
        let term = |i: u32| 1.0 / (3.0 + f64::from(i)) + 1e-3 * f64::from(i).sqrt();
        for (spans, wide) in [(&all[..], true), (&all[1..50], false)] {
            let sched = SlabSchedule::new(len, spans, 8);
            assert_eq!(sched.wide_items() > 0, wide);
            let mut reference = vec![0.0; len];
            sched.run(Par::new(true), [&mut reference[..]], &|items, base, [w]| {
                for &i in items {
                    for p in spans[i as usize].clone() {
                        w[p - base] += term(i);
                    }
                }
            });
            // 0 = not entered, 1 = entered, 2 = left.
            let mut state = vec![0u8; len];
            let mut got = vec![f64::NAN; len];
            let mut runs = vec![0u32; spans.len()];
            sched.sweep(|stage| match stage {
                Sweep::Enter(r) => {
                    assert!(
                        state[r.clone()].iter().all(|&s| s == 0),
                        "{r:?} entered twice"
                    );
                    state[r.clone()].fill(1);
                    got[r].fill(0.0);
                }
                Sweep::Items(items) => {
                    for &i in items {
                        runs[i as usize] += 1;
                        for p in spans[i as usize].clone() {
                            assert_eq!(state[p], 1, "item {i} writes to {p} outside the sweep");
                            got[p] += term(i);
                        }
                    }
                }
                Sweep::Leave(r) => {
                    assert!(state[r.clone()].iter().all(|&s| s == 1), "{r:?} left early");
                    state[r].fill(2);
                }
            });
            assert!(state.iter().all(|&s| s == 2), "every particle left");
            assert!(runs.iter().all(|&r| r == 1), "every item runs once");
            assert!(
                got.iter()
                    .zip(&reference)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "the sweep changed the order of summation"
            );
        }
    }

    #[test]
    fn swept_parts_each_give_their_own_particles_the_bits_of_the_parallel_run() {
        let len = 1000;
        let spans: Vec<_> = spans(len).into_iter().filter(|s| s.len() < 50).collect();
        let term = |i: u32| 1.0 / (3.0 + f64::from(i)) + 1e-3 * f64::from(i).sqrt();
        let sched = SlabSchedule::new(len, &spans, 8);
        let mut reference = vec![0.0; len];
        sched.run(
            Par::SEQUENTIAL,
            [&mut reference[..]],
            &|items, base, [w]| {
                for &i in items {
                    for p in spans[i as usize].clone() {
                        w[p - base] += term(i);
                    }
                }
            },
        );
        let slabs = len.div_ceil(sched.width());
        assert!(slabs >= 8);
        let even: Vec<Vec<f64>> = (1..=5).map(|count| vec![1.0; count]).collect();
        let uneven = [
            vec![4.0, 1.0],
            vec![0.2, 1.0],
            vec![1.0, 3.0, 0.5],
            vec![0.0, 1.0],
        ];
        for shares in even.iter().chain(&uneven) {
            let count = shares.len();
            let mut parts = Vec::new();
            assert!(sched.parts_weighted(shares, &mut parts), "no wide items");
            assert_eq!(parts.len(), count, "{slabs} slabs");
            assert!(parts.iter().all(|p| p.len() >= 2), "{parts:?}");
            if count == 2 {
                // The first part's fraction of the slabs follows its share
                // (to the even slab, and at least two slabs).
                let want = shares[0] / (shares[0] + shares[1]) * slabs as f64;
                let got = parts[0].len() as f64;
                assert!(
                    (got - want).abs() <= 1.0 || got == 2.0,
                    "{shares:?}: {parts:?}"
                );
            }
            let mut got = vec![f64::NAN; len];
            let mut next = 0;
            for part in parts {
                assert_eq!(part.start, next, "parts are consecutive");
                next = part.end;
                let own = sched.part_particles(&part);
                // This part's own copy of the accumulators.
                let mut acc = vec![f64::NAN; len];
                let mut entered = None::<Range<usize>>;
                let mut left = own.start;
                sched.sweep_part(part, |stage| match stage {
                    Sweep::Enter(r) => {
                        if let Some(e) = &entered {
                            assert_eq!(e.end, r.start, "Enter ranges are consecutive");
                        }
                        acc[r.clone()].fill(0.0);
                        entered = Some(entered.clone().map_or(r.start, |e| e.start)..r.end);
                    }
                    Sweep::Items(items) => {
                        for &i in items {
                            for p in spans[i as usize].clone() {
                                let e = entered.clone().unwrap_or(0..0);
                                // Below the part: only into this copy.
                                let live = p >= left || p < own.start;
                                assert!(e.contains(&p) && live, "item {i} writes to {p}");
                                acc[p] += term(i);
                            }
                        }
                    }
                    Sweep::Leave(r) => {
                        assert_eq!(r.start, left, "Leave ranges are consecutive");
                        left = r.end;
                        got[r.clone()].copy_from_slice(&acc[r]);
                    }
                });
                assert_eq!(left, own.end, "every own particle left");
            }
            assert_eq!(next, slabs);
            assert!(
                got.iter()
                    .zip(&reference)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{shares:?}: the parts changed the order of summation"
            );
        }
        assert_eq!(SlabSchedule::new(len, &self::spans(len), 8).parts(2), None);
    }

    #[cfg(feature = "parallel")]
    #[test]
    fn the_balance_gives_a_slower_participant_a_smaller_share() {
        use std::sync::atomic::Ordering::Relaxed;
        let mut balance = Balance::default();
        assert_eq!(balance.shares(2), [0.5, 0.5], "even before any measurement");
        let run = |balance: &mut Balance, times: [u64; 2], by: [usize; 2]| {
            balance.records.resize_with(2, Record::default);
            for (k, r) in balance.records.iter().enumerate() {
                r.by.store(by[k], Relaxed);
                r.nanos.store(times[k], Relaxed);
                r.work.store(1000, Relaxed);
            }
            balance.learn(2, 2);
        };
        // Participant 1 takes three times as long for the same work.
        run(&mut balance, [100_000, 300_000], [0, 1]);
        let shares = balance.shares(2).to_vec();
        assert!((shares[0] - 0.75).abs() < 1e-12 && (shares[1] - 0.25).abs() < 1e-12);
        // A part run by another participant teaches nothing.
        run(&mut balance, [300_000, 100_000], [0, 0]);
        assert_eq!(balance.shares(2), &shares[..]);
        // Equal speeds again: the shares move back towards even, by the
        // weight of a measurement each time, and get there.
        run(&mut balance, [100_000, 100_000], [0, 1]);
        let after = balance.shares(2)[0];
        assert!(after < 0.75 && after > 0.5, "{after}");
        for _ in 0..200 {
            run(&mut balance, [100_000, 100_000], [0, 1]);
        }
        assert!((balance.shares(2)[0] - 0.5).abs() < 1e-6);
        // A participant that has stalled keeps a part of its own, so its
        // speed is still measured.
        let mut stalled = Balance::default();
        run(&mut stalled, [1, u64::MAX / 2], [0, 1]);
        let floor = Balance::MIN_SHARE / 2.0;
        assert!(stalled.shares(2)[1] >= floor);
        // Another width starts from even shares.
        assert_eq!(balance.shares(3), [1.0 / 3.0; 3]);
    }

    #[test]
    fn for_chunks_covers_every_element_once() {
        let mut a = vec![0usize; 1003];
        let mut b = vec![0usize; 1003];
        for_chunks(
            Par::new(true),
            [&mut a[..], &mut b[..]],
            64,
            &|base, [a, b]| {
                for (k, (a, b)) in a.iter_mut().zip(b.iter_mut()).enumerate() {
                    *a += base + k;
                    *b += 1;
                }
            },
        );
        assert!(a.iter().enumerate().all(|(i, &x)| x == i));
        assert!(b.iter().all(|&x| x == 1));
        let ok = all_chunks(Par::new(true), 1003, 64, &|r| {
            r.end <= 1003 && !r.is_empty()
        });
        assert!(ok);
        assert!(!all_chunks(Par::new(true), 1003, 64, &|r| !r.contains(&700)));
    }

    #[test]
    fn the_scope_sets_and_restores_the_current_parallelism() {
        assert_eq!(current(), Par::SEQUENTIAL);
        scoped(Par::new(true), || {
            assert_eq!(current(), Par::new(true));
            scoped(Par::SEQUENTIAL, || assert_eq!(current(), Par::SEQUENTIAL));
            assert_eq!(current(), Par::new(true));
        });
        assert_eq!(current(), Par::SEQUENTIAL);
    }
}
