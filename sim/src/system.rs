//! The particle system and its two views (reference §3).
//!
//! Inside, a structure of arrays: mass `mᵢ` and inverse mass `1/mᵢ` (0 for
//! controlled particles, which the solver must not move), position `xᵢ`,
//! velocity `vᵢ`, force accumulator `fᵢ`, the clock `t`, the force objects
//! grouped by type and the controllers.
//!
//! Outside, one point of phase space, `y = [x₁, v₁, x₂, v₂, …]` (6 numbers per
//! particle, the reference's layout), with derivative
//!
//! ```text
//! ẏ = [v₁, f₁/m₁, v₂, f₂/m₂, …]
//! ```
//!
//! and, for a controlled particle, `[v_c(t), a_c(t)]` from its controller.
//!
//! Every evaluation first sets controlled particles from their controllers,
//! zeroes the accumulators, lets every force group add its forces, and checks
//! that the result is finite; a non-finite force is refused with
//! [`SimError::SingularForce`] naming the force. Every step ends in
//! [`ParticleSystem::commit_state`] (or the structured equivalent), which
//! refuses a non-finite state and keeps the last finite one.

use crate::control::{Controller, Kinematics};
use crate::energy::Energy;
use crate::error::{self, SimError};
use crate::force::{Force, ForceContext, ForceHandle, ForceSet, JacobianSink, Stiffness};
use crate::layout::{all_finite, flat, PageVec};
use crate::parallel::{self, Executor, Par, Threads};
use crate::Vec3;
use std::ops::Range;

/// Systems with fewer particles evaluate their forces on the calling
/// thread whatever the [`Threads`] setting: the work would not pay for
/// waking other threads (the result is the same either way).
pub const PARALLEL_MIN_PARTICLES: usize = 2048;

/// A system of particles, its force objects and controllers.
#[derive(Clone, Debug, Default)]
pub struct ParticleSystem {
    pub(crate) mass: Vec<f64>,
    pub(crate) inv_mass: Vec<f64>,
    pub(crate) x: PageVec,
    pub(crate) v: PageVec,
    pub(crate) f: PageVec,
    pub(crate) t: f64,
    forces: ForceSet,
    controls: Vec<(usize, Box<dyn Controller>)>,
    controlled: Vec<bool>,
    /// Stage buffers: positions and velocities of a trial state, and the
    /// back buffers of structured integrators.
    pub(crate) sx: PageVec,
    pub(crate) sv: PageVec,
    evaluations: u64,
    revision: u64,
    /// Plane colliders (collide/). `None` for a scene without planes, so
    /// that it runs no contact code: one branch per force evaluation.
    pub(crate) colliders: Option<Box<crate::collide::ColliderSet>>,
    /// The threads force evaluations may use (parallel.rs), and the pool of
    /// [`Threads::Count`].
    threads: Threads,
    executor: Executor,
    /// The parts of the last [`forces_then`](Self::forces_then) (scratch).
    parts: Vec<Range<usize>>,
}

impl ParticleSystem {
    /// An empty system at `t = 0`.
    pub fn new() -> Self {
        Self::default()
    }

    // ----- structured view: particles ------------------------------------

    /// Add a particle of mass `mass` (kg) at `x` (m) moving with `v` (m/s);
    /// returns its index.
    pub fn add_particle(&mut self, mass: f64, x: Vec3, v: Vec3) -> Result<usize, SimError> {
        let index = self.len();
        check_mass(index, mass)?;
        check_state(index, "position", &x)?;
        check_state(index, "velocity", &v)?;
        self.mass.push(mass);
        self.inv_mass.push(1.0 / mass);
        self.x.push(x);
        self.v.push(v);
        self.f.push(Vec3::zeros());
        self.sx.push(x);
        self.sv.push(v);
        self.controlled.push(false);
        self.touch();
        Ok(index)
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.mass.len()
    }

    /// True when the system has no particle.
    pub fn is_empty(&self) -> bool {
        self.mass.is_empty()
    }

