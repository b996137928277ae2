//! The `shadecheck` command line: parses arguments, runs the command (one module each under
//! `cmd`), reports errors and exits with the command's code (0 clean, 1 findings or failures,
//! 2 usage or I/O error).

use std::process::ExitCode;

use clap::Parser;

mod cmd;
mod output;

fn main() -> ExitCode {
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
    // The pipeline runs on a thread with a stack sized for the depth guard's limits: naga's
    // parsers and back ends recurse once per nesting level (the main thread has 8 MiB).
    let work =
        || std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| cmd::run(cmd::Cli::parse())));
    let outcome = std::thread::Builder::new()
        .name("shadecheck".into())
        .stack_size(shadecheck::source::guard::STACK_BYTES)
        .spawn(work)
        .map(|h| h.join().unwrap_or_else(Err))
        .unwrap_or_else(|_| work());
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
