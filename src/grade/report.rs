//! The HTML report: one self-contained file (images inline as base64 PNG data URIs, no external
//! resources), for course staff to open in any browser or attach to a mail; or, for a class too
//! large for one file (about 0.45 MB per submission inline), a folder: `index.html` beside an
//! `img/` folder of PNG files it links ([`Images::Folder`]). Images are at most [`EMBED_WIDTH`]
//! pixels wide either way (the full-size ones stay in the output folder).
//!
//! In: the job and the results, each with the output folder holding its images. Out: the HTML
//! text: a summary table (status, score, first problem, linked to each submission), then per
//! submission its terms, diagnostics and lint findings (as `check` prints them) and per scene
//! the reference, the submission and FLIP's difference heat map side by side with the numbers.
//! An image that cannot be read is reported in place (a missing image is a bug, not a reason to
//! lose the report). When loaded, the page records on `<body>` how many images it has and how
//! many failed to decode (`data-images`, `data-images-broken`), for tests in a headless browser.

use std::fmt::Write as _;

use base64::Engine as _;

use super::{Job, OutDir, Status, SubmissionResult, Summary, Verdict};

pub(crate) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// An `id` attribute value for a submission name.
fn anchor(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    format!("s-{s}")
}

/// Largest width an image is embedded at (it is shown at 256 CSS pixels).
pub(crate) const EMBED_WIDTH: u32 = 256;

/// Shrinks an image by an integer factor to at most `max_width` ([`EMBED_WIDTH`] in the report) wide: renders by averaging,
/// heat maps (`keep_max`) by keeping each block's brightest pixel, so a one-pixel hot spot
/// survives (magma is monotonic in brightness).
pub(crate) fn shrink_to(img: image::RgbImage, max_width: u32, keep_max: bool) -> image::RgbImage {
    let f = img.width().div_ceil(max_width.max(1)).max(1);
    if f == 1 {
        return img;
    }
    let (w, h) = (img.width().div_ceil(f), img.height().div_ceil(f));
    image::RgbImage::from_fn(w, h, |x, y| {
        let (mut sum, mut n, mut best, mut best_l) = ([0u32; 3], 0u32, [0u8; 3], -1i32);
        for yy in y * f..((y + 1) * f).min(img.height()) {
            for xx in x * f..((x + 1) * f).min(img.width()) {
                let p = img.get_pixel(xx, yy).0;
                let l = 2 * i32::from(p[0]) + 7 * i32::from(p[1]) + i32::from(p[2]);
                if l > best_l {
                    (best, best_l) = (p, l);
                }
                for c in 0..3 {
                    sum[c] += u32::from(p[c]);
                }
                n += 1;
            }
        }
        image::Rgb(if keep_max {
            best
        } else {
            sum.map(|s| ((s + n / 2) / n.max(1)) as u8)
        })
    })
}

/// Where the report's images go.
pub enum Images<'a> {
    /// Inline, as data URIs: one self-contained file.
    Embed,
    /// PNG files under `<dir>/img/`, linked from `<dir>/index.html`; each source image once.
    Folder {
        dir: &'a std::path::Path,
        written: std::cell::RefCell<std::collections::HashMap<std::path::PathBuf, String>>,
    },
}

