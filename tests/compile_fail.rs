//! Misuse of the derive macros is a compile error pointing at the offending tokens; the
//! messages are pinned in `tests/ui/*.stderr`.

#[test]
fn derive_misuse_is_a_compile_error() {
    let cases = trybuild::TestCases::new();
    cases.compile_fail("tests/ui/*.rs");
}
