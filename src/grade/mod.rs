//! Grading a class: a folder of homework submissions against a reference, isolated, parallel and
//! resumable.
//!
//! In: a submissions folder (each subfolder is one submission: its shader files, any names), a
//! reference (a program folder, rendered with the same scenes, or a folder of images named
//! `<scene>.png`), a scene set ([`scenes`]: the shipped default set or a folder) and a [`Config`]
//! (thresholds, lint penalties). Out: one [`SubmissionResult`] per submission (status, score in
//! [0, 1], per-scene FLIP statistics, a per-term diagnosis, check and lint diagnostics as
//! `check --format json` writes them), written to the output folder as it completes, plus the
//! combined [`GradeDoc`], Gradescope's `results.json` ([`gradescope`]) and an HTML report
//! ([`report`]).
//!
//! # Process model
//!
//! The parent ([`batch::run`]) renders the reference once per scene into `OUT/reference/`, writes
//! the [`Job`] (everything a child needs) to `OUT/job.json`, then runs each submission in a child
//! process of the same binary (`shadecheck grade-one`, [`one::grade`]) with a time limit:
//! lavapipe stops a loop after 65,535 iterations, but a heavy loop body (or nested loops) keeps
//! it busy for minutes, and no in-process watchdog can stop a draw call. The child is killed at
//! the limit (`timeout`); a child that exits without writing its result (a panic, a signal, a
//! device loss) is a `crash`. On Linux a child dies with its parent (`PR_SET_PDEATHSIG`), so a
//! killed batch leaves no stray renders behind. `--jobs N` is a budget of N cores: N children
//! at once with one rasterizer and FLIP thread each (rayon, llvmpipe), or, when fewer than N
//! submissions are left, fewer children sharing the N cores. Each child starts one submission
//! ahead (`grade-one --wait`: it opens its device, then reads its [`batch::Assignment`] from
//! standard input), so start-up overlaps grading; the time limit counts from the hand-over.
//!
//! # Output folder (`--out`)
//!
//! ```text
//! OUT/job.json                          the job the children ran (settings, scenes, reference)
//! OUT/reference/<scene>.png             the reference render (8-bit, as GL's framebuffer holds it)
//! OUT/reference/<scene>.mask.png        its coverage (white = the object), when known
//! OUT/submissions/<name>/result.json    the SubmissionResult; its presence means "finished"
//! OUT/submissions/<name>/results.json   Gradescope's results.json for this student
//! OUT/submissions/<name>/<scene>.png    the submission's render
//! OUT/submissions/<name>/<scene>.diff.png   FLIP's magma heat map against the reference (failed scenes)
//! OUT/submissions/<name>/partial.json   progress while running (kept for a timeout's report)
//! OUT/submissions/<name>/stderr.txt     the child's standard error
//! OUT/.spares/                          while running: stderr of children started ahead
//! ```
//!
//! Every file is written to a temporary name and renamed ([`write_atomic`]), so a killed batch
//! leaves complete files only. A rerun skips a submission whose `result.json` carries the same
//! fingerprint (job, reference images and the submission's files hashed, [`fingerprint`]) unless
//! forced; a changed submission or setting is graded again.
//!
//! # Pass, fail and the score
//!
//! A scene passes when the submission's mean FLIP over the object (the union of both coverages)
//! is at most [`Thresholds::mean_flip`], its chosen percentile at most
//! [`Thresholds::percentile_flip`], and no pixel is NaN or Inf. `pass`: every scene passes;
//! `fail`: some scene does not; `error`: it does not compile, link or bind; `timeout` and `crash`
//! as above. Score: the share of scenes passed times `1 - penalty` (the sum of the
//! [`Config::penalties`] of the lint codes found, each code once, at most 1); 0 for `error`,
//! `timeout` and `crash`. Default thresholds and why: [`Thresholds::default`].

pub mod batch;
pub mod budget;
pub mod diagnose;
pub mod gradescope;
pub mod one;
pub mod report;
pub mod scenes;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::diagnostics::SourceDb;

pub use scenes::{LightKind, Role, SceneSpec, Term};

/// The default time limit per submission.
pub const DEFAULT_TIMEOUT_S: f64 = 10.0;

