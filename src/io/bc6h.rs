//! BC6H unsigned (`VK_FORMAT_BC6H_UFLOAT_BLOCK`, `DXGI_FORMAT_BC6H_UF16`):
//! RGB half floats in blocks of 4 x 4 texels, 16 bytes each (1 byte a
//! texel), encoded by the `block_compression` crate and decoded by
//! `bcdec_rs`, two independent implementations of the format.
//!
//! ```text
//!  face of side n: ceil(n / 4) x ceil(n / 4) blocks, row-major, top first
//!  +----+----+--     a block: texels t = 4 row + column, each one of
//!  | b0 | b1 | ..     up to 16 RGB values interpolated between a
//!  +----+----+--      region's two half-float endpoints (Khronos Data
//!  | .. |             Format specification, "BC6H")
//! ```
//!
//! # Rules
//! - Range: BC6H unsigned holds half floats from 0 to [`MAX`] (65504).
//!   Each channel is first made a half float by [`half_bits`]: NaN,
//!   negatives and -0 become 0, values above 65504 (infinity included)
//!   become 65504, the rest is rounded to the nearest half, ties to even
//!   (the rounding of [`super::r11g11b10::small_float_from_f32`], which
//!   with 10 mantissa bits is IEEE binary16's). The caller counts what
//!   this changes ([`super::TexelFormat::range_loss`]) to warn.
//! - Faces whose side is not a multiple of 4 (the 2 x 2 and 1 x 1 levels
//!   of a chain, or `--size 6`) are padded by repeating their last column
//!   and row into whole blocks, as KTX2 and DDS store them (one block for
//!   a 1 x 1 face); reading crops the padding away.
//! - The same bytes on every machine and thread count (CONVENTIONS
//!   section 8). The encoder is `block_compression` 0.11's CPU path,
//!   built without its `wgpu` feature. Read in its source
//!   (`src/encode.rs`, `src/encode/bc6h.rs`, `src/encode/common.rs`):
//!   plain scalar Rust over `f32`, `i32` and `u32`; no `unsafe`, no
//!   `std::arch`, no `is_x86_feature_detected!` or `cfg(target_feature)`,
//!   no `mul_add` (and rustc never fuses a multiply and an add on its
//!   own); its only float functions are `sqrt` (correctly rounded by
//!   IEEE 754), `f32::max` with 0 and saturating `as` casts; `powf`
//!   appears only in its 8-bit sRGB input path, which is not called here.
//!   Its half-float input is read as bits (`to_bits`), and the one
//!   conversion on the way in is ours ([`half_bits`]), so the `half`
//!   crate's run-time F16C dispatch is not on the path either. Each block
//!   is encoded on its own from its 16 texels, so rows of blocks are
//!   encoded in parallel (rayon) into fixed places of the output: the
//!   bytes do not depend on the thread count. A test holds the encoder to
//!   a committed hash of a small encode.
//! - Quality ([`Bc6hQuality`]): how hard the encoder searches its modes
//!   and partitions; every quality writes valid BC6H that any reader
//!   decodes. The mapping and its measured error and speed are in
//!   [`Bc6hQuality`]'s documentation.
//! - Decoding: `bcdec_rs::bc6h_half` in its unsigned form, half floats
//!   converted exactly to `f32`; reserved modes decode to 0, as the
//!   format says; no bytes make it panic (every block is 16 bytes, the
//!   output buffer a whole block).

use crate::envmap::Rgb;
use block_compression::encode::compress_rgba16;
use block_compression::half::f16;
use block_compression::{BC6HSettings, CompressionVariant};
use rayon::prelude::*;

/// The largest value BC6H unsigned holds, the largest finite half float.
pub const MAX: f32 = 65504.0;
/// Texels on a side of a block.
pub const BLOCK_SIDE: usize = 4;
/// Bytes of a block.
pub const BLOCK_BYTES: usize = 16;
/// Mantissa bits of a half float.
const HALF_MANTISSA_BITS: u32 = 10;

