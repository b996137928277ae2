//! The exact reference image: the lecture's lighting formulas evaluated in f64, per pixel, on
//! the analytic sphere (no tessellation), for comparison with what a student's shader renders.
//!
//! In: a [`Scene`] whose object is `mesh = "sphere"` and a [`Model`]. Out: a [`ReferenceImage`]
//! of linear RGB per pixel, a coverage mask (the pixel centre's ray hits the object) and the
//! scene's background elsewhere. An OBJ scene is a [`ReferenceError::UnsupportedMesh`].
//!
//! # Geometry
//!
//! Pixel `(x, y)` with `(0, 0)` at the TOP-left (as a wgpu readback gives it) has its centre at
//! NDC `((x + 0.5) / w * 2 - 1, 1 - (y + 0.5) / h * 2)` (NDC y up). Its ray runs from the near
//! plane (NDC z = -1) to the far plane (z = +1), both unprojected with `inverse(proj * view)`,
//! so clipping matches GL's. The ray is intersected in object space (through
//! `inverse(world)`, which handles non-uniform scale and rotation exactly) with the sphere of
//! the scene's radius; the nearest hit between the planes wins (what the depth test keeps; the
//! reference always resolves visibility that way). The world-space normal is
//! `normalize(transpose(inverse(world)) * (p_obj / radius))`, outward, never flipped toward the
//! viewer (students use the interpolated mesh normal as is), even for a hit on the inside when
//! the near plane cuts the sphere.
//!
//! # Shading (world space, nothing added)
//!
//! The lights are the scene's bound ones ([`Scene::bound_lights`]: the first of each kind, what
//! the renderer gives a program); further lights are not evaluated.
//!
//! `V = normalize(eye - P)`, and per light a unit `L` toward the light and a radiance `I`:
//! directional `L = -normalize(direction)`, `I = radiance`; point `L = normalize(pos - P)`,
//! `I = intensity / d²`; spot as point, times `smoothstep(cos(total_width), cos(falloff_start),
//! dot(-L, normalize(axis)))` (pbrt-v4's spot falloff, both angles measured from the axis; equal
//! angles give a hard edge). Then
//!
//! `color = ka·Ia + Σ I·(kd·max(0, N·L) + ks·s^Ns)`, with
//! Phong `s = max(0, V·R)`, `R = 2(N·L)N − L`, or Blinn-Phong `s = max(0, N·H)`,
//! `H = normalize(L + V)`.
//!
//! There is no gating of the specular term by `N·L`, no energy normalization, no clamping
//! (except in [`ReferenceImage::to_rgba8`]), no gamma.
//!
//! # Edge cases (the result is always finite)
//!
//! - `Ns = 0`: `s^0 = 1` for every `s`, including `0^0 = 1`, as IEEE `pow` (and Rust's `powf`)
//!   defines it; so the specular term is `ks·I` everywhere, even facing away from the light.
//! - `L = -V` exactly (Blinn-Phong): `L + V = 0` has no direction; `H` is taken as the zero
//!   vector, so `N·H = 0` and the term is `0^Ns` (0, or 1 when `Ns = 0`).
//! - A point or spot light exactly on the shaded point (`d = 0`): `d²` is floored at
//!   [`MIN_DISTANCE_SQUARED`] (1e-12, i.e. d = 1e-6) and `L = N` (the limit approached from
//!   outside the surface). The floor only changes points within 1e-6 of the light, which is
//!   below the f32 resolution the GPU works at for a unit-sized scene, and keeps `I / d²` finite
//!   and so large that it saturates to white in 8 bits, as a student's `I / d²` does nearby.
//! - The scene loader rejects non-finite and huge (> 1e6) inputs, zero scale and degenerate
//!   cameras, so no sum can overflow and every matrix is invertible.

use glam::{DMat3, DMat4, DVec3};
use rayon::prelude::*;

use crate::scene::texture::Derivatives;

use crate::scene::{Light, MeshSource, Scene};

/// The floor on the squared light distance, see the module documentation.
pub(crate) const MIN_DISTANCE_SQUARED: f64 = 1e-12;