/// Bumped when [`Job`] or [`SubmissionResult`] change meaning, so old results are regraded.
pub(crate) const FORMAT: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum GradeError {
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {message}", path.display())]
    Parse { path: PathBuf, message: String },
    #[error("cannot start `{}`: {source}", exe.display())]
    Spawn {
        exe: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
    #[error(transparent)]
    Compare(#[from] crate::compare::CompareError),
    #[error("cannot encode {}: {source}", path.display())]
    Image {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
}

/// What happened to a submission.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Pass,
    Fail,
    Error,
    Timeout,
    Crash,
}

impl Status {
    pub fn word(self) -> &'static str {
        match self {
            Status::Pass => "pass",
            Status::Fail => "fail",
            Status::Error => "error",
            Status::Timeout => "timeout",
            Status::Crash => "crash",
        }
    }
}

/// Which FLIP percentile the second threshold applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Percentile {
    P50,
    P90,
    P99,
    P999,
}

impl Percentile {
    pub fn of(self, s: &SceneResult) -> f32 {
        match self {
            Percentile::P50 => s.flip_p50,
            Percentile::P90 => s.flip_p90,
            Percentile::P99 => s.flip_p99,
            Percentile::P999 => s.flip_p999,
        }
    }
    pub fn word(self) -> &'static str {
        match self {
            Percentile::P50 => "p50",
            Percentile::P90 => "p90",
            Percentile::P99 => "p99",
            Percentile::P999 => "p99.9",
        }
    }
}

/// When a scene passes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thresholds {
    /// Largest mean FLIP over the object.
    pub mean_flip: f64,
    pub percentile: Percentile,
    /// Largest FLIP at that percentile over the object.
    pub percentile_flip: f64,
}

impl Default for Thresholds {
    /// Mean FLIP 0.03 and p99 0.3, from measurements on lavapipe (`scripts/grade-calibration.sh`,
    /// README "Grading"). Renders are byte-identical run to run, and reference and submission
    /// are drawn on the same mesh, so the thresholds are about what a student would call the
    /// same picture. Correct submissions written differently (world-space lighting with
    /// `reflect()`, specular gated by N·L) are within mean 1e-5 / p99 2e-4 of the reference in
    /// every scene. The reference drawn on a finer sphere (64 x 32 instead of 32 x 32), a
    /// difference nobody would call a mistake, reaches mean 0.020 / p99 0.24 in its worst scene.
    /// The subtlest mistakes we made on purpose reach mean 0.037 or more (Ns 20 % low, in two
    /// scenes; Gouraud instead of per-fragment, 0.044) or p99 0.36 (Gouraud's highlight); 10 %
    /// too little diffuse light reaches mean 0.19. The thresholds sit between the two groups.
    /// The percentile catches a local mistake that a mean dilutes (a highlight in the wrong
    /// place covers a few percent of the object).
    fn default() -> Self {
        Thresholds {
            mean_flip: 0.03,
            percentile: Percentile::P99,
            percentile_flip: 0.3,
        }
    }
}

/// The grading settings a `--config` file holds.
///
/// ```toml
/// [thresholds]
/// mean_flip = 0.03
/// percentile = "p99"        # p50, p90, p99 or p999
/// percentile_flip = 0.3
/// [penalties]               # lint code = share of the score taken off when it is found
/// unclamped-pow = 0.1
/// missing-attenuation = 0.05
/// ```
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub thresholds: Thresholds,
    /// Lint code -> share of the score taken off (default: none).
    pub penalties: BTreeMap<String, f64>,
}

