//! Render probes: dynamic evidence for the lighting lints, by perturbing one scene quantity at a
//! time and comparing images (with each other, or with the exact f64 reference).
//!
//! In: a validated [`Program`], the binding [`Profile`], the static findings and the uniform
//! declarations the analysis saw. Out: the findings with [`Evidence::Probe`] added where a probe
//! confirms one, plus new findings a probe proves that the static analysis missed.
//!
//! Every probe scene is small (128 x 128, a 64 x 32 sphere) and lit by the lights the program
//! reads. The baseline camera sits at the origin looking down -z, so the view matrix is the
//! identity and world and view space coincide: a coordinate-space mistake is invisible there and
//! shows once the camera orbits the object. Rules:
//! - `missing-specular`: `Ks` set to 0 changes no pixel (max change < 1e-3) although `Ks` is bound.
//! - `missing-attenuation`: with that light alone, diffuse only, moving a point or spot light twice
//!   as far (along its axis for a spot) does not darken the object at all (mean brightness
//!   near/far under 1; without a falloff the farther light lights more of the sphere as
//!   brightly, about 0.76x, while 1/d² gives 4.4x and a weak `kc + kl d + kq d²` 1.07x).
//! - `mixed-spaces`: diffuse only, one light kind at a time: the program matches the f64 reference
//!   with the identity view (mean error <= 0.03) but not with an orbiting camera (over 0.03 and
//!   over 3x the baseline + 0.01): its diffuse changes with the view, so it is in the wrong space.
//! - `normal-matrix`: the same test with a 2.2 : 0.9 : 1.2 non-uniform scale instead of the orbit.
//! - `unclamped-diffuse`: in a diffuse-only probe (no ambient, no specular), a covered pixel below
//!   -1e-3 in the float target: light was subtracted where the surface faces away from it.
//! - `diffuse-cosine` (evidence for the static finding only): diffuse only, one light, the same
//!   surface points before and after the camera orbits are shaded differently (mean over 0.03
//!   and over 3x the exact reference's own change + 0.01): the diffuse term moves with the camera.
//! - `light-position-as-direction` (evidence for the static finding only): diffuse only, a point
//!   or spot light alone, the object moved by (0.6, -0.5, 0) with the light kept still: the
//!   shading pattern at the same object points (each render divided by its mean) changes by
//!   under a quarter of the reference's change (which is over 0.1).
//! - `light-direction-sign`: diffuse only, the directional light alone: the program is off the
//!   f64 reference (over 0.03) but matches the reference with the light reversed (within 0.03).
//! - NaN/Inf pixels in the baseline (or with `Ns = 0` for `pow-zero-exponent`) confirm the lint
//!   the NaN tracer names (`render::nan::likely_lint`).
//!
//! A probe whose baseline already disagrees with the reference (other conventions, other bugs)
//! claims nothing. A probe that contradicts a static finding adds evidence saying so.
//!
//! The probes are two tables, run in order: `SCENE_PROBES` on the probe scene with every light
//! the program reads (NaN, `Ns = 0`, `Ks -> 0`), then `LIGHT_PROBES` on each light alone,
//! diffuse only. Each entry names the codes it gives evidence for (a test holds each to a lint
//! rule) and its function; a new probe is a function and an entry.

use glam::Vec3;

use super::{Evidence, Finding, ProbeEvidence};
use crate::diagnostics::{Diagnostic, Span};
use crate::front::Program;
use crate::reference::{self, Model};
use crate::render::{self, Frame, Renderer};
use crate::roles::{Profile, Quantity, Roles};
use crate::scene::{DirectionalLight, Light, PointLight, Scene, SpotLight};

const SIZE: u32 = 128;
/// Mean absolute error (0..1, max over channels) under which a probe render matches the reference.
const MATCH: f64 = 0.03;
const CENTRE: Vec3 = Vec3::new(0.0, 0.0, -5.0);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Directional,
    Point,
    Spot,
}

impl Kind {
    fn word(self) -> &'static str {
        match self {
            Kind::Directional => "directional",
            Kind::Point => "point",
            Kind::Spot => "spot",
        }
    }
    fn light(self) -> Light {
        match self {
            Kind::Directional => Light::Directional(DirectionalLight {
                direction: Vec3::new(-0.5, -0.4, -1.0).normalize(),
                radiance: Vec3::splat(0.5),
            }),
            Kind::Point => Light::Point(PointLight {
                position: CENTRE + Vec3::new(1.2, 0.8, 1.4),
                intensity: Vec3::splat(2.0),
            }),
            Kind::Spot => Light::Spot(SpotLight {
                position: CENTRE + Vec3::new(0.0, 1.6, 1.6),
                direction: Vec3::new(0.0, -1.0, -1.0),
                intensity: Vec3::splat(3.0),
                total_width_deg: 40.0,
                falloff_start_deg: 25.0,
            }),
        }
    }
}

/// What one probe run measured, for the timing note and tests.
#[derive(Debug, Clone, Default)]
pub struct ProbeRun {
    pub renders: usize,
    /// Why probing stopped early (no device, the program does not bind), if it did.
    pub skipped: Option<String>,
}

