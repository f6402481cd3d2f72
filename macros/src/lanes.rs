//! Emitting the lane-parallel form of a program: the same `let`s as
//! [`emit`](crate::emit), over a generic number type `L: Lanes` of the
//! runtime instead of `f64`.
//!
//! Each node becomes one `let` of type `L`, in the same (topological)
//! order, with the same operations: `+ − · /` and unary minus are `L`'s
//! operators, constants and extern constants are splatted, the
//! transcendental functions are applied lane by lane (`L::map`,
//! `L::zip`), `if a op b {…} else {…}` is a lane-wise blend of both
//! (already computed) branches (`L::select`). The peepholes of the scalar
//! emitter that turn `a · (1/b)` into `a / b` and `a + (−b)` into `a − b`
//! apply here too.
//!
//! The one difference is the inverse square root. For every live `√s`
//! whose reciprocal `1/√s` is live too (a norm and a division by it),
//!
//! ```text
//! scalar:   q = √s;  r = 1/q          (a square root, then a division)
//! lanes:    (q, r) = L::sqrt_rsqrt(s)   or   r = L::rsqrt(s) when q has no other use
//! ```
//!
//! and a product `a · r` stays a product instead of becoming `a / q`.
//! `L = f64` computes this exactly as the scalar code; the runtime's
//! AVX-512 lanes use the hardware estimate and Newton steps (accuracy
//! documented there). The `(1/√s)² → 1/s` peephole of the scalar emitter is
//! not applied: with `r` at hand, `r · r` is cheaper than a division.

use crate::emit::{literal, Sources};
use crate::ir::{Fused, Graph, Id, Input, Node};
use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote, quote_spanned};

/// The emitted lane program.
pub struct LaneProgram {
    /// The `let` statements, in order.
    pub lets: Vec<TokenStream>,
    /// The number of operations (one per `let` of an operation; a fused
    /// `sqrt_rsqrt` counts as one).
    pub ops: usize,
    names: Vec<Option<TokenStream>>,
    consts: Vec<Option<f64>>,
    lanes: TokenStream,
    l_ty: Ident,
}

impl LaneProgram {
    /// The name of the program's generic number type.
    pub fn number_type() -> Ident {
        Ident::new("L", Span::mixed_site())
    }

    /// The expression for output node `id`: its local, or a splatted literal.
    pub fn value(&self, id: Id) -> TokenStream {
        if let Some(c) = self.consts[id.index()] {
            let (l, ty, c) = (&self.lanes, &self.l_ty, literal(c));
            return quote!(<#ty as #l>::splat(#c));
        }
        self.names[id.index()]
            .clone()
            .expect("an output node was emitted")
    }
}

fn local(prefix: &str, i: usize) -> Ident {
    Ident::new(&format!("{prefix}{i}"), Span::mixed_site())
}

/// What the emitted lane code is arranged for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Schedule {
    /// One evaluation's dependence chain, for long programs of which few
    /// evaluations are in flight at once: a sum absorbs its product only
    /// where the fused form is ready no later, and `a · (1/b)` is `a / b`.
    Latency,
    /// The number of operations, for short programs run over many
    /// independent states that the processor overlaps (the force program
    /// of a pair in the spring kernel): every sum with a product of its own
    /// is fused, and a reciprocal stays a division of its own that starts
    /// as soon as its operand is ready (`(1/q) · a + c` is one fused
    /// multiply-add after it, where `a / q + c` would wait for `a`).
    Throughput,
}