impl Config {
    pub fn load(path: &Path) -> Result<Config, GradeError> {
        let text = std::fs::read_to_string(path).map_err(|source| GradeError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let c: Config = toml::from_str(&text).map_err(|e| GradeError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        for (code, p) in &c.penalties {
            if !crate::lint::is_lint_code(code) {
                return Err(GradeError::Parse {
                    path: path.to_path_buf(),
                    message: format!("`{code}` is not a lint code (see `shadecheck lint --help`)"),
                });
            }
            if !(0.0..=1.0).contains(p) {
                return Err(GradeError::Parse {
                    path: path.to_path_buf(),
                    message: format!("penalty for `{code}` must be in [0, 1], got {p}"),
                });
            }
        }
        let t = &c.thresholds;
        if !(t.mean_flip >= 0.0 && t.percentile_flip >= 0.0) {
            return Err(GradeError::Parse {
                path: path.to_path_buf(),
                message: "thresholds must be non-negative".into(),
            });
        }
        Ok(c)
    }
}

/// Where the reference came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceKind {
    /// A program folder, rendered by the parent with the job's scenes.
    Program,
    /// A folder of `<scene>.png` images.
    Images,
}

/// Everything a child needs to grade one submission; `OUT/job.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Job {
    pub format: u32,
    pub version: String,
    pub reference: String,
    pub reference_kind: ReferenceKind,
    /// The light kinds the reference reads (all three for an image reference).
    pub light_kinds: Vec<LightKind>,
    /// The scenes graded, in order (those that apply to this reference).
    pub scenes: Vec<SceneSpec>,
    /// Scenes of the set that do not apply, with why.
    pub skipped: Vec<Skipped>,
    /// Framebuffer size override.
    pub size: Option<[u32; 2]>,
    pub config: Config,
    pub timeout_s: f64,
    /// Hash of the reference images, so a changed reference regrades everything.
    pub reference_hash: String,
    /// [`sources_hash`] of the reference program (empty for an image reference).
    #[serde(default)]
    pub reference_sources: String,
    /// How submissions are bound: by the reference's uniform names (a fixed host, GL's rule)
    /// or by each submission's own inferred roles (`grade --bind roles`).
    #[serde(default = "names")]
    pub bind: crate::roles::Binding,
    /// A binding profile's TOML text (`grade --profile`): the reference and every submission
    /// are bound with it (see [`crate::roles::profile`]); the course's names when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<String>,
}

fn names() -> crate::roles::Binding {
    crate::roles::Binding::Names
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    pub scene: String,
    pub reason: String,
}

impl Job {
    /// The binding profile the job's programs are bound with.
    pub(crate) fn binding_profile(&self) -> Result<crate::roles::Profile, GradeError> {
        match &self.profile {
            None => Ok(crate::roles::Profile::default()),
            Some(text) => {
                crate::roles::Profile::from_toml_str(text).map_err(|message| GradeError::Parse {
                    path: PathBuf::from("job.json (profile)"),
                    message,
                })
            }
        }
    }

