mod common;
mod geometry;
mod prefilter_accuracy;
