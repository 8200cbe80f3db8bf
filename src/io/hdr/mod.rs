//! Radiance RGBE (`.hdr`) files, read and written by this module's own
//! code (not the `image` crate), following Radiance's `color.c`.
//!
//! ```text
//!   #?RADIANCE                  magic (#?RGBE also accepted)
//!   FORMAT=32-bit_rle_rgbe      (32-bit_rle_xyze is refused)
//!   EXPOSURE=2.0                optional, may repeat
//!   <blank line>
//!   -Y 512 +X 1024              top row first (+Y: bottom row first)
//!   <512 scanlines of 1024 RGBE pixels>
//! ```
//!
//! - **Decoding** uses Radiance's `colr_color`: a pixel `(r, g, b, e)` with
//!   `e = 0` is black, otherwise channel `c` is `(c + 0.5) 2^(e - 136)`,
//!   the centre of the interval the mantissa stands for. (stb_image and the
//!   `image` crate use `c 2^(e - 136)`, the interval's bottom, which is
//!   biased low by up to 1/256 relative.)
//! - **EXPOSURE**: Radiance multiplies pixel values by each `EXPOSURE`
//!   it records, so the radiance returned is the stored value divided by
//!   the product of all `EXPOSURE` values in the header.
//! - **Scanlines**: new-style run-length (a `2, 2, hi, lo` marker, for
//!   widths 8..=32767), flat RGBE, and old-style runs (`1, 1, 1, n` repeats
//!   the previous pixel `n << shift` times, `shift` growing by 8 for each
//!   consecutive marker) are all read. A `+Y H +X W` image is flipped so
//!   row 0 is the top; other orientations (rotated, mirrored) are refused.
//! - **Encoding** uses Radiance's `setcolr`: with `frexp(max(r, g, b)) =
//!   (m, x)`, the exponent byte is `x + 128` and each channel `floor(c 256 /
//!   2^x)`, so the largest channel's mantissa is in `128..=255` and a round
//!   trip is within `2^-8` of the largest channel. Negative channels and
//!   NaN become 0, values too large for RGBE saturate. Scanlines are
//!   new-style run-length encoded when the width allows it, flat otherwise,
//!   under a `-Y H +X W` line.
//!
//! The parts, one file each: [`header`] (magic, `FORMAT`, `EXPOSURE`,
//! the resolution line), [`scanline`] (the three scanline encodings read),
//! [`rgbe`] (one pixel each way) and [`write`] (the header and run-length
//! scanlines written).

mod header;
mod rgbe;
mod scanline;
#[cfg(test)]
mod tests;
mod write;

pub(crate) use write::encode;

use super::{IoError, Limits, Raster};
use header::read_header;
use rgbe::rgbe_to_rgb;
use scanline::{read_scanline, ScanError};
use std::io::{self, BufRead};
use std::path::Path;

/// Widths new-style run-length scanlines can have (the width is stored in
/// 15 bits; narrower lines are not worth encoding).
const RLE_WIDTHS: std::ops::RangeInclusive<usize> = 8..=0x7fff;
/// Longest literal stretch one code byte `n` describes.
const MAX_LITERAL: usize = 128;

/// Reads a Radiance file.
pub(crate) fn read(path: &Path, limits: &Limits) -> Result<Raster, IoError> {
    let file = super::open_for_read(path)?;
    decode(io::BufReader::new(file), path, limits)
}

/// Decodes Radiance bytes; `path` only names the file in errors.
pub(crate) fn decode(mut r: impl BufRead, path: &Path, limits: &Limits) -> Result<Raster, IoError> {
    let header = read_header(&mut r, path)?;
    let (width, height) = (header.width, header.height);
    limits.check(path, width, height)?;
    let mut raster = Raster::black(width, height);
    let scale = 1.0 / header.exposure;
    let mut line = vec![[0u8; 4]; width];
    for k in 0..height {
        read_scanline(&mut r, &mut line).map_err(|e| match e {
            ScanError::Io(e) if e.kind() == io::ErrorKind::UnexpectedEof => {
                IoError::truncated(path, format!("scanline {} of {height} ends early", k + 1))
            }
            ScanError::Io(e) => IoError::read(path, e),
            ScanError::Corrupt(what) => {
                IoError::decode(path, format!("scanline {} of {height}: {what}", k + 1))
            }
        })?;
        let row = if header.bottom_up { height - 1 - k } else { k };
        let texels = &mut raster.texels[row * width..(row + 1) * width];
        for (texel, &p) in texels.iter_mut().zip(&line) {
            *texel = rgbe_to_rgb(p, scale);
        }
    }
    Ok(raster)
}
