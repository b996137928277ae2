//! The GL 3.3 dialect: course GLSL in, text naga reads out, with a [`SpanMap`] back to the
//! student's bytes.
//!
//! In: the GLSL files of one program (`#version 330`..`430`, core or no profile, or Vulkan-style
//! `440`..`460`). Out: one [`Rewritten`] unit per file, the program's [`DefaultBlock`], and the
//! varyings as declared. Rules, as a GL 3.3 linker applies them:
//! - loose non-opaque uniforms (`uniform vec3 Ks;`) become one instance-less std140 uniform block
//!   `_DefaultUniforms` at group 0, binding 0, holding every loose uniform of the program (one member
//!   per name, shared by all stages, so both stages see the same layout); the same name with
//!   different types in two stages is `uniform-type-mismatch`;
//! - opaque uniforms and uniform/buffer blocks without `binding` get one (the same for the same
//!   name in every stage);
//!   a loose `bool`/`bvecN` is stored as `uint`/`uvecN` (naga keeps no bool in a block; std140
//!   stores it as 4 bytes anyway) and each read of it becomes `bool(name)`;
//! - vertex inputs without a location get them in declaration order; fragment inputs take the
//!   location of the vertex output with the same name (GL links varyings by name), unmatched ones a
//!   fresh location so the link check can name them; fragment outputs in declaration order;
//! - interface blocks (`out VS_OUT { ... } vs_out;`) get one location for the block (naga numbers
//!   the members from there), and link by block name as GL links them;
//! - the deprecated `attribute`/`varying` are written `in`/`out` (`in` for a fragment `varying`),
//!   with a `deprecated` warning (an error from `#version 420` on, where core GLSL removed them);
//! - a redeclared `out gl_PerVertex { ... };` is dropped (naga has the built-ins; in GLSL of either
//!   flavor);
//! - `#version 330`..`430` is read as `450` (same length, so columns do not move on that line).
//!
//! Every byte of the rewritten text maps back to a byte of a user's file: copied text to its
//! source, synthesized text to the declaration it stands for. Vulkan-style files pass through
//! unchanged (but for `gl_PerVertex`), except that an `in`/`out` (variable or block) without a
//! location is an error there (`location`), since naga would silently give all of them location 0.

pub mod consts;
pub mod scan;
pub mod wgsl;

use std::collections::{BTreeMap, HashMap, HashSet};
use std::ops::Range;

use crate::diagnostics::{Diagnostic, FileId, SourceDb, Span};
use crate::source::Stage;
use scan::Decl;

/// Name of the synthesized block for loose uniforms (an identifier no course shader uses).
pub const DEFAULT_BLOCK: &str = "_DefaultUniforms";

/// Names of the padding members the default block gets around small structs (std140).
pub const PAD_PREFIX: &str = "_shadecheck_pad";

/// Whether a block member is padding the dialect added.
pub fn is_padding(name: &str) -> bool {
    name.starts_with(PAD_PREFIX)
}

/// One piece of rewritten text and where it came from.
#[derive(Debug, Clone)]
struct Segment {
    out_start: usize,
    len: usize,
    file: FileId,
    /// For copied text, the source offset of `out_start`; for synthesized text, its anchor.
    orig_start: usize,
    copied: bool,
}

/// Maps byte offsets in rewritten text back to user files.
#[derive(Debug, Clone, Default)]
pub struct SpanMap {
    segments: Vec<Segment>,
}

impl SpanMap {
    /// The identity map for a file passed through unchanged.
    pub fn identity(file: FileId, len: usize) -> Self {
        SpanMap {
            segments: vec![Segment {
                out_start: 0,
                len,
                file,
                orig_start: 0,
                copied: true,
            }],
        }
    }

    fn point(&self, offset: usize) -> Option<(FileId, usize, bool)> {
        let idx = self
            .segments
            .partition_point(|s| s.out_start <= offset)
            .checked_sub(1)?;
        let s = &self.segments[idx];
        if s.copied {
            Some((
                s.file,
                s.orig_start + (offset - s.out_start).min(s.len),
                true,
            ))
        } else {
            Some((s.file, s.orig_start, false))
        }
    }

    /// Maps a range of rewritten text to the user's file. A range that starts in synthesized text
    /// maps to its anchor; one that spans files keeps only its start.
    pub fn map(&self, range: Range<usize>) -> Option<Span> {
        let (file, start, copied) = self.point(range.start)?;
        if !copied || range.end <= range.start {
            return Some(Span::new(file, start..start));
        }
        match self.point(range.end - 1) {
            Some((f2, end, true)) if f2 == file && end >= start => {
                Some(Span::new(file, start..end + 1))
            }
            _ => Some(Span::new(file, start..start)),
        }
    }
}

#[derive(Debug, Clone)]
enum Piece {
    Synth(String),
    Copy(FileId, Range<usize>),
    /// Synthesized text standing for the bytes at this offset of a file (a constant's value
    /// written for its name).
    SynthAt(String, FileId, usize),
}

#[derive(Debug, Clone)]
struct Edit {
    /// Replaced range of the unit's own file (empty: an insertion).
    range: Range<usize>,
    /// Synthesized pieces map to this offset of the unit's file.
    anchor: usize,
    pieces: Vec<Piece>,
}

fn apply(db: &SourceDb, file: FileId, mut edits: Vec<Edit>) -> (String, SpanMap) {
    let text = db.text(file);
    edits.sort_by_key(|e| (e.range.start, e.range.end));
    let mut out = String::with_capacity(text.len() + 256);
    let mut map = SpanMap::default();
    let copy = |out: &mut String, map: &mut SpanMap, f: FileId, r: Range<usize>| {
        if r.is_empty() {
            return;
        }
        map.segments.push(Segment {
            out_start: out.len(),
            len: r.len(),
            file: f,
            orig_start: r.start,
            copied: true,
        });
        out.push_str(&db.text(f)[r]);
    };
    let mut pos = 0;
    for e in edits {
        if e.range.start < pos {
            continue; // overlapping edits never happen by construction; skip defensively
        }
        copy(&mut out, &mut map, file, pos..e.range.start);
        for p in e.pieces {
            match p {
                Piece::Synth(s) => {
                    map.segments.push(Segment {
                        out_start: out.len(),
                        len: s.len(),
                        file,
                        orig_start: e.anchor,
                        copied: false,
                    });
                    out.push_str(&s);
                }
                Piece::Copy(f, r) => copy(&mut out, &mut map, f, r),
                Piece::SynthAt(s, f, at) => {
                    map.segments.push(Segment {
                        out_start: out.len(),
                        len: s.len(),
                        file: f,
                        orig_start: at,
                        copied: false,
                    });
                    out.push_str(&s);
                }
            }
        }
        pos = e.range.end;
    }
    copy(&mut out, &mut map, file, pos..text.len());
    (out, map)
}

/// GLSL ES 3.00 (`#version 300 es`, WebGL 2) is read as [`Flavor::Gl`] with this version (no
/// desktop GLSL has it).
pub const ES_300: u16 = 300;
/// GLSL ES 1.00 (`#version 100`, WebGL 1, and a file without `#version`), read likewise.
pub const ES_100: u16 = 100;

/// GLSL ES 3.00, 4.5.3: a fragment shader has no default precision for `float`, so one that
/// declares a float-typed value without a precision qualifier and without a
/// `precision ... float;` statement is an error (glslang: "No precision specified for (float)").
fn es_float_precision(u: &Unit) -> Option<Diagnostic> {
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

fn is_es(version: u16) -> bool {
    version == ES_100 || version == ES_300
}

/// Before GLSL 1.30 a global is `attribute`, `varying` or `uniform`: `in` and `out` are
/// parameter qualifiers only.
fn pre_130_storage(u: &Unit) -> Vec<Diagnostic> {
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
fn legacy_builtins(u: &mut Unit, version: u16) {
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

/// How a file's GLSL was read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flavor {
    /// `#version 330`..`430`, and `300 es` ([`ES_300`]): the GL dialect rules above.
    Gl { version: u16 },
    /// `#version 440`..`460`: naga's own rules.
    Vulkan { version: u16 },
}

/// A GLSL file ready for naga.
#[derive(Debug, Clone)]
pub struct Rewritten {
    pub file: FileId,
    pub stage: Stage,
    pub flavor: Flavor,
    pub text: String,
    pub map: SpanMap,
}

/// One member of the synthesized default uniform block.
#[derive(Debug, Clone)]
pub struct DefaultMember {
    pub name: String,
    /// The declared type as written (`vec3`, `Light`), with the declarator's array suffix.
    pub ty: String,
    /// The name in the first declaration.
    pub decl: Span,
    /// Stages that declare it.
    pub stages: Vec<Stage>,
    /// Declared with an initializer (`uniform vec3 light_pos = vec3(100.0);`): the shader's own
    /// value where the host sets none.
    pub initialized: bool,
}

/// The block GL 3.3's loose uniforms live in.
#[derive(Debug, Clone)]
pub struct DefaultBlock {
    pub group: u32,
    pub binding: u32,
    pub members: Vec<DefaultMember>,
}

/// Storage of a global declaration (for a [`VaryingDecl`], `In` or `Out`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    Uniform,
    In,
    Out,
    Buffer,
    Other,
}

/// An `in`/`out` as declared in a GLSL file, with the location it ended up with.
#[derive(Debug, Clone)]
pub struct VaryingDecl {
    pub stage: Stage,
    pub storage: Storage,
    pub name: String,
    pub ty: String,
    pub location: u32,
    pub explicit: bool,
    pub span: Span,
}

/// The dialect pass's result for a program.
#[derive(Debug, Clone, Default)]
pub struct Rewrite {
    pub units: Vec<Rewritten>,
    pub default_block: Option<DefaultBlock>,
    pub varyings: Vec<VaryingDecl>,
    pub diagnostics: Vec<Diagnostic>,
    /// Globals the dialect made from sampler members of uniform structs, with the GL name they
    /// stand for (`material_diffuse` for `material.diffuse`).
    pub sampler_names: Vec<(String, String)>,
}

fn is_builtin_type(name: &str) -> bool {
    const SCALARS: &[&str] = &["float", "int", "uint", "bool", "double", "void"];
    if SCALARS.contains(&name) {
        return true;
    }
    let vec = ["vec", "ivec", "uvec", "bvec", "dvec"].iter().any(|p| {
        name.strip_prefix(p)
            .is_some_and(|n| matches!(n, "2" | "3" | "4"))
    });
    let mat = ["mat", "dmat"].iter().any(|p| {
        name.strip_prefix(p).is_some_and(|n| {
            let b = n.as_bytes();
            matches!(b, [b'2'..=b'4']) || matches!(b, [b'2'..=b'4', b'x', b'2'..=b'4'])
        })
    });
    vec || mat
}

fn is_opaque_type(name: &str) -> bool {
    // `isampler2D`, `uimage2D`: one optional `i`/`u` prefix (and `image2D` keeps its own `i`).
    let opaque =
        |n: &str| n.starts_with("sampler") || n.starts_with("image") || n.starts_with("texture");
    opaque(name) || name.strip_prefix(['i', 'u']).is_some_and(opaque) || name == "atomic_uint"
}

/// How many locations a varying of this type takes (GL 4.5 spec, 4.4.1).
fn location_count(ty_name: &str, arrays: &str, consts: &consts::Constants) -> u32 {
    let cols = ["mat", "dmat"]
        .iter()
        .find_map(|p| ty_name.strip_prefix(p))
        .and_then(|n| n.chars().next())
        .and_then(|c| c.to_digit(10))
        .unwrap_or(1);
    let mut n = cols;
    for part in arrays.split('[').skip(1) {
        let size = part.trim_end_matches(']').trim();
        let len = size
            .parse()
            .ok()
            .or_else(|| consts.eval_text(size).and_then(|v| u32::try_from(v).ok()))
            .unwrap_or(1);
        n = n.saturating_mul(len.max(1));
    }
    n
}

fn has(idents: &[String], word: &str) -> bool {
    idents.iter().any(|i| i == word)
}

struct Unit<'a> {
    file: FileId,
    stage: Stage,
    text: &'a str,
    /// The file's tokens and their bracket structure, lexed once for every pass.
    toks: Vec<scan::Token>,
    tree: Brackets,
    scan: scan::Scan,
    flavor: Flavor,
    edits: Vec<Edit>,
}

