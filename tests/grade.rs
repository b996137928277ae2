//! `shadecheck grade` end to end on the shipped example class (`fixtures/class/`): the expected
//! statuses and diagnoses, the endless loop stopped at the time limit, a crash contained, a
//! killed batch resumed to the same report, shards merged to the same report, Gradescope's
//! files, and the HTML report checked in headless Chromium.
//!
//! Renders are 128 x 128 (`--size`) and the time limit 4 s to keep the suite quick; the runs
//! take turns (one lock) so the timings of one do not push another past its limit.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

use serde_json::Value;

const CLASS: &str = "fixtures/class/submissions";
const REFERENCE: &str = "fixtures/class/reference";
const TIMEOUT_S: f64 = 4.0;
const COMMON: &[&str] = &["--size", "128x128", "--timeout", "4"];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn turn() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn grade_cmd(submissions: &str, out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(common::bin());
    c.arg("grade")
        .arg(submissions)
        .args(["--reference", REFERENCE])
        .arg("--out")
        .arg(out)
        .args(COMMON)
        .args(extra)
        .env("NO_COLOR", "1")
        .current_dir(root());
    c
}

/// `grade CLASS --reference REFERENCE --out OUT` with the common options, as JSON.
fn class_cmd(class: &Path, reference: &Path, out: &Path) -> Command {
    let mut c = Command::new(common::bin());
    c.arg("grade")
        .arg(class)
        .arg("--reference")
        .arg(reference)
        .arg("--out")
        .arg(out)
        .args(COMMON)
        .args(["--format", "json"]);
    c
}

fn run(mut c: Command) -> Output {
    c.output().expect("run shadecheck")
}

fn json_of(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "not JSON ({e}):\n{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// The whole class graded once, shared by the tests: (JSON, output folder, wall time).
fn full_run() -> &'static (Value, PathBuf, Duration) {
    static RUN: OnceLock<(Value, PathBuf, Duration)> = OnceLock::new();
    RUN.get_or_init(|| {
        let _t = turn();
        let out = common::scratch_dir("grade-full");
        let start = Instant::now();
        let o = run(grade_cmd(
            CLASS,
            &out,
            &[
                "--format",
                "json",
                "--jobs",
                "2",
                "--report",
                out.join("report.html").to_str().unwrap(),
                "--gradescope",
                out.join("gradescope.json").to_str().unwrap(),
            ],
        ));
        let took = start.elapsed();
        assert_eq!(
            o.status.code(),
            Some(1),
            "some submissions fail: exit 1\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        (json_of(&o), out, took)
    })
}

fn submission<'a>(doc: &'a Value, name: &str) -> &'a Value {
    doc["submissions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == name)
        .unwrap_or_else(|| panic!("no submission {name}"))
}

fn term<'a>(s: &'a Value, t: &str) -> &'a Value {
    s["terms"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["term"] == t)
        .unwrap_or_else(|| panic!("no term {t} in {}", s["name"]))
}

