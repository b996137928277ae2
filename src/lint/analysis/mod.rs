//! Static analysis of a program's lighting: naga IR in, facts about what reaches the output out.
//!
//! In: a validated [`Program`] and the binding [`Profile`]. Out: an [`Analysis`]: the abstract
//! value of every fragment output (every vertex output when there is no fragment stage), the
//! events raised on the way and the log. The vertex stage runs first; its outputs become the
//! fragment inputs by location, interpolated: positions and colours keep their facts (an
//! interpolated value stays in the convex hull of the vertex values), directions lose their unit
//! length. So a Gouraud program's lighting, computed per vertex, is judged at the fragment output
//! like a per-fragment program's.
//!
//! The domain is in [`domain`], the interpreter in [`interp`], the events in [`events`].

pub mod domain;
pub mod events;
pub mod interp;

use std::collections::{BTreeMap, BTreeSet};

use crate::check::{self, Bound, Slot};
use crate::diagnostics::{SourceDb, Span};
use crate::dialect::Storage;
use crate::front::{EntryRef, Program};
use crate::roles::profile::{Profile, Quantity};
use crate::source::Stage;
use domain::{hash_of, Av, Site, Sp, Unitness, Val};
use events::{Event, Log};
use interp::Ctx;

/// A value the program writes out.
#[derive(Debug, Clone)]
pub struct Sink {
    /// The output as the student named it (`FragColor`), empty when it has no name.
    pub name: String,
    pub location: u32,
    pub stage: Stage,
    pub unit: usize,
    pub val: Val,
}

#[derive(Debug)]
pub struct Analysis {
    pub events: Vec<Event>,
    pub log: Log,
    pub sinks: Vec<Sink>,
    /// Work done (interpreter steps), for the budget.
    pub steps: u64,
}

impl Sink {
    /// `FragColor` in backticks, or "the fragment output (location 0)".
    pub fn display(&self) -> String {
        if self.name.is_empty() {
            format!(
                "the {} output (location {})",
                self.stage.name(),
                self.location
            )
        } else {
            format!("`{}`", self.name)
        }
    }
}

impl Analysis {
    /// Events whose tag reaches an output.
    pub fn live(&self) -> BTreeSet<u32> {
        self.sinks
            .iter()
            .flat_map(|s| s.val.tags.iter().map(|t| t.event))
            .collect()
    }
    /// Everything the outputs depend on.
    pub(crate) fn sink_deps(&self) -> u64 {
        self.sinks.iter().fold(0, |a, s| a | s.val.deps)
    }
}

pub use crate::roles::member_span;

/// Where a uniform is declared: the GL default block's record, or the member of its block.
pub(crate) fn uniform_decl(
    program: &Program,
    unit: usize,
    block_ty: naga::Handle<naga::Type>,
    name: &str,
) -> Option<Span> {
    if let Some(block) = &program.default_block {
        if let Some(m) = block.members.iter().find(|m| m.name == name) {
            return Some(m.decl.clone());
        }
    }
    member_span(program, unit, block_ty, name)
}

/// Every uniform leaf with a role (by its GL path, as the roles stage names it; an array by its
/// first element), with its declaration.
fn declared(program: &Program, profile: &Profile) -> Vec<(Quantity, String, Option<Span>)> {
    fn leaves(
        module: &naga::Module,
        ty: naga::Handle<naga::Type>,
        path: String,
        out: &mut Vec<String>,
        depth: u32,
    ) {
        if depth > 16 {
            return;
        }
        match &module.types[ty].inner {
            naga::TypeInner::Struct { members, .. } => {
                for m in members {
                    if let Some(n) = &m.name {
                        leaves(module, m.ty, format!("{path}.{n}"), out, depth + 1);
                    }
                }
            }
            naga::TypeInner::Array { base, .. } => {
                leaves(module, *base, format!("{path}[0]"), out, depth + 1)
            }
            _ => out.push(path),
        }
    }
    let mut out: Vec<(Quantity, String, Option<Span>)> = Vec::new();
    for (ui, unit) in program.units.iter().enumerate() {
        for (_, g) in unit.module.global_variables.iter() {
            if g.space != naga::AddressSpace::Uniform {
                continue;
            }
            let mut names: Vec<String> = Vec::new();
            match &unit.module.types[g.ty].inner {
                naga::TypeInner::Struct { members, .. } => {
                    for m in members {
                        if let Some(n) = &m.name {
                            leaves(&unit.module, m.ty, n.clone(), &mut names, 0);
                        }
                    }
                }
                _ => names.extend(g.name.clone()),
            }
            for n in names {
                if let Some(q) = profile.uniform(&n) {
                    if !out.iter().any(|(_, m, _)| *m == n) {
                        let root = n.split(['.', '[']).next().unwrap_or(&n);
                        let span = uniform_decl(program, ui, g.ty, root);
                        out.push((q, n, span));
                    }
                }
            }
        }
    }
    out
}

