//! Field by field: whether a paired field's type stores its member's.
//!
//! In: a host field and the shader member paired with it. Out: `layout-type` (a type that
//! does not store the member's, a Rust `bool`) and `layout-size` (a matrix's column stride, an
//! array's length or stride), with fix-its; nested structs and struct elements are compared as
//! structs. Rules: a wider host vector or array of the same scalar stands for a narrower
//! shader vector where the bytes line up; an array of columns or a flat `f32` array for a
//! matrix when spaced as the rule pads it; the offsets and strides decide the rest.

use naga::{Handle, Type, TypeInner as T};

use super::super::{HostField, HostKind, HostStruct, HostTy, Scalar};
use super::words::{or_columns, pad_type, scalar_fits};
use super::{Cmp, Fix, Member};
use crate::diagnostics::Diagnostic;
use crate::reflect::Rule;

impl Cmp<'_> {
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
    pub(super) fn field(&mut self, host: &HostStruct, f: &HostField, m: &Member, place: &str) {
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
}
