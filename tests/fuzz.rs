//! Deterministic mutation fuzzing of the command-line tool, and the deep-nesting inputs of
//! issue 16.
//!
//! `mutants_get_clean_answers`: a fixed seed drives a small splitmix64 generator that makes
//! mutants of the fixture shaders (`fixtures/programs/**`, `shaders/**`, `fixtures/lint/**`, GLSL
//! stage pairs and `.wgsl` modules) with mutation operators that matter to a parser: delete,
//! duplicate or swap byte ranges and lines, insert tokens of GLSL and WGSL, bursts of deep
//! nesting and long operator chains, multibyte UTF-8, NUL, a BOM, CRLF, lines spliced in from
//! another fixture. Every mutant goes through the built binary as whole processes (`check`,
//! `lint --static` and `reflect` with `--format json`, `transpile --to wgsl`, and for every
//! fourth `transpile --to spv -o DIR`), each under a 10 s watchdog that kills the child. Every run
//! must end normally (no signal: a stack overflow is SIGABRT) with exit 0, 1 or 2, print valid
//! JSON where JSON was asked for (or, at exit 2, nothing and an error on stderr) and never a panic
//! message. A failing mutant stays in `target/tmp/fuzz-mutants/` and is listed with its command.
//!
//! Knobs: `SHADECHECK_FUZZ_SEED` (default 0x5eed00016), `SHADECHECK_FUZZ_MUTANTS` (default 2000),
//! `SHADECHECK_FUZZ_JOBS` (default 2), `SHADECHECK_FUZZ_KEEP=1` keeps every mutant.
//!
//! `deep_inputs_from_issue_16`: fixed inputs (4,200 nested blocks, 2,230 nested `if`s, 5,400
//! parentheses, a 6,200-term `+` chain in GLSL and a 15,000-term one in WGSL) through the same
//! commands, and `nested_for_loops_lint_quickly`: 8 and 20 nested `for` loops through
//! `lint --static` within a loose bound (10 s; the release build takes well under a second).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const DEFAULT_SEED: u64 = 0x0005_eed0_0016;
const DEFAULT_MUTANTS: usize = 2000;
/// Per-process bound: a run past it is killed and counted as a hang.
const RUN_LIMIT: Duration = Duration::from_secs(10);

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_shadecheck")
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| {
            let v = v.trim();
            match v.strip_prefix("0x") {
                Some(hex) => u64::from_str_radix(hex, 16)
                    .ok()
                    .and_then(|n| n.to_string().parse().ok()),
                None => v.parse().ok(),
            }
        })
        .unwrap_or(default)
}

// ---------------------------------------------------------------------------------------------
// A tiny deterministic generator (splitmix64).

struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed)
    }
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    /// Uniform in `lo..=hi`.
    fn range(&mut self, lo: usize, hi: usize) -> usize {
        lo + self.below(hi - lo + 1)
    }
    fn chance(&mut self, percent: usize) -> bool {
        self.below(100) < percent
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

// ---------------------------------------------------------------------------------------------
// The fixtures.

#[derive(Clone)]
struct Fixture {
    /// Where it came from, relative to the package root.
    origin: String,
    /// `(file name, contents)`: both stages of a GLSL program, or one `.wgsl` module.
    files: Vec<(String, Vec<u8>)>,
}

fn is_glsl(name: &str) -> bool {
    [".vert", ".frag", ".vs", ".fs"]
        .iter()
        .any(|e| name.ends_with(e))
}

fn collect_fixtures() -> Vec<Fixture> {
    fn walk(dir: &Path, out: &mut Vec<Fixture>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        paths.sort();
        let rel = |p: &Path| {
            p.strip_prefix(root())
                .unwrap_or(p)
                .to_string_lossy()
                .into_owned()
        };
        let mut glsl = Vec::new();
        for p in &paths {
            if p.is_dir() {
                walk(p, out);
                continue;
            }
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            let Ok(bytes) = std::fs::read(p) else {
                continue;
            };
            if name.ends_with(".wgsl") {
                out.push(Fixture {
                    origin: rel(p),
                    files: vec![(name, bytes)],
                });
            } else if is_glsl(&name) {
                glsl.push((name, bytes));
            }
        }
        if !glsl.is_empty() {
            out.push(Fixture {
                origin: rel(dir),
                files: glsl,
            });
        }
    }
    let mut out = Vec::new();
    for d in ["fixtures/programs", "shaders", "fixtures/lint"] {
        walk(&root().join(d), &mut out);
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Mutation operators.

/// Tokens of GLSL and WGSL (and a few that belong to neither), inserted at random places.
#[rustfmt::skip]
const TOKENS: &[&str] = &[
    "{", "}", "(", ")", "[", "]", ";", ",", ".", "-", "+", "*", "/", "%", "=", "==", "+=", "++",
    "--", "?", ":", "&&", "||", "!", "<<", ">>", "<", ">", "&", "|", "^", "~", "->",
    "#version 330 core\n", "#version 450\n", "#version 100\n", "#version 99999999999\n",
    "\n#define X\n", "\n#define M(a) (a * a)\n", "\n#ifdef X\n", "\n#endif\n", "\n#if 1\n",
    "\n#else\n", "\n#undef X\n", "\n#extension GL_ARB_separate_shader_objects : enable\n",
    "\n#line 4294967295\n", "#", "##", "uniform", "in", "out", "inout", "flat", "smooth",
    "layout(location = 0)", "layout(location = 4294967296)", "layout(std140, binding = 0)",
    "for (int i = 0; i < 4; i++) {", "while (true) {", "do {", "} while (false);", "if (",
    "else", "return", "return;", "discard;", "break;", "continue;", "switch (1) {", "case 0:",
    "default:", "1e38", "1e39", "-1e38", "3.4028235e38", "1e-46", "4294967296", "2147483648",
    "-2147483649", "18446744073709551616", "0x7fffffff", "0xffffffffu", "0u", "1.0", "0.0",
    "1.", ".5", "1.0lf", "0.0 / 0.0", "void", "main", "main()", "float", "double", "int",
    "uint", "bool", "true", "false", "vec2", "vec3", "vec4", "ivec3", "bvec2", "mat3", "mat4",
    "mat4x3", "sampler2D", "samplerCube", "struct", "struct S { float a; };", "const",
    "precision highp float;", "highp", "attribute", "varying", "gl_Position", "gl_FragCoord",
    "gl_FragColor", "gl_FrontFacing", "FragColor", "Ka", "Kd", "Ks", "Ns", "normalize(",
    "dot(", "pow(", "max(", "clamp(", "reflect(", "texture(", "inverse(", "transpose(",
    "vec3(1.0)", "float[4](1.0, 2.0, 3.0, 4.0)", ".xyz", ".xxxx", ".w", "[0]", "[-1]",
    "[4294967296]", "fn", "let", "var", "var<uniform>", "var<private>", "var<storage, read>",
    "@fragment", "@vertex", "@compute @workgroup_size(1)", "@location(0)", "@location(99)",
    "@builtin(position)", "@builtin(front_facing)", "@group(0) @binding(0)", "@interpolate(flat)",
    "vec3<f32>", "vec4f", "vec3h", "f32", "f16", "i32", "u32", "array<f32, 4>", "array<f32>",
    "mat4x4<f32>", "ptr<function, f32>", "atomic<u32>", "texture_2d<f32>", "sampler", "loop {",
    "switch", "case", "default", "override", "alias", "enable f16;", "requires", "diagnostic",
    "const_assert", "bitcast<u32>(", "select(", "arrayLength(", "workgroupBarrier();", "_",
    "__", "'", "\"", "\\", "\\\n", "/*", "*/", "//", "é", "∑", "🙂", "\u{feff}", "\u{202e}",
    "\0", "\r\n", "\r", "\t", "\u{b}", "\u{c}",
];

const MULTIBYTE: &[&str] = &[
    "é",
    "ß",
    "Ж",
    "∑",
    "→",
    "中",
    "🙂",
    "\u{feff}",
    "\u{200b}",
    "\u{10ffff}",
];

/// Byte offsets at line starts, and the end.
fn line_starts(b: &[u8]) -> Vec<usize> {
    let mut v = vec![0];
    v.extend(
        b.iter()
            .enumerate()
            .filter(|(_, c)| **c == b'\n')
            .map(|(i, _)| i + 1),
    );
    if *v.last().unwrap() != b.len() {
        v.push(b.len());
    }
    v
}

/// A random line as a byte range (with its newline).
fn random_line(rng: &mut Rng, b: &[u8]) -> std::ops::Range<usize> {
    let starts = line_starts(b);
    if starts.len() < 2 {
        return 0..b.len();
    }
    let i = rng.below(starts.len() - 1);
    starts[i]..starts[i + 1]
}

fn random_range(rng: &mut Rng, b: &[u8], max: usize) -> std::ops::Range<usize> {
    if b.is_empty() {
        return 0..0;
    }
    let start = rng.below(b.len());
    let len = rng.range(1, max).min(b.len() - start);
    start..start + len
}

/// After a line that ends a statement inside a body (indented, ends with `;`): a place where a
/// statement is valid, so balanced bursts reach past the parser.
fn statement_point(rng: &mut Rng, b: &[u8]) -> usize {
    let starts = line_starts(b);
    let candidates: Vec<usize> = starts
        .windows(2)
        .filter(|w| {
            let line = &b[w[0]..w[1]];
            let t = String::from_utf8_lossy(line);
            (t.starts_with(' ') || t.starts_with('\t')) && t.trim_end().ends_with(';')
        })
        .map(|w| w[1])
        .collect();
    if candidates.is_empty() {
        rng.below(b.len() + 1)
    } else {
        *rng.pick(&candidates)
    }
}

/// A numeric literal's byte range (`1.0`, `0.5`, `2`), if the text has one.
fn random_number(rng: &mut Rng, b: &[u8]) -> Option<std::ops::Range<usize>> {
    let mut found = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts_word = i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts_word && b[i].is_ascii_digit() {
            let s = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                i += 1;
            }
            if i >= b.len() || !(b[i].is_ascii_alphabetic() || b[i] == b'_') {
                found.push(s..i);
            }
        }
        i += 1;
    }
    if found.is_empty() {
        None
    } else {
        Some(rng.pick(&found).clone())
    }
}

fn splice(b: &mut Vec<u8>, at: usize, bytes: &[u8]) {
    let at = at.min(b.len());
    b.splice(at..at, bytes.iter().copied());
}

/// Applies one operator; returns its name for the summary.
fn mutate_once(rng: &mut Rng, b: &mut Vec<u8>, wgsl: bool, donors: &[&[u8]]) -> &'static str {
    match rng.below(100) {
        0..=9 => {
            let r = random_range(rng, b, 64);
            b.drain(r);
            "delete-bytes"
        }
        10..=15 => {
            let r = random_range(rng, b, 64);
            let copy = b[r.clone()].to_vec();
            splice(b, r.end, &copy);
            "duplicate-bytes"
        }
        16..=20 => {
            let x = random_range(rng, b, 32);
            let y = random_range(rng, b, 32);
            let (x, y) = if x.start <= y.start { (x, y) } else { (y, x) };
            if x.end <= y.start {
                let (xs, ys) = (b[x.clone()].to_vec(), b[y.clone()].to_vec());
                b.splice(y, xs);
                b.splice(x, ys);
            }
            "swap-bytes"
        }
        21..=28 => {
            let r = random_line(rng, b);
            b.drain(r);
            "delete-line"
        }
        29..=33 => {
            let r = random_line(rng, b);
            let copy = b[r.clone()].to_vec();
            splice(b, r.end, &copy);
            "duplicate-line"
        }
        34..=38 => {
            let x = random_line(rng, b);
            let y = random_line(rng, b);
            let (x, y) = if x.start <= y.start { (x, y) } else { (y, x) };
            if x.end <= y.start {
                let (xs, ys) = (b[x.clone()].to_vec(), b[y.clone()].to_vec());
                b.splice(y, xs);
                b.splice(x, ys);
            }
            "swap-lines"
        }
        39..=60 => {
            let n = rng.range(1, 4);
            let mut ins = String::new();
            for _ in 0..n {
                ins.push(' ');
                ins.push_str(rng.pick::<&str>(TOKENS));
            }
            ins.push(' ');
            let at = rng.below(b.len() + 1);
            splice(b, at, ins.as_bytes());
            "insert-tokens"
        }
        61..=65 => {
            // A number replaced by an extreme one.
            if let Some(r) = random_number(rng, b) {
                let big = *rng.pick(&[
                    "4294967296",
                    "2147483648",
                    "18446744073709551616",
                    "1e38",
                    "1e39",
                    "3.4e38",
                    "0.0",
                    "-0",
                    "99999999999999999999.0",
                    "1e-45",
                ]);
                b.splice(r, big.bytes());
            }
            "extreme-number"
        }
        66..=70 => {
            // Unbalanced nesting burst at a random place.
            let n = *rng.pick(&[3000, 3000, 3000, 10_001]);
            let c = *rng.pick(b"({[");
            let at = rng.below(b.len() + 1);
            splice(b, at, &vec![c; n]);
            "nesting-burst"
        }
        71..=74 => {
            // Balanced nesting where a statement goes: blocks, or a parenthesised expression.
            let n = *rng.pick(&[3000, 3000, 9_000]);
            let at = statement_point(rng, b);
            let mut s = String::new();
            if rng.chance(50) {
                s.push_str(&"{".repeat(n));
                s.push_str(&"}".repeat(n));
            } else if wgsl {
                let _ = write!(s, "_ = {}1.0{};", "(".repeat(n), ")".repeat(n));
            } else {
                let _ = write!(s, "float zz = {}1.0{};", "(".repeat(n), ")".repeat(n));
            }
            s.push('\n');
            splice(b, at, s.as_bytes());
            "balanced-nesting"
        }
        75..=78 => {
            // A literal replaced by a long `+` chain (20,000 terms; sometimes past the guard).
            let n = *rng.pick(&[20_000, 20_000, 61_000]);
            if let Some(r) = random_number(rng, b) {
                let lit = String::from_utf8_lossy(&b[r.clone()]).into_owned();
                let mut s = String::with_capacity(n * (lit.len() + 3) + 2);
                s.push('(');
                for i in 0..n {
                    if i > 0 {
                        s.push_str(" + ");
                    }
                    s.push_str(&lit);
                }
                s.push(')');
                b.splice(r, s.into_bytes());
            } else {
                let at = rng.below(b.len() + 1);
                splice(b, at, " + 1".repeat(n).as_bytes());
            }
            "plus-chain"
        }
        79..=82 => {
            let at = rng.below(b.len() + 1);
            let c = *rng.pick(MULTIBYTE);
            splice(b, at, c.as_bytes());
            "multibyte"
        }
        83..=84 => {
            let at = rng.below(b.len() + 1);
            splice(b, at, b"\0");
            "nul"
        }
        85..=86 => {
            splice(b, 0, "\u{feff}".as_bytes());
            "bom"
        }
        87..=89 => {
            let mut out = Vec::with_capacity(b.len() + b.len() / 20);
            for &c in b.iter() {
                if c == b'\n' {
                    out.push(b'\r');
                }
                out.push(c);
            }
            *b = out;
            "crlf"
        }
        90..=91 => {
            // Invalid UTF-8: a lone continuation byte, an overlong form or a cut sequence.
            let at = rng.below(b.len() + 1);
            let bad: &[u8] = rng.pick::<&[u8]>(&[b"\x80", b"\xc0\xaf", b"\xe2\x82", b"\xff"]);
            splice(b, at, bad);
            "invalid-utf8"
        }
        _ => {
            // Lines of another fixture spliced in.
            let donor = *rng.pick(donors);
            let starts = line_starts(donor);
            if starts.len() >= 2 {
                let from = rng.below(starts.len() - 1);
                let to = (from + rng.range(1, 6)).min(starts.len() - 1);
                let lines = donor[starts[from]..starts[to]].to_vec();
                let at = *rng.pick(&line_starts(b));
                splice(b, at, &lines);
            }
            "splice-lines"
        }
    }
}

