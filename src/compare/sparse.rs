//! FLIP only where it can be nonzero.
//!
//! In: the two images, the pixels per degree, the optional mask. Out: the FLIP map, exactly
//! the values the full pass gives wherever they can differ from zero (and, with a mask, where
//! the mask is), zero elsewhere; or `None` when the differences are too widespread for this to
//! pay, and the caller runs the full (or cropped) pass.
//!
//! Rules: a pixel's FLIP value depends only on the pixels within [`flip::support`] of it, so
//! where the two images agree on that whole neighbourhood both filters see the same input and
//! the value is exactly 0. Each differing pixel makes a box of the pixels it reaches; touching
//! boxes are merged; each box is computed on a window that keeps the support around it, so its
//! values equal the full map's bit for bit (the rule the mask crop relies on too), and boxes
//! without a masked pixel are skipped. A passing submission differs from the reference in a
//! handful of pixels (rounding), so its scenes cost a few small windows instead of the sphere's
//! box.

use image::RgbImage;

use super::{flip, FlipMap, Mask};

/// More differing pixels than this and the boxes are not worth collecting: the full pass runs.
const MAX_DIFFERENCES: usize = 512;

/// The windows must stay under this share of the image, or the full (or cropped) pass is cheaper.
const MAX_WINDOW_SHARE: usize = 4; // a quarter

/// A box of pixels, half-open: `x0..x1` by `y0..y1`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Box2 {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Box2 {
    fn touches(&self, o: &Box2) -> bool {
        self.x0 <= o.x1 && o.x0 <= self.x1 && self.y0 <= o.y1 && o.y0 <= self.y1
    }
    fn union(&self, o: &Box2) -> Box2 {
        Box2 {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }
    /// Grown by `s` on every side, within a `w` x `h` image.
    fn grown(&self, s: usize, (w, h): (usize, usize)) -> Box2 {
        Box2 {
            x0: self.x0.saturating_sub(s),
            y0: self.y0.saturating_sub(s),
            x1: (self.x1 + s).min(w),
            y1: (self.y1 + s).min(h),
        }
    }
    fn area(&self) -> usize {
        (self.x1 - self.x0) * (self.y1 - self.y0)
    }
}

/// The FLIP map computed near differing pixels only; `None` when they are too many or their
/// windows too large for this to pay.
pub(super) fn flip_near_differences(
    reference: &RgbImage,
    test: &RgbImage,
    ppd: f32,
    mask: Option<&Mask>,
) -> Option<FlipMap> {
    let (w, h) = (reference.width() as usize, reference.height() as usize);
    let s = flip::support(ppd);
    let mut boxes = reach_boxes(reference, test, s)?;
    if let Some(m) = mask {
        boxes
            .retain(|b| (b.y0..b.y1).any(|y| m.pixels[y * w + b.x0..y * w + b.x1].contains(&true)));
    }
    let cost: usize = boxes.iter().map(|b| b.grown(s, (w, h)).area()).sum();
    if cost * MAX_WINDOW_SHARE > w * h {
        return None;
    }
    let mut full = vec![0.0f32; w * h];
    for b in &boxes {
        window_into(reference, test, ppd, s, *b, &mut full);
    }
    Some(FlipMap::from_raw(w as u32, h as u32, full).expect("map has one value per pixel"))
}

/// The pixels each differing pixel reaches (its box grown by `s`), merged until no two touch;
/// `None` over [`MAX_DIFFERENCES`] differing pixels.
fn reach_boxes(reference: &RgbImage, test: &RgbImage, s: usize) -> Option<Vec<Box2>> {
    let (w, h) = (reference.width() as usize, reference.height() as usize);
    let mut boxes: Vec<Box2> = Vec::new();
    let rows = reference.as_raw().chunks_exact(3 * w);
    for (y, (ra, rb)) in rows.zip(test.as_raw().chunks_exact(3 * w)).enumerate() {
        if ra == rb {
            continue;
        }
        for (x, (pa, pb)) in ra.chunks_exact(3).zip(rb.chunks_exact(3)).enumerate() {
            if pa != pb {
                if boxes.len() == MAX_DIFFERENCES {
                    return None;
                }
                let p = Box2 {
                    x0: x,
                    y0: y,
                    x1: x + 1,
                    y1: y + 1,
                };
                boxes.push(p.grown(s, (w, h)));
            }
        }
    }
    // Merge until stable: a union can reach a box its parts did not.
    let mut merged = true;
    while merged {
        merged = false;
        let mut out: Vec<Box2> = Vec::with_capacity(boxes.len());
        for b in boxes {
            match out.iter_mut().find(|o| o.touches(&b)) {
                Some(o) => {
                    *o = o.union(&b);
                    merged = true;
                }
                None => out.push(b),
            }
        }
        boxes = out;
    }
    Some(boxes)
}

