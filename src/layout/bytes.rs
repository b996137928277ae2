//! The byte view of a pair: both sides flattened to the scalars they store, at their offsets.
//!
//! In: a host type (laid out by [`super::rust`] or the compiler) and a shader struct (laid out by
//! naga). Out: a [`Verdict`]. Rules (issue 18's "compare bytes, not spellings"):
//! - The two agree where every scalar the shader reads has a Rust scalar of the same type at the
//!   same offset, whatever the grouping on either side (arrays, nested structs, newtypes,
//!   vectors, matrices as arrays of columns).
//! - Padding is padding on both sides: shader members named `_pad*`, `_padding*`, `pad*`,
//!   `padding*` are not read, and Rust fields over bytes no shader scalar covers are never
//!   reported, whatever their names (`globals_dummy: [f32; 3]` as tail padding).
//! - The host must cover the shader's size (a uniform binding smaller than the block is a
//!   validation error); bytes past the shader's end are trailing padding (a note: structs padded
//!   to 256 bytes for dynamic offsets) when every field there is padding by name, an extra field
//!   otherwise.
//! - A runtime-sized tail array is left out (the host struct describes the fixed part).
//! - A side with more than [`MAX_LEAVES`] scalars, or a host type shadecheck cannot lay out, has
//!   no byte view ([`Verdict::Unknown`]): the field-by-field comparison stands alone.

use naga::{Handle, Type, TypeInner as T};

use super::{HostKind, HostStruct, HostTy, Scalar};

/// Scalars flattened per side, at most (a 4096-element array of vec4 is 16,384).
pub(crate) const MAX_LEAVES: usize = 1 << 16;

/// One scalar the shader reads.
#[derive(Debug, Clone)]
pub(super) struct ShaderLeaf {
    pub offset: u32,
    pub size: u32,
    pub kind: naga::ScalarKind,
    /// Member path for messages: `light.color.y`, `lights[2].pos.x`.
    pub path: String,
    /// The innermost struct and member index, for the member's span.
    pub owner: (Handle<Type>, usize),
    /// A GL `bool` uniform, stored as a `uint` (an `i32` host field holds it as well).
    pub boolish: bool,
    /// A matrix cell, or an element of an array of vectors or scalars: (column or element, row).
    pub cell: Option<(u32, u32)>,
    /// The block member it belongs to, normalized ([`super::norm`]).
    pub top: String,
}

/// One scalar the host writes.
#[derive(Debug, Clone)]
pub(super) struct HostLeaf {
    pub offset: u32,
    pub scalar: Scalar,
    pub path: String,
    /// The innermost named field's span.
    pub span: Option<crate::diagnostics::Span>,
    /// The field is padding by its name.
    pub pad: bool,
    /// A matrix cell, or an element of an array of columns (`[Vec4; 3]`): (column, row).
    pub cell: Option<(u32, u32)>,
    /// The top-level field it belongs to, normalized ([`super::norm`]).
    pub top: String,
}

/// Where the two sides part.
#[derive(Debug, Clone)]
pub(super) enum Mismatch {
    /// A shader scalar with no Rust scalar of its type at its offset.
    Scalar {
        shader: ShaderLeaf,
        /// The Rust scalar over its first byte, if any.
        host: Option<HostLeaf>,
    },
    /// Rust ends before the shader's size.
    Short { host_size: u32, shader_size: u32 },
    /// A Rust field (not padding by name) past the shader's end.
    Extra { host: HostLeaf, shader_size: u32 },
    /// An array element whose Rust size is not the shader's stride.
    Stride { host_size: u32, stride: u32 },
    /// A Rust field named as a shader member, at another offset.
    Named {
        field: String,
        field_offset: u32,
        member: String,
        member_offset: u32,
        member_size: u32,
        span: Option<crate::diagnostics::Span>,
    },
}

impl Mismatch {
    /// The first byte the mismatch covers, and its end.
    pub fn range(&self) -> std::ops::Range<u32> {
        match self {
            Mismatch::Scalar { shader, .. } => shader.offset..shader.offset + shader.size,
            Mismatch::Short {
                host_size,
                shader_size,
            } => *host_size..*shader_size,
            Mismatch::Extra { host, .. } => host.offset..host.offset + host.scalar.size(),
            Mismatch::Named {
                member_offset,
                member_size,
                ..
            } => *member_offset..*member_offset + (*member_size).max(1),
            Mismatch::Stride { host_size, stride } => {
                (*host_size).min(*stride)..(*host_size).max(*stride)
            }
        }
    }
}

#[derive(Debug, Clone)]
pub(super) enum Verdict {
    /// Every shader scalar is matched; `tail` is how many bytes Rust has past the shader's end
    /// (all padding by name).
    Agree { tail: u32 },
    /// The mismatches, by offset.
    Disagree(Vec<Mismatch>),
    /// No byte view (see the module doc).
    Unknown,
}

/// A shader member name that says it is padding.
pub(super) fn pad_name(name: &str) -> bool {
    let n = name.trim_start_matches('_').to_ascii_lowercase();
    n.starts_with("pad") || (name.starts_with('_') && n.is_empty())
}

