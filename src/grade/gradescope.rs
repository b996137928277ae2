//! Gradescope's autograder output, `results.json`.
//!
//! In: a [`SubmissionResult`] and its [`Job`]. Out: the JSON document Gradescope reads from
//! `/autograder/results/results.json`: `{"score", "output", "tests": [{"name", "score",
//! "max_score", "output", "status"}]}`.
//!
//! Rules: one test per scene, worth 1 point, passed or not (so the assignment's maximum is the
//! number of scenes: the assignment's autograder points should be that many); a lint penalty is one
//! more test of 0 points whose score is minus the points it takes; the top-level `score` is the
//! sum, `score × scenes`. A submission that does not compile, times out or crashes has one
//! test per scene at 0 with the reason. Gradescope runs one student at a time: `grade` writes
//! this file per submission (`OUT/submissions/<name>/results.json`); `--gradescope FILE` writes
//! it for a single submission, or an object `{"<name>": results, ...}` for a class.
//!
//! [`results_for`] writes the same document for the student who sees it ([`View`]), as the
//! autograder bundle does (`grade --gradescope-html`, `docs/autograder.md`): each scene's test in
//! Gradescope's `"output_format": "html"` with the diagnosis that scene shows and the student's
//! render beside the reference's (and FLIP's difference where it failed) as PNG data URIs at most
//! [`THUMB_WIDTH`] pixels wide; the submission folder's path (a path of the grading machine)
//! stripped from every text, so a diagnostic names `shader.fs:5:9`; and an optional
//! `visibility`. Nothing of the grader's machine is added: no reference path, no output folder.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::{json, Value};

use super::report::{data_uri, esc, shrunk_png};
use super::{round4, Job, OutDir, Status, SubmissionResult, Verdict};

/// Largest width of an image in a student's `results.json` (about 5-15 KB per image as PNG).
pub(crate) const THUMB_WIDTH: u32 = 128;

/// Gradescope's visibility values for a result or a test.
pub const VISIBILITIES: [&str; 4] = ["visible", "hidden", "after_due_date", "after_published"];

/// How [`results_for`] writes the document for the student.
#[derive(Debug, Clone, Copy, Default)]
pub struct View<'a> {
    /// HTML tests with images, read from this output folder; plain text when `None`.
    pub html: Option<&'a OutDir>,
    /// The submission's folder as it was graded: stripped from paths in every text.
    pub submission_dir: Option<&'a Path>,
    /// One of [`VISIBILITIES`], written on the result and on every test.
    pub visibility: Option<&'a str>,
}

/// `text` with the submission folder's path taken out: `DIR/shader.fs` becomes `shader.fs`,
/// `DIR` alone "the submission". Both the path as given and its canonical form are removed.
pub(crate) fn strip_dir(text: &str, dir: Option<&Path>) -> String {
    let Some(dir) = dir else {
        return text.to_string();
    };
    let mut forms = vec![dir.display().to_string()];
    if let Ok(c) = dir.canonicalize() {
        forms.push(c.display().to_string());
    }
    forms.retain(|f| !f.is_empty() && f != "/" && f != ".");
    // Longest first, so a canonical path that extends the given one is removed whole.
    forms.sort_by_key(|f| std::cmp::Reverse(f.len()));
    let mut out = text.to_string();
    for f in &forms {
        out = out.replace(&format!("{f}/"), "");
    }
    for f in &forms {
        out = out.replace(f.as_str(), "the submission");
    }
    out
}

fn scene_output(r: &SubmissionResult, job: &Job, scene: &str) -> String {
    let t = &job.config.thresholds;
    match r.scenes.iter().find(|s| s.scene == scene) {
        Some(s) => {
            let mut out = format!(
                "mean FLIP {:.4} (limit {}), {} {:.4} (limit {})",
                s.flip_mean,
                t.mean_flip,
                t.percentile.word(),
                t.percentile.of(s),
                t.percentile_flip
            );
            if s.nan_pixels + s.inf_pixels > 0 {
                out.push_str(&format!(
                    ", {} NaN and {} Inf pixels",
                    s.nan_pixels, s.inf_pixels
                ));
            }
            out
        }
        None => match r.status {
            Status::Error => format!("not rendered: {}", r.message),
            Status::Timeout | Status::Crash => format!("not reached: {}", r.message),
            _ => "not rendered".into(),
        },
    }
}

/// An `<img>` of a PNG under the output folder, shrunk; a note in its place when unreadable.
fn thumb(path: &Path, alt: &str, keep_max: bool) -> String {
    match shrunk_png(path, THUMB_WIDTH, keep_max) {
        Ok(png) => format!(
            "<img src=\"{}\" alt=\"{}\" width=\"{THUMB_WIDTH}\">",
            data_uri(&png),
            esc(alt)
        ),
        Err(_) => format!("<i>({} unavailable)</i>", esc(alt)),
    }
}

