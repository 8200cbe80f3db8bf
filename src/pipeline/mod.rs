//! The library side of each tool: a typed job, files in, files out.
//!
//! A binary parses and range-checks its arguments, builds one of these
//! jobs and runs it; everything a tool does besides showing progress and
//! mapping errors to exit codes lives here, so it can be tested without a
//! process.

mod compare_job;
mod prefilter_job;

pub use compare_job::{
    check_gates, compare_dirs, compare_files, run_study, CompareError, Exceeded, Gates, StudyJob,
};
pub use prefilter_job::{run_prefilter, JobError, JobReport, PrefilterJob, Shininess};
