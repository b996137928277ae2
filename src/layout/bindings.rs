//! Binding checks: what a program declares against what its host provides.
//!
//! In: a validated [`Program`] and a [`Provider`]: the renderer's binding [`Profile`] (what
//! `shadecheck check` uses without `--host`) or a host [`Manifest`] (a small TOML file listing the
//! uniforms the host sets, as the lecture's `GetUniformVariableLocation` asks for them, so a C++
//! course program can be checked too). Out: diagnostics:
//! - `unbound-uniform`: a uniform nothing provides, with a did-you-mean (`ks` suggests `Ks`).
//!   A warning against the profile, which is only the renderer's guess at the host's names; an
//!   error against a manifest, which is the user's own statement of what the host sets. Against
//!   the profile, storage buffers and textures are left out (the renderer binds uniforms only).
//! - `unknown-uniform` (warning): a manifest name no stage declares: `glGetUniformLocation`
//!   returns -1 and the value goes nowhere.
//! - `unused-uniform` (warning): declared but read by no entry point (naga's per-entry-point
//!   global use; for GL's loose uniforms, whether any reachable function reads the member). GL
//!   optimizes such a uniform away and its location is -1; wgpu's automatic layout leaves such a
//!   binding out.
//! - `uniform-type-mismatch`: a block declared with other members in another stage, or a
//!   uniform whose type differs from the manifest's (loose GL uniforms across stages are checked
//!   by the dialect pass already).
//! - `binding-collision`: two resources on one group and binding used in one pipeline (entry
//!   points paired as [`check::pipelines`](crate::check::pipelines) pairs them): a shadow pass's
//!   `vs_bake` and the forward pass's `vs_main`/`fs_main` can each put their own buffer at group 0,
//!   binding 0. A resource no entry point uses is in no pipeline, so it collides with none.
//! - `over-limit`: over `wgpu::Limits::default()` (a uniform buffer over 64 KiB, more bind groups,
//!   bindings or buffers per stage than a default device allows). The limits are copied into
//!   [`DEFAULT_LIMITS`] so that this check builds without wgpu; a test under the `render` feature
//!   compares the copy with wgpu's.
//!
//! Manifest format: `blocks = ["Material"]` (first: TOML keys after a table header belong to the
//! table) lists the uniform and storage blocks (or WGSL struct variables) the host binds a buffer
//! to; `[uniforms]` maps a name to its type, GLSL (`vec3`, `mat4`, `float[4]`) or WGSL
//! (`vec3<f32>`, `vec3f`, `mat4x4f`) spelling.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use naga::Handle;
use serde::Deserialize;

use crate::diagnostics::did_you_mean;
use crate::diagnostics::{Diagnostic, FileId, SourceDb, Span};
use crate::dialect::DEFAULT_BLOCK;
use crate::front::{EntryRef, Program, Unit};
use crate::roles::Profile;
use crate::source::{Language, Stage};

use super::ShaderBlock;

/// What the host provides.
#[derive(Debug, Clone, Copy)]
pub enum Provider<'a> {
    /// The renderer's binding profile (`Profile::default()` in `check`): findings are warnings.
    Profile(&'a Profile),
    /// A host manifest: findings are errors.
    Manifest(&'a Manifest),
}

/// A uniform the host sets.
#[derive(Debug, Clone)]
pub struct HostUniform {
    pub name: String,
    /// As the manifest writes it.
    pub ty: String,
    pub name_span: Span,
    pub ty_span: Span,
}

/// A host manifest, read from TOML in the [`SourceDb`] so findings can point into it.
#[derive(Debug, Clone)]
pub struct Manifest {
    pub file: FileId,
    pub uniforms: Vec<HostUniform>,
    /// Blocks the host binds a buffer to.
    pub blocks: Vec<(String, Span)>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawManifest {
    #[serde(default)]
    uniforms: BTreeMap<toml::Spanned<String>, toml::Spanned<String>>,
    #[serde(default)]
    blocks: Vec<toml::Spanned<String>>,
}

impl Manifest {
    /// Reads a manifest file into the database.
    pub fn load(db: &mut SourceDb, path: &Path) -> Result<Manifest, Diagnostic> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            Diagnostic::error(
                "io",
                format!("cannot read host manifest `{}`: {e}", path.display()),
            )
            .at_path(path)
        })?;
        let id = db.add(path, text);
        Self::parse(db, id)
    }

    pub fn parse(db: &SourceDb, file: FileId) -> Result<Manifest, Diagnostic> {
        let raw: RawManifest = toml::from_str(db.text(file)).map_err(|e| {
            let d = Diagnostic::error(
                "host-manifest",
                format!("invalid host manifest: {}", e.message()),
            )
            .with_help(
                "a manifest has `blocks = [\"Block\", ...]` first, then `[uniforms]` with `name = \"type\"` lines",
            );
            match e.span() {
                Some(r) => d.with_span(Span::new(file, r), ""),
                None => d.in_file(file),
            }
        })?;
        Ok(Manifest {
            file,
            uniforms: raw
                .uniforms
                .into_iter()
                .map(|(k, v)| HostUniform {
                    name_span: Span::new(file, k.span()),
                    ty_span: Span::new(file, v.span()),
                    name: k.into_inner(),
                    ty: v.into_inner(),
                })
                .collect(),
            blocks: raw
                .blocks
                .into_iter()
                .map(|b| (b.get_ref().clone(), Span::new(file, b.span())))
                .collect(),
        })
    }

    fn uniform(&self, name: &str) -> Option<&HostUniform> {
        self.uniforms.iter().find(|u| u.name == name)
    }
}

