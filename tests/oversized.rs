//! Oversized and careless inputs of issue 16, each through the built binary: refused with a
//! clear message and the documented exit code, within 1 GiB of memory (the child's peak
//! resident set, from `wait4`) and well inside a 60 s watchdog.
//!
//! Before the caps: `mesh = "/dev/zero"` grew to 24 GB, `--sphere 8192x8192` passed 8 GB, a
//! 13000 x 13000 PNG took 2.1 GB in `compare`, a 3,000-struct chain 2.9 GB in `layout --rust`.

mod common;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const MAX_RSS_BYTES: u64 = 1 << 30;
const WATCHDOG: Duration = Duration::from_secs(60);

struct Outcome {
    code: Option<i32>,
    stderr: String,
    stdout: String,
    max_rss: u64,
}

/// Runs the binary in `dir`; its exit code, output and peak resident set size.
// The child is reaped by `wait4` (which also gives its rusage), not by `Child::wait`.
#[allow(clippy::zombie_processes)]
fn run_measured(dir: &Path, args: &[&str]) -> Outcome {
    let mut child = Command::new(common::bin())
        .args(args)
        .current_dir(dir)
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start shadecheck");
    let pid = child.id() as libc::pid_t;
    let pipe = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = r.read_to_string(&mut s);
            s
        })
    };
    let out = pipe(Box::new(child.stdout.take().unwrap()));
    let err = pipe(Box::new(child.stderr.take().unwrap()));
    let start = Instant::now();
    let mut status = 0;
    // SAFETY: all-zero is a valid `rusage`.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    loop {
        // SAFETY: `pid` is our child, not yet waited for; the pointers are to live locals.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        assert!(r == 0, "wait4 failed");
        if start.elapsed() > WATCHDOG {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{args:?} ran past {WATCHDOG:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    Outcome {
        code,
        stdout: out.join().unwrap(),
        stderr: err.join().unwrap(),
        // ru_maxrss is in KiB on Linux.
        max_rss: usage.ru_maxrss as u64 * 1024,
    }
}

fn phong() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders/glsl/phong")
}

/// A PNG with a valid signature and header claiming `w` x `h`, and almost no pixel data.
fn png_header_only(w: u32, h: u32) -> Vec<u8> {
    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend((data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend(data);
        out.extend(&body);
        out.extend(crc32(&body).to_be_bytes());
    }
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]); // 8-bit RGB
    chunk(&mut png, b"IHDR", &ihdr);
    chunk(
        &mut png,
        b"IDAT",
        &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
    );
    chunk(&mut png, b"IEND", &[]);
    png
}

