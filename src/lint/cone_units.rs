//! `spot-cone-units`: a spot cone's angle in the wrong unit.
//!
//! In: the program's IR and its roles. Out: one warning per place. Rules, on the expressions as
//! written (through negations, conversions and locals stored once):
//! - `cos`/`sin`/`tan` of a dot product: the cosine of a cosine (`cos(dot(-L, D))`);
//! - `cos`/`sin`/`tan` of a value multiplied by 180/π (≈ 57.3, or 180 and divided by π): the
//!   argument was turned into degrees, and GLSL's `cos` takes radians;
//! - a dot product compared with a cone angle in degrees (a uniform whose role is the spot's
//!   total width or falloff start in degrees): a cosine against degrees;
//! - `radians` of a cone angle whose role is already radians or a cosine.

use naga::{BinaryOperator as B, Expression as E, Function, Handle, MathFunction as M};

use super::{Finding, RuleCx};
use crate::diagnostics::Diagnostic;
use crate::roles::{Quantity, Roles};

/// One expression, through what does not change what it is (negation, conversion, a local
/// stored once).
fn strip(f: &Function, mut e: Handle<E>) -> Handle<E> {
    for _ in 0..8 {
        e = match f.expressions[e] {
            E::Unary { expr, .. } | E::As { expr, .. } => expr,
            E::Load { pointer } => match f.expressions[pointer] {
                E::LocalVariable(l) => match single_store(f, l) {
                    Some(v) => v,
                    None => return e,
                },
                _ => return e,
            },
            _ => return e,
        };
    }
    e
}

fn single_store(f: &Function, l: Handle<naga::LocalVariable>) -> Option<Handle<E>> {
    let mut found = f.local_variables[l].init.into_iter().collect::<Vec<_>>();
    crate::ir::for_each_statement(&f.body, &mut |s, _| {
        if let naga::Statement::Store { pointer, value } = s {
            if matches!(f.expressions[*pointer], E::LocalVariable(x) if x == l) {
                found.push(*value);
            }
        }
    });
    match found.as_slice() {
        [one] => Some(*one),
        _ => None,
    }
}

fn is_dot(f: &Function, e: Handle<E>) -> bool {
    matches!(f.expressions[strip(f, e)], E::Math { fun: M::Dot, .. })
}

fn literal(f: &Function, e: Handle<E>) -> Option<f64> {
    match f.expressions[strip(f, e)] {
        E::Literal(naga::Literal::F32(x)) => Some(f64::from(x)),
        E::Literal(naga::Literal::F64(x)) => Some(x),
        E::Literal(naga::Literal::AbstractFloat(x)) => Some(x),
        _ => None,
    }
}

/// Whether `e` multiplies by 180/π: a factor ≈ 57.3, or a factor ≈ 180 in a product that
/// divides by ≈ π.
fn to_degrees(f: &Function, e: Handle<E>) -> bool {
    let mut factors = Vec::new();
    let mut divisors = Vec::new();
    fn collect(
        f: &Function,
        e: Handle<E>,
        num: bool,
        fs: &mut Vec<f64>,
        ds: &mut Vec<f64>,
        depth: u32,
    ) {
        if depth > 6 {
            return;
        }
        match f.expressions[strip(f, e)] {
            E::Binary {
                op: B::Multiply,
                left,
                right,
            } => {
                collect(f, left, num, fs, ds, depth + 1);
                collect(f, right, num, fs, ds, depth + 1);
            }
            E::Binary {
                op: B::Divide,
                left,
                right,
            } => {
                collect(f, left, num, fs, ds, depth + 1);
                collect(f, right, !num, fs, ds, depth + 1);
            }
            _ => {
                if let Some(x) = literal(f, e) {
                    if num {
                        fs.push(x)
                    } else {
                        ds.push(x)
                    }
                }
            }
        }
    }
    collect(f, e, true, &mut factors, &mut divisors, 0);
    let near = |x: f64, y: f64| (x - y).abs() <= 0.01 * y;
    factors.iter().any(|&x| near(x, 57.2958))
        || factors.iter().any(|&x| near(x, 180.0))
            && divisors.iter().any(|&x| near(x, std::f64::consts::PI))
}

