//! Each level of a [`super::Pyramid`] from the one before: halving on
//! even sides, overlap weights on odd ones.
//!
//! # Rules
//! - Every coarse texel is the solid-angle weighted mean of the finer
//!   texels it covers, each weighted by the *exact* solid angle of the
//!   overlap (the finer texels' own solid angles when halving), so the
//!   mean radiance is the same on every level and a constant map stays
//!   constant.
//! - An odd side `n > 1` goes to the power of two nearest `n / 2` in
//!   octaves ([`next_side`]); from there on sides halve.
//! - Sums in `f64`, normalised by the weights summed.

use crate::envmap::{EnvMap, Grid, Rgb};
use rayon::prelude::*;
use std::f64::consts::PI;

/// The side of the level after one of side `n`, or `None` below the
/// one-texel level: `n / 2` for even `n`, else the power of two nearest
/// `n / 2` in octaves, `2^round(log2(n / 2))` (never `n` itself: for odd
/// `n >= 3`, `n / 2 >= 1.5` rounds to at least 2, and `log2(n / 2)` of an
/// integer `n` is never exactly half-way between two integers).
pub(super) fn next_side(n: usize) -> Option<usize> {
    match n {
        0 | 1 => None,
        _ if n % 2 == 0 => Some(n / 2),
        _ => Some(1 << (n as f64 / 2.0).log2().round() as u32),
    }
}

/// A position `num / den` on `[0, 1]`, kept exact so that edges shared by
/// two grids compare equal.
#[derive(Clone, Copy, Debug)]
pub(super) struct Edge {
    pub(super) num: u64,
    pub(super) den: u64,
}

impl Edge {
    pub(super) fn value(self) -> f64 {
        self.num as f64 / self.den as f64
    }
}

/// How a coarse 1-D grid of cells on `[0, 1]` covers a fine one: the fine
/// and coarse edges merged (duplicates once), so that every segment between
/// two merged edges lies in one fine and one coarse cell.
pub(super) struct Cover {
    /// The merged edges, increasing.
    pub(super) edges: Vec<Edge>,
    /// The fine cell of each segment `g` (between `edges[g]` and `edges[g + 1]`).
    pub(super) fine_cell: Vec<usize>,
    /// The segments of each coarse cell, as a range of `g`.
    pub(super) coarse_segments: Vec<std::ops::Range<usize>>,
}

impl Cover {
    pub(super) fn new(fine: usize, coarse: usize) -> Cover {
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
pub(super) fn downsample(map: &EnvMap, side: usize) -> EnvMap {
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
pub(super) fn face_area(x: f64, y: f64) -> f64 {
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
