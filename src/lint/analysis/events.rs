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
    UnclampedPow {
        base: Site,
        base_range: Iv,
    },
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
    UnclampedDiffuse {
        light: Light,
    },
    /// A light's position used as the direction towards it (`dot(N, normalize(lightPos))`).
    PositionAsDirection {
        light: Light,
        operand: Site,
    },
    /// `Kd` scaled by a lighting cosine of other vectors than the normal and the light
    /// direction (`R·V`, `N·V`, `N·H`), not raised to a power.
    DiffuseCosine {
        cosine: Site,
    },
    /// A normal or direction of non-unit length used in a cosine.
    UnnormalizedNormal {
        operand: Site,
        /// Where it lost its unit length (the fragment input, the matrix multiply).
        origin: Site,
        interpolated: bool,
    },
    /// A normal multiplied by a matrix that is not a normal matrix.
    NormalMatrix {
        matrix: Site,
        world: bool,
    },
    MixedSpaces {
        left: (Space, Site),
        right: (Space, Site),
        op: MixOp,
    },
    ZeroNormalize {
        class: ZeroClass,
        what: String,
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
pub type EventKey = (&'static str, usize, u32, usize);

#[derive(Debug, Default)]
pub struct Events {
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
