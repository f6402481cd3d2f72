//! Common factors out of sums, for the value program.
//!
//! ```text
//! Σ_k f · g_k  =  f · Σ_k g_k          (f a node that every term multiplies by)
//! ```
//!
//! A user writes what reads well: for a dihedral angle,
//! `m1 = n1 × (b2 / |b2|)` and `atan2(m1 · n2, n1 · n2)`, which as written
//! multiplies `1/|b2|` into the three components of `b2`, takes the cross
//! product and the dot product of those, and only then calls `atan2`: the
//! square root and the division sit at the head of the chain that `atan2`
//! waits for. Taking the factor out of each component of the cross product
//! and then out of the dot product gives `(1/|b2|) ((n1 × b2) · n2)`: two
//! products fewer, and the root and the division run beside the cross and
//! dot products instead of before them.
//!
//! Each sum (through additions and negations) is split into its terms and
//! each term (through products and negations, up to [`MAX_FACTORS`]
//! factors) into its factors, the terms rewritten first (bottom up); a
//! factor that is not a constant and appears in every term is taken out,
//! and again while one is left. The rewrite is exact algebra, changes the
//! rounding (by the reassociation of a product or two: an ulp or so), and
//! keeps every singular point: `f · Σ g_k` is NaN where `f` is infinite and
//! the `f g_k` summed to NaN, as before.
//!
//! Only the value program (`C` alone) uses it, and only where it costs
//! less ([`crate::force::cost`]: operations, then the longest dependence
//! chain). The derivatives are taken of the function as written, so `J`,
//! `Ċ` and `H` (and the first-order outputs every other generated function
//! shares) are unchanged.

use crate::ir::{Graph, Id, Node};
use std::collections::HashMap;

/// Most factors a term is split into.
const MAX_FACTORS: usize = 8;

/// `roots` with the common factors of their sums taken out, when that is
/// cheaper; `roots` themselves otherwise.
pub fn value_roots(g: &mut Graph, roots: &[Id]) -> Vec<Id> {
    let mut memo = HashMap::new();
    let factored: Vec<Id> = roots.iter().map(|&r| rewrite(g, r, &mut memo)).collect();
    if crate::force::cost(g, &factored) < crate::force::cost(g, roots) {
        factored
    } else {
        roots.to_vec()
    }
}

/// `id` rewritten (memoised per node).
fn rewrite(g: &mut Graph, id: Id, memo: &mut HashMap<Id, Id>) -> Id {
    if let Some(&r) = memo.get(&id) {
        return r;
    }
    let node = g.node(id).clone();
    let r = match node {
        Node::Const(_) | Node::Input(_) | Node::Extern(_) => id,
        Node::Add(..) => {
            let mut written = Vec::new();
            sum_terms(g, id, false, &mut written);
            let terms: Vec<(bool, Id)> = written
                .iter()
                .map(|&(neg, t)| (neg, rewrite(g, t, memo)))
                .collect();
            match factored_sum(g, &terms) {
                Some(r) => r,
                // Nothing to take out and no term changed: the sum as it
                // was (its order of additions too).
                None if terms == written => id,
                None => plain_sum(g, &terms),
            }
        }
        other => {
            let children = other.children();
            let new: Vec<Id> = children.iter().map(|&c| rewrite(g, c, memo)).collect();
            if new == children {
                id
            } else {
                rebuild(g, &other, &new)
            }
        }
    };
    memo.insert(id, r);
    r
}

/// The signed terms of the sum `id` (through additions and negations).
fn sum_terms(g: &Graph, id: Id, neg: bool, out: &mut Vec<(bool, Id)>) {
    match *g.node(id) {
        Node::Add(a, b) => {
            sum_terms(g, a, neg, out);
            sum_terms(g, b, neg, out);
        }
        Node::Neg(a) if matches!(g.node(a), Node::Add(..)) => sum_terms(g, a, !neg, out),
        _ => out.push((neg, id)),
    }
}

/// The sign and factors of the product `id` (through products and
/// negations), or `None` past [`MAX_FACTORS`].
fn product_factors(g: &Graph, id: Id) -> Option<(bool, Vec<Id>)> {
    fn walk(g: &Graph, id: Id, neg: &mut bool, out: &mut Vec<Id>) -> bool {
        match *g.node(id) {
            Node::Mul(a, b) => walk(g, a, neg, out) && walk(g, b, neg, out),
            Node::Neg(a) => {
                *neg = !*neg;
                walk(g, a, neg, out)
            }
            _ => {
                out.push(id);
                out.len() <= MAX_FACTORS
            }
        }
    }
    let (mut neg, mut out) = (false, Vec::new());
    walk(g, id, &mut neg, &mut out).then_some((neg, out))
}

/// `Σ ±t` with the factors every term shares taken out; `None` when they
/// share none.
fn factored_sum(g: &mut Graph, terms: &[(bool, Id)]) -> Option<Id> {
    let split: Option<Vec<(bool, Vec<Id>)>> = terms
        .iter()
        .map(|&(neg, t)| product_factors(g, t).map(|(n, f)| (neg != n, f)))
        .collect();
    let common = split.as_ref().filter(|s| s.len() >= 2).and_then(|split| {
        split[0]
            .1
            .iter()
            .copied()
            .find(|&f| g.as_const(f).is_none() && split.iter().all(|(_, fs)| fs.contains(&f)))
    });
    let (Some(f), Some(split)) = (common, split) else {
        return None;
    };
    let rest: Vec<(bool, Id)> = split
        .into_iter()
        .map(|(neg, mut fs)| {
            let at = fs.iter().position(|&x| x == f).expect("a common factor");
            fs.remove(at);
            let mut p = g.constant(1.0);
            for (k, x) in fs.into_iter().enumerate() {
                p = if k == 0 { x } else { g.mul(p, x) };
            }
            (neg, p)
        })
        .collect();
    let inner = factored_sum(g, &rest).unwrap_or_else(|| plain_sum(g, &rest));
    Some(g.mul(f, inner))
}

