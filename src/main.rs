//! The `shadecheck` command line: parses arguments, calls the library, prints, picks the exit
//! code (0 clean, 1 findings or failures, 2 usage or I/O error).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod cli_autograder;
mod cli_grade;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

use shadecheck::diagnostics::{self, Diagnostic, SourceDb};
use shadecheck::layout::{self, Manifest, MapEntry, Provider};
use shadecheck::reference::{self, Model};
use shadecheck::render::{self, Profile, Renderer};
use shadecheck::roles;
use shadecheck::scene::Scene;
use shadecheck::source::{self, LoadOptions, Stage};
use shadecheck::{check, compare, front, reflect, transpile};

#[derive(Parser)]
#[command(
    name = "shadecheck",
    version,
    about = "Validate, link-check, reflect, transpile and render lighting shaders"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum Format {
    Human,
    Json,
}

#[derive(Clone, Copy, ValueEnum)]
enum ColorChoice {
    Auto,
    Always,
    Never,
}

#[derive(clap::Args)]
struct Inputs {
    /// Shader files (.vert .vs .frag .fs .comp .glsl .wgsl .spv) or folders (one program each).
    #[arg(required = true)]
    paths: Vec<PathBuf>,
    /// Stage of `.glsl` files.
    #[arg(long)]
    stage: Option<Stage>,
}

#[derive(Clone, Copy, ValueEnum)]
enum To {
    Wgsl,
    Glsl,
    Spv,
}

