//! Rendering on wgpu (lavapipe in CI): the shipped reference shaders against the exact f64
//! reference, perceptual image snapshots under `snapshots/render/`, determinism, and binding
//! diagnostics.
//!
//! Accepting new images: `SHADECHECK_UPDATE_IMAGES=1 cargo test --test render` rewrites the
//! reference PNGs and their `.json` metadata (adapter, driver, scene, threshold); review them
//! with `git diff` (the PNGs open in any viewer). A failing comparison writes
//! `<name>-actual.png` and `<name>-difference.png` (FLIP heat map) beside the reference.

mod common;

use std::path::{Path, PathBuf};

use shadecheck::compare::{self, CompareOptions, Mask};
use shadecheck::diagnostics::SourceDb;
use shadecheck::reference::{self, Model};
use shadecheck::render::{self, Profile, Renderer};
use shadecheck::scene::Scene;
use shadecheck::source::{self, LoadOptions};
use shadecheck::{check, front};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn program(path: &str) -> (SourceDb, front::Program) {
    let mut db = SourceDb::new();
    let (programs, diags) =
        source::load_programs(&mut db, &[root().join(path)], &LoadOptions::default());
    assert!(diags.is_empty(), "{diags:?}");
    let (p, diags) = front::build(&db, &programs[0]);
    let p = p.unwrap_or_else(|| panic!("{path} does not build: {diags:?}"));
    assert!(check::link(&p).is_empty());
    (db, p)
}

fn scene(path: Option<&str>, edit: impl FnOnce(&mut Scene)) -> Scene {
    let mut s = match path {
        Some(p) => Scene::load(root().join(p)).expect("scene"),
        None => Scene::default(),
    };
    edit(&mut s);
    s
}

fn render(path: &str, scene: &Scene) -> render::Frame {
    let (_, p) = program(path);
    let bound =
        render::bind(&p, scene, &Profile::default()).unwrap_or_else(|d| panic!("{path}: {d:?}"));
    Renderer::shared()
        .expect("a wgpu adapter (lavapipe: apt-get install mesa-vulkan-drivers)")
        .render(&bound, scene)
        .expect("render")
}

fn fine_sphere(s: &mut Scene) {
    s.object.mesh = shadecheck::scene::MeshSource::Sphere {
        slices: 128,
        stacks: 64,
        radius: 0.5,
    };
    s.mesh = shadecheck::scene::Mesh::sphere(128, 64, 0.5);
}

/// Every per-fragment reference shader matches the f64 reference at 512x512: mean absolute
/// error <= 0.5/255 and 99.9th percentile <= 2/255 over the sphere away from the silhouette.
#[test]
fn per_fragment_shaders_match_the_exact_reference() {
    let cases = [
        ("shaders/glsl/phong", Model::Phong, None),
        ("shaders/wgsl/phong.wgsl", Model::Phong, None),
        ("shaders/glsl/blinn_phong", Model::BlinnPhong, None),
        ("shaders/wgsl/blinn_phong.wgsl", Model::BlinnPhong, None),
        (
            "shaders/glsl/spot_phong",
            Model::Phong,
            Some("fixtures/scenes/spot.toml"),
        ),
        (
            "shaders/wgsl/spot_phong.wgsl",
            Model::Phong,
            Some("fixtures/scenes/spot.toml"),
        ),
        (
            "shaders/glsl/phong",
            Model::Phong,
            Some("fixtures/scenes/point_only.toml"),
        ),
        (
            "shaders/glsl/blinn_phong",
            Model::BlinnPhong,
            Some("fixtures/scenes/directional_only.toml"),
        ),
    ];
    let mut report = String::new();
    for (path, model, scene_path) in cases {
        let s = scene(scene_path, fine_sphere);
        assert_eq!((s.render.width, s.render.height), (512, 512));
        let frame = render(path, &s);
        assert_eq!(frame.nan_inf(), (0, 0), "{path}");
        let e = reference::error_stats(&frame, &s, model).unwrap();
        report.push_str(&format!(
            "{path} on {}: mean {:.3}/255, p99.9 {:.3}/255, max {:.3}/255, {} px, coverage mismatch {}\n",
            scene_path.unwrap_or("default scene"),
            e.mean_abs * 255.0,
            e.p999_abs * 255.0,
            e.max_abs * 255.0,
            e.pixels,
            e.coverage_mismatch
        ));
        assert!(
            e.pixels > 50_000,
            "{path}: only {} interior pixels",
            e.pixels
        );
        assert!(
            e.mean_abs <= 0.5 / 255.0,
            "{path}: mean abs {}/255\n{report}",
            e.mean_abs * 255.0
        );
        assert!(
            e.p999_abs <= 2.0 / 255.0,
            "{path}: p99.9 {}/255\n{report}",
            e.p999_abs * 255.0
        );
        assert!(
            e.coverage_mismatch < 200,
            "{path}: silhouettes differ by {} px",
            e.coverage_mismatch
        );
    }
    eprint!("{report}");
}

