//! The projection `L_lm = sum_t L_t int_t Y_lm dw`, each texel's exact
//! integral of the basis (see the module doc of `sh`), and its equirect
//! form.
//!
//! Rules:
//!
//! - Blocks of [`ROWS_PER_TASK`] input rows are summed in parallel and the
//!   blocks added in order: the bits do not depend on the thread count.
//! - Equirect rows are separable: per row the Fourier sums over its
//!   columns, then the polar integrals `P_l^m` of the row times the
//!   columns' azimuthal integrals `A_m` (`project_equirect_row`).
//! - Cube maps go through `project_cube.rs`.

use super::coefficients::ShCoefficients;
use super::project_cube::{cube_nodes, project_cube_rows, TexelRule, PROJECT_LANES};
use super::tables::{ColumnTable, Recurrence, RowScratch};
use crate::envmap::{EnvMap, Grid, Rgb};
use crate::sphere::sh::{
    sh_count, sh_index, sh_polar_count, sh_polar_index, ShPolar, ShPolarIntegral,
};
use rayon::prelude::*;
use std::f64::consts::PI;

/// Input rows per parallel projection task: fixed, so that the order of the
/// additions (and the bits) does not depend on the thread count.
const ROWS_PER_TASK: usize = 8;

/// `L_lm = sum_t L_t int_t Y_lm dw` of `map` on `bands` bands, in `f64`:
/// each texel's exact integral of the basis (see the module doc).
pub fn sh_project(map: &EnvMap, bands: usize) -> ShCoefficients {
    sh_project_with(map, bands, cube_nodes(map.grid(), bands))
}

/// [`sh_project`] with `cube_nodes` Gauss-Legendre nodes per axis of a
/// cube texel (ignored for equirect maps); `1` is the centre rule.
pub(super) fn sh_project_with(map: &EnvMap, bands: usize, cube_nodes: usize) -> ShCoefficients {
    let polar = ShPolar::new(bands);
    let rows: Vec<usize> = (0..map.grid().rows()).collect();
    let blocks = rows.par_chunks(ROWS_PER_TASK);
    let partial: Vec<Vec<[f64; 3]>> = match map.grid() {
        Grid::Equirect { width, height } => {
            let columns = ColumnTable::new(width, bands);
            let integral = ShPolarIntegral::new(polar, PI / height as f64);
            blocks
                .map(|rows| {
                    let mut acc = vec![[0.0; 3]; sh_count(bands)];
                    let mut scratch = RowScratch::new(bands);
                    for &j in rows {
                        let texels = &map.texels()[j * width..(j + 1) * width];
                        project_equirect_row(
                            &integral,
                            &columns,
                            texels,
                            j,
                            height,
                            &mut scratch,
                            &mut acc,
                        );
                    }
                    acc
                })
                .collect()
        }
        Grid::Cube { size } => {
            let recurrence = Recurrence::new(&polar);
            let rule = TexelRule::new(size, cube_nodes);
            blocks
                .map(|rows| {
                    let mut lanes = vec![[[0.0; PROJECT_LANES]; 6]; sh_polar_count(bands)];
                    project_cube_rows(&recurrence, &rule, map, rows, &mut lanes);
                    // The lanes in a fixed order: the bits depend on the
                    // block alone.
                    let m_acc: Vec<[f64; 6]> = lanes
                        .iter()
                        .map(|channels| channels.map(|lane| lane.iter().sum::<f64>()))
                        .collect();
                    let mut acc = vec![[0.0; 3]; sh_count(bands)];
                    for ((l, m), v) in recurrence.pairs().zip(&m_acc) {
                        acc[sh_index(l, m as isize)] = [v[0], v[1], v[2]];
                        if m > 0 {
                            acc[sh_index(l, -(m as isize))] = [v[3], v[4], v[5]];
                        }
                    }
                    acc
                })
                .collect()
        }
    };
    // The blocks in order: the same additions whatever the thread count.
    let mut coefficients = vec![[0.0; 3]; sh_count(bands)];
    for block in &partial {
        for (sum, v) in coefficients.iter_mut().zip(block) {
            for (s, v) in sum.iter_mut().zip(v) {
                *s += v;
            }
        }
    }
    ShCoefficients {
        bands,
        coefficients,
    }
}

/// Adds equirect row `j`'s share to `acc`. With `C_m = sum_i L_i cos(m
/// phi_i)` and `S_m` likewise (at the column centres), `A_m = dphi
/// sinc(m dphi / 2)` the columns' azimuthal integral over their centre
/// value and `P_l^m = int_row Q_l^m sin theta dtheta`, the row adds
/// `P_l^m A_m C_m` to `(l, m)` and `P_l^m A_m S_m` to `(l, -m)`.
fn project_equirect_row(
    integral: &ShPolarIntegral,
    columns: &ColumnTable,
    texels: &[Rgb],
    j: usize,
    height: usize,
    scratch: &mut RowScratch,
    acc: &mut [[f64; 3]],
) {
    let bands = integral.polar().bands();
    scratch.clear_sums();
    for (i, texel) in texels.iter().enumerate() {
        let (cos_m, sin_m) = columns.column(i);
        for ((&v, cos_sums), sin_sums) in texel
            .iter()
            .zip(&mut scratch.cos_sums)
            .zip(&mut scratch.sin_sums)
        {
            let v = v as f64;
            for (sum, &cm) in cos_sums.iter_mut().zip(cos_m) {
                *sum += v * cm;
            }
            for (sum, &sm) in sin_sums.iter_mut().zip(sin_m) {
                *sum += v * sm;
            }
        }
    }
    let h = PI / height as f64;
    integral.integrate(
        j as f64 * h,
        (j + 1) as f64 * h,
        &mut scratch.polar,
        &mut scratch.polar_integral,
    );
    for l in 0..bands {
        for m in 0..=l {
            let q = scratch.polar_integral[sh_polar_index(l, m)] * columns.integral[m];
            for (a, sums) in acc[sh_index(l, m as isize)]
                .iter_mut()
                .zip(&scratch.cos_sums)
            {
                *a += q * sums[m];
            }
            if m > 0 {
                for (a, sums) in acc[sh_index(l, -(m as isize))]
                    .iter_mut()
                    .zip(&scratch.sin_sums)
                {
                    *a += q * sums[m];
                }
            }
        }
    }
}