/// One spelling for GLSL and WGSL types: `vec3<f32>`, `vec3f` and `vec3` are `vec3`;
/// `mat4x4<f32>` is `mat4`; `array<f32, 4>` is `float[4]`.
pub(crate) fn canonical_type(t: &str) -> String {
    let t: String = t.split_whitespace().collect();
    if let Some(inner) = t.strip_prefix("array<").and_then(|r| r.strip_suffix('>')) {
        return match inner.rsplit_once(',') {
            Some((e, n)) => format!("{}[{n}]", canonical_type(e)),
            None => format!("{}[]", canonical_type(inner)),
        };
    }
    if let Some(i) = t.find('[') {
        return format!("{}{}", canonical_type(&t[..i]), &t[i..]);
    }
    match t.as_str() {
        "f32" => return "float".into(),
        "f64" => return "double".into(),
        "i32" => return "int".into(),
        "u32" => return "uint".into(),
        _ => {}
    }
    if let Some(rest) = t.strip_prefix("vec") {
        if let Some(n) = rest.get(..1).filter(|n| matches!(*n, "2" | "3" | "4")) {
            let prefix = match &rest[1..] {
                "" | "f" | "<f32>" => "",
                "i" | "<i32>" => "i",
                "u" | "<u32>" => "u",
                "<bool>" => "b",
                "<f64>" => "d",
                _ => return t,
            };
            return format!("{prefix}vec{n}");
        }
    }
    if let Some(rest) = t.strip_prefix("mat") {
        let dims: String = rest
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == 'x')
            .collect();
        if matches!(&rest[dims.len()..], "" | "f" | "<f32>") && !dims.is_empty() {
            let (c, r) = dims.split_once('x').unwrap_or((&dims, &dims));
            return if c == r {
                format!("mat{c}")
            } else {
                format!("mat{c}x{r}")
            };
        }
    }
    t
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Uniform,
    Storage,
    Texture,
    StorageTexture,
    Sampler,
    Other,
}

impl Kind {
    fn word(self) -> &'static str {
        match self {
            Kind::Uniform => "uniform buffer",
            Kind::Storage => "storage buffer",
            Kind::Texture => "texture",
            Kind::StorageTexture => "storage texture",
            Kind::Sampler => "sampler",
            Kind::Other => "resource",
        }
    }
}

/// A bound global of the program, merged across the units that declare it.
#[derive(Debug, Clone)]
struct Resource {
    unit: usize,
    global: Handle<naga::GlobalVariable>,
    /// A GLSL block's type name; otherwise the variable's name.
    name: String,
    kind: Kind,
    group: u32,
    binding: u32,
    size: u32,
    span: Option<Span>,
    /// Stages whose entry points use it.
    stages: Vec<Stage>,
    /// The entry points that use it.
    entries: Vec<EntryRef>,
    default_block: bool,
    /// A uniform or storage block with members (GLSL block, WGSL struct variable).
    block: bool,
}

fn resources(program: &Program) -> Vec<Resource> {
    let mut out: Vec<Resource> = Vec::new();
    for (ui, unit) in program.units.iter().enumerate() {
        let m = &unit.module;
        let glsl = unit.language == Language::Glsl;
        for (h, g) in m.global_variables.iter() {
            let Some(rb) = &g.binding else { continue };
            let t = &m.types[g.ty];
            let kind = match (g.space, &t.inner) {
                (naga::AddressSpace::Uniform, _) => Kind::Uniform,
                (naga::AddressSpace::Storage { .. }, _) => Kind::Storage,
                (_, naga::TypeInner::Sampler { .. }) => Kind::Sampler,
                (
                    _,
                    naga::TypeInner::Image {
                        class: naga::ImageClass::Storage { .. },
                        ..
                    },
                ) => Kind::StorageTexture,
                (_, naga::TypeInner::Image { .. }) => Kind::Texture,
                _ => Kind::Other,
            };
            let is_struct = matches!(t.inner, naga::TypeInner::Struct { .. });
            let type_name = t.name.clone().unwrap_or_default();
            let default_block = glsl && type_name == DEFAULT_BLOCK;
            let block =
                is_struct && matches!(kind, Kind::Uniform | Kind::Storage) && !default_block;
            let name = if glsl && block {
                type_name.clone()
            } else {
                g.name.clone().unwrap_or_else(|| type_name.clone())
            };
            let entries: Vec<EntryRef> = m
                .entry_points
                .iter()
                .enumerate()
                .filter(|(i, _)| !unit.info.get_entry_point(*i)[h].is_empty())
                .filter_map(|(index, ep)| {
                    Stage::from_naga(ep.stage).map(|stage| EntryRef {
                        unit: ui,
                        index,
                        stage,
                    })
                })
                .collect();
            let mut stages: Vec<Stage> = Vec::new();
            for e in &entries {
                if !stages.contains(&e.stage) {
                    stages.push(e.stage);
                }
            }
            let span = if default_block {
                program
                    .default_block
                    .as_ref()
                    .and_then(|d| d.members.first())
                    .map(|d| d.decl.clone())
            } else {
                [
                    m.global_variables.get_span(h).to_range(),
                    m.types.get_span(g.ty).to_range(),
                ]
                .into_iter()
                .flatten()
                .find_map(|r| unit.word_span(r, &name))
                .or_else(|| unit.span(m.global_variables.get_span(h)))
            };
            let size = match kind {
                Kind::Uniform | Kind::Storage => t.inner.try_size(m.to_ctx()).unwrap_or(u32::MAX),
                _ => 0,
            };
            if let Some(r) = out.iter_mut().find(|r| {
                r.group == rb.group && r.binding == rb.binding && r.name == name && r.kind == kind
            }) {
                for s in stages {
                    if !r.stages.contains(&s) {
                        r.stages.push(s);
                    }
                }
                r.entries.extend(entries);
                continue;
            }
            out.push(Resource {
                unit: ui,
                global: h,
                name,
                kind,
                group: rb.group,
                binding: rb.binding,
                size,
                span,
                stages,
                entries,
                default_block,
                block,
            });
        }
    }
    out
}

