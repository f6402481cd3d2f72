//! Force storage grouped by type.
//!
//! A [`ForceSet`] holds one homogeneous group per force type. An evaluation
//! makes one dynamic call per group; inside, the loop over the group's
//! members is monomorphized for the type, so scenes assembled at run time
//! (scene files, the viewer) run at the speed of statically typed code.

use super::{
    DampedSpring, Drag, Force, ForceContext, Gravity, JacobianSink, PotentialKind, Stiffness,
};
use crate::layout::{flat, flat_mut};
use crate::parallel::{self, Par};
use crate::Vec3;
use std::any::Any;
use std::ops::Range;

/// Particles per block of the per-particle passes (zeroing), when split
/// over threads.
const BLOCK: usize = 2048;

/// `fᵢ = Σ_g mᵢ g − Σ_d k_d vᵢ` over one block of particles (0 without
/// gravity and drag), on the flat coordinate views so that the loop
/// vectorises.
#[inline]
fn init_uniform(gravity: &[Gravity], drag: &[Drag], mass: &[f64], v: &[Vec3], f: &mut [Vec3]) {
    let f = flat_mut(f);
    match (gravity, drag) {
        ([], []) => f.fill(0.0),
        ([g], [d]) => {
            let (g, k) = ([g.g.x, g.g.y, g.g.z], d.k);
            let mut done = 0;
            #[cfg(target_arch = "x86_64")]
            if crate::layout::avx512::available() {
                // SAFETY: AVX-512F is present, checked just above.
                done = unsafe { init_one_avx512(g, k, mass, flat(v), f) };
            } else if crate::layout::avx2::available() {
                // SAFETY: AVX2 and FMA are present, checked just above.
                done = unsafe { init_one_avx2(g, k, mass, flat(v), f) };
            }
            let (f, v, mass) = (&mut f[3 * done..], &flat(v)[3 * done..], &mass[done..]);
            for ((f, v), m) in f.chunks_exact_mut(3).zip(v.chunks_exact(3)).zip(mass) {
                for c in 0..3 {
                    f[c] = (0.0 + g[c] * m) - v[c] * k;
                }
            }
        }
        _ => {
            for ((f, v), m) in f.chunks_exact_mut(3).zip(flat(v).chunks_exact(3)).zip(mass) {
                for c in 0..3 {
                    let mut acc = 0.0;
                    for g in gravity {
                        acc += g.g[c] * m;
                    }
                    for d in drag {
                        acc -= v[c] * d.k;
                    }
                    f[c] = acc;
                }
            }
        }
    }
}

/// `fᵢ = (0 + mᵢ g) − k vᵢ` (one gravity, one drag) for the particles in
/// whole groups of eight, on the flat views `v` and `f` (three registers
/// per group, masses expanded to match by [`crate::layout::avx512`]): the
/// same operations as the portable loop. Returns the number of particles
/// done.
///
/// # Safety
/// AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn init_one_avx512(g: [f64; 3], k: f64, mass: &[f64], v: &[f64], f: &mut [f64]) -> usize {
    use crate::layout::avx512::expand3;
    use std::arch::x86_64::*;
    let n = mass.len().min(v.len() / 3).min(f.len() / 3);
    let full = n / 8 * 8;
    // g repeated along the storage order, in the phase of each register.
    let pattern = |first: usize| {
        let c = |i: usize| g[(first + i) % 3];
        _mm512_set_pd(c(7), c(6), c(5), c(4), c(3), c(2), c(1), c(0))
    };
    let gs = [pattern(0), pattern(2), pattern(1)];
    let (kk, zero) = (_mm512_set1_pd(k), _mm512_setzero_pd());
    let fp = f.as_mut_ptr();
    for i in (0..full).step_by(8) {
        // SAFETY: i + 8 ≤ n: 8 masses from i, 24 numbers from 3i.
        unsafe {
            let m = expand3(_mm512_loadu_pd(mass.as_ptr().add(i)));
            for r in 0..3 {
                let at = 3 * i + 8 * r;
                let gm = _mm512_add_pd(zero, _mm512_mul_pd(gs[r], m[r]));
                let drag = _mm512_mul_pd(_mm512_loadu_pd(v.as_ptr().add(at)), kk);
                _mm512_storeu_pd(fp.add(at), _mm512_sub_pd(gm, drag));
            }
        }
    }
    full
}

