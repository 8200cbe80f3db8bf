//! The split-sum DFG table (Karis 2013): the BRDF half of the split sum,
//! the GGX specular reflectance of a white environment as `F0 A + B`.
//!
//! With Fresnel-Schlick `F = F0 + (1 - F0) Fc`, `Fc = (1 - v.h)^5`, and the
//! height-correlated Smith visibility (Heitz 2014, as Filament and the
//! Khronos glTF IBL sampler write it, `a2 = alpha^2`, `alpha = roughness^2`):
//!
//! ```text
//!   A (scale) = integral (1 - Fc) D(n.h) V(n.v, n.l) (n.l) dw_l
//!   B (bias)  = integral      Fc  D(n.h) V(n.v, n.l) (n.l) dw_l
//!   V = 0.5 / (n.l sqrt(n.v^2 (1 - a2) + a2) + n.v sqrt(n.l^2 (1 - a2) + a2))
//!   D = a2 / (pi ((n.h)^2 (a2 - 1) + 1)^2)
//! ```
//!
//! over the upper hemisphere `n.l > 0`, with `l` the mirror of `v` about `h`.
//!
//! The table: column `i` of `W` at `n.v = (i + 0.5) / W`, row `j` of `H`
//! (top row first) at perceptual roughness `(j + 0.5) / H`, texel centres,
//! the Khronos sampler's orientation (Filament's `cmgen` puts roughness 1 at
//! the top instead).
//!
//! # How it is integrated (deterministic, no sampling noise)
//! Over the half vector, `dw_l = 4 (v.h) dw_h`. With `T = tan(theta_h)` the
//! GGX density is `D (n.h) dw_h = 2 alpha^2 T / (T^2 + alpha^2)^2 dT dphi /
//! (2 pi)`. Below its peak (`T < alpha`) the integral is taken in the
//! density's own CDF `u = q / (1 + q)`, `q = (T / alpha)^2`, where the
//! density is 1 and the rest a smooth function of `T^2`; above it in
//! `y = ln T`, where the weight `2 q / (1 + q)^2` falls off smoothly, on
//! Gauss-Legendre panels of fixed width. So the peak of `D` (as narrow as
//! `alpha^2 = 2.4e-10` in the first row) costs no more than a broad one,
//! and the result has no sampling noise.
//!
//! `l` is above the horizon where `cos phi > -cot(2 theta_h) cot(theta_v)`
//! (`v = (sin theta_v, 0, cos theta_v)`, `h` at azimuth `phi` from `v`'s
//! plane): for every `phi` while `theta_h < (pi/2 - theta_v) / 2`, for a
//! shrinking range up to `(pi/2 + theta_v) / 2`, for none beyond. These
//! two breaks split the `y` range, so no panel straddles the horizon's
//! kink; the inner integral behaves like `d^(3/2)` at a break, which the
//! substitution `y = break + width x^2` on the adjacent panel makes smooth.
//! The inner integral over `phi` (symmetric: `[0, phi_max]`, twice) is on
//! panels graded geometrically towards `phi_max`, down to about `alpha`,
//! where `V`'s `sqrt(n.l^2 (1 - a2) + a2)` turns from `n.l` to `alpha`.
//!
//! The rule's error, against the same integral at twice the points in
//! both angles and half the panel widths (itself within 1e-11 of four
//! times): at most 3.0e-7 over every texel of the 128 x 128 table (at
//! `n.v = 0.895`, roughness 0.363), 20 times below a 16-bit code
//! (`1.5e-5`); the `table_error` test keeps it under
//! [`DFG_STATED_ERROR`] on a 32 x 32 table and the 128 x 128 corners.

use super::quadrature::gauss_legendre;
use super::Progress;
use std::f64::consts::{FRAC_PI_2, PI};

/// The side of the table when none is asked for (as Filament's `cmgen`,
/// the Khronos sampler's usual size and Unreal's table).
pub const DFG_DEFAULT_SIZE: usize = 128;

/// The largest difference from a run at twice the resolution measured
/// over the table (see the module documentation and the `table_error`
/// test).
pub const DFG_STATED_ERROR: f64 = 5e-7;

/// The split-sum table: `texels[j * width + i] = [scale, bias]`.
#[derive(Clone, Debug, PartialEq)]
pub struct DfgTable {
    /// Columns (`n.v`).
    pub width: usize,
    /// Rows (roughness, smallest at the top).
    pub height: usize,
    /// `[scale, bias]` per texel, row-major, row 0 at the top.
    pub texels: Vec<[f64; 2]>,
}

impl DfgTable {
    /// The `n.v` of column `i`: `(i + 0.5) / width`.
    pub fn n_dot_v(&self, i: usize) -> f64 {
        (i as f64 + 0.5) / self.width as f64
    }

    /// The perceptual roughness of row `j`: `(j + 0.5) / height`.
    pub fn roughness(&self, j: usize) -> f64 {
        (j as f64 + 0.5) / self.height as f64
    }

