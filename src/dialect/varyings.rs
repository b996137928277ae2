//! Locations of the `in`/`out` variables and interface blocks of GL files.
//!
//! In: the GL units of a program (vertex first). Out: edits that write `layout(location = N)` on
//! each input and output without one (a legacy storage word as `in`/`out`, an interface block
//! with an instance name as a struct and a variable of it), and a [`VaryingDecl`] for every
//! variable and block member with the location it ended up with. Rules, as a GL linker links:
//! explicit locations stay; the others are handed out in declaration order past the taken ones,
//! counted per type (a column per matrix, arrays, structs); a fragment input takes the location
//! of the vertex output of the same name (a block of the same block name), an unmatched one the
//! next location after every vertex output, so the link check can name it.

use std::collections::HashMap;
use std::ops::Range;

use super::legacy::head_pieces;
use super::scan::{self, Decl};
use super::span_map::{Edit, Piece};
use super::{consts, layout_value, Rewrite, Storage, Unit, VaryingDecl};
use crate::diagnostics::{FileId, Span};
use crate::source::Stage;

/// How many locations a varying of this type takes (GL 4.5 spec, 4.4.1).
fn location_count(ty_name: &str, arrays: &str, consts: &consts::Constants) -> u32 {
    let cols = ["mat", "dmat"]
        .iter()
        .find_map(|p| ty_name.strip_prefix(p))
        .and_then(|n| n.chars().next())
        .and_then(|c| c.to_digit(10))
        .unwrap_or(1);
    let mut n = cols;
    for part in arrays.split('[').skip(1) {
        let size = part.trim_end_matches(']').trim();
        let len = size
            .parse()
            .ok()
            .or_else(|| consts.eval_text(size).and_then(|v| u32::try_from(v).ok()))
            .unwrap_or(1);
        n = n.saturating_mul(len.max(1));
    }
    n
}

fn location_value(text: &str, stmt: &Range<usize>) -> Option<u32> {
    layout_value(text, stmt, "location")
}

/// Locations handed out in declaration order, skipping those written explicitly.
struct Allocator {
    used: Vec<Range<u32>>,
    next: u32,
}

impl Allocator {
    fn new(explicit: Vec<Range<u32>>) -> Self {
        Allocator {
            used: explicit,
            next: 0,
        }
    }
    fn take(&mut self, count: u32) -> u32 {
        loop {
            let r = self.next..self.next + count;
            if let Some(u) = self
                .used
                .iter()
                .find(|u| u.start < r.end && r.start < u.end)
            {
                self.next = u.end;
                continue;
            }
            self.used.push(r.clone());
            self.next = r.end;
            return r.start;
        }
    }
}

/// Struct definitions of a unit by name, for counting the locations a struct-typed varying takes.
fn struct_members(scan: &scan::Scan) -> HashMap<&str, &[scan::Member]> {
    scan.decls
        .iter()
        .filter_map(|d| match d {
            Decl::Struct { name, members, .. } => Some((name.as_str(), members.as_slice())),
            _ => None,
        })
        .collect()
}

/// What sizing a unit's varyings needs: its struct types and its integer constants (array sizes
/// such as `[NR_LIGHTS]`).
struct Shapes<'s> {
    structs: HashMap<&'s str, &'s [scan::Member]>,
    consts: consts::Constants,
}

/// Locations a varying of type `ty_name` with array suffix `arrays` takes, structs included.
fn type_locations(ty_name: &str, arrays: &str, shapes: &Shapes, depth: u32) -> u32 {
    match shapes.structs.get(ty_name) {
        Some(members) if depth < 8 => {
            let one = members_locations(members, shapes, depth + 1).max(1);
            one.saturating_mul(location_count("", arrays, &shapes.consts))
        }
        _ => location_count(ty_name, arrays, &shapes.consts),
    }
}

fn members_locations(members: &[scan::Member], shapes: &Shapes, depth: u32) -> u32 {
    members
        .iter()
        .map(|m| type_locations(&m.ty_name, &m.array, shapes, depth))
        .fold(0u32, u32::saturating_add)
}

/// The locations a unit's inputs and outputs are handed out from: one [`Allocator`] per
/// storage, each skipping the locations written explicitly.
struct Allocators {
    inputs: Allocator,
    outputs: Allocator,
}