fn attach(d: Diagnostic, span: Option<Span>, msg: impl Into<String>, file: FileId) -> Diagnostic {
    match span {
        Some(s) => d.with_span(s, msg),
        None => d.in_file(file),
    }
}

/// The members of struct global `g` that the unit's entry points read: `None` when the struct
/// is used whole (loaded, passed by pointer), so every member counts as read. naga's GLSL reader
/// puts a member pointer for every member of a block into every function; a member is read when
/// something refers to its pointer (naga's reference count).
fn member_reads(unit: &Unit, g: Handle<naga::GlobalVariable>) -> Option<HashSet<u32>> {
    let m = &unit.module;
    let mut todo: Vec<(&naga::Function, &naga::valid::FunctionInfo)> = m
        .entry_points
        .iter()
        .enumerate()
        .filter(|(i, _)| !unit.info.get_entry_point(*i)[g].is_empty())
        .map(|(i, ep)| (&ep.function, unit.info.get_entry_point(i)))
        .collect();
    let mut seen: HashSet<Handle<naga::Function>> = HashSet::new();
    let mut read = HashSet::new();
    while let Some((fun, info)) = todo.pop() {
        let globals: HashSet<Handle<naga::Expression>> = fun
            .expressions
            .iter()
            .filter(|(_, e)| matches!(e, naga::Expression::GlobalVariable(x) if *x == g))
            .map(|(h, _)| h)
            .collect();
        for (h, e) in fun.expressions.iter() {
            match e {
                naga::Expression::AccessIndex { base, index }
                    if globals.contains(base) && info[h].ref_count > 0 =>
                {
                    read.insert(*index);
                }
                naga::Expression::Load { pointer } if globals.contains(pointer) => return None,
                naga::Expression::Access { base, .. } if globals.contains(base) => return None,
                _ => {}
            }
        }
        let mut whole = false;
        crate::ir::for_each_statement(&fun.body, &mut |s, _| {
            if let naga::Statement::Call {
                function,
                arguments,
                ..
            } = s
            {
                whole |= arguments.iter().any(|a| globals.contains(a));
                if seen.insert(*function) {
                    todo.push((&m.functions[*function], &unit.info[*function]));
                }
            }
        });
        if whole {
            return None;
        }
    }
    Some(read)
}

/// The profile names and the manifest names, for did-you-mean.
fn provider_names<'a>(provider: &'a Provider) -> Vec<&'a str> {
    match provider {
        Provider::Profile(p) => p.uniforms.keys().map(String::as_str).collect(),
        Provider::Manifest(m) => m.uniforms.iter().map(|u| u.name.as_str()).collect(),
    }
}

/// A uniform the host sets by name: a GL loose uniform, a WGSL `var<uniform>` that is not a
/// struct, a member of a uniform struct (profile only), a texture or sampler (manifest only).
struct Named {
    name: String,
    /// Canonical type.
    ty: String,
    written: String,
    span: Option<Span>,
    file: FileId,
}

