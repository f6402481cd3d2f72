//! Symbolic differentiation on the DAG.
//!
//! Every rule lives in one exhaustive `match` over node kinds, [`partials`]:
//! the local partial derivative `∂u/∂c` of a node `u` with respect to each of
//! its children `c`. There is no `_ =>` arm, so a new operator does not
//! compile without its rule.
//!
//! ```text
//! u = a + b      ∂u/∂a = 1            ∂u/∂b = 1
//! u = a · b      ∂u/∂a = b            ∂u/∂b = a
//! u = −a         −1
//! u = 1/a        −u²
//! u = √a         ½ · 1/u
//! u = eᵃ         u
//! u = ln a       1/a
//! u = sin a      cos a                u = cos a     −sin a
//! u = tan a      1 + u²
//! u = sinh a     cosh a               u = cosh a    sinh a
//! u = tanh a     1 − u²
//! u = asin a     1/√(1 − a²)          u = acos a    −1/√(1 − a²)
//! u = atan a     1/(1 + a²)
//! u = atan2(y,x) ∂u/∂y = x/(x²+y²)    ∂u/∂x = −y/(x²+y²)
//! u = aⁿ         n aⁿ⁻¹
//! u = aᵇ         ∂u/∂a = b aᵇ⁻¹       ∂u/∂b = u ln a
//! u = |a|        if a ≥ 0 { 1 } else { −1 }
//! u = if p { s } else { e }    ∂u/∂s = if p { 1 } else { 0 },  ∂u/∂e = if p { 0 } else { 1 }
//! ```
//!
//! (The comparison of a `Select` is piecewise constant: no partial.) The
//! smart constructors turn `(if p {1} else {0}) · ds + (if p {0} else {1}) · de`
//! into `if p { ds } else { de }`.
//!
//! Two modes are built on the rules:
//!
//! * [`gradient`], reverse mode: adjoints `ū = ∂C/∂u` are accumulated from
//!   the root down, `c̄ += ū · ∂u/∂c`, so the whole gradient costs a small
//!   multiple of `C` and shares its subexpressions between components.
//! * [`Forward`], forward mode with respect to one variable:
//!   `du = Σ_c ∂u/∂c · dc`, memoised per node. Second derivatives are the
//!   forward derivatives of the gradient's nodes ("forward over reverse").
//!
//! Children whose derivative is structurally zero are skipped before any
//! partial is built, so zero terms never enter the graph.

use crate::ir::{CmpOp, Graph, Id, Node};
use std::collections::{HashMap, HashSet};
use std::rc::Rc;

