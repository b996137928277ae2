//! `reference`: the exact f64 reference image (ray-sphere, per pixel) of a scene.

use std::path::PathBuf;

use anyhow::{Context, Result};

use shadecheck::diagnostics::SourceDb;
use shadecheck::reference;

use super::{scene_or_exit, ModelArg, Size};
use crate::output::Output;

#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    scene: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "phong")]
    model: ModelArg,
    #[arg(short, long)]
    output: PathBuf,
    #[arg(long)]
    size: Option<Size>,
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let mut db = SourceDb::new();
    let scene = match scene_or_exit(&mut db, args.scene.as_deref(), args.size, &out) {
        Ok(s) => s,
        Err(code) => return Ok(code),
    };
    let output = &args.output;
    let start = std::time::Instant::now();
    let img = reference::render_reference(&scene, args.model.into())?;
    let took = start.elapsed();
    img.to_rgba8()
        .save(output)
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