/// [`init_one_avx512`] four particles at a time with AVX2.
///
/// # Safety
/// AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn init_one_avx2(g: [f64; 3], k: f64, mass: &[f64], v: &[f64], f: &mut [f64]) -> usize {
    use crate::layout::avx2::expand3;
    use std::arch::x86_64::*;
    let n = mass.len().min(v.len() / 3).min(f.len() / 3);
    let full = n / 4 * 4;
    // g repeated along the storage order, in the phase of each register.
    let pattern = |first: usize| {
        let c = |i: usize| g[(first + i) % 3];
        _mm256_set_pd(c(3), c(2), c(1), c(0))
    };
    let gs = [pattern(0), pattern(1), pattern(2)];
    let (kk, zero) = (_mm256_set1_pd(k), _mm256_setzero_pd());
    let fp = f.as_mut_ptr();
    for i in (0..full).step_by(4) {
        // SAFETY: i + 4 ≤ n: 4 masses from i, 12 numbers from 3i.
        unsafe {
            let m = expand3(_mm256_loadu_pd(mass.as_ptr().add(i)));
            for r in 0..3 {
                let at = 3 * i + 4 * r;
                let gm = _mm256_add_pd(zero, _mm256_mul_pd(gs[r], m[r]));
                let drag = _mm256_mul_pd(_mm256_loadu_pd(v.as_ptr().add(at)), kk);
                _mm256_storeu_pd(fp.add(at), _mm256_sub_pd(gm, drag));
            }
        }
    }
    full
}

use std::marker::PhantomData;

/// Identifies one force inside a [`ForceSet`], typed by the force's type.
///
/// Handles stay valid for the life of the set: forces are never removed,
/// only switched off by their own parameters (for example
/// [`MouseSpring::active`](super::MouseSpring::active)).
pub struct ForceHandle<F> {
    group: usize,
    index: usize,
    _type: PhantomData<fn() -> F>,
}

impl<F> Clone for ForceHandle<F> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<F> Copy for ForceHandle<F> {}

impl<F> std::fmt::Debug for ForceHandle<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ForceHandle({}, {})", self.group, self.index)
    }
}

/// Sums of potential energy by account.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PotentialSums {
    /// Gravitational potential energy (J).
    pub gravitational: f64,
    /// Elastic potential energy of springs and energy forces (J).
    pub elastic: f64,
}

/// What a group reports when one of its members produced a non-finite force.
#[derive(Clone, Debug)]
pub(crate) struct Culprit {
    pub kind: &'static str,
    pub particles: Vec<usize>,
    pub detail: crate::Singularity,
}

/// Inputs beyond this magnitude make a force overflow without any singular
/// point of its law: squares of them exceed `f64::MAX`.
const OVERFLOW_INPUT: f64 = 3.273390607896142e150; // 2⁵⁰⁰

/// The culprit `force` (whose contribution is not finite), with its cause:
/// an overflow when the inputs of the particles it names are beyond
/// [`OVERFLOW_INPUT`], else what the force says.
fn culprit_of<F: Force>(force: &F, ctx: &ForceContext) -> Culprit {
    let (named, detail) = force.singularity(ctx);
    let particles = named.unwrap_or_else(|| force.particles().to_vec());
    let inputs: Box<dyn Iterator<Item = usize>> = if particles.is_empty() {
        Box::new(0..ctx.x.len())
    } else {
        Box::new(particles.iter().copied())
    };
    let magnitude = inputs
        .flat_map(|i| ctx.x[i].iter().chain(ctx.v[i].iter()).map(|e| e.abs()))
        .fold(0.0, f64::max);
    let detail = if magnitude > OVERFLOW_INPUT {
        crate::Singularity::Overflow { magnitude }
    } else {
        detail
    };
    Culprit {
        kind: force.kind(),
        particles,
        detail,
    }
}

