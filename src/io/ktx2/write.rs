//! Writing a KTX2 cube map.
//!
//! Rules:
//! - `vkFormat` 109, 97, 123, 122 or 143 with its type size; `faceCount` 6,
//!   `layerCount` 0, `pixelDepth` 0, no supercompression and no global
//!   data.
//! - The index in the order the specification's file layout gives: the
//!   level index, the data format descriptor ([`super::dfd`]), the
//!   key-value data ([`super::kvd`]).
//! - Levels in the file from the smallest to the largest, each at an
//!   offset that is a multiple of the texel size (16, 8 or 4; BC6H's
//!   16-byte block; each also a multiple of 4), zero padding between; within a level the six
//!   faces in order ([`container`](crate::io::container)'s rules).

use super::dfd::descriptor;
use super::kvd::key_values;
use super::{type_size, vk_format, HEADER_BYTES, IDENTIFIER, LEVEL_INDEX_ENTRY};
use crate::envmap::EnvMap;
use crate::io::container::{check_chain, encode_level, level_bytes, TexelFormat};
use crate::io::IoError;
use std::io::Write;
use std::path::Path;

/// The file's bytes for the cube-map chain `levels`, with `keys` in its
/// key-value data.
pub(crate) fn encode(
    w: &mut impl Write,
    path: &Path,
    levels: &[EnvMap],
    format: TexelFormat,
    keys: &[(String, String)],
) -> Result<(), IoError> {
    let n = check_chain(path, levels)?;
    let count = levels.len();
    let dfd = descriptor(format);
    let kvd = key_values(keys);
    let dfd_offset = HEADER_BYTES + LEVEL_INDEX_ENTRY * count;
    let kvd_offset = dfd_offset + dfd.len();
    let data_start = (kvd_offset + kvd.len()).next_multiple_of(format.bytes());
    // Offsets of the levels, the smallest first in the file.
    let mut offsets = vec![0usize; count];
    let mut at = data_start;
    for m in (0..count).rev() {
        offsets[m] = at;
        at += level_bytes(n, m, format);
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
        0, // no supercompression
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
        for v in [offset as u64, len, len] {
            head.extend_from_slice(&v.to_le_bytes());
        }
    }
    head.extend_from_slice(&dfd);
    head.extend_from_slice(&kvd);
    head.resize(data_start, 0);
    let write =
        |w: &mut dyn Write, bytes: &[u8]| w.write_all(bytes).map_err(|e| IoError::write(path, e));
    write(w, &head)?;
    let mut bytes = Vec::new();
    for level in levels.iter().rev() {
        bytes.clear();
        encode_level(level, format, &mut bytes);
        write(w, &bytes)?;
    }
    Ok(())
}
