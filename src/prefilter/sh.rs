//! The spherical-harmonics method (THEORY section 4): project the input on
//! `B` bands, scale band `l` by the lobe's zonal kernel `rho_l` (and a
//! window `w_l`), and evaluate the series on the output grid:
//!
//! ```text
//!   L_lm = sum_t L_t int_t Y_lm dw              (f64, each texel's exact integral)
//!   f(r) = sum_lm rho_l w_l L_lm Y_lm(r)
//! ```
//!
//! The basis and its sign convention (real, `i = l (l + 1) + m`, **no
//! Condon-Shortley phase**) are those of [`crate::sphere::sh`].
//!
//! **The projection is exact for the map as stored**: an input is a
//! piecewise-constant function on the sphere (one value per texel), and
//! its coefficients are integrals of the basis over each texel, not the
//! basis at the texel's centre times its solid angle (the midpoint rule,
//! whose `O(h^2)` error put two faint point lights on the poles of every
//! equirect input: a constant map came back 0.7 % high at `s = 80` and
//! 2.7 % at `s = 320` near the poles from 128 x 64). So a constant map `c`
//! projects to `L_00 = c sqrt(4 pi)` and to 0 elsewhere, to the tolerance
//! of the quadratures below, from any input size:
//!
//! - Equirect texels: `int_t Y_lm dw = P_l^m A_m`, the polar integral
//!   `P_l^m = int_row Q_l^m(cos theta) sin theta dtheta` per row and the
//!   azimuthal `A_m = dphi sinc(m dphi / 2)` times `cos / sin (m phi)` at
//!   the column's centre, in closed form. `P_l^m` is a Gauss-Legendre sum
//!   in `theta`, where every integrand is a trigonometric polynomial of
//!   degree `l + 1` (odd `m` included, whose `sqrt(1 - y^2)` would stall a
//!   rule in `y = cos theta` at the poles), with nodes chosen so that the
//!   rule's error bound is under 1e-15 of the row's share
//!   ([`crate::sphere::sh::ShPolarIntegral`]): 5 nodes per row from 1024 x
//!   512 at 35 bands, 32 from 4 x 2, 68 at 100 bands. Measured: every
//!   other coefficient of a constant map under 2e-14 (4 x 2 to 1000 x 500,
//!   35 and 100 bands).
//! - Cube texels: a product Gauss-Legendre rule in face coordinates with
//!   the area element `ds dt / (1 + s^2 + t^2)^(3/2)`, its weights scaled
//!   to sum to the texel's exact solid angle, with `n` nodes per axis from
//!   the same bound across the texel's width ([`CUBE_TEXEL_TOLERANCE`],
//!   tightened to [`CUBE_TEXEL_TOLERANCE_CHEAP`] on small maps): at 35
//!   bands 2 nodes per axis from a 128 or 256 cube, 3 from 64, 7 from 16,
//!   33 from a cube of side 1, and never fewer than [`CUBE_MIN_NODES`]
//!   (2; the centre rule's bias does not cancel). Measured, the largest other coefficient of
//!   a constant map: 6e-8 (side 1), 1e-10 (3), 2e-12 (16), 9e-10 (64),
//!   4e-8 (128) at 35 bands; at 100 bands 3e-11, 2e-12, 1e-6 (16, the
//!   loosest), 3e-10 (64).
//! - The filtered white furnace is then `c` to `f32` rounding (under
//!   1e-7, asserted 1e-5) at every size tested, for every lobe.
//! - **Fewer bands are a prefix.** Every coefficient is its own integral
//!   over the map, and `i = l (l + 1) + m` orders them by band, so the
//!   first `b^2` coefficients of a projection on `B > b` bands are the
//!   projection on `b` bands ([`ShCoefficients::prefix`]): bit for bit
//!   when both use the same quadrature nodes (the recurrences and sums of
//!   each coefficient do not depend on `B`), to the rules' tolerances
//!   otherwise (the equirect polar rule and the cube's nodes per axis are
//!   chosen for the top band, so `B` may get more nodes than `b`). Auto
//!   projects once and reconstructs each output on its own band count.
//! - The accurate method (CONVENTIONS section 4) evaluates the lobe at
//!   texel centres: it is the midpoint rule of the same texel integrals,
//!   normalised by the discrete weight sum (this method uses the analytic
//!   `rho_0 = 1` for every lobe). Against the exact projection it differs by the midpoint
//!   rule's `O(h^2)` term, `(h_theta^2 d^2/dtheta^2 + h_phi^2
//!   d^2/dphi^2) k / 24` per texel, largest where a bright texel meets a
//!   narrow lobe (the tests of `tests/sh_method` measure it on real
//!   probes).
//!
//! - Kernels: the clamped cosine over `pi` for [`Lobe::Irradiance`]
//!   (closed form), the exact normalised Phong recurrence
//!   `rho_{l+2} = rho_l (s - l) / (s + l + 3)` for [`Lobe::Phong`]; at
//!   `s = 1` the two agree.
//! - Windows ([`ShWindow`]) only blur, so they are applied only to lobes
//!   that the bands cannot hold: those whose series, truncated to `B`
//!   bands, misses more than [`WINDOW_MIN_TRUNCATION`] of the lobe (the
//!   relative L2 error for a point light, [`sh_truncation_error`]; at 35
//!   bands that is `s` above 134). [`ShOptions::window_applies`] says
//!   whether it did.
//! - Work: on an equirect grid the polar factors are shared by a row and
//!   `cos / sin (m phi)` by a column, so projection and reconstruction
//!   separate into per-row Fourier sums (`W B` per row) and per-row
//!   Legendre sums (`B^2 / 2` per row and node); a cube grid evaluates the
//!   basis per output texel or input quadrature node (`n^2` per texel), a
//!   few at a time in vectorised lanes.
//! - Determinism: the projection sums fixed blocks of input rows in
//!   parallel and adds the blocks in order; the reconstruction computes
//!   every output texel on its own. The bits do not depend on the thread
//!   count.
//! - [`Stats`](super::Stats) stay zero: the method evaluates no lobe.

