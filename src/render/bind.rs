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

use crate::diagnostics::Diagnostic;
use crate::front::Program;
use crate::roles::profile::{Attribute, Profile, Quantity};
use crate::roles::{self, Roles};
use crate::scene::texture::{MapKind, Sampling, SceneTexture, TextureImage};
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
    /// A neutral input named as a vertex colour reads white (ones), so the object is not
    /// black; other neutral inputs read zeros.
    pub white: bool,
}

/// What a texture or sampler binding is given.
#[derive(Debug, Clone, PartialEq)]
pub enum ResourceKind {
    /// A 2D texture: the scene's image for it, or the built-in checker (`mipmaps`: the full
    /// chain is uploaded, else level 0 alone).
    Texture2d {
        image: std::sync::Arc<TextureImage>,
        mipmaps: bool,
    },
    /// A 1x1 cube texture of one texel (a cube sampler the scene gives no faces).
    TextureCube([u8; 4]),
    /// A cube map from the scene: its six faces stacked in GL order ([`SceneTexture::cube`]).
    CubeMap(std::sync::Arc<TextureImage>),
    /// A sampler, with the settings of the texture it samples (by the dialect's
    /// `X_sampler` name), else the course sample's defaults.
    Sampler(Sampling),
}

/// A texture or sampler binding, bound to a scene image or a neutral resource.
#[derive(Debug, Clone)]
pub struct Resource {
    pub group: u32,
    pub binding: u32,
    pub kind: ResourceKind,
}

/// A program with everything it reads resolved against a scene.
#[derive(Debug)]
pub struct Bound<'p> {
    pub program: &'p Program,
    pub buffers: Vec<UniformBuffer>,
    /// Textures and samplers, where roles allow them.
    pub resources: Vec<Resource>,
    /// The textures the program samples that the scene did not name, with the built-in image
    /// each got: add them to the scene ([`Bound::reference_scene`]) so the f64 reference
    /// samples what the GPU did.
    pub defaulted: Vec<SceneTexture>,
    pub vertex_inputs: Vec<VertexInput>,
    /// Which quantities were bound, by uniform name (for lint probes and reports).
    pub bound: Vec<(String, Quantity)>,
    pub notes: Vec<Diagnostic>,
}

impl Bound<'_> {
    /// The scene with the built-in images this binding gave added, so the f64 reference
    /// samples the textures the GPU did.
    pub fn reference_scene(&self, scene: &Scene) -> Scene {
        let mut s = scene.clone();
        for t in &self.defaulted {
            if !s.textures.iter().any(|x| x.uniform == t.uniform) {
                s.textures.push(t.clone());
            }
        }
        s
    }
}

/// wgpu's clip space from GL's: `z' = 0.5 z + 0.5 w`.
pub(crate) fn gl_to_wgpu_depth() -> Mat4 {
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
    I32(i32),
}

/// The `index`-th light of a kind, counting in scene order.
fn nth_light<'s>(scene: &'s Scene, kind: &str, index: u32) -> Option<(usize, &'s Light)> {
    scene
        .lights
        .iter()
        .enumerate()
        .filter(|(_, l)| l.kind() == kind)
        .nth(index as usize)
}

