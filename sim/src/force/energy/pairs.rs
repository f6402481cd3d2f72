//! Generated constraints of two mirrored particles on the spring kernel.
//!
//! A constraint of two particles whose second slot mirrors the first
//! ([`Constraint::MIRRORS`] `= [None, Some(0)]`: `J_b = −J_a` exactly, as
//! for `|a − b| − r`) gives forces of the same shape as the hand-written
//! spring's,
//!
//! ```text
//! s   = −ks C − kd Ċ
//! f_a = s J_a,     f_b = s J_b = −f_a       (exactly, in floating point too)
//! ```
//!
//! so its group can run on the spring group's batched kernel
//! ([`crate::force::spring`]: runs of pairs `a0 + k`, `b0 + k` with the same
//! constants, pieces swept once through coordinate arrays transposed once
//! per particle, the `b` side of near pairs summed in registers) with the
//! lane program of the constraint in place of eq. 1. Only the law
//! differs: the chunks of a piece load their lanes straight from the
//! coordinate arrays (no per-force transposition, as the energy kernel of
//! [`super::avx2`] has to do) and the force on `b` is never computed.
//!
//! The arithmetic of a force is the constraint's force program
//! ([`Constraint::force_lanes`]: the terms `s J` as the compiler simplified
//! them) on AVX2 lanes ([`super::avx2::F64x4`]), or, for a constraint
//! without one, its lane program's `C`, `J`, `Ċ` combined as
//! `EnergyForce::terms` does; the order in which a particle receives its
//! terms is the spring kernel's. Where the spring kernel turned a piece
//! round (so that `a0 < b0`) the law evaluates the pair the other way round
//! and negates the force, which is exact. The run's constants (`ks`, `kd`,
//! the time and the first parameters, splatted) are made once per piece
//! ([`PairLaw::piece`]), so that products of them (`ks r`) leave the loop.
//!
//! Used on CPUs with AVX2 but not AVX-512 (where the energy kernel's
//! AVX-512 form is kept), for runs of uniform constants (the same `ks`,
//! `kd` and parameters, bit for bit) long enough on average.
//!
//! Measured (`SPRING_RATIO=5 cargo bench --bench spring_force`, AMD Zen 3
//! VM, generated / hand-written, three runs each unless said):
//!
//! | the law of a chunk | ratio |
//! |---|---|
//! | lane program `C`, `J`, `Ċ`, then `s J` | 1.16–1.21 |
//! | force program | 1.08–1.09 |
//! | force program, the run's constants made once per piece | 1.00–1.055 (median 1.03 of 12 runs) |
//! | the hand-written spring's law on this route (a check of the route) | 0.99–1.01 |
//!
//! The force program of a distance is the hand-written kernel's
//! `(−ks + (ks r |l| − kd l·l̇)/|l|²) l`; the lane program computed
//! `1/|l|`, `J = l/|l|` and `s J`: two more products, a range check on the
//! inverse square root and a longer dependence chain.

use super::EnergyForce;
use crate::constraint::Constraint;
use crate::force::spring::SpringCache;
#[cfg(target_arch = "x86_64")]
use crate::force::spring::{avx2::PairLaw, Isa, Law, Out, Run, State};
use crate::force::ForceContext;
use crate::Vec3;

/// Whether `C` is a pair whose second slot mirrors the first
/// (`N = 2`, `D = 1`, [`Constraint::MIRRORS`]` = [None, Some(0)]`): the
/// constraints this path can serve. A constant, so that the callers test it
/// in `if const { … }` and no other constraint instantiates the spring
/// kernel with its law.
pub(super) struct MirroredPair<C, const N: usize, const D: usize>(std::marker::PhantomData<C>);

impl<C: Constraint<N, D>, const N: usize, const D: usize> MirroredPair<C, N, D> {
    /// See [`MirroredPair`].
    pub(super) const IS: bool = N == 2 && D == 1 && matches!(C::MIRRORS[N - 1], Some(0));
}

