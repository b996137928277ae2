//! Bad input: every file of the shared corpora ends in exit 0 or 1 with a diagnostic, never a
//! panic, signal or hang; empty, binary, non-UTF-8, huge and missing inputs get clear messages.

mod common;

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs `check --format json` on one file with a hang guard (generous: this is not a timing test).
fn check_file(path: &std::path::Path) -> (Option<i32>, serde_json::Value, Duration) {
    let start = Instant::now();
    let mut child = Command::new(common::bin())
        .args(["check", "--format", "json"])
        .arg(path)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let deadline = start + Duration::from_secs(20);
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("{} hangs", path.display());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let out = child.wait_with_output().expect("output");
    let json = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{}: stdout is not JSON ({e}): {}\nstderr: {}",
            path.display(),
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out.status.code(), json, start.elapsed())
}

#[test]
fn every_corpus_file_gets_a_clean_answer() {
    let corpus = common::corpus_dir();
    let mut files: Vec<PathBuf> = Vec::new();
    for sub in ["glslang", "naga"] {
        for e in std::fs::read_dir(corpus.join(sub)).expect("corpus folder") {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|e| e != "md") {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(
        files.len() > 1000,
        "corpus looks incomplete: {} files",
        files.len()
    );
    let chunks: Vec<Vec<PathBuf>> = files
        .chunks(files.len().div_ceil(4))
        .map(|c| c.to_vec())
        .collect();
    let results: Vec<(PathBuf, Option<i32>, serde_json::Value, Duration)> =
        std::thread::scope(|s| {
            let handles: Vec<_> = chunks
                .iter()
                .map(|chunk| {
                    s.spawn(move || {
                        chunk
                            .iter()
                            .map(|p| {
                                let (code, json, t) = check_file(p);
                                (p.clone(), code, json, t)
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().unwrap())
                .collect()
        });
    let mut failures = Vec::new();
    let (mut ok, mut err, mut internal) = (0, 0, 0);
    let mut slowest = (Duration::ZERO, PathBuf::new());
    for (p, code, json, t) in &results {
        if *t > slowest.0 {
            slowest = (*t, p.clone());
        }
        let diags = json["diagnostics"].as_array().cloned().unwrap_or_default();
        internal += diags.iter().filter(|d| d["code"] == "internal").count();
        match code {
            Some(0) => ok += 1,
            Some(1) if diags.iter().any(|d| d["severity"] == "error") => err += 1,
            other => failures.push(format!(
                "{}: exit {other:?}, diagnostics {diags:?}",
                p.display()
            )),
        }
    }
    eprintln!(
        "corpus: {} files, {ok} clean, {err} with errors, {internal} internal (naga panics caught); slowest {:?} ({})",
        results.len(),
        slowest.0,
        slowest.1.display()
    );
    assert!(
        failures.is_empty(),
        "{} files misbehaved:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn bad_inputs_get_clear_messages() {
    let dir = common::scratch_dir("bad-inputs");
    let empty = dir.join("empty.frag");
    std::fs::write(&empty, "").unwrap();
    let garbage = dir.join("garbage.vert");
    std::fs::write(
        &garbage,
        (0..4096u32)
            .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
            .collect::<Vec<_>>(),
    )
    .unwrap();
    let latin1 = dir.join("latin1.frag");
    std::fs::write(&latin1, b"#version 330 core\n// caf\xe9\nvoid main() {}\n").unwrap();
    let huge = dir.join("huge.frag");
    {
        let mut text = String::from("#version 330 core\nvoid main() {}\n");
        while text.len() < 50 << 20 {
            text.push_str("// padding padding padding padding padding padding padding padding\n");
        }
        std::fs::write(&huge, text).unwrap();
    }
    let bad_spv = dir.join("bad.spv");
    std::fs::write(&bad_spv, [1u8, 2, 3, 4, 5, 6, 7]).unwrap();
    let no_shaders = dir.join("no-shaders");
    std::fs::create_dir_all(&no_shaders).unwrap();
    std::fs::write(no_shaders.join("README.txt"), "nothing here").unwrap();

    let cases: [(&std::path::Path, i32, &str); 7] = [
        (&empty, 1, "version"),
        (&garbage, 1, "encoding"),
        (&latin1, 1, "encoding"),
        (&huge, 1, "too-large"),
        (&bad_spv, 1, "spirv"),
        (&no_shaders, 2, "io"),
        (std::path::Path::new("/nonexistent/shader.frag"), 2, "io"),
    ];
    for (path, want_code, want_diag) in cases {
        let (code, json, _) = check_file(path);
        assert_eq!(code, Some(want_code), "{}: {json}", path.display());
        let d = &json["diagnostics"][0];
        assert_eq!(d["code"], want_diag, "{}: {json}", path.display());
        assert!(!d["message"].as_str().unwrap_or("").is_empty());
    }
    // The invalid byte is located.
    let (_, json, _) = check_file(&latin1);
    assert_eq!(json["diagnostics"][0]["line"], 2);
}

#[test]
fn a_batch_keeps_results_when_one_file_fails() {
    let o = common::run(&[
        "check",
        "--format",
        "json",
        "fixtures/programs/gouraud_demo",
        "/nonexistent/x.frag",
        "fixtures/programs/varying_missing",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let codes: Vec<_> = v["diagnostics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["code"].clone())
        .collect();
    assert!(
        codes.contains(&"io".into()) && codes.contains(&"varying-mismatch".into()),
        "{codes:?}"
    );
}