/// The value of a quantity for this scene (of the `light`-th light of its kind); `None` when
/// the scene has no such light.
fn value(q: Quantity, light: u32, cap: Option<u32>, scene: &Scene) -> Option<Value> {
    use Quantity::*;
    let proj = gl_to_wgpu_depth() * scene.proj_matrix();
    let picked = q.light_kind().map(|k| nth_light(scene, k, light));
    let lit = match picked {
        Some(None)
            if !matches!(
                q,
                FillColor | DirLightCount | PointLightCount | SpotLightCount
            ) =>
        {
            return None
        }
        Some(Some((_, l))) => Some(l),
        _ => None,
    };
    let dir = match lit {
        Some(Light::Directional(d)) => Some(d),
        _ => None,
    };
    let point = match lit {
        Some(Light::Point(p)) => Some(p),
        _ => None,
    };
    let spot = match lit {
        Some(Light::Spot(s)) => Some(s),
        _ => None,
    };
    let centre = scene.world_matrix().transform_point3(Vec3::ZERO);
    let at_object = |pos: Vec3, i: Vec3| i / (pos - centre).length_squared().max(1e-12);
    let count = |n: usize| Value::I32(cap.map_or(n, |c| n.min(c as usize)) as i32);
    let m = &scene.material;
    Some(match q {
        World => Value::Mat4(scene.world_matrix()),
        View => Value::Mat4(scene.view_matrix()),
        Proj => Value::Mat4(proj),
        Mvp => Value::Mat4(proj * scene.view_matrix() * scene.world_matrix()),
        ModelView => Value::Mat4(scene.view_matrix() * scene.world_matrix()),
        ViewProj => Value::Mat4(proj * scene.view_matrix()),
        NormalMatrix => Value::Mat4(scene.normal_matrix()),
        WorldNormalMatrix => Value::Mat4(scene.world_normal_matrix()),
        Ka => Value::Vec3(m.ka, 0.0),
        Kd => Value::Vec3(m.kd, 0.0),
        Ks => Value::Vec3(m.ks, 0.0),
        Ns => Value::F32(m.ns),
        Ambient | LightAmbient => Value::Vec3(scene.ambient, 0.0),
        DirLightDir => Value::Vec3(dir?.direction, 0.0),
        DirLightRadiance => Value::Vec3(dir?.radiance, 0.0),
        PointLightPos => Value::Vec3(point?.position, 1.0),
        PointLightPosView => {
            Value::Vec3(scene.view_matrix().transform_point3(point?.position), 1.0)
        }
        PointLightIntensity => Value::Vec3(point?.intensity, 0.0),
        PointLightColour => {
            let p = point?;
            Value::Vec3(at_object(p.position, p.intensity), 0.0)
        }
        FillColor => Value::Vec3(
            point.map_or(Vec3::ONE, |p| p.intensity.normalize_or(Vec3::ONE)),
            0.0,
        ),
        SpotLightPos => Value::Vec3(spot?.position, 1.0),
        SpotLightPosView => Value::Vec3(scene.view_matrix().transform_point3(spot?.position), 1.0),
        SpotLightDirView => {
            Value::Vec3(scene.view_matrix().transform_vector3(spot?.direction), 0.0)
        }
        DirLightDirView => Value::Vec3(scene.view_matrix().transform_vector3(dir?.direction), 0.0),
        DirLightToLight => Value::Vec3(-dir?.direction, 0.0),
        TextureBound => Value::I32(1),
        DirLightToLightView => {
            Value::Vec3(-scene.view_matrix().transform_vector3(dir?.direction), 0.0)
        }
        CameraPosView => Value::Vec3(Vec3::ZERO, 1.0),
        SpotLightDir => Value::Vec3(spot?.direction, 0.0),
        SpotLightIntensity => Value::Vec3(spot?.intensity, 0.0),
        SpotLightColour => {
            let s = spot?;
            Value::Vec3(at_object(s.position, s.intensity), 0.0)
        }
        SpotLightTotalWidth => Value::F32(spot?.total_width_deg),
        SpotLightFalloffStart => Value::F32(spot?.falloff_start_deg),
        SpotLightCosTotalWidth => Value::F32(spot?.total_width_deg.to_radians().cos()),
        SpotLightCosFalloffStart => Value::F32(spot?.falloff_start_deg.to_radians().cos()),
        SpotLightRadTotalWidth => Value::F32(spot?.total_width_deg.to_radians()),
        SpotLightRadFalloffStart => Value::F32(spot?.falloff_start_deg.to_radians()),
        AttenuationConstant | AttenuationLinear => Value::F32(0.0),
        AttenuationQuadratic => Value::F32(1.0),
        CameraPos => Value::Vec3(scene.camera.position, 1.0),
        DirLightCount | PointLightCount | SpotLightCount => count(
            scene
                .lights
                .iter()
                .filter(|l| Some(l.kind()) == q.light_kind())
                .count(),
        ),
        LightCount => count(scene.lights.len()),
    })
}

