//! The abstract values the interpreter computes for every naga expression.
//!
//! In: nothing (pure data and the arithmetic on it). Out: [`Val`] (one scalar, vector or matrix
//! value) and [`Av`] (a value tree: structs, arrays, pointers). A `Val` over-approximates every
//! concrete value the expression can take for every host input the binding profile allows:
//!
//! - two intervals over all components: `lax` (any value the profile's role allows, `Ns` in
//!   `[0, inf)`) and `strict` (valid material data, `Ns > 0`); they differ only through `Ns`;
//! - the coordinate space ([`Sp`]) and, for vectors, a symbolic linear combination ([`Lin`]) of the
//!   lecture's geometric entities (the surface point, light positions, the camera, unit normals
//!   and directions) that tells `L + V` from `L - V`;
//! - what it is built from (`deps`: profile roles, attributes, flags), which light intensities
//!   reach it unattenuated (`lights`), how it grows with a light's distance (`dist`);
//! - the findings in flight (`tags`): an event is reported only if its tag reaches an output.
//!
//! Rules of thumb: operations join what they do not understand (unknown range, no `Lin`), so
//! every fact is either proven or absent; a value known to be zero carries no dependencies.

use std::hash::{Hash, Hasher};

use crate::roles::profile::{Quantity, Space};

/// A closed interval over all components of a value; bounds may be infinite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iv {
    pub lo: f64,
    pub hi: f64,
}

fn fix_lo(x: f64) -> f64 {
    if x.is_nan() {
        f64::NEG_INFINITY
    } else {
        x
    }
}
fn fix_hi(x: f64) -> f64 {
    if x.is_nan() {
        f64::INFINITY
    } else {
        x
    }
}
/// Products where 0 * inf means 0 (a zero factor wins).
fn mul0(a: f64, b: f64) -> f64 {
    if a == 0.0 || b == 0.0 {
        0.0
    } else {
        a * b
    }
}

impl Iv {
    pub const TOP: Iv = Iv {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };
    pub(crate) const NONNEG: Iv = Iv {
        lo: 0.0,
        hi: f64::INFINITY,
    };
    pub(crate) const UNIT: Iv = Iv { lo: -1.0, hi: 1.0 };
    pub(crate) const ZERO_ONE: Iv = Iv { lo: 0.0, hi: 1.0 };

    pub fn new(lo: f64, hi: f64) -> Iv {
        Iv {
            lo: fix_lo(lo.min(hi)),
            hi: fix_hi(hi.max(lo)),
        }
    }
    pub(crate) fn pt(c: f64) -> Iv {
        Iv::new(c, c)
    }
    pub(crate) fn is_zero(self) -> bool {
        self.lo == 0.0 && self.hi == 0.0
    }
    pub(crate) fn is_const(self) -> bool {
        self.lo == self.hi
    }
    pub(crate) fn can_neg(self) -> bool {
        self.lo < 0.0
    }
    pub(crate) fn has_zero(self) -> bool {
        self.lo <= 0.0 && self.hi >= 0.0
    }
    pub fn positive(self) -> bool {
        self.lo > 0.0
    }
    pub fn join(self, o: Iv) -> Iv {
        Iv::new(self.lo.min(o.lo), self.hi.max(o.hi))
    }
    /// The intersection; an empty one (an infeasible branch) keeps `o`.
    pub fn meet(self, o: Iv) -> Iv {
        let lo = self.lo.max(o.lo);
        let hi = self.hi.min(o.hi);
        if lo <= hi {
            Iv { lo, hi }
        } else {
            o
        }
    }

    pub(crate) fn recip(self) -> Iv {
        // 1 / inf is approached, never reached: keep the result off zero.
        let inv = |x: f64, toward: f64| {
            if x.is_infinite() {
                toward
            } else {
                1.0 / x
            }
        };
        if self.lo > 0.0 || self.hi < 0.0 {
            Iv::new(
                inv(self.hi, f64::MIN_POSITIVE),
                inv(self.lo, -f64::MIN_POSITIVE),
            )
        } else if self.lo == 0.0 && self.hi > 0.0 {
            Iv::new(1.0 / self.hi, f64::INFINITY)
        } else if self.hi == 0.0 && self.lo < 0.0 {
            Iv::new(f64::NEG_INFINITY, 1.0 / self.lo)
        } else {
            Iv::TOP
        }
    }