fn named_uniforms(
    program: &Program,
    res: &[Resource],
    provider: &Provider,
    skip: &[ShaderBlock],
) -> Vec<Named> {
    let mut out: Vec<Named> = Vec::new();
    let manifest = matches!(provider, Provider::Manifest(_));
    let mut push = |n: Named| {
        if !out.iter().any(|o| o.name == n.name) {
            out.push(n);
        }
    };
    for r in res {
        let unit = &program.units[r.unit];
        let m = &unit.module;
        let g = &m.global_variables[r.global];
        if skip
            .iter()
            .any(|b| b.unit == r.unit && b.global == r.global)
        {
            continue;
        }
        let glsl = unit.language == Language::Glsl;
        match r.kind {
            Kind::Uniform => {}
            Kind::Storage => continue,
            _ if manifest => {}
            _ => continue,
        }
        let named = |name: String, ty, span| {
            let written = crate::ir::type_name(m, ty, glsl);
            Named {
                ty: canonical_type(&written),
                written,
                name,
                span,
                file: unit.file,
            }
        };
        match &m.types[g.ty].inner {
            naga::TypeInner::Struct { members, .. } if r.default_block => {
                let decls = program.default_block.as_ref();
                for mem in members {
                    let name = mem.name.clone().unwrap_or_default();
                    if crate::dialect::is_padding(&name) {
                        continue;
                    }
                    let decl = decls.and_then(|d| d.members.iter().find(|x| x.name == name));
                    let mut n = named(name, mem.ty, decl.map(|d| d.decl.clone()));
                    if let Some(d) = decl {
                        n.written = d.ty.split_whitespace().collect();
                        n.ty = canonical_type(&n.written);
                    }
                    push(n);
                }
            }
            // Blocks: the profile binds their members by name (as the renderer does); a
            // manifest lists the block itself.
            naga::TypeInner::Struct { members, .. } if r.kind == Kind::Uniform && !manifest => {
                for mem in members {
                    let name = mem.name.clone().unwrap_or_default();
                    let span = super::compare::member_span(unit, g.ty, Some(r.global), &name);
                    push(named(name, mem.ty, span));
                }
            }
            naga::TypeInner::Struct { .. } => {}
            // The GL dialect split each `sampler2D` into a texture and its `X_sampler`: the
            // student wrote one combined sampler, so the host sets one (by its GL name and
            // type), and the sampler half is not a uniform of theirs.
            naga::TypeInner::Sampler { .. }
                if glsl
                    && r.name.strip_suffix("_sampler").is_some_and(|base| {
                        m.global_variables
                            .iter()
                            .any(|(_, t)| t.name.as_deref() == Some(base))
                    }) => {}
            naga::TypeInner::Image { .. } if glsl => {
                let gl = program
                    .sampler_names
                    .iter()
                    .find(|(n, _)| *n == r.name)
                    .map_or(r.name.clone(), |(_, gl)| gl.clone());
                let mut n = named(gl, g.ty, r.span.clone());
                if let Some(rest) = n.written.strip_prefix("texture") {
                    n.written = format!("sampler{rest}");
                    n.ty = canonical_type(&n.written);
                }
                push(n);
            }
            _ => push(named(r.name.clone(), g.ty, r.span.clone())),
        }
    }
    out
}

/// Did-you-mean among the provider's names, leaving out names that are (up to case) another
/// declared uniform: `Ns` must not suggest the host's `ks`, which is `Ks`'s misspelling.
fn suggest<'a>(name: &str, names: &[&'a str], declared: &[Named]) -> Option<&'a str> {
    let free: Vec<&str> = names
        .iter()
        .copied()
        .filter(|c| {
            !declared
                .iter()
                .any(|d| d.name != name && d.name.eq_ignore_ascii_case(c))
        })
        .collect();
    did_you_mean(name, free.into_iter())
}

/// `unbound-uniform`, `uniform-type-mismatch` and `unknown-uniform` between the uniforms the
/// program reads and what the provider sets: each uniform first, then (manifest only) the
/// blocks the host must bind, the names it sets that no stage declares, and the blocks it
/// binds that no stage declares.
fn unbound(
    program: &Program,
    res: &[Resource],
    provider: &Provider,
    skip: &[ShaderBlock],
    unread: &HashSet<String>,
) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let names = provider_names(provider);
    let declared = named_uniforms(program, res, provider, skip);
    let mut suggested: Vec<String> = Vec::new();
    // The renderer binds by roles: a uniform whose every leaf has one is provided, unless its
    // name is one edit from a profile name (a host setting that name by name leaves it zero).
    // Inferred only for a uniform the profile does not name (the course's programs: none).
    let inferred = std::cell::OnceCell::new();
    // A uniform nothing reads needs no provider (`unused-uniform` says so).
    for n in declared.iter().filter(|n| !unread.contains(&n.name)) {
        let found = match provider {
            Provider::Profile(p) => {
                if p.uniform(&n.name).is_some() {
                    continue;
                }
                let roles = inferred
                    .get_or_init(|| crate::roles::infer(program, p, crate::roles::Options::ROLES));
                if bound_by_role(roles, &n.name) {
                    continue;
                }
                Some(not_in_profile(n, &names, &declared))
            }
            Provider::Manifest(m) => match m.uniform(&n.name) {
                Some(hu) => type_mismatch(n, hu),
                None => Some(not_in_manifest(m, n, &names, &declared, &mut suggested)),
            },
        };
        diags.extend(found);
    }
    let Provider::Manifest(m) = provider else {
        return diags;
    };
    let declared_blocks = unbound_blocks(program, res, m, skip, &mut diags);
    diags.extend(unknown_uniforms(m, &declared, &suggested));
    diags.extend(unknown_blocks(m, &declared_blocks));
    diags
}

