//! The accurate method: every input texel, its exact solid angle, and the
//! discrete weight-sum normalisation of CONVENTIONS.md section 4,
//! `R(r) = sum_t L_t k(r.w_t) dw_t / sum_t k(r.w_t) dw_t`.
//!
//! The input is laid out once as structure-of-arrays rows, so that the cosine
//! of texel `t` to the lobe axis `r` is `c = p a_t + q b_t + r0` with
//! per-row constants (the kernel's form):
//!
//! - equirect row `j` (polar angle `theta_j`), column `i` (azimuth `phi_i`):
//!   `c = (r_x sin theta_j) cos phi_i + (r_z sin theta_j) sin phi_i +
//!   r_y cos theta_j`; `a = cos phi`, `b = sin phi` are shared by every
//!   row and the row's one solid angle scales its weights;
//! - cube face `(S, T, N)`, row `t_j`, column `s_i`, `len = |(s, t, 1)|`:
//!   `c = (r.S) (s / len) + (r.T t_j + r.N) (1 / len)`, with per-texel
//!   `a = s / len`, `b = 1 / len` and solid angle.
//!
//! Each output texel's sum runs over the rows in a fixed order (span sums in
//! `f32` lanes, rows accumulated in `f64`), and output rows are spread over
//! threads, so the output bits do not depend on the thread count.

use super::bounds::{face_row_columns, face_rows, BoundingCap, Columns, EquirectCap, COS_MARGIN};
use super::kernel::{self, Accumulator, Power, Span, Texels};
use super::{Bounds, Lobe, Progress, Stats};
use crate::envmap::{EnvMap, Grid, Rgb};
use crate::sphere::{
    cube_texel_solid_angle, equirect_row_solid_angle, face_texel_dir, texel_centre, Face,
};
use glam::DVec3;
use rayon::prelude::*;

/// One equirect input row.
struct Row {
    cos_t: f64,
    sin_t: f64,
    solid_angle: f64,
}

enum Shape {
    Equirect {
        width: usize,
        cos_phi: Vec<f32>,
        sin_phi: Vec<f32>,
        rows: Vec<Row>,
    },
    Cube {
        size: usize,
        a: Vec<f32>,
        b: Vec<f32>,
        solid_angle: Vec<f32>,
        /// A bounding cap of each face row's texel centres, face-major.
        row_caps: Vec<BoundingCap>,
    },
}

/// An input map laid out for the kernel.
pub(crate) struct Source<'a> {
    map: &'a EnvMap,
    /// See [`max_texel_radius`].
    max_texel_radius: f64,
    shape: Shape,
    red: Vec<f32>,
    green: Vec<f32>,
    blue: Vec<f32>,
}

/// The values followed by the [`kernel::LANES`] texels of padding that a
/// span's last chunk may read.
fn padded(values: impl IntoIterator<Item = f32>) -> Vec<f32> {
    let mut v: Vec<f32> = values.into_iter().collect();
    v.extend([0.0; kernel::LANES]);
    v
}

