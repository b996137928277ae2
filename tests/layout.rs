//! Corpus-driven tests of host layouts and binding checks.
//!
//! `fixtures/layout/<case>/`: shader files, `host.rs` (a struct with one pitfall), `host_fixed.rs`
//! (the same struct with the fix-it applied), `expect` (the codes `host.rs` must produce) and an
//! optional `args` (extra CLI arguments such as `--map`). Each case runs `shadecheck layout` on
//! both structs: the wrong one must fail with the expected codes, the fixed one must pass clean.
//! `fixtures/bindings/<case>/`: programs (and an optional `host.toml` manifest) for `check`.
//! Snapshots of the transcripts are under `snapshots/layout/`.

mod common;

use std::path::Path;

use shadecheck::layout::{self, Shaders};

fn settings() -> insta::Settings {
    let mut s = insta::Settings::clone_current();
    s.set_snapshot_path("../snapshots/layout");
    s.set_prepend_module_to_snapshot(false);
    s
}

fn read(dir: &Path, name: &str) -> Option<String> {
    std::fs::read_to_string(dir.join(name)).ok()
}

fn layout_args<'a>(rel: &'a str, host: &'a str, extra: &'a [String]) -> Vec<&'a str> {
    let mut args = vec!["layout", rel, "--rust", host];
    args.extend(extra.iter().map(String::as_str));
    args
}

#[test]
fn every_pitfall_is_found_and_its_fix_passes() {
    settings().bind(|| {
        insta::glob!("../fixtures/layout", "*", |dir| {
            if dir.file_name().is_some_and(|n| n == "layout") {
                return; // the glob also matches its base folder
            }
            let rel = common::rel(dir);
            let extra: Vec<String> = read(dir, "args")
                .unwrap_or_default()
                .split_whitespace()
                .map(String::from)
                .collect();
            let expect = read(dir, "expect").unwrap_or_else(|| panic!("{rel}: no `expect` file"));
            let (host, fixed) = (format!("{rel}/host.rs"), format!("{rel}/host_fixed.rs"));
            assert!(
                dir.join("host_fixed.rs").is_file(),
                "{rel}: no host_fixed.rs"
            );

            let wrong = common::transcript(&layout_args(&rel, &host, &extra));
            assert!(
                wrong.ends_with("exit: 1\n"),
                "{rel}: host.rs must fail:\n{wrong}"
            );
            for code in expect.split_whitespace() {
                assert!(
                    wrong.contains(&format!("error[{code}]")),
                    "{rel}: expected `{code}`:\n{wrong}"
                );
            }
            let right = common::transcript(&layout_args(&rel, &fixed, &extra));
            assert!(
                right.ends_with("exit: 0\n")
                    && !right.contains("error[")
                    && !right.contains("warning["),
                "{rel}: the fix-it applied (host_fixed.rs) must pass clean:\n{right}"
            );
            insta::assert_snapshot!("layout", format!("{wrong}\n{right}"));
        });
    });
}

