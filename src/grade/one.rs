//! Grading one submission, in the child process (`shadecheck grade-one`).
//!
//! In: the [`Job`], the submission's folder and name, the output folder (with the reference
//! images the parent rendered). Out: the [`SubmissionResult`]; on the way, the submission's
//! renders and FLIP heat maps, and `partial.json` after the check and after each scene, so a
//! submission that times out still shows how far it got.
//!
//! Order: compile (`crate::compile`: load, build, link, the job profile's binding checks;
//! errors: `error`, nothing rendered), lint (reported, penalised
//! per the job's table), then every scene: bind (errors: `error`), draw, NaN/Inf count (with the
//! likely cause, `render::nan::explain`), FLIP against the reference over the object, pass or
//! fail per [`super::Thresholds`]; then the per-term diagnosis and the score. Two helper threads
//! read the reference images ahead and write the renders and heat maps behind, so file I/O
//! overlaps opening the device, drawing and FLIP; the result is returned once every image is on
//! disk.
//!
//! Each stage is a function `grade_phases` calls in turn on the `Grading` so far:
//! `refuse_link`, `compile_submission`, `lint_submission`, `render_scenes` (`draw_scenes`,
//! `compare_scene` per scene), `diagnose_terms`, `conclude`.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use image::{DynamicImage, RgbImage};

use super::diagnose::{self, Shot};
use super::scenes;
use super::{
    fingerprint, penalty, score, GradeError, Job, OutDir, Role, SceneResult, Status,
    SubmissionResult, Term,
};
use crate::compare::{self, CompareOptions, Mask};
use crate::compile::{compile, CompileOptions};
use crate::diagnostics::{self, Diagnostic, SourceDb};
use crate::lint::{self, LintOptions};
use crate::render::{self, Renderer};
use crate::scene::Scene;
use crate::source::{self, LoadOptions};

/// Test hook: lint panics for the submission of this name (no shader makes it panic on demand).
pub(crate) const TEST_LINT_PANIC_ENV: &str = "SHADECHECK_TEST_LINT_PANIC";

/// What a general scene of the default set exposes, for the one-line message.
fn exposes(scene: &str) -> Option<&'static str> {
    Some(match scene {
        "offaxis-rotated" => "coordinate spaces",
        "nonuniform-scale" => "the normal matrix",
        "directional" => "the directional light",
        "colored-material" => "Ka, Kd and Ks",
        "high-ns" | "low-ns" => "the specular exponent",
        "grazing" => "grazing light, max(0, ...)",
        "textured" => "the texture map and its coordinates",
        _ => return None,
    })
}

/// A term scene kept in memory for the diagnosis.
struct Kept {
    role: Role,
    name: String,
    scene: Scene,
    reference: RgbImage,
    submission: RgbImage,
    mask: Vec<bool>,
    reference_mask: Vec<bool>,
    passed: bool,
    flip_mean: f64,
    nan: bool,
}

/// The reference's coverage: its mask image, else every pixel that is not the background.
fn reference_mask(
    out: &OutDir,
    scene_name: &str,
    reference: &RgbImage,
    background: glam::Vec3,
) -> Vec<bool> {
    if let Ok(m) = image::open(out.reference_mask(scene_name)) {
        let m = m.into_luma8();
        if m.dimensions() == reference.dimensions() {
            return m.pixels().map(|p| p.0[0] > 127).collect();
        }
    }
    let bg = background
        .to_array()
        .map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8);
    reference.pixels().map(|p| p.0 != bg).collect()
}

fn json_diags(db: &SourceDb, diags: &[Diagnostic]) -> Vec<serde_json::Value> {
    match diagnostics::to_json_value(db, diags)["diagnostics"].clone() {
        serde_json::Value::Array(a) => a,
        _ => Vec::new(),
    }
}

/// Grades one submission. `on_progress` gets the result so far (after the check, after each
/// scene), for `partial.json`.
pub fn grade(
    job: &Job,
    job_json: &[u8],
    name: &str,
    dir: &Path,
    out: &OutDir,
    on_progress: &mut dyn FnMut(&SubmissionResult),
) -> Result<SubmissionResult, GradeError> {
    let mut r = grade_phases(job, job_json, name, dir, out, on_progress)?;
    r.phase.clear();
    Ok(r)
}

