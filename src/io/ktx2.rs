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
//! Cube maps (`faceCount` 6, `layerCount` 0 or 1, no depth) in any of the
//! three formats above and without supercompression; anything else is
//! [`IoError::Unsupported`] naming what was found. Every field is checked
//! before a texel is decoded, as the KTX 2.0 specification's rules say,
//! and a file that breaks one is [`IoError::Decode`] naming the field, the
//! value and what was expected:
//! - the header: `typeSize` that of `vkFormat`; square faces of at least
//!   1 x 1, `pixelDepth` 0; `levelCount` at most `floor(log2 N) + 1` (0
//!   meaning one level); `supercompressionScheme` 0;
//! - the index: the descriptor right after the level index, as long as
//!   `vkFormat`'s; the key-value data right after it (offset 0 when there
//!   is none); no global data;
//! - the level index: each level as long as six faces of its side,
//!   compressed and not, smallest first in the file at the next multiple
//!   of the texel size, the padding zero, and the file ending where level
//!   0 does (shorter is [`IoError::Truncated`]);
//! - the data format descriptor: every field of the basic block the
//!   Khronos Data Format specification defines for `vkFormat` (vendor,
//!   type, version 1.3, block size, colour model RGBSDA, linear transfer,
//!   a 1x1x1x1 block, `bytesPlane`s, and each sample's bit offset and
//!   length, channel, qualifiers, position and bounds), except that the
//!   primaries may be BT.709 or unspecified (others are read unconverted,
//!   so they are unsupported) and alpha may be premultiplied;
//! - the key-value data: entries that fill `kvdByteLength`, keys UTF-8,
//!   NUL-terminated, without a byte order mark, sorted and unique, zero
//!   padding; `KTXorientation` `rd` and a `KTXswizzle` that keeps R, G, B
//!   in place; no key of another texture type, no unknown `KTX` key.
//!
//! Sizes are checked against [`Limits`] and the file read no further than
//! the index announces before anything is allocated.

use super::container::{
    check_chain, check_limits, checked_face_bytes, decode_level, encode_level, level_bytes,
    level_side, max_levels, too_large, Bytes, Source, TexelFormat,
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

/// Byte offsets of the header words (after the 12-byte identifier).
const AT_VK_FORMAT: usize = 12;
const AT_INDEX: usize = 48;
const KHR_DF_VENDOR_KHRONOS: u32 = 0;
const KHR_DF_DESCRIPTOR_BASIC: u32 = 0;
const KHR_DF_PRIMARIES_UNSPECIFIED: u32 = 0;
/// `KHR_DF_PRIMARIES_ADOBERGB`, the last primaries of the Khronos Data
/// Format specification 1.3.
const KHR_DF_PRIMARIES_MAX: u32 = 11;
const KHR_DF_FLAG_ALPHA_PREMULTIPLIED: u32 = 1;
/// Bytes of the basic descriptor block before its samples, and of a sample.
const BASIC_BLOCK_HEAD: usize = 24;
const SAMPLE_BYTES: usize = 16;
/// Key-value entries and their values are padded to 4 bytes.
const KVD_ALIGN: usize = 4;
/// `KTXorientation` of a cube map's faces (the KTX 2.0 specification
/// requires `rd`), and the swizzles that leave R, G and B in place.
const CUBE_ORIENTATION: &[u8] = b"rd\0";
const PLAIN_SWIZZLES: [&[u8]; 6] = [
    b"rgba\0", b"rgb1\0", b"rgb0\0", b"rgbr\0", b"rgbg\0", b"rgbb\0",
];

fn vk_format_name(format: TexelFormat) -> &'static str {
    match format {
        TexelFormat::Rgba32F => "R32G32B32A32_SFLOAT",
        TexelFormat::Rgba16F => "R16G16B16A16_SFLOAT",
        TexelFormat::Rgb9e5 => "E5B9G9R9_UFLOAT_PACK32",
    }
}

fn primaries_name(p: u32) -> &'static str {
    [
        "unspecified",
        "BT.709",
        "BT.601 EBU",
        "BT.601 SMPTE",
        "BT.2020",
        "CIE XYZ",
        "ACES",
        "ACEScc",
        "NTSC 1953",
        "PAL 525",
        "Display P3",
        "Adobe RGB",
    ]
    .get(p as usize)
    .copied()
    .unwrap_or("unknown")
}

