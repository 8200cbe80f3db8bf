//! Orientation refinement: each frame's IMU orientation corrected by
//! matching features against what is already merged (THEORY section 7).
//!
//! Rules:
//! - Frames are refined in capture order against a running merge of the
//!   frames before them (their refined orientations), on the green
//!   channel's linearised, exposure-normalised log intensity
//!   `g(Z) - ln t`, so frames of any exposure compare with the map. The
//!   first frame keeps its IMU orientation (until the world frame is
//!   fixed, below); a rejected frame is left out of the running map.
//! - **Features**: Shi-Tomasi corners (the smaller eigenvalue of the 5 x 5
//!   structure tensor of the log intensity) in the frame, the strongest
//!   [`MAX_FEATURES`] after 7 x 7 non-maximum suppression, away from the
//!   border and from clipped codes.
//! - **Matching** is guided by the IMU: the running map is rendered into
//!   the frame's image plane at the predicted orientation (the IMU's,
//!   corrected as the last accepted frame was: the IMU error changes
//!   little between frames), and each corner's 9 x 9 patch is matched by
//!   normalised cross-correlation over a window of [`SEARCH_DEG`] around
//!   its predicted place, with a parabola fit for
//!   the sub-pixel peak; a match needs a correlation of [`MIN_NCC`] and a
//!   fully seen window.
//! - **Rotation**: each match pairs the corner's camera bearing `a` with
//!   the world bearing `b` where the map shows it. RANSAC over 2-point
//!   samples (deterministic: every pair of the first 40 matches) keeps the
//!   rotation with most inliers (angle under [`INLIER_PX`] pixels over
//!   `f`); the inliers then give the least-squares rotation
//!   `argmin sum |R a - b|^2` (Kabsch / Wahba; solved in Horn's quaternion
//!   form, the top eigenvector of a 4 x 4 symmetric matrix by Jacobi
//!   rotations, which needs no 3 x 3 SVD).
//! - A correction with fewer than [`MIN_INLIERS`] inliers is rejected and
//!   the report says so. So is one the IMU contradicts: the frame's IMU
//!   error `r = log(q_imu q^-1)` under the correction must lie within
//!   [`DRIFT_SIGMAS`] robust standard deviations (and at least
//!   [`MIN_DRIFT_TOLERANCE_DEG`]) of the drift `g + t w` fitted to the
//!   frames already in the running map (the fit of the world frame rule
//!   below). The IMU's error is its drift plus its noise, so a correction
//!   beyond that scatter is a match on the wrong structure (sky, repeated
//!   texture); taken, it would also move the prediction of the next frame,
//!   and corrections then run away by a search window per frame.
//! - **World frame.** Matching fixes orientations relative to each other
//!   but not the set as a whole: one rotation of every frame at once
//!   matches just as well (a gauge freedom). The set is turned into the
//!   IMU's world frame where the IMU is best, at the start of the log:
//!   gyroscope drift is a bias integrated from zero, so the IMU error of
//!   frame `k`, the rotation vector `r_k = log(q_imu_k q_k^-1)` of the
//!   accepted frames (and the first), is modelled as `g + t_k w` (the set's
//!   offset `g` and the drift rate `w`) and fitted by least squares,
//!   robustly: refitted twice on the frames within three robust standard
//!   deviations (1.4826 x the median residual) of the last fit, so a
//!   wrongly accepted frame does not turn the set. Every refined
//!   orientation becomes `exp(g) q_k`. The fit averages the IMU's noise
//!   over all those frames (each frame's IMU orientation given to
//!   refinement is already smoothed over its time,
//!   [`super::orientation`]). A rejected frame
//!   keeps its IMU orientation with the fitted drift removed,
//!   `exp(-t_k w) q_imu_k`, or, when an accepted frame `n` lies within
//!   [`NEIGHBOUR_S`] of it (a bracket), that frame's orientation moved by
//!   the IMU's own relative motion, `q_n q_imu_n^-1 q_imu_k`: over a
//!   fraction of a second the IMU's relative motion is far better than
//!   its absolute orientation.
//! - I considered imageproc's FAST corners and BRIEF descriptors: they
//!   work on 8-bit grey images, while frames of different exposures only
//!   compare after linearisation, and the IMU already predicts every
//!   match to a few degrees, which makes a guided correlation search both
//!   simpler and more exact than descriptor matching.

