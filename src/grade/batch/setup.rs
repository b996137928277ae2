//! Setting up a grading run: the reference (a program, compiled as a submission is, or a folder
//! of images), the scenes that apply to it, its images and masks in `out/reference/`, and the
//! job (`out/job.json`) every child grades against.
//!
//! Rules: a program's scenes are the shipped (or given) set filtered by the light kinds it reads
//! (plus `textured` where it samples a 2D texture); an image folder's are those with a
//! `<scene>.png`. A reference that does not compile, does not bind or renders NaN/Inf is the
//! reference's error ([`SetupError::Reference`]), reported with its own diagnostics.

use std::path::{Path, PathBuf};

use image::DynamicImage;

use super::super::scenes::{self, LightKind, SceneSpec};
use super::super::{
    write_atomic, write_png_atomic, Config, Fnv, GradeError, Job, OutDir, ReferenceKind, Skipped,
    FORMAT,
};
use super::listing::has_shaders;
use crate::compile::{compile, CompileOptions, Unit};
use crate::diagnostics::{Diagnostic, SourceDb};
use crate::front;
use crate::render::{self, Renderer};
use crate::roles::Profile;

/// Why setting up failed: the reference's own diagnostics, or an I/O or usage error.
#[derive(Debug)]
pub enum SetupError {
    Reference(SourceDb, Vec<Diagnostic>),
    Grade(GradeError),
}

impl From<GradeError> for SetupError {
    fn from(e: GradeError) -> Self {
        SetupError::Grade(e)
    }
}

#[derive(Debug, Clone, Default)]
pub struct SetupOptions {
    /// A folder of scene files; the shipped set when absent.
    pub scenes: Option<PathBuf>,
    pub size: Option<[u32; 2]>,
    pub config: Config,
    pub timeout_s: f64,
    /// Model each scene's sphere only as finely as this mean FLIP needs (a reference program only).
    pub error_budget: Option<f64>,
    /// How submissions are bound (see [`Job::bind`]).
    pub bind: crate::roles::Binding,
    /// A binding profile's TOML text (see [`Job::profile`]).
    pub profile: Option<String>,
}

/// The light kinds a program reads, from what binding it resolves.
pub fn light_kinds(
    program: &front::Program,
    profile: &Profile,
) -> Result<Vec<LightKind>, Vec<Diagnostic>> {
    let bound = render::bind(program, &crate::scene::Scene::default(), profile)?;
    let mut kinds: Vec<LightKind> = bound
        .bound
        .iter()
        .filter(|(_, q)| *q != crate::roles::Quantity::FillColor)
        .filter_map(|(_, q)| q.light_kind().and_then(LightKind::from_word))
        .collect();
    kinds.sort();
    kinds.dedup();
    Ok(kinds)
}

/// Whether a program samples a 2D float texture (then the shipped `textured` scene applies).
fn samples_texture(program: &front::Program) -> bool {
    use naga::{ImageClass, ImageDimension, TypeInner};
    program.units.iter().any(|u| {
        u.module.global_variables.iter().any(|(_, g)| {
            matches!(
                u.module.types[g.ty].inner,
                TypeInner::Image {
                    dim: ImageDimension::D2,
                    arrayed: false,
                    class: ImageClass::Sampled {
                        kind: naga::ScalarKind::Float,
                        multi: false,
                    },
                }
            )
        })
    })
}