/// `fixtures/layout-hosts/<case>/`: a shader and its host in the style of a real project
/// (`host.rs`, or the files `args` names with `{dir}` for the case folder), `expect` (the
/// error and warning codes it must produce: none for a pair whose bytes agree) and optional
/// `args`. Counts correct pairs, false alarms (a code not expected) and misses (an expected
/// code not found); any of either fails.
#[test]
fn host_styles_corpus_has_no_false_alarm_and_no_miss() {
    let mut rows = Vec::new();
    settings().bind(|| {
        insta::glob!("../fixtures/layout-hosts", "*", |dir| {
            if dir.file_name().is_some_and(|n| n == "layout-hosts") {
                return;
            }
            let rel = common::rel(dir);
            let mut args: Vec<String> = read(dir, "args")
                .unwrap_or_default()
                .replace("{dir}", &rel)
                .split_whitespace()
                .map(String::from)
                .collect();
            if !args.iter().any(|a| a == "--rust") {
                args.extend(["--rust".to_string(), format!("{rel}/host.rs")]);
            }
            let mut full = vec!["layout".to_string(), rel.clone()];
            full.extend(args);
            let argv: Vec<&str> = full.iter().map(String::as_str).collect();
            let text = common::transcript(&argv);
            let expect: std::collections::BTreeSet<String> = read(dir, "expect")
                .unwrap_or_else(|| panic!("{rel}: no `expect` file"))
                .split_whitespace()
                .map(String::from)
                .collect();
            let found: std::collections::BTreeSet<String> = text
                .lines()
                .filter_map(|l| {
                    let rest = l
                        .strip_prefix("error[")
                        .or_else(|| l.strip_prefix("warning["))?;
                    Some(rest.split(']').next()?.to_string())
                })
                .collect();
            let false_alarms: Vec<_> = found.difference(&expect).cloned().collect();
            let misses: Vec<_> = expect.difference(&found).cloned().collect();
            // Errors fail the run; warnings (an unchecked block) and notes do not.
            let errors = expect.iter().any(|c| text.contains(&format!("error[{c}]")));
            let exit_ok = text.ends_with(if errors { "exit: 1\n" } else { "exit: 0\n" });
            rows.push((rel.clone(), false_alarms, misses, exit_ok, text.clone()));
            insta::assert_snapshot!("hosts", text);
        });
    });
    let correct = rows
        .iter()
        .filter(|r| r.1.is_empty() && r.2.is_empty() && r.3)
        .count();
    let alarms: usize = rows.iter().map(|r| r.1.len()).sum();
    let misses: usize = rows.iter().map(|r| r.2.len()).sum();
    let summary = format!(
        "{} pairs: {correct} correct, {alarms} false alarm(s), {misses} miss(es)",
        rows.len()
    );
    eprintln!("{summary}");
    for (rel, a, m, exit_ok, text) in &rows {
        assert!(
            a.is_empty() && m.is_empty() && *exit_ok,
            "{summary}\n{rel}: false alarms {a:?}, misses {m:?}, exit as expected: {exit_ok}\n{text}"
        );
    }
    assert!(rows.len() >= 20, "{summary}: the corpus lost cases");
}

#[test]
fn binding_checks_of_every_program() {
    settings().bind(|| {
        insta::glob!("../fixtures/bindings", "*", |dir| {
            if dir.file_name().is_some_and(|n| n == "bindings") {
                return;
            }
            let rel = common::rel(dir);
            let mut text = common::transcript(&["check", &rel]);
            if dir.join("host.toml").is_file() {
                let host = format!("{rel}/host.toml");
                text.push('\n');
                text.push_str(&common::transcript(&["check", &rel, "--host", &host]));
            }
            insta::assert_snapshot!("bindings", text);
        });
    });
}

