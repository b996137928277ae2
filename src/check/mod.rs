//! Link checks between the stages of a validated program.
//!
//! In: a [`front::Program`]. Out: diagnostics. Rules (what a GL linker or wgpu's pipeline
//! creation refuses): every fragment input at a location must be written by a vertex output at
//! that location, with the same type and the same interpolation and sampling (`varying-mismatch`,
//! naming both sides). A vertex output nobody reads is fine (GL allows it).
//!
//! Stages are linked per pipeline ([`pipelines`]), not across every entry point of a file: a WGSL
//! file can hold several (a shadow pass's vertex-only `vs_bake` next to the forward pass's
//! `vs_main`/`fs_main`). A fragment entry point pairs with the one vertex entry point when there is
//! one; else with those whose names match its own once the stage word is taken off
//! (`vs_main`/`fs_main`, `vert_sky`/`frag_sky`, `mainVS`/`mainFS`); else with those whose outputs
//! feed every input it reads (same location and type); else with the one that feeds the most of
//! them, so a real mismatch is still reported, naming the pair. An entry point that pairs with
//! none is a pipeline of its own, as is each compute entry point.
//!
//! It also owns the one entry-point interface walker: [`arguments`] and [`result`] give each
//! argument and the result as a [`Slot`] (bound, a struct member by member, or unbound), which
//! [`inputs`]/[`outputs`] (varyings for link, reflect and render) and lint's dataflow read.

use crate::diagnostics::{Diagnostic, Span};
use crate::dialect::Storage;
use crate::front::{EntryRef, Program, Unit};
use crate::source::{Language, Stage};

/// A user-defined varying of an entry point.
#[derive(Debug, Clone)]
pub(crate) struct Io {
    pub name: String,
    pub location: u32,
    pub ty: naga::Handle<naga::Type>,
    pub interpolation: Option<naga::Interpolation>,
    pub sampling: Option<naga::Sampling>,
    /// The struct it is a member of, if it is one.
    pub owner: Option<naga::Handle<naga::Type>>,
}

/// A value an entry point's interface binds: an argument (or the result) with a binding, or a
/// member with a binding of a struct argument (or result).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bound<'m> {
    /// The argument's or member's name; empty for the result and unnamed arguments.
    pub(crate) name: &'m str,
    pub(crate) ty: naga::Handle<naga::Type>,
    pub(crate) binding: &'m naga::Binding,
    /// The struct it is a member of, if it is one.
    pub(crate) owner: Option<naga::Handle<naga::Type>>,
}

/// An entry point's argument or result, as its bindings make it.
#[derive(Debug, Clone)]
pub(crate) enum Slot<'m> {
    /// Bound itself.
    Bound(Bound<'m>),
    /// An unbound struct: its members in order, `None` for one without a binding.
    Struct(Vec<Option<Bound<'m>>>),
    /// No binding, and not a struct.
    Unbound,
}

impl<'m> Slot<'m> {
    fn of(
        module: &'m naga::Module,
        name: Option<&'m String>,
        ty: naga::Handle<naga::Type>,
        binding: Option<&'m naga::Binding>,
    ) -> Slot<'m> {
        if let Some(binding) = binding {
            return Slot::Bound(Bound {
                name: name.map_or("", String::as_str),
                ty,
                binding,
                owner: None,
            });
        }
        match &module.types[ty].inner {
            naga::TypeInner::Struct { members, .. } => Slot::Struct(
                members
                    .iter()
                    .map(|m| {
                        Some(Bound {
                            name: m.name.as_deref().unwrap_or(""),
                            ty: m.ty,
                            binding: m.binding.as_ref()?,
                            owner: Some(ty),
                        })
                    })
                    .collect(),
            ),
            _ => Slot::Unbound,
        }
    }

    /// Every bound value in it, in order.
    pub(crate) fn bound(&self) -> impl Iterator<Item = Bound<'m>> + '_ {
        let (one, members) = match self {
            Slot::Bound(b) => (Some(*b), &[][..]),
            Slot::Struct(m) => (None, &m[..]),
            Slot::Unbound => (None, &[][..]),
        };
        one.into_iter().chain(members.iter().flatten().copied())
    }
}

