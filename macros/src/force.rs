//! The force program: the damped energy force's terms as nodes of the
//! graph, so that the simplifier sees the force and not only its parts.
//!
//! ```text
//! s_k = −ks C_k − kd Ċ_k          T_i = Σ_k s_k J_ki         (reference eq. 2)
//! ```
//!
//! `ks` and `kd` are two more parameters (after the function's own). The
//! runtime computes the same terms from `C`, `J`, `Ċ` (`EnergyForce::terms`);
//! building them here lets two rewrites apply that the separate parts hide.
//!
//! **A common factor of the Jacobian** (one component, `D = 1`). When every
//! non-zero entry of `J` is a product with one shared factor `f`,
//! `J_ia = f h_ia` (for `C = |l| − r`: `f = 1/|l|`, `h = ±l`), the terms are
//! `T_ia = (s f) h_ia`: one product `s f` instead of one per entry.
//!
//! **Expansion over the roots.** The scale `s f` is expanded into a sum of
//! monomials whose factors are the graph's other nodes raised to
//! half-integer powers: `√q` is `q^½`, `1/√q` is `q^−½`, `1/q` is `q^−1`.
//! Sums are expanded only where they hold such a root or reciprocal (their
//! other factors stay whole), products of powers of one base add their
//! exponents, and like monomials merge. Every odd power is then written as
//! `√q` times an integer power (`q^−½ = √q · q^−1`), and the sum is
//! rebuilt by factoring out, again and again, the factor that most
//! monomials share (a reciprocal before a root before anything else). For a
//! distance spring,
//!
//! ```text
//! s f = (−ks (√q − r) − kd (1/√q) l·l̇) (1/√q)
//!     = −ks + ks r q^−½ − kd (l·l̇) q^−1              (√q q^−½ = 1, q^−½ q^−½ = q^−1)
//!     = −ks + (1/q) ((ks r) √q − kd (l·l̇))
//! ```
//!
//! which is the hand-written spring kernel's form: the square root and the
//! division start side by side from `q`, and `ks r` depends only on the
//! parameters. The expanded form is kept when it costs less than the plain
//! one ([`cost`]: operations that do not depend on the parameters alone,
//! a square root, division or library call counted as four, then the
//! length of the longest dependence chain) and when it keeps every
//! singular point: the cancellation `√q q^−½ = 1` is not exact at `q = 0`
//! (`0 · ∞` is NaN), so the expanded form must still divide by every base
//! the plain form divides by. The values agree with the plain form's to
//! rounding (a few units in the last place of the terms' size: the
//! expansion moves roundings, and `−ks + ks r/|l|` cancels near rest as
//! `|l| − r` does). One range shrinks: `1/q` overflows where `1/√q` does
//! not, so a distance force is infinite or NaN once `|l|²` is below the
//! smallest normal number (`|l| < 1.5·10⁻¹⁵⁴`), as the hand-written spring
//! kernel's is, and the system refuses the step there as at `|l| = 0`.

use crate::derive::Derived;
use crate::ir::{Graph, Id, Input, Node};
use std::collections::{BTreeMap, HashMap, HashSet};

/// Most monomials an expansion may hold before the node is kept whole.
const MAX_MONOMIALS: usize = 16;

/// Largest power of a base in a monomial, in halves (`q^±4`); a product
/// past it is kept whole.
const MAX_POWER: i32 = 8;

/// The terms `T_ia` (index `3i + a`) of the damped energy force of `d`
/// over `n` particles, with `ks` and `kd` read as parameters `params` and
/// `params + 1`. A slot whose Jacobian mirrors another's (`mirrors[i] =
/// Some(j)`) gets `−T_j`.
pub fn terms(
    g: &mut Graph,
    d: &Derived,
    n: usize,
    params: usize,
    mirrors: &[Option<usize>],
) -> Vec<Id> {
    let ks = g.input(Input::Param(params));
    let kd = g.input(Input::Param(params + 1));
    let s: Vec<Id> =
        d.c.iter()
            .zip(&d.cdot)
            .map(|(&c, &cdot)| {
                let a = g.mul(ks, c);
                let b = g.mul(kd, cdot);
                let sum = g.add(a, b);
                g.neg(sum)
            })
            .collect();
    let own: Vec<usize> = (0..3 * n).filter(|p| mirrors[p / 3].is_none()).collect();
    let mut out = vec![g.constant(0.0); 3 * n];
    if d.c.len() == 1 {
        factored(g, s[0], &d.jac[0], &own, &mut out);
    } else {
        for &p in &own {
            let mut sum = g.constant(0.0);
            for (k, &sk) in s.iter().enumerate() {
                let t = g.mul(sk, d.jac[k][p]);
                sum = g.add(sum, t);
            }
            out[p] = sum;
        }
    }
    for i in 0..n {
        if let Some(j) = mirrors[i] {
            for a in 0..3 {
                out[3 * i + a] = g.neg(out[3 * j + a]);
            }
        }
    }
    out
}

