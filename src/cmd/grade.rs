//! `grade`, `merge` and (hidden) `grade-one`: arguments, progress, printing and exit codes over
//! `shadecheck::grade`.
//!
//! Exit codes: 0 every submission passed, 1 some did not (fail, error, timeout, crash), 2 a
//! usage or I/O error (or a reference that does not compile).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};

use shadecheck::grade::batch::{self, Event, RunOptions, SetupError, SetupOptions, Shard};
use shadecheck::grade::{
    self, gradescope, report, Config, GradeDoc, Job, OutDir, Status, SubmissionResult, Summary,
};

use super::{Format, Size};
use crate::output::{self, Output};

#[derive(clap::Args)]
pub struct GradeArgs {
    /// Folder of submissions, one subfolder each (or a single submission's folder).
    submissions: PathBuf,
    /// The reference: a program folder (rendered with the same scenes) or a folder of images
    /// named `<scene>.png`.
    #[arg(long)]
    reference: PathBuf,
    /// Folder of scene files (TOML); the shipped set (`fixtures/grade-scenes/`) when absent.
    #[arg(long)]
    scenes: Option<PathBuf>,
    /// Cores to use: submissions graded at once, one thread each (default: the number of
    /// cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Time limit per submission, seconds.
    #[arg(long, default_value_t = grade::DEFAULT_TIMEOUT_S)]
    timeout: f64,
    /// Output folder: the reference images, each submission's result, renders and heat maps.
    #[arg(long, default_value = "grade-out")]
    out: PathBuf,
    #[arg(long, value_enum, default_value = "human")]
    format: Format,
    /// Write Gradescope's results.json (one submission), or `{name: results}` for a class.
    #[arg(long, value_name = "FILE")]
    gradescope: Option<PathBuf>,
    #[command(flatten)]
    student: StudentArgs,
    /// Binding profile (TOML) the reference and every submission are bound with (renames or
    /// adds uniform names; see `docs/profiles.md`).
    #[arg(long, value_name = "FILE")]
    profile: Option<PathBuf>,
    /// Write the HTML report: `FILE.html` one self-contained file, any other path a folder
    /// (index.html + img/) for classes too large for one file.
    #[arg(long, value_name = "PATH")]
    report: Option<PathBuf>,
    /// Grade only the K-th of N shards of the class (1-based); combine with `merge`.
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
    /// Regrade submissions that already have a result in the output folder.
    #[arg(long)]
    force: bool,
    /// Thresholds and lint penalties (TOML, see `shadecheck::grade::Config`).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Override every scene's framebuffer size (e.g. 128x128 for a quick run).
    #[arg(long)]
    size: Option<Size>,
    /// Draw each scene's sphere only as finely as this mean FLIP against the reference program
    /// on the finest sphere needs (default: the lecture's 32x32 sphere).
    #[arg(long, value_name = "E")]
    error_budget: Option<f64>,
    /// How to bind each submission: `names`, by the reference's uniform names, as a fixed host
    /// program sets them (GL's rule: `ks` is not `Ks`); `roles`, by the submission's own
    /// inferred roles, for courses where students write their own host.
    #[arg(long, value_enum, default_value = "names")]
    bind: BindArg,
}

/// How `--gradescope` writes results.json for the student who reads it.
#[derive(clap::Args)]
pub struct StudentArgs {
    /// With --gradescope: each scene's test as HTML with the submission's render beside the
    /// reference's (inline PNG, 128 px) and, where it failed, FLIP's difference and the diagnosis.
    #[arg(long, requires = "gradescope")]
    gradescope_html: bool,
    /// With --gradescope: Gradescope's `visibility` on the result and every test.
    #[arg(long, value_name = "WHEN", requires = "gradescope", value_parser = clap::builder::PossibleValuesParser::new(gradescope::VISIBILITIES))]
    gradescope_visibility: Option<String>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum BindArg {
    Names,
    Roles,
}

#[derive(clap::Args)]
pub struct MergeArgs {
    /// Output folders of `grade` runs (e.g. one per shard).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    #[arg(long, value_enum, default_value = "human")]
    format: Format,
    #[arg(long, value_name = "FILE")]
    gradescope: Option<PathBuf>,
    #[command(flatten)]
    student: StudentArgs,
    /// As `grade --report`: `FILE.html` one file, any other path a folder.
    #[arg(long, value_name = "PATH")]
    report: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct GradeOneArgs {
    /// The submission's folder (or, with `--wait`, from standard input).
    #[arg(required_unless_present = "wait")]
    dir: Option<PathBuf>,
    #[arg(long)]
    job: PathBuf,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, required_unless_present = "wait")]
    name: Option<String>,
    /// Open the device, then read the submission (one JSON line: name, dir) from standard
    /// input; exit quietly at end of input.
    #[arg(long)]
    wait: bool,
    /// The batch's process id: this child dies with it (see `batch::die_with_parent`).
    #[arg(long, value_name = "PID")]
    parent: Option<u32>,
}

