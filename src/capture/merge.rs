//! Placement and merge: every output texel's direction is looked up in
//! every frame that sees it, and the frames' log exposures are averaged
//! (THEORY sections 6 and 7).
//!
//! Rules:
//! - **Placement** is inverse: for the texel direction `d` (CONVENTIONS
//!   section 2) and a frame of orientation `q`, the camera-space direction
//!   is `q^-1 d`, projected through the camera's lens by
//!   [`Camera::project`] (no frame is resampled to a pinhole first); a
//!   frame sees `d` when it is in the lens's domain and inside the image
//!   and its image circle. The four pixels around the point
//!   are read (bilinear weights `b_k`, edge pixels clamped).
//! - **Weights**: each pixel code `Z` adds `b_k w(Z) f` to the channel's
//!   weight sum and `b_k w(Z) f (g(Z) - ln t)` to its log sum, where `w`
//!   is the response's hat (zero at 0 and 255) and `f = min(1, border
//!   distance / feather)` fades a frame out towards its edges (feather =
//!   [`FEATHER_FRACTION`] of the frame's smaller side).
//! - **Merge**: `ln E = sum w (g(Z) - ln t - ln v) / sum w` per channel
//!   (Debevec and Malik; OpenCV's MergeDebevec), `v` the lens's vignetting
//!   gain at the image point ([`super::vignetting`], 1 without).
//! - **Clipped means clipped** ([`super::clip`]): a tap whose code is
//!   clipped adds nothing to the sums. A frame is clipped at `d` in a
//!   channel when its clipped taps carry at least half of the bilinear
//!   weight; it then proves the lower
//!   bound `ln E >= g(255) - ln t`, and its other taps are left out too.
//!   The channel's value is the larger of the weighted estimate over the
//!   frames not clipped there and the largest bound, so a near-clipped
//!   long exposure can never pull a texel below what a shorter clipped
//!   one proves.
//! - **Saturation**: a channel with no unclipped tap but a bound was
//!   clipped in every frame that sees it: it takes the largest bound (the
//!   shortest clipped exposure's; the sun stays bright) and the texel is
//!   flagged saturated. A channel with neither (black in every frame,
//!   weight 0 at code 0) takes the longest exposure's bilinear value: an
//!   upper bound on a black texel.
//! - **Fill**: texels no frame saw are `0` ([`Fill::None`]), the mean of
//!   their already-known 4-neighbours grown ring by ring
//!   ([`Fill::Nearest`]), or a pull-push pyramid fill ([`Fill::Blur`]:
//!   2 x 2 weighted means up to a level without holes, then holes take the
//!   coarser level's value, bilinearly), all wrapping in `u`.
//! - Rows are independent and each texel visits frames in their order, so
//!   the result is the same bytes for any thread count.

use super::camera::Camera;
use super::clip::{Clip, CLIP_CODE};
use super::response::{weight, InverseResponse};
use super::vignetting::Vignetting;
use super::Frame;
use crate::envmap::{EnvMap, Grid, Rgb};
use glam::{DQuat, DVec3};
use rayon::prelude::*;
use std::f64::consts::PI;

/// Width of the feathering ramp, as a fraction of the frame's smaller side.
pub const FEATHER_FRACTION: f64 = 0.1;

/// How texels no frame saw are filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fill {
    /// Left at 0.
    None,
    /// Grown from the nearest seen texels.
    Nearest,
    /// Pull-push pyramid fill: smooth.
    Blur,
}

/// What became of a texel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TexelState {
    /// No frame saw it (filled, or 0).
    Unseen,
    /// Merged from at least one unclipped code per channel.
    Seen,
    /// Clipped in every frame that saw it: a lower bound.
    Saturated,
}

/// A frame placed on the sphere.
#[derive(Clone, Copy, Debug)]
pub struct Placed<'a> {
    /// The codes.
    pub frame: &'a Frame,
    /// Camera-to-world orientation.
    pub q: DQuat,
    /// `ln` of exposure time x gain.
    pub ln_t: f64,
}

