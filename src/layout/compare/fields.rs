//! Field by field: pairing a struct's fields with its members, and the findings about where
//! they are.
//!
//! In: a host struct and the shader struct it stands for (the block's, or one nested in it).
//! Out: `layout-repr`, `layout-offset`, `layout-missing-field`, `layout-extra-field` and the
//! total `layout-size`, each with its fix-it in [`Cmp::fix`]. Rules: fields pair with members
//! by name (case and `_` aside), then what is left by position; padding pairs with nothing;
//! `layout-offset` only where the shift between the two sides changes and no finding just
//! before explains it; after a field of unknown type, offsets are not compared; the total
//! size only when nothing else was found (and never for a runtime-sized tail or an array
//! element).

use std::collections::HashMap;

use naga::{Handle, Type, TypeInner as T};

use super::super::bytes;
use super::super::{norm, HostField, HostKind, HostStruct, Repr};
use super::words::{is_pad, narrow3, pad_type, snake, wide3};
use super::{Cmp, Fix, Member};
use crate::diagnostics::Diagnostic;

impl Cmp<'_> {
    /// `layout-repr` for a struct without `#[repr(C)]`, once per struct.
    pub(super) fn repr(&mut self, host: &HostStruct, sty: Handle<Type>, top: bool) {
        let place = self.describe(sty, top);
        if host.repr == Repr::Rust && !self.repr_done.contains(&host.name) {
            self.repr_done.push(host.name.clone());
            let d = Diagnostic::error(
                "layout-repr",
                format!(
                    "`{}` has no `#[repr(C)]`, so its layout is undefined: rustc may reorder its fields",
                    host.name
                ),
            )
            .with_note(format!(
                "shadecheck compared it with {place} as if it were `#[repr(C)]`"
            ))
            .with_help(format!(
                "add `#[repr(C)]` above `struct {}` (bytemuck's `Pod` derive needs it too)",
                host.name
            ));
            let d = self.on_struct(
                d,
                host,
                "no `#[repr(C)]`".into(),
                self.struct_span(sty, top),
                format!("paired with this {} layout", self.rule()),
            );
            self.push(d, None);
        }
    }

    pub(super) fn compare_struct(
        &mut self,
        host: &HostStruct,
        sty: Handle<Type>,
        top: bool,
        elem: bool,
    ) {
        if !top {
            let key = (host.name.clone(), sty);
            if self.done.contains(&key) {
                return;
            }
            self.done.push(key);
        }
        let place = self.describe(sty, top);
        self.repr(host, sty, top);

        let mut members = self.members(sty, top);
        // Padding the shader spells out is never a missing field.
        members.retain(|m| !bytes::pad_name(&m.name));
        let first = self.diags.len();
        let n = host.fields.len();
        let cand: Vec<usize> = (0..n).filter(|&i| !is_pad(&host.fields[i])).collect();
        let mut pair: Vec<Option<usize>> = vec![None; members.len()];
        let mut taken = vec![false; n];
        // Candidates by normalized name, in field order (one map, not a scan per member).
        let mut by_name: HashMap<String, std::collections::VecDeque<usize>> = HashMap::new();
        for &hi in &cand {
            by_name
                .entry(norm(&host.fields[hi].name))
                .or_default()
                .push_back(hi);
        }
        for (mi, m) in members.iter().enumerate() {
            if let Some(hi) = by_name.get_mut(&norm(&m.name)).and_then(|q| q.pop_front()) {
                pair[mi] = Some(hi);
                taken[hi] = true;
            }
        }
        // Renamed fields: pair what is left by position.
        for (slot, &hi) in pair.iter_mut().zip(&cand) {
            if slot.is_none() && !taken[hi] {
                *slot = Some(hi);
                taken[hi] = true;
            }
        }

        let last = members.len().saturating_sub(1);
        let runtime_tail = members.last().is_some_and(|m| {
            matches!(
                self.module().types[m.ty].inner,
                T::Array {
                    size: naga::ArraySize::Dynamic,
                    ..
                }
            )
        });
        let mut shift: i64 = 0; // Rust offset minus shader offset, as last seen
        let mut quiet = false; // the next shift is explained by the previous finding
        let mut blind = false; // after an unknown type, Rust offsets mean nothing
        let mut prev: Option<(usize, usize)> = None;
        for (mi, m) in members.iter().enumerate() {
            let Some(hi) = pair[mi] else {
                if !(runtime_tail && mi == last) {
                    self.missing(host, &members, &pair, mi, &place);
                    quiet = true;
                }
                continue;
            };
            let f = &host.fields[hi];
            let from = prev.map_or(0, |(p, _)| p + 1);
            if (from..hi).any(|i| !taken[i] && !is_pad(&host.fields[i])) {
                quiet = true; // an extra field sits in between
            }
            if let HostKind::Unknown(why) = &f.ty.kind {
                let d = Diagnostic::error(
                    "layout-type",
                    format!("cannot lay out `{}.{}`: {why}", host.name, f.name),
                )
                .with_help("use `f32`, `i32`, `u32`, glam's vectors and matrices, arrays of them, or a struct of this file");
                let mty = self.member_ty(m);
                let d = self.on_pair(
                    d,
                    f,
                    format!("`{}`", f.ty.name),
                    m,
                    format!("`{mty} {}`", m.name),
                );
                self.push(d, self.member_range(m));
                blind = true;
                continue;
            }
            if !blind {
                let d = f.offset as i64 - m.offset as i64;
                if d != shift {
                    if !quiet {
                        let p = prev.map(|(ph, pm)| (&host.fields[ph], &members[pm]));
                        self.offset(host, f, m, p, d - shift, &place);
                    }
                    shift = d;
                }
            }
            let before = self.diags.len();
            self.field(host, f, m, &place);
            quiet = self.diags.len() > before;
            prev = Some((hi, mi));
        }
        for &hi in &cand {
            if !taken[hi] {
                self.extra(host, &host.fields[hi], &members, &pair, sty, top, &place);
            }
        }
        // The total size only when nothing else was found: a shifted or missing field
        // changes it too, and its fix-it comes first.
        let shader_size = self.size(sty);
        if self.diags.len() == first && !blind && !elem && !runtime_tail && host.size != shader_size
        {
            self.total_size(host, sty, top, shader_size, &place);
        }
    }

    /// `layout-offset` where the shift between the two sides changes (`local`: by how many
    /// bytes, Rust minus shader), with a fix-it by the cause.
    fn offset(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        m: &Member,
        prev: Option<(&HostField, &Member)>,
        local: i64,
        place: &str,
    ) {
        let rule = self.rule();
        let mty = self.member_ty(m);
        let help = if local < 0 {
            self.help_add_padding(host, f, m, prev, (-local) as u32)
        } else {
            self.help_remove_bytes(host, f, m, prev, local as u32)
        };
        let d = Diagnostic::error(
            "layout-offset",
            format!(
                "`{}.{}` is at offset {} in Rust, but {place} has `{}` at {}",
                host.name, f.name, f.offset, m.name, m.offset
            ),
        )
        .with_help(help);
        let d = self.on_pair(
            d,
            f,
            format!("offset {} (`{}`)", f.offset, f.ty.name),
            m,
            format!("{rule} offset {} (`{mty}`)", m.offset),
        );
        self.push(d, self.member_range(m));
    }

    /// The help (and fix-it) for a Rust field `k` bytes before its member: padding after a
    /// 12-byte `vec3` before it, or before the field.
    fn help_add_padding(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        m: &Member,
        prev: Option<(&HostField, &Member)>,
        k: u32,
    ) -> String {
        let rule = self.rule();
        let mty = self.member_ty(m);
        let align = self.align(m.ty);
        let vec3_before = prev.filter(|(pf, pm)| {
            pf.ty.size == 12
                && matches!(pf.ty.kind, HostKind::Vector { len: 3, .. })
                && matches!(
                    self.module().types[pm.ty].inner,
                    T::Vector {
                        size: naga::VectorSize::Tri,
                        ..
                    }
                )
        });
        match vec3_before {
            Some((pf, _)) => {
                let pad = self.next_pad(host);
                let wide = wide3(&pf.ty.name)
                    .map(|w| format!("use `{w}`, or "))
                    .unwrap_or_default();
                self.fix = Some(Fix::Insert {
                    strukt: host.name.clone(),
                    after: Some(pf.name.clone()),
                    before: None,
                    name: pad.clone(),
                    ty: pad_type(k),
                });
                format!(
                    "`{}` ends at {} but {rule} starts `{}` at {}: {wide}add `{pad}: {}` after `{}`",
                    pf.ty.name,
                    pf.offset + pf.ty.size,
                    m.name,
                    m.offset,
                    pad_type(k),
                    pf.name
                )
            }
            None => {
                let pad = self.next_pad(host);
                let why = if m.offset.is_multiple_of(align) && !f.offset.is_multiple_of(align) {
                    format!("{rule} aligns `{mty}` to {align}")
                } else {
                    format!("{rule} places `{}` {k} bytes later", m.name)
                };
                self.fix = Some(Fix::Insert {
                    strukt: host.name.clone(),
                    after: None,
                    before: Some(f.name.clone()),
                    name: pad.clone(),
                    ty: pad_type(k),
                });
                format!("{why}: add `{pad}: {}` before `{}`", pad_type(k), f.name)
            }
        }
    }

    /// The help (and fix-it) for a Rust field `k` bytes after its member: a 16-byte vector
    /// before it where the shader packs after 12 bytes, padding to shrink or remove, an
    /// alignment Rust raises, or bytes to remove.
    fn help_remove_bytes(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        m: &Member,
        prev: Option<(&HostField, &Member)>,
        k: u32,
    ) -> String {
        let rule = self.rule();
        let mty = self.member_ty(m);
        let align = self.align(m.ty);
        let wide_before = prev.filter(|(pf, pm)| {
            narrow3(&pf.ty.name).is_some()
                && matches!(
                    self.module().types[pm.ty].inner,
                    T::Vector {
                        size: naga::VectorSize::Tri,
                        ..
                    }
                )
                && m.offset == pm.offset + 12
        });
        let pads: Vec<&HostField> = match prev {
            Some((pf, _)) => host
                .fields
                .iter()
                .filter(|x| is_pad(x) && x.offset >= pf.offset + pf.ty.size && x.offset < f.offset)
                .collect(),
            None => host
                .fields
                .iter()
                .filter(|x| is_pad(x) && x.offset < f.offset)
                .collect(),
        };
        if let Some((pf, pm)) = wide_before {
            self.fix = Some(Fix::Retype {
                strukt: host.name.clone(),
                field: pf.name.clone(),
                ty: narrow3(&pf.ty.name).unwrap_or("Vec3").into(),
            });
            format!(
                "`{}` is {} bytes, but {rule} packs `{}` right after the 12 bytes of `{}`: use `{}` for `{}`",
                pf.ty.name,
                pf.ty.size,
                m.name,
                pm.name,
                narrow3(&pf.ty.name).unwrap_or("Vec3"),
                pf.name
            )
        } else if !pads.is_empty() {
            if let [one] = pads.as_slice() {
                self.fix = Some(if one.ty.size > k && one.ty.size.is_multiple_of(4) {
                    Fix::Retype {
                        strukt: host.name.clone(),
                        field: one.name.clone(),
                        ty: pad_type(one.ty.size - k),
                    }
                } else {
                    Fix::Remove {
                        strukt: host.name.clone(),
                        field: one.name.clone(),
                    }
                });
            }
            let names: Vec<String> = pads.iter().map(|p| format!("`{}`", p.name)).collect();
            format!(
                "{k} bytes too many before `{}`: shrink or remove {}",
                f.name,
                names.join(", ")
            )
        } else if f.ty.align > align {
            format!(
                "`{}` is aligned to {} in Rust, but {rule} aligns `{mty}` to {align}: use a less aligned type (an array such as `[f32; N]`)",
                f.ty.name, f.ty.align
            )
        } else {
            // Not a fix-it by itself: `verify_fixes` offers the reordered or rewritten
            // struct instead.
            format!("remove {k} bytes before `{}`", f.name)
        }
    }

    fn missing(
        &mut self,
        host: &HostStruct,
        members: &[Member],
        pair: &[Option<usize>],
        mi: usize,
        place: &str,
    ) {
        let m = &members[mi];
        let mty = self.member_ty(m);
        let suggest = self.suggest(m.ty, m.written.as_deref());
        let after = (0..mi)
            .rev()
            .find_map(|i| pair[i])
            .map(|hi| &host.fields[hi]);
        let before = (mi + 1..members.len())
            .find_map(|i| pair[i])
            .map(|hi| &host.fields[hi]);
        let at = match (after, before) {
            (Some(a), _) => format!(" after `{}`", a.name),
            (None, Some(b)) => format!(" before `{}`", b.name),
            _ => String::new(),
        };
        let d = Diagnostic::error(
            "layout-missing-field",
            format!(
                "`{}` has no field for `{}`, the `{mty}` at offset {} of {place}",
                host.name, m.name, m.offset
            ),
        )
        .with_help(format!("add `{}: {suggest}`{at}", snake(&m.name)));
        self.fix = Some(Fix::Insert {
            strukt: host.name.clone(),
            after: after.map(|a| a.name.clone()),
            before: if after.is_none() {
                before.map(|b| b.name.clone())
            } else {
                None
            },
            name: snake(&m.name),
            ty: suggest.clone(),
        });
        let d = self.on_struct(
            d,
            host,
            format!("no field for `{}`", m.name),
            m.span.clone(),
            format!("`{mty} {}` at offset {}", m.name, m.offset),
        );
        self.push(d, self.member_range(m));
    }

    #[allow(clippy::too_many_arguments)]
    fn extra(
        &mut self,
        host: &HostStruct,
        f: &HostField,
        members: &[Member],
        pair: &[Option<usize>],
        sty: Handle<Type>,
        top: bool,
        place: &str,
    ) {
        let unpaired: Vec<&str> = members
            .iter()
            .zip(pair)
            .filter(|(_, p)| p.is_none())
            .map(|(m, _)| m.name.as_str())
            .collect();
        let help = match crate::diagnostics::did_you_mean(&f.name, unpaired.iter().copied()) {
            Some(best) => format!("did you mean `{best}`?"),
            None => {
                self.fix = Some(Fix::Remove {
                    strukt: host.name.clone(),
                    field: f.name.clone(),
                });
                format!(
                    "remove it, or name it `_{}` if it is padding",
                    f.name.trim_start_matches('_')
                )
            }
        };
        let mut d = Diagnostic::error(
            "layout-extra-field",
            format!(
                "`{}.{}` (offset {}) has no counterpart in {place}",
                host.name, f.name, f.offset
            ),
        )
        .with_help(help);
        let shader = self.struct_span(sty, top);
        let label = format!("{place} has no `{}`", f.name);
        d = match (&f.span, shader) {
            (Some(h), s) => {
                d = d.with_span(h.clone(), "not in the shader");
                match s {
                    Some(s) => d.with_label(s, label),
                    None => d,
                }
            }
            (None, Some(s)) => d.with_span(s, label),
            (None, None) => d.in_file(self.unit.file),
        };
        self.push(
            d,
            Some(self.base + f.offset..self.base + f.offset + f.ty.size),
        );
    }

    fn total_size(
        &mut self,
        host: &HostStruct,
        sty: Handle<Type>,
        top: bool,
        shader_size: u32,
        place: &str,
    ) {
        let align = self.align(sty);
        let help = if host.size < shader_size {
            let pad = self.next_pad(host);
            self.fix = Some(Fix::Insert {
                strukt: host.name.clone(),
                after: None,
                before: None,
                name: pad.clone(),
                ty: pad_type(shader_size - host.size),
            });
            format!(
                "add `{pad}: {}` at the end of `{}` (the tail padding {place} has)",
                pad_type(shader_size - host.size),
                host.name
            )
        } else {
            format!(
                "`{}` is {} bytes larger: remove padding at its end, or lower its alignment ({} in Rust)",
                host.name,
                host.size - shader_size,
                host.align
            )
        };
        let d = Diagnostic::error(
            "layout-size",
            format!(
                "`{}` is {} bytes in Rust, but {place} is {shader_size} bytes (its size rounds up to its alignment, {align})",
                host.name, host.size
            ),
        )
        .with_help(help);
        let d = self.on_struct(
            d,
            host,
            format!("{} bytes", host.size),
            self.struct_span(sty, top),
            format!("{shader_size} bytes"),
        );
        self.push(
            d,
            Some(self.base + host.size.min(shader_size)..self.base + host.size.max(shader_size)),
        );
    }
}
