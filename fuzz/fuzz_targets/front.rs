//! Arbitrary bytes through the library as `check`, `lint --static`, `reflect` and `transpile` do:
//! once as a GLSL stage (fragment, or vertex when the text writes `gl_Position`) and once as a
//! WGSL module, each written to a file and loaded by `source::load_programs` (so the encoding
//! check, the size limit and the depth guard run), built by `front::build`, link-checked by
//! `check::link`, binding-checked, reflected, linted with static evidence, transpiled to WGSL,
//! SPIR-V and GLSL 330 when valid, and the diagnostics rendered as text, JSON and SARIF.
//!
//! The pipeline runs on one long-lived thread with the CLI's 1 GiB stack (`main.rs` does the
//! same), so depth within the guard's limits is not a crash here either. A panic that escapes
//! the library, a stack overflow or a hang is a crash. naga panics that the library catches come
//! back as `internal` diagnostics: they are kept in `fuzz/internal/` (one file per distinct
//! message) and printed once; `SHADECHECK_FUZZ_STRICT=1` makes them crashes instead.

#![no_main]

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Mutex, OnceLock};

use libfuzzer_sys::fuzz_target;
use shadecheck::diagnostics::{self, Diagnostic, SourceDb};
use shadecheck::layout::{self, Provider};
use shadecheck::lint;
use shadecheck::render::Profile;
use shadecheck::source::{self, LoadOptions};
use shadecheck::transpile::{self, GlslVersion, Target};
use shadecheck::{check, front, reflect};

/// The CLI's pipeline thread stack (`shadecheck::source::guard::STACK_BYTES`).
const STACK_BYTES: usize = 1 << 30;

struct Worker {
    to: Sender<Vec<u8>>,
    back: Receiver<Result<(), String>>,
}

fn scratch() -> PathBuf {
    let shm = Path::new("/dev/shm");
    let base = if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    };
    let dir = base.join(format!("shadecheck-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

thread_local! {
    /// Where and why the last panic on this thread happened (the hook records it).
    static LAST_PANIC: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

fn worker() -> &'static Mutex<Worker> {
    static W: OnceLock<Mutex<Worker>> = OnceLock::new();
    W.get_or_init(|| {
        // libfuzzer-sys's hook aborts at every panic, before any unwinding: that would make each
        // naga panic the library catches (and reports as `internal`) a crash, unlike the CLI.
        // This hook only records the panic; one that escapes the library aborts below.
        std::panic::set_hook(Box::new(|info| {
            let at = info
                .location()
                .map(|l| format!("{}:{}", l.file(), l.line()))
                .unwrap_or_default();
            let msg = info
                .payload()
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| info.payload().downcast_ref::<String>().cloned())
                .unwrap_or_default();
            LAST_PANIC.with(|l| *l.borrow_mut() = format!("{msg} at {at}"));
        }));
        let (to, inbox) = channel::<Vec<u8>>();
        let (outbox, back) = channel();
        std::thread::Builder::new()
            .name("pipeline".into())
            .stack_size(STACK_BYTES)
            .spawn(move || {
                let dir = scratch();
                let profile = Profile::default();
                for data in inbox {
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        run_all(&dir, &profile, &data)
                    }));
                    let r = match r {
                        Ok(r) => r,
                        Err(p) => Err(format!(
                            "panic escaped the library: {} ({})",
                            panic_text(&*p),
                            LAST_PANIC.with(|l| l.borrow().clone())
                        )),
                    };
                    if outbox.send(r).is_err() {
                        break;
                    }
                }
            })
            .expect("pipeline thread");
        Mutex::new(Worker { to, back })
    })
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}

