//! Latency-aware reassociation of the products of the second derivatives.
//!
//! Differentiating twice builds the Hessian's products one factor at a
//! time, in the order the chain rule met them: for `C = |l|`,
//!
//! ```text
//! H_xx = 1/L − l_x (u_x · 1/L²)     u_x = l_x · 1/L,  1/L = √s · 1/s
//! ```
//!
//! a chain of four products hanging off the square root, which the
//! processor must wait for one after the other. A product of several
//! factors can be formed in any order (floating-point products
//! reassociated change only rounding, within an ulp or two per product);
//! the order that finishes first multiplies the factors that are ready
//! first, as Huffman's algorithm merges the lightest weights:
//!
//! ```text
//! H_xx = 1/L − (l_x l_x · 1/s) · 1/L      l_x l_x already exists (|l|² = Σ l_c l_c)
//! ```
//!
//! Here each product of the second-derivative outputs is flattened into its
//! factors (through products, and signs, up to [`MAX_FACTORS`] factors)
//! and rebuilt pairwise: always the two factors with the earliest ready
//! time in a simple latency model (an existing node — shared, so free — is
//! preferred when it is ready no later). The nodes `C`, `J` and `Ċ` use are
//! never rebuilt (`keep`), so the first-order outputs of every generated
//! function stay bit-identical; only the second derivatives are
//! re-formed, and they stay one symmetric node per pair `(p, q)`.
//!
//! # Shared pairs
//!
//! Earliest-ready pairs are chosen product by product, so products that
//! share two factors may each form their own subproduct. A second rebuild
//! first multiplies the pairs of factors that several products contain
//! (most shared first), then goes on earliest-ready. For a distance, the
//! off-diagonal entries `−l_x l_y (1/L)(1/s)` all take the `J` entry
//! `l_x · 1/L` as one factor, and `value_gradient_hessian` emits 33
//! operations instead of 39.
//!
//! Of the three forms (as differentiated, earliest-ready, shared pairs) the
//! one kept is the one that a stream of independent evaluations finishes
//! first in the model of [`crate::factor::first_order`]: operations times
//! the longest chain. For the scene's three functions that is the shared
//! form. Measured against the form kept before (earliest-ready for the
//! distance, as differentiated for the area and the dihedral, chosen by
//! the chain or the issue time, whichever was longer), best of SymPy and
//! CasADi over ours, six alternating runs, medians: distance
//! `val+grad+hess` 1.475 → 1.535, area 1.685 → 1.77, dihedral 1.70 → 1.71.

use crate::derive::Derived;
use crate::ir::{Graph, Id, Node};
use std::collections::HashMap;

/// Most factors a product is flattened into.
const MAX_FACTORS: usize = 6;

/// Cycles until a node's value is ready, by a rough model of a current
/// x86 core: additions and products 4, a division 14, a square root 16,
/// the library functions 40. The emitter computes `(1/√s)²` as `1/s` and
/// `1/√s` as `√s · (1/s)` when both are needed (see `emit.rs`); the model
/// follows it.
struct Latency {
    ready: HashMap<Id, u32>,
}

impl Latency {
    fn of(&mut self, g: &Graph, id: Id) -> u32 {
        if let Some(&r) = self.ready.get(&id) {
            return r;
        }
        let node = g.node(id).clone();
        let after = |s: &mut Self, ids: &[Id]| ids.iter().map(|&c| s.of(g, c)).max().unwrap_or(0);
        let r = match node {
            Node::Const(_) | Node::Input(_) | Node::Extern(_) => 0,
            Node::Neg(a) => after(self, &[a]) + 1,
            Node::Add(a, b) => after(self, &[a, b]) + 4,
            Node::Mul(a, b) if a == b => match rsqrt_of(g, a) {
                // (1/√s)² is emitted as 1/s.
                Some(s) => after(self, &[s]) + 14,
                None => after(self, &[a]) + 4,
            },
            Node::Mul(a, b) => after(self, &[a, b]) + 4,
            Node::Recip(a) => match rsqrt_of(g, id) {
                // 1/√s as √s · (1/s) when (1/√s)² exists, else a division
                // after the root.
                Some(s) if find_mul(g, id, id).is_some() => {
                    let sq = after(self, &[s]) + 16;
                    let inv = after(self, &[s]) + 14;
                    sq.max(inv) + 4
                }
                _ => after(self, &[a]) + 14,
            },
            Node::Sqrt(a) => after(self, &[a]) + 16,
            Node::Select(_, c) => after(self, &c) + 1,
            ref other => after(self, &other.children()) + 40,
        };
        self.ready.insert(id, r);
        r
    }
}

