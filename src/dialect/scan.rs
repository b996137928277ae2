//! A small lexer and global-scope scanner for GLSL: just enough structure to find the
//! `#version` line and the global declarations the GL 3.3 dialect rewrites (loose uniforms,
//! uniform blocks, `in`/`out` variables, struct types). Function bodies are skipped whole.
//! Expressions are never interpreted: naga parses the result.

use std::ops::Range;

use super::Storage;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum TokKind {
    Ident,
    Number,
    Punct(u8),
    /// A whole preprocessor line (`#...` up to the end of the line, continuations included).
    Directive,
}

#[derive(Debug, Clone)]
pub(crate) struct Token {
    pub kind: TokKind,
    pub range: Range<usize>,
}

/// Whose lexical rules [`lex_as`] follows where GLSL and WGSL differ.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Syntax {
    /// `#` lines are directives, block comments do not nest, a non-ASCII char is a `?` token.
    Glsl,
    /// No directives, block comments nest, a non-ASCII char is skipped.
    Wgsl,
}

/// GLSL tokens ([`lex_as`] with [`Syntax::Glsl`]).
pub(crate) fn lex(text: &str) -> Vec<Token> {
    lex_as(text, Syntax::Glsl)
}

/// Tokens of `text`, comments skipped; every range lies on char boundaries of `text`.
pub(crate) fn lex_as(text: &str, syntax: Syntax) -> Vec<Token> {
    let b = text.as_bytes();
    let mut toks = Vec::new();
    // A UTF-8 byte-order mark is not part of the text (the dialect warns about it).
    let mut i = if text.starts_with('\u{FEFF}') { 3 } else { 0 };
    let mut line_start = true;
    while i < b.len() {
        let c = b[i];
        if c == b'\n' {
            line_start = true;
            i += 1;
            continue;
        }
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if c == b'/' && b.get(i + 1) == Some(&b'*') && syntax == Syntax::Wgsl {
            // WGSL's block comments nest.
            let mut depth = 0usize;
            while i < b.len() {
                if b[i..].starts_with(b"/*") {
                    depth += 1;
                    i += 2;
                } else if b[i..].starts_with(b"*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            continue;
        }
        if c == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i < b.len() && !(b[i] == b'*' && b.get(i + 1) == Some(&b'/')) {
                i += 1;
            }
            i = (i + 2).min(b.len());
            continue;
        }
        if c == b'#' && line_start && syntax == Syntax::Glsl {
            let start = i;
            while i < b.len() && b[i] != b'\n' {
                if b[i] == b'\\' && b.get(i + 1) == Some(&b'\n') {
                    i += 1;
                }
                i += 1;
            }
            toks.push(Token {
                kind: TokKind::Directive,
                range: start..i,
            });
            continue;
        }
        line_start = false;
        let start = i;
        if c.is_ascii_alphabetic() || c == b'_' {
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            toks.push(Token {
                kind: TokKind::Ident,
                range: start..i,
            });
        } else if c.is_ascii_digit()
            || (syntax == Syntax::Glsl && c == b'.' && b.get(i + 1).is_some_and(u8::is_ascii_digit))
        {
            // In WGSL an `e` in a hex literal is a digit, not an exponent.
            let hex =
                syntax == Syntax::Wgsl && (b[i..].starts_with(b"0x") || b[i..].starts_with(b"0X"));
            while i < b.len() {
                let d = b[i];
                let exponent_sign =
                    (d == b'+' || d == b'-') && !hex && matches!(b[i - 1], b'e' | b'E');
                if d.is_ascii_alphanumeric() || d == b'.' || d == b'_' || exponent_sign {
                    i += 1;
                } else {
                    break;
                }
            }
            toks.push(Token {
                kind: TokKind::Number,
                range: start..i,
            });
        } else {
            // Multi-byte UTF-8 characters are one opaque token (WGSL: skipped whole; naga says
            // what it thinks of them).
            let len = text[i..].chars().next().map_or(1, char::len_utf8);
            i += len;
            if len > 1 && syntax == Syntax::Wgsl {
                continue;
            }
            toks.push(Token {
                kind: TokKind::Punct(if len == 1 { c } else { b'?' }),
                range: start..i,
            });
        }
    }
    toks
}

/// One declared name in a declaration (`Ka`, `lights[4]`).
#[derive(Debug, Clone)]
pub(crate) struct Declarator {
    pub name: String,
    pub name_range: Range<usize>,
    /// From the name to the end of its array suffix (initializer excluded).
    pub range: Range<usize>,
    /// Text of the array suffix after the name (`[4]`), empty if none.
    pub array: String,
    pub init: Option<Range<usize>>,
}

/// A global declaration the dialect cares about.
#[derive(Debug, Clone)]
pub(crate) enum Decl {
    /// `uniform vec3 Ka, Kd;` and `in vec3 N;`: variables outside any block.
    Var {
        storage: Storage,
        /// Whole statement, `;` included.
        stmt: Range<usize>,
        /// Qualifiers and type: from the start to the end of the type (array suffix included).
        head: Range<usize>,
        /// The type's tokens only (`vec3`, `Light`, `vec3[2]`).
        ty: Range<usize>,
        ty_name: String,
        layout_idents: Vec<String>,
        declarators: Vec<Declarator>,
        /// `attribute` or `varying` where the storage word is one of those (deprecated since
        /// GLSL 1.30; `varying` reads as `out` here, which a fragment shader's caller corrects).
        legacy: Option<Range<usize>>,
    },
    /// `uniform Name { ... } inst;`, and the interface blocks `out Name { ... } inst;`.
    Block {
        storage: Storage,
        stmt: Range<usize>,
        name: String,
        name_range: Range<usize>,
        layout_idents: Vec<String>,
        /// The instance name after the closing brace, if any (`inst`, without its array suffix).
        instance: Option<String>,
        /// The instance's array suffix (`[2]`), empty if none.
        instance_array: String,
        members: Vec<Member>,
    },
    /// `struct Name { ... };`
    Struct {
        name: String,
        stmt: Range<usize>,
        members: Vec<Member>,
    },
}

/// One declared member of a block or struct (`vec3 a[2]` in `{ vec3 a[2], b; }` is one member,
/// `b` another).
#[derive(Debug, Clone)]
pub(crate) struct Member {
    pub ty_name: String,
    /// Array suffixes of the type and of the declarator together (`[2]`), empty if none.
    pub array: String,
    pub name: String,
    pub name_range: Range<usize>,
}

/// The `#version` directive.
#[derive(Debug, Clone)]
pub(crate) struct Version {
    pub number: u16,
    pub number_range: Range<usize>,
    pub profile: Option<String>,
    pub line: Range<usize>,
}

#[derive(Debug, Clone, Default)]
pub(crate) struct Scan {
    pub version: Option<Version>,
    pub decls: Vec<Decl>,
}

const QUALIFIERS: &[&str] = &[
    "uniform",
    "in",
    "out",
    "inout",
    "buffer",
    "attribute",
    "varying",
    "const",
    "shared",
    "flat",
    "smooth",
    "noperspective",
    "centroid",
    "sample",
    "patch",
    "invariant",
    "precise",
    "highp",
    "mediump",
    "lowp",
    "coherent",
    "volatile",
    "restrict",
    "readonly",
    "writeonly",
];

fn text_of<'a>(text: &'a str, t: &Token) -> &'a str {
    &text[t.range.clone()]
}

