//! The camera-IMU clock offset, found from the frames themselves (issue
//! 24; docs/capture.md, "The clock offset").
//!
//! A frame stamped `t` was taken at IMU time `t + delta`. A wrong `delta`
//! places each frame where the log was `delta - delta_true` seconds away
//! from it: a frame taken while still is placed right anyway, one taken
//! while turning at `w` is placed about `w (delta - delta_true)` off, so
//! the frames taken while turning carry the offset and the features,
//! which place the frames relative to each other whatever the clock,
//! measure it.
//!
//! Rules:
//! - **The data**: the refined orientation `q_k` of every frame that a
//!   kept edge links to another (its matched set `s_k`), from a refinement
//!   run at some offset.
//! - **The cost** of an offset `delta`: `C(delta) = sum_k |r_k(delta) -
//!   g_{s_k} - w tau_k|^2`, `r_k` the rotation vector (world frame) of
//!   `q_k P_k(delta)^-1`, `P_k(delta)` the log at the frame's IMU time
//!   `t_k + delta` smoothed as refinement's priors are
//!   ([`ImuLog::smoothed_at`]). The raw
//!   slerp of the two samples around it would be unbiased at the corners
//!   of the motion, but its white noise changes wholly from one sample
//!   interval to the next, and a cost made of it is jagged at every 10 ms
//!   with valleys as deep as the offset's (a 30 degree a second sweep at
//!   0.5 degrees of noise: estimates 86 ms off); the straight-line fit
//!   over 0.1 s divides the noise by about 3.3 and is exact for a steady
//!   turn (a wider one rounds the corners more and did worse). `g_s` one
//!   rotation per matched set (the set's world frame, which the images
//!   cannot fix) and `w` the IMU's drift rate when the refinement kept its
//!   drift model (`tau_k` the time since the log's first sample), both
//!   fitted in closed form for each `delta`. Nothing is linearised in
//!   `delta`: `P_k` is the log's own orientation at the shifted time.
//! - **A gyroscope's log** (integrated rates, refinement's
//!   [`super::Priors::Gyroscope`]) has no white noise to smooth and errs
//!   as a walk, strongly correlated from frame to frame (its bias
//!   estimate's error a ramp over the whole log): `P_k` is its slerp, and
//!   the cost is `sum_c e_c^T C_c^-1 e_c` over the clusters of the walk's
//!   covariance ([`PriorCorrelation::random_walk`], at the starting
//!   offset), `g_s` and `w` fitted by generalised least squares. Counted
//!   unweighted, the walk's slow errors trade against the offset: on a
//!   320 x 240 bracket sweep at 0.5 degrees a second of rate noise,
//!   estimates 8 ms off. The stretch rule below is the same; the reported
//!   RMS is of the plain residual angles.
//! - **The search**: every [`GRID_STEP_S`] within [`SEARCH_S`] of the
//!   starting offset that keeps every frame of the capture (linked or
//!   not) inside the log.
//! - **The estimate** is the middle of the stretch of offsets the data
//!   cannot tell from the best: around the minimum, those whose cost is
//!   within one standard deviation of a chi-square cost, `sigma^2 sqrt(2
//!   dof)`, of it (`sigma^2 = C_min / dof`, `dof = 3 n - p`, `n` frames,
//!   `p` the fitted numbers: 3 per set, 3 for the drift, 1 for `delta`).
//!   One rule for both shapes the cost takes: frames taken while turning
//!   give a parabola, whose stretch is centred on its vertex whatever the
//!   samples' noise does to the minimum itself; frames taken still fit
//!   every offset that keeps them inside their still interval alike, and
//!   the estimate is that interval's middle rather than wherever the noise
//!   put the minimum.
//!   A stretch that reaches the end of the search says the offset is not
//!   determined.
//! - **The coarse search** ([`coarse`]) comes first, before any
//!   refinement: refinement searches [`super::SEARCH_DEG`] around the
//!   IMU's placement, and a clock 0.2 s off on a 30 degree a second sweep
//!   places frames 6 degrees off, so the only frames whose placement
//!   depends on the offset (those where the motion changes direction: a
//!   steady turn fits any offset, a wrong one only turning the whole ring)
//!   match nothing and the estimate above cannot see it. So the offsets
//!   are walked instead: every [`COARSE_STEP_S`] within [`SEARCH_S`] of
//!   the start (inside the log), each pair whose predicted rotation
//!   `P_j(delta)^-1 P_i(delta)` turns by more than the search over them
//!   (an informative pair: it leaves the search around its start's
//!   prediction somewhere, and its frames are stamped within
//!   [`COARSE_GAP_S`] of each other, so that the IMU's drift between them,
//!   which no model removes here, is a small part of what they measure: a
//!   pair across two passes of a ring 10 s apart carries up to a degree of
//!   drift, and on one 640 x 480 sweep such pairs put the coarse offset
//!   75 ms off; at most [`COARSE_PAIRS`], the most textured:
//!   the smaller corner count of the two frames, ties in pair order) is
//!   matched again wherever the prediction has moved more than half the
//!   search since it was last matched, and keeps the rotation its best
//!   match (most inliers) measured. The coarse offset minimises `sum_p
//!   min(angle(R_p, P_j(delta)^-1 P_i(delta)), search)^2` over the pairs
//!   that matched (a pair's measured rotation against its prediction,
//!   truncated at the search so that a false match costs the same
//!   everywhere; the least-cost run nearest the start when several tie).
//!   Counting inliers instead was tried and missed by up to 70 ms: a
//!   pair matches anywhere its prediction is within the search, 50 ms
//!   either side at 30 degrees a second, so the counts are flat there.
//!   The frames are placed at the coarse offset, refined and estimated
//!   as above. It keeps the start when no pair is informative (nothing in
//!   the capture depends on the offset at this scale) or none matched at
//!   any offset.