    /// The simulation clock (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Set the clock (s); controlled particles move to their place at `t`.
    pub fn set_time(&mut self, t: f64) -> Result<(), SimError> {
        error::check_finite("system", "time", t)?;
        self.t = t;
        self.apply_controls_committed();
        self.touch();
        Ok(())
    }

    /// Masses (kg).
    pub fn masses(&self) -> &[f64] {
        &self.mass
    }

    /// Inverse masses (1/kg), 0 for controlled particles.
    pub fn inverse_masses(&self) -> &[f64] {
        &self.inv_mass
    }

    /// Positions (m).
    pub fn positions(&self) -> &[Vec3] {
        &self.x
    }

    /// Velocities (m/s).
    pub fn velocities(&self) -> &[Vec3] {
        &self.v
    }

    /// The force accumulators (N) of the last evaluation at the committed
    /// state ([`compute_forces`](Self::compute_forces) or
    /// [`derivative`](Self::derivative)).
    pub fn force_accumulators(&self) -> &[Vec3] {
        &self.f
    }

    /// Set particle `i`'s mass (kg).
    pub fn set_mass(&mut self, i: usize, mass: f64) -> Result<(), SimError> {
        self.check_index("set_mass", i)?;
        check_mass(i, mass)?;
        self.mass[i] = mass;
        if !self.controlled[i] {
            self.inv_mass[i] = 1.0 / mass;
        }
        self.touch();
        Ok(())
    }

    /// Move particle `i` to `x` (m). For interaction prefer a
    /// [`MouseSpring`](crate::MouseSpring): the notes warn that setting
    /// positions directly is unstable.
    pub fn set_position(&mut self, i: usize, x: Vec3) -> Result<(), SimError> {
        self.check_index("set_position", i)?;
        check_state(i, "position", &x)?;
        self.x[i] = x;
        self.touch();
        Ok(())
    }

    /// Set particle `i`'s velocity (m/s).
    pub fn set_velocity(&mut self, i: usize, v: Vec3) -> Result<(), SimError> {
        self.check_index("set_velocity", i)?;
        check_state(i, "velocity", &v)?;
        self.v[i] = v;
        self.touch();
        Ok(())
    }

    // ----- controlled particles -----------------------------------------

    /// Put particle `i` under `controller`. The particle moves to the
    /// controller's place at the current time. A particle has at most one
    /// controller: one already controlled is refused with
    /// [`SimError::AlreadyControlled`] ([`release`](Self::release) it first).
    pub fn control(&mut self, i: usize, controller: impl Controller) -> Result<(), SimError> {
        self.check_index(controller.kind(), i)?;
        if let Some((_, existing)) = self.controls.iter().find(|(p, _)| *p == i) {
            return Err(SimError::AlreadyControlled {
                particle: i,
                existing: existing.kind(),
                controller: controller.kind(),
            });
        }
        controller.validate()?;
        let k = controller.at(self.t);
        for (q, name) in [(&k.x, "position"), (&k.v, "velocity")] {
            check_state(i, name, q)?;
        }
        self.release(i);
        self.controls.push((i, Box::new(controller)));
        self.controlled[i] = true;
        self.inv_mass[i] = 0.0;
        self.x[i] = k.x;
        self.v[i] = k.v;
        self.touch();
        Ok(())
    }

    /// Fix particle `i` where it is now (an anchor).
    pub fn fix(&mut self, i: usize) -> Result<(), SimError> {
        self.check_index("fixed", i)?;
        self.control(i, crate::control::Fixed::new(self.x[i]))
    }

    /// Free particle `i` from its controller, if any; it keeps its current
    /// position and velocity. Returns whether it was controlled.
    pub fn release(&mut self, i: usize) -> bool {
        let before = self.controls.len();
        self.controls.retain(|(p, _)| *p != i);
        if let Some(c) = self.controlled.get_mut(i) {
            *c = false;
            self.inv_mass[i] = 1.0 / self.mass[i];
        }
        self.touch();
        before != self.controls.len()
    }

    /// Whether particle `i` is controlled (never integrated).
    pub fn is_controlled(&self, i: usize) -> bool {
        self.controlled.get(i).copied().unwrap_or(false)
    }

