//! What the SH projection and reconstruction share: the per-column
//! `cos / sin (m phi)` table and per-row scratch of the separable equirect
//! sums, and the polar recurrence run across several directions at once
//! for the cube grids.
//!
//! Rules: the recurrence visits `(l, m)` `m`-major ([`Recurrence::pairs`])
//! and runs lane by lane, the same operations per direction whatever the
//! lane count, so a direction's values do not depend on its neighbours.

use crate::sphere::equirect_texel_dir;
use crate::sphere::sh::{sh_angles, sh_azimuth, sh_column_factor, sh_polar_count, ShPolar, SH_Y00};
use glam::DVec3;
use std::f64::consts::{PI, SQRT_2};

/// `cos(m phi_i)`, `sin(m phi_i)` for every column `i` of an equirect grid,
/// column-major (`[i * bands + m]`), and the columns' azimuthal integrals
/// `dphi sinc(m dphi / 2)` per `m`.
pub(super) struct ColumnTable {
    pub(super) bands: usize,
    pub(super) cos: Vec<f64>,
    pub(super) sin: Vec<f64>,
    pub(super) integral: Vec<f64>,
}

impl ColumnTable {
    pub(super) fn new(width: usize, bands: usize) -> ColumnTable {
        let (mut cos, mut sin) = (vec![0.0; width * bands], vec![0.0; width * bands]);
        if bands > 0 {
            for ((i, c), s) in cos
                .chunks_exact_mut(bands)
                .enumerate()
                .zip(sin.chunks_exact_mut(bands))
            {
                let (_, _, cos_p, sin_p) = sh_angles(equirect_texel_dir(i, 0, width, 2));
                sh_azimuth(cos_p, sin_p, c, s);
            }
        }
        let dphi = 2.0 * PI / width as f64;
        let integral = (0..bands)
            .map(|m| dphi * sh_column_factor(m, dphi))
            .collect();
        ColumnTable {
            bands,
            cos,
            sin,
            integral,
        }
    }

    pub(super) fn column(&self, i: usize) -> (&[f64], &[f64]) {
        let range = i * self.bands..(i + 1) * self.bands;
        (&self.cos[range.clone()], &self.sin[range])
    }
}

/// `(cos theta, sin theta)` of equirect row `j` of `height`.
pub(super) fn row_angles(j: usize, height: usize) -> (f64, f64) {
    let (cos_t, sin_t, _, _) = sh_angles(equirect_texel_dir(0, j, 2 * height, height));
    (cos_t, sin_t)
}

/// Per-row work arrays: the polar factors (and their integrals over the
/// row) and, per channel and `m`, the row's Fourier sums (projection) or
/// Legendre sums (reconstruction).
pub(super) struct RowScratch {
    pub(super) polar: Vec<f64>,
    pub(super) polar_integral: Vec<f64>,
    pub(super) cos_sums: [Vec<f64>; 3],
    pub(super) sin_sums: [Vec<f64>; 3],
}

impl RowScratch {
    pub(super) fn new(bands: usize) -> RowScratch {
        RowScratch {
            polar: vec![0.0; sh_polar_count(bands)],
            polar_integral: vec![0.0; sh_polar_count(bands)],
            cos_sums: [0; 3].map(|_| vec![0.0; bands]),
            sin_sums: [0; 3].map(|_| vec![0.0; bands]),
        }
    }

    pub(super) fn clear_sums(&mut self) {
        for v in self.cos_sums.iter_mut().chain(self.sin_sums.iter_mut()) {
            v.fill(0.0);
        }
    }
}

/// The polar recurrence constants `m`-major (for each `m`, `l = m .. B`),
/// the order in which [`Recurrence::walk`] visits the functions.
pub(super) struct Recurrence {
    pub(super) bands: usize,
    /// `sqrt((2m + 1) / (2m))` by `m`.
    pub(super) diagonal: Vec<f64>,
    /// `(a_lm, a_lm b_lm)` (for `l >= m + 2`; otherwise unused).
    pub(super) steps: Vec<(f64, f64)>,
}

/// What [`Recurrence::walk`] does with the values it computes.
pub(super) trait Visitor<const N: usize> {
    /// Order `m` starts; `cos_m`, `sin_m` are `cos / sin (m phi)`.
    fn begin(&mut self, cos_m: &[f64; N], sin_m: &[f64; N]);
    /// The polar factors `Q_l^m` of the `at`-th `(l, m)` in `m`-major order.
    fn band(&mut self, at: usize, q: &[f64; N]);
    /// Order `m` is done.
    fn end(&mut self, cos_m: &[f64; N], sin_m: &[f64; N]);
}

impl Recurrence {
    pub(super) fn new(polar: &ShPolar) -> Recurrence {
        let bands = polar.bands();
        let mut steps = Vec::with_capacity(sh_polar_count(bands));
        for m in 0..bands {
            for l in m..bands {
                steps.push(if l >= m + 2 {
                    polar.step(l, m)
                } else {
                    (0.0, 0.0)
                });
            }
        }
        Recurrence {
            bands,
            diagonal: (0..bands)
                .map(|m| if m == 0 { 0.0 } else { polar.diagonal_step(m) })
                .collect(),
            steps,
        }
    }

    /// The `(l, m)` pairs in `m`-major order.
    pub(super) fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.bands).flat_map(move |m| (m..self.bands).map(move |l| (l, m)))
    }

    /// Runs the recurrences of [`ShPolar::eval`] and the azimuth's complex
    /// multiplication for `N` directions at once, lane by lane.
    #[inline(always)]
    pub(super) fn walk<const N: usize, V: Visitor<N>>(&self, dirs: &[DVec3; N], visit: &mut V) {
        let (mut x, mut sin_t, mut cos_p, mut sin_p) = ([0.0; N], [0.0; N], [0.0; N], [0.0; N]);
        for (k, d) in dirs.iter().enumerate() {
            (x[k], sin_t[k], cos_p[k], sin_p[k]) = sh_angles(*d);
        }
        let mut diagonal = [SH_Y00; N];
        let (mut cos_m, mut sin_m) = ([1.0; N], [0.0; N]);
        let mut at = 0;
        for m in 0..self.bands {
            if m > 0 {
                let step = self.diagonal[m];
                for k in 0..N {
                    diagonal[k] *= step * sin_t[k];
                    let c = cos_m[k] * cos_p[k] - sin_m[k] * sin_p[k];
                    sin_m[k] = sin_m[k] * cos_p[k] + cos_m[k] * sin_p[k];
                    cos_m[k] = c;
                }
            }
            visit.begin(&cos_m, &sin_m);
            let scale = if m == 0 { 1.0 } else { SQRT_2 };
            let mut p1: [f64; N] = diagonal.map(|v| v * scale);
            visit.band(at, &p1);
            at += 1;
            if m + 1 < self.bands {
                let f = ((2 * m + 3) as f64).sqrt();
                let p: [f64; N] = std::array::from_fn(|k| f * x[k] * p1[k]);
                visit.band(at, &p);
                at += 1;
                let mut p2 = p1;
                p1 = p;
                for _ in m + 2..self.bands {
                    let (a, ab) = self.steps[at];
                    let p: [f64; N] = std::array::from_fn(|k| a * x[k] * p1[k] - ab * p2[k]);
                    visit.band(at, &p);
                    at += 1;
                    p2 = p1;
                    p1 = p;
                }
            }
            visit.end(&cos_m, &sin_m);
        }
    }
}
