//! Reading a KTX2 cube map: the header and the index checked field by
//! field, then the levels.
//!
//! Rules:
//! - The header: `typeSize` that of `vkFormat`; `faceCount` 6,
//!   `layerCount` 0 or 1; square faces of at least 1 x 1, `pixelDepth`
//!   0; `levelCount` at most `floor(log2 N) + 1` (0 meaning one level);
//!   `supercompressionScheme` 0 or 2 (Zstandard). Another texture type,
//!   layer count or scheme is unsupported, a value no file may hold is a
//!   decode error.
//! - The index: the descriptor right after the level index, as long as
//!   `vkFormat`'s; the key-value data right after it (offset 0 when there
//!   is none); no global data.
//! - The level index: each level's `uncompressedByteLength` that of six
//!   faces of its side (checked first, before anything is allocated).
//!   Uncompressed, `byteLength` the same, smallest first in the file at
//!   the next multiple of the texel size, the padding zero. Zstandard,
//!   `byteLength` at least 1, smallest first from the end of the
//!   key-value data, each level right after the one before (required
//!   alignment 1, no padding). The file ends where level 0 does (shorter
//!   is truncated).
//! - Zstandard levels are decompressed by [`super::zstd`]'s rules into
//!   exactly their `uncompressedByteLength`, then decoded as the
//!   uncompressed ones.
//! - Sizes are checked against [`Limits`] before the index is read, and
//!   the file is read no further than the index announces.

use super::dfd::{check_descriptor, descriptor};
use super::kvd::check_key_values;
use super::zstd::decompress;
use super::{
    type_size, vk_label, HEADER_BYTES, IDENTIFIER, LEVEL_INDEX_ENTRY, VK_B10G11R11_UFLOAT_PACK32,
    VK_BC6H_UFLOAT_BLOCK, VK_E5B9G9R9_UFLOAT_PACK32, VK_R16G16B16A16_SFLOAT,
    VK_R32G32B32A32_SFLOAT, ZSTD_SCHEME,
};
use crate::envmap::EnvMap;
use crate::io::container::{
    check_limits, checked_face_bytes, decode_level, level_bytes, level_side, max_levels, too_large,
    Bytes, Source, TexelFormat,
};
use crate::io::{IoError, Limits};
use std::path::Path;

/// Byte offsets of the header words (after the 12-byte identifier).
const AT_VK_FORMAT: usize = 12;
const AT_INDEX: usize = 48;

/// Where a part of the file lies: its byte offset and length.
type Span = (usize, usize);

/// What the header and index announce, once checked.
struct Layout {
    format: TexelFormat,
    side: usize,
    /// Whether the levels are Zstandard frames (scheme 2).
    zstd: bool,
    /// Where each level's stored bytes lie (largest first), and the
    /// file's end.
    levels: Vec<(usize, usize)>,
    end: usize,
    dfd: Span,
    kvd: Span,
}

/// Checks the header words and the index (module rules) and returns the
/// layout they announce; the file is read as far as the level index.
fn check_header(source: &mut Source, path: &Path, limits: &Limits) -> Result<Layout, IoError> {
    let b = Bytes {
        path,
        data: source.fill(HEADER_BYTES)?,
    };
    let (format, n, count, zstd) = check_words(&b)?;
    check_limits(path, n, limits)?;
    let index_end = HEADER_BYTES + LEVEL_INDEX_ENTRY * count;
    let b = Bytes {
        path,
        data: source.fill(index_end)?,
    };
    let (dfd, kvd) = check_index(&b, format, count)?;
    let (levels, end) = check_level_index(&b, format, (n, count), zstd, dfd.0 + dfd.1 + kvd.1)?;
    Ok(Layout {
        format,
        side: n,
        zstd,
        levels,
        end,
        dfd,
        kvd,
    })
}

/// The identifier and the nine header words: the texel format, the face
/// side, the level count and whether the levels are Zstandard frames.
fn check_words(b: &Bytes) -> Result<(TexelFormat, usize, usize, bool), IoError> {
    let path = b.path;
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
        VK_B10G11R11_UFLOAT_PACK32 => TexelFormat::R11g11b10,
        VK_BC6H_UFLOAT_BLOCK => TexelFormat::Bc6h(Default::default()),
        other => {
            return unsupported(format!(
                "vkFormat {other} (only 109, R32G32B32A32_SFLOAT, 97, R16G16B16A16_SFLOAT, 123, E5B9G9R9_UFLOAT_PACK32, 122, B10G11R11_UFLOAT_PACK32, and 143, BC6H_UFLOAT_BLOCK, are read)"
            ))
        }
    };
    let vk = vk_label(format);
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
    let read_schemes = "only 0, none, and 2, Zstandard, are read";
    let zstd = match scheme {
        0 => false,
        ZSTD_SCHEME => true,
        1 | 3 => {
            let name = if scheme == 1 { "BasisLZ" } else { "ZLIB" };
            return unsupported(format!(
                "supercompressionScheme {scheme} ({name}) is not read ({read_schemes})"
            ));
        }
        0x1_0000..=0x1_FFFF => {
            return unsupported(format!(
                "supercompressionScheme 0x{scheme:x}, a vendor scheme, is not read ({read_schemes})"
            ))
        }
        other => return corrupt(format!("supercompressionScheme {other} is reserved")),
    };
    let n = width as usize;
    // levelCount 0: the base level only, the others for a loader to make.
    let count = (level_count as usize).max(1);
    if count > max_levels(n) {
        return corrupt(format!(
            "levelCount {level_count} for faces of {n}x{n} (at most {}: the levels end at 1x1)",
            max_levels(n)
        ));
    }
    Ok((format, n, count, zstd))
}

