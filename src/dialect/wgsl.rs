//! Pre-2022 WGSL, read as current WGSL: the spellings of 2021's wgpu examples rewritten, with a
//! [`SpanMap`] back to the user's bytes.
//!
//! In: a WGSL file naga refused. Out, when the file has old syntax: an [`Upgraded`] text that
//! naga reads, a `wgsl-old-syntax` warning at the first old spelling (naming it and showing the
//! current one), and the `[[stride(N)]]` attributes that were dropped, so [`stride_checks`] can
//! compare each with the stride current WGSL computes. Rewrites:
//! - an attribute list `[[a(x), b(y)]]` becomes `@a(x) @b(y)`; `stage(vertex)`,
//!   `stage(fragment)` and `stage(compute)` become `@vertex`, `@fragment`, `@compute`;
//! - `[[block]]` and `[[stride(N)]]` are dropped (a struct in a `var<uniform>`/`var<storage>` is
//!   the block; WGSL computes array strides);
//! - `;` between struct members becomes `,` (and the `;` after a struct's `}` goes);
//! - a module-scope `let` becomes `const`.
//!
//! Anything else of that time (`[[access(read)]]`, `elseif`, renamed built-ins) is left as it
//! is, so naga's own error names it (an unknown attribute keeps its name: `@access(read)`).
//! Comments are copied, so `transpile --to wgsl` can write the rewritten file itself.

use std::ops::Range;

use super::scan::{lex_as, Syntax, TokKind as Kind, Token as Tok};
use super::{apply, Edit, Piece, SpanMap};
use crate::diagnostics::{Diagnostic, FileId, SourceDb, Span};

/// The code of the warning an old-syntax file gets.
pub(crate) const OLD_SYNTAX: &str = "wgsl-old-syntax";
/// The code of the warning a dropped `[[stride(N)]]` gets when current WGSL's stride differs.
pub(crate) const STRIDE: &str = "wgsl-stride";

/// One attribute of an old list: `group(0)`, `block`.
#[derive(Debug, Clone)]
struct Attr {
    name: String,
    /// `group(0)`, name to closing parenthesis.
    full: Range<usize>,
    /// Inside the parentheses.
    args: Option<Range<usize>>,
}

/// An old attribute list `[[...]]`.
#[derive(Debug, Clone)]
struct List {
    /// From the first `[` to the last `]`.
    range: Range<usize>,
    attrs: Vec<Attr>,
    /// Index of the token after the list.
    next: usize,
}

fn punct(t: Option<&Tok>, c: u8) -> bool {
    t.is_some_and(|t| t.kind == Kind::Punct(c))
}

/// The old attribute list starting at token `i` (a `[` followed by `[` and a name), if any.
fn list_at(text: &str, toks: &[Tok], i: usize) -> Option<List> {
    if !punct(toks.get(i), b'[') || !punct(toks.get(i + 1), b'[') {
        return None;
    }
    let mut j = i + 2;
    let mut attrs = Vec::new();
    loop {
        let name = toks.get(j).filter(|t| t.kind == Kind::Ident)?;
        j += 1;
        let mut attr = Attr {
            name: text[name.range.clone()].to_string(),
            full: name.range.clone(),
            args: None,
        };
        if punct(toks.get(j), b'(') {
            let open = j;
            let mut depth = 0usize;
            loop {
                let t = toks.get(j)?;
                match t.kind {
                    Kind::Punct(b'(') => depth += 1,
                    Kind::Punct(b')') => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    Kind::Punct(b'[' | b']' | b'{' | b'}' | b';') => return None,
                    _ => {}
                }
                j += 1;
            }
            attr.args = Some(toks[open].range.end..toks[j].range.start);
            attr.full = name.range.start..toks[j].range.end;
            j += 1;
        }
        attrs.push(attr);
        if punct(toks.get(j), b',') {
            j += 1;
            continue;
        }
        if punct(toks.get(j), b']') && punct(toks.get(j + 1), b']') {
            return Some(List {
                range: toks[i].range.start..toks[j + 1].range.end,
                attrs,
                next: j + 2,
            });
        }
        return None;
    }
}

