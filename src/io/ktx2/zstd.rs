//! Zstandard supercompression of KTX2 levels (`supercompressionScheme`
//! 2; KTX 2.0 specification, "Scheme Notes", and RFC 8478), written and
//! read.
//!
//! Rules:
//! - Levels 1 to 22, the range libzstd's regular levels and KTX-Software's
//!   `ktx create --zstd` accept. libzstd's level 0 (its default, 3) and
//!   its negative "fast" levels are refused: `ktx create` refuses them,
//!   and on float texels they give up most of the compression for speed
//!   that level 1 already has.
//! - Written: each level's bytes (the uncompressed layout of the
//!   specification's `levelImages`, without `mipPadding`) as one
//!   Zstandard frame, compressed on the calling thread (no worker
//!   threads), without a dictionary (no dictionary id), with the content
//!   size in the frame header and a content checksum (the XXH64 word the
//!   specification lets inflators verify: a damaged level is an error,
//!   not wrong texels). These are libzstd's one-shot defaults, which
//!   KTX-Software's `ZSTD_compressCCtx` also uses, plus the checksum;
//!   for one libzstd version (the `zstd-sys` that Cargo.lock pins, built
//!   from the sources it ships) the bytes are the same on every machine.
//! - Read: whatever libzstd's one-shot decompressor takes (one frame, or
//!   several, skippable frames skipped), checksums verified when present;
//!   the first frame's announced content size, when it has one, must not
//!   exceed the level's length before anything is decompressed, and the
//!   output is bounded by that length and must fill it exactly. A
//!   failure is a decode error naming the level.

use crate::io::IoError;
use std::path::Path;

/// A Zstandard compression level of KTX2 supercompression: 1 (fastest)
/// to 22 (smallest); libzstd's own default is 3.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ZstdLevel(u8);

/// A level outside [`ZstdLevel::MIN`]..=[`ZstdLevel::MAX`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "{0} is not a Zstandard level from 1 to 22 (libzstd's default 0 and negative fast levels are not written)"
)]
pub struct ZstdLevelError(pub i64);

impl ZstdLevel {
    /// The fastest level.
    pub const MIN: u8 = 1;
    /// The smallest output (libzstd's `ZSTD_maxCLevel()`).
    pub const MAX: u8 = 22;

    /// The level `level`, if it is one from 1 to 22.
    pub fn new(level: i64) -> Result<ZstdLevel, ZstdLevelError> {
        match u8::try_from(level) {
            Ok(l) if (Self::MIN..=Self::MAX).contains(&l) => Ok(ZstdLevel(l)),
            _ => Err(ZstdLevelError(level)),
        }
    }

    /// The level's number.
    pub fn get(self) -> u8 {
        self.0
    }
}

impl std::fmt::Display for ZstdLevel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A compressor of levels into frames (module rules).
pub(super) struct Frames(zstd::bulk::Compressor<'static>);

impl Frames {
    /// One for the file `path` (named by a failure) at `level`.
    pub(super) fn new(path: &Path, level: ZstdLevel) -> Result<Frames, IoError> {
        use zstd::zstd_safe::CParameter;
        let failed = |e: std::io::Error| IoError::write(path, e);
        let mut c = zstd::bulk::Compressor::new(i32::from(level.get())).map_err(failed)?;
        for p in [
            CParameter::NbWorkers(0),
            CParameter::ContentSizeFlag(true),
            CParameter::ChecksumFlag(true),
            CParameter::DictIdFlag(false),
        ] {
            c.set_parameter(p).map_err(failed)?;
        }
        Ok(Frames(c))
    }

    /// `bytes` as one frame.
    pub(super) fn compress(&mut self, path: &Path, bytes: &[u8]) -> Result<Vec<u8>, IoError> {
        self.0.compress(bytes).map_err(|e| IoError::write(path, e))
    }
}

/// Level `m`'s bytes, `len` of them, from its Zstandard data `frames`
/// (module rules); `what` names what `len` bytes hold, for the errors.
pub(super) fn decompress(
    path: &Path,
    m: usize,
    frames: &[u8],
    len: usize,
    what: &str,
) -> Result<Vec<u8>, IoError> {
    let corrupt = |detail: String| IoError::decode(path, format!("level {m}: {detail}"));
    // An announced size past the level's is refused before any output
    // memory exists; a frame without one is bounded by the buffer.
    if let Ok(Some(announced)) = zstd::zstd_safe::get_frame_content_size(frames) {
        if announced > len as u64 {
            return Err(corrupt(format!(
                "the Zstandard frame announces {announced} bytes ({what} are {len})"
            )));
        }
    }
    let mut out = Vec::with_capacity(len);
    let mut decompressor = zstd::bulk::Decompressor::new().map_err(|e| IoError::read(path, e))?;
    let written = decompressor
        .decompress_to_buffer(frames, &mut out)
        .map_err(|e| corrupt(format!("the Zstandard data does not decompress ({e})")))?;
    if written != len {
        return Err(corrupt(format!(
            "the Zstandard data decompresses to {written} bytes ({what} are {len})"
        )));
    }
    Ok(out)
}
