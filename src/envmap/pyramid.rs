//! Box-filtered pyramids (MIP maps) of a map, the input of the mipmap
//! prefilter (THEORY section 5).
//!
//! Level 0 is the map itself. Each next level averages the texels of the
//! one before over its own texels' footprints, every finer texel weighted
//! by the *exact* solid angle it shares with the coarser one, down to one
//! texel per side:
//!
//! ```text
//!   equirect  2H x H -> H x H/2 -> ... -> 2 x 1     (side = rows)
//!   cube      6 N x N -> 6 N/2 x N/2 -> ... -> 6 1 x 1   (side = face size)
//!
//!   halving:  +----+----+          +---------+
//!             | a  | b  |   ->     | (a wa + b wb + c wc + d wd)
//!             +----+----+          |   / (wa + wb + wc + wd)
//!             | c  | d  |          +---------+   w = exact texel solid angle
//!             +----+----+
//! ```
//!
//! - **Halving** (even sides): a coarse texel is exactly the union of a
//!   2 x 2 block of finer ones (the grids' edges `j / n` coincide with every
//!   second edge `2j / 2n`), so the weights are the finer texels' own solid
//!   angles: the finer equirect rows' bands (unequal near the poles) and the
//!   cube texels' `A(x, y)` areas.
//! - **Odd sides** (`n > 1` odd, e.g. 125): halving no longer lines up, so
//!   the next side is the power of two nearest `n / 2` in octaves (125 -> 64,
//!   3 -> 2, 5 -> 2, 7 -> 4), and every coarse texel averages the finer
//!   texels it overlaps, each weighted by the solid angle of the overlap
//!   (a rectangle in `(phi, cos theta)` on an equirect map, in face
//!   coordinates on a cube face, whose solid angles are exact). Every step
//!   therefore shrinks by a factor between `sqrt 2` and `2 sqrt 2`, and
//!   from there on all sides halve.
//!
//! Either way the coarse texels partition the sphere and each is the
//! solid-angle mean of what it covers, so the mean radiance
//! `sum L dw / (4 pi)` is the same on every level (to rounding), and a
//! constant map stays constant.
//!
//! **Seams**: every level is an ordinary [`EnvMap`], so its bilinear
//! [`EnvMap::sample`] wraps and crosses the poles of an equirect level and
//! reads across the face edges and corners of a cube level, as on level 0.
//! No per-face border is stored (Filament keeps a one-texel border per face
//! for GPU samplers that cannot read across faces; a CPU lookup can).

use super::{bilerp, EnvMap, Grid, Rgb};
use crate::sphere::{Face, FaceCoord};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// A map and its box-filtered levels, finest first.
#[derive(Clone, Debug)]
pub struct Pyramid {
    levels: Vec<EnvMap>,
}

impl Pyramid {
    /// The pyramid of `map`: `map` itself, then ever coarser levels down to
    /// one texel per side (an equirect `2 x 1`, cube faces of `1 x 1`); see
    /// the module documentation for the filter and odd sides.
    pub fn new(map: &EnvMap) -> Pyramid {
        let mut levels = vec![map.clone()];
        let mut side = map.grid().side();
        while let Some(next) = next_side(side) {
            let coarser = downsample(levels.last().expect("level 0 exists"), next);
            levels.push(coarser);
            side = next;
        }
        Pyramid { levels }
    }

    /// The levels, from the map itself (level 0) to the one-texel level.
    pub fn levels(&self) -> &[EnvMap] {
        &self.levels
    }