/// What a dropped `[[stride(N)]]` was on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StrideOwner {
    /// A member of a struct: the struct's and the member's names.
    Member { ty: String, member: String },
    /// A module-scope variable.
    Global(String),
}

/// A dropped `[[stride(N)]]`.
#[derive(Debug, Clone)]
pub struct Stride {
    pub bytes: u32,
    /// The attribute list in the user's file.
    pub span: Span,
    pub owner: StrideOwner,
}

/// A pre-2022 file rewritten as current WGSL.
#[derive(Debug, Clone)]
pub struct Upgraded {
    /// The text naga reads.
    pub text: String,
    pub map: SpanMap,
    /// The `wgsl-old-syntax` warning.
    pub diagnostic: Diagnostic,
    pub strides: Vec<Stride>,
    /// The old attribute lists, in the user's file.
    pub lists: Vec<Span>,
}

/// One old spelling found, for the warning.
#[derive(Debug, Clone)]
struct Old {
    range: Range<usize>,
    /// The message naming it and its current spelling.
    message: String,
    /// How the warning's count names this kind: one, several.
    kind: (&'static str, &'static str),
    /// For an attribute list that stays (not only dropped): its current spelling.
    now: Option<String>,
}

const LIST: (&str, &str) = ("attribute list", "attribute lists");

/// How current WGSL writes an attribute list (empty: the list goes).
fn current(text: &str, list: &List) -> String {
    let mut words = Vec::new();
    for a in &list.attrs {
        let args = a.args.clone().map(|r| text[r].trim().to_string());
        match (a.name.as_str(), args.as_deref()) {
            ("block" | "stride", _) => {}
            ("stage", Some(s)) => words.push(format!("@{s}")),
            _ => words.push(format!("@{}", &text[a.full.clone()])),
        }
    }
    words.join(" ")
}

/// The name before the `:` that precedes token `i` (`data: [[stride(4)]] array<u32>`).
fn owner_name<'t>(text: &'t str, toks: &[Tok], i: usize) -> Option<&'t str> {
    let colon = i.checked_sub(1)?;
    let name = i.checked_sub(2)?;
    (punct(toks.get(colon), b':') && toks[name].kind == Kind::Ident)
        .then(|| &text[toks[name].range.clone()])
}

/// What the warning says of one old attribute list: its current spelling, or why it goes.
fn list_message(old: &str, now: &str, list: &List) -> String {
    if !now.is_empty() {
        return format!("`{old}` is pre-2022 WGSL attribute syntax: write `{now}`");
    }
    let why = if list.attrs.iter().any(|a| a.name == "stride") {
        "current WGSL has no `stride` attribute (it computes each array's stride)"
    } else {
        "current WGSL has no `block` attribute (a struct used by a `var<uniform>` or `var<storage>` is the block)"
    };
    format!("`{old}` is pre-2022 WGSL attribute syntax: {why}, so delete it")
}

