//! Elementary functions that give the same bits on every machine.
//!
//! `f64::sin`, `atan2`, `powf`, `exp2`, `ln` and their kin call the
//! platform's libm, and libms differ in their last bits: glibc, musl,
//! macOS and the Windows runtime, and even one glibc on two processors,
//! since it picks FMA or SSE2 builds of `sin`, `atan`, `exp`, `log` and
//! `pow` at run time. A render whose regression image must be
//! byte-identical on any machine cannot let those bits into what it
//! computes, so everything that feeds the image (the camera's focal
//! length, rotations, the sample warps, the environment's texel
//! directions and lookups, the normals' angles, the exposure, the blend
//! of two maps, the sRGB curve) uses these instead.
//!
//! # Rules
//! - Only `+ - * /`, `sqrt`, comparisons and bit manipulation, which IEEE
//!   754 rounds exactly the same way everywhere; never `mul_add` (Rust
//!   never fuses `a * b + c` on its own, whatever `target-cpu`).
//! - Argument reduction, then a truncated Taylor series in Horner form,
//!   with enough terms that the truncation is below `1e-16` relative on
//!   the reduced range; the coefficients `1/n!`, `1/(2n+1)` are constants
//!   rounded once by the compiler. Accuracy is a few `f64` ulps (the tests
//!   bound it against libm), far below what an `f32` image can show; what
//!   matters is that the bits do not depend on the machine.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, LN_2, PI};

/// `pi / 2` split in two for Cody and Waite's reduction: the high part has
/// 33 significant bits, so `k * PIO2_HI` is exact for `|k| < 2^20`.
const PIO2_HI: f64 = 1.570_796_326_734_125_6;
/// `pi / 2 - PIO2_HI`.
const PIO2_LO: f64 = 6.077_100_506_506_192e-11;
/// Largest `|x|` reduced accurately (`2^20 pi / 2`); beyond it the result
/// is still deterministic, only less accurate.
const REDUCE_LIMIT: f64 = 1.6e6;

/// `sin(r)` for `|r| <= pi / 4`: Taylor to `r^19` (next term < 1e-20),
/// as `r (1 - r^2/(2 3) (1 - r^2/(4 5) (1 - ...)))`.
fn sin_kernel(r: f64) -> f64 {
    let r2 = r * r;
    let mut p = 1.0;
    for n in (1..=9).rev() {
        let k = 2 * n;
        p = 1.0 - r2 / f64::from(k * (k + 1)) * p;
    }
    r * p
}

/// `cos(r)` for `|r| <= pi / 4`: Taylor to `r^20`.
fn cos_kernel(r: f64) -> f64 {
    let r2 = r * r;
    let mut p = 1.0;
    for n in (1..=10).rev() {
        let k = 2 * n;
        p = 1.0 - r2 / f64::from((k - 1) * k) * p;
    }
    p
}

/// `(sin x, cos x)`.
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !x.is_finite() {
        return (f64::NAN, f64::NAN);
    }
    let k = if x.abs() <= FRAC_PI_4 {
        0.0
    } else {
        (x / FRAC_PI_2).round()
    };
    let r = if x.abs() <= REDUCE_LIMIT {
        (x - k * PIO2_HI) - k * PIO2_LO
    } else {
        x - k * FRAC_PI_2
    };
    let (s, c) = (sin_kernel(r), cos_kernel(r));
    match (k.rem_euclid(4.0)) as u8 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `sin x`.
pub fn sin(x: f64) -> f64 {
    sin_cos(x).0
}

/// `cos x`.
pub fn cos(x: f64) -> f64 {
    sin_cos(x).1
}

/// `tan x`.
pub fn tan(x: f64) -> f64 {
    let (s, c) = sin_cos(x);
    s / c
}

