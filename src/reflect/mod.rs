//! Reflection: what a validated program declares, for people and for the later stages.
//!
//! In: a [`front::Program`]. Out: a [`Reflection`]: every uniform (name, type, block, offset,
//! size, alignment, layout rule, group and binding), vertex inputs, varyings and fragment outputs
//! with locations and types. Offsets and sizes are the ones in the IR (naga lays out GLSL blocks
//! by std140/std430 and WGSL by its own rules), so they are what the GPU reads. Alignments follow
//! the same rule set: std140 rounds arrays and structs up to 16, std430 does not, WGSL uses naga's
//! layouter. Loose GL uniforms appear with block `None` (the default block).

use serde::Serialize;

use crate::check;
use crate::dialect::DEFAULT_BLOCK;
use crate::front::Program;
use crate::ir::{gl_image_name, type_name, vec_len};
use crate::source::{Language, Stage};

/// Which layout rule placed a member.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Rule {
    Std140,
    Std430,
    Wgsl,
    /// Textures and samplers: no memory layout.
    Opaque,
}

#[derive(Debug, Clone, Serialize)]
pub struct Uniform {
    pub name: String,
    #[serde(rename = "type")]
    pub ty: String,
    /// The block's name; `None` for GL's default block (loose uniforms) and opaque handles.
    pub block: Option<String>,
    pub group: u32,
    pub binding: u32,
    pub offset: u32,
    pub size: u32,
    pub align: u32,
    pub rule: Rule,
    pub stages: Vec<Stage>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Varying {
    pub name: String,
    pub location: u32,
    #[serde(rename = "type")]
    pub ty: String,
    /// For varyings only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interpolation: Option<String>,
}

/// A combined sampler of GL (`uniform sampler2D mapKd;`) as the GL program sees it: its GL type
/// and texture unit. The dialect splits it into a texture at `group 1, binding 2 * unit` and a
/// sampler at `2 * unit + 1` (see `dialect::rewrite_samplers` for how units are chosen).
#[derive(Debug, Clone, Serialize)]
pub struct Sampler {
    pub name: String,
    #[serde(rename = "type")]
    pub ty: String,
    pub unit: u32,
    pub stages: Vec<Stage>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Reflection {
    pub program: String,
    pub uniforms: Vec<Uniform>,
    /// GL programs' combined samplers, by texture unit.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub samplers: Vec<Sampler>,
    pub vertex_inputs: Vec<Varying>,
    pub varyings: Vec<Varying>,
    pub fragment_outputs: Vec<Varying>,
}

impl Serialize for Stage {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// std140 (`round_to_16`) or std430 base alignment of a type.
pub(crate) fn std_align(
    module: &naga::Module,
    ty: naga::Handle<naga::Type>,
    round_to_16: bool,
) -> u32 {
    use naga::TypeInner as T;
    let r16 = |a: u32| if round_to_16 { a.max(16) } else { a };
    match &module.types[ty].inner {
        T::Scalar(s) | T::Atomic(s) => s.width as u32,
        T::Vector { size, scalar } => {
            let n = if vec_len(*size) == 2 { 2 } else { 4 };
            n * scalar.width as u32
        }
        T::Matrix { rows, scalar, .. } => {
            let n = if vec_len(*rows) == 2 { 2 } else { 4 };
            r16(n * scalar.width as u32)
        }
        T::Array { base, .. } | T::BindingArray { base, .. } => {
            r16(std_align(module, *base, round_to_16))
        }
        T::Struct { members, .. } => r16(members
            .iter()
            .map(|m| std_align(module, m.ty, round_to_16))
            .max()
            .unwrap_or(1)),
        _ => 1,
    }
}

fn interp(i: Option<naga::Interpolation>, s: Option<naga::Sampling>) -> String {
    let base = match i {
        Some(naga::Interpolation::Flat) => "flat",
        Some(naga::Interpolation::Linear) => "noperspective",
        _ => "smooth",
    };
    match s {
        Some(naga::Sampling::Centroid) => format!("{base} centroid"),
        Some(naga::Sampling::Sample) => format!("{base} sample"),
        _ => base.to_string(),
    }
}

/// The stages a unit's entry points are, each once (a file with two vertex entry points lists
/// `vertex` once).
fn unit_stages(unit: &crate::front::Unit) -> Vec<Stage> {
    let mut out = Vec::new();
    for s in unit
        .module
        .entry_points
        .iter()
        .filter_map(|e| Stage::from_naga(e.stage))
    {
        if !out.contains(&s) {
            out.push(s);
        }
    }
    out
}

/// Reflects a validated program.
pub fn reflect(program: &Program) -> Reflection {
    let uniforms = reflect_uniforms(program);
    let (vertex_inputs, varyings, fragment_outputs) = reflect_io(program);
    let samplers = gl_samplers(program);
    Reflection {
        program: program.name.clone(),
        uniforms,
        samplers,
        vertex_inputs,
        varyings,
        fragment_outputs,
    }
}

/// Every uniform of the program's units, one entry per group, binding and name (with the stages
/// of every unit that declares it), by group, binding and offset.
fn reflect_uniforms(program: &Program) -> Vec<Uniform> {
    let mut uniforms: Vec<Uniform> = Vec::new();
    for unit in &program.units {
        unit_uniforms(program, unit, &mut uniforms);
    }
    uniforms.sort_by_key(|u| (u.group, u.binding, u.offset));
    uniforms
}

/// The layout rule of a bound global in this address space, and whether it is a block (its
/// members are the uniforms); `None` for a space that holds no uniforms.
fn layout_rule(space: naga::AddressSpace, glsl: bool) -> Option<(Rule, bool)> {
    Some(match space {
        naga::AddressSpace::Uniform if !glsl => (Rule::Wgsl, true),
        naga::AddressSpace::Storage { .. } if !glsl => (Rule::Wgsl, true),
        naga::AddressSpace::Uniform => (Rule::Std140, true),
        naga::AddressSpace::Storage { .. } => (Rule::Std430, true),
        naga::AddressSpace::Handle => (Rule::Opaque, false),
        _ => return None,
    })
}

/// Adds the uniforms of one unit's bound globals to `uniforms`: the members of a block (the
/// dialect's padding left out) or the global itself, laid out by its rule.
fn unit_uniforms(program: &Program, unit: &crate::front::Unit, uniforms: &mut Vec<Uniform>) {
    let glsl = unit.language == Language::Glsl;
    let stages = unit_stages(unit);
    let mut layouter = naga::proc::Layouter::default();
    let _ = layouter.update(unit.module.to_ctx());
    for (_, g) in unit.module.global_variables.iter() {
        let Some(binding) = &g.binding else { continue };
        let Some((rule, is_block)) = layout_rule(g.space, glsl) else {
            continue;
        };
        let align_of = |ty| match rule {
            Rule::Std140 => std_align(&unit.module, ty, true),
            Rule::Std430 => std_align(&unit.module, ty, false),
            Rule::Wgsl => layouter[ty].alignment * 1u32,
            Rule::Opaque => 0,
        };
        let gty = &unit.module.types[g.ty];
        let mut add = |name: String, block: Option<String>, ty, offset| {
            let size = if rule == Rule::Opaque {
                0
            } else {
                unit.module.types[ty].inner.size(unit.module.to_ctx())
            };
            let entry = Uniform {
                name,
                ty: type_name(&unit.module, ty, glsl),
                block,
                group: binding.group,
                binding: binding.binding,
                offset,
                size,
                align: align_of(ty),
                rule,
                stages: stages.clone(),
            };
            merge_uniform(uniforms, entry);
        };
        match (&gty.inner, is_block) {
            (naga::TypeInner::Struct { members, .. }, true)
                if glsl || g.space == naga::AddressSpace::Uniform =>
            {
                let block_name = gty.name.clone().filter(|n| n != DEFAULT_BLOCK);
                let block_name = if glsl {
                    block_name
                } else {
                    g.name.clone().or(block_name)
                };
                for m in members
                    .iter()
                    .filter(|m| !m.name.as_deref().is_some_and(crate::dialect::is_padding))
                {
                    add(
                        m.name.clone().unwrap_or_default(),
                        block_name.clone(),
                        m.ty,
                        m.offset,
                    );
                }
                if gty.name.as_deref() == Some(DEFAULT_BLOCK) {
                    default_block_stages(program, uniforms);
                }
            }
            _ => add(g.name.clone().unwrap_or_default(), None, g.ty, 0),
        }
    }
}

/// Adds `entry` to `uniforms`, or, where one with its group, binding and name is there already
/// (the same block seen from another stage), adds its stages to that one.
fn merge_uniform(uniforms: &mut Vec<Uniform>, entry: Uniform) {
    if let Some(u) = uniforms
        .iter_mut()
        .find(|u| u.group == entry.group && u.binding == entry.binding && u.name == entry.name)
    {
        for s in entry.stages {
            if !u.stages.contains(&s) {
                u.stages.push(s);
            }
        }
    } else {
        uniforms.push(entry);
    }
}

/// Default-block members exist in every stage's copy of the block; report the stages that
/// declare them.
fn default_block_stages(program: &Program, uniforms: &mut [Uniform]) {
    if let Some(block) = &program.default_block {
        for u in uniforms
            .iter_mut()
            .filter(|u| u.block.is_none() && u.rule != Rule::Opaque)
        {
            if let Some(m) = block.members.iter().find(|m| m.name == u.name) {
                u.stages = m.stages.clone();
            }
        }
    }
}

/// The program's vertex inputs, varyings (the vertex outputs, or the fragment inputs where there
/// is no vertex stage) and fragment outputs, each by location.
fn reflect_io(program: &Program) -> (Vec<Varying>, Vec<Varying>, Vec<Varying>) {
    let mut vertex_inputs = Vec::new();
    let mut varyings = Vec::new();
    let mut fragment_outputs = Vec::new();
    if let Some(vs) = program.entry(Stage::Vertex) {
        let unit = &program.units[vs.unit];
        let ep = program.entry_point(vs);
        vertex_inputs = io_list(
            unit,
            check::inputs(&unit.module, ep),
            program,
            Stage::Vertex,
            false,
            false,
        );
        varyings = io_list(
            unit,
            check::outputs(&unit.module, ep),
            program,
            Stage::Vertex,
            true,
            true,
        );
    }
    if let Some(fs) = program.entry(Stage::Fragment) {
        let unit = &program.units[fs.unit];
        let ep = program.entry_point(fs);
        if program.entry(Stage::Vertex).is_none() {
            varyings = io_list(
                unit,
                check::inputs(&unit.module, ep),
                program,
                Stage::Fragment,
                false,
                true,
            );
        }
        fragment_outputs = io_list(
            unit,
            check::outputs(&unit.module, ep),
            program,
            Stage::Fragment,
            true,
            false,
        );
    }
    for v in [&mut vertex_inputs, &mut varyings, &mut fragment_outputs] {
        v.sort_by_key(|v| v.location);
    }
    (vertex_inputs, varyings, fragment_outputs)
}

/// One entry point's inputs or outputs (`out`) of `stage` as reflected: named as the GL file
/// declares them where the dialect recorded a declaration at that location, with their
/// interpolation when they are `varying`s.
fn io_list(
    unit: &crate::front::Unit,
    list: Vec<check::Io>,
    program: &Program,
    stage: Stage,
    out: bool,
    varying: bool,
) -> Vec<Varying> {
    list.into_iter()
        .map(|io| {
            let name = program
                .varyings
                .iter()
                .find(|v| {
                    v.stage == stage
                        && v.location == io.location
                        && (v.storage == crate::dialect::Storage::Out) == out
                })
                .map(|v| v.name.clone())
                .unwrap_or(io.name.clone());
            Varying {
                name,
                location: io.location,
                ty: check::type_name(unit, io.ty),
                interpolation: varying.then(|| interp(io.interpolation, io.sampling)),
            }
        })
        .collect::<Vec<_>>()
}

/// The combined samplers the GL dialect split: each texture of [`crate::dialect::SAMPLER_GROUP`]
/// in a GL unit, with the GL type it was declared as.
fn gl_samplers(program: &Program) -> Vec<Sampler> {
    let mut out: Vec<Sampler> = Vec::new();
    for unit in &program.units {
        if !matches!(unit.flavor, Some(crate::dialect::Flavor::Gl { .. })) {
            continue;
        }
        let stages = unit_stages(unit);
        for (_, g) in unit.module.global_variables.iter() {
            let (Some(b), Some(name)) = (&g.binding, &g.name) else {
                continue;
            };
            let naga::TypeInner::Image {
                dim,
                arrayed,
                class,
            } = &unit.module.types[g.ty].inner
            else {
                continue;
            };
            if b.group != crate::dialect::SAMPLER_GROUP || b.binding % 2 != 0 {
                continue;
            }
            let ty = gl_image_name("sampler", *dim, *arrayed, class);
            let unit_no = b.binding / 2;
            let name = program
                .sampler_names
                .iter()
                .find(|(g, _)| g == name)
                .map_or(name, |(_, gl)| gl);
            match out
                .iter_mut()
                .find(|s| s.name == *name && s.unit == unit_no)
            {
                Some(s) => {
                    for st in &stages {
                        if !s.stages.contains(st) {
                            s.stages.push(*st);
                        }
                    }
                }
                None => out.push(Sampler {
                    name: name.clone(),
                    ty,
                    unit: unit_no,
                    stages: stages.clone(),
                }),
            }
        }
    }
    out.sort_by_key(|s| s.unit);
    out
}

/// A plain-text table of a reflection.
pub fn render_human(r: &Reflection) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "program {}", r.program);
    let _ = writeln!(s, "uniforms:");
    for u in &r.uniforms {
        let block = u.block.clone().unwrap_or_else(|| {
            if u.rule == Rule::Opaque {
                "-".into()
            } else {
                "<default>".into()
            }
        });
        let stages: Vec<&str> = u.stages.iter().map(|s| s.name()).collect();
        let _ = writeln!(
            s,
            "  {:<22} {:<14} block {:<14} group {} binding {} offset {:>4} size {:>4} align {:>2} {:?} [{}]",
            u.name,
            u.ty,
            block,
            u.group,
            u.binding,
            u.offset,
            u.size,
            u.align,
            u.rule,
            stages.join(", ")
        );
    }
    if !r.samplers.is_empty() {
        let _ = writeln!(
            s,
            "samplers (GL texture units; each a texture at group 1 binding 2*unit and its sampler at 2*unit+1):"
        );
        for smp in &r.samplers {
            let stages: Vec<&str> = smp.stages.iter().map(|s| s.name()).collect();
            let _ = writeln!(
                s,
                "  {:<22} {:<14} unit {} [{}]",
                smp.name,
                smp.ty,
                smp.unit,
                stages.join(", ")
            );
        }
    }
    for (title, list) in [
        ("vertex inputs", &r.vertex_inputs),
        ("varyings", &r.varyings),
        ("fragment outputs", &r.fragment_outputs),
    ] {
        let _ = writeln!(s, "{title}:");
        for v in list {
            let line = format!(
                "  location {:<2} {:<10} {:<18} {}",
                v.location,
                v.ty,
                v.name,
                v.interpolation.as_deref().unwrap_or("")
            );
            let _ = writeln!(s, "{}", line.trim_end());
        }
    }
    s
}
