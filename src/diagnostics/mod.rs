//! Findings as data.
//!
//! In: whatever a stage found (a naga parse error, a validation error, a link mismatch...), as a
//! [`Diagnostic`] whose spans are byte ranges into a file of the [`SourceDb`] (always the file the
//! user wrote, never a rewritten copy). Out: rustc-style text through codespan-reporting
//! ([`render_human`]) or the JSON document `{"diagnostics": [...]}` ([`to_json`]) with 1-based lines
//! and columns. Every diagnostic carries a stable `code` so tools and tests can match on it.

use std::ops::Range;
use std::path::{Path, PathBuf};

use codespan_reporting::diagnostic as cs;
use codespan_reporting::files::{Files, SimpleFiles};
use codespan_reporting::term;
use serde::Serialize;

pub mod panics;

/// Index of a file in a [`SourceDb`].
pub(crate) type FileId = usize;

/// How bad a finding is. `Error` makes the CLI exit with 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Note,
    Warning,
    Error,
}

/// A byte range in one file of the [`SourceDb`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Span {
    pub file: FileId,
    pub range: Range<usize>,
}

impl Span {
    pub fn new(file: FileId, range: Range<usize>) -> Self {
        Span { file, range }
    }
}

/// A secondary location with its own message ("the vertex stage writes it here").
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Label {
    pub span: Span,
    pub message: String,
}

/// One finding. `file` is set for findings about a whole file that has no span (I/O errors,
/// binary SPIR-V); `primary` is set when the finding points at bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    pub severity: Severity,
    pub code: &'static str,
    pub message: String,
    pub primary: Option<Span>,
    /// Message shown under the primary caret.
    pub primary_message: String,
    pub file: Option<FileId>,
    pub path: Option<PathBuf>,
    pub labels: Vec<Label>,
    pub notes: Vec<String>,
    pub help: Option<String>,
}

impl Diagnostic {
    pub fn new(severity: Severity, code: &'static str, message: impl Into<String>) -> Self {
        Diagnostic {
            severity,
            code,
            message: message.into(),
            primary: None,
            primary_message: String::new(),
            file: None,
            path: None,
            labels: Vec::new(),
            notes: Vec::new(),
            help: None,
        }
    }
    pub fn error(code: &'static str, message: impl Into<String>) -> Self {
        Self::new(Severity::Error, code, message)
    }
    pub fn warning(code: &'static str, message: impl Into<String>) -> Self {
        Self::new(Severity::Warning, code, message)
    }
    pub fn note(code: &'static str, message: impl Into<String>) -> Self {
        Self::new(Severity::Note, code, message)
    }
    pub fn with_span(mut self, span: Span, message: impl Into<String>) -> Self {
        self.file = Some(span.file);
        self.primary = Some(span);
        self.primary_message = message.into();
        self
    }
    /// A finding about a whole file (no bytes to point at).
    pub(crate) fn in_file(mut self, file: FileId) -> Self {
        self.file = Some(file);
        self
    }
    /// A finding about a path that could not be read into the database.
    pub(crate) fn at_path(mut self, path: &Path) -> Self {
        self.path = Some(path.to_path_buf());
        self
    }
    pub(crate) fn with_label(mut self, span: Span, message: impl Into<String>) -> Self {
        self.labels.push(Label {
            span,
            message: message.into(),
        });
        self
    }
    pub(crate) fn with_note(mut self, note: impl Into<String>) -> Self {
        self.notes.push(note.into());
        self
    }
    pub(crate) fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
    /// What this finding means for the run (and so for the exit code).
    pub fn class(&self) -> Class {
        if !self.is_error() {
            Class::Advice
        } else if (self.code == "io" && self.primary.is_none()) || USAGE_CODES.contains(&self.code)
        {
            Class::Usage
        } else {
            Class::Finding
        }
    }
}

/// Error codes that say the command line names what is not there, not that the input is wrong:
/// `layout-block`, a `--map` naming no struct or block. (An `io` error without a span, a file
/// or folder that cannot be read, is one too.)
const USAGE_CODES: &[&str] = &["layout-block"];

/// What a finding means for the run, from least to most severe; a command exits with the code
/// of its most severe finding ([`exit_code`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Class {
    /// A note or warning: exit 0.
    Advice,
    /// An error in what was checked (a shader, a scene field out of range): exit 1.
    Finding,
    /// The run could not do its job: a file or folder cannot be read, or a flag names what is
    /// not there: exit 2.
    Usage,
}

impl Class {
    /// 0, 1 or 2.
    pub fn exit_code(self) -> u8 {
        match self {
            Class::Advice => 0,
            Class::Finding => 1,
            Class::Usage => 2,
        }
    }
}

