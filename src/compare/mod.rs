//! Errors of one map against another, weighted by exact texel solid angle.

mod metrics;

pub use metrics::{compare_maps, Comparison, Metrics, LUMINANCE_WEIGHTS, MAX_REL_FLOOR};