    pub fn max(self, o: Iv) -> Iv {
        Iv::new(self.lo.max(o.lo), self.hi.max(o.hi))
    }
    pub fn min(self, o: Iv) -> Iv {
        Iv::new(self.lo.min(o.lo), self.hi.min(o.hi))
    }
    pub fn abs(self) -> Iv {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            -self
        } else {
            Iv::new(0.0, (-self.lo).max(self.hi))
        }
    }
    pub fn scale(self, c: f64) -> Iv {
        self * Iv::pt(c)
    }
    /// Bounds that grew become infinite (loop widening).
    pub(crate) fn widen(self, next: Iv) -> Iv {
        Iv::new(
            if next.lo < self.lo {
                f64::NEG_INFINITY
            } else {
                self.lo
            },
            if next.hi > self.hi {
                f64::INFINITY
            } else {
                self.hi
            },
        )
    }
    /// `x > c` holds: the smallest float above `c` is the new lower bound.
    pub fn above(c: f64, strict: bool) -> Iv {
        Iv::new(if strict { c.next_up() } else { c }, f64::INFINITY)
    }
    pub fn below(c: f64, strict: bool) -> Iv {
        Iv::new(f64::NEG_INFINITY, if strict { c.next_down() } else { c })
    }
}

impl std::ops::Neg for Iv {
    type Output = Iv;
    fn neg(self) -> Iv {
        Iv::new(-self.hi, -self.lo)
    }
}

impl std::ops::Add for Iv {
    type Output = Iv;
    fn add(self, o: Iv) -> Iv {
        Iv::new(fix_lo(self.lo + o.lo), fix_hi(self.hi + o.hi))
    }
}

impl std::ops::Sub for Iv {
    type Output = Iv;
    fn sub(self, o: Iv) -> Iv {
        self + -o
    }
}

impl std::ops::Mul for Iv {
    type Output = Iv;
    fn mul(self, o: Iv) -> Iv {
        let c = [
            mul0(self.lo, o.lo),
            mul0(self.lo, o.hi),
            mul0(self.hi, o.lo),
            mul0(self.hi, o.hi),
        ];
        Iv::new(
            c.iter().copied().fold(f64::INFINITY, f64::min),
            c.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    }
}

impl std::ops::Div for Iv {
    type Output = Iv;
    #[allow(clippy::suspicious_arithmetic_impl)] // x / y is x * (1 / y) for intervals
    fn div(self, o: Iv) -> Iv {
        self * o.recip()
    }
}

/// Where a vector lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sp {
    /// Not a geometric vector: scalars, colours, booleans.
    None,
    /// A constant vector, valid in any space (`vec3(0.0, 1.0, 0.0)`).
    Any,
    In(Space),
    /// Geometric but of unknown space (an unknown uniform, the result of a mix-up).
    Unknown,
}

impl Sp {
    pub fn join(self, o: Sp) -> Sp {
        match (self, o) {
            (a, b) if a == b => a,
            (Sp::Any, x) | (x, Sp::Any) => x,
            (Sp::None, x) | (x, Sp::None) => x,
            _ => Sp::Unknown,
        }
    }
    /// The space of `a op b` for an operation that needs both in one space, and the two spaces
    /// when they differ.
    pub fn combine(self, o: Sp) -> (Sp, Option<(Space, Space)>) {
        match (self, o) {
            (Sp::In(a), Sp::In(b)) if a != b => (Sp::Unknown, Some((a, b))),
            _ => (self.join(o), None),
        }
    }
    pub fn space(self) -> Option<Space> {
        match self {
            Sp::In(s) => Some(s),
            _ => None,
        }
    }
}

/// The lights of the course's scene, as the binding profile names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Light {
    Directional,
    Point,
    Spot,
}

impl Light {
    pub fn of(q: Quantity) -> Option<Light> {
        match q.light_kind() {
            Some("directional") => Some(Light::Directional),
            Some("point") => Some(Light::Point),
            Some("spot") => Some(Light::Spot),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Light::Directional => "directional",
            Light::Point => "point",
            Light::Spot => "spot",
        }
    }
}

