//! Semi-implicit (symplectic) Euler, the cloth scene's integrator:
//!
//! ```text
//! v_{n+1} = v_n + h f(x_n, v_n, t_n) / m
//! x_{n+1} = x_n + h v_{n+1}
//! ```
//!
//! Order 1, one evaluation per step, symplectic: on a conservative system
//! the energy error stays bounded (it oscillates, with no secular growth)
//! for `hω < 2`, where `ω` is the highest frequency of the system. Works on
//! the structured view directly (no phase-space copies): one pass over the
//! particles after the forces.

use super::{check_dt, Integrator};
use crate::layout::{flat, flat_mut};
use crate::parallel;
use crate::{ParticleSystem, SimError, Vec3};

/// Semi-implicit Euler.
#[derive(Clone, Debug, Default)]
pub struct SymplecticEuler;

impl SymplecticEuler {
    /// A new semi-implicit Euler integrator.
    pub fn new() -> Self {
        Self
    }
}

impl Integrator for SymplecticEuler {
    fn name(&self) -> &'static str {
        "symplectic-euler"
    }

    fn order(&self) -> u32 {
        1
    }

    fn step(&mut self, sys: &mut ParticleSystem, h: f64) -> Result<(), SimError> {
        check_dt(h)?;
        let t = sys.time();
        // The forces' finiteness check is left to the update: a non-finite
        // force on any particle makes its new velocity non-finite (a
        // controlled particle's too, as 0 · ∞ is NaN). Only then are the
        // forces checked, which names a singular force or zeroes the forces
        // on controlled particles, and the update is redone: the same
        // result as checking first, without a pass over the forces on
        // every step.
        //
        // Where the forces allow it (gravity, drag and a grid of springs),
        // each part of the particles is updated right after its forces are
        // complete, while they are in the cache
        // (`ParticleSystem::forces_then`, on the system's hot team of
        // threads): the same bits.
        let fused = sys.forces_then(&|[x, v, f], w, [xn, vn]| update(x, v, f, w, h, xn, vn));
        let finite = match fused {
            Some(true) => true,
            // Otherwise the evaluation (or the redone update) and the
            // update run inside one entry into the thread pool; the update
            // is a map over fixed blocks of particles, so its result does
            // not depend on the threads.
            _ => sys.with_threads(|sys, par| -> Result<bool, SimError> {
                if fused.is_none() {
                    sys.compute_forces_checked(false)?;
                    if update_all(sys, par, h) {
                        return Ok(true);
                    }
                }
                sys.check_forces()?;
                Ok(update_all(sys, par, h))
            })?,
        };
        sys.commit_stage_checked(t + h, self.name(), finite)
    }
}

/// The update of every particle from the accumulated forces into the
/// stage buffers; whether every new coordinate is finite.
fn update_all(sys: &mut ParticleSystem, par: parallel::Par, h: f64) -> bool {
    let ParticleSystem {
        x,
        v,
        f,
        inv_mass,
        sx,
        sv,
        ..
    } = sys;
    let (x, v, f, w) = (&x[..], &v[..], &f[..], &inv_mass[..]);
    let par = par.at_least(x.len(), 2 * BLOCK);
    parallel::for_chunks_all(par, [&mut sx[..], &mut sv[..]], BLOCK, &|base, [xn, vn]| {
        let end = base + xn.len();
        update(
            &x[base..end],
            &v[base..end],
            &f[base..end],
            &w[base..end],
            h,
            xn,
            vn,
        )
    })
}

/// Particles per block of the update when split over threads.
const BLOCK: usize = 2048;

/// `vₙ = v + h w f`, `xₙ = x + h vₙ` over one block; returns whether every
/// new coordinate is finite. With AVX-512, eight particles (three
/// registers of each array) at a time; otherwise the portable loop. Both
/// compute the same bits.
#[inline]
fn update(
    x: &[Vec3],
    v: &[Vec3],
    f: &[Vec3],
    w: &[f64],
    h: f64,
    xn: &mut [Vec3],
    vn: &mut [Vec3],
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if crate::layout::avx512::available() {
        // SAFETY: AVX-512F is present, checked just above.
        return unsafe { update_avx512(x, v, f, w, h, xn, vn) };
    }
    #[cfg(target_arch = "x86_64")]
    if crate::layout::avx2::available() {
        // SAFETY: AVX2 and FMA are present, checked just above.
        return unsafe { update_avx2(x, v, f, w, h, xn, vn) };
    }
    update_portable(x, v, f, w, h, xn, vn)
}

