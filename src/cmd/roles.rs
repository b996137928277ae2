//! `roles`: what each uniform means: role, where it came from and the evidence.

use std::path::PathBuf;

use anyhow::{Context, Result};

use shadecheck::diagnostics::SourceDb;
use shadecheck::roles;

use super::{build_all, load_profile, Format, Inputs};
use crate::output::{self, Output};

#[derive(clap::Args)]
pub struct Args {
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
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let out = out.with_format(args.format);
    let mut db = SourceDb::new();
    let (programs, mut diags) = build_all(&mut db, &args.inputs, None);
    let profile = load_profile(args.profile.as_deref())?;
    let mut tables = Vec::new();
    let mut emitted = String::new();
    for p in &programs {
        let r = roles::infer(p, &profile, roles::Options::ROLES);
        diags.extend(r.diagnostics.iter().cloned());
        emitted.push_str(&r.to_profile_toml());
        tables.push((p.name.clone(), r));
    }
    if let Some(path) = &args.emit_profile {
        std::fs::write(path, &emitted)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    match out.format() {
        output::Format::Json | output::Format::Sarif => {
            let programs: Vec<_> = tables
                .iter()
                .map(|(name, r)| {
                    serde_json::json!({
                        "program": name,
                        "uniforms": r.assigned,
                    })
                })
                .collect();
            out.envelope("programs", &programs, &db, &diags)?
        }
        output::Format::Human => {
            for (name, r) in &tables {
                print!("{}", roles::render_table(name, r));
            }
            out.diagnostics_to_stderr(&db, &diags);
        }
    }
    Ok(Output::exit_code(&diags))
}