#[test]
fn example_class_grades_with_the_expected_statuses_and_diagnoses() {
    let (doc, out, _) = full_run();
    let expected = [
        ("ambient_uses_kd", "fail"),
        ("correct", "pass"),
        ("endless_loop", "timeout"),
        ("light_wrong_space", "fail"),
        ("missing_specular", "fail"),
        ("no_attenuation", "fail"),
        ("normal_world_matrix", "fail"),
        ("syntax_error", "error"),
        ("unclamped_pow", "fail"),
    ];
    let got: Vec<(String, String)> = doc["submissions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["name"].as_str().unwrap().to_string(),
                s["status"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let want: Vec<(String, String)> = expected
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    assert_eq!(got, want);

    let correct = submission(doc, "correct");
    assert_eq!(correct["score"], 1.0);
    assert_eq!(correct["scenes"].as_array().unwrap().len(), 12);
    for t in ["ambient", "diffuse", "specular", "attenuation"] {
        assert_eq!(term(correct, t)["verdict"], "ok", "{t}");
    }
    // The reference reads no spot light: its scene is skipped and the term untested.
    assert_eq!(term(correct, "spot")["verdict"], "untested");
    assert_eq!(doc["summary"]["skipped_scenes"][0]["scene"], "term-spot");

    let says = |name: &str, t: &str, words: &str| {
        let s = submission(doc, name);
        let m = term(s, t)["message"].as_str().unwrap();
        assert_eq!(term(s, t)["verdict"], "wrong", "{name}: {t}: {m}");
        assert!(m.contains(words), "{name}: {t}: `{m}` lacks `{words}`");
    };
    says("missing_specular", "specular", "no specular highlight");
    says("no_attenuation", "attenuation", "no attenuation");
    says("ambient_uses_kd", "ambient", "uses Kd instead of Ka");
    says(
        "light_wrong_space",
        "specular",
        "specular highlight in the wrong place",
    );
    says("light_wrong_space", "diffuse", "wrong direction");

    // A normal transformed by the world matrix shows under the non-uniform scale only.
    let nwm = submission(doc, "normal_world_matrix");
    let failed: Vec<&str> = nwm["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["passed"] == false)
        .map(|s| s["scene"].as_str().unwrap())
        .collect();
    assert!(failed.contains(&"nonuniform-scale"), "{failed:?}");
    assert!(!failed.contains(&"term-diffuse"), "{failed:?}");

    // NaN pixels: counted, explained, linked to the lint.
    let nan = submission(doc, "unclamped_pow");
    assert!(nan["scenes"][0]["nan_pixels"].as_u64().unwrap() > 0);
    let d = nan["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["code"] == "nan-pixels")
        .expect("a nan-pixels diagnostic");
    assert!(d["help"].as_str().unwrap().contains("unclamped-pow"), "{d}");
    assert_eq!(nan["score"], 0.0);

    // A syntax error: status error, check's diagnostic with its line.
    let syn = submission(doc, "syntax_error");
    let d = &syn["diagnostics"][0];
    assert_eq!(d["code"], "syntax");
    assert!(d["file"]
        .as_str()
        .unwrap()
        .ends_with("syntax_error/shader.fs"));
    assert!(d["line"].as_u64().unwrap() > 0);
    assert!(syn["scenes"].as_array().unwrap().is_empty());

    // Lint findings are reported (no penalty by default).
    assert!(submission(doc, "missing_specular")["lint"]
        .as_array()
        .unwrap()
        .iter()
        .any(|d| d["code"] == "missing-specular"));
    assert!(doc["submissions"]
        .as_array()
        .unwrap()
        .iter()
        .all(|s| s["penalty"] == 0.0));

    // Every finished scene left its render; a failed one its heat map too, a passed one none.
    for s in doc["submissions"].as_array().unwrap() {
        for sc in s["scenes"].as_array().unwrap() {
            let p = out.join(sc["image"].as_str().unwrap());
            assert!(p.is_file(), "{}", p.display());
            let heat = out.join(sc["image"].as_str().unwrap().replace(".png", ".diff.png"));
            if sc["passed"] == true {
                assert!(sc["diff"].is_null(), "{sc}");
                assert!(!heat.exists(), "{}", heat.display());
            } else {
                assert_eq!(sc["diff"].as_str().map(|d| out.join(d)), Some(heat.clone()));
                assert!(heat.is_file(), "{}", heat.display());
            }
        }
    }
    let summary = &doc["summary"];
    assert_eq!(summary["submissions"], 9);
    assert_eq!(summary["pass"], 1);
    assert_eq!(summary["timeout"], 1);
    assert_eq!(summary["error"], 1);
}

#[test]
fn endless_loop_ends_as_timeout_within_the_limit() {
    let (doc, out, took) = full_run();
    let s = submission(doc, "endless_loop");
    assert_eq!(s["status"], "timeout");
    let elapsed = s["elapsed_s"].as_f64().unwrap();
    assert!(
        (TIMEOUT_S..TIMEOUT_S + 1.5).contains(&elapsed),
        "stopped after {elapsed} s"
    );
    assert!(s["message"]
        .as_str()
        .unwrap()
        .contains("while rendering scene `offaxis-rotated`"));
    // The check and lint from before the hang are kept.
    assert!(!s["lint_text"].as_str().unwrap().is_empty());
    // The batch did not wait for it longer than the limit (9 submissions, 2 at a time).
    assert!(took.as_secs_f64() < 30.0, "the batch took {took:?}");
    // And nothing of it is still running.
    assert!(children_of(out).is_empty(), "{:?}", children_of(out));
}

/// `grade-one` processes whose command line names `out`.
fn children_of(out: &Path) -> Vec<String> {
    let needle = out.to_string_lossy().to_string();
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            if cmd.contains("grade-one") && cmd.contains(&needle) {
                found.push(cmd);
            }
        }
    }
    found
}

#[test]
fn killed_batch_resumes_to_the_same_report() {
    let (full, _, _) = full_run();
    let _t = turn();
    let out = common::scratch_dir("grade-resume");
    let mut c = grade_cmd(CLASS, &out, &["--format", "json", "--jobs", "1"]);
    let mut child = c
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start grade");
    // Kill it once a few submissions are finished.
    let start = Instant::now();
    let finished = |out: &Path| {
        std::fs::read_dir(out.join("submissions"))
            .map(|rd| {
                rd.flatten()
                    .filter(|e| e.path().join("result.json").is_file())
                    .count()
            })
            .unwrap_or(0)
    };
    while finished(&out) < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no progress in a minute"
        );
        assert!(child.try_wait().unwrap().is_none(), "finished too early");
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done = finished(&out);
    assert!(
        done < 9,
        "the kill came too late to test anything ({done} done)"
    );
    // The child it was running died with it.
    std::thread::sleep(Duration::from_millis(300));
    assert!(children_of(&out).is_empty(), "{:?}", children_of(&out));

    let o = run(grade_cmd(CLASS, &out, &["--format", "json", "--jobs", "2"]));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains(&format!("{done} of 9 submission(s) already graded")),
        "{stderr}"
    );
    assert_eq!(common::untimed(json_of(&o)), common::untimed(full.clone()));

    // A changed submission is graded again, the rest reused.
    let class = common::scratch_dir("grade-resume-class");
    common::copy_tree(&root().join(CLASS), &class);
    std::fs::remove_dir_all(class.join("endless_loop")).unwrap();
    let out2 = common::scratch_dir("grade-resume-edit");
    let first = run(grade_cmd(
        class.to_str().unwrap(),
        &out2,
        &["--format", "json"],
    ));
    assert_eq!(first.status.code(), Some(1));
    let fs = class.join("missing_specular/shader.fs");
    let fixed = std::fs::read_to_string(root().join(REFERENCE).join("phong.fs")).unwrap();
    std::fs::write(&fs, fixed).unwrap();
    let second = run(grade_cmd(
        class.to_str().unwrap(),
        &out2,
        &["--format", "json"],
    ));
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(
        stderr.contains("7 of 8 submission(s) already graded"),
        "{stderr}"
    );
    assert_eq!(
        submission(&json_of(&second), "missing_specular")["status"],
        "pass"
    );
}