/// Which specular term the lecture's formula uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Model {
    /// `max(0, V·R)^n`, `R = 2(N·L)N − L`.
    Phong,
    /// `max(0, N·H)^n`, `H = normalize(L + V)`.
    BlinnPhong,
    /// LearnOpenGL's convention ("Multiple lights"), from the scene's lecture quantities: each
    /// light carries the ambient light and scales it with its own falloff,
    /// `Σ f·(Ka·Ia + I·(Kd·max(0, N·L) + Ks·max(0, V·R)^n))` with `f = cone / d²` for a local
    /// light (attenuation c, l, q = 0, 0, 1) and `f = 1` for a directional one, and a spot edge
    /// linear in the cosine, `clamp((cos θ − cos total)/(cos start − cos total), 0, 1)`.
    #[serde(rename = "learnopengl")]
    LearnOpenGl,
}

impl Model {
    // Only the tests call it.
    #[cfg(test)]
    pub(crate) const ALL: [Model; 2] = [Model::Phong, Model::BlinnPhong];

    /// The model a program's name says: Phong unless the name says Blinn.
    pub fn of_program(name: &str) -> Model {
        if name.to_ascii_lowercase().contains("blinn") {
            Model::BlinnPhong
        } else {
            Model::Phong
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    /// The analytic reference only knows the sphere.
    #[error("the reference renderer supports only mesh = \"sphere\", not {}", path.display())]
    UnsupportedMesh { path: std::path::PathBuf },
}

/// The reference image, row-major from the top-left pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceImage {
    pub width: u32,
    pub height: u32,
    /// Linear RGB, unclamped.
    pub rgb: Vec<[f64; 3]>,
    /// True where the pixel centre's ray hits the object.
    pub mask: Vec<bool>,
}

impl ReferenceImage {
    fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.width as usize + x as usize
    }

    pub fn pixel(&self, x: u32, y: u32) -> [f64; 3] {
        self.rgb[self.index(x, y)]
    }

    pub fn covered(&self, x: u32, y: u32) -> bool {
        self.mask[self.index(x, y)]
    }

    /// 8-bit RGBA as GL's default (linear, non-sRGB) framebuffer stores it: each channel
    /// clamped to [0, 1], then `round(v * 255)`; alpha 255 (the lecture clears with alpha 1).
    pub fn to_rgba8(&self) -> image::RgbaImage {
        let data = self
            .rgb
            .iter()
            .flat_map(|c| [to_unorm8(c[0]), to_unorm8(c[1]), to_unorm8(c[2]), 255])
            .collect();
        image::RgbaImage::from_raw(self.width, self.height, data).expect("buffer size matches")
    }

    // Only the tests call it.
    #[cfg(test)]
    /// The unclamped linear values as f32.
    pub(crate) fn to_rgb32f(&self) -> image::Rgb32FImage {
        let data = self.rgb.iter().flat_map(|c| c.map(|v| v as f32)).collect();
        image::Rgb32FImage::from_raw(self.width, self.height, data).expect("buffer size matches")
    }

    /// [`interior_mask`] of this image's coverage.
    pub(crate) fn interior_mask(&self, k: u32) -> Vec<bool> {
        interior_mask(&self.mask, self.width, self.height, k)
    }
}

/// A linear value as an 8-bit unorm: clamp to [0, 1], `round(v * 255)`.
pub(crate) fn to_unorm8(v: f64) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// The covered pixels at least `k + 1` pixels (Chebyshev distance) from any uncovered pixel:
/// a pixel is kept when the whole `(2k + 1)²` square around it is covered. Pixels outside the
/// image do not count as uncovered (the image border is no silhouette). `k = 0` returns
/// `mask` unchanged. Used to compare a shader with the reference away from the silhouette,
/// where the tessellated and the analytic sphere disagree about coverage.
pub(crate) fn interior_mask(mask: &[bool], width: u32, height: u32, k: u32) -> Vec<bool> {
    let (w, h, k) = (width as usize, height as usize, k as usize);
    assert_eq!(mask.len(), w * h, "mask size is width * height");
    // Separable erosion: a row pass then a column pass, each a sliding window over a prefix
    // count of uncovered pixels (linear in the image size whatever k is).
    let erode_1d = |get: &dyn Fn(usize) -> bool, n: usize, out: &mut dyn FnMut(usize, bool)| {
        let mut holes = vec![0usize; n + 1];
        for i in 0..n {
            holes[i + 1] = holes[i] + usize::from(!get(i));
        }
        for i in 0..n {
            let (lo, hi) = (i.saturating_sub(k), (i + k + 1).min(n));
            out(i, holes[hi] - holes[lo] == 0);
        }
    };
    let mut rows = vec![false; w * h];
    for y in 0..h {
        erode_1d(&|x| mask[y * w + x], w, &mut |x, v| rows[y * w + x] = v);
    }
    let mut out = vec![false; w * h];
    for x in 0..w {
        erode_1d(&|y| rows[y * w + x], h, &mut |y, v| out[y * w + x] = v);
    }
    out
}