/// A wrong shader is far from the reference: the accuracy check can fail.
#[test]
fn the_accuracy_check_catches_a_wrong_model() {
    let s = scene(None, fine_sphere);
    let frame = render("shaders/glsl/blinn_phong", &s);
    let e = reference::error_stats(&frame, &s, Model::Phong).unwrap();
    assert!(
        e.p999_abs > 10.0 / 255.0,
        "Blinn-Phong should not pass as Phong: {e:?}"
    );
}

#[test]
fn repeated_renders_are_byte_identical() {
    let s = Scene::default();
    let a = render("shaders/glsl/gouraud_phong", &s);
    let b = render("shaders/glsl/gouraud_phong", &s);
    let bits = |f: &render::Frame| {
        f.rgba
            .iter()
            .flatten()
            .map(|c| c.to_bits())
            .collect::<Vec<u32>>()
    };
    assert!(
        bits(&a) == bits(&b),
        "two renders of the same program differ"
    );
    assert_eq!(a.to_rgba8().as_raw(), b.to_rgba8().as_raw());
}

/// A prepared program pointed at other scenes (`Renderer::retarget`, as grading does) draws
/// exactly what a fresh pipeline draws: other lights, material, camera and scale, and another
/// mesh; a scene of another size needs a new pipeline.
#[test]
fn retargeted_draws_equal_fresh_ones() {
    let renderer = Renderer::shared().expect("a wgpu adapter");
    let (_, p) = program("shaders/glsl/phong");
    let first = scene(Some("fixtures/scenes/spot.toml"), |_| {});
    let others = [
        scene(None, |_| {}),
        scene(None, |s| {
            s.material.kd = glam::Vec3::new(0.2, 0.7, 0.3);
            s.object.scale = glam::Vec3::new(2.0, 0.8, 1.2);
            s.camera.position = glam::Vec3::new(3.0, 2.0, 4.0);
        }),
        scene(None, fine_sphere),
    ];
    let bound = render::bind(&p, &first, &Profile::default()).unwrap();
    let mut prepared = renderer.prepare(&bound, &first).unwrap();
    for (i, s) in others.iter().enumerate() {
        let bound = render::bind(&p, s, &Profile::default()).unwrap();
        assert!(renderer.retarget(&mut prepared, &bound, s), "scene {i}");
        let reused = renderer.draw(&prepared, s).unwrap();
        let fresh = renderer.render(&bound, s).unwrap();
        assert!(
            reused.rgba == fresh.rgba && reused.depth == fresh.depth,
            "scene {i}: the retargeted draw differs from a fresh one"
        );
    }
    let small = scene(None, |s| {
        s.render.width = 64;
        s.render.height = 64;
    });
    let bound = render::bind(&p, &small, &Profile::default()).unwrap();
    assert!(!renderer.retarget(&mut prepared, &bound, &small));
}