#[test]
fn layout_json_names_both_sides() {
    let out = common::run(&[
        "layout",
        "--format",
        "json",
        "fixtures/layout/glsl_vec3",
        "--rust",
        "fixtures/layout/glsl_vec3/host.rs",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    let pair = &v["programs"][0]["pairs"][0];
    assert_eq!(pair["rust"], "Material");
    assert_eq!(pair["block"], "Material");
    assert_eq!(pair["rust_size"], 40);
    assert_eq!(pair["shader_size"], 48);
    let d = &v["diagnostics"][0];
    assert_eq!(d["code"], "layout-offset");
    assert_eq!(d["file"], "fixtures/layout/glsl_vec3/host.rs");
    assert_eq!(d["line"], 9);
    assert_eq!(
        d["labels"][0]["file"],
        "fixtures/layout/glsl_vec3/shader.fs"
    );
    assert_eq!(d["labels"][0]["line"], 5);
    assert!(d["help"]
        .as_str()
        .unwrap()
        .contains("use `Vec3A`, or add `_pad0: f32` after `ka`"));
}

#[test]
fn usage_errors_exit_2() {
    let missing = common::run(&[
        "layout",
        "fixtures/layout/glsl_vec3",
        "--rust",
        "fixtures/layout/glsl_vec3/no_such_file.rs",
    ]);
    assert_eq!(missing.status.code(), Some(2));
    let bad_map = common::transcript(&[
        "layout",
        "fixtures/layout/glsl_vec3",
        "--rust",
        "fixtures/layout/glsl_vec3/host_fixed.rs",
        "--map",
        "Material=Materail",
    ]);
    assert!(bad_map.contains("error[layout-block]"), "{bad_map}");
    assert!(bad_map.contains("did you mean `Material`?"), "{bad_map}");
    assert!(bad_map.ends_with("exit: 2\n"), "{bad_map}");
}

// The library API, as a test in the user's crate would use it: the compiler supplies the layout.

#[repr(C)]
struct Material {
    ka: glam::Vec3A,
    kd: glam::Vec3A,
    ks: glam::Vec3,
    ns: f32,
}

#[repr(C)]
struct Packed {
    ka: glam::Vec3,
    kd: glam::Vec3,
    ks: glam::Vec3,
    ns: f32,
}

#[repr(C)]
struct Light {
    position: glam::Vec3,
    intensity: f32,
    color: glam::Vec3,
    _pad0: f32,
}
shadecheck::impl_host_type!(Light {
    position,
    intensity,
    color,
    _pad0
});

#[repr(C)]
struct Lights {
    lights: [Light; 2],
}

#[repr(C)]
struct Transforms {
    world_matrix: glam::Mat4,
    normal_matrix: glam::Mat3,
    tint: glam::Vec3,
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn host_layout_passes_right_structs_and_fails_wrong_ones() {
    for case in ["glsl_vec3", "default_vec3", "wgsl_vec3"] {
        let shaders = Shaders::load(&[root().join("fixtures/layout").join(case)]).unwrap();
        let block = if case == "default_vec3" {
            "default"
        } else {
            "Material"
        };
        let right = shadecheck::host_layout!(Material { ka, kd, ks, ns });
        if let Err(d) = layout::check(&shaders.program, block, &right) {
            panic!("{case}: {}", shaders.render(&d));
        }
        let wrong = shadecheck::host_layout!(Packed { ka, kd, ks, ns });
        let d = layout::check(&shaders.program, block, &wrong).unwrap_err();
        let codes: Vec<&str> = d.iter().map(|d| d.code).collect();
        assert_eq!(codes, ["layout-offset", "layout-offset"], "{case}");
        // Without a Rust file, the finding points at the shader member.
        assert!(d[0].primary.is_some(), "{case}");
        assert!(
            shaders
                .render(&d)
                .contains("use `Vec3A`, or add `_pad0: f32` after `ka`"),
            "{case}: {}",
            shaders.render(&d)
        );
    }

    let shaders = Shaders::load(&[root().join("fixtures/layout/glsl_tail_padding")]).unwrap();
    let lights = shadecheck::host_layout!(Lights { lights });
    if let Err(d) = layout::check(&shaders.program, "Lights", &lights) {
        panic!("{}", shaders.render(&d));
    }

    let shaders = Shaders::load(&[root().join("fixtures/layout/wgsl_mat3")]).unwrap();
    let t = shadecheck::host_layout!(Transforms {
        world_matrix,
        normal_matrix,
        tint
    });
    let d = layout::check(&shaders.program, "transforms", &t).unwrap_err();
    assert_eq!(d[0].code, "layout-size");
    assert!(shaders.render(&d).contains("use `Mat3A` or `[Vec4; 3]`"));

    let d = layout::check(&shaders.program, "Transfroms", &t).unwrap_err();
    assert_eq!(d[0].code, "layout-block");
    assert_eq!(d[0].help.as_deref(), Some("did you mean `Transforms`?"));
}

#[test]
fn shipped_shaders_have_clean_bindings() {
    for entry in std::fs::read_dir(root().join("shaders/glsl"))
        .unwrap()
        .chain(std::fs::read_dir(root().join("shaders/wgsl")).unwrap())
    {
        let path = entry.unwrap().path();
        let out = common::transcript(&["check", &common::rel(&path)]);
        assert!(
            !out.contains("error[") && !out.contains("warning["),
            "{}: {out}",
            path.display()
        );
    }
}
