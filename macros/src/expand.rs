//! Expansion of `#[constraint]`: the original function, and beside it the
//! struct, its `Constraint` implementation and its `.spring(ks, kd)`.
//!
//! For `fn distance(a: Vec3, b: Vec3, #[rest] r: f64) -> f64` the output is
//!
//! ```text
//! fn distance(…) -> f64 { … }          the function, minus the argument markers (`.dot(v)` → `.dot(&v)`)
//! mod __phasespace_distance {          the struct alone, in a module of its own
//!     pub struct Distance { pub particles: [usize; 2], pub r: f64 }
//! }
//! pub use __phasespace_distance::*;    … re-exported by a glob, which an item of the same name shadows
//! const _: fn() = …;                   … so this check sees a clash: one error, at the attribute
//! impl Distance {
//!     pub fn new(particles, r) -> Self
//!     pub fn at_rest(particles, positions: &[Vec3]) -> Result<Self, SimError>   (with a #[rest])
//!     pub fn spring(self, ks, kd) -> EnergyForce<Self, 2, 1>
//! }
//! impl Constraint<2, 1> for Distance { value, eval (C, J, Ċ), eval_second (+ H, ∂Ċ/∂x),
//!                                      parameter, eval_lanes (eval on L: Lanes, lanes.rs) }
//! impl Gradients<2, 1> for Distance {  value_gradient (C, J), value_gradient_hessian (C, J, H),
//!                                      and their `_into` forms }
//! impl ConstraintType for Distance {   kind() }
//! ```
//!
//! When the input has errors, the errors are emitted together with a stub
//! of the same shape (as thiserror's fallback) and the function with its
//! body replaced by `unimplemented!()`, so that neither uses of `Distance`
//! elsewhere nor rustc's own reading of the body add errors to the macro's.

use crate::attr::{self, Args};
use crate::ctxt::Ctxt;
use crate::derive::{derive, Derived};
use crate::diff;
use crate::dump;
use crate::emit::{emit, emit_with, Program, Sources};
use crate::factor;
use crate::force;
use crate::ir::Input;
use crate::ir::{Graph, Id, Node};
use crate::lanes::{emit_lanes, LaneProgram, Schedule};
use crate::parse;
use crate::reassoc;
use crate::signature::{self, Field, Output, Rest, Signature};
use proc_macro2::{Span, TokenStream, TokenTree};
use quote::{quote, quote_spanned};
use syn::{Ident, ItemFn};