    /// The fractional level whose side (rows of an equirect level, face
    /// size of a cube level) is `side`, interpolating in octaves between the
    /// two levels around it: `log2(N_k / side) / log2(N_k / N_k+1)` past
    /// level `k`. On a pyramid of side `N = 2^m` that is `m - log2(side)`.
    /// Clamped to the pyramid: 0 for `side >= N`, the last level for
    /// `side <= 1`.
    pub fn level_of_side(&self, side: f64) -> f64 {
        let sides: Vec<f64> = self.levels.iter().map(|l| l.grid().side() as f64).collect();
        // The first level no larger than `side`; none for `side < 1`.
        let Some(k) = sides.iter().position(|&n| n <= side) else {
            return (sides.len() - 1) as f64;
        };
        if k == 0 || sides[k] == side {
            return k as f64;
        }
        let (finer, coarser) = (sides[k - 1], sides[k]);
        (k - 1) as f64 + (finer / side).log2() / (finer / coarser).log2()
    }

    /// Trilinear lookup in direction `d` (not zero, need not be unit) at
    /// fractional `level` (clamped to the pyramid): bilinear lookups
    /// ([`EnvMap::sample`]) in the two levels around it, blended linearly
    /// in the level.
    pub fn sample(&self, level: f64, d: DVec3) -> Rgb {
        let (k, f) = self.split(level);
        let fine = self.levels[k].sample(d);
        match f {
            None => fine,
            Some(f) => lerp(fine, self.levels[k + 1].sample(d), f),
        }
    }

    /// [`Pyramid::sample`] at `level` in the directions of the texel
    /// centres of row `row` of `grid` (`out` holds the row), faster: each
    /// centre is located once for both levels (on an output grid of the
    /// pyramid's own layout from its indices, without trigonometry), an
    /// equirect level is read without divisions or library calls, and a
    /// cube level directly where the four texels lie on one face; only
    /// lookups across a cube's edges and corners go through
    /// [`EnvMap::sample`]. Equal to [`Pyramid::sample`] to rounding.
    pub fn sample_row(&self, level: f64, grid: Grid, row: usize, out: &mut [Rgb]) {
        self.sample_rows(&[level], grid, row, &mut [out]);
    }

    /// [`Pyramid::sample_row`] at several levels at once, `outs[k]` at
    /// `levels[k]`, each texel centre located once for all of them (the
    /// same values, bit for bit, as one level at a time).
    pub fn sample_rows(&self, levels: &[f64], grid: Grid, row: usize, outs: &mut [&mut [Rgb]]) {
        assert_eq!(levels.len(), outs.len(), "one output row per level");
        let reads: Vec<Read> = levels
            .iter()
            .map(|&level| {
                let (k, f) = self.split(level);
                (&self.levels[k], f.map(|f| (&self.levels[k + 1], f)))
            })
            .collect();
        let mut sink = Rows {
            reads: &reads,
            outs,
        };
        self.locate_row(grid, row, &mut sink);
    }

    /// Hands `sink` each texel `x` of row `row` of `grid` with the lookup at
    /// its centre, in the coordinates all levels share.
    fn locate_row(&self, grid: Grid, row: usize, sink: &mut impl Sink) {
        match (self.levels[0].grid(), grid) {
            (Grid::Equirect { .. }, Grid::Equirect { width, height }) => {
                let v = (row as f64 + 0.5) / height as f64;
                for x in 0..width {
                    let u = (x as f64 + 0.5) / width as f64;
                    sink.put(x, |m| equirect_at(m, u, v));
                }
            }
            (Grid::Equirect { .. }, Grid::Cube { size }) => {
                let (face, t) = (Face::ALL[row / size], face_centre(row % size, size));
                for x in 0..size {
                    let d = face.point_dir(face_centre(x, size), t);
                    // CONVENTIONS section 2's inverse for a `d` of any
                    // length, in the form twice as fast here as
                    // `equirect_dir_to_uv` (measured; no normalisation,
                    // and no acos, which would need its argument clamped).
                    let u = 0.5 + d.z.atan2(d.x) / (2.0 * PI);
                    let v = (d.x * d.x + d.z * d.z).sqrt().atan2(d.y) / PI;
                    sink.put(x, |m| equirect_at(m, u, v));
                }
            }
            (Grid::Cube { .. }, Grid::Cube { size }) => {
                let (face, t) = (Face::ALL[row / size], face_centre(row % size, size));
                for x in 0..size {
                    let s = face_centre(x, size);
                    let fc = FaceCoord { face, s, t };
                    sink.put(x, |m| {
                        cube_at(m, fc).unwrap_or_else(|| m.sample(face.point_dir(s, t)))
                    });
                }
            }
            (Grid::Cube { .. }, Grid::Equirect { width, .. }) => {
                for x in 0..width {
                    let d = grid.texel_dir(row * width + x);
                    let fc = FaceCoord::from_dir(d);
                    sink.put(x, |m| cube_at(m, fc).unwrap_or_else(|| m.sample(d)));
                }
            }
        }
    }

