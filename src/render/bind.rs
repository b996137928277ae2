//! Binding: a validated program plus a scene and a profile in, the bytes of every uniform buffer
//! and the vertex layout out, or `unbound-uniform` / `uniform-type` / `unbound-attribute` errors.
//!
//! Rules: driven by reflection, so only what the shader declares is computed; a name the profile
//! does not know is an error with a did-you-mean; a declared light the scene lacks is bound as
//! zeros with a note, and a scene light no uniform reads is a note. Course GLSL multiplies by
//! `glm::perspective` (depth in [-1, 1]); wgpu clips depth to [0, 1], so the remap
//! `z' = (z + w) / 2` is folded into the projection uniforms (`projMatrix`, `MVP`): a GL program
//! draws the image GL draws, and a WGSL program gets exactly `perspective_rh`, the projection
//! wgpu expects. A shader that reads `projMatrix` for anything but `gl_Position` sees the remap.

use glam::{Mat4, Vec3};

use super::profile::{Attribute, Profile, Quantity};
use crate::diagnostics::{Diagnostic, Span};
use crate::front::Program;
use crate::reflect::did_you_mean;
use crate::scene::{Light, Scene};
use crate::source::{Language, Stage};

/// One uniform buffer's contents.
#[derive(Debug, Clone)]
pub struct UniformBuffer {
    pub group: u32,
    pub binding: u32,
    pub data: Vec<u8>,
}

/// A vertex input the mesh feeds.
#[derive(Debug, Clone, Copy)]
pub struct VertexInput {
    pub location: u32,
    pub attribute: Attribute,
    /// Components the shader declares (3 or 4); the buffer always holds 3.
    pub components: u8,
}

/// A program with everything it reads resolved against a scene.
#[derive(Debug)]
pub struct Bound<'p> {
    pub program: &'p Program,
    pub buffers: Vec<UniformBuffer>,
    pub vertex_inputs: Vec<VertexInput>,
    /// Which quantities were bound, by uniform name (for lint probes and reports).
    pub bound: Vec<(String, Quantity)>,
    pub notes: Vec<Diagnostic>,
}

/// wgpu's clip space from GL's: `z' = 0.5 z + 0.5 w`.
pub fn gl_to_wgpu_depth() -> Mat4 {
    Mat4::from_cols_array(&[
        1.0, 0.0, 0.0, 0.0, //
        0.0, 1.0, 0.0, 0.0, //
        0.0, 0.0, 0.5, 0.0, //
        0.0, 0.0, 0.5, 1.0,
    ])
}

#[derive(Debug, Clone, Copy)]
enum Value {
    Mat4(Mat4),
    Vec3(Vec3, f32),
    F32(f32),
}

fn first_light<'a, T>(
    scene: &'a Scene,
    pick: impl Fn(&'a Light) -> Option<&'a T>,
) -> Option<&'a T> {
    scene.lights.iter().find_map(pick)
}

/// The value of a quantity for this scene; `None` when the scene has no such light.
fn value(q: Quantity, scene: &Scene) -> Option<Value> {
    use Quantity::*;
    let proj = gl_to_wgpu_depth() * scene.proj_matrix();
    let dir = first_light(scene, |l| {
        if let Light::Directional(d) = l {
            Some(d)
        } else {
            None
        }
    });
    let point = first_light(scene, |l| {
        if let Light::Point(p) = l {
            Some(p)
        } else {
            None
        }
    });
    let spot = first_light(scene, |l| {
        if let Light::Spot(s) = l {
            Some(s)
        } else {
            None
        }
    });
    let m = &scene.material;
    Some(match q {
        World => Value::Mat4(scene.world_matrix()),
        View => Value::Mat4(scene.view_matrix()),
        Proj => Value::Mat4(proj),
        Mvp => Value::Mat4(proj * scene.view_matrix() * scene.world_matrix()),
        NormalMatrix => Value::Mat4(scene.normal_matrix()),
        WorldNormalMatrix => Value::Mat4(scene.world_normal_matrix()),
        Ka => Value::Vec3(m.ka, 0.0),
        Kd => Value::Vec3(m.kd, 0.0),
        Ks => Value::Vec3(m.ks, 0.0),
        Ns => Value::F32(m.ns),
        Ambient => Value::Vec3(scene.ambient, 0.0),
        DirLightDir => Value::Vec3(dir?.direction, 0.0),
        DirLightRadiance => Value::Vec3(dir?.radiance, 0.0),
        PointLightPos => Value::Vec3(point?.position, 1.0),
        PointLightIntensity => Value::Vec3(point?.intensity, 0.0),
        FillColor => Value::Vec3(
            point.map_or(Vec3::ONE, |p| p.intensity.normalize_or(Vec3::ONE)),
            0.0,
        ),
        SpotLightPos => Value::Vec3(spot?.position, 1.0),
        SpotLightDir => Value::Vec3(spot?.direction, 0.0),
        SpotLightIntensity => Value::Vec3(spot?.intensity, 0.0),
        SpotLightTotalWidth => Value::F32(spot?.total_width_deg),
        SpotLightFalloffStart => Value::F32(spot?.falloff_start_deg),
        CameraPos => Value::Vec3(scene.camera.position, 1.0),
    })
}

