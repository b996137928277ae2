//! The fix on the shader's side: the block rewritten to the host's layout.
//!
//! In: the host struct and the block's members. Out: the block's declaration with its members
//! in the Rust struct's order and `f32` padding where Rust leaves gaps, with the number of
//! lines it changes, or nothing. Rules: only for a block (not an array element) whose every
//! member pairs with a Rust field by name; each member where the Rust field is, aligned as the
//! rule aligns it; only offered if it lays out to the Rust struct's bytes and changes
//! something.

use super::super::bytes::{self, Verdict};
use super::super::{norm, HostField, HostStruct};
use super::words::is_pad;
use super::{Cmp, Member};
use crate::source::Language;

impl Cmp<'_> {
    /// The block's members in the Rust struct's order with `f32` padding where Rust leaves a
    /// gap, if that lays out to the Rust struct's bytes: the fix on the shader's side. With
    /// the number of lines it changes.
    pub(super) fn shader_side(&self, host: &HostStruct) -> Option<(String, usize)> {
        if self.block.element.is_some() {
            return None;
        }
        let members: Vec<Member> = self
            .members(self.block.ty, true)
            .into_iter()
            .filter(|m| !bytes::pad_name(&m.name))
            .collect();
        let fields: Vec<&HostField> = host.fields.iter().filter(|f| !is_pad(f)).collect();
        if fields.len() != members.len() {
            return None;
        }
        let glsl = self.unit.language == Language::Glsl;
        let mut lines = Vec::new();
        let mut changed = 0;
        let mut cur = 0u32;
        let mut pads = 0;
        let mut align = 1u32;
        let boolish = |_: &str| false;
        let mut side = bytes::ShaderSide {
            module: self.module(),
            leaves: Vec::new(),
            boolish: &boolish,
        };
        for (i, f) in fields.iter().enumerate() {
            let mi = members
                .iter()
                .position(|m| norm(&m.name) == norm(&f.name))?;
            let m = &members[mi];
            let a = self.align(m.ty).max(1);
            align = align.max(a);
            if f.offset < cur || !f.offset.is_multiple_of(a) || !(f.offset - cur).is_multiple_of(4)
            {
                return None;
            }
            for _ in 0..(f.offset - cur) / 4 {
                lines.push(self.member_line(&format!("_pad{pads}"), "f32", glsl));
                pads += 1;
                changed += 1;
            }
            if mi != i {
                changed += 1;
            }
            lines.push(self.member_line(&m.name, &self.member_ty(m), glsl));
            if !side.flatten(
                m.ty,
                f.offset,
                &m.name,
                (self.block.ty, mi),
                false,
                None,
                &norm(&m.name),
            ) {
                return None;
            }
            cur = f.offset + self.size(m.ty);
        }
        if changed == 0 {
            return None;
        }
        let mut hl = Vec::new();
        bytes::struct_leaves(host, 0, "", false, &mut hl).ok()?;
        let size = cur.div_ceil(align) * align;
        if !matches!(
            bytes::verdict(&side.leaves, &hl, host.size, size, &[]),
            Verdict::Agree { .. }
        ) {
            return None;
        }
        let body = lines.join(" ");
        let text = if self.block.default_block {
            body
        } else if glsl {
            format!(
                "{} {} {{ {body} }};",
                if self.block.storage {
                    "buffer"
                } else {
                    "uniform"
                },
                self.block.type_name
            )
        } else {
            format!("struct {} {{ {body} }}", self.block.type_name)
        };
        Some((text, changed))
    }

    fn member_line(&self, name: &str, ty: &str, glsl: bool) -> String {
        match (glsl, self.block.default_block) {
            (true, true) => format!("uniform {} {name};", glsl_ty(ty)),
            (true, false) => format!("{} {name};", glsl_ty(ty)),
            (false, _) => format!("{name}: {ty},"),
        }
    }
}

/// `f32` as GLSL writes it (the other names are GLSL's already in a GLSL program).
fn glsl_ty(ty: &str) -> &str {
    if ty == "f32" {
        "float"
    } else {
        ty
    }
}