use super::camera::Camera;
use super::merge::{bilinear_taps, locate};
use super::response::{weight, InverseResponse};
use super::Frame;
use crate::sphere::{equirect_dir_to_uv, equirect_texel_dir};
use glam::{DMat3, DQuat, DVec3};
use rayon::prelude::*;

/// Corners kept per frame.
pub const MAX_FEATURES: usize = 150;
/// Half-width of the search window, degrees.
pub const SEARCH_DEG: f64 = 1.5;
/// Smallest correlation of a match.
pub const MIN_NCC: f64 = 0.8;
/// Inlier threshold in pixels.
pub const INLIER_PX: f64 = 1.5;
/// Fewest inliers for a correction to be used.
pub const MIN_INLIERS: usize = 8;
const PATCH: i64 = 4;
/// How many robust standard deviations of the earlier frames' scatter
/// about the drift fit a new frame's IMU error may be off it.
pub const DRIFT_SIGMAS: f64 = 4.0;
/// The least tolerance of that test, degrees: a third of the search
/// window (while few frames are known, their scatter says little).
pub const MIN_DRIFT_TOLERANCE_DEG: f64 = SEARCH_DEG / 3.0;
/// Widest time gap to an accepted frame whose correction a rejected frame
/// borrows.
pub const NEIGHBOUR_S: f64 = 0.25;

/// The refined orientation of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refined {
    /// The orientation used (refined, or the IMU's when rejected).
    pub q: DQuat,
    /// Inliers of the accepted rotation (0 when none was found).
    pub inliers: usize,
    /// Whether the correction was used.
    pub accepted: bool,
    /// Why a frame after the first was not refined.
    pub rejection: Option<Rejection>,
}

/// Why a correction was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rejection {
    /// Fewer than [`MIN_INLIERS`] inliers.
    TooFewInliers,
    /// The corrected orientation's IMU error is off the drift fitted to
    /// the frames before by more than [`DRIFT_SIGMAS`] of their scatter
    /// (and [`MIN_DRIFT_TOLERANCE_DEG`]).
    DisagreesWithImu,
}

/// The running merge of refined frames on an equirect grid (green only).
struct Running {
    w: usize,
    h: usize,
    sum: Vec<f64>,
    wsum: Vec<f64>,
}

impl Running {
    fn add(
        &mut self,
        camera: &Camera,
        frame: &Frame,
        q: DQuat,
        ln_t: f64,
        response: &InverseResponse,
    ) {
        let q_inv = q.inverse();
        let feather = 0.1 * camera.width.min(camera.height) as f64;
        let axis = q * DVec3::NEG_Z;
        let corner = camera.point_dir(0.0, 0.0).normalize().dot(DVec3::NEG_Z) - 1e-9;
        let (w, h) = (self.w, self.h);
        self.sum
            .par_chunks_mut(w)
            .zip(self.wsum.par_chunks_mut(w))
            .enumerate()
            .for_each(|(j, (sum, wsum))| {
                for i in 0..w {
                    let d = equirect_texel_dir(i, j, w, h);
                    if d.dot(axis) < corner {
                        continue;
                    }
                    let Some((x, y, f)) = locate(camera, q_inv, d, feather) else {
                        continue;
                    };
                    for ((px, py), b) in bilinear_taps(camera, x, y) {
                        let z = frame.pixel(px, py)[1];
                        let wt = b * f * weight(z);
                        sum[i] += wt * (response.ln(z, 1) - ln_t);
                        wsum[i] += wt;
                    }
                }
            });
    }

