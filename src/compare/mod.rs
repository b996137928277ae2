//! Image comparison for rendered images.
//!
//! In: two 8-bit sRGB images of the same size, a *reference* and a *test* render
//! ([`image::RgbImage`]; alpha is the caller's business, e.g. `DynamicImage::into_rgb8`), and
//! [`CompareOptions`]: viewing distance as pixels per degree, a per-channel tolerance, and an
//! optional [`Mask`] restricting the statistics to some pixels (say, the sphere's).
//!
//! Out: a [`Comparison`], holding the per-pixel LDR-FLIP error map ([`FlipMap`], values in
//! [0, 1]) and [`Metrics`] (mean FLIP and percentiles, PSNR, largest channel difference, share of
//! pixels over the tolerance), which is `Serialize` for JSON reports. [`heatmap`] turns a FLIP map
//! into the magma-coloured difference image nv-flip and NVIDIA's FLIP tool write.
//!
//! Rules:
//! - Sizes must match (the images, and the mask when given), images must not be empty, a mask
//!   must select at least one pixel, pixels per degree must be in (0, [`MAX_PIXELS_PER_DEGREE`]];
//!   anything else is a [`CompareError`], never a panic.
//! - FLIP is computed on the whole image even with a mask, because its filters look at
//!   neighbours; the mask only selects which pixels enter the statistics. Two exact shortcuts
//!   skip work whose result is known: the mask's box plus the filters' support (the map is
//!   zero further out), and, when few pixels differ, only the tiles near them (`sparse.rs`:
//!   elsewhere both filters see the same input and the value is 0).
//! - Our FLIP is a port of NVIDIA's reference LDR-FLIP (see `flip.rs`); the test-suite checks it
//!   against the `nv-flip` crate (mean FLIP within 1e-3; in practice within 1e-6).
//! - Results are deterministic for a given machine, whatever the thread count. Across CPUs the
//!   FLIP values can differ by ~1e-5 (AVX-512, AVX2+FMA and portable kernels round differently),
//!   so compare FLIP numbers with a tolerance, never for equality.

mod flip;
mod kernels;
mod magma;
mod sparse;

use std::path::{Path, PathBuf};

use image::{ImageBuffer, Luma, RgbImage};
use rayon::prelude::*;
use serde::Serialize;
use thiserror::Error;

/// Pixels per degree of visual angle of NVIDIA FLIP's default viewing setup (0.7 m from a
/// 0.7 m wide 4K monitor). Note: the `nv-flip` crate's `DEFAULT_PIXELS_PER_DEGREE` is the
/// rounded `67.0`; both give the same filter sizes, and mean FLIP barely moves (1e-6 on the
/// oracle test's blurred-sphere pair). Cost grows with the square of it (filter widths).
pub const DEFAULT_PIXELS_PER_DEGREE: f32 = 67.0213;

/// Largest accepted pixels per degree (a 0.7 m wide 4K monitor seen from 10 m is ~960); bounds the filter
/// sizes and so time and memory.
pub(crate) const MAX_PIXELS_PER_DEGREE: f32 = 1000.0;

/// Default [`CompareOptions::tolerance`]: GPU rasterisers legitimately differ from a reference by
/// a rounding step or two per channel.
pub const DEFAULT_TOLERANCE: u8 = 2;

/// Per-pixel FLIP error, one `f32` in [0, 1] per pixel (0 = indistinguishable).
pub type FlipMap = ImageBuffer<Luma<f32>, Vec<f32>>;

/// Why two images could not be compared.
#[derive(Debug, Error)]
pub enum CompareError {
    #[error("image sizes differ: reference is {}x{}, test is {}x{}", .reference.0, .reference.1, .test.0, .test.1)]
    SizeMismatch {
        reference: (u32, u32),
        test: (u32, u32),
    },
    #[error("mask is {}x{} but the images are {}x{}", .mask.0, .mask.1, .image.0, .image.1)]
    MaskSizeMismatch { mask: (u32, u32), image: (u32, u32) },
    #[error("mask of {width}x{height} needs {} values, got {got}", (*.width as u64) * (*.height as u64))]
    MaskLength { width: u32, height: u32, got: usize },
    #[error("images are empty (0 pixels)")]
    EmptyImage,
    #[error("mask selects no pixels")]
    EmptyMask,
    #[error("pixels per degree must be in (0, {MAX_PIXELS_PER_DEGREE}], got {0}")]
    InvalidPixelsPerDegree(f32),
    /// The decoder's message is part of this one (not a `source`: thiserror makes a field
    /// named `source` one), so it is printed once.
    #[error("cannot read image {}: {error}", .path.display())]
    Read {
        path: PathBuf,
        error: image::ImageError,
    },
    #[error("image {} is {width}x{height}; images over {MAX_IMAGE_PIXELS} pixels are refused", .path.display())]
    TooLarge {
        path: PathBuf,
        width: u32,
        height: u32,
    },
}