/// The entry point's arguments, in order.
pub(crate) fn arguments<'m>(module: &'m naga::Module, ep: &'m naga::EntryPoint) -> Vec<Slot<'m>> {
    ep.function
        .arguments
        .iter()
        .map(|a| Slot::of(module, a.name.as_ref(), a.ty, a.binding.as_ref()))
        .collect()
}

/// The entry point's result, if it returns one.
pub(crate) fn result<'m>(module: &'m naga::Module, ep: &'m naga::EntryPoint) -> Option<Slot<'m>> {
    let r = ep.function.result.as_ref()?;
    Some(Slot::of(module, None, r.ty, r.binding.as_ref()))
}

/// The location-bound ones of `bound`, as varyings.
fn varyings<'m>(bound: impl Iterator<Item = Bound<'m>>) -> Vec<Io> {
    bound
        .filter_map(|b| match *b.binding {
            naga::Binding::Location {
                location,
                interpolation,
                sampling,
                ..
            } => Some(Io {
                name: b.name.to_string(),
                location,
                ty: b.ty,
                interpolation,
                sampling,
                owner: b.owner,
            }),
            _ => None,
        })
        .collect()
}

/// Location-bound inputs of an entry point.
pub(crate) fn inputs(module: &naga::Module, ep: &naga::EntryPoint) -> Vec<Io> {
    let args = arguments(module, ep);
    varyings(args.iter().flat_map(Slot::bound))
}

/// Location-bound outputs of an entry point.
pub(crate) fn outputs(module: &naga::Module, ep: &naga::EntryPoint) -> Vec<Io> {
    let result = result(module, ep);
    varyings(result.iter().flat_map(Slot::bound))
}

/// The type as the stage's own language writes it.
pub(crate) fn type_name(unit: &Unit, ty: naga::Handle<naga::Type>) -> String {
    crate::ir::type_name(&unit.module, ty, unit.language == Language::Glsl)
}

/// Where a varying is declared in the user's file, and the name the user gave it.
fn locate(program: &Program, e: EntryRef, storage: Storage, io: &Io) -> (String, Option<Span>) {
    let unit = &program.units[e.unit];
    if unit.language == Language::Glsl {
        if let Some(v) = program
            .varyings
            .iter()
            .find(|v| v.stage == e.stage && v.storage == storage && v.location == io.location)
        {
            return (v.name.clone(), Some(v.span.clone()));
        }
    }
    let needle = format!("@location({})", io.location);
    // Where to look: the struct it is a member of, or the entry point's own signature.
    let range = match io.owner {
        Some(ty) => unit.module.types.get_span(ty).to_range(),
        None => signature(&unit.text, &program.entry_point(e).name),
    }
    .unwrap_or(0..unit.text.len());
    let found = unit
        .text
        .get(range.clone())
        .and_then(|t| t.find(&needle))
        .map(|at| range.start + at)
        .or_else(|| unit.text.find(&needle));
    // In rewritten pre-2022 WGSL the `@` is synthesized: point at what the user wrote after it.
    let span = found.and_then(|at| {
        let s = unit.map.map(at..at + needle.len())?;
        if s.range.is_empty() {
            unit.map.map(at + 1..at + needle.len())
        } else {
            Some(s)
        }
    });
    (io.name.clone(), span)
}

/// The byte range of WGSL function `name`'s signature (`fn name(...) -> ...`, up to its `{`).
fn signature(text: &str, name: &str) -> Option<std::ops::Range<usize>> {
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    text.match_indices(name).find_map(|(at, _)| {
        let before = text[..at].trim_end();
        let after = text[at + name.len()..].trim_start();
        let is_fn = before.ends_with("fn")
            && !before[..before.len() - 2].ends_with(ident)
            && before.len() < at
            && after.starts_with('(');
        is_fn.then(|| at..text[at..].find('{').map_or(text.len(), |e| at + e))
    })
}

fn interp_word(i: Option<naga::Interpolation>, s: Option<naga::Sampling>) -> String {
    let i = match i {
        Some(naga::Interpolation::Flat) => "flat",
        Some(naga::Interpolation::Linear) => "noperspective",
        Some(naga::Interpolation::Perspective) | None => "smooth",
        Some(naga::Interpolation::PerVertex) => "per-vertex",
    };
    match s {
        Some(naga::Sampling::Centroid) => format!("{i} centroid"),
        Some(naga::Sampling::Sample) => format!("{i} sample"),
        _ => i.to_string(),
    }
}