use super::correlation::{invert_spd, PriorCorrelation};
use super::features::{outside_mask, Prepared};
use super::matching::{candidate_pairs, match_pair};
use super::SEARCH_DEG;
use crate::capture::camera::Camera;
use crate::capture::clip::Clip;
use crate::capture::orientation::{angle_between_deg, prior_half_s, ImuLog, SMOOTH_HALF_S};
use crate::capture::response::InverseResponse;
use crate::capture::Frame;
use glam::{DQuat, DVec3};
use rayon::prelude::*;
use std::collections::BTreeSet;

/// How far from the starting offset the search reaches, seconds.
pub const SEARCH_S: f64 = 0.5;
/// The grid's step, seconds.
pub const GRID_STEP_S: f64 = 0.001;
/// A frame counts as taken while turning when the log turns faster than
/// this over the [`TURNING_WINDOW_S`] around it, degrees per second (for
/// the report; above the 4.2 degrees a second a still log of 0.3 degrees
/// of white noise shows over that window).
pub const TURNING_DEG_S: f64 = 5.0;
/// The window the turning rate is measured over, seconds.
pub const TURNING_WINDOW_S: f64 = 0.1;

/// The coarse search's step, seconds (module rules).
pub const COARSE_STEP_S: f64 = 0.005;
/// At most this many informative pairs are matched along the offsets.
pub const COARSE_PAIRS: usize = 32;
/// Only pairs of frames stamped at most this far apart are informative
/// (module rules), seconds.
pub const COARSE_GAP_S: f64 = 2.0;

/// The clock offset found (module rules).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockOffset {
    /// The estimate, seconds.
    pub offset_s: f64,
    /// The offsets the data cannot tell from the best (module rules),
    /// seconds.
    pub interval_s: (f64, f64),
    /// Whether the interval lies inside the search (the offset is
    /// determined).
    pub determined: bool,
    /// Frames used (linked ones).
    pub frames: usize,
    /// Of those, taken while turning ([`TURNING_DEG_S`]).
    pub turning: usize,
    /// RMS of the residual angles at the estimate, degrees.
    pub rms_deg: f64,
    /// The same at the starting offset, degrees.
    pub rms_start_deg: f64,
}

/// One frame as the estimate takes it.
#[derive(Clone, Copy, Debug)]
pub struct ClockFrame {
    /// Its stamp, seconds on the frames' clock.
    pub stamp: f64,
    /// Its refined orientation.
    pub q: DQuat,
    /// Its matched set.
    pub set: usize,
}

/// The rotation vector of `q`, on the short arc.
fn rotvec(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    q.normalize().to_scaled_axis()
}

/// The log's orientation used for a frame at IMU time `t` (module
/// rules), smoothed over `half` seconds either side; `None` outside the
/// log.
fn prior(log: &ImuLog, t: f64, half: f64) -> Option<DQuat> {
    log.smoothed_at(t, half).ok()
}

