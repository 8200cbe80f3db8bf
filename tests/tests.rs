//! The one integration-test binary: every module below runs in it. Each
//! top-level folder groups its tests on one axis; tests/README.md says
//! where a test goes.

mod accuracy;
mod cli;
mod common;
mod formats;
mod hostile;
mod invariants;
mod methods;
