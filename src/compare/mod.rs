//! Errors of one map against another, weighted by exact texel solid angle
//! ([`compare_maps`], from [`crate::envmap::metric`]), their reports (Markdown, CSV, JSON), false-colour error images,
//! a study's contact sheet, and its report page (crossovers, log-log plots
//! as SVG, the page itself).

mod contact_sheet;
pub mod crossover;
mod error_image;
mod html;
mod report;
mod study_info;
pub mod svg;

/// The metric itself lives below both this module and the prefilter
/// (whose reduced method checks its levels with it), in
/// [`crate::envmap::metric`].
pub use crate::envmap::metric::{
    compare_maps, Comparison, Metrics, LUMINANCE_WEIGHTS, MAX_REL_FLOOR,
};
pub use contact_sheet::{contact_sheet, contact_sheet_of_cells, sheet_cells, CELL};
pub use error_image::{error_colour, error_image, Image, MIN_WIDTH, SCALE_MIN};
pub use html::{method_style, probe_plots, study_page, PageProbe};
pub use report::{Report, Row, Unmatched, REPORT_VERSION};
pub use study_info::{Case, Machine, Run, Shard, StudyInfo, STUDY_REPORT_VERSION};