    /// `[scale, bias]` at column `i`, row `j`.
    pub fn at(&self, i: usize, j: usize) -> [f64; 2] {
        self.texels[j * self.width + i]
    }
}

/// The `width x height` table, rows in parallel, each row reported to
/// `progress` when done; every texel is computed on its own, so the
/// result does not depend on the thread count.
pub fn dfg_table(width: usize, height: usize, progress: &dyn Progress) -> DfgTable {
    use rayon::prelude::*;
    let rule = Rule::new(TABLE_RESOLUTION);
    let rows: Vec<Vec<[f64; 2]>> = (0..height)
        .into_par_iter()
        .map(|j| {
            let roughness = (j as f64 + 0.5) / height as f64;
            let row = (0..width)
                .map(|i| rule.dfg((i as f64 + 0.5) / width as f64, roughness))
                .collect();
            progress.advance(1);
            row
        })
        .collect();
    let texels = rows.concat();
    DfgTable {
        width,
        height,
        texels,
    }
}

/// `[scale, bias]` at one `n.v` and perceptual roughness, as the table
/// computes them.
/// `n.v` and roughness are clamped to `[1e-4, 1]`: below
/// roughness 1e-4 (`alpha = 1e-8`) the table is the mirror's, and `n.v`
/// 1e-4 is below every table's first column up to 4096 wide.
pub fn dfg(n_dot_v: f64, roughness: f64) -> [f64; 2] {
    Rule::new(TABLE_RESOLUTION).dfg(n_dot_v, roughness)
}

/// The smallest `n.v` and roughness [`dfg`] integrates at.
const MIN_ARGUMENT: f64 = 1e-4;

/// The table's resolution: 1 is the table, 2 twice the points in both
/// angles (the error check).
const TABLE_RESOLUTION: usize = 1;
/// Gauss-Legendre points per panel at resolution 1.
const POINTS: usize = 8;
/// Panel width in `y = ln tan(theta_h)` at resolution 1.
const PANEL_Y: f64 = 1.0;
/// Most geometric levels of the `phi` panels towards `phi_max`.
const MAX_PHI_LEVELS: usize = 24;
/// Levels beyond the one at `alpha`.
const LEVEL_EXTRA: usize = 1;

/// A Gauss-Legendre rule on `[0, 1]` and the panel widths of one
/// resolution.
struct Rule {
    /// `(x, w)` on `[0, 1]`.
    nodes: Vec<(f64, f64)>,
    panel_y: f64,
}

/// How a panel's end next to a break is approached: `x^2` makes the
/// `d^(3/2)` behaviour there smooth (`d^(3/2) dd = 2 x^4 dx`).
#[derive(Clone, Copy, PartialEq)]
enum Ends {
    Plain,
    Low,
    High,
    Both,
}

impl Rule {
    fn new(resolution: usize) -> Rule {
        let nodes = gauss_legendre(POINTS * resolution)
            .into_iter()
            .map(|(x, w)| ((x + 1.0) / 2.0, w / 2.0))
            .collect();
        Rule {
            nodes,
            panel_y: PANEL_Y / resolution as f64,
        }
    }