#[test]
fn oversized_inputs_are_refused_clearly_within_a_gigabyte() {
    let dir = common::scratch_dir("oversized");
    let p = phong();
    let phong = p.to_str().unwrap();
    std::fs::write(dir.join("zero.toml"), "[object]\nmesh = \"/dev/zero\"\n").unwrap();
    // A 65 MiB OBJ (sparse: the test writes nothing) and a scene naming it.
    std::fs::File::create(dir.join("big.obj"))
        .unwrap()
        .set_len(65 << 20)
        .unwrap();
    std::fs::write(dir.join("big_obj.toml"), "[object]\nmesh = \"big.obj\"\n").unwrap();
    std::fs::write(dir.join("big.toml"), "# padding\n".repeat(110_000)).unwrap();
    std::fs::write(
        dir.join("lights.toml"),
        "[[light]]\nkind = \"point\"\nposition = [1, 2, 3]\n".repeat(65),
    )
    .unwrap();
    std::fs::write(dir.join("huge.png"), png_header_only(13_000, 13_000)).unwrap();
    let mut chain = String::from("#[repr(C)]\npub struct S0 { a: f32 }\n");
    for i in 1..3000 {
        chain.push_str(&format!(
            "#[repr(C)]\npub struct S{i} {{ a: S{} }}\n",
            i - 1
        ));
    }
    std::fs::write(dir.join("chain.rs"), chain).unwrap();
    std::fs::write(dir.join("huge.rs"), "// a comment\n".repeat(90_000)).unwrap();
    let mut samplers = String::from("#version 330 core\nin vec2 uv;\nout vec4 o;\n");
    for i in 0..3000 {
        samplers.push_str(&format!("uniform sampler2D t{i};\n"));
    }
    samplers.push_str("void main() { o = texture(t0, uv); }\n");
    std::fs::write(dir.join("samplers.frag"), samplers).unwrap();
    let out = run_measured(&dir, &["reference", "-o", "ref.png"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);

    // (arguments, exit code, words the message must hold)
    let cases: &[(&[&str], i32, &[&str])] = &[
        (
            &["render", "--scene", "zero.toml", phong, "-o", "a.png"],
            2,
            &["/dev/zero", "not a regular file"],
        ),
        (
            &["render", "--scene", "big_obj.toml", phong, "-o", "a.png"],
            2,
            &["big.obj", "refused"],
        ),
        (
            &["render", "--scene", "big.toml", phong, "-o", "a.png"],
            2,
            &["big.toml", "at most 1048576 bytes"],
        ),
        (
            &["render", "--sphere", "8192x8192", phong, "-o", "a.png"],
            2,
            &["--sphere", "4096", "8192x8192"],
        ),
        (
            &["render", "--sphere", "0x0", phong, "-o", "a.png"],
            2,
            &["slices", "3..=4096"],
        ),
        (
            &["render", "--sphere", "1x1", phong, "-o", "a.png"],
            2,
            &["slices", "1x1"],
        ),
        (
            &["reference", "--scene", "lights.toml", "-o", "r.png"],
            1,
            &["at most 64 lights", "lights.toml:"],
        ),
        (
            &["compare", "ref.png", "huge.png"],
            2,
            &["huge.png", "13000x13000", "refused"],
        ),
        (
            &["layout", "--rust", "huge.rs", phong],
            2,
            &["huge.rs", "refused"],
        ),
        (
            // naga's reader is quadratic in texture globals: 3,000 took 14 s.
            &["check", "samplers.frag"],
            1,
            &["3000 samplers declared", "at most 256"],
        ),
        (
            // S65 holds S64, whose chain is past the nesting limit.
            &[
                "layout",
                "--rust",
                "chain.rs",
                "--map",
                "S65=default",
                phong,
            ],
            1,
            &["cannot lay out `S65.a`", "deeper than 64 levels"],
        ),
    ];
    let mut failures = Vec::new();
    for (args, code, words) in cases {
        let out = run_measured(&dir, args);
        let text = format!("{}{}", out.stdout, out.stderr);
        let mut problems = Vec::new();
        if out.code != Some(*code) {
            problems.push(format!("exit {:?}, expected {code}", out.code));
        }
        for w in *words {
            if !text.contains(w) {
                problems.push(format!("no `{w}` in the message"));
            }
        }
        if text.contains("panicked") || text.contains("RUST_BACKTRACE") {
            problems.push("a panic".into());
        }
        if out.max_rss > MAX_RSS_BYTES {
            problems.push(format!("peak memory {} MiB", out.max_rss >> 20));
        }
        println!(
            "{:60} exit {:?}, peak {} MiB",
            args.join(" ").replace(phong, "phong"),
            out.code,
            out.max_rss >> 20
        );
        if !problems.is_empty() {
            failures.push(format!("{args:?}: {}\n{text}", problems.join("; ")));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn an_unreadable_image_is_one_message() {
    let dir = common::scratch_dir("oversized-bad-png");
    std::fs::write(dir.join("bad.png"), b"not a png at all").unwrap();
    let out = run_measured(&dir, &["reference", "-o", "ref.png"]);
    assert_eq!(out.code, Some(0));
    let out = run_measured(&dir, &["compare", "ref.png", "bad.png"]);
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    let line = out.stderr.lines().next().unwrap_or("");
    assert!(line.contains("cannot read image bad.png"), "{line}");
    // The decoder's words once, not repeated by the error chain.
    let words = line
        .split("cannot read image bad.png: ")
        .nth(1)
        .unwrap_or("");
    assert!(!words.is_empty(), "{line}");
    assert_eq!(line.matches(words).count(), 1, "{line}");
    let first = words.split(':').next().unwrap();
    assert_eq!(line.matches(first).count(), 1, "repeated: {line}");
}
