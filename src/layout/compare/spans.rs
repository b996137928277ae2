//! Where a shader struct, its members and a block are written in the student's file.
//!
//! In: a unit (its text and naga module) and a struct type (with the global declaring it,
//! where the struct is a block's). Out: the struct's declaration text ([`region`]), the span of
//! a member's name ([`member_span`], [`member_spans`]) and of a block's name ([`block_span`]).
//! Rules: naga's type span when it has one; else from the global's span (GLSL blocks: naga
//! gives their types none) or the `struct Name` the type is called, to the matching `}`; inside
//! it, a name is the first place it is written after the opening `{`; GL's loose uniforms
//! point at the first loose uniform's declaration.

use std::collections::HashMap;

use naga::{Handle, Type};

use super::super::ShaderBlock;
use crate::diagnostics::Span;
use crate::front::{Program, Unit};

/// The text (in [`Unit::text`]) declaring struct `ty`: naga's type span when it has one, else
/// from the block's name (the global's span) or `struct Name` to the closing brace.
pub(super) fn region(
    unit: &Unit,
    ty: Handle<Type>,
    global: Option<Handle<naga::GlobalVariable>>,
) -> Option<std::ops::Range<usize>> {
    if let Some(r) = unit
        .module
        .types
        .get_span(ty)
        .to_range()
        .filter(|r| !r.is_empty())
    {
        return Some(r);
    }
    let start = global
        .and_then(|g| unit.module.global_variables.get_span(g).to_range())
        .filter(|r| !r.is_empty())
        .map(|r| r.start)
        .or_else(|| {
            let name = unit.module.types[ty].name.as_deref()?;
            let mut from = 0;
            while let Some(at) = crate::front::find_word(&unit.text[from..], "struct") {
                let after = from + at + "struct".len();
                if unit.text[after..].trim_start().starts_with(name) {
                    return Some(from + at);
                }
                from = after;
            }
            None
        })?;
    let open = start + unit.text[start..].find('{')?;
    let mut depth = 0;
    for (i, c) in unit.text[open..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return Some(start..open + i + 1);
                }
            }
            _ => {}
        }
    }
    None
}

/// Where a struct member's name is written, inside the struct's declaration.
pub(in crate::layout) fn member_span(
    unit: &Unit,
    ty: Handle<Type>,
    global: Option<Handle<naga::GlobalVariable>>,
    name: &str,
) -> Option<Span> {
    let r = region(unit, ty, global)?;
    // Skip the declaration's own name (`Light` in `struct Light {`).
    let body = unit.text.get(r.clone())?.find('{').unwrap_or(0);
    unit.word_span(r.start + body..r.end, name)
}

/// [`member_span`] of every word in the struct's body at once (the first place each is written).
pub(super) fn member_spans(
    unit: &Unit,
    ty: Handle<Type>,
    global: Option<Handle<naga::GlobalVariable>>,
) -> HashMap<String, Span> {
    let mut out = HashMap::new();
    let Some(r) = region(unit, ty, global) else {
        return out;
    };
    let Some(text) = unit.text.get(r.clone()) else {
        return out;
    };
    let body = text.find('{').unwrap_or(0);
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut start = None;
    for (i, c) in text[body..]
        .char_indices()
        .chain([(text.len() - body, ' ')])
    {
        match (ident(c), start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                let word = &text[body + s..body + i];
                if !out.contains_key(word) {
                    let at = r.start + body + s;
                    if let Some(span) = unit.map.map(at..at + word.len()) {
                        out.insert(word.to_string(), span);
                    }
                }
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// The block's name where it is declared (GL's loose uniforms: the first one).
pub(in crate::layout) fn block_span(program: &Program, block: &ShaderBlock) -> Option<Span> {
    if block.element.is_some() {
        let unit = &program.units[block.unit];
        return unit.word_span(region(unit, block.ty, None)?, &block.type_name);
    }
    if block.default_block {
        return program
            .default_block
            .as_ref()
            .and_then(|d| d.members.first())
            .map(|m| m.decl.clone());
    }
    let unit = &program.units[block.unit];
    let m = &unit.module;
    // The struct's declaration first (WGSL), then the block's name (GLSL: naga gives block
    // types no span).
    for r in [
        m.types.get_span(block.ty).to_range(),
        m.global_variables.get_span(block.global).to_range(),
    ]
    .into_iter()
    .flatten()
    {
        for name in [Some(&block.type_name), block.var_name.as_ref()]
            .into_iter()
            .flatten()
        {
            if let Some(sp) = unit.word_span(r.clone(), name) {
                return Some(sp);
            }
        }
    }
    None
}
