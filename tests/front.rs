//! Corpus-driven tests of the front end: one folder per program under `fixtures/programs/`,
//! snapshots of the rendered diagnostics, reflection and emitted code under `snapshots/front/`,
//! and the external oracles (glslangValidator, spirv-val) on everything we emit.

mod common;

use std::path::Path;

use shadecheck::diagnostics::SourceDb;
use shadecheck::source::{self, LoadOptions};
use shadecheck::transpile::{self, Content, GlslVersion, Target};
use shadecheck::{check, front};

fn settings() -> insta::Settings {
    let mut s = insta::Settings::clone_current();
    s.set_snapshot_path("../snapshots/front");
    s.set_prepend_module_to_snapshot(false);
    s
}

fn build(
    paths: &[&Path],
) -> (
    SourceDb,
    Option<front::Program>,
    Vec<shadecheck::diagnostics::Diagnostic>,
) {
    let mut db = SourceDb::new();
    let paths: Vec<_> = paths.iter().map(|p| p.to_path_buf()).collect();
    let (programs, mut diags) = source::load_programs(&mut db, &paths, &LoadOptions::default());
    assert!(diags.is_empty(), "load failed: {diags:?}");
    assert_eq!(programs.len(), 1);
    let (program, d) = front::build(&db, &programs[0]);
    diags.extend(d);
    if let Some(p) = &program {
        diags.extend(check::link(p));
    }
    (db, program, diags)
}

#[test]
fn check_and_reflect_every_program() {
    settings().bind(|| {
        insta::glob!("../fixtures/programs", "*", |dir| {
            if dir.file_name().is_some_and(|n| n == "programs") {
                return; // the glob also matches its base folder
            }
            let rel = common::rel(dir);
            let mut text = common::transcript(&["check", &rel]);
            let (_, program, diags) = build(&[dir]);
            if program.is_some() && !diags.iter().any(|d| d.is_error()) {
                text.push('\n');
                text.push_str(&common::transcript(&["reflect", &rel]));
            }
            insta::assert_snapshot!("check", text);
        });
    });
}

#[test]
fn json_output_has_positions() {
    let out = common::run(&[
        "check",
        "--format",
        "json",
        "fixtures/programs/gouraud_demo_listing",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    let d = &v["diagnostics"][0];
    assert_eq!(d["code"], "undeclared");
    assert_eq!(d["severity"], "error");
    assert_eq!(
        d["file"],
        "fixtures/programs/gouraud_demo_listing/gouraud_shading_demo.vs"
    );
    assert_eq!(d["line"], 33);
    assert_eq!(d["column"], 32);
    assert_eq!(d["end_column"], 43);
}

fn valid_programs() -> Vec<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/programs");
    let mut dirs: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let (_, program, diags) = build(&[p.as_path()]);
            program.is_some() && !diags.iter().any(|d| d.is_error())
        })
        .collect();
    dirs.sort();
    assert!(
        dirs.len() >= 6,
        "expected several valid programs, found {dirs:?}"
    );
    dirs
}

fn write_all(dir: &Path, outputs: &[transpile::Output]) -> Vec<std::path::PathBuf> {
    outputs
        .iter()
        .map(|o| {
            let p = dir.join(&o.file_name);
            std::fs::write(&p, o.bytes()).unwrap();
            p
        })
        .collect()
}

