//! Find where a value sits in a RON scene file, for errors of meaning.
//!
//! The RON parser reports positions only for errors it finds itself. A
//! particle index out of range is found later, on the parsed model, so the
//! loader names the value by a path — `elements`, item 3, field `b` — and
//! this module walks the source text to it. The file has already parsed,
//! so a small tokenizer suffices: identifiers, strings, brackets, `:` and
//! `,`, with comments and whitespace skipped. Nesting is tracked by the
//! brackets; a struct's fields are the `name: value` pairs at depth 1 of its
//! parentheses, a list's items the comma-separated values at depth 1 of its
//! brackets.

/// One step of a path into the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step<'a> {
    /// A named field of a struct, struct variant or a map key.
    Field(&'a str),
    /// The `n`-th item of a list or tuple (from 0).
    Item(usize),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Tok<'a> {
    Ident(&'a str),
    Str(&'a str),
    Open,
    Close,
    Comma,
    Colon,
    Other,
}

#[derive(Clone, Copy, Debug)]
struct Token<'a> {
    tok: Tok<'a>,
    start: usize,
}

fn tokenize(src: &str) -> Vec<Token<'_>> {
    let bytes = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        let start = i;
        match c {
            b' ' | b'\t' | b'\r' | b'\n' => i += 1,
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                // RON block comments nest.
                let mut depth = 0usize;
                while i < bytes.len() {
                    if bytes[i..].starts_with(b"/*") {
                        depth += 1;
                        i += 2;
                    } else if bytes[i..].starts_with(b"*/") {
                        depth -= 1;
                        i += 2;
                        if depth == 0 {
                            break;
                        }
                    } else {
                        i += 1;
                    }
                }
            }
            b'"' => {
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
                i += 1;
                let end = i.min(bytes.len());
                out.push(Token {
                    tok: Tok::Str(&src[start + 1..end.saturating_sub(1).max(start + 1)]),
                    start,
                });
            }
            b'(' | b'[' | b'{' => {
                i += 1;
                out.push(Token {
                    tok: Tok::Open,
                    start,
                });
            }
            b')' | b']' | b'}' => {
                i += 1;
                out.push(Token {
                    tok: Tok::Close,
                    start,
                });
            }
            b',' => {
                i += 1;
                out.push(Token {
                    tok: Tok::Comma,
                    start,
                });
            }
            b':' => {
                i += 1;
                out.push(Token {
                    tok: Tok::Colon,
                    start,
                });
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                    i += 1;
                }
                out.push(Token {
                    tok: Tok::Ident(&src[start..i]),
                    start,
                });
            }
            _ => {
                // Numbers, signs, `#`, `!`, raw strings' `r#`: one token per
                // run of such characters.
                i += 1;
                while i < bytes.len()
                    && !matches!(
                        bytes[i],
                        b' ' | b'\t'
                            | b'\r'
                            | b'\n'
                            | b'('
                            | b')'
                            | b'['
                            | b']'
                            | b'{'
                            | b'}'
                            | b','
                            | b':'
                            | b'"'
                    )
                {
                    i += 1;
                }
                out.push(Token {
                    tok: Tok::Other,
                    start,
                });
            }
        }
    }
    out
}

/// The children of the value starting at token `i`: `(key, value token)`.
fn children<'a>(toks: &[Token<'a>], i: usize) -> Vec<(Option<&'a str>, usize)> {
    let open = match (toks.get(i).map(|t| t.tok), toks.get(i + 1).map(|t| t.tok)) {
        (Some(Tok::Open), _) => i,
        (Some(Tok::Ident(_)), Some(Tok::Open)) => i + 1,
        _ => return Vec::new(),
    };
    let mut out = Vec::new();
    let mut depth = 0usize;
    let mut item_start = Some(open + 1);
    let mut j = open + 1;
    while j < toks.len() {
        match toks[j].tok {
            Tok::Open => depth += 1,
            Tok::Close if depth == 0 => break,
            Tok::Close => depth -= 1,
            Tok::Comma if depth == 0 => {
                item_start = Some(j + 1);
                j += 1;
                continue;
            }
            _ => {}
        }
        if let Some(s) = item_start.take() {
            if s < toks.len() && !matches!(toks[s].tok, Tok::Close) {
                let key = match (toks[s].tok, toks.get(s + 1).map(|t| t.tok)) {
                    (Tok::Ident(k) | Tok::Str(k), Some(Tok::Colon)) => Some(k),
                    _ => None,
                };
                out.push(match key {
                    Some(k) => (Some(k), s + 2),
                    None => (None, s),
                });
            }
        }
        j += 1;
    }
    out
}

/// The first token of the top-level value (after any `#![enable(..)]`).
fn root(toks: &[Token<'_>]) -> usize {
    let mut i = 0;
    while i < toks.len() && matches!(toks[i].tok, Tok::Other) {
        // `#!` then a bracketed attribute.
        i += 1;
        if matches!(toks.get(i).map(|t| t.tok), Some(Tok::Open)) {
            let mut depth = 0usize;
            while i < toks.len() {
                match toks[i].tok {
                    Tok::Open => depth += 1,
                    Tok::Close => {
                        depth -= 1;
                        if depth == 0 {
                            i += 1;
                            break;
                        }
                    }
                    _ => {}
                }
                i += 1;
            }
        }
    }
    i
}

/// The byte offset of the value at `path`, or of the deepest part of the
/// path that exists (so an error still lands near its cause).
pub fn offset(src: &str, path: &[Step<'_>]) -> usize {
    let toks = tokenize(src);
    let mut at = root(&toks);
    if at >= toks.len() {
        return 0;
    }
    for step in path {
        let kids = children(&toks, at);
        let next = match step {
            Step::Field(name) => kids.iter().find(|(k, _)| *k == Some(*name)).map(|c| c.1),
            Step::Item(n) => kids.get(*n).map(|c| c.1),
        };
        match next {
            Some(n) if n < toks.len() => at = n,
            _ => break,
        }
    }
    toks[at].start
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_fields_items_and_keys() {
        let src = "// c\nScene(\n  a: 1,\n  elements: [\n    P(x: (1, 2, 3)),\n    Q(m: {\"r\": 5}),\n  ],\n)";
        let at = |p: &[Step]| &src[offset(src, p)..offset(src, p) + 1];
        assert_eq!(at(&[Step::Field("a")]), "1");
        assert_eq!(
            at(&[
                Step::Field("elements"),
                Step::Item(0),
                Step::Field("x"),
                Step::Item(2)
            ]),
            "3"
        );
        assert_eq!(
            at(&[
                Step::Field("elements"),
                Step::Item(1),
                Step::Field("m"),
                Step::Field("r")
            ]),
            "5"
        );
    }
}