    /// The controlled particles and their controllers.
    pub fn controls(&self) -> impl Iterator<Item = (usize, &dyn Controller)> {
        self.controls.iter().map(|(i, c)| (*i, c.as_ref()))
    }

    fn apply_controls_committed(&mut self) {
        for (i, c) in &self.controls {
            let k = c.at(self.t);
            self.x[*i] = k.x;
            self.v[*i] = k.v;
        }
    }

    // ----- forces ---------------------------------------------------------

    /// Add a force object, after checking its parameters and particle
    /// indices. The handle finds it again.
    pub fn add_force<F: Force>(&mut self, force: F) -> Result<ForceHandle<F>, SimError> {
        self.check_force(&force)?;
        self.touch();
        Ok(self.forces.push(force))
    }

    /// The force behind `handle`.
    pub fn force<F: Force>(&self, handle: ForceHandle<F>) -> Option<&F> {
        self.forces.get(handle)
    }

    /// Change the force behind `handle` (for example move a mouse spring's
    /// target). The change is validated; an invalid change is undone and
    /// its error returned.
    pub fn update_force<F: Force>(
        &mut self,
        handle: ForceHandle<F>,
        change: impl FnOnce(&mut F),
    ) -> Result<(), SimError> {
        let before = self
            .forces
            .get(handle)
            .ok_or(SimError::ParticleOutOfRange {
                owner: "force handle",
                index: 0,
                len: 0,
            })?
            .clone();
        let mut after = before.clone();
        change(&mut after);
        self.check_force(&after)?;
        if let Some(slot) = self.forces.get_mut(handle) {
            *slot = after;
        }
        self.touch();
        Ok(())
    }

    /// All force objects, grouped by type.
    pub fn forces(&self) -> &ForceSet {
        &self.forces
    }

    fn check_force<F: Force>(&self, force: &F) -> Result<(), SimError> {
        let particles = force.particles();
        for &i in particles {
            self.check_index(force.kind(), i)?;
        }
        force.validate()?;
        match repeated(particles) {
            Some(particle) => Err(SimError::RepeatedParticle {
                force: force.kind(),
                particle,
            }),
            None => Ok(()),
        }
    }

    fn check_index(&self, owner: &'static str, i: usize) -> Result<(), SimError> {
        if i < self.len() {
            Ok(())
        } else {
            Err(SimError::ParticleOutOfRange {
                owner,
                index: i,
                len: self.len(),
            })
        }
    }

    // ----- evaluation -----------------------------------------------------

    /// Choose the threads force evaluations use (default
    /// [`Threads::Current`]: the caller's rayon pool, all cores unless the
    /// caller installed a smaller pool). The forces, and so every state,
    /// are bit-identical whatever the setting (see [`crate::parallel`]);
    /// systems below [`PARALLEL_MIN_PARTICLES`] particles always evaluate
    /// on the calling thread. `Threads::Count(0)` is refused.
    pub fn set_threads(&mut self, threads: Threads) -> Result<(), SimError> {
        threads.validate("particle system")?;
        self.threads = threads;
        Ok(())
    }

    /// The thread setting of force evaluations.
    pub fn threads(&self) -> Threads {
        self.threads
    }

    /// The shares of the particles the threads got in the last fused step
    /// (semi-implicit Euler on gravity, drag and a grid of springs), the
    /// calling thread's first; empty before one. They follow the speeds
    /// the threads showed on earlier steps ([`Executor::shares`]), so
    /// shares far from even mean cores running at different speeds (on a
    /// virtual machine, a busy neighbour on one physical core): a reason
    /// for a speed-up below the thread count that no schedule can remove.
    pub fn thread_shares(&self) -> &[f64] {
        self.executor.last_shares()
    }

    /// Run `job(self, par)` under the system's thread setting (one entry
    /// into the thread pool for the whole job, for example a whole
    /// integrator step), with [`parallel::current`] returning `par` inside.
    /// Force evaluations inside run on the same pool.
    pub(crate) fn with_threads<R: Send>(
        &mut self,
        job: impl FnOnce(&mut Self, Par) -> R + Send,
    ) -> R {
        self.executor.prepare(self.threads);
        let mut executor = self.executor.clone();
        let (threads, len) = (self.threads, self.len());
        executor.run(threads, len, PARALLEL_MIN_PARTICLES, |par| {
            parallel::scoped(par, || job(self, par))
        })
    }