/// The direction a unit vector (or a vector of unknown length) points in, relative to the
/// surface point being shaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Sense {
    /// From the surface towards the light (the lecture's `vL`).
    ToLight(Light),
    /// From the surface towards the camera (`vE`, `V`).
    ToEye,
    /// The surface normal.
    Normal,
    /// A spot light's axis (from the light outwards).
    Axis(Light),
    /// The light's mirror direction about the normal, `reflect(-vL, N)` (the lecture's `vR`).
    Mirror(Light),
    /// The viewer's mirror direction about the normal, `reflect(-vE, N)`: `vR·vE` may as well be
    /// written `reflect(-vE, N)·vL`.
    MirrorEye,
}

/// A geometric entity a vector is a linear combination of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Atom {
    /// The surface point being shaded (the vertex position, interpolated or not).
    Surf,
    LightPos(Light),
    /// The camera position (`cameraPos`, or the origin of view space).
    Camera,
    /// A unit vector pointing in a sense.
    Unit(Sense),
    /// A vector of unknown (positive) length pointing in a sense.
    Along(Sense),
}

impl Atom {
    fn is_point(self) -> bool {
        matches!(self, Atom::Surf | Atom::LightPos(_) | Atom::Camera)
    }
}

/// `sum(c_i * atom_i)`; with `scaled`, known only up to one positive factor.
#[derive(Debug, Clone, PartialEq)]
pub struct Lin {
    pub terms: Vec<(Atom, f64)>,
    pub scaled: bool,
}

/// One term of a direction decomposed relative to the surface point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Term {
    pub sense: Sense,
    pub unit: bool,
    pub coeff: f64,
}

impl Lin {
    pub(crate) fn atom(a: Atom, c: f64) -> Lin {
        Lin {
            terms: vec![(a, c)],
            scaled: false,
        }
    }
    fn norm(mut self) -> Lin {
        self.terms.sort_by_key(|a| a.0);
        let mut out: Vec<(Atom, f64)> = Vec::new();
        for (a, c) in self.terms {
            match out.last_mut() {
                Some((b, d)) if *b == a => *d += c,
                _ => out.push((a, c)),
            }
        }
        out.retain(|(_, c)| c.abs() > 1e-12);
        Lin {
            terms: out,
            scaled: self.scaled,
        }
    }
    pub fn add(&self, o: &Lin) -> Lin {
        let mut terms = self.terms.clone();
        terms.extend(o.terms.iter().copied());
        Lin {
            terms,
            scaled: self.scaled || o.scaled,
        }
        .norm()
    }
    pub fn scale(&self, c: f64) -> Lin {
        Lin {
            terms: self.terms.iter().map(|(a, k)| (*a, k * c)).collect(),
            scaled: self.scaled,
        }
        .norm()
    }
    /// Multiplied by an unknown positive factor.
    pub fn scaled(&self) -> Lin {
        Lin {
            terms: self.terms.clone(),
            scaled: true,
        }
    }
    pub(crate) fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }
    /// Unit atoms become atoms of unknown length (a non-rigid map, an interpolation).
    pub(crate) fn lose_unit(&self) -> Lin {
        Lin {
            terms: self
                .terms
                .iter()
                .map(|(a, c)| match a {
                    Atom::Unit(s) => (Atom::Along(*s), *c),
                    _ => (*a, *c),
                })
                .collect(),
            scaled: self.scaled,
        }
        .norm()
    }
    /// Mass of the point atoms: 1 for a point, 0 for a direction.
    pub(crate) fn mass(&self) -> f64 {
        self.terms
            .iter()
            .filter(|(a, _)| a.is_point())
            .map(|(_, c)| c)
            .sum()
    }
    pub(crate) fn is_point(&self) -> bool {
        (self.mass() - 1.0).abs() < 1e-9 && !self.scaled
    }
    /// The vector as a sum of senses from the surface point: `lightPos - P` is `ToLight` of
    /// unknown length, `-P` in view space is `ToEye` (the camera sits at the origin). `None` when
    /// it is a point in world or object space (relative to an origin that means nothing).
    pub fn terms(&self, space: Sp) -> Option<Vec<Term>> {
        let mass = self.mass();
        let mut out: Vec<Term> = Vec::new();
        let mut push = |sense: Sense, unit: bool, coeff: f64| {
            if let Some(t) = out.iter_mut().find(|t| t.sense == sense) {
                if (t.coeff > 0.0) == (coeff > 0.0) {
                    t.coeff += coeff;
                    t.unit = false;
                } else {
                    // Opposite contributions of unknown lengths: the sign is unknown.
                    t.coeff = f64::NAN;
                }
            } else {
                out.push(Term { sense, unit, coeff });
            }
        };
        if mass.abs() > 1e-9 {
            if space != Sp::In(Space::View) {
                return None;
            }
            // v = sum c_i (X_i - P) - mass (E - P), with the eye E at the origin.
            push(Sense::ToEye, false, -mass);
        }
        for (a, c) in &self.terms {
            match a {
                Atom::Surf => {}
                Atom::LightPos(l) => push(Sense::ToLight(*l), false, *c),
                Atom::Camera => push(Sense::ToEye, false, *c),
                Atom::Unit(s) => push(*s, true, *c),
                Atom::Along(s) => push(*s, false, *c),
            }
        }
        if out.iter().any(|t| t.coeff.is_nan()) {
            return None;
        }
        Some(out)
    }
    /// The single sense this vector points in (with its sign), if it is one.
    pub(crate) fn sense(&self, space: Sp) -> Option<(Sense, f64, bool)> {
        let t = self.terms(space)?;
        match t.as_slice() {
            [one] => Some((one.sense, one.coeff.signum(), one.unit)),
            _ => None,
        }
    }
}

