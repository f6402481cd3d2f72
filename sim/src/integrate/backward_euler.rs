//! Backward (implicit) Euler in the form of Baraff & Witkin (1998, §4–5),
//! and the linearly implicit θ-method it shares with implicit midpoint.
//!
//! # Theory
//!
//! With `M` the mass matrix, `f(x, v, t)` the forces, `K = ∂f/∂x` and
//! `D = ∂f/∂v` their Jacobians (every force's
//! [`add_jacobians`](crate::force::Force::add_jacobians); forces without
//! one contribute zero), one step of size `h` of the θ-method is
//!
//! ```text
//! M Δv = h f(x₀ + θh (v₀ + θ Δv),  v₀ + θ Δv,  t₀ + θh)
//! v₁ = v₀ + Δv,   x₁ = x₀ + h (v₀ + θ Δv)
//! ```
//!
//! θ = 1 is backward Euler (`x₁ = x₀ + h v₁`, forces at the end of the
//! step); θ = ½ is implicit midpoint (forces at the midpoint). Linearising
//! `f` about `(x₀, v₀)` at `τ = t₀ + θh` gives one linear system,
//!
//! ```text
//! (M − θh D − θ²h² K) Δv = h ( f₀ + θh K v₀ )          f₀ = f(x₀, v₀, τ)
//! ```
//!
//! which for θ = 1 is Baraff & Witkin's eq. (18) (DESIGN.md's "one Newton
//! step"). This is the default: exact for linear forces, and the standard
//! compromise for stiff springs. On request, further Newton iterations
//! solve the nonlinear equations to a tolerance: with the residual
//! `g(Δv) = h f(x_θ, v_θ, τ) − M Δv` at the current iterate,
//!
//! ```text
//! (M − θh D − θ²h² K) δ = g(Δv),   Δv ← Δv + δ,   until |δ|_M ≤ tol |Δv|_M
//! ```
//!
//! with `K`, `D` taken at the first linearisation point (a chord Newton
//! method) or refreshed at every iterate (full Newton).
//!
//! **Controlled particles** (fixed anchors, motors) are constraints of the
//! solve, as in Baraff & Witkin §5.3: their rows are filtered out
//! ([`Filter`], `S = 0`), their velocity change is the prescribed
//! `Δv_c = v_c(t₀ + h) − v_c(t₀)`, and the forces are linearised with them
//! already at their prescribed state at `τ`, so their columns add nothing
//! (their deviation from the linearisation point is zero). No huge masses.
//!
//! **Indefinite stiffness.** By default the Jacobians come in
//! [`Stiffness::Definite`] form (negative semi-definite, symmetric), so the
//! matrix is symmetric positive definite: the sparse `L D Lᵀ` factorisation
//! or conjugate gradients apply (the [`Solver`] picks by cost: the direct
//! solve on stiff chains and cloths, where CG needs ~n iterations). The
//! exact Jacobians ([`Stiffness::Exact`]) keep the compressed springs'
//! geometric terms and the non-symmetric damping terms; they need the
//! non-symmetric `L D U` factorisation or BiCGSTAB ([`ImplicitSettings::exact`]). The approximation changes the linear
//! system only, never the equations the Newton iteration converges to:
//! backward Euler stays first order either way, and one linearised step of
//! implicit midpoint is second order only with the exact Jacobian (its local
//! error contains `h²/2 (K − K̃) v`), while Newton iterated to convergence
//! restores second order with either (measured in `tests/implicit_order.rs`).
//!
//! # Order and stability
//!
//! Backward Euler: order 1, L-stable (`R(z) = 1/(1 − z)`, `|R| < 1` on the
//! whole imaginary axis and `R → 0` as `|z| → ∞`): undamped oscillations
//! of any frequency decay, the stiffest fastest; energy decreases at every
//! step of a linear conservative system (`|(I − hA)⁻¹| ≤ 1` in the energy
//! norm). Cost per step: one force evaluation, one Jacobian assembly and
//! one sparse solve (plus one of each per Newton iteration).

