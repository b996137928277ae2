//! Host layouts: Rust structs against the shader's uniform and storage blocks, and the binding
//! checks between a program and what its host provides.
//!
//! In: a validated [`Program`] and the host side, either a Rust file read with `syn`
//! ([`rust::read`], for `shadecheck layout`) or a struct laid out by the compiler
//! ([`host_layout!`](crate::host_layout), for tests in the user's own crate). Out: diagnostics,
//! each naming the Rust field (primary span) and the shader member (label), with a fix-it.
//!
//! Rules:
//! - Shader offsets and sizes are naga's (it lays GLSL blocks out by std140/std430 and WGSL by
//!   its own rules), so they are what the GPU reads. Rust offsets are `#[repr(C)]`'s: in field
//!   order, each field at the next multiple of its alignment, the size rounded up to the struct's
//!   alignment. glam's sizes are 0.30's with its default features (SIMD or not): `Vec3` 12/4,
//!   `Vec3A` and `Vec4` 16/16, `Mat2` 16/16, `Mat3` 36/4, `Mat3A` 48/16, `Mat4` 64/16,
//!   `UVec4`/`IVec4` 16/4. A struct without `#[repr(C)]` has no defined layout: `layout-repr`,
//!   then it is compared as if it had one.
//! - Pairing (first rule that applies): `--map Rust=Block`; else a struct whose name equals a
//!   block's type or instance name, ignoring case and `_` (WGSL: the struct type or the variable);
//!   GL's loose uniforms (the synthesized block `_DefaultUniforms`, laid out std140 as shadecheck's
//!   renderer uploads them) pair with a struct named `DefaultUniforms`, `Uniforms` or `Globals`.
//! - Fields pair with members by name (case and `_` insensitive), then by position. Fields whose
//!   name starts with `_` or `pad` are padding: never paired, never extra.
//! - Findings: `layout-offset` (reported where the shift between the two sides changes, so one
//!   finding per cause), `layout-size` (matrix column stride, array stride and length, total size
//!   with tail padding), `layout-type`, `layout-missing-field`, `layout-extra-field`,
//!   `layout-repr`; `layout-block` when a block named to [`check`] or by `--map` does not exist.
//!   A field right after another finding gets no offset finding of its own (the earlier one
//!   explains the shift), and the total size is compared only when nothing else was found.
//! - A wider host type stands for a narrower one where the bytes line up (`Vec4` or `[f32; 4]`
//!   for a `vec3`, `[Vec4; 3]` for a `mat3`, `[[f32; 4]; N]` for a std140 `float[N]`): the offsets
//!   and strides decide.

pub mod bindings;
mod bytes;
mod compare;
pub mod host;
pub mod rust;

use std::path::Path;

use std::collections::HashMap;

use serde::Serialize;

use crate::diagnostics::{did_you_mean, Diagnostic, SourceDb, Span};
use crate::dialect::DEFAULT_BLOCK;
use crate::front::Program;
use crate::reflect::Rule;
use crate::source::Language;

pub use bindings::{Manifest, Provider};
pub use host::HostType;

/// A scalar as the host stores it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    F32,
    F64,
    I32,
    U32,
    /// Rust's one-byte `bool`: no shader has a host-shareable bool.
    Bool,
    /// Integers no shader scalar is (`u8`, `i16`, `u64`, ...): padding, or a mismatch.
    Other {
        name: &'static str,
        size: u32,
    },
}

impl Scalar {
    pub(crate) fn rust_name(self) -> &'static str {
        match self {
            Scalar::F32 => "f32",
            Scalar::F64 => "f64",
            Scalar::I32 => "i32",
            Scalar::U32 => "u32",
            Scalar::Bool => "bool",
            Scalar::Other { name, .. } => name,
        }
    }

    /// Bytes.
    pub fn size(self) -> u32 {
        match self {
            Scalar::F64 => 8,
            Scalar::Bool => 1,
            Scalar::Other { size, .. } => size,
            _ => 4,
        }
    }
}

