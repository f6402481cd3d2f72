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
//! The value program (`C` alone) uses it where it costs less
//! ([`crate::force::cost`]: operations, then the longest dependence
//! chain); its derivatives are taken of the function as written.
//!
//! # The first-order outputs
//!
//! The chain rule leaves the same late factor in every term of a gradient
//! entry. For a triangle's area `C = |n|/2 − A₀`, `n = e₁ × e₂`, with
//! `w = 1/(2|n|)` (after a square root and a division):
//!
//! ```text
//! ∂C/∂b_x = e₂_y (n_z w) − e₂_z (n_y w)      ∂C/∂a_x = −(∂C/∂b_x + ∂C/∂c_x)
//! ```
//!
//! Every product waits for `w`, and the `a` entries wait for the `b` and
//! `c` ones. Taken out, `∂C/∂b_x = w (e₂_y n_z − e₂_z n_y)` and
//! `∂C/∂a_x = w · (−(u_b + u_c))`: the sums are formed while the root and
//! the division run, and one product per entry is left after them.
//! [`first_order`] does this for `J` and `Ċ`. Sums are not flattened
//! through another entry (`∂C/∂a_x` sums the rewritten `b` and `c` entries
//! as terms, so their inner sums stay shared) nor through a node that
//! several others use (its terms would be computed twice).
//!
//! It can cost operations: the area's `value_gradient` emits 45 instead of
//! 39. So it is kept only where the model says that a stream of
//! independent evaluations finishes clearly sooner, by 15 % or more:
//! operations times the longest chain, the time per evaluation of a core
//! whose reorder window holds a fixed number of operations. Measured, best
//! of SymPy and CasADi over ours (interleaved runs): area `value_gradient`
//! 0.98–1.00 before, 1.28–1.30 after. Every generated function, the force
//! programs included, computes `J` and `Ċ` from the same rewritten nodes,
//! so they keep agreeing with each other (to the rounding of the fused
//! multiply-adds that `value_gradient` forms more of).

use crate::derive::Derived;
use crate::ir::{Graph, Id, Node};
use std::collections::{HashMap, HashSet};

/// Most factors a term is split into.
const MAX_FACTORS: usize = 8;

/// `roots` with the common factors of their sums taken out, when that is
/// cheaper; `roots` themselves otherwise.
pub fn value_roots(g: &mut Graph, roots: &[Id]) -> Vec<Id> {
    let mut memo = HashMap::new();
    let none = HashSet::new();
    let factored: Vec<Id> = roots
        .iter()
        .map(|&r| rewrite(g, r, &none, &mut memo))
        .collect();
    if crate::force::cost(g, &factored) < crate::force::cost(g, roots) {
        factored
    } else {
        roots.to_vec()
    }
}

/// `J` and `Ċ` of `d` with the factors common to their sums taken out (see
/// the module docs), when the model says that a stream of evaluations of
/// `C`, `J` and `Ċ` finishes sooner; `d` itself otherwise. The second
/// derivatives are left as they are.
pub fn first_order(g: &mut Graph, mut d: Derived) -> Derived {
    let entries: Vec<Id> = d.jac.iter().flatten().chain(&d.cdot).copied().collect();
    // Sums are not flattened through other outputs, nor through nodes that
    // several live nodes use (that would compute their terms twice).
    let mut stops: HashSet<Id> = entries.iter().copied().collect();
    let roots: Vec<Id> = d.c.iter().chain(&entries).copied().collect();
    let live = g.live(&roots);
    let uses = g.uses(&roots, &live);
    stops.extend(
        (0..g.nodes().len())
            .filter(|&i| uses[i] > 1)
            .map(|i| g.node_id(i)),
    );
    let mut memo = HashMap::new();
    let new: Vec<Id> = entries
        .iter()
        .map(|&r| rewrite(g, r, &stops, &mut memo))
        .collect();
    let with = |rest: &[Id]| -> Vec<Id> { d.c.iter().chain(rest).copied().collect() };
    // Operations times the longest chain (see the module docs).
    let stream = |(ops, chain): (usize, u32)| ops as u64 * u64::from(chain);
    let (before, after) = (
        stream(crate::force::cost(g, &with(&entries))),
        stream(crate::force::cost(g, &with(&new))),
    );
    // The model is rough: a predicted gain of a few per cent is inside its
    // error (the dihedral angle's J, predicted 9 % sooner, measured 7 %
    // slower), so only a clear one is taken.
    if after * 100 > before * 85 {
        return d;
    }
    let mut new = new.into_iter();
    for id in d.jac.iter_mut().flatten().chain(d.cdot.iter_mut()) {
        *id = new.next().expect("one rewritten node per entry");
    }
    d
}