use super::{Lobe, Progress};
use crate::envmap::{EnvMap, Grid, Rgb};
use crate::sphere::sh::{
    gauss_legendre_error_bound, sh_angles, sh_azimuth, sh_column_factor, sh_count, sh_index,
    sh_polar_count, sh_polar_index, GaussLegendre, ShPolar, ShPolarIntegral, SH_Y00,
};
use crate::sphere::{cube_texel_solid_angle, equirect_texel_dir, face_texel_dir, Face};
use glam::DVec3;
use rayon::prelude::*;
use serde_json::{json, Value};
use std::f64::consts::{PI, SQRT_2};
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
    /// The settings for the manifest:
    /// `{"bands": 35, "window": "hann", "window_min_truncation": 0.01}`.
    pub fn describe(&self) -> Value {
        json!({
            "bands": self.bands,
            "window": self.window.to_string(),
            "window_min_truncation": WINDOW_MIN_TRUNCATION,
        })
    }

    /// Whether the window is applied to `lobe`: a window is asked for and
    /// the lobe's truncation error exceeds [`WINDOW_MIN_TRUNCATION`].
    pub fn window_applies(&self, lobe: Lobe) -> bool {
        self.window != ShWindow::None
            && sh_truncation_error(lobe, self.bands) > WINDOW_MIN_TRUNCATION
    }

    /// The factors `rho_l w_l` the run multiplies band `l` by.
    fn band_factors(&self, lobe: Lobe) -> Vec<f64> {
        let windowed = self.window_applies(lobe);
        lobe_kernel(lobe, self.bands)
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

/// The zonal kernel `rho_l`, `l < bands`, of the lobe normalised to
/// `rho_0 = 1`: filtering multiplies `L_lm` by `rho_l` (the Funk-Hecke
/// theorem, `rho_l = 2 pi integral k(t) P_l(t) dt`).
fn lobe_kernel(lobe: Lobe, bands: usize) -> Vec<f64> {
    match lobe {
        Lobe::Irradiance => clamped_cosine_kernel(bands),
        Lobe::Phong { shininess } => phong_kernel(shininess, bands),
        // By converged quadrature, with the lobe (`lobe.rs`, `ggx.rs`).
        Lobe::Ggx { .. } => lobe
            .ggx_zonal_coefficients(bands)
            .expect("a GGX lobe has zonal coefficients"),
    }
}

/// The clamped cosine over `pi` (Ramamoorthi and Hanrahan 2001, eq. 8 over
/// `pi`): `rho_0 = 1`, `rho_1 = 2/3`, odd `l > 1`: 0, even `l`:
/// `2 (-1)^(l/2 - 1) / ((l + 2)(l - 1)) l! / (2^l ((l/2)!)^2)`, with the
/// central binomial ratio `c_l = l! / (2^l ((l/2)!)^2)` by
/// `c_{l+2} = c_l (l + 1) / (l + 2)` so that nothing overflows.
fn clamped_cosine_kernel(bands: usize) -> Vec<f64> {
    let mut central = 1.0;
    (0..bands)
        .map(|l| match l {
            0 => 1.0,
            1 => 2.0 / 3.0,
            _ if l % 2 == 1 => 0.0,
            _ => {
                central *= (l - 1) as f64 / l as f64;
                let sign = if (l / 2) % 2 == 1 { 1.0 } else { -1.0 };
                2.0 * sign / ((l + 2) as f64 * (l - 1) as f64) * central
            }
        })
        .collect()
}

/// The normalised Phong lobe `((s + 1) / (2 pi)) max(0, c)^s`:
/// `rho_0 = 1`, `rho_1 = (s + 1) / (s + 2)`,
/// `rho_{l+2} = rho_l (s - l) / (s + l + 3)` (exact for any real `s > 0`).
fn phong_kernel(s: f64, bands: usize) -> Vec<f64> {
    let mut rho = Vec::with_capacity(bands);
    for l in 0..bands {
        let value = match l {
            0 => 1.0,
            1 => (s + 1.0) / (s + 2.0),
            _ => {
                let k = (l - 2) as f64;
                rho[l - 2] * (s - k) / (s + k + 3.0)
            }
        };
        rho.push(value);
    }
    rho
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
    for (l, rho) in lobe_kernel(lobe, bands).iter().enumerate() {
        kept += (2 * l + 1) as f64 * rho * rho;
        errors.push(error(kept));
    }
    errors
}

/// A map's SH coefficients, RGB, in `f64`.
#[derive(Clone, Debug, PartialEq)]
pub struct ShCoefficients {
    /// Number of bands `B`.
    pub bands: usize,
    /// `B^2` coefficients by index `i = l (l + 1) + m`.
    pub coefficients: Vec<[f64; 3]>,
}

impl ShCoefficients {
    /// Coefficient `(l, m)`; panics unless `|m| <= l < bands`.
    pub fn get(&self, l: usize, m: isize) -> [f64; 3] {
        self.coefficients[sh_index(l, m)]
    }

    /// The JSON form the CLI writes for `--sh-coefficients`:
    /// `{"bands", "basis", "frame", "coefficients": [[r, g, b], ...]}`.
    pub fn to_json(&self) -> Value {
        json!({
            "bands": self.bands,
            "basis": "real, i = l(l+1)+m, without Condon-Shortley phase",
            "frame": "CONVENTIONS.md world axes",
            "coefficients": self.coefficients,
        })
    }

    /// The first `bands` bands: the coefficients `i < bands^2`, since `i =
    /// l (l + 1) + m` orders them by band. Each coefficient is its own
    /// integral over the map, so these are the projection on `bands`
    /// bands, up to the quadrature's tolerance (bit for bit where that
    /// projection's rule has the same nodes; see the module doc). Panics
    /// if `bands > self.bands`.
    pub fn prefix(&self, bands: usize) -> ShCoefficients {
        assert!(bands <= self.bands, "{bands} of {} bands", self.bands);
        ShCoefficients {
            bands,
            coefficients: self.coefficients[..sh_count(bands)].to_vec(),
        }
    }

    /// Every coefficient of band `l` times `factors[l]`.
    fn scaled(&self, factors: &[f64]) -> ShCoefficients {
        let mut coefficients = self.coefficients.clone();
        for (l, &f) in factors.iter().enumerate() {
            for c in &mut coefficients[l * l..(l + 1) * (l + 1)] {
                *c = c.map(|v| v * f);
            }
        }
        ShCoefficients {
            bands: self.bands,
            coefficients,
        }
    }
}

/// Input rows per parallel projection task: fixed, so that the order of the
/// additions (and the bits) does not depend on the thread count.
const ROWS_PER_TASK: usize = 8;

/// `L_lm = sum_t L_t int_t Y_lm dw` of `map` on `bands` bands, in `f64`:
/// each texel's exact integral of the basis (see the module doc).
pub fn sh_project(map: &EnvMap, bands: usize) -> ShCoefficients {
    sh_project_with(map, bands, cube_nodes(map.grid(), bands))
}

/// [`sh_project`] with `cube_nodes` Gauss-Legendre nodes per axis of a
/// cube texel (ignored for equirect maps); `1` is the centre rule.
fn sh_project_with(map: &EnvMap, bands: usize, cube_nodes: usize) -> ShCoefficients {
    let polar = ShPolar::new(bands);
    let rows: Vec<usize> = (0..map.grid().rows()).collect();
    let blocks = rows.par_chunks(ROWS_PER_TASK);
    let partial: Vec<Vec<[f64; 3]>> = match map.grid() {
        Grid::Equirect { width, height } => {
            let columns = ColumnTable::new(width, bands);
            let integral = ShPolarIntegral::new(polar, PI / height as f64);
            blocks
                .map(|rows| {
                    let mut acc = vec![[0.0; 3]; sh_count(bands)];
                    let mut scratch = RowScratch::new(bands);
                    for &j in rows {
                        let texels = &map.texels()[j * width..(j + 1) * width];
                        project_equirect_row(
                            &integral,
                            &columns,
                            texels,
                            j,
                            height,
                            &mut scratch,
                            &mut acc,
                        );
                    }
                    acc
                })
                .collect()
        }
        Grid::Cube { size } => {
            let recurrence = Recurrence::new(&polar);
            let rule = TexelRule::new(size, cube_nodes);
            blocks
                .map(|rows| {
                    let mut lanes = vec![[[0.0; PROJECT_LANES]; 6]; sh_polar_count(bands)];
                    project_cube_rows(&recurrence, &rule, map, rows, &mut lanes);
                    // The lanes in a fixed order: the bits depend on the
                    // block alone.
                    let m_acc: Vec<[f64; 6]> = lanes
                        .iter()
                        .map(|channels| channels.map(|lane| lane.iter().sum::<f64>()))
                        .collect();
                    let mut acc = vec![[0.0; 3]; sh_count(bands)];
                    for ((l, m), v) in recurrence.pairs().zip(&m_acc) {
                        acc[sh_index(l, m as isize)] = [v[0], v[1], v[2]];
                        if m > 0 {
                            acc[sh_index(l, -(m as isize))] = [v[3], v[4], v[5]];
                        }
                    }
                    acc
                })
                .collect()
        }
    };
    // The blocks in order: the same additions whatever the thread count.
    let mut coefficients = vec![[0.0; 3]; sh_count(bands)];
    for block in &partial {
        for (sum, v) in coefficients.iter_mut().zip(block) {
            for (s, v) in sum.iter_mut().zip(v) {
                *s += v;
            }
        }
    }
    ShCoefficients {
        bands,
        coefficients,
    }
}

/// `cos(m phi_i)`, `sin(m phi_i)` for every column `i` of an equirect grid,
/// column-major (`[i * bands + m]`), and the columns' azimuthal integrals
/// `dphi sinc(m dphi / 2)` per `m`.
struct ColumnTable {
    bands: usize,
    cos: Vec<f64>,
    sin: Vec<f64>,
    integral: Vec<f64>,
}

impl ColumnTable {
    fn new(width: usize, bands: usize) -> ColumnTable {
        let (mut cos, mut sin) = (vec![0.0; width * bands], vec![0.0; width * bands]);
        if bands > 0 {
            for ((i, c), s) in cos
                .chunks_exact_mut(bands)
                .enumerate()
                .zip(sin.chunks_exact_mut(bands))
            {
                let (_, _, cos_p, sin_p) = sh_angles(equirect_texel_dir(i, 0, width, 2));
                sh_azimuth(cos_p, sin_p, c, s);
            }
        }
        let dphi = 2.0 * PI / width as f64;
        let integral = (0..bands)
            .map(|m| dphi * sh_column_factor(m, dphi))
            .collect();
        ColumnTable {
            bands,
            cos,
            sin,
            integral,
        }
    }

    fn column(&self, i: usize) -> (&[f64], &[f64]) {
        let range = i * self.bands..(i + 1) * self.bands;
        (&self.cos[range.clone()], &self.sin[range])
    }
}

/// `(cos theta, sin theta)` of equirect row `j` of `height`.
fn row_angles(j: usize, height: usize) -> (f64, f64) {
    let (cos_t, sin_t, _, _) = sh_angles(equirect_texel_dir(0, j, 2 * height, height));
    (cos_t, sin_t)
}

/// Per-row work arrays: the polar factors (and their integrals over the
/// row) and, per channel and `m`, the row's Fourier sums (projection) or
/// Legendre sums (reconstruction).
struct RowScratch {
    polar: Vec<f64>,
    polar_integral: Vec<f64>,
    cos_sums: [Vec<f64>; 3],
    sin_sums: [Vec<f64>; 3],
}

impl RowScratch {
    fn new(bands: usize) -> RowScratch {
        RowScratch {
            polar: vec![0.0; sh_polar_count(bands)],
            polar_integral: vec![0.0; sh_polar_count(bands)],
            cos_sums: [0; 3].map(|_| vec![0.0; bands]),
            sin_sums: [0; 3].map(|_| vec![0.0; bands]),
        }
    }

    fn clear_sums(&mut self) {
        for v in self.cos_sums.iter_mut().chain(self.sin_sums.iter_mut()) {
            v.fill(0.0);
        }
    }
}

/// Adds equirect row `j`'s share to `acc`. With `C_m = sum_i L_i cos(m
/// phi_i)` and `S_m` likewise (at the column centres), `A_m = dphi
/// sinc(m dphi / 2)` the columns' azimuthal integral over their centre
/// value and `P_l^m = int_row Q_l^m sin theta dtheta`, the row adds
/// `P_l^m A_m C_m` to `(l, m)` and `P_l^m A_m S_m` to `(l, -m)`.
fn project_equirect_row(
    integral: &ShPolarIntegral,
    columns: &ColumnTable,
    texels: &[Rgb],
    j: usize,
    height: usize,
    scratch: &mut RowScratch,
    acc: &mut [[f64; 3]],
) {
    let bands = integral.polar().bands();
    scratch.clear_sums();
    for (i, texel) in texels.iter().enumerate() {
        let (cos_m, sin_m) = columns.column(i);
        for ((&v, cos_sums), sin_sums) in texel
            .iter()
            .zip(&mut scratch.cos_sums)
            .zip(&mut scratch.sin_sums)
        {
            let v = v as f64;
            for (sum, &cm) in cos_sums.iter_mut().zip(cos_m) {
                *sum += v * cm;
            }
            for (sum, &sm) in sin_sums.iter_mut().zip(sin_m) {
                *sum += v * sm;
            }
        }
    }
    let h = PI / height as f64;
    integral.integrate(
        j as f64 * h,
        (j + 1) as f64 * h,
        &mut scratch.polar,
        &mut scratch.polar_integral,
    );
    for l in 0..bands {
        for m in 0..=l {
            let q = scratch.polar_integral[sh_polar_index(l, m)] * columns.integral[m];
            for (a, sums) in acc[sh_index(l, m as isize)]
                .iter_mut()
                .zip(&scratch.cos_sums)
            {
                *a += q * sums[m];
            }
            if m > 0 {
                for (a, sums) in acc[sh_index(l, -(m as isize))]
                    .iter_mut()
                    .zip(&scratch.sin_sums)
                {
                    *a += q * sums[m];
                }
            }
        }
    }
}

/// The input of `projection` ([`sh_project`] on `options.bands` bands)
/// filtered with `lobe` onto `grid` by the SH method.
pub(crate) fn filter(
    projection: &ShCoefficients,
    lobe: Lobe,
    grid: Grid,
    options: &ShOptions,
    progress: &dyn Progress,
) -> EnvMap {
    // The kernel's factors cover `options.bands`; a projection on more
    // would keep its higher bands unscaled.
    assert_eq!(
        projection.bands, options.bands,
        "a projection on the options' bands"
    );
    let filtered = projection.scaled(&options.band_factors(lobe));
    reconstruct(&filtered, grid, progress)
}

/// `f(r) = sum_i c_i Y_i(r)` at every texel centre of `grid`, in parallel
/// over output rows (each texel on its own, so thread-count independent).
fn reconstruct(coefficients: &ShCoefficients, grid: Grid, progress: &dyn Progress) -> EnvMap {
    let bands = coefficients.bands;
    let polar = ShPolar::new(bands);
    let row_len = grid.row_len();
    let mut texels = vec![[0.0f32; 3]; grid.len()];
    match grid {
        Grid::Equirect { width, height } => {
            let columns = ColumnTable::new(width, bands);
            texels
                .par_chunks_mut(row_len)
                .enumerate()
                .for_each(|(j, out)| {
                    let mut scratch = RowScratch::new(bands);
                    reconstruct_equirect_row(
                        &polar,
                        &columns,
                        coefficients,
                        j,
                        height,
                        &mut scratch,
                        out,
                    );
                    progress.advance(1);
                });
        }
        Grid::Cube { size } => {
            let recurrence = Recurrence::new(&polar);
            let ordered = m_major(&recurrence, coefficients);
            texels
                .par_chunks_mut(row_len)
                .enumerate()
                .for_each(|(row, out)| {
                    let (face, j) = (Face::ALL[row / size], row % size);
                    for (chunk, texels) in out.chunks_mut(LANES).enumerate() {
                        let mut dirs = [DVec3::ZERO; LANES];
                        for (k, d) in dirs.iter_mut().enumerate() {
                            // A short last chunk repeats its last texel.
                            let i = (chunk * LANES + k).min(size - 1);
                            *d = face_texel_dir(face, i, j, size);
                        }
                        let mut visit = Reconstruct {
                            coefficients: &ordered,
                            sums: [[0.0; LANES]; 6],
                            out: [[0.0; LANES]; 3],
                        };
                        recurrence.walk(&dirs, &mut visit);
                        for (k, texel) in texels.iter_mut().enumerate() {
                            *texel = [0, 1, 2].map(|c| visit.out[c][k] as f32);
                        }
                    }
                    progress.advance(1);
                });
        }
    }
    EnvMap::new(grid, texels).expect("grid and texels agree")
}

/// Row `j` of an equirect output: per `m` the Legendre sums
/// `A_m = sum_l Q_l^m c_{l,m}`, `B_m = sum_l Q_l^m c_{l,-m}`, then per
/// column `f = sum_m A_m cos(m phi) + B_m sin(m phi)`.
fn reconstruct_equirect_row(
    polar: &ShPolar,
    columns: &ColumnTable,
    coefficients: &ShCoefficients,
    j: usize,
    height: usize,
    scratch: &mut RowScratch,
    out: &mut [Rgb],
) {
    let bands = polar.bands();
    let (cos_t, sin_t) = row_angles(j, height);
    polar.eval(cos_t, sin_t, &mut scratch.polar);
    scratch.clear_sums();
    for l in 0..bands {
        for m in 0..=l {
            let q = scratch.polar[sh_polar_index(l, m)];
            let cos_c = coefficients.get(l, m as isize);
            for (sums, c) in scratch.cos_sums.iter_mut().zip(cos_c) {
                sums[m] += q * c;
            }
            if m > 0 {
                let sin_c = coefficients.get(l, -(m as isize));
                for (sums, c) in scratch.sin_sums.iter_mut().zip(sin_c) {
                    sums[m] += q * c;
                }
            }
        }
    }
    for (i, texel) in out.iter_mut().enumerate() {
        let (cos_m, sin_m) = columns.column(i);
        for ((value, cos_sums), sin_sums) in texel
            .iter_mut()
            .zip(&scratch.cos_sums)
            .zip(&scratch.sin_sums)
        {
            let mut v = 0.0;
            for m in 0..bands {
                v += cos_sums[m] * cos_m[m] + sin_sums[m] * sin_m[m];
            }
            *value = v as f32;
        }
    }
}

/// Output texels evaluated together by the cube reconstruction: the
/// recurrences run across texels in lanes the compiler vectorises, one
/// vector register per lane array (more lanes than that spill the six
/// sums: on SSE2, 2 lanes ran cube 256 outputs in 0.26 s, 4 in 0.39 s,
/// 8 in 0.42 s; with AVX-512, 8 lanes in 0.20 s). Each texel's arithmetic
/// is the same whatever the lane count, so the bits are too.
const LANES: usize = if cfg!(target_feature = "avx512f") {
    8
} else if cfg!(target_feature = "avx") {
    4
} else {
    2
};

/// Lanes of the cube projection's sums: one AVX-512 register of `f64` per
/// coefficient and channel (node `k` of a block adds to lane `k % 8`).
const PROJECT_LANES: usize = 8;

/// The polar recurrence constants `m`-major (for each `m`, `l = m .. B`),
/// the order in which [`Recurrence::walk`] visits the functions.
struct Recurrence {
    bands: usize,
    /// `sqrt((2m + 1) / (2m))` by `m`.
    diagonal: Vec<f64>,
    /// `(a_lm, a_lm b_lm)` (for `l >= m + 2`; otherwise unused).
    steps: Vec<(f64, f64)>,
}

/// What [`Recurrence::walk`] does with the values it computes.
trait Visitor<const N: usize> {
    /// Order `m` starts; `cos_m`, `sin_m` are `cos / sin (m phi)`.
    fn begin(&mut self, cos_m: &[f64; N], sin_m: &[f64; N]);
    /// The polar factors `Q_l^m` of the `at`-th `(l, m)` in `m`-major order.
    fn band(&mut self, at: usize, q: &[f64; N]);
    /// Order `m` is done.
    fn end(&mut self, cos_m: &[f64; N], sin_m: &[f64; N]);
}

impl Recurrence {
    fn new(polar: &ShPolar) -> Recurrence {
        let bands = polar.bands();
        let mut steps = Vec::with_capacity(sh_polar_count(bands));
        for m in 0..bands {
            for l in m..bands {
                steps.push(if l >= m + 2 {
                    polar.step(l, m)
                } else {
                    (0.0, 0.0)
                });
            }
        }
        Recurrence {
            bands,
            diagonal: (0..bands)
                .map(|m| if m == 0 { 0.0 } else { polar.diagonal_step(m) })
                .collect(),
            steps,
        }
    }

    /// The `(l, m)` pairs in `m`-major order.
    fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.bands).flat_map(move |m| (m..self.bands).map(move |l| (l, m)))
    }

    /// Runs the recurrences of [`ShPolar::eval`] and the azimuth's complex
    /// multiplication for `N` directions at once, lane by lane.
    #[inline(always)]
    fn walk<const N: usize, V: Visitor<N>>(&self, dirs: &[DVec3; N], visit: &mut V) {
        let (mut x, mut sin_t, mut cos_p, mut sin_p) = ([0.0; N], [0.0; N], [0.0; N], [0.0; N]);
        for (k, d) in dirs.iter().enumerate() {
            (x[k], sin_t[k], cos_p[k], sin_p[k]) = sh_angles(*d);
        }
        let mut diagonal = [SH_Y00; N];
        let (mut cos_m, mut sin_m) = ([1.0; N], [0.0; N]);
        let mut at = 0;
        for m in 0..self.bands {
            if m > 0 {
                let step = self.diagonal[m];
                for k in 0..N {
                    diagonal[k] *= step * sin_t[k];
                    let c = cos_m[k] * cos_p[k] - sin_m[k] * sin_p[k];
                    sin_m[k] = sin_m[k] * cos_p[k] + cos_m[k] * sin_p[k];
                    cos_m[k] = c;
                }
            }
            visit.begin(&cos_m, &sin_m);
            let scale = if m == 0 { 1.0 } else { SQRT_2 };
            let mut p1: [f64; N] = diagonal.map(|v| v * scale);
            visit.band(at, &p1);
            at += 1;
            if m + 1 < self.bands {
                let f = ((2 * m + 3) as f64).sqrt();
                let p: [f64; N] = std::array::from_fn(|k| f * x[k] * p1[k]);
                visit.band(at, &p);
                at += 1;
                let mut p2 = p1;
                p1 = p;
                for _ in m + 2..self.bands {
                    let (a, ab) = self.steps[at];
                    let p: [f64; N] = std::array::from_fn(|k| a * x[k] * p1[k] - ab * p2[k]);
                    visit.band(at, &p);
                    at += 1;
                    p2 = p1;
                    p1 = p;
                }
            }
            visit.end(&cos_m, &sin_m);
        }
    }
}