/// What a host type is, as far as a shader can tell.
#[derive(Debug, Clone, PartialEq)]
pub enum HostKind {
    Scalar(Scalar),
    Vector {
        scalar: Scalar,
        len: u8,
    },
    /// Column-major, as glam stores it.
    Matrix {
        scalar: Scalar,
        columns: u8,
        rows: u8,
        column_stride: u32,
    },
    /// `[T; N]`; the stride is the element's size (Rust sizes are multiples of their alignment).
    Array {
        elem: Box<HostTy>,
        len: u32,
    },
    Struct(Box<HostStruct>),
    /// A type shadecheck cannot lay out (not a primitive, glam type, array or struct of the file).
    Unknown(String),
}

/// A host type with its size and alignment in bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct HostTy {
    /// As Rust writes it: `Vec3`, `[f32; 4]`, `Light`.
    pub name: String,
    pub size: u32,
    pub align: u32,
    pub kind: HostKind,
}

impl HostTy {
    /// The type of a field whose type is a struct (public: `impl_host_type!` expands to it).
    pub fn structure(s: HostStruct) -> HostTy {
        HostTy {
            name: s.name.clone(),
            size: s.size,
            align: s.align,
            kind: HostKind::Struct(Box::new(s)),
        }
    }
}

/// A field at its offset.
#[derive(Debug, Clone, PartialEq)]
pub struct HostField {
    pub name: String,
    pub offset: u32,
    pub ty: HostTy,
    /// The field's name in the Rust file (none for compiler layouts).
    pub span: Option<Span>,
}

/// How a struct's layout is defined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Repr {
    /// `#[repr(C)]` (or `transparent`): the layout is the one written.
    C,
    /// No `#[repr(C)]`: rustc may reorder the fields.
    Rust,
    /// Measured by the compiler ([`host_layout!`](crate::host_layout)): exact for this build.
    Compiled,
    /// Laid out by a derive's own rules: encase's `ShaderType` (WGSL's), crevice's `AsStd140`
    /// or `AsStd430`.
    Derived(&'static str),
}

/// A host struct, laid out.
#[derive(Debug, Clone, PartialEq)]
pub struct HostStruct {
    pub name: String,
    pub size: u32,
    pub align: u32,
    pub repr: Repr,
    pub fields: Vec<HostField>,
    /// The struct's name in the Rust file (none for compiler layouts).
    pub span: Option<Span>,
    /// The derive macros it names (`Pod`, `ShaderType`), by their last path segment.
    pub derives: Vec<String>,
}

/// A uniform or storage block of a program (GLSL block, GL's default block, WGSL struct
/// variable) that a host struct can pair with.
#[derive(Debug, Clone)]
pub struct ShaderBlock {
    pub unit: usize,
    pub global: naga::Handle<naga::GlobalVariable>,
    pub ty: naga::Handle<naga::Type>,
    /// The block's type name (`Material`, `_DefaultUniforms`; the struct's name in WGSL).
    pub type_name: String,
    /// The instance name (`material` in `uniform Material { .. } material;`, the WGSL variable).
    pub var_name: Option<String>,
    pub rule: Rule,
    pub storage: bool,
    pub group: u32,
    pub binding: u32,
    /// GL 3.3's loose uniforms.
    pub default_block: bool,
    /// The block is the elements of an array of structs (`var<storage> lights: array<Light>`,
    /// GLSL `Light lights[4]` in a block or loose): `ty` is the element struct.
    pub element: Option<Element>,
}

/// An array of structs that a host struct describes one element of.
#[derive(Debug, Clone)]
pub struct Element {
    /// The shader's stride: the host struct's size must be this.
    pub stride: u32,
    /// `None` for a runtime-sized array.
    pub count: Option<u32>,
    /// The block member holding the array (`lights` in `buffer Lights { Light lights[]; }`);
    /// `None` when the variable itself is the array.
    pub member: Option<String>,
}

impl ShaderBlock {
    /// The name users know the block by (`lights[]` for the elements of an array).
    pub fn name(&self) -> String {
        match &self.element {
            Some(e) => format!(
                "{}[]",
                e.member
                    .as_deref()
                    .or(self.var_name.as_deref())
                    .unwrap_or(&self.type_name)
            ),
            None if self.default_block => DEFAULT_BLOCK.into(),
            None => self.type_name.clone(),
        }
    }

