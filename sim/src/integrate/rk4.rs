//! The classical fourth-order Runge–Kutta method:
//!
//! ```text
//! k₁ = f(t, y),              k₂ = f(t + h/2, y + h/2 k₁)
//! k₃ = f(t + h/2, y + h/2 k₂), k₄ = f(t + h, y + h k₃)
//! y_{n+1} = y_n + h/6 (k₁ + 2k₂ + 2k₃ + k₄)
//! ```
//!
//! Order 4, four evaluations per step. Its stability region reaches
//! `|hω| ≤ 2√2 ≈ 2.83` on the imaginary axis, where it is slightly
//! dissipative: undamped oscillations lose energy as `(hω)⁶`.

const NAME: &str = "rk4";

use super::{axpy_into, check_dt, flat_par, Buffers, Integrator, FLAT_BLOCK};
use crate::parallel::for_chunks;
use crate::{ParticleSystem, SimError};

/// Classical RK4.
#[derive(Clone, Debug, Default)]
pub struct Rk4 {
    buffers: Buffers,
}

impl Rk4 {
    /// A new RK4 integrator.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Integrator for Rk4 {
    fn name(&self) -> &'static str {
        NAME
    }

    fn order(&self) -> u32 {
        4
    }

    fn step(&mut self, sys: &mut ParticleSystem, h: f64) -> Result<(), SimError> {
        check_dt(h)?;
        let [y, k1, k2, k3, k4, tmp] = self.buffers.get(6, sys.dims()) else {
            unreachable!("six buffers requested")
        };
        let t = sys.time();
        // One entry into the thread pool for the four evaluations.
        sys.with_threads(|sys, _| -> Result<(), SimError> {
            sys.get_state(y)?;
            sys.derivative_at(t, y, k1)?;
            axpy_into(tmp, y, 0.5 * h, &[(1.0, k1)]);
            sys.derivative_at(t + 0.5 * h, tmp, k2)?;
            axpy_into(tmp, y, 0.5 * h, &[(1.0, k2)]);
            sys.derivative_at(t + 0.5 * h, tmp, k3)?;
            axpy_into(tmp, y, h, &[(1.0, k3)]);
            sys.derivative_at(t + h, tmp, k4)?;
            let s = h / 6.0;
            let (k1, k2, k3, k4) = (&*k1, &*k2, &*k3, &*k4);
            for_chunks(flat_par(y.len()), [&mut y[..]], FLAT_BLOCK, &|base, [y]| {
                for (j, yi) in y.iter_mut().enumerate() {
                    let i = base + j;
                    *yi += s * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
                }
            });
            sys.commit_state(y, t + h, NAME)
        })
    }
}