/// Coefficients `m`-major, `[c_{l,m} r g b, c_{l,-m} r g b]` (the second
/// half zero for `m = 0`).
fn m_major(recurrence: &Recurrence, coefficients: &ShCoefficients) -> Vec<[f64; 6]> {
    recurrence
        .pairs()
        .map(|(l, m)| {
            let cos_c = coefficients.get(l, m as isize);
            let sin_c = if m > 0 {
                coefficients.get(l, -(m as isize))
            } else {
                [0.0; 3]
            };
            [cos_c[0], cos_c[1], cos_c[2], sin_c[0], sin_c[1], sin_c[2]]
        })
        .collect()
}

/// The cube reconstruction: per `m`, `A = sum_l Q_l^m c_{l,m}` and
/// `B = sum_l Q_l^m c_{l,-m}` per channel, then `f += A cos + B sin`.
struct Reconstruct<'a> {
    coefficients: &'a [[f64; 6]],
    sums: [[f64; LANES]; 6],
    out: [[f64; LANES]; 3],
}

impl Visitor<LANES> for Reconstruct<'_> {
    fn begin(&mut self, _: &[f64; LANES], _: &[f64; LANES]) {
        self.sums = [[0.0; LANES]; 6];
    }

    fn band(&mut self, at: usize, q: &[f64; LANES]) {
        for (sum, &c) in self.sums.iter_mut().zip(&self.coefficients[at]) {
            for k in 0..LANES {
                sum[k] += q[k] * c;
            }
        }
    }

    fn end(&mut self, cos_m: &[f64; LANES], sin_m: &[f64; LANES]) {
        for c in 0..3 {
            for k in 0..LANES {
                self.out[c][k] += self.sums[c][k] * cos_m[k] + self.sums[3 + c][k] * sin_m[k];
            }
        }
    }
}

