//! The authoring loop: one program, rebuilt on every save, rendered with live controls.
//!
//! In: a program path (a folder or a `.wgsl` file), an optional scene and binding profile. Out:
//! a [`Session`] whose [`Session::rebuild`] re-reads the files and runs check, static lint and a
//! render ([`Build`], with the time each step took), and whose controls (the lecture's arrow keys
//! moving the point light, Ka/Kd/Ks/Ns, a toggle per light, a split view, inspect) re-render
//! without re-reading. [`watch`] reports file changes (the `notify` crate); [`server`] serves the
//! local preview page.
//!
//! Rules: a build with errors keeps the last good program and image (and says so); the session
//! never writes the student's files; every render goes through the same wgpu path as `render`
//! (lavapipe without a GPU).

pub mod server;
pub mod watch;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;
use serde::Serialize;

use crate::compile::{compile, compile_program, CompileOptions};
use crate::diagnostics::{self, SourceDb};
use crate::front::Program;
use crate::inspect::{self, pixel, InspectError, Site};
use crate::lint::{self, LintOptions};
use crate::reference::Model;
use crate::render::{self, Renderer};
use crate::roles::Profile;
use crate::scene::{Light, Scene};
use crate::source;

/// The lecture's `MoveLeft`/`MoveRight`/`MoveUp`/`MoveDown`: `position += moveSpeed * (±0.1, ...)`,
/// with `lightMoveSpeed` 1.
pub(crate) const LIGHT_STEP: f32 = 0.1;

#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("cannot load scene {path}: {message}")]
    Scene { path: PathBuf, message: String },
    #[error("{0}")]
    Usage(String),
}

/// What the split view shows beside the program.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    Off,
    /// The shipped per-fragment reference of the program's model.
    Reference,
    /// The shipped Gouraud shader of the program's model.
    Gouraud,
}

/// The live controls.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Controls {
    /// Where the arrow keys moved the point light from the scene's position.
    pub light_offset: [f32; 3],
    pub ka: f32,
    pub kd: f32,
    pub ks: f32,
    pub ns: f32,
    pub directional: bool,
    pub point: bool,
    pub spot: bool,
    pub split: Split,
    /// The inspected line, if any.
    pub inspect: Option<inspect::Target>,
}

impl Controls {
    /// The scene's own values (its material, every light on, the light where the scene puts it).
    fn of(scene: &Scene, split: Split, inspect: Option<inspect::Target>) -> Controls {
        let m = &scene.material;
        Controls {
            light_offset: [0.0; 3],
            ka: m.ka.x,
            kd: m.kd.x,
            ks: m.ks.x,
            ns: m.ns,
            directional: true,
            point: true,
            spot: true,
            split,
            inspect,
        }
    }
}

/// One control change, as the page sends it.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Control {
    /// `ArrowLeft`, `ArrowRight`, `ArrowUp`, `ArrowDown`.
    Key(String),
    Ka(f32),
    Kd(f32),
    Ks(f32),
    Ns(f32),
    Light {
        kind: String,
        on: bool,
    },
    Split(Split),
    Inspect(Option<inspect::Target>),
    Reset,
}

/// Milliseconds per step of the last rebuild or re-render.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    pub load_ms: f64,
    pub check_ms: f64,
    pub lint_ms: f64,
    pub render_ms: f64,
}

/// What inspecting a line gave.
#[derive(Debug, Clone, Serialize)]
pub struct InspectView {
    pub site: Site,
    pub min: Vec<f32>,
    pub max: Vec<f32>,
    pub mapping: String,
}

/// The outcome of the latest build, for the terminal and the page.
#[derive(Debug, Clone, Serialize)]
pub struct Build {
    /// Bumped on every change the page should show.
    pub version: u64,
    pub ok: bool,
    /// `check`'s and the lints' diagnostics, rendered as `check --format human` does (no colour).
    pub text: String,
    /// The same as JSON (`check --format json`'s entries), lint evidence included.
    pub diagnostics: serde_json::Value,
    pub errors: usize,
    pub warnings: usize,
    pub timings: Timings,
    /// Whether the image is from an earlier, good build (this one failed).
    pub stale_image: bool,
    /// Why rendering failed, when the program built but did not draw.
    pub render_error: Option<String>,
    pub inspect: Option<InspectView>,
    pub inspect_error: Option<String>,
}