/// `s` when `id` is `1/√s`.
fn rsqrt_of(g: &Graph, id: Id) -> Option<Id> {
    match *g.node(id) {
        Node::Recip(q) => match *g.node(q) {
            Node::Sqrt(s) => Some(s),
            _ => None,
        },
        _ => None,
    }
}

/// The existing node `a · b`, if any (operands in the order of the
/// smart constructor: a constant first, else the smaller id).
fn find_mul(g: &Graph, a: Id, b: Id) -> Option<Id> {
    let (ac, bc) = (g.as_const(a).is_some(), g.as_const(b).is_some());
    let (a, b) = if (bc && !ac) || (ac == bc && b < a) {
        (b, a)
    } else {
        (a, b)
    };
    g.find(&Node::Mul(a, b))
}

/// `d` with its second derivatives (`H` and `∂Ċ/∂x`) reassociated; `C`,
/// `J`, `Ċ` and every node they use unchanged.
pub fn second_order(g: &mut Graph, mut d: Derived) -> Derived {
    let first: Vec<Id> =
        d.c.iter()
            .chain(d.jac.iter().flatten())
            .chain(&d.cdot)
            .copied()
            .collect();
    let keep = g.live(&first);
    let mut ids: Vec<Id> = d
        .hess
        .iter()
        .flatten()
        .flatten()
        .chain(d.dcdot_dx.iter().flatten())
        .copied()
        .collect();
    ids.sort();
    ids.dedup();
    let mut products = Vec::new();
    let earliest = reassociate(g, &ids, &keep, None, Some(&mut products));
    let pairs = pair_counts(&products);
    let shared = reassociate(g, &ids, &keep, Some(&pairs), None);
    // Keep the form that the model says a stream of evaluations finishes
    // first (operations times the longest chain, as `factor::first_order`):
    // the earliest-ready products end the chain sooner but may share fewer
    // subproducts (more operations); the shared pairs save operations and
    // may lengthen the chain a little. Ties keep the simpler form.
    let with = |new: &[Id]| -> Vec<Id> { first.iter().chain(new).copied().collect() };
    let stream = |roots: &[Id]| {
        let (path, ops) = cost(g, roots);
        u64::from(path) * u64::from(ops)
    };
    let old_cost = stream(&with(&ids));
    let (earliest_cost, shared_cost) = (stream(&with(&earliest)), stream(&with(&shared)));
    let new = if shared_cost < earliest_cost.min(old_cost) {
        shared
    } else if earliest_cost < old_cost {
        earliest
    } else {
        return d;
    };
    let map: HashMap<Id, Id> = ids.into_iter().zip(new).collect();
    for id in d
        .hess
        .iter_mut()
        .flatten()
        .flatten()
        .chain(d.dcdot_dx.iter_mut().flatten())
    {
        *id = map[id];
    }
    d
}

/// How many of the products contain each pair of factors `(a, b)`,
/// `a < b`.
type Pairs = HashMap<(Id, Id), u32>;