fn same_type(
    a: &Unit,
    at: naga::Handle<naga::Type>,
    b: &Unit,
    bt: naga::Handle<naga::Type>,
) -> bool {
    use naga::TypeInner as T;
    match (&a.module.types[at].inner, &b.module.types[bt].inner) {
        (
            T::Array {
                base: ab,
                size: asz,
                ..
            },
            T::Array {
                base: bb,
                size: bsz,
                ..
            },
        ) => asz == bsz && same_type(a, *ab, b, *bb),
        (x, y) => x == y,
    }
}

fn attach(d: Diagnostic, span: Option<Span>, msg: String, fallback_file: usize) -> Diagnostic {
    match span {
        Some(s) => d.with_span(s, msg),
        None => d.in_file(fallback_file),
    }
}

/// Why a pipeline's entry points were put together.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Pairing {
    /// The program has one vertex entry point.
    Only,
    /// The names match but for the stage word (`vs_main`, `fs_main`).
    Name,
    /// The vertex outputs feed every fragment input.
    Interface,
    /// No vertex entry point feeds every input: the one that feeds the most.
    Closest,
    /// An entry point that pairs with no other (a vertex-only pass, a compute shader).
    Alone,
}

/// Entry points that run together in one pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Pipeline {
    pub vertex: Option<EntryRef>,
    pub fragment: Option<EntryRef>,
    pub compute: Option<EntryRef>,
    pub pairing: Pairing,
}

impl Pipeline {
    fn alone(e: EntryRef) -> Self {
        let mut p = Pipeline {
            vertex: None,
            fragment: None,
            compute: None,
            pairing: Pairing::Alone,
        };
        match e.stage {
            Stage::Vertex => p.vertex = Some(e),
            Stage::Fragment => p.fragment = Some(e),
            Stage::Compute => p.compute = Some(e),
        }
        p
    }

    /// Its entry points.
    pub fn entries(&self) -> impl Iterator<Item = EntryRef> {
        [self.vertex, self.fragment, self.compute]
            .into_iter()
            .flatten()
    }
}

/// An entry point's name without its stage word, lower case: `vs_main`, `mainVS` and `vert_main`
/// give `main`.
fn name_stem(name: &str, stage: Stage) -> String {
    let words: &[&str] = match stage {
        Stage::Vertex => &["vertex", "vert", "vs", "v"],
        Stage::Fragment => &["fragment", "frag", "fs", "ps", "f"],
        Stage::Compute => &["compute", "cs"],
    };
    let lower = name.to_ascii_lowercase();
    for w in words {
        if let Some(rest) = lower.strip_prefix(w) {
            // `vs_main`, or `vsMain` (a capital after the word).
            let camel = name[w.len()..].starts_with(|c: char| c.is_ascii_uppercase());
            if rest.starts_with('_') || (camel && w.len() > 1) {
                return rest.trim_start_matches('_').to_string();
            }
        }
        if let Some(rest) = lower.strip_suffix(w) {
            let camel = name[rest.len()..].starts_with(|c: char| c.is_ascii_uppercase());
            if rest.ends_with('_') || (camel && w.len() > 1) {
                return rest.trim_end_matches('_').to_string();
            }
        }
    }
    lower
}

/// How many of the fragment entry point's inputs the vertex entry point writes at the same
/// location with the same type, and whether that is all of them.
fn feeds(program: &Program, vs: EntryRef, fs: EntryRef) -> (usize, bool) {
    let (vu, fu) = (&program.units[vs.unit], &program.units[fs.unit]);
    let out = outputs(&vu.module, program.entry_point(vs));
    let ins = inputs(&fu.module, program.entry_point(fs));
    let fed = ins
        .iter()
        .filter(|i| {
            out.iter()
                .any(|o| o.location == i.location && same_type(vu, o.ty, fu, i.ty))
        })
        .count();
    (fed, fed == ins.len())
}