impl<'a> Source<'a> {
    pub(crate) fn new(map: &'a EnvMap) -> Source<'a> {
        let texels = map.texels();
        let shape = match map.grid() {
            Grid::Equirect { width, height } => {
                let phi =
                    |i: usize| 2.0 * std::f64::consts::PI * ((i as f64 + 0.5) / width as f64 - 0.5);
                Shape::Equirect {
                    width,
                    cos_phi: padded((0..width).map(|i| phi(i).cos() as f32)),
                    sin_phi: padded((0..width).map(|i| phi(i).sin() as f32)),
                    rows: (0..height)
                        .map(|j| {
                            let theta = std::f64::consts::PI * (j as f64 + 0.5) / height as f64;
                            Row {
                                cos_t: theta.cos(),
                                sin_t: theta.sin(),
                                solid_angle: equirect_row_solid_angle(j, width, height),
                            }
                        })
                        .collect(),
                }
            }
            Grid::Cube { size } => {
                let count = 6 * size * size;
                let (mut a, mut b, mut solid_angle) = (
                    Vec::with_capacity(count),
                    Vec::with_capacity(count),
                    Vec::with_capacity(count),
                );
                for _face in 0..6 {
                    for j in 0..size {
                        for i in 0..size {
                            let (s, t) = (texel_centre(i, size), texel_centre(j, size));
                            let len = (s * s + t * t + 1.0).sqrt();
                            a.push((s / len) as f32);
                            b.push((1.0 / len) as f32);
                            solid_angle.push(cube_texel_solid_angle(i, j, size) as f32);
                        }
                    }
                }
                let row_caps = Face::ALL
                    .iter()
                    .flat_map(|&face| {
                        (0..size).map(move |j| {
                            let t = texel_centre(j, size);
                            BoundingCap::around(
                                face.point_dir(0.0, t).normalize(),
                                (0..size).map(|i| face_texel_dir(face, i, j, size)),
                            )
                        })
                    })
                    .collect();
                Shape::Cube {
                    size,
                    a: padded(a),
                    b: padded(b),
                    solid_angle: padded(solid_angle),
                    row_caps,
                }
            }
        };
        Source {
            map,
            max_texel_radius: max_texel_radius(map.grid()),
            shape,
            red: padded(texels.iter().map(|t| t[0])),
            green: padded(texels.iter().map(|t| t[1])),
            blue: padded(texels.iter().map(|t| t[2])),
        }
    }

    /// The arrays the kernel reads.
    fn texels(&self) -> Texels<'_> {
        let (a, b, dw) = match &self.shape {
            Shape::Equirect {
                cos_phi, sin_phi, ..
            } => (cos_phi, sin_phi, None),
            Shape::Cube {
                a, b, solid_angle, ..
            } => (a, b, Some(&solid_angle[..])),
        };
        Texels {
            a,
            b,
            dw,
            red: &self.red,
            green: &self.green,
            blue: &self.blue,
        }
    }

    /// The spans that the cap `{w : r.w >= k}` reaches (every texel for
    /// `k = None`), in a fixed order (rows top to bottom, faces in order),
    /// each with its row's [`Geometry`]; `spans` is cleared first.
    fn spans(&self, r: DVec3, span_cos: Option<f64>, spans: &mut Vec<(Span, Geometry)>) {
        spans.clear();
        let mut push = |geometry: Geometry, scale: f64, ab: usize, first: usize, len: usize| {
            if len > 0 {
                let span = Span {
                    p: 0.0,
                    q: 0.0,
                    r: 0.0,
                    scale: scale as f32,
                    ab,
                    first,
                    len,
                };
                spans.push((span, geometry));
            }
        };
        let cut = Cut {
            kernel: kernel::Cut {
                cmin: 0.0,
                power: Power::Linear,
            },
            span_cos,
        };
        match &self.shape {
            Shape::Equirect { width, rows, .. } => {
                let width = *width;
                let cap = cut.span_cos.map(|k| EquirectCap::new(r, k));
                let row_range = cap.map_or(0..=rows.len() - 1, |c| c.rows(rows.len()));
                for j in row_range {
                    let row = &rows[j];
                    let columns =
                        cap.map_or(Columns::All, |c| c.columns(row.cos_t, row.sin_t, width));
                    let geometry = Geometry {
                        p: DVec3::new(row.sin_t, 0.0, 0.0),
                        q: DVec3::new(0.0, 0.0, row.sin_t),
                        r: DVec3::new(0.0, row.cos_t, 0.0),
                    };
                    for range in columns.ranges(width) {
                        let first = j * width + range.start;
                        push(geometry, row.solid_angle, range.start, first, range.len());
                    }
                }
            }
            Shape::Cube { size, row_caps, .. } => {
                let size = *size;
                let sin_k = cut.span_cos.map(|k| (1.0 - k * k).max(0.0).sqrt());
                for face in Face::ALL {
                    let (sa, ta, na) = face.axes();
                    let (rs, rt, rn) = (r.dot(sa), r.dot(ta), r.dot(na));
                    let rows = cut
                        .span_cos
                        .map_or(Columns::All, |k| face_rows(rt, rn, k, size));
                    for j in rows.ranges(size).into_iter().flatten() {
                        if let (Some(k), Some(sin_k)) = (cut.span_cos, sin_k) {
                            if !row_caps[face.index() * size + j].may_meet(r, k, sin_k) {
                                continue;
                            }
                        }
                        let t = texel_centre(j, size);
                        let (p, q) = (rs, rt * t + rn);
                        let columns = cut.span_cos.map_or(Columns::All, |k| {
                            face_row_columns(p, q, 1.0 + t * t, k, size)
                        });
                        let row_start = (face.index() * size + j) * size;
                        let geometry = Geometry {
                            p: sa,
                            q: ta * t + na,
                            r: DVec3::ZERO,
                        };
                        for range in columns.ranges(size) {
                            let first = row_start + range.start;
                            push(geometry, 1.0, first, first, range.len());
                        }
                    }
                }
            }
        }
    }