/// Flattens an entry point's result into (binding, name, value).
fn outputs(
    module: &naga::Module,
    ep: &naga::EntryPoint,
    value: &Av,
) -> Vec<(naga::Binding, String, Val)> {
    match check::result(module, ep) {
        Some(Slot::Bound(b)) => vec![(b.binding.clone(), String::new(), value.val())],
        Some(Slot::Struct(members)) => members
            .iter()
            .enumerate()
            .filter_map(|(i, m)| {
                let b = (*m)?;
                let v = match value {
                    Av::S(parts) => parts.get(i).map(Av::val).unwrap_or_else(Val::top),
                    other => other.val(),
                };
                Some((b.binding.clone(), b.name.to_string(), v))
            })
            .collect(),
        Some(Slot::Unbound) | None => Vec::new(),
    }
}

/// An entry point's argument values: `one` for each bound argument or member, the unknown value
/// for the rest.
fn argument_values(
    module: &naga::Module,
    ep: &naga::EntryPoint,
    mut one: impl FnMut(Bound<'_>) -> Av,
) -> Vec<Av> {
    check::arguments(module, ep)
        .into_iter()
        .map(|a| match a {
            Slot::Bound(b) => one(b),
            Slot::Struct(members) => Av::S(
                members
                    .into_iter()
                    .map(|m| m.map_or_else(|| Av::V(Val::top()), &mut one))
                    .collect(),
            ),
            Slot::Unbound => Av::V(Val::top()),
        })
        .collect()
}

fn components(module: &naga::Module, ty: naga::Handle<naga::Type>) -> usize {
    match module.types[ty].inner {
        naga::TypeInner::Vector { size, .. } => size as usize,
        _ => 1,
    }
}

fn builtin_val(b: naga::BuiltIn, key: u64) -> Val {
    let mut v = Val::top();
    v.key = key;
    if matches!(b, naga::BuiltIn::Position { .. }) {
        // gl_FragCoord: window coordinates.
        v.space = Sp::Unknown;
    }
    v
}

/// The vertex stage's input values, by argument.
fn vertex_inputs(ctx: &Ctx<'_>, module: &naga::Module, ep: &naga::EntryPoint) -> Vec<Av> {
    let one = |name: &str, ty, binding: &naga::Binding| -> Av {
        match binding {
            naga::Binding::Location { location, .. } => {
                Av::V(ctx.attribute_val(name, *location, components(module, ty)))
            }
            naga::Binding::BuiltIn(b) => {
                Av::V(builtin_val(*b, hash_of(("vbuiltin", format!("{b:?}")))))
            }
        }
    };
    argument_values(module, ep, |b| one(b.name, b.ty, b.binding))
}

/// Where a fragment input is declared in the student's file.
fn input_decl(
    program: &Program,
    e: EntryRef,
    location: u32,
    ty: naga::Handle<naga::Type>,
    name: &str,
) -> Site {
    let span = program
        .varyings
        .iter()
        .find(|v| v.stage == Stage::Fragment && v.storage == Storage::In && v.location == location)
        .map(|v| v.span.clone())
        .or_else(|| member_span(program, e.unit, ty, name));
    Site { unit: e.unit, span }
}

/// A vertex output as the fragment stage sees it.
fn interpolate(v: &Val, site: Site, flat: bool, location: u32) -> Val {
    let mut o = v.clone();
    o.vertex_at = v.at.clone().or_else(|| v.vertex_at.clone());
    o.at = None;
    o.key = hash_of(("varying", location, v.key));
    let direction = v.unit == Unitness::Unit
        || v.lin
            .as_ref()
            .is_some_and(|l| l.sense(v.space).is_some() && !l.is_point());
    if !flat && direction {
        o.lin = v.lin.as_ref().map(domain::Lin::lose_unit);
        if matches!(v.unit, Unitness::Unit | Unitness::Unknown) {
            o.unit = Unitness::Interpolated(site);
        }
    }
    o
}

fn fragment_inputs(program: &Program, e: EntryRef, vs: &BTreeMap<u32, Val>) -> Vec<Av> {
    let module = &program.units[e.unit].module;
    let ep = program.entry_point(e);
    let one = |name: &str, decl_ty, binding: &naga::Binding| -> Av {
        match binding {
            naga::Binding::Location {
                location,
                interpolation,
                ..
            } => {
                let site = input_decl(program, e, *location, decl_ty, name);
                let flat = *interpolation == Some(naga::Interpolation::Flat);
                match vs.get(location) {
                    Some(v) => Av::V(interpolate(v, site, flat, *location)),
                    None => Av::V(Val {
                        key: hash_of(("finput", *location)),
                        space: Sp::Unknown,
                        ..Val::top()
                    }),
                }
            }
            naga::Binding::BuiltIn(b) => {
                Av::V(builtin_val(*b, hash_of(("fbuiltin", format!("{b:?}")))))
            }
        }
    };
    // A member is found in its struct's declaration: the struct's type is where to look.
    argument_values(module, ep, |b| {
        one(b.name, b.owner.unwrap_or(b.ty), b.binding)
    })
}

fn output_name(program: &Program, stage: Stage, location: u32, fallback: &str) -> String {
    program
        .varyings
        .iter()
        .find(|v| v.stage == stage && v.storage == Storage::Out && v.location == location)
        .map(|v| v.name.clone())
        .unwrap_or_else(|| fallback.to_string())
}

/// Runs the vertex stage, then the fragment stage on its outputs.
pub(crate) fn analyze(db: &SourceDb, program: &Program, profile: &Profile) -> Analysis {
    let mut ctx = Ctx::new(db, program, profile);
    ctx.log.declared = declared(program, profile);
    let mut vs_out: BTreeMap<u32, Val> = BTreeMap::new();
    let mut vs_names: BTreeMap<u32, String> = BTreeMap::new();
    let vs = program.entry(Stage::Vertex);
    if let Some(e) = vs {
        ctx.unit = e.unit;
        ctx.stage = Stage::Vertex;
        let module = &program.units[e.unit].module;
        let ep = program.entry_point(e);
        let inputs = vertex_inputs(&ctx, module, ep);
        let out = ctx.run_entry(e.index, inputs);
        for (b, name, v) in outputs(module, ep, &out) {
            if let naga::Binding::Location { location, .. } = b {
                vs_names.insert(
                    location,
                    output_name(program, Stage::Vertex, location, &name),
                );
                vs_out.insert(location, v);
            }
        }
    }
    let mut sinks = Vec::new();
    if let Some(e) = program.entry(Stage::Fragment) {
        ctx.unit = e.unit;
        ctx.stage = Stage::Fragment;
        let module = &program.units[e.unit].module;
        let ep = program.entry_point(e);
        let inputs = fragment_inputs(program, e, &vs_out);
        let out = ctx.run_entry(e.index, inputs);
        for (b, name, v) in outputs(module, ep, &out) {
            if let naga::Binding::Location { location, .. } = b {
                sinks.push(Sink {
                    name: output_name(program, Stage::Fragment, location, &name),
                    location,
                    stage: Stage::Fragment,
                    unit: e.unit,
                    val: v,
                });
            }
        }
    } else if let Some(e) = vs {
        for (loc, v) in vs_out {
            sinks.push(Sink {
                name: vs_names.remove(&loc).unwrap_or_default(),
                location: loc,
                stage: Stage::Vertex,
                unit: e.unit,
                val: v,
            });
        }
    }
    Analysis {
        steps: ctx.steps,
        events: ctx.events.list,
        log: ctx.log,
        sinks,
    }
}
