//! Arithmetic, matrix application and the built-in functions on abstract values.
//!
//! Every operation here computes the abstract result from the operands' facts and raises the
//! events it sees: a space mix-up where two vectors meet, a normal through the wrong matrix, a
//! `pow` of a possibly negative base, a cosine of a non-unit normal, a `normalize` of a value that
//! can be zero. What an operation does not understand it joins (unknown range, no `Lin`).

use naga::{BinaryOperator as B, MathFunction as M};

use super::super::domain::*;
use super::super::events::*;
use super::{Ctx, Env, Frame};
use crate::roles::profile::{Quantity, Space};
use crate::source::Stage;

type H = naga::Handle<naga::Expression>;

/// Facts every operation keeps: dependencies, lights, tags (minus cosine tags for geometric
/// results).
fn merged(vals: &[&Val], keep_magnitude: bool, ctx: &Ctx<'_>) -> Val {
    let mut v = Val::top();
    for x in vals {
        v.deps |= x.deps;
        v.lights = join_lights(&v.lights, &x.lights);
        v.tags = join_tags(&v.tags, &x.tags);
        if v.vertex_at.is_none() {
            v.vertex_at = x.vertex_at.clone();
        }
    }
    if !keep_magnitude {
        v.tags
            .retain(|t| ctx.events.class(t.event) != TagClass::Magnitude);
    }
    v
}

/// Light or material colour (ambient, a light, a lit term): adding a negative cosine to it
/// subtracts light. A wrap constant (`(dot(N, L) + w) / (1.0 + w)`) is not light.
fn carries_light(v: &Val) -> bool {
    let light = dep::lights()
        | dep::q(Quantity::Ambient)
        | dep::q(Quantity::Ka)
        | dep::q(Quantity::Ks)
        | dep::LIT_VERTEX
        | dep::LIT_FRAGMENT
        | dep::SPEC;
    !v.is_const() && v.deps & light != 0
}

/// Constant over the surface: a constant, or built from uniforms only.
fn invariant(v: &Val) -> bool {
    v.is_const() || (v.deps != 0 && v.deps & (dep::ATTR_POSITION | dep::ATTR_NORMAL) == 0)
}

fn light_of_position(deps: u64) -> Option<Light> {
    if dep::has(deps, Quantity::PointLightPos) {
        Some(Light::Point)
    } else if dep::has(deps, Quantity::SpotLightPos) {
        Some(Light::Spot)
    } else {
        None
    }
}

/// The key of `inversesqrt(dot(v, v))` for a `v` of key `k`.
fn inverse_length_key(k: u64) -> u64 {
    let dot = hash_of(("dot", k, k));
    math_key(M::InverseSqrt, &[dot])
}

fn math_key(fun: M, keys: &[u64]) -> u64 {
    hash_of(("math", format!("{fun:?}"), keys.to_vec()))
}

/// Exponentials, roots, trigonometry and angle conversions: the range of the result of `x`.
fn math_elementary(fun: M, x: &Val, v: &mut Val) {
    match fun {
        M::Exp | M::Exp2 => {
            let e = |i: Iv| Iv::new(i.lo.exp(), i.hi.exp());
            v.lax = e(x.lax);
            v.strict = e(x.strict);
            v.dist = x.dist;
        }
        M::Sqrt => {
            let s = |i: Iv| Iv::new(i.lo.max(0.0).sqrt(), i.hi.max(0.0).sqrt());
            v.lax = s(x.lax);
            v.strict = s(x.strict);
            v.dist = x.dist;
        }
        M::InverseSqrt => {
            v.set_range(Iv::above(0.0, true));
            v.dist = x.dist.map(|(l, m)| (l, m.flip()));
        }
        M::Cos if x.lax.lo >= 0.0 && x.lax.hi <= std::f64::consts::PI => {
            // Decreasing on [0, pi]: `cos(radians(spotLightTotalWidth))` for a cone.
            let c = |i: Iv| Iv::new(i.hi.cos(), i.lo.cos());
            v.lax = c(x.lax);
            v.strict = c(x.strict);
        }
        M::Sin | M::Cos => v.set_range(Iv::UNIT),
        M::Acos => v.set_range(Iv::new(0.0, std::f64::consts::PI)),
        M::Asin | M::Atan => v.set_range(Iv::new(
            -std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_2,
        )),
        M::Atan2 => v.set_range(Iv::new(-std::f64::consts::PI, std::f64::consts::PI)),
        M::Radians | M::Degrees => {
            let k = if fun == M::Radians {
                std::f64::consts::PI / 180.0
            } else {
                180.0 / std::f64::consts::PI
            };
            v.lax = x.lax.scale(k);
            v.strict = x.strict.scale(k);
        }
        _ => {}
    }
}

/// `floor`, `ceil`, `round`, `trunc`, `fract` and `sign`: the range of the result of `x`.
fn math_rounding(fun: M, x: &Val, v: &mut Val) {
    match fun {
        M::Floor | M::Ceil | M::Round | M::Trunc => {
            let g = |i: Iv| Iv::new(i.lo.floor(), i.hi.ceil());
            v.lax = g(x.lax);
            v.strict = g(x.strict);
        }
        M::Fract => v.set_range(Iv::ZERO_ONE),
        M::Sign => v.set_range(Iv::UNIT),
        _ => {}
    }
}

impl<'a> Ctx<'a> {
    fn mix_event(
        &mut self,
        f: &Frame<'a>,
        h: H,
        l: (crate::roles::profile::Space, H),
        r: (crate::roles::profile::Space, H),
        op: MixOp,
    ) -> Tag {
        let left = (l.0, self.site(f, l.1));
        let right = (r.0, self.site(f, r.1));
        self.event(f, h, EventKind::MixedSpaces { left, right, op })
    }

