//! Real spherical harmonics (THEORY section 4): the basis only, no maps.
//!
//! `B` bands are the degrees `l < B`, `B^2` functions; function `(l, m)`,
//! `-l <= m <= l`, has the index `i = l (l + 1) + m` ([`sh_index`]).
//! Angles are those of CONVENTIONS.md section 2: `theta` from +Y, `phi`
//! from +X towards +Z, `d = (sin theta cos phi, cos theta, sin theta sin phi)`.
//!
//! ```text
//!   Y_l^m  = sqrt(2) K_l^m  P_l^m(cos theta)   cos(m phi)     m > 0
//!   Y_l^0  =         K_l^0  P_l^0(cos theta)                  m = 0
//!   Y_l^m  = sqrt(2) K_l^|m| P_l^|m|(cos theta) sin(|m| phi)  m < 0
//!   K_l^m  = sqrt((2l + 1) / (4 pi) (l - m)! / (l + m)!)
//!
//!   l = 0:          1/2 sqrt(1/pi)
//!   l = 1, m = -1 0 1:  sqrt(3/(4 pi)) (z, y, x)
//!   l = 2, m = -2..2:   1/2 sqrt(15/pi) x z,  1/2 sqrt(15/pi) y z,
//!                       1/4 sqrt(5/pi) (3 y^2 - 1),
//!                       1/2 sqrt(15/pi) x y,  1/4 sqrt(15/pi) (x^2 - z^2)
//! ```
//!
//! **Sign convention: no Condon-Shortley phase.** `P_m^m = (2m - 1)!!
//! sin^m theta >= 0`, so every `Y_l^l` is positive at `phi = 0` and
//! `Y_1^1 = +sqrt(3/(4 pi)) x`. This is the convention of Ramamoorthi and
//! Hanrahan (2001), whose published coefficients are ours index for index
//! once their axes are renamed: their `z` (up) is our `y`, their `y` our
//! `z` (their `x` is ours). Sloan, cmft and Filament include the phase
//! `(-1)^m`: to convert from or to them negate every coefficient with odd
//! `m` (of either sign), and mind their own axis conventions.
//!
//! The polar factors `N_l^m P_l^m(cos theta)` (`N = K` for `m = 0`,
//! `sqrt(2) K` otherwise) are evaluated by the fully normalised
//! recurrences, which never form the unnormalised `P_m^m` (it overflows
//! `f32` at `m = 29` and `f64` near `m = 150`):
//!
//! ```text
//!   Q_0^0     = 1 / sqrt(4 pi)
//!   Q_m^m     = sqrt((2m + 1) / (2m)) sin theta Q_{m-1}^{m-1}
//!   Q_{m+1}^m = sqrt(2m + 3) cos theta Q_m^m
//!   Q_l^m     = a_lm (cos theta Q_{l-1}^m - b_lm Q_{l-2}^m),
//!   a_lm = sqrt((4l^2 - 1) / (l^2 - m^2)),
//!   b_lm = sqrt(((l - 1)^2 - m^2) / (4 (l - 1)^2 - 1))
//! ```
//!
//! (each is the unnormalised recurrence of THEORY section 4 with
//! `K_l^m` folded in), and `cos(m phi)`, `sin(m phi)` by complex
//! multiplication.
//!
//! **Integrals over texels** (for the exact projection of a
//! piecewise-constant map): on an equirect texel `[theta0, theta1] x
//! [phi0, phi1]` the basis separates, `int Y_l^m dw = (int Q_l^m(cos
//! theta) sin theta dtheta) (int cos or sin (m phi) dphi)`. The azimuthal
//! factor is closed form, the centre value times `dphi sinc(m dphi / 2)`
//! ([`sh_column_factor`]); the polar one is a Gauss-Legendre sum in
//! `theta` with nodes chosen from an error bound ([`ShPolarIntegral`],
//! [`GaussLegendre`], [`gauss_legendre_error_bound`]).

pub use crate::numeric::quadrature::{gauss_legendre_error_bound, GaussLegendre};
use glam::DVec3;
use std::f64::consts::SQRT_2;