/// Per-image FLIP thresholds: lavapipe is deterministic, so these only leave room for other
/// drivers (GPUs differ from llvmpipe by a few 8-bit levels on edges, NOTES.md).
struct Threshold {
    mean_flip: f64,
    p99_flip: f32,
}

const DEFAULT_THRESHOLD: Threshold = Threshold {
    mean_flip: 0.005,
    p99_flip: 0.1,
};

fn snapshot_dir() -> PathBuf {
    root().join("snapshots/render")
}

/// What an image snapshot's `.json` records beside it.
fn snapshot_meta(
    program: &str,
    scene: Option<&str>,
    frame: &render::Frame,
    adapter: &impl serde::Serialize,
) -> serde_json::Value {
    serde_json::json!({
        "program": program,
        "scene": scene.unwrap_or("default"),
        "size": [frame.width, frame.height],
        "adapter": adapter,
        "threshold": {"mean_flip": DEFAULT_THRESHOLD.mean_flip, "p99_flip": DEFAULT_THRESHOLD.p99_flip},
    })
}

fn assert_image(
    name: &str,
    actual: &image::RgbaImage,
    threshold: &Threshold,
    meta: serde_json::Value,
) {
    let dir = snapshot_dir();
    let expected_path = dir.join(format!("{name}.png"));
    let actual_rgb = image::DynamicImage::ImageRgba8(actual.clone()).into_rgb8();
    let update = std::env::var_os("SHADECHECK_UPDATE_IMAGES").is_some_and(|v| v != "0");
    // Written only when asked: a missing expected image fails, as a missing insta snapshot
    // does under `INSTA_UPDATE=no` (a plain `cargo test` must be able to fail on it).
    if update {
        std::fs::create_dir_all(&dir).unwrap();
        actual_rgb.save(&expected_path).unwrap();
        let meta = serde_json::to_string_pretty(&meta).unwrap();
        std::fs::write(dir.join(format!("{name}.json")), meta + "\n").unwrap();
        return;
    }
    let expected = compare::load_rgb(&expected_path).unwrap_or_else(|e| {
        panic!("{name}: no reference image ({e}); run with SHADECHECK_UPDATE_IMAGES=1")
    });
    let c =
        compare::compare(&expected, &actual_rgb, &CompareOptions::default()).expect("comparable");
    let m = &c.metrics;
    let actual_path = dir.join(format!("{name}-actual.png"));
    let diff_path = dir.join(format!("{name}-difference.png"));
    if m.mean_flip > threshold.mean_flip || m.flip_percentiles.p99 > threshold.p99_flip {
        actual_rgb.save(&actual_path).unwrap();
        compare::heatmap(&c.flip_map).save(&diff_path).unwrap();
        panic!(
            "{name}: mean FLIP {:.5} (limit {}), p99 {:.4} (limit {}); wrote {} and {}",
            m.mean_flip,
            threshold.mean_flip,
            m.flip_percentiles.p99,
            threshold.p99_flip,
            actual_path.display(),
            diff_path.display()
        );
    }
    let _ = std::fs::remove_file(actual_path);
    let _ = std::fs::remove_file(diff_path);
}

#[test]
fn shipped_shaders_match_their_snapshots() {
    let info = Renderer::shared().expect("adapter").info.clone();
    let mut names = Vec::new();
    for dir in ["shaders/glsl", "shaders/wgsl"] {
        let mut entries: Vec<_> = std::fs::read_dir(root().join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            let rel = common::rel(&p);
            let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
            let lang = if dir.ends_with("glsl") {
                "glsl"
            } else {
                "wgsl"
            };
            let scene_path = if stem.starts_with("spot") {
                Some("fixtures/scenes/spot.toml")
            } else {
                None
            };
            let s = scene(scene_path, |_| {});
            let frame = render(&rel, &s);
            assert_eq!(frame.nan_inf(), (0, 0), "{rel}");
            let name = format!("{lang}-{stem}");
            let meta = snapshot_meta(&rel, scene_path, &frame, &info);
            assert_image(&name, &frame.to_rgba8(), &DEFAULT_THRESHOLD, meta);
            names.push(name);
        }
    }
    assert_eq!(names.len(), 12, "{names:?}");
}

