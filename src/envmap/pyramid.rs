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
//! **Seams and borders**: every level is stored with a one-texel border,
//! filled by the rules of [`EnvMap::sample`]: an equirect level's border
//! columns wrap round in `u` and its border rows are the first and last
//! rows seen across the pole, half a turn round; a cube face's border is
//! the neighbouring faces' texels its extended plane looks at, and each
//! border corner (which no face has: only three meet there) the mean of
//! the three texels beside it. A bilinear lookup therefore always reads
//! four stored texels side by side, without a branch for wrapping, poles,
//! edges or corners, and equals [`EnvMap::sample`] on the level (to
//! rounding), so no level shows a seam (Filament keeps such a border per
//! face for GPU samplers). Texels are stored as RGB and a zero, so that a
//! lookup is four-lane arithmetic.

use super::{cube_texel_across_edges, equirect_dir_to_uv, EnvMap, Grid, Rgb};
use crate::sphere::{texel_centre, Face, FaceCoord};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_1_PI, PI};

/// A map and its box-filtered levels, finest first, each with a border
/// (see the module documentation).
#[derive(Clone, Debug)]
pub struct Pyramid {
    levels: Vec<Level>,
}

impl Pyramid {
    /// The pyramid of `map`: `map` itself, then ever coarser levels down to
    /// one texel per side (an equirect `2 x 1`, cube faces of `1 x 1`); see
    /// the module documentation for the filter and odd sides.
    pub fn new(map: &EnvMap) -> Pyramid {
        let mut levels = vec![Level::new(map)];
        let mut finer: Option<EnvMap> = None;
        while let Some(next) = next_side(finer.as_ref().unwrap_or(map).grid().side()) {
            let coarser = downsample(finer.as_ref().unwrap_or(map), next);
            levels.push(Level::new(&coarser));
            finer = Some(coarser);
        }
        Pyramid { levels }
    }

    /// The grids of every level of a map on `grid`, level 0 (`grid`
    /// itself) first, without building them: what [`Pyramid::grid`] gives
    /// for each level of [`Pyramid::new`].
    pub fn level_grids(grid: Grid) -> Vec<Grid> {
        let mut grids = vec![grid];
        while let Some(side) = next_side(grids[grids.len() - 1].side()) {
            grids.push(match grid {
                Grid::Equirect { .. } => Grid::equirect(side),
                Grid::Cube { .. } => Grid::Cube { size: side },
            });
        }
        grids
    }

    /// Number of levels, from the map itself (level 0) to the one-texel
    /// level.
    pub fn level_count(&self) -> usize {
        self.levels.len()
    }

    /// The grid of level `k` (level 0 has the map's).
    pub fn grid(&self, k: usize) -> Grid {
        self.levels[k].grid
    }

    /// Level `k` as a map of its own (a copy, without the border).
    pub fn level(&self, k: usize) -> EnvMap {
        self.levels[k].to_map()
    }