/// Rewrites `file` when it has old syntax; `None` when it has none. The warning is at the first
/// attribute list (or, in a file without one, the first other old spelling).
pub(crate) fn upgrade(db: &SourceDb, file: FileId) -> Option<Upgraded> {
    let text = db.text(file);
    let toks = lex_as(text, Syntax::Wgsl);
    let mut edits = Vec::new();
    let mut olds: Vec<Old> = Vec::new();
    let mut strides = Vec::new();
    // The innermost struct body we are in: (struct name, brace depth inside it).
    let mut structs: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        if let Some(list) = list_at(text, &toks, i) {
            let now = current(text, &list);
            let old = &text[list.range.clone()];
            let message = list_message(old, &now, &list);
            olds.push(Old {
                range: list.range.clone(),
                message,
                kind: LIST,
                now: (!now.is_empty()).then_some(now),
            });
            // The pieces: `@` before each kept attribute, its text copied from the file.
            let mut pieces = Vec::new();
            for a in &list.attrs {
                let copied = match (a.name.as_str(), &a.args) {
                    ("block", _) => continue,
                    ("stride", args) => {
                        let bytes = args.as_ref().and_then(|r| {
                            text[r.clone()].trim().trim_end_matches('u').parse().ok()
                        });
                        let owner = owner_name(text, &toks, i).map(|n| match structs.last() {
                            Some((ty, d)) if *d == depth => StrideOwner::Member {
                                ty: ty.clone(),
                                member: n.to_string(),
                            },
                            _ => StrideOwner::Global(n.to_string()),
                        });
                        if let (Some(bytes), Some(owner)) = (bytes, owner) {
                            strides.push(Stride {
                                bytes,
                                span: Span::new(file, list.range.clone()),
                                owner,
                            });
                        }
                        continue;
                    }
                    ("stage", Some(args)) => {
                        let s = text[args.clone()].trim();
                        let at = args.start + text[args.clone()].find(s).unwrap_or(0);
                        at..at + s.len()
                    }
                    _ => a.full.clone(),
                };
                if !pieces.is_empty() {
                    pieces.push(Piece::Synth(" ".into()));
                }
                pieces.push(Piece::SynthAt("@".into(), file, copied.start));
                pieces.push(Piece::Copy(file, copied));
            }
            // A list that goes takes the blanks after it along (`[[block]]\nstruct` is `struct`).
            let end = if pieces.is_empty() {
                toks.get(list.next).map_or(text.len(), |t| t.range.start)
            } else {
                list.range.end
            };
            edits.push(Edit {
                range: list.range.start..end,
                anchor: list.range.start,
                pieces,
            });
            i = list.next;
            continue;
        }
        match t.kind {
            Kind::Punct(b'{') => {
                depth += 1;
                let named_struct = i >= 2
                    && toks[i - 1].kind == Kind::Ident
                    && toks[i - 2].kind == Kind::Ident
                    && &text[toks[i - 2].range.clone()] == "struct";
                if named_struct {
                    structs.push((text[toks[i - 1].range.clone()].to_string(), depth));
                }
            }
            Kind::Punct(b'}') => {
                if structs.last().is_some_and(|(_, d)| *d == depth) {
                    structs.pop();
                    // `};` was the old end of a struct; the `;` is an empty declaration now.
                    if let Some(semi) = toks.get(i + 1).filter(|t| t.kind == Kind::Punct(b';')) {
                        edits.push(Edit {
                            range: semi.range.clone(),
                            anchor: semi.range.start,
                            pieces: Vec::new(),
                        });
                        i += 1;
                    }
                }
                depth = depth.saturating_sub(1);
            }
            Kind::Punct(b';') if structs.last().is_some_and(|(_, d)| *d == depth) => {
                olds.push(Old {
                    range: t.range.clone(),
                    message: "`;` after a struct member is pre-2022 WGSL: write `,`".into(),
                    kind: ("`;` after a struct member", "`;`s after struct members"),
                    now: None,
                });
                edits.push(Edit {
                    range: t.range.clone(),
                    anchor: t.range.start,
                    pieces: vec![Piece::Synth(",".into())],
                });
            }
            Kind::Ident if depth == 0 && &text[t.range.clone()] == "let" => {
                olds.push(Old {
                    range: t.range.clone(),
                    message: "a module-scope `let` is pre-2022 WGSL: write `const`".into(),
                    kind: ("module-scope `let`", "module-scope `let`s"),
                    now: None,
                });
                edits.push(Edit {
                    range: t.range.clone(),
                    anchor: t.range.start,
                    pieces: vec![Piece::Synth("const".into())],
                });
            }
            _ => {}
        }
        i += 1;
    }
    let d = warning(file, &olds)?;
    let lists = olds
        .iter()
        .filter(|o| o.kind == LIST)
        .map(|o| Span::new(file, o.range.clone()))
        .collect();
    let (text, map) = apply(db, file, edits);
    Some(Upgraded {
        text,
        map,
        diagnostic: d,
        strides,
        lists,
    })
}

