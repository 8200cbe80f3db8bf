//! Pairwise matching: the corners of one frame found in another frame
//! that overlaps it, and the rotation between the two.
//!
//! Rules:
//! - **Pairs.** Two frames are tried when their fields can overlap: the
//!   angle between their optical axes is under twice the angle from the
//!   axis to a corner of the image ([`candidate_pairs`]). The earlier
//!   frame's corners are searched for in the later one.
//! - **Guided search.** With the predicted rotation `R` from camera `i`
//!   to camera `j` (the current orientations), each corner's
//!   neighbourhood in frame `j` is resampled onto frame `i`'s pixel grid:
//!   the point `s` of frame `i` reads frame `j` bilinearly where `R
//!   dir_i(s)` projects. The corner's [`PATCH`] patch of log intensity is
//!   then compared, by normalised cross-correlation (NCC), at every
//!   integer offset within `search` pixels. Both the patch and the
//!   resampled neighbourhood are first smoothed by the 3 x 3 binomial
//!   ([`smooth`]), which leaves 3/8 of white noise's standard deviation
//!   and little of a texture a corner stands on: at sensor noise 0.01
//!   (2.5 codes) it links half again as many frames of an overcast probe. Exposure differences vanish in
//!   it (a constant in log intensity), and so do the two views'
//!   perspective differences (the resampling undoes them up to the small
//!   error of `R`).
//! - **A match** is the best offset when (a) its NCC is at least
//!   [`MIN_NCC`], (b) it is not on the border of the search window and its
//!   four neighbours were compared (a peak, not a slope running out of the
//!   window), and (c) it is distinct: Lowe's ratio test (2004) on the
//!   distances `sqrt(2 (1 - NCC))` of unit patches, against the best
//!   offset more than [`DISTINCT_PX`] pixels away, at [`LOWE_RATIO`]. A
//!   smooth gradient or a flat sky correlates as well at every offset and
//!   fails (c). The peak is placed to a fraction of a pixel by a parabola
//!   through it and its neighbours, along each axis.
//! - **Centring** ([`centre`]). A parabola through a correlation peak
//!   that falls between the samples is biased towards the nearest whole
//!   offset ("peak locking", Westerweel 1997): the match would move with
//!   the prediction's fraction of a pixel, the same way for every corner
//!   of a pair, so a pair's rotation would err coherently. So frame `j`
//!   is resampled again around the placed match, and the parabola's
//!   vertex there (through the window's score at the match and at one
//!   pixel each way) moves it, [`CENTRING_STEPS`] times at most, or until
//!   a move is under [`CENTRED_PX`]: the nearer a peak is to the centre
//!   of its samples, the less the parabola biases it. A match whose
//!   re-centred window loses a score (an unusable or flat sample) or that
//!   would move more than a pixel keeps the parabola's first place.
//!   Measured on a noise-free pair 25 degrees apart, predicted off by 0 to
//!   1.3 pixels: the pair's rotation errs by at most 0.11 pixels, against
//!   0.28 from the first place alone (the test
//!   `centring_frees_a_pair_from_its_prediction`). In the capture suite it
//!   took the worst refined median of a bracketed capture over 16 probes
//!   and 3 seeds from 0.130 to 0.086 degrees (docs/capture.md).
//! - The match is the bearing pair `(a, b)`: `a` the corner's bearing in
//!   camera `i`, `b` the matched point's bearing in camera `j`, so that the
//!   true orientations satisfy `q_i a = q_j b`.
//! - **RANSAC.** The rotation `b ~ R a` with most inliers (angle under
//!   [`INLIER_PX`] pixels over `f`) among the rotations through every two
//!   of the [`RANSAC_HEAD`] best-correlated matches (deterministic), then
//!   refitted by least squares (Kabsch, in Horn's quaternion form) on its
//!   inliers and its inliers taken again. A pair with at least
//!   [`MIN_INLIERS`] inliers is an **edge**: its inliers go to the global
//!   solve.

use super::features::{Prepared, PATCH};
use crate::capture::camera::Camera;
use crate::capture::lens::Lens;
use glam::{DMat3, DQuat, DVec3};

/// Smallest correlation of a match.
pub const MIN_NCC: f64 = 0.8;
/// Lowe's distance ratio: the best match's distance must be under this
/// share of the runner-up's.
pub const LOWE_RATIO: f64 = 0.8;
/// How far (pixels, Chebyshev) the runner-up of the ratio test must lie
/// from the best offset.
pub const DISTINCT_PX: i64 = 2;
/// Re-centrings of a match at most ([`centre`]).
pub const CENTRING_STEPS: usize = 4;
/// A re-centring that moves the match less than this (pixels) ends it.
pub const CENTRED_PX: f64 = 1e-3;
/// Inlier threshold in pixels.
pub const INLIER_PX: f64 = 1.5;
/// Fewest inliers for a pair to count.
pub const MIN_INLIERS: usize = 8;
/// A window whose log intensities spread less than this (standard
/// deviation, a tenth of a percent of intensity, far under one code step)
/// is flat: it has no texture to correlate, and its NCC would be the
/// rounding of the sums.
pub const FLAT: f64 = 1e-3;
/// Matches whose pairs make RANSAC's hypotheses.
pub const RANSAC_HEAD: usize = 40;