/// How a matrix acts, in the lecture's terms.
#[derive(Debug, Clone, PartialEq)]
pub struct Mat {
    pub from: Option<Space>,
    pub to: Option<Space>,
    /// Points and directions come out right.
    pub point_ok: bool,
    /// Normals come out right (an inverse transpose, or a rigid map).
    pub normal_ok: bool,
    /// Preserves lengths (the view matrix).
    pub rigid: bool,
    /// Keeps `w` (no projection).
    pub affine: bool,
    /// Includes the world matrix (the object's possibly non-uniform scale).
    pub world: bool,
    /// Column 3 is the camera position in world space (the inverse view matrix).
    pub camera_column: bool,
    /// Has a translation (the world and view matrices), which only `w = 1` picks up.
    pub translation: bool,
    /// Truncated to its upper 3x3 (`mat3(viewMatrix)`): the translation is gone.
    pub linear: bool,
    pub form: Form,
}

/// What has been applied to the product of the role matrices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    Direct,
    Inverse,
    Transpose,
    InverseTranspose,
}

/// The effect of a matrix on a vector it multiplies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Effect {
    pub from: Option<Space>,
    pub to: Option<Space>,
    pub point_ok: bool,
    pub normal_ok: bool,
    pub rigid: bool,
    pub affine: bool,
    /// Translates points (`w = 1`): a direct or inverse world or view matrix, not truncated.
    pub translates: bool,
}

impl Mat {
    pub(crate) fn of_role(q: Quantity) -> Option<Mat> {
        use crate::roles::profile::SpaceRole;
        let Some(SpaceRole::Maps { from, to, normals }) = q.space() else {
            return None;
        };
        let rigid = q == Quantity::View;
        Some(Mat {
            from: Some(from),
            to: Some(to),
            point_ok: !normals,
            normal_ok: normals || rigid,
            rigid,
            affine: to != Space::Clip,
            world: matches!(q, Quantity::World | Quantity::Mvp),
            camera_column: false,
            translation: matches!(q, Quantity::World | Quantity::View),
            linear: false,
            form: Form::Direct,
        })
    }
    pub fn unknown() -> Mat {
        Mat {
            from: None,
            to: None,
            point_ok: false,
            normal_ok: false,
            rigid: false,
            affine: false,
            world: false,
            camera_column: false,
            translation: false,
            linear: false,
            form: Form::Direct,
        }
    }
    pub(crate) fn effect(&self) -> Effect {
        let (from, to, point_ok, normal_ok) = match self.form {
            Form::Direct => (self.from, self.to, self.point_ok, self.normal_ok),
            Form::Inverse => (self.to, self.from, self.point_ok, self.rigid),
            Form::InverseTranspose => (
                self.from,
                self.to,
                self.rigid || (self.normal_ok && !self.point_ok),
                self.point_ok,
            ),
            Form::Transpose if self.rigid => (self.to, self.from, true, true),
            Form::Transpose => (None, None, false, false),
        };
        Effect {
            from,
            to,
            point_ok,
            normal_ok,
            rigid: self.rigid,
            affine: self.affine,
            translates: self.translation
                && !self.linear
                && matches!(self.form, Form::Direct | Form::Inverse),
        }
    }
    pub fn inverse(&self) -> Mat {
        let mut m = self.clone();
        m.form = match self.form {
            Form::Direct => Form::Inverse,
            Form::Inverse => Form::Direct,
            Form::Transpose => Form::InverseTranspose,
            Form::InverseTranspose => Form::Transpose,
        };
        m.camera_column = m.form == Form::Inverse
            && self.rigid
            && self.from == Some(Space::World)
            && self.to == Some(Space::View);
        m
    }
    pub fn transpose(&self) -> Mat {
        let mut m = self.clone();
        m.form = match self.form {
            Form::Direct => Form::Transpose,
            Form::Transpose => Form::Direct,
            Form::Inverse => Form::InverseTranspose,
            Form::InverseTranspose => Form::Inverse,
        };
        m.camera_column = false;
        m
    }
    /// `self * inner` (inner applied first). The second value is true when the spaces do not
    /// chain (`worldMatrix * viewMatrix`).
    pub(crate) fn then_after(&self, inner: &Mat) -> (Mat, bool) {
        let (a, b) = (self.effect(), inner.effect());
        let broken = matches!((a.from, b.to), (Some(x), Some(y)) if x != y);
        let m = Mat {
            from: if broken { None } else { b.from },
            to: if broken { None } else { a.to },
            point_ok: a.point_ok && b.point_ok && !broken,
            normal_ok: a.normal_ok && b.normal_ok && !broken,
            rigid: a.rigid && b.rigid,
            affine: a.affine && b.affine,
            world: self.world || inner.world,
            camera_column: false,
            translation: (a.translates || b.translates) && !broken,
            linear: false,
            form: Form::Direct,
        };
        (m, broken)
    }
}

