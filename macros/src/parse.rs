//! Lowering the function body (syn AST) into the scalar DAG.
//!
//! The input language, and how each construct is lowered (`a`, `b` are
//! `Vec3`, `s`, `k` are `f64`; vectors become three component ids):
//!
//! ```text
//! let name = e;  let name: Vec3 = e;    bind (immutable; shadowing is fine)
//! { …; e }                              a nested block with its own scope
//! 1.5, 2.0f64                           constants (float literals)
//! NAME, path::NAME                      constants of the user's code, read at run time
//! std::f64::consts::PI (and the rest)   folded to their values
//! a + b, a − b, −a, s·a, a·s, a/s       componentwise
//! s + k, s − k, s·k, s/k, −s            scalar arithmetic
//! Vec3::new(s, k, …), Vec3::zeros()     build a vector
//! a.x, a.y, a.z                         a component
//! a.dot(&b)                             a_x b_x + a_y b_y + a_z b_z
//! a.cross(&b)                           (a_y b_z − a_z b_y, …)
//! a.norm_squared(), a.norm()            a·a,  √(a·a)
//! a.normalize()                         a · (1/|a|)
//! s.sqrt() exp ln sin cos tan asin acos atan abs
//! s.powi(3)                             integer-literal exponent only
//! s.powf(k), s.atan2(k), s.min(k), s.max(k)
//! f64::sqrt(s), f64::atan2(s, k), …     the same intrinsics in call form
//! if s < k { e₁ } else { e₂ }           Select (also <= > >= == !=); else required
//! ```
//!
//! Everything else is rejected with an error on its span that says what is
//! supported. Errors are collected (see [`Ctxt`]) and lowering goes on with
//! a poisoned value, so one mistake produces one message.

use crate::ctxt::Ctxt;
use crate::ir::{CmpOp, Graph, Id, Input};
use crate::signature::{self, ArgKind, Output, Signature};
use quote::ToTokens;
use std::collections::HashMap;
use syn::{BinOp, Block, Expr, Lit, Pat, Stmt, UnOp};

/// A value during lowering.
#[derive(Clone, Copy, Debug)]
pub enum Value {
    /// An `f64`.
    Scalar(Id),
    /// A `Vec3`, by components.
    Vector([Id; 3]),
    /// An error was already reported; uses of this value report nothing more.
    Poison,
}

const SUPPORTED: &str = "supported are `let` bindings, `+ - * /`, unary `-`, float literals, constants, `Vec3::new`, `.x/.y/.z`, `dot cross norm norm_squared normalize`, `sqrt powi powf exp ln sin cos tan sinh cosh tanh asin acos atan atan2 hypot abs min max`, calls of `#[constraint::helper]` functions, and `if`/`else` on comparisons joined by `&&`, `||`, `!`";

const SCALAR_METHODS: &str =
    "f64: `sqrt exp ln sin cos tan sinh cosh tanh asin acos atan abs` (no argument), `powi(<integer literal>)`, `powf atan2 hypot min max` (one f64)";
const VECTOR_METHODS: &str =
    "Vec3: `norm norm_squared normalize` (no argument), `dot(&v) cross(&v)` (one Vec3), fields `.x .y .z`";

/// Lower the body of `item` to the components of `C` (1 or 3 ids), or
/// `None` when an error was reported.
#[cfg(test)]
pub fn lower(cx: &Ctxt, g: &mut Graph, sig: &Signature, body: &Block) -> Option<Vec<Id>> {
    lower_with_helpers(cx, g, sig, body, &Helpers::new()).c
}

/// The helpers' bodies the lowering can inline, by the path of the call
/// as written (`sq`, `geometry::sq`).
pub type Helpers = HashMap<String, syn::ItemFn>;

/// The result of lowering a body.
pub struct Lowered {
    /// The components of `C`, or `None` when an error was reported.
    pub c: Option<Vec<Id>>,
    /// Calls of functions whose bodies are not among the helpers given:
    /// helpers to ask for (see `helper.rs`), in the order met.
    pub pending: Vec<syn::Path>,
}

/// [`lower`] with the bodies of `helpers` inlined at their calls.
pub fn lower_with_helpers(
    cx: &Ctxt,
    g: &mut Graph,
    sig: &Signature,
    body: &Block,
    helpers: &Helpers,
) -> Lowered {
    let mut scope = HashMap::new();
    for (ident, kind) in &sig.args {
        let value = match *kind {
            ArgKind::Position(particle) => {
                Value::Vector([0, 1, 2].map(|axis| g.input(Input::Pos { particle, axis })))
            }
            ArgKind::Param(k) => Value::Scalar(g.input(Input::Param(k))),
            ArgKind::VecParam(k) => Value::Vector([0, 1, 2].map(|a| g.input(Input::Param(k + a)))),
            ArgKind::Time => Value::Scalar(g.input(Input::Time)),
        };
        scope.insert(ident.to_string(), value);
    }
    for ident in &sig.rejected {
        scope.insert(ident.to_string(), Value::Poison);
    }
    let mut pending = Vec::new();
    // Without a valid return type the body cannot be checked against it:
    // report the signature alone.
    let Some(output) = sig.output else {
        return Lowered { c: None, pending };
    };
    let (value, tail) = lower_block(cx, g, scope, body, helpers, &mut pending);
    let c = returned(cx, value, output, tail);
    Lowered { c, pending }
}

