//! The last guard around the mesh decoders: a panic becomes one line of
//! [`MeshError::Decode`] and prints nothing ([`crate::io::guard`], shared
//! with the image and EXR readers).

use super::MeshError;
use std::path::Path;

/// Runs the loader `f` for the file `path`; a panic inside it is an error
/// naming `path` and what the panic said, on one line, and nothing is
/// printed.
pub(crate) fn guarded<T>(
    path: &Path,
    f: impl FnOnce() -> Result<T, MeshError>,
) -> Result<T, MeshError> {
    crate::io::guard::quietly(f).unwrap_or_else(|said| {
        Err(MeshError::decode(
            path,
            format!("the decoder failed on malformed data (a bug in the decoder: {said})"),
        ))
    })
}
