//! Errors of one map against another, weighted by exact texel solid angle,
//! and their reports (Markdown, CSV, JSON).

mod metrics;
mod report;

pub use metrics::{compare_maps, Comparison, Metrics, LUMINANCE_WEIGHTS, MAX_REL_FLOOR};
pub use report::{Report, Row, Unmatched, REPORT_VERSION};
