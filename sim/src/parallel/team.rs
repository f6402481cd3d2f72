//! A hot team of threads for the fork–join region of every step.
//!
//! An integrator step on a grid of springs is one parallel region of a few
//! hundred microseconds, repeated thousands of times. Entering a rayon pool
//! from outside for each one (`ThreadPool::install`, then `join`) puts the
//! calling thread to sleep and wakes a worker, which wakes another; on a
//! virtual machine a wake-up of an idle virtual CPU costs tens of
//! microseconds. On the 2-core VM a cloth-128 run of 3,000 two-thread
//! steps made 6,135 context switches that way, and 36 with a team.
//!
//! A [`Team`] instead keeps `size − 1` workers of its own and runs
//! participant 0 of each [`broadcast`](Team::broadcast) on the calling
//! thread. Between broadcasts a worker *spins* on the team's epoch counter
//! (as OpenMP runtimes do) for [`SPIN`], so the next step starts on every
//! thread within a few hundred nanoseconds; after that it yields for a while,
//! then sleeps on a condition variable and costs nothing. The caller waits
//! for the workers the same way (spinning, then yielding).
//!
//! Which participant runs which piece of work is the caller's choice (a
//! fixed function of the participant index), so results never depend on the
//! timing: the team only decides *when* the pieces run.

use std::any::Any;
use std::cell::UnsafeCell;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError, TryLockError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle worker spins on the epoch before it starts yielding.
pub const SPIN: Duration = Duration::from_micros(500);

/// How long an idle worker yields before it sleeps.
const YIELD: Duration = Duration::from_millis(2);

/// The job of the current broadcast, with its lifetime erased: valid from
/// the epoch's increment until the last worker has counted itself done.
type JobPtr = *const (dyn Fn(usize) + Sync);

/// What the caller and the workers share.
struct Shared {
    /// Incremented by each broadcast (after `job` is set).
    epoch: AtomicU64,
    /// The current broadcast's job.
    job: UnsafeCell<Option<JobPtr>>,
    /// Workers that have not finished the current broadcast.
    pending: AtomicUsize,
    /// The first panic of a worker in the current broadcast.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
    /// Workers asleep (or about to sleep) on `wake`.
    sleeping: AtomicUsize,
    /// Guards the sleep and wake-up of workers.
    lock: Mutex<()>,
    wake: Condvar,
    stop: AtomicBool,
}

// SAFETY: `job` is written only by the broadcasting thread while no worker
// reads it (before the epoch's release increment, after every worker has
// decremented `pending`), and read by workers only in between.
unsafe impl Sync for Shared {}
// SAFETY: as above; the pointee is `Sync`.
unsafe impl Send for Shared {}

/// A team of threads that runs `job(p)` for every participant `p` of
/// `0..size()` at once; see the [module docs](self).
pub struct Team {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    /// Held by the broadcast in progress; a second caller (another clone of
    /// the owner on another thread, or a job broadcasting again) runs its
    /// job on its own thread instead of waiting.
    busy: Mutex<()>,
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Team").field("size", &self.size()).finish()
    }
}

