//! Lighting lints: the classic homework mistakes, found in naga's IR, with evidence.
//!
//! In: a validated [`Program`], its [`SourceDb`] and the binding [`Profile`] (which uniform is
//! which scene quantity, so which coordinate space it lives in). Out: [`Finding`]s: a
//! [`Diagnostic`] with a stable code, a span in the student's file, why it matters (the lecture's
//! formula) and a fix, plus the [`Evidence`] that found it.
//!
//! Rules (one file each; `docs/lint.md` has the details and the measured precision and recall):
//! `missing-specular`, `unclamped-pow`, `pow-zero-exponent`, `unclamped-diffuse`,
//! `unnormalized-normal`, `normal-matrix`, `missing-attenuation`, `mixed-spaces`,
//! `zero-normalize` (warnings, `pow-zero-exponent` a note when only an `Ns 0` material reaches it)
//! and the note `shading-stage`. Every rule reads one [`analysis::Analysis`]: an abstract
//! interpretation of the vertex then the fragment stage, whose events count only when they reach
//! an output, so dead code and dropped values are never reported.
//!
//! Every finding carries the [`Evidence`] that found it: [`Evidence::Static`] from the analysis,
//! and unless `static_only`, [`Evidence::Probe`] from the render probes ([`probe`]: perturb `Ks`,
//! `Ns`, the light's distance, the camera, a non-uniform scale and compare images), added to the
//! static finding of the same code or, when the analysis missed it, as a finding of their own.

mod ambient;
pub mod analysis;
mod attenuation;
mod cone_units;
mod diffuse;
mod diffuse_cosine;
mod light_direction_sign;
mod normal_matrix;
mod position_direction;
mod pow;
mod pow_zero;
pub mod probe;
pub mod sarif;
mod spaces;
mod specular;
mod specular_vectors;
mod stage;
mod unnormalized;
mod zero_normalize;

use std::collections::BTreeSet;

use crate::diagnostics::{Diagnostic, Severity, SourceDb, Span};
use crate::front::Program;
use crate::roles::profile::Profile;
use analysis::domain::Site;
use analysis::Analysis;

/// How a finding was established.
#[derive(Debug, Clone, PartialEq)]
pub enum Evidence {
    /// From the IR alone: what the dataflow, space and range analysis proved.
    Static(StaticEvidence),
    /// From rendering: a quantity was perturbed and the images compared.
    Probe(ProbeEvidence),
}

#[derive(Debug, Clone, PartialEq)]
pub struct StaticEvidence {
    /// One line: what was proven ("`Ks` does not reach `FragColor`").
    pub summary: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ProbeEvidence {
    /// What was perturbed ("Ks 0.6 -> 0", "light moved twice as far").
    pub perturbation: String,
    /// How much the image changed (mean FLIP).
    pub change: f64,
    /// One line for people.
    pub summary: String,
}

impl Evidence {
    pub fn kind(&self) -> &'static str {
        match self {
            Evidence::Static(_) => "static",
            Evidence::Probe(_) => "probe",
        }
    }
    pub fn summary(&self) -> &str {
        match self {
            Evidence::Static(s) => &s.summary,
            Evidence::Probe(p) => &p.summary,
        }
    }
}

/// One lint finding.
#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    pub diagnostic: Diagnostic,
    pub evidence: Vec<Evidence>,
}

impl Finding {
    fn new(diagnostic: Diagnostic, summary: impl Into<String>) -> Finding {
        Finding {
            diagnostic,
            evidence: vec![Evidence::Static(StaticEvidence {
                summary: summary.into(),
            })],
        }
    }
    pub fn code(&self) -> &'static str {
        self.diagnostic.code
    }
    pub(crate) fn add_evidence(&mut self, e: Evidence) {
        self.evidence.push(e);
    }
    /// The diagnostic with one note per piece of evidence.
    pub(crate) fn to_diagnostic(&self) -> Diagnostic {
        let mut d = self.diagnostic.clone();
        for e in &self.evidence {
            d = d.with_note(format!("evidence ({}): {}", e.kind(), e.summary()));
        }
        d
    }
}

/// A lint rule, for documentation and SARIF.
#[derive(Debug, Clone, Copy)]
pub struct Rule {
    pub code: &'static str,
    pub summary: &'static str,
    pub help: &'static str,
}

