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
    let new = reassociate(g, &ids, &keep);
    // Keep the form that the model says finishes first: the reassociated
    // products end the critical path sooner but may share fewer
    // subproducts (more operations), which a long program pays for.
    let mut roots_old = first.clone();
    roots_old.extend(&ids);
    let mut roots_new = first;
    roots_new.extend(&new);
    let (old_cost, new_cost) = (cost(g, &roots_old), cost(g, &roots_new));
    if new_cost.0 >= old_cost.0 {
        return d;
    }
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

/// Rebuild `roots` with their products reassociated (module docs); nodes
/// marked in `keep` are left as they are. Returns the new roots, in order.
pub fn reassociate(g: &mut Graph, roots: &[Id], keep: &[bool]) -> Vec<Id> {
    let mut lat = Latency {
        ready: HashMap::new(),
    };
    let mut done: HashMap<Id, Id> = HashMap::new();
    roots
        .iter()
        .map(|&r| rebuild(g, r, keep, &mut lat, &mut done))
        .collect()
}

fn rebuild(
    g: &mut Graph,
    id: Id,
    keep: &[bool],
    lat: &mut Latency,
    done: &mut HashMap<Id, Id>,
) -> Id {
    if keep.get(id.index()).copied().unwrap_or(false) {
        return id;
    }
    if let Some(&r) = done.get(&id) {
        return r;
    }
    let node = g.node(id).clone();
    let out = match node {
        Node::Mul(..) => {
            let mut factors = Vec::new();
            let mut negative = false;
            flatten(g, id, &mut factors, &mut negative);
            let factors: Vec<Id> = factors
                .into_iter()
                .map(|f| rebuild(g, f, keep, lat, done))
                .collect();
            let product = pairwise(g, factors, lat);
            if negative {
                g.neg(product)
            } else {
                product
            }
        }
        Node::Add(a, b) => {
            let (a, b) = (
                rebuild(g, a, keep, lat, done),
                rebuild(g, b, keep, lat, done),
            );
            g.add(a, b)
        }
        Node::Neg(a) => {
            let a = rebuild(g, a, keep, lat, done);
            g.neg(a)
        }
        // Other operations keep their form; their operands are products
        // rarely, and reassociating through them would change nothing.
        _ => id,
    };
    done.insert(id, out);
    out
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

/// Operations issued per cycle in the cost model.
const ISSUE: u32 = 3;

/// The modelled cycles of computing `roots` and storing them: the longer of
/// the critical path and the issue time of the operations and stores;
/// with the critical path and the operation count.
fn cost(g: &Graph, roots: &[Id]) -> (u32, u32, u32) {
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
    let stores = roots.len() as u32;
    (path.max((ops + stores) / ISSUE), path, ops)
}