/// Whether the renderer binds `name` by roles: every leaf of it has a role, and no
/// `near-miss-name` finding names it.
fn bound_by_role(r: &crate::roles::Roles, name: &str) -> bool {
    let mut leaves = r.assigned.iter().filter(|a| {
        a.path == name
            || a.path
                .strip_prefix(name)
                .is_some_and(|rest| rest.starts_with(['.', '[']))
    });
    let near = r
        .diagnostics
        .iter()
        .any(|d| d.code == "near-miss-name" && d.message.contains(&format!("`{name}`")));
    let mut any = false;
    let all = leaves.all(|a| {
        any = true;
        a.quantity.is_some()
    });
    any && all && !near
}

/// `unbound-uniform` (a warning) for a uniform the binding profile does not provide.
fn not_in_profile(n: &Named, names: &[&str], declared: &[Named]) -> Diagnostic {
    let d = Diagnostic::warning(
        "unbound-uniform",
        format!("uniform `{}` is not one the renderer's binding profile provides", n.name),
    )
    .with_note("`shadecheck render` binds uniforms by the course's names, then by the roles other names and their uses give (`shadecheck roles`); a host with other names can list what it sets in a manifest (--host FILE)");
    let mut d = attach(d, n.span.clone(), "not in the binding profile", n.file);
    if let Some(best) = suggest(&n.name, names, declared) {
        d = d.with_help(format!(
            "did you mean `{best}`? (uniform names are case-sensitive, as in GL)"
        ));
    }
    d
}

/// `uniform-type-mismatch` when the manifest sets uniform `n` with another type.
fn type_mismatch(n: &Named, hu: &HostUniform) -> Option<Diagnostic> {
    let want = canonical_type(&hu.ty);
    if want == n.ty {
        return None;
    }
    let d = Diagnostic::error(
        "uniform-type-mismatch",
        format!(
            "the host sets `{}` as `{}`, but the shader declares it `{}`",
            n.name, hu.ty, n.written
        ),
    )
    .with_label(hu.ty_span.clone(), format!("the host's `{}`", hu.ty))
    .with_note("GL refuses a glUniform* call of the wrong type (GL_INVALID_OPERATION): the uniform keeps its old value");
    Some(attach(
        d,
        n.span.clone(),
        format!("declared `{}`", n.written),
        n.file,
    ))
}

/// `unbound-uniform` (an error) for a uniform the manifest does not set; a host name it
/// suggests instead goes to `suggested` (not reported as unknown then).
fn not_in_manifest(
    m: &Manifest,
    n: &Named,
    names: &[&str],
    declared: &[Named],
    suggested: &mut Vec<String>,
) -> Diagnostic {
    let d = Diagnostic::error(
        "unbound-uniform",
        format!(
            "uniform `{}` is declared but the host does not set it",
            n.name
        ),
    )
    .with_note(if n.written.starts_with("sampler") {
        "a sampler the host never sets samples texture unit 0 (whatever is bound there, or black)"
    } else {
        "a uniform the host never sets reads as zero"
    });
    let mut d = attach(d, n.span.clone(), "not in the host manifest", n.file);
    if let Some(best) = suggest(&n.name, names, declared) {
        suggested.push(best.to_string());
        let hu = m.uniform(best).map(|u| u.name_span.clone());
        if best.eq_ignore_ascii_case(&n.name) {
            d = d.with_help(format!(
                "the host sets `{best}`: names are case-sensitive, so glGetUniformLocation(\"{best}\") returns -1; rename one of them"
            ));
        } else {
            d = d.with_help(format!("did you mean `{best}`?"));
        }
        if let Some(s) = hu {
            d = d.with_label(s, format!("the host sets `{best}`"));
        }
    }
    d
}

/// `unbound-uniform` for the blocks a stage uses that the manifest binds no buffer to (blocks
/// a struct pairs with, `skip`, are left out); returns every name the used blocks go by.
fn unbound_blocks(
    program: &Program,
    res: &[Resource],
    m: &Manifest,
    skip: &[ShaderBlock],
    diags: &mut Vec<Diagnostic>,
) -> Vec<String> {
    let block_names: Vec<&str> = m.blocks.iter().map(|(b, _)| b.as_str()).collect();
    let mut declared_blocks: Vec<String> = Vec::new();
    for r in res.iter().filter(|r| r.block && !r.stages.is_empty()) {
        let unit = &program.units[r.unit];
        let g = &unit.module.global_variables[r.global];
        let mut keys = vec![r.name.clone()];
        keys.extend(g.name.clone());
        keys.extend(unit.module.types[g.ty].name.clone());
        declared_blocks.extend(keys.iter().cloned());
        if skip
            .iter()
            .any(|b| b.unit == r.unit && b.global == r.global)
            || keys.iter().any(|k| block_names.contains(&k.as_str()))
        {
            continue;
        }
        let d = Diagnostic::error(
            "unbound-uniform",
            format!(
                "the host binds no buffer to the {} `{}`",
                r.kind.word(),
                r.name
            ),
        )
        .with_note(
            "a block without a buffer reads as zero in GL, and fails pipeline creation in wgpu",
        );
        let mut d = attach(
            d,
            r.span.clone(),
            "not in the manifest's `blocks`",
            unit.file,
        );
        d = match did_you_mean(&r.name, block_names.iter().copied()) {
            Some(best) => d.with_help(format!("did you mean `{best}`?")),
            None => d.with_help(format!("add `\"{}\"` to `blocks` in the manifest", r.name)),
        };
        diags.push(d);
    }
    declared_blocks
}

