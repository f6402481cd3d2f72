//! The derived quantities of a behaviour function, as nodes of one graph.
//!
//! ```text
//! J_k,p      = ∂C_k/∂x_p                         reverse mode, p = 3i + a over all coordinates
//! Ċ_k        = Σ_p J_k,p v_p + ∂C_k/∂t            ∂C_k/∂t by forward mode in t
//! H_k,pq     = ∂J_k,p/∂x_q   for p ≤ q            forward over reverse; H_k,qp is the same node
//! ∂Ċ_k/∂x_q  = Σ_p H_k,pq v_p + ∂²C_k/∂t∂x_q      or, when cheaper, the forward derivative of Ċ_k
//! ```
//!
//! `Ċ` is built factored: Jacobian entries that are equal up to sign are
//! grouped (for `C = |a − b| − r`, `J_b = −J_a`, so `Ċ = J_a·(v_a − v_b)`),
//! and a factor common to every group is taken out once (`1/|l|`).
//!
//! Because every quantity is a node of the same hash-consed graph, anything
//! `J` and `H` share with `C` (the normalised direction, `1/|l|`, a cross
//! product) is one node, computed once by the emitted code.

use crate::diff::{gradient, Forward};
use crate::ir::{Graph, Id, Input, Node};
use std::collections::{HashMap, HashSet};
use std::rc::Rc;

/// Every output of the compiler, by node.
pub struct Derived {
    /// `c[k]`.
    pub c: Vec<Id>,
    /// `jac[k][3i + a]`.
    pub jac: Vec<Vec<Id>>,
    /// `cdot[k]`.
    pub cdot: Vec<Id>,
    /// `hess[k][p][q]`, symmetric: `hess[k][q][p]` is the same node.
    pub hess: Vec<Vec<Vec<Id>>>,
    /// `dcdot_dx[k][3j + b]`.
    pub dcdot_dx: Vec<Vec<Id>>,
}

/// The linear layer of a function: nodes `z_m = Σ_p A_mp x_p + offset`
/// (constant coefficients, an offset free of positions and time) that feed
/// the non-linear part. `C` depends on the positions only through them.
struct Linear {
    z: Vec<Id>,
    a: Vec<Vec<(usize, f64)>>,
}

fn linear_layer(g: &Graph, roots: &[Id], m: usize) -> Linear {
    let top = roots.iter().map(|r| r.index()).max().unwrap_or(0);
    // lin[i]: Some(coefficients) when node i is affine in the positions.
    let mut lin: Vec<Option<Vec<(usize, f64)>>> = Vec::with_capacity(top + 1);
    for node in &g.nodes()[..=top] {
        let get = |id: Id, lin: &Vec<Option<Vec<(usize, f64)>>>| lin[id.index()].clone();
        let l = match *node {
            Node::Input(Input::Pos { particle, axis }) => Some(vec![(3 * particle + axis, 1.0)]),
            Node::Input(Input::Time) => None,
            Node::Input(_) | Node::Const(_) | Node::Extern(_) => Some(vec![]),
            Node::Add(a, b) => match (get(a, &lin), get(b, &lin)) {
                (Some(mut x), Some(y)) => {
                    for (p, c) in y {
                        match x.iter_mut().find(|(q, _)| *q == p) {
                            Some(e) => e.1 += c,
                            None => x.push((p, c)),
                        }
                    }
                    x.retain(|(_, c)| *c != 0.0);
                    Some(x)
                }
                _ => None,
            },
            Node::Neg(a) => get(a, &lin).map(|x| x.into_iter().map(|(p, c)| (p, -c)).collect()),
            Node::Mul(a, b) => match (g.as_const(a), get(a, &lin), get(b, &lin)) {
                (Some(k), _, Some(y)) => Some(y.into_iter().map(|(p, c)| (p, k * c)).collect()),
                (_, Some(x), Some(y)) if x.is_empty() && y.is_empty() => Some(vec![]),
                _ => None,
            },
            ref other => {
                let free = other
                    .children()
                    .iter()
                    .all(|c| matches!(&lin[c.index()], Some(v) if v.is_empty()));
                free.then(Vec::new)
            }
        };
        lin.push(l);
    }
    let live = g.live(roots);
    let mut z: Vec<Id> = Vec::new();
    let take = |id: Id, z: &mut Vec<Id>| {
        if matches!(&lin[id.index()], Some(v) if !v.is_empty()) && !z.contains(&id) {
            z.push(id);
        }
    };
    for r in roots {
        take(*r, &mut z);
    }
    for (i, node) in g.nodes()[..=top].iter().enumerate() {
        if live[i] && lin[i].is_none() {
            for c in node.children() {
                take(c, &mut z);
            }
        }
    }
    z.sort();
    if z.len() >= m {
        // No fewer variables than the coordinates: differentiate directly.
        let z: Vec<Id> = (0..m)
            .map(|p| {
                g.nodes()
                    .iter()
                    .position(|n| {
                        *n == Node::Input(Input::Pos {
                            particle: p / 3,
                            axis: p % 3,
                        })
                    })
                    .map(|i| g.node_id(i))
            })
            .collect::<Option<Vec<Id>>>()
            .unwrap_or_default();
        if z.len() == m {
            let a = (0..m).map(|p| vec![(p, 1.0)]).collect();
            return Linear { z, a };
        }
    }
    let a = z
        .iter()
        .map(|id| lin[id.index()].clone().unwrap_or_default())
        .collect();
    Linear { z, a }
}

