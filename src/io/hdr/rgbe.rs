//! One pixel each way between RGBE and linear RGB, following Radiance's
//! `color.c`.
//!
//! Rules:
//! - **Decoding** is `colr_color`: `e = 0` is black, otherwise channel
//!   `c` is `(c + 0.5) 2^(e - 136)`, the centre of the interval the
//!   mantissa stands for, divided by the header's exposure.
//! - **Encoding** is `setcolr`: with `frexp(max(r, g, b)) = (m, x)`, the
//!   exponent byte is `x + 128` and each channel `floor(c 256 / 2^x)`;
//!   negative channels and NaN count as 0, anything under
//!   [`BLACK_BELOW`] is black, values too large saturate.

use crate::envmap::Rgb;

/// Bias of the RGBE exponent byte, mantissa bits included: `2^(e - 136)`.
const EXPONENT_BIAS: i32 = 136;
/// Radiance's `setcolr` stores anything smaller than this as black.
const BLACK_BELOW: f64 = 1e-32;
/// Largest `frexp` exponent that fits the exponent byte (`127 + 128`).
const MAX_FREXP_EXPONENT: i32 = 127;

/// Radiance's `colr_color`, divided by the header's exposure (`scale` is
/// its inverse).
pub(super) fn rgbe_to_rgb(p: [u8; 4], scale: f64) -> Rgb {
    if p[3] == 0 {
        return [0.0; 3];
    }
    let f = 2f64.powi(i32::from(p[3]) - EXPONENT_BIAS) * scale;
    [0, 1, 2].map(|c| ((f64::from(p[c]) + 0.5) * f) as f32)
}

/// Radiance's `setcolr`; negative and NaN channels count as 0.
pub(super) fn rgb_to_rgbe(rgb: Rgb) -> [u8; 4] {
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
