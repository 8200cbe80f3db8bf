//! One level of a [`super::Pyramid`] as it is stored: RGB and a zero per
//! texel, with a one-texel border filled by [`EnvMap::sample`]'s rules,
//! and the bilinear lookups that read it.
//!
//! # Rules
//! - A lookup always reads four stored texels side by side: the border
//!   makes wrapping, poles, cube edges and corners ordinary reads (see the
//!   pyramid's module documentation).
//! - A lookup equals [`EnvMap::sample`] on the level, to rounding
//!   (`tests.rs` checks every cube edge and corner).
//! - Rows are read in chunks of [`CHUNK`] texels, coordinates first, then
//!   the texels, so that the coordinate maths vectorises.

use crate::envmap::{cube_texel_across_edges, EnvMap, Grid, Rgb};
use crate::numeric::fast::atan2;
use crate::sphere::{texel_centre, Face, FaceCoord};
use rayon::prelude::*;
use std::f64::consts::FRAC_1_PI;

/// A texel as a level stores it: RGB and a zero.
pub(super) type Rgba = [f32; 4];

/// One level of a [`super::Pyramid`], with its border.
#[derive(Clone, Debug)]
pub(super) struct Level {
    pub(super) grid: Grid,
    /// Texels per stored row: the width or face size, plus two.
    stride: usize,
    /// Row-major with the border; a cube's faces (`stride^2` texels each)
    /// one after another.
    texels: Vec<Rgba>,
}

impl Level {
    /// `map` with its border (see the module documentation).
    pub(super) fn new(map: &EnvMap) -> Level {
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
    pub(super) fn to_map(&self) -> EnvMap {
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
pub(super) trait Lookup<C> {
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

pub(super) fn rgba(t: Rgb) -> Rgba {
    [t[0], t[1], t[2], 0.0]
}

pub(super) fn lerp(a: Rgba, b: Rgba, f: f32) -> Rgba {
    std::array::from_fn(|c| a[c] + (b[c] - a[c]) * f)
}

/// Output texels located and read together by [`Pyramid::sample_rows`].
pub(super) const CHUNK: usize = 64;

/// Fills `outs[r][start..]` for each read `reads[r]` (a level, and the
/// coarser level to blend with by its factor, if any) from the lookups in
/// `levels` at `coords`, one level at a time.
pub(super) fn read_chunk<C>(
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
pub(super) fn equirect_coords(grid: Grid, row: usize, start: usize, uv: &mut [(f64, f64)]) {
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
pub(super) fn cube_coords(grid: Grid, row: usize, start: usize, fcs: &mut [FaceCoord]) {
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
