//! The SH method's settings: the band count, the windows against ringing
//! and when one applies, and the truncation model (the relative L2 error
//! of a lobe's series cut at `B` bands) that decides it and that auto
//! plans with.
//!
//! Rules:
//!
//! - A window only blurs, so it is applied only to the lobes the bands
//!   cannot hold ([`ShOptions::window_applies`]: truncation above
//!   [`WINDOW_MIN_TRUNCATION`]); a windowed band `l` is scaled by
//!   `rho_l w_l`, an unwindowed one by `rho_l`.
//! - Windows print in the form they parse from (`sloan:GAMMA` always with
//!   its value), so the manifest's `window` reads back.

use crate::prefilter::Lobe;
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// The default number of bands: `l < 35`, 1225 coefficients, enough for
/// Phong lobes up to `s ~ 100` (THEORY section 4).
pub const DEFAULT_SH_BANDS: usize = 35;

/// Sloan's `gamma` when the CLI says `sloan` without a value. It halves
/// the last band of the default 35 (`w_34 = 0.41`, `w_20 = 0.85`,
/// `w_10 = 0.99`; `1 / (34 * 35)^2 = 7.1e-7` would make `w_34` exactly
/// 1/2). For a point light at `s = 320` that halves the negative ringing
/// (lowest value -2.4 % -> -1.2 % of the peak) and raises the relative L2
/// error against the exact lobe from 14.8 % to 22.5 %; larger values
/// blur more without ringing less (at 1e-5: -1.6 %, 50 %), because the
/// window's own `l^-4` tail rings. Hann (-0.18 %, 51 %) and Lanczos
/// (-0.14 %, 41 %) suppress ringing far better; Sloan's window is the
/// gentle option.
pub const DEFAULT_SLOAN_GAMMA: f64 = 1e-6;

/// A requested window is applied to a lobe only when [`sh_truncation_error`]
/// of the lobe at the run's bands exceeds this (1 %).
pub const WINDOW_MIN_TRUNCATION: f64 = 0.01;

/// A window against ringing: band `l` of `B` is multiplied by `w_l`, for
/// the lobes that exceed the band limit ([`ShOptions::window_applies`]).
///
/// A window never lowers the L2 error (the plain truncated series is the
/// best `B`-band approximation); it trades blur for less negative
/// ringing. For a point light at `s = 320` and 35 bands (lowest value /
/// peak, relative L2 error against the exact lobe): none -2.4 %, 14.8 %;
/// Hann -0.18 %, 51 %; Lanczos -0.14 %, 41 %; Sloan 1e-6 -1.2 %, 22 %.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum ShWindow {
    /// `w_l = 1`.
    #[default]
    None,
    /// `w_l = (1 + cos(pi l / B)) / 2`.
    Hann,
    /// `w_l = sinc(pi l / B) = sin(pi l / B) / (pi l / B)`.
    Lanczos,
    /// Sloan's `w_l = 1 / (1 + gamma (l (l + 1))^2)` (THEORY section 4):
    /// the `g` that minimises `|f - g|^2 + gamma |Laplacian g|^2`, since
    /// the Laplacian scales band `l` by `-l (l + 1)`. `gamma` does not
    /// depend on `B`; the CLI's `sloan` is [`DEFAULT_SLOAN_GAMMA`].
    Sloan {
        /// The roughness penalty, `>= 0`.
        gamma: f64,
    },
}

impl ShWindow {
    /// `w_l` for band `l` of `bands`.
    pub fn factor(&self, l: usize, bands: usize) -> f64 {
        let x = PI * l as f64 / bands as f64;
        match *self {
            ShWindow::None => 1.0,
            ShWindow::Hann => 0.5 * (1.0 + x.cos()),
            ShWindow::Lanczos => {
                if l == 0 {
                    1.0
                } else {
                    x.sin() / x
                }
            }
            ShWindow::Sloan { gamma } => {
                let ll = (l * (l + 1)) as f64;
                1.0 / (1.0 + gamma * ll * ll)
            }
        }
    }
}

/// Why a window's name did not parse.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ParseShWindowError {
    /// Not one of the names.
    #[error("unknown SH window \"{0}\": expected none, hann, lanczos, sloan or sloan:GAMMA")]
    Unknown(String),
    /// `sloan:GAMMA` with a `GAMMA` that is not a finite number `>= 0`.
    #[error("SH window \"{0}\": GAMMA must be a finite number >= 0 (e.g. sloan:1e-6)")]
    BadGamma(String),
}

impl FromStr for ShWindow {
    type Err = ParseShWindowError;