/// How hard the BC6H encoder searches (`--bc6h-quality`), as
/// `block_compression`'s five settings (Intel's ISPC Texture
/// Compressor's BC6H profiles): `fast` is its `very_fast`, `normal` its
/// `fast`, `slow` its `slow`.
///
/// Why: measured on the default GGX chain of
/// `samples/venice_sunset_1k.hdr` (256, 7 levels, one thread; relative
/// RMSE of levels 0 to 6 against float32, docs/prefilter.md "Texel
/// encodings"), `very_fast` takes 0.06 CPU s (11.7, 1.65, 1.58, 1.57,
/// 2.32, 4.22, 7.73 %); `fast` 0.66 s (10.40, 1.57, 1.02, 1.09, 1.60,
/// 2.86, 5.68 %); `basic` 1.47 s and within 0.04 points of `fast` on
/// every level; `slow` 5.9 s (10.40, 1.52, 1.01, 1.08, 1.58, 2.72,
/// 5.42 %); `very_slow` 9.8 s for 0.06 points more on one level. So
/// `normal` is the knee of that curve, under the 1 CPU second the chain
/// may take, `slow` the best error short of `very_slow`'s doubled time
/// for nothing, and `fast` a tenth of `normal`'s time for previews.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Bc6hQuality {
    /// `very_fast`: a quick search, for previews.
    Fast,
    /// `fast`: the default.
    #[default]
    Normal,
    /// `slow`: a wide search of modes and partitions.
    Slow,
}

impl Bc6hQuality {
    /// All three, fastest first.
    pub const ALL: [Bc6hQuality; 3] = [Bc6hQuality::Fast, Bc6hQuality::Normal, Bc6hQuality::Slow];

    /// The name on the command line and in the manifest.
    pub fn name(self) -> &'static str {
        match self {
            Bc6hQuality::Fast => "fast",
            Bc6hQuality::Normal => "normal",
            Bc6hQuality::Slow => "slow",
        }
    }

    fn settings(self) -> BC6HSettings {
        match self {
            Bc6hQuality::Fast => BC6HSettings::very_fast(),
            Bc6hQuality::Normal => BC6HSettings::fast(),
            Bc6hQuality::Slow => BC6HSettings::slow(),
        }
    }
}

/// The half float (as bits) that stores channel value `x` (module rules:
/// NaN and negatives 0, above 65504 clamped, else nearest, ties to even).
pub fn half_bits(x: f32) -> u16 {
    super::r11g11b10::small_float_from_f32(x, HALF_MANTISSA_BITS) as u16
}

/// Blocks on a side of a face of side `n` (at least 1).
pub fn blocks_per_side(n: usize) -> usize {
    n.div_ceil(BLOCK_SIDE).max(1)
}

/// Bytes of one face of side `n`; `None` past `usize`.
pub fn face_bytes(n: usize) -> Option<usize> {
    let b = blocks_per_side(n);
    b.checked_mul(b)?.checked_mul(BLOCK_BYTES)
}

/// The blocks of `faces` faces of side `n`, given face after face as
/// they go on disk (`faces n^2` texels, rows top first), each face's
/// blocks row-major.
pub fn encode_faces(texels: &[Rgb], n: usize, quality: Bc6hQuality) -> Vec<u8> {
    let b = blocks_per_side(n);
    let padded = b * BLOCK_SIDE;
    let faces = texels.len() / (n * n).max(1);
    let row_bytes = b * BLOCK_BYTES;
    let mut out = vec![0u8; faces * b * row_bytes];
    let variant = CompressionVariant::BC6H(quality.settings());
    out.par_chunks_mut(row_bytes)
        .enumerate()
        .for_each(|(r, blocks)| {
            let (face, block_row) = (r / b, r % b);
            let texels = &texels[face * n * n..(face + 1) * n * n];
            // Four rows of the padded face, RGBA halves: the last column
            // and row repeated past the face's edge.
            let mut strip = vec![f16::ZERO; BLOCK_SIDE * padded * 4];
            for y in 0..BLOCK_SIDE {
                let sy = (block_row * BLOCK_SIDE + y).min(n - 1);
                for x in 0..padded {
                    let t = texels[sy * n + x.min(n - 1)];
                    let at = 4 * (y * padded + x);
                    for c in 0..3 {
                        strip[at + c] = f16::from_bits(half_bits(t[c]));
                    }
                    strip[at + 3] = f16::ONE;
                }
            }
            compress_rgba16(
                variant,
                &strip,
                blocks,
                padded as u32,
                BLOCK_SIDE as u32,
                4 * padded as u32,
            );
        });
    out
}

