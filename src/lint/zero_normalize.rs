//! `zero-normalize`: `normalize` of a value that can be the zero vector where it matters.
//!
//! In: the analysis. Out: one warning per `normalize` whose result reaches an output and whose
//! argument can be zero:
//! - always (a constant, `L - L`);
//! - in a lit, visible configuration: a sum of two of {direction to the light, direction to the
//!   viewer, normal} with opposite signs, `normalize(L - V)` (zero where `L = V`, the centre of the
//!   highlight) or `normalize(dirLightDir + V)` (the light direction not negated);
//! - only where the surface is unlit (`normalize(L + V)` is zero where `L = -V`: the light is
//!   behind the surface), and the NaN reaches the output without passing a `max`, `min`, `clamp`,
//!   `step`, `smoothstep` or comparison, which remove it. The correct Blinn-Phong
//!   `pow(max(dot(N, normalize(L + V)), 0.0), Ns)` is therefore not reported.
//!
//! Degenerate cases (a light exactly on the surface, the camera on the surface) are ignored.

use super::analysis::events::{EventKind, ZeroClass};
use super::{Finding, RuleCx};
use crate::diagnostics::Diagnostic;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let sign_reported = !cx.live_events("light-direction-sign").is_empty();

    let mut out = Vec::new();
    for e in cx.live_events("zero-normalize") {
        let EventKind::ZeroNormalize {
            class,
            what,
            travel_dir,
        } = &e.kind
        else {
            continue;
        };
        if *travel_dir && sign_reported {
            continue;
        }
        let call = cx.quoted(&e.site, "`normalize(...)`");
        let d = Diagnostic::warning(
            "zero-normalize",
            format!("{call} can normalize the zero vector: {what}"),
        );
        let d = cx.at(d, &e.site, "normalize(0) is undefined");
        let mut d = d.with_note(
            "GLSL and WGSL leave normalize(0) undefined (typically 0 · inversesqrt(0) = NaN), and a NaN pixel stays NaN",
        );
        if *class == ZeroClass::Unlit {
            d = d.with_note(
                "nothing clamps the result before the output, so the NaN is written out",
            );
        }
        let help = match class {
            ZeroClass::Lit => "check the signs: the half vector is H = normalize(L + V) with L pointing to the light (`-dirLightDir` for the directional light) and V to the viewer",
            ZeroClass::Always => "this vector is zero by construction: check what is subtracted",
            ZeroClass::Unlit => "clamp the cosine that uses it (`max(dot(N, H), 0.0)`), or skip the term where `dot(N, L) <= 0.0`",
        };
        let d = d.with_help(help);
        out.push(Finding::new(
            d,
            format!("geometry analysis (the vector as a sum of the lecture's directions): {what}"),
        ));
    }
    out
}
