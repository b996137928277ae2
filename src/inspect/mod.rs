//! Inspect: make the value a line of the fragment shader assigns the program's output, by
//! rewriting naga's IR, so it can be rendered over the whole object (SHADERed's pixel inspector,
//! but exact: the same program, the same rasterizer, the value's own floats).
//!
//! In: a validated [`Program`], its [`SourceDb`] and a 1-based line of a stage's file.
//! Out: an [`Inspected`] program (validated again) whose colour output is that value as RGB (a
//! scalar as grey, a `vec2` as RG), with alpha 1, plus what was inspected.
//!
//! Rules: the candidates on a line are, in the functions the fragment entry point reaches, the
//! stores (`vec3 N = normalize(...)`, `color += ...`), WGSL `let` bindings and helper returns
//! whose statement starts on that line, of a float scalar or vector type; the last one on the line
//! wins. The rewrite stores the value into a new private global right there and makes every
//! `return` of the entry point write that global to the colour output (location 0) instead; the
//! rest of the program runs as before, so a helper called once per light shows its last call.
//! A line of the vertex stage (Gouraud shading computes its lighting there) is inspected through
//! an added varying: the vertex entry point returns the value as one more output, at the first
//! free location, and the fragment stage reads it (interpolated, as the rasterizer interpolates
//! any varying) and writes it out.

pub mod pixel;

use std::collections::BTreeMap;

use naga::{
    AddressSpace, Block, Expression, Function, GlobalVariable, Handle, Literal, Module, Scalar,
    ScalarKind, Span as NagaSpan, Statement, Type, TypeInner, VectorSize,
};

use crate::diagnostics::SourceDb;
use crate::front::Program;
use crate::ir;
use crate::source::Stage;

/// What an inspected line holds.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Site {
    /// `vertex` or `fragment`: whose file the line is in.
    pub stage: &'static str,
    /// 1-based line in that stage's file.
    pub line: usize,
    /// The function it is in (the GLSL entry point is `main`).
    pub function: String,
    /// The variable assigned, when there is one (`N`, `color`), else what the line returns.
    pub name: Option<String>,
    /// 1 (scalar) to 4.
    pub components: u8,
}

/// A program whose output is an inspected value.
#[derive(Debug, Clone)]
pub struct Inspected {
    pub program: Program,
    pub site: Site,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum InspectError {
    #[error("the program has no fragment stage")]
    NoFragment,
    #[error("line {0} assigns no float value in that stage's file (pick a line with an assignment or a return)")]
    NothingOnLine(usize),
    #[error("the inspected program does not validate: {0}")]
    Invalid(String),
}

/// Where a candidate statement is: the function and its index in a pre-order walk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Owner {
    Entry,
    Function(Handle<Function>),
}

#[derive(Debug, Clone)]
struct Candidate {
    owner: Owner,
    /// Pre-order index of the statement in its function.
    ordinal: usize,
    value: Handle<Expression>,
    /// Insert the store after the statement (stores, emits) or before it (returns).
    after: bool,
    site: Site,
}

/// Every inspectable line of the fragment stage, in line order (the last candidate per line).
/// Every inspectable line, the vertex stage's first, each in line order (the last candidate per
/// line).
pub fn sites(db: &SourceDb, program: &Program) -> Vec<Site> {
    let mut by_line: BTreeMap<(u8, usize), Site> = BTreeMap::new();
    for (rank, stage) in [(0, Stage::Vertex), (1, Stage::Fragment)] {
        for c in candidates(db, program, stage).unwrap_or_default() {
            by_line.insert((rank, c.site.line), c.site);
        }
    }
    by_line.into_values().collect()
}

impl Site {
    pub fn stage(&self) -> Stage {
        if self.stage == "vertex" {
            Stage::Vertex
        } else {
            Stage::Fragment
        }
    }
}

/// A line to inspect: `{"stage": "vertex", "line": 12}`, or a bare line number (fragment).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(from = "TargetIn")]
pub struct Target {
    #[serde(serialize_with = "stage_name")]
    pub stage: Stage,
    pub line: usize,
}

