//! Transpiling a validated program with naga's back ends.
//!
//! In: a [`front::Program`] and a [`Target`]. Out: [`Output`]s, text or SPIR-V words, named after
//! the source file and stage. Rules:
//! - WGSL: one module per source unit, all of its entry points; a pre-2022 WGSL file is written as
//!   the front end rewrote it (its own text in current WGSL, comments kept), not regenerated;
//! - GLSL: one file per entry point (`.vert`/`.frag`/`.comp`), version 330, 450 or 300 es;
//! - SPIR-V: one module per unit for Vulkan 1.0. naga's SPIR-V writer can flip `gl_Position.y`
//!   for Vulkan's y-down clip space; wgpu does not flip it back, so the default target is wgpu
//!   (no flip) and `flip_y` is for raw Vulkan consumers.
//!
//! Clip space is otherwise passed through: a GL shader keeps writing GL's depth range.

use crate::diagnostics::{Diagnostic, SourceDb};
use crate::front::Program;
use crate::source::Stage;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GlslVersion {
    Gl330,
    Gl450,
    Es300,
}

impl std::str::FromStr for GlslVersion {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "330" => Ok(GlslVersion::Gl330),
            "450" => Ok(GlslVersion::Gl450),
            "300es" | "300" => Ok(GlslVersion::Es300),
            _ => Err(format!("unknown GLSL version `{s}` (330, 450, 300es)")),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    Wgsl,
    Glsl(GlslVersion),
    SpirV { flip_y: bool },
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Content {
    Text(String),
    Binary(Vec<u32>),
}

#[derive(Debug, Clone)]
pub struct Output {
    /// A file name for this output: `<source stem>.<stage>.<ext>` or `<stem>.<stage>` for GLSL.
    pub file_name: String,
    pub stage: Option<Stage>,
    pub content: Content,
}

impl Output {
    pub fn bytes(&self) -> Vec<u8> {
        match &self.content {
            Content::Text(t) => t.clone().into_bytes(),
            Content::Binary(w) => w.iter().flat_map(|w| w.to_le_bytes()).collect(),
        }
    }
}

fn stem(db: &SourceDb, file: usize) -> String {
    db.path(file)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "shader".into())
}

fn unit_stage_suffix(unit: &crate::front::Unit) -> String {
    let stages: Vec<&str> = unit
        .module
        .entry_points
        .iter()
        .filter_map(|e| Stage::from_naga(e.stage))
        .map(Stage::glsl_extension)
        .collect();
    if stages.len() == 1 {
        format!(".{}", stages[0])
    } else {
        String::new()
    }
}

fn err(file: usize, what: &str, e: impl std::fmt::Display) -> Diagnostic {
    Diagnostic::error("transpile", format!("naga cannot write {what}: {e}")).in_file(file)
}

/// Writes every unit (or entry point, for GLSL) of `program` in `target`.
pub fn transpile(
    db: &SourceDb,
    program: &Program,
    target: Target,
) -> Result<Vec<Output>, Diagnostic> {
    let mut out = Vec::new();
    for unit in &program.units {
        let stem = stem(db, unit.file);
        match target {
            Target::Wgsl if unit.upgraded => out.push(Output {
                file_name: format!("{stem}{}.wgsl", unit_stage_suffix(unit)),
                stage: single_stage(unit),
                content: Content::Text(unit.text.clone()),
            }),
            Target::Wgsl => {
                let mut text = String::new();
                let mut w = naga::back::wgsl::Writer::new(
                    &mut text,
                    naga::back::wgsl::WriterFlags::empty(),
                );
                w.write(&unit.module, &unit.info)
                    .map_err(|e| err(unit.file, "WGSL", e))?;
                let stage = single_stage(unit);
                out.push(Output {
                    file_name: format!("{stem}{}.wgsl", unit_stage_suffix(unit)),
                    stage,
                    content: Content::Text(text),
                });
            }
            Target::SpirV { flip_y } => {
                let mut options = naga::back::spv::Options::default();
                options.flags.set(
                    naga::back::spv::WriterFlags::ADJUST_COORDINATE_SPACE,
                    flip_y,
                );
                options.lang_version = (1, 0);
                let words = naga::back::spv::write_vec(&unit.module, &unit.info, &options, None)
                    .map_err(|e| err(unit.file, "SPIR-V", e))?;
                out.push(Output {
                    file_name: format!("{stem}{}.spv", unit_stage_suffix(unit)),
                    stage: single_stage(unit),
                    content: Content::Binary(words),
                });
            }
            Target::Glsl(v) => {
                let version = match v {
                    GlslVersion::Gl330 => naga::back::glsl::Version::Desktop(330),
                    GlslVersion::Gl450 => naga::back::glsl::Version::Desktop(450),
                    GlslVersion::Es300 => naga::back::glsl::Version::Embedded {
                        version: 300,
                        is_webgl: false,
                    },
                };
                let options = naga::back::glsl::Options {
                    version,
                    writer_flags: naga::back::glsl::WriterFlags::empty(),
                    ..Default::default()
                };
                for ep in &unit.module.entry_points {
                    let Some(stage) = Stage::from_naga(ep.stage) else {
                        continue;
                    };
                    let pipeline = naga::back::glsl::PipelineOptions {
                        shader_stage: ep.stage,
                        entry_point: ep.name.clone(),
                        multiview: None,
                    };
                    let mut text = String::new();
                    let mut w = naga::back::glsl::Writer::new(
                        &mut text,
                        &unit.module,
                        &unit.info,
                        &options,
                        &pipeline,
                        naga::proc::BoundsCheckPolicies::default(),
                    )
                    .map_err(|e| err(unit.file, "GLSL", e))?;
                    w.write().map_err(|e| err(unit.file, "GLSL", e))?;
                    let many = unit
                        .module
                        .entry_points
                        .iter()
                        .filter(|e| e.stage == ep.stage)
                        .count()
                        > 1;
                    let name = if many {
                        format!("{stem}.{}.{}", ep.name, stage.glsl_extension())
                    } else {
                        format!("{stem}.{}", stage.glsl_extension())
                    };
                    out.push(Output {
                        file_name: name,
                        stage: Some(stage),
                        content: Content::Text(text),
                    });
                }
            }
        }
    }
    Ok(out)
}

fn single_stage(unit: &crate::front::Unit) -> Option<Stage> {
    let mut stages = unit
        .module
        .entry_points
        .iter()
        .filter_map(|e| Stage::from_naga(e.stage));
    let first = stages.next();
    if stages.next().is_some() {
        None
    } else {
        first
    }
}