/// A source file of the program, for the page.
#[derive(Debug, Clone, Serialize)]
pub struct FileView {
    pub path: String,
    pub stage: Option<String>,
    pub lines: Vec<String>,
    /// The stages whose code this file holds (`vertex`, `fragment`; both for WGSL).
    pub stages: Vec<&'static str>,
}

/// A good program with the sources it was built from, shared by the session and the renders
/// that draw it (a render runs without the session's lock, see [`server`]).
pub(crate) struct Built {
    db: SourceDb,
    program: Program,
}

/// What one rebuild made of the program's files: diagnostics, files, and the program if it built
/// without errors. Made from the path and profile alone ([`Compiler`]), so a server can make it
/// while the session goes on answering.
pub struct Compiled {
    built: Option<Arc<Built>>,
    sites: Vec<Site>,
    files: Vec<FileView>,
    ok: bool,
    text: String,
    diagnostics: serde_json::Value,
    errors: usize,
    warnings: usize,
    timings: Timings,
    /// Failed inside shadecheck: the files shown stay as they were.
    internal: bool,
}

impl Compiled {
    pub fn ok(&self) -> bool {
        self.ok
    }

    /// A build that failed inside shadecheck (a panic), shown as one error; the last good image
    /// is kept as for any failed build.
    pub(crate) fn internal_error(message: &str) -> Compiled {
        Compiled {
            built: None,
            sites: Vec::new(),
            files: Vec::new(),
            ok: false,
            text: format!("error: internal error while rebuilding: {message}\n"),
            diagnostics: serde_json::json!([{
                "severity": "error",
                "code": "internal",
                "message": format!("internal error while rebuilding: {message}"),
            }]),
            errors: 1,
            warnings: 0,
            timings: Timings::default(),
            internal: true,
        }
    }
}

/// What a rebuild reads besides the files: the program's path and the binding profile.
#[derive(Clone)]
pub struct Compiler {
    path: PathBuf,
    profile: Arc<Profile>,
}

impl Compiler {
    /// Reads the program's files: load, check, static lint (no render).
    pub fn compile(&self) -> Compiled {
        let mut db = SourceDb::new();
        let mut bindings = crate::layout::Provider::Profile(&self.profile);
        let compiled = compile(
            &mut db,
            std::slice::from_ref(&self.path),
            &mut CompileOptions::with_bindings(&mut bindings),
        );
        let (load_ms, check_ms) = (
            compiled.load_time.as_secs_f64() * 1e3,
            compiled.check_time.as_secs_f64() * 1e3,
        );
        let diags = compiled.diagnostics();
        let (programs, built): (Vec<_>, Vec<_>) = compiled
            .units
            .into_iter()
            .map(|u| (u.source, u.program))
            .unzip();
        let built = built.into_iter().next().flatten();
        let t = Instant::now();
        let errors = diags.iter().filter(|d| d.is_error()).count();
        let findings = match (&built, errors) {
            (Some(p), 0) => lint::lint(&db, p, &self.profile, &LintOptions { static_only: true }),
            _ => Vec::new(),
        };
        let lint_ms = ms(t);
        let mut all = diags.clone();
        all.extend(findings.iter().map(lint::Finding::to_diagnostic));
        let warnings = all
            .iter()
            .filter(|d| d.severity == diagnostics::Severity::Warning)
            .count();
        let files = programs
            .first()
            .map(|p| {
                let file_of = |stage: source::Stage| {
                    built
                        .as_ref()
                        .and_then(|b| b.entry(stage).map(|e| b.units[e.unit].file))
                };
                let (vs_file, fs_file) = (
                    file_of(source::Stage::Vertex),
                    file_of(source::Stage::Fragment),
                );
                p.files
                    .iter()
                    .filter(|f| f.binary.is_none())
                    .map(|f| FileView {
                        path: db.path(f.id).display().to_string(),
                        stage: f.stage.map(|s| s.name().to_string()),
                        lines: db.text(f.id).lines().map(str::to_string).collect(),
                        stages: [("vertex", vs_file), ("fragment", fs_file)]
                            .into_iter()
                            .filter(|(_, file)| *file == Some(f.id))
                            .map(|(n, _)| n)
                            .collect(),
                    })
                    .collect()
            })
            .unwrap_or_default();
        let ok = errors == 0 && built.is_some();
        let text = lint::sarif::to_human(&db, &diags, &findings, false);
        let diagnostics = lint::sarif::to_json(&db, &diags, &findings)["diagnostics"].clone();
        let (built, sites) = match built {
            Some(program) if ok => {
                let sites = inspect::sites(&db, &program);
                (Some(Arc::new(Built { db, program })), sites)
            }
            _ => (None, Vec::new()),
        };
        Compiled {
            built,
            sites,
            files,
            ok,
            text,
            diagnostics,
            errors,
            warnings,
            timings: Timings {
                load_ms,
                check_ms,
                lint_ms,
                render_ms: 0.0,
            },
            internal: false,
        }
    }
}

