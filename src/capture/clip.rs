//! Clipped codes: which pixel codes only say "at least this bright"
//! (THEORY section 6; issue 20).
//!
//! Rules:
//! - The clip code is 255. With sensor noise a saturated pixel does not
//!   read 255 every time: the noise pulls it down by a few codes, and
//!   those 253s and 254s have small but non-zero hat weights, so a merge
//!   that trusts them darkens and tints every lamp clipped in all frames.
//!   So per channel a **margin** `m` is measured, and every code
//!   `z >= 255 - m` is clipped ([`Clip::is_clipped`]).
//! - The margin comes from the codes the capture's clipped areas actually
//!   hold, never from a constant: a pixel lies inside a clipped area of a
//!   channel when a strict majority of the codes of its
//!   [`WINDOW`]` x `[`WINDOW`] neighbourhood (itself included) are 255 in
//!   that channel (noise pushes a saturated pixel below 255 at most half
//!   of the time, since it also rounds up to 255 from above the clip; an
//!   unclipped area reads 255 at most where it is within half a code of
//!   the clip). The deficits `255 - z` of those pixels, over every frame,
//!   are the spread of a clipped code, and the margin is their
//!   [`QUANTILE`] (nearest rank; the rest are the edges of clipped areas,
//!   whose majority is clipped but whose centre is not).
//! - A capture without clipped areas has margin 0: only 255 is clipped.

use super::Frame;

/// Side of the neighbourhood that decides whether a pixel is inside a
/// clipped area.
pub const WINDOW: usize = 5;
/// The share of clipped-area deficits the margin covers.
pub const QUANTILE: f64 = 0.99;
/// The code a saturated pixel reads without noise.
pub const CLIP_CODE: u8 = 255;

/// Which codes are clipped, per channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Clip {
    /// Per channel: codes `>= 255 - margin` are clipped.
    pub margin: [u8; 3],
}

/// What [`Clip::measure`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClipMeasure {
    /// The clip rule.
    pub clip: Clip,
    /// Per channel, the pixels found inside clipped areas.
    pub samples: [usize; 3],
}

impl Clip {
    /// Only code 255 is clipped.
    pub const EXACT: Clip = Clip { margin: [0; 3] };

    /// Whether code `z` of channel `c` is clipped.
    pub fn is_clipped(&self, z: u8, c: usize) -> bool {
        z >= CLIP_CODE - self.margin[c]
    }

    /// The lowest clipped code of channel `c`.
    pub fn lowest(&self, c: usize) -> u8 {
        CLIP_CODE - self.margin[c]
    }

    /// Measures the margin from the clipped areas of `frames` (module
    /// rules).
    pub fn measure(frames: &[&Frame]) -> ClipMeasure {
        use rayon::prelude::*;
        // Per channel a histogram of deficits 0..=255, summed over frames.
        let hists: Vec<[[u64; 256]; 3]> = frames.par_iter().map(|f| deficits(f)).collect();
        let mut total = [[0u64; 256]; 3];
        for h in &hists {
            for c in 0..3 {
                for (t, v) in total[c].iter_mut().zip(h[c].iter()) {
                    *t += v;
                }
            }
        }
        let mut margin = [0u8; 3];
        let mut samples = [0usize; 3];
        for c in 0..3 {
            let n: u64 = total[c].iter().sum();
            samples[c] = n as usize;
            if n == 0 {
                continue;
            }
            // Nearest rank: the smallest deficit with at least
            // ceil(QUANTILE n) samples at or below it.
            let rank = (QUANTILE * n as f64).ceil() as u64;
            let mut acc = 0;
            for (d, &count) in total[c].iter().enumerate() {
                acc += count;
                if acc >= rank {
                    margin[c] = d as u8;
                    break;
                }
            }
        }
        ClipMeasure {
            clip: Clip { margin },
            samples,
        }
    }
}

