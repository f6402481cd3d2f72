//! [`Colliding`]: the step-level half of collision handling, as an
//! integrator that wraps any other.
//!
//! One step of `dt` from `t₀`:
//!
//! 1. **Settle** the start state: a particle behind a plane is moved onto
//!    it; a particle on a plane (`|d| ≤ tolerance`) approaching faster than
//!    the rest speed bounces; one approaching slower comes to rest
//!    (`vₙ = 0`, `d = 0`); a non-slip contact loses `vₜ`; a Coulomb contact
//!    slower than the stick speed sticks (`vₜ = 0`).
//! 2. **Step** the inner integrator over the rest of the step.
//! 3. **Detect**: for every free particle and plane, an *impact* is
//!    `d₀ > tolerance` at the start and `d₁ < −tolerance` at the end; a
//!    *stop* is a sliding Coulomb contact whose tangential velocity
//!    reversed (`vₜ₁·û₀ < −v_s`, `û₀ = vₜ₀/|vₜ₀|`).
//! 4. **Rollback** ([`Policy::Rollback`]): take the earliest event (first
//!    guess from the Hermite interpolant, [`locate`](super::locate)),
//!    refine its instant `τ` on the integrator's own trajectory — restore
//!    the start state, step by `τ − t₀`, evaluate the event function
//!    (`d`, or `vₜ·û₀`), Illinois regula falsi until `|d| ≤ 10⁻³ tolerance`
//!    — and check that no other event happened before `τ` (if one did, it
//!    becomes the event, on `[t₀, τ]`). The *whole system* is now at `τ`:
//!    apply the response (impact: every particle on a plane and approaching
//!    it bounces, [`response`](super::response); stop: `vₜ ← 0`) and go to
//!    2 for the remainder. Events within one step are thus handled in time
//!    order; after `max_events` of them the rest of the step falls back to
//!    displacement.
//!
//!    **Displace** ([`Policy::Displace`]): no location, settle the end state
//!    (which moves penetrating particles onto their planes and responds).
//! 5. **Settle** the end state (resting contacts, stops of a displacing
//!    step), and set the clock to exactly `t₀ + dt`.
//!
//! The inner integrator sees the contact forces through the force
//! evaluation ([`contact`](super::contact)), so between events it needs to
//! know nothing about planes. On a system without planes, `step` is one
//! branch and a call to the inner integrator.
//!
//! Costs: rollback spends one extra inner step for the guess to be tried
//! plus one per refinement iteration (with the Hermite guess exact for free
//! fall, usually one), and one for the remainder, per event; displacement
//! spends nothing beyond the two `O(n × planes)` passes that both policies
//! make per step.

use super::locate::first_root;
use super::plane::{Friction, PlaneCollider};
use super::response::{impact_velocity, project, CollisionEvent, EventKind, Policy};
use super::set::ContactSettings;
use crate::integrate::{check_dt, Integrator};
use crate::{ParticleSystem, SimError, Vec3};

/// Counts of what a [`Colliding`] integrator did since its creation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CollisionStats {
    /// Impacts responded to at their located instant (or at the start of
    /// a step).
    pub impacts: u64,
    /// Particles found behind a plane and moved onto it.
    pub displaced: u64,
    /// Coulomb contacts that stopped sliding.
    pub stops: u64,
    /// Calls of the inner integrator (steps, trial sub-steps, remainders).
    pub inner_steps: u64,
    /// Steps in which rollback gave up after `max_events` events and
    /// displaced instead.
    pub fallbacks: u64,
}

/// An event found in a step, with its event function `g` at the start
/// (`g₀ > 0`) and end (`g₁ < 0`) of the interval and the guessed fraction.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    s: f64,
    event: Pending,
    g0: f64,
    g1: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Pending {
    /// `g = d = (X − P)·N`.
    Impact { particle: usize, plane: usize },
    /// `g = vₜ·û₀`.
    Stop {
        particle: usize,
        plane: usize,
        dir: Vec3,
    },
}

