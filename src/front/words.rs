//! How naga's GLSL errors are said to a student.
//!
//! In: naga's `ErrorKind` (its tokens, the preprocessor's error, its semantic messages). Out: a
//! sentence in GLSL's own words. Rule: no Rust debug text reaches a message (`TypeName(Type {
//! name: None, inner: Vector { .. } })`, `Semicolon`, `IntegerOverflow`); tokens are written as
//! the student spelled them, or described (`a type name`, `a number`).

use naga::front::glsl::{ErrorKind, ExpectedToken, TokenValue};
use pp_rs::token::PreprocessorError;

/// The message of a GLSL front-end error. `found` is the source text at the error's span, where
/// it has one (the token as written).
pub(crate) fn glsl_message(kind: &ErrorKind, found: Option<&str>) -> String {
    use ErrorKind as K;
    match kind {
        K::UnknownVariable(v) => format!("unknown variable `{v}`"),
        K::UnknownType(t) => format!("unknown type `{t}`"),
        K::UnknownField(f) => format!("unknown field `{f}`"),
        K::VariableAlreadyDeclared(v) => format!("`{v}` is already declared"),
        K::PreprocessorError(e) => preprocessor(e),
        K::EndOfFile => "the file ends in the middle of a declaration or statement".into(),
        K::InvalidToken(t, expected) => {
            let found = match found.map(str::trim).filter(|s| !s.is_empty()) {
                Some(s) if !matches!(t, TokenValue::Identifier(_)) => format!("`{}`", short(s)),
                _ => token(t),
            };
            format!("expected {}, found {found}", expected_list(expected))
        }
        K::SemanticError(m) if m == "Missing entry point" => {
            "no `void main()`: a shader file needs a `main` function to be a stage of a program"
                .into()
        }
        K::SemanticError(m) => semantic(m),
        other => strip_debug(&other.to_string()),
    }
}

fn short(s: &str) -> String {
    let mut out: String = s.chars().take(40).collect();
    if out.len() < s.len() {
        out.push('…');
    }
    out
}

/// A token as a student would name it.
pub fn token(t: &TokenValue) -> String {
    use TokenValue as T;
    let punct = |s: &str| format!("`{s}`");
    match t {
        T::Identifier(name) => format!("the name `{}`", short(name)),
        T::FloatConstant(_) => "a floating-point number".into(),
        T::IntConstant(_) => "an integer".into(),
        T::BoolConstant(b) => format!("`{b}`"),
        T::TypeName(_) => "a type name".into(),
        T::Layout => punct("layout"),
        T::In => punct("in"),
        T::Out => punct("out"),
        T::InOut => punct("inout"),
        T::Uniform => punct("uniform"),
        T::Buffer => punct("buffer"),
        T::Const => punct("const"),
        T::Shared => punct("shared"),
        T::Restrict => punct("restrict"),
        T::MemoryQualifier(_) => "a memory qualifier".into(),
        T::Invariant => punct("invariant"),
        T::Interpolation(_) => "an interpolation qualifier".into(),
        T::Sampling(_) => "a sampling qualifier".into(),
        T::Precision => punct("precision"),
        T::PrecisionQualifier(_) => "a precision qualifier".into(),
        T::Continue => punct("continue"),
        T::Break => punct("break"),
        T::Return => punct("return"),
        T::Discard => punct("discard"),
        T::If => punct("if"),
        T::Else => punct("else"),
        T::Switch => punct("switch"),
        T::Case => punct("case"),
        T::Default => punct("default"),
        T::While => punct("while"),
        T::Do => punct("do"),
        T::For => punct("for"),
        T::Void => punct("void"),
        T::Struct => punct("struct"),
        T::Assign => punct("="),
        T::AddAssign => punct("+="),
        T::SubAssign => punct("-="),
        T::MulAssign => punct("*="),
        T::DivAssign => punct("/="),
        T::ModAssign => punct("%="),
        T::LeftShiftAssign => punct("<<="),
        T::RightShiftAssign => punct(">>="),
        T::AndAssign => punct("&="),
        T::XorAssign => punct("^="),
        T::OrAssign => punct("|="),
        T::Increment => punct("++"),
        T::Decrement => punct("--"),
        T::LogicalOr => punct("||"),
        T::LogicalAnd => punct("&&"),
        T::LogicalXor => punct("^^"),
        T::LessEqual => punct("<="),
        T::GreaterEqual => punct(">="),
        T::Equal => punct("=="),
        T::NotEqual => punct("!="),
        T::LeftShift => punct("<<"),
        T::RightShift => punct(">>"),
        T::LeftBrace => punct("{"),
        T::RightBrace => punct("}"),
        T::LeftParen => punct("("),
        T::RightParen => punct(")"),
        T::LeftBracket => punct("["),
        T::RightBracket => punct("]"),
        T::LeftAngle => punct("<"),
        T::RightAngle => punct(">"),
        T::Comma => punct(","),
        T::Semicolon => punct(";"),
        T::Colon => punct(":"),
        T::Dot => punct("."),
        T::Bang => punct("!"),
        T::Dash => punct("-"),
        T::Tilde => punct("~"),
        T::Plus => punct("+"),
        T::Star => punct("*"),
        T::Slash => punct("/"),
        T::Percent => punct("%"),
        T::VerticalBar => punct("|"),
        T::Caret => punct("^"),
        T::Ampersand => punct("&"),
        T::Question => punct("?"),
    }
}