    /// The exact `f64` value for a lobe whose `f32` weights would underflow
    /// (narrower than the input's texels): every weight is taken relative to
    /// the largest, `(c_t / c_max)^e`, which the normalisation allows, so
    /// the sum tends to the nearest texel as `e` grows. With a cut-off, only
    /// texels at or above it count, unless none is.
    /// Also says whether the cut-off left no texel (an empty cone).
    ///
    /// For GGX (a rational lobe, no power) the weights are
    /// `w(c_t) / w(c_max)` in `f64`, and the cap is where they fall under
    /// 2^-80 of the least peak weight.
    fn narrow_lobe_value(&self, r: DVec3, lobe: Lobe, cmin: Option<f64>) -> (Rgb, bool) {
        let exponent = lobe.exponent();
        let grid = self.map.grid();
        // Only texels near the peak matter: the nearest centre is within the
        // largest texel radius, so c_max >= cos(radius), and a texel with
        // c < cos(radius) 2^(-80 / e) weighs under 2^-80 of it. The spans of
        // that cap (conservative, see bounds.rs) hold every texel that counts.
        let near = match lobe {
            Lobe::Ggx { .. } => {
                lobe.cos_at_weight(FLUSH_WEIGHT * lobe.weight(self.max_texel_radius.cos()))
            }
            _ => self.max_texel_radius.cos() * FLUSH_WEIGHT.powf(1.0 / exponent),
        };
        let mut spans = Vec::new();
        self.spans(r, Some(near - COS_MARGIN), &mut spans);
        let texels: Vec<(usize, f64)> = spans
            .iter()
            .flat_map(|(span, _)| span.first..span.first + span.len)
            .map(|t| (t, grid.texel_dir(t).dot(r)))
            .collect();
        let c_max = texels.iter().map(|&(_, c)| c).fold(f64::MIN, f64::max);
        let empty = cmin.is_some_and(|k| c_max < k);
        let cut = cmin.filter(|_| !empty).unwrap_or(0.0);
        let mut weight = 0.0;
        let mut rgb = [0.0f64; 3];
        for &(t, c) in &texels {
            if c > 0.0 && c >= cut {
                let relative = match lobe {
                    Lobe::Ggx { .. } => lobe.weight(c) / lobe.weight(c_max),
                    _ => (exponent * (c / c_max).ln()).exp(),
                };
                let w = relative * grid.texel_solid_angle(t);
                weight += w;
                for (k, sum) in rgb.iter_mut().enumerate() {
                    *sum += w * self.map.texels()[t][k] as f64;
                }
            }
        }
        (rgb.map(|v| (v / weight) as f32), empty)
    }
}

/// How a span's cosine constants follow from the lobe axis `r`:
/// `p = r.P`, `q = r.Q`, `r0 = r.R` (see the module documentation), so one
/// span list serves every output texel of a block.
#[derive(Clone, Copy, Debug)]
struct Geometry {
    p: DVec3,
    q: DVec3,
    r: DVec3,
}

