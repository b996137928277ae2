//! `light-position-as-direction`: a point or spot light's position used as the direction
//! towards the light.
//!
//! In: the analysis. Out: one warning per place that reaches an output. Rule: a cosine of the
//! normal and a light position from which the surface point was never subtracted
//! (`dot(N, normalize(pointLightPos))`, `max(dot(n, u_lightPos), 0.0)`): every point of the object
//! then gets the same light direction, as if the light were directional and at the origin's
//! side, and the light's position on the object no longer matters.

use super::analysis::events::EventKind;
use super::{Finding, RuleCx, FORMULA};
use crate::diagnostics::Diagnostic;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut seen = Vec::new();
    for e in cx.live_events("light-position-as-direction") {
        let EventKind::PositionAsDirection { light, operand } = &e.kind else {
            continue;
        };
        if seen.contains(&operand.span) {
            continue;
        }
        seen.push(operand.span.clone());
        let what = cx.quoted(operand, "the light's position");
        let mut d = Diagnostic::warning(
            "light-position-as-direction",
            format!(
                "{what} is the {} light's position, used as the direction towards it",
                light.name()
            ),
        );
        d = cx.at(
            d,
            operand,
            "a position: the surface point is not subtracted",
        );
        d = cx.label(d, &e.site, "the cosine of the normal and this position");
        d = d
            .with_note(format!("why it matters: the lecture's vL is the unit vector from the surface point to the light, normalize(lightPos − P) ({FORMULA}); a position alone gives every point the same direction"))
            .with_help("subtract the surface point first: `normalize(lightPos - P)`, with P in the same space");
        out.push(Finding::new(
            d,
            "dataflow: a cosine of the normal and a light position with no surface point subtracted",
        ));
    }
    out
}