impl<'a> Images<'a> {
    pub fn folder(dir: &'a std::path::Path) -> Images<'a> {
        Images::Folder {
            dir,
            written: Default::default(),
        }
    }
}

/// The PNG at `source` shrunk to at most `max_width` wide (see [`shrink_to`]), encoded as PNG.
pub(crate) fn shrunk_png(
    source: &std::path::Path,
    max_width: u32,
    keep_max: bool,
) -> Result<Vec<u8>, String> {
    let i = image::open(source).map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    image::DynamicImage::ImageRgb8(shrink_to(i.into_rgb8(), max_width, keep_max))
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// `data:image/png;base64,...` of PNG bytes.
pub(crate) fn data_uri(png: &[u8]) -> String {
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    )
}

fn img(images: &Images, root: &OutDir, rel: &str, alt: &str, keep_max: bool) -> String {
    let source = root.root.join(rel);
    if let Images::Folder { written, .. } = images {
        if let Some(name) = written.borrow().get(&source) {
            return format!("<img src=\"{}\" alt=\"{}\">", esc(name), esc(alt));
        }
    }
    let png = shrunk_png(&source, EMBED_WIDTH, keep_max);
    let png = match (png, images) {
        (Ok(bytes), Images::Folder { dir, written }) => {
            // Numbered names: submission folders may hold any characters.
            let name = format!("img/{:05}.png", written.borrow().len());
            let path = dir.join(&name);
            match super::write_atomic(&path, &bytes) {
                Ok(()) => {
                    written.borrow_mut().insert(source, name.clone());
                    return format!("<img src=\"{}\" alt=\"{}\">", esc(&name), esc(alt));
                }
                Err(e) => Err(e.to_string()),
            }
        }
        (png, _) => png,
    };
    match png {
        Ok(bytes) => format!("<img src=\"{}\" alt=\"{}\">", data_uri(&bytes), esc(alt)),
        Err(e) => format!(
            "<div class=\"missing\">{} missing: {}</div>",
            esc(alt),
            esc(&e)
        ),
    }
}

const STYLE: &str = r#"
body { font-family: system-ui, sans-serif; margin: 24px; color: #1d1d1f; background: #fafafa; }
h1 { font-size: 24px; } h2 { font-size: 20px; margin-top: 0; }
table.summary { border-collapse: collapse; margin-bottom: 24px; }
table.summary td, table.summary th { border-bottom: 1px solid #ddd; padding: 4px 10px; text-align: left; }
.badge { display: inline-block; padding: 1px 8px; border-radius: 9px; color: white; font-weight: 600; font-size: 13px; }
.pass { background: #2e7d32; } .fail { background: #c62828; } .error { background: #6a1b9a; }
.timeout { background: #ef6c00; } .crash { background: #37474f; }
section.sub { background: white; border: 1px solid #ddd; border-radius: 8px; padding: 16px; margin-bottom: 24px; }
.scenes { display: flex; flex-direction: column; gap: 14px; }
.scene { border-top: 1px solid #eee; padding-top: 8px; }
.scene.failed h3 { color: #c62828; }
.scene h3 { font-size: 15px; margin: 0 0 4px 0; }
.row { display: flex; gap: 8px; }
figure { margin: 0; } figcaption { font-size: 12px; color: #555; text-align: center; }
figure img { width: 256px; height: auto; image-rendering: pixelated; border: 1px solid #ccc; display: block; }
pre { background: #f4f4f4; padding: 8px; overflow-x: auto; font-size: 12px; }
ul.terms { margin: 4px 0; } .ok { color: #2e7d32; } .wrong { color: #c62828; } .untested { color: #777; }
.missing { width: 256px; height: 80px; border: 1px dashed #c62828; color: #c62828; font-size: 12px; }
.nodiff { width: 256px; height: 80px; border: 1px dashed #9e9e9e; color: #616161; font-size: 12px; }
.metrics { font-size: 13px; color: #333; margin-bottom: 4px; }
"#;

const SCRIPT: &str = r#"
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var broken = imgs.filter(function (i) { return !i.complete || i.naturalWidth === 0; }).length;
  document.body.setAttribute('data-images', String(imgs.length));
  document.body.setAttribute('data-images-broken', String(broken));
});
"#;

fn badge(s: Status) -> String {
    format!("<span class=\"badge {0}\">{0}</span>", s.word())
}

/// The report for `results` (each with the folder its images are in).
pub fn html(
    job: &Job,
    summary: &Summary,
    results: &[(OutDir, SubmissionResult)],
    images: &Images,
) -> String {
    let mut h = String::new();
    let t = &job.config.thresholds;
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>shadecheck grade report</title><style>{STYLE}</style></head><body>\n\
         <h1>Grade report: {} submission(s) against <code>{}</code></h1>\n\
         <p>{} pass, {} fail, {} error, {} timeout, {} crash; mean score {:.2}. A scene passes at \
         mean FLIP &le; {} and {} FLIP &le; {} over the object, with no NaN or Inf pixel. \
         Scenes: {}.</p>\n",
        summary.submissions,
        esc(&summary.reference),
        summary.pass,
        summary.fail,
        summary.error,
        summary.timeout,
        summary.crash,
        summary.mean_score,
        t.mean_flip,
        t.percentile.word(),
        t.percentile_flip,
        esc(&summary.scenes.join(", "))
    );
    for s in &summary.skipped_scenes {
        let _ = writeln!(
            h,
            "<p>Skipped scene {}: {}.</p>",
            esc(&s.scene),
            esc(&s.reason)
        );
    }
    h.push_str("<table class=\"summary\"><tr><th>submission</th><th>status</th><th>score</th><th>scenes passed</th><th>first problem</th></tr>\n");
    for (_, r) in results {
        let passed = r.scenes.iter().filter(|s| s.passed).count();
        let _ = writeln!(
            h,
            "<tr><td><a href=\"#{}\">{}</a></td><td>{}</td><td>{:.2}</td><td>{}/{}</td><td>{}</td></tr>",
            anchor(&r.name),
            esc(&r.name),
            badge(r.status),
            r.score,
            passed,
            job.scenes.len(),
            esc(&r.message)
        );
    }
    h.push_str("</table>\n");

    for (out, r) in results {
        let _ = writeln!(
            h,
            "<section class=\"sub\" id=\"{}\"><h2>{} {} score {:.2}</h2>",
            anchor(&r.name),
            esc(&r.name),
            badge(r.status),
            r.score
        );
        if !r.message.is_empty() {
            let _ = writeln!(h, "<p>{}</p>", esc(&r.message));
        }
        if !r.terms.is_empty() {
            h.push_str("<ul class=\"terms\">");
            for term in &r.terms {
                let (class, mark) = match term.verdict {
                    Verdict::Ok => ("ok", "&#10003;"),
                    Verdict::Wrong => ("wrong", "&#10007;"),
                    Verdict::Untested => ("untested", "&ndash;"),
                };
                let _ = write!(
                    h,
                    "<li class=\"{class}\">{mark} <b>{}</b>: {}</li>",
                    term.term.word(),
                    esc(&term.message)
                );
            }
            h.push_str("</ul>\n");
        }
        if !r.diagnostics_text.trim().is_empty() {
            let _ = writeln!(
                h,
                "<h3>Diagnostics</h3><pre>{}</pre>",
                esc(&r.diagnostics_text)
            );
        }
        if !r.lint_text.trim().is_empty() {
            let penalty = if r.penalty > 0.0 {
                format!(" (penalty {:.0} %)", r.penalty * 100.0)
            } else {
                String::new()
            };
            let _ = writeln!(
                h,
                "<h3>Lint findings{penalty}</h3><pre>{}</pre>",
                esc(&r.lint_text)
            );
        }
        if !r.scenes.is_empty() {
            h.push_str("<div class=\"scenes\">\n");
        }
        for s in &r.scenes {
            let nan = if s.nan_pixels + s.inf_pixels > 0 {
                format!(", {} NaN, {} Inf pixels", s.nan_pixels, s.inf_pixels)
            } else {
                String::new()
            };
            let _ = writeln!(
                h,
                "<div class=\"scene{}\"><h3>{} &mdash; {}</h3>\
                 <div class=\"metrics\">mean FLIP {:.4}, {} {:.4}, max {:.4}, coverage mismatch {} px{}</div>\
                 <div class=\"row\"><figure>{}<figcaption>reference</figcaption></figure>\
                 <figure>{}<figcaption>submission</figcaption></figure>\
                 <figure>{}<figcaption>FLIP difference</figcaption></figure></div></div>",
                if s.passed { "" } else { " failed" },
                esc(&s.scene),
                if s.passed { "passed" } else { "failed" },
                s.flip_mean,
                t.percentile.word(),
                t.percentile.of(s),
                s.flip_max,
                s.coverage_mismatch,
                nan,
                img(images, out, &format!("reference/{}.png", s.scene), "reference", false),
                img(images, out, &s.image, "submission", false),
                match &s.diff {
                    Some(diff) => img(images, out, diff, "FLIP difference", true),
                    None => "<div class=\"nodiff\">passed: no heat map written</div>".into(),
                },
            );
        }
        if !r.scenes.is_empty() {
            h.push_str("</div>\n");
        }
        h.push_str("</section>\n");
    }
    let _ = write!(h, "<script>{SCRIPT}</script>\n</body></html>\n");
    h
}
