//! `unclamped-diffuse`: a cosine `N·L` of the normal and a light direction used without
//! `max(0, ...)`.
//!
//! In: the analysis. Out: one warning per such `dot` whose possibly negative value reaches an
//! output. A cosine is fine once it is proven >= 0 (`max`, `clamp`, `if (NdotL > 0.0)`, the
//! half-Lambert `0.5 * d + 0.5`); it is not fine once it has been added to other light while
//! negative, even if the sum is clamped later (`clamp(ambient + Kd * dot(N, L), 0, 1)` still
//! darkens the ambient term on the dark side). The Phong reflection vector's `2 * dot(N, L) * N`
//! is geometry, not light: a cosine stops counting once it goes into a new vector.

use super::analysis::events::EventKind;
use super::{Finding, RuleCx, FORMULA};
use crate::diagnostics::Diagnostic;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let mut out = Vec::new();
    for e in cx.live_events("unclamped-diffuse") {
        let EventKind::UnclampedDiffuse { light } = &e.kind else {
            continue;
        };
        let dot = cx.quoted(&e.site, "`dot(N, L)`");
        let d = Diagnostic::warning(
            "unclamped-diffuse",
            format!("{dot} is used without `max(0, ...)`: on the side facing away from the {} light it subtracts light", light.name()),
        );
        let d = cx.at(
            d,
            &e.site,
            "negative where the surface faces away from the light",
        );
        let d = d
            .with_note(format!("why it matters: the lecture's diffuse term is Ld = kd·I·max(0, N·vL) ({FORMULA}); a negative cosine darkens the ambient term and the other lights"))
            .with_help(format!("clamp it: `max({}, 0.0)`", if cx.text(&e.site).is_empty() { "dot(N, L)".into() } else { cx.text(&e.site) }));
        out.push(Finding::new(
            d,
            "range analysis: this cosine is in [-1, 1] and reaches the output unclamped",
        ));
    }
    out
}
