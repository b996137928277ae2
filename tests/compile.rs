//! "Compiles" means one thing everywhere: for every program of the binding and program corpora
//! (`fixtures/bindings/`, but the manifest cases, which need `--host`, and `fixtures/programs/`),
//! `shadecheck check --format json`, `grade`'s result for that program as a submission and
//! `watch`/`preview`'s build (`live::Session`) report the same diagnostics, lint findings aside
//! (grade keeps those apart, `check` does not lint). Before `shadecheck::compile`, grade ran no
//! binding checks, so a block declared differently in two stages graded as compiling.

mod common;

use std::path::{Path, PathBuf};

use serde_json::Value;
use shadecheck::grade::{self, Job, OutDir};
use shadecheck::live::Session;
use shadecheck::render::Profile;

/// The corpus, as paths relative to the package root (the tests' working folder), so every
/// diagnostic names its files the same way.
fn corpus() -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    for corpus in ["fixtures/bindings", "fixtures/programs"] {
        let mut these: Vec<PathBuf> = std::fs::read_dir(corpus)
            .expect("corpus folder")
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_dir())
            .filter(|p| {
                !p.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with("manifest_")
            })
            .collect();
        these.sort();
        dirs.extend(these);
    }
    assert!(dirs.len() > 20, "corpus missing: {dirs:?}");
    dirs
}

/// A job grading against nothing: no scene, so grading stops after the check and the lint.
fn empty_job() -> (Job, Vec<u8>) {
    let json = serde_json::json!({
        "format": 1,
        "version": "test",
        "reference": "none",
        "reference_kind": "images",
        "light_kinds": [],
        "scenes": [],
        "skipped": [],
        "size": null,
        "config": {},
        "timeout_s": 10.0,
        "reference_hash": "",
    });
    let bytes = serde_json::to_vec(&json).unwrap();
    (serde_json::from_slice(&bytes).expect("a job"), bytes)
}

fn not_lint(d: &&Value) -> bool {
    let code = d["code"].as_str().unwrap_or_default();
    !shadecheck::lint::RULES.iter().any(|r| r.code == code)
}

fn check_diagnostics(dir: &Path) -> Vec<Value> {
    let out = common::run(&["check", &dir.to_string_lossy(), "--format", "json"]);
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{}: check printed no JSON ({e}):\n{}",
            dir.display(),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    doc["diagnostics"].as_array().expect("diagnostics").clone()
}

fn grade_diagnostics(dir: &Path, job: &Job, job_json: &[u8], out: &OutDir) -> Vec<Value> {
    let name = dir.file_name().unwrap().to_string_lossy().to_string();
    let r = grade::one::grade(job, job_json, &name, dir, out, &mut |_| {})
        .unwrap_or_else(|e| panic!("{}: grade failed: {e}", dir.display()));
    r.diagnostics
}

fn live_diagnostics(dir: &Path) -> Vec<Value> {
    let s = Session::open(dir, None, Profile::default())
        .unwrap_or_else(|e| panic!("{}: watch cannot open it: {e}", dir.display()));
    let all = s
        .build()
        .diagnostics
        .as_array()
        .expect("diagnostics")
        .clone();
    all.iter().filter(not_lint).cloned().collect()
}

#[test]
fn check_grade_and_watch_report_the_same_diagnostics() {
    let (job, job_json) = empty_job();
    let out = OutDir::new(common::scratch_dir("compile-grade"));
    let mut differ = Vec::new();
    let mut mismatch_seen = false;
    for dir in corpus() {
        let check = check_diagnostics(&dir);
        mismatch_seen |= check.iter().any(|d| d["code"] == "uniform-type-mismatch");
        let grade = grade_diagnostics(&dir, &job, &job_json, &out);
        let live = live_diagnostics(&dir);
        for (who, got) in [("grade", &grade), ("watch", &live)] {
            if *got != check {
                differ.push(format!(
                    "{}: {who} reports\n{}\nbut check reports\n{}",
                    dir.display(),
                    serde_json::to_string_pretty(got).unwrap(),
                    serde_json::to_string_pretty(&check).unwrap()
                ));
            }
        }
    }
    assert!(
        mismatch_seen,
        "the corpus lost its block declared differently in two stages"
    );
    assert!(differ.is_empty(), "{}", differ.join("\n\n"));
}
