//! GL's combined samplers (`sampler2D`), which naga's GLSL reader does not have.
//!
//! In: the GL units of a program (vertex first). Out: edits that split each loose combined
//! sampler uniform into a texture and a sampler in [`SAMPLER_GROUP`] (GL texture unit `u`: the
//! texture at binding `2u`, the sampler at `2u + 1`), split sampler parameters and pass both
//! halves at each call, join the halves again at every read (`sampler2D(t, t_sampler)`), and move
//! the sampler members of uniform structs out to globals of their own (`material_diffuse`, with
//! the GL name `material.diffuse` it stands for). Rules: a unit is the `layout(binding = N)`
//! written on the declaration, otherwise the next one not taken, in declaration order over the
//! program (one unit per name across stages); arrays of samplers, and structs used other than as
//! the type of non-array uniforms, are left as written (naga reports them); at most
//! [`MAX_SAMPLERS`] per file.

use std::collections::HashMap;
use std::ops::Range;

use super::reads::{no_reads, wrap_reads};
use super::scan::{self, Decl};
use super::span_map::{insert, Edit, Piece};
use super::{binding_value, has, Storage, Unit};

/// Combined samplers per file, at most (declared, struct members included).
pub(crate) const MAX_SAMPLERS: usize = 256;

/// The bind group of the textures and samplers split from GL's combined samplers (group 0 holds
/// the uniform blocks).
pub(crate) const SAMPLER_GROUP: u32 = 1;