    pub fn load(path: &Path) -> Result<Job, GradeError> {
        let text = std::fs::read(path).map_err(|source| GradeError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_slice(&text).map_err(|e| GradeError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}

/// One scene of one submission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneResult {
    pub scene: String,
    pub passed: bool,
    /// Mean FLIP over the compared pixels (the object in either image).
    pub flip_mean: f64,
    pub flip_p50: f32,
    pub flip_p90: f32,
    pub flip_p99: f32,
    pub flip_p999: f32,
    pub flip_max: f32,
    /// Pixels compared.
    pub pixels: usize,
    /// Pixels the object covers in one image but not the other.
    pub coverage_mismatch: usize,
    pub nan_pixels: usize,
    pub inf_pixels: usize,
    /// The submission's render, relative to the output folder.
    pub image: String,
    /// The FLIP heat map, relative to the output folder: written for a failed scene only (a
    /// passed one's is black where it matters, and encoding it was a sixth of its cost).
    #[serde(default)]
    pub diff: Option<String>,
    /// Draw + readback time.
    pub render_ms: f64,
}

/// What the per-term diagnosis concluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Ok,
    Wrong,
    Untested,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TermResult {
    pub term: Term,
    pub verdict: Verdict,
    /// One line for people ("specular highlight in the wrong place").
    pub message: String,
    /// The scenes it was read from.
    pub scenes: Vec<String>,
}

/// The result of grading one submission: `OUT/submissions/<name>/result.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubmissionResult {
    /// The submission's folder name.
    pub name: String,
    pub status: Status,
    /// In [0, 1].
    pub score: f64,
    /// One line: why it did not pass (empty when it did).
    pub message: String,
    pub scenes: Vec<SceneResult>,
    pub terms: Vec<TermResult>,
    /// Check, bind, render and NaN diagnostics, as `check --format json` writes them.
    pub diagnostics: Vec<serde_json::Value>,
    /// Lint findings, same shape.
    pub lint: Vec<serde_json::Value>,
    /// The share of the score the lint penalties took.
    pub penalty: f64,
    /// The diagnostics and the lint findings rendered as `check` prints them (for the report).
    pub diagnostics_text: String,
    pub lint_text: String,
    /// Wall time of the child, seconds.
    pub elapsed_s: f64,
    /// How the submission was bound (`names` or `roles`).
    #[serde(default = "names")]
    pub bound_by: crate::roles::Binding,
    /// Where the child's time went.
    #[serde(default)]
    pub timings: Timings,
    pub fingerprint: String,
    /// A hash of the shader texts graded (see [`sources_hash`]); empty when nothing was read.
    /// Equal hashes mean identical sources: the summary lists them.
    #[serde(default)]
    pub sources: String,
    /// What the child was doing when this was written ("linting", [`PHASE_RENDERING`]): in
    /// `partial.json`, so a time limit or crash names the phase it hit. Empty when finished.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub phase: String,
}

/// [`SubmissionResult::phase`] while scenes are drawn: the scene is the one after those the
/// result has.
pub(crate) const PHASE_RENDERING: &str = "rendering";

impl SubmissionResult {
    /// A result with nothing graded yet.
    pub fn new(name: &str, status: Status, fingerprint: &str) -> SubmissionResult {
        SubmissionResult {
            name: name.to_string(),
            status,
            score: 0.0,
            message: String::new(),
            scenes: Vec::new(),
            terms: Vec::new(),
            diagnostics: Vec::new(),
            lint: Vec::new(),
            penalty: 0.0,
            diagnostics_text: String::new(),
            lint_text: String::new(),
            elapsed_s: 0.0,
            bound_by: crate::roles::Binding::Names,
            timings: Timings::default(),
            fingerprint: fingerprint.to_string(),
            sources: String::new(),
            phase: String::new(),
        }
    }
}

/// A hash of a program's shader texts, independent of file names and order, of line endings and
/// of trailing blanks: two submissions with the same hash hand in the same code.
pub(crate) fn sources_hash(db: &SourceDb, program: &crate::source::Program) -> String {
    // Per file: its text with line endings and trailing blanks normalized, then its binary
    // contents (SPIR-V) as they are.
    let mut files: Vec<(String, &[u8])> = program
        .files
        .iter()
        .map(|f| {
            let norm: String = db
                .text(f.id)
                .lines()
                .map(|l| l.trim_end().to_string() + "\n")
                .collect();
            (
                norm.trim_end().to_string(),
                f.binary.as_deref().unwrap_or_default(),
            )
        })
        .collect();
    files.sort();
    let mut h = Fnv::default();
    for (text, binary) in &files {
        h.write(text.as_bytes());
        h.write(&[0]);
        h.write(binary);
        h.write(&[0]);
    }
    h.hex()
}

/// Milliseconds per phase of grading one submission (inside the child).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// Load, build and link.
    pub check_ms: f64,
    pub lint_ms: f64,
    /// Opening the GPU device.
    pub device_ms: f64,
    /// Binding, pipeline creation, draws and readbacks, all scenes.
    pub render_ms: f64,
    /// FLIP and the heat maps, all scenes.
    pub compare_ms: f64,
    /// Reading the reference images, writing the renders and heat maps (in helper threads,
    /// overlapped with the rest).
    pub io_ms: f64,
}

/// Counts and settings over a set of results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub submissions: usize,
    pub pass: usize,
    pub fail: usize,
    pub error: usize,
    pub timeout: usize,
    pub crash: usize,
    pub mean_score: f64,
    pub reference: String,
    pub scenes: Vec<String>,
    pub skipped_scenes: Vec<Skipped>,
    pub thresholds: Thresholds,
    pub penalties: BTreeMap<String, f64>,
    /// Groups of submissions whose sources are identical (a note, not a verdict).
    #[serde(default)]
    pub identical: Vec<Vec<String>>,
    /// Submissions whose sources are identical to the reference program's.
    #[serde(default)]
    pub same_as_reference: Vec<String>,
}

/// `grade --format json`: `{"submissions": [...], "summary": {...}}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GradeDoc {
    pub submissions: Vec<SubmissionResult>,
    pub summary: Summary,
}

impl Summary {
    pub fn of(results: &[SubmissionResult], job: &Job) -> Summary {
        let count = |s: Status| results.iter().filter(|r| r.status == s).count();
        let mean_score = if results.is_empty() {
            0.0
        } else {
            results.iter().map(|r| r.score).sum::<f64>() / results.len() as f64
        };
        Summary {
            submissions: results.len(),
            pass: count(Status::Pass),
            fail: count(Status::Fail),
            error: count(Status::Error),
            timeout: count(Status::Timeout),
            crash: count(Status::Crash),
            mean_score: round4(mean_score),
            reference: job.reference.clone(),
            scenes: job.scenes.iter().map(|s| s.name.clone()).collect(),
            skipped_scenes: job.skipped.clone(),
            thresholds: job.config.thresholds,
            penalties: job.config.penalties.clone(),
            identical: identical_groups(results),
            same_as_reference: results
                .iter()
                .filter(|r| !r.sources.is_empty() && r.sources == job.reference_sources)
                .map(|r| r.name.clone())
                .collect(),
        }
    }
}