/// The stages in order: compile, lint, the scenes, the per-term diagnosis, the verdict. A stage
/// that ends the grading (no program, a scene that does not bind) returns the result so far.
fn grade_phases(
    job: &Job,
    job_json: &[u8],
    name: &str,
    dir: &Path,
    out: &OutDir,
    on_progress: &mut dyn FnMut(&SubmissionResult),
) -> Result<SubmissionResult, GradeError> {
    let mut g = Grading::new(job, job_json, name, dir);
    let t = Instant::now();
    if refuse_link(&mut g, name, dir) {
        return Ok(g.finish());
    }
    // The job's binding checks, as `check` and `live` run them: "compiles" means one thing.
    let profile = job.binding_profile()?;
    let Some(program) = compile_submission(&mut g, dir, &profile, t) else {
        return Ok(g.finish());
    };
    let subject = Subject {
        job,
        name,
        program: &program,
        profile: &profile,
    };
    lint_submission(&mut g, &subject, on_progress);
    let drawn = render_scenes(&mut g, &subject, out, on_progress)?;
    if drawn.bind_failed {
        g.result.status = Status::Error;
        g.result.message = first_error("does not bind", &g.diags);
        g.result.score = 0.0;
        return Ok(g.finish());
    }
    g.result.terms = diagnose_terms(job, &drawn.kept);
    conclude(&mut g.result, &drawn.nan_scenes);
    Ok(g.finish())
}

/// Milliseconds since `t`.
fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// What is graded: the job, the submission's name, its program and the job's binding profile.
struct Subject<'a> {
    job: &'a Job,
    name: &'a str,
    program: &'a crate::front::Program,
    profile: &'a crate::roles::Profile,
}

/// The grading so far: the sources read, the diagnostics, the result being filled in.
struct Grading {
    start: Instant,
    db: SourceDb,
    diags: Vec<Diagnostic>,
    result: SubmissionResult,
}

impl Grading {
    fn new(job: &Job, job_json: &[u8], name: &str, dir: &Path) -> Grading {
        let mut result = SubmissionResult::new(name, Status::Error, &fingerprint(job_json, dir));
        result.bound_by = job.bind;
        Grading {
            start: Instant::now(),
            db: SourceDb::new(),
            diags: Vec::new(),
            result,
        }
    }

    /// The result so far with its diagnostics and elapsed time, for `on_progress`.
    fn snapshot(&self) -> SubmissionResult {
        finished(self.start, &self.db, &self.diags, self.result.clone())
    }

    /// The result with its diagnostics and elapsed time.
    fn finish(self) -> SubmissionResult {
        finished(self.start, &self.db, &self.diags, self.result)
    }
}

fn finished(
    start: Instant,
    db: &SourceDb,
    diags: &[Diagnostic],
    mut r: SubmissionResult,
) -> SubmissionResult {
    r.diagnostics = json_diags(db, diags);
    r.diagnostics_text = diagnostics::render_human(db, diags, false);
    r.elapsed_s = start.elapsed().as_secs_f64();
    r
}

/// A submission is graded on its own files only: a folder that is a link is refused unread
/// (`true`, with the `link-outside` error and the message set).
fn refuse_link(g: &mut Grading, name: &str, dir: &Path) -> bool {
    if !std::fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink()) {
        return false;
    }
    g.diags.push(
        Diagnostic::error(
            "link-outside",
            format!("the submission folder `{name}` is a link; it was not read"),
        )
        .with_help("submit a folder of shader files, not a link to one"),
    );
    g.result.message = first_error("does not compile", &g.diags);
    true
}

