//! Corpus-driven tests of the lighting lints.
//!
//! `fixtures/lint/<case>/` holds one program and `expected.toml` (`codes = [...]`, the lint codes
//! it must get, empty for a correct program; `shading = "vertex" | "fragment"` for the
//! `shading-stage` note; an optional `profile.toml` beside it is the binding profile). The corpus
//! test computes precision and recall per code and fails if a correct program gets any lint or if
//! a code is never found. Snapshots of `lint --static` for every case are under `snapshots/lint/`.
//! The reference shaders in `shaders/` must be clean; SARIF output is checked against the
//! properties the SARIF 2.1.0 schema requires.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde_json::Value;
use shadecheck::diagnostics::{Diagnostic, SourceDb};
use shadecheck::lint::{self, Finding, LintOptions};
use shadecheck::render::Profile;
use shadecheck::source::{self, LoadOptions};
use shadecheck::{check, front};

struct Case {
    name: String,
    dir: PathBuf,
    codes: BTreeSet<String>,
    probe_only: BTreeSet<String>,
    shading: Option<String>,
    profile: Option<PathBuf>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Expected {
    codes: Vec<String>,
    shading: Option<String>,
    /// Codes only the render probes can find (the IR looks right; the image does not).
    #[serde(default)]
    probe_only: Vec<String>,
}

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/lint")
}

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(corpus()).expect("fixtures/lint") {
        let dir = entry.expect("entry").path();
        if !dir.is_dir() {
            continue;
        }
        let text = std::fs::read_to_string(dir.join("expected.toml"))
            .unwrap_or_else(|e| panic!("{}: expected.toml: {e}", dir.display()));
        let e: Expected = toml::from_str(&text)
            .unwrap_or_else(|e| panic!("{}: expected.toml: {e}", dir.display()));
        for c in &e.codes {
            assert!(
                lint::is_lint_code(c),
                "{}: unknown code `{c}`",
                dir.display()
            );
        }
        let profile = dir.join("profile.toml");
        out.push(Case {
            name: dir.file_name().unwrap().to_string_lossy().into_owned(),
            codes: e.codes.into_iter().collect(),
            probe_only: e.probe_only.into_iter().collect(),
            shading: e.shading,
            profile: profile.is_file().then_some(profile),
            dir,
        });
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}

/// Builds and lints one program through the library.
fn lint_program(
    dir: &Path,
    profile: Option<&Path>,
    opts: &LintOptions,
) -> (SourceDb, Vec<Diagnostic>, Vec<Finding>) {
    let profile = profile.map_or_else(Profile::default, |p| Profile::load(p).expect("profile"));
    let mut db = SourceDb::new();
    let (programs, mut diags) =
        source::load_programs(&mut db, &[dir.to_path_buf()], &LoadOptions::default());
    let mut findings = Vec::new();
    for p in &programs {
        let (program, d) = front::build(&db, p);
        diags.extend(d);
        if let Some(program) = program {
            diags.extend(check::link(&program));
            findings.extend(lint::lint(&db, &program, &profile, opts));
        }
    }
    (db, diags, findings)
}

fn lint_codes(findings: &[Finding]) -> BTreeSet<String> {
    findings
        .iter()
        .filter(|f| lint::is_lint_finding(&f.diagnostic))
        .map(|f| f.code().to_string())
        .collect()
}

#[derive(Default)]
struct Tally {
    tp: usize,
    fp: usize,
    fn_: usize,
    /// True findings a render probe confirmed.
    probe: usize,
}

/// Whether a probe confirmed the finding (not just looked and disagreed).
fn probe_confirmed(f: &Finding) -> bool {
    f.evidence.iter().any(|e| {
        matches!(e, lint::Evidence::Probe(_)) && !e.summary().starts_with("probe (not confirmed)")
    })
}

#[test]
fn corpus_precision_and_recall_static() {
    corpus_precision_and_recall(&LintOptions { static_only: true });
}

/// With the render probes: the same bar (no lint on a correct program, every code found), and
/// the probes confirm findings of every code they test.
#[test]
fn corpus_precision_and_recall_with_probes() {
    let tally = corpus_precision_and_recall(&LintOptions { static_only: false });
    for code in [
        "missing-specular",
        "missing-attenuation",
        "mixed-spaces",
        "normal-matrix",
        "unclamped-pow",
        "unclamped-diffuse",
    ] {
        assert!(tally[code].probe > 0, "no probe confirmed any `{code}`");
    }
}