/// What the header and index announce, once checked.
struct Layout {
    format: TexelFormat,
    side: usize,
    /// Where each level's bytes lie (largest first), and the file's end.
    levels: Vec<(usize, usize)>,
    end: usize,
    dfd: (usize, usize),
    kvd: (usize, usize),
}

/// Checks the header words and the index in `b` (the file's first bytes,
/// through the level index) and returns the layout they announce.
fn check_header(source: &mut Source, path: &Path, limits: &Limits) -> Result<Layout, IoError> {
    let b = Bytes {
        path,
        data: source.fill(HEADER_BYTES)?,
    };
    if b.slice(0, 12, "the identifier")? != IDENTIFIER {
        return Err(IoError::decode(path, "no KTX 2.0 identifier"));
    }
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let unsupported = |detail: String| Err(IoError::unsupported(path, detail));
    let word = |k: usize| b.u32(AT_VK_FORMAT + 4 * k, "the header");
    let format = match word(0)? {
        VK_R32G32B32A32_SFLOAT => TexelFormat::Rgba32F,
        VK_R16G16B16A16_SFLOAT => TexelFormat::Rgba16F,
        VK_E5B9G9R9_UFLOAT_PACK32 => TexelFormat::Rgb9e5,
        other => {
            return unsupported(format!(
                "vkFormat {other} (only 109, R32G32B32A32_SFLOAT, 97, R16G16B16A16_SFLOAT, and 123, E5B9G9R9_UFLOAT_PACK32, are read)"
            ))
        }
    };
    let vk = format!(
        "vkFormat {} ({})",
        vk_format(format),
        vk_format_name(format)
    );
    let type_size_found = word(1)?;
    if type_size_found != type_size(format) {
        return corrupt(format!(
            "typeSize {type_size_found} ({vk} has typeSize {})",
            type_size(format)
        ));
    }
    let (width, height, depth) = (word(2)?, word(3)?, word(4)?);
    let (layers, faces, level_count, scheme) = (word(5)?, word(6)?, word(7)?, word(8)?);
    match faces {
        6 => {}
        1 => return unsupported("faceCount 1: a 2D texture or array, not a cube map".to_string()),
        other => return corrupt(format!("faceCount {other} (6 for a cube map, 1 otherwise)")),
    }
    if layers > 1 {
        return unsupported(format!(
            "layerCount {layers}: an array of {layers} cube maps (one is read)"
        ));
    }
    if width == 0 {
        return corrupt("pixelWidth 0: a cube face has at least one texel".to_string());
    }
    if height != width {
        return corrupt(format!(
            "pixelWidth {width} and pixelHeight {height} differ (cube faces are square)"
        ));
    }
    if depth != 0 {
        return corrupt(format!("pixelDepth {depth} (a cube map has pixelDepth 0)"));
    }
    match scheme {
        0 => {}
        1..=3 => {
            let name = ["BasisLZ", "Zstandard", "ZLIB"][scheme as usize - 1];
            return unsupported(format!(
                "supercompressionScheme {scheme} ({name}); only uncompressed levels (0) are read"
            ));
        }
        0x1_0000..=0x1_FFFF => {
            return unsupported(format!(
                "supercompressionScheme 0x{scheme:x}, a vendor scheme; only uncompressed levels (0) are read"
            ))
        }
        other => return corrupt(format!("supercompressionScheme {other} is reserved")),
    }
    let n = width as usize;
    // levelCount 0: the base level only, the others for a loader to make.
    let count = (level_count as usize).max(1);
    if count > max_levels(n) {
        return corrupt(format!(
            "levelCount {level_count} for faces of {n}x{n} (at most {}: the levels end at 1x1)",
            max_levels(n)
        ));
    }
    check_limits(path, n, limits)?;

    // The index: the descriptor right after the level index, the
    // key-value data right after it, no global data.
    let index_end = HEADER_BYTES + LEVEL_INDEX_ENTRY * count;
    let b = Bytes {
        path,
        data: source.fill(index_end)?,
    };
    let index = |k: usize| b.u32(AT_INDEX + 4 * k, "the index");
    let (dfd_offset, dfd_len) = (index(0)? as usize, index(1)? as usize);
    let (kvd_offset, kvd_len) = (index(2)? as usize, index(3)? as usize);
    let sgd_offset = b.u64(AT_INDEX + 16, "the index")?;
    let sgd_len = b.u64(AT_INDEX + 24, "the index")?;
    if dfd_offset != index_end {
        return corrupt(format!(
            "dfdByteOffset {dfd_offset} (the descriptor follows the level index of {count} levels, at {index_end})"
        ));
    }
    let dfd_want = descriptor(format).len();
    if dfd_len != dfd_want {
        return corrupt(format!(
            "dfdByteLength {dfd_len} (the descriptor of {vk} has {dfd_want} bytes)"
        ));
    }
    let dfd_end = dfd_offset + dfd_len;
    if kvd_len == 0 && kvd_offset != 0 {
        return corrupt(format!(
            "kvdByteOffset {kvd_offset} with kvdByteLength 0 (expected 0)"
        ));
    }
    if kvd_len != 0 && kvd_offset != dfd_end {
        return corrupt(format!(
            "kvdByteOffset {kvd_offset} (the key-value data follows the descriptor, at {dfd_end})"
        ));
    }
    if sgd_offset != 0 || sgd_len != 0 {
        return corrupt(format!(
            "sgdByteOffset {sgd_offset}, sgdByteLength {sgd_len} (no supercompression has no global data: expected 0, 0)"
        ));
    }

    // The level index: smallest level first in the file, each at the next
    // multiple of lcm(texel size, 4) (the texel size for these formats).
    let align = format.bytes();
    let kvd_end = dfd_end + kvd_len;
    let data_start = kvd_end.next_multiple_of(align);
    let what = format!("six faces of {n}x{n} in {count} levels");
    let mut levels = vec![(0usize, 0usize); count];
    let mut at = data_start;
    for m in (0..count).rev() {
        let len = checked_face_bytes(n, m, format)
            .and_then(|f| f.checked_mul(6))
            .ok_or_else(|| too_large(path, &what))?;
        at = at.next_multiple_of(align);
        levels[m] = (at, len);
        at = at.checked_add(len).ok_or_else(|| too_large(path, &what))?;
    }
    for (m, &(offset, len)) in levels.iter().enumerate() {
        let entry = HEADER_BYTES + LEVEL_INDEX_ENTRY * m;
        let side = level_side(n, m);
        let found = [
            b.u64(entry, "the level index")?,
            b.u64(entry + 8, "the level index")?,
            b.u64(entry + 16, "the level index")?,
        ];
        for (name, value) in [
            ("byteLength", found[1]),
            ("uncompressedByteLength", found[2]),
        ] {
            if value != len as u64 {
                return corrupt(format!(
                    "level {m} {name} {value} (six {side}x{side} faces of {align}-byte texels are {len} bytes)"
                ));
            }
        }
        if found[0] != offset as u64 {
            return corrupt(format!(
                "level {m} byteOffset {} (expected {offset}: levels lie smallest first from the end of the key-value data at {kvd_end}, each at a multiple of {align})",
                found[0]
            ));
        }
    }
    Ok(Layout {
        format,
        side: n,
        levels,
        end: at,
        dfd: (dfd_offset, dfd_len),
        kvd: (kvd_offset, kvd_len),
    })
}