struct Mutant {
    index: usize,
    origin: String,
    /// The mutated file's name, and the operators applied to it.
    target: String,
    ops: Vec<&'static str>,
    files: Vec<(String, Vec<u8>)>,
}

fn make_mutant(seed: u64, index: usize, fixtures: &[Fixture], donors: &[&[u8]]) -> Mutant {
    let mut rng = Rng::new(seed ^ (index as u64).wrapping_mul(0xd1b5_4a32_d192_ed03));
    let fixture = rng.pick(fixtures);
    let mut files = fixture.files.clone();
    let k = rng.below(files.len());
    let wgsl = files[k].0.ends_with(".wgsl");
    let n_ops = *rng.pick(&[1, 1, 1, 2, 2, 3]);
    let mut ops = Vec::new();
    for _ in 0..n_ops {
        ops.push(mutate_once(&mut rng, &mut files[k].1, wgsl, donors));
    }
    Mutant {
        index,
        origin: fixture.origin.clone(),
        target: files[k].0.clone(),
        ops,
        files,
    }
}

// ---------------------------------------------------------------------------------------------
// Running the tool.

/// What one run of the tool did.
struct Run {
    args: Vec<String>,
    /// `None`: killed by a signal (or by the watchdog).
    code: Option<i32>,
    signal: Option<i32>,
    timed_out: bool,
    limit: Duration,
    stdout: Vec<u8>,
    stderr: Vec<u8>,
    elapsed: Duration,
}

