//! Host structs read from a Rust file with `syn`.
//!
//! In: a Rust file in the [`SourceDb`] (so diagnostics point into it). Out: every non-generic
//! struct of the file (inline `mod`s included), laid out as `#[repr(C)]` lays it out, with the
//! byte span of each name; or a `rust-syntax` diagnostic. Rules: field types resolve through the
//! file's structs, type aliases and integer `const`s, the primitives `f32 f64 i32 u32 bool`,
//! arrays, and glam's vectors and matrices by their last path segment (`Vec3`, `glam::Vec3`).
//! glam's sizes are those of glam 0.30 with its default features; a type that resolves to none
//! of these is [`HostKind::Unknown`], reported only if its struct pairs with a block.
//! `#[repr(align(N))]` and `#[repr(packed)]` are honoured.

use std::collections::HashMap;

use super::{HostField, HostKind, HostStruct, HostTy, Repr, Scalar};
use crate::diagnostics::{Diagnostic, FileId, SourceDb, Span};

/// The `'static` spelling of an integer primitive.
fn builtin_name(name: &str) -> &'static str {
    [
        "u8", "i8", "u16", "i16", "u64", "i64", "u128", "i128", "usize", "isize",
    ]
    .into_iter()
    .find(|n| *n == name)
    .unwrap_or("?")
}

/// A glam type or primitive by name, with glam 0.30's default-feature layout.
pub fn builtin(name: &str) -> Option<HostTy> {
    use HostKind as K;
    use Scalar::*;
    let v = |s, len| K::Vector { scalar: s, len };
    let m = |n, stride| K::Matrix {
        scalar: F32,
        columns: n,
        rows: n,
        column_stride: stride,
    };
    let (size, align, kind) = match name {
        "f32" => (4, 4, K::Scalar(F32)),
        "f64" => (8, 8, K::Scalar(F64)),
        "i32" => (4, 4, K::Scalar(I32)),
        "u32" => (4, 4, K::Scalar(U32)),
        "bool" => (1, 1, K::Scalar(Bool)),
        "u8" | "i8" | "u16" | "i16" | "u64" | "i64" | "u128" | "i128" | "usize" | "isize" => {
            // usize is 8 bytes on the 64-bit hosts shadecheck runs on.
            let size: u32 = match name {
                "u8" | "i8" => 1,
                "u16" | "i16" => 2,
                "u128" | "i128" => 16,
                _ => 8,
            };
            let name = builtin_name(name);
            (size, size.min(8), K::Scalar(Other { name, size }))
        }
        "Vec2" => (8, 4, v(F32, 2)),
        "Vec3" => (12, 4, v(F32, 3)),
        // SIMD (or, without it, `repr(align(16))`) in glam 0.30.
        "Vec3A" => (16, 16, v(F32, 3)),
        "Vec4" => (16, 16, v(F32, 4)),
        "IVec2" => (8, 4, v(I32, 2)),
        "IVec3" => (12, 4, v(I32, 3)),
        "IVec4" => (16, 4, v(I32, 4)),
        "UVec2" => (8, 4, v(U32, 2)),
        "UVec3" => (12, 4, v(U32, 3)),
        "UVec4" => (16, 4, v(U32, 4)),
        "BVec2" => (2, 1, v(Bool, 2)),
        "BVec3" => (3, 1, v(Bool, 3)),
        "BVec4" => (4, 1, v(Bool, 4)),
        "Mat2" => (16, 16, m(2, 8)),
        "Mat3" => (36, 4, m(3, 12)),
        "Mat3A" => (48, 16, m(3, 16)),
        "Mat4" => (64, 16, m(4, 16)),
        _ => return None,
    };
    Some(HostTy {
        name: name.into(),
        size,
        align,
        kind,
    })
}

fn unknown(name: String, why: String) -> HostTy {
    HostTy {
        name,
        size: 0,
        align: 1,
        kind: HostKind::Unknown(why),
    }
}

struct Reader<'a> {
    file: FileId,
    text: &'a str,
    line_starts: Vec<usize>,
    structs: HashMap<String, &'a syn::ItemStruct>,
    aliases: HashMap<String, &'a syn::Type>,
    consts: HashMap<String, &'a syn::Expr>,
    memo: HashMap<String, Option<HostStruct>>,
    /// How deep each resolved struct nests structs (1: none inside), so a chain of structs is
    /// refused at the limit even when each link comes from the memo.
    depths: HashMap<String, usize>,
    /// Structs and aliases being resolved, to stop on cycles.
    stack: Vec<String>,
}