/// The one `wgsl-old-syntax` warning: at the first attribute list (the spelling every such file
/// has), else at the first other old spelling, with a count of what was rewritten.
fn warning(file: FileId, olds: &[Old]) -> Option<Diagnostic> {
    let first = olds.iter().find(|o| o.kind == LIST).or(olds.first())?;
    let mut d = Diagnostic::warning(OLD_SYNTAX, first.message.clone())
        .with_span(Span::new(file, first.range.clone()), "pre-2022 WGSL");
    // Show a list that is spelled anew (not only dropped), when the first one is not.
    if first.now.is_none() {
        if let Some(o) = olds.iter().find(|o| o.now.is_some()) {
            let now = o.now.as_deref().unwrap_or_default();
            d = d.with_label(Span::new(file, o.range.clone()), format!("now `{now}`"));
        }
    }
    let mut counts: Vec<((&str, &str), usize)> = Vec::new();
    for o in olds {
        match counts.iter_mut().find(|(k, _)| *k == o.kind) {
            Some((_, n)) => *n += 1,
            None => counts.push((o.kind, 1)),
        }
    }
    let counted: Vec<String> = counts
        .iter()
        .map(|((one, many), n)| {
            if *n == 1 {
                format!("1 {one}")
            } else {
                format!("{n} {many}")
            }
        })
        .collect();
    d = d
        .with_note(format!(
            "shadecheck read the file as current WGSL (naga reads no other) by rewriting its old spellings: {}",
            counted.join(", ")
        ))
        .with_help(
            "`shadecheck transpile FILE --to wgsl` writes the file in current WGSL, comments kept",
        );
    Some(d)
}

/// Adds to naga's error on the rewritten text what it means when it points into an old attribute
/// list: an attribute of that time the rewrite does not know (`[[access(read)]]`).
pub fn explain(db: &SourceDb, up: &Upgraded, mut d: Diagnostic) -> Diagnostic {
    let Some(p) = &d.primary else { return d };
    let Some(list) = up
        .lists
        .iter()
        .find(|l| l.file == p.file && l.range.start <= p.range.start && p.range.end <= l.range.end)
    else {
        return d;
    };
    let old = &db.text(list.file)[list.range.clone()];
    let read: Vec<String> = old
        .trim_start_matches('[')
        .trim_end_matches(']')
        .split(", ")
        .map(|a| format!("@{}", a.trim()))
        .collect();
    d = d.with_note(format!(
        "`{old}` is pre-2022 WGSL that shadecheck does not rewrite (naga read it as `{}`)",
        read.join(" ")
    ));
    if old.contains("access") {
        d = d.with_help(
            "current WGSL writes the access mode in the variable's address space: `var<storage, read>`, `var<storage, read_write>`",
        );
    }
    d
}