/// The exit code of a run that found `diagnostics`: that of the most severe [`Class`].
pub fn exit_code(diagnostics: &[Diagnostic]) -> u8 {
    diagnostics
        .iter()
        .map(Diagnostic::class)
        .max()
        .map_or(0, Class::exit_code)
}

/// The files diagnostics point into: the user's files, exactly as read.
#[derive(Debug, Default, Clone)]
pub struct SourceDb {
    files: SimpleFiles<String, String>,
    paths: Vec<PathBuf>,
}

impl SourceDb {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn add(&mut self, path: &Path, text: String) -> FileId {
        self.paths.push(path.to_path_buf());
        self.files.add(path.display().to_string(), text)
    }
    pub fn path(&self, id: FileId) -> &Path {
        &self.paths[id]
    }
    pub fn text(&self, id: FileId) -> &str {
        self.files
            .get(id)
            .map(|f| f.source().as_str())
            .unwrap_or("")
    }
    pub fn len(&self) -> usize {
        self.paths.len()
    }
    pub fn is_empty(&self) -> bool {
        self.paths.is_empty()
    }
    /// 1-based (line, column) of a byte offset; columns count characters.
    pub(crate) fn line_col(&self, id: FileId, offset: usize) -> (usize, usize) {
        let text = self.text(id);
        let offset = clamp_to_char_boundary(text, offset);
        let line = self.files.line_index(id, offset).unwrap_or(0);
        let col = self.files.column_number(id, line, offset).unwrap_or(1);
        (line + 1, col)
    }
}

fn clamp_to_char_boundary(text: &str, mut offset: usize) -> usize {
    offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    offset
}

fn to_codespan(db: &SourceDb, d: &Diagnostic) -> cs::Diagnostic<FileId> {
    let severity = match d.severity {
        Severity::Error => cs::Severity::Error,
        Severity::Warning => cs::Severity::Warning,
        Severity::Note => cs::Severity::Note,
    };
    let clamp = |s: &Span| {
        let text = db.text(s.file);
        let start = clamp_to_char_boundary(text, s.range.start);
        let end = clamp_to_char_boundary(text, s.range.end.max(start));
        start..end
    };
    let mut labels = Vec::new();
    if let Some(p) = &d.primary {
        labels.push(cs::Label::primary(p.file, clamp(p)).with_message(&d.primary_message));
    }
    for l in &d.labels {
        labels.push(cs::Label::secondary(l.span.file, clamp(&l.span)).with_message(&l.message));
    }
    let mut notes = d.notes.clone();
    if d.primary.is_none() {
        if let Some(f) = d.file {
            notes.insert(0, format!("in {}", db.path(f).display()));
        } else if let Some(p) = &d.path {
            notes.insert(0, format!("in {}", p.display()));
        }
    }
    if let Some(h) = &d.help {
        notes.push(format!("help: {h}"));
    }
    cs::Diagnostic::new(severity)
        .with_code(d.code)
        .with_message(&d.message)
        .with_labels(labels)
        .with_notes(notes)
}

