//! `shadecheck-wgpu`, the whole command line in one binary: every command, the ones that draw
//! (render, lint, inspect, watch, preview, sweep, grade) included. `shadecheck` hands those to
//! it; run directly, it takes the same arguments as `shadecheck`. Exits with the command's code
//! (0 clean, 1 findings or failures, 2 usage or I/O error).

use std::process::ExitCode;

#[path = "../cmd/mod.rs"]
mod cmd;
#[path = "../output.rs"]
mod output;

fn main() -> ExitCode {
    cmd::start::main(cmd::run)
}