/// The pairs of factors of `products` (one factor list per product node)
/// and how many products contain each.
fn pair_counts(products: &[Vec<Id>]) -> Pairs {
    let mut pairs = Pairs::new();
    for factors in products {
        let mut seen = Vec::new();
        for (i, &a) in factors.iter().enumerate() {
            for &b in &factors[i + 1..] {
                let key = (a.min(b), a.max(b));
                if !seen.contains(&key) {
                    seen.push(key);
                    *pairs.entry(key).or_insert(0) += 1;
                }
            }
        }
    }
    pairs
}

/// What [`rebuild`] carries along.
struct Rebuild<'a> {
    keep: &'a [bool],
    lat: Latency,
    done: HashMap<Id, Id>,
    /// With `Some`, the pairs of factors that several products contain are
    /// multiplied first, most shared first, so that the products share
    /// the node (for a distance's Hessian, `l_x · 1/|l|`, which is also a
    /// `J` entry); the earliest-ready order otherwise.
    shared: Option<&'a Pairs>,
    /// The factor lists of the products rebuilt, when asked for.
    record: Option<&'a mut Vec<Vec<Id>>>,
}

/// Rebuild `roots` with their products reassociated (module docs); nodes
/// marked in `keep` are left as they are. Returns the new roots, in order.
/// `shared`: see [`Rebuild::shared`]; `record` receives each product's
/// factors.
fn reassociate(
    g: &mut Graph,
    roots: &[Id],
    keep: &[bool],
    shared: Option<&Pairs>,
    record: Option<&mut Vec<Vec<Id>>>,
) -> Vec<Id> {
    let mut cx = Rebuild {
        keep,
        lat: Latency {
            ready: HashMap::new(),
        },
        done: HashMap::new(),
        shared,
        record,
    };
    roots.iter().map(|&r| rebuild(g, r, &mut cx)).collect()
}

fn rebuild(g: &mut Graph, id: Id, cx: &mut Rebuild) -> Id {
    if cx.keep.get(id.index()).copied().unwrap_or(false) {
        return id;
    }
    if let Some(&r) = cx.done.get(&id) {
        return r;
    }
    let node = g.node(id).clone();
    let out = match node {
        Node::Mul(..) => {
            let mut factors = Vec::new();
            let mut negative = false;
            flatten(g, id, &mut factors, &mut negative);
            let factors: Vec<Id> = factors.into_iter().map(|f| rebuild(g, f, cx)).collect();
            if let Some(record) = cx.record.as_mut() {
                record.push(factors.clone());
            }
            let factors = match cx.shared {
                Some(pairs) => share_pairs(g, factors, pairs),
                None => factors,
            };
            let product = pairwise(g, factors, &mut cx.lat);
            if negative {
                g.neg(product)
            } else {
                product
            }
        }
        Node::Add(a, b) => {
            let (a, b) = (rebuild(g, a, cx), rebuild(g, b, cx));
            g.add(a, b)
        }
        Node::Neg(a) => {
            let a = rebuild(g, a, cx);
            g.neg(a)
        }
        // Other operations keep their form; their operands are products
        // rarely, and reassociating through them would change nothing.
        _ => id,
    };
    cx.done.insert(id, out);
    out
}

/// `factors` with every pair that other products contain too replaced by
/// its product, the pair most products contain first.
fn share_pairs(g: &mut Graph, mut factors: Vec<Id>, pairs: &Pairs) -> Vec<Id> {
    loop {
        let mut best: Option<(u32, usize, usize)> = None;
        for i in 0..factors.len() {
            for j in i + 1..factors.len() {
                let (a, b) = (factors[i], factors[j]);
                let n = pairs.get(&(a.min(b), a.max(b))).copied().unwrap_or(0);
                if n >= 2 && best.is_none_or(|(m, ..)| n > m) {
                    best = Some((n, i, j));
                }
            }
        }
        let Some((_, i, j)) = best else {
            return factors;
        };
        let m = g.mul(factors[i], factors[j]);
        factors.swap_remove(j);
        factors.swap_remove(i);
        factors.push(m);
    }
}