/// Renders the reference image of `scene` (see the module documentation), rows in parallel.
pub fn render_reference(scene: &Scene, model: Model) -> Result<ReferenceImage, ReferenceError> {
    let tracer = Tracer::new(scene)?;
    let shader = Shader::new(scene, model);
    let maps = Maps::of(scene);
    let mipmapped = maps.mipmapped();
    let (w, h) = (scene.render.width, scene.render.height);
    let background = scene.render.background.as_dvec3().to_array();
    let mut rgb = vec![background; w as usize * h as usize];
    let mut mask = vec![false; rgb.len()];
    let (xs, ys) = tracer.screen_bounds(w, h);
    rgb.par_chunks_mut(w as usize)
        .zip(mask.par_chunks_mut(w as usize))
        .enumerate()
        .filter(|(y, _)| ys.contains(&(*y as u32)))
        .for_each(|(y, (rgb_row, mask_row))| {
            for x in xs.clone() {
                if let Some(hit) = tracer.trace(x, y as u32) {
                    let d = mipmapped.then(|| tracer.derivatives(x, y as u32, &hit));
                    let k = maps.at(&shader, hit.uv, d);
                    rgb_row[x as usize] = shader.shade_k(hit.position, hit.normal, &k).to_array();
                    mask_row[x as usize] = true;
                }
            }
        });
    Ok(ReferenceImage {
        width: w,
        height: h,
        rgb,
        mask,
    })
}

/// The lecture's formula at one world-space point with unit normal `normal`, seen from the
/// scene's camera: the colour a correct per-fragment shader computes there. Also usable for
/// Gouraud references (shade the vertices, interpolate).
pub fn shade(scene: &Scene, model: Model, position: DVec3, normal: DVec3) -> DVec3 {
    Shader::new(scene, model).shade(position, normal)
}

/// A ray hit on the object, world space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub position: DVec3,
    /// Unit, outward.
    pub normal: DVec3,
    /// The sphere's texture coordinate there (`scene::Mesh::sphere`'s convention, exact:
    /// `u = θ / 2π` from +Z towards +X, `v = φ / π` from the +Y pole).
    pub uv: [f64; 2],
}

/// The material coefficients at one point.
#[derive(Debug, Clone, Copy)]
struct Coeffs {
    ka: DVec3,
    kd: DVec3,
    ks: DVec3,
}

/// The scene's texture maps of Ka, Kd and Ks: at a point, each replaces its coefficient by
/// the texel its sampler gives at the point's texture coordinate (the course's
/// `Kd = texture(mapKd, uv).rgb`): from the mip chain the renderer uploads, at the level of
/// detail the pixel's texture-coordinate derivatives give (level 0 without mipmaps).
struct Maps<'a> {
    ka: Option<Map<'a>>,
    kd: Option<Map<'a>>,
    ks: Option<Map<'a>>,
}

struct Map<'a> {
    texture: &'a crate::scene::texture::SceneTexture,
    /// Level 0 and, with mipmaps, the levels below it.
    levels: Vec<crate::scene::texture::TextureImage>,
}

