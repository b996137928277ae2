//! Gradescope autograder bundles: what `shadecheck autograder init` writes.
//!
//! In: a [`Bundle`]: the reference (a program folder or a folder of `<scene>.png` images), and
//! optionally a scenes folder, a binding profile, a grade config, the `shadecheck` binary to ship
//! and the grade settings (time limit, framebuffer size, binding, visibility). Out: a folder laid
//! out as Gradescope's `/autograder/source` (the zip's root), and the zip of it:
//!
//! ```text
//! setup.sh         run once, as root, when Gradescope builds the image: installs lavapipe and the
//!                  Vulkan loader with apt where missing, then grades the reference against itself
//! run_autograder   run once per submission: grades $AUTOGRADER_ROOT/submission (default
//!                  /autograder) and writes $AUTOGRADER_ROOT/results/results.json
//! bin/shadecheck   the binary (a copy of --binary)
//! reference/       the reference's files
//! scenes/          the scenes folder (only with --scenes)
//! profile.toml     the binding profile (only with --profile)
//! grade.toml       thresholds and penalties (only with --config)
//! ```
//!
//! Rules: the folder must be new or empty (nothing is overwritten); the copied folders keep
//! their regular files and subfolders (a link is copied as what it points to: they are the
//! course staff's files); the zip holds exactly the folder's files, scripts and the binary with
//! mode 0755, the rest 0644, named with `/`, in sorted order. The scripts contain no path of the
//! machine that wrote them: everything is relative to `$AUTOGRADER_ROOT/source`, and the
//! settings are fixed words and numbers. What the student sees is `grade --gradescope
//! --gradescope-html` ([`crate::grade::gradescope::results_for`]).

use std::io::Write;
use std::path::{Path, PathBuf};

/// Where the shipped binary goes in the bundle.
pub(crate) const BINARY: &str = "bin/shadecheck";

/// What goes into a bundle.
#[derive(Debug, Clone)]
pub struct Bundle {
    pub reference: PathBuf,
    pub scenes: Option<PathBuf>,
    pub profile: Option<PathBuf>,
    pub config: Option<PathBuf>,
    /// The `shadecheck` executable to ship: Linux x86-64 ([`not_linux_x86_64`]).
    pub binary: PathBuf,
    pub settings: Settings,
}

/// The `grade` options `run_autograder` passes (only fixed words and numbers).
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Per submission, seconds.
    pub timeout_s: f64,
    /// Framebuffer override, `[width, height]`.
    pub size: Option<[u32; 2]>,
    /// `grade --bind roles` instead of the course's names.
    pub bind_roles: bool,
    /// Gradescope's `visibility` (one of `grade::gradescope::VISIBILITIES`).
    pub visibility: Option<String>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            timeout_s: crate::grade::DEFAULT_TIMEOUT_S,
            size: None,
            bind_roles: false,
            visibility: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum AutograderError {
    #[error("{} exists and is not empty: give a new or empty folder", .0.display())]
    NotEmpty(PathBuf),
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write the zip {}: {source}", path.display())]
    Zip {
        path: PathBuf,
        #[source]
        source: zip::result::ZipError,
    },
    #[error("{0}")]
    Usage(String),
}

/// Files over this size are refused when copied into a bundle (a reference, scenes, an OBJ):
/// the binary is the only large file.
pub(crate) const MAX_COPIED_BYTES: u64 = 64 << 20;
/// Files copied from one folder, at most.
pub(crate) const MAX_COPIED_FILES: usize = 4096;

fn write_file(path: &Path, bytes: &[u8], mode: u32) -> Result<(), AutograderError> {
    let err = |source| AutograderError::Write {
        path: path.to_path_buf(),
        source,
    };
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(err)?;
    }
    std::fs::write(path, bytes).map_err(err)?;
    set_mode(path, mode).map_err(err)
}

#[cfg(unix)]
fn set_mode(path: &Path, mode: u32) -> std::io::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode))
}

#[cfg(not(unix))]
fn set_mode(_: &Path, _: u32) -> std::io::Result<()> {
    Ok(())
}