/// One correspondence: `q_i a = q_j b` for the true orientations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    /// Unit bearing in camera `i`.
    pub a: DVec3,
    /// Unit bearing in camera `j`.
    pub b: DVec3,
}

/// A pair of frames that matched.
#[derive(Clone, Debug, PartialEq)]
pub struct Edge {
    /// The earlier frame.
    pub i: usize,
    /// The later frame.
    pub j: usize,
    /// RANSAC's inliers.
    pub matches: Vec<Match>,
    /// The pair's own least-squares rotation from camera `i` to camera
    /// `j` (`b ~ R a`).
    pub rotation: DQuat,
}

/// Every pair `(i, j)`, `i < j`, whose fields can overlap under
/// orientations `q` (module rules).
pub fn candidate_pairs(q: &[DQuat], camera: &Camera) -> Vec<(usize, usize)> {
    let half = camera.field_radius();
    let limit = (2.0 * half).min(std::f64::consts::PI).cos();
    let axes: Vec<DVec3> = q.iter().map(|q| *q * DVec3::NEG_Z).collect();
    let mut out = Vec::new();
    for i in 0..axes.len() {
        for j in i + 1..axes.len() {
            if axes[i].dot(axes[j]) > limit {
                out.push((i, j));
            }
        }
    }
    out
}

/// A match candidate: the pair and its correlation.
struct Found {
    m: Match,
    ncc: f64,
}

/// The map from frame `i`'s image points to frame `j`'s under rotation
/// `r_ij`: the camera-`j` direction of image point `(x, y)`, projected. For
/// a pinhole it is a homography, as pure rotations give (the camera-`j`
/// direction `m (x, y, 1)`); through a lens each point is undistorted
/// first.
struct Warp {
    m: DMat3,
    r: DMat3,
    camera: Camera,
}

impl Warp {
    fn new(r_ij: DQuat, camera: &Camera) -> Warp {
        // point_dir(x, y) = a (x, y, 1) (camera module, a pinhole).
        let a = DMat3::from_cols(
            DVec3::new(1.0 / camera.fx, 0.0, 0.0),
            DVec3::new(0.0, -1.0 / camera.fy, 0.0),
            DVec3::new(-camera.cx / camera.fx, camera.cy / camera.fy, -1.0),
        );
        let r = DMat3::from_quat(r_ij);
        Warp {
            m: r * a,
            r,
            camera: *camera,
        }
    }

    /// The camera-`j` direction (not normalised) of frame `i`'s point.
    fn dir(&self, x: f64, y: f64) -> DVec3 {
        match self.camera.lens {
            Lens::Pinhole => self.m * DVec3::new(x, y, 1.0),
            _ => self.r * self.camera.point_dir(x, y),
        }
    }

    /// Frame `j`'s image point of direction `d`, or `None` where it does
    /// not see it.
    fn project(&self, d: DVec3) -> Option<(f64, f64)> {
        self.camera.project(d)
    }
}

/// Scratch space of one corner's search.
struct Search {
    /// Frame `j` resampled around the corner, `side + 2` square.
    wide: Vec<f32>,
    /// The same smoothed ([`smooth`]), `side x side`, measured from its
    /// first usable sample, 0 where unusable.
    grid: Vec<f32>,
    /// Summed-area tables `(side + 1)^2` of the grid, its square and its
    /// unusable samples.
    sum: Vec<f64>,
    sum2: Vec<f64>,
    bad: Vec<u32>,
    /// Template dot products per offset, `span x span`.
    dot: Vec<f32>,
    scores: Vec<f64>,
    /// One row of the pinhole resampling ([`resample`]), `side + 2` long:
    /// the homography's column terms, then the row's directions and image
    /// points.
    row: [Vec<f64>; 5],
}

impl Search {
    /// Scratch for a grid of side `side` and `span x span` offsets.
    fn new(side: usize, span: usize) -> Search {
        Search {
            wide: vec![0.0; (side + 2) * (side + 2)],
            grid: vec![0.0; side * side],
            sum: vec![0.0; (side + 1) * (side + 1)],
            sum2: vec![0.0; (side + 1) * (side + 1)],
            bad: vec![0; (side + 1) * (side + 1)],
            dot: vec![0.0; span * span],
            scores: vec![f64::NAN; span * span],
            row: std::array::from_fn(|_| vec![0.0; side + 2]),
        }
    }
}

