//! The fix-its on the Rust side, laid out again before they are offered.
//!
//! In: the findings of a pair with the edits they propose ([`Fix`]), and the host struct.
//! Out: the findings with the help of edits that do not help dropped, and where the edits do
//! not make the bytes agree, the struct written as the shader lays it out; the shader-side
//! alternative is added ([`shader_fix`]). Rules: edits are applied to a copy laid out as
//! `#[repr(C)]` does (packed or derived layouts are left alone); all edits together must make
//! the bytes agree, or each must bring the struct closer to the block (fewer differing
//! scalars); the rewritten struct is itself laid out and compared before it is offered.

use std::collections::HashMap;

use super::super::bytes::{self, Verdict};
use super::super::{norm, HostField, HostKind, HostStruct, HostTy, Repr};
use super::words::{pad_type, snake};
use super::{Cmp, Fix};

/// `[Vec4; 3]`, `Vec3A`, `f32` or a struct of `known`, laid out as `#[repr(C)]` lays it out.
fn parse_ty(text: &str, known: &HashMap<String, HostStruct>) -> Option<HostTy> {
    fn go(t: &syn::Type, known: &HashMap<String, HostStruct>) -> Option<HostTy> {
        match t {
            syn::Type::Array(a) => {
                let elem = go(&a.elem, known)?;
                let syn::Expr::Lit(syn::ExprLit {
                    lit: syn::Lit::Int(n),
                    ..
                }) = &a.len
                else {
                    return None;
                };
                let len: u32 = n.base10_parse().ok()?;
                Some(HostTy {
                    name: format!("[{}; {len}]", elem.name),
                    size: elem.size.checked_mul(len)?,
                    align: elem.align,
                    kind: HostKind::Array {
                        elem: Box::new(elem),
                        len,
                    },
                })
            }
            syn::Type::Path(p) if p.path.segments.len() == 1 => {
                let name = p.path.segments[0].ident.to_string();
                super::super::rust::builtin(&name)
                    .or_else(|| known.get(&name).cloned().map(HostTy::structure))
            }
            _ => None,
        }
    }
    go(&syn::parse_str::<syn::Type>(text).ok()?, known)
}

/// Every struct inside `s` (and `s`), by name.
fn structs_of(s: &HostStruct, out: &mut HashMap<String, HostStruct>) {
    out.insert(s.name.clone(), s.clone());
    for f in &s.fields {
        let mut t = &f.ty;
        while let HostKind::Array { elem, .. } = &t.kind {
            t = elem;
        }
        if let HostKind::Struct(inner) = &t.kind {
            structs_of(inner, out);
        }
    }
}

/// The fields laid out again in order, as `#[repr(C)]` does (a forced alignment is kept).
fn relayout(s: &mut HostStruct) {
    let mut offset = 0u32;
    let mut align = 1u32;
    for f in &mut s.fields {
        let a = f.ty.align.max(1);
        offset = offset.div_ceil(a).saturating_mul(a);
        f.offset = offset;
        align = align.max(a);
        offset = offset.saturating_add(f.ty.size);
    }
    // `#[repr(align(N))]` raised it: keep it.
    let align = align.max(s.align);
    s.align = align;
    s.size = offset.div_ceil(align).saturating_mul(align);
}

