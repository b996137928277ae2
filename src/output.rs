//! Where a command's results go and how they look: the format asked for, colour decided per
//! stream, the JSON envelope, and the exit code from the findings' classes.

use std::io::IsTerminal;

use anyhow::Result;
use clap::ValueEnum;
use serde::Serialize;

use shadecheck::diagnostics::{self, Diagnostic, Severity, SourceDb};

/// `--color`: for each stream on its own, `auto` colours a terminal unless `NO_COLOR` is set.
#[derive(Clone, Copy, Debug, Default, ValueEnum)]
pub enum ColorChoice {
    #[default]
    Auto,
    Always,
    Never,
}

/// The document a command writes on stdout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Human,
    Json,
    /// SARIF 2.1.0 (`lint` only).
    Sarif,
}

/// A command's output: its format and whether each stream is coloured.
#[derive(Clone, Copy, Debug)]
pub struct Output {
    format: Format,
    stdout_color: bool,
    stderr_color: bool,
}

impl Output {
    /// Colour decided now, for stdout and stderr separately.
    pub fn new(color: ColorChoice) -> Output {
        let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
        let decide = |terminal: bool| match color {
            ColorChoice::Always => true,
            ColorChoice::Never => false,
            ColorChoice::Auto => terminal && !no_color,
        };
        Output {
            format: Format::Human,
            stdout_color: decide(std::io::stdout().is_terminal()),
            stderr_color: decide(std::io::stderr().is_terminal()),
        }
    }

    /// The same streams, writing `format`.
    pub fn with_format(self, format: impl Into<Format>) -> Output {
        Output {
            format: format.into(),
            ..self
        }
    }

    pub fn format(&self) -> Format {
        self.format
    }

    pub fn stdout_color(&self) -> bool {
        self.stdout_color
    }

    /// `check`'s way: human text on stdout (its count on stderr), or the JSON document.
    pub fn diagnostics(&self, db: &SourceDb, diags: &[Diagnostic]) {
        match self.format {
            Format::Json | Format::Sarif => println!("{}", diagnostics::to_json(db, diags)),
            Format::Human => {
                print!(
                    "{}",
                    diagnostics::render_human(db, diags, self.stdout_color)
                );
                let errors = diags.iter().filter(|d| d.is_error()).count();
                let warnings = diags
                    .iter()
                    .filter(|d| d.severity == Severity::Warning)
                    .count();
                if errors + warnings > 0 {
                    // One write (stderr is unbuffered: `eprintln!` writes each piece).
                    let line = format!("{errors} error(s), {warnings} warning(s)\n");
                    let _ = std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes());
                }
            }
        }
    }

    /// Diagnostics beside a command's own output: on stderr, as text.
    pub fn diagnostics_to_stderr(&self, db: &SourceDb, diags: &[Diagnostic]) {
        eprint!(
            "{}",
            diagnostics::render_human(db, diags, self.stderr_color)
        );
    }

    /// One JSON document on stdout, pretty-printed.
    pub fn json(&self, value: &impl Serialize) -> Result<()> {
        println!("{}", serde_json::to_string_pretty(value)?);
        Ok(())
    }

    /// The JSON envelope: `{key: value, "diagnostics": [...]}` on stdout.
    pub fn envelope(
        &self,
        key: &str,
        value: &impl Serialize,
        db: &SourceDb,
        diags: &[Diagnostic],
    ) -> Result<()> {
        let mut doc = serde_json::Map::new();
        doc.insert(key.to_string(), serde_json::to_value(value)?);
        doc.insert(
            "diagnostics".to_string(),
            diagnostics::to_json_value(db, diags)["diagnostics"].take(),
        );
        self.json(&doc)
    }

    /// 0 clean, 1 findings, 2 when the run could not do its job: the most severe class.
    pub fn exit_code(diags: &[Diagnostic]) -> u8 {
        diagnostics::exit_code(diags)
    }
}

/// The panic hook: a panic that the library catches and reports (naga's, in the front end) stays
/// quiet; any other is said on stderr with its thread and place, so a panic in a thread nobody
/// joins (the preview server's) is not lost. `SHADECHECK_BACKTRACE` keeps Rust's own hook.
pub fn install_panic_hook() {
    if std::env::var_os("SHADECHECK_BACKTRACE").is_some() {
        return;
    }
    std::panic::set_hook(Box::new(|info| {
        if diagnostics::panics::record(info) {
            return;
        }
        let thread = std::thread::current();
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".into());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}:{}", l.file(), l.line(), l.column()))
            .unwrap_or_default();
        eprintln!(
            "internal error: thread '{}' panicked{at}: {message}",
            thread.name().unwrap_or("<unnamed>")
        );
    }));
}
