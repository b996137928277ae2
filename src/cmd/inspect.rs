//! `inspect`: render the value one line of a stage assigns, over the object (and its range), or
//! the program's quantities at one pixel beside the exact reference's.

use std::path::PathBuf;

use anyhow::{Context, Result};

use shadecheck::diagnostics::{Diagnostic, SourceDb};
use shadecheck::inspect;
use shadecheck::render::{self, Renderer};
use shadecheck::source::Stage;

use super::{build_all, load_profile, scene_or_exit, Format, Inputs, Size};
use crate::output::{self, Output};

#[derive(clap::Args)]
pub struct Args {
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
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let out = out.with_format(args.format);
    let profile = load_profile(args.profile.as_deref())?;
    let mut db = SourceDb::new();
    let (programs, diags) = build_all(&mut db, &Inputs::one(&args.program), None);
    if diags.iter().any(Diagnostic::is_error) || programs.is_empty() {
        out.diagnostics_to_stderr(&db, &diags);
        return Ok(Output::exit_code(&diags).max(1));
    }
    let p = &programs[0];
    let scene = match scene_or_exit(&mut db, args.scene.as_deref(), None, &out) {
        Ok(s) => s,
        Err(code) => return Ok(code),
    };
    if let Some(Size(x, y)) = args.pixel {
        let model = shadecheck::reference::Model::of_program(&p.name);
        let r = inspect::pixel::pixel_report(&db, p, &scene, &profile, model, x, y)?;
        match out.format() {
            output::Format::Json | output::Format::Sarif => out.json(&r)?,
            output::Format::Human => {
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
    let Some(line) = args.line else {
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
    let ins = match inspect::rewrite(&db, p, args.in_stage, line) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("error[inspect]: {e}");
            return Ok(1);
        }
    };
    let bound = match render::bind::bind_inferred(&ins.program, &scene, &profile) {
        Ok(b) => b,
        Err(d) => {
            out.diagnostics_to_stderr(&db, &d);
            return Ok(1);
        }
    };
    let frame = Renderer::shared()?.render(&bound, &scene)?;
    let v = inspect::pixel::visualize(&frame, ins.site.components, inspect::pixel::BACKGROUND);
    let output = args.output.as_deref();
    if let Some(o) = output {
        v.image
            .save(o)
            .with_context(|| format!("cannot write {}", o.display()))?;
    }
    match out.format() {
        output::Format::Json | output::Format::Sarif => out.json(&serde_json::json!({
            "site": ins.site, "min": v.min, "max": v.max, "mapping": v.mapping,
            "output": output.map(|o| o.display().to_string()),
        }))?,
        output::Format::Human => println!(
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
