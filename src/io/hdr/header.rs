//! The header of a Radiance file, up to and with its resolution line.
//!
//! Rules:
//! - The first line is the magic, `#?RADIANCE` or `#?RGBE`; it is checked
//!   on whatever came, so that a file of another kind is named as such
//!   rather than as a truncated or long header. An empty file is
//!   [`IoError::Empty`].
//! - `FORMAT=32-bit_rle_rgbe` or no `FORMAT` line; XYZE and any other
//!   format are unsupported.
//! - Each `EXPOSURE=` must be a positive number and their product too; the
//!   radiance returned is the stored value divided by it.
//! - A blank line ends the variables; the next line is the resolution,
//!   `-Y H +X W` (top row first) or `+Y H +X W` (bottom row first), with
//!   at least one pixel; a rotated or mirrored orientation is unsupported.
//! - The whole header is at most [`MAX_HEADER_BYTES`]; lines end at `\n`,
//!   a `\r` before it is dropped.

use crate::io::IoError;
use std::io::{self, BufRead};
use std::path::Path;

/// Longest header (magic to resolution line) read before giving up.
pub(super) const MAX_HEADER_BYTES: usize = 64 * 1024;

pub(super) struct Header {
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) bottom_up: bool,
    pub(super) exposure: f64,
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

pub(super) fn read_header(r: &mut impl BufRead, path: &Path) -> Result<Header, IoError> {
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
