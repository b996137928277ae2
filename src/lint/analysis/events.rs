//! Events: what the interpreter noticed at one expression, and the program-wide log.
//!
//! In: calls from the interpreter. Out: a deduplicated table of [`Event`]s (one per expression,
//! however often a helper function is inlined) and a [`Log`] of facts that are not dataflow
//! (where `Ks` was read, where a specular value was multiplied by zero). An event is a candidate
//! finding; a rule reports it only when its [`Tag`](super::domain::Tag) reaches an output, so dead
//! code and values that are dropped never produce a finding.

use std::collections::HashMap;

use super::domain::{Iv, Light, Site};
use crate::roles::profile::Space;
use crate::source::Stage;

/// Where a normalize's argument can be zero, by the geometry of the lecture's vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZeroClass {
    /// Always zero (a constant, `L - L`).
    Always,
    /// Zero where the light, the viewer and the normal are in a configuration that is lit and
    /// visible (`L - V` is zero where `L = V`: the centre of the highlight).
    Lit,
    /// Zero only where the surface is not lit (`L + V` is zero where `L = -V`: the light is
    /// behind the surface). Reported only if the NaN is not clamped away before the output.
    Unlit,
}

/// Which operation mixed spaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MixOp {
    /// `a + b`, `a - b`, `dot`, `distance`, `reflect`, `cross`...
    Combine,
    /// A matrix applied to a vector of another space (`viewMatrix * objectPos`).
    Apply,
    /// Two matrices that do not chain (`worldMatrix * viewMatrix`).
    Chain,
    /// A position transformed without its translation (`vec4(p, 0.0)`, `mat3(viewMatrix) * p`).
    PointAsDirection,
    /// A direction transformed with the translation (`vec4(d, 1.0)`).
    DirectionAsPoint,
    /// A world-space position normalized as the direction to the viewer (`normalize(-P)`): the
    /// camera sits at the origin only in view space.
    EyeAtOrigin,
}

#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    /// `pow(x, n)` with `x` possibly negative.
    UnclampedPow { base: Site, base_range: Iv },
    /// `pow(x, n)` with `x` possibly 0 and `n` possibly <= 0. `shader_fault`: still so with valid
    /// material data (`Ns > 0`), i.e. the shader makes the exponent <= 0; otherwise only an
    /// `Ns 0` material reaches it.
    PowZeroExponent {
        base: Site,
        exponent: Site,
        exponent_range: Iv,
        shader_fault: bool,
    },
    /// `dot(N, L)` that can be negative and is not clamped before it is added to other light.
    UnclampedDiffuse { light: Light },
    /// A light's position used as the direction towards it (`dot(N, normalize(lightPos))`).
    PositionAsDirection { light: Light, operand: Site },
    /// `Kd` scaled by a lighting cosine of other vectors than the normal and the light
    /// direction (`R·V`, `N·V`, `N·H`), not raised to a power.
    DiffuseCosine { cosine: Site },
    /// A directional light's travel direction used as the direction towards it (`dot(N,
    /// dirLightDir)`): the lit side faces away from the light.
    LightDirectionSign { operand: Site },
    /// A highlight (`pow(x, Ns)`) whose base is a cosine of other vectors than `vR·vE` or
    /// `N·vH`. `dir_light`: the base reads the directional light's direction.
    SpecularVectors {
        base: Site,
        pair: SpecPair,
        dir_light: bool,
    },
    /// A normal or direction of non-unit length used in a cosine.
    UnnormalizedNormal {
        operand: Site,
        /// Where it lost its unit length (the fragment input, the matrix multiply).
        origin: Site,
        interpolated: bool,
    },
    /// A normal multiplied by a matrix that is not a normal matrix.
    NormalMatrix { matrix: Site, world: bool },
    MixedSpaces {
        left: (Space, Site),
        right: (Space, Site),
        op: MixOp,
    },
    ZeroNormalize {
        class: ZeroClass,
        what: String,
        /// The vector adds the directional light's travel direction (`-vL`): where
        /// `light-direction-sign` reports that, this is the same mistake.
        travel_dir: bool,
    },
}

impl EventKind {
    pub fn code(&self) -> &'static str {
        match self {
            EventKind::UnclampedPow { .. } => "unclamped-pow",
            EventKind::PowZeroExponent { .. } => "pow-zero-exponent",
            EventKind::UnclampedDiffuse { .. } => "unclamped-diffuse",
            EventKind::DiffuseCosine { .. } => "diffuse-cosine",
            EventKind::PositionAsDirection { .. } => "light-position-as-direction",
            EventKind::LightDirectionSign { .. } => "light-direction-sign",
            EventKind::SpecularVectors { .. } => "specular-vectors",
            EventKind::UnnormalizedNormal { .. } => "unnormalized-normal",
            EventKind::NormalMatrix { .. } => "normal-matrix",
            EventKind::MixedSpaces { .. } => "mixed-spaces",
            EventKind::ZeroNormalize { .. } => "zero-normalize",
        }
    }
    pub fn class(&self) -> TagClass {
        match self {
            EventKind::UnclampedPow { .. } | EventKind::PowZeroExponent { .. } => TagClass::Nan,
            EventKind::ZeroNormalize {
                class: ZeroClass::Unlit,
                ..
            } => TagClass::MaskableNan,
            EventKind::UnclampedDiffuse { .. } => TagClass::Magnitude,
            _ => TagClass::Error,
        }
    }
}