/// `∂u/∂c` for every child `c` of `u` with `wanted(c)`. A child appearing
/// twice (`a · a`) appears twice.
pub fn partials(g: &mut Graph, u: Id, wanted: impl Fn(Id) -> bool) -> Vec<(Id, Id)> {
    let node = g.node(u).clone();
    let mut out = Vec::with_capacity(2);
    let mut push = |g: &mut Graph, c: Id, f: &dyn Fn(&mut Graph) -> Id| {
        if wanted(c) {
            let p = f(g);
            out.push((c, p));
        }
    };
    match node {
        Node::Const(_) | Node::Input(_) | Node::Extern(_) => {}
        Node::Add(a, b) => {
            push(g, a, &|g| g.constant(1.0));
            push(g, b, &|g| g.constant(1.0));
        }
        Node::Mul(a, b) => {
            push(g, a, &|_| b);
            push(g, b, &|_| a);
        }
        Node::Neg(a) => push(g, a, &|g| g.constant(-1.0)),
        Node::Recip(a) => push(g, a, &|g| {
            let sq = g.mul(u, u);
            g.neg(sq)
        }),
        Node::Sqrt(a) => push(g, a, &|g| {
            let half = g.constant(0.5);
            let r = g.recip(u);
            g.mul(half, r)
        }),
        Node::Exp(a) => push(g, a, &|_| u),
        Node::Ln(a) => push(g, a, &|g| g.recip(a)),
        Node::Sin(a) => push(g, a, &|g| g.cos(a)),
        Node::Cos(a) => push(g, a, &|g| {
            let s = g.sin(a);
            g.neg(s)
        }),
        Node::Tan(a) => push(g, a, &|g| {
            let one = g.constant(1.0);
            let sq = g.mul(u, u);
            g.add(one, sq)
        }),
        Node::Sinh(a) => push(g, a, &|g| g.cosh(a)),
        Node::Cosh(a) => push(g, a, &|g| g.sinh(a)),
        Node::Tanh(a) => push(g, a, &|g| {
            let one = g.constant(1.0);
            let sq = g.mul(u, u);
            g.sub(one, sq)
        }),
        Node::Asin(a) => push(g, a, &|g| inv_sqrt_one_minus_sq(g, a)),
        Node::Acos(a) => push(g, a, &|g| {
            let r = inv_sqrt_one_minus_sq(g, a);
            g.neg(r)
        }),
        Node::Atan(a) => push(g, a, &|g| {
            let one = g.constant(1.0);
            let sq = g.mul(a, a);
            let s = g.add(one, sq);
            g.recip(s)
        }),
        Node::Atan2(y, x) => {
            push(g, y, &|g| {
                let r = inv_sum_of_squares(g, y, x);
                g.mul(x, r)
            });
            push(g, x, &|g| {
                let r = inv_sum_of_squares(g, y, x);
                let m = g.mul(y, r);
                g.neg(m)
            });
        }
        Node::Powi(a, n) => push(g, a, &|g| {
            let k = g.constant(f64::from(n));
            let p = g.powi(a, n - 1);
            g.mul(k, p)
        }),
        Node::Powf(a, b) => {
            push(g, a, &|g| {
                let one = g.constant(1.0);
                let e = g.sub(b, one);
                let p = g.powf(a, e);
                g.mul(b, p)
            });
            push(g, b, &|g| {
                let l = g.ln(a);
                g.mul(u, l)
            });
        }
        Node::Abs(a) => push(g, a, &|g| {
            let zero = g.constant(0.0);
            let one = g.constant(1.0);
            let minus = g.constant(-1.0);
            g.select(CmpOp::Ge, a, zero, one, minus)
        }),
        Node::Select(op, [a, b, then, otherwise]) => {
            push(g, then, &|g| {
                let one = g.constant(1.0);
                let zero = g.constant(0.0);
                g.select(op, a, b, one, zero)
            });
            push(g, otherwise, &|g| {
                let one = g.constant(1.0);
                let zero = g.constant(0.0);
                g.select(op, a, b, zero, one)
            });
        }
    }
    out
}

fn inv_sqrt_one_minus_sq(g: &mut Graph, a: Id) -> Id {
    let one = g.constant(1.0);
    let sq = g.mul(a, a);
    let d = g.sub(one, sq);
    let s = g.sqrt(d);
    g.recip(s)
}

fn inv_sum_of_squares(g: &mut Graph, y: Id, x: Id) -> Id {
    let xx = g.mul(x, x);
    let yy = g.mul(y, y);
    let s = g.add(xx, yy);
    g.recip(s)
}

/// Which nodes up to `root` depend on any of `vars`.
fn active(g: &Graph, root: Id, vars: &[Id]) -> Vec<bool> {
    let mut act = vec![false; root.index() + 1];
    for &v in vars {
        if v <= root {
            act[v.index()] = true;
        }
    }
    for i in 0..=root.index() {
        if !act[i] {
            act[i] = g.nodes()[i].children().iter().any(|c| act[c.index()]);
        }
    }
    act
}