/// `unknown-uniform` for the names the manifest sets that no stage declares (those suggested
/// for a misspelt uniform aside).
fn unknown_uniforms(m: &Manifest, declared: &[Named], suggested: &[String]) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let shader_names: Vec<&str> = declared.iter().map(|n| n.name.as_str()).collect();
    for hu in &m.uniforms {
        if shader_names.contains(&hu.name.as_str()) || suggested.contains(&hu.name) {
            continue;
        }
        let mut d = Diagnostic::warning(
            "unknown-uniform",
            format!("the host sets `{}`, which no stage declares", hu.name),
        )
        .with_span(hu.name_span.clone(), "not in the program")
        .with_note(format!(
            "glGetUniformLocation(\"{}\") returns -1 and the value goes nowhere (GL optimizes unused uniforms away too)",
            hu.name
        ));
        if let Some(best) = did_you_mean(&hu.name, shader_names.iter().copied()) {
            d = d.with_help(format!("did you mean `{best}`?"));
        }
        diags.push(d);
    }
    diags
}

/// `unknown-uniform` for the blocks the manifest binds that no stage declares.
fn unknown_blocks(m: &Manifest, declared_blocks: &[String]) -> Vec<Diagnostic> {
    m.blocks
        .iter()
        .filter(|(b, _)| !declared_blocks.contains(b))
        .map(|(b, span)| {
            Diagnostic::warning(
                "unknown-uniform",
                format!("the host binds block `{b}`, which no stage declares"),
            )
            .with_span(span.clone(), "not in the program")
        })
        .collect()
}

/// `unused-uniform` findings, and the loose uniforms nothing reads.
fn unused(program: &Program, res: &[Resource]) -> (Vec<Diagnostic>, HashSet<String>) {
    let mut diags = Vec::new();
    let mut unread = HashSet::new();
    for r in res {
        let unit = &program.units[r.unit];
        if r.default_block {
            let Some(block) = &program.default_block else {
                continue;
            };
            // Every GL stage holds the whole block: a member is read if any stage reads it.
            let mut read: Option<HashSet<String>> = Some(HashSet::new());
            for u in &program.units {
                let Some((h, g)) = u
                    .module
                    .global_variables
                    .iter()
                    .find(|(_, g)| u.module.types[g.ty].name.as_deref() == Some(DEFAULT_BLOCK))
                else {
                    continue;
                };
                let naga::TypeInner::Struct { members, .. } = &u.module.types[g.ty].inner else {
                    continue;
                };
                match (member_reads(u, h), &mut read) {
                    (Some(idx), Some(set)) => set.extend(
                        idx.iter()
                            .filter_map(|&i| members.get(i as usize))
                            .filter_map(|m| m.name.clone()),
                    ),
                    _ => read = None,
                }
            }
            let Some(read) = read else { continue };
            for m in block.members.iter().filter(|m| !read.contains(&m.name)) {
                unread.insert(m.name.clone());
                diags.push(
                    Diagnostic::warning(
                        "unused-uniform",
                        format!("uniform `{}` is declared but never read", m.name),
                    )
                    .with_span(m.decl.clone(), "never read")
                    .with_note(format!(
                        "GL optimizes it away: glGetUniformLocation(\"{}\") returns -1 and glUniform* on it is silently ignored",
                        m.name
                    )),
                );
            }
            continue;
        }
        if !r.stages.is_empty() {
            continue;
        }
        unread.insert(r.name.clone());
        let note = if unit.language == Language::Glsl {
            if r.block {
                format!("GL reports the block inactive: glGetUniformBlockIndex(\"{}\") returns GL_INVALID_INDEX", r.name)
            } else {
                format!(
                    "GL optimizes it away: glGetUniformLocation(\"{}\") returns -1",
                    r.name
                )
            }
        } else {
            "wgpu's automatic pipeline layout leaves it out, so a bind group that provides it does not match the layout".into()
        };
        diags.push(attach(
            Diagnostic::warning(
                "unused-uniform",
                format!(
                    "{} `{}` (group {}, binding {}) is declared but no entry point reads it",
                    r.kind.word(),
                    r.name,
                    r.group,
                    r.binding
                ),
            )
            .with_note(note),
            r.span.clone(),
            "never read",
            unit.file,
        ));
    }
    (diags, unread)
}