fn expected_one(e: &ExpectedToken) -> String {
    match e {
        ExpectedToken::Token(t) => token(t),
        ExpectedToken::TypeName => "a type".into(),
        ExpectedToken::Identifier => "a name".into(),
        ExpectedToken::IntLiteral => "an integer".into(),
        ExpectedToken::FloatLiteral => "a floating-point number".into(),
        ExpectedToken::BoolLiteral => "`true` or `false`".into(),
        ExpectedToken::Eof => "the end of the file".into(),
    }
}

/// `a`, `a or b`, `a, b or c`; long lists are cut (naga lists every token a statement may
/// start with).
fn expected_list(list: &[ExpectedToken]) -> String {
    let mut words: Vec<String> = Vec::new();
    for e in list {
        let w = expected_one(e);
        if !words.contains(&w) {
            words.push(w);
        }
    }
    const MAX: usize = 6;
    let more = words.len() > MAX;
    words.truncate(MAX);
    match words.as_slice() {
        [] => "something else".into(),
        [one] => one.clone(),
        [init @ .., last] if !more => format!("{} or {last}", init.join(", ")),
        all => format!("{} or something else", all.join(", ")),
    }
}

/// The GLSL preprocessor's errors (pp-rs), in the words of the GLSL spec's chapter 3.
pub(crate) fn preprocessor(e: &PreprocessorError) -> String {
    use PreprocessorError as P;
    let s = match e {
        P::IntegerOverflow => "this integer does not fit in 32 bits",
        P::FloatParsingError => "this is not a valid floating-point number",
        P::UnexpectedCharacter => "this character cannot appear in GLSL source",
        P::UnexpectedToken(_) => "unexpected token in a preprocessor directive",
        P::UnexpectedHash => "a `#` outside a preprocessor directive",
        P::UnexpectedNewLine => "the directive ends before it is complete",
        P::UnexpectedEndOfInput => "the file ends in the middle of a preprocessor directive",
        P::TooFewDefineArguments => "the macro is called with too few arguments",
        P::TooManyDefineArguments => "the macro is called with too many arguments",
        P::ErrorDirective => "`#error` directive",
        P::DuplicateParameter => "a macro parameter is named twice",
        P::UnknownDirective => "unknown preprocessor directive",
        P::DefineRedefined => "the macro is already defined, with another body",
        P::ElifOutsideOfBlock => "`#elif` without an `#if`",
        P::ElseOutsideOfBlock => "`#else` without an `#if`",
        P::EndifOutsideOfBlock => "`#endif` without an `#if`",
        P::ElifAfterElse => "`#elif` after `#else`",
        P::MoreThanOneElse => "a second `#else` for one `#if`",
        P::UnfinishedBlock => "an `#if` without its `#endif`",
        P::LineOverflow => "the `#line` number is too large",
        P::NotSupported16BitLiteral => "16-bit literals are not supported",
        P::NotSupported64BitLiteral => "64-bit literals are not supported",
        P::MacroNotDefined => "the macro is not defined",
        P::RecursionLimitReached => "macros expand into each other too deeply",
        P::DivisionByZero => "division by zero in an `#if` expression",
        P::RemainderByZero => "remainder by zero in an `#if` expression",
    };
    format!("preprocessor: {s}")
}

