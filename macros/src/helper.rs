//! `#[constraint::helper]`: a function whose body behaviour functions
//! inline at their calls.
//!
//! A proc macro sees only the item it is attached to, so a behaviour
//! function cannot read a helper's body by itself. The helper attribute
//! therefore emits, beside the function (unchanged but for `.dot(v)` →
//! `.dot(&v)`), a `macro_rules!` macro carrying the function's tokens, under
//! the function's own name in the macro namespace:
//!
//! ```text
//! fn sq(x: f64) -> f64 { x * x }
//! macro_rules! __phasespace_helper_sq {
//!     ([attr] [args] "key" item…) => { #[attr(args __helper("key", { fn sq(…) { … } }))] item… }
//! }
//! use __phasespace_helper_sq as sq;        (pub(crate) when the function is public)
//! ```
//!
//! `#[constraint]` meeting the call `sq(d)` without the body expands to
//! `sq! { [attr] [args] "sq" item }` only, and the macro hands the item
//! back with the body attached (expand.rs, `ask_helper`), so wherever the
//! function `sq` is in scope (`use geometry::sq;` imports both), its body
//! is too. One round per helper; a helper may call helpers.
//!
//! Limits: a helper is usable in its own crate (a `macro_rules!` macro is
//! re-exported at most `pub(crate)`); it obeys the body language of
//! behaviour functions; its arguments are `f64` and `Vec3` (any number,
//! none a particle), it returns `f64` or `Vec3`; the names it uses
//! (constants, other helpers) are resolved where the behaviour function
//! calling it is.
//!
//! The body is checked here too (lowered with its arguments as inputs), so
//! a mistake in a helper is reported at the helper, once.

use crate::ctxt::Ctxt;
use crate::ir::{Graph, Input};
use crate::parse::{self, Helpers, Value};
use crate::signature;
use proc_macro2::{Span, TokenStream};
use quote::quote;
use std::collections::HashMap;
use syn::{FnArg, Ident, ItemFn, Pat, ReturnType};

/// Expand `#[constraint::helper] item`.
pub fn expand(args: TokenStream, input: TokenStream) -> TokenStream {
    let cx = Ctxt::new();
    if !args.is_empty() {
        cx.error_spanned_by(&args, "`#[constraint::helper]` takes no arguments");
    }
    let item: ItemFn = match syn::parse2(input.clone()) {
        Ok(item) => item,
        Err(_) => {
            let err = syn::Error::new_spanned(
                &input,
                "#[constraint::helper] applies to a function `fn name(x: f64, v: Vec3, …) -> f64 or Vec3`",
            )
            .into_compile_error();
            return quote!(#input #err);
        }
    };
    check(&cx, &item);
    let name = &item.sig.ident;
    let mac = Ident::new(&format!("__phasespace_helper_{name}"), Span::call_site());
    let vis = match &item.vis {
        syn::Visibility::Inherited => quote!(),
        _ => quote!(pub(crate)),
    };
    let mut function = item.clone();
    function.block = Box::new(crate::expand::borrow_vector_arguments(&item.block));
    if let Err(e) = cx.check() {
        let e = e.into_compile_error();
        // The body is reported on above; rustc's reading of it would repeat it.
        let msg = format!("`{name}` did not compile: see the errors of #[constraint::helper]");
        function.block = Box::new(syn::parse_quote!({ ::core::unimplemented!(#msg) }));
        function
            .attrs
            .push(syn::parse_quote!(#[allow(unused_variables, unreachable_code)]));
        return quote!(#function #e);
    }
    let tokens = quote!(#item);
    quote! {
        #function

        #[doc(hidden)]
        macro_rules! #mac {
            ([$($attr:tt)*] [$($args:tt)*] $key:literal $($item:tt)*) => {
                #[$($attr)*($($args)* __helper($key, { #tokens }))]
                $($item)*
            };
        }
        #[doc(hidden)]
        #[allow(unused_imports)]
        #vis use #mac as #name;
    }
}

/// The rules of a helper, each with an error on its token: a plain
/// function (not generic, `async`, `const`, `unsafe`, `extern`, no `self`),
/// arguments `name: f64` or `name: Vec3`, a return type `f64` or `Vec3`,
/// and a body in the behaviour functions' language.
fn check(cx: &Ctxt, item: &ItemFn) {
    let sig = &item.sig;
    if !sig.generics.params.is_empty() || sig.generics.where_clause.is_some() {
        cx.error_spanned_by(
            &sig.generics,
            "a helper cannot be generic: its arguments are `f64` and `Vec3`",
        );
    }
    for (t, what) in [
        (sig.asyncness.map(|t| quote!(#t)), "async"),
        (sig.constness.map(|t| quote!(#t)), "const"),
        (sig.unsafety.map(|t| quote!(#t)), "unsafe"),
        (sig.abi.as_ref().map(|t| quote!(#t)), "extern"),
    ] {
        if let Some(t) = t {
            cx.error_spanned_by(t, format!("a helper cannot be `{what}`"));
        }
    }
    let mut scope = HashMap::new();
    let mut g = Graph::new();
    let (mut vectors, mut scalars) = (0, 0);
    for arg in &sig.inputs {
        let FnArg::Typed(pt) = arg else {
            cx.error_spanned_by(arg, "a helper is a free function: it cannot take `self`");
            continue;
        };
        let ident = match &*pt.pat {
            Pat::Ident(pi)
                if pi.by_ref.is_none() && pi.mutability.is_none() && pi.subpat.is_none() =>
            {
                pi.ident.clone()
            }
            other => {
                cx.error_spanned_by(
                    other,
                    "a helper's argument must be a plain name (`x: f64`), not a pattern or `mut`",
                );
                continue;
            }
        };
        let value = if signature::is_vec3(&pt.ty) {
            vectors += 1;
            Value::Vector([0, 1, 2].map(|axis| {
                g.input(Input::Pos {
                    particle: vectors - 1,
                    axis,
                })
            }))
        } else if signature::is_f64(&pt.ty) {
            scalars += 1;
            Value::Scalar(g.input(Input::Param(scalars - 1)))
        } else {
            cx.error_spanned_by(&pt.ty, "a helper's arguments are `f64` or `Vec3` values");
            Value::Poison
        };
        scope.insert(ident.to_string(), value);
    }
    let output = match &sig.output {
        ReturnType::Type(_, t) if signature::is_f64(t) => Some(signature::Output::Scalar),
        ReturnType::Type(_, t) if signature::is_vec3(t) => Some(signature::Output::Vector),
        ReturnType::Default => {
            cx.syn_error(syn::Error::new(
                sig.paren_token.span.join(),
                "missing return type: a helper returns `f64` or `Vec3`",
            ));
            None
        }
        ReturnType::Type(_, t) => {
            cx.error_spanned_by(
                t,
                "unsupported return type: a helper returns `f64` or `Vec3`",
            );
            None
        }
    };
    let mut pending = Vec::new();
    let (value, tail) = parse::lower_block(
        cx,
        &mut g,
        scope,
        &item.block,
        &Helpers::new(),
        &mut pending,
    );
    // Calls of other helpers are checked where the helper is used.
    if pending.is_empty() {
        if let Some(output) = output {
            parse::returned(cx, value, output, tail);
        }
    }
}
