//! One host struct against one shader block, field by field (rules in the module doc of
//! [`crate::layout`]).

use std::collections::HashMap;

use naga::{Handle, Type, TypeInner as T};

use super::bytes::{self, Mismatch, Verdict};
use super::{norm, rule_word, HostField, HostKind, HostStruct, HostTy, Repr, Scalar, ShaderBlock};
use crate::diagnostics::{Diagnostic, Span};
use crate::front::{Program, Unit};
use crate::ir::type_name;
use crate::reflect::{std_align, Rule};
use crate::source::Language;

/// A member of a shader struct.
struct Member {
    name: String,
    ty: Handle<Type>,
    offset: u32,
    span: Option<Span>,
    /// The type as the user wrote it where the IR differs (GL's `bool` uniform is kept as `uint`).
    written: Option<String>,
}

struct Cmp<'a> {
    program: &'a Program,
    unit: &'a Unit,
    block: &'a ShaderBlock,
    layouter: naga::proc::Layouter,
    diags: Vec<Diagnostic>,
    /// Nested (host struct, shader struct) pairs already compared.
    done: Vec<(String, Handle<Type>)>,
    repr_done: Vec<String>,
    /// Padding fields suggested so far, per struct, so each fix-it names a fresh `_padN`.
    pads: HashMap<String, u32>,
    /// The bytes each finding is about (offsets in the block), parallel to `diags`: a finding
    /// whose bytes agree is dropped when there is a byte view ([`bytes`]).
    ranges: Vec<Option<std::ops::Range<u32>>>,
    /// The offset of the struct being compared inside the block.
    base: u32,
    /// The edit the next pushed finding's help proposes, parallel to `diags` once pushed.
    fix: Option<Fix>,
    fixes: Vec<Option<Fix>>,
    /// [`Cmp::shader_leaves`], once.
    leaves: std::cell::OnceCell<Option<Vec<bytes::ShaderLeaf>>>,
}

/// An edit of a host struct that a fix-it proposes, so it can be laid out again before it is
/// offered. Fields are named; `strukt` is the struct's name (nested structs included).
#[derive(Debug, Clone)]
enum Fix {
    /// Insert `name: ty` after the field `after` (`None`: at the end).
    Insert {
        strukt: String,
        after: Option<String>,
        before: Option<String>,
        name: String,
        ty: String,
    },
    Retype {
        strukt: String,
        field: String,
        ty: String,
    },
    Remove {
        strukt: String,
        field: String,
    },
}

pub(super) fn compare(
    program: &Program,
    block: &ShaderBlock,
    host: &HostStruct,
) -> Vec<Diagnostic> {
    let unit = &program.units[block.unit];
    let mut layouter = naga::proc::Layouter::default();
    let _ = layouter.update(unit.module.to_ctx());
    let mut c = Cmp {
        program,
        unit,
        block,
        layouter,
        diags: Vec::new(),
        done: Vec::new(),
        repr_done: Vec::new(),
        pads: HashMap::new(),
        ranges: Vec::new(),
        base: 0,
        fix: None,
        fixes: Vec::new(),
        leaves: std::cell::OnceCell::new(),
    };
    match c.bytes(host) {
        Verdict::Agree { tail } => {
            c.repr_all(host, block.ty);
            if tail > 0 {
                c.tail_note(host, tail);
            }
        }
        Verdict::Disagree(found) => {
            c.compare_struct(host, block.ty, true, false);
            c.keep_disagreeing(&found);
            c.verify_fixes(host);
            c.first_byte(host, &found);
        }
        Verdict::Unknown => c.compare_struct(host, block.ty, true, false),
    }
    c.diags
}

/// The text (in [`Unit::text`]) declaring struct `ty`: naga's type span when it has one, else
/// from the block's name (the global's span) or `struct Name` to the closing brace.
fn region(
    unit: &Unit,
    ty: Handle<Type>,
    global: Option<Handle<naga::GlobalVariable>>,
) -> Option<std::ops::Range<usize>> {
    if let Some(r) = unit
        .module
        .types
        .get_span(ty)
        .to_range()
        .filter(|r| !r.is_empty())
    {
        return Some(r);
    }
    let start = global
        .and_then(|g| unit.module.global_variables.get_span(g).to_range())
        .filter(|r| !r.is_empty())
        .map(|r| r.start)
        .or_else(|| {
            let name = unit.module.types[ty].name.as_deref()?;
            let mut from = 0;
            while let Some(at) = crate::front::find_word(&unit.text[from..], "struct") {
                let after = from + at + "struct".len();
                if unit.text[after..].trim_start().starts_with(name) {
                    return Some(from + at);
                }
                from = after;
            }
            None
        })?;
    let open = start + unit.text[start..].find('{')?;
    let mut depth = 0;
    for (i, c) in unit.text[open..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return Some(start..open + i + 1);
                }
            }
            _ => {}
        }
    }
    None
}

/// Where a struct member's name is written, inside the struct's declaration.
pub(super) fn member_span(
    unit: &Unit,
    ty: Handle<Type>,
    global: Option<Handle<naga::GlobalVariable>>,
    name: &str,
) -> Option<Span> {
    let r = region(unit, ty, global)?;
    // Skip the declaration's own name (`Light` in `struct Light {`).
    let body = unit.text.get(r.clone())?.find('{').unwrap_or(0);
    unit.word_span(r.start + body..r.end, name)
}

