//! The one error type of the `io` module.

use std::path::{Path, PathBuf};

/// Why reading or writing a map file failed.
///
/// One variant per cause; every variant carries the file's path, and its
/// `Display` is a single line that starts with that path, then `: `, then
/// what is wrong (naming the field, the value found and what was expected),
/// so a tool can print it as is.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The file could not be opened for reading.
    #[error("{}: cannot open: {source}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file was opened but reading it failed.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// The file (or its temporary twin) could not be created, written,
    /// synced or renamed into place.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The file that was to be written (never the temporary name).
        path: PathBuf,
        /// What the system (or the encoder) said.
        source: std::io::Error,
    },
    /// The file has no bytes.
    #[error("{}: empty file", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file ends before the data its header announces.
    #[error("{}: truncated: {detail}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Where it ends early, e.g. `scanline 17 of 512 ends early`.
        detail: String,
    },
    /// The bytes are not a valid file of the format its extension names.
    #[error("{}: corrupt: {detail}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the field and the value found.
        detail: String,
    },
    /// A valid file using a feature this module does not read or write
    /// (XYZE colour, deep data, a rotated Radiance image, writing JPEG...).
    #[error("{}: unsupported: {detail}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// The feature, e.g. `deep data`.
        detail: String,
    },
    /// A checksum in the file does not match the bytes it covers (a PNG
    /// chunk's CRC): the file was damaged after it was written.
    #[error("{}: corrupt (checksum of {} {chunk} chunk)", path.display(), article(chunk))]
    Checksum {
        /// The file.
        path: PathBuf,
        /// The chunk whose checksum failed, e.g. `IDAT`.
        chunk: String,
    },
    /// The image is larger than [`Limits`](super::Limits) allow; raised
    /// from the header, before any pixel memory is allocated.
    #[error(
        "{}: {width}x{height} exceeds the size limit of {max_width} x {max_height} / {max_pixels} pixels",
        path.display()
    )]
    Limits {
        /// The file.
        path: PathBuf,
        /// Width the header announces.
        width: usize,
        /// Height the header announces.
        height: usize,
        /// [`Limits::max_width`](super::Limits::max_width) in force.
        max_width: usize,
        /// [`Limits::max_height`](super::Limits::max_height) in force.
        max_height: usize,
        /// [`Limits::max_pixels`](super::Limits::max_pixels) in force.
        max_pixels: usize,
    },
    /// The image's size does not fit the requested or any detectable
    /// layout (not 2:1, not 4:3, faces that are not square or differ).
    #[error("{}: {detail}", path.display())]
    Layout {
        /// The file.
        path: PathBuf,
        /// The sizes found and the layout expected.
        detail: String,
    },
    /// The path names a device, a pipe or a socket, not a regular file:
    /// refused before reading, so `/dev/zero` cannot be read until memory
    /// runs out.
    #[error("{}: not a regular file ({kind})", path.display())]
    NotAFile {
        /// The file.
        path: PathBuf,
        /// What it is instead, e.g. `a character device`.
        kind: &'static str,
    },
    /// The file holds more bytes than what it should hold can take.
    #[error("{}: {size} bytes, more than the {limit} {what} can take", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size in bytes (at least `limit + 1` when it grew while read).
        size: u64,
        /// The most bytes allowed.
        limit: u64,
        /// What the file should hold, e.g. `an IMU log`.
        what: &'static str,
    },
    /// The extension names no format this module knows.
    #[error(
        "{}: {} (expected .hdr, .exr, .png, .jpg, .ktx2, .dds)",
        path.display(),
        describe_extension(extension.as_deref())
    )]
    Extension {
        /// The file.
        path: PathBuf,
        /// The extension found, without its dot; `None` when there is none.
        extension: Option<String>,
    },
}

/// "an" before a chunk name read letter by letter whose first letter's
/// name starts with a vowel sound (IDAT, IHDR, sRGB), else "a" (PLTE,
/// tEXt).
fn article(chunk: &str) -> &'static str {
    match chunk.chars().next().map(|c| c.to_ascii_uppercase()) {
        Some('A' | 'E' | 'F' | 'H' | 'I' | 'L' | 'M' | 'N' | 'O' | 'R' | 'S' | 'X') => "an",
        _ => "a",
    }
}

