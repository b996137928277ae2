//! LDR-FLIP (Andersson et al., HPG 2020), a port of NVIDIA's C++ reference (`FLIP/cpp/CPP/image.h`,
//! `color.h`, `sharedflip.h` as vendored by the `nv-flip-sys` crate).
//!
//! The maths follows the reference step by step: same constants, same filter construction, same
//! clamp-to-edge borders, horizontal then vertical separable filtering, so the error maps agree
//! to float rounding (~1e-5 per pixel). Only the evaluation differs:
//! - rows are processed in bands, in parallel with rayon (the reference build is
//!   single-threaded); each band slides a small window of horizontally filtered rows down the
//!   image, so the working set stays in cache and nothing image-sized is allocated;
//! - the filter loops are in `kernels.rs`: autovectorised, plus AVX2+FMA and AVX-512 copies
//!   picked at run time on x86-64 ([`Isa`]);
//! - polynomial `log2`/`exp2` and a Newton cube root, accurate to a few float ulps, replace
//!   scalar libm calls in the per-pixel maths so that it vectorises;
//! - sRGB decoding goes through a 256-entry table (the input is 8-bit, so the table is exact).

use image::RgbImage;
use rayon::prelude::*;

use super::kernels::{pad_taps, Kernels, Portable, LANES, STEP_ROWS};
#[cfg(target_arch = "x86_64")]
use super::kernels::{Avx2Fma, Avx512};

/// FLIP's constants (`FLIPConstants` in `sharedflip.h`).
const GQC: f32 = 0.7;
const GPC: f32 = 0.4;
const GPT: f32 = 0.95;
const GW: f32 = 0.082;
const GQF: f32 = 0.5;

const PI: f32 = std::f32::consts::PI;

// Colour-space constants, kept verbatim from `color.h` so the two implementations round alike.
#[allow(clippy::excessive_precision)]
const ILLUMINANT: [f32; 3] = [0.950428545, 1.0, 1.088900371];
#[allow(clippy::excessive_precision)]
const INV_ILLUMINANT: [f32; 3] = [1.052156925, 1.0, 0.918357670];

const RGB_TO_XYZ: [[f32; 3]; 3] = [
    [
        10135552.0 / 24577794.0,
        8788810.0 / 24577794.0,
        4435075.0 / 24577794.0,
    ],
    [
        2613072.0 / 12288897.0,
        8788810.0 / 12288897.0,
        887015.0 / 12288897.0,
    ],
    [
        1425312.0 / 73733382.0,
        8788810.0 / 73733382.0,
        70074185.0 / 73733382.0,
    ],
];

#[allow(clippy::excessive_precision)]
const XYZ_TO_RGB: [[f32; 3]; 3] = [
    [3.241003275, -1.537398934, -0.498615861],
    [-0.969224334, 1.875930071, 0.041554224],
    [0.055639423, -0.204011202, 1.057148933],
];

/// Horizontal-pass planes per image, stored row-interleaved (see [`Layout`]).
const P_Y: usize = 0; // achromatic, spatial filter
const P_CX: usize = 1; // red-green, spatial filter
const P_CZ1: usize = 2; // blue-yellow, first Gaussian of its sum-of-two filter
const P_CZ2: usize = 3; // blue-yellow, second Gaussian
const P_G: usize = 4; // normalised luminance * feature Gaussian
const P_D: usize = 5; // ... * first derivative
const P_DD: usize = 6; // ... * second derivative
const PLANES_PER_IMAGE: usize = 7;
const PLANES: usize = 2 * PLANES_PER_IMAGE;

/// The 1D filters of one FLIP evaluation (they depend only on pixels per degree).
#[derive(Debug, Clone)]
pub(super) struct Filters {
    spatial_radius: usize,
    y: Vec<f32>,
    cx: Vec<f32>,
    cz1: Vec<f32>,
    cz2: Vec<f32>,
    feature_radius: usize,
    g: Vec<f32>,
    dg: Vec<f32>,
    ddg: Vec<f32>,
}

/// `Gaussian(x2, a, b)` of `sharedflip.h`.
fn gaussian_ab(x2: f32, a: f32, b: f32) -> f32 {
    let pi_sq = PI * PI;
    a * (PI / b).sqrt() * (-pi_sq * x2 / b).exp()
}

/// `GaussianSqrt(x2, a, b)`: square root of the amplitude so that the 2D sum-of-Gaussians of the
/// blue-yellow channel can be split into two separable parts.
fn gaussian_sqrt(x2: f32, a: f32, b: f32) -> f32 {
    let pi_sq = PI * PI;
    (a * (PI / b).sqrt()).sqrt() * (-pi_sq * x2 / b).exp()
}

