//! Scene description: what a shader is rendered against (camera, one object, its material, the
//! lights, the framebuffer), read from TOML.
//!
//! In: a TOML file (or string). Out: a fully resolved [`Scene`], every default applied, its
//! [`Mesh`] built (sphere) or loaded (OBJ), plus the f32 matrices the GPU render binds and f64
//! twins for the exact [`crate::reference`] renderer. Errors are [`SceneError`] values carrying
//! the byte span in the TOML text, so the CLI can point at the line.
//!
//! # Format
//!
//! Every field is optional. Vectors are 3-element arrays; integers are accepted where floats are
//! expected (`[0, 1, 5]`). Unknown fields are an error.
//!
//! ```toml
//! ambient = [0.2, 0.2, 0.2]      # Ia, top level (before any table)
//! [camera]
//! position = [0.0, 1.0, 5.0]     # eye, world space
//! target   = [0.0, 0.0, 0.0]
//! up       = [0.0, 1.0, 0.0]
//! fovy     = 30.0                # vertical, degrees (glm::perspective(radians(fovy), w/h, near, far))
//! near     = 0.1
//! far      = 1000.0
//! [object]
//! mesh      = "sphere"           # or a path to an .obj, relative to the scene file's folder
//! slices    = 32                 # sphere only
//! stacks    = 32                 # sphere only
//! radius    = 0.5                # sphere only
//! scale     = [1.5, 1.5, 1.5]
//! rotate    = [0.0, 0.0, 0.0]    # degrees about X, then Y, then Z
//! translate = [0.0, 0.0, 0.0]
//! [material]                     # per field: this table, else the .obj's .mtl, else the default
//! ka = [0.5, 0.5, 0.5]
//! kd = [0.8, 0.8, 0.8]
//! ks = [0.6, 0.6, 0.6]
//! ns = 50.0
//! [[light]]
//! kind = "directional"           # direction the light travels (normalized on load), radiance
//! direction = [0.0, 0.0, -1.0]
//! radiance  = [0.6, 0.6, 0.6]
//! [[light]]
//! kind = "point"                 # radiance at distance d is intensity / d^2
//! position  = [0.8, 0.0, 0.8]
//! intensity = [0.5, 0.1, 0.1]
//! [[light]]
//! kind = "spot"                  # a point light times a smooth cone falloff (see reference)
//! position      = [0.0, 1.0, 0.0]
//! direction     = [0.0, -1.0, 0.0]   # the cone's axis
//! intensity     = [0.5, 0.5, 0.1]
//! total_width   = 45.0               # degrees from the axis: no light beyond
//! falloff_start = 30.0               # degrees from the axis: full intensity inside
//! [[texture]]                   # an image for a sampler the program reads (any number)
//! uniform = "mapKd"              # the GL name (`material.diffuse`), or a WGSL texture's name
//! file    = "bricks.png"         # PNG or JPEG, relative to the scene file's folder
//! filter  = "linear"             # or "nearest" (GL_LINEAR[_MIPMAP_LINEAR] / GL_NEAREST)
//! wrap    = "repeat"             # or "clamp" (GL_REPEAT / GL_CLAMP_TO_EDGE)
//! mipmaps = true                 # glGenerateMipmap; false samples level 0 only
//! map     = "kd"                 # what it replaces in the reference: ka, kd, ks, normal, other
//!                                # (default: from the uniform's name)
//! [render]
//! width  = 512
//! height = 512
//! background = [0.44, 0.57, 0.75]    # linear RGB, the lecture's glClearColor
//! depth_test = true
//! ```
//!
//! # Defaults
//!
//! The material, sphere, scale, clear colour and depth test are the lecture's. What the lecture
//! leaves open comes from the course's HW2 skeleton (`// PLEASE DO NOT CHANGE THESE PARAMETERS`):
//! ambient 0.2, camera at (0, 1, 5) looking at the origin, +Y up, fovy 30°, near 0.1, far 1000,
//! and when no `[[light]]` is given, its directional light ((0, 0, -1), radiance 0.6) plus its
//! point light ((0.8, 0, 0.8), intensity (0.5, 0.1, 0.1)). `light = []` means no lights
//! (ambient only). A light's missing fields take that same skeleton's values for its kind
//! (spot: (0, 1, 0), axis (0, -1, 0), intensity (0.5, 0.5, 0.1), 45° / 30°). The framebuffer is
//! 512 x 512 (the skeleton's window is 600 x 600; 512 keeps test images small). See [`defaults`].
//!
//! # Rules enforced
//!
//! Every number is finite with magnitude at most [`defaults::MAX_MAGNITUDE`] (so no shading sum
//! can overflow f64); `0 < fovy < 180`; `0 < near < far`; the eye differs from the target and
//! `up` is not parallel to the view direction; `width`, `height` in `1..=`[`defaults::MAX_SIZE`];
//! `slices` in `3..=4096`, `stacks` in `2..=4096`, `radius > 0`; scale components of magnitude
//! at least 1e-6 (the world matrix must be invertible, in f32 too, for the normal matrix);
//! `ns >= 0`; light and spot-axis directions non-zero; `0 <= falloff_start <= total_width <=
//! 180`; a light table only has its kind's fields; sphere-only fields only with
//! `mesh = "sphere"`; vectors and colours have exactly 3 numbers; at most
//! [`defaults::MAX_LIGHTS`] lights. Files refused unread (exit 2): a scene over
//! [`MAX_SCENE_BYTES`], an OBJ or MTL over [`mesh::MAX_OBJ_BYTES`] or with more than
//! [`mesh::MAX_TRIANGLES`] triangles, and anything that is not a regular file.
//!
//! # Matrices
//!
//! `world = T * R * S` with `R = Rz * Ry * Rx` (the object is scaled, then rotated about X, then
//! Y, then Z, then translated); `view = lookAt(position, target, up)` (right-handed);
//! `proj = glm::perspective` (OpenGL clip space, z in [-1, 1]); `MVP = proj * view * world`;
//! `normalMatrix = transpose(inverse(view * world))` exactly as the lecture's main program
//! computes it (a view-space normal matrix), and [`Scene::world_normal_matrix`]
//! = `transpose(inverse(world))` for shaders that light in world space (the HW2 skeleton). The
//! f32 versions are computed in f32 as glm would; the f64 versions from the same f32 inputs.

