//! The arguments of the attribute itself, `#[constraint(...)]`, and the
//! `#[time]` marker on a function argument.
//!
//! ```text
//! #[constraint]                         defaults
//! #[constraint(name = "Bend4")]         name the generated struct (default: the
//!                                       function's name in UpperCamelCase)
//! #[constraint(crate = "path")]         name runtime items through `path`
//!                                       (default `::phasespace::__private`;
//!                                       `crate` inside phasespace-sim itself)
//! #[constraint(dump)]                   print the generated code and its
//!                                       operation counts at expansion time
//! #[constraint(dump = "file.rs")]       write them to a file instead (relative
//!                                       paths are taken from CARGO_MANIFEST_DIR)
//! ```

use crate::ctxt::Ctxt;
use syn::meta::ParseNestedMeta;
use syn::{LitStr, Path};

/// Where `dump` sends its report.
pub enum Dump {
    /// Standard error of the compiler, at expansion time.
    Stderr,
    /// A file.
    File(String),
}

/// The parsed `#[constraint(...)]` arguments.
pub struct Args {
    /// The path through which generated code names runtime items.
    pub krate: Path,
    /// Whether and where to dump the generated code.
    pub dump: Option<Dump>,
    /// The generated struct's name, when given.
    pub name: Option<syn::Ident>,
    /// The bodies of the helpers called, handed back by their macros
    /// (`__helper("path", { fn … })`, never written by hand; see `helper.rs`).
    pub helpers: crate::parse::Helpers,
    /// The arguments as written, to hand on when asking for a helper.
    pub tokens: proc_macro2::TokenStream,
}

impl Args {
    /// Parse the attribute's arguments, reporting problems to `cx`.
    pub fn parse(cx: &Ctxt, tokens: proc_macro2::TokenStream) -> Args {
        let mut args = Args {
            krate: syn::parse_quote!(::phasespace::__private),
            dump: None,
            name: None,
            helpers: Default::default(),
            tokens: tokens.clone(),
        };
        let parser = syn::meta::parser(|meta: ParseNestedMeta| {
            if meta.path.is_ident("crate") {
                let lit: LitStr = meta.value()?.parse()?;
                args.krate = lit.parse()?;
                Ok(())
            } else if meta.path.is_ident("name") {
                let lit: LitStr = meta.value()?.parse()?;
                match syn::parse_str::<syn::Ident>(&lit.value()) {
                    Ok(mut ident) => {
                        ident.set_span(lit.span());
                        args.name = Some(ident);
                    }
                    Err(_) => cx.error_spanned_by(
                        &lit,
                        format!(
                            "`name = \"{}\"` is not a Rust identifier: the struct's name, such as `name = \"Bend4\"`",
                            lit.value()
                        ),
                    ),
                }
                Ok(())
            } else if meta.path.is_ident("__helper") {
                let content;
                syn::parenthesized!(content in meta.input);
                let key: LitStr = content.parse()?;
                content.parse::<syn::Token![,]>()?;
                let body;
                syn::braced!(body in content);
                let item: syn::ItemFn = body.parse()?;
                args.helpers.insert(key.value(), item);
                Ok(())
            } else if meta.path.is_ident("dump") {
                if meta.input.peek(syn::Token![=]) {
                    let lit: LitStr = meta.value()?.parse()?;
                    args.dump = Some(Dump::File(lit.value()));
                } else {
                    args.dump = Some(Dump::Stderr);
                }
                Ok(())
            } else {
                Err(meta.error(
                    "unknown #[constraint] argument; supported are `name = \"StructName\"`, `crate = \"path\"`, `dump` and `dump = \"file\"`",
                ))
            }
        });
        if let Err(e) = syn::parse::Parser::parse2(parser, tokens) {
            cx.syn_error(e);
        }
        args
    }
}

/// Whether `attr` is the `#[time]` marker of the time argument.
pub fn is_time(attr: &syn::Attribute) -> bool {
    attr.path().is_ident("time")
}

/// Whether `attr` is the `#[param]` marker of a parameter (needed on a
/// `Vec3` parameter, which would otherwise be a particle).
pub fn is_param(attr: &syn::Attribute) -> bool {
    attr.path().is_ident("param")
}

/// Whether `attr` is the `#[rest]` marker of the rest parameter.
pub fn is_rest(attr: &syn::Attribute) -> bool {
    attr.path().is_ident("rest")
}

/// Whether `attr` is one of the argument markers only this macro reads.
pub fn is_marker(attr: &syn::Attribute) -> bool {
    is_time(attr) || is_param(attr) || is_rest(attr)
}