impl Team {
    /// A team of `size` participants: the caller of each broadcast and
    /// `size − 1` new threads. `None` when the operating system refuses a
    /// thread (the caller then runs the work alone).
    pub fn new(size: usize) -> Option<Team> {
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            job: UnsafeCell::new(None),
            pending: AtomicUsize::new(0),
            panic: Mutex::new(None),
            sleeping: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
            stop: AtomicBool::new(false),
        });
        let mut team = Team {
            shared,
            workers: Vec::new(),
            busy: Mutex::new(()),
        };
        for p in 1..size.max(1) {
            let shared = Arc::clone(&team.shared);
            let spawned = std::thread::Builder::new()
                .name(format!("phasespace-team-{p}"))
                .spawn(move || work(&shared, p));
            // Dropping the partial team stops the threads already started.
            team.workers.push(spawned.ok()?);
        }
        Some(team)
    }

    /// The calling thread's team of `size` participants, made on first use
    /// and shared by every caller on this thread that asks for that size
    /// while one of them holds it: many systems stepped from one thread then
    /// use one set of threads instead of one set each (which on a many-core
    /// machine would be hundreds of spinning threads), and systems stepped
    /// from different threads still get teams of their own, so that they do
    /// not wait for each other. `None` when the operating system refuses
    /// the threads.
    pub fn shared(size: usize) -> Option<Arc<Team>> {
        thread_local! {
            static TEAMS: std::cell::RefCell<Vec<(usize, std::sync::Weak<Team>)>> =
                const { std::cell::RefCell::new(Vec::new()) };
        }
        TEAMS.with(|teams| {
            let mut teams = teams.borrow_mut();
            teams.retain(|(_, team)| team.strong_count() > 0);
            if let Some(team) = teams
                .iter()
                .find(|(k, _)| *k == size)
                .and_then(|(_, team)| team.upgrade())
            {
                return Some(team);
            }
            let team = Arc::new(Team::new(size)?);
            teams.push((size, Arc::downgrade(&team)));
            Some(team)
        })
    }

    /// Participants of a broadcast: the workers and the caller.
    pub fn size(&self) -> usize {
        self.workers.len() + 1
    }

    /// Run `job(p)` for every `p` in `0..size()`, `job(0)` on the calling
    /// thread and the others on the workers, at once; return when all have
    /// returned. A panic in any participant is resumed here, after every
    /// participant has finished. If the team is busy (a broadcast from
    /// another thread, or from inside a job), the calling thread runs every
    /// participant's job itself, in order.
    pub fn broadcast(&self, job: &(dyn Fn(usize) + Sync)) {
        let guard = match self.busy.try_lock() {
            Ok(guard) => guard,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => {
                (0..self.size()).for_each(job);
                return;
            }
        };
        if self.workers.is_empty() {
            job(0);
            return;
        }
        let shared = &*self.shared;
        // A panic left by a broadcast whose own job unwound first.
        drop(
            shared
                .panic
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .take(),
        );
        // SAFETY: erasing the lifetime is sound because this function does
        // not return (nor unwind, see `Wait`) before every worker has
        // finished with the job.
        let ptr: JobPtr = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), JobPtr>(job) };
        // SAFETY: no worker reads `job` now: the previous broadcast waited
        // for all of them, and the next epoch is not yet published.
        unsafe { *shared.job.get() = Some(ptr) };
        shared.pending.store(self.workers.len(), Ordering::SeqCst);
        shared.epoch.fetch_add(1, Ordering::SeqCst);
        if shared.sleeping.load(Ordering::SeqCst) > 0 {
            let _lock = shared.lock.lock().unwrap_or_else(PoisonError::into_inner);
            shared.wake.notify_all();
        }
        {
            // Waits for the workers even if `job(0)` unwinds.
            let _wait = Wait(shared);
            job(0);
        }
        drop(guard);
        let worker_panic = shared
            .panic
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        if let Some(payload) = worker_panic {
            panic::resume_unwind(payload);
        }
    }
}

/// Waits, when dropped, until every worker has finished the current
/// broadcast, then clears its job.
struct Wait<'a>(&'a Shared);

impl Drop for Wait<'_> {
    fn drop(&mut self) {
        let shared = self.0;
        idle(|| shared.pending.load(Ordering::SeqCst) == 0, None);
        // SAFETY: every worker has finished with the job.
        unsafe { *shared.job.get() = None };
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        {
            let _lock = self
                .shared
                .lock
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            self.shared.wake.notify_all();
        }
        for worker in self.workers.drain(..) {
            // A worker never panics (jobs' panics are caught).
            let _ = worker.join();
        }
    }
}

/// Wait until `ready()`: spin for [`SPIN`], then yield for [`YIELD`], then
/// (with `sleep`, the worker's epoch test) sleep on the condition variable.
fn idle(ready: impl Fn() -> bool, sleep: Option<(&Shared, u64)>) {
    let start = Instant::now();
    let mut spins = 0u32;
    while !ready() {
        std::hint::spin_loop();
        spins = spins.wrapping_add(1);
        if !spins.is_multiple_of(64) {
            continue;
        }
        let waited = start.elapsed();
        if waited < SPIN {
            continue;
        }
        match sleep {
            Some((shared, seen)) if waited >= SPIN + YIELD => {
                let mut lock = shared.lock.lock().unwrap_or_else(PoisonError::into_inner);
                shared.sleeping.fetch_add(1, Ordering::SeqCst);
                while shared.epoch.load(Ordering::SeqCst) == seen
                    && !shared.stop.load(Ordering::SeqCst)
                {
                    lock = shared
                        .wake
                        .wait(lock)
                        .unwrap_or_else(PoisonError::into_inner);
                }
                shared.sleeping.fetch_sub(1, Ordering::SeqCst);
                return;
            }
            _ => std::thread::yield_now(),
        }
    }
}