/// The coordinates as the variables: `z = x`, `A = I`.
fn identity_layer(g: &mut Graph, m: usize) -> Linear {
    let z = (0..m)
        .map(|p| {
            g.input(Input::Pos {
                particle: p / 3,
                axis: p % 3,
            })
        })
        .collect();
    let a = (0..m).map(|p| vec![(p, 1.0)]).collect();
    Linear { z, a }
}

/// Whether a position input is reachable from `roots` on a path that does
/// not pass through a node of `z`.
fn reaches_positions_around(g: &Graph, roots: &[Id], z: &[Id]) -> bool {
    let mut seen = HashSet::new();
    let mut stack: Vec<Id> = roots.to_vec();
    while let Some(id) = stack.pop() {
        if z.contains(&id) || !seen.insert(id) {
            continue;
        }
        match g.node(id) {
            Node::Input(Input::Pos { .. }) => return true,
            node => stack.extend(node.children()),
        }
    }
    false
}

/// `Σ_k coefficient_k · ids_k`.
fn combination(g: &mut Graph, terms: impl IntoIterator<Item = (f64, Id)>) -> Id {
    let mut sum = g.constant(0.0);
    for (c, id) in terms {
        let k = g.constant(c);
        let term = g.mul(k, id);
        sum = g.add(sum, term);
    }
    sum
}

/// Differentiate the components `c` of a behaviour function of `n` particles.
///
/// Derivatives are taken with respect to the linear layer `z = A x` (for a
/// distance, the three components of `a − b`; for a triangle, its two edge
/// vectors), which has fewer variables than the coordinates, and mapped
/// back with the constant matrix `A`:
///
/// ```text
/// J_x = J_z A      H_x = Aᵀ H_z A      Ċ = J_z ż + ∂C/∂t,  ż = A v
/// ```
pub fn derive(g: &mut Graph, c: &[Id], n: usize, time: bool) -> Derived {
    let m = 3 * n;
    let vs: Vec<Id> = (0..m)
        .map(|p| {
            g.input(Input::Vel {
                particle: p / 3,
                axis: p % 3,
            })
        })
        .collect();
    let t = g.input(Input::Time);
    let mut out = Derived {
        c: c.to_vec(),
        jac: vec![],
        cdot: vec![],
        hess: vec![],
        dcdot_dx: vec![],
    };
    for &ck in c {
        let mut layer = linear_layer(g, &[ck], m);
        let mut gz = gradient(g, ck, &layer.z);
        // The simplifier may write ∂C/∂z through the children of z (for
        // z = ½ l, z·z becomes ¼ l·l): then ∂C/∂z is not a function of z
        // alone, its forward derivatives in z miss terms, and the
        // coordinates themselves are the variables.
        if reaches_positions_around(g, &gz, &layer.z) {
            layer = identity_layer(g, m);
            gz = gradient(g, ck, &layer.z);
        }
        let Linear { z, a } = layer;
        let nz = z.len();
        // a_t[p]: the (m, coefficient) pairs of column p of A.
        let mut a_t: Vec<Vec<(usize, f64)>> = vec![vec![]; m];
        for (row, coeffs) in a.iter().enumerate() {
            for &(p, coef) in coeffs {
                a_t[p].push((row, coef));
            }
        }
        let leaves: Rc<HashSet<Id>> = Rc::new(z.iter().copied().collect());
        let jac: Vec<Id> = (0..m)
            .map(|p| combination(g, a_t[p].iter().map(|&(r, coef)| (coef, gz[r]))))
            .collect();
        let ct = if time {
            Forward::new(t).derive(g, ck)
        } else {
            g.constant(0.0)
        };
        let zdot: Vec<Id> = a
            .iter()
            .map(|coeffs| combination(g, coeffs.iter().map(|&(p, coef)| (coef, vs[p]))))
            .collect();
        let terms: Vec<(Id, Id)> = gz.iter().copied().zip(zdot.iter().copied()).collect();
        let jv = factored_dot(g, &terms);
        let cdot = g.add(jv, ct);

        let mut fwd: Vec<Forward> = z
            .iter()
            .map(|&v| Forward::with_leaves(v, leaves.clone()))
            .collect();
        let mut hz = vec![vec![g.constant(0.0); nz]; nz];
        for q in 0..nz {
            for p in 0..=q {
                let h = fwd[q].derive(g, gz[p]);
                hz[p][q] = h;
                hz[q][p] = h;
            }
        }
        // B = H_z A, then H_x = Aᵀ B (upper triangle; mirrored).
        let b: Vec<Vec<Id>> = (0..nz)
            .map(|r| {
                (0..m)
                    .map(|q| combination(g, a_t[q].iter().map(|&(s, coef)| (coef, hz[r][s]))))
                    .collect()
            })
            .collect();
        let mut hess = vec![vec![g.constant(0.0); m]; m];
        for p in 0..m {
            for q in p..m {
                let h = combination(g, a_t[p].iter().map(|&(r, coef)| (coef, b[r][q])));
                hess[p][q] = h;
                hess[q][p] = h;
            }
        }
        // ∂Ċ/∂z two ways; keep the one that adds fewer operations.
        let mut via_h = Vec::with_capacity(nz);
        let mut via_fwd = Vec::with_capacity(nz);
        for q in 0..nz {
            let mut s = fwd[q].derive(g, ct);
            for p in 0..nz {
                let term = g.mul(hz[p][q], zdot[p]);
                s = g.add(s, term);
            }
            via_h.push(s);
            via_fwd.push(fwd[q].derive(g, cdot));
        }
        let mut base: Vec<Id> = vec![ck, cdot];
        base.extend(&jac);
        base.extend(hess.iter().flatten());
        let cost = |g: &Graph, extra: &[Id]| {
            let mut roots = base.clone();
            roots.extend_from_slice(extra);
            g.live(&roots)
                .iter()
                .zip(g.nodes())
                .filter(|(l, n)| **l && n.is_op())
                .count()
        };
        let dcdot_dz = if cost(g, &via_fwd) < cost(g, &via_h) {
            via_fwd
        } else {
            via_h
        };
        let dcdot_dx: Vec<Id> = (0..m)
            .map(|q| combination(g, a_t[q].iter().map(|&(r, coef)| (coef, dcdot_dz[r]))))
            .collect();
        out.jac.push(jac);
        out.cdot.push(cdot);
        out.hess.push(hess);
        out.dcdot_dx.push(dcdot_dx);
    }
    out
}

