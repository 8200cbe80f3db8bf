//! KTX 2.0 (`.ktx2`) cube maps with their levels (Khronos KTX 2.0
//! specification).
//!
//! # Writing
//! - `vkFormat` `VK_FORMAT_R32G32B32A32_SFLOAT` (109, type size 4), or
//!   `VK_FORMAT_R16G16B16A16_SFLOAT` (97, type size 2) for half floats,
//!   or `VK_FORMAT_E5B9G9R9_UFLOAT_PACK32` (123, type size 4, six samples:
//!   each channel's mantissa and the shared exponent), or
//!   `VK_FORMAT_B10G11R11_UFLOAT_PACK32` (122, type size 4, three
//!   unsigned float samples R, G, B at bits 0, 11 and 22), or
//!   `VK_FORMAT_BC6H_UFLOAT_BLOCK` (143, type size 1, 16-byte blocks of
//!   4 x 4 texels, [`bc6h`](super::bc6h)'s rules);
//!   `faceCount` 6, `layerCount` 0, `pixelDepth` 0; no supercompression,
//!   or Zstandard (below).
//! - A basic data format descriptor (version 1.3): colour model RGBSDA,
//!   BT.709 primaries, linear transfer, one plane of the texel's bytes;
//!   for the two float formats four float signed samples R, G, B, A with
//!   the bounds -1.0 and 1.0 that the Khronos tools write for float
//!   formats, for `B10G11R11` three float unsigned ones with 0.0 and 1.0;
//!   for BC6H colour model BC6H, a 4x4 block of 16 bytes and one float
//!   unsigned sample of all 128 bits, bounds 0.0 and 1.0.
//! - Key-value data, sorted by key: `KTXwriter` naming the tool and
//!   version, then the caller's keys (`lightprobe.levels`: what each level
//!   holds).
//! - Levels in the file from the smallest to the largest, each at an
//!   offset that is a multiple of the texel size (16, 8 or 4; a BC6H
//!   block's 16; each also a multiple of 4); within a level the six faces
//!   in order (BC6H: each face's blocks row-major), each face's
//!   rows top first (the default orientation, `rd`). Faces follow
//!   [`container`](super::container)'s rules.
//!
//! # Zstandard supercompression
//! `supercompressionScheme` 2, as the KTX 2.0 specification defines it
//! (its "supercompressionScheme", "Scheme Notes", "Level Index" and
//! "mipPadding" sections) and KTX-Software's `ktx create --zstd` and
//! glTF-Transform (through KTX-Software, and ktx-parse's writer) lay it
//! out:
//! - each level compressed on its own, as one Zstandard frame of the
//!   level's uncompressed bytes (the six faces, without `mipPadding`):
//!   `vkFormat`, `typeSize` and the data format descriptor stay those of
//!   the uncompressed texels;
//! - the level index: `byteLength` the frame's size,
//!   `uncompressedByteLength` the six faces' size (which must be a
//!   multiple of 6, `faceCount` times `max(1, layerCount)`);
//! - the levels' required alignment is 1 when `supercompressionScheme`
//!   is not 0: no `mipPadding`, the smallest level right after the
//!   key-value data and each larger one right after the one before, the
//!   file ending where level 0 does;
//! - no supercompression global data: `sgdByteOffset` and
//!   `sgdByteLength` 0;
//! - `KTXwriterScParams` `--zstd LEVEL`, as `ktx create` writes it.
//!
//! The frames' parameters (level 1 to 22, one thread, no dictionary, the
//! content size in the header, a checksum) are [`zstd`]'s rules.
//!
//! # Reading
//! Cube maps (`faceCount` 6, `layerCount` 0 or 1, no depth) in any of the
//! five formats above, uncompressed or Zstandard-supercompressed; another
//! scheme (1 BasisLZ, 3 ZLIB, a vendor's) or anything else is
//! [`IoError::Unsupported`] naming what was found. Every field is checked
//! before a texel is decoded, as the KTX 2.0 specification's rules say,
//! and a file that breaks one is [`IoError::Decode`] naming the field, the
//! value and what was expected:
//! - the header: `typeSize` that of `vkFormat`; square faces of at least
//!   1 x 1, `pixelDepth` 0; `levelCount` at most `floor(log2 N) + 1` (0
//!   meaning one level); `supercompressionScheme` 0 or 2;
//! - the index: the descriptor right after the level index, as long as
//!   `vkFormat`'s; the key-value data right after it (offset 0 when there
//!   is none); no global data;
//! - the level index: each level's `uncompressedByteLength` that of six
//!   faces of its side, checked before anything is allocated; without
//!   supercompression `byteLength` the same, smallest first in the file
//!   at the next multiple of the texel size, the padding zero; with
//!   Zstandard `byteLength` at least 1, smallest first and packed as
//!   above; the file ending where level 0 does (shorter is
//!   [`IoError::Truncated`]);
//! - Zstandard levels: each decompressed into at most its
//!   `uncompressedByteLength` and filling it exactly, the checksum
//!   verified; a frame that fails is [`IoError::Decode`] naming the
//!   level;
//! - the data format descriptor: every field of the basic block the
//!   Khronos Data Format specification defines for `vkFormat` (vendor,
//!   type, version 1.3, block size, colour model RGBSDA (BC6H for BC6H),
//!   linear transfer, a 1x1x1x1 block (4x4x1x1 for BC6H), `bytesPlane`s, and each sample's bit offset and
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
//!
//! The parts, one file each: [`write`] (the file's layout), [`read`] (the
//! header, the index and the levels), [`dfd`] (the data format
//! descriptor, written and checked), [`kvd`] (the key-value data,
//! written and checked) and [`zstd`] (the levels' Zstandard frames).
//!
//! [`IoError::Unsupported`]: super::IoError::Unsupported
//! [`IoError::Decode`]: super::IoError::Decode
//! [`IoError::Truncated`]: super::IoError::Truncated
//! [`Limits`]: super::Limits

