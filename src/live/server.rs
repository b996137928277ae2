//! The local preview server: the page, its state, the images, control changes and a stream of
//! updates (server-sent events), for one [`Session`].
//!
//! In: a session and a port. Out: HTTP/1.1 on `127.0.0.1` only, one thread per connection,
//! requests parsed by `httparse`, `Connection: close` except for the event stream.
//!
//! Rules (safety): only these routes exist: `GET /`, `/state`, `/events`, `/image/main.png`,
//! `/image/split.png`, `/pixel?x=X&y=Y` and `POST /control`; anything else is 404, other methods
//! 405. A path holding `..` (also percent-encoded) is 400. The request head is limited to 16 KiB
//! and 64 headers (431), the request line to 2 KiB (414), a body to 4 KiB (413, and 411 without a
//! length); a malformed request is 400, and so are two `Host` headers; a `Host` other than this
//! server's, `127.0.0.1:PORT` or `localhost:PORT` in any case (DNS rebinding), is 403, and so is
//! a POST whose `Origin` is not `http://` and one of those (a page elsewhere posting here); a
//! connection that sends nothing for 10 s is closed. The server reads the program's files and
//! never writes them; nothing it serves comes from the file system except through the session.
//!
//! Rules (liveness): the session's lock is held only to read it or to swap a finished result in;
//! rebuilds and renders run without it, so every route answers while a slow save is rebuilt. Of
//! several saves during one rebuild only the newest is built next, and a rebuild is never shown
//! over a newer one. A panic in any of the server's threads is reported on stderr (and as a 500
//! to a request that caused it); the thread goes on.

use std::any::Any;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

use super::watch::Watcher;
use super::{Compiled, Control, Rendered, Session, LIGHT_STEP};

pub(crate) const MAX_HEAD: usize = 16 * 1024;
pub(crate) const MAX_REQUEST_LINE: usize = 2048;
pub(crate) const MAX_BODY: usize = 4096;
pub(crate) const MAX_HEADERS: usize = 64;

/// Test hook: each rebuild after a save, once it has read the files, sleeps this many
/// milliseconds (as a slow check or lint would take), so a test can hold a rebuild open and show
/// that the server answers meanwhile and drops stale saves (nothing real is reliably slow).
pub(crate) const TEST_REBUILD_DELAY_ENV: &str = "SHADECHECK_TEST_REBUILD_DELAY_MS";

static PAGE: &str = include_str!("../../assets/preview.html");

/// A lock that a panicking holder did not leave unusable (every holder leaves it consistent).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// What every thread shares. The session is the state shown; it is locked only to read it or to
/// swap a finished result in, never while loading, checking, linting or rendering.
struct Shared {
    session: Mutex<Session>,
    /// The version shown, for the event streams to wait on.
    version: Mutex<u64>,
    changed: Condvar,
    /// Saves the watcher has seen (a count), for the rebuild thread.
    saves: Mutex<u64>,
    saved: Condvar,
    /// The render thread's inbox.
    work: Mutex<Work>,
    work_ready: Condvar,
}

#[derive(Default)]
struct Work {
    /// The newest finished rebuild not yet shown, with the save count it read the files after.
    compiled: Option<(u64, Compiled)>,
    /// The controls changed since the render thread last read them.
    controls: bool,
}

impl Shared {
    fn bump(&self, v: u64) {
        let mut cur = lock(&self.version);
        *cur = v;
        self.changed.notify_all();
    }
    fn session(&self) -> MutexGuard<'_, Session> {
        lock(&self.session)
    }
    fn controls_changed(&self) {
        lock(&self.work).controls = true;
        self.work_ready.notify_all();
    }
}

/// The text of a panic's payload.
fn panic_text(p: &(dyn Any + Send)) -> String {
    crate::diagnostics::panic_message(p).unwrap_or_else(|| "a panic without a message".to_string())
}

/// Says on stderr that something inside the server went wrong. The one place the library
/// prints: the server's threads run until the process ends, with no caller to hand an error to,
/// and the binary's panic hook leaves panics caught here to this report.
#[allow(clippy::print_stderr)]
fn report_internal_error(what: &str, msg: &str) {
    eprintln!("preview: internal error in the {what}: {msg}");
}