    /// "the std140 block `Material`", for messages.
    pub(crate) fn describe(&self) -> String {
        if let Some(e) = &self.element {
            let n = e.count.map_or(String::new(), |n| format!(", {n}"));
            let array = format!("array<{}{n}>", self.type_name);
            return match (&e.member, &self.var_name) {
                (Some(m), _) if self.default_block => {
                    format!("an element of the loose uniform `{m}` (`{array}`)")
                }
                (Some(m), _) => format!("an element of `{m}` (`{array}`)"),
                (None, Some(v)) => format!(
                    "an element of the WGSL {} `{v}: {array}`",
                    if self.storage { "storage" } else { "uniform" }
                ),
                (None, None) => format!("an element of `{array}`"),
            };
        }
        if self.default_block {
            return "the std140 default block (loose uniforms)".into();
        }
        match (self.rule, &self.var_name) {
            (Rule::Wgsl, Some(v)) => format!(
                "the WGSL {} `{v}: {}`",
                if self.storage { "storage" } else { "uniform" },
                self.type_name
            ),
            (Rule::Wgsl, None) => format!("the WGSL struct `{}`", self.type_name),
            (rule, _) => format!("the {} block `{}`", rule_word(rule), self.type_name),
        }
    }

    /// Names a struct pairs with, best first: the type's, then the variable's (or the
    /// array member's).
    fn keys(&self) -> Vec<String> {
        let mut keys = vec![norm(&self.type_name)];
        match self.element.as_ref().and_then(|e| e.member.as_ref()) {
            Some(m) => keys.push(norm(m)),
            None => keys.extend(self.var_name.iter().map(|v| norm(v))),
        }
        keys
    }
}

/// A Rust struct's name without the suffix hosts add to the shader's name (`LightUniform`,
/// `CameraRaw`, `GlobalsData`, `LightGpu`), for pairing.
fn stem(name: &str) -> String {
    let n = norm(name);
    for suffix in [
        "uniforms", "uniform", "raw", "data", "gpu", "buffer", "ubo", "block", "std140", "std430",
        "params",
    ] {
        if let Some(s) = n.strip_suffix(suffix).filter(|s| !s.is_empty()) {
            return s.to_string();
        }
    }
    n
}

/// Whether a struct says it is uploaded as bytes: `#[repr(C)]`, `Pod`, or a layout derive.
fn gpu_ready(s: &HostStruct) -> bool {
    matches!(s.repr, Repr::C | Repr::Compiled | Repr::Derived(_))
        || s.derives.iter().any(|d| {
            matches!(
                d.as_str(),
                "Pod" | "Zeroable" | "ShaderType" | "AsStd140" | "AsStd430"
            )
        })
}

/// "std140", "std430" or "WGSL".
pub fn rule_word(rule: Rule) -> &'static str {
    match rule {
        Rule::Std140 => "std140",
        Rule::Std430 => "std430",
        Rule::Wgsl => "WGSL",
        Rule::Opaque => "opaque",
    }
}