/// Matches frame `i`'s corners in frame `j` under the predicted rotation
/// `r_ij` (camera `i` to camera `j`), searching `search` pixels around each
/// prediction; the edge, or `None` with fewer than [`MIN_INLIERS`].
pub fn match_pair(
    (i, pi): (usize, &Prepared),
    (j, pj): (usize, &Prepared),
    r_ij: DQuat,
    camera: &Camera,
    search: usize,
) -> Option<Edge> {
    let s = search;
    let side = 2 * (PATCH + s) + 1;
    let span = 2 * s + 1;
    let w = 2 * PATCH + 1;
    let n = (w * w) as f64;
    let warp = Warp::new(r_ij, camera);
    let inside = |x: f64, y: f64, m: f64| camera.border_distance(x, y) >= m;
    let mut sc = Search::new(side, span);
    let mut near = Search::new(NEAR_SIDE, 3);
    let mut found = Vec::new();
    let mut t = vec![0.0f64; w * w];
    let mut raw = vec![0.0f32; (w + 2) * (w + 2)];
    let mut smoothed = vec![0.0f32; w * w];
    for &(x, y) in &pi.corners {
        let (xc, yc) = (x as f64 + 0.5, y as f64 + 0.5);
        let Some((xj, yj)) = warp.project(warp.dir(xc, yc)) else {
            continue;
        };
        if !inside(xj, yj, PATCH as f64 + 1.0) || pj.sample(xj, yj).is_nan() {
            continue;
        }
        // The template, smoothed as the search is, zero mean and unit
        // norm.
        if x <= PATCH
            || y <= PATCH
            || x + PATCH + 1 >= camera.width
            || y + PATCH + 1 >= camera.height
        {
            continue;
        }
        let ww = w + 2;
        for (k, v) in raw.iter_mut().enumerate() {
            *v = pi.log(x + k % ww - PATCH - 1, y + k / ww - PATCH - 1);
        }
        smooth(&raw, ww, &mut smoothed);
        for (v, &s) in t.iter_mut().zip(&smoothed) {
            *v = f64::from(s);
        }
        let mean = t.iter().sum::<f64>() / n;
        t.iter_mut().for_each(|v| *v -= mean);
        let norm = t.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            continue;
        }
        t.iter_mut().for_each(|v| *v /= norm);
        resample(&mut sc, &warp, pj, (xc, yc), side, PATCH + s);
        correlate(&mut sc, &t, side, span, n);
        let Some(m) = peak(&sc.scores, span) else {
            continue;
        };
        let first = (m.dx - s as f64, m.dy - s as f64);
        let (ox, oy) = centre(&mut near, &warp, pj, &t, (xc, yc), first);
        let b = warp.dir(xc + ox, yc + oy).normalize();
        found.push(Found {
            m: Match {
                a: camera.point_dir(xc, yc).normalize(),
                b,
            },
            ncc: m.ncc,
        });
    }
    let (rotation, matches) = ransac(found, camera)?;
    Some(Edge {
        i,
        j,
        matches,
        rotation,
    })
}

/// The side of [`centre`]'s window: the patch and one pixel each way.
const NEAR_SIDE: usize = 2 * (PATCH + 1) + 1;

/// The match at offset `first` (pixels of frame `i` from `corner`)
/// re-centred (module rules): frame `j` resampled around it, the unit
/// template `t` scored at it and one pixel each way, and the match moved
/// to the parabolas' vertex, [`CENTRING_STEPS`] times at most or until it
/// moves less than [`CENTRED_PX`]. The offset, or `first` when a window
/// loses a score or the match would move more than a pixel from it.
fn centre(
    near: &mut Search,
    warp: &Warp,
    pj: &Prepared,
    t: &[f64],
    corner: (f64, f64),
    first: (f64, f64),
) -> (f64, f64) {
    let n = ((2 * PATCH + 1) * (2 * PATCH + 1)) as f64;
    let (mut ox, mut oy) = first;
    for _ in 0..CENTRING_STEPS {
        let at = (corner.0 + ox, corner.1 + oy);
        resample(near, warp, pj, at, NEAR_SIDE, PATCH + 1);
        correlate(near, t, NEAR_SIDE, 3, n);
        let score = |x: usize, y: usize| near.scores[y * 3 + x];
        let (c, l, r, u, d) = (
            score(1, 1),
            score(0, 1),
            score(2, 1),
            score(1, 0),
            score(1, 2),
        );
        if ![c, l, r, u, d].iter().all(|v| v.is_finite()) {
            return first;
        }
        let (vx, vy) = (vertex(l, c, r, 1.0), vertex(u, c, d, 1.0));
        ox += vx;
        oy += vy;
        if vx.abs().max(vy.abs()) < CENTRED_PX {
            break;
        }
    }
    if (ox - first.0).abs().max((oy - first.1).abs()) > 1.0 {
        return first;
    }
    (ox, oy)
}

