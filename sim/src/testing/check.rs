//! The derivative check of a behaviour function at one state.
//!
//! With `C`, `J`, `Ċ` from [`Constraint::eval`] and `H`, `∂Ċ/∂x` from
//! [`Constraint::eval_second`] at `(x, v, t)`, and `eᵢₐ` the unit step of
//! coordinate `a` of particle slot `i`:
//!
//! ```text
//! J_k[i].a        against  d/dh  C_k(x + h eᵢₐ, t)              (C from `value`)
//! H_k[i][j].ab    against  d/dh  J_k[j].b (x + h eᵢₐ)            (J from `eval`)
//! ∂Ċ_k/∂x[i].a    against  d/dh  Ċ_k(x + h eᵢₐ, v, t)           (Ċ from `eval`)
//! Ċ_k             against  d/ds  C_k(x + s v, t + s)            (so ∂C/∂t is included)
//! H_k[i][j]       against  H_k[j][i]ᵀ
//! ```
//!
//! each derivative by central differences with a measured error (see
//! [`diff`](super::diff)), the first step `h₀ = 10⁻³ L` from the state's
//! feature size `L` (see [`sample`](super::sample)). The fused evaluations
//! must also agree with each other (`value`, `eval`, `eval_second`, and
//! where generated the lane programs on one `f64` lane: `eval_lanes` and
//! `force_lanes` against eq. 2 from `eval`) to `10⁻⁹` of the magnitude of
//! the terms involved. An entry compared with a difference quotient passes
//! when `|analytic − R| ≤ 2 e + 64 ε G`, with `e` the quotient's error
//! bound and `G` the largest entry of the same quantity at the state.

// k, i, j, a, b index C, J, H, ∂Ċ/∂x and the axis names together.
#![allow(clippy::needless_range_loop)]

use super::diff::{shift, Estimate, Stencil};
use super::error::{Mismatch, StateDump};
use super::sample::Degeneracy;
use crate::constraint::Constraint;
use crate::Vec3;

/// Relative agreement required between fused evaluations of the same
/// quantity (they may round differently, never by more).
pub(crate) const CONSISTENCY: f64 = 1e-9;

/// Stiffness and damping at which the force program is compared with eq. 2.
const KS: f64 = 3.0;
const KD: f64 = 0.7;

const AXES: [char; 3] = ['x', 'y', 'z'];

/// What was compared for one quantity, over one or many states.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantityStats {
    /// The quantity ("J", "H", "Ċ", "∂Ċ/∂x", "fused evaluations", …).
    pub name: &'static str,
    /// Entries compared.
    pub entries: usize,
    /// Smallest and largest finite-difference step used (`None` for
    /// comparisons without differences).
    pub steps: Option<(f64, f64)>,
    /// Largest tolerance, relative to the largest entry of the quantity
    /// at its state.
    pub max_relative_tolerance: f64,
    /// Largest `|difference| / tolerance` seen (below 1: passed).
    pub worst: f64,
}

impl QuantityStats {
    pub(crate) fn named(name: &'static str) -> Self {
        Self::new(name)
    }

    /// Count one comparison at tolerance `tol` (quantity scale `scale`,
    /// step `step`).
    pub(crate) fn record(&mut self, tol: f64, scale: f64, step: Option<f64>) {
        self.entries += 1;
        if let Some(h) = step {
            self.steps = Some(self.steps.map_or((h, h), |(a, b)| (a.min(h), b.max(h))));
        }
        if scale > 0.0 {
            self.max_relative_tolerance = self.max_relative_tolerance.max(tol / scale);
        }
    }

    fn new(name: &'static str) -> Self {
        Self {
            name,
            entries: 0,
            steps: None,
            max_relative_tolerance: 0.0,
            worst: 0.0,
        }
    }

    pub(crate) fn merge(&mut self, o: &QuantityStats) {
        self.entries += o.entries;
        self.steps = match (self.steps, o.steps) {
            (Some((a, b)), Some((c, d))) => Some((a.min(c), b.max(d))),
            (a, b) => a.or(b),
        };
        self.max_relative_tolerance = self.max_relative_tolerance.max(o.max_relative_tolerance);
        self.worst = self.worst.max(o.worst);
    }
}

/// The result of the check at one state that found no mismatch.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Every entry was compared and agreed.
    Checked(Vec<QuantityStats>),
    /// The code under test gave a non-finite value here (a singular point):
    /// nothing was compared. Names the first non-finite quantity.
    Singular(&'static str),
    /// No step resolved the derivative of this entry (a kink, branch
    /// switch or singular point inside every stencil); the others agreed.
    Unresolved(String),
}

