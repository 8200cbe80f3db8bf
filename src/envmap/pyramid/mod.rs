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

mod downsample;
mod level;

use super::{equirect_dir_to_uv, EnvMap, Grid, Rgb};
use crate::sphere::{Face, FaceCoord};
use downsample::{downsample, next_side};
use glam::DVec3;
use level::{cube_coords, equirect_coords, lerp, read_chunk, Level, Lookup, CHUNK};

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
    /// The row goes in chunks of `CHUNK` texels: their centres are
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

#[cfg(test)]
mod tests;
