//! Roles: what each uniform of a validated program means, so that render, reference, lint,
//! grade and preview bind any lighting program, not only one that uses the course's names.
//!
//! In: a [`Program`] (validated) and a [`Profile`]; the [`Options`] say whether names alone bind
//! ([`Binding::Names`], GL's rule: the host sets uniforms by name, as `grade` does by default)
//! or inferred roles do ([`Binding::Roles`]). Out: [`Roles`], every uniform leaf (a loose
//! uniform, a block or struct member, an array element, a WGSL struct member) with a role, where
//! it came from and the evidence, plus the warnings or errors about leaves nothing explains.
//!
//! Rules, in order: a profile name (the course's names and a profile file's lines; a file always
//! wins) → the vocabulary of names real courses use ([`vocabulary`]) → dataflow in naga's IR
//! ([`flow`]: a `pow` exponent is a shininess; the argument of `radians` is in degrees). Light
//! kinds are settled per light (a struct, an array of structs, or the loose uniforms of one
//! family): a cone makes a spot, a position and a direction make a spot, a position alone a
//! point light, a direction alone a directional one. A light's element index is the array index
//! on its path. An ambiguous leaf is bound to its first candidate with a warning naming all;
//! an unexplained one gets a neutral value (identity matrices, zeros) with a warning, or is an
//! `unbound-uniform` error where [`Unexplained::Error`] (grade, `render --strict`).

pub mod flow;
mod infer;
pub mod profile;
pub mod vocabulary;
pub mod words;

use serde::Serialize;

use crate::diagnostics::{Diagnostic, Span};
use crate::front::Program;
pub use infer::infer;
pub use profile::{Attribute, Profile, Quantity};
use vocabulary::Shape;

/// What binds a uniform.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Binding {
    /// Exact names only, as a fixed host program binds them (`glGetUniformLocation`).
    #[default]
    Names,
    /// Names, then the vocabulary and dataflow.
    Roles,
}

/// What a leaf nothing explains becomes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unexplained {
    /// A neutral value of its type, with a warning (render, preview, lint).
    Neutral,
    /// An `unbound-uniform` error (grade, `render --strict`).
    Error,
}

#[derive(Debug, Clone, Copy)]
pub struct Options {
    pub by: Binding,
    pub unexplained: Unexplained,
}

impl Options {
    /// GL's rule: names only, an unknown name is an error.
    pub const NAMES: Options = Options {
        by: Binding::Names,
        unexplained: Unexplained::Error,
    };
    /// Inferred roles; what nothing explains is neutral.
    pub const ROLES: Options = Options {
        by: Binding::Roles,
        unexplained: Unexplained::Neutral,
    };
    /// Inferred roles; what nothing explains is an error.
    #[cfg_attr(not(feature = "grade"), allow(dead_code))]
    pub(crate) const ROLES_STRICT: Options = Options {
        by: Binding::Roles,
        unexplained: Unexplained::Error,
    };
}

/// Where a role came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    Profile,
    Name,
    Dataflow,
    Neutral,
}

impl Source {
    pub fn name(self) -> &'static str {
        match self {
            Source::Profile => "profile",
            Source::Name => "name",
            Source::Dataflow => "dataflow",
            Source::Neutral => "neutral",
        }
    }
}

/// One uniform leaf as a unit declares it.
#[derive(Debug, Clone)]
pub struct Leaf {
    /// The GL name: `Ka`, `material.shininess`, `pointLights[1].position`; for a WGSL struct,
    /// the member path below the variable (`mvp`, `light.color`).
    pub path: String,
    pub unit: usize,
    pub group: u32,
    pub binding: u32,
    /// Byte offset in its buffer.
    pub offset: u32,
    pub ty: naga::Handle<naga::Type>,
    pub global: naga::Handle<naga::GlobalVariable>,
    /// Member and element indices from the global down.
    pub access: Vec<u32>,
    /// The leaf's own name (last member name).
    name: String,
    /// Member names and struct type names above the leaf.
    context: Vec<String>,
    /// The first array index on the path (the light's element).
    index: Option<u32>,
    /// The path with element indices replaced by `[]` and its light part cut at the array.
    light_key: String,
}