/// Check every derivative of `c` at one state (see the module docs).
///
/// Returns the first entry that disagrees, naming it, its value, the
/// reference value and the state.
///
/// ```
/// use phasespace_sim::constraint::Distance;
/// use phasespace_sim::testing::{check_state, Outcome};
/// use phasespace_sim::Vec3;
///
/// let d = Distance { particles: [0, 1], r: 0.5 };
/// let x = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.2, -0.3)];
/// let v = [Vec3::new(0.1, 0.0, 0.0), Vec3::zeros()];
/// assert!(matches!(check_state(&d, &x, &v, 0.0), Ok(Outcome::Checked(_))));
/// ```
pub fn check_state<C: Constraint<N, D>, const N: usize, const D: usize>(
    c: &C,
    x: &[Vec3; N],
    v: &[Vec3; N],
    t: f64,
) -> Result<Outcome, Box<Mismatch>> {
    check_drawn(c, x, v, t, None)
}

fn max_abs(it: impl IntoIterator<Item = f64>) -> f64 {
    it.into_iter().fold(0.0, |m, e| m.max(e.abs()))
}

struct Ctx<'a, C, const N: usize, const D: usize> {
    dim: std::marker::PhantomData<[f64; D]>,
    c: &'a C,
    x: &'a [Vec3; N],
    v: &'a [Vec3; N],
    t: f64,
    drawn: Option<(usize, Option<Degeneracy>)>,
    stats: Vec<QuantityStats>,
    unresolved: Option<String>,
}

impl<C: Constraint<N, D>, const N: usize, const D: usize> Ctx<'_, C, N, D> {
    fn dump(&self) -> StateDump {
        StateDump {
            x: self.x.to_vec(),
            v: self.v.to_vec(),
            t: self.t,
            parameters: C::PARAMETERS
                .iter()
                .copied()
                .zip(self.c.parameters())
                .collect(),
            drawn: self.drawn,
        }
    }

    fn stat(&mut self, name: &'static str) -> &mut QuantityStats {
        if let Some(i) = self.stats.iter().position(|s| s.name == name) {
            return &mut self.stats[i];
        }
        self.stats.push(QuantityStats::new(name));
        self.stats.last_mut().expect("pushed")
    }

    /// Compare `value` with `expected` to `tol`; `scale` is the quantity's
    /// largest entry (for the relative tolerance reported).
    #[allow(clippy::too_many_arguments)] // one comparison's whole record
    fn compare(
        &mut self,
        quantity: &'static str,
        entry: impl FnOnce() -> String,
        value: f64,
        reference: &'static str,
        expected: f64,
        tol: f64,
        scale: f64,
        step: Option<(f64, f64)>,
    ) -> Result<(), Box<Mismatch>> {
        let diff = (value - expected).abs();
        let s = self.stat(quantity);
        s.record(tol, scale, step.map(|(h, _)| h));
        if diff <= tol {
            // NaN never gets here: `diff <= tol` is false for it.
            s.worst = s.worst.max(if tol > 0.0 { diff / tol } else { 0.0 });
            return Ok(());
        }
        s.worst = f64::INFINITY;
        Err(Box::new(Mismatch {
            owner: C::NAME,
            entry: entry(),
            value,
            reference,
            expected,
            tolerance: tol,
            step,
            state: self.dump(),
        }))
    }

    /// Compare `value` with a difference quotient (or note it unresolved).
    fn against_fd(
        &mut self,
        quantity: &'static str,
        entry: impl Fn() -> String,
        value: f64,
        reference: &'static str,
        estimate: Option<Estimate>,
        family: f64,
    ) -> Result<(), Box<Mismatch>> {
        let Some(e) = estimate else {
            if self.unresolved.is_none() {
                self.unresolved = Some(entry());
            }
            return Ok(());
        };
        let tol = 2.0 * e.error + 64.0 * f64::EPSILON * family;
        self.compare(
            quantity,
            entry,
            value,
            reference,
            e.value,
            tol,
            family,
            Some((e.step, e.error)),
        )
    }
}

