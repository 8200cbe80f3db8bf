//! The few distributions the capture's decisions rest on: the normal (the
//! clip margin from the share of clipped codes that read 255) and Fisher's
//! F (the drift test of [`super::refine`]).
//!
//! Rules:
//! - Each function is written from its textbook definition (Abramowitz and
//!   Stegun 7.1 and 26.5; Numerical Recipes 6.2 and 6.4 for the series and
//!   continued fractions), with an absolute error below `1e-12` on the
//!   ranges the capture uses; the tests check them against published
//!   table values.
//! - Quantiles are found by bisection on the distribution function, which
//!   is monotone, so they cannot diverge: 200 halvings of a bracket.

use std::f64::consts::PI;

/// The complementary error function `erfc x = 2 / sqrt(pi) int_x^inf e^-t^2 dt`.
pub fn erfc(x: f64) -> f64 {
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 2.0 {
        // The Maclaurin series of erf (A&S 7.1.5), converging fast here.
        let (mut term, mut sum, x2) = (x, x, x * x);
        for n in 1..200 {
            term *= -x2 / n as f64;
            let add = term / (2 * n + 1) as f64;
            sum += add;
            if add.abs() < 1e-17 * sum.abs() {
                break;
            }
        }
        return 1.0 - 2.0 / PI.sqrt() * sum;
    }
    // The continued fraction (A&S 7.1.14) by Lentz's method:
    // erfc x = e^-x^2 / sqrt(pi) * 1 / (x + (1/2) / (x + 1 / (x + (3/2) / ...))).
    let tiny = 1e-300;
    let mut f = x;
    let (mut c, mut d) = (x, 0.0);
    for n in 1..500 {
        let a = n as f64 / 2.0;
        d = x + a * d;
        d = if d.abs() < tiny { 1.0 / tiny } else { 1.0 / d };
        c = x + a / c;
        if c.abs() < tiny {
            c = tiny;
        }
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    (-x * x).exp() / (PI.sqrt() * f)
}

/// The standard normal distribution function `Phi(x)`.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// The standard normal quantile: `x` with `Phi(x) = p`, `0 < p < 1`.
pub fn normal_quantile(p: f64) -> f64 {
    bisect(normal_cdf, p, -40.0, 40.0)
}

/// `ln Gamma(x)` for `x > 0` (Lanczos, g = 7, nine terms).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Gamma(x) Gamma(1 - x) = pi / sin(pi x).
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularised incomplete beta function `I_x(a, b)`.
pub fn incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    // The continued fraction converges fast for x < (a + 1) / (a + b + 2);
    // the symmetry I_x(a, b) = 1 - I_{1-x}(b, a) covers the rest.
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(x, a, b) / a
    } else {
        1.0 - front * beta_fraction(1.0 - x, b, a) / b
    }
}

/// The continued fraction of the incomplete beta (NR 6.4), by Lentz.
fn beta_fraction(x: f64, a: f64, b: f64) -> f64 {
    let tiny = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    d = if d.abs() < tiny { 1.0 / tiny } else { 1.0 / d };
    let mut h = d;
    for m in 1..1000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        for aa in [
            m * (b - m) * x / ((qam + m2) * (a + m2)),
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
        ] {
            d = 1.0 + aa * d;
            d = if d.abs() < tiny { 1.0 / tiny } else { 1.0 / d };
            c = 1.0 + aa / c;
            if c.abs() < tiny {
                c = tiny;
            }
            h *= d * c;
        }
        if (d * c - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// The distribution function of Fisher's F with `d1` and `d2` degrees of
/// freedom at `f >= 0`.
pub fn f_cdf(f: f64, d1: f64, d2: f64) -> f64 {
    if f <= 0.0 {
        return 0.0;
    }
    incomplete_beta(d1 * f / (d1 * f + d2), d1 / 2.0, d2 / 2.0)
}

/// The `p` quantile of Fisher's F with `d1` and `d2` degrees of freedom.
pub fn f_quantile(p: f64, d1: f64, d2: f64) -> f64 {
    bisect(|f| f_cdf(f, d1, d2), p, 0.0, 1e9)
}

/// `x` in `[lo, hi]` with `cdf(x) = p`, `cdf` non-decreasing.
fn bisect(cdf: impl Fn(f64) -> f64, p: f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Published values: erfc from A&S table 7.1, normal quantiles and F
    /// quantiles from the usual tables (NIST/SEMATECH e-Handbook 1.3.6.7).
    #[test]
    fn functions_match_published_tables() {
        assert!((erfc(0.5) - 0.479_500_122_186_953_5).abs() < 1e-13);
        assert!((erfc(1.0) - 0.157_299_207_050_285_1).abs() < 1e-13);
        assert!((erfc(3.0) - 2.209_049_699_858_544e-5).abs() < 1e-16);
        assert!((erfc(-1.0) - 1.842_700_792_949_715).abs() < 1e-13);
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-9);
        assert!((normal_quantile(0.999) - 3.090_232_306_167_813).abs() < 1e-9);
        assert!((normal_quantile(0.5)).abs() < 1e-12);
        // F(0.99; d1, d2): 3, 10 -> 6.552; 3, 30 -> 4.510; 3, 100 -> 3.984.
        assert!((f_quantile(0.99, 3.0, 10.0) - 6.552).abs() < 1e-3);
        assert!((f_quantile(0.99, 3.0, 30.0) - 4.510).abs() < 1e-3);
        assert!((f_quantile(0.99, 3.0, 100.0) - 3.984).abs() < 1e-3);
        // F(0.95; 1, 1) = 161.45.
        assert!((f_quantile(0.95, 1.0, 1.0) - 161.448).abs() < 1e-2);
        // I_x(1, 1) = x; I_x(a, b) = 1 - I_{1-x}(b, a).
        assert!((incomplete_beta(0.3, 1.0, 1.0) - 0.3).abs() < 1e-14);
        let (a, b) = (2.5, 7.0);
        assert!((incomplete_beta(0.2, a, b) + incomplete_beta(0.8, b, a) - 1.0).abs() < 1e-13);
    }
}
