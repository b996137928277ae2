//! Integer constants of one file, for array sizes the dialect copies elsewhere.
//!
//! In: a GLSL file's text. Out: the value of an array-size expression (`NR_POINT_LIGHTS`,
//! `MAX_LIGHTS * 2`) from the file's object-like `#define`s and global `const int`/`const uint`
//! declarations written before the place it is used; `None` for anything else (function-like
//! macros, calls, floats), which is then copied as written.
//! Rules: the synthesized default uniform block holds every stage's loose uniforms, so a
//! declaration copied into another stage's block, or placed above the file's own `const`, must
//! not name the file's constants: their values are written instead. Operators: `+ - * / % << >>`,
//! unary `-`/`+`, parentheses; decimal, octal and hex literals with an optional `u`.

use std::collections::HashMap;
use std::ops::Range;

use super::scan::{self, TokKind};

/// One definition: where it is written (its use must come after) and its value's text.
#[derive(Debug, Clone)]
struct Def {
    at: usize,
    value: Range<usize>,
}

/// The integer constants a file defines, evaluated on demand.
#[derive(Debug, Clone, Default)]
pub(crate) struct Constants {
    text: String,
    defs: HashMap<String, Vec<Def>>,
}

impl Constants {
    #[cfg(test)]
    pub fn of(text: &str) -> Self {
        Self::from_tokens(text, &scan::lex(text))
    }

    /// The definitions of a file already lexed (`toks` from [`scan::lex`] of `text`).
    pub(crate) fn from_tokens(text: &str, toks: &[scan::Token]) -> Self {
        let mut defs: HashMap<String, Vec<Def>> = HashMap::new();
        let mut depth = 0usize;
        let mut k = 0;
        while k < toks.len() {
            let t = &toks[k];
            match t.kind {
                TokKind::Directive => {
                    if let Some((name, value)) = define(text, t.range.clone()) {
                        defs.entry(name).or_default().push(Def {
                            at: t.range.start,
                            value,
                        });
                    }
                }
                TokKind::Punct(b'{') => depth += 1,
                TokKind::Punct(b'}') => depth = depth.saturating_sub(1),
                TokKind::Ident if depth == 0 && &text[t.range.clone()] == "const" => {
                    k = const_decl(text, toks, k + 1, &mut defs);
                    continue;
                }
                _ => {}
            }
            k += 1;
        }
        Constants {
            text: text.to_string(),
            defs,
        }
    }

    /// The value of the expression `range` of this file, read with the definitions before it.
    pub(crate) fn eval(&self, range: Range<usize>) -> Option<i64> {
        self.eval_at(range.clone(), range.start, 0)
    }

    /// The value of an expression written elsewhere (an array suffix's text), read with all of
    /// this file's definitions.
    pub(crate) fn eval_text(&self, expr: &str) -> Option<i64> {
        self.parse(expr, usize::MAX, 0)
    }

    fn eval_at(&self, range: Range<usize>, before: usize, depth: u32) -> Option<i64> {
        self.parse(&self.text[range], before, depth)
    }

    fn parse(&self, src: &str, before: usize, depth: u32) -> Option<i64> {
        if depth > 16 {
            return None;
        }
        let toks = scan::lex(src);
        let mut p = Parser {
            c: self,
            src,
            toks: &toks,
            k: 0,
            before,
            depth,
        };
        let v = p.expr(0)?;
        (p.k == toks.len()).then_some(v)
    }

    fn lookup(&self, name: &str, before: usize, depth: u32) -> Option<i64> {
        let def = self.defs.get(name)?.iter().rev().find(|d| d.at < before)?;
        self.eval_at(def.value.clone(), def.at, depth + 1)
    }
}

/// `#define NAME value` (object-like only): the name and the value's range.
fn define(text: &str, line: Range<usize>) -> Option<(String, Range<usize>)> {
    let s = &text[line.clone()];
    let rest = s.strip_prefix('#')?.trim_start();
    let rest = rest.strip_prefix("define")?;
    if !rest.starts_with([' ', '\t']) {
        return None;
    }
    let rest = rest.trim_start();
    let name_len = rest
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(rest.len());
    if name_len == 0 || rest[name_len..].starts_with('(') {
        return None; // function-like
    }
    let name = rest[..name_len].to_string();
    let value_start = line.end - (rest.len() - name_len);
    // A trailing `//` comment is not part of the value.
    let value = &text[value_start..line.end];
    let end = value.find("//").map_or(line.end, |c| value_start + c);
    Some((name, value_start..end))
}