/// GLSL and WGSL versions of each reference shader draw the same picture.
#[test]
fn glsl_and_wgsl_versions_agree() {
    for stem in [
        "gouraud_demo",
        "gouraud_phong",
        "gouraud_blinn_phong",
        "phong",
        "blinn_phong",
        "spot_phong",
    ] {
        let scene_path = if stem.starts_with("spot") {
            Some("fixtures/scenes/spot.toml")
        } else {
            None
        };
        let s = scene(scene_path, |_| {});
        let a = render(&format!("shaders/glsl/{stem}"), &s);
        let b = render(&format!("shaders/wgsl/{stem}.wgsl"), &s);
        let mask = Mask::new(a.width, a.height, a.coverage_mask()).unwrap();
        let opts = CompareOptions {
            mask: Some(&mask),
            ..Default::default()
        };
        let to_rgb = |f: &render::Frame| image::DynamicImage::ImageRgba8(f.to_rgba8()).into_rgb8();
        let c = compare::compare(&to_rgb(&a), &to_rgb(&b), &opts).unwrap();
        assert!(
            c.metrics.max_abs_diff <= 1,
            "{stem}: GLSL and WGSL differ by {}/255",
            c.metrics.max_abs_diff
        );
    }
}

#[test]
fn binding_diagnostics() {
    settings().bind(|| {
        // `--strict` binds by names, as a fixed host does: `ks` is not `Ks`. (Without it the
        // role binds the image, with a `near-miss-name` warning: see tests/roles.rs.)
        for case in ["unbound_lowercase_ks", "uniform_wrong_type"] {
            let dir = format!("fixtures/render/{case}");
            let text = common::transcript(&["render", "--strict", &dir]);
            insta::assert_snapshot!(case, text);
        }
    });
}

fn settings() -> insta::Settings {
    let mut s = insta::Settings::clone_current();
    s.set_snapshot_path("../snapshots/render");
    s.set_prepend_module_to_snapshot(false);
    s
}