impl Run {
    fn command_line(&self) -> String {
        let mut s = bin().to_string();
        for a in &self.args {
            s.push(' ');
            s.push_str(a);
        }
        s
    }
}

/// Runs the binary with `args` in `dir`, stdout and stderr to files there (no pipe can fill up),
/// killing it at `limit`.
fn run_tool(dir: &Path, tag: &str, args: &[String], limit: Duration) -> Run {
    let out_path = dir.join(format!("{tag}.stdout"));
    let err_path = dir.join(format!("{tag}.stderr"));
    let stdout = std::fs::File::create(&out_path).expect("stdout file");
    let stderr = std::fs::File::create(&err_path).expect("stderr file");
    let start = Instant::now();
    let mut child = Command::new(bin())
        .args(args)
        .env("NO_COLOR", "1")
        .env_remove("SHADECHECK_BACKTRACE")
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(stderr)
        .spawn()
        .expect("spawn shadecheck");
    let mut timed_out = false;
    let mut pause = Duration::from_micros(200);
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status;
        }
        if start.elapsed() > limit {
            timed_out = true;
            let _ = child.kill();
            break child.wait().expect("wait after kill");
        }
        std::thread::sleep(pause);
        pause = (pause * 2).min(Duration::from_millis(5));
    };
    let elapsed = start.elapsed();
    let stdout = std::fs::read(&out_path).unwrap_or_default();
    let stderr = std::fs::read(&err_path).unwrap_or_default();
    let _ = std::fs::remove_file(&out_path);
    let _ = std::fs::remove_file(&err_path);
    Run {
        args: args.to_vec(),
        code: status.code(),
        signal: status.signal(),
        timed_out,
        limit,
        stdout,
        stderr,
        elapsed,
    }
}

