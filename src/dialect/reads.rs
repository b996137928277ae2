//! Reads of a global, found through the bracket structure of a file's tokens.
//!
//! In: a unit's tokens and their [`Brackets`], the globals whose reads are rewritten, and the
//! ranges that hold no reads. Out: the edits writing text around each read (`bool(b)`,
//! `sampler2D(t, t_sampler)`). Rules, as GLSL scopes names: a parameter or local of the same name
//! shadows the global in its scope (from after its declarator to the end of the function body,
//! block or `for` statement); a second global declaration of the name turns the rewrite off for
//! it; struct and block members, `.name` fields and the skipped ranges are not reads.

use std::collections::HashMap;
use std::ops::Range;

use super::scan::{self, Decl};
use super::span_map::{Edit, Piece};
use super::Unit;

/// Where a file holds no reads of a global: text the edits replace (declarations), and struct
/// and block bodies (member names).
pub(super) fn no_reads(edits: &[Edit], scan: &scan::Scan) -> Vec<Range<usize>> {
    edits
        .iter()
        .filter(|e| !e.range.is_empty())
        .map(|e| e.range.clone())
        .chain(scan.decls.iter().filter_map(|d| match d {
            Decl::Struct { stmt, .. } | Decl::Block { stmt, .. } => Some(stmt.clone()),
            _ => None,
        }))
        .collect()
}

/// Edits writing `before` and `after` around each read of the globals named in `targets`
/// (`name -> (before, after)`), in one pass over the file's tokens. A parameter or local declared
/// with the same name shadows the global in its scope (the function body, the rest of its `{ ...
/// }` block, or a `for` statement), where its reads stay as written; a second global
/// declaration of the name (an error in GL) turns the rewrite off for that name. Struct and
/// block bodies (member names), `.name` fields and the `skipped` ranges (declarations the
/// caller rewrites) are left alone. Used for bool uniforms (`bool(b)`, their member is stored
/// as `uint`) and split samplers (`sampler2D(t, t_sampler)`).
pub(super) fn wrap_reads(
    u: &Unit,
    targets: &HashMap<&str, (String, String)>,
    skipped: &[Range<usize>],
) -> Vec<Edit> {
    const BEFORE_EXPR: &[&str] = &["return", "case", "else", "do"];
    if targets.is_empty() {
        return Vec::new();
    }
    let (file, text, toks, tree) = (u.file, u.text, &u.toks, &u.tree);
    let mut skipped = skipped.to_vec();
    skipped.sort_by_key(|r| r.start);
    // Ranges may nest (an edit inside a struct), so the longest reach so far decides.
    let mut reach = Vec::with_capacity(skipped.len());
    let mut far = 0;
    for r in &skipped {
        far = far.max(r.end);
        reach.push(far);
    }
    let in_skipped = |r: &Range<usize>| {
        let i = skipped.partition_point(|s| s.start <= r.start);
        i > 0 && reach[i - 1] >= r.end
    };
    struct Name {
        shadowed: Vec<Range<usize>>, // token index ranges
        reads: Vec<usize>,
        off: bool,
    }
    let mut names: HashMap<&str, Name> = HashMap::new();
    for (k, t) in toks.iter().enumerate() {
        if t.kind != scan::TokKind::Ident {
            continue;
        }
        let w = &text[t.range.clone()];
        if !targets.contains_key(w) {
            continue;
        }
        if in_skipped(&t.range) {
            continue; // the global's own declaration, or a member of a struct or block
        }
        let n = names.entry(w).or_insert(Name {
            shadowed: Vec::new(),
            reads: Vec::new(),
            off: false,
        });
        let prev = k.checked_sub(1).map(|p| &toks[p]);
        match prev {
            Some(p) if p.kind == scan::TokKind::Punct(b'.') => continue, // a field `s.name`
            Some(p)
                if p.kind == scan::TokKind::Ident
                    && !BEFORE_EXPR.contains(&&text[p.range.clone()]) =>
            {
                // `float name`: declared again here.
                match tree.scope_of_declaration(text, toks, k) {
                    Some(r) => n.shadowed.push(r),
                    None => n.off = true,
                }
                continue;
            }
            _ => {}
        }
        n.reads.push(k);
    }
    let mut edits = Vec::new();
    for (w, n) in names {
        if n.off {
            continue;
        }
        let (before, after) = &targets[w];
        for k in n.reads {
            if n.shadowed.iter().any(|r| r.contains(&k)) {
                continue;
            }
            let range = toks[k].range.clone();
            edits.push(Edit {
                range: range.clone(),
                anchor: range.start,
                pieces: vec![
                    Piece::Synth(before.clone()),
                    Piece::Copy(file, range),
                    Piece::Synth(after.clone()),
                ],
            });
        }
    }
    edits
}

