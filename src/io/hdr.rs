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

use super::{IoError, Limits, Raster, View};
use crate::envmap::Rgb;
use std::io::{self, BufRead, Write};
use std::path::Path;

/// Longest header (magic to resolution line) read before giving up.
const MAX_HEADER_BYTES: usize = 64 * 1024;
/// Widths new-style run-length scanlines can have (the width is stored in
/// 15 bits; narrower lines are not worth encoding).
const RLE_WIDTHS: std::ops::RangeInclusive<usize> = 8..=0x7fff;
/// Runs shorter than this are cheaper as literals.
const MIN_RUN: usize = 4;
/// Longest run one code byte `128 + n` describes.
const MAX_RUN: usize = 127;
/// Longest literal stretch one code byte `n` describes.
const MAX_LITERAL: usize = 128;
/// Bias of the RGBE exponent byte, mantissa bits included: `2^(e - 136)`.
const EXPONENT_BIAS: i32 = 136;
/// Radiance's `setcolr` stores anything smaller than this as black.
const BLACK_BELOW: f64 = 1e-32;
/// Largest `frexp` exponent that fits the exponent byte (`127 + 128`).
const MAX_FREXP_EXPONENT: i32 = 127;

/// Reads a Radiance file.
pub(crate) fn read(path: &Path, limits: &Limits) -> Result<Raster, IoError> {
    let file = super::open_for_read(path)?;
    decode(io::BufReader::new(file), path, limits)
}

