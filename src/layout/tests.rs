use std::mem::{align_of, size_of};
use std::path::Path;

use super::bindings::binding_checks;
use super::*;
use crate::diagnostics::SourceDb;

fn read_str(text: &str) -> (SourceDb, Vec<HostStruct>) {
    let mut db = SourceDb::new();
    let id = db.add(Path::new("host.rs"), text.to_string());
    let structs = rust::read(&db, id).expect("parses");
    (db, structs)
}

#[test]
fn glam_table_matches_the_compiler() {
    macro_rules! same {
        ($($t:ident),*) => {$(
            let t = rust::builtin(stringify!($t)).unwrap();
            assert_eq!(
                (t.size as usize, t.align as usize),
                (size_of::<glam::$t>(), align_of::<glam::$t>()),
                "{}", stringify!($t)
            );
            assert_eq!(t.kind, <glam::$t as HostType>::host_type().kind, "{}", stringify!($t));
        )*};
    }
    same!(
        Vec2, Vec3, Vec3A, Vec4, IVec2, IVec3, IVec4, UVec2, UVec3, UVec4, Mat2, Mat3, Mat3A, Mat4
    );
    for (name, size) in [("f32", 4), ("u32", 4), ("i32", 4), ("f64", 8), ("bool", 1)] {
        assert_eq!(rust::builtin(name).unwrap().size, size);
    }
}