impl<'a> Maps<'a> {
    fn of(scene: &'a Scene) -> Maps<'a> {
        use crate::scene::texture::MapKind;
        let find = |k: MapKind| {
            // A cube map is looked up by direction, not at the surface's (u, v).
            let flat = |t: &&crate::scene::texture::SceneTexture| t.map == k && !t.cube;
            scene.textures.iter().find(flat).map(|t| Map {
                texture: t,
                levels: if t.sampling.mipmaps {
                    t.image.mip_chain()
                } else {
                    vec![(*t.image).clone()]
                },
            })
        };
        Maps {
            ka: find(MapKind::Ka),
            kd: find(MapKind::Kd),
            ks: find(MapKind::Ks),
        }
    }

    /// Whether a level of detail is needed (a map with more than one level).
    fn mipmapped(&self) -> bool {
        [&self.ka, &self.kd, &self.ks]
            .into_iter()
            .flatten()
            .any(|m| m.levels.len() > 1)
    }

    fn at(&self, shader: &Shader, uv: [f64; 2], d: Option<Derivatives>) -> Coeffs {
        use crate::scene::texture::{lod, sample_lod};
        let texel = |t: &Option<Map>, k: DVec3| match t {
            Some(m) => {
                let img = &m.levels[0];
                let l = d.map_or(0.0, |d| lod(img.width, img.height, d));
                let c = sample_lod(&m.levels, uv, m.texture.sampling, l);
                DVec3::new(c[0], c[1], c[2])
            }
            None => k,
        };
        let k = shader.coeffs();
        Coeffs {
            ka: texel(&self.ka, k.ka),
            kd: texel(&self.kd, k.kd),
            ks: texel(&self.ks, k.ks),
        }
    }
}

/// The hit of every pixel's ray, row-major (top-left origin).
pub(crate) fn trace_all(scene: &Scene) -> Result<Vec<Option<Hit>>, ReferenceError> {
    let tracer = Tracer::new(scene)?;
    let (w, h) = (scene.render.width, scene.render.height);
    Ok((0..w * h)
        .into_par_iter()
        .map(|i| tracer.trace(i % w, i / w))
        .collect())
}

/// Where a world-space point lands in the scene's image, in pixels (top-left origin; pixel
/// `(x, y)` covers `[x, x + 1)`).
pub(crate) fn pixel_of(scene: &Scene, p: DVec3) -> (f64, f64) {
    project_to_pixel(scene, p)
}

/// The hit of the ray through pixel `(x, y)`'s centre (top-left origin), if any.
pub fn trace_pixel(scene: &Scene, x: u32, y: u32) -> Result<Option<Hit>, ReferenceError> {
    Ok(Tracer::new(scene)?.trace(x, y))
}

struct Tracer {
    inv_view_proj: DMat4,
    world: DMat4,
    inv_world: DMat4,
    normal_matrix: DMat3,
    radius: f64,
    width: f64,
    height: f64,
}

impl Tracer {
    fn new(scene: &Scene) -> Result<Tracer, ReferenceError> {
        let radius = match &scene.object.mesh {
            MeshSource::Sphere { radius, .. } => f64::from(*radius),
            MeshSource::Obj { path } => {
                return Err(ReferenceError::UnsupportedMesh { path: path.clone() })
            }
        };
        let world = scene.world_matrix_f64();
        let inv_world = world.inverse();
        Ok(Tracer {
            inv_view_proj: (scene.proj_matrix_f64() * scene.view_matrix_f64()).inverse(),
            world,
            inv_world,
            normal_matrix: DMat3::from_mat4(inv_world).transpose(),
            radius,
            width: f64::from(scene.render.width),
            height: f64::from(scene.render.height),
        })
    }

    /// Pixel columns and rows that can see the object: the screen rectangle of its object-space
    /// bounding cube. Conservative (all pixels) when a corner is behind the camera, where the
    /// projection of the cube is unbounded. Only an optimization: pixels outside miss anyway.
    fn screen_bounds(&self, w: u32, h: u32) -> (std::ops::Range<u32>, std::ops::Range<u32>) {
        let all = (0..w, 0..h);
        let to_clip = self.inv_view_proj.inverse() * self.world;
        let (mut lo, mut hi) = (
            glam::DVec2::splat(f64::INFINITY),
            glam::DVec2::splat(f64::NEG_INFINITY),
        );
        for i in 0..8 {
            let corner = DVec3::new(
                if i & 1 == 0 {
                    -self.radius
                } else {
                    self.radius
                },
                if i & 2 == 0 {
                    -self.radius
                } else {
                    self.radius
                },
                if i & 4 == 0 {
                    -self.radius
                } else {
                    self.radius
                },
            );
            let c = to_clip * corner.extend(1.0);
            // NaN-safe: a corner behind (or on) the camera plane gives the whole screen.
            if c.w.is_nan() || c.w <= 1e-9 {
                return all;
            }
            let ndc = glam::DVec2::new(c.x / c.w, c.y / c.w);
            lo = lo.min(ndc);
            hi = hi.max(ndc);
        }
        // NDC to pixel indices (pixel centres at +0.5), widened by a pixel for rounding.
        let px = |n: f64, size: f64| (n + 1.0) * 0.5 * size;
        let (wf, hf) = (f64::from(w), f64::from(h));
        let x0 = (px(lo.x, wf) - 1.0).floor().clamp(0.0, wf) as u32;
        let x1 = (px(hi.x, wf) + 1.0).ceil().clamp(0.0, wf) as u32;
        // Row 0 is the top of the image (NDC y = +1).
        let y0 = (hf - px(hi.y, hf) - 1.0).floor().clamp(0.0, hf) as u32;
        let y1 = (hf - px(lo.y, hf) + 1.0).ceil().clamp(0.0, hf) as u32;
        (x0..x1, y0..y1)
    }