struct Header {
    width: usize,
    height: usize,
    bottom_up: bool,
    exposure: f64,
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

/// How a header line ended.
#[derive(PartialEq)]
enum LineEnd {
    /// At a `\n`.
    Newline,
    /// At the end of the file.
    Eof,
    /// At the header size limit.
    TooLong,
}

/// One header line without its `\n` (and a `\r` before it), charged to
/// `budget`.
fn read_line(
    r: &mut impl BufRead,
    path: &Path,
    budget: &mut usize,
) -> Result<(Vec<u8>, LineEnd), IoError> {
    let mut line = Vec::new();
    let n = io::Read::take(&mut *r, *budget as u64 + 1)
        .read_until(b'\n', &mut line)
        .map_err(|e| IoError::read(path, e))?;
    if n > *budget {
        return Ok((line, LineEnd::TooLong));
    }
    *budget -= n;
    if line.last() != Some(&b'\n') {
        return Ok((line, LineEnd::Eof));
    }
    line.pop();
    if line.last() == Some(&b'\r') {
        line.pop();
    }
    Ok((line, LineEnd::Newline))
}

/// The next complete header line.
fn next_line(r: &mut impl BufRead, path: &Path, budget: &mut usize) -> Result<Vec<u8>, IoError> {
    match read_line(r, path, budget)? {
        (line, LineEnd::Newline) => Ok(line),
        (_, end) => Err(unfinished_header(path, end)),
    }
}

/// The error for a header that ends, or grows too long, before its
/// resolution line.
fn unfinished_header(path: &Path, end: LineEnd) -> IoError {
    if end == LineEnd::TooLong {
        IoError::decode(
            path,
            format!("header longer than {MAX_HEADER_BYTES} bytes (no resolution line)"),
        )
    } else {
        IoError::truncated(path, "the header ends before the resolution line")
    }
}

/// Up to 40 characters of header text, quoted and escaped for a message.
fn shown(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    let mut s: String = text.chars().take(40).collect();
    if text.chars().count() > 40 {
        s.push_str("...");
    }
    format!("{s:?}")
}

fn read_header(r: &mut impl BufRead, path: &Path) -> Result<Header, IoError> {
    let mut budget = MAX_HEADER_BYTES;
    let (first, end) = read_line(r, path, &mut budget)?;
    if first.is_empty() && end == LineEnd::Eof {
        return Err(IoError::Empty {
            path: path.to_path_buf(),
        });
    }
    // The magic is checked on whatever came, so that a file of another
    // kind is named as such rather than as a truncated or long header.
    if !(first.starts_with(b"#?RADIANCE") || first.starts_with(b"#?RGBE")) {
        return Err(IoError::decode(
            path,
            format!(
                "not a Radiance file: it starts with {} (expected #?RADIANCE or #?RGBE)",
                shown(&first)
            ),
        ));
    }
    if end != LineEnd::Newline {
        return Err(unfinished_header(path, end));
    }
    let mut exposure = 1.0f64;
    loop {
        let line = next_line(r, path, &mut budget)?;
        if line.is_empty() {
            break;
        }
        let text = String::from_utf8_lossy(&line);
        if let Some(value) = text.strip_prefix("FORMAT=") {
            match value.trim() {
                "32-bit_rle_rgbe" => {}
                "32-bit_rle_xyze" => {
                    return Err(IoError::unsupported(
                        path,
                        "XYZE colour (FORMAT=32-bit_rle_xyze); only 32-bit_rle_rgbe is read",
                    ))
                }
                other => {
                    return Err(IoError::unsupported(
                        path,
                        format!(
                            "FORMAT={}; only 32-bit_rle_rgbe is read",
                            shown(other.as_bytes())
                        ),
                    ))
                }
            }
        } else if let Some(value) = text.strip_prefix("EXPOSURE=") {
            match value.trim().parse::<f64>() {
                Ok(e) if e.is_finite() && e > 0.0 => exposure *= e,
                _ => {
                    return Err(IoError::decode(
                        path,
                        format!(
                            "EXPOSURE={} is not a positive number",
                            shown(value.trim().as_bytes())
                        ),
                    ))
                }
            }
        }
    }
    if !(exposure.is_finite() && exposure > 0.0) {
        return Err(IoError::decode(
            path,
            format!("the EXPOSURE values multiply to {exposure}, not a positive number"),
        ));
    }
    let line = next_line(r, path, &mut budget)?;
    let (width, height, bottom_up) = parse_resolution(&line, path)?;
    Ok(Header {
        width,
        height,
        bottom_up,
        exposure,
    })
}

/// `(width, height, bottom_up)` from `-Y H +X W` or `+Y H +X W`.
fn parse_resolution(line: &[u8], path: &Path) -> Result<(usize, usize, bool), IoError> {
    let text = String::from_utf8_lossy(line);
    let tokens: Vec<&str> = text.split_ascii_whitespace().collect();
    let is_axis = |t: &str| matches!(t, "-Y" | "+Y" | "-X" | "+X");
    let number = |t: &str| {
        if t.bytes().all(|b| b.is_ascii_digit()) {
            t.parse::<usize>().ok()
        } else {
            None
        }
    };
    let bad = || {
        IoError::decode(
            path,
            format!(
                "bad resolution line {} (expected -Y <height> +X <width>)",
                shown(line)
            ),
        )
    };
    let (bottom_up, height, width) = match tokens.as_slice() {
        [y, h, "+X", w] if *y == "-Y" || *y == "+Y" => (
            *y == "+Y",
            number(h).ok_or_else(bad)?,
            number(w).ok_or_else(bad)?,
        ),
        [a, _, b, _] if is_axis(a) && is_axis(b) => {
            return Err(IoError::unsupported(
                path,
                format!(
                    "image orientation {}; only -Y H +X W and +Y H +X W are read",
                    shown(line)
                ),
            ))
        }
        _ => return Err(bad()),
    };
    if width == 0 || height == 0 {
        return Err(IoError::decode(
            path,
            format!("the resolution line {} gives no pixels", shown(line)),
        ));
    }
    Ok((width, height, bottom_up))
}

enum ScanError {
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
fn read_scanline(r: &mut impl BufRead, line: &mut [[u8; 4]]) -> Result<(), ScanError> {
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

/// Radiance's `colr_color`, divided by the header's exposure (`scale` is
/// its inverse).
fn rgbe_to_rgb(p: [u8; 4], scale: f64) -> Rgb {
    if p[3] == 0 {
        return [0.0; 3];
    }
    let f = 2f64.powi(i32::from(p[3]) - EXPONENT_BIAS) * scale;
    [0, 1, 2].map(|c| ((f64::from(p[c]) + 0.5) * f) as f32)
}

/// Radiance's `setcolr`; negative and NaN channels count as 0.
fn rgb_to_rgbe(rgb: Rgb) -> [u8; 4] {
    let c = rgb.map(|v| if v > 0.0 { f64::from(v) } else { 0.0 });
    let d = c[0].max(c[1]).max(c[2]);
    if d <= BLACK_BELOW {
        return [0; 4];
    }
    // frexp: d = m 2^x with m in [0.5, 1). Every f32 is a normal f64, so
    // the exponent field gives x directly; infinity saturates.
    let x = if d.is_finite() {
        ((d.to_bits() >> 52) & 0x7ff) as i32 - 1022
    } else {
        MAX_FREXP_EXPONENT
    };
    let x = x.min(MAX_FREXP_EXPONENT);
    let scale = 2f64.powi(8 - x);
    let mantissa = |v: f64| (v * scale).min(255.0) as u8;
    [
        mantissa(c[0]),
        mantissa(c[1]),
        mantissa(c[2]),
        (x + 128) as u8,
    ]
}

/// Writes `img` as a Radiance file.
pub(crate) fn encode(w: &mut impl Write, img: View<'_>) -> io::Result<()> {
    write!(
        w,
        "#?RADIANCE\n# lightprobe\nFORMAT=32-bit_rle_rgbe\n\n-Y {} +X {}\n",
        img.height, img.width
    )?;
    let width = img.width;
    let mut rgbe = vec![[0u8; 4]; width];
    let mut channel = vec![0u8; width];
    let mut out = Vec::with_capacity(4 * width + 4 + 4 * width.div_ceil(MAX_LITERAL));
    for j in 0..img.height {
        for (d, &s) in rgbe.iter_mut().zip(img.row(j)) {
            *d = rgb_to_rgbe(s);
        }
        out.clear();
        if RLE_WIDTHS.contains(&width) {
            out.extend_from_slice(&[2, 2, (width >> 8) as u8, (width & 0xff) as u8]);
            for c in 0..4 {
                for (b, p) in channel.iter_mut().zip(&rgbe) {
                    *b = p[c];
                }
                encode_runs(&channel, &mut out);
            }
        } else {
            // setcolr never gives (1, 1, 1, e) or (2, 2, ...), whose largest
            // mantissa is below 128, so flat pixels cannot be misread as
            // markers.
            for p in &rgbe {
                out.extend_from_slice(p);
            }
        }
        w.write_all(&out)?;
    }
    Ok(())
}

/// Appends one channel of a new-style scanline: runs of `MIN_RUN` or more
/// equal bytes as `128 + n, byte`, everything between as `n, bytes...`.
fn encode_runs(bytes: &[u8], out: &mut Vec<u8>) {
    let n = bytes.len();
    let mut i = 0;
    while i < n {
        // The next run long enough to be worth a code, starting at or after i.
        let (mut run_start, mut run_len) = (n, 0);
        let mut j = i;
        while j < n {
            let mut k = j + 1;
            while k < n && bytes[k] == bytes[j] && k - j < MAX_RUN {
                k += 1;
            }
            if k - j >= MIN_RUN {
                (run_start, run_len) = (j, k - j);
                break;
            }
            // A run starting inside [j, k) would be shorter still.
            j = k;
        }
        for chunk in bytes[i..run_start].chunks(MAX_LITERAL) {
            out.push(chunk.len() as u8);
            out.extend_from_slice(chunk);
        }
        if run_len > 0 {
            out.push((128 + run_len) as u8);
            out.push(bytes[run_start]);
        }
        i = run_start + run_len;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dec(bytes: &[u8]) -> Result<Raster, IoError> {
        decode(bytes, Path::new("t.hdr"), &Limits::default())
    }

    fn header(resolution: &str) -> Vec<u8> {
        format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n{resolution}\n").into_bytes()
    }

    #[test]
    fn a_known_rgbe_pixel_decodes_to_the_interval_centre() {
        // (128, 64, 0, 129): 2^(129 - 136) = 1/128, so
        // R = 128.5 / 128 = 1.00390625, G = 64.5 / 128 = 0.50390625,
        // B = 0.5 / 128 = 0.00390625, all exact in f32.
        let mut f = header("-Y 1 +X 1");
        f.extend_from_slice(&[128, 64, 0, 129]);
        let r = dec(&f).unwrap();
        assert_eq!((r.width, r.height), (1, 1));
        assert_eq!(r.texels[0], [128.5 / 128.0, 64.5 / 128.0, 0.5 / 128.0]);
        // The same by bit pattern: 1 + 2^-8, 2^-1 (1 + 2^-7), 2^-8.
        let bits = r.texels[0].map(f32::to_bits);
        assert_eq!(bits, [0x3F80_8000, 0x3F01_0000, 0x3B80_0000]);
        // Exponent 0 is black whatever the mantissas.
        let mut f = header("-Y 1 +X 1");
        f.extend_from_slice(&[200, 200, 200, 0]);
        assert_eq!(dec(&f).unwrap().texels[0], [0.0; 3]);
    }

    #[test]
    fn exposure_lines_divide_the_values() {
        // Two EXPOSURE lines multiply: 2 * 2 = 4, so 1.00390625 / 4.
        let mut f =
            b"#?RGBE\nEXPOSURE= 2\nEXPOSURE=2.0\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 1\n".to_vec();
        f.extend_from_slice(&[128, 128, 128, 129]);
        assert_eq!(dec(&f).unwrap().texels[0], [128.5 / 128.0 / 4.0; 3]);
        let bad = b"#?RADIANCE\nEXPOSURE=-1\n\n-Y 1 +X 1\n\0\0\0\0";
        let e = dec(bad).unwrap_err();
        assert!(
            e.to_string().contains("EXPOSURE=\"-1\" is not a positive"),
            "{e}"
        );
    }

    #[test]
    fn flat_scanlines() {
        // 3 wide (below the run-length minimum) and 8 wide without a marker.
        let mut f = header("-Y 2 +X 3");
        for k in 0..6u8 {
            f.extend_from_slice(&[128 + k, 128, 128, 128]);
        }
        let r = dec(&f).unwrap();
        // (128 + k + 0.5) / 256 at exponent 128.
        for k in 0..6 {
            assert_eq!(r.texels[k][0], (128.5 + k as f32) / 256.0);
            assert_eq!(r.texels[k][1], 128.5 / 256.0);
        }
        let mut f = header("-Y 1 +X 8");
        for k in 0..8u8 {
            f.extend_from_slice(&[255, 128 + k, 130, 129]);
        }
        let r = dec(&f).unwrap();
        assert_eq!(r.texels[7], [255.5 / 128.0, 135.5 / 128.0, 130.5 / 128.0]);
    }

    #[test]
    fn run_length_scanlines() {
        // One 8-pixel scanline, each channel coded differently:
        // R a run of 8 x 200; G 8 literals 130..=137; B a run of 4 x 140
        // then 4 literals 141..=144; E a run of 8 x 129.
        let mut f = header("-Y 1 +X 8");
        f.extend_from_slice(&[2, 2, 0, 8]);
        f.extend_from_slice(&[128 + 8, 200]);
        f.push(8);
        f.extend(130..=137u8);
        f.extend_from_slice(&[128 + 4, 140, 4, 141, 142, 143, 144]);
        f.extend_from_slice(&[128 + 8, 129]);
        let r = dec(&f).unwrap();
        for i in 0..8 {
            let b = if i < 4 { 140.0 } else { 137.0 + i as f32 };
            let want = [200.5 / 128.0, (130.5 + i as f32) / 128.0, (b + 0.5) / 128.0];
            assert_eq!(r.texels[i], want, "pixel {i}");
        }
        // A marker with the wrong width, and a run past the end.
        let mut f = header("-Y 1 +X 8");
        f.extend_from_slice(&[2, 2, 0, 9]);
        assert!(matches!(dec(&f), Err(IoError::Decode { .. })));
        let mut f = header("-Y 1 +X 8");
        f.extend_from_slice(&[2, 2, 0, 8, 128 + 9, 1]);
        let e = dec(&f).unwrap_err();
        assert!(e.to_string().contains("scanline 1 of 1: a run of 9"), "{e}");
    }

    #[test]
    fn old_style_repeats() {
        // A, then (1,1,1,2): A twice more; B, then (1,1,1,2): B twice more.
        // In the second file B, (1,1,1,1) repeats B once, and the marker
        // right after it repeats 1 << 8 = 256 times: past the width of 6.
        let a = [150, 140, 130, 128];
        let b = [129, 128, 255, 127];
        let mut f = header("-Y 1 +X 6");
        f.extend_from_slice(&a);
        f.extend_from_slice(&[1, 1, 1, 2]);
        f.extend_from_slice(&b);
        f.extend_from_slice(&[1, 1, 1, 2]);
        let r = dec(&f).unwrap();
        let (da, db) = (rgbe_to_rgb(a, 1.0), rgbe_to_rgb(b, 1.0));
        assert_eq!(r.texels, vec![da, da, da, db, db, db]);
        let mut f = header("-Y 1 +X 6");
        f.extend_from_slice(&b);
        f.extend_from_slice(&[1, 1, 1, 1, 1, 1, 1, 1]);
        assert!(matches!(dec(&f), Err(IoError::Decode { .. })));
        let mut f = header("-Y 1 +X 6");
        f.extend_from_slice(&[1, 1, 1, 1]);
        assert!(matches!(dec(&f), Err(IoError::Decode { .. })));
    }

    #[test]
    fn plus_y_files_are_flipped_so_row_0_is_the_top() {
        // File order: bottom row (exponent 129) first, then top (128).
        let mut f = header("+Y 2 +X 1");
        f.extend_from_slice(&[128, 128, 128, 129]);
        f.extend_from_slice(&[128, 128, 128, 128]);
        let r = dec(&f).unwrap();
        assert_eq!(r.texels[0], [128.5 / 256.0; 3]);
        assert_eq!(r.texels[1], [128.5 / 128.0; 3]);
    }

    #[test]
    fn bad_files_give_specific_errors() {
        let e = dec(b"").unwrap_err();
        assert!(matches!(e, IoError::Empty { .. }), "{e}");
        assert_eq!(e.to_string(), "t.hdr: empty file");

        let e = dec(b"GIF89a\x01\x00garbage\n").unwrap_err();
        assert!(matches!(e, IoError::Decode { .. }), "{e}");
        assert!(e.to_string().contains("not a Radiance file"), "{e}");

        // Another kind of file is named as such, newline or not.
        for other in [&b"GIF89a"[..], &[0x89u8; MAX_HEADER_BYTES + 10][..]] {
            let e = dec(other).unwrap_err();
            assert!(e.to_string().contains("not a Radiance file"), "{e}");
        }

        let e = dec(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n").unwrap_err();
        assert!(matches!(e, IoError::Truncated { .. }), "{e}");

        let e = dec(b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 1 +X 1\n\0\0\0\0").unwrap_err();
        assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
        assert!(e.to_string().contains("xyze"), "{e}");

        let e = dec(&header("+X 4 -Y 2")).unwrap_err();
        assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
        let e = dec(&header("-Y 2 -X 4")).unwrap_err();
        assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
        let e = dec(&header("-Y two +X 4")).unwrap_err();
        assert!(matches!(e, IoError::Decode { .. }), "{e}");
        let e = dec(&header("-Y 0 +X 4")).unwrap_err();
        assert!(matches!(e, IoError::Decode { .. }), "{e}");

        let mut long = b"#?RADIANCE\n".to_vec();
        long.extend(std::iter::repeat_n(b'#', MAX_HEADER_BYTES));
        assert!(matches!(dec(&long), Err(IoError::Decode { .. })));
    }

    #[test]
    fn a_truncated_file_names_the_scanline() {
        let mut f = header("-Y 4 +X 2");
        f.extend_from_slice(&[128; 8 * 2 + 4]); // rows 1, 2 and half of 3
        let e = dec(&f).unwrap_err();
        assert!(matches!(e, IoError::Truncated { .. }), "{e}");
        assert_eq!(
            e.to_string(),
            "t.hdr: truncated: scanline 3 of 4 ends early"
        );
    }

    #[test]
    fn huge_resolution_lines_fail_on_limits_before_allocating() {
        // 60000 x 60000 fits both side limits but not the pixel limit; had
        // the reader allocated first it would have asked for 43 GB.
        for (line, w, h) in [
            ("-Y 100000 +X 200000", 200000, 100000),
            ("-Y 60000 +X 60000", 60000, 60000),
        ] {
            let e = dec(&header(line)).unwrap_err();
            match e {
                IoError::Limits { width, height, .. } => assert_eq!((width, height), (w, h)),
                e => panic!("{e}"),
            }
        }
        let e = dec(&header("-Y 100000 +X 200000")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.hdr: 200000x100000 exceeds the size limit of 65536 x 65536 / 268435456 pixels"
        );
        let e = dec(&header("-Y 99999999999999999999999 +X 2")).unwrap_err();
        assert!(matches!(e, IoError::Decode { .. }), "{e}");
    }

    /// Texels spanning many magnitudes, with flat stretches for the runs.
    fn test_texels(width: usize, height: usize) -> Vec<Rgb> {
        (0..width * height)
            .map(|t| {
                if t % 7 < 3 {
                    [0.25, 0.5, 1.0]
                } else {
                    let x = t as f32;
                    [
                        x * 0.37 + 0.001,
                        2f32.powi((t % 40) as i32 - 20),
                        1e4 / (x + 1.0),
                    ]
                }
            })
            .collect()
    }

    #[test]
    fn write_then_read_is_within_rgbe_precision() {
        for (width, height) in [(4, 3), (8, 2), (50, 5), (300, 2)] {
            let texels = test_texels(width, height);
            let view = View {
                width,
                height,
                texels: &texels,
            };
            let mut bytes = Vec::new();
            encode(&mut bytes, view).unwrap();
            let back = dec(&bytes).unwrap();
            assert_eq!((back.width, back.height), (width, height));
            for (a, b) in texels.iter().zip(&back.texels) {
                // Each channel is within half a mantissa step of the centre
                // decode, a step being 2^-7 of a largest channel's value in
                // [2^(x-1), 2^x): at most 2^-8 of the largest channel.
                let max = a[0].max(a[1]).max(a[2]);
                for c in 0..3 {
                    let err = (a[c] - b[c]).abs();
                    assert!(err <= max / 256.0, "{a:?} -> {b:?}");
                }
            }
        }
    }

    #[test]
    fn runs_compress_and_odd_values_are_clamped() {
        let texels = vec![[1.0f32, 1.0, 1.0]; 1000];
        let mut bytes = Vec::new();
        let view = View {
            width: 1000,
            height: 1,
            texels: &texels,
        };
        encode(&mut bytes, view).unwrap();
        // Marker + per channel 7 full runs of 127 and one of 111.
        let header_len = header("-Y 1 +X 1000").len() + "# lightprobe\n".len();
        assert_eq!(bytes.len(), header_len + 4 + 4 * 8 * 2);

        assert_eq!(rgb_to_rgbe([-1.0, f32::NAN, 0.0]), [0; 4]);
        assert_eq!(rgb_to_rgbe([1e-40, 0.0, 0.0]), [0; 4]);
        // 1.0 = 0.5 * 2^1: exponent 129, mantissa 128.
        assert_eq!(rgb_to_rgbe([1.0, 0.5, -3.0]), [128, 64, 0, 129]);
        let sat = rgb_to_rgbe([f32::INFINITY, f32::MAX, 1.0]);
        assert_eq!(sat, [255, 255, 0, 255]);
    }

    #[test]
    fn no_input_bytes_make_the_reader_panic() {
        // Every cut of a valid file, and single-byte corruptions of it,
        // must give a result or an error.
        let texels = test_texels(12, 3);
        let mut good = Vec::new();
        let view = View {
            width: 12,
            height: 3,
            texels: &texels,
        };
        encode(&mut good, view).unwrap();
        for cut in 0..good.len() {
            assert!(dec(&good[..cut]).is_err(), "cut at {cut}");
        }
        for pos in 0..good.len() {
            for v in [0u8, 1, 2, 0x7f, 0x80, 0x81, 0xff] {
                let mut bad = good.clone();
                bad[pos] = v;
                let _ = dec(&bad);
            }
        }
    }
}