/// How the priors' errors are weighed in the cost (module rules).
enum Weighing {
    /// Unweighted, the log smoothed as refinement's priors are.
    White,
    /// By the inverse of a gyroscope's walk covariance, the log's slerp.
    Walk(PriorCorrelation),
}

/// `C(delta)` (module rules) and the plain sum of the squared residual
/// angles there, `None` where a frame cannot be placed.
fn cost(
    log: &ImuLog,
    frames: &[ClockFrame],
    sets: usize,
    drift: bool,
    delta: f64,
    weighing: &Weighing,
) -> Option<(f64, f64)> {
    let half = prior_half_s(matches!(weighing, Weighing::Walk(_)));
    let t0 = log.times()[0];
    let mut r = Vec::with_capacity(frames.len());
    for f in frames {
        r.push(rotvec(f.q * prior(log, f.stamp + delta, half)?.inverse()));
    }
    let tau: Vec<f64> = frames.iter().map(|f| f.stamp + delta - t0).collect();
    if let Weighing::Walk(corr) = weighing {
        return Some(walk_cost(corr, frames, &r, &tau, sets, drift));
    }
    let mut count = vec![0.0; sets];
    let mut mean_r = vec![DVec3::ZERO; sets];
    let mut mean_t = vec![0.0; sets];
    for (k, f) in frames.iter().enumerate() {
        count[f.set] += 1.0;
        mean_r[f.set] += r[k];
        mean_t[f.set] += tau[k];
    }
    for s in 0..sets {
        if count[s] > 0.0 {
            mean_r[s] /= count[s];
            mean_t[s] /= count[s];
        }
    }
    let w = if drift {
        let (mut num, mut den) = (DVec3::ZERO, 0.0);
        for (k, f) in frames.iter().enumerate() {
            let dt = tau[k] - mean_t[f.set];
            num += (r[k] - mean_r[f.set]) * dt;
            den += dt * dt;
        }
        if den > 0.0 {
            num / den
        } else {
            DVec3::ZERO
        }
    } else {
        DVec3::ZERO
    };
    let c = frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let g = mean_r[f.set] - w * mean_t[f.set];
            (r[k] - g - w * tau[k]).length_squared()
        })
        .sum();
    Some((c, c))
}

/// The walk's cost: `e^T C^-1 e` over each cluster of the priors'
/// correlation (each axis alike), the sets' rotations and the drift
/// fitted by generalised least squares; and the plain sum of squares of
/// the same residuals.
fn walk_cost(
    corr: &PriorCorrelation,
    frames: &[ClockFrame],
    r: &[DVec3],
    tau: &[f64],
    sets: usize,
    drift: bool,
) -> (f64, f64) {
    let p = sets + usize::from(drift);
    // Each frame's row of the design: its set's rotation, and the drift.
    let rows: Vec<Vec<f64>> = (0..frames.len())
        .map(|k| {
            let mut x = vec![0.0; p];
            x[frames[k].set] = 1.0;
            if drift {
                x[sets] = tau[k];
            }
            x
        })
        .collect();
    let (mut a, mut b) = (vec![0.0; p * p], vec![DVec3::ZERO; p]);
    for (fr, info) in corr.clusters() {
        let m = fr.len();
        for i in 0..m {
            let xi = &rows[fr[i]];
            for j in 0..m {
                let l = info[i * m + j];
                let xj = &rows[fr[j]];
                for u in 0..p {
                    if xi[u] == 0.0 {
                        continue;
                    }
                    for v in 0..p {
                        a[u * p + v] += l * xi[u] * xj[v];
                    }
                    b[u] += r[fr[j]] * (l * xi[u]);
                }
            }
        }
    }
    let inv = invert_spd(&a, p);
    let theta: Vec<DVec3> = (0..p)
        .map(|u| (0..p).map(|v| b[v] * inv[u * p + v]).sum())
        .collect();
    let e: Vec<DVec3> = (0..frames.len())
        .map(|k| r[k] - (0..p).map(|u| theta[u] * rows[k][u]).sum::<DVec3>())
        .collect();
    let mut c = 0.0;
    for (fr, info) in corr.clusters() {
        let m = fr.len();
        for i in 0..m {
            for j in 0..m {
                c += info[i * m + j] * e[fr[i]].dot(e[fr[j]]);
            }
        }
    }
    (c, e.iter().map(|v| v.length_squared()).sum())
}