/// Declares a struct for the compiler and gives its source text to the `syn` reader: both
/// layouts must agree.
macro_rules! both {
    ($name:ident $(#[$a:meta])* { $($f:ident : $t:ty),* $(,)? }) => {{
        #[repr(C)]
        $(#[$a])*
        #[allow(dead_code)]
        struct $name { $($f: $t),* }
        let src = concat!(
            "#[repr(C)] ", $("#[", stringify!($a), "] ",)* "struct ", stringify!($name), " { ",
            $(stringify!($f), ": ", stringify!($t), ", ",)* "}"
        );
        (crate::host_layout!($name { $($f),* }), src)
    }};
}

fn same_layout(compiled: &HostStruct, src: &str) {
    let (_, structs) = read_str(&format!("use glam::*;\n{src}"));
    let read = structs.last().unwrap();
    assert_eq!(
        (read.size, read.align),
        (compiled.size, compiled.align),
        "{src}"
    );
    let offsets = |s: &HostStruct| {
        s.fields
            .iter()
            .map(|f| (f.name.clone(), f.offset, f.ty.size))
            .collect::<Vec<_>>()
    };
    assert_eq!(offsets(read), offsets(compiled), "{src}");
}

#[test]
fn syn_layout_matches_the_compiler() {
    use glam::*;
    let (c, s) = both!(A {
        a: Vec3,
        b: f32,
        c: Vec3A,
        d: Mat3,
        e: Mat4
    });
    same_layout(&c, s);
    let (c, s) = both!(B {
        a: bool,
        b: [f32; 3],
        c: Vec4,
        d: [[f32; 4]; 2],
        e: u32
    });
    same_layout(&c, s);
    let (c, s) = both!(C {
        a: UVec3,
        b: IVec4,
        c: Mat2,
        d: f64,
        e: Vec2
    });
    same_layout(&c, s);
    let (c, s) = both!(D #[repr(align(16))] { a: Vec3 });
    same_layout(&c, s);
    let (c, s) = both!(E {
        a: Mat3A,
        b: [Vec3; 3],
        c: i32
    });
    same_layout(&c, s);
}

#[test]
fn reads_aliases_consts_modules_and_spans() {
    let text = "// é: a non-ASCII comment before the struct\n\
        type Color = glam::Vec3;\n\
        const N: usize = 2;\n\
        mod gpu {\n\
            #[repr(C, packed)]\n\
            pub struct P { a: u32, b: [Color; N * 2] }\n\
        }\n\
        #[repr(C)]\n\
        struct Q { p: P, x: Window, g: Vec<f32> }\n\
        struct G<T> { t: T }\n";
    let (db, structs) = read_str(text);
    let names: Vec<&str> = structs.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["P", "Q"], "generic structs are left out");
    let p = &structs[0];
    assert_eq!((p.size, p.align), (4 + 48, 1), "packed: no padding");
    assert_eq!(p.fields[1].ty.name, "[Color; 4]");
    let b = p.fields[1].span.clone().unwrap();
    assert_eq!(&db.text(b.file)[b.range], "b");
    let q = &structs[1];
    assert!(matches!(q.fields[0].ty.kind, HostKind::Struct(_)));
    assert!(matches!(&q.fields[1].ty.kind, HostKind::Unknown(why) if why.contains("`Window`")));
    assert!(matches!(&q.fields[2].ty.kind, HostKind::Unknown(why) if why.contains("generic")));
    let name = q.span.clone().unwrap();
    assert_eq!(&db.text(name.file)[name.range], "Q");
}

#[test]
fn syntax_errors_point_into_the_file() {
    let mut db = SourceDb::new();
    let id = db.add(Path::new("host.rs"), "struct A { a: f32,, }".into());
    let d = rust::read(&db, id).unwrap_err();
    assert_eq!(d.code, "rust-syntax");
    assert_eq!(d.primary.unwrap().range, 18..19);
}

#[test]
fn canonical_types() {
    use bindings::canonical_type as c;
    for (a, b) in [
        ("vec3<f32>", "vec3"),
        ("vec3f", "vec3"),
        ("vec4<i32>", "ivec4"),
        ("mat4x4<f32>", "mat4"),
        ("mat4x4f", "mat4"),
        ("mat3", "mat3"),
        ("mat2x3", "mat2x3"),
        ("f32", "float"),
        ("array<f32, 4>", "float[4]"),
        ("float [4]", "float[4]"),
        ("sampler2D", "sampler2D"),
    ] {
        assert_eq!(c(a), b, "{a}");
    }
}

#[test]
fn map_entries_parse() {
    let m: MapEntry = "Material = default".parse().unwrap();
    assert_eq!((m.rust.as_str(), m.block.as_str()), ("Material", "default"));
    assert!("Material".parse::<MapEntry>().is_err());
    assert!("=B".parse::<MapEntry>().is_err());
}

#[test]
fn too_many_uniform_buffers_in_a_stage() {
    let mut src = String::new();
    let mut sum = Vec::new();
    for i in 0..13 {
        src.push_str(&format!(
            "@group(0) @binding({i}) var<uniform> u{i}: vec4<f32>;\n"
        ));
        sum.push(format!("u{i}"));
    }
    src.push_str(&format!(
        "@fragment fn fs_main() -> @location(0) vec4<f32> {{ return {}; }}\n",
        sum.join(" + ")
    ));
    let shaders = Shaders::from_sources(&[("many.wgsl", &src)]).unwrap();
    let profile = crate::roles::Profile::default();
    let d = binding_checks(&shaders.program, Provider::Profile(&profile));
    let over: Vec<&Diagnostic> = d.iter().filter(|d| d.code == "over-limit").collect();
    assert_eq!(over.len(), 1, "{}", shaders.render(&d));
    assert!(over[0].message.contains("13 uniform buffers, over the 12"));
}

#[test]
fn a_struct_read_whole_counts_every_member() {
    // `let m = material;` reads the whole block: no member is unused.
    let src = "struct M { a: f32, b: f32 }\n\
        @group(0) @binding(0) var<uniform> material: M;\n\
        @fragment fn fs_main() -> @location(0) vec4<f32> { let m = material; return vec4<f32>(m.a); }\n";
    let shaders = Shaders::from_sources(&[("whole.wgsl", src)]).unwrap();
    let profile = crate::roles::Profile::default();
    let d = binding_checks(&shaders.program, Provider::Profile(&profile));
    assert!(
        !d.iter().any(|d| d.code == "unused-uniform"),
        "{}",
        shaders.render(&d)
    );
}

#[test]
fn math_crates_match_the_compiler() {
    use rust::Generic::{Const, Scalar as S};
    use Scalar::{F32, F64, U32};
    fn same<T>(krate: &str, name: &str, args: &[rust::Generic]) {
        let t = rust::math_type(krate, name, args, name)
            .unwrap_or_else(|| panic!("{krate}::{name} unknown"))
            .unwrap_or_else(|e| panic!("{krate}::{name}: {e}"));
        assert_eq!(
            (t.size as usize, t.align as usize),
            (size_of::<T>(), align_of::<T>()),
            "{krate}::{name}"
        );
    }
    let f = [S(F32)];
    let d = [S(F64)];
    same::<cgmath::Vector2<f32>>("cgmath", "Vector2", &f);
    same::<cgmath::Vector3<f32>>("cgmath", "Vector3", &f);
    same::<cgmath::Vector4<f32>>("cgmath", "Vector4", &f);
    same::<cgmath::Vector3<f64>>("cgmath", "Vector3", &d);
    same::<cgmath::Point3<f32>>("cgmath", "Point3", &f);
    same::<cgmath::Matrix2<f32>>("cgmath", "Matrix2", &f);
    same::<cgmath::Matrix3<f32>>("cgmath", "Matrix3", &f);
    same::<cgmath::Matrix4<f32>>("cgmath", "Matrix4", &f);
    same::<cgmath::Matrix4<f64>>("cgmath", "Matrix4", &d);
    same::<cgmath::Quaternion<f32>>("cgmath", "Quaternion", &f);
    same::<nalgebra::Vector2<f32>>("nalgebra", "Vector2", &f);
    same::<nalgebra::Vector3<f32>>("nalgebra", "Vector3", &f);
    same::<nalgebra::Vector4<f32>>("nalgebra", "Vector4", &f);
    same::<nalgebra::Vector3<u32>>("nalgebra", "Vector3", &[S(U32)]);
    same::<nalgebra::Point3<f32>>("nalgebra", "Point3", &f);
    same::<nalgebra::Matrix3<f32>>("nalgebra", "Matrix3", &f);
    same::<nalgebra::Matrix4<f32>>("nalgebra", "Matrix4", &f);
    same::<nalgebra::Matrix4<f64>>("nalgebra", "Matrix4", &d);
    same::<nalgebra::Matrix3x4<f32>>("nalgebra", "Matrix3x4", &f);
    same::<nalgebra::SVector<f32, 3>>("nalgebra", "SVector", &[S(F32), Const(3)]);
    same::<nalgebra::SMatrix<f32, 4, 4>>("nalgebra", "SMatrix", &[S(F32), Const(4), Const(4)]);
    same::<nalgebra::Quaternion<f32>>("nalgebra", "Quaternion", &f);
    same::<nalgebra::UnitQuaternion<f32>>("nalgebra", "UnitQuaternion", &f);
    same::<mint::Vector2<f32>>("mint", "Vector2", &f);
    same::<mint::Vector3<f32>>("mint", "Vector3", &f);
    same::<mint::Vector4<f32>>("mint", "Vector4", &f);
    same::<mint::Point3<f32>>("mint", "Point3", &f);
    same::<mint::ColumnMatrix2<f32>>("mint", "ColumnMatrix2", &f);
    same::<mint::ColumnMatrix3<f32>>("mint", "ColumnMatrix3", &f);
    same::<mint::ColumnMatrix4<f32>>("mint", "ColumnMatrix4", &f);
    same::<mint::Quaternion<f32>>("mint", "Quaternion", &f);
    same::<ultraviolet::Vec2>("ultraviolet", "Vec2", &[]);
    same::<ultraviolet::Vec3>("ultraviolet", "Vec3", &[]);
    same::<ultraviolet::Vec4>("ultraviolet", "Vec4", &[]);
    same::<ultraviolet::Mat2>("ultraviolet", "Mat2", &[]);
    same::<ultraviolet::Mat3>("ultraviolet", "Mat3", &[]);
    same::<ultraviolet::Mat4>("ultraviolet", "Mat4", &[]);
    same::<ultraviolet::IVec3>("ultraviolet", "IVec3", &[]);
    same::<ultraviolet::UVec4>("ultraviolet", "UVec4", &[]);
    same::<ultraviolet::DVec3>("ultraviolet", "DVec3", &[]);
    same::<ultraviolet::DMat4>("ultraviolet", "DMat4", &[]);
    same::<nalgebra_glm::Vec3>("nalgebra_glm", "Vec3", &[]);
    same::<nalgebra_glm::Vec4>("nalgebra_glm", "Vec4", &[]);
    same::<nalgebra_glm::Mat3>("nalgebra_glm", "Mat3", &[]);
    same::<nalgebra_glm::Mat4>("nalgebra_glm", "Mat4", &[]);
    same::<nalgebra_glm::IVec2>("nalgebra_glm", "IVec2", &[]);
    same::<nalgebra_glm::DVec3>("nalgebra_glm", "DVec3", &[]);
    same::<nalgebra_glm::TVec3<u32>>("nalgebra_glm", "TVec3", &[S(U32)]);
    same::<nalgebra_glm::TMat4<f32>>("nalgebra_glm", "TMat4", &f);
    same::<glam::Quat>("glam", "Quat", &[]);
    same::<glam::DQuat>("glam", "DQuat", &[]);
    same::<glam::Affine3A>("glam", "Affine3A", &[]);
    same::<glam::DVec2>("glam", "DVec2", &[]);
    same::<glam::DVec3>("glam", "DVec3", &[]);
    same::<glam::DVec4>("glam", "DVec4", &[]);
    same::<glam::DMat2>("glam", "DMat2", &[]);
    same::<glam::DMat3>("glam", "DMat3", &[]);
    same::<glam::DMat4>("glam", "DMat4", &[]);
    // A row-major matrix is refused with a reason, not laid out as if it were columns.
    assert!(matches!(
        rust::math_type("mint", "RowMatrix4", &f, "mint::RowMatrix4<f32>"),
        Some(Err(_))
    ));
}

/// The same struct for a derive and, as text, for the reader: sizes must agree.
macro_rules! derived {
    ($s:ident, $src:ident = $derive:path, $attr:literal, $name:ident { $($f:ident : $t:ty),* $(,)? }) => {
        #[derive($derive)]
        #[allow(dead_code)]
        struct $name { $($f: $t),* }
        let $src = concat!(
            "use cgmath::*;\n#[derive(", $attr, ")] struct ", stringify!($name), " { ",
            $(stringify!($f), ": ", stringify!($t), ", ",)* "}"
        );
        let $s = read_str($src).1.into_iter().last().unwrap();
    };
}

#[test]
fn encase_and_crevice_layouts_match_their_derives() {
    use cgmath::{Matrix3, Matrix4, Vector2, Vector3, Vector4};
    use crevice::std140::AsStd140;
    use crevice::std430::AsStd430;
    use encase::ShaderType;

    derived!(s, src = encase::ShaderType, "ShaderType", EMaterial {
        albedo: Vector3<f32>, roughness: f32, emissive: Vector3<f32>, normal: Matrix3<f32>,
        uv: Vector2<f32>, tail: f32,
    });
    assert_eq!(s.size as u64, EMaterial::min_size().get(), "{src}");
    assert_eq!(s.repr, Repr::Derived("ShaderType"));
    derived!(s, src = encase::ShaderType, "ShaderType", ELights {
        count: u32, colors: [Vector3<f32>; 3], view: Matrix4<f32>, weights: [f32; 5],
    });
    assert_eq!(s.size as u64, ELights::min_size().get(), "{src}");

    derived!(s, src = crevice::std140::AsStd140, "AsStd140", CLighting {
        ambient: Vector3<f32>, exposure: f32, sun: Vector3<f32>, tint: Vector2<f32>,
        normal: Matrix3<f32>, last: f32,
    });
    assert_eq!(
        s.size as usize,
        size_of::<<CLighting as AsStd140>::Output>(),
        "{src}"
    );
    derived!(s, src = crevice::std430::AsStd430, "AsStd430", CLights {
        a: f32, dir: Vector3<f32>, b: Vector2<f32>, c: Vector4<f32>, m: Matrix3<f32>, e: f32,
    });
    assert_eq!(
        s.size as usize,
        size_of::<<CLights as AsStd430>::Output>(),
        "{src}"
    );
}

#[test]
fn encase_runtime_tail_is_left_out() {
    let (_, structs) = read_str(
        "use encase::ShaderType;\n#[derive(ShaderType)]\nstruct Lights { count: u32, #[size(runtime)] lights: Vec<Light> }\n#[derive(ShaderType)]\nstruct Light { color: glam::Vec4 }",
    );
    let lights = structs.iter().find(|s| s.name == "Lights").unwrap();
    assert_eq!(lights.fields.len(), 1, "the runtime tail is not a field");
    assert_eq!((lights.size, lights.align), (4, 4));
}

/// The copy of wgpu's default limits the `over-limit` check reads is wgpu's own.
#[cfg(feature = "render")]
#[test]
fn default_limits_are_wgpus() {
    use super::bindings::{Limits, DEFAULT_LIMITS};
    let l = wgpu::Limits::default();
    let ours = Limits {
        max_bind_groups: l.max_bind_groups,
        max_bindings_per_bind_group: l.max_bindings_per_bind_group,
        max_uniform_buffer_binding_size: l.max_uniform_buffer_binding_size,
        max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
        max_uniform_buffers_per_shader_stage: l.max_uniform_buffers_per_shader_stage,
        max_storage_buffers_per_shader_stage: l.max_storage_buffers_per_shader_stage,
        max_sampled_textures_per_shader_stage: l.max_sampled_textures_per_shader_stage,
        max_samplers_per_shader_stage: l.max_samplers_per_shader_stage,
        max_storage_textures_per_shader_stage: l.max_storage_textures_per_shader_stage,
    };
    assert_eq!(ours, DEFAULT_LIMITS);
}
