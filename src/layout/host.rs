//! Host layouts measured by the compiler, for tests in the user's own crate.
//!
//! In: a struct and its field names, through [`host_layout!`](crate::host_layout). Out: a
//! [`HostStruct`] whose offsets come from `core::mem::offset_of!` and whose sizes come from
//! `size_of`, so it is exact for the build that runs the test (whatever the repr, glam features
//! or target). Each field's type is captured through [`HostType`], implemented for `f32 f64 i32
//! u32 bool`, arrays of those, and glam 0.30's vectors and matrices; a struct used as a field
//! type implements it with [`impl_host_type!`](crate::impl_host_type).

use std::mem::{align_of, size_of};

use super::{HostField, HostKind, HostStruct, HostTy, Repr, Scalar};

/// A type a host can put in a uniform buffer, described for the layout check.
pub trait HostType {
    fn host_type() -> HostTy;
}

fn sized<T>(name: &str, kind: HostKind) -> HostTy {
    HostTy {
        name: name.into(),
        size: size_of::<T>() as u32,
        align: align_of::<T>() as u32,
        kind,
    }
}

macro_rules! scalars {
    ($($t:ty => $s:ident),*) => {$(
        impl HostType for $t {
            fn host_type() -> HostTy {
                sized::<$t>(stringify!($t), HostKind::Scalar(Scalar::$s))
            }
        }
    )*};
}
scalars!(f32 => F32, f64 => F64, i32 => I32, u32 => U32, bool => Bool);

macro_rules! vectors {
    ($($t:ident => $s:ident, $n:expr),*) => {$(
        impl HostType for glam::$t {
            fn host_type() -> HostTy {
                sized::<glam::$t>(stringify!($t), HostKind::Vector { scalar: Scalar::$s, len: $n })
            }
        }
    )*};
}
vectors!(
    Vec2 => F32, 2, Vec3 => F32, 3, Vec3A => F32, 3, Vec4 => F32, 4,
    IVec2 => I32, 2, IVec3 => I32, 3, IVec4 => I32, 4,
    UVec2 => U32, 2, UVec3 => U32, 3, UVec4 => U32, 4
);

macro_rules! matrices {
    ($($t:ident => $n:expr, $col:ty),*) => {$(
        impl HostType for glam::$t {
            fn host_type() -> HostTy {
                sized::<glam::$t>(stringify!($t), HostKind::Matrix {
                    scalar: Scalar::F32,
                    columns: $n,
                    rows: $n,
                    column_stride: size_of::<$col>() as u32,
                })
            }
        }
    )*};
}
matrices!(Mat2 => 2, glam::Vec2, Mat3 => 3, glam::Vec3, Mat3A => 3, glam::Vec3A, Mat4 => 4, glam::Vec4);

impl<T: HostType, const N: usize> HostType for [T; N] {
    fn host_type() -> HostTy {
        let elem = T::host_type();
        HostTy {
            name: format!("[{}; {N}]", elem.name),
            size: size_of::<[T; N]>() as u32,
            align: align_of::<[T; N]>() as u32,
            kind: HostKind::Array {
                elem: Box::new(elem),
                len: N as u32,
            },
        }
    }
}

/// One field of a [`host_layout!`](crate::host_layout); `get` only carries the field's type.
#[doc(hidden)]
pub fn __field<S, T: HostType>(name: &str, offset: usize, _get: fn(&S) -> &T) -> HostField {
    HostField {
        name: name.into(),
        offset: offset as u32,
        ty: T::host_type(),
        span: None,
    }
}

#[doc(hidden)]
pub fn __struct<S>(path: &str, fields: Vec<HostField>) -> HostStruct {
    // `stringify!` of a path may hold spaces (`a :: B`); keep the last segment.
    let name = path.rsplit("::").next().unwrap_or(path).trim().to_string();
    HostStruct {
        name,
        size: size_of::<S>() as u32,
        align: align_of::<S>() as u32,
        repr: Repr::Compiled,
        derives: Vec::new(),
        fields,
        span: None,
    }
}

/// The layout of a struct as the compiler made it: `host_layout!(Material { ka, kd, ks, ns })`
/// lists the fields (all of them, in declaration order) and gives a
/// [`HostStruct`](crate::layout::HostStruct) for [`layout::check`](crate::layout::check).
/// Every field's type must implement [`HostType`](crate::layout::HostType).
#[macro_export]
macro_rules! host_layout {
    ($t:ty { $($field:ident),* $(,)? }) => {
        $crate::layout::host::__struct::<$t>(
            stringify!($t),
            vec![$(
                $crate::layout::host::__field::<$t, _>(
                    stringify!($field),
                    ::core::mem::offset_of!($t, $field),
                    |s: &$t| &s.$field,
                )
            ),*],
        )
    };
}

/// Implements [`HostType`](crate::layout::HostType) for a struct used as a field type (an array
/// of lights, a nested material): `impl_host_type!(Light { position, intensity });`.
#[macro_export]
macro_rules! impl_host_type {
    ($t:ty { $($field:ident),* $(,)? }) => {
        impl $crate::layout::HostType for $t {
            fn host_type() -> $crate::layout::HostTy {
                $crate::layout::HostTy::structure($crate::host_layout!($t { $($field),* }))
            }
        }
    };
}
