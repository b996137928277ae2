//! `light-direction-sign`: a directional light's direction used as the direction towards it.
//!
//! In: the analysis. Out: one warning per place that reaches an output. Rule: a cosine of the
//! normal and the directional light's direction with the sign its convention gives it: the
//! scene's (and LearnOpenGL's) `direction` is the way the light travels, so the lecture's vL is
//! `-direction`; a uniform whose name says it points at the light (`u_reverseLightDirection`,
//! `dirToLight`) has the role of `-direction` and is right as it is. With the wrong sign the lit
//! side of the object faces away from the light.

use super::analysis::events::EventKind;
use super::{Finding, RuleCx, FORMULA};
use crate::diagnostics::Diagnostic;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut seen = Vec::new();
    for e in cx.live_events("light-direction-sign") {
        let EventKind::LightDirectionSign { operand } = &e.kind else {
            continue;
        };
        if seen.contains(&operand.span) {
            continue;
        }
        seen.push(operand.span.clone());
        let what = cx.quoted(operand, "the light's direction");
        let mut d = Diagnostic::warning(
            "light-direction-sign",
            format!("{what} is the direction the directional light travels, used as the direction towards it"),
        );
        d = cx.at(d, operand, "points away from the light: vL is its negation");
        d = cx.label(d, &e.site, "the cosine of the normal and this direction");
        d = d
            .with_note(format!("why it matters: the lecture's vL points from the surface towards the light ({FORMULA}); a directional light's `direction` is the way its light travels, so vL = -direction, and without the minus the lit side faces away from the light"))
            .with_help("negate it: `vec3 L = normalize(-lightDirection);`");
        out.push(Finding::new(
            d,
            "dataflow: a cosine of the normal and the directional light's travel direction, not its negation",
        ));
    }
    out
}
