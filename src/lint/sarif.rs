//! SARIF 2.1.0 output (what GitHub code scanning reads), and the JSON and human renderings of a
//! lint run.
//!
//! In: the [`SourceDb`] and the diagnostics of `check` plus the lint [`Finding`]s. Out: one
//! SARIF log with one run: `tool.driver` (name, version, informationUri, every rule with
//! `shortDescription`, `help` and its default level), one result per diagnostic (`ruleId`,
//! `ruleIndex`, `level`, `message.text`, the primary location with a region of 1-based lines and
//! columns, end column exclusive, columns in Unicode code points; labels as `relatedLocations`;
//! the evidence under `properties`). Paths become relative URIs with forward slashes.

use serde_json::{json, Value};

use super::{Finding, RULES};
use crate::diagnostics::{self, Diagnostic, Severity, SourceDb, Span};

pub(crate) const SCHEMA: &str = "https://json.schemastore.org/sarif-2.1.0.json";

/// Short descriptions of `check`'s codes, for the SARIF rule table.
const CHECK_CODES: &[(&str, &str)] = &[
    ("syntax", "The shader does not parse."),
    ("undeclared", "A name is used but not declared."),
    ("type", "A type error."),
    ("invalid", "naga's validator rejects the module."),
    ("version", "An unsupported #version or profile."),
    ("location", "A missing or conflicting location."),
    (
        "varying-mismatch",
        "A fragment input the vertex stage does not write, or writes differently.",
    ),
    (
        "uniform-type-mismatch",
        "A uniform declared with different types in the two stages.",
    ),
    ("uniform-initializer", "A uniform with an initializer."),
    ("encoding", "The file is not UTF-8."),
    ("too-large", "The file is too large."),
    ("spirv", "The SPIR-V binary cannot be read."),
    ("io", "A file or folder cannot be read."),
    ("internal", "naga panicked (a bug in naga or shadecheck)."),
    ("unsupported", "A construct naga's reader does not support."),
    ("recursion", "A function calls itself."),
];

fn information_uri() -> &'static str {
    match env!("CARGO_PKG_REPOSITORY") {
        "" => "https://crates.io/crates/shadecheck",
        repo => repo,
    }
}

fn level(s: Severity) -> &'static str {
    match s {
        Severity::Error => "error",
        Severity::Warning => "warning",
        Severity::Note => "note",
    }
}

/// A relative URI reference for a path (forward slashes, reserved bytes percent-encoded).
pub fn uri(path: &std::path::Path) -> String {
    let s = path.to_string_lossy().replace('\\', "/");
    let mut out = String::with_capacity(s.len());
    for b in s.bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'.' | b'_' | b'~' | b'/' => {
                out.push(b as char)
            }
            _ => out.push_str(&format!("%{b:02X}")),
        }
    }
    if path.is_absolute() {
        format!("file://{out}")
    } else {
        out
    }
}

fn location(db: &SourceDb, span: &Span, message: Option<&str>) -> Value {
    let (sl, sc) = db.line_col(span.file, span.range.start);
    let (el, ec) = db.line_col(span.file, span.range.end.max(span.range.start));
    let mut loc = json!({
        "physicalLocation": {
            "artifactLocation": { "uri": uri(db.path(span.file)) },
            "region": { "startLine": sl, "startColumn": sc, "endLine": el, "endColumn": ec },
        }
    });
    if let Some(m) = message.filter(|m| !m.is_empty()) {
        loc["message"] = json!({ "text": m });
    }
    loc
}

fn message(d: &Diagnostic) -> String {
    let mut text = d.message.clone();
    for n in &d.notes {
        text.push('\n');
        text.push_str(n);
    }
    if let Some(h) = &d.help {
        text.push_str("\nhelp: ");
        text.push_str(h);
    }
    text
}