impl Allocators {
    /// The allocators of a unit, with the explicit locations of its variables and blocks taken.
    fn of(u: &Unit, shapes: &Shapes) -> Self {
        Allocators {
            inputs: Allocator::new(explicit_locations(u, shapes, Storage::In)),
            outputs: Allocator::new(explicit_locations(u, shapes, Storage::Out)),
        }
    }

    fn take(&mut self, storage: Storage, count: u32) -> u32 {
        match storage {
            Storage::In => self.inputs.take(count),
            _ => self.outputs.take(count),
        }
    }
}

/// The locations the unit's variables and blocks of storage `s` take explicitly
/// (`layout(location = N)`), each with the count its type takes.
fn explicit_locations(u: &Unit, shapes: &Shapes, s: Storage) -> Vec<Range<u32>> {
    u.scan
        .decls
        .iter()
        .filter_map(|d| match d {
            Decl::Var {
                storage,
                stmt,
                ty,
                ty_name,
                declarators,
                ..
            } if *storage == s => location_value(u.text, stmt).map(|l| {
                let arrays = format!(
                    "{}{}",
                    type_array(u.text, ty, ty_name),
                    declarators[0].array
                );
                l..l + type_locations(ty_name, &arrays, shapes, 0)
            }),
            Decl::Block {
                storage,
                stmt,
                name,
                name_range,
                members,
                instance_array,
                ..
            } if *storage == s && name != "gl_PerVertex" => {
                location_value(u.text, &(stmt.start..name_range.start)).map(|l| {
                    let n = members_locations(members, shapes, 0).saturating_mul(location_count(
                        "",
                        instance_array,
                        &shapes.consts,
                    ));
                    l..l + n
                })
            }
            _ => None,
        })
        .collect()
}

/// What the vertex stage's outputs leave for the fragment stage to link by name.
#[derive(Default)]
struct VertexOutputs {
    /// Locations of vertex outputs by name.
    vars: HashMap<String, u32>,
    /// Locations of vertex output blocks (`out VS_OUT { ... } vs_out;`) by block name, as GL
    /// links them.
    blocks: HashMap<String, u32>,
    /// One past the last location a vertex output takes.
    end: u32,
}

/// Writes the locations of the program's GL inputs and outputs and records them as
/// [`VaryingDecl`]s (see the module doc).
pub(super) fn rewrite_varyings(units: &mut [Unit], gl: &[usize], rw: &mut Rewrite) {
    // Locations of vertex outputs by name, so fragment inputs can follow them; interface blocks
    // (`out VS_OUT { ... } vs_out;`) link by block name, as GL links them.
    let mut vs = VertexOutputs::default();
    for &i in gl {
        let u = &mut units[i];
        let shapes = Shapes {
            structs: struct_members(&u.scan),
            consts: consts::Constants::from_tokens(u.text, &u.toks),
        };
        let mut alloc = Allocators::of(u, &shapes);
        // Fragment inputs must not take a location a vertex output already has unless they match it.
        if u.stage == Stage::Fragment {
            alloc.inputs.next = vs.end;
        }
        let mut edits = Vec::new();
        for d in &u.scan.decls {
            match d {
                Decl::Block {
                    storage: Storage::In | Storage::Out,
                    name,
                    ..
                } => {
                    if name == "gl_PerVertex" {
                        continue;
                    }
                    edits.extend(block_locations(u, d, &shapes, &mut alloc, &mut vs, rw));
                }
                Decl::Var {
                    storage: Storage::In | Storage::Out,
                    stmt,
                    ..
                } => match location_value(u.text, stmt) {
                    Some(l) => {
                        edits.extend(explicit_var_locations(u, d, l, &shapes, &mut vs, rw));
                    }
                    None => edits.extend(var_locations(u, d, &shapes, &mut alloc, &mut vs, rw)),
                },
                _ => {}
            }
        }
        u.edits.extend(edits);
    }
}