#[derive(Clone, Copy, ValueEnum)]
enum ModelArg {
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
struct Size(u32, u32);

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
struct Tessellation(u32, u32);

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

#[derive(Subcommand)]
enum Command {
    /// Parse, validate and link-check programs, and check their bindings.
    Check {
        #[command(flatten)]
        inputs: Inputs,
        /// Host manifest (TOML): the uniforms the host sets. Without it, uniforms are checked
        /// against the renderer's binding profile (as warnings).
        #[arg(long, value_name = "FILE")]
        host: Option<PathBuf>,
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
        #[arg(long, value_enum, default_value = "auto")]
        color: ColorChoice,
    },
    /// Check uniform and storage blocks against the Rust structs that fill them, and the bindings.
    Layout {
        #[command(flatten)]
        inputs: Inputs,
        /// The Rust file holding the host structs (repeatable); the `mod name;` files it
        /// declares are read too, so aliases, newtypes and consts resolve across them.
        #[arg(long, value_name = "FILE.rs", required = true)]
        rust: Vec<PathBuf>,
        /// Pair a struct with a block by name (repeatable); `default` names GL's loose uniforms.
        #[arg(long = "map", value_name = "RUST_STRUCT=BLOCK")]
        map: Vec<MapEntry>,
        /// Host manifest (TOML) for the uniforms set by name (see `check --host`).
        #[arg(long, value_name = "FILE")]
        host: Option<PathBuf>,
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
        #[arg(long, value_enum, default_value = "auto")]
        color: ColorChoice,
    },
    /// List uniforms (with offsets), vertex inputs, varyings and fragment outputs.
    Reflect {
        #[command(flatten)]
        inputs: Inputs,
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
    },
    /// What each uniform means: role, where it came from and the evidence (name, dataflow).
    Roles {
        #[command(flatten)]
        inputs: Inputs,
        /// Binding profile (TOML); its lines always win over inference.
        #[arg(long)]
        profile: Option<PathBuf>,
        /// Write what was inferred as a profile file, to edit and pass back with --profile.
        #[arg(long)]
        emit_profile: Option<PathBuf>,
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
    },
    /// Translate programs to WGSL, GLSL or SPIR-V.
    Transpile {
        #[command(flatten)]
        inputs: Inputs,
        #[arg(long, value_enum)]
        to: To,
        /// GLSL version to write: 330, 450 or 300es.
        #[arg(long, default_value = "330")]
        glsl_version: transpile::GlslVersion,
        /// Flip gl_Position.y in SPIR-V for raw Vulkan consumers (wgpu wants no flip).
        #[arg(long)]
        flip_y: bool,
        /// Output file (one output) or directory (several); stdout when absent (text only).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Render a program on the scene's object offscreen (wgpu; lavapipe without a GPU).
    Render {
        #[command(flatten)]
        inputs: Inputs,
        /// Scene file (TOML); the lecture's demo scene when absent.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Binding profile (TOML) that renames or adds uniform names.
        #[arg(long)]
        profile: Option<PathBuf>,
        /// Output PNG (8-bit, as GL's default framebuffer).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Override the scene's framebuffer size.
        #[arg(long)]
        size: Option<Size>,
        /// Override the sphere's tessellation, SLICESxSTACKS (e.g. 128x64; slices 3..=4096,
        /// stacks 2..=4096, as in a scene file).
        #[arg(long)]
        sphere: Option<Tessellation>,
        /// Pick the coarsest sphere whose render is within this mean FLIP of the exact reference.
        #[arg(long, conflicts_with = "sphere")]
        error_budget: Option<f64>,
        /// Also compare with the exact f64 reference of this model (sphere scenes).
        #[arg(long, value_enum)]
        against: Option<ModelArg>,
        /// Bind by names only, as a fixed host does: a uniform the profile does not name is an
        /// error (without it, roles are inferred and what nothing explains is neutral).
        #[arg(long)]
        strict: bool,
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
    },
    /// Re-run check, lint and render on every save of a program; write the preview PNG.
    Watch {
        /// The program: a folder (its shader files) or a .wgsl file.
        program: PathBuf,
        #[arg(long)]
        scene: Option<PathBuf>,
        #[arg(long)]
        profile: Option<PathBuf>,
        /// Where the preview PNG goes (the last good render).
        #[arg(short, long, default_value = "preview.png")]
        output: PathBuf,
    },
    /// A local web page (127.0.0.1 only) with the live render, diagnostics beside the source,
    /// the lecture's light controls, a split view and an exact pixel inspector.
    Preview {
        /// The program: a folder (its shader files) or a .wgsl file.
        program: PathBuf,
        #[arg(long)]
        scene: Option<PathBuf>,
        #[arg(long)]
        profile: Option<PathBuf>,
        /// Port on 127.0.0.1 (0: any free port; the URL is printed).
        #[arg(long, default_value_t = 8330)]
        port: u16,
    },
    /// Render the value one line of the fragment shader assigns, over the object (and its range).
    Inspect {
        /// The program: a folder (its shader files) or a .wgsl file.
        program: PathBuf,
        /// 1-based line of the fragment stage's file (or, with `--in vertex`, the vertex
        /// stage's); without it, list the inspectable lines.
        #[arg(long)]
        line: Option<usize>,
        /// Whose file `--line` is in: `fragment` or `vertex` (Gouraud shading).
        #[arg(long = "in", value_name = "STAGE", default_value = "fragment")]
        in_stage: Stage,
        #[arg(long)]
        scene: Option<PathBuf>,
        #[arg(long)]
        profile: Option<PathBuf>,
        /// Output PNG of the value.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Print the program's quantities at this pixel beside the exact reference's (X,Y).
        #[arg(long, value_name = "X,Y")]
        pixel: Option<Size>,
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
    },
    /// Speed against error: sweep tessellation and resolution for programs, write CSV and plots.
    Sweep {
        /// Programs (each path is one program: a folder or a .wgsl file).
        #[arg(required = true)]
        programs: Vec<PathBuf>,
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Output folder for sweep.csv, sweep.png and sweep.svg.
        #[arg(long, default_value = "sweep-out")]
        out: PathBuf,
        /// Resolutions, comma-separated WxH.
        #[arg(long, value_delimiter = ',', default_value = "512x512")]
        sizes: Vec<Size>,
        /// Draws timed per configuration (the median is reported).
        #[arg(long, default_value_t = 15)]
        runs: usize,
    },
    /// The exact f64 reference image (ray-sphere, per pixel) of a scene.
    Reference {
        #[arg(long)]
        scene: Option<PathBuf>,
        #[arg(long, value_enum, default_value = "phong")]
        model: ModelArg,
        #[arg(short, long)]
        output: PathBuf,
        #[arg(long)]
        size: Option<Size>,
    },
    /// Compare two images: FLIP (mean, percentiles), PSNR, max abs difference, share over tolerance.
    Compare {
        reference: PathBuf,
        test: PathBuf,
        /// Write the FLIP heat map here.
        #[arg(long)]
        diff: Option<PathBuf>,
        /// Per-channel tolerance (0..255) for the over-tolerance share.
        #[arg(long, default_value_t = compare::DEFAULT_TOLERANCE)]
        tolerance: u8,
        #[arg(long, value_enum, default_value = "human")]
        format: Format,
    },
    /// The findings of `check` plus lighting lints (missing specular, unclamped pow, mixed
    /// spaces, ...), each with its evidence.
    Lint {
        #[command(flatten)]
        inputs: Inputs,
        #[arg(long, value_enum, default_value = "human")]
        format: LintFormat,
        /// Static evidence only: no render probes.
        #[arg(long = "static")]
        static_only: bool,
        /// Binding profile (TOML): which uniform is which scene quantity (and so which space).
        #[arg(long)]
        profile: Option<PathBuf>,
        #[arg(long, value_enum, default_value = "auto")]
        color: ColorChoice,
    },
    /// Grade a folder of submissions against a reference: isolated, parallel, resumable.
    Grade(cli_grade::GradeArgs),
    /// Combine the output folders of sharded `grade` runs into one report.
    Merge(cli_grade::MergeArgs),
    /// Gradescope autograder bundles (`autograder init DIR --reference REF`).
    #[command(subcommand)]
    Autograder(cli_autograder::AutograderCommand),
    /// One submission, in the child process `grade` starts (internal).
    #[command(hide = true)]
    GradeOne(cli_grade::GradeOneArgs),
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum LintFormat {
    Human,
    Json,
    /// SARIF 2.1.0 (GitHub code scanning).
    Sarif,
}

fn main() -> ExitCode {
    // The Vulkan loader prints an error line when XDG_RUNTIME_DIR is unset (CI, containers).
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    // Panics inside naga are caught and reported as diagnostics; keep the default hook's noise off
    // unless asked for.
    if std::env::var_os("SHADECHECK_BACKTRACE").is_none() {
        std::panic::set_hook(Box::new(|_| {}));
    }
    // The pipeline runs on a thread with a stack sized for the depth guard's limits: naga's
    // parsers and back ends recurse once per nesting level (the main thread has 8 MiB).
    let work = || std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(Cli::parse())));
    let outcome = std::thread::Builder::new()
        .name("shadecheck".into())
        .stack_size(shadecheck::source::guard::STACK_BYTES)
        .spawn(work)
        .map(|h| h.join().unwrap_or_else(Err))
        .unwrap_or_else(|_| work());
    match outcome {
        Ok(Ok(code)) => ExitCode::from(code),
        Ok(Err(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(p) => {
            let msg = diagnostics::panic_message(&*p).unwrap_or_default();
            eprintln!("internal error: {msg} (set SHADECHECK_BACKTRACE=1 for details)");
            ExitCode::from(2)
        }
    }
}

fn use_color(c: ColorChoice) -> bool {
    match c {
        ColorChoice::Always => true,
        ColorChoice::Never => false,
        ColorChoice::Auto => {
            std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none()
        }
    }
}

fn exit_code(diags: &[Diagnostic]) -> u8 {
    if diags.iter().any(source::is_io_failure) {
        2
    } else if diags.iter().any(Diagnostic::is_error) {
        1
    } else {
        0
    }
}

fn print_diags(db: &SourceDb, diags: &[Diagnostic], format: Format, color: bool) {
    match format {
        Format::Json => println!("{}", diagnostics::to_json(db, diags)),
        Format::Human => {
            print!("{}", diagnostics::render_human(db, diags, color));
            let errors = diags.iter().filter(|d| d.is_error()).count();
            let warnings = diags
                .iter()
                .filter(|d| d.severity == diagnostics::Severity::Warning)
                .count();
            if errors + warnings > 0 {
                eprintln!("{errors} error(s), {warnings} warning(s)");
            }
        }
    }
}

/// Per-program checks after the link check (binding checks for `check` and `layout`).
type Extra<'a> = Option<&'a mut dyn FnMut(&front::Program) -> Vec<Diagnostic>>;

/// Loads and builds every program; returns the valid ones and all diagnostics.
/// Whether a program's roles read a spot light.
fn reads_spot(r: &roles::Roles) -> bool {
    r.assigned
        .iter()
        .any(|a| a.quantity.and_then(|q| q.light_kind()) == Some("spot"))
}

fn build_all(
    db: &mut SourceDb,
    inputs: &Inputs,
    mut extra: Extra,
) -> (Vec<front::Program>, Vec<Diagnostic>) {
    let opts = LoadOptions {
        stage: inputs.stage,
        ..LoadOptions::default()
    };
    let (programs, mut diags) = source::load_programs(db, &inputs.paths, &opts);
    let mut built = Vec::new();
    for p in &programs {
        let (program, d) = front::build(db, p);
        diags.extend(d);
        if let Some(program) = program {
            diags.extend(check::link(&program));
            if let Some(f) = extra.as_mut() {
                diags.extend(f(&program));
            }
            built.push(program);
        }
    }
    (built, diags)
}

fn run(cli: Cli) -> Result<u8> {
    match cli.command {
        Command::Check {
            inputs,
            host,
            format,
            color,
        } => {
            let mut db = SourceDb::new();
            let manifest = match load_manifest(&mut db, host.as_deref()) {
                Ok(m) => m,
                Err(d) => {
                    print_diags(&db, &d, format, use_color(color));
                    return Ok(2);
                }
            };
            let profile = Profile::default();
            let provider = match &manifest {
                Some(m) => Provider::Manifest(m),
                None => Provider::Profile(&profile),
            };
            let mut bindings = |p: &front::Program| layout::binding_checks(p, provider);
            let (_, diags) = build_all(&mut db, &inputs, Some(&mut bindings));
            print_diags(&db, &diags, format, use_color(color));
            Ok(exit_code(&diags))
        }
        Command::Layout {
            inputs,
            rust,
            map,
            host,
            format,
            color,
        } => {
            let mut db = SourceDb::new();
            let manifest = match load_manifest(&mut db, host.as_deref()) {
                Ok(m) => m,
                Err(d) => {
                    print_diags(&db, &d, format, use_color(color));
                    return Ok(2);
                }
            };
            let mut rust_files = Vec::new();
            for r in &rust {
                match layout::rust::add_crate(&mut db, r) {
                    Ok(ids) => rust_files.extend(ids),
                    Err(layout::rust::RustFileError::TooDeep(d)) => {
                        print_diags(&db, &[d], format, use_color(color));
                        return Ok(2);
                    }
                    Err(e) => return Err(e.into()),
                }
            }
            let structs = match layout::rust::read_all(&db, &rust_files) {
                Ok(s) => s,
                Err(d) => {
                    print_diags(&db, &[d], format, use_color(color));
                    return Ok(1);
                }
            };
            let profile = Profile::default();
            let mut pairs = Vec::new();
            let mut check_layout = |p: &front::Program| {
                let report = layout::check_structs(p, &structs, &map);
                let mut diags = report.diagnostics.clone();
                // Blocks a struct fills need no names; without a manifest, an unpaired block is
                // reported by the pairing, not once more member by member.
                let mut provided = report.paired.clone();
                let provider = match &manifest {
                    Some(m) => Provider::Manifest(m),
                    None => {
                        diags.extend(layout::unpaired(p, &structs, &report));
                        provided.extend(layout::blocks(p).into_iter().filter(|b| !b.default_block));
                        Provider::Profile(&profile)
                    }
                };
                diags.extend(layout::bindings::binding_checks_except(
                    p, provider, &provided,
                ));
                pairs.push((p.name.clone(), report.pairs));
                diags
            };
            let (_, diags) = build_all(&mut db, &inputs, Some(&mut check_layout));
            match format {
                Format::Json => println!(
                    "{}",
                    serde_json::to_string_pretty(&serde_json::json!({
                        "programs": pairs.iter().map(|(name, p)| serde_json::json!({
                            "program": name,
                            "pairs": p,
                        })).collect::<Vec<_>>(),
                        "diagnostics": diagnostics::to_json_value(&db, &diags)["diagnostics"],
                    }))?
                ),
                Format::Human => {
                    for (name, ps) in &pairs {
                        if ps.is_empty() {
                            let files: Vec<String> =
                                rust.iter().map(|r| r.display().to_string()).collect();
                            println!(
                                "{name}: no struct of {} pairs with a block",
                                files.join(", ")
                            );
                        }
                        for p in ps {
                            println!(
                                "{name}: `{}` = {} `{}` (Rust {} bytes, shader {} bytes): {}",
                                p.rust,
                                layout::rule_word(p.rule),
                                p.block,
                                p.rust_size,
                                p.shader_size,
                                match p.findings {
                                    0 => "ok".to_string(),
                                    n => format!("{n} finding(s)"),
                                }
                            );
                        }
                    }
                    print_diags(&db, &diags, Format::Human, use_color(color));
                }
            }
            // A `--map` naming nothing is a usage error.
            if diags.iter().any(|d| d.code == "layout-block") {
                return Ok(2);
            }
            Ok(exit_code(&diags))
        }
        Command::Reflect { inputs, format } => {
            let mut db = SourceDb::new();
            let (programs, diags) = build_all(&mut db, &inputs, None);
            let reflections: Vec<_> = programs.iter().map(reflect::reflect).collect();
            match format {
                Format::Json => println!(
                    "{}",
                    serde_json::to_string_pretty(&serde_json::json!({
                        "programs": reflections,
                        "diagnostics": diagnostics::to_json_value(&db, &diags)["diagnostics"],
                    }))?
                ),
                Format::Human => {
                    for r in &reflections {
                        print!("{}", reflect::render_human(r));
                    }
                    eprint!("{}", diagnostics::render_human(&db, &diags, false));
                }
            }
            Ok(exit_code(&diags))
        }
        Command::Roles {
            inputs,
            profile,
            emit_profile,
            format,
        } => {
            let mut db = SourceDb::new();
            let (programs, mut diags) = build_all(&mut db, &inputs, None);
            let profile = match &profile {
                Some(p) => Profile::load(p)?,
                None => Profile::default(),
            };
            let mut tables = Vec::new();
            let mut emitted = String::new();
            for p in &programs {
                let r = roles::infer(p, &profile, roles::Options::ROLES);
                diags.extend(r.diagnostics.iter().cloned());
                emitted.push_str(&r.to_profile_toml());
                tables.push((p.name.clone(), r));
            }
            if let Some(path) = &emit_profile {
                std::fs::write(path, &emitted)
                    .with_context(|| format!("cannot write {}", path.display()))?;
            }
            match format {
                Format::Json => println!(
                    "{}",
                    serde_json::to_string_pretty(&serde_json::json!({
                        "programs": tables.iter().map(|(name, r)| serde_json::json!({
                            "program": name,
                            "uniforms": r.assigned,
                        })).collect::<Vec<_>>(),
                        "diagnostics": diagnostics::to_json_value(&db, &diags)["diagnostics"],
                    }))?
                ),
                Format::Human => {
                    for (name, r) in &tables {
                        print!("{}", roles::render_table(name, r));
                    }
                    eprint!(
                        "{}",
                        diagnostics::render_human(&db, &diags, use_color(ColorChoice::Auto))
                    );
                }
            }
            Ok(exit_code(&diags))
        }
        Command::Transpile {
            inputs,
            to,
            glsl_version,
            flip_y,
            output,
        } => {
            let mut db = SourceDb::new();
            let (programs, mut diags) = build_all(&mut db, &inputs, None);
            let target = match to {
                To::Wgsl => transpile::Target::Wgsl,
                To::Glsl => transpile::Target::Glsl(glsl_version),
                To::Spv => transpile::Target::SpirV { flip_y },
            };
            let mut outputs = Vec::new();
            if !diags.iter().any(Diagnostic::is_error) {
                for p in &programs {
                    match transpile::transpile(&db, p, target) {
                        Ok(o) => outputs.extend(o),
                        Err(d) => diags.push(d),
                    }
                }
            }
            if !diags.is_empty() {
                eprint!(
                    "{}",
                    diagnostics::render_human(&db, &diags, use_color(ColorChoice::Auto))
                );
            }
            if diags.iter().any(Diagnostic::is_error) {
                return Ok(exit_code(&diags));
            }
            write_outputs(&outputs, output.as_deref())?;
            Ok(0)
        }
        Command::Render {
            inputs,
            scene,
            profile,
            output,
            size,
            sphere,
            error_budget,
            against,
            strict,
            format,
        } => {
            let mut db = SourceDb::new();
            let (programs, mut diags) = build_all(&mut db, &inputs, None);
            let scene_path = scene.clone();
            let scene = match load_scene(&mut db, scene.as_deref(), size) {
                Ok(mut s) => {
                    if let Some(Tessellation(slices, stacks)) = sphere {
                        s.set_sphere(slices, stacks);
                    }
                    Some(s)
                }
                Err(d) => {
                    diags.extend(d);
                    None
                }
            };
            let profile = match &profile {
                Some(p) => Profile::load(p)?,
                None => Profile::default(),
            };
            let mut reports = Vec::new();
            if let (Some(scene), false) = (&scene, diags.iter().any(Diagnostic::is_error)) {
                let options = if strict {
                    roles::Options::NAMES
                } else {
                    roles::Options::ROLES
                };
                for program in &programs {
                    let inferred = roles::infer(program, &profile, options);
                    let mut scene = scene.clone();
                    scene.lights_per_kind = inferred.lights_per_kind();
                    if scene_path.is_none() && reads_spot(&inferred) {
                        scene.lights.push(shadecheck::scene::default_spot());
                        diags.push(Diagnostic::note(
                            "default-spot",
                            "the program reads a spot light and no scene was given: the HW2 skeleton's spot light (at (0, 1, 0), aimed down) is added to the lecture's scene",
                        ));
                    }
                    let bound = match render::bind_roles(program, &scene, &inferred, &profile) {
                        Ok(b) => b,
                        Err(d) => {
                            diags.extend(d);
                            continue;
                        }
                    };
                    diags.extend(bound.notes.iter().cloned());
                    let renderer = Renderer::shared()?;
                    if let Some(budget) = error_budget {
                        let (chosen, tried) = shadecheck::sweep::choose_tessellation(
                            &program.name,
                            program,
                            &scene,
                            budget,
                        )?;
                        let trail: Vec<String> = tried
                            .iter()
                            .map(|s| format!("{}x{}: {:.5}", s.slices, s.stacks, s.mean_flip))
                            .collect();
                        match chosen {
                            Some(c) => {
                                eprintln!(
                                    "error budget {budget}: sphere {}x{} ({})",
                                    c.slices,
                                    c.stacks,
                                    trail.join(", ")
                                );
                                scene.set_sphere(c.slices, c.stacks);
                            }
                            None => {
                                diags.push(Diagnostic::warning(
                                    "error-budget",
                                    format!("no tessellation meets mean FLIP {budget} ({}); drawing the finest", trail.join(", ")),
                                ));
                                if let Some(finest) = tried.last() {
                                    scene.set_sphere(finest.slices, finest.stacks);
                                }
                            }
                        }
                    }
                    let scene = &scene;
                    let frame = match renderer.render(&bound, scene) {
                        Ok(f) => f,
                        Err(e) => {
                            diags.push(Diagnostic::error("render", e.to_string()));
                            continue;
                        }
                    };
                    if let Some(out) = &output {
                        frame
                            .to_rgba8()
                            .save(out)
                            .with_context(|| format!("cannot write {}", out.display()))?;
                    }
                    let (nan, inf) = frame.nan_inf();
                    diags.extend(render::nan::explain(&frame, scene));
                    let against_reference = match against {
                        // The reference samples the textures the binding gave.
                        Some(m) => Some(reference::error_stats(
                            &frame,
                            &bound.reference_scene(scene),
                            m.into(),
                        )?),
                        None => None,
                    };
                    reports.push(RenderReport {
                        program: program.name.clone(),
                        adapter: renderer.info.clone(),
                        width: frame.width,
                        height: frame.height,
                        covered_pixels: frame.covered(),
                        nan_pixels: nan,
                        inf_pixels: inf,
                        draw_ms: frame.draw_time.as_secs_f64() * 1e3,
                        output: output.as_ref().map(|p| p.display().to_string()),
                        against_reference,
                    });
                }
            }
            match format {
                Format::Json => println!(
                    "{}",
                    serde_json::to_string_pretty(&serde_json::json!({
                        "renders": reports,
                        "diagnostics": diagnostics::to_json_value(&db, &diags)["diagnostics"],
                    }))?
                ),
                Format::Human => {
                    for r in &reports {
                        println!(
                            "{}: {}x{} on {} ({}), {} pixels covered, {} NaN, {} Inf, draw {:.1} ms{}",
                            r.program,
                            r.width,
                            r.height,
                            r.adapter.name,
                            r.adapter.backend,
                            r.covered_pixels,
                            r.nan_pixels,
                            r.inf_pixels,
                            r.draw_ms,
                            r.output.as_ref().map(|o| format!(", wrote {o}")).unwrap_or_default()
                        );
                        if let Some(e) = &r.against_reference {
                            println!(
                                "  vs f64 reference ({} interior pixels): mean abs {:.3}/255, p99.9 {:.2}/255, max {:.2}/255, coverage mismatch {} px",
                                e.pixels, e.mean_abs * 255.0, e.p999_abs * 255.0, e.max_abs * 255.0, e.coverage_mismatch
                            );
                        }
                    }
                    eprint!(
                        "{}",
                        diagnostics::render_human(&db, &diags, use_color(ColorChoice::Auto))
                    );
                }
            }
            let failed = diags.iter().any(Diagnostic::is_error)
                || reports.iter().any(|r| r.nan_pixels + r.inf_pixels > 0);
            Ok(if diags.iter().any(source::is_io_failure) {
                2
            } else {
                u8::from(failed)
            })
        }
        Command::Watch {
            program,
            scene,
            profile,
            output,
        } => run_watch(&program, scene.as_deref(), profile.as_deref(), &output),
        Command::Preview {
            program,
            scene,
            profile,
            port,
        } => run_preview(&program, scene.as_deref(), profile.as_deref(), port),
        Command::Inspect {
            program,
            line,
            in_stage,
            scene,
            profile,
            output,
            pixel,
            format,
        } => run_inspect(
            &program,
            line,
            in_stage,
            scene.as_deref(),
            profile.as_deref(),
            output.as_deref(),
            pixel,
            format,
        ),
        Command::Sweep {
            programs,
            scene,
            out,
            sizes,
            runs,
        } => {
            let mut db = SourceDb::new();
            let scene = match load_scene(&mut db, scene.as_deref(), None) {
                Ok(s) => s,
                Err(d) => {
                    eprint!(
                        "{}",
                        diagnostics::render_human(&db, &d, use_color(ColorChoice::Auto))
                    );
                    return Ok(exit_code(&d).max(1));
                }
            };
            let mut built = Vec::new();
            let mut diags = Vec::new();
            for path in &programs {
                let inputs = Inputs {
                    paths: vec![path.clone()],
                    stage: None,
                };
                let (mut p, d) = build_all(&mut db, &inputs, None);
                diags.extend(d);
                if let Some(p) = p.pop() {
                    built.push((path.display().to_string(), p));
                }
            }
            if diags.iter().any(Diagnostic::is_error) || built.is_empty() {
                eprint!(
                    "{}",
                    diagnostics::render_human(&db, &diags, use_color(ColorChoice::Auto))
                );
                return Ok(exit_code(&diags).max(1));
            }
            let refs: Vec<(String, &front::Program)> =
                built.iter().map(|(n, p)| (n.clone(), p)).collect();
            let sizes: Vec<(u32, u32)> = sizes.iter().map(|s| (s.0, s.1)).collect();
            let samples = shadecheck::sweep::sweep(
                &refs,
                &scene,
                shadecheck::sweep::TESSELLATIONS,
                &sizes,
                runs.max(1),
            )?;
            std::fs::create_dir_all(&out)
                .with_context(|| format!("cannot create {}", out.display()))?;
            shadecheck::sweep::write_csv(&samples, &out.join("sweep.csv"))?;
            let title = "Speed against error on the lecture's sphere";
            shadecheck::sweep::plot(&samples, &out.join("sweep.png"), title)?;
            shadecheck::sweep::plot(&samples, &out.join("sweep.svg"), title)?;
            let front = shadecheck::sweep::pareto_front(&samples);
            println!(
                "{:<32} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10}  pareto",
                "program", "sphere", "size", "ms", "mean FLIP", "max abs", "highlight"
            );
            for (i, s) in samples.iter().enumerate() {
                println!(
                    "{:<32} {:>9} {:>9} {:>9.2} {:>10.5} {:>10.4} {:>10.4}  {}",
                    s.program,
                    format!("{}x{}", s.slices, s.stacks),
                    format!("{}x{}", s.width, s.height),
                    s.frame_ms,
                    s.mean_flip,
                    s.max_abs,
                    s.highlight_abs,
                    if front.contains(&i) { "*" } else { "" }
                );
            }
            println!("wrote {}/sweep.csv, sweep.png, sweep.svg", out.display());
            Ok(0)
        }
        Command::Reference {
            scene,
            model,
            output,
            size,
        } => {
            let mut db = SourceDb::new();
            let scene = match load_scene(&mut db, scene.as_deref(), size) {
                Ok(s) => s,
                Err(d) => {
                    eprint!(
                        "{}",
                        diagnostics::render_human(&db, &d, use_color(ColorChoice::Auto))
                    );
                    return Ok(exit_code(&d).max(1));
                }
            };
            let start = std::time::Instant::now();
            let img = reference::render_reference(&scene, model.into())?;
            let took = start.elapsed();
            img.to_rgba8()
                .save(&output)
                .with_context(|| format!("cannot write {}", output.display()))?;
            println!(
                "reference {}x{} ({} pixels covered) in {:.1} ms, wrote {}",
                img.width,
                img.height,
                img.mask.iter().filter(|m| **m).count(),
                took.as_secs_f64() * 1e3,
                output.display()
            );
            let skipped = scene.lights.len() - scene.bound_lights().len();
            if skipped > 0 {
                println!(
                    "note: {skipped} scene light(s) beyond the first of each kind not evaluated (a program is given one light per kind)"
                );
            }
            Ok(0)
        }
        Command::Compare {
            reference,
            test,
            diff,
            tolerance,
            format,
        } => {
            let a = compare::load_rgb(&reference)?;
            let b = compare::load_rgb(&test)?;
            let opts = compare::CompareOptions {
                tolerance,
                ..Default::default()
            };
            let c = compare::compare(&a, &b, &opts)?;
            if let Some(d) = &diff {
                compare::heatmap(&c.flip_map)
                    .save(d)
                    .with_context(|| format!("cannot write {}", d.display()))?;
            }
            let m = &c.metrics;
            match format {
                Format::Json => println!("{}", serde_json::to_string_pretty(m)?),
                Format::Human => {
                    println!(
                        "mean FLIP {:.4} (p50 {:.4}, p90 {:.4}, p99 {:.4}, p99.9 {:.4}, max {:.4})",
                        m.mean_flip,
                        m.flip_percentiles.p50,
                        m.flip_percentiles.p90,
                        m.flip_percentiles.p99,
                        m.flip_percentiles.p999,
                        m.max_flip
                    );
                    println!(
                        "PSNR {}, max abs difference {}/255, {:.3}% of {} pixels over tolerance {}",
                        m.psnr_db
                            .map_or("inf dB".to_string(), |p| format!("{p:.2} dB")),
                        m.max_abs_diff,
                        m.over_tolerance_share * 100.0,
                        m.pixels,
                        m.tolerance
                    );
                    if let Some(d) = &diff {
                        println!("wrote {}", d.display());
                    }
                }
            }
            Ok(0)
        }
        Command::Lint {
            inputs,
            format,
            static_only,
            profile,
            color,
        } => run_lint(&inputs, format, static_only, profile.as_deref(), color),
        Command::Grade(args) => cli_grade::grade(args),
        Command::Merge(args) => cli_grade::merge(args),
        Command::Autograder(cmd) => cli_autograder::run(cmd),
        Command::GradeOne(args) => cli_grade::grade_one(args),
    }
}

/// `lint`: `check`'s diagnostics (binding checks against the profile included), then the lints
/// of every valid program. Exit 1 when there is an error or a lint warning.
fn run_lint(
    inputs: &Inputs,
    format: LintFormat,
    static_only: bool,
    profile: Option<&Path>,
    color: ColorChoice,
) -> Result<u8> {
    use shadecheck::lint;
    let profile = match profile {
        Some(p) => Profile::load(p)?,
        None => Profile::default(),
    };
    let mut db = SourceDb::new();
    let mut bindings = |p: &front::Program| layout::binding_checks(p, Provider::Profile(&profile));
    let (programs, diags) = build_all(&mut db, inputs, Some(&mut bindings));
    let opts = lint::LintOptions { static_only };
    let mut findings: Vec<lint::Finding> = Vec::new();
    for p in &programs {
        let (f, probes) = lint::lint_with_probes(&db, p, &profile, &opts);
        findings.extend(f);
        if let Some(why) = probes.and_then(|r| r.skipped) {
            eprintln!(
                "note: {}: render probes skipped ({why}); static evidence only",
                p.name
            );
        }
    }
    match format {
        LintFormat::Human => {
            print!(
                "{}",
                lint::sarif::to_human(&db, &diags, &findings, use_color(color))
            );
            let lints = findings
                .iter()
                .filter(|f| lint::is_lint_finding(&f.diagnostic))
                .count();
            let errors = diags.iter().filter(|d| d.is_error()).count();
            if errors + lints > 0 {
                eprintln!("{errors} error(s), {lints} lint warning(s)");
            }
        }
        LintFormat::Json => println!(
            "{}",
            serde_json::to_string_pretty(&lint::sarif::to_json(&db, &diags, &findings))?
        ),
        LintFormat::Sarif => println!(
            "{}",
            serde_json::to_string_pretty(&lint::sarif::to_sarif(&db, &diags, &findings))?
        ),
    }
    let code = exit_code(&diags);
    if code == 0
        && findings
            .iter()
            .any(|f| lint::is_lint_finding(&f.diagnostic))
    {
        return Ok(1);
    }
    Ok(code)
}

fn load_profile(p: Option<&Path>) -> Result<Profile> {
    Ok(match p {
        Some(p) => Profile::load(p)?,
        None => Profile::default(),
    })
}

/// One build of the watch loop, as the terminal shows it.
fn print_build(s: &shadecheck::live::Session, output: &Path, wrote: Option<&str>) {
    let b = s.build();
    let tty = std::io::stdout().is_terminal();
    if tty {
        // Clear the screen and go home, as cargo-watch and bacon do.
        print!("\x1b[2J\x1b[H");
    } else {
        println!("----");
    }
    print!("{}", b.text);
    let t = &b.timings;
    println!(
        "load {:.1} ms, check {:.1} ms, lint {:.1} ms, render {:.1} ms",
        t.load_ms, t.check_ms, t.lint_ms, t.render_ms
    );
    match (b.ok, wrote, &b.render_error) {
        (true, Some(w), None) => println!("ok: {} warning(s); wrote {w}", b.warnings),
        (true, _, Some(e)) => println!("render failed: {e}"),
        (true, None, None) => println!("ok: {} warning(s)", b.warnings),
        (false, _, _) => println!(
            "{} error(s): {} keeps the last good image",
            b.errors,
            output.display()
        ),
    }
    let _ = std::io::stdout().flush();
}

fn write_preview(s: &shadecheck::live::Session, output: &Path) -> Result<Option<String>> {
    let b = s.build();
    match (b.ok, s.image()) {
        (true, Some(png)) if b.render_error.is_none() => {
            let tmp = output.with_extension("png.tmp");
            std::fs::write(&tmp, png).with_context(|| format!("cannot write {}", tmp.display()))?;
            std::fs::rename(&tmp, output)
                .with_context(|| format!("cannot write {}", output.display()))?;
            Ok(Some(output.display().to_string()))
        }
        _ => Ok(None),
    }
}

fn run_watch(
    program: &Path,
    scene: Option<&Path>,
    profile: Option<&Path>,
    output: &Path,
) -> Result<u8> {
    use shadecheck::live::{watch::Watcher, Session};
    let mut session = Session::open(program, scene, load_profile(profile)?)?;
    let watcher = Watcher::new(program)?;
    let wrote = write_preview(&session, output)?;
    print_build(&session, output, wrote.as_deref());
    while let Some(changed) = watcher.wait(None) {
        if changed.is_empty() {
            continue;
        }
        session.rebuild();
        let wrote = write_preview(&session, output)?;
        print_build(&session, output, wrote.as_deref());
    }
    Ok(0)
}

fn run_preview(
    program: &Path,
    scene: Option<&Path>,
    profile: Option<&Path>,
    port: u16,
) -> Result<u8> {
    use shadecheck::live::{server::Server, Session};
    let session = Session::open(program, scene, load_profile(profile)?)?;
    let server = Server::bind(session, program, port)?;
    println!(
        "preview of {} at http://{}/ (127.0.0.1 only; Ctrl-C to stop)",
        program.display(),
        server.addr()
    );
    let _ = std::io::stdout().flush();
    server.run(|s| {
        let b = s.build();
        eprintln!(
            "rebuilt: {} error(s), {} warning(s), render {:.1} ms",
            b.errors, b.warnings, b.timings.render_ms
        );
    })?;
    Ok(0)
}

#[allow(clippy::too_many_arguments)]
fn run_inspect(
    program: &Path,
    line: Option<usize>,
    stage: Stage,
    scene: Option<&Path>,
    profile: Option<&Path>,
    output: Option<&Path>,
    pixel: Option<Size>,
    format: Format,
) -> Result<u8> {
    use shadecheck::inspect;
    let profile = load_profile(profile)?;
    let mut db = SourceDb::new();
    let inputs = Inputs {
        paths: vec![program.to_path_buf()],
        stage: None,
    };
    let (programs, diags) = build_all(&mut db, &inputs, None);
    if diags.iter().any(Diagnostic::is_error) || programs.is_empty() {
        eprint!(
            "{}",
            diagnostics::render_human(&db, &diags, use_color(ColorChoice::Auto))
        );
        return Ok(exit_code(&diags).max(1));
    }
    let p = &programs[0];
    let scene = match load_scene(&mut db, scene, None) {
        Ok(s) => s,
        Err(d) => {
            eprint!(
                "{}",
                diagnostics::render_human(&db, &d, use_color(ColorChoice::Auto))
            );
            return Ok(exit_code(&d).max(1));
        }
    };
    if let Some(Size(x, y)) = pixel {
        let model = shadecheck::sweep::model_of(&p.name);
        let r = inspect::pixel::pixel_report(&db, p, &scene, &profile, model, x, y)?;
        match format {
            Format::Json => println!("{}", serde_json::to_string_pretty(&r)?),
            Format::Human => {
                println!(
                    "pixel ({x}, {y}){}",
                    if r.reference.is_some() {
                        ""
                    } else {
                        ": not on the object"
                    }
                );
                for v in &r.shader {
                    println!(
                        "  {:<10} line {:>3} {:<10} shader {:?}  reference {:?} ({}), difference {:.2e}",
                        v.class.label(),
                        v.site.line,
                        v.site.name.clone().unwrap_or_else(|| format!("{}()", v.site.function)),
                        v.value,
                        v.reference.clone().unwrap_or_default(),
                        v.reference_what.clone().unwrap_or_default(),
                        v.error.unwrap_or(f64::NAN)
                    );
                }
            }
        }
        return Ok(0);
    }
    let Some(line) = line else {
        for s in inspect::sites(&db, p) {
            println!(
                "{:<8} line {:>3}: {} in {} ({} component(s))",
                s.stage,
                s.line,
                s.name.clone().unwrap_or_else(|| "a return".into()),
                s.function,
                s.components
            );
        }
        return Ok(0);
    };
    let ins = match inspect::rewrite(&db, p, stage, line) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("error[inspect]: {e}");
            return Ok(1);
        }
    };
    let bound = match render::bind::bind_inferred(&ins.program, &scene, &profile) {
        Ok(b) => b,
        Err(d) => {
            eprint!(
                "{}",
                diagnostics::render_human(&db, &d, use_color(ColorChoice::Auto))
            );
            return Ok(1);
        }
    };
    let frame = Renderer::shared()?.render(&bound, &scene)?;
    let v = inspect::pixel::visualize(&frame, ins.site.components, inspect::pixel::BACKGROUND);
    if let Some(out) = output {
        v.image
            .save(out)
            .with_context(|| format!("cannot write {}", out.display()))?;
    }
    match format {
        Format::Json => println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "site": ins.site, "min": v.min, "max": v.max, "mapping": v.mapping,
                "output": output.map(|o| o.display().to_string()),
            }))?
        ),
        Format::Human => println!(
            "{} line {} ({} in {}): min {:?}, max {:?}; {}{}",
            ins.site.stage,
            ins.site.line,
            ins.site.name.clone().unwrap_or_else(|| "a return".into()),
            ins.site.function,
            v.min,
            v.max,
            v.mapping,
            output.map_or(String::new(), |o| format!("; wrote {}", o.display()))
        ),
    }
    Ok(0)
}

