//! Role inference on programs in other courses' conventions (`fixtures/roles/*`): the `roles`
//! table of each (snapshots under `snapshots/roles/`), and the proof by image: each program
//! that computes the lecture's model, bound by inferred roles alone, renders within mean
//! 0.5/255 of the exact f64 reference of that model on a fine sphere.

mod common;

use std::path::Path;

use shadecheck::diagnostics::SourceDb;
use shadecheck::reference::{self, Model};
use shadecheck::render::{self, Profile, Renderer};
use shadecheck::roles::{self, Options};
use shadecheck::scene::{Mesh, MeshSource, Scene};
use shadecheck::source::{self, LoadOptions};
use shadecheck::{check, front};

fn build(dir: &Path) -> (SourceDb, front::Program) {
    let mut db = SourceDb::new();
    let (programs, diags) =
        source::load_programs(&mut db, &[dir.to_path_buf()], &LoadOptions::default());
    assert!(diags.is_empty(), "{}: {diags:?}", dir.display());
    let (p, diags) = front::build(&db, &programs[0]);
    let p = p.unwrap_or_else(|| {
        panic!(
            "{} does not build: {}",
            dir.display(),
            shadecheck::diagnostics::render_human(&db, &diags, false)
        )
    });
    assert!(check::link(&p).is_empty(), "{}", dir.display());
    (db, p)
}

fn profile_of(dir: &Path) -> Profile {
    let p = dir.join("profile.toml");
    if p.is_file() {
        Profile::load(&p).expect("profile")
    } else {
        Profile::default()
    }
}

fn model_of(dir: &Path) -> Option<Model> {
    let text = std::fs::read_to_string(dir.join("case.toml")).expect("case.toml");
    let case: toml::Table = toml::from_str(&text).expect("case.toml is TOML");
    match case.get("model").and_then(|m| m.as_str()) {
        Some("phong") => Some(Model::Phong),
        Some("blinn-phong") => Some(Model::BlinnPhong),
        Some("learnopengl") => Some(Model::LearnOpenGl),
        Some(other) => panic!("{}: unknown model {other}", dir.display()),
        None => None,
    }
}

fn cases() -> Vec<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/roles");
    let mut dirs: Vec<_> = std::fs::read_dir(&root)
        .expect("fixtures/roles")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.join("case.toml").is_file())
        .collect();
    dirs.sort();
    dirs
}

#[test]
fn roles_table_of_every_convention() {
    let mut settings = insta::Settings::clone_current();
    settings.set_snapshot_path("../snapshots/roles");
    settings.set_prepend_module_to_snapshot(false);
    settings.bind(|| {
        insta::glob!("../fixtures/roles", "*/case.toml", |case| {
            let dir = case.parent().expect("case folder");
            let rel = common::rel(dir);
            let profile = dir.join("profile.toml");
            let profile_rel = common::rel(&profile);
            let mut args = vec!["roles", rel.as_str()];
            if profile.is_file() {
                args.extend(["--profile", profile_rel.as_str()]);
            }
            insta::assert_snapshot!("roles", common::transcript(&args));
        });
    });
}