/// A name for pairing: lower case, without `_`.
pub(crate) fn norm(name: &str) -> String {
    name.chars()
        .filter(|c| *c != '_')
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

/// Every uniform and storage block of the program whose type is a struct, once (a GLSL block
/// declared in both stages is listed for the first).
pub fn blocks(program: &Program) -> Vec<ShaderBlock> {
    let mut out: Vec<ShaderBlock> = Vec::new();
    for (ui, unit) in program.units.iter().enumerate() {
        let glsl = unit.language == Language::Glsl;
        for (h, g) in unit.module.global_variables.iter() {
            let Some(rb) = &g.binding else { continue };
            let (rule, storage) = match g.space {
                naga::AddressSpace::Uniform if glsl => (Rule::Std140, false),
                naga::AddressSpace::Storage { .. } if glsl => (Rule::Std430, true),
                naga::AddressSpace::Uniform => (Rule::Wgsl, false),
                naga::AddressSpace::Storage { .. } => (Rule::Wgsl, true),
                _ => continue,
            };
            let types = &unit.module.types;
            let t = &types[g.ty];
            let var_name = g.name.clone().filter(|n| !n.is_empty());
            let block = |ty, type_name: String, default_block, element| ShaderBlock {
                unit: ui,
                global: h,
                ty,
                type_name,
                var_name: var_name.clone(),
                rule,
                storage,
                group: rb.group,
                binding: rb.binding,
                default_block,
                element,
            };
            let members = match &t.inner {
                naga::TypeInner::Struct { members, .. } => members,
                naga::TypeInner::Array { base, size, stride } => {
                    if let Some(e) = struct_elements(types, *base, *size, *stride, None) {
                        let name = types[*base].name.clone().unwrap_or_default();
                        out.push(block(*base, name, false, Some(e)));
                    }
                    continue;
                }
                _ => continue,
            };
            let type_name = t.name.clone().unwrap_or_default();
            let default_block = glsl && type_name == DEFAULT_BLOCK;
            if out.iter().any(|b| {
                b.element.is_none()
                    && b.type_name == type_name
                    && b.group == rb.group
                    && b.binding == rb.binding
            }) {
                continue;
            }
            out.push(block(g.ty, type_name, default_block, None));
            // Arrays of structs inside the block (GLSL `Light lights[4];`): their elements can
            // pair with a host struct too (by `--map Light=lights[]` or by name).
            for m in members {
                let naga::TypeInner::Array { base, size, stride } = &types[m.ty].inner else {
                    continue;
                };
                if let Some(e) = struct_elements(types, *base, *size, *stride, m.name.clone()) {
                    let name = types[*base].name.clone().unwrap_or_default();
                    if out.iter().any(|b| {
                        b.element.as_ref().is_some_and(|x| x.member == e.member)
                            && b.type_name == name
                            && b.group == rb.group
                            && b.binding == rb.binding
                    }) {
                        continue;
                    }
                    out.push(block(*base, name, default_block, Some(e)));
                }
            }
        }
    }
    out
}

/// An array whose elements are structs.
fn struct_elements(
    types: &naga::UniqueArena<naga::Type>,
    base: naga::Handle<naga::Type>,
    size: naga::ArraySize,
    stride: u32,
    member: Option<String>,
) -> Option<Element> {
    if !matches!(types[base].inner, naga::TypeInner::Struct { .. }) {
        return None;
    }
    Some(Element {
        stride,
        count: match size {
            naga::ArraySize::Constant(n) => Some(n.get()),
            _ => None,
        },
        member,
    })
}

/// Finds a block by its type or instance name (case and `_` insensitive); `default` or
/// `_DefaultUniforms` names GL's loose uniforms.
pub(crate) fn find_block<'b>(blocks: &'b [ShaderBlock], name: &str) -> Option<&'b ShaderBlock> {
    if let Some(array) = name.strip_suffix("[]") {
        let n = norm(array);
        return blocks.iter().filter(|b| b.element.is_some()).find(|b| {
            let e = b.element.as_ref().and_then(|e| e.member.as_deref());
            e.or(b.var_name.as_deref())
                .is_some_and(|v| v == array || norm(v) == n)
                || norm(&b.type_name) == n
        });
    }
    let n = norm(name);
    if n == "default" || n == norm(DEFAULT_BLOCK) {
        if let Some(b) = blocks.iter().find(|b| b.default_block) {
            return Some(b);
        }
    }
    // A whole block before the elements of an array in it.
    let whole = || blocks.iter().filter(|b| b.element.is_none());
    whole()
        .find(|b| b.type_name == name || b.var_name.as_deref() == Some(name))
        .or_else(|| whole().find(|b| b.keys().contains(&n)))
        .or_else(|| blocks.iter().find(|b| b.keys().contains(&n)))
}

fn block_names(blocks: &[ShaderBlock]) -> Vec<String> {
    blocks.iter().map(ShaderBlock::name).collect()
}

fn no_block(name: &str, blocks: &[ShaderBlock]) -> Diagnostic {
    let names = block_names(blocks);
    let mut d = Diagnostic::error(
        "layout-block",
        format!("the program has no uniform or storage block `{name}`"),
    );
    d = if names.is_empty() {
        d.with_note("the program declares no uniform or storage blocks")
    } else {
        d.with_note(format!("its blocks: {}", names.join(", ")))
    };
    if let Some(best) = did_you_mean(name, names.iter().map(String::as_str)) {
        d = d.with_help(format!("did you mean `{best}`?"));
    }
    d
}