/// Finds the index of the token closing the bracket opened at `open`.
fn matching(text: &str, toks: &[Token], open: usize) -> usize {
    let (o, c) = match toks[open].kind {
        TokKind::Punct(b'(') => (b'(', b')'),
        TokKind::Punct(b'[') => (b'[', b']'),
        _ => (b'{', b'}'),
    };
    let _ = text;
    let mut depth = 0usize;
    for (j, t) in toks.iter().enumerate().skip(open) {
        match t.kind {
            TokKind::Punct(x) if x == o => depth += 1,
            TokKind::Punct(x) if x == c => {
                depth -= 1;
                if depth == 0 {
                    return j;
                }
            }
            _ => {}
        }
    }
    toks.len().saturating_sub(1)
}

#[cfg(test)]
fn scan(text: &str) -> Scan {
    scan_tokens(text, &lex(text))
}

/// The declarations the dialect cares about, from `text` already lexed (`toks` is [`lex`] of
/// `text`, which the dialect's passes share).
pub(crate) fn scan_tokens(text: &str, toks: &[Token]) -> Scan {
    let mut out = Scan::default();
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        if t.kind == TokKind::Directive {
            if out.version.is_none() {
                out.version = parse_version(text, t);
            }
            i += 1;
            continue;
        }
        // Collect one global statement: up to `;` at depth 0, or a `{...}` group.
        let start = i;
        let mut j = i;
        let mut end_kind = None;
        while j < toks.len() {
            match toks[j].kind {
                TokKind::Punct(b'(') | TokKind::Punct(b'[') => j = matching(text, toks, j),
                TokKind::Punct(b';') => {
                    end_kind = Some(b';');
                    break;
                }
                TokKind::Punct(b'{') => {
                    end_kind = Some(b'{');
                    break;
                }
                TokKind::Directive => break,
                _ => {}
            }
            j += 1;
        }
        match end_kind {
            Some(b';') => {
                if let Some(d) = classify_var(text, &toks[start..j], toks[j].range.end) {
                    out.decls.push(d);
                }
                i = j + 1;
            }
            Some(_) => {
                let close = matching(text, toks, j);
                let is_function = j > start && matches!(toks[j - 1].kind, TokKind::Punct(b')'));
                if is_function {
                    i = close + 1;
                    continue;
                }
                // struct or block: runs on to the `;` after the closing brace.
                let mut k = close + 1;
                while k < toks.len()
                    && !matches!(toks[k].kind, TokKind::Punct(b';') | TokKind::Directive)
                {
                    k += 1;
                }
                let stmt_end = if k < toks.len() && toks[k].kind == TokKind::Punct(b';') {
                    toks[k].range.end
                } else {
                    toks[close].range.end
                };
                let stmt = toks[start].range.start..stmt_end;
                let body = &toks[(j + 1).min(close)..close];
                let tail = &toks[(close + 1).min(k)..k];
                if let Some(d) = classify_braced(text, &toks[start..j], body, tail, stmt) {
                    out.decls.push(d);
                }
                i = if k < toks.len() && toks[k].kind == TokKind::Punct(b';') {
                    k + 1
                } else {
                    close + 1
                };
            }
            None => i = j.max(i + 1),
        }
    }
    out
}