fn zero_of(q: Quantity) -> Value {
    use Quantity::*;
    match q {
        World | View | Proj | Mvp | NormalMatrix | WorldNormalMatrix | ModelView | ViewProj => {
            Value::Mat4(Mat4::ZERO)
        }
        Ns
        | SpotLightTotalWidth
        | SpotLightFalloffStart
        | SpotLightCosTotalWidth
        | SpotLightCosFalloffStart
        | SpotLightRadTotalWidth
        | SpotLightRadFalloffStart
        | AttenuationConstant
        | AttenuationLinear
        | AttenuationQuadratic => Value::F32(0.0),
        DirLightCount | PointLightCount | SpotLightCount | LightCount => Value::I32(0),
        _ => Value::Vec3(Vec3::ZERO, 0.0),
    }
}

/// The built-in image for a texture the scene does not name: a normal map is the flat normal
/// (0.5, 0.5, 1) everywhere; anything else the checker (8 x 8 squares on 64 x 64 texels) of the
/// colour its name says it holds (the scene's Kd, Ka or Ks; white otherwise: `stand_in`'s texel) and
/// half of it.
fn default_texture(gl_name: &str, (texel, means): ([u8; 4], &str)) -> (SceneTexture, String) {
    let map = MapKind::from_name(gl_name);
    let (image, what) = if map == MapKind::Normal {
        (TextureImage::solid(1, 1, texel), means.to_string())
    } else {
        let half = [texel[0] / 2, texel[1] / 2, texel[2] / 2, 255];
        (
            TextureImage::checker(texel, half),
            format!("the built-in checker of {means} and half of it"),
        )
    };
    (
        SceneTexture {
            uniform: gl_name.to_string(),
            image: std::sync::Arc::new(image),
            sampling: Sampling::default(),
            map,
            origin: "checker".into(),
            cube: false,
        },
        what,
    )
}

/// The texel a default texture is made of, from what its name says it holds: a diffuse (or
/// ambient, specular) map the scene material's colour, a normal map the flat normal, anything
/// else white.
fn stand_in(gl_name: &str, scene: &Scene) -> ([u8; 4], &'static str) {
    use crate::roles::vocabulary::{guess, Guess, Shape};
    let (leaf, ctx) = match gl_name.rsplit_once('.') {
        Some((c, l)) => (l, vec![c.to_string()]),
        None => (gl_name, Vec::new()),
    };
    let byte = |v: Vec3| {
        let c = v.clamp(Vec3::ZERO, Vec3::ONE) * 255.0;
        [c.x.round() as u8, c.y.round() as u8, c.z.round() as u8, 255]
    };
    let w = crate::roles::words::meaningful(leaf);
    if w.iter()
        .any(|x| matches!(x.as_str(), "norm" | "normal" | "normals" | "bump" | "nrm"))
    {
        return ([128, 128, 255, 255], "the flat normal (0.5, 0.5, 1)");
    }
    let m = &scene.material;
    match guess(leaf, &ctx, Shape::Vector) {
        Guess::Kd => (byte(m.kd), "the scene's Kd"),
        Guess::Ka => (byte(m.ka), "the scene's Ka"),
        Guess::Ks => (byte(m.ks), "the scene's Ks"),
        Guess::Ambiguous(_, first) if *first == Guess::Kd => (byte(m.kd), "the scene's Kd"),
        _ => ([255, 255, 255, 255], "white"),
    }
}

/// A neutral value of a type nothing explains: identity for a matrix, zero otherwise.
fn neutral(ty: &naga::TypeInner) -> Option<Value> {
    match ty {
        naga::TypeInner::Matrix { .. } => Some(Value::Mat4(Mat4::IDENTITY)),
        _ => None,
    }
}

