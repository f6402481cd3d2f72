//! The behaviour function's signature: which arguments are particle
//! positions (`Vec3`), which are `f64` parameters, which one is time
//! (`#[time] t: f64`), and whether `C` is a scalar (`f64`) or a vector
//! (`Vec3`, three components).
//!
//! Rules, each checked here with an error on the offending token:
//! * the function is a plain `fn`: not generic, `async`, `const`, `unsafe`
//!   or `extern`, and takes no `self`;
//! * every argument is `name: Vec3` or `name: f64` (a plain identifier, by
//!   value), at least one is a `Vec3`;
//! * at most one `f64` argument carries `#[time]`;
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
    /// The `k`-th parameter.
    Param(usize),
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

/// The checked signature.
pub struct Signature {
    /// The function's name.
    pub name: Ident,
    /// Every argument with its role, in declaration order.
    pub args: Vec<(Ident, ArgKind)>,
    /// The position arguments, in order (particle `i` is `positions[i]`).
    pub positions: Vec<Ident>,
    /// The parameter arguments, in order.
    pub params: Vec<Ident>,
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
        if ident == "particles" {
            cx.error_spanned_by(
                &ident,
                "`particles` is the name of the generated struct's index field; rename this argument",
            );
        }
        let time = pt.attrs.iter().any(attr::is_time);
        for a in pt.attrs.iter().filter(|a| !attr::is_time(a)) {
            cx.error_spanned_by(a, "the only attribute accepted on an argument is `#[time]`");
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
            out.positions.push(ident.clone());
            ArgKind::Position(out.positions.len() - 1)
        } else if is_f64(ty) {
            if time {
                if out.time.is_some() {
                    cx.error_spanned_by(&ident, "only one argument can be `#[time]`");
                }
                out.time = Some(ident.clone());
                ArgKind::Time
            } else {
                out.params.push(ident.clone());
                ArgKind::Param(out.params.len() - 1)
            }
        } else {
            cx.error_spanned_by(
                ty,
                "unsupported argument type: a behaviour function takes `Vec3` positions and `f64` parameters (mark the time argument `#[time] t: f64`)",
            );
            out.rejected.push(ident);
            continue;
        };
        out.args.push((ident, kind));
    }
    if out.positions.is_empty() && !cx.has_errors() {
        cx.error_spanned_by(
            &sig.ident,
            "a behaviour function needs at least one `Vec3` argument (a particle position)",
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