    fn unproject(&self, ndc: DVec3) -> DVec3 {
        let p = self.inv_view_proj * ndc.extend(1.0);
        p.truncate() / p.w
    }

    /// Pixel `(x, y)`'s ray through its centre, object space; the direction is not
    /// normalized, so t stays in [0, 1] near -> far.
    fn ray(&self, x: u32, y: u32) -> (DVec3, DVec3) {
        let nx = (f64::from(x) + 0.5) / self.width * 2.0 - 1.0;
        let ny = 1.0 - (f64::from(y) + 0.5) / self.height * 2.0;
        let near = self.unproject(DVec3::new(nx, ny, -1.0));
        let far = self.unproject(DVec3::new(nx, ny, 1.0));
        (
            self.inv_world.transform_point3(near),
            self.inv_world.transform_vector3(far - near),
        )
    }

    /// The sphere's texture coordinate in the direction `unit` from its centre.
    fn uv_of(unit: DVec3) -> [f64; 2] {
        let theta = unit.x.atan2(unit.z).rem_euclid(std::f64::consts::TAU);
        let phi = unit.y.clamp(-1.0, 1.0).acos();
        [theta / std::f64::consts::TAU, phi / std::f64::consts::PI]
    }

    fn trace(&self, x: u32, y: u32) -> Option<Hit> {
        let (o, d) = self.ray(x, y);
        let t = intersect_sphere(o, d, self.radius)?;
        let p_obj = o + t * d;
        let unit = p_obj / self.radius;
        let normal = (self.normal_matrix * unit).normalize();
        Some(Hit {
            position: self.world.transform_point3(p_obj),
            normal,
            uv: Self::uv_of(unit),
        })
    }

    /// The texture coordinate of pixel `(x, y)`'s ray: where it meets the sphere, or, when it
    /// misses, where it meets the tangent plane at `at` (object space), as a GPU's helper
    /// invocations extrapolate the triangle they lie off.
    fn uv_near(&self, x: u32, y: u32, at: DVec3) -> [f64; 2] {
        let (o, d) = self.ray(x, y);
        if let Some(t) = intersect_sphere(o, d, self.radius) {
            return Self::uv_of((o + t * d) / self.radius);
        }
        let n = at / self.radius;
        let denom = d.dot(n);
        if denom.abs() < 1e-300 {
            return Self::uv_of(n);
        }
        let t = (at - o).dot(n) / denom;
        Self::uv_of((o + t * d).normalize_or(n))
    }

    /// The texture-coordinate derivatives at `hit` (pixel `(x, y)`): differences across its
    /// 2x2 quad's first row and column, as a GPU's coarse derivatives (what implicit level of
    /// detail uses). `u` wraps at the seam, where the mesh duplicates its vertices.
    fn derivatives(&self, x: u32, y: u32, hit: &Hit) -> Derivatives {
        let at = self.inv_world.transform_point3(hit.position);
        let (qx, qy) = (x & !1, y & !1);
        let a = self.uv_near(qx, qy, at);
        let bx = self.uv_near(qx + 1, qy, at);
        let by = self.uv_near(qx, qy + 1, at);
        let du = |b: [f64; 2]| {
            let u = b[0] - a[0];
            u - u.round()
        };
        [du(bx), bx[1] - a[1], du(by), by[1] - a[1]]
    }
}

/// The smallest `t` in [0, 1] with `|o + t d| = r`, if any.
fn intersect_sphere(o: DVec3, d: DVec3, r: f64) -> Option<f64> {
    let a = d.dot(d);
    let b = o.dot(d);
    let c = o.dot(o) - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 || a == 0.0 {
        return None;
    }
    // The cancellation-free pair of roots (q = -(b + sign(b) sqrt(disc))).
    let q = -(b + b.signum() * disc.sqrt());
    let (t0, t1) = if q == 0.0 {
        (0.0, 0.0)
    } else {
        let (u, v) = (q / a, c / q);
        (u.min(v), u.max(v))
    };
    [t0, t1].into_iter().find(|t| (0.0..=1.0).contains(t))
}

/// The scene's shading inputs in f64, resolved once.
struct Shader {
    model: Model,
    eye: DVec3,
    ambient: DVec3,
    ka: DVec3,
    kd: DVec3,
    ks: DVec3,
    ns: f64,
    lights: Vec<ShaderLight>,
}

enum ShaderLight {
    Directional {
        l: DVec3,
        radiance: DVec3,
    },
    Local {
        position: DVec3,
        intensity: DVec3,
        /// `(axis, cos(total_width), cos(falloff_start))` for a spot light.
        cone: Option<(DVec3, f64, f64)>,
    },
}

impl Shader {
    fn new(scene: &Scene, model: Model) -> Shader {
        let m = &scene.material;
        let lights = scene
            .bound_lights()
            .into_iter()
            .map(|light| match light {
                Light::Directional(d) => ShaderLight::Directional {
                    l: -d.direction.as_dvec3().normalize(),
                    radiance: d.radiance.as_dvec3(),
                },
                Light::Point(p) => ShaderLight::Local {
                    position: p.position.as_dvec3(),
                    intensity: p.intensity.as_dvec3(),
                    cone: None,
                },
                Light::Spot(s) => ShaderLight::Local {
                    position: s.position.as_dvec3(),
                    intensity: s.intensity.as_dvec3(),
                    cone: Some((
                        s.direction.as_dvec3().normalize(),
                        f64::from(s.total_width_deg).to_radians().cos(),
                        f64::from(s.falloff_start_deg).to_radians().cos(),
                    )),
                },
            })
            .collect();
        Shader {
            model,
            eye: scene.eye_f64(),
            ambient: scene.ambient.as_dvec3(),
            ka: m.ka.as_dvec3(),
            kd: m.kd.as_dvec3(),
            ks: m.ks.as_dvec3(),
            ns: f64::from(m.ns),
            lights,
        }
    }