    /// Bilinear log intensity at `d`, or `None` where a tap is unseen.
    fn sample(&self, d: DVec3) -> Option<f64> {
        let (u, v) = equirect_dir_to_uv(d);
        let x = u * self.w as f64 - 0.5;
        let y = v * self.h as f64 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (ax, ay) = (x - x0, y - y0);
        let mut out = 0.0;
        for (dx, dy, b) in [
            (0, 0, (1.0 - ax) * (1.0 - ay)),
            (1, 0, ax * (1.0 - ay)),
            (0, 1, (1.0 - ax) * ay),
            (1, 1, ax * ay),
        ] {
            let i = (x0 as i64 + dx).rem_euclid(self.w as i64) as usize;
            let j = (y0 as i64 + dy).clamp(0, self.h as i64 - 1) as usize;
            let k = j * self.w + i;
            if self.wsum[k] <= 0.0 {
                return None;
            }
            out += b * self.sum[k] / self.wsum[k];
        }
        Some(out)
    }
}

/// Log intensity of a frame's green channel, `NaN` where clipped.
fn log_image(frame: &Frame, ln_t: f64, response: &InverseResponse) -> Vec<f64> {
    (0..frame.width * frame.height)
        .map(|k| {
            let z = frame.codes[3 * k + 1];
            if weight(z) < 2.0 {
                f64::NAN
            } else {
                response.ln(z, 1) - ln_t
            }
        })
        .collect()
}

fn corners(img: &[f64], w: usize, h: usize) -> Vec<(usize, usize)> {
    let margin = (PATCH + 3) as usize;
    let mut score = vec![0.0f64; w * h];
    for y in margin..h.saturating_sub(margin) {
        for x in margin..w.saturating_sub(margin) {
            let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
            let mut ok = true;
            for yy in y - 2..=y + 2 {
                for xx in x - 2..=x + 2 {
                    let gx = img[yy * w + xx + 1] - img[yy * w + xx - 1];
                    let gy = img[(yy + 1) * w + xx] - img[(yy - 1) * w + xx];
                    if !(gx.is_finite() && gy.is_finite()) {
                        ok = false;
                    }
                    sxx += gx * gx;
                    syy += gy * gy;
                    sxy += gx * gy;
                }
            }
            if ok {
                let tr = sxx + syy;
                let det = sxx * syy - sxy * sxy;
                score[y * w + x] = tr / 2.0 - ((tr * tr / 4.0 - det).max(0.0)).sqrt();
            }
        }
    }
    let mut found = Vec::new();
    for y in margin..h.saturating_sub(margin) {
        for x in margin..w.saturating_sub(margin) {
            let s = score[y * w + x];
            if s <= 1e-4 {
                continue;
            }
            let mut best = true;
            'n: for yy in y.saturating_sub(3)..(y + 4).min(h) {
                for xx in x.saturating_sub(3)..(x + 4).min(w) {
                    let o = score[yy * w + xx];
                    if o > s || (o == s && (yy, xx) < (y, x)) {
                        best = false;
                        break 'n;
                    }
                }
            }
            if best {
                found.push((s, x, y));
            }
        }
    }
    found.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.2, a.1).cmp(&(b.2, b.1))));
    found
        .into_iter()
        .take(MAX_FEATURES)
        .map(|(_, x, y)| (x, y))
        .collect()
}

fn ncc(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return -1.0;
    }
    sab / (saa * sbb).sqrt()
}

fn patch(img: &[f64], w: usize, x: i64, y: i64) -> Vec<f64> {
    let mut p = Vec::with_capacity(((2 * PATCH + 1) * (2 * PATCH + 1)) as usize);
    for yy in y - PATCH..=y + PATCH {
        for xx in x - PATCH..=x + PATCH {
            p.push(img[yy as usize * w + xx as usize]);
        }
    }
    p
}

