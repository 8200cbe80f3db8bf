//! Reading and writing environment maps (being built: formats first,
//! then layouts and the `read_map` / `write_map` entry points).

mod error;
mod options;

pub use error::IoError;
pub use options::{Format, Layout, Limits, ReadOptions, WriteOptions};
