//! Reading and writing environment maps (being built: formats first,
//! then layouts and the `read_map` / `write_map` entry points).

mod atomic;
mod error;
mod hdr;
mod ldr;
mod openexr;
mod options;
mod raster;

pub use atomic::write_atomic;
pub use error::IoError;
pub use options::{Format, Layout, Limits, ReadOptions, WriteOptions};

use raster::{Raster, View};
use std::fs::File;
use std::path::Path;

/// Opens a file to read: [`IoError::Open`] if it cannot be opened or is a
/// directory, [`IoError::Empty`] if it has no bytes.
fn open_for_read(path: &Path) -> Result<File, IoError> {
    let open_error = |source| IoError::Open {
        path: path.to_path_buf(),
        source,
    };
    let file = File::open(path).map_err(open_error)?;
    let meta = file.metadata().map_err(|e| IoError::read(path, e))?;
    if meta.is_dir() {
        return Err(open_error(std::io::Error::from(
            std::io::ErrorKind::IsADirectory,
        )));
    }
    if meta.is_file() && meta.len() == 0 {
        return Err(IoError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(file)
}

/// Runs a third-party decoder so that a panic on malformed bytes becomes
/// an error instead of ending the program.
fn guard_decoder<T>(path: &Path, f: impl FnOnce() -> Result<T, IoError>) -> Result<T, IoError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(IoError::decode(
            path,
            "the decoder failed on malformed data",
        ))
    })
}