/// An interface block's location: written, the vertex output block's of the same name for a
/// fragment input, or the next free; its edit ([`interface_block_edit`]) and a [`VaryingDecl`]
/// per member at consecutive locations.
fn block_locations(
    u: &Unit,
    d: &Decl,
    shapes: &Shapes,
    alloc: &mut Allocators,
    vs: &mut VertexOutputs,
    rw: &mut Rewrite,
) -> Option<Edit> {
    let Decl::Block {
        storage,
        stmt,
        name,
        name_range,
        members,
        instance,
        instance_array,
        ..
    } = d
    else {
        return None;
    };
    let per_instance = members_locations(members, shapes, 0);
    let count = per_instance.saturating_mul(location_count("", instance_array, &shapes.consts));
    let linked = u.stage == Stage::Fragment && *storage == Storage::In;
    let (loc, explicit) = match location_value(u.text, &(stmt.start..name_range.start)) {
        Some(l) => (l, true),
        None => {
            let l = match vs.blocks.get(name) {
                Some(&l) if linked => l,
                _ => alloc.take(*storage, count.max(1)),
            };
            (l, false)
        }
    };
    let edit = interface_block_edit(u.file, u.text, d, (!explicit).then_some(loc));
    if u.stage == Stage::Vertex && *storage == Storage::Out {
        vs.blocks.insert(name.clone(), loc);
        vs.end = vs.end.max(loc + count);
    }
    let prefix = instance
        .as_ref()
        .map(|i| format!("{i}."))
        .unwrap_or_default();
    let mut at = loc;
    for m in members {
        rw.varyings.push(VaryingDecl {
            stage: u.stage,
            storage: *storage,
            name: format!("{prefix}{}", m.name),
            ty: format!("{}{}", m.ty_name, m.array),
            location: at,
            explicit,
            span: Span::new(u.file, m.name_range.clone()),
        });
        at += type_locations(&m.ty_name, &m.array, shapes, 0);
    }
    edit
}

/// The locations a variable's declarator takes, by its type and both array suffixes.
fn declarator_locations(
    u: &Unit,
    ty: &Range<usize>,
    ty_name: &str,
    dd: &scan::Declarator,
    shapes: &Shapes,
) -> u32 {
    let ty_array = type_array(u.text, ty, ty_name);
    type_locations(ty_name, &format!("{ty_array}{}", dd.array), shapes, 0)
}

/// A variable with its location written (`l`, its declarators at consecutive locations from
/// there): recorded as [`VaryingDecl`]s; its edit, if any, writes a legacy storage word as
/// `in`/`out`.
fn explicit_var_locations(
    u: &Unit,
    d: &Decl,
    l: u32,
    shapes: &Shapes,
    vs: &mut VertexOutputs,
    rw: &mut Rewrite,
) -> Option<Edit> {
    let Decl::Var {
        storage,
        ty,
        ty_name,
        declarators,
        legacy,
        ..
    } = d
    else {
        return None;
    };
    let edit = legacy.as_ref().map(|w| Edit {
        range: w.clone(),
        anchor: w.start,
        pieces: head_pieces(u.file, w, legacy, *storage),
    });
    let mut loc = l;
    for dd in declarators {
        rw.varyings.push(VaryingDecl {
            stage: u.stage,
            storage: *storage,
            name: dd.name.clone(),
            ty: format!("{}{}", &u.text[ty.clone()], dd.array),
            location: loc,
            explicit: true,
            span: Span::new(u.file, dd.name_range.clone()),
        });
        let count = declarator_locations(u, ty, ty_name, dd, shapes);
        if u.stage == Stage::Vertex && *storage == Storage::Out {
            vs.vars.insert(dd.name.clone(), loc);
            vs.end = vs.end.max(loc + count);
        }
        loc += count;
    }
    edit
}

