//! The subcommands: one module each, with its clap arguments and one `run`, and what they share
//! (the inputs, the `WxH` and `SLICESxSTACKS` values, the build of every program).

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};

use shadecheck::compile::{compile, BindingCheck, CompileOptions};
use shadecheck::diagnostics::{Diagnostic, SourceDb};
use shadecheck::front;
use shadecheck::layout::Manifest;
use shadecheck::reference::Model;
use shadecheck::render::Profile;
use shadecheck::scene::Scene;
use shadecheck::source::{LoadOptions, Stage};

use crate::output::{self, ColorChoice, Output};

pub mod autograder;
pub mod check;
pub mod compare;
pub mod grade;
pub mod inspect;
pub mod layout;
pub mod lint;
pub mod live;
pub mod reference;
pub mod reflect;
pub mod render;
pub mod roles;
pub mod start;
pub mod sweep;
pub mod transpile;

#[derive(Parser)]
#[command(
    name = "shadecheck",
    version,
    about = "Validate, link-check, reflect, transpile and render lighting shaders"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Colour, for stdout and stderr each: `auto` colours a terminal unless NO_COLOR is set.
    #[arg(long, global = true, value_enum, default_value = "auto")]
    color: ColorChoice,
}

/// Every command: those `shadecheck` runs itself, then those that draw (run by
/// `shadecheck-wgpu`, see [`start`]).
#[derive(Subcommand)]
enum Command {
    #[command(flatten)]
    Front(FrontCommand),
    #[command(flatten)]
    Drawing(DrawingCommand),
}

/// The commands that need no renderer.
#[derive(Subcommand)]
#[command(defer = true)]
enum FrontCommand {
    /// Parse, validate and link-check programs, and check their bindings.
    Check(check::Args),
    /// Check uniform and storage blocks against the Rust structs that fill them, and the bindings.
    Layout(layout::Args),
    /// List uniforms (with offsets), vertex inputs, varyings and fragment outputs.
    Reflect(reflect::Args),
    /// What each uniform means: role, where it came from and the evidence (name, dataflow).
    Roles(roles::Args),
    /// Translate programs to WGSL, GLSL or SPIR-V.
    Transpile(transpile::Args),
    /// The exact f64 reference image (ray-sphere, per pixel) of a scene.
    Reference(reference::Args),
    /// Compare two images: FLIP (mean, percentiles), PSNR, max abs difference, share over tolerance.
    Compare(compare::Args),
}

/// The commands that draw (wgpu), and grade's, whose children draw.
#[derive(Subcommand)]
#[command(defer = true)]
enum DrawingCommand {
    /// Render a program on the scene's object offscreen (wgpu; lavapipe without a GPU).
    Render(render::Args),
    /// Re-run check, lint and render on every save of a program; write the preview PNG.
    Watch(live::WatchArgs),
    /// A local web page (127.0.0.1 only) with the live render, diagnostics beside the source,
    /// the lecture's light controls, a split view and an exact pixel inspector.
    Preview(live::PreviewArgs),
    /// Render the value one line of the fragment shader assigns, over the object (and its range).
    Inspect(inspect::Args),
    /// Speed against error: sweep tessellation and resolution for programs, write CSV and plots.
    Sweep(sweep::Args),
    /// The findings of `check` plus lighting lints (missing specular, unclamped pow, mixed
    /// spaces, ...), each with its evidence.
    Lint(lint::Args),
    /// Grade a folder of submissions against a reference: isolated, parallel, resumable.
    Grade(grade::GradeArgs),
    /// Combine the output folders of sharded `grade` runs into one report.
    Merge(grade::MergeArgs),
    /// Gradescope autograder bundles (`autograder init DIR --reference REF`).
    #[command(subcommand)]
    Autograder(autograder::AutograderCommand),
    /// One submission, in the child process `grade` starts (internal).
    #[command(hide = true)]
    GradeOne(grade::GradeOneArgs),
}

/// `shadecheck-wgpu`: runs any command; its exit code (0 clean, 1 findings or failures, 2 usage
/// or I/O error).
pub fn run(cli: Cli) -> Result<u8> {
    run_front(cli).unwrap_or_else(|drawing| {
        let Drawing(command, out) = *drawing;
        command.run(out)
    })
}

/// A command that draws, as parsed, with its output settings.
pub struct Drawing(DrawingCommand, Output);

/// Runs a command that needs no renderer (what `shadecheck` runs itself); gives back one that
/// draws.
pub fn run_front(cli: Cli) -> Result<Result<u8>, Box<Drawing>> {
    let out = Output::new(cli.color);
    match cli.command {
        Command::Front(c) => Ok(c.run(out)),
        Command::Drawing(c) => Err(Box::new(Drawing(c, out))),
    }
}

impl FrontCommand {
    fn run(self, out: Output) -> Result<u8> {
        match self {
            FrontCommand::Check(a) => check::run(a, out),
            FrontCommand::Layout(a) => layout::run(a, out),
            FrontCommand::Reflect(a) => reflect::run(a, out),
            FrontCommand::Roles(a) => roles::run(a, out),
            FrontCommand::Transpile(a) => transpile::run(a, out),
            FrontCommand::Reference(a) => reference::run(a, out),
            FrontCommand::Compare(a) => compare::run(a, out),
        }
    }
}

