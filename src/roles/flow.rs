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
    /// Values stored in private globals (GLSL outputs such as `FragPos`).
    global_stores: HashMap<Handle<naga::GlobalVariable>, Vec<Handle<Expression>>>,
}

impl Walker<'_> {
    /// Every store of the function, nested blocks included, in statement order.
    fn collect(&mut self, block: &naga::Block) {
        crate::ir::for_each_statement(block, &mut |s, _| {
            if let Statement::Store { pointer, value } = s {
                match self.f.expressions[*pointer] {
                    Expression::LocalVariable(l) => self.stores.entry(l).or_default().push(*value),
                    Expression::GlobalVariable(g) => {
                        self.global_stores.entry(g).or_default().push(*value)
                    }
                    _ => {}
                }
            }
        });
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
        global_stores: HashMap::new(),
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

/// Uses kept per module: evidence, not proof, so a hostile program's millionth `cos` adds
/// nothing but time.
const MAX_USES: usize = 10_000;

/// Every telling use of a uniform in a module (the first [`MAX_USES`]).
pub fn uses(module: &naga::Module) -> Vec<(Read, Use)> {
    let mut out = Vec::new();
    for (_, f) in module.functions.iter() {
        uses_in(f, &mut out);
    }
    for ep in &module.entry_points {
        uses_in(&ep.function, &mut out);
    }
    out.truncate(MAX_USES);
    out
}

/// A factor of the product that makes the clip-space position.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Factor {
    /// A uniform read (the stage keeps the matrices).
    Uniform(Read),
    /// A value made from a vertex input (the position attribute).
    Vertex,
    /// A WGSL entry point's argument (or a member of one), by index.
    Argument(u32, Option<u32>),
}

impl Walker<'_> {
    /// The factors of a product, left to right, through locals a value is stored in.
    fn factors(&self, e: Handle<Expression>, depth: u32, out: &mut Vec<Factor>) {
        if depth > 8 || out.len() > 16 {
            return;
        }
        match self.f.expressions[e] {
            Expression::Binary {
                op: naga::BinaryOperator::Multiply,
                left,
                right,
            } => {
                self.factors(left, depth + 1, out);
                self.factors(right, depth + 1, out);
            }
            Expression::Load { pointer } => match self.f.expressions[pointer] {
                Expression::LocalVariable(l) => {
                    let stored: Vec<Handle<Expression>> = self.f.local_variables[l]
                        .init
                        .into_iter()
                        .chain(self.stores.get(&l).into_iter().flatten().copied())
                        .collect();
                    if let [one] = stored.as_slice() {
                        self.factors(*one, depth + 1, out);
                    }
                }
                Expression::GlobalVariable(g)
                    if self.global_stores.get(&g).is_some_and(|v| v.len() == 1) =>
                {
                    self.factors(self.global_stores[&g][0], depth + 1, out)
                }
                _ => {
                    let mut reads = Vec::new();
                    self.pointer(pointer, depth, &mut reads);
                    match reads.pop() {
                        Some(r) => out.push(Factor::Uniform(r)),
                        None => out.push(Factor::Vertex),
                    }
                }
            },
            // `vec4(p, 1.0)`: the product that made `p`, if any.
            Expression::Compose { ref components, .. } => {
                let mut inner = Vec::new();
                if let Some(first) = components.first() {
                    self.factors(*first, depth + 1, &mut inner);
                }
                if inner
                    .iter()
                    .any(|f| matches!(f, Factor::Uniform(_) | Factor::Argument(..)))
                {
                    out.extend(inner);
                } else {
                    out.push(Factor::Vertex);
                }
            }
            Expression::AccessIndex { base, index }
                if matches!(self.f.expressions[base], Expression::FunctionArgument(_)) =>
            {
                if let Expression::FunctionArgument(i) = self.f.expressions[base] {
                    out.push(Factor::Argument(i, Some(index)));
                }
            }
            // A component or swizzle of a product (`vec3(M * p)`, `q.x`) is that product.
            Expression::Swizzle { vector: base, .. } | Expression::AccessIndex { base, .. } => {
                let mut inner = Vec::new();
                self.factors(base, depth + 1, &mut inner);
                if inner
                    .iter()
                    .any(|f| matches!(f, Factor::Uniform(_) | Factor::Argument(..)))
                {
                    out.extend(inner);
                } else {
                    out.push(Factor::Vertex);
                }
            }
            Expression::FunctionArgument(i) => out.push(Factor::Argument(i, None)),
            Expression::Splat { .. } => out.push(Factor::Vertex),
            Expression::As { expr, .. } => self.factors(expr, depth + 1, out),
            _ => {}
        }
    }
}

fn is_position_store(f: &Function, module: &naga::Module, pointer: Handle<Expression>) -> bool {
    match f.expressions[pointer] {
        Expression::GlobalVariable(g) => {
            module.global_variables[g].name.as_deref() == Some("gl_Position")
        }
        Expression::AccessIndex { base, index } => {
            // WGSL: `out.position = ...` into a local of the output struct.
            if let Expression::LocalVariable(l) = f.expressions[base] {
                let ty = f.local_variables[l].ty;
                if let naga::TypeInner::Struct { members, .. } = &module.types[ty].inner {
                    return members.get(index as usize).is_some_and(|m| {
                        matches!(
                            m.binding,
                            Some(naga::Binding::BuiltIn(naga::BuiltIn::Position { .. }))
                        )
                    });
                }
            }
            false
        }
        _ => false,
    }
}