/// A variable without a location: each declarator gets the vertex output's of the same name (a
/// fragment input) or the next free, and is declared alone with it (`layout(location = N) in
/// vec3 a; layout(location = N + 1) in vec3 b;`), recorded as a [`VaryingDecl`]. Returns the
/// edit replacing the declaration (`None` for a declaration that is no variable).
fn var_locations(
    u: &Unit,
    d: &Decl,
    shapes: &Shapes,
    alloc: &mut Allocators,
    vs: &mut VertexOutputs,
    rw: &mut Rewrite,
) -> Option<Edit> {
    let Decl::Var {
        storage,
        stmt,
        head,
        ty,
        ty_name,
        declarators,
        legacy,
        ..
    } = d
    else {
        return None;
    };
    let mut pieces = Vec::new();
    for dd in declarators {
        let count = declarator_locations(u, ty, ty_name, dd, shapes);
        let linked = u.stage == Stage::Fragment && *storage == Storage::In;
        let loc = match vs.vars.get(&dd.name) {
            Some(&l) if linked => l,
            _ => alloc.take(*storage, count),
        };
        if u.stage == Stage::Vertex && *storage == Storage::Out {
            vs.vars.insert(dd.name.clone(), loc);
            vs.end = vs.end.max(loc + count);
        }
        rw.varyings.push(VaryingDecl {
            stage: u.stage,
            storage: *storage,
            name: dd.name.clone(),
            ty: format!("{}{}", &u.text[ty.clone()], dd.array),
            location: loc,
            explicit: false,
            span: Span::new(u.file, dd.name_range.clone()),
        });
        pieces.push(Piece::Synth(format!("layout(location = {loc}) ")));
        pieces.extend(head_pieces(u.file, head, legacy, *storage));
        pieces.push(Piece::Synth(" ".into()));
        pieces.push(Piece::Copy(u.file, dd.range.clone()));
        pieces.push(Piece::Synth(";".into()));
    }
    Some(Edit {
        range: stmt.clone(),
        anchor: stmt.start,
        pieces,
    })
}

/// The edit of an `in`/`out` interface block: its location written when `location` is given, and a
/// block with an instance name (`in VS_OUT { vec3 color; } fs_in;`) declared as a struct and a
/// variable of it (`struct VS_OUT { vec3 color; }; in VS_OUT fs_in;`). naga's GLSL reader declares
/// the members of every block as globals by their own names, instance name or not, so a member
/// would hide a global of the same name declared before the block (`out vec4 color;`) and take
/// its reads and writes; GL reaches such a member only as `fs_in.color`. naga gives a struct
/// variable the same IR as the block (the members flattened to consecutive locations). Arrays of
/// blocks are left as blocks.
pub(super) fn interface_block_edit(
    file: FileId,
    text: &str,
    block: &Decl,
    location: Option<u32>,
) -> Option<Edit> {
    let Decl::Block {
        stmt,
        name_range,
        instance,
        instance_array,
        ..
    } = block
    else {
        return None;
    };
    let loc = location.map(|l| Piece::Synth(format!("layout(location = {l}) ")));
    let close = text[stmt.clone()].rfind('}').map(|c| stmt.start + c);
    let (Some(close), Some(_), true) = (close, instance, instance_array.is_empty()) else {
        return loc.map(|p| Edit {
            range: stmt.start..stmt.start,
            anchor: stmt.start,
            pieces: vec![p],
        });
    };
    let mut pieces = vec![
        Piece::Synth("struct ".into()),
        Piece::Copy(file, name_range.start..close + 1),
        Piece::Synth(";\n".into()),
    ];
    pieces.extend(loc);
    pieces.extend([
        Piece::Copy(file, stmt.start..name_range.start),
        Piece::Copy(file, name_range.clone()),
    ]);
    if !text[close + 1..].starts_with(char::is_whitespace) {
        pieces.push(Piece::Synth(" ".into()));
    }
    pieces.push(Piece::Copy(file, close + 1..stmt.end));
    Some(Edit {
        range: stmt.clone(),
        anchor: stmt.start,
        pieces,
    })
}

/// The array suffix written on a declaration's type (`[2]` in `vec3[2] a`), empty if none.
fn type_array<'t>(text: &'t str, ty: &Range<usize>, ty_name: &str) -> &'t str {
    text[ty.clone()].get(ty_name.len()..).unwrap_or("")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn location_counts() {
        let c = consts::Constants::of("#define N 2\nconst int M = N * 2;\n");
        assert_eq!(location_count("mat4", "", &c), 4);
        assert_eq!(location_count("vec3", "[3]", &c), 3);
        assert_eq!(location_count("mat3x2", "[2]", &c), 6);
        assert_eq!(location_count("vec3", "[M]", &c), 4);
        assert_eq!(location_count("vec3", "[N + 1]", &c), 3);
    }
}