/// Compares the data format descriptor `found` with the one `vkFormat`
/// defines (the KTX 2.0 specification, "Data Format Descriptor",
/// Restrictions: the texel block dimensions, the bytes of the planes and
/// every field of every sample must match the format's definition), field
/// by field. Colour primaries may be BT.709 or unspecified (the texels are
/// read unconverted), the flags may mark alpha premultiplied (alpha is
/// ignored); the transfer function is linear.
fn check_descriptor(path: &Path, format: TexelFormat, found: &[u8]) -> Result<(), IoError> {
    let want = descriptor(format);
    let vk = format!(
        "vkFormat {} ({})",
        vk_format(format),
        vk_format_name(format)
    );
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let w =
        |bytes: &[u8], k: usize| u32::from_le_bytes(bytes[4 * k..4 * k + 4].try_into().unwrap());
    let (f, e) = (|k| w(found, k), |k| w(&want, k));
    let total = f(0);
    if total as usize != found.len() {
        return corrupt(format!(
            "descriptor dfdTotalSize {total} (dfdByteLength is {})",
            found.len()
        ));
    }
    let (vendor, kind) = (f(1) & 0x1_FFFF, f(1) >> 17);
    if vendor != KHR_DF_VENDOR_KHRONOS {
        return corrupt(format!(
            "descriptor vendorId {vendor} (expected 0, Khronos)"
        ));
    }
    if kind != KHR_DF_DESCRIPTOR_BASIC {
        return corrupt(format!(
            "descriptor descriptorType {kind} (expected 0, the basic descriptor block)"
        ));
    }
    let (version, block_size) = (f(2) & 0xFFFF, (f(2) >> 16) as usize);
    if version != KHR_DF_VERSION_1_3 {
        return corrupt(format!(
            "descriptor versionNumber {version} (expected {KHR_DF_VERSION_1_3}, Khronos Data Format 1.3)"
        ));
    }
    let samples = (want.len() - 4 - BASIC_BLOCK_HEAD) / SAMPLE_BYTES;
    if block_size != found.len() - 4 {
        let counted = match block_size.checked_sub(BASIC_BLOCK_HEAD) {
            Some(s) if s % SAMPLE_BYTES == 0 => format!(", {} samples", s / SAMPLE_BYTES),
            _ => String::new(),
        };
        return corrupt(format!(
            "descriptor descriptorBlockSize {block_size}{counted} (expected {}: {samples} samples for {vk})",
            found.len() - 4
        ));
    }
    let byte = |word: u32, k: u32| (word >> (8 * k)) & 0xFF;
    let (model, primaries) = (byte(f(3), 0), byte(f(3), 1));
    let (transfer, flags) = (byte(f(3), 2), byte(f(3), 3));
    if model != KHR_DF_MODEL_RGBSDA {
        return corrupt(format!(
            "descriptor colorModel {model} (expected {KHR_DF_MODEL_RGBSDA}, RGBSDA, for {vk})"
        ));
    }
    if primaries > KHR_DF_PRIMARIES_MAX {
        return corrupt(format!(
            "descriptor colorPrimaries {primaries} (no such primaries; 0 to {KHR_DF_PRIMARIES_MAX})"
        ));
    }
    if primaries != KHR_DF_PRIMARIES_BT709 && primaries != KHR_DF_PRIMARIES_UNSPECIFIED {
        return Err(IoError::unsupported(
            path,
            format!(
                "descriptor colorPrimaries {primaries} ({}): texels are read unconverted, so only BT.709 (1) or unspecified (0)",
                primaries_name(primaries)
            ),
        ));
    }
    if transfer != KHR_DF_TRANSFER_LINEAR {
        return corrupt(format!(
            "descriptor transferFunction {transfer} (expected {KHR_DF_TRANSFER_LINEAR}, linear, for {vk})"
        ));
    }
    if flags & !KHR_DF_FLAG_ALPHA_PREMULTIPLIED != 0 {
        return corrupt(format!(
            "descriptor flags 0x{flags:x} (expected 0, or 1 for premultiplied alpha)"
        ));
    }
    for k in 0..4 {
        let (got, exp) = (byte(f(4), k), byte(e(4), k));
        if got != exp {
            return corrupt(format!(
                "descriptor texelBlockDimension{k} {got} (expected {exp}: one texel a block)"
            ));
        }
    }
    for k in 0..8u32 {
        let at = 5 + (k / 4) as usize;
        let (got, exp) = (byte(f(at), k % 4), byte(e(at), k % 4));
        if got != exp {
            return corrupt(format!(
                "descriptor bytesPlane{k} {got} (expected {exp} for {vk})"
            ));
        }
    }
    for s in 0..samples {
        let at = 7 + 4 * s;
        let (got, exp) = (f(at), e(at));
        let fields: [(&str, u32, u32); 4] = [
            ("bitOffset", got & 0xFFFF, exp & 0xFFFF),
            ("bitLength", byte(got, 2), byte(exp, 2)),
            ("channelType", (got >> 24) & 0xF, (exp >> 24) & 0xF),
            // KHR_DF_SAMPLE_DATATYPE_LINEAR, EXPONENT, SIGNED, FLOAT.
            ("qualifiers", (got >> 28) << 4, (exp >> 28) << 4),
        ];
        let positions = (0..4).map(|k| {
            let name = [
                "samplePosition0",
                "samplePosition1",
                "samplePosition2",
                "samplePosition3",
            ];
            (name[k as usize], byte(f(at + 1), k), byte(e(at + 1), k))
        });
        let bounds = [
            ("sampleLower", f(at + 2), e(at + 2)),
            ("sampleUpper", f(at + 3), e(at + 3)),
        ];
        let mismatch = fields
            .into_iter()
            .chain(positions)
            .chain(bounds)
            .find(|(_, got, exp)| got != exp);
        if let Some((name, got, exp)) = mismatch {
            return corrupt(format!(
                "descriptor sample {s} {name} {got} (expected {exp} for {vk})"
            ));
        }
    }
    Ok(())
}