/// Lower `body` in `scope` (the arguments), collecting pending helper
/// calls; the value and the tokens of its final expression.
pub fn lower_block(
    cx: &Ctxt,
    g: &mut Graph,
    scope: HashMap<String, Value>,
    body: &Block,
    helpers: &Helpers,
    pending: &mut Vec<syn::Path>,
) -> (Value, proc_macro2::TokenStream) {
    let mut l = Lowering {
        g,
        cx,
        scopes: vec![scope],
        helpers,
        pending: std::mem::take(pending),
        inlining: Vec::new(),
    };
    let value = l.block(body);
    *pending = l.pending;
    (value, tail_of(body))
}

/// The components of a value of the declared `output` shape, or `None`
/// (with an error on `tail`, the final expression, when the shapes differ).
pub fn returned(
    cx: &Ctxt,
    value: Value,
    output: Output,
    tail: proc_macro2::TokenStream,
) -> Option<Vec<Id>> {
    match (value, output) {
        (Value::Scalar(id), Output::Scalar) => Some(vec![id]),
        (Value::Vector(ids), Output::Vector) => Some(ids.to_vec()),
        (Value::Poison, _) => None,
        (Value::Vector(_), Output::Scalar) => {
            cx.error_spanned_by(
                tail,
                "this is a Vec3 but the function returns f64: return a scalar, or declare `-> Vec3` for a vector C",
            );
            None
        }
        (Value::Scalar(_), Output::Vector) => {
            cx.error_spanned_by(
                tail,
                "this is an f64 but the function returns Vec3: return a vector, or declare `-> f64`",
            );
            None
        }
    }
}

fn tail_of(block: &Block) -> proc_macro2::TokenStream {
    match block.stmts.last() {
        Some(Stmt::Expr(e, None)) => e.to_token_stream(),
        _ => block.to_token_stream(),
    }
}

struct Lowering<'a> {
    g: &'a mut Graph,
    cx: &'a Ctxt,
    scopes: Vec<HashMap<String, Value>>,
    helpers: &'a Helpers,
    pending: Vec<syn::Path>,
    /// The helpers being inlined, innermost last (a call of one of them
    /// is a recursion).
    inlining: Vec<String>,
}