/// `out[p] = s J_p` for the entries `own`, with the Jacobian's common
/// factor taken out and the scale expanded where that is cheaper.
fn factored(g: &mut Graph, s: Id, jac: &[Id], own: &[usize], out: &mut [Id]) {
    let live: Vec<usize> = own
        .iter()
        .copied()
        .filter(|&p| !g.is_zero(jac[p]))
        .collect();
    let factors = |g: &Graph, id: Id| -> Vec<Id> {
        match *g.node(id) {
            Node::Mul(a, b) => vec![a, b],
            _ => vec![id],
        }
    };
    let common = live.first().and_then(|&p0| {
        factors(g, jac[p0]).into_iter().find(|&f| {
            g.as_const(f).is_none() && live.iter().all(|&p| factors(g, jac[p]).contains(&f))
        })
    });
    let (scale, rest): (Id, Vec<Id>) = match common {
        Some(f) => {
            let scale = g.mul(s, f);
            let rest = live
                .iter()
                .map(|&p| match *g.node(jac[p]) {
                    _ if jac[p] == f => g.constant(1.0),
                    Node::Mul(a, b) if a == f => b,
                    Node::Mul(a, _) => a,
                    _ => unreachable!("every entry has the factor"),
                })
                .collect();
            (scale, rest)
        }
        None => (s, live.iter().map(|&p| jac[p]).collect()),
    };
    let build = |g: &mut Graph, scale: Id| -> Vec<Id> {
        rest.iter()
            .map(|&h| match g.as_const(h) {
                Some(1.0) => scale,
                Some(-1.0) => g.neg(scale),
                _ => g.mul(scale, h),
            })
            .collect()
    };
    let plain = build(g, scale);
    let mut chosen = plain.clone();
    if let Some(expanded) = expand(g, scale) {
        let alternative = build(g, expanded);
        if cost(g, &alternative) < cost(g, &plain) {
            chosen = alternative;
        }
    }
    for (&p, t) in live.iter().zip(chosen) {
        out[p] = t;
    }
}

/// A monomial: a coefficient and bases with half-integer exponents
/// (`q^(e/2)`).
#[derive(Clone, Debug)]
struct Monomial {
    coef: f64,
    powers: BTreeMap<Id, i32>,
}

/// The sum of monomials of `id`, expanded over its roots and reciprocals
/// (see the module docs); `None` when too large.
struct Expander<'g> {
    g: &'g Graph,
    radical: HashMap<Id, bool>,
    /// Each node's expansion, computed once (a graph shares nodes, so an
    /// unmemoised walk could visit a node exponentially often).
    done: HashMap<Id, Option<Vec<Monomial>>>,
    /// Every base that appeared with a negative exponent before merging.
    divided: HashSet<Id>,
}

impl<'g> Expander<'g> {
    fn new(g: &'g Graph) -> Self {
        Expander {
            g,
            radical: HashMap::new(),
            done: HashMap::new(),
            divided: HashSet::new(),
        }
    }

    /// Whether `id` holds a root or reciprocal outside any sum of plain
    /// terms: worth expanding.
    fn radical(&mut self, id: Id) -> bool {
        if let Some(&r) = self.radical.get(&id) {
            return r;
        }
        let r = match *self.g.node(id) {
            Node::Sqrt(_) | Node::Recip(_) => true,
            Node::Add(a, b) | Node::Mul(a, b) => self.radical(a) || self.radical(b),
            Node::Neg(a) => self.radical(a),
            _ => false,
        };
        self.radical.insert(id, r);
        r
    }

    fn atom(id: Id, e: i32) -> Vec<Monomial> {
        vec![Monomial {
            coef: 1.0,
            powers: BTreeMap::from([(id, e)]),
        }]
    }

