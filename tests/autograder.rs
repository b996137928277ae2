//! `shadecheck autograder init` end to end: the bundle is written and zipped, the zip is unpacked
//! into a temporary root laid out as Gradescope documents it (`source/`, `submission/`,
//! `results/`, `run_autograder` copied to the root), its `setup.sh` runs, and its
//! `run_autograder` grades six submissions of the example class (correct, the same zipped on
//! macOS with `._*` and `__MACOSX/` metadata, a wrong one, one that does not compile, an endless
//! loop, a shader linked to a secret file of the grader's). Each
//! `results.json` is checked against Gradescope's format (score, tests, visibility, output) and
//! against `grade`'s own verdicts for the same submissions, and for leaks: no secret, no path of
//! the machine.
//!
//! The bundle's binary is the one under test (`CARGO_BIN_EXE_shadecheck`, `init --binary`).

#![cfg(all(unix, target_arch = "x86_64"))]

mod common;

use std::path::Path;
use std::process::Command;

use base64::Engine as _;
use serde_json::Value;

const REFERENCE: &str = "fixtures/class/reference";
const CLASS: &str = "fixtures/class/submissions";
const SETTINGS: &[&str] = &["--size", "128x128", "--timeout", "4"];
const CASES: [&str; 6] = [
    "correct",
    "correct_zipped_on_macos",
    "missing_specular",
    "syntax_error",
    "endless_loop",
    "secret_link",
];
const SECRET: &str = "GRADER_SECRET_a41e";

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// One submission's files into `to` (the secret link built here: links cannot be shipped).
#[cfg(unix)]
fn lay_out(case: &str, to: &Path, secret: &Path) {
    std::fs::create_dir_all(to).unwrap();
    if case == "secret_link" {
        std::fs::copy(root().join(REFERENCE).join("phong.vs"), to.join("phong.vs")).unwrap();
        std::os::unix::fs::symlink(secret, to.join("phong.fs")).unwrap();
    } else if case == "correct_zipped_on_macos" {
        // What a zip made in Finder unpacks to: AppleDouble files beside the shaders and in a
        // __MACOSX folder (binary metadata, with shader extensions).
        common::copy_tree(&root().join(CLASS).join("correct"), to);
        let junk = b"\x00\x05\x16\x07\x00\x02\x00\x00Mac OS X";
        std::fs::write(to.join("._hw2.frag"), junk).unwrap();
        std::fs::create_dir_all(to.join("__MACOSX")).unwrap();
        std::fs::write(to.join("__MACOSX/._hw2.frag"), junk).unwrap();
        std::fs::write(to.join("__MACOSX/._hw2.vert"), junk).unwrap();
    } else {
        common::copy_tree(&root().join(CLASS).join(case), to);
    }
}

fn texts_of(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::String(s) => out.push(s.clone()),
        Value::Array(a) => a.iter().for_each(|x| texts_of(x, out)),
        Value::Object(m) => m.iter().for_each(|(k, x)| {
            out.push(k.clone());
            texts_of(x, out)
        }),
        _ => {}
    }
}

/// Gradescope's results.json format (gradescope-autograders.readthedocs.io, "Autograder
/// Specifications"): the keys it defines, their types and values.
fn check_schema(doc: &Value, case: &str) {
    const TOP: &[&str] = &[
        "score",
        "execution_time",
        "output",
        "output_format",
        "test_output_format",
        "test_name_format",
        "visibility",
        "stdout_visibility",
        "extra_data",
        "tests",
        "leaderboard",
    ];
    const TEST: &[&str] = &[
        "score",
        "max_score",
        "status",
        "name",
        "name_format",
        "number",
        "output",
        "output_format",
        "tags",
        "visibility",
        "extra_data",
    ];
    const FORMATS: &[&str] = &["text", "html", "simple_format", "md", "ansi"];
    const VISIBILITY: &[&str] = &["hidden", "after_due_date", "after_published", "visible"];
    let m = doc
        .as_object()
        .unwrap_or_else(|| panic!("{case}: not an object"));
    for k in m.keys() {
        assert!(TOP.contains(&k.as_str()), "{case}: unknown key `{k}`");
    }
    let score = doc["score"].as_f64().expect("a numeric score");
    assert!(doc["output"].is_string(), "{case}");
    if let Some(v) = doc.get("visibility") {
        assert!(VISIBILITY.contains(&v.as_str().unwrap()), "{case}: {v}");
    }
    let tests = doc["tests"].as_array().expect("tests");
    let mut sum = 0.0;
    for t in tests {
        for k in t.as_object().unwrap().keys() {
            assert!(TEST.contains(&k.as_str()), "{case}: unknown test key `{k}`");
        }
        assert!(t["name"].is_string() && t["output"].is_string(), "{case}");
        let s = t["score"].as_f64().unwrap();
        let max = t["max_score"].as_f64().unwrap();
        assert!(s <= max, "{case}: {t}");
        assert!(
            ["passed", "failed"].contains(&t["status"].as_str().unwrap()),
            "{case}"
        );
        if let Some(f) = t.get("output_format") {
            assert!(FORMATS.contains(&f.as_str().unwrap()), "{case}: {f}");
        }
        if let Some(v) = t.get("visibility") {
            assert!(VISIBILITY.contains(&v.as_str().unwrap()), "{case}: {v}");
        }
        sum += s;
    }
    assert!(
        (sum - score).abs() < 1e-9,
        "{case}: score {score}, tests {sum}"
    );
}