/// Everything one render reads, taken from the session so it can run without it.
pub(crate) struct RenderJob {
    built: Option<Arc<Built>>,
    scene: Scene,
    profile: Arc<Profile>,
    split: Split,
    inspect: Option<inspect::Target>,
}

/// What a [`RenderJob`] drew, for [`Session::apply`].
#[derive(Default)]
pub struct Rendered {
    /// `None`: there was no good program to draw.
    main: Option<Result<Vec<u8>, String>>,
    split_image: Option<Vec<u8>>,
    inspect: Option<InspectView>,
    inspect_error: Option<String>,
    render_ms: f64,
}

impl Rendered {
    /// A render that failed inside shadecheck (a panic): the image is kept, the error shown.
    pub(crate) fn internal_error(message: &str) -> Rendered {
        Rendered {
            main: Some(Err(format!("internal error while rendering: {message}"))),
            ..Rendered::default()
        }
    }
}

impl RenderJob {
    /// Renders the program (or its inspected line) and the split view.
    pub fn run(&self) -> Rendered {
        let t = Instant::now();
        let mut out = Rendered::default();
        let Some(built) = &self.built else {
            return out;
        };
        let (db, program) = (&built.db, &built.program);
        let scene = &self.scene;
        let renderer = match Renderer::shared() {
            Ok(r) => r,
            Err(e) => {
                out.main = Some(Err(e.to_string()));
                return out;
            }
        };
        let draw = |p: &Program| -> Result<render::Frame, String> {
            let bound = render::bind::bind_inferred(p, scene, &self.profile)
                .map_err(|d| render::bind::messages(&d))?;
            renderer.render(&bound, scene).map_err(|e| e.to_string())
        };
        let main = match self.inspect {
            Some(t) => match inspect::rewrite(db, program, t.stage, t.line) {
                Ok(ins) => draw(&ins.program).map(|f| {
                    let v = pixel::visualize(&f, ins.site.components, pixel::BACKGROUND);
                    out.inspect = Some(InspectView {
                        site: ins.site,
                        min: v.min,
                        max: v.max,
                        mapping: v.mapping,
                    });
                    v.image
                }),
                Err(e) => {
                    out.inspect_error = Some(e.to_string());
                    draw(program).map(|f| f.to_rgba8())
                }
            },
            None => draw(program).map(|f| f.to_rgba8()),
        };
        out.main = Some(main.map(|img| png(&img)));
        out.split_image = match self.split {
            Split::Off => None,
            s => {
                let model = Model::of_program(&program.name);
                let name = match (s, model) {
                    (Split::Reference, Model::Phong | Model::LearnOpenGl) => "phong",
                    (Split::Reference, Model::BlinnPhong) => "blinn_phong",
                    (_, Model::Phong | Model::LearnOpenGl) => "gouraud_phong",
                    (_, Model::BlinnPhong) => "gouraud_blinn_phong",
                };
                shipped(name)
                    .and_then(|p| draw(&p).ok())
                    .map(|f| png(&f.to_rgba8()))
            }
        };
        out.render_ms = ms(t);
        out
    }
}