/// Copies one regular file; `limited`: refused over [`MAX_COPIED_BYTES`] (everything but the
/// binary).
fn copy_file(from: &Path, to: &Path, mode: u32, limited: bool) -> Result<(), AutograderError> {
    let meta = std::fs::metadata(from).map_err(|source| AutograderError::Read {
        path: from.to_path_buf(),
        source,
    })?;
    if !meta.is_file() {
        return Err(AutograderError::Usage(format!(
            "{} is not a regular file",
            from.display()
        )));
    }
    if limited && meta.len() > MAX_COPIED_BYTES {
        return Err(AutograderError::Usage(format!(
            "{} is over {} MiB",
            from.display(),
            MAX_COPIED_BYTES >> 20
        )));
    }
    let bytes = std::fs::read(from).map_err(|source| AutograderError::Read {
        path: from.to_path_buf(),
        source,
    })?;
    write_file(to, &bytes, mode)
}

/// Copies the regular files and subfolders of `from` (hidden ones skipped) into `to`.
fn copy_tree(from: &Path, to: &Path, count: &mut usize) -> Result<(), AutograderError> {
    let entries = std::fs::read_dir(from).map_err(|source| AutograderError::Read {
        path: from.to_path_buf(),
        source,
    })?;
    let mut entries: Vec<_> = entries.filter_map(|e| e.ok()).collect();
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let name = e.file_name();
        if name.to_string_lossy().starts_with('.') {
            continue;
        }
        let path = e.path();
        if path.is_dir() {
            copy_tree(&path, &to.join(&name), count)?;
        } else if path.is_file() {
            *count += 1;
            if *count > MAX_COPIED_FILES {
                return Err(AutograderError::Usage(format!(
                    "{} holds more than {MAX_COPIED_FILES} files",
                    from.display()
                )));
            }
            copy_file(&path, &to.join(&name), 0o644, true)?;
        }
    }
    Ok(())
}