/// How deep a field type nests structs, from the depths of the structs already resolved.
fn nesting(ty: &HostTy, depths: &HashMap<String, usize>) -> usize {
    match &ty.kind {
        HostKind::Struct(s) => depths.get(&s.name).copied().unwrap_or(1),
        HostKind::Array { elem, .. } => nesting(elem, depths),
        _ => 0,
    }
}

fn collect<'a>(items: &'a [syn::Item], r: &mut Reader<'a>, order: &mut Vec<String>) {
    for item in items {
        match item {
            syn::Item::Struct(s) => {
                let name = s.ident.to_string();
                if let std::collections::hash_map::Entry::Vacant(e) = r.structs.entry(name) {
                    order.push(e.key().clone());
                    e.insert(s);
                }
            }
            syn::Item::Type(t) => {
                r.aliases.entry(t.ident.to_string()).or_insert(&t.ty);
            }
            syn::Item::Const(c) => {
                r.consts.entry(c.ident.to_string()).or_insert(&c.expr);
            }
            syn::Item::Mod(m) => {
                if let Some((_, items)) = &m.content {
                    collect(items, r, order);
                }
            }
            _ => {}
        }
    }
}

impl Reader<'_> {
    /// proc-macro2 gives 1-based lines and 0-based columns in characters.
    fn offset(&self, lc: proc_macro2::LineColumn) -> usize {
        let Some(&start) = self.line_starts.get(lc.line.saturating_sub(1)) else {
            return self.text.len();
        };
        let line = &self.text[start..];
        start
            + line
                .char_indices()
                .nth(lc.column)
                .map_or(line.len(), |(i, _)| i)
    }

    fn span(&self, s: proc_macro2::Span) -> Span {
        let start = self.offset(s.start());
        let end = self.offset(s.end()).max(start);
        Span::new(self.file, start..end)
    }

    /// The text a syntax node covers, for naming types as written.
    fn text_of(&self, node: &impl syn::spanned::Spanned) -> String {
        let sp = self.span(node.span());
        let t = self.text.get(sp.range).unwrap_or("?");
        t.split_whitespace().collect::<Vec<_>>().join(" ")
    }

    fn eval(&mut self, e: &syn::Expr, depth: usize) -> Option<u64> {
        if depth > 16 {
            return None;
        }
        match e {
            syn::Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Int(i),
                ..
            }) => i.base10_parse().ok(),
            syn::Expr::Paren(p) => self.eval(&p.expr, depth + 1),
            syn::Expr::Group(g) => self.eval(&g.expr, depth + 1),
            syn::Expr::Path(p) if p.qself.is_none() => {
                let name = p.path.segments.last()?.ident.to_string();
                let e = *self.consts.get(&name)?;
                self.eval(e, depth + 1)
            }
            syn::Expr::Binary(b) => {
                let (l, r) = (
                    self.eval(&b.left, depth + 1)?,
                    self.eval(&b.right, depth + 1)?,
                );
                match b.op {
                    syn::BinOp::Add(_) => l.checked_add(r),
                    syn::BinOp::Sub(_) => l.checked_sub(r),
                    syn::BinOp::Mul(_) => l.checked_mul(r),
                    syn::BinOp::Div(_) => l.checked_div(r),
                    _ => None,
                }
            }
            _ => None,
        }
    }

    fn resolve(&mut self, ty: &syn::Type) -> HostTy {
        match ty {
            syn::Type::Paren(p) => self.resolve(&p.elem),
            syn::Type::Group(g) => self.resolve(&g.elem),
            syn::Type::Array(a) => {
                let elem = self.resolve(&a.elem);
                let Some(len) = self.eval(&a.len, 0).and_then(|n| u32::try_from(n).ok()) else {
                    return unknown(
                        self.text_of(ty),
                        format!(
                            "the array length `{}` is not an integer or a `const` of this file",
                            self.text_of(&a.len)
                        ),
                    );
                };
                if let HostKind::Unknown(why) = &elem.kind {
                    return unknown(format!("[{}; {len}]", elem.name), why.clone());
                }
                HostTy {
                    name: format!("[{}; {len}]", elem.name),
                    size: elem.size.saturating_mul(len),
                    align: elem.align,
                    kind: HostKind::Array {
                        elem: Box::new(elem),
                        len,
                    },
                }
            }
            syn::Type::Path(p) if p.qself.is_none() => {
                let written = self.text_of(ty);
                let Some(last) = p.path.segments.last() else {
                    return unknown(written, "an empty path".into());
                };
                if !matches!(last.arguments, syn::PathArguments::None) {
                    return unknown(
                        written.clone(),
                        format!("`{written}` is generic; shadecheck lays out concrete types only"),
                    );
                }
                let name = last.ident.to_string();
                let single = p.path.segments.len() == 1;
                if single && !self.stack.contains(&name) {
                    if let Some(&alias) = self.aliases.get(&name) {
                        self.stack.push(name.clone());
                        let mut t = self.resolve(alias);
                        self.stack.pop();
                        t.name = name;
                        return t;
                    }
                    if self.structs.contains_key(&name) {
                        return match self.resolve_struct(&name) {
                            Some(s) => HostTy::structure(s),
                            None if self.stack.len() >= MAX_STRUCT_NESTING
                                || self.depths.get(&name) > Some(&MAX_STRUCT_NESTING) =>
                            {
                                unknown(
                                name.clone(),
                                    format!(
                                        "`{name}` nests structs deeper than {MAX_STRUCT_NESTING} levels"
                                    ),
                                )
                            }
                            None => unknown(
                                name.clone(),
                                format!("`{name}` is generic or contains itself"),
                            ),
                        };
                    }
                }
                let from_glam =
                    p.path.segments.first().is_some_and(|s| {
                        s.ident == "glam" || s.ident == "core" || s.ident == "std"
                    });
                match builtin(&name) {
                    Some(t) if single || from_glam => t,
                    _ => unknown(
                        written.clone(),
                        format!("`{written}` is not a primitive, a glam type, an array or a struct of this file"),
                    ),
                }
            }
            other => {
                let written = self.text_of(other);
                unknown(
                    written.clone(),
                    format!("`{written}` has no layout shadecheck knows"),
                )
            }
        }
    }

    fn resolve_struct(&mut self, name: &str) -> Option<HostStruct> {
        if let Some(m) = self.memo.get(name) {
            return m.clone();
        }
        // A struct holds copies of the structs inside it: a chain of thousands would copy
        // quadratically many fields. No host struct nests this deep.
        if self.stack.iter().any(|n| n == name) || self.stack.len() >= MAX_STRUCT_NESTING {
            return None;
        }
        let s = *self.structs.get(name)?;
        if !s.generics.params.is_empty() {
            self.memo.insert(name.into(), None);
            return None;
        }
        self.stack.push(name.into());
        let (repr, force_align, packed) = repr(&s.attrs);
        let mut fields = Vec::new();
        let mut offset = 0u32;
        let mut align = 1u32;
        for (i, f) in s.fields.iter().enumerate() {
            let ty = self.resolve(&f.ty);
            let a = match packed {
                Some(p) => ty.align.min(p),
                None => ty.align,
            }
            .max(1);
            offset = offset.div_ceil(a).saturating_mul(a);
            align = align.max(a);
            let (fname, span) = match &f.ident {
                Some(id) => (id.to_string(), self.span(id.span())),
                None => (i.to_string(), self.span(syn::spanned::Spanned::span(&f.ty))),
            };
            fields.push(HostField {
                name: fname,
                offset,
                ty: ty.clone(),
                span: Some(span),
            });
            offset = offset.saturating_add(ty.size);
        }
        if let Some(fa) = force_align {
            align = align.max(fa);
        }
        let depth = 1 + fields
            .iter()
            .map(|f| nesting(&f.ty, &self.depths))
            .max()
            .unwrap_or(0);
        self.depths.insert(name.into(), depth);
        if depth > MAX_STRUCT_NESTING {
            // Each link of a chain comes from the memo, but holds a copy of the whole chain.
            self.stack.pop();
            self.memo.insert(name.into(), None);
            return None;
        }
        let out = HostStruct {
            name: name.into(),
            size: offset.div_ceil(align).saturating_mul(align),
            align,
            repr,
            fields,
            span: Some(self.span(s.ident.span())),
        };
        self.stack.pop();
        self.memo.insert(name.into(), Some(out.clone()));
        Some(out)
    }
}