fn corpus_precision_and_recall(opts: &LintOptions) -> BTreeMap<&'static str, Tally> {
    let cases = cases();
    assert!(cases.len() >= 40, "the corpus has {} cases", cases.len());
    let mut tally: BTreeMap<&str, Tally> = lint::RULES
        .iter()
        .map(|r| (r.code, Tally::default()))
        .collect();
    let mut false_alarms = Vec::new();
    let mut mismatches = Vec::new();
    let mut probe_only_missed = Vec::new();
    let mut total = std::time::Duration::ZERO;
    for case in &cases {
        let t = std::time::Instant::now();
        let (db, diags, findings) = lint_program(&case.dir, case.profile.as_deref(), opts);
        total += t.elapsed();
        let errors: Vec<&Diagnostic> = diags.iter().filter(|d| d.is_error()).collect();
        assert!(
            errors.is_empty(),
            "{}: the fixture does not build:\n{}",
            case.name,
            shadecheck::diagnostics::render_human(&db, &diags, false)
        );
        let got = lint_codes(&findings);
        let expected: BTreeSet<String> = if opts.static_only {
            case.codes.difference(&case.probe_only).cloned().collect()
        } else {
            case.codes.clone()
        };
        // The note: "vertex", "fragment" or none.
        let stage = findings
            .iter()
            .find(|f| f.code() == "shading-stage")
            .map(|f| {
                if f.diagnostic.message.contains("both stages") {
                    "both"
                } else if f.diagnostic.message.contains("per vertex") {
                    "vertex"
                } else {
                    "fragment"
                }
            });
        let t = tally.get_mut("shading-stage").unwrap();
        match (case.shading.as_deref(), stage) {
            (Some(e), Some(g)) if e == g => t.tp += 1,
            (Some(_), Some(_)) => {
                t.fp += 1;
                t.fn_ += 1;
            }
            (Some(_), None) => t.fn_ += 1,
            (None, Some(_)) => t.fp += 1,
            (None, None) => {}
        }
        for r in lint::RULES.iter().filter(|r| r.code != "shading-stage") {
            let (e, g) = (case.codes.contains(r.code), got.contains(r.code));
            let t = tally.get_mut(r.code).unwrap();
            if e && findings
                .iter()
                .any(|f| f.code() == r.code && probe_confirmed(f))
            {
                t.probe += 1;
            }
            match (e, g) {
                (true, true) => t.tp += 1,
                (false, true) => t.fp += 1,
                (true, false) => t.fn_ += 1,
                (false, false) => {}
            }
        }
        if case.codes.is_empty() && !got.is_empty() {
            false_alarms.push(format!("{}: {got:?}", case.name));
        }
        if got != expected || case.shading.as_deref() != stage {
            mismatches.push(format!(
                "{}: expected {expected:?} (shading {:?}), got {got:?} (shading {stage:?})",
                case.name, case.shading
            ));
        }
        if !opts.static_only {
            for c in &case.probe_only {
                if !got.contains(c) {
                    probe_only_missed.push(format!("{}: {c}", case.name));
                }
            }
        }
    }
    println!(
        "evidence: {}",
        if opts.static_only {
            "static"
        } else {
            "static + probes"
        }
    );
    println!(
        "{:<22} {:>4} {:>4} {:>4} {:>9} {:>7} {:>6}",
        "code", "tp", "fp", "fn", "precision", "recall", "probe"
    );
    let mut never_found = Vec::new();
    for (code, t) in &tally {
        let p = if t.tp + t.fp == 0 {
            1.0
        } else {
            t.tp as f64 / (t.tp + t.fp) as f64
        };
        let r = if t.tp + t.fn_ == 0 {
            0.0
        } else {
            t.tp as f64 / (t.tp + t.fn_) as f64
        };
        println!(
            "{code:<22} {:>4} {:>4} {:>4} {p:>9.2} {r:>7.2} {:>6}",
            t.tp, t.fp, t.fn_, t.probe
        );
        if t.tp == 0 {
            never_found.push(*code);
        }
    }
    println!(
        "{} programs, {:.3} ms per program (build + lint, this profile)",
        cases.len(),
        total.as_secs_f64() * 1e3 / cases.len() as f64
    );
    for m in &mismatches {
        println!("mismatch: {m}");
    }
    assert!(
        false_alarms.is_empty(),
        "lints on correct programs: {false_alarms:#?}"
    );
    assert!(
        never_found.is_empty(),
        "codes with recall 0: {never_found:?}"
    );
    assert!(
        probe_only_missed.is_empty(),
        "cases only the probes can find, missed: {probe_only_missed:?}"
    );
    tally
}