    fn shade(&self, p: DVec3, n: DVec3) -> DVec3 {
        self.shade_k(p, n, &self.coeffs())
    }

    /// The material's own coefficients (no maps).
    fn coeffs(&self) -> Coeffs {
        Coeffs {
            ka: self.ka,
            kd: self.kd,
            ks: self.ks,
        }
    }

    fn shade_k(&self, p: DVec3, n: DVec3, k: &Coeffs) -> DVec3 {
        let v = self.view_dir(p, n);
        let learnopengl = self.model == Model::LearnOpenGl;
        let mut color = if learnopengl {
            DVec3::ZERO
        } else {
            k.ka * self.ambient
        };
        for light in &self.lights {
            let t = self.light_terms(light, p, n, v, k);
            if learnopengl {
                color += k.ka * self.ambient * self.falloff(light, p, n);
            }
            color += t.diffuse + t.specular;
        }
        color
    }

    /// A light's attenuation and cone at `p` (1 for a directional light), as the spot edge of
    /// this model has it.
    fn falloff(&self, light: &ShaderLight, p: DVec3, n: DVec3) -> f64 {
        match *light {
            ShaderLight::Directional { .. } => 1.0,
            ShaderLight::Local { position, cone, .. } => {
                let to_light = position - p;
                let d2 = to_light.length_squared();
                let l = if d2 > 0.0 { to_light / d2.sqrt() } else { n };
                let edge = cone.map_or(1.0, |(axis, cos_total, cos_start)| {
                    self.edge(cos_total, cos_start, (-l).dot(axis))
                });
                edge / d2.max(MIN_DISTANCE_SQUARED)
            }
        }
    }

    /// The spot cone's edge: the lecture's smoothstep, or LearnOpenGL's linear clamp.
    fn edge(&self, cos_total: f64, cos_start: f64, cos_theta: f64) -> f64 {
        match self.model {
            Model::LearnOpenGl => {
                if cos_start == cos_total {
                    f64::from(u8::from(cos_theta >= cos_total))
                } else {
                    ((cos_theta - cos_total) / (cos_start - cos_total)).clamp(0.0, 1.0)
                }
            }
            _ => smoothstep(cos_total, cos_start, cos_theta),
        }
    }

    fn view_dir(&self, p: DVec3, n: DVec3) -> DVec3 {
        // The eye is never on the surface (rays start at the near plane); N keeps it total.
        (self.eye - p).try_normalize().unwrap_or(n)
    }

