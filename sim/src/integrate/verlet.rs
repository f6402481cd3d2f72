//! Velocity Verlet (kick–drift–kick), with `a = f/m`:
//!
//! ```text
//! v_{n+½} = v_n + h/2 a_n
//! x_{n+1} = x_n + h v_{n+½}
//! a_{n+1} = a(x_{n+1}, ṽ_{n+1}, t_{n+1}),   ṽ_{n+1} = v_n + h a_n
//! v_{n+1} = v_{n+½} + h/2 a_{n+1}
//! ```
//!
//! Order 2, symplectic and time-reversible for velocity-independent forces,
//! where it is the classical method and needs one evaluation per step
//! (`a_{n+1}` is reused as the next step's `a_n`). Velocity-dependent forces
//! (damping, drag) are evaluated at the Euler-predicted velocity `ṽ`, whose
//! error `O(h²)` keeps the method second order (evaluating them at `v_{n+½}`
//! instead would drop it to first order). The reuse of `a_{n+1}` holds only
//! while nothing changes the system between steps (checked through
//! [`ParticleSystem::revision`]); otherwise the step starts with a fresh
//! evaluation. Stable on an oscillation for `hω < 2`.
//!
//! **Memory.** The cached `a_{n+1}` is the method's only state between
//! steps; with velocity-dependent forces it is the acceleration at the
//! *predicted* velocity `ṽ`, which a fresh evaluation at the committed
//! `v_{n+1}` would not reproduce. [`Integrator::save`] hands it out (3 numbers
//! per particle, empty when it is not current) and [`Integrator::restore`]
//! installs it for the restored system, so a resumed run is bit-identical.

use super::{check_dt, Integrator};
use crate::{ParticleSystem, SimError, Vec3};

/// Velocity Verlet.
#[derive(Clone, Debug, Default)]
pub struct VelocityVerlet {
    accel: Vec<Vec3>,
    force: Vec<Vec3>,
    /// The system revision at which `accel` is the current acceleration.
    valid_at: Option<u64>,
}

impl VelocityVerlet {
    /// A new velocity Verlet integrator.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Integrator for VelocityVerlet {
    fn name(&self) -> &'static str {
        "verlet"
    }

    fn order(&self) -> u32 {
        2
    }

    fn step(&mut self, sys: &mut ParticleSystem, h: f64) -> Result<(), SimError> {
        check_dt(h)?;
        let n = sys.len();
        let t = sys.time();
        if self.valid_at != Some(sys.revision()) || self.accel.len() != n {
            sys.compute_forces()?;
            self.accel.clear();
            self.accel
                .extend(sys.f.iter().zip(&sys.inv_mass).map(|(f, w)| f * *w));
        }
        self.valid_at = None;
        self.force.resize(n, Vec3::zeros());
        {
            let ParticleSystem { x, v, sx, sv, .. } = &mut *sys;
            for i in 0..n {
                sx[i] = x[i] + (v[i] + self.accel[i] * (0.5 * h)) * h;
                sv[i] = v[i] + self.accel[i] * h;
            }
        }
        sys.compute_stage_forces(t + h, &mut self.force)?;
        {
            let ParticleSystem {
                v, sv, inv_mass, ..
            } = &mut *sys;
            for i in 0..n {
                let a_new = self.force[i] * inv_mass[i];
                sv[i] = v[i] + (self.accel[i] + a_new) * (0.5 * h);
                self.accel[i] = a_new;
            }
        }
        sys.commit_stage(t + h, self.name())?;
        self.valid_at = Some(sys.revision());
        Ok(())
    }

    /// The cached acceleration `[a₁ₓ, a₁ᵧ, a₁_z, a₂ₓ, …]` when it is the
    /// one the next step would reuse on `sys`; empty otherwise.
    fn save(&self, sys: &ParticleSystem) -> Vec<f64> {
        if self.valid_at != Some(sys.revision()) || self.accel.len() != sys.len() {
            return Vec::new();
        }
        self.accel.iter().flat_map(|a| [a.x, a.y, a.z]).collect()
    }

    fn restore(&mut self, sys: &ParticleSystem, saved: &[f64]) -> Result<(), SimError> {
        if saved.is_empty() {
            self.valid_at = None;
            return Ok(());
        }
        if saved.len() != 3 * sys.len() {
            return Err(SimError::IntegratorMemory {
                integrator: self.name(),
                expected: "3 numbers per particle (the cached acceleration) or none",
                found: saved.len(),
            });
        }
        self.accel.clear();
        self.accel
            .extend(saved.chunks_exact(3).map(|a| Vec3::new(a[0], a[1], a[2])));
        self.valid_at = Some(sys.revision());
        Ok(())
    }
}
