//! Showing inspected values: a rendered value as an image with its range ([`visualize`]), and a
//! pixel's values of the shader's named quantities beside the f64 reference's ([`pixel_report`]).
//!
//! In: an inspected program's `Rgba32Float` frame (the value's own floats), or a validated
//! program, a scene and a pixel. Out: an image and ranges; a [`PixelReport`].
//!
//! Rules: scalars are grey over their range (min to max over the object); vectors are RGB, shown
//! as `0.5 + 0.5 v` when a component is negative (directions) and as is otherwise (colours).
//! The shader's quantities are found by name (`N`/`normal`, `L`/`lightDir`, `V`/`viewDir`,
//! `H`/`halfway`, `R`, `NdotL`, `ambient`, `diffuse`, `specular`, `color`, and the returns of
//! helpers named `Diffuse`/`Specular`), each rendered by [`super::rewrite`] and read at the pixel.
//! Each is paired with the reference quantity of the same kind nearest to it (any light, world or
//! view space) and the difference; the space and light that matched are named.

use glam::DVec3;
use serde::Serialize;

use super::{rewrite, sites, InspectError, Site};
use crate::diagnostics::SourceDb;
use crate::front::Program;
use crate::reference::{self, Model};
use crate::render::{self, Frame, Renderer};
use crate::roles::Profile;
use crate::scene::Scene;

/// An inspected value drawn for people.
#[derive(Debug, Clone)]
pub struct ValueImage {
    pub image: image::RgbaImage,
    /// Per component, over the covered pixels (NaN and Inf skipped).
    pub min: Vec<f32>,
    pub max: Vec<f32>,
    /// How values map to colours, in words.
    pub mapping: String,
}

/// Dark grey behind an inspected value, so it is not read as part of it.
pub const BACKGROUND: [u8; 3] = [24, 24, 24];

pub fn visualize(frame: &Frame, components: u8, background: [u8; 3]) -> ValueImage {
    let n = components.clamp(1, 4) as usize;
    let covered = frame.coverage_mask();
    let mut min = vec![f32::INFINITY; n];
    let mut max = vec![f32::NEG_INFINITY; n];
    for (px, c) in frame.rgba.iter().zip(&covered) {
        if !*c {
            continue;
        }
        for i in 0..n {
            if px[i].is_finite() {
                min[i] = min[i].min(px[i]);
                max[i] = max[i].max(px[i]);
            }
        }
    }
    for i in 0..n {
        if min[i] > max[i] {
            (min[i], max[i]) = (0.0, 0.0);
        }
    }
    let signed = min.iter().any(|v| *v < 0.0);
    let mapping = if n == 1 {
        format!("grey: black = {:.4}, white = {:.4}", min[0], max[0])
    } else if signed {
        "RGB = 0.5 + 0.5 * value (a direction: -1 is 0, +1 is 1)".to_string()
    } else {
        "RGB = value (clamped to 0..1)".to_string()
    };
    let to8 = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    let mut image = image::RgbaImage::new(frame.width, frame.height);
    for (i, (px, c)) in frame.rgba.iter().zip(&covered).enumerate() {
        let out = if !*c {
            [background[0], background[1], background[2], 255]
        } else if px[..n].iter().any(|v| !v.is_finite()) {
            [255, 0, 255, 255] // NaN / Inf in magenta
        } else if n == 1 {
            let span = max[0] - min[0];
            let g = if span > 0.0 {
                (px[0] - min[0]) / span
            } else {
                0.5
            };
            let g = to8(g);
            [g, g, g, 255]
        } else {
            let ch = |k: usize| {
                if k >= n.min(3) {
                    0
                } else if signed {
                    to8(0.5 + 0.5 * px[k])
                } else {
                    to8(px[k])
                }
            };
            [ch(0), ch(1), ch(2), 255]
        };
        let (x, y) = (i as u32 % frame.width, i as u32 / frame.width);
        image.put_pixel(x, y, image::Rgba(out));
    }
    ValueImage {
        image,
        min,
        max,
        mapping,
    }
}

/// The first `components` channels at a pixel, if it is on the object.
pub(crate) fn value_at(frame: &Frame, x: u32, y: u32, components: u8) -> Option<Vec<f32>> {
    if x >= frame.width || y >= frame.height {
        return None;
    }
    let i = (y * frame.width + x) as usize;
    if !frame.coverage_mask()[i] {
        return None;
    }
    Some(frame.rgba[i][..components.clamp(1, 4) as usize].to_vec())
}

/// What kind of quantity a shader name stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Class {
    Normal,
    ToLight,
    ToViewer,
    Half,
    Reflect,
    NDotL,
    Ambient,
    Diffuse,
    Specular,
    Color,
}