/// A merged map and what became of each texel.
#[derive(Clone, Debug)]
pub struct Merged {
    /// The map, relative radiance (`exp(g)` units per second of exposure).
    pub map: EnvMap,
    /// Per texel.
    pub state: Vec<TexelState>,
    /// Solid-angle fraction of texels seen (saturated included).
    pub coverage: f64,
    /// Solid-angle fraction of texels saturated.
    pub saturated: f64,
}

/// Where a frame sees direction `d`: the image point and its feather
/// factor, or `None`.
pub fn locate(camera: &Camera, q_inv: DQuat, d: DVec3, feather_px: f64) -> Option<(f64, f64, f64)> {
    let (x, y) = camera.project(q_inv * d)?;
    let b = camera.border_distance(x, y);
    if b <= 0.0 {
        return None;
    }
    Some((x, y, (b / feather_px).min(1.0)))
}

/// The four pixels around image point `(x, y)` and their bilinear weights.
pub fn bilinear_taps(camera: &Camera, x: f64, y: f64) -> [((usize, usize), f64); 4] {
    let (fx, fy) = (x - 0.5, y - 0.5);
    let (x0, y0) = (floor(fx), floor(fy));
    let (ax, ay) = (fx - x0, fy - y0);
    let clamp_x = |v: f64| (v.max(0.0) as usize).min(camera.width - 1);
    let clamp_y = |v: f64| (v.max(0.0) as usize).min(camera.height - 1);
    let (xa, xb) = (clamp_x(x0), clamp_x(x0 + 1.0));
    let (ya, yb) = (clamp_y(y0), clamp_y(y0 + 1.0));
    [
        ((xa, ya), (1.0 - ax) * (1.0 - ay)),
        ((xb, ya), ax * (1.0 - ay)),
        ((xa, yb), (1.0 - ax) * ay),
        ((xb, yb), ax * ay),
    ]
}

/// `v.floor()` without libm's call (the build targets no SSE4.1 rounding
/// instruction): the truncation, less one where it rounded up. The same
/// value for every finite `v` of magnitude under 2^52 (image points are),
/// and NaN and infinities go through `floor` itself. A truncation to zero
/// from below 0 gives -1 as `floor` does; from `-0.0` it gives `-0.0`'s
/// floor `-0.0` back, since `-0.0` is not below 0.
fn floor(v: f64) -> f64 {
    if v.abs() < 4_503_599_627_370_496.0 {
        let t = v as i64 as f64;
        if t > v {
            t - 1.0
        } else if t == 0.0 {
            // Keep the sign of a zero (floor(-0.0) is -0.0).
            v * 0.0
        } else {
            t
        }
    } else {
        v.floor()
    }
}

struct Prepared<'a> {
    placed: Placed<'a>,
    q_inv: DQuat,
    axis: DVec3,
    cos_radius: f64,
}

