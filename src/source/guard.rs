//! The depth guard: text nested or chained deeper than the pipeline can take is refused before
//! any parser sees it.
//!
//! In: the text of a GLSL or WGSL file. Out: nothing, or one `too-deep` error at the byte where
//! a limit was first passed, naming the limit.
//! Rules: naga's parsers, its back ends and our IR walks recurse once per nesting level and once
//! per operator of a chained expression, so a few thousand levels overflow a thread's stack
//! (abort, no output). Two counts bound that recursion: the nesting of `(`, `[` and `{`
//! together ([`MAX_NESTING`]) and the operators in one statement ([`MAX_CHAIN`]). Comments are
//! skipped. The limits sit beyond what glslangValidator accepts (its parser stack holds 10,000
//! entries: 4,995 nested blocks, 9,989 nested parentheses, 1,427 nested `if (...) {`), so no
//! program glslang compiles is refused for its nesting; the command-line tool runs the pipeline
//! on a thread whose stack ([`STACK_BYTES`]) is sized for these limits.

use crate::diagnostics::{Diagnostic, FileId, Span};

/// Brackets open at once, of all kinds together.
pub(crate) const MAX_NESTING: usize = 10_000;
/// Binary or unary operators in one statement (`;`, `{` and `}` end a statement).
pub(crate) const MAX_CHAIN: usize = 60_000;
/// The stack that the pipeline's thread gets, so inputs within the limits never overflow it
/// (reserved address space; only the pages a deep input touches are used).
pub const STACK_BYTES: usize = 1 << 30;

/// Checks the nesting and chain limits of shader `text` (see the module rules).
pub fn check(file: FileId, text: &str) -> Result<(), Diagnostic> {
    scan(file, text, false)
}

/// The same limits for a Rust file (read by syn for `layout`): string literals are skipped and
/// `<` `>` count as brackets too, since syn recurses once per generic argument level.
pub(crate) fn check_rust(file: FileId, text: &str) -> Result<(), Diagnostic> {
    scan(file, text, true)
}

fn scan(file: FileId, text: &str, rust: bool) -> Result<(), Diagnostic> {
    let b = text.as_bytes();
    let mut depth = 0usize;
    let mut chain = 0usize;
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                    i += 1;
                }
                i += 2;
                continue;
            }
            b'"' if rust => {
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
                i += 1;
                continue;
            }
            b'<' if rust && b.get(i + 1) != Some(&b'=') => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(too_deep(
                        file,
                        i,
                        format!(
                            "nesting deeper than {MAX_NESTING} brackets; shadecheck stops here"
                        ),
                        "this bracket is one level too deep",
                    ));
                }
            }
            b'>' if rust && i > 0 && b[i - 1] != b'-' && b[i - 1] != b'=' => {
                depth = depth.saturating_sub(1);
            }
            b'(' | b'[' | b'{' => {
                depth += 1;
                if b[i] == b'{' {
                    chain = 0;
                }
                if depth > MAX_NESTING {
                    return Err(too_deep(
                        file,
                        i,
                        format!(
                            "nesting deeper than {MAX_NESTING} brackets and blocks; shadecheck stops here"
                        ),
                        "this bracket is one level too deep",
                    ));
                }
            }
            b')' | b']' | b'}' => {
                depth = depth.saturating_sub(1);
                if b[i] == b'}' {
                    chain = 0;
                }
            }
            b';' => chain = 0,
            c if !rust && is_operator(c) => {
                // A run of operator characters (`+=`, `&&`, `<<`, `+-`) counts once.
                while i + 1 < b.len() && is_operator(b[i + 1]) {
                    i += 1;
                }
                chain += 1;
                if chain > MAX_CHAIN {
                    return Err(too_deep(
                        file,
                        i,
                        format!(
                            "more than {MAX_CHAIN} operators in one statement; shadecheck stops here"
                        ),
                        "this operator is one too many",
                    ));
                }
            }
            _ => {}
        }
        i += 1;
    }
    Ok(())
}

fn is_operator(c: u8) -> bool {
    matches!(
        c,
        b'+' | b'-' | b'*' | b'/' | b'%' | b'<' | b'>' | b'&' | b'|' | b'^' | b'=' | b'!' | b'?'
    )
}

fn too_deep(file: FileId, at: usize, message: String, label: &str) -> Diagnostic {
    Diagnostic::error("too-deep", message)
        .with_span(Span::new(file, at..at + 1), label)
        .with_help("split the expression or the nesting into functions or local variables")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnostics::SourceDb;

    fn id() -> FileId {
        SourceDb::new().add(std::path::Path::new("x.frag"), String::new())
    }

    #[test]
    fn nesting_and_chains_within_the_limits_pass() {
        let ok = format!("{}{}", "(".repeat(MAX_NESTING), ")".repeat(MAX_NESTING));
        assert!(check(id(), &ok).is_ok());
        let chain = vec!["1.0"; MAX_CHAIN + 1].join("+");
        assert!(check(id(), &chain).is_ok());
        // Statements reset the chain; comments do not count.
        let many = format!("{};", chain).repeat(3);
        assert!(check(id(), &many).is_ok());
        let commented = format!("/* {} */ // {}", "(".repeat(20_000), "{".repeat(20_000));
        assert!(check(id(), &commented).is_ok());
    }

    #[test]
    fn rust_counts_generics_and_skips_strings() {
        let deep = format!(
            "type T = {}f32{};",
            "Option<".repeat(MAX_NESTING + 1),
            ">".repeat(MAX_NESTING + 1)
        );
        assert!(check_rust(id(), &deep).is_err());
        let fine = format!(
            "const S: &str = \"{}\"; fn f() -> u32 {{ 1 }}",
            "{".repeat(20_000)
        );
        assert!(check_rust(id(), &fine).is_ok());
    }

    #[test]
    fn one_past_a_limit_is_refused_at_that_byte() {
        let deep = "{".repeat(MAX_NESTING + 1);
        let d = check(id(), &deep).unwrap_err();
        assert_eq!(d.code, "too-deep");
        assert_eq!(
            d.primary.as_ref().unwrap().range,
            MAX_NESTING..MAX_NESTING + 1
        );
        assert!(d.message.contains("10000"), "{}", d.message);
        let chain = vec!["x"; MAX_CHAIN + 2].join(" + ");
        let d = check(id(), &chain).unwrap_err();
        assert!(d.message.contains("operators"), "{}", d.message);
    }
}
