//! Find where a value sits in a RON scene file, for errors of meaning.
//!
//! The RON parser reports positions only for errors it finds itself. A
//! particle index out of range is found later, on the parsed model, so the
//! loader names the value by a path — `elements`, item 3, field `b` — and
//! this module walks the source text to it. The file has already parsed,
//! so a small lexer suffices: identifiers (and raw identifiers `r#name`),
//! strings (quoted, raw `r#"…"#`, byte), character literals, brackets, `:`
//! and `,`, with comments and whitespace skipped. Nesting is tracked by
//! the brackets; a struct's fields are the `name: value` pairs at depth 1
//! of its parentheses, a list's items the comma-separated values at depth
//! 1 of its brackets, and `Some(v)` stands for `v`.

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

#[derive(Clone, Copy, Debug, PartialEq)]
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

/// The next token at or after byte `i`, skipping whitespace and comments,
/// with the offset just past it; `None` at the end of the text. Every
/// token starts at a character boundary and every slice taken ends at one:
/// cuts are made only at ASCII bytes or at the end of the text, whatever
/// the text (it need not be valid RON).
fn next_token(src: &str, mut i: usize) -> Option<(Token<'_>, usize)> {
    let bytes = src.as_bytes();
    while i < bytes.len() {
        let c = bytes[i];
        let start = i;
        let next = bytes.get(i + 1).copied();
        let raw_at = match (c, next) {
            (b'r', _) => Some(i),
            (b'b', Some(b'r')) => Some(i + 1),
            _ => None,
        };
        let token = |tok, end| Some((Token { tok, start }, end));
        if let Some((end, from, to)) = raw_at.and_then(|r| raw_string(bytes, r)) {
            return token(Tok::Str(&src[from..to]), end);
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
                return token(Tok::Str(&src[start + 1..content_end]), end);
            }
            b'b' if next == Some(b'"') => {
                let (end, content_end) = quoted(bytes, i + 1);
                return token(Tok::Str(&src[start + 2..content_end]), end);
            }
            b'\'' => return token(Tok::Other, char_literal(bytes, i)),
            b'b' if next == Some(b'\'') => return token(Tok::Other, char_literal(bytes, i + 1)),
            c if c.is_ascii_alphabetic() || c == b'_' => {
                // A raw identifier `r#name` is the identifier `name`.
                let from = if c == b'r' && next == Some(b'#') {
                    i + 2
                } else {
                    i
                };
                let mut end = from;
                while end < bytes.len()
                    && (bytes[end].is_ascii_alphanumeric() || bytes[end] == b'_')
                {
                    end += 1;
                }
                return token(Tok::Ident(&src[from..end]), end);
            }
            b'(' | b'[' | b'{' => return token(Tok::Open, i + 1),
            b')' | b']' | b'}' => return token(Tok::Close, i + 1),
            b',' => return token(Tok::Comma, i + 1),
            b':' => return token(Tok::Colon, i + 1),
            _ => {
                // Numbers, signs, `#!`, a lone `/`, other characters: one
                // token per run up to the next ASCII delimiter.
                let mut end = i + 1;
                while end < bytes.len() && !is_delimiter(bytes[end]) {
                    end += 1;
                }
                return token(Tok::Other, end);
            }
        }
    }
    None
}

/// The token at byte `i` (a token start) and the offset past it.
fn token_at(src: &str, i: usize) -> Option<(Tok<'_>, usize)> {
    next_token(src, i).map(|(t, end)| (t.tok, end))
}

/// The start of the child at `step` of the value whose first token starts
/// at byte `at`: a struct's field by name, a list's or tuple's item by
/// position. The children are the comma-separated entries at depth 1 of
/// the value's brackets (after the name of a named struct or variant); a
/// `name: value` entry is the field `name`. The scan stops at the child,
/// so it reads no more of the text than the value up to it.
fn child(src: &str, at: usize, step: Step<'_>) -> Option<usize> {
    let mut i = match token_at(src, at)? {
        (Tok::Open, end) => end,
        (Tok::Ident(_), end) => match next_token(src, end)? {
            (Token { tok: Tok::Open, .. }, end) => end,
            _ => return None,
        },
        _ => return None,
    };
    let mut item = 0usize;
    loop {
        // At the start of an entry.
        let (first, after_first) = next_token(src, i)?;
        if first.tok == Tok::Close {
            return None;
        }
        let key = match (first.tok, next_token(src, after_first)) {
            (
                Tok::Ident(k) | Tok::Str(k),
                Some((
                    Token {
                        tok: Tok::Colon, ..
                    },
                    after_colon,
                )),
            ) => Some((k, after_colon)),
            _ => None,
        };
        let value = match key {
            Some((_, after_colon)) => next_token(src, after_colon).map(|(t, _)| t.start),
            None => Some(first.start),
        };
        let found = match (step, key) {
            (Step::Field(name), Some((k, _))) => k == name,
            (Step::Item(n), _) => item == n,
            _ => false,
        };
        if found {
            return value;
        }
        // Skip to the comma that ends the entry, at depth 0.
        let mut depth = 0usize;
        i = first.start;
        loop {
            let (t, end) = next_token(src, i)?;
            i = end;
            match t.tok {
                Tok::Open => depth += 1,
                Tok::Close if depth == 0 => return None,
                Tok::Close => depth -= 1,
                Tok::Comma if depth == 0 => break,
                _ => {}
            }
        }
        item += 1;
    }
}

/// The start of the top-level value (after any `#![enable(..)]`
/// attributes).
fn root(src: &str) -> Option<usize> {
    let mut i = 0;
    loop {
        let (t, end) = next_token(src, i)?;
        if t.tok != Tok::Other {
            return Some(t.start);
        }
        // `#!` then a bracketed attribute.
        i = end;
        if let Some((Token { tok: Tok::Open, .. }, mut j)) = next_token(src, i) {
            let mut depth = 1usize;
            while depth > 0 {
                let (t, end) = next_token(src, j)?;
                j = end;
                match t.tok {
                    Tok::Open => depth += 1,
                    Tok::Close => depth -= 1,
                    _ => {}
                }
            }
            i = j;
        }
    }
}

/// Step through `Some(…)` around a value (an optional field written with
/// it), so that the path reaches the value inside.
fn unwrap_some(src: &str, mut at: usize) -> usize {
    while let Some((Tok::Ident("Some"), _)) = token_at(src, at) {
        match child(src, at, Step::Item(0)) {
            Some(inner) => at = inner,
            None => break,
        }
    }
    at
}

/// The byte offset of the value at `path`, or of the deepest part of the
/// path that exists (so an error still lands near its cause). It is
/// always a character boundary of `src`, at most `src.len()`, whatever
/// the text; the text is read once along the path, in `O(len)` time and
/// constant memory.
pub fn offset(src: &str, path: &[Step<'_>]) -> usize {
    let Some(mut at) = root(src) else {
        return 0;
    };
    for &step in path {
        match child(src, unwrap_some(src, at), step) {
            Some(next) => at = next,
            None => break,
        }
    }
    unwrap_some(src, at)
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