/// Merges `frames` onto an equirect grid of `width x width/2`; `rows_done`
/// is called as rows finish.
#[allow(clippy::too_many_arguments)]
pub fn merge(
    frames: &[Placed<'_>],
    camera: &Camera,
    vignetting: &Vignetting,
    response: &InverseResponse,
    clip: &Clip,
    width: usize,
    fill: Fill,
    rows_done: &(dyn Fn(u64) + Sync),
) -> Merged {
    let height = width / 2;
    let grid = Grid::Equirect { width, height };
    let feather_px = FEATHER_FRACTION * camera.width.min(camera.height) as f64;
    // Cull by a cone around each frame's axis through the widest point
    // it sees.
    let corner = camera.field_radius().cos();
    let prepared: Vec<Prepared> = frames
        .iter()
        .map(|p| Prepared {
            placed: *p,
            q_inv: p.q.inverse(),
            axis: p.q * DVec3::NEG_Z,
            cos_radius: corner - 1e-9,
        })
        .collect();
    // The texel direction `(sin t cos p, cos t, sin t sin p)` of
    // CONVENTIONS section 2, its row's and column's sines and cosines
    // computed once (the same arguments, so the same bits as
    // `Grid::texel_dir`).
    let columns: Vec<(f64, f64)> = (0..width)
        .map(|i| (2.0 * PI * ((i as f64 + 0.5) / width as f64 - 0.5)).sin_cos())
        .collect();
    let rows: Vec<Vec<(Rgb, TexelState)>> = (0..height)
        .into_par_iter()
        .map(|j| {
            let (st, ct) = (PI * ((j as f64 + 0.5) / height as f64)).sin_cos();
            let seen_by = row_frames(&prepared, st, ct);
            let row = columns
                .iter()
                .map(|&(sp, cp)| {
                    let d = DVec3::new(st * cp, ct, st * sp);
                    merge_texel(&seen_by, camera, vignetting, response, clip, d, feather_px)
                })
                .collect();
            rows_done(1);
            row
        })
        .collect();
    let mut texels = Vec::with_capacity(width * height);
    let mut state = Vec::with_capacity(width * height);
    for row in rows {
        for (v, s) in row {
            texels.push(v);
            state.push(s);
        }
    }
    let (mut seen, mut sat) = (0.0f64, 0.0f64);
    for (t, s) in state.iter().enumerate() {
        let dw = grid.texel_solid_angle(t);
        if *s != TexelState::Unseen {
            seen += dw;
        }
        if *s == TexelState::Saturated {
            sat += dw;
        }
    }
    let four_pi = 4.0 * std::f64::consts::PI;
    match fill {
        Fill::None => {}
        Fill::Nearest => fill_nearest(&mut texels, &state, width, height),
        Fill::Blur => fill_pull_push(&mut texels, &state, width, height),
    }
    Merged {
        map: EnvMap::new(grid, texels).expect("an equirect grid of width 2 x height"),
        state,
        coverage: seen / four_pi,
        saturated: sat / four_pi,
    }
}

/// The frames, in their order, whose cone can reach the row of polar
/// angle `t` (`st = sin t >= 0`, `ct = cos t`): on the row `axis . d = a_y
/// ct + st (a_x cos p + a_z sin p)`, at most `a_y ct + st hypot(a_x, a_z)`,
/// so a frame whose bound falls short of its cone (by more than
/// [`ROW_SLACK`], many times the dot product's rounding) fails the
/// per-texel test at every texel of the row and is left out of it.
fn row_frames<'p, 'a>(frames: &'p [Prepared<'a>], st: f64, ct: f64) -> Vec<&'p Prepared<'a>> {
    frames
        .iter()
        .filter(|f| f.axis.y * ct + st * f.axis.x.hypot(f.axis.z) + ROW_SLACK >= f.cos_radius)
        .collect()
}

/// Slack of [`row_frames`]' bound: rounding of a three-term dot product of
/// unit vectors is under 1e-15.
const ROW_SLACK: f64 = 1e-12;