/// Frame `j` read onto frame `i`'s pixel grid around `centre`, `reach`
/// pixels each way, and the summed-area tables of the search.
fn resample(
    sc: &mut Search,
    warp: &Warp,
    pj: &Prepared,
    centre: (f64, f64),
    side: usize,
    reach: usize,
) {
    let r = reach as f64 + 1.0;
    let wide = side + 2;
    if warp.camera.lens == Lens::Pinhole {
        pinhole_rows(sc, warp, pj, centre, r, wide);
    } else {
        for v in 0..wide {
            for u in 0..wide {
                let d = warp.dir(centre.0 + u as f64 - r, centre.1 + v as f64 - r);
                sc.wide[v * wide + u] = match warp.project(d) {
                    Some((sx, sy)) => pj.sample(sx, sy),
                    None => f32::NAN,
                };
            }
        }
    }
    smooth(&sc.wide, wide, &mut sc.grid);
    // Samples are measured from the grid's first usable value, so that the
    // sums of squares do not cancel (log intensities sit far from 0).
    let reference = sc.grid.iter().copied().find(|v| v.is_finite());
    let reference = reference.unwrap_or(0.0);
    let stride = side + 1;
    for v in 0..side {
        let (mut rs, mut rs2, mut rb) = (0.0f64, 0.0f64, 0u32);
        for u in 0..side {
            let g = &mut sc.grid[v * side + u];
            if g.is_finite() {
                *g -= reference;
            } else {
                *g = 0.0;
                rb += 1;
            }
            let gv = f64::from(*g);
            rs += gv;
            rs2 += gv * gv;
            let k = (v + 1) * stride + u + 1;
            sc.sum[k] = sc.sum[v * stride + u + 1] + rs;
            sc.sum2[k] = sc.sum2[v * stride + u + 1] + rs2;
            sc.bad[k] = sc.bad[v * stride + u + 1] + rb;
        }
    }
}

/// [`resample`]'s grid for a pinhole, row by row: the same operations as
/// `warp.project(warp.dir(x, y))` of each point in the same order (the
/// homography `m (x, y, 1)` as glam's product forms it, `(m_x x + m_y y) +
/// m_z`, then the division by `-z` and the intrinsics), each done for a
/// whole row at a time, so that the divisions and products run two to a
/// vector instruction, with the same bits as one at a time.
fn pinhole_rows(
    sc: &mut Search,
    warp: &Warp,
    pj: &Prepared,
    centre: (f64, f64),
    r: f64,
    wide: usize,
) {
    let (m, cam) = (warp.m, &warp.camera);
    let [xs, dx, dy, dz, _] = &mut sc.row;
    for (u, x) in xs.iter_mut().enumerate() {
        *x = centre.0 + u as f64 - r;
    }
    for v in 0..wide {
        let y = centre.1 + v as f64 - r;
        let (by, bz) = (m.y_axis * y, m.z_axis * 1.0);
        for (((x, ox), oy), oz) in xs
            .iter()
            .zip(dx.iter_mut())
            .zip(dy.iter_mut())
            .zip(dz.iter_mut())
        {
            let a = m.x_axis * *x;
            *ox = (a.x + by.x) + bz.x;
            *oy = (a.y + by.y) + bz.y;
            *oz = (a.z + by.z) + bz.z;
        }
        // The image point, in place: x into dx, y into dy.
        for ((ox, oy), &oz) in dx.iter_mut().zip(dy.iter_mut()).zip(dz.iter()) {
            let (xn, yn) = (*ox / -oz, *oy / -oz);
            *ox = cam.cx + cam.fx * xn;
            *oy = cam.cy - cam.fy * yn;
        }
        let out = &mut sc.wide[v * wide..(v + 1) * wide];
        for (((o, &sx), &sy), &z) in out.iter_mut().zip(dx.iter()).zip(dy.iter()).zip(dz.iter()) {
            // Camera::project: behind the camera (z >= 0) is not seen.
            *o = if z >= 0.0 {
                f32::NAN
            } else {
                pj.sample(sx, sy)
            };
        }
    }
}

/// The 3 x 3 binomial `[1 2 1]^T [1 2 1] / 16` of a square grid of side
/// `wide` into one of side `wide - 2` (`NaN` where a tap is).
fn smooth(src: &[f32], wide: usize, dst: &mut [f32]) {
    let side = wide - 2;
    const K: [f32; 3] = [0.25, 0.5, 0.25];
    for v in 0..side {
        for u in 0..side {
            let mut acc = 0.0;
            for (dy, ky) in K.iter().enumerate() {
                for (dx, kx) in K.iter().enumerate() {
                    acc += ky * kx * src[(v + dy) * wide + u + dx];
                }
            }
            dst[v * side + u] = acc;
        }
    }
}

