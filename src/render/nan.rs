//! Explaining NaN and Inf pixels: a rendered [`Frame`] and its scene in, a diagnostic naming the
//! operation most likely responsible out (with the lint that explains it).
//!
//! Rules: on the sphere, each bad pixel is traced exactly (the f64 reference's ray cast) and the
//! lecture's quantities are evaluated there for every light; the first condition that holds is
//! the cause: a light on the point (`1/d²`, `normalize(L)` with d = 0: `zero-normalize`), a zero
//! half vector (`L = -V`: `zero-normalize`), `Ns = 0` with a zero base (`pow(0, 0)`:
//! `pow-zero-exponent`), a negative base (`pow(dot(R, V), Ns)` unclamped: `unclamped-pow`).
//! Pixels that fit none (or OBJ scenes, which have no exact geometry) are counted as unexplained.

use glam::DVec3;

use super::gpu::Frame;
use crate::diagnostics::Diagnostic;
use crate::reference;
use crate::scene::{Light, Scene};

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Cause {
    LightOnPoint,
    ZeroHalfVector,
    PowZeroZero,
    NegativeBase,
    Unexplained,
}

impl Cause {
    fn words(self) -> (&'static str, &'static str) {
        match self {
            Cause::LightOnPoint => (
                "a light sits on the shaded point: `normalize(lightPos - P)` and `1/d²` divide by zero",
                "zero-normalize",
            ),
            Cause::ZeroHalfVector => (
                "the light is straight behind the point (L = -V): `normalize(L + V)` divides by zero",
                "zero-normalize",
            ),
            Cause::PowZeroZero => (
                "`pow(0, 0)` with Ns = 0 is undefined (real MTL files have `Ns 0`)",
                "pow-zero-exponent",
            ),
            Cause::NegativeBase => (
                "`pow(x, Ns)` of a negative base (e.g. `pow(dot(R, V), Ns)` without `max(0, ...)`) is undefined",
                "unclamped-pow",
            ),
            Cause::Unexplained => ("no known cause at these pixels", ""),
        }
    }
}

fn classify(scene: &Scene, p: DVec3, n: DVec3) -> Cause {
    let eye = scene.camera.position.as_dvec3();
    let v = (eye - p).normalize_or_zero();
    let ns = f64::from(scene.material.ns);
    let mut cause = Cause::Unexplained;
    for light in &scene.lights {
        let (l, d) = match light {
            Light::Directional(d) => (-d.direction.as_dvec3().normalize_or_zero(), f64::INFINITY),
            Light::Point(pl) => {
                let t = pl.position.as_dvec3() - p;
                (t.normalize_or_zero(), t.length())
            }
            Light::Spot(s) => {
                let t = s.position.as_dvec3() - p;
                (t.normalize_or_zero(), t.length())
            }
        };
        let r = 2.0 * n.dot(l) * n - l;
        let h = l + v;
        let c = if d < 1e-3 {
            Cause::LightOnPoint
        } else if h.length() < 1e-3 {
            Cause::ZeroHalfVector
        } else if ns == 0.0 && (v.dot(r) <= 0.0 || n.dot(h) <= 0.0) {
            Cause::PowZeroZero
        } else if v.dot(r) < 0.0 || n.dot(h) < 0.0 {
            Cause::NegativeBase
        } else {
            Cause::Unexplained
        };
        cause = cause.min(c);
    }
    cause
}

/// The lint code of the most common cause of the frame's NaN/Inf pixels, with the share of the
/// bad pixels it explains; `None` when there are none or no cause explains them.
pub(crate) fn likely_lint(frame: &Frame, scene: &Scene) -> Option<(&'static str, f64)> {
    let (counts, total) = tally(frame, scene)?;
    let top = top_cause(&counts);
    let (_, lint) = top.words();
    (!lint.is_empty()).then(|| (lint, counts[top as usize] as f64 / total as f64))
}

fn top_cause(counts: &[usize; 5]) -> Cause {
    ORDER
        .iter()
        .copied()
        .max_by_key(|c| (counts[*c as usize], std::cmp::Reverse(*c)))
        .unwrap_or(Cause::Unexplained)
}

const ORDER: [Cause; 5] = [
    Cause::LightOnPoint,
    Cause::ZeroHalfVector,
    Cause::PowZeroZero,
    Cause::NegativeBase,
    Cause::Unexplained,
];

/// Bad pixels per cause, and how many there are; `None` when the frame has none.
fn tally(frame: &Frame, scene: &Scene) -> Option<([usize; 5], usize)> {
    let bad: Vec<usize> = frame
        .rgba
        .iter()
        .enumerate()
        .filter(|(_, px)| px.iter().any(|c| !c.is_finite()))
        .map(|(i, _)| i)
        .collect();
    if bad.is_empty() {
        return None;
    }
    let mut counts = [0usize; 5];
    for &i in &bad {
        let (x, y) = (
            (i % frame.width as usize) as u32,
            (i / frame.width as usize) as u32,
        );
        let cause = match reference::trace_pixel(scene, x, y) {
            Ok(Some(hit)) => classify(scene, hit.position, hit.normal),
            _ => Cause::Unexplained,
        };
        counts[cause as usize] += 1;
    }
    Some((counts, bad.len()))
}

/// One diagnostic (code `nan-pixels`) when the frame has NaN or Inf pixels, else `None`.
pub fn explain(frame: &Frame, scene: &Scene) -> Option<Diagnostic> {
    let (counts, _) = tally(frame, scene)?;
    let (nan, inf) = frame.nan_inf();
    let top = top_cause(&counts);
    let (words, lint) = top.words();
    let mut d = Diagnostic::error(
        "nan-pixels",
        format!("{nan} NaN and {inf} Inf pixels: most likely {words}"),
    );
    for c in ORDER {
        let k = counts[c as usize];
        if k > 0 {
            d = d.with_note(format!("{k} pixel(s): {}", c.words().0));
        }
    }
    if !lint.is_empty() {
        d = d.with_help(format!("`shadecheck lint` explains this under `{lint}`"));
    }
    Some(d)
}
