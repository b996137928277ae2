//! Parsing and validation: source files in, a validated [`Program`] out.
//!
//! In: a [`source::Program`] (files in a [`SourceDb`]). GLSL goes through the [`dialect`] pass
//! first; WGSL and SPIR-V go to naga as they are. Out: a [`Program`] of [`Unit`]s, each a
//! `naga::Module` with the `ModuleInfo` from naga's validator (all validation flags), and the span
//! map back to the user's file; or the diagnostics explaining why not. A [`Program`] exists only
//! when every unit parsed and validated, so later stages (check, reflect, transpile, render) can
//! rely on valid IR. A panic inside naga is caught and reported as `internal`.

use std::panic::AssertUnwindSafe;

use crate::diagnostics::{Diagnostic, FileId, SourceDb, Span};
use crate::dialect::{self, DefaultBlock, Flavor, SpanMap, VaryingDecl};
use crate::source::{self, Language, Stage};

/// One parsed and validated module, from one file.
#[derive(Debug, Clone)]
pub struct Unit {
    pub file: FileId,
    pub language: Language,
    /// For GLSL: how its dialect was read.
    pub flavor: Option<Flavor>,
    pub module: naga::Module,
    pub info: naga::valid::ModuleInfo,
    /// The text naga parsed (the rewritten GLSL, or the WGSL as read).
    pub text: String,
    pub map: SpanMap,
}

impl Unit {
    /// Maps a naga span (into [`Unit::text`]) to the user's file.
    pub fn span(&self, span: naga::Span) -> Option<Span> {
        span.to_range().and_then(|r| self.map.map(r))
    }
}

/// A validated program: the units that link together.
#[derive(Debug, Clone)]
pub struct Program {
    pub name: String,
    pub units: Vec<Unit>,
    /// The synthesized block holding GL 3.3's loose uniforms, if any.
    pub default_block: Option<DefaultBlock>,
    /// GLSL `in`/`out` declarations with the locations the dialect gave them.
    pub varyings: Vec<VaryingDecl>,
}

/// An entry point of a program: which unit, which entry point in it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EntryRef {
    pub unit: usize,
    pub index: usize,
    pub stage: Stage,
}

impl Program {
    pub fn entry_points(&self) -> Vec<EntryRef> {
        let mut out = Vec::new();
        for (u, unit) in self.units.iter().enumerate() {
            for (i, ep) in unit.module.entry_points.iter().enumerate() {
                if let Some(stage) = Stage::from_naga(ep.stage) {
                    out.push(EntryRef {
                        unit: u,
                        index: i,
                        stage,
                    });
                }
            }
        }
        out
    }
    /// The first entry point of a stage.
    pub fn entry(&self, stage: Stage) -> Option<EntryRef> {
        self.entry_points().into_iter().find(|e| e.stage == stage)
    }
    pub fn entry_point(&self, e: EntryRef) -> &naga::EntryPoint {
        &self.units[e.unit].module.entry_points[e.index]
    }
}

fn validator() -> naga::valid::Validator {
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

fn internal(file: FileId, what: &str, msg: String) -> Diagnostic {
    Diagnostic::error("internal", format!("naga panicked while {what}: {msg}"))
        .in_file(file)
        .with_note("this is a bug in naga or shadecheck, not in the shader; please report it with the file")
}

fn glsl_code(kind: &naga::front::glsl::ErrorKind) -> &'static str {
    use naga::front::glsl::ErrorKind as K;
    match kind {
        K::EndOfFile | K::InvalidToken(..) => "syntax",
        K::InvalidProfile(_) | K::InvalidVersion(_) => "version",
        K::UnknownVariable(_) | K::UnknownType(_) | K::UnknownField(_) => "undeclared",
        K::UnknownLayoutQualifier(_) => "layout-qualifier",
        K::NotImplemented(_)
        | K::UnsupportedMatrixWithTwoRowsInStd140 { .. }
        | K::UnsupportedF16MatrixInStd140 { .. } => "unsupported",
        K::VariableAlreadyDeclared(_) => "redeclared",
        K::PreprocessorError(_) => "preprocessor",
        K::SemanticError(m) if m.contains("Unknown function") => "undeclared",
        K::SemanticError(_) => "type",
        K::InternalError(_) => "internal",
    }
}