/// Load, build, link and the profile's binding checks (`crate::compile`); a shader linked to a
/// file outside the folder is refused unread. `None` (message set) when nothing compiles.
/// `t`: when the check began, for `timings.check_ms`.
fn compile_submission(
    g: &mut Grading,
    dir: &Path,
    profile: &crate::roles::Profile,
    t: Instant,
) -> Option<crate::front::Program> {
    let mut bindings = crate::layout::Provider::Profile(profile);
    let mut opts = CompileOptions {
        load: LoadOptions {
            links: source::Links::Refuse,
            ..LoadOptions::default()
        },
        bindings: Some(&mut bindings),
        ..CompileOptions::default()
    };
    let compiled = compile(&mut g.db, &[dir.to_path_buf()], &mut opts);
    g.diags.extend(compiled.diagnostics());
    // Only whole submissions are compared: one with a refused file would match on what is left.
    if let (Some(u), false) = (
        compiled.units.first(),
        compiled.load_diagnostics.iter().any(Diagnostic::is_error),
    ) {
        g.result.sources = super::sources_hash(&g.db, &u.source);
    }
    g.result.timings.check_ms = ms(t);
    let compiles = compiled.compiles();
    match compiled.units.into_iter().next().and_then(|u| u.program) {
        Some(p) if compiles => Some(p),
        _ => {
            if !g.diags.iter().any(Diagnostic::is_error) {
                g.diags
                    .push(Diagnostic::error("io", "no program to grade").at_path(dir));
            }
            g.result.message = first_error("does not compile", &g.diags);
            None
        }
    }
}

/// Lint: reported, penalised by the job's table. A lint bug must not cost a student a grade: a
/// panic is an `internal` warning on the result, with no findings and no penalty.
fn lint_submission(
    g: &mut Grading,
    subject: &Subject<'_>,
    on_progress: &mut dyn FnMut(&SubmissionResult),
) {
    let Subject {
        job,
        name,
        program,
        profile,
    } = *subject;
    g.result.phase = "linting".into();
    on_progress(&g.snapshot());
    let t = Instant::now();
    let linted = crate::diagnostics::panics::catch(|| {
        if std::env::var_os(TEST_LINT_PANIC_ENV).is_some_and(|n| n == name) {
            panic!("test hook {TEST_LINT_PANIC_ENV}");
        }
        lint::lint(&g.db, program, profile, &LintOptions { static_only: true })
    });
    let lint_diags: Vec<Diagnostic> = match linted {
        Ok(findings) => findings.iter().map(|f| f.to_diagnostic()).collect(),
        // Said on the result, not swallowed: no lint findings and no penalty, because lint broke.
        Err(p) => vec![Diagnostic::warning(
            "internal",
            format!("lint panicked: {p}; this submission was not linted (no lint penalty)"),
        )
        .with_note("this is a bug in shadecheck, not in the submission; please report it with the submission")],
    };
    g.result.lint = json_diags(&g.db, &lint_diags);
    g.result.lint_text = diagnostics::render_human(&g.db, &lint_diags, false);
    g.result.penalty = penalty(
        &job.config.penalties,
        lint_diags
            .iter()
            .filter(|d| lint::is_lint_finding(d))
            .map(|d| d.code),
    );
    g.result.timings.lint_ms = ms(t);
    on_progress(&g.snapshot());
}

/// What the scenes leave for the diagnosis and the message.
#[derive(Default)]
struct Drawn {
    /// The term scenes, for the diagnosis.
    kept: Vec<Kept>,
    /// The scenes with NaN or Inf pixels, in order.
    nan_scenes: Vec<String>,
    /// A scene did not bind or draw: the submission is an error.
    bind_failed: bool,
}

/// The job's scenes, as the parent checked them (a failure here is a changed job).
fn prepare_scenes(job: &Job) -> Result<Vec<Scene>, GradeError> {
    let mut prepared = Vec::new();
    for spec in &job.scenes {
        match scenes::prepare(spec, &job.light_kinds, job.size) {
            Ok(Ok(s)) => prepared.push(s),
            Ok(Err(reason)) => {
                return Err(GradeError::Usage(format!("scene {}: {reason}", spec.name)))
            }
            Err(e) => return Err(GradeError::Usage(format!("scene {}: {e}", spec.name))),
        }
    }
    Ok(prepared)
}

