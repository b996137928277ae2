//! `layout`: uniform and storage blocks against the Rust structs that fill them, and the
//! bindings.

use std::path::PathBuf;

use anyhow::Result;

use shadecheck::diagnostics::SourceDb;
use shadecheck::front;
use shadecheck::layout::{self, MapEntry, Provider};
use shadecheck::render::Profile;

use super::{build_all, load_manifest, Format, Inputs};
use crate::output::{self, Output};

#[derive(clap::Args)]
pub struct Args {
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
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let Args {
        inputs,
        rust,
        map,
        host,
        format,
    } = args;
    let out = out.with_format(format);
    let mut db = SourceDb::new();
    let manifest = match load_manifest(&mut db, host.as_deref()) {
        Ok(m) => m,
        Err(d) => {
            out.diagnostics(&db, &d);
            return Ok(2);
        }
    };
    let mut rust_files = Vec::new();
    for r in &rust {
        match layout::rust::add_crate(&mut db, r) {
            Ok(ids) => rust_files.extend(ids),
            Err(layout::rust::RustFileError::TooDeep(d)) => {
                out.diagnostics(&db, &[d]);
                return Ok(2);
            }
            Err(e) => return Err(e.into()),
        }
    }
    // Types the named files `use` from elsewhere in their crate resolve too.
    let used = layout::rust::add_used(&mut db, &rust_files);
    let structs = match layout::rust::read_crate(&db, &rust_files, &used) {
        Ok(s) => s,
        Err(d) => {
            out.diagnostics(&db, &[d]);
            return Ok(1);
        }
    };
    // Structs a macro generates from the shader match it by construction.
    let generated = layout::rust::generated_types(&db, &rust_files);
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
                match generated.first() {
                    None => diags.extend(layout::unpaired(p, &structs, &report)),
                    Some(sp) if report.pairs.is_empty() => diags.push(
                        shadecheck::diagnostics::Diagnostic::note(
                            "layout-generated",
                            "the host's structs are generated from the shader (`shader!`), so they match its blocks by construction: nothing to compare",
                        )
                        .with_span(sp.clone(), "generates the host structs"),
                    ),
                    Some(_) => {}
                }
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
    match out.format() {
        output::Format::Json | output::Format::Sarif => {
            let programs: Vec<_> = pairs
                .iter()
                .map(|(name, p)| serde_json::json!({"program": name, "pairs": p}))
                .collect();
            out.envelope("programs", &programs, &db, &diags)?
        }
        output::Format::Human => {
            for (name, ps) in &pairs {
                if ps.is_empty() {
                    let files: Vec<String> = rust.iter().map(|r| r.display().to_string()).collect();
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
            out.diagnostics(&db, &diags);
        }
    }
    // A `--map` naming nothing is a usage error (exit 2), by its diagnostic's class.
    Ok(Output::exit_code(&diags))
}
