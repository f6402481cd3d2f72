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
        // The evaluation and the update run inside one entry into the
        // thread pool; the update is a map over fixed blocks of particles,
        // so its result does not depend on the threads.
        let finite = sys.with_threads(|sys, par| -> Result<bool, SimError> {
            sys.compute_forces()?;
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
            Ok(parallel::for_chunks_all(
                par,
                [&mut sx[..], &mut sv[..]],
                BLOCK,
                &|base, [xn, vn]| {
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
                },
            ))
        })?;
        sys.commit_stage_checked(t + h, self.name(), finite)
    }
}

/// Particles per block of the update when split over threads.
const BLOCK: usize = 2048;

/// `vₙ = v + h w f`, `xₙ = x + h vₙ` over one block, on the flat
/// coordinate views (so that the loop vectorises); returns whether every
/// new coordinate is finite.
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