/// [`member_span`] of every word in the struct's body at once (the first place each is written).
fn member_spans(
    unit: &Unit,
    ty: Handle<Type>,
    global: Option<Handle<naga::GlobalVariable>>,
) -> HashMap<String, Span> {
    let mut out = HashMap::new();
    let Some(r) = region(unit, ty, global) else {
        return out;
    };
    let Some(text) = unit.text.get(r.clone()) else {
        return out;
    };
    let body = text.find('{').unwrap_or(0);
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut start = None;
    for (i, c) in text[body..]
        .char_indices()
        .chain([(text.len() - body, ' ')])
    {
        match (ident(c), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                let word = &text[body + s..body + i];
                if !out.contains_key(word) {
                    let at = r.start + body + s;
                    if let Some(span) = unit.map.map(at..at + word.len()) {
                        out.insert(word.to_string(), span);
                    }
                }
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// The block's name where it is declared (GL's loose uniforms: the first one).
pub(super) fn block_span(program: &Program, block: &ShaderBlock) -> Option<Span> {
    if block.element.is_some() {
        let unit = &program.units[block.unit];
        return unit.word_span(region(unit, block.ty, None)?, &block.type_name);
    }
    if block.default_block {
        return program
            .default_block
            .as_ref()
            .and_then(|d| d.members.first())
            .map(|m| m.decl.clone());
    }
    let unit = &program.units[block.unit];
    let m = &unit.module;
    // The struct's declaration first (WGSL), then the block's name (GLSL: naga gives block
    // types no span).
    for r in [
        m.types.get_span(block.ty).to_range(),
        m.global_variables.get_span(block.global).to_range(),
    ]
    .into_iter()
    .flatten()
    {
        for name in [Some(&block.type_name), block.var_name.as_ref()]
            .into_iter()
            .flatten()
        {
            if let Some(sp) = unit.word_span(r.clone(), name) {
                return Some(sp);
            }
        }
    }
    None
}

fn is_pad(f: &HostField) -> bool {
    bytes::host_pad_name(&f.name)
}

/// `f32`, `u32`, ... for a shader scalar.
fn scalar_word(kind: naga::ScalarKind, width: u32) -> String {
    use naga::ScalarKind as K;
    let k = match kind {
        K::Float => "f",
        K::Sint => "i",
        K::Uint => "u",
        K::Bool => return "bool".into(),
        _ => "?",
    };
    format!("{k}{}", width * 8)
}

/// `f32`, `[f32; 3]` or `[u8; 3]` for `k` bytes of padding.
fn pad_type(k: u32) -> String {
    match k {
        4 => "f32".into(),
        k if k % 4 == 0 => format!("[f32; {}]", k / 4),
        k => format!("[u8; {k}]"),
    }
}

/// `normalMatrix` -> `normal_matrix`, `Ka` -> `ka`, `MVP` -> `mvp`.
fn snake(name: &str) -> String {
    let mut out = String::new();
    let mut prev_lower = false;
    for c in name.chars() {
        if c.is_ascii_uppercase() {
            if prev_lower {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
            prev_lower = false;
        } else {
            out.push(c);
            prev_lower = c.is_ascii_lowercase() || c.is_ascii_digit();
        }
    }
    out
}

fn scalar_fits(h: Scalar, s: naga::Scalar, written_bool: bool) -> bool {
    use naga::ScalarKind as K;
    match (h, s.kind, s.width) {
        (Scalar::F32, K::Float, 4) | (Scalar::F64, K::Float, 8) => true,
        (Scalar::I32, K::Sint, 4) | (Scalar::U32, K::Uint, 4) => true,
        // GL sets a `bool` uniform with glUniform1i; the block holds 0 or 1 either way.
        (Scalar::I32, K::Uint, 4) => written_bool,
        _ => false,
    }
}

/// The array-of-columns alternative to a glam matrix: `, or [Vec4; 3]`.
fn or_columns(columns: u32, rows: u32) -> String {
    match rows {
        3 | 4 => format!(" or `[Vec4; {columns}]`"),
        _ => String::new(),
    }
}

/// The 16-byte form of a 12-byte vector, for the fix-its.
fn wide3(name: &str) -> Option<&'static str> {
    match name {
        "Vec3" => Some("Vec3A"),
        "IVec3" => Some("IVec4"),
        "UVec3" => Some("UVec4"),
        "[f32; 3]" => Some("[f32; 4]"),
        _ => None,
    }
}

/// The 12-byte form of a 16-byte vector standing for a `vec3`.
fn narrow3(name: &str) -> Option<&'static str> {
    match name {
        "Vec3A" | "Vec4" => Some("Vec3"),
        "IVec4" => Some("IVec3"),
        "UVec4" => Some("UVec3"),
        "[f32; 4]" => Some("[f32; 3]"),
        _ => None,
    }
}

impl Cmp<'_> {
    /// The global whose declaration holds the top struct's text (none for an array's
    /// elements: their struct is declared on its own).
    fn top_global(&self, top: bool) -> Option<Handle<naga::GlobalVariable>> {
        (top && self.block.element.is_none()).then_some(self.block.global)
    }

    fn push(&mut self, d: Diagnostic, range: Option<std::ops::Range<u32>>) {
        self.diags.push(d);
        self.ranges.push(range);
        self.fixes.push(self.fix.take());
    }

    /// A member's bytes in the block.
    fn member_range(&self, m: &Member) -> Option<std::ops::Range<u32>> {
        let start = self.base + m.offset;
        Some(start..start + self.size(m.ty).max(1))
    }

    fn module(&self) -> &naga::Module {
        &self.unit.module
    }

    fn size(&self, ty: Handle<Type>) -> u32 {
        self.module().types[ty]
            .inner
            .try_size(self.module().to_ctx())
            .unwrap_or(0)
    }

    fn align(&self, ty: Handle<Type>) -> u32 {
        match self.block.rule {
            Rule::Std140 => std_align(self.module(), ty, true),
            Rule::Std430 => std_align(self.module(), ty, false),
            _ => self.layouter[ty].alignment * 1,
        }
    }

    fn rule(&self) -> &'static str {
        rule_word(self.block.rule)
    }

    fn ty_name(&self, ty: Handle<Type>) -> String {
        type_name(self.module(), ty, self.unit.language == Language::Glsl)
    }

    fn member_ty(&self, m: &Member) -> String {
        m.written.clone().unwrap_or_else(|| self.ty_name(m.ty))
    }

    fn members(&self, sty: Handle<Type>, top: bool) -> Vec<Member> {
        let T::Struct { members, .. } = &self.module().types[sty].inner else {
            return Vec::new();
        };
        let default = if top && self.block.default_block && self.block.element.is_none() {
            self.program.default_block.as_ref()
        } else {
            None
        };
        // Looked up once per struct, not once per member: blocks can have thousands.
        let decls: HashMap<&str, _> = default
            .map(|d| {
                d.members
                    .iter()
                    .rev()
                    .map(|x| (x.name.as_str(), x))
                    .collect()
            })
            .unwrap_or_default();
        let spans = if default.is_none() {
            member_spans(self.unit, sty, self.top_global(top))
        } else {
            HashMap::new()
        };
        members
            .iter()
            .map(|m| {
                let name = m.name.clone().unwrap_or_default();
                let decl = decls.get(name.as_str()).copied();
                let written = decl
                    .map(|d| d.ty.split_whitespace().collect::<String>())
                    .filter(|t| t.starts_with("bool") || t.starts_with("bvec"));
                Member {
                    span: match decl {
                        Some(d) => Some(d.decl.clone()),
                        None => spans.get(name.as_str()).cloned(),
                    },
                    name,
                    ty: m.ty,
                    offset: m.offset,
                    written,
                }
            })
            .collect()
    }

    /// The shader struct as messages name it.
    fn describe(&self, sty: Handle<Type>, top: bool) -> String {
        if top {
            self.block.describe()
        } else {
            let name = self.module().types[sty].name.clone().unwrap_or_default();
            format!("the {} struct `{name}`", self.rule())
        }
    }

    fn struct_span(&self, sty: Handle<Type>, top: bool) -> Option<Span> {
        if top {
            return block_span(self.program, self.block);
        }
        let name = self.module().types[sty].name.clone()?;
        self.unit.word_span(region(self.unit, sty, None)?, &name)
    }

    fn next_pad(&mut self, host: &HostStruct) -> String {
        let existing = host
            .fields
            .iter()
            .filter(|f| f.name.starts_with("_pad"))
            .count() as u32;
        let n = self.pads.entry(host.name.clone()).or_insert(existing);
        *n += 1;
        format!("_pad{}", *n - 1)
    }

    /// A finding on a pair: primary on the Rust field, label on the shader member.
    fn on_pair(
        &self,
        mut d: Diagnostic,
        f: &HostField,
        host_msg: String,
        m: &Member,
        shader_msg: String,
    ) -> Diagnostic {
        match (&f.span, &m.span) {
            (Some(h), s) => {
                d = d.with_span(h.clone(), host_msg);
                if let Some(s) = s {
                    d = d.with_label(s.clone(), shader_msg);
                }
                d
            }
            (None, Some(s)) => d.with_span(s.clone(), shader_msg),
            (None, None) => d.in_file(self.unit.file),
        }
    }

    /// A finding on a struct: primary on the Rust struct, label on the shader side.
    fn on_struct(
        &self,
        mut d: Diagnostic,
        host: &HostStruct,
        host_msg: String,
        shader: Option<Span>,
        shader_msg: String,
    ) -> Diagnostic {
        match (&host.span, shader) {
            (Some(h), s) => {
                d = d.with_span(h.clone(), host_msg);
                if let Some(s) = s {
                    d = d.with_label(s, shader_msg);
                }
                d
            }
            (None, Some(s)) => d.with_span(s, shader_msg),
            (None, None) => d.in_file(self.unit.file),
        }
    }

    /// The block's scalars ([`bytes::ShaderSide`]), flattened once per comparison (fix-its are
    /// laid out against them again and again); `None` over [`bytes::MAX_LEAVES`].
    fn shader_leaves(&self) -> Option<&[bytes::ShaderLeaf]> {
        self.leaves.get_or_init(|| self.flatten_block()).as_deref()
    }

    fn flatten_block(&self) -> Option<Vec<bytes::ShaderLeaf>> {
        let default = if self.block.default_block && self.block.element.is_none() {
            self.program.default_block.as_ref()
        } else {
            None
        };
        // Looked up once per block, not once per member: default blocks can have thousands.
        let bools: std::collections::HashSet<&str> = default
            .map(|d| {
                d.members
                    .iter()
                    .filter(|x| {
                        let t = x.ty.trim_start();
                        t.starts_with("bool") || t.starts_with("bvec")
                    })
                    .map(|x| x.name.as_str())
                    .collect()
            })
            .unwrap_or_default();
        let boolish = |name: &str| bools.contains(name);
        let mut side = bytes::ShaderSide {
            module: self.module(),
            leaves: Vec::new(),
            boolish: &boolish,
        };
        let sty = self.block.ty;
        side.flatten(sty, 0, "", (sty, 0), false, None, "")
            .then_some(side.leaves)
    }

    /// The byte view of the pair ([`bytes`]).
    fn bytes(&self, host: &HostStruct) -> Verdict {
        let Some(leaves) = self.shader_leaves() else {
            return Verdict::Unknown;
        };
        let sty = self.block.ty;
        let mut hl = Vec::new();
        if bytes::struct_leaves(host, 0, "", false, &mut hl).is_err() {
            return Verdict::Unknown;
        }
        // A runtime-sized tail is the host's array: only the part before it is the struct's.
        let tail = match &self.module().types[sty].inner {
            T::Struct { members, .. } => members.last().filter(|m| {
                matches!(
                    self.module().types[m.ty].inner,
                    T::Array {
                        size: naga::ArraySize::Dynamic,
                        ..
                    }
                )
            }),
            _ => None,
        };
        let (host_size, shader_size) = match tail {
            Some(m) => (host.size.max(m.offset), m.offset),
            None => (host.size, self.size(sty)),
        };
        let mut named = Vec::new();
        if let Some(e) = &self.block.element {
            // Every element after the first moves by the difference.
            if host.size != e.stride {
                named.push(Mismatch::Stride {
                    host_size: host.size,
                    stride: e.stride,
                });
            }
        }
        self.named(host, sty, true, 0, &mut named);
        bytes::verdict(leaves, &hl, host_size, shader_size, &named)
    }

    /// Rust fields named as a shader member of the same struct (case and `_` aside) but at
    /// another offset: the bytes may line up by type, but not the values (the spelling is
    /// only trusted where it is the same). Same-named structs at the same offset are followed.
    fn named(
        &self,
        host: &HostStruct,
        sty: Handle<Type>,
        top: bool,
        base: u32,
        out: &mut Vec<Mismatch>,
    ) {
        if out.len() > 64 {
            return;
        }
        let members = self.members(sty, top);
        let by_name: HashMap<String, &Member> = members
            .iter()
            .filter(|m| !bytes::pad_name(&m.name))
            .map(|m| (norm(&m.name), m))
            .collect();
        for f in host.fields.iter().filter(|f| !is_pad(f)) {
            let Some(m) = by_name.get(&norm(&f.name)) else {
                continue;
            };
            if m.offset != f.offset {
                out.push(Mismatch::Named {
                    field: f.name.clone(),
                    field_offset: base + f.offset,
                    member: m.name.clone(),
                    member_offset: base + m.offset,
                    member_size: self.size(m.ty),
                    span: m.span.clone(),
                });
                continue;
            }
            if let (HostKind::Struct(hs), T::Struct { .. }) =
                (&f.ty.kind, &self.module().types[m.ty].inner)
            {
                self.named(hs, m.ty, false, base + m.offset, out);
            }
        }
    }

    /// `layout-repr` for the struct and the structs inside it (when the bytes agree, nothing
    /// else is compared).
    fn repr_all(&mut self, host: &HostStruct, sty: Handle<Type>) {
        self.repr(host, sty, true);
        let mut stack: Vec<&HostStruct> = vec![host];
        while let Some(s) = stack.pop() {
            for f in &s.fields {
                let mut t = &f.ty;
                while let HostKind::Array { elem, .. } = &t.kind {
                    t = elem;
                }
                if let HostKind::Struct(inner) = &t.kind {
                    self.repr(inner, sty, true);
                    stack.push(inner);
                }
            }
        }
    }

    /// A note for a Rust struct longer than the block by trailing padding only.
    fn tail_note(&mut self, host: &HostStruct, tail: u32) {
        let place = self.block.describe();
        let shader_size = host.size - tail;
        let d = Diagnostic::note(
            "layout-tail",
            format!(
                "`{}` is {} bytes, {tail} more than {place} ({shader_size}): trailing padding, which the shader does not read",
                host.name, host.size
            ),
        )
        .with_note("fine for a buffer laid out for dynamic offsets (256-byte aligned, say); the binding's size is the struct's");
        let d = self.on_struct(
            d,
            host,
            format!("{} bytes", host.size),
            self.struct_span(self.block.ty, true),
            format!("{shader_size} bytes"),
        );
        self.push(d, None);
    }

    /// Drops the field-by-field findings whose bytes agree (a grouping, a newtype or padding
    /// spelled differently); `layout-repr` stays.
    fn keep_disagreeing(&mut self, found: &[Mismatch]) {
        let diags = std::mem::take(&mut self.diags);
        let ranges = std::mem::take(&mut self.ranges);
        let fixes = std::mem::take(&mut self.fixes);
        for ((d, r), fix) in diags.into_iter().zip(ranges).zip(fixes) {
            let keep = match &r {
                None => true,
                Some(r) => found.iter().any(|m| {
                    let mr = m.range();
                    mr.start < r.end && r.start < mr.end.max(mr.start + 1)
                }),
            };
            if keep {
                self.fix = fix;
                self.push(d, r);
            }
        }
    }

    /// Names the first byte where the two disagree: as a note on the first finding, or as the
    /// finding when the field-by-field comparison found nothing (the groupings differ).
    fn first_byte(&mut self, host: &HostStruct, found: &[Mismatch]) {
        let Some(first) = found.first() else { return };
        let place = self.block.describe();
        let (what, host_side) = match first {
            Mismatch::Scalar { shader, host: h } => {
                let ty = scalar_word(shader.kind, shader.size);
                let rust = match h {
                    Some(h) if h.offset == shader.offset => format!(
                        "Rust has `{}.{}` there, a `{}`",
                        host.name,
                        h.path,
                        h.scalar.rust_name()
                    ),
                    Some(h) => format!(
                        "Rust has `{}.{}` at {} over it",
                        host.name, h.path, h.offset
                    ),
                    None => "no Rust field covers it".to_string(),
                };
                (
                    format!(
                        "offset {}: the shader reads `{}` (`{ty}`) there; {rust}",
                        shader.offset, shader.path
                    ),
                    h.clone(),
                )
            }
            Mismatch::Short {
                host_size,
                shader_size,
            } => (
                format!("offset {host_size}: `{}` ends there, {place} is {shader_size} bytes", host.name),
                None,
            ),
            Mismatch::Extra { host: h, shader_size } => (
                format!(
                    "offset {}: Rust has `{}.{}` there, past the end of {place} ({shader_size} bytes)",
                    h.offset, host.name, h.path
                ),
                Some(h.clone()),
            ),
            Mismatch::Stride { host_size, stride } => (
                format!(
                    "offset {}: the second element starts there in Rust (`{}` is {host_size} bytes), the shader's at {stride}",
                    host_size.min(stride), host.name
                ),
                None,
            ),
            Mismatch::Named {
                field,
                field_offset,
                member,
                member_offset,
                ..
            } => (
                format!(
                    "offset {member_offset}: the shader reads `{member}` there, but Rust has `{}.{field}` at {field_offset}",
                    host.name
                ),
                None,
            ),
        };
        if let Some(d) = self.diags.iter_mut().find(|d| d.code != "layout-repr") {
            d.notes
                .push(format!("the first byte where the two disagree is {what}"));
            return;
        }
        let code = match first {
            Mismatch::Scalar {
                host: Some(h),
                shader,
            } if h.offset == shader.offset => "layout-type",
            Mismatch::Scalar { host: Some(_), .. } => "layout-offset",
            Mismatch::Scalar { host: None, .. } => "layout-missing-field",
            Mismatch::Short { .. } => "layout-size",
            Mismatch::Extra { .. } => "layout-extra-field",
            Mismatch::Named { .. } => "layout-offset",
            Mismatch::Stride { .. } => "layout-size",
        };
        let mut d = Diagnostic::error(
            code,
            format!("`{}` and {place} disagree at {what}", host.name),
        );
        let shader_span = match first {
            Mismatch::Named { span, .. } => span.clone(),
            Mismatch::Scalar { shader, .. } => {
                let (owner, i) = shader.owner;
                self.members(owner, owner == self.block.ty)
                    .get(i)
                    .and_then(|m| m.span.clone())
            }
            _ => self.struct_span(self.block.ty, true),
        };
        let host_span = host_side.and_then(|h| h.span).or_else(|| host.span.clone());
        let shader_msg = match first {
            Mismatch::Scalar { shader, .. } => format!("`{}` at {}", shader.path, shader.offset),
            _ => format!("{} bytes", self.size(self.block.ty)),
        };
        d = match (host_span, shader_span) {
            (Some(h), s) => {
                d = d.with_span(h, format!("bytes {}..", first.range().start));
                match s {
                    Some(s) => d.with_label(s, shader_msg),
                    None => d,
                }
            }
            (None, Some(s)) => d.with_span(s, shader_msg),
            (None, None) => d.in_file(self.unit.file),
        };
        self.push(d, None);
    }

    /// `layout-repr` for a struct without `#[repr(C)]`, once per struct.
    fn repr(&mut self, host: &HostStruct, sty: Handle<Type>, top: bool) {
        let place = self.describe(sty, top);
        if host.repr == Repr::Rust && !self.repr_done.contains(&host.name) {
            self.repr_done.push(host.name.clone());
            let d = Diagnostic::error(
                "layout-repr",
                format!(
                    "`{}` has no `#[repr(C)]`, so its layout is undefined: rustc may reorder its fields",
                    host.name
                ),
            )
            .with_note(format!(
                "shadecheck compared it with {place} as if it were `#[repr(C)]`"
            ))
            .with_help(format!(
                "add `#[repr(C)]` above `struct {}` (bytemuck's `Pod` derive needs it too)",
                host.name
            ));
            let d = self.on_struct(
                d,
                host,
                "no `#[repr(C)]`".into(),
                self.struct_span(sty, top),
                format!("paired with this {} layout", self.rule()),
            );
            self.push(d, None);
        }
    }

    fn compare_struct(&mut self, host: &HostStruct, sty: Handle<Type>, top: bool, elem: bool) {
        if !top {
            let key = (host.name.clone(), sty);
            if self.done.contains(&key) {
                return;
            }
            self.done.push(key);
        }
        let place = self.describe(sty, top);
        self.repr(host, sty, top);

        let mut members = self.members(sty, top);
        // Padding the shader spells out is never a missing field.
        members.retain(|m| !bytes::pad_name(&m.name));
        let first = self.diags.len();
        let n = host.fields.len();
        let cand: Vec<usize> = (0..n).filter(|&i| !is_pad(&host.fields[i])).collect();
        let mut pair: Vec<Option<usize>> = vec![None; members.len()];
        let mut taken = vec![false; n];
        // Candidates by normalized name, in field order (one map, not a scan per member).
        let mut by_name: HashMap<String, std::collections::VecDeque<usize>> = HashMap::new();
        for &hi in &cand {
            by_name
                .entry(norm(&host.fields[hi].name))
                .or_default()
                .push_back(hi);
        }
        for (mi, m) in members.iter().enumerate() {
            if let Some(hi) = by_name.get_mut(&norm(&m.name)).and_then(|q| q.pop_front()) {
                pair[mi] = Some(hi);
                taken[hi] = true;
            }
        }
        // Renamed fields: pair what is left by position.
        for (slot, &hi) in pair.iter_mut().zip(&cand) {
            if slot.is_none() && !taken[hi] {
                *slot = Some(hi);
                taken[hi] = true;
            }
        }

        let last = members.len().saturating_sub(1);
        let runtime_tail = members.last().is_some_and(|m| {
            matches!(
                self.module().types[m.ty].inner,
                T::Array {
                    size: naga::ArraySize::Dynamic,
                    ..
                }
            )
        });
        let mut shift: i64 = 0; // Rust offset minus shader offset, as last seen
        let mut quiet = false; // the next shift is explained by the previous finding
        let mut blind = false; // after an unknown type, Rust offsets mean nothing
        let mut prev: Option<(usize, usize)> = None;
        for (mi, m) in members.iter().enumerate() {
            let Some(hi) = pair[mi] else {
                if !(runtime_tail && mi == last) {
                    self.missing(host, &members, &pair, mi, &place);
                    quiet = true;
                }
                continue;
            };
            let f = &host.fields[hi];
            let from = prev.map_or(0, |(p, _)| p + 1);
            if (from..hi).any(|i| !taken[i] && !is_pad(&host.fields[i])) {
                quiet = true; // an extra field sits in between
            }
            if let HostKind::Unknown(why) = &f.ty.kind {
                let d = Diagnostic::error(
                    "layout-type",
                    format!("cannot lay out `{}.{}`: {why}", host.name, f.name),
                )
                .with_help("use `f32`, `i32`, `u32`, glam's vectors and matrices, arrays of them, or a struct of this file");
                let mty = self.member_ty(m);
                let d = self.on_pair(
                    d,
                    f,
                    format!("`{}`", f.ty.name),
                    m,
                    format!("`{mty} {}`", m.name),
                );
                self.push(d, self.member_range(m));
                blind = true;
                continue;
            }
            if !blind {
                let d = f.offset as i64 - m.offset as i64;
                if d != shift {
                    if !quiet {
                        let p = prev.map(|(ph, pm)| (&host.fields[ph], &members[pm]));
                        self.offset(host, f, m, p, d - shift, &place);
                    }
                    shift = d;
                }
            }
            let before = self.diags.len();
            self.field(host, f, m, &place);
            quiet = self.diags.len() > before;
            prev = Some((hi, mi));
        }
        for &hi in &cand {
            if !taken[hi] {
                self.extra(host, &host.fields[hi], &members, &pair, sty, top, &place);
            }
        }
        // The total size only when nothing else was found: a shifted or missing field
        // changes it too, and its fix-it comes first.
        let shader_size = self.size(sty);
        if self.diags.len() == first && !blind && !elem && !runtime_tail && host.size != shader_size
        {
            self.total_size(host, sty, top, shader_size, &place);
        }
    }

    /// `layout-offset` where the shift between the two sides changes (`local`: by how many
    /// bytes, Rust minus shader), with a fix-it by the cause.
    fn offset(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        m: &Member,
        prev: Option<(&HostField, &Member)>,
        local: i64,
        place: &str,
    ) {
        let rule = self.rule();
        let mty = self.member_ty(m);
        let help = if local < 0 {
            self.help_add_padding(host, f, m, prev, (-local) as u32)
        } else {
            self.help_remove_bytes(host, f, m, prev, local as u32)
        };
        let d = Diagnostic::error(
            "layout-offset",
            format!(
                "`{}.{}` is at offset {} in Rust, but {place} has `{}` at {}",
                host.name, f.name, f.offset, m.name, m.offset
            ),
        )
        .with_help(help);
        let d = self.on_pair(
            d,
            f,
            format!("offset {} (`{}`)", f.offset, f.ty.name),
            m,
            format!("{rule} offset {} (`{mty}`)", m.offset),
        );
        self.push(d, self.member_range(m));
    }

    /// The help (and fix-it) for a Rust field `k` bytes before its member: padding after a
    /// 12-byte `vec3` before it, or before the field.
    fn help_add_padding(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        m: &Member,
        prev: Option<(&HostField, &Member)>,
        k: u32,
    ) -> String {
        let rule = self.rule();
        let mty = self.member_ty(m);
        let align = self.align(m.ty);
        let vec3_before = prev.filter(|(pf, pm)| {
            pf.ty.size == 12
                && matches!(pf.ty.kind, HostKind::Vector { len: 3, .. })
                && matches!(
                    self.module().types[pm.ty].inner,
                    T::Vector {
                        size: naga::VectorSize::Tri,
                        ..
                    }
                )
        });
        match vec3_before {
            Some((pf, _)) => {
                let pad = self.next_pad(host);
                let wide = wide3(&pf.ty.name)
                    .map(|w| format!("use `{w}`, or "))
                    .unwrap_or_default();
                self.fix = Some(Fix::Insert {
                    strukt: host.name.clone(),
                    after: Some(pf.name.clone()),
                    before: None,
                    name: pad.clone(),
                    ty: pad_type(k),
                });
                format!(
                    "`{}` ends at {} but {rule} starts `{}` at {}: {wide}add `{pad}: {}` after `{}`",
                    pf.ty.name,
                    pf.offset + pf.ty.size,
                    m.name,
                    m.offset,
                    pad_type(k),
                    pf.name
                )
            }
            None => {
                let pad = self.next_pad(host);
                let why = if m.offset.is_multiple_of(align) && !f.offset.is_multiple_of(align) {
                    format!("{rule} aligns `{mty}` to {align}")
                } else {
                    format!("{rule} places `{}` {k} bytes later", m.name)
                };
                self.fix = Some(Fix::Insert {
                    strukt: host.name.clone(),
                    after: None,
                    before: Some(f.name.clone()),
                    name: pad.clone(),
                    ty: pad_type(k),
                });
                format!("{why}: add `{pad}: {}` before `{}`", pad_type(k), f.name)
            }
        }
    }

    /// The help (and fix-it) for a Rust field `k` bytes after its member: a 16-byte vector
    /// before it where the shader packs after 12 bytes, padding to shrink or remove, an
    /// alignment Rust raises, or bytes to remove.
    fn help_remove_bytes(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        m: &Member,
        prev: Option<(&HostField, &Member)>,
        k: u32,
    ) -> String {
        let rule = self.rule();
        let mty = self.member_ty(m);
        let align = self.align(m.ty);
        let wide_before = prev.filter(|(pf, pm)| {
            narrow3(&pf.ty.name).is_some()
                && matches!(
                    self.module().types[pm.ty].inner,
                    T::Vector {
                        size: naga::VectorSize::Tri,
                        ..
                    }
                )
                && m.offset == pm.offset + 12
        });
        let pads: Vec<&HostField> = match prev {
            Some((pf, _)) => host
                .fields
                .iter()
                .filter(|x| is_pad(x) && x.offset >= pf.offset + pf.ty.size && x.offset < f.offset)
                .collect(),
            None => host
                .fields
                .iter()
                .filter(|x| is_pad(x) && x.offset < f.offset)
                .collect(),
        };
        if let Some((pf, pm)) = wide_before {
            self.fix = Some(Fix::Retype {
                strukt: host.name.clone(),
                field: pf.name.clone(),
                ty: narrow3(&pf.ty.name).unwrap_or("Vec3").into(),
            });
            format!(
                "`{}` is {} bytes, but {rule} packs `{}` right after the 12 bytes of `{}`: use `{}` for `{}`",
                pf.ty.name,
                pf.ty.size,
                m.name,
                pm.name,
                narrow3(&pf.ty.name).unwrap_or("Vec3"),
                pf.name
            )
        } else if !pads.is_empty() {
            if let [one] = pads.as_slice() {
                self.fix = Some(if one.ty.size > k && one.ty.size.is_multiple_of(4) {
                    Fix::Retype {
                        strukt: host.name.clone(),
                        field: one.name.clone(),
                        ty: pad_type(one.ty.size - k),
                    }
                } else {
                    Fix::Remove {
                        strukt: host.name.clone(),
                        field: one.name.clone(),
                    }
                });
            }
            let names: Vec<String> = pads.iter().map(|p| format!("`{}`", p.name)).collect();
            format!(
                "{k} bytes too many before `{}`: shrink or remove {}",
                f.name,
                names.join(", ")
            )
        } else if f.ty.align > align {
            format!(
                "`{}` is aligned to {} in Rust, but {rule} aligns `{mty}` to {align}: use a less aligned type (an array such as `[f32; N]`)",
                f.ty.name, f.ty.align
            )
        } else {
            // Not a fix-it by itself: `verify_fixes` offers the reordered or rewritten
            // struct instead.
            format!("remove {k} bytes before `{}`", f.name)
        }
    }

    fn type_mismatch(&mut self, host: &HostStruct, f: &HostField, m: &Member, place: &str) {
        let mty = self.member_ty(m);
        let suggest = self.suggest(m.ty, m.written.as_deref());
        let d = Diagnostic::error(
            "layout-type",
            format!(
                "`{}.{}` is `{}` in Rust, but `{}` is `{mty}` in {place}",
                host.name, f.name, f.ty.name, m.name
            ),
        )
        .with_help(format!("use `{suggest}`"));
        self.fix = Some(Fix::Retype {
            strukt: host.name.clone(),
            field: f.name.clone(),
            ty: suggest,
        });
        let d = self.on_pair(d, f, format!("`{}`", f.ty.name), m, format!("`{mty}`"));
        self.push(d, self.member_range(m));
    }

    fn layout_size(
        &mut self,
        strukt: &str,
        f: &HostField,
        m: &Member,
        message: String,
        help: String,
    ) {
        let mty = self.member_ty(m);
        let d = Diagnostic::error("layout-size", message).with_help(help);
        self.fix = Some(Fix::Retype {
            strukt: strukt.into(),
            field: f.name.clone(),
            ty: self.suggest(m.ty, None),
        });
        let d = self.on_pair(
            d,
            f,
            format!("`{}`, {} bytes", f.ty.name, f.ty.size),
            m,
            format!("`{mty}`, {} bytes", self.size(m.ty)),
        );
        self.push(d, self.member_range(m));
    }

    /// Compares a paired field and member by the kinds of their types (nested structs and
    /// array elements are compared in turn).
    fn field(&mut self, host: &HostStruct, f: &HostField, m: &Member, place: &str) {
        let inner = self.module().types[m.ty].inner.clone();
        let written_bool = m.written.is_some();
        match (&f.ty.kind, &inner) {
            (HostKind::Scalar(Scalar::Bool), _)
            | (
                HostKind::Vector {
                    scalar: Scalar::Bool,
                    ..
                },
                _,
            ) => self.bool_field(host, f, m),
            (HostKind::Scalar(h), T::Scalar(s)) => {
                if !scalar_fits(*h, *s, written_bool) {
                    self.type_mismatch(host, f, m, place);
                }
            }
            (HostKind::Vector { scalar, len }, T::Vector { size, scalar: s }) => {
                if !scalar_fits(*scalar, *s, written_bool) || (*len as u32) < *size as u32 {
                    self.type_mismatch(host, f, m, place);
                }
            }
            (HostKind::Array { elem, len }, T::Vector { size, scalar: s }) => {
                let fits =
                    matches!(elem.kind, HostKind::Scalar(h) if scalar_fits(h, *s, written_bool));
                if !fits || *len < *size as u32 {
                    self.type_mismatch(host, f, m, place);
                }
            }
            (
                HostKind::Matrix {
                    columns,
                    rows,
                    column_stride,
                    ..
                },
                T::Matrix {
                    columns: sc,
                    rows: sr,
                    ..
                },
            ) => {
                let host_shape = (*columns as u32, *rows as u32, *column_stride);
                self.matrix_field(host, f, m, place, host_shape, (*sc as u32, *sr as u32));
            }
            (HostKind::Array { elem, len }, T::Matrix { columns, rows, .. }) => {
                let shape = (*columns as u32, *rows as u32);
                self.column_array_field(host, f, m, place, (elem, *len), shape);
            }
            (HostKind::Array { elem, len }, T::Array { base, size, stride }) => {
                self.array_field(host, f, m, place, (elem, *len), (*base, *size, *stride));
            }
            (HostKind::Struct(hs), T::Struct { .. }) => {
                let outer = self.base;
                self.base = outer + m.offset;
                self.compare_struct(hs, m.ty, false, false);
                self.base = outer;
            }
            _ => self.type_mismatch(host, f, m, place),
        }
    }

    /// `layout-type` for a Rust `bool` (or vector of them): 1 byte, where the shader reads 4.
    fn bool_field(&mut self, host: &HostStruct, f: &HostField, m: &Member) {
        let written_bool = m.written.is_some();
        let rule = self.rule();
        let mty = self.member_ty(m);
        let stored = if written_bool && mty.starts_with("bvec") {
            format!("a GLSL `{mty}` uniform is stored as a `uvec{}`", &mty[4..])
        } else if written_bool {
            "a GLSL `bool` uniform is stored as a 4-byte `uint`".to_string()
        } else if self.block.rule == Rule::Wgsl {
            "the shader reads a 4-byte `u32` (WGSL has no host-shareable `bool`)".into()
        } else {
            format!("{rule} reads 4 bytes per component")
        };
        let d = Diagnostic::error(
            "layout-type",
            format!(
                "`{}.{}` is `{}`, which has no host layout in {rule}: Rust's `bool` is 1 byte, and {stored}",
                host.name, f.name, f.ty.name
            ),
        )
        .with_help(format!(
            "use `{}` (0 or 1)",
            self.suggest(m.ty, m.written.as_deref())
        ));
        self.fix = Some(Fix::Retype {
            strukt: host.name.clone(),
            field: f.name.clone(),
            ty: self.suggest(m.ty, m.written.as_deref()),
        });
        let d = self.on_pair(
            d,
            f,
            format!("`{}`, {} byte(s)", f.ty.name, f.ty.size),
            m,
            format!("`{mty}`, {} bytes", self.size(m.ty)),
        );
        self.push(d, self.member_range(m));
    }

    /// A glam matrix (`host`: columns, rows, column stride) against a shader matrix
    /// (`shader`: columns, rows): the shape must agree, then the column stride.
    fn matrix_field(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        m: &Member,
        place: &str,
        (columns, rows, column_stride): (u32, u32, u32),
        (sc, sr): (u32, u32),
    ) {
        if columns != sc || rows != sr {
            self.type_mismatch(host, f, m, place);
            return;
        }
        let rule = self.rule();
        let size = self.size(m.ty);
        let stride = size / sc;
        if column_stride != stride {
            let mty = self.member_ty(m);
            let suggest = self.suggest(m.ty, None);
            self.layout_size(
                &host.name,
                f,
                m,
                format!(
                    "`{}.{}` is `{}`, {} bytes with columns {} apart, but a {rule} `{mty}` is {size} bytes with columns {stride} apart",
                    host.name, f.name, f.ty.name, f.ty.size, column_stride
                ),
                format!(
                    "`{}` is {} bytes, a {rule} `{mty}` is {size}: use `{suggest}`{}",
                    f.ty.name,
                    f.ty.size,
                    or_columns(sc, sr)
                ),
            );
        }
    }

    /// A Rust array (`array`: element, length) standing for a shader matrix (`shape`: columns,
    /// rows): an array of columns must space them as the rule does, a flat `f32` array must be
    /// as large as the padded matrix.
    fn column_array_field(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        m: &Member,
        place: &str,
        (elem, len): (&HostTy, u32),
        (sc, sr): (u32, u32),
    ) {
        let rule = self.rule();
        let size = self.size(m.ty);
        let stride = size / sc;
        let mty = self.member_ty(m);
        let suggest = self.suggest(m.ty, None);
        let column = match &elem.kind {
            HostKind::Vector {
                scalar: Scalar::F32,
                len,
            } => Some(*len as u32),
            HostKind::Array { elem: e, len } if e.kind == HostKind::Scalar(Scalar::F32) => {
                Some(*len)
            }
            _ => None,
        };
        match column {
            Some(n) if n >= sr && len == sc => {
                if elem.size != stride {
                    self.layout_size(
                        &host.name,
                        f,
                        m,
                        format!(
                            "`{}.{}` is `{}`, columns {} bytes apart, but a {rule} `{mty}` has columns {stride} apart",
                            host.name, f.name, f.ty.name, elem.size
                        ),
                        format!("use `{suggest}`{}", or_columns(sc, sr)),
                    );
                }
            }
            None if elem.kind == HostKind::Scalar(Scalar::F32) => {
                if f.ty.size != size {
                    self.layout_size(
                        &host.name,
                        f,
                        m,
                        format!(
                            "`{}.{}` is `{}`, {} bytes, but a {rule} `{mty}` is {size} bytes (each column padded to {stride})",
                            host.name, f.name, f.ty.name, f.ty.size
                        ),
                        format!(
                            "`{}` is {} bytes, a {rule} `{mty}` is {size}: use `{suggest}`{}",
                            f.ty.name,
                            f.ty.size,
                            or_columns(sc, sr)
                        ),
                    );
                }
            }
            _ => self.type_mismatch(host, f, m, place),
        }
    }

    /// A Rust array (`array`: element, length) against a shader array (`shader`: element type,
    /// size, stride): the length, then the elements, then the stride.
    fn array_field(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        m: &Member,
        place: &str,
        (elem, len): (&HostTy, u32),
        (base, size, stride): (Handle<Type>, naga::ArraySize, u32),
    ) {
        let count = match size {
            naga::ArraySize::Constant(n) => Some(n.get()),
            _ => None,
        };
        if let Some(n) = count {
            if len != n {
                let mty = self.member_ty(m);
                let suggest = self.suggest(m.ty, None);
                self.layout_size(
                    &host.name,
                    f,
                    m,
                    format!(
                        "`{}.{}` has {len} elements, but `{}` in {place} has {n} (`{mty}`)",
                        host.name, f.name, m.name
                    ),
                    format!("use `{suggest}`"),
                );
                return;
            }
        }
        let outer = self.base;
        self.base = outer + m.offset;
        let fits = self.elem_fits(elem, base);
        self.base = outer;
        if !fits {
            self.type_mismatch(host, f, m, place);
            return;
        }
        if elem.size != stride {
            self.stride(host, f, m, elem, base, stride);
        }
    }

    fn stride(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        m: &Member,
        elem: &HostTy,
        base: Handle<Type>,
        stride: u32,
    ) {
        let rule = self.rule();
        let mty = self.member_ty(m);
        let (message, help, nested) = match &elem.kind {
            HostKind::Struct(es) => {
                let align = self.align(base);
                let help = if elem.size < stride {
                    let pad = self.next_pad(es);
                    self.fix = Some(Fix::Insert {
                        strukt: es.name.clone(),
                        after: None,
                        before: None,
                        name: pad.clone(),
                        ty: pad_type(stride - elem.size),
                    });
                    format!(
                        "add `{pad}: {}` at the end of `{}` (tail padding up to {rule}'s {stride})",
                        pad_type(stride - elem.size),
                        es.name
                    )
                } else {
                    format!("make `{}` {stride} bytes", es.name)
                };
                (
                    format!(
                        "`{}` is {} bytes, so `{}.{}` has a stride of {}, but {rule} `{mty}` has a stride of {stride} (the struct rounds up to its alignment, {align})",
                        es.name, elem.size, host.name, f.name, elem.size
                    ),
                    help,
                    es.span.clone().map(|s| (s, format!("`{}` is {} bytes", es.name, elem.size))),
                )
            }
            _ => {
                let why = if self.block.rule == Rule::Std140 {
                    " (std140 rounds every array element up to 16 bytes)"
                } else {
                    ""
                };
                (
                    format!(
                        "`{}.{}` is `{}` with a stride of {}, but a {rule} `{mty}` has a stride of {stride}{why}",
                        host.name, f.name, f.ty.name, elem.size
                    ),
                    {
                        self.fix = Some(Fix::Retype {
                            strukt: host.name.clone(),
                            field: f.name.clone(),
                            ty: self.suggest(m.ty, None),
                        });
                        format!("use `{}`", self.suggest(m.ty, None))
                    },
                    None,
                )
            }
        };
        let d = Diagnostic::error("layout-size", message).with_help(help);
        let mut d = self.on_pair(
            d,
            f,
            format!("stride {}", elem.size),
            m,
            format!("{rule} stride {stride}"),
        );
        if let Some((s, msg)) = nested {
            d = d.with_label(s, msg);
        }
        self.push(d, self.member_range(m));
    }

    /// Whether a host array element can stand for a shader one (a wider vector or array of the
    /// same scalar counts: the stride check decides the rest). Struct elements are compared.
    fn elem_fits(&mut self, h: &HostTy, base: Handle<Type>) -> bool {
        let inner = self.module().types[base].inner.clone();
        match (&h.kind, &inner) {
            (HostKind::Scalar(Scalar::Bool), _) => false,
            (HostKind::Scalar(hs), T::Scalar(s)) => scalar_fits(*hs, *s, false),
            (HostKind::Vector { scalar, len }, T::Vector { size, scalar: s }) => {
                scalar_fits(*scalar, *s, false) && *len as u32 >= *size as u32
            }
            (HostKind::Vector { scalar, .. }, T::Scalar(s)) => scalar_fits(*scalar, *s, false),
            (HostKind::Array { elem, len }, T::Scalar(s)) => {
                matches!(elem.kind, HostKind::Scalar(e) if scalar_fits(e, *s, false)) && *len >= 1
            }
            (HostKind::Array { elem, len }, T::Vector { size, scalar: s }) => {
                matches!(elem.kind, HostKind::Scalar(e) if scalar_fits(e, *s, false))
                    && *len >= *size as u32
            }
            (
                HostKind::Matrix {
                    columns,
                    rows,
                    column_stride,
                    ..
                },
                T::Matrix {
                    columns: c,
                    rows: r,
                    ..
                },
            ) => {
                *columns as u32 == *c as u32
                    && *rows as u32 == *r as u32
                    && *column_stride == self.size(base) / *c as u32
            }
            (
                HostKind::Array { elem, len },
                T::Array {
                    base: b2,
                    size,
                    stride,
                },
            ) => {
                let n = match size {
                    naga::ArraySize::Constant(n) => n.get(),
                    _ => *len,
                };
                *len == n && elem.size == *stride && self.elem_fits(elem, *b2)
            }
            (HostKind::Struct(hs), T::Struct { .. }) => {
                self.compare_struct(hs, base, false, true);
                true
            }
            _ => false,
        }
    }

    fn missing(
        &mut self,
        host: &HostStruct,
        members: &[Member],
        pair: &[Option<usize>],
        mi: usize,
        place: &str,
    ) {
        let m = &members[mi];
        let mty = self.member_ty(m);
        let suggest = self.suggest(m.ty, m.written.as_deref());
        let after = (0..mi)
            .rev()
            .find_map(|i| pair[i])
            .map(|hi| &host.fields[hi]);
        let before = (mi + 1..members.len())
            .find_map(|i| pair[i])
            .map(|hi| &host.fields[hi]);
        let at = match (after, before) {
            (Some(a), _) => format!(" after `{}`", a.name),
            (None, Some(b)) => format!(" before `{}`", b.name),
            _ => String::new(),
        };
        let d = Diagnostic::error(
            "layout-missing-field",
            format!(
                "`{}` has no field for `{}`, the `{mty}` at offset {} of {place}",
                host.name, m.name, m.offset
            ),
        )
        .with_help(format!("add `{}: {suggest}`{at}", snake(&m.name)));
        self.fix = Some(Fix::Insert {
            strukt: host.name.clone(),
            after: after.map(|a| a.name.clone()),
            before: if after.is_none() {
                before.map(|b| b.name.clone())
            } else {
                None
            },
            name: snake(&m.name),
            ty: suggest.clone(),
        });
        let d = self.on_struct(
            d,
            host,
            format!("no field for `{}`", m.name),
            m.span.clone(),
            format!("`{mty} {}` at offset {}", m.name, m.offset),
        );
        self.push(d, self.member_range(m));
    }

    #[allow(clippy::too_many_arguments)]
    fn extra(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        members: &[Member],
        pair: &[Option<usize>],
        sty: Handle<Type>,
        top: bool,
        place: &str,
    ) {
        let unpaired: Vec<&str> = members
            .iter()
            .zip(pair)
            .filter(|(_, p)| p.is_none())
            .map(|(m, _)| m.name.as_str())
            .collect();
        let help = match crate::diagnostics::did_you_mean(&f.name, unpaired.iter().copied()) {
            Some(best) => format!("did you mean `{best}`?"),
            None => {
                self.fix = Some(Fix::Remove {
                    strukt: host.name.clone(),
                    field: f.name.clone(),
                });
                format!(
                    "remove it, or name it `_{}` if it is padding",
                    f.name.trim_start_matches('_')
                )
            }
        };
        let mut d = Diagnostic::error(
            "layout-extra-field",
            format!(
                "`{}.{}` (offset {}) has no counterpart in {place}",
                host.name, f.name, f.offset
            ),
        )
        .with_help(help);
        let shader = self.struct_span(sty, top);
        let label = format!("{place} has no `{}`", f.name);
        d = match (&f.span, shader) {
            (Some(h), s) => {
                d = d.with_span(h.clone(), "not in the shader");
                match s {
                    Some(s) => d.with_label(s, label),
                    None => d,
                }
            }
            (None, Some(s)) => d.with_span(s, label),
            (None, None) => d.in_file(self.unit.file),
        };
        self.push(
            d,
            Some(self.base + f.offset..self.base + f.offset + f.ty.size),
        );
    }

    fn total_size(
        &mut self,
        host: &HostStruct,
        sty: Handle<Type>,
        top: bool,
        shader_size: u32,
        place: &str,
    ) {
        let align = self.align(sty);
        let help = if host.size < shader_size {
            let pad = self.next_pad(host);
            self.fix = Some(Fix::Insert {
                strukt: host.name.clone(),
                after: None,
                before: None,
                name: pad.clone(),
                ty: pad_type(shader_size - host.size),
            });
            format!(
                "add `{pad}: {}` at the end of `{}` (the tail padding {place} has)",
                pad_type(shader_size - host.size),
                host.name
            )
        } else {
            format!(
                "`{}` is {} bytes larger: remove padding at its end, or lower its alignment ({} in Rust)",
                host.name,
                host.size - shader_size,
                host.align
            )
        };
        let d = Diagnostic::error(
            "layout-size",
            format!(
                "`{}` is {} bytes in Rust, but {place} is {shader_size} bytes (its size rounds up to its alignment, {align})",
                host.name, host.size
            ),
        )
        .with_help(help);
        let d = self.on_struct(
            d,
            host,
            format!("{} bytes", host.size),
            self.struct_span(sty, top),
            format!("{shader_size} bytes"),
        );
        self.push(
            d,
            Some(self.base + host.size.min(shader_size)..self.base + host.size.max(shader_size)),
        );
    }

    /// A Rust type with this shader type's layout under the block's rule.
    fn suggest(&self, ty: Handle<Type>, written: Option<&str>) -> String {
        use naga::ScalarKind as K;
        let boolish = written.is_some_and(|w| w.starts_with("bool") || w.starts_with("bvec"));
        match &self.module().types[ty].inner {
            T::Scalar(s) => match (s.kind, s.width) {
                (K::Float, 8) => "f64".into(),
                (K::Float, _) => "f32".into(),
                (K::Sint, _) => "i32".into(),
                _ => "u32".into(),
            },
            T::Vector { size, scalar } => {
                let n = *size as u8;
                match scalar.kind {
                    _ if boolish => format!("UVec{n}"),
                    K::Float => format!("Vec{n}"),
                    K::Sint => format!("IVec{n}"),
                    _ => format!("UVec{n}"),
                }
            }
            T::Matrix { columns, rows, .. } => match (*columns as u8, *rows as u8) {
                (2, 2) => "Mat2".into(),
                (3, 3) => "Mat3A".into(),
                (4, 4) => "Mat4".into(),
                (c, r) if r > 2 => format!("[Vec4; {c}]"),
                (c, _) => format!("[Vec2; {c}]"),
            },
            T::Array { base, size, stride } => {
                let n = match size {
                    naga::ArraySize::Constant(n) => n.get().to_string(),
                    _ => "N".into(),
                };
                let e = self.suggest(*base, None);
                let esize = super::rust::builtin(&e).map_or(self.size(*base), |t| t.size);
                match &self.module().types[*base].inner {
                    _ if esize == *stride => format!("[{e}; {n}]"),
                    T::Scalar(_) if stride % 4 == 0 => format!("[[{e}; {}]; {n}]", stride / 4),
                    T::Vector {
                        size: naga::VectorSize::Tri,
                        scalar,
                    } if *stride == 16 => match scalar.kind {
                        K::Float => format!("[Vec3A; {n}]"),
                        K::Sint => format!("[IVec4; {n}]"),
                        _ => format!("[UVec4; {n}]"),
                    },
                    _ => {
                        format!("[{e}; {n}]` with elements {stride} bytes apart (`{e}` is {esize})")
                    }
                }
            }
            T::Struct { .. } => self.module().types[ty]
                .name
                .clone()
                .unwrap_or_else(|| "a struct".into()),
            _ => self.ty_name(ty),
        }
    }
}

