//! Writing a Radiance file.
//!
//! Rules:
//! - The header `#?RADIANCE`, `# lightprobe`, `FORMAT=32-bit_rle_rgbe`,
//!   a blank line and `-Y H +X W`: rows top first.
//! - Pixels by [`rgb_to_rgbe`]. Scanlines new-style run-length encoded
//!   when the width allows it (8..=32767), flat otherwise: runs of
//!   [`MIN_RUN`] or more equal bytes as `128 + n, byte`, everything
//!   between as literal stretches of at most 128.

use super::rgbe::rgb_to_rgbe;
use super::{MAX_LITERAL, RLE_WIDTHS};
use crate::io::View;
use std::io::{self, Write};

/// Runs shorter than this are cheaper as literals.
const MIN_RUN: usize = 4;
/// Longest run one code byte `128 + n` describes.
const MAX_RUN: usize = 127;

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
