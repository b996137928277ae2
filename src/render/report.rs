//! What `render` reports about one program's frame (printed by the CLI, one JSON object each).

use serde::Serialize;

use super::{AdapterInfo, Frame};
use crate::reference::ErrorStats;

/// One program's render: where it ran, its size, coverage, NaN/Inf counts and draw time, the
/// PNG written and, when asked, its error against the exact reference.
#[derive(Debug, Clone, Serialize)]
pub struct RenderReport {
    pub program: String,
    pub adapter: AdapterInfo,
    pub width: u32,
    pub height: u32,
    pub covered_pixels: usize,
    pub nan_pixels: usize,
    pub inf_pixels: usize,
    pub draw_ms: f64,
    pub output: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub against_reference: Option<ErrorStats>,
}

impl RenderReport {
    pub fn new(
        program: &str,
        adapter: &AdapterInfo,
        frame: &Frame,
        output: Option<String>,
        against_reference: Option<ErrorStats>,
    ) -> RenderReport {
        let (nan, inf) = frame.nan_inf();
        RenderReport {
            program: program.to_string(),
            adapter: adapter.clone(),
            width: frame.width,
            height: frame.height,
            covered_pixels: frame.covered(),
            nan_pixels: nan,
            inf_pixels: inf,
            draw_ms: frame.draw_time.as_secs_f64() * 1e3,
            output,
            against_reference,
        }
    }

    /// True when the frame holds a NaN or Inf pixel (the CLI exits 1).
    pub fn has_non_finite(&self) -> bool {
        self.nan_pixels + self.inf_pixels > 0
    }
}
