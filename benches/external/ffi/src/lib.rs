//! Our generated derivative code for the C harness
//! (`benches/external/derivatives_bench.c`, built with `-DWITH_OURS`):
//! [`ours_batch`] times one batch of one function and variant exactly as
//! `benches/derivatives.rs` does (the same inputs, the same cycling over
//! 256 sets, outputs into a ring through `black_box`), on the harness's own
//! clock. The harness then interleaves our batches with the SymPy and
//! CasADi ones, so that all three see the same state of a machine whose
//! speed swings between runs of separate programs.

use phasespace::prelude::*;
use std::hint::black_box;

#[allow(dead_code)] // the behaviour functions are used through their structs
#[path = "../../../support/derivatives_scene.rs"]
mod scene;
use scene::{inputs, Area, Dihedral, Dist, SETS};

extern "C" {
    /// The harness's clock: the thread's CPU time in ns.
    fn harness_thread_ns() -> f64;
}

fn now() -> f64 {
    // SAFETY: a plain C function of the harness without arguments.
    unsafe { harness_thread_ns() }
}

/// One batch of `iters` calls of variant `$v` (0 value, 1 value and
/// gradient, 2 value, gradient and Hessian) of the generated struct `$ty`
/// of `$n` particles with parameter field `$param`: ns per call. (A macro:
/// `value_gradient` and `value_gradient_hessian` are inherent methods of
/// the generated structs.)
macro_rules! batch {
    ($ty:ident, $n:literal, $param:ident, $v:expr, $iters:expr) => {{
        let sets = inputs::<$n>();
        let cs: Vec<$ty> = sets
            .iter()
            .map(|&(_, p)| $ty {
                particles: std::array::from_fn(|i| i),
                $param: p,
            })
            .collect();
        // Fixed-length views: with `k < SETS` known, the loops index
        // without bounds checks, as the C harness's arrays do.
        let sets: &[_; SETS] = sets[..].try_into().expect("SETS input sets");
        let cs: &[$ty; SETS] = cs[..].try_into().expect("SETS constraints");
        let mut k = 0usize;
        let iters: i64 = $iters;
        let t0;
        match $v {
            0 => {
                let mut ring = vec![[0.0; 1]; SETS];
                let ring: &mut [_; SETS] = (&mut ring[..]).try_into().expect("SETS outputs");
                t0 = now();
                for _ in 0..iters {
                    k = (k + 1) % SETS;
                    ring[k] = cs[k].value(&sets[k].0, 0.0);
                    black_box(&ring[k]);
                }
            }
            1 => {
                let mut ring = vec![cs[0].value_gradient(&sets[0].0, 0.0); SETS];
                let ring: &mut [_; SETS] = (&mut ring[..]).try_into().expect("SETS outputs");
                t0 = now();
                for _ in 0..iters {
                    k = (k + 1) % SETS;
                    cs[k].value_gradient_into(&sets[k].0, 0.0, &mut ring[k]);
                    black_box(&ring[k]);
                }
            }
            _ => {
                let mut ring = vec![cs[0].value_gradient_hessian(&sets[0].0, 0.0); SETS];
                let ring: &mut [_; SETS] = (&mut ring[..]).try_into().expect("SETS outputs");
                t0 = now();
                for _ in 0..iters {
                    k = (k + 1) % SETS;
                    cs[k].value_gradient_hessian_into(&sets[k].0, 0.0, &mut ring[k]);
                    black_box(&ring[k]);
                }
            }
        }
        (now() - t0) / iters.max(1) as f64
    }};
}

/// ns per call of function `f` (0 dist, 1 area, 2 dihedral), variant `v`
/// (0 val, 1 val+grad, 2 val+grad+hess), over a batch of `iters` calls.
#[no_mangle]
pub extern "C" fn ours_batch(f: i32, v: i32, iters: i64) -> f64 {
    match f {
        0 => batch!(Dist, 2, r, v, iters),
        1 => batch!(Area, 3, a0, v, iters),
        _ => batch!(Dihedral, 4, theta0, v, iters),
    }
}