/// Refinement iterations per event.
const MAX_REFINE: usize = 24;
/// Times an event may be replaced by an earlier one found after refinement.
const MAX_RESCANS: usize = 16;
/// Sweeps of the projection onto several violated planes (corners).
const MAX_PROJECTIONS: usize = 16;

/// An integrator that handles particle/plane collisions around another
/// integrator `I` (any [`Integrator`], including a boxed one from
/// [`by_name`](crate::integrate::by_name)).
///
/// ```
/// use phasespace_sim::collide::{Colliding, PlaneCollider, Policy};
/// use phasespace_sim::integrate::{Integrator, Rk4};
/// use phasespace_sim::{Gravity, ParticleSystem, SimError, Vec3};
///
/// let mut sys = ParticleSystem::new();
/// sys.add_particle(1.0, Vec3::new(0.0, 1.0, 0.0), Vec3::zeros())?;
/// sys.add_force(Gravity::earth())?;
/// sys.add_plane(PlaneCollider::floor(0.0, 0.5)?);
/// let mut stepper = Colliding::new(Rk4::new(), Policy::Rollback);
/// stepper.run(&mut sys, 1e-3, 2000)?;
/// assert!(sys.positions()[0].y >= 0.0);
/// # Ok::<(), SimError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Colliding<I> {
    inner: I,
    policy: Policy,
    max_events: usize,
    planes: Vec<PlaneCollider>,
    settings: ContactSettings,
    /// State at the start of the step, saved before the first event of a
    /// step (restored on error).
    y_start: Vec<f64>,
    /// Whether `y_start` holds this step's start.
    start_saved: bool,
    /// State at the start of the current sub-step, and its time.
    y0: Vec<f64>,
    t0: f64,
    log: Log,
    /// The outer step being taken (s).
    dt: f64,
}

/// The responses of the current step and the running counts.
#[derive(Clone, Debug, Default)]
struct Log {
    events: Vec<CollisionEvent>,
    stats: CollisionStats,
}

impl Log {
    fn record(
        &mut self,
        time: f64,
        particle: usize,
        plane: usize,
        kind: EventKind,
        v_before: Vec3,
        v_after: Vec3,
    ) {
        match kind {
            EventKind::Impact => self.stats.impacts += 1,
            EventKind::Displaced => self.stats.displaced += 1,
            EventKind::Stop => self.stats.stops += 1,
        }
        self.events.push(CollisionEvent {
            time,
            particle,
            plane,
            kind,
            v_before,
            v_after,
        });
    }
}

impl<I: Integrator> Colliding<I> {
    /// Wrap `inner`, handling collisions by `policy`.
    pub fn new(inner: I, policy: Policy) -> Self {
        Self {
            inner,
            policy,
            max_events: 256,
            planes: Vec::new(),
            settings: ContactSettings::default(),
            y_start: Vec::new(),
            start_saved: false,
            t0: 0.0,
            y0: Vec::new(),
            log: Log::default(),
            dt: 0.0,
        }
    }

    /// The same stepper, rolling back at most `max_events` events per step
    /// (default 256) before displacing for the rest of it.
    pub fn with_max_events(mut self, max_events: usize) -> Self {
        self.max_events = max_events;
        self
    }

    /// The response policy.
    pub fn policy(&self) -> Policy {
        self.policy
    }

    /// Change the response policy.
    pub fn set_policy(&mut self, policy: Policy) {
        self.policy = policy;
    }

    /// The wrapped integrator.
    pub fn inner(&self) -> &I {
        &self.inner
    }

    /// The wrapped integrator, mutably (for example to set a tolerance).
    pub fn inner_mut(&mut self) -> &mut I {
        &mut self.inner
    }

    /// Unwrap the inner integrator.
    pub fn into_inner(self) -> I {
        self.inner
    }

    /// The responses applied in the last step, in time order.
    pub fn events(&self) -> &[CollisionEvent] {
        &self.log.events
    }

    /// Counts since creation.
    pub fn stats(&self) -> CollisionStats {
        self.log.stats
    }

