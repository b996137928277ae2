//! One host struct against one shader block, field by field (rules in the module doc of
//! [`crate::layout`]).
//!
//! In: a program, one of its blocks ([`ShaderBlock`]) and the host struct paired with it. Out:
//! the findings of the pair ([`compare`]), each on the Rust field (primary) and the shader
//! member (label), most with a fix-it that has been laid out again. Rules: the byte view
//! ([`verdict`]) decides first: bytes that agree need only `layout-repr` and a tail note; where
//! they disagree, the field-by-field findings ([`fields`], [`types`]) are kept only over the
//! bytes that differ, the fix-its are verified ([`fixes`], [`shader_fix`]) and the first byte
//! that differs is named; without a byte view every field-by-field finding stays. This file
//! holds the state of one comparison ([`Cmp`]) and what every step asks of it (sizes,
//! alignments, members, where a finding goes); where shader structs are written is
//! [`spans`], the Rust words of messages and fix-its [`words`].

mod fields;
mod fixes;
mod shader_fix;
mod spans;
mod types;
mod verdict;
mod words;

use std::collections::HashMap;

use naga::{Handle, Type, TypeInner as T};

use super::bytes::{self, Verdict};
use super::{rule_word, HostField, HostStruct, ShaderBlock};
use crate::diagnostics::{Diagnostic, Span};
use crate::front::{Program, Unit};
use crate::ir::type_name;
use crate::reflect::{std_align, Rule};
use crate::source::Language;

pub(super) use spans::{block_span, member_span};
use spans::{member_spans, region};

/// A member of a shader struct.
struct Member {
    name: String,
    ty: Handle<Type>,
    offset: u32,
    span: Option<Span>,
    /// The type as the user wrote it where the IR differs (GL's `bool` uniform is kept as `uint`).
    written: Option<String>,
}

struct Cmp<'a> {
    program: &'a Program,
    unit: &'a Unit,
    block: &'a ShaderBlock,
    layouter: naga::proc::Layouter,
    diags: Vec<Diagnostic>,
    /// Nested (host struct, shader struct) pairs already compared.
    done: Vec<(String, Handle<Type>)>,
    repr_done: Vec<String>,
    /// Padding fields suggested so far, per struct, so each fix-it names a fresh `_padN`.
    pads: HashMap<String, u32>,
    /// The bytes each finding is about (offsets in the block), parallel to `diags`: a finding
    /// whose bytes agree is dropped when there is a byte view ([`bytes`]).
    ranges: Vec<Option<std::ops::Range<u32>>>,
    /// The offset of the struct being compared inside the block.
    base: u32,
    /// The edit the next pushed finding's help proposes, parallel to `diags` once pushed.
    fix: Option<Fix>,
    fixes: Vec<Option<Fix>>,
    /// [`Cmp::shader_leaves`], once.
    leaves: std::cell::OnceCell<Option<Vec<bytes::ShaderLeaf>>>,
}

/// An edit of a host struct that a fix-it proposes, so it can be laid out again before it is
/// offered. Fields are named; `strukt` is the struct's name (nested structs included).
#[derive(Debug, Clone)]
enum Fix {
    /// Insert `name: ty` after the field `after` (`None`: at the end).
    Insert {
        strukt: String,
        after: Option<String>,
        before: Option<String>,
        name: String,
        ty: String,
    },
    Retype {
        strukt: String,
        field: String,
        ty: String,
    },
    Remove {
        strukt: String,
        field: String,
    },
}

pub(super) fn compare(
    program: &Program,
    block: &ShaderBlock,
    host: &HostStruct,
) -> Vec<Diagnostic> {
    let unit = &program.units[block.unit];
    let mut layouter = naga::proc::Layouter::default();
    let _ = layouter.update(unit.module.to_ctx());
    let mut c = Cmp {
        program,
        unit,
        block,
        layouter,
        diags: Vec::new(),
        done: Vec::new(),
        repr_done: Vec::new(),
        pads: HashMap::new(),
        ranges: Vec::new(),
        base: 0,
        fix: None,
        fixes: Vec::new(),
        leaves: std::cell::OnceCell::new(),
    };
    match c.bytes(host) {
        Verdict::Agree { tail } => {
            c.repr_all(host, block.ty);
            if tail > 0 {
                c.tail_note(host, tail);
            }
        }
        Verdict::Disagree(found) => {
            c.compare_struct(host, block.ty, true, false);
            c.keep_disagreeing(&found);
            c.verify_fixes(host);
            c.first_byte(host, &found);
        }
        Verdict::Unknown => c.compare_struct(host, block.ty, true, false),
    }
    c.diags
}

