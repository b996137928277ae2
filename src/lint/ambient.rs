//! `missing-ambient`: the program declares an ambient quantity (the material's `Ka`, the ambient
//! light, a light's own ambient colour), lights the surface, and no ambient quantity reaches the
//! output.
//!
//! In: the analysis (its roles come from the roles stage, so `material.ambient`,
//! `u_ambientColor` and `La` count as `Ka` does). Out: at most one warning per program. Rule: a
//! sink depends on a lighting cosine, the program declares one of `Ka`, `ambient`,
//! `light_ambient`, and no sink depends on any of them: the ambient term was declared and never
//! added (or computed and dropped). A program that declares no ambient quantity is not blamed:
//! the lecture's model has one, but an unlit colour without it is a choice, not a slip.

use super::analysis::domain::dep;
use super::{Finding, RuleCx, FORMULA};
use crate::diagnostics::Diagnostic;
use crate::roles::profile::Quantity;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let a = cx.analysis;
    let lit = dep::LIT_VERTEX | dep::LIT_FRAGMENT;
    let Some(sink) = a.sinks.iter().find(|s| s.val.deps & lit != 0) else {
        return Vec::new();
    };
    let ambient = [Quantity::Ka, Quantity::Ambient, Quantity::LightAmbient];
    let declared: Vec<_> = a
        .log
        .declared
        .iter()
        .filter(|(q, _, _)| ambient.contains(q))
        .collect();
    if declared.is_empty() {
        return Vec::new();
    }
    let bits = ambient.iter().fold(0, |b, q| b | dep::q(*q));
    if a.sinks.iter().any(|s| s.val.deps & bits != 0) {
        return Vec::new();
    }
    let mut d = Diagnostic::warning(
        "missing-ambient",
        format!("no ambient term reaches {}", sink.display()),
    );
    let primary = "the lit colour written here has no ambient term";
    d = match &sink.val.at {
        Some(s) => cx.at(d, s, primary),
        None => d.in_file(cx.program.units[sink.unit].file),
    };
    for (_, name, span) in &declared {
        if let Some(span) = span {
            d = d.with_label(
                span.clone(),
                format!("`{name}` is declared but does not reach the output"),
            );
        }
    }
    let names: Vec<&str> = declared.iter().map(|(_, n, _)| n.as_str()).collect();
    d = d
        .with_note(format!(
            "why it matters: the lecture's model is {FORMULA}; without the ka·Ia term the side facing away from every light is black"
        ))
        .with_help(format!(
            "add the ambient term to the colour once: `{} * ...` (the material's ambient times the ambient light)",
            names[0]
        ));
    vec![Finding::new(
        d,
        format!(
            "dataflow: {} depends on the lights and the normal but on none of {}",
            sink.display(),
            names.join(", ")
        ),
    )]
}