/// `setup.sh`: what Gradescope runs once when it builds the image.
pub(crate) fn setup_script(b: &Bundle) -> String {
    let reference_is_program = crate::source::shader_files_in(&b.reference, &Default::default())
        .is_ok_and(|f| !f.is_empty());
    let smoke = if reference_is_program {
        format!(
            r#"
# Smoke test: grade the reference against itself, so a broken renderer fails the image build
# (with its message in Gradescope's build log) instead of every student's submission.
check="$(mktemp -d)"
"$SRC/{BINARY}" grade "$SRC/reference" --reference "$SRC/reference" --out "$check/out" \
    --jobs 1 {}
rm -rf "$check"
echo "setup: the reference grades against itself: the renderer works"
"#,
            grade_flags(b, "$SRC").join(" ")
        )
    } else {
        "\n# (The reference is a folder of images: there is no program to smoke-test with.)\n"
            .to_string()
    };
    format!(
        r#"#!/usr/bin/env bash
# Written by `shadecheck autograder init` (shadecheck {version}).
# Gradescope runs this once, as root, from the unpacked autograder zip (/autograder/source)
# when it builds the autograder image (Ubuntu). It installs what the renderer needs where it is
# missing and checks that the shipped binary runs and renders.
set -euo pipefail
SRC="$(cd "$(dirname "${{BASH_SOURCE[0]}}")" && pwd)"

# lavapipe (Mesa's software Vulkan driver: Gradescope has no GPU) and the Vulkan loader.
missing=()
if ! ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1 && ! ls /etc/vulkan/icd.d/*.json >/dev/null 2>&1; then
  missing+=(mesa-vulkan-drivers)
fi
if ! ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1'; then
  missing+=(libvulkan1)
fi
if [ ${{#missing[@]}} -gt 0 ]; then
  echo "setup: installing ${{missing[*]}}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update
  apt-get install -y --no-install-recommends "${{missing[@]}}"
fi

# The shipped binary (Linux x86-64, needs glibc 2.35 or later: Ubuntu 22.04 or later).
chmod 0755 "$SRC/{BINARY}" "$SRC/run_autograder"
"$SRC/{BINARY}" --version
{smoke}"#,
        version = env!("CARGO_PKG_VERSION"),
    )
}

/// The `grade` flags both scripts pass, with the bundle's files under `src` (a shell word).
fn grade_flags(b: &Bundle, src: &str) -> Vec<String> {
    let s = &b.settings;
    let mut f = Vec::new();
    if b.scenes.is_some() {
        f.push(format!("--scenes \"{src}/scenes\""));
    }
    if b.profile.is_some() {
        f.push(format!("--profile \"{src}/profile.toml\""));
    }
    if b.config.is_some() {
        f.push(format!("--config \"{src}/grade.toml\""));
    }
    f.push(format!("--timeout {}", s.timeout_s));
    if let Some([w, h]) = s.size {
        f.push(format!("--size {w}x{h}"));
    }
    if s.bind_roles {
        f.push("--bind roles".into());
    }
    f
}

/// Why `head` (the first bytes of a file) is not a Linux x86-64 executable, the only kind
/// Gradescope's images run; `None` when it is one (ELF, 64-bit, little-endian, x86-64).
pub fn not_linux_x86_64(head: &[u8]) -> Option<&'static str> {
    if head.len() < 20 || &head[..4] != b"\x7fELF" {
        return Some("not an ELF executable (a macOS or Windows build, or a script?)");
    }
    if head[4] != 2 || head[5] != 1 {
        return Some("not a 64-bit little-endian ELF executable");
    }
    if u16::from_le_bytes([head[18], head[19]]) != 0x3e {
        return Some("an ELF executable for another processor than x86-64");
    }
    None
}

/// The `grade` flags `run_autograder` and `setup.sh` pass that an older `shadecheck` may lack:
/// the shipped binary's `grade --help` must list each (checked by `autograder init`).
pub fn required_grade_flags(b: &Bundle) -> Vec<&'static str> {
    let mut f = vec!["--gradescope", "--gradescope-html"];
    if b.settings.visibility.is_some() {
        f.push("--gradescope-visibility");
    }
    if b.profile.is_some() {
        f.push("--profile");
    }
    if b.scenes.is_some() {
        f.push("--scenes");
    }
    if b.config.is_some() {
        f.push("--config");
    }
    if b.settings.size.is_some() {
        f.push("--size");
    }
    if b.settings.bind_roles {
        f.push("--bind");
    }
    f
}

/// `run_autograder`: what Gradescope runs for each submission.
pub(crate) fn run_script(b: &Bundle) -> String {
    let mut student = vec!["--gradescope-html".to_string()];
    if let Some(v) = &b.settings.visibility {
        student.push(format!("--gradescope-visibility {v}"));
    }
    format!(
        r#"#!/usr/bin/env bash
# Written by `shadecheck autograder init` (shadecheck {version}).
# Gradescope runs this once per submission, from /autograder. It grades the student's files in
# $ROOT/submission against the reference in $ROOT/source and writes $ROOT/results/results.json,
# the only thing the student sees. AUTOGRADER_ROOT moves the root (for testing the bundle).
set -uo pipefail
ROOT="${{AUTOGRADER_ROOT:-/autograder}}"
SRC="$ROOT/source"
RESULTS="$ROOT/results"
mkdir -p "$RESULTS"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# When grading itself fails (not the student's program), the student gets a score of 0 and a
# sentence without details; the details are in Gradescope's stdout, which students do not see
# unless the assignment shows it.
broken() {{
  printf '%s\n' '{{"score": 0.0, "output": "The autograder could not grade this submission (a problem on the course staff'"'"'s side, not in your program): please tell the course staff.", "tests": []}}' >"$RESULTS/results.json"
  exit 1
}}

# >>> grade
"$SRC/{BINARY}" grade "$ROOT/submission" --reference "$SRC/reference" --out "$work/out" \
    --gradescope "$RESULTS/results.json" {student} {flags}
# <<< grade
code=$?
# 0: every scene passed, 1: some did not (both graded); 2 or a signal: grading failed.
if [ "$code" -gt 1 ] || [ ! -s "$RESULTS/results.json" ]; then
  echo "run_autograder: shadecheck grade exited with $code" >&2
  broken
fi
exit 0
"#,
        version = env!("CARGO_PKG_VERSION"),
        student = student.join(" "),
        flags = grade_flags(b, "$SRC").join(" "),
    )
}

/// Writes the bundle's folder (see the module documentation); returns its files, relative, sorted.
pub fn write(dir: &Path, b: &Bundle) -> Result<Vec<String>, AutograderError> {
    if dir.exists() {
        let mut entries = std::fs::read_dir(dir).map_err(|source| AutograderError::Read {
            path: dir.to_path_buf(),
            source,
        })?;
        if entries.next().is_some() {
            return Err(AutograderError::NotEmpty(dir.to_path_buf()));
        }
    }
    if let Some(v) = &b.settings.visibility {
        if !crate::grade::gradescope::VISIBILITIES.contains(&v.as_str()) {
            return Err(AutograderError::Usage(format!(
                "visibility `{v}`: expected one of {}",
                crate::grade::gradescope::VISIBILITIES.join(", ")
            )));
        }
    }
    if !(b.settings.timeout_s > 0.0 && b.settings.timeout_s.is_finite()) {
        return Err(AutograderError::Usage(
            "the time limit must be a positive number of seconds".into(),
        ));
    }
    let mut count = 0;
    copy_tree(&b.reference, &dir.join("reference"), &mut count)?;
    if let Some(s) = &b.scenes {
        let mut count = 0;
        copy_tree(s, &dir.join("scenes"), &mut count)?;
    }
    if let Some(p) = &b.profile {
        copy_file(p, &dir.join("profile.toml"), 0o644, true)?;
    }
    if let Some(c) = &b.config {
        copy_file(c, &dir.join("grade.toml"), 0o644, true)?;
    }
    copy_file(&b.binary, &dir.join(BINARY), 0o755, false)?;
    write_file(&dir.join("setup.sh"), setup_script(b).as_bytes(), 0o755)?;
    write_file(&dir.join("run_autograder"), run_script(b).as_bytes(), 0o755)?;
    let mut files = Vec::new();
    list(dir, "", &mut files)?;
    files.sort();
    Ok(files)
}

fn list(dir: &Path, prefix: &str, out: &mut Vec<String>) -> Result<(), AutograderError> {
    let entries = std::fs::read_dir(dir).map_err(|source| AutograderError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    for e in entries.filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().into_owned();
        let rel = format!("{prefix}{name}");
        let path = e.path();
        if path.is_dir() {
            list(&path, &format!("{rel}/"), out)?;
        } else {
            out.push(rel);
        }
    }
    Ok(())
}

/// Zips the bundle folder's `files` (as [`write`] returned them) into `zip_path`, the files at
/// the zip's root as Gradescope wants them.
pub fn zip(dir: &Path, files: &[String], zip_path: &Path) -> Result<(), AutograderError> {
    let zip_err = |source| AutograderError::Zip {
        path: zip_path.to_path_buf(),
        source,
    };
    let tmp = zip_path.with_extension("zip.tmp");
    let file = std::fs::File::create(&tmp).map_err(|source| AutograderError::Write {
        path: tmp.clone(),
        source,
    })?;
    let mut w = zip::ZipWriter::new(file);
    for rel in files {
        let executable = rel == BINARY || rel == "setup.sh" || rel == "run_autograder";
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .unix_permissions(if executable { 0o755 } else { 0o644 })
            .large_file(false);
        let path = dir.join(rel);
        let bytes = std::fs::read(&path).map_err(|source| AutograderError::Read {
            path: path.clone(),
            source,
        })?;
        w.start_file(rel.as_str(), options).map_err(zip_err)?;
        w.write_all(&bytes)
            .map_err(|source| AutograderError::Write {
                path: tmp.clone(),
                source,
            })?;
    }
    w.finish().map_err(zip_err)?;
    std::fs::rename(&tmp, zip_path).map_err(|source| AutograderError::Write {
        path: zip_path.to_path_buf(),
        source,
    })
}