/// Compares a host struct with the block `block` (a type or instance name; `default` for GL's
/// loose uniforms). Exact when `host` comes from [`host_layout!`](crate::host_layout).
///
/// ```
/// use shadecheck::layout::{self, Shaders};
///
/// const WGSL: &str = "
///     struct Material { ka: vec3<f32>, kd: vec3<f32>, ks: vec3<f32>, ns: f32 }
///     @group(0) @binding(0) var<uniform> material: Material;
///     @fragment fn main() -> @location(0) vec4<f32> {
///         return vec4<f32>(material.ka + material.kd + material.ks * material.ns, 1.0);
///     }
/// ";
/// let shaders = Shaders::from_sources(&[("material.wgsl", WGSL)]).unwrap();
///
/// // Right: `Vec3A` is 16 bytes, so `kd` starts at 16 as WGSL wants; `ns` packs after `ks`.
/// #[repr(C)]
/// struct Material { ka: glam::Vec3A, kd: glam::Vec3A, ks: glam::Vec3, ns: f32 }
/// let host = shadecheck::host_layout!(Material { ka, kd, ks, ns });
/// if let Err(d) = layout::check(&shaders.program, "Material", &host) {
///     panic!("{}", shaders.render(&d));
/// }
///
/// // Wrong: glam's `Vec3` is 12 bytes, so `kd` lands at 12 where the shader reads 16.
/// #[repr(C)]
/// struct Packed { ka: glam::Vec3, kd: glam::Vec3, ks: glam::Vec3, ns: f32 }
/// let host = shadecheck::host_layout!(Packed { ka, kd, ks, ns });
/// let found = layout::check(&shaders.program, "Material", &host).unwrap_err();
/// assert_eq!(found[0].code, "layout-offset");
/// assert!(shaders.render(&found).contains("use `Vec3A`, or add `_pad0: f32` after `ka`"));
/// ```
pub fn check(program: &Program, block: &str, host: &HostStruct) -> Result<(), Vec<Diagnostic>> {
    let all = blocks(program);
    let Some(b) = find_block(&all, block) else {
        return Err(vec![no_block(block, &all)]);
    };
    let diags = compare::compare(program, b, host);
    if diags.is_empty() {
        Ok(())
    } else {
        Err(diags)
    }
}

/// One struct paired with one block.
#[derive(Debug, Clone, Serialize)]
pub struct PairReport {
    pub rust: String,
    pub block: String,
    pub rule: Rule,
    pub rust_size: u32,
    pub shader_size: u32,
    /// The number of findings (errors and warnings) for this pair.
    pub findings: usize,
    /// Why these two were paired (`--map`, or which names matched).
    pub why: String,
}

fn maps_why(pairs: &[(usize, usize)]) -> HashMap<usize, String> {
    pairs
        .iter()
        .map(|&(_, b)| (b, "named by `--map`".to_string()))
        .collect()
}

/// What [`check_structs`] found.
#[derive(Debug, Clone, Default)]
pub struct Report {
    pub pairs: Vec<PairReport>,
    pub diagnostics: Vec<Diagnostic>,
    /// The blocks a struct pairs with (their members need no other provider).
    pub paired: Vec<ShaderBlock>,
}

/// How a `--map` pair names the two sides.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapEntry {
    pub rust: String,
    pub block: String,
}

impl std::str::FromStr for MapEntry {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (r, b) = s
            .split_once('=')
            .ok_or("expected RustStruct=Block, e.g. Material=Material")?;
        let (r, b) = (r.trim(), b.trim());
        if r.is_empty() || b.is_empty() {
            return Err("expected RustStruct=Block, e.g. Material=Material".into());
        }
        Ok(MapEntry {
            rust: r.into(),
            block: b.into(),
        })
    }
}

/// Pairs the structs of a Rust file with the program's blocks and compares each pair.
pub fn check_structs(program: &Program, structs: &[HostStruct], maps: &[MapEntry]) -> Report {
    let all = blocks(program);
    let mut report = Report::default();
    let mut pairs = pairs_from_maps(structs, &all, maps, &mut report.diagnostics);
    let mut why: HashMap<usize, String> = maps_why(&pairs);
    pair_by_name(structs, &all, &mut pairs, &mut why, &mut report.diagnostics);
    pair_default_block(structs, &all, &mut pairs, &mut why);
    pairs.sort_by_key(|p| p.1);
    for &(si, bi) in &pairs {
        compare_pair(
            program,
            &structs[si],
            &all[bi],
            why.remove(&bi),
            &mut report,
        );
    }
    report
}

