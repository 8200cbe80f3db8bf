//! KTX 2.0 (`.ktx2`) cube maps with their levels (Khronos KTX 2.0
//! specification).
//!
//! # Writing
//! - `vkFormat` `VK_FORMAT_R32G32B32A32_SFLOAT` (109, type size 4), or
//!   `VK_FORMAT_R16G16B16A16_SFLOAT` (97, type size 2) for half floats,
//!   or `VK_FORMAT_E5B9G9R9_UFLOAT_PACK32` (123, type size 4, six samples:
//!   each channel's mantissa and the shared exponent);
//!   `faceCount` 6, `layerCount` 0, `pixelDepth` 0, no supercompression.
//! - A basic data format descriptor (version 1.3): colour model RGBSDA,
//!   BT.709 primaries, linear transfer, one plane of 16 (or 8) bytes, four
//!   float signed samples R, G, B, A with the bounds -1.0 and 1.0 that the
//!   Khronos tools write for float formats.
//! - Key-value data, sorted by key: `KTXwriter` naming the tool and
//!   version, then the caller's keys (`lightprobe.levels`: what each level
//!   holds).
//! - Levels in the file from the smallest to the largest, each at an
//!   offset that is a multiple of the texel size (16 or 8, which is also a
//!   multiple of 4); within a level the six faces in order, each face's
//!   rows top first (the default orientation, `rd`). Faces follow
//!   [`super::container`]'s rules.
//!
//! # Reading
//! Cube maps (`faceCount` 6, one layer, no depth) in either float format
//! and without supercompression; anything else is
//! [`IoError::Unsupported`] naming what was found.

use super::container::{
    check_chain, check_limits, decode_level, encode_level, level_bytes, level_side, Bytes,
    TexelFormat,
};
use super::{IoError, Limits};
use crate::envmap::EnvMap;
use std::io::Write;
use std::path::Path;

const IDENTIFIER: [u8; 12] = [
    0xAB, b'K', b'T', b'X', b' ', b'2', b'0', 0xBB, b'\r', b'\n', 0x1A, b'\n',
];
const VK_R16G16B16A16_SFLOAT: u32 = 97;
const VK_R32G32B32A32_SFLOAT: u32 = 109;
const VK_E5B9G9R9_UFLOAT_PACK32: u32 = 123;
/// `E5B9G9R9`'s samples, per channel its mantissa then the shared
/// exponent (the Khronos Data Format specification's table for the
/// format): mantissa bounds 0 and 8448, exponent bounds the bias 15 and 31.
const RGB9E5_MANTISSA_UPPER: u32 = 8448;
const RGB9E5_EXPONENT_LOWER: u32 = 15;
const RGB9E5_EXPONENT_UPPER: u32 = 31;
const KHR_DF_SAMPLE_EXPONENT: u32 = 0x20;
/// Identifier, the nine header words and the index.
const HEADER_BYTES: usize = 80;
const LEVEL_INDEX_ENTRY: usize = 24;
const KHR_DF_VERSION_1_3: u32 = 2;
const KHR_DF_MODEL_RGBSDA: u32 = 1;
const KHR_DF_PRIMARIES_BT709: u32 = 1;
const KHR_DF_TRANSFER_LINEAR: u32 = 1;
const KHR_DF_SAMPLE_FLOAT_SIGNED: u32 = 0x80 | 0x40;
/// Channel ids of R, G, B and A in the RGBSDA model.
const CHANNELS: [u32; 4] = [0, 1, 2, 15];
const FLOAT_MINUS_ONE: u32 = 0xBF80_0000;
const FLOAT_ONE: u32 = 0x3F80_0000;

fn vk_format(format: TexelFormat) -> u32 {
    match format {
        TexelFormat::Rgba32F => VK_R32G32B32A32_SFLOAT,
        TexelFormat::Rgba16F => VK_R16G16B16A16_SFLOAT,
        TexelFormat::Rgb9e5 => VK_E5B9G9R9_UFLOAT_PACK32,
    }
}

/// The type size of the header: a float's bytes, or the packed word's.
fn type_size(format: TexelFormat) -> u32 {
    match format {
        TexelFormat::Rgba32F => 4,
        TexelFormat::Rgba16F => 2,
        TexelFormat::Rgb9e5 => 4,
    }
}