/// `#[repr(..)]`: whether the layout is defined, `align(N)`, `packed(N)`.
fn repr(attrs: &[syn::Attribute]) -> (Repr, Option<u32>, Option<u32>) {
    let mut c = false;
    let mut align = None;
    let mut packed = None;
    for attr in attrs.iter().filter(|a| a.path().is_ident("repr")) {
        let _ = attr.parse_nested_meta(|meta| {
            if meta.path.is_ident("C") || meta.path.is_ident("transparent") {
                c = true;
            } else if meta.path.is_ident("align") {
                let content;
                syn::parenthesized!(content in meta.input);
                let n: syn::LitInt = content.parse()?;
                align = Some(n.base10_parse()?);
            } else if meta.path.is_ident("packed") {
                packed = Some(1);
                if meta.input.peek(syn::token::Paren) {
                    let content;
                    syn::parenthesized!(content in meta.input);
                    let n: syn::LitInt = content.parse()?;
                    packed = Some(n.base10_parse()?);
                }
            }
            Ok(())
        });
    }
    (if c { Repr::C } else { Repr::Rust }, align, packed)
}

/// Rust files larger than this are refused unread (a host crate's file is a few tens of KiB).
pub const MAX_RUST_BYTES: u64 = 1 << 20;
/// Structs nested inside structs, at most.
pub const MAX_STRUCT_NESTING: usize = 64;

