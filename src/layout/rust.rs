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

/// The math crates whose types shadecheck lays out, besides glam (the default for a bare
/// `Vec3`). Each is `#[repr(C)]` over its scalars, aligned as the scalar is.
pub(crate) const MATH_CRATES: [&str; 6] = [
    "glam",
    "cgmath",
    "nalgebra",
    "nalgebra_glm",
    "mint",
    "ultraviolet",
];

/// A generic argument of a math type: a scalar type, or a const (nalgebra's `SVector<f32, 3>`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Generic {
    Scalar(Scalar),
    Const(u32),
}

/// A vector of `n` scalars or a `columns` x `rows` matrix of them, packed (align of the scalar).
fn packed(scalar: Scalar, shape: (u8, u8), name: &str) -> HostTy {
    let s = scalar.size();
    let (columns, rows) = shape;
    let kind = if columns == 1 {
        HostKind::Vector { scalar, len: rows }
    } else {
        HostKind::Matrix {
            scalar,
            columns,
            rows,
            column_stride: rows as u32 * s,
        }
    };
    HostTy {
        name: name.into(),
        size: columns as u32 * rows as u32 * s,
        align: s,
        kind,
    }
}

/// A type of one of [`MATH_CRATES`] by its crate, name and generic arguments (`cgmath`,
/// `Vector3`, `[f32]`), as that crate lays it out; `Err` says why a known name has no layout.
pub(crate) fn math_type(
    krate: &str,
    name: &str,
    args: &[Generic],
    written: &str,
) -> Option<Result<HostTy, String>> {
    use Generic as G;
    let scalar = || match args.first() {
        Some(G::Scalar(s)) => Ok(*s),
        _ => Err(format!("`{written}` needs its scalar type (`{name}<f32>`)")),
    };
    let digit = |prefix: &str| -> Option<u8> {
        name.strip_prefix(prefix)?
            .parse()
            .ok()
            .filter(|n| (1..=6).contains(n))
    };
    let shape: Option<(u8, u8)> = match krate {
        "glam" => return builtin(name).map(Ok),
        "cgmath" => digit("Vector")
            .or_else(|| digit("Point"))
            .map(|n| (1, n))
            .or_else(|| digit("Matrix").map(|n| (n, n)))
            .or_else(|| (name == "Quaternion").then_some((1, 4))),
        "nalgebra" => {
            let dims = |r: &str, c: &str| Some((c.parse().ok()?, r.parse().ok()?));
            match name {
                "SVector" => match args.get(1) {
                    Some(G::Const(n)) if *n <= 16 => Some((1, *n as u8)),
                    _ => None,
                },
                "SMatrix" => match (args.get(1), args.get(2)) {
                    (Some(G::Const(r)), Some(G::Const(c))) if *r <= 16 && *c <= 16 => {
                        Some((*c as u8, *r as u8))
                    }
                    _ => None,
                },
                "Quaternion" | "UnitQuaternion" => Some((1, 4)),
                _ => digit("Vector")
                    .or_else(|| digit("Point"))
                    .map(|n| (1, n))
                    .or_else(|| digit("Matrix").map(|n| (n, n)))
                    .or_else(|| {
                        let (r, c) = name.strip_prefix("Matrix")?.split_once('x')?;
                        dims(r, c)
                    }),
            }
        }
        "mint" => {
            if let Some(n) = name.strip_prefix("RowMatrix") {
                return Some(Err(format!(
                    "`{written}` is stored row by row, but the shader reads columns: use `mint::ColumnMatrix{n}` (or transpose it when uploading)"
                )));
            }
            digit("Vector")
                .or_else(|| digit("Point"))
                .map(|n| (1, n))
                .or_else(|| digit("ColumnMatrix").map(|n| (n, n)))
                .or_else(|| (name == "Quaternion").then_some((1, 4)))
        }
        // nalgebra-glm's aliases of nalgebra's packed types (`glm::Vec3` is 12 bytes, aligned
        // to 4, unlike glam's `Vec4`).
        "nalgebra_glm" if name.starts_with("TVec") || name.starts_with("TMat") => {
            let n: u8 = name[4..].parse().ok().filter(|n| (1..=4).contains(n))?;
            let shape = if name.starts_with("TVec") {
                (1, n)
            } else {
                (n, n)
            };
            return Some(scalar().map(|s| packed(s, shape, written)));
        }
        "ultraviolet" | "nalgebra_glm" => {
            let (scalar, rest) = match name.as_bytes().first() {
                Some(b'D') => (Scalar::F64, &name[1..]),
                Some(b'I') => (Scalar::I32, &name[1..]),
                Some(b'U') => (Scalar::U32, &name[1..]),
                _ => (Scalar::F32, name),
            };
            let n = |p: &str| -> Option<u8> {
                rest.strip_prefix(p)?
                    .parse()
                    .ok()
                    .filter(|n| (2..=4).contains(n))
            };
            let shape = n("Vec")
                .map(|k| (1, k))
                .or_else(|| n("Mat").map(|k| (k, k)))?;
            return Some(Ok(packed(scalar, shape, written)));
        }
        _ => None,
    };
    let shape = shape?;
    Some(scalar().map(|s| packed(s, shape, written)))
}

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
    let dm = |n: u8| K::Matrix {
        scalar: F64,
        columns: n,
        rows: n,
        column_stride: 8 * n as u32,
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
        "Quat" => (16, 16, v(F32, 4)),
        "DQuat" => (32, 8, v(F64, 4)),
        // A `Mat3A` and a `Vec3A` translation: four 16-byte columns of three rows (`mat4x3`).
        "Affine3A" => (
            64,
            16,
            K::Matrix {
                scalar: F32,
                columns: 4,
                rows: 3,
                column_stride: 16,
            },
        ),
        "DVec2" => (16, 8, v(F64, 2)),
        "DVec3" => (24, 8, v(F64, 3)),
        "DVec4" => (32, 8, v(F64, 4)),
        "DMat2" => (32, 8, dm(2)),
        "DMat3" => (72, 8, dm(3)),
        "DMat4" => (128, 8, dm(4)),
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

/// One file of the host crate, as the reader sees it.
struct FileCtx<'a> {
    file: FileId,
    text: &'a str,
    line_starts: Vec<usize>,
    /// `use` items: the local name and the path it stands for (`Vec3` -> `cgmath::Vector3`).
    uses: HashMap<String, Vec<String>>,
    /// `use prefix::*` prefixes.
    globs: Vec<Vec<String>>,
}