fn stage_name<S: serde::Serializer>(s: &Stage, ser: S) -> Result<S::Ok, S::Error> {
    ser.serialize_str(s.name())
}

#[derive(serde::Deserialize)]
#[serde(untagged)]
enum TargetIn {
    Line(usize),
    Full { stage: String, line: usize },
}

impl From<TargetIn> for Target {
    fn from(t: TargetIn) -> Target {
        match t {
            TargetIn::Line(line) => Target {
                stage: Stage::Fragment,
                line,
            },
            TargetIn::Full { stage, line } => Target {
                stage: if stage == "vertex" {
                    Stage::Vertex
                } else {
                    Stage::Fragment
                },
                line,
            },
        }
    }
}

/// The program with the value line `line` of `stage`'s file assigns as its colour output.
pub fn rewrite(
    db: &SourceDb,
    program: &Program,
    stage: Stage,
    line: usize,
) -> Result<Inspected, InspectError> {
    let fs = program
        .entry(Stage::Fragment)
        .ok_or(InspectError::NoFragment)?;
    let entry = program
        .entry(stage)
        .ok_or(InspectError::NothingOnLine(line))?;
    let chosen = candidates(db, program, stage)?
        .into_iter()
        .rfind(|c| c.site.line == line)
        .ok_or(InspectError::NothingOnLine(line))?;
    let mut modules: Vec<Module> = program.units.iter().map(|u| u.module.clone()).collect();
    let value = {
        let info = &program.units[entry.unit].info;
        let f_info = match chosen.owner {
            Owner::Entry => info.get_entry_point(entry.index),
            Owner::Function(h) => &info[h],
        };
        f_info[chosen.value]
            .ty
            .inner_with(&program.units[entry.unit].module.types)
            .clone()
    };
    let global = store_value(&mut modules[entry.unit], entry.index, &chosen, &value);
    let source = if stage == Stage::Fragment {
        Source::Global(global)
    } else {
        // Gouraud: the vertex stage writes the value to a new varying the fragment stage reads.
        let location = free_location(
            &modules[entry.unit],
            entry.index,
            &modules[fs.unit],
            fs.index,
        );
        add_vertex_output(
            &mut modules[entry.unit],
            entry.index,
            global,
            &value,
            location,
        )?;
        Source::Argument(add_fragment_input(
            &mut modules[fs.unit],
            fs.index,
            &value,
            location,
        ))
    };
    return_value(
        &mut modules[fs.unit],
        fs.index,
        source,
        chosen.site.components,
    )?;
    let mut program = program.clone();
    for u in [entry.unit, fs.unit] {
        if program.units[u].module.entry_points.is_empty() {
            continue;
        }
        let info = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&modules[u])
        .map_err(|e| InspectError::Invalid(e.into_inner().to_string()))?;
        program.units[u].module = modules[u].clone();
        program.units[u].info = info;
    }
    Ok(Inspected {
        program,
        site: chosen.site,
    })
}

/// Where the fragment stage finds the inspected value.
#[derive(Clone, Copy)]
enum Source {
    Global(Handle<GlobalVariable>),
    Argument(u32),
}

fn type_of(module: &mut Module, inner: &TypeInner) -> Handle<Type> {
    module.types.insert(
        Type {
            name: None,
            inner: inner.clone(),
        },
        NagaSpan::UNDEFINED,
    )
}