/// Most output texels that share one span list.
const MAX_BLOCK: usize = 16;

/// Output texels are grouped into blocks no wider than this many times
/// `sqrt(input texel angle * output texel angle)`. A block's span list is
/// computed once for the cap widened by the block's radius `delta`: that
/// costs about `2 delta / a` more (masked) evaluations for a cone of
/// radius `a`, and saves all but one span computation per block. With a
/// span computation costing about 40 evaluations per row (measured), the
/// total is least near this width, whatever `a` is.
const BLOCK_WIDTH: f64 = 5.0;

/// Lobe weights below this are dropped (`2^-80`).
const FLUSH_WEIGHT: f64 = 1.0 / (1u128 << 80) as f64;

/// Smallest guaranteed peak weight for which the `f32` kernel is used
/// (`2^-20`): the weights flushed below [`FLUSH_WEIGHT`], at most `4 pi` of
/// solid angle in all, then stay under `2^-60 4 pi / dw` of the peak
/// texel's weight, below 1e-11 for texels of `dw > 1e-6` (maps up to
/// 4096 x 2048).
const NARROW_PEAK: f64 = 1.0 / (1u64 << 20) as f64;

/// The end of the block of output texels that starts at `start`: at most
/// [`MAX_BLOCK`] texels within `width` radians of the first.
fn block_end(dirs: &[DVec3], start: usize, width: f64) -> usize {
    let cos_width = width.min(std::f64::consts::PI).cos();
    let mut end = start + 1;
    while end < dirs.len() && end - start < MAX_BLOCK && dirs[end].dot(dirs[start]) >= cos_width {
        end += 1;
    }
    end
}

/// The largest angle between a texel's centre and its corners, over `grid`
/// (its texels are largest on the equator rows of an equirect map and in
/// the middle of a cube face, so one column or one face is enough).
fn max_texel_radius(grid: Grid) -> f64 {
    let texels: Vec<usize> = match grid {
        Grid::Equirect { width, height } => (0..height).map(|j| j * width).collect(),
        Grid::Cube { size } => (0..size * size).collect(),
    };
    let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)];
    texels
        .into_iter()
        .flat_map(|t| {
            let centre = grid.texel_dir(t);
            corners.map(|(ox, oy)| {
                grid.texel_point_dir(t, ox, oy)
                    .dot(centre)
                    .clamp(-1.0, 1.0)
                    .acos()
            })
        })
        .fold(0.0, f64::max)
}

/// The cut-off of one filter run.
struct Cut {
    /// What the kernel drops and how it weighs the rest.
    kernel: kernel::Cut,
    /// Cosine of the cap the spans must enclose, or `None` for every texel.
    span_cos: Option<f64>,
}

impl Cut {
    fn new(lobe: Lobe, bounds: Bounds) -> Cut {
        let power = match lobe.ggx_h() {
            Some(h) => Power::Ggx(h as f32),
            None => Power::of(lobe.exponent()),
        };
        // Weights below 2^-80 are flushed to 0 on every path: c^e < 2^-80
        // exactly when c < 2^(-80 / e). That keeps the powers, and their
        // products with solid angles (down to about 2^-38 on the largest
        // maps) and radiance, out of subnormal numbers, which cost a
        // microcode assist each (unbounded s = 80 ran at a third of the
        // speed of s = 10 with the cut at 2^-126).
        // (For GGX, where c / (1 + h (1 - c))^2 < 2^-80.)
        let flush = lobe.cos_at_weight(FLUSH_WEIGHT);
        match bounds {
            Bounds::Tolerance(eps) => {
                let cmin = lobe.cutoff_cos(eps);
                Cut {
                    kernel: kernel::Cut {
                        cmin: cmin.max(flush) as f32,
                        power,
                    },
                    span_cos: Some(cmin - COS_MARGIN),
                }
            }
            // Any positive cosine: the clamp max(0, c) of the lobe.
            Bounds::Off => Cut {
                kernel: kernel::Cut {
                    cmin: flush.max(f32::MIN_POSITIVE as f64) as f32,
                    power,
                },
                span_cos: None,
            },
        }
    }
}