/// `host` with `fix` applied (to the struct of its name, wherever it is nested); `None` when
/// the fix names a field that is not there or a type that cannot be laid out.
fn apply(host: &HostStruct, fix: &Fix, known: &HashMap<String, HostStruct>) -> Option<HostStruct> {
    let strukt = match fix {
        Fix::Insert { strukt, .. } | Fix::Retype { strukt, .. } | Fix::Remove { strukt, .. } => {
            strukt
        }
    };
    let mut out = host.clone();
    if &host.name == strukt {
        let at = |name: &str| out.fields.iter().position(|f| f.name == name);
        match fix {
            Fix::Insert {
                after,
                before,
                name,
                ty,
                ..
            } => {
                let i = match (after, before) {
                    (Some(a), _) => at(a)? + 1,
                    (None, Some(b)) => at(b)?,
                    (None, None) => out.fields.len(),
                };
                let ty = parse_ty(ty, known)?;
                out.fields.insert(
                    i,
                    HostField {
                        name: name.clone(),
                        offset: 0,
                        ty,
                        span: None,
                    },
                );
            }
            Fix::Retype { field, ty, .. } => {
                let i = at(field)?;
                out.fields[i].ty = parse_ty(ty, known)?;
            }
            Fix::Remove { field, .. } => {
                let i = at(field)?;
                out.fields.remove(i);
            }
        }
    } else {
        // Nested: rebuild each field whose type holds the struct.
        fn retype(t: &HostTy, fix: &Fix, known: &HashMap<String, HostStruct>) -> Option<HostTy> {
            Some(match &t.kind {
                HostKind::Struct(s) => HostTy::structure(apply(s, fix, known)?),
                HostKind::Array { elem, len } => {
                    let e = retype(elem, fix, known)?;
                    HostTy {
                        name: t.name.clone(),
                        size: e.size.checked_mul(*len)?,
                        align: e.align,
                        kind: HostKind::Array {
                            elem: Box::new(e),
                            len: *len,
                        },
                    }
                }
                _ => t.clone(),
            })
        }
        for f in &mut out.fields {
            f.ty = retype(&f.ty, fix, known)?;
        }
    }
    relayout(&mut out);
    Some(out)
}