impl Lowering<'_> {
    fn lookup(&self, name: &str) -> Option<Value> {
        self.scopes.iter().rev().find_map(|s| s.get(name).copied())
    }

    fn block(&mut self, block: &Block) -> Value {
        self.scopes.push(HashMap::new());
        let mut result = None;
        let n = block.stmts.len();
        for (i, stmt) in block.stmts.iter().enumerate() {
            match stmt {
                Stmt::Local(local) => {
                    self.local(local);
                }
                Stmt::Expr(e, None) if i + 1 == n => result = Some(self.expr(e)),
                Stmt::Expr(e, _) => {
                    // Report what is wrong with the expression itself first.
                    if let Value::Scalar(_) | Value::Vector(_) = self.expr(e) {
                        self.cx.error_spanned_by(
                            stmt,
                            "a statement other than `let` has no effect in a behaviour function: bind it with `let`, or make it the final expression (without `;`)",
                        );
                    }
                }
                Stmt::Item(item) => self.cx.error_spanned_by(
                    item,
                    "items (`fn`, `const`, `use`, …) inside a behaviour function are not supported: define them outside; constants are then usable by name",
                ),
                Stmt::Macro(m) => self.cx.error_spanned_by(
                    &m.mac,
                    "macros are not supported in a behaviour function: the compiler must see the arithmetic itself",
                ),
            }
        }
        self.scopes.pop();
        result.unwrap_or_else(|| {
            self.cx.syn_error(syn::Error::new(
                block.brace_token.span.close(),
                "the block must end with an expression (the value), without a trailing `;`",
            ));
            Value::Poison
        })
    }

    fn local(&mut self, local: &syn::Local) -> Value {
        let (pat, ty) = match &local.pat {
            Pat::Type(pt) => (&*pt.pat, Some(&*pt.ty)),
            p => (p, None),
        };
        let ident = match pat {
            Pat::Ident(pi) if pi.mutability.is_some() => {
                self.cx.error_spanned_by(
                    pi.mutability,
                    "mutable bindings are not supported: a behaviour function is a pure expression; introduce a new `let` instead (shadowing is fine)",
                );
                Some(pi.ident.clone())
            }
            Pat::Ident(pi) if pi.by_ref.is_none() && pi.subpat.is_none() => Some(pi.ident.clone()),
            other => {
                self.cx.error_spanned_by(
                    other,
                    "only `let name = …;` bindings are supported (no patterns or destructuring)",
                );
                None
            }
        };
        let value = match &local.init {
            Some(init) => {
                if let Some((_, diverge)) = &init.diverge {
                    self.cx
                        .error_spanned_by(diverge, "`let … else` is not supported");
                }
                self.expr(&init.expr)
            }
            None => {
                self.cx
                    .error_spanned_by(local, "a `let` needs a value: `let name = expression;`");
                Value::Poison
            }
        };
        let value = match (ty, value) {
            (Some(t), Value::Scalar(_)) if !signature::is_f64(t) => self.mismatch(t, "f64"),
            (Some(t), Value::Vector(_)) if !signature::is_vec3(t) => self.mismatch(t, "Vec3"),
            (_, v) => v,
        };
        if let Some(ident) = ident {
            if let Some(scope) = self.scopes.last_mut() {
                scope.insert(ident.to_string(), value);
            }
        }
        value
    }

    fn mismatch(&self, ty: &syn::Type, found: &str) -> Value {
        self.cx.error_spanned_by(
            ty,
            format!("the value is a {found}; a binding's type can only be `f64` or `Vec3`"),
        );
        Value::Poison
    }

    fn unsupported(&self, e: &Expr, message: &str) -> Value {
        self.cx.error_spanned_by(e, message);
        Value::Poison
    }

    fn expr(&mut self, e: &Expr) -> Value {
        match e {
            Expr::Lit(lit) => self.literal(&lit.lit),
            Expr::Path(p) => self.path(p),
            Expr::Paren(p) => self.expr(&p.expr),
            Expr::Group(gr) => self.expr(&gr.expr),
            Expr::Block(b) if b.label.is_none() => self.block(&b.block),
            Expr::Unary(u) => match u.op {
                UnOp::Neg(_) => {
                    let v = self.expr(&u.expr);
                    self.map(v, |g, a| g.neg(a))
                }
                UnOp::Not(_) => self.unsupported(e, "`!` is not supported: a behaviour function computes f64 and Vec3 values"),
                _ => self.unsupported(e, "dereferencing is not supported: arguments and bindings are values"),
            },
            Expr::Binary(b) => self.binary(e, b),
            Expr::MethodCall(m) => self.method_call(m),
            Expr::Call(c) => self.call(c),
            Expr::Field(f) => self.field(f),
            Expr::If(i) => self.if_else(i),
            Expr::Reference(_) => self.unsupported(
                e,
                "references are not supported here: `&` is accepted only as the argument of `.dot(&v)` and `.cross(&v)`",
            ),
            Expr::Closure(_) => self.unsupported(
                e,
                "closures are not supported in a behaviour function: write the expression inline or bind it with `let`",
            ),
            Expr::ForLoop(_) | Expr::While(_) | Expr::Loop(_) => self.unsupported(
                e,
                "loops are not supported: a behaviour function is straight-line arithmetic over a fixed set of particles (write the terms out)",
            ),
            Expr::Macro(_) => self.unsupported(
                e,
                "macros are not supported in a behaviour function: the compiler must see the arithmetic itself",
            ),
            Expr::Match(_) => self.unsupported(
                e,
                "`match` is not supported: use `if`/`else` on a comparison",
            ),
            Expr::Assign(_) => self.unsupported(
                e,
                "assignment is not supported: bindings are immutable; introduce a new `let` instead (shadowing is fine)",
            ),
            Expr::Return(_) => self.unsupported(
                e,
                "`return` is not supported: end the body with the value of C",
            ),
            Expr::Index(_) => self.unsupported(
                e,
                "indexing is not supported: use the components `.x`, `.y`, `.z`",
            ),
            Expr::Cast(_) => self.unsupported(
                e,
                "`as` casts are not supported: every value is an f64 or a Vec3 (write float literals such as `2.0`)",
            ),
            Expr::Tuple(_) | Expr::Array(_) => self.unsupported(
                e,
                "tuples and arrays are not supported: the values are f64 and Vec3 (`Vec3::new(x, y, z)`)",
            ),
            Expr::Let(_) => self.unsupported(e, "`if let` is not supported: use `if`/`else` on a comparison"),
            Expr::Try(_) => self.unsupported(e, "`?` is not supported: a behaviour function cannot fail"),
            _ => self.unsupported(e, &format!("this expression is not supported in a behaviour function; {SUPPORTED}")),
        }
    }

    fn map(&mut self, v: Value, f: impl Fn(&mut Graph, Id) -> Id) -> Value {
        match v {
            Value::Scalar(a) => Value::Scalar(f(self.g, a)),
            Value::Vector(c) => Value::Vector(c.map(|a| f(self.g, a))),
            Value::Poison => Value::Poison,
        }
    }

    fn literal(&mut self, lit: &Lit) -> Value {
        match lit {
            Lit::Float(f) if f.suffix().is_empty() || f.suffix() == "f64" => {
                match f.base10_parse::<f64>() {
                    Ok(v) => Value::Scalar(self.g.constant(v)),
                    Err(err) => {
                        self.cx.syn_error(err);
                        Value::Poison
                    }
                }
            }
            Lit::Float(f) => {
                self.cx
                    .error_spanned_by(f, "only f64 literals are supported (`1.5` or `1.5f64`)");
                Value::Poison
            }
            Lit::Int(i) => {
                self.cx.error_spanned_by(
                    i,
                    format!(
                        "integer literal in an f64 expression: write `{}.0` (integer literals are accepted only as the exponent of `.powi`)",
                        i.base10_digits()
                    ),
                );
                Value::Poison
            }
            other => {
                self.cx
                    .error_spanned_by(other, "only float literals are supported (`2.0`)");
                Value::Poison
            }
        }
    }

    fn path(&mut self, p: &syn::ExprPath) -> Value {
        if p.qself.is_none() {
            if let Some(ident) = p.path.get_ident() {
                if let Some(v) = self.lookup(&ident.to_string()) {
                    return v;
                }
                let name = ident.to_string();
                let const_like = name
                    .chars()
                    .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_');
                if !const_like {
                    self.cx.error_spanned_by(
                        ident,
                        format!(
                            "unknown name `{name}`: a behaviour function sees only its arguments, its own `let` bindings and constants (UPPER_CASE names or paths such as `std::f64::consts::PI`)"
                        ),
                    );
                    return Value::Poison;
                }
            }
            let segs: Vec<String> = p
                .path
                .segments
                .iter()
                .map(|s| s.ident.to_string())
                .collect();
            if segs.len() >= 2 && segs[segs.len() - 2] == "consts" {
                if let Some(v) = known_constant(&segs[segs.len() - 1]) {
                    return Value::Scalar(self.g.constant(v));
                }
            }
        }
        // A constant of the user's code: read at run time (its type is
        // checked by rustc on the user's span).
        Value::Scalar(self.g.external(p.to_token_stream()))
    }

    fn binary(&mut self, e: &Expr, b: &syn::ExprBinary) -> Value {
        let op = match b.op {
            BinOp::Add(_) => '+',
            BinOp::Sub(_) => '-',
            BinOp::Mul(_) => '*',
            BinOp::Div(_) => '/',
            BinOp::Lt(_) | BinOp::Le(_) | BinOp::Gt(_) | BinOp::Ge(_) | BinOp::Eq(_) | BinOp::Ne(_) => {
                return self.unsupported(
                    e,
                    "a comparison is only supported as the condition of an `if`/`else`",
                )
            }
            BinOp::AddAssign(_)
            | BinOp::SubAssign(_)
            | BinOp::MulAssign(_)
            | BinOp::DivAssign(_)
            | BinOp::RemAssign(_) => {
                return self.unsupported(
                    e,
                    "compound assignment is not supported: bindings are immutable; introduce a new `let` instead (shadowing is fine)",
                )
            }
            _ => {
                let op = b.op.to_token_stream().to_string();
                self.cx.error_spanned_by(
                    b.op,
                    format!(
                        "unsupported operator `{op}`: supported are `+ - * /`, unary `-`, and comparisons (`< <= > >= == !=`) as `if` conditions"
                    ),
                );
                return Value::Poison;
            }
        };
        let l = self.expr(&b.left);
        let r = self.expr(&b.right);
        use Value::{Poison, Scalar as S, Vector as V};
        let g = &mut *self.g;
        match (op, l, r) {
            (_, Poison, _) | (_, _, Poison) => Poison,
            ('+', S(a), S(c)) => S(g.add(a, c)),
            ('-', S(a), S(c)) => S(g.sub(a, c)),
            ('*', S(a), S(c)) => S(g.mul(a, c)),
            ('/', S(a), S(c)) => S(g.div(a, c)),
            ('+', V(a), V(c)) => V([0, 1, 2].map(|k| g.add(a[k], c[k]))),
            ('-', V(a), V(c)) => V([0, 1, 2].map(|k| g.sub(a[k], c[k]))),
            ('*', V(a), S(s)) | ('*', S(s), V(a)) => V(a.map(|x| g.mul(x, s))),
            ('/', V(a), S(s)) => {
                let r = g.recip(s);
                V(a.map(|x| g.mul(x, r)))
            }
            ('*', V(_), V(_)) => self.unsupported(
                e,
                "`*` of two Vec3 is not supported: use `a.dot(&b)` or `a.cross(&b)`",
            ),
            ('/', _, V(_)) => self.unsupported(e, "cannot divide by a Vec3: the divisor must be an f64"),
            (_, S(_), V(_)) | (_, V(_), S(_)) => self.unsupported(
                e,
                &format!("cannot apply `{op}` to an f64 and a Vec3: both sides must be f64, or both Vec3"),
            ),
            _ => unreachable!("every operator and shape is covered"),
        }
    }

    fn args(&mut self, args: impl Iterator<Item = Expr>, allow_ref: bool) -> Vec<Value> {
        args.map(|a| match a {
            Expr::Reference(r) if allow_ref && r.mutability.is_none() => self.expr(&r.expr),
            other => self.expr(&other),
        })
        .collect()
    }

    fn method_call(&mut self, m: &syn::ExprMethodCall) -> Value {
        if let Some(t) = &m.turbofish {
            self.cx
                .error_spanned_by(t, "turbofish arguments are not supported here");
            return Value::Poison;
        }
        let recv = self.expr(&m.receiver);
        let name = m.method.to_string();
        if name == "powi" {
            return self.powi(recv, m);
        }
        let vector_arg = matches!(name.as_str(), "dot" | "cross");
        let args = self.args(m.args.iter().cloned(), vector_arg);
        self.apply(&m.method, &name, recv, &args, m)
    }

    fn powi(&mut self, recv: Value, m: &syn::ExprMethodCall) -> Value {
        if m.args.len() != 1 {
            return self.arity(&m.method, "powi", 1, m.args.len());
        }
        let exponent = match &m.args[0] {
            Expr::Lit(syn::ExprLit {
                lit: Lit::Int(i), ..
            }) => i.base10_parse::<i32>().ok(),
            Expr::Unary(syn::ExprUnary {
                op: UnOp::Neg(_),
                expr,
                ..
            }) => match &**expr {
                Expr::Lit(syn::ExprLit {
                    lit: Lit::Int(i), ..
                }) => i.base10_parse::<i32>().ok().map(|n| -n),
                _ => None,
            },
            _ => None,
        };
        let Some(n) = exponent else {
            self.cx.error_spanned_by(
                &m.args[0],
                "the exponent of `.powi` must be an integer literal such as `3` or `-2` (for a computed exponent use `.powf`)",
            );
            return Value::Poison;
        };
        match recv {
            Value::Scalar(a) => Value::Scalar(self.g.powi(a, n)),
            Value::Vector(_) => self.wrong_receiver(&m.method, "powi", "f64", "Vec3"),
            Value::Poison => Value::Poison,
        }
    }

    fn arity(&self, at: &syn::Ident, name: &str, expected: usize, found: usize) -> Value {
        let s = if expected == 1 { "" } else { "s" };
        self.cx.error_spanned_by(
            at,
            format!("`.{name}()` takes {expected} argument{s}, found {found}"),
        );
        Value::Poison
    }

    fn wrong_receiver(&self, at: &syn::Ident, name: &str, wants: &str, found: &str) -> Value {
        self.cx.error_spanned_by(
            at,
            format!("`.{name}()` applies to a {wants}, but this receiver is a {found}"),
        );
        Value::Poison
    }

    /// Apply intrinsic `name` to the receiver and arguments.
    fn apply(
        &mut self,
        at: &syn::Ident,
        name: &str,
        recv: Value,
        args: &[Value],
        span: &dyn ToTokens,
    ) -> Value {
        const UNARY: [&str; 13] = [
            "sqrt", "exp", "ln", "sin", "cos", "tan", "sinh", "cosh", "tanh", "asin", "acos",
            "atan", "abs",
        ];
        const BINARY: [&str; 5] = ["powf", "atan2", "hypot", "min", "max"];
        const VEC0: [&str; 3] = ["norm", "norm_squared", "normalize"];
        const VEC1: [&str; 2] = ["dot", "cross"];
        let (expected, wants) = if UNARY.contains(&name) {
            (0, "f64")
        } else if BINARY.contains(&name) {
            (1, "f64")
        } else if VEC0.contains(&name) {
            (0, "Vec3")
        } else if VEC1.contains(&name) {
            (1, "Vec3")
        } else {
            self.cx.error_spanned_by(
                at,
                format!("unknown method `.{name}()`: supported are, on {SCALAR_METHODS}; on {VECTOR_METHODS}"),
            );
            return Value::Poison;
        };
        if args.len() != expected {
            return self.arity(at, name, expected, args.len());
        }
        if args.iter().any(|a| matches!(a, Value::Poison)) {
            return Value::Poison;
        }
        let g = &mut *self.g;
        match (recv, args) {
            (Value::Poison, _) => Value::Poison,
            (Value::Scalar(a), []) if wants == "f64" => Value::Scalar(match name {
                "sqrt" => g.sqrt(a),
                "exp" => g.exp(a),
                "ln" => g.ln(a),
                "sin" => g.sin(a),
                "cos" => g.cos(a),
                "tan" => g.tan(a),
                "sinh" => g.sinh(a),
                "cosh" => g.cosh(a),
                "tanh" => g.tanh(a),
                "asin" => g.asin(a),
                "acos" => g.acos(a),
                "atan" => g.atan(a),
                "abs" => g.abs(a),
                _ => unreachable!("listed in UNARY"),
            }),
            (Value::Scalar(a), [Value::Scalar(b)]) if wants == "f64" => Value::Scalar(match name {
                "powf" => g.powf(a, *b),
                "atan2" => g.atan2(a, *b),
                "hypot" => {
                    let aa = g.mul(a, a);
                    let bb = g.mul(*b, *b);
                    let s = g.add(aa, bb);
                    g.sqrt(s)
                }
                "min" => g.min(a, *b),
                "max" => g.max(a, *b),
                _ => unreachable!("listed in BINARY"),
            }),
            (Value::Vector(a), []) if wants == "Vec3" => match name {
                "norm_squared" => Value::Scalar(dot(g, a, a)),
                "norm" => {
                    let s = dot(g, a, a);
                    Value::Scalar(g.sqrt(s))
                }
                "normalize" => {
                    let s = dot(g, a, a);
                    let n = g.sqrt(s);
                    let r = g.recip(n);
                    Value::Vector(a.map(|x| g.mul(x, r)))
                }
                _ => unreachable!("listed in VEC0"),
            },
            (Value::Vector(a), [Value::Vector(b)]) if wants == "Vec3" => match name {
                "dot" => Value::Scalar(dot(g, a, *b)),
                "cross" => Value::Vector(cross(g, a, *b)),
                _ => unreachable!("listed in VEC1"),
            },
            (Value::Scalar(_), _) if wants == "Vec3" => self.wrong_receiver(at, name, wants, "f64"),
            (Value::Vector(_), _) if wants == "f64" => self.wrong_receiver(at, name, wants, "Vec3"),
            (_, [_]) => {
                self.cx.error_spanned_by(
                    span.to_token_stream(),
                    format!("the argument of `.{name}()` must be a {wants}"),
                );
                Value::Poison
            }
            _ => unreachable!("arity checked above"),
        }
    }

    fn call(&mut self, c: &syn::ExprCall) -> Value {
        let Expr::Path(p) = &*c.func else {
            return self.unsupported(&c.func, "only calls of `Vec3::new`, `Vec3::zeros` and f64 intrinsics (`f64::sqrt(x)`) are supported");
        };
        let segs: Vec<&syn::Ident> = p.path.segments.iter().map(|s| &s.ident).collect();
        let last = *segs.last().expect("a path has a segment");
        let owner = segs.len().checked_sub(2).map(|i| segs[i].to_string());
        match owner.as_deref() {
            Some("Vec3") | Some("Vector3") if last == "new" => {
                if c.args.len() != 3 {
                    self.cx.error_spanned_by(
                        c,
                        format!("`Vec3::new` takes 3 arguments, found {}", c.args.len()),
                    );
                    return Value::Poison;
                }
                let args = self.args(c.args.iter().cloned(), false);
                let mut ids = Vec::with_capacity(3);
                for (k, a) in args.iter().enumerate() {
                    match a {
                        Value::Scalar(id) => ids.push(*id),
                        Value::Poison => return Value::Poison,
                        Value::Vector(_) => {
                            self.cx.error_spanned_by(
                                &c.args[k],
                                "a component of `Vec3::new` must be an f64",
                            );
                            return Value::Poison;
                        }
                    }
                }
                Value::Vector([ids[0], ids[1], ids[2]])
            }
            Some("Vec3") | Some("Vector3") if last == "zeros" && c.args.is_empty() => {
                let z = self.g.constant(0.0);
                Value::Vector([z; 3])
            }
            Some("f64") => {
                let mut args = self.args(c.args.iter().cloned(), false);
                if args.is_empty() {
                    return self.arity(last, &last.to_string(), 1, 0);
                }
                let recv = args.remove(0);
                self.apply(last, &last.to_string(), recv, &args, c)
            }
            _ if p
                .path
                .get_ident()
                .is_some_and(|i| self.lookup(&i.to_string()).is_some()) =>
            {
                // A binding called as a function: it can only be a rejected
                // closure, already reported.
                if !matches!(self.lookup(&last.to_string()), Some(Value::Poison)) {
                    self.cx
                        .error_spanned_by(&c.func, "only functions can be called: this is a value");
                }
                Value::Poison
            }
            _ => self.helper_call(c, p),
        }
    }

    /// A call of a function of the user's: a helper (`#[constraint::helper]`),
    /// whose body is inlined with its arguments bound to the call's values,
    /// in a scope of its own. Without the body at hand, the call is
    /// recorded as pending (the expansion asks the helper for its body and
    /// lowers again).
    fn helper_call(&mut self, c: &syn::ExprCall, p: &syn::ExprPath) -> Value {
        let key = path_key(&p.path);
        let args = self.args(c.args.iter().cloned(), false);
        let Some(helper) = self.helpers.get(&key) else {
            if !self.pending.iter().any(|q| path_key(q) == key) {
                self.pending.push(p.path.clone());
            }
            return Value::Poison;
        };
        if self.inlining.contains(&key) {
            self.cx.error_spanned_by(
                &c.func,
                format!("the helper `{key}` calls itself: a helper is straight-line code, without recursion"),
            );
            return Value::Poison;
        }
        let helper = helper.clone();
        let params: Vec<&syn::PatType> = helper
            .sig
            .inputs
            .iter()
            .filter_map(|a| match a {
                syn::FnArg::Typed(pt) => Some(pt),
                syn::FnArg::Receiver(_) => None,
            })
            .collect();
        if params.len() != c.args.len() {
            let s = if params.len() == 1 { "" } else { "s" };
            self.cx.error_spanned_by(
                c,
                format!(
                    "the helper `{key}` takes {} argument{s}, found {}",
                    params.len(),
                    c.args.len()
                ),
            );
            return Value::Poison;
        }
        let mut scope = HashMap::new();
        let mut poisoned = false;
        for ((pt, value), expr) in params.iter().zip(&args).zip(&c.args) {
            let Pat::Ident(pi) = &*pt.pat else {
                return Value::Poison;
            };
            let want_vec = signature::is_vec3(&pt.ty);
            match value {
                Value::Scalar(_) if signature::is_f64(&pt.ty) => {}
                Value::Vector(_) if want_vec => {}
                Value::Poison => poisoned = true,
                _ => {
                    let (want, found) = if want_vec {
                        ("Vec3", "f64")
                    } else {
                        ("f64", "Vec3")
                    };
                    self.cx.error_spanned_by(
                        expr,
                        format!(
                            "the helper `{key}` takes a {want} as `{}`, but this is a {found}",
                            pi.ident
                        ),
                    );
                    poisoned = true;
                }
            }
            scope.insert(pi.ident.to_string(), *value);
        }
        if poisoned {
            return Value::Poison;
        }
        self.inlining.push(key.clone());
        let saved = std::mem::replace(&mut self.scopes, vec![scope]);
        let value = self.block(&helper.block);
        self.scopes = saved;
        self.inlining.pop();
        let output = match &helper.sig.output {
            syn::ReturnType::Type(_, t) if signature::is_f64(t) => Output::Scalar,
            syn::ReturnType::Type(_, t) if signature::is_vec3(t) => Output::Vector,
            _ => return Value::Poison,
        };
        match returned(self.cx, value, output, tail_of(&helper.block)) {
            Some(ids) if ids.len() == 1 => Value::Scalar(ids[0]),
            Some(ids) => Value::Vector([ids[0], ids[1], ids[2]]),
            None => Value::Poison,
        }
    }

    fn field(&mut self, f: &syn::ExprField) -> Value {
        let base = self.expr(&f.base);
        let axis = match &f.member {
            syn::Member::Named(i) if i == "x" => Some(0),
            syn::Member::Named(i) if i == "y" => Some(1),
            syn::Member::Named(i) if i == "z" => Some(2),
            _ => None,
        };
        match (base, axis) {
            (Value::Poison, _) => Value::Poison,
            (Value::Vector(c), Some(k)) => Value::Scalar(c[k]),
            (Value::Vector(_), None) => {
                self.cx
                    .error_spanned_by(&f.member, "a Vec3 has the components `.x`, `.y`, `.z`");
                Value::Poison
            }
            (Value::Scalar(_), _) => {
                self.cx.error_spanned_by(
                    &f.member,
                    "this value is an f64: only a Vec3 has components `.x`, `.y`, `.z`",
                );
                Value::Poison
            }
        }
    }

    /// The condition of an `if`: comparisons of two f64 joined by `&&`,
    /// `||` and `!`.
    fn condition(&mut self, e: &Expr) -> Option<Cond> {
        let e = match e {
            Expr::Paren(p) => return self.condition(&p.expr),
            other => other,
        };
        if let Expr::Unary(syn::ExprUnary {
            op: UnOp::Not(_),
            expr,
            ..
        }) = e
        {
            return self.condition(expr).map(|c| Cond::Not(Box::new(c)));
        }
        let Expr::Binary(b) = e else {
            self.cx.error_spanned_by(e, "the condition of an `if` must be a comparison of two f64 (`a < b`, `<=`, `>`, `>=`, `==`, `!=`), or comparisons joined by `&&`, `||`, `!`");
            return None;
        };
        let op = match b.op {
            BinOp::Lt(_) => CmpOp::Lt,
            BinOp::Le(_) => CmpOp::Le,
            BinOp::Gt(_) => CmpOp::Gt,
            BinOp::Ge(_) => CmpOp::Ge,
            BinOp::Eq(_) => CmpOp::Eq,
            BinOp::Ne(_) => CmpOp::Ne,
            BinOp::And(_) | BinOp::Or(_) => {
                let l = self.condition(&b.left);
                let r = self.condition(&b.right);
                let (l, r) = (Box::new(l?), Box::new(r?));
                return Some(if matches!(b.op, BinOp::And(_)) {
                    Cond::And(l, r)
                } else {
                    Cond::Or(l, r)
                });
            }
            _ => {
                self.cx.error_spanned_by(e, "the condition of an `if` must be a comparison of two f64 (`a < b`, `<=`, `>`, `>=`, `==`, `!=`), or comparisons joined by `&&`, `||`, `!`");
                return None;
            }
        };
        let l = self.expr(&b.left);
        let r = self.expr(&b.right);
        match (l, r) {
            (Value::Scalar(a), Value::Scalar(c)) => Some(Cond::Cmp(op, a, c)),
            (Value::Poison, _) | (_, Value::Poison) => None,
            _ => {
                self.cx.error_spanned_by(
                    e,
                    "a comparison needs two f64 (compare components or norms of a Vec3)",
                );
                None
            }
        }
    }

    fn if_else(&mut self, i: &syn::ExprIf) -> Value {
        let cond = self.condition(&i.cond);
        let then = self.block(&i.then_branch);
        let Some((_, else_expr)) = &i.else_branch else {
            self.cx.error_spanned_by(
                i,
                "an `if` needs an `else`: both branches give the value (piecewise functions)",
            );
            return Value::Poison;
        };
        let otherwise = self.expr(else_expr);
        let Some(cond) = cond else {
            return Value::Poison;
        };
        match (then, otherwise) {
            (Value::Scalar(t), Value::Scalar(e)) => Value::Scalar(select(self.g, &cond, t, e)),
            (Value::Vector(t), Value::Vector(e)) => {
                Value::Vector([0, 1, 2].map(|k| select(self.g, &cond, t[k], e[k])))
            }
            (Value::Poison, _) | (_, Value::Poison) => Value::Poison,
            _ => {
                self.cx.error_spanned_by(
                    i,
                    "the branches of this `if` have different types: both must be f64, or both Vec3",
                );
                Value::Poison
            }
        }
    }
}

