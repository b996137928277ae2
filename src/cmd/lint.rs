//! `lint`: `check`'s diagnostics (binding checks against the profile included), then the lints
//! of every valid program. Exit 1 when there is an error or a lint warning.

use std::path::PathBuf;

use anyhow::Result;
use clap::ValueEnum;

use shadecheck::diagnostics::SourceDb;
use shadecheck::layout::Provider;
use shadecheck::lint;

use super::{build_all, load_profile, Inputs};
use crate::output::{self, Output};

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
enum LintFormat {
    Human,
    Json,
    /// SARIF 2.1.0 (GitHub code scanning).
    Sarif,
}

impl From<LintFormat> for output::Format {
    fn from(f: LintFormat) -> output::Format {
        match f {
            LintFormat::Human => output::Format::Human,
            LintFormat::Json => output::Format::Json,
            LintFormat::Sarif => output::Format::Sarif,
        }
    }
}

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    inputs: Inputs,
    #[arg(long, value_enum, default_value = "human")]
    format: LintFormat,
    /// Static evidence only: no render probes.
    #[arg(long = "static")]
    static_only: bool,
    /// Binding profile (TOML): which uniform is which scene quantity (and so which space).
    #[arg(long)]
    profile: Option<PathBuf>,
}

pub fn run(args: Args, out: Output) -> Result<u8> {
    let out = out.with_format(args.format);
    let profile = load_profile(args.profile.as_deref())?;
    let mut db = SourceDb::new();
    let mut bindings = Provider::Profile(&profile);
    let (programs, diags) = build_all(&mut db, &args.inputs, Some(&mut bindings));
    let opts = lint::LintOptions {
        static_only: args.static_only,
    };
    let mut findings: Vec<lint::Finding> = Vec::new();
    for p in &programs {
        let (f, probes) = lint::lint_with_probes(&db, p, &profile, &opts);
        findings.extend(f);
        if let Some(why) = probes.and_then(|r| r.skipped) {
            eprintln!(
                "note: {}: render probes skipped ({why}); static evidence only",
                p.name
            );
        }
    }
    let lints = findings
        .iter()
        .filter(|f| lint::is_lint_finding(&f.diagnostic))
        .count();
    match out.format() {
        output::Format::Human => {
            print!(
                "{}",
                lint::sarif::to_human(&db, &diags, &findings, out.stdout_color())
            );
            let errors = diags.iter().filter(|d| d.is_error()).count();
            if errors + lints > 0 {
                eprintln!("{errors} error(s), {lints} lint warning(s)");
            }
        }
        output::Format::Json => out.json(&lint::sarif::to_json(&db, &diags, &findings))?,
        output::Format::Sarif => out.json(&lint::sarif::to_sarif(&db, &diags, &findings))?,
    }
    let code = Output::exit_code(&diags);
    Ok(if code == 0 && lints > 0 { 1 } else { code })
}
