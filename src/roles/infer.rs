//! The inference itself: [`infer`] takes a validated [`Program`] and a [`Profile`] and gives
//! [`Roles`], in passes over the program's uniform leaves (one per path):
//! 1. a profile name, else the vocabulary's guess and the telling uses of the leaf (`pow`
//!    exponents, `radians` and `cos` arguments);
//! 2. the order of the matrices that carry the position into clip space (names that do not
//!    make a consistent chain give way to it; `v * M` products bind matrices transposed);
//! 3. each light's kind from all its fields, then each leaf's quantity;
//! 4. view-space lighting where the program has a model-view matrix and no view or world one;
//! 5. a neutral value or an `unbound-uniform` error for what nothing explains, and near-miss
//!    names a name-setting host would leave zero.

use std::collections::BTreeMap;

use super::{
    decl, flow, leaves, profile, shape, vocabulary, words, Assigned, Binding, Leaf, Options, Roles,
    Source, Unexplained, MAX_LEAVES,
};
use super::{Attribute, Profile, Quantity};
use crate::diagnostics::{did_you_mean, Diagnostic};
use crate::front::Program;
use vocabulary::{AngleUnit, Field, Guess, Kind, Matrix};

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

/// The telling uses of each unit, by the global they read.
type ByGlobal =
    std::collections::HashMap<naga::Handle<naga::GlobalVariable>, Vec<(flow::Read, flow::Use)>>;

/// What every pass reads: the program, the names it is bound by and the options.
struct Context<'a> {
    program: &'a Program,
    profile: &'a Profile,
    /// The course's own profile, to tell its names from a profile file's.
    defaults: Profile,
    /// Every name the profile binds, for near-miss and did-you-mean help.
    known: Vec<&'a str>,
    options: Options,
}

/// One light (a struct, an array element family, or the loose uniforms of one kind) and what
/// its fields say.
struct LightGroup {
    kind: Option<Kind>,
    fields: Vec<Field>,
    units: Vec<AngleUnit>,
    elements: u32,
}

/// The lights of a program, by [`group_key`].
struct Lights {
    groups: BTreeMap<String, LightGroup>,
    /// The kind of the program's only light array, if it has exactly one.
    single: Option<Kind>,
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
    let cx = Context {
        program,
        profile,
        defaults: Profile::default(),
        known: profile.uniforms.keys().map(String::as_str).collect(),
        options,
    };
    let roles = options.by == Binding::Roles;
    let uses = if roles {
        uses_by_global(program)
    } else {
        Vec::new()
    };
    let firsts = first_leaves(&leaves);

    // Pass 1: profile names, then what the words and uses say.
    let (mut assigned, inferred): (Vec<Assigned>, Vec<Option<Inferred>>) =
        firsts.iter().map(|l| cx.first_look(l, &uses)).unzip();

    // Pass 1b: the matrices that carry the position into clip space, in product order.
    let overrides = if roles {
        position_order(
            program,
            profile,
            &cx.defaults,
            &leaves,
            &firsts,
            &assigned,
            &inferred,
        )
    } else {
        Order::default()
    };
    if overrides.row_vectors {
        mark_transposed(program, &firsts, &mut assigned);
    }

    // Pass 2: settle each light's kind from all its fields.
    let lights = Lights::new(&firsts, &inferred);
    let view = reads_view(&assigned, &inferred, &overrides);
    if roles && !view {
        cx.course_normal_matrix_in_world(&mut assigned);
    }

