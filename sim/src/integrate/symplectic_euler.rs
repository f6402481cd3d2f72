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
use crate::{ParticleSystem, SimError};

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
        sys.compute_forces()?;
        let t = sys.time();
        let ParticleSystem {
            x,
            v,
            f,
            inv_mass,
            sx,
            sv,
            ..
        } = sys;
        for ((((x, v), f), w), (xn, vn)) in x
            .iter()
            .zip(v.iter())
            .zip(f.iter())
            .zip(inv_mass.iter())
            .zip(sx.iter_mut().zip(sv.iter_mut()))
        {
            *vn = v + f * (h * w);
            *xn = x + *vn * h;
        }
        sys.commit_stage(t + h, self.name())
    }
}
