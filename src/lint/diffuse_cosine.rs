//! `diffuse-cosine`: the diffuse term's cosine is not of the normal and the light direction.
//!
//! In: the analysis. Out: one warning per such product that reaches an output. Rule: `Kd` (by
//! role: `Kd`, `material.diffuse`, `u_diffuseColor`...) is multiplied by a lighting cosine that
//! is not `N·L` (`R·V`, `N·H`, `N·V`: a cosine of the normal or the view with the light's
//! geometry or the viewer) and that no `pow` made a highlight. The lecture's diffuse term is
//! `kd·I·max(0, N·vL)`: with `R·V` the "diffuse" light is a second, broad highlight that moves
//! with the camera.

use super::analysis::events::EventKind;
use super::{Finding, RuleCx, FORMULA};
use crate::diagnostics::Diagnostic;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut seen = Vec::new();
    for e in cx.live_events("diffuse-cosine") {
        let EventKind::DiffuseCosine { cosine } = &e.kind else {
            continue;
        };
        if seen.contains(&cosine.span) {
            continue;
        }
        seen.push(cosine.span.clone());
        let c = cx.quoted(cosine, "this cosine");
        let mut d = Diagnostic::warning(
            "diffuse-cosine",
            format!("the diffuse term is scaled by {c}, which is not the cosine of the normal and the light direction"),
        );
        d = cx.at(
            d,
            cosine,
            "not N·L: a cosine of other vectors (R·V, N·H or N·V)",
        );
        d = cx.label(d, &e.site, "multiplied by the diffuse colour here");
        d = d
            .with_note(format!("why it matters: the lecture's diffuse term is kd·I·max(0, N·vL) ({FORMULA}); with another cosine the diffuse light moves with the camera or becomes a second highlight"))
            .with_help("use the normal and the direction towards the light: `max(dot(N, L), 0.0)`");
        out.push(Finding::new(
            d,
            "dataflow: Kd is multiplied by a lighting cosine of other vectors than N and L, not raised to a power",
        ));
    }
    out
}
