//! Grading speed: `cargo bench --bench grade [-- SUBMISSIONS]` (default 50).
//!
//! A class of SUBMISSIONS copies of the example class's submissions (`fixtures/class/`, the
//! endless loop left out: it would only measure the time limit), graded with the default scenes
//! at their 512 x 512. Prints:
//!
//! 1. Per submission, `grade --jobs 1` (its wall time over the class, everything included: the
//!    reference renders, one child process per submission, the device it opens, the images it
//!    reads and writes) against the sum of its parts run alone in this process, each once as the
//!    child runs it and with the child's thread budget (one core: `--jobs 1`): check, lint, and
//!    per scene binding and pipeline creation or retargeting, the draw with readback (llvmpipe
//!    compiles the pipeline at its first draw), the conversion to 8 bits, FLIP with the heat map
//!    (failed scenes), the NaN explanation. Target: at most
//!    1.5x. Also per kind of submission: the child's own wall time (from its result) against
//!    its parts.
//! 2. `grade --jobs 1` against `grade --jobs 2` on the same class (two cores here), alternating,
//!    `SHADECHECK_BENCH_RUNS` (3) runs of each, medians and minima. Target: at least 1.7x faster.
//!
//! Not a test: timings depend on the machine and on what else runs on it.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use shadecheck::compare::{self, CompareOptions, Mask};
use shadecheck::diagnostics::SourceDb;
use shadecheck::grade::scenes;
use shadecheck::lint::{self, LintOptions};
use shadecheck::render::{self, Profile, Renderer};
use shadecheck::source::{self, LoadOptions};
use shadecheck::{check, front};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// The parts of grading one submission, each run alone, warm; milliseconds.
#[derive(Default, Debug, Clone, Copy)]
struct Parts {
    check: f64,
    lint: f64,
    pipeline: f64,
    draw: f64,
    compare: f64,
    explain: f64,
}