/// The PNG data URIs of an HTML test output, decoded: (width, height) of each.
fn images_in(html: &str) -> Vec<(u32, u32)> {
    html.split("src=\"data:image/png;base64,")
        .skip(1)
        .map(|rest| {
            let b64 = &rest[..rest.find('"').unwrap()];
            let png = base64::engine::general_purpose::STANDARD
                .decode(b64)
                .unwrap();
            let img = image::load_from_memory(&png).unwrap();
            (img.width(), img.height())
        })
        .collect()
}

#[test]
#[cfg(unix)]
fn the_bundle_grades_on_a_gradescope_layout_as_grade_does() {
    let base = common::scratch_dir("autograder");
    let secret = base.join("grader-secret.txt");
    std::fs::write(&secret, format!("{SECRET} a line of the grader's\n")).unwrap();

    // The bundle, zipped.
    let bundle = base.join("bundle");
    let zip_path = base.join("upload.zip");
    let o = Command::new(common::bin())
        .args(["autograder", "init"])
        .arg(&bundle)
        .args(["--reference", REFERENCE, "--visibility", "after_published"])
        .args(SETTINGS)
        .arg("--binary")
        .arg(common::bin())
        .arg("--zip")
        .arg(&zip_path)
        .current_dir(root())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("12 scene(s) graded"), "{stdout}");
    // Refuses to write over a folder that has files.
    let again = Command::new(common::bin())
        .args(["autograder", "init"])
        .arg(&bundle)
        .args(["--reference", REFERENCE])
        .current_dir(root())
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("is not empty"));

    // A binary Gradescope cannot run (a script here, as a macOS build would be) and one whose
    // `grade` lacks the flags the scripts pass (an older build; `echo`, a Linux x86-64 ELF that
    // takes any arguments, stands for one) are refused, and nothing is written.
    let script = base.join("not-elf");
    std::fs::write(&script, "#!/bin/sh\necho '      --gradescope-html'\n").unwrap();
    let mut perms = std::fs::metadata(&script).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perms, 0o755);
    std::fs::set_permissions(&script, perms).unwrap();
    let echo = ["/bin/echo", "/usr/bin/echo"]
        .into_iter()
        .find(|p| Path::new(p).is_file())
        .expect("echo");
    for (binary, says) in [
        (script.as_path(), "not an ELF executable"),
        (Path::new(echo), "older build"),
    ] {
        let refused = Command::new(common::bin())
            .args(["autograder", "init"])
            .arg(base.join("bundle-refused"))
            .args(["--reference", REFERENCE])
            .args(SETTINGS)
            .arg("--binary")
            .arg(binary)
            .current_dir(root())
            .output()
            .unwrap();
        assert_eq!(refused.status.code(), Some(2));
        let why = String::from_utf8_lossy(&refused.stderr);
        assert!(why.contains(says), "{}: {why}", binary.display());
        assert!(!base.join("bundle-refused").exists());
    }

    // The zip: setup.sh and run_autograder at its root, executable; nothing of this machine's
    // paths in the scripts.
    let mut archive = zip::ZipArchive::new(std::fs::File::open(&zip_path).unwrap()).unwrap();
    let mut names = Vec::new();
    for i in 0..archive.len() {
        let f = archive.by_index(i).unwrap();
        let name = f.name().unwrap().to_string();
        if ["setup.sh", "run_autograder", "bin/shadecheck"].contains(&name.as_str()) {
            assert_eq!(f.unix_mode().map(|m| m & 0o777), Some(0o755), "{name}");
        }
        names.push(name);
    }
    names.sort();
    assert_eq!(
        names,
        [
            "bin/shadecheck",
            "reference/phong.fs",
            "reference/phong.vs",
            "run_autograder",
            "setup.sh"
        ]
    );
    for script in ["setup.sh", "run_autograder"] {
        let text = std::fs::read_to_string(bundle.join(script)).unwrap();
        assert!(!text.contains(base.to_str().unwrap()), "{script}");
        assert!(!text.contains(root().to_str().unwrap()), "{script}");
    }

    // Gradescope's layout: the zip unpacked into source/, run_autograder copied to the root.
    let gs = base.join("autograder");
    archive.extract(gs.join("source")).unwrap();
    std::fs::copy(gs.join("source/run_autograder"), gs.join("run_autograder")).unwrap();
    // setup.sh, as Gradescope's image build runs it (the packages are here already, so it only
    // checks the binary and grades the reference against itself).
    let setup = Command::new("bash")
        .arg(gs.join("source/setup.sh"))
        .current_dir(gs.join("source"))
        .output()
        .unwrap();
    assert!(
        setup.status.success(),
        "{}{}",
        String::from_utf8_lossy(&setup.stdout),
        String::from_utf8_lossy(&setup.stderr)
    );
    assert!(String::from_utf8_lossy(&setup.stdout).contains("the renderer works"));

    // grade's own verdicts for the same five submissions, same settings.
    let class = base.join("class");
    for case in CASES {
        lay_out(case, &class.join(case), &secret);
    }
    let o = Command::new(common::bin())
        .arg("grade")
        .arg(&class)
        .args(["--reference", REFERENCE, "--format", "json", "--out"])
        .arg(base.join("grade-out"))
        .args(SETTINGS)
        .current_dir(root())
        .output()
        .unwrap();
    let graded: Value = serde_json::from_slice(&o.stdout).unwrap();
    let scenes: Vec<String> = graded["summary"]["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    assert_eq!(scenes.len(), 12);

    for case in CASES {
        let sub = gs.join("submission");
        let results = gs.join("results");
        let _ = std::fs::remove_dir_all(&sub);
        let _ = std::fs::remove_dir_all(&results);
        lay_out(case, &sub, &secret);
        std::fs::create_dir_all(&results).unwrap();
        let run = Command::new(gs.join("run_autograder"))
            .env("AUTOGRADER_ROOT", &gs)
            .env("GRADER_TOKEN", format!("{SECRET}_env"))
            .current_dir(&gs)
            .output()
            .unwrap();
        assert_eq!(
            run.status.code(),
            Some(0),
            "{case}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let text = std::fs::read_to_string(results.join("results.json")).unwrap();
        let doc: Value = serde_json::from_str(&text).unwrap();
        check_schema(&doc, case);

        // No secret, no path of this machine, in anything the student sees.
        let mut texts = Vec::new();
        texts_of(&doc, &mut texts);
        for t in &texts {
            assert!(!t.contains(SECRET), "{case}: a secret leaked: {t}");
            assert!(!t.contains("grader-secret"), "{case}: {t}");
            for p in [&base, &root().to_path_buf(), &std::env::temp_dir()] {
                assert!(
                    !t.contains(p.to_str().unwrap()),
                    "{case}: a path of the machine ({}) in: {t}",
                    p.display()
                );
            }
        }

        // The same verdicts as `grade`.
        let g = graded["submissions"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["name"] == case)
            .unwrap();
        assert_eq!(doc["visibility"], "after_published", "{case}");
        let tests = doc["tests"].as_array().unwrap();
        assert_eq!(tests.len(), scenes.len(), "{case}");
        let expect_score = g["score"].as_f64().unwrap() * scenes.len() as f64;
        assert!(
            (doc["score"].as_f64().unwrap() - expect_score).abs() < 1e-3,
            "{case}: {} against grade's {expect_score}",
            doc["score"]
        );
        assert!(
            doc["output"]
                .as_str()
                .unwrap()
                .starts_with(&format!("status: {}", g["status"].as_str().unwrap())),
            "{case}: {}",
            doc["output"]
        );
        for (t, scene) in tests.iter().zip(&scenes) {
            assert_eq!(t["name"], format!("scene {scene}"));
            assert_eq!(t["output_format"], "html");
            assert_eq!(t["visibility"], "after_published");
            let passed = g["scenes"]
                .as_array()
                .unwrap()
                .iter()
                .any(|s| s["scene"] == scene.as_str() && s["passed"] == true);
            assert_eq!(t["status"] == "passed", passed, "{case}: {scene}");
            // Rendered scenes show the student's image beside the reference's (and the
            // difference where it failed), small.
            let images = images_in(t["output"].as_str().unwrap());
            let rendered = g["scenes"]
                .as_array()
                .unwrap()
                .iter()
                .any(|s| s["scene"] == scene.as_str());
            let want = match (rendered, passed) {
                (false, _) => 0,
                (true, true) => 2,
                (true, false) => 3,
            };
            assert_eq!(images.len(), want, "{case}: {scene}");
            assert!(images.iter().all(|&(w, _)| w <= 128), "{images:?}");
        }
        let output = doc["output"].as_str().unwrap();
        match case {
            "correct" | "correct_zipped_on_macos" => assert_eq!(doc["score"], 12.0),
            "missing_specular" => {
                assert!(output.contains("no specular highlight"), "{output}");
                let failed = tests.iter().find(|t| t["status"] == "failed").unwrap();
                assert!(
                    failed["output"]
                        .as_str()
                        .unwrap()
                        .contains("specular: no specular highlight"),
                    "the failed scene's diagnosis: {:.300}",
                    failed["output"]
                );
            }
            "syntax_error" => {
                assert_eq!(doc["score"], 0.0);
                // check's diagnostic, naming the student's file by its own name.
                assert!(output.contains("shader.fs:"), "{output}");
                assert!(output.contains("expected `;`"), "{output}");
            }
            "endless_loop" => {
                assert!(output.starts_with("status: timeout"), "{output}");
                assert_eq!(doc["score"], 0.0);
            }
            "secret_link" => {
                assert!(
                    output.contains("`phong.fs` is a link to a file outside the submission"),
                    "{output}"
                );
                assert_eq!(doc["score"], 0.0);
            }
            _ => unreachable!(),
        }
    }

    // Grading that fails on the staff's side (here: the reference removed from the bundle)
    // still leaves a results.json the student can read, without details, and exits 1.
    std::fs::remove_dir_all(gs.join("source/reference")).unwrap();
    let results = gs.join("results/results.json");
    let _ = std::fs::remove_file(&results);
    let run = Command::new(gs.join("run_autograder"))
        .env("AUTOGRADER_ROOT", &gs)
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(1));
    let doc: Value = serde_json::from_slice(&std::fs::read(&results).unwrap()).unwrap();
    check_schema(&doc, "broken bundle");
    assert_eq!(doc["score"], 0.0);
    assert!(doc["output"]
        .as_str()
        .unwrap()
        .contains("tell the course staff"));
}