/// A combined sampler type of GL, as naga's separate texture and sampler types: `(texture type,
/// sampler type)`; the combined name is the constructor that joins them at each use
/// (`sampler2D(tex, smp)`). `None` for the types naga cannot split (buffers, rectangles).
pub(crate) fn split_sampler(ty_name: &str) -> Option<(String, &'static str)> {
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
pub(super) fn rewrite_samplers(units: &mut [Unit], gl: &[usize], pending: &[StructSampler]) {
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

/// A sampler member of a uniform struct, moved out to globals of its own.
pub(super) struct StructSampler {
    /// Index of the unit (file) it is declared in.
    unit: usize,
    /// Where its texture and sampler are declared: before the uniform's declaration.
    at: usize,
    /// The global's name (`material_diffuse`).
    global: String,
    ty_name: String,
}

#[derive(Default)]
pub(super) struct StructSamplers {
    /// Per struct, the member statements taken out of its declaration (in the file declaring it).
    pub(super) skips: HashMap<String, Vec<Range<usize>>>,
    pub(super) pending: Vec<StructSampler>,
    pub(super) names: Vec<(String, String)>,
}

/// GL allows combined samplers as members of a uniform struct (LearnOpenGL's `struct Material {
/// sampler2D diffuse; sampler2D specular; float shininess; }; uniform Material material;`);
/// naga has neither combined samplers nor opaque struct members. Where a struct with sampler
/// members is used only as the type of non-array uniforms, its sampler members are taken out of
/// it (a struct left empty is removed with its uniforms) and each `material.diffuse` becomes a
/// texture and sampler pair of globals (`material_diffuse`, declared by [`rewrite_samplers`]),
/// every read `material.diffuse` written `sampler2D(material_diffuse, material_diffuse_sampler)`.
/// Reflection shows the GL name (`material.diffuse`).
pub(super) fn plan_struct_samplers(units: &mut [Unit], gl: &[usize]) -> StructSamplers {
    let mut out = StructSamplers::default();
    for &i in gl {
        let u = &mut units[i];
        for (sname, stmt, members) in structs_with_samplers(u) {
            let uniforms = uniforms_of_type(u, &sname);
            if !used_only_as_uniforms(u, &sname, &stmt, &uniforms) {
                continue; // naga reports the sampler member
            }
            let samplers: Vec<&scan::Member> = members
                .iter()
                .filter(|m| m.array.is_empty() && split_sampler(&m.ty_name).is_some())
                .collect();
            let cut = member_statements(&u.toks, &samplers);
            let emptied = samplers.len() == members.len();
            if emptied {
                remove_struct(u, &sname, &stmt, &uniforms);
            } else {
                remove_members(u, &sname, &cut);
                out.skips.insert(sname.clone(), cut);
            }
            move_to_globals(u, i, &uniforms, &samplers, &mut out);
        }
    }
    out
}

/// The unit's struct declarations with a (non-array) sampler member: name, statement, members.
fn structs_with_samplers(u: &Unit) -> Vec<(String, Range<usize>, Vec<scan::Member>)> {
    u.scan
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
        .collect()
}

/// The unit's uniform declarations of struct type `sname` whose type has no array suffix:
/// statement and declarators.
fn uniforms_of_type(u: &Unit, sname: &str) -> Vec<(Range<usize>, Vec<scan::Declarator>)> {
    let text = u.text;
    u.scan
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
        .collect()
}

/// Whether every use of the struct's name (outside its own declaration) is the type of one of
/// `uniforms`, none of them an array, and there is at least one.
fn used_only_as_uniforms(
    u: &Unit,
    sname: &str,
    stmt: &Range<usize>,
    uniforms: &[(Range<usize>, Vec<scan::Declarator>)],
) -> bool {
    use scan::TokKind::Ident;
    let text = u.text;
    // Every use of the struct's name must be a non-array uniform's type.
    let other_use = u.toks.iter().any(|t| {
        t.kind == Ident
            && text[t.range.clone()] == *sname
            && !(stmt.start <= t.range.start && t.range.end <= stmt.end)
            && !uniforms
                .iter()
                .any(|(r, _)| r.start <= t.range.start && t.range.end <= r.end)
    });
    let arrays = uniforms
        .iter()
        .any(|(_, dds)| dds.iter().any(|dd| !dd.array.is_empty()));
    !(other_use || arrays || uniforms.is_empty())
}

/// Each sampler member's statement: from after the previous `;` or `{` to its `;`.
fn member_statements(toks: &[scan::Token], samplers: &[&scan::Member]) -> Vec<Range<usize>> {
    use scan::TokKind::Punct;
    let mut cut: Vec<Range<usize>> = Vec::new();
    for m in samplers {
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
    cut
}

/// A struct of sampler members only: dropped with its uniforms, from the text and the scan.
fn remove_struct(
    u: &mut Unit,
    sname: &str,
    stmt: &Range<usize>,
    uniforms: &[(Range<usize>, Vec<scan::Declarator>)],
) {
    u.edits.push(Edit {
        range: stmt.clone(),
        anchor: stmt.start,
        pieces: vec![],
    });
    for (r, _) in uniforms {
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
}

/// The sampler members' statements (`cut`) dropped from the struct's declaration, and the
/// members from the scan.
fn remove_members(u: &mut Unit, sname: &str, cut: &[Range<usize>]) {
    for r in cut {
        u.edits.push(Edit {
            range: r.clone(),
            anchor: r.start,
            pieces: vec![],
        });
    }
    for d in &mut u.scan.decls {
        if let Decl::Struct { name, members, .. } = d {
            if *name == sname {
                members.retain(|m| !(m.array.is_empty() && split_sampler(&m.ty_name).is_some()));
            }
        }
    }
}

/// Per uniform of the struct and sampler member, the global it becomes (`material_diffuse`,
/// declared by [`rewrite_samplers`] before the uniform of unit `i`), its GL name, and each read
/// `material.diffuse` (not `y.material.diffuse`) written `sampler2D(material_diffuse,
/// material_diffuse_sampler)`.
fn move_to_globals(
    u: &mut Unit,
    i: usize,
    uniforms: &[(Range<usize>, Vec<scan::Declarator>)],
    samplers: &[&scan::Member],
    out: &mut StructSamplers,
) {
    use scan::TokKind::{Ident, Punct};
    let toks = &u.toks;
    let text = u.text;
    let word = |k: usize| {
        toks.get(k)
            .filter(|t| t.kind == Ident)
            .map(|t| &text[t.range.clone()])
    };
    for (r, dds) in uniforms {
        for dd in dds {
            for m in samplers {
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
                    let inside = uniforms
                        .iter()
                        .any(|(r, _)| r.start <= toks[k].range.start && toks[k].range.end <= r.end);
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
