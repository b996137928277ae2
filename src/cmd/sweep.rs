//! `sweep`: speed against error over tessellations and resolutions; CSV, plots and a table.

use std::path::PathBuf;

use anyhow::{Context, Result};

use shadecheck::diagnostics::{Diagnostic, SourceDb};
use shadecheck::front;
use shadecheck::sweep;

use super::{build_all, scene_or_exit, Inputs, Size};
use crate::output::Output;

#[derive(clap::Args)]
pub struct Args {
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
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let mut db = SourceDb::new();
    let scene = match scene_or_exit(&mut db, args.scene.as_deref(), None, &out) {
        Ok(s) => s,
        Err(code) => return Ok(code),
    };
    let mut built = Vec::new();
    let mut diags = Vec::new();
    for path in &args.programs {
        let (mut p, d) = build_all(&mut db, &Inputs::one(path), None);
        diags.extend(d);
        if let Some(p) = p.pop() {
            built.push((path.display().to_string(), p));
        }
    }
    if diags.iter().any(Diagnostic::is_error) || built.is_empty() {
        out.diagnostics_to_stderr(&db, &diags);
        return Ok(Output::exit_code(&diags).max(1));
    }
    let refs: Vec<(String, &front::Program)> = built.iter().map(|(n, p)| (n.clone(), p)).collect();
    let sizes: Vec<(u32, u32)> = args.sizes.iter().map(|s| (s.0, s.1)).collect();
    let samples = sweep::sweep(
        &refs,
        &scene,
        sweep::TESSELLATIONS,
        &sizes,
        args.runs.max(1),
    )?;
    let dir = &args.out;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    sweep::write_csv(&samples, &dir.join("sweep.csv"))?;
    let title = "Speed against error on the lecture's sphere";
    sweep::plot(&samples, &dir.join("sweep.png"), title)?;
    sweep::plot(&samples, &dir.join("sweep.svg"), title)?;
    let front = sweep::pareto_front(&samples);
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
    println!("wrote {}/sweep.csv, sweep.png, sweep.svg", dir.display());
    Ok(0)
}