/// How a scalar changes as the distance to a light grows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mono {
    Increasing,
    Decreasing,
}

impl Mono {
    pub fn flip(self) -> Mono {
        match self {
            Mono::Increasing => Mono::Decreasing,
            Mono::Decreasing => Mono::Increasing,
        }
    }
}

/// Whether a vector is known to have unit length, and why not.
#[derive(Debug, Clone, PartialEq)]
pub enum Unitness {
    Unit,
    /// A unit vector interpolated across the triangle (a fragment input).
    Interpolated(Site),
    /// A unit normal multiplied by a matrix that scales.
    Transformed(Site),
    Unknown,
}

impl Unitness {
    pub fn join(&self, o: &Unitness) -> Unitness {
        match (self, o) {
            (Unitness::Unit, Unitness::Unit) => Unitness::Unit,
            (Unitness::Unit | Unitness::Unknown, x) | (x, Unitness::Unit | Unitness::Unknown) => {
                x.clone()
            }
            (x, _) => x.clone(),
        }
    }
    pub(crate) fn not_unit(&self) -> Option<&Site> {
        match self {
            Unitness::Interpolated(s) | Unitness::Transformed(s) => Some(s),
            _ => None,
        }
    }
}

/// A place in the student's source: which unit, and the span there (when it maps).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Site {
    pub unit: usize,
    pub span: Option<crate::diagnostics::Span>,
}

/// Dependency and flag bits.
pub mod dep {
    use crate::roles::profile::Quantity;

    // One bit per quantity below bit 49 (49 is "none"), the flags from bit 50.
    const _: () = assert!(Quantity::NAME.len() <= 49);

    pub(crate) const ATTR_POSITION: u64 = 1 << 50;
    pub(crate) const ATTR_NORMAL: u64 = 1 << 51;
    /// Depends on the direction to the viewer.
    pub(crate) const VIEW: u64 = 1 << 52;
    /// A specular contribution: `Ks`, or a `pow` of a view-dependent cosine or with `Ns`.
    pub(crate) const SPEC: u64 = 1 << 53;
    /// Lighting (a cosine of a normal and a light direction) computed in the vertex stage.
    pub(crate) const LIT_VERTEX: u64 = 1 << 54;
    /// ... in the fragment stage.
    pub(crate) const LIT_FRAGMENT: u64 = 1 << 55;
    pub(crate) const UNKNOWN_UNIFORM: u64 = 1 << 56;
    /// A lighting cosine that is not `N·L` (`R·V`, `N·H`, `N·V`), until a `pow` makes it a
    /// highlight: where it scales `Kd`, the diffuse term uses the wrong vectors.
    pub(crate) const COS_OTHER: u64 = 1 << 57;
    /// Made by `reflect` (the Phong reflection vector `R`).
    pub(crate) const REFLECTED: u64 = 1 << 58;
    /// A point or spot light's position itself, normalized or not, where a direction belongs.
    pub(crate) const POSITION_AS_DIRECTION: u64 = 1 << 59;
    /// Three bits: a cosine of vectors that is no highlight's base ([`SpecPair`]), until a
    /// `pow` raises it (`specular-vectors`) or another `dot` replaces it.
    ///
    /// [`SpecPair`]: crate::lint::analysis::events::SpecPair
    pub(crate) const SPEC_PAIR_SHIFT: u32 = 60;
    pub(crate) const SPEC_PAIR: u64 = 0b111 << SPEC_PAIR_SHIFT;