fn glsl_message(kind: &naga::front::glsl::ErrorKind) -> String {
    use naga::front::glsl::ErrorKind as K;
    match kind {
        K::UnknownVariable(v) => format!("unknown variable `{v}`"),
        K::UnknownType(t) => format!("unknown type `{t}`"),
        K::UnknownField(f) => format!("unknown field `{f}`"),
        K::VariableAlreadyDeclared(v) => format!("`{v}` is already declared"),
        K::PreprocessorError(e) => format!("preprocessor: {e:?}"),
        other => other.to_string(),
    }
}

fn full_error_chain(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut src = e.source();
    while let Some(s) = src {
        let m = s.to_string();
        if !msg.contains(&m) {
            msg.push_str(": ");
            msg.push_str(&m);
        }
        src = s.source();
    }
    msg
}

/// naga's validation messages name IR handles (`Function [0]`, `[8]`); students wrote names.
fn humanize_validation(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len());
    let mut rest = msg;
    while let Some(i) = rest.find('[') {
        let (head, tail) = rest.split_at(i);
        let close = tail.find(']');
        let is_handle =
            close.is_some_and(|c| c > 1 && tail[1..c].bytes().all(|b| b.is_ascii_digit()));
        if is_handle {
            let c = close.unwrap_or(0);
            out.push_str(head.trim_end_matches(' '));
            rest = &tail[c + 1..];
        } else {
            out.push_str(head);
            out.push('[');
            rest = &tail[1..];
        }
    }
    out.push_str(rest);
    out.replace(
        "The type of  doesn't match the type stored in",
        "the value's type does not match the type of the variable it is stored in",
    )
    .replace(
        "The type of doesn't match the type stored in",
        "the value's type does not match the type of the variable it is stored in",
    )
}

/// Labels naming IR handles become plain carets; whole-function labels are dropped.
fn humanize_label(label: &str) -> Option<String> {
    if label.starts_with("naga::ir::Function") || label.starts_with("naga::Function") {
        return None;
    }
    if label.starts_with("naga::") {
        return Some(String::new());
    }
    Some(label.to_string())
}

fn validate_unit(
    file: FileId,
    module: &naga::Module,
    map: &SpanMap,
) -> Result<naga::valid::ModuleInfo, Vec<Diagnostic>> {
    let result = std::panic::catch_unwind(AssertUnwindSafe(|| validator().validate(module)));
    match result {
        Ok(Ok(info)) => Ok(info),
        Ok(Err(e)) => {
            let message = humanize_validation(&full_error_chain(&e));
            let mut d = Diagnostic::error("invalid", message);
            // The function's span covers its whole body: point at the expressions instead.
            let all: Vec<(Span, String)> = e
                .spans()
                .filter_map(|(s, label)| {
                    let label = humanize_label(label)?;
                    s.to_range().and_then(|r| map.map(r)).map(|sp| (sp, label))
                })
                .collect();
            let fallback = e
                .spans()
                .filter_map(|(s, _)| s.to_range().and_then(|r| map.map(r)))
                .next();
            let mut spans = all.into_iter();
            if spans.len() == 0 {
                if let Some(f) = fallback {
                    d = d.with_span(Span::new(f.file, f.range.start..f.range.start), "");
                }
            }
            match spans.next() {
                Some((sp, label)) => {
                    d = d.with_span(sp, label);
                    for (sp, label) in spans {
                        d = d.with_label(sp, label);
                    }
                }
                None if d.primary.is_none() => d = d.in_file(file),
                None => {}
            }
            Err(vec![d])
        }
        Err(p) => Err(vec![internal(file, "validating", panic_message(&*p))]),
    }
}