fn parse_version(text: &str, t: &Token) -> Option<Version> {
    let line = &text[t.range.clone()];
    let rest = line.strip_prefix('#')?.trim_start();
    let rest = rest.strip_prefix("version")?;
    let after = rest.trim_start();
    let num_start = t.range.end - rest.len() + (rest.len() - after.len());
    let digits: String = after.chars().take_while(char::is_ascii_digit).collect();
    let number = digits.parse().ok()?;
    let profile = after[digits.len()..]
        .split_whitespace()
        .next()
        .filter(|p| !p.starts_with("//"))
        .map(str::to_string);
    Some(Version {
        number,
        number_range: num_start..num_start + digits.len(),
        profile,
        line: t.range.clone(),
    })
}

struct Quals {
    storage: Storage,
    layout_idents: Vec<String>,
    /// The pre-1.30 storage word (`attribute`, `varying`), if that is how storage was written.
    legacy: Option<Range<usize>>,
    /// Index of the first token after the qualifiers.
    next: usize,
}

fn qualifiers(text: &str, toks: &[Token]) -> Quals {
    let mut q = Quals {
        storage: Storage::Other,
        layout_idents: Vec::new(),
        legacy: None,
        next: 0,
    };
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        if t.kind != TokKind::Ident {
            break;
        }
        let word = text_of(text, t);
        if word == "layout"
            && toks
                .get(i + 1)
                .is_some_and(|t| t.kind == TokKind::Punct(b'('))
        {
            let close = matching(text, toks, i + 1);
            // An unclosed `layout(` (the file ends inside it) matches its own last token.
            for t in toks.get(i + 2..close).unwrap_or(&[]) {
                if t.kind == TokKind::Ident {
                    q.layout_idents.push(text_of(text, t).to_string());
                }
            }
            i = close + 1;
            continue;
        }
        if !QUALIFIERS.contains(&word) {
            break;
        }
        match word {
            "uniform" => q.storage = Storage::Uniform,
            "in" | "attribute" => q.storage = Storage::In,
            "out" | "varying" => q.storage = Storage::Out,
            "buffer" => q.storage = Storage::Buffer,
            _ => {}
        }
        if matches!(word, "attribute" | "varying") {
            q.legacy = Some(t.range.clone());
        }
        i += 1;
    }
    q.next = i;
    q
}