impl Cmp<'_> {
    /// How far a host struct is from the block: 0 when the bytes agree.
    fn distance(&self, host: &HostStruct) -> usize {
        match self.bytes(host) {
            Verdict::Agree { .. } => 0,
            Verdict::Disagree(v) => v.len(),
            Verdict::Unknown => usize::MAX,
        }
    }

    /// Lays every proposed fix-it out again: all of them together must make the bytes agree;
    /// otherwise each is kept only if it brings the struct closer, the others lose their
    /// help, and the struct written as the shader lays it out is offered (itself laid out
    /// and compared first).
    pub(super) fn verify_fixes(&mut self, host: &HostStruct) {
        // Packed or derived layouts are not `#[repr(C)]`'s: their edits cannot be laid out here.
        let mut same = host.clone();
        relayout(&mut same);
        if matches!(host.repr, Repr::Derived(_)) || same != *host {
            return;
        }
        let mut known = HashMap::new();
        structs_of(host, &mut known);
        let proposed: Vec<(usize, Fix)> = self
            .fixes
            .iter()
            .enumerate()
            .filter_map(|(i, f)| f.clone().map(|f| (i, f)))
            .collect();
        let together = proposed
            .iter()
            .try_fold(host.clone(), |h, (_, f)| apply(&h, f, &known));
        if together.is_some_and(|h| self.distance(&h) == 0) && !proposed.is_empty() {
            self.other_side(host, proposed.len());
            return;
        }
        let mut cur = host.clone();
        let mut dist = self.distance(host);
        let mut dropped = false;
        for (i, f) in &proposed {
            let next = apply(&cur, f, &known).map(|n| (self.distance(&n), n));
            match next {
                Some((d, n)) if d < dist => {
                    dist = d;
                    cur = n;
                }
                _ => {
                    self.diags[*i].help = None;
                    dropped = true;
                }
            }
        }
        // A finding whose help is advice, not an edit ("remove 16 bytes before ..."), where
        // the edits do not suffice: the rewritten struct says it better.
        if dist > 0 {
            for (i, d) in self.diags.iter_mut().enumerate() {
                if self.fixes[i].is_none()
                    && d.help.as_deref().is_some_and(|h| h.starts_with("remove "))
                {
                    d.help = None;
                    dropped = true;
                }
            }
        }
        if dist == 0 && !dropped {
            self.other_side(host, proposed.len());
            return;
        }
        if let Some((text, changed)) = self.rewritten(host, &known) {
            let help = if dist == 0 {
                format!("or write it as the shader lays it out: `{text}`")
            } else {
                format!("write it as the shader lays it out: `{text}`")
            };
            let at = self
                .diags
                .iter()
                .position(|d| d.code != "layout-repr" && d.help.is_none())
                .or_else(|| self.diags.iter().position(|d| d.code != "layout-repr"));
            if let Some(d) = at.map(|i| &mut self.diags[i]) {
                d.help = Some(match d.help.take() {
                    Some(h) => format!("{h}; {help}"),
                    None => help,
                });
            }
            self.other_side(host, changed);
        }
    }

    /// Adds the fix on the shader's side, where there is one, to the first finding's help, and
    /// says which side changes less (`rust_lines`: the lines the Rust fix changes).
    fn other_side(&mut self, host: &HostStruct, rust_lines: usize) {
        let Some((shader, lines)) = self.shader_side(host) else {
            return;
        };
        let which = match lines.cmp(&rust_lines) {
            std::cmp::Ordering::Less => "the smaller change",
            std::cmp::Ordering::Greater => "a larger change",
            std::cmp::Ordering::Equal => "as large a change",
        };
        let help = format!(
            "or change the shader to the host's layout ({which}: {lines} line(s) against {rust_lines} in Rust): `{shader}`"
        );
        if let Some(d) = self.diags.iter_mut().find(|d| d.code != "layout-repr") {
            d.help = Some(match d.help.take() {
                Some(h) => format!("{h}; {help}"),
                None => help,
            });
        }
    }

    /// The host struct written member by member as the block lays it out (each member's
    /// Rust type, explicit padding where the shader skips bytes), if it lays out to the
    /// block's bytes; with the number of lines it changes against `host`.
    fn rewritten(
        &self,
        host: &HostStruct,
        known: &HashMap<String, HostStruct>,
    ) -> Option<(String, usize)> {
        let members = self.members(self.block.ty, true);
        let mut fields = Vec::new();
        let mut offset = 0u32;
        let mut pads = 0;
        let mut pad = |fields: &mut Vec<HostField>, k: u32| {
            fields.push(HostField {
                name: format!("_pad{pads}"),
                offset: 0,
                ty: parse_ty(&pad_type(k), known).unwrap_or_else(|| HostTy {
                    name: pad_type(k),
                    size: k,
                    align: 1,
                    kind: HostKind::Unknown(String::new()),
                }),
                span: None,
            });
            pads += 1;
        };
        for m in members.iter().filter(|m| !bytes::pad_name(&m.name)) {
            let ty = parse_ty(&self.suggest(m.ty, m.written.as_deref()), known)?;
            if m.offset > offset {
                pad(&mut fields, m.offset - offset);
            }
            let name = host
                .fields
                .iter()
                .find(|f| norm(&f.name) == norm(&m.name))
                .map_or_else(|| snake(&m.name), |f| f.name.clone());
            offset = m.offset + ty.size;
            fields.push(HostField {
                name,
                offset: m.offset,
                ty,
                span: None,
            });
        }
        let size = self.size(self.block.ty);
        let mut out = HostStruct {
            name: host.name.clone(),
            size: 0,
            align: 1,
            repr: Repr::C,
            fields,
            span: None,
            derives: Vec::new(),
        };
        relayout(&mut out);
        if out.size < size {
            let end = out.fields.last().map_or(0, |f| f.offset + f.ty.size);
            pad(&mut out.fields, size - end);
            relayout(&mut out);
        }
        if self.distance(&out) != 0 {
            return None;
        }
        let line = |f: &HostField| format!("{}: {}", f.name, f.ty.name);
        let body: Vec<String> = out.fields.iter().map(line).collect();
        // The lines it changes: fields not as they were at their place, and those added or gone.
        let same = body
            .iter()
            .zip(host.fields.iter().map(line))
            .filter(|(n, o)| **n == *o)
            .count();
        let changed = body.len().max(host.fields.len()) - same;
        Some((
            format!("#[repr(C)] struct {} {{ {} }}", host.name, body.join(", ")),
            changed,
        ))
    }
}
