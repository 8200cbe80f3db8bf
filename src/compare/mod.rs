//! Errors of one map against another, weighted by exact texel solid angle
//! ([`compare_maps`], from [`crate::envmap::metric`]), their reports (Markdown, CSV, JSON), false-colour error images and a
//! study's contact sheet.

mod contact_sheet;
mod error_image;
mod report;

/// The metric itself lives below both this module and the prefilter
/// (whose reduced method checks its levels with it), in
/// [`crate::envmap::metric`].
pub use crate::envmap::metric::{
    compare_maps, Comparison, Metrics, LUMINANCE_WEIGHTS, MAX_REL_FLOOR,
};
pub use contact_sheet::{contact_sheet, CELL};
pub use error_image::{error_colour, error_image, Image, MIN_WIDTH, SCALE_MIN};
pub use report::{Report, Row, Unmatched, REPORT_VERSION};