/// [`update`] eight particles at a time: `h w` of eight particles expanded
/// to the three registers their coordinates fill
/// ([`crate::layout::avx512`]), the same multiplications and additions as
/// the portable loop (no fusion), the rest of the block by the portable
/// loop.
///
/// # Safety
/// AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn update_avx512(
    x: &[Vec3],
    v: &[Vec3],
    f: &[Vec3],
    w: &[f64],
    h: f64,
    xn: &mut [Vec3],
    vn: &mut [Vec3],
) -> bool {
    use crate::layout::avx512::expand3;
    use std::arch::x86_64::*;
    let n = [x.len(), v.len(), f.len(), w.len(), xn.len(), vn.len()]
        .into_iter()
        .min()
        .unwrap_or(0);
    let full = n / 8 * 8;
    let (xs, vs, fs) = (flat(x), flat(v), flat(f));
    let (xns, vns) = (flat_mut(xn).as_mut_ptr(), flat_mut(vn).as_mut_ptr());
    let hh = _mm512_set1_pd(h);
    let zero = _mm512_setzero_pd();
    let mut check = zero;
    // The loads of the next eight particles are issued before the stores
    // of these eight (software pipelining): a load issued after a store
    // to an address equal in its low 12 bits waits for the store (4K
    // aliasing). The system's arrays start at distinct page offsets
    // (layout::PageVec), the pipelining covers arrays that do not.
    // SAFETY (all loads): k + 8 ≤ full ≤ n, so 8 numbers from k in w and
    // 24 from 3k in the coordinate views.
    let group = |k: usize| unsafe {
        let at = |r: usize| 3 * k + 8 * r;
        (
            _mm512_loadu_pd(w.as_ptr().add(k)),
            [0, 1, 2].map(|r| _mm512_loadu_pd(xs.as_ptr().add(at(r)))),
            [0, 1, 2].map(|r| _mm512_loadu_pd(vs.as_ptr().add(at(r)))),
            [0, 1, 2].map(|r| _mm512_loadu_pd(fs.as_ptr().add(at(r)))),
        )
    };
    if full > 0 {
        let mut next = group(0);
        for k in (0..full).step_by(8) {
            let (wk, xk, vk, fk) = next;
            if k + 8 < full {
                next = group(k + 8);
            }
            let hw = expand3(_mm512_mul_pd(hh, wk));
            for r in 0..3 {
                let vc = _mm512_add_pd(vk[r], _mm512_mul_pd(fk[r], hw[r]));
                let xc = _mm512_add_pd(xk[r], _mm512_mul_pd(vc, hh));
                // SAFETY: 24 numbers from 3k in both outputs (k + 8 ≤ n).
                unsafe {
                    _mm512_storeu_pd(vns.add(3 * k + 8 * r), vc);
                    _mm512_storeu_pd(xns.add(3 * k + 8 * r), xc);
                }
                // x · 0 is 0 for finite x and NaN otherwise.
                check = _mm512_add_pd(check, _mm512_mul_pd(_mm512_add_pd(vc, xc), zero));
            }
        }
    }
    let finite = _mm512_reduce_add_pd(check) == 0.0;
    let tail = update_portable(
        &x[full..n],
        &v[full..n],
        &f[full..n],
        &w[full..n],
        h,
        &mut xn[full..n],
        &mut vn[full..n],
    );
    finite && tail
}

