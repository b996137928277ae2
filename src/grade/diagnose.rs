//! The per-term diagnosis: which term of the lecture's formula is wrong, read from the scenes that
//! isolate one term (see [`crate::grade::scenes`]).
//!
//! In: per term scene, the reference's and the submission's 8-bit images, the pixels compared
//! (the object in either image), whether the scene passed and had NaN pixels, and the scene.
//! Out: one [`TermResult`] per [`Term`]: `ok`, `wrong` with a sentence naming the mistake, or
//! `untested` when the set has no scene for it (or it does not apply to the reference).
//!
//! Rules, per term, once its scene failed (a passing scene is `ok`; NaN pixels are reported as
//! such): ambient: the flat colour is compared with `Kd·Ia`, `Ia`, `Ka` and black (each a
//! classic mistake); diffuse: no light at all, the light's centroid moved (a space mistake), or
//! the brightness off; specular: no highlight, a highlight moved by more than half its spread
//! or 3 px ("in the wrong place"), too large or small (exponent, or Blinn-Phong's half vector),
//! too bright or dark; attenuation: the near/far brightness ratio against the reference's, as a
//! power of it (0: "no attenuation", 1/2: "1/d instead of 1/d²"); spot: light outside the
//! reference's cone, a narrower cone, a missing spot light. The limits are a few percent: this
//! only names the mistake of a scene that already failed (by FLIP), it never fails one.

use std::collections::BTreeMap;

use image::RgbImage;

use super::{Role, Term, TermResult, Verdict};
use crate::scene::Scene;

/// One rendered term scene.
pub(crate) struct Shot<'a> {
    pub scene_name: &'a str,
    pub scene: &'a Scene,
    pub reference: &'a RgbImage,
    pub submission: &'a RgbImage,
    /// Pixels compared (row-major, the object in either image).
    pub mask: &'a [bool],
    /// The reference's coverage.
    pub reference_mask: &'a [bool],
    pub passed: bool,
    pub flip_mean: f64,
    pub nan: bool,
}

/// Statistics of one image over a mask, values in [0, 1].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stats {
    pub pixels: usize,
    pub mean: [f64; 3],
    /// Mean luminance (Rec. 709 weights).
    pub luminance: f64,
    /// Sum of luminance.
    pub energy: f64,
    /// Luminance-weighted centroid, pixels.
    pub centroid: (f64, f64),
    /// Luminance-weighted RMS distance from the centroid, pixels.
    pub spread: f64,
    /// Pixels brighter than 10/255 in luminance.
    pub lit: usize,
}

fn lum(p: &[u8; 3]) -> f64 {
    (0.2126 * f64::from(p[0]) + 0.7152 * f64::from(p[1]) + 0.0722 * f64::from(p[2])) / 255.0
}

pub fn stats(img: &RgbImage, mask: &[bool]) -> Stats {
    let w = img.width() as usize;
    let mut s = Stats::default();
    let (mut sx, mut sy, mut sxx) = (0.0, 0.0, 0.0);
    for (i, p) in img.pixels().enumerate() {
        if !mask.get(i).copied().unwrap_or(false) {
            continue;
        }
        let l = lum(&p.0);
        let (x, y) = ((i % w) as f64, (i / w) as f64);
        s.pixels += 1;
        for c in 0..3 {
            s.mean[c] += f64::from(p.0[c]) / 255.0;
        }
        s.energy += l;
        sx += l * x;
        sy += l * y;
        sxx += l * (x * x + y * y);
        if l > 10.0 / 255.0 {
            s.lit += 1;
        }
    }
    if s.pixels > 0 {
        let n = s.pixels as f64;
        s.mean = s.mean.map(|m| m / n);
        s.luminance = s.energy / n;
    }
    if s.energy > 0.0 {
        let (cx, cy) = (sx / s.energy, sy / s.energy);
        s.centroid = (cx, cy);
        s.spread = (sxx / s.energy - cx * cx - cy * cy).max(0.0).sqrt();
    }
    s
}

fn rgb255(c: [f64; 3]) -> String {
    format!(
        "({:.0}, {:.0}, {:.0})",
        c[0] * 255.0,
        c[1] * 255.0,
        c[2] * 255.0
    )
}

/// `bright` above `hi`, `dark` below `lo`: a brightness ratio against the reference that is off.
fn off_ratio(ratio: f64, lo: f64, hi: f64) -> Option<&'static str> {
    if ratio > hi {
        Some("bright")
    } else if ratio < lo {
        Some("dark")
    } else {
        None
    }
}

