//! File watching for the authoring loop (the `notify` crate).
//!
//! In: a program path (a folder or one file). Out: a [`Watcher`] whose [`Watcher::wait`] blocks
//! until one of the program's shader files is created, written, renamed or removed, and returns
//! the paths that changed.
//!
//! Rules: the folder is watched (not each file), because editors save by writing a temporary file
//! and renaming it over the original; only files `source::classify` reads as shaders count; the
//! events of one save (often several) are gathered for a short settle time and reported once.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use notify::{EventKind, RecursiveMode, Watcher as _};

use crate::source::{self, LoadOptions};

/// How long the events of one save are gathered.
pub(crate) const SETTLE: Duration = Duration::from_millis(60);

#[derive(Debug, thiserror::Error)]
#[error("cannot watch {path}: {message}")]
pub struct WatchError {
    pub path: PathBuf,
    pub message: String,
}

pub struct Watcher {
    _inner: notify::RecommendedWatcher,
    rx: mpsc::Receiver<notify::Result<notify::Event>>,
    /// The one file watched, when the program is a file.
    file: Option<PathBuf>,
}

impl Watcher {
    pub fn new(program: &Path) -> Result<Watcher, WatchError> {
        let err = |message: String| WatchError {
            path: program.to_path_buf(),
            message,
        };
        let (tx, rx) = mpsc::channel();
        let mut inner = notify::recommended_watcher(move |e| {
            let _ = tx.send(e);
        })
        .map_err(|e| err(e.to_string()))?;
        let (dir, file) = if program.is_dir() {
            (program.to_path_buf(), None)
        } else {
            let parent = program
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(Path::new("."));
            (parent.to_path_buf(), Some(canonical(program)))
        };
        inner
            .watch(&dir, RecursiveMode::NonRecursive)
            .map_err(|e| err(e.to_string()))?;
        Ok(Watcher {
            _inner: inner,
            rx,
            file,
        })
    }

    fn relevant(&self, path: &Path) -> bool {
        match &self.file {
            Some(f) => canonical(path) == *f,
            None => source::classify(path, &LoadOptions::default()).is_some(),
        }
    }

    /// The shader files changed since the last call, after the first change within `timeout`
    /// (forever when `None`); empty on timeout, `None` when the watcher stopped.
    pub fn wait(&self, timeout: Option<Duration>) -> Option<Vec<PathBuf>> {
        let deadline = timeout.map(|t| Instant::now() + t);
        let mut changed: Vec<PathBuf> = Vec::new();
        loop {
            let next = match (deadline, changed.is_empty()) {
                (_, false) => self.rx.recv_timeout(SETTLE),
                (Some(d), true) => self
                    .rx
                    .recv_timeout(d.saturating_duration_since(Instant::now())),
                (None, true) => self
                    .rx
                    .recv()
                    .map_err(|_| mpsc::RecvTimeoutError::Disconnected),
            };
            match next {
                Ok(Ok(event)) => {
                    if matches!(
                        event.kind,
                        EventKind::Create(_) | EventKind::Modify(_) | EventKind::Remove(_)
                    ) {
                        for p in event.paths {
                            if self.relevant(&p) && !changed.contains(&p) {
                                changed.push(p);
                            }
                        }
                    }
                }
                Ok(Err(_)) => {}
                Err(mpsc::RecvTimeoutError::Timeout) => return Some(changed),
                Err(mpsc::RecvTimeoutError::Disconnected) => return None,
            }
        }
    }
}

fn canonical(p: &Path) -> PathBuf {
    if let (Some(parent), Some(name)) = (p.parent(), p.file_name()) {
        let parent = if parent.as_os_str().is_empty() {
            Path::new(".")
        } else {
            parent
        };
        if let Ok(c) = parent.canonicalize() {
            return c.join(name);
        }
    }
    p.to_path_buf()
}