    /// One light's share at `p` (the lecture's formula, term by term).
    fn light_terms(
        &self,
        light: &ShaderLight,
        p: DVec3,
        n: DVec3,
        v: DVec3,
        k: &Coeffs,
    ) -> LightTerms {
        let (l, radiance) = match *light {
            ShaderLight::Directional { l, radiance } => (l, radiance),
            ShaderLight::Local {
                position,
                intensity,
                cone,
            } => {
                let to_light = position - p;
                let d2 = to_light.length_squared();
                let l = if d2 > 0.0 { to_light / d2.sqrt() } else { n };
                let mut radiance = intensity / d2.max(MIN_DISTANCE_SQUARED);
                if let Some((axis, cos_total, cos_start)) = cone {
                    radiance *= self.edge(cos_total, cos_start, (-l).dot(axis));
                }
                (l, radiance)
            }
        };
        let n_dot_l = n.dot(l);
        let r = 2.0 * n_dot_l * n - l;
        let sum = l + v;
        let len = sum.length();
        let h = if len > 0.0 { sum / len } else { DVec3::ZERO };
        let s = match self.model {
            Model::Phong | Model::LearnOpenGl => v.dot(r).max(0.0),
            Model::BlinnPhong => n.dot(h).max(0.0),
        };
        LightTerms {
            l,
            h,
            r,
            n_dot_l,
            radiance,
            diffuse: radiance * k.kd * n_dot_l.max(0.0),
            specular: radiance * k.ks * s.powf(self.ns),
        }
    }
}

/// One light's share of the colour at a point, world space.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LightTerms {
    /// Unit direction towards the light.
    pub l: DVec3,
    /// Half vector `normalize(L + V)` (zero when `L = -V`).
    pub h: DVec3,
    /// Reflection of `L` about `N`.
    pub r: DVec3,
    pub n_dot_l: f64,
    /// The light's radiance at the point (attenuation and cone included).
    pub radiance: DVec3,
    pub diffuse: DVec3,
    pub specular: DVec3,
}

/// The lecture's quantities at one point, term by term: what a pixel inspector compares with.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Terms {
    pub position: DVec3,
    pub n: DVec3,
    pub v: DVec3,
    pub ambient: DVec3,
    /// In scene order, with the light's kind.
    pub lights: Vec<(&'static str, LightTerms)>,
    pub color: DVec3,
}

/// [`shade`], term by term, at a world-space point with unit normal `normal`, the scene's maps
/// sampled at level 0 at the point's texture coordinate ([`sphere_uv`]: the sphere's `(u, v)`
/// in the direction of the point from its centre); the material's own coefficients where the
/// object has no such coordinate (an OBJ mesh). [`terms_at_uv`] takes the coordinate;
/// [`terms_at_pixel`] samples at the mip level a pixel's footprint picks.
pub fn terms(scene: &Scene, model: Model, position: DVec3, normal: DVec3) -> Terms {
    terms_at_uv(scene, model, position, normal, sphere_uv(scene, position))
}

/// [`terms`] with the texture coordinate given: the maps sampled there at level 0, or the
/// material's own coefficients for `None`.
pub fn terms_at_uv(
    scene: &Scene,
    model: Model,
    position: DVec3,
    normal: DVec3,
    uv: Option<[f64; 2]>,
) -> Terms {
    let shader = Shader::new(scene, model);
    let k = match uv {
        Some(uv) => Maps::of(scene).at(&shader, uv, None),
        None => shader.coeffs(),
    };
    terms_with(scene, &shader, position, normal, &k)
}

/// The sphere's texture coordinate at a world-space point (the mesh's convention, exact:
/// `u = θ / 2π` from +Z towards +X, `v = φ / π` from the +Y pole, of the point's direction
/// from the centre in object space); `None` for an OBJ mesh or the centre itself.
pub fn sphere_uv(scene: &Scene, position: DVec3) -> Option<[f64; 2]> {
    if !matches!(scene.object.mesh, MeshSource::Sphere { .. }) {
        return None;
    }
    let p = scene
        .world_matrix_f64()
        .inverse()
        .transform_point3(position);
    let unit = p.try_normalize()?;
    Some(Tracer::uv_of(unit))
}

/// The terms at the point pixel `(x, y)` sees, with the scene's maps sampled there as
/// [`render_reference`] samples them (the mip level the pixel's footprint picks); `None` when
/// the pixel misses the object.
pub fn terms_at_pixel(
    scene: &Scene,
    model: Model,
    x: u32,
    y: u32,
) -> Result<Option<Terms>, ReferenceError> {
    let tracer = Tracer::new(scene)?;
    let Some(hit) = tracer.trace(x, y) else {
        return Ok(None);
    };
    let shader = Shader::new(scene, model);
    let maps = Maps::of(scene);
    let d = maps.mipmapped().then(|| tracer.derivatives(x, y, &hit));
    let k = maps.at(&shader, hit.uv, d);
    Ok(Some(terms_with(
        scene,
        &shader,
        hit.position,
        hit.normal,
        &k,
    )))
}

