//! What matching reads of a frame: its log intensity where the code can
//! be trusted, and corners spread over the whole frame.
//!
//! Rules:
//! - **Log intensity** is the green channel's `g(Z)`. The exposure time
//!   is left out: normalised cross-correlation ignores a constant added to
//!   a patch, and `g(Z) - ln t` differs from `g(Z)` by one. A code is
//!   **usable** when it is neither 0 (black: below the sensor's floor) nor
//!   clipped ([`Clip`]); an unusable code has no log intensity (`NaN`),
//!   and neither has a pixel outside the lens's image circle (a fisheye's
//!   black surround, whose rim would otherwise be a ring of corners).
//! - **Corners** are Shi-Tomasi's: the smaller eigenvalue of the
//!   [`TENSOR`]` x `[`TENSOR`] structure tensor of the green **codes**
//!   (central differences). Codes, not their logs: sensor noise and
//!   rounding are about the same in every code, so a corner's score
//!   measures its texture against the same noise in a dark part of the
//!   frame as in a bright one (in logs a dark pixel's rounding alone is a
//!   large step). A corner needs a usable code at every pixel of its
//!   matched patch ([`PATCH`]) and the ring around it that the patch's
//!   3 x 3 smoothing reads (11 x 11 in all), a score of at least [`QUALITY`] of the
//!   frame's best (OpenCV's `goodFeaturesToTrack` default), and to be the
//!   strictly best score within [`NMS`] pixels (ties to the earlier in
//!   row order).
//! - **Texture, not rounding.** A smooth gradient is a staircase of
//!   8-bit codes, and its steps make corners whose place moves with the
//!   exposure (a step is where the scene crosses a code, so a frame
//!   exposed 1 % differently has its steps elsewhere): matched, they give
//!   consistent, wrong rotations. So a corner's patch must hold texture:
//!   after its best-fit plane is taken out, its codes must spread more
//!   than the frame's noise and the codes' rounding alone would, at 99.9 %
//!   confidence: their standard deviation above [`TEXTURE_RATIO`] times
//!   `sqrt(sigma^2 + 1/12)`. (A quantised plane's steps alone leave at
//!   most the rounding's `sqrt(1/12)`: one step through the patch leaves
//!   0.19 codes, many leave 0.29.)
//!   The noise `sigma` is measured on the frame itself, over its usable
//!   pixels ([`crate::capture::noise`]).
//! - **Spread.** The frame is cut into square cells, [`CELLS`] across its
//!   longer side, and each cell keeps its strongest corners, an equal
//!   share of [`MAX_FEATURES`] each: two frames overlap in a strip, and a
//!   frame whose corners all sat in one textured spot would find nothing
//!   to match in most strips.

use crate::capture::camera::Camera;
use crate::capture::clip::Clip;
use crate::capture::response::InverseResponse;
use crate::capture::Frame;

/// Half the side of a matched patch: patches are `9 x 9`.
pub const PATCH: usize = 4;
/// Side of the structure tensor's window.
pub const TENSOR: usize = 5;
/// Corners kept per frame, at most.
pub const MAX_FEATURES: usize = 200;
/// Cells across the frame's longer side.
pub const CELLS: usize = 8;
/// A corner's least score relative to the frame's best.
pub const QUALITY: f64 = 0.01;
/// Radius of non-maximum suppression, pixels.
pub const NMS: usize = 3;
/// How far above noise and rounding a corner's texture must stand: the
/// ratio of standard deviations at which a patch's residual variance, on
/// `81 - 3 = 78` degrees of freedom, exceeds theirs at 99.9 % confidence
/// (chi-square: `sqrt(chi2_78(0.999) / 78)`, by Wilson and Hilferty's
/// approximation `(1 - 2/(9k) + 3.0902 sqrt(2/(9k)))^(3/2)`).
pub const TEXTURE_RATIO: f64 = 1.2528;

