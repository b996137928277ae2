//! `missing-attenuation`: a point or spot light whose contribution does not fall off with
//! distance.
//!
//! In: the analysis. Out: one warning per point or spot light some of whose intensity reaches an
//! output without being multiplied by a factor that decreases with its distance (`1 / (d * d)`,
//! `1 / (kc + kl d + kq d²)`, `exp(-k d)`, `max(0, 1 - d / r)`) or divided by one that increases.
//! Distances are `distance(lightPos, P)`, `length(lightPos - P)` and `dot(L, L)` of the unnormalized
//! light vector, in whatever space (`mixed-spaces` judges the space).

use super::analysis::domain::{Light, UNATT};
use super::{Finding, RuleCx};
use crate::diagnostics::Diagnostic;

pub(crate) fn check(cx: &RuleCx<'_>) -> Vec<Finding> {
    let mut out = Vec::new();
    for light in [Light::Point, Light::Spot] {
        let Some(u) = cx
            .analysis
            .sinks
            .iter()
            .flat_map(|s| s.val.lights.iter())
            .find(|u| u.light == light && u.bits & UNATT != 0)
        else {
            continue;
        };
        let sink = cx.analysis.sinks[0].display();
        let intensity = cx.quoted(&u.site, "the light's intensity");
        let d = Diagnostic::warning(
            "missing-attenuation",
            format!(
                "the {} light's contribution does not fall off with distance",
                light.name()
            ),
        );
        let d = cx.at(d, &u.site, format!("reaches {sink} without a 1/d² factor"));
        let d = d
            .with_note("why it matters: the lecture: “lighting attenuation is proportional to the square of the distance between the light and the point”; the course's host and reference use radiance = I / d² (only a directional light has no attenuation)")
            .with_help(format!(
                "divide by the squared distance: `float d = distance(lightPos, P); vec3 radiance = {} / (d * d);`",
                if cx.text(&u.site).is_empty() { "I".to_string() } else { cx.text(&u.site) }
            ));
        out.push(Finding::new(
            d,
            format!("dataflow: {intensity} reaches the output without a factor that decreases with the light's distance"),
        ));
    }
    out
}