use super::{check_dt, Integrator};
use crate::force::{ForceContext, Stiffness};
use crate::linalg::{BlockSparse, Filter, JacobianAssembly, Method, Projection, Solver};
use crate::linalg::{SolveStats, SolverSettings, SolverWork};
use crate::{ParticleSystem, SimError, Vec3};

/// Newton iterations beyond the first linearised step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewtonSettings {
    /// Further iterations allowed after the linearised step; 0 (the
    /// default) takes the linearised step alone. A step that has not
    /// converged after this many fails with [`SimError::NewtonDivergence`].
    pub max_iterations: usize,
    /// Converged when `|δ|_M ≤ tolerance · |Δv|_M` (mass-weighted norms).
    /// Default `1e-10`.
    pub tolerance: f64,
    /// Re-assemble the Jacobians at every iterate (full Newton) instead of
    /// keeping the first ones (chord Newton). Default false.
    pub refresh_jacobian: bool,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self {
            max_iterations: 0,
            tolerance: 1e-10,
            refresh_jacobian: false,
        }
    }
}

/// Settings of the implicit integrators.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ImplicitSettings {
    /// How forces linearise their stiffness. Default [`Stiffness::Definite`].
    pub stiffness: Stiffness,
    /// The linear solver: direct, iterative or chosen by cost
    /// ([`Strategy`](crate::linalg::Strategy), default automatic), the
    /// Krylov method, tolerance and iteration cap, the ordering.
    pub solver: SolverSettings,
    /// Newton iterations beyond the linearised step.
    pub newton: NewtonSettings,
    /// Start each solve from the previous step's `Δv` (default true: a
    /// smooth motion changes `Δv` little, and CG needs fewer iterations).
    pub warm_start: bool,
}

impl ImplicitSettings {
    /// The defaults: definite stiffness, the automatically chosen direct or
    /// CG solve to `1e-10`, one linearised step, warm start.
    pub fn new() -> Self {
        Self {
            warm_start: true,
            ..Self::default()
        }
    }

    /// Exact Jacobians, solved by the non-symmetric direct factorisation
    /// or BiCGSTAB (the system is then neither symmetric nor, with
    /// compressed springs, definite).
    pub fn exact() -> Self {
        let mut s = Self::new();
        s.stiffness = Stiffness::Exact;
        s.solver.method = Method::BiCgStab;
        s
    }

    /// These settings with up to `iterations` Newton iterations to `tolerance`.
    pub fn with_newton(mut self, iterations: usize, tolerance: f64) -> Self {
        self.newton.max_iterations = iterations;
        self.newton.tolerance = tolerance;
        self
    }
}

/// Work counters of an implicit integrator.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ImplicitStats {
    /// Steps taken.
    pub steps: u64,
    /// Linear solves (one per step plus one per Newton iteration).
    pub solves: u64,
    /// Linear solves answered by the direct factorisation.
    pub direct_solves: u64,
    /// Krylov iterations over all iterative solves (refinement steps of
    /// direct solves are counted in [`solver`](Self::solver)).
    pub linear_iterations: u64,
    /// The largest number of Krylov iterations of one solve.
    pub max_linear_iterations: usize,
    /// Newton iterations beyond the linearised steps.
    pub newton_iterations: u64,
    /// Jacobian assemblies.
    pub assemblies: u64,
    /// The last solve.
    pub last: SolveStats,
    /// The linear solver's counters: analyses, factorisations and their
    /// time, fallbacks.
    pub solver: SolverWork,
}

impl ImplicitStats {
    /// Mean Krylov iterations per solve (direct solves count as zero).
    pub fn mean_linear_iterations(&self) -> f64 {
        self.linear_iterations as f64 / self.solves.max(1) as f64
    }
}

/// The linearly implicit θ-method shared by [`BackwardEuler`] (θ = 1) and
/// [`ImplicitMidpoint`](super::ImplicitMidpoint) (θ = ½).
#[derive(Clone, Debug)]
pub(crate) struct ThetaMethod {
    pub(crate) settings: ImplicitSettings,
    pub(crate) stats: ImplicitStats,
    theta: f64,
    name: &'static str,
    assembly: JacobianAssembly,
    matrix: BlockSparse,
    filter: Filter,
    solver: Solver,
    f: Vec<Vec3>,
    rhs: Vec<Vec3>,
    dv: Vec<Vec3>,
    delta: Vec<Vec3>,
    zero: Vec<Vec3>,
    x0: Vec<Vec3>,
    v0: Vec<Vec3>,
}