    fn step_with_planes(
        &mut self,
        sys: &mut ParticleSystem,
        t_start: f64,
        dt: f64,
    ) -> Result<(), SimError> {
        self.dt = dt;
        let t_end = t_start + dt;
        let t_eps = 64.0 * f64::EPSILON * t_end.abs().max(dt);
        self.settle(sys, false);
        self.mark_sliding(sys);
        let mut events = 0;
        loop {
            let t0 = sys.t;
            let h = t_end - t0;
            if h <= t_eps {
                break;
            }
            sys.get_state(&mut self.y0)?;
            self.t0 = t0;
            self.inner.step(sys, h)?;
            self.log.stats.inner_steps += 1;
            if self.policy == Policy::Displace {
                break;
            }
            let Some(candidate) = self.scan(sys, h) else {
                break;
            };
            if events == self.max_events {
                self.log.stats.fallbacks += 1;
                break;
            }
            if events == 0 {
                self.y_start.clone_from(&self.y0);
                self.start_saved = true;
            }
            events += 1;
            self.roll_back(sys, t0, h, candidate, t_eps)?;
        }
        sys.t = t_end;
        clear_sliding(sys);
        self.settle(sys, true);
        Ok(())
    }

    /// Record, for every particle sliding on a Coulomb plane, the direction
    /// `û₀` of its sliding velocity, which the contact law keeps past a stop
    /// within the step (see [`contact`](super::contact)).
    fn mark_sliding(&self, sys: &mut ParticleSystem) {
        let coulomb = |p: &PlaneCollider| matches!(p.friction(), Friction::Coulomb { .. });
        if !self.planes.iter().any(coulomb) {
            return;
        }
        let s = &self.settings;
        let ParticleSystem {
            x,
            v,
            inv_mass,
            colliders,
            ..
        } = sys;
        let Some(set) = colliders.as_deref_mut() else {
            return;
        };
        set.slip.clear();
        set.slip.resize(x.len(), None);
        for (i, slot) in set.slip.iter_mut().enumerate() {
            if inv_mass[i] == 0.0 {
                continue;
            }
            *slot = self.planes.iter().enumerate().find_map(|(p, plane)| {
                let n = plane.normal();
                let vt = tangential(plane, &v[i]);
                let speed = vt.norm();
                (coulomb(plane)
                    && plane.distance(&x[i]).abs() <= s.tolerance
                    && n.dot(&v[i]).abs() <= s.rest_speed
                    && speed > s.stick_speed)
                    .then(|| (p, vt / speed))
            });
        }
    }

    /// Roll the system back to the first event in `(t₀, t₀ + h]` and
    /// respond to it there.
    fn roll_back(
        &mut self,
        sys: &mut ParticleSystem,
        t0: f64,
        h: f64,
        mut candidate: Candidate,
        t_eps: f64,
    ) -> Result<(), SimError> {
        let mut span = h;
        for _ in 0..MAX_RESCANS {
            let tau = self.refine(sys, t0, span, &candidate, t_eps)?;
            match self.scan(sys, tau) {
                Some(earlier) if tau > t_eps => {
                    candidate = earlier;
                    span = tau;
                }
                _ => break,
            }
        }
        self.respond(sys, candidate.event, t0);
        Ok(())
    }

    /// Restore the sub-step's start state and advance it by `tau`.
    fn advance(&mut self, sys: &mut ParticleSystem, t0: f64, tau: f64) -> Result<(), SimError> {
        sys.t = t0;
        sys.set_state(&self.y0)?;
        if tau > 0.0 {
            self.inner.step(sys, tau)?;
            self.log.stats.inner_steps += 1;
        }
        Ok(())
    }

