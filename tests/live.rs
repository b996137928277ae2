//! The authoring loop end to end: `watch` reacting to saves, `preview` driven in headless
//! Chromium through ChromeDriver (WebDriver: real key presses and clicks), `inspect` on the
//! command line, and the preview server refusing what it must refuse.
//!
//! Every wait is bounded; a program is a scratch copy of a shipped shader, so edits never touch
//! the repository.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::{json, Value};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A scratch copy of the shipped per-fragment Phong shader.
fn phong_copy(name: &str) -> PathBuf {
    let dir = common::scratch_dir(name);
    for f in ["phong.vs", "phong.fs"] {
        std::fs::copy(root().join("shaders/glsl/phong").join(f), dir.join(f)).unwrap();
    }
    dir
}

/// Kills the child when dropped, so a failing assertion leaves no process behind.
struct Guard(Child);
impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A child's stdout lines, as they come.
fn lines_of(child: &mut Child) -> mpsc::Receiver<String> {
    lines(child.stdout.take().expect("piped stdout"))
}

/// A reader's lines, as they come.
fn lines(out: impl Read + Send + 'static) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    rx
}

/// Waits (at most `limit`) for a line containing `needle`; returns everything read until then.
fn wait_line(rx: &mpsc::Receiver<String>, needle: &str, limit: Duration) -> Vec<String> {
    let end = Instant::now() + limit;
    let mut seen = Vec::new();
    loop {
        let left = end.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(l) => {
                let hit = l.contains(needle);
                seen.push(l);
                if hit {
                    return seen;
                }
            }
            Err(_) => panic!(
                "no line with {needle:?} within {limit:?}; got:\n{}",
                seen.join("\n")
            ),
        }
    }
}

fn wait_until(what: &str, limit: Duration, mut f: impl FnMut() -> bool) {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if f() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("timed out after {limit:?} waiting for {what}");
}

/// Rewrites a file as an editor does: a temporary file renamed over it.
fn save(path: &Path, text: &str) {
    let tmp = path.with_extension("swp~");
    std::fs::write(&tmp, text).unwrap();
    std::fs::rename(&tmp, path).unwrap();
}

#[test]
fn watch_rerenders_on_save_and_keeps_the_last_good_image() {
    let dir = phong_copy("live-watch");
    let out = common::scratch_dir("live-watch-out").join("preview.png");
    let mut child = Command::new(common::bin())
        .args(["watch"])
        .arg(&dir)
        .arg("-o")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let rx = lines_of(&mut child);
    let _g = Guard(child);
    let first = wait_line(&rx, "wrote", Duration::from_secs(60));
    assert!(
        first
            .iter()
            .any(|l| l.contains("render") && l.contains("ms")),
        "{first:?}"
    );
    let a = std::fs::read(&out).unwrap();

    // A valid edit: no ambient term. A new image within a bounded time.
    let fs = dir.join("phong.fs");
    let text = std::fs::read_to_string(&fs).unwrap();
    let edited = text.replace("vec3 color = Ka * ambientLight;", "vec3 color = vec3(0.0);");
    assert_ne!(edited, text);
    let t = Instant::now();
    save(&fs, &edited);
    wait_line(&rx, "wrote", Duration::from_secs(30));
    let reacted = t.elapsed();
    let b = std::fs::read(&out).unwrap();
    assert_ne!(a, b, "the preview did not change after the edit");

    // A broken save: the errors, and the image kept.
    let broken = edited.replace(
        "vec3 V = normalize(-iPosView);",
        "vec3 V = normalize(-iPosView)",
    );
    save(&fs, &broken);
    let shown = wait_line(&rx, "keeps the last good image", Duration::from_secs(30));
    let all = shown.join("\n");
    assert!(all.contains("error"), "{all}");
    assert!(
        all.contains("phong.fs:45"),
        "the error points at the student's line:\n{all}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        b,
        "a broken save replaced the image"
    );
    // And back.
    save(&fs, &edited);
    wait_line(&rx, "wrote", Duration::from_secs(30));
    println!("watch reacted to a save in {reacted:?}");
}