    /// The space of `a op b` for vectors that must share a space, raising `mixed-spaces`.
    fn combine_spaces(&mut self, f: &Frame<'a>, h: H, a: (&Val, H), b: (&Val, H), out: &mut Val) {
        let (sp, clash) = a.0.space.combine(b.0.space);
        out.space = sp;
        if let Some((sa, sb)) = clash {
            let t = self.mix_event(f, h, (sa, a.1), (sb, b.1), MixOp::Combine);
            out.tags = join_tags(&out.tags, &[t]);
        }
    }

    pub(super) fn binary(&mut self, f: &mut Frame<'a>, h: H, op: B, l: H, r: H, env: &Env) -> Av {
        let a = self.getv(f, l, env);
        let b = self.getv(f, r, env);
        let (ma, mb) = (self.is_matrix(f, l), self.is_matrix(f, r));
        let v = match op {
            B::Multiply if ma && mb => self.mat_mul(f, h, &a, &b, l, r),
            B::Multiply if ma => {
                let m = a.mat.clone().unwrap_or_else(Mat::unknown);
                self.apply(f, h, &m, &a, &b, l, r)
            }
            B::Multiply if mb => {
                // `v * M` is `transpose(M) * v`.
                let m = b.mat.clone().unwrap_or_else(Mat::unknown).transpose();
                self.apply(f, h, &m, &b, &a, r, l)
            }
            B::Add => self.add(f, h, &a, &b, l, r, false),
            B::Subtract => self.add(f, h, &a, &b, l, r, true),
            B::Multiply => self.mul(f, h, &a, &b, l, r),
            B::Divide => self.div(f, &a, &b),
            B::Equal | B::NotEqual | B::Less | B::LessEqual | B::Greater | B::GreaterEqual => {
                let mut v = merged(&[&a, &b], false, self);
                v.tags = self.control_tags(&v);
                v.lights.clear();
                v.set_range(Iv::ZERO_ONE);
                v.key = hash_of(("cmp", op as u8, a.key, b.key));
                v
            }
            _ => {
                let mut v = merged(&[&a, &b], true, self);
                v.key = hash_of(("bin", op as u8, a.key, b.key));
                v
            }
        };
        self.finish(f, v)
    }

    fn mat_mul(&mut self, f: &Frame<'a>, h: H, a: &Val, b: &Val, l: H, r: H) -> Val {
        let ma = a.mat.clone().unwrap_or_else(Mat::unknown);
        let mb = b.mat.clone().unwrap_or_else(Mat::unknown);
        let (m, broken) = ma.then_after(&mb);
        let mut v = merged(&[a, b], true, self);
        if broken {
            if let (Some(x), Some(y)) = (ma.effect().from, mb.effect().to) {
                let t = self.mix_event(f, h, (x, l), (y, r), MixOp::Chain);
                v.tags = join_tags(&v.tags, &[t]);
            }
        }
        v.mat = Some(m);
        v.key = hash_of(("matmul", a.key, b.key));
        v
    }

    /// Whether a value is a surface normal (by its geometry, or by what it is built from).
    fn is_normal(v: &Val) -> bool {
        match &v.lin {
            Some(l) => matches!(l.sense(v.space), Some((Sense::Normal, _, _))),
            None => {
                v.has(dep::ATTR_NORMAL)
                    && !v.has(dep::ATTR_POSITION | dep::light_geometry() | dep::VIEW)
            }
        }
    }

    /// `m * v`: the matrix's map applied to a vector.
    #[allow(clippy::too_many_arguments)]
    fn apply(&mut self, f: &Frame<'a>, h: H, m: &Mat, mv: &Val, v: &Val, mh: H, vh: H) -> Val {
        let eff = m.effect();
        let mut out = v.clone();
        out.at = None;
        out.mat = None;
        out.deps |= mv.deps;
        out.tags = join_tags(&out.tags, &mv.tags);
        out.key = hash_of(("apply", mv.key, v.key));
        out.dist = None;
        let normal = Self::is_normal(v);
        let mut clash = false;
        if let (Some(from), Sp::In(s)) = (eff.from, v.space) {
            // An object-space normal through the view matrix: the student took it for the normal
            // matrix, which is what `normal-matrix` says.
            if s != from && !(normal && s == Space::Object) {
                clash = true;
                let t = self.mix_event(f, h, (s, vh), (from, mh), MixOp::Apply);
                out.tags = join_tags(&out.tags, &[t]);
            }
        }
        let wrong_map =
            !eff.normal_ok || matches!((eff.from, v.space), (Some(from), Sp::In(s)) if s != from);
        if normal && !clash && wrong_map && eff.from.is_some() {
            let t = self.event(
                f,
                h,
                EventKind::NormalMatrix {
                    matrix: self.site(f, mh),
                    world: m.world,
                },
            );
            out.tags = join_tags(&out.tags, &[t]);
        }
        // Points need w = 1 to pick up the translation, directions w = 0 to stay clear of it.
        if !clash && eff.translates && !normal {
            let mass = v.lin.as_ref().map(|l| (l.mass(), l.scaled, l.is_zero()));
            let op = match mass {
                Some((m, false, false)) if (m - 1.0).abs() < 1e-9 && v.hw == Some(0.0) => {
                    Some(MixOp::PointAsDirection)
                }
                Some((m, _, false)) if m.abs() < 1e-9 && v.hw == Some(1.0) => {
                    Some(MixOp::DirectionAsPoint)
                }
                _ => None,
            };
            if let (Some(op), Some(from), Sp::In(s)) = (op, eff.from, v.space) {
                clash = true;
                let t = self.mix_event(f, h, (s, vh), (from, mh), op);
                out.tags = join_tags(&out.tags, &[t]);
            }
        } else if !clash && !normal && m.linear && m.translation {
            if let (Some(l), Some(from), Sp::In(s)) = (&v.lin, eff.from, v.space) {
                if l.is_point() {
                    clash = true;
                    let t = self.mix_event(f, h, (s, vh), (from, mh), MixOp::PointAsDirection);
                    out.tags = join_tags(&out.tags, &[t]);
                }
            }
        }
        out.space = match (clash, eff.to) {
            (false, Some(to)) => Sp::In(to),
            _ if v.space == Sp::Any => Sp::Any,
            _ => Sp::Unknown,
        };
        let direction = v.hw != Some(1.0);
        out.lin = if eff.affine {
            v.lin
                .as_ref()
                .map(|l| if eff.rigid { l.clone() } else { l.lose_unit() })
        } else {
            None
        };
        out.unit = match &v.unit {
            Unitness::Unit if eff.rigid => Unitness::Unit,
            Unitness::Unit if direction && eff.from.is_some() => {
                Unitness::Transformed(self.site(f, h))
            }
            Unitness::Unit => Unitness::Unknown,
            other => other.clone(),
        };
        out.hw = if eff.affine { v.hw } else { None };
        if !eff.affine || !(out.unit == Unitness::Unit) {
            out.lax = Iv::TOP;
            out.strict = Iv::TOP;
        }
        out
    }

