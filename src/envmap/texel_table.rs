//! Texel centre directions and solid angles from small tables, for loops
//! that visit many texels one at a time in `f64`.
//!
//! [`Grid::texel_dir`] and [`Grid::texel_solid_angle`] recompute their
//! trigonometry on every call (two `sin_cos` for an equirect direction,
//! two cosines for its row's solid angle, four `atan2` for a cube texel's).
//! A [`TexelTable`] computes them once per row and column (equirect) or
//! per texel of one face (cube: the six faces share their solid angles),
//! with the same expressions in the same order, so every value it returns
//! is bit for bit the grid's own. Memory: `O(W + H)` for an equirect grid,
//! `N^2` for a cube's solid angles; a cube direction is still computed
//! (no trigonometry: a normalisation).

use super::Grid;
use crate::sphere::{cube_texel_solid_angle, equirect_row_solid_angle, face_texel_dir, Face};
use glam::DVec3;
use std::f64::consts::PI;

/// [`Grid::texel_dir`] and [`Grid::texel_solid_angle`] by table.
#[derive(Clone, Debug)]
pub struct TexelTable {
    grid: Grid,
    /// Equirect: per row; cube: per texel of a face, row-major.
    solid_angles: Vec<f64>,
    /// Equirect: per row `(sin theta, cos theta)`; empty for a cube.
    rows: Vec<(f64, f64)>,
    /// Equirect: per column `(sin phi, cos phi)`; empty for a cube.
    columns: Vec<(f64, f64)>,
}

impl TexelTable {
    /// The tables of `grid`.
    pub fn new(grid: Grid) -> TexelTable {
        match grid {
            Grid::Equirect { width, height } => TexelTable {
                grid,
                solid_angles: (0..height)
                    .map(|j| equirect_row_solid_angle(j, width, height))
                    .collect(),
                // The expressions of `sphere::equirect_uv_to_dir`, texel centre
                // by texel centre.
                rows: (0..height)
                    .map(|j| (PI * ((j as f64 + 0.5) / height as f64)).sin_cos())
                    .collect(),
                columns: (0..width)
                    .map(|i| (2.0 * PI * ((i as f64 + 0.5) / width as f64 - 0.5)).sin_cos())
                    .collect(),
            },
            Grid::Cube { size } => TexelTable {
                grid,
                solid_angles: (0..size * size)
                    .map(|t| cube_texel_solid_angle(t % size, t / size, size))
                    .collect(),
                rows: Vec::new(),
                columns: Vec::new(),
            },
        }
    }

    /// The unit direction through texel `index`'s centre, equal to
    /// [`Grid::texel_dir`].
    #[inline]
    pub fn dir(&self, index: usize) -> DVec3 {
        match self.grid {
            Grid::Equirect { width, .. } => {
                let (st, ct) = self.rows[index / width];
                let (sp, cp) = self.columns[index % width];
                DVec3::new(st * cp, ct, st * sp)
            }
            Grid::Cube { size } => face_texel_dir(
                Face::ALL[index / (size * size)],
                index % size,
                (index / size) % size,
                size,
            ),
        }
    }

    /// Texel `index`'s solid angle, equal to [`Grid::texel_solid_angle`].
    #[inline]
    pub fn solid_angle(&self, index: usize) -> f64 {
        match self.grid {
            Grid::Equirect { width, .. } => self.solid_angles[index / width],
            Grid::Cube { size } => self.solid_angles[index % (size * size)],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_value_is_the_grids_own_bit_for_bit() {
        for grid in [
            Grid::equirect(1),
            Grid::equirect(3),
            Grid::equirect(64),
            Grid::Equirect {
                width: 10,
                height: 7,
            },
            Grid::Cube { size: 1 },
            Grid::Cube { size: 5 },
            Grid::Cube { size: 32 },
        ] {
            let table = TexelTable::new(grid);
            for t in 0..grid.len() {
                let (want, got) = (grid.texel_dir(t), table.dir(t));
                assert_eq!(
                    want.to_array().map(f64::to_bits),
                    got.to_array().map(f64::to_bits)
                );
                assert_eq!(
                    grid.texel_solid_angle(t).to_bits(),
                    table.solid_angle(t).to_bits(),
                    "{grid:?} texel {t}"
                );
            }
        }
    }
}
