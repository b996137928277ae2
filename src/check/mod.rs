//! Link checks between the stages of a validated program.
//!
//! In: a [`front::Program`]. Out: diagnostics. Rules (what a GL linker or wgpu's pipeline
//! creation refuses): every fragment input at a location must be written by a vertex output at
//! that location, with the same type and the same interpolation and sampling (`varying-mismatch`,
//! naming both sides). A vertex output nobody reads is fine (GL allows it).

use crate::diagnostics::{Diagnostic, Span};
use crate::dialect::Storage;
use crate::front::{EntryRef, Program, Unit};
use crate::source::{Language, Stage};

/// A user-defined varying of an entry point.
#[derive(Debug, Clone)]
pub struct Io {
    pub name: String,
    pub location: u32,
    pub ty: naga::Handle<naga::Type>,
    pub interpolation: Option<naga::Interpolation>,
    pub sampling: Option<naga::Sampling>,
}

fn push_binding(
    out: &mut Vec<Io>,
    name: Option<&String>,
    ty: naga::Handle<naga::Type>,
    binding: &naga::Binding,
) {
    if let naga::Binding::Location {
        location,
        interpolation,
        sampling,
        ..
    } = binding
    {
        out.push(Io {
            name: name.cloned().unwrap_or_default(),
            location: *location,
            ty,
            interpolation: *interpolation,
            sampling: *sampling,
        });
    }
}

fn flatten(
    module: &naga::Module,
    name: Option<&String>,
    ty: naga::Handle<naga::Type>,
    binding: Option<&naga::Binding>,
    out: &mut Vec<Io>,
) {
    match binding {
        Some(b) => push_binding(out, name, ty, b),
        None => {
            if let naga::TypeInner::Struct { members, .. } = &module.types[ty].inner {
                for m in members {
                    if let Some(b) = &m.binding {
                        push_binding(out, m.name.as_ref(), m.ty, b);
                    }
                }
            }
        }
    }
}

/// Location-bound inputs of an entry point.
pub fn inputs(module: &naga::Module, ep: &naga::EntryPoint) -> Vec<Io> {
    let mut out = Vec::new();
    for a in &ep.function.arguments {
        flatten(module, a.name.as_ref(), a.ty, a.binding.as_ref(), &mut out);
    }
    out
}

/// Location-bound outputs of an entry point.
pub fn outputs(module: &naga::Module, ep: &naga::EntryPoint) -> Vec<Io> {
    let mut out = Vec::new();
    if let Some(r) = &ep.function.result {
        flatten(module, None, r.ty, r.binding.as_ref(), &mut out);
    }
    out
}

/// The type as the stage's own language writes it.
pub fn type_name(unit: &Unit, ty: naga::Handle<naga::Type>) -> String {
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
    let span = unit
        .text
        .find(&needle)
        .and_then(|at| unit.map.map(at..at + needle.len()));
    (io.name.clone(), span)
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

/// Checks every fragment entry point against the program's (first) vertex entry point.
pub fn link(program: &Program) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let Some(vs) = program.entry(Stage::Vertex) else {
        return diags;
    };
    let vs_unit = &program.units[vs.unit];
    let vs_out = outputs(&vs_unit.module, program.entry_point(vs));
    for fs in program
        .entry_points()
        .into_iter()
        .filter(|e| e.stage == Stage::Fragment)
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
