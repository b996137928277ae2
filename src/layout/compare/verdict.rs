//! The byte view of a pair, and what the comparison does with its verdict.
//!
//! In: the block's scalars, flattened once per comparison ([`bytes::ShaderSide`]), and a host
//! struct's. Out: the [`Verdict`] ([`Cmp::bytes`]), the findings it alone gives (`layout-repr`
//! and `layout-tail` when the bytes agree, the first differing byte as a note or a finding),
//! and the field-by-field findings filtered to those over bytes that differ. Rules: a
//! runtime-sized tail is left to the host's array; an element of an array of structs must be
//! as long as the stride; a Rust field named as a member of the same struct but at another
//! offset disagrees even where the scalars line up.

use std::collections::HashMap;

use naga::{Handle, Type, TypeInner as T};

use super::super::bytes::{self, Mismatch, Verdict};
use super::super::{norm, HostKind, HostStruct};
use super::words::{is_pad, scalar_word};
use super::{Cmp, Member};
use crate::diagnostics::Diagnostic;

impl Cmp<'_> {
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
    pub(super) fn bytes(&self, host: &HostStruct) -> Verdict {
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
    pub(super) fn repr_all(&mut self, host: &HostStruct, sty: Handle<Type>) {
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
    pub(super) fn tail_note(&mut self, host: &HostStruct, tail: u32) {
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
    pub(super) fn keep_disagreeing(&mut self, found: &[Mismatch]) {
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
    pub(super) fn first_byte(&mut self, host: &HostStruct, found: &[Mismatch]) {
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
}