/// Runs `f`; a panic is reported on stderr (with where it happened, when the binary's hook
/// recorded it) and returned as its text.
fn guarded<R>(what: &str, f: impl FnOnce() -> R) -> Result<R, String> {
    crate::diagnostics::panics::catch(f).map_err(|p| {
        report_internal_error(what, &p.to_string());
        p.message
    })
}

/// Runs `f` on a thread with the pipeline's stack (naga's back ends recurse once per nesting
/// level of the student's code); a panic comes back as its text, reported on stderr.
fn on_pipeline_stack<R: Send>(what: &str, f: impl FnOnce() -> R + Send) -> Result<R, String> {
    std::thread::scope(|scope| {
        let spawned = std::thread::Builder::new()
            .name(what.to_string())
            .stack_size(crate::source::guard::STACK_BYTES)
            .spawn_scoped(scope, || guarded(what, f));
        match spawned {
            Ok(h) => h.join().unwrap_or_else(|p| Err(panic_text(&*p))),
            Err(e) => {
                let msg = format!("cannot start a thread: {e}");
                report_internal_error(what, &msg);
                Err(msg)
            }
        }
    })
}

pub struct Server {
    listener: TcpListener,
    addr: SocketAddr,
    shared: Arc<Shared>,
    program: std::path::PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error("cannot listen on 127.0.0.1:{port}: {source}")]
    Bind {
        port: u16,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Watch(#[from] super::watch::WatchError),
    #[error("cannot start the {name} thread: {source}")]
    Thread {
        name: &'static str,
        #[source]
        source: std::io::Error,
    },
}

impl Server {
    /// Listens on `127.0.0.1:port` (0: any free port).
    pub fn bind(
        session: Session,
        program: &std::path::Path,
        port: u16,
    ) -> Result<Server, ServerError> {
        let listener = TcpListener::bind(("127.0.0.1", port))
            .map_err(|source| ServerError::Bind { port, source })?;
        let addr = listener
            .local_addr()
            .map_err(|source| ServerError::Bind { port, source })?;
        let version = session.build().version;
        Ok(Server {
            listener,
            addr,
            shared: Arc::new(Shared {
                session: Mutex::new(session),
                version: Mutex::new(version),
                changed: Condvar::new(),
                saves: Mutex::new(0),
                saved: Condvar::new(),
                work: Mutex::new(Work::default()),
                work_ready: Condvar::new(),
            }),
            program: program.to_path_buf(),
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Serves until the process ends: rebuilds on every save, answers every connection.
    ///
    /// Three threads besides the connections': the watcher counts saves; the rebuild thread
    /// loads, checks and lints the files after the newest save (saves during a rebuild make one
    /// more rebuild, of the files as they are then); the render thread draws the newest rebuild
    /// or the newest controls and swaps the result into the session. `on_rebuild` sees the
    /// session after each rebuild is shown.
    pub fn run(self, on_rebuild: impl Fn(&Session) + Send + 'static) -> Result<(), ServerError> {
        let watcher = Watcher::new(&self.program)?;
        let compiler = self.shared.session().compiler();
        let delay = std::env::var(TEST_REBUILD_DELAY_ENV)
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .map(Duration::from_millis);
        let thread = |name: &'static str, big: bool| {
            let b = std::thread::Builder::new().name(name.into());
            // Rebuilds parse the student's file and renders lower it through naga's back ends:
            // the stack the depth guard's limits are sized for.
            if big {
                b.stack_size(crate::source::guard::STACK_BYTES)
            } else {
                b
            }
        };
        let spawned = |name: &'static str, r: std::io::Result<_>| {
            r.map(drop)
                .map_err(|source| ServerError::Thread { name, source })
        };
        let shared = Arc::clone(&self.shared);
        spawned(
            "watch",
            thread("watch", false).spawn(move || watch_saves(&watcher, &shared)),
        )?;
        let shared = Arc::clone(&self.shared);
        spawned(
            "rebuild",
            thread("rebuild", true).spawn(move || {
                let mut built = 0;
                loop {
                    rebuild_next(&compiler, delay, &shared, &mut built);
                }
            }),
        )?;
        let shared = Arc::clone(&self.shared);
        spawned(
            "render",
            thread("render", true).spawn(move || {
                let mut shown = 0;
                loop {
                    render_next(&shared, &mut shown, &on_rebuild);
                }
            }),
        )?;
        for stream in self.listener.incoming() {
            let Ok(stream) = stream else { continue };
            let shared = Arc::clone(&self.shared);
            let addr = self.addr;
            std::thread::spawn(move || serve(stream, |s| handle(s, &shared, addr)));
        }
        Ok(())
    }
}

/// Counts saves until the watcher stops.
fn watch_saves(watcher: &Watcher, shared: &Shared) {
    loop {
        match guarded("file watcher", || watcher.wait(None)) {
            Ok(None) => return,
            Ok(Some(changed)) if changed.is_empty() => {}
            Ok(Some(_)) => {
                *lock(&shared.saves) += 1;
                shared.saved.notify_all();
            }
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

/// Waits for a save not yet built, rebuilds (without the session's lock) and hands the result
/// to the render thread, over any older one it has not taken yet.
fn rebuild_next(
    compiler: &super::Compiler,
    delay: Option<Duration>,
    shared: &Shared,
    built: &mut u64,
) {
    let seq = {
        let g = lock(&shared.saves);
        let g = shared
            .saved
            .wait_while(g, |n| *n == *built)
            .unwrap_or_else(|e| e.into_inner());
        *g
    };
    *built = seq;
    let c = guarded("rebuild", || compiler.compile())
        .unwrap_or_else(|msg| Compiled::internal_error(&msg));
    if let Some(d) = delay {
        std::thread::sleep(d);
    }
    let mut w = lock(&shared.work);
    if w.compiled.as_ref().is_none_or(|(s, _)| *s < seq) {
        w.compiled = Some((seq, c));
    }
    shared.work_ready.notify_all();
}

/// Waits for a finished rebuild or a control change, renders (without the session's lock) and
/// swaps the result in. A rebuild older than the one shown is dropped.
fn render_next(shared: &Shared, shown: &mut u64, on_rebuild: &impl Fn(&Session)) {
    let (compiled, controls) = {
        let g = lock(&shared.work);
        let mut g = shared
            .work_ready
            .wait_while(g, |w| w.compiled.is_none() && !w.controls)
            .unwrap_or_else(|e| e.into_inner());
        // Cleared before the controls are read below, so a change after that read renders again.
        (g.compiled.take(), std::mem::take(&mut g.controls))
    };
    let compiled = compiled.filter(|(seq, _)| *seq > *shown);
    let good = compiled.as_ref().map(|(_, c)| c).filter(|c| c.ok());
    // A good rebuild is drawn; a failed one keeps the last good program, redrawn only when the
    // controls changed.
    let job = (good.is_some() || controls).then(|| shared.session().render_job(good));
    let rendered =
        job.map(|j| guarded("render", || j.run()).unwrap_or_else(|m| Rendered::internal_error(&m)));
    if compiled.is_none() && rendered.is_none() {
        return;
    }
    let v = {
        let mut s = shared.session();
        let rebuilt = compiled.is_some();
        if let Some((seq, c)) = compiled {
            s.install(c);
            *shown = seq;
        }
        if let Some(r) = rendered {
            s.apply(r);
        }
        if rebuilt {
            let _ = guarded("rebuild report", || on_rebuild(&s));
        }
        s.build().version
    };
    shared.bump(v);
}

/// Answers one connection; a panic while answering is reported on stderr and, if the
/// connection is still open, answered 500 with its text.
fn serve(mut stream: TcpStream, f: impl FnOnce(&mut TcpStream) -> std::io::Result<()>) {
    if let Err(msg) = guarded("request handler", || f(&mut stream)) {
        let _ = write_response(
            &mut stream,
            &Response::text(500, format!("internal error: {msg}")),
        );
    }
}

struct Response {
    status: u16,
    content_type: &'static str,
    body: Vec<u8>,
}

impl Response {
    fn new(status: u16, content_type: &'static str, body: impl Into<Vec<u8>>) -> Response {
        Response {
            status,
            content_type,
            body: body.into(),
        }
    }
    fn text(status: u16, body: impl Into<String>) -> Response {
        Response::new(
            status,
            "text/plain; charset=utf-8",
            body.into().into_bytes(),
        )
    }
    fn json(v: &serde_json::Value) -> Response {
        Response::new(200, "application/json", v.to_string().into_bytes())
    }
}

fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        411 => "Length Required",
        413 => "Content Too Large",
        414 => "URI Too Long",
        431 => "Request Header Fields Too Large",
        500 => "Internal Server Error",
        _ => "Error",
    }
}

fn write_response(stream: &mut TcpStream, r: &Response) -> std::io::Result<()> {
    let head = format!(
        "HTTP/1.1 {} {}\r\nContent-Type: {}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        r.status,
        reason(r.status),
        r.content_type,
        r.body.len()
    );
    stream.write_all(head.as_bytes())?;
    stream.write_all(&r.body)?;
    stream.flush()
}

/// Reads the head (up to [`MAX_HEAD`]); `Err(response)` when the request must be refused.
fn read_head(stream: &mut TcpStream) -> Result<(Vec<u8>, usize), Response> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        if let Some(end) = find(&buf, b"\r\n\r\n") {
            // The whole head may come in one read: its limits hold however it arrived.
            let line_end = find(&buf[..end + 2], b"\r\n").unwrap_or(end);
            if line_end > MAX_REQUEST_LINE {
                return Err(Response::text(414, "request line too long"));
            }
            if end + 4 > MAX_HEAD {
                return Err(Response::text(431, "request head too large"));
            }
            return Ok((buf, end + 4));
        }
        let line_end = find(&buf, b"\r\n").unwrap_or(buf.len());
        if line_end > MAX_REQUEST_LINE {
            return Err(Response::text(414, "request line too long"));
        }
        if buf.len() > MAX_HEAD {
            return Err(Response::text(431, "request head too large"));
        }
        match stream.read(&mut chunk) {
            Ok(0) | Err(_) => return Err(Response::text(400, "incomplete request")),
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
        }
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// Whether `authority` (a `Host` value, or an origin without its scheme) names this server.
fn own_authority(authority: &str, port: u16) -> bool {
    ["127.0.0.1", "localhost"]
        .iter()
        .any(|name| authority.eq_ignore_ascii_case(&format!("{name}:{port}")))
}

/// Whether an `Origin` value is this server's own (`http://127.0.0.1:PORT`, `http://localhost:PORT`).
fn own_origin(origin: &str, port: u16) -> bool {
    match (origin.get(..7), origin.get(7..)) {
        (Some(scheme), Some(rest)) => {
            scheme.eq_ignore_ascii_case("http://") && own_authority(rest, port)
        }
        _ => false,
    }
}

fn handle(stream: &mut TcpStream, shared: &Shared, addr: SocketAddr) -> std::io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_secs(10)))?;
    stream.set_write_timeout(Some(Duration::from_secs(10)))?;
    let (buf, head_len) = match read_head(stream) {
        Ok(x) => x,
        Err(r) => return write_response(stream, &r),
    };
    let mut headers = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut req = httparse::Request::new(&mut headers);
    let parsed = req.parse(&buf[..head_len]);
    let r = match parsed {
        Ok(httparse::Status::Complete(_)) => None,
        Ok(httparse::Status::Partial) => Some(Response::text(400, "incomplete request")),
        Err(httparse::Error::TooManyHeaders) => Some(Response::text(431, "too many headers")),
        Err(e) => Some(Response::text(400, format!("malformed request: {e}"))),
    };
    if let Some(r) = r {
        return write_response(stream, &r);
    }
    let method = req.method.unwrap_or("").to_string();
    let target = req.path.unwrap_or("").to_string();
    // Every value of a header (`None` for one that is not UTF-8).
    let values = |name: &str| -> Vec<Option<&str>> {
        req.headers
            .iter()
            .filter(|h| h.name.eq_ignore_ascii_case(name))
            .map(|h| std::str::from_utf8(h.value).ok().map(str::trim))
            .collect()
    };
    let header = |name: &str| values(name).into_iter().next().flatten();
    let port = addr.port();
    // DNS rebinding: a page elsewhere that resolves its own name to 127.0.0.1 sends its Host.
    // HTTP/1.1 allows exactly one Host; two are malformed, not a choice to make.
    let hosts = values("host");
    if hosts.len() > 1 {
        return write_response(stream, &Response::text(400, "more than one Host header"));
    }
    if !hosts
        .first()
        .copied()
        .flatten()
        .is_some_and(|h| own_authority(h, port))
    {
        return write_response(stream, &Response::text(403, "unexpected Host header"));
    }
    // Cross-site requests: a page elsewhere can POST here (a form, `fetch` with `no-cors`); the
    // browser names it in `Origin`. Requests without one (curl, tools) are let through.
    if method == "POST"
        && values("origin")
            .iter()
            .any(|o| !o.is_some_and(|o| own_origin(o, port)))
    {
        return write_response(stream, &Response::text(403, "cross-origin request refused"));
    }
    let lower = target.to_ascii_lowercase();
    if !target.starts_with('/')
        || lower.contains("..")
        || lower.contains("%2e%2e")
        || lower.contains(".%2e")
        || lower.contains("%2e.")
        || target.contains('\\')
    {
        return write_response(stream, &Response::text(400, "path refused"));
    }
    let (path, query) = match target.split_once('?') {
        Some((p, q)) => (p.to_string(), q.to_string()),
        None => (target.clone(), String::new()),
    };
    let body = if method == "POST" {
        let Some(len) = header("content-length") else {
            return write_response(stream, &Response::text(411, "Content-Length required"));
        };
        let Ok(len) = len.parse::<usize>() else {
            return write_response(stream, &Response::text(400, "bad Content-Length"));
        };
        if len > MAX_BODY {
            return write_response(stream, &Response::text(413, "body too large"));
        }
        let mut body = buf[head_len..].to_vec();
        body.truncate(len);
        let mut chunk = [0u8; 1024];
        while body.len() < len {
            match stream.read(&mut chunk) {
                Ok(0) | Err(_) => {
                    return write_response(stream, &Response::text(400, "incomplete body"))
                }
                Ok(n) => body.extend_from_slice(&chunk[..n.min(len - body.len())]),
            }
        }
        body
    } else {
        Vec::new()
    };
    let r = match (method.as_str(), path.as_str()) {
        ("GET", "/") | ("GET", "/index.html") => {
            Response::new(200, "text/html; charset=utf-8", PAGE.as_bytes().to_vec())
        }
        ("GET", "/state") => Response::json(&state(&shared.session())),
        ("GET", "/image/main.png") => match shared.session().image() {
            Some(b) => Response::new(200, "image/png", b.to_vec()),
            None => Response::text(404, "no image yet"),
        },
        ("GET", "/image/split.png") => match shared.session().split_image() {
            Some(b) => Response::new(200, "image/png", b.to_vec()),
            None => Response::text(404, "no split view"),
        },
        ("GET", "/pixel") => pixel(shared, &query),
        ("GET", "/events") => return events(stream, shared),
        ("POST", "/control") => {
            let c: Result<Control, _> = serde_json::from_slice(&body);
            match c {
                Err(e) => Response::text(400, format!("bad control: {e}")),
                Ok(c) => {
                    // The control is applied at once (the page's next `/state` shows it); the
                    // render follows on the render thread, announced by an `update` event.
                    let v = {
                        let mut s = shared.session();
                        s.set_control(c)
                            .map(|()| s.build().version)
                            .map_err(|e| e.to_string())
                    };
                    match v {
                        Ok(v) => {
                            shared.controls_changed();
                            Response::json(&serde_json::json!({ "version": v }))
                        }
                        Err(e) => Response::text(400, e),
                    }
                }
            }
        }
        (
            "GET" | "POST",
            "/" | "/index.html" | "/state" | "/image/main.png" | "/image/split.png" | "/pixel"
            | "/events" | "/control",
        ) => Response::text(405, "method not allowed"),
        ("GET" | "POST", _) => Response::text(404, "not found"),
        _ => Response::text(405, "method not allowed"),
    };
    write_response(stream, &r)
}

