//! `shading-stage` (a note): where lighting is computed.
//!
//! In: the analysis. Out: one note per lit program: lighting computed in the vertex stage and
//! interpolated is Gouraud shading; computed per fragment, Phong shading; or both. "Lighting" is a
//! cosine of a normal and a light direction that reaches the output.

use super::analysis::domain::dep;
use super::{Finding, RuleCx};
use crate::diagnostics::Diagnostic;
use crate::source::Stage;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let deps = cx.analysis.sink_deps();
    let (v, f) = (deps & dep::LIT_VERTEX != 0, deps & dep::LIT_FRAGMENT != 0);
    let (message, stage) = match (v, f) {
        (true, false) => ("lighting is computed per vertex (Gouraud shading): the fragment stage interpolates the colour", Stage::Vertex),
        (false, true) => ("lighting is computed per fragment (Phong shading): the vertex stage passes the geometry", Stage::Fragment),
        (true, true) => ("lighting is computed in both stages: part per vertex (Gouraud), part per fragment (Phong shading)", Stage::Vertex),
        (false, false) => return Vec::new(),
    };
    let site = cx
        .analysis
        .log
        .first_cosine
        .iter()
        .find(|(s, _)| *s == stage)
        .map(|(_, site)| site.clone());
    let mut d = Diagnostic::note("shading-stage", message);
    if let Some(site) = &site {
        d = cx.at(
            d,
            site,
            "the first cosine of the normal and a light direction",
        );
    }
    if v && f {
        if let Some((_, s)) = cx
            .analysis
            .log
            .first_cosine
            .iter()
            .find(|(s, _)| *s == Stage::Fragment)
        {
            d = cx.label(d, s, "and per fragment here");
        }
    }
    let d = d.with_note("the lecture: Gouraud shading computes lighting at the vertices and interpolates the colour; Phong shading interpolates the normal and computes lighting per fragment");
    vec![Finding::new(
        d,
        format!(
            "dataflow: the output depends on a lighting cosine computed in the {} stage{}",
            if v { "vertex" } else { "fragment" },
            if v && f {
                " and in the fragment stage"
            } else {
                ""
            }
        ),
    )]
}