/// The program's pipelines (see the module doc): each fragment entry point with the vertex
/// entry points it pairs with, then the vertex entry points no fragment took, then each compute
/// entry point.
pub(crate) fn pipelines(program: &Program) -> Vec<Pipeline> {
    let eps = program.entry_points();
    let of = |s: Stage| eps.iter().copied().filter(move |e| e.stage == s);
    let vs: Vec<EntryRef> = of(Stage::Vertex).collect();
    let name = |e: EntryRef| name_stem(&program.entry_point(e).name, e.stage);
    let mut out = Vec::new();
    let mut taken = Vec::new();
    for fs in of(Stage::Fragment) {
        let (pairing, with): (Pairing, Vec<EntryRef>) = if vs.len() == 1 {
            (Pairing::Only, vs.clone())
        } else if vs.is_empty() {
            (Pairing::Alone, Vec::new())
        } else {
            let stem = name(fs);
            let by_name: Vec<_> = vs.iter().copied().filter(|v| name(*v) == stem).collect();
            let fit: Vec<_> = vs
                .iter()
                .copied()
                .filter(|v| feeds(program, *v, fs).1)
                .collect();
            if !by_name.is_empty() {
                (Pairing::Name, by_name)
            } else if !fit.is_empty() {
                (Pairing::Interface, fit)
            } else {
                // The first of those that feed the most inputs.
                let best = vs
                    .iter()
                    .copied()
                    .rev()
                    .max_by_key(|v| feeds(program, *v, fs).0);
                (Pairing::Closest, best.into_iter().collect())
            }
        };
        if with.is_empty() {
            out.push(Pipeline::alone(fs));
        }
        for v in with {
            taken.push(v);
            out.push(Pipeline {
                vertex: Some(v),
                fragment: Some(fs),
                compute: None,
                pairing,
            });
        }
    }
    for v in vs.iter().filter(|v| !taken.contains(v)) {
        out.push(Pipeline::alone(*v));
    }
    out.extend(of(Stage::Compute).map(Pipeline::alone));
    out
}

/// Checks each fragment entry point against the vertex entry point of its pipeline.
pub fn link(program: &Program) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let several = program
        .entry_points()
        .iter()
        .filter(|e| e.stage == Stage::Vertex)
        .count()
        > 1;
    for p in pipelines(program) {
        let (Some(vs), Some(fs)) = (p.vertex, p.fragment) else {
            continue;
        };
        let mut found = link_pair(program, vs, fs);
        if several {
            let why = match p.pairing {
                Pairing::Name => "their names match",
                Pairing::Interface => "its outputs feed every input",
                _ => "no vertex entry point feeds every input and this one feeds the most",
            };
            let note = format!(
                "checked in the pipeline of vertex entry point `{}` and fragment entry point `{}` ({why})",
                program.entry_point(vs).name,
                program.entry_point(fs).name
            );
            for d in &mut found {
                d.notes.push(note.clone());
            }
        }
        diags.extend(found);
    }
    diags
}

/// The fragment entry point's inputs against the vertex entry point's outputs.
fn link_pair(program: &Program, vs: EntryRef, fs: EntryRef) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let vs_unit = &program.units[vs.unit];
    let vs_out = outputs(&vs_unit.module, program.entry_point(vs));
    {
        let fs_unit = &program.units[fs.unit];
        for input in inputs(&fs_unit.module, program.entry_point(fs)) {
            let (in_name, in_span) = locate(program, fs, Storage::In, &input);
            let in_ty = type_name(fs_unit, input.ty);
            let Some(out) = vs_out.iter().find(|o| o.location == input.location) else {
                let d = Diagnostic::error(
                    "varying-mismatch",
                    format!(
                        "fragment input `{in_name}` is not written by the vertex stage (no vertex output {})",
                        if fs_unit.flavor.is_some_and(|f| matches!(f, crate::dialect::Flavor::Gl { .. })) {
                            format!("named `{in_name}`")
                        } else {
                            format!("at location {}", input.location)
                        }
                    ),
                );
                let mut d = attach(
                    d,
                    in_span,
                    format!("`{in_ty} {in_name}` read here"),
                    fs_unit.file,
                );
                let written: Vec<String> = vs_out
                    .iter()
                    .map(|o| locate(program, vs, Storage::Out, o).0)
                    .collect();
                if !written.is_empty() {
                    d = d.with_note(format!("the vertex stage writes: {}", written.join(", ")));
                }
                if let Some(best) =
                    crate::diagnostics::did_you_mean(&in_name, written.iter().map(String::as_str))
                {
                    d = d.with_help(format!("did you mean `{best}`?"));
                }
                diags.push(d);
                continue;
            };
            let (out_name, out_span) = locate(program, vs, Storage::Out, out);
            let out_ty = type_name(vs_unit, out.ty);
            let mut problems = Vec::new();
            if !same_type(vs_unit, out.ty, fs_unit, input.ty) {
                problems.push(format!(
                    "the vertex stage writes `{out_ty}` but the fragment stage reads `{in_ty}`"
                ));
            }
            let (oi, ii) = (
                interp_word(out.interpolation, out.sampling),
                interp_word(input.interpolation, input.sampling),
            );
            if oi != ii {
                problems.push(format!("interpolation differs: `{oi}` in the vertex stage, `{ii}` in the fragment stage"));
            }
            if problems.is_empty() {
                continue;
            }
            let d = Diagnostic::error(
                "varying-mismatch",
                format!(
                    "varying `{in_name}` does not match between stages: {}",
                    problems.join("; ")
                ),
            );
            let mut d = attach(
                d,
                in_span,
                format!("fragment input `{ii} {in_ty} {in_name}`"),
                fs_unit.file,
            );
            if let Some(s) = out_span {
                d = d.with_label(s, format!("vertex output `{oi} {out_ty} {out_name}`"));
            }
            diags.push(d);
        }
    }
    diags
}