#[test]
fn inspect_renders_a_line_and_reads_a_pixel_against_the_reference() {
    let out = common::scratch_dir("live-inspect").join("n.png");
    let o = common::run(&[
        "inspect",
        "shaders/glsl/phong",
        "--line",
        "44",
        "--format",
        "json",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["site"]["name"], "N");
    assert_eq!(v["site"]["components"], 3);
    // A unit normal facing the camera: components within [-1, 1], z mostly towards the viewer.
    for i in 0..3 {
        let (lo, hi) = (v["min"][i].as_f64().unwrap(), v["max"][i].as_f64().unwrap());
        assert!(
            (-1.001..=1.001).contains(&lo) && (-1.001..=1.001).contains(&hi),
            "{v}"
        );
    }
    assert!(v["max"][2].as_f64().unwrap() > 0.99, "{v}");
    let img = image::open(&out).unwrap().into_rgb8();
    let centre = img.get_pixel(img.width() / 2, img.height() / 2);
    // N at the centre is about (0, 0, 1): RGB 0.5 + 0.5 N = (128, 128, 255).
    assert!(
        centre[2] > 240 && (110..150).contains(&centre[0]),
        "{centre:?}"
    );

    // Not every line holds a value.
    let o = common::run(&["inspect", "shaders/glsl/phong", "--line", "2"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("assigns no float value"));

    // A pixel: every quantity found by name matches the exact reference within tolerance.
    let o = common::run(&[
        "inspect",
        "shaders/glsl/phong",
        "--pixel",
        "300,200",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p: Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = p["shader"].as_array().unwrap();
    for class in ["normal", "to-viewer", "to-light", "color", "diffuse"] {
        let r = rows
            .iter()
            .find(|r| r["class"] == class)
            .unwrap_or_else(|| panic!("no {class} in {p:#}"));
        assert!(r["error"].as_f64().unwrap() < 0.02, "{class}: {r:#}");
    }
    // The view-space shader matches the view-space reference.
    let n = rows.iter().find(|r| r["class"] == "normal").unwrap();
    assert_eq!(n["reference_what"], "N, view space");

    // Gouraud: a vertex-stage value comes through an added varying, interpolated.
    let o = common::run(&[
        "inspect",
        "shaders/glsl/gouraud_phong",
        "--in",
        "vertex",
        "--line",
        "55",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["site"]["name"], "vsNormal");
    assert_eq!(v["site"]["stage"], "vertex");
    assert!(v["max"][2].as_f64().unwrap() > 0.99, "{v}");
    let o = common::run(&[
        "inspect",
        "shaders/glsl/gouraud_phong",
        "--pixel",
        "300,200",
        "--format",
        "json",
    ]);
    let p: Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = p["shader"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["class"] == "normal")
        .unwrap_or_else(|| panic!("no N in {p:#}"));
    assert_eq!(n["site"]["stage"], "vertex");
    assert!(n["error"].as_f64().unwrap() < 0.02, "{n:#}");

    // WGSL: `let` bindings are inspectable too.
    let o = common::run(&["inspect", "shaders/wgsl/phong.wgsl"]);
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains(" v in shade"));
}

// ---- the preview server ---------------------------------------------------------------------

struct Preview {
    _child: Guard,
    port: u16,
    stdout: mpsc::Receiver<String>,
    /// The server's stderr lines (a `rebuilt: ...` line per rebuild shown).
    stderr: mpsc::Receiver<String>,
}

fn start_preview(dir: &Path) -> Preview {
    start_preview_with(dir, &[])
}

fn start_preview_with(dir: &Path, env: &[(&str, &str)]) -> Preview {
    let mut child = Command::new(common::bin())
        .arg("preview")
        .arg(dir)
        .args(["--port", "0"])
        .envs(env.iter().copied())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let rx = lines_of(&mut child);
    let stderr = lines(child.stderr.take().expect("piped stderr"));
    let first = wait_line(&rx, "http://127.0.0.1:", Duration::from_secs(60));
    let line = first.last().unwrap();
    let port: u16 = line
        .split("http://127.0.0.1:")
        .nth(1)
        .and_then(|r| r.split('/').next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line:?}"));
    Preview {
        _child: Guard(child),
        port,
        stdout: rx,
        stderr,
    }
}

/// One raw request; the status code of the answer (0 when the server closed without one).
fn raw(port: u16, request: &[u8]) -> u16 {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(15))).unwrap();
    let _ = s.write_all(request);
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let text = String::from_utf8_lossy(&out);
    text.split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0)
}

/// `GET /state`: how long the answer took, and the state.
fn timed_state(port: u16) -> (Duration, Value) {
    let t = Instant::now();
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(15))).unwrap();
    s.write_all(format!("GET /state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n").as_bytes())
        .unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).unwrap();
    let took = t.elapsed();
    let text = String::from_utf8(out).unwrap();
    let (head, body) = text.split_once("\r\n\r\n").expect("an HTTP answer");
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    (took, serde_json::from_str(body).unwrap())
}