    /// Run `job(par)` under the system's thread setting, with
    /// [`parallel::current`] returning `par` inside it, so that force
    /// groups and integrator passes may split their work.
    pub(crate) fn run_parallel<R: Send>(
        threads: Threads,
        executor: &mut Executor,
        len: usize,
        job: impl FnOnce(Par) -> R + Send,
    ) -> R {
        executor.run(threads, len, PARALLEL_MIN_PARTICLES, |par| {
            parallel::scoped(par, || job(par))
        })
    }

    /// Number of force evaluations since creation (or the last
    /// [`reset_evaluations`](Self::reset_evaluations)): the "work" of
    /// work-precision reports.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// Reset the evaluation counter to zero.
    pub fn reset_evaluations(&mut self) {
        self.evaluations = 0;
    }

    /// A counter that changes whenever the system is changed from outside
    /// an integrator step or a step is committed. Integrators that cache
    /// an evaluation across steps (FSAL) compare it to know the cache holds.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    pub(crate) fn touch(&mut self) {
        self.revision = self.revision.wrapping_add(1);
    }

    /// Compute the forces at the committed state into the accumulators
    /// (controlled particles first set from their controllers).
    pub fn compute_forces(&mut self) -> Result<(), SimError> {
        self.compute_forces_checked(true)
    }

    /// [`compute_forces`](Self::compute_forces), with the check that every
    /// free particle's force is finite (and the zeroing of non-finite forces
    /// on controlled particles) left to the caller when `check` is false.
    ///
    /// For integrators whose update detects a non-finite result anyway
    /// (semi-implicit Euler): they call [`check_forces`](Self::check_forces)
    /// only when it does, which saves a pass over the forces per step.
    pub(crate) fn compute_forces_checked(&mut self, check: bool) -> Result<(), SimError> {
        self.apply_controls_committed();
        self.evaluations += 1;
        // Contact forces are computed from the other forces: those must
        // have been checked first.
        let check = check || self.colliders.is_some();
        let ctx = ForceContext {
            x: &self.x,
            v: &self.v,
            mass: &self.mass,
            t: self.t,
        };
        let (forces, f, controlled) = (&mut self.forces, &mut self.f, &self.controlled);
        Self::run_parallel(self.threads, &mut self.executor, ctx.x.len(), |par| {
            forces.apply(par, &ctx, f);
            if check {
                check_forces(forces, &ctx, f, controlled)
            } else {
                Ok(())
            }
        })?;
        // Resting-contact and friction forces of plane colliders, after all
        // other forces (collide/contact.rs); skipped without planes.
        if let Some(c) = &self.colliders {
            c.add_contact_forces(&self.x, &self.v, &self.inv_mass, &mut self.f);
        }
        Ok(())
    }

    /// Evaluate the forces at the committed state part by part and, as soon
    /// as particles have all their forces (a block at a time, a slab or so
    /// behind the spring kernel), run `then` on them,
    /// `then([x, v, f], w, [sx, sv])` with their positions,
    /// velocities, forces and inverse masses and their stage buffers
    /// (written by `then`): the update of an integrator fused with the
    /// evaluation, so that a large system passes through the cache once per
    /// step. Under the system's thread setting the parts run on different
    /// threads ([`Executor::run_parts`]: from outside a rayon pool on the
    /// executor's hot team, with no thread wake-up per step); the forces,
    /// and so the stage buffers, are the same bits either way, and the same
    /// as [`compute_forces`](Self::compute_forces) followed by `then` over
    /// all particles.
    ///
    /// Returns whether `then` returned true on every part, or `None` (and
    /// nothing done) when the forces cannot be split so
    /// ([`ForceSet::parts`]: gravity, drag and a grid of springs can) or the
    /// system has colliders. Like `compute_forces_checked(false)`, the
    /// forces are not checked: see [`check_forces`](Self::check_forces).
    pub(crate) fn forces_then(
        &mut self,
        then: &(impl Fn([&[Vec3]; 3], &[f64], [&mut [Vec3]; 2]) -> bool + Sync),
    ) -> Option<bool> {
        if self.colliders.is_some() {
            return None;
        }
        let n = self.len();
        let shares = self
            .executor
            .shares(self.threads, n, PARALLEL_MIN_PARTICLES);
        self.parts.clear();
        self.parts.extend_from_slice(self.forces.parts(n, shares)?);
        // The parts cover the particles in order: the ranges lent out below
        // are disjoint.
        let mut end = 0;
        for r in &self.parts {
            assert!(r.start == end && r.end >= r.start, "parts out of order");
            end = r.end;
        }
        assert!(end == n, "parts do not cover the particles");
        self.apply_controls_committed();
        self.evaluations += 1;
        let ParticleSystem {
            mass,
            inv_mass,
            x,
            v,
            f,
            t,
            forces,
            sx,
            sv,
            threads,
            executor,
            parts,
            ..
        } = self;
        let ctx = ForceContext { x, v, mass, t: *t };
        let out = [f, sx, sv].map(|o| parallel::Disjoint::new(&mut o[..]));
        let ok = std::sync::atomic::AtomicBool::new(true);
        let job = |k: usize| {
            let r = parts[k].clone();
            // SAFETY: part k runs once, and the parts are disjoint (checked
            // above).
            let [f, sx, sv] = [0, 1, 2].map(|o| unsafe { out[o].range(r.clone()) });
            let (x, v, w) = (&ctx.x[r.clone()], &ctx.v[r.clone()], &inv_mass[r.clone()]);
            let mut fine = true;
            forces.apply_part(k, r, &ctx, f, &mut |s, f| {
                let (x, v, w) = (&x[s.clone()], &v[s.clone()], &w[s.clone()]);
                fine &= then([x, v, f], w, [&mut sx[s.clone()], &mut sv[s]]);
            });
            if !fine {
                ok.store(false, std::sync::atomic::Ordering::Relaxed);
            }
            parts[k].len()
        };
        executor.run_parts(*threads, n, PARALLEL_MIN_PARTICLES, parts.len(), &job);
        Some(ok.into_inner())
    }

    /// The check [`compute_forces_checked`](Self::compute_forces_checked)
    /// skips when told to, on the accumulated forces at the committed
    /// state: forces on controlled particles that are not finite are
    /// zeroed; a non-finite force on a free particle is an error naming the
    /// force responsible.
    pub(crate) fn check_forces(&mut self) -> Result<(), SimError> {
        let ctx = ForceContext {
            x: &self.x,
            v: &self.v,
            mass: &self.mass,
            t: self.t,
        };
        check_forces(&self.forces, &ctx, &mut self.f, &self.controlled)
    }

    /// Compute the forces at a trial state (`x`, `v` in the stage buffers,
    /// time `t`) into `f`. Controlled particles are set from their
    /// controllers first.
    pub(crate) fn compute_stage_forces(&mut self, t: f64, f: &mut [Vec3]) -> Result<(), SimError> {
        for (i, c) in &self.controls {
            let k = c.at(t);
            self.sx[*i] = k.x;
            self.sv[*i] = k.v;
        }
        self.evaluations += 1;
        let ctx = ForceContext {
            x: &self.sx,
            v: &self.sv,
            mass: &self.mass,
            t,
        };
        let (forces, controlled) = (&mut self.forces, &self.controlled);
        Self::run_parallel(self.threads, &mut self.executor, ctx.x.len(), |par| {
            evaluate(par, forces, &ctx, f, controlled)
        })?;
        // Resting-contact and friction forces, as in `compute_forces`.
        if let Some(c) = &self.colliders {
            c.add_contact_forces(&self.sx, &self.sv, &self.inv_mass, f);
        }
        Ok(())
    }

    /// Add every force's Jacobian blocks `∂fᵢ/∂xⱼ`, `∂fᵢ/∂vⱼ` at the
    /// committed state into `sink`.
    pub fn add_force_jacobians(&self, mode: Stiffness, sink: &mut dyn JacobianSink) {
        let ctx = ForceContext {
            x: &self.x,
            v: &self.v,
            mass: &self.mass,
            t: self.t,
        };
        self.forces.add_jacobians(&ctx, mode, sink);
    }

    /// The prescribed motion of every controlled particle at time `t`.
    pub fn controlled_at(&self, t: f64) -> impl Iterator<Item = (usize, Kinematics)> + '_ {
        self.controls.iter().map(move |(i, c)| (*i, c.at(t)))
    }

    // ----- phase-space view ------------------------------------------------

    /// Length of the phase-space state: 6 per particle.
    pub fn dims(&self) -> usize {
        6 * self.len()
    }

    /// Gather the state `[x₁, v₁, x₂, v₂, …]` into `dst` (length [`dims`](Self::dims)).
    pub fn get_state(&self, dst: &mut [f64]) -> Result<(), SimError> {
        self.check_len(dst.len())?;
        for ((chunk, x), v) in dst.chunks_exact_mut(6).zip(&self.x).zip(&self.v) {
            chunk[..3].copy_from_slice(x.as_slice());
            chunk[3..].copy_from_slice(v.as_slice());
        }
        Ok(())
    }

    /// Scatter the state `src` into the particles. A non-finite entry is
    /// refused (naming the particle) and nothing is changed. Controlled
    /// particles keep their prescribed motion.
    pub fn set_state(&mut self, src: &[f64]) -> Result<(), SimError> {
        self.check_len(src.len())?;
        for (i, chunk) in src.chunks_exact(6).enumerate() {
            check_state(i, "position", &Vec3::new(chunk[0], chunk[1], chunk[2]))?;
            check_state(i, "velocity", &Vec3::new(chunk[3], chunk[4], chunk[5]))?;
        }
        scatter(src, &mut self.x, &mut self.v);
        self.apply_controls_committed();
        self.touch();
        Ok(())
    }

    /// The derivative `ẏ` at the committed state and clock, into `dst`.
    pub fn derivative(&mut self, dst: &mut [f64]) -> Result<(), SimError> {
        self.check_len(dst.len())?;
        self.compute_forces()?;
        let t = self.t;
        write_derivative(dst, &self.v, &self.f, &self.inv_mass);
        for (i, c) in &self.controls {
            dst[6 * i + 3..6 * i + 6].copy_from_slice(c.at(t).a.as_slice());
        }
        Ok(())
    }

    /// The derivative `ẏ` at a trial state `y` and time `t`, into `dst`,
    /// without touching the committed state. This is what generic solvers
    /// call for their stages.
    pub fn derivative_at(&mut self, t: f64, y: &[f64], dst: &mut [f64]) -> Result<(), SimError> {
        self.check_len(y.len())?;
        self.check_len(dst.len())?;
        // The copies in and out are split over the threads of the
        // evaluation (inside an integrator's step): maps, the same bits.
        let par = flat_par(y.len());
        parallel::for_chunks(
            par,
            [&mut self.sx[..], &mut self.sv[..]],
            FLAT_BLOCK / 6,
            &|base, [x, v]| {
                scatter(&y[6 * base..6 * (base + x.len())], x, v);
            },
        );
        let mut f = std::mem::take(&mut self.f);
        let result = self.compute_stage_forces(t, &mut f);
        if result.is_ok() {
            let (sv, w) = (&self.sv, &self.inv_mass);
            parallel::for_chunks(par, [dst], FLAT_BLOCK, &|base, [dst]| {
                let r = base / 6..(base + dst.len()) / 6;
                write_derivative(dst, &sv[r.clone()], &f[r.clone()], &w[r]);
            });
            for (i, c) in &self.controls {
                dst[6 * i + 3..6 * i + 6].copy_from_slice(c.at(t).a.as_slice());
            }
        }
        self.f = f;
        result
    }

    /// Commit the state `y` reached at time `t` by `integrator`. A
    /// non-finite entry refuses the step with
    /// [`SimError::NonFiniteStep`] (naming the first such particle and the
    /// time at the start of the step) and keeps the previous state.
    pub fn commit_state(
        &mut self,
        y: &[f64],
        t: f64,
        integrator: &'static str,
    ) -> Result<(), SimError> {
        self.check_len(y.len())?;
        // Split over the threads of an integrator's step (see
        // `derivative_at`); the first non-finite particle is looked for
        // only when there is one.
        let par = flat_par(y.len());
        let finite = parallel::all_chunks(par, y.len(), FLAT_BLOCK, &|r| all_finite(&y[r]));
        let bad = if finite {
            None
        } else {
            y.chunks_exact(6)
                .position(|c| c.iter().any(|e| !e.is_finite()))
        };
        if let Some(i) = bad {
            return Err(SimError::NonFiniteStep {
                integrator,
                time: self.t,
                particle: i,
            });
        }
        if !t.is_finite() {
            return Err(SimError::InvalidStep { dt: t - self.t });
        }
        parallel::for_chunks(
            par,
            [&mut self.x[..], &mut self.v[..]],
            FLAT_BLOCK / 6,
            &|base, [x, v]| {
                scatter(&y[6 * base..6 * (base + x.len())], x, v);
            },
        );
        self.t = t;
        self.apply_controls_committed();
        self.touch();
        Ok(())
    }

    /// Commit the new positions and velocities a structured integrator wrote
    /// into the stage buffers, reached at time `t`; refused like
    /// [`commit_state`](Self::commit_state) when not finite.
    pub(crate) fn commit_stage(
        &mut self,
        t: f64,
        integrator: &'static str,
    ) -> Result<(), SimError> {
        let finite = all_finite(flat(&self.sx)) && all_finite(flat(&self.sv));
        self.commit_stage_checked(t, integrator, finite)
    }

    /// [`commit_stage`](Self::commit_stage) for an integrator that checked
    /// while writing the stage buffers whether they are all finite (a
    /// pass fewer); `finite = false` finds the first bad particle.
    pub(crate) fn commit_stage_checked(
        &mut self,
        t: f64,
        integrator: &'static str,
        finite: bool,
    ) -> Result<(), SimError> {
        let bad = if finite {
            None
        } else {
            self.sx.iter().zip(&self.sv).position(|(x, v)| {
                !(x.iter().all(|e| e.is_finite()) && v.iter().all(|e| e.is_finite()))
            })
        };
        if let Some(particle) = bad {
            return Err(SimError::NonFiniteStep {
                integrator,
                time: self.t,
                particle,
            });
        }
        std::mem::swap(&mut self.x, &mut self.sx);
        std::mem::swap(&mut self.v, &mut self.sv);
        self.t = t;
        self.apply_controls_committed();
        self.touch();
        Ok(())
    }

    fn check_len(&self, len: usize) -> Result<(), SimError> {
        if len == self.dims() {
            Ok(())
        } else {
            Err(SimError::StateLength {
                expected: self.dims(),
                found: len,
            })
        }
    }

    // ----- energy -----------------------------------------------------------

    /// Kinetic, gravitational and elastic energy at the committed state.
    pub fn energy(&self) -> Energy {
        let kinetic = self
            .mass
            .iter()
            .zip(&self.v)
            .map(|(m, v)| 0.5 * m * v.norm_squared())
            .sum();
        let ctx = ForceContext {
            x: &self.x,
            v: &self.v,
            mass: &self.mass,
            t: self.t,
        };
        let p = self.forces.potential(&ctx);
        Energy {
            kinetic,
            gravitational: p.gravitational,
            elastic: p.elastic,
        }
    }

    /// Total linear momentum `Σ mᵢ vᵢ` (kg·m/s).
    pub fn momentum(&self) -> Vec3 {
        self.mass
            .iter()
            .zip(&self.v)
            .fold(Vec3::zeros(), |acc, (m, v)| acc + v * *m)
    }
}