/// Renders diagnostics like rustc does. `color` adds ANSI colours.
pub fn render_human(db: &SourceDb, diagnostics: &[Diagnostic], color: bool) -> String {
    let config = term::Config::default();
    let mut out: Vec<u8> = Vec::new();
    {
        let mut writer: Box<dyn term::termcolor::WriteColor> = if color {
            Box::new(term::termcolor::Ansi::new(&mut out))
        } else {
            Box::new(term::termcolor::NoColor::new(&mut out))
        };
        for d in diagnostics {
            // A span past the end of a file is a bug in a stage; keep the message anyway.
            if term::emit(&mut *writer, &config, &db.files, &to_codespan(db, d)).is_err() {
                let _ = writeln!(
                    writer,
                    "{}[{}]: {}",
                    sev_word(d.severity),
                    d.code,
                    d.message
                );
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

use std::io::Write as _;

fn sev_word(s: Severity) -> &'static str {
    match s {
        Severity::Error => "error",
        Severity::Warning => "warning",
        Severity::Note => "note",
    }
}

#[derive(Serialize)]
struct JsonLabel {
    file: String,
    line: usize,
    column: usize,
    end_line: usize,
    end_column: usize,
    message: String,
}

#[derive(Serialize)]
struct JsonDiagnostic {
    severity: Severity,
    code: &'static str,
    message: String,
    file: Option<String>,
    line: Option<usize>,
    column: Option<usize>,
    end_line: Option<usize>,
    end_column: Option<usize>,
    labels: Vec<JsonLabel>,
    notes: Vec<String>,
    help: Option<String>,
}

#[derive(Serialize)]
struct JsonDoc {
    diagnostics: Vec<JsonDiagnostic>,
}

fn json_label(db: &SourceDb, span: &Span, message: &str) -> JsonLabel {
    let (line, column) = db.line_col(span.file, span.range.start);
    let (end_line, end_column) = db.line_col(span.file, span.range.end);
    JsonLabel {
        file: db.path(span.file).display().to_string(),
        line,
        column,
        end_line,
        end_column,
        message: message.to_string(),
    }
}

/// The value of [`to_json`], for callers that embed diagnostics in a larger document.
pub fn to_json_value(db: &SourceDb, diagnostics: &[Diagnostic]) -> serde_json::Value {
    let diagnostics = diagnostics
        .iter()
        .map(|d| {
            let file = d
                .file
                .map(|f| db.path(f).display().to_string())
                .or_else(|| d.path.as_ref().map(|p| p.display().to_string()));
            let (mut line, mut column, mut end_line, mut end_column) = (None, None, None, None);
            if let Some(p) = &d.primary {
                let l = json_label(db, p, "");
                line = Some(l.line);
                column = Some(l.column);
                end_line = Some(l.end_line);
                end_column = Some(l.end_column);
            }
            JsonDiagnostic {
                severity: d.severity,
                code: d.code,
                message: d.message.clone(),
                file,
                line,
                column,
                end_line,
                end_column,
                labels: d
                    .labels
                    .iter()
                    .map(|l| json_label(db, &l.span, &l.message))
                    .collect(),
                notes: d.notes.clone(),
                help: d.help.clone(),
            }
        })
        .collect();
    serde_json::to_value(JsonDoc { diagnostics }).unwrap_or(serde_json::Value::Null)
}

/// `{"diagnostics": [...]}`, pretty-printed.
pub fn to_json(db: &SourceDb, diagnostics: &[Diagnostic]) -> String {
    serde_json::to_string_pretty(&to_json_value(db, diagnostics)).unwrap_or_default()
}

/// The message a panic carried (`panic!("...")` gives a `&str` or a `String`), if any.
pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> Option<String> {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
}

/// A name as it may be printed to a terminal: control characters escaped (`\e`, `\r`, `\n`,
/// `\t`, otherwise `\u{..}`), so a folder name cannot move the cursor or retitle the window.
pub fn terminal_safe(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\u{1b}' => out.push_str("\\e"),
            '\r' => out.push_str("\\r"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&format!("\\u{{{:x}}}", c as u32)),
            c => out.push(c),
        }
    }
    out
}

/// Edit-distance suggestion (case differences count little), for did-you-mean help.
pub fn did_you_mean<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let lower = name.to_ascii_lowercase();
    candidates
        .filter(|c| *c != name)
        .map(|c| {
            let d = if c.to_ascii_lowercase() == lower {
                0
            } else {
                strsim::levenshtein(&lower, &c.to_ascii_lowercase()) + 1
            };
            (d, c)
        })
        .filter(|(d, c)| *d <= (c.len().max(name.len()) / 3).max(1) + 1)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped_for_terminals() {
        assert_eq!(
            terminal_safe("a\u{1b}]0;x\u{7}\r\n\tb"),
            "a\\e]0;x\\u{7}\\r\\n\\tb"
        );
        assert_eq!(terminal_safe("élève"), "élève");
    }

    #[test]
    fn line_col_is_one_based_and_counts_chars() {
        let mut db = SourceDb::new();
        let f = db.add(Path::new("a.fs"), "ab\n\u{e9}x;\n".to_string());
        assert_eq!(db.line_col(f, 0), (1, 1));
        assert_eq!(db.line_col(f, 3), (2, 1));
        // 'x' follows a two-byte character: byte 5, column 2.
        assert_eq!(db.line_col(f, 5), (2, 2));
    }

    #[test]
    fn json_has_positions_and_code() {
        let mut db = SourceDb::new();
        let f = db.add(
            Path::new("a.fs"),
            "void main() {\n  x = 1;\n}\n".to_string(),
        );
        let d = Diagnostic::error("undeclared", "unknown variable `x`")
            .with_span(Span::new(f, 16..17), "");
        let v = to_json_value(&db, &[d]);
        let d0 = &v["diagnostics"][0];
        assert_eq!(d0["code"], "undeclared");
        assert_eq!(d0["line"], 2);
        assert_eq!(d0["column"], 3);
        assert_eq!(d0["end_column"], 4);
    }

    #[test]
    fn did_you_mean_prefers_case_fixes() {
        let c = ["Ka", "Kd", "Ks", "Ns"];
        assert_eq!(did_you_mean("ks", c.iter().copied()), Some("Ks"));
        assert_eq!(did_you_mean("zzzzzz", c.iter().copied()), None);
    }
}