mod mesh;
mod raw;
pub mod texture;

use std::ops::Range;
use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3, Mat4, Vec3};

pub use mesh::Mesh;

/// Default values, in one place so the documentation, tests and callers agree.
pub mod defaults {
    pub(crate) const AMBIENT: [f32; 3] = [0.2, 0.2, 0.2];

    pub(crate) const CAMERA_POSITION: [f32; 3] = [0.0, 1.0, 5.0];
    pub(crate) const CAMERA_TARGET: [f32; 3] = [0.0, 0.0, 0.0];
    pub(crate) const CAMERA_UP: [f32; 3] = [0.0, 1.0, 0.0];
    pub(crate) const FOVY_DEG: f32 = 30.0;
    pub(crate) const NEAR: f32 = 0.1;
    pub(crate) const FAR: f32 = 1000.0;

    pub(crate) const SPHERE_SLICES: u32 = 32;
    pub(crate) const SPHERE_STACKS: u32 = 32;
    pub(crate) const SPHERE_RADIUS: f32 = 0.5;
    pub(crate) const SCALE: [f32; 3] = [1.5, 1.5, 1.5];
    pub(crate) const ROTATE_DEG: [f32; 3] = [0.0, 0.0, 0.0];
    pub(crate) const TRANSLATE: [f32; 3] = [0.0, 0.0, 0.0];