    #[allow(clippy::too_many_arguments)]
    fn add(&mut self, f: &Frame<'a>, h: H, a: &Val, b: &Val, l: H, r: H, sub: bool) -> Val {
        let sign = if sub { -1.0 } else { 1.0 };
        let mut v = merged(&[a, b], true, self);
        // Light added to other light: a negative cosine in it has already subtracted.
        let commit = |tags: &[Tag], other: &Val, ctx: &Ctx<'_>| -> Vec<Tag> {
            tags.iter()
                .map(|t| Tag {
                    committed: t.committed
                        || (carries_light(other)
                            && ctx.events.class(t.event) == TagClass::Magnitude),
                    ..*t
                })
                .collect()
        };
        let ta = commit(&a.tags, b, self);
        let tb = commit(&b.tags, a, self);
        v.tags = join_tags(&ta, &tb);
        let bl = if sub { -b.lax } else { b.lax };
        let bs = if sub { -b.strict } else { b.strict };
        v.lax = a.lax + bl;
        v.strict = a.strict + bs;
        v.lin = match (&a.lin, &b.lin) {
            (Some(x), Some(y)) => Some(x.add(&y.scale(sign))),
            _ => None,
        };
        self.combine_spaces(f, h, (a, l), (b, r), &mut v);
        v.hw = match (a.hw, b.hw) {
            (Some(x), Some(y)) => Some(x + sign * y),
            _ => None,
        };
        let bd = b.dist.map(|(li, m)| (li, if sub { m.flip() } else { m }));
        v.dist = match (a.dist, bd) {
            (Some(x), None) if invariant(b) => Some(x),
            (None, Some(y)) if invariant(a) => Some(y),
            (Some(x), Some(y)) if x == y => Some(x),
            _ => None,
        };
        v.key = if sub {
            hash_of(("sub", a.key, b.key))
        } else {
            hash_of(("add", a.key.min(b.key), a.key.max(b.key)))
        };
        v
    }

    fn mul(&mut self, f: &Frame<'a>, h: H, a: &Val, b: &Val, l: H, r: H) -> Val {
        let mut v = merged(&[a, b], true, self);
        // `Kd * max(dot(R, V), 0)`: the diffuse factor is a cosine of the wrong vectors.
        for (x, y, yh) in [(a, b, r), (b, a, l)] {
            let kd = dep::has(x.deps, Quantity::Kd) && !dep::has(x.deps, Quantity::Ks);
            if kd && y.deps & dep::COS_OTHER != 0 && !dep::has(y.deps, Quantity::Kd) {
                let cosine = self.site(f, yh);
                let t = self.event(f, h, EventKind::DiffuseCosine { cosine });
                v.tags = join_tags(&v.tags, &[t]);
            }
        }
        v.key = hash_of(("mul", a.key.min(b.key), a.key.max(b.key)));
        if a.is_zero() || b.is_zero() {
            if (a.deps | b.deps) & dep::SPEC != 0 {
                self.log.zeroed_specular.push(self.site(f, h));
            }
            let mut z = Val::constant(0.0);
            z.tags = v.tags;
            z.key = v.key;
            z.space = a.space.join(b.space);
            return z;
        }
        if a.key == b.key && a.key != 0 {
            // A square.
            let sq = |i: Iv| i.abs() * i.abs();
            v.lax = sq(a.lax);
            v.strict = sq(a.strict);
        } else {
            v.lax = a.lax * b.lax;
            v.strict = a.strict * b.strict;
        }
        let (sa, sb) = (self.is_scalar(f, l), self.is_scalar(f, r));
        // A scalar factor (or a splat) scales the vector's geometry.
        let scale = |x: &Val, k: &Val| -> Option<Lin> {
            let lin = x.lin.as_ref()?;
            if k.lax.is_const() {
                Some(lin.scale(k.lax.lo))
            } else if k.lax.positive() {
                Some(lin.scaled())
            } else {
                None
            }
        };
        let b_scalar = sb || (b.lin.is_none() && b.space == Sp::None);
        let a_scalar = sa || (a.lin.is_none() && a.space == Sp::None);
        (v.lin, v.space, v.hw, v.unit) = if b_scalar && !a_scalar {
            (
                scale(a, b),
                a.space,
                a.hw.filter(|_| b.lax.is_const()).map(|w| w * b.lax.lo),
                if b.lax == Iv::pt(1.0) || b.lax == Iv::pt(-1.0) {
                    a.unit.clone()
                } else {
                    Unitness::Unknown
                },
            )
        } else if a_scalar && !b_scalar {
            (
                scale(b, a),
                b.space,
                b.hw.filter(|_| a.lax.is_const()).map(|w| w * a.lax.lo),
                if a.lax == Iv::pt(1.0) || a.lax == Iv::pt(-1.0) {
                    b.unit.clone()
                } else {
                    Unitness::Unknown
                },
            )
        } else {
            (None, a.space.join(b.space), None, Unitness::Unknown)
        };
        // `v * inversesqrt(dot(v, v))`: a normalize written out.
        for (x, y) in [(a, b), (b, a)] {
            if y.key == inverse_length_key(x.key) {
                v.lin = x
                    .lin
                    .as_ref()
                    .and_then(|l| l.sense(x.space))
                    .map(|(s, sign, _)| Lin::atom(Atom::Unit(s), sign));
                v.unit = Unitness::Unit;
                v.set_range(Iv::UNIT);
                v.space = x.space;
            }
        }
        // Attenuation: an intensity times a factor that falls off with its light's distance.
        for (x, y) in [(a, b), (b, a)] {
            if let Some((light, Mono::Decreasing)) = y.dist {
                for u in v.lights.iter_mut() {
                    if u.light == light && x.lights.iter().any(|w| w.light == light) {
                        u.bits = (u.bits & !UNATT) | ATT;
                    }
                }
            }
        }
        // Scaled by a factor constant over the surface (`kq * d * d` with a uniform `kq`), or by
        // any non-negative factor (a spot cone, a shadow term): the product still carries the
        // distance factor, which is what attenuation asks for.
        v.dist = match (a.dist, b.dist) {
            (Some((li, m)), None) if b.lax.lo >= 0.0 => Some((li, m)),
            (Some((li, m)), None) if invariant(b) && b.lax.hi <= 0.0 => Some((li, m.flip())),
            (None, Some((li, m))) if a.lax.lo >= 0.0 => Some((li, m)),
            (None, Some((li, m))) if invariant(a) && a.lax.hi <= 0.0 => Some((li, m.flip())),
            (Some(x), Some(y)) if x == y && a.lax.lo >= 0.0 && b.lax.lo >= 0.0 => Some(x),
            _ => None,
        };
        v
    }

    fn div(&mut self, _f: &Frame<'a>, a: &Val, b: &Val) -> Val {
        let mut v = merged(&[a, b], true, self);
        v.key = hash_of(("div", a.key, b.key));
        v.lax = a.lax / b.lax;
        v.strict = a.strict / b.strict;
        v.space = a.space;
        v.hw = None;
        if b.key == hash_of(("length", a.key)) {
            // `v / length(v)`: a normalize written out.
            v.lin = a
                .lin
                .as_ref()
                .and_then(|l| l.sense(a.space))
                .map(|(s, sign, _)| Lin::atom(Atom::Unit(s), sign));
            v.unit = Unitness::Unit;
            v.set_range(Iv::UNIT);
        } else if b.lax.is_const() && b.lax.lo != 0.0 {
            v.lin = a.lin.as_ref().map(|l| l.scale(1.0 / b.lax.lo));
            v.hw = a.hw.map(|w| w / b.lax.lo);
            v.unit = if b.lax.lo.abs() == 1.0 {
                a.unit.clone()
            } else {
                Unitness::Unknown
            };
        } else if b.lax.lo >= 0.0 {
            // Where it is defined (a divisor of 0 makes no direction at all), `v / sqrt(d2)`
            // points where `v` does.
            v.lin = a.lin.as_ref().map(Lin::scaled);
        }
        for u in v.lights.iter_mut() {
            if b.dist == Some((u.light, Mono::Increasing))
                && a.lights.iter().any(|w| w.light == u.light)
            {
                u.bits = (u.bits & !UNATT) | ATT;
            }
        }
        // As for products: a non-negative numerator (`cone / (d * d)`) keeps the falloff.
        v.dist = match (a.dist, b.dist) {
            (Some(x), None) if b.lax.lo > 0.0 => Some(x),
            (None, Some((li, m))) if a.lax.lo >= 0.0 && b.lax.lo >= 0.0 => Some((li, m.flip())),
            _ => None,
        };
        v
    }

    // ---- built-in functions ------------------------------------------------------------------

    /// A built-in function: the facts every operand passes on ([`merged`]), then the
    /// function's own, by family.
    pub(super) fn math(&mut self, f: &mut Frame<'a>, h: H, fun: M, args: &[H], env: &Env) -> Av {
        let vals: Vec<Val> = args.iter().map(|a| self.getv(f, *a, env)).collect();
        let refs: Vec<&Val> = vals.iter().collect();
        let geometric = matches!(
            fun,
            M::Dot
                | M::Normalize
                | M::Length
                | M::Distance
                | M::Reflect
                | M::Refract
                | M::Cross
                | M::FaceForward
        );
        let mut v = merged(&refs, !geometric, self);
        v.key = math_key(fun, &vals.iter().map(|x| x.key).collect::<Vec<_>>());
        let x = vals[0].clone();
        match fun {
            M::Abs | M::Max | M::Min | M::Clamp | M::Saturate => {
                self.math_bounds(fun, &vals, &mut v)
            }
            M::Pow => self.pow(f, h, args, &vals, &mut v),
            M::Dot => self.dot(f, h, args, &vals, &mut v),
            M::Normalize => self.normalize(f, h, args[0], &x, &mut v),
            M::Length | M::Distance | M::Cross | M::Reflect | M::Refract | M::FaceForward => {
                self.math_geometric(f, h, fun, args, &vals, &mut v)
            }
            M::Exp
            | M::Exp2
            | M::Sqrt
            | M::InverseSqrt
            | M::Sin
            | M::Cos
            | M::Acos
            | M::Asin
            | M::Atan
            | M::Atan2
            | M::Radians
            | M::Degrees => math_elementary(fun, &x, &mut v),
            M::SmoothStep | M::Step | M::Mix => self.math_interpolation(fun, &vals, &mut v),
            M::Floor | M::Ceil | M::Round | M::Trunc | M::Fract | M::Sign => {
                math_rounding(fun, &x, &mut v)
            }
            M::Inverse | M::Transpose => {
                let m = x.mat.clone().unwrap_or_else(Mat::unknown);
                v.mat = Some(if fun == M::Inverse {
                    m.inverse()
                } else {
                    m.transpose()
                });
            }
            M::Fma => {
                let p = self.mul(f, h, &x, &vals[1], args[0], args[1]);
                return Av::V(self.add(f, h, &p, &vals[2], args[0], args[2], false));
            }
            _ => {}
        }
        self.finish(f, v)
    }

    /// Drops the NaN tags that `max`, `min`, `clamp`, `step` and `smoothstep` remove
    /// ([`TagClass::MaskableNan`]: they return the operand that is not NaN).
    fn mask_nans(&self, v: &mut Val) {
        v.tags
            .retain(|t| self.events.class(t.event) != TagClass::MaskableNan)
    }

    /// `abs`, `max`, `min`, `clamp` and `saturate`: the bounds of the result.
    fn math_bounds(&self, fun: M, vals: &[Val], v: &mut Val) {
        let x = &vals[0];
        match fun {
            M::Abs => {
                v.lax = x.lax.abs();
                v.strict = x.strict.abs();
                v.space = x.space;
                // `|reflect(L, N)·V|` is `|vR·vE|`: the sign no longer matters.
                if SpecPair::of(x.deps) == Some(SpecPair::MirrorSign) {
                    v.deps &= !dep::SPEC_PAIR;
                }
            }
            M::Max | M::Min => {
                let y = &vals[1];
                let (lo, hi) = if fun == M::Max {
                    (x.lax.max(y.lax), x.strict.max(y.strict))
                } else {
                    (x.lax.min(y.lax), x.strict.min(y.strict))
                };
                let main = if x.is_const() { y } else { x };
                v.space = main.space;
                v.dist = if x.is_const() || y.is_const() {
                    main.dist
                } else {
                    None
                };
                v.lax = lo;
                v.strict = hi;
                self.mask_nans(v);
            }
            M::Clamp | M::Saturate => {
                let (lo, hi) = match fun {
                    M::Clamp => (vals[1].clone(), vals[2].clone()),
                    _ => (Val::constant(0.0), Val::constant(1.0)),
                };
                v.lax = x.lax.max(lo.lax).min(hi.lax);
                v.strict = x.strict.max(lo.strict).min(hi.strict);
                v.space = x.space;
                v.dist = x.dist;
                self.mask_nans(v);
            }
            _ => {}
        }
    }

    /// `length`, `distance`, `cross`, `reflect`, `refract` and `faceForward`: spaces must
    /// agree, normals must be unit, lengths are distances to lights where they can be.
    fn math_geometric(
        &mut self,
        f: &Frame<'a>,
        h: H,
        fun: M,
        args: &[H],
        vals: &[Val],
        v: &mut Val,
    ) {
        let x = &vals[0];
        match fun {
            M::Length => {
                self.length(x, v);
            }
            M::Distance => {
                let mut d = self.add(f, h, x, &vals[1], args[0], args[1], true);
                d.tags
                    .retain(|t| self.events.class(t.event) != TagClass::Magnitude);
                v.tags = join_tags(&v.tags, &d.tags);
                self.length(&d, v);
            }
            M::Cross => {
                self.combine_spaces(f, h, (x, args[0]), (&vals[1], args[1]), v);
                self.check_units(f, h, &[(x, args[0]), (&vals[1], args[1])], v);
            }
            M::Reflect | M::Refract | M::FaceForward => {
                self.combine_spaces(f, h, (x, args[0]), (&vals[1], args[1]), v);
                let n = &vals[1];
                self.check_units(f, h, &[(n, args[1])], v);
                if fun == M::Reflect {
                    v.deps |= dep::REFLECTED;
                    v.lin = mirror_of(x, n);
                }
                if fun == M::Reflect && x.unit == Unitness::Unit && n.unit == Unitness::Unit {
                    v.unit = Unitness::Unit;
                    v.set_range(Iv::UNIT);
                }
                if fun == M::FaceForward {
                    v.lin = x.lin.clone();
                    v.unit = x.unit.clone();
                }
            }
            _ => {}
        }
    }

    /// `smoothstep`, `step` and `mix`: results in [0, 1], or between the ends.
    fn math_interpolation(&self, fun: M, vals: &[Val], v: &mut Val) {
        let x = &vals[0];
        match fun {
            M::SmoothStep | M::Step => {
                v.set_range(Iv::ZERO_ONE);
                if fun == M::SmoothStep {
                    let (e0, e1, t) = (&vals[0], &vals[1], &vals[2]);
                    v.dist = match t.dist {
                        Some((l, m)) if e0.lax.hi <= e1.lax.lo => Some((l, m)),
                        Some((l, m)) if e0.lax.lo >= e1.lax.hi => Some((l, m.flip())),
                        _ => None,
                    };
                }
                self.mask_nans(v);
            }
            M::Mix => {
                let t = &vals[2];
                if t.lax.lo >= 0.0 && t.lax.hi <= 1.0 {
                    v.lax = x.lax.join(vals[1].lax);
                    v.strict = x.strict.join(vals[1].strict);
                }
                v.space = x.space.join(vals[1].space);
            }
            _ => {}
        }
    }

    /// `unnormalized-normal` for operands of a cosine or reflection.
    fn check_units(&mut self, f: &Frame<'a>, h: H, ops: &[(&Val, H)], out: &mut Val) {
        for (x, xh) in ops {
            let Some(origin) = x.unit.not_unit() else {
                continue;
            };
            let interpolated = matches!(x.unit, Unitness::Interpolated(_));
            let t = self.event(
                f,
                h,
                EventKind::UnnormalizedNormal {
                    operand: self.site(f, *xh),
                    origin: origin.clone(),
                    interpolated,
                },
            );
            out.tags = join_tags(&out.tags, &[t]);
        }
    }

    fn length(&self, x: &Val, v: &mut Val) {
        v.set_range(if x.unit == Unitness::Unit {
            Iv::pt(1.0)
        } else {
            Iv::NONNEG
        });
        v.space = Sp::None;
        v.key = hash_of(("length", x.key));
        v.dist = Self::distance_of(x).map(|l| (l, Mono::Increasing));
    }

    /// The light whose distance a vector's length is (`lightPos - P`).
    fn distance_of(x: &Val) -> Option<Light> {
        match &x.lin {
            Some(lin) => match lin.sense(x.space) {
                Some((Sense::ToLight(l), _, false)) if l != Light::Directional => Some(l),
                _ => None,
            },
            None if x.has(dep::ATTR_POSITION) && !x.has(dep::ATTR_NORMAL) => {
                light_of_position(x.deps)
            }
            None => None,
        }
    }

    fn pow(&mut self, f: &Frame<'a>, h: H, args: &[H], vals: &[Val], v: &mut Val) {
        let (x, y) = (&vals[0], &vals[1]);
        // A highlight (the shininess, or a constant exponent no gamma curve has) of a cosine
        // that is neither `vR·vE` nor `N·vH`.
        v.deps &= !dep::SPEC_PAIR;
        let highlight = dep::has(y.deps, Quantity::Ns) || y.lax.is_const() && y.lax.lo >= 4.0;
        if let (Some(pair), true) = (SpecPair::of(x.deps), highlight) {
            let base = self.site(f, args[0]);
            let dir_light = dep::has(x.deps, Quantity::DirLightDir)
                || dep::has(x.deps, Quantity::DirLightDirView);
            let t = self.event(
                f,
                h,
                EventKind::SpecularVectors {
                    base,
                    pair,
                    dir_light,
                },
            );
            v.tags = join_tags(&v.tags, &[t]);
        }
        // A highlight: its base's cosine is no longer a diffuse candidate.
        v.deps &= !dep::COS_OTHER;
        let range = |b: Iv, e: Iv| {
            if b.lo >= 0.0 {
                if b.hi <= 1.0 && e.lo >= 0.0 {
                    Iv::ZERO_ONE
                } else {
                    Iv::NONNEG
                }
            } else {
                Iv::TOP
            }
        };
        v.lax = range(x.lax, y.lax);
        v.strict = range(x.strict, y.strict);
        v.space = x.space;
        v.dist = match x.dist {
            Some(d) if y.lax.is_const() && y.lax.lo > 0.0 && x.lax.lo >= 0.0 => Some(d),
            _ => None,
        };
        // A power of a view-dependent or normal-dependent cosine, or with the shininess: a
        // highlight (gamma correction of a lit colour counts too: it only hides a finding).
        if x.has(dep::VIEW | dep::ATTR_NORMAL) || dep::has(y.deps, Quantity::Ns) {
            v.deps |= dep::SPEC;
            self.log.specular_pows.push((self.site(f, h), self.stage));
        }
        let tag = if x.lax.can_neg() {
            Some(EventKind::UnclampedPow {
                base: self.site(f, args[0]),
                base_range: x.lax,
            })
        } else if x.lax.has_zero() && y.lax.lo <= 0.0 && y.lax.lo.is_finite() {
            // An exponent of unknown range (a texture sample, an unknown input) is no evidence
            // either way: only a range the program, its material or a role bounds says it can
            // reach 0.
            Some(EventKind::PowZeroExponent {
                base: self.site(f, args[0]),
                exponent: self.site(f, args[1]),
                exponent_range: y.lax,
                shader_fault: y.strict.lo <= 0.0,
            })
        } else {
            None
        };
        if let Some(kind) = tag {
            let t = self.event(f, h, kind);
            v.tags = join_tags(&v.tags, &[t]);
        }
    }

    fn dot(&mut self, f: &Frame<'a>, h: H, args: &[H], vals: &[Val], v: &mut Val) {
        let (a, b) = (&vals[0], &vals[1]);
        let n = self.vec_size(f, args[0]) as f64;
        self.combine_spaces(f, h, (a, args[0]), (b, args[1]), v);
        v.space = Sp::None;
        let same = a.key == b.key && a.key != 0;
        let range = |x: Iv, y: Iv| {
            if same {
                Iv::NONNEG
            } else if a.unit == Unitness::Unit && b.unit == Unitness::Unit {
                Iv::UNIT
            } else {
                (x * y).scale(n)
            }
        };
        v.lax = range(a.lax, b.lax);
        v.strict = range(a.strict, b.strict);
        v.key = hash_of(("dot", a.key.min(b.key), a.key.max(b.key)));
        if same {
            v.dist = Self::distance_of(a).map(|l| (l, Mono::Increasing));
            return;
        }
        self.check_units(f, h, &[(a, args[0]), (b, args[1])], v);
        // A cosine of the normal and a light direction: the lecture's N . vL.
        let sense = |x: &Val| x.lin.as_ref().and_then(|l| l.sense(x.space)).map(|s| s.0);
        let light_dir = |x: &Val| match sense(x) {
            Some(Sense::ToLight(l)) => Some(l),
            None if x.has(dep::light_geometry())
                && !x.has(dep::ATTR_NORMAL | dep::VIEW)
                && x.lin.is_none() =>
            {
                Some(light_of_position(x.deps).unwrap_or(Light::Directional))
            }
            _ => None,
        };
        let normal = |x: &Val| Self::is_normal(x);
        let light = match (normal(a), normal(b)) {
            (true, false) => light_dir(b),
            (false, true) => light_dir(a),
            _ => None,
        };
        // Any cosine of the normal with something the lights decide (N.L, N.H, R.V) is lighting,
        // for the shading-stage note.
        let lit_bit = match self.stage {
            Stage::Vertex => dep::LIT_VERTEX,
            _ => dep::LIT_FRAGMENT,
        };
        let both = a.deps | b.deps;
        if both & dep::ATTR_NORMAL != 0 && both & dep::light_geometry() != 0 {
            v.deps |= lit_bit;
        }
        // The highlight cosines, `R·V` and `N·H`, are a highlight's base, not a diffuse factor
        // (`N·V` alone is not: a headlight at the camera makes it the diffuse cosine).
        let other = both & dep::VIEW != 0
            && (both & dep::REFLECTED != 0
                || both & dep::ATTR_NORMAL != 0 && both & dep::light_geometry() != 0);
        if light.is_none() && other {
            v.deps |= dep::COS_OTHER;
        } else {
            v.deps &= !dep::COS_OTHER;
        }
        // Which vectors, for `specular-vectors` where a `pow` raises this cosine; a cosine read
        // into another cosine (`2.0 * dot(N, L) * N - L`) is not that cosine.
        v.deps &= !dep::SPEC_PAIR;
        if let Some(p) = spec_pair(a, b) {
            v.deps |= p.bits();
        }
        // `dot(N, dirLightDir)`: the direction the light travels, used as the direction
        // towards it.
        for (n, x, xh) in [(a, b, args[1]), (b, a, args[0])] {
            if let (Some((Sense::Normal, sn)), Some((Sense::ToLight(Light::Directional), sl))) =
                (signed_sense(n), signed_sense(x))
            {
                if sn * sl < 0.0 {
                    let operand = self.site(f, xh);
                    let t = self.event(f, h, EventKind::LightDirectionSign { operand });
                    v.tags = join_tags(&v.tags, &[t]);
                }
            }
        }
        // `dot(N, lightPos)` or `dot(N, normalize(lightPos))`: the surface point was never
        // subtracted, so every point of the object gets the same direction.
        for (n, x, xh) in [(a, b, args[1]), (b, a, args[0])] {
            if !normal(n) {
                continue;
            }
            let light = position_alone(x).or_else(|| {
                (x.deps & dep::POSITION_AS_DIRECTION != 0)
                    .then(|| light_of_position(x.deps))
                    .flatten()
            });
            if let Some(light) = light {
                let operand = self.site(f, xh);
                let t = self.event(f, h, EventKind::PositionAsDirection { light, operand });
                v.tags = join_tags(&v.tags, &[t]);
            }
        }
        if let Some(light) = light {
            v.deps |= lit_bit;
            if !self.log.first_cosine.iter().any(|(s, _)| *s == self.stage) {
                let site = self.site(f, h);
                self.log.first_cosine.push((self.stage, site));
            }
            if v.lax.can_neg() {
                let t = self.event(f, h, EventKind::UnclampedDiffuse { light });
                v.tags = join_tags(&v.tags, &[t]);
            }
        }
    }

    fn normalize(&mut self, f: &Frame<'a>, h: H, arg: H, x: &Val, v: &mut Val) {
        // `normalize(-P)` of a world-space position: the view-space habit of a camera at the
        // origin.
        if let (Some(l), Sp::In(s @ (Space::World | Space::Object))) = (&x.lin, x.space) {
            if matches!(l.terms.as_slice(), [(Atom::Surf, c)] if *c < 0.0) {
                let t = self.mix_event(f, h, (s, arg), (Space::View, h), MixOp::EyeAtOrigin);
                v.tags = join_tags(&v.tags, &[t]);
            }
        }
        // `normalize(lightPos)`: a position with nothing subtracted.
        if position_alone(x).is_some() {
            v.deps |= dep::POSITION_AS_DIRECTION;
        }
        v.space = x.space;
        v.unit = Unitness::Unit;
        v.set_range(Iv::UNIT);
        v.key = hash_of(("normalize", x.key));
        let terms = x.lin.as_ref().and_then(|l| l.terms(x.space));
        if terms
            .as_ref()
            .is_some_and(|t| t.iter().any(|t| t.sense == Sense::ToEye))
        {
            v.deps |= dep::VIEW;
        }
        v.lin = match terms.as_deref() {
            Some([one]) => Some(Lin::atom(Atom::Unit(one.sense), one.coeff.signum())),
            // A half vector keeps its senses and signs (not its weights), for
            // `specular-vectors`.
            Some([p, q]) if half_pair(p.sense, q.sense) => Some(
                Lin::atom(Atom::Along(p.sense), p.coeff.signum())
                    .add(&Lin::atom(Atom::Along(q.sense), q.coeff.signum()))
                    .scaled(),
            ),
            _ => None,
        };
        if let Some((class, what)) = zero_class(x, terms.as_deref()) {
            let travel_dir = terms.as_deref().is_some_and(|t| {
                t.iter()
                    .any(|t| t.sense == Sense::ToLight(Light::Directional) && t.coeff < 0.0)
            });
            let t = self.event(
                f,
                h,
                EventKind::ZeroNormalize {
                    class,
                    what,
                    travel_dir,
                },
            );
            v.tags = join_tags(&v.tags, &[t]);
        }
    }
}

