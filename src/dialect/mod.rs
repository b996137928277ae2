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
//!
//! The passes live in their own files: `span_map` (edits and the map back), `legacy` (older
//! GLSL), `uniforms` (the default block and bindings), `samplers` (combined samplers), `varyings`
//! (locations), `reads` (finding the reads of a global); this file reads each file's version and
//! runs them in order.

pub mod consts;
mod legacy;
mod reads;
mod samplers;
pub mod scan;
mod span_map;
mod uniforms;
mod varyings;
pub mod wgsl;

use crate::diagnostics::{Diagnostic, FileId, SourceDb, Span};
use crate::source::Stage;
use legacy::{es_float_precision, is_es, legacy_builtins, legacy_storage, pre_130_storage};
use reads::Brackets;
use samplers::{plan_struct_samplers, rewrite_samplers};
use scan::Decl;
use span_map::{apply, insert, Edit, Piece};
use uniforms::rewrite_uniforms;
use varyings::{interface_block_edit, rewrite_varyings};

pub(crate) use legacy::{ES_100, ES_300};
pub(crate) use samplers::{split_sampler, MAX_SAMPLERS, SAMPLER_GROUP};
pub use span_map::SpanMap;

/// Name of the synthesized block for loose uniforms (an identifier no course shader uses).
pub(crate) const DEFAULT_BLOCK: &str = "_DefaultUniforms";

/// Names of the padding members the default block gets around small structs (std140).
pub(crate) const PAD_PREFIX: &str = "_shadecheck_pad";