impl Class {
    pub fn label(self) -> &'static str {
        match self {
            Class::Normal => "N",
            Class::ToLight => "L",
            Class::ToViewer => "V",
            Class::Half => "H",
            Class::Reflect => "R",
            Class::NDotL => "N·L",
            Class::Ambient => "ambient",
            Class::Diffuse => "diffuse",
            Class::Specular => "specular",
            Class::Color => "colour",
        }
    }

    /// The class of a name, as course code spells it: `N`, `normal`, `lightDir`, `vsNormal`,
    /// `iNormalView`, `halfway`, `NdotL`, `diffuseColor`...
    fn of_name(name: &str) -> Option<Class> {
        let n: String = name
            .chars()
            .filter(|c| c.is_alphanumeric())
            .collect::<String>()
            .to_ascii_lowercase();
        let exact = |n: &str| -> Option<Class> {
            Some(match n {
                "n" | "nn" | "normal" | "norm" | "unitnormal" => Class::Normal,
                "l" | "ldir" | "lightdir" | "lightdirection" | "tolightdir" => Class::ToLight,
                "v" | "e" | "eye" | "viewdir" | "viewdirection" | "toeye" | "toviewer"
                | "eyedir" => Class::ToViewer,
                "h" | "half" | "halfway" | "halfvector" | "halfdir" => Class::Half,
                "r" | "refl" | "reflection" | "reflectdir" => Class::Reflect,
                "ndotl" | "nl" | "ndl" | "lambert" | "cosine" => Class::NDotL,
                "color" | "colour" | "fragcolor" | "result" | "outcolor" => Class::Color,
                _ => return None,
            })
        };
        // Stage and space prefixes and suffixes students add: vsNormal, iNormalView, normalWS.
        const PRE: &[&str] = &[
            "vs", "fs", "ws", "es", "in", "out", "i", "o", "v", "f", "frag", "vert", "world",
            "view", "eye", "unit",
        ];
        const SUF: &[&str] = &["view", "world", "ws", "vs", "es", "eye", "n"];
        let mut forms = vec![n.clone()];
        for p in PRE {
            if let Some(r) = n.strip_prefix(p) {
                forms.push(r.to_string());
            }
        }
        for f in forms.clone() {
            for x in SUF {
                if let Some(r) = f.strip_suffix(x) {
                    forms.push(r.to_string());
                }
            }
        }
        if let Some(c) = forms
            .iter()
            .filter(|f| !f.is_empty())
            .find_map(|f| exact(f))
        {
            return Some(c);
        }
        if n.contains("ambient") {
            Some(Class::Ambient)
        } else if n.contains("diffuse") {
            Some(Class::Diffuse)
        } else if n.contains("specular") || n == "spec" {
            Some(Class::Specular)
        } else {
            None
        }
    }

    /// The class of a site, from its variable's name or its helper function's.
    pub fn of(site: &Site) -> Option<Class> {
        match &site.name {
            Some(n) => Class::of_name(n),
            // A helper's return: `Diffuse(...)`, `Specular(...)`.
            None => Class::of_name(&site.function)
                .filter(|c| matches!(c, Class::Diffuse | Class::Specular)),
        }
    }
}