/// The cube texel quadrature's tolerance: the Gauss-Legendre bound
/// ([`gauss_legendre_error_bound`]) for the top band across a texel's
/// width in face coordinates, relative to the texel's share (see
/// [`cube_nodes`]).
pub const CUBE_TEXEL_TOLERANCE: f64 = 1e-4;

/// The tighter tolerance [`cube_nodes`] uses while the map's nodes stay
/// within [`CUBE_CHEAP_NODES`].
pub const CUBE_TEXEL_TOLERANCE_CHEAP: f64 = 1e-10;

/// A map of at most this many quadrature nodes projects in milliseconds
/// per 1000 functions (a 64-cube's texel count times 2/3).
pub const CUBE_CHEAP_NODES: usize = 1 << 17;

/// The fewest Gauss-Legendre nodes per axis of a cube texel. One node is
/// the centre rule, whose `O(h^2)` bias has one sign over a face and does
/// not cancel: the bound below accepted it for up to 6 bands from a 256
/// cube, where a constant map's `L_40` came out 2.6e-5 of `c` and the
/// white furnace 1.1e-5 off (two nodes: 1e-10 and `f32` rounding).
pub const CUBE_MIN_NODES: usize = 2;

/// Gauss-Legendre nodes per axis of a cube texel for `bands` bands: the
/// fewest, and at least [`CUBE_MIN_NODES`], whose bound, for a trigonometric polynomial of degree `bands`
/// over the texel's width `2 / N` in face coordinates, is within
/// [`CUBE_TEXEL_TOLERANCE`], or within [`CUBE_TEXEL_TOLERANCE_CHEAP`] if
/// the map then has at most [`CUBE_CHEAP_NODES`] nodes (small faces, where
/// every texel is wide and the bound is nearly attained). Along a face
/// line the direction moves on a great circle at most one radian per unit
/// of face coordinate, so there `Y_lm` is a trigonometric polynomial of
/// degree `l` in an angle that moves no faster than the coordinate; the
/// Jacobian `1 / r^3` is smooth, its singularities a unit away in the
/// complex plane, and their own term (below) is added. The bound is a
/// guide, not a proof: the tests check convergence against finer rules,
/// closed-form texel integrals and the white furnace.
pub(crate) fn cube_nodes(grid: Grid, bands: usize) -> usize {
    let Grid::Cube { size } = grid else {
        return 1;
    };
    let x = bands as f64 * 2.0 / size as f64;
    // The area element's poles, s = +-i sqrt(1 + t^2), lie a unit or more
    // off the real axis: over a texel of half-width 1 / N the rule's
    // error falls like rho^(-2n), rho = N + sqrt(N^2 + 1) (the Bernstein
    // ellipse through them), whatever the bands.
    let rho = size as f64 + ((size * size) as f64 + 1.0).sqrt();
    let needed = |tolerance: f64| {
        let mut n = CUBE_MIN_NODES;
        while gauss_legendre_error_bound(n, x) > tolerance || rho.powi(-2 * n as i32) > tolerance {
            n += 1;
        }
        n
    };
    let tight = needed(CUBE_TEXEL_TOLERANCE_CHEAP);
    if grid.len() * tight * tight <= CUBE_CHEAP_NODES {
        tight
    } else {
        needed(CUBE_TEXEL_TOLERANCE)
    }
}