/// Whether a block member is padding the dialect added.
pub(crate) fn is_padding(name: &str) -> bool {
    name.starts_with(PAD_PREFIX)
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
pub(crate) struct Rewritten {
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
pub(crate) struct Rewrite {
    pub units: Vec<Rewritten>,
    pub default_block: Option<DefaultBlock>,
    pub varyings: Vec<VaryingDecl>,
    pub diagnostics: Vec<Diagnostic>,
    /// Globals the dialect made from sampler members of uniform structs, with the GL name they
    /// stand for (`material_diffuse` for `material.diffuse`).
    pub sampler_names: Vec<(String, String)>,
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
pub(crate) fn rewrite_program(db: &SourceDb, files: &[(FileId, Stage)]) -> Rewrite {
    let mut rw = Rewrite::default();
    let mut units: Vec<Unit> = Vec::new();
    for &(file, stage) in files {
        units.extend(read_unit(db, file, stage, &mut rw.diagnostics));
    }
    // Vertex first, as a GL linker sees the pipeline.
    units.sort_by_key(|u| u.stage);

    for u in &mut units {
        interface_block_edits(u);
        if let Flavor::Gl { version } = u.flavor {
            rewrite_gl_unit(u, version, &mut rw.diagnostics);
        } else {
            require_vulkan_locations(u, &mut rw.diagnostics);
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

/// Lexes and scans one file and reads its version, with the edit dropping a byte-order mark.
/// `None` (reported) for a version shadecheck does not read, or for more than [`MAX_SAMPLERS`]
/// samplers.
fn read_unit<'a>(
    db: &'a SourceDb,
    file: FileId,
    stage: Stage,
    diags: &mut Vec<Diagnostic>,
) -> Option<Unit<'a>> {
    let text = db.text(file);
    let toks = scan::lex(text);
    let tree = Brackets::of(&toks);
    let scan = scan::scan_tokens(text, &toks);
    let flavor = read_flavor(file, text, &scan, diags)?;
    if let Some(d) = too_many_samplers(file, &scan) {
        diags.push(d);
        return None;
    }
    let edits = drop_byte_order_mark(file, text, diags);
    Some(Unit {
        file,
        stage,
        text,
        toks,
        tree,
        scan,
        flavor,
        edits,
    })
}

/// How a file's `#version` directive is read: the GL dialect (desktop 1.10 to 4.30, GLSL ES 1.00
/// and 3.00, and a file without `#version`, with a warning, as GLSL ES 1.00) or Vulkan-style
/// (440 to 460). `None`, with an error, for any other version.
fn read_flavor(
    file: FileId,
    text: &str,
    scan: &scan::Scan,
    diags: &mut Vec<Diagnostic>,
) -> Option<Flavor> {
    let flavor = match &scan.version {
        None => {
            // GLSL ES 1.00 is what WebGL 1 and glslang read a file without `#version` as.
            let at = if text.starts_with('\u{FEFF}') { 3 } else { 0 };
            diags.push(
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
    match flavor {
        Ok(f) => Some(f),
        Err(v) => {
            diags.push(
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
            None
        }
    }
}

/// The `too-large` error for a file declaring more than [`MAX_SAMPLERS`] combined samplers
/// (struct members included).
fn too_many_samplers(file: FileId, scan: &scan::Scan) -> Option<Diagnostic> {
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
    if samplers <= MAX_SAMPLERS {
        return None;
    }
    // naga's reader takes time quadratic in the number of texture globals.
    Some(
        Diagnostic::error(
            "too-large",
            format!("{samplers} samplers declared; shadecheck reads at most {MAX_SAMPLERS} per file"),
        )
        .with_span(Span::new(file, 0..0), "")
        .with_note("GL guarantees 16 texture units per stage and 80 in all (GL 4.x); real drivers give at most a few hundred"),
    )
}

/// The edit dropping a UTF-8 byte-order mark at the start of the file, with its `encoding`
/// warning; none without one.
fn drop_byte_order_mark(file: FileId, text: &str, diags: &mut Vec<Diagnostic>) -> Vec<Edit> {
    let mut edits = Vec::new();
    if text.starts_with('\u{FEFF}') {
        // Editors on Windows write one; GL drivers differ, naga's preprocessor rejects it.
        let bom = 0..'\u{FEFF}'.len_utf8();
        diags.push(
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
    edits
}

/// Drops a redeclared `out gl_PerVertex { vec4 gl_Position; };`, which redeclares built-ins naga
/// already has (naga would read it as a user block, and see no position written); in a
/// Vulkan-style file, writes its other interface blocks as [`interface_block_edit`] does (GL files
/// get theirs with the locations, in `rewrite_varyings`).
fn interface_block_edits(u: &mut Unit) {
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
}

/// The per-file rules of the GL dialect: legacy storage words, the `#version` line read as 450,
/// GLSL ES's float precision, pre-1.30 storage, and the legacy built-ins.
fn rewrite_gl_unit(u: &mut Unit, version: u16, diags: &mut Vec<Diagnostic>) {
    legacy_storage(u, version, diags);
    rewrite_version_line(u, version);
    if is_es(version) && u.stage == Stage::Fragment {
        diags.extend(es_float_precision(u));
    }
    if version < 130 {
        diags.extend(pre_130_storage(u));
    }
    legacy_builtins(u, version);
}

/// The `#version` line as naga reads it, version 450 (a file without one gets `#version 450
/// core` first).
fn rewrite_version_line(u: &mut Unit, version: u16) {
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
}

/// Vulkan-style GLSL needs `layout(location = N)` on every `in`/`out` (variable or block): naga
/// would silently give all of them location 0, so one without is a `location` error.
fn require_vulkan_locations(u: &Unit, diags: &mut Vec<Diagnostic>) {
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
        if !has(layout_idents, "location") {
            diags.push(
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

fn binding_value(text: &str, d: &Decl) -> Option<u32> {
    let stmt = match d {
        Decl::Var { stmt, .. } | Decl::Block { stmt, .. } => stmt,
        _ => return None,
    };
    layout_value(text, stmt, "binding")
}

/// The number a layout qualifier gives `key` in `text[range]` (`location = 3`, `binding = 1`).
fn layout_value(text: &str, range: &std::ops::Range<usize>, key: &str) -> Option<u32> {
    let s = &text[range.clone()];
    let at = s.find(key)?;
    let rest = s[at + key.len()..]
        .trim_start()
        .strip_prefix('=')?
        .trim_start();
    rest.chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .ok()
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
}
