//! The one integration-test binary: every module below runs in it.

mod all_or_nothing;
mod capture;
mod cli;
mod common;
mod compare_tool;
mod containers;
mod cube_rule;
mod geometry;
mod ggx;
mod hostile;
mod metrics;
mod mipmap_method;
mod prefilter_accuracy;
mod real_probes;
mod render;
mod sh_method;
mod sh_three;
mod simd_levels;