#[test]
fn transpile_snapshots_and_oracles() {
    for dir in valid_programs() {
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let (db, program, _) = build(&[dir.as_path()]);
        let program = program.unwrap();
        let scratch = common::scratch_dir(&format!("transpile-{name}"));

        // WGSL: snapshot, and it parses and validates again.
        let wgsl = transpile::transpile(&db, &program, Target::Wgsl).unwrap();
        let mut snap = String::new();
        for o in &wgsl {
            let Content::Text(t) = &o.content else {
                panic!()
            };
            snap.push_str(&format!("// ---- {} ----\n{t}", o.file_name));
        }
        let wgsl_dir = scratch.join("wgsl");
        std::fs::create_dir_all(&wgsl_dir).unwrap();
        let wgsl_files = write_all(&wgsl_dir, &wgsl);
        let refs: Vec<&Path> = wgsl_files.iter().map(|p| p.as_path()).collect();
        let (db2, again, diags) = build(&refs);
        assert!(
            again.is_some() && diags.is_empty(),
            "{name}: emitted WGSL does not validate: {diags:?}"
        );

        // GLSL 330 from the WGSL (the round trip), accepted by glslang and by us.
        let back =
            transpile::transpile(&db2, &again.unwrap(), Target::Glsl(GlslVersion::Gl330)).unwrap();
        let back_dir = scratch.join("roundtrip");
        std::fs::create_dir_all(&back_dir).unwrap();
        let back_files = write_all(&back_dir, &back);
        for f in &back_files {
            let o = common::oracle("glslangValidator", &[f.to_str().unwrap()]);
            assert!(
                o.status.success(),
                "{name}: glslangValidator rejects the round-tripped {}:\n{}\n{}",
                f.display(),
                String::from_utf8_lossy(&o.stdout),
                std::fs::read_to_string(f).unwrap()
            );
        }
        let refs: Vec<&Path> = back_files.iter().map(|p| p.as_path()).collect();
        let (_, again, diags) = build(&refs);
        assert!(
            again.is_some() && !diags.iter().any(|d| d.is_error()),
            "{name}: round trip fails our check: {diags:?}"
        );

        // GLSL 330 straight from the source: snapshot and glslang.
        let glsl = transpile::transpile(&db, &program, Target::Glsl(GlslVersion::Gl330)).unwrap();
        let glsl_dir = scratch.join("glsl");
        std::fs::create_dir_all(&glsl_dir).unwrap();
        for (o, f) in glsl.iter().zip(write_all(&glsl_dir, &glsl)) {
            let Content::Text(t) = &o.content else {
                panic!()
            };
            snap.push_str(&format!("// ---- {} ----\n{t}", o.file_name));
            let out = common::oracle("glslangValidator", &[f.to_str().unwrap()]);
            assert!(
                out.status.success(),
                "{name}: glslangValidator rejects {}: {}",
                f.display(),
                String::from_utf8_lossy(&out.stdout)
            );
        }

        // SPIR-V for Vulkan 1.0, both with and without the y flip.
        for flip_y in [false, true] {
            let spv = transpile::transpile(&db, &program, Target::SpirV { flip_y }).unwrap();
            let spv_dir = scratch.join(format!("spv-{flip_y}"));
            std::fs::create_dir_all(&spv_dir).unwrap();
            for f in write_all(&spv_dir, &spv) {
                let o = common::oracle(
                    "spirv-val",
                    &["--target-env", "vulkan1.0", f.to_str().unwrap()],
                );
                assert!(
                    o.status.success(),
                    "{name}: spirv-val rejects {}: {}",
                    f.display(),
                    String::from_utf8_lossy(&o.stderr)
                );
            }
        }
        settings().bind(|| insta::assert_snapshot!(format!("transpile@{name}"), snap));
    }
}

#[test]
fn glslang_accepts_what_we_accept() {
    // The GL programs we call valid must also pass glslang's GL (not Vulkan) front end and linker.
    for dir in valid_programs() {
        let scratch = common::scratch_dir(&format!(
            "glslang-{}",
            dir.file_name().unwrap().to_string_lossy()
        ));
        let mut files = Vec::new();
        for f in std::fs::read_dir(&dir).unwrap() {
            let f = f.unwrap().path();
            let ext = match f.extension().and_then(|e| e.to_str()) {
                Some("vs" | "vert") => "vert",
                Some("fs" | "frag") => "frag",
                _ => continue,
            };
            let to = scratch.join(format!(
                "{}.{ext}",
                f.file_stem().unwrap().to_string_lossy()
            ));
            // glslang rejects a UTF-8 byte-order mark; we read past it with an `encoding`
            // warning (utf8_bom). The rest of the file must still be valid GLSL to glslang.
            let bytes = std::fs::read(&f).unwrap();
            let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes);
            std::fs::write(&to, bytes).unwrap();
            files.push(to.to_string_lossy().into_owned());
        }
        if files.is_empty() {
            continue;
        }
        let mut args = vec!["-l"];
        args.extend(files.iter().map(String::as_str));
        let o = common::oracle("glslangValidator", &args);
        assert!(
            o.status.success(),
            "{}: glslang rejects: {}",
            dir.display(),
            String::from_utf8_lossy(&o.stdout)
        );
    }
}