/// The NCC of the unit template `t` at every offset of the search, `NaN`
/// where the window holds an unusable sample or is flat.
fn correlate(sc: &mut Search, t: &[f64], side: usize, span: usize, n: f64) {
    let w = 2 * PATCH + 1;
    let tv: Vec<f32> = t.iter().map(|&v| v as f32).collect();
    // Each offset's dot product sums `tv * g` over the template in row
    // order, one product at a time (f32, no fused multiply-add): the
    // offsets of one row of the score grid are taken [`LANES`] at a time
    // with their sums held in registers through the whole template, in the
    // same order of terms as one offset alone, so the same bits.
    for oy in 0..span {
        if span < LANES {
            for ox in 0..span {
                let mut acc = 0.0f32;
                for r in 0..w {
                    let base = (oy + r) * side + ox;
                    for c in 0..w {
                        acc += tv[r * w + c] * sc.grid[base + c];
                    }
                }
                sc.dot[oy * span + ox] = acc;
            }
            continue;
        }
        // Blocks at 0, LANES, 2 LANES, ... and a last one ending at the
        // row's end (overlapping the one before: an offset computed twice
        // comes out the same both times).
        let mut ox = 0;
        loop {
            let start = ox.min(span - LANES);
            let mut acc = [0.0f32; LANES];
            for r in 0..w {
                let base = (oy + r) * side + start;
                for c in 0..w {
                    let t = tv[r * w + c];
                    let row = &sc.grid[base + c..base + c + LANES];
                    for (a, &g) in acc.iter_mut().zip(row) {
                        *a += t * g;
                    }
                }
            }
            sc.dot[oy * span + start..oy * span + start + LANES].copy_from_slice(&acc);
            if start + LANES == span {
                break;
            }
            ox += LANES;
        }
    }
    let stride = side + 1;
    for oy in 0..span {
        for ox in 0..span {
            let k = oy * span + ox;
            // The window's corners in the summed-area tables.
            let (a, b) = ((oy + w) * stride + ox + w, oy * stride + ox);
            let (c, d) = (oy * stride + ox + w, (oy + w) * stride + ox);
            // Counts, exact in either type.
            if u64::from(sc.bad[a]) + u64::from(sc.bad[b])
                > u64::from(sc.bad[c]) + u64::from(sc.bad[d])
            {
                sc.scores[k] = f64::NAN;
                continue;
            }
            let sb = sc.sum[a] + sc.sum[b] - sc.sum[c] - sc.sum[d];
            let var = sc.sum2[a] + sc.sum2[b] - sc.sum2[c] - sc.sum2[d] - sb * sb / n;
            // The template has zero mean, so its dot product with the
            // window needs no mean removed from the window.
            sc.scores[k] = if var > n * FLAT * FLAT {
                f64::from(sc.dot[k]) / var.sqrt()
            } else {
                f64::NAN
            };
        }
    }
}

/// Offsets whose dot products [`correlate`] accumulates together.
const LANES: usize = 8;

struct Peak {
    /// Offset within the score grid, sub-pixel.
    dx: f64,
    dy: f64,
    ncc: f64,
}

/// The match rules (a)-(c) on a `span x span` grid of scores whose centre
/// is offset 0.
fn peak(scores: &[f64], span: usize) -> Option<Peak> {
    let mut best: Option<(usize, f64)> = None;
    for (k, &v) in scores.iter().enumerate() {
        if v.is_finite() && best.is_none_or(|(_, b)| v > b) {
            best = Some((k, v));
        }
    }
    let (k, v) = best?;
    if v < MIN_NCC {
        return None;
    }
    let (bx, by) = ((k % span) as i64, (k / span) as i64);
    let last = span as i64 - 1;
    if bx == 0 || by == 0 || bx == last || by == last {
        return None;
    }
    let at = |x: i64, y: i64| scores[(y as usize) * span + x as usize];
    let (l, r, u, d) = (
        at(bx - 1, by),
        at(bx + 1, by),
        at(bx, by - 1),
        at(bx, by + 1),
    );
    if ![l, r, u, d].iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut second = f64::NEG_INFINITY;
    for (k2, &v2) in scores.iter().enumerate() {
        let (x2, y2) = ((k2 % span) as i64, (k2 / span) as i64);
        if (x2 - bx).abs().max((y2 - by).abs()) > DISTINCT_PX && v2.is_finite() {
            second = second.max(v2);
        }
    }
    // Distances of unit patches: |a - b|^2 = 2 (1 - ncc). Without a
    // runner-up the peak's distinctness is unknown: no match.
    if second == f64::NEG_INFINITY || (1.0 - v) >= LOWE_RATIO * LOWE_RATIO * (1.0 - second) {
        return None;
    }
    Some(Peak {
        dx: bx as f64 + vertex(l, v, r, 0.5),
        dy: by as f64 + vertex(u, v, d, 0.5),
        ncc: v,
    })
}

/// The vertex of the parabola through `(-1, m)`, `(0, c)`, `(1, p)`,
/// clamped to `±limit`, when it has a maximum; 0 otherwise.
fn vertex(m: f64, c: f64, p: f64, limit: f64) -> f64 {
    let den = m - 2.0 * c + p;
    if den < 0.0 {
        (0.5 * (m - p) / den).clamp(-limit, limit)
    } else {
        0.0
    }
}

/// RANSAC and the least-squares refit (module rules): the rotation and
/// its inliers, or `None` with fewer than [`MIN_INLIERS`].
fn ransac(mut found: Vec<Found>, camera: &Camera) -> Option<(DQuat, Vec<Match>)> {
    if found.len() < MIN_INLIERS {
        return None;
    }
    // Best-correlated first; the sort is stable, so ties keep corner order.
    found.sort_by(|a, b| b.ncc.total_cmp(&a.ncc));
    let matches: Vec<Match> = found.into_iter().map(|f| f.m).collect();
    let cos_in = (INLIER_PX / camera.fx.max(camera.fy)).cos();
    let inliers = |r: DQuat| -> Vec<usize> {
        (0..matches.len())
            .filter(|&m| (r * matches[m].a).dot(matches[m].b) > cos_in)
            .collect()
    };
    let head = matches.len().min(RANSAC_HEAD);
    let mut best: Vec<usize> = Vec::new();
    for p in 0..head {
        for q in p + 1..head {
            let Some(r) =
                rotation_from_two([matches[p].a, matches[q].a], [matches[p].b, matches[q].b])
            else {
                continue;
            };
            let inl = inliers(r);
            if inl.len() > best.len() {
                best = inl;
            }
        }
    }
    if best.len() < MIN_INLIERS {
        return None;
    }
    let fit = |set: &[usize]| {
        kabsch(
            &set.iter()
                .map(|&m| (matches[m].a, matches[m].b))
                .collect::<Vec<_>>(),
        )
    };
    let r = fit(&best);
    let again = inliers(r);
    if again.len() < MIN_INLIERS {
        return None;
    }
    let r = fit(&again);
    Some((r, again.iter().map(|&m| matches[m]).collect()))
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
    let n = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let (values, vectors) = jacobi_eigen4(n);
    let best = (0..4)
        .max_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap_or(0);
    let v = vectors[best];
    DQuat::from_xyzw(v[1], v[2], v[3], v[0]).normalize()
}

