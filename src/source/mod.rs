//! Loading shader files into programs.
//!
//! In: paths from the command line (files or directories). Out: [`Program`]s of [`SourceFile`]s
//! whose text sits in a [`SourceDb`], plus diagnostics for what could not be read.
//! Rules: the stage comes from the extension (`.vert`/`.vs` vertex, `.frag`/`.fs` fragment,
//! `.comp` compute, `.glsl` needs `--stage`), `.wgsl` holds all its entry points, `.spv` is binary
//! SPIR-V. A directory is one program made of every shader file directly inside it (a homework
//! submission such as `hw2/shader.vs` + `hw2/shader.fs`); files named on the command line together
//! form one program. Files over [`MAX_FILE_BYTES`] are refused before parsing, so a huge input
//! answers at once.

pub mod guard;

use std::path::{Path, PathBuf};

use crate::diagnostics::{Diagnostic, FileId, SourceDb};

/// Shader sources larger than this are refused (the biggest course shader is a few KiB).
pub(crate) const MAX_FILE_BYTES: u64 = 4 << 20;

/// The shading language of a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Language {
    Glsl,
    Wgsl,
    SpirV,
}

/// A pipeline stage, as the extension or `--stage` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Stage {
    Vertex,
    Fragment,
    Compute,
}

impl Stage {
    pub(crate) fn to_naga(self) -> naga::ShaderStage {
        match self {
            Stage::Vertex => naga::ShaderStage::Vertex,
            Stage::Fragment => naga::ShaderStage::Fragment,
            Stage::Compute => naga::ShaderStage::Compute,
        }
    }
    pub(crate) fn from_naga(s: naga::ShaderStage) -> Option<Self> {
        match s {
            naga::ShaderStage::Vertex => Some(Stage::Vertex),
            naga::ShaderStage::Fragment => Some(Stage::Fragment),
            naga::ShaderStage::Compute => Some(Stage::Compute),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Stage::Vertex => "vertex",
            Stage::Fragment => "fragment",
            Stage::Compute => "compute",
        }
    }
    /// The extension glslangValidator and our GLSL writer use for this stage.
    pub(crate) fn glsl_extension(self) -> &'static str {
        match self {
            Stage::Vertex => "vert",
            Stage::Fragment => "frag",
            Stage::Compute => "comp",
        }
    }
}

impl std::str::FromStr for Stage {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "vertex" | "vert" | "vs" => Ok(Stage::Vertex),
            "fragment" | "frag" | "fs" => Ok(Stage::Fragment),
            "compute" | "comp" => Ok(Stage::Compute),
            _ => Err(format!("unknown stage `{s}` (vertex, fragment, compute)")),
        }
    }
}

/// The raw contents of a file; SPIR-V stays binary, the rest is UTF-8 text in the [`SourceDb`].
#[derive(Debug, Clone)]
pub struct SourceFile {
    pub id: FileId,
    pub language: Language,
    /// For GLSL: the one stage of the file. WGSL and SPIR-V say it per entry point.
    pub stage: Option<Stage>,
    /// SPIR-V words as read (text files keep their text in the [`SourceDb`]).
    pub binary: Option<Vec<u8>>,
}

/// Files that are linked together: a vertex and a fragment stage, or a WGSL module.
#[derive(Debug, Clone)]
pub struct Program {
    /// A display name: the directory, or the first file.
    pub name: String,
    pub files: Vec<SourceFile>,
}

/// What the loader is told besides paths.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Stage for `.glsl` files (and any GLSL file whose extension says nothing).
    pub stage: Option<Stage>,
    /// What to do with a file in a folder that is a link to a file outside that folder.
    pub links: Links,
}

/// The policy for a symbolic link inside a program folder whose target lies outside the folder.
/// A link inside the folder (`shader.fs -> phong.fs`) is always read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Links {
    /// Read it, with a `link-outside` warning naming the target (check, lint, render: the user
    /// named the folder and may mean it).
    #[default]
    Warn,
    /// Refuse it without reading or naming the target (grading: a submission is judged on its own
    /// files, and what a student sees must not echo the grader's).
    Refuse,
}

