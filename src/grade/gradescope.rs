//! Gradescope's autograder output, `results.json`.
//!
//! In: a [`SubmissionResult`] and its [`Job`]. Out: the JSON document Gradescope reads from
//! `/autograder/results/results.json`: `{"score", "output", "tests": [{"name", "score",
//! "max_score", "output", "status"}]}`.
//!
//! Rules: one test per scene, worth 1 point, passed or not (so the assignment's maximum is the
//! number of scenes; Gradescope scales it to the assignment's points); a lint penalty is one
//! more test of 0 points whose score is minus the points it takes; the top-level `score` is the
//! sum, `score × scenes`. A submission that does not compile, times out or crashes has one
//! test per scene at 0 with the reason. Gradescope runs one student at a time: `grade` writes
//! this file per submission (`OUT/submissions/<name>/results.json`); `--gradescope FILE` writes
//! it for a single submission, or an object `{"<name>": results, ...}` for a class.

use serde_json::{json, Value};

use super::{round4, Job, Status, SubmissionResult};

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

/// The `results.json` of one submission.
pub fn results(r: &SubmissionResult, job: &Job) -> Value {
    let mut tests: Vec<Value> = job
        .scenes
        .iter()
        .map(|spec| {
            let passed = r.scenes.iter().any(|s| s.scene == spec.name && s.passed)
                && matches!(r.status, Status::Pass | Status::Fail);
            json!({
                "name": format!("scene {}", spec.name),
                "score": if passed { 1.0 } else { 0.0 },
                "max_score": 1.0,
                "status": if passed { "passed" } else { "failed" },
                "output": scene_output(r, job, &spec.name),
            })
        })
        .collect();
    let passed: f64 = tests.iter().filter_map(|t| t["score"].as_f64()).sum();
    if r.penalty > 0.0 && matches!(r.status, Status::Pass | Status::Fail) {
        tests.push(json!({
            "name": "lint penalty",
            "score": round4(-(passed * r.penalty)),
            "max_score": 0.0,
            "status": "failed",
            "output": r.lint_text,
        }));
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
    json!({
        "score": total,
        "output": output,
        "tests": tests,
    })
}