/// Every scene: draw, compare, write. Reading the reference images and writing the renders run
/// in two helper threads, overlapped with opening the device, drawing and FLIP (a tenth of the
/// time otherwise); every image is on disk when this returns.
fn render_scenes(
    g: &mut Grading,
    subject: &Subject<'_>,
    out: &OutDir,
    on_progress: &mut dyn FnMut(&SubmissionResult),
) -> Result<Drawn, GradeError> {
    let job = subject.job;
    let prepared = prepare_scenes(job)?;
    let io_ms = std::sync::Mutex::new(0.0f64);
    let add_io = |t: Instant| {
        if let Ok(mut v) = io_ms.lock() {
            *v += ms(t);
        }
    };
    let drawn = std::thread::scope(|threads| -> Result<Drawn, GradeError> {
        let (ref_tx, ref_rx) = std::sync::mpsc::channel();
        let backgrounds: Vec<glam::Vec3> = prepared.iter().map(|s| s.render.background).collect();
        let add_io = &add_io;
        threads.spawn(move || {
            for (spec, bg) in job.scenes.iter().zip(backgrounds) {
                let t = Instant::now();
                let loaded = compare::load_rgb(&out.reference_image(&spec.name)).map(|img| {
                    let mask = reference_mask(out, &spec.name, &img, bg);
                    (img, mask)
                });
                add_io(t);
                if ref_tx.send(loaded).is_err() {
                    return;
                }
            }
        });
        let (png_tx, png_rx) = std::sync::mpsc::channel::<(std::path::PathBuf, DynamicImage)>();
        let writer = threads.spawn(move || -> Result<(), GradeError> {
            for (path, img) in png_rx {
                let t = Instant::now();
                super::write_png_atomic(&path, &img)?;
                add_io(t);
            }
            Ok(())
        });
        let io = SceneIo {
            out,
            references: &ref_rx,
            pngs: &png_tx,
        };
        let drawn = draw_scenes(g, subject, prepared, &io, on_progress)?;
        // Every image is on disk before the result says it is.
        drop(png_tx);
        writer
            .join()
            .unwrap_or_else(|_| Err(GradeError::Usage("the image writer panicked".into())))?;
        Ok(drawn)
    })?;
    g.result.timings.io_ms = io_ms.into_inner().unwrap_or(0.0);
    if drawn.nan_scenes.len() > 1 {
        if let Some(d) = g.diags.iter_mut().find(|d| d.code == "nan-pixels") {
            d.notes.push(format!(
                "NaN or Inf pixels also in: {}",
                drawn.nan_scenes[1..].join(", ")
            ));
        }
    }
    Ok(drawn)
}

/// A reference image and its coverage mask, from the reader thread.
type LoadedReference = Result<(RgbImage, Vec<bool>), compare::CompareError>;

/// The scenes' file I/O: the output folder, the reference reader, the image writer.
struct SceneIo<'a> {
    out: &'a OutDir,
    references: &'a std::sync::mpsc::Receiver<LoadedReference>,
    pngs: &'a std::sync::mpsc::Sender<(std::path::PathBuf, DynamicImage)>,
}