impl Filters {
    /// `setSpatialFilters` and `setFeatureFilter` of `image.h`.
    pub(super) fn new(ppd: f32) -> Filters {
        // Spatial (contrast sensitivity) filters.
        let (a1, b1) = ([1.0f32, 1.0, 34.1], [0.0047f32, 0.0053, 0.04]);
        let (a2, b2) = ([0.0f32, 0.0, 13.5], [1.0e-5f32, 1.0e-5, 0.025]);
        let max_b = b1.iter().chain(&b2).copied().fold(f32::MIN, f32::max);
        let spatial_radius = (3.0 * (max_b / (2.0 * PI * PI)).sqrt() * ppd).ceil() as usize;
        let dx = 1.0 / ppd;
        let n = 2 * spatial_radius + 1;
        let (mut y, mut cx, mut cz1, mut cz2) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let (mut sy, mut scx, mut scz1, mut scz2) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for i in 0..n {
            let ix = (i as f32 - spatial_radius as f32) * dx;
            let ix2 = ix * ix;
            y[i] = gaussian_ab(ix2, a1[0], b1[0]);
            cx[i] = gaussian_ab(ix2, a1[1], b1[1]);
            cz1[i] = gaussian_sqrt(ix2, a1[2], b1[2]);
            cz2[i] = gaussian_sqrt(ix2, a2[2], b2[2]);
            sy += y[i];
            scx += cx[i];
            scz1 += cz1[i];
            scz2 += cz2[i];
        }
        // Y and Cx sum to one; the two Cz halves so that the 2D sum of both products is one.
        let norm_cz = 1.0 / (scz1 * scz1 + scz2 * scz2).sqrt();
        let (ny, ncx) = (1.0 / sy, 1.0 / scx);
        y.iter_mut().for_each(|v| *v *= ny);
        cx.iter_mut().for_each(|v| *v *= ncx);
        cz1.iter_mut().for_each(|v| *v *= norm_cz);
        cz2.iter_mut().for_each(|v| *v *= norm_cz);

        // Feature (edge and point) detection filters: Gaussian and its two derivatives.
        let std_dev = 0.5 * GW * ppd;
        let feature_radius = (3.0 * std_dev).ceil() as usize;
        let m = 2 * feature_radius + 1;
        let (mut g, mut dg, mut ddg) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        let (mut g_sum, mut dg_neg, mut dg_pos, mut ddg_neg, mut ddg_pos) =
            (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for i in 0..m {
            let xx = i as f32 - feature_radius as f32;
            let gv = (-(xx * xx) / (2.0 * std_dev * std_dev)).exp();
            g_sum += gv;
            let d = -xx * gv;
            if d > 0.0 {
                dg_pos += d;
            } else {
                dg_neg -= d;
            }
            let dd = (xx * xx / (std_dev * std_dev) - 1.0) * gv;
            if dd > 0.0 {
                ddg_pos += dd;
            } else {
                ddg_neg -= dd;
            }
            (g[i], dg[i], ddg[i]) = (gv, d, dd);
        }
        // Gaussian sums to 1, derivative lobes to +1 and -1. The reference divides 0 by 0 (NaN)
        // when a lobe is empty (absurdly small ppd); we keep such taps at 0 instead.
        let div = |v: f32, s: f32| if s > 0.0 { v / s } else { 0.0 };
        for i in 0..m {
            g[i] /= g_sum;
            dg[i] = div(dg[i], if dg[i] > 0.0 { dg_pos } else { dg_neg });
            ddg[i] = div(ddg[i], if ddg[i] > 0.0 { ddg_pos } else { ddg_neg });
        }
        Filters {
            spatial_radius,
            y,
            cx,
            cz1,
            cz2,
            feature_radius,
            g,
            dg,
            ddg,
        }
    }

    fn max_radius(&self) -> usize {
        self.spatial_radius.max(self.feature_radius)
    }
}

/// How far, in pixels, a FLIP value depends on its neighbours: a pixel's value is the same in
/// any crop that keeps this many pixels around it (or reaches the image edge).
pub(super) fn support(ppd: f32) -> usize {
    Filters::new(ppd).max_radius()
}

/// `color3::computeMaxDistance`: the HyAB distance between green and blue raised to `GQC`, the
/// largest colour difference FLIP expects; computed with libm like the reference.
fn max_distance() -> f32 {
    let lab = |rgb: [f32; 3]| {
        let xyz = mat3::<Portable<false>>(&RGB_TO_XYZ, rgb);
        let f = |t: f32| {
            let delta = 6.0f32 / 29.0;
            if t > delta * delta * delta {
                t.powf(1.0 / 3.0)
            } else {
                t / (3.0 * delta * delta) + 4.0 / 29.0
            }
        };
        let (fx, fy, fz) = (
            f(xyz[0] * INV_ILLUMINANT[0]),
            f(xyz[1] * INV_ILLUMINANT[1]),
            f(xyz[2] * INV_ILLUMINANT[2]),
        );
        let l = 116.0 * fy - 16.0;
        [
            l,
            0.01 * l * (500.0 * (fx - fy)),
            0.01 * l * (200.0 * (fy - fz)),
        ]
    };
    let (g, b) = (lab([0.0, 1.0, 0.0]), lab([0.0, 0.0, 1.0]));
    let hyab = (g[0] - b[0]).abs() + ((g[1] - b[1]).powi(2) + (g[2] - b[2]).powi(2)).sqrt();
    hyab.powf(GQC)
}

/// `m * v`.
#[inline(always)]
fn mat3<K: Kernels>(m: &[[f32; 3]; 3], v: [f32; 3]) -> [f32; 3] {
    let row = |r: &[f32; 3]| K::madd(r[2], v[2], K::madd(r[1], v[1], r[0] * v[0]));
    [row(&m[0]), row(&m[1]), row(&m[2])]
}

/// `sRGB2LinearRGB` for every 8-bit value (the reference decodes `u8 / 255` with `powf`).
fn srgb_table() -> [f32; 256] {
    std::array::from_fn(|i| {
        let s = i as f32 / 255.0;
        if s <= 0.04045 {
            s / 12.92
        } else {
            ((s + 0.055) / 1.055).powf(2.4)
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Vectorisable elementary functions. Branches are written as selects so loops stay SIMD.

/// `log2(x)` for `x > 0` (denormals included), ~2 ulp. Garbage for `x <= 0`: callers select.
#[inline(always)]
fn log2_pos<K: Kernels>(x: f32) -> f32 {
    let tiny = x < f32::MIN_POSITIVE;
    let x = if tiny { x * 8_388_608.0 } else { x }; // 2^23 lifts denormals to normals
    let bits = x.to_bits();
    let e = ((bits >> 23) & 0xff) as i32 - 127;
    let m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000); // [1, 2)
    let big = m > std::f32::consts::SQRT_2;
    let m = if big { m * 0.5 } else { m }; // [sqrt(1/2), sqrt(2)): |t| <= 0.1716
    let e = e as f32 + if big { 1.0 } else { 0.0 } - if tiny { 23.0 } else { 0.0 };
    // ln(m) = 2 atanh(t) = 2 (t + t^3/3 + t^5/5 + ...), truncation error < 1e-9.
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    let p = [1.0 / 7.0, 1.0 / 5.0, 1.0 / 3.0, 1.0]
        .iter()
        .fold(1.0 / 9.0, |acc, &c| K::madd(acc, t2, c));
    K::madd((2.0 * std::f32::consts::LOG2_E) * t, p, e)
}

/// `2^y`, ~2 ulp for `y` in [-126, 127]; saturates outside (never NaN for finite `y`).
#[inline(always)]
fn exp2<K: Kernels>(y: f32) -> f32 {
    let y = if y > -126.0 { y } else { -126.0 };
    let y = if y < 127.0 { y } else { 127.0 };
    // Round to nearest with the 1.5 * 2^23 trick: no libm `round` in the SSE2 build, and the
    // integer lands in the low mantissa bits, so no float->int conversion either (a saturating
    // `as i32` does not vectorise).
    let shifted = y + 12_582_912.0;
    let n = shifted - 12_582_912.0;
    let n_int = shifted.to_bits().wrapping_sub(0x4b40_0000) as i32;
    let z = (y - n) * std::f32::consts::LN_2; // |z| <= 0.347: Taylor to z^7, error < 1e-8
    let p = [
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        1.0 / 2.0,
        1.0,
        1.0,
    ]
    .iter()
    .fold(1.0 / 5040.0, |acc, &c| K::madd(acc, z, c));
    p * f32::from_bits(((n_int + 127) as u32) << 23)
}

/// `powf(x, e)` for `x >= 0`, with C's `pow(0, 0) = 1` and `pow(0, e > 0) = 0`.
#[inline(always)]
fn pow_pos<K: Kernels>(x: f32, e: f32) -> f32 {
    let r = exp2::<K>(e * log2_pos::<K>(x));
    if x > 0.0 {
        r
    } else if e == 0.0 {
        1.0
    } else {
        0.0
    }
}

#[inline(always)]
fn clamp01(v: f32) -> f32 {
    // Same comparisons as the reference's Min/Max macros.
    let v = if v > 0.0 { v } else { 0.0 };
    if v > 1.0 {
        1.0
    } else {
        v
    }
}

/// Cube root for normal `x > 0`, ~2 ulp, without divisions (the divider is the pointwise pass's
/// bottleneck): a bit-trick guess of `x^(-1/3)` (7% off), three Newton steps
/// `y <- y (4 - x y^3) / 3` (quadratic convergence: 5e-3, 2e-5, 5e-10), then `x y^2`.
/// Garbage for `x <= 0`; callers select.
#[inline(always)]
fn cbrt_pos<K: Kernels>(x: f32) -> f32 {
    let mut y = f32::from_bits(0x54a2_1400u32.wrapping_sub(x.to_bits() / 3));
    for _ in 0..3 {
        y = y * K::madd(-x, y * y * y, 4.0) * (1.0 / 3.0);
    }
    x * y * y
}

/// CIELab's `f(t)` (cube root above (6/29)^3, linear below).
#[inline(always)]
fn lab_f<K: Kernels>(t: f32) -> f32 {
    let delta = 6.0f32 / 29.0;
    let cube = delta * delta * delta;
    let root = cbrt_pos::<K>(t);
    if t > cube {
        root
    } else {
        K::madd(1.0 / (3.0 * delta * delta), t, 4.0 / 29.0)
    }
}

/// Filtered YCxCz -> linear RGB (clamped to 0..=1) -> CIELab -> Hunt-adjusted Lab.
#[inline(always)]
fn hunt_lab<K: Kernels>(y: f32, cx: f32, cz: f32) -> [f32; 3] {
    // Reciprocals instead of the reference's divisions: an ulp apart, and divisions are slow.
    let yy = K::madd(y, 1.0 / 116.0, 16.0 / 116.0);
    let xyz = [
        K::madd(cx, 1.0 / 500.0, yy) * ILLUMINANT[0],
        yy * ILLUMINANT[1],
        K::madd(cz, -1.0 / 200.0, yy) * ILLUMINANT[2],
    ];
    let rgb = mat3::<K>(&XYZ_TO_RGB, xyz);
    let rgb = [clamp01(rgb[0]), clamp01(rgb[1]), clamp01(rgb[2])];
    let xyz = mat3::<K>(&RGB_TO_XYZ, rgb);
    let fx = lab_f::<K>(xyz[0] * INV_ILLUMINANT[0]);
    let fy = lab_f::<K>(xyz[1] * INV_ILLUMINANT[1]);
    let fz = lab_f::<K>(xyz[2] * INV_ILLUMINANT[2]);
    let l = K::madd(116.0, fy, -16.0);
    let a = 500.0 * (fx - fy);
    let b = 200.0 * (fy - fz);
    [l, 0.01 * l * a, 0.01 * l * b]
}

// ---------------------------------------------------------------------------------------------
// Passes.

/// Image size and the padded row length. A horizontally filtered image row is the 14 planes'
/// rows one after another (`PLANES * stride` floats), one contiguous chunk of the window.
#[derive(Debug, Clone, Copy)]
struct Layout {
    width: usize,
    /// Row length padded to a multiple of [`LANES`].
    stride: usize,
}

/// Scratch of the horizontal pass: clamp-to-edge padded rows of Y, Cx, Cz and normalised Y.
struct RowPads {
    len: usize,
    data: Vec<f32>,
}

/// Horizontal pass for one image row: decode both images' row to YCxCz, pad it, filter it.
#[inline(always)]
fn horizontal_row<K: Kernels>(
    k: K,
    f: &Filters,
    lut: &[f32; 256],
    lay: Layout,
    rows: [&[u8]; 2],
    pads: &mut RowPads,
    out: &mut [f32],
) {
    let r = f.max_radius();
    let w = lay.width;
    let len = pads.len;
    for (img, src) in rows.iter().enumerate() {
        let pad = &mut pads.data[img * 4 * len..(img + 1) * 4 * len];
        let (py, rest) = pad.split_at_mut(len);
        let (pcx, rest) = rest.split_at_mut(len);
        let (pcz, pyn) = rest.split_at_mut(len);
        for (x, px) in src.chunks_exact(3).enumerate() {
            let rgb = [
                lut[px[0] as usize],
                lut[px[1] as usize],
                lut[px[2] as usize],
            ];
            let xyz = mat3::<K>(&RGB_TO_XYZ, rgb);
            let (xn, yn, zn) = (
                xyz[0] * INV_ILLUMINANT[0],
                xyz[1] * INV_ILLUMINANT[1],
                xyz[2] * INV_ILLUMINANT[2],
            );
            let yv = 116.0 * yn - 16.0;
            py[r + x] = yv;
            pcx[r + x] = 500.0 * (xn - yn);
            pcz[r + x] = 200.0 * (yn - zn);
            // The feature filters see luminance normalised back to [0, 1].
            pyn[r + x] = yv * (1.0 / 116.0) + 16.0 / 116.0;
        }
        for p in [&mut *py, &mut *pcx, &mut *pcz, &mut *pyn] {
            let (first, last) = (p[r], p[r + w - 1]);
            p[..r].fill(first);
            p[r + w..].fill(last);
        }
        let (rs, rf) = (r - f.spatial_radius, r - f.feature_radius);
        let s = lay.stride;
        let planes = &mut out[img * PLANES_PER_IMAGE * s..(img + 1) * PLANES_PER_IMAGE * s];
        let mut planes = planes.chunks_exact_mut(s);
        let mut next = || planes.next().unwrap();
        // In plane order (P_Y, P_CX, P_CZ1, ...); filters of the same source go together so
        // they share its loads.
        k.conv_h(&py[rs..], [&f.y], [next()]);
        k.conv_h(&pcx[rs..], [&f.cx], [next()]);
        k.conv_h(&pcz[rs..], [&f.cz1, &f.cz2], [next(), next()]);
        k.conv_h(&pyn[rf..], [&f.g, &f.dg, &f.ddg], [next(), next(), next()]);
    }
}

/// The vertical taps, padded for [`Kernels::conv_v`].
#[derive(Debug, Clone)]
struct VerticalTaps {
    y: Vec<f32>,
    cx: Vec<f32>,
    cz1: Vec<f32>,
    cz2: Vec<f32>,
    g: Vec<f32>,
    dg: Vec<f32>,
    ddg: Vec<f32>,
}

impl VerticalTaps {
    fn new(f: &Filters) -> VerticalTaps {
        VerticalTaps {
            y: pad_taps(&f.y),
            cx: pad_taps(&f.cx),
            cz1: pad_taps(&f.cz1),
            cz2: pad_taps(&f.cz2),
            g: pad_taps(&f.g),
            dg: pad_taps(&f.dg),
            ddg: pad_taps(&f.ddg),
        }
    }
}

/// Vertically filtered rows per image: Y, Cx, Cz, dx, ddx, dy, ddy.
const FILTERED_PER_IMAGE: usize = 7;

/// Vertical pass and per-pixel FLIP for one step of `STEP_ROWS` output rows, of which the first
/// `out.len() / width` are kept. `spatial_rows` / `feature_rows` hold where in `window` each
/// input row the step needs starts; `scratch` holds `14 * STEP_ROWS` filtered rows.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn vertical_step<K: Kernels>(
    k: K,
    taps: &VerticalTaps,
    lay: Layout,
    cmax: f32,
    window: &[f32],
    spatial_rows: &[usize],
    feature_rows: &[usize],
    scratch: &mut [f32],
    out: &mut [f32],
) {
    let (s, w) = (lay.stride, lay.width);
    let rows_len = STEP_ROWS * s;
    let mut filtered = scratch.chunks_exact_mut(rows_len);
    for img in 0..2 {
        let p = |plane: usize| (img * PLANES_PER_IMAGE + plane) * s;
        let (sr, fr) = (spatial_rows, feature_rows);
        let mut next = || filtered.next().unwrap();
        let (y, cx, cz1, cz2) = (&taps.y[..], &taps.cx[..], &taps.cz1[..], &taps.cz2[..]);
        let (g, dg, ddg) = (&taps.g[..], &taps.dg[..], &taps.ddg[..]);
        // In the order of FILTERED_PER_IMAGE: Y, Cx, Cz (sum of two), dx, ddx, dy, ddy.
        k.conv_v(window, sr, &[(p(P_Y), y)], s, next());
        k.conv_v(window, sr, &[(p(P_CX), cx)], s, next());
        k.conv_v(window, sr, &[(p(P_CZ1), cz1), (p(P_CZ2), cz2)], s, next());
        // Derivative across x was taken horizontally; blur it in y. And vice versa.
        k.conv_v(window, fr, &[(p(P_D), g)], s, next());
        k.conv_v(window, fr, &[(p(P_DD), g)], s, next());
        k.conv_v(window, fr, &[(p(P_G), dg)], s, next());
        k.conv_v(window, fr, &[(p(P_G), ddg)], s, next());
    }
    let pccmax = GPC * cmax;
    let remap = (pccmax, GPT / pccmax, (1.0 - GPT) / (cmax - pccmax));
    for (m, out) in out.chunks_exact_mut(w).enumerate() {
        let row = |i: usize| &scratch[i * rows_len + m * s..][..w];
        flip_pixels::<K>(std::array::from_fn(row), remap, out);
    }
}

/// Per-pixel FLIP from the 14 filtered rows (reference's 7, then the test's), into `out`.
#[inline(always)]
fn flip_pixels<K: Kernels>(
    r: [&[f32]; 2 * FILTERED_PER_IMAGE],
    remap: (f32, f32, f32),
    out: &mut [f32],
) {
    let w = out.len();
    let (pccmax, below, above) = remap;
    let norm = std::f32::consts::FRAC_1_SQRT_2;
    let (ry, rcx, rcz, rdx, rddx, rdy, rddy) = (
        &r[0][..w],
        &r[1][..w],
        &r[2][..w],
        &r[3][..w],
        &r[4][..w],
        &r[5][..w],
        &r[6][..w],
    );
    let (ty, tcx, tcz, tdx, tddx, tdy, tddy) = (
        &r[7][..w],
        &r[8][..w],
        &r[9][..w],
        &r[10][..w],
        &r[11][..w],
        &r[12][..w],
        &r[13][..w],
    );
    for x in 0..w {
        // Colour: HyAB distance of Hunt-adjusted Lab, compressed and remapped to [0, 1].
        let lr = hunt_lab::<K>(ry[x], rcx[x], rcz[x]);
        let lt = hunt_lab::<K>(ty[x], tcx[x], tcz[x]);
        let (da, db) = (lr[1] - lt[1], lr[2] - lt[2]);
        let hyab = (lr[0] - lt[0]).abs() + K::madd(da, da, db * db).sqrt();
        let c = pow_pos::<K>(hyab, GQC);
        let c = if c < pccmax {
            c * below
        } else {
            K::madd(c - pccmax, above, GPT)
        };
        // Features: largest difference of edge or point strength.
        let len = |a: f32, b: f32| K::madd(a, a, b * b).sqrt();
        let (edge_r, edge_t) = (len(rdx[x], rdy[x]), len(tdx[x], tdy[x]));
        let (point_r, point_t) = (len(rddx[x], rddy[x]), len(tddx[x], tddy[x]));
        let (de, dp) = ((edge_r - edge_t).abs(), (point_r - point_t).abs());
        let m = norm * if de > dp { de } else { dp };
        // GQF is 0.5: the reference's pow(m, 0.5) is a square root.
        debug_assert_eq!(GQF, 0.5);
        let feature = m.sqrt();
        out[x] = pow_pos::<K>(c, 1.0 - feature);
    }
}

/// The kernels to use; the x86-64 variants carry proof that the CPU supports them.
#[derive(Debug, Clone, Copy)]
enum Isa {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2Fma(Avx2Fma),
    #[cfg(target_arch = "x86_64")]
    Avx512(Avx512),
}

impl Isa {
    /// The best this CPU has.
    fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(token) = Avx512::detect() {
                return Isa::Avx512(token);
            }
            if let Some(token) = Avx2Fma::detect() {
                return Isa::Avx2Fma(token);
            }
        }
        Isa::Baseline
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn horizontal_row_avx2(
    f: &Filters,
    lut: &[f32; 256],
    lay: Layout,
    rows: [&[u8]; 2],
    pads: &mut RowPads,
    out: &mut [f32],
) {
    horizontal_row(Portable::<true>, f, lut, lay, rows, pads, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn vertical_step_avx2(
    taps: &VerticalTaps,
    lay: Layout,
    cmax: f32,
    window: &[f32],
    spatial_rows: &[usize],
    feature_rows: &[usize],
    scratch: &mut [f32],
    out: &mut [f32],
) {
    let k = Portable::<true>;
    vertical_step(
        k,
        taps,
        lay,
        cmax,
        window,
        spatial_rows,
        feature_rows,
        scratch,
        out,
    )
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn horizontal_row_avx512(
    k: Avx512,
    f: &Filters,
    lut: &[f32; 256],
    lay: Layout,
    rows: [&[u8]; 2],
    pads: &mut RowPads,
    out: &mut [f32],
) {
    horizontal_row(k, f, lut, lay, rows, pads, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn vertical_step_avx512(
    k: Avx512,
    taps: &VerticalTaps,
    lay: Layout,
    cmax: f32,
    window: &[f32],
    spatial_rows: &[usize],
    feature_rows: &[usize],
    scratch: &mut [f32],
    out: &mut [f32],
) {
    vertical_step(
        k,
        taps,
        lay,
        cmax,
        window,
        spatial_rows,
        feature_rows,
        scratch,
        out,
    )
}

/// Zeroed floats starting on a 64-byte boundary. Rows and planes are multiples of 32 floats
/// (128 bytes) apart, so the vertical pass's vector loads never straddle cache lines.
struct AlignedBuf {
    data: Vec<f32>,
    offset: usize,
    len: usize,
}

impl AlignedBuf {
    fn new(len: usize) -> AlignedBuf {
        let data = vec![0.0f32; len + 16];
        let offset = data.as_ptr().align_offset(64);
        AlignedBuf { data, offset, len }
    }

    fn as_mut_slice(&mut self) -> &mut [f32] {
        &mut self.data[self.offset..self.offset + self.len]
    }
}

/// Per-pixel LDR-FLIP error of `test` against `reference` (same size, checked by the caller),
/// row-major, each value in [0, 1].
///
/// The image is cut into bands of rows, one rayon task each. A task slides a window of
/// horizontally filtered rows down its band (a ring: row `j` lives in slot
/// `(j + R) % (2R + STEP_ROWS)`), so the working set stays in L2 and nothing image-sized is
/// allocated; the price is `2R` extra horizontal rows per band.
pub(super) fn flip_map(reference: &RgbImage, test: &RgbImage, ppd: f32) -> Vec<f32> {
    flip_map_with(reference, test, ppd, Isa::detect())
}

/// [`flip_map`] with the kernels of `isa` (tests compare them all).
fn flip_map_with(reference: &RgbImage, test: &RgbImage, ppd: f32, isa: Isa) -> Vec<f32> {
    let (w, h) = (reference.width() as usize, reference.height() as usize);
    debug_assert_eq!((w, h), (test.width() as usize, test.height() as usize));
    if w == 0 || h == 0 {
        return Vec::new();
    }
    let filters = Filters::new(ppd);
    let vtaps = VerticalTaps::new(&filters);
    let lut = srgb_table();
    let cmax = max_distance();
    let lay = Layout {
        width: w,
        stride: w.div_ceil(LANES) * LANES,
    };
    let r = filters.max_radius();
    let slots = 2 * r + STEP_ROWS;
    let row_len = PLANES * lay.stride;
    let pad_len = lay.stride + 2 * r + LANES;
    let (ref_raw, test_raw) = (reference.as_raw(), test.as_raw());

    // Two bands per thread for balance, but bands of at least 4R rows to bound the overlap.
    let threads = rayon::current_num_threads().max(1);
    let band = h
        .div_ceil(2 * threads)
        .max(4 * r)
        .next_multiple_of(STEP_ROWS);

    let mut map = vec![0.0f32; w * h];
    map.par_chunks_mut(w * band)
        .enumerate()
        .for_each(|(band_index, chunk)| {
            let y0 = (band_index * band) as isize;
            let mut window_buf = AlignedBuf::new(slots * row_len);
            let window = window_buf.as_mut_slice();
            let mut pads = RowPads {
                len: pad_len,
                data: vec![0.0; 8 * pad_len],
            };
            let mut scratch_buf = AlignedBuf::new(2 * FILTERED_PER_IMAGE * STEP_ROWS * lay.stride);
            let scratch = scratch_buf.as_mut_slice();
            let mut spatial_rows = vec![0usize; 2 * filters.spatial_radius + STEP_ROWS];
            let mut feature_rows = vec![0usize; 2 * filters.feature_radius + STEP_ROWS];
            let slot = |j: isize| (j + r as isize) as usize % slots;

            let mut filter_row = |j: isize, window: &mut [f32]| {
                let y = j.clamp(0, h as isize - 1) as usize;
                let rows = [
                    &ref_raw[y * w * 3..(y + 1) * w * 3],
                    &test_raw[y * w * 3..(y + 1) * w * 3],
                ];
                let out = &mut window[slot(j) * row_len..(slot(j) + 1) * row_len];
                match isa {
                    // SAFETY (both): the variant's token proves the CPU has the features the
                    // wrapper is compiled for.
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx512(k) => unsafe {
                        horizontal_row_avx512(k, &filters, &lut, lay, rows, &mut pads, out)
                    },
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx2Fma(_) => unsafe {
                        horizontal_row_avx2(&filters, &lut, lay, rows, &mut pads, out)
                    },
                    Isa::Baseline => {
                        let k = Portable::<false>;
                        horizontal_row(k, &filters, &lut, lay, rows, &mut pads, out)
                    }
                }
            };
            for j in y0 - r as isize..y0 + r as isize {
                filter_row(j, window);
            }
            for (i, out) in chunk.chunks_mut(STEP_ROWS * w).enumerate() {
                let y = y0 + (i * STEP_ROWS) as isize;
                for j in y + r as isize..y + (r + STEP_ROWS) as isize {
                    filter_row(j, window);
                }
                let offsets = |radius: usize, v: &mut [usize]| {
                    for (k, o) in v.iter_mut().enumerate() {
                        *o = slot(y + k as isize - radius as isize) * row_len;
                    }
                };
                offsets(filters.spatial_radius, &mut spatial_rows);
                offsets(filters.feature_radius, &mut feature_rows);
                let (sr, fr) = (&spatial_rows[..], &feature_rows[..]);
                let (t, sc) = (&vtaps, &mut *scratch);
                match isa {
                    // SAFETY (both): the variant's token proves the CPU has the features the
                    // wrapper is compiled for.
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx512(k) => unsafe {
                        vertical_step_avx512(k, t, lay, cmax, window, sr, fr, sc, out)
                    },
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx2Fma(_) => unsafe {
                        vertical_step_avx2(t, lay, cmax, window, sr, fr, sc, out)
                    },
                    Isa::Baseline => {
                        let k = Portable::<false>;
                        vertical_step(k, t, lay, cmax, window, sr, fr, sc, out)
                    }
                }
            }
        });
    map
}

#[cfg(test)]
mod tests {
    use super::*;

    type P = Portable<false>;

    #[test]
    fn fast_log2_exp2_pow_match_libm() {
        let mut worst = 0.0f32;
        for i in 1..20_000 {
            let x = (i as f32 / 20_000.0).powi(3);
            let rel = |a: f32, b: f32| ((a - b) / b).abs();
            worst = worst.max(rel(pow_pos::<P>(x, GQC), x.powf(GQC)));
            if x > 0.008857 {
                worst = worst.max(rel(lab_f::<P>(x), x.powf(1.0 / 3.0)));
            }
            worst = worst.max(rel(cbrt_pos::<P>(x), x.powf(1.0 / 3.0)));
            worst = worst.max(rel(exp2::<P>(-x * 30.0), (-x * 30.0).exp2()));
        }
        assert!(worst < 2e-6, "worst relative error {worst}");
        assert_eq!(pow_pos::<P>(0.0, 0.3), 0.0);
        assert_eq!(pow_pos::<P>(0.0, 0.0), 1.0);
        assert!((log2_pos::<P>(1.0e-40) - 1.0e-40f32.log2()).abs() < 1e-4);
    }

    /// Every kernel set this CPU can run computes the same map (to float rounding: FMA and
    /// the AVX-512 summation order differ). Odd sizes exercise the 32-pixel remainders.
    #[test]
    fn instruction_sets_agree() {
        let (w, h) = (203, 45);
        let noise = |seed: u32| {
            RgbImage::from_fn(w, h, |x, y| {
                let v = (x.wrapping_mul(73_856_093) ^ y.wrapping_mul(19_349_663) ^ seed)
                    .wrapping_mul(2_654_435_761);
                let smooth = ((x + y) * 255 / (w + h)) as u8;
                image::Rgb([smooth, (v >> 24) as u8, smooth / 2 + (v >> 28) as u8])
            })
        };
        let (a, b) = (noise(1), noise(2));
        let reference = flip_map_with(&a, &b, 67.0213, Isa::Baseline);
        assert!(reference.iter().any(|&v| v > 0.1));
        #[allow(unused_mut)]
        let mut isas: Vec<Isa> = Vec::new();
        #[cfg(target_arch = "x86_64")]
        {
            isas.extend(Avx2Fma::detect().map(Isa::Avx2Fma));
            isas.extend(Avx512::detect().map(Isa::Avx512));
        }
        for isa in isas {
            let map = flip_map_with(&a, &b, 67.0213, isa);
            let worst = map
                .iter()
                .zip(&reference)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < 1e-4, "{isa:?}: {worst}");
        }
    }

    #[test]
    fn filters_are_normalised() {
        let f = Filters::new(67.0213);
        assert_eq!((f.spatial_radius, f.feature_radius), (10, 9));
        let sum = |v: &[f32]| v.iter().sum::<f32>();
        assert!((sum(&f.y) - 1.0).abs() < 1e-5);
        assert!((sum(&f.cx) - 1.0).abs() < 1e-5);
        assert!((sum(&f.cz1).powi(2) + sum(&f.cz2).powi(2) - 1.0).abs() < 1e-5);
        assert!((sum(&f.g) - 1.0).abs() < 1e-5);
        let pos = |v: &[f32]| v.iter().filter(|x| **x > 0.0).sum::<f32>();
        assert!((pos(&f.dg) - 1.0).abs() < 1e-5 && (pos(&f.ddg) - 1.0).abs() < 1e-5);
        assert!(sum(&f.dg).abs() < 1e-5 && sum(&f.ddg).abs() < 1e-5);
    }

    #[test]
    fn max_distance_matches_flip() {
        // Value printed by NVIDIA's reference for computeMaxDistance(0.7).
        assert!(
            (max_distance() - 41.2760).abs() < 1e-3,
            "{}",
            max_distance()
        );
    }
}