pub const RULES: &[Rule] = &[
    Rule {
        code: "missing-specular",
        summary: "No specular term reaches the output (never read, constant zero, dropped or multiplied by zero).",
        help: "Add ks * I * max(0, V.R)^n (Blinn-Phong: max(0, N.H)^n) for every light to the output colour.",
    },
    Rule {
        code: "missing-ambient",
        summary: "An ambient quantity (Ka, the ambient light, a light's ambient colour) is declared, but no ambient term reaches the output.",
        help: "Add the ambient term once: Ka * ambientLight (LearnOpenGL: light.ambient * material.ambient).",
    },
    Rule {
        code: "spot-cone-units",
        summary: "A spot cone angle in the wrong unit: the cosine of a cosine, cos of degrees, a cosine compared with degrees, radians of radians.",
        help: "Compare cosines: dot(-L, D) > cos(radians(angleInDegrees)).",
    },
    Rule {
        code: "unclamped-pow",
        summary: "pow(x, n) where x can be negative: undefined in GLSL and WGSL (NaN on lavapipe).",
        help: "Clamp the base: pow(max(dot(R, V), 0.0), Ns).",
    },
    Rule {
        code: "pow-zero-exponent",
        summary: "pow(0, y) with y <= 0 is reachable: undefined (NaN on lavapipe); real MTL files contain Ns 0.",
        help: "Guard the exponent, pow(x, max(Ns, 1e-4)), or skip the term where the base is 0.",
    },
    Rule {
        code: "diffuse-cosine",
        summary: "The diffuse colour is scaled by a cosine of other vectors than the normal and the light direction (R.V, N.H, N.V).",
        help: "Use max(dot(N, L), 0.0) for the diffuse term.",
    },
    Rule {
        code: "light-position-as-direction",
        summary: "A point or spot light's position used as the direction towards the light (the surface point never subtracted).",
        help: "Use normalize(lightPos - P), with P in the same space.",
    },
    Rule {
        code: "light-direction-sign",
        summary: "A directional light's direction (the way its light travels) used as the direction towards the light.",
        help: "Negate it: L = normalize(-lightDirection).",
    },
    Rule {
        code: "specular-vectors",
        summary: "The specular highlight is raised from a cosine of the wrong vectors (N.L, L.V, a reflection pointing the wrong way, a position).",
        help: "Use pow(max(dot(R, V), 0.0), Ns) with R = reflect(-L, N), or pow(max(dot(N, H), 0.0), Ns) with H = normalize(L + V).",
    },
    Rule {
        code: "unclamped-diffuse",
        summary: "N.L used without max(0, ...): light is subtracted on the side facing away from the light.",
        help: "Use max(dot(N, L), 0.0).",
    },
    Rule {
        code: "unnormalized-normal",
        summary: "An interpolated (or scaled) normal or direction used in a cosine without normalize.",
        help: "Normalize after interpolating: vec3 N = normalize(iNormal).",
    },
    Rule {
        code: "normal-matrix",
        summary: "A normal transformed by the world, view*world or MVP matrix instead of the normal matrix.",
        help: "Use normalMatrix, or transpose(inverse(mat3(worldMatrix))) for world space.",
    },
    Rule {
        code: "missing-attenuation",
        summary: "A point or spot light whose contribution does not fall off with distance.",
        help: "Divide the light's intensity by the squared distance: I / (d * d).",
    },
    Rule {
        code: "mixed-spaces",
        summary: "Vectors from different coordinate spaces combined (world-space light data with view-space positions or normals).",
        help: "Bring every vector to one space: viewMatrix * vec4(p, 1.0) for points, vec4(d, 0.0) for directions.",
    },
    Rule {
        code: "zero-normalize",
        summary: "normalize of a value that can be the zero vector where it matters.",
        help: "Check the signs (H = normalize(L + V) with L towards the light, V towards the viewer), or guard the zero case.",
    },
    Rule {
        code: "shading-stage",
        summary: "Where lighting is computed: per vertex (Gouraud shading) or per fragment (Phong shading).",
        help: "Informational.",
    },
];

/// Whether a code is one of the lighting lints (`check`'s codes are not).
pub fn is_lint_code(code: &str) -> bool {
    RULES.iter().any(|r| r.code == code)
}

/// Whether a diagnostic is a lighting lint that counts as a finding (a warning or an error, not
/// an informational note).
pub fn is_lint_finding(d: &Diagnostic) -> bool {
    is_lint_code(d.code) && d.severity >= Severity::Warning
}

#[derive(Debug, Clone, Default)]
pub struct LintOptions {
    /// Static evidence only (no render probes; see [`probe`]'s module doc for what they do).
    pub static_only: bool,
}

/// What the rules read.
pub(crate) struct RuleCx<'a> {
    pub db: &'a SourceDb,
    pub program: &'a Program,
    pub analysis: &'a Analysis,
    pub live: BTreeSet<u32>,
    /// The program reads no model matrix (an MVP alone): its host's model matrix is the
    /// identity, so object space is world space.
    pub object_is_world: bool,
}