#[test]
fn shards_merge_to_the_full_report() {
    let (full, _, _) = full_run();
    let _t = turn();
    let a = common::scratch_dir("grade-shard-1");
    let b = common::scratch_dir("grade-shard-2");
    let oa = run(grade_cmd(
        CLASS,
        &a,
        &["--shard", "1/2", "--format", "json"],
    ));
    let ob = run(grade_cmd(
        CLASS,
        &b,
        &["--shard", "2/2", "--format", "json"],
    ));
    let (ja, jb) = (json_of(&oa), json_of(&ob));
    let names = |j: &Value| -> Vec<String> {
        j["submissions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["name"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(names(&ja).len(), 5);
    assert_eq!(names(&jb).len(), 4);
    assert!(names(&ja).iter().all(|n| !names(&jb).contains(n)));

    let merged = Command::new(common::bin())
        .arg("merge")
        .arg(&a)
        .arg(&b)
        .args(["--format", "json"])
        .current_dir(root())
        .output()
        .unwrap();
    assert_eq!(merged.status.code(), Some(1));
    assert_eq!(
        common::untimed(json_of(&merged)),
        common::untimed(full.clone())
    );

    // A submission graded in two folders is refused.
    let dup = Command::new(common::bin())
        .arg("merge")
        .arg(&a)
        .arg(&a)
        .current_dir(root())
        .output()
        .unwrap();
    assert_eq!(dup.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&dup.stderr).contains("is in both"));
}

#[test]
fn gradescope_results_per_submission_and_for_the_class() {
    let (doc, out, _) = full_run();
    let scenes = doc["summary"]["scenes"].as_array().unwrap().len();
    for s in doc["submissions"].as_array().unwrap() {
        let name = s["name"].as_str().unwrap();
        let path = out.join("submissions").join(name).join("results.json");
        let g: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        let tests = g["tests"].as_array().unwrap();
        assert_eq!(tests.len(), scenes, "{name}");
        for t in tests {
            assert!(t["name"].is_string() && t["output"].is_string());
            assert_eq!(t["max_score"], 1.0);
        }
        let sum: f64 = tests.iter().map(|t| t["score"].as_f64().unwrap()).sum();
        assert!((g["score"].as_f64().unwrap() - sum).abs() < 1e-9, "{name}");
        let expect = s["score"].as_f64().unwrap() * scenes as f64;
        assert!(
            (g["score"].as_f64().unwrap() - expect).abs() < 1e-3,
            "{name}"
        );
    }
    let class: Value =
        serde_json::from_slice(&std::fs::read(out.join("gradescope.json")).unwrap()).unwrap();
    assert_eq!(class.as_object().unwrap().len(), 9);
    assert_eq!(class["correct"]["score"].as_f64().unwrap(), scenes as f64);
    assert_eq!(class["syntax_error"]["score"], 0.0);
}

#[test]
fn a_crashing_child_is_a_crash_and_the_batch_goes_on() {
    let _t = turn();
    let class = common::scratch_dir("grade-crash-class");
    for n in ["correct", "missing_specular"] {
        common::copy_tree(&root().join(CLASS).join(n), &class.join(n));
    }
    let out = common::scratch_dir("grade-crash");
    let mut c = grade_cmd(class.to_str().unwrap(), &out, &["--format", "json"]);
    c.env("SHADECHECK_TEST_CRASH", "correct");
    let o = run(c);
    let doc = json_of(&o);
    let s = submission(&doc, "correct");
    assert_eq!(s["status"], "crash");
    assert!(
        s["message"].as_str().unwrap().contains("signal"),
        "{}",
        s["message"]
    );
    assert_eq!(submission(&doc, "missing_specular")["status"], "fail");
}

/// A panic in lint while grading used to become an empty lint result with no word of it; now
/// the result says lint panicked (with the panic's text) and charges no lint penalty.
#[test]
fn a_panic_in_lint_is_noted_on_the_result() {
    let _t = turn();
    let class = common::scratch_dir("grade-lint-panic-class");
    common::copy_tree(
        &root().join(CLASS).join("missing_specular"),
        &class.join("missing_specular"),
    );
    let out = common::scratch_dir("grade-lint-panic");
    let mut c = grade_cmd(class.to_str().unwrap(), &out, &["--format", "json"]);
    c.env("SHADECHECK_TEST_LINT_PANIC", "missing_specular");
    let o = run(c);
    let doc = json_of(&o);
    let s = submission(&doc, "missing_specular");
    assert_eq!(s["status"], "fail", "{s}");
    let lint = s["lint"].as_array().unwrap();
    assert_eq!(lint.len(), 1, "{lint:?}");
    assert_eq!(lint[0]["code"], "internal");
    let message = lint[0]["message"].as_str().unwrap();
    assert!(
        message.contains("lint panicked") && message.contains("SHADECHECK_TEST_LINT_PANIC"),
        "{message}"
    );
    // The binary's panic hook left the report to the catch, with the place it recorded.
    assert!(message.contains("(at src/grade/one.rs:"), "{message}");
    assert!(
        s["lint_text"].as_str().unwrap().contains("lint panicked"),
        "{}",
        s["lint_text"]
    );
    assert_eq!(s["penalty"], 0.0);
    // Caught and noted: not said again on stderr as an escaped panic.
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("panicked at"), "{stderr}");
}