/// FLIP on `b` grown by `s` (within the image), its values on `b` written into `full` (the
/// whole image's map, row-major).
fn window_into(
    reference: &RgbImage,
    test: &RgbImage,
    ppd: f32,
    s: usize,
    b: Box2,
    full: &mut [f32],
) {
    let (w, h) = (reference.width() as usize, reference.height() as usize);
    let win = b.grown(s, (w, h));
    let ww = win.x1 - win.x0;
    let crop = |img: &RgbImage| {
        let (x, y) = (win.x0 as u32, win.y0 as u32);
        image::imageops::crop_imm(img, x, y, ww as u32, (win.y1 - win.y0) as u32).to_image()
    };
    let part = flip::flip_map(&crop(reference), &crop(test), ppd);
    for y in b.y0..b.y1 {
        let src = &part[(y - win.y0) * ww + (b.x0 - win.x0)..][..b.x1 - b.x0];
        full[y * w + b.x0..y * w + b.x1].copy_from_slice(src);
    }
}

#[cfg(test)]
mod tests {
    use super::super::{compare, CompareOptions, DEFAULT_PIXELS_PER_DEGREE};
    use super::*;

    /// A smooth image and a copy with `n` scattered pixels changed (some at the edges).
    fn pair(w: u32, h: u32, n: usize, seed: u64) -> (RgbImage, RgbImage) {
        let a = RgbImage::from_fn(w, h, |x, y| {
            image::Rgb([
                (x * 255 / w) as u8,
                (y * 255 / h) as u8,
                ((x + y) % 256) as u8,
            ])
        });
        let mut b = a.clone();
        let mut state = seed;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        let mut spots = vec![(0, 0), (w - 1, h - 1), (w - 1, 0)];
        spots.extend((0..n).map(|_| (next() % w, next() % h)));
        for (x, y) in spots {
            let p = b.get_pixel_mut(x, y);
            p.0[next() as usize % 3] ^= 1 + (next() % 200) as u8;
        }
        (a, b)
    }

    #[test]
    fn equals_the_full_map_bit_for_bit() {
        for (w, h, n, ppd) in [
            (400, 300, 5, DEFAULT_PIXELS_PER_DEGREE),
            (197, 161, 2, DEFAULT_PIXELS_PER_DEGREE),
            (300, 200, 12, 30.0),
            (511, 513, 8, 120.0),
        ] {
            let (a, b) = pair(w, h, n, w as u64 * 31 + n as u64);
            let full = flip::flip_map(&a, &b, ppd);
            let sparse = flip_near_differences(&a, &b, ppd, None)
                .unwrap_or_else(|| panic!("{w}x{h} with {n} differences is sparse"));
            assert_eq!(&full[..], sparse.as_raw().as_slice(), "{w}x{h}, ppd {ppd}");
            assert!(full.iter().any(|v| *v > 0.0));
        }
    }

    #[test]
    fn with_a_mask_the_metrics_and_masked_values_are_the_full_passs() {
        let (w, h) = (400u32, 320u32);
        let (a, b) = pair(w, h, 6, 7);
        let pixels: Vec<bool> = (0..h)
            .flat_map(|y| {
                (0..w).map(move |x| (x as i32 - 180).pow(2) + (y as i32 - 160).pow(2) < 14400)
            })
            .collect();
        let mask = Mask::new(w, h, pixels.clone()).unwrap();
        let ppd = DEFAULT_PIXELS_PER_DEGREE;
        assert!(flip_near_differences(&a, &b, ppd, Some(&mask)).is_some());
        let opts = |sparse| CompareOptions {
            mask: Some(&mask),
            crop_to_mask: false,
            sparse,
            ..Default::default()
        };
        let dense = compare(&a, &b, &opts(false)).unwrap();
        let sparse = compare(&a, &b, &opts(true)).unwrap();
        assert_eq!(dense.metrics, sparse.metrics);
        for (i, m) in pixels.iter().enumerate() {
            if *m {
                assert_eq!(dense.flip_map.as_raw()[i], sparse.flip_map.as_raw()[i]);
            }
        }
    }

    #[test]
    fn widespread_differences_fall_back_to_the_full_pass() {
        let (a, b) = pair(128, 128, 600, 3);
        assert!(flip_near_differences(&a, &b, DEFAULT_PIXELS_PER_DEGREE, None).is_none());
        // Few, but their windows would cover the image.
        let (a, b) = pair(64, 64, 30, 5);
        assert!(flip_near_differences(&a, &b, DEFAULT_PIXELS_PER_DEGREE, None).is_none());
    }
}