/// One of the shader's quantities at the pixel, with the nearest reference quantity.
#[derive(Debug, Clone, Serialize)]
pub struct ShaderValue {
    pub class: Class,
    pub site: Site,
    pub value: Vec<f32>,
    /// What it matched ("N, view space", "L of the point light, world space").
    pub reference_what: Option<String>,
    pub reference: Option<Vec<f64>>,
    /// Largest component difference.
    pub error: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct PixelReport {
    pub x: u32,
    pub y: u32,
    /// Whether the pixel is on the object.
    pub covered: bool,
    pub shader: Vec<ShaderValue>,
    pub reference: Option<reference::Terms>,
}

#[derive(Debug, thiserror::Error)]
pub enum PixelError {
    #[error(transparent)]
    Inspect(#[from] InspectError),
    #[error("render: {0}")]
    Render(String),
}

/// The shader's named quantities, each rendered over the whole frame by [`rewrite`]: what
/// [`report_at`] reads, reusable for every pixel of one scene.
pub(crate) struct Quantities {
    frames: Vec<(Class, Site, Frame)>,
}

/// Renders every named quantity of the fragment stage (the last assignment of each variable).
pub(crate) fn render_quantities(
    db: &SourceDb,
    program: &Program,
    scene: &Scene,
    profile: &Profile,
) -> Result<Quantities, PixelError> {
    let renderer = Renderer::shared().map_err(|e| PixelError::Render(e.to_string()))?;
    let mut chosen: Vec<(Class, Site)> = Vec::new();
    for s in sites(db, program) {
        if let Some(c) = Class::of(&s) {
            // A quantity the fragment stage recomputes replaces the vertex stage's.
            chosen.retain(|(k, t)| !(*k == c && (t.name == s.name || t.stage != s.stage)));
            chosen.push((c, s));
        }
    }
    chosen.truncate(12);
    let mut frames = Vec::new();
    for (class, site) in chosen {
        let inspected = rewrite(db, program, site.stage(), site.line)?;
        let bound = render::bind::bind_inferred(&inspected.program, scene, profile)
            .map_err(|d| PixelError::Render(render::bind::messages(&d)))?;
        let frame = renderer
            .render(&bound, scene)
            .map_err(|e| PixelError::Render(e.to_string()))?;
        frames.push((class, site, frame));
    }
    Ok(Quantities { frames })
}

/// The quantities at pixel `(x, y)` beside the f64 reference's.
pub(crate) fn report_at(
    q: &Quantities,
    scene: &Scene,
    model: Model,
    x: u32,
    y: u32,
) -> PixelReport {
    // The maps sampled at the pixel, as the reference image samples them.
    let terms = reference::terms_at_pixel(scene, model, x, y).ok().flatten();
    let mut shader = Vec::new();
    for (class, site, frame) in &q.frames {
        let Some(value) = value_at(frame, x, y, site.components) else {
            continue;
        };
        let (what, reference, error) = match &terms {
            Some(t) => nearest(*class, &value, t, scene),
            None => (None, None, None),
        };
        shader.push(ShaderValue {
            class: *class,
            site: site.clone(),
            value,
            reference_what: what,
            reference,
            error,
        });
    }
    PixelReport {
        x,
        y,
        covered: !shader.is_empty() || terms.is_some(),
        shader,
        reference: terms,
    }
}

/// The shader's named quantities at pixel `(x, y)` beside the f64 reference's.
pub fn pixel_report(
    db: &SourceDb,
    program: &Program,
    scene: &Scene,
    profile: &Profile,
    model: Model,
    x: u32,
    y: u32,
) -> Result<PixelReport, PixelError> {
    let q = render_quantities(db, program, scene, profile)?;
    Ok(report_at(&q, scene, model, x, y))
}

/// The reference quantity of `class` nearest to `value`.
fn nearest(
    class: Class,
    value: &[f32],
    t: &reference::Terms,
    scene: &Scene,
) -> (Option<String>, Option<Vec<f64>>, Option<f64>) {
    let view = scene.view_matrix_f64();
    let mut cands: Vec<(String, Vec<f64>)> = Vec::new();
    let mut dir = |name: String, v: DVec3| {
        cands.push((format!("{name}, world space"), v.to_array().to_vec()));
        cands.push((
            format!("{name}, view space"),
            view.transform_vector3(v).to_array().to_vec(),
        ));
    };
    match class {
        Class::Normal => dir("N".into(), t.n),
        Class::ToViewer => dir("V".into(), t.v),
        Class::ToLight | Class::Half | Class::Reflect => {
            for (kind, l) in &t.lights {
                let v = match class {
                    Class::ToLight => l.l,
                    Class::Half => l.h,
                    _ => l.r,
                };
                dir(format!("{} of the {kind} light", class.label()), v);
            }
        }
        Class::NDotL => {
            for (kind, l) in &t.lights {
                cands.push((format!("N·L of the {kind} light"), vec![l.n_dot_l]));
            }
        }
        Class::Ambient => cands.push(("ka·Ia".into(), t.ambient.to_array().to_vec())),
        Class::Diffuse | Class::Specular => {
            for (kind, l) in &t.lights {
                let v = if class == Class::Diffuse {
                    l.diffuse
                } else {
                    l.specular
                };
                cands.push((
                    format!("{} term of the {kind} light", class.label()),
                    v.to_array().to_vec(),
                ));
            }
        }
        Class::Color => cands.push(("the colour".into(), t.color.to_array().to_vec())),
    }
    let err = |r: &[f64]| -> f64 {
        if r.len() == 1 {
            // A scalar against a colour-like value: compare every component.
            value
                .iter()
                .map(|v| (f64::from(*v) - r[0]).abs())
                .fold(0.0, f64::max)
        } else {
            value
                .iter()
                .zip(r)
                .map(|(v, r)| (f64::from(*v) - r).abs())
                .fold(0.0, f64::max)
        }
    };
    cands
        .into_iter()
        .map(|(w, r)| {
            let e = err(&r);
            (w, r, e)
        })
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .map_or((None, None, None), |(w, r, e)| (Some(w), Some(r), Some(e)))
}