/// `atan x` for `0 <= x <= 1`: two half-angle steps
/// `atan x = 2 atan(x / (1 + sqrt(1 + x^2)))` bring `x` under
/// `tan(pi / 16) < 0.2`, then Taylor to `x^27` (next term < 1e-19).
fn atan_unit(x: f64) -> f64 {
    let mut y = x;
    for _ in 0..2 {
        y /= 1.0 + (1.0 + y * y).sqrt();
    }
    let y2 = y * y;
    let mut p = 0.0;
    for n in (0..=13).rev() {
        let term = 1.0 / f64::from(2 * n + 1);
        p = term - y2 * p;
    }
    4.0 * y * p
}

/// `atan2(y, x)` in `[-pi, pi]`, with `atan2(0, 0) = 0`.
pub fn atan2(y: f64, x: f64) -> f64 {
    if y.is_nan() || x.is_nan() {
        return f64::NAN;
    }
    let (ax, ay) = (x.abs(), y.abs());
    if ax == 0.0 && ay == 0.0 {
        return if x.is_sign_negative() {
            PI.copysign(y)
        } else {
            0.0f64.copysign(y)
        };
    }
    let a = if ay <= ax {
        atan_unit(ay / ax)
    } else {
        FRAC_PI_2 - atan_unit(ax / ay)
    };
    let a = if x < 0.0 { PI - a } else { a };
    a.copysign(y)
}

/// `acos x` for `x` in `[-1, 1]` (clamped), as
/// `atan2(sqrt(1 - x^2), x)`.
pub fn acos(x: f64) -> f64 {
    let x = x.clamp(-1.0, 1.0);
    atan2(((1.0 - x) * (1.0 + x)).sqrt(), x)
}

/// `2^x`: `2^n` for the integer part (exact, built from its bits) times
/// `e^(f ln 2)` for the fraction `f` in `[0, 1)` (Taylor to the 20th
/// power, next term < 1e-19). Saturates to 0 and infinity.
pub fn exp2(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x >= 1024.0 {
        return f64::INFINITY;
    }
    if x < -1074.0 {
        return 0.0;
    }
    let n = x.floor();
    let t = (x - n) * LN_2;
    let mut p = 1.0;
    for k in (1..=20).rev() {
        p = 1.0 + t / f64::from(k) * p;
    }
    // 2^n in two exact factors, so that subnormal results work too.
    let n = n as i32;
    let (a, b) = (n / 2, n - n / 2);
    p * pow2(a) * pow2(b)
}

/// `2^n` for `-1022 <= n <= 1023`, exactly.
fn pow2(n: i32) -> f64 {
    f64::from_bits(((n + 1023) as u64) << 52)
}

/// `ln x` for `x > 0` (NaN below, infinity at infinity): `x = m 2^e`
/// with `m` in `[sqrt(1/2), sqrt(2))`, then `ln m = 2 atanh(z)`,
/// `z = (m - 1) / (m + 1)`, `|z| < 0.172`, Taylor to `z^23` (next term
/// < 1e-19).
pub fn ln(x: f64) -> f64 {
    if x.is_nan() || x < 0.0 {
        return f64::NAN;
    }
    if x == 0.0 {
        return f64::NEG_INFINITY;
    }
    if x.is_infinite() {
        return f64::INFINITY;
    }
    // Subnormals: scale into the normal range first.
    let (x, extra) = if x < f64::MIN_POSITIVE {
        (x * pow2(60), -60)
    } else {
        (x, 0)
    };
    let bits = x.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i32 - 1023;
    let mut m = f64::from_bits((bits & ((1 << 52) - 1)) | (1023 << 52));
    if m > std::f64::consts::SQRT_2 {
        m /= 2.0;
        e += 1;
    }
    let z = (m - 1.0) / (m + 1.0);
    let z2 = z * z;
    let mut p = 0.0;
    for n in (0..=11).rev() {
        p = 1.0 / f64::from(2 * n + 1) + z2 * p;
    }
    2.0 * z * p + f64::from(e + extra) * LN_2
}