/// Per channel, the histogram of `255 - z` over one frame's pixels inside
/// clipped areas.
fn deficits(frame: &Frame) -> [[u64; 256]; 3] {
    let (w, h) = (frame.width, frame.height);
    let r = WINDOW / 2;
    let mut out = [[0u64; 256]; 3];
    if w < WINDOW || h < WINDOW {
        return out;
    }
    // A summed-area table of "code is 255" per channel, (w + 1) x (h + 1).
    let stride = w + 1;
    for (c, hist) in out.iter_mut().enumerate() {
        let mut sat = vec![0u32; stride * (h + 1)];
        for y in 0..h {
            let mut row = 0u32;
            for x in 0..w {
                row += u32::from(frame.codes[3 * (y * w + x) + c] == CLIP_CODE);
                sat[(y + 1) * stride + x + 1] = sat[y * stride + x + 1] + row;
            }
        }
        let majority = (WINDOW * WINDOW / 2 + 1) as u32;
        for y in r..h - r {
            for x in r..w - r {
                let (x0, y0, x1, y1) = (x - r, y - r, x + r + 1, y + r + 1);
                let n = sat[y1 * stride + x1] + sat[y0 * stride + x0]
                    - sat[y0 * stride + x1]
                    - sat[y1 * stride + x0];
                if n >= majority {
                    let z = frame.codes[3 * (y * w + x) + c];
                    hist[usize::from(CLIP_CODE - z)] += 1;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(w: usize, h: usize, f: impl Fn(usize, usize) -> [u8; 3]) -> Frame {
        let mut codes = Vec::with_capacity(3 * w * h);
        for y in 0..h {
            for x in 0..w {
                codes.extend_from_slice(&f(x, y));
            }
        }
        Frame {
            width: w,
            height: h,
            codes,
        }
    }

    /// Noise-free: a clipped square reads 255 throughout, so the margin
    /// is 0 and only 255 is clipped; a frame with nothing clipped finds no
    /// samples.
    #[test]
    fn noise_free_clipping_has_margin_zero() {
        let f = frame(40, 30, |x, y| {
            if (10..30).contains(&x) && (5..25).contains(&y) {
                [255; 3]
            } else {
                [100; 3]
            }
        });
        let m = Clip::measure(&[&f]);
        assert_eq!(m.clip, Clip::EXACT);
        // The square's pixels whose 5 x 5 window holds at least 13 of
        // its pixels: a window centred on an edge row holds 3 x 5 = 15, so
        // every pixel counts but the three at each corner whose window
        // holds 3 x 3 = 9 or 3 x 4 = 12; one pixel outside it holds at most
        // 2 x 5 = 10. On paper: 400 - 4 x 3 = 388.
        assert_eq!(m.samples, [388; 3]);
        let dark = frame(40, 30, |_, _| [200; 3]);
        assert_eq!(Clip::measure(&[&dark]).samples, [0; 3]);
    }

    /// A clipped area whose codes are 255, 254 and 253 with
    /// probabilities 0.6, 0.3 and 0.1, drawn independently per pixel:
    /// 10 % of the deficits are 2, so the 99 % margin is 2 (a window's
    /// majority of 255s says nothing about its centre's draw); channel B,
    /// all 255, stays 0.
    #[test]
    fn the_margin_covers_the_spread_of_clipped_codes() {
        let mut rng = crate::capture::simulate::Rng::new(5);
        let draws: Vec<u8> = (0..60 * 60)
            .map(|_| match rng.uniform() {
                u if u < 0.1 => 253,
                u if u < 0.4 => 254,
                _ => 255,
            })
            .collect();
        let f = frame(60, 60, |x, y| {
            let g = draws[y * 60 + x];
            [g, g, 255]
        });
        let m = Clip::measure(&[&f]);
        assert_eq!(m.clip.margin, [2, 2, 0]);
        assert!(m.clip.is_clipped(253, 0) && !m.clip.is_clipped(252, 0));
        assert!(m.clip.is_clipped(255, 2) && !m.clip.is_clipped(254, 2));
    }
}