/// The page's view of the session.
pub fn state(s: &Session) -> serde_json::Value {
    let b = s.build();
    serde_json::json!({
        "version": b.version,
        "build": b,
        "controls": s.controls,
        "point_light": s.point_light(),
        "light_step": LIGHT_STEP,
        "files": s.files(),
        "sites": s.sites(),
        "scene_lights": s.scene_lights(),
        "has_image": s.image().is_some(),
        "has_split": s.split_image().is_some(),
    })
}

fn pixel(shared: &Shared, query: &str) -> Response {
    let mut x = None;
    let mut y = None;
    for kv in query.split('&') {
        match kv.split_once('=') {
            Some(("x", v)) => x = v.parse::<u32>().ok(),
            Some(("y", v)) => y = v.parse::<u32>().ok(),
            _ => {}
        }
    }
    let (Some(x), Some(y)) = (x, y) else {
        return Response::text(400, "want /pixel?x=X&y=Y");
    };
    let job = match shared.session().pixel_job() {
        Ok(j) => j,
        Err(e) => return Response::text(400, e.to_string()),
    };
    // The quantities' renders run without the session's lock, on the pipeline's stack.
    let q = match on_pipeline_stack("pixel inspector", || job.quantities()) {
        Ok(Ok(q)) => q,
        Ok(Err(e)) => return Response::text(400, e.to_string()),
        Err(msg) => return Response::text(500, format!("internal error: {msg}")),
    };
    shared
        .session()
        .keep_quantities(job.version(), Arc::clone(&q));
    Response::json(&serde_json::to_value(job.report(&q, x, y)).unwrap_or_default())
}