fn zero_of(q: Quantity) -> Value {
    use Quantity::*;
    match q {
        Ns | SpotLightTotalWidth | SpotLightFalloffStart => Value::F32(0.0),
        World | View | Proj | Mvp | NormalMatrix | WorldNormalMatrix => Value::Mat4(Mat4::ZERO),
        _ => Value::Vec3(Vec3::ZERO, 0.0),
    }
}

fn put_f32s(data: &mut Vec<u8>, offset: usize, values: &[f32]) {
    let end = offset + values.len() * 4;
    if data.len() < end {
        data.resize(end, 0);
    }
    for (i, v) in values.iter().enumerate() {
        data[offset + i * 4..offset + i * 4 + 4].copy_from_slice(&v.to_le_bytes());
    }
}

/// Writes `v` as the IR type `ty` at `offset`; `Err` names the type the shader declared instead.
fn write(
    data: &mut Vec<u8>,
    offset: usize,
    ty: &naga::TypeInner,
    v: Value,
) -> Result<(), &'static str> {
    use naga::{ScalarKind::Float, TypeInner as T, VectorSize as S};
    match (ty, v) {
        (T::Scalar(s), Value::F32(x)) if s.kind == Float && s.width == 4 => {
            put_f32s(data, offset, &[x])
        }
        (
            T::Vector {
                size: S::Tri,
                scalar,
            },
            Value::Vec3(x, _),
        ) if scalar.kind == Float => put_f32s(data, offset, &x.to_array()),
        (
            T::Vector {
                size: S::Quad,
                scalar,
            },
            Value::Vec3(x, w),
        ) if scalar.kind == Float => put_f32s(data, offset, &x.extend(w).to_array()),
        (
            T::Matrix {
                columns: S::Quad,
                rows: S::Quad,
                ..
            },
            Value::Mat4(m),
        ) => put_f32s(data, offset, &m.to_cols_array()),
        (
            T::Matrix {
                columns: S::Tri,
                rows: S::Tri,
                ..
            },
            Value::Mat4(m),
        ) => {
            // mat3 columns are vec3s with a 16-byte stride, in std140, std430 and WGSL alike.
            for c in 0..3 {
                put_f32s(data, offset + c * 16, &m.col(c).truncate().to_array());
            }
        }
        (_, Value::F32(_)) => return Err("float"),
        (_, Value::Vec3(..)) => return Err("vec3"),
        (_, Value::Mat4(_)) => return Err("mat4 (or mat3)"),
    }
    Ok(())
}

/// Where a struct member's name is written, inside the struct's declaration.
fn member_span(
    program: &Program,
    unit: usize,
    ty: naga::Handle<naga::Type>,
    name: &str,
) -> Option<Span> {
    let u = &program.units[unit];
    let r = u.module.types.get_span(ty).to_range()?;
    let text = u.text.get(r.clone())?;
    let at = text
        .match_indices(name)
        .find(|(i, _)| {
            let before = text[..*i].chars().next_back();
            let after = text[i + name.len()..].chars().next();
            !before.is_some_and(|c| c.is_alphanumeric() || c == '_')
                && !after.is_some_and(|c| c.is_alphanumeric() || c == '_')
        })?
        .0;
    u.map.map(r.start + at..r.start + at + name.len())
}