/// The input as a GLSL stage and as a WGSL module.
fn run_all(dir: &Path, profile: &Profile, data: &[u8]) -> Result<(), String> {
    let vertex = data.windows(11).any(|w| w == b"gl_Position");
    let glsl = dir.join(if vertex { "shader.vs" } else { "shader.fs" });
    let wgsl = dir.join("shader.wgsl");
    for path in [glsl, wgsl] {
        std::fs::write(&path, data).map_err(|e| format!("scratch write: {e}"))?;
        let r = run_one(&path, profile);
        let _ = std::fs::remove_file(&path);
        r?;
    }
    Ok(())
}

/// One file through what `check`, `lint --static`, `reflect` and `transpile` call.
fn run_one(path: &Path, profile: &Profile) -> Result<(), String> {
    let mut db = SourceDb::new();
    let (programs, mut diags) =
        source::load_programs(&mut db, &[path.to_path_buf()], &LoadOptions::default());
    let mut findings = Vec::new();
    for p in &programs {
        let (program, d) = front::build(&db, p);
        diags.extend(d);
        let Some(program) = program else { continue };
        diags.extend(check::link(&program));
        diags.extend(layout::binding_checks(&program, Provider::Profile(profile)));
        let _ = reflect::reflect(&program);
        findings.extend(lint::lint(
            &db,
            &program,
            profile,
            &lint::LintOptions { static_only: true },
        ));
        if !diags.iter().any(Diagnostic::is_error) {
            for target in [
                Target::Wgsl,
                Target::SpirV { flip_y: false },
                Target::Glsl(GlslVersion::Gl330),
            ] {
                if let Err(d) = transpile::transpile(&db, &program, target) {
                    diags.push(d);
                }
            }
        }
    }
    let _ = diagnostics::render_human(&db, &diags, false);
    let _ = diagnostics::to_json(&db, &diags);
    let _ = lint::sarif::to_json(&db, &diags, &findings);
    let _ = lint::sarif::to_sarif(&db, &diags, &findings);
    let _ = lint::sarif::to_human(&db, &diags, &findings, false);
    for d in diags.iter().filter(|d| d.code == "internal") {
        internal(path, d)?;
    }
    Ok(())
}

/// A caught naga panic: kept once per message, or a crash in strict mode.
fn internal(path: &Path, d: &Diagnostic) -> Result<(), String> {
    if std::env::var_os("SHADECHECK_FUZZ_STRICT").is_some() {
        return Err(format!("`internal` diagnostic: {}", d.message));
    }
    static SEEN: OnceLock<Mutex<HashSet<String>>> = OnceLock::new();
    let key: String = d.message.chars().take(300).collect();
    if SEEN
        .get_or_init(Default::default)
        .lock()
        .unwrap()
        .insert(key)
    {
        eprintln!(
            "shadecheck-fuzz: caught naga panic ({}): {}",
            path.display(),
            d.message
        );
        let keep = Path::new(env!("CARGO_MANIFEST_DIR")).join("internal");
        let _ = std::fs::create_dir_all(&keep);
        if let Ok(data) = std::fs::read(path) {
            let mut h: u64 = 0xcbf2_9ce4_8422_2325;
            for b in d.message.bytes() {
                h = (h ^ b as u64).wrapping_mul(0x100_0000_01b3);
            }
            let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("txt");
            let _ = std::fs::write(keep.join(format!("{h:016x}.{ext}")), data);
            let _ = std::fs::write(keep.join(format!("{h:016x}.txt")), &d.message);
        }
    }
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    // Over the loader's size limit, every input is the same one-line refusal.
    if data.len() as u64 > source::MAX_FILE_BYTES {
        return;
    }
    let w = worker().lock().unwrap();
    w.to.send(data.to_vec()).expect("pipeline thread is gone");
    match w.back.recv() {
        Ok(Ok(())) => {}
        Ok(Err(why)) => {
            eprintln!("shadecheck-fuzz: {why}");
            std::process::abort();
        }
        Err(_) => {
            eprintln!("shadecheck-fuzz: the pipeline thread died");
            std::process::abort();
        }
    }
});
