//! The GGX (Trowbridge-Reitz) split-sum lobe as a function of `c = r.l`
//! alone (docs/GGX.md, from Karis 2013 with `n = v = r`):
//!
//! ```text
//!   k(c) = D(cos(theta/2)) max(c, 0),   cos^2(theta/2) = (1 + c) / 2,
//!   D(mu) = alpha^2 / (pi (mu^2 (alpha^2 - 1) + 1)^2),  alpha = roughness^2
//! ```
//!
//! With `h = (1 - alpha^2) / (2 alpha^2)` the bracket is
//! `alpha^2 (1 + h (1 - c))`, so relative to its peak `k(1) = 1 / (pi alpha^2)`
//! the lobe is the rational function
//!
//! ```text
//!   w(c) = c / (1 + h (1 - c))^2         (c > 0; 0 otherwise)
//! ```
//!
//! increasing in `c` on `[0, 1]`, `w(1) = 1`; roughness 1 is `h = 0`,
//! `w = c`, the clamped cosine. Its mass has a closed form
//! (`u = 1 + h (1 - c)`, `integral c / u^2 dc = (ln u + (1 + h) / u) / h^2`):
//!
//! ```text
//!   F(c0) = integral_0^c0 w(c) dc = (ln(1 + x) - x / (1 + x)) / h^2,
//!   x = -h c0 / (1 + h),   1 + x = (1 + h (1 - c0)) / (1 + h)
//! ```
//!
//! and `F(c0) = sum_{n >= 2} ((n - 1) / n) h^(n-2) (c0 / (1 + h))^n` for
//! small `h`, where the closed form cancels. Over the sphere
//! `integral k dw = 2 pi k(1) F(1) = 2 F(1) / alpha^2` (1 at roughness 1,
//! tending to 4 as roughness goes to 0: `integral D dw_l = 4` with
//! `dw_l = 4 (v.h) dw_h`).
//!
//! - **Cone**: the tails fall off as `(1 - c)^-2`, so a cut where the
//!   weight is small leaves much of the mass outside. The cone for a
//!   tolerance `eps` is the smallest whose outside holds at most `eps` of
//!   the mass: the largest `c0` with `F(c0) / F(1) <= eps` (bisection on
//!   the closed form).
//! - **Zonal coefficients** (Funk-Hecke):
//!   `rho_l = integral_0^1 w(c) P_l(c) dc / F(1)`, by Gauss-Legendre
//!   quadrature on panels graded towards the peak, refined until it
//!   converges (`quadrature.rs`).
//! - Roughness 0 is a delta: the map is the input itself, resampled, and
//!   none of these functions is asked for it.

use super::quadrature::integrate_converged;

/// `h = (1 - alpha^2) / (2 alpha^2)`, `alpha = roughness^2`, for a
/// roughness in `(0, 1]`.
pub(crate) fn h_of(roughness: f64) -> f64 {
    let a2 = roughness.powi(4);
    (1.0 - a2) / (2.0 * a2)
}

/// The lobe relative to its peak, `w(c) = c / (1 + h (1 - c))^2` for
/// `c > 0`, else 0.
pub(crate) fn weight(h: f64, c: f64) -> f64 {
    if c <= 0.0 {
        return 0.0;
    }
    let u = 1.0 + h * (1.0 - c);
    c / (u * u)
}

/// Below this `h` the mass is summed as a series (terms shrink by about
/// `h / (1 + h) < 0.2` each; 60 of them reach far below `f64` rounding).
const SERIES_H: f64 = 0.25;
const SERIES_TERMS: i32 = 60;

/// `F(c0) = integral_0^c0 w(c) dc` for `c0` in `[0, 1]`.
pub(crate) fn mass_below(h: f64, c0: f64) -> f64 {
    let c0 = c0.clamp(0.0, 1.0);
    if h < SERIES_H {
        let y = c0 / (1.0 + h);
        let mut sum = 0.0;
        for n in 2..=SERIES_TERMS {
            let n_f = n as f64;
            sum += (n_f - 1.0) / n_f * h.powi(n - 2) * y.powi(n);
        }
        return sum;
    }
    let u0 = 1.0 + h * (1.0 - c0);
    let ln = (u0 / (1.0 + h)).ln();
    let x_over = -h * c0 / u0;
    (ln - x_over) / (h * h)
}

/// The lobe's whole mass `F(1)`.
pub(crate) fn mass(h: f64) -> f64 {
    mass_below(h, 1.0)
}

/// `integral k dw` over the sphere of the unnormalised lobe
/// `D(cos(theta/2)) max(c, 0)`: `2 F(1) / alpha^2`.
pub fn lobe_integral(roughness: f64) -> f64 {
    2.0 * mass(h_of(roughness)) / roughness.powi(4)
}