fn merge_texel(
    frames: &[&Prepared],
    camera: &Camera,
    vignetting: &Vignetting,
    response: &InverseResponse,
    clip: &Clip,
    d: DVec3,
    feather_px: f64,
) -> (Rgb, TexelState) {
    let mut wsum = [0.0f64; 3];
    let mut lsum = [0.0f64; 3];
    // Per channel, the largest lower bound a clipped frame proves.
    let mut bound = [f64::NEG_INFINITY; 3];
    // (ln t, per-channel bilinear ln E) of the longest exposure that sees d.
    let mut longest: Option<(f64, [f64; 3])> = None;
    for f in frames {
        if f.axis.dot(d) < f.cos_radius {
            continue;
        }
        let Some((x, y, feather)) = locate(camera, f.q_inv, d, feather_px) else {
            continue;
        };
        let taps = bilinear_taps(camera, x, y);
        let codes = [0, 1, 2, 3].map(|k| {
            let ((px, py), _) = taps[k];
            f.placed.frame.pixel(px, py)
        });
        let lt = f.placed.ln_t;
        let gain = vignetting.ln_gain(x, y);
        let mut plain = [0.0f64; 3];
        for c in 0..3 {
            let lt = lt + gain[c];
            let clipped: f64 = taps
                .iter()
                .zip(&codes)
                .filter(|(_, z)| clip.is_clipped(z[c], c))
                .map(|((_, b), _)| b)
                .sum();
            if clipped >= 0.5 {
                bound[c] = bound[c].max(response.ln(CLIP_CODE, c) - lt);
            }
            for (&(_, b), z) in taps.iter().zip(&codes) {
                let z = z[c];
                let g = response.ln(z, c) - lt;
                plain[c] += b * g;
                if clipped < 0.5 && !clip.is_clipped(z, c) {
                    let w = b * weight(z) * feather;
                    wsum[c] += w;
                    lsum[c] += w * g;
                }
            }
        }
        if longest.is_none_or(|s| lt > s.0) {
            longest = Some((lt, plain));
        }
    }
    let Some(long) = longest else {
        return ([0.0; 3], TexelState::Unseen);
    };
    let mut state = TexelState::Seen;
    let mut out = [0.0f32; 3];
    for c in 0..3 {
        let ln_e = if wsum[c] > 0.0 {
            (lsum[c] / wsum[c]).max(bound[c])
        } else if bound[c] > f64::NEG_INFINITY {
            state = TexelState::Saturated;
            bound[c]
        } else {
            long.1[c]
        };
        out[c] = ln_e.exp() as f32;
    }
    (out, state)
}

fn wrap(i: i64, w: usize) -> usize {
    i.rem_euclid(w as i64) as usize
}

fn fill_nearest(texels: &mut [Rgb], state: &[TexelState], w: usize, h: usize) {
    let mut known: Vec<bool> = state.iter().map(|s| *s != TexelState::Unseen).collect();
    if !known.iter().any(|&k| k) {
        return;
    }
    loop {
        let mut grown = Vec::new();
        for j in 0..h {
            for i in 0..w {
                if known[j * w + i] {
                    continue;
                }
                let mut sum = [0.0f64; 3];
                let mut n = 0.0;
                let neighbours = [
                    (wrap(i as i64 - 1, w), j),
                    (wrap(i as i64 + 1, w), j),
                    (i, j.saturating_sub(1)),
                    (i, (j + 1).min(h - 1)),
                ];
                for (ii, jj) in neighbours {
                    if known[jj * w + ii] {
                        for c in 0..3 {
                            sum[c] += f64::from(texels[jj * w + ii][c]);
                        }
                        n += 1.0;
                    }
                }
                if n > 0.0 {
                    grown.push((j * w + i, sum.map(|s| (s / n) as f32)));
                }
            }
        }
        if grown.is_empty() {
            return;
        }
        for (k, v) in grown {
            texels[k] = v;
            known[k] = true;
        }
    }
}

/// Pull-push: a pyramid of weighted 2 x 2 means (weight 1 for a seen
/// texel), each hole taking the bilinear value of the next coarser level.
fn fill_pull_push(texels: &mut [Rgb], state: &[TexelState], w: usize, h: usize) {
    let weights: Vec<f64> = state
        .iter()
        .map(|s| if *s == TexelState::Unseen { 0.0 } else { 1.0 })
        .collect();
    if !weights.iter().any(|&x| x > 0.0) || weights.iter().all(|&x| x > 0.0) {
        return;
    }
    let level: Vec<[f64; 3]> = texels.iter().map(|t| t.map(f64::from)).collect();
    let filled = pull_push(level, weights, w, h);
    for (k, t) in texels.iter_mut().enumerate() {
        if state[k] == TexelState::Unseen {
            *t = filled[k].map(|v| v as f32);
        }
    }
}

