//! Older GLSL read as the GL 3.3 dialect: GLSL ES 1.00 and 3.00, desktop GLSL 1.10 to 1.50, and the
//! storage words and built-ins GLSL 1.30 deprecated.
//!
//! In: one GL-flavored unit and its version. Out: edits to that unit (`attribute`/`varying`
//! written `in`/`out`, `gl_FragColor` declared where a fragment stage writes it undeclared, the
//! texture functions named by sampler type renamed, vertex-stage sampling given level 0) and the
//! diagnostics. Rules: `attribute`/`varying` are a `deprecated` warning from GLSL 1.30, an error
//! from 4.20 and in GLSL ES 3.00, and `attribute` outside the vertex stage is an error; before
//! 1.30 a global `in`/`out` is a `version` error; a GLSL ES fragment shader needs a precision for
//! `float` (`precision`).

use std::ops::Range;

use super::scan::{self, Decl};
use super::span_map::{insert, Edit, Piece};
use super::{Storage, Unit};
use crate::diagnostics::{Diagnostic, FileId, Span};
use crate::source::Stage;

/// GLSL ES 3.00 (`#version 300 es`, WebGL 2) is read as [`Flavor::Gl`] with this version (no
/// desktop GLSL has it).
pub(crate) const ES_300: u16 = 300;
/// GLSL ES 1.00 (`#version 100`, WebGL 1, and a file without `#version`), read likewise.
pub(crate) const ES_100: u16 = 100;

/// GLSL ES 3.00, 4.5.3: a fragment shader has no default precision for `float`, so one that
/// declares a float-typed value without a precision qualifier and without a
/// `precision ... float;` statement is an error (glslang: "No precision specified for (float)").
pub(super) fn es_float_precision(u: &Unit) -> Option<Diagnostic> {
    use scan::TokKind::Ident;
    const QUALIFIERS: [&str; 3] = ["lowp", "mediump", "highp"];
    let (file, text, toks, v) = (u.file, u.text, &u.toks, u.scan.version.as_ref());
    let word = |i: usize| {
        toks.get(i)
            .filter(|t| t.kind == Ident)
            .map(|t| &text[t.range.clone()])
    };
    let has_default = (0..toks.len()).any(|i| {
        word(i) == Some("precision")
            && word(i + 1).is_some_and(|q| QUALIFIERS.contains(&q))
            && word(i + 2) == Some("float")
    });
    if has_default {
        return None;
    }
    let is_float_type = |w: &str| {
        w == "float"
            || ["vec", "mat"].iter().any(|p| {
                w.strip_prefix(p)
                    .is_some_and(|r| r.starts_with(['2', '3', '4']))
            })
    };
    let first = (0..toks.len()).find(|&i| {
        word(i).is_some_and(is_float_type)
            && !(i > 0 && word(i - 1).is_some_and(|q| QUALIFIERS.contains(&q)))
            // A constructor (`vec4(...)`) declares nothing.
            && toks.get(i + 1).map(|t| t.kind) != Some(scan::TokKind::Punct(b'('))
    })?;
    let mut d = Diagnostic::error(
        "precision",
        format!(
            "`{}` has no precision: a GLSL ES fragment shader has no default precision for `float`",
            &text[toks[first].range.clone()]
        ),
    )
    .with_span(
        Span::new(file, toks[first].range.clone()),
        "no precision for this float type",
    )
    .with_help("add `precision mediump float;` (or `highp`) after the `#version` line");
    if let Some(v) = v {
        d = d.with_label(Span::new(file, v.line.clone()), "GLSL ES");
    }
    Some(d)
}

pub(super) fn is_es(version: u16) -> bool {
    version == ES_100 || version == ES_300
}

/// Before GLSL 1.30 a global is `attribute`, `varying` or `uniform`: `in` and `out` are
/// parameter qualifiers only.
pub(super) fn pre_130_storage(u: &Unit) -> Vec<Diagnostic> {
    let v = u.version_number();
    let shown = if v == ES_100 {
        "GLSL ES 1.00".to_string()
    } else {
        format!("GLSL {}.{:02}", v / 100, v % 100)
    };
    u.scan
        .decls
        .iter()
        .filter_map(|d| match d {
            Decl::Var {
                storage: s @ (Storage::In | Storage::Out),
                legacy: None,
                head,
                declarators,
                ..
            } => Some((s, head, &declarators[0].name)),
            _ => None,
        })
        .map(|(s, head, name)| {
            let (word, now) = match (s, u.stage) {
                (Storage::In, Stage::Vertex) => ("in", "attribute"),
                (Storage::Out, Stage::Fragment) => ("out", "gl_FragColor"),
                (Storage::In, _) => ("in", "varying"),
                _ => ("out", "varying"),
            };
            let at = u.text[head.clone()]
                .find(word)
                .map_or(head.start..head.start, |i| {
                    head.start + i..head.start + i + word.len()
                });
            Diagnostic::error(
                "version",
                format!(
                    "`{word}` on a global (`{name}`) needs GLSL 1.30; {shown} has no such storage"
                ),
            )
            .with_span(Span::new(u.file, at), format!("not in {shown}"))
            .with_help(if now == "gl_FragColor" {
                "write the colour to `gl_FragColor`, or declare `#version 330 core`".to_string()
            } else {
                format!("write `{now}`, or declare `#version 330 core`")
            })
        })
        .collect()
}

