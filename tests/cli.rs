//! The command line's own behaviour, whatever the command: colour decided per stream
//! (`--color`, `NO_COLOR`, a terminal on stdout but a file on stderr), the exit code of a bad
//! scene file agreeing between commands, and panics nobody catches reported, not swallowed.

mod common;

use std::path::Path;
use std::process::{Command, Output, Stdio};

const ESC: &str = "\x1b[";
/// A fragment shader with a syntax error.
const BAD: &str = "fixtures/programs/syntax_error";

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Runs the CLI from the package root, NO_COLOR unset unless `envs` sets it.
fn run_env(args: &[&str], envs: &[(&str, &str)]) -> Output {
    Command::new(common::bin())
        .args(args)
        .env_remove("NO_COLOR")
        .envs(envs.iter().copied())
        .current_dir(root())
        .stdin(Stdio::null())
        .output()
        .expect("run shadecheck")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn color_always_and_never_hold_for_both_streams_and_every_command() {
    // check writes its diagnostics on stdout; transpile, roles and render on stderr.
    let cases: &[(&[&str], bool)] = &[
        (&["check", BAD], true),
        (&["transpile", "--to", "wgsl", BAD], false),
        (&["roles", BAD], false),
        (&["lint", "--static", BAD], true),
    ];
    for (args, on_stdout) in cases {
        for (flag, want) in [("always", true), ("never", false)] {
            // The flag is global: before or after the subcommand.
            let after: Vec<&str> = args.iter().copied().chain(["--color", flag]).collect();
            let before: Vec<&str> = ["--color", flag]
                .into_iter()
                .chain(args.iter().copied())
                .collect();
            for a in [after, before] {
                let o = run_env(&a, &[]);
                assert_eq!(o.status.code(), Some(1), "{a:?}: {}", text(&o.stderr));
                let (out, err) = (text(&o.stdout), text(&o.stderr));
                let (shown, other) = if *on_stdout {
                    (&out, &err)
                } else {
                    (&err, &out)
                };
                assert_eq!(shown.contains(ESC), want, "{a:?}:\n{shown}");
                assert!(
                    shown.contains("error[syntax]") || shown.contains("syntax"),
                    "{a:?}:\n{shown}"
                );
                if !want {
                    assert!(!other.contains(ESC), "{a:?}:\n{other}");
                }
            }
        }
    }
}

#[test]
fn color_auto_writes_no_escapes_into_files_or_pipes() {
    // Neither stream is a terminal here, NO_COLOR unset: no colour anywhere.
    let dir = common::scratch_dir("cli-color-auto");
    for args in [
        vec!["check", BAD],
        vec!["transpile", "--to", "wgsl", BAD],
        vec!["roles", BAD],
    ] {
        let log = dir.join("log");
        let o = Command::new(common::bin())
            .args(&args)
            .env_remove("NO_COLOR")
            .current_dir(root())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&log).unwrap())
            .output()
            .unwrap();
        let log = std::fs::read_to_string(&log).unwrap();
        assert!(!log.contains(ESC), "{args:?}: {log}");
        assert!(!text(&o.stdout).contains(ESC), "{args:?}");
        assert!(!log.is_empty(), "{args:?}");
    }
}

/// Runs the CLI with stdout on a pseudo-terminal and stderr on a pipe: (what the terminal
/// showed, stderr, exit code).
#[cfg(target_os = "linux")]
fn run_on_a_terminal(args: &[&str], envs: &[(&str, &str)]) -> (String, String, Option<i32>) {
    use std::io::Read;
    use std::os::fd::FromRawFd;
    let (mut master, mut slave) = (0, 0);
    // SAFETY: openpty writes two new descriptors; the null name, termios and winsize are allowed.
    let r = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
        )
    };
    assert_eq!(r, 0, "openpty: {}", std::io::Error::last_os_error());
    // SAFETY: both descriptors are open and owned by nothing else.
    let (mut master, slave) = unsafe {
        (
            std::fs::File::from_raw_fd(master),
            std::fs::File::from_raw_fd(slave),
        )
    };
    let mut cmd = Command::new(common::bin());
    cmd.args(args)
        .env_remove("NO_COLOR")
        .envs(envs.iter().copied())
        .current_dir(root())
        .stdin(Stdio::null())
        .stdout(slave)
        .stderr(Stdio::piped());
    let child = cmd.spawn().expect("spawn shadecheck");
    drop(cmd); // our copy of the terminal's other end: the reader sees EOF when the child exits
    let reader = std::thread::spawn(move || {
        let mut shown = Vec::new();
        let mut buf = [0u8; 4096];
        // A closed pseudo-terminal reads as EIO, not EOF.
        while let Ok(n) = master.read(&mut buf) {
            if n == 0 {
                break;
            }
            shown.extend_from_slice(&buf[..n]);
        }
        shown
    });
    let o = child.wait_with_output().expect("wait");
    let shown = reader.join().unwrap();
    (text(&shown), text(&o.stderr), o.status.code())
}

