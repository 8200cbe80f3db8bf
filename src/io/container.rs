//! What the two GPU containers, KTX2 and DDS, share: a cube map with a
//! chain of levels, its texels as RGBA floats, and the face rule.
//!
//! # Rules
//! - A container holds one cube map: six faces in the order
//!   `+X, -X, +Y, -Y, +Z, -Z`, each under the left-handed face rule of
//!   CONVENTIONS section 3 ([`super::layout::mirrored_in_x`]: the same
//!   texels, face by face, that a cross of the map holds), row 0 first
//!   (the top row), as OpenGL, Vulkan and Direct3D sample them
//!   (CONVENTIONS section 7).
//! - Level `m` of a chain whose level 0 has side `N` has side
//!   `max(1, N >> m)`, the only sizes either container can hold, and a
//!   chain ends at 1 x 1 at the latest: at most `floor(log2 N) + 1`
//!   levels (KTX 2.0 `levelCount`, DDS `dwMipMapCount`).
//! - Texels are RGBA with alpha 1: `f32` or, on request, `f16`, little
//!   endian; or RGB in one 32-bit word, with a shared exponent
//!   (`E5B9G9R9`, Vulkan's packing rule: values clamped to `[0, 65408]`,
//!   NaN to 0) or as three small unsigned floats (`B10G11R11`,
//!   [`super::r11g11b10`]'s rules: correctly rounded, clamped to 65024,
//!   65024 and 64512, negatives and NaN to 0); or BC6H unsigned blocks
//!   of 4 x 4 texels ([`super::bc6h`]'s rules: half floats from 0 to
//!   65504, a face's last column and row repeated to fill its blocks).
//!   Both containers hold every encoding. Reading takes RGB and ignores
//!   alpha.
//! - Reading trusts nothing: every header field is checked against the
//!   others and against the file's length before texel memory is
//!   allocated, and the file is read in steps ([`Source`]), never past
//!   the length its header announces, so a device or a huge file named
//!   as a cube map costs no more than the header allows.

use super::bc6h::{self, Bc6hQuality};
use super::layout::mirrored_in_x;
use super::r11g11b10::{r11g11b10_from_rgb, rgb_from_r11g11b10};
use super::{IoError, Limits};
use crate::envmap::{EnvMap, Grid, Rgb};
use exr::prelude::f16;
use std::fs::File;
use std::io::Read;
use std::path::Path;

/// How a container stores one texel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TexelFormat {
    /// Four 32-bit floats, RGBA.
    Rgba32F,
    /// Four 16-bit floats, RGBA.
    Rgba16F,
    /// Nine-bit mantissas of R, G, B and a shared five-bit exponent in one
    /// little-endian word (`R` in bits 0-8, `G` 9-17, `B` 18-26, the
    /// exponent 27-31); no negatives.
    Rgb9e5,
    /// Unsigned small floats in one little-endian word: R (5-bit
    /// exponent, 6-bit mantissa) in bits 0-10, G in 11-21, B (5-bit
    /// mantissa) in 22-31 ([`super::r11g11b10`]); no negatives.
    R11g11b10,
    /// BC6H unsigned: 16-byte blocks of 4 x 4 texels ([`super::bc6h`]),
    /// half floats from 0 to 65504, encoded at this quality (a file does
    /// not record it: a reader says [`Bc6hQuality::Normal`]).
    Bc6h(Bc6hQuality),
}

/// What a packed encoding cannot hold in a map: channel values stored as
/// 0 (negative or NaN) and values clamped to the encoding's maximum, with
/// the largest of them.
pub use super::r11g11b10::Packed as RangeLoss;

/// Mantissa bits, exponent bias and largest exponent of `E5B9G9R9`.
const RGB9E5_MANTISSA_BITS: i32 = 9;
const RGB9E5_BIAS: i32 = 15;
const RGB9E5_MAX_EXPONENT: i32 = 31;