/// What the pixel inspector reads, taken from the session so its renders run without it.
pub(crate) struct PixelJob {
    built: Arc<Built>,
    scene: Scene,
    profile: Arc<Profile>,
    version: u64,
    cached: Option<Arc<pixel::Quantities>>,
}

impl PixelJob {
    /// The build version the quantities are for.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The renders of every quantity: the session's, when it has them for this version.
    pub fn quantities(&self) -> Result<Arc<pixel::Quantities>, pixel::PixelError> {
        if let Some(q) = &self.cached {
            return Ok(Arc::clone(q));
        }
        let b = &self.built;
        pixel::render_quantities(&b.db, &b.program, &self.scene, &self.profile).map(Arc::new)
    }

    /// One pixel's report, read from `q` (no render).
    pub fn report(&self, q: &pixel::Quantities, x: u32, y: u32) -> pixel::PixelReport {
        let model = Model::of_program(&self.built.program.name);
        pixel::report_at(q, &self.scene, model, x, y)
    }
}

pub struct Session {
    compiler: Compiler,
    base_scene: Scene,
    pub controls: Controls,
    /// The last good program (a build with errors keeps it).
    current: Option<Arc<Built>>,
    files: Vec<FileView>,
    sites: Vec<Site>,
    image: Option<Vec<u8>>,
    split_image: Option<Vec<u8>>,
    build: Build,
    /// The pixel inspector's renders, for the build version they were made at.
    quantities: Option<(u64, Arc<pixel::Quantities>)>,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

fn png(img: &image::RgbaImage) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    image::DynamicImage::ImageRgba8(img.clone())
        .into_rgb8()
        .write_to(&mut out, image::ImageFormat::Png)
        .expect("PNG encoding into memory");
    out.into_inner()
}

/// The shipped reference shaders, compiled in so `preview` works from any folder.
const SHIPPED: &[(&str, &str, &str)] = &[
    (
        "phong",
        include_str!("../../shaders/glsl/phong/phong.vs"),
        include_str!("../../shaders/glsl/phong/phong.fs"),
    ),
    (
        "blinn_phong",
        include_str!("../../shaders/glsl/blinn_phong/blinn_phong.vs"),
        include_str!("../../shaders/glsl/blinn_phong/blinn_phong.fs"),
    ),
    (
        "gouraud_phong",
        include_str!("../../shaders/glsl/gouraud_phong/gouraud_phong.vs"),
        include_str!("../../shaders/glsl/gouraud_phong/gouraud_phong.fs"),
    ),
    (
        "gouraud_blinn_phong",
        include_str!("../../shaders/glsl/gouraud_blinn_phong/gouraud_blinn_phong.vs"),
        include_str!("../../shaders/glsl/gouraud_blinn_phong/gouraud_blinn_phong.fs"),
    ),
];

/// Builds one of the shipped programs from the compiled-in text.
fn shipped(name: &str) -> Option<Program> {
    let (_, vs, fs) = SHIPPED.iter().find(|(n, _, _)| *n == name)?;
    let mut db = SourceDb::new();
    let dir = PathBuf::from(format!("<shipped>/{name}"));
    let files = [("vs", vs), ("fs", fs)]
        .iter()
        .map(|(ext, text)| {
            let path = dir.join(format!("{name}.{ext}"));
            let id = db.add(&path, text.to_string());
            source::SourceFile {
                id,
                language: source::Language::Glsl,
                stage: Some(if *ext == "vs" {
                    source::Stage::Vertex
                } else {
                    source::Stage::Fragment
                }),
                binary: None,
            }
        })
        .collect();
    let src = source::Program {
        name: name.to_string(),
        files,
    };
    compile_program(&db, src, &mut CompileOptions::default()).program
}

