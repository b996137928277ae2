//! `missing-specular`: the program lights the surface, but no specular term reaches the output.
//!
//! In: the analysis. Out: at most one warning per program. Rule: an output depends on a cosine
//! of the normal and a light direction (it is lit) and on no specular evidence: neither `Ks` nor
//! a `pow` of a view-dependent cosine or with `Ns`. That covers `Ks` never read, a `Specular()`
//! that returns a constant zero (the lecture's stub), a specular term computed and dropped, and
//! one multiplied by zero (a zero factor clears what a value depends on). The labels say which.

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
    // Specular evidence: `Ks` itself, or a highlight-shaped `pow`.
    let spec = dep::SPEC | dep::q(Quantity::Ks);
    if a.sinks.iter().any(|s| s.val.deps & spec != 0) {
        return Vec::new();
    }
    let per_vertex = sink.val.deps & dep::LIT_FRAGMENT == 0;
    let site = if per_vertex {
        sink.val.vertex_at.clone().or(sink.val.at.clone())
    } else {
        sink.val.at.clone()
    };
    let mut d = Diagnostic::warning(
        "missing-specular",
        format!("no specular term reaches {}", sink.display()),
    );
    let primary = "the lit colour written here has ambient and diffuse terms only";
    d = match &site {
        Some(s) => cx.at(d, s, primary),
        None => d.in_file(cx.program.units[sink.unit].file),
    };
    let ks = a.log.declared.iter().find(|(q, _, _)| *q == Quantity::Ks);
    let why;
    if let Some((call, name)) = a.log.zero_specular_calls.first() {
        d = cx.label(d, call, format!("`{name}` returns a constant zero"));
        why = format!("`{name}` returns zero");
    } else if let Some(z) = a.log.zeroed_specular.first() {
        d = cx.label(d, z, "the specular term is multiplied by zero here");
        why = "the specular term is multiplied by zero".to_string();
    } else if let Some((p, _)) = a.log.specular_pows.first() {
        d = cx.label(
            d,
            p,
            "a specular term is computed here but never added to the output",
        );
        why = "the specular term is computed but dropped".to_string();
    } else if let Some((r, _)) = a.log.ks_reads.first() {
        d = cx.label(d, r, "`Ks` is read here but does not reach the output");
        why = "`Ks` is read but dropped".to_string();
    } else if let Some((_, name, Some(span))) = ks {
        d = d.with_label(span.clone(), format!("`{name}` is declared but never read"));
        why = format!("`{name}` is never read");
    } else {
        why = "there is no specular term at all".to_string();
    }
    let ks_name = ks.map_or("Ks".to_string(), |(_, n, _)| n.clone());
    d = d
        .with_note(format!(
            "why it matters: the lecture's Phong model is {FORMULA}; without the ks term the object has no highlight"
        ))
        .with_help(format!(
            "add `{ks_name} * I * pow(max(dot(V, R), 0.0), Ns)` (or `pow(max(dot(N, H), 0.0), Ns)` for Blinn-Phong) for every light to the colour"
        ));
    vec![Finding::new(
        d,
        format!(
            "dataflow: {} depends on the lights and the normal but on no specular term ({why})",
            sink.display()
        ),
    )]
}