/// Index of the function `(l, m)`: `l (l + 1) + m`.
pub fn sh_index(l: usize, m: isize) -> usize {
    debug_assert!(
        m.unsigned_abs() <= l,
        "|m| = {} > l = {l}",
        m.unsigned_abs()
    );
    (l * (l + 1)).wrapping_add_signed(m)
}

/// Number of functions in `bands` bands: `bands^2`.
pub fn sh_count(bands: usize) -> usize {
    bands * bands
}

/// Index of the polar factor `(l, m)`, `0 <= m <= l`, in the triangular
/// layout [`ShPolar::eval`] fills: `l (l + 1) / 2 + m`.
pub fn sh_polar_index(l: usize, m: usize) -> usize {
    debug_assert!(m <= l);
    l * (l + 1) / 2 + m
}

/// Number of polar factors in `bands` bands: `bands (bands + 1) / 2`.
pub fn sh_polar_count(bands: usize) -> usize {
    bands * (bands + 1) / 2
}

/// The recurrence constants of the polar factors of `bands` bands, so that
/// evaluating them at one `theta` costs about three flops each.
#[derive(Clone, Debug)]
pub struct ShPolar {
    bands: usize,
    /// `sqrt((2m + 1) / (2m))`, by `m` (entry 0 unused).
    diagonal: Vec<f64>,
    /// `a_lm`, in the triangular layout (unused where `l < m + 2`).
    a: Vec<f64>,
    /// `a_lm b_lm`, likewise.
    ab: Vec<f64>,
}

/// `Q_0^0 = 1 / sqrt(4 pi)`.
const Q00: f64 = 0.282_094_791_773_878_14;

impl ShPolar {
    /// The constants for `l < bands`.
    pub fn new(bands: usize) -> ShPolar {
        let mut a = vec![0.0; sh_polar_count(bands)];
        let mut ab = vec![0.0; sh_polar_count(bands)];
        for l in 2..bands {
            for m in 0..l - 1 {
                let (lf, mf) = (l as f64, m as f64);
                let alm = ((4.0 * lf * lf - 1.0) / (lf * lf - mf * mf)).sqrt();
                let l1 = lf - 1.0;
                let blm = ((l1 * l1 - mf * mf) / (4.0 * l1 * l1 - 1.0)).sqrt();
                a[sh_polar_index(l, m)] = alm;
                ab[sh_polar_index(l, m)] = alm * blm;
            }
        }
        let diagonal = (0..bands)
            .map(|m| {
                if m == 0 {
                    0.0
                } else {
                    ((2 * m + 1) as f64 / (2 * m) as f64).sqrt()
                }
            })
            .collect();
        ShPolar {
            bands,
            diagonal,
            a,
            ab,
        }
    }

    /// Number of bands.
    pub fn bands(&self) -> usize {
        self.bands
    }

    /// `sqrt((2m + 1) / (2m))`, the step `Q_m^m / (sin theta Q_{m-1}^{m-1})`
    /// (`m >= 1`).
    pub fn diagonal_step(&self, m: usize) -> f64 {
        self.diagonal[m]
    }

    /// `(a_lm, a_lm b_lm)`: `Q_l^m = a_lm cos theta Q_{l-1}^m - a_lm b_lm
    /// Q_{l-2}^m` (`l >= m + 2`).
    pub fn step(&self, l: usize, m: usize) -> (f64, f64) {
        let i = sh_polar_index(l, m);
        (self.a[i], self.ab[i])
    }

    /// The polar factors `N_l^m P_l^m(cos theta)` for `0 <= m <= l <
    /// bands`, into `out` at [`sh_polar_index`] (`out` holds at least
    /// [`sh_polar_count`] values); `sin theta >= 0`.
    pub fn eval(&self, cos_t: f64, sin_t: f64, out: &mut [f64]) {
        let bands = self.bands;
        let mut diagonal = Q00;
        for m in 0..bands {
            if m > 0 {
                diagonal *= self.diagonal[m] * sin_t;
            }
            let first = if m == 0 { diagonal } else { SQRT_2 * diagonal };
            let mut i = sh_polar_index(m, m);
            out[i] = first;
            if m + 1 < bands {
                let second = ((2 * m + 3) as f64).sqrt() * cos_t * first;
                out[sh_polar_index(m + 1, m)] = second;
                let (mut p2, mut p1) = (first, second);
                for l in m + 2..bands {
                    i = sh_polar_index(l, m);
                    let p = self.a[i] * cos_t * p1 - self.ab[i] * p2;
                    out[i] = p;
                    (p2, p1) = (p1, p);
                }
            }
        }
    }
}