/// `[Vec4; 3]`, `Vec3A`, `f32` or a struct of `known`, laid out as `#[repr(C)]` lays it out.
fn parse_ty(text: &str, known: &HashMap<String, HostStruct>) -> Option<HostTy> {
    fn go(t: &syn::Type, known: &HashMap<String, HostStruct>) -> Option<HostTy> {
        match t {
            syn::Type::Array(a) => {
                let elem = go(&a.elem, known)?;
                let syn::Expr::Lit(syn::ExprLit {
                    lit: syn::Lit::Int(n),
                    ..
                }) = &a.len
                else {
                    return None;
                };
                let len: u32 = n.base10_parse().ok()?;
                Some(HostTy {
                    name: format!("[{}; {len}]", elem.name),
                    size: elem.size.checked_mul(len)?,
                    align: elem.align,
                    kind: HostKind::Array {
                        elem: Box::new(elem),
                        len,
                    },
                })
            }
            syn::Type::Path(p) if p.path.segments.len() == 1 => {
                let name = p.path.segments[0].ident.to_string();
                super::rust::builtin(&name)
                    .or_else(|| known.get(&name).cloned().map(HostTy::structure))
            }
            _ => None,
        }
    }
    go(&syn::parse_str::<syn::Type>(text).ok()?, known)
}