impl ThetaMethod {
    pub(crate) fn new(theta: f64, name: &'static str, settings: ImplicitSettings) -> Self {
        Self {
            settings,
            stats: ImplicitStats::default(),
            theta,
            name,
            assembly: JacobianAssembly::new(),
            matrix: BlockSparse::default(),
            filter: Filter::default(),
            solver: Solver::new(settings.solver),
            f: Vec::new(),
            rhs: Vec::new(),
            dv: Vec::new(),
            delta: Vec::new(),
            zero: Vec::new(),
            x0: Vec::new(),
            v0: Vec::new(),
        }
    }

    /// Zero the work counters (the solver's too).
    pub(crate) fn reset_stats(&mut self) {
        self.stats = ImplicitStats::default();
        self.solver.reset_work();
    }

    /// Put the stage buffers at the θ-point of the iterate `Δv` (free
    /// particles; controlled ones are set by the force evaluation).
    fn set_stage(&self, sys: &mut ParticleSystem, h: f64) {
        let th = self.theta;
        for i in 0..sys.len() {
            let vt = self.v0[i] + self.dv[i] * th;
            sys.sv[i] = vt;
            sys.sx[i] = self.x0[i] + vt * (th * h);
        }
    }

    /// Assemble `K`, `D` at the stage state and form `A = M − θh D − θ²h² K`.
    fn assemble(&mut self, sys: &ParticleSystem, tau: f64, h: f64) {
        let ctx = ForceContext {
            x: &sys.sx,
            v: &sys.sv,
            mass: &sys.mass,
            t: tau,
        };
        self.assembly.begin(sys.len());
        sys.forces()
            .add_jacobians(&ctx, self.settings.stiffness, &mut self.assembly);
        self.assembly.finish();
        let th = self.theta * h;
        self.matrix.combine(
            &sys.mass,
            -th,
            &self.assembly.dfdv,
            -th * th,
            &self.assembly.dfdx,
        );
        self.stats.assemblies += 1;
    }

    /// Solve `A x = rhs` into `x` (warm-started from its content);
    /// `same_matrix` when `A` is the one of the previous solve (chord
    /// Newton), so that its factorisation is reused.
    fn solve(&mut self, into_delta: bool, same_matrix: bool, time: f64) -> Result<(), SimError> {
        self.solver.settings = self.settings.solver;
        let x = if into_delta {
            &mut self.delta
        } else {
            &mut self.dv
        };
        let st = if same_matrix {
            self.solver
                .resolve(&self.matrix, &self.filter, &self.rhs, &self.zero, x)
        } else {
            self.solver
                .solve(&self.matrix, &self.filter, &self.rhs, &self.zero, x)
        };
        self.stats.solves += 1;
        if st.direct {
            self.stats.direct_solves += 1;
        } else {
            self.stats.linear_iterations += st.iterations as u64;
            self.stats.max_linear_iterations = self.stats.max_linear_iterations.max(st.iterations);
        }
        self.stats.last = st;
        self.stats.solver = *self.solver.work();
        if st.converged {
            Ok(())
        } else {
            Err(SimError::LinearSolve {
                integrator: self.name,
                time,
                iterations: st.iterations,
                residual: st.residual,
            })
        }
    }

    /// The memory between steps: `[observed, direct_failed, Δv…]` — the
    /// solver strategy's mean Krylov iterations (NaN for none) and whether
    /// a direct solve broke down, then the warm start `Δv` (3 numbers per
    /// particle, absent without warm start).
    pub(crate) fn save(&self, sys: &ParticleSystem) -> Vec<f64> {
        let (observed, failed) = self.solver.strategy_memory();
        let mut out = vec![observed.unwrap_or(f64::NAN), f64::from(u8::from(failed))];
        if self.settings.warm_start && self.dv.len() == sys.len() {
            out.extend(self.dv.iter().flat_map(|d| [d.x, d.y, d.z]));
        }
        out
    }