/// A bundle made with `--profile` ships it and grades by it: a submission that calls `Ks`
/// `uSpecular` is an `unbound-uniform` error by the course's names, and passes every scene with
/// a profile that names it.
#[test]
#[cfg(unix)]
fn a_bundle_with_a_profile_grades_renamed_uniforms() {
    let base = common::scratch_dir("autograder-profile");
    let renamed = base.join("renamed");
    common::copy_tree(&root().join(REFERENCE), &renamed);
    let fs = renamed.join("phong.fs");
    let text = std::fs::read_to_string(&fs).unwrap();
    let text = text
        .replace("uniform vec3 Ks;", "uniform vec3 uSpecular;")
        .replace("Specular(Ks,", "Specular(uSpecular,");
    assert!(text.contains("uSpecular") && !text.contains("uniform vec3 Ks;"));
    std::fs::write(&fs, text).unwrap();
    let profile = base.join("course.toml");
    std::fs::write(&profile, "[uniforms]\nuSpecular = \"ks\"\n").unwrap();

    // By the course's names alone it does not bind.
    let o = Command::new(common::bin())
        .arg("grade")
        .arg(&renamed)
        .args(["--reference", REFERENCE, "--format", "json", "--out"])
        .arg(base.join("plain-out"))
        .args(SETTINGS)
        .current_dir(root())
        .output()
        .unwrap();
    let plain: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(plain["submissions"][0]["status"], "error");
    assert_eq!(
        plain["submissions"][0]["diagnostics"][0]["code"],
        "unbound-uniform"
    );

    let bundle = base.join("bundle");
    let o = Command::new(common::bin())
        .args(["autograder", "init"])
        .arg(&bundle)
        .args(["--reference", REFERENCE])
        .arg("--profile")
        .arg(&profile)
        .args(SETTINGS)
        .arg("--binary")
        .arg(common::bin())
        .current_dir(root())
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(base.join("bundle.zip").is_file(), "the default zip path");
    assert_eq!(
        std::fs::read_to_string(bundle.join("profile.toml")).unwrap(),
        "[uniforms]\nuSpecular = \"ks\"\n"
    );
    let script = std::fs::read_to_string(bundle.join("run_autograder")).unwrap();
    assert!(
        script.contains("--profile \"$SRC/profile.toml\""),
        "{script}"
    );

    let gs = base.join("autograder");
    common::copy_tree(&bundle, &gs.join("source"));
    common::copy_tree(&renamed, &gs.join("submission"));
    let run = Command::new("bash")
        .arg(gs.join("source/run_autograder"))
        .env("AUTOGRADER_ROOT", &gs)
        .output()
        .unwrap();
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let doc: Value =
        serde_json::from_slice(&std::fs::read(gs.join("results/results.json")).unwrap()).unwrap();
    check_schema(&doc, "renamed");
    assert_eq!(doc["score"], 12.0, "{}", doc["output"]);
    assert!(doc.get("visibility").is_none(), "none asked for");
}