/// Every struct inside `s` (and `s`), by name.
fn structs_of(s: &HostStruct, out: &mut HashMap<String, HostStruct>) {
    out.insert(s.name.clone(), s.clone());
    for f in &s.fields {
        let mut t = &f.ty;
        while let HostKind::Array { elem, .. } = &t.kind {
            t = elem;
        }
        if let HostKind::Struct(inner) = &t.kind {
            structs_of(inner, out);
        }
    }
}

/// The fields laid out again in order, as `#[repr(C)]` does (a forced alignment is kept).
fn relayout(s: &mut HostStruct) {
    let mut offset = 0u32;
    let mut align = 1u32;
    for f in &mut s.fields {
        let a = f.ty.align.max(1);
        offset = offset.div_ceil(a).saturating_mul(a);
        f.offset = offset;
        align = align.max(a);
        offset = offset.saturating_add(f.ty.size);
    }
    // `#[repr(align(N))]` raised it: keep it.
    let align = align.max(s.align);
    s.align = align;
    s.size = offset.div_ceil(align).saturating_mul(align);
}

/// `host` with `fix` applied (to the struct of its name, wherever it is nested); `None` when
/// the fix names a field that is not there or a type that cannot be laid out.
fn apply(host: &HostStruct, fix: &Fix, known: &HashMap<String, HostStruct>) -> Option<HostStruct> {
    let strukt = match fix {
        Fix::Insert { strukt, .. } | Fix::Retype { strukt, .. } | Fix::Remove { strukt, .. } => {
            strukt
        }
    };
    let mut out = host.clone();
    if &host.name == strukt {
        let at = |name: &str| out.fields.iter().position(|f| f.name == name);
        match fix {
            Fix::Insert {
                after,
                before,
                name,
                ty,
                ..
            } => {
                let i = match (after, before) {
                    (Some(a), _) => at(a)? + 1,
                    (None, Some(b)) => at(b)?,
                    (None, None) => out.fields.len(),
                };
                let ty = parse_ty(ty, known)?;
                out.fields.insert(
                    i,
                    HostField {
                        name: name.clone(),
                        offset: 0,
                        ty,
                        span: None,
                    },
                );
            }
            Fix::Retype { field, ty, .. } => {
                let i = at(field)?;
                out.fields[i].ty = parse_ty(ty, known)?;
            }
            Fix::Remove { field, .. } => {
                let i = at(field)?;
                out.fields.remove(i);
            }
        }
    } else {
        // Nested: rebuild each field whose type holds the struct.
        fn retype(t: &HostTy, fix: &Fix, known: &HashMap<String, HostStruct>) -> Option<HostTy> {
            Some(match &t.kind {
                HostKind::Struct(s) => HostTy::structure(apply(s, fix, known)?),
                HostKind::Array { elem, len } => {
                    let e = retype(elem, fix, known)?;
                    HostTy {
                        name: t.name.clone(),
                        size: e.size.checked_mul(*len)?,
                        align: e.align,
                        kind: HostKind::Array {
                            elem: Box::new(e),
                            len: *len,
                        },
                    }
                }
                _ => t.clone(),
            })
        }
        for f in &mut out.fields {
            f.ty = retype(&f.ty, fix, known)?;
        }
    }
    relayout(&mut out);
    Some(out)
}

