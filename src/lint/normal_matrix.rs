//! `normal-matrix`: a normal transformed by the world, view × world or MVP matrix.
//!
//! In: the analysis. Out: one warning per multiply whose result reaches an output. A matrix maps
//! normals correctly when it is an inverse transpose (`normalMatrix`, `transpose(inverse(M))`,
//! `n * inverse(M)`) or rigid (the view matrix alone); anything that includes the world matrix's
//! scale or a projection does not.

use super::analysis::events::EventKind;
use super::{Finding, RuleCx};
use crate::diagnostics::Diagnostic;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let mut out = Vec::new();
    for e in cx.live_events("normal-matrix") {
        let EventKind::NormalMatrix { matrix, world } = &e.kind else {
            continue;
        };
        let m = cx.quoted(matrix, "a matrix");
        let d = Diagnostic::warning(
            "normal-matrix",
            format!("a normal is transformed by {m} instead of the normal matrix"),
        );
        let d = cx.at(
            d,
            &e.site,
            "the normal is no longer perpendicular to the surface under a non-uniform scale",
        );
        let d = cx.label(
            d,
            matrix,
            if *world {
                "includes the object's scale"
            } else {
                "not an inverse transpose"
            },
        );
        let d = d
            .with_note("why it matters: the lecture derives the normal matrix as (M⁻¹)ᵀ: “if there is a non-uniform scaling, the matrix for transforming normal should be different”; the course's host passes normalMatrix = transpose(inverse(view × world))")
            .with_help("use `normalMatrix` (to view space), or `transpose(inverse(mat3(worldMatrix)))` for world-space lighting");
        out.push(Finding::new(
            d,
            "space analysis: a normal goes through a matrix that is neither an inverse transpose nor rigid",
        ));
    }
    out
}