/// Expand `#[constraint(args)] item`.
pub fn expand(args: TokenStream, input: TokenStream) -> TokenStream {
    let cx = Ctxt::new();
    let args = Args::parse(&cx, args);
    let item: ItemFn = match syn::parse2(input.clone()) {
        Ok(item) => item,
        Err(_) => {
            let err = syn::Error::new_spanned(
                &input,
                "#[constraint] applies to a free function `fn name(a: Vec3, …, k: f64, …) -> f64 or Vec3`",
            )
            .into_compile_error();
            return quote!(#input #err);
        }
    };
    let sig = signature::parse(&cx, &item);
    let mut g = Graph::new();
    let lowered = parse::lower_with_helpers(&cx, &mut g, &sig, &item.block, &args.helpers);
    if let Some(helper) = lowered.pending.first() {
        return ask_helper(&args, helper, &input);
    }
    let c = lowered.c;
    let slope = match (&c, &sig.rest) {
        (Some(c), Some(rest)) if !cx.has_errors() => check_rest(&cx, &mut g, c, rest),
        _ => None,
    };
    let mut original = strip_markers(item.clone());
    // The function stays callable, but a user who only uses its struct
    // should not be told it is never used.
    original.attrs.push(syn::parse_quote!(#[allow(dead_code)]));
    let shape = Shape::new(&args, &item, &sig, slope);
    match (cx.check(), c) {
        (Ok(()), Some(c)) => {
            let derived = derive(&mut g, &c, sig.positions.len(), sig.time.is_some());
            let derived = factor::first_order(&mut g, derived);
            let derived = reassoc::second_order(&mut g, derived);
            let mirrors = mirror_slots(&g, &derived, shape.n);
            let n_params = sig.params.len();
            let force = force::terms(&mut g, &derived, shape.n, n_params, &mirrors);
            let value = factor::value_roots(&mut g, &derived.c);
            let generated = generate(
                &args,
                &shape,
                &sig,
                &g,
                &derived,
                (&mirrors, &force),
                &value,
            );
            original.block = Box::new(borrow_vector_arguments(&original.block));
            quote!(#original #generated)
        }
        (result, _) => {
            let errors = result.err().map(|e| e.into_compile_error());
            let stub = fallback(&args, &shape);
            // The body is the macro's to report on: rustc reading it too
            // would repeat each error in its own words (a nalgebra trait
            // dump for `a * b`).
            let msg = format!(
                "`{}` did not compile: see the errors of #[constraint]",
                sig.name
            );
            original.block = Box::new(syn::parse_quote!({ ::core::unimplemented!(#msg) }));
            original
                .attrs
                .push(syn::parse_quote!(#[allow(unused_variables, unreachable_code)]));
            quote!(#original #errors #stub)
        }
    }
}

/// The expansion that asks the helper called as `path` for its body: the
/// helper's macro (`path!`, defined by `#[constraint::helper]` beside the
/// function, see `helper.rs`) expands to this item again under
/// `#[constraint(<args>, __helper("path", { <its fn> }))]`, and expansion
/// goes on from there with one helper more (the errors of the body are
/// reported once every helper is at hand).
fn ask_helper(args: &Args, path: &syn::Path, item: &TokenStream) -> TokenStream {
    let krate = &args.krate;
    let key = parse::path_key(path);
    let given = &args.tokens;
    let sep = (!given.is_empty()).then(|| quote!(,));
    let span = path
        .segments
        .last()
        .map_or_else(Span::call_site, |s| s.ident.span());
    let mac = quote_spanned!(span=> #path!);
    quote! {
        #mac { [#krate::constraint::__constraint] [#given #sep] #key #item }
    }
}

/// The rule of `#[rest]`: `C` is scalar and depends on the rest parameter
/// `p` as `g(x) + s·p` with a nonzero constant `s = ∂C/∂p` (the symbolic
/// derivative, simplified, is a constant), and `p` does not appear in the
/// comparison of an `if` (so that `C` at `p = 0` takes the same branches as
/// at the rest value). Returns `s`.
fn check_rest(cx: &Ctxt, g: &mut Graph, c: &[Id], rest: &Rest) -> Option<f64> {
    let name = &rest.ident;
    if c.len() != 1 {
        cx.error_spanned_by(
            &rest.attr,
            format!("`#[rest]` needs a scalar C (`-> f64`): one parameter `{name}` cannot be the rest value of a vector"),
        );
        return None;
    }
    let p = g.input(Input::Param(rest.slot));
    let ds = diff::gradient(g, c[0], &[p])[0];
    let slope = g.as_const(ds).filter(|s| *s != 0.0 && s.is_finite());
    let Some(slope) = slope else {
        let why = if g.is_zero(ds) {
            format!("C does not depend on `{name}`")
        } else {
            format!("∂C/∂{name} is not a constant")
        };
        cx.error_spanned_by(
            &rest.attr,
            format!("`#[rest]` marks the parameter `{name}` that C depends on as `… − {name}` (∂C/∂{name} a nonzero constant), so that `at_rest` can solve C = 0 for it; here {why}"),
        );
        return None;
    };
    let mut depends = vec![false; g.nodes().len()];
    let mut in_condition = false;
    let live = g.live(c);
    for i in 0..g.nodes().len() {
        let node = &g.nodes()[i];
        depends[i] = i == p.index() || node.children().iter().any(|k| depends[k.index()]);
        if let Node::Select(_, ids) = node {
            in_condition |= live[i] && (depends[ids[0].index()] || depends[ids[1].index()]);
        }
    }
    if in_condition {
        cx.error_spanned_by(
            &rest.attr,
            format!("the rest parameter `{name}` appears in the condition of an `if`: `at_rest` solves C = 0 for it from C at `{name} = 0`, which must take the same branch"),
        );
        return None;
    }
    Some(slope)
}

/// The original function, with the argument markers (`#[time]`,
/// `#[param]`, `#[rest]`, which only this macro understands) removed.
fn strip_markers(mut item: ItemFn) -> ItemFn {
    for arg in item.sig.inputs.iter_mut() {
        if let syn::FnArg::Typed(pt) = arg {
            pt.attrs.retain(|a| !attr::is_marker(a));
        }
    }
    item
}

/// The body with the argument of every `.dot(v)` and `.cross(v)` that is
/// not a reference written `.dot(&(v))`, as nalgebra takes it: the macro
/// accepts both forms, and so must the function.
pub fn borrow_vector_arguments(block: &syn::Block) -> syn::Block {
    fn walk(tokens: TokenStream) -> TokenStream {
        let tts: Vec<TokenTree> = tokens.into_iter().collect();
        let mut out = Vec::with_capacity(tts.len());
        for (i, tt) in tts.iter().enumerate() {
            let tt = match tt {
                TokenTree::Group(grp) => {
                    let inner = walk(grp.stream());
                    let method = i >= 2
                        && grp.delimiter() == proc_macro2::Delimiter::Parenthesis
                        && matches!(&tts[i - 1], TokenTree::Ident(m) if m == "dot" || m == "cross")
                        && matches!(&tts[i - 2], TokenTree::Punct(p) if p.as_char() == '.');
                    let borrowed = matches!(inner.clone().into_iter().next(), Some(TokenTree::Punct(p)) if p.as_char() == '&');
                    let inner = if method && !borrowed && !inner.is_empty() {
                        let span = grp.span();
                        quote_spanned!(span=> &(#inner))
                    } else {
                        inner
                    };
                    let mut new = proc_macro2::Group::new(grp.delimiter(), inner);
                    new.set_span(grp.span());
                    TokenTree::Group(new)
                }
                other => other.clone(),
            };
            out.push(tt);
        }
        out.into_iter().collect()
    }
    let tokens = walk(quote!(#block));
    syn::parse2(tokens).unwrap_or_else(|_| block.clone())
}

/// What the struct looks like, known even when the body has errors.
struct Shape {
    fn_name: Ident,
    name: Ident,
    vis: syn::Visibility,
    docs: Vec<syn::Attribute>,
    n: usize,
    d: usize,
    fields: Vec<Field>,
    slots: Vec<String>,
    access: Vec<TokenStream>,
    positions: Vec<Ident>,
    time: Option<Ident>,
    rest: Option<(Rest, f64)>,
}

impl Shape {
    fn new(args: &Args, item: &ItemFn, sig: &Signature, slope: Option<f64>) -> Shape {
        Shape {
            fn_name: sig.name.clone(),
            name: args.name.clone().unwrap_or_else(|| {
                Ident::new(&upper_camel(&sig.name.to_string()), sig.name.span())
            }),
            vis: item.vis.clone(),
            docs: item
                .attrs
                .iter()
                .filter(|a| a.path().is_ident("doc"))
                .cloned()
                .collect(),
            n: sig.positions.len(),
            d: sig.output.map_or(1, Output::dim),
            fields: sig.fields.clone(),
            slots: sig.slot_names.clone(),
            access: sig.param_access.clone(),
            positions: sig.positions.clone(),
            time: sig.time.clone(),
            rest: sig.rest.clone().map(|r| (r, slope.unwrap_or(-1.0))),
        }
    }

    /// The hidden module holding the struct.
    fn module(&self) -> Ident {
        Ident::new(&format!("__phasespace_{}", self.fn_name), Span::call_site())
    }

    /// The struct by the path that does not depend on what else the
    /// user's module defines.
    fn path(&self) -> TokenStream {
        let (m, name) = (self.module(), &self.name);
        quote!(#m::#name)
    }

    /// The struct definition (in its module, re-exported), the check for a
    /// clash of its name, and the inherent `new`, `at_rest` and `spring`.
    fn definition(&self, krate: &syn::Path) -> TokenStream {
        let Shape {
            fn_name,
            name,
            vis,
            docs,
            n,
            d,
            fields,
            positions,
            ..
        } = self;
        let list = positions
            .iter()
            .map(|p| format!("`{p}`"))
            .collect::<Vec<_>>()
            .join(", ");
        let note = format!(
            "Generated by `#[constraint]` from the behaviour function `{fn_name}`: holds the \
             particles [{list}] and the parameters; implements `Constraint<{n}, {d}>` \
             (`C`, its Jacobian, `Ċ` and second derivatives as straight-line code), \
             `Gradients<{n}, {d}>` and `ConstraintType`, and becomes a damped energy force \
             with [`spring`](Self::spring)."
        );
        let particles_doc =
            format!("The particle indices bound to the arguments [{list}], in that order.");
        let ty = |f: &Field| {
            if f.vector {
                quote!(#krate::Vec3)
            } else {
                quote!(f64)
            }
        };
        let struct_fields = fields.iter().map(|f| {
            let (p, t) = (&f.ident, ty(f));
            let doc = format!("The parameter `{p}` of `{fn_name}`.");
            quote!(#[doc = #doc] pub #p: #t,)
        });
        let sep = if docs.is_empty() {
            None
        } else {
            Some(quote!(#[doc = ""]))
        };
        let module = self.module();
        let inner = inner_visibility(vis);
        let path = self.path();
        let clash = format!(
            "`#[constraint]` on `fn {fn_name}` generates a struct named `{name}`, and this module already defines another item `{name}`"
        );
        let label = format!("`{name}` is generated here");
        let help = format!(
            "rename the other item, or give the generated struct another name with `#[constraint(name = \"{name}Constraint\")]`"
        );
        let at = Span::call_site();
        let checked = Ident::new(&name.to_string(), at);
        let new_args = fields.iter().map(|f| {
            let (p, t) = (&f.ident, ty(f));
            quote!(#p: #t)
        });
        let new_fields = fields.iter().map(|f| &f.ident);
        let new_doc = format!(
            "The constraint over `particles` (bound to [{list}]) with the parameters in the function's order."
        );
        let at_rest = self.at_rest(krate);
        quote! {
            #[doc(hidden)]
            mod #module {
                #[allow(unused_imports)]
                use super::*;

                #(#docs)*
                #sep
                #[doc = #note]
                #[derive(Clone, Copy, Debug, PartialEq)]
                #inner struct #name {
                    #[doc = #particles_doc]
                    pub particles: [usize; #n],
                    #(#struct_fields)*
                }
            }
            #[allow(unused_imports)]
            #vis use #module::*;

            // Beside an item of the user's called `#name`, the glob above is
            // shadowed and `#checked` below is that item: one error, here.
            const _: fn() = {
                #[diagnostic::on_unimplemented(message = #clash, label = #label, note = #help)]
                trait Generated {}
                impl Generated for #path {}
                fn generated<T: Generated>() {}
                generated::<#checked>
            };

            impl #path {
                #[doc = #new_doc]
                // One argument per parameter of the behaviour function.
                #[allow(clippy::too_many_arguments)]
                pub fn new(particles: [usize; #n], #(#new_args),*) -> Self {
                    Self { particles, #(#new_fields),* }
                }

                #at_rest

                /// The damped energy force of this behaviour function
                /// (reference eq. 2): `fᵢ = (−ks C − kd Ċ) ∂C/∂xᵢ`, with stiffness
                /// `ks` and damping `kd`.
                pub fn spring(self, ks: f64, kd: f64) -> #krate::EnergyForce<Self, #n, #d> {
                    #krate::EnergyForce::new(self, ks, kd)
                }
            }
        }
    }

    /// `at_rest(particles, positions[, t], <the other parameters>)`: the
    /// rest parameter `p` set to `−C(x; p = 0)/s` (`s = ∂C/∂p`), which is
    /// `C = 0` at `x`, since `C = g(x) + s·p`.
    fn at_rest(&self, krate: &syn::Path) -> Option<TokenStream> {
        let (rest, slope) = self.rest.as_ref()?;
        let Shape {
            fn_name,
            n,
            d,
            fields,
            time,
            ..
        } = self;
        let positions = Ident::new("positions", Span::mixed_site());
        let (x, c, r, slot, i) = (
            Ident::new("x", Span::mixed_site()),
            Ident::new("c", Span::mixed_site()),
            Ident::new("rest", Span::mixed_site()),
            Ident::new("slot", Span::mixed_site()),
            Ident::new("i", Span::mixed_site()),
        );
        let t_arg = time.as_ref().map(|t| quote!(#t: f64,));
        let t_val = match time {
            Some(t) => quote!(#t),
            None => quote!(0.0),
        };
        let args = fields.iter().filter(|f| f.ident != rest.ident).map(|f| {
            let p = &f.ident;
            if f.vector {
                quote!(#p: #krate::Vec3)
            } else {
                quote!(#p: f64)
            }
        });
        let inits = fields.iter().map(|f| {
            let p = &f.ident;
            if f.ident == rest.ident {
                quote!(#p: 0.0)
            } else {
                quote!(#p)
            }
        });
        let rest_name = rest.ident.to_string();
        let rest_ident = &rest.ident;
        let slope = emit_literal(*slope);
        let name_str = fn_name.to_string();
        let time_doc = time
            .as_ref()
            .map(|t| format!(" at time `{t}`"))
            .unwrap_or_default();
        let doc = format!(
            "The constraint over `particles` with the rest parameter `{rest_name}` chosen so that \
             `C = 0` at `positions[particles[i]]`{time_doc}, and the other parameters as given. \
             An index past the end of `positions` is a `SimError::ParticleOutOfRange`, a rest \
             value that is not finite (C not finite there) a `SimError::InvalidParameter`."
        );
        Some(quote! {
            #[doc = #doc]
            // One argument per parameter of the behaviour function.
            #[allow(clippy::too_many_arguments)]
            pub fn at_rest(
                particles: [usize; #n],
                #positions: &[#krate::Vec3],
                #t_arg
                #(#args),*
            ) -> ::core::result::Result<Self, #krate::SimError> {
                let mut #x = [#krate::Vec3::zeros(); #n];
                for (#slot, &#i) in #x.iter_mut().zip(particles.iter()) {
                    *#slot = *#positions.get(#i).ok_or(#krate::SimError::ParticleOutOfRange {
                        owner: #name_str,
                        index: #i,
                        len: #positions.len(),
                    })?;
                }
                let mut #c = Self { particles, #(#inits),* };
                let #r = -<Self as #krate::Constraint<#n, #d>>::value(&#c, &#x, #t_val)[0] / #slope;
                if !#r.is_finite() {
                    return ::core::result::Result::Err(#krate::SimError::InvalidParameter {
                        owner: #name_str,
                        parameter: #rest_name,
                        expected: "finite (C is not finite at the given positions)",
                        value: #r,
                    });
                }
                #c.#rest_ident = #r;
                ::core::result::Result::Ok(#c)
            }
        })
    }
}

/// A float literal token.
fn emit_literal(v: f64) -> TokenStream {
    crate::emit::literal(v)
}

/// The visibility, inside the struct's module, that is `vis` outside it.
fn inner_visibility(vis: &syn::Visibility) -> TokenStream {
    match vis {
        syn::Visibility::Public(_) => quote!(pub),
        syn::Visibility::Inherited => quote!(pub(super)),
        syn::Visibility::Restricted(r) => {
            let path = &r.path;
            let first = path.segments.first().map(|s| s.ident.to_string());
            match first.as_deref() {
                Some("crate") if path.segments.len() == 1 => quote!(pub(crate)),
                Some("self") if path.segments.len() == 1 => quote!(pub(super)),
                Some("super") if path.segments.len() == 1 => quote!(pub(in super::super)),
                Some("crate") => quote!(pub(in #path)),
                Some("self") => {
                    let rest = path.segments.iter().skip(1);
                    quote!(pub(in super #(::#rest)*))
                }
                _ => quote!(pub(in super::#path)),
            }
        }
    }
}

/// `point_on_plane` → `PointOnPlane`.
fn upper_camel(s: &str) -> String {
    s.split('_')
        .filter(|w| !w.is_empty())
        .map(|w| {
            let mut c = w.chars();
            c.next()
                .map(|f| f.to_uppercase().chain(c).collect::<String>())
                .unwrap_or_default()
        })
        .collect()
}

/// Slots whose Jacobian is exactly the negation of an earlier slot's:
/// `mirrors[i] = Some(j)` when `J_i = −J_j` node for node in every component
/// (zero entries never count: `−0` has other bits than `0`).
fn mirror_slots(g: &Graph, d: &Derived, n: usize) -> Vec<Option<usize>> {
    let negates = |x: Id, y: Id| match (g.node(x), g.node(y)) {
        (Node::Neg(a), _) if *a == y => true,
        (_, Node::Neg(b)) if *b == x => true,
        (Node::Const(a), Node::Const(b)) => {
            let (a, b) = (f64::from_bits(*a), f64::from_bits(*b));
            a != 0.0 && a == -b
        }
        _ => false,
    };
    (0..n)
        .map(|i| {
            (0..i).find(|&j| {
                d.jac
                    .iter()
                    .all(|row| (0..3).all(|a| negates(row[3 * i + a], row[3 * j + a])))
            })
        })
        .collect()
}

/// The generated items; `force` is the slots' mirrors and the force
/// program's terms (`force::terms`), `value` the roots of the value
/// program (`factor::value_roots`).
fn generate(
    args: &Args,
    shape: &Shape,
    sig: &Signature,
    g: &Graph,
    d: &Derived,
    force: (&[Option<usize>], &[Id]),
    value: &[Id],
) -> TokenStream {
    let (mirror_of, force_terms) = force;
    let krate = &args.krate;
    let definition = shape.definition(krate);
    let Shape {
        fn_name, n, d: dim, ..
    } = shape;
    let name = &shape.path();
    let params = &sig.params;
    let x = Ident::new("x", Span::mixed_site());
    let v = Ident::new("v", Span::mixed_site());
    let t = Ident::new("t", Span::mixed_site());
    let src = |velocities| Sources {
        positions: sig.positions.iter().map(|p| p.to_string()).collect(),
        params: params.clone(),
        param_access: sig.param_access.clone(),
        velocities,
        fma: quote!(#krate::constraint::fma),
        math: quote!(#krate::constraint::math),
    };
    let upper: Vec<Vec<Id>> = d
        .hess
        .iter()
        .map(|h| {
            let m = h.len();
            (0..m).flat_map(|p| (p..m).map(move |q| h[p][q])).collect()
        })
        .collect();

    // Roots of each function.
    let value_roots = value.to_vec();
    let grad_roots: Vec<Id> = d.c.iter().chain(d.jac.iter().flatten()).copied().collect();
    let eval_roots: Vec<Id> = grad_roots.iter().chain(&d.cdot).copied().collect();
    let hess_roots: Vec<Id> = grad_roots
        .iter()
        .chain(upper.iter().flatten())
        .copied()
        .collect();
    let second_roots: Vec<Id> = eval_roots
        .iter()
        .chain(upper.iter().flatten())
        .chain(d.dcdot_dx.iter().flatten())
        .copied()
        .collect();

    let p_value = emit(g, &value_roots, &src(false));
    // value_gradient with every lone product fused: measured faster where
    // fused multiply-adds exist (interleaved with SymPy/CasADi, target-cpu=
    // native: area 0.98 -> 1.02, dihedral 1.11 -> 1.20 of the best's speed;
    // values and Hessians were not faster so, and stay latency-scheduled).
    let p_grad = emit_with(g, &grad_roots, &src(false), true);
    let p_eval = emit(g, &eval_roots, &src(true));
    let p_hess = emit(g, &hess_roots, &src(false));
    let p_second = emit(g, &second_roots, &src(true));
    let p_lanes = emit_lanes(g, &eval_roots, &src(true), krate, Schedule::Latency);

    let c_of = |p: &Program| {
        let c = d.c.iter().map(|&id| p.value(id));
        quote!([#(#c),*])
    };
    let vec3 = |p: &Program, ids: &[Id]| {
        let parts: Vec<TokenStream> = ids
            .chunks(3)
            .map(|c| {
                let (a, b, e) = (p.value(c[0]), p.value(c[1]), p.value(c[2]));
                quote!(#krate::Vec3::new(#a, #b, #e))
            })
            .collect();
        quote!([#(#parts),*])
    };
    let jac_of = |p: &Program| {
        let rows = d.jac.iter().map(|row| vec3(p, row));
        quote!([#(#rows),*])
    };
    let cdot_of = |p: &Program| {
        let c = d.cdot.iter().map(|&id| p.value(id));
        quote!([#(#c),*])
    };
    let hess_of = |p: &Program| {
        let comps = d.hess.iter().map(|h| {
            let rows = (0..*n).map(|i| {
                let blocks = (0..*n).map(|j| {
                    let entries =
                        (0..3).flat_map(|a| (0..3).map(move |b| p.value(h[3 * i + a][3 * j + b])));
                    quote!(#krate::Matrix3::<f64>::new(#(#entries),*))
                });
                quote!([#(#blocks),*])
            });
            quote!([#(#rows),*])
        });
        quote!([#(#comps),*])
    };
    let dcdot_of = |p: &Program| {
        let rows = d.dcdot_dx.iter().map(|row| vec3(p, row));
        quote!([#(#rows),*])
    };

    // The lane program's outputs (`L` values, constants splatted); a lane
    // program's output triples as `[[a, b, c], …]`.
    let l_ty = LaneProgram::number_type();
    let lane3 = |p: &LaneProgram, ids: &[Id]| {
        let parts = ids.chunks(3).map(|c| {
            let (a, b, e) = (p.value(c[0]), p.value(c[1]), p.value(c[2]));
            quote!([#a, #b, #e])
        });
        quote!([#(#parts),*])
    };
    let lane_c = d.c.iter().map(|&id| p_lanes.value(id));
    let lane_jac = d.jac.iter().map(|row| lane3(&p_lanes, row));
    let lane_cdot = d.cdot.iter().map(|&id| p_lanes.value(id));
    let lane_lets = &p_lanes.lets;
    let param = Ident::new("param", Span::mixed_site());
    let param_arms = shape
        .access
        .iter()
        .enumerate()
        .map(|(k, p)| quote!(#k => #p,));

    let lets = |p: &Program| p.lets.clone();
    let (lv, lg, le, lh, ls) = (
        lets(&p_value),
        lets(&p_grad),
        lets(&p_eval),
        lets(&p_hess),
        lets(&p_second),
    );
    let c_v = {
        let c = value_roots.iter().map(|&id| p_value.value(id));
        quote!([#(#c),*])
    };
    let (c_g, j_g, c_e, j_e, d_e) = (
        c_of(&p_grad),
        jac_of(&p_grad),
        c_of(&p_eval),
        jac_of(&p_eval),
        cdot_of(&p_eval),
    );
    let (c_h, j_h, h_h) = (c_of(&p_hess), jac_of(&p_hess), hess_of(&p_hess));

    // The `_into` forms write each output as soon as it is computed
    // (`Program::with_stores`): `out.0[k]`, `out.1[k][i][a]` and every
    // `out.2[k][i][j][(a, b)]` (a symmetric pair is one value, written to
    // both places).
    let out = Ident::new("out", Span::mixed_site());
    let stores = |p: &Program, hessian: bool| {
        let mut s: Vec<(Id, TokenStream)> = Vec::new();
        let mut put = |id: Id, target: TokenStream| {
            let v = p.value(id);
            s.push((id, quote!(#target = #v;)));
        };
        for (k, &c) in d.c.iter().enumerate() {
            put(c, quote!(#out.0[#k]));
        }
        for (k, row) in d.jac.iter().enumerate() {
            for (q, &id) in row.iter().enumerate() {
                let (i, a) = (q / 3, q % 3);
                put(id, quote!(#out.1[#k][#i][#a]));
            }
        }
        if hessian {
            for (k, h) in d.hess.iter().enumerate() {
                for (p_, row) in h.iter().enumerate() {
                    for (q, &id) in row.iter().enumerate() {
                        let (i, a, j, b) = (p_ / 3, p_ % 3, q / 3, q % 3);
                        put(id, quote!(#out.2[#k][#i][#j][(#a, #b)]));
                    }
                }
            }
        }
        s
    };
    let lg_into = p_grad.with_stores(stores(&p_grad, false));
    let lh_into = p_hess.with_stores(stores(&p_hess, true));

    let (c_s, j_s, d_s, h_s, dd_s) = (
        c_of(&p_second),
        jac_of(&p_second),
        cdot_of(&p_second),
        hess_of(&p_second),
        dcdot_of(&p_second),
    );

    let mirrors = mirror_of.iter().map(|m| match m {
        Some(j) => quote!(::core::option::Option::Some(#j)),
        None => quote!(::core::option::Option::None),
    });

    // The force program on lanes: ks and kd are the parameters after the
    // function's own, named apart from them (their locals are `p_<name>`).
    let force_src = {
        let mut src = src(true);
        for base in ["__ks", "__kd"] {
            let mut name = base.to_string();
            while params.iter().any(|p| *p == name) {
                name.push('_');
            }
            src.params.push(Ident::new(&name, Span::mixed_site()));
        }
        src
    };
    let p_force = emit_lanes(g, force_terms, &force_src, krate, Schedule::Throughput);
    let force_lets = &p_force.lets;
    let force_out = lane3(&p_force, force_terms);
    let (ks_arg, kd_arg, own) = (
        Ident::new("ks", Span::mixed_site()),
        Ident::new("kd", Span::mixed_site()),
        Ident::new("own", Span::mixed_site()),
    );
    let n_own = params.len();

    let name_str = fn_name.to_string();
    let arr_n = quote!([#krate::Vec3; #n]);
    let common = shape.common_items(krate);

    let dumped = args.dump.as_ref().map(|target| {
        let of = |p: &Program| (p.ops, p.lets.clone());
        let report = dump::report(
            &name_str,
            g,
            &[
                ("value (C)", &value_roots, of(&p_value)),
                ("value_gradient (C, J)", &grad_roots, of(&p_grad)),
                ("eval (C, J, Ċ)", &eval_roots, of(&p_eval)),
                ("value_gradient_hessian (C, J, H)", &hess_roots, of(&p_hess)),
                (
                    "eval_second (C, J, Ċ, H, ∂Ċ/∂x)",
                    &second_roots,
                    of(&p_second),
                ),
                (
                    "eval_lanes (C, J, Ċ on L lanes)",
                    &eval_roots,
                    (p_lanes.ops, p_lanes.lets.clone()),
                ),
                (
                    "force_lanes (T = (-ks C - kd Ċ) J on L lanes)",
                    &force_terms.to_vec(),
                    (p_force.ops, p_force.lets.clone()),
                ),
            ],
        );
        dump::write(target, &name_str, &report)
    });
    let dump_error = dumped.and_then(|r| r.err()).map(|e| {
        let msg = format!("#[constraint(dump)]: {e}");
        quote!(::core::compile_error!(#msg);)
    });

    let span = fn_name.span();
    let imp = quote_spanned! {span=>
        // Generated straight-line code: names are derived from nodes, and a
        // `let` may be read once; the style lints do not apply.
        #[allow(clippy::all, clippy::pedantic, unused_variables, unused_parens, non_snake_case)]
        impl #krate::constraint::Gradients<#n, #dim> for #name {
            #[inline]
            fn value_gradient(&self, #x: &#arr_n, #t: f64) -> #krate::constraint::ValueGradient<#n, #dim> {
                #(#lg)*
                (#c_g, #j_g)
            }

            #[inline]
            fn value_gradient_hessian(
                &self,
                #x: &#arr_n,
                #t: f64,
            ) -> #krate::constraint::ValueGradientHessian<#n, #dim> {
                #(#lh)*
                (#c_h, #j_h, #h_h)
            }

            #[inline]
            fn value_gradient_into(
                &self,
                #x: &#arr_n,
                #t: f64,
                #out: &mut #krate::constraint::ValueGradient<#n, #dim>,
            ) {
                #(#lg_into)*
            }

            #[inline]
            fn value_gradient_hessian_into(
                &self,
                #x: &#arr_n,
                #t: f64,
                #out: &mut #krate::constraint::ValueGradientHessian<#n, #dim>,
            ) {
                #(#lh_into)*
            }
        }

        #[allow(clippy::all, clippy::pedantic, unused_variables, unused_parens, non_snake_case, unused_comparisons)]
        impl #krate::Constraint<#n, #dim> for #name {
            #common
            const MIRRORS: [::core::option::Option<usize>; #n] = [#(#mirrors),*];

            #[inline]
            fn value(&self, #x: &#arr_n, #t: f64) -> [f64; #dim] {
                #(#lv)*
                #c_v
            }

            #[inline]
            fn eval(&self, #x: &#arr_n, #v: &#arr_n, #t: f64) -> #krate::ConstraintEval<#n, #dim> {
                #(#le)*
                #krate::ConstraintEval { c: #c_e, jac: #j_e, cdot: #d_e }
            }

            #[inline]
            fn eval_second(
                &self,
                #x: &#arr_n,
                #v: &#arr_n,
                #t: f64,
            ) -> (#krate::ConstraintEval<#n, #dim>, #krate::ConstraintSecond<#n, #dim>) {
                #(#ls)*
                (
                    #krate::ConstraintEval { c: #c_s, jac: #j_s, cdot: #d_s },
                    #krate::ConstraintSecond { hess: #h_s, dcdot_dx: #dd_s },
                )
            }

            #[inline]
            fn parameter(&self, k: usize) -> f64 {
                match k {
                    #(#param_arms)*
                    _ => f64::NAN,
                }
            }

            #[inline(always)]
            fn eval_lanes<#l_ty: #krate::constraint::Lanes>(
                #param: impl Fn(usize) -> #l_ty,
                #x: &[[#l_ty; 3]; #n],
                #v: &[[#l_ty; 3]; #n],
                #t: #l_ty,
            ) -> ::core::option::Option<#krate::constraint::LaneEval<#l_ty, #n, #dim>> {
                #(#lane_lets)*
                ::core::option::Option::Some(#krate::constraint::LaneEval {
                    c: [#(#lane_c),*],
                    jac: [#(#lane_jac),*],
                    cdot: [#(#lane_cdot),*],
                })
            }

            #[inline(always)]
            fn force_lanes<#l_ty: #krate::constraint::Lanes>(
                #own: impl Fn(usize) -> #l_ty,
                #ks_arg: #l_ty,
                #kd_arg: #l_ty,
                #x: &[[#l_ty; 3]; #n],
                #v: &[[#l_ty; 3]; #n],
                #t: #l_ty,
            ) -> ::core::option::Option<[[#l_ty; 3]; #n]> {
                let #param = |k: usize| -> #l_ty {
                    if k < #n_own {
                        #own(k)
                    } else if k == #n_own {
                        #ks_arg
                    } else {
                        #kd_arg
                    }
                };
                #(#force_lets)*
                ::core::option::Option::Some(#force_out)
            }
        }
    };
    let kind = quote! {
        impl #krate::constraint::ConstraintType for #name {
            fn kind() -> #krate::constraint::ConstraintKind {
                #krate::constraint::ConstraintKind::of::<Self, #n, #dim>()
            }
        }
    };
    quote!(#definition #imp #kind #dump_error)
}

/// A stub with the shape of the real expansion, emitted beside the errors.
fn fallback(args: &Args, shape: &Shape) -> TokenStream {
    let krate = &args.krate;
    let definition = shape.definition(krate);
    let Shape { fn_name, n, d, .. } = shape;
    let name = shape.path();
    let common = shape.common_items(krate);
    let msg = format!("#[constraint] `{fn_name}` did not compile: see the errors above");
    let arr_n = quote!([#krate::Vec3; #n]);
    quote! {
        #definition

        #[allow(unused_variables)]
        impl #krate::Constraint<#n, #d> for #name {
            #common
            fn value(&self, x: &#arr_n, t: f64) -> [f64; #d] { ::core::unimplemented!(#msg) }
            fn eval(&self, x: &#arr_n, v: &#arr_n, t: f64) -> #krate::ConstraintEval<#n, #d> {
                ::core::unimplemented!(#msg)
            }
            fn eval_second(
                &self,
                x: &#arr_n,
                v: &#arr_n,
                t: f64,
            ) -> (#krate::ConstraintEval<#n, #d>, #krate::ConstraintSecond<#n, #d>) {
                ::core::unimplemented!(#msg)
            }
        }

        #[allow(unused_variables)]
        impl #krate::constraint::Gradients<#n, #d> for #name {
            fn value_gradient(&self, x: &#arr_n, t: f64) -> #krate::constraint::ValueGradient<#n, #d> {
                ::core::unimplemented!(#msg)
            }
            fn value_gradient_hessian(&self, x: &#arr_n, t: f64) -> #krate::constraint::ValueGradientHessian<#n, #d> {
                ::core::unimplemented!(#msg)
            }
        }

        impl #krate::constraint::ConstraintType for #name {
            fn kind() -> #krate::constraint::ConstraintKind {
                #krate::constraint::ConstraintKind::of::<Self, #n, #d>()
            }
        }
    }
}

impl Shape {
    /// The items of the `Constraint` implementation that depend only on
    /// the signature: the constants, `particles`, `parameters`, `from_parts`.
    fn common_items(&self, krate: &syn::Path) -> TokenStream {
        let Shape {
            fn_name,
            n,
            fields,
            slots,
            time,
            rest,
            ..
        } = self;
        let name_str = fn_name.to_string();
        let time = time.is_some();
        let n_slots = slots.len();
        let access = &self.access;
        let parameters = Ident::new("parameters", Span::mixed_site());
        let field_inits = fields.iter().map(|f| {
            let (p, k) = (&f.ident, f.slot);
            if f.vector {
                let (k1, k2) = (k + 1, k + 2);
                quote!(#p: #krate::Vec3::new(#parameters[#k], #parameters[#k1], #parameters[#k2]),)
            } else {
                quote!(#p: #parameters[#k],)
            }
        });
        let rest_items = rest.as_ref().map(|(r, slope)| {
            let (k, s) = (r.slot, emit_literal(*slope));
            quote! {
                const REST: ::core::option::Option<usize> = ::core::option::Option::Some(#k);
                const REST_SLOPE: f64 = #s;
            }
        });
        let span = fn_name.span();
        quote_spanned! {span=>
            const NAME: &'static str = #name_str;
            const PARAMETERS: &'static [&'static str] = &[#(#slots),*];
            const TIME_DEPENDENT: bool = #time;
            #rest_items

            #[inline]
            fn particles(&self) -> [usize; #n] {
                self.particles
            }

            fn parameters(&self) -> ::std::vec::Vec<f64> {
                ::std::vec![#(#access),*]
            }

            fn from_parts(particles: [usize; #n], #parameters: &[f64]) -> ::core::option::Option<Self> {
                if #parameters.len() != #n_slots {
                    return ::core::option::Option::None;
                }
                ::core::option::Option::Some(Self {
                    particles,
                    #(#field_inits)*
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::upper_camel;

    #[test]
    fn names_become_upper_camel_case() {
        assert_eq!(upper_camel("distance"), "Distance");
        assert_eq!(upper_camel("point_on_plane"), "PointOnPlane");
        assert_eq!(upper_camel("pin_2"), "Pin2");
    }
}
