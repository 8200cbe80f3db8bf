//! Fast approximations of elementary functions, for the inner loops that
//! the platform's libm would dominate.
//!
//! # Rules
//! - Each function states its worst error, measured against libm by a
//!   test here, and where its polynomial comes from (`scripts/fit_pow.py`
//!   fits them, near-minimax).
//! - Only `+ - * /`, `sqrt`, comparisons and bit manipulation, never
//!   `mul_add`: like [`super::exact`], the bits are the same on every
//!   machine, they are only further from the true value.
//! - The `f32` lane versions generic over fused multiply-adds, which the
//!   prefilter's kernels inline into their own loops, stay beside those
//!   kernels.

use std::f64::consts::PI;

/// `atan(x) = x P(x^2)` on `[0, 1]`, highest power first: a near-minimax
/// fit (`scripts/fit_pow.py`), worst error 9e-10 rad, a ten-thousandth of
/// a texel of a 16384-wide map.
const ATAN_POLY: [f64; 10] = [
    -0.001_509_303_123_524_684_7,
    0.009_567_340_086_870_121,
    -0.028_490_775_860_295_553,
    0.055_028_100_976_078_23,
    -0.082_137_617_081_689_73,
    0.108_780_099_408_702_45,
    -0.142_472_226_835_655_2,
    0.199_964_368_143_094_23,
    -0.333_331_803_770_455_07,
    0.999_999_980_560_363_8,
];

/// `atan2(y, x)` to 9e-10 rad, by octant reduction to `ATAN_POLY`
/// (0 at the origin). The library's took a quarter of the mipmap
/// benchmark's samples, locating cube texels in an equirect pyramid
/// (`envmap::pyramid`). The
/// polynomial is in Estrin's form, whose chain of dependent operations is
/// half as long as Horner's (4 % faster here, measured; selects instead of
/// the octant branches measured 8 % slower).
#[inline(always)]
pub fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (num, den) = if ay > ax { (ax, ay) } else { (ay, ax) };
    if den == 0.0 {
        return 0.0;
    }
    let t = num / den;
    let z = t * t;
    let z2 = z * z;
    let z4 = z2 * z2;
    let z8 = z4 * z4;
    // c[k] is the coefficient of z^k.
    let c = |k: usize| ATAN_POLY[ATAN_POLY.len() - 1 - k];
    let pair = |k: usize| c(k) + c(k + 1) * z;
    let low = (pair(0) + pair(2) * z2) + (pair(4) + pair(6) * z2) * z4;
    let p = low + pair(8) * z8;
    let mut a = t * p;
    if ay > ax {
        a = std::f64::consts::FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    a.copysign(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_polynomial_atan2_is_within_1e9_rad() {
        for k in 0..20000 {
            let angle = -PI + 2.0 * PI * (k as f64 + 0.37) / 20000.0;
            for r in [1e-3, 1.0, 7.5] {
                let (y, x) = (r * angle.sin(), r * angle.cos());
                let err = (atan2(y, x) - y.atan2(x)).abs();
                assert!(err < 1e-9, "atan2({y}, {x}): {err}");
            }
        }
        assert_eq!(atan2(0.0, 0.0), 0.0);
    }
}