/// The `(struct, block)` pairs `--map` names, each struct and block once; `layout-block` for a
/// struct or block that does not exist.
fn pairs_from_maps(
    structs: &[HostStruct],
    all: &[ShaderBlock],
    maps: &[MapEntry],
    diagnostics: &mut Vec<Diagnostic>,
) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(usize, usize)> = Vec::new(); // (struct, block)
    for m in maps {
        let s = structs.iter().position(|s| s.name == m.rust);
        let b = find_block(all, &m.block).and_then(|b| all.iter().position(|x| std::ptr::eq(x, b)));
        match (s, b) {
            (Some(s), Some(b)) => {
                if !pairs.iter().any(|p| p.0 == s || p.1 == b) {
                    pairs.push((s, b));
                }
            }
            (None, _) => {
                let names: Vec<&str> = structs.iter().map(|s| s.name.as_str()).collect();
                let mut d = Diagnostic::error(
                    "layout-block",
                    format!("--map names the struct `{}`, which the Rust file does not define (or has generics)", m.rust),
                );
                if let Some(best) = did_you_mean(&m.rust, names.iter().copied()) {
                    d = d.with_help(format!("did you mean `{best}`?"));
                }
                diagnostics.push(d);
            }
            (_, None) => diagnostics.push(no_block(&m.block, all)),
        }
    }
    pairs
}

/// Pairs by name: whole blocks, then the elements of arrays of structs whose block no struct
/// fills. The best free struct by (which name it matches, whether it is laid out for the
/// GPU, file order); a choice between several is said in a `layout-pair` note.
fn pair_by_name(
    structs: &[HostStruct],
    all: &[ShaderBlock],
    pairs: &mut Vec<(usize, usize)>,
    why: &mut HashMap<usize, String>,
    diagnostics: &mut Vec<Diagnostic>,
) {
    let order: Vec<usize> = (0..all.len())
        .filter(|&i| all[i].element.is_none())
        .chain((0..all.len()).filter(|&i| all[i].element.is_some()))
        .collect();
    for bi in order {
        let b = &all[bi];
        if pairs.iter().any(|p| p.1 == bi) {
            continue;
        }
        if b.element.is_some()
            && pairs.iter().any(|p| {
                let c = &all[p.1];
                c.element.is_none() && c.unit == b.unit && c.global == b.global
            })
        {
            continue;
        }
        let keys = b.keys();
        let cands = name_candidates(structs, pairs, &keys);
        let Some(&(si, r, _)) = cands.first() else {
            continue;
        };
        let how = match (r % keys.len().max(1), r >= keys.len()) {
            (0, false) => "its name is the block's type name".to_string(),
            (_, false) => "its name is the block's variable name".to_string(),
            (0, true) => format!(
                "`{}` less its suffix is the block's type name",
                structs[si].name
            ),
            (_, true) => format!(
                "`{}` less its suffix is the block's variable name",
                structs[si].name
            ),
        };
        if cands.len() > 1 {
            diagnostics.push(pair_note(structs, b, &cands, &how));
        }
        why.insert(bi, how);
        pairs.push((si, bi));
    }
}

/// The free structs whose name matches one of a block's `keys`, best first, as (struct, rank,
/// laid out for the GPU): rank `i` matches key `i` by the whole name, `keys.len() + i` by the
/// name less its suffix.
fn name_candidates(
    structs: &[HostStruct],
    pairs: &[(usize, usize)],
    keys: &[String],
) -> Vec<(usize, usize, bool)> {
    let rank = |s: &HostStruct| {
        let (n, st) = (norm(&s.name), stem(&s.name));
        keys.iter()
            .position(|k| *k == n)
            .or_else(|| keys.iter().position(|k| *k == st).map(|i| i + keys.len()))
    };
    let mut cands: Vec<(usize, usize, bool)> = structs
        .iter()
        .enumerate()
        .filter(|(si, _)| !pairs.iter().any(|p| p.0 == *si))
        .filter_map(|(si, s)| rank(s).map(|r| (si, r, gpu_ready(s))))
        // A name that matches only without its suffix (`LightData`) is trusted only on a
        // struct laid out for the GPU: a CPU-side struct is not the block's host.
        .filter(|&(_, r, gpu)| gpu || r < keys.len())
        .collect();
    cands.sort_by_key(|&(si, r, gpu)| (!gpu, r, si));
    cands
}