/// The SARIF log of `check` diagnostics and lint findings.
pub fn to_sarif(db: &SourceDb, check: &[Diagnostic], findings: &[Finding]) -> Value {
    let mut rules: Vec<Value> = RULES
        .iter()
        .map(|r| {
            json!({
                "id": r.code,
                "name": r.code,
                "shortDescription": { "text": r.summary },
                "help": { "text": r.help },
                "defaultConfiguration": { "level": if r.code == "shading-stage" { "note" } else { "warning" } },
            })
        })
        .collect();
    let mut ids: Vec<String> = RULES.iter().map(|r| r.code.to_string()).collect();
    let items: Vec<(&Diagnostic, Vec<Value>)> = check
        .iter()
        .map(|d| (d, Vec::new()))
        .chain(findings.iter().map(|f| {
            let ev = f.evidence.iter().map(evidence_json).collect();
            (&f.diagnostic, ev)
        }))
        .collect();
    let mut results = Vec::new();
    for (d, evidence) in &items {
        let index = match ids.iter().position(|c| c == d.code) {
            Some(i) => i,
            None => {
                let summary = CHECK_CODES.iter().find(|(c, _)| *c == d.code).map_or_else(
                    || format!("shadecheck diagnostic `{}`.", d.code),
                    |(_, s)| s.to_string(),
                );
                rules.push(json!({
                    "id": d.code,
                    "name": d.code,
                    "shortDescription": { "text": summary },
                    "help": { "text": "See the message and its help line." },
                    "defaultConfiguration": { "level": level(d.severity) },
                }));
                ids.push(d.code.to_string());
                ids.len() - 1
            }
        };
        let mut r = json!({
            "ruleId": d.code,
            "ruleIndex": index,
            "level": level(d.severity),
            "message": { "text": message(d) },
        });
        let locations: Vec<Value> = match (&d.primary, d.file, &d.path) {
            (Some(p), _, _) => vec![location(db, p, None)],
            (None, Some(f), _) => vec![json!({
                "physicalLocation": { "artifactLocation": { "uri": uri(db.path(f)) } }
            })],
            (None, None, Some(p)) => vec![json!({
                "physicalLocation": { "artifactLocation": { "uri": uri(p) } }
            })],
            _ => Vec::new(),
        };
        if !locations.is_empty() {
            r["locations"] = Value::Array(locations);
        }
        if !d.labels.is_empty() {
            let related: Vec<Value> = d
                .labels
                .iter()
                .enumerate()
                .map(|(i, l)| {
                    let mut v = location(db, &l.span, Some(&l.message));
                    v["id"] = json!(i);
                    v
                })
                .collect();
            r["relatedLocations"] = Value::Array(related);
        }
        if !evidence.is_empty() {
            r["properties"] = json!({ "evidence": evidence });
        }
        results.push(r);
    }
    json!({
        "$schema": SCHEMA,
        "version": "2.1.0",
        "runs": [{
            "tool": {
                "driver": {
                    "name": "shadecheck",
                    "version": env!("CARGO_PKG_VERSION"),
                    "informationUri": information_uri(),
                    "rules": rules,
                }
            },
            "columnKind": "unicodeCodePoints",
            "results": results,
        }]
    })
}

/// `{"diagnostics": [...]}` as `check --format json` writes it; lint diagnostics also carry
/// `{"kind", "summary"}`, plus `perturbation` and `change` for a probe.
fn evidence_json(e: &super::Evidence) -> Value {
    match e {
        super::Evidence::Probe(p) => json!({
            "kind": e.kind(),
            "summary": e.summary(),
            "perturbation": p.perturbation,
            "change": p.change,
        }),
        super::Evidence::Static(_) => json!({ "kind": e.kind(), "summary": e.summary() }),
    }
}

/// `"evidence": [{"kind", "summary"}]`.
pub fn to_json(db: &SourceDb, check: &[Diagnostic], findings: &[Finding]) -> Value {
    let mut all: Vec<Diagnostic> = check.to_vec();
    all.extend(findings.iter().map(|f| f.diagnostic.clone()));
    let mut v = diagnostics::to_json_value(db, &all);
    if let Some(list) = v["diagnostics"].as_array_mut() {
        for (i, f) in findings.iter().enumerate() {
            if let Some(d) = list.get_mut(check.len() + i) {
                d["evidence"] = Value::Array(f.evidence.iter().map(evidence_json).collect());
            }
        }
    }
    v
}

/// rustc-style text: `check`'s diagnostics, then the findings with their evidence as notes.
pub fn to_human(db: &SourceDb, check: &[Diagnostic], findings: &[Finding], color: bool) -> String {
    let mut all: Vec<Diagnostic> = check.to_vec();
    all.extend(findings.iter().map(Finding::to_diagnostic));
    diagnostics::render_human(db, &all, color)
}
