//! The abstract interpreter: one entry point of one naga module, in statement order.
//!
//! In: a unit, an entry point and the abstract values of its inputs. Out: the abstract value of
//! its result, plus events and log entries in the shared [`Ctx`]. Rules:
//! - expressions are evaluated at their `Emit`, so a `Load` sees the store before it; locals,
//!   private globals (the GLSL front end's copies of `in`/`out`) and out-parameters live in one
//!   environment keyed by frame and slot;
//! - calls are inlined with the argument values (context-sensitive, depth-limited), so a
//!   `Specular(Ks, I, N, L, V, Ns)` helper is analysed with what each call passes;
//! - `if` conditions refine the compared value in each branch (`d > 0.0 ? pow(d, Ns) : 0.0`),
//!   by value number, so a recomputed `dot(N, L)` is refined too; `select` evaluates its arms
//!   under the same refinement; loops iterate to a fixpoint with widening;
//! - uniforms get their facts from their role in the binding profile (by member name, as the
//!   renderer binds them).

use std::collections::BTreeMap;

use naga::{BinaryOperator as B, Expression as E, Statement as S, TypeInner};

use super::domain::*;
use super::events::*;
use crate::diagnostics::{SourceDb, Span};
use crate::front::{Program, Unit};
use crate::roles::profile::{Attribute, Profile, Quantity, Space, SpaceRole};
use crate::source::Stage;

pub(crate) type Env = BTreeMap<Slot, Av>;

/// Deepest call chain inlined (GLSL has no recursion; this bounds pathological inputs).
const MAX_DEPTH: u32 = 24;
/// Loop iterations before widening.
const LOOP_ROUNDS: usize = 3;
/// Loops nested deeper than this run one pass over a head where every slot the loop may store
/// to is unknown (sound without iterating), so the work is linear, not exponential, in the
/// nesting: each iterated level multiplies the passes of the levels inside it by up to 4.
const ITERATED_LOOP_NESTING: u32 = 2;
/// Interpreter steps for one program before the analysis stops with what it has.
pub(crate) const MAX_STEPS: u64 = 2_000_000;

/// Shared state of one program's analysis.
pub(crate) struct Ctx<'a> {
    pub db: &'a SourceDb,
    pub program: &'a Program,
    pub profile: &'a Profile,
    pub events: Events,
    pub log: Log,
    pub unit: usize,
    pub stage: Stage,
    next_frame: u32,
    depth: u32,
    /// Steps taken, to bound the work on adversarial inputs.
    pub steps: u64,
    /// Loops open around the statement being interpreted, across inlined calls.
    loop_nesting: u32,
}

/// Which function of the unit a frame runs, for event keys.
#[derive(Debug, Clone, Copy)]
enum FnKey {
    Fn(naga::Handle<naga::Function>),
    Entry(usize),
}

impl FnKey {
    fn id(self) -> u32 {
        match self {
            FnKey::Fn(h) => h.index() as u32,
            FnKey::Entry(i) => 1_000_000 + i as u32,
        }
    }
}

struct LoopAcc {
    breaks: Option<Env>,
    continues: Option<Env>,
}

/// A value number, the interval it is known to be in, and whether it is known not to be NaN (a
/// comparison that held: NaN compares false).
type Refinement = (u64, Iv, bool);

struct Frame<'a> {
    id: u32,
    key: FnKey,
    func: &'a naga::Function,
    info: &'a naga::valid::FunctionInfo,
    args: Vec<Av>,
    cache: Vec<Option<Av>>,
    ret: Option<Av>,
    ret_env: Option<Env>,
    loops: Vec<LoopAcc>,
    refine: Vec<Refinement>,
    pc: Vec<Tag>,
    /// While evaluating a `select` arm under a refinement: recomputed values, not cached.
    scratch: Option<BTreeMap<usize, Av>>,
}

fn join_env(a: Option<Env>, b: Option<Env>) -> Option<Env> {
    match (a, b) {
        (None, x) | (x, None) => x,
        (Some(mut a), Some(b)) => {
            for (k, v) in b {
                let joined = match a.get(&k) {
                    Some(old) => old.join(&v),
                    None => v,
                };
                a.insert(k, joined);
            }
            Some(a)
        }
    }
}

fn widen_env(old: &Env, new: &Env) -> Env {
    let mut out = new.clone();
    for (k, v) in out.iter_mut() {
        if let Some(o) = old.get(k) {
            widen_av(o, v);
        }
    }
    out
}

fn widen_av(old: &Av, new: &mut Av) {
    match (old, new) {
        (Av::V(o), Av::V(n)) => {
            n.lax = o.lax.widen(n.lax);
            n.strict = o.strict.widen(n.strict);
            if o.lin != n.lin {
                n.lin = None;
            }
            if o.dist != n.dist {
                n.dist = None;
            }
        }
        (Av::S(o), Av::S(n)) => o.iter().zip(n.iter_mut()).for_each(|(a, b)| widen_av(a, b)),
        (Av::A(o), Av::A(n)) => widen_av(o, n),
        _ => {}
    }
}

