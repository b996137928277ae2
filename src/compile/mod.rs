//! The one compile pipeline: what "compiles" means for every command, `grade`, `live` and
//! `layout::Shaders`.
//!
//! In: paths from the command line (or an already grouped [`source::Program`]) and
//! [`CompileOptions`]. Out: a [`Compiled`]: each program's sources, its validated
//! [`front::Program`] when it built, and every diagnostic found on the way, in the order the
//! stages ran.
//!
//! Rules: the stages run in one order, load → dialect → parse/validate ([`front::build`]) →
//! link ([`check::link`]) → binding checks ([`BindingCheck`]), each on what the one before gave
//! (a later stage takes the `front::Program` only the build produces, so it cannot run on a
//! program that did not build). A program that does not build still reports its diagnostics and
//! is not linked. The options choose how files are read (stage override, links leading out of a
//! folder), whether to link, and which binding checks to run; they never change what a stage
//! reports. What the paths named *compiles* ([`Compiled::compiles`]) when it is one program, it
//! built, and no stage reported an error. The binding checks themselves live in `layout` (which implements
//! [`BindingCheck`] for its `Provider`), after this module in the pipeline order.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::check;
use crate::diagnostics::{Diagnostic, SourceDb};
use crate::front;
use crate::source::{self, LoadOptions};

/// Per-program checks run after the link check: the binding checks (`layout::Provider`), or a
/// command's own (`layout` pairs host structs with blocks, then checks the bindings). Any
/// `FnMut(&front::Program) -> Vec<Diagnostic>` is one.
pub trait BindingCheck {
    /// The diagnostics for one built (and linked) program.
    fn check(&mut self, program: &front::Program) -> Vec<Diagnostic>;
}

impl<F: FnMut(&front::Program) -> Vec<Diagnostic>> BindingCheck for F {
    fn check(&mut self, program: &front::Program) -> Vec<Diagnostic> {
        self(program)
    }
}

/// What to run. The default reads files as `check` does, links, and runs no binding checks.
pub struct CompileOptions<'a> {
    /// How files are read and grouped into programs.
    pub load: LoadOptions,
    /// Check the varyings between stages ([`check::link`]).
    pub link: bool,
    /// Checks after the link; `None` runs none.
    pub bindings: Option<&'a mut dyn BindingCheck>,
}

impl Default for CompileOptions<'_> {
    fn default() -> Self {
        CompileOptions {
            load: LoadOptions::default(),
            link: true,
            bindings: None,
        }
    }
}

impl<'a> CompileOptions<'a> {
    /// The default options with these binding checks.
    #[cfg_attr(not(feature = "render"), allow(dead_code))]
    pub(crate) fn with_bindings(bindings: &'a mut dyn BindingCheck) -> Self {
        CompileOptions {
            bindings: Some(bindings),
            ..CompileOptions::default()
        }
    }
}

/// One program through the pipeline.
#[derive(Debug)]
pub struct Unit {
    /// Its files, as loaded.
    pub source: source::Program,
    /// The validated program, when every file built.
    pub program: Option<front::Program>,
    /// What the build, the link and the binding checks reported, in that order.
    pub diagnostics: Vec<Diagnostic>,
}

/// Every program the paths named, through the pipeline.
#[derive(Debug)]
pub struct Compiled {
    /// What loading reported (unreadable paths, refused links): before any program's own.
    pub load_diagnostics: Vec<Diagnostic>,
    pub units: Vec<Unit>,
    /// Time spent reading the files.
    pub load_time: Duration,
    /// Time spent building, linking and checking bindings.
    pub check_time: Duration,
}

impl Compiled {
    /// Every diagnostic: loading's, then each program's in order.
    pub fn diagnostics(&self) -> Vec<Diagnostic> {
        let mut all = self.load_diagnostics.clone();
        for u in &self.units {
            all.extend(u.diagnostics.iter().cloned());
        }
        all
    }

    /// Exactly one program, which built, and no error anywhere (loading included): a
    /// submission or a reference is graded whole or not at all.
    pub fn compiles(&self) -> bool {
        matches!(self.units.as_slice(), [u] if u.program.is_some())
            && !self.load_diagnostics.iter().any(Diagnostic::is_error)
            && !self
                .units
                .iter()
                .any(|u| u.diagnostics.iter().any(Diagnostic::is_error))
    }

    /// The programs that built (linked and checked, errors or not) and every diagnostic.
    pub fn into_built(self) -> (Vec<front::Program>, Vec<Diagnostic>) {
        let diags = self.diagnostics();
        let programs = self.units.into_iter().filter_map(|u| u.program).collect();
        (programs, diags)
    }
}

/// Loads `paths` (each folder one program, the loose files one more) and compiles every
/// program.
pub fn compile(db: &mut SourceDb, paths: &[PathBuf], opts: &mut CompileOptions) -> Compiled {
    let t = Instant::now();
    let (programs, load_diagnostics) = source::load_programs(db, paths, &opts.load);
    let load_time = t.elapsed();
    let t = Instant::now();
    let units = programs
        .into_iter()
        .map(|source| compile_program(db, source, opts))
        .collect();
    Compiled {
        load_diagnostics,
        units,
        load_time,
        check_time: t.elapsed(),
    }
}

/// Compiles one program whose files are already in `db` (`opts.load` is not used).
pub(crate) fn compile_program(
    db: &SourceDb,
    source: source::Program,
    opts: &mut CompileOptions,
) -> Unit {
    let (program, mut diagnostics) = front::build(db, &source);
    if let Some(p) = &program {
        if opts.link {
            diagnostics.extend(check::link(p));
        }
        if let Some(b) = opts.bindings.as_mut() {
            diagnostics.extend(b.check(p));
        }
    }
    Unit {
        source,
        program,
        diagnostics,
    }
}
