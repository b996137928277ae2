//! The `shadecheck` command line: parses arguments, calls the library, prints, picks the exit
//! code (0 clean, 1 findings or failures, 2 usage or I/O error).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

use shadecheck::diagnostics::{self, Diagnostic, SourceDb};
use shadecheck::source::{self, LoadOptions, Stage};
use shadecheck::{check, front, reflect, transpile};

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

#[derive(Subcommand)]
enum Command {
    /// Parse, validate and link-check programs.
    Check {
        #[command(flatten)]
        inputs: Inputs,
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
}

fn main() -> ExitCode {
    // Panics inside naga are caught and reported as diagnostics; keep the default hook's noise off
    // unless asked for.
    if std::env::var_os("SHADECHECK_BACKTRACE").is_none() {
        std::panic::set_hook(Box::new(|_| {}));
    }
    let cli = Cli::parse();
    match std::panic::catch_unwind(|| run(cli)) {
        Ok(Ok(code)) => ExitCode::from(code),
        Ok(Err(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_default();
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

/// Loads and builds every program; returns the valid ones and all diagnostics.
fn build_all(db: &mut SourceDb, inputs: &Inputs) -> (Vec<front::Program>, Vec<Diagnostic>) {
    let opts = LoadOptions {
        stage: inputs.stage,
    };
    let (programs, mut diags) = source::load_programs(db, &inputs.paths, &opts);
    let mut built = Vec::new();
    for p in &programs {
        let (program, d) = front::build(db, p);
        diags.extend(d);
        if let Some(program) = program {
            diags.extend(check::link(&program));
            built.push(program);
        }
    }
    (built, diags)
}

fn run(cli: Cli) -> Result<u8> {
    match cli.command {
        Command::Check {
            inputs,
            format,
            color,
        } => {
            let mut db = SourceDb::new();
            let (_, diags) = build_all(&mut db, &inputs);
            print_diags(&db, &diags, format, use_color(color));
            Ok(exit_code(&diags))
        }
        Command::Reflect { inputs, format } => {
            let mut db = SourceDb::new();
            let (programs, diags) = build_all(&mut db, &inputs);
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
        Command::Transpile {
            inputs,
            to,
            glsl_version,
            flip_y,
            output,
        } => {
            let mut db = SourceDb::new();
            let (programs, mut diags) = build_all(&mut db, &inputs);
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
    }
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
