//! Texture images for the samplers a program reads: loaded from a scene's `[[texture]]`, or the
//! built-in checker when the scene gives none, and sampled in f64 as the GPU samples them.
//!
//! In: a PNG or JPEG file (converted to 8-bit RGBA) or the checker's two colours. Out: a [`TextureImage`] (RGBA8, rows top to bottom: row 0 is `v = 0`,
//! as wgpu addresses a texture), its mip chain for upload ([`TextureImage::mip_chain`], a 2x2 box
//! filter per level, what `glGenerateMipmap` does on common drivers), [`sample`]: the
//! texel a `texture()` call at level 0 returns with the chosen [`Filter`] and [`Wrap`], and
//! [`sample_lod`]: the texel at a level of detail ([`lod`], Vulkan's isotropic rule).
//!
//! Rules: images are at most [`MAX_SIZE`] texels a side and [`MAX_BYTES`] bytes on disk
//! (checked before decoding); the GPU addresses texel `i` at `u = (i + 0.5) / width`, so
//! nearest picks `floor(u·w)` and linear blends the four texels around `u·w − 0.5` (the
//! Vulkan and GL rules); `repeat` wraps the texel index modulo the size, `clamp` clamps it to
//! the edge texel. Values are unorm: byte / 255, no sRGB decoding (the course's shaders treat
//! texture values as linear colours).

use std::path::Path;
use std::sync::Arc;

/// Texels a side at most (what `compare` accepts, and far above a homework texture).
pub(crate) const MAX_SIZE: u32 = 4096;
/// Bytes a texture file may have on disk.
pub(crate) const MAX_BYTES: u64 = 64 << 20;

/// How a sampler filters at level 0 (and between levels when mipmapped).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Filter {
    Nearest,
    Linear,
}

/// What a texture coordinate outside [0, 1] addresses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wrap {
    Repeat,
    Clamp,
}

/// The sampler settings a scene gives a texture (defaults: the course sample's
/// `GL_LINEAR_MIPMAP_LINEAR`, `GL_REPEAT`, mipmaps generated).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sampling {
    pub filter: Filter,
    pub wrap: Wrap,
    pub mipmaps: bool,
}

impl Default for Sampling {
    fn default() -> Self {
        Sampling {
            filter: Filter::Linear,
            wrap: Wrap::Repeat,
            mipmaps: true,
        }
    }
}

/// An RGBA8 image, row 0 first (`v = 0`). `Eq`, so `Arc` comparisons of one image take the
/// pointer shortcut.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TextureImage {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

/// Which material coefficient a texture replaces, as the f64 reference applies it (the
/// course's `Kd = texture(mapKd, uv).rgb`, LearnOpenGL's `material.diffuse`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapKind {
    Ka,
    Kd,
    Ks,
    /// A normal or bump map: the reference ignores it (its stand-in is the flat normal).
    Normal,
    /// Anything else (an emission or shininess map): the reference ignores it.
    Other,
}

impl MapKind {
    /// From the uniform's words (`mapKd`, `material.diffuse`, `texture_specular1`,
    /// `u_normalMap`); the scene's `map` key overrides it.
    pub fn from_name(name: &str) -> MapKind {
        let leaf = name.rsplit('.').next().unwrap_or(name);
        let w = crate::roles::words::meaningful(leaf);
        let has = |any: &[&str]| w.iter().any(|x| any.contains(&x.as_str()));
        if has(&["normal", "normals", "nrm", "bump", "norm"]) {
            MapKind::Normal
        } else if has(&["ks", "specular", "spec"]) {
            MapKind::Ks
        } else if has(&["ka", "ambient", "amb"]) {
            MapKind::Ka
        } else if has(&[
            "kd",
            "diffuse",
            "diff",
            "albedo",
            "base",
            "basecolor",
            "color",
            "colour",
            "tex",
            "texture",
            "map",
            "sampler",
            "image",
            "t",
            "s",
        ]) || w.is_empty()
        {
            MapKind::Kd
        } else {
            MapKind::Other
        }
    }
    pub fn parse(s: &str) -> Option<MapKind> {
        Some(match s {
            "ka" => MapKind::Ka,
            "kd" => MapKind::Kd,
            "ks" => MapKind::Ks,
            "normal" => MapKind::Normal,
            "other" => MapKind::Other,
            _ => return None,
        })
    }
}