/// Names of submissions sharing a sources hash, groups of two or more, sorted.
fn identical_groups(results: &[SubmissionResult]) -> Vec<Vec<String>> {
    let mut by: BTreeMap<&str, Vec<String>> = BTreeMap::new();
    for r in results.iter().filter(|r| !r.sources.is_empty()) {
        by.entry(&r.sources).or_default().push(r.name.clone());
    }
    let mut groups: Vec<Vec<String>> = by
        .into_values()
        .filter(|g| g.len() > 1)
        .map(|mut g| {
            g.sort();
            g
        })
        .collect();
    groups.sort();
    groups
}

/// The 8-bit RGB image of a frame, exactly [`crate::render::Frame::to_rgba8`] without alpha (GL's
/// clamp and round, NaN as 0), and its NaN and Inf pixel counts, as
/// [`crate::render::Frame::nan_inf`]: in one pass and without `roundf` calls (the conversions
/// were a tenth of a submission's time).
pub fn frame_rgb8(frame: &crate::render::Frame) -> (image::RgbImage, usize, usize) {
    use crate::render::gpu::unorm8 as to8;
    const BLOCK: usize = 64;
    let mut data = vec![0u8; frame.rgba.len() * 3];
    let (mut nan, mut inf) = (0, 0);
    let mut packed = [0u32; BLOCK];
    for (out, px) in data.chunks_mut(3 * BLOCK).zip(frame.rgba.chunks(BLOCK)) {
        for (q, p) in packed.iter_mut().zip(px) {
            *q = to8(p[0]) | to8(p[1]) << 8 | to8(p[2]) << 16;
        }
        for p in px {
            // Exponent all ones: infinite with a zero mantissa, NaN otherwise.
            let (mut n, mut f) = (false, false);
            for c in p {
                let b = c.to_bits() & 0x7fff_ffff;
                n |= b > 0x7f80_0000;
                f |= b == 0x7f80_0000;
            }
            nan += usize::from(n);
            inf += usize::from(f);
        }
        for (o, q) in out.chunks_exact_mut(3).zip(&packed) {
            o.copy_from_slice(&q.to_le_bytes()[..3]);
        }
    }
    let img =
        image::RgbImage::from_raw(frame.width, frame.height, data).expect("one pixel per value");
    (img, nan, inf)
}

/// Rounded to 4 decimals, so JSON stays readable and stable.
pub(crate) fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// Rounded to 6 decimals (FLIP values differ by ~1e-5 across CPUs anyway).
pub(crate) fn round6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// Score from the scenes and the penalty (see the module documentation).
pub fn score(status: Status, scenes: &[SceneResult], penalty: f64) -> f64 {
    match status {
        Status::Error | Status::Timeout | Status::Crash => 0.0,
        Status::Pass | Status::Fail => {
            if scenes.is_empty() {
                return 0.0;
            }
            let passed = scenes.iter().filter(|s| s.passed).count() as f64;
            round4((passed / scenes.len() as f64 * (1.0 - penalty.clamp(0.0, 1.0))).clamp(0.0, 1.0))
        }
    }
}

/// The penalty for a set of lint codes: the sum of the table's entries, each code once, at most 1.
pub fn penalty<'a>(
    penalties: &BTreeMap<String, f64>,
    codes: impl IntoIterator<Item = &'a str>,
) -> f64 {
    let codes: std::collections::BTreeSet<&str> = codes.into_iter().collect();
    round4(
        codes
            .iter()
            .filter_map(|c| penalties.get(*c))
            .sum::<f64>()
            .min(1.0),
    )
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so readers
/// (and a rerun after a kill) see the old file or the new one, never half of one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), GradeError> {
    let err = |source| GradeError::Write {
        path: path.to_path_buf(),
        source,
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(err)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    // No fsync: this guards against a killed process (the kernel keeps what was written), not
    // a power cut, and an fsync per image doubled a submission's time.
    let mut f = std::fs::File::create(&tmp).map_err(err)?;
    f.write_all(bytes).map_err(err)?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(err)
}

/// Serializes to pretty JSON and writes atomically.
pub fn write_json_atomic<T: Serialize>(path: &Path, value: &T) -> Result<(), GradeError> {
    let mut text = serde_json::to_vec_pretty(value).map_err(|e| GradeError::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    })?;
    text.push(b'\n');
    write_atomic(path, &text)
}

