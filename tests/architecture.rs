//! The shape ARCHITECTURE.md promises, checked from the sources: the library's top-level modules in
//! the pipeline order of the table between `<!-- pipeline order: begin -->` and `end`, each using
//! only the modules before it (from every `crate::X` / `crate::{X, ..}` path and every `super::`
//! that climbs to the crate root, comments skipped), no import cycle, every module of `src/lib.rs`
//! in the table; and no function outside tests over 150 lines but the known ones listed here.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The module names of the ARCHITECTURE.md table, in order.
fn pipeline_order() -> Vec<String> {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let begin = text
        .find("<!-- pipeline order: begin -->")
        .expect("ARCHITECTURE.md has no `<!-- pipeline order: begin -->` marker");
    let end = text[begin..]
        .find("<!-- pipeline order: end -->")
        .expect("ARCHITECTURE.md has no `<!-- pipeline order: end -->` marker")
        + begin;
    let mut order = Vec::new();
    for line in text[begin..end].lines() {
        let cells: Vec<&str> = line.trim().trim_matches('|').split('|').collect();
        if cells.len() < 2 {
            continue;
        }
        let cell = cells[1].trim();
        if let Some(name) = cell.strip_prefix('`').and_then(|c| c.strip_suffix('`')) {
            order.push(name.to_string());
        }
    }
    assert!(
        !order.is_empty(),
        "no modules in ARCHITECTURE.md's pipeline table"
    );
    order
}