/// Prints progress: a bar on a terminal, one line per submission otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    done: std::sync::atomic::AtomicUsize,
    total: std::sync::atomic::AtomicUsize,
}

impl Progress {
    fn new() -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(0);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {pos}/{len} {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b
        });
        Progress {
            bar,
            done: 0.into(),
            total: 0.into(),
        }
    }

    fn line(r: &SubmissionResult, reused: bool) -> String {
        let mut s = format!(
            "{}: {} (score {:.2}{})",
            r.name,
            r.status.word(),
            r.score,
            if reused {
                ", from an earlier run".to_string()
            } else {
                format!(", {:.1} s", r.elapsed_s)
            }
        );
        if !r.message.is_empty() {
            s.push_str(&format!(": {}", r.message));
        }
        s
    }

    fn event(&self, e: Event) {
        use std::sync::atomic::Ordering::SeqCst;
        match e {
            Event::Planned { total, reused } => {
                self.total.store(total, SeqCst);
                if let Some(b) = &self.bar {
                    b.set_length(total as u64);
                }
                if reused > 0 {
                    self.print(&format!(
                        "{reused} of {total} submission(s) already graded in the output folder (--force regrades them)"
                    ));
                }
            }
            Event::Reused(r) | Event::Finished(r) => {
                let i = self.done.fetch_add(1, SeqCst) + 1;
                let line = Progress::line(r, matches!(e, Event::Reused(_)));
                match &self.bar {
                    Some(b) => {
                        b.inc(1);
                        if !matches!(e, Event::Reused(_)) {
                            b.println(line);
                        }
                    }
                    None => eprintln!("[{i}/{}] {line}", self.total.load(SeqCst)),
                }
            }
            Event::Started(name) => {
                if let Some(b) = &self.bar {
                    b.set_message(name.to_string());
                }
            }
        }
    }

    fn print(&self, s: &str) {
        match &self.bar {
            Some(b) => b.println(s),
            None => eprintln!("{s}"),
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Writes the outputs every grade and merge run ends with; returns the exit code. `dirs`: each
/// graded submission's folder by name (not known to `merge`), stripped from Gradescope's text.
fn outputs(
    job: &Job,
    results: &[(OutDir, SubmissionResult)],
    out: Output,
    gradescope_path: Option<&Path>,
    student: &StudentArgs,
    dirs: &[batch::Submission],
    report_path: Option<&Path>,
) -> Result<u8> {
    let plain: Vec<SubmissionResult> = results.iter().map(|(_, r)| r.clone()).collect();
    let summary = Summary::of(&plain, job);
    if let Some(p) = gradescope_path {
        let doc_of = |out: &OutDir, r: &SubmissionResult| {
            let view = gradescope::View {
                html: student.gradescope_html.then_some(out),
                submission_dir: dirs
                    .iter()
                    .find(|s| s.name == r.name)
                    .map(|s| s.dir.as_path()),
                visibility: student.gradescope_visibility.as_deref(),
            };
            gradescope::results_for(r, job, &view)
        };
        let doc = if let [(out, r)] = results {
            doc_of(out, r)
        } else {
            serde_json::Value::Object(
                results
                    .iter()
                    .map(|(out, r)| (r.name.clone(), doc_of(out, r)))
                    .collect(),
            )
        };
        grade::write_json_atomic(p, &doc)?;
    }
    if let Some(p) = report_path {
        // `report.html`: one self-contained file; any other name: a folder with index.html.
        let single = p
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("html") || e.eq_ignore_ascii_case("htm"));
        if single {
            grade::write_atomic(
                p,
                report::html(job, &summary, results, &report::Images::Embed).as_bytes(),
            )?;
        } else {
            let images = report::Images::folder(p);
            let html = report::html(job, &summary, results, &images);
            grade::write_atomic(&p.join("index.html"), html.as_bytes())?;
        }
    }
    match out.format() {
        output::Format::Json | output::Format::Sarif => out.json(&GradeDoc {
            submissions: plain.clone(),
            summary: summary.clone(),
        })?,
        output::Format::Human => {
            let width = plain
                .iter()
                .map(|r| {
                    shadecheck::diagnostics::terminal_safe(&r.name)
                        .chars()
                        .count()
                })
                .max()
                .unwrap_or(10)
                .max(10);
            println!(
                "{:<width$}  {:<7}  {:>5}  {:>6}  first problem",
                "submission", "status", "score", "scenes"
            );
            for r in &plain {
                let passed = r.scenes.iter().filter(|s| s.passed).count();
                println!(
                    "{:<width$}  {:<7}  {:>5.2}  {:>6}  {}",
                    shadecheck::diagnostics::terminal_safe(&r.name),
                    r.status.word(),
                    r.score,
                    format!("{passed}/{}", job.scenes.len()),
                    shadecheck::diagnostics::terminal_safe(&r.message)
                );
            }
            println!(
                "{} submission(s): {} pass, {} fail, {} error, {} timeout, {} crash; mean score {:.2}",
                summary.submissions,
                summary.pass,
                summary.fail,
                summary.error,
                summary.timeout,
                summary.crash,
                summary.mean_score
            );
            eprintln!(
                "note: submissions bound {}",
                match job.bind {
                    shadecheck::roles::Binding::Names => "by the reference's uniform names (--bind roles: by each one's inferred roles)",
                    shadecheck::roles::Binding::Roles => "by each one's own inferred roles (--bind roles)",
                }
            );
            for s in &summary.skipped_scenes {
                eprintln!("note: scene {} skipped: {}", s.scene, s.reason);
            }
            for g in &summary.identical {
                eprintln!(
                    "note: identical sources: {}",
                    g.iter()
                        .map(|n| shadecheck::diagnostics::terminal_safe(n))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
            for n in &summary.same_as_reference {
                eprintln!(
                    "note: {} has the reference's sources",
                    shadecheck::diagnostics::terminal_safe(n)
                );
            }
            for p in [gradescope_path, report_path].into_iter().flatten() {
                eprintln!("wrote {}", p.display());
            }
        }
    }
    Ok(u8::from(plain.iter().any(|r| r.status != Status::Pass)))
}

/// A `--profile` file's text, checked, so a bad profile is a usage error before anything is
/// graded (the job carries the text to the children).
pub fn read_profile(p: &Path) -> Result<String> {
    let text = std::fs::read_to_string(p)
        .with_context(|| format!("cannot read profile {}", p.display()))?;
    shadecheck::render::Profile::from_toml_str(&text)
        .map_err(|m| anyhow::anyhow!("profile {}: {m}", p.display()))?;
    Ok(text)
}

pub fn grade(args: GradeArgs, out: Output) -> Result<u8> {
    let output = out.with_format(args.format);
    let config = match &args.config {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    if !(args.timeout > 0.0 && args.timeout.is_finite()) {
        anyhow::bail!("--timeout must be a positive number of seconds");
    }
    let mut subs = batch::list_submissions(&args.submissions)?;
    // An output folder inside the submissions folder is not a submission.
    let out_dir = args.out.canonicalize().ok();
    subs.retain(|s| s.dir.canonicalize().ok() != out_dir || out_dir.is_none());
    if let Some(shard) = args.shard {
        subs = shard.select(subs);
    }
    let out = OutDir::new(&args.out);
    let opts = SetupOptions {
        scenes: args.scenes.clone(),
        size: args.size.map(|Size(w, h)| [w, h]),
        config,
        timeout_s: args.timeout,
        error_budget: args.error_budget,
        bind: match args.bind {
            BindArg::Names => shadecheck::roles::Binding::Names,
            BindArg::Roles => shadecheck::roles::Binding::Roles,
        },
        profile: args.profile.as_deref().map(read_profile).transpose()?,
    };
    let (job, job_json) = match batch::setup(&args.reference, &opts, &out) {
        Ok(j) => j,
        Err(SetupError::Reference(db, diags)) => {
            output.diagnostics_to_stderr(&db, &diags);
            eprintln!(
                "error: the reference {} cannot be graded against",
                args.reference.display()
            );
            return Ok(2);
        }
        Err(SetupError::Grade(e)) => return Err(e.into()),
    };
    if let Some(budget) = args.error_budget {
        let chosen: Vec<String> = job
            .scenes
            .iter()
            .map(|s| match s.sphere {
                Some([a, b]) => format!("{} {a}x{b}", s.name),
                None => format!("{} (its own mesh)", s.name),
            })
            .collect();
        eprintln!("error budget {budget}: spheres {}", chosen.join(", "));
    }
    let progress = Progress::new();
    let run_opts = RunOptions {
        exe: std::env::current_exe().context("cannot find the shadecheck binary")?,
        jobs: args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        timeout: Duration::from_secs_f64(args.timeout),
        force: args.force,
    };
    let results = batch::run(&job, &job_json, &out, &subs, &run_opts, &|e| {
        progress.event(e)
    });
    progress.finish();
    let results = results?;
    let with_dir: Vec<(OutDir, SubmissionResult)> =
        results.into_iter().map(|r| (out.clone(), r)).collect();
    outputs(
        &job,
        &with_dir,
        output,
        args.gradescope.as_deref(),
        &args.student,
        &subs,
        args.report.as_deref(),
    )
}

pub fn merge(args: MergeArgs, out: Output) -> Result<u8> {
    let (job, results) = batch::merge(&args.dirs)?;
    outputs(
        &job,
        &results,
        out.with_format(args.format),
        args.gradescope.as_deref(),
        &args.student,
        &[],
        args.report.as_deref(),
    )
}

/// The child: grades one submission and writes `result.json`.
pub fn grade_one(args: GradeOneArgs) -> Result<u8> {
    if let Some(parent) = args.parent {
        batch::die_with_parent(parent);
    }
    reuse_freed_memory();
    let job_json =
        std::fs::read(&args.job).with_context(|| format!("cannot read {}", args.job.display()))?;
    let job: Job = serde_json::from_slice(&job_json)
        .with_context(|| format!("cannot parse {}", args.job.display()))?;
    let (name, dir) = if args.wait {
        // Start-up first, while the previous submission is still being graded; a failure to
        // open the device is reported by the grading below.
        let _ = shadecheck::render::Renderer::shared();
        let mut line = String::new();
        std::io::stdin().read_line(&mut line)?;
        if line.trim().is_empty() {
            return Ok(0); // not needed
        }
        let a: batch::Assignment =
            serde_json::from_str(&line).context("cannot parse the assignment")?;
        close_stdin();
        (a.name, a.dir)
    } else {
        (args.name.unwrap_or_default(), args.dir.unwrap_or_default())
    };
    watchdog(Duration::from_secs_f64(job.timeout_s * 2.0 + 5.0));
    // Test hook: the crash path cannot be reached by a shader on demand.
    if std::env::var_os("SHADECHECK_TEST_CRASH").is_some_and(|n| n == name.as_str()) {
        std::process::abort();
    }
    let out = OutDir::new(&args.out);
    let partial = out.partial(&name);
    let mut write_partial = |r: &SubmissionResult| {
        // Progress is best effort; the final result is what counts.
        let _ = grade::write_json_atomic(&partial, r);
    };
    let r = grade::one::grade(&job, &job_json, &name, &dir, &out, &mut write_partial)?;
    grade::write_json_atomic(&out.result(&name), &r)?;
    Ok(0)
}

/// Every scene allocates the same tens of megabytes (frames, FLIP's planes) and frees them; by
/// default glibc maps each large block fresh from the kernel and the kernel zeroes every page
/// (a child took 31,000 page faults, 17,000 with this). Keep freed memory in the heap for
/// reuse instead.
fn reuse_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator thresholds; called before any other thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 512 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

/// A child left running by a parent that could not kill it ends itself: its parent's limit
/// doubled, plus slack.
fn watchdog(limit: Duration) {
    std::thread::spawn(move || {
        std::thread::sleep(limit);
        // exit() would run atexit handlers that may wait on the busy rasterizer threads.
        #[cfg(unix)]
        // SAFETY: _exit ends the process at once; nothing is left half-written that matters
        // (every output is written atomically).
        unsafe {
            libc::_exit(124)
        };
        #[cfg(not(unix))]
        std::process::exit(124);
    });
}

/// Standard input from /dev/null from here on: the assignment was the only input a child takes.
fn close_stdin() {
    #[cfg(unix)]
    if let Ok(null) = std::fs::File::open("/dev/null") {
        use std::os::fd::AsRawFd;
        // SAFETY: dup2 onto fd 0 with a valid open descriptor; no Rust object owns fd 0's handle.
        unsafe {
            libc::dup2(null.as_raw_fd(), 0);
        }
    }
}