    /// The level below fractional `level` (clamped to the pyramid) and the
    /// blend factor towards the next one, `None` when there is none to
    /// blend.
    fn split(&self, level: f64) -> (usize, Option<f32>) {
        let last = self.levels.len() - 1;
        let level = level.clamp(0.0, last as f64);
        let k = (level.floor() as usize).min(last);
        let f = (level - k as f64) as f32;
        (k, (f > 0.0 && k < last).then_some(f))
    }
}

/// The level (or two levels and the blend factor) a lookup reads.
type Read<'a> = (&'a EnvMap, Option<(&'a EnvMap, f32)>);

/// Takes the lookups of a row: `fetch` reads one level at one texel's
/// centre (generic, so that each layout's lookup is inlined).
trait Sink {
    fn put(&mut self, x: usize, fetch: impl Fn(&EnvMap) -> Rgb);
}

/// Output rows, one per [`Read`].
struct Rows<'a, 'b> {
    reads: &'a [Read<'a>],
    outs: &'a mut [&'b mut [Rgb]],
}

impl Sink for Rows<'_, '_> {
    fn put(&mut self, x: usize, fetch: impl Fn(&EnvMap) -> Rgb) {
        for (out, &(fine, coarse)) in self.outs.iter_mut().zip(self.reads) {
            out[x] = blend(fine, coarse, &fetch);
        }
    }
}

/// `fetch` from the finer level, blended with `fetch` from the coarser one
/// by its factor, if any.
fn blend(fine: &EnvMap, coarse: Option<(&EnvMap, f32)>, fetch: impl Fn(&EnvMap) -> Rgb) -> Rgb {
    let a = fetch(fine);
    match coarse {
        None => a,
        Some((map, f)) => lerp(a, fetch(map), f),
    }
}

/// Face coordinate of the centre of texel `i` of `n` (CONVENTIONS section 3).
fn face_centre(i: usize, n: usize) -> f64 {
    2.0 * (i as f64 + 0.5) / n as f64 - 1.0
}

/// The bilinear lookup of an equirect `map` at `(u, v)`, with the
/// arithmetic of [`EnvMap::sample`] (the same wrap in `u` and crossing of
/// the poles), without its divisions and library calls.
fn equirect_at(map: &EnvMap, u: f64, v: f64) -> Rgb {
    let Grid::Equirect { width, height } = map.grid() else {
        unreachable!("every level has the layout of level 0")
    };
    let x = u * width as f64 - 0.5;
    let y = v * height as f64 - 0.5;
    let (x0, y0) = (floor(x), floor(y));
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    // u in [0, 1] puts x0 in -1..width, v in [0, 1] puts y0 in -1..height.
    let i0 = if x0 < 0 { width - 1 } else { x0 as usize };
    let i1 = if i0 + 1 == width { 0 } else { i0 + 1 };
    // Column i half a turn round (phi + pi), without a division.
    let turned = |i: usize| {
        if i >= width - width / 2 {
            i - (width - width / 2)
        } else {
            i + width / 2
        }
    };
    // Flat indices of the stencil's two texels in row j. Row -1 is row 0
    // seen across the pole, half a turn round; likewise row H is row H - 1.
    let row = |j: i64| -> (usize, usize) {
        if j < 0 {
            (turned(i0), turned(i1))
        } else if j >= height as i64 {
            let start = (height - 1) * width;
            (start + turned(i0), start + turned(i1))
        } else {
            let start = j as usize * width;
            (start + i0, start + i1)
        }
    };
    let ((a0, a1), (b0, b1)) = (row(y0), row(y0 + 1));
    let texels = map.texels();
    bilerp(texels[a0], texels[a1], texels[b0], texels[b1], fx, fy)
}

