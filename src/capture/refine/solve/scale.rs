//! The noise levels, measured from the data after each Gauss-Newton run.
//!
//! Rules:
//! - `sigma_m`, the match noise, is the robust scale of the kept edges'
//!   match residuals: their median over the Rayleigh median `sqrt(2 ln
//!   2)` (a residual is a 2-D error across the bearing). Before the first
//!   run it is read under each edge's own rotation.
//! - `sigma_n`, the IMU noise, is a variance component (Foerstner 1979):
//!   the IMU terms' whitened squared residuals over their redundancy,
//!   which per cluster is `tr(N_c^-1 I_c)` for its frames' image
//!   information `I_c` and `N_c = I_c + C_c^-1 / sigma_n^2` (per frame
//!   `tr(I_k (I_k + I / sigma_n^2)^-1)` when the priors are independent),
//!   less 3 per matched set of frames (its rotation as a whole is the
//!   IMU's to fix; 1, its yaw, when gravity terms fix its tilt) and 3 for
//!   the drift. `I_k` holds the frame's gravity term too. So a noisy IMU
//!   (large residuals) gives way to the images, and an exact one
//!   (residuals as small as the images' own error) keeps the frames where
//!   it put them.
//! - `sigma_g`, the accelerometer's noise as a measurement of up, is the
//!   robust scale of the gravity residuals of the frames in matched sets,
//!   as `sigma_m` is of the matches: their median over the Rayleigh
//!   median. Within a set the images fix how the frames turn from one to
//!   another, so what the set's readings disagree on is their own error
//!   (the readings' noise and the device's acceleration); a frame alone
//!   shares its residual with its IMU term and is not counted. The median
//!   ignores the few frames read in a sharp turn, which Huber's weight
//!   then discounts.

use super::system::{Gauss, Info, State};
use super::NOISE_FLOOR;
use crate::capture::refine::correlation::invert_spd;
use crate::capture::refine::matching::Edge;
use glam::DVec3;

/// The Rayleigh median over its scale, `sqrt(2 ln 2)`.
const RAYLEIGH_MEDIAN: f64 = 1.177_410_022_515_474_7;

/// The match noise under each edge's own rotation: the starting `sigma_m`.
pub(super) fn own_scale(edges: &[Edge]) -> f64 {
    let mut r: Vec<f64> = edges
        .iter()
        .flat_map(|e| e.matches.iter().map(|m| (e.rotation * m.a - m.b).length()))
        .collect();
    median(&mut r).map_or(1e-3, |m| (m / RAYLEIGH_MEDIAN).max(NOISE_FLOOR))
}

pub(super) fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// The robust scale of the kept edges' match residuals.
pub(super) fn match_scale(edges: &[Edge], kept: &[bool], s: &State) -> Option<f64> {
    let mut r: Vec<f64> = edges
        .iter()
        .zip(kept)
        .filter(|(_, &k)| k)
        .flat_map(|(e, _)| {
            let (ri, rj) = (s.q[e.i], s.q[e.j]);
            e.matches
                .iter()
                .map(move |m| (ri * m.a - rj * m.b).length())
        })
        .collect();
    median(&mut r).map(|m| m / RAYLEIGH_MEDIAN)
}

/// The IMU's variance component (module rules) and its redundancy, or
/// `None` when the redundancy is too small to say. The squared residuals
/// are whitened cluster by cluster, `e_c^T C_c^-1 e_c`, and a cluster's
/// redundancy is `tr(N_c^-1 I_c)` for its frames' image information `I_c`
/// (block diagonal) and `N_c = I_c + C_c^-1 / sigma_n^2`: per frame
/// `tr(I_k (I_k + I / sigma_n^2)^-1)` when the priors are independent.
pub(super) fn imu_scale(
    g: &Gauss,
    s: &State,
    info: &Info,
    sets: &[Option<usize>],
) -> Option<(f64, f64)> {
    let omega = 1.0 / (g.sigma_n * g.sigma_n);
    let (mut sum, mut redundancy) = (0.0, 0.0);
    for (frames, cinfo) in g.corr.clusters() {
        let m = frames.len();
        let e: Vec<DVec3> = frames.iter().map(|&k| g.imu_residual(s, k)).collect();
        for a in 0..m {
            for b in 0..m {
                sum += cinfo[a * m + b] * e[a].dot(e[b]);
            }
        }
        // N_c, 3m x 3m, row-major.
        let d = 3 * m;
        let mut normal = vec![0.0; d * d];
        for a in 0..m {
            let img = info.image[frames[a]];
            for r in 0..3 {
                for c in 0..3 {
                    normal[(3 * a + r) * d + 3 * a + c] += img.col(c)[r];
                }
            }
            for b in 0..m {
                for r in 0..3 {
                    normal[(3 * a + r) * d + 3 * b + r] += omega * cinfo[a * m + b];
                }
            }
        }
        let inverse = invert_spd(&normal, d);
        // tr(N^-1 I_c): I_c is block diagonal.
        for a in 0..m {
            let img = info.image[frames[a]];
            for r in 0..3 {
                for c in 0..3 {
                    redundancy += inverse[(3 * a + r) * d + 3 * a + c] * img.col(r)[c];
                }
            }
        }
    }
    let count = sets.iter().flatten().max().map_or(0, |m| m + 1);
    let mut tilted = vec![false; count];
    for (k, set) in sets.iter().enumerate() {
        if let (Some(m), Some(Some(_))) = (set, g.ups.get(k)) {
            tilted[*m] = true;
        }
    }
    redundancy -= tilted
        .iter()
        .map(|&t| if t { 1.0 } else { 3.0 })
        .sum::<f64>();
    if g.drift {
        redundancy -= 3.0;
    }
    (redundancy >= 1.0).then(|| ((sum / redundancy).sqrt(), redundancy))
}

/// The gravity terms' robust scale (module rules), or `None` when no
/// frame of a matched set has one.
pub(super) fn gravity_scale(g: &Gauss, s: &State, sets: &[Option<usize>]) -> Option<f64> {
    let mut r: Vec<f64> = (0..g.priors.len())
        .filter(|&k| sets[k].is_some())
        .filter_map(|k| g.gravity_residual(s, k))
        .map(|r| r.length())
        .collect();
    median(&mut r).map(|m| m / RAYLEIGH_MEDIAN)
}
