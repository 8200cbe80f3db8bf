//! Integrals of the basis over equirect texels, for the exact projection
//! of a piecewise-constant map: on an equirect texel `[theta0, theta1] x
//! [phi0, phi1]` the basis separates, `int Y_l^m dw = (int Q_l^m(cos
//! theta) sin theta dtheta) (int cos or sin (m phi) dphi)`. The azimuthal
//! factor is closed form, the centre value times `dphi sinc(m dphi / 2)`
//! ([`sh_column_factor`]); the polar one is a Gauss-Legendre sum in
//! `theta` with nodes chosen from an error bound ([`ShPolarIntegral`],
//! [`GaussLegendre`], [`gauss_legendre_error_bound`](crate::numeric::quadrature::gauss_legendre_error_bound)).
//!
//! # Rules
//! - Every integral is exact (the azimuth) or bounded by a stated error
//!   (the polar rule's nodes come from [`gauss_legendre_error_bound`](crate::numeric::quadrature::gauss_legendre_error_bound) at
//!   [`SH_POLAR_TOLERANCE`]), never a midpoint rule.
//! - `f64` throughout.

use super::{sh_polar_count, ShPolar};
use crate::numeric::quadrature::GaussLegendre;

/// `sin(x) / x`, 1 at 0.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        // sin x / x = 1 - x^2 / 6 + x^4 / 120 - ...: below 1e-4 the
        // series to x^2 is exact to 1e-18 and avoids 0 / 0.
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// The exact integral of `cos(m phi)` (and of `sin(m phi)`) over a column
/// `[phi_c - dphi / 2, phi_c + dphi / 2]`, as a multiple of its centre
/// value times `dphi`: `sinc(m dphi / 2)`, since
/// `int cos(m phi) dphi = (2 / m) sin(m dphi / 2) cos(m phi_c)` and the
/// same with `sin`. Exact for every `m` (zero where `m dphi / 2` is a
/// multiple of `pi`: a column of a `W`-column grid holds no
/// multiple of `W`).
pub fn sh_column_factor(m: usize, dphi: f64) -> f64 {
    sinc(0.5 * m as f64 * dphi)
}

/// The polar factors integrated over a band of polar angle:
/// `int_{theta0}^{theta1} N_l^m P_l^m(cos theta) sin theta dtheta` for every
/// `0 <= m <= l < bands`, which times the azimuth's integral is the
/// integral of `Y_l^m` over a texel (`dw = sin theta dtheta dphi`).
///
/// By Gauss-Legendre quadrature **in theta**: there every integrand
/// `Q_l^m(cos theta) sin theta` is a trigonometric polynomial of degree
/// `l + 1 <= bands`, smooth on every band, the polar caps included, and
/// the rule converges geometrically with a known bound
/// ([`gauss_legendre_error_bound`](crate::numeric::quadrature::gauss_legendre_error_bound)). (In `y = cos theta` the even-`m`
/// factors are polynomials that a rule of `ceil(bands / 2)` nodes would
/// integrate exactly, but the odd-`m` ones carry `sqrt(1 - y^2)`, whose
/// branch point at `y = +-1` ends the polar rows: there a rule in `y`
/// converges only like `n^-3`.)
#[derive(Clone, Debug)]
pub struct ShPolarIntegral {
    polar: ShPolar,
    rule: GaussLegendre,
    height: f64,
}

/// The polar rule's tolerance, relative to `h max|g|` per band: about the
/// `f64` rounding of the sum itself.
pub const SH_POLAR_TOLERANCE: f64 = 1e-15;

impl ShPolarIntegral {
    /// For bands of polar height at most `height` (radians) and the
    /// functions of `polar`.
    pub fn new(polar: ShPolar, height: f64) -> ShPolarIntegral {
        let rule = GaussLegendre::for_trig_degree(polar.bands(), height, SH_POLAR_TOLERANCE);
        ShPolarIntegral {
            polar,
            rule,
            height,
        }
    }

    /// The polar factors' recurrences.
    pub fn polar(&self) -> &ShPolar {
        &self.polar
    }

    /// The number of quadrature nodes per band.
    pub fn nodes(&self) -> usize {
        self.rule.len()
    }

    /// The integrals over `[theta0, theta1]` (`theta1 - theta0` at most the
    /// height given to [`ShPolarIntegral::new`]) into `out` at
    /// [`sh_polar_index`](super::sh_polar_index); `scratch` holds [`sh_polar_count`] values.
    pub fn integrate(&self, theta0: f64, theta1: f64, scratch: &mut [f64], out: &mut [f64]) {
        debug_assert!(theta1 - theta0 <= self.height * (1.0 + 1e-12));
        let count = sh_polar_count(self.polar.bands());
        out[..count].fill(0.0);
        let (mid, half) = (0.5 * (theta0 + theta1), 0.5 * (theta1 - theta0));
        for (&x, &w) in self.rule.nodes().iter().zip(self.rule.weights()) {
            let theta = mid + half * x;
            let (sin_t, cos_t) = theta.sin_cos();
            self.polar.eval(cos_t, sin_t, scratch);
            let weight = half * w * sin_t;
            for (o, &q) in out[..count].iter_mut().zip(&scratch[..count]) {
                *o += weight * q;
            }
        }
    }
}