/// Refuse a mass that is not positive and finite, or whose inverse is not
/// finite (below [`MIN_MASS`](crate::MIN_MASS): the smaller subnormals).
fn check_mass(particle: usize, mass: f64) -> Result<(), SimError> {
    if mass.is_finite() && mass > 0.0 && (1.0 / mass).is_finite() {
        Ok(())
    } else {
        Err(SimError::InvalidMass { particle, mass })
    }
}

/// The first particle listed twice in `particles`, if any (the smallest
/// such index for long lists).
fn repeated(particles: &[usize]) -> Option<usize> {
    if particles.len() <= 16 {
        particles
            .iter()
            .enumerate()
            .find(|(k, p)| particles[..*k].contains(p))
            .map(|(_, p)| *p)
    } else {
        let mut sorted = particles.to_vec();
        sorted.sort_unstable();
        sorted.windows(2).find(|w| w[0] == w[1]).map(|w| w[0])
    }
}

fn check_state(particle: usize, quantity: &'static str, q: &Vec3) -> Result<(), SimError> {
    if q.iter().all(|e| e.is_finite()) {
        Ok(())
    } else {
        Err(SimError::NonFiniteState {
            particle,
            quantity,
            value: [q.x, q.y, q.z],
        })
    }
}

/// Numbers per block of the passes over the flat state split over threads
/// (1,024 particles).
pub(crate) const FLAT_BLOCK: usize = 6 * 1024;