fn pull_push(values: Vec<[f64; 3]>, weights: Vec<f64>, w: usize, h: usize) -> Vec<[f64; 3]> {
    if weights.iter().all(|&x| x > 0.0) || w < 2 || h < 2 {
        // Holes left at the top of the pyramid take the mean of the level.
        let total: f64 = weights.iter().sum();
        let mut mean = [0.0; 3];
        for (v, &wt) in values.iter().zip(&weights) {
            for c in 0..3 {
                mean[c] += v[c] * wt / total.max(1e-300);
            }
        }
        return values
            .iter()
            .zip(&weights)
            .map(|(v, &wt)| if wt > 0.0 { *v } else { mean })
            .collect();
    }
    let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
    let mut cv = vec![[0.0; 3]; cw * ch];
    let mut cwt = vec![0.0; cw * ch];
    for j in 0..h {
        for i in 0..w {
            let k = (j / 2) * cw + i / 2;
            let wt = weights[j * w + i];
            cwt[k] += wt;
            for c in 0..3 {
                cv[k][c] += values[j * w + i][c] * wt;
            }
        }
    }
    for (v, &wt) in cv.iter_mut().zip(&cwt) {
        if wt > 0.0 {
            *v = v.map(|x| x / wt);
        }
    }
    let coarse = pull_push(cv, cwt.iter().map(|&x| x.min(1.0)).collect(), cw, ch);
    let mut out = values;
    for j in 0..h {
        for i in 0..w {
            if weights[j * w + i] > 0.0 {
                continue;
            }
            // Bilinear in the coarse level at this texel's centre.
            let x = (i as f64 + 0.5) / 2.0 - 0.5;
            let y = ((j as f64 + 0.5) / 2.0 - 0.5).clamp(0.0, (ch - 1) as f64);
            let (x0, y0) = (x.floor(), y.floor());
            let (ax, ay) = (x - x0, y - y0);
            let y1 = (y0 as usize + 1).min(ch - 1);
            let mut v = [0.0; 3];
            for (xx, yy, b) in [
                (x0 as i64, y0 as usize, (1.0 - ax) * (1.0 - ay)),
                (x0 as i64 + 1, y0 as usize, ax * (1.0 - ay)),
                (x0 as i64, y1, (1.0 - ax) * ay),
                (x0 as i64 + 1, y1, ax * ay),
            ] {
                let cvv = coarse[yy * cw + wrap(xx, cw)];
                for c in 0..3 {
                    v[c] += b * cvv[c];
                }
            }
            out[j * w + i] = v;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::simulate::Curve;

    /// Merges `frames`, each `(frame, ln t)` seen by `cam` at the
    /// identity orientation, through the gamma-2.2 curve without a clip
    /// margin, onto a map `width` texels around.
    fn merge_still(cam: &Camera, frames: &[(&Frame, f64)], width: usize, fill: Fill) -> Merged {
        let placed: Vec<Placed> = frames
            .iter()
            .map(|&(frame, ln_t)| Placed {
                frame,
                q: DQuat::IDENTITY,
                ln_t,
            })
            .collect();
        let response = Curve::Gamma22.inverse_response();
        merge(
            &placed,
            cam,
            &Vignetting::None,
            &response,
            &Clip::EXACT,
            width,
            fill,
            &|_| {},
        )
    }

    /// A flat grey frame of code 128 at exposure t merges to exactly
    /// `exp(g(128) - ln t) = 1 / t` wherever it is seen, and the seen solid
    /// angle is close to the frame's own, `4 asin(sin(a) sin(b))` for half
    /// angles a, b (the solid angle of a rectangular pyramid).
    #[test]
    fn flat_frame_merges_to_one_over_t_and_its_solid_angle() {
        let cam = Camera::from_hfov(64, 48, 90.0);
        let frame = Frame::grey(64, 48, |_, _| 128);
        let m = merge_still(&cam, &[(&frame, 0.25f64.ln())], 256, Fill::None);
        for (t, s) in m.map.texels().iter().zip(&m.state) {
            if *s == TexelState::Seen {
                assert!((t[0] - 4.0).abs() < 1e-5, "{t:?}");
            }
        }
        let a = 45f64.to_radians();
        let b = (0.75f64).atan();
        let want = 4.0 * (a.sin() * b.sin()).asin() / (4.0 * std::f64::consts::PI);
        assert!(
            (m.coverage - want).abs() < 0.01 * want,
            "{} vs {want}",
            m.coverage
        );
    }

    /// Vignetting is divided out: a uniform scene of radiance 1 seen at
    /// `t = 1` through Hugin's gain `1 - 0.3 r^2` reads code `128 (gain)^(1 /
    /// 2.2)` (gamma 2.2, normalised at 128), rounded. Merged with the gain
    /// every texel is 1 to the rounding of its codes (half a code in 128 at
    /// the darkest corner, gain 0.7: `2.2 * 0.5 / 108` in log), and merged
    /// without it the corners come out at 0.7.
    #[test]
    fn vignetting_is_divided_out() {
        let cam = Camera::from_hfov(64, 48, 90.0);
        let v = Vignetting::polynomial(&cam, [-0.3, 0.0, 0.0]);
        let half_diag = 40.0;
        let frame = Frame::grey(64, 48, |x, y| {
            let r = (x as f64 + 0.5 - 32.0).hypot(y as f64 + 0.5 - 24.0) / half_diag;
            let gain: f64 = 1.0 - 0.3 * r * r;
            (128.0 * gain.powf(1.0 / 2.2)).round() as u8
        });
        let response = Curve::Gamma22.inverse_response();
        let placed = [Placed {
            frame: &frame,
            q: DQuat::IDENTITY,
            ln_t: 0.0,
        }];
        let run = |v: &Vignetting| {
            merge(
                &placed,
                &cam,
                v,
                &response,
                &Clip::EXACT,
                256,
                Fill::None,
                &|_| {},
            )
        };
        let (with, without) = (run(&v), run(&Vignetting::None));
        let (mut lo, mut hi, mut darkest) = (f32::INFINITY, 0.0f32, f32::INFINITY);
        for ((a, b), s) in with
            .map
            .texels()
            .iter()
            .zip(without.map.texels())
            .zip(&with.state)
        {
            if *s == TexelState::Seen {
                lo = lo.min(a[1]);
                hi = hi.max(a[1]);
                darkest = darkest.min(b[1]);
            }
        }
        let tol = (2.2f32 * 0.5 / 108.0).exp();
        assert!(lo > 1.0 / tol && hi < tol, "{lo} {hi}");
        assert!((darkest - 0.7).abs() < 0.03, "{darkest}");
    }

    /// A frame clipped at 255 gives a saturated texel worth the shortest
    /// exposure's `exp(g(255) - ln t)`, never 0.
    #[test]
    fn clipped_everywhere_is_a_lower_bound() {
        let cam = Camera::from_hfov(16, 16, 60.0);
        let white = Frame::grey(16, 16, |_, _| 255);
        let m = merge_still(&cam, &[(&white, 0.0), (&white, -3.0)], 64, Fill::Blur);
        let response = Curve::Gamma22.inverse_response();
        let want = (response.ln(255, 0) + 3.0).exp() as f32;
        let k = m
            .state
            .iter()
            .position(|s| *s == TexelState::Saturated)
            .unwrap();
        assert!((m.map.texels()[k][0] - want).abs() < 1e-4 * want);
        assert!(m.saturated > 0.0 && (m.saturated - m.coverage).abs() < 1e-12);
    }

    /// The larger of estimate and bound: a long exposure reading 250
    /// (unclipped, `g = 2.2 ln(250 / 128)` on paper for the gamma-2.2
    /// curve, at `ln t = 0`) and a short one clipped (`ln t = -3`, bound
    /// `2.2 ln(254.75 / 128) + 3`: the simulator's curve reads code 255 a
    /// quarter code inside the range) over the same view. The weighted estimate
    /// alone would be 1.47, the bound is 4.52: every texel takes the bound
    /// and stays seen, not saturated (an unclipped frame saw it).
    #[test]
    fn a_bound_above_the_estimate_wins() {
        let cam = Camera::from_hfov(16, 16, 60.0);
        let long = Frame::grey(16, 16, |_, _| 250);
        let short = Frame {
            codes: vec![255; 16 * 16 * 3],
            ..long.clone()
        };
        let m = merge_still(&cam, &[(&long, 0.0), (&short, -3.0)], 64, Fill::None);
        let want = (2.2 * (254.75f64 / 128.0).ln() + 3.0).exp();
        let mut seen = 0;
        for (t, s) in m.map.texels().iter().zip(&m.state) {
            if *s == TexelState::Unseen {
                continue;
            }
            seen += 1;
            assert_eq!(*s, TexelState::Seen);
            assert!(
                (f64::from(t[1]) - want).abs() < 1e-3 * want,
                "{t:?} vs {want}"
            );
        }
        assert!(seen > 0);
    }

    /// Half the bilinear weight decides: a frame whose left 8 columns are
    /// clipped and right 8 read 100, looking along -z. A direction with
    /// camera-space `x < 0` lands left of the frame's centre line (`px =
    /// 8 + fx x / -z` in CONVENTIONS' pixel coordinates), where the two
    /// taps around the line give the clipped column at least half the
    /// weight: saturated, at the bound `exp(2.2 ln(254.75 / 128))`. Right of
    /// it the unclipped taps alone decide, so the value is exactly
    /// `exp(2.2 ln(100 / 128))`, never a blend with 255.
    #[test]
    fn a_frame_is_clipped_where_its_clipped_taps_carry_half_the_weight() {
        let cam = Camera::from_hfov(16, 16, 60.0);
        let frame = Frame::grey(16, 16, |x, _| if x < 8 { 255 } else { 100 });
        let m = merge_still(&cam, &[(&frame, 0.0)], 512, Fill::None);
        let bound = (2.2 * (254.75f64 / 128.0).ln()).exp();
        let plain = (2.2 * (100.0f64 / 128.0).ln()).exp();
        let (mut left, mut right) = (0, 0);
        for (k, (t, s)) in m.map.texels().iter().zip(&m.state).enumerate() {
            if *s == TexelState::Unseen {
                continue;
            }
            let d = m.map.grid().texel_dir(k);
            let t = f64::from(t[0]);
            if d.x < 0.0 {
                left += 1;
                assert_eq!(*s, TexelState::Saturated, "{d}");
                assert!((t - bound).abs() < 1e-3 * bound, "{d}: {t}");
            } else {
                right += 1;
                assert_eq!(*s, TexelState::Seen, "{d}");
                assert!((t - plain).abs() < 1e-3 * plain, "{d}: {t}");
            }
        }
        // At 512 texels around, 0.7 degrees apart, several columns of
        // texels fall in the half pixel (1.9 degrees) on either side of the
        // line where one tap is clipped and one is not.
        assert!(left > 10 && right > 10, "{left} {right}");
    }

    /// The floor without libm is `f64::floor`, bit for bit, through zero
    /// of either sign, integers, halves, values just below integers and
    /// past 2^52.
    #[test]
    fn floor_is_the_floor() {
        let mut values = vec![0.0, -0.0, 1e-300, -1e-300, 4.5e15, -4.5e15, 1e300, -1e300];
        for k in -2000i32..2000 {
            let v = f64::from(k) * 0.25;
            values.extend([v, v.next_down(), v.next_up(), v + 0.1, v - 0.1]);
        }
        for v in values {
            assert_eq!(floor(v).to_bits(), v.floor().to_bits(), "{v:e}");
        }
        assert!(floor(f64::NAN).is_nan());
        assert_eq!(floor(f64::NEG_INFINITY), f64::NEG_INFINITY);
    }

    /// Which texels a frame sees, against a twin written from CONVENTIONS
    /// without the merge's culling: texel `(i, j)` of a `W x W/2` map looks
    /// along `(sin t cos p, cos t, sin t sin p)`, `t = pi (j + 0.5) / H`, `p
    /// = 2 pi ((i + 0.5) / W - 0.5)`; turned into the camera by `q^-1`, in
    /// front of it (`z < 0`), it lands at `(cx + f x / -z, cy - f y / -z)`,
    /// seen when inside the frame. Frames look at the horizon, up, down and
    /// across the seam at `p = pi`; texels within 1e-6 pixels of a frame's
    /// border are left out of the comparison (rounding decides them).
    #[test]
    fn seen_texels_are_the_frames_footprints() {
        let cam = Camera::from_hfov(40, 30, 70.0);
        let frame = Frame::grey(40, 30, |_, _| 128);
        let qs = [
            DQuat::IDENTITY,
            DQuat::from_rotation_x(1.45),
            DQuat::from_rotation_x(-1.5) * DQuat::from_rotation_z(0.3),
            DQuat::from_rotation_y(-std::f64::consts::FRAC_PI_2) * DQuat::from_rotation_x(0.4),
            DQuat::from_rotation_y(2.0) * DQuat::from_rotation_x(-0.7),
        ];
        let placed: Vec<Placed> = qs
            .iter()
            .map(|&q| Placed {
                frame: &frame,
                q,
                ln_t: 0.0,
            })
            .collect();
        let response = Curve::Gamma22.inverse_response();
        let width = 360;
        let m = merge(
            &placed,
            &cam,
            &Vignetting::None,
            &response,
            &Clip::EXACT,
            width,
            Fill::None,
            &|_| {},
        );
        let height = width / 2;
        let (mut seen, mut compared) = (0, 0);
        for j in 0..height {
            for i in 0..width {
                let t = std::f64::consts::PI * (j as f64 + 0.5) / height as f64;
                let p = 2.0 * std::f64::consts::PI * ((i as f64 + 0.5) / width as f64 - 0.5);
                let d = DVec3::new(t.sin() * p.cos(), t.cos(), t.sin() * p.sin());
                let mut sees = false;
                let mut near_edge = false;
                for q in &qs {
                    let c = q.inverse() * d;
                    if c.z >= 0.0 {
                        continue;
                    }
                    let (x, y) = (cam.cx + cam.fx * c.x / -c.z, cam.cy - cam.fy * c.y / -c.z);
                    let b = x.min(40.0 - x).min(y).min(30.0 - y);
                    near_edge |= b.abs() < 1e-6;
                    sees |= b > 0.0;
                }
                if near_edge {
                    continue;
                }
                compared += 1;
                let got = m.state[j * width + i] != TexelState::Unseen;
                assert_eq!(got, sees, "texel ({i}, {j})");
                seen += usize::from(sees);
            }
        }
        assert!(
            seen > 1000 && compared > width * height - 50,
            "{seen} {compared}"
        );
    }

    #[test]
    fn fills_reach_every_texel() {
        let (w, h) = (16, 8);
        let mut state = vec![TexelState::Unseen; w * h];
        let mut texels = vec![[0.0f32; 3]; w * h];
        state[3 * w + 5] = TexelState::Seen;
        texels[3 * w + 5] = [2.0; 3];
        for fill in [fill_nearest, fill_pull_push] {
            let mut t = texels.clone();
            fill(&mut t, &state, w, h);
            assert!(t.iter().all(|v| (v[0] - 2.0).abs() < 1e-6), "{t:?}");
        }
    }
}