impl RuleCx<'_> {
    /// The events of one code that reach an output.
    fn live_events(&self, code: &str) -> Vec<&analysis::events::Event> {
        self.live
            .iter()
            .filter_map(|i| self.analysis.events.get(*i as usize))
            .filter(|e| e.kind.code() == code)
            .collect()
    }
    /// The text at a site, on one line.
    fn text(&self, site: &Site) -> String {
        site.span
            .as_ref()
            .map_or(String::new(), |s| self.snippet(s))
    }
    fn snippet(&self, s: &Span) -> String {
        let file = self.db.text(s.file);
        let mut start = s.range.start;
        // naga's span of a member access can start at the `.`: quote the whole access
        // (`material.shininess`, not `.shininess`).
        if file.get(start..).is_some_and(|t| t.starts_with('.')) {
            let before = file.get(..start).unwrap_or("");
            let ident = before
                .char_indices()
                .rev()
                .take_while(|(_, c)| {
                    c.is_ascii_alphanumeric() || matches!(c, '_' | '[' | ']' | '.')
                })
                .last()
                .map_or(start, |(i, _)| i);
            start = ident;
        }
        let t = file.get(start..s.range.end).unwrap_or("");
        let one: String = t.split_whitespace().collect::<Vec<_>>().join(" ");
        if one.chars().count() > 60 {
            format!("{}...", one.chars().take(57).collect::<String>())
        } else {
            one
        }
    }
    /// `code` with backticks, or a fallback when the site has no text.
    fn quoted(&self, site: &Site, fallback: &str) -> String {
        let t = self.text(site);
        if t.is_empty() {
            fallback.to_string()
        } else {
            format!("`{t}`")
        }
    }
    /// Points a diagnostic at a site, or at its unit's file.
    fn at(&self, d: Diagnostic, site: &Site, message: impl Into<String>) -> Diagnostic {
        match &site.span {
            Some(s) => d.with_span(s.clone(), message),
            None => d.in_file(self.program.units[site.unit].file),
        }
    }
    fn label(&self, d: Diagnostic, site: &Site, message: impl Into<String>) -> Diagnostic {
        match &site.span {
            Some(s) if d.primary.as_ref() != Some(s) => d.with_label(s.clone(), message),
            _ => d,
        }
    }
}

/// Lints one program. Findings come sorted by file and position.
pub fn lint(
    db: &SourceDb,
    program: &Program,
    profile: &Profile,
    opts: &LintOptions,
) -> Vec<Finding> {
    lint_with_probes(db, program, profile, opts).0
}

/// [`lint`], plus what the probes did (how many renders; why they stopped, if they did).
pub fn lint_with_probes(
    db: &SourceDb,
    program: &Program,
    profile: &Profile,
    opts: &LintOptions,
) -> (Vec<Finding>, Option<probe::ProbeRun>) {
    // Every rule reads the roles table render binds by, so other courses' names are linted
    // as the course's are.
    let roles = crate::roles::infer(program, profile, crate::roles::Options::ROLES);
    let role_profile = roles.as_profile(profile);
    let profile = &role_profile;
    let started = std::time::Instant::now();
    let analysis = analysis::analyze(db, program, profile);
    let analysis_ms = started.elapsed().as_secs_f64() * 1e3;
    let live = analysis.live();
    let object_is_world = !roles.assigned.iter().any(|a| {
        use crate::roles::Quantity as Q;
        matches!(
            a.quantity,
            Some(Q::World | Q::ModelView | Q::NormalMatrix | Q::WorldNormalMatrix)
        )
    });
    let cx = RuleCx {
        db,
        program,
        analysis: &analysis,
        live,
        object_is_world,
    };
    let mut out = Vec::new();
    out.extend(specular::check(&cx));
    out.extend(ambient::check(&cx));
    out.extend(cone_units::check(&cx, &roles));
    out.extend(pow::check(&cx));
    out.extend(pow_zero::check(&cx));
    out.extend(diffuse::check(&cx));
    out.extend(diffuse_cosine::check(&cx));
    out.extend(position_direction::check(&cx));
    out.extend(light_direction_sign::check(&cx));
    out.extend(specular_vectors::check(&cx));
    out.extend(unnormalized::check(&cx));
    out.extend(normal_matrix::check(&cx));
    out.extend(attenuation::check(&cx));
    out.extend(spaces::check(&cx));
    out.extend(zero_normalize::check(&cx));
    out.extend(stage::check(&cx));
    if analysis.steps > analysis::interp::MAX_STEPS {
        let file = program.units.first().map(|u| u.file);
        let mut d = Diagnostic::note(
            "analysis-budget",
            format!(
                "analysis stopped after {} steps ({analysis_ms:.0} ms): findings may be incomplete",
                analysis::interp::MAX_STEPS
            ),
        );
        if let Some(f) = file {
            d = d.in_file(f);
        }
        out.push(Finding::new(d, "the interpreter's step budget ran out"));
    }
    let run = (!opts.static_only).then(|| {
        if object_is_world {
            // The probe scenes move the object away from the origin (so that world and view
            // space coincide at the baseline camera); a program with no model matrix cannot
            // follow it, and its images would judge the scene, not the program.
            return probe::ProbeRun {
                renders: 0,
                skipped: Some(
                    "the program reads no model matrix, and the probe scenes move the object"
                        .into(),
                ),
            };
        }
        probe::run(program, profile, &roles, &analysis.log.declared, &mut out)
    });
    out.sort_by_key(|f| {
        let p = f.diagnostic.primary.as_ref();
        (
            p.map(|s| s.file),
            p.map(|s| s.range.start),
            f.diagnostic.code,
        )
    });
    (out, run)
}

/// The lecture's formula, quoted in the notes.
pub(crate) const FORMULA: &str =
    "L = ka·Ia + Σ I·(kd·max(0, N·vL) + ks·max(0, vE·vR)^n), or ks·max(0, N·vH)^n for Blinn-Phong";