/// The accurate method on a prepared source.
pub(crate) fn filter(
    source: &Source,
    lobe: Lobe,
    grid: Grid,
    bounds: Bounds,
    progress: &dyn Progress,
) -> (EnvMap, Stats) {
    let cut = Cut::new(lobe, bounds);
    let cmin = match bounds {
        Bounds::Tolerance(eps) => Some(lobe.cutoff_cos(eps)),
        Bounds::Off => None,
    };
    // Every output direction has an input texel centre within the largest
    // texel radius, so the lobe's peak weight is at least cos(radius)^e.
    // While that is above NARROW_PEAK the flushed weights are negligible;
    // below it, sum in f64.
    // A GGX lobe too sharp for f32 cosines is summed in f64 too.
    let narrow =
        lobe.weight(source.max_texel_radius.cos()) < NARROW_PEAK || !lobe.f32_cosines_suffice();
    let block_width = match cut.span_cos {
        Some(_) => BLOCK_WIDTH * (source.map.grid().texel_angle() * grid.texel_angle()).sqrt(),
        // Whole rows whatever the axis: any block shares them.
        None => f64::INFINITY,
    };
    let row_len = grid.row_len();
    let mut texels = vec![[0.0f32; 3]; grid.len()];
    let row_stats: Vec<Stats> = texels
        .par_chunks_mut(row_len)
        .enumerate()
        .map(|(row, out)| {
            let mut stats = Stats::default();
            let texels_in = source.texels();
            let dirs: Vec<DVec3> = (0..row_len)
                .map(|x| grid.texel_dir(row * row_len + x))
                .collect();
            let mut spans = Vec::new();
            let mut kernel_spans: Vec<Span> = Vec::new();
            let mut start = 0;
            while start < row_len {
                let end = block_end(&dirs, start, block_width);
                let block = &dirs[start..end];
                if !narrow {
                    // The union of the block's caps lies in the cap around
                    // its centre widened by its radius (triangle inequality).
                    let centre = block.iter().sum::<DVec3>().normalize();
                    let radius = block
                        .iter()
                        .map(|d| d.dot(centre).clamp(-1.0, 1.0).acos())
                        .fold(0.0, f64::max)
                        + 1e-9;
                    let span_cos = cut.span_cos.and_then(|k| {
                        let a = k.clamp(-1.0, 1.0).acos() + radius;
                        (a < std::f64::consts::PI).then(|| a.cos())
                    });
                    source.spans(centre, span_cos, &mut spans);
                }
                for (x, &r) in block.iter().enumerate() {
                    let texel = &mut out[start + x];
                    if narrow {
                        let (value, empty) = source.narrow_lobe_value(r, lobe, cmin);
                        stats.f64_texels += 1;
                        stats.empty_cones += u64::from(empty);
                        *texel = value;
                        continue;
                    }
                    kernel_spans.clear();
                    kernel_spans.extend(spans.iter().map(|(span, g)| Span {
                        p: r.dot(g.p) as f32,
                        q: r.dot(g.q) as f32,
                        r: r.dot(g.r) as f32,
                        ..*span
                    }));
                    let mut acc = Accumulator::new();
                    acc.add_spans(&cut.kernel, &texels_in, &kernel_spans);
                    acc.flush();
                    stats.evaluated += acc.evaluated;
                    stats.in_cone += acc.in_cone;
                    *texel = if acc.weight > 0.0 {
                        acc.rgb.map(|v| (v / acc.weight) as f32)
                    } else {
                        let (value, empty) = source.narrow_lobe_value(r, lobe, cmin);
                        stats.f64_texels += 1;
                        stats.empty_cones += u64::from(empty);
                        value
                    };
                }
                start = end;
            }
            progress.advance(1);
            stats
        })
        .collect();
    let stats = row_stats.iter().fold(Stats::default(), |a, b| a.plus(b));
    (
        EnvMap::new(grid, texels).expect("grid and texels agree"),
        stats,
    )
}