/// Why a Rust file was not added (see [`add_file`]).
#[derive(Debug, thiserror::Error)]
pub enum RustFileError {
    /// The I/O error's message is part of this one (a field named `source` would repeat it).
    #[error("cannot read {}: {error}", .path.display())]
    Read {
        path: std::path::PathBuf,
        error: std::io::Error,
    },
    #[error("{} is {size} bytes; Rust files over {MAX_RUST_BYTES} bytes are refused", .path.display())]
    TooLarge { path: std::path::PathBuf, size: u64 },
    /// Nested past the depth guard: a diagnostic in the added file.
    #[error("{}", .0.message)]
    TooDeep(Diagnostic),
}

/// Adds a Rust file to `db` for [`read`]: refused over [`MAX_RUST_BYTES`] before it is read,
/// and when nested deeper than syn can parse on the pipeline's stack (the depth guard).
pub fn add_file(db: &mut SourceDb, path: &std::path::Path) -> Result<FileId, RustFileError> {
    let read = |error| RustFileError::Read {
        path: path.to_path_buf(),
        error,
    };
    let size = std::fs::metadata(path).map_err(read)?.len();
    if size > MAX_RUST_BYTES {
        return Err(RustFileError::TooLarge {
            path: path.to_path_buf(),
            size,
        });
    }
    let text = std::fs::read_to_string(path).map_err(read)?;
    let id = db.add(path, text);
    crate::source::guard::check_rust(id, db.text(id)).map_err(RustFileError::TooDeep)?;
    Ok(id)
}

/// Reads every struct of a Rust file, in file order.
pub fn read(db: &SourceDb, file: FileId) -> Result<Vec<HostStruct>, Diagnostic> {
    let text = db.text(file);
    let mut line_starts = vec![0];
    line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
    let reader = |line_starts| Reader {
        file,
        text,
        line_starts,
        structs: HashMap::new(),
        aliases: HashMap::new(),
        consts: HashMap::new(),
        memo: HashMap::new(),
        depths: HashMap::new(),
        stack: Vec::new(),
    };
    let ast = match syn::parse_file(text) {
        Ok(f) => f,
        Err(e) => {
            let sp = reader(line_starts).span(e.span());
            return Err(Diagnostic::error(
                "rust-syntax",
                format!("cannot parse the Rust file: {e}"),
            )
            .with_span(sp, e.to_string()));
        }
    };
    let mut r = reader(line_starts);
    let mut order = Vec::new();
    collect(&ast.items, &mut r, &mut order);
    Ok(order
        .iter()
        .filter_map(|name| r.resolve_struct(name))
        .collect())
}