/// The share of the lobe's mass at cosines below `c0`, `F(c0) / F(1)`.
pub(crate) fn share_below(h: f64, c0: f64) -> f64 {
    mass_below(h, c0) / mass(h)
}

/// Bisection steps: 2^-80 of `[0, 1]` is far below `f64` spacing near 1.
const BISECTIONS: usize = 80;

/// The largest `c` in `[0, 1]` with `pred(c)` true, for a `pred` true at
/// 0 and monotone (true below some `c`, false above).
fn largest_true(pred: impl Fn(f64) -> bool) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    if pred(hi) {
        return hi;
    }
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (lo + hi);
        if pred(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// The cone's cosine for a tolerance `eps`: the largest `c0` whose
/// outside (`c < c0`) holds at most `eps` of the mass.
pub(crate) fn cutoff_cos(h: f64, eps: f64) -> f64 {
    largest_true(|c| share_below(h, c) <= eps)
}

/// The largest cosine at which the weight is still at most `w` (texels
/// below it weigh at most `w`).
pub(crate) fn cos_at_weight(h: f64, w: f64) -> f64 {
    largest_true(|c| weight(h, c) <= w)
}

/// `rho_l = integral_0^1 w(c) P_l(c) dc / F(1)` for `l < bands` (so
/// `rho_0 = 1`), by converged quadrature; Legendre polynomials by
/// `l P_l = (2l - 1) c P_{l-1} - (l - 1) P_{l-2}`.
pub(crate) fn zonal_coefficients(h: f64, bands: usize) -> Vec<f64> {
    let (sums, converged) = integrate_converged(peak_width(h), bands, |c, out| {
        let w = weight(h, c);
        let (mut p0, mut p1) = (1.0, c);
        for (l, o) in out.iter_mut().enumerate() {
            *o = match l {
                0 => w,
                1 => w * c,
                _ => {
                    let p2 = ((2 * l - 1) as f64 * c * p1 - (l - 1) as f64 * p0) / l as f64;
                    p0 = p1;
                    p1 = p2;
                    w * p2
                }
            };
        }
    });
    debug_assert!(converged, "GGX zonal quadrature did not converge");
    let f1 = mass(h);
    sums.iter().map(|s| s / f1).collect()
}

/// `sum_l (2l + 1) rho_l^2 = 4 pi integral k_n^2 dw = 2 integral_0^1 w^2 dc
/// / F(1)^2` for the normalised lobe `k_n` (the total that the SH
/// truncation error is a share of).
pub(crate) fn legendre_energy(h: f64) -> f64 {
    let (sum, _) = integrate_converged(peak_width(h), 1, |c, out| {
        let w = weight(h, c);
        out[0] = w * w;
    });
    let f1 = mass(h);
    2.0 * sum[0] / (f1 * f1)
}

/// `integral_0^1 (Lap w)^2 dc / integral_0^1 w^2 dc`, the sphere's
/// Laplacian `Lap w = (1 - c^2) w'' - 2 c w'` of the lobe against the lobe
/// (see [`super::Lobe::laplacian_ratio`]), with `u = 1 + h (1 - c)`,
/// `w' = 1 / u^2 + 2 h c / u^3` and `w'' = 4 h / u^3 + 6 h^2 c / u^4`, by
/// converged quadrature. The kink of `w` at `c = 0` is left out: its
/// Laplacian is a line of weight `w'(0) = 1 / (1 + h)^2` on the horizon.
pub(crate) fn laplacian_ratio(h: f64) -> f64 {
    let (sums, _) = integrate_converged(peak_width(h), 2, |c, out| {
        let u = 1.0 + h * (1.0 - c);
        let (u2, u3) = (u * u, u * u * u);
        let w1 = 1.0 / u2 + 2.0 * h * c / u3;
        let w2 = 4.0 * h / u3 + 6.0 * h * h * c / (u2 * u2);
        let laplacian = (1.0 - c * c) * w2 - 2.0 * c * w1;
        out[0] = laplacian * laplacian;
        let w = weight(h, c);
        out[1] = w * w;
    });
    sums[0] / sums[1]
}

/// The peak's width in `1 - c`: `w` halves by about `1 - c = 0.4 / h`.
fn peak_width(h: f64) -> f64 {
    (1.0 / h.max(1e-300)).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `integral_0^c0 w` by a plain midpoint sum in `t = 1 - c` on a
    /// logarithmic grid (an independent check of the closed form).
    fn midpoint_mass(h: f64, c0: f64) -> f64 {
        let n = 400_000;
        let (t_lo, t_hi) = ((1.0 - c0).max(1e-14), 1.0f64);
        let (a, b) = (t_lo.ln(), t_hi.ln());
        let mut sum = 0.0;
        for i in 0..n {
            let s = a + (b - a) * (i as f64 + 0.5) / n as f64;
            let t = s.exp();
            sum += weight(h, 1.0 - t) * t * (b - a) / n as f64;
        }
        // The part [0, t_lo] (only when c0 = 1), where w is about 1/(1 + h t)^2.
        if c0 >= 1.0 {
            sum += t_lo / (1.0 + h * t_lo);
        }
        sum
    }

    #[test]
    fn mass_closed_form_matches_a_midpoint_sum_and_the_limits() {
        for roughness in [0.02, 0.05, 0.1, 0.3, 0.6, 0.8, 0.9, 1.0] {
            let h = h_of(roughness);
            for c0 in [0.1, 0.5, 0.9, 0.999, 1.0] {
                let (got, want) = (mass_below(h, c0), midpoint_mass(h, c0));
                assert!(
                    ((got - want) / want).abs() < 1e-6,
                    "r = {roughness}, c0 = {c0}: {got} vs {want}"
                );
            }
        }
        // Roughness 1 is the clamped cosine: F(c0) = c0^2 / 2, integral 1.
        assert!((mass_below(0.0, 0.7) - 0.245).abs() < 1e-15);
        assert!((lobe_integral(1.0) - 1.0).abs() < 1e-15);
        // Tends to 4 (integral D dw_l = 4) as the lobe narrows.
        assert!((lobe_integral(0.01) - 4.0).abs() < 1e-5);
        // Series and closed form agree where they meet.
        let h = SERIES_H;
        let series = {
            let y = 0.8 / (1.0 + h);
            (2..=SERIES_TERMS)
                .map(|n| (n as f64 - 1.0) / n as f64 * h.powi(n - 2) * y.powi(n))
                .sum::<f64>()
        };
        let u0 = 1.0 + h * 0.2;
        let closed = ((u0 / (1.0 + h)).ln() + h * 0.8 / u0) / (h * h);
        assert!((series - closed).abs() < 1e-13, "{series} vs {closed}");
    }

    #[test]
    fn the_cone_keeps_all_but_eps_of_the_mass() {
        // Roughness 1: share below c0 is c0^2, so c0 = sqrt(eps).
        assert!((cutoff_cos(0.0, 1e-4) - 1e-2).abs() < 1e-12);
        // Narrow lobes, far tails: share below c0 is about
        // (1 - c0)^-1 / (h (1 + h)) ... checked against the closed form.
        for roughness in [0.02, 0.05, 0.2, 0.5] {
            let h = h_of(roughness);
            for eps in [1e-3, 1e-5] {
                let c0 = cutoff_cos(h, eps);
                assert!(share_below(h, c0) <= eps);
                assert!(share_below(h, c0 + 1e-9) > eps * (1.0 - 1e-6));
            }
        }
        // The issue's figure: where the weight falls under 1e-5 of its
        // peak, about 3e-3 of the mass is outside at roughness 0.05.
        let h = h_of(0.05);
        let share = share_below(h, cos_at_weight(h, 1e-5));
        assert!((2e-3..4e-3).contains(&share), "{share}");
    }

    #[test]
    fn zonal_coefficients_of_the_clamped_cosine_at_roughness_one() {
        // h = 0: k = c / pi on the hemisphere, rho = 1, 2/3, 1/4, 0, -1/24.
        let rho = zonal_coefficients(0.0, 5);
        for (got, want) in rho.iter().zip([1.0, 2.0 / 3.0, 0.25, 0.0, -1.0 / 24.0]) {
            assert!((got - want).abs() < 1e-12, "{rho:?}");
        }
        // The energy: 2 integral c^2 / F(1)^2 = 2 (1/3) / (1/4) = 8/3.
        assert!((legendre_energy(0.0) - 8.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn quadrature_converges_to_the_closed_form_mass() {
        // rho_0 = integral w / F(1) must be 1 for every roughness.
        for roughness in [0.005, 0.02, 0.05, 0.1, 0.3, 0.7, 1.0] {
            let h = h_of(roughness);
            let (sum, converged) = integrate_converged(peak_width(h), 1, |c, out| {
                out[0] = weight(h, c);
            });
            assert!(converged, "r = {roughness}");
            assert!(
                (sum[0] / mass(h) - 1.0).abs() < 1e-10,
                "r = {roughness}: {}",
                sum[0] / mass(h)
            );
        }
    }
}
