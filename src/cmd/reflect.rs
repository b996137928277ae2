//! `reflect`: uniforms (with offsets), vertex inputs, varyings and fragment outputs.

use anyhow::Result;

use shadecheck::diagnostics::SourceDb;
use shadecheck::reflect;

use super::{build_all, Format, Inputs};
use crate::output::{self, Output};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    inputs: Inputs,
    #[arg(long, value_enum, default_value = "human")]
    format: Format,
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let out = out.with_format(args.format);
    let mut db = SourceDb::new();
    let (programs, diags) = build_all(&mut db, &args.inputs, None);
    let reflections: Vec<_> = programs.iter().map(reflect::reflect).collect();
    match out.format() {
        output::Format::Json | output::Format::Sarif => {
            out.envelope("programs", &reflections, &db, &diags)?
        }
        output::Format::Human => {
            for r in &reflections {
                print!("{}", reflect::render_human(r));
            }
            out.diagnostics_to_stderr(&db, &diags);
        }
    }
    Ok(Output::exit_code(&diags))
}