fn decl_span(
    program: &Program,
    unit: usize,
    name: &str,
    ty: naga::Handle<naga::Type>,
) -> Option<Span> {
    if let Some(block) = &program.default_block {
        if let Some(m) = block.members.iter().find(|m| m.name == name) {
            return Some(m.decl.clone());
        }
    }
    member_span(program, unit, ty, name)
}

/// A failed [`bind`]'s diagnostics as one line, for errors that carry text.
pub fn messages(diagnostics: &[Diagnostic]) -> String {
    if diagnostics.is_empty() {
        return "the program does not bind".into();
    }
    diagnostics
        .iter()
        .map(|d| d.message.clone())
        .collect::<Vec<_>>()
        .join("; ")
}

/// Resolves every uniform and vertex input of `program` against `scene`.
pub fn bind<'p>(
    program: &'p Program,
    scene: &Scene,
    profile: &Profile,
) -> Result<Bound<'p>, Vec<Diagnostic>> {
    let mut errors = Vec::new();
    let mut notes = Vec::new();
    let mut buffers: Vec<UniformBuffer> = Vec::new();
    let mut bound: Vec<(String, Quantity)> = Vec::new();
    let mut missing_lights: Vec<&'static str> = Vec::new();
    let known: Vec<&str> = profile.uniforms.keys().map(String::as_str).collect();
    let mut reported: Vec<String> = Vec::new();

    for (ui, unit) in program.units.iter().enumerate() {
        for (_, g) in unit.module.global_variables.iter() {
            let Some(rb) = &g.binding else { continue };
            match g.space {
                naga::AddressSpace::Uniform => {}
                naga::AddressSpace::Handle | naga::AddressSpace::Storage { .. } => {
                    let name = g.name.clone().unwrap_or_default();
                    if !reported.contains(&name) {
                        reported.push(name.clone());
                        errors.push(
                            Diagnostic::error(
                                "unsupported-resource",
                                format!("`{name}` is a texture, sampler or storage buffer; the renderer binds uniforms only"),
                            )
                            .with_note("the course's lighting shaders use uniforms only"),
                        );
                    }
                    continue;
                }
                _ => continue,
            }
            let size = unit.module.types[g.ty].inner.size(unit.module.to_ctx()) as usize;
            let idx = match buffers
                .iter()
                .position(|b| b.group == rb.group && b.binding == rb.binding)
            {
                Some(i) => i,
                None => {
                    buffers.push(UniformBuffer {
                        group: rb.group,
                        binding: rb.binding,
                        data: vec![0; size.div_ceil(16) * 16],
                    });
                    buffers.len() - 1
                }
            };
            let members: Vec<(String, naga::Handle<naga::Type>, u32)> =
                match &unit.module.types[g.ty].inner {
                    naga::TypeInner::Struct { members, .. } => members
                        .iter()
                        .map(|m| (m.name.clone().unwrap_or_default(), m.ty, m.offset))
                        .collect(),
                    _ => vec![(g.name.clone().unwrap_or_default(), g.ty, 0)],
                };
            for (name, ty, offset) in members {
                let span = || decl_span(program, ui, &name, g.ty);
                let Some(q) = profile.uniform(&name) else {
                    if reported.contains(&name) {
                        continue;
                    }
                    reported.push(name.clone());
                    let mut d = Diagnostic::error(
                        "unbound-uniform",
                        format!("uniform `{name}` is declared but nothing provides it"),
                    );
                    d = match span() {
                        Some(s) => d.with_span(s, "not in the binding profile"),
                        None => d.in_file(unit.file),
                    };
                    if let Some(best) = did_you_mean(&name, known.iter().copied()) {
                        d = d.with_help(format!(
                            "did you mean `{best}`? (uniform names are case-sensitive, as in GL)"
                        ));
                    } else {
                        d = d.with_help("name it as the course does (see `shadecheck render --help`), or map it in a profile file (--profile)");
                    }
                    errors.push(d);
                    continue;
                };
                let v = match value(q, scene) {
                    Some(v) => v,
                    None => {
                        let kind = q.light_kind().unwrap_or("light");
                        if !missing_lights.contains(&kind) {
                            missing_lights.push(kind);
                            notes.push(Diagnostic::note(
                                "missing-light",
                                format!("the shader reads a {kind} light (`{name}`) but the scene has none: its uniforms are zero"),
                            ));
                        }
                        zero_of(q)
                    }
                };
                let inner = &unit.module.types[ty].inner;
                if let Err(expected) = write(&mut buffers[idx].data, offset as usize, inner, v) {
                    if !reported.contains(&name) {
                        reported.push(name.clone());
                        let declared = crate::reflect::type_name(
                            &unit.module,
                            ty,
                            unit.language == Language::Glsl,
                        );
                        let d = Diagnostic::error(
                            "uniform-type",
                            format!("uniform `{name}` is `{declared}`, but it is bound to the scene's `{}`, a {expected}", q.name()),
                        );
                        errors.push(match span() {
                            Some(s) => d.with_span(s, format!("declared `{declared}`")),
                            None => d.in_file(unit.file),
                        });
                    }
                    continue;
                }
                if !bound.iter().any(|(n, _)| *n == name) {
                    bound.push((name.clone(), q));
                }
            }
        }
    }

    // Scene lights the shader cannot see.
    for (kind, present) in [
        (
            "directional",
            scene
                .lights
                .iter()
                .any(|l| matches!(l, Light::Directional(_))),
        ),
        (
            "point",
            scene.lights.iter().any(|l| matches!(l, Light::Point(_))),
        ),
        (
            "spot",
            scene.lights.iter().any(|l| matches!(l, Light::Spot(_))),
        ),
    ] {
        let read = bound
            .iter()
            .any(|(_, q)| q.light_kind() == Some(kind) && *q != Quantity::FillColor);
        if present && !read {
            notes.push(Diagnostic::note(
                "unseen-light",
                format!("the scene has a {kind} light that no uniform of the program reads"),
            ));
        }
    }
    let extra = scene.lights.len() - scene.bound_lights().len();
    if extra > 0 {
        notes.push(Diagnostic::note(
            "unseen-light",
            format!("{extra} scene light(s) beyond the first of each kind are not bound (the course's uniforms hold one light per kind)"),
        ));
    }

    let mut vertex_inputs = Vec::new();
    if let Some(vs) = program.entry(Stage::Vertex) {
        let unit = &program.units[vs.unit];
        for io in crate::check::inputs(&unit.module, program.entry_point(vs)) {
            let name = program
                .varyings
                .iter()
                .find(|v| {
                    v.stage == Stage::Vertex
                        && v.storage == crate::dialect::scan::Storage::In
                        && v.location == io.location
                })
                .map(|v| v.name.clone())
                .unwrap_or(io.name.clone());
            let attribute = profile.attribute(&name).or(match io.location {
                0 => Some(Attribute::Position),
                1 => Some(Attribute::Normal),
                _ => None,
            });
            let components = match &unit.module.types[io.ty].inner {
                naga::TypeInner::Vector { size, scalar }
                    if scalar.kind == naga::ScalarKind::Float =>
                {
                    *size as u8
                }
                _ => 0,
            };
            match attribute {
                Some(attribute) if components >= 2 => vertex_inputs.push(VertexInput {
                    location: io.location,
                    attribute,
                    components,
                }),
                _ => errors.push(
                    Diagnostic::error(
                        "unbound-attribute",
                        format!("vertex input `{name}` (location {}) is not a position or normal the mesh provides", io.location),
                    )
                    .in_file(unit.file)
                    .with_help("the mesh has a vec3 position (location 0) and a vec3 normal (location 1)"),
                ),
            }
        }
    }

    if errors.is_empty() {
        Ok(Bound {
            program,
            buffers,
            vertex_inputs,
            bound,
            notes,
        })
    } else {
        Err(errors)
    }
}