/// A leaf's role, once per path.
#[derive(Debug, Clone, Serialize)]
pub struct Assigned {
    pub path: String,
    /// The declared type (`vec3`, `mat4x4<f32>`).
    #[serde(rename = "type")]
    pub ty: String,
    /// The quantity bound, or `None` for a neutral value.
    #[serde(serialize_with = "quantity_name")]
    pub quantity: Option<Quantity>,
    /// The element of its kind's lights (0 for the first).
    pub light: u32,
    /// For a count: the most elements the program's arrays of that kind hold.
    #[serde(skip)]
    pub cap: Option<u32>,
    /// The kind of light a light's field belongs to (also for kind-free fields: ambient,
    /// attenuation terms), so a light the scene lacks reads zeros.
    #[serde(skip)]
    pub kind: Option<&'static str>,
    pub source: Source,
    pub evidence: String,
    /// Declared with an initializer in the shader (GLSL): the shader's own constant where the
    /// host sets none, so its space is the shader's, not the course host's.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub shader_default: bool,
    /// A matrix the program multiplies as `v * M` (row vectors): the host uploads it transposed.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub transposed: bool,
    #[serde(skip)]
    pub decl: Option<Span>,
}

fn quantity_name<S: serde::Serializer>(q: &Option<Quantity>, s: S) -> Result<S::Ok, S::Error> {
    match q {
        Some(q) => s.serialize_str(q.name()),
        None => s.serialize_str("neutral"),
    }
}

/// Every leaf of a program with its role.
#[derive(Debug, Clone)]
pub struct Roles {
    pub by: Binding,
    pub unexplained: Unexplained,
    /// Vertex inputs by use (location, attribute, evidence): the one the position product
    /// carries into clip space is the position; the one a normal matrix multiplies the normal.
    pub attributes: Vec<(u32, Attribute, String)>,
    pub leaves: Vec<Leaf>,
    pub assigned: Vec<Assigned>,
    /// Warnings (ambiguous, neutral, near-miss names) and, where unexplained leaves are errors,
    /// the `unbound-uniform` errors.
    pub diagnostics: Vec<Diagnostic>,
}

impl Roles {
    pub fn get(&self, path: &str) -> Option<&Assigned> {
        self.assigned.iter().find(|a| a.path == path)
    }

    /// `profile` extended by every inferred role (leaf path = quantity), for the stages that
    /// look roles up by name (lint's analysis and probes). A uniform with an initializer in the
    /// shader keeps no inferred role there: it is the shader's constant, in the shader's space.
    #[cfg_attr(not(feature = "render"), allow(dead_code))]
    pub(crate) fn as_profile(&self, profile: &Profile) -> Profile {
        let mut p = profile.clone();
        for a in &self.assigned {
            if a.shader_default && a.source != Source::Profile {
                continue;
            }
            if let Some(q) = a.quantity {
                p.uniforms.entry(a.path.clone()).or_insert(q);
            }
            if a.transposed {
                p.transposed.insert(a.path.clone());
            }
        }
        p
    }

    /// The most lights of one kind the program reads (1 for the course's uniforms), for the
    /// reference to evaluate what the program was given.
    pub fn lights_per_kind(&self) -> u32 {
        self.assigned
            .iter()
            .filter(|a| a.quantity.is_some_and(|q| q.light_kind().is_some()))
            .map(|a| a.light + 1)
            .max()
            .unwrap_or(1)
    }

    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(Diagnostic::is_error)
    }

    /// What was inferred as a profile file (leaf path = quantity), to edit and pass back.
    pub fn to_profile_toml(&self) -> String {
        let mut out = String::from(
            "# Written by `shadecheck roles --emit-profile`: edit and pass back with --profile.\n[uniforms]\n",
        );
        for a in &self.assigned {
            let key = if a
                .path
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_')
            {
                a.path.clone()
            } else {
                format!("\"{}\"", a.path)
            };
            match a.quantity {
                Some(q) => out.push_str(&format!("{key} = \"{}\"  # {}\n", q.name(), a.evidence)),
                None => out.push_str(&format!("# {key} = \"?\"  # nothing explains it\n")),
            }
        }
        out
    }
}