fn sense_words(s: Sense) -> &'static str {
    match s {
        Sense::ToLight(_) => "the direction to the light",
        Sense::ToEye => "the direction to the viewer",
        Sense::Normal => "the normal",
        Sense::Axis(_) => "the spot light's axis",
        Sense::Mirror(_) => "the light's reflection vector",
        Sense::MirrorEye => "the viewer's reflection vector",
    }
}

/// Whether `normalize(x)` can see a zero vector, and in which configuration.
fn zero_class(x: &Val, terms: Option<&[Term]>) -> Option<(ZeroClass, String)> {
    if x.is_zero() || x.lin.as_ref().is_some_and(|l| l.is_zero() && !l.scaled) {
        return Some((ZeroClass::Always, "it is always the zero vector".into()));
    }
    let terms = terms?;
    let [p, q] = terms else { return None };
    let scaled = x.lin.as_ref().is_some_and(|l| l.scaled);
    if p.unit && q.unit && !scaled && (p.coeff.abs() - q.coeff.abs()).abs() > 1e-9 {
        return None; // unit vectors of different weights never cancel
    }
    let opposite = p.coeff * q.coeff > 0.0; // a + b = 0 needs a = -b
    let (mut s1, mut s2) = (p.sense, q.sense);
    if s2 < s1 {
        std::mem::swap(&mut s1, &mut s2);
    }
    let pair = matches!(
        (s1, s2),
        (Sense::ToLight(_), Sense::ToEye)
            | (Sense::ToLight(_), Sense::Normal)
            | (Sense::ToEye, Sense::Normal)
    );
    if !pair {
        return None;
    }
    let (w1, w2) = (sense_words(s1), sense_words(s2));
    Some(if opposite {
        (
            ZeroClass::Unlit,
            format!("it is zero where {w1} is opposite to {w2}, where the surface is not lit"),
        )
    } else {
        (
            ZeroClass::Lit,
            format!(
                "it is zero where {w1} equals {w2}, a configuration that is lit and visible (for the light and the viewer: the centre of the highlight)"
            ),
        )
    })
}

