//! Emitting straight-line Rust for a set of output nodes.
//!
//! Only the nodes reachable from the outputs are emitted (dead-code pruning:
//! the value function does not compute the Jacobian's reciprocals, and the
//! garbage left by differentiation is never seen). They are emitted in id
//! order, which is a topological order, one `let` per operation, so every
//! shared subexpression is computed exactly once. Two peepholes undo the
//! IR's canonical forms where that is cheaper:
//!
//! ```text
//! a · (1/b)  →  a / b      when 1/b has no other use (else one reciprocal, many products)
//! a + (−b)   →  a − b      always (−b is computed only for its other uses)
//! 1/√s, (1/√s)²  →  1/s, √s · (1/s)   when both are needed (the division
//!                                     no longer waits for the square root)
//! a·b + c        →  mul_add(a, b, c)  when a·b has no other use and fusing
//!                                     does not lengthen the chain (also
//!                                     a·b − c, c − a·b: Graph::fused_sums;
//!                                     with emit_with(.., true), whenever
//!                                     a·b has no other use)
//! ```
//!
//! `mul_add` is the runtime's `constraint::fma`: one fused instruction
//! where the code is compiled for a target with FMA
//! (`-C target-cpu=native`), a product and a sum otherwise, so a default
//! build computes exactly what it did without the peephole.
//!
//! The code is plain `f64` arithmetic: no dual numbers, no interpretation.
//! Generated locals have mixed-site hygiene, so they cannot collide with
//! names of the user's code; constants of the user's code keep their own
//! span, so a type error in one points at the user's line.

use crate::ir::{Fused, Graph, Id, Input, Node};
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote, quote_spanned};

/// How the emitted function reads its inputs.
pub struct Sources {
    /// Names of the position arguments (for readable locals).
    pub positions: Vec<String>,
    /// Parameter slots' local names.
    pub params: Vec<Ident>,
    /// How each parameter slot is read (`self.r`, `self.anchor.x`).
    pub param_access: Vec<TokenStream>,
    /// Whether velocities are available (`v` is an argument).
    pub velocities: bool,
    /// The runtime's fused multiply-add helpers (`krate::constraint::fma`).
    pub fma: TokenStream,
    /// The runtime's inline elementary functions (`krate::constraint::math`).
    pub math: TokenStream,
}

/// The emitted body of one function.
pub struct Program {
    /// The `let` statements, in order.
    pub lets: Vec<TokenStream>,
    /// The number of arithmetic operations (one per `let` of an operation).
    pub ops: usize,
    names: Vec<Option<TokenStream>>,
    /// The `let` after which each node's value exists (none for constants
    /// and the time argument).
    defined: Vec<Option<usize>>,
    g_consts: Vec<Option<f64>>,
}

impl Program {
    /// The `let`s, each statement of `stores` (the node an output reads,
    /// and the statement writing it) placed right after the `let` of its
    /// node (stores of constants and of time first). A value-gradient-
    /// Hessian program's outputs are then written as soon as they are
    /// computed instead of all staying live to the end, where the last
    /// statement would write them: fewer registers spilled.
    pub fn with_stores(&self, stores: Vec<(Id, TokenStream)>) -> Vec<TokenStream> {
        let mut after: Vec<Vec<TokenStream>> = vec![Vec::new(); self.lets.len()];
        let mut first = Vec::new();
        for (id, stmt) in stores {
            match self.defined[id.index()] {
                Some(k) => after[k].push(stmt),
                None => first.push(stmt),
            }
        }
        let mut out = first;
        for (l, stores) in self.lets.iter().zip(after) {
            out.push(l.clone());
            out.extend(stores);
        }
        out
    }

    /// The expression for output node `id`: its local, or a literal.
    pub fn value(&self, id: Id) -> TokenStream {
        if let Some(c) = self.g_consts[id.index()] {
            return literal(c);
        }
        self.names[id.index()]
            .clone()
            .expect("an output node was emitted")
    }
}