/// Reverse mode: `[∂root/∂v for v in vars]`.
pub fn gradient(g: &mut Graph, root: Id, vars: &[Id]) -> Vec<Id> {
    let act = active(g, root, vars);
    let live = g.live(&[root]);
    let mut adj: HashMap<Id, Id> = HashMap::new();
    let one = g.constant(1.0);
    adj.insert(root, one);
    let order: Vec<Id> = g.nodes()[..=root.index()]
        .iter()
        .enumerate()
        .rev()
        .filter(|(i, _)| act[*i] && live[*i])
        .map(|(i, _)| g.node_id(i))
        .collect();
    for u in order {
        let Some(&w) = adj.get(&u) else { continue };
        // Variables are independent leaves, even when one is computed from
        // another (see derive.rs): nothing flows through them.
        if g.is_zero(w) || vars.contains(&u) {
            continue;
        }
        // A child used twice (a · a) gets one term, 2 · (ū a), not two
        // additions of ū a.
        let mut parts: Vec<(Id, Id, bool)> = Vec::with_capacity(2);
        for (c, p) in partials(g, u, |c| act[c.index()]) {
            match parts.iter_mut().find(|(x, q, _)| *x == c && *q == p) {
                Some(entry) => entry.2 = true,
                None => parts.push((c, p, false)),
            }
        }
        for (c, p, twice) in parts {
            let once = g.mul(w, p);
            let term = if twice { g.add(once, once) } else { once };
            let sum = match adj.get(&c) {
                Some(&prev) => g.add(prev, term),
                None => term,
            };
            adj.insert(c, sum);
        }
    }
    vars.iter()
        .map(|v| adj.get(v).copied().unwrap_or_else(|| g.constant(0.0)))
        .collect()
}

/// Forward mode with respect to one variable, memoised per node.
///
/// Each derivative is kept *factored*, `du = k_u · e_u`: the coefficient
/// `k_u` is a product of local partials, built only from nodes of the
/// function and its gradient (it does not depend on which variable is being
/// differentiated), and `e_u` carries the part that does. Along a chain of
/// one-child nodes (`s ↦ √s ↦ 1/√s ↦ ½/√s`) only `k` grows,
/// `k_u = ∂u/∂c · k_c`, so the chain's coefficient is one node shared, by
/// hash-consing, by the forward passes of every variable: the Hessian's
/// columns reuse it instead of each rebuilding `(½ · (−u² · (½/u · 2x)))`
/// around its own seed. At a node with several active children the terms
/// `(∂u/∂c · k_c) · e_c` are summed, with a coefficient common to all of
/// them (equal nodes, or equal constant factors) kept outside the sum.
///
/// The order of the products differs from the naive nested form, so
/// results can differ from it in the last bits; scaling by a power of two
/// commutes exactly.
pub struct Forward {
    var: Id,
    leaves: Rc<HashSet<Id>>,
    memo: HashMap<Id, Option<(Id, Id)>>,
}

impl Forward {
    /// Derivatives with respect to the input node `var`.
    pub fn new(var: Id) -> Self {
        Self::with_leaves(var, Rc::new(HashSet::new()))
    }

    /// Derivatives with respect to `var`, one of the independent variables
    /// `leaves` (nodes of the graph): the others have derivative zero even
    /// when computed from `var`.
    pub fn with_leaves(var: Id, leaves: Rc<HashSet<Id>>) -> Self {
        Self {
            var,
            leaves,
            memo: HashMap::new(),
        }
    }

    /// `d u / d var`.
    pub fn derive(&mut self, g: &mut Graph, u: Id) -> Id {
        match self.factored(g, u) {
            Some((k, e)) => g.mul(k, e),
            None => g.constant(0.0),
        }
    }

    /// `d u / d var` as `(k, e)` with `du = k · e`; `None` when it is zero.
    fn factored(&mut self, g: &mut Graph, u: Id) -> Option<(Id, Id)> {
        if let Some(&d) = self.memo.get(&u) {
            return d;
        }
        let d = if u == self.var {
            let one = g.constant(1.0);
            Some((one, one))
        } else if self.leaves.contains(&u) {
            None
        } else {
            let mut dc: Vec<(Id, (Id, Id))> = Vec::new();
            for c in g.node(u).children() {
                if dc.iter().any(|(x, _)| *x == c) {
                    continue;
                }
                if let Some(d) = self.factored(g, c) {
                    dc.push((c, d));
                }
            }
            if dc.is_empty() {
                None
            } else {
                // ∂u/∂c summed over repeated children (a · a → a + a = 2a).
                let mut coeffs: Vec<(Id, Id, Id)> = Vec::new(); // (coefficient p·k, e, child)
                for (c, p) in partials(g, u, |c| dc.iter().any(|(x, _)| *x == c)) {
                    let (k, e) = dc.iter().find(|(x, _)| *x == c).expect("active child").1;
                    match coeffs.iter_mut().find(|(_, _, x)| *x == c) {
                        Some(entry) => {
                            let pk = g.mul(p, k);
                            entry.0 = g.add(entry.0, pk);
                        }
                        None => {
                            let pk = g.mul(p, k);
                            coeffs.push((pk, e, c));
                        }
                    }
                }
                coeffs.retain(|(k, e, _)| !g.is_zero(*k) && !g.is_zero(*e));
                combine(g, &coeffs)
            }
        };
        self.memo.insert(u, d);
        d
    }
}