/// Adds what a student needs to the common parse errors: a missing `;` is reported where it is
/// missing (the end of the previous line), not at the next token; a call to a function defined
/// further down says that GLSL reads top to bottom.
fn explain_glsl(
    db: &SourceDb,
    d: Diagnostic,
    kind: &naga::front::glsl::ErrorKind,
    sp: Span,
) -> Diagnostic {
    use naga::front::glsl::{ErrorKind as K, ExpectedToken};
    let text = db.text(sp.file);
    if let K::InvalidToken(found, expected) = kind {
        let wants_semicolon = expected.iter().any(|t| {
            matches!(
                t,
                ExpectedToken::Token(naga::front::glsl::TokenValue::Semicolon)
            )
        });
        let before = &text[..sp.range.start.min(text.len())];
        let prev = before.trim_end();
        if wants_semicolon && before[prev.len()..].contains('\n') && !prev.is_empty() {
            let at = prev.len();
            return Diagnostic::error("syntax", "expected `;` at the end of the line")
                .with_span(Span::new(sp.file, at..at), "`;` missing here")
                .with_label(sp, format!("the next line starts with {found:?}"));
        }
    }
    if let K::SemanticError(m) = kind {
        if let Some(name) = m
            .strip_prefix("Unknown function '")
            .and_then(|r| r.strip_suffix('\''))
        {
            let called = format!("{name}(");
            if text[..sp.range.start.min(text.len())].contains(&called) {
                // Declared above: the call's argument types match no overload.
                return Diagnostic::error(
                    "type",
                    format!("no function `{name}` takes these argument types"),
                )
                .with_span(sp, "no matching overload")
                .with_help(format!(
                    "compare the argument types with the declaration of `{name}`"
                ));
            }
            let defined_later = text[sp.range.end.min(text.len())..]
                .match_indices(name)
                .any(|(i, _)| {
                    text[sp.range.end + i + name.len()..]
                        .trim_start()
                        .starts_with('(')
                });
            let d = d.with_span(sp, format!("`{name}` is not declared before this call"));
            return if defined_later {
                d.with_help(format!(
                    "GLSL reads top to bottom: move `{name}` above its first use, or declare its prototype before `main`"
                ))
            } else {
                d
            };
        }
    }
    d.with_span(sp, "")
}

fn parse_glsl(db: &SourceDb, rw: &dialect::Rewritten) -> Result<naga::Module, Vec<Diagnostic>> {
    let options = naga::front::glsl::Options::from(rw.stage.to_naga());
    let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
        naga::front::glsl::Frontend::default().parse(&options, &rw.text)
    }));
    match result {
        Ok(Ok(m)) => Ok(m),
        Ok(Err(errors)) => Err(errors
            .errors
            .iter()
            .map(|e| {
                let d = Diagnostic::error(glsl_code(&e.kind), glsl_message(&e.kind));
                match e.meta.to_range().and_then(|r| rw.map.map(r)) {
                    Some(sp) => explain_glsl(db, d, &e.kind, sp),
                    None => d.in_file(rw.file),
                }
            })
            .collect()),
        Err(p) => Err(vec![internal(rw.file, "parsing", panic_message(&*p))]),
    }
}

fn wgsl_code(message: &str) -> &'static str {
    if message.contains("no definition in scope") || message.contains("unknown") {
        "undeclared"
    } else if message.contains("type") {
        "type"
    } else {
        "syntax"
    }
}