/// Leaves past this many are not bound (a hostile `Light l[100000]`); a warning says so.
const MAX_LEAVES: usize = 4096;

fn shape(inner: &naga::TypeInner) -> Option<Shape> {
    use naga::{ScalarKind as K, TypeInner as T};
    Some(match inner {
        T::Matrix { .. } => Shape::Matrix,
        T::Vector { scalar, .. } if scalar.kind == K::Float => Shape::Vector,
        T::Scalar(s) if s.kind == K::Float => Shape::Float,
        T::Scalar(s) if matches!(s.kind, K::Sint | K::Uint) => Shape::Int,
        T::Scalar(s) if s.kind == K::Bool => Shape::Bool,
        _ => return None,
    })
}

struct Walk<'a> {
    module: &'a naga::Module,
    unit: usize,
    group: u32,
    binding: u32,
    global: naga::Handle<naga::GlobalVariable>,
    out: &'a mut Vec<Leaf>,
    truncated: bool,
}

impl Walk<'_> {
    #[allow(clippy::too_many_arguments)]
    fn walk(
        &mut self,
        name: &str,
        ty: naga::Handle<naga::Type>,
        offset: u32,
        path: String,
        light_key: String,
        context: &[String],
        access: &mut Vec<u32>,
        index: Option<u32>,
    ) {
        if self.out.len() >= MAX_LEAVES {
            self.truncated = true;
            return;
        }
        let t = &self.module.types[ty];
        match &t.inner {
            naga::TypeInner::Struct { members, .. } => {
                let mut ctx = context.to_vec();
                ctx.push(name.to_string());
                if let Some(n) = &t.name {
                    ctx.push(n.clone());
                }
                for (i, m) in members.iter().enumerate() {
                    let mn = m.name.clone().unwrap_or_default();
                    access.push(i as u32);
                    self.walk(
                        &mn,
                        m.ty,
                        offset + m.offset,
                        format!("{path}.{mn}"),
                        light_key.clone(),
                        &ctx,
                        access,
                        index,
                    );
                    access.pop();
                }
            }
            naga::TypeInner::Array {
                base,
                size: naga::ArraySize::Constant(n),
                stride,
            } => {
                let key = if index.is_none() {
                    format!("{path}[]")
                } else {
                    light_key.clone()
                };
                for i in 0..n.get() {
                    access.push(i);
                    self.walk(
                        name,
                        *base,
                        offset + i * stride,
                        format!("{path}[{i}]"),
                        key.clone(),
                        context,
                        access,
                        index.or(Some(i)),
                    );
                    access.pop();
                    if self.truncated {
                        return;
                    }
                }
            }
            inner if shape(inner).is_some() => self.out.push(Leaf {
                path,
                unit: self.unit,
                group: self.group,
                binding: self.binding,
                offset,
                ty,
                global: self.global,
                access: access.clone(),
                name: name.to_string(),
                context: context.to_vec(),
                index,
                light_key,
            }),
            _ => {}
        }
    }
}

/// Every uniform leaf of every unit, in declaration order.
fn leaves(program: &Program) -> (Vec<Leaf>, bool) {
    let mut out = Vec::new();
    let mut truncated = false;
    for (ui, unit) in program.units.iter().enumerate() {
        for (gh, g) in unit.module.global_variables.iter() {
            let Some(rb) = &g.binding else { continue };
            if g.space != naga::AddressSpace::Uniform {
                continue;
            }
            let gname = g.name.clone().unwrap_or_default();
            let t = &unit.module.types[g.ty];
            let mut w = Walk {
                module: &unit.module,
                unit: ui,
                group: rb.group,
                binding: rb.binding,
                global: gh,
                out: &mut out,
                truncated: false,
            };
            match &t.inner {
                naga::TypeInner::Struct { members, .. } => {
                    let mut ctx = Vec::new();
                    if t.name.as_deref() != Some(crate::dialect::DEFAULT_BLOCK) {
                        ctx.push(gname.clone());
                        ctx.extend(t.name.clone());
                    }
                    for (i, m) in members.iter().enumerate() {
                        let mn = m.name.clone().unwrap_or_default();
                        if crate::dialect::is_padding(&mn) {
                            continue;
                        }
                        let mut access = vec![i as u32];
                        w.walk(
                            &mn,
                            m.ty,
                            m.offset,
                            mn.clone(),
                            mn.clone(),
                            &ctx,
                            &mut access,
                            None,
                        );
                    }
                }
                _ => w.walk(
                    &gname,
                    g.ty,
                    0,
                    gname.clone(),
                    gname.clone(),
                    &[],
                    &mut Vec::new(),
                    None,
                ),
            }
            truncated |= w.truncated;
        }
    }
    (out, truncated)
}