/// Each dropped `[[stride(N)]]` against the stride current WGSL gives the array (`module`, parsed
/// from [`Upgraded::text`]): a `wgsl-stride` warning where they differ, since a host buffer
/// written with the old stride no longer lines up.
pub(crate) fn stride_checks(module: &naga::Module, strides: &[Stride]) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    for s in strides {
        let ty = match &s.owner {
            StrideOwner::Member { ty, member } => module.types.iter().find_map(|(_, t)| {
                let naga::TypeInner::Struct { members, .. } = &t.inner else {
                    return None;
                };
                if t.name.as_deref() != Some(ty.as_str()) {
                    return None;
                }
                members
                    .iter()
                    .find(|m| m.name.as_deref() == Some(member.as_str()))
                    .map(|m| m.ty)
            }),
            StrideOwner::Global(name) => module
                .global_variables
                .iter()
                .find(|(_, g)| g.name.as_deref() == Some(name.as_str()))
                .map(|(_, g)| g.ty),
        };
        let Some(ty) = ty else { continue };
        let naga::TypeInner::Array { base, stride, .. } = module.types[ty].inner else {
            continue;
        };
        if stride == s.bytes {
            continue;
        }
        let what = match &s.owner {
            StrideOwner::Member { ty, member } => format!("`{ty}.{member}`"),
            StrideOwner::Global(name) => format!("`{name}`"),
        };
        let element = crate::ir::type_name(module, base, false);
        let is_struct = matches!(module.types[base].inner, naga::TypeInner::Struct { .. });
        let help = if s.bytes > stride && is_struct {
            format!(
                "to keep {} bytes per element, give the last member of `{element}` a `@size` that makes the struct {} bytes",
                s.bytes, s.bytes
            )
        } else if s.bytes > stride {
            format!(
                "to keep {} bytes per element, use an element type of that size (a `vec4<f32>` for 16, or a struct with `@size({})` on its member)",
                s.bytes, s.bytes
            )
        } else {
            "write the host's buffer with the stride current WGSL computes".to_string()
        };
        diags.push(
            Diagnostic::warning(
                STRIDE,
                format!(
                    "{what} had `[[stride({})]]`, but current WGSL computes a stride of {stride} bytes for `array<{element}>`",
                    s.bytes
                ),
            )
            .with_span(s.span.clone(), format!("{} bytes per element", s.bytes))
            .with_note("current WGSL has no stride attribute: an array's stride is its element's size rounded up to its alignment, so a buffer written with the old stride no longer lines up")
            .with_help(help),
        );
    }
    diags
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn up(src: &str) -> Option<(SourceDb, Upgraded)> {
        let mut db = SourceDb::new();
        let f = db.add(Path::new("old.wgsl"), src.to_string());
        let u = upgrade(&db, f)?;
        Some((db, u))
    }

    #[test]
    fn attribute_lists_become_current_attributes() {
        let (_, u) = up("[[group(0), binding(1)]] var<uniform> u: U;\n").unwrap();
        assert_eq!(u.text, "@group(0) @binding(1) var<uniform> u: U;\n");
        assert_eq!(
            u.diagnostic.message,
            "`[[group(0), binding(1)]]` is pre-2022 WGSL attribute syntax: write `@group(0) @binding(1)`"
        );
        assert_eq!(u.diagnostic.primary.as_ref().unwrap().range, 0..24);
    }

    #[test]
    fn stages_blocks_strides_and_struct_separators() {
        let src = "[[block]]\nstruct S {\n    [[size(16)]] a: f32;\n    b: [[stride(16)]] array<f32, 4>;\n};\n\
                   let K: f32 = 1.0;\n\
                   [[stage(compute), workgroup_size(64, 1)]]\nfn main([[builtin(global_invocation_id)]] id: vec3<u32>) { let x = 1; }\n";
        let (_, u) = up(src).unwrap();
        assert_eq!(
            u.text,
            "struct S {\n    @size(16) a: f32,\n    b: array<f32, 4>,\n}\n\
             const K: f32 = 1.0;\n\
             @compute @workgroup_size(64, 1)\nfn main(@builtin(global_invocation_id) id: vec3<u32>) { let x = 1; }\n"
        );
        assert_eq!(u.strides.len(), 1);
        assert_eq!(u.strides[0].bytes, 16);
        assert_eq!(
            u.strides[0].owner,
            StrideOwner::Member {
                ty: "S".into(),
                member: "b".into()
            }
        );
        // The first old spelling is `[[block]]`; the label shows one spelled anew.
        assert!(
            u.diagnostic.message.starts_with("`[[block]]`"),
            "{}",
            u.diagnostic.message
        );
        assert_eq!(u.diagnostic.labels[0].message, "now `@size(16)`");
    }

    #[test]
    fn spans_map_back_to_the_old_text() {
        let src = "[[stage(fragment)]]\nfn fs() -> [[location(0)]] vec4<f32> { return vec4<f32>(1.0); }\n";
        let (db, u) = up(src).unwrap();
        let at = u.text.find("location(0)").unwrap();
        let s = u.map.map(at..at + "location(0)".len()).unwrap();
        assert_eq!(&db.text(s.file)[s.range], "location(0)");
        let at = u.text.find("fragment").unwrap();
        let s = u.map.map(at..at + "fragment".len()).unwrap();
        assert_eq!(&db.text(s.file)[s.range], "fragment");
    }

    #[test]
    fn current_wgsl_and_comments_are_left_alone() {
        assert!(
            up("@vertex fn vs() -> @builtin(position) vec4<f32> { return vec4<f32>(); }\n")
                .is_none()
        );
        assert!(
            up("// [[block]] struct S { a: f32; };\n/* [[group(0)]] /* nested */ */\n").is_none()
        );
        // `a[b[0]]` is indexing, not an attribute list.
        assert!(up("fn f() { var a: array<i32, 2>; let b = a[a[0]]; }\n").is_none());
    }

    #[test]
    fn odd_input_does_not_panic() {
        for src in [
            "[[",
            "[[a(",
            "[[a(]]",
            "struct S { a: f32; ",
            "é[[block]]é",
            "1e-",
            "/*",
        ] {
            let _ = up(src);
        }
    }
}