/// A texture of the scene: the uniform (GL name of the sampler, or a WGSL texture's name) it
/// is bound to, its image and how it is sampled.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneTexture {
    /// Empty for an `.mtl` map: it goes to the sampler whose name means its [`MapKind`].
    pub uniform: String,
    pub image: Arc<TextureImage>,
    pub sampling: Sampling,
    pub map: MapKind,
    /// Where the image came from, for messages (`checker` for the built-in one).
    pub origin: String,
    /// A cube map: `image` holds its six square faces stacked top to bottom in GL order
    /// (+X, −X, +Y, −Y, +Z, −Z), uploaded as a cube texture, level 0 only.
    pub cube: bool,
}

/// Why a texture file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    #[error("cannot read texture {}: {source}", path.display())]
    Io {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("texture {} is not a PNG or JPEG image this build can decode: {message}", path.display())]
    Decode {
        path: std::path::PathBuf,
        message: String,
    },
    #[error("{0}")]
    Refused(String),
}

/// Squares a side of the built-in checker, and its size in texels.
pub(crate) const CHECKER_SQUARES: u32 = 8;
pub(crate) const CHECKER_SIZE: u32 = 64;

impl TextureImage {
    /// One colour everywhere.
    pub(crate) fn solid(width: u32, height: u32, texel: [u8; 4]) -> TextureImage {
        TextureImage {
            width,
            height,
            rgba: texel.repeat((width * height) as usize),
        }
    }

    /// The built-in checker: [`CHECKER_SQUARES`] x [`CHECKER_SQUARES`] squares on a
    /// [`CHECKER_SIZE`]² image, `a` in the square at `(u, v) = (0, 0)`, `b` beside it.
    pub fn checker(a: [u8; 4], b: [u8; 4]) -> TextureImage {
        let side = CHECKER_SIZE / CHECKER_SQUARES;
        let mut rgba = Vec::with_capacity((CHECKER_SIZE * CHECKER_SIZE * 4) as usize);
        for y in 0..CHECKER_SIZE {
            for x in 0..CHECKER_SIZE {
                let even = (x / side + y / side).is_multiple_of(2);
                rgba.extend_from_slice(if even { &a } else { &b });
            }
        }
        TextureImage {
            width: CHECKER_SIZE,
            height: CHECKER_SIZE,
            rgba,
        }
    }