fn wrong(term: Term, message: impl Into<String>, scenes: &[&str]) -> TermResult {
    TermResult {
        term,
        verdict: Verdict::Wrong,
        message: message.into(),
        scenes: scenes.iter().map(|s| s.to_string()).collect(),
    }
}

fn ok(term: Term, message: impl Into<String>, scenes: &[&str]) -> TermResult {
    TermResult {
        term,
        verdict: Verdict::Ok,
        message: message.into(),
        scenes: scenes.iter().map(|s| s.to_string()).collect(),
    }
}

fn nan_message(term: Term, shot: &Shot) -> TermResult {
    wrong(
        term,
        format!(
            "{} term: NaN or Inf pixels (see the nan-pixels diagnostic)",
            term.word()
        ),
        &[shot.scene_name],
    )
}

fn ambient(shot: &Shot) -> TermResult {
    let t = Term::Ambient;
    if shot.passed {
        return ok(t, "ambient term matches the reference", &[shot.scene_name]);
    }
    if shot.nan {
        return nan_message(t, shot);
    }
    let s = stats(shot.submission, shot.reference_mask);
    let r = stats(shot.reference, shot.reference_mask);
    let m = &shot.scene.material;
    let ia = shot.scene.ambient.as_dvec3();
    let clamp = |v: glam::DVec3| v.clamp(glam::DVec3::ZERO, glam::DVec3::ONE).to_array();
    let candidates = [
        (
            "ambient term uses Kd instead of Ka",
            clamp(m.kd.as_dvec3() * ia),
        ),
        ("ambient term ignores Ka (Ia alone)", clamp(ia)),
        (
            "ambient term ignores the ambient light (Ka alone)",
            clamp(m.ka.as_dvec3()),
        ),
        ("no ambient term", [0.0; 3]),
    ];
    let dist = |a: [f64; 3], b: [f64; 3]| (0..3).map(|c| (a[c] - b[c]).abs()).fold(0.0, f64::max);
    let best = candidates
        .iter()
        .min_by(|a, b| dist(s.mean, a.1).total_cmp(&dist(s.mean, b.1)));
    match best {
        Some((words, c)) if dist(s.mean, *c) <= 4.0 / 255.0 => {
            wrong(t, *words, &[shot.scene_name])
        }
        _ => wrong(
            t,
            format!(
                "ambient term is wrong: with every light off the object is {} where the reference is {} (Ka·Ia)",
                rgb255(s.mean),
                rgb255(r.mean)
            ),
            &[shot.scene_name],
        ),
    }
}

/// The centre of the pixels a mask covers (row-major, `width` pixels a row).
fn mask_centre(mask: &[bool], width: u32) -> (f64, f64) {
    let w = width.max(1) as usize;
    let (mut x, mut y, mut n) = (0.0, 0.0, 0usize);
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        x += (i % w) as f64;
        y += (i / w) as f64;
        n += 1;
    }
    if n == 0 {
        return (0.0, 0.0);
    }
    (x / n as f64, y / n as f64)
}

fn diffuse(shot: &Shot) -> TermResult {
    let t = Term::Diffuse;
    if shot.passed {
        return ok(t, "diffuse term matches the reference", &[shot.scene_name]);
    }
    if shot.nan {
        return nan_message(t, shot);
    }
    let s = stats(shot.submission, shot.mask);
    let r = stats(shot.reference, shot.mask);
    let names = [shot.scene_name];
    if r.energy > 0.0 && s.energy < 0.05 * r.energy {
        return wrong(
            t,
            "no diffuse term (the object is black under a single light with Ks = 0)",
            &names,
        );
    }
    let radius = (r.pixels as f64 / std::f64::consts::PI).sqrt().max(1.0);
    let moved =
        ((s.centroid.0 - r.centroid.0).powi(2) + (s.centroid.1 - r.centroid.1).powi(2)).sqrt();
    // The light's centre on the other side of the object's: L with the wrong sign.
    let centre = mask_centre(shot.reference_mask, shot.reference.width());
    let (ro, so) = (
        (r.centroid.0 - centre.0, r.centroid.1 - centre.1),
        (s.centroid.0 - centre.0, s.centroid.1 - centre.1),
    );
    let (rl, sl) = (ro.0.hypot(ro.1), so.0.hypot(so.1));
    if rl > 0.1 * radius && sl > 0.1 * radius && ro.0 * so.0 + ro.1 * so.1 < -0.5 * rl * sl {
        return wrong(
            t,
            "diffuse light comes from the opposite side: the direction towards the light has the wrong sign (a directional light's L is -direction, a point light's lightPos - P)?",
            &names,
        );
    }
    // N·L falls off over the lit hemisphere; R·V (or N·H) turns twice as fast with the
    // normal, so its light is a lobe about half as wide.
    if s.spread < 0.8 * r.spread && s.lit < r.lit {
        return wrong(
            t,
            format!(
                "diffuse light is concentrated like a highlight ({:.2}x the reference's spread): a cosine of other vectors (R·V or N·H) used for N·L?",
                s.spread / r.spread.max(1e-9)
            ),
            &names,
        );
    }
    // 4 % of the radius: an 11 degree rotation of the light (world vs view space under the
    // lecture's camera) moves it 6 %, a too-bright or saturated image under 1 %.
    if moved > (0.04 * radius).max(2.0) {
        return wrong(
            t,
            format!("diffuse light comes from the wrong direction (its centre is {moved:.0} px off; a coordinate-space mistake?)"),
            &names,
        );
    }
    let ratio = s.energy / r.energy.max(1e-9);
    // The scene failed already: a few percent of brightness is the likely reason.
    if let Some(w) = off_ratio(ratio, 0.97, 1.03) {
        return wrong(
            t,
            format!("diffuse term is too {w} ({ratio:.2}x the reference)"),
            &names,
        );
    }
    wrong(
        t,
        format!(
            "diffuse term differs from the reference (mean FLIP {:.4})",
            shot.flip_mean
        ),
        &names,
    )
}