/// `cos(m phi)` and `sin(m phi)` for `m < cos_out.len()` from `cos phi`,
/// `sin phi`, by complex multiplication (`e^(i m phi) = e^(i (m-1) phi)
/// e^(i phi)`; the rounding grows about linearly with `m`).
pub fn sh_azimuth(cos_phi: f64, sin_phi: f64, cos_out: &mut [f64], sin_out: &mut [f64]) {
    let (mut c, mut s) = (1.0, 0.0);
    for (co, so) in cos_out.iter_mut().zip(sin_out.iter_mut()) {
        *co = c;
        *so = s;
        (c, s) = (c * cos_phi - s * sin_phi, s * cos_phi + c * sin_phi);
    }
}

/// `(cos theta, sin theta, cos phi, sin phi)` of a direction (need not be
/// normalised, must not be zero); on the poles `phi = 0`.
pub fn sh_angles(d: DVec3) -> (f64, f64, f64, f64) {
    let d = d.normalize();
    let sin_t = d.x.hypot(d.z);
    if sin_t > 0.0 {
        (d.y, sin_t, d.x / sin_t, d.z / sin_t)
    } else {
        (d.y, 0.0, 1.0, 0.0)
    }
}

/// Every basis function of `bands` bands at direction `d` (need not be
/// normalised, must not be zero), by index. Allocates: for tests and
/// one-off values; the prefilter's loops use [`ShPolar`] directly.
pub fn sh_eval(bands: usize, d: DVec3) -> Vec<f64> {
    let (cos_t, sin_t, cos_p, sin_p) = sh_angles(d);
    let mut polar = vec![0.0; sh_polar_count(bands)];
    ShPolar::new(bands).eval(cos_t, sin_t, &mut polar);
    let (mut cos_m, mut sin_m) = (vec![0.0; bands], vec![0.0; bands]);
    sh_azimuth(cos_p, sin_p, &mut cos_m, &mut sin_m);
    let mut out = vec![0.0; sh_count(bands)];
    for l in 0..bands {
        out[sh_index(l, 0)] = polar[sh_polar_index(l, 0)];
        for m in 1..=l {
            let q = polar[sh_polar_index(l, m)];
            out[sh_index(l, m as isize)] = q * cos_m[m];
            out[sh_index(l, -(m as isize))] = q * sin_m[m];
        }
    }
    out
}