/// A product Gauss-Legendre rule over the texels of a face of side `size`:
/// per texel column `i` the nodes `s` (and per row the nodes `t`) in face
/// coordinates with their weights, `ds dt / (1 + s^2 + t^2)^(3/2)` being
/// the solid angle (CONVENTIONS section 3's area element).
struct TexelRule {
    size: usize,
    /// `(offset in [0, 2 / N], weight)` of each node from a texel's edge.
    nodes: Vec<(f64, f64)>,
}

impl TexelRule {
    fn new(size: usize, per_axis: usize) -> TexelRule {
        let rule = GaussLegendre::new(per_axis);
        let half = 1.0 / size as f64;
        let nodes = rule
            .nodes()
            .iter()
            .zip(rule.weights())
            .map(|(&x, &w)| (half * (1.0 + x), half * w))
            .collect();
        TexelRule { size, nodes }
    }

    /// The texel's nodes: direction (unit) and weight, the weights scaled
    /// to sum to the texel's exact solid angle (the scale is 1 to the
    /// rule's error on `1 / r^3`, and makes `L_00` exact).
    fn texel(&self, face: Face, i: usize, j: usize, out: &mut Vec<(DVec3, f64)>) {
        out.clear();
        let edge = |k: usize| 2.0 * k as f64 / self.size as f64 - 1.0;
        let (s0, t0) = (edge(i), edge(j));
        let mut total = 0.0;
        for &(dt, wt) in &self.nodes {
            for &(ds, ws) in &self.nodes {
                let d = face.point_dir(s0 + ds, t0 + dt);
                let r2 = d.length_squared();
                let r = r2.sqrt();
                let w = ws * wt / (r2 * r);
                total += w;
                out.push((d / r, w));
            }
        }
        let scale = cube_texel_solid_angle(i, j, self.size) / total;
        for node in out.iter_mut() {
            node.1 *= scale;
        }
    }
}