fn half_pair(a: Sense, b: Sense) -> bool {
    matches!(
        (a, b),
        (Sense::ToLight(_), Sense::ToEye) | (Sense::ToEye, Sense::ToLight(_))
    )
}

/// The single sense a vector points in, with its sign.
fn signed_sense(x: &Val) -> Option<(Sense, f64)> {
    let (s, sign, _) = x.lin.as_ref()?.sense(x.space)?;
    Some((s, sign))
}

/// `reflect(I, N)` of a light or view direction: the mirror direction, with the sign
/// `reflect(-vL, N) = vR` gives (`reflect` is linear in `I`).
fn mirror_of(i: &Val, n: &Val) -> Option<Lin> {
    if !matches!(signed_sense(n), Some((Sense::Normal, _))) {
        return None;
    }
    let (s, sign, unit) = i.lin.as_ref()?.sense(i.space)?;
    let m = match s {
        Sense::ToLight(l) => Sense::Mirror(l),
        Sense::ToEye => Sense::MirrorEye,
        _ => return None,
    };
    let unit = unit && n.unit == Unitness::Unit;
    let atom = if unit { Atom::Unit(m) } else { Atom::Along(m) };
    Some(Lin::atom(atom, -sign))
}

/// The half vector's two signs, `(light, eye)`, when `x` is a combination of the direction to a
/// light and the direction to the viewer.
fn half_signs(x: &Val) -> Option<(f64, f64)> {
    let t = x.lin.as_ref()?.terms(x.space)?;
    match t.as_slice() {
        [p, q] => match (p.sense, q.sense) {
            (Sense::ToLight(_), Sense::ToEye) => Some((p.coeff.signum(), q.coeff.signum())),
            (Sense::ToEye, Sense::ToLight(_)) => Some((q.coeff.signum(), p.coeff.signum())),
            _ => None,
        },
        _ => None,
    }
}

