//! The data format descriptor (Khronos Data Format specification 1.3)
//! of the five `vkFormat`s this crate writes, and its check on reading.
//!
//! Rules:
//! - Written: a basic descriptor block, colour model RGBSDA, BT.709
//!   primaries, linear transfer, a 1x1x1x1 texel block, one plane of the
//!   texel's bytes; four float signed samples R, G, B, A with the bounds
//!   -1.0 and 1.0 that the Khronos tools write for float formats; for
//!   `E5B9G9R9` six samples, per channel its mantissa then the shared
//!   exponent; for `B10G11R11` three float unsigned samples, R at bit 0
//!   (11 bits), G at 11 (11 bits), B at 22 (10 bits), with the bounds 0.0
//!   and 1.0 of unsigned float formats (the Khronos Data Format
//!   specification's table for the format, and KTX-Software's
//!   `createDFDPacked` with `s_UFLOAT`); for `BC6H_UFLOAT_BLOCK` colour
//!   model BC6H (133), a 4x4x1x1 texel block (dimensions stored less one:
//!   3, 3, 0, 0), 16 bytes in plane 0, and one sample of all 128 bits,
//!   channel `KHR_DF_CHANNEL_BC6H_COLOR` (0) with the float qualifier and
//!   not the signed one, bounds 0.0 and 1.0 (KTX-Software's
//!   `createDFDCompressed(c_BC6H, 4, 4, 1, s_UFLOAT)`, which the `ktx2`
//!   crate's `Basic::from_format` agrees with).
//! - Read: every field of the basic block the specification defines for
//!   `vkFormat` must match (vendor, type, version 1.3, block size, colour
//!   model, transfer, texel block, `bytesPlane`s, and each sample's bit
//!   offset and length, channel, qualifiers, position and bounds), except
//!   that the primaries may be BT.709 or unspecified (others are read
//!   unconverted, so they are unsupported) and alpha may be
//!   premultiplied. A mismatch is a decode error naming the field, the
//!   value and what was expected.

use super::vk_label;
use crate::io::container::TexelFormat;
use crate::io::IoError;
use std::path::Path;

/// `E5B9G9R9`'s samples, per channel its mantissa then the shared
/// exponent (the Khronos Data Format specification's table for the
/// format): mantissa bounds 0 and 8448, exponent bounds the bias 15 and 31.
const RGB9E5_MANTISSA_UPPER: u32 = 8448;
const RGB9E5_EXPONENT_LOWER: u32 = 15;
const RGB9E5_EXPONENT_UPPER: u32 = 31;
const KHR_DF_SAMPLE_EXPONENT: u32 = 0x20;
const KHR_DF_VERSION_1_3: u32 = 2;
const KHR_DF_MODEL_RGBSDA: u32 = 1;
const KHR_DF_MODEL_BC6H: u32 = 133;
/// `KHR_DF_CHANNEL_BC6H_COLOR`, BC6H's one channel.
const KHR_DF_CHANNEL_BC6H_COLOR: u32 = 0;
/// A BC6H block: 4 x 4 x 1 x 1 texels (each dimension stored less one),
/// all 128 bits one sample.
const BC6H_BLOCK_DIMENSIONS: u32 = 3 | (3 << 8);
const BC6H_SAMPLE_BITS: u32 = 128;
const KHR_DF_PRIMARIES_BT709: u32 = 1;
const KHR_DF_TRANSFER_LINEAR: u32 = 1;
const KHR_DF_SAMPLE_FLOAT_SIGNED: u32 = 0x80 | 0x40;
const KHR_DF_SAMPLE_FLOAT: u32 = 0x80;
const FLOAT_ZERO: u32 = 0;
/// Channel ids of R, G, B and A in the RGBSDA model.
const CHANNELS: [u32; 4] = [0, 1, 2, 15];
const FLOAT_MINUS_ONE: u32 = 0xBF80_0000;
const FLOAT_ONE: u32 = 0x3F80_0000;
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

