//! The reconstruction `f(r) = sum_i c_i Y_i(r)` at every texel centre of
//! an output grid.
//!
//! Rules:
//!
//! - Every output texel is computed on its own, in parallel over output
//!   rows: the bits do not depend on the thread count.
//! - Equirect rows are separable (per row the Legendre sums, then per
//!   column the Fourier sum); cube rows evaluate the basis per texel,
//!   [`LANES`] texels at a time through the shared recurrence.
//! - [`LANES`] is a compile-time width (the vector registers the build
//!   targets), not a run-time level: each texel's arithmetic is the same
//!   whatever the lane count, with no fused multiply-adds, so the bits do
//!   not depend on it.

use super::coefficients::ShCoefficients;
use super::tables::{row_angles, ColumnTable, Recurrence, RowScratch, Visitor};
use crate::envmap::{EnvMap, Grid, Rgb};
use crate::prefilter::Progress;
use crate::sphere::face_texel_dir;
use crate::sphere::sh::{sh_polar_index, ShPolar};
use crate::sphere::Face;
use glam::DVec3;
use rayon::prelude::*;

/// `f(r) = sum_i c_i Y_i(r)` at every texel centre of `grid`, in parallel
/// over output rows (each texel on its own, so thread-count independent).
pub(super) fn reconstruct(
    coefficients: &ShCoefficients,
    grid: Grid,
    progress: &dyn Progress,
) -> EnvMap {
    let bands = coefficients.bands;
    let polar = ShPolar::new(bands);
    let row_len = grid.row_len();
    let mut texels = vec![[0.0f32; 3]; grid.len()];
    match grid {
        Grid::Equirect { width, height } => {
            let columns = ColumnTable::new(width, bands);
            texels
                .par_chunks_mut(row_len)
                .enumerate()
                .for_each(|(j, out)| {
                    let mut scratch = RowScratch::new(bands);
                    reconstruct_equirect_row(
                        &polar,
                        &columns,
                        coefficients,
                        j,
                        height,
                        &mut scratch,
                        out,
                    );
                    progress.advance(1);
                });
        }
        Grid::Cube { size } => {
            let recurrence = Recurrence::new(&polar);
            let ordered = m_major(&recurrence, coefficients);
            texels
                .par_chunks_mut(row_len)
                .enumerate()
                .for_each(|(row, out)| {
                    let (face, j) = (Face::ALL[row / size], row % size);
                    for (chunk, texels) in out.chunks_mut(LANES).enumerate() {
                        let mut dirs = [DVec3::ZERO; LANES];
                        for (k, d) in dirs.iter_mut().enumerate() {
                            // A short last chunk repeats its last texel.
                            let i = (chunk * LANES + k).min(size - 1);
                            *d = face_texel_dir(face, i, j, size);
                        }
                        let mut visit = Reconstruct {
                            coefficients: &ordered,
                            sums: [[0.0; LANES]; 6],
                            out: [[0.0; LANES]; 3],
                        };
                        recurrence.walk(&dirs, &mut visit);
                        for (k, texel) in texels.iter_mut().enumerate() {
                            *texel = [0, 1, 2].map(|c| visit.out[c][k] as f32);
                        }
                    }
                    progress.advance(1);
                });
        }
    }
    EnvMap::new(grid, texels).expect("grid and texels agree")
}

/// Row `j` of an equirect output: per `m` the Legendre sums
/// `A_m = sum_l Q_l^m c_{l,m}`, `B_m = sum_l Q_l^m c_{l,-m}`, then per
/// column `f = sum_m A_m cos(m phi) + B_m sin(m phi)`.
fn reconstruct_equirect_row(
    polar: &ShPolar,
    columns: &ColumnTable,
    coefficients: &ShCoefficients,
    j: usize,
    height: usize,
    scratch: &mut RowScratch,
    out: &mut [Rgb],
) {
    let bands = polar.bands();
    let (cos_t, sin_t) = row_angles(j, height);
    polar.eval(cos_t, sin_t, &mut scratch.polar);
    scratch.clear_sums();
    for l in 0..bands {
        for m in 0..=l {
            let q = scratch.polar[sh_polar_index(l, m)];
            let cos_c = coefficients.get(l, m as isize);
            for (sums, c) in scratch.cos_sums.iter_mut().zip(cos_c) {
                sums[m] += q * c;
            }
            if m > 0 {
                let sin_c = coefficients.get(l, -(m as isize));
                for (sums, c) in scratch.sin_sums.iter_mut().zip(sin_c) {
                    sums[m] += q * c;
                }
            }
        }
    }
    for (i, texel) in out.iter_mut().enumerate() {
        let (cos_m, sin_m) = columns.column(i);
        for ((value, cos_sums), sin_sums) in texel
            .iter_mut()
            .zip(&scratch.cos_sums)
            .zip(&scratch.sin_sums)
        {
            let mut v = 0.0;
            for m in 0..bands {
                v += cos_sums[m] * cos_m[m] + sin_sums[m] * sin_m[m];
            }
            *value = v as f32;
        }
    }
}

/// Output texels evaluated together by the cube reconstruction: the
/// recurrences run across texels in lanes the compiler vectorises, one
/// vector register per lane array (more lanes than that spill the six
/// sums; `cargo bench --bench prefilter -- sh` times the cube outputs).
/// Each texel's arithmetic is the same whatever the lane count, so the
/// bits are too.
const LANES: usize = if cfg!(target_feature = "avx512f") {
    8
} else if cfg!(target_feature = "avx") {
    4
} else {
    2
};

/// Coefficients `m`-major, `[c_{l,m} r g b, c_{l,-m} r g b]` (the second
/// half zero for `m = 0`).
fn m_major(recurrence: &Recurrence, coefficients: &ShCoefficients) -> Vec<[f64; 6]> {
    recurrence
        .pairs()
        .map(|(l, m)| {
            let cos_c = coefficients.get(l, m as isize);
            let sin_c = if m > 0 {
                coefficients.get(l, -(m as isize))
            } else {
                [0.0; 3]
            };
            [cos_c[0], cos_c[1], cos_c[2], sin_c[0], sin_c[1], sin_c[2]]
        })
        .collect()
}

/// The cube reconstruction: per `m`, `A = sum_l Q_l^m c_{l,m}` and
/// `B = sum_l Q_l^m c_{l,-m}` per channel, then `f += A cos + B sin`.
struct Reconstruct<'a> {
    coefficients: &'a [[f64; 6]],
    sums: [[f64; LANES]; 6],
    out: [[f64; LANES]; 3],
}

impl Visitor<LANES> for Reconstruct<'_> {
    fn begin(&mut self, _: &[f64; LANES], _: &[f64; LANES]) {
        self.sums = [[0.0; LANES]; 6];
    }

    fn band(&mut self, at: usize, q: &[f64; LANES]) {
        for (sum, &c) in self.sums.iter_mut().zip(&self.coefficients[at]) {
            for k in 0..LANES {
                sum[k] += q[k] * c;
            }
        }
    }

    fn end(&mut self, cos_m: &[f64; LANES], sin_m: &[f64; LANES]) {
        for c in 0..3 {
            for k in 0..LANES {
                self.out[c][k] += self.sums[c][k] * cos_m[k] + self.sums[3 + c][k] * sin_m[k];
            }
        }
    }
}