    /// Find the root of the event function on the integrator's trajectory
    /// in `[0, span]` (Illinois regula falsi from the interpolated guess).
    /// Leaves the system at the returned offset, on the side before the
    /// event when the tolerance could not be met.
    fn refine(
        &mut self,
        sys: &mut ParticleSystem,
        t0: f64,
        span: f64,
        c: &Candidate,
        t_eps: f64,
    ) -> Result<f64, SimError> {
        let eps = match c.event {
            Pending::Impact { .. } => 1e-3 * self.settings.tolerance,
            Pending::Stop { .. } => 1e-3 * self.settings.stick_speed,
        };
        let (mut lo, mut g_lo, mut hi, mut g_hi) = (0.0, c.g0, span, c.g1);
        let mut tau = c.s * span;
        if !(tau > lo && tau < hi) {
            tau = 0.5 * (lo + hi);
        }
        let mut at_lo = false;
        let mut side = 0i8;
        for _ in 0..MAX_REFINE {
            self.advance(sys, t0, tau)?;
            let g = self.event_value(sys, &c.event);
            if g.abs() <= eps {
                return Ok(tau);
            }
            if g > 0.0 {
                (lo, g_lo) = (tau, g);
                if side > 0 {
                    g_hi *= 0.5;
                }
                side = 1;
                at_lo = true;
            } else {
                (hi, g_hi) = (tau, g);
                if side < 0 {
                    g_lo *= 0.5;
                }
                side = -1;
                at_lo = false;
            }
            if hi - lo <= t_eps {
                break;
            }
            tau = lo + g_lo * (hi - lo) / (g_lo - g_hi);
            if !(tau > lo && tau < hi) {
                tau = 0.5 * (lo + hi);
            }
        }
        if !at_lo {
            self.advance(sys, t0, lo)?;
        }
        Ok(lo)
    }

    /// The rebound speed below which an impact ends at rest,
    /// `max(rest_speed, aₙ dt)`, with the acceleration into the plane `aₙ`
    /// estimated from the velocities `v0` and `v` `elapsed` seconds apart.
    fn rest_speed(&self, plane: &PlaneCollider, v0: &Vec3, v: &Vec3, elapsed: f64) -> f64 {
        let rest = self.settings.rest_speed;
        if elapsed <= 0.0 {
            return rest;
        }
        let into = -plane.normal().dot(&(v - v0)) / elapsed;
        rest.max(into * self.dt)
    }

    fn event_value(&self, sys: &ParticleSystem, event: &Pending) -> f64 {
        match *event {
            Pending::Impact { particle, plane } => self.planes[plane].distance(&sys.x[particle]),
            Pending::Stop {
                particle,
                plane,
                dir,
            } => tangential(&self.planes[plane], &sys.v[particle]).dot(&dir),
        }
    }

    /// The earliest event between the sub-step's start state (`y0`) and
    /// the current state, `span` seconds later.
    fn scan(&self, sys: &ParticleSystem, span: f64) -> Option<Candidate> {
        let s = &self.settings;
        let mut best: Option<Candidate> = None;
        let coulomb = self
            .planes
            .iter()
            .any(|p| matches!(p.friction(), Friction::Coulomb { .. }));
        for (i, chunk) in self.y0.chunks_exact(6).enumerate() {
            // Fast path: inside every plane and no Coulomb plane to stop on.
            let inside = |p: &PlaneCollider| p.distance(&sys.x[i]) >= -s.tolerance;
            if sys.inv_mass[i] == 0.0 || (!coulomb && self.planes.iter().all(inside)) {
                continue;
            }
            let x0 = Vec3::new(chunk[0], chunk[1], chunk[2]);
            let v0 = Vec3::new(chunk[3], chunk[4], chunk[5]);
            let (x1, v1) = (&sys.x[i], &sys.v[i]);
            for (p, plane) in self.planes.iter().enumerate() {
                let d1 = plane.distance(x1);
                let d0 = plane.distance(&x0);
                let n = plane.normal();
                let found = if d1 < -s.tolerance && d0 > s.tolerance {
                    let root = first_root(d0, n.dot(&v0), d1, n.dot(v1), span);
                    Some(Candidate {
                        s: root,
                        event: Pending::Impact {
                            particle: i,
                            plane: p,
                        },
                        g0: d0,
                        g1: d1,
                    })
                } else if let Friction::Coulomb { .. } = plane.friction() {
                    let vt0 = tangential(plane, &v0);
                    let speed = vt0.norm();
                    let touching = d0.abs() <= s.tolerance
                        && d1.abs() <= s.tolerance
                        && n.dot(&v0).abs() <= s.rest_speed;
                    if touching && speed > s.stick_speed {
                        let dir = vt0 / speed;
                        let g1 = tangential(plane, v1).dot(&dir);
                        (g1 < -s.stick_speed).then(|| Candidate {
                            s: speed / (speed - g1),
                            event: Pending::Stop {
                                particle: i,
                                plane: p,
                                dir,
                            },
                            g0: speed,
                            g1,
                        })
                    } else {
                        None
                    }
                } else {
                    None
                };
                best = match (best, found) {
                    (Some(b), Some(c)) if c.s < b.s => Some(c),
                    (None, c) => c,
                    (b, _) => b,
                };
            }
        }
        best
    }