/// A Rust field name that says it is padding (`_pad0`, `_padding`, `pad`, `_`, `__reserved`).
pub(super) fn host_pad_name(name: &str) -> bool {
    name.starts_with('_') || name.to_ascii_lowercase().starts_with("pad")
}

const COMPONENTS: [&str; 4] = ["x", "y", "z", "w"];

pub(super) struct ShaderSide<'a> {
    pub module: &'a naga::Module,
    pub leaves: Vec<ShaderLeaf>,
    /// GL loose uniforms written `bool`/`bvecN` (their IR type is `uint`).
    pub boolish: &'a dyn Fn(&str) -> bool,
}

impl ShaderSide<'_> {
    /// Flattens `ty` at `base`; `false` when over [`MAX_LEAVES`].
    #[allow(clippy::too_many_arguments)]
    pub fn flatten(
        &mut self,
        ty: Handle<Type>,
        base: u32,
        path: &str,
        owner: (Handle<Type>, usize),
        boolish: bool,
        elem: Option<u32>,
        top: &str,
    ) -> bool {
        if self.leaves.len() > MAX_LEAVES {
            return false;
        }
        let module = self.module;
        let push = |s: &mut Self, offset, scalar: naga::Scalar, path: String, cell| {
            s.leaves.push(ShaderLeaf {
                offset,
                size: scalar.width as u32,
                kind: scalar.kind,
                path,
                owner,
                boolish,
                cell,
                top: top.to_string(),
            });
        };
        match &module.types[ty].inner {
            T::Scalar(s) | T::Atomic(s) => {
                push(self, base, *s, path.to_string(), elem.map(|i| (i, 0)))
            }
            T::Vector { size, scalar } => {
                for (i, c) in COMPONENTS.iter().enumerate().take(*size as usize) {
                    push(
                        self,
                        base + i as u32 * scalar.width as u32,
                        *scalar,
                        format!("{path}.{c}"),
                        elem.map(|e| (e, i as u32)),
                    );
                }
            }
            T::Matrix {
                columns,
                rows,
                scalar,
            } => {
                let size = module.types[ty].inner.size(module.to_ctx());
                let stride = size / *columns as u32;
                for c in 0..*columns as u32 {
                    for (r, comp) in COMPONENTS.iter().enumerate().take(*rows as usize) {
                        push(
                            self,
                            base + c * stride + r as u32 * scalar.width as u32,
                            *scalar,
                            format!("{path}[{c}].{comp}"),
                            Some((c, r as u32)),
                        );
                    }
                }
            }
            T::Array {
                base: elem,
                size: naga::ArraySize::Constant(n),
                stride,
            } => {
                for i in 0..n.get() {
                    let p = format!("{path}[{i}]");
                    if !self.flatten(*elem, base + i * stride, &p, owner, boolish, Some(i), top) {
                        return false;
                    }
                }
            }
            // The runtime tail is the host's array, not its struct.
            T::Array { .. } => {}
            T::Struct { members, .. } => {
                for (i, m) in members.iter().enumerate() {
                    let name = m.name.clone().unwrap_or_default();
                    if pad_name(&name) {
                        continue;
                    }
                    let p = if path.is_empty() {
                        name.clone()
                    } else {
                        format!("{path}.{name}")
                    };
                    let b = boolish || (path.is_empty() && (self.boolish)(&name));
                    let t = if path.is_empty() {
                        super::norm(&name)
                    } else {
                        top.to_string()
                    };
                    if !self.flatten(m.ty, base + m.offset, &p, (ty, i), b, None, &t) {
                        return false;
                    }
                }
            }
            _ => {}
        }
        self.leaves.len() <= MAX_LEAVES
    }
}

/// Flattens a host type at `base`; `Err` for a type with no layout, or too many scalars.
pub(super) fn host_leaves(
    ty: &HostTy,
    base: u32,
    path: &str,
    span: Option<&crate::diagnostics::Span>,
    pad: bool,
    out: &mut Vec<HostLeaf>,
) -> Result<(), ()> {
    if out.len() > MAX_LEAVES {
        return Err(());
    }
    let top = super::norm(path.split(['.', '[']).next().unwrap_or(""));
    let mut push = |offset, scalar, path: String, cell| {
        out.push(HostLeaf {
            offset,
            scalar,
            path,
            span: span.cloned(),
            pad,
            cell,
            top: top.clone(),
        })
    };
    match &ty.kind {
        HostKind::Scalar(s) => push(base, *s, path.to_string(), None),
        HostKind::Vector { scalar, len } => {
            for i in 0..*len as u32 {
                let c = COMPONENTS.get(i as usize).copied().unwrap_or("?");
                push(
                    base + i * scalar.size(),
                    *scalar,
                    format!("{path}.{c}"),
                    None,
                );
            }
        }
        HostKind::Matrix {
            scalar,
            columns,
            rows,
            column_stride,
        } => {
            for c in 0..*columns as u32 {
                for r in 0..*rows as u32 {
                    let comp = COMPONENTS.get(r as usize).copied().unwrap_or("?");
                    push(
                        base + c * column_stride + r * scalar.size(),
                        *scalar,
                        format!("{path}[{c}].{comp}"),
                        Some((c, r)),
                    );
                }
            }
        }
        // An array of columns (`[Vec4; 3]`, `[[f32; 4]; 4]`): its cells are a matrix's.
        HostKind::Array { elem, len } if columns(elem).is_some() => {
            let (scalar, rows) = columns(elem).unwrap_or((Scalar::F32, 0));
            for c in 0..*len {
                for r in 0..rows {
                    let comp = COMPONENTS.get(r as usize).copied().unwrap_or("?");
                    push(
                        base + c * elem.size + r * scalar.size(),
                        scalar,
                        format!("{path}[{c}].{comp}"),
                        Some((c, r)),
                    );
                }
            }
        }
        HostKind::Array { elem, len } => {
            for i in 0..*len {
                host_leaves(
                    elem,
                    base + i * elem.size,
                    &format!("{path}[{i}]"),
                    span,
                    pad,
                    out,
                )?;
            }
        }
        HostKind::Struct(s) => struct_leaves(s, base, path, pad, out)?,
        HostKind::Unknown(_) => return Err(()),
    }
    Ok(())
}

