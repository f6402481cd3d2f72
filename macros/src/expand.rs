//! Expansion of `#[constraint]`: the original function, and beside it the
//! struct, its `Constraint` implementation and its `.spring(ks, kd)`.
//!
//! For `fn distance(a: Vec3, b: Vec3, r: f64) -> f64` the output is
//!
//! ```text
//! fn distance(…) -> f64 { … }                       unchanged (minus #[time] markers)
//! pub struct Distance { pub particles: [usize; 2], pub r: f64 }
//! impl Distance {
//!     pub fn spring(self, ks, kd) -> EnergyForce<Self, 2, 1>
//!     pub fn value_gradient(&self, x, t) -> (C, J)                (no Ċ: benchmarks, solvers)
//!     pub fn value_gradient_hessian(&self, x, t) -> (C, J, H)
//!     pub fn value_gradient_into(&self, x, t, &mut (C, J))      (the same, into a caller's buffer)
//!     pub fn value_gradient_hessian_into(&self, x, t, &mut (C, J, H))
//! }
//! impl Constraint<2, 1> for Distance { value, eval (C, J, Ċ), eval_second (+ H, ∂Ċ/∂x),
//!                                      parameter, eval_lanes (eval on L: Lanes, lanes.rs) }
//! ```
//!
//! When the input has errors, the errors are emitted together with a stub
//! of the same shape (as thiserror's fallback), so that uses of `Distance`
//! elsewhere do not add a cascade of unrelated errors.