    /// `none`, `hann`, `lanczos`, `sloan` (gamma [`DEFAULT_SLOAN_GAMMA`]) or
    /// `sloan:GAMMA`.
    fn from_str(s: &str) -> Result<ShWindow, ParseShWindowError> {
        match s {
            "none" => Ok(ShWindow::None),
            "hann" => Ok(ShWindow::Hann),
            "lanczos" => Ok(ShWindow::Lanczos),
            "sloan" => Ok(ShWindow::Sloan {
                gamma: DEFAULT_SLOAN_GAMMA,
            }),
            _ => match s.strip_prefix("sloan:") {
                Some(value) => match value.parse::<f64>() {
                    Ok(gamma) if gamma.is_finite() && gamma >= 0.0 => Ok(ShWindow::Sloan { gamma }),
                    _ => Err(ParseShWindowError::BadGamma(s.to_string())),
                },
                None => Err(ParseShWindowError::Unknown(s.to_string())),
            },
        }
    }
}

impl fmt::Display for ShWindow {
    /// The form [`FromStr`] reads back (`sloan:GAMMA` always with its value).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ShWindow::None => f.write_str("none"),
            ShWindow::Hann => f.write_str("hann"),
            ShWindow::Lanczos => f.write_str("lanczos"),
            ShWindow::Sloan { gamma } => write!(f, "sloan:{gamma:e}"),
        }
    }
}

/// Settings of the SH method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShOptions {
    /// Number of bands `B` (degrees `l < B`, `B^2` coefficients).
    pub bands: usize,
    /// Window against ringing, for the lobes that need one (see
    /// [`ShOptions::window_applies`]).
    pub window: ShWindow,
}

impl Default for ShOptions {
    fn default() -> ShOptions {
        ShOptions {
            bands: DEFAULT_SH_BANDS,
            window: ShWindow::None,
        }
    }
}

impl ShOptions {
    /// Whether the window is applied to `lobe`: a window is asked for and
    /// the lobe's truncation error exceeds [`WINDOW_MIN_TRUNCATION`].
    pub fn window_applies(&self, lobe: Lobe) -> bool {
        self.window != ShWindow::None
            && sh_truncation_error(lobe, self.bands) > WINDOW_MIN_TRUNCATION
    }

    /// The factors `rho_l w_l` the run multiplies band `l` by.
    pub(super) fn band_factors(&self, lobe: Lobe) -> Vec<f64> {
        let windowed = self.window_applies(lobe);
        lobe.zonal_coefficients(self.bands)
            .into_iter()
            .enumerate()
            .map(|(l, rho)| {
                if windowed {
                    rho * self.window.factor(l, self.bands)
                } else {
                    rho
                }
            })
            .collect()
    }
}

/// The relative L2 error of the lobe's series truncated to `bands` bands,
/// i.e. of a point light's filtered image:
/// `sqrt(sum_{l >= B} (2l + 1) rho_l^2 / sum_l (2l + 1) rho_l^2)`, the total
/// being the lobe's exact `4 pi integral k^2 dw = 2 (s + 1)^2 / (2 s + 1)`
/// (`s = 1` for irradiance). THEORY section 4 at 35 bands: irradiance
/// 0.27 %, `s = 100` 0.20 %, `s = 200` 4.7 %.
pub fn sh_truncation_error(lobe: Lobe, bands: usize) -> f64 {
    sh_truncation_errors(lobe, bands)[bands]
}

/// [`sh_truncation_error`] of `lobe` for every band count `0..=bands`
/// (entry `b` for `b` bands), from one kernel: the kept energy of `b`
/// bands is the running sum of the first `b` terms, so each entry is the
/// one [`sh_truncation_error`] gives for its count. Non-increasing in `b`.
pub fn sh_truncation_errors(lobe: Lobe, bands: usize) -> Vec<f64> {
    let s = lobe.exponent();
    let total = lobe
        .ggx_legendre_energy()
        .unwrap_or(2.0 * (s + 1.0) * (s + 1.0) / (2.0 * s + 1.0));
    if total.is_infinite() {
        // A delta (GGX at roughness 0): no band limit holds it.
        return vec![1.0; bands + 1];
    }
    let error = |kept: f64| ((total - kept).max(0.0) / total).sqrt();
    let mut kept = 0.0;
    let mut errors = Vec::with_capacity(bands + 1);
    errors.push(error(kept));
    for (l, rho) in lobe.zonal_coefficients(bands).iter().enumerate() {
        kept += (2 * l + 1) as f64 * rho * rho;
        errors.push(error(kept));
    }
    errors
}
