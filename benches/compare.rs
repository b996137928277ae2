//! Our FLIP against nv-flip (NVIDIA's single-threaded C++) on a 512x512 pair.
//!
//! `cargo bench --bench compare [-- RUNS]`: median and minimum wall time of RUNS (default 15)
//! evaluations each, side by side, and the speed ratio. Not a test: timings depend on the
//! machine (set `RAYON_NUM_THREADS` to pin our thread count; nv-flip is single-threaded).

use std::time::{Duration, Instant};

use image::{Rgb, RgbImage};
use shadecheck::compare;

fn scene(size: u32, shift: f32, seed: u32) -> RgbImage {
    let c = size as f32 / 2.0;
    let r = size as f32 * 0.35;
    RgbImage::from_fn(size, size, |x, y| {
        let (px, py) = ((x as f32 + 0.5 - c - shift) / r, (c - y as f32 - 0.5) / r);
        let d2 = px * px + py * py;
        // Cheap hash noise so the test image has fine detail like a path-traced render.
        let n = (x.wrapping_mul(73_856_093) ^ y.wrapping_mul(19_349_663) ^ seed)
            .wrapping_mul(2_654_435_761)
            >> 29;
        if d2 > 1.0 {
            return Rgb([(x / 4) as u8, 20, (y / 4) as u8]);
        }
        let lambert = (-0.4 * px + 0.5 * py + 0.77 * (1.0 - d2).sqrt()).max(0.0);
        let v = (0.05 + 0.95 * lambert).powf(1.0 / 2.2) * 250.0 + n as f32;
        Rgb([v.min(255.0) as u8, (v * 0.7) as u8, (v * 0.4) as u8])
    })
}

/// Median and minimum wall time of `runs` calls (after one warm-up call: page faults, rayon's
/// thread pool). The minimum is the better estimate on a machine shared with other work.
fn time(runs: usize, mut f: impl FnMut()) -> (Duration, Duration) {
    f();
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .collect();
    times.sort();
    (times[times.len() / 2], times[0])
}

fn main() {
    // `cargo bench` passes `--bench`; the first number, if any, is the run count.
    let runs = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(15);
    let size = 512;
    let (a, b) = (scene(size, 0.0, 1), scene(size, 1.5, 2));
    let ppd = compare::DEFAULT_PIXELS_PER_DEGREE;

    let ours = time(runs, || {
        std::hint::black_box(compare::flip(&a, &b, ppd).unwrap());
    });
    let full = time(runs, || {
        std::hint::black_box(
            compare::compare(&a, &b, &compare::CompareOptions::default()).unwrap(),
        );
    });
    let theirs = time(runs, || {
        // nv-flip consumes its inputs (scratch space), so building them is part of its cost.
        let r = nv_flip::FlipImageRgb8::with_data(size, size, a.as_raw());
        let t = nv_flip::FlipImageRgb8::with_data(size, size, b.as_raw());
        std::hint::black_box(nv_flip::flip(r, t, ppd).to_vec());
    });

    let ours_map = compare::flip(&a, &b, ppd).unwrap();
    let r = nv_flip::FlipImageRgb8::with_data(size, size, a.as_raw());
    let t = nv_flip::FlipImageRgb8::with_data(size, size, b.as_raw());
    let theirs_map = nv_flip::flip(r, t, ppd).to_vec();
    let mean = |v: &[f32]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;

    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    println!(
        "{size}x{size}, {runs} runs each, {} rayon threads; median (min) wall time",
        rayon::current_num_threads()
    );
    let row = |name: &str, (med, min): (Duration, Duration)| {
        println!("  {name:<20} {:8.2} ms ({:.2} ms)", ms(med), ms(min));
    };
    row("shadecheck flip", ours);
    row("shadecheck compare", full);
    row("nv-flip", theirs);
    println!(
        "  speed-up             {:8.1}x ({:.1}x)",
        ms(theirs.0) / ms(ours.0),
        ms(theirs.1) / ms(ours.1)
    );
    println!(
        "  mean FLIP: ours {:.6}, nv-flip {:.6}",
        mean(ours_map.as_raw()),
        mean(&theirs_map)
    );
}