#[test]
fn transpile_cli_writes_a_directory() {
    let out = common::scratch_dir("cli-transpile");
    let o = common::run(&[
        "transpile",
        "fixtures/programs/gouraud_demo",
        "--to",
        "spv",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let mut names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "gouraud_shading_demo.frag.spv",
            "gouraud_shading_demo.vert.spv"
        ]
    );
    // Binary SPIR-V to a terminal is refused.
    let o = common::run(&["transpile", "fixtures/programs/gouraud_demo", "--to", "spv"]);
    assert_eq!(o.status.code(), Some(2));
}

/// Pre-2022 WGSL that needs more than GLSL 330 (storage buffers, compute), kept out of
/// `fixtures/programs/` for that: `check` reads it with a `wgsl-old-syntax` warning (and a
/// `wgsl-stride` one where a dropped `[[stride(N)]]` differs from current WGSL's stride),
/// `transpile --to wgsl` writes the file in current WGSL, and that output parses and validates
/// again without any finding and goes to SPIR-V that spirv-val accepts.
#[test]
fn pre_2022_wgsl_is_read_and_rewritten() {
    for name in ["compute", "shadow"] {
        let rel = format!("fixtures/wgsl2021/{name}");
        let mut text = common::transcript(&["check", &rel]);
        text.push('\n');
        text.push_str(&common::transcript(&["transpile", &rel, "--to", "wgsl"]));
        settings().bind(|| insta::assert_snapshot!(format!("wgsl2021@{name}"), text));

        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(&rel);
        let (db, program, diags) = build(&[dir.as_path()]);
        assert!(
            diags.iter().any(|d| d.code == "wgsl-old-syntax")
                && !diags.iter().any(|d| d.is_error()),
            "{name}: {diags:?}"
        );
        let program = program.unwrap();
        let scratch = common::scratch_dir(&format!("wgsl2021-{name}"));
        let wgsl = transpile::transpile(&db, &program, Target::Wgsl).unwrap();
        let files = write_all(&scratch, &wgsl);
        let refs: Vec<&Path> = files.iter().map(|p| p.as_path()).collect();
        let (db2, again, diags) = build(&refs);
        assert!(
            again.is_some() && diags.is_empty(),
            "{name}: the rewritten WGSL does not validate cleanly: {diags:?}"
        );
        // The same entry points, in both.
        let names = |p: &front::Program| -> Vec<String> {
            p.entry_points()
                .into_iter()
                .map(|e| p.entry_point(e).name.clone())
                .collect()
        };
        let again = again.unwrap();
        assert_eq!(names(&program), names(&again), "{name}");
        let spv_dir = scratch.join("spv");
        std::fs::create_dir_all(&spv_dir).unwrap();
        let spv = transpile::transpile(&db2, &again, Target::SpirV { flip_y: false }).unwrap();
        for f in write_all(&spv_dir, &spv) {
            let o = common::oracle(
                "spirv-val",
                &["--target-env", "vulkan1.0", f.to_str().unwrap()],
            );
            assert!(
                o.status.success(),
                "{name}: spirv-val rejects {}: {}",
                f.display(),
                String::from_utf8_lossy(&o.stderr)
            );
        }
    }
}

/// A WGSL file with several pipelines (a shadow pass's vertex-only `vs_bake`, a forward pass,
/// a sky pass whose entry points pair by their varyings): binding and varying checks are per
/// pipeline, so resources of two pipelines on one binding and varyings of two pipelines are no
/// finding, while a real mismatch and a real collision inside one pipeline are. Kept out of
/// `fixtures/programs/`, whose GLSL round trip reads all of a program's files as one pipeline.
#[test]
fn binding_and_varying_checks_are_per_pipeline() {
    for (name, collisions, mismatches) in [("separate", 0, 0), ("mismatch", 1, 1)] {
        let rel = format!("fixtures/pipelines/{name}");
        let text = common::transcript(&["check", &rel]);
        settings().bind(|| insta::assert_snapshot!(format!("pipelines@{name}"), text));
        let out = common::run(&["check", "--format", "json", &rel]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
        let count = |code: &str| {
            v["diagnostics"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["code"] == code)
                .count()
        };
        assert_eq!(count("binding-collision"), collisions, "{name}: {v}");
        assert_eq!(count("varying-mismatch"), mismatches, "{name}: {v}");
    }
}
