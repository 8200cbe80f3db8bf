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
//!
//! The 8-bit sRGB code of a display value is chosen here, with the
//! libm-free curve of [`crate::numeric::exact`], and the value is replaced by the
//! linear value at the centre of that code ([`Srgb8`]): the PNG encoder's
//! own curve (which calls the platform's `pow`) lands within `1e-5` of a
//! code there, never near a rounding boundary, so the PNG's bytes do not
//! depend on the machine's libm.

use crate::envmap::Rgb;
use crate::numeric::exact as math;

/// The linear value of each 8-bit sRGB code, and the code of a value.
#[derive(Clone, Debug)]
pub struct Srgb8 {
    levels: [f32; 256],
}

impl Default for Srgb8 {
    fn default() -> Srgb8 {
        Srgb8 {
            levels: std::array::from_fn(|k| math::srgb_to_linear(k as f64 / 255.0) as f32),
        }
    }
}

impl Srgb8 {
    /// The code of a display value: clamped to `[0, 1]`, NaN as 0,
    /// `round(255 srgb(v))`.
    pub fn code(&self, v: f32) -> u8 {
        if v.is_nan() || v <= 0.0 {
            return 0;
        }
        (math::linear_to_srgb(f64::from(v).min(1.0)) * 255.0).round() as u8
    }

    /// `v` moved to the linear value of its code.
    pub fn snap(&self, v: f32) -> f32 {
        self.levels[usize::from(self.code(v))]
    }
}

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
    fn each_code_centre_is_far_from_a_rounding_boundary() {
        // Any faithful sRGB encoder (libm's pow within 1e-12) turns the
        // snapped value of code k back into k: the exact curve puts it
        // within 2e-5 of k (the f32 rounding of the level), 0.5 away from
        // where rounding could go either way. And every byte's decoded
        // value (what a photo pixel holds) snaps to itself.
        let s = Srgb8::default();
        for k in 0..=255u8 {
            let v = s.levels[usize::from(k)];
            let at = math::linear_to_srgb(f64::from(v)) * 255.0;
            assert!((at - f64::from(k)).abs() < 2e-5, "code {k}: {at}");
            assert_eq!(s.code(v), k);
            assert_eq!(s.snap(v), v);
        }
        assert_eq!(s.code(f32::NAN), 0);
        assert_eq!(s.code(7.0), 255);
    }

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