    /// Put back what [`save`](Self::save) returned.
    pub(crate) fn restore(&mut self, sys: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        if saved.is_empty() {
            self.solver.adopt_strategy_memory((None, false));
            self.dv.clear();
            return Ok(());
        }
        let n = sys.len();
        let fits = saved.len() == 2 || saved.len() == 2 + 3 * n;
        if !fits || !(saved[1] == 0.0 || saved[1] == 1.0) {
            return Err(SimError::IntegratorMemory {
                integrator: self.name,
                expected: "none, or 2 numbers (solver strategy) and 3 per particle (warm start)",
                found: saved.len(),
            });
        }
        let observed = (!saved[0].is_nan()).then_some(saved[0]);
        self.solver
            .adopt_strategy_memory((observed, saved[1] == 1.0));
        self.dv.clear();
        self.dv.extend(
            saved[2..]
                .chunks_exact(3)
                .map(|d| Vec3::new(d[0], d[1], d[2])),
        );
        Ok(())
    }

    /// One step; on error the system keeps its state and the warm start
    /// is dropped.
    pub(crate) fn step(&mut self, sys: &mut ParticleSystem, h: f64) -> Result<(), SimError> {
        let result = self.try_step(sys, h);
        if result.is_err() {
            self.dv.fill(Vec3::zeros());
        }
        result
    }

    fn try_step(&mut self, sys: &mut ParticleSystem, h: f64) -> Result<(), SimError> {
        check_dt(h)?;
        let n = sys.len();
        let t0 = sys.time();
        let th = self.theta;
        let tau = t0 + th * h;
        for buf in [&mut self.f, &mut self.rhs, &mut self.delta, &mut self.zero] {
            buf.clear();
            buf.resize(n, Vec3::zeros());
        }
        if self.dv.len() != n || !self.settings.warm_start {
            self.dv.clear();
            self.dv.resize(n, Vec3::zeros());
        }
        self.x0.clear();
        self.x0.extend_from_slice(&sys.x);
        self.v0.clear();
        self.v0.extend_from_slice(&sys.v);
        self.filter.reset(n);
        for (i, _) in sys.controls() {
            self.filter.set(i, Projection::Fixed);
        }
        // Linearisation point: (x₀, v₀) for free particles, controlled ones
        // at their prescribed state at τ (set by the stage evaluation).
        sys.sx.copy_from_slice(&self.x0);
        sys.sv.copy_from_slice(&self.v0);
        let mut f = std::mem::take(&mut self.f);
        let eval = sys.compute_stage_forces(tau, &mut f);
        self.f = f;
        eval?;
        self.assemble(sys, tau, h);
        // rhs = h (f₀ + θh K v₀), v₀ of controlled particles excluded (their
        // deviation from the linearisation point is zero).
        let mut kv0 = std::mem::take(&mut self.delta);
        for (i, w) in kv0.iter_mut().enumerate() {
            *w = if sys.is_controlled(i) {
                Vec3::zeros()
            } else {
                self.v0[i]
            };
        }
        self.assembly.dfdx.mul_vec(&kv0, &mut self.rhs);
        for (r, fi) in self.rhs.iter_mut().zip(&self.f) {
            *r = (fi + *r * (th * h)) * h;
        }
        kv0.fill(Vec3::zeros());
        self.delta = kv0;
        self.solve(false, false, t0)?;
        // Further Newton iterations on g(Δv) = h f(x_θ, v_θ, τ) − M Δv.
        let newton = self.settings.newton;
        let mut iteration = 0;
        while iteration < newton.max_iterations {
            iteration += 1;
            self.stats.newton_iterations += 1;
            self.set_stage(sys, h);
            let mut f = std::mem::take(&mut self.f);
            let eval = sys.compute_stage_forces(tau, &mut f);
            self.f = f;
            eval?;
            if newton.refresh_jacobian {
                self.assemble(sys, tau, h);
            }
            for i in 0..n {
                self.rhs[i] = self.f[i] * h - self.dv[i] * sys.mass[i];
            }
            self.delta.fill(Vec3::zeros());
            self.solve(true, !newton.refresh_jacobian, t0)?;
            let (mut num, mut den) = (0.0, 0.0);
            for i in 0..n {
                self.dv[i] += self.delta[i];
                if !sys.is_controlled(i) {
                    num += sys.mass[i] * self.delta[i].norm_squared();
                    den += sys.mass[i] * self.dv[i].norm_squared();
                }
            }
            let update = if den > 0.0 {
                (num / den).sqrt()
            } else {
                num.sqrt()
            };
            if !update.is_finite() {
                break;
            }
            if update <= newton.tolerance {
                break;
            }
            if iteration == newton.max_iterations {
                return Err(SimError::NewtonDivergence {
                    integrator: self.name,
                    time: t0,
                    iterations: iteration,
                    update,
                });
            }
        }
        // The new state; controlled particles are set from their
        // controllers at t₀ + h by the commit.
        for i in 0..n {
            sys.sv[i] = self.v0[i] + self.dv[i];
            sys.sx[i] = self.x0[i] + (self.v0[i] + self.dv[i] * th) * h;
        }
        self.stats.steps += 1;
        sys.commit_stage(t0 + h, self.name)
    }
}