/// The bracket structure of a token list: for each token its innermost enclosing open bracket,
/// and for each open bracket its closing one.
pub(super) struct Brackets {
    pub(super) parent: Vec<Option<usize>>,
    close: HashMap<usize, usize>,
}

impl Brackets {
    pub(super) fn of(toks: &[scan::Token]) -> Self {
        let mut parent = Vec::with_capacity(toks.len());
        let mut close = HashMap::new();
        let mut stack: Vec<usize> = Vec::new();
        for (k, t) in toks.iter().enumerate() {
            match t.kind {
                scan::TokKind::Punct(b')' | b']' | b'}') => {
                    if let Some(open) = stack.pop() {
                        close.insert(open, k);
                    }
                    parent.push(stack.last().copied());
                }
                scan::TokKind::Punct(b'(' | b'[' | b'{') => {
                    parent.push(stack.last().copied());
                    stack.push(k);
                }
                _ => parent.push(stack.last().copied()),
            }
        }
        Brackets { parent, close }
    }

    pub(super) fn close_of(&self, open: usize, toks: &[scan::Token]) -> usize {
        self.close.get(&open).copied().unwrap_or(toks.len())
    }

    /// The tokens where a declaration of the name at token `k` is in scope (from after its
    /// initializer, as GLSL scopes begin), or `None` for a declaration at global scope.
    fn scope_of_declaration(
        &self,
        text: &str,
        toks: &[scan::Token],
        k: usize,
    ) -> Option<Range<usize>> {
        use scan::TokKind::Punct;
        let open = self.parent[k]?;
        let word = |i: usize| toks.get(i).map(|t| &text[t.range.clone()]);
        // The scope begins after the declarator (its initializer reads the outer name).
        let mut begin = k + 1;
        if toks.get(begin).map(|t| t.kind) == Some(Punct(b'=')) {
            while begin < toks.len()
                && !(self.parent[begin] == self.parent[k]
                    && matches!(toks[begin].kind, Punct(b',' | b';' | b')')))
            {
                begin += 1;
            }
        }
        let end = match toks[open].kind {
            Punct(b'(') => {
                let close = self.close_of(open, toks);
                let after = close + 1;
                if self.parent[open].is_none() {
                    // A parameter: in scope in the function's body, if this is a definition.
                    if toks.get(after).map(|t| t.kind) != Some(Punct(b'{')) {
                        return Some(begin..begin); // a prototype
                    }
                    self.close_of(after, toks)
                } else if open > 0 && word(open - 1) == Some("for") {
                    // A `for` loop's variable: in scope to the end of the loop's statement.
                    if toks.get(after).map(|t| t.kind) == Some(Punct(b'{')) {
                        self.close_of(after, toks)
                    } else {
                        (after..toks.len())
                            .find(|&i| {
                                self.parent[i] == self.parent[open] && toks[i].kind == Punct(b';')
                            })
                            .unwrap_or(toks.len())
                    }
                } else {
                    self.enclosing_block_end(open, toks)?
                }
            }
            Punct(b'{') => self.close_of(open, toks),
            _ => self.enclosing_block_end(open, toks)?,
        };
        Some(begin..end.max(begin))
    }

    /// The closing brace of the innermost `{` around token `k`.
    fn enclosing_block_end(&self, mut k: usize, toks: &[scan::Token]) -> Option<usize> {
        while let Some(open) = self.parent[k] {
            if toks[open].kind == scan::TokKind::Punct(b'{') {
                return Some(self.close_of(open, toks));
            }
            k = open;
        }
        None
    }
}