/// `Σ ±t` as written.
fn plain_sum(g: &mut Graph, terms: &[(bool, Id)]) -> Id {
    let mut sum = g.constant(0.0);
    for &(neg, t) in terms {
        let t = if neg { g.neg(t) } else { t };
        sum = g.add(sum, t);
    }
    sum
}

/// `node` with its children replaced by `new`, through the simplifying
/// constructors.
fn rebuild(g: &mut Graph, node: &Node, new: &[Id]) -> Id {
    match *node {
        Node::Const(_) | Node::Input(_) | Node::Extern(_) | Node::Add(..) => {
            unreachable!("leaves and sums are rewritten elsewhere")
        }
        Node::Mul(..) => g.mul(new[0], new[1]),
        Node::Neg(_) => g.neg(new[0]),
        Node::Recip(_) => g.recip(new[0]),
        Node::Sqrt(_) => g.sqrt(new[0]),
        Node::Exp(_) => g.exp(new[0]),
        Node::Ln(_) => g.ln(new[0]),
        Node::Sin(_) => g.sin(new[0]),
        Node::Cos(_) => g.cos(new[0]),
        Node::Tan(_) => g.tan(new[0]),
        Node::Asin(_) => g.asin(new[0]),
        Node::Acos(_) => g.acos(new[0]),
        Node::Atan(_) => g.atan(new[0]),
        Node::Atan2(..) => g.atan2(new[0], new[1]),
        Node::Powi(_, k) => g.powi(new[0], k),
        Node::Powf(..) => g.powf(new[0], new[1]),
        Node::Abs(_) => g.abs(new[0]),
        Node::Select(op, _) => g.select(op, new[0], new[1], new[2], new[3]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::Input;

    fn pos(g: &mut Graph, particle: usize, axis: usize) -> Id {
        g.input(Input::Pos { particle, axis })
    }

    #[test]
    fn a_factor_of_every_term_is_taken_out() {
        // a (k b) − c (k d) → k (a b − c d).
        let mut g = Graph::new();
        let [a, b, c, d] = [0, 1, 2, 3].map(|i| pos(&mut g, i, 0));
        let q = pos(&mut g, 4, 0);
        let s = g.sqrt(q);
        let k = g.recip(s);
        let kb = g.mul(b, k);
        let kd = g.mul(d, k);
        let t1 = g.mul(a, kb);
        let t2 = g.mul(c, kd);
        let e = g.sub(t1, t2);
        let mut memo = HashMap::new();
        let r = rewrite(&mut g, e, &mut memo);
        assert!(
            matches!(g.node(r), Node::Mul(f, _) if *f == k),
            "{}",
            g.show(r)
        );
        assert_eq!(g.show(r).matches("(/ ").count(), 1);
    }

    #[test]
    fn sums_without_a_shared_factor_are_kept() {
        let mut g = Graph::new();
        let [a, b, c, d] = [0, 1, 2, 3].map(|i| pos(&mut g, i, 0));
        let ab = g.mul(a, b);
        let cd = g.mul(c, d);
        let e = g.add(ab, cd);
        let mut memo = HashMap::new();
        assert_eq!(rewrite(&mut g, e, &mut memo), e);
        assert_eq!(value_roots(&mut g, &[e]), vec![e]);
    }

    #[test]
    fn the_dihedral_value_divides_once_at_the_end() {
        // atan2((n1 × (b2/|b2|)) · n2, n1 · n2): 1/|b2| leaves the cross and
        // dot products.
        let mut g = Graph::new();
        let v = |g: &mut Graph, p: usize| [0, 1, 2].map(|a| pos(g, p, a));
        let [n1, b2, n2] = [v(&mut g, 0), v(&mut g, 1), v(&mut g, 2)];
        let sq: Vec<Id> = b2.iter().map(|&x| g.mul(x, x)).collect();
        let s01 = g.add(sq[0], sq[1]);
        let s = g.add(s01, sq[2]);
        let len = g.sqrt(s);
        let inv = g.recip(len);
        let u = b2.map(|x| g.mul(x, inv));
        let cross = |g: &mut Graph, a: [Id; 3], b: [Id; 3]| {
            [0, 1, 2].map(|i| {
                let (j, k) = ((i + 1) % 3, (i + 2) % 3);
                let p = g.mul(a[j], b[k]);
                let q = g.mul(a[k], b[j]);
                g.sub(p, q)
            })
        };
        let dot = |g: &mut Graph, a: [Id; 3], b: [Id; 3]| {
            let p: Vec<Id> = (0..3).map(|i| g.mul(a[i], b[i])).collect();
            let s = g.add(p[0], p[1]);
            g.add(s, p[2])
        };
        let m1 = cross(&mut g, n1, u);
        let y = dot(&mut g, m1, n2);
        let x = dot(&mut g, n1, n2);
        let c = g.atan2(y, x);
        let before = crate::force::cost(&g, &[c]);
        let r = value_roots(&mut g, &[c]);
        let after = crate::force::cost(&g, &r);
        assert!(after.0 + 2 <= before.0, "{before:?} -> {after:?}");
        assert!(
            after.1 < before.1,
            "a shorter chain: {before:?} -> {after:?}"
        );
        let Node::Atan2(y2, _) = *g.node(r[0]) else {
            panic!("{}", g.show(r[0]))
        };
        assert!(
            matches!(g.node(y2), Node::Mul(f, _) if *f == inv),
            "{}",
            g.show(y2)
        );
    }
}
