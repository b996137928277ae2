//! The sharding examples run as written: `examples/github-actions-grade.yml`'s grade and merge
//! lines (between their marker comments, `${{ matrix.shard }}` set to each shard, the artifacts
//! laid out as `actions/download-artifact` lays them out) and `examples/slurm-grade.sh` itself
//! (three array tasks, then `merge`), each on the example class split three ways. The merged
//! report must equal one unsharded `grade` of the class.
//!
//! `shadecheck` is put on `PATH` as the binary under test; `GRADE_OPTIONS` (which both files
//! read) is set to 128 x 128 renders and a 4 s limit to keep the test quick.

#![cfg(unix)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, MutexGuard};

use serde_json::Value;

const CLASS: &str = "fixtures/class/submissions";
const REFERENCE: &str = "fixtures/class/reference";
const OPTIONS: &str = "--size 128x128 --timeout 4";
const SHARDS: usize = 3;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn turn() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// A folder with `shadecheck` in it, for `PATH`.
fn bin_dir(base: &Path) -> PathBuf {
    let dir = base.join("bin");
    std::fs::create_dir_all(&dir).unwrap();
    std::os::unix::fs::symlink(common::bin(), dir.join("shadecheck")).unwrap();
    dir
}

/// `bash -c SCRIPT` in `cwd`, with the examples' variables, `shadecheck` first on `PATH`.
fn bash(script: &str, cwd: &Path, bin: &Path, env: &[(&str, String)]) -> std::process::Output {
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut c = Command::new("bash");
    c.arg("-c")
        .arg(script)
        .current_dir(cwd)
        .env("PATH", path)
        .env("SUBMISSIONS", root().join(CLASS))
        .env("REFERENCE", root().join(REFERENCE))
        .env("GRADE_OPTIONS", OPTIONS)
        .env("NO_COLOR", "1");
    for (k, v) in env {
        c.env(k, v);
    }
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "`{script}` failed:\n{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// The lines between `# >>> NAME` and `# <<< NAME` (each stripped of its indentation).
fn block(text: &str, name: &str) -> String {
    let start = format!("# >>> {name}");
    let end = format!("# <<< {name}");
    let lines: Vec<&str> = text.lines().map(str::trim).collect();
    let a = lines
        .iter()
        .position(|l| *l == start)
        .expect("start marker");
    let b = lines.iter().position(|l| *l == end).expect("end marker");
    assert!(b > a + 1, "empty block {name}");
    lines[a + 1..b].join("\n")
}

/// One unsharded run of the class with the same options: the report the merges must equal.
fn unsharded(base: &Path) -> Value {
    let mut c = Command::new(common::bin());
    c.arg("grade")
        .arg(root().join(CLASS))
        .arg("--reference")
        .arg(root().join(REFERENCE))
        .arg("--out")
        .arg(base.join("unsharded"))
        .args(OPTIONS.split(' '))
        .args(["--format", "json"]);
    let o = c.output().unwrap();
    assert_eq!(o.status.code(), Some(1), "some submissions fail");
    serde_json::from_slice(&o.stdout).unwrap()
}

fn read_json(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .unwrap()
}

/// The merged outputs against the unsharded run: the same report, every shard non-empty, a
/// Gradescope document per student, the report folder written.
fn check_merged(dir: &Path, full: &Value) {
    let merged = read_json(&dir.join("grades.json"));
    assert_eq!(common::untimed(merged), common::untimed(full.clone()));
    let gradescope = read_json(&dir.join("gradescope.json"));
    assert_eq!(
        gradescope.as_object().unwrap().len(),
        full["submissions"].as_array().unwrap().len()
    );
    assert!(dir.join("report/index.html").is_file());
}

fn shard_sizes(dirs: &[PathBuf]) -> Vec<usize> {
    dirs.iter()
        .map(|d| std::fs::read_dir(d.join("submissions")).unwrap().count())
        .collect()
}

#[test]
fn github_actions_workflow_shards_and_merges_to_one_run() {
    let _t = turn();
    let base = common::scratch_dir("sharding-gha");
    let bin = bin_dir(&base);
    let text = std::fs::read_to_string(root().join("examples/github-actions-grade.yml")).unwrap();
    // The matrix and the shard count agree (both are written by hand).
    let matrix: String = (1..=SHARDS)
        .map(|k| k.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    assert!(
        text.contains(&format!("shard: [{matrix}]")),
        "the matrix lists shards 1..{SHARDS}"
    );
    let grade = block(&text, "grade");
    assert!(grade.contains(&format!("--shard ${{{{ matrix.shard }}}}/{SHARDS}")));

    // Each matrix job, in a checkout of its own; its output uploaded and downloaded as
    // `shards/grade-out-K/` (download-artifact's layout for a pattern).
    let mut dirs = Vec::new();
    for k in 1..=SHARDS {
        let job = base.join(format!("job-{k}"));
        std::fs::create_dir_all(&job).unwrap();
        bash(
            &grade.replace("${{ matrix.shard }}", &k.to_string()),
            &job,
            &bin,
            &[],
        );
        let artifact = base.join("merge/shards").join(format!("grade-out-{k}"));
        common::copy_tree(&job.join(format!("grade-out-{k}")), &artifact);
        dirs.push(artifact);
    }
    let sizes = shard_sizes(&dirs);
    assert_eq!(sizes.iter().sum::<usize>(), 9, "{sizes:?}");
    assert!(sizes.iter().all(|&n| n == 3), "{sizes:?}");

    bash(&block(&text, "merge"), &base.join("merge"), &bin, &[]);
    check_merged(&base.join("merge"), &unsharded(&base));
}

#[test]
fn slurm_array_script_shards_and_merges_to_one_run() {
    let _t = turn();
    let base = common::scratch_dir("sharding-slurm");
    let bin = bin_dir(&base);
    let script = root().join("examples/slurm-grade.sh");
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains(&format!("#SBATCH --array=1-{SHARDS}")));
    let work = base.join("work");
    std::fs::create_dir_all(&work).unwrap();
    // The array tasks, as Slurm starts them (one at a time here), then the merge job.
    for k in 1..=SHARDS {
        bash(
            &format!("bash {}", script.display()),
            &work,
            &bin,
            &[
                ("SLURM_ARRAY_TASK_ID", k.to_string()),
                ("SLURM_ARRAY_TASK_COUNT", SHARDS.to_string()),
                ("SLURM_CPUS_PER_TASK", "2".to_string()),
            ],
        );
    }
    let dirs: Vec<PathBuf> = (1..=SHARDS)
        .map(|k| work.join(format!("grade-out-{k}")))
        .collect();
    assert!(shard_sizes(&dirs).iter().all(|&n| n == 3));
    bash(
        &format!("bash {} merge", script.display()),
        &work,
        &bin,
        &[],
    );
    check_merged(&work, &unsharded(&base));

    // Outside an array job (no task id) the script refuses, naming how to run it.
    let o = Command::new("bash")
        .arg(&script)
        .current_dir(&work)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("array job"));
}