/// Adds cube rows `rows` (face-major) of `map` to the `m`-major lane sums:
/// every node of every texel, in order, with the weight `L_t w_node`, in
/// blocks of [`BLOCK_NODES`], with the widest vector instructions the CPU
/// has (chosen at run time). The arithmetic is the same IEEE operations
/// whatever the width (no fused multiply-adds), so the bits are too.
fn project_cube_rows(
    recurrence: &Recurrence,
    rule: &TexelRule,
    map: &EnvMap,
    rows: &[usize],
    acc: &mut [[[f64; PROJECT_LANES]; 6]],
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has just been checked for the feature the
            // function is compiled for.
            #[allow(unsafe_code)]
            return unsafe { project_cube_rows_avx512(recurrence, rule, map, rows, acc) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            #[allow(unsafe_code)]
            return unsafe { project_cube_rows_avx2(recurrence, rule, map, rows, acc) };
        }
    }
    project_cube_rows_portable(recurrence, rule, map, rows, acc)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn project_cube_rows_avx512(
    recurrence: &Recurrence,
    rule: &TexelRule,
    map: &EnvMap,
    rows: &[usize],
    acc: &mut [[[f64; PROJECT_LANES]; 6]],
) {
    project_cube_rows_portable(recurrence, rule, map, rows, acc)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn project_cube_rows_avx2(
    recurrence: &Recurrence,
    rule: &TexelRule,
    map: &EnvMap,
    rows: &[usize],
    acc: &mut [[[f64; PROJECT_LANES]; 6]],
) {
    project_cube_rows_portable(recurrence, rule, map, rows, acc)
}

#[inline(always)]
fn project_cube_rows_portable(
    recurrence: &Recurrence,
    rule: &TexelRule,
    map: &EnvMap,
    rows: &[usize],
    acc: &mut [[[f64; PROJECT_LANES]; 6]],
) {
    let size = map.grid().row_len();
    let mut block = Box::new(NodeBlock::new());
    let mut nodes = Vec::with_capacity(rule.nodes.len().pow(2));
    for &row in rows {
        let (face, j) = (Face::ALL[row / size], row % size);
        for i in 0..size {
            rule.texel(face, i, j, &mut nodes);
            let texel = map.texels()[row * size + i];
            for &(d, w) in &nodes {
                block.push(d, texel, w);
                if block.len == BLOCK_NODES {
                    block.project(recurrence, acc);
                }
            }
        }
    }
    if block.len > 0 {
        block.project(recurrence, acc);
    }
}

/// Quadrature nodes projected together, per node in its own array slot:
/// the recurrences run across all of them for one `(l, m)` at a time, so
/// the nodes' chains are independent and each coefficient's lane sums are
/// read and written once per block (per chunk of [`PROJECT_LANES`], they
/// bounded the loop: a 256 cube on 32 bands took 0.90-0.92 s).
const BLOCK_NODES: usize = 256;

/// The nodes of one block: direction angles, weighted radiance, and the
/// recurrences' state, `len` of them filled.
struct NodeBlock {
    len: usize,
    x: [f64; BLOCK_NODES],
    sin_t: [f64; BLOCK_NODES],
    cos_p: [f64; BLOCK_NODES],
    sin_p: [f64; BLOCK_NODES],
    l: [[f64; BLOCK_NODES]; 3],
    diagonal: [f64; BLOCK_NODES],
    cos_m: [f64; BLOCK_NODES],
    sin_m: [f64; BLOCK_NODES],
    weights: [[f64; BLOCK_NODES]; 6],
    p: [[f64; BLOCK_NODES]; 2],
}

impl NodeBlock {
    fn new() -> NodeBlock {
        NodeBlock {
            len: 0,
            x: [0.0; BLOCK_NODES],
            sin_t: [0.0; BLOCK_NODES],
            cos_p: [0.0; BLOCK_NODES],
            sin_p: [0.0; BLOCK_NODES],
            l: [[0.0; BLOCK_NODES]; 3],
            diagonal: [0.0; BLOCK_NODES],
            cos_m: [0.0; BLOCK_NODES],
            sin_m: [0.0; BLOCK_NODES],
            weights: [[0.0; BLOCK_NODES]; 6],
            p: [[0.0; BLOCK_NODES]; 2],
        }
    }

    #[inline(always)]
    fn push(&mut self, d: DVec3, texel: Rgb, w: f64) {
        let k = self.len;
        (self.x[k], self.sin_t[k], self.cos_p[k], self.sin_p[k]) = sh_angles(d);
        for (l, &v) in self.l.iter_mut().zip(&texel) {
            l[k] = v as f64 * w;
        }
        self.len += 1;
    }

    /// Adds the filled nodes to `acc` (lane `k % PROJECT_LANES` of node
    /// `k`, the lanes added in node order) and empties the block. The
    /// values per node are those of [`Recurrence::walk`], the same
    /// operations in the same order.
    #[inline(always)]
    fn project(&mut self, recurrence: &Recurrence, acc: &mut [[[f64; PROJECT_LANES]; 6]]) {
        // A short block is padded to whole chunks with nodes of weight 0.
        let n = self.len.div_ceil(PROJECT_LANES) * PROJECT_LANES;
        for k in self.len..n {
            (self.x[k], self.sin_t[k], self.cos_p[k], self.sin_p[k]) = (0.0, 1.0, 1.0, 0.0);
            for l in self.l.iter_mut() {
                l[k] = 0.0;
            }
        }
        self.diagonal[..n].fill(SH_Y00);
        self.cos_m[..n].fill(1.0);
        self.sin_m[..n].fill(0.0);
        let bands = recurrence.bands;
        let mut at = 0;
        for m in 0..bands {
            if m > 0 {
                let step = recurrence.diagonal[m];
                for k in 0..n {
                    self.diagonal[k] *= step * self.sin_t[k];
                    let c = self.cos_m[k] * self.cos_p[k] - self.sin_m[k] * self.sin_p[k];
                    self.sin_m[k] = self.sin_m[k] * self.cos_p[k] + self.cos_m[k] * self.sin_p[k];
                    self.cos_m[k] = c;
                }
            }
            for c in 0..3 {
                for k in 0..n {
                    self.weights[c][k] = self.l[c][k] * self.cos_m[k];
                    self.weights[3 + c][k] = self.l[c][k] * self.sin_m[k];
                }
            }
            let scale = if m == 0 { 1.0 } else { SQRT_2 };
            let [older, newer] = &mut self.p;
            for (p, &d) in newer[..n].iter_mut().zip(&self.diagonal) {
                *p = d * scale;
            }
            add_band(&self.weights, newer, n, &mut acc[at]);
            at += 1;
            if m + 1 < bands {
                let f = ((2 * m + 3) as f64).sqrt();
                for k in 0..n {
                    older[k] = f * self.x[k] * newer[k];
                }
                add_band(&self.weights, older, n, &mut acc[at]);
                at += 1;
                // `older` now holds the newest values: the roles swap.
                let (mut p1, mut p2) = (&mut *older, &mut *newer);
                for _ in m + 2..bands {
                    let (a, ab) = recurrence.steps[at];
                    for k in 0..n {
                        p2[k] = a * self.x[k] * p1[k] - ab * p2[k];
                    }
                    add_band(&self.weights, p2, n, &mut acc[at]);
                    at += 1;
                    std::mem::swap(&mut p1, &mut p2);
                }
            }
        }
        self.len = 0;
    }
}

/// `acc[c][lane] += sum over the chunks of q * weights[c]` for the first
/// `n` nodes (whole chunks), the chunks in order.
#[inline(always)]
fn add_band(
    weights: &[[f64; BLOCK_NODES]; 6],
    q: &[f64; BLOCK_NODES],
    n: usize,
    acc: &mut [[f64; PROJECT_LANES]; 6],
) {
    let mut sums = [[0.0; PROJECT_LANES]; 6];
    for chunk in 0..n / PROJECT_LANES {
        let at = chunk * PROJECT_LANES;
        for (sum, w) in sums.iter_mut().zip(weights) {
            for k in 0..PROJECT_LANES {
                sum[k] += q[at + k] * w[at + k];
            }
        }
    }
    for (a, sum) in acc.iter_mut().zip(&sums) {
        for k in 0..PROJECT_LANES {
            a[k] += sum[k];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prefilter::NoProgress;
    use crate::sphere::sh::sh_eval;

    /// Irradiance is the Phong lobe at s = 1 (THEORY section 1): the two
    /// kernels are computed independently, one closed form, one recurrence.
    #[test]
    fn clamped_cosine_is_phong_at_one() {
        let a = clamped_cosine_kernel(40);
        let b = phong_kernel(1.0, 40);
        for l in 0..40 {
            assert!((a[l] - b[l]).abs() < 1e-15, "l = {l}: {} vs {}", a[l], b[l]);
        }
        let want = [
            1.0,
            2.0 / 3.0,
            0.25,
            0.0,
            -1.0 / 24.0,
            0.0,
            1.0 / 64.0,
            0.0,
            -1.0 / 128.0,
        ];
        for (l, w) in want.iter().enumerate() {
            assert!((a[l] - w).abs() < 1e-16, "l = {l}: {}", a[l]);
        }
    }

    #[test]
    fn phong_kernel_matches_theory_at_s_100() {
        let rho = phong_kernel(100.0, 35);
        for (l, want, tol) in [
            (1, 0.990196, 5e-7),
            (2, 0.970874, 5e-7),
            (5, 0.862559, 5e-7),
            (10, 0.581103, 5e-7),
            (20, 0.124530, 5e-7),
            (34, 2.528e-3, 5e-7),
        ] {
            assert!((rho[l] - want).abs() < tol, "rho_{l} = {}", rho[l]);
        }
    }

    #[test]
    fn phong_kernel_is_the_funk_hecke_integral() {
        // rho_l = 2 pi int_0^1 ((s + 1) / (2 pi)) t^s P_l(t) dt
        //       = (s + 1) int_0^1 t^s P_l(t) dt, by Simpson's rule on a
        // fine grid with P_l from Bonnet's recurrence: an independent
        // check of the recurrence for a non-integer s.
        let s = 37.5;
        let rho = phong_kernel(s, 12);
        let n = 200_000;
        for (l, &r) in rho.iter().enumerate() {
            let f = |t: f64| t.powf(s) * legendre(l, t);
            let h = 1.0 / n as f64;
            let mut sum = f(0.0) + f(1.0);
            for k in 1..n {
                sum += f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
            }
            let integral = (s + 1.0) * sum * h / 3.0;
            assert!((integral - r).abs() < 1e-9, "l = {l}: {integral} vs {r}");
        }
    }

    fn legendre(l: usize, x: f64) -> f64 {
        let (mut p0, mut p1) = (1.0, x);
        if l == 0 {
            return 1.0;
        }
        for n in 1..l {
            let n = n as f64;
            (p0, p1) = (p1, ((2.0 * n + 1.0) * x * p1 - n * p0) / (n + 1.0));
        }
        p1
    }

    #[test]
    fn truncation_errors_match_theory() {
        // THEORY section 4, 35 bands: s = 1: 0.27 %, s = 10-50: ~0,
        // s = 100: 0.20 %, s = 200: 4.7 %, s = 500: 29 %, s = 1000: 54 %.
        let err = |lobe| sh_truncation_error(lobe, 35);
        let phong = |s| Lobe::Phong { shininess: s };
        assert!((err(Lobe::Irradiance) - 0.0027).abs() < 0.0001);
        assert!((err(phong(1.0)) - err(Lobe::Irradiance)).abs() < 1e-12);
        assert!(err(phong(10.0)) < 1e-6 && err(phong(50.0)) < 1e-4);
        assert!((err(phong(100.0)) - 0.0020).abs() < 0.0001);
        assert!((err(phong(200.0)) - 0.047).abs() < 0.001);
        assert!((err(phong(500.0)) - 0.29).abs() < 0.01);
        assert!((err(phong(1000.0)) - 0.54).abs() < 0.01);
    }

    #[test]
    fn windows_follow_their_formulas() {
        let b = 35;
        assert_eq!(ShWindow::None.factor(20, b), 1.0);
        assert_eq!(ShWindow::Hann.factor(0, b), 1.0);
        assert!((ShWindow::Hann.factor(35, b)).abs() < 1e-16);
        assert!(
            (ShWindow::Hann.factor(10, b) - 0.5 * (1.0 + (PI * 10.0 / 35.0).cos())).abs() < 1e-16
        );
        assert_eq!(ShWindow::Lanczos.factor(0, b), 1.0);
        let x = PI * 7.0 / 35.0;
        assert!((ShWindow::Lanczos.factor(7, b) - x.sin() / x).abs() < 1e-16);
        let sloan = ShWindow::Sloan { gamma: 1e-4 };
        assert!((sloan.factor(3, b) - 1.0 / (1.0 + 1e-4 * 144.0)).abs() < 1e-16);
    }

    #[test]
    fn windows_apply_only_beyond_the_band_limit() {
        let hann = ShOptions {
            bands: 35,
            window: ShWindow::Hann,
        };
        assert!(!hann.window_applies(Lobe::Irradiance));
        assert!(!hann.window_applies(Lobe::Phong { shininess: 100.0 }));
        assert!(hann.window_applies(Lobe::Phong { shininess: 320.0 }));
        assert!(!ShOptions::default().window_applies(Lobe::Phong { shininess: 320.0 }));
        // Three bands cannot hold irradiance to 1 % (rho_4 = -1/24 is lost).
        let three = ShOptions { bands: 3, ..hann };
        assert!(three.window_applies(Lobe::Irradiance));
        let f = three.band_factors(Lobe::Irradiance);
        assert!((f[1] - 2.0 / 3.0 * 0.5 * (1.0 + (PI / 3.0).cos())).abs() < 1e-16);
    }

    #[test]
    fn windows_parse_and_print() {
        for (text, window) in [
            ("none", ShWindow::None),
            ("hann", ShWindow::Hann),
            ("lanczos", ShWindow::Lanczos),
            (
                "sloan",
                ShWindow::Sloan {
                    gamma: DEFAULT_SLOAN_GAMMA,
                },
            ),
            ("sloan:2.5e-5", ShWindow::Sloan { gamma: 2.5e-5 }),
            ("sloan:0.001", ShWindow::Sloan { gamma: 1e-3 }),
        ] {
            let parsed: ShWindow = text.parse().unwrap();
            assert_eq!(parsed, window, "{text}");
            assert_eq!(parsed.to_string().parse::<ShWindow>().unwrap(), window);
        }
        for gamma in [0.0, 1e-300, 3.7e-6, 123.456, f64::MAX] {
            let w = ShWindow::Sloan { gamma };
            assert_eq!(w.to_string().parse::<ShWindow>().unwrap(), w);
        }
        assert_eq!(ShWindow::Hann.to_string(), "hann");
        assert_eq!(
            "hamming".parse::<ShWindow>(),
            Err(ParseShWindowError::Unknown("hamming".into()))
        );
        for bad in ["sloan:", "sloan:x", "sloan:-1", "sloan:inf", "sloan:NaN"] {
            assert_eq!(
                bad.parse::<ShWindow>(),
                Err(ParseShWindowError::BadGamma(bad.into())),
                "{bad}"
            );
        }
        let message = "Hann".parse::<ShWindow>().unwrap_err().to_string();
        assert!(
            message.contains("\"Hann\"") && message.contains("sloan:GAMMA"),
            "{message}"
        );
    }

    #[test]
    fn options_describe_themselves() {
        let options = ShOptions {
            bands: 12,
            window: ShWindow::Lanczos,
        };
        let v = options.describe();
        assert_eq!(v["bands"], 12);
        assert_eq!(v["window"], "lanczos");
        assert_eq!(ShOptions::default().describe()["bands"], 35);
        assert_eq!(ShOptions::default().describe()["window"], "none");
    }

    /// Nodes per axis of the twin's texel rule: for 13 bands over a
    /// 24-row map's texel (K h = 1.7) or a 9-cube's (K h = 2.9), the
    /// Gauss-Legendre bound is below 1e-18.
    const TWIN_NODES: usize = 12;

    /// The slow, obvious twin of [`sh_project`]: every texel's integral of
    /// every basis function by a fixed product rule in the texel's own
    /// coordinates, `sh_eval` at every node: `(theta, phi)` with `dw = sin
    /// theta dtheta dphi` on equirect texels (CONVENTIONS section 2's
    /// bounds), face coordinates `(s, t)` with `dw = ds dt / (1 + s^2 +
    /// t^2)^(3/2)` on cube texels (section 3), no weights rescaled.
    fn project_slowly(map: &EnvMap, bands: usize) -> Vec<[f64; 3]> {
        let grid = map.grid();
        let rule = GaussLegendre::new(TWIN_NODES);
        let nodes: Vec<(f64, f64)> = rule
            .nodes()
            .iter()
            .zip(rule.weights())
            .map(|(&x, &w)| (0.5 * (1.0 + x), 0.5 * w))
            .collect();
        let mut acc = vec![[0.0; 3]; sh_count(bands)];
        for t in 0..grid.len() {
            // The texel's nodes as (direction, weight).
            let mut points = Vec::new();
            match grid {
                Grid::Equirect { width, height } => {
                    let (i, j) = (t % width, t / width);
                    let (dt, dp) = (PI / height as f64, 2.0 * PI / width as f64);
                    for &(a, wa) in &nodes {
                        for &(b, wb) in &nodes {
                            let theta = (j as f64 + a) * dt;
                            let phi = -PI + (i as f64 + b) * dp;
                            let d = DVec3::new(
                                theta.sin() * phi.cos(),
                                theta.cos(),
                                theta.sin() * phi.sin(),
                            );
                            points.push((d, wa * wb * dt * dp * theta.sin()));
                        }
                    }
                }
                Grid::Cube { size } => {
                    let face = Face::ALL[t / (size * size)];
                    let (i, j) = (t % size, (t / size) % size);
                    let h = 2.0 / size as f64;
                    for &(a, wa) in &nodes {
                        for &(b, wb) in &nodes {
                            let (u, v) = (-1.0 + (i as f64 + a) * h, -1.0 + (j as f64 + b) * h);
                            let r2: f64 = 1.0 + u * u + v * v;
                            points.push((face.point_dir(u, v), wa * wb * h * h / r2.powf(1.5)));
                        }
                    }
                }
            }
            for (d, w) in points {
                let y = sh_eval(bands, d);
                for (a, yi) in acc.iter_mut().zip(&y) {
                    for (a, &l) in a.iter_mut().zip(&map.texels()[t]) {
                        *a += l as f64 * yi * w;
                    }
                }
            }
        }
        acc
    }

    /// A map with random values in [0, 1), deterministic (SplitMix64).
    fn random_map(grid: Grid, seed: u64) -> EnvMap {
        let mut state = seed;
        let mut next = move || {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let texels = (0..grid.len())
            .map(|_| [0; 3].map(|_| next() as f32))
            .collect();
        EnvMap::new(grid, texels).unwrap()
    }

    #[test]
    fn fast_projection_matches_its_slow_twin() {
        for grid in [Grid::equirect(24), Grid::Cube { size: 9 }] {
            let map = random_map(grid, 7);
            let bands = 13;
            let fast = sh_project(&map, bands);
            let slow = project_slowly(&map, bands);
            // The equirect path is exact to rounding; the cube's rule
            // (10 nodes per axis here) to its bound, 1e-10 of a texel.
            let tol = match grid {
                Grid::Equirect { .. } => 1e-12,
                Grid::Cube { .. } => 1e-9,
            };
            for (i, (f, s)) in fast.coefficients.iter().zip(&slow).enumerate() {
                for c in 0..3 {
                    assert!((f[c] - s[c]).abs() < tol, "{grid:?} i = {i}: {f:?} {s:?}");
                }
            }
        }
    }

    #[test]
    fn fast_reconstruction_matches_its_slow_twin() {
        let bands = 17;
        let mut state = 3u64;
        let coefficients = (0..sh_count(bands))
            .map(|_| {
                [0; 3].map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                })
            })
            .collect();
        let c = ShCoefficients {
            bands,
            coefficients,
        };
        // A cube side that is not a multiple of the lanes.
        for grid in [Grid::equirect(20), Grid::Cube { size: 11 }] {
            let fast = reconstruct(&c, grid, &NoProgress);
            for t in 0..grid.len() {
                let y = sh_eval(bands, grid.texel_dir(t));
                for ch in 0..3 {
                    let want: f64 = c.coefficients.iter().zip(&y).map(|(a, b)| a[ch] * b).sum();
                    let got = fast.texels()[t][ch] as f64;
                    assert!(
                        (got - want).abs() < 1e-5 * (1.0 + want.abs()),
                        "{grid:?} {t}: {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn constant_map_projects_to_the_first_coefficient() {
        // White furnace: int c Y_00 dw = c sqrt(4 pi) and int c Y_lm dw = 0
        // for l > 0 (orthogonality to Y_00). The exact texel integrals
        // give both from any grid: on an equirect grid the columns'
        // sinc(m dphi / 2) vanishes for every multiple m of W and the
        // centre sums of cos / sin (m phi) for the others, so m != 0 is 0
        // to rounding; for m = 0 the rows' polar integrals add up to
        // int_0^pi Q_l^0 sin theta dtheta = 0. On cube grids the per-texel
        // rule leaves its tolerance; L_00 is exact there by the weights'
        // scaling. (The centre rule left c pi h^2 K_l / 6 in every even
        // L_l0 of an equirect map, 7.5e-4 c at l = 34 from 256 x 128, and
        // 4.1e-4 c at l = 4 from a 64 cube.)
        let c = 0.7f32 as f64;
        let largest_other = |p: &ShCoefficients| {
            p.coefficients[1..]
                .iter()
                .flatten()
                .fold(0.0f64, |m, v| m.max(v.abs()))
                / c
        };
        for bands in [35, 100] {
            for h_rows in [2, 3, 64, 500] {
                let map = EnvMap::constant(Grid::equirect(h_rows), [c as f32; 3]);
                let p = sh_project(&map, bands);
                let l00 = p.get(0, 0)[0];
                assert!((l00 - c * (4.0 * PI).sqrt()).abs() < 1e-13, "{l00}");
                let other = largest_other(&p);
                eprintln!("equirect {h_rows} rows, {bands} bands: largest other {other:.1e} c");
                assert!(other < 5e-14, "equirect {h_rows}, {bands} bands: {other:e}");
            }
        }
        // Cubes: measured 6e-8 (side 1), 1e-10 (3), 2e-12 (16), 9e-10 (64).
        for size in [1, 3, 16, 64] {
            let map = EnvMap::constant(Grid::Cube { size }, [c as f32; 3]);
            let p = sh_project(&map, 35);
            assert!((p.get(0, 0)[0] - c * (4.0 * PI).sqrt()).abs() < 1e-13);
            let other = largest_other(&p);
            eprintln!("cube {size}, 35 bands: largest other {other:.1e} c");
            assert!(other < 2e-7, "cube {size}: {other:e}");
        }
    }

    #[test]
    fn cube_rule_has_converged() {
        // The chosen nodes against a rule of 4 more per axis, on random
        // maps (a bright texel has no neighbours to cancel its error):
        // the coefficients agree to 1e-6 of the largest, and the centre
        // rule (1 node) would not (it misses by 1e-3 and more).
        for (size, bands) in [(1, 35), (3, 35), (16, 35), (16, 100), (40, 35)] {
            let grid = Grid::Cube { size };
            let map = random_map(grid, 5);
            let n = cube_nodes(grid, bands);
            let chosen = sh_project(&map, bands);
            let finer = sh_project_with(&map, bands, n + 4);
            let centre = sh_project_with(&map, bands, 1);
            let scale = finer
                .coefficients
                .iter()
                .flatten()
                .fold(0.0f64, |m, v| m.max(v.abs()));
            let diff = |p: &ShCoefficients| {
                p.coefficients
                    .iter()
                    .flatten()
                    .zip(finer.coefficients.iter().flatten())
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                    / scale
            };
            let (got, old) = (diff(&chosen), diff(&centre));
            eprintln!("cube {size}, {bands} bands, {n} nodes: {got:.1e} (centre rule {old:.1e})");
            assert!(got < 1e-6, "cube {size}, {bands} bands, {n} nodes: {got:e}");
            assert!(old > 1e-3, "cube {size}: {old:e}");
        }
    }

    #[test]
    fn fewer_bands_are_a_prefix() {
        // Coefficient i is the map's integral of Y_i, whatever else is
        // projected, and i = l (l + 1) + m orders them by band: the first
        // b^2 coefficients on B > b bands are the projection on b bands.
        // With the same nodes, bit for bit: each coefficient's recurrence
        // (in l for its m), lane sums and block order do not depend on B.
        let largest = |p: &ShCoefficients| {
            p.coefficients
                .iter()
                .flatten()
                .fold(0.0f64, |m, v| m.max(v.abs()))
        };
        let worst = |a: &ShCoefficients, b: &ShCoefficients| {
            assert_eq!(a.coefficients.len(), b.coefficients.len());
            a.coefficients
                .iter()
                .flatten()
                .zip(b.coefficients.iter().flatten())
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
                / largest(b).max(1e-300)
        };
        let cube = random_map(Grid::Cube { size: 9 }, 11);
        let big = sh_project_with(&cube, 13, 4);
        for b in [0, 1, 2, 5, 12, 13] {
            assert_eq!(
                big.prefix(b),
                sh_project_with(&cube, b, 4),
                "cube, {b} bands"
            );
        }
        // Equirect rows take the polar rule their top band needs (more
        // nodes for more bands, each within 1e-15 of the row's share), so
        // there the prefix agrees to rounding, not bit for bit.
        let equirect = random_map(Grid::equirect(24), 11);
        let big = sh_project(&equirect, 35);
        let row_nodes = |b: usize| ShPolarIntegral::new(ShPolar::new(b), PI / 24.0).nodes();
        for b in [1, 2, 5, 12, 34] {
            let small = sh_project(&equirect, b);
            let got = worst(&big.prefix(b), &small);
            let nodes = (row_nodes(b), row_nodes(35));
            eprintln!("equirect 48 x 24, {b} of 35 bands, row nodes {nodes:?}: {got:.1e}");
            assert!(got < 1e-12, "equirect, {b} bands: {got:e}");
            if nodes.0 == nodes.1 {
                assert_eq!(big.prefix(b), small, "equirect, {b} bands");
            }
        }
        assert_ne!(row_nodes(1), row_nodes(35));
        // Cubes take the nodes their top band needs: a 64 cube 3 per axis
        // on 35 bands and 2 on 12, so the prefix agrees to the rule's
        // tolerance (as in cube_rule_has_converged).
        let cube = random_map(Grid::Cube { size: 64 }, 13);
        let big = sh_project(&cube, 35);
        for b in [1, 5, 12, 30] {
            let nodes = (cube_nodes(cube.grid(), b), cube_nodes(cube.grid(), 35));
            let got = worst(&big.prefix(b), &sh_project(&cube, b));
            eprintln!("cube 64, {b} of 35 bands, nodes {nodes:?}: {got:.1e}");
            assert!(got < 1e-6, "cube 64, {b} bands: {got:e}");
            if nodes.0 == nodes.1 {
                assert_eq!(big.prefix(b), sh_project(&cube, b), "cube 64, {b} bands");
            }
        }
        assert_eq!(cube_nodes(cube.grid(), 30), 3);
        assert_eq!(cube_nodes(cube.grid(), 12), 2);
        assert_eq!(cube_nodes(cube.grid(), 35), 3);
    }

    #[test]
    fn cube_texels_take_at_least_two_nodes() {
        // The Gauss bound alone allows the centre rule for up to 6 bands
        // from a 256 cube (x^2 / 24 <= 1e-4 for x = 2 B / N); its bias
        // left a constant map's L_40 at 2.6e-5 c and the furnace 1.1e-5
        // off. Two nodes keep both at the other sizes' level.
        let grid = Grid::Cube { size: 256 };
        let c = 0.7f32 as f64;
        let map = EnvMap::constant(grid, [c as f32; 3]);
        for bands in [5, 6] {
            assert_eq!(cube_nodes(grid, bands), CUBE_MIN_NODES);
            let p = sh_project(&map, bands);
            let other = p.coefficients[1..]
                .iter()
                .flatten()
                .fold(0.0f64, |m, v| m.max(v.abs()))
                / c;
            assert!(other < 2e-7, "{bands} bands: {other:e}");
            let options = ShOptions {
                bands,
                window: ShWindow::None,
            };
            for lobe in [Lobe::Irradiance, Lobe::Phong { shininess: 20.0 }] {
                let out = filter(&p, lobe, Grid::Cube { size: 8 }, &options, &NoProgress);
                for t in out.texels() {
                    assert!((t[0] as f64 / c - 1.0).abs() < 1e-6, "{bands}: {t:?}");
                }
            }
        }
    }

    #[test]
    fn zero_and_one_bands() {
        // No bands: the empty series, a black map. One band: the mean,
        // L_00 Y_00 = (1 / 4 pi) sum_t L_t dw_t, for every lobe.
        let map = random_map(Grid::equirect(16), 2);
        let mean: [f64; 3] = [0, 1, 2].map(|c| {
            (0..map.grid().len())
                .map(|t| map.texels()[t][c] as f64 * map.grid().texel_solid_angle(t))
                .sum::<f64>()
                / (4.0 * PI)
        });
        let lobe = Lobe::Phong { shininess: 3.0 };
        for grid in [Grid::equirect(4), Grid::Cube { size: 3 }] {
            let zero = ShOptions {
                bands: 0,
                window: ShWindow::Hann,
            };
            let black = filter(&sh_project(&map, 0), lobe, grid, &zero, &NoProgress);
            assert!(black.texels().iter().flatten().all(|&v| v == 0.0));
            let one = ShOptions { bands: 1, ..zero };
            let flat = filter(&sh_project(&map, 1), lobe, grid, &one, &NoProgress);
            for texel in flat.texels() {
                for c in 0..3 {
                    assert!(
                        (texel[c] as f64 - mean[c]).abs() < 1e-6,
                        "{texel:?} {mean:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_json_form_names_the_convention() {
        let map = EnvMap::constant(Grid::equirect(8), [1.0, 2.0, 3.0]);
        let v = sh_project(&map, 2).to_json();
        assert_eq!(v["bands"], 2);
        assert_eq!(v["coefficients"].as_array().unwrap().len(), 4);
        assert!((v["coefficients"][0][1].as_f64().unwrap() - 2.0 * (4.0 * PI).sqrt()).abs() < 1e-9);
        assert!(v["basis"]
            .as_str()
            .unwrap()
            .contains("without Condon-Shortley"));
        assert_eq!(v["frame"], "CONVENTIONS.md world axes");
    }
}