/// Images with more pixels than this (4096 x 4096) are refused before they are decoded.
pub(crate) const MAX_IMAGE_PIXELS: u64 = 4096 * 4096;

/// Which pixels enter the statistics (`true` = compared).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    width: u32,
    height: u32,
    pixels: Vec<bool>,
}

impl Mask {
    /// A mask from row-major values; `pixels.len()` must be `width * height`.
    pub fn new(width: u32, height: u32, pixels: Vec<bool>) -> Result<Mask, CompareError> {
        if pixels.len() as u64 != width as u64 * height as u64 {
            return Err(CompareError::MaskLength {
                width,
                height,
                got: pixels.len(),
            });
        }
        Ok(Mask {
            width,
            height,
            pixels,
        })
    }

    /// A mask from a predicate on pixel coordinates.
    pub fn from_fn(width: u32, height: u32, mut inside: impl FnMut(u32, u32) -> bool) -> Mask {
        let pixels = (0..height)
            .flat_map(|y| (0..width).map(move |x| (x, y)))
            .map(|(x, y)| inside(x, y))
            .collect();
        Mask {
            width,
            height,
            pixels,
        }
    }

    pub fn width(&self) -> u32 {
        self.width
    }

    pub fn height(&self) -> u32 {
        self.height
    }

    /// Row-major values.
    pub fn pixels(&self) -> &[bool] {
        &self.pixels
    }

    /// How many pixels are selected.
    pub fn count(&self) -> usize {
        self.pixels.iter().filter(|&&p| p).count()
    }
}

/// How to compare.
#[derive(Debug, Clone, Copy)]
pub struct CompareOptions<'a> {
    /// Viewing condition for FLIP; see [`DEFAULT_PIXELS_PER_DEGREE`].
    pub pixels_per_degree: f32,
    /// A pixel is "over tolerance" when any channel differs by more than this (0..=255 units).
    pub tolerance: u8,
    /// Only these pixels enter the [`Metrics`]; `None` = all.
    pub mask: Option<&'a Mask>,
    /// With a mask, compute FLIP only on the mask's bounding box and the filters' support
    /// around it: the metrics are the same, the map is zero further out. On by default.
    pub crop_to_mask: bool,
    /// Compute FLIP only on tiles near pixels that differ (exact: elsewhere the value is 0),
    /// when few do, as in a passing render. On by default.
    pub sparse: bool,
}

impl Default for CompareOptions<'_> {
    fn default() -> Self {
        CompareOptions {
            pixels_per_degree: DEFAULT_PIXELS_PER_DEGREE,
            tolerance: DEFAULT_TOLERANCE,
            mask: None,
            crop_to_mask: true,
            sparse: true,
        }
    }
}

/// FLIP percentiles over the compared pixels (nearest rank: the smallest value with at least
/// that share of the pixels at or below it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlipPercentiles {
    pub p50: f32,
    pub p90: f32,
    pub p99: f32,
    pub p999: f32,
}

/// Summary of a comparison, over the compared pixels only.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// Number of compared pixels (all, or those of the mask).
    pub pixels: usize,
    /// Pixels per degree FLIP was evaluated with.
    pub pixels_per_degree: f32,
    /// Mean FLIP error in [0, 1], the single number FLIP's authors recommend.
    pub mean_flip: f64,
    /// Largest FLIP error in [0, 1].
    pub max_flip: f32,
    pub flip_percentiles: FlipPercentiles,
    /// PSNR in dB over the RGB channels with peak 255; `None` when the compared pixels are
    /// identical (infinite PSNR; JSON `null`).
    pub psnr_db: Option<f64>,
    /// Largest absolute difference of any channel, in 0..=255 units.
    pub max_abs_diff: u8,
    /// The tolerance [`Metrics::over_tolerance_share`] was counted with (0..=255 units).
    pub tolerance: u8,
    /// Share (0..=1) of compared pixels with some channel differing by more than `tolerance`.
    pub over_tolerance_share: f64,
}