/// A new private global holding the value, stored where the candidate computes it.
fn store_value(
    module: &mut Module,
    ep: usize,
    chosen: &Candidate,
    value: &TypeInner,
) -> Handle<GlobalVariable> {
    let ty = type_of(module, value);
    let zero = module
        .global_expressions
        .append(Expression::ZeroValue(ty), NagaSpan::UNDEFINED);
    let global = module.global_variables.append(
        GlobalVariable {
            name: Some("_shadecheck_inspect".into()),
            space: AddressSpace::Private,
            binding: None,
            ty,
            init: Some(zero),
            memory_decorations: naga::MemoryDecorations::empty(),
        },
        NagaSpan::UNDEFINED,
    );
    let f = match chosen.owner {
        Owner::Entry => &mut module.entry_points[ep].function,
        Owner::Function(h) => &mut module.functions[h],
    };
    let ptr = f
        .expressions
        .append(Expression::GlobalVariable(global), NagaSpan::UNDEFINED);
    let store = Statement::Store {
        pointer: ptr,
        value: chosen.value,
    };
    let mut n = 0;
    insert_at(&mut f.body, chosen.ordinal, &mut n, store, chosen.after);
    global
}

fn locations_of(module: &Module, ty: Handle<Type>, binding: &Option<naga::Binding>) -> Vec<u32> {
    let mut out = Vec::new();
    if let Some(naga::Binding::Location { location, .. }) = binding {
        out.push(*location);
    }
    if let TypeInner::Struct { members, .. } = &module.types[ty].inner {
        for m in members {
            if let Some(naga::Binding::Location { location, .. }) = m.binding {
                out.push(location);
            }
        }
    }
    out
}

/// One past every location the vertex stage writes and the fragment stage reads.
fn free_location(vm: &Module, vi: usize, fm: &Module, fi: usize) -> u32 {
    let mut used = Vec::new();
    if let Some(r) = &vm.entry_points[vi].function.result {
        used.extend(locations_of(vm, r.ty, &r.binding));
    }
    for a in &fm.entry_points[fi].function.arguments {
        used.extend(locations_of(fm, a.ty, &a.binding));
    }
    used.into_iter().max().map_or(0, |m| m + 1)
}

fn varying(location: u32) -> naga::Binding {
    naga::Binding::Location {
        location,
        interpolation: Some(naga::Interpolation::Perspective),
        sampling: Some(naga::Sampling::Center),
        blend_src: None,
        per_primitive: false,
    }
}

/// The vertex entry point returns the global as one more output, at `location`.
fn add_vertex_output(
    module: &mut Module,
    ep: usize,
    global: Handle<GlobalVariable>,
    value: &TypeInner,
    location: u32,
) -> Result<(), InspectError> {
    let ty = type_of(module, value);
    let result = module.entry_points[ep]
        .function
        .result
        .clone()
        .ok_or_else(|| InspectError::Invalid("the vertex entry point returns nothing".into()))?;
    // The old result's members (or the old result itself), then the new varying.
    let (mut members, old_is_struct) = match &module.types[result.ty].inner {
        TypeInner::Struct { members, .. } => (members.clone(), true),
        _ => (
            vec![naga::StructMember {
                name: Some("position".into()),
                ty: result.ty,
                binding: result.binding.clone(),
                offset: 0,
            }],
            false,
        ),
    };
    let old_count = members.len();
    let end = members
        .iter()
        .map(|m| m.offset + module.types[m.ty].inner.size(module.to_ctx()))
        .max()
        .unwrap_or(0);
    let offset = end.div_ceil(16) * 16;
    members.push(naga::StructMember {
        name: Some("_shadecheck_inspect".into()),
        ty,
        binding: Some(varying(location)),
        offset,
    });
    let new_ty = module.types.insert(
        Type {
            name: Some("_ShadecheckInspectOutput".into()),
            inner: TypeInner::Struct {
                members,
                span: offset + 16,
            },
        },
        NagaSpan::UNDEFINED,
    );
    let f = &mut module.entry_points[ep].function;
    f.result = Some(naga::FunctionResult {
        ty: new_ty,
        binding: None,
    });
    let mut returns = Vec::new();
    collect_returns(&f.body, &mut returns);
    let mut reps = Vec::new();
    for r in returns {
        let ptr = f
            .expressions
            .append(Expression::GlobalVariable(global), NagaSpan::UNDEFINED);
        let start = f.expressions.len();
        let mut parts = Vec::new();
        let orig =
            r.ok_or_else(|| InspectError::Invalid("a vertex return without a value".into()))?;
        if old_is_struct {
            for i in 0..old_count {
                parts.push(f.expressions.append(
                    Expression::AccessIndex {
                        base: orig,
                        index: i as u32,
                    },
                    NagaSpan::UNDEFINED,
                ));
            }
        } else {
            parts.push(orig);
        }
        parts.push(
            f.expressions
                .append(Expression::Load { pointer: ptr }, NagaSpan::UNDEFINED),
        );
        let out = f.expressions.append(
            Expression::Compose {
                ty: new_ty,
                components: parts,
            },
            NagaSpan::UNDEFINED,
        );
        reps.push((r, f.expressions.range_from(start), out));
    }
    let mut k = 0;
    replace_returns(&mut f.body, &mut reps, &mut k);
    Ok(())
}

