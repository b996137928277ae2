//! Parsing and validation: source files in, a validated [`Program`] out.
//!
//! In: a [`source::Program`] (files in a [`SourceDb`]). GLSL goes through the [`dialect`] pass
//! first; WGSL and SPIR-V go to naga as they are, except a WGSL file naga refuses that has
//! pre-2022 spellings (`[[group(0), binding(0)]]`): it is read rewritten by [`dialect::wgsl`], with
//! a `wgsl-old-syntax` warning. Out: a [`Program`] of [`Unit`]s, each a
//! `naga::Module` with the `ModuleInfo` from naga's validator (all validation flags), and the span
//! map back to the user's file; or the diagnostics explaining why not. A [`Program`] exists only
//! when every unit parsed and validated, so later stages (check, reflect, transpile, render) can
//! rely on valid IR. A panic inside naga is caught and reported as `internal`.
//!
//! The span locator every later stage uses to point at a name naga gave no span of its own
//! (a struct member, a block's name): [`Unit::word_span`], the first whole word ([`find_word`])
//! inside a range of the text naga read, mapped back through the unit's [`SpanMap`].

use crate::diagnostics::{Diagnostic, FileId, SourceDb, Span};
use crate::dialect::{self, DefaultBlock, Flavor, SpanMap, VaryingDecl};
use crate::source::{self, Language, Stage};

mod words;

/// One parsed and validated module, from one file.
#[derive(Debug, Clone)]
pub struct Unit {
    pub file: FileId,
    pub language: Language,
    /// For GLSL: how its dialect was read.
    pub flavor: Option<Flavor>,
    pub module: naga::Module,
    pub info: naga::valid::ModuleInfo,
    /// The text naga parsed (the rewritten GLSL, the WGSL as read, or pre-2022 WGSL rewritten).
    pub text: String,
    pub map: SpanMap,
    /// A pre-2022 WGSL file read through [`dialect::wgsl::upgrade`]: [`Unit::text`] is the file
    /// in current WGSL.
    pub upgraded: bool,
}

impl Unit {
    /// Maps a naga span (into [`Unit::text`]) to the user's file.
    pub fn span(&self, span: naga::Span) -> Option<Span> {
        span.to_range().and_then(|r| self.map.map(r))
    }

    /// The span locator: where `name` is first written as a whole word inside `within` (a byte
    /// range of [`Unit::text`], e.g. a declaration's naga span), mapped back to the user's file.
    /// `None` when `within` is not in the text, the name is not there, or it does not map.
    pub(crate) fn word_span(&self, within: std::ops::Range<usize>, name: &str) -> Option<Span> {
        let at = within.start + find_word(self.text.get(within)?, name)?;
        self.map.map(at..at + name.len())
    }
}