/// The clock offset that best places `frames` (module rules), searched
/// around `start` within `allowed` (the offsets that keep every frame of
/// the capture, linked or not, inside the log); `None` with too few
/// frames to measure it.
pub fn estimate(
    log: &ImuLog,
    frames: &[ClockFrame],
    drift: bool,
    walk: Option<usize>,
    start: f64,
    allowed: (f64, f64),
) -> Option<ClockOffset> {
    let sets = frames.iter().map(|f| f.set + 1).max().unwrap_or(0);
    let weighing = match walk {
        None => Weighing::White,
        Some(still) => {
            let mut weights = Vec::with_capacity(frames.len());
            for f in frames {
                weights.push(log.smoothed_weights(f.stamp + start, 0.0).ok()?);
            }
            let times: Vec<f64> = frames.iter().map(|f| f.stamp).collect();
            Weighing::Walk(PriorCorrelation::random_walk(&weights, &times, still))
        }
    };
    let used = frames.len() as f64;
    let fitted = 3.0 * sets as f64 + if drift { 3.0 } else { 0.0 } + 1.0;
    let dof = 3.0 * used - fitted;
    if dof < 1.0 || log.times().len() < 2 {
        return None;
    }
    let steps = (SEARCH_S / GRID_STEP_S).round() as i64;
    let grid: Vec<(f64, f64)> = (-steps..=steps)
        .map(|j| start + j as f64 * GRID_STEP_S)
        .filter(|d| (allowed.0..=allowed.1).contains(d))
        .filter_map(|d| cost(log, frames, sets, drift, d, &weighing).map(|c| (d, c.0)))
        .collect();
    let (best, c_min) = grid
        .iter()
        .enumerate()
        .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
        .map(|(k, &(_, c))| (k, c))?;
    let sigma2 = c_min / dof;
    // (Plus 1e-10 radians a frame: an exact log's cost is rounding.)
    let within = |c: f64| c <= c_min + sigma2 * (2.0 * dof).sqrt() + 1e-20 * used;
    let (mut a, mut b) = (best, best);
    while a > 0 && within(grid[a - 1].1) {
        a -= 1;
    }
    while b + 1 < grid.len() && within(grid[b + 1].1) {
        b += 1;
    }
    let offset_s = 0.5 * (grid[a].0 + grid[b].0);
    let determined = a > 0 && b + 1 < grid.len();
    let plain = |d: f64| cost(log, frames, sets, drift, d, &weighing).map(|c| c.1);
    let c_at = plain(offset_s).unwrap_or(c_min);
    let rms = |c: f64| (c / used).sqrt().to_degrees();
    let c_start = plain(start).unwrap_or(f64::NAN);
    let turning = frames
        .iter()
        .filter(|f| {
            let t = f.stamp + offset_s;
            let h = 0.5 * TURNING_WINDOW_S;
            let inside = |t: f64| t.clamp(log.times()[0], log.times()[log.times().len() - 1]);
            match (
                prior(log, inside(t - h), SMOOTH_HALF_S),
                prior(log, inside(t + h), SMOOTH_HALF_S),
            ) {
                (Some(p), Some(q)) => {
                    crate::capture::orientation::angle_between_deg(p, q) / (2.0 * h) > TURNING_DEG_S
                }
                _ => false,
            }
        })
        .count();
    Some(ClockOffset {
        offset_s,
        interval_s: (grid[a].0, grid[b].0),
        determined,
        frames: frames.len(),
        turning,
        rms_deg: rms(c_at),
        rms_start_deg: rms(c_start),
    })
}

/// One frame as the coarse search takes it.
#[derive(Clone, Copy, Debug)]
pub struct CoarseFrame<'a> {
    /// The codes.
    pub frame: &'a Frame,
    /// Its stamp, seconds on the frames' clock.
    pub stamp: f64,
    /// Its green channel's noise, codes.
    pub noise: f64,
}

/// What the coarse search found (module rules).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoarseOffset {
    /// The coarse offset, seconds (the start when nothing was measured).
    pub offset_s: f64,
    /// The run of least-cost offsets, seconds.
    pub interval_s: (f64, f64),
    /// Informative pairs matched along the offsets.
    pub pairs: usize,
    /// Of those, pairs that matched at some offset.
    pub matched: usize,
    /// RMS angle between the matched pairs' measured rotations and their
    /// predictions at the estimate, degrees.
    pub rms_deg: f64,
    /// Pair matchings run.
    pub matchings: usize,
}