struct Reader<'a> {
    files: Vec<FileCtx<'a>>,
    /// The file whose syntax is being resolved (spans and `use`s are that file's).
    cur: usize,
    structs: HashMap<String, (usize, &'a syn::ItemStruct)>,
    aliases: HashMap<String, (usize, &'a syn::Type)>,
    consts: HashMap<String, &'a syn::Expr>,
    memo: HashMap<String, Option<HostStruct>>,
    /// How deep each resolved struct nests structs (1: none inside), so a chain of structs is
    /// refused at the limit even when each link comes from the memo.
    depths: HashMap<String, usize>,
    /// Structs and aliases being resolved, to stop on cycles.
    stack: Vec<String>,
}

impl<'a> FileCtx<'a> {
    fn new(file: FileId, text: &'a str) -> Self {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        FileCtx {
            file,
            text,
            line_starts,
            uses: HashMap::new(),
            globs: Vec::new(),
        }
    }
}

impl<'a> Reader<'a> {
    fn new(files: Vec<FileCtx<'a>>) -> Self {
        Reader {
            files,
            cur: 0,
            structs: HashMap::new(),
            aliases: HashMap::new(),
            consts: HashMap::new(),
            memo: HashMap::new(),
            depths: HashMap::new(),
            stack: Vec::new(),
        }
    }
}

/// How deep a field type nests structs, from the depths of the structs already resolved.
fn nesting(ty: &HostTy, depths: &HashMap<String, usize>) -> usize {
    match &ty.kind {
        HostKind::Struct(s) => depths.get(&s.name).copied().unwrap_or(1),
        HostKind::Array { elem, .. } => nesting(elem, depths),
        _ => 0,
    }
}

