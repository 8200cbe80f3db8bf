//! A frame's sensor noise, measured on the frame itself.
//!
//! Rules:
//! - Immerkaer's operator (1996): the 3 x 3 mask `[1 -2 1; -2 4 -2; 1 -2
//!   1]`, the difference of two Laplacians. It is 0 on any plane, so a
//!   smooth scene hardly moves it, and on white noise of standard
//!   deviation `sigma` its response has standard deviation `6 sigma` (the
//!   root of the sum of its squared weights, 36).
//! - Robustly: the median of the absolute response, over `6 * 0.6745`
//!   (the median of `|N(0, 1)|`), so that edges and texture, a minority
//!   of a frame's pixels, do not count. Only pixels whose whole 3 x 3
//!   neighbourhood is usable (neither black nor clipped, as the caller
//!   says) take part: a clipped area would read as noise-free. Every
//!   other pixel of every other row is enough for a median.
//! - The result is in codes. A noise-free frame measures 0 (its rounding
//!   is a staircase, and the median passes over the steps); on a noisy one
//!   the rounding adds its `1/12` to the variance.

use super::Frame;

/// The median of `|N(0, 1)|`.
const HALF_NORMAL_MEDIAN: f64 = 0.6745;
/// The gain of the operator on white noise.
const GAIN: f64 = 6.0;
/// Every this many pixels along a row, and rows: a median of a quarter of
/// a frame's pixels is as good and four times cheaper.
const STRIDE: usize = 2;

/// Per channel, the noise of `frame` over the codes `clip` leaves usable
/// (neither 0 nor clipped).
pub fn frame_noise(frame: &Frame, clip: &super::clip::Clip) -> [f64; 3] {
    std::array::from_fn(|c| noise_sigma(frame, c, |z| z != 0 && !clip.is_clipped(z, c)))
}

/// The noise of channel `c` of `frame`, codes (module rules); 0 when no
/// pixel qualifies.
pub fn noise_sigma(frame: &Frame, c: usize, usable: impl Fn(u8) -> bool) -> f64 {
    let (w, h) = (frame.width, frame.height);
    let code = |x: usize, y: usize| frame.codes[3 * (y * w + x) + c];
    // |response| <= 8 * 255 (the mask's positive weights sum to 8, its
    // negative ones to -8): a histogram finds the median in one pass.
    let mut hist = vec![0u64; 8 * 255 + 1];
    let mut count = 0u64;
    const MASK: [[i32; 3]; 3] = [[1, -2, 1], [-2, 4, -2], [1, -2, 1]];
    for y in (1..h.saturating_sub(1)).step_by(STRIDE) {
        for x in (1..w.saturating_sub(1)).step_by(STRIDE) {
            let mut ok = true;
            let mut r = 0i32;
            for (dy, row) in MASK.iter().enumerate() {
                for (dx, &m) in row.iter().enumerate() {
                    let z = code(x + dx - 1, y + dy - 1);
                    ok &= usable(z);
                    r += m * i32::from(z);
                }
            }
            if ok {
                hist[r.unsigned_abs() as usize] += 1;
                count += 1;
            }
        }
    }
    let mut acc = 0;
    for (v, &n) in hist.iter().enumerate() {
        acc += n;
        if count > 0 && 2 * acc >= count {
            return v as f64 / (GAIN * HALF_NORMAL_MEDIAN);
        }
    }
    0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::simulate::Rng;

    /// A plane (even a steep one) measures 0; Gaussian noise of 4 codes
    /// on a plane measures 4 within 5 % (200 x 200 pixels; the median's
    /// spread is far smaller, rounding to codes adds 1/12 in variance).
    #[test]
    fn planes_measure_zero_and_noise_its_sigma() {
        let plane = Frame::grey(64, 48, |x, y| (10 + 2 * x + y) as u8);
        assert_eq!(noise_sigma(&plane, 1, |_| true), 0.0);
        let mut rng = Rng::new(3);
        let noisy = Frame::grey(200, 200, |x, y| {
            let v = 60.0 + 0.3 * x as f64 + 0.2 * y as f64 + 4.0 * rng.normal();
            v.round().clamp(0.0, 255.0) as u8
        });
        let s = noise_sigma(&noisy, 0, |_| true);
        let want = (16.0f64 + 1.0 / 12.0).sqrt();
        assert!((s - want).abs() < 0.05 * want, "{s} vs {want}");
        // Nothing usable: 0.
        assert_eq!(noise_sigma(&noisy, 0, |_| false), 0.0);
    }
}