/// Whether two resources are both used in one pipeline. One that no entry point uses is in no
/// pipeline's layout (`unused-uniform` says so), so it collides with nothing.
fn meet(pipelines: &[crate::check::Pipeline], a: &Resource, b: &Resource) -> bool {
    pipelines.iter().any(|p| {
        p.entries().any(|e| a.entries.contains(&e)) && p.entries().any(|e| b.entries.contains(&e))
    })
}

fn collisions(program: &Program, res: &[Resource]) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let pipelines = crate::check::pipelines(program);
    for (i, b) in res.iter().enumerate() {
        let Some(a) = res[..i]
            .iter()
            .find(|a| a.group == b.group && a.binding == b.binding && meet(&pipelines, a, b))
        else {
            continue;
        };
        let free = res
            .iter()
            .filter(|r| r.group == b.group)
            .map(|r| r.binding)
            .max()
            .unwrap_or(0)
            + 1;
        let unit = &program.units[b.unit];
        let help = if unit.language == Language::Glsl {
            format!("give one of them another binding, e.g. `layout(binding = {free})`")
        } else {
            format!("give one of them another binding, e.g. `@binding({free})`")
        };
        let mut d = Diagnostic::error(
            "binding-collision",
            format!(
                "{} `{}` and {} `{}` are both at group {}, binding {}",
                a.kind.word(),
                a.name,
                b.kind.word(),
                b.name,
                b.group,
                b.binding
            ),
        )
        .with_note("a pipeline layout holds one resource per group and binding")
        .with_help(help);
        d = attach(d, b.span.clone(), format!("`{}` here", b.name), unit.file);
        if let Some(s) = &a.span {
            d = d.with_label(s.clone(), format!("`{}` here", a.name));
        }
        diags.push(d);
    }
    diags
}

/// The fields of `wgpu::Limits` the `over-limit` check reads, with wgpu 30.0.2's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    pub max_bind_groups: u32,
    pub max_bindings_per_bind_group: u32,
    pub max_uniform_buffer_binding_size: u64,
    pub max_storage_buffer_binding_size: u64,
    pub max_uniform_buffers_per_shader_stage: u32,
    pub max_storage_buffers_per_shader_stage: u32,
    pub max_sampled_textures_per_shader_stage: u32,
    pub max_samplers_per_shader_stage: u32,
    pub max_storage_textures_per_shader_stage: u32,
}

/// `wgpu::Limits::default()` (wgpu 30.0.2), the fields [`Limits`] has.
pub const DEFAULT_LIMITS: Limits = Limits {
    max_bind_groups: 4,
    max_bindings_per_bind_group: 1000,
    max_uniform_buffer_binding_size: 64 << 10,
    max_storage_buffer_binding_size: 128 << 20,
    max_uniform_buffers_per_shader_stage: 12,
    max_storage_buffers_per_shader_stage: 8,
    max_sampled_textures_per_shader_stage: 16,
    max_samplers_per_shader_stage: 16,
    max_storage_textures_per_shader_stage: 4,
};

fn limits(program: &Program, res: &[Resource]) -> Vec<Diagnostic> {
    let l = DEFAULT_LIMITS;
    let mut diags = Vec::new();
    let over = |r: &Resource, msg: String, label: String, note: String| {
        attach(
            Diagnostic::error("over-limit", msg).with_note(note),
            r.span.clone(),
            label,
            program.units[r.unit].file,
        )
    };
    for r in res {
        if r.group >= l.max_bind_groups {
            diags.push(over(
                r,
                format!(
                    "`{}` is in bind group {}, but a default wgpu device has {} groups (0..{})",
                    r.name,
                    r.group,
                    l.max_bind_groups,
                    l.max_bind_groups - 1
                ),
                format!("group {}", r.group),
                "wgpu::Limits::default().max_bind_groups".into(),
            ));
        }
        if r.binding >= l.max_bindings_per_bind_group {
            diags.push(over(
                r,
                format!("`{}` has binding {}, over the {} bindings a default wgpu device allows per group", r.name, r.binding, l.max_bindings_per_bind_group),
                format!("binding {}", r.binding),
                "wgpu::Limits::default().max_bindings_per_bind_group".into(),
            ));
        }
        let (max, field) = match r.kind {
            Kind::Uniform => (
                l.max_uniform_buffer_binding_size,
                "max_uniform_buffer_binding_size",
            ),
            Kind::Storage => (
                l.max_storage_buffer_binding_size,
                "max_storage_buffer_binding_size",
            ),
            _ => continue,
        };
        if r.size as u64 > max {
            diags.push(over(
                r,
                format!(
                    "{} `{}` is {} bytes, over the {} bytes a default wgpu device binds",
                    r.kind.word(),
                    r.name,
                    r.size,
                    max
                ),
                format!("{} bytes", r.size),
                if r.kind == Kind::Uniform {
                    format!("wgpu::Limits::default().{field}; a storage buffer may hold 128 MiB, or split the block")
                } else {
                    format!("wgpu::Limits::default().{field}")
                },
            ));
        }
    }
    for stage in [Stage::Vertex, Stage::Fragment, Stage::Compute] {
        for (kind, max, field) in [
            (
                Kind::Uniform,
                l.max_uniform_buffers_per_shader_stage,
                "max_uniform_buffers_per_shader_stage",
            ),
            (
                Kind::Storage,
                l.max_storage_buffers_per_shader_stage,
                "max_storage_buffers_per_shader_stage",
            ),
            (
                Kind::Texture,
                l.max_sampled_textures_per_shader_stage,
                "max_sampled_textures_per_shader_stage",
            ),
            (
                Kind::Sampler,
                l.max_samplers_per_shader_stage,
                "max_samplers_per_shader_stage",
            ),
            (
                Kind::StorageTexture,
                l.max_storage_textures_per_shader_stage,
                "max_storage_textures_per_shader_stage",
            ),
        ] {
            let used: Vec<&Resource> = res
                .iter()
                .filter(|r| r.kind == kind && r.stages.contains(&stage))
                .collect();
            if used.len() as u32 > max {
                let r = used[max as usize];
                diags.push(over(
                    r,
                    format!(
                        "the {} stage uses {} {}s, over the {max} a default wgpu device allows",
                        stage.name(),
                        used.len(),
                        kind.word()
                    ),
                    format!("{} {} over the limit", kind.word(), max + 1),
                    format!("wgpu::Limits::default().{field}"),
                ));
            }
        }
    }
    diags
}