/// Records a `use` tree's names in `ctx`.
fn uses(tree: &syn::UseTree, prefix: &mut Vec<String>, ctx: &mut FileCtx<'_>) {
    match tree {
        syn::UseTree::Path(p) => {
            prefix.push(p.ident.to_string());
            uses(&p.tree, prefix, ctx);
            prefix.pop();
        }
        syn::UseTree::Name(n) if n.ident == "self" => {
            if let Some(last) = prefix.last() {
                ctx.uses.insert(last.clone(), prefix.clone());
            }
        }
        syn::UseTree::Name(n) => {
            let mut full = prefix.clone();
            full.push(n.ident.to_string());
            ctx.uses.insert(n.ident.to_string(), full);
        }
        syn::UseTree::Rename(r) => {
            let mut full = prefix.clone();
            if r.ident != "self" {
                full.push(r.ident.to_string());
            }
            ctx.uses.insert(r.rename.to_string(), full);
        }
        syn::UseTree::Glob(_) => ctx.globs.push(prefix.clone()),
        syn::UseTree::Group(g) => {
            for t in &g.items {
                uses(t, prefix, ctx);
            }
        }
    }
}

fn collect<'a>(items: &'a [syn::Item], r: &mut Reader<'a>, file: usize, order: &mut Vec<String>) {
    for item in items {
        match item {
            syn::Item::Struct(s) => {
                let name = s.ident.to_string();
                if let std::collections::hash_map::Entry::Vacant(e) = r.structs.entry(name) {
                    order.push(e.key().clone());
                    e.insert((file, s));
                }
            }
            syn::Item::Type(t) => {
                r.aliases
                    .entry(t.ident.to_string())
                    .or_insert((file, &t.ty));
            }
            syn::Item::Const(c) => {
                r.consts.entry(c.ident.to_string()).or_insert(&c.expr);
            }
            syn::Item::Use(u) => uses(&u.tree, &mut Vec::new(), &mut r.files[file]),
            syn::Item::Mod(m) => {
                if let Some((_, items)) = &m.content {
                    collect(items, r, file, order);
                }
            }
            _ => {}
        }
    }
}

/// A path's first segment that names no crate shadecheck knows: the host crate's own item.
fn local_root(first: &str) -> bool {
    !MATH_CRATES.contains(&first) && !matches!(first, "core" | "std" | "alloc")
}

/// How a derive lays a struct out, when it is not `#[repr(C)]`'s layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rules {
    /// encase's `ShaderType`: WGSL's rules.
    Wgsl,
    /// crevice's `AsStd140`.
    Std140,
    /// crevice's `AsStd430`.
    Std430,
}

/// The derive macros a struct names (last path segment).
fn derives(attrs: &[syn::Attribute]) -> Vec<String> {
    let mut out = Vec::new();
    for attr in attrs.iter().filter(|a| a.path().is_ident("derive")) {
        let _ = attr.parse_nested_meta(|meta| {
            if let Some(last) = meta.path.segments.last() {
                out.push(last.ident.to_string());
            }
            Ok(())
        });
    }
    out
}

fn round(n: u32, to: u32) -> u32 {
    n.div_ceil(to.max(1)).saturating_mul(to.max(1))
}