    fn of(&mut self, id: Id) -> Option<Vec<Monomial>> {
        if let Some(m) = self.done.get(&id) {
            return m.clone();
        }
        let m = self.expand(id);
        self.done.insert(id, m.clone());
        m
    }

    /// The expansion of an operand: its own, or the operand whole (a base
    /// to the first power) when it has none.
    fn part(&mut self, id: Id) -> Vec<Monomial> {
        self.of(id).unwrap_or_else(|| Self::atom(id, 2))
    }

    fn expand(&mut self, id: Id) -> Option<Vec<Monomial>> {
        let g = self.g;
        let m = match *g.node(id) {
            Node::Const(bits) => vec![Monomial {
                coef: f64::from_bits(bits),
                powers: BTreeMap::new(),
            }],
            Node::Neg(a) => {
                let mut m = self.part(a);
                m.iter_mut().for_each(|t| t.coef = -t.coef);
                m
            }
            Node::Add(a, b) if self.radical(id) => {
                let mut m = self.part(a);
                m.extend(self.part(b));
                m
            }
            Node::Mul(a, b) => {
                let (x, y) = (self.part(a), self.part(b));
                if x.len() * y.len() > MAX_MONOMIALS {
                    return None;
                }
                let mut m = Vec::with_capacity(x.len() * y.len());
                for p in &x {
                    for q in &y {
                        let mut powers = p.powers.clone();
                        for (&base, &e) in &q.powers {
                            let sum = powers.get(&base).copied().unwrap_or(0) + e;
                            if sum.abs() > MAX_POWER {
                                return None;
                            }
                            powers.insert(base, sum);
                        }
                        m.push(Monomial {
                            coef: p.coef * q.coef,
                            powers,
                        });
                    }
                }
                m
            }
            Node::Sqrt(q) => Self::atom(q, 1),
            Node::Recip(r) => match *g.node(r) {
                Node::Sqrt(q) => Self::atom(q, -1),
                _ => Self::atom(r, -2),
            },
            _ => Self::atom(id, 2),
        };
        for t in &m {
            self.divided
                .extend(t.powers.iter().filter(|(_, &e)| e < 0).map(|(&b, _)| b));
        }
        (m.len() <= MAX_MONOMIALS).then_some(m)
    }
}

/// `id` rebuilt from its expansion, or `None` when it cannot be expanded
/// or the expansion would lose a singular point.
fn expand(g: &mut Graph, id: Id) -> Option<Id> {
    let mut ex = Expander::new(g);
    let terms = ex.of(id)?;
    let divided = ex.divided;
    // Merge like monomials; drop the bases whose exponents cancelled.
    let mut merged: BTreeMap<Vec<(Id, i32)>, f64> = BTreeMap::new();
    for t in terms {
        let key: Vec<(Id, i32)> = t.powers.into_iter().filter(|&(_, e)| e != 0).collect();
        *merged.entry(key).or_insert(0.0) += t.coef;
    }
    merged.retain(|_, c| *c != 0.0);
    let still: HashSet<Id> = merged
        .keys()
        .flatten()
        .filter(|(_, e)| *e < 0)
        .map(|&(b, _)| b)
        .collect();
    if !divided.is_subset(&still) {
        return None;
    }
    // Each monomial as a coefficient and a list of factor nodes: q^(2m+1)/2
    // is √q times q^m (a reciprocal for m < 0).
    let mut monomials: Vec<(f64, Vec<Id>)> = Vec::new();
    for (powers, coef) in merged {
        let mut factors = Vec::new();
        for (base, e) in powers {
            let (whole, odd) = (e.div_euclid(2), e.rem_euclid(2));
            if odd == 1 {
                factors.push(g.sqrt(base));
            }
            let f = if whole < 0 { g.recip(base) } else { base };
            for _ in 0..whole.unsigned_abs() {
                factors.push(f);
            }
        }
        monomials.push((coef, factors));
    }
    // Every factor exists now; rebuilding adds only sums and products.
    let params = only_params(g);
    Some(rebuild(g, monomials, &params))
}

/// How eagerly a factor is taken out of a sum: reciprocals, then roots.
fn rank(g: &Graph, f: Id) -> u8 {
    match g.node(f) {
        Node::Recip(_) => 2,
        Node::Sqrt(_) => 1,
        _ => 0,
    }
}