    pub(crate) const KA: [f32; 3] = [0.5, 0.5, 0.5];
    pub(crate) const KD: [f32; 3] = [0.8, 0.8, 0.8];
    pub(crate) const KS: [f32; 3] = [0.6, 0.6, 0.6];
    pub(crate) const NS: f32 = 50.0;

    pub(crate) const DIR_LIGHT_DIRECTION: [f32; 3] = [0.0, 0.0, -1.0];
    pub(crate) const DIR_LIGHT_RADIANCE: [f32; 3] = [0.6, 0.6, 0.6];
    pub(crate) const POINT_LIGHT_POSITION: [f32; 3] = [0.8, 0.0, 0.8];
    pub(crate) const POINT_LIGHT_INTENSITY: [f32; 3] = [0.5, 0.1, 0.1];
    pub(crate) const SPOT_LIGHT_POSITION: [f32; 3] = [0.0, 1.0, 0.0];
    pub(crate) const SPOT_LIGHT_DIRECTION: [f32; 3] = [0.0, -1.0, 0.0];
    pub(crate) const SPOT_LIGHT_INTENSITY: [f32; 3] = [0.5, 0.5, 0.1];
    pub(crate) const SPOT_TOTAL_WIDTH_DEG: f32 = 45.0;
    pub(crate) const SPOT_FALLOFF_START_DEG: f32 = 30.0;

    pub(crate) const WIDTH: u32 = 512;
    pub(crate) const HEIGHT: u32 = 512;
    /// The lecture's `glClearColor(0.44, 0.57, 0.75, 1.0)`.
    pub const BACKGROUND: [f32; 3] = [0.44, 0.57, 0.75];
    pub(crate) const DEPTH_TEST: bool = true;

    /// Largest accepted magnitude of any number in a scene file.
    pub(crate) const MAX_MAGNITUDE: f32 = 1.0e6;
    /// Largest accepted framebuffer width or height.
    pub(crate) const MAX_SIZE: u32 = 8192;
    /// `[[light]]` tables a scene may have (a program is given the first of each kind, see
    /// [`super::Scene::bound_lights`]; the cap bounds what a scene file can make the loader hold).
    pub(crate) const MAX_LIGHTS: usize = 64;
}

/// Sphere tessellations tried by the error budget and swept by `sweep`, coarse to fine (slices x
/// stacks).
pub const TESSELLATIONS: &[(u32, u32)] = &[
    (8, 4),
    (16, 8),
    (32, 16),
    (32, 32),
    (64, 32),
    (128, 64),
    (256, 128),
];

/// A fully resolved scene: one object, its material, the lights, a camera and a framebuffer.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The ambient light's intensity `Ia`.
    pub ambient: Vec3,
    pub camera: Camera,
    pub object: Object,
    pub material: Material,
    /// In file order. Empty means ambient only.
    pub lights: Vec<Light>,
    pub render: RenderSettings,
    /// The object's mesh in object space, built from `object.mesh` when the scene was loaded.
    /// Rebuild it (e.g. [`Mesh::sphere`]) if you change `object.mesh` afterwards.
    pub mesh: Mesh,
    /// How many lights of each kind a program binds (1 for the course's uniforms; a program
    /// with light arrays binds more, see `roles::Roles::lights_per_kind`).
    pub lights_per_kind: u32,
    /// Images for the samplers a program reads, by uniform name (`[[texture]]`); a sampled
    /// texture the scene does not name gets the built-in checker.
    pub textures: Vec<texture::SceneTexture>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub position: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    /// Vertical field of view, degrees.
    pub fovy_deg: f32,
    pub near: f32,
    pub far: f32,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    pub mesh: MeshSource,
    pub scale: Vec3,
    /// Degrees about X, then Y, then Z (`R = Rz * Ry * Rx`).
    pub rotate_deg: Vec3,
    pub translate: Vec3,
}