#[cfg(test)]
mod tests {
    use super::{arguments, inputs, name_stem, outputs, Slot};
    use crate::source::Stage;

    #[test]
    fn stage_words_come_off_entry_point_names() {
        for (v, f) in [
            ("vs_main", "fs_main"),
            ("vert_sky", "frag_sky"),
            ("mainVS", "mainFS"),
            ("vsMain", "fsMain"),
            ("shadow_vertex", "shadow_fragment"),
        ] {
            assert_eq!(
                name_stem(v, Stage::Vertex),
                name_stem(f, Stage::Fragment),
                "{v} / {f}"
            );
        }
        // A stage word inside a name stays; so does a name that is only the word.
        assert_eq!(name_stem("canvas", Stage::Vertex), "canvas");
        assert_ne!(
            name_stem("vs_bake", Stage::Vertex),
            name_stem("fs_main", Stage::Fragment)
        );
        assert_eq!(name_stem("vertex", Stage::Vertex), "vertex");
    }

    /// Bound arguments, struct arguments member by member (unbound members kept as `None`),
    /// and the result; `inputs`/`outputs` keep the location-bound ones.
    #[test]
    fn slots_follow_the_entry_points_interface() {
        let wgsl = "struct In { @location(1) n: vec3<f32>, @builtin(front_facing) ff: bool }\n\
                    struct Out { @location(0) c: vec4<f32>, @location(2) @interpolate(flat) k: u32 }\n\
                    @fragment fn fs_main(@location(0) uv: vec2<f32>, i: In, @builtin(position) p: vec4<f32>) -> Out {\n\
                    var o: Out; o.c = vec4<f32>(i.n, uv.x + p.x); o.k = 1u; return o; }\n";
        let module = naga::front::wgsl::parse_str(wgsl).expect("valid WGSL");
        let ep = &module.entry_points[0];
        let args = arguments(&module, ep);
        let shape: Vec<String> = args
            .iter()
            .map(|a| match a {
                Slot::Bound(b) => format!("{}:{:?}", b.name, b.owner.is_some()),
                Slot::Struct(m) => format!(
                    "struct[{}]",
                    m.iter()
                        .map(|b| b.map_or("-".to_string(), |b| b.name.to_string()))
                        .collect::<Vec<_>>()
                        .join(",")
                ),
                Slot::Unbound => "unbound".into(),
            })
            .collect();
        assert_eq!(shape, ["uv:false", "struct[n,ff]", "p:false"]);
        let ins: Vec<(String, u32)> = inputs(&module, ep)
            .into_iter()
            .map(|io| (io.name, io.location))
            .collect();
        assert_eq!(ins, [("uv".to_string(), 0), ("n".to_string(), 1)]);
        let outs = outputs(&module, ep);
        assert_eq!(outs.len(), 2);
        assert_eq!((outs[1].name.as_str(), outs[1].location), ("k", 2));
        assert_eq!(outs[1].interpolation, Some(naga::Interpolation::Flat));
        assert!(outs.iter().all(|o| o.owner.is_some()));
    }
}