    /// The fractional level whose side (rows of an equirect level, face
    /// size of a cube level) is `side`, interpolating in octaves between the
    /// two levels around it: `log2(N_k / side) / log2(N_k / N_k+1)` past
    /// level `k`. On a pyramid of side `N = 2^m` that is `m - log2(side)`.
    /// Clamped to the pyramid: 0 for `side >= N`, the last level for
    /// `side <= 1`.
    pub fn level_of_side(&self, side: f64) -> f64 {
        let sides: Vec<f64> = self.levels.iter().map(|l| l.grid.side() as f64).collect();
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
    /// fractional `level` (clamped to the pyramid): bilinear lookups in the
    /// two levels around it (each equal to [`EnvMap::sample`] on the level,
    /// to rounding), blended linearly in the level.
    pub fn sample(&self, level: f64, d: DVec3) -> Rgb {
        let (k, f) = self.split(level);
        let (fine, coarse) = match self.levels[0].grid {
            Grid::Equirect { .. } => {
                let uv = equirect_dir_to_uv(d);
                let at = |l: &Level| l.at(&uv);
                (at(&self.levels[k]), f.map(|f| (at(&self.levels[k + 1]), f)))
            }
            Grid::Cube { .. } => {
                let fc = FaceCoord::from_dir(d);
                let at = |l: &Level| l.at(&fc);
                (at(&self.levels[k]), f.map(|f| (at(&self.levels[k + 1]), f)))
            }
        };
        let rgba = match coarse {
            None => fine,
            Some((coarse, f)) => lerp(fine, coarse, f),
        };
        [rgba[0], rgba[1], rgba[2]]
    }

    /// [`Pyramid::sample`] at `level` in the directions of the texel
    /// centres of row `row` of `grid` (`out` holds the row), faster: each
    /// centre is located once for both levels, on an output grid of the
    /// pyramid's own layout from its indices (without trigonometry), on a
    /// cube output grid of an equirect pyramid with a polynomial `atan2`.
    /// Equal to [`Pyramid::sample`] to rounding.
    pub fn sample_row(&self, level: f64, grid: Grid, row: usize, out: &mut [Rgb]) {
        self.sample_rows(&[level], grid, row, &mut [out]);
    }

    /// [`Pyramid::sample_row`] at several levels at once, `outs[k]` at
    /// `levels[k]`, each texel centre located once for all of them (the
    /// same values, bit for bit, as one level at a time).
    ///
    /// The row goes in chunks of [`CHUNK`] texels: their centres are
    /// located into a buffer on the stack, then each level is read for the
    /// whole chunk in a loop of its own, which keeps the lookup inlined and
    /// the level's texels in cache.
    pub fn sample_rows(&self, levels: &[f64], grid: Grid, row: usize, outs: &mut [&mut [Rgb]]) {
        assert_eq!(levels.len(), outs.len(), "one output row per level");
        let reads: Vec<(usize, Option<(usize, f32)>)> = levels
            .iter()
            .map(|&level| {
                let (k, f) = self.split(level);
                (k, f.map(|f| (k + 1, f)))
            })
            .collect();
        let len = grid.row_len();
        match self.levels[0].grid {
            Grid::Equirect { .. } => {
                let mut buffer = [(0.0, 0.0); CHUNK];
                for start in (0..len).step_by(CHUNK) {
                    let uv = &mut buffer[..CHUNK.min(len - start)];
                    equirect_coords(grid, row, start, uv);
                    read_chunk(&self.levels, &reads, outs, start, uv);
                }
            }
            Grid::Cube { .. } => {
                let blank = FaceCoord {
                    face: Face::PosX,
                    s: 0.0,
                    t: 0.0,
                };
                let mut buffer = [blank; CHUNK];
                for start in (0..len).step_by(CHUNK) {
                    let fcs = &mut buffer[..CHUNK.min(len - start)];
                    cube_coords(grid, row, start, fcs);
                    read_chunk(&self.levels, &reads, outs, start, fcs);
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

/// A texel as a level stores it: RGB and a zero.
type Rgba = [f32; 4];

/// One level of a [`Pyramid`], with its border.
#[derive(Clone, Debug)]
struct Level {
    grid: Grid,
    /// Texels per stored row: the width or face size, plus two.
    stride: usize,
    /// Row-major with the border; a cube's faces (`stride^2` texels each)
    /// one after another.
    texels: Vec<Rgba>,
}

impl Level {
    /// `map` with its border (see the module documentation).
    fn new(map: &EnvMap) -> Level {
        let grid = map.grid();
        let texels = map.texels();
        match grid {
            Grid::Equirect { width, height } => {
                let stride = width + 2;
                let mut out = vec![[0.0; 4]; stride * (height + 2)];
                out.par_chunks_mut(stride).enumerate().for_each(|(j, dst)| {
                    // Stored row j is row j - 1; rows -1 and H are rows 0
                    // and H - 1 seen across the pole, half a turn round.
                    let (row, turn) = match j {
                        0 => (0, width / 2),
                        _ if j > height => (height - 1, width / 2),
                        _ => (j - 1, 0),
                    };
                    let src = &texels[row * width..][..width];
                    // Stored column i is column i - 1 + turn, wrapped.
                    let turned = src[turn..].iter().chain(&src[..turn]);
                    dst[0] = rgba(src[(turn + width - 1) % width]);
                    for (d, &t) in dst[1..=width].iter_mut().zip(turned) {
                        *d = rgba(t);
                    }
                    dst[width + 1] = rgba(src[turn % width]);
                });
                Level {
                    grid,
                    stride,
                    texels: out,
                }
            }
            Grid::Cube { size } => {
                let stride = size + 2;
                let n = size as i64;
                let mut out = vec![[0.0; 4]; 6 * stride * stride];
                out.par_chunks_mut(stride).enumerate().for_each(|(r, dst)| {
                    let (face, j) = (Face::ALL[r / stride], (r % stride) as i64 - 1);
                    let off = |k: i64| !(0..n).contains(&k);
                    for (d, i) in dst.iter_mut().zip(-1..=n) {
                        *d = rgba(if off(i) && off(j) {
                            // The corner as a lookup sees it: in the quad
                            // that reaches it from the face.
                            let (x0, y0) = (i.min(n - 1), j.min(n - 1));
                            let missing = (i - x0) as usize + 2 * (j - y0) as usize;
                            map.cube_quad(face, x0, y0, size)[missing]
                        } else {
                            texels[cube_texel_across_edges(face, i, j, size)]
                        });
                    }
                });
                Level {
                    grid,
                    stride,
                    texels: out,
                }
            }
        }
    }

    /// The level without its border.
    fn to_map(&self) -> EnvMap {
        let (rows, row_len) = (self.grid.rows(), self.grid.row_len());
        let mut texels = Vec::with_capacity(self.grid.len());
        for r in 0..rows {
            // Stored row of row r: one down on an equirect level, one down
            // in its face (one more per face before it) on a cube level.
            let stored = match self.grid {
                Grid::Equirect { .. } => r + 1,
                Grid::Cube { size } => r / size * self.stride + r % size + 1,
            };
            let row = &self.texels[stored * self.stride + 1..][..row_len];
            texels.extend(row.iter().map(|t| [t[0], t[1], t[2]]));
        }
        EnvMap::new(self.grid, texels).expect("grid and texels agree")
    }

    /// The bilinear blend of the stored texels `at`, `at + 1` and the two
    /// below them, `fx` of the way right and `fy` down.
    #[inline(always)]
    fn bilerp(&self, at: usize, fx: f32, fy: f32) -> Rgba {
        let quad = &self.texels[at..at + self.stride + 2];
        let (a, b, c, d) = (quad[0], quad[1], quad[self.stride], quad[self.stride + 1]);
        std::array::from_fn(|k| {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bottom = c[k] + (d[k] - c[k]) * fx;
            top + (bottom - top) * fy
        })
    }
}

/// A lookup in a [`Level`] at coordinates of its layout.
trait Lookup<C> {
    fn at(&self, c: &C) -> Rgba;
}

impl Lookup<(f64, f64)> for Level {
    /// Bilinear at equirect `(u, v)` in `[0, 1]`.
    #[inline(always)]
    fn at(&self, &(u, v): &(f64, f64)) -> Rgba {
        let Grid::Equirect { width, height } = self.grid else {
            unreachable!("an equirect pyramid's levels are equirect")
        };
        // Texel centres at whole numbers of the stored grid, whose first
        // row and column are the border: `u W - 1/2` plus one. Positive,
        // so that truncating is `floor`; `min` keeps a `u` or `v` rounded a
        // hair past 1 on the last stored texel pair.
        let x = u * width as f64 + 0.5;
        let y = v * height as f64 + 0.5;
        let (i, j) = ((x as usize).min(width), (y as usize).min(height));
        let (fx, fy) = ((x - i as f64) as f32, (y - j as f64) as f32);
        self.bilerp(j * self.stride + i, fx, fy)
    }
}

impl Lookup<FaceCoord> for Level {
    /// Bilinear at face coordinates `(s, t)` in `[-1, 1]`.
    #[inline(always)]
    fn at(&self, fc: &FaceCoord) -> Rgba {
        let Grid::Cube { size } = self.grid else {
            unreachable!("a cube pyramid's levels are cubes")
        };
        let half = 0.5 * size as f64;
        let x = (fc.s + 1.0) * half + 0.5;
        let y = (fc.t + 1.0) * half + 0.5;
        let (i, j) = ((x as usize).min(size), (y as usize).min(size));
        let (fx, fy) = ((x - i as f64) as f32, (y - j as f64) as f32);
        let face = fc.face.index() * self.stride * self.stride;
        self.bilerp(face + j * self.stride + i, fx, fy)
    }
}

fn rgba(t: Rgb) -> Rgba {
    [t[0], t[1], t[2], 0.0]
}

fn lerp(a: Rgba, b: Rgba, f: f32) -> Rgba {
    std::array::from_fn(|c| a[c] + (b[c] - a[c]) * f)
}

/// Output texels located and read together by [`Pyramid::sample_rows`].
const CHUNK: usize = 64;

/// Fills `outs[r][start..]` for each read `reads[r]` (a level, and the
/// coarser level to blend with by its factor, if any) from the lookups in
/// `levels` at `coords`, one level at a time.
fn read_chunk<C>(
    levels: &[Level],
    reads: &[(usize, Option<(usize, f32)>)],
    outs: &mut [&mut [Rgb]],
    start: usize,
    coords: &[C],
) where
    Level: Lookup<C>,
{
    let mut buffer = [[0.0; 4]; CHUNK];
    let values = &mut buffer[..coords.len()];
    for (out, &(fine, coarse)) in outs.iter_mut().zip(reads) {
        let level = &levels[fine];
        for (value, c) in values.iter_mut().zip(coords) {
            *value = level.at(c);
        }
        if let Some((coarse, f)) = coarse {
            let level = &levels[coarse];
            for (value, c) in values.iter_mut().zip(coords) {
                *value = lerp(*value, level.at(c), f);
            }
        }
        for (texel, value) in out[start..].iter_mut().zip(values.iter()) {
            *texel = [value[0], value[1], value[2]];
        }
    }
}

/// The equirect `(u, v)` of the centres of texels `start..` of row `row`
/// of `grid`, one per entry of `uv`.
fn equirect_coords(grid: Grid, row: usize, start: usize, uv: &mut [(f64, f64)]) {
    match grid {
        Grid::Equirect { width, height } => {
            let v = (row as f64 + 0.5) / height as f64;
            for (k, c) in uv.iter_mut().enumerate() {
                *c = (((start + k) as f64 + 0.5) / width as f64, v);
            }
        }
        Grid::Cube { size } => {
            let (face, t) = (Face::ALL[row / size], texel_centre(row % size, size));
            for (k, c) in uv.iter_mut().enumerate() {
                let d = face.point_dir(texel_centre(start + k, size), t);
                // CONVENTIONS section 2's inverse for a `d` of any length,
                // without normalising and without acos (which would need
                // its argument clamped), and with a polynomial atan2.
                // (Multiplying by 1 / 2 pi and 1 / pi: a division by a
                // constant that is not a power of two stays a division.)
                let u = 0.5 + atan2(d.z, d.x) * (0.5 * FRAC_1_PI);
                let v = atan2((d.x * d.x + d.z * d.z).sqrt(), d.y) * FRAC_1_PI;
                *c = (u, v);
            }
        }
    }
}

/// The face coordinates of the centres of texels `start..` of row `row` of
/// `grid`, one per entry of `fcs`: from the indices on a cube grid.
fn cube_coords(grid: Grid, row: usize, start: usize, fcs: &mut [FaceCoord]) {
    match grid {
        Grid::Cube { size } => {
            let (face, t) = (Face::ALL[row / size], texel_centre(row % size, size));
            for (k, fc) in fcs.iter_mut().enumerate() {
                let s = texel_centre(start + k, size);
                *fc = FaceCoord { face, s, t };
            }
        }
        Grid::Equirect { width, .. } => {
            for (k, fc) in fcs.iter_mut().enumerate() {
                *fc = FaceCoord::from_dir(grid.texel_dir(row * width + start + k));
            }
        }
    }
}

/// `atan(x) = x P(x^2)` on `[0, 1]`, highest power first: a near-minimax
/// fit (`scripts/fit_pow.py`), worst error 9e-10 rad, a ten-thousandth of
/// a texel of a 16384-wide map.
const ATAN_POLY: [f64; 10] = [
    -0.001_509_303_123_524_684_7,
    0.009_567_340_086_870_121,
    -0.028_490_775_860_295_553,
    0.055_028_100_976_078_23,
    -0.082_137_617_081_689_73,
    0.108_780_099_408_702_45,
    -0.142_472_226_835_655_2,
    0.199_964_368_143_094_23,
    -0.333_331_803_770_455_07,
    0.999_999_980_560_363_8,
];

/// `atan2(y, x)` to 9e-10 rad, by octant reduction to [`ATAN_POLY`]
/// (0 at the origin). The library's took a quarter of the mipmap
/// benchmark's samples, locating cube texels in an equirect pyramid. The
/// polynomial is in Estrin's form, whose chain of dependent operations is
/// half as long as Horner's (4 % faster here, measured; selects instead of
/// the octant branches measured 8 % slower).
#[inline(always)]
fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let (num, den) = if ay > ax { (ax, ay) } else { (ay, ax) };
    if den == 0.0 {
        return 0.0;
    }
    let t = num / den;
    let z = t * t;
    let z2 = z * z;
    let z4 = z2 * z2;
    let z8 = z4 * z4;
    // c[k] is the coefficient of z^k.
    let c = |k: usize| ATAN_POLY[ATAN_POLY.len() - 1 - k];
    let pair = |k: usize| c(k) + c(k + 1) * z;
    let low = (pair(0) + pair(2) * z2) + (pair(4) + pair(6) * z2) * z4;
    let p = low + pair(8) * z8;
    let mut a = t * p;
    if ay > ax {
        a = std::f64::consts::FRAC_PI_2 - a;
    }
    if x < 0.0 {
        a = PI - a;
    }
    a.copysign(y)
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

    #[test]
    fn level_grids_are_the_built_pyramids_grids() {
        // Even, odd (125 -> 64, 5 -> 2) and equirect sides.
        for grid in [
            Grid::Cube { size: 16 },
            Grid::Cube { size: 5 },
            Grid::equirect(125),
            Grid::equirect(8),
        ] {
            let pyramid = Pyramid::new(&EnvMap::constant(grid, [1.0; 3]));
            let built: Vec<Grid> = (0..pyramid.level_count())
                .map(|k| pyramid.grid(k))
                .collect();
            assert_eq!(Pyramid::level_grids(grid), built, "{grid:?}");
        }
    }
    use crate::sphere::{cube_texel_solid_angle, equirect_row_solid_angle};

    #[test]
    fn the_polynomial_atan2_is_within_1e9_rad() {
        for k in 0..20000 {
            let angle = -PI + 2.0 * PI * (k as f64 + 0.37) / 20000.0;
            for r in [1e-3, 1.0, 7.5] {
                let (y, x) = (r * angle.sin(), r * angle.cos());
                let err = (atan2(y, x) - y.atan2(x)).abs();
                assert!(err < 1e-9, "atan2({y}, {x}): {err}");
            }
        }
        assert_eq!(atan2(0.0, 0.0), 0.0);
    }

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

    /// Texel-to-texel noise in `[0, 4)` per channel, so that a wrong
    /// border texel (or a seam) shows as an error of order 1.
    fn noise(d: DVec3) -> Rgb {
        let h = |k: f64| {
            let x = (d.x * 12.9898 + d.y * 78.233 + d.z * 37.719 + k).sin() * 43758.5453;
            (4.0 * (x - x.floor())) as f32
        };
        [h(0.0), h(1.0), h(2.0)]
    }

    #[test]
    fn lookups_match_plain_lookups_in_the_levels() {
        // `sample_row` and `sample` (bordered levels) against the twin
        // without borders: `EnvMap::sample` in copies of the two levels,
        // blended. On every layout pair, whole and fractional levels, odd
        // sides, and on noise, so that every border texel and corner is
        // read and a wrong one is off by ~1. The paths differ only in the
        // texel coordinates (~1e-16, or 9e-10 rad from the polynomial
        // atan2, a 1e-8 texel here), times steps of < 4 between texels:
        // far below the f32 rounding of the blends, ~3 ulp(4) = 1.4e-6.
        for input in [
            Grid::equirect(24),
            Grid::Cube { size: 12 },
            Grid::equirect(7),
            Grid::Cube { size: 1 },
        ] {
            let pyramid = Pyramid::new(&EnvMap::from_fn(input, noise));
            let maps: Vec<EnvMap> = (0..pyramid.level_count())
                .map(|k| pyramid.level(k))
                .collect();
            let last = (maps.len() - 1) as f64;
            let twin = |level: f64, d: DVec3| -> Rgb {
                let level = level.clamp(0.0, last);
                let k = level.floor() as usize;
                let fine = maps[k].sample(d);
                if level == k as f64 {
                    return fine;
                }
                let coarse = maps[k + 1].sample(d);
                let f = (level - k as f64) as f32;
                std::array::from_fn(|c| fine[c] + (coarse[c] - fine[c]) * f)
            };
            for grid in [Grid::equirect(9), Grid::Cube { size: 5 }] {
                for level in [0.0, 0.3, 1.0, 1.75, last - 0.5, last] {
                    for row in 0..grid.rows() {
                        let mut out = vec![[0.0; 3]; grid.row_len()];
                        pyramid.sample_row(level, grid, row, &mut out);
                        for (x, got) in out.iter().enumerate() {
                            let d = grid.texel_dir(row * grid.row_len() + x);
                            let want = twin(level, d);
                            let plain = pyramid.sample(level, d);
                            for c in 0..3 {
                                assert!(
                                    (got[c] - want[c]).abs() < 2e-6
                                        && (plain[c] - want[c]).abs() < 2e-6,
                                    "{input:?} -> {grid:?} level {level} row {row} x {x}: \
                                     {got:?} and {plain:?} vs {want:?}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn lookups_read_across_every_cube_edge_and_corner() {
        // Directions near every corner and along every edge of a cube
        // level of side 3, where the border does all the work: the
        // bordered lookup equals the plain one.
        let pyramid = Pyramid::new(&EnvMap::from_fn(Grid::Cube { size: 3 }, noise));
        let level = pyramid.level(0);
        for face in Face::ALL {
            for k in 0..=40 {
                let a = -1.0 + 2.0 * k as f64 / 40.0;
                for (s, t) in [(a, 1.0), (a, -1.0), (1.0, a), (-1.0, a), (a, a), (a, -a)] {
                    let d = face.point_dir(0.999 * s, 0.999 * t);
                    let (got, want) = (pyramid.sample(0.0, d), level.sample(d));
                    for c in 0..3 {
                        assert!(
                            (got[c] - want[c]).abs() < 2e-6,
                            "{face:?} ({s}, {t}): {got:?} vs {want:?}"
                        );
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
        let sides: Vec<usize> = (0..pyramid.level_count())
            .map(|k| pyramid.grid(k).side())
            .collect();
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