/// Phrases that only a crash or an escaped panic prints.
const PANIC_MARKERS: &[&str] = &[
    "internal error",
    "panicked at",
    "has overflowed its stack",
    "fatal runtime error",
    "RUST_BACKTRACE",
    "stack backtrace",
];

fn excerpt(b: &[u8]) -> String {
    let s = String::from_utf8_lossy(b);
    let s = s.trim();
    if s.chars().count() > 600 {
        format!("{}...", s.chars().take(600).collect::<String>())
    } else {
        s.to_string()
    }
}

/// The problems with one run (empty: a clean answer). `json`: JSON was asked for on stdout.
/// Adds the diagnostic codes it saw to `codes`.
fn judge(run: &Run, json: bool, codes: &mut Vec<String>) -> Vec<String> {
    let mut problems = Vec::new();
    if run.timed_out {
        problems.push(format!(
            "did not finish within {} s (killed)",
            run.limit.as_secs()
        ));
        return problems;
    }
    if let Some(sig) = run.signal {
        problems.push(format!(
            "killed by signal {sig}{}; stderr: {}",
            if sig == 6 {
                " (SIGABRT: a stack overflow or an abort)"
            } else {
                ""
            },
            excerpt(&run.stderr)
        ));
        return problems;
    }
    let code = run.code.unwrap_or(-1);
    if !(0..=2).contains(&code) {
        problems.push(format!("exit code {code}"));
    }
    let stderr = String::from_utf8_lossy(&run.stderr);
    for m in PANIC_MARKERS {
        if stderr.contains(m) {
            problems.push(format!("stderr says `{m}`: {}", excerpt(&run.stderr)));
        }
    }
    if json {
        if code == 2 && run.stdout.iter().all(u8::is_ascii_whitespace) {
            if stderr.trim().is_empty() {
                problems.push("exit 2 with neither JSON nor an error message".into());
            }
        } else {
            match serde_json::from_slice::<serde_json::Value>(&run.stdout) {
                Err(e) => problems.push(format!(
                    "stdout is not JSON ({e}): {}",
                    excerpt(&run.stdout)
                )),
                Ok(v) => match v["diagnostics"].as_array() {
                    None => problems.push("JSON without a `diagnostics` array".into()),
                    Some(list) => {
                        let mut errors = 0;
                        for d in list {
                            let c = d["code"].as_str();
                            let sev = d["severity"].as_str();
                            match (c, sev) {
                                (Some(c), Some(sev)) => {
                                    codes.push(c.to_string());
                                    if sev == "error" {
                                        errors += 1;
                                    }
                                }
                                _ => problems
                                    .push(format!("a diagnostic without code/severity: {d}")),
                            }
                        }
                        let first = args_first(run);
                        // check and reflect: exit 1 exactly when there is an error.
                        if (first == "check" || first == "reflect")
                            && code < 2
                            && (code == 1) != (errors > 0)
                        {
                            problems.push(format!("exit {code} with {errors} error diagnostic(s)"));
                        }
                    }
                },
            }
        }
    } else if code != 0 && stderr.trim().is_empty() {
        problems.push(format!("exit {code} without a message on stderr"));
    }
    problems
}

/// A short name for the kind of failure, for grouping.
fn classify(run: &Run, first_problem: &str) -> String {
    let stderr = String::from_utf8_lossy(&run.stderr);
    if run.timed_out {
        "timeout".into()
    } else if stderr.contains("overflowed its stack") {
        "stack overflow".into()
    } else if let Some(sig) = run.signal {
        format!("signal {sig}")
    } else if let Some(m) = PANIC_MARKERS.iter().find(|m| stderr.contains(**m)) {
        format!("`{m}`")
    } else {
        first_problem.chars().take(48).collect()
    }
}

fn args_first(run: &Run) -> &str {
    run.args.first().map(String::as_str).unwrap_or("")
}