/// The bilinear lookup of a cube `map` at `fc`, with the arithmetic of
/// [`EnvMap::sample`], or `None` when the four texels are not all on the
/// face (the lookup reads across an edge or corner: left to
/// [`EnvMap::sample`]).
fn cube_at(map: &EnvMap, fc: FaceCoord) -> Option<Rgb> {
    let Grid::Cube { size } = map.grid() else {
        unreachable!("every level has the layout of level 0")
    };
    let n = size as f64;
    let x = (fc.s + 1.0) * 0.5 * n - 0.5;
    let y = (fc.t + 1.0) * 0.5 * n - 0.5;
    let (x0, y0) = (floor(x), floor(y));
    let inside = |k: i64| k >= 0 && k + 1 < size as i64;
    if !(inside(x0) && inside(y0)) {
        return None;
    }
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let texels = map.texels();
    let row0 = (fc.face.index() * size + y0 as usize) * size + x0 as usize;
    let row1 = row0 + size;
    Some(bilerp(
        texels[row0],
        texels[row0 + 1],
        texels[row1],
        texels[row1 + 1],
        fx,
        fy,
    ))
}

/// `floor(x)` for the texel coordinates of a lookup, which lie in
/// `[-0.5, n - 0.5]`: a truncation and a compare, where `f64::floor` is a
/// library call on baseline x86-64.
fn floor(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t - 1
    } else {
        t
    }
}

fn lerp(a: Rgb, b: Rgb, f: f32) -> Rgb {
    std::array::from_fn(|c| a[c] + (b[c] - a[c]) * f)
}

/// The side of the level after one of side `n`, or `None` below the
/// one-texel level: `n / 2` for even `n`, else the power of two nearest
/// `n / 2` in octaves, `2^round(log2(n / 2))` (never `n` itself: for odd
/// `n >= 3`, `n / 2 >= 1.5` rounds to at least 2, and `log2(n / 2)` of an
/// integer `n` is never exactly half-way between two integers).
fn next_side(n: usize) -> Option<usize> {
    match n {
        0 | 1 => None,
        _ if n % 2 == 0 => Some(n / 2),
        _ => Some(1 << (n as f64 / 2.0).log2().round() as u32),
    }
}

/// A position `num / den` on `[0, 1]`, kept exact so that edges shared by
/// two grids compare equal.
#[derive(Clone, Copy, Debug)]
struct Edge {
    num: u64,
    den: u64,
}

impl Edge {
    fn value(self) -> f64 {
        self.num as f64 / self.den as f64
    }
}

/// How a coarse 1-D grid of cells on `[0, 1]` covers a fine one: the fine
/// and coarse edges merged (duplicates once), so that every segment between
/// two merged edges lies in one fine and one coarse cell.
struct Cover {
    /// The merged edges, increasing.
    edges: Vec<Edge>,
    /// The fine cell of each segment `g` (between `edges[g]` and `edges[g + 1]`).
    fine_cell: Vec<usize>,
    /// The segments of each coarse cell, as a range of `g`.
    coarse_segments: Vec<std::ops::Range<usize>>,
}

