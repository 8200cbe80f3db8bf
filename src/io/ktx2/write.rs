//! Writing a KTX2 cube map.
//!
//! Rules:
//! - `vkFormat` 109, 97, 123, 122 or 143 with its type size; `faceCount` 6,
//!   `layerCount` 0, `pixelDepth` 0, no global data;
//!   `supercompressionScheme` 0, or 2 (Zstandard) when a level is given.
//! - The index in the order the specification's file layout gives: the
//!   level index, the data format descriptor ([`super::dfd`]), the
//!   key-value data ([`super::kvd`]).
//! - Levels in the file from the smallest to the largest; within a level
//!   the six faces in order ([`container`](crate::io::container)'s
//!   rules). Uncompressed, each at an offset that is a multiple of the
//!   texel size (16, 8 or 4; BC6H's 16-byte block; each also a multiple of 4), zero padding
//!   between, `byteLength` and `uncompressedByteLength` both the level's
//!   size.
//! - Zstandard: each level one frame ([`super::zstd`]), `byteLength` the
//!   frame's size and `uncompressedByteLength` the level's; the levels'
//!   required alignment is 1, so the first starts right after the
//!   key-value data and each next one right after the one before, no
//!   padding (as KTX-Software's `ktx create --zstd` and glTF-Transform's
//!   ktx-parse lay them out); `KTXwriterScParams` records `--zstd LEVEL`,
//!   as `ktx create` does.

use super::dfd::descriptor;
use super::kvd::key_values;
use super::zstd::{Frames, ZstdLevel};
use super::{type_size, vk_format, HEADER_BYTES, IDENTIFIER, LEVEL_INDEX_ENTRY, ZSTD_SCHEME};
use crate::envmap::EnvMap;
use crate::io::container::{check_chain, encode_level, level_bytes, TexelFormat};
use crate::io::IoError;
use std::io::Write;
use std::path::Path;

/// The file's bytes for the cube-map chain `levels`, with `keys` in its
/// key-value data, each level compressed at `zstd` when it is given.
pub(crate) fn encode(
    w: &mut impl Write,
    path: &Path,
    levels: &[EnvMap],
    format: TexelFormat,
    zstd: Option<ZstdLevel>,
    keys: &[(String, String)],
) -> Result<(), IoError> {
    let n = check_chain(path, levels)?;
    let count = levels.len();
    let dfd = descriptor(format);
    let mut keys = keys.to_vec();
    if let Some(level) = zstd {
        keys.push(("KTXwriterScParams".to_string(), format!("--zstd {level}")));
    }
    let kvd = key_values(&keys);
    let dfd_offset = HEADER_BYTES + LEVEL_INDEX_ENTRY * count;
    let kvd_offset = dfd_offset + dfd.len();
    let kvd_end = kvd_offset + kvd.len();
    // Zstandard: every level's frame, smallest first, made before the
    // index that gives their sizes.
    let frames = match zstd {
        Some(level) => {
            let mut frames = Frames::new(path, level)?;
            let mut bytes = Vec::new();
            let mut out = Vec::with_capacity(count);
            for level in levels.iter().rev() {
                bytes.clear();
                encode_level(level, format, &mut bytes);
                out.push(frames.compress(path, &bytes)?);
            }
            Some(out)
        }
        None => None,
    };
    // Offsets and stored lengths of the levels, the smallest first in the
    // file: aligned to the texel size uncompressed, packed compressed.
    let data_start = match frames {
        Some(_) => kvd_end,
        None => kvd_end.next_multiple_of(format.bytes()),
    };
    let mut offsets = vec![0usize; count];
    let mut stored = vec![0usize; count];
    let mut at = data_start;
    for m in (0..count).rev() {
        offsets[m] = at;
        stored[m] = match &frames {
            Some(frames) => frames[count - 1 - m].len(),
            None => level_bytes(n, m, format),
        };
        at += stored[m];
    }
    let mut head = Vec::with_capacity(data_start);
    head.extend_from_slice(&IDENTIFIER);
    let words = [
        vk_format(format),
        type_size(format),
        n as u32,
        n as u32,
        0, // depth
        0, // not an array
        6,
        count as u32,
        if frames.is_some() { ZSTD_SCHEME } else { 0 },
        dfd_offset as u32,
        dfd.len() as u32,
        kvd_offset as u32,
        kvd.len() as u32,
    ];
    words
        .iter()
        .for_each(|v| head.extend_from_slice(&v.to_le_bytes()));
    head.extend_from_slice(&[0; 16]); // no supercompression global data
    for (m, &offset) in offsets.iter().enumerate() {
        let len = level_bytes(n, m, format) as u64;
        for v in [offset as u64, stored[m] as u64, len] {
            head.extend_from_slice(&v.to_le_bytes());
        }
    }
    head.extend_from_slice(&dfd);
    head.extend_from_slice(&kvd);
    head.resize(data_start, 0);
    let write =
        |w: &mut dyn Write, bytes: &[u8]| w.write_all(bytes).map_err(|e| IoError::write(path, e));
    write(w, &head)?;
    if let Some(frames) = frames {
        for frame in &frames {
            write(w, frame)?;
        }
        return Ok(());
    }
    let mut bytes = Vec::new();
    for level in levels.iter().rev() {
        bytes.clear();
        encode_level(level, format, &mut bytes);
        write(w, &bytes)?;
    }
    Ok(())
}
