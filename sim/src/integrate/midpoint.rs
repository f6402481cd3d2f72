//! The explicit midpoint method (second-order Runge–Kutta):
//!
//! ```text
//! k₁ = f(t, y)
//! k₂ = f(t + h/2, y + h/2 k₁)
//! y_{n+1} = y_n + h k₂
//! ```
//!
//! Order 2, two evaluations per step. Amplification `1 + z + z²/2`; on the
//! imaginary axis `|1 + ihω + (ihω)²/2| = √(1 + (hω)⁴/4) > 1`, so undamped
//! oscillations grow slowly (as `(hω)⁴`), far slower than with Euler.

const NAME: &str = "midpoint";

use super::{axpy_into, check_dt, flat_par, Buffers, Integrator, FLAT_BLOCK};
use crate::parallel::for_chunks;
use crate::{ParticleSystem, SimError};

/// Explicit midpoint.
#[derive(Clone, Debug, Default)]
pub struct Midpoint {
    buffers: Buffers,
}

impl Midpoint {
    /// A new midpoint integrator.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Integrator for Midpoint {
    fn name(&self) -> &'static str {
        NAME
    }

    fn order(&self) -> u32 {
        2
    }

    fn step(&mut self, sys: &mut ParticleSystem, h: f64) -> Result<(), SimError> {
        check_dt(h)?;
        let [y, k, tmp] = self.buffers.get(3, sys.dims()) else {
            unreachable!("three buffers requested")
        };
        let t = sys.time();
        // One entry into the thread pool for both evaluations.
        sys.with_threads(|sys, _| -> Result<(), SimError> {
            sys.get_state(y)?;
            sys.derivative_at(t, y, k)?;
            axpy_into(tmp, y, 0.5 * h, &[(1.0, k)]);
            sys.derivative_at(t + 0.5 * h, tmp, k)?;
            let k = &*k;
            for_chunks(flat_par(y.len()), [&mut y[..]], FLAT_BLOCK, &|base, [y]| {
                for (yi, ki) in y.iter_mut().zip(&k[base..]) {
                    *yi += h * ki;
                }
            });
            sys.commit_state(y, t + h, NAME)
        })
    }
}
