//! Error metrics of a candidate map against a reference (THEORY.md
//! section 8), in `f64`, every texel weighted by its exact solid angle so
//! that an equirect map's poles count for what they cover, not double.
//!
//! With `x` the candidate, `y` the reference, `dw_t` the solid angle of
//! reference texel `t` and channels `c` pooled:
//!
//! - `rmse = sqrt(sum_t dw_t sum_c (x - y)^2 / (C 4 pi))`
//! - `rel_rmse = sqrt(sum_t dw_t sum_c (x - y)^2 / sum_t dw_t sum_c y^2)`
//! - `bias = sum_t dw_t sum_c (x - y) / (C 4 pi)` (mean signed error)
//! - `max_abs = max |x - y|`,
//!   `max_rel = max |x - y| / max(|y|, floor)` with the floor
//!   [`MAX_REL_FLOOR`] times the reference's mean, so that black texels do
//!   not make it infinite
//! - `psnr_db`: on Reinhard-tone-mapped values `v / (1 + v)` (peak 1),
//!   `10 log10(1 / mse)`; `psnr_log_db`: on `ln(1 + v)`, peak
//!   `ln(1 + max y)`. Both `None` when the maps are identical (infinite).
//!
//! The candidate is looked up bilinearly at the reference's texel centres
//! when the grids differ.
//!
//! It sits with the map types, below both users: `compare` reports it,
//! and the prefilter's reduced method checks a level against the accurate
//! map with it (a check that must measure exactly what `compare` would).

use super::EnvMap;

/// Rec. 709 luminance weights of R, G, B.
pub const LUMINANCE_WEIGHTS: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// `max_rel` divides by at least this fraction of the reference's mean.
pub const MAX_REL_FLOOR: f64 = 0.01;

/// The metrics of one comparison, over some set of channels.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metrics {
    /// Root mean square error.
    pub rmse: f64,
    /// RMSE relative to the reference's root mean square.
    pub rel_rmse: f64,
    /// Mean signed error (candidate minus reference).
    pub bias: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// Largest relative error, with the floor [`MAX_REL_FLOOR`].
    pub max_rel: f64,
    /// PSNR of Reinhard-tone-mapped values, `None` for identical maps.
    pub psnr_db: Option<f64>,
    /// PSNR of `ln(1 + v)`, `None` for identical maps.
    pub psnr_log_db: Option<f64>,
}

/// Metrics pooled over R, G, B, per channel, and on luminance.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Comparison {
    /// The three channels pooled.
    pub pooled: Metrics,
    /// Each channel alone.
    pub channels: [Metrics; 3],
    /// Rec. 709 luminance.
    pub luminance: Metrics,
}

/// Weighted sums from which [`Metrics`] follow.
#[derive(Default)]
struct Sums {
    weight: f64,
    sq_err: f64,
    sq_ref: f64,
    err: f64,
    ref_sum: f64,
    max_abs: f64,
    sq_tone: f64,
    sq_log: f64,
    max_ref: f64,
}

/// Where each value feeds: R, G, B into their own sums and the pooled one
/// (3), luminance into its own (4).
const SLOTS: [&[usize]; 4] = [&[0, 3], &[1, 3], &[2, 3], &[4]];

fn tone(v: f64) -> f64 {
    let v = v.max(0.0);
    v / (1.0 + v)
}

fn log1(v: f64) -> f64 {
    v.max(0.0).ln_1p()
}