#[test]
fn every_convention_renders_its_own_model_by_inferred_roles() {
    assert!(cases().len() >= 8, "at least eight conventions");
    let renderer = Renderer::shared().expect("a wgpu adapter (lavapipe)");
    let mut compared = 0;
    for dir in cases() {
        let Some(model) = model_of(&dir) else {
            continue;
        };
        let (_db, program) = build(&dir);
        let profile = profile_of(&dir);
        let inferred = roles::infer(&program, &profile, Options::ROLES);
        let neutral: Vec<&str> = inferred
            .assigned
            .iter()
            .filter(|a| a.quantity.is_none())
            .map(|a| a.path.as_str())
            .collect();
        assert!(
            neutral.is_empty(),
            "{}: unexplained {neutral:?}",
            dir.display()
        );
        let mut scene = Scene::load(dir.join("scene.toml")).expect("scene");
        scene.object.mesh = MeshSource::Sphere {
            slices: 256,
            stacks: 128,
            radius: 0.5,
        };
        scene.mesh = Mesh::sphere(256, 128, 0.5);
        scene.lights_per_kind = inferred.lights_per_kind();
        let bound = render::bind_roles(&program, &scene, &inferred, &profile)
            .unwrap_or_else(|d| panic!("{}: {d:?}", dir.display()));
        let frame = renderer.render(&bound, &scene).expect("render");
        // The reference samples the textures the binding gave (the scene's, or the checker).
        let truth = bound.reference_scene(&scene);
        let stats = reference::error_stats(&frame, &truth, model).expect("reference");
        assert!(
            stats.pixels > 10_000,
            "{}: the sphere is in view",
            dir.display()
        );
        assert!(
            stats.mean_abs <= 0.5 / 255.0,
            "{}: mean |error| {:.3}/255 (p99.9 {:.2}/255) against the {model:?} reference",
            dir.display(),
            stats.mean_abs * 255.0,
            stats.p999_abs * 255.0
        );
        eprintln!(
            "{}: mean |error| {:.3}/255 (p99.9 {:.2}/255)",
            dir.display(),
            stats.mean_abs * 255.0,
            stats.p999_abs * 255.0
        );
        compared += 1;
    }
    assert!(compared >= 8, "{compared} conventions compared by image");
}

/// Binding by names (what `grade` does by default, as a fixed host) keeps GL's rule: another
/// course's names are `unbound-uniform`, with the course's name where one is near.
#[test]
fn names_binding_stays_faithful_to_the_host() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/roles/parallel_arrays");
    let (_db, program) = build(&dir);
    let by_names = roles::infer(&program, &Profile::default(), Options::NAMES);
    let unbound: Vec<&str> = by_names
        .diagnostics
        .iter()
        .filter(|d| d.code == "unbound-uniform")
        .map(|d| d.message.as_str())
        .collect();
    assert!(unbound.iter().any(|m| m.contains("`kd`")), "{unbound:?}");
    let by_roles = roles::infer(&program, &Profile::default(), Options::ROLES);
    assert!(!by_roles.has_errors());
    assert!(by_roles
        .diagnostics
        .iter()
        .any(|d| d.code == "near-miss-name" && d.message.contains("`kd`")));
    assert_eq!(
        by_roles.get("lightPos[1]").and_then(|a| a.quantity),
        Some(roles::Quantity::PointLightPos)
    );
    assert_eq!(by_roles.get("lightPos[1]").map(|a| a.light), Some(1));
}

/// A profile line always wins over inference, and `--emit-profile` writes a file that binds the
/// same roles when passed back.
#[test]
fn a_profile_overrides_and_an_emitted_profile_round_trips() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/roles/profile_override");
    let (_db, program) = build(&dir);
    let plain = roles::infer(&program, &Profile::default(), Options::ROLES);
    assert_eq!(plain.get("tint").and_then(|a| a.quantity), None);
    let with = roles::infer(&program, &profile_of(&dir), Options::ROLES);
    assert_eq!(
        with.get("tint").and_then(|a| a.quantity),
        Some(roles::Quantity::Kd)
    );
    assert_eq!(
        with.get("tint").map(|a| a.source),
        Some(roles::Source::Profile)
    );

    let lgl = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/roles/learnopengl_materials");
    let (_db, program) = build(&lgl);
    let inferred = roles::infer(&program, &Profile::default(), Options::ROLES);
    let emitted =
        Profile::from_toml_str(&inferred.to_profile_toml()).expect("emitted profile parses");
    let again = roles::infer(&program, &emitted, Options::NAMES);
    assert!(!again.has_errors(), "{:?}", again.diagnostics);
    for a in &inferred.assigned {
        assert_eq!(
            again.get(&a.path).and_then(|b| b.quantity),
            a.quantity,
            "{}",
            a.path
        );
    }
}