    pub fn q(q: Quantity) -> u64 {
        let i = Quantity::NAME
            .iter()
            .position(|(x, _)| *x == q)
            .unwrap_or(49);
        1 << i
    }
    pub fn has(deps: u64, quantity: Quantity) -> bool {
        deps & q(quantity) != 0
    }
    /// Any light quantity (position, direction, intensity, radiance, cone).
    pub fn lights() -> u64 {
        Quantity::NAME
            .iter()
            .filter(|(x, _)| x.light_kind().is_some() && *x != Quantity::FillColor)
            .map(|(x, _)| q(*x))
            .fold(0, |a, b| a | b)
    }
    pub(crate) fn light_geometry() -> u64 {
        q(Quantity::PointLightPos)
            | q(Quantity::SpotLightPos)
            | q(Quantity::DirLightDir)
            | q(Quantity::SpotLightDir)
    }
}

/// Per light: some of its intensity reaches the value without a distance falloff (`UNATT`), or
/// with one (`ATT`).
pub(crate) const UNATT: u8 = 1;
pub(crate) const ATT: u8 = 2;

/// A light intensity that reaches a value, and where it was read.
#[derive(Debug, Clone, PartialEq)]
pub struct LightUse {
    pub light: Light,
    pub bits: u8,
    pub site: Site,
}

/// A finding in flight, carried by the values it affects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Tag {
    pub event: u32,
    /// For an unclamped cosine: it has been added to other light, so clamping later cannot undo
    /// the subtraction.
    pub committed: bool,
}

/// One abstract scalar, vector or matrix value.
#[derive(Debug, Clone, PartialEq)]
pub struct Val {
    pub lax: Iv,
    pub strict: Iv,
    pub space: Sp,
    pub lin: Option<Lin>,
    pub unit: Unitness,
    pub mat: Option<Mat>,
    /// The homogeneous `w` of a `vec4` when known (1 for points, 0 for directions).
    pub hw: Option<f64>,
    pub deps: u64,
    pub lights: Vec<LightUse>,
    pub dist: Option<(Light, Mono)>,
    pub tags: Vec<Tag>,
    /// Where it was last stored (an output assignment, a `return`).
    pub at: Option<Site>,
    /// For a fragment input: where the vertex stage stored it.
    pub vertex_at: Option<Site>,
    /// Value number: equal keys are equal values (same operation on the same operands).
    pub key: u64,
}

pub(crate) fn hash_of<T: Hash>(t: T) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    t.hash(&mut h);
    h.finish()
}