use crate::attr::{self, Args};
use crate::ctxt::Ctxt;
use crate::derive::{derive, Derived};
use crate::dump;
use crate::emit::{emit, emit_with, Program, Sources};
use crate::factor;
use crate::force;
use crate::ir::{Graph, Id, Node};
use crate::lanes::{emit_lanes, LaneProgram, Schedule};
use crate::parse;
use crate::reassoc;
use crate::signature::{self, Output, Signature};
use proc_macro2::{Span, TokenStream};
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
    let c = parse::lower(&cx, &mut g, &sig, &item.block);
    let mut original = strip_time_markers(item.clone());
    // The function stays callable, but a user who only uses its struct
    // should not be told it is never used.
    original.attrs.push(syn::parse_quote!(#[allow(dead_code)]));
    let shape = Shape::new(&item, &sig);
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
            quote!(#original #generated)
        }
        (result, _) => {
            let errors = result.err().map(|e| e.into_compile_error());
            let stub = fallback(&args, &shape);
            quote!(#original #errors #stub)
        }
    }
}

/// The original function, with the `#[time]` markers (which only this
/// macro understands) removed.
fn strip_time_markers(mut item: ItemFn) -> ItemFn {
    for arg in item.sig.inputs.iter_mut() {
        if let syn::FnArg::Typed(pt) = arg {
            pt.attrs.retain(|a| !attr::is_time(a));
        }
    }
    item
}

/// What the struct looks like, known even when the body has errors.
struct Shape {
    fn_name: Ident,
    name: Ident,
    vis: syn::Visibility,
    docs: Vec<syn::Attribute>,
    n: usize,
    d: usize,
    params: Vec<Ident>,
    positions: Vec<Ident>,
    time: bool,
}

impl Shape {
    fn new(item: &ItemFn, sig: &Signature) -> Shape {
        Shape {
            fn_name: sig.name.clone(),
            name: Ident::new(&upper_camel(&sig.name.to_string()), sig.name.span()),
            vis: item.vis.clone(),
            docs: item
                .attrs
                .iter()
                .filter(|a| a.path().is_ident("doc"))
                .cloned()
                .collect(),
            n: sig.positions.len(),
            d: sig.output.map_or(1, Output::dim),
            params: sig.params.clone(),
            positions: sig.positions.clone(),
            time: sig.time.is_some(),
        }
    }

    /// The struct definition and `spring`.
    fn definition(&self, krate: &syn::Path) -> TokenStream {
        let Shape {
            fn_name,
            name,
            vis,
            docs,
            n,
            d,
            params,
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
             (`C`, its Jacobian, `Ċ` and second derivatives as straight-line code) and \
             becomes a damped energy force with [`spring`](Self::spring)."
        );
        let particles_doc =
            format!("The particle indices bound to the arguments [{list}], in that order.");
        let fields = params.iter().map(|p| {
            let doc = format!("The parameter `{p}` of `{fn_name}`.");
            quote!(#[doc = #doc] pub #p: f64,)
        });
        let sep = if docs.is_empty() {
            None
        } else {
            Some(quote!(#[doc = ""]))
        };
        quote! {
            #(#docs)*
            #sep
            #[doc = #note]
            #[derive(Clone, Copy, Debug, PartialEq)]
            #vis struct #name {
                #[doc = #particles_doc]
                pub particles: [usize; #n],
                #(#fields)*
            }

            impl #name {
                /// The damped energy force of this behaviour function
                /// (reference eq. 2): `fᵢ = (−ks C − kd Ċ) ∂C/∂xᵢ`, with stiffness
                /// `ks` and damping `kd`.
                pub fn spring(self, ks: f64, kd: f64) -> #krate::EnergyForce<Self, #n, #d> {
                    #krate::EnergyForce::new(self, ks, kd)
                }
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
        fn_name,
        name,
        n,
        d: dim,
        params,
        time,
        ..
    } = shape;
    let x = Ident::new("x", Span::mixed_site());
    let v = Ident::new("v", Span::mixed_site());
    let t = Ident::new("t", Span::mixed_site());
    let src = |velocities| Sources {
        positions: sig.positions.iter().map(|p| p.to_string()).collect(),
        params: params.clone(),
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
    let param_arms = params
        .iter()
        .enumerate()
        .map(|(k, p)| quote!(#k => self.#p,));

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
    let param_strs = params.iter().map(|p| p.to_string());
    let n_params = params.len();
    let param_fields = params.iter();
    let param_fields2 = params.iter();
    let param_index = 0..n_params;
    let arr_n = quote!([#krate::Vec3; #n]);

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
        // `dead_code`: a user who only makes the struct a force never calls
        // these helpers.
        #[allow(clippy::all, clippy::pedantic, unused_variables, unused_parens, non_snake_case, dead_code)]
        impl #name {
            /// `C` and its Jacobian blocks `J[k][i] = ∂C_k/∂x_i`, without `Ċ`.
            #[inline]
            pub fn value_gradient(&self, #x: &#arr_n, #t: f64) -> ([f64; #dim], [[#krate::Vec3; #n]; #dim]) {
                #(#lg)*
                (#c_g, #j_g)
            }

            /// `C`, `J` and the second derivatives
            /// `H[k][i][j][(a, b)] = ∂²C_k/∂x_{i,a}∂x_{j,b}` (each symmetric pair computed once).
            #[inline]
            pub fn value_gradient_hessian(
                &self,
                #x: &#arr_n,
                #t: f64,
            ) -> ([f64; #dim], [[#krate::Vec3; #n]; #dim], [[[#krate::Matrix3<f64>; #n]; #n]; #dim]) {
                #(#lh)*
                (#c_h, #j_h, #h_h)
            }

            /// [`value_gradient`](Self::value_gradient) written into `out`
            /// (a caller's buffer, for example a slot of an output array),
            /// without a copy of the result.
            #[inline]
            pub fn value_gradient_into(
                &self,
                #x: &#arr_n,
                #t: f64,
                #out: &mut ([f64; #dim], [[#krate::Vec3; #n]; #dim]),
            ) {
                #(#lg_into)*
            }

            /// [`value_gradient_hessian`](Self::value_gradient_hessian)
            /// written into `out` (a caller's buffer, for example a slot of
            /// an output array), without a copy of the result.
            #[inline]
            pub fn value_gradient_hessian_into(
                &self,
                #x: &#arr_n,
                #t: f64,
                #out: &mut ([f64; #dim], [[#krate::Vec3; #n]; #dim], [[[#krate::Matrix3<f64>; #n]; #n]; #dim]),
            ) {
                #(#lh_into)*
            }
        }

        #[allow(clippy::all, clippy::pedantic, unused_variables, unused_parens, non_snake_case, unused_comparisons)]
        impl #krate::Constraint<#n, #dim> for #name {
            const NAME: &'static str = #name_str;
            const PARAMETERS: &'static [&'static str] = &[#(#param_strs),*];
            const TIME_DEPENDENT: bool = #time;
            const MIRRORS: [::core::option::Option<usize>; #n] = [#(#mirrors),*];

            #[inline]
            fn particles(&self) -> [usize; #n] {
                self.particles
            }

            fn parameters(&self) -> ::std::vec::Vec<f64> {
                ::std::vec![#(self.#param_fields),*]
            }

            fn from_parts(particles: [usize; #n], parameters: &[f64]) -> ::core::option::Option<Self> {
                if parameters.len() != #n_params {
                    return ::core::option::Option::None;
                }
                ::core::option::Option::Some(Self {
                    particles,
                    #(#param_fields2: parameters[#param_index],)*
                })
            }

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
    quote!(#definition #imp #dump_error)
}

/// A stub with the shape of the real expansion, emitted beside the errors.
fn fallback(args: &Args, shape: &Shape) -> TokenStream {
    let krate = &args.krate;
    let definition = shape.definition(krate);
    let Shape {
        fn_name,
        name,
        n,
        d,
        time,
        ..
    } = shape;
    let name_str = fn_name.to_string();
    let params = shape.params.iter().map(|p| p.to_string());
    let msg = format!("#[constraint] `{name_str}` did not compile: see the errors above");
    quote! {
        #definition

        #[allow(unused_variables)]
        impl #krate::Constraint<#n, #d> for #name {
            const NAME: &'static str = #name_str;
            const PARAMETERS: &'static [&'static str] = &[#(#params),*];
            const TIME_DEPENDENT: bool = #time;
            fn particles(&self) -> [usize; #n] { self.particles }
            fn parameters(&self) -> ::std::vec::Vec<f64> { ::core::unimplemented!(#msg) }
            fn from_parts(particles: [usize; #n], parameters: &[f64]) -> ::core::option::Option<Self> {
                ::core::unimplemented!(#msg)
            }
            fn value(&self, x: &[#krate::Vec3; #n], t: f64) -> [f64; #d] { ::core::unimplemented!(#msg) }
            fn eval(&self, x: &[#krate::Vec3; #n], v: &[#krate::Vec3; #n], t: f64) -> #krate::ConstraintEval<#n, #d> {
                ::core::unimplemented!(#msg)
            }
            fn eval_second(
                &self,
                x: &[#krate::Vec3; #n],
                v: &[#krate::Vec3; #n],
                t: f64,
            ) -> (#krate::ConstraintEval<#n, #d>, #krate::ConstraintSecond<#n, #d>) {
                ::core::unimplemented!(#msg)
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