/// A position in world or object space (relative to an origin that means nothing).
fn is_world_point(x: &Val) -> bool {
    x.lin.as_ref().is_some_and(|l| l.is_point())
        && matches!(x.space, Sp::In(Space::World | Space::Object))
}

/// The vectors of `dot(a, b)` when they cannot make a highlight: `None` for the right ones
/// (`vR·vE`, `reflect(-vE, N)·vL`, `N·vH`) and for whatever the analysis cannot name.
fn spec_pair(a: &Val, b: &Val) -> Option<SpecPair> {
    let known = |x: &Val| signed_sense(x).is_some() || half_signs(x).is_some();
    if is_world_point(a) && known(b) || is_world_point(b) && known(a) {
        return Some(SpecPair::Point);
    }
    // `N·vH` with a half vector of the wrong signs is `zero-normalize`'s finding (its
    // `normalize(vL - vE)` is undefined at the highlight's centre), not reported twice.
    if [(a, b), (b, a)].iter().any(|(x, y)| {
        matches!(signed_sense(x), Some((Sense::Normal, _))) && half_signs(y).is_some()
    }) {
        return None;
    }
    let (Some((s1, k1)), Some((s2, k2))) = (signed_sense(a), signed_sense(b)) else {
        return None;
    };
    let (s1, s2, k) = if s1 <= s2 {
        (s1, s2, k1 * k2)
    } else {
        (s2, s1, k1 * k2)
    };
    // `Sense` orders ToLight < ToEye < Normal < Axis < Mirror < MirrorEye.
    match (s1, s2) {
        (Sense::ToLight(_), Sense::Normal) => Some(SpecPair::NormalLight),
        (Sense::ToLight(_), Sense::ToEye) => Some(SpecPair::LightEye),
        (Sense::ToEye, Sense::Mirror(_)) | (Sense::ToLight(_), Sense::MirrorEye) => {
            (k < 0.0).then_some(SpecPair::MirrorSign)
        }
        (Sense::ToLight(_) | Sense::Normal, Sense::Mirror(_))
        | (Sense::ToEye | Sense::Normal, Sense::MirrorEye) => Some(SpecPair::MirrorOther),
        _ => None,
    }
}

/// The point or spot light whose position `x` is, unchanged but for a positive scale.
fn position_alone(x: &Val) -> Option<Light> {
    match x.lin.as_ref()?.terms.as_slice() {
        [(Atom::LightPos(l @ (Light::Point | Light::Spot)), c)] if *c > 0.0 => Some(*l),
        _ => None,
    }
}