fn put_bytes(data: &mut Vec<u8>, offset: usize, bytes: &[u8]) {
    if data.len() < offset + bytes.len() {
        data.resize(offset + bytes.len(), 0);
    }
    data[offset..offset + bytes.len()].copy_from_slice(bytes);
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
/// `lenient` (binding by roles): a colour fills a float with its mean, a float fills a vector,
/// as another course's `uniform float u_Kd;` means; by names a host's `glUniform3fv` on a float
/// fails, so the types must agree.
fn write(
    data: &mut Vec<u8>,
    offset: usize,
    ty: &naga::TypeInner,
    v: Value,
    lenient: bool,
) -> Result<(), &'static str> {
    use naga::{ScalarKind::Float, TypeInner as T, VectorSize as S};
    match (ty, v) {
        (T::Scalar(s), Value::F32(x)) if s.kind == Float && s.width == 4 => {
            put_f32s(data, offset, &[x])
        }
        // A colour bound to a float (`uniform float u_Kd;`): its mean.
        (T::Scalar(s), Value::Vec3(x, _)) if lenient && s.kind == Float && s.width == 4 => {
            put_f32s(data, offset, &[x.element_sum() / 3.0])
        }
        (T::Scalar(s), Value::I32(x))
            if matches!(s.kind, naga::ScalarKind::Sint | naga::ScalarKind::Uint) =>
        {
            put_bytes(data, offset, &x.to_le_bytes())
        }
        (T::Scalar(s), Value::F32(x))
            if matches!(s.kind, naga::ScalarKind::Sint | naga::ScalarKind::Uint) =>
        {
            put_bytes(data, offset, &(x.round() as i32).to_le_bytes())
        }
        (T::Scalar(s), Value::I32(x)) if s.kind == Float => put_f32s(data, offset, &[x as f32]),
        (T::Vector { size, scalar }, Value::F32(x)) if lenient && scalar.kind == Float => {
            put_f32s(data, offset, &vec![x; *size as usize])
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
        (_, Value::I32(_)) => return Err("int"),
        (_, Value::Vec3(..)) => return Err("vec3"),
        (_, Value::Mat4(_)) => return Err("mat4 (or mat3)"),
    }
    Ok(())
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

/// Resolves every uniform and vertex input of `program` against `scene`, by name only (GL's
/// rule, as a fixed host program sets uniforms).
pub fn bind<'p>(
    program: &'p Program,
    scene: &Scene,
    profile: &Profile,
) -> Result<Bound<'p>, Vec<Diagnostic>> {
    let roles = roles::infer(program, profile, roles::Options::NAMES);
    bind_roles(program, scene, &roles, profile)
}

/// [`bind_roles`] with the roles inferred for `program` (what nothing explains is neutral): how
/// render, preview and inspect bind.
pub fn bind_inferred<'p>(
    program: &'p Program,
    scene: &Scene,
    profile: &Profile,
) -> Result<Bound<'p>, Vec<Diagnostic>> {
    let roles = roles::infer(program, profile, roles::Options::ROLES);
    bind_roles(program, scene, &roles, profile)
}

