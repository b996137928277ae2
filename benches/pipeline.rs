//! Criterion benchmarks of each stage on the course's programs: `cargo bench --bench pipeline`.
//!
//! check (load + dialect + naga parse/validate + link) of the lecture's Gouraud demo, the depth
//! guard alone on the same two files, role inference on two fixtures of other courses, transpile
//! to SPIR-V and WGSL, a warm render + readback at 512x512, the f64 reference at 512x512, and
//! FLIP on a 512x512 pair; a textured program prepared with a 512x512 map (upload + mip chain)
//! and with a 1x1 map, its warm draw, and the mip chain alone. Side-by-side ratios against other tools are in `scripts/bench-all.sh`.

use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};

use shadecheck::compare::{self, CompareOptions};
use shadecheck::diagnostics::SourceDb;
use shadecheck::reference::{self, Model};
use shadecheck::render::{self, Profile, Renderer};
use shadecheck::scene::texture::{MapKind, Sampling, SceneTexture, TextureImage};
use shadecheck::scene::Scene;
use shadecheck::source::{self, LoadOptions};
use shadecheck::transpile::{self, Target};
use shadecheck::{check, front};
use std::sync::Arc;

fn path(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn build(p: &str) -> (SourceDb, front::Program) {
    let mut db = SourceDb::new();
    let (programs, _) = source::load_programs(&mut db, &[path(p)], &LoadOptions::default());
    let (program, _) = front::build(&db, &programs[0]);
    (db, program.expect("builds"))
}

fn benches(c: &mut Criterion) {
    c.bench_function(
        "check gouraud_demo (load, dialect, parse, validate, link)",
        |b| {
            b.iter(|| {
                let (_, p) = build("fixtures/programs/gouraud_demo");
                std::hint::black_box(check::link(&p));
            })
        },
    );
    // The depth guard's share of `check`: the same files' texts scanned alone (issue target:
    // at most 2% of the check above).
    let texts: Vec<String> = ["gouraud_shading_demo.vs", "gouraud_shading_demo.fs"]
        .iter()
        .filter_map(|f| {
            std::fs::read_to_string(path("fixtures/programs/gouraud_demo").join(f)).ok()
        })
        .collect();
    c.bench_function("depth guard on gouraud_demo (both stages)", |b| {
        b.iter(|| {
            for t in &texts {
                std::hint::black_box(source::guard::check(0, t).is_ok());
            }
        })
    });
    // Role inference (issue target: at most 1 ms per program), beside the check it follows.
    for case in [
        "fixtures/roles/learnopengl_multiple",
        "fixtures/roles/wgsl_uniform_struct",
    ] {
        let (_, p) = build(case);
        let name = case.rsplit('/').next().unwrap_or(case);
        c.bench_function(&format!("roles of {name} (vocabulary + dataflow)"), |b| {
            b.iter(|| {
                std::hint::black_box(shadecheck::roles::infer(
                    &p,
                    &Profile::default(),
                    shadecheck::roles::Options::ROLES,
                ))
            })
        });
    }
    let (db, program) = build("shaders/glsl/phong");
    c.bench_function("transpile phong to SPIR-V", |b| {
        b.iter(|| transpile::transpile(&db, &program, Target::SpirV { flip_y: false }).unwrap())
    });
    c.bench_function("transpile phong to WGSL", |b| {
        b.iter(|| transpile::transpile(&db, &program, Target::Wgsl).unwrap())
    });
    let scene = Scene::default();
    let renderer = Renderer::shared().expect("adapter");
    let bound = render::bind(&program, &scene, &Profile::default()).unwrap();
    let prepared = renderer.prepare(&bound, &scene).unwrap();
    c.bench_function("render phong 512x512 warm (draw + readback)", |b| {
        b.iter(|| renderer.draw(&prepared, &scene).unwrap())
    });
    c.bench_function("reference phong 512x512 (f64)", |b| {
        b.iter(|| reference::render_reference(&scene, Model::Phong).unwrap())
    });
    let ours =
        image::DynamicImage::ImageRgba8(renderer.draw(&prepared, &scene).unwrap().to_rgba8())
            .into_rgb8();
    let exact = image::DynamicImage::ImageRgba8(
        reference::render_reference(&scene, Model::Phong)
            .unwrap()
            .to_rgba8(),
    )
    .into_rgb8();
    c.bench_function("compare 512x512 (FLIP + metrics)", |b| {
        b.iter(|| compare::compare(&exact, &ours, &CompareOptions::default()).unwrap())
    });

    // Textures: a 512x512 diffuse map with its mip chain against a 1x1 one, for the same
    // textured program (the difference is the upload and the mipmaps), and its draw.
    let (_, textured) = build("fixtures/roles/textured_course");
    let profile = Profile::default();
    let roles = shadecheck::roles::infer(&textured, &profile, shadecheck::roles::Options::ROLES);
    let with_texture = |size: u32| {
        let mut s = Scene::default();
        let rgba = (0..size * size)
            .flat_map(|i| [(i % 251) as u8, (i / size % 241) as u8, 128, 255])
            .collect();
        s.textures.push(SceneTexture {
            uniform: "mapKd".into(),
            image: Arc::new(TextureImage {
                width: size,
                height: size,
                rgba,
            }),
            sampling: Sampling::default(),
            map: MapKind::Kd,
            origin: "bench".into(),
            cube: false,
        });
        s
    };
    let (big, tiny) = (with_texture(512), with_texture(1));
    let bound_big = render::bind_roles(&textured, &big, &roles, &profile).unwrap();
    let bound_tiny = render::bind_roles(&textured, &tiny, &roles, &profile).unwrap();
    // The first upload of an image: each iteration's map differs from every one uploaded before
    // (its first texel counts up), so the renderer's kept textures never match.
    let mut n = 0u32;
    c.bench_function("prepare textured, 512x512 map + mip chain", |b| {
        b.iter_batched(
            || {
                n += 1;
                let mut s = big.clone();
                let mut img = (*s.textures[0].image).clone();
                img.rgba[..4].copy_from_slice(&n.to_le_bytes());
                s.textures[0].image = Arc::new(img);
                s
            },
            |s| {
                let bound = render::bind_roles(&textured, &s, &roles, &profile).unwrap();
                renderer.prepare(&bound, &s).unwrap()
            },
            criterion::BatchSize::SmallInput,
        )
    });
    // The same for the 1x1 map: the difference of the two is the upload and the mipmaps.
    c.bench_function("prepare textured, 1x1 map (bound each time)", |b| {
        b.iter(|| {
            let bound = render::bind_roles(&textured, &tiny, &roles, &profile).unwrap();
            renderer.prepare(&bound, &tiny).unwrap()
        })
    });
    // An image the renderer uploaded before (a batch of scenes reading one map).
    c.bench_function("prepare textured, 512x512 map uploaded before", |b| {
        b.iter(|| renderer.prepare(&bound_big, &big).unwrap())
    });
    c.bench_function("prepare textured, 1x1 map", |b| {
        b.iter(|| renderer.prepare(&bound_tiny, &tiny).unwrap())
    });
    let prepared_big = renderer.prepare(&bound_big, &big).unwrap();
    c.bench_function("render textured 512x512 warm (draw + readback)", |b| {
        b.iter(|| renderer.draw(&prepared_big, &big).unwrap())
    });
    let image = big.textures[0].image.clone();
    c.bench_function("mip chain of a 512x512 map (CPU)", |b| {
        b.iter(|| image.mip_chain())
    });
    c.bench_function(
        "mip levels below a 512x512 map (CPU, what the upload builds)",
        |b| b.iter(|| image.mip_levels()),
    );
}

criterion_group! {
    name = pipeline;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(pipeline);