#[derive(Debug, Clone, PartialEq)]
pub enum MeshSource {
    /// The course's `Sphere(slices, stacks, radius)`.
    Sphere {
        slices: u32,
        stacks: u32,
        radius: f32,
    },
    /// An OBJ file; the path is already resolved against the scene file's folder.
    Obj { path: PathBuf },
}

/// Phong material coefficients, as the lecture's `SceneObject` (`Ka`, `Kd`, `Ks`, `Ns`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    pub ka: Vec3,
    pub kd: Vec3,
    pub ks: Vec3,
    pub ns: f32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Light {
    Directional(DirectionalLight),
    Point(PointLight),
    Spot(SpotLight),
}

impl Light {
    /// `directional`, `point` or `spot`, as scene files spell the kind.
    pub fn kind(&self) -> &'static str {
        match self {
            Light::Directional(_) => "directional",
            Light::Point(_) => "point",
            Light::Spot(_) => "spot",
        }
    }
}

/// Deposits `radiance` from one direction everywhere (no attenuation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionalLight {
    /// The direction the light travels, unit length (normalized on load, as the lecture's
    /// `DirectionalLight` constructor does). The lighting direction is `L = -direction`.
    pub direction: Vec3,
    pub radiance: Vec3,
}

/// Isotropic; the radiance reaching a point at distance `d` is `intensity / d²`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointLight {
    pub position: Vec3,
    pub intensity: Vec3,
}

/// A point light restricted to a cone around `direction`, with a smooth edge between
/// `falloff_start_deg` (full intensity) and `total_width_deg` (none); both angles are measured
/// from the axis (half-angles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpotLight {
    pub position: Vec3,
    /// The cone's axis as written (not normalized; the reference normalizes it).
    pub direction: Vec3,
    pub intensity: Vec3,
    pub total_width_deg: f32,
    pub falloff_start_deg: f32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// Clear colour, linear RGB (alpha 1).
    pub background: Vec3,
    pub depth_test: bool,
}

/// Why a scene could not be loaded. `span` is a byte range in the TOML text where known.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// TOML syntax, a wrong type, a missing `kind` or an unknown field (toml's message).
    #[error("{message}")]
    Toml {
        message: String,
        span: Option<Range<usize>>,
    },
    /// Well-formed TOML that breaks a rule (see the module documentation).
    #[error("{message}")]
    Invalid {
        message: String,
        span: Option<Range<usize>>,
    },
    #[error("cannot load OBJ {}: {source}", path.display())]
    Obj {
        path: PathBuf,
        #[source]
        source: tobj::LoadError,
        span: Option<Range<usize>>,
    },
    #[error("cannot load the material library of OBJ {}: {source}", path.display())]
    Mtl {
        path: PathBuf,
        #[source]
        source: tobj::LoadError,
        span: Option<Range<usize>>,
    },
    #[error("OBJ {} has no triangles", path.display())]
    EmptyObj {
        path: PathBuf,
        span: Option<Range<usize>>,
    },
    /// A `[[texture]]` file that cannot be read (`missing`: absent, unreadable or over a cap)
    /// or decoded.
    #[error("{message}")]
    Texture {
        message: String,
        span: Option<Range<usize>>,
        missing: bool,
    },
    /// An OBJ or material library refused before it is read: too large, too many triangles,
    /// or not a regular file (`/dev/zero`).
    #[error("{message}")]
    Refused {
        message: String,
        span: Option<Range<usize>>,
    },
}

impl SceneError {
    /// The scene file, its OBJ or its material library could not be opened (missing, a
    /// folder, no permission) or was refused unread (over a size cap): an I/O error, not a
    /// mistake in the scene's contents.
    pub(crate) fn is_missing_file(&self) -> bool {
        match self {
            SceneError::Io { .. } | SceneError::Refused { .. } => true,
            SceneError::Texture { missing, .. } => *missing,
            SceneError::Obj { source, .. } | SceneError::Mtl { source, .. } => {
                matches!(source, tobj::LoadError::OpenFileFailed)
            }
            _ => false,
        }
    }

