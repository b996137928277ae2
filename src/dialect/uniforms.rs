//! Loose uniforms and the bindings GL leaves unwritten.
//!
//! In: the GL units of a program (vertex first) and, per struct, the sampler members
//! [`super::samplers`] took out of it. Out: per unit, edits that drop each loose non-opaque uniform
//! and declare the program's one [`DEFAULT_BLOCK`] (std140, group 0; the same members in every
//! stage, after the struct types they use, with [`PAD_PREFIX`] members around small structs),
//! that write a binding on each opaque uniform and uniform/buffer block without one, and that read
//! a bool uniform as `bool(...)` (stored as `uint`); and the program's [`DefaultBlock`]. Rules:
//! synthesized bindings avoid the explicit ones and are the same for the same name in every
//! stage; one uniform name has one type in the program (`uniform-type-mismatch`); initializers
//! are ignored (`uniform-initializer`); `push_constant` blocks are Vulkan-only (`vulkan-only`).

use std::collections::{BTreeMap, HashMap, HashSet};
use std::ops::Range;

use super::reads::{no_reads, wrap_reads};
use super::scan::{self, Decl};
use super::span_map::{insert, Edit, Piece};
use super::{
    binding_value, consts, has, DefaultBlock, DefaultMember, Rewrite, Storage, Unit, DEFAULT_BLOCK,
    PAD_PREFIX,
};
use crate::diagnostics::{Diagnostic, FileId, Span};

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

/// Moves the program's loose uniforms into the default block and writes the bindings GL leaves
/// unwritten (see the module doc): the steps below, over the program's GL units.
pub(super) fn rewrite_uniforms<'a>(
    units: &mut [Unit<'a>],
    gl: &[usize],
    struct_skips: &HashMap<String, Vec<Range<usize>>>,
    rw: &mut Rewrite,
) {
    let mut next_free = FreeBindings::new(explicit_bindings(units, gl));
    let texts: HashMap<FileId, &'a str> =
        gl.iter().map(|&i| (units[i].file, units[i].text)).collect();
    let consts: HashMap<FileId, consts::Constants> = gl
        .iter()
        .map(|&i| {
            let u = &units[i];
            (u.file, consts::Constants::from_tokens(u.text, &u.toks))
        })
        .collect();
    let loose = collect_loose_uniforms(units, gl, &consts, rw);

    let default_binding = if loose.members.is_empty() {
        None
    } else {
        Some(next_free.take())
    };
    let mut named_bindings: BTreeMap<String, u32> = BTreeMap::new();
    for &i in gl {
        let u = &mut units[i];
        let (mut edits, first_loose) = binding_edits(u, &mut named_bindings, &mut next_free, rw);
        if let (Some(at), Some(binding)) = (first_loose, default_binding) {
            edits.push(default_block_edit(
                u,
                at,
                binding,
                &loose,
                struct_skips,
                &texts,
                &consts,
            ));
        }
        // Reads of a bool uniform become `bool(b)`, as its member is stored as `uint`.
        let skipped = no_reads(&edits, &u.scan);
        // Every stage's copy of the block stores the member as `uint`.
        let bools: HashMap<&str, (String, String)> = loose
            .members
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
            members: loose.members,
        });
    }
}

/// Program-wide: the explicit bindings in use, so synthesized ones avoid them.
fn explicit_bindings(units: &[Unit], gl: &[usize]) -> Vec<u32> {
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
    used
}

/// Synthesized bindings: the lowest ones no explicit binding takes, in the order asked for.
struct FreeBindings {
    used: Vec<u32>,
    next: u32,
}

impl FreeBindings {
    fn new(used: Vec<u32>) -> Self {
        FreeBindings { used, next: 0 }
    }

    fn take(&mut self) -> u32 {
        while self.used.contains(&self.next) {
            self.next += 1;
        }
        self.next += 1;
        self.next - 1
    }
}

/// The program's loose uniforms, collected over its GL units, and the struct types they may use.
#[derive(Default)]
struct LooseUniforms {
    /// Members of the default block, program-wide, in first-declaration order.
    members: Vec<DefaultMember>,
    /// Per member, its first declaration: (file, type, declarator).
    member_src: Vec<(FileId, Range<usize>, Range<usize>)>,
    /// The members' types with array sizes evaluated, for the type check across stages.
    resolved_ty: Vec<String>,
    by_name: HashMap<String, usize>,
    /// Each struct type's first declaration.
    struct_src: HashMap<String, (FileId, Range<usize>)>,
    /// Structs of scalars and vec2s only (samplers moved out): naga lays them out 4- or
    /// 8-aligned even in a std140 block, where GL rounds a struct's alignment and size up to 16
    /// (and naga's validator then refuses the block); the block pads around members of these
    /// types.
    small_structs: HashSet<String>,
}