impl Cmp<'_> {
    /// How far a host struct is from the block: 0 when the bytes agree.
    fn distance(&self, host: &HostStruct) -> usize {
        match self.bytes(host) {
            Verdict::Agree { .. } => 0,
            Verdict::Disagree(v) => v.len(),
            Verdict::Unknown => usize::MAX,
        }
    }

    /// Lays every proposed fix-it out again: all of them together must make the bytes agree;
    /// otherwise each is kept only if it brings the struct closer, the others lose their
    /// help, and the struct written as the shader lays it out is offered (itself laid out
    /// and compared first).
    fn verify_fixes(&mut self, host: &HostStruct) {
        // Packed or derived layouts are not `#[repr(C)]`'s: their edits cannot be laid out here.
        let mut same = host.clone();
        relayout(&mut same);
        if matches!(host.repr, Repr::Derived(_)) || same != *host {
            return;
        }
        let mut known = HashMap::new();
        structs_of(host, &mut known);
        let proposed: Vec<(usize, Fix)> = self
            .fixes
            .iter()
            .enumerate()
            .filter_map(|(i, f)| f.clone().map(|f| (i, f)))
            .collect();
        let together = proposed
            .iter()
            .try_fold(host.clone(), |h, (_, f)| apply(&h, f, &known));
        if together.is_some_and(|h| self.distance(&h) == 0) && !proposed.is_empty() {
            self.other_side(host, proposed.len());
            return;
        }
        let mut cur = host.clone();
        let mut dist = self.distance(host);
        let mut dropped = false;
        for (i, f) in &proposed {
            let next = apply(&cur, f, &known).map(|n| (self.distance(&n), n));
            match next {
                Some((d, n)) if d < dist => {
                    dist = d;
                    cur = n;
                }
                _ => {
                    self.diags[*i].help = None;
                    dropped = true;
                }
            }
        }
        // A finding whose help is advice, not an edit ("remove 16 bytes before ..."), where
        // the edits do not suffice: the rewritten struct says it better.
        if dist > 0 {
            for (i, d) in self.diags.iter_mut().enumerate() {
                if self.fixes[i].is_none()
                    && d.help.as_deref().is_some_and(|h| h.starts_with("remove "))
                {
                    d.help = None;
                    dropped = true;
                }
            }
        }
        if dist == 0 && !dropped {
            self.other_side(host, proposed.len());
            return;
        }
        if let Some((text, changed)) = self.rewritten(host, &known) {
            let help = if dist == 0 {
                format!("or write it as the shader lays it out: `{text}`")
            } else {
                format!("write it as the shader lays it out: `{text}`")
            };
            let at = self
                .diags
                .iter()
                .position(|d| d.code != "layout-repr" && d.help.is_none())
                .or_else(|| self.diags.iter().position(|d| d.code != "layout-repr"));
            if let Some(d) = at.map(|i| &mut self.diags[i]) {
                d.help = Some(match d.help.take() {
                    Some(h) => format!("{h}; {help}"),
                    None => help,
                });
            }
            self.other_side(host, changed);
        }
    }

    /// Adds the fix on the shader's side, where there is one, to the first finding's help, and
    /// says which side changes less (`rust_lines`: the lines the Rust fix changes).
    fn other_side(&mut self, host: &HostStruct, rust_lines: usize) {
        let Some((shader, lines)) = self.shader_side(host) else {
            return;
        };
        let which = match lines.cmp(&rust_lines) {
            std::cmp::Ordering::Less => "the smaller change",
            std::cmp::Ordering::Greater => "a larger change",
            std::cmp::Ordering::Equal => "as large a change",
        };
        let help = format!(
            "or change the shader to the host's layout ({which}: {lines} line(s) against {rust_lines} in Rust): `{shader}`"
        );
        if let Some(d) = self.diags.iter_mut().find(|d| d.code != "layout-repr") {
            d.help = Some(match d.help.take() {
                Some(h) => format!("{h}; {help}"),
                None => help,
            });
        }
    }

    /// The host struct written member by member as the block lays it out (each member's
    /// Rust type, explicit padding where the shader skips bytes), if it lays out to the
    /// block's bytes; with the number of lines it changes against `host`.
    fn rewritten(
        &self,
        host: &HostStruct,
        known: &HashMap<String, HostStruct>,
    ) -> Option<(String, usize)> {
        let members = self.members(self.block.ty, true);
        let mut fields = Vec::new();
        let mut offset = 0u32;
        let mut pads = 0;
        let mut pad = |fields: &mut Vec<HostField>, k: u32| {
            fields.push(HostField {
                name: format!("_pad{pads}"),
                offset: 0,
                ty: parse_ty(&pad_type(k), known).unwrap_or_else(|| HostTy {
                    name: pad_type(k),
                    size: k,
                    align: 1,
                    kind: HostKind::Unknown(String::new()),
                }),
                span: None,
            });
            pads += 1;
        };
        for m in members.iter().filter(|m| !bytes::pad_name(&m.name)) {
            let ty = parse_ty(&self.suggest(m.ty, m.written.as_deref()), known)?;
            if m.offset > offset {
                pad(&mut fields, m.offset - offset);
            }
            let name = host
                .fields
                .iter()
                .find(|f| norm(&f.name) == norm(&m.name))
                .map_or_else(|| snake(&m.name), |f| f.name.clone());
            offset = m.offset + ty.size;
            fields.push(HostField {
                name,
                offset: m.offset,
                ty,
                span: None,
            });
        }
        let size = self.size(self.block.ty);
        let mut out = HostStruct {
            name: host.name.clone(),
            size: 0,
            align: 1,
            repr: Repr::C,
            fields,
            span: None,
            derives: Vec::new(),
        };
        relayout(&mut out);
        if out.size < size {
            let end = out.fields.last().map_or(0, |f| f.offset + f.ty.size);
            pad(&mut out.fields, size - end);
            relayout(&mut out);
        }
        if self.distance(&out) != 0 {
            return None;
        }
        let line = |f: &HostField| format!("{}: {}", f.name, f.ty.name);
        let body: Vec<String> = out.fields.iter().map(line).collect();
        // The lines it changes: fields not as they were at their place, and those added or gone.
        let same = body
            .iter()
            .zip(host.fields.iter().map(line))
            .filter(|(n, o)| **n == *o)
            .count();
        let changed = body.len().max(host.fields.len()) - same;
        Some((
            format!("#[repr(C)] struct {} {{ {} }}", host.name, body.join(", ")),
            changed,
        ))
    }
}

