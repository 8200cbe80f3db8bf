//! The input of the accurate method laid out for the kernel, and the spans
//! of it that a cap reaches.
//!
//! Rules:
//!
//! - The input is laid out once ([`Source::new`]) as structure-of-arrays,
//!   padded by [`super::kernel::LANES`] texels, in the layout's own form:
//!   an equirect row's `cos phi`, `sin phi` shared by every row with the
//!   row's solid angle as the span's scale; a cube texel's `a = s / len`,
//!   `b = 1 / len` with its own solid angle (radiance stored as `L dw`).
//!   Every texel's direction and solid angle are kept too, for the tiles.
//! - [`Source::spans`] lists the spans a cap reaches in a fixed order (rows
//!   top to bottom, faces in order), each with the [`Geometry`] that gives
//!   its cosine constants for any axis: one list serves every output
//!   texel of a tile or row.
//! - Lobes narrower than the input's texels are summed here in `f64`
//!   ([`Source::narrow_lobe_value`]), relative to the nearest texel.

use super::super::bounds::{
    face_row_columns, face_rows, BoundingCap, Columns, EquirectCap, COS_MARGIN,
};
use super::super::Lobe;
use super::kernel::{self, Span, Texels};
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
    pub(super) weighted: [Vec<f32>; 3],
    /// Every texel's unit direction and solid angle, in texel order: what
    /// a tile gathers (see [`Tile`]).
    pub(super) dir: [Vec<f32>; 3],
    pub(super) solid_angle: Vec<f32>,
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
    pub(super) fn texels(&self) -> Texels<'_> {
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
    pub(super) fn spans(&self, r: DVec3, span_cos: Option<f64>, spans: &mut Vec<(Span, Geometry)>) {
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
        match &self.shape {
            Shape::Equirect { width, rows, .. } => {
                let width = *width;
                let cap = span_cos.map(|k| EquirectCap::new(r, k));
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
                let sin_k = span_cos.map(|k| (1.0 - k * k).max(0.0).sqrt());
                for face in Face::ALL {
                    let (sa, ta, na) = face.axes();
                    let (rs, rt, rn) = (r.dot(sa), r.dot(ta), r.dot(na));
                    let rows = span_cos.map_or(Columns::All, |k| face_rows(rt, rn, k, size));
                    for j in rows.ranges(size).into_iter().flatten() {
                        if let (Some(k), Some(sin_k)) = (span_cos, sin_k) {
                            if !row_caps[face.index() * size + j].may_meet(r, k, sin_k) {
                                continue;
                            }
                        }
                        let t = texel_centre(j, size);
                        let (p, q) = (rs, rt * t + rn);
                        let columns = span_cos.map_or(Columns::All, |k| {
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
    pub(super) fn narrow_lobe_value(&self, r: DVec3, lobe: Lobe, cmin: Option<f64>) -> (Rgb, bool) {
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
pub(super) struct Geometry {
    pub(super) p: DVec3,
    pub(super) q: DVec3,
    pub(super) r: DVec3,
}

impl Geometry {
    /// `span` with its cosine constants for the lobe axis `r`.
    #[inline]
    pub(super) fn span_for(&self, r: DVec3, span: &Span) -> Span {
        Span {
            p: r.dot(self.p) as f32,
            q: r.dot(self.q) as f32,
            r: r.dot(self.r) as f32,
            ..*span
        }
    }
}

/// Lobe weights below this are dropped (`2^-80`).
pub(super) const FLUSH_WEIGHT: f64 = 1.0 / (1u128 << 80) as f64;

/// The largest angle between a texel's centre and its corners, over `grid`
/// (its texels are largest on the equator rows of an equirect map and in
/// the middle of a cube face, so one column or one face is enough).
///
/// Kept per grid once computed: a 256 cube's face is 262144 arc cosines,
/// and auto's plan asks for a few grids many times (scanning each time,
/// the cmft chain's plan took 0.23 s; now 0.019 s).
pub(super) fn max_texel_radius(grid: Grid) -> f64 {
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
pub(super) fn texel_radius_over(grid: Grid) -> f64 {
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