fn local(prefix: &str, i: usize) -> Ident {
    Ident::new(&format!("{prefix}{i}"), Span::mixed_site())
}

/// An `f64` literal, exactly (shortest round-trip digits).
pub fn literal(c: f64) -> TokenStream {
    if c.is_nan() {
        quote!(f64::NAN)
    } else if c == f64::INFINITY {
        quote!(f64::INFINITY)
    } else if c == f64::NEG_INFINITY {
        quote!(f64::NEG_INFINITY)
    } else if c < 0.0 {
        let l = Literal::f64_suffixed(-c);
        quote!((-#l))
    } else {
        let l = Literal::f64_suffixed(c);
        quote!(#l)
    }
}

/// Emit the computation of `roots`.
pub fn emit(g: &Graph, roots: &[Id], src: &Sources) -> Program {
    emit_with(g, roots, src, false)
}

/// [`emit`], and with `every` each sum with a product of its own is fused
/// whatever the latency model says ([`Graph::fused_sums`]): fewer
/// operations for code whose evaluations the processor overlaps.
pub fn emit_with(g: &Graph, roots: &[Id], src: &Sources, every: bool) -> Program {
    let nodes = g.nodes();
    let live = g.live(roots);
    let uses = g.uses(roots, &live);
    let consts: Vec<Option<f64>> = (0..nodes.len()).map(|i| g.as_const(g.node_id(i))).collect();
    let mut names: Vec<Option<TokenStream>> = vec![None; nodes.len()];
    // defined[i]: the `let` after which node i's value exists.
    let mut defined: Vec<Option<usize>> = vec![None; nodes.len()];
    let mut lets = Vec::new();
    let mut ops = 0;
    // Nodes folded into their users: 1/b into a/b (its single user), −b
    // into a − b (below).
    let mut folded = vec![false; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        if !live[i] {
            continue;
        }
        let single =
            |id: Id, want: fn(&Node) -> bool| uses[id.index()] == 1 && want(&nodes[id.index()]);
        if let Node::Mul(a, b) = *n {
            for x in [a, b] {
                if single(x, |n| matches!(n, Node::Recip(_))) {
                    folded[x.index()] = true;
                }
            }
        }
    }
    // −b is subtracted by every sum that uses it (a + (−b) is a − b
    // exactly), so it is computed only if something else needs its value.
    for (f, subtracted) in folded.iter_mut().zip(g.subtracted_negations(roots, &live)) {
        *f |= subtracted;
    }
    let neg = |id: Id| g.is_neg(id);
    // 1/√s whose square 1/s is also needed: 1/s is computed from s directly
    // and 1/√s = √s · (1/s), so the division runs beside the square root
    // instead of after it (one rounding more on 1/√s, well inside an ulp
    // or two; 1/s overflows exactly where (1/√s)² did).
    let mut recip_sq: Vec<Option<(Id, Id)>> = vec![None; nodes.len()]; // R → (M = R·R, s)
    for (i, n) in nodes.iter().enumerate() {
        if let Node::Mul(a, b) = *n {
            if live[i] && a == b {
                if let Node::Recip(q) = nodes[a.index()] {
                    if let Node::Sqrt(s) = nodes[q.index()] {
                        if consts[s.index()].is_none() && !folded[a.index()] {
                            recip_sq[a.index()] = Some((g.node_id(i), s));
                        }
                    }
                }
            }
        }
    }
    // Sums of a product of their own: one fused multiply-add (see
    // `fma` in the runtime: fused where the target has the instruction).
    let squares: Vec<bool> = {
        let mut sq = vec![false; nodes.len()];
        for (m, _) in recip_sq.iter().flatten() {
            sq[m.index()] = true;
        }
        sq
    };
    let (fused, absorbed) = g.fused_sums(roots, &live, &uses, every, |m| match nodes[m.index()] {
        Node::Mul(a, b) if !folded[a.index()] && !folded[b.index()] && !squares[m.index()] => {
            Some((a, b))
        }
        _ => None,
    });
    for (f, a) in folded.iter_mut().zip(&absorbed) {
        *f |= a;
    }
    let operand = |names: &[Option<TokenStream>], id: Id| -> TokenStream {
        match consts[id.index()] {
            Some(c) => literal(c),
            None => names[id.index()]
                .clone()
                .expect("children are emitted first"),
        }
    };
    let inner = |id: Id| -> Id {
        match nodes[id.index()] {
            Node::Recip(x) | Node::Neg(x) => x,
            _ => id,
        }
    };
    for (i, n) in nodes.iter().enumerate() {
        if !live[i] || consts[i].is_some() {
            continue;
        }
        let name = match n {
            Node::Input(Input::Pos { particle, axis }) => {
                let id = format_ident!(
                    "x_{}_{}",
                    src.positions[*particle],
                    ["x", "y", "z"][*axis],
                    span = Span::mixed_site()
                );
                let x = Ident::new("x", Span::mixed_site());
                lets.push(quote!(let #id: f64 = #x[#particle][#axis];));
                names[i] = Some(quote!(#id));
                defined[i] = Some(lets.len() - 1);
                continue;
            }
            Node::Input(Input::Vel { particle, axis }) => {
                let id = format_ident!(
                    "v_{}_{}",
                    src.positions[*particle],
                    ["x", "y", "z"][*axis],
                    span = Span::mixed_site()
                );
                let v = Ident::new("v", Span::mixed_site());
                assert!(src.velocities, "velocities are read only where they exist");
                lets.push(quote!(let #id: f64 = #v[#particle][#axis];));
                names[i] = Some(quote!(#id));
                defined[i] = Some(lets.len() - 1);
                continue;
            }
            Node::Input(Input::Param(k)) => {
                let id = format_ident!("p_{}", src.params[*k], span = Span::mixed_site());
                let access = &src.param_access[*k];
                lets.push(quote!(let #id: f64 = #access;));
                names[i] = Some(quote!(#id));
                defined[i] = Some(lets.len() - 1);
                continue;
            }
            Node::Input(Input::Time) => {
                let t = Ident::new("t", Span::mixed_site());
                names[i] = Some(quote!(#t));
                continue;
            }
            Node::Extern(k) => {
                let e = &g.externs[*k];
                let id = local("e", *k);
                let path = &e.path;
                lets.push(quote_spanned!(proc_macro2::Span::call_site()=> let #id: f64 = #path;));
                names[i] = Some(quote!(#id));
                defined[i] = Some(lets.len() - 1);
                continue;
            }
            _ if folded[i] || names[i].is_some() => continue,
            _ => local("t", i),
        };
        if let (Some((m, s)), Node::Recip(q)) = (recip_sq[i], n) {
            let m_name = local("t", m.index());
            let (s, q) = (operand(&names, s), operand(&names, *q));
            lets.push(quote!(let #m_name: f64 = 1.0f64 / #s;));
            lets.push(quote!(let #name: f64 = #q * #m_name;));
            ops += 2;
            names[m.index()] = Some(quote!(#m_name));
            names[i] = Some(quote!(#name));
            defined[m.index()] = Some(lets.len() - 2);
            defined[i] = Some(lets.len() - 1);
            continue;
        }
        let o = |id: Id| operand(&names, id);
        let fma = &src.fma;
        let expr = match *n {
            Node::Const(_) | Node::Input(_) | Node::Extern(_) => {
                unreachable!("leaves handled above")
            }
            Node::Add(..) if fused[i].is_some() => {
                let (f, a, b, c) = match fused[i].expect("checked") {
                    Fused::MulAdd { a, b, c } => ("mul_add", a, b, c),
                    Fused::MulSub { a, b, c } => ("mul_sub", a, b, c),
                    Fused::NegMulAdd { a, b, c } => ("neg_mul_add", a, b, c),
                };
                let (f, a, b, c) = (Ident::new(f, Span::call_site()), o(a), o(b), o(c));
                quote!(#fma::#f(#a, #b, #c))
            }
            Node::Add(a, b) => match (neg(a), neg(b)) {
                (false, true) => {
                    let (x, y) = (o(a), o(inner(b)));
                    quote!(#x - #y)
                }
                (true, false) => {
                    let (x, y) = (o(b), o(inner(a)));
                    quote!(#x - #y)
                }
                (true, true) => {
                    let (x, y) = (o(inner(a)), o(inner(b)));
                    quote!(-(#x + #y))
                }
                (false, false) => {
                    let (x, y) = (o(a), o(b));
                    quote!(#x + #y)
                }
            },
            Node::Mul(a, b) => match (folded[a.index()], folded[b.index()]) {
                (false, true) => {
                    let (x, y) = (o(a), o(inner(b)));
                    quote!(#x / #y)
                }
                (true, false) => {
                    let (x, y) = (o(b), o(inner(a)));
                    quote!(#x / #y)
                }
                (true, true) => {
                    let (x, y) = (o(inner(a)), o(inner(b)));
                    quote!(1.0f64 / (#x * #y))
                }
                (false, false) => {
                    let (x, y) = (o(a), o(b));
                    quote!(#x * #y)
                }
            },
            Node::Neg(a) => {
                let x = o(a);
                quote!(-#x)
            }
            Node::Recip(a) => {
                let x = o(a);
                quote!(1.0f64 / #x)
            }
            Node::Sqrt(a) => method(o(a), "sqrt", None),
            Node::Exp(a) => method(o(a), "exp", None),
            Node::Ln(a) => method(o(a), "ln", None),
            Node::Sin(a) => method(o(a), "sin", None),
            Node::Cos(a) => method(o(a), "cos", None),
            Node::Tan(a) => method(o(a), "tan", None),
            Node::Sinh(a) => method(o(a), "sinh", None),
            Node::Cosh(a) => method(o(a), "cosh", None),
            Node::Tanh(a) => method(o(a), "tanh", None),
            Node::Asin(a) => method(o(a), "asin", None),
            Node::Acos(a) => method(o(a), "acos", None),
            Node::Atan(a) => method(o(a), "atan", None),
            Node::Abs(a) => method(o(a), "abs", None),
            Node::Atan2(y, x) => {
                let (math, y, x) = (&src.math, o(y), o(x));
                quote!(#math::atan2(#y, #x))
            }
            Node::Powf(a, b) => method(o(a), "powf", Some(o(b))),
            Node::Powi(a, k) => {
                let x = o(a);
                quote!(f64::powi(#x, #k))
            }
            Node::Select(op, [a, b, t, e]) => {
                let (a, b, t, e) = (o(a), o(b), o(t), o(e));
                let op: TokenStream = op.symbol().parse().expect("an operator");
                quote!(if #a #op #b { #t } else { #e })
            }
        };
        lets.push(quote!(let #name: f64 = #expr;));
        ops += 1;
        names[i] = Some(quote!(#name));
        defined[i] = Some(lets.len() - 1);
    }
    Program {
        lets,
        ops,
        names,
        defined,
        g_consts: consts,
    }
}

fn method(recv: TokenStream, name: &str, arg: Option<TokenStream>) -> TokenStream {
    let m = Ident::new(name, Span::call_site());
    match arg {
        Some(a) => quote!(f64::#m(#recv, #a)),
        None => quote!(f64::#m(#recv)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sources() -> Sources {
        Sources {
            positions: vec!["a".into(), "b".into(), "c".into()],
            params: Vec::new(),
            param_access: Vec::new(),
            velocities: false,
            fma: quote!(fma),
            math: quote!(math),
        }
    }

    /// `(b − a)(c − a)`: the shared `−a` of both differences is not
    /// computed, each sum is a subtraction.
    #[test]
    fn a_shared_negation_becomes_subtractions() {
        let mut g = Graph::new();
        let [a, b, c] = [0, 1, 2].map(|particle| g.input(Input::Pos { particle, axis: 0 }));
        let (u, w) = (g.sub(b, a), g.sub(c, a));
        let root = g.mul(u, w);
        let p = emit(&g, &[root], &sources());
        let code: Vec<String> = p.lets.iter().map(|l| l.to_string()).collect();
        assert_eq!(p.ops, 3, "{code:#?}");
        assert_eq!(
            code.iter().filter(|l| l.contains("_x - x_a_x")).count(),
            2,
            "{code:#?}"
        );
    }

    /// When `−a` is also needed by itself (here an output), it is computed
    /// once for that use, and the sums still subtract `a`.
    #[test]
    fn a_negation_needed_elsewhere_is_computed_once() {
        let mut g = Graph::new();
        let [a, b, c] = [0, 1, 2].map(|particle| g.input(Input::Pos { particle, axis: 0 }));
        let (u, w) = (g.sub(b, a), g.sub(c, a));
        let minus_a = g.neg(a);
        let p = emit(&g, &[u, w, minus_a], &sources());
        let code: Vec<String> = p.lets.iter().map(|l| l.to_string()).collect();
        assert_eq!(p.ops, 3, "{code:#?}");
        assert_eq!(
            code.iter().filter(|l| l.contains("= - ")).count(),
            1,
            "{code:#?}"
        );
        assert_eq!(
            code.iter().filter(|l| l.contains("_x - x_a_x")).count(),
            2,
            "{code:#?}"
        );
    }
    /// A product ready late plus an addend ready early: one fused
    /// multiply-add (the sum need not wait for the product and then for
    /// the addition).
    #[test]
    fn a_late_product_and_an_early_addend_are_one_fused_multiply_add() {
        let mut g = Graph::new();
        let [a, b, c] = [0, 1, 2].map(|particle| g.input(Input::Pos { particle, axis: 0 }));
        let u = g.sqrt(a);
        let m = g.mul(u, b);
        let root = g.add(m, c);
        let p = emit(&g, &[root], &sources());
        let code: Vec<String> = p.lets.iter().map(|l| l.to_string()).collect();
        assert_eq!(p.ops, 2, "{code:#?}");
        assert!(
            code.iter().any(|l| l.contains("fma :: mul_add")),
            "{code:#?}"
        );
        // And as a subtraction of the product: c − √a·b.
        let neg = g.neg(m);
        let root = g.add(c, neg);
        let code: Vec<String> = emit(&g, &[root], &sources())
            .lets
            .iter()
            .map(|l| l.to_string())
            .collect();
        assert!(
            code.iter().any(|l| l.contains("fma :: neg_mul_add")),
            "{code:#?}"
        );
    }

    /// No fusion where it would lengthen the chain (the addend is the late
    /// one: a sum chained through fused multiply-adds waits longer per
    /// link), nor where the product has another use.
    #[test]
    fn fusion_keeps_chains_short_and_products_needed_elsewhere() {
        let mut g = Graph::new();
        let [a, b, c, d] = [0, 1, 2, 0].map(|particle| g.input(Input::Pos { particle, axis: 1 }));
        let late = g.sqrt(c);
        let m = g.mul(a, b);
        let root = g.add(m, late);
        let code: Vec<String> = emit(&g, &[root], &sources())
            .lets
            .iter()
            .map(|l| l.to_string())
            .collect();
        assert!(!code.iter().any(|l| l.contains("mul_add")), "{code:#?}");
        let u = g.sqrt(a);
        let shared = g.mul(u, b);
        let sum = g.add(shared, d);
        let other = g.mul(shared, c);
        let code: Vec<String> = emit(&g, &[sum, other], &sources())
            .lets
            .iter()
            .map(|l| l.to_string())
            .collect();
        assert!(!code.iter().any(|l| l.contains("mul_add")), "{code:#?}");
    }
}