/// A type laid out by a derive's rules instead of `#[repr(C)]` (see [`Rules`]): vectors of 3
/// and 4 align to 4 scalars and of 2 to 2, matrices are arrays of column vectors, and std140
/// rounds array strides and struct alignments up to 16.
fn rule_layout(t: &HostTy, rules: Rules) -> HostTy {
    let r16 = |a: u32| if rules == Rules::Std140 { a.max(16) } else { a };
    let vec_align = |scalar: Scalar, len: u8| scalar.size() * if len == 2 { 2 } else { 4 };
    let mut out = t.clone();
    match &t.kind {
        HostKind::Vector { scalar, len } => {
            out.size = *len as u32 * scalar.size();
            out.align = vec_align(*scalar, *len);
        }
        HostKind::Matrix {
            scalar,
            columns,
            rows,
            ..
        } => {
            let align = r16(vec_align(*scalar, *rows));
            let stride = round(*rows as u32 * scalar.size(), align);
            out.kind = HostKind::Matrix {
                scalar: *scalar,
                columns: *columns,
                rows: *rows,
                column_stride: stride,
            };
            out.size = *columns as u32 * stride;
            out.align = align;
        }
        HostKind::Array { elem, len } => {
            let mut e = rule_layout(elem, rules);
            let align = r16(e.align);
            e.size = round(e.size, align);
            out.size = e.size.saturating_mul(*len);
            out.align = align;
            out.kind = HostKind::Array {
                elem: Box::new(e),
                len: *len,
            };
        }
        HostKind::Struct(s) => {
            let s = rule_struct(s, rules, &[]);
            out.size = s.size;
            out.align = s.align;
            out.kind = HostKind::Struct(Box::new(s));
        }
        HostKind::Scalar(_) | HostKind::Unknown(_) => {}
    }
    out
}

/// A struct's fields laid out again by `rules`; `attrs` are encase's per-field `#[align(N)]`
/// and `#[size(N)]`, by field index.
fn rule_struct(s: &HostStruct, rules: Rules, attrs: &[(Option<u32>, Option<u32>)]) -> HostStruct {
    let mut out = s.clone();
    let mut offset = 0u32;
    let mut align = 1u32;
    for (i, f) in out.fields.iter_mut().enumerate() {
        let (fa, fs) = attrs.get(i).copied().unwrap_or((None, None));
        f.ty = rule_layout(&f.ty, rules);
        let a = f.ty.align.max(fa.unwrap_or(1));
        offset = round(offset, a);
        f.offset = offset;
        align = align.max(a);
        offset = offset.saturating_add(fs.unwrap_or(f.ty.size));
    }
    if rules == Rules::Std140 {
        align = align.max(16);
    }
    out.align = align;
    out.size = round(offset, align);
    out
}

/// `#[size(runtime)]` (encase).
fn runtime_sized(f: &syn::Field) -> bool {
    f.attrs.iter().any(|a| {
        a.path().is_ident("size") && a.parse_args::<syn::Ident>().is_ok_and(|i| i == "runtime")
    })
}

/// encase's field attributes `#[align(N)]` and `#[size(N)]`.
fn field_attrs(f: &syn::Field) -> (Option<u32>, Option<u32>) {
    let num = |name: &str| {
        f.attrs
            .iter()
            .find(|a| a.path().is_ident(name))
            .and_then(|a| a.parse_args::<syn::LitInt>().ok())
            .and_then(|n| n.base10_parse().ok())
    };
    (num("align"), num("size"))
}