/// `E5B9G9R9` of an RGB value by the Vulkan specification's rule
/// ("Shared Exponent Conversion"): each channel clamped to `[0, max]`,
/// `max = (511 / 512) 2^16`; the exponent from the largest channel,
/// raised by one when its mantissa rounds up to 512.
pub fn rgb9e5_from_rgb(rgb: [f32; 3]) -> u32 {
    let (n, b) = (RGB9E5_MANTISSA_BITS, RGB9E5_BIAS);
    let max_value = ((1 << n) - 1) as f64 / (1 << n) as f64 * 2f64.powi(RGB9E5_MAX_EXPONENT - b);
    let clamped = rgb.map(|c| {
        let c = c as f64;
        if c.is_nan() {
            0.0
        } else {
            c.clamp(0.0, max_value)
        }
    });
    let largest = clamped.iter().copied().fold(0.0f64, f64::max);
    let floor_log2 = if largest > 0.0 {
        largest.log2().floor() as i32
    } else {
        -b - 1
    };
    let mut exponent = floor_log2.max(-b - 1) + 1 + b;
    let scale = |e: i32| 2f64.powi(e - b - n);
    if (largest / scale(exponent) + 0.5).floor() as i32 == 1 << n {
        exponent += 1;
    }
    let [r, g, bl] = clamped.map(|c| (c / scale(exponent) + 0.5).floor() as u32);
    r | (g << 9) | (bl << 18) | ((exponent as u32) << 27)
}

/// The RGB value of an `E5B9G9R9` word: `mantissa 2^(exponent - 24)`.
pub fn rgb_from_rgb9e5(word: u32) -> [f32; 3] {
    let scale = 2f64.powi((word >> 27) as i32 - RGB9E5_BIAS - RGB9E5_MANTISSA_BITS);
    [0, 9, 18].map(|shift| (((word >> shift) & 0x1FF) as f64 * scale) as f32)
}

impl TexelFormat {
    /// Bytes of one texel block: one texel, or for BC6H a block of 4 x 4
    /// texels (16 bytes).
    pub fn bytes(self) -> usize {
        match self {
            TexelFormat::Rgba32F => 16,
            TexelFormat::Rgba16F => 8,
            TexelFormat::Rgb9e5 | TexelFormat::R11g11b10 => 4,
            TexelFormat::Bc6h(_) => bc6h::BLOCK_BYTES,
        }
    }

    /// Whether texels are stored in blocks of 4 x 4 (BC6H) rather than
    /// one by one.
    pub fn is_block_compressed(self) -> bool {
        matches!(self, TexelFormat::Bc6h(_))
    }

    /// What storing `texels` in this encoding loses to its range: for
    /// `Rgb9e5`, `R11g11b10` and `Bc6h`, each channel value that is
    /// negative or NaN (stored as 0) and each above the channel's maximum
    /// (65408; 65024, 65024, 64512; 65504), infinity included; nothing
    /// for the floats.
    pub fn range_loss(self, texels: &[Rgb]) -> RangeLoss {
        let max = match self {
            TexelFormat::Rgba32F | TexelFormat::Rgba16F => return RangeLoss::default(),
            TexelFormat::Rgb9e5 => [RGB9E5_MAX; 3],
            TexelFormat::R11g11b10 => super::r11g11b10::MAX,
            TexelFormat::Bc6h(_) => [bc6h::MAX; 3],
        };
        let mut loss = RangeLoss::default();
        for t in texels {
            for c in 0..3 {
                if t[c].is_nan() || t[c] < 0.0 {
                    loss.zeroed += 1;
                } else if t[c] > max[c] {
                    loss.clamped += 1;
                    loss.largest = loss.largest.max(t[c]);
                }
            }
        }
        loss
    }
}

/// The largest `E5B9G9R9` value, `(511 / 512) 2^16`.
const RGB9E5_MAX: f32 = 65408.0;

/// The side of level `m` of a chain whose level 0 has side `n`.
pub fn level_side(n: usize, m: usize) -> usize {
    n.checked_shr(m as u32).unwrap_or(0).max(1)
}

/// Checks that `levels` is a chain of cube maps of sides `max(1, N >> m)`
/// and returns `N`; names `path` in the error.
pub(crate) fn check_chain(path: &Path, levels: &[EnvMap]) -> Result<usize, IoError> {
    let side = |m: &EnvMap| match m.grid() {
        Grid::Cube { size } => Some(size),
        Grid::Equirect { .. } => None,
    };
    let n = levels
        .first()
        .and_then(side)
        .ok_or_else(|| IoError::unsupported(path, "a container holds a cube map, not this map"))?;
    if levels.len() > max_levels(n) {
        return Err(IoError::unsupported(
            path,
            format!(
                "{} levels for a cube of side {n}: a chain ends at 1x1, after {} levels",
                levels.len(),
                max_levels(n)
            ),
        ));
    }
    for (m, level) in levels.iter().enumerate() {
        if side(level) != Some(level_side(n, m)) {
            return Err(IoError::unsupported(
                path,
                format!(
                    "level {m} is not a cube of side {} (level 0 has side {n})",
                    level_side(n, m)
                ),
            ));
        }
    }
    Ok(n)
}

