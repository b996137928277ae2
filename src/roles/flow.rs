//! Dataflow evidence from naga's IR: how the shader uses a uniform leaf, where its name does not
//! say. In: a unit's module. Out: for each use found, the leaf it reads (global + access path)
//! and what the use shows: the exponent of a `pow` (a shininess), the argument of `radians`
//! (degrees) or of `cos` directly (radians).
//!
//! Loads are followed through member and index accesses, conversions, swizzles and local
//! variables a value is stored in (four levels), not through function arguments.

use std::collections::HashMap;

use naga::{Expression, Function, Handle, LocalVariable, MathFunction, Statement};

/// What a use shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Use {
    PowExponent,
    Degrees,
    Radians,
}

/// A read of a uniform: the global and the member/index chain (`None`: a dynamic index).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Read {
    pub global: Handle<naga::GlobalVariable>,
    pub chain: Vec<Option<u32>>,
}

impl Read {
    /// Whether this read is of the leaf at `access` (or one component of it).
    pub fn reads(&self, global: Handle<naga::GlobalVariable>, access: &[u32]) -> bool {
        self.global == global
            && self.chain.len() >= access.len()
            && self.chain.len() <= access.len() + 1
            && access
                .iter()
                .zip(&self.chain)
                .all(|(a, c)| c.is_none_or(|c| c == *a))
    }
}

struct Walker<'f> {
    f: &'f Function,
    stores: HashMap<Handle<LocalVariable>, Vec<Handle<Expression>>>,
}

impl Walker<'_> {
    fn collect(&mut self, block: &naga::Block) {
        for s in block.iter() {
            match s {
                Statement::Store { pointer, value } => {
                    if let Expression::LocalVariable(l) = self.f.expressions[*pointer] {
                        self.stores.entry(l).or_default().push(*value);
                    }
                }
                Statement::Block(b) => self.collect(b),
                Statement::If { accept, reject, .. } => {
                    self.collect(accept);
                    self.collect(reject);
                }
                Statement::Loop {
                    body, continuing, ..
                } => {
                    self.collect(body);
                    self.collect(continuing);
                }
                Statement::Switch { cases, .. } => {
                    for c in cases {
                        self.collect(&c.body);
                    }
                }
                _ => {}
            }
        }
    }

    fn value(&self, e: Handle<Expression>, depth: u32, out: &mut Vec<Read>) {
        if depth > 4 {
            return;
        }
        match self.f.expressions[e] {
            Expression::Load { pointer } => self.pointer(pointer, depth, out),
            Expression::As { expr, .. }
            | Expression::Splat { value: expr, .. }
            | Expression::Swizzle { vector: expr, .. } => self.value(expr, depth, out),
            Expression::AccessIndex { base, index } => {
                let mut inner = Vec::new();
                self.value(base, depth, &mut inner);
                out.extend(inner.into_iter().map(|mut r| {
                    r.chain.push(Some(index));
                    r
                }));
            }
            Expression::Access { base, .. } => {
                let mut inner = Vec::new();
                self.value(base, depth, &mut inner);
                out.extend(inner.into_iter().map(|mut r| {
                    r.chain.push(None);
                    r
                }));
            }
            _ => {}
        }
    }

    fn pointer(&self, p: Handle<Expression>, depth: u32, out: &mut Vec<Read>) {
        match self.f.expressions[p] {
            Expression::GlobalVariable(global) => out.push(Read {
                global,
                chain: Vec::new(),
            }),
            Expression::AccessIndex { base, index } => {
                let mut inner = Vec::new();
                self.pointer(base, depth, &mut inner);
                out.extend(inner.into_iter().map(|mut r| {
                    r.chain.push(Some(index));
                    r
                }));
            }
            Expression::Access { base, .. } => {
                let mut inner = Vec::new();
                self.pointer(base, depth, &mut inner);
                out.extend(inner.into_iter().map(|mut r| {
                    r.chain.push(None);
                    r
                }));
            }
            Expression::LocalVariable(l) => {
                if let Some(init) = self.f.local_variables[l].init {
                    self.value(init, depth + 1, out);
                }
                for v in self.stores.get(&l).into_iter().flatten() {
                    self.value(*v, depth + 1, out);
                }
            }
            _ => {}
        }
    }
}

fn uses_in(f: &Function, out: &mut Vec<(Read, Use)>) {
    let mut w = Walker {
        f,
        stores: HashMap::new(),
    };
    w.collect(&f.body);
    for (_, e) in f.expressions.iter() {
        let Expression::Math { fun, arg, arg1, .. } = *e else {
            continue;
        };
        let (what, of) = match fun {
            MathFunction::Pow => match arg1 {
                Some(a) => (Use::PowExponent, a),
                None => continue,
            },
            MathFunction::Radians => (Use::Degrees, arg),
            MathFunction::Cos | MathFunction::Sin | MathFunction::Tan => {
                if matches!(
                    f.expressions[arg],
                    Expression::Math {
                        fun: MathFunction::Radians,
                        ..
                    }
                ) {
                    continue;
                }
                (Use::Radians, arg)
            }
            _ => continue,
        };
        let mut reads = Vec::new();
        w.value(of, 0, &mut reads);
        out.extend(reads.into_iter().map(|r| (r, what)));
    }
}

/// Every telling use of a uniform in a module.
pub fn uses(module: &naga::Module) -> Vec<(Read, Use)> {
    let mut out = Vec::new();
    for (_, f) in module.functions.iter() {
        uses_in(f, &mut out);
    }
    for ep in &module.entry_points {
        uses_in(&ep.function, &mut out);
    }
    out
}