/// Loads the `--host` manifest, if any; its errors point into the TOML file.
fn load_manifest(
    db: &mut SourceDb,
    path: Option<&Path>,
) -> Result<Option<Manifest>, Vec<Diagnostic>> {
    match path {
        None => Ok(None),
        Some(p) => Manifest::load(db, p).map(Some).map_err(|d| vec![d]),
    }
}

/// Loads a scene (or the default), reporting errors at their line in the TOML file.
fn load_scene(
    db: &mut SourceDb,
    path: Option<&Path>,
    size: Option<Size>,
) -> Result<Scene, Vec<Diagnostic>> {
    let mut scene = match path {
        None => Scene::default(),
        Some(p) => match Scene::load(p) {
            Ok(s) => s,
            Err(e) if e.is_missing_file() => {
                // A file that cannot be read is an I/O error (exit 2), like a missing shader.
                return Err(vec![Diagnostic::error("io", e.to_string()).at_path(p)]);
            }
            Err(e) => {
                let text = std::fs::read_to_string(p).unwrap_or_default();
                let id = db.add(p, text);
                let d = Diagnostic::error("scene", e.to_string());
                let d = match e.span() {
                    Some(r) => d.with_span(diagnostics::Span::new(id, r), ""),
                    None => d.in_file(id),
                };
                return Err(vec![d]);
            }
        },
    };
    if let Some(Size(w, h)) = size {
        scene.render.width = w;
        scene.render.height = h;
    }
    Ok(scene)
}