/// Where a struct member's name is written, inside the struct's declaration.
pub fn member_span(
    program: &Program,
    unit: usize,
    ty: naga::Handle<naga::Type>,
    name: &str,
) -> Option<Span> {
    let u = &program.units[unit];
    u.word_span(u.module.types.get_span(ty).to_range()?, name)
}

/// Where a leaf is declared: the loose uniform's declaration, else its member in the struct.
fn decl(program: &Program, leaf: &Leaf) -> Option<Span> {
    let root = leaf.path.split(['.', '[']).next().unwrap_or("");
    if let Some(block) = &program.default_block {
        if let Some(m) = block.members.iter().find(|m| m.name == root) {
            return Some(m.decl.clone());
        }
    }
    let g = &program.units[leaf.unit].module.global_variables[leaf.global];
    member_span(program, leaf.unit, g.ty, root)
}

/// A vertex attribute from its name: `aPos`, `in_position`, `vertexPosition` are positions;
/// `aNormal`, `vNormal`, `normal_os` normals.
pub fn attribute(name: &str) -> Option<Attribute> {
    let w = words::meaningful(name);
    let has = |any: &[&str]| w.iter().any(|x| any.contains(&x.as_str()));
    let joined = w.concat();
    if has(&["tex", "texcoord", "texcoords", "uv", "uvs", "st", "texture"])
        || joined.contains("texcoord")
        || joined == "tc"
    {
        Some(Attribute::TexCoord)
    } else if has(&["normal", "normals", "norm", "nrm", "n"]) {
        Some(Attribute::Normal)
    } else if has(&[
        "pos",
        "position",
        "vertex",
        "vert",
        "p",
        "positions",
        "v",
        "xyz",
        "coord",
    ]) && !has(&["tex", "uv", "texcoord", "color", "colour"])
    {
        Some(Attribute::Position)
    } else {
        None
    }
}

/// The roles of a program as a table: uniform, type, role, source, evidence.
pub fn render_table(program: &str, roles: &Roles) -> String {
    let mut rows: Vec<[String; 5]> = vec![[
        "uniform".into(),
        "type".into(),
        "role".into(),
        "from".into(),
        "evidence".into(),
    ]];
    for a in &roles.assigned {
        let role = match a.quantity {
            Some(q) if q.light_kind().is_some() && q != Quantity::FillColor => {
                format!("{} #{}", q.name(), a.light)
            }
            Some(q) => q.name().to_string(),
            None => "neutral".into(),
        };
        rows.push([
            crate::diagnostics::terminal_safe(&a.path),
            a.ty.clone(),
            role,
            a.source.name().into(),
            a.evidence.clone(),
        ]);
    }
    let mut widths = [0usize; 4];
    for r in &rows {
        for (w, c) in widths.iter_mut().zip(r.iter()) {
            *w = (*w).max(c.chars().count());
        }
    }
    let mut out = format!("{program}\n");
    for r in &rows {
        let mut line = String::from("  ");
        for (i, w) in widths.iter().enumerate() {
            line.push_str(&format!("{:<w$}  ", r[i], w = *w));
        }
        line.push_str(&r[4]);
        out.push_str(line.trim_end());
        out.push('\n');
    }
    for (loc, attr, why) in &roles.attributes {
        let what = match attr {
            Attribute::Position => "position",
            Attribute::Normal => "normal",
            Attribute::TexCoord => "texture coordinate",
            Attribute::Neutral => "neutral",
        };
        out.push_str(&format!(
            "  vertex input at location {loc}: the {what} ({why})\n"
        ));
    }
    out
}