/// Emit the lane-parallel computation of `roots`, naming the runtime
/// through `krate`. The program's number type is called `L` (see
/// [`LaneProgram::number_type`]), the parameter accessor `param`, the
/// inputs `x`, `v`, `t`, arranged for `schedule`.
pub fn emit_lanes(
    g: &Graph,
    roots: &[Id],
    src: &Sources,
    krate: &syn::Path,
    schedule: Schedule,
) -> LaneProgram {
    let lanes = quote!(#krate::constraint::Lanes);
    let cmp = quote!(#krate::constraint::Cmp);
    let nodes = g.nodes();
    let live = g.live(roots);
    let uses = g.uses(roots, &live);
    let consts: Vec<Option<f64>> = (0..nodes.len()).map(|i| g.as_const(g.node_id(i))).collect();
    // √s → its live reciprocal 1/√s.
    let mut recip_of: Vec<Option<usize>> = vec![None; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        if let Node::Recip(q) = *n {
            if live[i] && matches!(nodes[q.index()], Node::Sqrt(_)) && consts[q.index()].is_none() {
                recip_of[q.index()] = Some(i);
            }
        }
    }
    let is_rsqrt = |id: Id| match nodes[id.index()] {
        Node::Recip(q) => recip_of[q.index()] == Some(id.index()),
        _ => false,
    };
    // Nodes folded into their users: 1/b into a/b (its single user; never
    // an inverse square root, which is cheaper as a product), −b into a − b
    // (below).
    let mut folded = vec![false; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        if !live[i] {
            continue;
        }
        let single = |id: Id| uses[id.index()] == 1;
        if let (Node::Mul(a, b), Schedule::Latency) = (n, schedule) {
            for x in [*a, *b] {
                if single(x) && matches!(nodes[x.index()], Node::Recip(_)) && !is_rsqrt(x) {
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
    // Sums of a product of their own: one fused multiply-add of the lanes.
    let (fused, absorbed) = g.fused_sums(
        roots,
        &live,
        &uses,
        schedule == Schedule::Throughput,
        |m| match nodes[m.index()] {
            Node::Mul(a, b) if !folded[a.index()] && !folded[b.index()] => Some((a, b)),
            _ => None,
        },
    );
    for (f, a) in folded.iter_mut().zip(&absorbed) {
        *f |= a;
    }
    let l_ty = LaneProgram::number_type();
    let splat = |c: f64| {
        let c = literal(c);
        quote!(<#l_ty as #lanes>::splat(#c))
    };
    let operand = |names: &[Option<TokenStream>], id: Id| -> TokenStream {
        match consts[id.index()] {
            Some(c) => splat(c),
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
    let mut names: Vec<Option<TokenStream>> = vec![None; nodes.len()];
    let mut lets = Vec::new();
    let mut ops = 0;
    let l = |name: &str| Ident::new(name, Span::call_site());
    for (i, n) in nodes.iter().enumerate() {
        if !live[i] || consts[i].is_some() || folded[i] || names[i].is_some() {
            continue;
        }
        let leaf = |prefix: &str, particle: usize, axis: usize| {
            format_ident!(
                "{}_{}_{}",
                prefix,
                src.positions[particle],
                ["x", "y", "z"][axis],
                span = Span::mixed_site()
            )
        };
        match n {
            Node::Input(Input::Pos { particle, axis }) => {
                let id = leaf("x", *particle, *axis);
                let x = Ident::new("x", Span::mixed_site());
                lets.push(quote!(let #id: #l_ty = #x[#particle][#axis];));
                names[i] = Some(quote!(#id));
                continue;
            }
            Node::Input(Input::Vel { particle, axis }) => {
                assert!(src.velocities, "velocities are read only where they exist");
                let id = leaf("v", *particle, *axis);
                let v = Ident::new("v", Span::mixed_site());
                lets.push(quote!(let #id: #l_ty = #v[#particle][#axis];));
                names[i] = Some(quote!(#id));
                continue;
            }
            Node::Input(Input::Param(k)) => {
                let id = format_ident!("p_{}", src.params[*k], span = Span::mixed_site());
                let param = Ident::new("param", Span::mixed_site());
                lets.push(quote!(let #id: #l_ty = #param(#k);));
                names[i] = Some(quote!(#id));
                continue;
            }
            Node::Input(Input::Time) => {
                let t = Ident::new("t", Span::mixed_site());
                names[i] = Some(quote!(#t));
                continue;
            }
            Node::Extern(k) => {
                let id = local("e", *k);
                let path = &g.externs[*k].path;
                let value = quote_spanned!(Span::call_site()=> #path);
                lets.push(quote!(let #id: #l_ty = <#l_ty as #lanes>::splat(#value);));
                names[i] = Some(quote!(#id));
                continue;
            }
            _ => {}
        }
        let name = local("t", i);
        let o = |id: Id| operand(&names, id);
        if let (Node::Sqrt(s), Some(r)) = (n, recip_of[i]) {
            let s = o(*s);
            let r_name = local("t", r);
            if uses[i] > 1 {
                lets.push(quote!(let (#name, #r_name): (#l_ty, #l_ty) = <#l_ty as #lanes>::sqrt_rsqrt(#s);));
                names[i] = Some(quote!(#name));
            } else {
                lets.push(quote!(let #r_name: #l_ty = <#l_ty as #lanes>::rsqrt(#s);));
            }
            names[r] = Some(quote!(#r_name));
            ops += 1;
            continue;
        }
        let call = |m: &str, args: Vec<TokenStream>| {
            let m = l(m);
            quote!(<#l_ty as #lanes>::#m(#(#args),*))
        };
        let map = |a: Id, f: &str| {
            let (x, f) = (o(a), l(f));
            quote!(<#l_ty as #lanes>::map(#x, f64::#f))
        };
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
                call(f, vec![o(a), o(b), o(c)])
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
                    let (x, y, one) = (o(inner(a)), o(inner(b)), splat(1.0));
                    quote!(#one / (#x * #y))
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
                let (x, one) = (o(a), splat(1.0));
                quote!(#one / #x)
            }
            Node::Sqrt(a) => call("sqrt", vec![o(a)]),
            Node::Abs(a) => call("abs", vec![o(a)]),
            Node::Exp(a) => map(a, "exp"),
            Node::Ln(a) => map(a, "ln"),
            Node::Sin(a) => map(a, "sin"),
            Node::Cos(a) => map(a, "cos"),
            Node::Tan(a) => map(a, "tan"),
            Node::Sinh(a) => map(a, "sinh"),
            Node::Cosh(a) => map(a, "cosh"),
            Node::Tanh(a) => map(a, "tanh"),
            Node::Asin(a) => map(a, "asin"),
            Node::Acos(a) => map(a, "acos"),
            Node::Atan(a) => map(a, "atan"),
            Node::Atan2(y, x) => {
                let (y, x) = (o(y), o(x));
                quote!(#krate::constraint::math::atan2_lanes::<#l_ty>(#y, #x))
            }
            Node::Powf(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(<#l_ty as #lanes>::zip(#a, #b, f64::powf))
            }
            Node::Powi(a, k) => {
                let x = o(a);
                let e = Ident::new("e", Span::mixed_site());
                quote!(<#l_ty as #lanes>::map(#x, |#e: f64| f64::powi(#e, #k)))
            }
            Node::Select(op, [a, b, t, e]) => {
                let (a, b, t, e) = (o(a), o(b), o(t), o(e));
                let op = l(match op.symbol() {
                    "<" => "Lt",
                    "<=" => "Le",
                    ">" => "Gt",
                    ">=" => "Ge",
                    "==" => "Eq",
                    _ => "Ne",
                });
                quote!(<#l_ty as #lanes>::select(#cmp::#op, #a, #b, #t, #e))
            }
        };
        lets.push(quote!(let #name: #l_ty = #expr;));
        ops += 1;
        names[i] = Some(quote!(#name));
    }
    LaneProgram {
        lets,
        ops,
        names,
        consts,
        lanes,
        l_ty,
    }
}