    /// Apply the response to `event` at the current state: for an impact,
    /// every particle on a plane and approaching it bounces (simultaneous
    /// impacts, corners); for a stop, the particle sticks.
    fn respond(&mut self, sys: &mut ParticleSystem, event: Pending, t0: f64) {
        let time = sys.t;
        let tol = self.settings.tolerance;
        let elapsed = time - t0;
        match event {
            Pending::Impact { particle, plane } => {
                for i in 0..sys.len() {
                    if sys.inv_mass[i] == 0.0 {
                        continue;
                    }
                    let v0 = Vec3::new(self.y0[6 * i + 3], self.y0[6 * i + 4], self.y0[6 * i + 5]);
                    for (p, pl) in self.planes.iter().enumerate() {
                        let chosen = i == particle && p == plane;
                        let (x, v) = (sys.x[i], sys.v[i]);
                        if pl.distance(&x) <= tol && (chosen || pl.normal().dot(&v) < 0.0) {
                            let rest = self.rest_speed(pl, &v0, &v, elapsed);
                            let v_after = impact_velocity(pl, rest, &v);
                            sys.x[i] = project(pl, &x);
                            sys.v[i] = v_after;
                            self.log.record(time, i, p, EventKind::Impact, v, v_after);
                        }
                    }
                }
            }
            Pending::Stop {
                particle, plane, ..
            } => {
                let v = sys.v[particle];
                let v_after = v - tangential(&self.planes[plane], &v);
                sys.v[particle] = v_after;
                if let Some(slot) = sys
                    .colliders
                    .as_deref_mut()
                    .and_then(|c| c.slip.get_mut(particle))
                {
                    *slot = None;
                }
                self.log
                    .record(time, particle, plane, EventKind::Stop, v, v_after);
            }
        }
        sys.touch();
    }