/// The result of [`compare`].
#[derive(Debug, Clone)]
pub struct Comparison {
    pub metrics: Metrics,
    /// FLIP error of every pixel (masked-out ones too).
    pub flip_map: FlipMap,
}

fn check_size(reference: &RgbImage, test: &RgbImage) -> Result<(), CompareError> {
    if reference.dimensions() != test.dimensions() {
        return Err(CompareError::SizeMismatch {
            reference: reference.dimensions(),
            test: test.dimensions(),
        });
    }
    Ok(())
}

fn check_ppd(ppd: f32) -> Result<(), CompareError> {
    if !(ppd > 0.0 && ppd <= MAX_PIXELS_PER_DEGREE) {
        return Err(CompareError::InvalidPixelsPerDegree(ppd));
    }
    Ok(())
}

/// Per-pixel LDR-FLIP error of `test` against `reference` (both sRGB), values in [0, 1].
/// Empty images give an empty map.
pub fn flip(
    reference: &RgbImage,
    test: &RgbImage,
    pixels_per_degree: f32,
) -> Result<FlipMap, CompareError> {
    check_size(reference, test)?;
    check_ppd(pixels_per_degree)?;
    let values = flip::flip_map(reference, test, pixels_per_degree);
    Ok(
        FlipMap::from_raw(reference.width(), reference.height(), values)
            .expect("map has one value per pixel"),
    )
}

/// A crop `(x, y, width, height)`: the mask's bounding box grown by `margin` pixels, when it
/// saves at least a fifth of the pixels.
fn crop_box(mask: &Mask, margin: usize) -> Option<(u32, u32, u32, u32)> {
    let (w, h) = (mask.width as usize, mask.height as usize);
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0usize, 0usize);
    for (y, row) in mask.pixels.chunks_exact(w).enumerate() {
        if let (Some(a), Some(b)) = (row.iter().position(|m| *m), row.iter().rposition(|m| *m)) {
            x0 = x0.min(a);
            x1 = x1.max(b);
            y0 = y0.min(y);
            y1 = y;
        }
    }
    if x0 == usize::MAX {
        return None;
    }
    let (x0, y0) = (x0.saturating_sub(margin), y0.saturating_sub(margin));
    let (x1, y1) = ((x1 + margin).min(w - 1), (y1 + margin).min(h - 1));
    let (cw, ch) = (x1 - x0 + 1, y1 - y0 + 1);
    (cw * ch * 5 <= w * h * 4).then_some((x0 as u32, y0 as u32, cw as u32, ch as u32))
}

/// The FLIP map computed on a crop only (zero outside it). Inside the mask the values equal
/// the full map's: every masked pixel keeps its whole filter support in the crop.
fn flip_cropped(
    reference: &RgbImage,
    test: &RgbImage,
    ppd: f32,
    (x0, y0, cw, ch): (u32, u32, u32, u32),
) -> FlipMap {
    let r = image::imageops::crop_imm(reference, x0, y0, cw, ch).to_image();
    let t = image::imageops::crop_imm(test, x0, y0, cw, ch).to_image();
    let part = flip::flip_map(&r, &t, ppd);
    let (w, h) = reference.dimensions();
    let mut full = vec![0.0f32; w as usize * h as usize];
    for (y, row) in part.chunks_exact(cw as usize).enumerate() {
        let start = (y0 as usize + y) * w as usize + x0 as usize;
        full[start..start + cw as usize].copy_from_slice(row);
    }
    FlipMap::from_raw(w, h, full).expect("map has one value per pixel")
}