#[test]
fn lint_output_of_every_case() {
    let mut settings = insta::Settings::clone_current();
    settings.set_snapshot_path("../snapshots/lint");
    settings.set_prepend_module_to_snapshot(false);
    settings.bind(|| {
        insta::glob!("../fixtures/lint", "*", |dir| {
            if !dir.is_dir() || dir.file_name().is_some_and(|n| n == "lint") {
                return; // the glob also matches its base folder
            }
            let rel = common::rel(dir);
            let profile = dir.join("profile.toml");
            let profile_rel = common::rel(&profile);
            let mut args = vec!["lint", "--static", rel.as_str()];
            if profile.is_file() {
                args.extend(["--profile", profile_rel.as_str()]);
            }
            insta::assert_snapshot!("lint", common::transcript(&args));
        });
    });
}

/// The reference shaders are correct programs: no lint. The lecture's demo (`gouraud_demo`) is
/// the one exception, by design: its `Specular()` is the lecture's stub returning zero.
#[test]
fn reference_shaders_are_clean() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut programs: Vec<PathBuf> = Vec::new();
    for sub in ["glsl", "wgsl"] {
        for e in std::fs::read_dir(root.join(sub)).expect("shaders") {
            programs.push(e.expect("entry").path());
        }
    }
    programs.sort();
    assert!(programs.len() >= 12);
    for p in programs {
        let (db, diags, findings) = lint_program(&p, None, &LintOptions::default());
        assert!(
            !diags.iter().any(Diagnostic::is_error),
            "{}: {}",
            p.display(),
            shadecheck::diagnostics::render_human(&db, &diags, false)
        );
        let got = lint_codes(&findings);
        let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
        let expected: BTreeSet<String> = if stem == "gouraud_demo" {
            ["missing-specular".to_string()].into()
        } else {
            BTreeSet::new()
        };
        assert_eq!(got, expected, "{}", p.display());
        assert!(
            findings.iter().any(|f| f.code() == "shading-stage"),
            "{}: no shading-stage note",
            p.display()
        );
    }
}

#[test]
fn exit_codes() {
    let clean = common::run(&["lint", "--static", "fixtures/lint/ok_phong_view_helpers"]);
    assert_eq!(
        clean.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&clean.stdout)
    );
    let broken = common::run(&["lint", "--static", "fixtures/lint/unclamped_pow_reflect"]);
    assert_eq!(broken.status.code(), Some(1));
    let missing = common::run(&["lint", "--static", "fixtures/lint/no_such_program"]);
    assert_eq!(missing.status.code(), Some(2));
}

#[test]
fn json_output_has_evidence() {
    let out = common::run(&[
        "lint",
        "--static",
        "--format",
        "json",
        "fixtures/lint/missing_specular_dropped",
    ]);
    let v: Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    let d = v["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["code"] == "missing-specular")
        .expect("missing-specular");
    assert_eq!(d["severity"], "warning");
    assert_eq!(
        d["file"],
        "fixtures/lint/missing_specular_dropped/shader.fs"
    );
    assert_eq!(d["evidence"][0]["kind"], "static");
    assert!(d["line"].as_u64().unwrap() > 0);
    assert_eq!(
        d["evidence"].as_array().unwrap().len(),
        1,
        "--static adds no probe"
    );

    // Without --static the render probe confirms it: Ks -> 0 changes no pixel.
    let out = common::run(&[
        "lint",
        "--format",
        "json",
        "fixtures/lint/missing_specular_dropped",
    ]);
    let v: Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    let d = v["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["code"] == "missing-specular")
        .expect("missing-specular")
        .clone();
    let kinds: Vec<&str> = d["evidence"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["static", "probe"], "{d:#}");
    assert!(d["evidence"][1]["summary"]
        .as_str()
        .unwrap()
        .contains("changes no pixel"));
}

// ---- SARIF -------------------------------------------------------------------------------------

fn req<'a>(v: &'a Value, key: &str, at: &str) -> &'a Value {
    v.get(key)
        .unwrap_or_else(|| panic!("SARIF: `{at}` lacks the required property `{key}`"))
}

fn positive_int(v: &Value, key: &str, at: &str) -> u64 {
    let n = req(v, key, at)
        .as_u64()
        .unwrap_or_else(|| panic!("SARIF: `{at}.{key}` is not a non-negative integer"));
    assert!(n >= 1, "SARIF: `{at}.{key}` must be >= 1");
    n
}

fn message(v: &Value, at: &str) {
    let m = req(v, "message", at);
    assert!(
        m.get("text").is_some_and(Value::is_string) || m.get("id").is_some_and(Value::is_string),
        "SARIF: `{at}.message` needs `text` or `id`"
    );
}