fn specular(shot: &Shot) -> TermResult {
    let t = Term::Specular;
    if shot.passed {
        return ok(
            t,
            "specular highlight matches the reference",
            &[shot.scene_name],
        );
    }
    if shot.nan {
        return nan_message(t, shot);
    }
    let s = stats(shot.submission, shot.mask);
    let r = stats(shot.reference, shot.mask);
    let names = [shot.scene_name];
    if r.energy > 0.0 && s.energy < 0.05 * r.energy {
        return wrong(t, "no specular highlight", &names);
    }
    let moved =
        ((s.centroid.0 - r.centroid.0).powi(2) + (s.centroid.1 - r.centroid.1).powi(2)).sqrt();
    if moved > (0.5 * r.spread).max(3.0) {
        return wrong(
            t,
            format!("specular highlight in the wrong place ({moved:.0} px from the reference's; the view or reflection vector in the wrong space?)"),
            &names,
        );
    }
    let size = s.spread / r.spread.max(1e-9);
    // Ns 20 % low spreads the highlight by about 1.1x.
    if size > 1.06 {
        return wrong(
            t,
            format!("specular highlight too large ({size:.2}x the reference's; a smaller exponent, or Blinn-Phong's half vector instead of Phong's reflection?)"),
            &names,
        );
    }
    if size < 0.94 {
        return wrong(
            t,
            format!(
                "specular highlight too small ({size:.2}x the reference's; a larger exponent?)"
            ),
            &names,
        );
    }
    let ratio = s.energy / r.energy.max(1e-9);
    if let Some(w) = off_ratio(ratio, 0.95, 1.05) {
        return wrong(
            t,
            format!("specular highlight too {w} ({ratio:.2}x the reference)"),
            &names,
        );
    }
    wrong(
        t,
        format!(
            "specular term differs from the reference (mean FLIP {:.4})",
            shot.flip_mean
        ),
        &names,
    )
}

fn attenuation(near: &Shot, far: &Shot) -> TermResult {
    let t = Term::Attenuation;
    let names = [near.scene_name, far.scene_name];
    if near.passed && far.passed {
        return ok(
            t,
            "the point light falls off as the reference's (1/d²)",
            &names,
        );
    }
    if near.nan || far.nan {
        return wrong(
            t,
            "attenuation: NaN or Inf pixels (see the nan-pixels diagnostic)",
            &names,
        );
    }
    let l = |img: &RgbImage, mask: &[bool]| stats(img, mask).luminance;
    let (sn, sf) = (
        l(near.submission, near.reference_mask),
        l(far.submission, far.reference_mask),
    );
    let (rn, rf) = (
        l(near.reference, near.reference_mask),
        l(far.reference, far.reference_mask),
    );
    if sn < 1.0 / 255.0 && sf < 1.0 / 255.0 {
        return wrong(t, "no light from the point light at all", &names);
    }
    if rn <= rf || rf <= 0.0 || sf <= 0.0 {
        return wrong(t, "attenuation differs from the reference", &names);
    }
    let (r_ref, r_sub) = (rn / rf, sn / sf);
    // The submission's near/far ratio as a power of the reference's: 1 is 1/d², 0 no falloff.
    let k = r_sub.max(1e-9).ln() / r_ref.ln();
    let msg =
        |what: &str| format!("{what} (near/far brightness {r_sub:.2}x, the reference {r_ref:.2}x)");
    if k < 0.25 {
        wrong(
            t,
            msg("no attenuation: the point light is as bright far away as near"),
            &names,
        )
    } else if k < 0.75 {
        wrong(
            t,
            msg("attenuation too weak (1/d instead of 1/d²?)"),
            &names,
        )
    } else if k > 1.4 {
        wrong(t, msg("attenuation too strong"), &names)
    } else {
        ok(t, msg("the point light falls off as the reference's; the images differ for another reason"), &names)
    }
}