impl Unit<'_> {
    fn version_number(&self) -> u16 {
        match self.flavor {
            Flavor::Gl { version } | Flavor::Vulkan { version } => version,
        }
    }
}

/// Rewrites the GLSL files of one program. Files whose version cannot be read are reported and
/// left out of `units`.
pub fn rewrite_program(db: &SourceDb, files: &[(FileId, Stage)]) -> Rewrite {
    let mut rw = Rewrite::default();
    let mut units: Vec<Unit> = Vec::new();
    for &(file, stage) in files {
        let text = db.text(file);
        let toks = scan::lex(text);
        let tree = Brackets::of(&toks);
        let scan = scan::scan_tokens(text, &toks);
        let flavor = match &scan.version {
            None => {
                // GLSL ES 1.00 is what WebGL 1 and glslang read a file without `#version` as.
                let at = if text.starts_with('\u{FEFF}') { 3 } else { 0 };
                rw.diagnostics.push(
                    Diagnostic::warning("version", "no `#version` directive: read as GLSL ES 1.00")
                        .with_span(Span::new(file, at..at), "no `#version` here")
                        .with_note("a file without `#version` is GLSL 1.00 ES to WebGL 1 and glslang (1.10 to a desktop GL driver)")
                        .with_help("the course's shaders start with `#version 330 core`"),
                );
                Ok(Flavor::Gl { version: ES_100 })
            }
            Some(v) => {
                let es = v.profile.as_deref() == Some("es");
                match v.number {
                    // GLSL ES 3.00 (WebGL 2) and 1.00 (WebGL 1): the GL dialect, with ES's rules.
                    ES_300 if es => Some(Flavor::Gl { version: ES_300 }),
                    ES_100 => Some(Flavor::Gl { version: ES_100 }),
                    _ if es => None,
                    110 | 120 | 130 | 140 | 150 => Some(Flavor::Gl { version: v.number }),
                    330..=430 => Some(Flavor::Gl { version: v.number }),
                    440..=460 => Some(Flavor::Vulkan { version: v.number }),
                    _ => None,
                }
                .ok_or(v)
            }
        };
        let flavor = match flavor {
            Ok(f) => f,
            Err(v) => {
                rw.diagnostics.push(
                    Diagnostic::error(
                        "version",
                        format!(
                            "GLSL {}{} is not supported",
                            v.number,
                            v.profile.as_deref().map(|p| format!(" {p}")).unwrap_or_default()
                        ),
                    )
                    .with_span(Span::new(file, v.line.clone()), "this version")
                    .with_note(
                        "shadecheck reads desktop GLSL 1.10 to 4.30 (the OpenGL 3.3 dialect), GLSL ES 1.00 and 3.00 (WebGL 1 and 2) and Vulkan-style 440 to 460",
                    ),
                );
                continue;
            }
        };
        let samplers: usize = scan
            .decls
            .iter()
            .map(|d| match d {
                Decl::Var {
                    ty_name,
                    declarators,
                    ..
                } if split_sampler(ty_name).is_some() => declarators.len(),
                Decl::Struct { members, .. } => members
                    .iter()
                    .filter(|m| split_sampler(&m.ty_name).is_some())
                    .count(),
                _ => 0,
            })
            .sum();
        if samplers > MAX_SAMPLERS {
            // naga's reader takes time quadratic in the number of texture globals.
            rw.diagnostics.push(
                Diagnostic::error(
                    "too-large",
                    format!("{samplers} samplers declared; shadecheck reads at most {MAX_SAMPLERS} per file"),
                )
                .with_span(Span::new(file, 0..0), "")
                .with_note("GL guarantees 16 texture units per stage and 80 in all (GL 4.x); real drivers give at most a few hundred"),
            );
            continue;
        }
        let mut edits = Vec::new();
        if text.starts_with('\u{FEFF}') {
            // Editors on Windows write one; GL drivers differ, naga's preprocessor rejects it.
            let bom = 0..'\u{FEFF}'.len_utf8();
            rw.diagnostics.push(
                Diagnostic::warning("encoding", "the file starts with a UTF-8 byte-order mark")
                    .with_span(Span::new(file, bom.clone()), "byte-order mark (U+FEFF)")
                    .with_note("shadecheck reads the file without it; some GL drivers reject a byte-order mark before `#version`")
                    .with_help("save the file as UTF-8 without a byte-order mark (\"UTF-8\", not \"UTF-8 with BOM\")"),
            );
            edits.push(Edit {
                range: bom.clone(),
                anchor: bom.start,
                pieces: vec![],
            });
        }
        units.push(Unit {
            file,
            stage,
            text,
            toks,
            tree,
            scan,
            flavor,
            edits,
        });
    }
    // Vertex first, as a GL linker sees the pipeline.
    units.sort_by_key(|u| u.stage);

    for u in &mut units {
        // `out gl_PerVertex { vec4 gl_Position; };` redeclares built-ins naga already has; naga
        // would read it as a user block (and see no position written), so it goes.
        for d in &u.scan.decls {
            if let Decl::Block {
                storage: Storage::In | Storage::Out,
                name,
                stmt,
                ..
            } = d
            {
                if name == "gl_PerVertex" {
                    u.edits.push(Edit {
                        range: stmt.clone(),
                        anchor: stmt.start,
                        pieces: vec![],
                    });
                } else if matches!(u.flavor, Flavor::Vulkan { .. }) {
                    // GL files get theirs with the locations (`rewrite_varyings`).
                    u.edits
                        .extend(interface_block_edit(u.file, u.text, d, None));
                }
            }
        }
        if let Flavor::Gl { version } = u.flavor {
            legacy_storage(u, version, &mut rw.diagnostics);
            let bom = if u.text.starts_with('\u{FEFF}') { 3 } else { 0 };
            match u.scan.version.as_ref() {
                // `300 es`, `120`, `150 compatibility` become `450 core` (naga reads no other
                // profile); the core versions keep theirs.
                Some(v) => {
                    let range = if version < 330 {
                        v.number_range.start..v.line.end
                    } else {
                        v.number_range.clone()
                    };
                    let to = if version < 330 { "450 core" } else { "450" };
                    u.edits.push(Edit {
                        range: range.clone(),
                        anchor: range.start,
                        pieces: vec![Piece::Synth(to.into())],
                    });
                }
                None => u.edits.push(insert(bom, "#version 450 core\n".into())),
            }
            if is_es(version) && u.stage == Stage::Fragment {
                rw.diagnostics.extend(es_float_precision(u));
            }
            if version < 130 {
                rw.diagnostics.extend(pre_130_storage(u));
            }
            legacy_builtins(u, version);
        } else {
            for d in &u.scan.decls {
                let (s, layout_idents, name, name_range) = match d {
                    Decl::Var {
                        storage: s @ (Storage::In | Storage::Out),
                        layout_idents,
                        declarators,
                        ..
                    } => (
                        s,
                        layout_idents,
                        &declarators[0].name,
                        declarators[0].name_range.clone(),
                    ),
                    Decl::Block {
                        storage: s @ (Storage::In | Storage::Out),
                        layout_idents,
                        name,
                        name_range,
                        ..
                    } if name != "gl_PerVertex" => (s, layout_idents, name, name_range.clone()),
                    _ => continue,
                };
                {
                    if !has(layout_idents, "location") {
                        rw.diagnostics.push(
                            Diagnostic::error(
                                "location",
                                format!(
                                    "`{}` has no location; Vulkan-style GLSL needs `layout(location = N)` on every {}",
                                    name,
                                    if *s == Storage::In { "input" } else { "output" }
                                ),
                            )
                            .with_span(Span::new(u.file, name_range), "no location")
                            .with_help("add `layout(location = N)`, or use `#version 330 core` where GL links varyings by name"),
                        );
                    }
                }
            }
        }
    }

    let gl: Vec<usize> = (0..units.len())
        .filter(|&i| matches!(units[i].flavor, Flavor::Gl { .. }))
        .collect();
    let struct_samplers = plan_struct_samplers(&mut units, &gl);
    rewrite_uniforms(&mut units, &gl, &struct_samplers.skips, &mut rw);
    rewrite_samplers(&mut units, &gl, &struct_samplers.pending);
    rw.sampler_names = struct_samplers.names;
    rewrite_varyings(&mut units, &gl, &mut rw);

    for u in units {
        let (text, map) = apply(db, u.file, u.edits);
        rw.units.push(Rewritten {
            file: u.file,
            stage: u.stage,
            flavor: u.flavor,
            text,
            map,
        });
    }
    rw
}

