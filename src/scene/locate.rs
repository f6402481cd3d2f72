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

/// Whether `b` ends a run of other characters (numbers, signs, `#`).
/// Every delimiter is ASCII, so a run never ends inside a multi-byte
/// character.
fn is_delimiter(b: u8) -> bool {
    matches!(
        b,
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
            | b'\''
            | b'/'
    )
}

/// The quoted string whose opening `"` is at `open`: (end of the token,
/// end of the content). The content ends at the closing quote, or at the
/// end of the text when there is none.
fn quoted(bytes: &[u8], open: usize) -> (usize, usize) {
    let mut i = open + 1;
    while i < bytes.len() {
        match bytes[i] {
            b'"' => return (i + 1, i),
            b'\\' => i += 2,
            _ => i += 1,
        }
    }
    (bytes.len(), bytes.len())
}

/// The raw string `r#…"…"#…` whose `r` is at `at`, if one starts there:
/// (end of the token, start and end of the content). The content has no
/// escapes and ends at the first `"` followed by as many `#` as opened it.
fn raw_string(bytes: &[u8], at: usize) -> Option<(usize, usize, usize)> {
    let hashes = bytes[at + 1..].iter().take_while(|&&b| b == b'#').count();
    let open = at + 1 + hashes;
    if bytes.get(open) != Some(&b'"') {
        return None;
    }
    let start = open + 1;
    let closes = |j: usize| {
        bytes[j] == b'"'
            && bytes[j + 1..]
                .iter()
                .take(hashes)
                .filter(|&&b| b == b'#')
                .count()
                == hashes
    };
    Some(match (start..bytes.len()).find(|&j| closes(j)) {
        Some(j) => (j + 1 + hashes, start, j),
        None => (bytes.len(), start, bytes.len()),
    })
}

/// The end of the character literal whose opening `'` is at `open`.
fn char_literal(bytes: &[u8], open: usize) -> usize {
    let mut i = open + 1;
    if bytes.get(i) == Some(&b'\\') {
        i += 2;
    } else if i < bytes.len() {
        i += 1;
    }
    // The rest of a multi-byte character, or of an escape like `\u{e9}`.
    while i < bytes.len() && bytes[i] != b'\'' && bytes[i] != b'\n' {
        i += 1;
    }
    (i + 1).min(bytes.len())
}

