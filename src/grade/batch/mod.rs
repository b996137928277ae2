//! The parent side of `grade`: the reference and the job ([`setup`]), then one child process
//! per submission, in parallel, with a time limit ([`run`]); and [`merge`] for sharded runs.
//!
//! In: the submissions folder, the reference folder, the scene set and settings, an output
//! folder. Out: one [`SubmissionResult`] per submission, each written to the output folder as it
//! completes (see [`crate::grade`] for the layout and the process model).
//!
//! Files: [`listing`] (which submissions, shards, merging shards), [`setup`](mod@setup) (the
//! reference and the job); this one supervises the children. Rules here: a finished result with
//! the current fingerprint is reused unless `force`. A child killed at the time limit is
//! `timeout`; one that exits without a result is `crash`; both keep what the child's
//! `partial.json` had (check diagnostics, lint findings, the scenes done).

mod listing;
mod setup;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

pub use listing::{list_submissions, merge, Shard, Submission};
pub use setup::{light_kinds, setup, SetupError, SetupOptions};

use super::{
    fingerprint, read_result, write_json_atomic, GradeError, Job, OutDir, Status, SubmissionResult,
};
use crate::diagnostics::{self, Diagnostic, SourceDb};

#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The `shadecheck` binary the children run (`std::env::current_exe()`).
    pub exe: PathBuf,
    pub jobs: usize,
    pub timeout: Duration,
    /// Regrade finished submissions too.
    pub force: bool,
}

/// What [`run`] reports as it goes.
#[derive(Debug)]
pub enum Event<'a> {
    /// How many submissions will be graded now (after reuse).
    Planned {
        total: usize,
        reused: usize,
    },
    Reused(&'a SubmissionResult),
    Started(&'a str),
    Finished(&'a SubmissionResult),
}

fn diag_json(d: Diagnostic) -> serde_json::Value {
    let db = SourceDb::new();
    diagnostics::to_json_value(&db, &[d])["diagnostics"][0].clone()
}

/// Why a child did not finish, for [`unfinished`].
struct Unfinished {
    status: Status,
    message: String,
    /// Notes for the diagnostic (the child's last stderr lines).
    detail: Vec<String>,
    elapsed: Duration,
}

/// The result for a child that did not finish: `partial.json` if any, with the status set.
fn unfinished(
    out: &OutDir,
    sub: &Submission,
    fp: &str,
    job: &Job,
    why: Unfinished,
) -> SubmissionResult {
    let Unfinished {
        status,
        message,
        detail,
        elapsed,
    } = why;
    let mut r = read_result(&out.partial(&sub.name))
        .unwrap_or_else(|_| SubmissionResult::new(&sub.name, status, fp));
    // The phase the child last reported; a child that reported nothing was still checking.
    let phase = match r.phase.as_str() {
        "" if r.timings.check_ms == 0.0 => "checking the program".to_string(),
        "" | super::PHASE_RENDERING => job
            .scenes
            .get(r.scenes.len())
            .map_or(String::new(), |s| format!("rendering scene `{}`", s.name)),
        p => p.to_string(),
    };
    let message = match (phase.is_empty(), status) {
        (false, Status::Timeout) => {
            format!("{message}, while {phase} (an endless or very heavy loop?)")
        }
        (true, Status::Timeout) => format!("{message} (an endless or very heavy loop?)"),
        (false, _) => format!("{message}, while {phase}"),
        (true, _) => message,
    };
    let mut d = Diagnostic::error(
        if status == Status::Timeout {
            "timeout"
        } else {
            "crash"
        },
        message.clone(),
    );
    for line in detail {
        d = d.with_note(line);
    }
    r.diagnostics.push(diag_json(d.clone()));
    r.diagnostics_text
        .push_str(&diagnostics::render_human(&SourceDb::new(), &[d], false));
    r.name = sub.name.clone();
    r.status = status;
    r.score = 0.0;
    r.message = message;
    r.terms.clear();
    r.phase.clear();
    r.elapsed_s = elapsed.as_secs_f64();
    r.fingerprint = fp.to_string();
    r
}

fn tail(path: &Path, lines: usize) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let all: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    all[all.len().saturating_sub(lines)..]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// What a waiting child is told to grade: one JSON line on its standard input.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Assignment {
    pub name: String,
    pub dir: PathBuf,
}

/// A child started ahead of its submission: it reads the job and opens the GPU device (about a
/// tenth of a submission's time), then waits on its standard input for an [`Assignment`], so
/// that start-up overlaps the submission before it. Still one process per submission.
struct Spare {
    child: std::process::Child,
    stdin: Option<std::process::ChildStdin>,
    stderr_path: PathBuf,
}

impl Spare {
    fn spawn(out: &OutDir, opts: &RunOptions, threads: usize) -> Result<Spare, GradeError> {
        static COUNT: AtomicUsize = AtomicUsize::new(0);
        let dir = out.root.join(".spares");
        std::fs::create_dir_all(&dir).map_err(|source| GradeError::Write {
            path: dir.clone(),
            source,
        })?;
        let stderr_path = dir.join(format!(
            "{}-{}.stderr.txt",
            std::process::id(),
            COUNT.fetch_add(1, Ordering::SeqCst)
        ));
        let stderr = std::fs::File::create(&stderr_path).map_err(|source| GradeError::Write {
            path: stderr_path.clone(),
            source,
        })?;
        let mut cmd = Command::new(&opts.exe);
        cmd.arg("grade-one")
            .arg("--job")
            .arg(out.job())
            .arg("--out")
            .arg(&out.root)
            .arg("--wait")
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(stderr);
        // The child sees only what drawing needs, not the grader's environment (tokens, keys).
        cmd.env_clear();
        for (k, v) in std::env::vars_os() {
            if child_keeps(&k.to_string_lossy()) {
                cmd.env(k, v);
            }
        }
        if let Some(select) = loader_drivers_select() {
            cmd.env("VK_LOADER_DRIVERS_SELECT", select);
        }
        // Each child gets its share of the cores (rayon for FLIP, llvmpipe for the draw).
        for var in ["RAYON_NUM_THREADS", "LP_NUM_THREADS"] {
            if std::env::var_os(var).is_none() {
                cmd.env(var, threads.to_string());
            }
        }
        cmd.arg("--parent").arg(std::process::id().to_string());
        let mut child = cmd.spawn().map_err(|source| GradeError::Spawn {
            exe: opts.exe.clone(),
            source,
        })?;
        let stdin = child.stdin.take();
        Ok(Spare {
            child,
            stdin,
            stderr_path,
        })
    }

    /// A spare no submission needs: end of input, it exits.
    fn retire(mut self) {
        drop(self.stdin.take());
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.stderr_path);
    }
}