impl Cover {
    fn new(fine: usize, coarse: usize) -> Cover {
        let (fine, coarse) = (fine as u64, coarse as u64);
        let mut edges = Vec::new();
        let mut fine_cell = Vec::new();
        let mut coarse_start = vec![0];
        let (mut f, mut c) = (0u64, 0u64);
        // Merge the edges f / fine and c / coarse, comparing f coarse with
        // c fine in integers.
        loop {
            let (ef, ec) = (f * coarse, c * fine);
            let edge = if ef <= ec {
                Edge { num: f, den: fine }
            } else {
                Edge {
                    num: c,
                    den: coarse,
                }
            };
            if ef >= ec && c > 0 {
                coarse_start.push(edges.len());
            }
            edges.push(edge);
            if f == fine && c == coarse {
                break;
            }
            if ef <= ec {
                f += 1;
            }
            if ec <= ef {
                c += 1;
            }
            // The segment that starts here lies in fine cell f - 1.
            fine_cell.push(f as usize - 1);
        }
        let coarse_segments = coarse_start.windows(2).map(|w| w[0]..w[1]).collect();
        Cover {
            edges,
            fine_cell,
            coarse_segments,
        }
    }
}

/// `map` averaged onto the grid of side `side` (see the module
/// documentation).
fn downsample(map: &EnvMap, side: usize) -> EnvMap {
    match map.grid() {
        Grid::Equirect { width, height } => downsample_equirect(map, width, height, side),
        Grid::Cube { size } => downsample_cube(map, size, side),
    }
}

/// Equirect: a texel's solid angle is `2 pi du d(cos theta)`, a product, so
/// each coarse texel sums segment rows times segment columns.
fn downsample_equirect(map: &EnvMap, width: usize, height: usize, side: usize) -> EnvMap {
    let grid = Grid::equirect(side);
    let rows = Cover::new(height, side);
    let columns = Cover::new(width, 2 * side);
    // d(cos theta) of each row segment, du of each column segment, as in
    // `equirect_row_solid_angle` (cos(pi j / H)).
    let cos: Vec<f64> = rows
        .edges
        .iter()
        .map(|e| (PI * e.num as f64 / e.den as f64).cos())
        .collect();
    let row_weight: Vec<f64> = cos.windows(2).map(|w| w[0] - w[1]).collect();
    let column_weight: Vec<f64> = columns
        .edges
        .windows(2)
        .map(|w| 2.0 * PI * (w[1].value() - w[0].value()))
        .collect();
    let texels = map.texels();
    let mut out = vec![[0.0f32; 3]; grid.len()];
    out.par_chunks_mut(2 * side)
        .enumerate()
        .for_each(|(j, out_row)| {
            for (i, texel) in out_row.iter_mut().enumerate() {
                let mut sum = Sum::default();
                for gy in rows.coarse_segments[j].clone() {
                    let fine_row = &texels[rows.fine_cell[gy] * width..][..width];
                    for gx in columns.coarse_segments[i].clone() {
                        let w = row_weight[gy] * column_weight[gx];
                        sum.add(fine_row[columns.fine_cell[gx]], w);
                    }
                }
                *texel = sum.mean();
            }
        });
    EnvMap::new(grid, out).expect("grid and texels agree")
}

/// Cube: the solid angle of a face rectangle `[x0, x1] x [y0, y1]` is
/// `A(x1, y1) - A(x0, y1) - A(x1, y0) + A(x0, y0)` (CONVENTIONS section 3,
/// [`crate::sphere::cube_texel_solid_angle`]), the same on every face, so
/// one table of `A` at the merged edges serves all six.
fn downsample_cube(map: &EnvMap, size: usize, side: usize) -> EnvMap {
    let grid = Grid::Cube { size: side };
    let cover = Cover::new(size, side);
    let x: Vec<f64> = cover
        .edges
        .iter()
        .map(|e| 2.0 * e.num as f64 / e.den as f64 - 1.0)
        .collect();
    let m = x.len();
    let a: Vec<f64> = (0..m * m)
        .into_par_iter()
        .map(|k| face_area(x[k % m], x[k / m]))
        .collect();
    // The solid angle of segment (gx, gy), from the table's four corners.
    let weight = |gx: usize, gy: usize| {
        let at = |gx: usize, gy: usize| a[gy * m + gx];
        at(gx + 1, gy + 1) - at(gx, gy + 1) - at(gx + 1, gy) + at(gx, gy)
    };
    let texels = map.texels();
    let mut out = vec![[0.0f32; 3]; grid.len()];
    out.par_chunks_mut(side)
        .enumerate()
        .for_each(|(row, out_row)| {
            let (face, j) = (row / side, row % side);
            let face_texels = &texels[face * size * size..][..size * size];
            for (i, texel) in out_row.iter_mut().enumerate() {
                let mut sum = Sum::default();
                for gy in cover.coarse_segments[j].clone() {
                    let fine_row = &face_texels[cover.fine_cell[gy] * size..][..size];
                    for gx in cover.coarse_segments[i].clone() {
                        sum.add(fine_row[cover.fine_cell[gx]], weight(gx, gy));
                    }
                }
                *texel = sum.mean();
            }
        });
    EnvMap::new(grid, out).expect("grid and texels agree")
}

