//! The behaviour function's signature: which arguments are particle
//! positions (`Vec3`), which are parameters (`f64`, or `#[param] p: Vec3`),
//! which one is time (`#[time] t: f64`) and which one the rest parameter
//! (`#[rest] r: f64`), and whether `C` is a scalar (`f64`) or a vector
//! (`Vec3`, three components).
//!
//! Parameters are stored as scalar *slots*: an `f64` parameter is one slot,
//! a `Vec3` parameter three consecutive ones (named `p.x`, `p.y`, `p.z`).
//!
//! Rules, each checked here with an error on the offending token:
//! * the function is a plain `fn`: not generic, `async`, `const`, `unsafe`
//!   or `extern`, and takes no `self`;
//! * every argument is `name: Vec3` or `name: f64` (a plain identifier, by
//!   value), at least one `Vec3` is a particle (not `#[param]`);
//! * at most one `f64` argument carries `#[time]`, at most one `#[rest]`,
//!   and no argument carries both; `#[rest]` is on an `f64`;
//! * `particles` and `positions` are not argument names (the generated
//!   struct's field and `at_rest`'s argument);
//! * the return type is `f64` or `Vec3`.

use crate::attr;
use crate::ctxt::Ctxt;
use syn::spanned::Spanned;
use syn::{FnArg, Ident, ItemFn, Pat, ReturnType, Type};

/// What an argument stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArgKind {
    /// The position of the `i`-th particle.
    Position(usize),
    /// The `f64` parameter in slot `k`.
    Param(usize),
    /// The `Vec3` parameter in slots `k`, `k + 1`, `k + 2`.
    VecParam(usize),
    /// Time.
    Time,
}

/// The shape of `C`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// `f64`: `D = 1`.
    Scalar,
    /// `Vec3`: `D = 3`.
    Vector,
}

impl Output {
    /// The number of components `D`.
    pub fn dim(self) -> usize {
        match self {
            Output::Scalar => 1,
            Output::Vector => 3,
        }
    }
}

/// A parameter of the function: a field of the generated struct.
#[derive(Clone, Debug)]
pub struct Field {
    /// Its name.
    pub ident: Ident,
    /// Whether it is a `Vec3` (three slots) rather than an `f64`.
    pub vector: bool,
    /// Its first slot.
    pub slot: usize,
}

/// The `#[rest]` parameter.
#[derive(Clone)]
pub struct Rest {
    /// The argument's name.
    pub ident: Ident,
    /// The `#[rest]` attribute (errors about the rest parameter point at it).
    pub attr: syn::Attribute,
    /// Its slot.
    pub slot: usize,
}

/// The checked signature.
pub struct Signature {
    /// The function's name.
    pub name: Ident,
    /// Every argument with its role, in declaration order.
    pub args: Vec<(Ident, ArgKind)>,
    /// The position arguments, in order (particle `i` is `positions[i]`).
    pub positions: Vec<Ident>,
    /// The parameter slots' local names, in order (`r`; `anchor__x`, …).
    pub params: Vec<Ident>,
    /// The parameter slots' names for users (`r`; `anchor.x`, …).
    pub slot_names: Vec<String>,
    /// How a slot is read from the struct (`self.r`; `self.anchor.x`), with
    /// `self` spanned as the generated methods' receivers (the function's name).
    pub param_access: Vec<proc_macro2::TokenStream>,
    /// The parameter arguments (struct fields), in order.
    pub fields: Vec<Field>,
    /// The rest parameter.
    pub rest: Option<Rest>,
    /// The time argument.
    pub time: Option<Ident>,
    /// The shape of `C`; `None` when the return type was rejected.
    pub output: Option<Output>,
    /// Arguments that were rejected (bound to a poisoned value in the body,
    /// so their uses add no errors).
    pub rejected: Vec<Ident>,
}

/// Whether `ty` names `Vec3` (or `Vector3<f64>`), through any path.
pub fn is_vec3(ty: &Type) -> bool {
    let Type::Path(p) = ty else { return false };
    let Some(last) = p.path.segments.last() else {
        return false;
    };
    match &last.arguments {
        syn::PathArguments::None => last.ident == "Vec3",
        syn::PathArguments::AngleBracketed(a) => {
            last.ident == "Vector3"
                && a.args.len() == 1
                && matches!(a.args.first(), Some(syn::GenericArgument::Type(t)) if is_f64(t))
        }
        syn::PathArguments::Parenthesized(_) => false,
    }
}

/// Whether `ty` is `f64`.
pub fn is_f64(ty: &Type) -> bool {
    matches!(ty, Type::Path(p) if p.qself.is_none() && p.path.is_ident("f64"))
}