/// A GLSL block declared in several stages must have the same members in each (GL's linker
/// refuses it otherwise; wgpu gets two layouts for one binding).
fn block_mismatch(program: &Program) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let mut seen: Vec<(usize, Handle<naga::GlobalVariable>, String)> = Vec::new();
    for (ui, unit) in program.units.iter().enumerate() {
        if unit.language != Language::Glsl {
            continue;
        }
        for (h, g) in unit.module.global_variables.iter() {
            let t = &unit.module.types[g.ty];
            let (Some(name), naga::TypeInner::Struct { .. }, true) =
                (&t.name, &t.inner, g.binding.is_some())
            else {
                continue;
            };
            if name == DEFAULT_BLOCK {
                continue;
            }
            let sig = |u: &Unit, ty: Handle<naga::Type>| -> Vec<(String, String, u32)> {
                match &u.module.types[ty].inner {
                    naga::TypeInner::Struct { members, .. } => members
                        .iter()
                        .map(|m| {
                            (
                                m.name.clone().unwrap_or_default(),
                                crate::ir::type_name(&u.module, m.ty, true),
                                m.offset,
                            )
                        })
                        .collect(),
                    _ => Vec::new(),
                }
            };
            if let Some((fu, fh, _)) = seen.iter().find(|(u, _, n)| n == name && *u != ui) {
                let first = &program.units[*fu];
                let fg = &first.module.global_variables[*fh];
                let (a, b) = (sig(first, fg.ty), sig(unit, g.ty));
                if a != b {
                    let show = |s: &[(String, String, u32)]| {
                        s.iter()
                            .map(|(n, t, _)| format!("{t} {n}"))
                            .collect::<Vec<_>>()
                            .join("; ")
                    };
                    let span_of = |u: &Unit, gh, ty| {
                        [
                            u.module.global_variables.get_span(gh).to_range(),
                            u.module.types.get_span(ty).to_range(),
                        ]
                        .into_iter()
                        .flatten()
                        .find_map(|r| u.word_span(r, name))
                    };
                    let d = Diagnostic::error(
                        "uniform-type-mismatch",
                        format!("block `{name}` has different members in two stages"),
                    )
                    .with_note(format!("one stage declares {{ {} }}, the other {{ {} }}", show(&a), show(&b)))
                    .with_note("GL links blocks by name: every stage must declare the same members, in the same order, with the same types");
                    let mut d = attach(d, span_of(unit, h, g.ty), "declared here", unit.file);
                    if let Some(s) = span_of(first, *fh, fg.ty) {
                        d = d.with_label(s, "and differently here");
                    }
                    diags.push(d);
                }
            } else {
                seen.push((ui, h, name.clone()));
            }
        }
    }
    diags
}

/// Every binding check of the program against the provider (see the module doc).
pub(crate) fn binding_checks(program: &Program, provider: Provider) -> Vec<Diagnostic> {
    binding_checks_except(program, provider, &[])
}

/// The binding checks as the compile pipeline's last stage (`check`, `lint`, `grade`, `live`).
impl crate::compile::BindingCheck for Provider<'_> {
    fn check(&mut self, program: &Program) -> Vec<Diagnostic> {
        binding_checks(program, *self)
    }
}

/// [`binding_checks`], where the blocks in `provided` are known to be provided whole (a Rust
/// struct pairs with them), so their members are not looked up by name.
pub fn binding_checks_except(
    program: &Program,
    provider: Provider,
    provided: &[ShaderBlock],
) -> Vec<Diagnostic> {
    let res = resources(program);
    let mut diags = block_mismatch(program);
    diags.extend(collisions(program, &res));
    diags.extend(limits(program, &res));
    let (unused, unread) = unused(program, &res);
    diags.extend(unbound(program, &res, &provider, provided, &unread));
    diags.extend(unused);
    diags
}