/// naga's semantic messages, some of which print IR values with `{:?}`.
fn semantic(m: &str) -> String {
    if m.contains("cannot be in the left hand side") {
        return "this expression cannot be assigned to (it is not a variable, a member or an element)".into();
    }
    if let Some(rest) = m.strip_prefix("Can't resolve type:") {
        let _ = rest;
        return "cannot work out the type of this expression".into();
    }
    if let Some(rest) = m.strip_prefix("Cannot apply operator ") {
        // `Cannot apply operator Negate to type Scalar { kind: Bool, width: 1 }`
        if let Some((op, ty)) = rest.split_once(" to type ") {
            return format!(
                "cannot apply `{}` to a value of type `{}`",
                operator(op),
                scalar(ty).unwrap_or("this type")
            );
        }
    }
    strip_debug(m)
}

fn operator(op: &str) -> &str {
    match op {
        "Negate" => "-",
        "LogicalNot" => "!",
        "BitwiseNot" => "~",
        "Add" => "+",
        "Subtract" => "-",
        "Multiply" => "*",
        "Divide" => "/",
        "Modulo" => "%",
        _ => op,
    }
}

fn scalar(debug: &str) -> Option<&'static str> {
    let kind = debug.split("kind: ").nth(1)?.split([',', ' ']).next()?;
    let width = debug
        .split("width: ")
        .nth(1)?
        .split([',', ' ', '}'])
        .next()?;
    Some(match (kind, width) {
        ("Float", "4") => "float",
        ("Float", "8") => "double",
        ("Float", "2") => "float16_t",
        ("Sint", _) => "int",
        ("Uint", _) => "uint",
        ("Bool", _) => "bool",
        _ => return None,
    })
}

/// Cuts Rust debug structures (`Name { a: b, .. }`, `Name(Name { .. })`) out of a message,
/// keeping the words around them.
pub(crate) fn strip_debug(m: &str) -> String {
    let b = m.as_bytes();
    let mut out = String::with_capacity(m.len());
    let mut i = 0;
    while i < b.len() {
        // A CamelCase word followed by ` {` or `(` whose contents hold `: ` or another CamelCase
        // structure is debug text.
        if b[i].is_ascii_uppercase() && (i == 0 || !b[i - 1].is_ascii_alphanumeric()) {
            let word_end = (i..b.len())
                .find(|&j| !b[j].is_ascii_alphanumeric() && b[j] != b'_')
                .unwrap_or(b.len());
            let open = if m[word_end..].starts_with(" {") {
                Some(word_end + 1)
            } else if m[word_end..].starts_with('(') {
                Some(word_end)
            } else {
                None
            };
            if let Some(open) = open {
                if let Some(close) = matching(b, open) {
                    let inner = &m[open + 1..close];
                    if inner.contains(": ") || inner.contains(" {") || inner.contains('(') {
                        out.push('…');
                        i = close + 1;
                        continue;
                    }
                }
            }
        }
        let ch = m[i..].chars().next().unwrap_or(' ');
        out.push(ch);
        i += ch.len_utf8();
    }
    out
}

fn matching(b: &[u8], open: usize) -> Option<usize> {
    let mut depth = 0i32;
    for (j, &c) in b.iter().enumerate().skip(open) {
        match c {
            b'{' | b'(' | b'[' => depth += 1,
            b'}' | b')' | b']' => {
                depth -= 1;
                if depth == 0 {
                    return Some(j);
                }
            }
            _ => {}
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn debug_structures_are_cut_from_messages() {
        assert_eq!(
            strip_debug("Expected Semicolon, found TypeName(Type { name: None, inner: Vector { size: Tri, scalar: Scalar { kind: Float, width: 4 } } })"),
            "Expected Semicolon, found …"
        );
        assert_eq!(
            strip_debug("a plain (message) here"),
            "a plain (message) here"
        );
        assert_eq!(
            strip_debug("Bad swizzle size for \"x\""),
            "Bad swizzle size for \"x\""
        );
    }

    #[test]
    fn tokens_are_said_as_written() {
        let k = ErrorKind::InvalidToken(
            TokenValue::TypeName(naga::Type {
                name: None,
                inner: naga::TypeInner::Scalar(naga::Scalar::F32),
            }),
            vec![TokenValue::Semicolon.into(), TokenValue::Comma.into()],
        );
        assert_eq!(
            glsl_message(&k, Some("float")),
            "expected `;` or `,`, found `float`"
        );
        assert_eq!(
            glsl_message(&k, None),
            "expected `;` or `,`, found a type name"
        );
        let m = semantic("Cannot apply operator Negate to type Scalar { kind: Bool, width: 1 }");
        assert_eq!(m, "cannot apply `-` to a value of type `bool`");
        assert_eq!(
            glsl_message(
                &ErrorKind::PreprocessorError(PreprocessorError::IntegerOverflow),
                None
            ),
            "preprocessor: this integer does not fit in 32 bits"
        );
    }
}