/// The texels of the faces of side `n` whose blocks `bytes` holds (face
/// after face, each `face_bytes(n)` long), as they lie on disk, the
/// padding cropped.
pub fn decode_faces(bytes: &[u8], n: usize) -> Vec<Rgb> {
    let b = blocks_per_side(n);
    let face_len = b * b * BLOCK_BYTES;
    let faces = bytes.len() / face_len;
    let mut out = vec![[0.0f32; 3]; faces * n * n];
    for face in 0..faces {
        let blocks = &bytes[face * face_len..(face + 1) * face_len];
        for (k, block) in blocks.chunks_exact(BLOCK_BYTES).enumerate() {
            let (bx, by) = (k % b, k / b);
            let mut halves = [0u16; BLOCK_SIDE * BLOCK_SIDE * 3];
            bcdec_rs::bc6h_half(block, &mut halves, BLOCK_SIDE * 3, false);
            for y in 0..BLOCK_SIDE {
                for x in 0..BLOCK_SIDE {
                    let (px, py) = (bx * BLOCK_SIDE + x, by * BLOCK_SIDE + y);
                    if px < n && py < n {
                        let h = &halves[3 * (y * BLOCK_SIDE + x)..];
                        out[(face * n + py) * n + px] =
                            std::array::from_fn(|c| f16::from_bits(h[c]).to_f32());
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_bits_round_as_ieee_binary16() {
        // Worked on paper: 1 is 0x3C00; 65504 the largest finite half
        // (0x7BFF); 2^-24 the smallest denormal (1), half of it a tie to 0;
        // 1 + 2^-11 a tie between 0x3C00 and 0x3C01, to the even 0x3C00.
        let p = |k: i32| 2f32.powi(k);
        let cases = [
            (1.0, 0x3C00),
            (65504.0, 0x7BFF),
            (65520.0, 0x7BFF),
            (f32::INFINITY, 0x7BFF),
            (p(-24), 1),
            (p(-25), 0),
            (1.0 + p(-11), 0x3C00),
            (1.0 + 3.0 * p(-11), 0x3C02),
            (-1.0, 0),
            (f32::NAN, 0),
            (0.5, 0x3800),
        ];
        for (x, want) in cases {
            assert_eq!(half_bits(x), want, "{x}");
        }
        // And the `half` crate's own conversion on every positive value
        // below the clamp, sampled: the same half.
        let mut bits = 1u32;
        while bits < 0x477F_E000 {
            let x = f32::from_bits(bits);
            assert_eq!(half_bits(x), f16::from_f32(x).to_bits(), "{x}");
            bits += 0x1357;
        }
    }

    #[test]
    fn padding_repeats_the_edge_and_decoding_crops_it() {
        // A 1x1 face is one block of one colour: whatever the encoder's
        // mode, a constant block decodes near its value.
        let texels = vec![[1.5, 0.25, 3.0]; 6];
        let bytes = encode_faces(&texels, 1, Bc6hQuality::Normal);
        assert_eq!(bytes.len(), 6 * BLOCK_BYTES);
        let back = decode_faces(&bytes, 1);
        assert_eq!(back.len(), 6);
        for t in back {
            for c in 0..3 {
                assert!((t[c] - texels[0][c]).abs() <= 0.01 * texels[0][c], "{t:?}");
            }
        }
    }
}
