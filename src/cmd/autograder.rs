//! `autograder`: `autograder init` writes a Gradescope autograder bundle (a folder and its zip)
//! over `shadecheck::autograder`, after checking that the reference, the scenes, the profile and
//! the config grade (the same setup `grade` runs, into a temporary folder).
//!
//! Exit codes: 0 the bundle was written, 2 a usage or I/O error or a reference that cannot be
//! graded against.

use std::path::PathBuf;

use anyhow::{Context, Result};

use shadecheck::autograder::{self, Bundle, Settings};
use shadecheck::grade::batch::{self, SetupError, SetupOptions};
use shadecheck::grade::{gradescope, Config, OutDir};

use super::Size;
use crate::output::Output;

#[derive(clap::Subcommand)]
#[command(defer = true)]
pub enum AutograderCommand {
    /// Write a Gradescope autograder bundle: DIR (setup.sh, run_autograder, the binary, the
    /// reference, scenes, profile) and its zip, to upload as the assignment's autograder.
    Init(InitArgs),
}

#[derive(clap::Args)]
pub struct InitArgs {
    /// A new (or empty) folder for the bundle's files.
    dir: PathBuf,
    /// The reference: a program folder or a folder of `<scene>.png` images (as `grade`).
    #[arg(long)]
    reference: PathBuf,
    /// Folder of scene files (TOML); the shipped set when absent.
    #[arg(long)]
    scenes: Option<PathBuf>,
    /// Binding profile (TOML) for the reference and the submissions (`grade --profile`).
    #[arg(long)]
    profile: Option<PathBuf>,
    /// Thresholds and lint penalties (`grade --config`).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// The shadecheck binary to ship (Linux x86-64); default: this one.
    #[arg(long, value_name = "PATH")]
    binary: Option<PathBuf>,
    /// Where the zip goes; default: DIR with `.zip` added.
    #[arg(long, value_name = "FILE.zip")]
    zip: Option<PathBuf>,
    /// Time limit per submission, seconds (`grade --timeout`).
    #[arg(long, default_value_t = shadecheck::grade::DEFAULT_TIMEOUT_S)]
    timeout: f64,
    /// Override every scene's framebuffer size (`grade --size`).
    #[arg(long)]
    size: Option<Size>,
    /// Bind submissions by their own inferred roles (`grade --bind roles`).
    #[arg(long)]
    bind_roles: bool,
    /// Gradescope's visibility of the results (`grade --gradescope-visibility`).
    #[arg(long, value_name = "WHEN", value_parser = clap::builder::PossibleValuesParser::new(gradescope::VISIBILITIES))]
    visibility: Option<String>,
}

pub fn run(cmd: AutograderCommand, out: Output) -> Result<u8> {
    match cmd {
        AutograderCommand::Init(args) => init(args, out),
    }
}

fn init(args: InitArgs, out: Output) -> Result<u8> {
    let binary = match &args.binary {
        // `shadecheck` hands grading to `shadecheck-wgpu` beside it: ship that one, the whole
        // command line in one file.
        Some(b) => {
            let whole = super::start::wgpu_beside(b);
            if whole.is_file() {
                whole
            } else {
                b.clone()
            }
        }
        None => std::env::current_exe().context("cannot find the shadecheck binary")?,
    };
    let profile = args
        .profile
        .as_deref()
        .map(super::grade::read_profile)
        .transpose()?;
    let config = match &args.config {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    // What run_autograder will do, done once now: the reference builds and renders every scene.
    let check_dir = std::env::temp_dir().join(format!(
        "shadecheck-autograder-check-{}",
        std::process::id()
    ));
    let opts = SetupOptions {
        scenes: args.scenes.clone(),
        size: args.size.map(|Size(w, h)| [w, h]),
        config,
        timeout_s: args.timeout,
        error_budget: None,
        bind: if args.bind_roles {
            shadecheck::roles::Binding::Roles
        } else {
            shadecheck::roles::Binding::Names
        },
        profile,
    };
    let setup = batch::setup(&args.reference, &opts, &OutDir::new(&check_dir));
    let _ = std::fs::remove_dir_all(&check_dir);
    let job = match setup {
        Ok((job, _)) => job,
        Err(SetupError::Reference(db, diags)) => {
            out.diagnostics_to_stderr(&db, &diags);
            eprintln!(
                "error: the reference {} cannot be graded against",
                args.reference.display()
            );
            return Ok(2);
        }
        Err(SetupError::Grade(e)) => return Err(e.into()),
    };
    let bundle = Bundle {
        reference: args.reference.clone(),
        scenes: args.scenes.clone(),
        profile: args.profile.clone(),
        config: args.config.clone(),
        binary,
        settings: Settings {
            timeout_s: args.timeout,
            size: args.size.map(|Size(w, h)| [w, h]),
            bind_roles: args.bind_roles,
            visibility: args.visibility.clone(),
        },
    };
    // Gradescope runs Linux x86-64 executables only.
    let mut head = [0u8; 64];
    let n = std::fs::File::open(&bundle.binary)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .with_context(|| format!("cannot read {}", bundle.binary.display()))?;
    if let Some(why) = autograder::not_linux_x86_64(&head[..n]) {
        anyhow::bail!(
            "{}: {why}; Gradescope runs Linux x86-64 programs: build shadecheck on Linux x86-64 (`cargo build --release`) and give it with --binary",
            bundle.binary.display()
        );
    }
    // The shipped binary must take the flags the scripts pass (an older build may not).
    let help = std::process::Command::new(&bundle.binary)
        .args(["grade", "--help"])
        .output()
        .with_context(|| format!("cannot run {}", bundle.binary.display()))?;
    let help = String::from_utf8_lossy(&help.stdout);
    let words: std::collections::HashSet<&str> = help.split_whitespace().collect();
    let missing: Vec<&str> = autograder::required_grade_flags(&bundle)
        .into_iter()
        .filter(|f| !words.contains(f))
        .collect();
    if !missing.is_empty() {
        anyhow::bail!(
            "{} is not a shadecheck whose `grade` takes {} (an older build?): rebuild it, or give --binary",
            bundle.binary.display(),
            missing.join(", ")
        );
    }
    let files = autograder::write(&args.dir, &bundle)?;
    let zip = args.zip.clone().unwrap_or_else(|| {
        let mut name = args.dir.as_os_str().to_owned();
        name.push(".zip");
        PathBuf::from(name)
    });
    autograder::zip(&args.dir, &files, &zip)?;
    for f in &files {
        println!("  {f}");
    }
    println!(
        "wrote {} ({} files; {} scene(s) graded, {} point(s) per submission) and {}",
        args.dir.display(),
        files.len(),
        job.scenes.len(),
        job.scenes.len(),
        zip.display()
    );
    for s in &job.skipped {
        eprintln!("note: scene {} skipped: {}", s.scene, s.reason);
    }
    Ok(0)
}
