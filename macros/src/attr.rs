//! The arguments of the attribute itself, `#[constraint(...)]`, and the
//! `#[time]` marker on a function argument.
//!
//! ```text
//! #[constraint]                         defaults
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
}

impl Args {
    /// Parse the attribute's arguments, reporting problems to `cx`.
    pub fn parse(cx: &Ctxt, tokens: proc_macro2::TokenStream) -> Args {
        let mut args = Args {
            krate: syn::parse_quote!(::phasespace::__private),
            dump: None,
        };
        let parser = syn::meta::parser(|meta: ParseNestedMeta| {
            if meta.path.is_ident("crate") {
                let lit: LitStr = meta.value()?.parse()?;
                args.krate = lit.parse()?;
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
                    "unknown #[constraint] argument; supported are `crate = \"path\"`, `dump` and `dump = \"file\"`",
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