/// Compare `test` against `reference`: FLIP map plus [`Metrics`] over the (masked) pixels.
pub fn compare(
    reference: &RgbImage,
    test: &RgbImage,
    opts: &CompareOptions,
) -> Result<Comparison, CompareError> {
    check_size(reference, test)?;
    check_ppd(opts.pixels_per_degree)?;
    let (w, h) = reference.dimensions();
    if w == 0 || h == 0 {
        return Err(CompareError::EmptyImage);
    }
    if let Some(mask) = opts.mask {
        if (mask.width, mask.height) != (w, h) {
            return Err(CompareError::MaskSizeMismatch {
                mask: (mask.width, mask.height),
                image: (w, h),
            });
        }
    }
    let n = opts.mask.map_or(w as usize * h as usize, Mask::count);
    if n == 0 {
        return Err(CompareError::EmptyMask);
    }

    // Identical images have a FLIP error of exactly 0 everywhere (every filter sees the same
    // input): a correct submission that draws the reference's bytes costs no FLIP pass.
    let sparse = || {
        opts.sparse
            .then(|| {
                sparse::flip_near_differences(reference, test, opts.pixels_per_degree, opts.mask)
            })
            .flatten()
    };
    let flip_map = if reference.as_raw() == test.as_raw() {
        FlipMap::new(w, h)
    } else if let Some(map) = sparse() {
        map
    } else {
        match opts
            .mask
            .and_then(|m| crop_box(m, flip::support(opts.pixels_per_degree)))
        {
            Some(b) if opts.crop_to_mask => {
                flip_cropped(reference, test, opts.pixels_per_degree, b)
            }
            _ => flip(reference, test, opts.pixels_per_degree)?,
        }
    };

    let mask = opts.mask.map(|m| &m.pixels[..]);
    let map = flip_map.as_raw();
    let (wu, (ra, ta)) = (w as usize, (reference.as_raw(), test.as_raw()));
    // Rows in parallel, and per row loops the compiler can vectorise: a plain serial pass over
    // the pixels took a third of FLIP's time.
    let tol = opts.tolerance;
    let t = (0..h as usize)
        .into_par_iter()
        .map(|y| {
            let (e, a, b) = (
                &map[y * wu..(y + 1) * wu],
                &ra[3 * y * wu..3 * (y + 1) * wu],
                &ta[3 * y * wu..3 * (y + 1) * wu],
            );
            match mask {
                None => Tally::of_row(e, a, b, tol),
                Some(m) => Tally::of_masked_row(e, a, b, &m[y * wu..(y + 1) * wu], tol),
            }
        })
        .collect::<Vec<_>>()
        .into_iter()
        // In row order, so the float sums (hence the JSON) do not depend on thread timing.
        .fold(Tally::default(), Tally::merge);
    let mse = t.sq_err as f64 / (3 * n) as f64;
    let metrics = Metrics {
        pixels: n,
        pixels_per_degree: opts.pixels_per_degree,
        mean_flip: t.sum / n as f64,
        max_flip: t.max_flip,
        flip_percentiles: percentiles(map, mask, n),
        psnr_db: (t.sq_err > 0).then(|| 10.0 * (255.0f64 * 255.0 / mse).log10()),
        max_abs_diff: t.max_abs,
        tolerance: opts.tolerance,
        over_tolerance_share: t.over as f64 / n as f64,
    };
    Ok(Comparison { metrics, flip_map })
}

/// Running sums of [`compare`]'s per-pixel statistics.
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    sum: f64,
    max_flip: f32,
    sq_err: u64,
    max_abs: u8,
    over: usize,
}

impl Tally {
    /// All pixels of a row: FLIP values `e`, RGB bytes `a` and `b`.
    fn of_row(e: &[f32], a: &[u8], b: &[u8], tolerance: u8) -> Tally {
        let diffs = || a.iter().zip(b).map(|(a, b)| a.abs_diff(*b));
        let sq_err = diffs().map(|d| d as u64 * d as u64).sum::<u64>();
        let over = a
            .chunks_exact(3)
            .zip(b.chunks_exact(3))
            .filter(|(a, b)| a.iter().zip(*b).any(|(a, b)| a.abs_diff(*b) > tolerance))
            .count();
        Tally {
            sum: e.iter().map(|&v| v as f64).sum(),
            max_flip: e.iter().copied().fold(0.0, f32::max),
            sq_err,
            max_abs: diffs().max().unwrap_or(0),
            over,
        }
    }

    /// The pixels of a row where `mask` is true.
    fn of_masked_row(e: &[f32], a: &[u8], b: &[u8], mask: &[bool], tolerance: u8) -> Tally {
        let mut t = Tally::default();
        let pixels = e.iter().zip(a.chunks_exact(3)).zip(b.chunks_exact(3));
        for (((&e, a), b), _) in pixels.zip(mask).filter(|(_, &m)| m) {
            t.sum += e as f64;
            t.max_flip = t.max_flip.max(e);
            let d = [
                a[0].abs_diff(b[0]),
                a[1].abs_diff(b[1]),
                a[2].abs_diff(b[2]),
            ];
            t.sq_err += d.iter().map(|&d| d as u64 * d as u64).sum::<u64>();
            let worst = d[0].max(d[1]).max(d[2]);
            t.max_abs = t.max_abs.max(worst);
            t.over += usize::from(worst > tolerance);
        }
        t
    }

