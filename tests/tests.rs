//! The one integration-test binary: every module below runs in it.

mod all_or_nothing;
mod cli;
mod common;
mod compare_tool;
mod geometry;
mod metrics;
mod mipmap_method;
mod prefilter_accuracy;
mod real_probes;
mod sh_method;