/// The factors of the product `id` (through products and signs), at most
/// [`MAX_FACTORS`]: a factor that would exceed the limit stays whole.
fn flatten(g: &Graph, id: Id, factors: &mut Vec<Id>, negative: &mut bool) {
    let mut work = vec![id];
    while let Some(x) = work.pop() {
        match *g.node(x) {
            Node::Mul(a, b) if factors.len() + work.len() + 2 <= MAX_FACTORS => {
                work.push(b);
                work.push(a);
            }
            Node::Neg(a) if matches!(g.node(a), Node::Mul(..)) => {
                *negative = !*negative;
                work.push(a);
            }
            _ => factors.push(x),
        }
    }
}

/// The product of `factors`, merging the two earliest-ready factors at each
/// step (an existing product ready no later than that merge is taken
/// instead, free).
fn pairwise(g: &mut Graph, mut factors: Vec<Id>, lat: &mut Latency) -> Id {
    while factors.len() > 1 {
        let mut order: Vec<usize> = (0..factors.len()).collect();
        order.sort_by_key(|&i| (lat.of(g, factors[i]), factors[i]));
        let (i, j) = (order[0], order[1]);
        let best = lat.of(g, factors[i]).max(lat.of(g, factors[j])) + 4;
        let mut pick = (i, j);
        'search: for (x, &p) in order.iter().enumerate() {
            for &q in &order[x + 1..] {
                if let Some(m) = find_mul(g, factors[p], factors[q]) {
                    if lat.of(g, m) <= best {
                        pick = (p, q);
                        break 'search;
                    }
                }
            }
        }
        let (p, q) = pick;
        let m = g.mul(factors[p], factors[q]);
        let (hi, lo) = (p.max(q), p.min(q));
        factors.swap_remove(hi);
        factors.swap_remove(lo);
        factors.push(m);
    }
    factors[0]
}

/// The modelled critical path of computing `roots` (cycles) and the
/// number of operations.
fn cost(g: &Graph, roots: &[Id]) -> (u32, u32) {
    let mut lat = Latency {
        ready: HashMap::new(),
    };
    let path = roots.iter().map(|&r| lat.of(g, r)).max().unwrap_or(0);
    let live = g.live(roots);
    let ops = live
        .iter()
        .zip(g.nodes())
        .filter(|(l, n)| **l && n.is_op())
        .count() as u32;
    (path, ops)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ctxt::Ctxt;
    use crate::{derive, parse, signature};

    #[test]
    fn the_distance_hessian_shares_the_jacobian_products() {
        let item: syn::ItemFn = syn::parse_quote! {
            fn distance(a: Vec3, b: Vec3, r: f64) -> f64 { (a - b).norm() - r }
        };
        let cx = Ctxt::new();
        let sig = signature::parse(&cx, &item);
        let mut g = Graph::new();
        let c = parse::lower(&cx, &mut g, &sig, &item.block).expect("lowers");
        cx.check().expect("no errors");
        let d = derive::derive(&mut g, &c, 2, false);
        let d = second_order(&mut g, d);
        let jac: Vec<Id> = d.jac[0].clone();
        // Every off-diagonal entry of the (a, a) block is ± a J entry times
        // one other factor: the pair (l_p, 1/L) formed once, as J's.
        for p in 0..3 {
            for q in 0..3 {
                if p == q {
                    continue;
                }
                let mut h = d.hess[0][p][q];
                if let Node::Neg(a) = *g.node(h) {
                    h = a;
                }
                let Node::Mul(x, y) = *g.node(h) else {
                    panic!("H[{p}][{q}] is not a product: {}", g.show(h))
                };
                assert!(
                    jac.contains(&x) || jac.contains(&y),
                    "H[{p}][{q}] = {}",
                    g.show(h)
                );
            }
        }
    }
}