fn get(port: u16, path: &str) -> u16 {
    raw(
        port,
        format!("GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n").as_bytes(),
    )
}

#[test]
fn preview_serves_only_its_own_page_and_refuses_bad_requests() {
    let dir = phong_copy("live-safety");
    let before: Vec<Vec<u8>> = ["phong.vs", "phong.fs"]
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap())
        .collect();
    let pv = start_preview(&dir);
    let port = pv.port;
    assert_eq!(get(port, "/"), 200);
    assert_eq!(get(port, "/state"), 200);
    assert_eq!(get(port, "/image/main.png"), 200);
    // Nothing else, and no way out of the routes.
    assert_eq!(get(port, "/phong.fs"), 404);
    assert_eq!(get(port, "/etc/passwd"), 404);
    assert_eq!(get(port, "/../Cargo.toml"), 400);
    assert_eq!(get(port, "/image/../../phong.fs"), 400);
    assert_eq!(get(port, "/%2e%2e/Cargo.toml"), 400);
    assert_eq!(get(port, "/%2E%2E%2fCargo.toml"), 400);
    assert_eq!(get(port, "/image/..%5cphong.fs"), 400);
    assert_eq!(get(port, "/pixel?x=abc"), 400);
    // Methods, hosts.
    assert_eq!(
        raw(
            port,
            format!("PUT /state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n").as_bytes()
        ),
        405
    );
    assert_eq!(
        raw(port, b"GET /state HTTP/1.1\r\nHost: evil.example\r\n\r\n"),
        403
    );
    assert_eq!(raw(port, b"GET /state HTTP/1.1\r\n\r\n"), 403);
    // Host names in any case, with this server's port; exactly one Host.
    let with_host = |host: &str| {
        raw(
            port,
            format!("GET /state HTTP/1.1\r\nHost: {host}\r\n\r\n").as_bytes(),
        )
    };
    assert_eq!(with_host(&format!("localhost:{port}")), 200);
    assert_eq!(with_host(&format!("LOCALHOST:{port}")), 200);
    assert_eq!(with_host(&format!("LocalHost:{port}")), 200);
    assert_eq!(with_host("localhost"), 403);
    assert_eq!(
        with_host(&format!("localhost:{}", port.wrapping_add(1))),
        403
    );
    assert_eq!(with_host(&format!("evil.example:{port}")), 403);
    assert_eq!(
        raw(
            port,
            format!(
                "GET /state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nHost: 127.0.0.1:{port}\r\n\r\n"
            )
            .as_bytes()
        ),
        400
    );
    assert_eq!(
        raw(
            port,
            format!("GET /state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nhost: evil.example\r\n\r\n")
                .as_bytes()
        ),
        400
    );
    // Malformed and huge.
    assert_eq!(raw(port, b"HELLO\r\n\r\n"), 400);
    assert_eq!(raw(port, b"GET / HTTP/1.1\r\nHost\r\n\r\n"), 400);
    let long = format!(
        "GET /{} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n",
        "a".repeat(100_000)
    );
    assert_eq!(raw(port, long.as_bytes()), 414);
    // The request line's limit holds however the head arrives: 2 KiB passes, a byte more and
    // 2-4 KiB (which fit in two reads with the rest of the head) are 414.
    let line_of = |len: usize| {
        let fixed = "GET /state? HTTP/1.1".len();
        let line = format!("GET /state?{} HTTP/1.1", "q".repeat(len - fixed));
        assert_eq!(line.len(), len);
        raw(
            port,
            format!("{line}\r\nHost: 127.0.0.1:{port}\r\n\r\n").as_bytes(),
        )
    };
    assert_eq!(line_of(2048), 200);
    assert_eq!(line_of(2049), 414);
    assert_eq!(line_of(3000), 414);
    assert_eq!(line_of(4000), 414);
    let mut many = format!("GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n");
    for i in 0..200 {
        many.push_str(&format!("X-{i}: {i}\r\n"));
    }
    many.push_str("\r\n");
    assert_eq!(raw(port, many.as_bytes()), 431);
    let big_head = format!(
        "GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nX-Big: {}\r\n\r\n",
        "b".repeat(40_000)
    );
    assert_eq!(raw(port, big_head.as_bytes()), 431);
    // Just over 16 KiB (in the last read with its end) is over too.
    let just_over = format!(
        "GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nX-Big: {}\r\n\r\n",
        "b".repeat(16 * 1024)
    );
    assert_eq!(raw(port, just_over.as_bytes()), 431);
    let post = |body: &str, length: Option<usize>| {
        let len = length.map_or(String::new(), |l| format!("Content-Length: {l}\r\n"));
        raw(
            port,
            format!("POST /control HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n{len}\r\n{body}")
                .as_bytes(),
        )
    };
    assert_eq!(post("{}", None), 411);
    assert_eq!(post("", Some(10_000_000)), 413);
    assert_eq!(post("not json", Some(8)), 400);
    assert_eq!(post(r#"{"key":"F13"}"#, Some(13)), 400);
    assert_eq!(post(r#"{"ka":0.25}"#, Some(11)), 200);
    // A POST from a page elsewhere (its Origin) is refused; the page's own origin, in any case,
    // and tools that send none are not.
    let post_from = |origin: &str| {
        raw(
            port,
            format!(
                "POST /control HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nOrigin: {origin}\r\nContent-Length: 11\r\n\r\n{{\"ka\":0.25}}"
            )
            .as_bytes(),
        )
    };
    assert_eq!(post_from("http://evil.example"), 403);
    assert_eq!(post_from(&format!("http://evil.example:{port}")), 403);
    assert_eq!(post_from("null"), 403);
    assert_eq!(post_from(&format!("https://127.0.0.1:{port}")), 403);
    assert_eq!(
        post_from(&format!("http://127.0.0.1:{}", port.wrapping_add(1))),
        403
    );
    assert_eq!(post_from(&format!("http://127.0.0.1:{port}")), 200);
    assert_eq!(post_from(&format!("http://localhost:{port}")), 200);
    assert_eq!(post_from(&format!("HTTP://LOCALHOST:{port}")), 200);
    // Still serving, and the student's files untouched.
    assert_eq!(get(port, "/state"), 200);
    for (f, b) in ["phong.vs", "phong.fs"].iter().zip(&before) {
        assert_eq!(&std::fs::read(dir.join(f)).unwrap(), b, "{f} changed");
    }
    let entries = std::fs::read_dir(&dir).unwrap().count();
    assert_eq!(entries, 2, "the preview wrote into the program's folder");
    drop(pv.stdout);
}

#[test]
fn preview_answers_while_a_slow_rebuild_runs_and_shows_the_newest_save() {
    // Nothing real is reliably slow (deeply nested loops lint in milliseconds now), so the
    // server's test hook holds each rebuild after a save open for this long, after it read the
    // files, as a slow lint would. Each answer must come well inside the hold (a quarter of it,
    // loose for a loaded CI machine: a server that waited for the rebuild would take the whole
    // hold); the slowest is printed (tens of milliseconds here, the target is 100 ms).
    let hold = Duration::from_millis(2000);
    let dir = phong_copy("live-slow-rebuild");
    let pv = start_preview_with(
        &dir,
        &[(
            "SHADECHECK_TEST_REBUILD_DELAY_MS",
            &hold.as_millis().to_string(),
        )],
    );
    let port = pv.port;
    let (_, s0) = timed_state(port);
    let v0 = s0["version"].as_u64().unwrap();
    let fs = dir.join("phong.fs");
    let text = std::fs::read_to_string(&fs).unwrap();
    let marked = |n: u32| format!("{text}\n// save {n}\n");
    let shown = |s: &Value| -> Option<u32> {
        (1..=3).find(|n| {
            s["files"].as_array().unwrap().iter().any(|f| {
                f["lines"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|l| l == &json!(format!("// save {n}")))
            })
        })
    };
    let start = Instant::now();
    save(&fs, &marked(1));
    // The first rebuild has read save 1 (60 ms to settle) and is held open; two more saves
    // arrive during it.
    std::thread::sleep(Duration::from_millis(500));
    save(&fs, &marked(2));
    std::thread::sleep(Duration::from_millis(100));
    save(&fs, &marked(3));
    let mut worst = Duration::ZERO;
    let mut seen = Vec::new();
    let mut answers = 0;
    let end = start + Duration::from_secs(30);
    let last = loop {
        let (took, s) = timed_state(port);
        answers += 1;
        worst = worst.max(took);
        assert!(
            took < hold / 4,
            "/state took {took:?} at {:?} after the first save",
            start.elapsed()
        );
        if let Some(n) = shown(&s) {
            if seen.last() != Some(&n) {
                seen.push(n);
            }
        }
        if seen.last() == Some(&3) && s["build"]["ok"] == json!(true) {
            break s;
        }
        assert!(
            Instant::now() < end,
            "save 3 not shown within 30 s; shown: {seen:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    // A rebuild takes the hold at least, so the polls above ran during both.
    assert!(start.elapsed() >= hold * 2, "{:?}", start.elapsed());
    assert!(last["version"].as_u64().unwrap() > v0);
    assert_eq!(last["has_image"], json!(true));
    // Saves 2 and 3 came during the first rebuild: only the newest was built next.
    assert!(!seen.contains(&2), "save 2 was shown: {seen:?}");
    // And no rebuild shows over it later (one more hold and a render to be sure).
    let after = Instant::now() + hold + Duration::from_millis(1500);
    while Instant::now() < after {
        let (took, s) = timed_state(port);
        answers += 1;
        worst = worst.max(took);
        assert!(took < hold / 4, "/state took {took:?}");
        assert_eq!(
            shown(&s),
            Some(3),
            "an older save was shown over the newest"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let rebuilt: Vec<String> = pv
        .stderr
        .try_iter()
        .filter(|l| l.contains("rebuilt"))
        .collect();
    assert_eq!(rebuilt.len(), 2, "three saves, two rebuilds: {rebuilt:?}");
    println!(
        "/state during and after slow rebuilds: {answers} answers, slowest {worst:?}; shown {seen:?}"
    );
}

// ---- headless Chromium through ChromeDriver ---------------------------------------------------

/// The phong shader with `depth` levels of `wrap(i)` ... `}` around the line that writes the
/// colour.
fn phong_nested(text: &str, depth: usize, wrap: impl Fn(usize) -> String) -> String {
    let line = text
        .lines()
        .find(|l| l.contains("FragColor ="))
        .expect("phong.fs writes FragColor");
    let open: String = (0..depth).map(&wrap).collect();
    text.replacen(line, &format!("{open}{line}\n{}", "}\n".repeat(depth)), 1)
}

#[test]
fn preview_survives_saves_of_deep_nesting_and_nested_loops() {
    // Issue 16: 781 nested blocks aborted the server (a small rebuild stack) and 9 nested `for`
    // loops left it at 100% CPU. Each save below must be rebuilt and shown, with `/state`
    // answering throughout, and the server must still show the restored file afterwards.
    let dir = phong_copy("live-hostile-saves");
    let pv = start_preview(&dir);
    let port = pv.port;
    let fs = dir.join("phong.fs");
    let text = std::fs::read_to_string(&fs).unwrap();
    let cases = [
        (
            "9 nested for loops",
            phong_nested(&text, 9, |i| {
                format!("for (int i{i} = 0; i{i} < 2; i{i}++) {{\n")
            }),
            true,
        ),
        (
            "4200 nested blocks",
            phong_nested(&text, 4200, |_| "{\n".into()),
            true,
        ),
        (
            "12000 nested blocks (over the depth limit)",
            phong_nested(&text, 12000, |_| "{\n".into()),
            false,
        ),
        ("the file restored", text.clone(), true),
    ];
    for (what, body, ok) in cases {
        let (_, before) = timed_state(port);
        let v = before["version"].as_u64().unwrap();
        save(&fs, &body);
        let mut last = Value::Null;
        wait_until(what, Duration::from_secs(60), || {
            let (_, s) = timed_state(port);
            let done = s["version"].as_u64().unwrap() > v;
            last = s;
            done
        });
        assert_eq!(last["build"]["ok"], json!(ok), "{what}: {last}");
    }
    // The server thread that rebuilt these is alive: no internal error was reported.
    let errors: Vec<String> = pv
        .stderr
        .try_iter()
        .filter(|l| l.contains("internal error"))
        .collect();
    assert!(errors.is_empty(), "{errors:?}");
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn chromium() -> &'static str {
    for c in [
        "/usr/bin/chromium",
        "/usr/bin/chromium-browser",
        "/usr/bin/google-chrome",
    ] {
        if Path::new(c).exists() {
            return c;
        }
    }
    panic!("headless Chromium is needed by this test; install it with `apt-get install -y chromium chromium-driver` (or run scripts/setup.sh)")
}

struct Driver {
    _child: Guard,
    base: String,
    session: String,
}

impl Driver {
    fn start() -> Driver {
        let browser = chromium();
        let port = free_port();
        let child = Command::new("chromedriver")
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| {
                panic!("chromedriver is needed by this test ({e}); install it with `apt-get install -y chromium-driver`")
            });
        let guard = Guard(child);
        let base = format!("http://127.0.0.1:{port}");
        wait_until("chromedriver to start", Duration::from_secs(30), || {
            ureq::get(&format!("{base}/status")).call().is_ok()
        });
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": browser,
                "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                         "--window-size=1400,1000", "--force-device-scale-factor=1"]
            }
        }}});
        let v: Value = ureq::post(&format!("{base}/session"))
            .send_json(&caps)
            .expect("a WebDriver session")
            .body_mut()
            .read_json()
            .unwrap();
        let session = v["value"]["sessionId"].as_str().unwrap().to_string();
        Driver {
            _child: guard,
            base,
            session,
        }
    }
    fn post(&self, path: &str, body: Value) -> Value {
        let url = format!("{}/session/{}{path}", self.base, self.session);
        let mut r = ureq::post(&url)
            .config()
            .http_status_as_error(false)
            .build()
            .send_json(&body)
            .unwrap();
        let v: Value = r.body_mut().read_json().unwrap();
        assert!(
            v["value"].get("error").is_none(),
            "WebDriver {path}: {}",
            v["value"]
        );
        v["value"].clone()
    }
    fn js(&self, script: &str) -> Value {
        self.post("/execute/sync", json!({"script": script, "args": []}))
    }
    fn element(&self, css: &str) -> String {
        let v = self.post("/element", json!({"using": "css selector", "value": css}));
        v.as_object()
            .and_then(|o| o.values().next())
            .and_then(Value::as_str)
            .unwrap()
            .to_string()
    }
    fn click(&self, css: &str) {
        let e = self.element(css);
        self.post(&format!("/element/{e}/click"), json!({}));
    }
    fn key(&self, key: &str) {
        self.post(
            "/actions",
            json!({"actions": [{"type": "key", "id": "keyboard", "actions": [
                {"type": "keyDown", "value": key}, {"type": "keyUp", "value": key}]}]}),
        );
    }
    /// A real mouse click at an offset from the element's centre.
    fn click_at(&self, css: &str, dx: i64, dy: i64) {
        let e = self.element(css);
        self.post(
            "/actions",
            json!({"actions": [{"type": "pointer", "id": "mouse", "parameters": {"pointerType": "mouse"}, "actions": [
                {"type": "pointerMove", "origin": {"element-6066-11e4-a52e-4f735466cecf": e}, "x": dx, "y": dy},
                {"type": "pointerDown", "button": 0}, {"type": "pointerUp", "button": 0}]}]}),
        );
    }
    fn screenshot(&self) -> Vec<u8> {
        let url = format!("{}/session/{}/screenshot", self.base, self.session);
        let v: Value = ureq::get(&url)
            .call()
            .unwrap()
            .body_mut()
            .read_json()
            .unwrap();
        use base64::Engine;
        base64::engine::general_purpose::STANDARD
            .decode(v["value"].as_str().unwrap())
            .unwrap()
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = ureq::delete(&format!("{}/session/{}", self.base, self.session)).call();
    }
}

fn image_bytes(port: u16) -> Vec<u8> {
    ureq::get(&format!("http://127.0.0.1:{port}/image/main.png"))
        .call()
        .unwrap()
        .body_mut()
        .read_to_vec()
        .unwrap()
}

#[test]
fn preview_page_in_headless_chromium() {
    let dir = phong_copy("live-chromium");
    let pv = start_preview(&dir);
    let port = pv.port;
    let d = Driver::start();
    d.post("/url", json!({"url": format!("http://127.0.0.1:{port}/")}));
    let limit = Duration::from_secs(30);
    wait_until("the render to load", limit, || {
        d.js("const i = document.getElementById('main'); return i.complete && i.naturalWidth > 0;")
            == json!(true)
    });
    assert_eq!(
        d.js("return document.getElementById('main').naturalWidth;"),
        json!(512)
    );
    assert!(d
        .js("return document.getElementById('status').textContent;")
        .as_str()
        .unwrap()
        .starts_with("ok"));

    // The lecture's arrow keys: ArrowLeft moves the point light by -0.1 in x and re-renders.
    let x0 = d.js("return state.point_light[0];").as_f64().unwrap();
    let img0 = image_bytes(port);
    d.key("\u{E012}"); // ArrowLeft
    wait_until("the light to move", limit, || {
        d.js("return state.point_light[0];")
            .as_f64()
            .is_some_and(|x| (x - (x0 - 0.1)).abs() < 1e-4)
    });
    wait_until("the image to change", limit, || image_bytes(port) != img0);
    wait_until("the page to show the new image", limit, || {
        d.js("const i = document.getElementById('main'); return i.complete && i.src.endsWith('v=' + state.version);")
            == json!(true)
    });
    let moved = image_bytes(port);

    // A broken save: the error under its line, the last good image kept.
    let fs = dir.join("phong.fs");
    let good = std::fs::read_to_string(&fs).unwrap();
    save(
        &fs,
        &good.replace(
            "vec3 V = normalize(-iPosView);",
            "vec3 V = normalize(-iPosView)",
        ),
    );
    wait_until("the error to show", limit, || {
        d.js("return document.querySelector('.diag.error') !== null;") == json!(true)
    });
    assert_eq!(
        d.js("return document.querySelector('.diag.error').dataset.line;"),
        json!("45")
    );
    assert_eq!(
        d.js("return document.querySelector('.line.has-error').dataset.line;"),
        json!("45")
    );
    assert!(d
        .js("return document.getElementById('status').textContent;")
        .as_str()
        .unwrap()
        .contains("last good image"));
    assert_eq!(image_bytes(port), moved, "a broken save replaced the image");
    assert_eq!(
        d.js("return document.getElementById('main').naturalWidth > 0;"),
        json!(true)
    );
    save(&fs, &good);
    wait_until("the error to clear", limit, || {
        d.js("return document.querySelector('.diag.error') === null && state.build.ok;")
            == json!(true)
    });

    // Pick line 44 (`vec3 N = normalize(iNormalView);`): the image becomes N.
    let before = image_bytes(port);
    d.click(".line.inspectable[data-stage='fragment'][data-line='44'] .ln");
    wait_until("line 44 to be inspected", limit, || {
        d.js("return state.build.inspect ? state.build.inspect.site.line : null;") == json!(44)
    });
    wait_until("the N image", limit, || image_bytes(port) != before);
    let n_img = image::load_from_memory(&image_bytes(port))
        .unwrap()
        .into_rgb8();
    let c = n_img.get_pixel(256, 256);
    assert!(
        c[2] > 240 && (110..150).contains(&c[0]),
        "N at the centre: {c:?}"
    );
    assert!(d
        .js("return document.getElementById('inspect-info').textContent;")
        .as_str()
        .unwrap()
        .contains("fragment line 44 (N)"));

    // Click a pixel above the centre: the shader's N, V, L and colour there match the reference.
    d.click_at("#main", 0, -60);
    wait_until("the pixel table", Duration::from_secs(60), || {
        d.js("return document.querySelectorAll('#pixel tr[data-class]').length;")
            .as_u64()
            .is_some_and(|n| n >= 4)
    });
    let rows = d.js(
        "return [...document.querySelectorAll('#pixel tr[data-class]')].map(r => [r.dataset.class, Number(r.dataset.error)]);",
    );
    for class in ["normal", "to-viewer", "to-light", "color"] {
        let e = rows
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r[0] == class)
            .and_then(|r| r[1].as_f64())
            .unwrap_or_else(|| panic!("no {class} row in {rows}"));
        assert!(e < 0.02, "{class}: difference {e} ({rows})");
    }

    // The split view: the shipped Gouraud shader beside the program.
    let e = d.element("#split-mode");
    d.post(&format!("/element/{e}/click"), json!({}));
    d.js("const s = document.getElementById('split-mode'); s.value = 'gouraud'; s.dispatchEvent(new Event('change'));");
    wait_until("the split image", limit, || {
        d.js("const i = document.getElementById('split'); return state.has_split && i.complete && i.naturalWidth > 0;")
            == json!(true)
    });

    // Back to the colour; the screenshot the README shows.
    d.click("#clear-inspect");
    wait_until("the colour again", limit, || {
        d.js("return state.controls.inspect === null && state.build.inspect === null;")
            == json!(true)
    });
    d.click_at("#main", 40, -40);
    wait_until("the pixel table again", Duration::from_secs(60), || {
        d.js("return document.querySelectorAll('#pixel tr[data-class]').length;")
            .as_u64()
            .is_some_and(|n| n >= 4)
    });
    d.js("window.scrollTo(0, 0); document.getElementById('source').scrollTop = 560;");
    let shot = d.screenshot();
    let img = image::load_from_memory(&shot).unwrap().into_rgb8();
    assert!(img.width() >= 1000 && img.height() >= 700);
    let distinct: std::collections::HashSet<[u8; 3]> =
        img.pixels().step_by(97).map(|p| p.0).collect();
    assert!(distinct.len() > 50, "the screenshot looks blank");
    // Cargo's scratch folder for tests, wherever the target directory is (CARGO_TARGET_DIR).
    let target = Path::new(env!("CARGO_TARGET_TMPDIR")).join("preview-screenshot.png");
    std::fs::write(&target, &shot).unwrap();
    if std::env::var_os("SHADECHECK_UPDATE_SCREENSHOT").is_some() {
        std::fs::write(root().join("docs/preview.png"), &shot).unwrap();
    }
    assert_eq!(
        std::fs::read_to_string(&fs).unwrap(),
        good,
        "the page changed the student's file"
    );
    drop(pv.stdout);
}