    /// Reads a PNG or a JPEG, refusing files and images over the caps before decoding them.
    pub fn load(path: &Path) -> Result<TextureImage, TextureError> {
        let meta = std::fs::metadata(path).map_err(|source| TextureError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if !meta.is_file() {
            return Err(TextureError::Refused(format!(
                "texture {} is not a regular file",
                path.display()
            )));
        }
        if meta.len() > MAX_BYTES {
            return Err(TextureError::Refused(format!(
                "texture {} is {} bytes, over the {MAX_BYTES}-byte cap",
                path.display(),
                meta.len()
            )));
        }
        let bytes = std::fs::read(path).map_err(|source| TextureError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
            return load_jpeg(path, &bytes);
        }
        let decode = |e: image::ImageError| TextureError::Decode {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let reader = || {
            image::ImageReader::new(std::io::Cursor::new(&bytes))
                .with_guessed_format()
                .map_err(|source| TextureError::Io {
                    path: path.to_path_buf(),
                    source,
                })
        };
        // The size from the header first: an image over the cap is refused undecoded.
        let (w, h) = reader()?.into_dimensions().map_err(decode)?;
        if w == 0 || h == 0 || w > MAX_SIZE || h > MAX_SIZE {
            return Err(TextureError::Refused(format!(
                "texture {} is {w}x{h}; textures are 1 to {MAX_SIZE} texels a side",
                path.display()
            )));
        }
        let img = reader()?.decode().map_err(decode)?.to_rgba8();
        Ok(TextureImage {
            width: img.width(),
            height: img.height(),
            rgba: img.into_raw(),
        })
    }

    fn texel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }

    /// Level 0 and each half-size level down to 1x1, each a 2x2 box filter of the one above
    /// (an odd edge repeats its last texel), rounded to nearest.
    pub fn mip_chain(&self) -> Vec<TextureImage> {
        let mut levels = vec![self.clone()];
        levels.extend(self.mip_levels());
        levels
    }

    /// The levels below level 0 of [`TextureImage::mip_chain`], without copying level 0 (what
    /// the renderer uploads after the image itself).
    pub fn mip_levels(&self) -> Vec<TextureImage> {
        let mut out: Vec<TextureImage> = Vec::new();
        loop {
            let last = out.last().unwrap_or(self);
            if last.width == 1 && last.height == 1 {
                return out;
            }
            let next = last.half();
            out.push(next);
        }
    }

    /// The next level: each texel the rounded mean of the 2x2 texels above it, in integers (an
    /// odd last row or column of a level is left out, as `2x + 1 < width` always holds; a side
    /// of 1 uses its one texel twice).
    fn half(&self) -> TextureImage {
        let (w0, h0) = (self.width as usize, self.height as usize);
        let (w, h) = ((w0 / 2).max(1), (h0 / 2).max(1));
        let row = 4 * w0;
        let mut rgba = vec![0u8; 4 * w * h];
        for (y, out) in rgba.chunks_exact_mut(4 * w).enumerate() {
            let r0 = &self.rgba[(2 * y).min(h0 - 1) * row..][..row];
            let r1 = &self.rgba[(2 * y + 1).min(h0 - 1) * row..][..row];
            let mean = |a: u8, b: u8, c: u8, d: u8| {
                ((u16::from(a) + u16::from(b) + u16::from(c) + u16::from(d) + 2) >> 2) as u8
            };
            if w0 == 1 {
                for c in 0..4 {
                    out[c] = mean(r0[c], r0[c], r1[c], r1[c]);
                }
                continue;
            }
            for ((o, a), b) in out
                .chunks_exact_mut(4)
                .zip(r0.chunks_exact(8))
                .zip(r1.chunks_exact(8))
            {
                for c in 0..4 {
                    o[c] = mean(a[c], a[c + 4], b[c], b[c + 4]);
                }
            }
        }
        TextureImage {
            width: w as u32,
            height: h as u32,
            rgba,
        }
    }
}

/// A baseline or progressive JPEG through `jpeg-decoder` (this build's `image` has no JPEG
/// codec), its size checked from the header before the pixels are decoded.
fn load_jpeg(path: &Path, bytes: &[u8]) -> Result<TextureImage, TextureError> {
    use jpeg_decoder::PixelFormat;
    let decode = |e: jpeg_decoder::Error| TextureError::Decode {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut d = jpeg_decoder::Decoder::new(std::io::Cursor::new(bytes));
    d.read_info().map_err(decode)?;
    let info = d.info().ok_or_else(|| TextureError::Decode {
        path: path.to_path_buf(),
        message: "no frame header".into(),
    })?;
    let (w, h) = (u32::from(info.width), u32::from(info.height));
    if w == 0 || h == 0 || w > MAX_SIZE || h > MAX_SIZE {
        return Err(TextureError::Refused(format!(
            "texture {} is {w}x{h}; textures are 1 to {MAX_SIZE} texels a side",
            path.display()
        )));
    }
    let px = d.decode().map_err(decode)?;
    let rgba: Vec<u8> = match info.pixel_format {
        PixelFormat::RGB24 => px
            .chunks_exact(3)
            .flat_map(|c| [c[0], c[1], c[2], 255])
            .collect(),
        PixelFormat::L8 => px.iter().flat_map(|&l| [l, l, l, 255]).collect(),
        // Big-endian 16-bit grey: the high byte.
        PixelFormat::L16 => px
            .chunks_exact(2)
            .flat_map(|c| [c[0], c[0], c[0], 255])
            .collect(),
        // Adobe's inverted CMYK, as the decoder returns it: R = C·K / 255.
        PixelFormat::CMYK32 => px
            .chunks_exact(4)
            .flat_map(|c| {
                let k = u16::from(c[3]);
                let ch = |v: u8| ((u16::from(v) * k + 127) / 255) as u8;
                [ch(c[0]), ch(c[1]), ch(c[2]), 255]
            })
            .collect(),
    };
    if rgba.len() != (w * h * 4) as usize {
        return Err(TextureError::Decode {
            path: path.to_path_buf(),
            message: "the decoded pixels do not fill the image".into(),
        });
    }
    Ok(TextureImage {
        width: w,
        height: h,
        rgba,
    })
}

fn wrap_index(i: i64, n: u32, wrap: Wrap) -> u32 {
    let n = i64::from(n);
    match wrap {
        Wrap::Repeat => i.rem_euclid(n) as u32,
        Wrap::Clamp => i.clamp(0, n - 1) as u32,
    }
}

/// Texture-coordinate derivatives across a pixel: (du/dx, dv/dx, du/dy, dv/dy).
pub(crate) type Derivatives = [f64; 4];

/// The level of detail a GPU picks for a `width` x `height` level 0 with these derivatives:
/// log2 of the larger of the two screen axes' texel footprints (Vulkan's isotropic rule).
pub(crate) fn lod(width: u32, height: u32, d: Derivatives) -> f64 {
    let (w, h) = (f64::from(width), f64::from(height));
    let rx = (d[0] * w).hypot(d[1] * h);
    let ry = (d[2] * w).hypot(d[3] * h);
    rx.max(ry).log2()
}

/// The texel `texture(s, uv)` returns from a mip chain (`levels[0]` is level 0) at level of
/// detail `lod`, as Vulkan samples: level 0 with the magnification filter when `lod <= 0` (or
/// the sampler has no mipmaps), else the two levels around `lod` blended (linear) or the
/// nearest level (nearest, rounding half up), `lod` clamped to the last level.
pub(crate) fn sample_lod(levels: &[TextureImage], uv: [f64; 2], s: Sampling, lod: f64) -> [f64; 4] {
    let Some(first) = levels.first() else {
        return [0.0; 4];
    };
    if !s.mipmaps || levels.len() == 1 || lod.is_nan() || lod <= 0.0 {
        return sample(first, uv, s);
    }
    let last = (levels.len() - 1) as f64;
    let lod = lod.min(last);
    match s.filter {
        Filter::Nearest => sample(&levels[(lod + 0.5).floor().min(last) as usize], uv, s),
        Filter::Linear => {
            let l0 = lod.floor();
            let t = lod - l0;
            let a = sample(&levels[l0 as usize], uv, s);
            if t == 0.0 {
                return a;
            }
            let b = sample(&levels[(l0 + 1.0).min(last) as usize], uv, s);
            std::array::from_fn(|c| a[c] * (1.0 - t) + b[c] * t)
        }
    }
}

/// The face (GL order: +X, −X, +Y, −Y, +Z, −Z) and the `(s, t)` in it that a cube map
/// lookup in direction `dir` addresses, as Vulkan selects them: the major axis (ties go to
/// z, then y, as the spec's table orders them), `s = (sc / |ma| + 1) / 2`, `t = (tc / |ma| + 1) / 2`.
pub fn cube_face(dir: [f64; 3]) -> (usize, [f64; 2]) {
    let [x, y, z] = dir;
    let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
    let (face, sc, tc, ma) = if az >= ax && az >= ay {
        if z >= 0.0 {
            (4, x, -y, az)
        } else {
            (5, -x, -y, az)
        }
    } else if ay >= ax {
        if y >= 0.0 {
            (2, x, z, ay)
        } else {
            (3, x, -z, ay)
        }
    } else if x >= 0.0 {
        (0, -z, -y, ax)
    } else {
        (1, z, -y, ax)
    };
    (face, [(sc / ma + 1.0) / 2.0, (tc / ma + 1.0) / 2.0])
}

/// The texel a cube map lookup in direction `dir` returns from a face strip (see
/// [`SceneTexture::cube`]), level 0, the face sampled with clamp-to-edge addressing (a linear
/// filter at a face's edge does not reach into the next face, as Vulkan's seamless filtering
/// does: exact for `nearest`).
pub fn sample_cube(strip: &TextureImage, dir: [f64; 3], s: Sampling) -> [f64; 4] {
    let side = strip.width;
    let (face, st) = cube_face(dir);
    let bytes = (side * side * 4) as usize;
    let img = TextureImage {
        width: side,
        height: side,
        rgba: strip.rgba[face * bytes..][..bytes].to_vec(),
    };
    sample(
        &img,
        st,
        Sampling {
            wrap: Wrap::Clamp,
            ..s
        },
    )
}

/// The texel `texture(s, uv)` returns at level 0, as unorm RGBA in [0, 1].
pub fn sample(img: &TextureImage, uv: [f64; 2], s: Sampling) -> [f64; 4] {
    let (w, h) = (f64::from(img.width), f64::from(img.height));
    let at = |x: i64, y: i64| {
        let t = img.texel(
            wrap_index(x, img.width, s.wrap),
            wrap_index(y, img.height, s.wrap),
        );
        t.map(|c| f64::from(c) / 255.0)
    };
    // Clamp addressing clamps the coordinate too, so linear filtering at the edge blends the
    // edge texel with itself.
    let coord = |c: f64| match s.wrap {
        Wrap::Repeat => c,
        Wrap::Clamp => c.clamp(0.0, 1.0),
    };
    let (x, y) = (coord(uv[0]) * w, coord(uv[1]) * h);
    match s.filter {
        Filter::Nearest => at(x.floor() as i64, y.floor() as i64),
        Filter::Linear => {
            let (fx, fy) = (x - 0.5, y - 0.5);
            let (x0, y0) = (fx.floor(), fy.floor());
            let (ax, ay) = (fx - x0, fy - y0);
            let (x0, y0) = (x0 as i64, y0 as i64);
            let (t00, t10, t01, t11) = (
                at(x0, y0),
                at(x0 + 1, y0),
                at(x0, y0 + 1),
                at(x0 + 1, y0 + 1),
            );
            let mut out = [0.0; 4];
            for c in 0..4 {
                let top = t00[c] * (1.0 - ax) + t10[c] * ax;
                let bottom = t01[c] * (1.0 - ax) + t11[c] * ax;
                out[c] = top * (1.0 - ay) + bottom * ay;
            }
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_of_detail_follow_the_footprint() {
        // One texel per pixel is level 0; two along either axis, level 1.
        assert_eq!(lod(64, 64, [1.0 / 64.0, 0.0, 0.0, 1.0 / 64.0]), 0.0);
        assert_eq!(lod(64, 64, [0.0, 0.0, 0.0, 2.0 / 64.0]), 1.0);
        let c = TextureImage::checker([255, 0, 0, 255], [0, 0, 255, 255]);
        let levels = c.mip_chain();
        let s = Sampling::default();
        let uv = [0.3, 0.7];
        assert_eq!(sample_lod(&levels, uv, s, -1.0), sample(&levels[0], uv, s));
        assert_eq!(sample_lod(&levels, uv, s, 2.0), sample(&levels[2], uv, s));
        // Between two levels: their blend.
        let (a, b) = (sample(&levels[2], uv, s), sample(&levels[3], uv, s));
        let mid = sample_lod(&levels, uv, s, 2.25);
        for ch in 0..4 {
            assert!((mid[ch] - (0.75 * a[ch] + 0.25 * b[ch])).abs() < 1e-12);
        }
        // Past the last level: the last level; without mipmaps: level 0.
        assert_eq!(
            sample_lod(&levels, uv, s, 99.0),
            sample(levels.last().unwrap(), uv, s)
        );
        let flat = Sampling {
            mipmaps: false,
            ..s
        };
        assert_eq!(
            sample_lod(&levels, uv, flat, 3.0),
            sample(&levels[0], uv, flat)
        );
    }

    #[test]
    fn checker_and_sampling_follow_the_gpu_rules() {
        let c = TextureImage::checker([255, 0, 0, 255], [0, 0, 255, 255]);
        let nearest = Sampling {
            filter: Filter::Nearest,
            ..Sampling::default()
        };
        assert_eq!(sample(&c, [0.01, 0.01], nearest), [1.0, 0.0, 0.0, 1.0]);
        assert_eq!(sample(&c, [0.13, 0.01], nearest), [0.0, 0.0, 1.0, 1.0]);
        // Repeat: u = 1.01 is u = 0.01.
        assert_eq!(sample(&c, [1.01, 0.01], nearest), [1.0, 0.0, 0.0, 1.0]);
        // Linear, on the border of two squares: half of each.
        let lin = sample(&c, [8.0 / 64.0, 4.0 / 64.0], Sampling::default());
        assert!(
            (lin[0] - 0.5).abs() < 1e-12 && (lin[2] - 0.5).abs() < 1e-12,
            "{lin:?}"
        );
        // A texel centre returns that texel exactly.
        let centre = sample(&c, [0.5 / 64.0, 0.5 / 64.0], Sampling::default());
        assert_eq!(centre, [1.0, 0.0, 0.0, 1.0]);
        // Clamp: far outside is the edge texel.
        let clamp = Sampling {
            wrap: Wrap::Clamp,
            ..Sampling::default()
        };
        assert_eq!(sample(&c, [-3.0, -3.0], clamp), [1.0, 0.0, 0.0, 1.0]);
    }

    /// The box filter as defined, texel by texel (what `mip_chain` computed before it was made
    /// quick): the chain must be the same, byte for byte, or the reference and the GPU part.
    fn naive_half(img: &TextureImage) -> TextureImage {
        let (w, h) = ((img.width / 2).max(1), (img.height / 2).max(1));
        let mut rgba = Vec::new();
        for y in 0..h {
            let (y0, y1) = ((2 * y).min(img.height - 1), (2 * y + 1).min(img.height - 1));
            for x in 0..w {
                let (x0, x1) = ((2 * x).min(img.width - 1), (2 * x + 1).min(img.width - 1));
                let t = [
                    img.texel(x0, y0),
                    img.texel(x1, y0),
                    img.texel(x0, y1),
                    img.texel(x1, y1),
                ];
                for c in 0..4 {
                    let sum: u32 = t.iter().map(|t| u32::from(t[c])).sum();
                    rgba.push(((sum + 2) / 4) as u8);
                }
            }
        }
        TextureImage {
            width: w,
            height: h,
            rgba,
        }
    }

    #[test]
    fn the_box_filter_is_the_definition_on_every_shape() {
        for (w, h) in [
            (1, 1),
            (1, 7),
            (7, 1),
            (2, 2),
            (3, 5),
            (6, 4),
            (17, 9),
            (64, 33),
        ] {
            let img = TextureImage {
                width: w,
                height: h,
                rgba: (0..w * h * 4).map(|i| (i * 37 % 256) as u8).collect(),
            };
            let chain = img.mip_chain();
            assert_eq!(chain[0], img);
            let mut want = img.clone();
            for level in &chain[1..] {
                want = naive_half(&want);
                assert_eq!(
                    *level, want,
                    "{w}x{h}, level {}x{}",
                    level.width, level.height
                );
            }
            assert_eq!(
                (chain.last().unwrap().width, chain.last().unwrap().height),
                (1, 1)
            );
            assert_eq!(img.mip_levels(), chain[1..]);
        }
    }

    /// Vulkan's cube face table: the major axis picks the face, (sc, tc) as the spec lists them.
    #[test]
    fn cube_lookups_select_faces_as_vulkan_does() {
        let cases: [([f64; 3], usize, [f64; 2]); 7] = [
            ([1.0, 0.5, -0.5], 0, [0.75, 0.25]),  // +X: sc = -z, tc = -y
            ([-1.0, 0.5, -0.5], 1, [0.25, 0.25]), // -X: sc = +z, tc = -y
            ([0.5, 1.0, -0.5], 2, [0.75, 0.25]),  // +Y: sc = +x, tc = +z
            ([0.5, -1.0, -0.5], 3, [0.75, 0.75]), // -Y: sc = +x, tc = -z
            ([0.5, -0.5, 1.0], 4, [0.75, 0.75]),  // +Z: sc = +x, tc = -y
            ([0.5, -0.5, -1.0], 5, [0.25, 0.75]), // -Z: sc = -x, tc = -y
            ([0.0, 0.0, 2.0], 4, [0.5, 0.5]),
        ];
        for (dir, face, st) in cases {
            assert_eq!(cube_face(dir), (face, st), "{dir:?}");
        }
        // A strip of six one-texel faces: each direction returns its face's texel.
        let strip = TextureImage {
            width: 1,
            height: 6,
            rgba: (0..6u8).flat_map(|f| [f * 40, 0, 0, 255]).collect(),
        };
        let s = Sampling::default();
        assert_eq!(sample_cube(&strip, [0.0, -3.0, 1.0], s)[0], 120.0 / 255.0);
        assert_eq!(sample_cube(&strip, [-0.2, 0.1, -0.9], s)[0], 200.0 / 255.0);
    }

    #[test]
    fn mip_chain_halves_to_one_texel() {
        let c = TextureImage::checker([255, 255, 255, 255], [0, 0, 0, 255]);
        let m = c.mip_chain();
        assert_eq!(m.len(), 7); // 64, 32, 16, 8, 4, 2, 1
        assert_eq!((m[6].width, m[6].height), (1, 1));
        // Squares of 8 texels: level 3 (8x8) still resolves them; the last level is grey.
        assert_eq!(m[3].texel(0, 0), [255, 255, 255, 255]);
        assert_eq!(m[6].texel(0, 0)[0], 128);
        let odd = TextureImage::solid(3, 1, [10, 20, 30, 40]).mip_chain();
        assert_eq!(odd.len(), 2);
        assert_eq!(odd[1].texel(0, 0), [10, 20, 30, 40]);
    }
}
