//! Babylon.js's RGBD texels: linear RGB in four bytes, a shared divisor in
//! alpha, as `toRGBD` encodes them and `fromRGBD` decodes them
//! (BabylonJS/Babylon.js, `packages/dev/core/src/Shaders/ShadersInclude/helperFunctions.fx`,
//! commit dcc0e702; the bytes as `Misc/dumpTools.pure.ts` stores a float
//! render target, `round(clamp(v, 0, 1) 255)`, commit c860971d). The
//! `.env` file's faces and glTF `EXT_lights_image_based`'s PNG images
//! hold them.
//!
//! # Rules
//! ```text
//!   toRGBD(c):   m = max(c.r, c.g, c.b, 1e-7)
//!                k = floor(max(255 / m, 1)),  clamped to 255  (D = k / 255)
//!                rgb = (c D)^(1/2.2), clamped to [0, 1]
//!                bytes (round(255 rgb), k)
//!   fromRGBD:    c = (rgb / 255)^2.2 / (k / 255)
//! ```
//!
//! - **Range.** `k >= 1`, so RGBD holds values up to 255 (`k = 1`, `rgb =
//!   1`); above that a channel clamps to 255 ([`RgbdLoss::clamped`]
//!   counts them). Negatives and NaN, which `toRGBD` would send through
//!   `pow` (undefined in GLSL), are stored as 0 ([`RgbdLoss::zeroed`]).
//! - **Quantisation.** A channel's byte `b` decodes to `((b / 255)^2.2) /
//!   D`; neighbouring codes differ by about `2.2 / b` of the value, so the
//!   relative step is largest for the darkest channels of a texel.
//! - **Deterministic bytes** (CONVENTIONS section 8): the gamma curve is
//!   never evaluated at encode time. Byte `b` of `v = c D` in `[0, 1]` is
//!   the number of thresholds `t_j = (j + 0.5) / 255`, `j = 0..254`, with
//!   `v^(1/2.2) >= t_j`, that is `v^5 >= t_j^11` (`2.2 = 11 / 5`), both
//!   sides products of IEEE multiplications, the same on every machine.
//!   That is `round(255 v^(1/2.2))` (ties up) up to the last bit of the
//!   products. Decoding uses `powf`, as a GPU's `pow` would.

/// The largest value RGBD holds (`rgbdMaxRange`).
pub const RGBD_MAX: f32 = 255.0;

/// `maxEps`'s epsilon: the smallest maximum `toRGBD` divides by.
const EPSILON: f64 = 1e-7;

/// `v^5 >= t_j^11` thresholds of the gamma-encoded bytes (module doc).
fn thresholds() -> &'static [f64; 255] {
    static TABLE: std::sync::OnceLock<[f64; 255]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|j| {
            let t = (j as f64 + 0.5) / 255.0;
            let t2 = t * t;
            let t4 = t2 * t2;
            let t8 = t4 * t4;
            t8 * t2 * t
        })
    })
}

/// The byte of `v` in `[0, 1]` gamma-encoded with power `1 / 2.2`.
fn gamma_byte(v: f64) -> u8 {
    let v2 = v * v;
    let v5 = v2 * v2 * v;
    thresholds().partition_point(|&t| t <= v5) as u8
}

/// Babylon's `toRGBD` of one linear RGB texel, as the four bytes of an
/// RGBA8 image; negatives and NaN as 0, values above [`RGBD_MAX`] as it.
pub fn to_rgbd(rgb: [f32; 3]) -> [u8; 4] {
    let c = rgb.map(|v| if v > 0.0 { v as f64 } else { 0.0 });
    let m = c[0].max(c[1]).max(c[2]).max(EPSILON);
    let k = (255.0 / m).max(1.0).floor().min(255.0);
    let d = k / 255.0;
    let [r, g, b] = c.map(|v| gamma_byte((v * d).min(1.0)));
    [r, g, b, k as u8]
}

/// Babylon's `fromRGBD` of four bytes: linear RGB (0 for an alpha of 0,
/// which `toRGBD` never writes).
pub fn from_rgbd(rgbd: [u8; 4]) -> [f32; 3] {
    if rgbd[3] == 0 {
        return [0.0; 3];
    }
    let d = rgbd[3] as f32 / 255.0;
    [0, 1, 2].map(|c| (rgbd[c] as f32 / 255.0).powf(2.2) / d)
}

/// What RGBD cannot hold of some texels: channel values stored as 0
/// (negative or NaN) and those above [`RGBD_MAX`], clamped, with the
/// largest.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RgbdLoss {
    /// Channel values below 0 or NaN.
    pub zeroed: usize,
    /// Channel values above 255.
    pub clamped: usize,
    /// The largest channel value (0 if none is above 0).
    pub largest: f32,
}

impl RgbdLoss {
    /// The loss of `texels`.
    pub fn of(texels: &[[f32; 3]]) -> RgbdLoss {
        let mut loss = RgbdLoss::default();
        for &v in texels.iter().flatten() {
            if v.is_nan() || v < 0.0 {
                loss.zeroed += 1;
            } else if v > RGBD_MAX {
                loss.clamped += 1;
            }
            if v > loss.largest {
                loss.largest = v;
            }
        }
        loss
    }