/// Opens the device, infers the roles once, then draws and compares each scene in turn, a
/// progress report after each. Stops at the first scene that does not bind or draw.
fn draw_scenes(
    g: &mut Grading,
    subject: &Subject<'_>,
    prepared: Vec<Scene>,
    io: &SceneIo<'_>,
    on_progress: &mut dyn FnMut(&SubmissionResult),
) -> Result<Drawn, GradeError> {
    let Subject {
        job,
        name,
        program,
        profile,
    } = *subject;
    let mut drawn = Drawn::default();
    g.result.phase = "opening the GPU device".into();
    on_progress(&g.snapshot());
    let t = Instant::now();
    let renderer = Renderer::shared()?;
    g.result.timings.device_ms = ms(t);
    // The scene being drawn is the one after those in `scenes`: the reports after each
    // scene carry this phase, so no report is needed before each scene.
    g.result.phase = super::PHASE_RENDERING.into();
    on_progress(&g.snapshot());
    // One pipeline, targets and readback buffer for every scene they fit (see `retarget`).
    let mut ready: Option<render::gpu::Prepared> = None;
    // The roles do not depend on the scene: inferred once for every scene.
    let options = match job.bind {
        crate::roles::Binding::Names => crate::roles::Options::NAMES,
        crate::roles::Binding::Roles => crate::roles::Options::ROLES_STRICT,
    };
    let inferred = crate::roles::infer(program, profile, options);
    for (spec, scene) in job.scenes.iter().zip(prepared) {
        let t = Instant::now();
        let bound = match render::bind_roles(program, &scene, &inferred, profile) {
            Ok(b) => b,
            Err(d) => {
                g.diags.extend(d);
                drawn.bind_failed = true;
                break;
            }
        };
        let reused = ready
            .as_mut()
            .is_some_and(|p| renderer.retarget(p, &bound, &scene));
        let rendered = match (&ready, reused) {
            (Some(p), true) => renderer.draw(p, &scene),
            _ => renderer.prepare(&bound, &scene).and_then(|p| {
                let f = renderer.draw(&p, &scene);
                ready = Some(p);
                f
            }),
        };
        g.result.timings.render_ms += ms(t);
        let frame = match rendered {
            Ok(f) => f,
            Err(e) => {
                g.diags.push(Diagnostic::error("render", e.to_string()));
                drawn.bind_failed = true;
                break;
            }
        };
        let (submission, nan, inf) = super::frame_rgb8(&frame);
        if nan + inf > 0 {
            if drawn.nan_scenes.is_empty() {
                if let Some(d) = render::nan::explain(&frame, &scene) {
                    g.diags
                        .push(d.with_note(format!("in scene `{}`", spec.name)));
                }
            }
            drawn.nan_scenes.push(spec.name.clone());
        }
        let (reference, ref_mask) = io
            .references
            .recv()
            .map_err(|_| GradeError::Usage("the reference reader stopped".into()))??;
        if reference.dimensions() != submission.dimensions() {
            return Err(GradeError::Usage(format!(
                "{} is {}x{}, the scene renders {}x{}",
                io.out.reference_image(&spec.name).display(),
                reference.width(),
                reference.height(),
                submission.width(),
                submission.height()
            )));
        }
        let t = Instant::now();
        let shot = Kept {
            role: spec.role,
            name: spec.name.clone(),
            scene,
            reference,
            submission,
            mask: Vec::new(),
            reference_mask: ref_mask,
            passed: false,
            flip_mean: 0.0,
            nan: nan + inf > 0,
        };
        let (sr, shot) = compare_scene(job, name, io, &frame, shot, nan, inf)?;
        g.result.timings.compare_ms += ms(t);
        if spec.role != Role::General {
            drawn.kept.push(shot);
        }
        g.result.scenes.push(sr);
        on_progress(&g.snapshot());
    }
    Ok(drawn)
}

/// FLIP of one drawn scene against its reference over the object (either side's coverage),
/// pass or fail per the job's thresholds; the render (and a failed scene's heat map) go to the
/// writer. `shot` comes with its images and the reference mask, and goes back with the mask
/// compared, the verdict and the mean FLIP.
fn compare_scene(
    job: &Job,
    name: &str,
    io: &SceneIo<'_>,
    frame: &render::Frame,
    mut shot: Kept,
    nan: usize,
    inf: usize,
) -> Result<(SceneResult, Kept), GradeError> {
    let thresholds = job.config.thresholds;
    let covered = frame.coverage_mask();
    // One pass: the union of both coverages, and where they disagree.
    let mut coverage_mismatch = 0;
    let mut mask: Vec<bool> = shot
        .reference_mask
        .iter()
        .zip(&covered)
        .map(|(a, b)| {
            coverage_mismatch += usize::from(a != b);
            *a || *b
        })
        .collect();
    if !mask.iter().any(|m| *m) {
        // Nothing drawn in either: compare the whole frame.
        mask.iter_mut().for_each(|m| *m = true);
    }
    let submission = &shot.submission;
    let m = Mask::new(submission.width(), submission.height(), mask.clone())?;
    let c = compare::compare(
        &shot.reference,
        submission,
        &CompareOptions {
            mask: Some(&m),
            ..Default::default()
        },
    )?;
    let (image_rel, diff_rel) = OutDir::scene_files(name, &shot.name);
    // A send fails only when the writer stopped on an error, reported at its join.
    let _ = io.pngs.send((
        io.out.root.join(&image_rel),
        DynamicImage::ImageRgb8(submission.clone()),
    ));
    let p = &c.metrics.flip_percentiles;
    let mut sr = SceneResult {
        scene: shot.name.clone(),
        passed: false,
        flip_mean: super::round6(c.metrics.mean_flip),
        flip_p50: p.p50,
        flip_p90: p.p90,
        flip_p99: p.p99,
        flip_p999: p.p999,
        flip_max: c.metrics.max_flip,
        pixels: c.metrics.pixels,
        coverage_mismatch,
        nan_pixels: nan,
        inf_pixels: inf,
        image: image_rel,
        diff: None,
        render_ms: frame.draw_time.as_secs_f64() * 1e3,
    };
    sr.passed = nan + inf == 0
        && c.metrics.mean_flip <= thresholds.mean_flip
        && f64::from(thresholds.percentile.of(&sr)) <= thresholds.percentile_flip;
    // Only a failed scene's heat map is worth its encoding: it shows where it failed.
    if !sr.passed {
        let heat = compare::heatmap(&c.flip_map);
        let _ = io
            .pngs
            .send((io.out.root.join(&diff_rel), DynamicImage::ImageRgb8(heat)));
        sr.diff = Some(diff_rel);
    } else {
        // A regrade (`--force`) must not leave an earlier run's heat map beside a pass.
        let _ = std::fs::remove_file(io.out.root.join(&diff_rel));
    }
    shot.mask = mask;
    shot.passed = sr.passed;
    shot.flip_mean = c.metrics.mean_flip;
    Ok((sr, shot))
}