/// `id` rewritten (memoised per node). With `stops` (the first-order
/// rewrite), sums are not flattened through those nodes, which stay terms
/// of their own, and every shared factor is gathered at once
/// ([`factored_sum`]); without, the value program's rewrite.
fn rewrite(g: &mut Graph, id: Id, stops: &HashSet<Id>, memo: &mut HashMap<Id, Id>) -> Id {
    if let Some(&r) = memo.get(&id) {
        return r;
    }
    let node = g.node(id).clone();
    let r = match node {
        Node::Const(_) | Node::Input(_) | Node::Extern(_) => id,
        Node::Add(a, b) => {
            let mut written = Vec::new();
            sum_terms(g, a, false, stops, &mut written);
            sum_terms(g, b, false, stops, &mut written);
            let terms: Vec<(bool, Id)> = written
                .iter()
                .map(|&(neg, t)| (neg, rewrite(g, t, stops, memo)))
                .collect();
            match factored_sum(g, &terms, !stops.is_empty()) {
                Some(r) => r,
                // Nothing to take out and no term changed: the sum as it
                // was (its order of additions too).
                None if terms == written => id,
                None => plain_sum(g, &terms),
            }
        }
        other => {
            let children = other.children();
            let new: Vec<Id> = children
                .iter()
                .map(|&c| rewrite(g, c, stops, memo))
                .collect();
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

/// The signed terms of the sum `id` (through additions and negations, not
/// through `stops`).
fn sum_terms(g: &Graph, id: Id, neg: bool, stops: &HashSet<Id>, out: &mut Vec<(bool, Id)>) {
    match *g.node(id) {
        _ if stops.contains(&id) => out.push((neg, id)),
        Node::Add(a, b) => {
            sum_terms(g, a, neg, stops, out);
            sum_terms(g, b, neg, stops, out);
        }
        Node::Neg(a) if matches!(g.node(a), Node::Add(..)) => sum_terms(g, a, !neg, stops, out),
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
/// share none but constants.
///
/// For the value program (`!gather`) one factor at a time, not a constant,
/// the rest factored again: `f₁ (f₂ Σ …)`. For the first-order outputs
/// (`gather`) every shared factor at once, constants with them, as one
/// product in a fixed order (so that the entries that share it share the
/// node): `(½ w) Σ …` rather than `w Σ ½ …`.
fn factored_sum(g: &mut Graph, terms: &[(bool, Id)], gather: bool) -> Option<Id> {
    let split: Option<Vec<(bool, Vec<Id>)>> = terms
        .iter()
        .map(|&(neg, t)| product_factors(g, t).map(|(n, f)| (neg != n, f)))
        .collect();
    let mut split = split.filter(|s| s.len() >= 2)?;
    let mut common = Vec::new();
    while let Some(f) = split[0].1.iter().copied().find(|&f| {
        (gather || g.as_const(f).is_none()) && split.iter().all(|(_, fs)| fs.contains(&f))
    }) {
        for (_, fs) in &mut split {
            let at = fs.iter().position(|&x| x == f).expect("a common factor");
            fs.remove(at);
        }
        common.push(f);
        if !gather {
            break;
        }
    }
    if common.iter().all(|&f| g.as_const(f).is_some()) {
        return None;
    }
    let rest: Vec<(bool, Id)> = split
        .into_iter()
        .map(|(neg, fs)| (neg, product(g, &fs)))
        .collect();
    if gather {
        common.sort();
        let f = product(g, &common);
        let inner = plain_sum(g, &rest);
        Some(g.mul(f, inner))
    } else {
        let inner = factored_sum(g, &rest, false).unwrap_or_else(|| plain_sum(g, &rest));
        Some(g.mul(common[0], inner))
    }
}

/// `Π f` as written (1 for none).
fn product(g: &mut Graph, factors: &[Id]) -> Id {
    let mut p = g.constant(1.0);
    for (k, &x) in factors.iter().enumerate() {
        p = if k == 0 { x } else { g.mul(p, x) };
    }
    p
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
        Node::Sinh(_) => g.sinh(new[0]),
        Node::Cosh(_) => g.cosh(new[0]),
        Node::Tanh(_) => g.tanh(new[0]),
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
    use crate::ctxt::Ctxt;
    use crate::ir::Input;
    use crate::{derive, parse, signature};

    /// The graph and first-order outputs of a behaviour function, before
    /// [`first_order`].
    fn derived(item: syn::ItemFn) -> (Graph, Derived) {
        let cx = Ctxt::new();
        let sig = signature::parse(&cx, &item);
        let mut g = Graph::new();
        let c = parse::lower(&cx, &mut g, &sig, &item.block).expect("lowers");
        cx.check().expect("no errors");
        let d = derive::derive(&mut g, &c, sig.positions.len(), false);
        (g, d)
    }

    /// The behaviour function `name` of the benchmark scene
    /// (`benches/support/derivatives_scene.rs`, the functions the
    /// derivative benchmarks time).
    fn scene(name: &str) -> syn::ItemFn {
        let file: syn::File =
            syn::parse_str(include_str!("../../benches/support/derivatives_scene.rs"))
                .expect("the scene file parses");
        file.items
            .into_iter()
            .find_map(|item| match item {
                syn::Item::Fn(f) if f.sig.ident == name => Some(f),
                _ => None,
            })
            .expect("the scene has the function")
    }

    /// Whether a square root or a division is under `id`.
    fn slow(g: &Graph, id: Id) -> bool {
        let shown = g.show(id);
        shown.contains("(sqrt ") || shown.contains("(/ ")
    }

    #[test]
    fn the_area_gradient_leaves_one_product_after_the_root() {
        let (mut g, d) = derived(scene("area"));
        let roots = |d: &Derived| -> Vec<Id> {
            d.c.iter().chain(d.jac.iter().flatten()).copied().collect()
        };
        let before = crate::force::cost(&g, &roots(&d));
        let d = first_order(&mut g, d);
        let after = crate::force::cost(&g, &roots(&d));
        // Two dependent operations (a product and a fused one) fewer.
        assert!(
            after.1 + 8 <= before.1,
            "a shorter chain: {before:?} -> {after:?}"
        );
        // Every entry (under its sign) is (½ · 1/|n|) times a sum of
        // products that needs neither the root nor the division.
        let mut late = None;
        for &j in d.jac.iter().flatten() {
            let j = match *g.node(j) {
                Node::Neg(a) => a,
                _ => j,
            };
            let Node::Mul(f, sum) = *g.node(j) else {
                panic!("not a product: {}", g.show(j))
            };
            assert!(slow(&g, f) && !slow(&g, sum), "{}", g.show(j));
            assert_eq!(*late.get_or_insert(f), f, "one shared factor");
        }
    }

    #[test]
    fn a_gain_inside_the_model_error_is_not_taken() {
        // The dihedral angle's J: the model predicts too little to act on
        // (see first_order), so every entry stays the node it was.
        let (mut g, d) = derived(scene("dihedral"));
        let (jac, cdot) = (d.jac.clone(), d.cdot.clone());
        let d = first_order(&mut g, d);
        assert_eq!((d.jac, d.cdot), (jac, cdot));
    }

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
        let r = rewrite(&mut g, e, &HashSet::new(), &mut memo);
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
        assert_eq!(rewrite(&mut g, e, &HashSet::new(), &mut memo), e);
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