/// A condition: comparisons joined by `&&`, `||`, `!`.
enum Cond {
    Cmp(CmpOp, Id, Id),
    And(Box<Cond>, Box<Cond>),
    Or(Box<Cond>, Box<Cond>),
    Not(Box<Cond>),
}

/// `if cond { t } else { e }` as selects on single comparisons:
/// `p && q` is `if p { if q {t} else {e} } else {e}`, `p || q` is
/// `if p {t} else { if q {t} else {e} }`, `!p` swaps the branches.
fn select(g: &mut Graph, cond: &Cond, t: Id, e: Id) -> Id {
    match cond {
        Cond::Cmp(op, a, b) => g.select(*op, *a, *b, t, e),
        Cond::And(p, q) => {
            let inner = select(g, q, t, e);
            select(g, p, inner, e)
        }
        Cond::Or(p, q) => {
            let inner = select(g, q, t, e);
            select(g, p, t, inner)
        }
        Cond::Not(p) => select(g, p, e, t),
    }
}

/// A call's path as a key: `sq`, `geometry::sq`.
pub fn path_key(path: &syn::Path) -> String {
    path.to_token_stream().to_string().replace(' ', "")
}

fn dot(g: &mut Graph, a: [Id; 3], b: [Id; 3]) -> Id {
    let xx = g.mul(a[0], b[0]);
    let yy = g.mul(a[1], b[1]);
    let zz = g.mul(a[2], b[2]);
    let s = g.add(xx, yy);
    g.add(s, zz)
}