/// One level's six faces as they go on disk, texel after texel (block
/// after block for BC6H).
pub(crate) fn encode_level(level: &EnvMap, format: TexelFormat, out: &mut Vec<u8>) {
    let n = level.grid().side();
    let disk = mirrored_in_x(n, level.texels());
    if let TexelFormat::Bc6h(quality) = format {
        out.extend_from_slice(&bc6h::encode_faces(&disk, n, quality));
        return;
    }
    for texel in disk {
        let [r, g, b] = texel;
        match format {
            TexelFormat::Rgba32F => {
                for v in [r, g, b, 1.0] {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
            TexelFormat::Rgba16F => {
                for v in [r, g, b, 1.0] {
                    out.extend_from_slice(&f16::from_f32(v).to_le_bytes());
                }
            }
            TexelFormat::Rgb9e5 => out.extend_from_slice(&rgb9e5_from_rgb(texel).to_le_bytes()),
            TexelFormat::R11g11b10 => out.extend_from_slice(
                &r11g11b10_from_rgb(texel, &mut RangeLoss::default()).to_le_bytes(),
            ),
            TexelFormat::Bc6h(_) => unreachable!("BC6H levels are encoded in blocks above"),
        }
    }
}

/// A cube map of side `n` from the six faces' texels as found on disk
/// (face after face, `bytes` exactly [`level_bytes`] long).
pub(crate) fn decode_level(
    path: &Path,
    n: usize,
    bytes: &[u8],
    format: TexelFormat,
) -> Result<EnvMap, IoError> {
    if format.is_block_compressed() {
        let texels = bc6h::decode_faces(bytes, n);
        return EnvMap::new(Grid::Cube { size: n }, mirrored_in_x(n, &texels))
            .map_err(|e| IoError::decode(path, e.to_string()));
    }
    let texels: Vec<Rgb> = bytes
        .chunks_exact(format.bytes())
        .map(|t| {
            let channel = |c: usize| match format {
                TexelFormat::Rgba32F => f32::from_le_bytes(t[4 * c..4 * c + 4].try_into().unwrap()),
                TexelFormat::Rgba16F => {
                    f16::from_le_bytes(t[2 * c..2 * c + 2].try_into().unwrap()).to_f32()
                }
                TexelFormat::Rgb9e5 => {
                    rgb_from_rgb9e5(u32::from_le_bytes(t.try_into().unwrap()))[c]
                }
                TexelFormat::R11g11b10 => {
                    rgb_from_r11g11b10(u32::from_le_bytes(t.try_into().unwrap()))[c]
                }
                TexelFormat::Bc6h(_) => unreachable!("BC6H levels are decoded in blocks above"),
            };
            [channel(0), channel(1), channel(2)]
        })
        .collect();
    EnvMap::new(Grid::Cube { size: n }, mirrored_in_x(n, &texels))
        .map_err(|e| IoError::decode(path, e.to_string()))
}

/// The bytes of level `m` of a chain of side `n`: `6 side^2` texels, or
/// for BC6H `6 ceil(side / 4)^2` blocks.
pub(crate) fn level_bytes(n: usize, m: usize, format: TexelFormat) -> usize {
    6 * checked_face_bytes(n, m, format).expect("a level held in memory")
}

/// The bytes of one face of level `m` of a chain of side `n` as a header
/// announces it, `None` past `usize` (no file can hold it).
pub(crate) fn checked_face_bytes(n: usize, m: usize, format: TexelFormat) -> Option<usize> {
    let side = level_side(n, m);
    if format.is_block_compressed() {
        return bc6h::face_bytes(side);
    }
    side.checked_mul(side)?.checked_mul(format.bytes())
}

/// The most levels a chain of side `n >= 1` has: sides `n, n / 2, ..., 1`,
/// `floor(log2 n) + 1`.
pub(crate) fn max_levels(n: usize) -> usize {
    (usize::BITS - n.max(1).leading_zeros()) as usize
}

/// Checks a container's announced cube side against `limits` (each face
/// as an image) before anything is allocated.
pub(crate) fn check_limits(path: &Path, n: usize, limits: &Limits) -> Result<(), IoError> {
    limits.check(path, n, n)
}

/// The error for a layout whose byte count does not fit in memory at all.
pub(crate) fn too_large(path: &Path, what: &str) -> IoError {
    IoError::truncated(path, format!("{what} need more bytes than a file can hold"))
}

/// A container file read in steps, never past what its header has
/// announced: `fill` up to a length (the header's, then the index's),
/// then `exactly` the whole length the header implies. A file that ends
/// early is [`IoError::Truncated`]; one with bytes past that length is
/// [`IoError::Decode`] (the header does not describe it).
pub(crate) struct Source<'a> {
    path: &'a Path,
    file: File,
    data: Vec<u8>,
    ended: bool,
}

impl<'a> Source<'a> {
    /// Opens `path` (the errors of [`super::open_for_read`]: a folder, an
    /// empty file).
    pub(crate) fn open(path: &'a Path) -> Result<Source<'a>, IoError> {
        Ok(Source {
            path,
            file: super::open_for_read(path)?,
            data: Vec::new(),
            ended: false,
        })
    }

    /// The file's first `len` bytes, or all of them when it is shorter.
    pub(crate) fn fill(&mut self, len: usize) -> Result<&[u8], IoError> {
        if self.data.len() < len && !self.ended {
            let want = (len - self.data.len()) as u64;
            let got = (&mut self.file)
                .take(want)
                .read_to_end(&mut self.data)
                .map_err(|e| IoError::read(self.path, e))?;
            self.ended = (got as u64) < want;
        }
        Ok(&self.data)
    }

    /// The whole file when it has exactly `len` bytes; `what` names what
    /// the header says lies in them, for the error.
    pub(crate) fn exactly(mut self, len: usize, what: &str) -> Result<Vec<u8>, IoError> {
        let found = self.fill(len.saturating_add(1))?.len();
        if found < len {
            return Err(IoError::truncated(
                self.path,
                format!("{what} need {len} bytes but the file has {found}"),
            ));
        }
        if found > len {
            // The whole size, for the message, when the system knows it.
            let size = self
                .file
                .metadata()
                .ok()
                .filter(|m| m.is_file())
                .map_or_else(|| "more".to_string(), |m| m.len().to_string());
            return Err(IoError::decode(
                self.path,
                format!("{what} need {len} bytes but the file has {size}: bytes past the data its header describes"),
            ));
        }
        Ok(self.data)
    }
}

/// A little-endian reader over a whole file's bytes that reports a short
/// file as truncated.
pub(crate) struct Bytes<'a> {
    pub(crate) path: &'a Path,
    pub(crate) data: &'a [u8],
}

impl Bytes<'_> {
    pub(crate) fn slice(&self, at: usize, len: usize, what: &str) -> Result<&[u8], IoError> {
        at.checked_add(len)
            .and_then(|end| self.data.get(at..end))
            .ok_or_else(|| {
                IoError::truncated(
                    self.path,
                    format!(
                        "{what} needs bytes {at}..{} but the file has {}",
                        at.saturating_add(len),
                        self.data.len()
                    ),
                )
            })
    }

    pub(crate) fn u32(&self, at: usize, what: &str) -> Result<u32, IoError> {
        Ok(u32::from_le_bytes(
            self.slice(at, 4, what)?.try_into().unwrap(),
        ))
    }

    pub(crate) fn u64(&self, at: usize, what: &str) -> Result<u64, IoError> {
        Ok(u64::from_le_bytes(
            self.slice(at, 8, what)?.try_into().unwrap(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb9e5_packs_by_the_vulkan_rule() {
        // Worked on paper: the exponent is floor(log2 max) + 1 + 15, the
        // step 2^(e - 24); at 511.75 / 512 the mantissa rounds to 512, so
        // the exponent goes up by one.
        let word = |m: [u32; 3], e: u32| m[0] | (m[1] << 9) | (m[2] << 18) | (e << 27);
        let cases: [([f32; 3], u32); 7] = [
            ([1.0, 1.0, 1.0], word([256, 256, 256], 16)),
            ([0.0, 0.0, 0.0], 0),
            ([0.5, 0.25, 0.125], word([256, 128, 64], 15)),
            ([65408.0, 0.0, 0.0], word([511, 0, 0], 31)),
            ([1e9, -3.0, f32::NAN], word([511, 0, 0], 31)),
            ([511.75 / 512.0, 0.0, 0.0], word([256, 0, 0], 16)),
            ([3.0, 1.0, 0.001], word([384, 128, 0], 17)),
        ];
        for (rgb, want) in cases {
            assert_eq!(rgb9e5_from_rgb(rgb), want, "{rgb:?}");
        }
        assert_eq!(rgb_from_rgb9e5(word([384, 128, 0], 17)), [3.0, 1.0, 0.0]);
        assert_eq!(rgb_from_rgb9e5(word([511, 0, 0], 31)), [65408.0, 0.0, 0.0]);
    }
}