/// Checks the key-value data `kvd` (KTX 2.0 specification, "Key/Value
/// Data"): entries that fill it exactly, each at least a 1-byte key and
/// its NUL, keys UTF-8 without a byte order mark, sorted by code point and
/// unique, padding zero; and the keys of the specification that would
/// change what the texels mean (an orientation other than `rd`, a swizzle
/// that moves R, G or B, metadata of other texture types) or that name no
/// key of it (`KTX`/`ktx` are reserved) refused.
fn check_key_values(path: &Path, format: TexelFormat, kvd: &[u8]) -> Result<(), IoError> {
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let mut at = 0;
    let mut previous: Option<&[u8]> = None;
    let mut entry = 0;
    while at < kvd.len() {
        let left = kvd.len() - at;
        if left < 4 {
            return corrupt(format!(
                "key-value entry {entry}: {left} bytes left of kvdByteLength {}, too few for a keyAndValueByteLength",
                kvd.len()
            ));
        }
        let len = u32::from_le_bytes(kvd[at..at + 4].try_into().unwrap()) as usize;
        if len < 2 {
            return corrupt(format!(
                "key-value entry {entry}: keyAndValueByteLength {len} (at least 2: a 1-byte key and its NUL)"
            ));
        }
        if len > left - 4 {
            return corrupt(format!(
                "key-value entry {entry}: keyAndValueByteLength {len} runs past kvdByteLength {} ({} bytes left)",
                kvd.len(),
                left - 4
            ));
        }
        let pair = &kvd[at + 4..at + 4 + len];
        let Some(nul) = pair.iter().position(|&c| c == 0) else {
            return corrupt(format!(
                "key-value entry {entry}: the key has no NUL terminator"
            ));
        };
        let (key, value) = (&pair[..nul], &pair[nul + 1..]);
        let shown = String::from_utf8_lossy(key);
        if key.is_empty() {
            return corrupt(format!("key-value entry {entry}: an empty key"));
        }
        if key.starts_with(b"\xEF\xBB\xBF") {
            return corrupt(format!(
                "key-value entry {entry}: key {shown:?} starts with a byte order mark"
            ));
        }
        if std::str::from_utf8(key).is_err() {
            return corrupt(format!(
                "key-value entry {entry}: key {shown:?} is not UTF-8"
            ));
        }
        // UTF-8 byte order is code point order.
        if let Some(prev) = previous {
            if key == prev {
                return corrupt(format!(
                    "key-value entry {entry}: key {shown:?} appears twice"
                ));
            }
            if key < prev {
                return corrupt(format!(
                    "key-value entry {entry}: key {shown:?} sorts before {:?} (keys are sorted by code point)",
                    String::from_utf8_lossy(prev)
                ));
            }
        }
        check_known_key(path, format, entry, key, value)?;
        let end = at + 4 + len.next_multiple_of(KVD_ALIGN);
        if end > kvd.len() {
            return corrupt(format!(
                "key-value entry {entry}: its padding runs past kvdByteLength {}",
                kvd.len()
            ));
        }
        if let Some(p) = kvd[at + 4 + len..end].iter().find(|&&c| c != 0) {
            return corrupt(format!(
                "key-value entry {entry}: valuePadding byte {p} (padding is 0)"
            ));
        }
        previous = Some(key);
        at = end;
        entry += 1;
    }
    Ok(())
}