/// `A(x, y) = atan2(x y, sqrt(x^2 + y^2 + 1))`, the solid angle of the face
/// rectangle `[0, x] x [0, y]` seen from the cube's centre (CONVENTIONS
/// section 3).
fn face_area(x: f64, y: f64) -> f64 {
    (x * y).atan2((x * x + y * y + 1.0).sqrt())
}

/// A solid-angle weighted sum of radiance, in `f64`.
#[derive(Default)]
struct Sum {
    rgb: [f64; 3],
    weight: f64,
}

impl Sum {
    fn add(&mut self, value: Rgb, weight: f64) {
        for (sum, &v) in self.rgb.iter_mut().zip(&value) {
            *sum += weight * v as f64;
        }
        self.weight += weight;
    }

    /// The weighted mean; normalising by the weights summed (rather than
    /// the coarse texel's solid angle) keeps a constant exactly constant.
    fn mean(&self) -> Rgb {
        self.rgb.map(|v| (v / self.weight) as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sphere::{cube_texel_solid_angle, equirect_row_solid_angle};

    #[test]
    fn sides_halve_then_jump_to_a_power_of_two() {
        let sides = |n: usize| -> Vec<usize> {
            std::iter::successors(Some(n), |&n| next_side(n)).collect()
        };
        assert_eq!(sides(8), [8, 4, 2, 1]);
        assert_eq!(sides(1), [1]);
        assert_eq!(sides(48), [48, 24, 12, 6, 3, 2, 1]);
        assert_eq!(sides(1000), [1000, 500, 250, 125, 64, 32, 16, 8, 4, 2, 1]);
        // log2(5 / 2) = 1.32 -> 2; log2(7 / 2) = 1.81 -> 4; 65 / 2 -> 32.
        assert_eq!(sides(5), [5, 2, 1]);
        assert_eq!(sides(7), [7, 4, 2, 1]);
        assert_eq!(sides(65)[1], 32);
    }

    #[test]
    fn covers_split_cells_at_both_grids_edges() {
        // Halving: every coarse cell is two whole fine cells.
        let c = Cover::new(8, 4);
        assert_eq!(c.edges.len(), 9);
        assert_eq!(c.coarse_segments, [0..2, 2..4, 4..6, 6..8]);
        assert_eq!(c.fine_cell, [0, 1, 2, 3, 4, 5, 6, 7]);
        // 3 -> 2: edges 0, 1/3, 1/2, 2/3, 1; the middle fine cell is split.
        let c = Cover::new(3, 2);
        let e: Vec<f64> = c.edges.iter().map(|e| e.value()).collect();
        assert_eq!(e, [0.0, 1.0 / 3.0, 0.5, 2.0 / 3.0, 1.0]);
        assert_eq!(c.fine_cell, [0, 1, 1, 2]);
        assert_eq!(c.coarse_segments, [0..2, 2..4]);
    }

    #[test]
    fn halving_weights_are_the_finer_texels_solid_angles() {
        // The 2 x 2 path: segment weights equal the finer texels' exact
        // solid angles as `sphere` computes them (to rounding: the same
        // formulas on the same edges).
        let (n, side) = (8, 4);
        let cover = Cover::new(n, side);
        let x: Vec<f64> = cover.edges.iter().map(|e| 2.0 * e.value() - 1.0).collect();
        let area = face_area;
        for j in 0..n {
            for i in 0..n {
                let w = area(x[i + 1], x[j + 1]) - area(x[i], x[j + 1]) - area(x[i + 1], x[j])
                    + area(x[i], x[j]);
                assert!((w - cube_texel_solid_angle(i, j, n)).abs() < 1e-15);
            }
        }
        let rows = Cover::new(n, side);
        for (g, e) in rows.edges.windows(2).enumerate() {
            let band = (PI * e[0].value()).cos() - (PI * e[1].value()).cos();
            let w = 2.0 * PI / (2 * n) as f64 * band;
            assert!((w - equirect_row_solid_angle(g, 2 * n, n)).abs() < 1e-15);
        }
    }

    /// A smooth field with a different gradient per channel.
    fn field(d: DVec3) -> Rgb {
        [
            (1.5 + d.x) as f32,
            (2.0 + 0.5 * d.y + d.z) as f32,
            (3.0 + d.z * d.x - 0.7 * d.y) as f32,
        ]
    }

    #[test]
    fn fast_rows_match_the_plain_lookups() {
        // The fast path of `sample_row` against `sample` (bilinear lookups
        // of `EnvMap::sample` in both levels) on every layout pair, whole
        // and fractional levels, odd sides. They differ only by where a
        // texel centre is located (from indices instead of a direction):
        // ~1e-16 in the coordinates, times the largest step between
        // neighbouring texels (< 4), far below the f32 rounding of the
        // blends, ~3 ulp(4) = 1.4e-6.
        for input in [
            Grid::equirect(24),
            Grid::Cube { size: 12 },
            Grid::equirect(7),
        ] {
            let pyramid = Pyramid::new(&EnvMap::from_fn(input, field));
            let last = (pyramid.levels().len() - 1) as f64;
            for grid in [Grid::equirect(9), Grid::Cube { size: 5 }] {
                for level in [0.0, 0.3, 1.0, 1.75, last - 0.5, last] {
                    for row in 0..grid.rows() {
                        let mut out = vec![[0.0; 3]; grid.row_len()];
                        pyramid.sample_row(level, grid, row, &mut out);
                        for (x, got) in out.iter().enumerate() {
                            let d = grid.texel_dir(row * grid.row_len() + x);
                            let want = pyramid.sample(level, d);
                            for c in 0..3 {
                                assert!(
                                    (got[c] - want[c]).abs() < 2e-6,
                                    "{input:?} -> {grid:?} level {level} row {row} x {x}: \
                                     {got:?} vs {want:?}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn levels_of_sides_interpolate_in_octaves() {
        // Sides 12, 6, 3, 2, 1: whole levels at the sides themselves, and
        // log2(finer / side) / log2(finer / coarser) past the finer one.
        let pyramid = Pyramid::new(&EnvMap::constant(Grid::Cube { size: 12 }, [1.0; 3]));
        let sides: Vec<usize> = pyramid.levels().iter().map(|l| l.grid().side()).collect();
        assert_eq!(sides, [12, 6, 3, 2, 1]);
        assert_eq!(pyramid.level_of_side(100.0), 0.0);
        assert_eq!(pyramid.level_of_side(12.0), 0.0);
        assert_eq!(pyramid.level_of_side(3.0), 2.0);
        assert_eq!(pyramid.level_of_side(0.5), 4.0);
        let l = pyramid.level_of_side(9.0);
        assert!((l - (12.0f64 / 9.0).log2()).abs() < 1e-12, "{l}");
        // Between 3 and 2: (3 / 2.5) is 0.45 of the way in octaves.
        let l = pyramid.level_of_side(2.5);
        let want = 2.0 + (3.0f64 / 2.5).log2() / (1.5f64).log2();
        assert!((l - want).abs() < 1e-12, "{l} vs {want}");
    }
}