/// The threads a pass over `len` numbers of the flat state may use: those
/// of the evaluation it runs beside (inside an integrator's step), for a
/// system large enough to be split. Element-wise passes give the same bits
/// either way.
pub(crate) fn flat_par(len: usize) -> Par {
    parallel::current().at_least(len, 6 * PARALLEL_MIN_PARTICLES)
}

fn scatter(y: &[f64], x: &mut [Vec3], v: &mut [Vec3]) {
    for ((chunk, xi), vi) in y.chunks_exact(6).zip(x.iter_mut()).zip(v.iter_mut()) {
        *xi = Vec3::new(chunk[0], chunk[1], chunk[2]);
        *vi = Vec3::new(chunk[3], chunk[4], chunk[5]);
    }
}

fn write_derivative(dst: &mut [f64], v: &[Vec3], f: &[Vec3], inv_mass: &[f64]) {
    for (((chunk, vi), fi), w) in dst.chunks_exact_mut(6).zip(v).zip(f).zip(inv_mass) {
        chunk[0] = vi.x;
        chunk[1] = vi.y;
        chunk[2] = vi.z;
        chunk[3] = fi.x * w;
        chunk[4] = fi.y * w;
        chunk[5] = fi.z * w;
    }
}

/// Zero the accumulators, add every force group, check the result.
fn evaluate(
    par: Par,
    forces: &mut ForceSet,
    ctx: &ForceContext,
    f: &mut [Vec3],
    controlled: &[bool],
) -> Result<(), SimError> {
    forces.apply(par, ctx, f);
    check_forces(forces, ctx, f, controlled)
}