/// The spring-kernel cache of a group of `forces`, or `None` when the group
/// is not a batched group of mirrored pairs on an AVX2 CPU.
pub(super) fn cache<C: Constraint<N, D>, const N: usize, const D: usize>(
    forces: &[EnergyForce<C, N, D>],
) -> Option<SpringCache> {
    #[cfg(target_arch = "x86_64")]
    {
        let mirrored = N == 2 && D == 1 && C::MIRRORS.get(1) == Some(&Some(0));
        let zero = [[0.0; 3]; N];
        let lanes = C::force_lanes::<f64>(|_| 0.0, 0.0, 0.0, &zero, &zero, 0.0).is_some()
            || C::eval_lanes::<f64>(|_| 0.0, &zero, &zero, 0.0).is_some();
        if !(mirrored && lanes && Isa::best() == Isa::Avx2) || forces.len() > u32::MAX as usize {
            return None;
        }
        SpringCache::from_runs(runs(forces), forces.len())
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = forces;
        None
    }
}

/// Stretches of consecutive forces of the group whose particles advance
/// together, `(a0 + k, b0 + k)`, with the same `ks`, `kd` and parameters.
#[cfg(target_arch = "x86_64")]
fn runs<C: Constraint<N, D>, const N: usize, const D: usize>(
    forces: &[EnergyForce<C, N, D>],
) -> Vec<Run> {
    let same = |f: &EnergyForce<C, N, D>, g: &EnergyForce<C, N, D>| {
        let bits = |x: f64| x.to_bits();
        bits(f.ks) == bits(g.ks)
            && bits(f.kd) == bits(g.kd)
            && (0..C::PARAMETERS.len())
                .all(|p| bits(f.constraint.parameter(p)) == bits(g.constraint.parameter(p)))
    };
    let mut runs = Vec::new();
    let mut k = 0;
    while k < forces.len() {
        let first = &forces[k];
        let (a0, b0) = (first.particles[0], first.particles[1]);
        let mut len = 1;
        while let Some(f) = forces.get(k + len) {
            let next = f.particles[0] == a0 + len && f.particles[1] == b0 + len;
            if !next || !same(first, f) {
                break;
            }
            len += 1;
        }
        runs.push(Run {
            len,
            a0,
            b0,
            rest: 0.0,
            ks: first.ks,
            kd: first.kd,
            id: k as u32,
            flip: false,
        });
        k += len;
    }
    runs
}

/// The law of a group of mirrored pairs at time `t`: run `r`'s constants
/// are those of `forces[r.id]`.
pub(super) struct Pairs<'a, C, const N: usize, const D: usize> {
    pub(super) forces: &'a [EnergyForce<C, N, D>],
    pub(super) t: f64,
}

impl<C: Constraint<N, D>, const N: usize, const D: usize> Pairs<'_, C, N, D> {
    /// Add the group's forces into `f` on the spring kernel (`cache` from
    /// [`cache`]).
    pub(super) fn apply(&self, cache: &mut SpringCache, ctx: &ForceContext, f: &mut [Vec3]) {
        #[cfg(target_arch = "x86_64")]
        cache.apply_law(self, ctx, f);
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (cache, ctx, f);
            unreachable!("no cache is made off x86-64");
        }
    }

    /// The particles of pair `k` of `run` in the order of the forces'
    /// slots (relative to the state's origin).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn slots(run: &Run, st: &State, k: usize) -> (usize, usize) {
        let (p, q) = (run.a0 - st.origin + k, run.b0 - st.origin + k);
        if run.flip {
            (q, p)
        } else {
            (p, q)
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl<C: Constraint<N, D>, const N: usize, const D: usize> Law for Pairs<'_, C, N, D> {
    fn tile(&self, isa: Isa, runs: &[Run], items: &[u32], st: &State, base: usize, out: Out) {
        if isa == Isa::Avx2 {
            // SAFETY: Isa::Avx2 is only chosen with AVX2 and FMA present; the
            // state arrays are padded by at least 4 numbers.
            return unsafe { crate::force::spring::avx2::tile(self, runs, items, st, base, out) };
        }
        // Any other kernel (not chosen by `cache`, kept for completeness):
        // force by force with the scalar program.
        let [ox, oy, oz] = out;
        for &i in items {
            let run = &runs[i as usize];
            let head = &self.forces[run.id as usize];
            for k in 0..run.len {
                let (a, b) = Self::slots(run, st, k);
                let at = |s: &[&[f64]; 3], i: usize| Vec3::new(s[0][i], s[1][i], s[2][i]);
                let mut x = [Vec3::zeros(); N];
                let mut v = [Vec3::zeros(); N];
                (x[0], x[1], v[0], v[1]) = (at(&st.x, a), at(&st.x, b), at(&st.v, a), at(&st.v, b));
                let t = head.terms(&x, &v, self.t);
                for (p, t) in [(a, t[0]), (b, t[1])] {
                    let p = p + st.origin - base;
                    ox[p] += t.x;
                    oy[p] += t.y;
                    oz[p] += t.z;
                }
            }
        }
    }
}