/// Server-sent events: `update` with the new version on every change, a comment every 15 s.
fn events(stream: &mut TcpStream, shared: &Shared) -> std::io::Result<()> {
    stream.set_read_timeout(None)?;
    stream.write_all(
        b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: keep-alive\r\n\r\n",
    )?;
    let mut seen = *lock(&shared.version);
    stream.write_all(format!("event: update\ndata: {seen}\n\n").as_bytes())?;
    stream.flush()?;
    loop {
        let guard = lock(&shared.version);
        let (guard, timeout) = shared
            .changed
            .wait_timeout_while(guard, Duration::from_secs(15), |v| *v == seen)
            .unwrap_or_else(|e| e.into_inner());
        let now = *guard;
        drop(guard);
        if timeout.timed_out() {
            stream.write_all(b": ping\n\n")?;
        } else {
            seen = now;
            stream.write_all(format!("event: update\ndata: {seen}\n\n").as_bytes())?;
        }
        stream.flush()?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_while_answering_is_a_500_with_its_text() {
        let listener = TcpListener::bind(("127.0.0.1", 0)).unwrap();
        let addr = listener.local_addr().unwrap();
        let client = std::thread::spawn(move || {
            let mut s = TcpStream::connect(addr).unwrap();
            s.write_all(b"GET /state HTTP/1.1\r\n\r\n").unwrap();
            let mut out = String::new();
            s.read_to_string(&mut out).unwrap();
            out
        });
        let (stream, _) = listener.accept().unwrap();
        serve(stream, |s| {
            let _ = read_head(s);
            panic!("the handler broke")
        });
        let out = client.join().unwrap();
        assert!(out.starts_with("HTTP/1.1 500"), "{out}");
        assert!(out.ends_with("internal error: the handler broke"), "{out}");
    }

    #[test]
    fn panics_in_the_servers_threads_come_back_as_their_text() {
        assert_eq!(guarded("test", || 7), Ok(7));
        let n = 3;
        assert_eq!(
            guarded("test", || -> u32 { panic!("broke {n}") }),
            Err("broke 3".to_string())
        );
        assert_eq!(
            on_pipeline_stack("test", || -> u32 { panic!("broke deep") }),
            Err("broke deep".to_string())
        );
        assert_eq!(on_pipeline_stack("test", || 8), Ok(8));
    }

    #[test]
    fn own_host_and_origin() {
        assert!(own_authority("127.0.0.1:8330", 8330));
        assert!(own_authority("LocalHost:8330", 8330));
        assert!(!own_authority("localhost", 8330));
        assert!(!own_authority("localhost:8331", 8330));
        assert!(!own_authority("localhost.:8330", 8330));
        assert!(own_origin("http://localhost:8330", 8330));
        assert!(own_origin("HTTP://127.0.0.1:8330", 8330));
        assert!(!own_origin("https://localhost:8330", 8330));
        assert!(!own_origin("http://localhost:8330/", 8330));
        assert!(!own_origin("null", 8330));
        assert!(!own_origin("http://évil", 8330));
    }
}