/// A new fragment input at `location`; its argument index.
fn add_fragment_input(module: &mut Module, ep: usize, value: &TypeInner, location: u32) -> u32 {
    let ty = type_of(module, value);
    let f = &mut module.entry_points[ep].function;
    f.arguments.push(naga::FunctionArgument {
        name: Some("_shadecheck_inspect".into()),
        ty,
        binding: Some(varying(location)),
    });
    (f.arguments.len() - 1) as u32
}

/// Every return of the fragment entry point writes the value to location 0 (alpha 1).
fn return_value(
    module: &mut Module,
    ep: usize,
    source: Source,
    components: u8,
) -> Result<(), InspectError> {
    let vec4 = module.types.insert(
        Type {
            name: None,
            inner: TypeInner::Vector {
                size: VectorSize::Quad,
                scalar: Scalar::F32,
            },
        },
        NagaSpan::UNDEFINED,
    );
    let result = module.entry_points[ep]
        .function
        .result
        .clone()
        .ok_or_else(|| InspectError::Invalid("the fragment entry point returns nothing".into()))?;
    let layout = match &module.types[result.ty].inner {
        TypeInner::Struct { members, .. } => {
            let at = members
                .iter()
                .position(|m| {
                    matches!(m.binding, Some(naga::Binding::Location { location: 0, .. }))
                })
                .ok_or_else(|| InspectError::Invalid("no colour output at location 0".into()))?;
            Some((members.len(), at))
        }
        _ => None,
    };
    let f = &mut module.entry_points[ep].function;
    let mut returns = Vec::new();
    collect_returns(&f.body, &mut returns);
    let mut replacements = Vec::new();
    for r in returns {
        let ptr = match source {
            Source::Global(g) => Some(
                f.expressions
                    .append(Expression::GlobalVariable(g), NagaSpan::UNDEFINED),
            ),
            Source::Argument(_) => None,
        };
        let arg = match source {
            Source::Argument(i) => Some(
                f.expressions
                    .append(Expression::FunctionArgument(i), NagaSpan::UNDEFINED),
            ),
            Source::Global(_) => None,
        };
        let one = f
            .expressions
            .append(Expression::Literal(Literal::F32(1.0)), NagaSpan::UNDEFINED);
        let zero = f
            .expressions
            .append(Expression::Literal(Literal::F32(0.0)), NagaSpan::UNDEFINED);
        let start = f.expressions.len();
        let load = match (ptr, arg) {
            (Some(pointer), _) => f
                .expressions
                .append(Expression::Load { pointer }, NagaSpan::UNDEFINED),
            (None, Some(a)) => a,
            (None, None) => unreachable!("one source"),
        };
        let colour = if components == 4 {
            load
        } else {
            let mut parts = Vec::new();
            for i in 0..3u32 {
                parts.push(if components == 1 {
                    load
                } else if i < components as u32 {
                    f.expressions.append(
                        Expression::AccessIndex {
                            base: load,
                            index: i,
                        },
                        NagaSpan::UNDEFINED,
                    )
                } else {
                    zero
                });
            }
            parts.push(one);
            f.expressions.append(
                Expression::Compose {
                    ty: vec4,
                    components: parts,
                },
                NagaSpan::UNDEFINED,
            )
        };
        let out = match (layout, r) {
            (Some((count, at)), Some(orig)) => {
                let components = (0..count)
                    .map(|i| {
                        if i == at {
                            colour
                        } else {
                            f.expressions.append(
                                Expression::AccessIndex {
                                    base: orig,
                                    index: i as u32,
                                },
                                NagaSpan::UNDEFINED,
                            )
                        }
                    })
                    .collect();
                f.expressions.append(
                    Expression::Compose {
                        ty: result.ty,
                        components,
                    },
                    NagaSpan::UNDEFINED,
                )
            }
            _ => colour,
        };
        replacements.push((r, f.expressions.range_from(start), out));
    }
    let mut k = 0;
    replace_returns(&mut f.body, &mut replacements, &mut k);
    Ok(())
}

