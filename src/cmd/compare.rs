//! `compare`: two images, FLIP (mean, percentiles), PSNR, max abs difference, share over
//! tolerance.

use std::path::PathBuf;

use anyhow::{Context, Result};

use shadecheck::compare;

use super::Format;
use crate::output::{self, Output};

#[derive(clap::Args)]
pub struct Args {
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
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let out = out.with_format(args.format);
    let a = compare::load_rgb(&args.reference)?;
    let b = compare::load_rgb(&args.test)?;
    let opts = compare::CompareOptions {
        tolerance: args.tolerance,
        ..Default::default()
    };
    let c = compare::compare(&a, &b, &opts)?;
    if let Some(d) = &args.diff {
        compare::heatmap(&c.flip_map)
            .save(d)
            .with_context(|| format!("cannot write {}", d.display()))?;
    }
    let m = &c.metrics;
    match out.format() {
        output::Format::Json | output::Format::Sarif => out.json(m)?,
        output::Format::Human => {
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
            if let Some(d) = &args.diff {
                println!("wrote {}", d.display());
            }
        }
    }
    Ok(0)
}