trait ErasedGroup: Send + Sync {
    fn apply(&mut self, ctx: &ForceContext, f: &mut [Vec3]);
    fn potential(&self, ctx: &ForceContext, sums: &mut PotentialSums);
    fn add_jacobians(&self, ctx: &ForceContext, mode: Stiffness, sink: &mut dyn JacobianSink);
    fn has_jacobians(&self) -> bool;
    fn find_culprit(&self, ctx: &ForceContext, scratch: &mut [Vec3]) -> Option<Culprit>;
    fn len(&self) -> usize;
    fn kind(&self) -> &'static str;
    fn as_any(&self) -> &dyn Any;
    fn as_any_mut(&mut self) -> &mut dyn Any;
    fn clone_box(&self) -> Box<dyn ErasedGroup>;
}

struct Group<F: Force> {
    forces: Vec<F>,
    cache: F::Cache,
    dirty: bool,
}

impl<F: Force> ErasedGroup for Group<F> {
    fn apply(&mut self, ctx: &ForceContext, f: &mut [Vec3]) {
        if self.dirty {
            F::prepare(&self.forces, &mut self.cache);
            self.dirty = false;
        }
        F::apply_all(&self.forces, &mut self.cache, ctx, f);
    }

    fn potential(&self, ctx: &ForceContext, sums: &mut PotentialSums) {
        for force in &self.forces {
            match force.potential_kind() {
                PotentialKind::None => {}
                PotentialKind::Gravitational => sums.gravitational += force.potential_energy(ctx),
                PotentialKind::Elastic => sums.elastic += force.potential_energy(ctx),
            }
        }
    }

    fn add_jacobians(&self, ctx: &ForceContext, mode: Stiffness, sink: &mut dyn JacobianSink) {
        for force in &self.forces {
            force.add_jacobians(ctx, mode, sink);
        }
    }

    fn has_jacobians(&self) -> bool {
        self.forces.iter().all(Force::has_jacobians)
    }

    fn find_culprit(&self, ctx: &ForceContext, scratch: &mut [Vec3]) -> Option<Culprit> {
        for force in &self.forces {
            force.apply(ctx, scratch);
            let finite = |i: &usize| scratch[*i].iter().all(|e| e.is_finite());
            let ok = if force.particles().is_empty() {
                (0..scratch.len()).all(|i| finite(&i))
            } else {
                force.particles().iter().all(finite)
            };
            if !ok {
                return Some(culprit_of(force, ctx));
            }
            if force.particles().is_empty() {
                scratch.fill(Vec3::zeros());
            } else {
                for &i in force.particles() {
                    scratch[i] = Vec3::zeros();
                }
            }
        }
        None
    }

    fn len(&self) -> usize {
        self.forces.len()
    }

    fn kind(&self) -> &'static str {
        self.forces.first().map_or("empty", Force::kind)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }

    fn as_any_mut(&mut self) -> &mut dyn Any {
        self
    }

    fn clone_box(&self) -> Box<dyn ErasedGroup> {
        Box::new(Group::<F> {
            forces: self.forces.clone(),
            cache: F::Cache::default(),
            dirty: true,
        })
    }
}

/// All force objects of a system, grouped by type.
#[derive(Default)]
pub struct ForceSet {
    groups: Vec<Box<dyn ErasedGroup>>,
}

impl Clone for ForceSet {
    fn clone(&self) -> Self {
        Self {
            groups: self.groups.iter().map(|g| g.clone_box()).collect(),
        }
    }
}

