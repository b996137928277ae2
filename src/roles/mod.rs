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
pub mod profile;
pub mod vocabulary;
pub mod words;

use std::collections::BTreeMap;

use serde::Serialize;

use crate::diagnostics::did_you_mean;
use crate::diagnostics::{Diagnostic, Span};
use crate::front::Program;
pub use profile::{Attribute, Profile, Quantity};
use vocabulary::{AngleUnit, Field, Guess, Kind, Matrix, Shape};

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
    pub const ROLES_STRICT: Options = Options {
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
    pub fn as_profile(&self, profile: &Profile) -> Profile {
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

/// The number written in a light's own name (`pointLight1Pos`, `light_2_color`): its element
/// where no array index says, as numbered uniforms are bound element by element.
fn numbered(name: &str) -> Option<u32> {
    let digits: String = name
        .chars()
        .skip_while(|c| !c.is_ascii_digit())
        .take_while(|c| c.is_ascii_digit())
        .collect();
    digits.parse().ok().filter(|n| *n < 64)
}

/// What the vocabulary and the uses say about one leaf.
struct Inferred {
    guess: Guess,
    pow_exponent: bool,
    unit_by_use: Option<AngleUnit>,
}

fn kind_quantity(
    kind: Kind,
    field: Field,
    attenuated: bool,
    cone: (bool, AngleUnit),
) -> Option<Quantity> {
    use Quantity as Q;
    Some(match (kind, field) {
        (Kind::Directional, Field::Direction { towards: true }) => Q::DirLightToLight,
        (Kind::Directional, Field::Direction { .. } | Field::Position { .. }) => Q::DirLightDir,
        (Kind::Directional, Field::Intensity | Field::Colour) => Q::DirLightRadiance,
        (Kind::Point, Field::Position { view_space: true }) => Q::PointLightPosView,
        (Kind::Point, Field::Position { .. }) => Q::PointLightPos,
        (Kind::Point, Field::Intensity) => Q::PointLightIntensity,
        (Kind::Point, Field::Colour) if attenuated => Q::PointLightIntensity,
        (Kind::Point, Field::Colour) => Q::PointLightColour,
        (Kind::Spot, Field::Position { .. }) => Q::SpotLightPos,
        (Kind::Spot, Field::Direction { .. }) => Q::SpotLightDir,
        (Kind::Spot, Field::Intensity) => Q::SpotLightIntensity,
        (Kind::Spot, Field::Colour) if attenuated => Q::SpotLightIntensity,
        (Kind::Spot, Field::Colour) => Q::SpotLightColour,
        (Kind::Spot, Field::Cone { .. }) => match cone {
            (true, AngleUnit::Degrees) => Q::SpotLightTotalWidth,
            (true, AngleUnit::Radians) => Q::SpotLightRadTotalWidth,
            (true, AngleUnit::Cosine) => Q::SpotLightCosTotalWidth,
            (false, AngleUnit::Degrees) => Q::SpotLightFalloffStart,
            (false, AngleUnit::Radians) => Q::SpotLightRadFalloffStart,
            (false, AngleUnit::Cosine) => Q::SpotLightCosFalloffStart,
        },
        (_, Field::Ambient) => Q::LightAmbient,
        (_, Field::Constant) => Q::AttenuationConstant,
        (_, Field::Linear) => Q::AttenuationLinear,
        (_, Field::Quadratic) => Q::AttenuationQuadratic,
        (Kind::Directional, Field::Count) => Q::DirLightCount,
        (Kind::Point, Field::Count) => Q::PointLightCount,
        (Kind::Spot, Field::Count) => Q::SpotLightCount,
        _ => return None,
    })
}

fn describe(field: Field) -> &'static str {
    match field {
        Field::Position { view_space: true } => "a view-space position",
        Field::Position { .. } => "a position",
        Field::Direction { towards: true } => "the direction towards the light",
        Field::Direction { .. } => "a direction",
        Field::Intensity => "an intensity",
        Field::Colour => "a colour",
        Field::Ambient => "an ambient colour",
        Field::Constant | Field::Linear | Field::Quadratic => "an attenuation term",
        Field::Cone { .. } => "a cone angle",
        Field::Count => "a count",
        Field::Unknown => "a member",
    }
}

/// Infers the role of every uniform leaf of `program`.
pub fn infer(program: &Program, profile: &Profile, options: Options) -> Roles {
    let (leaves, truncated) = leaves(program);
    let mut diagnostics = Vec::new();
    if truncated {
        diagnostics.push(Diagnostic::warning(
            "too-many-uniforms",
            format!("the program declares more than {MAX_LEAVES} uniform values; those past it are not bound"),
        ));
    }
    // The telling uses of each unit, by the global they read.
    type ByGlobal =
        std::collections::HashMap<naga::Handle<naga::GlobalVariable>, Vec<(flow::Read, flow::Use)>>;
    let uses: Vec<ByGlobal> = if options.by == Binding::Roles {
        program
            .units
            .iter()
            .map(|u| {
                let mut m = ByGlobal::new();
                for (r, use_) in flow::uses(&u.module) {
                    m.entry(r.global).or_default().push((r, use_));
                }
                m
            })
            .collect()
    } else {
        Vec::new()
    };
    let defaults = Profile::default();
    let known: Vec<&str> = profile.uniforms.keys().map(String::as_str).collect();

    // One entry per path (a loose uniform both stages declare is one leaf).
    let mut firsts: Vec<&Leaf> = Vec::new();
    let mut seen_paths: std::collections::HashSet<&str> = std::collections::HashSet::new();
    for l in &leaves {
        if seen_paths.insert(l.path.as_str()) {
            firsts.push(l);
        }
    }
    let type_of = |l: &Leaf| {
        let u = &program.units[l.unit];
        crate::ir::type_name(&u.module, l.ty, u.language == crate::source::Language::Glsl)
    };

    // Pass 1: profile names, then what the words and uses say.
    let mut inferred: Vec<Option<Inferred>> = Vec::new();
    let mut assigned: Vec<Assigned> = Vec::new();
    for l in &firsts {
        let inner = &program.units[l.unit].module.types[l.ty].inner;
        let sh = shape(inner).expect("leaves have shapes");
        let mut a = Assigned {
            path: l.path.clone(),
            ty: type_of(l),
            quantity: None,
            light: l.index.unwrap_or(0),
            cap: None,
            kind: None,
            source: Source::Neutral,
            evidence: String::new(),
            transposed: false,
            shader_default: program.default_block.as_ref().is_some_and(|b| {
                let root = l.path.split(['.', '[']).next().unwrap_or("");
                b.members.iter().any(|m| m.name == root && m.initialized)
            }),
            decl: decl(program, l),
        };
        if let Some(q) = profile.uniform(&l.path) {
            a.quantity = Some(q);
            a.source = Source::Profile;
            a.evidence = if defaults.uniform(&l.path) == Some(q)
                && profile.uniforms.len() == defaults.uniforms.len()
            {
                format!("name `{}` (the course's)", l.path)
            } else {
                format!("profile: `{}`", l.path)
            };
            inferred.push(None);
            assigned.push(a);
            continue;
        }
        if options.by == Binding::Names {
            inferred.push(None);
            assigned.push(a);
            continue;
        }
        let mut pow_exponent = false;
        let mut unit_by_use = None;
        for (r, u) in uses[l.unit].get(&l.global).into_iter().flatten() {
            if r.reads(l.global, &l.access) {
                match u {
                    flow::Use::PowExponent => pow_exponent = true,
                    flow::Use::Degrees => unit_by_use = Some(AngleUnit::Degrees),
                    flow::Use::Radians => unit_by_use = unit_by_use.or(Some(AngleUnit::Radians)),
                }
            }
        }
        let guess = vocabulary::guess(&l.name, &l.context, sh);
        inferred.push(Some(Inferred {
            guess,
            pow_exponent,
            unit_by_use,
        }));
        assigned.push(a);
    }

    // Pass 1b: the matrices that carry the position into clip space, in product order.
    let overrides = if options.by == Binding::Roles {
        position_order(
            program, profile, &defaults, &leaves, &firsts, &assigned, &inferred,
        )
    } else {
        Order::default()
    };
    if overrides.row_vectors {
        for (l, a) in firsts.iter().zip(assigned.iter_mut()) {
            let inner = &program.units[l.unit].module.types[l.ty].inner;
            if matches!(inner, naga::TypeInner::Matrix { .. }) {
                a.transposed = true;
            }
        }
    }

    // Pass 2: settle each light's kind from all its fields.
    struct LightGroup {
        kind: Option<Kind>,
        fields: Vec<Field>,
        units: Vec<AngleUnit>,
        elements: u32,
    }
    // A light is a struct (or array of structs) below a top-level uniform; top-level light
    // uniforms (loose ones, parallel arrays, WGSL struct members) form one light per kind.
    let group_key = |l: &Leaf, g: &Guess| -> String {
        match g {
            Guess::Light { .. } if l.path.contains('.') => l.light_key.clone(),
            Guess::Light { kind, .. } => format!("loose:{}", kind.map_or("?", Kind::name)),
            _ => String::new(),
        }
    };
    let mut groups: BTreeMap<String, LightGroup> = BTreeMap::new();
    for (l, inf) in firsts.iter().zip(&inferred) {
        let Some(Inferred {
            guess: Guess::Light { kind, field, .. },
            unit_by_use,
            ..
        }) = inf
        else {
            continue;
        };
        let g = groups
            .entry(group_key(l, &inf.as_ref().unwrap().guess))
            .or_insert(LightGroup {
                kind: None,
                fields: Vec::new(),
                units: Vec::new(),
                elements: 1,
            });
        g.kind = g.kind.or(*kind);
        g.fields.push(*field);
        if let Field::Cone { unit, .. } = field {
            g.units.extend(unit_by_use.or(*unit));
        }
        let element = l.index.or_else(|| numbered(&l.name));
        g.elements = g.elements.max(element.map_or(1, |i| i + 1));
    }
    for g in groups.values_mut() {
        if g.kind.is_none() {
            let pos = g.fields.iter().any(|f| matches!(f, Field::Position { .. }));
            let dir = g
                .fields
                .iter()
                .any(|f| matches!(f, Field::Direction { .. }));
            let cone = g.fields.iter().any(|f| matches!(f, Field::Cone { .. }));
            // A light with colours only has its geometry written in the shader: a
            // directional light's radiance is what such a colour means without a distance.
            g.kind = Some(if cone || pos && dir {
                Kind::Spot
            } else if pos {
                Kind::Point
            } else {
                Kind::Directional
            });
        }
    }
    let has_view = |assigned: &[Assigned], inferred: &[Option<Inferred>]| {
        assigned
            .iter()
            .any(|a| matches!(a.quantity, Some(Quantity::View | Quantity::ModelView)))
            || inferred
                .iter()
                .flatten()
                .any(|i| matches!(i.guess, Guess::Matrix(Matrix::View | Matrix::ModelView)))
    };
    let view = has_view(&assigned, &inferred)
        || overrides
            .roles
            .values()
            .any(|(q, _)| matches!(q, Quantity::View | Quantity::ModelView));
    // The course's `normalMatrix` is view-space in the lecture's program and world-space in the
    // next homework's: the use decides (no view matrix read, no view-space lighting).
    if options.by == Binding::Roles && !view {
        for a in assigned.iter_mut() {
            let course = defaults.uniform(&a.path) == Some(Quantity::NormalMatrix)
                && profile.uniform(&a.path) == Some(Quantity::NormalMatrix);
            if course && a.source == Source::Profile {
                a.quantity = Some(Quantity::WorldNormalMatrix);
                a.source = Source::Dataflow;
                a.evidence = format!(
                    "name `{}` (the course's normal matrix); the program reads no view matrix, so it lights in world space",
                    a.path
                );
            }
        }
    }
    let cap_of = |kind: Option<Kind>| -> Option<u32> {
        groups
            .iter()
            .filter(|(k, g)| !k.starts_with("loose:") && (kind.is_none() || g.kind == kind))
            .map(|(_, g)| g.elements)
            .max()
    };

    let array_kinds: Vec<Kind> = groups
        .iter()
        .filter(|(k, _)| !k.starts_with("loose:"))
        .filter_map(|(_, g)| g.kind)
        .collect();
    let single = match array_kinds.as_slice() {
        [k] => Some(*k),
        _ => None,
    };

    // Pass 3: the quantity of each leaf.
    for ((l, inf), a) in firsts.iter().zip(&inferred).zip(assigned.iter_mut()) {
        let Some(inf) = inf else { continue };
        let mut guess = inf.guess.clone();
        if let Guess::Ambiguous(candidates, first) = &guess {
            let mut d = Diagnostic::warning(
                "ambiguous-role",
                format!(
                    "uniform `{}` could be {}; it is bound as the first",
                    l.path,
                    candidates.join(" or ")
                ),
            )
            .with_help(format!(
                "say which in a profile file: `{} = \"{}\"`",
                l.path, candidates[0]
            ));
            if let Some(s) = &a.decl {
                d = d.with_span(s.clone(), "its name fits more than one role");
            }
            diagnostics.push(d);
            guess = (**first).clone();
        }
        if inf.pow_exponent && matches!(guess, Guess::Unknown | Guess::Ns) {
            a.quantity = Some(Quantity::Ns);
            a.source = if guess == Guess::Ns {
                Source::Name
            } else {
                Source::Dataflow
            };
            a.evidence = if guess == Guess::Ns {
                format!("name `{}`; the exponent of `pow`", l.name)
            } else {
                "the exponent of the specular `pow`".into()
            };
            continue;
        }
        let named = |what: &str| format!("name `{}` ({what})", l.path);
        let (q, evidence) = match &guess {
            Guess::Matrix(m) => {
                let q = match m {
                    Matrix::Normal { world: false } if !view => {
                        a.quantity = Some(Quantity::WorldNormalMatrix);
                        a.source = Source::Dataflow;
                        a.evidence = format!(
                            "name `{}` (a normal matrix); the program reads no view matrix, so it lights in world space",
                            l.path
                        );
                        continue;
                    }
                    m => m.quantity(),
                };
                (Some(q), named("a matrix"))
            }
            Guess::Ka => (Some(Quantity::Ka), named("material ambient")),
            Guess::Kd => (Some(Quantity::Kd), named("material diffuse")),
            Guess::Ks => (Some(Quantity::Ks), named("material specular")),
            Guess::Ns => (Some(Quantity::Ns), named("shininess")),
            Guess::Ambient => (Some(Quantity::Ambient), named("the ambient light")),
            Guess::Camera => (Some(Quantity::CameraPos), named("the camera")),
            Guess::FillColor => (Some(Quantity::FillColor), named("the light marker")),
            Guess::TextureFlag => (
                Some(Quantity::TextureBound),
                named("a texture map is bound"),
            ),
            Guess::Light { field, .. } => {
                let key = group_key(l, &guess);
                let g = &groups[&key];
                let kind = g.kind.unwrap_or(Kind::Point);
                a.kind = Some(kind.name());
                if l.index.is_none() {
                    if let Some(n) = numbered(&l.name) {
                        a.light = n;
                    }
                }
                let attenuated = g
                    .fields
                    .iter()
                    .any(|f| matches!(f, Field::Constant | Field::Linear | Field::Quadratic));
                let cone = match field {
                    Field::Cone {
                        outer,
                        unit,
                        convention,
                    } => {
                        let outer = outer.unwrap_or_else(|| {
                            // A lone cut-off is the edge; beside an outer one, the inner.
                            !g.fields.iter().any(|f| {
                                matches!(
                                    f,
                                    Field::Cone {
                                        outer: Some(true),
                                        ..
                                    }
                                )
                            })
                        });
                        let u = inf
                            .unit_by_use
                            .or(*unit)
                            .or(g.units.first().copied())
                            .unwrap_or(*convention);
                        (outer, u)
                    }
                    _ => (false, AngleUnit::Degrees),
                };
                if *field == Field::Count {
                    let kind = vocabulary_kind(l);
                    let q = match kind {
                        Some(Kind::Directional) => Quantity::DirLightCount,
                        Some(Kind::Point) => Quantity::PointLightCount,
                        Some(Kind::Spot) => Quantity::SpotLightCount,
                        None => match single {
                            Some(Kind::Directional) => Quantity::DirLightCount,
                            Some(Kind::Point) => Quantity::PointLightCount,
                            Some(Kind::Spot) => Quantity::SpotLightCount,
                            None => Quantity::LightCount,
                        },
                    };
                    a.cap = cap_of(q.light_kind().map(|k| match k {
                        "directional" => Kind::Directional,
                        "point" => Kind::Point,
                        _ => Kind::Spot,
                    }));
                    (Some(q), named("a light count"))
                } else {
                    let q = kind_quantity(kind, *field, attenuated, cone);
                    let mut ev = format!(
                        "name `{}`: {} of a {} light",
                        l.path,
                        describe(*field),
                        kind.name()
                    );
                    if *field == Field::Colour && kind != Kind::Directional {
                        ev.push_str(if attenuated {
                            "; its light has attenuation terms, so the intensity"
                        } else {
                            "; no attenuation terms beside it, so the colour at the object (I / d²)"
                        });
                    }
                    if let (Field::Cone { .. }, Some(u)) = (field, inf.unit_by_use) {
                        ev.push_str(match u {
                            AngleUnit::Degrees => "; passed to `radians`, so in degrees",
                            AngleUnit::Radians => "; passed to `cos`, so in radians",
                            AngleUnit::Cosine => "",
                        });
                    }
                    (q, ev)
                }
            }
            Guess::Unknown | Guess::Ambiguous(..) => (None, String::new()),
        };
        if let Some(q) = q {
            a.quantity = Some(q);
            a.source = Source::Name;
            a.evidence = evidence;
        }
    }

    // A program with a model-view matrix and no view, world or view-projection matrix lights in
    // view space: its host can only have passed its light and camera uniforms in view space.
    let reads = |qs: &[Quantity]| {
        assigned
            .iter()
            .any(|a| a.quantity.is_some_and(|q| qs.contains(&q)))
            || overrides.roles.values().any(|(q, _)| qs.contains(q))
    };
    let view_only = options.by == Binding::Roles
        && reads(&[Quantity::ModelView])
        && !reads(&[Quantity::View, Quantity::World, Quantity::ViewProj]);
    if view_only {
        for a in assigned.iter_mut().filter(|a| a.source != Source::Profile) {
            let to = match a.quantity {
                Some(Quantity::PointLightPos) => Quantity::PointLightPosView,
                Some(Quantity::SpotLightPos) => Quantity::SpotLightPosView,
                Some(Quantity::SpotLightDir) => Quantity::SpotLightDirView,
                Some(Quantity::DirLightDir) => Quantity::DirLightDirView,
                Some(Quantity::DirLightToLight) => Quantity::DirLightToLightView,
                Some(Quantity::CameraPos) => Quantity::CameraPosView,
                _ => continue,
            };
            a.quantity = Some(to);
            a.evidence.push_str("; the program lights in view space (a model-view matrix, no view or world matrix), so in view space");
        }
    }

    for a in &mut assigned {
        if let Some((q, ev)) = overrides.roles.get(&a.path) {
            a.quantity = Some(*q);
            a.source = Source::Dataflow;
            a.evidence = ev.clone();
        }
        if a.transposed {
            a.evidence
                .push_str("; multiplied as a row vector (`v * M`), so bound transposed");
        }
    }

    // What nothing explains, and names one edit from a profile name.
    for (l, a) in firsts.iter().zip(assigned.iter_mut()) {
        if a.quantity.is_some() {
            // GL hosts set uniforms by name; a WGSL host fills a buffer, names aside.
            let glsl = program.units[l.unit].language == crate::source::Language::Glsl;
            if options.by == Binding::Roles && a.source != Source::Profile && glsl {
                if let Some(best) = near_miss(&a.path, &known) {
                    let mut d = Diagnostic::warning(
                        "near-miss-name",
                        format!(
                            "uniform `{}` is bound by its role, but a host that sets `{best}` by name leaves it zero",
                            a.path
                        ),
                    )
                    .with_help(format!("did you mean `{best}`? (uniform names are case-sensitive, as in GL)"));
                    if let Some(s) = &a.decl {
                        d = d.with_span(s.clone(), format!("one edit from `{best}`"));
                    }
                    diagnostics.push(d);
                }
            }
            continue;
        }
        let name = &a.path;
        if options.unexplained == Unexplained::Error || options.by == Binding::Names {
            let mut d = Diagnostic::error(
                "unbound-uniform",
                format!("uniform `{name}` is declared but nothing provides it"),
            );
            d = match &a.decl {
                Some(s) => d.with_span(s.clone(), "not in the binding profile"),
                None => d,
            };
            d = if let Some(best) = did_you_mean(name, known.iter().copied()) {
                d.with_help(format!(
                    "did you mean `{best}`? (uniform names are case-sensitive, as in GL)"
                ))
            } else if options.by == Binding::Roles {
                d.with_help(format!("nothing in its name or use says what it is: name it as the course does, or add a profile line (`{name} = \"kd\"`, see `shadecheck roles`)"))
            } else {
                d.with_help("name it as the course does (see `shadecheck render --help`), or map it in a profile file (--profile)")
            };
            diagnostics.push(d);
        } else {
            let matrix = a.ty.starts_with("mat");
            a.evidence = if matrix {
                "nothing explains it; bound to the identity".into()
            } else {
                "nothing explains it; bound to zero".into()
            };
            let mut d = Diagnostic::warning(
                "neutral-uniform",
                format!("nothing says what uniform `{name}` ({}) is; it is bound to a neutral value", a.ty),
            )
            .with_help(format!("if it matters, add a profile line: `{name} = \"...\"` (see `shadecheck roles --emit-profile`)"));
            if let Some(s) = &a.decl {
                d = d.with_span(
                    s.clone(),
                    if matrix {
                        "bound to the identity"
                    } else {
                        "bound to zero"
                    },
                );
            }
            diagnostics.push(d);
        }
    }
    // Diagnostics need a file where they have no span.
    for d in &mut diagnostics {
        if d.primary.is_none() {
            if let Some(u) = program.units.first() {
                *d = d.clone().in_file(u.file);
            }
        }
    }
    let attributes = if options.by == Binding::Roles {
        attributes_by_use(program, &leaves, &assigned)
    } else {
        Vec::new()
    };
    Roles {
        attributes,
        by: options.by,
        unexplained: options.unexplained,
        leaves,
        assigned,
        diagnostics,
    }
}

/// What the position products say about the matrices.
#[derive(Default)]
struct Order {
    /// Roles the product order gives, where the names do not make a consistent chain.
    roles: BTreeMap<String, (Quantity, String)>,
    /// The program multiplies the position as a row vector (`v * M * V * P`).
    row_vectors: bool,
}

/// Whether matrices applied right to left carry object space to clip space.
fn consistent(chain: &[Option<Quantity>]) -> bool {
    let mut at = profile::Space::Object;
    for q in chain.iter().rev() {
        match q.and_then(Quantity::space) {
            Some(profile::SpaceRole::Maps {
                from,
                to,
                normals: false,
            }) if from == at => at = to,
            _ => return false,
        }
    }
    at == profile::Space::Clip
}

#[allow(clippy::too_many_arguments)]
fn position_order(
    program: &Program,
    profile: &Profile,
    defaults: &Profile,
    leaves: &[Leaf],
    firsts: &[&Leaf],
    assigned: &[Assigned],
    inferred: &[Option<Inferred>],
) -> Order {
    let mut order = Order::default();
    let named = |i: usize| -> Option<Quantity> {
        assigned[i]
            .quantity
            .or_else(|| match &inferred[i].as_ref()?.guess {
                Guess::Matrix(m) => Some(m.quantity()),
                _ => None,
            })
    };
    for (ui, unit) in program.units.iter().enumerate() {
        for factors in flow::position_products(&unit.module) {
            let mut mats: Vec<usize> = Vec::new();
            let mut vertex_first = None;
            for f in &factors {
                let leaf = match f {
                    flow::Factor::Uniform(r) => leaves.iter().find(|l| {
                        l.unit == ui
                            && r.reads(l.global, &l.access)
                            && matches!(
                                unit.module.types[l.ty].inner,
                                naga::TypeInner::Matrix { .. }
                            )
                    }),
                    flow::Factor::Vertex | flow::Factor::Argument(..) => None,
                };
                match leaf.and_then(|l| firsts.iter().position(|f| f.path == l.path)) {
                    Some(i) => mats.push(i),
                    None => {
                        let uniform = matches!(f, flow::Factor::Uniform(r)
                            if unit.module.global_variables[r.global].space == naga::AddressSpace::Uniform);
                        if !uniform && vertex_first.is_none() {
                            vertex_first = Some(mats.is_empty());
                        }
                    }
                }
            }
            if mats.is_empty() {
                continue;
            }
            if vertex_first == Some(true) {
                order.row_vectors = true;
                mats.reverse();
            }
            let names: Vec<Option<Quantity>> = mats.iter().map(|&i| named(i)).collect();
            if consistent(&names) {
                continue;
            }
            use Quantity::*;
            let expected: &[Quantity] = match names.as_slice() {
                [_] => &[Mvp],
                [Some(Proj), _] | [_, Some(ModelView)] => &[Proj, ModelView],
                [Some(ViewProj), _] | [_, Some(World)] => &[ViewProj, World],
                [_, _] => &[Proj, ModelView],
                [_, _, _] => &[Proj, View, World],
                _ => continue,
            };
            let n = mats.len();
            for (k, (&i, want)) in mats.iter().zip(expected).enumerate() {
                let path = &firsts[i].path;
                let from_file = profile.uniform(path).is_some()
                    && profile.uniform(path) != defaults.uniform(path);
                if from_file || names[k] == Some(*want) {
                    continue;
                }
                let pos = ["first", "second", "third"][k.min(2)];
                order.roles.insert(
                    path.clone(),
                    (
                        *want,
                        format!(
                            "the {pos} of {n} matrices multiplying the position into clip space (projection * view * model order); its name says {}",
                            names[k].map_or("nothing", Quantity::name)
                        ),
                    ),
                );
            }
        }
    }
    order
}

/// The vertex inputs the IR shows the use of: the position (the input of the clip-space
/// product) and the normal (the input a normal-matrix role multiplies).
fn attributes_by_use(
    program: &Program,
    leaves: &[Leaf],
    assigned: &[Assigned],
) -> Vec<(u32, Attribute, String)> {
    let Some(vs) = program.entry(crate::source::Stage::Vertex) else {
        return Vec::new();
    };
    let unit = &program.units[vs.unit];
    let m = &unit.module;
    let mut out: Vec<(u32, Attribute, String)> = Vec::new();
    let inputs = |factors: &[flow::Factor]| -> Vec<u32> {
        factors
            .iter()
            .filter_map(|f| flow::input_location(m, f))
            .collect()
    };
    for factors in flow::position_products(m) {
        if let [loc] = inputs(&factors).as_slice() {
            if !out.iter().any(|(l, _, _)| l == loc) {
                out.push((
                    *loc,
                    Attribute::Position,
                    "it is carried into gl_Position".into(),
                ));
            }
        }
    }
    // The normal-matrix leaves of the vertex unit, found once (a program may have thousands of
    // leaves and products).
    let normal_paths: std::collections::HashSet<&str> = assigned
        .iter()
        .filter(|a| {
            matches!(
                a.quantity,
                Some(Quantity::NormalMatrix | Quantity::WorldNormalMatrix)
            )
        })
        .map(|a| a.path.as_str())
        .collect();
    let normal_leaves: Vec<&Leaf> = leaves
        .iter()
        .filter(|l| l.unit == vs.unit && normal_paths.contains(l.path.as_str()))
        .collect();
    let normal_matrix = |f: &flow::Factor| -> bool {
        let flow::Factor::Uniform(r) = f else {
            return false;
        };
        normal_leaves.iter().any(|l| r.reads(l.global, &l.access))
    };
    for factors in flow::vertex_products(m) {
        if !factors.iter().any(normal_matrix) {
            continue;
        }
        if let [loc] = inputs(&factors).as_slice() {
            if !out.iter().any(|(l, _, _)| l == loc) {
                out.push((
                    *loc,
                    Attribute::Normal,
                    "a normal matrix multiplies it".into(),
                ));
            }
        }
    }
    out
}

/// A light kind named in a count's own words or context (`numPointLights`).
fn vocabulary_kind(l: &Leaf) -> Option<Kind> {
    let w: Vec<String> = std::iter::once(&l.name)
        .chain(&l.context)
        .flat_map(|x| words::meaningful(x))
        .collect();
    if w.iter().any(|x| x == "spot") {
        Some(Kind::Spot)
    } else if w.iter().any(|x| x == "point") {
        Some(Kind::Point)
    } else if w.iter().any(|x| x == "dir" || x == "directional") {
        Some(Kind::Directional)
    } else {
        None
    }
}

/// A profile name that differs from `name` by case or one edit.
fn near_miss<'a>(name: &str, known: &[&'a str]) -> Option<&'a str> {
    known.iter().copied().find(|k| {
        *k != name
            && (k.eq_ignore_ascii_case(name) || strsim::levenshtein(k, name) == 1 && name.len() > 2)
    })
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