#[test]
fn spot_reference_diagnoses_the_cone() {
    let _t = turn();
    let class = common::scratch_dir("grade-spot-class");
    let spot = root().join("shaders/glsl/spot_phong");
    common::copy_tree(&spot, &class.join("spot_ok"));
    common::copy_tree(&spot, &class.join("spot_no_cone"));
    let fs = class.join("spot_no_cone/spot_phong.fs");
    let text = std::fs::read_to_string(&fs).unwrap();
    let text = text.replace(
        "radiance = spotLightIntensity * falloff / max(d2, 1e-4);",
        "radiance = spotLightIntensity / max(d2, 1e-4);",
    );
    std::fs::write(&fs, text).unwrap();
    let doc = json_of(&run(class_cmd(
        &class,
        &spot,
        &common::scratch_dir("grade-spot"),
    )));
    assert!(doc["summary"]["skipped_scenes"]
        .as_array()
        .unwrap()
        .is_empty());
    let ok = submission(&doc, "spot_ok");
    assert_eq!(ok["status"], "pass");
    assert_eq!(term(ok, "spot")["verdict"], "ok");
    let bad = submission(&doc, "spot_no_cone");
    assert_eq!(bad["status"], "fail");
    let m = term(bad, "spot")["message"].as_str().unwrap();
    assert!(m.contains("light outside the spot cone"), "{m}");
}

/// The result of scene `name` in a submission's results.
fn scene_of<'a>(s: &'a Value, name: &str) -> &'a Value {
    s["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["scene"] == name)
        .unwrap_or_else(|| panic!("no scene {name} in {s}"))
}

