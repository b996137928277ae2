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
//! length); a malformed request is 400; a `Host` other than this server's (DNS rebinding) is 403;
//! a connection that sends nothing for 10 s is closed. The server reads the program's files and
//! never writes them; nothing it serves comes from the file system except through the session.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use super::watch::Watcher;
use super::{Control, Session, LIGHT_STEP};

pub const MAX_HEAD: usize = 16 * 1024;
pub const MAX_REQUEST_LINE: usize = 2048;
pub const MAX_BODY: usize = 4096;
pub const MAX_HEADERS: usize = 64;

static PAGE: &str = include_str!("../../assets/preview.html");

/// What every connection shares: the session and a version to wait on.
struct Shared {
    session: Mutex<Session>,
    version: Mutex<u64>,
    changed: Condvar,
}

impl Shared {
    fn bump(&self, v: u64) {
        let mut cur = self.version.lock().unwrap_or_else(|e| e.into_inner());
        *cur = v;
        self.changed.notify_all();
    }
    fn session(&self) -> std::sync::MutexGuard<'_, Session> {
        self.session.lock().unwrap_or_else(|e| e.into_inner())
    }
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
            }),
            program: program.to_path_buf(),
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Serves until the process ends: rebuilds on every save, answers every connection.
    pub fn run(self, on_rebuild: impl Fn(&Session) + Send + 'static) -> Result<(), ServerError> {
        let watcher = Watcher::new(&self.program)?;
        let shared = Arc::clone(&self.shared);
        std::thread::spawn(move || {
            while let Some(changed) = watcher.wait(None) {
                if changed.is_empty() {
                    continue;
                }
                let v = {
                    let mut s = shared.session();
                    s.rebuild();
                    on_rebuild(&s);
                    s.build().version
                };
                shared.bump(v);
            }
        });
        for stream in self.listener.incoming() {
            let Ok(stream) = stream else { continue };
            let shared = Arc::clone(&self.shared);
            let addr = self.addr;
            std::thread::spawn(move || {
                let _ = handle(stream, &shared, addr);
            });
        }
        Ok(())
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

fn handle(mut stream: TcpStream, shared: &Shared, addr: SocketAddr) -> std::io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_secs(10)))?;
    stream.set_write_timeout(Some(Duration::from_secs(10)))?;
    let (buf, head_len) = match read_head(&mut stream) {
        Ok(x) => x,
        Err(r) => return write_response(&mut stream, &r),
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
        return write_response(&mut stream, &r);
    }
    let method = req.method.unwrap_or("").to_string();
    let target = req.path.unwrap_or("").to_string();
    let header = |name: &str| {
        req.headers
            .iter()
            .find(|h| h.name.eq_ignore_ascii_case(name))
            .and_then(|h| std::str::from_utf8(h.value).ok())
            .map(str::trim)
    };
    // DNS rebinding: a page elsewhere that resolves its own name to 127.0.0.1 sends its Host.
    let host_ok = match header("host") {
        Some(h) => {
            let port = addr.port();
            h == format!("127.0.0.1:{port}") || h == format!("localhost:{port}")
        }
        None => false,
    };
    if !host_ok {
        return write_response(&mut stream, &Response::text(403, "unexpected Host header"));
    }
    let lower = target.to_ascii_lowercase();
    if !target.starts_with('/')
        || lower.contains("..")
        || lower.contains("%2e%2e")
        || lower.contains(".%2e")
        || lower.contains("%2e.")
        || target.contains('\\')
    {
        return write_response(&mut stream, &Response::text(400, "path refused"));
    }
    let (path, query) = match target.split_once('?') {
        Some((p, q)) => (p.to_string(), q.to_string()),
        None => (target.clone(), String::new()),
    };
    let body = if method == "POST" {
        let Some(len) = header("content-length") else {
            return write_response(&mut stream, &Response::text(411, "Content-Length required"));
        };
        let Ok(len) = len.parse::<usize>() else {
            return write_response(&mut stream, &Response::text(400, "bad Content-Length"));
        };
        if len > MAX_BODY {
            return write_response(&mut stream, &Response::text(413, "body too large"));
        }
        let mut body = buf[head_len..].to_vec();
        body.truncate(len);
        let mut chunk = [0u8; 1024];
        while body.len() < len {
            match stream.read(&mut chunk) {
                Ok(0) | Err(_) => {
                    return write_response(&mut stream, &Response::text(400, "incomplete body"))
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
        ("GET", "/pixel") => pixel(&mut shared.session(), &query),
        ("GET", "/events") => return events(stream, shared),
        ("POST", "/control") => {
            let c: Result<Control, _> = serde_json::from_slice(&body);
            match c {
                Err(e) => Response::text(400, format!("bad control: {e}")),
                Ok(c) => {
                    let v = {
                        let mut s = shared.session();
                        match s.control(c) {
                            Ok(()) => Ok(s.build().version),
                            Err(e) => Err(e.to_string()),
                        }
                    };
                    match v {
                        Ok(v) => {
                            shared.bump(v);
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
    write_response(&mut stream, &r)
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

fn pixel(s: &mut Session, query: &str) -> Response {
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
    match s.pixel(x, y) {
        Ok(r) => Response::json(&serde_json::to_value(r).unwrap_or_default()),
        Err(e) => Response::text(400, e.to_string()),
    }
}

/// Server-sent events: `update` with the new version on every change, a comment every 15 s.
fn events(mut stream: TcpStream, shared: &Shared) -> std::io::Result<()> {
    stream.set_read_timeout(None)?;
    stream.write_all(
        b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: keep-alive\r\n\r\n",
    )?;
    let mut seen = *shared.version.lock().unwrap_or_else(|e| e.into_inner());
    stream.write_all(format!("event: update\ndata: {seen}\n\n").as_bytes())?;
    stream.flush()?;
    loop {
        let guard = shared.version.lock().unwrap_or_else(|e| e.into_inner());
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