#[test]
fn render_cli_reports_coverage_and_writes_png() {
    let out = common::scratch_dir("render-cli").join("sphere.png");
    let o = common::run(&[
        "render",
        "shaders/glsl/phong",
        "-o",
        out.to_str().unwrap(),
        "--format",
        "json",
        "--size",
        "128x96",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let r = &v["renders"][0];
    assert_eq!(r["width"], 128);
    assert_eq!(r["height"], 96);
    assert_eq!(r["nan_pixels"], 0);
    let covered = r["covered_pixels"].as_u64().unwrap();
    assert!(covered > 1000 && covered < 128 * 96 / 2, "{covered}");
    let img = image::open(&out).unwrap();
    assert_eq!((img.width(), img.height()), (128, 96));
}

/// `-o` names one PNG: with several programs each render used to overwrite it in turn (exit 0,
/// the last program's image). Now it is a usage error and nothing is written.
#[test]
fn render_o_with_several_programs_is_refused() {
    let out = common::scratch_dir("render-cli-several").join("out.png");
    let o = common::run(&[
        "render",
        "shaders/glsl/phong",
        "shaders/glsl/blinn_phong",
        "-o",
        out.to_str().unwrap(),
        "--size",
        "32x32",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("names one PNG, but 2 programs were given")
            && stderr.contains("shaders/glsl/phong")
            && stderr.contains("shaders/glsl/blinn_phong"),
        "{stderr}"
    );
    assert!(!out.exists(), "{} was written", out.display());
    // Without -o several programs still render, a line each.
    let o = common::run(&[
        "render",
        "shaders/glsl/phong",
        "shaders/glsl/blinn_phong",
        "--size",
        "32x32",
    ]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 2);
}

#[test]
fn obj_models_render_with_their_mtl() {
    let s = scene(Some("fixtures/scenes/cube.toml"), |_| {});
    let frame = render("shaders/glsl/phong", &s);
    assert_eq!(frame.nan_inf(), (0, 0));
    let covered = frame.covered();
    assert!(covered > 5_000, "the cube covers only {covered} pixels");
    // The analytic reference knows only the sphere, and says so.
    assert!(reference::render_reference(&s, Model::Phong).is_err());
}

/// Textured programs render with the scene's image, the .mtl's map or the built-in checker
/// (each snapshotted), and the checker is named in a warning.
#[test]
fn textured_programs_render_their_textures() {
    let info = Renderer::shared().expect("adapter").info.clone();
    let program_path = "fixtures/roles/textured_course";
    let (_, p) = program(program_path);
    for (name, scene_path) in [
        (
            "textured-scene-image",
            Some("fixtures/roles/textured_course/scene.toml"),
        ),
        (
            "textured-mtl-map",
            Some("fixtures/scenes/textured_cube.toml"),
        ),
        ("textured-checker", None),
    ] {
        let s = scene(scene_path, |_| {});
        let profile = Profile::default();
        let roles = shadecheck::roles::infer(&p, &profile, shadecheck::roles::Options::ROLES);
        let bound = render::bind_roles(&p, &s, &roles, &profile).expect("binds");
        let checker = bound.notes.iter().any(|n| n.code == "neutral-texture");
        assert_eq!(checker, scene_path.is_none(), "{name}: {:?}", bound.notes);
        assert_eq!(
            bound.defaulted.len(),
            usize::from(scene_path.is_none()),
            "{name}"
        );
        let frame = Renderer::shared()
            .unwrap()
            .render(&bound, &s)
            .expect("render");
        assert_eq!(frame.nan_inf(), (0, 0), "{name}");
        let meta = snapshot_meta(program_path, scene_path, &frame, &info);
        assert_image(name, &frame.to_rgba8(), &DEFAULT_THRESHOLD, meta);
    }
}

fn hard_scenes() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root().join("fixtures/scenes/hard"))
        .unwrap()
        .map(|e| common::rel(&e.unwrap().path()))
        .collect();
    v.sort();
    assert!(v.len() >= 14, "{v:?}");
    v
}

fn shipped_programs() -> Vec<String> {
    let mut v = Vec::new();
    for dir in ["shaders/glsl", "shaders/wgsl"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap() {
            v.push(common::rel(&e.unwrap().path()));
        }
    }
    v.sort();
    v
}

/// Every shipped shader stays finite on every hard case, and so does the f64 reference.
#[test]
fn hard_cases_are_finite_everywhere() {
    let mut bad = Vec::new();
    for scene_path in hard_scenes() {
        let s = scene(Some(&scene_path), |s| {
            s.render.width = 256;
            s.render.height = 256;
        });
        for model in [Model::Phong, Model::BlinnPhong] {
            let r = reference::render_reference(&s, model).unwrap();
            assert!(
                r.rgb.iter().flatten().all(|c| c.is_finite()),
                "reference {model:?} on {scene_path}"
            );
        }
        for program in shipped_programs() {
            let frame = render(&program, &s);
            let (nan, inf) = frame.nan_inf();
            if nan + inf > 0 {
                bad.push(format!("{program} on {scene_path}: {nan} NaN, {inf} Inf"));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The per-fragment shaders stay within their bound on every hard case whose lights they read
/// (sphere 256 x 128 at 512 x 512: tessellation error below the bound, see the README).
#[test]
fn hard_cases_stay_within_the_error_bound() {
    let mut report = String::new();
    let mut checked = 0;
    for scene_path in hard_scenes() {
        let s = scene(Some(&scene_path), |s| s.set_sphere(256, 128));
        for program in shipped_programs()
            .into_iter()
            .filter(|p| !p.contains("gouraud"))
        {
            let (_, p) = self::program(&program);
            let bound = render::bind(&p, &s, &Profile::default()).unwrap();
            if bound.notes.iter().any(|n| n.code == "unseen-light") {
                continue; // the shader cannot see this scene's lights: no common reference
            }
            let frame = Renderer::shared().unwrap().render(&bound, &s).unwrap();
            let model = if program.contains("blinn") {
                Model::BlinnPhong
            } else {
                Model::Phong
            };
            let e = reference::error_stats(&frame, &s, model).unwrap();
            checked += 1;
            report.push_str(&format!(
                "{program} on {scene_path}: mean {:.3}/255 p99.9 {:.3}/255 max {:.2}/255 ({} px)\n",
                e.mean_abs * 255.0,
                e.p999_abs * 255.0,
                e.max_abs * 255.0,
                e.pixels
            ));
            assert!(
                e.mean_abs <= 0.5 / 255.0 && e.p999_abs <= 2.0 / 255.0,
                "{program} on {scene_path}: {e:?}\n{report}"
            );
            assert!(
                e.coverage_mismatch <= 64,
                "{program} on {scene_path}: {e:?}"
            );
        }
    }
    eprint!("{report}");
    assert!(checked >= 40, "only {checked} shader/scene pairs checked");
}

#[test]
fn nan_pixels_are_explained() {
    let o = common::run(&[
        "render",
        "fixtures/render/nan_unclamped_pow",
        "--scene",
        "fixtures/scenes/point_only.toml",
        "--format",
        "json",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["renders"][0]["nan_pixels"].as_u64().unwrap() > 1000);
    let d = v["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["code"] == "nan-pixels")
        .expect("a nan-pixels diagnostic");
    assert!(
        d["message"].as_str().unwrap().contains("negative base"),
        "{d}"
    );
    assert!(d["help"].as_str().unwrap().contains("unclamped-pow"), "{d}");
}

/// A cube map given six faces (`fixtures/render/cube_map`) renders as the f64 lookup samples
/// it: at each pixel the texel `sample_cube` gives along the exact sphere normal there (the face
/// Vulkan selects by the major axis, its s and t), within 1/255, but for pixels on a texel edge
/// where the tessellated normal falls on the other side.
#[test]
fn a_cube_map_renders_as_the_f64_lookup_samples_it() {
    use shadecheck::scene::texture::{cube_face, sample_cube};
    let dir = "fixtures/render/cube_map";
    let s = scene(Some(&format!("{dir}/scene.toml")), |s| {
        s.render.width = 128;
        s.render.height = 128;
        fine_sphere(s);
    });
    let (_, p) = program(dir);
    let bound = render::bind(&p, &s, &Profile::default()).expect("binds");
    assert!(
        bound.notes.iter().all(|n| n.code != "neutral-texture"),
        "{:?}",
        bound.notes
    );
    let frame = Renderer::shared()
        .unwrap()
        .render(&bound, &s)
        .expect("render");
    let cube = &s.textures[0];
    assert!(cube.cube && cube.image.height == 6 * cube.image.width);
    let (rgba, covered) = (frame.to_rgba8(), frame.coverage_mask());
    let (mut same, mut total, mut faces) = (0, 0, [0usize; 6]);
    for y in 0..128 {
        for x in 0..128 {
            let Some(hit) = reference::trace_pixel(&s, x, y).unwrap() else {
                continue;
            };
            if !covered[(y * 128 + x) as usize] {
                continue;
            }
            let n = hit.normal.to_array();
            let want = sample_cube(&cube.image, n, cube.sampling);
            let got = rgba.get_pixel(x, y);
            total += 1;
            same += usize::from((0..3).all(|c| (f64::from(got[c]) - want[c] * 255.0).abs() <= 1.0));
            faces[cube_face(n).0] += 1;
        }
    }
    println!("cube map: {same} of {total} pixels as the f64 lookup; pixels per face {faces:?}");
    assert!(faces.iter().filter(|&&n| n > 100).count() >= 3, "{faces:?}");
    assert!(same as f64 >= 0.98 * total as f64, "{same} of {total}");
}
