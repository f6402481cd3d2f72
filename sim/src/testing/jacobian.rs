//! A force's Jacobians against central differences of the force itself.
//!
//! With `f(x, v, t)` from [`force_at_state`](super::force_at_state) and the
//! blocks the force adds in [`Stiffness::Exact`] mode (Baraff and Witkin
//! 1998),
//!
//! ```text
//! ∂f_i/∂x_j .ab   against  d/dh  f_i.a (x + h e_jb, v)
//! ∂f_i/∂v_j .ab   against  d/dh  f_i.a (x, v + h e_jb)
//! ```
//!
//! for every particle pair `(i, j)` of the system and axes `a, b`, with the
//! differences of [`diff`](super::diff): first step `10⁻³` of the state's
//! feature size for positions and of `max(1, |v|)` for velocities.

// i, j, a, b index the dense Jacobians, the force and the axis names together.
#![allow(clippy::needless_range_loop)]

use super::check::{Outcome, QuantityStats};
use super::diff::{shift, Stencil};
use super::error::{CheckError, Mismatch, StateDump};
use super::probe::{force_at_state, State};
use super::sample::{feature_size, Degeneracy};
use crate::force::{Force, JacobianSink, Stiffness};
use crate::Vec3;
use nalgebra::{DMatrix, Matrix3};

const AXES: [char; 3] = ['x', 'y', 'z'];

/// Dense `3n × 3n` accumulators of `∂f/∂x` and `∂f/∂v`.
struct Dense {
    dfdx: DMatrix<f64>,
    dfdv: DMatrix<f64>,
}

impl JacobianSink for Dense {
    fn add_block(&mut self, i: usize, j: usize, dfdx: &Matrix3<f64>, dfdv: &Matrix3<f64>) {
        let n3 = self.dfdx.nrows();
        if 3 * i.max(j) + 3 > n3 {
            return; // out of range: the probe refuses such forces first
        }
        let mut bx = self.dfdx.fixed_view_mut::<3, 3>(3 * i, 3 * j);
        bx += dfdx;
        let mut bv = self.dfdv.fixed_view_mut::<3, 3>(3 * i, 3 * j);
        bv += dfdv;
    }
}

fn all_finite<'a>(it: impl IntoIterator<Item = &'a f64>) -> bool {
    it.into_iter().all(|e| e.is_finite())
}

/// Check `force`'s exact Jacobian blocks at `state` (see the module docs).
pub(crate) fn check_jacobians_at<F: Force>(
    force: &F,
    state: &State,
    drawn: Option<(usize, Option<Degeneracy>)>,
) -> Result<Outcome, CheckError> {
    let f0 = force_at_state(force, state)?;
    let n = state.x.len();
    let mut dense = Dense {
        dfdx: DMatrix::zeros(3 * n, 3 * n),
        dfdv: DMatrix::zeros(3 * n, 3 * n),
    };
    let ctx = crate::force::ForceContext {
        x: &state.x,
        v: &state.v,
        mass: &state.mass,
        t: state.t,
    };
    force.add_jacobians(&ctx, Stiffness::Exact, &mut dense);
    if !all_finite(f0.iter().flat_map(|p| p.iter())) {
        return Ok(Outcome::Singular("f"));
    }
    if !(all_finite(dense.dfdx.iter()) && all_finite(dense.dfdv.iter())) {
        return Ok(Outcome::Singular("∂f/∂x or ∂f/∂v"));
    }
    let fmax = f0.iter().fold(0.0f64, |m, p| m.max(p.amax()));
    let size = state.x.iter().fold(0.0f64, |m, p| m.max(p.amax()));
    let speed = state.v.iter().fold(0.0f64, |m, p| m.max(p.amax()));
    let on: Vec<Vec3> = {
        let mut idx: Vec<usize> = force.particles().to_vec();
        idx.sort_unstable();
        idx.dedup();
        idx.iter().map(|&i| state.x[i]).collect()
    };
    let l = feature_size(&on, size.max(1.0));
    let mut stats = vec![QuantityStats::named("∂f/∂x"), QuantityStats::named("∂f/∂v")];
    let mut unresolved = None;
    for (q, (name, jac, h0, reach)) in [
        ("∂f/∂x", &dense.dfdx, 1e-3 * l, size + l),
        ("∂f/∂v", &dense.dfdv, 1e-3 * speed.max(1.0), speed.max(1.0)),
    ]
    .into_iter()
    .enumerate()
    {
        let jmax = jac.amax();
        for j in 0..n {
            for b in 0..3 {
                let mut st = Stencil::new(
                    |h| {
                        let mut s = state.clone();
                        let target = if q == 0 { &mut s.x } else { &mut s.v };
                        let (moved, real) = shift(target[j][b], h);
                        target[j][b] = moved;
                        let mut out: Vec<f64> = match force_at_state(force, &s) {
                            Ok(f) => f.iter().flat_map(|p| p.iter().copied()).collect(),
                            Err(_) => vec![f64::NAN; 3 * n],
                        };
                        out.push(real);
                        out
                    },
                    h0,
                );
                for i in 0..n {
                    for a in 0..3 {
                        let entry = || format!("{name}[{i}][{j}].{}{}", AXES[a], AXES[b]);
                        let Some(e) = st.derivative(3 * i + a, fmax + reach * jmax) else {
                            unresolved.get_or_insert_with(entry);
                            continue;
                        };
                        let value = jac[(3 * i + a, 3 * j + b)];
                        let tol = 2.0 * e.error + 64.0 * f64::EPSILON * jmax;
                        let s = &mut stats[q];
                        s.record(tol, jmax, Some(e.step));
                        let diff = (value - e.value).abs();
                        if diff <= tol {
                            s.worst = s.worst.max(if tol > 0.0 { diff / tol } else { 0.0 });
                            continue;
                        }
                        return Err(Mismatch {
                            owner: force.kind(),
                            entry: entry(),
                            value,
                            reference: "central differences of f",
                            expected: e.value,
                            tolerance: tol,
                            step: Some((e.step, e.error)),
                            state: StateDump {
                                x: state.x.clone(),
                                v: state.v.clone(),
                                t: state.t,
                                parameters: vec![],
                                drawn,
                            },
                        }
                        .into());
                    }
                }
            }
        }
    }
    Ok(match unresolved {
        Some(entry) => Outcome::Unresolved(entry),
        None => Outcome::Checked(stats),
    })
}