/// Resolves every uniform of `program` by the roles inferred for it, and its vertex inputs by
/// the profile's attribute names, their words, then locations 0 and 1.
pub fn bind_roles<'p>(
    program: &'p Program,
    scene: &Scene,
    roles: &Roles,
    profile: &Profile,
) -> Result<Bound<'p>, Vec<Diagnostic>> {
    let (errors, notes) = roles
        .diagnostics
        .iter()
        .cloned()
        .partition(Diagnostic::is_error);
    let mut b = Binder {
        program,
        scene,
        errors,
        notes,
        buffers: Vec::new(),
        resources: Vec::new(),
        defaulted: Vec::new(),
        bound: Vec::new(),
        missing_lights: Vec::new(),
        lit: Vec::new(),
        reported: Vec::new(),
    };
    for unit in program.units.iter() {
        for (_, g) in unit.module.global_variables.iter() {
            let Some(rb) = &g.binding else { continue };
            match g.space {
                naga::AddressSpace::Uniform => b.uniform_buffer(unit, g, rb),
                naga::AddressSpace::Handle => b.texture_or_sampler(unit, g, rb),
                naga::AddressSpace::Storage { .. } => b.storage_buffer(g),
                _ => {}
            }
        }
    }
    let lenient = roles.by == roles::Binding::Roles;
    for leaf in &roles.leaves {
        if let Some(a) = roles.get(&leaf.path) {
            b.fill_leaf(leaf, a, lenient);
        }
    }
    b.unseen_lights();
    let vertex_inputs = b.vertex_inputs(roles, profile);
    let Binder {
        errors,
        notes,
        buffers,
        resources,
        defaulted,
        bound,
        ..
    } = b;
    if errors.is_empty() {
        Ok(Bound {
            program,
            buffers,
            resources,
            defaulted,
            vertex_inputs,
            bound,
            notes,
        })
    } else {
        Err(errors)
    }
}

/// What [`bind_roles`] builds up, global by global and leaf by leaf.
struct Binder<'p, 's> {
    program: &'p Program,
    scene: &'s Scene,
    errors: Vec<Diagnostic>,
    notes: Vec<Diagnostic>,
    buffers: Vec<UniformBuffer>,
    resources: Vec<Resource>,
    /// The stand-in textures given to maps the scene has no image for.
    defaulted: Vec<SceneTexture>,
    /// Every leaf path bound to a quantity.
    bound: Vec<(String, Quantity)>,
    /// The light kinds the shader reads and the scene lacks, noted once each.
    missing_lights: Vec<&'static str>,
    /// The scene lights some uniform reads (indices into `scene.lights`).
    lit: Vec<usize>,
    /// Names already reported as an error, so each is reported once.
    reported: Vec<String>,
}

impl Binder<'_, '_> {
    /// A zeroed buffer for a uniform block (or loose uniform), once per binding; stages share.
    fn uniform_buffer(
        &mut self,
        unit: &crate::front::Unit,
        g: &naga::GlobalVariable,
        rb: &naga::ResourceBinding,
    ) {
        let size = unit.module.types[g.ty].inner.size(unit.module.to_ctx()) as usize;
        if !self
            .buffers
            .iter()
            .any(|b| b.group == rb.group && b.binding == rb.binding)
        {
            self.buffers.push(UniformBuffer {
                group: rb.group,
                binding: rb.binding,
                data: vec![0; size.div_ceil(16) * 16],
            });
        }
    }

    /// The course's lighting shaders use uniforms only: a storage buffer is an error.
    fn storage_buffer(&mut self, g: &naga::GlobalVariable) {
        let name = g.name.clone().unwrap_or_default();
        if !self.reported.contains(&name) {
            self.reported.push(name.clone());
            self.errors.push(
                Diagnostic::error(
                    "unsupported-resource",
                    format!("`{name}` is a storage buffer; the renderer binds uniforms, textures and samplers only"),
                )
                .with_note("the course's lighting shaders use uniforms only"),
            );
        }
    }