    fn merge(self, o: Tally) -> Tally {
        Tally {
            sum: self.sum + o.sum,
            max_flip: self.max_flip.max(o.max_flip),
            sq_err: self.sq_err + o.sq_err,
            max_abs: self.max_abs.max(o.max_abs),
            over: self.over + o.over,
        }
    }
}

/// Unsigned key ordered like `f32::total_cmp`.
fn order_key(v: f32) -> u32 {
    let b = v.to_bits();
    if b >> 31 == 1 {
        !b
    } else {
        b | 0x8000_0000
    }
}

/// Inverse of [`order_key`].
fn from_order_key(k: u32) -> f32 {
    f32::from_bits(if k >> 31 == 1 { k & 0x7fff_ffff } else { !k })
}

/// One radix-select level over the values of `map` that `mask` selects: for each of the
/// (up to 4) `prefixes` of the top `known` key bits, the histogram of the next `bits` bits of
/// the keys that start with it. In parallel chunks.
fn radix_level(
    map: &[f32],
    mask: Option<&[bool]>,
    prefixes: &[u32],
    known: u32,
    bits: u32,
) -> Vec<u32> {
    const CHUNK: usize = 1 << 15;
    let digits = 1usize << bits;
    let (len, shift) = (prefixes.len() * digits, 32 - known - bits);
    let count = |h: &mut [u32], k: u32, times: u32| {
        // The first level has no prefix yet: `checked_shr` (a shift by 32) gives 0.
        let p = k.checked_shr(32 - known).unwrap_or(0);
        let digit = (k >> shift) as usize & (digits - 1);
        for (j, &q) in prefixes.iter().enumerate() {
            if p == q {
                h[j * digits + digit] += times;
            }
        }
    };
    // Runs of equal values (all the zero-error pixels of a background) are counted at once:
    // incrementing one counter value by value is a chain of store-to-load stalls.
    fn count_runs(mut values: impl Iterator<Item = f32>, mut count: impl FnMut(u32, u32)) {
        let Some(first) = values.next() else { return };
        let (mut key, mut run) = (order_key(first), 1u32);
        for v in values {
            let k = order_key(v);
            if k == key {
                run += 1;
            } else {
                count(key, run);
                (key, run) = (k, 1);
            }
        }
        count(key, run);
    }
    map.par_chunks(CHUNK)
        .enumerate()
        .map(|(c, values)| {
            let mut h = vec![0u32; len];
            let add = |k, times| count(&mut h, k, times);
            match mask {
                None => count_runs(values.iter().copied(), add),
                Some(m) => count_runs(
                    values
                        .iter()
                        .zip(&m[c * CHUNK..])
                        .filter(|(_, &m)| m)
                        .map(|(&v, _)| v),
                    add,
                ),
            }
            h
        })
        .reduce(
            || vec![0u32; len],
            |mut a, b| {
                a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
                a
            },
        )
}

/// Nearest-rank percentiles of the `n > 0` values of `map` that `mask` selects: an exact radix
/// select on [`order_key`], 12 + 10 + 10 bits, one parallel pass per level for all four
/// percentiles at once. No copy and no sort: sorting even one histogram bucket (all the
/// zero-error pixels, say) cost as much as FLIP itself.
fn percentiles(map: &[f32], mask: Option<&[bool]>, n: usize) -> FlipPercentiles {
    // Integer ceil(n * p) - 1: a float product can land a hair above an integer.
    let mut rank =
        [500, 900, 990, 999].map(|per_mille: usize| (n * per_mille).div_ceil(1000).clamp(1, n) - 1);
    // The key bits found so far for each percentile (sorted, as the ranks are).
    let (mut prefix, mut known) = ([0u32; 4], 0u32);
    for bits in [12u32, 10, 10] {
        let digits = 1usize << bits;
        let mut distinct = prefix.to_vec();
        distinct.dedup();
        let hist = radix_level(map, mask, &distinct, known, bits);
        for t in 0..4 {
            let i = distinct.iter().position(|&d| d == prefix[t]).unwrap();
            let h = &hist[i * digits..(i + 1) * digits];
            let mut digit = 0;
            while rank[t] >= h[digit] as usize {
                rank[t] -= h[digit] as usize;
                digit += 1;
            }
            prefix[t] = (prefix[t] << bits) | digit as u32;
        }
        known += bits;
    }
    let [p50, p90, p99, p999] = prefix.map(from_order_key);
    FlipPercentiles {
        p50,
        p90,
        p99,
        p999,
    }
}