/// Where a folder's entry really lives, when it is a link leading out of the folder.
enum Containment {
    Inside,
    /// A link whose target is outside `dir` (canonical target, when it resolves).
    Outside(Option<PathBuf>),
}

fn containment(dir_canonical: Option<&Path>, file: &Path) -> Containment {
    let is_link = std::fs::symlink_metadata(file).is_ok_and(|m| m.file_type().is_symlink());
    if !is_link {
        return Containment::Inside;
    }
    match (dir_canonical, file.canonicalize()) {
        (Some(dir), Ok(target)) if target.starts_with(dir) => Containment::Inside,
        (_, Ok(target)) => Containment::Outside(Some(target)),
        (_, Err(_)) => Containment::Outside(None),
    }
}

/// The file name alone, for messages a student may see.
fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// Classifies a path by its extension. `None`: not a shader file.
pub fn classify(path: &Path, opts: &LoadOptions) -> Option<(Language, Option<Stage>)> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    Some(match ext.as_str() {
        "vert" | "vs" => (Language::Glsl, Some(Stage::Vertex)),
        "frag" | "fs" => (Language::Glsl, Some(Stage::Fragment)),
        "comp" => (Language::Glsl, Some(Stage::Compute)),
        // `name.vs.glsl`, `name.frag.glsl` (the SuperBible's naming): the inner extension.
        "glsl" => {
            let inner = path
                .file_stem()
                .and_then(|s| Path::new(s).extension())
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase);
            let stage = match inner.as_deref() {
                Some("vert" | "vs" | "vertex") => Some(Stage::Vertex),
                Some("frag" | "fs" | "fragment") => Some(Stage::Fragment),
                Some("comp" | "cs") => Some(Stage::Compute),
                _ => None,
            };
            (Language::Glsl, opts.stage.or(stage))
        }
        "wgsl" => (Language::Wgsl, None),
        "spv" => (Language::SpirV, None),
        _ => return None,
    })
}

/// Reads one file into the database. Errors are diagnostics (code `io`, `too-large`, `encoding`,
/// `stage`) so a batch can keep going.
pub(crate) fn load_file(
    db: &mut SourceDb,
    path: &Path,
    opts: &LoadOptions,
) -> Result<SourceFile, Diagnostic> {
    let Some((language, stage)) = classify(path, opts) else {
        return Err(Diagnostic::error(
            "io",
            format!(
                "`{}` is not a shader file (expected .vert .vs .frag .fs .comp .glsl .wgsl .spv)",
                path.display()
            ),
        )
        .at_path(path));
    };
    let meta = std::fs::metadata(path).map_err(|e| {
        Diagnostic::error("io", format!("cannot read `{}`: {e}", path.display())).at_path(path)
    })?;
    if meta.is_dir() {
        return Err(
            Diagnostic::error("io", format!("`{}` is a directory", path.display())).at_path(path),
        );
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(Diagnostic::error(
            "too-large",
            format!(
                "`{}` is {} bytes; shader files over {} bytes are refused",
                path.display(),
                meta.len(),
                MAX_FILE_BYTES
            ),
        )
        .at_path(path));
    }
    let bytes = std::fs::read(path).map_err(|e| {
        Diagnostic::error("io", format!("cannot read `{}`: {e}", path.display())).at_path(path)
    })?;
    if language == Language::SpirV {
        let id = db.add(path, String::new());
        return Ok(SourceFile {
            id,
            language,
            stage: None,
            binary: Some(bytes),
        });
    }
    let text = match String::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            let at = e.utf8_error().valid_up_to();
            let text = String::from_utf8_lossy(e.as_bytes()).into_owned();
            let id = db.add(path, text);
            let (line, col) = db.line_col(id, at);
            return Err(Diagnostic::error(
                "encoding",
                format!(
                    "`{}` is not UTF-8 text (invalid byte at line {line}, column {col})",
                    path.display()
                ),
            )
            .with_span(crate::diagnostics::Span::new(id, at..at + 1), "not UTF-8"));
        }
    };
    let id = db.add(path, text);
    guard::check(id, db.text(id))?;
    if language == Language::Glsl && stage.is_none() {
        return Err(Diagnostic::error(
            "stage",
            format!(
                "cannot tell the stage of `{}` from its extension",
                path.display()
            ),
        )
        .in_file(id)
        .with_help("pass --stage vertex|fragment|compute, or name it .vert/.frag/.comp"));
    }
    Ok(SourceFile {
        id,
        language,
        stage,
        binary: None,
    })
}