impl Cmp<'_> {
    /// The global whose declaration holds the top struct's text (none for an array's
    /// elements: their struct is declared on its own).
    fn top_global(&self, top: bool) -> Option<Handle<naga::GlobalVariable>> {
        (top && self.block.element.is_none()).then_some(self.block.global)
    }

    fn push(&mut self, d: Diagnostic, range: Option<std::ops::Range<u32>>) {
        self.diags.push(d);
        self.ranges.push(range);
        self.fixes.push(self.fix.take());
    }

    /// A member's bytes in the block.
    fn member_range(&self, m: &Member) -> Option<std::ops::Range<u32>> {
        let start = self.base + m.offset;
        Some(start..start + self.size(m.ty).max(1))
    }

    fn module(&self) -> &naga::Module {
        &self.unit.module
    }

    fn size(&self, ty: Handle<Type>) -> u32 {
        self.module().types[ty]
            .inner
            .try_size(self.module().to_ctx())
            .unwrap_or(0)
    }

    fn align(&self, ty: Handle<Type>) -> u32 {
        match self.block.rule {
            Rule::Std140 => std_align(self.module(), ty, true),
            Rule::Std430 => std_align(self.module(), ty, false),
            _ => self.layouter[ty].alignment * 1,
        }
    }

    fn rule(&self) -> &'static str {
        rule_word(self.block.rule)
    }

    fn ty_name(&self, ty: Handle<Type>) -> String {
        type_name(self.module(), ty, self.unit.language == Language::Glsl)
    }

    fn member_ty(&self, m: &Member) -> String {
        m.written.clone().unwrap_or_else(|| self.ty_name(m.ty))
    }

    fn members(&self, sty: Handle<Type>, top: bool) -> Vec<Member> {
        let T::Struct { members, .. } = &self.module().types[sty].inner else {
            return Vec::new();
        };
        let default = if top && self.block.default_block && self.block.element.is_none() {
            self.program.default_block.as_ref()
        } else {
            None
        };
        // Looked up once per struct, not once per member: blocks can have thousands.
        let decls: HashMap<&str, _> = default
            .map(|d| {
                d.members
                    .iter()
                    .rev()
                    .map(|x| (x.name.as_str(), x))
                    .collect()
            })
            .unwrap_or_default();
        let spans = if default.is_none() {
            member_spans(self.unit, sty, self.top_global(top))
        } else {
            HashMap::new()
        };
        members
            .iter()
            .map(|m| {
                let name = m.name.clone().unwrap_or_default();
                let decl = decls.get(name.as_str()).copied();
                let written = decl
                    .map(|d| d.ty.split_whitespace().collect::<String>())
                    .filter(|t| t.starts_with("bool") || t.starts_with("bvec"));
                Member {
                    span: match decl {
                        Some(d) => Some(d.decl.clone()),
                        None => spans.get(name.as_str()).cloned(),
                    },
                    name,
                    ty: m.ty,
                    offset: m.offset,
                    written,
                }
            })
            .collect()
    }

    /// The shader struct as messages name it.
    fn describe(&self, sty: Handle<Type>, top: bool) -> String {
        if top {
            self.block.describe()
        } else {
            let name = self.module().types[sty].name.clone().unwrap_or_default();
            format!("the {} struct `{name}`", self.rule())
        }
    }

    fn struct_span(&self, sty: Handle<Type>, top: bool) -> Option<Span> {
        if top {
            return block_span(self.program, self.block);
        }
        let name = self.module().types[sty].name.clone()?;
        self.unit.word_span(region(self.unit, sty, None)?, &name)
    }

    fn next_pad(&mut self, host: &HostStruct) -> String {
        let existing = host
            .fields
            .iter()
            .filter(|f| f.name.starts_with("_pad"))
            .count() as u32;
        let n = self.pads.entry(host.name.clone()).or_insert(existing);
        *n += 1;
        format!("_pad{}", *n - 1)
    }

    /// A finding on a pair: primary on the Rust field, label on the shader member.
    fn on_pair(
        &self,
        mut d: Diagnostic,
        f: &HostField,
        host_msg: String,
        m: &Member,
        shader_msg: String,
    ) -> Diagnostic {
        match (&f.span, &m.span) {
            (Some(h), s) => {
                d = d.with_span(h.clone(), host_msg);
                if let Some(s) = s {
                    d = d.with_label(s.clone(), shader_msg);
                }
                d
            }
            (None, Some(s)) => d.with_span(s.clone(), shader_msg),
            (None, None) => d.in_file(self.unit.file),
        }
    }

    /// A finding on a struct: primary on the Rust struct, label on the shader side.
    fn on_struct(
        &self,
        mut d: Diagnostic,
        host: &HostStruct,
        host_msg: String,
        shader: Option<Span>,
        shader_msg: String,
    ) -> Diagnostic {
        match (&host.span, shader) {
            (Some(h), s) => {
                d = d.with_span(h.clone(), host_msg);
                if let Some(s) = s {
                    d = d.with_label(s, shader_msg);
                }
                d
            }
            (None, Some(s)) => d.with_span(s, shader_msg),
            (None, None) => d.in_file(self.unit.file),
        }
    }
}