/// `Y_0^0 = 1 / sqrt(4 pi)`: a constant `c` projects to `c sqrt(4 pi)`.
pub const SH_Y00: f64 = Q00;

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
/// ([`gauss_legendre_error_bound`]). (In `y = cos theta` the even-`m`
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
    /// [`sh_polar_index`]; `scratch` holds [`sh_polar_count`] values.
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sphere::{equirect_row_solid_angle, equirect_texel_dir};
    use std::f64::consts::PI;

    /// A few directions off the axes and off the symmetry planes.
    fn directions() -> Vec<DVec3> {
        [
            (0.3, 0.5, 0.8),
            (-0.7, 0.2, 0.1),
            (0.1, -0.9, -0.4),
            (-0.2, -0.3, 0.9),
            (0.6, 0.0, -0.8),
            (0.0, 1.0, 0.0),
        ]
        .iter()
        .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
        .collect()
    }

    #[test]
    fn low_orders_are_the_explicit_polynomials() {
        // The table of the module doc, derived by hand from the definition
        // without the Condon-Shortley phase (P_1^1 = sin theta,
        // P_2^1 = 3 cos theta sin theta, P_2^2 = 3 sin^2 theta):
        // sqrt(2) K_1^1 sin theta cos phi = sqrt(3 / (4 pi)) x, and so on.
        for d in directions() {
            let (x, y, z) = (d.x, d.y, d.z);
            let k1 = (3.0 / (4.0 * PI)).sqrt();
            let k2 = 0.5 * (15.0 / PI).sqrt();
            let want = [
                0.5 / PI.sqrt(),
                k1 * z,
                k1 * y,
                k1 * x,
                k2 * x * z,
                k2 * y * z,
                0.25 * (5.0 / PI).sqrt() * (3.0 * y * y - 1.0),
                k2 * x * y,
                0.5 * k2 * (x * x - z * z),
            ];
            let got = sh_eval(3, d);
            for (i, (g, w)) in got.iter().zip(want).enumerate() {
                assert!((g - w).abs() < 1e-14, "{d} i = {i}: {g} vs {w}");
            }
        }
        // The sign convention in one line: Y_1^1 is positive along +X.
        assert!(sh_eval(2, DVec3::X)[sh_index(1, 1)] > 0.0);
        assert!(sh_eval(2, DVec3::Z)[sh_index(1, -1)] > 0.0);
    }

    #[test]
    fn indices_follow_l_times_l_plus_one_plus_m() {
        assert_eq!(sh_index(0, 0), 0);
        assert_eq!(sh_index(1, -1), 1);
        assert_eq!(sh_index(1, 1), 3);
        assert_eq!(sh_index(34, 34), 1224);
        assert_eq!(sh_count(35), 1225);
        assert_eq!(sh_polar_index(34, 34) + 1, sh_polar_count(35));
    }

    /// Legendre polynomial `P_l(x)` by Bonnet's recurrence
    /// `(n + 1) P_{n+1} = (2n + 1) x P_n - n P_{n-1}`, independent of the
    /// normalised recurrences.
    fn bonnet(l: usize, x: f64) -> f64 {
        let (mut p0, mut p1) = (1.0, x);
        if l == 0 {
            return p0;
        }
        for n in 1..l {
            let n = n as f64;
            (p0, p1) = (p1, ((2.0 * n + 1.0) * x * p1 - n * p0) / (n + 1.0));
        }
        p1
    }

    /// `Y_l^l` in closed form: `sqrt(2) K_l^l (2l - 1)!! sin^l theta
    /// cos(l phi)`, with `K_l^l (2l - 1)!! = sqrt((2l + 1) / (4 pi)
    /// (2l - 1)!! / (2l)!!)`, the double-factorial ratio as a product of
    /// `(2k - 1) / (2k)` to keep it finite.
    fn sectoral(l: usize, d: DVec3) -> f64 {
        let ratio: f64 = (1..=l)
            .map(|k| (2 * k - 1) as f64 / (2 * k) as f64)
            .product();
        let norm = ((2 * l + 1) as f64 / (4.0 * PI) * ratio).sqrt();
        let (sin_t, phi) = (d.x.hypot(d.z), d.z.atan2(d.x));
        let scale = if l == 0 { 1.0 } else { SQRT_2 };
        scale * norm * sin_t.powi(l as i32) * (l as f64 * phi).cos()
    }

    #[test]
    fn forty_bands_match_independent_formulas() {
        // Stability check at B = 41: zonal functions against Bonnet's
        // Legendre polynomials, sectoral ones against their closed form.
        let bands = 41;
        for d in directions() {
            let y = sh_eval(bands, d);
            for l in [0, 1, 5, 20, 33, 39, 40] {
                let zonal = ((2 * l + 1) as f64 / (4.0 * PI)).sqrt() * bonnet(l, d.y);
                let got = y[sh_index(l, 0)];
                assert!((got - zonal).abs() < 1e-12, "{d} l = {l}: {got} vs {zonal}");
                let want = sectoral(l, d);
                let got = y[sh_index(l, l as isize)];
                assert!((got - want).abs() < 1e-12, "{d} Y_{l}^{l}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn addition_theorem_holds_up_to_high_degree() {
        // Unnormalised P_m^m = (2m - 1)!! sin^m exceeds f64 near m = 150;
        // the normalised recurrences stay finite, and the addition theorem
        // sum_m Y_l^m(d)^2 = (2l + 1) / (4 pi) holds for every band.
        for d in directions() {
            let bands = 200;
            let y = sh_eval(bands, d);
            for l in 0..bands {
                let sum: f64 = (-(l as isize)..=l as isize)
                    .map(|m| y[sh_index(l, m)].powi(2))
                    .sum();
                let want = (2 * l + 1) as f64 / (4.0 * PI);
                assert!(
                    (sum / want - 1.0).abs() < 1e-11,
                    "{d} l = {l}: {sum} vs {want}"
                );
            }
        }
    }

    #[test]
    fn basis_is_orthonormal_on_a_fine_grid() {
        // sum_t Y_i Y_j dw over a 1024 x 512 map, B = 8. Columns sample
        // cos / sin (m phi) exactly orthogonally for m + m' < W, so the
        // only error is the rows' midpoint-in-theta rule with exact band
        // areas: O(dtheta^2) = O(4e-5) times derivatives of degree < 16.
        let (w, h, bands) = (1024, 512, 8);
        let n = sh_count(bands);
        let mut gram = vec![0.0; n * n];
        for j in 0..h {
            let dw = equirect_row_solid_angle(j, w, h);
            for i in 0..w {
                let y = sh_eval(bands, equirect_texel_dir(i, j, w, h));
                for a in 0..n {
                    for b in 0..n {
                        gram[a * n + b] += y[a] * y[b] * dw;
                    }
                }
            }
        }
        let mut worst: f64 = 0.0;
        for a in 0..n {
            for b in 0..n {
                let want = if a == b { 1.0 } else { 0.0 };
                worst = worst.max((gram[a * n + b] - want).abs());
            }
        }
        assert!(worst < 2e-4, "worst |G - I| = {worst}");
    }

    #[test]
    fn azimuth_by_complex_multiplication() {
        let phi = 2.3f64;
        let (mut c, mut s) = ([0.0; 40], [0.0; 40]);
        sh_azimuth(phi.cos(), phi.sin(), &mut c, &mut s);
        for m in 0..40 {
            let a = m as f64 * phi;
            assert!((c[m] - a.cos()).abs() < 1e-13 && (s[m] - a.sin()).abs() < 1e-13);
        }
    }

    #[test]
    fn column_factor_is_the_azimuthal_integral() {
        // int_{phi0}^{phi1} cos(m phi) dphi = (sin(m phi1) - sin(m phi0))
        // / m, directly, against dphi sinc(m dphi / 2) cos(m phi_c); the
        // same for sin; and dphi for m = 0.
        let (w, bands) = (6usize, 40usize);
        let dphi = 2.0 * PI / w as f64;
        for i in 0..w {
            let (phi0, phi1) = (-PI + i as f64 * dphi, -PI + (i + 1) as f64 * dphi);
            let centre = 0.5 * (phi0 + phi1);
            for m in 0..bands {
                let f = sh_column_factor(m, dphi) * dphi;
                let mf = m as f64;
                let (want_c, want_s) = if m == 0 {
                    (dphi, 0.0)
                } else {
                    (
                        ((mf * phi1).sin() - (mf * phi0).sin()) / mf,
                        ((mf * phi0).cos() - (mf * phi1).cos()) / mf,
                    )
                };
                assert!((f * (mf * centre).cos() - want_c).abs() < 1e-14, "m = {m}");
                assert!((f * (mf * centre).sin() - want_s).abs() < 1e-14, "m = {m}");
            }
        }
        // Multiples of W vanish: sin(k pi) = 0.
        assert!(sh_column_factor(w, dphi).abs() < 1e-15);
        assert_eq!(sh_column_factor(0, dphi), 1.0);
        assert!((sh_column_factor(1, 1e-6) - 1.0).abs() < 1e-13);
    }

    #[test]
    fn polar_integrals_match_closed_forms() {
        // With u = sin theta, c = cos theta, on paper:
        //   Q_0^0 = 1/sqrt(4 pi):              int u = -c
        //   Q_1^0 = sqrt(3/(4 pi)) c:          int c u = u^2 / 2
        //   Q_1^1 = sqrt(3/(4 pi)) u:          int u^2 = theta/2 - sin(2 theta)/4
        //   Q_2^1 = sqrt(15/(4 pi)) c u:       int c u^2 = u^3 / 3
        //   Q_2^0 = sqrt(5/(16 pi)) (3c^2 - 1): int (3c^2 - 1) u = c - c^3
        //   Q_2^2 = sqrt(15/(16 pi)) u^2:      int u^3 = c^3 / 3 - c
        // (Q_l^m = sqrt(2) K_l^m P_l^m for m > 0, the table of the module
        // doc.) On a polar cap, a middle band and the south cap of a
        // 2-row map (wide bands: the rule needs many nodes there).
        let k1 = (3.0 / (4.0 * PI)).sqrt();
        let k21 = (15.0 / (4.0 * PI)).sqrt();
        let k20 = (5.0 / (16.0 * PI)).sqrt();
        let k22 = (15.0 / (16.0 * PI)).sqrt();
        let anti = |t: f64| -> [f64; 6] {
            let (u, c) = t.sin_cos();
            [
                -c * Q00,
                k1 * u * u / 2.0,
                k1 * (t / 2.0 - (2.0 * t).sin() / 4.0),
                k21 * u * u * u / 3.0,
                k20 * (c - c * c * c),
                k22 * (c * c * c / 3.0 - c),
            ]
        };
        let index = [
            sh_polar_index(0, 0),
            sh_polar_index(1, 0),
            sh_polar_index(1, 1),
            sh_polar_index(2, 1),
            sh_polar_index(2, 0),
            sh_polar_index(2, 2),
        ];
        for bands in [3, 35, 100] {
            for (t0, t1) in [(0.0, PI / 2.0), (0.3, 0.45), (PI / 2.0, PI)] {
                let integral = ShPolarIntegral::new(ShPolar::new(bands), PI / 2.0);
                let mut scratch = vec![0.0; sh_polar_count(bands)];
                let mut out = vec![0.0; sh_polar_count(bands)];
                integral.integrate(t0, t1, &mut scratch, &mut out);
                let (a, b) = (anti(t0), anti(t1));
                for k in 0..6 {
                    let want = b[k] - a[k];
                    let got = out[index[k]];
                    assert!(
                        (got - want).abs() < 1e-14,
                        "B = {bands} [{t0}, {t1}] {k}: {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn polar_integrals_match_a_fine_simpson_rule_at_high_degree() {
        // Every (l, m) of 60 bands over a polar cap of a 3-row map and a
        // band near the equator, against composite Simpson with 20000
        // panels on sh_eval's values (error ~ (K h / 20000)^4 / 180).
        let bands = 60;
        for (t0, t1) in [(0.0, PI / 3.0), (1.4, 1.4 + PI / 3.0)] {
            let integral = ShPolarIntegral::new(ShPolar::new(bands), PI / 3.0);
            assert!(integral.nodes() > 20, "{}", integral.nodes());
            let mut scratch = vec![0.0; sh_polar_count(bands)];
            let mut out = vec![0.0; sh_polar_count(bands)];
            integral.integrate(t0, t1, &mut scratch, &mut out);
            let panels = 20_000;
            let step = (t1 - t0) / panels as f64;
            let mut want = vec![0.0; sh_count(bands)];
            for k in 0..=panels {
                let t: f64 = t0 + k as f64 * step;
                let y = sh_eval(bands, DVec3::new(t.sin(), t.cos(), 0.0));
                let w = step / 3.0
                    * if k == 0 || k == panels {
                        1.0
                    } else if k % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                for (a, v) in want.iter_mut().zip(&y) {
                    *a += w * v * t.sin();
                }
            }
            for l in 0..bands {
                for m in 0..=l {
                    // At phi = 0, Y_l^m = Q_l^m (cos 0 = 1).
                    let want = want[sh_index(l, m as isize)];
                    let got = out[sh_polar_index(l, m)];
                    assert!((got - want).abs() < 1e-12, "({l}, {m}): {got} vs {want}");
                }
            }
        }
    }
}