/// The offset of the first whole-word `name` in `text`: not preceded nor followed by a letter,
/// digit or `_` (any script's letters, as identifiers in WGSL may be).
pub(crate) fn find_word(text: &str, name: &str) -> Option<usize> {
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    text.match_indices(name)
        .find(|(i, _)| {
            !text[..*i].chars().next_back().is_some_and(ident)
                && !text[i + name.len()..].chars().next().is_some_and(ident)
        })
        .map(|(i, _)| i)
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
    /// Globals the dialect made from sampler members of uniform structs, with their GL names
    /// (`material_diffuse`, `material.diffuse`).
    pub sampler_names: Vec<(String, String)>,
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
        K::SemanticError(m) if m == "Missing entry point" => "entry-point",
        K::SemanticError(_) => "type",
        K::InternalError(_) => "internal",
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
    let msg = &words::strip_debug(msg);
    let mut out = String::with_capacity(msg.len());
    let mut rest = msg.as_str();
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
        "Global variable '' is invalid",
        "a uniform block without an instance name (the block of loose uniforms included) is invalid",
    )
    .replace(
        "Vertex shaders must return a `@builtin(position)` output value",
        "the vertex shader never writes its position (`gl_Position` in GLSL, a `@builtin(position)` output in WGSL)",
    )
    .replace(
        "Bindings for conflict with other resource",
        "this resource has the same group and binding as another one",
    )
    .replace(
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
    let result = crate::diagnostics::panics::catch(|| validator().validate(module));
    match result {
        Ok(Ok(info)) => Ok(info),
        Ok(Err(e)) => {
            let message = humanize_validation(&full_error_chain(&e));
            let bool_note = message.contains("not host-shareable");
            let struct_note = message.contains("is not a multiple of the required alignment 16");
            let mut d = Diagnostic::error("invalid", message);
            if struct_note {
                d = d.with_note(
                    "naga's GLSL reader does not round a struct's alignment up to 16 as std140 requires, so a struct of only scalars and vec2s can land off a 16-byte boundary: declare that uniform first, or give its struct a vec3 or vec4 member",
                );
            }
            if bool_note {
                d = d.with_note(
                    "naga cannot keep a `bool` in a uniform or storage block (WGSL has no host-shareable bool): store an `int` or `uint` (0 or 1) instead",
                );
            }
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
        Err(p) => Err(vec![internal(file, "validating", p.message)]),
    }
}

/// Adds what a student needs to the common parse errors: a missing `;` is reported where it is
/// missing (the end of the previous line), not at the next token; a call to a function defined
/// further down says that GLSL reads top to bottom. Each step below explains one kind of error;
/// the first that recognizes it gives the diagnostic, in the order they are tried here.
fn explain_glsl(
    db: &SourceDb,
    d: Diagnostic,
    kind: &naga::front::glsl::ErrorKind,
    sp: Span,
) -> Diagnostic {
    let text = db.text(sp.file);
    let token = text.get(sp.range.clone()).unwrap_or("").trim();
    let rewritten = missing_semicolon(text, kind, &sp)
        .or_else(|| qualifier_in_block(text, token, kind, &sp))
        .or_else(|| stray_closer(kind, &sp))
        .or_else(|| sampler_parameter(kind, &sp))
        .or_else(|| combined_sampler(token, kind, &sp))
        .or_else(|| unknown_qualifier(token, kind, &sp));
    match rewritten {
        Some(explained) => explained,
        None => annotate_naga_error(d, text, kind, sp),
    }
}

/// A `;` naga wanted before a token that starts a new line: reported at the end of the line
/// before, where the `;` is missing.
fn missing_semicolon(
    text: &str,
    kind: &naga::front::glsl::ErrorKind,
    sp: &Span,
) -> Option<Diagnostic> {
    use naga::front::glsl::{ErrorKind as K, ExpectedToken};
    let K::InvalidToken(found, expected) = kind else {
        return None;
    };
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
        return Some(
            Diagnostic::error("syntax", "expected `;` at the end of the line")
                .with_span(Span::new(sp.file, at..at), "`;` missing here")
                .with_label(
                    sp.clone(),
                    format!("the next line starts with {}", words::token(found)),
                ),
        );
    }
    None
}

/// An interpolation or sampling qualifier on a member of an interface block, which naga's GLSL
/// reader does not take: says to declare the varying outside the block.
fn qualifier_in_block(
    text: &str,
    token: &str,
    kind: &naga::front::glsl::ErrorKind,
    sp: &Span,
) -> Option<Diagnostic> {
    use naga::front::glsl::ErrorKind as K;
    let K::InvalidToken(
        naga::front::glsl::TokenValue::Interpolation(_)
        | naga::front::glsl::TokenValue::Sampling(_),
        _,
    ) = kind
    else {
        return None;
    };
    let block = open_interface_block(&text[..sp.range.start.min(text.len())])?;
    Some(Diagnostic::error(
        "unsupported",
        format!("`{token}` on a member of the block `{block}` is not supported"),
    )
    .with_span(sp.clone(), "naga's GLSL reader takes no interpolation qualifiers inside blocks")
    .with_help(format!(
        "declare this varying outside the block, as `{token} out ...;` in the vertex shader and `{token} in ...;` in the fragment shader"
    )))
}

/// A `}` or `;` where naga wants another global declaration or the end of the file: an unmatched
/// brace, or a stray semicolon (GLSL before 4.60 has no empty declarations).
fn stray_closer(kind: &naga::front::glsl::ErrorKind, sp: &Span) -> Option<Diagnostic> {
    use naga::front::glsl::{ErrorKind as K, ExpectedToken, TokenValue};
    let K::InvalidToken(found @ (TokenValue::RightBrace | TokenValue::Semicolon), expected) = kind
    else {
        return None;
    };
    // naga wants another global declaration or the end of the file here.
    if !expected.iter().any(|t| matches!(t, ExpectedToken::Eof)) {
        return None;
    }
    Some(if *found == TokenValue::RightBrace {
        Diagnostic::error("syntax", "unmatched `}`: no block is open here")
            .with_span(sp.clone(), "this `}` closes nothing")
            .with_help("remove it, or add the `{` it was meant to close above")
    } else {
        Diagnostic::error("syntax", "stray `;` outside any function or declaration")
            .with_span(sp.clone(), "")
            .with_note(
                "GLSL before 4.60 has no empty declarations: a function's closing `}` takes no `;`",
            )
            .with_help("remove the `;`")
    })
}