impl DrawingCommand {
    fn run(self, out: Output) -> Result<u8> {
        match self {
            DrawingCommand::Render(a) => render::run(a, out),
            DrawingCommand::Watch(a) => live::watch(a),
            DrawingCommand::Preview(a) => live::preview(a),
            DrawingCommand::Inspect(a) => inspect::run(a, out),
            DrawingCommand::Sweep(a) => sweep::run(a, out),
            DrawingCommand::Lint(a) => lint::run(a, out),
            DrawingCommand::Grade(a) => grade::grade(a, out),
            DrawingCommand::Merge(a) => grade::merge(a, out),
            DrawingCommand::Autograder(c) => autograder::run(c, out),
            DrawingCommand::GradeOne(a) => grade::grade_one(a),
        }
    }
}

/// `--format` of most commands.
#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Format {
    Human,
    Json,
}

impl From<Format> for output::Format {
    fn from(f: Format) -> output::Format {
        match f {
            Format::Human => output::Format::Human,
            Format::Json => output::Format::Json,
        }
    }
}

#[derive(clap::Args)]
pub struct Inputs {
    /// Shader files (.vert .vs .frag .fs .comp .glsl .wgsl .spv) or folders (one program each).
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Stage of `.glsl` files.
    #[arg(long)]
    pub stage: Option<Stage>,
}

impl Inputs {
    /// One program's path, as `watch`, `inspect` and `sweep` take it.
    pub fn one(path: &Path) -> Inputs {
        Inputs {
            paths: vec![path.to_path_buf()],
            stage: None,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ModelArg {
    Phong,
    BlinnPhong,
    /// LearnOpenGL's convention: per-light ambient with the light's falloff, a linear spot edge.
    #[value(name = "learnopengl")]
    LearnOpenGl,
}

impl From<ModelArg> for Model {
    fn from(m: ModelArg) -> Model {
        match m {
            ModelArg::Phong => Model::Phong,
            ModelArg::BlinnPhong => Model::BlinnPhong,
            ModelArg::LearnOpenGl => Model::LearnOpenGl,
        }
    }
}

/// `WxH`, e.g. `512x512`.
#[derive(Clone, Copy)]
pub struct Size(pub u32, pub u32);

impl std::str::FromStr for Size {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (w, h) = s
            .split_once(['x', 'X', ','])
            .ok_or("expected WxH, e.g. 512x512")?;
        let w: u32 = w.trim().parse().map_err(|_| format!("bad width `{w}`"))?;
        let h: u32 = h.trim().parse().map_err(|_| format!("bad height `{h}`"))?;
        if w == 0 || h == 0 || w > 8192 || h > 8192 {
            return Err("width and height must be in 1..=8192".into());
        }
        Ok(Size(w, h))
    }
}

/// `--sphere SLICESxSTACKS`, within the scene file's bounds.
#[derive(Clone, Copy)]
pub struct Tessellation(pub u32, pub u32);

impl std::str::FromStr for Tessellation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, b) = s
            .split_once(['x', 'X', ','])
            .ok_or("expected SLICESxSTACKS, e.g. 128x64")?;
        let slices: u32 = a
            .trim()
            .parse()
            .map_err(|_| format!("bad slice count `{a}`"))?;
        let stacks: u32 = b
            .trim()
            .parse()
            .map_err(|_| format!("bad stack count `{b}`"))?;
        if !(3..=4096).contains(&slices) || !(2..=4096).contains(&stacks) {
            return Err(format!(
                "slices must be in 3..=4096 and stacks in 2..=4096 (as in a scene file), got {slices}x{stacks}"
            ));
        }
        Ok(Tessellation(slices, stacks))
    }
}

/// Per-program checks after the link check (binding checks for `check`, `lint` and `layout`).
pub type Extra<'a> = Option<&'a mut dyn BindingCheck>;

/// Loads and compiles every program ([`compile`]); returns the ones that built and all
/// diagnostics.
pub fn build_all(
    db: &mut SourceDb,
    inputs: &Inputs,
    bindings: Extra,
) -> (Vec<front::Program>, Vec<Diagnostic>) {
    let mut opts = CompileOptions {
        load: LoadOptions {
            stage: inputs.stage,
            ..LoadOptions::default()
        },
        bindings,
        ..CompileOptions::default()
    };
    compile(db, &inputs.paths, &mut opts).into_built()
}

/// A `--profile` file, or the default profile.
pub fn load_profile(p: Option<&Path>) -> Result<Profile> {
    Ok(match p {
        Some(p) => Profile::load(p)?,
        None => Profile::default(),
    })
}

/// Loads the `--host` manifest, if any; its errors point into the TOML file.
pub fn load_manifest(
    db: &mut SourceDb,
    path: Option<&Path>,
) -> Result<Option<Manifest>, Vec<Diagnostic>> {
    match path {
        None => Ok(None),
        Some(p) => Manifest::load(db, p).map(Some).map_err(|d| vec![d]),
    }
}

/// Loads a scene (or the default), reporting errors at their line in the TOML file; `size`
/// overrides its framebuffer.
pub fn load_scene(
    db: &mut SourceDb,
    path: Option<&Path>,
    size: Option<Size>,
) -> Result<Scene, Vec<Diagnostic>> {
    let mut scene = match path {
        None => Scene::default(),
        Some(p) => Scene::load_reported(db, p).map_err(|d| vec![d])?,
    };
    if let Some(Size(w, h)) = size {
        scene.render.width = w;
        scene.render.height = h;
    }
    Ok(scene)
}

/// `sweep`, `reference` and `inspect`: the scene, or its diagnostics on stderr and the exit
/// code they call for (2 for a file that cannot be read or is refused unread, 1 for a field out
/// of range).
pub fn scene_or_exit(
    db: &mut SourceDb,
    path: Option<&Path>,
    size: Option<Size>,
    out: &Output,
) -> Result<Scene, u8> {
    load_scene(db, path, size).map_err(|d| {
        out.diagnostics_to_stderr(db, &d);
        Output::exit_code(&d).max(1)
    })
}