/// The top-level modules `src/lib.rs` declares.
fn lib_modules() -> Vec<String> {
    let lib = std::fs::read_to_string(root().join("src/lib.rs")).expect("src/lib.rs");
    lib.lines()
        .filter_map(|l| {
            let l = l.trim();
            let rest = l
                .strip_prefix("pub mod ")
                .or_else(|| l.strip_prefix("pub(crate) mod "))
                .or_else(|| l.strip_prefix("mod "))?;
            Some(rest.strip_suffix(';')?.trim().to_string())
        })
        .collect()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// A module's files: `src/<m>.rs` or everything under `src/<m>/`.
fn module_files(m: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let file = root().join("src").join(format!("{m}.rs"));
    if file.is_file() {
        out.push(file);
    }
    rust_files(&root().join("src").join(m), &mut out);
    out
}

/// The text with `//` comments (doc comments included) blanked, lines kept.
fn strip_comments(text: &str) -> String {
    text.lines()
        .map(|l| match find_comment(l) {
            Some(at) => &l[..at],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Where a `//` comment starts on a line, outside string literals.
fn find_comment(line: &str) -> Option<usize> {
    let b = line.as_bytes();
    let mut in_str = false;
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            // A `'"'` char literal opens no string.
            b'\'' if !in_str && b.get(i + 1) == Some(&b'"') && b.get(i + 2) == Some(&b'\'') => {
                i += 2
            }
            b'\\' if in_str => i += 1,
            b'"' => in_str = !in_str,
            b'/' if !in_str && b.get(i + 1) == Some(&b'/') => return Some(i),
            _ => {}
        }
        i += 1;
    }
    None
}

fn ident_at(s: &str) -> &str {
    let end = s
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

/// The first path segment of every item of a `{...}` group starting at `s` (after its `{`), with
/// the byte offset of each, relative to `s`.
fn group_heads(s: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut depth = 0usize;
    let mut item_start = true;
    for (i, c) in s.char_indices() {
        match c {
            '{' => {
                depth += 1;
                item_start = false;
            }
            '}' if depth == 0 => break,
            '}' => depth -= 1,
            ',' if depth == 0 => item_start = true,
            c if item_start && (c.is_ascii_alphabetic() || c == '_') => {
                out.push((i, ident_at(&s[i..]).to_string()));
                item_start = false;
            }
            c if c.is_whitespace() => {}
            _ => item_start = false,
        }
    }
    out
}

/// Depth of a file below the crate root: `src/m/mod.rs` and `src/m.rs` are 1, `src/m/a.rs` 2.
fn depth(file: &Path) -> usize {
    let rel = file.strip_prefix(root().join("src")).expect("under src");
    let n = rel.components().count();
    let is_mod = rel.file_name().is_some_and(|f| f == "mod.rs");
    if is_mod {
        n - 1
    } else {
        n
    }
}

/// Every top-level name a file's code reaches through the crate root, with its 1-based line.
fn crate_refs(file: &Path) -> Vec<(usize, String)> {
    let text = strip_comments(&std::fs::read_to_string(file).expect("read"));
    let line_of = |at: usize| text[..at].matches('\n').count() + 1;
    let mut out = Vec::new();
    let push_path = |at: usize, rest: &str, out: &mut Vec<(usize, String)>| {
        if let Some(group) = rest.strip_prefix('{') {
            for (off, head) in group_heads(group) {
                out.push((line_of(at + 1 + off), head));
            }
        } else {
            let head = ident_at(rest);
            if !head.is_empty() {
                out.push((line_of(at), head.to_string()));
            }
        }
    };
    for (at, _) in text.match_indices("crate::") {
        let before = text[..at].chars().last();
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
            continue;
        }
        let start = at + "crate::".len();
        push_path(start, &text[start..], &mut out);
    }
    // `super::` chains that climb out of the module name the crate root.
    let d = depth(file);
    let mut at = 0;
    while let Some(found) = text[at..].find("super::") {
        let start = at + found;
        let before = text[..start].chars().last();
        let mut end = start;
        let mut n = 0;
        while text[end..].starts_with("super::") {
            end += "super::".len();
            n += 1;
        }
        if !before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':') && n >= d {
            push_path(end, &text[end..], &mut out);
        }
        at = end;
    }
    out
}

struct Edge {
    file: String,
    line: usize,
}

/// module -> module it uses -> where (first place).
fn graph(modules: &[String]) -> BTreeMap<String, BTreeMap<String, Vec<Edge>>> {
    let known: BTreeSet<&str> = modules.iter().map(String::as_str).collect();
    let mut g: BTreeMap<String, BTreeMap<String, Vec<Edge>>> = BTreeMap::new();
    for m in modules {
        let uses = g.entry(m.clone()).or_default();
        for file in module_files(m) {
            let shown = file
                .strip_prefix(root())
                .unwrap_or(&file)
                .display()
                .to_string();
            for (line, head) in crate_refs(&file) {
                if head != *m && known.contains(head.as_str()) {
                    uses.entry(head).or_default().push(Edge {
                        file: shown.clone(),
                        line,
                    });
                }
            }
        }
    }
    g
}

#[test]
fn every_library_module_is_in_the_pipeline_order() {
    let order = pipeline_order();
    let lib = lib_modules();
    let mut seen = BTreeSet::new();
    for m in &order {
        assert!(seen.insert(m), "ARCHITECTURE.md lists `{m}` twice");
    }
    let missing: Vec<_> = lib.iter().filter(|m| !order.contains(m)).collect();
    let stale: Vec<_> = order.iter().filter(|m| !lib.contains(m)).collect();
    assert!(
        missing.is_empty() && stale.is_empty(),
        "ARCHITECTURE.md's pipeline table and src/lib.rs disagree: modules not in the table: \
         {missing:?}; table rows that are no module: {stale:?}"
    );
}

#[test]
fn modules_use_only_modules_before_them() {
    let order = pipeline_order();
    let rank: BTreeMap<&str, usize> = order
        .iter()
        .enumerate()
        .map(|(i, m)| (m.as_str(), i))
        .collect();
    let g = graph(&lib_modules());
    let mut wrong = Vec::new();
    for (m, uses) in &g {
        let Some(&rm) = rank.get(m.as_str()) else {
            continue; // reported by every_library_module_is_in_the_pipeline_order
        };
        for (used, edges) in uses {
            let Some(&ru) = rank.get(used.as_str()) else {
                continue;
            };
            if ru > rm {
                for e in edges {
                    wrong.push(format!(
                        "{}:{}: `{m}` (#{}) uses `{used}` (#{}), which comes after it",
                        e.file,
                        e.line,
                        rm + 1,
                        ru + 1
                    ));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the pipeline order of ARCHITECTURE.md (a module may use only the \
         modules before it; move what is needed down, or the module up in the table):\n{}",
        wrong.join("\n")
    );
}

#[test]
fn no_import_cycle() {
    let g = graph(&lib_modules());
    // Depth-first search; a back edge closes a cycle.
    fn visit<'a>(
        m: &'a str,
        g: &'a BTreeMap<String, BTreeMap<String, Vec<Edge>>>,
        state: &mut BTreeMap<&'a str, u8>,
        stack: &mut Vec<&'a str>,
        cycles: &mut Vec<String>,
    ) {
        state.insert(m, 1);
        stack.push(m);
        for (next, _) in g.get(m).into_iter().flatten() {
            match state.get(next.as_str()) {
                Some(1) => {
                    let from = stack.iter().position(|s| *s == next).expect("on stack");
                    let mut ring: Vec<&str> = stack[from..].to_vec();
                    ring.push(next);
                    let hops: Vec<String> = ring
                        .windows(2)
                        .map(|w| {
                            let e = &g[w[0]][w[1]][0];
                            format!("{} -> {} ({}:{})", w[0], w[1], e.file, e.line)
                        })
                        .collect();
                    cycles.push(hops.join(", "));
                }
                Some(_) => {}
                None => visit(next, g, state, stack, cycles),
            }
        }
        stack.pop();
        state.insert(m, 2);
    }
    let mut state = BTreeMap::new();
    let mut cycles = Vec::new();
    for m in g.keys() {
        if !state.contains_key(m.as_str()) {
            visit(m, &g, &mut state, &mut Vec::new(), &mut cycles);
        }
    }
    assert!(
        cycles.is_empty(),
        "import cycles between modules:\n{}",
        cycles.join("\n")
    );
}

const MAX_FN_LINES: usize = 150;

/// `(name, first line, lines)` of every function with a body in rustfmt'd code, from its `fn`
/// line to the `}` at the same indentation; `#[cfg(test)] mod` blocks are skipped.
fn functions(text: &str) -> Vec<(String, usize, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let indent = |l: &str| l.len() - l.trim_start().len();
    let closing = |from: usize, ind: usize| {
        let want = format!("{}}}", " ".repeat(ind));
        (from..lines.len()).find(|&k| lines[k] == want)
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let l = lines[i];
        let t = l.trim();
        if t == "#[cfg(test)]"
            && lines
                .get(i + 1)
                .is_some_and(|n| n.trim().starts_with("mod ") && n.trim_end().ends_with('{'))
        {
            i = closing(i + 2, indent(l)).map_or(lines.len(), |k| k + 1);
            continue;
        }
        let mut rest = t;
        for q in [
            "pub ",
            "pub(crate) ",
            "pub(super) ",
            "const ",
            "async ",
            "unsafe ",
        ] {
            rest = rest.strip_prefix(q).unwrap_or(rest);
        }
        if let Some(sig) = rest.strip_prefix("fn ") {
            let name = ident_at(sig).to_string();
            // The signature ends at the first line ending in `{` (a body) or `;` (none).
            let end = (i..lines.len()).find(|&k| {
                let e = lines[k].trim_end();
                e.ends_with('{') || e.ends_with(';')
            });
            if let Some(j) = end.filter(|&j| lines[j].trim_end().ends_with('{')) {
                if let Some(k) = closing(j + 1, indent(l)) {
                    out.push((name, i + 1, k - i + 1));
                }
            }
        }
        i += 1;
    }
    out
}

#[test]
fn no_function_over_150_lines_outside_tests() {
    let mut files = Vec::new();
    rust_files(&root().join("src"), &mut files);
    let mut long = Vec::new();
    for file in files {
        if file.file_name().is_some_and(|f| f == "tests.rs") {
            continue;
        }
        let shown = file
            .strip_prefix(root())
            .unwrap_or(&file)
            .display()
            .to_string();
        let text = std::fs::read_to_string(&file).expect("read");
        for (name, line, n) in functions(&text) {
            if n > MAX_FN_LINES {
                long.push(format!("{shown}:{line}: fn {name} is {n} lines"));
            }
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines (split them into named steps):\n{}",
        long.join("\n")
    );
}

#[test]
fn the_scanner_sees_what_it_must() {
    let text = "use crate::{a, b::{c, d}, e};\n// crate::z\nlet s = \"//\"; crate::f::g();\n";
    let stripped = strip_comments(text);
    assert!(!stripped.contains('z'));
    assert!(stripped.contains("crate::f::g"));
    let heads: Vec<String> = group_heads("a, b::{c, d}, e};")
        .into_iter()
        .map(|(_, h)| h)
        .collect();
    assert_eq!(heads, ["a", "b", "e"]);
    let fns =
        functions("fn a() {\n    x;\n}\n\n#[cfg(test)]\nmod tests {\n    fn t() {\n    }\n}\n");
    assert_eq!(fns, [("a".to_string(), 1, 3)]);
}