fn cross(g: &mut Graph, a: [Id; 3], b: [Id; 3]) -> [Id; 3] {
    let mut out = [a[0]; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        let p = g.mul(a[i], b[j]);
        let q = g.mul(a[j], b[i]);
        *o = g.sub(p, q);
    }
    out
}

/// The constants of `std::f64::consts`, folded at compile time.
fn known_constant(name: &str) -> Option<f64> {
    use std::f64::consts as c;
    Some(match name {
        "PI" => c::PI,
        "TAU" => c::TAU,
        "E" => c::E,
        "FRAC_PI_2" => c::FRAC_PI_2,
        "FRAC_PI_3" => c::FRAC_PI_3,
        "FRAC_PI_4" => c::FRAC_PI_4,
        "FRAC_PI_6" => c::FRAC_PI_6,
        "FRAC_PI_8" => c::FRAC_PI_8,
        "FRAC_1_PI" => c::FRAC_1_PI,
        "FRAC_2_PI" => c::FRAC_2_PI,
        "FRAC_2_SQRT_PI" => c::FRAC_2_SQRT_PI,
        "SQRT_2" => c::SQRT_2,
        "FRAC_1_SQRT_2" => c::FRAC_1_SQRT_2,
        "LN_2" => c::LN_2,
        "LN_10" => c::LN_10,
        "LOG2_E" => c::LOG2_E,
        "LOG10_E" => c::LOG10_E,
        "LOG2_10" => c::LOG2_10,
        "LOG10_2" => c::LOG10_2,
        _ => return None,
    })
}