/// Reads `int|uint NAME = expr (, NAME = expr)* ;` after `const`; returns the next token index.
fn const_decl(
    text: &str,
    toks: &[scan::Token],
    mut k: usize,
    defs: &mut HashMap<String, Vec<Def>>,
) -> usize {
    let word = |k: usize| toks.get(k).map(|t| &text[t.range.clone()]);
    while matches!(word(k), Some("highp" | "mediump" | "lowp")) {
        k += 1;
    }
    if !matches!(word(k), Some("int" | "uint")) {
        return k;
    }
    k += 1;
    loop {
        let Some(name) = toks.get(k).filter(|t| t.kind == TokKind::Ident) else {
            return k;
        };
        if toks.get(k + 1).map(|t| t.kind) != Some(TokKind::Punct(b'=')) {
            return k;
        }
        let start = k + 2;
        let mut e = start;
        let mut nest = 0usize;
        while let Some(t) = toks.get(e) {
            match t.kind {
                TokKind::Punct(b'(' | b'[') => nest += 1,
                TokKind::Punct(b')' | b']') => nest = nest.saturating_sub(1),
                TokKind::Punct(b',' | b';') if nest == 0 => break,
                TokKind::Punct(b'{' | b'}') | TokKind::Directive => return e,
                _ => {}
            }
            e += 1;
        }
        if e > start {
            defs.entry(text[name.range.clone()].to_string())
                .or_default()
                .push(Def {
                    // Usable from the end of its declarator on.
                    at: toks[e - 1].range.end,
                    value: toks[start].range.start..toks[e - 1].range.end,
                });
        }
        match toks.get(e).map(|t| t.kind) {
            Some(TokKind::Punct(b',')) => k = e + 1,
            _ => return e + 1,
        }
    }
}

struct Parser<'a> {
    c: &'a Constants,
    /// The text the tokens index.
    src: &'a str,
    toks: &'a [scan::Token],
    k: usize,
    before: usize,
    depth: u32,
}

impl Parser<'_> {
    fn text(&self, k: usize) -> Option<&str> {
        self.toks.get(k).map(|t| &self.src[t.range.clone()])
    }

    /// The binary operator at the cursor, with its precedence and length in tokens.
    fn binop(&self) -> Option<(u8, u8, usize)> {
        let t = self.toks.get(self.k)?;
        let TokKind::Punct(c) = t.kind else {
            return None;
        };
        let next = self.toks.get(self.k + 1);
        let doubled =
            next.is_some_and(|n| n.kind == TokKind::Punct(c) && n.range.start == t.range.end);
        Some(match c {
            b'<' | b'>' if doubled => (c, 1, 2),
            b'+' | b'-' => (c, 2, 1),
            b'*' | b'/' | b'%' => (c, 3, 1),
            _ => return None,
        })
    }

    fn expr(&mut self, min: u8) -> Option<i64> {
        let mut lhs = self.unary()?;
        while let Some((op, prec, len)) = self.binop() {
            if prec < min {
                break;
            }
            self.k += len;
            let rhs = self.expr(prec + 1)?;
            lhs = match op {
                b'+' => lhs.checked_add(rhs)?,
                b'-' => lhs.checked_sub(rhs)?,
                b'*' => lhs.checked_mul(rhs)?,
                b'/' => lhs.checked_div(rhs)?,
                b'%' => lhs.checked_rem(rhs)?,
                b'<' => lhs.checked_shl(u32::try_from(rhs).ok()?)?,
                _ => lhs.checked_shr(u32::try_from(rhs).ok()?)?,
            };
        }
        Some(lhs)
    }

    fn unary(&mut self) -> Option<i64> {
        let t = self.toks.get(self.k)?;
        self.k += 1;
        match t.kind {
            TokKind::Punct(b'-') => self.unary()?.checked_neg(),
            TokKind::Punct(b'+') => self.unary(),
            TokKind::Punct(b'(') => {
                let v = self.expr(0)?;
                (self.text(self.k)? == ")").then(|| self.k += 1)?;
                Some(v)
            }
            TokKind::Number => literal(&self.src[t.range.clone()]),
            TokKind::Ident => {
                let name = &self.src[t.range.clone()];
                self.c.lookup(name, self.before, self.depth)
            }
            _ => None,
        }
    }
}

fn literal(s: &str) -> Option<i64> {
    let s = s.strip_suffix(['u', 'U']).unwrap_or(s);
    if let Some(hex) = s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        return i64::from_str_radix(hex, 16).ok();
    }
    if s.len() > 1 && s.starts_with('0') {
        return i64::from_str_radix(&s[1..], 8).ok();
    }
    s.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(text: &str, expr: &str) -> Option<i64> {
        let at = text.rfind(expr).unwrap();
        Constants::of(text).eval(at..at + expr.len())
    }

    #[test]
    fn defines_and_consts() {
        let t = "#define MAX_LIGHTS 4 // lights\n#define TWICE (MAX_LIGHTS * 2)\n\
                 const int N = 3, M = N + 1;\nconst uint K = 0x10u;\nuniform vec3 a[MAX_LIGHTS];\n\
                 uniform vec3 b[TWICE - 1]; uniform vec3 c[M]; uniform vec3 d[K >> 2]; uniform vec3 e[f(2)];";
        assert_eq!(eval(t, "MAX_LIGHTS]"), None); // the bracket is not part of an expression
        assert_eq!(eval(t, "TWICE - 1"), Some(7));
        assert_eq!(eval(t, "M"), Some(4));
        assert_eq!(eval(t, "K >> 2"), Some(4));
        assert_eq!(eval(t, "f(2)"), None);
        let at = t.find("a[MAX_LIGHTS]").unwrap() + 2;
        assert_eq!(Constants::of(t).eval(at..at + 10), Some(4));
    }

    #[test]
    fn only_definitions_before_the_use_count() {
        let t = "uniform vec3 a[N];\nconst int N = 2;\n";
        let at = t.find('N').unwrap();
        assert_eq!(Constants::of(t).eval(at..at + 1), None);
        let t = "#define R R\nuniform vec3 a[R];";
        let at = t.rfind('R').unwrap();
        assert_eq!(Constants::of(t).eval(at..at + 1), None);
    }
}