/// `Σ coef Π factors`, taking out the factor most monomials share first.
/// `params`: [`only_params`] of the graph before the rebuild (every factor
/// is in it).
fn rebuild(g: &mut Graph, monomials: Vec<(f64, Vec<Id>)>, params: &[bool]) -> Id {
    let mut count: BTreeMap<Id, usize> = BTreeMap::new();
    for (_, fs) in &monomials {
        let mut seen: Vec<Id> = fs.clone();
        seen.dedup();
        for f in seen {
            *count.entry(f).or_insert(0) += 1;
        }
    }
    let best = count
        .iter()
        .filter(|(_, &c)| c >= 2)
        .max_by_key(|(&f, &c)| (c, rank(g, f), std::cmp::Reverse(f)))
        .map(|(&f, _)| f);
    let Some(f) = best else {
        let mut sum = g.constant(0.0);
        for (coef, fs) in monomials {
            let t = product(g, coef, fs, params);
            sum = g.add(sum, t);
        }
        return sum;
    };
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for (coef, mut fs) in monomials {
        match fs.iter().position(|&x| x == f) {
            Some(i) => {
                fs.remove(i);
                with.push((coef, fs));
            }
            None => without.push((coef, fs)),
        }
    }
    let inner = rebuild(g, with, params);
    let taken = g.mul(f, inner);
    let rest = rebuild(g, without, params);
    g.add(rest, taken)
}

/// `coef Π factors`, the factors that depend on parameters alone first (a
/// product of them is the same for every evaluation with those
/// parameters).
fn product(g: &mut Graph, coef: f64, mut factors: Vec<Id>, params: &[bool]) -> Id {
    factors.sort_by_key(|&f| (!params[f.index()], f));
    let mut p = g.constant(1.0);
    let mut first = true;
    for f in factors {
        p = if first { f } else { g.mul(p, f) };
        first = false;
    }
    match coef {
        1.0 => p,
        -1.0 => g.neg(p),
        c if first => g.constant(c),
        c => {
            let c = g.constant(c);
            g.mul(c, p)
        }
    }
}

/// For every node, whether it depends on parameters (and constants) alone
/// (the nodes are in topological order: children first).
fn only_params(g: &Graph) -> Vec<bool> {
    let mut mask: Vec<bool> = Vec::with_capacity(g.nodes().len());
    for n in g.nodes() {
        let own = match n {
            Node::Const(_) | Node::Extern(_) | Node::Input(Input::Param(_)) => true,
            Node::Input(_) => false,
            n => n.children().iter().all(|c| mask[c.index()]),
        };
        mask.push(own);
    }
    mask
}