/// A combined sampler type read where naga wanted a token: a sampler parameter the dialect left
/// as written (it splits loose sampler uniforms only).
fn sampler_parameter(kind: &naga::front::glsl::ErrorKind, sp: &Span) -> Option<Diagnostic> {
    use naga::front::glsl::{ErrorKind as K, TokenValue};
    let K::InvalidToken(TokenValue::Identifier(t), _) = kind else {
        return None;
    };
    dialect::split_sampler(t)?;
    // Loose sampler uniforms are split by the dialect; a parameter cannot be.
    Some(Diagnostic::error(
        "unsupported",
        format!("a combined sampler (`{t}`) as a function parameter is not supported"),
    )
    .with_span(sp.clone(), "naga's GLSL reader has no combined sampler types")
    .with_note("shadecheck splits loose sampler uniforms into a texture and a sampler for naga; a parameter would need both passed")
    .with_help("sample in the caller and pass the colour, or read the sampler uniform directly inside the function"))
}

/// A combined sampler naga met as an unknown qualifier or type (a struct member, a parameter, an
/// unsplit declaration): says how Vulkan-style GLSL declares the texture and the sampler apart.
fn combined_sampler(
    token: &str,
    kind: &naga::front::glsl::ErrorKind,
    sp: &Span,
) -> Option<Diagnostic> {
    use naga::front::glsl::ErrorKind as K;
    let sampler = |t: &str| {
        t.strip_prefix(['i', 'u'])
            .unwrap_or(t)
            .strip_prefix("sampler")
            .is_some_and(|rest| !rest.is_empty() && rest != "Shadow")
    };
    let as_type = matches!(kind, K::UnknownType(t) if sampler(t));
    if !(matches!(kind, K::NotImplemented("variable qualifier")) && sampler(token) || as_type) {
        return None;
    }
    let d = Diagnostic::error(
        "unsupported",
        format!("combined image samplers such as `{token}` are not supported"),
    )
    .with_span(sp.clone(), "naga's GLSL reader has no combined sampler types")
    .with_note("shadecheck reads GLSL with naga, which keeps textures and samplers apart (gfx-rs/wgpu#4342)");
    Some(if as_type {
        d.with_help(format!(
            "in Vulkan-style GLSL, declare the texture and the sampler as uniforms of their own, not as struct members or parameters: `uniform texture2D tex; uniform sampler smp;`, sampled with `texture(sampler2D(tex, smp), uv)` (likewise for `{token}`)"
        ))
    } else {
        d.with_help(format!(
            "in Vulkan-style GLSL, declare `uniform texture2D tex; uniform sampler smp;` and sample with `texture(sampler2D(tex, smp), uv)` (likewise for `{token}`)"
        ))
    })
}

/// A word naga's GLSL reader does not know as a type or qualifier, or a qualifier it does not
/// accept where it is written.
fn unknown_qualifier(
    token: &str,
    kind: &naga::front::glsl::ErrorKind,
    sp: &Span,
) -> Option<Diagnostic> {
    use naga::front::glsl::ErrorKind as K;
    if let K::NotImplemented("variable qualifier") = kind {
        return Some(
            Diagnostic::error(
                "unsupported",
                format!("`{token}` is not a type or qualifier naga's GLSL reader knows"),
            )
            .with_span(sp.clone(), "")
            .with_note("it may be valid GLSL that naga does not implement, or a misspelled type"),
        );
    }
    if let K::SemanticError(m) = kind {
        if m == "Unexpected qualifier" && !token.is_empty() {
            return Some(
                Diagnostic::error(
                    "unsupported",
                    format!("the qualifier `{token}` is not accepted here"),
                )
                .with_span(sp.clone(), "")
                .with_note(
                    "it is misplaced, or valid GLSL that naga's GLSL reader does not implement",
                ),
            );
        }
    }
    None
}

