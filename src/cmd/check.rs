//! `check`: parse, validate and link-check programs, and check their bindings.

use std::path::PathBuf;

use anyhow::Result;

use shadecheck::diagnostics::SourceDb;
use shadecheck::layout::Provider;
use shadecheck::render::Profile;

use super::{build_all, load_manifest, Format, Inputs};
use crate::output::Output;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    inputs: Inputs,
    /// Host manifest (TOML): the uniforms the host sets. Without it, uniforms are checked
    /// against the renderer's binding profile (as warnings).
    #[arg(long, value_name = "FILE")]
    host: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "human")]
    format: Format,
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let out = out.with_format(args.format);
    let mut db = SourceDb::new();
    let manifest = match load_manifest(&mut db, args.host.as_deref()) {
        Ok(m) => m,
        Err(d) => {
            out.diagnostics(&db, &d);
            return Ok(2);
        }
    };
    let profile = Profile::default();
    let mut provider = match &manifest {
        Some(m) => Provider::Manifest(m),
        None => Provider::Profile(&profile),
    };
    let (programs, diags) = build_all(&mut db, &args.inputs, Some(&mut provider));
    out.diagnostics(&db, &diags);
    // The process ends after this and its memory goes with it: the sources and the programs'
    // modules are not freed one allocation at a time (as compilers leave theirs, clang's
    // -disable-free).
    std::mem::forget((db, programs));
    Ok(Output::exit_code(&diags))
}