/// A frame as matching reads it.
pub struct Prepared<'a> {
    /// The codes.
    pub frame: &'a Frame,
    /// `g(z)` of the green channel for each code, `NaN` where unusable.
    pub log_of: [f32; 256],
    /// Corners `(x, y)`, in cell order, strongest first within a cell.
    pub corners: Vec<(usize, usize)>,
    /// The green channel's noise, codes (module rules).
    pub noise: f64,
    /// Per pixel, row by row, its log intensity ([`Prepared::log`]): read
    /// through `log_of` and the image circle once, so that matching, which
    /// samples every frame many times over, reads one value a tap.
    logs: Vec<f32>,
}

/// Per pixel of `camera`'s frames, whether it lies outside the image
/// circle; `None` for a camera without one.
pub fn outside_mask(camera: &Camera) -> Option<Vec<bool>> {
    camera.circle.map(|_| {
        (0..camera.width * camera.height)
            .map(|k| !camera.sees_pixel(k % camera.width, k / camera.width))
            .collect()
    })
}

impl<'a> Prepared<'a> {
    /// Reads `frame` through `response` (module rules), pixels `outside`
    /// the image circle unusable ([`outside_mask`]); `noise` is its green
    /// channel's noise in codes ([`crate::capture::noise`]).
    pub fn new(
        frame: &'a Frame,
        outside: Option<&'a [bool]>,
        response: &InverseResponse,
        clip: &Clip,
        noise: f64,
    ) -> Prepared<'a> {
        let log_of = std::array::from_fn(|z| {
            let z = z as u8;
            if z == 0 || clip.is_clipped(z, 1) {
                f32::NAN
            } else {
                response.ln(z, 1) as f32
            }
        });
        let logs = (0..frame.width * frame.height)
            .map(|k| {
                if outside.is_some_and(|o| o[k]) {
                    f32::NAN
                } else {
                    log_of[usize::from(frame.codes[3 * k + 1])]
                }
            })
            .collect();
        let mut p = Prepared {
            frame,
            log_of,
            corners: Vec::new(),
            noise,
            logs,
        };
        p.corners = p.find_corners();
        p
    }

    /// The log intensity of pixel `(x, y)`, `NaN` where unusable.
    pub fn log(&self, x: usize, y: usize) -> f32 {
        self.logs[y * self.frame.width + x]
    }

    /// The bilinear log intensity at image point `(x, y)` (pixel units,
    /// pixel `(px, py)` centred at `(px + 0.5, py + 0.5)`); `NaN` when a
    /// tap is unusable or outside the frame.
    pub fn sample(&self, x: f64, y: f64) -> f32 {
        let (fx, fy) = (x - 0.5, y - 0.5);
        // floor(v) < 0 exactly when v < 0; for v >= 0 the truncating cast
        // is the floor (and saturates far out, which the size test below
        // refuses), without a call to libm's floor.
        if !(fx >= 0.0 && fy >= 0.0) {
            // A NaN coordinate went on to NaN weights before: NaN either way.
            return f32::NAN;
        }
        let (x0, y0) = (fx as usize, fy as usize);
        let w = self.frame.width;
        if x0 + 1 >= w || y0 + 1 >= self.frame.height {
            return f32::NAN;
        }
        let (ax, ay) = ((fx - x0 as f64) as f32, (fy - y0 as f64) as f32);
        let k = y0 * w + x0;
        let (upper, lower) = (&self.logs[k..k + 2], &self.logs[k + w..k + w + 2]);
        let (l00, l10, l01, l11) = (upper[0], upper[1], lower[0], lower[1]);
        let top = l00 * (1.0 - ax) + l10 * ax;
        let bottom = l01 * (1.0 - ax) + l11 * ax;
        top * (1.0 - ay) + bottom * ay
    }

    /// The standard deviation of the green codes of the patch around `(x,
    /// y)` about their best-fit plane.
    fn texture(&self, x: usize, y: usize) -> f64 {
        let w = self.frame.width;
        let p = PATCH as i64;
        let (mut s, mut sx, mut sy, mut ss) = (0.0, 0.0, 0.0, 0.0);
        for dy in -p..=p {
            for dx in -p..=p {
                let (xx, yy) = ((x as i64 + dx) as usize, (y as i64 + dy) as usize);
                let z = f64::from(self.frame.codes[3 * (yy * w + xx) + 1]);
                s += z;
                sx += dx as f64 * z;
                sy += dy as f64 * z;
                ss += z * z;
            }
        }
        // On the symmetric grid the plane's three terms are orthogonal:
        // the mean, and the slopes sum(dx z) / sum(dx^2) and likewise in y.
        let n = ((2 * p + 1) * (2 * p + 1)) as f64;
        let sum_d2 = (2 * p + 1) as f64 * (1..=p).map(|d| 2.0 * (d * d) as f64).sum::<f64>();
        let rss = ss - s * s / n - sx * sx / sum_d2 - sy * sy / sum_d2;
        (rss.max(0.0) / (n - 3.0)).sqrt()
    }

    fn find_corners(&self) -> Vec<(usize, usize)> {
        let (w, h) = (self.frame.width, self.frame.height);
        // The patch, the ring its smoothing reads, and the tensor's window.
        let margin = (PATCH + 1).max(TENSOR / 2 + 1);
        if w <= 2 * margin || h <= 2 * margin {
            return Vec::new();
        }
        let green = |x: usize, y: usize| f64::from(self.frame.codes[3 * (y * w + x) + 1]);
        // Summed-area tables (w + 1) x (h + 1) of the tensor's products and
        // of unusable codes.
        let stride = w + 1;
        let mut sat = vec![[0.0f64; 3]; stride * (h + 1)];
        let mut bad = vec![0u32; stride * (h + 1)];
        for y in 0..h {
            let mut row = [0.0f64; 3];
            let mut row_bad = 0u32;
            for x in 0..w {
                if x > 0 && y > 0 && x + 1 < w && y + 1 < h {
                    let gx = green(x + 1, y) - green(x - 1, y);
                    let gy = green(x, y + 1) - green(x, y - 1);
                    row[0] += gx * gx;
                    row[1] += gy * gy;
                    row[2] += gx * gy;
                }
                row_bad += u32::from(self.log(x, y).is_nan());
                let k = (y + 1) * stride + x + 1;
                let up = sat[y * stride + x + 1];
                sat[k] = [up[0] + row[0], up[1] + row[1], up[2] + row[2]];
                bad[k] = bad[y * stride + x + 1] + row_bad;
            }
        }
        let box_sum = |x0: usize, y0: usize, x1: usize, y1: usize| {
            let (a, b, c, d) = (
                sat[y1 * stride + x1],
                sat[y0 * stride + x0],
                sat[y0 * stride + x1],
                sat[y1 * stride + x0],
            );
            [
                a[0] + b[0] - c[0] - d[0],
                a[1] + b[1] - c[1] - d[1],
                a[2] + b[2] - c[2] - d[2],
            ]
        };
        let bad_in = |x0: usize, y0: usize, x1: usize, y1: usize| {
            bad[y1 * stride + x1] + bad[y0 * stride + x0]
                - bad[y0 * stride + x1]
                - bad[y1 * stride + x0]
        };
        let r = TENSOR / 2;
        let mut score = vec![0.0f64; w * h];
        let mut best = 0.0f64;
        for y in margin..h - margin {
            for x in margin..w - margin {
                let p = PATCH + 1;
                if bad_in(x - p, y - p, x + p + 1, y + p + 1) > 0 {
                    continue;
                }
                let [sxx, syy, sxy] = box_sum(x - r, y - r, x + r + 1, y + r + 1);
                let half_tr = 0.5 * (sxx + syy);
                let det = sxx * syy - sxy * sxy;
                let s = half_tr - (half_tr * half_tr - det).max(0.0).sqrt();
                score[y * w + x] = s;
                best = best.max(s);
            }
        }
        if best <= 0.0 {
            return Vec::new();
        }
        let floor = QUALITY * best;
        let texture_floor = TEXTURE_RATIO * (self.noise * self.noise + 1.0 / 12.0).sqrt();
        let cell = w.max(h).div_ceil(CELLS);
        let (nx, ny) = (w.div_ceil(cell), h.div_ceil(cell));
        // Floor, so that the frame keeps at most MAX_FEATURES; one a cell
        // at least.
        let per_cell = (MAX_FEATURES / (nx * ny)).max(1);
        let mut cells: Vec<Vec<(f64, usize, usize)>> = vec![Vec::new(); nx * ny];
        for y in margin..h - margin {
            for x in margin..w - margin {
                let s = score[y * w + x];
                if s < floor || s <= 0.0 {
                    continue;
                }
                let mut strict_max = true;
                'n: for yy in y - NMS.min(y)..(y + NMS + 1).min(h) {
                    for xx in x - NMS.min(x)..(x + NMS + 1).min(w) {
                        let o = score[yy * w + xx];
                        if o > s || (o == s && (yy, xx) < (y, x)) {
                            strict_max = false;
                            break 'n;
                        }
                    }
                }
                if strict_max && self.texture(x, y) > texture_floor {
                    cells[(y / cell) * nx + x / cell].push((s, x, y));
                }
            }
        }
        let mut out = Vec::new();
        for c in &mut cells {
            c.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.2, a.1).cmp(&(b.2, b.1))));
            out.extend(c.iter().take(per_cell).map(|&(_, x, y)| (x, y)));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::simulate::Curve;

    /// A flat frame and a linear ramp have no corner (the ramp's tensor has
    /// rank one: its smaller eigenvalue is 0 on paper); one bright square
    /// on a dark ground has exactly four, one inside each of its corners.
    /// On paper: central differences are non-zero only on the two pixel
    /// columns (rows) either side of an edge, and the smaller eigenvalue
    /// grows as the 5 x 5 window takes in more of both edges, so it peaks
    /// at the farthest pixel inward whose window still holds both edge
    /// pairs: for the square `20..40 x 14..34` (edges between pixels 19 |
    /// 20, 39 | 40, 13 | 14, 33 | 34) those are pixels 21 and 38 across, 15
    /// and 32 down.
    #[test]
    fn corners_of_a_square_and_none_of_a_ramp() {
        let response = Curve::Gamma22.inverse_response();
        let flat = Frame::grey(64, 48, |_, _| 100);
        assert!(Prepared::new(&flat, None, &response, &Clip::EXACT, 0.0)
            .corners
            .is_empty());
        let ramp = Frame::grey(64, 48, |x, y| (20 + x + 2 * y) as u8);
        assert!(Prepared::new(&ramp, None, &response, &Clip::EXACT, 0.0)
            .corners
            .is_empty());
        let square = Frame::grey(64, 48, |x, y| {
            if (20..40).contains(&x) && (14..34).contains(&y) {
                200
            } else {
                40
            }
        });
        let p = Prepared::new(&square, None, &response, &Clip::EXACT, 0.0);
        let mut got = p.corners.clone();
        got.sort_unstable();
        assert_eq!(got, vec![(21, 15), (21, 32), (38, 15), (38, 32)]);
    }

    /// Clipped and black codes have no log intensity, and a corner whose
    /// patch holds one is not kept: the same square, clipped, has none.
    #[test]
    fn unusable_codes_make_no_corners() {
        let response = Curve::Gamma22.inverse_response();
        let clipped = Frame::grey(64, 48, |x, y| {
            if (20..40).contains(&x) && (14..34).contains(&y) {
                255
            } else {
                40
            }
        });
        let p = Prepared::new(&clipped, None, &response, &Clip::EXACT, 0.0);
        assert!(p.corners.is_empty(), "{:?}", p.corners);
        assert!(p.log(25, 20).is_nan() && p.log(5, 5).is_finite());
        let margin = Clip { margin: [0, 10, 0] };
        let q = Prepared::new(&clipped, None, &response, &margin, 0.0);
        assert!(q.log_of[245].is_nan() && q.log_of[244].is_finite() && q.log_of[0].is_nan());
    }
}