fn base_scene(kinds: &[Kind]) -> Scene {
    let mut s = Scene::default();
    s.render.width = SIZE;
    s.render.height = SIZE;
    s.camera.position = Vec3::ZERO;
    s.camera.target = Vec3::new(0.0, 0.0, -1.0);
    s.camera.up = Vec3::Y;
    s.object.translate = CENTRE;
    s.object.rotate_deg = Vec3::ZERO;
    s.object.scale = Vec3::splat(1.5);
    s.set_sphere(64, 32);
    s.lights = kinds.iter().map(|k| k.light()).collect();
    s
}

/// Diffuse only: no ambient, no specular, one light.
fn diffuse_scene(kind: Kind) -> Scene {
    let mut s = base_scene(&[kind]);
    s.ambient = Vec3::ZERO;
    s.material.ks = Vec3::ZERO;
    s
}

fn orbit(mut s: Scene) -> Scene {
    s.camera.position = CENTRE + Vec3::new(3.8, 2.2, 2.6);
    s.camera.target = CENTRE;
    s
}

fn squash(mut s: Scene) -> Scene {
    s.object.scale = Vec3::new(2.2, 0.9, 1.2) * 0.8;
    s
}

/// Moves the light twice as far from the object (along its axis for a spot).
fn farther(mut s: Scene) -> Scene {
    for l in &mut s.lights {
        match l {
            Light::Point(p) => p.position = CENTRE + (p.position - CENTRE) * 2.0,
            Light::Spot(p) => p.position = CENTRE + (p.position - CENTRE) * 2.0,
            Light::Directional(_) => {}
        }
    }
    s
}

struct Prober<'a> {
    renderer: &'a Renderer,
    program: &'a Program,
    profile: &'a Profile,
    /// The roles render binds by (so textured and renamed programs are probed too).
    roles: &'a Roles,
    /// The built-in textures the binding gives (the reference samples them too).
    textures: Vec<crate::scene::texture::SceneTexture>,
    renders: usize,
}

impl<'a> Prober<'a> {
    fn bind(&self, scene: &Scene) -> Result<render::Bound<'a>, String> {
        render::bind_roles(self.program, scene, self.roles, self.profile)
            .map_err(|d| render::bind::messages(&d))
    }
    fn draw(&mut self, scene: &Scene) -> Result<Frame, String> {
        let bound = self.bind(scene)?;
        self.renders += 1;
        self.renderer
            .render(&bound, scene)
            .map_err(|e| e.to_string())
    }
}

/// Mean and max absolute difference (max over channels) over pixels both images cover; NaN
/// counts as an error of 1. Unclamped (the targets are `Rgba32Float`), so a term hidden under a
/// saturated pixel still counts.
fn diff(a: &Frame, b: &[[f64; 3]], covered_b: &[bool]) -> (f64, f64) {
    let ca = a.coverage_mask();
    let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
    for (i, px) in a.rgba.iter().enumerate() {
        if !(ca[i] && covered_b[i]) {
            continue;
        }
        let e = (0..3)
            .map(|c| (px[c] as f64 - b[i][c]).abs())
            .fold(0.0, |m: f64, v| if v.is_nan() { 1.0 } else { m.max(v) });
        sum += e;
        max = max.max(e);
        n += 1;
    }
    if n == 0 {
        (1.0, 1.0)
    } else {
        (sum / n as f64, max)
    }
}

fn frame_rgb(f: &Frame) -> (Vec<[f64; 3]>, Vec<bool>) {
    (
        f.rgba
            .iter()
            .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64])
            .collect(),
        f.coverage_mask(),
    )
}

/// Mean brightness (max channel, unclamped) over the covered pixels.
fn brightness(rgb: &[[f64; 3]], covered: &[bool]) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for (p, c) in rgb.iter().zip(covered) {
        if *c {
            let v = p.iter().fold(0.0f64, |m, v| m.max(*v));
            sum += if v.is_nan() { 0.0 } else { v };
            n += 1;
        }
    }
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

/// [`surface_change`] of two rendered frames, each covering what its depth buffer says.
fn frame_change(
    a: &Scene,
    fa: &Frame,
    b: &Scene,
    fb: &Frame,
    relative: bool,
) -> Result<f64, String> {
    let ((ra, ca), (rb, cb)) = (frame_rgb(fa), frame_rgb(fb));
    surface_change(
        Views {
            a,
            ra: &ra,
            ca: &ca,
            b,
            rb: &rb,
            cb: &cb,
        },
        relative,
    )
}

/// [`surface_change`] of two exact references (the tracer's hits say what each covers).
fn reference_change(
    a: &Scene,
    ra: &[[f64; 3]],
    b: &Scene,
    rb: &[[f64; 3]],
    relative: bool,
) -> Result<f64, String> {
    let (ca, cb) = (vec![true; ra.len()], vec![true; rb.len()]);
    surface_change(
        Views {
            a,
            ra,
            ca: &ca,
            b,
            rb,
            cb: &cb,
        },
        relative,
    )
}

/// Two renders of one object, with what each covers.
struct Views<'a> {
    a: &'a Scene,
    ra: &'a [[f64; 3]],
    ca: &'a [bool],
    b: &'a Scene,
    rb: &'a [[f64; 3]],
    cb: &'a [bool],
}