    /// `integral_a^b f`, substituted at the ends `ends` asks for.
    fn panel(&self, a: f64, b: f64, ends: Ends, mut f: impl FnMut(f64) -> [f64; 2]) -> [f64; 2] {
        let mut sum = [0.0; 2];
        for &(x, w) in &self.nodes {
            // s(x) on [0, 1] with s' vanishing at the chosen ends.
            let (s, ds) = match ends {
                Ends::Plain => (x, 1.0),
                Ends::Low => (x * x, 2.0 * x),
                Ends::High => (1.0 - (1.0 - x) * (1.0 - x), 2.0 * (1.0 - x)),
                Ends::Both => (x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x)),
            };
            let v = f(a + (b - a) * s);
            let weight = w * ds * (b - a);
            sum[0] += weight * v[0];
            sum[1] += weight * v[1];
        }
        sum
    }

    /// `integral_a^b f` on panels no wider than `panel_y`, the first
    /// substituted at `a` if `low`, the last at `b` if `high`.
    fn range(
        &self,
        a: f64,
        b: f64,
        low: bool,
        high: bool,
        mut f: impl FnMut(f64) -> [f64; 2],
    ) -> [f64; 2] {
        let mut sum = [0.0; 2];
        if b <= a {
            return sum;
        }
        let n = ((b - a) / self.panel_y).ceil().max(1.0) as usize;
        for k in 0..n {
            let lo = a + (b - a) * k as f64 / n as f64;
            let hi = a + (b - a) * (k + 1) as f64 / n as f64;
            let ends = match (low && k == 0, high && k + 1 == n) {
                (true, true) => Ends::Both,
                (true, false) => Ends::Low,
                (false, true) => Ends::High,
                (false, false) => Ends::Plain,
            };
            let v = self.panel(lo, hi, ends, &mut f);
            sum[0] += v[0];
            sum[1] += v[1];
        }
        sum
    }

    fn dfg(&self, mu: f64, roughness: f64) -> [f64; 2] {
        let mu = mu.clamp(MIN_ARGUMENT, 1.0);
        let roughness = roughness.clamp(MIN_ARGUMENT, 1.0);
        let alpha = roughness * roughness;
        let a2 = alpha * alpha;
        let sv = (1.0 - mu * mu).max(0.0).sqrt();
        let theta_v = sv.atan2(mu);
        // The breaks in T = tan(theta_h): every phi below t1, none beyond t2.
        let t1 = ((FRAC_PI_2 - theta_v) / 2.0).tan();
        let t2 = ((FRAC_PI_2 + theta_v) / 2.0).tan();
        // The integral over phi at one T, without the density.
        let over_phi = |t_h: f64| -> [f64; 2] {
            let cos_h = 1.0 / (1.0 + t_h * t_h).sqrt();
            let sin_h = t_h * cos_h;
            // n.l > 0 where cos phi > -mu (1 - T^2) / (2 T sv).
            let phi_max = if sv == 0.0 {
                if t_h < 1.0 {
                    PI
                } else {
                    0.0
                }
            } else {
                (-mu * (1.0 - t_h * t_h) / (2.0 * t_h * sv))
                    .clamp(-1.0, 1.0)
                    .acos()
            };
            if phi_max <= 0.0 {
                return [0.0; 2];
            }
            // The lowest n.l on the range (0 where the horizon cuts it):
            // V turns over where n.l falls to about alpha.
            let n_l_low = if phi_max < PI {
                0.0
            } else {
                (2.0 * cos_h * (mu * cos_h - sv * sin_h) - mu).max(0.0)
            };
            let levels = ((1.0 / alpha.max(n_l_low)).log2().ceil().max(0.0) as usize + LEVEL_EXTRA)
                .min(MAX_PHI_LEVELS);
            let integrand = |phi: f64| -> [f64; 2] {
                let v_h = sv * sin_h * phi.cos() + mu * cos_h;
                let n_l = 2.0 * cos_h * v_h - mu;
                if n_l <= 0.0 || v_h <= 0.0 {
                    return [0.0; 2];
                }
                let vis = 0.5
                    / (n_l * (mu * mu * (1.0 - a2) + a2).sqrt()
                        + mu * (n_l * n_l * (1.0 - a2) + a2).sqrt());
                let g = vis * n_l * 4.0 * v_h / cos_h;
                let fc = (1.0 - v_h).powi(5);
                [g * (1.0 - fc), g * fc]
            };
            // tau = 1 - phi / phi_max on [0, 2^-L], [2^-L, 2^-(L-1)], ... [1/2, 1].
            let mut sum = [0.0; 2];
            let mut hi = 1.0;
            for level in 0..=levels {
                let lo = if level == levels { 0.0 } else { hi / 2.0 };
                let v = self.panel(lo, hi, Ends::Plain, |tau| integrand(phi_max * (1.0 - tau)));
                sum[0] += v[0] * phi_max;
                sum[1] += v[1] * phi_max;
                hi = lo;
            }
            sum
        };
        // Below the peak (T < alpha), in the density's own CDF
        // u = q / (1 + q), q = (T / alpha)^2, where the density is 1.
        let t_a = alpha.min(t1);
        let u_a = t_a * t_a / (t_a * t_a + a2);
        let below = self.range(0.0, u_a, false, t_a == t1, |u| {
            over_phi(alpha * (u / (1.0 - u)).sqrt())
        });
        // Above it, in y = ln T, density 2 q / (1 + q)^2.
        let in_y = |y: f64| {
            let t_h = y.exp();
            let q = (t_h / alpha) * (t_h / alpha);
            let density = 2.0 * q / ((1.0 + q) * (1.0 + q));
            let v = over_phi(t_h);
            [density * v[0], density * v[1]]
        };
        let full = self.range(t_a.ln(), t1.ln(), false, true, in_y);
        let part = self.range(t1.ln(), t2.ln(), true, true, in_y);
        // Two halves of phi over the 2 pi of the density.
        [
            (below[0] + full[0] + part[0]) / PI,
            (below[1] + full[1] + part[1]) / PI,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_error() {
        let fine = Rule::new(2 * TABLE_RESOLUTION);
        let coarse = Rule::new(TABLE_RESOLUTION);
        let mut worst: f64 = 0.0;
        let mut check = |mu: f64, r: f64| {
            let (a, b) = (coarse.dfg(mu, r), fine.dfg(mu, r));
            let d = (a[0] - b[0]).abs().max((a[1] - b[1]).abs());
            worst = worst.max(d);
            assert!(
                d < DFG_STATED_ERROR,
                "n.v {mu}, roughness {r}: {a:?} vs {b:?}"
            );
        };
        let n = 32;
        for j in 0..n {
            for i in 0..n {
                check((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
            }
        }
        for (i, j) in [(0, 0), (0, 127), (127, 0), (127, 127), (1, 1)] {
            check((i as f64 + 0.5) / 128.0, (j as f64 + 0.5) / 128.0);
        }
        eprintln!("DFG table error (against twice the resolution): {worst:.2e}");
    }
}