/// The vectors of a cosine that cannot be a highlight's base.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpecPair {
    /// `N·vL`: the diffuse cosine, which does not move with the viewer.
    NormalLight = 1,
    /// `vL·vE`.
    LightEye,
    /// `vR·vE` with `vR` pointing the wrong way: `reflect(vL, N)` for `reflect(-vL, N)`.
    MirrorSign,
    /// The mirror direction with the light or the normal (`vR·vL`, `vR·N`).
    MirrorOther,
    /// A position (not a direction from the surface point) in world or object space.
    Point,
}

impl SpecPair {
    const ALL: [SpecPair; 5] = [
        SpecPair::NormalLight,
        SpecPair::LightEye,
        SpecPair::MirrorSign,
        SpecPair::MirrorOther,
        SpecPair::Point,
    ];
    pub fn bits(self) -> u64 {
        (self as u64) << super::domain::dep::SPEC_PAIR_SHIFT
    }
    /// The pair a value's dependency bits carry, if one (two joined cosines of different
    /// pairs carry none that can be named).
    pub fn of(deps: u64) -> Option<SpecPair> {
        let code = (deps & super::domain::dep::SPEC_PAIR) >> super::domain::dep::SPEC_PAIR_SHIFT;
        Self::ALL.into_iter().find(|p| *p as u64 == code)
    }
    /// What the cosine is, in the lecture's words.
    pub fn words(self) -> &'static str {
        match self {
            SpecPair::NormalLight => "the cosine of the normal and the light direction (N·vL, the diffuse cosine)",
            SpecPair::LightEye => "the cosine of the light direction and the direction to the viewer (vL·vE)",
            SpecPair::MirrorSign => "the cosine of the viewer and a reflection vector that points the wrong way (reflect(vL, N) for reflect(-vL, N))",
            SpecPair::MirrorOther => "the cosine of the reflection vector and the light or the normal (vR·vL or vR·N)",
            SpecPair::Point => "a cosine with a position in world or object space, not a direction from the surface point",
        }
    }
}

/// How a tag travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TagClass {
    /// A possibly negative cosine: gone once the value is proven >= 0 (unless committed), not
    /// carried into new geometric quantities (`dot`, `normalize`, comparisons).
    Magnitude,
    /// A possible NaN or Inf: carried everywhere, even through a multiplication by zero.
    Nan,
    /// A NaN that `max`, `min`, `clamp`, `step`, `smoothstep` and comparisons remove (every
    /// implementation we know returns the non-NaN operand; lavapipe's `maxnum` does).
    MaskableNan,
    /// A wrong value: carried everywhere, also into the branches it decides.
    Error,
}

#[derive(Debug, Clone)]
pub struct Event {
    pub kind: EventKind,
    pub site: Site,
    pub stage: Stage,
}

/// Identifies an expression of a function of a unit, so an inlined helper's events merge.
pub(crate) type EventKey = (&'static str, usize, u32, usize);

#[derive(Debug, Default)]
pub(crate) struct Events {
    pub list: Vec<Event>,
    index: HashMap<EventKey, u32>,
}

impl Events {
    pub fn add(&mut self, key: EventKey, make: impl FnOnce() -> Event) -> u32 {
        if let Some(i) = self.index.get(&key) {
            return *i;
        }
        let id = self.list.len() as u32;
        self.list.push(make());
        self.index.insert(key, id);
        id
    }
    pub fn class(&self, id: u32) -> TagClass {
        self.list
            .get(id as usize)
            .map_or(TagClass::Error, |e| e.kind.class())
    }
}

/// Facts gathered on the way that are not carried by values.
#[derive(Debug, Default)]
pub struct Log {
    /// Loads of `Ks`, with the stage.
    pub ks_reads: Vec<(Site, Stage)>,
    /// `pow` calls that compute a highlight.
    pub specular_pows: Vec<(Site, Stage)>,
    /// Where a value carrying a specular term was multiplied by zero.
    pub zeroed_specular: Vec<Site>,
    /// Calls of a function named like `specular` that returned a constant zero.
    pub zero_specular_calls: Vec<(Site, String)>,
    /// The first cosine of a normal and a light direction, per stage.
    pub first_cosine: Vec<(Stage, Site)>,
    /// Uniform roles the program declares, with the declaration.
    pub declared: Vec<(
        crate::roles::profile::Quantity,
        String,
        Option<crate::diagnostics::Span>,
    )>,
}