/// The `layout-pair` note for a block several structs matched: which one was paired and how
/// (`how`), and the others.
fn pair_note(
    structs: &[HostStruct],
    b: &ShaderBlock,
    cands: &[(usize, usize, bool)],
    how: &str,
) -> Diagnostic {
    let (si, _, gpu) = cands[0];
    let others: Vec<String> = cands[1..]
        .iter()
        .map(|&(o, _, og)| {
            let s = &structs[o];
            if og || !gpu {
                format!("`{}`", s.name)
            } else {
                format!(
                    "`{}` (not `#[repr(C)]`, `Pod` or `ShaderType`: a CPU-side struct?)",
                    s.name
                )
            }
        })
        .collect();
    let mut d = Diagnostic::note(
        "layout-pair",
        format!(
            "paired `{}` with {}: {how}{}; also matched: {}",
            structs[si].name,
            b.describe(),
            if gpu {
                ", and it is laid out for the GPU"
            } else {
                ""
            },
            others.join(", ")
        ),
    )
    .with_help(format!(
        "to pair another, name it: `--map Struct={}`",
        b.name()
    ));
    if let Some(sp) = &structs[si].span {
        d = d.with_span(sp.clone(), "paired with the block");
    }
    d
}

/// GL's loose uniforms, when no struct pairs with them yet: a free struct named `Uniforms` or
/// `Globals` (a name no block goes by).
fn pair_default_block(
    structs: &[HostStruct],
    all: &[ShaderBlock],
    pairs: &mut Vec<(usize, usize)>,
    why: &mut HashMap<usize, String>,
) {
    let Some(bi) = all.iter().position(|b| b.default_block) else {
        return;
    };
    if pairs.iter().any(|p| p.1 == bi) {
        return;
    }
    let alias = ["uniforms", "globals"].iter().find_map(|a| {
        structs.iter().enumerate().find(|(si, s)| {
            !pairs.iter().any(|p| p.0 == *si)
                && norm(&s.name) == *a
                && !all.iter().any(|b| b.keys().contains(&a.to_string()))
        })
    });
    if let Some((si, _)) = alias {
        why.insert(bi, "GL's loose uniforms pair with a struct named `Uniforms`, `Globals` or `DefaultUniforms`".into());
        pairs.push((si, bi));
    }
}

/// Compares struct `s` with block `b` (paired for `why`) into the report: its findings, its
/// [`PairReport`] and the block as paired.
fn compare_pair(
    program: &Program,
    s: &HostStruct,
    b: &ShaderBlock,
    why: Option<String>,
    report: &mut Report,
) {
    let diags = compare::compare(program, b, s);
    let unit = &program.units[b.unit];
    report.pairs.push(PairReport {
        rust: s.name.clone(),
        block: b.name(),
        rule: b.rule,
        rust_size: s.size,
        shader_size: unit.module.types[b.ty]
            .inner
            .try_size(unit.module.to_ctx())
            .unwrap_or(0),
        why: why.unwrap_or_default(),
        findings: diags
            .iter()
            .filter(|d| d.severity != crate::diagnostics::Severity::Note)
            .count(),
    });
    report.diagnostics.extend(diags);
    report.paired.push(b.clone());
}

