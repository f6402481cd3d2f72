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
use std::collections::HashMap;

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

/// Differentiate the components `c` of a behaviour function of `n` particles.
pub fn derive(g: &mut Graph, c: &[Id], n: usize, time: bool) -> Derived {
    let xs: Vec<Id> = (0..3 * n)
        .map(|p| {
            g.input(Input::Pos {
                particle: p / 3,
                axis: p % 3,
            })
        })
        .collect();
    let vs: Vec<Id> = (0..3 * n)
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
        let jac = gradient(g, ck, &xs);
        let ct = if time {
            Forward::new(t).derive(g, ck)
        } else {
            g.constant(0.0)
        };
        let terms: Vec<(Id, Id)> = jac.iter().copied().zip(vs.iter().copied()).collect();
        let jv = factored_dot(g, &terms);
        let cdot = g.add(jv, ct);

        let m = 3 * n;
        let mut fwd: Vec<Forward> = xs.iter().map(|&x| Forward::new(x)).collect();
        let mut hess = vec![vec![g.constant(0.0); m]; m];
        for q in 0..m {
            for p in 0..=q {
                let h = fwd[q].derive(g, jac[p]);
                hess[p][q] = h;
                hess[q][p] = h;
            }
        }
        // Two ways to ∂Ċ/∂x_q; keep the one that adds fewer operations.
        let mut via_h = Vec::with_capacity(m);
        let mut via_fwd = Vec::with_capacity(m);
        for q in 0..m {
            let mut s = fwd[q].derive(g, ct);
            for p in 0..m {
                let term = g.mul(hess[p][q], vs[p]);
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
        let dcdot_dx = if cost(g, &via_fwd) < cost(g, &via_h) {
            via_fwd
        } else {
            via_h
        };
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
        assert!(shown.starts_with("(* (/ (sqrt"), "{shown}");
        assert_eq!(d.jac[0][3], g.neg(d.jac[0][0]));
        assert_eq!(d.hess[0][0][3], d.hess[0][3][0]);
    }
}