/// The data format descriptor, with its leading total size.
pub(super) fn descriptor(format: TexelFormat) -> Vec<u8> {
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
        TexelFormat::Bc6h(_) => vec![[
            0,
            BC6H_SAMPLE_BITS,
            KHR_DF_CHANNEL_BC6H_COLOR | KHR_DF_SAMPLE_FLOAT,
            FLOAT_ZERO,
            FLOAT_ONE,
        ]],
        TexelFormat::R11g11b10 => (0..3)
            .map(|c| {
                [
                    [0, 11, 22][c],
                    [11, 11, 10][c],
                    CHANNELS[c] | KHR_DF_SAMPLE_FLOAT,
                    FLOAT_ZERO,
                    FLOAT_ONE,
                ]
            })
            .collect(),
        TexelFormat::Rgba32F | TexelFormat::Rgba16F => {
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
    let (model, block) = match format {
        TexelFormat::Bc6h(_) => (KHR_DF_MODEL_BC6H, BC6H_BLOCK_DIMENSIONS),
        _ => (KHR_DF_MODEL_RGBSDA, 0), // a 1x1x1x1 texel block
    };
    let mut words = vec![
        4 + block_size,
        0, // vendor Khronos, descriptor type basic
        KHR_DF_VERSION_1_3 | (block_size << 16),
        model | (KHR_DF_PRIMARIES_BT709 << 8) | (KHR_DF_TRANSFER_LINEAR << 16),
        block,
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

/// Compares the data format descriptor `found` with the one `vkFormat`
/// defines (the KTX 2.0 specification, "Data Format Descriptor",
/// Restrictions: the texel block dimensions, the bytes of the planes and
/// every field of every sample must match the format's definition), field
/// by field. Colour primaries may be BT.709 or unspecified (the texels are
/// read unconverted), the flags may mark alpha premultiplied (alpha is
/// ignored); the transfer function is linear.
pub(super) fn check_descriptor(
    path: &Path,
    format: TexelFormat,
    found: &[u8],
) -> Result<(), IoError> {
    let want = descriptor(format);
    let vk = vk_label(format);
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let f = |k| word(found, k);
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
    let (model, primaries) = (byte(f(3), 0), byte(f(3), 1));
    let (transfer, flags) = (byte(f(3), 2), byte(f(3), 3));
    let want_model = byte(word(&want, 3), 0);
    if model != want_model {
        let name = if want_model == KHR_DF_MODEL_BC6H {
            "BC6H"
        } else {
            "RGBSDA"
        };
        return corrupt(format!(
            "descriptor colorModel {model} (expected {want_model}, {name}, for {vk})"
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
    check_layout(path, &vk, found, &want)
}

/// The fields that follow the colour model, each compared with the one
/// `want`, the format's own descriptor, holds: the texel block, the
/// planes' bytes and every field of every sample.
fn check_layout(path: &Path, vk: &str, found: &[u8], want: &[u8]) -> Result<(), IoError> {
    let corrupt = |detail: String| Err(IoError::decode(path, detail));
    let (f, e) = (|k| word(found, k), |k| word(want, k));
    let samples = (want.len() - 4 - BASIC_BLOCK_HEAD) / SAMPLE_BYTES;
    for k in 0..4 {
        let (got, exp) = (byte(f(4), k), byte(e(4), k));
        if got != exp {
            return corrupt(format!(
                "descriptor texelBlockDimension{k} {got} (expected {exp}, the block's texels less one, for {vk})"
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

/// Word `k` of a descriptor, little endian.
fn word(bytes: &[u8], k: usize) -> u32 {
    u32::from_le_bytes(bytes[4 * k..4 * k + 4].try_into().unwrap())
}

/// Byte `k` of `word`, the lowest first.
fn byte(word: u32, k: u32) -> u32 {
    (word >> (8 * k)) & 0xFF
}
