//! Reading and writing environment maps (being built: formats first,
//! then layouts and the `read_map` / `write_map` entry points).

mod atomic;
mod error;
mod options;

pub use atomic::write_atomic;
pub use error::IoError;
pub use options::{Format, Layout, Limits, ReadOptions, WriteOptions};