/// The bug: colour was decided by whether stdout is a terminal, and diagnostics that go to
/// stderr were coloured into `2>log`. Now each stream is asked on its own.
#[cfg(target_os = "linux")]
#[test]
fn a_terminal_on_stdout_does_not_colour_stderr() {
    for args in [
        vec!["transpile", "--to", "wgsl", BAD],
        vec!["roles", BAD],
        vec!["check", BAD],
    ] {
        let (shown, err, code) = run_on_a_terminal(&args, &[]);
        assert_eq!(code, Some(1), "{args:?}: {err}");
        assert!(!err.contains(ESC), "{args:?}: escapes on stderr:\n{err}");
        assert!(!err.is_empty() || !shown.is_empty(), "{args:?}");
    }
    // What goes to the terminal is coloured (check's diagnostics are on stdout) ...
    let (shown, _, _) = run_on_a_terminal(&["check", BAD], &[]);
    assert!(shown.contains(ESC), "{shown}");
    // ... unless NO_COLOR says otherwise, or --color never.
    let (shown, _, _) = run_on_a_terminal(&["check", BAD], &[("NO_COLOR", "1")]);
    assert!(!shown.contains(ESC), "{shown}");
    let (shown, _, _) = run_on_a_terminal(&["check", "--color", "never", BAD], &[]);
    assert!(!shown.contains(ESC), "{shown}");
    // --color always colours stderr too, terminal or not.
    let (_, err, _) = run_on_a_terminal(&["roles", "--color", "always", BAD], &[]);
    assert!(err.contains(ESC), "{err}");
}

/// The README: a scene file that cannot be read or is refused unread is exit 2, a field out of
/// range (or bad TOML) is exit 1, with its place in the file; every command that takes
/// `--scene` agrees.
#[test]
fn a_bad_scene_file_exits_alike_from_every_command() {
    let dir = common::scratch_dir("cli-bad-scene");
    std::fs::write(dir.join("width0.toml"), "[render]\nwidth = 0\n").unwrap();
    std::fs::write(dir.join("syntax.toml"), "ambient = [\n").unwrap();
    std::fs::create_dir_all(dir.join("folder.toml")).unwrap();
    let program = "shaders/glsl/phong";
    let png = dir.join("out.png");
    let png = png.to_str().unwrap();
    let sweep_out = dir.join("sweep");
    let sweep_out = sweep_out.to_str().unwrap();
    let cases = [
        ("width0.toml", 1, "render.width"),
        ("syntax.toml", 1, "ambient"),
        ("missing.toml", 2, "missing.toml"),
        ("folder.toml", 2, "not a regular file"),
    ];
    for (file, code, words) in cases {
        let scene = dir.join(file);
        let scene = scene.to_str().unwrap();
        let commands: [Vec<&str>; 4] = [
            vec![
                "sweep", program, "--scene", scene, "--out", sweep_out, "--runs", "1",
            ],
            vec!["reference", "--scene", scene, "-o", png],
            vec!["inspect", program, "--scene", scene],
            vec!["render", program, "--scene", scene],
        ];
        for args in commands {
            let o = run_env(&args, &[("NO_COLOR", "1")]);
            let err = text(&o.stderr);
            assert_eq!(o.status.code(), Some(code), "{args:?}:\n{err}");
            assert!(err.contains(words), "{args:?}:\n{err}");
        }
    }
}

/// A panic in a thread nobody catches it on (as in the preview server's threads) is said on
/// stderr with its thread and place; the silent hook used to swallow it.
#[test]
fn a_panic_in_a_thread_is_reported_with_its_place() {
    let o = run_env(
        &["check", "shaders/glsl/phong"],
        &[("SHADECHECK_TEST_THREAD_PANIC", "the test's panic")],
    );
    let err = text(&o.stderr);
    assert!(
        err.contains("internal error: thread 'test-panic' panicked at src/")
            && err.contains("the test's panic"),
        "{err}"
    );
    // The command itself goes on.
    assert_eq!(o.status.code(), Some(0), "{err}");
    // A panic the front end catches (naga's) stays a diagnostic: nothing else is printed, which
    // tests/fuzz.rs checks over its corpus.
}

/// `shadecheck` runs the commands that need no renderer itself and hands the ones that draw to
/// `shadecheck-wgpu` beside it: alone in a folder, it still checks, and a drawing command says
/// which binary is missing (exit 2) instead of failing somewhere in the renderer.
#[test]
fn the_front_binary_checks_alone_and_names_the_missing_renderer() {
    let dir = std::env::temp_dir().join(format!("shadecheck-front-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let alone = dir.join("shadecheck");
    std::fs::copy(common::bin(), &alone).unwrap();
    let run = |args: &[&str]| {
        Command::new(&alone)
            .args(args)
            .env("NO_COLOR", "1")
            .current_dir(root())
            .output()
            .expect("run the copied shadecheck")
    };
    let check = run(&["check", "shaders/glsl/phong"]);
    assert_eq!(check.status.code(), Some(0), "{}", text(&check.stderr));
    let render = run(&["render", "shaders/glsl/phong", "-o", "unused.png"]);
    let err = text(&render.stderr);
    assert_eq!(render.status.code(), Some(2), "{err}");
    assert!(
        err.contains(
            "this command draws, and runs in shadecheck-wgpu, which is not beside this binary"
        ),
        "{err}"
    );
    // Beside it (as built), the drawing commands run there: tests/render.rs and the others run
    // them through `shadecheck`.
    std::fs::remove_dir_all(&dir).unwrap();
}
