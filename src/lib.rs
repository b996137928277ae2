//! shadecheck: parse, validate, link-check, reflect, transpile and render lighting shaders.
//!
//! The pipeline is a chain of types, each stage taking what the previous one produced:
//! `source::load` -> `front::Program` (parsed and validated naga modules, with span maps back
//! to the student's files) -> `check`, `reflect`, `transpile`, `render`, `layout` (host structs
//! and bindings against the program).
//! The library never prints; findings are `diagnostics::Diagnostic` values.
//! ARCHITECTURE.md at the repository root has the modules in pipeline order (each uses only those
//! before it, checked by `tests/architecture.rs`) and where a new lint, scene field, role or command
//! goes.
#![warn(clippy::print_stdout, clippy::print_stderr)]
// Diagnostics are this crate's error values: rich by design and only built on the cold path.
#![allow(clippy::result_large_err)]

#[cfg(feature = "grade")]
pub mod autograder;
pub mod check;
#[cfg(feature = "scene")]
pub mod compare;
pub mod compile;
pub mod diagnostics;
pub mod dialect;
pub mod front;
#[cfg(feature = "grade")]
pub mod grade;
#[cfg(feature = "render")]
pub mod inspect;
pub mod ir;
pub mod layout;
#[cfg(feature = "render")]
pub mod lint;
#[cfg(feature = "live")]
pub mod live;
#[cfg(feature = "scene")]
pub mod reference;
pub mod reflect;
#[cfg(feature = "render")]
pub mod render;
pub mod roles;
#[cfg(feature = "scene")]
pub mod scene;
pub mod source;
#[cfg(feature = "sweep")]
pub mod sweep;
pub mod transpile;

/// The README's Rust examples run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