/// The role of the uniform leaf `e` reads, if it reads one whole.
fn role_of(roles: &Roles, unit: usize, f: &Function, e: Handle<E>) -> Option<Quantity> {
    let mut e = strip(f, e);
    if let E::Load { pointer } = f.expressions[e] {
        e = pointer;
    }
    let mut access = Vec::new();
    let global = loop {
        match f.expressions[e] {
            E::AccessIndex { base, index } => {
                access.push(Some(index));
                e = base;
            }
            E::Access { base, .. } => {
                access.push(None);
                e = base;
            }
            E::GlobalVariable(g) => break g,
            _ => return None,
        }
    };
    access.reverse();
    let leaf = roles.leaves.iter().find(|l| {
        l.unit == unit
            && l.global == global
            && l.access.len() == access.len()
            && l.access
                .iter()
                .zip(&access)
                .all(|(a, b)| b.is_none_or(|b| b == *a))
    })?;
    roles.get(&leaf.path)?.quantity
}

fn degrees(q: Quantity) -> bool {
    matches!(
        q,
        Quantity::SpotLightTotalWidth | Quantity::SpotLightFalloffStart
    )
}

fn not_degrees(q: Quantity) -> bool {
    matches!(
        q,
        Quantity::SpotLightCosTotalWidth
            | Quantity::SpotLightCosFalloffStart
            | Quantity::SpotLightRadTotalWidth
            | Quantity::SpotLightRadFalloffStart
    )
}

pub(crate) fn check(cx: &RuleCx<'_>, roles: &Roles) -> Vec<Finding> {
    let mut out = Vec::new();
    for (ui, unit) in cx.program.units.iter().enumerate() {
        let m = &unit.module;
        let fns = m
            .functions
            .iter()
            .map(|(_, f)| f)
            .chain(m.entry_points.iter().map(|e| &e.function));
        for f in fns {
            for (h, e) in f.expressions.iter() {
                let span = || crate::lint::analysis::interp::expression_span(cx.db, unit, f, h, 0);
                let found: Option<(String, &str, String)> = match *e {
                    E::Math { fun: M::Cos | M::Sin | M::Tan, arg, .. } if is_dot(f, arg) => Some((
                        "the cosine of a cosine: this `dot` of unit vectors is already cos θ".into(),
                        "`cos` of a dot product",
                        "compare the dot product itself with the cone's cosine: `dot(-L, D) > cos(radians(angle))`".into(),
                    )),
                    E::Math { fun: M::Cos | M::Sin | M::Tan, arg, .. } if to_degrees(f, arg) => Some((
                        "the angle is turned into degrees (× 180/π) before `cos`, which takes radians".into(),
                        "`cos` of degrees",
                        "convert degrees to radians instead: `cos(radians(angleInDegrees))`, or `angle * 3.14159 / 180.0`".into(),
                    )),
                    E::Binary { op: B::Less | B::LessEqual | B::Greater | B::GreaterEqual, left, right } => {
                        let pair = [(left, right), (right, left)];
                        pair.iter().find_map(|&(a, b)| {
                            let q = role_of(roles, ui, f, b)?;
                            (is_dot(f, a) && degrees(q)).then(|| (
                                format!("a cosine is compared with `{}`, an angle in degrees", q.name()),
                                "cosine against degrees",
                                "compare cosines: `dot(-L, D) > cos(radians(angle))`".to_string(),
                            ))
                        })
                    }
                    E::Math { fun: M::Radians, arg, .. } => role_of(roles, ui, f, arg)
                        .filter(|q| not_degrees(*q))
                        .map(|q| (
                            format!("`radians` of `{}`, which is not in degrees", q.name()),
                            "`radians` of a value already in radians or a cosine",
                            "drop the `radians`, or pass the angle in degrees".to_string(),
                        )),
                    _ => None,
                };
                let Some((message, label, help)) = found else {
                    continue;
                };
                let mut d = Diagnostic::warning("spot-cone-units", format!("spot cone: {message}"));
                d = match span() {
                    Some(s) => d.with_span(s, label),
                    None => d.in_file(unit.file),
                };
                d = d
                    .with_note("why it matters: the lecture's spot light compares cos θ (the dot of the axis and the direction to the point) with the cosines of its angles; GLSL's `cos` takes radians")
                    .with_help(help);
                out.push(Finding::new(d, format!("dataflow: {label}")));
            }
        }
    }
    out.sort_by(|a, b| {
        a.diagnostic
            .primary
            .as_ref()
            .map(|p| (p.file, p.range.start))
            .cmp(
                &b.diagnostic
                    .primary
                    .as_ref()
                    .map(|p| (p.file, p.range.start)),
            )
    });
    out.dedup_by(|a, b| {
        a.diagnostic.primary.is_some() && a.diagnostic.primary == b.diagnostic.primary
    });
    out
}