/// Split RON text into tokens. Every token starts at a character boundary
/// and every slice taken ends at one: the cuts are made only at ASCII
/// bytes or at the end of the text, whatever the text (it need not be
/// valid RON).
fn tokenize(src: &str) -> Vec<Token<'_>> {
    let bytes = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    let mut push = |tok, start| out.push(Token { tok, start });
    while i < bytes.len() {
        let c = bytes[i];
        let start = i;
        let next = bytes.get(i + 1).copied();
        let raw_at = match (c, next) {
            (b'r', _) => Some(i),
            (b'b', Some(b'r')) => Some(i + 1),
            _ => None,
        };
        if let Some((end, from, to)) = raw_at.and_then(|r| raw_string(bytes, r)) {
            push(Tok::Str(&src[from..to]), start);
            i = end;
            continue;
        }
        match c {
            b' ' | b'\t' | b'\r' | b'\n' => i += 1,
            b'/' if next == Some(b'/') => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if next == Some(b'*') => {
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
                let (end, content_end) = quoted(bytes, i);
                push(Tok::Str(&src[start + 1..content_end]), start);
                i = end;
            }
            b'b' if next == Some(b'"') => {
                let (end, content_end) = quoted(bytes, i + 1);
                push(Tok::Str(&src[start + 2..content_end]), start);
                i = end;
            }
            b'\'' => {
                i = char_literal(bytes, i);
                push(Tok::Other, start);
            }
            b'b' if next == Some(b'\'') => {
                i = char_literal(bytes, i + 1);
                push(Tok::Other, start);
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                // A raw identifier `r#name` is the identifier `name`.
                let from = if c == b'r' && next == Some(b'#') {
                    i + 2
                } else {
                    i
                };
                i = from;
                while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                    i += 1;
                }
                push(Tok::Ident(&src[from..i]), start);
            }
            b'(' | b'[' | b'{' => {
                i += 1;
                push(Tok::Open, start);
            }
            b')' | b']' | b'}' => {
                i += 1;
                push(Tok::Close, start);
            }
            b',' => {
                i += 1;
                push(Tok::Comma, start);
            }
            b':' => {
                i += 1;
                push(Tok::Colon, start);
            }
            _ => {
                // Numbers, signs, `#!`, a lone `/`, other characters: one
                // token per run up to the next ASCII delimiter.
                i += 1;
                while i < bytes.len() && !is_delimiter(bytes[i]) {
                    i += 1;
                }
                push(Tok::Other, start);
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

/// Step through `Some(…)` around a value (an optional field written with
/// it), so that the path reaches the value inside.
fn unwrap_some(toks: &[Token<'_>], at: usize) -> usize {
    let mut at = at;
    while let (Some(Tok::Ident("Some")), Some(Tok::Open)) =
        (toks.get(at).map(|t| t.tok), toks.get(at + 1).map(|t| t.tok))
    {
        match children(toks, at).first() {
            Some(&(None, inner)) if inner < toks.len() => at = inner,
            _ => break,
        }
    }
    at
}

/// The byte offset of the value at `path`, or of the deepest part of the
/// path that exists (so an error still lands near its cause). It is
/// always a character boundary of `src`, at most `src.len()`, whatever
/// the text.
pub fn offset(src: &str, path: &[Step<'_>]) -> usize {
    let toks = tokenize(src);
    let mut at = root(&toks);
    if at >= toks.len() {
        return 0;
    }
    for step in path {
        let kids = children(&toks, unwrap_some(&toks, at));
        let next = match step {
            Step::Field(name) => kids.iter().find(|(k, _)| *k == Some(*name)).map(|c| c.1),
            Step::Item(n) => kids.get(*n).map(|c| c.1),
        };
        match next {
            Some(n) if n < toks.len() => at = n,
            _ => break,
        }
    }
    toks[unwrap_some(&toks, at)].start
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

    /// The value at `path` in `src`, as the text from its offset to the
    /// end of the line.
    fn value_at<'a>(src: &'a str, path: &[Step]) -> &'a str {
        let at = offset(src, path);
        src[at..].lines().next().unwrap_or("")
    }

    const MASS: [Step<'static>; 3] = [Step::Field("elements"), Step::Item(0), Step::Field("mass")];

    #[test]
    fn a_raw_string_ending_in_a_backslash_and_a_last_multibyte_character() {
        // The raw string holds one backslash, which escapes nothing; the
        // file ends in `é` with no final newline.
        let src = "Scene(duration: 1.0, integrator: (name: \"rk4\", dt: 0.01), elements: [\n  Particle(mass: -1.0, x: (0.0, 0.0, 0.0)),\n  ],\n  name: r\"\\\",\n)\n// \u{e9}";
        assert!(src.contains(r#"name: r"\","#) && src.ends_with('\u{e9}'));
        assert_eq!(value_at(src, &MASS), "-1.0, x: (0.0, 0.0, 0.0)),");
        assert_eq!(value_at(src, &[Step::Field("name")]), r#"r"\","#);
    }

    #[test]
    fn raw_strings_with_hashes_and_quotes_inside_are_one_token() {
        let src =
            "Scene(name: r#\"x\"y\"#, description: br##\"a\"# (\"##, elements: [P(mass: -1.0)])";
        assert_eq!(value_at(src, &MASS), "-1.0)])");
        let src = "Scene(name: \"a \\\" ( [ \u{e9}\", c: '\"', d: '(', e: '\\'', elements: [P(mass: 2.0)])";
        assert_eq!(value_at(src, &MASS), "2.0)])");
        assert_eq!(
            value_at(src, &[Step::Field("e")]),
            "'\\'', elements: [P(mass: 2.0)])"
        );
    }

    #[test]
    fn multibyte_text_before_and_inside_values() {
        let src = "// \u{e9}t\u{e9} \u{1f600}\nScene(name: \"\u{e9}\u{e9}\", elements: [P(n: \u{e9}, mass: 3.0)])";
        assert_eq!(value_at(src, &MASS), "3.0)])");
    }

    #[test]
    fn some_around_a_value_is_stepped_through() {
        let src = "Scene(elements: [Fixed(at: Some((1.0, NaN, 0.0)))])";
        let path = [
            Step::Field("elements"),
            Step::Item(0),
            Step::Field("at"),
            Step::Item(1),
        ];
        assert_eq!(value_at(src, &path), "NaN, 0.0)))])");
        let plain = "Scene(elements: [Fixed(at: (1.0, NaN, 0.0))])";
        assert_eq!(value_at(plain, &path), "NaN, 0.0))])");
    }

    #[test]
    fn unterminated_strings_comments_and_literals_end_at_the_end() {
        for src in [
            "Scene(name: \"\u{e9}",
            "Scene(name: r#\"\u{e9}",
            "Scene(/* \u{e9}",
            "Scene(c: '\u{e9}",
            "Scene(c: '\\",
            "\u{e9}",
            "r",
            "b",
            "br#",
            "r#",
            "\"\\",
        ] {
            let at = offset(src, &MASS);
            assert!(at <= src.len() && src.is_char_boundary(at), "{src:?}: {at}");
        }
    }

    proptest::proptest! {
        /// Whatever the text and the path, the offset is a character
        /// boundary inside the text (no panic on slicing).
        #[test]
        fn the_offset_is_a_char_boundary_of_any_text(
            src in "(\\PC|[\"\\\\r#b'(){}\\[\\],: /*\\n\u{e9}])*",
            path in proptest::collection::vec((proptest::bool::ANY, 0usize..4), 0..5),
        ) {
            let names = ["elements", "mass", "name", "x"];
            let path: Vec<Step> = path
                .iter()
                .map(|&(f, i)| if f { Step::Field(names[i]) } else { Step::Item(i) })
                .collect();
            let at = offset(&src, &path);
            proptest::prop_assert!(at <= src.len() && src.is_char_boundary(at));
        }
    }
}