    /// Byte range in the TOML text this error is about, if known.
    pub fn span(&self) -> Option<Range<usize>> {
        match self {
            SceneError::Io { .. } => None,
            SceneError::Toml { span, .. }
            | SceneError::Invalid { span, .. }
            | SceneError::Obj { span, .. }
            | SceneError::Mtl { span, .. }
            | SceneError::EmptyObj { span, .. }
            | SceneError::Refused { span, .. }
            | SceneError::Texture { span, .. } => span.clone(),
        }
    }

    // Only the tests call it.
    #[cfg(test)]
    /// 1-based (line, column) of the start of [`SceneError::span`] in `text` (column in chars).
    pub(crate) fn line_col(&self, text: &str) -> Option<(usize, usize)> {
        let start = self.span()?.start.min(text.len());
        let before = text.get(..start)?;
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().unwrap_or("").chars().count() + 1;
        Some((line, col))
    }
}

impl Default for Scene {
    /// The lecture's demo scene (see the module documentation); equal to parsing an empty file.
    fn default() -> Self {
        use defaults::*;
        Scene {
            ambient: AMBIENT.into(),
            camera: Camera {
                position: CAMERA_POSITION.into(),
                target: CAMERA_TARGET.into(),
                up: CAMERA_UP.into(),
                fovy_deg: FOVY_DEG,
                near: NEAR,
                far: FAR,
            },
            object: Object {
                mesh: MeshSource::Sphere {
                    slices: SPHERE_SLICES,
                    stacks: SPHERE_STACKS,
                    radius: SPHERE_RADIUS,
                },
                scale: SCALE.into(),
                rotate_deg: ROTATE_DEG.into(),
                translate: TRANSLATE.into(),
            },
            material: Material {
                ka: KA.into(),
                kd: KD.into(),
                ks: KS.into(),
                ns: NS,
            },
            lights: default_lights(),
            render: RenderSettings {
                width: WIDTH,
                height: HEIGHT,
                background: BACKGROUND.into(),
                depth_test: DEPTH_TEST,
            },
            mesh: Mesh::sphere(SPHERE_SLICES, SPHERE_STACKS, SPHERE_RADIUS),
            lights_per_kind: 1,
            textures: Vec::new(),
        }
    }
}

/// The lights used when a scene file has no `light` key: the HW2 skeleton's directional and
/// point lights.
pub(crate) fn default_lights() -> Vec<Light> {
    use defaults::*;
    vec![
        Light::Directional(DirectionalLight {
            direction: Vec3::from(DIR_LIGHT_DIRECTION).normalize(),
            radiance: DIR_LIGHT_RADIANCE.into(),
        }),
        Light::Point(PointLight {
            position: POINT_LIGHT_POSITION.into(),
            intensity: POINT_LIGHT_INTENSITY.into(),
        }),
    ]
}

/// The HW2 skeleton's spot light (what a bare `kind = "spot"` gives): the default scene lends it
/// to a program that reads a spot light, as the skeleton's host does.
pub fn default_spot() -> Light {
    use defaults::*;
    Light::Spot(SpotLight {
        position: SPOT_LIGHT_POSITION.into(),
        direction: SPOT_LIGHT_DIRECTION.into(),
        intensity: SPOT_LIGHT_INTENSITY.into(),
        total_width_deg: SPOT_TOTAL_WIDTH_DEG,
        falloff_start_deg: SPOT_FALLOFF_START_DEG,
    })
}

/// Scene files larger than this are refused unread (a scene is a few hundred bytes).
pub(crate) const MAX_SCENE_BYTES: u64 = 1 << 20;