    /// Textures bind in every mode: the scene's image, an .mtl map or the built-in checker (a
    /// GL host binds its textures too; the reference samples the same). A stand-in is warned of.
    fn texture_or_sampler(
        &mut self,
        unit: &crate::front::Unit,
        g: &naga::GlobalVariable,
        rb: &naga::ResourceBinding,
    ) {
        let name = g.name.clone().unwrap_or_default();
        let gl = self
            .program
            .sampler_names
            .iter()
            .find(|(n, _)| *n == name)
            .map_or(name.clone(), |(_, gl)| gl.clone());
        let (texel, means) = stand_in(&gl, self.scene);
        let Some((kind, default_note)) =
            self.resource_kind(&unit.module.types[g.ty].inner, &name, &gl, (texel, means))
        else {
            if !self.reported.contains(&name) {
                self.reported.push(name.clone());
                self.errors.push(Diagnostic::error(
                    "unsupported-resource",
                    format!("`{name}` is a texture or sampler of a kind the renderer cannot stand in for (2D and cube float textures and filtering samplers only)"),
                ).in_file(unit.file));
            }
            return;
        };
        if self
            .resources
            .iter()
            .any(|r| r.group == rb.group && r.binding == rb.binding)
        {
            return;
        }
        let cube = matches!(kind, ResourceKind::TextureCube(_));
        self.resources.push(Resource {
            group: rb.group,
            binding: rb.binding,
            kind,
        });
        if let Some(what) = default_note {
            self.notes.push(
                Diagnostic::warning(
                    "neutral-texture",
                    format!("`{gl}` samples {what}: the scene gives no image for it"),
                )
                .in_file(unit.file)
                .with_help(format!(
                    "give it one in the scene: [[texture]] uniform = \"{gl}\" file = \"image.png\""
                )),
            );
        } else if cube {
            self.notes.push(
                Diagnostic::warning(
                    "neutral-texture",
                    format!("`{gl}` samples a 1x1 cube texture of {means}: the scene gives it no faces"),
                )
                .in_file(unit.file)
                .with_help(format!("give it six in the scene: [[texture]] uniform = \"{gl}\" faces = [\"px.png\", \"nx.png\", \"py.png\", \"ny.png\", \"pz.png\", \"nz.png\"]")),
            );
        }
    }

    /// The scene's texture by the GL name (`material.diffuse`) or, for an unnamed one, by the
    /// map its name says.
    fn given(&self, n: &str) -> Option<&SceneTexture> {
        let textures = &self.scene.textures;
        textures.iter().find(|t| t.uniform == n).or_else(|| {
            let map = MapKind::from_name(n);
            textures
                .iter()
                .find(|t| t.uniform.is_empty() && t.map == map)
        })
    }