/// Shader files directly inside `dir`, sorted by name so runs are reproducible.
pub(crate) fn shader_files_in(dir: &Path, opts: &LoadOptions) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        // `._name.fs` is macOS's AppleDouble metadata beside `name.fs` (zips made in Finder carry
        // them), never a shader.
        let apple_double = path
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with("._"));
        if path.is_file() && !apple_double && classify(&path, opts).is_some() {
            out.push(path);
        }
    }
    out.sort();
    Ok(out)
}

/// Groups command-line paths into programs: each directory is one program; the loose files named
/// together are one more. Unreadable paths become diagnostics beside the programs that did load.
pub fn load_programs(
    db: &mut SourceDb,
    paths: &[PathBuf],
    opts: &LoadOptions,
) -> (Vec<Program>, Vec<Diagnostic>) {
    let mut programs = Vec::new();
    let mut diags = Vec::new();
    let mut loose = Vec::new();
    for path in paths {
        if path.is_dir() {
            match shader_files_in(path, opts) {
                Ok(files) if files.is_empty() => diags.push(
                    Diagnostic::error(
                        "io",
                        format!("no shader files in directory `{}`", path.display()),
                    )
                    .at_path(path)
                    .with_help("shader files end in .vert .vs .frag .fs .comp .glsl .wgsl or .spv"),
                ),
                Ok(files) => {
                    let mut program = Program {
                        name: path.display().to_string(),
                        files: Vec::new(),
                    };
                    let dir_canonical = path.canonicalize().ok();
                    for f in files {
                        if let Containment::Outside(target) =
                            containment(dir_canonical.as_deref(), &f)
                        {
                            if opts.links == Links::Refuse {
                                diags.push(
                                    Diagnostic::error(
                                        "link-outside",
                                        format!(
                                            "`{}` is a link to a file outside the submission; \
                                             it was not read",
                                            file_name(&f)
                                        ),
                                    )
                                    .with_help("submit the shader file itself, not a link"),
                                );
                                continue;
                            }
                            let to = target
                                .map(|t| format!("`{}`", t.display()))
                                .unwrap_or_else(|| "a missing file".into());
                            diags.push(Diagnostic::warning(
                                "link-outside",
                                format!(
                                    "`{}` is a link to {to}, outside `{}`; read through the link",
                                    f.display(),
                                    path.display()
                                ),
                            ));
                        }
                        match load_file(db, &f, opts) {
                            Ok(sf) => program.files.push(sf),
                            Err(d) => diags.push(d),
                        }
                    }
                    if !program.files.is_empty() {
                        programs.push(program);
                    }
                }
                Err(e) => diags.push(
                    Diagnostic::error(
                        "io",
                        format!("cannot read directory `{}`: {e}", path.display()),
                    )
                    .at_path(path),
                ),
            }
        } else {
            match load_file(db, path, opts) {
                Ok(sf) => loose.push(sf),
                Err(d) => diags.push(d),
            }
        }
    }
    if !loose.is_empty() {
        let name = db.path(loose[0].id).display().to_string();
        programs.push(Program { name, files: loose });
    }
    (programs, diags)
}
