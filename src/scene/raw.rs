//! The TOML layer: every field optional and spanned, then resolved into a [`Scene`] with the
//! rules of the module documentation checked, each failure pointing at the offending value.

use std::ops::Range;
use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::Deserialize;
use toml::Spanned;

use super::defaults::*;
use super::mesh::{self, ObjLoadError};
use super::{
    Camera, DirectionalLight, Light, Material, Mesh, MeshSource, Object, PointLight,
    RenderSettings, Scene, SceneError, SpotLight,
};

type Field<T> = Option<Spanned<T>>;

/// Three numbers, exactly: serde's `[f32; 3]` would take the first three of a longer array and
/// drop the rest without a word.
#[derive(Debug, Clone, Copy)]
struct V3([f32; 3]);

impl<'de> Deserialize<'de> for V3 {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<V3, D::Error> {
        let v = Vec::<f32>::deserialize(d)?;
        <[f32; 3]>::try_from(v.as_slice()).map(V3).map_err(|_| {
            serde::de::Error::custom(format!(
                "expected an array of 3 numbers, got {} element{}",
                v.len(),
                if v.len() == 1 { "" } else { "s" }
            ))
        })
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    ambient: Field<V3>,
    camera: Option<RawCamera>,
    object: Option<RawObject>,
    material: Option<RawMaterial>,
    light: Option<Vec<Spanned<RawLight>>>,
    texture: Option<Vec<Spanned<RawTexture>>>,
    render: Option<RawRender>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTexture {
    uniform: Spanned<String>,
    file: Field<String>,
    faces: Field<Vec<String>>,
    filter: Field<String>,
    wrap: Field<String>,
    mipmaps: Field<bool>,
    map: Field<String>,
}

/// Textures a scene may name.
pub(crate) const MAX_TEXTURES: usize = 16;

fn resolve_texture(
    t: &Spanned<RawTexture>,
    base_dir: Option<&Path>,
) -> Result<super::texture::SceneTexture, SceneError> {
    use super::texture::{Filter, Sampling, Wrap};
    let t_ref = t.get_ref();
    let uniform = t_ref.uniform.get_ref().trim().to_string();
    if uniform.is_empty() {
        return Err(invalid(
            Some(t_ref.uniform.span()),
            "`uniform` names the sampler the image is for",
        ));
    }
    let mut sampling = Sampling::default();
    if let Some(f) = &t_ref.filter {
        sampling.filter = match f.get_ref().as_str() {
            "linear" => Filter::Linear,
            "nearest" => Filter::Nearest,
            other => {
                return Err(invalid(
                    Some(f.span()),
                    format!("`filter` is \"linear\" or \"nearest\", got \"{other}\""),
                ))
            }
        };
    }
    if let Some(w) = &t_ref.wrap {
        sampling.wrap = match w.get_ref().as_str() {
            "repeat" => Wrap::Repeat,
            "clamp" => Wrap::Clamp,
            other => {
                return Err(invalid(
                    Some(w.span()),
                    format!("`wrap` is \"repeat\" or \"clamp\", got \"{other}\""),
                ))
            }
        };
    }
    if let Some(m) = &t_ref.mipmaps {
        sampling.mipmaps = *m.get_ref();
    }
    let (image, path, cube) =
        match (&t_ref.file, &t_ref.faces) {
            (Some(file), None) => {
                let (image, path) = load_texture(file.get_ref(), Some(file.span()), base_dir)?;
                (image, path, false)
            }
            (None, Some(faces)) => {
                let image = load_faces(faces, base_dir)?;
                let path = PathBuf::from(faces.get_ref().first().cloned().unwrap_or_default());
                (image, path, true)
            }
            _ => return Err(invalid(
                Some(t.span()),
                "a texture has either `file` (a 2D image) or `faces` (a cube map's six), not both",
            )),
        };
    let map = match &t_ref.map {
        None => super::texture::MapKind::from_name(&uniform),
        Some(m) => super::texture::MapKind::parse(m.get_ref()).ok_or_else(|| {
            invalid(
                Some(m.span()),
                format!(
                    "`map` is \"ka\", \"kd\", \"ks\", \"normal\" or \"other\", got \"{}\"",
                    m.get_ref()
                ),
            )
        })?,
    };
    Ok(super::texture::SceneTexture {
        map,
        uniform,
        image: std::sync::Arc::new(image),
        sampling,
        origin: path.display().to_string(),
        cube,
    })
}

/// A texture file, relative to the scene's folder.
fn load_texture(
    file: &str,
    span: Option<std::ops::Range<usize>>,
    base_dir: Option<&Path>,
) -> Result<(super::texture::TextureImage, PathBuf), SceneError> {
    use super::texture::{TextureError, TextureImage};
    let rel = Path::new(file);
    let path = match base_dir {
        Some(d) if rel.is_relative() => d.join(rel),
        _ => rel.to_path_buf(),
    };
    let image = TextureImage::load(&path).map_err(|e| match e {
        TextureError::Io { path, source } => SceneError::Texture {
            message: format!("cannot read texture {}: {source}", path.display()),
            span: span.clone(),
            missing: true,
        },
        TextureError::Refused(message) => SceneError::Texture {
            message,
            span: span.clone(),
            missing: true,
        },
        other => SceneError::Texture {
            message: other.to_string(),
            span: span.clone(),
            missing: false,
        },
    })?;
    Ok((image, path))
}

/// A cube map's six faces (GL order), square and of one size, stacked into one strip.
fn load_faces(
    faces: &Spanned<Vec<String>>,
    base_dir: Option<&Path>,
) -> Result<super::texture::TextureImage, SceneError> {
    let span = Some(faces.span());
    if faces.get_ref().len() != 6 {
        return Err(invalid(
            span,
            format!(
                "`faces` lists a cube map's six images (+X, -X, +Y, -Y, +Z, -Z), got {}",
                faces.get_ref().len()
            ),
        ));
    }
    let mut strip: Option<super::texture::TextureImage> = None;
    for f in faces.get_ref() {
        let (img, path) = load_texture(f, span.clone(), base_dir)?;
        let side = strip.as_ref().map_or(img.width, |s| s.width);
        if img.width != img.height || img.width != side {
            return Err(invalid(
                span,
                format!(
                    "cube map faces are square and of one size: {} is {}x{}, the first {side}x{side}",
                    path.display(),
                    img.width,
                    img.height
                ),
            ));
        }
        match &mut strip {
            None => strip = Some(img),
            Some(s) => {
                s.height += img.height;
                s.rgba.extend_from_slice(&img.rgba);
            }
        }
    }
    Ok(strip.expect("six faces"))
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    position: Field<V3>,
    target: Field<V3>,
    up: Field<V3>,
    fovy: Field<f32>,
    near: Field<f32>,
    far: Field<f32>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawObject {
    mesh: Field<String>,
    slices: Field<u32>,
    stacks: Field<u32>,
    radius: Field<f32>,
    scale: Field<V3>,
    rotate: Field<V3>,
    translate: Field<V3>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawMaterial {
    ka: Field<V3>,
    kd: Field<V3>,
    ks: Field<V3>,
    ns: Field<f32>,
}

/// One flat table for all kinds, so a field of the wrong kind gets its own message and span
/// (an internally tagged serde enum would buffer the table and lose the spans).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLight {
    kind: Spanned<String>,
    position: Field<V3>,
    direction: Field<V3>,
    radiance: Field<V3>,
    intensity: Field<V3>,
    total_width: Field<f32>,
    falloff_start: Field<f32>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawRender {
    width: Field<u32>,
    height: Field<u32>,
    background: Field<V3>,
    depth_test: Field<bool>,
}

pub(super) fn parse(text: &str, base_dir: Option<&Path>) -> Result<Scene, SceneError> {
    let raw: RawScene = toml::from_str(text).map_err(|e| SceneError::Toml {
        message: match e.span().and_then(|s| key_before(text, s.start)) {
            Some(key) if !e.message().contains(&format!("`{key}`")) => {
                format!("`{key}`: {}", e.message())
            }
            _ => e.message().to_string(),
        },
        span: e.span(),
    })?;
    resolve(raw, base_dir)
}

/// The key of the `key = value` line a byte offset is on, for naming the field in type errors
/// (toml's own message names the expected type, not the field).
fn key_before(text: &str, offset: usize) -> Option<&str> {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let (key, _) = text[line_start..offset].split_once('=')?;
    let key = key.trim();
    let ok = !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.');
    ok.then_some(key)
}

fn invalid(span: Option<Range<usize>>, message: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        message: message.into(),
        span,
    }
}

fn check_number(x: f32, span: &Range<usize>, name: &str) -> Result<(), SceneError> {
    if !x.is_finite() || x.abs() > MAX_MAGNITUDE {
        return Err(invalid(
            Some(span.clone()),
            format!("`{name}` must be finite with magnitude at most {MAX_MAGNITUDE:e}, got {x}"),
        ));
    }
    Ok(())
}

/// A checked scalar and where it was written (None: the default).
fn scalar(
    f: &Field<f32>,
    default: f32,
    name: &str,
) -> Result<(f32, Option<Range<usize>>), SceneError> {
    match f {
        None => Ok((default, None)),
        Some(s) => {
            check_number(*s.get_ref(), &s.span(), name)?;
            Ok((*s.get_ref(), Some(s.span())))
        }
    }
}

fn vec3(
    f: &Field<V3>,
    default: [f32; 3],
    name: &str,
) -> Result<(Vec3, Option<Range<usize>>), SceneError> {
    match f {
        None => Ok((default.into(), None)),
        Some(s) => {
            for &x in &s.get_ref().0 {
                check_number(x, &s.span(), name)?;
            }
            Ok((s.get_ref().0.into(), Some(s.span())))
        }
    }
}

fn resolve(raw: RawScene, base_dir: Option<&Path>) -> Result<Scene, SceneError> {
    let (ambient, _) = vec3(&raw.ambient, AMBIENT, "ambient")?;
    let camera = resolve_camera(&raw.camera.unwrap_or_default())?;
    let render = resolve_render(&raw.render.unwrap_or_default())?;
    let raw_object = raw.object.unwrap_or_default();
    let (object, mesh, mtl) = resolve_object(&raw_object, base_dir)?;
    let mtl_maps = mtl.maps.clone();
    let material = resolve_material(&raw.material.unwrap_or_default(), mtl)?;
    let lights = match raw.light {
        None => super::default_lights(),
        Some(list) if list.len() > MAX_LIGHTS => {
            return Err(invalid(
                Some(list[MAX_LIGHTS].span()),
                format!(
                    "a scene has at most {MAX_LIGHTS} lights, this one has {}",
                    list.len()
                ),
            ))
        }
        Some(list) => list.iter().map(resolve_light).collect::<Result<_, _>>()?,
    };
    let textures = match &raw.texture {
        None => Vec::new(),
        Some(list) if list.len() > MAX_TEXTURES => {
            return Err(invalid(
                Some(list[MAX_TEXTURES].span()),
                format!(
                    "a scene has at most {MAX_TEXTURES} textures, this one has {}",
                    list.len()
                ),
            ))
        }
        Some(list) => {
            let mut out: Vec<super::texture::SceneTexture> = Vec::new();
            for t in list {
                let tex = resolve_texture(t, base_dir)?;
                if out.iter().any(|o| o.uniform == tex.uniform) {
                    return Err(invalid(
                        Some(t.get_ref().uniform.span()),
                        format!("two textures for `{}`", tex.uniform),
                    ));
                }
                out.push(tex);
            }
            out
        }
    };
    // The .mtl's maps, each for the sampler whose name means that map (`mapKd`,
    // `material.diffuse`), unless a `[[texture]]` already gives that map.
    let mut textures = textures;
    if let MeshSource::Obj { path } = &object.mesh {
        let dir = path.parent().unwrap_or(Path::new("."));
        let span = raw_object.mesh.as_ref().map(|m| m.span());
        for (map, file) in mtl_maps {
            if map == super::texture::MapKind::Other || textures.iter().any(|t| t.map == map) {
                continue;
            }
            let p = dir.join(&file);
            let image =
                super::texture::TextureImage::load(&p).map_err(|e| SceneError::Texture {
                    message: format!("the .mtl's map for {map:?}: {e}"),
                    span: span.clone(),
                    missing: !matches!(e, super::texture::TextureError::Decode { .. }),
                })?;
            textures.push(super::texture::SceneTexture {
                uniform: String::new(),
                image: std::sync::Arc::new(image),
                sampling: super::texture::Sampling::default(),
                map,
                origin: p.display().to_string(),
                cube: false,
            });
        }
    }
    Ok(Scene {
        ambient,
        camera,
        object,
        material,
        lights,
        render,
        mesh,
        lights_per_kind: 1,
        textures,
    })
}

fn resolve_camera(c: &RawCamera) -> Result<Camera, SceneError> {
    let (position, pos_span) = vec3(&c.position, CAMERA_POSITION, "camera.position")?;
    let (target, target_span) = vec3(&c.target, CAMERA_TARGET, "camera.target")?;
    let (up, up_span) = vec3(&c.up, CAMERA_UP, "camera.up")?;
    let (fovy_deg, fovy_span) = scalar(&c.fovy, FOVY_DEG, "camera.fovy")?;
    let (near, near_span) = scalar(&c.near, NEAR, "camera.near")?;
    let (far, far_span) = scalar(&c.far, FAR, "camera.far")?;

    let forward = target - position;
    if forward.length() < 1e-6 {
        return Err(invalid(
            pos_span.or(target_span),
            "camera.position and camera.target must differ",
        ));
    }
    // look_at with `up` parallel to the view direction has no defined right vector (NaN).
    if up.length() < 1e-6 || forward.normalize().cross(up.normalize()).length() < 1e-6 {
        return Err(invalid(
            up_span.or(pos_span).or(target_span),
            "camera.up must be non-zero and not parallel to the view direction (target - position)",
        ));
    }
    if !(fovy_deg > 0.0 && fovy_deg < 180.0) {
        return Err(invalid(
            fovy_span,
            format!("camera.fovy must be in (0, 180) degrees, got {fovy_deg}"),
        ));
    }
    if near <= 0.0 {
        return Err(invalid(
            near_span,
            format!("camera.near must be > 0, got {near}"),
        ));
    }
    if far <= near {
        return Err(invalid(
            far_span.or(near_span),
            format!("camera.far ({far}) must be greater than camera.near ({near})"),
        ));
    }
    Ok(Camera {
        position,
        target,
        up,
        fovy_deg,
        near,
        far,
    })
}

fn resolve_render(r: &RawRender) -> Result<RenderSettings, SceneError> {
    let size = |f: &Field<u32>, default: u32, name: &str| -> Result<u32, SceneError> {
        match f {
            None => Ok(default),
            Some(s) if (1..=MAX_SIZE).contains(s.get_ref()) => Ok(*s.get_ref()),
            Some(s) => Err(invalid(
                Some(s.span()),
                format!(
                    "render.{name} must be in 1..={MAX_SIZE}, got {}",
                    s.get_ref()
                ),
            )),
        }
    };
    Ok(RenderSettings {
        width: size(&r.width, WIDTH, "width")?,
        height: size(&r.height, HEIGHT, "height")?,
        background: vec3(&r.background, BACKGROUND, "render.background")?.0,
        depth_test: r.depth_test.as_ref().map_or(DEPTH_TEST, |s| *s.get_ref()),
    })
}

fn resolve_object(
    o: &RawObject,
    base_dir: Option<&Path>,
) -> Result<(Object, Mesh, mesh::MtlValues), SceneError> {
    let (scale, scale_span) = vec3(&o.scale, SCALE, "object.scale")?;
    // The normal matrix needs an invertible world matrix, in f32 too (1/1e-6 is far from
    // f32 overflow; a subnormal scale would invert to infinity).
    if scale.abs().min_element() < 1e-6 {
        return Err(invalid(
            scale_span,
            "object.scale components must have magnitude at least 1e-6 (the world matrix must be invertible)",
        ));
    }
    let (rotate_deg, _) = vec3(&o.rotate, ROTATE_DEG, "object.rotate")?;
    let (translate, _) = vec3(&o.translate, TRANSLATE, "object.translate")?;

    let is_sphere = o.mesh.as_ref().is_none_or(|m| m.get_ref() == "sphere");
    let (source, mesh, mtl) = if is_sphere {
        let slices = uint_at_least(&o.slices, SPHERE_SLICES, 3, "object.slices")?;
        let stacks = uint_at_least(&o.stacks, SPHERE_STACKS, 2, "object.stacks")?;
        let (radius, radius_span) = scalar(&o.radius, SPHERE_RADIUS, "object.radius")?;
        if radius <= 0.0 {
            return Err(invalid(
                radius_span,
                format!("object.radius must be > 0, got {radius}"),
            ));
        }
        (
            MeshSource::Sphere {
                slices,
                stacks,
                radius,
            },
            Mesh::sphere(slices, stacks, radius),
            mesh::MtlValues::default(),
        )
    } else {
        for (name, span) in [
            ("slices", o.slices.as_ref().map(Spanned::span)),
            ("stacks", o.stacks.as_ref().map(Spanned::span)),
            ("radius", o.radius.as_ref().map(|s| s.span())),
        ] {
            if span.is_some() {
                return Err(invalid(
                    span,
                    format!("object.{name} only applies to mesh = \"sphere\""),
                ));
            }
        }
        let spanned = o
            .mesh
            .as_ref()
            .expect("not a sphere, so a mesh path was given");
        let span = Some(spanned.span());
        let given = Path::new(spanned.get_ref());
        let path = match base_dir {
            Some(dir) if given.is_relative() => dir.join(given),
            _ => given.to_path_buf(),
        };
        let (mesh, mtl) = mesh::load_obj(&path).map_err(|e| match e {
            ObjLoadError::Obj(source) => SceneError::Obj {
                path: path.clone(),
                source,
                span: span.clone(),
            },
            ObjLoadError::Mtl(source) => SceneError::Mtl {
                path: path.clone(),
                source,
                span: span.clone(),
            },
            ObjLoadError::Empty => SceneError::EmptyObj {
                path: path.clone(),
                span: span.clone(),
            },
            ObjLoadError::Refused(message) => SceneError::Refused {
                message,
                span: span.clone(),
            },
        })?;
        (MeshSource::Obj { path }, mesh, mtl)
    };
    let object = Object {
        mesh: source,
        scale,
        rotate_deg,
        translate,
    };
    Ok((object, mesh, mtl))
}

fn uint_at_least(f: &Field<u32>, default: u32, min: u32, name: &str) -> Result<u32, SceneError> {
    match f {
        None => Ok(default),
        Some(s) if *s.get_ref() >= min && *s.get_ref() <= 4096 => Ok(*s.get_ref()),
        Some(s) => Err(invalid(
            Some(s.span()),
            format!("`{name}` must be in {min}..=4096, got {}", s.get_ref()),
        )),
    }
}

/// Per field: the `[material]` table, else the `.mtl`, else the lecture's default.
fn resolve_material(m: &RawMaterial, mtl: mesh::MtlValues) -> Result<Material, SceneError> {
    let (ka, _) = vec3(&m.ka, mtl.ka.unwrap_or(KA), "material.ka")?;
    let (kd, _) = vec3(&m.kd, mtl.kd.unwrap_or(KD), "material.kd")?;
    let (ks, _) = vec3(&m.ks, mtl.ks.unwrap_or(KS), "material.ks")?;
    let (ns, ns_span) = scalar(&m.ns, mtl.ns.unwrap_or(NS), "material.ns")?;
    // Values from the .mtl are checked too (they have no TOML span): an asset with `Ns -1` or
    // `Kd nan` is as unusable as a scene file that says so.
    for (name, v) in [("ka", ka), ("kd", kd), ("ks", ks)] {
        if v.to_array()
            .iter()
            .any(|x| !x.is_finite() || x.abs() > MAX_MAGNITUDE)
        {
            return Err(invalid(
                None,
                format!("material {name} from the .mtl is not a usable number: {v}"),
            ));
        }
    }
    if !ns.is_finite() || !(0.0..=MAX_MAGNITUDE).contains(&ns) {
        return Err(invalid(
            ns_span,
            format!("material ns must be in 0..={MAX_MAGNITUDE:e}, got {ns}"),
        ));
    }
    Ok(Material { ka, kd, ks, ns })
}

fn resolve_light(l: &Spanned<RawLight>) -> Result<Light, SceneError> {
    let table_span = Some(l.span());
    let l = l.get_ref();
    let kind = l.kind.get_ref().as_str();
    let allowed: &[&str] = match kind {
        "directional" => &["direction", "radiance"],
        "point" => &["position", "intensity"],
        "spot" => &[
            "position",
            "direction",
            "intensity",
            "total_width",
            "falloff_start",
        ],
        other => {
            return Err(invalid(
                Some(l.kind.span()),
                format!(
                    "unknown light kind `{other}`, expected \"directional\", \"point\" or \"spot\""
                ),
            ))
        }
    };
    let present = [
        ("position", l.position.as_ref().map(|s| s.span())),
        ("direction", l.direction.as_ref().map(|s| s.span())),
        ("radiance", l.radiance.as_ref().map(|s| s.span())),
        ("intensity", l.intensity.as_ref().map(|s| s.span())),
        ("total_width", l.total_width.as_ref().map(|s| s.span())),
        ("falloff_start", l.falloff_start.as_ref().map(|s| s.span())),
    ];
    for (name, span) in present {
        if span.is_some() && !allowed.contains(&name) {
            let hint = match (kind, name) {
                ("directional", "intensity") => " (a directional light has `radiance`)",
                (_, "radiance") => " (a point or spot light has `intensity`)",
                _ => "",
            };
            return Err(invalid(
                span,
                format!(
                    "`{name}` does not apply to a {kind} light{hint}; its fields are: {}",
                    allowed.join(", ")
                ),
            ));
        }
    }
    let nonzero = |v: Vec3, span: Option<Range<usize>>, name: &str| {
        if v.length() < 1e-12 {
            Err(invalid(
                span.or(table_span.clone()),
                format!("light `{name}` must be non-zero"),
            ))
        } else {
            Ok(v)
        }
    };
    Ok(match kind {
        "directional" => {
            let (d, d_span) = vec3(&l.direction, DIR_LIGHT_DIRECTION, "direction")?;
            Light::Directional(DirectionalLight {
                direction: nonzero(d, d_span, "direction")?.normalize(),
                radiance: vec3(&l.radiance, DIR_LIGHT_RADIANCE, "radiance")?.0,
            })
        }
        "point" => Light::Point(PointLight {
            position: vec3(&l.position, POINT_LIGHT_POSITION, "position")?.0,
            intensity: vec3(&l.intensity, POINT_LIGHT_INTENSITY, "intensity")?.0,
        }),
        _ => {
            let (d, d_span) = vec3(&l.direction, SPOT_LIGHT_DIRECTION, "direction")?;
            let (total, total_span) = scalar(&l.total_width, SPOT_TOTAL_WIDTH_DEG, "total_width")?;
            let (start, start_span) =
                scalar(&l.falloff_start, SPOT_FALLOFF_START_DEG, "falloff_start")?;
            if !(0.0..=180.0).contains(&total) {
                return Err(invalid(
                    total_span,
                    format!("total_width must be in [0, 180] degrees, got {total}"),
                ));
            }
            if !(0.0..=total).contains(&start) {
                return Err(invalid(
                    start_span.or(total_span),
                    format!(
                        "falloff_start ({start}) must be in [0, total_width = {total}] degrees"
                    ),
                ));
            }
            Light::Spot(SpotLight {
                position: vec3(&l.position, SPOT_LIGHT_POSITION, "position")?.0,
                direction: nonzero(d, d_span, "direction")?,
                intensity: vec3(&l.intensity, SPOT_LIGHT_INTENSITY, "intensity")?.0,
                total_width_deg: total,
                falloff_start_deg: start,
            })
        }
    })
}