/// Least-squares rotation `R` with `R a_i ~ b_i` (Horn's quaternion form
/// of Kabsch): the eigenvector of the largest eigenvalue of Horn's `N`.
pub fn kabsch(pairs: &[(DVec3, DVec3)]) -> DQuat {
    let mut s = [[0.0f64; 3]; 3];
    for (a, b) in pairs {
        let (a, b) = (a.to_array(), b.to_array());
        for i in 0..3 {
            for j in 0..3 {
                s[i][j] += a[i] * b[j];
            }
        }
    }
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = s;
    let mut n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let mut v = [[0.0f64; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    // Cyclic Jacobi sweeps.
    for _ in 0..50 {
        let off: f64 = (0..4)
            .flat_map(|i| (0..4).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| n[i][j] * n[i][j])
            .sum();
        if off < 1e-30 {
            break;
        }
        for p in 0..3 {
            for q in p + 1..4 {
                if n[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (n[q][q] - n[p][p]) / (2.0 * n[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in n.iter_mut() {
                    let (nkp, nkq) = (row[p], row[q]);
                    row[p] = c * nkp - s * nkq;
                    row[q] = s * nkp + c * nkq;
                }
                let (rp, rq) = (n[p], n[q]);
                n[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
                n[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
                for row in v.iter_mut() {
                    let (vkp, vkq) = (row[p], row[q]);
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let best = (0..4)
        .max_by(|&a, &b| n[a][a].total_cmp(&n[b][b]))
        .unwrap_or(0);
    let q = DQuat::from_xyzw(v[1][best], v[2][best], v[3][best], v[0][best]);
    q.normalize()
}

fn rotation_from_two(a: [DVec3; 2], b: [DVec3; 2]) -> Option<DQuat> {
    let frame = |u: DVec3, v: DVec3| {
        let e1 = u.normalize();
        let e3 = u.cross(v);
        if e3.length() < 1e-9 {
            return None;
        }
        let e3 = e3.normalize();
        Some(DMat3::from_cols(e1, e3.cross(e1), e3))
    };
    let (fa, fb) = (frame(a[0], a[1])?, frame(b[0], b[1])?);
    Some(DQuat::from_mat3(&(fb * fa.transpose())).normalize())
}

/// Refines every frame's orientation (see the module rules). `grid_width`
/// is the running map's width.
pub fn refine(
    frames: &[(&Frame, DQuat, f64, f64)],
    camera: &Camera,
    response: &InverseResponse,
    grid_width: usize,
) -> Vec<Refined> {
    let h = grid_width / 2;
    let mut running = Running {
        w: grid_width,
        h,
        sum: vec![0.0; grid_width * h],
        wsum: vec![0.0; grid_width * h],
    };
    let (w, hh) = (camera.width, camera.height);
    let search = ((SEARCH_DEG.to_radians() * camera.fx).ceil() as i64).max(2);
    let inlier_cos = (INLIER_PX / camera.fx).cos();
    let mut out = Vec::with_capacity(frames.len());
    // The correction of the last accepted frame: the IMU error changes
    // little from one frame to the next, so it predicts this one's.
    let mut last_correction = DQuat::IDENTITY;
    // (time, IMU error) of the frames in the running map.
    let mut history: Vec<(f64, DVec3)> = Vec::new();
    for (k, &(frame, q_imu, ln_t, t)) in frames.iter().enumerate() {
        let q_pred = (last_correction * q_imu).normalize();
        let mut result = Refined {
            q: q_imu,
            inliers: 0,
            accepted: false,
            rejection: None,
        };
        if k > 0 {
            let img = log_image(frame, ln_t, response);
            // The map rendered into this frame's image plane as predicted.
            let rendered: Vec<f64> = (0..w * hh)
                .into_par_iter()
                .map(|p| {
                    running
                        .sample(q_pred * camera.pixel_dir(p % w, p / w))
                        .unwrap_or(f64::NAN)
                })
                .collect();
            let found = corners(&img, w, hh);
            let pairs: Vec<(DVec3, DVec3)> = found
                .par_iter()
                .filter_map(|&(x, y)| {
                    let a = patch(&img, w, x as i64, y as i64);
                    if a.iter().any(|v| !v.is_finite()) {
                        return None;
                    }
                    let mut scores = std::collections::HashMap::new();
                    let mut best: Option<(f64, i64, i64)> = None;
                    for dy in -search..=search {
                        for dx in -search..=search {
                            let (cx, cy) = (x as i64 + dx, y as i64 + dy);
                            if cx < PATCH
                                || cy < PATCH
                                || cx + PATCH >= w as i64
                                || cy + PATCH >= hh as i64
                            {
                                continue;
                            }
                            let b = patch(&rendered, w, cx, cy);
                            if b.iter().any(|v| !v.is_finite()) {
                                continue;
                            }
                            let s = ncc(&a, &b);
                            scores.insert((dx, dy), s);
                            if best.is_none_or(|(bs, _, _)| s > bs) {
                                best = Some((s, dx, dy));
                            }
                        }
                    }
                    let (s, dx, dy) = best?;
                    if s < MIN_NCC {
                        return None;
                    }
                    let sub = |m: Option<&f64>, p: Option<&f64>| match (m, p) {
                        (Some(&m), Some(&p)) => {
                            let den = m - 2.0 * s + p;
                            if den < 0.0 {
                                (0.5 * (m - p) / den).clamp(-0.5, 0.5)
                            } else {
                                0.0
                            }
                        }
                        _ => 0.0,
                    };
                    let ox = sub(scores.get(&(dx - 1, dy)), scores.get(&(dx + 1, dy)));
                    let oy = sub(scores.get(&(dx, dy - 1)), scores.get(&(dx, dy + 1)));
                    let a_cam = camera.pixel_dir(x, y).normalize();
                    let mx = x as f64 + 0.5 + dx as f64 + ox;
                    let my = y as f64 + 0.5 + dy as f64 + oy;
                    let b_world = (q_pred * camera.point_dir(mx, my)).normalize();
                    Some((a_cam, b_world))
                })
                .collect();
            let head = pairs.len().min(40);
            let mut best_inliers: Vec<usize> = Vec::new();
            for i in 0..head {
                for j in i + 1..head {
                    let Some(r) =
                        rotation_from_two([pairs[i].0, pairs[j].0], [pairs[i].1, pairs[j].1])
                    else {
                        continue;
                    };
                    let inl: Vec<usize> = (0..pairs.len())
                        .filter(|&m| (r * pairs[m].0).dot(pairs[m].1) > inlier_cos)
                        .collect();
                    if inl.len() > best_inliers.len() {
                        best_inliers = inl;
                    }
                }
            }
            result.inliers = best_inliers.len();
            if best_inliers.len() >= MIN_INLIERS {
                let chosen: Vec<(DVec3, DVec3)> = best_inliers.iter().map(|&m| pairs[m]).collect();
                let q = kabsch(&chosen);
                if agrees_with_drift(&history, t, imu_error(q_imu, q)) {
                    result.q = q;
                    result.accepted = true;
                } else {
                    result.rejection = Some(Rejection::DisagreesWithImu);
                }
            } else {
                result.rejection = Some(Rejection::TooFewInliers);
            }
        }
        // A rejected frame stays out of the running map: its IMU error
        // would ghost the reference the next frames match against.
        if k == 0 || result.accepted {
            history.push((t, imu_error(q_imu, result.q)));
            running.add(camera, frame, result.q, ln_t, response);
            last_correction = (result.q * q_imu.inverse()).normalize();
        }
        out.push(result);
    }
    anchor_to_imu(frames, &mut out);
    out
}

/// The IMU's error as a rotation vector, `log(q_imu q^-1)` (short arc).
fn imu_error(q_imu: DQuat, q: DQuat) -> DVec3 {
    short_arc(q_imu * q.inverse()).to_scaled_axis()
}

/// Whether IMU error `r` at time `t` is within tolerance of the drift
/// fitted to `history` (module rules); any error passes while fewer than
/// two frames are known.
fn agrees_with_drift(history: &[(f64, DVec3)], t: f64, r: DVec3) -> bool {
    if history.len() < 2 {
        return true;
    }
    let (g, w) = robust_drift_fit(history);
    let mut res: Vec<f64> = history
        .iter()
        .map(|u| (u.1 - g - u.0 * w).length())
        .collect();
    res.sort_by(f64::total_cmp);
    let sigma = 1.4826 * res[res.len() / 2];
    let tolerance = (DRIFT_SIGMAS * sigma).max(MIN_DRIFT_TOLERANCE_DEG.to_radians());
    (r - g - t * w).length() <= tolerance
}

/// The same rotation with `w >= 0`, whose log is the short rotation vector.
fn short_arc(q: DQuat) -> DQuat {
    if q.w < 0.0 {
        -q
    } else {
        q
    }
}

/// Least squares `r ~ g + t w` over `(t, r)` pairs, `w = 0` with fewer
/// than three or no spread in time.
fn drift_fit(used: &[(f64, DVec3)]) -> (DVec3, DVec3) {
    let n = used.len() as f64;
    let mt = used.iter().map(|u| u.0).sum::<f64>() / n;
    let mr = used.iter().map(|u| u.1).sum::<DVec3>() / n;
    let stt: f64 = used.iter().map(|u| (u.0 - mt).powi(2)).sum();
    let w = if used.len() >= 3 && stt > 0.0 {
        used.iter().map(|u| (u.1 - mr) * (u.0 - mt)).sum::<DVec3>() / stt
    } else {
        DVec3::ZERO
    };
    (mr - w * mt, w)
}

/// Robust standard deviations beyond which a frame leaves the drift fit.
const DRIFT_FIT_CUT: f64 = 3.0;
/// Refits of the drift on the frames the last fit keeps.
const DRIFT_FIT_ROUNDS: usize = 2;

/// [`drift_fit`], refitted on the pairs within [`DRIFT_FIT_CUT`] robust
/// standard deviations (1.4826 x the median residual length) of the
/// previous fit (module rules).
fn robust_drift_fit(used: &[(f64, DVec3)]) -> (DVec3, DVec3) {
    let mut fit = drift_fit(used);
    for _ in 0..DRIFT_FIT_ROUNDS {
        let res: Vec<f64> = used
            .iter()
            .map(|u| (u.1 - fit.0 - u.0 * fit.1).length())
            .collect();
        let mut sorted = res.clone();
        sorted.sort_by(f64::total_cmp);
        let cut = DRIFT_FIT_CUT * 1.4826 * sorted[sorted.len() / 2];
        let kept: Vec<(f64, DVec3)> = used
            .iter()
            .zip(&res)
            .filter(|(_, &e)| e <= cut)
            .map(|(u, _)| *u)
            .collect();
        if kept.len() < 3 || kept.len() == used.len() {
            break;
        }
        fit = drift_fit(&kept);
    }
    fit
}

/// Turns the refined set into the IMU's world frame at the start of the
/// log, and removes the fitted drift from rejected frames (module rules).
fn anchor_to_imu(frames: &[(&Frame, DQuat, f64, f64)], out: &mut [Refined]) {
    let used: Vec<(f64, DVec3)> = frames
        .iter()
        .zip(out.iter())
        .enumerate()
        .filter(|(k, (_, r))| *k == 0 || r.accepted)
        .map(|(_, (f, r))| (f.3, imu_error(f.1, r.q)))
        .collect();
    let (g, w) = robust_drift_fit(&used);
    let g = DQuat::from_scaled_axis(g);
    for r in out.iter_mut().filter(|r| r.accepted) {
        r.q = (g * r.q).normalize();
    }
    out[0].q = (g * out[0].q).normalize();
    for k in 1..out.len() {
        if out[k].accepted {
            continue;
        }
        let t = frames[k].3;
        let near = (0..out.len())
            .filter(|&n| out[n].accepted && (frames[n].3 - t).abs() <= NEIGHBOUR_S)
            .min_by(|&a, &b| (frames[a].3 - t).abs().total_cmp(&(frames[b].3 - t).abs()));
        out[k].q = match near {
            Some(n) => (out[n].q * frames[n].1.inverse() * frames[k].1).normalize(),
            None => (DQuat::from_scaled_axis(-w * t) * frames[k].1).normalize(),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bearings turned by a known rotation come back from Kabsch exactly,
    /// and from two of them.
    #[test]
    fn kabsch_recovers_a_known_rotation() {
        let r = DQuat::from_axis_angle(DVec3::new(0.3, -1.0, 0.2).normalize(), 0.7);
        let a: Vec<DVec3> = (0..10)
            .map(|k| DVec3::new((k as f64).sin(), (k as f64 * 1.7).cos(), -1.0).normalize())
            .collect();
        let pairs: Vec<(DVec3, DVec3)> = a.iter().map(|&v| (v, r * v)).collect();
        let q = kabsch(&pairs);
        assert!(super::super::orientation::angle_between_deg(q, r) < 1e-7);
        let q2 = rotation_from_two([a[0], a[3]], [r * a[0], r * a[3]]).unwrap();
        assert!(super::super::orientation::angle_between_deg(q2, r) < 1e-7);
    }
}