/// The environment variables a grading child inherits: the loader's and the drivers' (Vulkan,
/// Mesa, EGL, wgpu), thread counts, locale and temporary folder, and shadecheck's own test hooks.
/// Everything else, secrets included, is dropped.
/// When this process drew the reference on lavapipe, the children are told to load only
/// lavapipe's Vulkan driver: by default the loader opens every installed driver (Intel's two,
/// AMD's, each with its libraries) to list adapters, 7 ms of a child's start-up here, and
/// with no GPU lavapipe is what each child would choose anyway. Not when the user chose
/// drivers themselves, nor on a GPU.
fn loader_drivers_select() -> Option<&'static str> {
    let chosen = [
        "VK_LOADER_DRIVERS_SELECT",
        "VK_DRIVER_FILES",
        "VK_ICD_FILENAMES",
    ];
    if chosen.iter().any(|v| std::env::var_os(v).is_some()) {
        return None;
    }
    let info = &crate::render::Renderer::opened()?.info;
    (info.backend == "Vulkan" && info.name.starts_with("llvmpipe")).then_some("*lvp*")
}

pub(crate) fn child_keeps(var: &str) -> bool {
    const EXACT: [&str; 10] = [
        "PATH",
        "HOME",
        "XDG_CACHE_HOME",
        "LD_LIBRARY_PATH",
        "TMPDIR",
        "LANG",
        "XDG_RUNTIME_DIR",
        "RAYON_NUM_THREADS",
        "RUST_BACKTRACE",
        "DISPLAY",
    ];
    const PREFIX: [&str; 8] = [
        "VK_",
        "MESA_",
        "LP_",
        "GALLIUM_",
        "EGL_",
        "LIBGL_",
        "WGPU_",
        "SHADECHECK_",
    ];
    EXACT.contains(&var) || PREFIX.iter().any(|p| var.starts_with(p))
}

/// Runs one submission in `spare` to completion or its time limit.
fn grade_in_child(
    mut spare: Spare,
    job: &Job,
    out: &OutDir,
    sub: &Submission,
    fp: &str,
    opts: &RunOptions,
) -> Result<SubmissionResult, GradeError> {
    let dir = out.submission(&sub.name);
    std::fs::create_dir_all(&dir).map_err(|source| GradeError::Write {
        path: dir.clone(),
        source,
    })?;
    // Stale files of an earlier, interrupted try.
    for p in [out.partial(&sub.name), out.result(&sub.name)] {
        let _ = std::fs::remove_file(p);
    }
    let mut line = serde_json::to_vec(&Assignment {
        name: sub.name.clone(),
        dir: sub.dir.clone(),
    })
    .expect("an assignment serializes");
    line.push(b'\n');
    let start = Instant::now();
    if let Some(mut stdin) = spare.stdin.take() {
        // A child that died while waiting fails the write; its exit is reported below.
        let _ = std::io::Write::write_all(&mut stdin, &line);
    }
    let child = &mut spare.child;
    let deadline = start + opts.timeout;
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) if Instant::now() >= deadline => {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(_) => {
                let _ = child.kill();
                break child.wait().ok();
            }
        }
    };
    let elapsed = start.elapsed();
    let stderr_path = out.stderr(&sub.name);
    if std::fs::rename(&spare.stderr_path, &stderr_path).is_err() {
        let _ = std::fs::remove_file(&spare.stderr_path);
    }
    let result = match status {
        None => unfinished(
            out,
            sub,
            fp,
            job,
            Unfinished {
                status: Status::Timeout,
                message: format!("did not finish within {} s", opts.timeout.as_secs_f64()),
                detail: vec![
                    "the grader stopped it; the other submissions are not affected".into(),
                ],
                elapsed,
            },
        ),
        // A child that wrote its result and then died in teardown still finished.
        Some(s) => match read_result(&out.result(&sub.name)) {
            Ok(r) => return Ok(r),
            _ => {
                let how = match s.code() {
                    Some(c) => format!("exit code {c}"),
                    None => signal_word(&s),
                };
                unfinished(
                    out,
                    sub,
                    fp,
                    job,
                    Unfinished {
                        status: Status::Crash,
                        message: format!("the grading process crashed ({how})"),
                        detail: tail(&stderr_path, 5),
                        elapsed,
                    },
                )
            }
        },
    };
    write_json_atomic(&out.result(&sub.name), &result)?;
    Ok(result)
}