/// The products stored as the clip-space position (`gl_Position`, a WGSL output's
/// `@builtin(position)` member, or a vertex entry point's returned position), as factors.
pub(crate) fn position_products(module: &naga::Module) -> Vec<Vec<Factor>> {
    let mut out = Vec::new();
    let fns = module.functions.iter().map(|(_, f)| (f, false)).chain(
        module
            .entry_points
            .iter()
            .filter(|e| e.stage == naga::ShaderStage::Vertex)
            .map(|e| (&e.function, true)),
    );
    for (f, entry) in fns {
        let mut w = Walker {
            f,
            stores: HashMap::new(),
            global_stores: HashMap::new(),
        };
        w.collect(&f.body);
        let mut values = Vec::new();
        // Stores and returns anywhere in the body: loops and switch cases too.
        let mut returns = Vec::new();
        crate::ir::for_each_statement(&f.body, &mut |s, _| match s {
            Statement::Store { pointer, value } if is_position_store(f, module, *pointer) => {
                values.push(*value)
            }
            Statement::Return { value: Some(v) } => returns.push(*v),
            _ => {}
        });
        if entry {
            if let Some(result) = &f.result {
                for r in returns {
                    match (&result.binding, &f.expressions[r]) {
                        (Some(naga::Binding::BuiltIn(naga::BuiltIn::Position { .. })), _) => {
                            values.push(r)
                        }
                        (None, Expression::Compose { components, .. }) => {
                            if let naga::TypeInner::Struct { members, .. } =
                                &module.types[result.ty].inner
                            {
                                for (m, c) in members.iter().zip(components) {
                                    if matches!(
                                        m.binding,
                                        Some(naga::Binding::BuiltIn(
                                            naga::BuiltIn::Position { .. }
                                        ))
                                    ) {
                                        values.push(*c);
                                    }
                                }
                            }
                        }
                        _ => {}
                    }
                }
            }
        }
        for v in values {
            let mut factors = Vec::new();
            w.factors(v, 0, &mut factors);
            if factors.iter().any(|f| matches!(f, Factor::Uniform(_))) {
                out.push(factors);
            }
        }
    }
    out
}

/// Every product in a module's vertex-stage code (functions and vertex entry points), as
/// factors, for finding which input a normal matrix multiplies.
pub(crate) fn vertex_products(module: &naga::Module) -> Vec<Vec<Factor>> {
    let mut out = Vec::new();
    let fns = module.functions.iter().map(|(_, f)| f).chain(
        module
            .entry_points
            .iter()
            .filter(|e| e.stage == naga::ShaderStage::Vertex)
            .map(|e| &e.function),
    );
    for f in fns {
        let mut w = Walker {
            f,
            stores: HashMap::new(),
            global_stores: HashMap::new(),
        };
        w.collect(&f.body);
        for (h, e) in f.expressions.iter() {
            if let Expression::Binary {
                op: naga::BinaryOperator::Multiply,
                ..
            } = e
            {
                let mut factors = Vec::new();
                w.factors(h, 0, &mut factors);
                if factors.len() >= 2 {
                    out.push(factors);
                }
            }
        }
    }
    out
}

/// The location of the vertex input a factor reads: a GLSL input's private copy (stored from
/// the entry point's argument), or a WGSL argument (or member).
pub(crate) fn input_location(module: &naga::Module, factor: &Factor) -> Option<u32> {
    let ep = module
        .entry_points
        .iter()
        .find(|e| e.stage == naga::ShaderStage::Vertex)?;
    let f = &ep.function;
    let location = |i: u32, member: Option<u32>| -> Option<u32> {
        let arg = f.arguments.get(i as usize)?;
        let binding = match member {
            None => arg.binding.as_ref(),
            Some(m) => match &module.types[arg.ty].inner {
                naga::TypeInner::Struct { members, .. } => {
                    members.get(m as usize)?.binding.as_ref()
                }
                _ => None,
            },
        };
        match binding {
            Some(naga::Binding::Location { location, .. }) => Some(*location),
            _ => None,
        }
    };
    match factor {
        Factor::Argument(i, m) => location(*i, *m),
        Factor::Uniform(r)
            if module.global_variables[r.global].space == naga::AddressSpace::Private =>
        {
            // The entry point copies its argument into the private global.
            f.body.iter().find_map(|s| match s {
                Statement::Store { pointer, value } => {
                    let into = matches!(f.expressions[*pointer], Expression::GlobalVariable(g) if g == r.global);
                    match (into, &f.expressions[*value]) {
                        (true, Expression::FunctionArgument(i)) => location(*i, None),
                        (true, Expression::AccessIndex { base, index }) => match f.expressions[*base] {
                            Expression::FunctionArgument(i) => location(i, Some(*index)),
                            _ => None,
                        },
                        _ => None,
                    }
                }
                _ => None,
            })
        }
        _ => None,
    }
}
