//! The words of the layout findings: Rust types, padding fields and names for the fix-its.
//!
//! In: shader types and names, host fields. Out: the Rust type with a shader type's layout
//! under the block's rule ([`Cmp::suggest`]), padding types (`f32`, `[f32; 3]`, `[u8; 3]`), the
//! snake_case name of a member, the 16- and 12-byte forms of `vec3` stand-ins, and whether a
//! host scalar stores a shader one. Rules: glam types where one has the layout (`Vec3A` for a
//! `vec3` in a 16-byte slot, `Mat3A` for a `mat3`), arrays of columns where none has; a GL
//! `bool` uniform is a 4-byte integer (`u32`, or an `i32` as glUniform1i sets it); a field
//! named `_...` or `pad...` is padding.

use naga::{Handle, Type, TypeInner as T};

use super::super::bytes;
use super::super::{HostField, Scalar};
use super::Cmp;

pub(super) fn is_pad(f: &HostField) -> bool {
    bytes::host_pad_name(&f.name)
}

/// `f32`, `u32`, ... for a shader scalar.
pub(super) fn scalar_word(kind: naga::ScalarKind, width: u32) -> String {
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
pub(super) fn pad_type(k: u32) -> String {
    match k {
        4 => "f32".into(),
        k if k % 4 == 0 => format!("[f32; {}]", k / 4),
        k => format!("[u8; {k}]"),
    }
}

/// `normalMatrix` -> `normal_matrix`, `Ka` -> `ka`, `MVP` -> `mvp`.
pub(super) fn snake(name: &str) -> String {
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

pub(super) fn scalar_fits(h: Scalar, s: naga::Scalar, written_bool: bool) -> bool {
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
pub(super) fn or_columns(columns: u32, rows: u32) -> String {
    match rows {
        3 | 4 => format!(" or `[Vec4; {columns}]`"),
        _ => String::new(),
    }
}

/// The 16-byte form of a 12-byte vector, for the fix-its.
pub(super) fn wide3(name: &str) -> Option<&'static str> {
    match name {
        "Vec3" => Some("Vec3A"),
        "IVec3" => Some("IVec4"),
        "UVec3" => Some("UVec4"),
        "[f32; 3]" => Some("[f32; 4]"),
        _ => None,
    }
}

/// The 12-byte form of a 16-byte vector standing for a `vec3`.
pub(super) fn narrow3(name: &str) -> Option<&'static str> {
    match name {
        "Vec3A" | "Vec4" => Some("Vec3"),
        "IVec4" => Some("IVec3"),
        "UVec4" => Some("UVec3"),
        "[f32; 4]" => Some("[f32; 3]"),
        _ => None,
    }
}

impl Cmp<'_> {
    /// A Rust type with this shader type's layout under the block's rule.
    pub(super) fn suggest(&self, ty: Handle<Type>, written: Option<&str>) -> String {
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
                let esize = super::super::rust::builtin(&e).map_or(self.size(*base), |t| t.size);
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
