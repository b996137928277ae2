//! Our LDR-FLIP against NVIDIA's reference (the `nv-flip` crate, C++ under the hood) on
//! synthetic image pairs: mean FLIP must agree within 1e-3.

use image::{Rgb, RgbImage};
use shadecheck::compare::{self, FlipMap};

/// Deterministic noise (xorshift), so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 32) as u32
    }
    fn byte(&mut self) -> u8 {
        self.next() as u8
    }
}

fn gradient(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        Rgb([
            (x * 255 / w.max(2).saturating_sub(1).max(1)).min(255) as u8,
            (y * 255 / h.max(2).saturating_sub(1).max(1)).min(255) as u8,
            ((x + y) % 256) as u8,
        ])
    })
}

fn noise(w: u32, h: u32, seed: u64) -> RgbImage {
    let mut rng = Rng(seed);
    RgbImage::from_fn(w, h, |_, _| Rgb([rng.byte(), rng.byte(), rng.byte()]))
}

fn add_noise(img: &RgbImage, amplitude: i32, seed: u64) -> RgbImage {
    let mut rng = Rng(seed);
    let mut out = img.clone();
    for p in out.pixels_mut() {
        for c in &mut p.0 {
            let d = (rng.next() % (2 * amplitude as u32 + 1)) as i32 - amplitude;
            *c = (*c as i32 + d).clamp(0, 255) as u8;
        }
    }
    out
}

/// A Lambert-shaded sphere on a dark background, centre shifted by `dx` pixels.
fn sphere(w: u32, h: u32, dx: f32, colour: [f32; 3]) -> RgbImage {
    let (cx, cy, r) = (w as f32 / 2.0 + dx, h as f32 / 2.0, w.min(h) as f32 * 0.35);
    let light = {
        let l = [-0.4f32, 0.5, 0.77];
        let n = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
        l.map(|v| v / n)
    };
    RgbImage::from_fn(w, h, |x, y| {
        let (px, py) = ((x as f32 + 0.5 - cx) / r, (cy - y as f32 - 0.5) / r);
        let d2 = px * px + py * py;
        if d2 > 1.0 {
            return Rgb([12, 12, 16]);
        }
        let n = [px, py, (1.0 - d2).sqrt()];
        let lambert = (n[0] * light[0] + n[1] * light[1] + n[2] * light[2]).max(0.0);
        let v = 0.05 + 0.95 * lambert;
        // Display encoding so the gradient looks like a render.
        Rgb(colour.map(|c| ((c * v).powf(1.0 / 2.2) * 255.0).round() as u8))
    })
}

fn box_blur(img: &RgbImage) -> RgbImage {
    let (w, h) = img.dimensions();
    RgbImage::from_fn(w, h, |x, y| {
        let mut sum = [0u32; 3];
        let mut n = 0;
        for yy in y.saturating_sub(1)..(y + 2).min(h) {
            for xx in x.saturating_sub(1)..(x + 2).min(w) {
                for (s, c) in sum.iter_mut().zip(img.get_pixel(xx, yy).0) {
                    *s += c as u32;
                }
                n += 1;
            }
        }
        Rgb(sum.map(|s| ((s + n / 2) / n) as u8))
    })
}

fn posterize(img: &RgbImage, step: u8) -> RgbImage {
    let mut out = img.clone();
    out.pixels_mut()
        .for_each(|p| p.0 = p.0.map(|c| c / step * step));
    out
}

fn nv_flip_map(reference: &RgbImage, test: &RgbImage, ppd: f32) -> Vec<f32> {
    let (w, h) = reference.dimensions();
    let r = nv_flip::FlipImageRgb8::with_data(w, h, reference.as_raw());
    let t = nv_flip::FlipImageRgb8::with_data(w, h, test.as_raw());
    nv_flip::flip(r, t, ppd).to_vec()
}

fn mean(v: &[f32]) -> f64 {
    v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64
}