mod dfd;
mod kvd;
mod read;
mod write;
mod zstd;

pub(crate) use read::read;
pub(crate) use write::encode;
pub use zstd::{ZstdLevel, ZstdLevelError};

use super::container::TexelFormat;

const IDENTIFIER: [u8; 12] = [
    0xAB, b'K', b'T', b'X', b' ', b'2', b'0', 0xBB, b'\r', b'\n', 0x1A, b'\n',
];
const VK_R16G16B16A16_SFLOAT: u32 = 97;
const VK_R32G32B32A32_SFLOAT: u32 = 109;
const VK_E5B9G9R9_UFLOAT_PACK32: u32 = 123;
const VK_B10G11R11_UFLOAT_PACK32: u32 = 122;
const VK_BC6H_UFLOAT_BLOCK: u32 = 143;
/// Identifier, the nine header words and the index.
const HEADER_BYTES: usize = 80;
const LEVEL_INDEX_ENTRY: usize = 24;
/// `supercompressionScheme` of Zstandard.
const ZSTD_SCHEME: u32 = 2;

fn vk_format(format: TexelFormat) -> u32 {
    match format {
        TexelFormat::Rgba32F => VK_R32G32B32A32_SFLOAT,
        TexelFormat::Rgba16F => VK_R16G16B16A16_SFLOAT,
        TexelFormat::Rgb9e5 => VK_E5B9G9R9_UFLOAT_PACK32,
        TexelFormat::R11g11b10 => VK_B10G11R11_UFLOAT_PACK32,
        TexelFormat::Bc6h(_) => VK_BC6H_UFLOAT_BLOCK,
    }
}

/// The type size of the header: a float's bytes, or the packed word's;
/// 1 for a block-compressed format (the KTX 2.0 specification).
fn type_size(format: TexelFormat) -> u32 {
    match format {
        TexelFormat::Rgba32F => 4,
        TexelFormat::Rgba16F => 2,
        TexelFormat::Rgb9e5 | TexelFormat::R11g11b10 => 4,
        TexelFormat::Bc6h(_) => 1,
    }
}

fn vk_format_name(format: TexelFormat) -> &'static str {
    match format {
        TexelFormat::Rgba32F => "R32G32B32A32_SFLOAT",
        TexelFormat::Rgba16F => "R16G16B16A16_SFLOAT",
        TexelFormat::Rgb9e5 => "E5B9G9R9_UFLOAT_PACK32",
        TexelFormat::R11g11b10 => "B10G11R11_UFLOAT_PACK32",
        TexelFormat::Bc6h(_) => "BC6H_UFLOAT_BLOCK",
    }
}

/// `vkFormat` as messages name it: its number and its name.
fn vk_label(format: TexelFormat) -> String {
    format!(
        "vkFormat {} ({})",
        vk_format(format),
        vk_format_name(format)
    )
}