impl Parts {
    fn sum(&self) -> f64 {
        self.check + self.lint + self.pipeline + self.draw + self.compare + self.explain
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Times one run of `f`.
fn once<T>(f: impl FnOnce() -> T) -> (Duration, T) {
    let t = Instant::now();
    let out = f();
    (t.elapsed(), out)
}

/// The parts of grading one submission, in this process, one after the other, each once, as
/// the child runs them: one pipeline per submission (compiled by llvmpipe at its first draw),
/// retargeted to each further scene, as in grading, so nothing here is warmer than there.
fn parts_of(dir: &Path, reference_dir: &Path) -> Parts {
    let mut p = Parts::default();
    let (t, (db, program)) = once(|| {
        let mut db = SourceDb::new();
        let (programs, _) =
            source::load_programs(&mut db, &[dir.to_path_buf()], &LoadOptions::default());
        let (built, _) = front::build(&db, &programs[0]);
        if let Some(b) = &built {
            let _ = check::link(b);
        }
        (db, built)
    });
    p.check = ms(t);
    let Some(program) = program else {
        return p; // does not compile: nothing else runs
    };
    let profile = Profile::default();
    let (t, _) = once(|| lint::lint(&db, &program, &profile, &LintOptions { static_only: true }));
    p.lint = ms(t);
    let renderer = Renderer::shared().expect("a wgpu adapter (lavapipe)");
    let kinds = [scenes::LightKind::Directional, scenes::LightKind::Point];
    let (set, _) = scenes::applicable(scenes::default_set(), &kinds, None).unwrap();
    let mut ready: Option<render::gpu::Prepared> = None;
    let thresholds = shadecheck::grade::Thresholds::default();
    for spec in &set {
        let scene = scenes::prepare(spec, &kinds, None).unwrap().unwrap();
        let (t, ()) = once(|| {
            let bound = render::bind(&program, &scene, &profile).unwrap();
            let reused = ready
                .as_mut()
                .is_some_and(|r| renderer.retarget(r, &bound, &scene));
            if !reused {
                ready = Some(renderer.prepare(&bound, &scene).unwrap());
            }
        });
        p.pipeline += ms(t);
        let prepared = ready.as_ref().expect("prepared");
        let (t, frame) = once(|| renderer.draw(prepared, &scene).unwrap());
        p.draw += ms(t);
        if frame.nan_inf() != (0, 0) && p.explain == 0.0 {
            // The grader explains the first scene with NaN pixels.
            let (t, _) = once(|| render::nan::explain(&frame, &scene));
            p.explain = ms(t);
        }
        let (t, (sub, ..)) = once(|| shadecheck::grade::frame_rgb8(&frame));
        p.draw += ms(t);
        let reference =
            compare::load_rgb(&reference_dir.join(format!("{}.png", spec.name))).unwrap();
        let mask = Mask::new(sub.width(), sub.height(), frame.coverage_mask()).unwrap();
        let (t, _) = once(|| {
            let c = compare::compare(
                &reference,
                &sub,
                &CompareOptions {
                    mask: Some(&mask),
                    ..Default::default()
                },
            )
            .unwrap();
            // The child writes a heat map for a failed scene only (the mean decides here:
            // these submissions fail by their mean where they fail).
            (c.metrics.mean_flip > thresholds.mean_flip).then(|| compare::heatmap(&c.flip_map))
        });
        p.compare += ms(t);
    }
    p
}

/// CPU time (user + system) of this process's waited-for children and theirs, so far.
fn children_cpu() -> Duration {
    // SAFETY: all-zero is a valid `rusage`, and getrusage only writes into it.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    let tv = |t: libc::timeval| Duration::new(t.tv_sec as u64, t.tv_usec as u32 * 1000);
    tv(u.ru_utime) + tv(u.ru_stime)
}

/// One `grade` of the class: its wall time, and the CPU time of the whole process tree (the
/// batch, its children and their threads).
fn grade(class: &Path, out: &Path, jobs: usize) -> (Duration, Duration) {
    let _ = std::fs::remove_dir_all(out);
    let cpu0 = children_cpu();
    let t = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_shadecheck"))
        .arg("grade")
        .arg(class)
        .arg("--reference")
        .arg(root().join("fixtures/class/reference"))
        .arg("--out")
        .arg(out)
        .args(["--jobs", &jobs.to_string(), "--format", "json"])
        // grade's own thread policy, not this process's.
        .env_remove("RAYON_NUM_THREADS")
        .env_remove("LP_NUM_THREADS")
        .output()
        .expect("run shadecheck grade");
    let took = t.elapsed();
    let cpu = children_cpu() - cpu0;
    assert!(
        o.status.code() == Some(1) || o.status.success(),
        "grade failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    (took, cpu)
}

fn main() {
    // The parts run with the thread budget of a `--jobs 1` child: one core.
    for var in ["RAYON_NUM_THREADS", "LP_NUM_THREADS"] {
        std::env::set_var(var, "1");
    }
    let n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(50);
    let kinds: Vec<PathBuf> = {
        let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("fixtures/class/submissions"))
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| !p.ends_with("endless_loop"))
            .collect();
        v.sort();
        v
    };
    let tmp = std::env::temp_dir().join(format!("shadecheck-bench-grade-{}", std::process::id()));
    let class = tmp.join("class");
    for i in 0..n {
        let from = &kinds[i % kinds.len()];
        let name = format!("s{i:03}_{}", from.file_name().unwrap().to_string_lossy());
        copy_dir(from, &class.join(name));
    }
    println!(
        "class: {n} submissions, copies of {} kinds, default scenes at 512x512",
        kinds.len()
    );

    // Alternating runs, the same number of each, so a slow spell on a shared machine does not
    // land on one side only; the ratio is of the medians (and of the minima, printed too).
    let runs: usize = std::env::var("SHADECHECK_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let mut r1 = Vec::new();
    let mut r2 = Vec::new();
    let mut cpu1 = Vec::new();
    for _ in 0..runs {
        let (wall, cpu) = grade(&class, &tmp.join("out-1"), 1);
        r1.push(wall);
        cpu1.push(cpu);
        r2.push(grade(&class, &tmp.join("out-2"), 2).0);
    }
    cpu1.sort();
    let cpu_per = cpu1[runs / 2].as_secs_f64() / n as f64;
    r1.sort();
    r2.sort();
    let (t1, t2) = (r1[runs / 2], r2[runs / 2]);
    let (m1, m2) = (r1[0], r2[0]);

    // The parts, per kind of submission, then weighted as the class holds them.
    let reference_dir = tmp.join("out-1/reference");
    // Opening the device is the child's overhead, not a part: open it before timing.
    Renderer::shared().expect("a wgpu adapter (lavapipe)");
    let per_kind: Vec<Parts> = kinds.iter().map(|k| parts_of(k, &reference_dir)).collect();
    let mut total = Parts::default();
    for i in 0..n {
        let p = per_kind[i % kinds.len()];
        total.check += p.check;
        total.lint += p.lint;
        total.pipeline += p.pipeline;
        total.draw += p.draw;
        total.compare += p.compare;
        total.explain += p.explain;
    }
    // Per kind: the child's own wall time (from its result) against its parts.
    println!(
        "{:<24} {:>10} {:>10} {:>7}",
        "kind", "parts ms", "child ms", "ratio"
    );
    for (k, p) in kinds.iter().zip(&per_kind) {
        let name = k.file_name().unwrap().to_string_lossy().to_string();
        let mut child = Vec::new();
        for e in std::fs::read_dir(tmp.join("out-1/submissions"))
            .unwrap()
            .flatten()
        {
            if e.file_name()
                .to_string_lossy()
                .ends_with(&format!("_{name}"))
            {
                let r = shadecheck::grade::read_result(&e.path().join("result.json")).unwrap();
                child.push(r.elapsed_s * 1e3);
            }
        }
        let c = child.iter().sum::<f64>() / child.len().max(1) as f64;
        println!(
            "{name:<24} {:>10.1} {:>10.1} {:>7.2}",
            p.sum(),
            c,
            c / p.sum().max(1e-9)
        );
    }
    let per = |x: f64| x / n as f64;
    println!(
        "parts alone, per submission (ms): check {:.1}, lint {:.1}, pipelines {:.1}, draws and 8-bit conversions {:.1}, FLIP + heat maps (failed scenes) {:.1}, NaN explanation {:.1}; sum {:.1}",
        per(total.check),
        per(total.lint),
        per(total.pipeline),
        per(total.draw),
        per(total.compare),
        per(total.explain),
        per(total.sum())
    );
    let batch = ms(t1) / n as f64;
    println!(
        "grade --jobs 1: {:.2} s (median), {:.1} ms per submission: {:.2}x the sum of its parts (target <= 1.5x)",
        t1.as_secs_f64(),
        batch,
        batch / per(total.sum())
    );
    println!(
        "grade --jobs 1: {:.3} s of CPU per submission (user + system of the whole process tree, median; target <= 0.25 s, the reference renders included)",
        cpu_per
    );
    println!(
        "grade --jobs 2: {:.2} s: {:.2}x faster than --jobs 1 (medians of {runs}; target >= 1.7x); minima {:.2} s against {:.2} s: {:.2}x",
        t2.as_secs_f64(),
        t1.as_secs_f64() / t2.as_secs_f64(),
        m2.as_secs_f64(),
        m1.as_secs_f64(),
        m1.as_secs_f64() / m2.as_secs_f64()
    );
    if std::env::var_os("SHADECHECK_BENCH_KEEP").is_none() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
}