/// [`update`] four particles at a time with AVX2 (three registers of each
/// array, `h w` expanded by [`crate::layout::avx2`]), the same
/// multiplications and additions as the portable loop (no fusion), the
/// rest of the block by the portable loop.
///
/// # Safety
/// AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn update_avx2(
    x: &[Vec3],
    v: &[Vec3],
    f: &[Vec3],
    w: &[f64],
    h: f64,
    xn: &mut [Vec3],
    vn: &mut [Vec3],
) -> bool {
    use crate::layout::avx2::expand3;
    use std::arch::x86_64::*;
    let n = [x.len(), v.len(), f.len(), w.len(), xn.len(), vn.len()]
        .into_iter()
        .min()
        .unwrap_or(0);
    let full = n / 4 * 4;
    let (xs, vs, fs) = (flat(x), flat(v), flat(f));
    let (xns, vns) = (flat_mut(xn).as_mut_ptr(), flat_mut(vn).as_mut_ptr());
    let hh = _mm256_set1_pd(h);
    let zero = _mm256_setzero_pd();
    let mut check = zero;
    for k in (0..full).step_by(4) {
        // SAFETY: k + 4 ≤ full ≤ n: 4 numbers from k in w, 12 from 3k in
        // every coordinate view.
        unsafe {
            let hw = expand3(_mm256_mul_pd(hh, _mm256_loadu_pd(w.as_ptr().add(k))));
            for (r, hw) in hw.into_iter().enumerate() {
                let at = 3 * k + 4 * r;
                let (xk, vk, fk) = (
                    _mm256_loadu_pd(xs.as_ptr().add(at)),
                    _mm256_loadu_pd(vs.as_ptr().add(at)),
                    _mm256_loadu_pd(fs.as_ptr().add(at)),
                );
                let vc = _mm256_add_pd(vk, _mm256_mul_pd(fk, hw));
                let xc = _mm256_add_pd(xk, _mm256_mul_pd(vc, hh));
                _mm256_storeu_pd(vns.add(at), vc);
                _mm256_storeu_pd(xns.add(at), xc);
                // x · 0 is 0 for finite x and NaN otherwise.
                check = _mm256_add_pd(check, _mm256_mul_pd(_mm256_add_pd(vc, xc), zero));
            }
        }
    }
    let mut lanes = [0.0; 4];
    // SAFETY: 4 numbers.
    unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), check) };
    let finite = lanes.iter().sum::<f64>() == 0.0;
    let tail = update_portable(
        &x[full..n],
        &v[full..n],
        &f[full..n],
        &w[full..n],
        h,
        &mut xn[full..n],
        &mut vn[full..n],
    );
    finite && tail
}

