//! `unnormalized-normal`: a normal or direction that is no longer unit length, used in a cosine.
//!
//! In: the analysis. Out: one warning per origin (the varying, or the matrix multiply) whose
//! non-unit vector reaches an output through `dot`, `reflect`, `refract`, `faceforward` or
//! `cross`. Non-unit: a unit vector interpolated across a triangle (every fragment input that is a
//! normal or direction), or a unit normal multiplied by a matrix that scales (the normal matrix
//! of a scaled object). `normalize`, `v / length(v)` and the rigid view matrix keep unit length.

use std::collections::BTreeSet;

use super::analysis::events::EventKind;
use super::{Finding, RuleCx};
use crate::diagnostics::Diagnostic;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut seen = BTreeSet::new();
    for e in cx.live_events("unnormalized-normal") {
        let EventKind::UnnormalizedNormal {
            operand,
            origin,
            interpolated,
        } = &e.kind
        else {
            continue;
        };
        if !seen.insert((origin.unit, origin.span.as_ref().map(|s| s.range.start))) {
            continue;
        }
        let what = cx.quoted(operand, "a normal");
        let use_ = cx.quoted(&e.site, "a cosine");
        let (message, origin_label, note, summary) = if *interpolated {
            (
                format!("{what} is interpolated and no longer unit length where {use_} uses it"),
                "interpolated across the triangle: shorter than 1 between the vertices",
                "why it matters: the lecture: “ensure the interpolated normal has a unit length” (`vec3 N = normalize(iNormalWorld);`); N·vL is a cosine only for unit vectors, so the shading darkens between vertices and highlights shift",
                "unit-length analysis: a unit vector interpolated across the triangle reaches a cosine without normalize",
            )
        } else {
            (
                format!("{what} is multiplied by a matrix that scales and used in {use_} without `normalize`"),
                "this matrix changes the normal's length (the object is scaled)",
                "why it matters: N·vL is a cosine only for unit vectors; the lecture normalizes the transformed normal (`vsNormal = normalize(vsNormal);`)",
                "unit-length analysis: a transformed normal reaches a cosine without normalize",
            )
        };
        let d = Diagnostic::warning("unnormalized-normal", message);
        let d = cx.at(d, operand, "not unit length here");
        let d = cx.label(d, origin, origin_label);
        let name = cx.text(operand);
        let d = d
            .with_note(note)
            .with_help(if name.is_empty() || name.contains(' ') {
                "normalize it before the lighting: `vec3 N = normalize(...);`".to_string()
            } else {
                format!(
                    "normalize it before the lighting: `vec3 N = normalize({name});`, then use `N`"
                )
            });
        out.push(Finding::new(d, summary));
    }
    out
}
