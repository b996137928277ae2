//! `shadecheck`, the command line: parses arguments and runs the commands that need no renderer
//! (check, layout, reflect, roles, transpile, reference, compare) here; a command that draws
//! runs in `shadecheck-wgpu`, which this process becomes (see `cmd::start`). Exits with the
//! command's code (0 clean, 1 findings or failures, 2 usage or I/O error).

use std::process::ExitCode;

use anyhow::{Context, Result};

// Every command's arguments are parsed here, so the drawing commands' modules are compiled in
// and their code is left unused (it runs in `shadecheck-wgpu`, whose build reports dead code).
#[allow(dead_code)]
mod cmd;
mod output;

fn main() -> ExitCode {
    cmd::start::main(|cli| cmd::run_front(cli).unwrap_or_else(|_| forward()))
}

/// Runs the command line as it was given in `shadecheck-wgpu` beside this binary: on Unix the
/// process becomes it (same streams; its exit code is the command's), elsewhere it waits for it
/// and returns its exit code.
fn forward() -> Result<u8> {
    let exe = std::env::current_exe().context("cannot find the running binary")?;
    let target = cmd::start::wgpu_beside(&exe);
    if !target.is_file() {
        anyhow::bail!(
            "this command draws, and runs in {}, which is not beside this binary (expected {}): build both (`cargo build --release`) or install both",
            cmd::start::WGPU_BINARY,
            target.display()
        );
    }
    let mut args = std::env::args_os();
    let arg0 = args.next().unwrap_or_else(|| "shadecheck".into());
    let mut command = std::process::Command::new(&target);
    command.args(args);
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        // Usage lines and errors name the binary as the user typed it.
        let e = command.arg0(arg0).exec();
        Err(e).with_context(|| format!("cannot run {}", target.display()))
    }
    #[cfg(not(unix))]
    {
        let _ = arg0;
        let status = command
            .status()
            .with_context(|| format!("cannot run {}", target.display()))?;
        Ok(status.code().map_or(2, |c| c.clamp(0, 255) as u8))
    }
}