/// A declaration's parts, whatever its storage.
struct Parsed {
    quals: Quals,
    ty: Range<usize>,
    ty_name: String,
    /// The type's own array suffix (`[2]` in `vec3[2] a`).
    ty_array: String,
    declarators: Vec<Declarator>,
}

fn parse_decl(text: &str, toks: &[Token]) -> Option<Parsed> {
    if toks.is_empty() {
        return None;
    }
    let q = qualifiers(text, toks);
    let ty_tok = toks.get(q.next)?;
    if ty_tok.kind != TokKind::Ident {
        return None;
    }
    let ty_name = text_of(text, ty_tok).to_string();
    let mut k = q.next + 1;
    while toks.get(k).is_some_and(|t| t.kind == TokKind::Punct(b'[')) {
        k = matching(text, toks, k) + 1;
    }
    let ty = ty_tok.range.start..toks[k - 1].range.end;
    let ty_array = text[ty_tok.range.end..ty.end].to_string();
    let mut declarators = Vec::new();
    while k < toks.len() {
        let name_tok = &toks[k];
        if name_tok.kind != TokKind::Ident {
            return None;
        }
        let mut m = k + 1;
        while toks.get(m).is_some_and(|t| t.kind == TokKind::Punct(b'[')) {
            m = matching(text, toks, m) + 1;
        }
        let range = name_tok.range.start..toks[m - 1].range.end;
        let array = text[name_tok.range.end..range.end].to_string();
        let mut init = None;
        if toks.get(m).is_some_and(|t| t.kind == TokKind::Punct(b'=')) {
            let init_start = m + 1;
            let mut e = init_start;
            while e < toks.len() && toks[e].kind != TokKind::Punct(b',') {
                if matches!(
                    toks[e].kind,
                    TokKind::Punct(b'(') | TokKind::Punct(b'[') | TokKind::Punct(b'{')
                ) {
                    e = matching(text, toks, e);
                }
                e += 1;
            }
            if init_start < e {
                init = Some(toks[init_start].range.start..toks[e - 1].range.end);
            }
            m = e;
        }
        declarators.push(Declarator {
            name: text_of(text, name_tok).to_string(),
            name_range: name_tok.range.clone(),
            range,
            array,
            init,
        });
        if toks.get(m).is_some_and(|t| t.kind == TokKind::Punct(b',')) {
            k = m + 1;
        } else {
            break;
        }
    }
    if declarators.is_empty() {
        return None;
    }
    Some(Parsed {
        quals: q,
        ty,
        ty_name,
        ty_array,
        declarators,
    })
}

fn classify_var(text: &str, toks: &[Token], stmt_end: usize) -> Option<Decl> {
    let p = parse_decl(text, toks)?;
    if p.quals.storage == Storage::Other {
        return None;
    }
    Some(Decl::Var {
        storage: p.quals.storage,
        stmt: toks[0].range.start..stmt_end,
        head: toks[0].range.start..p.ty.end,
        ty: p.ty,
        ty_name: p.ty_name,
        layout_idents: p.quals.layout_idents,
        declarators: p.declarators,
        legacy: p.quals.legacy,
    })
}