fn lit_f64(l: &naga::Literal) -> f64 {
    use naga::Literal as L;
    match *l {
        L::F64(x) => x,
        L::F32(x) => x as f64,
        L::F16(x) => f64::from(x),
        L::U16(x) => x as f64,
        L::I16(x) => x as f64,
        L::U32(x) => x as f64,
        L::I32(x) => x as f64,
        L::U64(x) => x as f64,
        L::I64(x) => x as f64,
        L::Bool(b) => f64::from(u8::from(b)),
        L::AbstractInt(x) => x as f64,
        L::AbstractFloat(x) => x,
    }
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// From a function name at `start`, the range up to its matching `)`.
fn call_extent(text: &str, start: usize) -> Option<std::ops::Range<usize>> {
    let rest = text.get(start..)?;
    let name_len = rest.find(|c: char| !is_ident(c))?;
    let after = &rest[name_len..];
    let open = name_len + (after.len() - after.trim_start().len());
    if !rest[open..].starts_with('(') {
        return None;
    }
    let mut depth = 0usize;
    for (i, c) in rest[open..].char_indices() {
        match c {
            '(' => depth += 1,
            ')' => {
                depth -= 1;
                if depth == 0 {
                    return Some(start..start + open + i + 1);
                }
            }
            _ => {}
        }
    }
    None
}

/// The start of the function name whose first argument starts at `arg`.
fn callee_before(text: &str, arg: usize) -> Option<usize> {
    let before = text.get(..arg)?;
    let trimmed = before.trim_end_matches(|c: char| c.is_whitespace() || c == '(');
    if trimmed.len() == before.len() || !before[trimmed.len()..].contains('(') {
        return None;
    }
    let name_start = trimmed
        .char_indices()
        .rev()
        .take_while(|(_, c)| is_ident(*c))
        .last()
        .map(|(i, _)| i)?;
    Some(name_start)
}

/// Where an expression is in the student's file. naga's GLSL reader gives built-in calls no
/// span and the WGSL reader gives them the name only: both become the whole call, found from
/// the call's first argument.
pub(crate) fn expression_span(
    db: &SourceDb,
    unit: &Unit,
    func: &naga::Function,
    h: naga::Handle<naga::Expression>,
    depth: u8,
) -> Option<Span> {
    let own = unit
        .span(func.expressions.get_span(h))
        .filter(|s| s.range.end > s.range.start);
    if let E::Math { arg, .. } = &func.expressions[h] {
        let text = |s: &Span| db.text(s.file);
        if let Some(s) = &own {
            if let Some(r) = call_extent(text(s), s.range.start) {
                return Some(Span::new(s.file, r));
            }
            return own;
        }
        if depth > 8 {
            return None;
        }
        let a = expression_span(db, unit, func, *arg, depth + 1)?;
        let start = callee_before(text(&a), a.range.start)?;
        let r = call_extent(text(&a), start)?;
        return Some(Span::new(a.file, r));
    }
    own
}

impl<'a> Ctx<'a> {
    pub fn new(db: &'a SourceDb, program: &'a Program, profile: &'a Profile) -> Ctx<'a> {
        Ctx {
            db,
            program,
            profile,
            events: Events::default(),
            log: Log::default(),
            unit: 0,
            stage: Stage::Vertex,
            next_frame: 0,
            depth: 0,
            steps: 0,
            loop_nesting: 0,
        }
    }

    fn u(&self) -> &'a Unit {
        &self.program.units[self.unit]
    }
    fn module(&self) -> &'a naga::Module {
        &self.program.units[self.unit].module
    }

    // ---- sites -------------------------------------------------------------------------------

    fn user_span(&self, span: naga::Span) -> Option<Span> {
        let s = self.u().span(span)?;
        (s.range.end > s.range.start).then_some(s)
    }

    /// Where an expression is in the student's file (see [`expression_span`]).
    fn expr_span(
        &self,
        f: &Frame<'a>,
        h: naga::Handle<naga::Expression>,
        depth: u8,
    ) -> Option<Span> {
        expression_span(self.db, self.u(), f.func, h, depth)
    }

    fn site(&self, f: &Frame<'a>, h: naga::Handle<naga::Expression>) -> Site {
        Site {
            unit: self.unit,
            span: self.expr_span(f, h, 0),
        }
    }

    fn stmt_site(&self, span: &naga::Span) -> Site {
        Site {
            unit: self.unit,
            span: self.user_span(*span),
        }
    }

    fn event(&mut self, f: &Frame<'a>, h: naga::Handle<naga::Expression>, kind: EventKind) -> Tag {
        let key = (kind.code(), self.unit, f.key.id(), h.index());
        let site = self.site(f, h);
        let stage = self.stage;
        let id = self.events.add(key, || Event { kind, site, stage });
        Tag {
            event: id,
            committed: false,
        }
    }

    // ---- running -----------------------------------------------------------------------------

    /// Runs entry point `index` of the current unit with `inputs` (one per argument) and
    /// returns its result.
    pub(crate) fn run_entry(&mut self, index: usize, inputs: Vec<Av>) -> Av {
        let module = self.module();
        let ep = &module.entry_points[index];
        let info = self.u().info.get_entry_point(index);
        let mut env = Env::new();
        for (h, g) in module.global_variables.iter() {
            if matches!(
                g.space,
                naga::AddressSpace::Private | naga::AddressSpace::WorkGroup
            ) {
                let v = match g.init {
                    Some(init) => self.global_expr(init),
                    None => self.zero_of(g.ty),
                };
                env.insert(Slot::Global(h), v);
            }
        }
        let (ret, _) = self.run_function(
            FnKey::Entry(index),
            &ep.function,
            info,
            inputs,
            env,
            Vec::new(),
        );
        ret.unwrap_or(Av::V(Val::top()))
    }

    fn run_function(
        &mut self,
        key: FnKey,
        func: &'a naga::Function,
        info: &'a naga::valid::FunctionInfo,
        args: Vec<Av>,
        mut env: Env,
        refine: Vec<Refinement>,
    ) -> (Option<Av>, Env) {
        let id = self.next_frame;
        self.next_frame += 1;
        let mut f = Frame {
            id,
            key,
            func,
            info,
            args,
            cache: vec![None; func.expressions.len()],
            ret: None,
            ret_env: None,
            loops: Vec::new(),
            refine,
            pc: Vec::new(),
            scratch: None,
        };
        for (h, l) in func.local_variables.iter() {
            let v = match l.init {
                Some(init) => self.get(&mut f, init, &env),
                None => self.zero_of(l.ty),
            };
            env.insert(Slot::Local(id, h), v);
        }
        let end = self.exec_block(&mut f, &func.body, Some(env));
        let env_out = join_env(f.ret_env.take(), end).unwrap_or_default();
        // The frame's locals are gone once it returns.
        let env_out: Env = env_out
            .into_iter()
            .filter(|(k, _)| !matches!(k, Slot::Local(fid, _) if *fid == id))
            .collect();
        (f.ret.take(), env_out)
    }

    /// Runs the statements of `block` in order from `env`; `None` when no path leaves the
    /// block normally (it breaks, continues, returns or is killed on every path).
    fn exec_block(
        &mut self,
        f: &mut Frame<'a>,
        block: &'a naga::Block,
        env: Option<Env>,
    ) -> Option<Env> {
        let mut env = env?;
        for (stmt, span) in block.span_iter() {
            self.steps += 1;
            if self.steps > MAX_STEPS {
                // Out of budget: the analysis reports what it found so far (see `exhausted`).
                return Some(env);
            }
            match stmt {
                S::Emit(range) => self.exec_emit(f, range.clone(), &env),
                S::Block(b) => env = self.exec_block(f, b, Some(env))?,
                S::If {
                    condition,
                    accept,
                    reject,
                } => env = self.exec_if(f, *condition, accept, reject, env)?,
                S::Switch { cases, .. } => env = self.exec_switch(f, cases, env)?,
                S::Loop {
                    body,
                    continuing,
                    break_if,
                } => {
                    env = self.exec_loop(f, body, continuing, *break_if, env)?;
                }
                S::Break | S::Continue => {
                    self.exec_jump(f, matches!(stmt, S::Break), env);
                    return None;
                }
                S::Return { value } => {
                    self.exec_return(f, *value, span, env);
                    return None;
                }
                S::Kill => return None,
                S::Store { pointer, value } => {
                    self.exec_store(f, *pointer, *value, span, &mut env);
                }
                S::Call {
                    function,
                    arguments,
                    result,
                } => env = self.exec_call(f, *function, arguments, *result, env),
                // Barriers, atomics, image stores, ray queries: nothing a lighting lint reads.
                _ => {}
            }
        }
        Some(env)
    }

    /// `Emit`: evaluates the expressions of `range` (where naga says they are computed) and
    /// caches their values.
    fn exec_emit(&mut self, f: &mut Frame<'a>, range: naga::Range<naga::Expression>, env: &Env) {
        for h in range {
            let v = self.eval(f, h, env);
            f.cache[h.index()] = Some(v);
        }
    }

    /// `if`: each branch under the refinements of its condition (and the condition's control
    /// tags); a branch that cannot complete leaves the other's refinements in force after it.
    fn exec_if(
        &mut self,
        f: &mut Frame<'a>,
        condition: naga::Handle<naga::Expression>,
        accept: &'a naga::Block,
        reject: &'a naga::Block,
        env: Env,
    ) -> Option<Env> {
        let cond = self.get(f, condition, &env).val();
        let pc = self.control_tags(&cond);
        let a = self.exec_branch(f, condition, accept, true, &env, &pc);
        let r = self.exec_branch(f, condition, reject, false, &env, &pc);
        match (&a, &r) {
            (None, Some(_)) => {
                let refs = self.cond_refinements(f, condition, &env, false);
                f.refine.extend(refs);
            }
            (Some(_), None) => {
                let refs = self.cond_refinements(f, condition, &env, true);
                f.refine.extend(refs);
            }
            _ => {}
        }
        join_env(a, r)
    }

    /// One branch of an `if`: `block` run with `condition` being `truth`.
    fn exec_branch(
        &mut self,
        f: &mut Frame<'a>,
        condition: naga::Handle<naga::Expression>,
        block: &'a naga::Block,
        truth: bool,
        env: &Env,
        pc: &[Tag],
    ) -> Option<Env> {
        let refs = self.cond_refinements(f, condition, env, truth);
        let (nr, np) = (f.refine.len(), f.pc.len());
        f.refine.extend(refs);
        f.pc.extend(pc.iter().copied());
        let mut out = self.exec_block(f, block, Some(env.clone()));
        // What the branch knows holds for the values it leaves unchanged
        // (`if (d < 0.0) d = 0.0;` leaves d >= 0 either way).
        if let Some(e) = &mut out {
            for v in e.values_mut() {
                v.map(&mut |x| self.refine_val(&f.refine, x));
            }
        }
        f.refine.truncate(nr);
        f.pc.truncate(np);
        out
    }

    /// `switch`: every case from the entry (a falling-through case also from the one above),
    /// the exits joined.
    fn exec_switch(
        &mut self,
        f: &mut Frame<'a>,
        cases: &'a [naga::SwitchCase],
        env: Env,
    ) -> Option<Env> {
        let mut out = None;
        let mut fall: Option<Env> = None;
        for case in cases {
            let start = join_env(Some(env.clone()), fall.take());
            let end = self.exec_block(f, &case.body, start);
            if case.fall_through {
                fall = end;
            } else {
                out = join_env(out, end);
            }
        }
        join_env(out, fall)
    }

    /// `break` (`is_break`) or `continue`: the state joins the innermost loop's exits or its
    /// next iteration.
    fn exec_jump(&mut self, f: &mut Frame<'a>, is_break: bool, env: Env) {
        if let Some(l) = f.loops.last_mut() {
            if is_break {
                l.breaks = join_env(l.breaks.take(), Some(env));
            } else {
                l.continues = join_env(l.continues.take(), Some(env));
            }
        }
    }

    /// `return`: the value (placed at the statement when it has no place of its own) joins the
    /// frame's result, the state its state at return.
    fn exec_return(
        &mut self,
        f: &mut Frame<'a>,
        value: Option<naga::Handle<naga::Expression>>,
        span: &naga::Span,
        env: Env,
    ) {
        if let Some(h) = value {
            let mut v = self.get(f, h, &env);
            let site = self.stmt_site(span);
            if site.span.is_some() {
                v.map(&mut |x| {
                    if x.at.is_none() {
                        x.at = Some(site.clone());
                    }
                });
            }
            f.ret = Some(match f.ret.take() {
                Some(r) => r.join(&v),
                None => v,
            });
        }
        f.ret_env = join_env(f.ret_env.take(), Some(env));
    }

    /// `Store`: the value, placed at the statement and carrying the enclosing branches' control
    /// tags, goes to the slot the pointer names.
    fn exec_store(
        &mut self,
        f: &mut Frame<'a>,
        pointer: naga::Handle<naga::Expression>,
        value: naga::Handle<naga::Expression>,
        span: &naga::Span,
        env: &mut Env,
    ) {
        let p = self.get(f, pointer, env);
        let mut v = self.get(f, value, env);
        let site = self.stmt_site(span);
        let pc = f.pc.clone();
        v.map(&mut |x| {
            if site.span.is_some() {
                x.at = Some(site.clone());
            }
            // Implicit flow: what a branch stores depends on its condition.
            if !pc.is_empty() {
                x.tags = join_tags(&x.tags, &pc);
            }
        });
        self.store(env, &p, v);
    }

    /// `Call`: the callee inlined with the argument values; its result is cached (a specular
    /// helper that returns zero is logged) and its state at return is the state after.
    fn exec_call(
        &mut self,
        f: &mut Frame<'a>,
        function: naga::Handle<naga::Function>,
        arguments: &[naga::Handle<naga::Expression>],
        result: Option<naga::Handle<naga::Expression>>,
        env: Env,
    ) -> Env {
        let args: Vec<Av> = arguments.iter().map(|a| self.get(f, *a, &env)).collect();
        let (ret, env) = self.call(function, args, env, f.refine.clone());
        if let Some(r) = result {
            let mut v = ret.unwrap_or(Av::V(Val::top()));
            let name = self.module().functions[function]
                .name
                .clone()
                .unwrap_or_default();
            let site = self.site(f, r);
            if let Av::V(x) = &mut v {
                x.key = hash_of(("call", function.index(), x.key));
                if x.is_zero() && name.to_ascii_lowercase().contains("spec") {
                    self.log.zero_specular_calls.push((site, name));
                }
            }
            f.cache[r.index()] = Some(v);
        }
        env
    }

    fn exec_loop(
        &mut self,
        f: &mut Frame<'a>,
        body: &'a naga::Block,
        continuing: &'a naga::Block,
        break_if: Option<naga::Handle<naga::Expression>>,
        entry: Env,
    ) -> Option<Env> {
        if self.loop_nesting >= ITERATED_LOOP_NESTING {
            self.loop_nesting += 1;
            let out = self.exec_loop_once(f, body, continuing, break_if, entry);
            self.loop_nesting -= 1;
            return out;
        }
        self.loop_nesting += 1;
        let out = self.exec_loop_iterated(f, body, continuing, break_if, entry);
        self.loop_nesting -= 1;
        out
    }

    /// A deep loop in one pass: the head is the entry with every slot the loop may store to made
    /// unknown, which every iteration's state is below, so one pass sees what any would.
    fn exec_loop_once(
        &mut self,
        f: &mut Frame<'a>,
        body: &'a naga::Block,
        continuing: &'a naga::Block,
        break_if: Option<naga::Handle<naga::Expression>>,
        entry: Env,
    ) -> Option<Env> {
        let mut stored = Vec::new();
        let mut everything = false;
        let module = self.module();
        for b in [body, continuing] {
            stored_slots(f, module, b, &mut stored, &mut everything);
        }
        let mut head = entry;
        for (slot, v) in head.iter_mut() {
            if everything || stored.contains(slot) {
                *v = unknown_like(v);
            }
        }
        f.loops.push(LoopAcc {
            breaks: None,
            continues: None,
        });
        let end = self.exec_block(f, body, Some(head));
        let acc = f.loops.pop().expect("pushed above");
        let mut exits = acc.breaks;
        let cont = join_env(end, acc.continues);
        let after = self.exec_block(f, continuing, cont);
        if break_if.is_some() {
            exits = join_env(exits, after.clone());
        }
        // A break at the top of a later iteration sees what this pass computed: join it in, so
        // the terms the body adds reach the exit. A loop without a reachable exit (`for (;;)`
        // without break) still ends the path.
        exits.map(|e| join_env(Some(e), after.clone()).expect("present"))
    }

    fn exec_loop_iterated(
        &mut self,
        f: &mut Frame<'a>,
        body: &'a naga::Block,
        continuing: &'a naga::Block,
        break_if: Option<naga::Handle<naga::Expression>>,
        entry: Env,
    ) -> Option<Env> {
        let mut head = entry.clone();
        let mut exits: Option<Env> = None;
        for round in 0..=LOOP_ROUNDS {
            f.loops.push(LoopAcc {
                breaks: None,
                continues: None,
            });
            let end = self.exec_block(f, body, Some(head.clone()));
            let acc = f.loops.pop().expect("pushed above");
            exits = join_env(exits, acc.breaks);
            let cont = join_env(end, acc.continues);
            let after = self.exec_block(f, continuing, cont);
            if break_if.is_some() {
                exits = join_env(exits, after.clone());
            }
            let next = join_env(Some(entry.clone()), after).unwrap_or_else(|| entry.clone());
            let next = if round + 1 >= LOOP_ROUNDS {
                widen_env(&head, &next)
            } else {
                next
            };
            if next == head {
                break;
            }
            head = next;
        }
        // A loop without a reachable exit (`for (;;)` without break) ends the path.
        exits
    }

    fn call(
        &mut self,
        function: naga::Handle<naga::Function>,
        args: Vec<Av>,
        env: Env,
        refine: Vec<Refinement>,
    ) -> (Option<Av>, Env) {
        if self.depth >= MAX_DEPTH || self.steps > MAX_STEPS {
            return (Some(Av::V(Val::top())), env);
        }
        let module = self.module();
        let func = &module.functions[function];
        let info = &self.u().info[function];
        self.depth += 1;
        let out = self.run_function(FnKey::Fn(function), func, info, args, env, refine);
        self.depth -= 1;
        out
    }

    fn store(&mut self, env: &mut Env, ptr: &Av, value: Av) {
        let Av::P(p) = ptr else { return };
        if let Slot::Global(g) = p.slot {
            let space = self.module().global_variables[g].space;
            if !matches!(
                space,
                naga::AddressSpace::Private | naga::AddressSpace::WorkGroup
            ) {
                return;
            }
        }
        let weak = p.path.iter().any(Option::is_none);
        if let Some(slot) = env.get_mut(&p.slot) {
            slot.set(&p.path, value, weak);
        } else {
            env.insert(p.slot, value);
        }
    }

    // ---- expressions -------------------------------------------------------------------------

    fn ty(&self, f: &Frame<'a>, h: naga::Handle<naga::Expression>) -> &'a TypeInner {
        f.info[h].ty.inner_with(&self.module().types)
    }

    fn get(&mut self, f: &mut Frame<'a>, h: naga::Handle<naga::Expression>, env: &Env) -> Av {
        if let Some(scratch) = &f.scratch {
            if let Some(v) = scratch.get(&h.index()) {
                return v.clone();
            }
            let leaf = matches!(
                f.func.expressions[h],
                E::Load { .. } | E::CallResult(_) | E::FunctionArgument(_)
            );
            if !leaf {
                let v = self.eval(f, h, env);
                if let Some(s) = &mut f.scratch {
                    s.insert(h.index(), v.clone());
                }
                return v;
            }
            if let Some(v) = f.cache[h.index()].clone() {
                let mut v = v;
                v.map(&mut |x| self.refine_val(&f.refine, x));
                return v;
            }
        }
        if let Some(v) = &f.cache[h.index()] {
            let mut v = v.clone();
            if !f.refine.is_empty() {
                // A value computed before the branch is refined inside it too.
                v.map(&mut |x| self.refine_val(&f.refine, x));
            }
            return v;
        }
        let v = self.eval(f, h, env);
        if !matches!(f.func.expressions[h], E::Load { .. }) {
            f.cache[h.index()] = Some(v.clone());
        }
        v
    }

    fn getv(&mut self, f: &mut Frame<'a>, h: naga::Handle<naga::Expression>, env: &Env) -> Val {
        self.get(f, h, env).val()
    }

    /// Applies the active branch refinements and the tag rules to a fresh value.
    fn refine_val(&self, refine: &[Refinement], v: &mut Val) {
        for (key, iv, not_nan) in refine {
            if *key == v.key && v.key != 0 {
                v.lax = v.lax.meet(*iv);
                v.strict = v.strict.meet(*iv);
                if *not_nan {
                    v.tags
                        .retain(|t| self.events.class(t.event) != TagClass::MaskableNan);
                }
            }
        }
        self.drop_clamped_cosines(v);
    }

    /// A value proven >= 0 carries no fresh unclamped cosine.
    fn drop_clamped_cosines(&self, v: &mut Val) {
        if v.lax.lo >= 0.0 {
            v.tags
                .retain(|t| t.committed || self.events.class(t.event) != TagClass::Magnitude);
        }
    }

    /// A freshly computed value: if it is zero by construction (not merely in a branch), it
    /// carries nothing but possible NaNs.
    fn tidy(&self, v: &mut Val) {
        self.drop_clamped_cosines(v);
        if v.is_zero() {
            v.deps = 0;
            v.lights.clear();
            v.dist = None;
            v.tags.retain(|t| {
                matches!(
                    self.events.class(t.event),
                    TagClass::Nan | TagClass::MaskableNan
                )
            });
        }
    }

    fn finish(&self, f: &Frame<'a>, mut v: Val) -> Av {
        self.tidy(&mut v);
        self.refine_val(&f.refine, &mut v);
        Av::V(v)
    }

    /// The value of expression `h`, computed afresh: dispatched by the family of the
    /// expression.
    fn eval(&mut self, f: &mut Frame<'a>, h: naga::Handle<naga::Expression>, env: &Env) -> Av {
        self.steps += 1;
        match f.func.expressions[h] {
            E::Literal(_)
            | E::Constant(_)
            | E::ZeroValue(_)
            | E::Override(_)
            | E::FunctionArgument(_)
            | E::GlobalVariable(_)
            | E::LocalVariable(_)
            | E::CallResult(_) => self.eval_leaf(f, h),
            E::Load { .. } | E::Access { .. } | E::AccessIndex { .. } => {
                self.eval_memory(f, h, env)
            }
            E::Splat { .. } | E::Swizzle { .. } | E::Compose { .. } => self.eval_shape(f, h, env),
            E::Unary { .. }
            | E::Binary { .. }
            | E::Select { .. }
            | E::Derivative { .. }
            | E::Relational { .. }
            | E::Math { .. }
            | E::As { .. } => self.eval_operation(f, h, env),
            _ => Av::V(Val::top()),
        }
    }

    /// Expressions that read no other expression: literals, constants, zero values,
    /// overrides, arguments, variable pointers and call results (cached by their `Call`).
    fn eval_leaf(&mut self, f: &Frame<'a>, h: naga::Handle<naga::Expression>) -> Av {
        match &f.func.expressions[h] {
            E::Literal(l) => {
                let mut v = Val::constant(lit_f64(l));
                if self.is_scalar(f, h) {
                    v.space = Sp::None;
                }
                Av::V(v)
            }
            E::Constant(c) => {
                let init = self.module().constants[*c].init;
                self.global_expr(init)
            }
            E::ZeroValue(ty) => self.zero_of(*ty),
            E::Override(_) => Av::V(Val::top()),
            E::FunctionArgument(i) => f
                .args
                .get(*i as usize)
                .cloned()
                .unwrap_or(Av::V(Val::top())),
            E::GlobalVariable(g) => Av::P(Ptr {
                slot: Slot::Global(*g),
                path: Vec::new(),
            }),
            E::LocalVariable(l) => Av::P(Ptr {
                slot: Slot::Local(f.id, *l),
                path: Vec::new(),
            }),
            E::CallResult(_) => f.cache[h.index()].clone().unwrap_or(Av::V(Val::top())),
            // Not a leaf (`eval` sends none here).
            _ => Av::V(Val::top()),
        }
    }

    /// `Load`, `Access` and `AccessIndex`: reads through pointers and parts of values.
    fn eval_memory(
        &mut self,
        f: &mut Frame<'a>,
        h: naga::Handle<naga::Expression>,
        env: &Env,
    ) -> Av {
        match f.func.expressions[h] {
            E::Load { pointer } => {
                let p = self.get(f, pointer, env);
                let mut v = self.load(f, h, &p, env);
                v.map(&mut |x| self.refine_val(&f.refine, x));
                v
            }
            E::Access { base, index } => {
                let b = self.get(f, base, env);
                let i = self.getv(f, index, env);
                let idx = if i.lax.is_const() && i.lax.lo >= 0.0 {
                    Some(i.lax.lo as u32)
                } else {
                    None
                };
                self.access(f, h, base, b, idx, idx.is_none())
            }
            E::AccessIndex { base, index } => {
                let b = self.get(f, base, env);
                self.access(f, h, base, b, Some(index), false)
            }
            // Not a read (`eval` sends none here).
            _ => Av::V(Val::top()),
        }
    }

    /// `Splat`, `Swizzle` and `Compose`: values built from the components of others.
    fn eval_shape(
        &mut self,
        f: &mut Frame<'a>,
        h: naga::Handle<naga::Expression>,
        env: &Env,
    ) -> Av {
        match &f.func.expressions[h] {
            E::Splat { value, .. } => {
                let mut v = self.getv(f, *value, env);
                v.key = hash_of(("splat", v.key));
                v.at = None;
                if !v.is_const() {
                    v.space = Sp::None;
                }
                v.lin = v.is_zero().then(|| Lin {
                    terms: Vec::new(),
                    scaled: false,
                });
                self.finish(f, v)
            }
            E::Swizzle {
                size,
                vector,
                pattern,
            } => {
                let mut v = self.getv(f, *vector, env);
                let n = *size as usize;
                let identity = pattern[..n]
                    .iter()
                    .enumerate()
                    .all(|(i, c)| *c as usize == i);
                v.key = hash_of((
                    "swizzle",
                    v.key,
                    n,
                    pattern[..n].iter().map(|c| *c as u8).collect::<Vec<_>>(),
                ));
                v.at = None;
                v.hw = None;
                if !(identity && n >= 3) {
                    v.lin = None;
                    if v.unit == Unitness::Unit {
                        v.unit = Unitness::Unknown;
                    }
                }
                self.finish(f, v)
            }
            E::Compose { ty, components } => self.compose(f, h, *ty, components, env),
            // Not a construction (`eval` sends none here).
            _ => Av::V(Val::top()),
        }
    }

    /// Operators, `select`, derivatives, relational and math functions, conversions: the
    /// computations on values (arithmetic and the built-ins are in [`ops`]).
    fn eval_operation(
        &mut self,
        f: &mut Frame<'a>,
        h: naga::Handle<naga::Expression>,
        env: &Env,
    ) -> Av {
        match f.func.expressions[h] {
            E::Unary { op, expr } => {
                let mut v = self.getv(f, expr, env);
                v.at = None;
                match op {
                    naga::UnaryOperator::Negate => {
                        v.lax = -v.lax;
                        v.strict = -v.strict;
                        v.lin = v.lin.map(|l| l.scale(-1.0));
                        v.dist = v.dist.map(|(l, m)| (l, m.flip()));
                        v.hw = v.hw.map(|w| -w);
                        v.key = hash_of(("neg", v.key));
                    }
                    _ => {
                        v.set_range(Iv::TOP);
                        v.lin = None;
                        v.key = hash_of(("unary", v.key));
                    }
                }
                self.finish(f, v)
            }
            E::Binary { op, left, right } => self.binary(f, h, op, left, right, env),
            E::Select {
                condition,
                accept,
                reject,
            } => {
                let cond = self.getv(f, condition, env);
                let a = self.under(f, condition, true, accept, env);
                let r = self.under(f, condition, false, reject, env);
                let mut v = a.join(&r);
                let pc = self.control_tags(&cond);
                v.map(&mut |x| x.tags = join_tags(&x.tags, &pc));
                v
            }
            E::Derivative { expr, .. } => {
                let mut v = self.getv(f, expr, env);
                v.set_range(Iv::TOP);
                v.lin = None;
                v.unit = Unitness::Unknown;
                v.key = hash_of(("deriv", v.key, h.index()));
                self.finish(f, v)
            }
            E::Relational { argument, .. } => {
                let v = self.getv(f, argument, env);
                let mut out = Val::range(Iv::ZERO_ONE);
                out.deps = v.deps;
                out.key = hash_of(("rel", v.key));
                self.finish(f, out)
            }
            E::Math {
                fun,
                arg,
                arg1,
                arg2,
                arg3,
            } => {
                let args: Vec<naga::Handle<naga::Expression>> = [Some(arg), arg1, arg2, arg3]
                    .into_iter()
                    .flatten()
                    .collect();
                self.math(f, h, fun, &args, env)
            }
            E::As { expr, .. } => {
                let mut v = self.getv(f, expr, env);
                v.at = None;
                v.key = hash_of(("as", v.key));
                self.finish(f, v)
            }
            // Not an operation (`eval` sends none here).
            _ => Av::V(Val::top()),
        }
    }

    /// `h` evaluated under the refinement of `cond` being `truth` (a `select` arm).
    fn under(
        &mut self,
        f: &mut Frame<'a>,
        cond: naga::Handle<naga::Expression>,
        truth: bool,
        h: naga::Handle<naga::Expression>,
        env: &Env,
    ) -> Av {
        let refs = self.cond_refinements(f, cond, env, truth);
        if refs.is_empty() {
            return self.get(f, h, env);
        }
        let n = f.refine.len();
        f.refine.extend(refs);
        let saved = f.scratch.replace(BTreeMap::new());
        let v = self.get(f, h, env);
        f.scratch = saved;
        f.refine.truncate(n);
        v
    }

    fn cond_refinements(
        &mut self,
        f: &mut Frame<'a>,
        cond: naga::Handle<naga::Expression>,
        env: &Env,
        truth: bool,
    ) -> Vec<Refinement> {
        match f.func.expressions[cond] {
            E::Unary {
                op: naga::UnaryOperator::LogicalNot,
                expr,
            } => self.cond_refinements(f, expr, env, !truth),
            E::Binary {
                op: B::LogicalAnd,
                left,
                right,
            } if truth => {
                let mut r = self.cond_refinements(f, left, env, true);
                r.extend(self.cond_refinements(f, right, env, true));
                r
            }
            E::Binary {
                op: B::LogicalOr,
                left,
                right,
            } if !truth => {
                let mut r = self.cond_refinements(f, left, env, false);
                r.extend(self.cond_refinements(f, right, env, false));
                r
            }
            E::Binary { op, left, right } => {
                let l = self.getv(f, left, env);
                let r = self.getv(f, right, env);
                // Normalize to `x OP c`.
                let flipped = match op {
                    B::Less => B::Greater,
                    B::LessEqual => B::GreaterEqual,
                    B::Greater => B::Less,
                    B::GreaterEqual => B::LessEqual,
                    o => o,
                };
                let (x, y, op) = if r.lax.is_const() || (!l.lax.is_const() && l.key != 0) {
                    (l, r, op)
                } else {
                    (r, l, flipped)
                };
                // Against a non-constant bound, the bound's extreme: `x > y` gives x >= y.lo.
                let c = match (op, truth) {
                    _ if y.lax.is_const() => y.lax.lo,
                    (B::Greater | B::GreaterEqual, true) | (B::Less | B::LessEqual, false) => {
                        y.lax.lo
                    }
                    (B::Less | B::LessEqual, true) | (B::Greater | B::GreaterEqual, false) => {
                        y.lax.hi
                    }
                    _ => return Vec::new(),
                };
                if !c.is_finite() {
                    return Vec::new();
                }
                let op = if y.lax.is_const() {
                    op
                } else {
                    match op {
                        B::Greater => B::GreaterEqual,
                        B::Less => B::LessEqual,
                        o => o,
                    }
                };
                let iv = match (op, truth) {
                    (B::Greater, true) | (B::LessEqual, false) => Iv::above(c, true),
                    (B::GreaterEqual, true) | (B::Less, false) => Iv::above(c, false),
                    (B::Less, true) | (B::GreaterEqual, false) => Iv::below(c, true),
                    (B::LessEqual, true) | (B::Greater, false) => Iv::below(c, false),
                    (B::Equal, true) | (B::NotEqual, false) => Iv::pt(c),
                    // `x != c` excludes an end point of x's range (`n == 0.0 ? 1.0 : pow(x, n)`).
                    (B::NotEqual, true) | (B::Equal, false) if x.lax.lo == c => Iv::above(c, true),
                    (B::NotEqual, true) | (B::Equal, false) if x.lax.hi == c => Iv::below(c, true),
                    _ => return Vec::new(),
                };
                if x.key == 0 {
                    return Vec::new();
                }
                // NaN fails every ordered comparison and `==`, and passes `!=`.
                let not_nan = (truth && op != B::NotEqual) || (!truth && op == B::NotEqual);
                vec![(x.key, iv, not_nan)]
            }
            _ => Vec::new(),
        }
    }

    /// The tags a condition passes to what its branches compute: a space mix-up decides wrongly
    /// (a spot cone test in the wrong space); a non-unit normal still has the right sign.
    fn control_tags(&self, cond: &Val) -> Vec<Tag> {
        cond.tags
            .iter()
            .copied()
            .filter(|t| {
                self.events
                    .list
                    .get(t.event as usize)
                    .is_some_and(|e| matches!(e.kind, EventKind::MixedSpaces { .. }))
            })
            .collect()
    }

    fn is_scalar(&self, f: &Frame<'a>, h: naga::Handle<naga::Expression>) -> bool {
        matches!(self.ty(f, h), TypeInner::Scalar(_))
    }
    fn is_matrix(&self, f: &Frame<'a>, h: naga::Handle<naga::Expression>) -> bool {
        matches!(self.ty(f, h), TypeInner::Matrix { .. })
    }
    fn vec_size(&self, f: &Frame<'a>, h: naga::Handle<naga::Expression>) -> usize {
        match self.ty(f, h) {
            TypeInner::Vector { size, .. } => *size as usize,
            _ => 1,
        }
    }

    /// The value of a module-scope constant expression.
    fn global_expr(&mut self, h: naga::Handle<naga::Expression>) -> Av {
        let module = self.module();
        match &module.global_expressions[h] {
            E::Literal(l) => Av::V(Val::constant(lit_f64(l))),
            E::Constant(c) => self.global_expr(module.constants[*c].init),
            E::ZeroValue(ty) => self.zero_of(*ty),
            E::Compose { ty, components } => {
                let parts: Vec<Av> = components.iter().map(|c| self.global_expr(*c)).collect();
                match &module.types[*ty].inner {
                    TypeInner::Struct { .. } => Av::S(parts),
                    TypeInner::Array { .. } => Av::A(Box::new(
                        parts
                            .into_iter()
                            .reduce(|a, b| a.join(&b))
                            .unwrap_or(Av::V(Val::top())),
                    )),
                    _ => {
                        let vals: Vec<Val> = parts.iter().map(Av::val).collect();
                        let mut v = vals
                            .iter()
                            .cloned()
                            .reduce(|a, b| a.join(&b))
                            .unwrap_or_else(Val::top);
                        v.key = hash_of(("gconst", h.index()));
                        Av::V(v)
                    }
                }
            }
            E::Splat { value, .. } => self.global_expr(*value),
            _ => Av::V(Val::top()),
        }
    }

    fn zero_of(&self, ty: naga::Handle<naga::Type>) -> Av {
        let module = self.module();
        match &module.types[ty].inner {
            TypeInner::Struct { members, .. } => {
                Av::S(members.iter().map(|m| self.zero_of(m.ty)).collect())
            }
            TypeInner::Array { base, .. } => Av::A(Box::new(self.zero_of(*base))),
            TypeInner::Matrix { .. } => Av::V(Val {
                mat: Some(Mat::unknown()),
                ..Val::constant(0.0)
            }),
            _ => Av::V(Val::constant(0.0)),
        }
    }

    // ---- loads and uniforms ------------------------------------------------------------------

    fn load(&mut self, f: &Frame<'a>, h: naga::Handle<naga::Expression>, p: &Av, env: &Env) -> Av {
        let Av::P(ptr) = p else {
            return p.clone();
        };
        if let Slot::Global(g) = ptr.slot {
            let gv = &self.module().global_variables[g];
            if matches!(
                gv.space,
                naga::AddressSpace::Uniform
                    | naga::AddressSpace::Storage { .. }
                    | naga::AddressSpace::Handle
                    | naga::AddressSpace::Immediate
            ) {
                let site = self.site(f, h);
                return self.uniform(g, &ptr.path, site);
            }
        }
        env.get(&ptr.slot)
            .map(|v| v.get(&ptr.path))
            .unwrap_or(Av::V(Val::top()))
    }

    /// A uniform's value tree: each leaf's role by its GL path (`Ka`, `material.shininess`,
    /// `lights[0].position`, as the roles stage names them); an array is one abstract element,
    /// read with the roles of its first.
    fn uniform_tree(
        &self,
        name: Option<&str>,
        ty: naga::Handle<naga::Type>,
        site: &Site,
        top: bool,
    ) -> Av {
        let module = self.module();
        match &module.types[ty].inner {
            TypeInner::Struct { members, .. } => Av::S(
                members
                    .iter()
                    .map(|m| {
                        let path = match (top, name, m.name.as_deref()) {
                            (true, _, n) => n.map(str::to_string),
                            (false, Some(p), Some(n)) => Some(format!("{p}.{n}")),
                            _ => None,
                        };
                        self.uniform_tree(path.as_deref(), m.ty, site, false)
                    })
                    .collect(),
            ),
            TypeInner::Array { base, .. } => {
                let first = name.map(|n| format!("{n}[0]"));
                Av::A(Box::new(self.uniform_tree(
                    first.as_deref(),
                    *base,
                    site,
                    false,
                )))
            }
            _ => {
                let q = name.and_then(|n| self.profile.uniform(n));
                // The word the rules look at is the leaf's own name.
                let leaf = name.map(|n| n.rsplit('.').next().unwrap_or(n));
                let mut v = self.role_val(q, leaf, site.clone());
                // A matrix the host uploads transposed (the program multiplies row vectors).
                if name.is_some_and(|n| self.profile.transposed.contains(n)) {
                    if let Some(m) = v.mat.as_mut() {
                        m.form = crate::lint::analysis::domain::Form::Transpose;
                    }
                }
                Av::V(v)
            }
        }
    }

    fn uniform(
        &mut self,
        g: naga::Handle<naga::GlobalVariable>,
        path: &[Option<u32>],
        site: Site,
    ) -> Av {
        let module = self.module();
        let gv = &module.global_variables[g];
        let block = matches!(module.types[gv.ty].inner, TypeInner::Struct { .. });
        let mut cur = if block {
            self.uniform_tree(None, gv.ty, &site, true)
        } else {
            self.uniform_tree(gv.name.as_deref(), gv.ty, &site, false)
        };
        for seg in path {
            cur = match cur {
                Av::S(m) => seg
                    .and_then(|i| m.get(i as usize).cloned())
                    .unwrap_or(Av::V(Val::top())),
                Av::A(e) => *e,
                Av::V(mut v) => {
                    // A column of a role matrix or a component of a vector.
                    if v.mat.take().is_some() {
                        v.space = Sp::Unknown;
                    } else {
                        v.space = Sp::None;
                    }
                    v.lin = None;
                    v.unit = Unitness::Unknown;
                    v.lights.clear();
                    Av::V(v)
                }
                other => other,
            };
        }
        let key = hash_of(("uniform", self.unit, g.index(), path.to_vec()));
        let mut ks = false;
        cur.map(&mut |x| {
            x.key = hash_of((key, x.key));
            ks |= dep::has(x.deps, Quantity::Ks);
        });
        if let Av::V(v) = &mut cur {
            v.key = key;
        }
        if ks {
            self.log.ks_reads.push((site, self.stage));
        }
        cur
    }

    fn role_val(&self, q: Option<Quantity>, name: Option<&str>, site: Site) -> Val {
        let Some(q) = q else {
            // A uniform the profile does not know: of unknown space, assumed non-negative (a
            // colour, a coefficient, an exponent) so that what it feeds is not blamed on the
            // shader. Named like a specular term, it counts as one.
            let lower = name.unwrap_or("").to_ascii_lowercase();
            let spec = ["spec", "shin", "gloss"].iter().any(|w| lower.contains(w));
            return Val {
                deps: dep::UNKNOWN_UNIFORM | if spec { dep::SPEC } else { 0 },
                space: Sp::Unknown,
                lax: Iv::NONNEG,
                strict: Iv::above(0.0, true),
                key: hash_of(("unknown-uniform", lower)),
                ..Val::top()
            };
        };
        use Quantity::*;
        let mut v = Val {
            deps: dep::q(q),
            ..Val::top()
        };
        if let Some(m) = Mat::of_role(q) {
            v.mat = Some(m);
            return v;
        }
        if let Some(SpaceRole::In(s)) = q.space() {
            v.space = Sp::In(s);
        }
        match q {
            Ka | Kd | Ks | Ambient | DirLightRadiance | PointLightIntensity
            | SpotLightIntensity | FillColor | LightAmbient | PointLightColour
            | SpotLightColour => v.set_range(Iv::NONNEG),
            // LearnOpenGL's `1 / (c + l d + q d²)`: non-negative terms, so the sum grows with d.
            AttenuationConstant | AttenuationLinear | AttenuationQuadratic => {
                v.set_range(Iv::NONNEG)
            }
            // Cosines of cone angles under 90 degrees (as the angles in degrees above).
            SpotLightCosTotalWidth | SpotLightCosFalloffStart => v.set_range(Iv::new(0.0, 1.0)),
            Ns => {
                v.lax = Iv::NONNEG;
                v.strict = Iv::above(0.0, true);
            }
            // Degrees from the axis; a cone wider than a hemisphere is not a spot light.
            SpotLightTotalWidth | SpotLightFalloffStart => v.set_range(Iv::new(0.0, 90.0)),
            PointLightPos => v.lin = Some(Lin::atom(Atom::LightPos(Light::Point), 1.0)),
            SpotLightPos => v.lin = Some(Lin::atom(Atom::LightPos(Light::Spot), 1.0)),
            CameraPos => {
                v.lin = Some(Lin::atom(Atom::Camera, 1.0));
                v.deps |= dep::VIEW;
            }
            DirLightToLight | DirLightToLightView => {
                v.lin = Some(Lin::atom(
                    Atom::Unit(Sense::ToLight(Light::Directional)),
                    1.0,
                ));
                v.unit = Unitness::Unit;
                v.set_range(Iv::UNIT);
            }
            DirLightDir | DirLightDirView => {
                // The direction the light travels (the lecture's default (0, -1, 0) comes from
                // above): the negated direction to the light.
                v.lin = Some(Lin::atom(
                    Atom::Unit(Sense::ToLight(Light::Directional)),
                    -1.0,
                ));
                v.unit = Unitness::Unit;
                v.set_range(Iv::UNIT);
            }
            SpotLightDir => {
                v.lin = Some(Lin::atom(Atom::Unit(Sense::Axis(Light::Spot)), 1.0));
                v.unit = Unitness::Unit;
                v.set_range(Iv::UNIT);
            }
            _ => {}
        }
        if let (Some(light), PointLightIntensity | SpotLightIntensity) = (Light::of(q), q) {
            v.lights.push(LightUse {
                light,
                bits: UNATT,
                site,
            });
        }
        v
    }

    /// The value of a vertex input from its binding profile attribute.
    pub(crate) fn attribute_val(&self, name: &str, location: u32, components: usize) -> Val {
        let attr = self
            .profile
            .attribute(name)
            .or_else(|| crate::roles::attribute(name))
            .or(match location {
                0 => Some(Attribute::Position),
                1 => Some(Attribute::Normal),
                _ => None,
            });
        let key = hash_of(("attr", self.unit, location));
        match attr {
            Some(Attribute::Position) => Val {
                lin: Some(Lin::atom(Atom::Surf, 1.0)),
                space: Sp::In(Space::Object),
                deps: dep::ATTR_POSITION,
                hw: (components == 4).then_some(1.0),
                key,
                ..Val::top()
            },
            Some(Attribute::Normal) => Val {
                lin: Some(Lin::atom(Atom::Unit(Sense::Normal), 1.0)),
                space: Sp::In(Space::Object),
                unit: Unitness::Unit,
                deps: dep::ATTR_NORMAL,
                lax: Iv::UNIT,
                strict: Iv::UNIT,
                key,
                ..Val::top()
            },
            Some(Attribute::Neutral | Attribute::TexCoord) | None => Val { key, ..Val::top() },
        }
    }

    // ---- access and composition --------------------------------------------------------------

    fn access(
        &mut self,
        f: &Frame<'a>,
        h: naga::Handle<naga::Expression>,
        base_h: naga::Handle<naga::Expression>,
        base: Av,
        index: Option<u32>,
        dynamic: bool,
    ) -> Av {
        match base {
            Av::P(mut p) => {
                p.path.push(if dynamic { None } else { index });
                Av::P(p)
            }
            Av::S(m) => index
                .and_then(|i| m.get(i as usize).cloned())
                .unwrap_or(Av::V(Val::top())),
            Av::A(e) => *e,
            Av::V(v) => {
                let matrix = self.is_matrix(f, base_h);
                let mut out = v.clone();
                out.at = None;
                out.key = hash_of(("index", v.key, index));
                out.lin = None;
                out.hw = None;
                out.unit = Unitness::Unknown;
                if matrix {
                    out.mat = None;
                    out.space = Sp::Unknown;
                    if index == Some(3) && v.mat.as_ref().is_some_and(|m| m.camera_column) {
                        out.lin = Some(Lin::atom(Atom::Camera, 1.0));
                        out.space = Sp::In(Space::World);
                        out.deps |= dep::VIEW;
                        out.hw = Some(1.0);
                    }
                } else {
                    out.space = Sp::None;
                    out.dist = v.dist;
                    if let (Some(3), Some(w)) = (index, v.hw) {
                        let mut c = Val::constant(w);
                        c.space = Sp::None;
                        c.key = hash_of(("w", w.to_bits()));
                        return Av::V(c);
                    }
                }
                let _ = h;
                self.finish(f, out)
            }
        }
    }

    /// `Compose`: by the type built (a struct, an array, a matrix or a vector).
    fn compose(
        &mut self,
        f: &mut Frame<'a>,
        h: naga::Handle<naga::Expression>,
        ty: naga::Handle<naga::Type>,
        components: &[naga::Handle<naga::Expression>],
        env: &Env,
    ) -> Av {
        let module = self.module();
        match &module.types[ty].inner {
            TypeInner::Struct { .. } => {
                Av::S(components.iter().map(|c| self.get(f, *c, env)).collect())
            }
            TypeInner::Array { .. } => Av::A(Box::new(
                components
                    .iter()
                    .map(|c| self.get(f, *c, env))
                    .reduce(|a, b| a.join(&b))
                    .unwrap_or(Av::V(Val::top())),
            )),
            TypeInner::Matrix { .. } => self.compose_matrix(f, h, components, env),
            _ => self.compose_vector(f, components, env),
        }
    }

    /// A matrix constructor: the linear part of one matrix when the columns are its columns
    /// ([`Ctx::columns_of_one_matrix`]), else a matrix of unknown form.
    fn compose_matrix(
        &mut self,
        f: &mut Frame<'a>,
        h: naga::Handle<naga::Expression>,
        components: &[naga::Handle<naga::Expression>],
        env: &Env,
    ) -> Av {
        if let Some(v) = self.columns_of_one_matrix(f, components, env) {
            return v;
        }
        let vals: Vec<Val> = components.iter().map(|c| self.getv(f, *c, env)).collect();
        let mut v = Val::top();
        for x in &vals {
            v.deps |= x.deps;
            v.tags = join_tags(&v.tags, &x.tags);
        }
        v.mat = Some(Mat::unknown());
        v.key = hash_of((
            "mcompose",
            h.index(),
            vals.iter().map(|x| x.key).collect::<Vec<_>>(),
        ));
        self.finish(f, v)
    }

    /// `mat3(M)`: the columns are (swizzles of) the columns of one matrix, in order, a value
    /// (`M[i].xyz` in GLSL) or a pointer (`u.M[i].xyz` in WGSL, loaded per column); then the
    /// value is that matrix's, marked linear.
    fn columns_of_one_matrix(
        &mut self,
        f: &mut Frame<'a>,
        components: &[naga::Handle<naga::Expression>],
        env: &Env,
    ) -> Option<Av> {
        let column_of = |c: naga::Handle<naga::Expression>| {
            let c = match f.func.expressions[c] {
                E::Swizzle { vector, .. } => vector,
                _ => c,
            };
            let (c, through_pointer) = match f.func.expressions[c] {
                E::Load { pointer } => (pointer, true),
                _ => (c, false),
            };
            match f.func.expressions[c] {
                E::AccessIndex { base, index } => Some((base, index, through_pointer)),
                _ => None,
            }
        };
        let cols: Vec<_> = components.iter().map(|c| column_of(*c)).collect();
        let Some(Some((base, 0, by_ptr))) = cols.first().copied() else {
            return None;
        };
        let first = self.get(f, base, env);
        let mut same = true;
        for (i, c) in cols.iter().enumerate() {
            same &= match c {
                Some((b, index, p)) if *index == i as u32 && *p == by_ptr => {
                    let other = self.get(f, *b, env);
                    match (&first, &other) {
                        (Av::P(x), Av::P(y)) => x == y,
                        (Av::V(x), Av::V(y)) => x.key == y.key,
                        _ => false,
                    }
                }
                _ => false,
            };
        }
        if !same {
            return None;
        }
        let m = if by_ptr {
            let p = self.get(f, base, env);
            Some(self.load(f, base, &p, env).val())
        } else if self.is_matrix(f, base) {
            Some(self.getv(f, base, env))
        } else {
            None
        };
        let mut v = m.filter(|v| v.mat.is_some())?;
        if let Some(m) = &mut v.mat {
            m.linear = true;
        }
        v.key = hash_of(("mat3", v.key));
        v.at = None;
        Some(self.finish(f, v))
    }

    /// A vector constructor: a vector extended by scalars keeps the vector's meaning (the
    /// extra as `w`); scalars alone make a vector of no space.
    fn compose_vector(
        &mut self,
        f: &mut Frame<'a>,
        components: &[naga::Handle<naga::Expression>],
        env: &Env,
    ) -> Av {
        let parts = self.vector_parts(f, components);
        let vals: Vec<Val> = parts.iter().map(|(p, _)| self.getv(f, *p, env)).collect();
        let keys: Vec<u64> = vals.iter().map(|v| v.key).collect();
        let key = hash_of(("compose", keys));
        if let (Some(first), true) = (vals.first(), parts[0].1 > 1) {
            // A vector extended by scalars: the vector's meaning, the extra as `w`.
            let mut v = first.clone();
            for x in &vals[1..] {
                v.lax = v.lax.join(x.lax);
                v.strict = v.strict.join(x.strict);
                v.deps |= x.deps;
                v.tags = join_tags(&v.tags, &x.tags);
            }
            let extra = vals.len() > 1;
            v.hw = match (extra, vals.last()) {
                (true, Some(w)) if w.lax.is_const() => Some(w.lax.lo),
                (false, _) => first.hw,
                _ => None,
            };
            if extra && v.hw != Some(0.0) && v.unit == Unitness::Unit {
                v.unit = Unitness::Unknown;
            }
            v.at = None;
            v.key = key;
            return self.finish(f, v);
        }
        let mut v = vals
            .iter()
            .cloned()
            .reduce(|a, b| a.join(&b))
            .unwrap_or_else(Val::top);
        v.lin = v.is_zero().then(|| Lin {
            terms: Vec::new(),
            scaled: false,
        });
        v.space = if vals.iter().all(|x| x.is_const()) {
            Sp::Any
        } else {
            Sp::None
        };
        v.unit = Unitness::Unknown;
        v.mat = None;
        v.hw = None;
        v.dist = None;
        v.at = None;
        v.key = key;
        self.finish(f, v)
    }

    /// The components of a vector constructor with each run of one vector's components
    /// regrouped (GLSL's `vec4(v, 1.0)` arrives as `(v.x, v.y, v.z, 1.0)`), with their sizes.
    fn vector_parts(
        &self,
        f: &Frame<'a>,
        components: &[naga::Handle<naga::Expression>],
    ) -> Vec<(naga::Handle<naga::Expression>, usize)> {
        let mut parts: Vec<(naga::Handle<naga::Expression>, usize)> = Vec::new();
        let mut i = 0;
        while i < components.len() {
            if let E::AccessIndex { base, index: 0 } = f.func.expressions[components[i]] {
                let n = self.vec_size(f, base);
                let run = (0..n).all(|k| {
                    components.get(i + k).is_some_and(|c| {
                        matches!(f.func.expressions[*c], E::AccessIndex { base: b, index } if b == base && index as usize == k)
                    })
                });
                if n > 1 && run && !self.is_matrix(f, base) {
                    parts.push((base, n));
                    i += n;
                    continue;
                }
            }
            parts.push((components[i], self.vec_size(f, components[i])));
            i += 1;
        }
        parts
    }
}

mod ops;

/// The value a loop-carried slot may have in any iteration: no numeric fact survives (range,
/// unit length, linear form, matrix, w), what it was computed from does (its provenance, for
/// which terms reach the output), and it gets a value number of its own.
fn unknown_like(v: &Av) -> Av {
    match v {
        Av::V(x) => Av::V(Val {
            lax: Iv::TOP,
            strict: Iv::TOP,
            lin: None,
            unit: Unitness::Unknown,
            mat: None,
            hw: None,
            key: hash_of(("loop-carried", x.key)),
            ..x.clone()
        }),
        Av::S(m) => Av::S(m.iter().map(unknown_like).collect()),
        Av::A(e) => Av::A(Box::new(unknown_like(e))),
        Av::P(p) => Av::P(p.clone()),
    }
}

/// Collects the slots `block` may store to, from the statements alone (nested blocks and called
/// functions included). `everything`: a store through a pointer whose slot the statements do not tell.
fn stored_slots(
    f: &Frame<'_>,
    module: &naga::Module,
    block: &naga::Block,
    out: &mut Vec<Slot>,
    everything: &mut bool,
) {
    // The slot a pointer expression leads to, if the statements tell.
    let root = |mut h: naga::Handle<naga::Expression>| loop {
        match f.func.expressions[h] {
            E::Access { base, .. } | E::AccessIndex { base, .. } => h = base,
            E::LocalVariable(l) => return Some(Slot::Local(f.id, l)),
            E::GlobalVariable(g) => return Some(Slot::Global(g)),
            E::FunctionArgument(i) => match f.args.get(i as usize) {
                Some(Av::P(p)) => return Some(p.slot),
                _ => return None,
            },
            _ => return None,
        }
    };
    let push = |h, out: &mut Vec<Slot>, everything: &mut bool| match root(h) {
        Some(s) => out.push(s),
        None => *everything = true,
    };
    crate::ir::for_each_statement(block, &mut |stmt, _| {
        match stmt {
            S::Store { pointer, .. } => push(*pointer, out, everything),
            S::Call {
                function,
                arguments,
                ..
            } => {
                // Out-parameters (pointer arguments), and the globals the callee (or what it
                // calls) stores to.
                for a in arguments {
                    let is_pointer = matches!(
                        f.info[*a].ty.inner_with(&module.types),
                        TypeInner::Pointer { .. } | TypeInner::ValuePointer { .. }
                    );
                    if is_pointer {
                        push(*a, out, everything);
                    }
                }
                let mut globals = Vec::new();
                callee_globals(module, *function, &mut Vec::new(), &mut globals);
                out.extend(globals.into_iter().map(Slot::Global));
            }
            _ => {}
        }
    });
}

/// The globals `function` and the functions it calls store to (each function visited once),
/// over every statement as [`crate::ir::walk`] visits them (the order does not matter: only
/// whether a global is in `out` is read).
fn callee_globals(
    module: &naga::Module,
    function: naga::Handle<naga::Function>,
    seen: &mut Vec<naga::Handle<naga::Function>>,
    out: &mut Vec<naga::Handle<naga::GlobalVariable>>,
) {
    if seen.contains(&function) {
        return;
    }
    seen.push(function);
    let func = &module.functions[function];
    let root = |mut h: naga::Handle<naga::Expression>| loop {
        match func.expressions[h] {
            E::Access { base, .. } | E::AccessIndex { base, .. } => h = base,
            E::GlobalVariable(g) => return Some(g),
            _ => return None,
        }
    };
    crate::ir::for_each_statement(&func.body, &mut |stmt, _| match stmt {
        S::Store { pointer, .. } => out.extend(root(*pointer)),
        S::Call {
            function,
            arguments,
            ..
        } => {
            out.extend(arguments.iter().filter_map(|a| root(*a)));
            callee_globals(module, *function, seen, out);
        }
        _ => {}
    });
}