fn spot(shot: &Shot) -> TermResult {
    let t = Term::Spot;
    if shot.passed {
        return ok(t, "spot cone matches the reference", &[shot.scene_name]);
    }
    if shot.nan {
        return nan_message(t, shot);
    }
    let names = [shot.scene_name];
    // The reference's cone: its lit pixels, clearly above the ambient floor.
    let floor = stats(shot.reference, shot.reference_mask);
    let base = shot.scene.ambient.as_dvec3() * shot.scene.material.ka.as_dvec3();
    let base_l = (0.2126 * base.x + 0.7152 * base.y + 0.0722 * base.z).min(floor.luminance);
    let inside: Vec<bool> = shot
        .reference
        .pixels()
        .zip(shot.reference_mask)
        .map(|(p, m)| *m && lum(&p.0) > base_l + 6.0 / 255.0)
        .collect();
    let outside: Vec<bool> = inside
        .iter()
        .zip(shot.reference_mask)
        .map(|(i, m)| *m && !*i)
        .collect();
    let s_in = stats(shot.submission, &inside);
    let r_in = stats(shot.reference, &inside);
    let s_out = stats(shot.submission, &outside);
    let r_out = stats(shot.reference, &outside);
    if r_in.energy > 0.0 && s_in.energy < 0.05 * r_in.energy {
        return wrong(t, "no light from the spot light", &names);
    }
    if s_out.pixels > 0 && s_out.luminance > r_out.luminance + 8.0 / 255.0 {
        return wrong(
            t,
            "light outside the spot cone (no cone, or its angles in radians / cosines mixed up?)",
            &names,
        );
    }
    let (s_all, r_all) = (
        stats(shot.submission, shot.reference_mask),
        stats(shot.reference, shot.reference_mask),
    );
    let area = s_all.lit as f64 / r_all.lit.max(1) as f64;
    if area < 0.87 {
        return wrong(
            t,
            format!("spot cone too narrow ({area:.2}x the reference's lit area)"),
            &names,
        );
    }
    let ratio = s_in.energy / r_in.energy.max(1e-9);
    if let Some(w) = off_ratio(ratio, 0.83, 1.2) {
        return wrong(
            t,
            format!("spot light too {w} inside the cone ({ratio:.2}x)"),
            &names,
        );
    }
    wrong(
        t,
        format!(
            "spot falloff differs from the reference (mean FLIP {:.4})",
            shot.flip_mean
        ),
        &names,
    )
}

/// The diagnosis from the term scenes that were rendered; `untested` names why a term was not
/// (from `why_untested`, else "no scene isolates it").
pub(crate) fn diagnose(
    shots: &BTreeMap<Role, Shot>,
    why_untested: &BTreeMap<Term, String>,
) -> Vec<TermResult> {
    Term::ALL
        .iter()
        .map(|&term| {
            let found = match term {
                Term::Ambient => shots.get(&Role::Ambient).map(ambient),
                Term::Diffuse => shots.get(&Role::Diffuse).map(diffuse),
                Term::Specular => shots.get(&Role::Specular).map(specular),
                Term::Attenuation => match (
                    shots.get(&Role::AttenuationNear),
                    shots.get(&Role::AttenuationFar),
                ) {
                    (Some(n), Some(f)) => Some(attenuation(n, f)),
                    _ => None,
                },
                Term::Spot => shots.get(&Role::Spot).map(spot),
            };
            found.unwrap_or_else(|| TermResult {
                term,
                verdict: Verdict::Untested,
                message: why_untested
                    .get(&term)
                    .cloned()
                    .unwrap_or_else(|| format!("no term-{} scene in the set", term.word())),
                scenes: Vec::new(),
            })
        })
        .collect()
}