/// `attribute` and `varying` (GLSL 1.10/1.20 storage words): deprecated in 1.30 and still accepted
/// by GL 3.3 up to 4.10, removed from the core profile in 4.20. They are read as `in`/`out`
/// (`varying` is `in` in a fragment shader) and written so for naga; a warning says so, or an error
/// from 4.20 on.
fn legacy_storage(u: &mut Unit, version: u16, diags: &mut Vec<Diagnostic>) {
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
fn head_pieces(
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

fn rewrite_uniforms<'a>(
    units: &mut [Unit<'a>],
    gl: &[usize],
    struct_skips: &HashMap<String, Vec<Range<usize>>>,
    rw: &mut Rewrite,
) {
    // Program-wide: explicit bindings in use, so synthesized ones avoid them.
    let mut used: Vec<u32> = Vec::new();
    for &i in gl {
        for d in &units[i].scan.decls {
            let idents = match d {
                Decl::Var { layout_idents, .. } | Decl::Block { layout_idents, .. } => {
                    layout_idents
                }
                _ => continue,
            };
            if has(idents, "binding") {
                // The value follows `binding`; the scan keeps identifiers only, so read it back.
                if let Some(v) = binding_value(units[i].text, d) {
                    used.push(v);
                }
            }
        }
    }
    let mut next_free = {
        let used = used.clone();
        let mut n = 0u32;
        move || {
            while used.contains(&n) {
                n += 1;
            }
            n += 1;
            n - 1
        }
    };

    // Members of the default block, program-wide, in first-declaration order.
    let mut members: Vec<DefaultMember> = Vec::new();
    let mut member_src: Vec<(FileId, Range<usize>, Range<usize>)> = Vec::new(); // (file, type, declarator)
                                                                                // The members' types with array sizes evaluated, for the type check across stages.
    let mut resolved_ty: Vec<String> = Vec::new();
    let texts: HashMap<FileId, &'a str> =
        gl.iter().map(|&i| (units[i].file, units[i].text)).collect();
    let consts: HashMap<FileId, consts::Constants> = gl
        .iter()
        .map(|&i| (units[i].file, consts::Constants::of(units[i].text)))
        .collect();
    let mut by_name: HashMap<String, usize> = HashMap::new();
    let mut struct_src: HashMap<String, (FileId, Range<usize>)> = HashMap::new();
    // Structs of scalars and vec2s only (samplers moved out): naga lays them out 4- or 8-aligned
    // even in a std140 block, where GL rounds a struct's alignment and size up to 16 (and naga's
    // validator then refuses the block); the block pads around members of these types.
    let mut small_structs: HashSet<String> = HashSet::new();
    for &i in gl {
        let u = &units[i];
        for d in &u.scan.decls {
            match d {
                Decl::Struct {
                    name,
                    stmt,
                    members: fields,
                } => {
                    struct_src
                        .entry(name.clone())
                        .or_insert((u.file, stmt.clone()));
                    let small = fields
                        .iter()
                        .filter(|f| !is_opaque_type(&f.ty_name))
                        .all(|f| {
                            matches!(
                                f.ty_name.as_str(),
                                "float"
                                    | "int"
                                    | "uint"
                                    | "bool"
                                    | "vec2"
                                    | "ivec2"
                                    | "uvec2"
                                    | "bvec2"
                            )
                        });
                    if small {
                        small_structs.insert(name.clone());
                    }
                }
                Decl::Var {
                    storage: Storage::Uniform,
                    ty,
                    ty_name,
                    declarators,
                    ..
                } if !is_opaque_type(ty_name) => {
                    for dd in declarators {
                        let full_ty = format!("{}{}", &u.text[ty.clone()], dd.array);
                        let c = &consts[&u.file];
                        let resolved = format!(
                            "{}{}",
                            resolved_text(u.file, u.text, c, ty.clone()).1,
                            resolved_text(u.file, u.text, c, dd.name_range.end..dd.range.end).1
                        );
                        let span = Span::new(u.file, dd.name_range.clone());
                        if let Some(&k) = by_name.get(&dd.name) {
                            let m = &mut members[k];
                            if normalize_ty(&resolved_ty[k]) != normalize_ty(&resolved) {
                                rw.diagnostics.push(
                                    Diagnostic::error(
                                        "uniform-type-mismatch",
                                        format!(
                                            "uniform `{}` is `{}` in the {} stage but `{}` in the {} stage",
                                            dd.name,
                                            m.ty,
                                            m.stages[0].name(),
                                            full_ty,
                                            u.stage.name()
                                        ),
                                    )
                                    .with_span(span.clone(), format!("declared `{full_ty}` here"))
                                    .with_label(m.decl.clone(), format!("declared `{}` here", m.ty))
                                    .with_note("GL links loose uniforms by name: one name has one type in the whole program"),
                                );
                            }
                            if !m.stages.contains(&u.stage) {
                                m.stages.push(u.stage);
                            }
                            m.initialized |= dd.init.is_some();
                        } else {
                            by_name.insert(dd.name.clone(), members.len());
                            members.push(DefaultMember {
                                name: dd.name.clone(),
                                ty: full_ty,
                                decl: span,
                                stages: vec![u.stage],
                                initialized: dd.init.is_some(),
                            });
                            member_src.push((u.file, ty.clone(), dd.range.clone()));
                            resolved_ty.push(resolved);
                        }
                        if let Some(init) = &dd.init {
                            rw.diagnostics.push(
                                Diagnostic::warning(
                                    "uniform-initializer",
                                    format!("the initializer of uniform `{}` is ignored", dd.name),
                                )
                                .with_span(Span::new(u.file, init.clone()), "ignored")
                                .with_note("naga has no uniform initializers; the host's value is used (0 when it sets none)"),
                            );
                        }
                    }
                }
                _ => {}
            }
        }
    }

    let default_binding = if members.is_empty() {
        None
    } else {
        Some(next_free())
    };
    let mut named_bindings: BTreeMap<String, u32> = BTreeMap::new();
    for &i in gl {
        let u = &mut units[i];
        let mut first_loose: Option<usize> = None;
        let mut edits = Vec::new();
        for d in &u.scan.decls {
            match d {
                Decl::Var {
                    storage: Storage::Uniform,
                    stmt,
                    ty_name,
                    layout_idents,
                    declarators,
                    ..
                } => {
                    if is_opaque_type(ty_name) {
                        if !has(layout_idents, "binding") {
                            let b = *named_bindings
                                .entry(declarators[0].name.clone())
                                .or_insert_with(&mut next_free);
                            edits.push(insert(stmt.start, format!("layout(binding = {b}) ")));
                        }
                    } else {
                        first_loose.get_or_insert(stmt.start);
                        edits.push(Edit {
                            range: stmt.clone(),
                            anchor: stmt.start,
                            pieces: vec![],
                        });
                    }
                }
                Decl::Block {
                    name_range,
                    layout_idents,
                    ..
                } if has(layout_idents, "push_constant") => {
                    rw.diagnostics.push(
                        Diagnostic::error(
                            "vulkan-only",
                            "`push_constant` blocks exist in Vulkan GLSL only",
                        )
                        .with_span(
                            Span::new(u.file, name_range.clone()),
                            "a push-constant block",
                        )
                        .with_help(
                            "use `#version 450` (Vulkan-style), or a plain uniform block for GL",
                        ),
                    );
                }
                Decl::Block {
                    storage: Storage::Uniform | Storage::Buffer,
                    stmt,
                    name,
                    layout_idents,
                    ..
                } if !has(layout_idents, "binding") => {
                    let b = *named_bindings
                        .entry(name.clone())
                        .or_insert_with(&mut next_free);
                    edits.push(insert(stmt.start, format!("layout(binding = {b}) ")));
                }
                _ => {}
            }
        }
        if let (Some(mut at), Some(binding)) = (first_loose, default_binding) {
            // The block must follow the struct types its members use when this file declares them.
            let local_structs: HashMap<&str, &Range<usize>> = u
                .scan
                .decls
                .iter()
                .filter_map(|d| match d {
                    Decl::Struct { name, stmt, .. } => Some((name.as_str(), stmt)),
                    _ => None,
                })
                .collect();
            let mut pieces = Vec::new();
            let mut copied_structs = Vec::new();
            for (m, (_, _, _)) in members.iter().zip(&member_src) {
                let base = m.ty.split('[').next().unwrap_or("").trim().to_string();
                if is_builtin_type(&base) {
                    continue;
                }
                if let Some(r) = local_structs.get(base.as_str()) {
                    if r.start > at {
                        at = r.end;
                    }
                } else if let Some((f, r)) = struct_src.get(&base) {
                    if !copied_structs.contains(&base) {
                        copied_structs.push(base.clone());
                        // Without the sampler members the dialect moved out of it.
                        let skips = struct_skips.get(&base).map_or(&[][..], Vec::as_slice);
                        let mut from = r.start;
                        for k in skips.iter().chain(std::iter::once(&(r.end..r.end))) {
                            let part = from..k.start.max(from);
                            pieces.extend(resolved_text(*f, texts[f], &consts[f], part).0);
                            from = k.end;
                        }
                        pieces.push(Piece::Synth("\n".into()));
                    }
                }
            }
            pieces.push(Piece::Synth(format!(
                "layout(std140, binding = {binding}) uniform {DEFAULT_BLOCK} {{\n"
            )));
            let mut pads = 0;
            for ((file, ty, decl), m) in member_src.iter().zip(&members) {
                let (text, c) = (texts[file], &consts[file]);
                let base = m.ty.split('[').next().unwrap_or("").trim();
                let small = small_structs.contains(base);
                if small {
                    pieces.push(Piece::Synth(format!("vec4 {PAD_PREFIX}{pads};\n")));
                    pads += 1;
                }
                match bool_storage(&m.ty) {
                    Some((stored, _)) => pieces.push(Piece::Synth(stored.into())),
                    None => pieces.extend(resolved_text(*file, text, c, ty.clone()).0),
                }
                pieces.push(Piece::Synth(" ".into()));
                pieces.extend(resolved_text(*file, text, c, decl.clone()).0);
                pieces.push(Piece::Synth(";\n".into()));
                if small {
                    pieces.push(Piece::Synth(format!("vec4 {PAD_PREFIX}{pads};\n")));
                    pads += 1;
                }
            }
            pieces.push(Piece::Synth("};\n".into()));
            edits.push(Edit {
                range: at..at,
                anchor: at,
                pieces,
            });
        }
        // Reads of a bool uniform become `bool(b)`, as its member is stored as `uint`.
        let skipped = no_reads(&edits, &u.scan);
        // Every stage's copy of the block stores the member as `uint`.
        let bools: HashMap<&str, (String, String)> = members
            .iter()
            .filter_map(|m| {
                bool_storage(&m.ty)
                    .map(|(_, read)| (m.name.as_str(), (format!("{read}("), ")".into())))
            })
            .collect();
        edits.extend(wrap_reads(u, &bools, &skipped));
        u.edits.extend(edits);
    }
    if let Some(binding) = default_binding {
        rw.default_block = Some(DefaultBlock {
            group: 0,
            binding,
            members,
        });
    }
}

/// Combined samplers per file, at most (declared, struct members included).
pub const MAX_SAMPLERS: usize = 256;

/// The bind group of the textures and samplers split from GL's combined samplers (group 0 holds
/// the uniform blocks).
pub const SAMPLER_GROUP: u32 = 1;

/// A combined sampler type of GL, as naga's separate texture and sampler types: `(texture type,
/// sampler type)`; the combined name is the constructor that joins them at each use
/// (`sampler2D(tex, smp)`). `None` for the types naga cannot split (buffers, rectangles).
pub fn split_sampler(ty_name: &str) -> Option<(String, &'static str)> {
    let (prefix, rest) = match ty_name.strip_prefix(['i', 'u']) {
        Some(r) if r.starts_with("sampler") => (&ty_name[..1], r),
        _ => ("", ty_name),
    };
    let dim = rest.strip_prefix("sampler")?;
    let (dim, shadow) = match dim.strip_suffix("Shadow") {
        Some(d) => (d, true),
        None => (dim, false),
    };
    let known = [
        "1D",
        "2D",
        "3D",
        "Cube",
        "1DArray",
        "2DArray",
        "CubeArray",
        "2DMS",
        "2DMSArray",
    ];
    if !known.contains(&dim) || (shadow && !prefix.is_empty()) {
        return None;
    }
    Some((
        format!("{prefix}texture{dim}"),
        if shadow { "samplerShadow" } else { "sampler" },
    ))
}

/// GL's combined samplers (`uniform sampler2D mapKd;`), which naga's GLSL reader does not have,
/// become a texture and a sampler (`uniform texture2D mapKd; uniform sampler mapKd_sampler;`)
/// in [`SAMPLER_GROUP`], joined again at each use (`texture(sampler2D(mapKd, mapKd_sampler),
/// uv)`), so every sampling function GL has works unchanged. Bindings: the texture of GL texture
/// unit `u` at `2u`, its sampler at `2u + 1`; the unit is the `layout(binding = N)` written on
/// the declaration, otherwise the next unit not taken, in declaration order over the program
/// (vertex stage first; the same name in two stages is one unit), which is what a host calling
/// `glUniform1i(location, unit)` for each sampler in order gives it. Arrays of samplers, samplers
/// in structs and sampler parameters are left as written (naga reports them).
fn rewrite_samplers(units: &mut [Unit], gl: &[usize], pending: &[StructSampler]) {
    let mut explicit: Vec<u32> = Vec::new();
    for &i in gl {
        for d in &units[i].scan.decls {
            if let Decl::Var {
                storage: Storage::Uniform,
                ty_name,
                layout_idents,
                ..
            } = d
            {
                if split_sampler(ty_name).is_some() && has(layout_idents, "binding") {
                    explicit.extend(binding_value(units[i].text, d));
                }
            }
        }
    }
    let mut units_of: HashMap<String, u32> = HashMap::new();
    let mut next = 0u32;
    let mut next_unit = || {
        while explicit.contains(&next) {
            next += 1;
        }
        next += 1;
        next - 1
    };
    for &i in gl {
        // Samplers moved out of uniform structs take their units in the order of the uniform
        // declarations, before the file's loose samplers.
        for p in pending.iter().filter(|p| p.unit == i) {
            let unit = *units_of
                .entry(p.global.clone())
                .or_insert_with(&mut next_unit);
            let (tex_ty, smp_ty) = split_sampler(&p.ty_name).expect("planned as a sampler");
            units[i].edits.push(insert(
                p.at,
                format!(
                    "layout(set = {SAMPLER_GROUP}, binding = {}) uniform {tex_ty} {};\nlayout(set = {SAMPLER_GROUP}, binding = {}) uniform {smp_ty} {}_sampler;\n",
                    2 * unit,
                    p.global,
                    2 * unit + 1,
                    p.global
                ),
            ));
        }
        let u = &mut units[i];
        let mut edits = Vec::new();
        let mut renamed: Vec<(String, String, String)> = Vec::new(); // (name, combined, sampler)
        for d in &u.scan.decls {
            let Decl::Var {
                storage: Storage::Uniform,
                stmt,
                ty,
                ty_name,
                layout_idents,
                declarators,
                ..
            } = d
            else {
                continue;
            };
            let Some((tex_ty, smp_ty)) = split_sampler(ty_name) else {
                continue;
            };
            if declarators.iter().any(|dd| !dd.array.is_empty()) || u.text[ty.clone()].contains('[')
            {
                continue;
            }
            let written = has(layout_idents, "binding")
                .then(|| binding_value(u.text, d))
                .flatten();
            let mut pieces = Vec::new();
            for dd in declarators {
                let unit = match written {
                    Some(w) => w,
                    None => *units_of
                        .entry(dd.name.clone())
                        .or_insert_with(&mut next_unit),
                };
                let smp = format!("{}_sampler", dd.name);
                pieces.push(Piece::Synth(format!(
                    "layout(set = {SAMPLER_GROUP}, binding = {}) uniform ",
                    2 * unit
                )));
                pieces.push(Piece::SynthAt(tex_ty.clone(), u.file, ty.start));
                pieces.push(Piece::Synth(" ".into()));
                pieces.push(Piece::Copy(u.file, dd.name_range.clone()));
                pieces.push(Piece::Synth(format!(
                    ";\nlayout(set = {SAMPLER_GROUP}, binding = {}) uniform {smp_ty} {smp};\n",
                    2 * unit + 1
                )));
                renamed.push((dd.name.clone(), ty_name.clone(), smp));
            }
            edits.push(Edit {
                range: stmt.clone(),
                anchor: stmt.start,
                pieces,
            });
        }
        let globals: Vec<&str> = renamed.iter().map(|(n, _, _)| n.as_str()).collect();
        let (param_edits, passed) = sampler_params(u, &globals);
        edits.extend(param_edits);
        if renamed.is_empty() {
            u.edits.extend(edits);
            continue;
        }
        // Edits already made (the declarations above, the block of loose uniforms), struct and
        // block bodies, and samplers passed whole to a function hold no reads to wrap.
        let made: Vec<Edit> = edits.iter().chain(&u.edits).cloned().collect();
        let mut skipped = no_reads(&made, &u.scan);
        skipped.extend(passed);
        let targets: HashMap<&str, (String, String)> = renamed
            .iter()
            .map(|(name, combined, smp)| {
                (name.as_str(), (format!("{combined}("), format!(", {smp})")))
            })
            .collect();
        edits.extend(wrap_reads(u, &targets, &skipped));
        u.edits.extend(edits);
    }
}

/// Function parameters of a combined sampler type (`vec3 shade(sampler2D tex, vec2 uv)`) become
/// a texture and a sampler parameter (`texture2D tex, sampler tex_sampler`), reads of them in the
/// body `sampler2D(tex, tex_sampler)`, and each call passes both halves of its argument (`shade(
/// mapKd, mapKd_sampler, uv)`) where the argument is a split sampler global (`globals`) or such a
/// parameter. Returns the edits, and the arguments' ranges, which the global's own read rewrite
/// must leave alone.
fn sampler_params(u: &Unit, globals: &[&str]) -> (Vec<Edit>, Vec<Range<usize>>) {
    use scan::TokKind::{Ident, Punct};
    let (text, toks, tree) = (u.text, &u.toks, &u.tree);
    let word = |k: usize| {
        toks.get(k)
            .filter(|t| t.kind == Ident)
            .map(|t| &text[t.range.clone()])
    };
    // Argument or parameter segments of the bracket group opened at `open`: token index ranges.
    let segments = |open: usize| -> Vec<Range<usize>> {
        let close = tree.close_of(open, toks);
        let mut out = Vec::new();
        let mut start = open + 1;
        for (k, t) in toks.iter().enumerate().take(close).skip(open + 1) {
            if t.kind == Punct(b',') && tree.parent[k] == Some(open) {
                out.push(start..k);
                start = k + 1;
            }
        }
        if start < close {
            out.push(start..close);
        }
        out
    };
    struct Param {
        index: usize,
        name: String,
        combined: String,
    }
    // Function headers at global scope: `type name (`.
    let mut funcs: HashMap<String, Vec<Param>> = HashMap::new();
    let mut edits = Vec::new();
    // Per function body: its token range, and its sampler parameters `(name, combined type)`.
    type Body = (Range<usize>, Vec<(String, String)>);
    let mut bodies: Vec<Body> = Vec::new();
    for k in 2..toks.len() {
        if toks[k].kind != Punct(b'(') || tree.parent[k].is_some() {
            continue;
        }
        let (Some(_), Some(fname)) = (word(k - 2), word(k - 1)) else {
            continue;
        };
        let mut params = Vec::new();
        for (index, seg) in segments(k).into_iter().enumerate() {
            let idents: Vec<usize> = seg.clone().filter(|&j| toks[j].kind == Ident).collect();
            let has_array = seg.clone().any(|j| toks[j].kind == Punct(b'['));
            let [.., ty, name] = idents.as_slice() else {
                continue;
            };
            let (Some(ty_name), Some(pname)) = (word(*ty), word(*name)) else {
                continue;
            };
            let Some((tex_ty, smp_ty)) = split_sampler(ty_name) else {
                continue;
            };
            if has_array {
                continue;
            }
            edits.push(Edit {
                range: toks[*ty].range.clone(),
                anchor: toks[*ty].range.start,
                pieces: vec![Piece::SynthAt(
                    tex_ty.clone(),
                    u.file,
                    toks[*ty].range.start,
                )],
            });
            edits.push(insert(
                toks[*name].range.end,
                format!(", {smp_ty} {pname}_sampler"),
            ));
            params.push(Param {
                index,
                name: pname.to_string(),
                combined: ty_name.to_string(),
            });
        }
        if params.is_empty() {
            continue;
        }
        let close = tree.close_of(k, toks);
        if toks.get(close + 1).map(|t| t.kind) == Some(Punct(b'{')) {
            let end = tree.close_of(close + 1, toks);
            bodies.push((
                close + 2..end,
                params
                    .iter()
                    .map(|p| (p.name.clone(), p.combined.clone()))
                    .collect(),
            ));
        }
        funcs.entry(fname.to_string()).or_insert(params);
    }
    if funcs.is_empty() {
        return (Vec::new(), Vec::new());
    }
    // Calls: a sampler argument passes its texture and its sampler.
    let mut passed: Vec<Range<usize>> = Vec::new(); // byte ranges
    let mut passed_toks: Vec<usize> = Vec::new();
    for k in 1..toks.len() {
        if toks[k].kind != Punct(b'(') || tree.parent[k].is_none() {
            continue; // a header, not a call
        }
        let Some(params) = word(k - 1).and_then(|f| funcs.get(f)) else {
            continue;
        };
        let segs = segments(k);
        for p in params {
            let Some(seg) = segs.get(p.index) else {
                continue;
            };
            let [j] = seg.clone().collect::<Vec<_>>()[..] else {
                continue;
            };
            let Some(arg) = word(j) else { continue };
            let in_param_scope = bodies
                .iter()
                .any(|(b, ps)| b.contains(&j) && ps.iter().any(|(n, _)| n == arg));
            if globals.contains(&arg) || in_param_scope {
                edits.push(insert(toks[j].range.end, format!(", {arg}_sampler")));
                passed.push(toks[j].range.clone());
                passed_toks.push(j);
            }
        }
    }
    // Reads of a sampler parameter in its function's body.
    for (body, ps) in &bodies {
        for j in body.clone() {
            let Some(w) = word(j) else { continue };
            let Some((_, combined)) = ps.iter().find(|(n, _)| n == w) else {
                continue;
            };
            let after_dot = j > 0 && toks[j - 1].kind == Punct(b'.');
            if after_dot || passed_toks.contains(&j) {
                continue;
            }
            edits.push(Edit {
                range: toks[j].range.clone(),
                anchor: toks[j].range.start,
                pieces: vec![
                    Piece::Synth(format!("{combined}(")),
                    Piece::Copy(u.file, toks[j].range.clone()),
                    Piece::Synth(format!(", {w}_sampler)")),
                ],
            });
        }
    }
    (edits, passed)
}

/// Where a file holds no reads of a global: text the edits replace (declarations), and struct
/// and block bodies (member names).
fn no_reads(edits: &[Edit], scan: &scan::Scan) -> Vec<Range<usize>> {
    edits
        .iter()
        .filter(|e| !e.range.is_empty())
        .map(|e| e.range.clone())
        .chain(scan.decls.iter().filter_map(|d| match d {
            Decl::Struct { stmt, .. } | Decl::Block { stmt, .. } => Some(stmt.clone()),
            _ => None,
        }))
        .collect()
}

/// A sampler member of a uniform struct, moved out to globals of its own.
struct StructSampler {
    /// Index of the unit (file) it is declared in.
    unit: usize,
    /// Where its texture and sampler are declared: before the uniform's declaration.
    at: usize,
    /// The global's name (`material_diffuse`).
    global: String,
    ty_name: String,
}

#[derive(Default)]
struct StructSamplers {
    /// Per struct, the member statements taken out of its declaration (in the file declaring it).
    skips: HashMap<String, Vec<Range<usize>>>,
    pending: Vec<StructSampler>,
    names: Vec<(String, String)>,
}

/// GL allows combined samplers as members of a uniform struct (LearnOpenGL's `struct Material {
/// sampler2D diffuse; sampler2D specular; float shininess; }; uniform Material material;`);
/// naga has neither combined samplers nor opaque struct members. Where a struct with sampler
/// members is used only as the type of non-array uniforms, its sampler members are taken out of
/// it (a struct left empty is removed with its uniforms) and each `material.diffuse` becomes a
/// texture and sampler pair of globals (`material_diffuse`, declared by [`rewrite_samplers`]),
/// every read `material.diffuse` written `sampler2D(material_diffuse, material_diffuse_sampler)`.
/// Reflection shows the GL name (`material.diffuse`).
fn plan_struct_samplers(units: &mut [Unit], gl: &[usize]) -> StructSamplers {
    use scan::TokKind::{Ident, Punct};
    let mut out = StructSamplers::default();
    for &i in gl {
        let u = &mut units[i];
        let toks = &u.toks;
        let text = u.text;
        let word = |k: usize| {
            toks.get(k)
                .filter(|t| t.kind == Ident)
                .map(|t| &text[t.range.clone()])
        };
        let structs: Vec<(String, Range<usize>, Vec<scan::Member>)> = u
            .scan
            .decls
            .iter()
            .filter_map(|d| match d {
                Decl::Struct {
                    name,
                    stmt,
                    members,
                } if members
                    .iter()
                    .any(|m| m.array.is_empty() && split_sampler(&m.ty_name).is_some()) =>
                {
                    Some((name.clone(), stmt.clone(), members.clone()))
                }
                _ => None,
            })
            .collect();
        for (sname, stmt, members) in structs {
            // Every use of the struct's name must be a non-array uniform's type.
            let uniforms: Vec<(Range<usize>, Vec<scan::Declarator>)> = u
                .scan
                .decls
                .iter()
                .filter_map(|d| match d {
                    Decl::Var {
                        storage: Storage::Uniform,
                        stmt,
                        ty_name,
                        declarators,
                        ty,
                        ..
                    } if *ty_name == sname && !text[ty.clone()].contains('[') => {
                        Some((stmt.clone(), declarators.clone()))
                    }
                    _ => None,
                })
                .collect();
            let other_use = toks.iter().any(|t| {
                t.kind == Ident
                    && text[t.range.clone()] == sname
                    && !(stmt.start <= t.range.start && t.range.end <= stmt.end)
                    && !uniforms
                        .iter()
                        .any(|(r, _)| r.start <= t.range.start && t.range.end <= r.end)
            });
            let arrays = uniforms
                .iter()
                .any(|(_, dds)| dds.iter().any(|dd| !dd.array.is_empty()));
            if other_use || arrays || uniforms.is_empty() {
                continue; // naga reports the sampler member
            }
            let samplers: Vec<&scan::Member> = members
                .iter()
                .filter(|m| m.array.is_empty() && split_sampler(&m.ty_name).is_some())
                .collect();
            // Each sampler member's statement: from after the previous `;` or `{` to its `;`.
            let mut cut: Vec<Range<usize>> = Vec::new();
            for m in &samplers {
                let Some(k) = toks
                    .iter()
                    .position(|t| t.range.start == m.name_range.start)
                else {
                    continue;
                };
                let start = (0..k)
                    .rev()
                    .find(|&j| matches!(toks[j].kind, Punct(b';' | b'{')))
                    .map_or(toks[k].range.start, |j| toks[j + 1].range.start);
                let end = (k..toks.len())
                    .find(|&j| toks[j].kind == Punct(b';'))
                    .map_or(toks[k].range.end, |j| toks[j].range.end);
                if !cut.contains(&(start..end)) {
                    cut.push(start..end);
                }
            }
            let emptied = samplers.len() == members.len();
            if emptied {
                u.edits.push(Edit {
                    range: stmt.clone(),
                    anchor: stmt.start,
                    pieces: vec![],
                });
                for (r, _) in &uniforms {
                    u.edits.push(Edit {
                        range: r.clone(),
                        anchor: r.start,
                        pieces: vec![],
                    });
                }
                u.scan.decls.retain(|d| {
                    !matches!(d, Decl::Var { storage: Storage::Uniform, ty_name, .. } if *ty_name == sname)
                        && !matches!(d, Decl::Struct { name, .. } if *name == sname)
                });
            } else {
                for r in &cut {
                    u.edits.push(Edit {
                        range: r.clone(),
                        anchor: r.start,
                        pieces: vec![],
                    });
                }
                for d in &mut u.scan.decls {
                    if let Decl::Struct { name, members, .. } = d {
                        if *name == sname {
                            members.retain(|m| {
                                !(m.array.is_empty() && split_sampler(&m.ty_name).is_some())
                            });
                        }
                    }
                }
                out.skips.insert(sname.clone(), cut);
            }
            for (r, dds) in &uniforms {
                for dd in dds {
                    for m in &samplers {
                        let global = format!("{}_{}", dd.name, m.name);
                        out.pending.push(StructSampler {
                            unit: i,
                            at: r.start,
                            global: global.clone(),
                            ty_name: m.ty_name.clone(),
                        });
                        out.names
                            .push((global.clone(), format!("{}.{}", dd.name, m.name)));
                        // Reads: `x.m` (not `y.x.m`).
                        for k in 0..toks.len().saturating_sub(2) {
                            let hit = word(k) == Some(dd.name.as_str())
                                && toks[k + 1].kind == Punct(b'.')
                                && word(k + 2) == Some(m.name.as_str())
                                && !(k > 0 && toks[k - 1].kind == Punct(b'.'));
                            let inside = uniforms.iter().any(|(r, _)| {
                                r.start <= toks[k].range.start && toks[k].range.end <= r.end
                            });
                            if hit && !inside {
                                let at = toks[k].range.start..toks[k + 2].range.end;
                                u.edits.push(Edit {
                                    range: at.clone(),
                                    anchor: at.start,
                                    pieces: vec![
                                        Piece::Synth(format!("{}(", m.ty_name)),
                                        Piece::SynthAt(global.clone(), u.file, at.start),
                                        Piece::Synth(format!(", {global}_sampler)")),
                                    ],
                                });
                            }
                        }
                    }
                }
            }
        }
    }
    out
}

/// Edits writing `before` and `after` around each read of the globals named in `targets`
/// (`name -> (before, after)`), in one pass over the file's tokens. A parameter or local declared
/// with the same name shadows the global in its scope (the function body, the rest of its `{ ...
/// }` block, or a `for` statement), where its reads stay as written; a second global
/// declaration of the name (an error in GL) turns the rewrite off for that name. Struct and
/// block bodies (member names), `.name` fields and the `skipped` ranges (declarations the
/// caller rewrites) are left alone. Used for bool uniforms (`bool(b)`, their member is stored
/// as `uint`) and split samplers (`sampler2D(t, t_sampler)`).
fn wrap_reads(
    u: &Unit,
    targets: &HashMap<&str, (String, String)>,
    skipped: &[Range<usize>],
) -> Vec<Edit> {
    const BEFORE_EXPR: &[&str] = &["return", "case", "else", "do"];
    if targets.is_empty() {
        return Vec::new();
    }
    let (file, text, toks, tree) = (u.file, u.text, &u.toks, &u.tree);
    let mut skipped = skipped.to_vec();
    skipped.sort_by_key(|r| r.start);
    // Ranges may nest (an edit inside a struct), so the longest reach so far decides.
    let mut reach = Vec::with_capacity(skipped.len());
    let mut far = 0;
    for r in &skipped {
        far = far.max(r.end);
        reach.push(far);
    }
    let in_skipped = |r: &Range<usize>| {
        let i = skipped.partition_point(|s| s.start <= r.start);
        i > 0 && reach[i - 1] >= r.end
    };
    struct Name {
        shadowed: Vec<Range<usize>>, // token index ranges
        reads: Vec<usize>,
        off: bool,
    }
    let mut names: HashMap<&str, Name> = HashMap::new();
    for (k, t) in toks.iter().enumerate() {
        if t.kind != scan::TokKind::Ident {
            continue;
        }
        let w = &text[t.range.clone()];
        if !targets.contains_key(w) {
            continue;
        }
        if in_skipped(&t.range) {
            continue; // the global's own declaration, or a member of a struct or block
        }
        let n = names.entry(w).or_insert(Name {
            shadowed: Vec::new(),
            reads: Vec::new(),
            off: false,
        });
        let prev = k.checked_sub(1).map(|p| &toks[p]);
        match prev {
            Some(p) if p.kind == scan::TokKind::Punct(b'.') => continue, // a field `s.name`
            Some(p)
                if p.kind == scan::TokKind::Ident
                    && !BEFORE_EXPR.contains(&&text[p.range.clone()]) =>
            {
                // `float name`: declared again here.
                match tree.scope_of_declaration(text, toks, k) {
                    Some(r) => n.shadowed.push(r),
                    None => n.off = true,
                }
                continue;
            }
            _ => {}
        }
        n.reads.push(k);
    }
    let mut edits = Vec::new();
    for (w, n) in names {
        if n.off {
            continue;
        }
        let (before, after) = &targets[w];
        for k in n.reads {
            if n.shadowed.iter().any(|r| r.contains(&k)) {
                continue;
            }
            let range = toks[k].range.clone();
            edits.push(Edit {
                range: range.clone(),
                anchor: range.start,
                pieces: vec![
                    Piece::Synth(before.clone()),
                    Piece::Copy(file, range),
                    Piece::Synth(after.clone()),
                ],
            });
        }
    }
    edits
}

/// The bracket structure of a token list: for each token its innermost enclosing open bracket,
/// and for each open bracket its closing one.
struct Brackets {
    parent: Vec<Option<usize>>,
    close: HashMap<usize, usize>,
}

impl Brackets {
    fn of(toks: &[scan::Token]) -> Self {
        let mut parent = Vec::with_capacity(toks.len());
        let mut close = HashMap::new();
        let mut stack: Vec<usize> = Vec::new();
        for (k, t) in toks.iter().enumerate() {
            match t.kind {
                scan::TokKind::Punct(b')' | b']' | b'}') => {
                    if let Some(open) = stack.pop() {
                        close.insert(open, k);
                    }
                    parent.push(stack.last().copied());
                }
                scan::TokKind::Punct(b'(' | b'[' | b'{') => {
                    parent.push(stack.last().copied());
                    stack.push(k);
                }
                _ => parent.push(stack.last().copied()),
            }
        }
        Brackets { parent, close }
    }

    fn close_of(&self, open: usize, toks: &[scan::Token]) -> usize {
        self.close.get(&open).copied().unwrap_or(toks.len())
    }

    /// The tokens where a declaration of the name at token `k` is in scope (from after its
    /// initializer, as GLSL scopes begin), or `None` for a declaration at global scope.
    fn scope_of_declaration(
        &self,
        text: &str,
        toks: &[scan::Token],
        k: usize,
    ) -> Option<Range<usize>> {
        use scan::TokKind::Punct;
        let open = self.parent[k]?;
        let word = |i: usize| toks.get(i).map(|t| &text[t.range.clone()]);
        // The scope begins after the declarator (its initializer reads the outer name).
        let mut begin = k + 1;
        if toks.get(begin).map(|t| t.kind) == Some(Punct(b'=')) {
            while begin < toks.len()
                && !(self.parent[begin] == self.parent[k]
                    && matches!(toks[begin].kind, Punct(b',' | b';' | b')')))
            {
                begin += 1;
            }
        }
        let end = match toks[open].kind {
            Punct(b'(') => {
                let close = self.close_of(open, toks);
                let after = close + 1;
                if self.parent[open].is_none() {
                    // A parameter: in scope in the function's body, if this is a definition.
                    if toks.get(after).map(|t| t.kind) != Some(Punct(b'{')) {
                        return Some(begin..begin); // a prototype
                    }
                    self.close_of(after, toks)
                } else if open > 0 && word(open - 1) == Some("for") {
                    // A `for` loop's variable: in scope to the end of the loop's statement.
                    if toks.get(after).map(|t| t.kind) == Some(Punct(b'{')) {
                        self.close_of(after, toks)
                    } else {
                        (after..toks.len())
                            .find(|&i| {
                                self.parent[i] == self.parent[open] && toks[i].kind == Punct(b';')
                            })
                            .unwrap_or(toks.len())
                    }
                } else {
                    self.enclosing_block_end(open, toks)?
                }
            }
            Punct(b'{') => self.close_of(open, toks),
            _ => self.enclosing_block_end(open, toks)?,
        };
        Some(begin..end.max(begin))
    }

    /// The closing brace of the innermost `{` around token `k`.
    fn enclosing_block_end(&self, mut k: usize, toks: &[scan::Token]) -> Option<usize> {
        while let Some(open) = self.parent[k] {
            if toks[open].kind == scan::TokKind::Punct(b'{') {
                return Some(self.close_of(open, toks));
            }
            k = open;
        }
        None
    }
}

/// naga cannot keep `bool` in a uniform block (WGSL has no host-shareable bool), but GL's std140
/// stores a bool as a 4-byte integer anyway: a loose `bool`/`bvecN` uniform is stored as
/// `uint`/`uvecN` (same layout) and each read of it is wrapped in `bool(...)`/`bvecN(...)`, which
/// is what glslang does when it lowers such a member to SPIR-V. Arrays of bools are left as they
/// are (naga's error stands).
fn bool_storage(ty: &str) -> Option<(&'static str, &'static str)> {
    Some(match normalize_ty(ty).as_str() {
        "bool" => ("uint", "bool"),
        "bvec2" => ("uvec2", "bvec2"),
        "bvec3" => ("uvec3", "bvec3"),
        "bvec4" => ("uvec4", "bvec4"),
        _ => return None,
    })
}

/// The text of `range` of a file as pieces, each array size that is not a literal but a constant
/// expression of the file (`[NR_POINT_LIGHTS]`) written as its value; and that text.
fn resolved_text(
    file: FileId,
    text: &str,
    consts: &consts::Constants,
    range: Range<usize>,
) -> (Vec<Piece>, String) {
    use scan::TokKind::{Number, Punct};
    let toks: Vec<scan::Token> = scan::lex(&text[range.clone()])
        .into_iter()
        .map(|mut t| {
            t.range = t.range.start + range.start..t.range.end + range.start;
            t
        })
        .collect();
    let mut pieces = Vec::new();
    let mut out = String::new();
    let mut pos = range.start;
    let mut k = 0;
    while k < toks.len() {
        if toks[k].kind != Punct(b'[') {
            k += 1;
            continue;
        }
        let mut depth = 0usize;
        let close = (k..toks.len()).find(|&j| {
            match toks[j].kind {
                Punct(b'[') => depth += 1,
                Punct(b']') => depth -= 1,
                _ => {}
            }
            depth == 0
        });
        let Some(close) = close else { break };
        let inner = &toks[k + 1..close];
        let literal = matches!(inner, [t] if t.kind == Number);
        if !inner.is_empty() && !literal {
            let expr = inner[0].range.start..inner[inner.len() - 1].range.end;
            if let Some(v) = consts.eval(expr.clone()) {
                pieces.push(Piece::Copy(file, pos..expr.start));
                out.push_str(&text[pos..expr.start]);
                pieces.push(Piece::SynthAt(v.to_string(), file, expr.start));
                out.push_str(&v.to_string());
                pos = expr.end;
            }
        }
        k = close + 1;
    }
    pieces.push(Piece::Copy(file, pos..range.end));
    out.push_str(&text[pos..range.end]);
    (pieces, out)
}

fn normalize_ty(t: &str) -> String {
    t.split_whitespace().collect()
}

fn insert(at: usize, s: String) -> Edit {
    Edit {
        range: at..at,
        anchor: at,
        pieces: vec![Piece::Synth(s)],
    }
}

fn binding_value(text: &str, d: &Decl) -> Option<u32> {
    let stmt = match d {
        Decl::Var { stmt, .. } | Decl::Block { stmt, .. } => stmt,
        _ => return None,
    };
    let s = &text[stmt.clone()];
    let at = s.find("binding")?;
    let rest = s[at + "binding".len()..]
        .trim_start()
        .strip_prefix('=')?
        .trim_start();
    rest.chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .ok()
}

fn location_value(text: &str, stmt: &Range<usize>) -> Option<u32> {
    let s = &text[stmt.clone()];
    let at = s.find("location")?;
    let rest = s[at + "location".len()..]
        .trim_start()
        .strip_prefix('=')?
        .trim_start();
    rest.chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .ok()
}

/// Locations handed out in declaration order, skipping those written explicitly.
struct Allocator {
    used: Vec<Range<u32>>,
    next: u32,
}

impl Allocator {
    fn new(explicit: Vec<Range<u32>>) -> Self {
        Allocator {
            used: explicit,
            next: 0,
        }
    }
    fn take(&mut self, count: u32) -> u32 {
        loop {
            let r = self.next..self.next + count;
            if let Some(u) = self
                .used
                .iter()
                .find(|u| u.start < r.end && r.start < u.end)
            {
                self.next = u.end;
                continue;
            }
            self.used.push(r.clone());
            self.next = r.end;
            return r.start;
        }
    }
}

/// Struct definitions of a unit by name, for counting the locations a struct-typed varying takes.
fn struct_members(scan: &scan::Scan) -> HashMap<&str, &[scan::Member]> {
    scan.decls
        .iter()
        .filter_map(|d| match d {
            Decl::Struct { name, members, .. } => Some((name.as_str(), members.as_slice())),
            _ => None,
        })
        .collect()
}

/// What sizing a unit's varyings needs: its struct types and its integer constants (array sizes
/// such as `[NR_LIGHTS]`).
struct Shapes<'s> {
    structs: HashMap<&'s str, &'s [scan::Member]>,
    consts: consts::Constants,
}

/// Locations a varying of type `ty_name` with array suffix `arrays` takes, structs included.
fn type_locations(ty_name: &str, arrays: &str, shapes: &Shapes, depth: u32) -> u32 {
    match shapes.structs.get(ty_name) {
        Some(members) if depth < 8 => {
            let one = members_locations(members, shapes, depth + 1).max(1);
            one.saturating_mul(location_count("", arrays, &shapes.consts))
        }
        _ => location_count(ty_name, arrays, &shapes.consts),
    }
}

fn members_locations(members: &[scan::Member], shapes: &Shapes, depth: u32) -> u32 {
    members
        .iter()
        .map(|m| type_locations(&m.ty_name, &m.array, shapes, depth))
        .fold(0u32, u32::saturating_add)
}

fn rewrite_varyings(units: &mut [Unit], gl: &[usize], rw: &mut Rewrite) {
    // Locations of vertex outputs by name, so fragment inputs can follow them; interface blocks
    // (`out VS_OUT { ... } vs_out;`) link by block name, as GL links them.
    let mut vs_out: HashMap<String, u32> = HashMap::new();
    let mut vs_blocks: HashMap<String, u32> = HashMap::new();
    let mut max_vs_out = 0u32;
    for &i in gl {
        let u = &mut units[i];
        let shapes = Shapes {
            structs: struct_members(&u.scan),
            consts: consts::Constants::of(u.text),
        };
        let mut per_storage: Vec<(Storage, Allocator)> = Vec::new();
        for s in [Storage::In, Storage::Out] {
            let explicit = u
                .scan
                .decls
                .iter()
                .filter_map(|d| match d {
                    Decl::Var {
                        storage,
                        stmt,
                        ty,
                        ty_name,
                        declarators,
                        ..
                    } if *storage == s => location_value(u.text, stmt).map(|l| {
                        let arrays = format!(
                            "{}{}",
                            type_array(u.text, ty, ty_name),
                            declarators[0].array
                        );
                        l..l + type_locations(ty_name, &arrays, &shapes, 0)
                    }),
                    Decl::Block {
                        storage,
                        stmt,
                        name,
                        name_range,
                        members,
                        instance_array,
                        ..
                    } if *storage == s && name != "gl_PerVertex" => {
                        location_value(u.text, &(stmt.start..name_range.start)).map(|l| {
                            let n = members_locations(members, &shapes, 0)
                                .saturating_mul(location_count("", instance_array, &shapes.consts));
                            l..l + n
                        })
                    }
                    _ => None,
                })
                .collect();
            per_storage.push((s, Allocator::new(explicit)));
        }
        // Fragment inputs must not take a location a vertex output already has unless they match it.
        if u.stage == Stage::Fragment {
            if let Some((_, a)) = per_storage.iter_mut().find(|(s, _)| *s == Storage::In) {
                a.next = max_vs_out;
            }
        }
        let mut alloc = |storage: Storage, count: u32| {
            per_storage
                .iter_mut()
                .find(|(s, _)| *s == storage)
                .expect("both storages present")
                .1
                .take(count)
        };
        let mut edits = Vec::new();
        for d in &u.scan.decls {
            if let Decl::Block {
                storage: storage @ (Storage::In | Storage::Out),
                stmt,
                name,
                name_range,
                members,
                instance,
                instance_array,
                ..
            } = d
            {
                if name == "gl_PerVertex" {
                    continue;
                }
                let per_instance = members_locations(members, &shapes, 0);
                let count =
                    per_instance.saturating_mul(location_count("", instance_array, &shapes.consts));
                let linked = u.stage == Stage::Fragment && *storage == Storage::In;
                let (loc, explicit) = match location_value(u.text, &(stmt.start..name_range.start))
                {
                    Some(l) => (l, true),
                    None => {
                        let l = match vs_blocks.get(name) {
                            Some(&l) if linked => l,
                            _ => alloc(*storage, count.max(1)),
                        };
                        (l, false)
                    }
                };
                edits.extend(interface_block_edit(
                    u.file,
                    u.text,
                    d,
                    (!explicit).then_some(loc),
                ));
                if u.stage == Stage::Vertex && *storage == Storage::Out {
                    vs_blocks.insert(name.clone(), loc);
                    max_vs_out = max_vs_out.max(loc + count);
                }
                let prefix = instance
                    .as_ref()
                    .map(|i| format!("{i}."))
                    .unwrap_or_default();
                let mut at = loc;
                for m in members {
                    rw.varyings.push(VaryingDecl {
                        stage: u.stage,
                        storage: *storage,
                        name: format!("{prefix}{}", m.name),
                        ty: format!("{}{}", m.ty_name, m.array),
                        location: at,
                        explicit,
                        span: Span::new(u.file, m.name_range.clone()),
                    });
                    at += type_locations(&m.ty_name, &m.array, &shapes, 0);
                }
                continue;
            }
            let Decl::Var {
                storage: storage @ (Storage::In | Storage::Out),
                stmt,
                head,
                ty,
                ty_name,
                declarators,
                legacy,
                ..
            } = d
            else {
                continue;
            };
            let ty_array = type_array(u.text, ty, ty_name);
            let count_of = |dd: &scan::Declarator| {
                type_locations(ty_name, &format!("{ty_array}{}", dd.array), &shapes, 0)
            };
            if let Some(l) = location_value(u.text, stmt) {
                if let Some(w) = legacy {
                    edits.push(Edit {
                        range: w.clone(),
                        anchor: w.start,
                        pieces: head_pieces(u.file, w, legacy, *storage),
                    });
                }
                let mut loc = l;
                for dd in declarators {
                    rw.varyings.push(VaryingDecl {
                        stage: u.stage,
                        storage: *storage,
                        name: dd.name.clone(),
                        ty: format!("{}{}", &u.text[ty.clone()], dd.array),
                        location: loc,
                        explicit: true,
                        span: Span::new(u.file, dd.name_range.clone()),
                    });
                    let count = count_of(dd);
                    if u.stage == Stage::Vertex && *storage == Storage::Out {
                        vs_out.insert(dd.name.clone(), loc);
                        max_vs_out = max_vs_out.max(loc + count);
                    }
                    loc += count;
                }
                continue;
            }
            let mut pieces = Vec::new();
            for dd in declarators {
                let count = count_of(dd);
                let linked = u.stage == Stage::Fragment && *storage == Storage::In;
                let loc = match vs_out.get(&dd.name) {
                    Some(&l) if linked => l,
                    _ => alloc(*storage, count),
                };
                if u.stage == Stage::Vertex && *storage == Storage::Out {
                    vs_out.insert(dd.name.clone(), loc);
                    max_vs_out = max_vs_out.max(loc + count);
                }
                rw.varyings.push(VaryingDecl {
                    stage: u.stage,
                    storage: *storage,
                    name: dd.name.clone(),
                    ty: format!("{}{}", &u.text[ty.clone()], dd.array),
                    location: loc,
                    explicit: false,
                    span: Span::new(u.file, dd.name_range.clone()),
                });
                pieces.push(Piece::Synth(format!("layout(location = {loc}) ")));
                pieces.extend(head_pieces(u.file, head, legacy, *storage));
                pieces.push(Piece::Synth(" ".into()));
                pieces.push(Piece::Copy(u.file, dd.range.clone()));
                pieces.push(Piece::Synth(";".into()));
            }
            edits.push(Edit {
                range: stmt.clone(),
                anchor: stmt.start,
                pieces,
            });
        }
        u.edits.extend(edits);
    }
}

/// The edit of an `in`/`out` interface block: its location written when `location` is given, and a
/// block with an instance name (`in VS_OUT { vec3 color; } fs_in;`) declared as a struct and a
/// variable of it (`struct VS_OUT { vec3 color; }; in VS_OUT fs_in;`). naga's GLSL reader declares
/// the members of every block as globals by their own names, instance name or not, so a member
/// would hide a global of the same name declared before the block (`out vec4 color;`) and take
/// its reads and writes; GL reaches such a member only as `fs_in.color`. naga gives a struct
/// variable the same IR as the block (the members flattened to consecutive locations). Arrays of
/// blocks are left as blocks.
fn interface_block_edit(
    file: FileId,
    text: &str,
    block: &Decl,
    location: Option<u32>,
) -> Option<Edit> {
    let Decl::Block {
        stmt,
        name_range,
        instance,
        instance_array,
        ..
    } = block
    else {
        return None;
    };
    let loc = location.map(|l| Piece::Synth(format!("layout(location = {l}) ")));
    let close = text[stmt.clone()].rfind('}').map(|c| stmt.start + c);
    let (Some(close), Some(_), true) = (close, instance, instance_array.is_empty()) else {
        return loc.map(|p| Edit {
            range: stmt.start..stmt.start,
            anchor: stmt.start,
            pieces: vec![p],
        });
    };
    let mut pieces = vec![
        Piece::Synth("struct ".into()),
        Piece::Copy(file, name_range.start..close + 1),
        Piece::Synth(";\n".into()),
    ];
    pieces.extend(loc);
    pieces.extend([
        Piece::Copy(file, stmt.start..name_range.start),
        Piece::Copy(file, name_range.clone()),
    ]);
    if !text[close + 1..].starts_with(char::is_whitespace) {
        pieces.push(Piece::Synth(" ".into()));
    }
    pieces.push(Piece::Copy(file, close + 1..stmt.end));
    Some(Edit {
        range: stmt.clone(),
        anchor: stmt.start,
        pieces,
    })
}

/// The array suffix written on a declaration's type (`[2]` in `vec3[2] a`), empty if none.
fn type_array<'t>(text: &'t str, ty: &Range<usize>, ty_name: &str) -> &'t str {
    text[ty.clone()].get(ty_name.len()..).unwrap_or("")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn db_with(files: &[(&str, &str)]) -> (SourceDb, Vec<(FileId, Stage)>) {
        let mut db = SourceDb::new();
        let ids = files
            .iter()
            .map(|(p, t)| {
                let id = db.add(Path::new(p), t.to_string());
                let stage = if p.ends_with(".vs") {
                    Stage::Vertex
                } else {
                    Stage::Fragment
                };
                (id, stage)
            })
            .collect();
        (db, ids)
    }

    #[test]
    fn loose_uniforms_become_one_block_shared_by_stages() {
        let (db, ids) = db_with(&[
            ("a.vs", "#version 330 core\nuniform mat4 MVP;\nin vec3 P;\nout vec3 c;\nvoid main(){ c = P; gl_Position = MVP * vec4(P,1); }\n"),
            ("a.fs", "#version 330 core\nuniform vec3 Ks;\nin vec3 c;\nout vec4 o;\nvoid main(){ o = vec4(c*Ks,1); }\n"),
        ]);
        let rw = rewrite_program(&db, &ids);
        assert!(rw.diagnostics.is_empty(), "{:?}", rw.diagnostics);
        let block = rw.default_block.unwrap();
        let names: Vec<_> = block.members.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["MVP", "Ks"]);
        for u in &rw.units {
            assert!(u.text.starts_with("#version 450 core"));
            assert!(
                u.text
                    .contains("uniform _DefaultUniforms {\nmat4 MVP;\nvec3 Ks;\n};"),
                "{}",
                u.text
            );
        }
        let fs = &rw.units[1];
        assert!(fs.text.contains("layout(location = 0) in vec3 c;"));
    }

    #[test]
    fn spans_map_back_through_synthesized_text() {
        let (db, ids) = db_with(&[(
            "a.fs",
            "#version 330 core\nuniform vec3 Ks;\nout vec4 o;\nvoid main(){ o = vec4(Ks, 1); }\n",
        )]);
        let rw = rewrite_program(&db, &ids);
        let u = &rw.units[0];
        // `Ks` inside the synthesized block maps to the student's declaration.
        let at = u.text.find("vec3 Ks;").unwrap() + 5;
        let span = u.map.map(at..at + 2).unwrap();
        assert_eq!(&db.text(span.file)[span.range], "Ks");
        // Text after the edits maps one to one.
        let at = u.text.find("main").unwrap();
        let span = u.map.map(at..at + 4).unwrap();
        assert_eq!(&db.text(span.file)[span.range], "main");
    }

    #[test]
    fn fragment_inputs_follow_vertex_outputs_by_name() {
        let (db, ids) = db_with(&[
            (
                "a.vs",
                "#version 330\nout vec3 a;\nout vec3 b;\nvoid main(){}\n",
            ),
            (
                "a.fs",
                "#version 330\nin vec3 b;\nin vec3 a;\nin vec3 z;\nvoid main(){}\n",
            ),
        ]);
        let rw = rewrite_program(&db, &ids);
        let loc = |stage, name: &str| {
            rw.varyings
                .iter()
                .find(|v| v.stage == stage && v.name == name)
                .unwrap()
                .location
        };
        assert_eq!(loc(Stage::Vertex, "a"), 0);
        assert_eq!(loc(Stage::Vertex, "b"), 1);
        assert_eq!(loc(Stage::Fragment, "b"), 1);
        assert_eq!(loc(Stage::Fragment, "a"), 0);
        assert!(loc(Stage::Fragment, "z") >= 2);
    }

    #[test]
    fn type_mismatch_between_stages() {
        let (db, ids) = db_with(&[
            ("a.vs", "#version 330\nuniform vec3 Ks;\nvoid main(){}\n"),
            ("a.fs", "#version 330\nuniform float Ks;\nvoid main(){}\n"),
        ]);
        let rw = rewrite_program(&db, &ids);
        assert_eq!(rw.diagnostics[0].code, "uniform-type-mismatch");
    }

    #[test]
    fn interface_blocks_link_by_block_name() {
        let (db, ids) = db_with(&[
            (
                "a.vs",
                "#version 330\nout vec3 c;\nout V { vec3 p; mat2 m; vec3 n; } vo;\nvoid main(){}\n",
            ),
            (
                "a.fs",
                "#version 330\nin V { vec3 p; mat2 m; vec3 n; } fi;\nin vec3 c;\nin vec3 z;\nvoid main(){}\n",
            ),
        ]);
        let rw = rewrite_program(&db, &ids);
        assert!(rw.diagnostics.is_empty(), "{:?}", rw.diagnostics);
        let loc = |stage, name: &str| {
            rw.varyings
                .iter()
                .find(|v| v.stage == stage && v.name == name)
                .unwrap()
                .location
        };
        assert_eq!(loc(Stage::Vertex, "c"), 0);
        assert_eq!(loc(Stage::Vertex, "vo.p"), 1);
        assert_eq!(loc(Stage::Vertex, "vo.m"), 2);
        assert_eq!(loc(Stage::Vertex, "vo.n"), 4);
        assert_eq!(loc(Stage::Fragment, "fi.p"), 1);
        assert_eq!(loc(Stage::Fragment, "fi.n"), 4);
        assert_eq!(loc(Stage::Fragment, "c"), 0);
        assert!(loc(Stage::Fragment, "z") >= 5);
        // Declared as a struct and a variable of it, so naga does not make the members globals.
        assert!(
            rw.units[1]
                .text
                .contains("struct V { vec3 p; mat2 m; vec3 n; };\nlayout(location = 1) in V fi;"),
            "{}",
            rw.units[1].text
        );
        assert!(rw.units[0].text.contains("layout(location = 1) out V vo;"));
    }

    #[test]
    fn gl_per_vertex_redeclaration_is_dropped() {
        let (db, ids) = db_with(&[(
            "a.vs",
            "#version 410\nout gl_PerVertex { vec4 gl_Position; };\nvoid main(){ gl_Position = vec4(0); }\n",
        )]);
        let rw = rewrite_program(&db, &ids);
        assert!(!rw.units[0].text.contains("gl_PerVertex"));
        assert!(rw.varyings.is_empty());
    }

    #[test]
    fn bool_uniforms_are_stored_as_uint_and_read_as_bool() {
        let (db, ids) = db_with(&[(
            "a.fs",
            "#version 330\nstruct S { bool b; };\nuniform bool b;\nuniform bvec2 v;\nuniform bool arr[2];\n\
             void main(){ S s; s.b = b; bool k = v.x; }\n",
        )]);
        let rw = rewrite_program(&db, &ids);
        let t = &rw.units[0].text;
        assert!(t.contains("uint b;\nuvec2 v;\nbool arr[2];"), "{t}");
        assert!(t.contains("s.b = bool(b); bool k = bvec2(v).x;"), "{t}");
        assert!(t.contains("struct S { bool b; };"), "{t}");
        // The block member keeps the declared type for the link check.
        let block = rw.default_block.unwrap();
        assert_eq!(block.members[0].ty, "bool");
    }

    #[test]
    fn a_parameter_or_local_shadows_a_bool_uniform_in_its_scope() {
        let (db, ids) = db_with(&[(
            "a.fs",
            "#version 330\nuniform bool b;\nfloat f(float b){ return b; }\nfloat g(bool b);\n\
             void main(){ f(b ? 1.0 : 0.0); { bool b = b; if (b) {} } for (int b = 0; b < 2; b++) k(b); if (b) {} }\n",
        )]);
        let rw = rewrite_program(&db, &ids);
        let t = &rw.units[0].text;
        assert!(t.contains("float f(float b){ return b; }"), "{t}");
        assert!(t.contains("f(bool(b) ? 1.0 : 0.0);"), "{t}");
        // A local's scope begins after its initializer.
        assert!(t.contains("{ bool b = bool(b); if (b) {} }"), "{t}");
        assert!(
            t.contains("for (int b = 0; b < 2; b++) k(b); if (bool(b)) {}"),
            "{t}"
        );
        // A second global declaration is an error; the rewrite leaves that file alone.
        let (db, ids) = db_with(&[(
            "a.fs",
            "#version 330\nuniform bool b;\nfloat b;\nvoid main(){ if (b) {} }\n",
        )]);
        let rw = rewrite_program(&db, &ids);
        assert!(rw.units[0].text.contains("if (b)"));
    }

    #[test]
    fn array_sizes_from_constants_are_written_as_values() {
        let (db, ids) = db_with(&[
            (
                "a.vs",
                "#version 330\nuniform mat4 MVP;\nvoid main(){ gl_Position = MVP[0]; }\n",
            ),
            (
                "a.fs",
                "#version 330\nconst int K = 1;\nstruct L { vec3 p[K]; };\nuniform vec3 c;\n#define MAX 2\n\
                 const int N = MAX * 2;\nuniform L lights[N];\nuniform vec3 d[MAX];\nout vec4 o;\nvoid main(){ o = vec4(c, 1); }\n",
            ),
        ]);
        let rw = rewrite_program(&db, &ids);
        assert!(rw.diagnostics.is_empty(), "{:?}", rw.diagnostics);
        for u in &rw.units {
            assert!(u.text.contains("L lights[4];\nvec3 d[2];\n"), "{}", u.text);
        }
        // The struct copied into the vertex stage has its size too; the value maps to the name.
        let vs = &rw.units[0];
        let at = vs.text.find("struct L { vec3 p[1]; };").unwrap() + 18;
        let span = vs.map.map(at..at + 1).unwrap();
        assert_eq!(
            &db.text(span.file)[span.range.start..span.range.start + 1],
            "K"
        );
        // Same size, spelled differently: no type mismatch.
        let (db, ids) = db_with(&[
            ("a.vs", "#version 330\nuniform vec3 d[2];\nvoid main(){}\n"),
            (
                "a.fs",
                "#version 330\n#define N 2\nuniform vec3 d[N];\nvoid main(){}\n",
            ),
        ]);
        assert!(rewrite_program(&db, &ids).diagnostics.is_empty());
    }

    #[test]
    fn a_byte_order_mark_is_a_warning_and_is_dropped() {
        let (db, ids) = db_with(&[(
            "a.fs",
            "\u{FEFF}#version 330 core\nuniform vec3 c;\nout vec4 o;\nvoid main(){ o = vec4(c, 1); }\n",
        )]);
        let rw = rewrite_program(&db, &ids);
        assert_eq!(rw.diagnostics.len(), 1);
        let d = &rw.diagnostics[0];
        assert_eq!((d.code, d.is_error()), ("encoding", false));
        assert_eq!(d.primary.as_ref().unwrap().range, 0..3);
        let u = &rw.units[0];
        assert!(u.text.starts_with("#version 450 core\n"), "{}", u.text);
        let at = u.text.find("main").unwrap();
        let span = u.map.map(at..at + 4).unwrap();
        assert_eq!(&db.text(span.file)[span.range], "main");
    }

    #[test]
    fn attribute_and_varying_read_as_in_and_out() {
        let (db, ids) = db_with(&[
            (
                "a.vs",
                "#version 330\nattribute vec3 P;\nvarying vec3 c;\nvoid main(){ c = P; }\n",
            ),
            ("a.fs", "#version 330\nvarying vec3 c;\nvoid main(){}\n"),
        ]);
        let rw = rewrite_program(&db, &ids);
        assert_eq!(rw.diagnostics.len(), 3);
        assert!(rw
            .diagnostics
            .iter()
            .all(|d| !d.is_error() && d.code == "deprecated"));
        assert!(rw.units[0].text.contains("layout(location = 0) in vec3 P;"));
        assert!(rw.units[0]
            .text
            .contains("layout(location = 0) out vec3 c;"));
        assert!(rw.units[1].text.contains("layout(location = 0) in vec3 c;"));
        let (db, ids) = db_with(&[("a.vs", "#version 420\nattribute vec3 P;\nvoid main(){}\n")]);
        assert!(rewrite_program(&db, &ids).diagnostics[0].is_error());
    }

    #[test]
    fn images_are_opaque() {
        for t in [
            "image2D",
            "iimage2D",
            "uimage3D",
            "sampler2D",
            "isampler2D",
            "texture2D",
            "atomic_uint",
        ] {
            assert!(is_opaque_type(t), "{t}");
        }
        for t in ["vec3", "int", "Light", "uint"] {
            assert!(!is_opaque_type(t), "{t}");
        }
    }

    #[test]
    fn location_counts() {
        let c = consts::Constants::of("#define N 2\nconst int M = N * 2;\n");
        assert_eq!(location_count("mat4", "", &c), 4);
        assert_eq!(location_count("vec3", "[3]", &c), 3);
        assert_eq!(location_count("mat3x2", "[2]", &c), 6);
        assert_eq!(location_count("vec3", "[M]", &c), 4);
        assert_eq!(location_count("vec3", "[N + 1]", &c), 3);
    }
}
