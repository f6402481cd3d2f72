//! Explicit (forward) Euler: `y_{n+1} = y_n + h f(t_n, y_n)`.
//!
//! Order 1, one evaluation per step. On an undamped oscillation
//! (`λ = ±iω`) the amplification `|1 + ihω| = √(1 + h²ω²) > 1` for every
//! `h`: the energy grows every step. With damping `ζ` it is stable only for
//! `h < 2ζ/ω` (roughly). Included as the baseline of the reference notes.

const NAME: &str = "euler";

use super::{check_dt, Buffers, Integrator};
use crate::{ParticleSystem, SimError};

/// Explicit Euler.
#[derive(Clone, Debug, Default)]
pub struct Euler {
    buffers: Buffers,
}

impl Euler {
    /// A new explicit Euler integrator.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Integrator for Euler {
    fn name(&self) -> &'static str {
        NAME
    }

    fn order(&self) -> u32 {
        1
    }

    fn step(&mut self, sys: &mut ParticleSystem, h: f64) -> Result<(), SimError> {
        check_dt(h)?;
        let [y, k] = self.buffers.get(2, sys.dims()) else {
            unreachable!("two buffers requested")
        };
        let t = sys.time();
        sys.get_state(y)?;
        sys.derivative_at(t, y, k)?;
        for (yi, ki) in y.iter_mut().zip(k.iter()) {
            *yi += h * ki;
        }
        sys.commit_state(y, t + h, NAME)
    }
}