/// Mean difference (max over channels) of the shading at the same points of the object in two
/// renders (the object may have moved: points are matched in object space, by the scenes'
/// translations). `relative`: each render is first divided by its mean over the matched points,
/// so a change of overall brightness (a light farther away) does not count, only of pattern.
fn surface_change(v: Views<'_>, relative: bool) -> Result<f64, String> {
    let ha = reference::trace_all(v.a).map_err(|e| e.to_string())?;
    let hb = reference::trace_all(v.b).map_err(|e| e.to_string())?;
    let shift = (v.b.object.translate - v.a.object.translate).as_dvec3();
    let (w, h) = (v.b.render.width, v.b.render.height);
    let mut pairs = Vec::new();
    for (i, hit) in ha.iter().enumerate() {
        let Some(hit) = hit else { continue };
        if !v.ca[i] {
            continue;
        }
        let p = hit.position + shift;
        let (x, y) = reference::pixel_of(v.b, p);
        if x < 0.0 || y < 0.0 || x >= f64::from(w) || y >= f64::from(h) {
            continue;
        }
        let j = (y as u32 * w + x as u32) as usize;
        let same = hb[j].is_some_and(|o| (o.position - p).length() < 0.01);
        if same && v.cb[j] {
            pairs.push((i, j));
        }
    }
    if pairs.is_empty() {
        return Ok(0.0);
    }
    let mean = |r: &[[f64; 3]], pick: &dyn Fn(&(usize, usize)) -> usize| {
        let s: f64 = pairs
            .iter()
            .map(|p| r[pick(p)].iter().sum::<f64>() / 3.0)
            .sum();
        (s / pairs.len() as f64).max(1e-6)
    };
    let (sa, sb) = if relative {
        (1.0 / mean(v.ra, &|p| p.0), 1.0 / mean(v.rb, &|p| p.1))
    } else {
        (1.0, 1.0)
    };
    let sum: f64 = pairs
        .iter()
        .map(|&(i, j)| {
            let d = (0..3)
                .map(|c| (v.ra[i][c] * sa - v.rb[j][c] * sb).abs())
                .fold(0.0, f64::max);
            if d.is_finite() {
                d
            } else {
                1.0
            }
        })
        .sum();
    Ok(sum / pairs.len() as f64)
}

impl Prober<'_> {
    /// The exact reference of a probe scene, with the built-in textures the program's binding
    /// gets (so a textured program is compared with what it samples).
    fn truth(&self, scene: &Scene) -> Result<(Vec<[f64; 3]>, Vec<bool>), String> {
        let mut s = scene.clone();
        for t in &self.textures {
            if !s.textures.iter().any(|x| x.uniform == t.uniform) {
                s.textures.push(t.clone());
            }
        }
        // Diffuse only (ks = 0) is the same for Phong and Blinn-Phong.
        let r = reference::render_reference(&s, Model::Phong).map_err(|e| e.to_string())?;
        Ok((r.rgb, r.mask))
    }
}

/// What the probes saw, per lint code: confirmations (with the finding to add when the static
/// analysis has none) and contradictions. Merged once at the end, so a code one light's probe
/// confirms is not also marked "not confirmed" by another light's.
#[derive(Default)]
struct Outcomes {
    confirmed: Vec<(&'static str, ProbeEvidence, Diagnostic)>,
    contradicted: Vec<(&'static str, ProbeEvidence)>,
}

impl Outcomes {
    fn confirm(&mut self, code: &'static str, e: ProbeEvidence, fresh: Diagnostic) {
        self.confirmed.push((code, e, fresh));
    }
    fn contradict(&mut self, code: &'static str, mut e: ProbeEvidence) {
        e.summary = format!(
            "probe (not confirmed): {}",
            e.summary.trim_start_matches("probe: ")
        );
        self.contradicted.push((code, e));
    }
    fn merge(self, findings: &mut Vec<Finding>) {
        let mut confirmed_codes = Vec::new();
        for (code, e, fresh) in self.confirmed {
            confirmed_codes.push(code);
            match findings.iter_mut().find(|f| f.code() == code) {
                Some(f) => f.add_evidence(Evidence::Probe(e)),
                None => findings.push(Finding {
                    diagnostic: fresh,
                    evidence: vec![Evidence::Probe(e)],
                }),
            }
        }
        let mut told = Vec::new();
        for (code, e) in self.contradicted {
            if confirmed_codes.contains(&code) || told.contains(&code) {
                continue;
            }
            if let Some(f) = findings.iter_mut().find(|f| f.code() == code) {
                f.add_evidence(Evidence::Probe(e));
                told.push(code);
            }
        }
    }
}

/// Runs the probes and merges what they find into `findings`.
pub(crate) fn run(
    program: &Program,
    profile: &Profile,
    roles: &Roles,
    declared: &[(Quantity, String, Option<Span>)],
    findings: &mut Vec<Finding>,
) -> ProbeRun {
    let renderer = match Renderer::shared() {
        Ok(r) => r,
        Err(e) => {
            return ProbeRun {
                renders: 0,
                skipped: Some(format!("no render device for probes: {e}")),
            }
        }
    };
    let mut p = Prober {
        renderer,
        program,
        profile,
        roles,
        textures: Vec::new(),
        renders: 0,
    };
    let mut outcomes = Outcomes::default();
    let static_codes: Vec<&'static str> = findings
        .iter()
        .filter(|f| super::is_lint_finding(&f.diagnostic))
        .map(|f| f.code())
        .collect();
    let skipped = probe_all(&mut p, declared, &static_codes, &mut outcomes).err();
    outcomes.merge(findings);
    ProbeRun {
        renders: p.renders,
        skipped,
    }
}

/// What a probe says about the probes after it: go on, or stop probing this light (its frames
/// are not finite, so they say nothing about the rest).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flow {
    Next,
    NextLight,
}

/// One probe: the lint codes it gives evidence for (confirmed or contradicted) and the function
/// that renders and judges, on the baseline `B` it shares with the others of its table.
struct Probe<B> {
    // Read by the test that holds every probed code to a lint rule.
    #[cfg_attr(not(test), allow(dead_code))]
    codes: &'static [&'static str],
    run: fn(&mut Prober<'_>, &Setup<'_>, &B, &mut Outcomes) -> Result<Flow, String>,
}