/// FLIP map as a magma heat map (black = no error, light yellow = maximal), pixel for pixel what
/// nv-flip's `apply_color_lut(&magma_lut())` produces.
pub fn heatmap(map: &FlipMap) -> RgbImage {
    let to_u8 = |c: f32| (c.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    let lut: Vec<[u8; 3]> = magma::MAGMA.iter().map(|c| c.map(to_u8)).collect();
    let mut out = RgbImage::new(map.width(), map.height());
    for (o, e) in out.pixels_mut().zip(map.pixels()) {
        // The reference rounds and wraps (`int(v * 255 + 0.5) % 256`); values are in [0, 1].
        let idx = (e.0[0] * 255.0 + 0.5) as usize % lut.len();
        o.0 = lut[idx];
    }
    out
}

/// Load an image file as 8-bit sRGB RGB (alpha, if any, is dropped, not composited).
/// The size is read from the header first: an image over [`MAX_IMAGE_PIXELS`] is refused
/// before any pixel is decoded (a small PNG can claim 13000 x 13000).
pub fn load_rgb(path: &Path) -> Result<RgbImage, CompareError> {
    let read = |error| CompareError::Read {
        path: path.to_path_buf(),
        error,
    };
    let reader = || {
        image::ImageReader::open(path)
            .map_err(image::ImageError::IoError)
            .and_then(|r| r.with_guessed_format().map_err(image::ImageError::IoError))
    };
    let (width, height) = reader().and_then(|r| r.into_dimensions()).map_err(read)?;
    if u64::from(width) * u64::from(height) > MAX_IMAGE_PIXELS {
        return Err(CompareError::TooLarge {
            path: path.to_path_buf(),
            width,
            height,
        });
    }
    reader()
        .and_then(|r| r.decode())
        .map(|img| img.into_rgb8())
        .map_err(read)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([(x * 255 / w) as u8, (y * 255 / h) as u8, 128])
        })
    }

    #[test]
    fn cropping_to_the_mask_keeps_every_masked_value_and_metric() {
        let (w, h) = (160u32, 120u32);
        let a = gradient(w, h);
        let b = RgbImage::from_fn(w, h, |x, y| {
            let p = a.get_pixel(x, y).0;
            let d = ((x * 7 + y * 13) % 23) as u8;
            image::Rgb([p[0].saturating_add(d), p[1], p[2].saturating_sub(d / 2)])
        });
        // A disc well inside the frame, as a sphere's coverage is.
        let pixels: Vec<bool> = (0..h)
            .flat_map(|y| {
                (0..w).map(move |x| (x as i32 - 70).pow(2) + (y as i32 - 60).pow(2) < 900)
            })
            .collect();
        let mask = Mask::new(w, h, pixels.clone()).unwrap();
        assert!(crop_box(&mask, flip::support(DEFAULT_PIXELS_PER_DEGREE)).is_some());
        let opts = |crop| CompareOptions {
            mask: Some(&mask),
            crop_to_mask: crop,
            ..Default::default()
        };
        let full = compare(&a, &b, &opts(false)).unwrap();
        let cropped = compare(&a, &b, &opts(true)).unwrap();
        assert_eq!(full.metrics, cropped.metrics);
        for (i, m) in pixels.iter().enumerate() {
            if *m {
                assert_eq!(
                    full.flip_map.as_raw()[i],
                    cropped.flip_map.as_raw()[i],
                    "pixel {i}"
                );
            }
        }
    }

    #[test]
    fn identical_images_have_zero_error() {
        let a = gradient(40, 30);
        let c = compare(&a, &a, &CompareOptions::default()).unwrap();
        assert_eq!(c.metrics.mean_flip, 0.0);
        assert_eq!(c.metrics.max_flip, 0.0);
        assert_eq!(c.metrics.psnr_db, None);
        assert_eq!(c.metrics.max_abs_diff, 0);
        assert_eq!(c.metrics.over_tolerance_share, 0.0);
        assert_eq!(c.metrics.pixels, 1200);
        // The shortcut compare takes for identical images is what the FLIP pass computes.
        let full = flip(&a, &a, CompareOptions::default().pixels_per_degree).unwrap();
        assert!(full.as_raw().iter().all(|e| *e == 0.0));
    }

    #[test]
    fn psnr_max_abs_and_tolerance() {
        let a = RgbImage::from_pixel(10, 10, image::Rgb([100, 100, 100]));
        let mut b = a.clone();
        b.put_pixel(0, 0, image::Rgb([110, 100, 100])); // 10 units off in one channel
        b.put_pixel(1, 0, image::Rgb([101, 100, 100])); // within tolerance
        let c = compare(&a, &b, &CompareOptions::default()).unwrap();
        let m = c.metrics;
        assert_eq!(m.max_abs_diff, 10);
        assert_eq!(m.over_tolerance_share, 0.01);
        let mse = (100.0 + 1.0) / 300.0;
        assert!((m.psnr_db.unwrap() - 10.0 * (65025.0f64 / mse).log10()).abs() < 1e-9);
        assert!(m.mean_flip > 0.0 && m.max_flip <= 1.0);
        assert!(m.flip_percentiles.p50 <= m.flip_percentiles.p90);
        assert!(m.flip_percentiles.p999 <= m.max_flip);
    }

    #[test]
    fn mask_restricts_statistics() {
        let a = RgbImage::from_pixel(64, 64, image::Rgb([20, 20, 20]));
        let mut b = a.clone();
        for y in 0..64 {
            for x in 48..64 {
                b.put_pixel(x, y, image::Rgb([250, 20, 20]));
            }
        }
        let left = Mask::from_fn(64, 64, |x, _| x < 16);
        let opts = CompareOptions {
            mask: Some(&left),
            ..Default::default()
        };
        let m = compare(&a, &b, &opts).unwrap().metrics;
        assert_eq!(m.pixels, 16 * 64);
        assert_eq!(m.max_abs_diff, 0);
        assert_eq!(m.psnr_db, None);
        // Far from the change, FLIP's filters do not reach: no error either.
        assert!(m.max_flip < 1e-6, "{}", m.max_flip);
        let all = compare(&a, &b, &CompareOptions::default()).unwrap().metrics;
        assert_eq!(all.max_abs_diff, 230);
        assert!((all.over_tolerance_share - 0.25).abs() < 1e-12);
        assert!(all.mean_flip > 0.1);

        // Statistics of a mask straddling the change equal those computed by brute force.
        let band = Mask::from_fn(64, 64, |x, y| (30..56).contains(&x) && y % 3 != 0);
        let opts = CompareOptions {
            mask: Some(&band),
            ..Default::default()
        };
        let c = compare(&a, &b, &opts).unwrap();
        let mut inside: Vec<f32> = c
            .flip_map
            .iter()
            .zip(band.pixels())
            .filter(|(_, &m)| m)
            .map(|(&v, _)| v)
            .collect();
        let mean = inside.iter().map(|&v| v as f64).sum::<f64>() / inside.len() as f64;
        inside.sort_by(f32::total_cmp);
        let rank = |pm: usize| inside[(inside.len() * pm).div_ceil(1000) - 1];
        let m = c.metrics;
        assert_eq!(m.pixels, inside.len());
        assert!((m.mean_flip - mean).abs() < 1e-12);
        assert_eq!(m.max_flip, *inside.last().unwrap());
        let p = m.flip_percentiles;
        assert_eq!(
            (p.p50, p.p90, p.p99, p.p999),
            (rank(500), rank(900), rank(990), rank(999))
        );
    }

    #[test]
    fn errors_are_typed() {
        let a = gradient(8, 8);
        let b = gradient(8, 9);
        assert!(matches!(
            compare(&a, &b, &CompareOptions::default()),
            Err(CompareError::SizeMismatch {
                reference: (8, 8),
                test: (8, 9)
            })
        ));
        let small = Mask::from_fn(4, 4, |_, _| true);
        let opts = CompareOptions {
            mask: Some(&small),
            ..Default::default()
        };
        assert!(matches!(
            compare(&a, &a, &opts),
            Err(CompareError::MaskSizeMismatch { .. })
        ));
        let none = Mask::from_fn(8, 8, |_, _| false);
        let opts = CompareOptions {
            mask: Some(&none),
            ..Default::default()
        };
        assert!(matches!(
            compare(&a, &a, &opts),
            Err(CompareError::EmptyMask)
        ));
        let empty = RgbImage::new(0, 0);
        assert!(matches!(
            compare(&empty, &empty, &CompareOptions::default()),
            Err(CompareError::EmptyImage)
        ));
        for ppd in [0.0, -1.0, f32::NAN, f32::INFINITY, 1e9] {
            assert!(matches!(
                flip(&a, &a, ppd),
                Err(CompareError::InvalidPixelsPerDegree(_))
            ));
        }
        let message = flip(&a, &a, 0.0).unwrap_err().to_string();
        assert_eq!(message, "pixels per degree must be in (0, 1000], got 0");
        assert!(matches!(
            Mask::new(2, 2, vec![true; 3]),
            Err(CompareError::MaskLength { got: 3, .. })
        ));
        assert_eq!(flip(&empty, &empty, 67.0).unwrap().len(), 0);
    }

    #[test]
    fn percentiles_use_nearest_rank() {
        let of = |v: &[f32]| percentiles(v, None, v.len());
        let v: Vec<f32> = (1..=1000).rev().map(|i| i as f32 / 1000.0).collect();
        let p = of(&v);
        assert_eq!((p.p50, p.p90, p.p99, p.p999), (0.5, 0.9, 0.99, 0.999));
        let p = of(&[0.25]);
        assert_eq!((p.p50, p.p999), (0.25, 0.25));
        // Against a full sort, with many values sharing histogram buckets (and a -0.0).
        let mut rng = 12345u32;
        let mut v: Vec<f32> = (0..10_007)
            .map(|_| {
                rng = rng.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (rng >> 8) as f32 / (1u32 << 24) as f32 * 0.01
            })
            .collect();
        v.push(-0.0);
        let p = of(&v);
        v.sort_by(f32::total_cmp);
        let rank = |pm: usize| v[(v.len() * pm).div_ceil(1000) - 1];
        assert_eq!(
            (p.p50, p.p90, p.p99, p.p999),
            (rank(500), rank(900), rank(990), rank(999))
        );
    }

    #[test]
    fn tiny_and_odd_sized_images_work() {
        for (w, h) in [(1, 1), (1, 7), (33, 2), (65, 3)] {
            let a = gradient(w, h);
            let b = RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 7) as u8, (y * 11) as u8, 3]));
            let map = flip(&a, &b, DEFAULT_PIXELS_PER_DEGREE).unwrap();
            assert!(map.iter().all(|v| (0.0..=1.0).contains(v)), "{w}x{h}");
        }
    }

    /// Band boundaries depend on the thread count; results must not.
    #[test]
    fn results_do_not_depend_on_thread_count() {
        let (w, h) = (70, 131);
        let a = gradient(w, h);
        let b = RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([(x * 3 + y) as u8, (y * 2) as u8, (x ^ y) as u8])
        });
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| compare(&a, &b, &CompareOptions::default()).unwrap())
        };
        let one = run(1);
        for threads in [2, 3, 8] {
            let other = run(threads);
            assert_eq!(one.flip_map.as_raw(), other.flip_map.as_raw(), "{threads}");
            assert_eq!(one.metrics, other.metrics, "{threads}");
        }
    }

    #[test]
    fn extreme_viewing_distances_stay_finite() {
        let a = gradient(24, 20);
        let b = RgbImage::from_fn(24, 20, |x, y| {
            image::Rgb([(x * 9) as u8, 40, (y * 5) as u8])
        });
        for ppd in [0.001, 0.5, MAX_PIXELS_PER_DEGREE] {
            let map = flip(&a, &b, ppd).unwrap();
            assert!(map.iter().all(|v| (0.0..=1.0).contains(v)), "ppd {ppd}");
        }
    }

    #[test]
    fn heatmap_uses_magma_ends() {
        let map = FlipMap::from_raw(3, 1, vec![0.0, 1.0, 0.5]).unwrap();
        let img = heatmap(&map);
        assert_eq!(img.get_pixel(0, 0).0, [0, 0, 4]); // magma's first colour
        assert_eq!(img.get_pixel(1, 0).0, [252, 253, 191]); // and last
    }

    #[test]
    fn metrics_serialise_to_json() {
        let a = gradient(16, 16);
        let m = compare(&a, &a, &CompareOptions::default()).unwrap().metrics;
        let json = serde_json::to_value(m).unwrap();
        assert_eq!(json["psnr_db"], serde_json::Value::Null);
        assert_eq!(json["flip_percentiles"]["p999"], 0.0);
    }
}