/// A column of a matrix written as an array: a vector or an array of scalars (the scalar and
/// the number of rows).
fn columns(elem: &HostTy) -> Option<(Scalar, u32)> {
    match &elem.kind {
        HostKind::Vector { scalar, len } => Some((*scalar, *len as u32)),
        HostKind::Array { elem: e, len } => match e.kind {
            HostKind::Scalar(s) => Some((s, *len)),
            _ => None,
        },
        _ => None,
    }
}

/// [`host_leaves`] of every field of a struct.
pub(super) fn struct_leaves(
    s: &HostStruct,
    base: u32,
    path: &str,
    pad: bool,
    out: &mut Vec<HostLeaf>,
) -> Result<(), ()> {
    for f in &s.fields {
        let p = if path.is_empty() {
            f.name.clone()
        } else {
            format!("{path}.{}", f.name)
        };
        let fpad = pad || host_pad_name(&f.name);
        host_leaves(&f.ty, base + f.offset, &p, f.span.as_ref(), fpad, out)?;
    }
    Ok(())
}

/// Whether a host scalar holds a shader scalar's bytes as the shader reads them.
pub(super) fn fits(h: Scalar, kind: naga::ScalarKind, width: u32, boolish: bool) -> bool {
    use naga::ScalarKind as K;
    match (h, kind, width) {
        (Scalar::F32, K::Float, 4) | (Scalar::F64, K::Float, 8) => true,
        (Scalar::I32, K::Sint, 4) | (Scalar::U32, K::Uint, 4) => true,
        // GL sets a `bool` uniform with glUniform1i; the block holds 0 or 1 either way.
        (Scalar::I32, K::Uint, 4) => boolish,
        _ => false,
    }
}

/// Compares the two flattened sides. `shader_size` is the fixed part's size; `element` says the
/// host struct is an array element, whose size must equal the stride exactly.
pub(super) fn verdict(
    shader: &[ShaderLeaf],
    host: &[HostLeaf],
    host_size: u32,
    shader_size: u32,
    named: &[Mismatch],
) -> Verdict {
    use std::collections::BTreeMap;
    let at: BTreeMap<u32, &HostLeaf> = host.iter().map(|l| (l.offset, l)).collect();
    // The Rust scalar whose bytes hold `offset`, if any.
    let over = |offset: u32| {
        at.range(..=offset)
            .next_back()
            .filter(|(o, l)| **o + l.scalar.size() > offset)
            .map(|(_, l)| (*l).clone())
    };
    let tops: std::collections::HashSet<&str> = host.iter().map(|h| h.top.as_str()).collect();
    let mut out = named.to_vec();
    for s in shader {
        let ok = at.get(&s.offset).is_some_and(|h| {
            fits(h.scalar, s.kind, s.size, s.boolish)
                // A cell of a matrix lands in the same cell, or in a flat grouping.
                && (s.cell.is_none() || h.cell.is_none() || s.cell == h.cell)
                // A member the host names is written by that field.
                && (h.top == s.top || !tops.contains(s.top.as_str()))
        });
        if !ok {
            out.push(Mismatch::Scalar {
                shader: s.clone(),
                host: over(s.offset),
            });
        }
    }
    if host_size < shader_size {
        out.push(Mismatch::Short {
            host_size,
            shader_size,
        });
    }
    let mut extra = host
        .iter()
        .filter(|h| h.offset >= shader_size && !h.pad)
        .peekable();
    if let Some(h) = extra.peek() {
        out.push(Mismatch::Extra {
            host: (*h).clone(),
            shader_size,
        });
    }
    if out.is_empty() {
        return Verdict::Agree {
            tail: host_size.saturating_sub(shader_size),
        };
    }
    out.sort_by_key(|m| m.range().start);
    Verdict::Disagree(out)
}