/// One scene's test output as HTML: the numbers, the terms this scene was read for, the images.
fn scene_html(r: &SubmissionResult, job: &Job, scene: &str, passed: bool, view: &View) -> String {
    let text = |s: &str| esc(&strip_dir(s, view.submission_dir));
    let mut h = format!(
        "<p><b>{}</b>: {}</p>",
        if passed { "passed" } else { "failed" },
        text(&scene_output(r, job, scene))
    );
    // A failed scene shows the diagnosis (the terms found wrong, from the term-isolating
    // scenes): what the student should look at whichever scene shows it.
    let wrong: Vec<_> = r
        .terms
        .iter()
        .filter(|t| t.verdict == Verdict::Wrong)
        .collect();
    if !passed && !wrong.is_empty() {
        h.push_str("<ul>");
        for t in wrong {
            let _ = write!(
                h,
                "<li>{}: {} <i>(from scene {})</i></li>",
                t.term.word(),
                text(&t.message),
                esc(&t.scenes.join(", "))
            );
        }
        h.push_str("</ul>");
    }
    if let (Some(out), Some(s)) = (view.html, r.scenes.iter().find(|s| s.scene == scene)) {
        h.push_str("<table><tr><th>your program</th><th>reference</th>");
        if !passed {
            h.push_str("<th>difference (FLIP)</th>");
        }
        let _ = write!(
            h,
            "</tr><tr><td>{}</td><td>{}</td>",
            thumb(&out.root.join(&s.image), "your program", false),
            thumb(&out.reference_image(scene), "reference", false)
        );
        if let (false, Some(diff)) = (passed, &s.diff) {
            let _ = write!(
                h,
                "<td>{}</td>",
                thumb(&out.root.join(diff), "difference", true)
            );
        }
        h.push_str("</tr></table>");
    }
    h
}

/// The `results.json` of one submission, as course staff read it (plain text, paths kept).
pub fn results(r: &SubmissionResult, job: &Job) -> Value {
    results_for(r, job, &View::default())
}

/// The `results.json` of one submission, written for the student (see [`View`]).
pub fn results_for(r: &SubmissionResult, job: &Job, view: &View) -> Value {
    let strip = |s: &str| strip_dir(s, view.submission_dir);
    let mut tests: Vec<Value> = job
        .scenes
        .iter()
        .map(|spec| {
            let passed = r.scenes.iter().any(|s| s.scene == spec.name && s.passed)
                && matches!(r.status, Status::Pass | Status::Fail);
            let mut t = json!({
                "name": format!("scene {}", spec.name),
                "score": if passed { 1.0 } else { 0.0 },
                "max_score": 1.0,
                "status": if passed { "passed" } else { "failed" },
                "output": strip(&scene_output(r, job, &spec.name)),
            });
            if view.html.is_some() {
                t["output"] = scene_html(r, job, &spec.name, passed, view).into();
                t["output_format"] = "html".into();
            }
            if let Some(v) = view.visibility {
                t["visibility"] = v.into();
            }
            t
        })
        .collect();
    let passed: f64 = tests.iter().filter_map(|t| t["score"].as_f64()).sum();
    if r.penalty > 0.0 && matches!(r.status, Status::Pass | Status::Fail) {
        tests.push(json!({
            "name": "lint penalty",
            "score": round4(-(passed * r.penalty)),
            "max_score": 0.0,
            "status": "failed",
            "output": strip(&r.lint_text),
        }));
        if let (Some(v), Some(t)) = (view.visibility, tests.last_mut()) {
            t["visibility"] = v.into();
        }
    }
    let mut output = format!("status: {}", r.status.word());
    if !r.message.is_empty() {
        output.push_str(&format!("\n{}", r.message));
    }
    for t in &r.terms {
        output.push_str(&format!("\n{}: {}", t.term.word(), t.message));
    }
    if !r.diagnostics_text.is_empty() {
        output.push_str(&format!("\n\n{}", r.diagnostics_text));
    }
    // From the tests, so the score is their sum (r.score is the same share, rounded).
    let total = if matches!(r.status, Status::Pass | Status::Fail) {
        round4(passed * (1.0 - r.penalty))
    } else {
        0.0
    };
    let mut doc = json!({
        "score": total,
        "output": strip(&output),
        "tests": tests,
    });
    if let Some(v) = view.visibility {
        doc["visibility"] = v.into();
    }
    doc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strip_dir_removes_the_submission_folder_from_paths() {
        let dir = Path::new("/autograder/submission");
        let text =
            "error[syntax]\n  ┌─ /autograder/submission/shader.fs:45:34\nin /autograder/submission";
        assert_eq!(
            strip_dir(text, Some(dir)),
            "error[syntax]\n  ┌─ shader.fs:45:34\nin the submission"
        );
        assert_eq!(strip_dir(text, None), text);
        // A root or empty folder strips nothing (it would eat every path).
        assert_eq!(strip_dir("/a/b", Some(Path::new("/"))), "/a/b");
    }
}