/// The data format descriptor, with its leading total size.
fn descriptor(format: TexelFormat) -> Vec<u8> {
    // (bit offset, bit length, channel and qualifiers, lower, upper)
    let samples: Vec<[u32; 5]> = match format {
        TexelFormat::Rgb9e5 => (0..3)
            .flat_map(|c| {
                [
                    [9 * c, 9, CHANNELS[c as usize], 0, RGB9E5_MANTISSA_UPPER],
                    [
                        27,
                        5,
                        CHANNELS[c as usize] | KHR_DF_SAMPLE_EXPONENT,
                        RGB9E5_EXPONENT_LOWER,
                        RGB9E5_EXPONENT_UPPER,
                    ],
                ]
            })
            .collect(),
        _ => {
            let bits = 8 * format.bytes() as u32 / 4;
            (0..4)
                .map(|k| {
                    [
                        k * bits,
                        bits,
                        CHANNELS[k as usize] | KHR_DF_SAMPLE_FLOAT_SIGNED,
                        FLOAT_MINUS_ONE,
                        FLOAT_ONE,
                    ]
                })
                .collect()
        }
    };
    let block_size = 24 + 16 * samples.len() as u32;
    let mut words = vec![
        4 + block_size,
        0, // vendor Khronos, descriptor type basic
        KHR_DF_VERSION_1_3 | (block_size << 16),
        KHR_DF_MODEL_RGBSDA | (KHR_DF_PRIMARIES_BT709 << 8) | (KHR_DF_TRANSFER_LINEAR << 16),
        0, // a 1x1x1x1 texel block
        format.bytes() as u32,
        0,
    ];
    for [offset, length, channel, lower, upper] in samples {
        words.push(offset | ((length - 1) << 16) | (channel << 24));
        words.push(0);
        words.push(lower);
        words.push(upper);
    }
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

/// Key-value data: `KTXwriter` first, then `keys` (which must sort after
/// it and among themselves), each value NUL-terminated and padded to 4.
fn key_values(keys: &[(String, String)]) -> Vec<u8> {
    let writer = (
        "KTXwriter".to_string(),
        format!("lightprobe {}", env!("CARGO_PKG_VERSION")),
    );
    let mut entries: Vec<&(String, String)> = std::iter::once(&writer).chain(keys).collect();
    entries.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));
    let mut out = Vec::new();
    for (key, value) in entries {
        let len = key.len() + 1 + value.len() + 1;
        out.extend_from_slice(&(len as u32).to_le_bytes());
        out.extend_from_slice(key.as_bytes());
        out.push(0);
        out.extend_from_slice(value.as_bytes());
        out.push(0);
        out.resize(out.len().next_multiple_of(4), 0);
    }
    out
}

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

/// Every level of the cube map in the KTX2 file `path`, largest first.
pub(crate) fn read(path: &Path, limits: &Limits) -> Result<Vec<EnvMap>, IoError> {
    let data = super::read_whole(path)?;
    let b = Bytes { path, data: &data };
    if b.slice(0, 12, "the identifier")? != IDENTIFIER {
        return Err(IoError::decode(path, "no KTX 2.0 identifier"));
    }
    let word = |k: usize| b.u32(12 + 4 * k, "the header");
    let format = match word(0)? {
        VK_R32G32B32A32_SFLOAT => TexelFormat::Rgba32F,
        VK_R16G16B16A16_SFLOAT => TexelFormat::Rgba16F,
        VK_E5B9G9R9_UFLOAT_PACK32 => TexelFormat::Rgb9e5,
        other => {
            return Err(IoError::unsupported(
                path,
                format!("vkFormat {other} (only 109, R32G32B32A32_SFLOAT, 97, R16G16B16A16_SFLOAT, and 123, E5B9G9R9_UFLOAT_PACK32, are read)"),
            ))
        }
    };
    let (width, height, depth) = (word(2)?, word(3)?, word(4)?);
    let (layers, faces, level_count, scheme) = (word(5)?, word(6)?, word(7)?, word(8)?);
    if faces != 6 || depth != 0 || layers > 1 {
        return Err(IoError::unsupported(
            path,
            format!("{faces} faces, {layers} layers, depth {depth} (one cube map is read)"),
        ));
    }
    if scheme != 0 {
        return Err(IoError::unsupported(
            path,
            format!("supercompression scheme {scheme}"),
        ));
    }
    if width != height {
        return Err(IoError::decode(
            path,
            format!("cube faces of {width}x{height} are not square"),
        ));
    }
    let (n, count) = (width as usize, level_count.max(1) as usize);
    check_limits(path, n, count, limits)?;
    (0..count)
        .map(|m| {
            let entry = HEADER_BYTES + LEVEL_INDEX_ENTRY * m;
            let offset = b.u64(entry, "the level index")?;
            let len = b.u64(entry + 8, "the level index")?;
            let want = level_bytes(n, m, format);
            if len != want as u64 {
                return Err(IoError::decode(
                    path,
                    format!(
                        "level {m} has {len} bytes, not the {want} of six {0}x{0} faces",
                        level_side(n, m)
                    ),
                ));
            }
            let offset = usize::try_from(offset).unwrap_or(usize::MAX);
            let bytes = b.slice(offset, want, &format!("level {m}"))?;
            decode_level(path, level_side(n, m), bytes, format)
        })
        .collect()
}