/// Most parameters of a constraint whose splats a piece keeps (the rest
/// are read chunk by chunk).
#[cfg(target_arch = "x86_64")]
const PIECE_PARAMS: usize = 6;

/// The constants of a piece's chunks: `ks`, `kd`, the time and the
/// constraint's first [`PIECE_PARAMS`] parameters, splatted.
#[cfg(target_arch = "x86_64")]
pub(super) struct Shared {
    ks: super::avx2::F64x4,
    kd: super::avx2::F64x4,
    t: super::avx2::F64x4,
    params: [super::avx2::F64x4; PIECE_PARAMS],
}

#[cfg(target_arch = "x86_64")]
impl<C: Constraint<N, D>, const N: usize, const D: usize> PairLaw for Pairs<'_, C, N, D> {
    type Piece = Shared;

    #[inline(always)]
    unsafe fn piece(&self, run: &Run) -> Shared {
        use super::avx2::F64x4;
        use crate::constraint::Lanes;
        let head = &self.forces[run.id as usize];
        Shared {
            ks: F64x4::splat(head.ks),
            kd: F64x4::splat(head.kd),
            t: F64x4::splat(self.t),
            params: std::array::from_fn(|p| {
                // Past the parameters: never read (and `parameter` is not
                // asked for them, whose default would allocate).
                if p < C::PARAMETERS.len() {
                    F64x4::splat(head.constraint.parameter(p))
                } else {
                    F64x4::splat(f64::NAN)
                }
            }),
        }
    }

    #[inline(always)]
    unsafe fn forces(
        &self,
        shared: &Shared,
        run: &Run,
        st: &State,
        k: usize,
        keep: std::arch::x86_64::__m256d,
    ) -> [std::arch::x86_64::__m256d; 3] {
        use super::avx2::F64x4;
        use crate::constraint::Lanes;
        use crate::force::spring::avx2::load3;
        use std::arch::x86_64::*;
        let (a, b) = Self::slots(run, st, k);
        let zero = F64x4::splat(0.0);
        let (mut xs, mut vs) = ([[zero; 3]; N], [[zero; 3]; N]);
        // SAFETY: AVX2 (caller); 4 numbers from a and from b in every array
        // (the state is padded past the run).
        unsafe {
            let (xa, xb) = (load3(st.x, a), load3(st.x, b));
            let (va, vb) = (load3(st.v, a), load3(st.v, b));
            for c in 0..3 {
                (xs[0][c], xs[1][c]) = (F64x4(xa[c]), F64x4(xb[c]));
                (vs[0][c], vs[1][c]) = (F64x4(va[c]), F64x4(vb[c]));
            }
        }
        let Shared {
            ks, kd, t: time, ..
        } = *shared;
        let param = |p: usize| match shared.params.get(p) {
            Some(&v) => v,
            None => F64x4::splat(self.forces[run.id as usize].constraint.parameter(p)),
        };
        // The force program where the constraint has one; else the lane
        // program's C, J, Ċ, then EnergyForce::terms for slot a, as the
        // energy kernel computes it.
        let ta = match C::force_lanes(param, ks, kd, &xs, &vs, time) {
            Some(t) => t[0],
            None => match C::eval_lanes(param, &xs, &vs, time) {
                Some(e) => e.terms(ks, kd)[0],
                // `cache` checked that the constraint has a lane program.
                None => [F64x4::splat(f64::NAN); 3],
            },
        };
        // The force on the piece's `a` particles: on slot b (−T_a) when
        // the piece was turned round.
        let mut t = ta.map(|t| t.0);
        for t in &mut t {
            // SAFETY: AVX (caller).
            unsafe {
                *t = _mm256_and_pd(*t, keep);
                if run.flip {
                    *t = _mm256_xor_pd(*t, _mm256_set1_pd(-0.0));
                }
            }
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::super::batch::tests::rng;
    use super::super::EnergyCache;
    use super::*;
    use crate::constraint::Distance;
    use crate::force::Force;
    use crate::parallel::{self, Par};

    /// The spring kernel's test grid (runs at every offset it treats apart,
    /// near, far and turned round, and strays) as distance forces, plus
    /// runs of per-force constants (not batched as runs).
    fn grid(n: usize) -> (Vec<Vec3>, Vec<Vec3>, Vec<EnergyForce<Distance, 2, 1>>) {
        let (x, v, springs) = crate::force::spring::test_grid(n, true);
        let spring = |a: usize, b: usize, r: f64, ks: f64, kd: f64| {
            Distance {
                particles: [a, b],
                r,
            }
            .spring(ks, kd)
        };
        let mut forces: Vec<_> = springs
            .iter()
            .map(|s| spring(s.particles[0], s.particles[1], s.rest, s.ks, s.kd))
            .collect();
        let mut rnd = rng(7);
        for a in 0..200 {
            let ks = 10.0 + rnd();
            forces.push(spring(a, a + 1, 0.5 + rnd().abs(), ks, 0.02 * ks));
        }
        (x, v, forces)
    }

    #[test]
    fn mirrored_pairs_on_the_spring_kernel_match_the_plain_loop_on_any_threads() {
        let (x, v, forces) = grid(40);
        let mass = vec![1.0; x.len()];
        let ctx = ForceContext {
            x: &x,
            v: &v,
            mass: &mass,
            t: 0.0,
        };
        // The plain loop, and per particle the sum of its terms' sizes.
        let mut plain = vec![Vec3::zeros(); x.len()];
        let mut size = vec![0.0; x.len()];
        for force in &forces {
            force.apply(&ctx, &mut plain);
            let [a, b] = force.particles;
            let t = force.terms(&[x[a], x[b]], &[v[a], v[b]], 0.0);
            size[a] += t[0].norm();
            size[b] += t[1].norm();
        }
        let mut cache = EnergyCache::default();
        EnergyForce::prepare(&forces, &mut cache);
        assert_eq!(
            cache.pairs.is_some(),
            Isa::best() == Isa::Avx2,
            "distance runs take the spring kernel on (and only on) AVX2 without AVX-512"
        );
        let mut one = vec![Vec3::zeros(); x.len()];
        EnergyForce::apply_all(&forces, &mut cache, &ctx, &mut one);
        let mut two = vec![Vec3::zeros(); x.len()];
        parallel::scoped(Par::new(true), || {
            EnergyForce::apply_all(&forces, &mut cache, &ctx, &mut two)
        });
        let bits = |f: &[Vec3]| {
            f.iter()
                .flat_map(|v| [v.x, v.y, v.z].map(f64::to_bits))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&one), bits(&two), "threads changed the result");
        // Sums of about 25 terms in another order, each term with 1/|l|
        // within 1.5 ulp: within a few ulp of the sum of the terms' sizes.
        for (i, (a, b)) in plain.iter().zip(&one).enumerate() {
            let tol = 8.0 * f64::EPSILON * size[i];
            assert!((a - b).norm() <= tol, "particle {i}: {a:?} vs {b:?}");
        }
    }

    #[test]
    fn a_coincident_pair_gives_non_finite_forces_on_the_spring_kernel() {
        let n = 400;
        let mut x: Vec<Vec3> = (0..n)
            .map(|k| Vec3::new(k as f64 * 0.1, 0.0, 0.0))
            .collect();
        x[101] = x[100];
        let v = vec![Vec3::zeros(); n];
        let mass = vec![1.0; n];
        let ctx = ForceContext {
            x: &x,
            v: &v,
            mass: &mass,
            t: 0.0,
        };
        let forces: Vec<_> = (0..n - 1)
            .map(|a| {
                Distance {
                    particles: [a, a + 1],
                    r: 0.1,
                }
                .spring(10.0, 0.1)
            })
            .collect();
        let mut cache = EnergyCache::default();
        EnergyForce::prepare(&forces, &mut cache);
        let mut f = vec![Vec3::zeros(); n];
        EnergyForce::apply_all(&forces, &mut cache, &ctx, &mut f);
        for (i, f) in f.iter().enumerate() {
            let singular = i == 100 || i == 101;
            assert_eq!(
                f.iter().all(|e| e.is_finite()),
                !singular,
                "particle {i}: {f:?}"
            );
        }
    }
}
