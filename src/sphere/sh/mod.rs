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
//! piecewise-constant map) are in `integral.rs`: [`sh_column_factor`],
//! [`ShPolarIntegral`].

mod integral;

pub use crate::numeric::quadrature::{gauss_legendre_error_bound, GaussLegendre};
use glam::DVec3;
pub use integral::{sh_column_factor, ShPolarIntegral, SH_POLAR_TOLERANCE};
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

#[cfg(test)]
mod tests;