fn describe_extension(extension: Option<&str>) -> String {
    match extension {
        Some(ext) => format!("unknown extension .{ext}"),
        None => "no extension".to_string(),
    }
}

impl IoError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            IoError::Open { path, .. }
            | IoError::Read { path, .. }
            | IoError::Write { path, .. }
            | IoError::Empty { path }
            | IoError::Truncated { path, .. }
            | IoError::Decode { path, .. }
            | IoError::Checksum { path, .. }
            | IoError::Unsupported { path, .. }
            | IoError::Limits { path, .. }
            | IoError::Layout { path, .. }
            | IoError::NotAFile { path, .. }
            | IoError::TooLarge { path, .. }
            | IoError::Extension { path, .. } => path,
        }
    }

    /// The size a [`IoError::Limits`] names, `(width, height)`; `None`
    /// for any other error. For tests.
    #[cfg(test)]
    pub(crate) fn limits_size(&self) -> Option<(usize, usize)> {
        match self {
            IoError::Limits { width, height, .. } => Some((*width, *height)),
            _ => None,
        }
    }

    pub(crate) fn decode(path: &Path, detail: impl Into<String>) -> IoError {
        IoError::Decode {
            path: path.to_path_buf(),
            detail: detail.into(),
        }
    }

    pub(crate) fn truncated(path: &Path, detail: impl Into<String>) -> IoError {
        IoError::Truncated {
            path: path.to_path_buf(),
            detail: detail.into(),
        }
    }

    pub(crate) fn unsupported(path: &Path, detail: impl Into<String>) -> IoError {
        IoError::Unsupported {
            path: path.to_path_buf(),
            detail: detail.into(),
        }
    }

    pub(crate) fn layout(path: &Path, detail: impl Into<String>) -> IoError {
        IoError::Layout {
            path: path.to_path_buf(),
            detail: detail.into(),
        }
    }

    pub(crate) fn read(path: &Path, source: std::io::Error) -> IoError {
        IoError::Read {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn write(path: &Path, source: std::io::Error) -> IoError {
        IoError::Write {
            path: path.to_path_buf(),
            source,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_are_one_line_starting_with_the_path() {
        let errors = [
            IoError::Open {
                path: "missing.hdr".into(),
                source: std::io::Error::from(std::io::ErrorKind::NotFound),
            },
            IoError::Empty {
                path: "empty.hdr".into(),
            },
            IoError::truncated(Path::new("x.hdr"), "scanline 17 of 512 ends early"),
            IoError::unsupported(Path::new("x.exr"), "deep data"),
            IoError::Limits {
                path: "x.hdr".into(),
                width: 200000,
                height: 100000,
                max_width: 65536,
                max_height: 65536,
                max_pixels: 1 << 28,
            },
            IoError::Extension {
                path: "x.tga".into(),
                extension: Some("tga".into()),
            },
            IoError::Checksum {
                path: "frame.png".into(),
                chunk: "IDAT".into(),
            },
            IoError::Checksum {
                path: "frame.png".into(),
                chunk: "PLTE".into(),
            },
        ];
        let expected_prefixes = [
            "missing.hdr: cannot open: ",
            "empty.hdr: empty file",
            "x.hdr: truncated: scanline 17 of 512 ends early",
            "x.exr: unsupported: deep data",
            "x.hdr: 200000x100000 exceeds the size limit of 65536 x 65536 / 268435456 pixels",
            "x.tga: unknown extension .tga (expected .hdr, .exr, .png, .jpg, .ktx2, .dds)",
            "frame.png: corrupt (checksum of an IDAT chunk)",
            "frame.png: corrupt (checksum of a PLTE chunk)",
        ];
        for (e, want) in errors.iter().zip(expected_prefixes) {
            let s = e.to_string();
            assert!(s.starts_with(want), "{s:?} does not start with {want:?}");
            assert!(!s.contains('\n'), "{s:?}");
        }
        let none = IoError::Extension {
            path: "x".into(),
            extension: None,
        };
        assert_eq!(
            none.to_string(),
            "x: no extension (expected .hdr, .exr, .png, .jpg, .ktx2, .dds)"
        );
        assert_eq!(errors[3].path(), Path::new("x.exr"));
    }
}