fn location(l: &Value, at: &str) {
    if let Some(p) = l.get("physicalLocation") {
        let a = req(p, "artifactLocation", at);
        let uri = req(a, "uri", at).as_str().expect("uri is a string");
        assert!(
            !uri.contains('\\') && !uri.contains(' '),
            "SARIF: `{uri}` is not a URI reference"
        );
        if let Some(r) = p.get("region") {
            let sl = positive_int(r, "startLine", at);
            let sc = positive_int(r, "startColumn", at);
            let el = positive_int(r, "endLine", at);
            let ec = positive_int(r, "endColumn", at);
            assert!(
                el > sl || (el == sl && ec >= sc),
                "SARIF: `{at}` region ends before it starts"
            );
        }
    }
    if let Some(m) = l.get("message") {
        assert!(
            m.get("text").is_some_and(Value::is_string),
            "SARIF: `{at}.message.text`"
        );
    }
}

/// The required properties and value constraints of the SARIF 2.1.0 schema for what we emit,
/// plus what GitHub code scanning relies on (ruleIndex pointing at the rule with that id).
fn validate_sarif(v: &Value) -> usize {
    assert_eq!(req(v, "version", "sarifLog"), "2.1.0");
    assert!(req(v, "$schema", "sarifLog")
        .as_str()
        .unwrap()
        .starts_with("https://"));
    let runs = req(v, "runs", "sarifLog")
        .as_array()
        .expect("runs is an array");
    assert!(!runs.is_empty());
    let mut results_seen = 0;
    for run in runs {
        let driver = req(req(run, "tool", "run"), "driver", "run.tool");
        assert!(req(driver, "name", "driver").is_string());
        let info = req(driver, "informationUri", "driver").as_str().unwrap();
        assert!(
            info.contains("://"),
            "informationUri `{info}` is not an absolute URI"
        );
        let rules = req(driver, "rules", "driver").as_array().expect("rules");
        let mut ids = BTreeSet::new();
        for (i, r) in rules.iter().enumerate() {
            let at = format!("rules[{i}]");
            let id = req(r, "id", &at).as_str().expect("id is a string");
            assert!(ids.insert(id.to_string()), "duplicate rule id {id}");
            for key in ["shortDescription", "help"] {
                assert!(
                    req(req(r, key, &at), "text", &at).is_string(),
                    "{at}.{key}.text"
                );
            }
            if let Some(c) = r.get("defaultConfiguration") {
                let l = c["level"].as_str().unwrap();
                assert!(["none", "note", "warning", "error"].contains(&l));
            }
        }
        if let Some(k) = run.get("columnKind") {
            assert!(["utf16CodeUnits", "unicodeCodePoints"].contains(&k.as_str().unwrap()));
        }
        for (i, r) in req(run, "results", "run")
            .as_array()
            .expect("results")
            .iter()
            .enumerate()
        {
            let at = format!("results[{i}]");
            message(r, &at);
            let id = req(r, "ruleId", &at).as_str().unwrap();
            let index = req(r, "ruleIndex", &at).as_u64().unwrap() as usize;
            assert_eq!(
                rules[index]["id"], id,
                "{at}: ruleIndex points at another rule"
            );
            let level = req(r, "level", &at).as_str().unwrap();
            assert!(["none", "note", "warning", "error"].contains(&level));
            for l in r["locations"].as_array().into_iter().flatten() {
                location(l, &at);
            }
            for l in r["relatedLocations"].as_array().into_iter().flatten() {
                location(l, &at);
                assert!(
                    l["id"].as_u64().is_some(),
                    "{at}: relatedLocations need an id"
                );
            }
            results_seen += 1;
        }
    }
    results_seen
}

#[test]
fn sarif_output_is_valid() {
    let out = common::run(&[
        "lint",
        "--static",
        "--format",
        "sarif",
        "fixtures/lint/combo_gouraud_student",
        "fixtures/lint/mixed_spaces_light_pos_world",
        "fixtures/lint/ok_spot_wgsl_select",
        "fixtures/programs/syntax_error",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let v: Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    let n = validate_sarif(&v);
    assert!(n >= 5, "{n} results");
    let results = v["runs"][0]["results"].as_array().unwrap();
    let pow = results
        .iter()
        .find(|r| r["ruleId"] == "unclamped-pow")
        .expect("an unclamped-pow result");
    assert_eq!(pow["level"], "warning");
    let loc = &pow["locations"][0]["physicalLocation"];
    assert_eq!(
        loc["artifactLocation"]["uri"],
        "fixtures/lint/combo_gouraud_student/shader.vs"
    );
    assert!(loc["region"]["startLine"].as_u64().unwrap() > 1);
    assert_eq!(pow["properties"]["evidence"][0]["kind"], "static");
    // `check`'s findings are in the same log.
    assert!(results
        .iter()
        .any(|r| r["ruleId"] == "syntax" && r["level"] == "error"));
}

#[test]
fn sarif_uris_are_encoded() {
    assert_eq!(lint::sarif::uri(Path::new("a b/c.fs")), "a%20b/c.fs");
    assert_eq!(lint::sarif::uri(Path::new("/x/y.wgsl")), "file:///x/y.wgsl");
}
