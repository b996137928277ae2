//! `pow-zero-exponent`: `pow(0, y)` with `y <= 0` is reachable.
//!
//! In: the analysis. Out: per `pow` call whose result reaches an output, whose base can be 0 and
//! whose exponent can be <= 0 (and whose base cannot be negative: that is `unclamped-pow`):
//! - a **warning** when the exponent can be <= 0 even with valid material data (`Ns > 0`):
//!   a constant 0, `Ns - 1.0`, an exponent the shader computes;
//! - a **note** when only an `Ns 0` material reaches it. `pow(max(0.0, d), Ns)` is the lecture's
//!   formula and right for every `Ns > 0`, so it is no lint on a correct program; but real MTL
//!   files contain `Ns 0`, where it is undefined (lavapipe: NaN on every unlit pixel), so the note
//!   says how to guard it. A guarded shader (`max(Ns, 1e-4)`, or `d > 0.0 ? pow(d, Ns) : 0.0`)
//!   gets no note.

use super::analysis::events::EventKind;
use super::pow::range_words as words;
use super::{Finding, RuleCx};
use crate::diagnostics::Diagnostic;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut noted = false;
    for e in cx.live_events("pow-zero-exponent") {
        let EventKind::PowZeroExponent {
            base,
            exponent,
            exponent_range,
            shader_fault,
        } = &e.kind
        else {
            continue;
        };
        let call = cx.quoted(&e.site, "`pow(...)`");
        let x = cx.quoted(exponent, "the exponent");
        let guard = format!(
            "guard it: `pow({}, max({}, 1e-4))`, or compute the term only where the base is positive",
            if cx.text(base).is_empty() { "x".into() } else { cx.text(base) },
            if cx.text(exponent).is_empty() { "Ns".into() } else { cx.text(exponent) }
        );
        if *shader_fault {
            let d = Diagnostic::warning(
                "pow-zero-exponent",
                format!("{call}: the exponent {x} can be 0 or negative where the base is 0"),
            );
            let d = cx.at(d, &e.site, "pow(0, y) is undefined for y <= 0");
            let d = cx.label(
                d,
                exponent,
                format!(
                    "in {} even for a valid material",
                    words(exponent_range.lo, exponent_range.hi)
                ),
            );
            let d = cx.label(d, base, "can be 0");
            let d = d
                .with_note("GLSL and WGSL leave pow(x, y) undefined for x = 0, y <= 0 (implementations return 1, 0, NaN or inf)")
                .with_note("why it matters: the exponent is the lecture's shininess n; it is positive for every material")
                .with_help(guard);
            out.push(Finding::new(
                d,
                format!(
                    "range analysis: base can be 0, exponent in {} with Ns > 0",
                    words(exponent_range.lo, exponent_range.hi)
                ),
            ));
        } else if !noted {
            // One note per program: the same advice holds for every such call.
            noted = true;
            let d = Diagnostic::note(
                "pow-zero-exponent",
                format!("{call} is undefined where the base is 0 if a material has `Ns 0`"),
            );
            let d = cx.at(d, &e.site, "pow(0, 0) is reachable with Ns = 0");
            let d = d
                .with_note("real MTL files contain `Ns 0`; GLSL and WGSL leave pow(0, 0) undefined (implementations return 1, 0 or NaN) on every pixel where the cosine is clamped to 0, while the lecture's max(0, cos)^0 is 1")
                .with_note("this is a note, not a lint: the lecture's formula has this form and is right for every Ns > 0")
                .with_help(guard);
            out.push(Finding::new(
                d,
                "range analysis: the base can be 0 and the exponent is Ns, in [0, inf)",
            ));
        }
    }
    out
}