fn terms_with(scene: &Scene, shader: &Shader, position: DVec3, normal: DVec3, k: &Coeffs) -> Terms {
    let v = shader.view_dir(position, normal);
    let ambient = k.ka * shader.ambient;
    let mut color = ambient;
    let mut lights = Vec::new();
    for (light, src) in shader.lights.iter().zip(scene.bound_lights()) {
        let t = shader.light_terms(light, position, normal, v, k);
        color += t.diffuse + t.specular;
        lights.push((src.kind(), t));
    }
    Terms {
        position,
        n: normal,
        v,
        ambient,
        lights,
        color,
    }
}

/// pbrt-v4's `SmoothStep(a, b, x)`: 0 below `a`, 1 above `b`, Hermite in between; a hard step
/// at `a` when `a == b`.
fn smoothstep(a: f64, b: f64, x: f64) -> f64 {
    if a == b {
        return if x < a { 0.0 } else { 1.0 };
    }
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Projects a world-space point to continuous pixel coordinates (top-left origin): tests relate
/// mesh vertices to reference pixels with it, the lint probes surface points across views.
fn project_to_pixel(scene: &Scene, p: DVec3) -> (f64, f64) {
    let clip = scene.proj_matrix_f64() * scene.view_matrix_f64() * p.extend(1.0);
    let ndc = clip.truncate() / clip.w;
    (
        (ndc.x + 1.0) / 2.0 * f64::from(scene.render.width),
        (1.0 - ndc.y) / 2.0 * f64::from(scene.render.height),
    )
}

#[cfg(test)]
mod tests;

/// How far a rendered frame is from the exact reference, over the object's interior pixels.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ErrorStats {
    /// Pixels compared: covered in both images and at least [`INTERIOR_MARGIN`] pixels from the
    /// reference's silhouette (edges are where rasterization and ray casting legitimately differ).
    pub pixels: usize,
    /// Mean absolute difference over RGB channels, values clamped to [0, 1] as written.
    pub mean_abs: f64,
    /// 99.9th percentile of the per-channel absolute difference.
    pub p999_abs: f64,
    pub max_abs: f64,
    /// Pixels covered by exactly one of the two images (whole image, silhouette included).
    pub coverage_mismatch: usize,
    pub model: Model,
}

/// Margin (pixels) dropped along the silhouette by [`error_stats`].
pub(crate) const INTERIOR_MARGIN: u32 = 2;

/// A rendered image as [`error_stats`] reads it: linear float pixels and which pixels the object
/// covers (a GPU render's frame is one: float target, coverage from depth).
pub trait LinearImage {
    /// Linear RGBA per pixel as the shader wrote it (unclamped), row 0 at the top.
    fn linear_rgba(&self) -> &[[f32; 4]];
    /// Per pixel, whether the object covers it.
    fn coverage(&self) -> Vec<bool>;
}

/// Compares a rendered image (float pixels and coverage) with the f64 reference of the same
/// scene.
pub fn error_stats(
    frame: &impl LinearImage,
    scene: &Scene,
    model: Model,
) -> Result<ErrorStats, ReferenceError> {
    let reference = render_reference(scene, model)?;
    let covered = frame.coverage();
    let interior = reference.interior_mask(INTERIOR_MARGIN);
    let coverage_mismatch = covered
        .iter()
        .zip(&reference.mask)
        .filter(|(a, b)| a != b)
        .count();
    let mut diffs: Vec<f64> = Vec::new();
    for (i, px) in frame.linear_rgba().iter().enumerate() {
        if !(interior[i] && covered[i]) {
            continue;
        }
        for (&v, want) in px.iter().zip(reference.rgb[i]) {
            let got = if v.is_nan() {
                f64::INFINITY
            } else {
                (v as f64).clamp(0.0, 1.0)
            };
            diffs.push((got - want.clamp(0.0, 1.0)).abs());
        }
    }
    diffs.sort_by(|a, b| a.total_cmp(b));
    let n = diffs.len();
    let pct = |q: f64| {
        if n == 0 {
            0.0
        } else {
            diffs[((q * n as f64).ceil() as usize).clamp(1, n) - 1]
        }
    };
    Ok(ErrorStats {
        pixels: n / 3,
        mean_abs: if n == 0 {
            0.0
        } else {
            diffs.iter().sum::<f64>() / n as f64
        },
        p999_abs: pct(0.999),
        max_abs: diffs.last().copied().unwrap_or(0.0),
        coverage_mismatch,
        model,
    })
}