/// Backward (implicit) Euler with the force Jacobians (Baraff & Witkin
/// 1998): order 1, L-stable. See the module docs for the system it solves.
///
/// ```
/// use phasespace_sim::integrate::{BackwardEuler, Integrator};
/// use phasespace_sim::{DampedSpring, ParticleSystem, Vec3};
///
/// // A very stiff spring at a step 100× beyond explicit stability.
/// let mut sys = ParticleSystem::new();
/// let a = sys.add_particle(1e-3, Vec3::zeros(), Vec3::zeros())?;
/// let b = sys.add_particle(1e-3, Vec3::new(0.11, 0.0, 0.0), Vec3::zeros())?;
/// sys.fix(a)?;
/// sys.add_force(DampedSpring::new(a, b, 0.1, 1e6, 0.0))?;
/// let mut be = BackwardEuler::new();
/// be.run(&mut sys, 1e-3, 100)?;
/// assert!((sys.positions()[b].x - 0.1).abs() < 1e-3);
/// # Ok::<(), phasespace_sim::SimError>(())
/// ```
#[derive(Clone, Debug)]
pub struct BackwardEuler {
    method: ThetaMethod,
}

impl Default for BackwardEuler {
    fn default() -> Self {
        Self::new()
    }
}

impl BackwardEuler {
    /// Backward Euler with the default settings ([`ImplicitSettings::new`]).
    pub fn new() -> Self {
        Self::with_settings(ImplicitSettings::new())
    }

    /// Backward Euler with `settings`.
    pub fn with_settings(settings: ImplicitSettings) -> Self {
        Self {
            method: ThetaMethod::new(1.0, "backward-euler", settings),
        }
    }

    /// The settings.
    pub fn settings(&self) -> &ImplicitSettings {
        &self.method.settings
    }

    /// Change the settings.
    pub fn settings_mut(&mut self) -> &mut ImplicitSettings {
        &mut self.method.settings
    }

    /// Work counters since creation or [`reset_stats`](Self::reset_stats).
    pub fn stats(&self) -> &ImplicitStats {
        &self.method.stats
    }

    /// Zero the work counters.
    pub fn reset_stats(&mut self) {
        self.method.reset_stats();
    }
}

impl Integrator for BackwardEuler {
    fn name(&self) -> &'static str {
        "backward-euler"
    }

    fn order(&self) -> u32 {
        1
    }

    fn step(&mut self, sys: &mut ParticleSystem, dt: f64) -> Result<(), SimError> {
        self.method.step(sys, dt)
    }

    /// The warm start `Δv` and the solver strategy's memory.
    fn save(&self, sys: &ParticleSystem) -> Vec<f64> {
        self.method.save(sys)
    }

    fn restore(&mut self, sys: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        self.method.restore(sys, saved)
    }
}
