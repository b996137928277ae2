//! Helpers over naga's IR that any stage may use (as naga's `proc`): what a type is called in
//! the language the student wrote.
//!
//! In: a `naga::Module` and a type handle (and whether the stage is GLSL). Out: the type's name
//! as GLSL (`vec3`, `mat4`, `sampler2DShadow`, `float[4]`) or WGSL (`vec3<f32>`,
//! `texture_depth_2d`, `array<f32, 4>`) writes it, for diagnostics and reflection; and the one
//! statement walker ([`walk`]: every statement of a function in pre-order, nested blocks
//! included). Depends on naga only, so every stage from the dialect on can use it.

pub(crate) mod walk;

// `inspect` (under the `render` feature) is the one user of `child_blocks_mut`.
#[cfg_attr(not(feature = "render"), allow(unused_imports))]
pub(crate) use walk::{child_blocks_mut, for_each_statement};

fn scalar_prefix(s: naga::Scalar) -> &'static str {
    match (s.kind, s.width) {
        (naga::ScalarKind::Float, 8) => "d",
        (naga::ScalarKind::Sint, _) => "i",
        (naga::ScalarKind::Uint, _) => "u",
        (naga::ScalarKind::Bool, _) => "b",
        _ => "",
    }
}

fn scalar_name(s: naga::Scalar, glsl: bool) -> &'static str {
    use naga::ScalarKind as K;
    match (s.kind, s.width, glsl) {
        (K::Float, 8, true) => "double",
        (K::Float, 2, true) => "float16_t",
        (K::Float, _, true) => "float",
        (K::Sint, _, true) => "int",
        (K::Uint, _, true) => "uint",
        (K::Bool, _, _) => "bool",
        (K::Float, 8, false) => "f64",
        (K::Float, 2, false) => "f16",
        (K::Float, _, false) => "f32",
        (K::Sint, _, false) => "i32",
        (K::Uint, _, false) => "u32",
        _ => "abstract",
    }
}

pub(crate) fn vec_len(s: naga::VectorSize) -> u8 {
    s as u8
}

/// The type as GLSL (`glsl`) or WGSL writes it.
pub(crate) fn type_name(module: &naga::Module, ty: naga::Handle<naga::Type>, glsl: bool) -> String {
    use naga::TypeInner as T;
    let t = &module.types[ty];
    match &t.inner {
        T::Scalar(s) => scalar_name(*s, glsl).to_string(),
        T::Vector { size, scalar } if glsl => {
            format!("{}vec{}", scalar_prefix(*scalar), vec_len(*size))
        }
        T::Vector { size, scalar } => {
            format!("vec{}<{}>", vec_len(*size), scalar_name(*scalar, false))
        }
        T::Matrix {
            columns,
            rows,
            scalar,
        } if glsl => {
            let p = if scalar.width == 8 { "d" } else { "" };
            if columns == rows {
                format!("{p}mat{}", vec_len(*columns))
            } else {
                format!("{p}mat{}x{}", vec_len(*columns), vec_len(*rows))
            }
        }
        T::Matrix {
            columns,
            rows,
            scalar,
        } => {
            format!(
                "mat{}x{}<{}>",
                vec_len(*columns),
                vec_len(*rows),
                scalar_name(*scalar, false)
            )
        }
        T::Array { base, size, .. } => {
            let n = match size {
                naga::ArraySize::Constant(n) => n.to_string(),
                _ => String::new(),
            };
            if glsl {
                format!("{}[{n}]", type_name(module, *base, glsl))
            } else if n.is_empty() {
                format!("array<{}>", type_name(module, *base, glsl))
            } else {
                format!("array<{}, {n}>", type_name(module, *base, glsl))
            }
        }
        T::Image {
            dim,
            arrayed,
            class,
        } => image_name(*dim, *arrayed, class, glsl),
        T::Sampler { comparison } => match (glsl, comparison) {
            (true, false) => "sampler".into(),
            (true, true) => "samplerShadow".into(),
            (false, false) => "sampler".into(),
            (false, true) => "sampler_comparison".into(),
        },
        T::Struct { .. } => t.name.clone().unwrap_or_else(|| "struct".into()),
        T::Atomic(s) if glsl => format!("atomic {}", scalar_name(*s, glsl)),
        T::Atomic(s) => format!("atomic<{}>", scalar_name(*s, glsl)),
        _ => t
            .name
            .clone()
            .unwrap_or_else(|| "(a type with no GLSL or WGSL name)".into()),
    }
}

/// A texture type as GLSL (`texture2D`, `itextureCube`) or WGSL (`texture_2d<f32>`,
/// `texture_depth_2d`) writes it.
fn image_name(
    dim: naga::ImageDimension,
    arrayed: bool,
    class: &naga::ImageClass,
    glsl: bool,
) -> String {
    use naga::{ImageClass as C, ImageDimension as D};
    if glsl {
        return gl_image_name("texture", dim, arrayed, class);
    }
    let dim = match dim {
        D::D1 => "1d",
        D::D2 => "2d",
        D::D3 => "3d",
        D::Cube => "cube",
    };
    let arr = if arrayed { "_array" } else { "" };
    match class {
        C::Sampled { kind, multi } => {
            let w = match kind {
                naga::ScalarKind::Sint => "i32",
                naga::ScalarKind::Uint => "u32",
                _ => "f32",
            };
            let ms = if *multi { "multisampled_" } else { "" };
            format!("texture_{ms}{dim}{arr}<{w}>")
        }
        C::Depth { multi: true } => format!("texture_depth_multisampled_{dim}"),
        C::Depth { multi: false } => format!("texture_depth_{dim}{arr}"),
        C::Storage { format, .. } => format!(
            "texture_storage_{dim}{arr}<{}>",
            format!("{format:?}").to_lowercase()
        ),
        C::External => "texture_external".into(),
    }
}

/// A GLSL opaque type of an image: `word` is `texture` (naga's separate texture: `texture2D`,
/// a depth one `texture2D (depth)`) or `sampler` (GL's combined sampler: `sampler2D`,
/// `sampler2DShadow`, `isamplerCube`).
pub(crate) fn gl_image_name(
    word: &str,
    dim: naga::ImageDimension,
    arrayed: bool,
    class: &naga::ImageClass,
) -> String {
    use naga::{ImageClass as C, ImageDimension as D};
    let dim = match dim {
        D::D1 => "1D",
        D::D2 => "2D",
        D::D3 => "3D",
        D::Cube => "Cube",
    };
    let arr = if arrayed { "Array" } else { "" };
    let ms = |multi: bool| if multi { "MS" } else { "" };
    match class {
        C::Sampled { kind, multi } => {
            let p = match kind {
                naga::ScalarKind::Sint => "i",
                naga::ScalarKind::Uint => "u",
                _ => "",
            };
            format!("{p}{word}{dim}{}{arr}", ms(*multi))
        }
        C::Depth { multi } if word == "sampler" => format!("sampler{dim}{}{arr}Shadow", ms(*multi)),
        C::Depth { multi } => format!("{word}{dim}{}{arr} (depth)", ms(*multi)),
        C::Storage { .. } => format!("image{dim}{arr}"),
        C::External => "texture_external".into(),
    }
}