/// The probes of the probe scene with every light the program reads, in order.
const SCENE_PROBES: &[Probe<Baseline>] = &[
    Probe {
        // The codes `render::nan::likely_lint` names.
        codes: &["zero-normalize", "pow-zero-exponent", "unclamped-pow"],
        run: probe_nan,
    },
    Probe {
        codes: &["pow-zero-exponent"],
        run: probe_pow_zero,
    },
    Probe {
        codes: &[
            "missing-specular",
            "unnormalized-normal",
            "mixed-spaces",
            "normal-matrix",
            "zero-normalize",
        ],
        run: probe_specular,
    },
];

/// The probes of each light alone, diffuse only, in order.
const LIGHT_PROBES: &[Probe<LightBase>] = &[
    Probe {
        codes: &["unclamped-diffuse"],
        run: probe_unclamped,
    },
    Probe {
        codes: &["missing-attenuation"],
        run: probe_attenuation,
    },
    Probe {
        codes: &["diffuse-cosine"],
        run: probe_diffuse_cosine,
    },
    Probe {
        codes: &["light-position-as-direction"],
        run: probe_position_as_direction,
    },
    Probe {
        codes: &["light-direction-sign"],
        run: probe_direction_sign,
    },
    Probe {
        codes: &["mixed-spaces", "normal-matrix"],
        run: probe_spaces,
    },
];

/// The lint codes the render probes give evidence for (confirmed or contradicted), each once,
/// in the order the probes run.
#[cfg(test)]
fn probed_codes() -> Vec<&'static str> {
    let scene = SCENE_PROBES.iter().flat_map(|p| p.codes);
    let light = LIGHT_PROBES.iter().flat_map(|p| p.codes);
    let mut codes: Vec<&'static str> = Vec::new();
    for c in scene.chain(light) {
        if !codes.contains(c) {
            codes.push(c);
        }
    }
    codes
}

/// What every probe reads: the quantities the program binds, its declarations and the static
/// findings' codes.
struct Setup<'a> {
    program: &'a Program,
    reads: Vec<Quantity>,
    declared: &'a [(Quantity, String, Option<Span>)],
    static_codes: &'a [&'static str],
}

impl Setup<'_> {
    fn reads(&self, q: Quantity) -> bool {
        self.reads.contains(&q)
    }

    /// The name the program declares for `q`, else the quantity's own.
    fn name_of(&self, q: Quantity) -> String {
        self.declared
            .iter()
            .find(|(d, _, _)| *d == q)
            .map_or(q.name().to_string(), |(_, n, _)| n.clone())
    }

    /// `d` at the declaration of the first of `qs` with a span, else in the fragment stage's file.
    fn at(&self, d: Diagnostic, qs: &[Quantity], label: &str) -> Diagnostic {
        let span = qs.iter().find_map(|q| {
            self.declared
                .iter()
                .find(|(d, _, s)| d == q && s.is_some())
                .and_then(|(_, _, s)| s.clone())
        });
        match span {
            Some(s) => d.with_span(s, label),
            None => match self.program.entry(crate::source::Stage::Fragment) {
                Some(fs) => d.in_file(self.program.units[fs.unit].file),
                None => d,
            },
        }
    }

    /// The light kinds the program reads, in the order they are probed.
    fn kinds(&self) -> Vec<Kind> {
        let mut kinds = Vec::new();
        if self.reads(Quantity::DirLightDir)
            || self.reads(Quantity::DirLightToLight)
            || self.reads(Quantity::DirLightRadiance)
        {
            kinds.push(Kind::Directional);
        }
        if self.reads(Quantity::PointLightPos) || self.reads(Quantity::PointLightIntensity) {
            kinds.push(Kind::Point);
        }
        if self.reads(Quantity::SpotLightPos) || self.reads(Quantity::SpotLightIntensity) {
            kinds.push(Kind::Spot);
        }
        kinds
    }
}

/// The probe scene with every light the program reads, drawn once.
struct Baseline {
    scene: Scene,
    frame: Frame,
    nan: usize,
    inf: usize,
}

/// One light alone, diffuse only: its scene, the exact reference, the program's (finite) frame
/// and the mean error between them.
struct LightBase {
    kind: Kind,
    near: Scene,
    t_near: Vec<[f64; 3]>,
    tc_near: Vec<bool>,
    f_near: Frame,
    base_err: f64,
}