/// A worker's loop: wait for a new epoch, run participant `p` of its job,
/// count itself done.
fn work(shared: &Shared, p: usize) {
    let mut seen = 0;
    loop {
        let fresh =
            || shared.epoch.load(Ordering::SeqCst) != seen || shared.stop.load(Ordering::SeqCst);
        idle(fresh, Some((shared, seen)));
        if shared.stop.load(Ordering::SeqCst) {
            return;
        }
        seen = shared.epoch.load(Ordering::SeqCst);
        // SAFETY: the epoch was published after the job was set, and the
        // broadcaster keeps the job alive until `pending` reaches 0.
        let job = unsafe { (*shared.job.get()).expect("a published job") };
        // SAFETY: as above.
        let result = panic::catch_unwind(AssertUnwindSafe(|| unsafe { (*job)(p) }));
        if let Err(payload) = result {
            let mut first = shared.panic.lock().unwrap_or_else(PoisonError::into_inner);
            first.get_or_insert(payload);
        }
        shared.pending.fetch_sub(1, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU32;

    #[test]
    fn every_participant_runs_once_per_broadcast() {
        let team = Team::new(3).expect("threads");
        assert_eq!(team.size(), 3);
        let counts: Vec<AtomicU32> = (0..3).map(|_| AtomicU32::new(0)).collect();
        for _ in 0..1000 {
            team.broadcast(&|p| {
                counts[p].fetch_add(1, Ordering::Relaxed);
            });
        }
        for c in &counts {
            assert_eq!(c.load(Ordering::Relaxed), 1000);
        }
    }

    #[test]
    fn participant_zero_runs_on_the_caller() {
        let team = Team::new(2).expect("threads");
        let caller = std::thread::current().id();
        let ids = Mutex::new(vec![None; 2]);
        team.broadcast(&|p| ids.lock().unwrap()[p] = Some(std::thread::current().id()));
        let ids = ids.into_inner().unwrap();
        assert_eq!(ids[0], Some(caller));
        assert!(ids[1].is_some() && ids[1] != Some(caller));
    }

    #[test]
    fn a_sleeping_team_wakes_up() {
        let team = Team::new(2).expect("threads");
        let hits = AtomicU32::new(0);
        team.broadcast(&|_| {
            hits.fetch_add(1, Ordering::Relaxed);
        });
        // Past the spinning and yielding: the worker is asleep.
        std::thread::sleep(SPIN + YIELD + Duration::from_millis(20));
        team.broadcast(&|_| {
            hits.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(hits.load(Ordering::Relaxed), 4);
    }

    #[test]
    fn teams_of_one_size_are_shared_while_held() {
        let a = Team::shared(5).expect("threads");
        let b = Team::shared(5).expect("threads");
        assert!(Arc::ptr_eq(&a, &b));
        let c = Team::shared(6).expect("threads");
        assert_eq!((a.size(), c.size()), (5, 6));
        // Another thread gets a team of its own.
        let other = std::thread::spawn(|| Arc::as_ptr(&Team::shared(5).expect("threads")) as usize)
            .join()
            .expect("no panic");
        assert_ne!(other, Arc::as_ptr(&a) as usize);
        // Released by everyone: the next caller gets a new team.
        let weak = Arc::downgrade(&a);
        drop((a, b));
        assert!(weak.upgrade().is_none());
        assert_eq!(Team::shared(5).expect("threads").size(), 5);
    }

    #[test]
    fn a_nested_broadcast_runs_on_the_caller() {
        let team = Team::new(2).expect("threads");
        let hits = AtomicU32::new(0);
        team.broadcast(&|_| {
            team.broadcast(&|_| {
                hits.fetch_add(1, Ordering::Relaxed);
            })
        });
        // Each of the 2 participants ran both inner jobs itself.
        assert_eq!(hits.load(Ordering::Relaxed), 4);
    }

    #[test]
    fn a_worker_panic_reaches_the_caller_after_every_participant() {
        let team = Team::new(2).expect("threads");
        let finished = AtomicU32::new(0);
        let result = panic::catch_unwind(AssertUnwindSafe(|| {
            team.broadcast(&|p| {
                if p == 1 {
                    panic!("participant one");
                }
                std::thread::sleep(Duration::from_millis(5));
                finished.fetch_add(1, Ordering::SeqCst);
            })
        }));
        let payload = result.expect_err("the panic is resumed");
        assert_eq!(payload.downcast_ref::<&str>(), Some(&"participant one"));
        assert_eq!(finished.load(Ordering::SeqCst), 1);
        // The team still works afterwards.
        let hits = AtomicU32::new(0);
        team.broadcast(&|_| {
            hits.fetch_add(1, Ordering::Relaxed);
        });
        assert_eq!(hits.load(Ordering::Relaxed), 2);
    }
}