/// [`update`] on the flat coordinate views (so that the loop vectorises
/// for the baseline instruction set).
#[inline]
fn update_portable(
    x: &[Vec3],
    v: &[Vec3],
    f: &[Vec3],
    w: &[f64],
    h: f64,
    xn: &mut [Vec3],
    vn: &mut [Vec3],
) -> bool {
    let (x, v, f) = (flat(x), flat(v), flat(f));
    let (xn, vn) = (flat_mut(xn), flat_mut(vn));
    let mut check = [0.0f64; 3];
    for (((((x, v), f), w), xn), vn) in x
        .chunks_exact(3)
        .zip(v.chunks_exact(3))
        .zip(f.chunks_exact(3))
        .zip(w)
        .zip(xn.chunks_exact_mut(3))
        .zip(vn.chunks_exact_mut(3))
    {
        let hw = h * w;
        for c in 0..3 {
            let vc = v[c] + f[c] * hw;
            let xc = x[c] + vc * h;
            vn[c] = vc;
            xn[c] = xc;
            // x · 0 is 0 for finite x and NaN otherwise (layout::all_finite).
            check[c] += (vc + xc) * 0.0;
        }
    }
    check.iter().sum::<f64>() == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::force::{Force, ForceContext, Gravity};

    /// A force that is infinite on one particle and zero elsewhere.
    #[derive(Clone, Debug)]
    struct Infinite([usize; 1]);

    impl Force for Infinite {
        type Cache = ();
        fn kind(&self) -> &'static str {
            "infinite"
        }
        fn particles(&self) -> &[usize] {
            &self.0
        }
        fn apply(&self, _ctx: &ForceContext, f: &mut [Vec3]) {
            f[self.0[0]].x += f64::INFINITY;
        }
    }

    /// Two particles under gravity, particle 0 fixed.
    fn system() -> ParticleSystem {
        let mut sys = ParticleSystem::new();
        sys.add_particle(1.0, Vec3::new(0.0, 1.0, 0.0), Vec3::zeros())
            .unwrap();
        sys.add_particle(2.0, Vec3::new(1.0, 2.0, 0.0), Vec3::new(0.5, 0.0, 0.0))
            .unwrap();
        sys.fix(0).unwrap();
        sys.add_force(Gravity::new(Vec3::new(0.0, -9.81, 0.0)))
            .unwrap();
        sys
    }

    #[test]
    fn the_deferred_force_check_drops_non_finite_forces_on_controlled_particles() {
        let mut plain = system();
        let mut with_bad = system();
        with_bad.add_force(Infinite([0])).unwrap();
        let mut integrator = SymplecticEuler::new();
        for _ in 0..10 {
            integrator.step(&mut plain, 0.01).unwrap();
            integrator.step(&mut with_bad, 0.01).unwrap();
        }
        assert_eq!(plain.positions(), with_bad.positions());
        assert_eq!(plain.velocities(), with_bad.velocities());
    }

    /// The cloth-64 scene takes the fused path (forces and update part by
    /// part, `ParticleSystem::forces_then`); with an idle mouse spring
    /// (which adds nothing) it takes the separate passes. Both give the same
    /// bits, on one thread and on two.
    #[test]
    fn the_fused_step_gives_the_bits_of_the_separate_passes() {
        use crate::force::MouseSpring;
        use crate::parallel::Threads;
        use crate::scenes::cloth::{Cloth, DT};
        let scene = Cloth::new(64).unwrap();
        let bits = |sys: &ParticleSystem| -> Vec<u64> {
            let (x, v) = (sys.positions(), sys.velocities());
            x.iter()
                .chain(v)
                .flat_map(|p| p.iter().map(|e| e.to_bits()).collect::<Vec<_>>())
                .collect()
        };
        let start = bits(&scene.system());
        let mut results = Vec::new();
        for threads in [Threads::Single, Threads::Count(2)] {
            for idle_mouse in [false, true] {
                let mut sys = scene.system();
                sys.set_threads(threads).unwrap();
                if idle_mouse {
                    let mut mouse = MouseSpring::new(0, Vec3::zeros(), 100.0, 1.0);
                    mouse.active = false;
                    sys.add_force(mouse).unwrap();
                }
                let fused = sys.clone().forces_then(&|_, _, _| true);
                assert_eq!(fused.is_some(), !idle_mouse, "which path is taken");
                let mut integrator = SymplecticEuler::new();
                for _ in 0..200 {
                    integrator.step(&mut sys, DT).unwrap();
                }
                results.push(bits(&sys));
            }
        }
        assert_ne!(results[0], start, "the cloth moved");
        assert!(
            results.iter().all(|r| *r == results[0]),
            "paths or threads differ"
        );
        // The fused step on two threads cut the particles into a share per
        // thread (whatever the threads' speeds, each keeps its floor).
        let mut sys = scene.system();
        sys.set_threads(Threads::Count(2)).unwrap();
        assert!(sys.thread_shares().is_empty(), "no step yet");
        let mut integrator = SymplecticEuler::new();
        for _ in 0..20 {
            integrator.step(&mut sys, DT).unwrap();
        }
        let shares = sys.thread_shares();
        // (Without the `parallel` feature everything runs on one thread.)
        let threads = if cfg!(feature = "parallel") { 2 } else { 1 };
        assert_eq!(shares.len(), threads, "{shares:?}");
        assert!(
            shares.iter().all(|s| (0.125..=1.0).contains(s)),
            "{shares:?}"
        );
    }

    #[test]
    fn the_deferred_force_check_names_a_non_finite_force_on_a_free_particle() {
        let mut sys = system();
        sys.add_force(Infinite([1])).unwrap();
        let (x, v) = (sys.positions().to_vec(), sys.velocities().to_vec());
        match SymplecticEuler::new().step(&mut sys, 0.01) {
            Err(SimError::SingularForce {
                force, particles, ..
            }) => {
                assert_eq!(force, "infinite");
                assert_eq!(particles, vec![1]);
            }
            other => panic!("expected SingularForce, got {other:?}"),
        }
        assert_eq!((sys.positions(), sys.velocities()), (&x[..], &v[..]));
        assert_eq!(sys.time(), 0.0);
    }
}
