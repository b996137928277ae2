//! Offscreen rendering of a validated program on a scene, through wgpu.
//!
//! In: a [`front::Program`], a [`Scene`], a [`Profile`]. Stages: [`bind`] (reflection-driven,
//! names to scene quantities, errors as diagnostics) then [`Renderer::render`] (one device per
//! process, a pipeline per program, `Rgba32Float` colour and `Depth32Float` targets, readback).
//! Out: a [`Frame`] with exact float pixels, coverage and NaN/Inf counts, and the 8-bit image GL's
//! default framebuffer would hold.

pub mod bind;
pub mod gpu;
pub mod nan;
pub mod report;

// The binding profile lives in `roles`; these paths are the ones the tests and users name.
pub use crate::roles::profile::{Profile, Quantity};
pub use bind::{bind, bind_roles, Bound};
pub use gpu::{AdapterInfo, Frame, RenderError, Renderer};
pub use report::RenderReport;