/// The members declared between a block's or struct's braces.
fn members(text: &str, body: &[Token]) -> Vec<Member> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < body.len() {
        let mut j = i;
        while j < body.len() && body[j].kind != TokKind::Punct(b';') {
            if matches!(body[j].kind, TokKind::Punct(b'(' | b'[' | b'{')) {
                j = matching(text, body, j);
            }
            j += 1;
        }
        if let Some(p) = parse_decl(text, &body[i..j.min(body.len())]) {
            for d in p.declarators {
                out.push(Member {
                    ty_name: p.ty_name.clone(),
                    array: format!("{}{}", p.ty_array, d.array),
                    name: d.name,
                    name_range: d.name_range,
                });
            }
        }
        i = j + 1;
    }
    out
}

fn classify_braced(
    text: &str,
    toks: &[Token],
    body: &[Token],
    tail: &[Token],
    stmt: Range<usize>,
) -> Option<Decl> {
    let q = qualifiers(text, toks);
    let first = toks.get(q.next)?;
    if text_of(text, first) == "struct" {
        let name = toks.get(q.next + 1).map(|t| text_of(text, t).to_string())?;
        return Some(Decl::Struct {
            name,
            stmt,
            members: members(text, body),
        });
    }
    if q.storage == Storage::Other || first.kind != TokKind::Ident {
        return None;
    }
    let instance = tail
        .first()
        .filter(|t| t.kind == TokKind::Ident)
        .map(|t| text_of(text, t).to_string());
    let instance_array = match (tail.first(), tail.get(1), tail.last()) {
        (Some(_), Some(open), Some(last))
            if instance.is_some() && open.kind == TokKind::Punct(b'[') =>
        {
            text[open.range.start..last.range.end].to_string()
        }
        _ => String::new(),
    };
    Some(Decl::Block {
        storage: q.storage,
        stmt,
        name: text_of(text, first).to_string(),
        name_range: first.range.clone(),
        layout_idents: q.layout_idents,
        instance,
        instance_array,
        members: members(text, body),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_course_declarations() {
        let src = "#version 330 core // c\nlayout (location = 0) in vec3 Position;\nuniform mat4 MVP;\n\
                   uniform vec3 Ka, Kd;\nout vec3 c;\nstruct L { vec3 p; };\nuniform B { vec3 x; } b;\n\
                   vec3 f(vec3 a) { return a; }\nvoid main() { c = Ka; }\n";
        let s = scan(src);
        let v = s.version.unwrap();
        assert_eq!(v.number, 330);
        assert_eq!(&src[v.number_range], "330");
        assert_eq!(v.profile.as_deref(), Some("core"));
        let names: Vec<String> = s
            .decls
            .iter()
            .map(|d| match d {
                Decl::Var {
                    declarators,
                    storage,
                    ..
                } => format!(
                    "{storage:?}:{}",
                    declarators
                        .iter()
                        .map(|d| d.name.as_str())
                        .collect::<Vec<_>>()
                        .join(",")
                ),
                Decl::Block { name, .. } => format!("block:{name}"),
                Decl::Struct { name, .. } => format!("struct:{name}"),
            })
            .collect();
        assert_eq!(
            names,
            [
                "In:Position",
                "Uniform:MVP",
                "Uniform:Ka,Kd",
                "Out:c",
                "struct:L",
                "block:B"
            ]
        );
    }

    #[test]
    fn initializers_and_arrays() {
        let s = scan("uniform float w[2] = float[2](1.0, 2.0), k = 3.0;");
        let Decl::Var { declarators, .. } = &s.decls[0] else {
            panic!()
        };
        assert_eq!(declarators[0].array, "[2]");
        assert!(declarators[0].init.is_some());
        assert_eq!(declarators[1].name, "k");
    }
}
