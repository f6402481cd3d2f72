//! The compile errors of `#[constraint]` (trybuild): each case under
//! `tests/ui/<category>/` steps outside the input language once, and its
//! `.stderr` holds the message, which must name the construct and say what
//! is supported. Regenerate with `TRYBUILD=overwrite cargo test --test compiletest`.

#[test]
fn ui() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*/*.rs");
}