/// The value rules of the keys the KTX 2.0 specification defines.
fn check_known_key(
    path: &Path,
    format: TexelFormat,
    entry: usize,
    key: &[u8],
    value: &[u8],
) -> Result<(), IoError> {
    let name = String::from_utf8_lossy(key);
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let text = |v: &[u8]| {
        v.split_last()
            .filter(|(&last, body)| last == 0 && std::str::from_utf8(body).is_ok())
            .is_some()
    };
    let shown = || {
        String::from_utf8_lossy(value)
            .trim_end_matches('\0')
            .to_string()
    };
    match key {
        b"KTXwriter" | b"KTXwriterScParams" | b"KTXastcDecodeMode" if !text(value) => {
            corrupt(format!(
                "key-value entry {entry}: {name}'s value is not a NUL-terminated UTF-8 string"
            ))
        }
        b"KTXorientation" if value != CUBE_ORIENTATION => Err(IoError::unsupported(
            path,
            format!(
                "KTXorientation {:?}: cube faces are read in orientation \"rd\", the one the specification allows them",
                shown()
            ),
        )),
        b"KTXswizzle" if !PLAIN_SWIZZLES.contains(&value) => Err(IoError::unsupported(
            path,
            format!(
                "KTXswizzle {:?}: texels are read with R, G and B in place (rgba)",
                shown()
            ),
        )),
        b"KTXwriter" | b"KTXwriterScParams" | b"KTXastcDecodeMode" | b"KTXorientation"
        | b"KTXswizzle" => Ok(()),
        b"KTXcubemapIncomplete" | b"KTXanimData" => corrupt(format!(
            "key-value entry {entry}: {name} in a cube map with faceCount 6; it belongs to arrays"
        )),
        b"KTXglFormat" | b"KTXdxgiFormat__" | b"KTXmetalPixelFormat" => corrupt(format!(
            "key-value entry {entry}: {name} with vkFormat {} (it is for VK_FORMAT_UNDEFINED only)",
            vk_format(format)
        )),
        _ if key.starts_with(b"KTX") || key.starts_with(b"ktx") => corrupt(format!(
            "key-value entry {entry}: key {name:?} starts with KTX or ktx, which are reserved, and the specification defines no such key"
        )),
        _ => Ok(()),
    }
}