/// Every loose non-opaque uniform of the program as a default-block member (one per name), and
/// every struct declaration; reports a name declared with two types (`uniform-type-mismatch`)
/// and each initializer (`uniform-initializer`, ignored).
fn collect_loose_uniforms(
    units: &[Unit],
    gl: &[usize],
    consts: &HashMap<FileId, consts::Constants>,
    rw: &mut Rewrite,
) -> LooseUniforms {
    let mut loose = LooseUniforms::default();
    for &i in gl {
        let u = &units[i];
        for d in &u.scan.decls {
            match d {
                Decl::Struct {
                    name,
                    stmt,
                    members: fields,
                } => {
                    loose
                        .struct_src
                        .entry(name.clone())
                        .or_insert((u.file, stmt.clone()));
                    if is_small_struct(fields) {
                        loose.small_structs.insert(name.clone());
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
                        add_loose_uniform(&mut loose, u, ty, dd, &consts[&u.file], rw);
                    }
                }
                _ => {}
            }
        }
    }
    loose
}

/// Whether a struct has only scalar and vec2 members besides its opaque ones (see
/// [`LooseUniforms::small_structs`]).
fn is_small_struct(fields: &[scan::Member]) -> bool {
    fields
        .iter()
        .filter(|f| !is_opaque_type(&f.ty_name))
        .all(|f| {
            matches!(
                f.ty_name.as_str(),
                "float" | "int" | "uint" | "bool" | "vec2" | "ivec2" | "uvec2" | "bvec2"
            )
        })
}

/// One declarator of a loose uniform: a new member, or the stage added to the member of that
/// name (an error where its type differs); an initializer is reported as ignored.
fn add_loose_uniform(
    loose: &mut LooseUniforms,
    u: &Unit,
    ty: &Range<usize>,
    dd: &scan::Declarator,
    c: &consts::Constants,
    rw: &mut Rewrite,
) {
    let full_ty = format!("{}{}", &u.text[ty.clone()], dd.array);
    let resolved = format!(
        "{}{}",
        resolved_text(u.file, u.text, c, ty.clone()).1,
        resolved_text(u.file, u.text, c, dd.name_range.end..dd.range.end).1
    );
    let span = Span::new(u.file, dd.name_range.clone());
    if let Some(&k) = loose.by_name.get(&dd.name) {
        let m = &mut loose.members[k];
        if normalize_ty(&loose.resolved_ty[k]) != normalize_ty(&resolved) {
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
                .with_note(
                    "GL links loose uniforms by name: one name has one type in the whole program",
                ),
            );
        }
        if !m.stages.contains(&u.stage) {
            m.stages.push(u.stage);
        }
        m.initialized |= dd.init.is_some();
    } else {
        loose.by_name.insert(dd.name.clone(), loose.members.len());
        loose.members.push(DefaultMember {
            name: dd.name.clone(),
            ty: full_ty,
            decl: span,
            stages: vec![u.stage],
            initialized: dd.init.is_some(),
        });
        loose
            .member_src
            .push((u.file, ty.clone(), dd.range.clone()));
        loose.resolved_ty.push(resolved);
    }
    if let Some(init) = &dd.init {
        rw.diagnostics.push(
            Diagnostic::warning(
                "uniform-initializer",
                format!("the initializer of uniform `{}` is ignored", dd.name),
            )
            .with_span(Span::new(u.file, init.clone()), "ignored")
            .with_note(
                "naga has no uniform initializers; the host's value is used (0 when it sets none)",
            ),
        );
    }
}

/// One unit's declaration edits: each loose uniform's declaration dropped, a binding written on
/// each opaque uniform and uniform/buffer block without one (the same for a name in every
/// stage); a `push_constant` block is an error. Returns the edits and where the first loose
/// uniform was declared.
fn binding_edits(
    u: &Unit,
    named_bindings: &mut BTreeMap<String, u32>,
    next_free: &mut FreeBindings,
    rw: &mut Rewrite,
) -> (Vec<Edit>, Option<usize>) {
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
                            .or_insert_with(|| next_free.take());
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
                    .or_insert_with(|| next_free.take());
                edits.push(insert(stmt.start, format!("layout(binding = {b}) ")));
            }
            _ => {}
        }
    }
    (edits, first_loose)
}

/// The default block as one unit declares it, at its first loose uniform (`at`) or after the
/// struct types its members use where this file declares them; struct types declared only in
/// another file are copied in first (without the sampler members moved out of them).
fn default_block_edit(
    u: &Unit,
    mut at: usize,
    binding: u32,
    loose: &LooseUniforms,
    struct_skips: &HashMap<String, Vec<Range<usize>>>,
    texts: &HashMap<FileId, &str>,
    consts: &HashMap<FileId, consts::Constants>,
) -> Edit {
    let (members, member_src) = (&loose.members, &loose.member_src);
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
    for (m, (_, _, _)) in members.iter().zip(member_src) {
        let base = m.ty.split('[').next().unwrap_or("").trim().to_string();
        if is_builtin_type(&base) {
            continue;
        }
        if let Some(r) = local_structs.get(base.as_str()) {
            if r.start > at {
                at = r.end;
            }
        } else if let Some((f, r)) = loose.struct_src.get(&base) {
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
    for ((file, ty, decl), m) in member_src.iter().zip(members) {
        let (text, c) = (texts[file], &consts[file]);
        let base = m.ty.split('[').next().unwrap_or("").trim();
        let small = loose.small_structs.contains(base);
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
    Edit {
        range: at..at,
        anchor: at,
        pieces,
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