impl Cmp<'_> {
    /// The block's members in the Rust struct's order with `f32` padding where Rust leaves a
    /// gap, if that lays out to the Rust struct's bytes: the fix on the shader's side. With
    /// the number of lines it changes.
    fn shader_side(&self, host: &HostStruct) -> Option<(String, usize)> {
        if self.block.element.is_some() {
            return None;
        }
        let members: Vec<Member> = self
            .members(self.block.ty, true)
            .into_iter()
            .filter(|m| !bytes::pad_name(&m.name))
            .collect();
        let fields: Vec<&HostField> = host.fields.iter().filter(|f| !is_pad(f)).collect();
        if fields.len() != members.len() {
            return None;
        }
        let glsl = self.unit.language == Language::Glsl;
        let mut lines = Vec::new();
        let mut changed = 0;
        let mut cur = 0u32;
        let mut pads = 0;
        let mut align = 1u32;
        let boolish = |_: &str| false;
        let mut side = bytes::ShaderSide {
            module: self.module(),
            leaves: Vec::new(),
            boolish: &boolish,
        };
        for (i, f) in fields.iter().enumerate() {
            let mi = members
                .iter()
                .position(|m| norm(&m.name) == norm(&f.name))?;
            let m = &members[mi];
            let a = self.align(m.ty).max(1);
            align = align.max(a);
            if f.offset < cur || !f.offset.is_multiple_of(a) || !(f.offset - cur).is_multiple_of(4)
            {
                return None;
            }
            for _ in 0..(f.offset - cur) / 4 {
                lines.push(self.member_line(&format!("_pad{pads}"), "f32", glsl));
                pads += 1;
                changed += 1;
            }
            if mi != i {
                changed += 1;
            }
            lines.push(self.member_line(&m.name, &self.member_ty(m), glsl));
            if !side.flatten(
                m.ty,
                f.offset,
                &m.name,
                (self.block.ty, mi),
                false,
                None,
                &norm(&m.name),
            ) {
                return None;
            }
            cur = f.offset + self.size(m.ty);
        }
        if changed == 0 {
            return None;
        }
        let mut hl = Vec::new();
        bytes::struct_leaves(host, 0, "", false, &mut hl).ok()?;
        let size = cur.div_ceil(align) * align;
        if !matches!(
            bytes::verdict(&side.leaves, &hl, host.size, size, &[]),
            Verdict::Agree { .. }
        ) {
            return None;
        }
        let body = lines.join(" ");
        let text = if self.block.default_block {
            body
        } else if glsl {
            format!(
                "{} {} {{ {body} }};",
                if self.block.storage {
                    "buffer"
                } else {
                    "uniform"
                },
                self.block.type_name
            )
        } else {
            format!("struct {} {{ {body} }}", self.block.type_name)
        };
        Some((text, changed))
    }

    fn member_line(&self, name: &str, ty: &str, glsl: bool) -> String {
        match (glsl, self.block.default_block) {
            (true, true) => format!("uniform {} {name};", glsl_ty(ty)),
            (true, false) => format!("{} {name};", glsl_ty(ty)),
            (false, _) => format!("{name}: {ty},"),
        }
    }
}

/// `f32` as GLSL writes it (the other names are GLSL's already in a GLSL program).
fn glsl_ty(ty: &str) -> &str {
    if ty == "f32" {
        "float"
    } else {
        ty
    }
}