/// Builds the reference, chooses the scenes that apply, renders (or copies) the reference
/// images into `out/reference/` and writes `out/job.json`. Returns the job and its JSON.
pub fn setup(
    reference: &Path,
    opts: &SetupOptions,
    out: &OutDir,
) -> Result<(Job, Vec<u8>), SetupError> {
    // A folder of scenes is read first, so its errors come before the reference's.
    let own_set = match &opts.scenes {
        Some(dir) => Some(scenes::load_dir(dir)?),
        None => None,
    };
    let set_for = |textured: bool| {
        own_set
            .clone()
            .unwrap_or_else(|| scenes::default_set_for(textured))
    };
    let ref_dir = out.reference_dir();
    std::fs::create_dir_all(&ref_dir).map_err(|source| GradeError::Write {
        path: ref_dir.clone(),
        source,
    })?;
    let profile = match &opts.profile {
        None => Profile::default(),
        Some(text) => Profile::from_toml_str(text)
            .map_err(|message| GradeError::Usage(format!("the binding profile: {message}")))?,
    };
    let chosen = if has_shaders(reference) {
        program_reference(reference, opts, out, &profile, &set_for)?
    } else {
        image_reference(reference, opts, out, &set_for)?
    };
    let job = Job {
        format: FORMAT,
        version: env!("CARGO_PKG_VERSION").to_string(),
        reference: reference.display().to_string(),
        reference_kind: chosen.kind,
        reference_hash: reference_hash(out, &chosen.specs),
        light_kinds: chosen.kinds,
        scenes: chosen.specs,
        skipped: chosen.skipped,
        size: opts.size,
        config: opts.config.clone(),
        timeout_s: opts.timeout_s,
        reference_sources: chosen.sources,
        bind: opts.bind,
        profile: opts.profile.clone(),
    };
    let json = serde_json::to_vec_pretty(&job).expect("a job serializes");
    write_atomic(&out.job(), &json)?;
    Ok((job, json))
}

/// What a reference gives the job: its kind, the light kinds it reads, the scenes that apply
/// and those skipped, and (for a program) the hash of its sources.
struct Chosen {
    kind: ReferenceKind,
    kinds: Vec<LightKind>,
    specs: Vec<SceneSpec>,
    skipped: Vec<Skipped>,
    sources: String,
}

/// A reference program: compiled as a submission is (`one::grade`), the scenes for the light
/// kinds it reads, each sphere fitted to the error budget if one is set, and each scene rendered
/// into `out/reference/` (a NaN or Inf in the reference is the reference's error).
fn program_reference(
    reference: &Path,
    opts: &SetupOptions,
    out: &OutDir,
    profile: &Profile,
    set_for: &dyn Fn(bool) -> Vec<SceneSpec>,
) -> Result<Chosen, SetupError> {
    let mut db = SourceDb::new();
    // Compiled as a submission is, links read: the reference is the grader's.
    let mut bindings = crate::layout::Provider::Profile(profile);
    let compiled = compile(
        &mut db,
        &[reference.to_path_buf()],
        &mut CompileOptions::with_bindings(&mut bindings),
    );
    let diags = compiled.diagnostics();
    let compiles = compiled.compiles();
    let (source, program) = match compiled.units.into_iter().next() {
        Some(Unit {
            source,
            program: Some(p),
            ..
        }) if compiles => (source, p),
        _ => return Err(SetupError::Reference(db, diags)),
    };
    let sources = super::super::sources_hash(&db, &source);
    let kinds = light_kinds(&program, profile).map_err(|d| SetupError::Reference(db.clone(), d))?;
    let set = set_for(samples_texture(&program));
    let (mut specs, skipped) = scenes::applicable(set, &kinds, opts.size)?;
    let renderer = Renderer::shared().map_err(GradeError::from)?;
    if let Some(budget) = opts.error_budget {
        for spec in &mut specs {
            fit_sphere(renderer, &program, spec, &kinds, opts.size, budget)?;
        }
    }
    for spec in &specs {
        render_reference(
            renderer, &db, &program, profile, spec, &kinds, opts.size, out,
        )?;
    }
    Ok(Chosen {
        kind: ReferenceKind::Program,
        kinds,
        specs,
        skipped,
        sources,
    })
}

/// A scene the reference applies to, prepared (`applicable` kept only scenes that prepare).
fn prepared(spec: &SceneSpec, kinds: &[LightKind], size: Option<[u32; 2]>) -> crate::scene::Scene {
    match scenes::prepare(spec, kinds, size) {
        Ok(Ok(s)) => s,
        _ => unreachable!("applicable() kept only scenes that prepare"),
    }
}

/// Models the scene's sphere only as finely as the error budget (mean FLIP) needs.
fn fit_sphere(
    renderer: &Renderer,
    program: &front::Program,
    spec: &mut SceneSpec,
    kinds: &[LightKind],
    size: Option<[u32; 2]>,
    budget: f64,
) -> Result<(), GradeError> {
    let scene = prepared(spec, kinds, size);
    let chosen =
        super::super::budget::choose_converged(renderer, &program.name, program, &scene, budget)
            .map_err(|e| GradeError::Usage(format!("error budget, scene {}: {e}", spec.name)))?;
    if let Some((t, _)) = chosen {
        spec.sphere = Some([t.slices, t.stacks]);
    }
    Ok(())
}