/// GLSL before 4.20 (and its compatibility profile) has `gl_FragColor` and the texture
/// functions named by sampler type (`texture2D`, `textureCube`, `texture2DLod`...); glslang
/// accepts them up to 4.10 (not in GLSL ES 3.00). naga has neither: a fragment stage that writes
/// `gl_FragColor` without declaring it gets `layout(location = 0) out vec4 gl_FragColor;`
/// declared before its first global, and each call of an old texture function is renamed to
/// `texture`/`textureLod`/`textureProj` (the span stays on the student's name).
pub(super) fn legacy_builtins(u: &mut Unit, version: u16) {
    let (toks, tree, text) = (&u.toks, &u.tree, u.text);
    let word = |t: &scan::Token| (t.kind == scan::TokKind::Ident).then(|| &text[t.range.clone()]);
    let legacy = version < 420 && version != ES_300;
    if legacy && u.stage == Stage::Fragment {
        let declared = toks.windows(2).any(|w| {
            word(&w[1]) == Some("gl_FragColor") && word(&w[0]).is_some_and(|p| p != "return")
        });
        let used = toks.iter().any(|t| word(t) == Some("gl_FragColor"));
        if used && !declared {
            if let Some(first) = toks.iter().find(|t| t.kind != scan::TokKind::Directive) {
                u.edits.push(insert(
                    first.range.start,
                    "layout(location = 0) out vec4 gl_FragColor;\n".into(),
                ));
            }
        }
    }
    const RENAMES: &[(&str, &str)] = &[
        ("texture1D", "texture"),
        ("texture2D", "texture"),
        ("texture3D", "texture"),
        ("textureCube", "texture"),
        ("texture2DLod", "textureLod"),
        ("texture3DLod", "textureLod"),
        ("textureCubeLod", "textureLod"),
        ("texture2DProj", "textureProj"),
        ("texture2DProjLod", "textureProjLod"),
    ];
    let defined: Vec<&str> = toks
        .windows(2)
        .filter_map(|w| match (word(&w[0]), word(&w[1])) {
            // `vec4 texture2D(` would be the student's own function.
            (Some(ty), Some(name)) if ty != "return" => Some(name),
            _ => None,
        })
        .collect();
    for (k, t) in toks.iter().enumerate() {
        let Some(w) = word(t) else { continue };
        let to = match RENAMES.iter().find(|(from, _)| *from == w) {
            Some((_, to)) if legacy => *to,
            _ if w == "texture" => "texture",
            _ => continue,
        };
        let call = toks.get(k + 1).map(|n| n.kind) == Some(scan::TokKind::Punct(b'('));
        if !call || defined.contains(&w) {
            continue;
        }
        if u.stage == Stage::Vertex && to == "texture" {
            // Outside the fragment stage GL samples level 0 (there are no derivatives); naga
            // refuses implicit-level sampling there, so the level is written out.
            let close = tree.close_of(k + 1, toks);
            let Some(c) = toks.get(close) else { continue };
            u.edits.push(Edit {
                range: t.range.clone(),
                anchor: t.range.start,
                pieces: vec![Piece::SynthAt("textureLod".into(), u.file, t.range.start)],
            });
            u.edits.push(insert(c.range.start, ", 0.0".into()));
        } else if to != w {
            u.edits.push(Edit {
                range: t.range.clone(),
                anchor: t.range.start,
                pieces: vec![Piece::SynthAt(to.into(), u.file, t.range.start)],
            });
        }
    }
}

/// `attribute` and `varying` (GLSL 1.10/1.20 storage words): deprecated in 1.30 and still accepted
/// by GL 3.3 up to 4.10, removed from the core profile in 4.20. They are read as `in`/`out`
/// (`varying` is `in` in a fragment shader) and written so for naga; a warning says so, or an error
/// from 4.20 on.
pub(super) fn legacy_storage(u: &mut Unit, version: u16, diags: &mut Vec<Diagnostic>) {
    for d in &mut u.scan.decls {
        let Decl::Var {
            storage,
            legacy: Some(word),
            declarators,
            ..
        } = d
        else {
            continue;
        };
        let written = &u.text[word.clone()];
        if written == "varying" && u.stage == Stage::Fragment {
            *storage = Storage::In;
        }
        let now = if *storage == Storage::In { "in" } else { "out" };
        let name = &declarators[0].name;
        let wrong_stage = written == "attribute" && u.stage != Stage::Vertex;
        if version < 130 && !wrong_stage {
            continue; // `attribute` and `varying` are the storage words of GLSL 1.x
        }
        let d = if version >= 420 || version == ES_300 || wrong_stage {
            Diagnostic::error(
                "deprecated",
                if wrong_stage {
                    format!("`attribute` declares vertex shader inputs only (`{name}`)")
                } else {
                    if version == ES_300 {
                        format!("`{written}` is not part of GLSL ES 3.00; write `{now}`")
                    } else {
                        format!("`{written}` is not part of GLSL {version} core; write `{now}`")
                    }
                },
            )
        } else {
            Diagnostic::warning(
                "deprecated",
                format!("`{written}` is deprecated since GLSL 1.30; write `{now}`"),
            )
        };
        diags.push(
            d.with_span(Span::new(u.file, word.clone()), format!("read as `{now}`"))
                .with_note("GL 3.3 still accepts `attribute` and `varying`; the core profile of GLSL 4.20 and later does not"),
        );
    }
}

/// The pieces copying `head` (a declaration's qualifiers and type) with a legacy storage word
/// written as `in`/`out`.
pub(super) fn head_pieces(
    file: FileId,
    head: &Range<usize>,
    legacy: &Option<Range<usize>>,
    storage: Storage,
) -> Vec<Piece> {
    match legacy {
        Some(w) if head.start <= w.start && w.end <= head.end => vec![
            Piece::Copy(file, head.start..w.start),
            Piece::Synth(if storage == Storage::In { "in" } else { "out" }.into()),
            Piece::Copy(file, w.end..head.end),
        ],
        _ => vec![Piece::Copy(file, head.clone())],
    }
}
