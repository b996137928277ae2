use std::mem::{align_of, size_of};
use std::path::Path;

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
    let profile = crate::render::Profile::default();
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
    let profile = crate::render::Profile::default();
    let d = binding_checks(&shaders.program, Provider::Profile(&profile));
    assert!(
        !d.iter().any(|d| d.code == "unused-uniform"),
        "{}",
        shaders.render(&d)
    );
}
