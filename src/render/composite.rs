//! Putting the object and its shadow into the photograph.
//!
//! Per pixel, with `n` samples of which `k` see the object, coverage
//! `a = k / n`, the photo's linear value `B` (decoded from sRGB) and the
//! shadow ratio `S` (1 off the catcher):
//!
//! ```text
//!   display = sum_covered T(2^EV L) / n + (1 - a) S B     (then sRGB, 8 bit)
//!   linear  = sum_covered   2^EV L  / n + (1 - a) S B     (the EXR)
//! ```
//! `T` is the tone map. The photo is only ever multiplied by `S`; a pixel
//! with `k = 0` and `S = 1` is `B` itself, bit for bit, and sRGB encoding
//! gives back the photo's byte.

use crate::envmap::Rgb;

/// The object's samples in one pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelSamples {
    /// Sum of the tone-mapped samples.
    pub display: [f32; 3],
    /// Sum of the exposed linear samples.
    pub linear: [f32; 3],
    /// Samples that see the object.
    pub covered: u32,
}

/// The composite of one pixel: `(display, linear)`.
pub fn pixel(object: &PixelSamples, samples: u32, background: Rgb, shadow: [f32; 3]) -> (Rgb, Rgb) {
    let b: Rgb = if shadow == [1.0; 3] {
        background
    } else {
        std::array::from_fn(|c| background[c] * shadow[c])
    };
    if object.covered == 0 {
        return (b, b);
    }
    let n = samples as f32;
    let rest = 1.0 - object.covered as f32 / n;
    let mix = |sum: [f32; 3]| -> Rgb { std::array::from_fn(|c| sum[c] / n + rest * b[c]) };
    (mix(object.display), mix(object.linear))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn untouched_pixels_are_the_background_and_edges_mix_by_coverage() {
        let bg = [0.2, 0.4, 0.6];
        let none = PixelSamples::default();
        assert_eq!(pixel(&none, 4, bg, [1.0; 3]), (bg, bg));
        let half = PixelSamples {
            display: [1.0, 1.0, 1.0],
            linear: [4.0, 4.0, 4.0],
            covered: 2,
        };
        let (d, l) = pixel(&half, 4, bg, [0.5; 3]);
        assert!((d[0] - (0.25 + 0.5 * 0.1)).abs() < 1e-7);
        assert!((l[2] - (1.0 + 0.5 * 0.3)).abs() < 1e-7);
    }
}