/// The cost of computing `roots`: operations that do not depend on the
/// parameters alone (a square root, division or library call counts as
/// four; a negation none, as it folds into a subtraction), then the
/// longest dependence chain.
pub fn cost(g: &Graph, roots: &[Id]) -> (usize, u32) {
    let live = g.live(roots);
    let params = only_params(g);
    let mut ops = 0;
    let mut ready = vec![0u32; g.nodes().len()];
    for (i, n) in g.nodes().iter().enumerate() {
        if !live[i] {
            continue;
        }
        let (weight, latency) = match n {
            Node::Const(_) | Node::Input(_) | Node::Extern(_) => (0, 0),
            Node::Neg(_) => (0, 0),
            Node::Add(..) | Node::Mul(..) | Node::Select(..) => (1, 4),
            Node::Recip(_) => (4, 14),
            Node::Sqrt(_) => (4, 16),
            _ => (4, 40),
        };
        if !params[i] {
            ops += weight;
        }
        let after = n
            .children()
            .iter()
            .map(|c| ready[c.index()])
            .max()
            .unwrap_or(0);
        ready[i] = after + latency;
    }
    let chain = roots.iter().map(|r| ready[r.index()]).max().unwrap_or(0);
    (ops, chain)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ctxt::Ctxt;
    use crate::{derive, factor, parse, reassoc, signature};

    /// The graph and derivatives of a behaviour function.
    fn compile(item: syn::ItemFn) -> (Graph, Derived, usize, usize) {
        let cx = Ctxt::new();
        let sig = signature::parse(&cx, &item);
        let mut g = Graph::new();
        let c = parse::lower(&cx, &mut g, &sig, &item.block).expect("lowers");
        cx.check().expect("no errors");
        let n = sig.positions.len();
        let d = derive::derive(&mut g, &c, n, false);
        let d = factor::first_order(&mut g, d);
        let d = reassoc::second_order(&mut g, d);
        (g, d, n, sig.params.len())
    }

    #[test]
    fn a_distance_spring_becomes_the_hand_written_form() {
        let (mut g, d, n, p) = compile(syn::parse_quote! {
            fn distance(a: Vec3, b: Vec3, r: f64) -> f64 { (a - b).norm() - r }
        });
        let t = terms(&mut g, &d, n, p, &[None, Some(0)]);
        // T_a,x = (−ks + (1/q) (ks r √q − kd l·l̇)) l_x, q = |l|².
        // Parameters: p0 = r, p1 = ks, p2 = kd.
        let shown = g.show(t[0]);
        assert_eq!(shown.matches("(sqrt ").count(), 1, "one root: {shown}");
        assert_eq!(shown.matches("(/ ").count(), 1, "one division: {shown}");
        assert!(
            !shown.contains("(/ (sqrt"),
            "no division by the root: {shown}"
        );
        assert!(shown.contains("(- p1)"), "the −ks term: {shown}");
        assert!(shown.contains("(* p0 p1)"), "ks r: {shown}");
        // b mirrors a.
        assert!(matches!(g.node(t[3]), Node::Neg(x) if *x == t[0]));
        // Cheaper than s J entry by entry, and than the factored plain form.
        let ks = g.input(Input::Param(p));
        let kd = g.input(Input::Param(p + 1));
        let s = {
            let a = g.mul(ks, d.c[0]);
            let b = g.mul(kd, d.cdot[0]);
            let sum = g.add(a, b);
            g.neg(sum)
        };
        let naive: Vec<Id> = (0..3).map(|a| g.mul(s, d.jac[0][a])).collect();
        assert!(cost(&g, &t[..3]) < cost(&g, &naive));
    }

    #[test]
    fn expansion_keeps_every_division() {
        // x / x: the expansion would cancel to 1 and lose x = 0.
        let mut g = Graph::new();
        let x = g.input(Input::Pos {
            particle: 0,
            axis: 0,
        });
        let r = g.recip(x);
        let e = g.mul(x, r);
        assert_eq!(expand(&mut g, e), None);
        // √x / x keeps 1/x (as √x · 1/x).
        let s = g.sqrt(x);
        let e = g.mul(s, r);
        let got = expand(&mut g, e).expect("expands");
        assert!(matches!(g.node(got), Node::Mul(..)), "{}", g.show(got));
        // (1/√x)² is 1/x.
        let q = g.recip(s);
        let e = g.mul(q, q);
        let got = expand(&mut g, e).expect("expands");
        assert_eq!(got, r);
    }

    #[test]
    fn shared_nodes_are_expanded_once() {
        // y_{k+1} = y_k · y_k / √q, 60 levels: a tree of 2⁶⁰ leaves, a
        // graph of 180 nodes. The expansion finishes at once: one monomial
        // per level, and where a power would pass q^±4 the product is kept
        // whole, a base of its own.
        let mut g = Graph::new();
        let q = g.input(Input::Pos {
            particle: 0,
            axis: 0,
        });
        let s = g.sqrt(q);
        let r = g.recip(s);
        let mut y = g.input(Input::Pos {
            particle: 0,
            axis: 1,
        });
        for _ in 0..60 {
            let yy = g.mul(y, y);
            y = g.mul(yy, r);
        }
        let mut ex = Expander::new(&g);
        let m = ex.of(y).expect("one monomial");
        assert_eq!(m.len(), 1);
        assert!(m[0].powers.values().all(|e| e.abs() <= MAX_POWER));
    }

    #[test]
    fn sums_without_roots_stay_whole() {
        let mut g = Graph::new();
        let [a, b, c] = [0, 1, 2].map(|axis| g.input(Input::Pos { particle: 0, axis }));
        let ab = g.add(a, b);
        let abc = g.mul(ab, c);
        let mut ex = Expander::new(&g);
        let m = ex.of(abc).expect("small");
        assert_eq!(m.len(), 1, "(a + b) c is one monomial of two bases");
        assert_eq!(m[0].powers.len(), 2);
    }
}