/// No NaN or Inf pixel.
fn finite(f: &Frame) -> bool {
    f.nan_inf() == (0, 0)
}

fn probe_all(
    p: &mut Prober<'_>,
    declared: &[(Quantity, String, Option<Span>)],
    static_codes: &[&'static str],
    out: &mut Outcomes,
) -> Result<(), String> {
    let all = base_scene(&[Kind::Directional, Kind::Point, Kind::Spot]);
    let bound = p.bind(&all)?;
    // A uniform nothing explains is bound to a guess (zero, identity): images of it would judge
    // the guess, not the program. Built-in textures are fine: the reference samples them too.
    if let Some(n) = bound.notes.iter().find(|n| n.code == "neutral-uniform") {
        return Err(format!("{} (a probe would render a guess)", n.message));
    }
    p.textures = bound.defaulted.clone();
    let s = Setup {
        program: p.program,
        reads: bound.bound.iter().map(|(_, q)| *q).collect(),
        declared,
        static_codes,
    };
    let kinds = s.kinds();
    if kinds.is_empty() {
        return Err("the program reads no light, so nothing to probe".into());
    }

    let scene = base_scene(&kinds);
    let frame = p.draw(&scene)?;
    let (nan, inf) = frame.nan_inf();
    let baseline = Baseline {
        scene,
        frame,
        nan,
        inf,
    };
    for probe in SCENE_PROBES {
        (probe.run)(p, &s, &baseline, out)?;
    }

    // Per light kind, diffuse only: distance, camera orbit, non-uniform scale.
    for &kind in &kinds {
        let near = diffuse_scene(kind);
        let (t_near, tc_near) = p.truth(&near)?;
        let f_near = p.draw(&near)?;
        let (base_err, _) = diff(&f_near, &t_near, &tc_near);
        // NaN survives `Ks = 0` (0 * NaN): such a frame says nothing about spaces or distance.
        if !finite(&f_near) {
            continue;
        }
        let light = LightBase {
            kind,
            near,
            t_near,
            tc_near,
            f_near,
            base_err,
        };
        for probe in LIGHT_PROBES {
            if (probe.run)(p, &s, &light, out)? == Flow::NextLight {
                break;
            }
        }
    }
    Ok(())
}

/// NaN / Inf in the baseline: the lint the NaN tracer names (`render::nan::likely_lint`).
fn probe_nan(
    _p: &mut Prober<'_>,
    s: &Setup<'_>,
    b: &Baseline,
    out: &mut Outcomes,
) -> Result<Flow, String> {
    let (base, base_frame, nan, inf) = (&b.scene, &b.frame, b.nan, b.inf);
    if let Some((code, share)) = render::nan::likely_lint(base_frame, base) {
        let e = ProbeEvidence {
            perturbation: "none (the probe scene as is)".into(),
            change: share,
            summary: format!(
                "probe: the probe scene renders {nan} NaN and {inf} Inf pixels, traced to `{code}`"
            ),
        };
        out.confirm(code, e, {
            s.at(
                Diagnostic::warning(
                    code,
                    format!("the program renders {nan} NaN and {inf} Inf pixels"),
                ),
                &[Quantity::Ns],
                "NaN or Inf where this exponent is used",
            )
        });
    }
    Ok(Flow::Next)
}

/// `Ns = 0`: more NaN / Inf than the baseline is `pow-zero-exponent`.
fn probe_pow_zero(
    p: &mut Prober<'_>,
    s: &Setup<'_>,
    b: &Baseline,
    out: &mut Outcomes,
) -> Result<Flow, String> {
    let (base, nan, inf) = (&b.scene, b.nan, b.inf);
    if s.reads(Quantity::Ns) {
        let mut zero = base.clone();
        zero.material.ns = 0.0;
        let f = p.draw(&zero)?;
        let (zn, zi) = f.nan_inf();
        if zn + zi > nan + inf {
            let e = ProbeEvidence {
                perturbation: format!("Ns {} -> 0", base.material.ns),
                change: (zn + zi) as f64,
                summary: format!(
                    "probe: with Ns = 0 the probe scene renders {zn} NaN and {zi} Inf pixels (pow(0, 0))"
                ),
            };
            let ns = s.name_of(Quantity::Ns);
            out.confirm("pow-zero-exponent", e, {
                s.at(
                    Diagnostic::warning(
                        "pow-zero-exponent",
                        format!("`pow(0, {ns})` is reached when `{ns}` is 0: NaN pixels"),
                    ),
                    &[Quantity::Ns],
                    "an `Ns 0` material makes the specular pow undefined",
                )
                .with_help("guard the exponent, pow(x, max(Ns, 1e-4)), or skip the term where the base is 0")
            });
        }
    }
    Ok(Flow::Next)
}

/// `Ks -> 0`: a specular term that reaches the output changes the image.
fn probe_specular(
    p: &mut Prober<'_>,
    s: &Setup<'_>,
    b: &Baseline,
    out: &mut Outcomes,
) -> Result<Flow, String> {
    let (base, nan, inf) = (&b.scene, b.nan, b.inf);
    // Ks -> 0: a specular term that reaches the output changes the image.
    if s.reads(Quantity::Ks) && nan + inf == 0 {
        // A low exponent, so a highlight that is there but slightly off (an unnormalized normal
        // shrinks dot(R, V)) still shows; "missing" must mean missing.
        let mut shiny = base.clone();
        shiny.material.ns = 8.0;
        let with = p.draw(&shiny)?;
        let mut matte = shiny.clone();
        matte.material.ks = Vec3::ZERO;
        let f = p.draw(&matte)?;
        let (a, ca) = frame_rgb(&with);
        let (_, max) = diff(&f, &a, &ca);
        let ks = s.name_of(Quantity::Ks);
        let perturbation = format!("{ks} {} -> 0 (Ns 8)", base.material.ks.x);
        if max < 1e-3 {
            let e = ProbeEvidence {
                perturbation: perturbation.clone(),
                change: max,
                summary: format!(
                    "probe: setting `{ks}` to 0 changes no pixel (max change {max:.5})"
                ),
            };
            // A highlight can also vanish because the normal or a direction is wrong (an
            // unnormalized normal makes R point into the surface): when the analysis found such
            // a cause, the probe backs that finding instead of claiming the term is missing.
            let cause = [
                "unnormalized-normal",
                "mixed-spaces",
                "normal-matrix",
                "zero-normalize",
            ]
            .into_iter()
            .find(|c| s.static_codes.contains(c));
            if let (Some(c), false) = (cause, s.static_codes.contains(&"missing-specular")) {
                out.confirm(
                    c,
                    ProbeEvidence {
                        summary: format!(
                            "{}: no highlight shows, as this mistake predicts",
                            e.summary
                        ),
                        ..e
                    },
                    Diagnostic::note(c, "unused: the finding exists"),
                );
            } else {
                out.confirm("missing-specular", e, {
                s.at(
                    Diagnostic::warning(
                        "missing-specular",
                        format!("no specular term reaches the output: `{ks}` has no effect on the image"),
                    ),
                    &[Quantity::Ks],
                    "changing this to 0 changes no pixel",
                )
                .with_help("add `Ks * I * pow(max(dot(V, R), 0.0), Ns)` for every light to the colour")
            });
            }
        } else {
            out.contradict(
                "missing-specular",
                ProbeEvidence {
                    perturbation,
                    change: max,
                    summary: format!(
                        "probe: setting `{ks}` to 0 changes the image (max change {max:.3})"
                    ),
                },
            );
        }
    }
    Ok(Flow::Next)
}

/// Diffuse only: negative pixels in the float target are light subtracted (`unclamped-diffuse`).
fn probe_unclamped(
    _p: &mut Prober<'_>,
    s: &Setup<'_>,
    l: &LightBase,
    out: &mut Outcomes,
) -> Result<Flow, String> {
    let (kind, f_near) = (l.kind, &l.f_near);
    // The float target keeps negative values a framebuffer would clamp.
    let covered = f_near.coverage_mask();
    let (neg, lowest) = f_near
        .rgba
        .iter()
        .zip(&covered)
        .filter(|(_, c)| **c)
        .map(|(px, _)| px[0].min(px[1]).min(px[2]))
        .fold((0usize, 0.0f32), |(n, lo), v| {
            (n + usize::from(v < -1e-3), lo.min(v))
        });
    let e = ProbeEvidence {
        perturbation: format!("the {} light alone, diffuse only", kind.word()),
        change: f64::from(lowest),
        summary: format!(
            "probe: with the {} light alone and no ambient or specular term, {neg} pixels are negative (down to {lowest:.3}): light is subtracted where the surface faces away",
            kind.word()
        ),
    };
    if neg > 0 {
        let kd = s.name_of(Quantity::Kd);
        out.confirm("unclamped-diffuse", e, {
            s.at(
                Diagnostic::warning(
                    "unclamped-diffuse",
                    format!("the diffuse term goes negative where the surface faces away from the {} light", kind.word()),
                ),
                &[Quantity::Kd],
                &format!("`{kd}` times a negative N·L"),
            )
            .with_help("use max(dot(N, L), 0.0)")
        });
    } else {
        out.contradict("unclamped-diffuse", e);
    }
    Ok(Flow::Next)
}

/// The light twice as far does not dim the object: `missing-attenuation`. A far frame with NaN
/// or Inf ends this light's probes.
fn probe_attenuation(
    p: &mut Prober<'_>,
    s: &Setup<'_>,
    l: &LightBase,
    out: &mut Outcomes,
) -> Result<Flow, String> {
    let (kind, near, f_near) = (l.kind, &l.near, &l.f_near);
    let (t_near, tc_near) = (&l.t_near, &l.tc_near);
    // Moving the scene's light says something only if the program reads its position as
    // the host's light (the analysis gives no role to a uniform the shader initializes
    // itself, SuperBible's `uniform vec3 light_pos = ...`: a light of its own).
    let role_of = |q: Quantity| s.reads(q) && s.declared.iter().any(|(d, _, _)| *d == q);
    let position_bound = match kind {
        Kind::Point => role_of(Quantity::PointLightPos) || role_of(Quantity::PointLightPosView),
        Kind::Spot => role_of(Quantity::SpotLightPos) || role_of(Quantity::SpotLightPosView),
        Kind::Directional => false,
    };
    if position_bound {
        let far = farther(near.clone());
        let (t_far, tc_far) = p.truth(&far)?;
        let f_far = p.draw(&far)?;
        if !finite(&f_far) {
            return Ok(Flow::NextLight);
        }
        let ref_ratio = brightness(t_near, tc_near) / brightness(&t_far, &tc_far).max(1e-9);
        let (a, ca) = frame_rgb(f_near);
        let (b, cb) = frame_rgb(&f_far);
        let ratio = brightness(&a, &ca) / brightness(&b, &cb).max(1e-9);
        let perturbation = format!("the {} light moved twice as far", kind.word());
        let e = ProbeEvidence {
            perturbation: perturbation.clone(),
            change: ratio,
            summary: format!(
                "probe: moving the {} light twice as far dims the object {ratio:.2}x, diffuse only (the exact reference: {ref_ratio:.2}x)",
                kind.word()
            ),
        };
        if brightness(&a, &ca) < 0.005 {
            // The light does not reach the object in this program: nothing to measure.
        } else if ratio < 1.0 {
            let q = if kind == Kind::Point {
                Quantity::PointLightIntensity
            } else {
                Quantity::SpotLightIntensity
            };
            out.confirm("missing-attenuation", e, {
                s.at(
                    Diagnostic::warning(
                        "missing-attenuation",
                        format!(
                            "the {} light's contribution does not fall off with distance",
                            kind.word()
                        ),
                    ),
                    &[q],
                    "this intensity reaches the output without a 1/d² factor",
                )
                .with_help("divide the light's intensity by the squared distance: I / (d * d)")
            });
        } else {
            out.contradict("missing-attenuation", e);
        }
    }
    Ok(Flow::Next)
}

/// The camera orbits: the diffuse term moves with it (`diffuse-cosine`, evidence only).
fn probe_diffuse_cosine(
    p: &mut Prober<'_>,
    s: &Setup<'_>,
    l: &LightBase,
    out: &mut Outcomes,
) -> Result<Flow, String> {
    let (kind, near, f_near) = (l.kind, &l.near, &l.f_near);
    // A diffuse term of other vectors than N and L changes with the camera: the same surface
    // points, seen from the orbit, are shaded differently.
    if s.static_codes.contains(&"diffuse-cosine") && finite(f_near) {
        let moved = orbit(near.clone());
        let f_moved = p.draw(&moved)?;
        if finite(&f_moved) {
            let program_change = frame_change(near, f_near, &moved, &f_moved, false)?;
            let (ta, _) = p.truth(near)?;
            let (tb, _) = p.truth(&moved)?;
            let reference_change = reference_change(near, &ta, &moved, &tb, false)?;
            let e = ProbeEvidence {
                perturbation: "the camera orbited the object (diffuse only)".into(),
                change: program_change,
                summary: format!(
                    "probe: with the {} light alone, diffuse only, the same surface points seen after the camera orbits are shaded {program_change:.3} differently on average (the exact reference: {reference_change:.3})",
                    kind.word()
                ),
            };
            if program_change > 0.03 && program_change > 3.0 * reference_change + 0.01 {
                out.confirm(
                    "diffuse-cosine",
                    ProbeEvidence {
                        summary: format!("{}: the diffuse term moves with the camera", e.summary),
                        ..e
                    },
                    Diagnostic::note("diffuse-cosine", "unused: the finding exists"),
                );
            } else {
                out.contradict("diffuse-cosine", e);
            }
        }
    }
    Ok(Flow::Next)
}

/// The object moves, the light stays: the pattern stays too (`light-position-as-direction`).
fn probe_position_as_direction(
    p: &mut Prober<'_>,
    s: &Setup<'_>,
    l: &LightBase,
    out: &mut Outcomes,
) -> Result<Flow, String> {
    let (kind, near, f_near) = (l.kind, &l.near, &l.f_near);
    // A light's position used as the direction towards it gives every point the same
    // direction wherever the object is: moving the object leaves its shading pattern as it
    // was, where the reference's changes.
    if kind != Kind::Directional
        && s.static_codes.contains(&"light-position-as-direction")
        && finite(f_near)
    {
        let mut moved = near.clone();
        moved.object.translate += Vec3::new(0.6, -0.5, 0.0);
        let f_moved = p.draw(&moved)?;
        if finite(&f_moved) {
            let program_change = frame_change(near, f_near, &moved, &f_moved, true)?;
            let (ta, _) = p.truth(near)?;
            let (tb, _) = p.truth(&moved)?;
            let reference_change = reference_change(near, &ta, &moved, &tb, true)?;
            let e = ProbeEvidence {
                perturbation: "the object moved, the light kept still (diffuse only)".into(),
                change: program_change,
                summary: format!(
                    "probe: with the {} light alone, diffuse only, moving the object changes its shading pattern by {program_change:.3} (the exact reference: {reference_change:.3})",
                    kind.word()
                ),
            };
            if reference_change > 0.1 && program_change < 0.25 * reference_change {
                out.confirm(
                    "light-position-as-direction",
                    ProbeEvidence {
                        summary: format!(
                            "{}: the shading does not follow the light's position",
                            e.summary
                        ),
                        ..e
                    },
                    Diagnostic::note("light-position-as-direction", "unused: the finding exists"),
                );
            } else {
                out.contradict("light-position-as-direction", e);
            }
        }
    }
    Ok(Flow::Next)
}

/// The directional light from the side matches the reference lit from the other side.
fn probe_direction_sign(
    p: &mut Prober<'_>,
    s: &Setup<'_>,
    l: &LightBase,
    out: &mut Outcomes,
) -> Result<Flow, String> {
    let (kind, near) = (l.kind, &l.near);
    // A directional light used with the wrong sign lights the object as the reference does
    // with the light reversed.
    // The light comes from the side, so the lit half and the reversed lit half are both in
    // view; a program that ignores the light renders neither.
    if kind == Kind::Directional {
        let side = |dir: Vec3| {
            let mut s = near.clone();
            for l in &mut s.lights {
                if let Light::Directional(d) = l {
                    d.direction = dir.normalize();
                }
            }
            s
        };
        let dir = Vec3::new(-1.0, -0.3, -0.2);
        let lit = side(dir);
        let (t_lit, tc_lit) = p.truth(&lit)?;
        let (t_rev, tc_rev) = p.truth(&side(-dir))?;
        let f_lit = p.draw(&lit)?;
        let (lit_err, _) = diff(&f_lit, &t_lit, &tc_lit);
        let (rev_err, _) = diff(&f_lit, &t_rev, &tc_rev);
        let (rgb, cov) = frame_rgb(&f_lit);
        let shown = brightness(&rgb, &cov) > 0.02;
        let e = ProbeEvidence {
            perturbation: "the directional light reversed in the reference".into(),
            change: rev_err,
            summary: format!(
                "probe: diffuse only, lit from the side, the image is off the exact reference by {lit_err:.3} on average, and by {rev_err:.3} from the reference lit from the opposite side"
            ),
        };
        if !finite(&f_lit) || !shown {
            // The light does not reach the image: nothing to compare.
        } else if lit_err > MATCH && rev_err <= MATCH {
            out.confirm("light-direction-sign", e, {
                s.at(
                    Diagnostic::warning(
                        "light-direction-sign",
                        "the directional light lights the side of the object that faces away from it",
                    ),
                    &[Quantity::DirLightDir],
                    "the direction the light travels, used as the direction towards it",
                )
                .with_help("negate it: `vec3 L = normalize(-lightDirection);`")
            });
        } else {
            out.contradict("light-direction-sign", e);
        }
    }
    Ok(Flow::Next)
}

/// The camera orbits, or the object is squashed: off the reference although the baseline matched
/// (`mixed-spaces`, `normal-matrix`).
fn probe_spaces(
    p: &mut Prober<'_>,
    s: &Setup<'_>,
    l: &LightBase,
    out: &mut Outcomes,
) -> Result<Flow, String> {
    let (kind, near, base_err) = (l.kind, &l.near, l.base_err);
    // The space probes need a baseline that agrees with the reference (other conventions
    // or other bugs leave nothing to compare against); the distance probe compares the
    // program with itself, so it runs before this.
    if base_err > MATCH {
        return Ok(Flow::Next);
    }
    for (code, moved, what, qs) in [
        (
            "mixed-spaces",
            orbit(near.clone()),
            "the camera orbited the object",
            match kind {
                Kind::Directional => vec![Quantity::DirLightDir, Quantity::DirLightToLight],
                Kind::Point => vec![Quantity::PointLightPos],
                Kind::Spot => vec![Quantity::SpotLightPos, Quantity::SpotLightDir],
            },
        ),
        (
            "normal-matrix",
            squash(near.clone()),
            "a 2.2 : 0.9 : 1.2 non-uniform scale",
            vec![
                Quantity::NormalMatrix,
                Quantity::WorldNormalMatrix,
                Quantity::World,
            ],
        ),
    ] {
        let (t, tc) = p.truth(&moved)?;
        let f = p.draw(&moved)?;
        if !finite(&f) {
            continue;
        }
        let (err, _) = diff(&f, &t, &tc);
        let e = ProbeEvidence {
            perturbation: what.to_string(),
            change: err,
            summary: format!(
                "probe: with {what} ({} light, diffuse only) the image is off the exact reference by {err:.3} on average, against {base_err:.3} before",
                kind.word()
            ),
        };
        if err > MATCH && err > 3.0 * base_err + 0.01 {
            let message = if code == "mixed-spaces" {
                format!("the {} light's diffuse term changes with the view: vectors from different coordinate spaces are combined", kind.word())
            } else {
                "the lighting is wrong under a non-uniform scale: the normal is not transformed by the normal matrix".to_string()
            };
            out.confirm(code, e, {
                s.at(Diagnostic::warning(code, message), &qs, "this value's space does not match the others")
                    .with_help(if code == "mixed-spaces" {
                        "bring every vector to one space: viewMatrix * vec4(p, 1.0) for points, vec4(d, 0.0) for directions"
                    } else {
                        "use normalMatrix, or transpose(inverse(mat3(worldMatrix))) for world space"
                    })
            });
        } else {
            out.contradict(code, e);
        }
    }
    Ok(Flow::Next)
}

#[cfg(test)]
mod tests {
    /// Every code a probe names is a lint rule's.
    #[test]
    fn probed_codes_are_rules() {
        let codes = super::probed_codes();
        assert!(codes.len() >= 10, "{codes:?}");
        for c in codes {
            assert!(
                super::super::RULES.iter().any(|r| r.code == c),
                "`{c}` is no lint rule"
            );
        }
    }
}