/// `Σ kᵢ eᵢ` as `(k, e)`, keeping a coefficient common to every term outside.
fn combine(g: &mut Graph, terms: &[(Id, Id, Id)]) -> Option<(Id, Id)> {
    match terms {
        [] => None,
        [(k, e, _)] => Some((*k, *e)),
        [(k0, ..), rest @ ..] if rest.iter().all(|(k, ..)| k == k0) => {
            let mut sum = g.constant(0.0);
            for &(_, e, _) in terms {
                sum = g.add(sum, e);
            }
            Some((*k0, sum))
        }
        _ => {
            // A constant factor common to every coefficient stays outside
            // (2a·da + 2b·db = 2 (a·da + b·db)).
            let c0 = const_factor(g, terms[0].0).0.abs();
            let common = c0 != 1.0
                && terms
                    .iter()
                    .all(|(k, ..)| const_factor(g, *k).0.abs() == c0);
            let mut sum = g.constant(0.0);
            for &(k, e, _) in terms {
                let rest = if common {
                    let (c, r) = const_factor(g, k);
                    let r = r.unwrap_or_else(|| g.constant(1.0));
                    if c < 0.0 {
                        g.neg(r)
                    } else {
                        r
                    }
                } else {
                    k
                };
                let t = g.mul(rest, e);
                sum = g.add(sum, t);
            }
            let k = if common {
                g.constant(c0)
            } else {
                g.constant(1.0)
            };
            Some((k, sum))
        }
    }
}