/// Candidates in the functions `stage`'s entry point reaches, in pre-order per function.
fn candidates(
    db: &SourceDb,
    program: &Program,
    stage: Stage,
) -> Result<Vec<Candidate>, InspectError> {
    let Some(fs) = program.entry(stage) else {
        return Ok(Vec::new());
    };
    let unit = &program.units[fs.unit];
    let module = &unit.module;
    let ep = &module.entry_points[fs.index];
    let mut reach = Vec::new();
    calls(&ep.function.body, &mut reach);
    let mut i = 0;
    while i < reach.len() {
        let mut more = Vec::new();
        calls(&module.functions[reach[i]].body, &mut more);
        for h in more {
            if !reach.contains(&h) {
                reach.push(h);
            }
        }
        i += 1;
    }
    let stage_file = unit.file;
    let stage_name = stage.name();
    let line_of = |span: &NagaSpan| -> Option<usize> {
        let s = unit.span(*span)?;
        (s.file == stage_file).then(|| db.line_col(s.file, s.range.start).0)
    };
    let mut out = Vec::new();
    let mut visit = |owner: Owner, f: &Function, info: &naga::valid::FunctionInfo, name: &str| {
        let float_components = |h: Handle<Expression>| -> Option<u8> {
            match info[h].ty.inner_with(&module.types) {
                TypeInner::Scalar(Scalar {
                    kind: ScalarKind::Float,
                    width: 4,
                }) => Some(1),
                TypeInner::Vector {
                    size,
                    scalar:
                        Scalar {
                            kind: ScalarKind::Float,
                            width: 4,
                        },
                } => Some(*size as u8),
                _ => None,
            }
        };
        let mut n = 0;
        walk(&f.body, &mut n, &mut |ordinal, stmt, span| {
            let (value, after, var) = match stmt {
                // The GLSL front end copies each argument into a local at the signature.
                Statement::Store { value, .. }
                    if matches!(f.expressions[*value], Expression::FunctionArgument(_)) =>
                {
                    return;
                }
                Statement::Store { pointer, value } => {
                    let var = match f.expressions[*pointer] {
                        Expression::LocalVariable(l) => f.local_variables[l].name.clone(),
                        Expression::GlobalVariable(g) => module.global_variables[g].name.clone(),
                        _ => None,
                    };
                    (*value, true, var)
                }
                Statement::Return { value: Some(v) } if owner != Owner::Entry => (*v, false, None),
                Statement::Emit(range) => {
                    // WGSL `let`: a named expression, at its own line.
                    for h in range.clone() {
                        if let Some(nm) = f.named_expressions.get(&h) {
                            let Some(line) = line_of(&f.expressions.get_span(h)) else {
                                continue;
                            };
                            if let Some(c) = float_components(h) {
                                out.push(Candidate {
                                    owner,
                                    ordinal,
                                    value: h,
                                    after: true,
                                    site: Site {
                                        stage: stage_name,
                                        line,
                                        function: name.to_string(),
                                        name: Some(nm.clone()),
                                        components: c,
                                    },
                                });
                            }
                        }
                    }
                    return;
                }
                _ => return,
            };
            let (Some(line), Some(c)) = (line_of(span), float_components(value)) else {
                return;
            };
            out.push(Candidate {
                owner,
                ordinal,
                value,
                after,
                site: Site {
                    stage: stage_name,
                    line,
                    function: name.to_string(),
                    name: var,
                    components: c,
                },
            });
        });
    };
    visit(
        Owner::Entry,
        &ep.function,
        unit.info.get_entry_point(fs.index),
        &ep.name,
    );
    for h in reach {
        let f = &module.functions[h];
        visit(
            Owner::Function(h),
            f,
            &unit.info[h],
            f.name.as_deref().unwrap_or("?"),
        );
    }
    Ok(out)
}