impl Val {
    pub fn top() -> Val {
        Val {
            lax: Iv::TOP,
            strict: Iv::TOP,
            space: Sp::None,
            lin: None,
            unit: Unitness::Unknown,
            mat: None,
            hw: None,
            deps: 0,
            lights: Vec::new(),
            dist: None,
            tags: Vec::new(),
            at: None,
            vertex_at: None,
            key: 0,
        }
    }
    pub fn constant(c: f64) -> Val {
        Val {
            lax: Iv::pt(c),
            strict: Iv::pt(c),
            space: Sp::Any,
            lin: if c == 0.0 {
                Some(Lin {
                    terms: Vec::new(),
                    scaled: false,
                })
            } else {
                None
            },
            key: hash_of(("const", c.to_bits())),
            ..Val::top()
        }
    }
    pub fn range(iv: Iv) -> Val {
        Val {
            lax: iv,
            strict: iv,
            ..Val::top()
        }
    }
    pub(crate) fn is_zero(&self) -> bool {
        self.lax.is_zero() && self.strict.is_zero() && self.mat.is_none()
    }
    pub(crate) fn is_const(&self) -> bool {
        self.lax.is_const() && self.mat.is_none()
    }
    pub(crate) fn set_range(&mut self, iv: Iv) {
        self.lax = iv;
        self.strict = iv;
    }
    pub fn has(&self, bits: u64) -> bool {
        self.deps & bits != 0
    }
    pub fn join(&self, o: &Val) -> Val {
        Val {
            lax: self.lax.join(o.lax),
            strict: self.strict.join(o.strict),
            space: self.space.join(o.space),
            lin: join_lin(self.lin.as_ref(), o.lin.as_ref()),
            unit: self.unit.join(&o.unit),
            mat: if self.mat == o.mat {
                self.mat.clone()
            } else {
                self.mat.as_ref().or(o.mat.as_ref()).map(|_| Mat::unknown())
            },
            hw: if self.hw == o.hw { self.hw } else { None },
            deps: self.deps | o.deps,
            lights: join_lights(&self.lights, &o.lights),
            // A guard's constant branch (`d > 0.0 ? 1.0 / (d * d) : 0.0`) keeps the falloff.
            dist: match (self.dist, o.dist) {
                (a, b) if a == b => a,
                (Some(a), None) if o.is_const() => Some(a),
                (None, Some(b)) if self.is_const() => Some(b),
                _ => None,
            },
            tags: join_tags(&self.tags, &o.tags),
            at: self.at.clone().or_else(|| o.at.clone()),
            vertex_at: self.vertex_at.clone().or_else(|| o.vertex_at.clone()),
            key: if self.key == o.key {
                self.key
            } else {
                hash_of(("join", self.key.min(o.key), self.key.max(o.key)))
            },
        }
    }
}

/// The geometry two branches agree on. One exception: a unit light direction joined with the
/// unit normal keeps the light direction, because the normal is the fallback robust shaders take
/// where the light direction is undefined (`L = d2 > 0.0 ? toLight * inversesqrt(d2) : N`).
fn join_lin(a: Option<&Lin>, b: Option<&Lin>) -> Option<Lin> {
    let single = |l: &Lin| match l.terms.as_slice() {
        [(Atom::Unit(s), _)] => Some(*s),
        _ => None,
    };
    match (a, b) {
        (Some(x), Some(y)) if x == y => Some(x.clone()),
        (Some(x), Some(y)) => match (single(x), single(y)) {
            (Some(Sense::ToLight(_)), Some(Sense::Normal)) => Some(x.clone()),
            (Some(Sense::Normal), Some(Sense::ToLight(_))) => Some(y.clone()),
            _ => None,
        },
        _ => None,
    }
}

pub(crate) fn join_tags(a: &[Tag], b: &[Tag]) -> Vec<Tag> {
    let mut out: Vec<Tag> = a.to_vec();
    for t in b {
        match out.iter_mut().find(|x| x.event == t.event) {
            Some(x) => x.committed |= t.committed,
            None => out.push(*t),
        }
    }
    out.sort();
    out
}

pub(crate) fn join_lights(a: &[LightUse], b: &[LightUse]) -> Vec<LightUse> {
    let mut out = a.to_vec();
    for l in b {
        match out.iter_mut().find(|x| x.light == l.light) {
            Some(x) => {
                if l.bits & UNATT != 0 && x.bits & UNATT == 0 {
                    x.site = l.site.clone();
                }
                x.bits |= l.bits;
            }
            None => out.push(l.clone()),
        }
    }
    out
}

/// A value tree: what a naga expression evaluates to.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)] // leaves dominate; boxing them would cost more than it saves
pub(crate) enum Av {
    V(Val),
    /// Struct members.
    S(Vec<Av>),
    /// An array, summarized by one element.
    A(Box<Av>),
    P(Ptr),
}

/// A storage slot: a local of one call frame, or a global.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(crate) enum Slot {
    Local(u32, naga::Handle<naga::LocalVariable>),
    Global(naga::Handle<naga::GlobalVariable>),
}

/// A path into a slot; `None` elements are dynamic array indices.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Ptr {
    pub slot: Slot,
    pub path: Vec<Option<u32>>,
}