/// Compares one pair; returns |mean difference|.
fn check(name: &str, reference: &RgbImage, test: &RgbImage, ppd: f32) -> f64 {
    let ours = compare::flip(reference, test, ppd).unwrap();
    let theirs = nv_flip_map(reference, test, ppd);
    assert_eq!(ours.len(), theirs.len());
    let (m_ours, m_theirs) = (mean(ours.as_raw()), mean(&theirs));
    let per_pixel = ours
        .as_raw()
        .iter()
        .zip(&theirs)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    eprintln!(
        "{name:<28} ppd {ppd:>7.3}: ours {m_ours:.6} nv-flip {m_theirs:.6} |mean diff| {:.2e} max pixel diff {per_pixel:.2e}",
        (m_ours - m_theirs).abs()
    );
    assert!(
        (m_ours - m_theirs).abs() < 1e-3,
        "{name}: mean FLIP {m_ours} vs nv-flip {m_theirs}"
    );
    // Not required, but the port follows the reference closely enough to hold per pixel too.
    assert!(per_pixel < 1e-2, "{name}: a pixel differs by {per_pixel}");
    (m_ours - m_theirs).abs()
}

#[test]
fn mean_flip_agrees_with_nv_flip() {
    let (w, h) = (203, 157); // not a multiple of the SIMD block, odd both ways
    let g = gradient(w, h);
    let s = sphere(w, h, 0.0, [1.0, 0.55, 0.3]);
    let pairs: Vec<(&str, RgbImage, RgbImage)> = vec![
        ("identical gradient", g.clone(), g.clone()),
        ("gradient + noise 4", g.clone(), add_noise(&g, 4, 1)),
        ("gradient + noise 40", g.clone(), add_noise(&g, 40, 2)),
        ("noise vs noise", noise(w, h, 3), noise(w, h, 4)),
        ("gradient vs posterized", g.clone(), posterize(&g, 32)),
        (
            "sphere shifted 1.5px",
            s.clone(),
            sphere(w, h, 1.5, [1.0, 0.55, 0.3]),
        ),
        (
            "sphere shifted 8px",
            s.clone(),
            sphere(w, h, 8.0, [1.0, 0.55, 0.3]),
        ),
        (
            "sphere vs other colour",
            s.clone(),
            sphere(w, h, 0.0, [0.3, 0.6, 1.0]),
        ),
        ("sphere vs blurred", s.clone(), box_blur(&s)),
        ("sphere vs black", s.clone(), RgbImage::new(w, h)),
        (
            "white vs black",
            RgbImage::from_pixel(w, h, Rgb([255; 3])),
            RgbImage::new(w, h),
        ),
    ];
    let mut worst = 0.0f64;
    for (name, a, b) in &pairs {
        worst = worst.max(check(name, a, b, compare::DEFAULT_PIXELS_PER_DEGREE));
    }
    // Other viewing distances change the filter sizes; nv-flip's own default too.
    for ppd in [nv_flip::DEFAULT_PIXELS_PER_DEGREE, 10.0, 30.0, 120.0] {
        worst = worst.max(check("sphere vs blurred", &s, &box_blur(&s), ppd));
        worst = worst.max(check("gradient + noise 40", &g, &add_noise(&g, 40, 5), ppd));
    }
    // Degenerate shapes: thinner than the filters, clamp-to-edge everywhere.
    for (w, h) in [(1, 1), (1, 40), (40, 1), (7, 5), (64, 64)] {
        let g = gradient(w, h);
        worst = worst.max(check(
            &format!("tiny {w}x{h}"),
            &g,
            &add_noise(&g, 30, 9),
            67.0,
        ));
    }
    eprintln!("worst |mean diff| = {worst:.3e}");
}

#[test]
fn identical_images_give_zero() {
    let s = sphere(96, 80, 0.0, [0.9, 0.9, 0.9]);
    let ours = compare::flip(&s, &s, compare::DEFAULT_PIXELS_PER_DEGREE).unwrap();
    assert!(ours.iter().all(|&v| v == 0.0));
    assert!(nv_flip_map(&s, &s, compare::DEFAULT_PIXELS_PER_DEGREE)
        .iter()
        .all(|&v| v == 0.0));
}

#[test]
fn heatmap_is_byte_identical_to_nv_flip() {
    let (w, h) = (120, 90);
    let a = sphere(w, h, 0.0, [1.0, 0.8, 0.6]);
    let b = add_noise(&sphere(w, h, 3.0, [1.0, 0.8, 0.6]), 20, 11);
    let theirs = nv_flip_map(&a, &b, 67.0);
    // Same input map for both colourings, so any difference is the colour map's.
    let map = FlipMap::from_raw(w, h, theirs.clone()).unwrap();
    let ours = compare::heatmap(&map);
    let lut = nv_flip::magma_lut();
    let reference = nv_flip::FlipImageFloat::with_data(w, h, &theirs).apply_color_lut(&lut);
    assert_eq!(ours.as_raw(), &reference.to_vec());
}
