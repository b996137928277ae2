//! `unclamped-pow`: `pow(x, n)` whose base can be negative.
//!
//! In: the analysis. Out: one warning per `pow` call whose result reaches an output while its
//! base's interval includes negative values (`pow(dot(R, V), Ns)`: a cosine of unit vectors is in
//! [-1, 1]). A base clamped by `max`, `clamp`, `abs`, or guarded by an `if (d > 0.0)` or a
//! `select(.., d > 0.0)` is not negative.

use super::analysis::events::EventKind;
use super::{Finding, RuleCx, FORMULA};
use crate::diagnostics::Diagnostic;

pub(crate) fn range_words(lo: f64, hi: f64) -> String {
    let b = |x: f64| {
        if x.is_infinite() {
            if x < 0.0 {
                "-inf".into()
            } else {
                "inf".into()
            }
        } else {
            format!("{x}")
        }
    };
    format!("[{}, {}]", b(lo), b(hi))
}

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let mut out = Vec::new();
    for e in cx.live_events("unclamped-pow") {
        let EventKind::UnclampedPow { base, base_range } = &e.kind else {
            continue;
        };
        let call = cx.quoted(&e.site, "`pow(...)`");
        let b = cx.quoted(base, "the base");
        let d = Diagnostic::warning(
            "unclamped-pow",
            format!("{call}: the base {b} can be negative"),
        );
        let d = cx.at(d, &e.site, "undefined for a negative base");
        let d = cx.label(
            d,
            base,
            format!(
                "can be negative: in {}",
                range_words(base_range.lo, base_range.hi)
            ),
        );
        let d = d
            .with_note("GLSL and WGSL leave pow(x, y) undefined for x < 0 (lavapipe returns NaN): pixels facing away from the highlight get NaN, black or garbage")
            .with_note(format!("why it matters: the lecture clamps the cosine before the exponent: {FORMULA}"))
            .with_help(format!("clamp the base: `pow(max({}, 0.0), ...)`", cx.text(base)));
        out.push(Finding::new(
            d,
            format!(
                "range analysis: the base of this pow is in {}",
                range_words(base_range.lo, base_range.hi)
            ),
        ));
    }
    out
}
