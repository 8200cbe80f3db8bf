//! Scanlines of RGBE pixels, in any of the three encodings Radiance
//! writes.
//!
//! Rules:
//! - **New-style run-length**, for widths 8..=32767: a `2, 2, hi, lo`
//!   marker whose width must be the image's, then each of the four
//!   channels in turn as codes `128 + n, byte` (a run of `n`) and `n,
//!   bytes...` (`n` literals); a run past the width is corrupt.
//! - **Flat** RGBE pixels, with **old-style repeats**: `1, 1, 1, n`
//!   repeats the previous pixel `n << shift` times, `shift` growing by 8
//!   for each consecutive marker (at most three in a row); a repeat
//!   before the first pixel or past the width is corrupt.

use super::{MAX_LITERAL, RLE_WIDTHS};
use std::io::{self, BufRead};

pub(super) enum ScanError {
    Io(io::Error),
    Corrupt(String),
}

impl From<io::Error> for ScanError {
    fn from(e: io::Error) -> ScanError {
        ScanError::Io(e)
    }
}

fn read_byte(r: &mut impl BufRead) -> Result<u8, ScanError> {
    let mut b = [0u8];
    r.read_exact(&mut b)?;
    Ok(b[0])
}

/// Reads one scanline of `line.len()` RGBE pixels in any of the encodings.
pub(super) fn read_scanline(r: &mut impl BufRead, line: &mut [[u8; 4]]) -> Result<(), ScanError> {
    let width = line.len();
    let mut first = [0u8; 4];
    r.read_exact(&mut first)?;
    let new_rle = RLE_WIDTHS.contains(&width) && first[0] == 2 && first[1] == 2 && first[2] < 128;
    if !new_rle {
        return read_old_scanline(r, line, first);
    }
    let encoded = usize::from(first[2]) << 8 | usize::from(first[3]);
    if encoded != width {
        return Err(ScanError::Corrupt(format!(
            "run-length width {encoded}, expected {width}"
        )));
    }
    let mut literal = [0u8; MAX_LITERAL];
    for c in 0..4 {
        let mut i = 0;
        while i < width {
            let code = usize::from(read_byte(r)?);
            let (n, run) = if code > 128 {
                (code - 128, true)
            } else {
                (code, false)
            };
            if i + n > width {
                return Err(ScanError::Corrupt(format!(
                    "a run of {n} at pixel {i} overflows the width {width}"
                )));
            }
            if run {
                let v = read_byte(r)?;
                for p in &mut line[i..i + n] {
                    p[c] = v;
                }
            } else {
                r.read_exact(&mut literal[..n])?;
                for (p, &v) in line[i..i + n].iter_mut().zip(&literal[..n]) {
                    p[c] = v;
                }
            }
            i += n;
        }
    }
    Ok(())
}

/// Flat RGBE pixels with old-style repeats, the first pixel already read.
fn read_old_scanline(
    r: &mut impl BufRead,
    line: &mut [[u8; 4]],
    first: [u8; 4],
) -> Result<(), ScanError> {
    /// A fourth marker in a row would shift the count past 32 bits.
    const MAX_SHIFT: u32 = 24;
    let width = line.len();
    let mut i = 0;
    let mut shift = 0u32;
    let mut p = first;
    loop {
        if p[0] == 1 && p[1] == 1 && p[2] == 1 {
            if i == 0 {
                return Err(ScanError::Corrupt(
                    "a repeat marker before the first pixel".to_string(),
                ));
            }
            if shift > MAX_SHIFT {
                return Err(ScanError::Corrupt(
                    "too many repeat markers in a row".to_string(),
                ));
            }
            let count = usize::from(p[3]) << shift;
            if i + count > width {
                return Err(ScanError::Corrupt(format!(
                    "a repeat of {count} at pixel {i} overflows the width {width}"
                )));
            }
            let previous = line[i - 1];
            line[i..i + count].fill(previous);
            i += count;
            shift += 8;
        } else {
            line[i] = p;
            i += 1;
            shift = 0;
        }
        if i >= width {
            return Ok(());
        }
        r.read_exact(&mut p)?;
    }
}