fn calls(block: &Block, out: &mut Vec<Handle<Function>>) {
    let mut n = 0;
    walk(block, &mut n, &mut |_, s, _| {
        if let Statement::Call { function, .. } = s {
            if !out.contains(function) {
                out.push(*function);
            }
        }
    });
}

/// Pre-order over every statement, nested blocks included ([`ir::for_each_statement`]),
/// numbered from `n` on: the ordinals [`insert_at`] finds statements by.
fn walk(block: &Block, n: &mut usize, f: &mut dyn FnMut(usize, &Statement, &NagaSpan)) {
    ir::for_each_statement(block, &mut |stmt, span| {
        f(*n, stmt, span);
        *n += 1;
    });
}

/// Inserts `new` after (or before) the statement with pre-order index `target`; true once done.
fn insert_at(block: &mut Block, target: usize, n: &mut usize, new: Statement, after: bool) -> bool {
    let mut new = Some(new);
    let len = block.len();
    let mut i = 0;
    while i < len {
        let me = *n;
        *n += 1;
        if me == target {
            let stmts: Vec<(Statement, NagaSpan)> =
                std::mem::take(block).span_into_iter().collect();
            let mut rebuilt = Block::with_capacity(stmts.len() + 1);
            for (k, (s, sp)) in stmts.into_iter().enumerate() {
                if k == i && !after {
                    rebuilt.push(new.take().expect("once"), sp);
                }
                rebuilt.push(s, sp);
                if k == i && after {
                    rebuilt.push(new.take().expect("once"), sp);
                }
            }
            *block = rebuilt;
            return true;
        }
        let stmt = &mut block[i];
        for b in ir::child_blocks_mut(stmt) {
            if let Some(s) = new.take() {
                if insert_at(b, target, n, s.clone(), after) {
                    return true;
                }
                new = Some(s);
            }
        }
        i += 1;
    }
    false
}

fn collect_returns(block: &Block, out: &mut Vec<Option<Handle<Expression>>>) {
    let mut n = 0;
    walk(block, &mut n, &mut |_, s, _| {
        if let Statement::Return { value } = s {
            out.push(*value);
        }
    });
}

type Replacement = (
    Option<Handle<Expression>>,
    naga::Range<Expression>,
    Handle<Expression>,
);

/// Puts an `Emit` of the new expressions before each return (in walk order) and returns `out`.
fn replace_returns(block: &mut Block, reps: &mut Vec<Replacement>, k: &mut usize) {
    let stmts: Vec<(Statement, NagaSpan)> = std::mem::take(block).span_into_iter().collect();
    let mut rebuilt = Block::with_capacity(stmts.len() + 1);
    for (mut s, sp) in stmts {
        if let Statement::Return { .. } = s {
            let (_, range, out) = reps[*k].clone();
            *k += 1;
            rebuilt.push(Statement::Emit(range), sp);
            rebuilt.push(Statement::Return { value: Some(out) }, sp);
            continue;
        }
        for b in ir::child_blocks_mut(&mut s) {
            replace_returns(b, reps, k);
        }
        rebuilt.push(s, sp);
    }
    *block = rebuilt;
}