/// A textured reference (the texture homework's `mapKd` and `hadMapKd`): the shipped scenes
/// gain `textured`, whose maps sample the shipped image, while every other scene samples the
/// built-in checker, in the reference and the submissions alike. A correct copy passes
/// everything; an unclamped N·L fails; a program that ignores its map
/// (`fixtures/grade-textured/ignores_map`) or samples it with u and v swapped
/// (`fixtures/grade-textured/swaps_uv`: the checker is the same swapped, the shipped map is not)
/// fails the textured scene.
#[test]
fn textured_reference_grades_textured_submissions() {
    let _t = turn();
    let class = common::scratch_dir("grade-textured-class");
    let reference = root().join("fixtures/roles/textured_course");
    common::copy_tree(&reference, &class.join("textured_ok"));
    for f in ["bands.png", "scene.toml", "case.toml"] {
        let _ = std::fs::remove_file(class.join("textured_ok").join(f));
    }
    let bad = class.join("textured_unclamped");
    std::fs::create_dir_all(&bad).unwrap();
    let lint = root().join("fixtures/lint/unclamped_diffuse_textured");
    std::fs::copy(lint.join("shader.vs"), bad.join("phong.vert")).unwrap();
    std::fs::copy(lint.join("shader.fs"), bad.join("phong.frag")).unwrap();
    for n in ["ignores_map", "swaps_uv"] {
        common::copy_tree(
            &root().join("fixtures/grade-textured").join(n),
            &class.join(n),
        );
    }
    let out = common::scratch_dir("grade-textured");
    let doc = json_of(&run(class_cmd(&class, &reference, &out)));
    let scenes: Vec<&str> = doc["summary"]["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    assert_eq!(scenes.last(), Some(&"textured"), "{scenes:?}");
    let ok = submission(&doc, "textured_ok");
    assert_eq!(ok["status"], "pass", "{ok}");
    assert_eq!(ok["score"], 1.0);
    assert_eq!(ok["scenes"].as_array().unwrap().len(), scenes.len());
    let bad = submission(&doc, "textured_unclamped");
    assert_eq!(bad["status"], "fail", "{bad}");
    for n in ["ignores_map", "swaps_uv"] {
        let s = submission(&doc, n);
        assert_eq!(s["status"], "fail", "{s}");
        assert_eq!(scene_of(s, "textured")["passed"], false, "{n}: {s}");
    }
    // Swapped u and v: the checker scenes cannot tell, the shipped map can.
    let swapped = submission(&doc, "swaps_uv");
    let failed: Vec<&str> = swapped["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["passed"] == false)
        .map(|r| r["scene"].as_str().unwrap())
        .collect();
    assert_eq!(failed, ["textured"], "{swapped}");
    let m = swapped["message"].as_str().unwrap();
    assert!(m.contains("textured (the texture map"), "{m}");
}

#[test]
fn a_folder_of_reference_images_grades_like_the_program() {
    let (full, out_full, _) = full_run();
    let _t = turn();
    let class = common::scratch_dir("grade-images-class");
    for n in ["correct", "missing_specular", "no_attenuation"] {
        common::copy_tree(&root().join(CLASS).join(n), &class.join(n));
    }
    // The images alone, without the coverage masks: the background tells coverage.
    let images = common::scratch_dir("grade-images-ref");
    for e in std::fs::read_dir(out_full.join("reference"))
        .unwrap()
        .flatten()
    {
        let name = e.file_name().to_string_lossy().to_string();
        if !name.ends_with(".mask.png") {
            std::fs::copy(e.path(), images.join(&name)).unwrap();
        }
    }
    let out = common::scratch_dir("grade-images");
    let mut c = Command::new(common::bin());
    c.arg("grade")
        .arg(&class)
        .arg("--reference")
        .arg(&images)
        .arg("--out")
        .arg(&out)
        .args(COMMON)
        .args(["--format", "json"])
        .current_dir(root());
    let doc = json_of(&run(c));
    assert_eq!(doc["summary"]["reference"], images.to_str().unwrap());
    for n in ["correct", "missing_specular", "no_attenuation"] {
        let (a, b) = (submission(&doc, n), submission(full, n));
        assert_eq!(a["status"], b["status"], "{n}");
        assert_eq!(a["score"], b["score"], "{n}");
    }
}

fn spheres_of(out: &Path) -> Vec<(String, [u64; 2])> {
    let job: Value = serde_json::from_slice(&std::fs::read(out.join("job.json")).unwrap()).unwrap();
    job["scenes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let sp = s["sphere"].as_array().expect("a chosen sphere");
            (
                s["name"].as_str().unwrap().to_string(),
                [sp[0].as_u64().unwrap(), sp[1].as_u64().unwrap()],
            )
        })
        .collect()
}

#[test]
fn error_budget_models_each_scene_only_as_finely_as_it_needs() {
    let (full, out_full, _) = full_run();
    let _t = turn();
    let class = common::scratch_dir("grade-budget-class");
    for n in ["correct", "missing_specular", "no_attenuation"] {
        common::copy_tree(&root().join(CLASS).join(n), &class.join(n));
    }
    let mut chosen = Vec::new();
    for budget in ["0.005", "0.05"] {
        let out = common::scratch_dir(&format!("grade-budget-{budget}"));
        let mut c = grade_cmd(class.to_str().unwrap(), &out, &["--format", "json"]);
        c.args(["--error-budget", budget]);
        let o = run(c);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(
            stderr.contains(&format!("error budget {budget}: spheres")),
            "{stderr}"
        );
        let doc = json_of(&o);
        for n in ["correct", "missing_specular", "no_attenuation"] {
            let (a, b) = (submission(&doc, n), submission(full, n));
            assert_eq!(a["status"], b["status"], "{n} with budget {budget}");
        }
        chosen.push(spheres_of(&out));
    }
    let tris = |s: &[(String, [u64; 2])]| s.iter().map(|(_, [a, b])| a * b).sum::<u64>();
    let (strict, loose) = (&chosen[0], &chosen[1]);
    assert_eq!(strict.len(), loose.len());
    for ((n, s), (_, l)) in strict.iter().zip(loose) {
        assert!(s[0] * s[1] >= l[0] * l[1], "{n}: strict {s:?}, loose {l:?}");
    }
    assert!(tris(loose) < tris(strict), "{strict:?} vs {loose:?}");
    // Without a budget the job keeps each scene's own sphere.
    let job: Value =
        serde_json::from_slice(&std::fs::read(out_full.join("job.json")).unwrap()).unwrap();
    assert!(job["scenes"][0].get("sphere").is_none());

    // A folder of images has no program to measure the budget against.
    let images = common::scratch_dir("grade-budget-images");
    std::fs::copy(
        out_full.join("reference/directional.png"),
        images.join("directional.png"),
    )
    .unwrap();
    let out = common::scratch_dir("grade-budget-img-out");
    let mut c = Command::new(common::bin());
    c.arg("grade")
        .arg(&class)
        .arg("--reference")
        .arg(&images)
        .arg("--out")
        .arg(&out)
        .args(["--error-budget", "0.01"]);
    let o = run(c);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("needs a reference program"));
}