impl Av {
    pub fn val(&self) -> Val {
        match self {
            Av::V(v) => v.clone(),
            Av::S(m) => m
                .iter()
                .map(Av::val)
                .reduce(|a, b| a.join(&b))
                .unwrap_or_else(Val::top),
            Av::A(e) => e.val(),
            Av::P(_) => Val::top(),
        }
    }
    pub fn join(&self, o: &Av) -> Av {
        match (self, o) {
            (Av::V(a), Av::V(b)) => Av::V(a.join(b)),
            (Av::S(a), Av::S(b)) if a.len() == b.len() => {
                Av::S(a.iter().zip(b).map(|(x, y)| x.join(y)).collect())
            }
            (Av::A(a), Av::A(b)) => Av::A(Box::new(a.join(b))),
            (Av::P(a), Av::P(b)) if a == b => Av::P(a.clone()),
            _ => Av::V(self.val().join(&o.val())),
        }
    }
    /// Applies `f` to every leaf value.
    pub fn map(&mut self, f: &mut dyn FnMut(&mut Val)) {
        match self {
            Av::V(v) => f(v),
            Av::S(m) => m.iter_mut().for_each(|x| x.map(f)),
            Av::A(e) => e.map(f),
            Av::P(_) => {}
        }
    }
    pub fn get(&self, path: &[Option<u32>]) -> Av {
        let Some((first, rest)) = path.split_first() else {
            return self.clone();
        };
        match (self, first) {
            (Av::S(m), Some(i)) => m
                .get(*i as usize)
                .map(|x| x.get(rest))
                .unwrap_or(Av::V(Val::top())),
            (Av::A(e), _) => e.get(rest),
            // A component of a vector or a column of a matrix.
            (Av::V(v), _) => Av::V(v.clone()),
            _ => Av::V(Val::top()),
        }
    }
    /// Writes `value` at `path`; dynamic indices join (a weak update).
    pub fn set(&mut self, path: &[Option<u32>], value: Av, weak: bool) {
        let Some((first, rest)) = path.split_first() else {
            *self = if weak { self.join(&value) } else { value };
            return;
        };
        match (self, first) {
            (Av::S(m), Some(i)) => {
                if let Some(x) = m.get_mut(*i as usize) {
                    x.set(rest, value, weak);
                }
            }
            (Av::A(e), _) => e.set(rest, value, true),
            // A component of a vector: the vector becomes the join of old and new.
            (me @ Av::V(_), _) => {
                let joined = me.join(&value);
                *me = joined;
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minus_p_is_the_viewer_only_in_view_space() {
        let minus_p = Lin::atom(Atom::Surf, -1.0);
        let t = minus_p.terms(Sp::In(Space::View)).unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].sense, Sense::ToEye);
        assert!(t[0].coeff > 0.0);
        assert!(minus_p.terms(Sp::In(Space::World)).is_none());
        let to_light =
            Lin::atom(Atom::LightPos(Light::Point), 1.0).add(&Lin::atom(Atom::Surf, -1.0));
        assert_eq!(
            to_light.sense(Sp::In(Space::World)),
            Some((Sense::ToLight(Light::Point), 1.0, false))
        );
    }

    #[test]
    fn matrix_forms() {
        let world = Mat::of_role(Quantity::World).unwrap();
        let view = Mat::of_role(Quantity::View).unwrap();
        assert!(!world.effect().normal_ok);
        let n = world.inverse().transpose().effect();
        assert!(n.normal_ok && n.from == Some(Space::Object) && n.to == Some(Space::World));
        let (vw, broken) = view.then_after(&world);
        assert!(!broken && vw.effect().from == Some(Space::Object));
        assert!(vw.effect().to == Some(Space::View) && !vw.effect().normal_ok);
        let (_, broken) = world.then_after(&view);
        assert!(broken, "worldMatrix * viewMatrix does not chain");
        assert!(view.inverse().camera_column);
        assert!(view.effect().normal_ok, "the view matrix is rigid");
    }

    #[test]
    fn intervals() {
        let positive = Iv::above(0.0, true);
        assert!(positive.recip().lo > 0.0, "1 / x stays off zero for x > 0");
        assert_eq!((Iv::UNIT * Iv::UNIT).lo, -1.0);
        assert!(Iv::new(0.0, 1.0).meet(Iv::new(2.0, 3.0)) == Iv::new(2.0, 3.0));
        assert_eq!((-Iv::new(1.0, 2.0)).hi, -1.0);
    }
}