/// Check the accumulated forces are finite on every free particle; forces on
/// controlled particles are thrown away (zeroed). On failure, find the force
/// responsible.
fn check_forces(
    forces: &ForceSet,
    ctx: &ForceContext,
    f: &mut [Vec3],
    controlled: &[bool],
) -> Result<(), SimError> {
    if all_finite(flat(f)) {
        return Ok(());
    }
    let mut bad_free = false;
    for (fi, &c) in f.iter_mut().zip(controlled) {
        if !fi.iter().all(|e| e.is_finite()) {
            if c {
                *fi = Vec3::zeros();
            } else {
                bad_free = true;
            }
        }
    }
    if !bad_free {
        return Ok(());
    }
    let culprit = forces.find_culprit(ctx);
    Err(match culprit {
        Some(crate::force::Culprit {
            kind,
            detail:
                crate::Singularity::Crowded {
                    tests,
                    budget,
                    occupancy,
                    cutoff,
                },
            ..
        }) => SimError::CrowdedGrid {
            force: kind,
            tests,
            budget,
            occupancy,
            cutoff,
            time: ctx.t,
        },
        Some(c) => SimError::SingularForce {
            force: c.kind,
            particles: c.particles,
            time: ctx.t,
            detail: c.detail,
        },
        None => SimError::SingularForce {
            force: "unknown",
            particles: Vec::new(),
            time: ctx.t,
            detail: crate::Singularity::Unknown,
        },
    })
}