/// Renders the reference program in one scene and writes its image and coverage mask.
#[allow(clippy::too_many_arguments)]
fn render_reference(
    renderer: &Renderer,
    db: &SourceDb,
    program: &front::Program,
    profile: &Profile,
    spec: &SceneSpec,
    kinds: &[LightKind],
    size: Option<[u32; 2]>,
    out: &OutDir,
) -> Result<(), SetupError> {
    let scene = prepared(spec, kinds, size);
    let bound =
        render::bind(program, &scene, profile).map_err(|d| SetupError::Reference(db.clone(), d))?;
    let frame = renderer.render(&bound, &scene).map_err(GradeError::from)?;
    if let Some(d) = render::nan::explain(&frame, &scene) {
        let d = d.with_note(format!(
            "the reference renders NaN or Inf in scene `{}`: fix the reference",
            spec.name
        ));
        return Err(SetupError::Reference(db.clone(), vec![d]));
    }
    write_png_atomic(
        &out.reference_image(&spec.name),
        &DynamicImage::ImageRgb8(super::super::frame_rgb8(&frame).0),
    )?;
    let mask = image::GrayImage::from_raw(
        frame.width,
        frame.height,
        frame
            .coverage_mask()
            .iter()
            .map(|c| if *c { 255 } else { 0 })
            .collect(),
    )
    .expect("one value per pixel");
    write_png_atomic(
        &out.reference_mask(&spec.name),
        &DynamicImage::ImageLuma8(mask),
    )?;
    Ok(())
}

/// A folder of images named after the scenes (`<scene>.png`, optionally `<scene>.mask.png`):
/// every light kind stays on; scenes without an image are skipped; the images are copied into
/// `out/reference/`.
fn image_reference(
    reference: &Path,
    opts: &SetupOptions,
    out: &OutDir,
    set_for: &dyn Fn(bool) -> Vec<SceneSpec>,
) -> Result<Chosen, SetupError> {
    if opts.error_budget.is_some() {
        return Err(GradeError::Usage(
            "--error-budget needs a reference program (its renders are the truth the budget is measured against), not a folder of images".into(),
        )
        .into());
    }
    let kinds = LightKind::ALL.to_vec();
    let mut with_image = Vec::new();
    let mut skipped = Vec::new();
    for spec in set_for(reference.join("textured.png").is_file()) {
        if reference.join(format!("{}.png", spec.name)).is_file() {
            with_image.push(spec);
        } else {
            skipped.push(Skipped {
                scene: spec.name.clone(),
                reason: format!("no {}.png in the reference folder", spec.name),
            });
        }
    }
    if with_image.is_empty() {
        return Err(GradeError::Usage(format!(
            "{} holds neither shader files nor images named after the scenes (<scene>.png)",
            reference.display()
        ))
        .into());
    }
    let (specs, more) = scenes::applicable(with_image, &kinds, opts.size)?;
    skipped.extend(more);
    for spec in &specs {
        for (from, to) in [
            (
                reference.join(format!("{}.png", spec.name)),
                out.reference_image(&spec.name),
            ),
            (
                reference.join(format!("{}.mask.png", spec.name)),
                out.reference_mask(&spec.name),
            ),
        ] {
            if from.is_file() {
                let bytes = std::fs::read(&from)
                    .map_err(|source| GradeError::Read { path: from, source })?;
                write_atomic(&to, &bytes)?;
            } else {
                let _ = std::fs::remove_file(&to);
            }
        }
    }
    Ok(Chosen {
        kind: ReferenceKind::Images,
        kinds,
        specs,
        skipped,
        sources: String::new(),
    })
}

/// The hash of the reference images and masks as written: results graded against other ones
/// are stale.
fn reference_hash(out: &OutDir, specs: &[SceneSpec]) -> String {
    let mut h = Fnv::default();
    for spec in specs {
        for p in [
            out.reference_image(&spec.name),
            out.reference_mask(&spec.name),
        ] {
            h.write(&std::fs::read(&p).unwrap_or_default());
        }
    }
    h.hex()
}