    /// What a texture or sampler global binds (`None`: a kind the renderer cannot stand in
    /// for), and what its stand-in samples where the scene gives no 2D image.
    fn resource_kind(
        &mut self,
        ty: &naga::TypeInner,
        name: &str,
        gl: &str,
        (texel, means): ([u8; 4], &'static str),
    ) -> Option<(ResourceKind, Option<String>)> {
        use naga::{ImageClass, ImageDimension as D, TypeInner as T};
        let float = ImageClass::Sampled {
            kind: naga::ScalarKind::Float,
            multi: false,
        };
        Some(match ty {
            T::Image {
                dim: D::D2,
                arrayed: false,
                class,
            } if *class == float => {
                let mut default_note = None;
                let given = self
                    .given(gl)
                    .or_else(|| self.given(name))
                    .filter(|t| !t.cube);
                let t = match given {
                    Some(t) => t.clone(),
                    None => {
                        let (t, what) = default_texture(gl, (texel, means));
                        default_note = Some(what);
                        if !self.defaulted.iter().any(|d| d.uniform == gl) {
                            self.defaulted.push(t.clone());
                        }
                        t
                    }
                };
                let kind = ResourceKind::Texture2d {
                    image: t.image.clone(),
                    mipmaps: t.sampling.mipmaps,
                };
                (kind, default_note)
            }
            T::Image {
                dim: D::Cube,
                arrayed: false,
                class,
            } if *class == float => {
                let kind = match self
                    .given(gl)
                    .or_else(|| self.given(name))
                    .filter(|t| t.cube)
                {
                    Some(t) => ResourceKind::CubeMap(t.image.clone()),
                    None => ResourceKind::TextureCube(texel),
                };
                (kind, None)
            }
            T::Sampler { comparison: false } => {
                // The dialect names a combined sampler's half `X_sampler`.
                let of = gl.strip_suffix("_sampler").unwrap_or(gl);
                let tex = name.strip_suffix("_sampler").unwrap_or(name);
                let sampling = self
                    .given(of)
                    .or_else(|| self.given(tex))
                    .or_else(|| {
                        self.program
                            .sampler_names
                            .iter()
                            .find(|(n, _)| n == tex)
                            .and_then(|(_, gl)| self.given(gl))
                    })
                    .map_or(Sampling::default(), |t| t.sampling);
                (ResourceKind::Sampler(sampling), None)
            }
            _ => return None,
        })
    }

    /// Writes one leaf's value into its buffer: the scene's quantity (zeros where the scene
    /// lacks the light, noted once per kind), or a neutral value where nothing explains it. A
    /// type the quantity cannot be written as is an error.
    fn fill_leaf(&mut self, leaf: &roles::Leaf, a: &roles::Assigned, lenient: bool) {
        let scene = self.scene;
        let unit = &self.program.units[leaf.unit];
        let Some(idx) = self
            .buffers
            .iter()
            .position(|b| b.group == leaf.group && b.binding == leaf.binding)
        else {
            return;
        };
        let inner = &unit.module.types[leaf.ty].inner;
        let data = &mut self.buffers[idx].data;
        let Some(q) = a.quantity else {
            if let Some(v) = neutral(inner) {
                let _ = write(data, leaf.offset as usize, inner, v, lenient);
            }
            return;
        };
        // A light's own ambient colour is the scene's only where the scene has that light.
        let absent = q == Quantity::LightAmbient
            && a.kind
                .is_some_and(|k| nth_light(scene, k, a.light).is_none());
        let v = match value(q, a.light, a.cap, scene) {
            _ if absent => zero_of(q),
            Some(Value::Mat4(m)) if a.transposed => Value::Mat4(m.transpose()),
            Some(v) => {
                if let Some((i, _)) = q.light_kind().and_then(|k| nth_light(scene, k, a.light)) {
                    if !self.lit.contains(&i) && q != Quantity::FillColor {
                        self.lit.push(i);
                    }
                }
                v
            }
            None => {
                let kind = q.light_kind().unwrap_or("light");
                if !self.missing_lights.contains(&kind) {
                    self.missing_lights.push(kind);
                    self.notes.push(Diagnostic::note(
                        "missing-light",
                        format!("the shader reads a {kind} light (`{}`) but the scene has no such light: its uniforms are zero", a.path),
                    ));
                }
                zero_of(q)
            }
        };
        let data = &mut self.buffers[idx].data;
        if let Err(expected) = write(data, leaf.offset as usize, inner, v, lenient) {
            if !self.reported.contains(&a.path) {
                self.reported.push(a.path.clone());
                let declared =
                    crate::ir::type_name(&unit.module, leaf.ty, unit.language == Language::Glsl);
                let d = Diagnostic::error(
                    "uniform-type",
                    format!("uniform `{}` is `{declared}`, but it is bound to the scene's `{}`, a {expected}", a.path, q.name()),
                );
                self.errors.push(match &a.decl {
                    Some(s) => d.with_span(s.clone(), format!("declared `{declared}`")),
                    None => d.in_file(unit.file),
                });
            }
            return;
        }
        if !self.bound.iter().any(|(n, _)| *n == a.path) {
            self.bound.push((a.path.clone(), q));
        }
    }

    /// Notes the scene lights the shader cannot see: a kind no uniform reads, and lights
    /// beyond the ones the program's uniforms hold.
    fn unseen_lights(&mut self) {
        let scene = self.scene;
        for kind in ["directional", "point", "spot"] {
            let present = scene.lights.iter().any(|l| l.kind() == kind);
            let read = self
                .bound
                .iter()
                .any(|(_, q)| q.light_kind() == Some(kind) && *q != Quantity::FillColor);
            if present && !read {
                self.notes.push(Diagnostic::note(
                    "unseen-light",
                    format!("the scene has a {kind} light that no uniform of the program reads"),
                ));
            }
        }
        let read_kinds: Vec<&str> = self
            .bound
            .iter()
            .filter_map(|(_, q)| q.light_kind())
            .collect();
        let extra = scene
            .lights
            .iter()
            .enumerate()
            .filter(|(i, l)| !self.lit.contains(i) && read_kinds.contains(&l.kind()))
            .count();
        if extra > 0 {
            self.notes.push(Diagnostic::note(
                "unseen-light",
                format!(
                    "{extra} scene light(s) beyond the ones the program's uniforms hold are not bound"
                ),
            ));
        }
    }

    /// The vertex stage's inputs, each bound to a mesh attribute: by the profile's name, the
    /// use roles found, the name's words, then the lecture's locations (0, 1, and a `vec2` at
    /// 2); an unknown one reads zeros (white for a colour) where roles are lenient.
    fn vertex_inputs(&mut self, roles: &Roles, profile: &Profile) -> Vec<VertexInput> {
        let program = self.program;
        let mut vertex_inputs = Vec::new();
        let Some(vs) = program.entry(Stage::Vertex) else {
            return vertex_inputs;
        };
        let unit = &program.units[vs.unit];
        for io in crate::check::inputs(&unit.module, program.entry_point(vs)) {
            let name = program
                .varyings
                .iter()
                .find(|v| {
                    v.stage == Stage::Vertex
                        && v.storage == crate::dialect::Storage::In
                        && v.location == io.location
                })
                .map(|v| v.name.clone())
                .unwrap_or(io.name.clone());
            let attribute = profile
                .attribute(&name)
                .or_else(|| {
                    roles
                        .attributes
                        .iter()
                        .find(|(l, _, _)| *l == io.location)
                        .map(|(_, a, _)| *a)
                })
                .or_else(|| roles::attribute(&name));
            let components = match &unit.module.types[io.ty].inner {
                naga::TypeInner::Vector { size, scalar }
                    if scalar.kind == naga::ScalarKind::Float =>
                {
                    *size as u8
                }
                _ => 0,
            };
            // By location where the name says nothing: the lecture's 0 and 1, and a `vec2` at 2
            // (the course's texture coordinate).
            let attribute = attribute.or(match io.location {
                0 => Some(Attribute::Position),
                1 => Some(Attribute::Normal),
                2 if components == 2 => Some(Attribute::TexCoord),
                _ => None,
            });
            match attribute {
                Some(attribute) if components >= 2 => vertex_inputs.push(VertexInput {
                    location: io.location,
                    attribute,
                    components,
                    white: false,
                }),
                None if components >= 2 && roles.unexplained == roles::Unexplained::Neutral => {
                    let w = roles::words::meaningful(&name);
                    let white = w
                        .iter()
                        .any(|x| matches!(x.as_str(), "color" | "colour" | "col" | "rgb" | "rgba"));
                    let reads = if white { "white (a vertex colour)" } else { "zeros" };
                    self.notes.push(
                        Diagnostic::warning(
                            "neutral-attribute",
                            format!("vertex input `{name}` (location {}) is neither a position, a normal nor a texture coordinate: every vertex reads {reads}", io.location),
                        )
                        .in_file(unit.file)
                        .with_note("the mesh provides positions, normals and texture coordinates only; --strict refuses other inputs"),
                    );
                    vertex_inputs.push(VertexInput {
                        location: io.location,
                        attribute: Attribute::Neutral,
                        components,
                        white,
                    });
                }
                _ => self.errors.push(
                    Diagnostic::error(
                        "unbound-attribute",
                        format!("vertex input `{name}` (location {}) is not a position or normal the mesh provides", io.location),
                    )
                    .in_file(unit.file)
                    .with_help("the mesh has a vec3 position (location 0) and a vec3 normal (location 1)"),
                ),
            }
        }
        vertex_inputs
    }
}