/// Compares `candidate` with `reference`.
pub fn compare_maps(reference: &EnvMap, candidate: &EnvMap) -> Comparison {
    let grid = reference.grid();
    let resampled;
    let cand = if candidate.grid() == grid {
        candidate
    } else {
        resampled = EnvMap::from_fn(grid, |d| candidate.sample(d));
        &resampled
    };
    let mut sums: [Sums; 5] = Default::default();
    let values = |t: usize| {
        let (x, y) = (cand.texels()[t], reference.texels()[t]);
        let x = [x[0] as f64, x[1] as f64, x[2] as f64];
        let y = [y[0] as f64, y[1] as f64, y[2] as f64];
        let lum = |v: [f64; 3]| (0..3).map(|c| LUMINANCE_WEIGHTS[c] * v[c]).sum::<f64>();
        (x, y, lum(x), lum(y))
    };
    for t in 0..grid.len() {
        let dw = grid.texel_solid_angle(t);
        let (x, y, lx, ly) = values(t);
        for (k, (xv, yv)) in [(x[0], y[0]), (x[1], y[1]), (x[2], y[2]), (lx, ly)]
            .into_iter()
            .enumerate()
        {
            for &s in SLOTS[k] {
                let acc = &mut sums[s];
                let d = xv - yv;
                acc.weight += dw;
                acc.sq_err += dw * d * d;
                acc.sq_ref += dw * yv * yv;
                acc.err += dw * d;
                acc.ref_sum += dw * yv;
                acc.max_abs = acc.max_abs.max(d.abs());
                acc.sq_tone += dw * (tone(xv) - tone(yv)).powi(2);
                acc.sq_log += dw * (log1(xv) - log1(yv)).powi(2);
                acc.max_ref = acc.max_ref.max(yv);
            }
        }
    }
    // max_rel needs the mean first: a second pass.
    let floors: Vec<f64> = sums
        .iter()
        .map(|s| MAX_REL_FLOOR * (s.ref_sum / s.weight).abs())
        .collect();
    let mut max_rel = [0.0f64; 5];
    for t in 0..grid.len() {
        let (x, y, lx, ly) = values(t);
        for (k, (xv, yv)) in [(x[0], y[0]), (x[1], y[1]), (x[2], y[2]), (lx, ly)]
            .into_iter()
            .enumerate()
        {
            for &s in SLOTS[k] {
                let rel = (xv - yv).abs() / yv.abs().max(floors[s]).max(f64::MIN_POSITIVE);
                max_rel[s] = max_rel[s].max(rel);
            }
        }
    }
    let metrics = |s: usize| {
        let acc = &sums[s];
        let psnr = |mse: f64, peak: f64| (mse > 0.0).then(|| 10.0 * (peak * peak / mse).log10());
        Metrics {
            rmse: (acc.sq_err / acc.weight).sqrt(),
            rel_rmse: if acc.sq_ref > 0.0 {
                (acc.sq_err / acc.sq_ref).sqrt()
            } else if acc.sq_err == 0.0 {
                0.0
            } else {
                f64::INFINITY
            },
            bias: acc.err / acc.weight,
            max_abs: acc.max_abs,
            max_rel: max_rel[s],
            psnr_db: psnr(acc.sq_tone / acc.weight, 1.0),
            psnr_log_db: psnr(
                acc.sq_log / acc.weight,
                log1(acc.max_ref).max(f64::MIN_POSITIVE),
            ),
        }
    };
    Comparison {
        pooled: metrics(3),
        channels: [metrics(0), metrics(1), metrics(2)],
        luminance: metrics(4),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envmap::Grid;
    use std::f64::consts::PI;

    #[test]
    fn ten_percent_brighter_is_ten_percent_off() {
        // x = 1.1 y everywhere: sum dw (0.1 y)^2 / sum dw y^2 = 0.01 exactly.
        let y = EnvMap::constant(Grid::equirect(8), [1.0, 1.0, 1.0]);
        let x = EnvMap::constant(Grid::equirect(8), [1.1, 1.1, 1.1]);
        let c = compare_maps(&y, &x);
        assert!(
            (c.pooled.rel_rmse - 0.1).abs() < 1e-6,
            "{}",
            c.pooled.rel_rmse
        );
        assert!((c.pooled.bias - 0.1).abs() < 1e-6);
        assert!((c.luminance.rel_rmse - 0.1).abs() < 1e-6);
        assert!((c.pooled.max_rel - 0.1).abs() < 1e-6);
    }

    #[test]
    fn a_difference_in_the_top_row_counts_by_its_solid_angle() {
        // Only row 0 of an 8 x 4 map differs, by 1 in every channel: the
        // mean square error is (row 0's solid angle) / 4 pi, with row 0's
        // band 2 pi (1 - cos(pi / 4)).
        let y = EnvMap::constant(Grid::equirect(4), [1.0, 1.0, 1.0]);
        let mut x = y.clone();
        for texel in &mut x.texels_mut()[..8] {
            *texel = [2.0, 2.0, 2.0];
        }
        let c = compare_maps(&y, &x);
        let band = 2.0 * PI * (1.0 - (PI / 4.0).cos());
        assert!((c.pooled.rmse - (band / (4.0 * PI)).sqrt()).abs() < 1e-12);
        // Unweighted it would be sqrt(1/4) = 0.5; weighted 0.383.
        assert!((c.pooled.rmse - 0.5).abs() > 0.1);
    }

    #[test]
    fn identical_maps() {
        let y = EnvMap::from_fn(Grid::Cube { size: 3 }, |d| [d.x as f32 + 2.0, 1.0, 0.5]);
        let c = compare_maps(&y, &y);
        assert_eq!(
            (c.pooled.rmse, c.pooled.rel_rmse, c.pooled.max_rel),
            (0.0, 0.0, 0.0)
        );
        assert_eq!((c.pooled.psnr_db, c.pooled.psnr_log_db), (None, None));
    }
}