/// Eigenvalues and eigenvectors (as rows) of a symmetric 4 x 4 matrix by
/// cyclic Jacobi rotations.
fn jacobi_eigen4(mut n: [[f64; 4]; 4]) -> ([f64; 4], [[f64; 4]; 4]) {
    let mut v = [[0.0f64; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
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
    let values = std::array::from_fn(|k| n[k][k]);
    let vectors = std::array::from_fn(|k| std::array::from_fn(|r| v[r][k]));
    (values, vectors)
}

/// The rotation taking bearings `a` to bearings `b` exactly in the plane
/// of the first two (the first pair exactly, the second's plane).
pub fn rotation_from_two(a: [DVec3; 2], b: [DVec3; 2]) -> Option<DQuat> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::clip::Clip;
    use crate::capture::orientation::angle_between_deg;
    use crate::capture::simulate::Curve;
    use crate::capture::Frame;

    /// The pinhole fast path of the resampling against a twin written from
    /// CONVENTIONS: image point `(x, y)` of camera `i` looks along `((x -
    /// cx) / fx, -(y - cy) / fy, -1)`, turned by `R` into camera `j`, which
    /// sees it at `(cx + fx X / -Z, cy - fy Y / -Z)`; its value is the
    /// bilinear mean of the green codes' `g(z)` around that point (pixel
    /// centres at `+0.5`). Every one of the `(side + 2)^2` samples agrees
    /// to f32 rounding, for two rotations and two search sizes.
    #[test]
    fn pinhole_resampling_is_the_projection_and_bilinear_read() {
        let cam = Camera::from_hfov(96, 72, 60.0);
        let frame = Frame::grey(96, 72, |x, y| {
            (128.0 + 50.0 * ((x as f64) * 0.37).sin() + 40.0 * ((y as f64) * 0.23).cos()) as u8
        });
        let response = Curve::Gamma22.inverse_response();
        let pj = Prepared::new(&frame, None, &response, &Clip::EXACT, 0.0);
        let g = |px: usize, py: usize| response.ln(frame.pixel(px, py)[1], 1);
        for (r_ij, search) in [
            (
                DQuat::from_rotation_y(0.05) * DQuat::from_rotation_x(-0.02),
                3,
            ),
            (
                DQuat::from_rotation_z(0.1) * DQuat::from_rotation_y(-0.03),
                9,
            ),
        ] {
            let side = 2 * (PATCH + search) + 1;
            let mut sc = Search::new(side, 2 * search + 1);
            let warp = Warp::new(r_ij, &cam);
            let centre = (47.5, 35.5);
            resample(&mut sc, &warp, &pj, centre, side, PATCH + search);
            let reach = (PATCH + search) as f64 + 1.0;
            let wide = side + 2;
            let mut compared = 0;
            for v in 0..wide {
                for u in 0..wide {
                    let (x, y) = (centre.0 + u as f64 - reach, centre.1 + v as f64 - reach);
                    let a = DVec3::new((x - cam.cx) / cam.fx, -(y - cam.cy) / cam.fy, -1.0);
                    let d = r_ij * a;
                    let (sx, sy) = (cam.cx + cam.fx * d.x / -d.z, cam.cy - cam.fy * d.y / -d.z);
                    let (fx, fy) = (sx - 0.5, sy - 0.5);
                    let (x0, y0) = (fx.floor() as usize, fy.floor() as usize);
                    let (ax, ay) = (fx - fx.floor(), fy - fy.floor());
                    let want = (1.0 - ay) * ((1.0 - ax) * g(x0, y0) + ax * g(x0 + 1, y0))
                        + ay * ((1.0 - ax) * g(x0, y0 + 1) + ax * g(x0 + 1, y0 + 1));
                    let got = f64::from(sc.wide[v * wide + u]);
                    assert!((got - want).abs() < 1e-5, "({u}, {v}): {got} vs {want}");
                    compared += 1;
                }
            }
            assert_eq!(compared, wide * wide);
        }
    }

    /// The correlation's blocked dot products against the plain NCC
    /// written out in f64 (`sum t g / sqrt(sum g^2 - (sum g)^2 / n)` over
    /// each window, the template of zero mean and unit norm), for a search
    /// narrower than a block and one whose last block overlaps the one
    /// before; a window holding an unusable sample is `NaN`.
    #[test]
    fn blocked_correlation_is_the_plain_ncc() {
        let w = 2 * PATCH + 1;
        let n = (w * w) as f64;
        for search in [2usize, 12] {
            let (side, span) = (2 * (PATCH + search) + 1, 2 * search + 1);
            let mut sc = Search::new(side, span);
            let value = |u: usize, v: usize| {
                ((u * 7 + v * 13) % 17) as f32 * 0.1 + ((u * v) % 5) as f32 * 0.03
            };
            sc.grid = (0..side * side)
                .map(|k| value(k % side, k / side))
                .collect();
            // One unusable sample (grid 0, counted bad) near a corner.
            let hole = (1, side - 2);
            sc.grid[hole.1 * side + hole.0] = 0.0;
            let stride = side + 1;
            for v in 0..side {
                for u in 0..side {
                    let k = (v + 1) * stride + u + 1;
                    let g = f64::from(sc.grid[v * side + u]);
                    let isbad = u32::from((u, v) == hole);
                    sc.sum[k] = sc.sum[k - 1] + sc.sum[k - stride] - sc.sum[k - stride - 1] + g;
                    sc.sum2[k] =
                        sc.sum2[k - 1] + sc.sum2[k - stride] - sc.sum2[k - stride - 1] + g * g;
                    sc.bad[k] = sc.bad[k - 1] + sc.bad[k - stride] - sc.bad[k - stride - 1] + isbad;
                }
            }
            let mut t: Vec<f64> = (0..w * w).map(|k| ((k * 31) % 11) as f64 - 5.0).collect();
            let mean = t.iter().sum::<f64>() / n;
            t.iter_mut().for_each(|v| *v -= mean);
            let norm = t.iter().map(|v| v * v).sum::<f64>().sqrt();
            t.iter_mut().for_each(|v| *v /= norm);
            correlate(&mut sc, &t, side, span, n);
            let t32: Vec<f64> = t.iter().map(|&v| f64::from(v as f32)).collect();
            for oy in 0..span {
                for ox in 0..span {
                    let got = sc.scores[oy * span + ox];
                    let holed = (ox..ox + w).contains(&hole.0) && (oy..oy + w).contains(&hole.1);
                    if holed {
                        assert!(got.is_nan(), "({ox}, {oy})");
                        continue;
                    }
                    let (mut dot, mut s1, mut s2) = (0.0, 0.0, 0.0);
                    for r in 0..w {
                        for c in 0..w {
                            let g = f64::from(sc.grid[(oy + r) * side + ox + c]);
                            dot += t32[r * w + c] * g;
                            s1 += g;
                            s2 += g * g;
                        }
                    }
                    let want = dot / (s2 - s1 * s1 / n).sqrt();
                    assert!((got - want).abs() < 1e-5, "({ox}, {oy}): {got} vs {want}");
                }
            }
        }
    }

    /// Bearings turned by a known rotation come back from Kabsch exactly,
    /// and from two of them.
    #[test]
    fn kabsch_recovers_a_known_rotation() {
        let r = DQuat::from_axis_angle(DVec3::new(0.3, -1.0, 0.2).normalize(), 0.7);
        let a: Vec<DVec3> = (0..10)
            .map(|k| DVec3::new((k as f64).sin(), (k as f64 * 1.7).cos(), -1.0).normalize())
            .collect();
        let pairs: Vec<(DVec3, DVec3)> = a.iter().map(|&v| (v, r * v)).collect();
        assert!(angle_between_deg(kabsch(&pairs), r) < 1e-7);
        let q2 = rotation_from_two([a[0], a[3]], [r * a[0], r * a[3]]).unwrap();
        assert!(angle_between_deg(q2, r) < 1e-7);
    }

    /// A 640 x 480 frame of 60 degrees reaches `atan(1.25 tan 30)` = 35.8
    /// degrees from its axis to a corner, so frames up to 71.7 degrees
    /// apart are tried: 40 and 70 degrees apart are, 110 are not.
    #[test]
    fn pairs_are_the_frames_that_can_overlap() {
        let cam = Camera::from_hfov(640, 480, 60.0);
        let look = crate::capture::simulate::look;
        let q = [look(0.0, 0.0), look(40.0, 0.0), look(110.0, 0.0)];
        assert_eq!(candidate_pairs(&q, &cam), vec![(0, 1), (1, 2)]);
        let half = cam.field_radius().to_degrees();
        // tan(half) = sqrt(tan^2 30 + (0.75 tan 30)^2) = 1.25 tan 30.
        let want = (1.25 * 30f64.to_radians().tan()).atan().to_degrees();
        assert!((half - want).abs() < 1e-9, "{half} vs {want}");
    }

    /// The peak rules on hand-made score grids: a clear peak is found with
    /// its parabola vertex; a plateau (a smooth gradient correlates as well
    /// everywhere) fails the ratio test; a peak on the window's border
    /// fails.
    #[test]
    fn peaks_are_distinct_interior_maxima() {
        let span = 7;
        let mut g = vec![0.3; span * span];
        g[3 * span + 3] = 0.95;
        g[3 * span + 2] = 0.85;
        g[3 * span + 4] = 0.75;
        g[2 * span + 3] = 0.8;
        g[4 * span + 3] = 0.8;
        let p = peak(&g, span).unwrap();
        // Vertex of the parabola through (-1, 0.85), (0, 0.95), (1, 0.75):
        // 0.5 (0.85 - 0.75) / (0.85 - 1.9 + 0.75) = -1/6.
        assert!((p.dx - (3.0 - 1.0 / 6.0)).abs() < 1e-12, "{}", p.dx);
        assert!((p.dy - 3.0).abs() < 1e-12);
        let mut plateau = vec![0.97; span * span];
        plateau[3 * span + 3] = 0.98;
        assert!(peak(&plateau, span).is_none());
        let mut edge = vec![0.3; span * span];
        edge[3 * span] = 0.99;
        assert!(peak(&edge, span).is_none());
    }
}

#[cfg(test)]
mod pair_tests {
    use super::*;
    use crate::capture::clip::Clip;
    use crate::capture::orientation::angle_between_deg;
    use crate::capture::refine::features::Prepared;
    use crate::capture::simulate::{expose, look, render_radiance, Curve, Rng};
    use crate::capture::Frame;
    use crate::envmap::{EnvMap, Grid};

    /// A probe with texture at every scale: a sum of sinusoids in the
    /// direction's components.
    fn textured() -> EnvMap {
        EnvMap::from_fn(Grid::equirect(512), |d| {
            let v = 1.0
                + 0.5 * (9.0 * d.x + 4.0 * d.y).sin() * (7.0 * d.z).cos()
                + 0.3 * (31.0 * d.y + 17.0 * d.z).sin()
                + 0.2 * (53.0 * d.x - 29.0 * d.z).cos();
            [v as f32; 3]
        })
    }

    /// Two views 25 degrees apart in yaw, exposed a stop apart, noise-free,
    /// through the gamma-2.2 curve: the camera, the two frames and the true
    /// rotation from camera `i` to camera `j`.
    fn two_views() -> (Camera, (Frame, Frame), DQuat) {
        let probe = textured();
        let cam = Camera::from_hfov(160, 120, 60.0);
        let (qi, qj) = (look(0.0, 10.0), look(25.0, 12.0));
        let mut rng = Rng::new(1);
        let mut frame = |q: DQuat, t: f64| Frame {
            width: 160,
            height: 120,
            codes: expose(
                &render_radiance(&probe, &cam, q),
                t,
                &Curve::Gamma22,
                0.0,
                &mut rng,
            ),
        };
        let frames = (frame(qi, 0.12), frame(qj, 0.24));
        (cam, frames, qj.inverse() * qi)
    }

    /// The two views, searched from a prediction 0.5 degrees off: the
    /// pair's rotation comes back within a tenth of a pixel of the truth,
    /// its matches all within the inlier threshold of it.
    #[test]
    fn a_pair_gives_back_its_rotation() {
        let (cam, (fi, fj), truth) = two_views();
        let response = Curve::Gamma22.inverse_response();
        let pi = Prepared::new(&fi, None, &response, &Clip::EXACT, 0.0);
        let pj = Prepared::new(&fj, None, &response, &Clip::EXACT, 0.0);
        let off = DQuat::from_rotation_z(0.5f64.to_radians()) * truth;
        let search = (1.5f64.to_radians() * cam.fx).ceil() as usize;
        let e = match_pair((0, &pi), (1, &pj), off, &cam, search).expect("an edge");
        let pixel = (1.0 / cam.fx).to_degrees();
        let err = angle_between_deg(e.rotation, truth);
        assert!(err < 0.1 * pixel, "{err} degrees, {} pixels", err / pixel);
        assert!(e.matches.len() >= 20, "{} matches", e.matches.len());
    }

    /// The same pair predicted off by a fraction of a pixel (0 to 1.3
    /// pixels, about the camera's y axis): re-centred, the matches leave
    /// the pair's rotation within an eighth of a pixel of the truth
    /// whatever the fraction. From the first parabola alone it errs by up
    /// to 0.28 pixels, most near half a pixel (peak locking).
    #[test]
    fn centring_frees_a_pair_from_its_prediction() {
        let (cam, (fi, fj), truth) = two_views();
        let response = Curve::Gamma22.inverse_response();
        let pi = Prepared::new(&fi, None, &response, &Clip::EXACT, 0.0);
        let pj = Prepared::new(&fj, None, &response, &Clip::EXACT, 0.0);
        let pixel = (1.0 / cam.fx).to_degrees();
        let worst = [0.0, 0.2, 0.4, 0.5, 0.6, 0.8, 1.3]
            .iter()
            .map(|&f| {
                let off = DQuat::from_rotation_y((f * pixel).to_radians()) * truth;
                let e = match_pair((0, &pi), (1, &pj), off, &cam, 4).expect("an edge");
                angle_between_deg(e.rotation, truth) / pixel
            })
            .fold(0.0f64, f64::max);
        assert!(worst < 0.125, "{worst} pixels");
    }
}
