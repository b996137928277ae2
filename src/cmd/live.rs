//! `watch` and `preview`: the live loop over `shadecheck::live`, in a terminal or a web page.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use shadecheck::live::{server::Server, watch::Watcher, Session};

use super::load_profile;

#[derive(clap::Args)]
pub struct WatchArgs {
    /// The program: a folder (its shader files) or a .wgsl file.
    program: PathBuf,
    #[arg(long)]
    scene: Option<PathBuf>,
    #[arg(long)]
    profile: Option<PathBuf>,
    /// Where the preview PNG goes (the last good render).
    #[arg(short, long, default_value = "preview.png")]
    output: PathBuf,
}

#[derive(clap::Args)]
pub struct PreviewArgs {
    /// The program: a folder (its shader files) or a .wgsl file.
    program: PathBuf,
    #[arg(long)]
    scene: Option<PathBuf>,
    #[arg(long)]
    profile: Option<PathBuf>,
    /// Port on 127.0.0.1 (0: any free port; the URL is printed).
    #[arg(long, default_value_t = 8330)]
    port: u16,
}

/// One build of the watch loop, as the terminal shows it.
fn print_build(s: &Session, output: &Path, wrote: Option<&str>) {
    let b = s.build();
    let tty = std::io::stdout().is_terminal();
    if tty {
        // Clear the screen and go home, as cargo-watch and bacon do.
        print!("\x1b[2J\x1b[H");
    } else {
        println!("----");
    }
    print!("{}", b.text);
    let t = &b.timings;
    println!(
        "load {:.1} ms, check {:.1} ms, lint {:.1} ms, render {:.1} ms",
        t.load_ms, t.check_ms, t.lint_ms, t.render_ms
    );
    match (b.ok, wrote, &b.render_error) {
        (true, Some(w), None) => println!("ok: {} warning(s); wrote {w}", b.warnings),
        (true, _, Some(e)) => println!("render failed: {e}"),
        (true, None, None) => println!("ok: {} warning(s)", b.warnings),
        (false, _, _) => println!(
            "{} error(s): {} keeps the last good image",
            b.errors,
            output.display()
        ),
    }
    let _ = std::io::stdout().flush();
}

fn write_preview(s: &Session, output: &Path) -> Result<Option<String>> {
    let b = s.build();
    match (b.ok, s.image()) {
        (true, Some(png)) if b.render_error.is_none() => {
            let tmp = output.with_extension("png.tmp");
            std::fs::write(&tmp, png).with_context(|| format!("cannot write {}", tmp.display()))?;
            std::fs::rename(&tmp, output)
                .with_context(|| format!("cannot write {}", output.display()))?;
            Ok(Some(output.display().to_string()))
        }
        _ => Ok(None),
    }
}

pub fn watch(args: WatchArgs) -> Result<u8> {
    let (program, output) = (&args.program, &args.output);
    let mut session = Session::open(
        program,
        args.scene.as_deref(),
        load_profile(args.profile.as_deref())?,
    )?;
    let watcher = Watcher::new(program)?;
    let wrote = write_preview(&session, output)?;
    print_build(&session, output, wrote.as_deref());
    while let Some(changed) = watcher.wait(None) {
        if changed.is_empty() {
            continue;
        }
        session.rebuild();
        let wrote = write_preview(&session, output)?;
        print_build(&session, output, wrote.as_deref());
    }
    Ok(0)
}

pub fn preview(args: PreviewArgs) -> Result<u8> {
    let program = &args.program;
    let session = Session::open(
        program,
        args.scene.as_deref(),
        load_profile(args.profile.as_deref())?,
    )?;
    let server = Server::bind(session, program, args.port)?;
    println!(
        "preview of {} at http://{}/ (127.0.0.1 only; Ctrl-C to stop)",
        program.display(),
        server.addr()
    );
    let _ = std::io::stdout().flush();
    server.run(|s| {
        let b = s.build();
        eprintln!(
            "rebuilt: {} error(s), {} warning(s), render {:.1} ms",
            b.errors, b.warnings, b.timings.render_ms
        );
    })?;
    Ok(0)
}