impl Session {
    pub fn open(path: &Path, scene: Option<&Path>, profile: Profile) -> Result<Session, LiveError> {
        let base_scene = match scene {
            Some(p) => Scene::load(p).map_err(|e| LiveError::Scene {
                path: p.to_path_buf(),
                message: e.to_string(),
            })?,
            None => Scene::default(),
        };
        if !path.exists() {
            return Err(LiveError::Usage(format!(
                "{} does not exist",
                path.display()
            )));
        }
        let controls = Controls::of(&base_scene, Split::Off, None);
        let mut s = Session {
            compiler: Compiler {
                path: path.to_path_buf(),
                profile: Arc::new(profile),
            },
            base_scene,
            controls,
            current: None,
            files: Vec::new(),
            sites: Vec::new(),
            image: None,
            split_image: None,
            quantities: None,
            build: Build {
                version: 0,
                ok: false,
                text: String::new(),
                diagnostics: serde_json::json!([]),
                errors: 0,
                warnings: 0,
                timings: Timings::default(),
                stale_image: false,
                render_error: None,
                inspect: None,
                inspect_error: None,
            },
        };
        s.rebuild();
        Ok(s)
    }

    pub fn build(&self) -> &Build {
        &self.build
    }
    pub fn image(&self) -> Option<&[u8]> {
        self.image.as_deref()
    }
    pub(crate) fn split_image(&self) -> Option<&[u8]> {
        self.split_image.as_deref()
    }
    pub fn files(&self) -> &[FileView] {
        &self.files
    }
    pub fn sites(&self) -> &[Site] {
        &self.sites
    }
    /// What a rebuild reads, to rebuild without the session ([`Compiler::compile`]).
    pub fn compiler(&self) -> Compiler {
        self.compiler.clone()
    }
    /// The scene with the controls applied: what is drawn.
    pub fn scene(&self) -> Scene {
        let mut s = self.base_scene.clone();
        let c = &self.controls;
        s.material.ka = Vec3::splat(c.ka);
        s.material.kd = Vec3::splat(c.kd);
        s.material.ks = Vec3::splat(c.ks);
        s.material.ns = c.ns;
        s.lights.retain(|l| match l {
            Light::Directional(_) => c.directional,
            Light::Point(_) => c.point,
            Light::Spot(_) => c.spot,
        });
        for l in &mut s.lights {
            if let Light::Point(p) = l {
                p.position += Vec3::from(c.light_offset);
            }
        }
        s
    }
    /// The light kinds the scene has (what the toggles can switch).
    pub(crate) fn scene_lights(&self) -> Vec<&'static str> {
        let mut k: Vec<&'static str> = self.base_scene.lights.iter().map(Light::kind).collect();
        k.dedup();
        k
    }

    /// The point light's position now, if the scene has one.
    pub fn point_light(&self) -> Option<[f32; 3]> {
        self.scene().lights.iter().find_map(|l| match l {
            Light::Point(p) => Some(p.position.to_array()),
            _ => None,
        })
    }

    /// Re-reads the program's files: check, static lint, render. Errors keep the last image.
    pub fn rebuild(&mut self) {
        let c = self.compiler.compile();
        let job = c.ok().then(|| self.render_job(Some(&c)));
        self.install(c);
        if let Some(job) = job {
            let r = job.run();
            self.apply(r);
        }
    }

    /// What rendering now reads: `next`'s program when it built (it is about to be installed),
    /// else the current one (a build with errors keeps the last good program).
    pub(crate) fn render_job(&self, next: Option<&Compiled>) -> RenderJob {
        let built = match next {
            Some(c) if c.ok => c.built.clone(),
            _ => self.current.clone(),
        };
        RenderJob {
            built,
            scene: self.scene(),
            profile: Arc::clone(&self.compiler.profile),
            split: self.controls.split,
            inspect: self.controls.inspect,
        }
    }

    /// Shows a rebuild's diagnostics and files; a good build becomes the current program (its
    /// render follows through [`Session::apply`]), a failed one keeps the last good image.
    pub fn install(&mut self, c: Compiled) {
        if !c.internal {
            self.files = c.files;
        }
        let b = &mut self.build;
        b.ok = c.ok;
        b.text = c.text;
        b.diagnostics = c.diagnostics;
        b.errors = c.errors;
        b.warnings = c.warnings;
        b.timings = c.timings;
        if c.ok {
            self.sites = c.sites;
            self.current = c.built;
        } else {
            b.stale_image = self.image.is_some();
            b.version += 1;
        }
    }

    /// Shows what a render drew; a render that failed keeps the last image.
    pub(crate) fn apply(&mut self, r: Rendered) {
        let b = &mut self.build;
        b.version += 1;
        b.render_error = None;
        b.inspect = r.inspect;
        b.inspect_error = r.inspect_error;
        let Some(main) = r.main else {
            return;
        };
        match main {
            Ok(png) => {
                self.image = Some(png);
                // After a failed build the image is still the last good program's.
                b.stale_image = !b.ok;
            }
            Err(e) => b.render_error = Some(e),
        }
        self.split_image = r.split_image;
        b.timings.render_ms = r.render_ms;
    }

    /// Applies a control without rendering. Unknown keys and kinds are a usage error.
    pub(crate) fn set_control(&mut self, c: Control) -> Result<(), LiveError> {
        let k = &mut self.controls;
        match c {
            Control::Key(key) => {
                let step = match key.as_str() {
                    "ArrowLeft" => [-LIGHT_STEP, 0.0, 0.0],
                    "ArrowRight" => [LIGHT_STEP, 0.0, 0.0],
                    "ArrowUp" => [0.0, LIGHT_STEP, 0.0],
                    "ArrowDown" => [0.0, -LIGHT_STEP, 0.0],
                    other => return Err(LiveError::Usage(format!("unknown key `{other}`"))),
                };
                for (o, d) in k.light_offset.iter_mut().zip(step) {
                    *o += d;
                }
            }
            Control::Ka(v) => k.ka = finite(v, 0.0, 1.0)?,
            Control::Kd(v) => k.kd = finite(v, 0.0, 1.0)?,
            Control::Ks(v) => k.ks = finite(v, 0.0, 1.0)?,
            Control::Ns(v) => k.ns = finite(v, 0.0, 1e4)?,
            Control::Light { kind, on } => match kind.as_str() {
                "directional" => k.directional = on,
                "point" => k.point = on,
                "spot" => k.spot = on,
                other => return Err(LiveError::Usage(format!("unknown light `{other}`"))),
            },
            Control::Split(s) => k.split = s,
            Control::Inspect(line) => k.inspect = line,
            Control::Reset => *k = Controls::of(&self.base_scene, k.split, k.inspect),
        }
        Ok(())
    }

    /// Applies a control and re-renders. Unknown keys and kinds are a usage error.
    pub fn control(&mut self, c: Control) -> Result<(), LiveError> {
        self.set_control(c)?;
        let r = self.render_job(None).run();
        self.apply(r);
        Ok(())
    }

    /// What the pixel inspector reads now (the renders it made for this version, if any).
    pub(crate) fn pixel_job(&self) -> Result<PixelJob, pixel::PixelError> {
        let built = self
            .current
            .clone()
            .ok_or(pixel::PixelError::Inspect(InspectError::NoFragment))?;
        let version = self.build.version;
        Ok(PixelJob {
            built,
            scene: self.scene(),
            profile: Arc::clone(&self.compiler.profile),
            version,
            cached: self
                .quantities
                .as_ref()
                .filter(|(v, _)| *v == version)
                .map(|(_, q)| Arc::clone(q)),
        })
    }

    /// Keeps the pixel inspector's renders, if they are for the version shown now.
    pub(crate) fn keep_quantities(&mut self, version: u64, q: Arc<pixel::Quantities>) {
        if version == self.build.version {
            self.quantities = Some((version, q));
        }
    }

    /// A pixel's values from the shader beside the f64 reference's (see [`pixel::pixel_report`]);
    /// the renders are kept until the next change, so further clicks only read them.
    pub fn pixel(&mut self, x: u32, y: u32) -> Result<pixel::PixelReport, pixel::PixelError> {
        let job = self.pixel_job()?;
        let q = job.quantities()?;
        self.keep_quantities(job.version(), Arc::clone(&q));
        Ok(job.report(&q, x, y))
    }
}

fn finite(v: f32, lo: f32, hi: f32) -> Result<f32, LiveError> {
    if v.is_finite() {
        Ok(v.clamp(lo, hi))
    } else {
        Err(LiveError::Usage(format!("not a finite number: {v}")))
    }
}