/// Check the signature of `item`, reporting every problem to `cx`.
pub fn parse(cx: &Ctxt, item: &ItemFn) -> Signature {
    let sig = &item.sig;
    if !sig.generics.params.is_empty() || sig.generics.where_clause.is_some() {
        cx.error_spanned_by(
            &sig.generics,
            "a behaviour function cannot be generic: its arguments are `Vec3` positions and `f64` parameters",
        );
    }
    if let Some(t) = &sig.asyncness {
        cx.error_spanned_by(t, "a behaviour function cannot be `async`");
    }
    if let Some(t) = &sig.constness {
        cx.error_spanned_by(t, "a behaviour function cannot be `const`");
    }
    if let Some(t) = &sig.unsafety {
        cx.error_spanned_by(t, "a behaviour function cannot be `unsafe`");
    }
    if let Some(t) = &sig.abi {
        cx.error_spanned_by(t, "a behaviour function cannot be `extern`");
    }
    if let Some(v) = &sig.variadic {
        cx.error_spanned_by(v, "a behaviour function cannot be variadic");
    }
    let mut out = Signature {
        name: sig.ident.clone(),
        args: Vec::new(),
        positions: Vec::new(),
        params: Vec::new(),
        slot_names: Vec::new(),
        param_access: Vec::new(),
        fields: Vec::new(),
        rest: None,
        time: None,
        output: None,
        rejected: Vec::new(),
    };
    for arg in &sig.inputs {
        let FnArg::Typed(pt) = arg else {
            cx.error_spanned_by(
                arg,
                "a behaviour function is a free function: it cannot take `self`",
            );
            continue;
        };
        let ident = match &*pt.pat {
            Pat::Ident(pi)
                if pi.by_ref.is_none() && pi.mutability.is_none() && pi.subpat.is_none() =>
            {
                pi.ident.clone()
            }
            Pat::Ident(pi) if pi.mutability.is_some() => {
                cx.error_spanned_by(
                    pi,
                    "a behaviour function's arguments cannot be `mut`: the body is a pure expression",
                );
                continue;
            }
            other => {
                cx.error_spanned_by(
                    other,
                    "an argument must be a plain name (`a: Vec3`), not a pattern",
                );
                continue;
            }
        };
        if ident == "particles" || ident == "positions" {
            cx.error_spanned_by(
                &ident,
                format!("`{ident}` is the name of the generated struct's index field or of `at_rest`'s positions; rename this argument"),
            );
        }
        let mut time = false;
        let mut param = false;
        let mut rest = None;
        for a in &pt.attrs {
            if attr::is_time(a) {
                time = true;
            } else if attr::is_param(a) {
                param = true;
            } else if attr::is_rest(a) {
                if out.rest.is_some() || rest.is_some() {
                    cx.error_spanned_by(a, "only one argument can be `#[rest]`");
                }
                rest = Some(a.clone());
            } else {
                cx.error_spanned_by(
                    a,
                    "the attributes accepted on an argument are `#[time]`, `#[param]` and `#[rest]`",
                );
            }
        }
        if let (true, Some(r)) = (time, &rest) {
            cx.error_spanned_by(r, "the `#[time]` argument cannot be the rest parameter");
        }
        let ty = &*pt.ty;
        let kind = if let Type::Reference(r) = ty {
            cx.error_spanned_by(
                r,
                "references are not supported: take the argument by value (`a: Vec3` or `k: f64`)",
            );
            out.rejected.push(ident);
            continue;
        } else if is_vec3(ty) {
            if time {
                cx.error_spanned_by(ty, "the `#[time]` argument must be an `f64`");
            }
            if let Some(r) = &rest {
                cx.error_spanned_by(
                    r,
                    "`#[rest]` marks an `f64` parameter (`#[rest] r: f64`), the rest value of a scalar C",
                );
            }
            if param || rest.is_some() {
                let slot = out.params.len();
                for c in ["x", "y", "z"] {
                    let c = Ident::new(c, ident.span());
                    out.params
                        .push(Ident::new(&format!("{ident}__{c}"), ident.span()));
                    out.slot_names.push(format!("{ident}.{c}"));
                    let span = sig.ident.span();
                    out.param_access
                        .push(quote::quote_spanned!(span=> self.#ident.#c));
                }
                out.fields.push(Field {
                    ident: ident.clone(),
                    vector: true,
                    slot,
                });
                ArgKind::VecParam(slot)
            } else {
                out.positions.push(ident.clone());
                ArgKind::Position(out.positions.len() - 1)
            }
        } else if is_f64(ty) {
            if time {
                if out.time.is_some() {
                    cx.error_spanned_by(&ident, "only one argument can be `#[time]`");
                }
                out.time = Some(ident.clone());
                ArgKind::Time
            } else {
                let slot = out.params.len();
                out.params.push(ident.clone());
                out.slot_names.push(ident.to_string());
                let span = sig.ident.span();
                out.param_access
                    .push(quote::quote_spanned!(span=> self.#ident));
                out.fields.push(Field {
                    ident: ident.clone(),
                    vector: false,
                    slot,
                });
                if let Some(attr) = rest {
                    if out.rest.is_none() {
                        out.rest = Some(Rest {
                            ident: ident.clone(),
                            attr,
                            slot,
                        });
                    }
                }
                ArgKind::Param(slot)
            }
        } else {
            cx.error_spanned_by(
                ty,
                "unsupported argument type: a behaviour function takes `Vec3` positions and `f64` parameters (mark the time argument `#[time] t: f64`, a `Vec3` parameter `#[param] p: Vec3`)",
            );
            out.rejected.push(ident);
            continue;
        };
        out.args.push((ident, kind));
    }
    if out.positions.is_empty() && !cx.has_errors() {
        cx.error_spanned_by(
            &sig.ident,
            "a behaviour function needs at least one `Vec3` argument that is a particle position (not `#[param]`)",
        );
    }
    match &sig.output {
        ReturnType::Default => cx.syn_error(syn::Error::new(
            sig.paren_token.span.join(),
            "missing return type: a behaviour function returns `f64` (scalar C) or `Vec3` (vector C)",
        )),
        ReturnType::Type(_, ty) if is_f64(ty) => out.output = Some(Output::Scalar),
        ReturnType::Type(_, ty) if is_vec3(ty) => out.output = Some(Output::Vector),
        ReturnType::Type(_, ty) => cx.syn_error(syn::Error::new(
            ty.span(),
            "unsupported return type: a behaviour function returns `f64` (scalar C) or `Vec3` (vector C)",
        )),
    }
    out
}
