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
//!   the same bound across the texel's width ([`CUBE_TEXEL_TOLERANCE`](project_cube::CUBE_TEXEL_TOLERANCE),
//!   tightened to [`CUBE_TEXEL_TOLERANCE_CHEAP`](project_cube::CUBE_TEXEL_TOLERANCE_CHEAP) on small maps): at 35
//!   bands 2 nodes per axis from a 128 or 256 cube, 3 from 64, 7 from 16,
//!   33 from a cube of side 1, and never fewer than [`CUBE_MIN_NODES`](project_cube::CUBE_MIN_NODES)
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
//!
//! The files, one concept each: `window.rs` the settings (bands, windows)
//! and the truncation model auto plans with; `coefficients.rs` the
//! coefficient container and its JSON; `project.rs` the projection of an
//! equirect map (and the entry for both layouts), `project_cube.rs` a cube
//! map's quadrature and its vectorised sums; `reconstruct.rs` the series on
//! an output grid; `tables.rs` what projection and reconstruction share
//! (the per-column and per-row tables, the polar recurrence); `three.rs`
//! the three.js export, `filament.rs`, `babylon.rs` and `unity.rs` the
//! Filament, Babylon.js and Unity exports, `export.rs` the list of engines `--sh-export` names.
//! The lobes' zonal kernels `rho_l` live with the
//! lobes ([`Lobe::zonal_coefficients`]).

mod babylon;
mod coefficients;
mod export;
mod filament;
mod project;
mod project_cube;
mod reconstruct;
mod tables;
mod three;
mod unity;
mod window;

pub use babylon::{
    babylon_harmonics, babylon_irradiance_json, babylon_json, babylon_polynomial,
    babylon_polynomial_from_harmonics, BABYLON_POLYNOMIAL_TERMS,
};
pub use coefficients::ShCoefficients;
pub use export::ShEngine;
pub use filament::{filament_coefficients, filament_json};
pub use project::sh_project;
pub(crate) use project_cube::cube_nodes;
pub use three::{three_coefficients, three_json};
pub use unity::{unity_coefficients, unity_json};
pub use window::{
    sh_truncation_error, sh_truncation_errors, ParseShWindowError, ShOptions, ShWindow,
    DEFAULT_SH_BANDS, DEFAULT_SLOAN_GAMMA, WINDOW_MIN_TRUNCATION,
};

use super::{Lobe, Progress};
use crate::envmap::{EnvMap, Grid};
use reconstruct::reconstruct;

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

#[cfg(test)]
mod tests;
