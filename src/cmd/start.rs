//! How both binaries run a command: the panic hook, the stack for deep inputs, and the exit code;
//! and where `shadecheck` finds `shadecheck-wgpu`, to which it hands a command that draws.
//!
//! Two binaries because starting one costs: `shadecheck` links no wgpu (so it can be linked
//! statically, with no dynamic loader at start) and runs every command that does not draw
//! (check, layout, reflect, roles, transpile, reference, compare); the commands that draw (render,
//! lint, inspect, watch, preview, sweep, grade and its kin) need the Vulkan or GL driver, which
//! only a dynamically linked program can load, and run in `shadecheck-wgpu`, the whole command
//! line in one binary. `shadecheck` replaces itself with `shadecheck-wgpu` from its own folder
//! (same arguments, same streams, its exit code: see src/main.rs), so which binary runs is
//! invisible to the user.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::Parser;

use super::Cli;
use crate::output;

/// The binary that runs the commands that draw, beside `shadecheck`.
pub const WGPU_BINARY: &str = "shadecheck-wgpu";

/// Parses the arguments and runs `run` on them, on a stack that fits the depth guard's limits;
/// maps its outcome to the exit code (an error or a panic: 2).
pub fn main(run: fn(Cli) -> Result<u8>) -> ExitCode {
    // The Vulkan loader prints an error line when XDG_RUNTIME_DIR is unset (CI, containers).
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    // Panics the library catches (naga's) stay quiet; any other is said where it happened.
    output::install_panic_hook();
    // Test hook: a panic in a thread of its own, as one in the preview server's threads would be.
    if let Some(m) = std::env::var_os("SHADECHECK_TEST_THREAD_PANIC") {
        let m = m.to_string_lossy().into_owned();
        let t = std::thread::Builder::new().name("test-panic".into());
        let _ = t.spawn(move || panic!("{m}")).map(|h| h.join());
    }
    // The pipeline runs on a stack sized for the depth guard's limits (naga's parsers and back
    // ends recurse once per nesting level; the main thread has 8 MiB), switched to on this
    // thread: a thread of its own cost `check` a millisecond more, most of it waiting for the
    // new thread to be scheduled (scripts/bench-front.sh).
    let outcome = stacker::grow(shadecheck::source::guard::STACK_BYTES, || {
        std::panic::catch_unwind(|| run(Cli::parse()))
    });
    match outcome {
        Ok(Ok(code)) => ExitCode::from(code),
        Ok(Err(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
        Err(_) => {
            // The panic hook has said what and where.
            eprintln!(
                "error: stopped by an internal error (set SHADECHECK_BACKTRACE=1 for a backtrace)"
            );
            ExitCode::from(2)
        }
    }
}

/// `shadecheck-wgpu` in the folder of the binary `exe`.
pub fn wgpu_beside(exe: &Path) -> PathBuf {
    exe.with_file_name(format!("{WGPU_BINARY}{}", std::env::consts::EXE_SUFFIX))
}