    /// Make the current state admissible (see the module docs, steps 1 and
    /// 5). `end` marks the end of a step, where a Coulomb contact whose
    /// `vₜ` reversed since the start of the last sub-step (`y0`) sticks.
    fn settle(&mut self, sys: &mut ParticleSystem, end: bool) {
        let s = self.settings;
        let time = sys.t;
        let elapsed = if end { time - self.t0 } else { 0.0 };
        let mut changed = false;
        for i in 0..sys.len() {
            let (mut x, mut v) = (sys.x[i], sys.v[i]);
            // Fast path: away from every plane (the common case).
            if sys.inv_mass[i] == 0.0 || self.planes.iter().all(|p| p.distance(&x) > s.tolerance) {
                continue;
            }
            let v_start = if end {
                let c = &self.y0[6 * i + 3..6 * i + 6];
                Vec3::new(c[0], c[1], c[2])
            } else {
                v
            };
            // Behind one or more planes: project onto each in turn until
            // inside all (one sweep for orthogonal planes).
            for _ in 0..MAX_PROJECTIONS {
                let mut inside = true;
                for (p, plane) in self.planes.iter().enumerate() {
                    if plane.distance(&x) < -s.tolerance {
                        inside = false;
                        x = project(plane, &x);
                        let rest = self.rest_speed(plane, &v_start, &v, elapsed);
                        let after = impact_velocity(plane, rest, &v);
                        self.log.record(time, i, p, EventKind::Displaced, v, after);
                        v = after;
                    }
                }
                if inside {
                    break;
                }
            }
            // On a plane: bounce, come to rest, stick.
            for (p, plane) in self.planes.iter().enumerate() {
                let d = plane.distance(&x);
                if d.abs() > s.tolerance {
                    continue;
                }
                let n = plane.normal();
                let vn = n.dot(&v);
                if vn < -s.rest_speed {
                    let rest = self.rest_speed(plane, &v_start, &v, elapsed);
                    let after = impact_velocity(plane, rest, &v);
                    self.log.record(time, i, p, EventKind::Impact, v, after);
                    v = after;
                    x = project(plane, &x);
                    continue;
                }
                if vn > s.rest_speed {
                    continue;
                }
                if vn < 0.0 {
                    v = impact_velocity(plane, s.rest_speed, &v);
                }
                if d != 0.0 && n.dot(&v) <= 0.0 {
                    x = project(plane, &x);
                }
                match plane.friction() {
                    Friction::NonSlip => v -= tangential(plane, &v),
                    Friction::Coulomb { .. } => {
                        let vt = tangential(plane, &v);
                        let speed = vt.norm();
                        let reversed = end && {
                            let vt0 = tangential(plane, &v_start);
                            vt0.norm() > s.stick_speed && vt.dot(&vt0) <= 0.0
                        };
                        if speed > 0.0 && (speed <= s.stick_speed || reversed) {
                            if reversed {
                                self.log.record(time, i, p, EventKind::Stop, v, v - vt);
                            }
                            v -= vt;
                        }
                    }
                    Friction::None | Friction::Linear { .. } => {}
                }
            }
            if x != sys.x[i] || v != sys.v[i] {
                sys.x[i] = x;
                sys.v[i] = v;
                changed = true;
            }
        }
        if changed {
            sys.touch();
        }
    }
}

impl<I: Integrator> Integrator for Colliding<I> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn order(&self) -> u32 {
        self.inner.order()
    }

    /// Advance by exactly `dt`, handling every collision on the way. On a
    /// system without planes, this is the inner integrator's step.
    fn step(&mut self, sys: &mut ParticleSystem, dt: f64) -> Result<(), SimError> {
        check_dt(dt)?;
        match sys.colliders.as_deref() {
            Some(set) if !set.planes.is_empty() => {
                self.planes.clear();
                self.planes.extend_from_slice(&set.planes);
                self.settings = set.settings;
            }
            _ => return self.inner.step(sys, dt),
        }
        self.log.events.clear();
        let t_start = sys.t;
        self.y0.resize(sys.dims(), 0.0);
        self.start_saved = false;
        let result = self.step_with_planes(sys, t_start, dt);
        if result.is_err() {
            clear_sliding(sys);
            // Keep the state the step started from: the inner integrator
            // kept the start of the failed sub-step, which is mid-step
            // after an event.
            if self.start_saved {
                sys.t = t_start;
                sys.set_state(&self.y_start)?;
            }
            self.log.events.clear();
        }
        result
    }

    /// The inner integrator's memory: the collision pass itself carries
    /// nothing from one step to the next.
    fn save(&self, sys: &ParticleSystem) -> Vec<f64> {
        self.inner.save(sys)
    }

    fn restore(&mut self, sys: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        self.inner.restore(sys, saved)
    }
}

/// Forget the sliding directions of the step.
fn clear_sliding(sys: &mut ParticleSystem) {
    if let Some(set) = sys.colliders.as_deref_mut() {
        set.slip.clear();
    }
}

/// The tangential part `vₜ = v − (N·v)N` of `v` on `plane`.
#[inline]
fn tangential(plane: &PlaneCollider, v: &Vec3) -> Vec3 {
    let n = plane.normal();
    v - n * n.dot(v)
}
