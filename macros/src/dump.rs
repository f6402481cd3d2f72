//! `#[constraint(dump)]`: show what the compiler generated.
//!
//! The report lists, for each generated function, the number of arithmetic
//! operations if every output were computed as its own expression tree (no
//! sharing: the size *before* common-subexpression elimination) and the
//! number actually emitted (the hash-consed DAG, after CSE and dead-code
//! pruning), followed by the emitted `let` bindings.
//!
//! `dump` prints the report to the compiler's standard error while the macro
//! expands (cargo shows it when the crate is compiled; touch the file or run
//! `cargo build -vv` to see it again on a cached build). `dump = "file"`
//! writes it to a file instead, relative to `CARGO_MANIFEST_DIR`.

use crate::attr::Dump;
use crate::ir::{Graph, Id};
use proc_macro2::TokenStream;

/// One generated function in a report: label, outputs, operations, `let`s.
pub type Function<'a> = (&'a str, &'a Vec<Id>, (usize, Vec<TokenStream>));
use std::fmt::Write as _;

/// The report for behaviour function `name`.
///
/// Each function is given by its label, its output nodes, its emitted
/// operation count and its `let`s.
pub fn report(name: &str, g: &Graph, functions: &[Function<'_>]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "// #[constraint] {name}: operations, tree (no sharing) -> emitted DAG"
    );
    for (label, roots, (ops, _)) in functions {
        let _ = writeln!(
            s,
            "//   {label:<40} {:>10} -> {:>5}",
            g.tree_ops(roots),
            ops
        );
    }
    for (label, _, (_, lets)) in functions {
        let _ = writeln!(s, "\n// {label}");
        for l in lets {
            let _ = writeln!(s, "{l}");
        }
    }
    s
}

/// Send the report where `target` says.
pub fn write(target: &Dump, name: &str, report: &str) -> Result<(), String> {
    match target {
        Dump::Stderr => {
            eprintln!("{report}");
            Ok(())
        }
        Dump::File(path) => {
            let mut p = std::path::PathBuf::from(path);
            if p.is_relative() {
                if let Ok(dir) = std::env::var("CARGO_MANIFEST_DIR") {
                    p = std::path::Path::new(&dir).join(p);
                }
            }
            if let Some(parent) = p.parent() {
                let _ = std::fs::create_dir_all(parent);
            }
            std::fs::write(&p, report)
                .map_err(|e| format!("cannot write the dump of `{name}` to {}: {e}", p.display()))
        }
    }
}
