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
//!   hold, never from a constant. A pixel lies inside a clipped area of a
//!   channel when a strict majority of its `WINDOW x WINDOW - 1`
//!   neighbours (itself left out, so the choice says nothing about its own
//!   draw) read 255 in that channel. Its deficit `255 - z` is noise when at
//!   most [`MAX_DEFICIT`] codes; a larger one is detail (a dark window bar,
//!   a wire across a lamp) and is left out.
//! - Noise is modelled as Gaussian of spread `sigma` on a value at the
//!   clip, rounded: a clipped pixel reads 255 when its noise is above
//!   -1/2, with probability `p0 = Phi(1/2 / sigma)`. So `sigma` follows
//!   from the share `p0` of deficits 0 alone, which thin dark detail close
//!   to the clip can only raise (a conservative margin), and the margin is
//!   the smallest `m` with `P(deficit > m) = Phi(-(m + 1/2) / sigma)` at
//!   most `1 - `[`COVER`]: `m = ceil(z sigma - 1/2)`, `z = Phi^-1(COVER)`,
//!   capped at [`MAX_DEFICIT`]. Values above the clip read 255 more often,
//!   so the spread of the values exactly at it, which need the margin most,
//!   is if anything underestimated by a capture's mix; the tests measure
//!   how far.
//! - A capture without clipped areas has margin 0: only 255 is clipped, as
//!   does one whose clipped areas all read 255.

use super::Frame;

/// Side of the neighbourhood that decides whether a pixel is inside a
/// clipped area.
pub const WINDOW: usize = 5;
/// The share of a clipped code's noise the margin covers.
pub const COVER: f64 = 0.999;
/// The largest deficit taken for noise inside a clipped area; larger ones
/// are detail.
pub const MAX_DEFICIT: u8 = 32;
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
    /// Per channel, the pixels found inside clipped areas with a deficit
    /// taken for noise (at most [`MAX_DEFICIT`]).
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
            let noise = &total[c][..=usize::from(MAX_DEFICIT)];
            let n: u64 = noise.iter().sum();
            samples[c] = n as usize;
            if n == 0 || noise[0] == n {
                continue;
            }
            margin[c] = margin_for(noise[0] as f64 / n as f64);
        }
        ClipMeasure {
            clip: Clip { margin },
            samples,
        }
    }
}

/// The margin for a share `p0` of clipped-area codes that read 255, `0 <
/// p0 < 1` (module rules).
fn margin_for(p0: f64) -> u8 {
    use super::stats::normal_quantile;
    // p0 <= 1/2 means more than half the area reads below 255: no noise
    // at the clip does that, so the margin is the cap.
    if p0 <= 0.5 {
        return MAX_DEFICIT;
    }
    let sigma = 0.5 / normal_quantile(p0);
    let m = (normal_quantile(COVER) * sigma - 0.5).ceil().max(0.0);
    m.min(f64::from(MAX_DEFICIT)) as u8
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
        let majority = ((WINDOW * WINDOW - 1) / 2 + 1) as u32;
        for y in r..h - r {
            for x in r..w - r {
                let (x0, y0, x1, y1) = (x - r, y - r, x + r + 1, y + r + 1);
                let n = sat[y1 * stride + x1] + sat[y0 * stride + x0]
                    - sat[y0 * stride + x1]
                    - sat[y1 * stride + x0];
                let z = frame.codes[3 * (y * w + x) + c];
                if n - u32::from(z == CLIP_CODE) >= majority {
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

    /// `frames` frames of side `n` whose channel R lies at the clip and
    /// channel G two codes above it, both with Gaussian noise of spread
    /// `sigma`, rounded and clipped at 255 as a sensor does; channel B is
    /// 100 (no clipped area). `line` > 0 draws a dark wire (code 60) across
    /// every `line`-th row of R and G.
    fn noisy_clip(frames: usize, n: usize, sigma: f64, line: usize, seed: u64) -> Vec<Frame> {
        let mut rng = crate::capture::simulate::Rng::new(seed);
        (0..frames)
            .map(|_| {
                let mut code = |v: f64| (v + sigma * rng.normal()).round().min(255.0) as u8;
                let mut codes = Vec::with_capacity(3 * n * n);
                for y in 0..n {
                    for _ in 0..n {
                        let (r, g) = (code(255.0), code(257.0));
                        if line > 0 && y % line == line / 2 {
                            codes.extend_from_slice(&[60, 60, 100]);
                        } else {
                            codes.extend_from_slice(&[r, g, 100]);
                        }
                    }
                }
                Frame {
                    width: n,
                    height: n,
                    codes,
                }
            })
            .collect()
    }

    /// The margin on paper for noise of spread `sigma` at the clip: the
    /// smallest `m` with `Phi(-(m + 1/2) / sigma) <= 0.001`, from the
    /// table value `Phi^-1(0.999) = 3.0902`.
    fn margin_on_paper(sigma: f64) -> u8 {
        (3.0902 * sigma - 0.5).ceil() as u8
    }

    /// Gaussian noise of four spreads at the clip: the margin is the one
    /// on paper (one code more at most, where the sample's share of 255s
    /// lands just past a boundary), and over every pixel of channel R the
    /// share of codes below the lowest clipped one stays under 0.2 %.
    /// Channel G, two codes above the clip, reads 255 more often and needs
    /// no larger margin; channel B has none.
    #[test]
    fn the_margin_covers_gaussian_noise_at_the_clip() {
        for (k, sigma) in [0.5, 1.0, 2.0, 3.0].into_iter().enumerate() {
            let frames = noisy_clip(4, 100, sigma, 0, 11 + k as u64);
            let m = Clip::measure(&frames.iter().collect::<Vec<_>>());
            let paper = margin_on_paper(sigma);
            let [r, g, b] = m.clip.margin;
            assert!(
                r == paper || r == paper + 1,
                "sigma {sigma}: {r} vs {paper}"
            );
            assert!(g <= r && b == 0, "sigma {sigma}: {:?}", m.clip.margin);
            let below = frames
                .iter()
                .flat_map(|f| f.codes.chunks(3))
                .filter(|p| !m.clip.is_clipped(p[0], 0))
                .count();
            let share = below as f64 / (4 * 100 * 100) as f64;
            assert!(share < 0.002, "sigma {sigma}: {share}");
        }
    }

    /// A wire across a clipped lamp is detail, not noise: one dark row in
    /// eight (12.5 % of the area, far past any quantile of the deficits)
    /// leaves the margin where it is without the wire.
    #[test]
    fn thin_dark_detail_does_not_widen_the_margin() {
        let plain = noisy_clip(4, 100, 0.5, 0, 3);
        let wired = noisy_clip(4, 100, 0.5, 8, 3);
        let m_plain = Clip::measure(&plain.iter().collect::<Vec<_>>());
        let m_wired = Clip::measure(&wired.iter().collect::<Vec<_>>());
        assert_eq!(m_plain.clip.margin[0], margin_on_paper(0.5));
        assert_eq!(m_wired.clip.margin, m_plain.clip.margin);
    }
}