/// `x^y` for `x > 0`, as `2^(y ln x / ln 2)`.
pub fn powf(x: f64, y: f64) -> f64 {
    exp2(y * ln(x) / LN_2)
}

/// The exact sRGB encoding curve (IEC 61966-2-1) on `[0, 1]`.
pub fn linear_to_srgb(v: f64) -> f64 {
    if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * powf(v, 1.0 / 2.4) - 0.055
    }
}

/// The exact sRGB decoding curve.
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        powf((c + 0.055) / 1.055, 2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative difference, with an absolute floor for values near 0.
    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1e-300) || (a - b).abs() <= tol * 1e-3
    }

    /// A fixed sequence over `[lo, hi]` (a linear congruential generator).
    fn points(lo: f64, hi: f64, n: usize) -> Vec<f64> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
            })
            .collect()
    }

    #[test]
    fn the_functions_agree_with_libm_to_a_few_ulps() {
        // libm's own results are within an ulp of the truth; ours are
        // bounded against them at 8e-16 absolute for sin and cos on the
        // ranges the renderer uses, and at 1e-15 relative for the rest
        // (atan measured at 6.6e-16 worst over [0, 1], the half-angle
        // steps' roundings; exp2, ln and pow chain two steps).
        for x in points(-20.0, 20.0, 20_000) {
            let (s, c) = sin_cos(x);
            assert!(
                (s - x.sin()).abs() < 4e-16 * 2.0,
                "sin {x}: {s} vs {}",
                x.sin()
            );
            assert!(
                (c - x.cos()).abs() < 4e-16 * 2.0,
                "cos {x}: {c} vs {}",
                x.cos()
            );
        }
        for (y, x) in points(-5.0, 5.0, 5000)
            .into_iter()
            .zip(points(-3.0, 7.0, 5000).into_iter().rev())
        {
            let a = atan2(y, x);
            assert!(close(a, y.atan2(x), 1e-15), "atan2({y}, {x}): {a}");
        }
        for x in points(-1.0, 1.0, 5000) {
            assert!((acos(x) - x.acos()).abs() < 1e-15, "acos {x}");
        }
        for x in points(-60.0, 60.0, 5000) {
            assert!(close(exp2(x), x.exp2(), 1e-15), "exp2 {x}");
        }
        for x in points(1e-6, 1e6, 5000) {
            assert!(close(ln(x), x.ln(), 1e-15), "ln {x}");
        }
        // pow where the sRGB curves use it.
        for x in points(1e-6, 1.0, 5000) {
            assert!(
                close(powf(x, 1.0 / 2.4), x.powf(1.0 / 2.4), 1e-15),
                "pow {x}"
            );
            assert!(close(powf(x, 2.4), x.powf(2.4), 2e-15), "pow {x}");
        }
    }

    #[test]
    fn known_values_on_paper() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert_eq!(exp2(3.0), 8.0);
        assert_eq!(exp2(-2.0), 0.25);
        assert_eq!(exp2(0.0), 1.0);
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert_eq!(atan2(0.0, -1.0), PI);
        assert_eq!(atan2(1.0, 0.0), FRAC_PI_2);
        assert_eq!(acos(1.0), 0.0);
        assert!((acos(-1.0) - PI).abs() < 1e-15);
        assert!((sin(PI / 6.0) - 0.5).abs() < 1e-16);
        assert!((tan(PI / 4.0) - 1.0).abs() < 2e-16);
        assert!((ln(8.0) - 3.0 * LN_2).abs() < 1e-15);
        assert!((linear_to_srgb(1.0) - 1.0).abs() < 1e-15);
        assert!((srgb_to_linear(0.5) - 0.214_041_140_482_232_55).abs() < 1e-15);
        assert!(exp2(-1074.0) > 0.0 && exp2(2000.0).is_infinite());
        assert!(ln(5e-324).is_finite());
    }
}
