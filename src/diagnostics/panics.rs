//! Panics the library catches on purpose, told apart from the ones nobody catches.
//!
//! naga can panic on input it does not expect; the front end catches those and reports them as
//! `internal` diagnostics, grading catches a panic in lint and notes it on the result. A process
//! wide panic hook (the binary's) cannot tell such a panic from one that will end a thread
//! silently. [`catch`] marks the current thread while it runs its closure; the hook asks
//! [`record`] whether a `catch` on this thread will report the panic (and leaves it the place
//! the panic happened), and reports every other panic itself.

use std::cell::{Cell, RefCell};
use std::panic::{AssertUnwindSafe, PanicHookInfo};

thread_local! {
    /// How many [`catch`] calls are running on this thread.
    static CATCHING: Cell<usize> = const { Cell::new(0) };
    /// Where the last panic caught by [`catch`] on this thread happened (`file:line:column`).
    static LOCATION: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// A panic [`catch`] stopped: its message and, when a hook called [`record`], where it was.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Caught {
    pub message: String,
    pub location: Option<String>,
}

impl std::fmt::Display for Caught {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)?;
        if let Some(at) = &self.location {
            write!(f, " (at {at})")?;
        }
        Ok(())
    }
}

/// Runs `f`; a panic comes back as [`Caught`], for the caller to report as a diagnostic.
pub fn catch<R>(f: impl FnOnce() -> R) -> Result<R, Caught> {
    CATCHING.with(|c| c.set(c.get() + 1));
    LOCATION.with(|l| l.borrow_mut().take());
    let result = std::panic::catch_unwind(AssertUnwindSafe(f));
    CATCHING.with(|c| c.set(c.get() - 1));
    result.map_err(|p| Caught {
        message: super::panic_message(&*p).unwrap_or_else(|| "unknown panic".into()),
        location: LOCATION.with(|l| l.borrow_mut().take()),
    })
}

/// For a panic hook: true when a [`catch`] on the panicking thread will report this panic (the
/// hook should stay quiet); its location is kept for that report. False: nobody will, the hook
/// should say it.
pub fn record(info: &PanicHookInfo<'_>) -> bool {
    let caught = CATCHING.with(Cell::get) > 0;
    if caught {
        let at = info
            .location()
            .map(|l| format!("{}:{}:{}", l.file(), l.line(), l.column()));
        LOCATION.with(|l| *l.borrow_mut() = at);
    }
    caught
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_caught_panic_comes_back_with_its_message() {
        let r: Result<(), Caught> = catch(|| panic!("boom {}", 7));
        let c = r.unwrap_err();
        assert_eq!(c.message, "boom 7");
        assert_eq!(catch(|| 3).unwrap(), 3);
        assert_eq!(CATCHING.with(Cell::get), 0);
    }
}