fn parse_wgsl(file: FileId, text: &str) -> Result<naga::Module, Vec<Diagnostic>> {
    let result = std::panic::catch_unwind(AssertUnwindSafe(|| naga::front::wgsl::parse_str(text)));
    match result {
        Ok(Ok(m)) => Ok(m),
        Ok(Err(e)) => {
            let mut d = Diagnostic::error(wgsl_code(e.message()), e.message().to_string());
            let mut labels = e.labels();
            match labels.next() {
                Some((sp, label)) => {
                    let r = sp.to_range().unwrap_or(0..0);
                    d = d.with_span(Span::new(file, r), label);
                    for (sp, label) in labels {
                        if let Some(r) = sp.to_range() {
                            d = d.with_label(Span::new(file, r), label);
                        }
                    }
                }
                None => d = d.in_file(file),
            }
            for n in e.notes() {
                d = d.with_note(n);
            }
            Err(vec![d])
        }
        Err(p) => Err(vec![internal(file, "parsing", panic_message(&*p))]),
    }
}

fn parse_spirv(file: FileId, bytes: &[u8]) -> Result<naga::Module, Vec<Diagnostic>> {
    let options = naga::front::spv::Options {
        // Keep the module's coordinate space as written; `transpile` decides about flips.
        adjust_coordinate_space: false,
        strict_capabilities: false,
        block_ctx_dump_prefix: None,
    };
    let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
        naga::front::spv::parse_u8_slice(bytes, &options)
    }));
    match result {
        Ok(Ok(m)) => Ok(m),
        Ok(Err(e)) => Err(vec![Diagnostic::error(
            "spirv",
            format!("cannot read SPIR-V: {}", full_error_chain(&e)),
        )
        .in_file(file)]),
        Err(p) => Err(vec![internal(file, "parsing SPIR-V", panic_message(&*p))]),
    }
}

/// Parses and validates every file of `src`. Returns the program when all of it is valid, and
/// every diagnostic found on the way (warnings included) in both cases.
pub fn build(db: &SourceDb, src: &source::Program) -> (Option<Program>, Vec<Diagnostic>) {
    let mut diags = Vec::new();
    let mut units = Vec::new();
    let mut failed = false;

    let glsl: Vec<(FileId, Stage)> = src
        .files
        .iter()
        .filter(|f| f.language == Language::Glsl)
        .filter_map(|f| f.stage.map(|s| (f.id, s)))
        .collect();
    let rewrite = dialect::rewrite_program(db, &glsl);
    failed |=
        rewrite.diagnostics.iter().any(Diagnostic::is_error) || rewrite.units.len() < glsl.len();
    diags.extend(rewrite.diagnostics);

    for rw in &rewrite.units {
        let parsed =
            parse_glsl(db, rw).and_then(|m| validate_unit(rw.file, &m, &rw.map).map(|i| (m, i)));
        match parsed {
            Ok((module, info)) => units.push(Unit {
                file: rw.file,
                language: Language::Glsl,
                flavor: Some(rw.flavor),
                module,
                info,
                text: rw.text.clone(),
                map: rw.map.clone(),
            }),
            Err(d) => {
                failed = true;
                diags.extend(d);
            }
        }
    }
    for f in &src.files {
        let (parsed, text) = match f.language {
            Language::Glsl => continue,
            Language::Wgsl => {
                let text = db.text(f.id).to_string();
                (parse_wgsl(f.id, &text), text)
            }
            Language::SpirV => (
                parse_spirv(f.id, f.binary.as_deref().unwrap_or_default()),
                String::new(),
            ),
        };
        let map = SpanMap::identity(f.id, text.len());
        match parsed.and_then(|m| validate_unit(f.id, &m, &map).map(|i| (m, i))) {
            Ok((module, info)) => units.push(Unit {
                file: f.id,
                language: f.language,
                flavor: None,
                module,
                info,
                text,
                map,
            }),
            Err(d) => {
                failed = true;
                diags.extend(d);
            }
        }
    }
    if failed {
        return (None, diags);
    }
    let program = Program {
        name: src.name.clone(),
        units,
        default_block: rewrite.default_block,
        varyings: rewrite.varyings,
    };
    (Some(program), diags)
}