/// naga's own diagnostic `d`, kept and given a note or help where the error is one a student
/// meets (a 2-row matrix in std140, a built-in naga lacks, an unknown function); otherwise as
/// it is, at `sp`.
fn annotate_naga_error(
    d: Diagnostic,
    text: &str,
    kind: &naga::front::glsl::ErrorKind,
    sp: Span,
) -> Diagnostic {
    use naga::front::glsl::ErrorKind as K;
    if let K::UnsupportedMatrixWithTwoRowsInStd140 { .. } = kind {
        return d
            .with_span(sp, "")
            .with_note("naga lays out every struct and uniform block by std140 rules, where it cannot place a matrix with 2 rows (mat2, mat3x2, mat4x2); loose uniforms count too, as shadecheck reads them as members of one std140 block")
            .with_help("use a mat3 or mat4, or pass the columns as vec2 uniforms");
    }
    if let K::UnknownVariable(v) = kind {
        if v == "gl_FragColor" || v == "gl_FragData" {
            return d
                .with_span(sp, "")
                .with_note(format!(
                    "`{v}` is deprecated since GLSL 1.30, and naga's GLSL reader does not have it"
                ))
                .with_help("declare a fragment output, `out vec4 FragColor;`, and write to that");
        }
        if v.starts_with("gl_") {
            return d.with_span(sp, "").with_note(format!(
                "naga's GLSL reader does not have the built-in `{v}`"
            ));
        }
    }
    if let K::SemanticError(m) = kind {
        if let Some(name) = m
            .strip_prefix("Unknown function '")
            .and_then(|r| r.strip_suffix('\''))
        {
            return unknown_function(d, text, name, sp);
        }
    }
    d.with_span(sp, "")
}

/// A call naga found no function for: a prototype it skipped (unnamed parameters), a recursive
/// call, an overload the arguments do not match, or a function defined only further down (GLSL
/// reads top to bottom).
fn unknown_function(d: Diagnostic, text: &str, name: &str, sp: Span) -> Diagnostic {
    let before = &text[..sp.range.start.min(text.len())];
    if let Some(proto) = unnamed_prototype(before, name) {
        return Diagnostic::error(
            "unsupported",
            format!("the prototype of `{name}` is not seen: its parameters have no names"),
        )
        .with_span(sp, format!("`{name}` is declared above, but naga does not see it"))
        .with_note(format!(
            "naga's GLSL reader skips a prototype whose parameters have no names: `{proto}`"
        ))
        .with_help(format!(
            "name the parameters in the prototype of `{name}`, or move its definition above this call"
        ));
    }
    if inside_definition(before, name) {
        return Diagnostic::error(
            "recursion",
            format!("`{name}` calls itself: GLSL does not allow recursion"),
        )
        .with_span(sp, "recursive call")
        .with_note("GLSL functions cannot call themselves, directly or through other functions");
    }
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
    if defined_later {
        d.with_help(format!(
            "GLSL reads top to bottom: move `{name}` above its first use, or declare its prototype before `main`"
        ))
    } else {
        d
    }
}

/// The name of the `in`/`out` interface block that `text` ends inside of, if it does.
fn open_interface_block(text: &str) -> Option<&str> {
    let open = text.rfind('{')?;
    if text[open..].contains('}') {
        return None;
    }
    let mut words = text[..open].split_whitespace().rev();
    let name = words.next()?;
    matches!(words.next()?, "in" | "out").then_some(name)
}

/// Where `text` calls or declares `name(`: the offsets of the `(`.
fn name_parens(text: &str, name: &str) -> Vec<usize> {
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    text.match_indices(name)
        .filter(|(i, _)| !text[..*i].chars().next_back().is_some_and(ident))
        .filter_map(|(i, _)| {
            let rest = &text[i + name.len()..];
            let trimmed = rest.trim_start();
            trimmed
                .starts_with('(')
                .then(|| i + name.len() + (rest.len() - trimmed.len()))
        })
        .collect()
}

/// A prototype of `name` in `text` with an unnamed parameter (`float f(int);`), as written.
fn unnamed_prototype<'t>(text: &'t str, name: &str) -> Option<&'t str> {
    const QUALIFIERS: &[&str] = &["in", "out", "inout", "const", "highp", "mediump", "lowp"];
    name_parens(text, name).into_iter().find_map(|open| {
        let close = open + text[open..].find(')')?;
        if !text[close + 1..].trim_start().starts_with(';') {
            return None;
        }
        let unnamed = text[open + 1..close].split(',').any(|p| {
            let words: Vec<&str> = p
                .split_whitespace()
                .filter(|w| !QUALIFIERS.contains(w))
                .collect();
            words.len() == 1 && words[0] != "void"
        });
        let start = text[..open].rfind([';', '}', '\n']).map_or(0, |i| i + 1);
        unnamed.then(|| text[start..=close].trim())
    })
}

