//! Why a mesh could not be loaded. Every message is one line that starts
//! with the file's path.

use crate::io::IoError;
use std::path::{Path, PathBuf};

/// A mesh file that cannot be read, decoded or used.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The extension names no mesh format.
    #[error("{}: {} (expected .obj, .ply, .gltf, .glb)", path.display(), match extension {
        Some(e) => format!("unknown mesh extension .{e}"),
        None => "no file extension".to_string(),
    })]
    Extension {
        /// The file.
        path: PathBuf,
        /// Its extension, if any.
        extension: Option<String>,
    },
    /// The file cannot be opened or read.
    #[error("{}: cannot read: {source}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The path names no file the loaders read: a device, a pipe, an
    /// empty file (the rule of [`crate::io`] for every file a tool reads).
    #[error(transparent)]
    File(IoError),
    /// A glTF buffer that cannot be found or read: its URI breaks the
    /// rules of the module, or its file is not a regular file of at least
    /// its `byteLength`.
    #[error("{}: buffer {index}: {detail}", path.display())]
    Buffer {
        /// The glTF file.
        path: PathBuf,
        /// The buffer's index in `buffers`.
        index: usize,
        /// What is wrong (the buffer file's own error names that file).
        detail: String,
    },
    /// The file declares more than a loader takes (vertices, faces, bytes,
    /// levels of nodes, the length of a line): refused before reading it.
    #[error("{}: {detail}", path.display())]
    Limit {
        /// The file.
        path: PathBuf,
        /// The count found and the limit.
        detail: String,
    },
    /// The bytes are not a mesh of the format (or end early).
    #[error("{}: not a valid mesh: {detail}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A well-formed file whose mesh cannot be rendered (NaN vertices,
    /// indices out of range, no triangles).
    #[error("{}: {detail}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
}

impl MeshError {
    /// A decoder's complaint, folded into one line (ply-rs reports the
    /// offending line on lines of its own).
    pub(crate) fn decode(path: &Path, detail: impl Into<String>) -> MeshError {
        let detail: String = detail.into();
        MeshError::Decode {
            path: path.to_path_buf(),
            detail: detail.split_whitespace().collect::<Vec<_>>().join(" "),
        }
    }

    pub(crate) fn invalid(path: &Path, detail: impl Into<String>) -> MeshError {
        MeshError::Invalid {
            path: path.to_path_buf(),
            detail: detail.into(),
        }
    }

    pub(crate) fn limit(path: &Path, detail: impl Into<String>) -> MeshError {
        MeshError::Limit {
            path: path.to_path_buf(),
            detail: detail.into(),
        }
    }

    pub(crate) fn buffer(path: &Path, index: usize, detail: impl Into<String>) -> MeshError {
        MeshError::Buffer {
            path: path.to_path_buf(),
            index,
            detail: detail.into(),
        }
    }

    pub(crate) fn open(path: &Path, source: std::io::Error) -> MeshError {
        MeshError::Open {
            path: path.to_path_buf(),
            source,
        }
    }

    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            MeshError::File(e) => e.path(),
            MeshError::Extension { path, .. }
            | MeshError::Open { path, .. }
            | MeshError::Buffer { path, .. }
            | MeshError::Limit { path, .. }
            | MeshError::Decode { path, .. }
            | MeshError::Invalid { path, .. } => path,
        }
    }
}