/// The descriptor's and the key-value data's offsets and lengths: the
/// descriptor right after the level index of `count` levels, the
/// key-value data right after it, no global data.
fn check_index(b: &Bytes, format: TexelFormat, count: usize) -> Result<(Span, Span), IoError> {
    let path = b.path;
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let vk = vk_label(format);
    let index_end = HEADER_BYTES + LEVEL_INDEX_ENTRY * count;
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

    Ok(((dfd_offset, dfd_len), (kvd_offset, kvd_len)))
}

/// Where each level of six faces of side `n` lies (largest first), and
/// the file's end, as the level index must say: smallest level first in
/// the file from `kvd_end`, the end of the key-value data; uncompressed
/// each at the next multiple of lcm(texel size, 4) (the texel size for
/// these formats) and as long as its six faces, Zstandard (`zstd`) each
/// right after the one before and as long as its frame (at least 1
/// byte). Every `uncompressedByteLength` is that of the six faces.
fn check_level_index(
    b: &Bytes,
    format: TexelFormat,
    (n, count): (usize, usize),
    zstd: bool,
    kvd_end: usize,
) -> Result<(Vec<(usize, usize)>, usize), IoError> {
    let path = b.path;
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let align = if zstd { 1 } else { format.bytes() };
    let unit = if format.is_block_compressed() {
        "block"
    } else {
        "texel"
    };
    let what = format!("six faces of {n}x{n} in {count} levels");
    let mut levels = vec![(0usize, 0usize); count];
    let mut at = kvd_end;
    for m in (0..count).rev() {
        let len = checked_face_bytes(n, m, format)
            .and_then(|f| f.checked_mul(6))
            .ok_or_else(|| too_large(path, &what))?;
        let entry = HEADER_BYTES + LEVEL_INDEX_ENTRY * m;
        let side = level_side(n, m);
        let size = format.bytes();
        let [offset, stored, uncompressed] =
            [0, 8, 16].map(|k| b.u64(entry + k, "the level index"));
        let (offset, stored, uncompressed) = (offset?, stored?, uncompressed?);
        let names: &[(&str, u64)] = if zstd {
            &[("uncompressedByteLength", uncompressed)]
        } else {
            &[
                ("byteLength", stored),
                ("uncompressedByteLength", uncompressed),
            ]
        };
        for &(name, value) in names {
            if value != len as u64 {
                return corrupt(format!(
                    "level {m} {name} {value} (six {side}x{side} faces of {size}-byte {unit}s are {len} bytes)"
                ));
            }
        }
        if zstd && stored == 0 {
            return corrupt(format!(
                "level {m} byteLength 0 (a Zstandard frame has at least one byte)"
            ));
        }
        at = at.next_multiple_of(align);
        if offset != at as u64 {
            let rule = if zstd {
                format!("Zstandard levels lie smallest first from the end of the key-value data at {kvd_end}, each right after the one before")
            } else {
                format!("levels lie smallest first from the end of the key-value data at {kvd_end}, each at a multiple of {align}")
            };
            return corrupt(format!(
                "level {m} byteOffset {offset} (expected {at}: {rule})"
            ));
        }
        let stored = usize::try_from(stored).map_err(|_| too_large(path, &what))?;
        levels[m] = (at, stored);
        at = at
            .checked_add(stored)
            .ok_or_else(|| too_large(path, &what))?;
    }
    Ok((levels, at))
}

/// Every level of the cube map in the KTX2 file `path`, largest first.
pub(crate) fn read(path: &Path, limits: &Limits) -> Result<Vec<EnvMap>, IoError> {
    let mut source = Source::open(path)?;
    let layout = check_header(&mut source, path, limits)?;
    let (n, format) = (layout.side, layout.format);
    let stored = if layout.zstd {
        "the Zstandard frames of"
    } else {
        "six faces of"
    };
    let data = source.exactly(
        layout.end,
        &format!(
            "the header and {stored} {n}x{n} in {} levels",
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
            let side = level_side(n, m);
            let stored = &data[offset..offset + len];
            if !layout.zstd {
                return decode_level(path, side, stored, format);
            }
            let what = format!("six {side}x{side} faces of {}-byte texels", format.bytes());
            // The six faces' size, which the level index was checked
            // against (and so fits usize).
            let bytes = decompress(path, m, stored, level_bytes(n, m, format), &what)?;
            decode_level(path, side, &bytes, format)
        })
        .collect()
}