impl Scene {
    /// The lights a program is given: the first of each kind, in scene order (the binding model
    /// holds one directional, one point and one spot light). The renderer binds these and the
    /// exact reference evaluates only these, so a scene with thousands of lights costs what
    /// three cost, and the reference shows what the program was given.
    pub fn bound_lights(&self) -> Vec<&Light> {
        let mut seen: Vec<&'static str> = Vec::new();
        self.lights
            .iter()
            .filter(|l| {
                let n = seen.iter().filter(|k| **k == l.kind()).count() as u32;
                let bound = n < self.lights_per_kind.max(1);
                if bound {
                    seen.push(l.kind());
                }
                bound
            })
            .collect()
    }

    /// Parses a scene; a relative OBJ path resolves against the current directory.
    pub fn from_toml_str(text: &str) -> Result<Scene, SceneError> {
        raw::parse(text, None)
    }

    /// Parses a scene; a relative OBJ path resolves against `base_dir`.
    pub(crate) fn from_toml_str_in(text: &str, base_dir: &Path) -> Result<Scene, SceneError> {
        raw::parse(text, Some(base_dir))
    }

    /// Reads and parses a scene file; a relative OBJ path resolves against the file's folder.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let text = Self::read_text(path)?;
        Self::parse_file_text(path, &text)
    }

    /// [`Scene::load`] for a command line: an error is a diagnostic, `io` without a span for a
    /// file that cannot be read or is refused unread (the CLI exits 2), otherwise `scene` at its
    /// place in the file, which is added to `db` (exit 1).
    pub fn load_reported(
        db: &mut crate::diagnostics::SourceDb,
        path: &Path,
    ) -> Result<Scene, crate::diagnostics::Diagnostic> {
        use crate::diagnostics::{Diagnostic, Span};
        let (text, e) = match Self::read_text(path) {
            Ok(text) => match Self::parse_file_text(path, &text) {
                Ok(scene) => return Ok(scene),
                Err(e) => (text, e),
            },
            Err(e) => (String::new(), e),
        };
        if e.is_missing_file() {
            return Err(Diagnostic::error("io", e.to_string()).at_path(path));
        }
        let id = db.add(path, text);
        let d = Diagnostic::error("scene", e.to_string());
        Err(match e.span() {
            Some(r) => d.with_span(Span::new(id, r), ""),
            None => d.in_file(id),
        })
    }

    fn parse_file_text(path: &Path, text: &str) -> Result<Scene, SceneError> {
        let dir = path.parent().unwrap_or(Path::new(""));
        raw::parse(text, Some(dir))
    }

    /// A scene file's text: refused unread when it is not a regular file or too large.
    fn read_text(path: &Path) -> Result<String, SceneError> {
        if let Ok(meta) = std::fs::metadata(path) {
            if !meta.is_file() || meta.len() > MAX_SCENE_BYTES {
                return Err(SceneError::Refused {
                    message: format!(
                        "scene file {} is {}; scene files are regular files of at most \
                         {MAX_SCENE_BYTES} bytes",
                        path.display(),
                        if meta.is_file() {
                            format!("{} bytes", meta.len())
                        } else {
                            "not a regular file".to_string()
                        }
                    ),
                    span: None,
                });
            }
        }
        std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// `width / height`, the aspect ratio the projection uses.
    pub(crate) fn aspect(&self) -> f32 {
        self.render.width as f32 / self.render.height as f32
    }

    /// `T * Rz * Ry * Rx * S`, in f32.
    pub fn world_matrix(&self) -> Mat4 {
        let o = &self.object;
        let r = o.rotate_deg;
        Mat4::from_translation(o.translate)
            * Mat4::from_rotation_z(r.z.to_radians())
            * Mat4::from_rotation_y(r.y.to_radians())
            * Mat4::from_rotation_x(r.x.to_radians())
            * Mat4::from_scale(o.scale)
    }

    /// `T * Rz * Ry * Rx * S`, in f64.
    pub(crate) fn world_matrix_f64(&self) -> DMat4 {
        let o = &self.object;
        let r = o.rotate_deg.as_dvec3();
        DMat4::from_translation(o.translate.as_dvec3())
            * DMat4::from_rotation_z(r.z.to_radians())
            * DMat4::from_rotation_y(r.y.to_radians())
            * DMat4::from_rotation_x(r.x.to_radians())
            * DMat4::from_scale(o.scale.as_dvec3())
    }

    /// `glm::lookAt(position, target, up)`, in f32.
    pub(crate) fn view_matrix(&self) -> Mat4 {
        let c = &self.camera;
        Mat4::look_at_rh(c.position, c.target, c.up)
    }

    /// `glm::lookAt(position, target, up)`, in f64.
    pub(crate) fn view_matrix_f64(&self) -> DMat4 {
        let c = &self.camera;
        DMat4::look_at_rh(c.position.as_dvec3(), c.target.as_dvec3(), c.up.as_dvec3())
    }

    /// `glm::perspective(radians(fovy), width / height, near, far)`, in f32.
    pub(crate) fn proj_matrix(&self) -> Mat4 {
        let c = &self.camera;
        Mat4::perspective_rh_gl(c.fovy_deg.to_radians(), self.aspect(), c.near, c.far)
    }

    /// `glm::perspective(radians(fovy), width / height, near, far)`, in f64.
    pub(crate) fn proj_matrix_f64(&self) -> DMat4 {
        let c = &self.camera;
        let aspect = f64::from(self.render.width) / f64::from(self.render.height);
        DMat4::perspective_rh_gl(
            f64::from(c.fovy_deg).to_radians(),
            aspect,
            f64::from(c.near),
            f64::from(c.far),
        )
    }

    // Only the tests call it.
    #[cfg(test)]
    /// `proj * view * world`, in f32 (multiplied in that order, as the lecture does).
    pub(crate) fn mvp(&self) -> Mat4 {
        self.proj_matrix() * self.view_matrix() * self.world_matrix()
    }

    // Only the tests call it.
    #[cfg(test)]
    /// `proj * view * world`, in f64.
    pub(crate) fn mvp_f64(&self) -> DMat4 {
        self.proj_matrix_f64() * self.view_matrix_f64() * self.world_matrix_f64()
    }

    /// The lecture's `normalMatrix = transpose(inverse(view * world))` (view space), in f32.
    pub fn normal_matrix(&self) -> Mat4 {
        (self.view_matrix() * self.world_matrix())
            .inverse()
            .transpose()
    }

    // Only the tests call it.
    #[cfg(test)]
    /// `transpose(inverse(view * world))`, in f64.
    pub(crate) fn normal_matrix_f64(&self) -> DMat4 {
        (self.view_matrix_f64() * self.world_matrix_f64())
            .inverse()
            .transpose()
    }

    /// `transpose(inverse(world))`: the world-space normal matrix (HW2 skeleton), in f32.
    pub(crate) fn world_normal_matrix(&self) -> Mat4 {
        self.world_matrix().inverse().transpose()
    }

    // Only the tests call it.
    #[cfg(test)]
    /// `transpose(inverse(world))`, in f64.
    pub(crate) fn world_normal_matrix_f64(&self) -> DMat4 {
        self.world_matrix_f64().inverse().transpose()
    }

    /// Re-tessellates a sphere object (`slices` x `stacks`, same radius); no effect on an OBJ.
    pub fn set_sphere(&mut self, slices: u32, stacks: u32) {
        if let MeshSource::Sphere { radius, .. } = self.object.mesh {
            let (slices, stacks) = (slices.max(3), stacks.max(2));
            self.object.mesh = MeshSource::Sphere {
                slices,
                stacks,
                radius,
            };
            self.mesh = Mesh::sphere(slices, stacks, radius);
        }
    }

    /// The camera position in f64 (the eye for `V = normalize(eye - P)`).
    pub(crate) fn eye_f64(&self) -> DVec3 {
        self.camera.position.as_dvec3()
    }
}

#[cfg(test)]
mod tests;
