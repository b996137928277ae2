//! `transpile`: translate programs to WGSL, GLSL or SPIR-V.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::ValueEnum;

use shadecheck::diagnostics::{Diagnostic, SourceDb};
use shadecheck::transpile;

use super::{build_all, Inputs};
use crate::output::Output;

#[derive(Clone, Copy, ValueEnum)]
enum To {
    Wgsl,
    Glsl,
    Spv,
}

#[derive(clap::Args)]
pub struct Args {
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
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let mut db = SourceDb::new();
    let (programs, mut diags) = build_all(&mut db, &args.inputs, None);
    let target = match args.to {
        To::Wgsl => transpile::Target::Wgsl,
        To::Glsl => transpile::Target::Glsl(args.glsl_version),
        To::Spv => transpile::Target::SpirV {
            flip_y: args.flip_y,
        },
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
        out.diagnostics_to_stderr(&db, &diags);
    }
    if diags.iter().any(Diagnostic::is_error) {
        return Ok(Output::exit_code(&diags));
    }
    write_outputs(&outputs, args.output.as_deref())?;
    Ok(0)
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