impl Reader<'_> {
    fn ctx(&self) -> &FileCtx<'_> {
        &self.files[self.cur]
    }

    /// proc-macro2 gives 1-based lines and 0-based columns in characters.
    fn offset(&self, lc: proc_macro2::LineColumn) -> usize {
        let ctx = self.ctx();
        let Some(&start) = ctx.line_starts.get(lc.line.saturating_sub(1)) else {
            return ctx.text.len();
        };
        let line = &ctx.text[start..];
        start
            + line
                .char_indices()
                .nth(lc.column)
                .map_or(line.len(), |(i, _)| i)
    }

    fn span(&self, s: proc_macro2::Span) -> Span {
        let start = self.offset(s.start());
        let end = self.offset(s.end()).max(start);
        Span::new(self.ctx().file, start..end)
    }

    /// The text a syntax node covers, for naming types as written.
    fn text_of(&self, node: &impl syn::spanned::Spanned) -> String {
        let sp = self.span(node.span());
        let t = self.ctx().text.get(sp.range).unwrap_or("?");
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
            syn::Expr::Block(b) if b.block.stmts.len() == 1 => match &b.block.stmts[0] {
                syn::Stmt::Expr(e, None) => self.eval(e, depth + 1),
                _ => None,
            },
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

    /// A path's segments through the current file's `use`s (`na::Matrix4` -> `nalgebra::Matrix4`).
    fn full_path(&self, segs: &[String]) -> Vec<String> {
        let Some(first) = segs.first() else {
            return Vec::new();
        };
        match self.ctx().uses.get(first) {
            Some(full) => full.iter().chain(&segs[1..]).cloned().collect(),
            None => segs.to_vec(),
        }
    }

    /// A math type's generic arguments: scalars and integer consts.
    fn generics(&mut self, args: &syn::PathArguments) -> Result<Vec<Generic>, String> {
        let syn::PathArguments::AngleBracketed(a) = args else {
            return Ok(Vec::new());
        };
        let mut out = Vec::new();
        for arg in &a.args {
            match arg {
                syn::GenericArgument::Type(t) => {
                    let r = self.resolve(t);
                    match r.kind {
                        HostKind::Scalar(s) => out.push(Generic::Scalar(s)),
                        // nalgebra's `Const<3>` or a bare `3` parsed as a type path: a count.
                        _ => match self.eval_type_const(t) {
                            Some(n) => out.push(Generic::Const(n)),
                            None => return Err(format!("`{}` is not a scalar type", r.name)),
                        },
                    }
                }
                syn::GenericArgument::Const(e) => {
                    let n = self
                        .eval(e, 0)
                        .and_then(|n| u32::try_from(n).ok())
                        .ok_or_else(|| format!("`{}` is not an integer", self.text_of(e)))?;
                    out.push(Generic::Const(n));
                }
                other => return Err(format!("`{}` is not a scalar type", self.text_of(other))),
            }
        }
        Ok(out)
    }

    /// A const named by a type-position path (`N` in `SVector<f32, N>`).
    fn eval_type_const(&mut self, t: &syn::Type) -> Option<u32> {
        let syn::Type::Path(p) = t else { return None };
        let name = p.path.segments.last()?.ident.to_string();
        let e = *self.consts.get(&name)?;
        self.eval(e, 0).and_then(|n| u32::try_from(n).ok())
    }

    fn resolve(&mut self, ty: &syn::Type) -> HostTy {
        match ty {
            syn::Type::Paren(p) => self.resolve(&p.elem),
            syn::Type::Group(g) => self.resolve(&g.elem),
            syn::Type::Tuple(t) if t.elems.is_empty() => HostTy {
                name: "()".into(),
                size: 0,
                align: 1,
                kind: HostKind::Array {
                    elem: Box::new(
                        builtin("u8").unwrap_or_else(|| unknown("u8".into(), String::new())),
                    ),
                    len: 0,
                },
            },
            syn::Type::Array(a) => {
                let elem = self.resolve(&a.elem);
                let Some(len) = self.eval(&a.len, 0).and_then(|n| u32::try_from(n).ok()) else {
                    return unknown(
                        self.text_of(ty),
                        format!(
                            "the array length `{}` is not an integer or a `const` of the read files",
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
            syn::Type::Path(p) if p.qself.is_none() => self.resolve_path(ty, &p.path),
            other => {
                let written = self.text_of(other);
                unknown(
                    written.clone(),
                    format!("`{written}` has no layout shadecheck knows"),
                )
            }
        }
    }

    fn resolve_path(&mut self, ty: &syn::Type, path: &syn::Path) -> HostTy {
        let written = self.text_of(ty);
        let Some(last) = path.segments.last() else {
            return unknown(written, "an empty path".into());
        };
        let name = last.ident.to_string();
        let segs: Vec<String> = path.segments.iter().map(|s| s.ident.to_string()).collect();
        let full = self.full_path(&segs);
        let local = full.len() == 1 || full.first().is_some_and(|f| local_root(f));
        let plain = matches!(last.arguments, syn::PathArguments::None);
        if local && !self.stack.contains(&name) {
            if let (true, Some(&(file, alias))) = (plain, self.aliases.get(&name)) {
                self.stack.push(name.clone());
                let saved = std::mem::replace(&mut self.cur, file);
                let mut t = self.resolve(alias);
                self.cur = saved;
                self.stack.pop();
                t.name = name;
                return t;
            }
            if self.structs.contains_key(&name) {
                if !plain {
                    return unknown(
                        written.clone(),
                        format!("`{written}` is generic; shadecheck lays out concrete types only"),
                    );
                }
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
        let args = match self.generics(&last.arguments) {
            Ok(a) => a,
            Err(why) => return unknown(written.clone(), format!("`{written}`: {why}")),
        };
        // The crate: a math crate's path, or for a bare name the crate a glob `use` brings
        // it from, else glam (the course's crate).
        let mut krates: Vec<&str> = Vec::new();
        match full.first().map(String::as_str) {
            Some(k) if full.len() > 1 && MATH_CRATES.contains(&k) => krates.push(k),
            _ if full.len() == 1 => {
                for g in &self.ctx().globs {
                    if let Some(k) = g
                        .first()
                        .and_then(|k| MATH_CRATES.iter().find(|m| **m == k))
                    {
                        krates.push(k);
                    }
                }
                krates.push("glam");
            }
            _ => {}
        }
        for k in krates {
            if let Some(t) = math_type(k, &name, &args, &written) {
                return match t {
                    Ok(mut t) => {
                        t.name = written;
                        t
                    }
                    Err(why) => unknown(written, why),
                };
            }
        }
        let std_root = full
            .first()
            .is_some_and(|f| matches!(f.as_str(), "core" | "std"));
        if !plain {
            return unknown(
                written.clone(),
                format!(
                    "`{written}` is generic; shadecheck lays out concrete types and the math types of {}",
                    MATH_CRATES.join("/")
                ),
            );
        }
        match builtin(&name) {
            Some(t) if full.len() == 1 || std_root => t,
            _ => unknown(
                written.clone(),
                format!(
                    "`{written}` is not a primitive, a type of {}, an array or a struct of the read files",
                    MATH_CRATES.join("/")
                ),
            ),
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
        let &(file, s) = self.structs.get(name)?;
        if !s.generics.params.is_empty() {
            self.memo.insert(name.into(), None);
            return None;
        }
        self.stack.push(name.into());
        let saved = std::mem::replace(&mut self.cur, file);
        let (mut repr, force_align, packed) = repr(&s.attrs);
        let derived = derives(&s.attrs);
        let rules = derived.iter().find_map(|d| match d.as_str() {
            "ShaderType" => Some(Rules::Wgsl),
            "AsStd140" => Some(Rules::Std140),
            "AsStd430" => Some(Rules::Std430),
            _ => None,
        });
        let mut fields = Vec::new();
        let mut attrs = Vec::new();
        let mut offset = 0u32;
        let mut align = 1u32;
        for (i, f) in s.fields.iter().enumerate() {
            // encase's runtime-sized tail (`#[size(runtime)] lights: Vec<Light>`) is the
            // shader's runtime array: the struct is the part before it.
            if rules.is_some() && runtime_sized(f) {
                continue;
            }
            let ty = self.resolve(&f.ty);
            attrs.push(field_attrs(f));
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
            self.cur = saved;
            self.memo.insert(name.into(), None);
            return None;
        }
        if let Some(r) = rules {
            repr = Repr::Derived(match r {
                Rules::Wgsl => "ShaderType",
                Rules::Std140 => "AsStd140",
                Rules::Std430 => "AsStd430",
            });
        }
        let mut out = HostStruct {
            name: name.into(),
            size: offset.div_ceil(align).saturating_mul(align),
            align,
            repr,
            fields,
            span: Some(self.span(s.ident.span())),
            derives: derived,
        };
        if let Some(r) = rules {
            out = rule_struct(&out, r, &attrs);
        }
        self.stack.pop();
        self.cur = saved;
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
pub(crate) const MAX_RUST_BYTES: u64 = 1 << 20;
/// Structs nested inside structs, at most.
pub(crate) const MAX_STRUCT_NESTING: usize = 64;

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
pub(crate) fn add_file(db: &mut SourceDb, path: &std::path::Path) -> Result<FileId, RustFileError> {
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
    read_all(db, &[file])
}

/// Reads every struct of several Rust files of one crate, in file order: types, aliases and
/// consts resolve across the files, `use`s within each file.
pub(crate) fn read_all(db: &SourceDb, files: &[FileId]) -> Result<Vec<HostStruct>, Diagnostic> {
    read_crate(db, files, &[])
}

/// [`read_all`] of `files`, with the types, aliases and consts of `used` (files the crate's
/// `use` items lead to, [`add_used`]) resolvable too; only `files`' structs are returned (the
/// ones a block may pair with).
pub fn read_crate(
    db: &SourceDb,
    files: &[FileId],
    used: &[FileId],
) -> Result<Vec<HostStruct>, Diagnostic> {
    let mut asts = Vec::new();
    let mut ctxs = Vec::new();
    for &file in files.iter().chain(used) {
        let text = db.text(file);
        let ctx = FileCtx::new(file, text);
        match syn::parse_file(text) {
            Ok(f) => asts.push(f),
            Err(e) => {
                let sp = Reader::new(vec![ctx]).span(e.span());
                return Err(Diagnostic::error(
                    "rust-syntax",
                    format!("cannot parse the Rust file: {e}"),
                )
                .with_span(sp, e.to_string()));
            }
        }
        ctxs.push(ctx);
    }
    let mut r = Reader::new(ctxs);
    let mut order = Vec::new();
    for (i, ast) in asts.iter().enumerate() {
        collect(&ast.items, &mut r, i, &mut order);
    }
    let primary: Vec<String> = order
        .into_iter()
        .filter(|name| r.structs.get(name).is_some_and(|(f, _)| *f < files.len()))
        .collect();
    Ok(primary
        .iter()
        .filter_map(|name| r.resolve_struct(name))
        .collect())
}

/// The files of the crate that `use crate::a::b::..` items of `files` lead to (`src/a.rs`,
/// `src/a/mod.rs`, `src/a/b.rs`, ...), found from the nearest folder above with a `Cargo.toml`,
/// added to `db` for [`read_crate`]: so a struct's newtypes, aliases and consts defined elsewhere
/// in the crate resolve when only the struct's file is named. At most [`MAX_RUST_FILES`] in all;
/// files that cannot be read are skipped (their types then stay unknown).
pub fn add_used(db: &mut SourceDb, files: &[FileId]) -> Vec<FileId> {
    let mut seen: std::collections::HashSet<std::path::PathBuf> = files
        .iter()
        .map(|&f| {
            let p = db.path(f).to_path_buf();
            p.canonicalize().unwrap_or(p)
        })
        .collect();
    let mut wanted = Vec::new();
    for &f in files {
        let Ok(ast) = syn::parse_file(db.text(f)) else {
            continue;
        };
        let Some(src) = db
            .path(f)
            .ancestors()
            .skip(1)
            .find(|d| d.join("Cargo.toml").is_file())
            .map(|d| d.join("src"))
        else {
            continue;
        };
        let mut ctx = FileCtx::new(f, db.text(f));
        for item in &ast.items {
            if let syn::Item::Use(u) = item {
                uses(&u.tree, &mut Vec::new(), &mut ctx);
            }
        }
        let paths = ctx.uses.into_values().chain(ctx.globs);
        for path in paths.filter(|p| p.first().is_some_and(|s| s == "crate")) {
            let mut dir = src.clone();
            for seg in &path[1..] {
                wanted.push(dir.join(format!("{seg}.rs")));
                wanted.push(dir.join(seg).join("mod.rs"));
                dir = dir.join(seg);
            }
        }
    }
    let mut out = Vec::new();
    for p in wanted {
        if files.len() + out.len() >= MAX_RUST_FILES {
            break;
        }
        let canon = p.canonicalize().unwrap_or_else(|_| p.clone());
        if !p.is_file() || !seen.insert(canon) {
            continue;
        }
        if let Ok(id) = add_file(db, &p) {
            out.push(id);
        }
    }
    out
}

/// Files of the crate at most, for [`add_crate`].
pub(crate) const MAX_RUST_FILES: usize = 64;

/// Adds a Rust file and the files of the `mod name;` items it declares (and theirs), found as
/// rustc finds them (`name.rs` or `name/mod.rs` beside a crate root or `mod.rs`, else in the
/// folder named after the file), for [`read_all`]. Module files must lie inside the first
/// file's folder (a link out of it is not followed); missing ones are skipped (their types
/// are then reported unknown where a paired struct uses them).
pub fn add_crate(db: &mut SourceDb, path: &std::path::Path) -> Result<Vec<FileId>, RustFileError> {
    let root_dir = path
        .parent()
        .map(|p| p.canonicalize().unwrap_or_else(|_| p.to_path_buf()))
        .unwrap_or_default();
    let mut out = Vec::new();
    let mut queue = vec![path.to_path_buf()];
    let mut seen = std::collections::HashSet::new();
    while let Some(p) = queue.pop() {
        if out.len() >= MAX_RUST_FILES {
            break;
        }
        let canon = p.canonicalize().unwrap_or_else(|_| p.clone());
        if !seen.insert(canon.clone()) {
            continue;
        }
        if !out.is_empty() && !canon.starts_with(&root_dir) {
            continue;
        }
        let id = add_file(db, &p)?;
        out.push(id);
        let Ok(ast) = syn::parse_file(db.text(id)) else {
            continue; // read_all reports it
        };
        let dir = p.parent().unwrap_or(std::path::Path::new("."));
        let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let owns_dir = out.len() == 1 || matches!(stem, "mod" | "lib" | "main");
        let mut mods = Vec::new();
        mod_decls(&ast.items, &mut Vec::new(), &mut mods);
        for m in mods.into_iter().rev() {
            let base = if owns_dir {
                dir.to_path_buf()
            } else {
                dir.join(stem)
            };
            let (inner, name) = m.split_at(m.len() - 1);
            let mut d = base;
            for seg in inner {
                d = d.join(seg);
            }
            let cands = [
                d.join(format!("{}.rs", name[0])),
                d.join(&name[0]).join("mod.rs"),
                dir.join(stem).join(format!("{}.rs", name[0])),
            ];
            if let Some(c) = cands.into_iter().find(|c| c.is_file()) {
                queue.push(c);
            }
        }
    }
    Ok(out)
}

/// `mod name;` items (out-of-line modules), with the inline modules around them.
fn mod_decls(items: &[syn::Item], prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    for item in items {
        if let syn::Item::Mod(m) = item {
            prefix.push(m.ident.to_string());
            match &m.content {
                None => out.push(prefix.clone()),
                Some((_, items)) => mod_decls(items, prefix, out),
            }
            prefix.pop();
        }
    }
}

/// Where the files invoke a macro that generates the host structs from the shader itself
/// (`vulkano_shaders::shader! { .. }`): those structs match the shader by construction and are
/// not in the source to compare.
pub fn generated_types(db: &SourceDb, files: &[FileId]) -> Vec<Span> {
    fn walk(items: &[syn::Item], out: &mut Vec<proc_macro2::Span>) {
        for item in items {
            match item {
                syn::Item::Macro(m)
                    if m.mac
                        .path
                        .segments
                        .last()
                        .is_some_and(|s| s.ident == "shader") =>
                {
                    out.push(syn::spanned::Spanned::span(&m.mac.path));
                }
                syn::Item::Mod(m) => {
                    if let Some((_, items)) = &m.content {
                        walk(items, out);
                    }
                }
                _ => {}
            }
        }
    }
    let mut out = Vec::new();
    for &file in files {
        let text = db.text(file);
        let Ok(ast) = syn::parse_file(text) else {
            continue;
        };
        let mut spans = Vec::new();
        walk(&ast.items, &mut spans);
        let r = Reader::new(vec![FileCtx::new(file, text)]);
        out.extend(spans.into_iter().map(|s| r.span(s)));
    }
    out
}
