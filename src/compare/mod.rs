//! Errors of one map against another, weighted by exact texel solid angle,
//! their reports (Markdown, CSV, JSON), false-colour error images and a
//! study's contact sheet.

mod contact_sheet;
mod error_image;
mod metrics;
mod report;

pub use contact_sheet::{contact_sheet, CELL};
pub use error_image::{error_colour, error_image, Image, MIN_WIDTH, SCALE_MIN};
pub use metrics::{compare_maps, Comparison, Metrics, LUMINANCE_WEIGHTS, MAX_REL_FLOOR};
pub use report::{Report, Row, Unmatched, REPORT_VERSION};
