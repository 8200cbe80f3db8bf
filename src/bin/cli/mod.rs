//! What every lightprobe binary shares, declared by each as `mod cli;`:
//! the command line's common part ([`generate`]: `--version` and
//! `--generate`; [`args`]: `--threads` and `--quiet`), progress and
//! warnings ([`report`]), and the mapping from errors to exit codes
//! ([`exit`]), CONVENTIONS.md section 8.
//!
//! Everything here is used by all five binaries (each compiles its own
//! copy, so an item one of them left unused would be dead code there).
//! Argument values that are library concepts (the method and lobe names,
//! a value kept as typed) are the library's own types, parsed by
//! `lightprobe::pipeline`: the two binaries that take them need no shared
//! code for them.

mod args;
mod exit;
mod generate;
mod report;

pub use args::{Quiet, Threads};
pub use exit::{exit_usage, fail, fail_usage, EXIT_ERROR};
pub use generate::parse;
pub use report::Reporter;
