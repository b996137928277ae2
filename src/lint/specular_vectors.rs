//! `specular-vectors`: a highlight whose base is not `vR·vE` or `N·vH`.
//!
//! In: the analysis. Out: one warning per highlight that reaches an output. Rule: `pow(x, Ns)`
//! (or a constant exponent of 4 or more) of a cosine whose vectors the analysis names and that
//! are not the lecture's: `N·vL` (the diffuse cosine), `vL·vE`, a reflection vector pointing the
//! wrong way (`reflect(vL, N)`; not under `abs`, which makes the sign irrelevant), `vR·vL` or
//! `vR·N`, or a position where a direction belongs (`dot(viewPos, L)`). Cosines of vectors it
//! cannot name are never reported; a half vector of the wrong signs is `zero-normalize`'s. A wrong-way reflection of the directional light is left to
//! `light-direction-sign` when that rule already reports the light's direction.

use super::analysis::events::{EventKind, SpecPair};
use super::{Finding, RuleCx, FORMULA};
use crate::diagnostics::Diagnostic;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let sign_reported = !cx.live_events("light-direction-sign").is_empty();
    let mut out = Vec::new();
    let mut seen = Vec::new();
    for e in cx.live_events("specular-vectors") {
        let EventKind::SpecularVectors {
            base,
            pair,
            dir_light,
        } = &e.kind
        else {
            continue;
        };
        if *pair == SpecPair::MirrorSign && *dir_light && sign_reported {
            continue;
        }
        if seen.contains(&base.span) {
            continue;
        }
        seen.push(base.span.clone());
        let b = cx.quoted(base, "the highlight's base");
        let mut d = Diagnostic::warning(
            "specular-vectors",
            format!(
                "the specular highlight is raised from {b}, {}",
                pair.words()
            ),
        );
        d = cx.at(d, base, "not vR·vE or N·vH");
        d = cx.label(d, &e.site, "raised to the shininess here");
        let help = match pair {
            SpecPair::MirrorSign => "reflect the incoming light: `vec3 R = reflect(-L, N);` with L towards the light",
            SpecPair::Point => "use directions from the surface point: `V = normalize(cameraPos - P)`, `L = normalize(lightPos - P)`",
            _ => "use `pow(max(dot(R, V), 0.0), Ns)` with `R = reflect(-L, N)`, or `pow(max(dot(N, H), 0.0), Ns)` with `H = normalize(L + V)`",
        };
        d = d
            .with_note(format!("why it matters: the lecture's highlight is ks·I·max(0, vE·vR)^n, or ks·I·max(0, N·vH)^n for Blinn-Phong ({FORMULA}); with other vectors it sits in the wrong place or does not move with the viewer"))
            .with_help(help);
        out.push(Finding::new(
            d,
            format!(
                "dataflow: the base of a pow with the shininess is {}",
                pair.words()
            ),
        ));
    }
    out
}