/// `Σ j·v` over `terms`, factored: entries `j` equal up to sign share one
/// product with the signed sum of their `v`s, and a factor common to every
/// group is multiplied in once.
pub fn factored_dot(g: &mut Graph, terms: &[(Id, Id)]) -> Id {
    let mut groups: Vec<(Id, Id)> = Vec::new();
    let mut index: HashMap<Id, usize> = HashMap::new();
    for &(j, v) in terms {
        if g.is_zero(j) {
            continue;
        }
        let (base, neg) = match *g.node(j) {
            Node::Neg(b) => (b, true),
            _ => (j, false),
        };
        let signed = if neg { g.neg(v) } else { v };
        match index.get(&base) {
            Some(&i) => groups[i].1 = g.add(groups[i].1, signed),
            None => {
                index.insert(base, groups.len());
                groups.push((base, signed));
            }
        }
    }
    // A factor common to every group's product, taken out once.
    let factors = |g: &Graph, id: Id| -> Vec<Id> {
        match *g.node(id) {
            Node::Mul(a, b) => vec![a, b],
            _ => vec![id],
        }
    };
    let common = if groups.len() >= 2 {
        let first = factors(g, groups[0].0);
        first.into_iter().find(|f| {
            g.as_const(*f).is_none() && groups.iter().all(|(b, _)| factors(g, *b).contains(f))
        })
    } else {
        None
    };
    let mut sum = g.constant(0.0);
    for &(base, w) in &groups {
        let rest = match common {
            Some(f) if base == f => g.constant(1.0),
            Some(f) => match *g.node(base) {
                Node::Mul(a, b) if a == f => b,
                Node::Mul(a, _) => a,
                _ => base,
            },
            None => base,
        };
        let term = g.mul(rest, w);
        sum = g.add(sum, term);
    }
    match common {
        Some(f) => g.mul(f, sum),
        None => sum,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_cdot_is_the_projected_relative_velocity() {
        // C = |a − b|: Ċ = (1/|l|) Σ l_c (v_a,c − v_b,c), one reciprocal.
        let mut g = Graph::new();
        let a: Vec<Id> = (0..3)
            .map(|axis| g.input(Input::Pos { particle: 0, axis }))
            .collect();
        let b: Vec<Id> = (0..3)
            .map(|axis| g.input(Input::Pos { particle: 1, axis }))
            .collect();
        let l: Vec<Id> = (0..3).map(|k| g.sub(a[k], b[k])).collect();
        let sq: Vec<Id> = l.iter().map(|&x| g.mul(x, x)).collect();
        let s0 = g.add(sq[0], sq[1]);
        let s = g.add(s0, sq[2]);
        let c = g.sqrt(s);
        let d = derive(&mut g, &[c], 2, false);
        let shown = g.show(d.cdot[0]);
        assert!(shown.contains("(/ (sqrt"), "{shown}");
        assert_eq!(shown.matches("(/ ").count(), 1, "{shown}");
        assert_eq!(d.jac[0][3], g.neg(d.jac[0][0]));
        assert_eq!(d.hess[0][0][3], d.hess[0][3][0]);
    }
}