/// `k = c · rest` with a constant `c` (signs included): `(c, rest)`, where
/// `rest` is `None` when `k` is the constant itself.
fn const_factor(g: &Graph, k: Id) -> (f64, Option<Id>) {
    if let Some(c) = g.as_const(k) {
        return (c, None);
    }
    match *g.node(k) {
        Node::Neg(x) => {
            let (c, r) = const_factor(g, x);
            (-c, r)
        }
        Node::Mul(a, b) => match g.as_const(a) {
            Some(c) => (c, Some(b)),
            None => (1.0, Some(k)),
        },
        _ => (1.0, Some(k)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::Input;

    fn setup() -> (Graph, Id, Id) {
        let mut g = Graph::new();
        let x = g.input(Input::Pos {
            particle: 0,
            axis: 0,
        });
        let y = g.input(Input::Pos {
            particle: 0,
            axis: 1,
        });
        (g, x, y)
    }

    fn d(g: &mut Graph, e: Id, x: Id) -> String {
        let r = Forward::new(x).derive(g, e);
        let rev = gradient(g, e, &[x])[0];
        assert_eq!(r, rev, "forward {} vs reverse {}", g.show(r), g.show(rev));
        g.show(r)
    }

    #[test]
    fn d_constant_is_zero() {
        let (mut g, x, y) = setup();
        let c = g.constant(3.0);
        let e = g.mul(c, y);
        assert_eq!(d(&mut g, e, x), "0");
    }

    #[test]
    fn d_x_squared_is_two_x() {
        let (mut g, x, _) = setup();
        let e = g.mul(x, x);
        assert_eq!(d(&mut g, e, x), "(* 2 x0x)");
    }

    #[test]
    fn d_product_is_the_other_factor() {
        let (mut g, x, y) = setup();
        let e = g.mul(x, y);
        assert_eq!(d(&mut g, e, x), "x0y");
    }

    #[test]
    fn d_difference_is_one() {
        let (mut g, x, y) = setup();
        let e = g.sub(x, y);
        assert_eq!(d(&mut g, e, x), "1");
        assert_eq!(d(&mut g, e, y), "-1");
    }

    #[test]
    fn d_recip_is_minus_recip_squared() {
        let (mut g, x, _) = setup();
        let e = g.recip(x);
        assert_eq!(d(&mut g, e, x), "(- (* (/ x0x) (/ x0x)))");
    }

    #[test]
    fn d_sqrt_is_half_over_sqrt() {
        let (mut g, x, _) = setup();
        let e = g.sqrt(x);
        assert_eq!(d(&mut g, e, x), "(* 0.5 (/ (sqrt x0x)))");
    }

    #[test]
    fn d_norm_is_component_over_norm() {
        // d √(x² + y²) / dx = x / √(x² + y²)
        let (mut g, x, y) = setup();
        let xx = g.mul(x, x);
        let yy = g.mul(y, y);
        let s = g.add(xx, yy);
        let n = g.sqrt(s);
        assert_eq!(
            d(&mut g, n, x),
            "(* x0x (/ (sqrt (+ (* x0x x0x) (* x0y x0y)))))"
        );
    }

    #[test]
    fn d_exp_is_exp_and_d_ln_is_recip() {
        let (mut g, x, _) = setup();
        let e = g.exp(x);
        assert_eq!(d(&mut g, e, x), "(exp x0x)");
        let l = g.ln(x);
        assert_eq!(d(&mut g, l, x), "(/ x0x)");
    }

    #[test]
    fn d_sin_is_cos_and_d_cos_is_minus_sin() {
        let (mut g, x, _) = setup();
        let s = g.sin(x);
        assert_eq!(d(&mut g, s, x), "(cos x0x)");
        let c = g.cos(x);
        assert_eq!(d(&mut g, c, x), "(- (sin x0x))");
    }

    #[test]
    fn d_atan2_is_the_rotated_quotient() {
        let (mut g, x, y) = setup();
        let e = g.atan2(y, x);
        assert_eq!(d(&mut g, e, y), "(* x0x (/ (+ (* x0x x0x) (* x0y x0y))))");
        assert_eq!(
            d(&mut g, e, x),
            "(- (* x0y (/ (+ (* x0x x0x) (* x0y x0y)))))"
        );
    }

    #[test]
    fn d_powi_lowers_the_exponent() {
        let (mut g, x, _) = setup();
        let e = g.powi(x, 3);
        assert_eq!(d(&mut g, e, x), "(* 3 (* x0x x0x))");
    }

    #[test]
    fn d_powf_with_constant_exponent_has_no_log() {
        let (mut g, x, _) = setup();
        let k = g.constant(2.5);
        let e = g.powf(x, k);
        assert_eq!(d(&mut g, e, x), "(* 2.5 (powf x0x 1.5))");
    }

    #[test]
    fn d_abs_is_the_sign() {
        let (mut g, x, _) = setup();
        let e = g.abs(x);
        assert_eq!(d(&mut g, e, x), "(if>= x0x 0 1 -1)");
    }

    #[test]
    fn d_select_is_select_of_the_branch_derivatives() {
        let (mut g, x, y) = setup();
        let xx = g.mul(x, x);
        let e = g.select(CmpOp::Lt, x, y, xx, y);
        assert_eq!(d(&mut g, e, x), "(if< x0x x0y (* 2 x0x) 0)");
        let m = g.max(x, y);
        assert_eq!(d(&mut g, m, y), "(if>= x0x x0y 0 1)");
    }

    #[test]
    fn second_derivative_of_cube_is_six_x() {
        let (mut g, x, _) = setup();
        let e = g.powi(x, 3);
        let g1 = gradient(&mut g, e, &[x])[0];
        let h = Forward::new(x).derive(&mut g, g1);
        assert_eq!(g.show(h), "(* 6 x0x)");
    }

    #[test]
    fn gradient_shares_the_reciprocal_norm() {
        // ∂|p|/∂x = x/|p|, ∂|p|/∂y = y/|p|: one reciprocal for both.
        let (mut g, x, y) = setup();
        let xx = g.mul(x, x);
        let yy = g.mul(y, y);
        let s = g.add(xx, yy);
        let n = g.sqrt(s);
        let grad = gradient(&mut g, n, &[x, y]);
        let recips = g
            .live(&grad)
            .iter()
            .zip(g.nodes())
            .filter(|(l, n)| **l && matches!(n, Node::Recip(_)))
            .count();
        assert_eq!(recips, 1);
    }
}