#[cfg(unix)]
fn signal_word(s: &std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match s.signal() {
        Some(sig) => format!("signal {sig}"),
        None => "no exit code".into(),
    }
}

#[cfg(not(unix))]
fn signal_word(_: &std::process::ExitStatus) -> String {
    "no exit code".into()
}

/// Called first by a child given `--parent PID`: on Linux the kernel kills it when the thread
/// that spawned it dies, so a killed batch leaves no render running; if the parent is already
/// gone (it died before this took effect), the child ends at once. Done in the child rather than
/// between fork and exec, so that spawning needs no `pre_exec` and std can use `posix_spawn`
/// (a fork of the batch copied its page tables and made its next writes fault, per child).
pub fn die_with_parent(parent: u32) {
    #[cfg(target_os = "linux")]
    // SAFETY: prctl only sets this process's parent-death signal; getppid and _exit have no
    // preconditions.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
        if libc::getppid() as u32 != parent {
            libc::_exit(1);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = parent;
}

/// Grades `subs` (see the module rules); results come back sorted by name.
pub fn run(
    job: &Job,
    job_json: &[u8],
    out: &OutDir,
    subs: &[Submission],
    opts: &RunOptions,
    on_event: &(dyn Fn(Event) + Sync),
) -> Result<Vec<SubmissionResult>, GradeError> {
    let mut done: Vec<SubmissionResult> = Vec::new();
    let mut todo: Vec<(&Submission, String)> = Vec::new();
    for sub in subs {
        let fp = fingerprint(job_json, &sub.dir);
        match read_result(&out.result(&sub.name)) {
            Ok(r) if !opts.force && r.fingerprint == fp => done.push(r),
            _ => todo.push((sub, fp)),
        }
    }
    on_event(Event::Planned {
        total: subs.len(),
        reused: done.len(),
    });
    for r in &done {
        on_event(Event::Reused(r));
    }
    // `--jobs N` is a budget of N cores: N children of one thread each, or, when fewer
    // submissions than N are left (a single Gradescope submission), fewer children sharing them.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = opts.jobs.max(1);
    let workers = jobs.min(todo.len().max(1));
    let threads = (jobs.min(cores) / workers).max(1);
    let next = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    let first_error: Mutex<Option<GradeError>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                let fail = |e: GradeError| {
                    if let Ok(mut slot) = first_error.lock() {
                        slot.get_or_insert(e);
                    }
                };
                let mut spare: Option<Spare> = None;
                loop {
                    if first_error.lock().map(|e| e.is_some()).unwrap_or(true) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some((sub, fp)) = todo.get(i) else { break };
                    let current = match spare.take() {
                        Some(c) => c,
                        None => match Spare::spawn(out, opts, threads) {
                            Ok(c) => c,
                            Err(e) => {
                                fail(e);
                                break;
                            }
                        },
                    };
                    // The next child starts up while this one grades.
                    if next.load(Ordering::SeqCst) < todo.len() {
                        spare = Spare::spawn(out, opts, threads).ok();
                    }
                    on_event(Event::Started(&sub.name));
                    match grade_in_child(current, job, out, sub, fp, opts) {
                        Ok(r) => {
                            on_event(Event::Finished(&r));
                            if let Ok(mut v) = results.lock() {
                                v.push(r);
                            }
                        }
                        Err(e) => {
                            fail(e);
                            break;
                        }
                    }
                }
                if let Some(c) = spare {
                    c.retire();
                }
            });
        }
    });
    let _ = std::fs::remove_dir(out.root.join(".spares"));
    if let Some(e) = first_error.into_inner().unwrap_or(None) {
        return Err(e);
    }
    done.extend(results.into_inner().unwrap_or_default());
    done.sort_by(|a, b| a.name.cmp(&b.name));
    for r in &done {
        write_json_atomic(
            &out.gradescope(&r.name),
            &super::gradescope::results(r, job),
        )?;
    }
    Ok(done)
}