/// Every level of the cube map in the KTX2 file `path`, largest first.
pub(crate) fn read(path: &Path, limits: &Limits) -> Result<Vec<EnvMap>, IoError> {
    let mut source = Source::open(path)?;
    let layout = check_header(&mut source, path, limits)?;
    let (n, format) = (layout.side, layout.format);
    let data = source.exactly(
        layout.end,
        &format!(
            "the header and six faces of {n}x{n} in {} levels",
            layout.levels.len()
        ),
    )?;
    let (dfd_at, dfd_len) = layout.dfd;
    check_descriptor(path, format, &data[dfd_at..dfd_at + dfd_len])?;
    let (kvd_at, kvd_len) = layout.kvd;
    check_key_values(path, format, &data[kvd_at..kvd_at + kvd_len])?;
    // mipPadding: zero bytes before each level, from the end of the
    // key-value data (which is the descriptor's end when there is none).
    let mut padding_from = dfd_at + dfd_len + kvd_len;
    for &(offset, len) in layout.levels.iter().rev() {
        if let Some(k) = (padding_from..offset).find(|&k| data[k] != 0) {
            return Err(IoError::decode(
                path,
                format!("mipPadding byte {} at offset {k} (padding is 0)", data[k]),
            ));
        }
        padding_from = offset + len;
    }
    layout
        .levels
        .iter()
        .enumerate()
        .map(|(m, &(offset, len))| {
            decode_level(path, level_side(n, m), &data[offset..offset + len], format)
        })
        .collect()
}