/// The commands run on each mutant (a folder holding its files).
fn commands(dir: &Path, with_spv: bool) -> Vec<(&'static str, Vec<String>, bool)> {
    let d = dir.display().to_string();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let mut v = vec![
        (
            "check",
            s(&["check", "--format", "json", "--color", "never", &d]),
            true,
        ),
        (
            "lint",
            s(&[
                "lint", "--static", "--format", "json", "--color", "never", &d,
            ]),
            true,
        ),
        ("reflect", s(&["reflect", "--format", "json", &d]), true),
        ("wgsl", s(&["transpile", "--to", "wgsl", &d]), false),
    ];
    if with_spv {
        let out = dir.join("spv-out").display().to_string();
        v.push((
            "spv",
            s(&["transpile", "--to", "spv", "-o", &out, &d]),
            false,
        ));
    }
    v
}

struct Failure {
    /// What kind of failure, for grouping (`lint: stack overflow`).
    class: String,
    /// The mutated file's size, to show the smallest of each class.
    size: usize,
    mutant: PathBuf,
    origin: String,
    ops: String,
    command: String,
    problems: Vec<String>,
}

#[derive(Default)]
struct Tally {
    runs: usize,
    /// `(command, exit)` -> count; exit "signal"/"timeout" for the others.
    exits: BTreeMap<(String, String), usize>,
    codes: BTreeMap<String, usize>,
    ops: BTreeMap<&'static str, usize>,
    slowest: Vec<(Duration, String)>,
    /// Programs that passed `check` but that a transpile refused (a back-end limit, not a crash).
    transpile_refused_after_check: Vec<String>,
    failures: Vec<Failure>,
}