fn chromium() -> &'static str {
    for c in ["chromium", "chromium-browser", "google-chrome"] {
        if Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
        {
            return c;
        }
    }
    panic!("headless Chromium is needed by this test; install it with `apt-get install -y chromium` (or run scripts/setup.sh)")
}

#[test]
fn report_loads_in_headless_chromium_with_every_image() {
    let (doc, out, _) = full_run();
    let report = out.join("report.html");
    let url = format!("file://{}", report.display());
    let browser = chromium();
    // The DOM after load: every <img> decoded (the page's own onload check), none missing.
    let dom = Command::new(browser)
        .args([
            "--headless",
            "--disable-gpu",
            "--no-sandbox",
            "--virtual-time-budget=10000",
            "--dump-dom",
            &url,
        ])
        .output()
        .expect("run chromium");
    let dom = String::from_utf8_lossy(&dom.stdout);
    let scenes: Vec<&serde_json::Value> = doc["submissions"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|s| s["scenes"].as_array().unwrap())
        .collect();
    let passed = scenes.iter().filter(|s| s["passed"] == true).count();
    let imgs = dom.matches("<img ").count();
    assert_eq!(
        imgs,
        3 * scenes.len() - passed,
        "reference, submission and (where it failed) difference per scene"
    );
    assert_eq!(dom.matches("class=\"nodiff\"").count(), passed);
    assert!(
        dom.contains(&format!("data-images=\"{imgs}\"")),
        "the page's load check did not run"
    );
    assert!(
        dom.contains("data-images-broken=\"0\""),
        "an image did not decode"
    );
    assert!(!dom.contains("class=\"missing\""));
    for s in doc["submissions"].as_array().unwrap() {
        assert!(dom.contains(s["name"].as_str().unwrap()));
    }

    // The folder form (for classes too large for one file): the same page, images as files,
    // each source image once (the reference's once for the whole class).
    let folder = common::scratch_dir("grade-report-folder");
    let o = Command::new(common::bin())
        .arg("merge")
        .arg(out)
        .arg("--report")
        .arg(folder.join("report"))
        .output()
        .unwrap();
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let index = folder.join("report/index.html");
    let html = std::fs::read_to_string(&index).unwrap();
    assert!(
        !html.contains("data:image/png"),
        "the folder report inlines images"
    );
    let files = std::fs::read_dir(folder.join("report/img"))
        .unwrap()
        .count();
    let references = doc["summary"]["scenes"].as_array().map_or(0, |a| a.len());
    assert_eq!(
        files,
        2 * scenes.len() - passed + references,
        "one file per source image"
    );
    let dom2 = Command::new(browser)
        .args([
            "--headless",
            "--disable-gpu",
            "--no-sandbox",
            "--virtual-time-budget=10000",
            "--allow-file-access-from-files",
            "--dump-dom",
            &format!("file://{}", index.display()),
        ])
        .output()
        .expect("run chromium");
    let dom2 = String::from_utf8_lossy(&dom2.stdout);
    assert_eq!(dom2.matches("<img ").count(), imgs);
    assert!(dom2.contains(&format!("data-images=\"{imgs}\"")));
    assert!(
        dom2.contains("data-images-broken=\"0\""),
        "an image of the folder report did not load"
    );

    // A screenshot: the page draws (not blank): many colours, no colour taking it all.
    let shot = out.join("report.png");
    let o = Command::new(browser)
        .args([
            "--headless",
            "--disable-gpu",
            "--no-sandbox",
            "--hide-scrollbars",
            &format!("--screenshot={}", shot.display()),
            "--window-size=1200,2000",
            &url,
        ])
        .output()
        .expect("run chromium");
    assert!(shot.is_file(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(&shot).unwrap().into_rgb8();
    assert_eq!(img.dimensions(), (1200, 2000));
    let mut counts = std::collections::HashMap::new();
    for p in img.pixels() {
        *counts.entry(p.0).or_insert(0usize) += 1;
    }
    let top = counts.values().max().copied().unwrap_or(0);
    assert!(counts.len() > 200, "only {} colours", counts.len());
    assert!(
        (top as f64) < 0.9 * f64::from(1200 * 2000),
        "one colour covers {top} pixels"
    );
    // The sphere renders are in it: pixels of the lecture's background blue.
    let blue = img
        .pixels()
        .filter(|p| {
            let [r, g, b] = p.0;
            (r as i32 - 112).abs() < 6 && (g as i32 - 145).abs() < 6 && (b as i32 - 191).abs() < 6
        })
        .count();
    assert!(blue > 10_000, "{blue} background pixels");
}

/// A hostile class built at test time (links cannot be shipped portably): a shader linked to a
/// secret file of the grader's, one linked to `/proc/self/environ`, a submission folder that is a
/// link to the reference, shaders linked to the reference's, two identical copies and a name with
/// terminal escape codes. Nothing of the secrets may reach any output; the links are refused.
#[test]
#[cfg(unix)]
fn hostile_submissions_never_leak_the_graders_files() {
    use std::os::unix::fs::symlink;
    let _t = turn();
    let base = common::scratch_dir("grade-hostile");
    let class = base.join("class");
    let reference = root().join(REFERENCE);
    let secret = base.join("grader-secret.txt");
    std::fs::write(&secret, "GRADER_SECRET_7f3a9 line one\nsecond line\n").unwrap();
    let copy_of_reference = |dir: &Path| {
        std::fs::create_dir_all(dir).unwrap();
        for f in ["phong.vs", "phong.fs"] {
            std::fs::copy(reference.join(f), dir.join(f)).unwrap();
        }
    };
    let secret_link = class.join("secret_link");
    std::fs::create_dir_all(&secret_link).unwrap();
    std::fs::copy(reference.join("phong.vs"), secret_link.join("phong.vs")).unwrap();
    symlink(&secret, secret_link.join("phong.fs")).unwrap();
    let environ = class.join("environ_link");
    std::fs::create_dir_all(&environ).unwrap();
    std::fs::copy(reference.join("phong.vs"), environ.join("phong.vs")).unwrap();
    symlink("/proc/self/environ", environ.join("phong.fs")).unwrap();
    symlink(&reference, class.join("folder_link")).unwrap();
    let linked = class.join("shaders_linked");
    std::fs::create_dir_all(&linked).unwrap();
    for f in ["phong.vs", "phong.fs"] {
        symlink(reference.join(f), linked.join(f)).unwrap();
    }
    copy_of_reference(&class.join("copy_a"));
    copy_of_reference(&class.join("copy_b"));
    let escape = "esc\u{1b}]0;pwned\u{7}\r\nname";
    copy_of_reference(&class.join(escape));
    let out = base.join("out");
    let gradescope = base.join("gradescope.json");
    let report = base.join("report.html");
    let run_grade = |format: &str| {
        let mut c = Command::new(common::bin());
        c.arg("grade")
            .arg(&class)
            .arg("--reference")
            .arg(&reference)
            .arg("--out")
            .arg(&out)
            .args(COMMON)
            .args(["--format", format, "--gradescope"])
            .arg(&gradescope)
            .arg("--report")
            .arg(&report)
            .env("NO_COLOR", "1")
            .env("GRADER_TOKEN", "GRADER_SECRET_ENV_51c2")
            .current_dir(root());
        run(c)
    };
    let o = run_grade("json");
    let doc = json_of(&o);
    for name in [
        "secret_link",
        "environ_link",
        "folder_link",
        "shaders_linked",
    ] {
        let s = submission(&doc, name);
        assert_eq!(s["status"], "error", "{name}: {s}");
        assert!(
            s["message"].as_str().unwrap().contains("link"),
            "{name}: {}",
            s["message"]
        );
    }
    assert!(submission(&doc, "secret_link")["message"]
        .as_str()
        .unwrap()
        .contains("`phong.fs` is a link to a file outside the submission"));
    for name in ["copy_a", "copy_b", escape] {
        assert_eq!(submission(&doc, name)["status"], "pass", "{name}");
    }
    let identical = &doc["summary"]["identical"];
    assert_eq!(identical.as_array().unwrap().len(), 1, "{identical}");
    let group: Vec<&str> = identical[0]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(group, ["copy_a", "copy_b", escape]);
    assert_eq!(
        doc["summary"]["same_as_reference"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    // No secret in anything written or printed.
    let human = run_grade("human");
    let mut texts = vec![
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        String::from_utf8_lossy(&human.stdout).into_owned(),
        String::from_utf8_lossy(&human.stderr).into_owned(),
    ];
    fn walk(dir: &Path, texts: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, texts);
            } else {
                texts.push(String::from_utf8_lossy(&std::fs::read(&p).unwrap()).into_owned());
            }
        }
    }
    walk(&out, &mut texts);
    texts.push(std::fs::read_to_string(&gradescope).unwrap());
    texts.push(std::fs::read_to_string(&report).unwrap());
    for t in &texts {
        assert!(!t.contains("GRADER_SECRET"), "a secret leaked:\n{t}");
        assert!(!t.contains("grader-secret.txt"), "the target's path leaked");
    }
    // The terminal table escapes control characters in names.
    let table = String::from_utf8_lossy(&human.stdout);
    assert!(
        !table.contains('\u{1b}') && table.contains("esc\\e]0;pwned"),
        "{table}"
    );
    let notes = String::from_utf8_lossy(&human.stderr);
    assert!(
        notes.contains("note: identical sources: copy_a, copy_b"),
        "{notes}"
    );
}

/// A class renamed in other courses' styles (`fixtures/class-renamed`): by default (names, as
/// the course's host binds) every submission is an `unbound-uniform` error; `--bind roles`
/// binds each by its own roles and gives the verdicts and terms the course-named originals get.
#[test]
fn renamed_class_with_bind_roles_gets_the_originals_verdicts() {
    let (original, _, _) = full_run();
    let _t = turn();
    let renamed = "fixtures/class-renamed/submissions";
    let out = common::scratch_dir("grade-renamed-names");
    let by_names = json_of(&run(grade_cmd(renamed, &out, &["--format", "json"])));
    for s in by_names["submissions"].as_array().unwrap() {
        assert_eq!(s["status"], "error", "{}: by names", s["name"]);
        assert_eq!(s["bound_by"], "names");
        assert!(
            s["diagnostics"]
                .as_array()
                .unwrap()
                .iter()
                .any(|d| d["code"] == "unbound-uniform"),
            "{}",
            s["name"]
        );
    }
    let out = common::scratch_dir("grade-renamed-roles");
    let by_roles = json_of(&run(grade_cmd(
        renamed,
        &out,
        &["--format", "json", "--bind", "roles"],
    )));
    let subs = by_roles["submissions"].as_array().unwrap();
    assert_eq!(subs.len(), 5);
    for s in subs {
        let name = s["name"].as_str().unwrap();
        let o = submission(original, name);
        assert_eq!(s["bound_by"], "roles");
        assert_eq!(s["status"], o["status"], "{name}: {}", s["message"]);
        let verdicts = |x: &Value| -> Vec<(String, String)> {
            x["terms"]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| (t["term"].to_string(), t["verdict"].to_string()))
                .collect()
        };
        assert_eq!(verdicts(s), verdicts(o), "{name}: terms");
        let passed = |x: &Value| -> Vec<bool> {
            x["scenes"]
                .as_array()
                .unwrap()
                .iter()
                .map(|sc| sc["passed"].as_bool().unwrap())
                .collect()
        };
        assert_eq!(passed(s), passed(o), "{name}: scenes");
    }
}
