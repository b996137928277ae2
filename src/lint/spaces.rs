//! `mixed-spaces`: vectors from different coordinate spaces combined.
//!
//! In: the analysis. Out: one warning per pair of spaces and operation kind (the first site is the
//! primary, later sites are labels). Spaces come from the binding profile
//! ([`Quantity::space`](crate::roles::profile::Quantity::space)): light positions and directions
//! and `cameraPos` are world space; `worldMatrix` maps object to world, `viewMatrix` world to
//! view, `projMatrix` view to clip, `MVP` object to clip, `normalMatrix` object normals to view.
//! They flow through matrix products, so `viewMatrix * vec4(pointLightPos, 1.0)` is view space and
//! `lightPos - iPosView` mixes world with view. Three shapes: two vectors of different spaces
//! combined (`+`, `-`, `dot`, `distance`, `reflect`, `cross`), a matrix applied to a vector of
//! the wrong space (`viewMatrix * vec4(Position, 1.0)` skips the world matrix), two matrices that
//! do not chain (`worldMatrix * viewMatrix`).

use std::collections::BTreeMap;

use super::analysis::events::{EventKind, MixOp};
use super::{Finding, RuleCx};
use crate::diagnostics::Diagnostic;
use crate::roles::profile::Space;

fn fix_op(op: MixOp, a: Space, b: Space) -> String {
    match op {
        MixOp::PointAsDirection => {
            "transform positions with w = 1: `(viewMatrix * vec4(pointLightPos, 1.0)).xyz`".into()
        }
        MixOp::DirectionAsPoint => {
            "transform directions with w = 0: `(viewMatrix * vec4(-dirLightDir, 0.0)).xyz`".into()
        }
        MixOp::EyeAtOrigin => {
            "in world space the direction to the viewer is `normalize(cameraPos - P)`".into()
        }
        _ => fix(a, b),
    }
}

fn fix(a: Space, b: Space) -> String {
    match (a, b) {
        (Space::World, Space::View) | (Space::View, Space::World) => "bring the world-space vector to view space: `(viewMatrix * vec4(p, 1.0)).xyz` for a point, `(viewMatrix * vec4(d, 0.0)).xyz` for a direction; or do all the lighting in world space (world-space position and normal, `cameraPos` for the viewer)".into(),
        (Space::Object, _) | (_, Space::Object) => "transform the object-space vector first: `worldMatrix * vec4(Position, 1.0)` to world space, then `viewMatrix` to view space; normals through the normal matrix".into(),
        _ => "compute lighting in one space (view or world); clip space (`gl_Position`, `projMatrix`) is for the rasterizer only".into(),
    }
}

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    // Group by (op, spaces): one wrong uniform used in three places is one finding.
    let mut groups: BTreeMap<(u8, Space, Space), Vec<&super::analysis::events::Event>> =
        BTreeMap::new();
    for e in cx.live_events("mixed-spaces") {
        let EventKind::MixedSpaces { left, right, op } = &e.kind else {
            continue;
        };
        let (a, b) = if left.0 <= right.0 {
            (left.0, right.0)
        } else {
            (right.0, left.0)
        };
        if cx.object_is_world && (a, b) == (Space::Object, Space::World) {
            continue;
        }
        groups.entry((*op as u8, a, b)).or_default().push(e);
    }
    let mut out = Vec::new();
    for events in groups.values() {
        let e = events[0];
        let EventKind::MixedSpaces { left, right, op } = &e.kind else {
            continue;
        };
        let (l, r) = (
            cx.quoted(&left.1, "a vector"),
            cx.quoted(&right.1, "a vector"),
        );
        let here = cx.quoted(&e.site, "this expression");
        let (message, primary, ll, rl) = match op {
            MixOp::Combine => (
                format!("{here} combines a {}-space vector with a {}-space vector", left.0.name(), right.0.name()),
                "the spaces differ".to_string(),
                format!("{} space", left.0.name()),
                format!("{} space", right.0.name()),
            ),
            MixOp::Apply => (
                format!("{r} takes {}-space vectors, but {l} is in {} space", right.0.name(), left.0.name()),
                "the matrix is applied to a vector of another space".to_string(),
                format!("{} space", left.0.name()),
                format!("expects {} space", right.0.name()),
            ),
            MixOp::PointAsDirection => (
                format!("{l} is a position, but it goes through {r} without the translation (w = 0 or a 3x3 matrix): it does not land in {} space", right.0.name()),
                "the translation is dropped".to_string(),
                "a position".to_string(),
                "its translation is lost".to_string(),
            ),
            MixOp::DirectionAsPoint => (
                format!("{l} is a direction, but it goes through {r} with w = 1: the translation is added to it"),
                "a direction picks up the translation".to_string(),
                "a direction".to_string(),
                format!("translates {} space", right.0.name()),
            ),
            MixOp::EyeAtOrigin => (
                format!("{here} takes the {} origin for the camera: `-P` points to the viewer only in view space", left.0.name()),
                "not the direction to the viewer".to_string(),
                format!("a {}-space position", left.0.name()),
                String::new(),
            ),
            MixOp::Chain => (
                format!("{here}: the matrices do not chain ({l} takes {}-space vectors, {r} gives {}-space ones)", left.0.name(), right.0.name()),
                "applied in the wrong order?".to_string(),
                format!("takes {} space", left.0.name()),
                format!("gives {} space", right.0.name()),
            ),
        };
        let mut d = Diagnostic::warning("mixed-spaces", message);
        d = cx.at(d, &e.site, primary);
        d = cx.label(d, &left.1, ll);
        if !rl.is_empty() {
            d = cx.label(d, &right.1, rl);
        }
        for other in &events[1..] {
            d = cx.label(d, &other.site, "the same mix-up here");
        }
        d = d
            .with_note("why it matters: the lecture: lighting can be computed in any coordinate space, but “all objects should use the SAME coordinate space”; the course's host passes light positions and directions and `cameraPos` in world space and `normalMatrix` maps normals to view space")
            .with_help(fix_op(*op, left.0, right.0));
        out.push(Finding::new(
            d,
            format!(
                "space analysis (binding profile roles through the matrix products): {} space meets {} space",
                left.0.name(),
                right.0.name()
            ),
        ));
    }
    out
}