#[test]
fn mutants_get_clean_answers() {
    let seed: u64 = env_or("SHADECHECK_FUZZ_SEED", DEFAULT_SEED);
    let count: usize = env_or("SHADECHECK_FUZZ_MUTANTS", DEFAULT_MUTANTS);
    let jobs: usize = env_or("SHADECHECK_FUZZ_JOBS", 2usize).max(1);
    let keep_all = std::env::var_os("SHADECHECK_FUZZ_KEEP").is_some();
    let fixtures = collect_fixtures();
    assert!(
        fixtures.len() > 100,
        "found only {} fixture programs",
        fixtures.len()
    );
    let donors: Vec<&[u8]> = fixtures
        .iter()
        .flat_map(|f| f.files.iter().map(|(_, b)| b.as_slice()))
        .collect();
    let base = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-mutants");
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).expect("mutant folder");

    let started = Instant::now();
    let next = AtomicUsize::new(0);
    let tally = Mutex::new(Tally::default());
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= count {
                    break;
                }
                let m = make_mutant(seed, i, &fixtures, &donors);
                let dir = base.join(format!("m{:05}", m.index));
                std::fs::create_dir_all(&dir).expect("mutant dir");
                for (name, bytes) in &m.files {
                    std::fs::write(dir.join(name), bytes).expect("write mutant");
                }
                let mut runs = Vec::new();
                for (tag, args, json) in commands(&dir, i.is_multiple_of(4)) {
                    let run = run_tool(&dir, tag, &args, RUN_LIMIT);
                    let mut codes = Vec::new();
                    let mut problems = judge(&run, json, &mut codes);
                    if tag == "spv" && run.code == Some(0) {
                        // One output goes to the file `-o` names, several into that folder.
                        let out = dir.join("spv-out");
                        let spv: Vec<PathBuf> = if out.is_file() {
                            vec![out]
                        } else {
                            std::fs::read_dir(&out)
                                .map(|r| r.filter_map(|e| e.ok().map(|e| e.path())).collect())
                                .unwrap_or_default()
                        };
                        if spv.is_empty() {
                            problems.push("exit 0 but no .spv written".into());
                        }
                        for p in spv {
                            let b = std::fs::read(&p).unwrap_or_default();
                            if b.len() < 20 || b[..4] != 0x0723_0203u32.to_le_bytes() {
                                problems.push(format!("{} is not SPIR-V", p.display()));
                            }
                        }
                    }
                    runs.push((tag, run, codes, problems));
                }
                let check_clean = runs
                    .iter()
                    .any(|(t, r, _, _)| *t == "check" && r.code == Some(0));
                let mut t = tally.lock().unwrap();
                for op in &m.ops {
                    *t.ops.entry(op).or_default() += 1;
                }
                let mut failed = false;
                for (tag, run, codes, problems) in runs {
                    t.runs += 1;
                    let exit = if run.timed_out {
                        "timeout".to_string()
                    } else {
                        run.code.map_or("signal".into(), |c| c.to_string())
                    };
                    *t.exits.entry((tag.to_string(), exit)).or_default() += 1;
                    for c in codes {
                        *t.codes.entry(c).or_default() += 1;
                    }
                    t.slowest.push((run.elapsed, run.command_line()));
                    t.slowest.sort_by_key(|s| std::cmp::Reverse(s.0));
                    t.slowest.truncate(5);
                    if check_clean && (tag == "wgsl" || tag == "spv") && run.code == Some(1) {
                        t.transpile_refused_after_check.push(format!(
                            "{} ({}): {}",
                            run.command_line(),
                            m.origin,
                            excerpt(&run.stderr).lines().next().unwrap_or("")
                        ));
                    }
                    if !problems.is_empty() {
                        failed = true;
                        let class = format!("{tag}: {}", classify(&run, &problems[0]));
                        let size = m
                            .files
                            .iter()
                            .find(|f| f.0 == m.target)
                            .map_or(0, |f| f.1.len());
                        t.failures.push(Failure {
                            class,
                            size,
                            mutant: dir.join(&m.target),
                            origin: m.origin.clone(),
                            ops: m.ops.join(", "),
                            command: run.command_line(),
                            problems,
                        });
                    }
                }
                drop(t);
                if !failed && !keep_all {
                    let _ = std::fs::remove_dir_all(&dir);
                }
            });
        }
    });
    let t = tally.into_inner().unwrap();
    let wall = started.elapsed();

    let mut summary = String::new();
    let _ = writeln!(
        summary,
        "fuzz: seed {seed:#x}, {count} mutants of {} fixture programs, {} runs on {jobs} threads in {:.1} s",
        fixtures.len(),
        t.runs,
        wall.as_secs_f64()
    );
    let _ = writeln!(
        summary,
        "operators: {}",
        t.ops
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut by_cmd: BTreeMap<&str, Vec<String>> = BTreeMap::new();
    for ((cmd, exit), n) in &t.exits {
        by_cmd
            .entry(cmd)
            .or_default()
            .push(format!("exit {exit}: {n}"));
    }
    for (cmd, v) in by_cmd {
        let _ = writeln!(summary, "  {cmd:8} {}", v.join(", "));
    }
    let mut codes: Vec<_> = t.codes.iter().collect();
    codes.sort_by(|a, b| b.1.cmp(a.1));
    let _ = writeln!(
        summary,
        "diagnostic codes: {}",
        codes
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for (d, cmd) in &t.slowest {
        let _ = writeln!(summary, "slow: {:.2} s  {cmd}", d.as_secs_f64());
    }
    if !t.transpile_refused_after_check.is_empty() {
        let _ = writeln!(
            summary,
            "{} transpile(s) refused a program that `check` passed (exit 1, a diagnostic), e.g.:",
            t.transpile_refused_after_check.len()
        );
        for l in t.transpile_refused_after_check.iter().take(5) {
            let _ = writeln!(summary, "  {l}");
        }
    }
    println!("{summary}");

    if !t.failures.is_empty() {
        let mut report = format!(
            "{} failing run(s); the mutants are kept under {}\n",
            t.failures.len(),
            base.display()
        );
        // Each kind of failure once, with its smallest mutant; rare kinds first.
        let mut classes: BTreeMap<&str, Vec<&Failure>> = BTreeMap::new();
        for f in &t.failures {
            classes.entry(&f.class).or_default().push(f);
        }
        let mut classes: Vec<_> = classes.into_iter().collect();
        classes.sort_by_key(|(_, v)| v.len());
        for (class, v) in &classes {
            let smallest = v.iter().min_by_key(|f| f.size).unwrap();
            let _ = writeln!(
                report,
                "  {:4} x {class}; smallest: {} ({} bytes)",
                v.len(),
                smallest.mutant.display(),
                smallest.size
            );
        }
        let mut shown: Vec<&Failure> = Vec::new();
        for round in 0..25 {
            for (_, v) in &classes {
                let mut by_size = v.clone();
                by_size.sort_by_key(|f| f.size);
                if let Some(f) = by_size.get(round) {
                    if shown.len() < 25 {
                        shown.push(f);
                    }
                }
            }
        }
        for f in shown {
            let _ = writeln!(
                report,
                "\n- mutant {} (from {}, operators: {})\n  $ {}\n  {}",
                f.mutant.display(),
                f.origin,
                f.ops,
                f.command,
                f.problems.join("\n  ")
            );
        }
        panic!("{report}");
    }
    let _ = std::fs::remove_dir_all(&base);
}

// ---------------------------------------------------------------------------------------------
// The fixed deep inputs of issue 16.

fn frag(body: &str) -> String {
    format!(
        "#version 330 core\n\nin vec3 iNormalView;\nuniform vec3 Kd;\nout vec4 FragColor;\n\n\
         void main()\n{{\n    vec3 N = normalize(iNormalView);\n    float x = N.z;\n{body}\n    \
         FragColor = vec4(Kd * x, 1.0);\n}}\n"
    )
}

fn deep_case(name: &str) -> (String, String) {
    match name {
        "blocks_4200" => (
            "shader.fs".into(),
            frag(&format!(
                "{}    x = x * 0.5;\n{}",
                "{\n".repeat(4200),
                "}\n".repeat(4200)
            )),
        ),
        "ifs_2230" => (
            "shader.fs".into(),
            frag(&format!(
                "{}    x = x * 0.5;\n{}",
                "if (x > 0.0) {\n".repeat(2230),
                "}\n".repeat(2230)
            )),
        ),
        "parens_5400" => (
            "shader.fs".into(),
            frag(&format!(
                "    x = {}x{};",
                "(".repeat(5400),
                ")".repeat(5400)
            )),
        ),
        "plus_chain_glsl_6200" => (
            "shader.fs".into(),
            frag(&format!("    x = {};", vec!["x"; 6200].join(" + "))),
        ),
        "plus_chain_wgsl_15000" => (
            "shader.wgsl".into(),
            format!(
                "@group(0) @binding(0) var<uniform> kd: vec3<f32>;\n\n\
                 @fragment\nfn main(@location(0) n: vec3<f32>) -> @location(0) vec4<f32> {{\n    \
                 let x = normalize(n).z;\n    let y = {};\n    return vec4<f32>(kd * y, 1.0);\n}}\n",
                vec!["x"; 15000].join(" + ")
            ),
        ),
        _ => unreachable!(),
    }
}

fn nested_fors(n: usize) -> String {
    let mut body = String::new();
    for i in 0..n {
        let _ = writeln!(
            body,
            "{}for (int i{i} = 0; i{i} < 4; i{i}++) {{",
            "    ".repeat(i + 1)
        );
    }
    let _ = writeln!(body, "{}x = x * 0.99 + 0.001;", "    ".repeat(n + 1));
    for i in (0..n).rev() {
        let _ = writeln!(body, "{}}}", "    ".repeat(i + 1));
    }
    frag(&body)
}

fn case_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("fuzz-deep")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn deep_inputs_from_issue_16() {
    let mut failures = Vec::new();
    for name in [
        "blocks_4200",
        "ifs_2230",
        "parens_5400",
        "plus_chain_glsl_6200",
        "plus_chain_wgsl_15000",
    ] {
        let dir = case_dir(name);
        let (file, text) = deep_case(name);
        std::fs::write(dir.join(&file), &text).unwrap();
        let mut line = format!("{name:22} ({:6} bytes):", text.len());
        for (tag, args, json) in commands(&dir, true) {
            let run = run_tool(&dir, tag, &args, RUN_LIMIT);
            let mut codes = Vec::new();
            let mut problems = judge(&run, json, &mut codes);
            if codes.iter().any(|c| c == "internal") {
                problems.push("an `internal` diagnostic (a caught panic)".into());
            }
            let _ = write!(
                line,
                "  {tag} exit {} {:.2} s{}",
                run.code.map_or("signal".into(), |c| c.to_string()),
                run.elapsed.as_secs_f64(),
                if codes.is_empty() {
                    String::new()
                } else {
                    format!(" [{}]", codes.join(","))
                }
            );
            if !problems.is_empty() {
                failures.push(format!(
                    "{name}: $ {}\n  {}",
                    run.command_line(),
                    problems.join("\n  ")
                ));
            }
        }
        println!("{line}");
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn nested_for_loops_lint_quickly() {
    // Loose bound for a debug build under a parallel test run; release takes well under 1 s.
    let bound = Duration::from_secs(10);
    let mut failures = Vec::new();
    for n in [8, 20] {
        let dir = case_dir(&format!("for_{n}"));
        std::fs::write(dir.join("shader.fs"), nested_fors(n)).unwrap();
        let (_, args, _) = commands(&dir, false).swap_remove(1);
        let run = run_tool(&dir, "lint", &args, bound + Duration::from_secs(5));
        let mut codes = Vec::new();
        let mut problems = judge(&run, true, &mut codes);
        if run.elapsed > bound {
            problems.push(format!(
                "lint --static took {:.2} s (bound {} s)",
                run.elapsed.as_secs_f64(),
                bound.as_secs()
            ));
        }
        println!(
            "{n} nested for loops: lint --static exit {} in {:.3} s [{}]",
            run.code.map_or("signal".into(), |c| c.to_string()),
            run.elapsed.as_secs_f64(),
            codes.join(",")
        );
        if !problems.is_empty() {
            failures.push(format!(
                "$ {}\n  {}",
                run.command_line(),
                problems.join("\n  ")
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