impl std::fmt::Debug for ForceSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list()
            .entries(self.groups.iter().map(|g| (g.kind(), g.len())))
            .finish()
    }
}

impl ForceSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    fn group_index<F: Force>(&self) -> Option<usize> {
        self.groups
            .iter()
            .position(|g| g.as_any().downcast_ref::<Group<F>>().is_some())
    }

    /// Add a force (unchecked: [`ParticleSystem::add_force`](crate::ParticleSystem::add_force)
    /// validates it first).
    pub(crate) fn push<F: Force>(&mut self, force: F) -> ForceHandle<F> {
        let group = match self.group_index::<F>() {
            Some(g) => g,
            None => {
                self.groups.push(Box::new(Group::<F> {
                    forces: Vec::new(),
                    cache: F::Cache::default(),
                    dirty: true,
                }));
                self.groups.len() - 1
            }
        };
        let g = self.groups[group]
            .as_any_mut()
            .downcast_mut::<Group<F>>()
            .expect("group type matches by construction");
        g.forces.push(force);
        g.dirty = true;
        ForceHandle {
            group,
            index: g.forces.len() - 1,
            _type: PhantomData,
        }
    }

    /// The force behind `handle`.
    pub fn get<F: Force>(&self, handle: ForceHandle<F>) -> Option<&F> {
        self.groups
            .get(handle.group)?
            .as_any()
            .downcast_ref::<Group<F>>()?
            .forces
            .get(handle.index)
    }

    /// Mutable access to the force behind `handle` (the group's cache is
    /// rebuilt before the next evaluation). Prefer
    /// [`ParticleSystem::force_mut`](crate::ParticleSystem::force_mut), which
    /// validates the change.
    pub(crate) fn get_mut<F: Force>(&mut self, handle: ForceHandle<F>) -> Option<&mut F> {
        let g = self
            .groups
            .get_mut(handle.group)?
            .as_any_mut()
            .downcast_mut::<Group<F>>()?;
        g.dirty = true;
        g.forces.get_mut(handle.index)
    }

    /// Every force of type `F`, in the order they were added.
    pub fn of_type<F: Force>(&self) -> &[F] {
        self.group_index::<F>()
            .and_then(|g| self.groups[g].as_any().downcast_ref::<Group<F>>())
            .map_or(&[], |g| &g.forces)
    }

    /// Number of groups (distinct force types).
    pub fn group_count(&self) -> usize {
        self.groups.len()
    }

    /// Total number of force objects.
    pub fn len(&self) -> usize {
        self.groups.iter().map(|g| g.len()).sum()
    }

    /// True when the set holds no force.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `(kind, count)` of each group, in insertion order (for reports).
    pub fn summary(&self) -> Vec<(&'static str, usize)> {
        self.groups.iter().map(|g| (g.kind(), g.len())).collect()
    }

    /// Set `f` to the sum of every force: zero it, then let each group add
    /// its forces, in the order the groups were created. With `par`
    /// parallel the groups may split their work over the current rayon
    /// pool ([`parallel::current`] returns `par` inside); the result is the
    /// same bits either way.
    ///
    /// The uniform forces on every particle, [`Gravity`] and [`Drag`], are
    /// not a pass of their own: their groups initialise the accumulators,
    /// `fᵢ = Σ_g mᵢ g − Σ_d k_d vᵢ` (each term in the order the forces were
    /// added), in the pass that would otherwise only zero them. The other
    /// groups then add their forces.
    pub fn apply(&mut self, par: Par, ctx: &ForceContext, f: &mut [Vec3]) {
        let gravity = self.of_type::<Gravity>();
        let drag = self.of_type::<Drag>();
        parallel::scoped(par, || {
            let par = par.at_least(f.len(), 2 * BLOCK);
            parallel::for_chunks(par, [&mut *f], BLOCK, &|base, [f]| {
                let end = base + f.len();
                init_uniform(gravity, drag, &ctx.mass[base..end], &ctx.v[base..end], f);
            });
        });
        parallel::scoped(par, || {
            for g in &mut self.groups {
                let any = g.as_any();
                if !(any.is::<Group<Gravity>>() || any.is::<Group<Drag>>()) {
                    g.apply(ctx, f);
                }
            }
        })
    }

    /// Cut the particles `0..n` into consecutive parts, part `k` about
    /// `shares[k]` of them, whose forces [`apply_part`](Self::apply_part)
    /// computes on their own, each with exactly the bits of
    /// [`apply`](Self::apply) whatever the cut. Available when
    /// the set holds gravity, drag and one group of [`DampedSpring`]s laid
    /// out in runs (a cloth: [`SpringCache::parts`]); `None` otherwise.
    ///
    /// [`SpringCache::parts`]: super::spring::SpringCache
    pub(crate) fn parts(&mut self, n: usize, shares: &[f64]) -> Option<&[Range<usize>]> {
        if n == 0 {
            return None;
        }
        let mut springs = None;
        for g in &mut self.groups {
            let any = g.as_any_mut();
            if any.is::<Group<Gravity>>() || any.is::<Group<Drag>>() {
                continue;
            }
            let group = any.downcast_mut::<Group<DampedSpring>>()?;
            if springs.replace(group).is_some() {
                return None;
            }
        }
        let group = springs?;
        if group.dirty {
            DampedSpring::prepare(&group.forces, &mut group.cache);
            group.dirty = false;
        }
        group.cache.parts(&group.forces, n, shares)
    }

    /// Set `f`, the accumulators of the particles `range` (part `k` of the
    /// last [`parts`](Self::parts)), to the sum of every force on them,
    /// calling `done(r, &f[r])` (`r` relative to `f`, increasing, covering
    /// it) as soon as particles have all their forces.
    pub(crate) fn apply_part(
        &self,
        k: usize,
        range: Range<usize>,
        ctx: &ForceContext,
        f: &mut [Vec3],
        done: &mut dyn FnMut(Range<usize>, &[Vec3]),
    ) {
        let (gravity, drag) = (self.of_type::<Gravity>(), self.of_type::<Drag>());
        init_uniform(gravity, drag, &ctx.mass[range.clone()], &ctx.v[range], f);
        if let Some(g) = self.group_index::<DampedSpring>() {
            let group = self.groups[g]
                .as_any()
                .downcast_ref::<Group<DampedSpring>>()
                .expect("group type matches by construction");
            group.cache.apply_part(k, ctx, f, done);
        } else {
            done(0..f.len(), f);
        }
    }

    /// Potential energy by account.
    pub fn potential(&self, ctx: &ForceContext) -> PotentialSums {
        let mut sums = PotentialSums::default();
        for g in &self.groups {
            g.potential(ctx, &mut sums);
        }
        sums
    }

    /// Add every force's Jacobian blocks into `sink`.
    pub fn add_jacobians(&self, ctx: &ForceContext, mode: Stiffness, sink: &mut dyn JacobianSink) {
        for g in &self.groups {
            g.add_jacobians(ctx, mode, sink);
        }
    }

    /// The kinds of force groups that provide no Jacobian.
    pub fn without_jacobians(&self) -> Vec<&'static str> {
        self.groups
            .iter()
            .filter(|g| !g.has_jacobians())
            .map(|g| g.kind())
            .collect()
    }

    /// Find the first force whose contribution is not finite (slow path,
    /// used only after an evaluation produced a non-finite force).
    pub(crate) fn find_culprit(&self, ctx: &ForceContext) -> Option<Culprit> {
        let mut scratch = vec![Vec3::zeros(); ctx.x.len()];
        self.groups
            .iter()
            .find_map(|g| g.find_culprit(ctx, &mut scratch))
    }
}