pub(crate) fn check_drawn<C: Constraint<N, D>, const N: usize, const D: usize>(
    c: &C,
    x: &[Vec3; N],
    v: &[Vec3; N],
    t: f64,
    drawn: Option<(usize, Option<Degeneracy>)>,
) -> Result<Outcome, Box<Mismatch>> {
    let value = c.value(x, t);
    let e = c.eval(x, v, t);
    let (e2, s) = c.eval_second(x, v, t);
    if !value.iter().all(|c| c.is_finite()) {
        return Ok(Outcome::Singular("C"));
    }
    if !e.is_finite() {
        return Ok(Outcome::Singular("C, J or Ċ"));
    }
    if !(e2.is_finite() && s.is_finite()) {
        return Ok(Outcome::Singular("H or ∂Ċ/∂x"));
    }
    let mut cx = Ctx {
        dim: std::marker::PhantomData,
        c,
        x,
        v,
        t,
        drawn,
        stats: Vec::new(),
        unresolved: None,
    };

    // Magnitudes: positions, and the largest entry of each quantity.
    let size = max_abs(x.iter().flat_map(|p| p.iter().copied()));
    let speed = max_abs(v.iter().flat_map(|p| p.iter().copied()));
    let l = super::sample::feature_size(x, size.max(1.0));
    let reach = size + l;
    let cmax: [f64; D] = std::array::from_fn(|k| e.c[k].abs());
    let jmax: [f64; D] =
        std::array::from_fn(|k| max_abs(e.jac[k].iter().flat_map(|g| g.iter().copied())));
    let hmax: [f64; D] = std::array::from_fn(|k| {
        max_abs(s.hess[k].iter().flatten().flat_map(|m| m.iter().copied()))
    });
    let cdmax: [f64; D] = std::array::from_fn(|k| e.cdot[k].abs());
    let dcmax: [f64; D] =
        std::array::from_fn(|k| max_abs(s.dcdot_dx[k].iter().flat_map(|g| g.iter().copied())));

    // The fused evaluations agree with each other.
    let fused = "fused evaluations";
    for k in 0..D {
        let tc = CONSISTENCY * (cmax[k] + reach * jmax[k]);
        let tj = CONSISTENCY * (jmax[k] + reach * hmax[k]);
        let td = CONSISTENCY * (cdmax[k] + reach * dcmax[k] + speed * jmax[k]);
        let g = cmax[k] + reach * jmax[k];
        cx.compare(
            fused,
            || format!("C[{k}] of value"),
            value[k],
            "eval",
            e.c[k],
            tc,
            g,
            None,
        )?;
        cx.compare(
            fused,
            || format!("C[{k}] of eval_second"),
            e2.c[k],
            "eval",
            e.c[k],
            tc,
            g,
            None,
        )?;
        cx.compare(
            fused,
            || format!("Ċ[{k}] of eval_second"),
            e2.cdot[k],
            "eval",
            e.cdot[k],
            td,
            g,
            None,
        )?;
        for i in 0..N {
            for a in 0..3 {
                cx.compare(
                    fused,
                    || format!("J[{k}][{i}].{} of eval_second", AXES[a]),
                    e2.jac[k][i][a],
                    "eval",
                    e.jac[k][i][a],
                    tj,
                    jmax[k],
                    None,
                )?;
            }
        }
        // H_kij = H_kjiᵀ.
        for i in 0..N {
            for j in 0..N {
                for a in 0..3 {
                    for b in 0..3 {
                        cx.compare(
                            "H symmetry",
                            || format!("H[{k}][{i}][{j}].{}{}", AXES[a], AXES[b]),
                            s.hess[k][i][j][(a, b)],
                            "the transposed block H[k][j][i]ᵀ",
                            s.hess[k][j][i][(b, a)],
                            CONSISTENCY * hmax[k],
                            hmax[k],
                            None,
                        )?;
                    }
                }
            }
        }
    }

    // The lane programs, on one f64 lane.
    let arr = |s: &[Vec3; N]| s.map(|p| [p.x, p.y, p.z]);
    let (xa, va) = (arr(x), arr(v));
    if let Some(le) = C::eval_lanes::<f64>(|p| c.parameter(p), &xa, &va, t) {
        for k in 0..D {
            let tc = CONSISTENCY * (cmax[k] + reach * jmax[k]);
            let tj = CONSISTENCY * (jmax[k] + reach * hmax[k]);
            let td = CONSISTENCY * (cdmax[k] + reach * dcmax[k] + speed * jmax[k]);
            let lanes = "lane programs";
            cx.compare(
                lanes,
                || format!("C[{k}] of eval_lanes"),
                le.c[k],
                "eval",
                e.c[k],
                tc,
                cmax[k],
                None,
            )?;
            cx.compare(
                lanes,
                || format!("Ċ[{k}] of eval_lanes"),
                le.cdot[k],
                "eval",
                e.cdot[k],
                td,
                cdmax[k],
                None,
            )?;
            for i in 0..N {
                for a in 0..3 {
                    cx.compare(
                        lanes,
                        || format!("J[{k}][{i}].{} of eval_lanes", AXES[a]),
                        le.jac[k][i][a],
                        "eval",
                        e.jac[k][i][a],
                        tj,
                        jmax[k],
                        None,
                    )?;
                }
            }
        }
    }
    if let Some(terms) = C::force_lanes::<f64>(|p| c.parameter(p), KS, KD, &xa, &va, t) {
        let mut want = [Vec3::zeros(); N];
        let mut mag = 0.0;
        for k in 0..D {
            let sk = -KS * e.c[k] - KD * e.cdot[k];
            for i in 0..N {
                want[i] += e.jac[k][i] * sk;
            }
            mag += (KS * (cmax[k] + reach * jmax[k])
                + KD * (cdmax[k] + reach * dcmax[k] + speed * jmax[k]))
                * (jmax[k] + reach * hmax[k]);
        }
        for i in 0..N {
            for a in 0..3 {
                cx.compare(
                    "lane programs",
                    || format!("force_lanes f[{i}].{} (ks = {KS}, kd = {KD})", AXES[a]),
                    terms[i][a],
                    "eq. 2 from eval",
                    want[i][a],
                    CONSISTENCY * mag,
                    mag,
                    None,
                )?;
            }
        }
    }

    // Derivatives against central differences, one coordinate at a time.
    let h0 = 1e-3 * l;
    for i in 0..N {
        for a in 0..3 {
            let mut st = Stencil::new(
                |h| {
                    let mut y = *x;
                    let (moved, real) = shift(x[i][a], h);
                    y[i][a] = moved;
                    let ev = c.eval(&y, v, t);
                    let mut out = Vec::with_capacity(D * (3 * N + 2) + 1);
                    out.extend(c.value(&y, t));
                    out.extend(ev.jac.iter().flatten().flat_map(|g| g.iter().copied()));
                    out.extend(ev.cdot);
                    out.push(real);
                    out
                },
                h0,
            );
            for k in 0..D {
                let est = st.derivative(k, reach * jmax[k]);
                cx.against_fd(
                    "J",
                    || format!("J[{k}][{i}].{}", AXES[a]),
                    e.jac[k][i][a],
                    "central differences of C",
                    est,
                    jmax[k],
                )?;
                for j in 0..N {
                    for b in 0..3 {
                        let est = st.derivative(D + (k * N + j) * 3 + b, jmax[k] + reach * hmax[k]);
                        cx.against_fd(
                            "H",
                            || format!("H[{k}][{i}][{j}].{}{}", AXES[a], AXES[b]),
                            s.hess[k][i][j][(a, b)],
                            "central differences of J",
                            est,
                            hmax[k],
                        )?;
                    }
                }
                let est = st.derivative(
                    D + D * 3 * N + k,
                    cdmax[k] + reach * dcmax[k] + speed * jmax[k],
                );
                cx.against_fd(
                    "∂Ċ/∂x",
                    || format!("∂Ċ/∂x[{k}][{i}].{}", AXES[a]),
                    s.dcdot_dx[k][i][a],
                    "central differences of Ċ",
                    est,
                    dcmax[k],
                )?;
            }
        }
    }

    // Ċ along the motion: d/ds C(x + s v, t + s).
    let s0 = h0 / speed.max(1.0);
    let mut st = Stencil::new(
        |s| {
            let y: [Vec3; N] = std::array::from_fn(|i| x[i] + v[i] * s);
            let mut out: Vec<f64> = c.value(&y, t + s).to_vec();
            out.push(s);
            out
        },
        s0,
    );
    for k in 0..D {
        let est = st.derivative(k, reach * jmax[k] * speed.max(1.0));
        cx.against_fd(
            "Ċ",
            || format!("Ċ[{k}]"),
            e.cdot[k],
            "central differences of C(x + s v, t + s)",
            est,
            cdmax[k].max(jmax[k] * speed),
        )?;
    }

    Ok(match cx.unresolved {
        Some(entry) => Outcome::Unresolved(entry),
        None => Outcome::Checked(cx.stats),
    })
}
