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
//! With bounds, output texels are taken in square tiles (side chosen per
//! run by [`tile_side`]'s cost rule). A tile gathers once the input texels
//! of the cap that holds all its members' cones (bounds.rs's spans for
//! that cap, each trimmed to it): short runs are copied into one
//! contiguous run in the direction form `c = r_x x + r_y y + r_z z`, long
//! ones are read where they are in the layout's own form, and every
//! member then sums them with its own axis. The kernel still tests `c >= cmin` per texel,
//! so the tile decides only what is looked at. Without bounds every
//! output texel reads the spans of whole rows.
//!
//! Each output texel's sum runs over its texels in a fixed order (span
//! sums in `f32` lanes, folded into `f64` on a fixed schedule), and tiles
//! and rows depend on the output grid alone while they are spread over
//! threads, so the output bits do not depend on the thread count.

use super::bounds::{face_row_columns, face_rows, BoundingCap, Columns, EquirectCap, COS_MARGIN};
use super::kernel::{self, Accumulator, Power, Span, Texels};
use super::{Bounds, Lobe, Progress, Stats};
use crate::envmap::{EnvMap, Grid, Rgb, TexelTable};
use crate::sphere::{equirect_row_solid_angle, face_texel_dir, texel_centre, Face};
use glam::DVec3;
use rayon::prelude::*;
use std::borrow::Cow;
use std::sync::OnceLock;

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
    map: Cow<'a, EnvMap>,
    /// See [`max_texel_radius`].
    max_texel_radius: f64,
    shape: Shape,
    /// The radiance channels, for the equirect layout's own form (whose
    /// spans carry their row's solid angle); empty for a cube.
    radiance: [Vec<f32>; 3],
    /// Every texel's radiance times its solid angle, `L dw` (rounded once
    /// from `f64`): what a cube's spans and a tile's gathered texels sum
    /// (see [`kernel::Texels`]).
    weighted: [Vec<f32>; 3],
    /// Every texel's unit direction and solid angle, in texel order: what
    /// a tile gathers (see [`Tile`]).
    dir: [Vec<f32>; 3],
    solid_angle: Vec<f32>,
    /// The `f64` directions and solid angles of the narrow-lobe path, made
    /// on its first use.
    table: OnceLock<TexelTable>,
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
        Source::of(Cow::Borrowed(map))
    }

    /// The source of a map it keeps (a pyramid level of the reduced
    /// method, `reduced.rs`).
    pub(crate) fn owned(map: EnvMap) -> Source<'static> {
        Source::of(Cow::Owned(map))
    }

    /// The grid of the map it holds.
    pub(crate) fn grid(&self) -> Grid {
        self.map.grid()
    }

    fn of(map: Cow<'a, EnvMap>) -> Source<'a> {
        let texels = map.texels();
        let grid = map.grid();
        let solid_angle: Vec<f64> = match grid {
            // One face's, six times (`Grid::texel_solid_angle` is the same
            // on every face).
            Grid::Cube { size } => {
                let face: Vec<f64> = (0..size * size)
                    .into_par_iter()
                    .map(|t| grid.texel_solid_angle(t))
                    .collect();
                (0..6).flat_map(|_| face.iter().copied()).collect()
            }
            Grid::Equirect { .. } => (0..grid.len())
                .into_par_iter()
                .map(|t| grid.texel_solid_angle(t))
                .collect(),
        };
        let shape = match grid {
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
                // The factors are the same on every face: one face's, six
                // times.
                let face: Vec<(f32, f32)> = (0..size * size)
                    .into_par_iter()
                    .map(|t| {
                        let (s, t) = (texel_centre(t % size, size), texel_centre(t / size, size));
                        let len = (s * s + t * t + 1.0).sqrt();
                        ((s / len) as f32, (1.0 / len) as f32)
                    })
                    .collect();
                let six =
                    |k: fn(&(f32, f32)) -> f32| padded((0..6).flat_map(|_| face.iter().map(k)));
                let row_caps = (0..6 * size)
                    .into_par_iter()
                    .map(|row| {
                        let (face, j) = (Face::ALL[row / size], row % size);
                        let t = texel_centre(j, size);
                        BoundingCap::around(
                            face.point_dir(0.0, t).normalize(),
                            (0..size).map(|i| face_texel_dir(face, i, j, size)),
                        )
                    })
                    .collect();
                Shape::Cube {
                    size,
                    a: six(|f| f.0),
                    b: six(|f| f.1),
                    solid_angle: padded(solid_angle.iter().map(|&dw| dw as f32)),
                    row_caps,
                }
            }
        };
        let dirs: Vec<DVec3> = (0..grid.len())
            .into_par_iter()
            .map(|t| grid.texel_dir(t))
            .collect();
        let radiance = match grid {
            Grid::Equirect { .. } => [0, 1, 2].map(|k| padded(texels.iter().map(|t| t[k]))),
            Grid::Cube { .. } => [Vec::new(), Vec::new(), Vec::new()],
        };
        let weighted = [0, 1, 2].map(|k| {
            padded(
                texels
                    .iter()
                    .zip(&solid_angle)
                    .map(|(t, &dw)| (t[k] as f64 * dw) as f32),
            )
        });
        Source {
            map,
            max_texel_radius: max_texel_radius(grid),
            shape,
            radiance,
            weighted,
            dir: [0, 1, 2].map(|k| padded(dirs.iter().map(|d| d[k] as f32))),
            solid_angle: padded(solid_angle.iter().map(|&dw| dw as f32)),
            table: OnceLock::new(),
        }
    }

    /// The arrays the kernel reads.
    fn texels(&self) -> Texels<'_> {
        let (a, b, dw, [red, green, blue]) = match &self.shape {
            Shape::Equirect {
                cos_phi, sin_phi, ..
            } => (cos_phi, sin_phi, None, &self.radiance),
            Shape::Cube {
                a, b, solid_angle, ..
            } => (a, b, Some(&solid_angle[..]), &self.weighted),
        };
        Texels {
            a,
            b,
            z: None,
            dw,
            red,
            green,
            blue,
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
            kernel: kernel::Cut::new(0.0, Power::Linear),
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
        let table = self.table.get_or_init(|| TexelTable::new(self.map.grid()));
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
        // GGX's tails fall off polynomially, so its 2^-80 cap is nearly the
        // hemisphere: the cut-off cone, when it is tighter, bounds the
        // gathering instead (the texels outside it are dropped below), unless
        // it holds no texel centre, when the cap's texels decide.
        let gather = |cap: f64| {
            let mut spans = Vec::new();
            self.spans(r, Some(cap - COS_MARGIN), &mut spans);
            let texels: Vec<(usize, f64)> = spans
                .iter()
                .flat_map(|(span, _)| span.first..span.first + span.len)
                .map(|t| (t, table.dir(t).dot(r)))
                .collect();
            let c_max = texels.iter().map(|&(_, c)| c).fold(f64::MIN, f64::max);
            (texels, c_max)
        };
        let cone = cmin.filter(|&k| k > near);
        let (mut texels, mut c_max) = gather(cone.unwrap_or(near));
        if cone.is_some_and(|k| c_max < k) {
            (texels, c_max) = gather(near);
        }
        let empty = cmin.is_some_and(|k| c_max < k);
        let cut = cmin.filter(|_| !empty).unwrap_or(0.0);
        let mut weight = 0.0;
        let mut rgb = [0.0f64; 3];
        let peak = lobe.weight(c_max);
        for &(t, c) in &texels {
            if c > 0.0 && c >= cut {
                let relative = match lobe {
                    Lobe::Ggx { .. } => lobe.weight(c) / peak,
                    _ => (exponent * (c / c_max).ln()).exp(),
                };
                let w = relative * table.solid_angle(t);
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

impl Geometry {
    /// `span` with its cosine constants for the lobe axis `r`.
    #[inline]
    fn span_for(&self, r: DVec3, span: &Span) -> Span {
        Span {
            p: r.dot(self.p) as f32,
            q: r.dot(self.q) as f32,
            r: r.dot(self.r) as f32,
            ..*span
        }
    }
}

/// Lobe weights below this are dropped (`2^-80`).
const FLUSH_WEIGHT: f64 = 1.0 / (1u128 << 80) as f64;

/// Smallest guaranteed peak weight for which the `f32` kernel is used
/// (`2^-20`): the weights flushed below [`FLUSH_WEIGHT`], at most `4 pi` of
/// solid angle in all, then stay under `2^-60 4 pi / dw` of the peak
/// texel's weight, below 1e-11 for texels of `dw > 1e-6` (maps up to
/// 4096 x 2048).
const NARROW_PEAK: f64 = 1.0 / (1u64 << 20) as f64;

/// The largest angle between a texel's centre and its corners, over `grid`
/// (its texels are largest on the equator rows of an equirect map and in
/// the middle of a cube face, so one column or one face is enough).
///
/// Kept per grid once computed: a 256 cube's face is 262144 arc cosines,
/// and auto's plan asks for a few grids many times (scanning each time,
/// the cmft chain's plan took 0.23 s; now 0.019 s).
fn max_texel_radius(grid: Grid) -> f64 {
    static KNOWN: std::sync::Mutex<Vec<(Grid, f64)>> = std::sync::Mutex::new(Vec::new());
    let known = |k: &Vec<(Grid, f64)>| k.iter().find(|(g, _)| *g == grid).map(|&(_, r)| r);
    if let Some(r) = known(&KNOWN.lock().expect("not poisoned")) {
        return r;
    }
    let r = texel_radius_over(grid);
    KNOWN.lock().expect("not poisoned").push((grid, r));
    r
}

/// [`max_texel_radius`], computed.
fn texel_radius_over(grid: Grid) -> f64 {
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
                let kernel = match lobe.ggx_h() {
                    // Too sharp for f32 cosines: the distance form, on
                    // tiles that gather every run (see Tile::gather).
                    Some(h) if !lobe.f32_cosines_suffice() => {
                        kernel::Cut::ggx_near(cmin.max(flush), h as f32)
                    }
                    _ => kernel::Cut::new(cmin.max(flush) as f32, power),
                };
                Cut {
                    kernel,
                    span_cos: Some(cmin - COS_MARGIN),
                }
            }
            // Any positive cosine: the clamp max(0, c) of the lobe.
            Bounds::Off => Cut {
                kernel: kernel::Cut::new(flush.max(f32::MIN_POSITIVE as f64) as f32, power),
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
    // A GGX lobe too sharp for f32 cosines takes the distance form with
    // bounds (tiles gather the directions), and is summed in f64 without
    // them or when even the distances cannot resolve it.
    let narrow = sums_in_f64(source.map.grid(), lobe, bounds);
    let run = Run {
        source,
        cut: &cut,
        lobe,
        cmin,
        grid,
        progress,
    };
    let bands = match (cut.span_cos, narrow) {
        (Some(span_cos), false) => {
            let side = tile_side(source.map.grid(), grid, span_cos.clamp(-1.0, 1.0).acos());
            bands(grid, side)
                .into_par_iter()
                .map(|band| run.tiled_band(band, side, span_cos))
                .collect::<Vec<_>>()
        }
        _ => bands(grid, 1)
            .into_par_iter()
            .map(|band| run.row(band.start, narrow))
            .collect(),
    };
    let mut texels = Vec::with_capacity(grid.len());
    let mut stats = Stats::default();
    for (values, band_stats) in bands {
        texels.extend(values);
        stats = stats.plus(&band_stats);
    }
    (
        EnvMap::new(grid, texels).expect("grid and texels agree"),
        stats,
    )
}

/// Whether [`filter`] sums `lobe` in `f64` from an input on `grid` with
/// `bounds` (every output texel through [`Source::narrow_lobe_value`]):
/// when the lobe's guaranteed peak weight, at the largest texel radius, is
/// under [`NARROW_PEAK`], or when `f32` cannot resolve it: GGX below
/// roughness ~0.088 without bounds (the rows' own form has no directions
/// for the distance form), below ~0.011 with them.
pub(crate) fn sums_in_f64(grid: Grid, lobe: Lobe, bounds: Bounds) -> bool {
    let resolved = lobe.f32_cosines_suffice()
        || (matches!(bounds, Bounds::Tolerance(_)) && lobe.f32_distances_suffice());
    lobe.weight(max_texel_radius(grid).cos()) < NARROW_PEAK || !resolved
}

/// How [`filter`] forms a lobe's weights: the kernel path, which sets the
/// method's speed (auto's time model reads it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum WeightPath {
    /// A whole exponent by repeated squaring (irradiance's linear weight
    /// too).
    Whole,
    /// A real exponent by the narrow-cone series (`kernel.rs`).
    Series,
    /// A real exponent by `exp2(e log2 c)`.
    Real,
    /// GGX in `f32`.
    Ggx,
    /// Every output texel summed in `f64` ([`sums_in_f64`]).
    F64,
}

/// The [`WeightPath`] of `lobe` from an input on `grid` with `bounds`,
/// decided as [`filter`] decides it.
pub(crate) fn weight_path(grid: Grid, lobe: Lobe, bounds: Bounds) -> WeightPath {
    if sums_in_f64(grid, lobe, bounds) {
        return WeightPath::F64;
    }
    let cut = Cut::new(lobe, bounds).kernel;
    match cut.power {
        Power::Ggx(_) | Power::GgxNear(_) => WeightPath::Ggx,
        Power::Real(_) if cut.takes_series() => WeightPath::Series,
        Power::Real(_) => WeightPath::Real,
        Power::Linear | Power::Integer(_) => WeightPath::Whole,
    }
}

/// What every output texel of one filter run shares.
struct Run<'s, 'a> {
    source: &'s Source<'a>,
    cut: &'s Cut,
    lobe: Lobe,
    /// The lobe's cut-off cosine, `None` without bounds.
    cmin: Option<f64>,
    grid: Grid,
    progress: &'s dyn Progress,
}

/// Output rows `start..start + len` (each of [`Grid::row_len`] texels),
/// never across a cube face's edge.
#[derive(Clone, Copy, Debug)]
struct Band {
    start: usize,
    len: usize,
}

/// The output's rows in bands of `side` rows (fewer at a face's or the
/// map's end), top to bottom.
fn bands(grid: Grid, side: usize) -> Vec<Band> {
    let per_face = match grid {
        Grid::Cube { size } => size,
        Grid::Equirect { height, .. } => height,
    };
    (0..grid.rows())
        .step_by(per_face)
        .flat_map(|face_start| {
            (0..per_face).step_by(side).map(move |j| Band {
                start: face_start + j,
                len: side.min(per_face - j),
            })
        })
        .collect()
}

impl Run<'_, '_> {
    /// The value at `r` summed in `f64` relative to the nearest texel (the
    /// narrow-lobe path, and the fallback for an empty cone), counted.
    fn f64_value(&self, r: DVec3, stats: &mut Stats) -> Rgb {
        let (value, empty) = self.source.narrow_lobe_value(r, self.lobe, self.cmin);
        stats.f64_texels += 1;
        stats.empty_cones += u64::from(empty);
        value
    }

    /// One output row without tiles: every texel in `f64` (narrow lobes),
    /// or, without bounds, the spans of whole rows.
    fn row(&self, row: usize, narrow: bool) -> (Vec<Rgb>, Stats) {
        let mut stats = Stats::default();
        let row_len = self.grid.row_len();
        let texels_in = self.source.texels();
        let mut spans = Vec::new();
        if !narrow {
            // Without bounds every axis gets the same spans.
            self.source.spans(DVec3::Y, None, &mut spans);
        }
        let mut kernel_spans = Vec::new();
        let out = (0..row_len)
            .map(|x| {
                let r = self.grid.texel_dir(row * row_len + x);
                if narrow {
                    return self.f64_value(r, &mut stats);
                }
                kernel_spans.clear();
                kernel_spans.extend(spans.iter().map(|(span, g)| g.span_for(r, span)));
                let mut acc = Accumulator::new();
                acc.add_spans(&self.cut.kernel, &texels_in, &kernel_spans);
                acc.flush();
                self.finish(r, &acc, &mut stats)
            })
            .collect();
        self.progress.advance(1);
        (out, stats)
    }

    /// An output texel's value from its sums (or from the `f64` path when
    /// they hold no weight), counted.
    fn finish(&self, r: DVec3, acc: &Accumulator, stats: &mut Stats) -> Rgb {
        stats.evaluated += acc.evaluated;
        stats.in_cone += acc.in_cone;
        if acc.weight > 0.0 {
            acc.rgb.map(|v| (v / acc.weight) as f32)
        } else {
            self.f64_value(r, stats)
        }
    }

    /// One band of output rows in tiles of `side` x `side` texels, each
    /// tile summing the texels it gathered for the cap of cosine
    /// `span_cos` around every one of its texels.
    fn tiled_band(&self, band: Band, side: usize, span_cos: f64) -> (Vec<Rgb>, Stats) {
        let mut stats = Stats::default();
        let row_len = self.grid.row_len();
        let mut out = vec![[0.0f32; 3]; band.len * row_len];
        let mut tile = Tile::default();
        let mut spans = Vec::new();
        let mut accs = Vec::new();
        let mut kernel_spans = Vec::new();
        for col in (0..row_len).step_by(side) {
            let cols = side.min(row_len - col);
            // Output texels of the tile, row-major: (index in `out`, axis).
            let members: Vec<(usize, DVec3)> = (0..band.len)
                .flat_map(|j| (col..col + cols).map(move |i| j * row_len + i))
                .map(|o| (o, self.grid.texel_dir(band.start * row_len + o)))
                .collect();
            let (centre, tile_cos) = tile_cap(members.iter().map(|&(_, d)| d), span_cos);
            // The distance form reads directions, which only gathered
            // runs carry: gather them all.
            let pack_all = matches!(self.cut.kernel.power, Power::GgxNear(_));
            tile.gather(self.source, centre, tile_cos, pack_all, &mut spans);
            accs.clear();
            accs.resize_with(members.len(), Accumulator::new);
            // Segment by segment, every member: a segment stays in cache
            // while the tile's members sum it.
            let packed = tile.texels();
            for first in (0..tile.len).step_by(SEGMENT_TEXELS) {
                let len = SEGMENT_TEXELS.min(tile.len - first);
                for (acc, &(_, r)) in accs.iter_mut().zip(&members) {
                    let span = axis_span(r, first, len);
                    acc.add_spans(&self.cut.kernel, &packed, &[span]);
                }
            }
            let in_place = self.source.texels();
            for segment in segments(&tile.long) {
                for (acc, &(_, r)) in accs.iter_mut().zip(&members) {
                    kernel_spans.clear();
                    kernel_spans.extend(segment.iter().map(|(span, g)| g.span_for(r, span)));
                    acc.add_spans(&self.cut.kernel, &in_place, &kernel_spans);
                }
            }
            for (acc, &(o, r)) in accs.iter_mut().zip(&members) {
                acc.flush();
                out[o] = self.finish(r, acc, &mut stats);
            }
        }
        self.progress.advance(band.len as u64);
        (out, stats)
    }
}

/// The cap holding the caps of cosine `span_cos` around every one of
/// `members` (unit, at least one): its centre and cosine, `None` when it
/// is the whole sphere. By the triangle inequality the union lies in the
/// cap around the members' mean direction widened by their largest
/// angle from it (plus 1e-9 rad against the rounding of that angle).
fn tile_cap(members: impl Iterator<Item = DVec3> + Clone, span_cos: f64) -> (DVec3, Option<f64>) {
    let first = members.clone().next().expect("a tile has members");
    let centre = members
        .clone()
        .sum::<DVec3>()
        .try_normalize()
        .unwrap_or(first);
    let radius = members
        .map(|d| d.dot(centre).clamp(-1.0, 1.0).acos())
        .fold(0.0, f64::max)
        + 1e-9;
    let a = span_cos.clamp(-1.0, 1.0).acos() + radius;
    (centre, (a < std::f64::consts::PI).then(|| a.cos()))
}

/// Texels summed by all of a tile's members before the next ones: 8192
/// gathered texels are 224 KiB, well inside a core's L2 cache.
const SEGMENT_TEXELS: usize = 8192;

/// The span of `len` texels from `first` on, in the direction form, for
/// the axis `r`.
fn axis_span(r: DVec3, first: usize, len: usize) -> Span {
    Span {
        p: r.x as f32,
        q: r.y as f32,
        r: r.z as f32,
        scale: 1.0,
        ab: first,
        first,
        len,
    }
}

/// `runs` in order, cut into segments of at most [`SEGMENT_TEXELS`]
/// texels (a longer run is split).
fn segments(runs: &[(Span, Geometry)]) -> Vec<Vec<(Span, Geometry)>> {
    let mut all = Vec::new();
    let mut current = Vec::new();
    let mut total = 0;
    for &(span, geometry) in runs {
        let mut done = 0;
        while done < span.len {
            let take = (span.len - done).min(SEGMENT_TEXELS - total);
            let piece = Span {
                ab: span.ab + done,
                first: span.first + done,
                len: take,
                ..span
            };
            current.push((piece, geometry));
            (done, total) = (done + take, total + take);
            if total == SEGMENT_TEXELS {
                all.push(std::mem::take(&mut current));
                total = 0;
            }
        }
    }
    if !current.is_empty() {
        all.push(current);
    }
    all
}

/// The input texels a tile of output texels can reach. Short runs are
/// gathered into one contiguous run, which each member then streams as
/// one long span where the rows' own spans would be many short ones (a
/// lobe of s = 513 on a 256 cube crosses about 55 rows of about 45
/// texels: there the per-span work and each span's padded last chunk cost
/// more than the sums). Long runs are summed where they are.
///
/// A texel is taken when it lies in the spans of the tile's cap (see
/// bounds.rs) and its centre, within [`GATHER_MARGIN`], in the cap
/// itself: each span is trimmed at both ends to the first and last such
/// texel, so nothing between them is ever dropped.
#[derive(Default)]
struct Tile {
    dir: [Vec<f32>; 3],
    solid_angle: Vec<f32>,
    rgb: [Vec<f32>; 3],
    /// Texels gathered (the arrays hold at least [`kernel::LANES`] more,
    /// zero).
    len: usize,
    /// The long runs, summed in place in the source's own form.
    long: Vec<(Span, Geometry)>,
}

/// How far (in cosine) a gathered texel's centre may lie outside the
/// tile's cap: above the rounding of the `f64` dot product of the tile's
/// centre with a texel direction stored in `f32` (at most `2^-24` relative
/// per component, so `2^-24 |centre| |dir|` by Cauchy-Schwarz, 6e-8).
const GATHER_MARGIN: f64 = 1e-6;

/// Runs at least this long are summed in place rather than gathered:
/// their padding and per-span work are small next to their sums, and the
/// source's own form reads less (an equirect row shares its `cos phi`,
/// `sin phi` and solid angle).
const LONG_RUN: usize = 256;

/// Gathered runs are copied in whole multiples of this many floats (one
/// AVX-512 register), so a copy may spill past its run into the next one
/// or the padding. One `copy_from_slice` per run and array: against a loop
/// of 16-float chunk copies with their bounds checks, 0.93-0.99 of the CPU
/// time on the cmft ladder's top four levels (mostly within the noise).
const COPY_CHUNK: usize = 16;

/// Copies `src[from..from + len]` to `dst[at..at + len]` in whole chunks
/// of [`COPY_CHUNK`]: the last chunk may write past `at + len` (the next
/// run, or the padding, overwrites it) and read past `from + len` (into
/// the source's padding).
#[inline(always)]
fn copy_run(dst: &mut [f32], at: usize, src: &[f32], from: usize, len: usize) {
    // One copy of the whole rounded length (the library's vector memcpy),
    // not a loop of chunk copies each with its bounds checks.
    let whole = len.div_ceil(COPY_CHUNK) * COPY_CHUNK;
    dst[at..at + whole].copy_from_slice(&src[from..from + whole]);
}

impl Tile {
    /// Gathers the texels of `source` for the cap `{w : centre.w >=
    /// tile_cos}` (every texel for `None`), the long runs too with
    /// `pack_all`; `spans` is scratch space.
    fn gather(
        &mut self,
        source: &Source,
        centre: DVec3,
        tile_cos: Option<f64>,
        pack_all: bool,
        spans: &mut Vec<(Span, Geometry)>,
    ) {
        let long_run = if pack_all { usize::MAX } else { LONG_RUN };
        source.spans(centre, tile_cos, spans);
        let [x, y, z] = &source.dir;
        let inside = |t: usize| {
            tile_cos.is_none_or(|k| {
                centre.x * x[t] as f64 + centre.y * y[t] as f64 + centre.z * z[t] as f64
                    >= k - GATHER_MARGIN
            })
        };
        let short: usize = spans
            .iter()
            .map(|(span, _)| span.len)
            .filter(|&len| len < long_run)
            .sum();
        let room = short + kernel::LANES + COPY_CHUNK;
        for v in self.dir.iter_mut().chain(self.rgb.iter_mut()) {
            if v.len() < room {
                v.resize(room, 0.0);
            }
        }
        if self.solid_angle.len() < room {
            self.solid_angle.resize(room, 0.0);
        }
        let rgb = &source.weighted;
        self.long.clear();
        let mut n = 0;
        for (span, geometry) in spans.iter() {
            let (mut lo, mut hi) = (span.first, span.first + span.len);
            while lo < hi && !inside(lo) {
                lo += 1;
            }
            while hi > lo && !inside(hi - 1) {
                hi -= 1;
            }
            let len = hi - lo;
            if span.len >= long_run {
                if len > 0 {
                    let trimmed = Span {
                        ab: span.ab + (lo - span.first),
                        first: lo,
                        len,
                        ..*span
                    };
                    self.long.push((trimmed, *geometry));
                }
                continue;
            }
            let arrays = self.dir.iter_mut().zip(&source.dir);
            for (to, from) in arrays.chain(self.rgb.iter_mut().zip(rgb)) {
                copy_run(to, n, from, lo, len);
            }
            copy_run(&mut self.solid_angle, n, &source.solid_angle, lo, len);
            n += len;
        }
        self.len = n;
        for v in self.dir.iter_mut().chain(self.rgb.iter_mut()) {
            v[n..n + kernel::LANES].fill(0.0);
        }
        self.solid_angle[n..n + kernel::LANES].fill(0.0);
    }

    /// The gathered texels as the kernel reads them: the cosine to axis
    /// `r` is `r_x x + r_y y + r_z z`.
    fn texels(&self) -> Texels<'_> {
        Texels {
            a: &self.dir[0],
            b: &self.dir[1],
            z: Some(&self.dir[2]),
            dw: Some(&self.solid_angle),
            red: &self.rgb[0],
            green: &self.rgb[1],
            blue: &self.rgb[2],
        }
    }
}

/// Tile sides to choose from.
const TILE_SIDES: [usize; 9] = [1, 2, 3, 4, 6, 8, 12, 16, 24];

/// Cost of gathering one texel into a tile, in lobe evaluations.
const GATHER_COST: f64 = 3.0;

/// Cost of one input row's span (the quadratic of bounds.rs), in lobe
/// evaluations.
const ROW_COST: f64 = 150.0;

/// The tile side for lobes whose cone has radius `cone` (radians) from an
/// input on `input` onto `output`. A tile of side `T` gathers the cone
/// widened by its half-diagonal `delta_T`, which every member evaluates,
/// and pays for the gathering and the spans once for all its members: in
/// all about `tiles(T) (g n(cone + delta_T) + 150 rows) + N_out n(cone +
/// delta_T)` evaluations, with `n(a)` the input texels in a cap of radius
/// `a`, `g` [`GATHER_COST`] and `tiles(T)` the tiles that cover the
/// output's faces, those cut short at a face's edge included (a side that
/// does not divide the face leaves narrow tiles there, each paying a whole
/// gather: cmft's s = 22.5 at 16 took 0.25-0.47 s with tiles of 3 and 0.14 s
/// with tiles of 4). The side with the least is taken; it is the same for
/// every tile, so it depends on the grids and the lobe alone.
fn tile_side(input: Grid, output: Grid, cone: f64) -> usize {
    use std::f64::consts::{FRAC_1_SQRT_2, PI};
    // Largest distance between neighbouring texel centres: 2 / N radians
    // at a cube face's centre, pi / H along an equirect row's equator.
    let spacing = match output {
        Grid::Cube { size } => 2.0 / size as f64,
        Grid::Equirect { height, .. } => PI / height as f64,
    };
    // Rows and columns of one face, and the faces.
    let (face_rows, face_cols, faces) = match output {
        Grid::Cube { size } => (size, size, 6),
        Grid::Equirect { width, height } => (height, width, 1),
    };
    let cost = |side: usize| {
        let delta = (side - 1) as f64 * FRAC_1_SQRT_2 * spacing;
        let a = (cone + delta).min(PI);
        let texels = input.len() as f64 * (1.0 - a.cos()) / 2.0;
        let rows = (2.0 * a / input.texel_angle() + 2.0).min(input.rows() as f64);
        let tiles = (faces * face_rows.div_ceil(side) * face_cols.div_ceil(side)) as f64;
        tiles * (GATHER_COST * texels + ROW_COST * rows) + output.len() as f64 * texels
    };
    let most = face_rows.min(face_cols);
    TILE_SIDES
        .into_iter()
        .filter(|&side| side <= most.max(1))
        .min_by(|&a, &b| cost(a).total_cmp(&cost(b)))
        .unwrap_or(1)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_texel_radius_is_kept_per_grid() {
        // On paper: a 1-texel cube face reaches from its centre to a
        // corner, acos(1 / sqrt 3); a 2 x 1 equirect texel from the
        // equator to the poles, pi / 2.
        let face = max_texel_radius(Grid::Cube { size: 1 });
        assert!(
            (face - (1.0f64 / 3.0).sqrt().acos()).abs() < 1e-12,
            "{face}"
        );
        let half = max_texel_radius(Grid::equirect(1));
        assert!((half - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "{half}");
        // Asked again, in any order, each grid gets its own.
        for grid in [
            Grid::Cube { size: 8 },
            Grid::equirect(8),
            Grid::Cube { size: 1 },
            Grid::Cube { size: 8 },
        ] {
            assert_eq!(max_texel_radius(grid), texel_radius_over(grid));
        }
    }

    use super::*;
    use proptest::prelude::*;
    use std::collections::HashSet;

    /// A texel's key: the bits of its stored direction (distinct texels of
    /// these small grids have distinct directions).
    fn key(source: &Source, t: usize) -> [u32; 3] {
        source.dir.each_ref().map(|v| v[t].to_bits())
    }

    /// The tile of `members` gathers every texel that the kernel could keep
    /// for any of them, each once: with `cmin` the kernel keeps `c_f32 >=
    /// cmin`, and `c_f32` is within 5e-7 of the exact cosine (bounds.rs),
    /// so every texel with `c >= cmin - 5e-7` for some member must be in.
    /// On a cube, where the cap (`k > 0`) meets each face row in one
    /// interval, the runs are trimmed to it: no gathered centre lies
    /// outside it by more than the margin. (An equirect span that bounds.rs
    /// widens to the whole row keeps the row: conservative, a few texels
    /// looser.)
    fn check_tile(input: &EnvMap, members: &[DVec3], cmin: f64) -> Result<(), TestCaseError> {
        let cube = matches!(input.grid(), Grid::Cube { .. });
        let source = Source::new(input);
        let (centre, tile_cos) = tile_cap(members.iter().copied(), cmin - COS_MARGIN);
        let mut tile = Tile::default();
        tile.gather(&source, centre, tile_cos, false, &mut Vec::new());
        let mut gathered = HashSet::new();
        let mut count = tile.len;
        for i in 0..tile.len {
            gathered.insert(tile.dir.each_ref().map(|v| v[i].to_bits()));
            let d = DVec3::new(
                tile.dir[0][i] as f64,
                tile.dir[1][i] as f64,
                tile.dir[2][i] as f64,
            );
            if let Some(k) = tile_cos.filter(|&k| k > 0.0 && cube) {
                prop_assert!(d.dot(centre) >= k - 2.0 * GATHER_MARGIN, "untrimmed texel");
            }
        }
        for (span, _) in &tile.long {
            gathered.extend((span.first..span.first + span.len).map(|t| key(&source, t)));
            count += span.len;
        }
        prop_assert_eq!(gathered.len(), count, "a texel gathered twice");
        let grid = input.grid();
        for t in 0..grid.len() {
            let d = grid.texel_dir(t);
            if members.iter().any(|r| r.dot(d) >= cmin - 5e-7) {
                prop_assert!(
                    gathered.contains(&key(&source, t)),
                    "{grid:?} texel {t} missing, cmin = {cmin}, members {members:?}"
                );
            }
        }
        Ok(())
    }

    fn unit() -> impl Strategy<Value = DVec3> {
        (-1.0f64..1.0, 0.0f64..(2.0 * std::f64::consts::PI)).prop_map(|(y, phi)| {
            let s = (1.0 - y * y).sqrt();
            DVec3::new(s * phi.cos(), y, s * phi.sin())
        })
    }

    /// A tile: one direction and up to five more within `spread` of it.
    fn members() -> impl Strategy<Value = Vec<DVec3>> {
        (unit(), 0.0f64..0.4, prop::collection::vec(unit(), 0..6)).prop_map(
            |(first, spread, others)| {
                std::iter::once(first)
                    .chain(others.iter().map(|o| (first + *o * spread).normalize()))
                    .collect()
            },
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn cube_tiles_gather_every_texel_their_members_can_keep(
            tile in members(),
            cmin in 0.0f64..0.9999,
        ) {
            check_tile(&EnvMap::constant(Grid::Cube { size: 12 }, [1.0; 3]), &tile, cmin)?;
        }

        #[test]
        fn equirect_tiles_gather_every_texel_their_members_can_keep(
            tile in members(),
            cmin in 0.0f64..0.9999,
        ) {
            check_tile(&EnvMap::constant(Grid::equirect(24), [1.0; 3]), &tile, cmin)?;
        }
    }

    #[test]
    fn tiles_gather_long_rows_in_place_and_short_ones_packed() {
        // A 1024 x 512 map's equator rows are long runs for a wide cap and
        // short ones for a narrow cap: both kinds, and the cover, hold.
        let input = EnvMap::constant(Grid::equirect(1024), [1.0; 3]);
        let source = Source::new(&input);
        let mut tile = Tile::default();
        for (cmin, long) in [(0.5, true), (0.999, false)] {
            let r = DVec3::new(1.0, 0.1, 0.2).normalize();
            let (centre, tile_cos) = tile_cap([r].into_iter(), cmin - COS_MARGIN);
            tile.gather(&source, centre, tile_cos, false, &mut Vec::new());
            assert_eq!(!tile.long.is_empty(), long, "cmin = {cmin}");
            assert!(long || tile.len > 0, "cmin = {cmin}");
            let held = tile.len + tile.long.iter().map(|(s, _)| s.len).sum::<usize>();
            let want = (0..input.grid().len())
                .filter(|&t| input.grid().texel_dir(t).dot(r) >= cmin - 5e-7)
                .count();
            // Trimmed to the cap: no more than its texels and the ones
            // within the margins of its edge.
            assert!(held >= want && held <= want + want / 50, "{held} vs {want}");
        }
    }

    #[test]
    fn tile_sides_follow_the_cost_rule() {
        // The cmft ladder's top levels from a 256 cube: a narrow cone at the
        // input's own size takes large tiles (the gather dominates), and
        // so does a cap that is the whole sphere (no cost in widening it);
        // a cone much narrower than the output's texels (0.05 rad against
        // 0.25) takes tiles of one: two by two would widen it to 0.23 rad,
        // 20 times the texels.
        let input = Grid::Cube { size: 256 };
        let cone = |s: f64| Lobe::Phong { shininess: s }.cutoff_cos(1e-5).acos();
        assert!(tile_side(input, Grid::Cube { size: 256 }, cone(513.0)) >= 4);
        assert_eq!(
            tile_side(input, Grid::Cube { size: 8 }, std::f64::consts::PI),
            8
        );
        assert_eq!(tile_side(input, Grid::Cube { size: 8 }, 0.05), 1);
        // A side that leaves narrow tiles at the face's edges pays a whole
        // gather for each: cmft's s = 22.5 at 16 takes a side that divides
        // 16 (it took 3 before the rule counted them).
        let side = tile_side(input, Grid::Cube { size: 16 }, cone(22.53));
        assert_eq!(16 % side, 0, "side {side}");
    }
}