    // Pass 3: the quantity of each leaf.
    for ((l, inf), a) in firsts.iter().zip(&inferred).zip(assigned.iter_mut()) {
        if let Some(inf) = inf {
            cx.settle(l, inf, a, &lights, view, &mut diagnostics);
        }
    }
    if roles && lights_in_view_space(&assigned, &overrides) {
        move_to_view_space(&mut assigned);
    }
    apply_overrides(&mut assigned, &overrides);
    for (l, a) in firsts.iter().zip(assigned.iter_mut()) {
        cx.explain(l, a, &mut diagnostics);
    }
    // Diagnostics need a file where they have no span.
    for d in &mut diagnostics {
        if d.primary.is_none() {
            if let Some(u) = program.units.first() {
                *d = d.clone().in_file(u.file);
            }
        }
    }
    let attributes = if roles {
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

/// The telling uses (`pow` exponents, `radians` and `cos` arguments) of each unit's globals.
fn uses_by_global(program: &Program) -> Vec<ByGlobal> {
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
}

/// One entry per path: a loose uniform both stages declare is one leaf.
fn first_leaves(leaves: &[Leaf]) -> Vec<&Leaf> {
    let mut seen_paths = std::collections::HashSet::new();
    leaves
        .iter()
        .filter(|l| seen_paths.insert(l.path.as_str()))
        .collect()
}

/// Every matrix leaf is bound transposed: the program multiplies as row vectors (`v * M`).
fn mark_transposed(program: &Program, firsts: &[&Leaf], assigned: &mut [Assigned]) {
    for (l, a) in firsts.iter().zip(assigned.iter_mut()) {
        let inner = &program.units[l.unit].module.types[l.ty].inner;
        if matches!(inner, naga::TypeInner::Matrix { .. }) {
            a.transposed = true;
        }
    }
}

/// The key of a leaf's light: a light struct's own (`lights[]`), or one per kind for top-level
/// light uniforms (loose ones, parallel arrays, WGSL struct members); empty for other leaves.
fn group_key(l: &Leaf, g: &Guess) -> String {
    match g {
        Guess::Light { .. } if l.path.contains('.') => l.light_key.clone(),
        Guess::Light { kind, .. } => format!("loose:{}", kind.map_or("?", Kind::name)),
        _ => String::new(),
    }
}

impl Lights {
    /// Groups the light fields into lights and settles each light's kind from all its fields.
    fn new(firsts: &[&Leaf], inferred: &[Option<Inferred>]) -> Lights {
        let mut groups: BTreeMap<String, LightGroup> = BTreeMap::new();
        for (l, inf) in firsts.iter().zip(inferred) {
            let Some(inf) = inf else { continue };
            let Guess::Light { kind, field, .. } = &inf.guess else {
                continue;
            };
            let g = groups
                .entry(group_key(l, &inf.guess))
                .or_insert(LightGroup {
                    kind: None,
                    fields: Vec::new(),
                    units: Vec::new(),
                    elements: 1,
                });
            g.kind = g.kind.or(*kind);
            g.fields.push(*field);
            if let Field::Cone { unit, .. } = field {
                g.units.extend(inf.unit_by_use.or(*unit));
            }
            let element = l.index.or_else(|| numbered(&l.name));
            g.elements = g.elements.max(element.map_or(1, |i| i + 1));
        }
        for g in groups.values_mut() {
            g.kind = g.kind.or_else(|| Some(kind_from_fields(&g.fields)));
        }
        let array_kinds: Vec<Kind> = groups
            .iter()
            .filter(|(k, _)| !k.starts_with("loose:"))
            .filter_map(|(_, g)| g.kind)
            .collect();
        let single = match array_kinds.as_slice() {
            [k] => Some(*k),
            _ => None,
        };
        Lights { groups, single }
    }

    /// The most elements the program's light arrays of `kind` (of any kind for `None`) hold.
    fn cap_of(&self, kind: Option<Kind>) -> Option<u32> {
        self.groups
            .iter()
            .filter(|(k, g)| !k.starts_with("loose:") && (kind.is_none() || g.kind == kind))
            .map(|(_, g)| g.elements)
            .max()
    }
}

/// The kind of a light no name says: a cone, or a position with a direction, make a spot; a
/// position alone a point light; otherwise directional.
fn kind_from_fields(fields: &[Field]) -> Kind {
    let pos = fields.iter().any(|f| matches!(f, Field::Position { .. }));
    let dir = fields.iter().any(|f| matches!(f, Field::Direction { .. }));
    let cone = fields.iter().any(|f| matches!(f, Field::Cone { .. }));
    // A light with colours only has its geometry written in the shader: a directional light's
    // radiance is what such a colour means without a distance.
    if cone || pos && dir {
        Kind::Spot
    } else if pos {
        Kind::Point
    } else {
        Kind::Directional
    }
}

/// Whether the program reads a view (or model-view) matrix, by any evidence so far.
fn reads_view(assigned: &[Assigned], inferred: &[Option<Inferred>], overrides: &Order) -> bool {
    assigned
        .iter()
        .any(|a| matches!(a.quantity, Some(Quantity::View | Quantity::ModelView)))
        || inferred
            .iter()
            .flatten()
            .any(|i| matches!(i.guess, Guess::Matrix(Matrix::View | Matrix::ModelView)))
        || overrides
            .roles
            .values()
            .any(|(q, _)| matches!(q, Quantity::View | Quantity::ModelView))
}

/// A program with a model-view matrix and no view, world or view-projection matrix lights in
/// view space: its host can only have passed its light and camera uniforms in view space.
fn lights_in_view_space(assigned: &[Assigned], overrides: &Order) -> bool {
    let reads = |qs: &[Quantity]| {
        assigned
            .iter()
            .any(|a| a.quantity.is_some_and(|q| qs.contains(&q)))
            || overrides.roles.values().any(|(q, _)| qs.contains(q))
    };
    reads(&[Quantity::ModelView]) && !reads(&[Quantity::View, Quantity::World, Quantity::ViewProj])
}

/// The view-space twin of each light and camera quantity not bound by a profile.
fn move_to_view_space(assigned: &mut [Assigned]) {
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

/// The roles the position product's order gives win over names; transposed matrices say so.
fn apply_overrides(assigned: &mut [Assigned], overrides: &Order) {
    for a in assigned {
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
}

impl Context<'_> {
    /// Pass 1 for one leaf: its profile name if it has one, else what its words and the
    /// program's uses of it say (nothing more where names alone bind).
    fn first_look(&self, l: &Leaf, uses: &[ByGlobal]) -> (Assigned, Option<Inferred>) {
        let program = self.program;
        let u = &program.units[l.unit];
        let mut a = Assigned {
            path: l.path.clone(),
            ty: crate::ir::type_name(&u.module, l.ty, u.language == crate::source::Language::Glsl),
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
        if let Some(q) = self.profile.uniform(&l.path) {
            a.quantity = Some(q);
            a.source = Source::Profile;
            a.evidence = if self.defaults.uniform(&l.path) == Some(q)
                && self.profile.uniforms.len() == self.defaults.uniforms.len()
            {
                format!("name `{}` (the course's)", l.path)
            } else {
                format!("profile: `{}`", l.path)
            };
            return (a, None);
        }
        if self.options.by == Binding::Names {
            return (a, None);
        }
        let mut pow_exponent = false;
        let mut unit_by_use = None;
        for (r, use_) in uses[l.unit].get(&l.global).into_iter().flatten() {
            if r.reads(l.global, &l.access) {
                match use_ {
                    flow::Use::PowExponent => pow_exponent = true,
                    flow::Use::Degrees => unit_by_use = Some(AngleUnit::Degrees),
                    flow::Use::Radians => unit_by_use = unit_by_use.or(Some(AngleUnit::Radians)),
                }
            }
        }
        let sh = shape(&u.module.types[l.ty].inner).expect("leaves have shapes");
        let guess = vocabulary::guess(&l.name, &l.context, sh);
        let inferred = Inferred {
            guess,
            pow_exponent,
            unit_by_use,
        };
        (a, Some(inferred))
    }

    /// The course's `normalMatrix` is view-space in the lecture's program and world-space in
    /// the next homework's: the use decides (no view matrix read, no view-space lighting).
    fn course_normal_matrix_in_world(&self, assigned: &mut [Assigned]) {
        for a in assigned.iter_mut() {
            let course = self.defaults.uniform(&a.path) == Some(Quantity::NormalMatrix)
                && self.profile.uniform(&a.path) == Some(Quantity::NormalMatrix);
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

    /// Pass 3 for one leaf the profile does not name: its quantity from its guess (an
    /// ambiguous one warned of and bound as its first candidate) and a `pow` exponent's use.
    fn settle(
        &self,
        l: &Leaf,
        inf: &Inferred,
        a: &mut Assigned,
        lights: &Lights,
        view: bool,
        diagnostics: &mut Vec<Diagnostic>,
    ) {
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
            return;
        }
        let named = |what: &str| format!("name `{}` ({what})", l.path);
        let (q, evidence) = match &guess {
            Guess::Matrix(Matrix::Normal { world: false }) if !view => {
                a.quantity = Some(Quantity::WorldNormalMatrix);
                a.source = Source::Dataflow;
                a.evidence = format!(
                    "name `{}` (a normal matrix); the program reads no view matrix, so it lights in world space",
                    l.path
                );
                return;
            }
            Guess::Matrix(m) => (Some(m.quantity()), named("a matrix")),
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
            Guess::Light { field, .. } => light_field(l, inf, &guess, *field, a, lights),
            Guess::Unknown | Guess::Ambiguous(..) => (None, String::new()),
        };
        if let Some(q) = q {
            a.quantity = Some(q);
            a.source = Source::Name;
            a.evidence = evidence;
        }
    }

    /// What nothing explains (a neutral value with a warning, or an `unbound-uniform` error),
    /// and a role-bound name one edit from a profile name (a name-setting host leaves it zero).
    fn explain(&self, l: &Leaf, a: &mut Assigned, diagnostics: &mut Vec<Diagnostic>) {
        let roles = self.options.by == Binding::Roles;
        if a.quantity.is_some() {
            // GL hosts set uniforms by name; a WGSL host fills a buffer, names aside.
            let glsl = self.program.units[l.unit].language == crate::source::Language::Glsl;
            if roles && a.source != Source::Profile && glsl {
                if let Some(best) = near_miss(&a.path, &self.known) {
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
            return;
        }
        let name = &a.path;
        if self.options.unexplained == Unexplained::Error || !roles {
            let mut d = Diagnostic::error(
                "unbound-uniform",
                format!("uniform `{name}` is declared but nothing provides it"),
            );
            d = match &a.decl {
                Some(s) => d.with_span(s.clone(), "not in the binding profile"),
                None => d,
            };
            d = if let Some(best) = did_you_mean(name, self.known.iter().copied()) {
                d.with_help(format!(
                    "did you mean `{best}`? (uniform names are case-sensitive, as in GL)"
                ))
            } else if roles {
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
}

/// A light field's quantity and evidence, from its light's kind and fields: a colour beside
/// attenuation terms is an intensity; a cone angle's edge and unit come from its words, its
/// use and its light's other cone fields; a count is of its own kind or the only array's.
fn light_field(
    l: &Leaf,
    inf: &Inferred,
    guess: &Guess,
    field: Field,
    a: &mut Assigned,
    lights: &Lights,
) -> (Option<Quantity>, String) {
    let g = &lights.groups[&group_key(l, guess)];
    let kind = g.kind.unwrap_or(Kind::Point);
    a.kind = Some(kind.name());
    if l.index.is_none() {
        if let Some(n) = numbered(&l.name) {
            a.light = n;
        }
    }
    let named = |what: &str| format!("name `{}` ({what})", l.path);
    if field == Field::Count {
        let q = match vocabulary_kind(l).or(lights.single) {
            Some(Kind::Directional) => Quantity::DirLightCount,
            Some(Kind::Point) => Quantity::PointLightCount,
            Some(Kind::Spot) => Quantity::SpotLightCount,
            None => Quantity::LightCount,
        };
        a.cap = lights.cap_of(q.light_kind().map(|k| match k {
            "directional" => Kind::Directional,
            "point" => Kind::Point,
            _ => Kind::Spot,
        }));
        return (Some(q), named("a light count"));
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
            // A lone cut-off is the edge; beside an outer one, the inner.
            let outer = outer.unwrap_or_else(|| {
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
                .or(unit)
                .or(g.units.first().copied())
                .unwrap_or(convention);
            (outer, u)
        }
        _ => (false, AngleUnit::Degrees),
    };
    let q = kind_quantity(kind, field, attenuated, cone);
    let mut ev = format!(
        "name `{}`: {} of a {} light",
        l.path,
        describe(field),
        kind.name()
    );
    if field == Field::Colour && kind != Kind::Directional {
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