/// Whether `text` ends inside a definition of `name` (`name(...) {` not yet closed): a call that
/// follows is a recursive one.
fn inside_definition(text: &str, name: &str) -> bool {
    name_parens(text, name).into_iter().any(|open| {
        let Some(close) = text[open..].find(')').map(|c| open + c) else {
            return false;
        };
        let body = text[close + 1..].trim_start();
        if !body.starts_with('{') {
            return false;
        }
        let mut depth = 0usize;
        for c in body.chars() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        return false; // closed before the call
                    }
                }
                _ => {}
            }
        }
        true
    })
}

fn parse_glsl(db: &SourceDb, rw: &dialect::Rewritten) -> Result<naga::Module, Vec<Diagnostic>> {
    let options = naga::front::glsl::Options::from(rw.stage.to_naga());
    let result = crate::diagnostics::panics::catch(|| {
        naga::front::glsl::Frontend::default().parse(&options, &rw.text)
    });
    match result {
        Ok(Ok(m)) => Ok(m),
        Ok(Err(errors)) => Err(errors
            .errors
            .iter()
            .map(|e| {
                let sp = e.meta.to_range().and_then(|r| rw.map.map(r));
                let found = sp
                    .as_ref()
                    .and_then(|sp| db.text(sp.file).get(sp.range.clone()));
                let d = Diagnostic::error(glsl_code(&e.kind), words::glsl_message(&e.kind, found));
                match sp {
                    Some(sp) => explain_glsl(db, d, &e.kind, sp),
                    None => d.in_file(rw.file),
                }
            })
            .collect()),
        Err(p) => Err(vec![internal(rw.file, "parsing", p.message)]),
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

fn parse_wgsl(file: FileId, text: &str, map: &SpanMap) -> Result<naga::Module, Vec<Diagnostic>> {
    let result = crate::diagnostics::panics::catch(|| naga::front::wgsl::parse_str(text));
    let at = |r: std::ops::Range<usize>| map.map(r).unwrap_or_else(|| Span::new(file, 0..0));
    match result {
        Ok(Ok(m)) => Ok(m),
        Ok(Err(e)) => {
            let mut d = Diagnostic::error(wgsl_code(e.message()), e.message().to_string());
            let mut labels = e.labels();
            match labels.next() {
                Some((sp, label)) => {
                    let r = sp.to_range().unwrap_or(0..0);
                    d = d.with_span(at(r), label);
                    for (sp, label) in labels {
                        if let Some(r) = sp.to_range() {
                            d = d.with_label(at(r), label);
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
        Err(p) => Err(vec![internal(file, "parsing", p.message)]),
    }
}

fn parse_spirv(file: FileId, bytes: &[u8]) -> Result<naga::Module, Vec<Diagnostic>> {
    let options = naga::front::spv::Options {
        // Keep the module's coordinate space as written; `transpile` decides about flips.
        adjust_coordinate_space: false,
        strict_capabilities: false,
        block_ctx_dump_prefix: None,
    };
    let result =
        crate::diagnostics::panics::catch(|| naga::front::spv::parse_u8_slice(bytes, &options));
    match result {
        Ok(Ok(m)) => Ok(m),
        Ok(Err(e)) => Err(vec![Diagnostic::error(
            "spirv",
            format!("cannot read SPIR-V: {}", full_error_chain(&e)),
        )
        .in_file(file)]),
        Err(p) => Err(vec![internal(file, "parsing SPIR-V", p.message)]),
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
                upgraded: false,
            }),
            Err(d) => {
                failed = true;
                diags.extend(d);
            }
        }
    }
    for f in &src.files {
        let (parsed, text, map, upgraded) = match f.language {
            Language::Glsl => continue,
            Language::Wgsl => {
                let text = db.text(f.id).to_string();
                let map = SpanMap::identity(f.id, text.len());
                match parse_wgsl(f.id, &text, &map) {
                    Ok(m) => (Ok(m), text, map, false),
                    // Pre-2022 WGSL: read it rewritten, with a warning, so the program checks.
                    Err(d) => match dialect::wgsl::upgrade(db, f.id) {
                        Some(up) => {
                            diags.push(up.diagnostic.clone());
                            let parsed = parse_wgsl(f.id, &up.text, &up.map).map_err(|ds| {
                                let explain = |d| dialect::wgsl::explain(db, &up, d);
                                ds.into_iter().map(explain).collect::<Vec<_>>()
                            });
                            if let Ok(m) = &parsed {
                                diags.extend(dialect::wgsl::stride_checks(m, &up.strides));
                            }
                            (parsed, up.text, up.map, true)
                        }
                        None => (Err(d), text, map, false),
                    },
                }
            }
            Language::SpirV => {
                let parsed = parse_spirv(f.id, f.binary.as_deref().unwrap_or_default());
                (parsed, String::new(), SpanMap::identity(f.id, 0), false)
            }
        };
        match parsed.and_then(|m| validate_unit(f.id, &m, &map).map(|i| (m, i))) {
            Ok((module, info)) => units.push(Unit {
                file: f.id,
                language: f.language,
                flavor: None,
                module,
                info,
                text,
                map,
                upgraded,
            }),
            Err(d) => {
                failed = true;
                diags.extend(d);
            }
        }
    }
    // The same error reached from two stages (a struct of one stage copied into the other's
    // block of loose uniforms) is one error.
    let mut seen = Vec::new();
    diags.retain(|d| {
        let key = (
            d.severity,
            d.code,
            d.message.clone(),
            d.primary.clone(),
            d.file,
        );
        let first = !seen.contains(&key);
        if first {
            seen.push(key);
        }
        first
    });
    if failed {
        return (None, diags);
    }
    let program = Program {
        name: src.name.clone(),
        units,
        default_block: rewrite.default_block,
        varyings: rewrite.varyings,
        sampler_names: rewrite.sampler_names,
    };
    (Some(program), diags)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn find_word_skips_names_inside_longer_words() {
        assert_eq!(find_word("uLightPos; uLight;", "uLight"), Some(11));
        assert_eq!(find_word("a_b ab b", "b"), Some(7));
        assert_eq!(find_word("lighté light", "light"), Some(8));
        assert_eq!(find_word("light2 _light", "light"), None);
        assert_eq!(find_word("light", "light"), Some(0));
    }

    /// The word is found in the rewritten text naga read and lands on the user's bytes, which
    /// differ: GL 3.3's loose uniforms are moved into a synthesized block.
    #[test]
    fn word_span_maps_the_rewritten_text_back_to_the_file() {
        let vs = "#version 330 core\nlayout(location = 0) in vec3 aPos;\nuniform mat4 uMVP;\nuniform vec3 uColorX;\nvoid main() { gl_Position = uMVP * vec4(aPos, 1.0); }\n";
        let fs = "#version 330 core\nuniform vec3 uColorX;\nuniform vec3 uColor;\nout vec4 FragColor;\nvoid main() { FragColor = vec4(uColor + uColorX, 1.0); }\n";
        let mut db = SourceDb::new();
        let files = [
            ("a.vert", vs, Stage::Vertex),
            ("a.frag", fs, Stage::Fragment),
        ]
        .map(|(path, text, stage)| source::SourceFile {
            id: db.add(std::path::Path::new(path), text.to_string()),
            language: Language::Glsl,
            stage: Some(stage),
            binary: None,
        });
        let src = source::Program {
            name: "a".into(),
            files: files.to_vec(),
        };
        let (program, diags) = build(&db, &src);
        let program = program.unwrap_or_else(|| panic!("{diags:?}"));
        let fs_unit = program
            .units
            .iter()
            .find(|u| u.file == files[1].id)
            .expect("the fragment unit");
        assert_ne!(fs_unit.text, fs, "the test needs rewritten text");
        let whole = 0..fs_unit.text.len();
        let sp = fs_unit.word_span(whole.clone(), "uColor").expect("found");
        assert_eq!(sp.file, files[1].id);
        assert_eq!(&fs[sp.range.clone()], "uColor");
        assert_eq!(sp.range.start, fs.find("uColor;").unwrap());
        assert_eq!(fs_unit.word_span(whole.clone(), "uCol"), None);
        assert_eq!(fs_unit.word_span(0..fs_unit.text.len() + 1, "uColor"), None);
        let at = fs_unit.text.find("FragColor").unwrap();
        assert_eq!(
            fs_unit
                .word_span(at..fs_unit.text.len(), "uColor")
                .map(|s| s.range),
            {
                let user = fs.rfind("uColor +").unwrap();
                Some(user..user + 6)
            }
        );
    }
}