    /// Both losses together.
    pub fn combined(self, other: RgbdLoss) -> RgbdLoss {
        RgbdLoss {
            zeroed: self.zeroed + other.zeroed,
            clamped: self.clamped + other.clamped,
            largest: self.largest.max(other.largest),
        }
    }
}

/// A `width x height` RGBA8 PNG of `texels` (row-major, row 0 at the
/// top) RGBD-encoded, by the `image` crate's encoder (default
/// compression and filter: the same bytes for the same texels).
pub fn rgbd_png(width: usize, height: usize, texels: &[[f32; 3]]) -> Vec<u8> {
    use image::ImageEncoder;
    assert_eq!(texels.len(), width * height, "one texel per pixel");
    let bytes: Vec<u8> = texels.iter().flat_map(|&t| to_rgbd(t)).collect();
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(
            &bytes,
            width as u32,
            height as u32,
            image::ExtendedColorType::Rgba8,
        )
        .expect("encoding a PNG in memory");
    png
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `toRGBD` with the gamma evaluated directly, in f64: the formula of
    /// the module doc, for comparison.
    fn to_rgbd_pow(rgb: [f32; 3]) -> [u8; 4] {
        let c = rgb.map(|v| v.max(0.0) as f64);
        let m = c[0].max(c[1]).max(c[2]).max(1e-7);
        let k = (255.0 / m).max(1.0).floor().min(255.0);
        let byte = |v: f64| ((v * k / 255.0).min(1.0).powf(1.0 / 2.2) * 255.0).round() as u8;
        [byte(c[0]), byte(c[1]), byte(c[2]), k as u8]
    }

    #[test]
    fn bytes_match_babylons_formula_on_paper() {
        // 1.0: k = floor(255 / 1) = 255, D = 1, rgb = 1 -> (255, 255, 255, 255).
        assert_eq!(to_rgbd([1.0, 1.0, 1.0]), [255, 255, 255, 255]);
        // 2.0 in red: k = floor(127.5) = 127, v D = 2 * 127 / 255 = 0.99608,
        // ^(1/2.2) = 0.99822, * 255 = 254.55 -> 255.
        assert_eq!(to_rgbd([2.0, 0.0, 0.0]), [255, 0, 0, 127]);
        // 0.5 grey: k = 255 (255/0.5 = 510, clamped), 0.5^(1/2.2) = 0.72974,
        // * 255 = 186.08 -> 186.
        assert_eq!(to_rgbd([0.5, 0.5, 0.5]), [186, 186, 186, 255]);
        // 1000 clamps: k = 1, rgb = 1000/255 clamped to 1.
        assert_eq!(to_rgbd([1000.0, 0.0, 0.0]), [255, 0, 0, 1]);
        // Negatives and NaN are 0; black is (0, 0, 0, 255).
        assert_eq!(to_rgbd([-1.0, f32::NAN, 0.0]), [0, 0, 0, 255]);
    }

    #[test]
    fn the_threshold_encoder_is_the_pow_formula() {
        // Every value on a fine log grid from 1e-4 to 300, each channel.
        let mut differ = 0;
        for i in 0..20000 {
            let v = 10f64.powf(-4.0 + 6.5 * i as f64 / 20000.0) as f32;
            for rgb in [[v, v * 0.3, v * 0.01], [v * 0.5, v, 0.2]] {
                if to_rgbd(rgb) != to_rgbd_pow(rgb) {
                    differ += 1;
                }
            }
        }
        assert_eq!(differ, 0);
    }

    #[test]
    fn decoding_returns_the_value_within_the_quantisation() {
        // From 1 up, the texel's largest channel has v D in (1/2, 1] (k =
        // floor(255 / v)), so its byte is at least 255 * 0.5^(1/2.2) = 186
        // and half a code is at most 1.1 / 186 = 0.6 % of the value.
        for v in [1.0f32, 7.5, 100.0, 127.9, 254.0] {
            let back = from_rgbd(to_rgbd([v, v, v]));
            assert!((back[0] - v).abs() <= 0.006 * v, "{v}: {back:?}");
        }
        // Below 1, k = 255 and the byte is 255 v^(1/2.2): 0.3 -> 148, half
        // a code 1.1 / 148 = 0.75 %.
        let back = from_rgbd(to_rgbd([0.3, 0.3, 0.3]));
        assert!((back[0] - 0.3).abs() <= 0.0075 * 0.3, "{back:?}");
        assert_eq!(from_rgbd([10, 20, 30, 0]), [0.0; 3]);
    }

    #[test]
    fn losses_are_counted() {
        let loss = RgbdLoss::of(&[[300.0, 1.0, -2.0], [f32::NAN, 256.0, 0.0]]);
        assert_eq!(
            loss,
            RgbdLoss {
                zeroed: 2,
                clamped: 2,
                largest: 300.0
            }
        );
    }

    #[test]
    fn a_png_decodes_to_its_bytes() {
        let texels = [[0.5, 1.0, 2.0], [3.0, 0.0, 0.1]];
        let png = rgbd_png(2, 1, &texels);
        let image = image::load_from_memory(&png).unwrap().to_rgba8();
        assert_eq!(image.as_raw()[..4], to_rgbd(texels[0]));
        assert_eq!(image.as_raw()[4..], to_rgbd(texels[1]));
        assert_eq!(png, rgbd_png(2, 1, &texels), "the same bytes twice");
    }
}