#[derive(serde::Serialize)]
struct RenderReport {
    program: String,
    adapter: render::AdapterInfo,
    width: u32,
    height: u32,
    covered_pixels: usize,
    nan_pixels: usize,
    inf_pixels: usize,
    draw_ms: f64,
    output: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    against_reference: Option<shadecheck::reference::ErrorStats>,
}

fn write_outputs(outputs: &[transpile::Output], output: Option<&Path>) -> Result<()> {
    match output {
        None => {
            let mut stdout = std::io::stdout().lock();
            for o in outputs {
                match &o.content {
                    transpile::Content::Text(t) => {
                        if outputs.len() > 1 {
                            writeln!(stdout, "// ---- {} ----", o.file_name)?;
                        }
                        write!(stdout, "{t}")?;
                    }
                    transpile::Content::Binary(_) => {
                        anyhow::bail!(
                            "SPIR-V is binary: pass -o FILE (or -o DIR for several stages)"
                        )
                    }
                }
            }
        }
        Some(path) if outputs.len() == 1 && !path.is_dir() => {
            std::fs::write(path, outputs[0].bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        Some(dir) => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            for o in outputs {
                let p = dir.join(&o.file_name);
                std::fs::write(&p, o.bytes())
                    .with_context(|| format!("cannot write {}", p.display()))?;
                eprintln!("wrote {}", p.display());
            }
        }
    }
    Ok(())
}