/// `unbound-uniform` warnings for the named blocks no struct of the file pairs with: their
/// layout goes unchecked (a warning: the file may hold only part of the host). GL's loose
/// uniforms are left to [`binding_checks`], since a GL host sets them one by one.
pub fn unpaired(program: &Program, structs: &[HostStruct], report: &Report) -> Vec<Diagnostic> {
    let all = blocks(program);
    let mut diags = Vec::new();
    let names: Vec<&str> = structs.iter().map(|s| s.name.as_str()).collect();
    for b in &all {
        // An array's elements are checked with their block; a block that only holds the
        // array is filled by its elements' struct.
        if b.default_block
            || b.element.as_ref().is_some_and(|e| e.member.is_some())
            || report
                .paired
                .iter()
                .any(|p| p.unit == b.unit && p.global == b.global)
        {
            continue;
        }
        let mut d = Diagnostic::warning(
            "unbound-uniform",
            format!(
                "no struct of the Rust file pairs with {}: its layout is not checked",
                b.describe()
            ),
        );
        d = match compare::block_span(program, b) {
            Some(sp) => d.with_span(sp, "no Rust struct for this block"),
            None => d.in_file(program.units[b.unit].file),
        };
        let wanted = b.var_name.clone().unwrap_or_else(|| b.type_name.clone());
        d = match did_you_mean(&b.type_name, names.iter().copied())
            .or_else(|| did_you_mean(&wanted, names.iter().copied()))
        {
            Some(best) => d.with_help(format!(
                "did you mean `{best}`? pair it with `--map {best}={}`",
                b.type_name
            )),
            None => d.with_help(format!(
                "name a struct `{}`, or pair one with `--map Struct={}`",
                b.type_name, b.type_name
            )),
        };
        diags.push(d);
    }
    diags
}

/// A program built from files or strings, with the files its diagnostics point into: the
/// starting point for [`check`] in a test.
#[derive(Debug)]
pub struct Shaders {
    pub db: SourceDb,
    pub program: Program,
}

impl Shaders {
    /// Builds a program from `(file name, text)` pairs; the extension gives the language and
    /// stage, as on the command line. `Err` is the rendered diagnostics.
    pub fn from_sources(sources: &[(&str, &str)]) -> Result<Shaders, String> {
        let mut db = SourceDb::new();
        let mut files = Vec::new();
        let opts = crate::source::LoadOptions::default();
        for (name, text) in sources {
            let path = Path::new(name);
            let Some((language, stage)) = crate::source::classify(path, &opts) else {
                return Err(format!(
                    "`{name}`: not a shader file name (.vert .frag .vs .fs .wgsl ...)"
                ));
            };
            if language == Language::SpirV {
                return Err(format!("`{name}`: SPIR-V is binary; use Shaders::load"));
            }
            let id = db.add(path, text.to_string());
            files.push(crate::source::SourceFile {
                id,
                language,
                stage,
                binary: None,
            });
        }
        let src = crate::source::Program {
            name: sources.first().map_or(String::new(), |s| s.0.to_string()),
            files,
        };
        Self::build(db, src)
    }

    /// Loads and builds one program from files or a folder, as `shadecheck check` does
    /// ([`compile`](crate::compile::compile), link check included; the binding checks are left to
    /// the caller, being among the layout checks a `Shaders` is the input of).
    pub fn load(paths: &[impl AsRef<Path>]) -> Result<Shaders, String> {
        let mut db = SourceDb::new();
        let paths: Vec<_> = paths.iter().map(|p| p.as_ref().to_path_buf()).collect();
        let compiled = crate::compile::compile(&mut db, &paths, &mut Default::default());
        match compiled.units.as_slice() {
            [_] => {
                let diags = compiled.diagnostics();
                let unit = compiled.units.into_iter().next().expect("one unit");
                Self::built(db, unit.program, diags)
            }
            units => Err(format!(
                "expected one program, found {}\n{}",
                units.len(),
                crate::diagnostics::render_human(&db, &compiled.diagnostics(), false)
            )),
        }
    }

    fn build(db: SourceDb, src: crate::source::Program) -> Result<Shaders, String> {
        let unit = crate::compile::compile_program(&db, src, &mut Default::default());
        Self::built(db, unit.program, unit.diagnostics)
    }

    fn built(
        db: SourceDb,
        program: Option<Program>,
        diags: Vec<Diagnostic>,
    ) -> Result<Shaders, String> {
        match program {
            Some(program) if !diags.iter().any(Diagnostic::is_error) => Ok(Shaders { db, program }),
            _ => Err(crate::diagnostics::render_human(&db, &diags, false)),
        }
    }

    /// Diagnostics as rustc-style text.
    pub fn render(&self, diags: &[Diagnostic]) -> String {
        crate::diagnostics::render_human(&self.db, diags, false)
    }
}

#[cfg(test)]
mod tests;