/// The per-term diagnosis from the term scenes; a term whose scene the job skipped says why.
fn diagnose_terms(job: &Job, kept: &[Kept]) -> Vec<super::TermResult> {
    let shots: BTreeMap<Role, Shot> = kept
        .iter()
        .map(|k| {
            (
                k.role,
                Shot {
                    scene_name: &k.name,
                    scene: &k.scene,
                    reference: &k.reference,
                    submission: &k.submission,
                    mask: &k.mask,
                    reference_mask: &k.reference_mask,
                    passed: k.passed,
                    flip_mean: k.flip_mean,
                    nan: k.nan,
                },
            )
        })
        .collect();
    let mut why: BTreeMap<Term, String> = BTreeMap::new();
    for s in &job.skipped {
        if let Some(t) = scenes::Role::of_name(&s.scene).term() {
            why.insert(
                t,
                format!("not tested: scene {} skipped ({})", s.scene, s.reason),
            );
        }
    }
    diagnose::diagnose(&shots, &why)
}

/// The verdict: pass when every scene passed; the score; the one-line message (NaN scenes
/// first, then a wrong term's message, then the scenes that differ and what each exposes).
fn conclude(result: &mut SubmissionResult, nan_scenes: &[String]) {
    let failed: Vec<&SceneResult> = result.scenes.iter().filter(|s| !s.passed).collect();
    result.status = if failed.is_empty() {
        Status::Pass
    } else {
        Status::Fail
    };
    result.score = score(result.status, &result.scenes, result.penalty);
    result.message = if failed.is_empty() {
        String::new()
    } else if !nan_scenes.is_empty() {
        format!(
            "NaN or Inf pixels in {} of {} scenes ({}{})",
            nan_scenes.len(),
            result.scenes.len(),
            nan_scenes[..nan_scenes.len().min(3)].join(", "),
            if nan_scenes.len() > 3 { ", ..." } else { "" }
        )
    } else if let Some(t) = result
        .terms
        .iter()
        .find(|t| t.verdict == super::Verdict::Wrong)
    {
        t.message.clone()
    } else {
        let list: Vec<String> = failed
            .iter()
            .take(3)
            .map(|s| match exposes(&s.scene) {
                Some(e) => format!("{} ({e}: mean FLIP {:.4})", s.scene, s.flip_mean),
                None => format!("{} (mean FLIP {:.4})", s.scene, s.flip_mean),
            })
            .collect();
        format!(
            "{} of {} scenes differ from the reference: {}{}",
            failed.len(),
            result.scenes.len(),
            list.join(", "),
            if failed.len() > 3 { ", ..." } else { "" }
        )
    };
}

fn first_error(what: &str, diags: &[Diagnostic]) -> String {
    match diags.iter().find(|d| d.is_error()) {
        Some(d) => format!("{what}: {}", d.message),
        None => what.to_string(),
    }
}