/// Encodes a PNG and writes it atomically. The "up" filter alone: half the time of the adaptive
/// filter to encode and decode (a tenth of a submission's time went to PNGs), files a third
/// larger.
pub(crate) fn write_png_atomic(path: &Path, img: &image::DynamicImage) -> Result<(), GradeError> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder as _;
    let mut bytes = Vec::new();
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Fast, FilterType::Up)
        .write_image(
            img.as_bytes(),
            img.width(),
            img.height(),
            img.color().into(),
        )
        .map_err(|source| GradeError::Image {
            path: path.to_path_buf(),
            source,
        })?;
    write_atomic(path, &bytes)
}

/// FNV-1a, 64 bits: stable across Rust versions and platforms (std's hasher is not).
#[derive(Debug, Clone, Copy)]
pub struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    pub fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        // A separator, so ("ab", "c") and ("a", "bc") differ.
        self.0 ^= 0xff;
        self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
    }
    pub fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// The fingerprint of a submission under a job: the job's JSON and the name and bytes of every
/// file directly in the submission folder (what `source::load_programs` reads).
pub(crate) fn fingerprint(job_json: &[u8], submission: &Path) -> String {
    let mut h = Fnv::default();
    h.write(job_json);
    let mut files: Vec<PathBuf> = std::fs::read_dir(submission)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file())
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    for f in files {
        h.write(
            f.file_name()
                .map(|n| n.as_encoded_bytes())
                .unwrap_or_default(),
        );
        // A link is hashed by where it points, never read: its target may be a secret.
        match std::fs::symlink_metadata(&f) {
            Ok(m) if m.file_type().is_symlink() => {
                h.write(b"link:");
                h.write(
                    std::fs::read_link(&f)
                        .unwrap_or_default()
                        .as_os_str()
                        .as_encoded_bytes(),
                );
            }
            _ => h.write(&std::fs::read(&f).unwrap_or_default()),
        }
    }
    h.hex()
}

/// Paths inside an output folder (see the module documentation).
#[derive(Debug, Clone)]
pub struct OutDir {
    pub root: PathBuf,
}

impl OutDir {
    pub fn new(root: impl Into<PathBuf>) -> OutDir {
        OutDir { root: root.into() }
    }
    pub fn job(&self) -> PathBuf {
        self.root.join("job.json")
    }
    pub fn reference_dir(&self) -> PathBuf {
        self.root.join("reference")
    }
    pub(crate) fn reference_image(&self, scene: &str) -> PathBuf {
        self.reference_dir().join(format!("{scene}.png"))
    }
    pub(crate) fn reference_mask(&self, scene: &str) -> PathBuf {
        self.reference_dir().join(format!("{scene}.mask.png"))
    }
    pub fn submission(&self, name: &str) -> PathBuf {
        self.root.join("submissions").join(name)
    }
    pub fn result(&self, name: &str) -> PathBuf {
        self.submission(name).join("result.json")
    }
    pub fn partial(&self, name: &str) -> PathBuf {
        self.submission(name).join("partial.json")
    }
    pub fn gradescope(&self, name: &str) -> PathBuf {
        self.submission(name).join("results.json")
    }
    pub fn stderr(&self, name: &str) -> PathBuf {
        self.submission(name).join("stderr.txt")
    }
    /// Relative paths (as stored in [`SceneResult`]) of a scene's render and heat map.
    pub(crate) fn scene_files(name: &str, scene: &str) -> (String, String) {
        (
            format!("submissions/{name}/{scene}.png"),
            format!("submissions/{name}/{scene}.diff.png"),
        )
    }

    /// Every finished result in this folder, sorted by name.
    pub fn results(&self) -> Result<Vec<SubmissionResult>, GradeError> {
        let dir = self.root.join("submissions");
        let mut out = Vec::new();
        let entries = match std::fs::read_dir(&dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
            Err(source) => return Err(GradeError::Read { path: dir, source }),
        };
        for e in entries.flatten() {
            let path = e.path().join("result.json");
            if path.is_file() {
                out.push(read_result(&path)?);
            }
        }
        out.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(out)
    }
}

pub fn read_result(path: &Path) -> Result<SubmissionResult, GradeError> {
    let bytes = std::fs::read(path).map_err(|source| GradeError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_slice(&bytes).map_err(|e| GradeError::Parse {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests;