/// The pairs of the capture under any of the placements `priors` (one
/// per offset) whose predicted rotation leaves the search around its
/// prediction at offset `reference` (the start), with that rotation at
/// every offset (module rules).
fn informative(
    priors: &[Vec<DQuat>],
    stamps: &[f64],
    reference: usize,
    camera: &Camera,
) -> Vec<((usize, usize), Vec<DQuat>)> {
    let mut pairs = BTreeSet::new();
    for q in priors {
        pairs.extend(candidate_pairs(q, camera));
    }
    pairs
        .into_iter()
        .filter(|&(i, j)| (stamps[i] - stamps[j]).abs() <= COARSE_GAP_S)
        .filter_map(|(i, j)| {
            let r: Vec<DQuat> = priors
                .iter()
                .map(|q| (q[j].inverse() * q[i]).normalize())
                .collect();
            let turn = r
                .iter()
                .map(|&x| angle_between_deg(x, r[reference]))
                .fold(0.0, f64::max);
            (turn > SEARCH_DEG).then_some(((i, j), r))
        })
        .collect()
}

/// The coarse clock offset (module rules), walked within [`SEARCH_S`] of
/// `start` inside `allowed`; `None` when the grid has fewer than two
/// offsets.
pub fn coarse(
    frames: &[CoarseFrame],
    log: &ImuLog,
    camera: &Camera,
    response: &InverseResponse,
    clip: &Clip,
    start: f64,
    allowed: (f64, f64),
) -> Option<CoarseOffset> {
    let steps = (SEARCH_S / COARSE_STEP_S).round() as i64;
    let mut grid = Vec::new();
    let mut priors = Vec::new();
    for g in -steps..=steps {
        let d = start + g as f64 * COARSE_STEP_S;
        if !(allowed.0..=allowed.1).contains(&d) {
            continue;
        }
        let q: Option<Vec<DQuat>> = frames
            .iter()
            .map(|f| prior(log, f.stamp + d, SMOOTH_HALF_S))
            .collect();
        if let Some(q) = q {
            grid.push(d);
            priors.push(q);
        }
    }
    if grid.len() < 2 {
        return None;
    }
    let nothing = CoarseOffset {
        offset_s: start,
        interval_s: (start, start),
        pairs: 0,
        matched: 0,
        rms_deg: 0.0,
        matchings: 0,
    };
    let reference = (0..grid.len())
        .min_by(|&a, &b| (grid[a] - start).abs().total_cmp(&(grid[b] - start).abs()))
        .expect("a grid");
    let stamps: Vec<f64> = frames.iter().map(|f| f.stamp).collect();
    let mut pairs = informative(&priors, &stamps, reference, camera);
    if pairs.is_empty() {
        return Some(nothing);
    }
    let outside = outside_mask(camera);
    let used: BTreeSet<usize> = pairs.iter().flat_map(|&((i, j), _)| [i, j]).collect();
    let used: Vec<usize> = used.into_iter().collect();
    let prepared: Vec<(usize, Prepared)> = used
        .par_iter()
        .map(|&k| {
            let f = &frames[k];
            (
                k,
                Prepared::new(f.frame, outside.as_deref(), response, clip, f.noise),
            )
        })
        .collect();
    let prepared_of = |k: usize| &prepared[used.binary_search(&k).expect("a used frame")].1;
    let corners = |(i, j): (usize, usize)| {
        prepared_of(i)
            .corners
            .len()
            .min(prepared_of(j).corners.len())
    };
    // Most textured first; the sort is stable, so ties stay in pair order.
    pairs.sort_by_key(|&(p, _)| std::cmp::Reverse(corners(p)));
    pairs.truncate(COARSE_PAIRS);
    let focal = camera.fx.max(camera.fy);
    let search = ((SEARCH_DEG.to_radians() * focal).ceil() as usize).max(2);
    // Per pair, the rotation its best match (most inliers) measured.
    let walked: Vec<(Option<(DQuat, usize)>, usize)> = pairs
        .par_iter()
        .map(|&((i, j), ref r)| {
            let mut best: Option<(DQuat, usize)> = None;
            let mut last: Option<DQuat> = None;
            let mut runs = 0;
            for &rg in r {
                if last.is_some_and(|tried| angle_between_deg(tried, rg) <= 0.5 * SEARCH_DEG) {
                    continue;
                }
                runs += 1;
                last = Some(rg);
                if let Some(e) =
                    match_pair((i, prepared_of(i)), (j, prepared_of(j)), rg, camera, search)
                {
                    if best.is_none_or(|(_, n)| e.matches.len() > n) {
                        best = Some((e.rotation, e.matches.len()));
                    }
                }
            }
            (best, runs)
        })
        .collect();
    let matchings = walked.iter().map(|(_, r)| r).sum();
    let measured: Vec<(usize, DQuat)> = walked
        .iter()
        .enumerate()
        .filter_map(|(p, (b, _))| b.map(|(r, _)| (p, r)))
        .collect();
    if measured.is_empty() {
        return Some(CoarseOffset {
            pairs: pairs.len(),
            matchings,
            ..nothing
        });
    }
    let pairs = &pairs;
    let angles = |g: usize| {
        measured
            .iter()
            .map(move |&(p, r)| angle_between_deg(r, pairs[p].1[g]))
    };
    let cost: Vec<f64> = (0..grid.len())
        .map(|g| angles(g).map(|a| a.min(SEARCH_DEG).powi(2)).sum())
        .collect();
    let best = cost.iter().copied().fold(f64::INFINITY, f64::min);
    // The runs of least-cost offsets; the one whose middle is nearest the
    // start (the first of two as near).
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for (g, &c) in cost.iter().enumerate() {
        if c == best {
            match runs.last_mut() {
                Some(run) if run.1 + 1 == g => run.1 = g,
                _ => runs.push((g, g)),
            }
        }
    }
    let middle = |&(a, b): &(usize, usize)| 0.5 * (grid[a] + grid[b]);
    let run = runs
        .iter()
        .min_by(|x, y| {
            (middle(x) - start)
                .abs()
                .total_cmp(&(middle(y) - start).abs())
        })
        .expect("a least cost");
    let at = (run.0 + run.1) / 2;
    let rms = (angles(at).map(|a| a * a).sum::<f64>() / measured.len() as f64).sqrt();
    Some(CoarseOffset {
        offset_s: middle(run),
        interval_s: (grid[run.0], grid[run.1]),
        pairs: pairs.len(),
        matched: measured.len(),
        rms_deg: rms,
        matchings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The coarse search's informative pairs on paper: a log turning at
    /// 30 degrees a second about +Y until 1 s, then about +X. Frames
    /// stamped 0.0 and 0.3 s stay inside the steady turn for every offset
    /// within 0.5 s, so their relative rotation is `R_y(-9 deg)` at all of
    /// them: not informative. Frames stamped 0.8 and 0.9 s are `R_y(-3
    /// deg)` apart at offset 0 and, at offset 0.5 (both inside the turn
    /// about +X), `R_y(-30) R_x(-3) R_y(30)` apart: 3 degrees about an
    /// axis perpendicular to y, so 3 sqrt(2) = 4.2 degrees from the first,
    /// beyond the 1.5 degree search. Each of the first two frames with
    /// either of the last two is informative too (the latter crosses the
    /// corner).
    #[test]
    fn informative_pairs_are_those_across_a_change_of_motion() {
        let rate = 30f64.to_radians();
        let truth = |t: f64| {
            let a = rate * t.min(1.0);
            let b = rate * (t - 1.0).max(0.0);
            DQuat::from_rotation_x(b) * DQuat::from_rotation_y(a)
        };
        let times: Vec<f64> = (-100..=300).map(|i| i as f64 / 100.0).collect();
        let log = ImuLog::new(times.clone(), times.iter().map(|&t| truth(t)).collect());
        let stamps = [0.0, 0.3, 0.8, 0.9];
        let grid: Vec<f64> = (-100..=100).map(|g| g as f64 * COARSE_STEP_S).collect();
        let priors: Vec<Vec<DQuat>> = grid
            .iter()
            .map(|d| {
                stamps
                    .iter()
                    .map(|t| prior(&log, t + d, SMOOTH_HALF_S).unwrap())
                    .collect()
            })
            .collect();
        let camera = Camera::from_hfov(160, 120, 60.0);
        let found = informative(&priors, &stamps, 100, &camera);
        let pairs: Vec<(usize, usize)> = found.iter().map(|(p, _)| *p).collect();
        assert_eq!(pairs, vec![(0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]);
        // Frames stamped more than COARSE_GAP_S apart are never paired:
        // with the last one's stamp read as 2.5 s, only (2, 3) keeps it.
        let gap: Vec<(usize, usize)> = informative(&priors, &[0.0, 0.3, 0.8, 2.5], 100, &camera)
            .iter()
            .map(|(p, _)| *p)
            .collect();
        assert_eq!(gap, vec![(0, 2), (1, 2), (2, 3)]);
        // The steady pair's rotation, for the record: R_y(-9 deg).
        let steady = (priors[100][1].inverse() * priors[100][0]).normalize();
        assert!(angle_between_deg(steady, DQuat::from_rotation_y((-9f64).to_radians())) < 1e-9);
        let (_, r) = &found[4];
        assert!(angle_between_deg(r[100], DQuat::from_rotation_y((-3f64).to_radians())) < 1e-9);
        let far = DQuat::from_rotation_y((-30f64).to_radians())
            * DQuat::from_rotation_x((-3f64).to_radians())
            * DQuat::from_rotation_y(30f64.to_radians());
        assert!(
            angle_between_deg(r[200], far) < 1e-5,
            "{}",
            angle_between_deg(r[200], far)
        );
    }

    /// A log turning at a steady 30 degrees a second about +Y for 0.5 s,
    /// still for 0.5 s, then about +X for 0.5 s, sampled at 100 Hz; frames
    /// whose true orientations are the log's at `stamp + 0.073` give 73
    /// ms back within a millisecond (the cost is not linearised; what is
    /// left is the smoothing's rounding of the two corners the frames at
    /// 0.5 and 1.0 s sit on).
    #[test]
    fn an_exact_log_gives_the_offset_back() {
        let rate = 30f64.to_radians();
        let truth = |t: f64| {
            let a = rate * t.clamp(0.0, 0.5);
            let b = rate * (t - 1.0).clamp(0.0, 0.5);
            DQuat::from_rotation_x(b) * DQuat::from_rotation_y(a)
        };
        let times: Vec<f64> = (0..=200).map(|i| i as f64 / 100.0).collect();
        let log = ImuLog::new(times.clone(), times.iter().map(|&t| truth(t)).collect());
        let g = DQuat::from_rotation_z(0.01);
        let frames: Vec<ClockFrame> = (0..14)
            .map(|k| {
                let stamp = 0.1 + 0.1 * k as f64;
                ClockFrame {
                    stamp,
                    q: g * truth(stamp + 0.073),
                    set: 0,
                }
            })
            .collect();
        let e = estimate(&log, &frames, false, None, 0.0, (-1.0, 1.0)).unwrap();
        assert!((e.offset_s - 0.073).abs() < 1e-3, "{e:?}");
        assert!(e.determined);
        assert!(e.interval_s.0 <= e.offset_s && e.offset_s <= e.interval_s.1);
        assert!(e.rms_deg < 0.05 && e.rms_start_deg > 0.5, "{e:?}");
        // Frames taken only while still: every offset that keeps them and
        // the 0.05 s either side that their smoothing reads inside the
        // still second fits (0.7 to 0.8 s stamps, still from the sample at
        // 0.49 s to the one at 1.01 s: offsets -0.16 to 0.16), and the
        // estimate is that stretch's middle.
        let still: Vec<ClockFrame> = [0.7, 0.75, 0.8]
            .iter()
            .map(|&stamp| ClockFrame {
                stamp,
                q: truth(stamp),
                set: 0,
            })
            .collect();
        let e = estimate(&log, &still, false, None, 0.0, (-1.0, 1.0)).unwrap();
        assert_eq!(e.turning, 0);
        assert!(e.offset_s.abs() < 0.002, "{e:?}");
        assert!((e.interval_s.0 + 0.16).abs() < 0.002, "{e:?}");
        assert!((e.interval_s.1 - 0.16).abs() < 0.002, "{e:?}");
        // A log that never turns fits every offset alike: the stretch
        // reaches both ends of the search, and the offset is not
        // determined.
        let still_log = ImuLog::new(times.clone(), vec![truth(0.0); times.len()]);
        let e = estimate(&still_log, &still, false, None, 0.0, (-1.0, 1.0)).unwrap();
        assert!(!e.determined, "{e:?}");
        assert_eq!(e.interval_s, (-SEARCH_S, SEARCH_S), "{e:?}");
    }
}
