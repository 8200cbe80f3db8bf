//! The accurate method: every input texel, its exact solid angle, and the
//! discrete weight-sum normalisation of CONVENTIONS.md section 4,
//! `R(r) = sum_t L_t k(r.w_t) dw_t / sum_t k(r.w_t) dw_t`.
//!
//! The input is laid out once as structure-of-arrays rows, so that the cosine
//! of texel `t` to the lobe axis `r` is `c = p a_t + q b_t + r0` with
//! per-row constants (the kernel's form):
//!
//! - equirect row `j` (polar angle `theta_j`), column `i` (azimuth `phi_i`):
//!   `c = (r_x sin theta_j) cos phi_i + (r_z sin theta_j) sin phi_i +
//!   r_y cos theta_j`; `a = cos phi`, `b = sin phi` are shared by every
//!   row and the row's one solid angle scales its weights;
//! - cube face `(S, T, N)`, row `t_j`, column `s_i`, `len = |(s, t, 1)|`:
//!   `c = (r.S) (s / len) + (r.T t_j + r.N) (1 / len)`, with per-texel
//!   `a = s / len`, `b = 1 / len` and solid angle.
//!
//! With bounds, output texels are taken in square tiles (side chosen per
//! run by [`tile_side`]'s cost rule). A tile gathers once the input texels
//! of the cap that holds all its members' cones (bounds.rs's spans for
//! that cap, each trimmed to it): short runs are copied into one
//! contiguous run in the direction form `c = r_x x + r_y y + r_z z`, long
//! ones are read where they are in the layout's own form, and every
//! member then sums them with its own axis. The kernel still tests `c >= cmin` per texel,
//! so the tile decides only what is looked at. Without bounds every
//! output texel reads the spans of whole rows.
//!
//! Each output texel's sum runs over its texels in a fixed order (span
//! sums in `f32` lanes, folded into `f64` on a fixed schedule), and tiles
//! and rows depend on the output grid alone while they are spread over
//! threads, so the output bits do not depend on the thread count.
//!
//! The files: `source.rs` lays the input out for the kernel and lists the
//! spans a cap reaches; `tile.rs` gathers a tile's texels and picks the
//! tile side; `kernel.rs` is the inner loop over spans and `power.rs` its
//! lobe weights. This file runs one filter: the run's cut-off, the path
//! (the `f32` kernel, or `f64` for lobes narrower than a texel), and the
//! output rows or tiles spread over threads.

mod kernel;
mod power;
mod source;
mod tile;

pub(crate) use source::Source;

use super::bounds::COS_MARGIN;
use super::{Bounds, Lobe, Progress, Stats};
use crate::envmap::{EnvMap, Grid, Rgb};
use glam::DVec3;
use kernel::Accumulator;
use power::{Power, WeightRule};
use rayon::prelude::*;
use source::{max_texel_radius, FLUSH_WEIGHT};
use tile::{axis_span, segments, tile_cap, tile_side, Tile, SEGMENT_TEXELS};

/// Smallest guaranteed peak weight for which the `f32` kernel is used
/// (`2^-20`): the weights flushed below [`FLUSH_WEIGHT`], at most `4 pi` of
/// solid angle in all, then stay under `2^-60 4 pi / dw` of the peak
/// texel's weight, below 1e-11 for texels of `dw > 1e-6` (maps up to
/// 4096 x 2048).
const NARROW_PEAK: f64 = 1.0 / (1u64 << 20) as f64;

/// The cut-off of one filter run: the kernel's [`WeightRule`] and the cap
/// whose spans it reads.
struct RunCutoff {
    /// What the kernel drops and how it weighs the rest.
    kernel: WeightRule,
    /// Cosine of the cap the spans must enclose, or `None` for every texel.
    span_cos: Option<f64>,
}

impl RunCutoff {
    fn new(lobe: Lobe, bounds: Bounds) -> RunCutoff {
        let power = match lobe.ggx_h() {
            Some(h) => Power::Ggx(h as f32),
            None => Power::of(lobe.exponent()),
        };
        // Weights below 2^-80 are flushed to 0 on every path: c^e < 2^-80
        // exactly when c < 2^(-80 / e). That keeps the powers, and their
        // products with solid angles (down to about 2^-38 on the largest
        // maps) and radiance, out of subnormal numbers, which cost a
        // microcode assist each (unbounded s = 80 ran at a third of the
        // speed of s = 10 with the cut at 2^-126).
        // (For GGX, where c / (1 + h (1 - c))^2 < 2^-80.)
        let flush = lobe.cos_at_weight(FLUSH_WEIGHT);
        match bounds {
            Bounds::Tolerance(eps) => {
                let cmin = lobe.cutoff_cos(eps);
                let kernel = match lobe.ggx_h() {
                    // Too sharp for f32 cosines: the distance form, on
                    // tiles that gather every run (see Tile::gather).
                    Some(h) if !lobe.f32_cosines_suffice() => {
                        WeightRule::ggx_near(cmin.max(flush), h as f32)
                    }
                    _ => WeightRule::new(cmin.max(flush) as f32, power),
                };
                RunCutoff {
                    kernel,
                    span_cos: Some(cmin - COS_MARGIN),
                }
            }
            // Any positive cosine: the clamp max(0, c) of the lobe.
            Bounds::Off => RunCutoff {
                kernel: WeightRule::new(flush.max(f32::MIN_POSITIVE as f64) as f32, power),
                span_cos: None,
            },
        }
    }
}

/// The accurate method on a prepared source.
pub(crate) fn filter(
    source: &Source,
    lobe: Lobe,
    grid: Grid,
    bounds: Bounds,
    progress: &dyn Progress,
) -> (EnvMap, Stats) {
    let cut = RunCutoff::new(lobe, bounds);
    let cmin = match bounds {
        Bounds::Tolerance(eps) => Some(lobe.cutoff_cos(eps)),
        Bounds::Off => None,
    };
    // Every output direction has an input texel centre within the largest
    // texel radius, so the lobe's peak weight is at least cos(radius)^e.
    // While that is above NARROW_PEAK the flushed weights are negligible;
    // below it, sum in f64.
    // A GGX lobe too sharp for f32 cosines takes the distance form with
    // bounds (tiles gather the directions), and is summed in f64 without
    // them or when even the distances cannot resolve it.
    let narrow = sums_in_f64(source.grid(), lobe, bounds);
    let run = Run {
        source,
        cut: &cut,
        lobe,
        cmin,
        grid,
        progress,
    };
    let bands = match (cut.span_cos, narrow) {
        (Some(span_cos), false) => {
            let side = tile_side(source.grid(), grid, span_cos.clamp(-1.0, 1.0).acos());
            bands(grid, side)
                .into_par_iter()
                .map(|band| run.tiled_band(band, side, span_cos))
                .collect::<Vec<_>>()
        }
        _ => bands(grid, 1)
            .into_par_iter()
            .map(|band| run.row(band.start, narrow))
            .collect(),
    };
    let mut texels = Vec::with_capacity(grid.len());
    let mut stats = Stats::default();
    for (values, band_stats) in bands {
        texels.extend(values);
        stats = stats.plus(&band_stats);
    }
    (
        EnvMap::new(grid, texels).expect("grid and texels agree"),
        stats,
    )
}

/// Whether [`filter`] sums `lobe` in `f64` from an input on `grid` with
/// `bounds` (every output texel through [`Source::narrow_lobe_value`]):
/// when the lobe's guaranteed peak weight, at the largest texel radius, is
/// under [`NARROW_PEAK`], or when `f32` cannot resolve it: GGX below
/// roughness ~0.088 without bounds (the rows' own form has no directions
/// for the distance form), below ~0.011 with them.
pub(crate) fn sums_in_f64(grid: Grid, lobe: Lobe, bounds: Bounds) -> bool {
    let resolved = lobe.f32_cosines_suffice()
        || (matches!(bounds, Bounds::Tolerance(_)) && lobe.f32_distances_suffice());
    lobe.weight(max_texel_radius(grid).cos()) < NARROW_PEAK || !resolved
}

/// How [`filter`] forms a lobe's weights: the kernel path, which sets the
/// method's speed (auto's time model reads it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum WeightPath {
    /// A whole exponent by repeated squaring (irradiance's linear weight
    /// too).
    Whole,
    /// A real exponent by the narrow-cone series (`accurate/power.rs`).
    Series,
    /// A real exponent by `exp2(e log2 c)`.
    Real,
    /// GGX in `f32`.
    Ggx,
    /// Every output texel summed in `f64` ([`sums_in_f64`]).
    F64,
}

/// The [`WeightPath`] of `lobe` from an input on `grid` with `bounds`,
/// decided as [`filter`] decides it.
pub(crate) fn weight_path(grid: Grid, lobe: Lobe, bounds: Bounds) -> WeightPath {
    if sums_in_f64(grid, lobe, bounds) {
        return WeightPath::F64;
    }
    let cut = RunCutoff::new(lobe, bounds).kernel;
    match cut.power {
        Power::Ggx(_) | Power::GgxNear(_) => WeightPath::Ggx,
        Power::Real(_) if cut.takes_series() => WeightPath::Series,
        Power::Real(_) => WeightPath::Real,
        Power::Linear | Power::Integer(_) => WeightPath::Whole,
    }
}

/// What every output texel of one filter run shares.
struct Run<'s, 'a> {
    source: &'s Source<'a>,
    cut: &'s RunCutoff,
    lobe: Lobe,
    /// The lobe's cut-off cosine, `None` without bounds.
    cmin: Option<f64>,
    grid: Grid,
    progress: &'s dyn Progress,
}

/// Output rows `start..start + len` (each of [`Grid::row_len`] texels),
/// never across a cube face's edge.
#[derive(Clone, Copy, Debug)]
struct Band {
    start: usize,
    len: usize,
}

/// The output's rows in bands of `side` rows (fewer at a face's or the
/// map's end), top to bottom.
fn bands(grid: Grid, side: usize) -> Vec<Band> {
    let per_face = match grid {
        Grid::Cube { size } => size,
        Grid::Equirect { height, .. } => height,
    };
    (0..grid.rows())
        .step_by(per_face)
        .flat_map(|face_start| {
            (0..per_face).step_by(side).map(move |j| Band {
                start: face_start + j,
                len: side.min(per_face - j),
            })
        })
        .collect()
}

impl Run<'_, '_> {
    /// The value at `r` summed in `f64` relative to the nearest texel (the
    /// narrow-lobe path, and the fallback for an empty cone), counted.
    fn f64_value(&self, r: DVec3, stats: &mut Stats) -> Rgb {
        let (value, empty) = self.source.narrow_lobe_value(r, self.lobe, self.cmin);
        stats.f64_texels += 1;
        stats.empty_cones += u64::from(empty);
        value
    }

    /// One output row without tiles: every texel in `f64` (narrow lobes),
    /// or, without bounds, the spans of whole rows.
    fn row(&self, row: usize, narrow: bool) -> (Vec<Rgb>, Stats) {
        let mut stats = Stats::default();
        let row_len = self.grid.row_len();
        let texels_in = self.source.texels();
        let mut spans = Vec::new();
        if !narrow {
            // Without bounds every axis gets the same spans.
            self.source.spans(DVec3::Y, None, &mut spans);
        }
        let mut kernel_spans = Vec::new();
        let out = (0..row_len)
            .map(|x| {
                let r = self.grid.texel_dir(row * row_len + x);
                if narrow {
                    return self.f64_value(r, &mut stats);
                }
                kernel_spans.clear();
                kernel_spans.extend(spans.iter().map(|(span, g)| g.span_for(r, span)));
                let mut acc = Accumulator::new();
                acc.add_spans(&self.cut.kernel, &texels_in, &kernel_spans);
                acc.flush();
                self.finish(r, &acc, &mut stats)
            })
            .collect();
        self.progress.advance(1);
        (out, stats)
    }

    /// An output texel's value from its sums (or from the `f64` path when
    /// they hold no weight), counted.
    fn finish(&self, r: DVec3, acc: &Accumulator, stats: &mut Stats) -> Rgb {
        stats.evaluated += acc.evaluated;
        stats.in_cone += acc.in_cone;
        if acc.weight > 0.0 {
            acc.rgb.map(|v| (v / acc.weight) as f32)
        } else {
            self.f64_value(r, stats)
        }
    }

    /// One band of output rows in tiles of `side` x `side` texels, each
    /// tile summing the texels it gathered for the cap of cosine
    /// `span_cos` around every one of its texels.
    fn tiled_band(&self, band: Band, side: usize, span_cos: f64) -> (Vec<Rgb>, Stats) {
        let mut stats = Stats::default();
        let row_len = self.grid.row_len();
        let mut out = vec![[0.0f32; 3]; band.len * row_len];
        let mut tile = Tile::default();
        let mut spans = Vec::new();
        let mut accs = Vec::new();
        let mut kernel_spans = Vec::new();
        for col in (0..row_len).step_by(side) {
            let cols = side.min(row_len - col);
            // Output texels of the tile, row-major: (index in `out`, axis).
            let members: Vec<(usize, DVec3)> = (0..band.len)
                .flat_map(|j| (col..col + cols).map(move |i| j * row_len + i))
                .map(|o| (o, self.grid.texel_dir(band.start * row_len + o)))
                .collect();
            let (centre, tile_cos) = tile_cap(members.iter().map(|&(_, d)| d), span_cos);
            // The distance form reads directions, which only gathered
            // runs carry: gather them all.
            let pack_all = matches!(self.cut.kernel.power, Power::GgxNear(_));
            tile.gather(self.source, centre, tile_cos, pack_all, &mut spans);
            accs.clear();
            accs.resize_with(members.len(), Accumulator::new);
            // Segment by segment, every member: a segment stays in cache
            // while the tile's members sum it.
            let packed = tile.texels();
            for first in (0..tile.len).step_by(SEGMENT_TEXELS) {
                let len = SEGMENT_TEXELS.min(tile.len - first);
                for (acc, &(_, r)) in accs.iter_mut().zip(&members) {
                    let span = axis_span(r, first, len);
                    acc.add_spans(&self.cut.kernel, &packed, &[span]);
                }
            }
            let in_place = self.source.texels();
            for segment in segments(&tile.long) {
                for (acc, &(_, r)) in accs.iter_mut().zip(&members) {
                    kernel_spans.clear();
                    kernel_spans.extend(segment.iter().map(|(span, g)| g.span_for(r, span)));
                    acc.add_spans(&self.cut.kernel, &in_place, &kernel_spans);
                }
            }
            for (acc, &(o, r)) in accs.iter_mut().zip(&members) {
                acc.flush();
                out[o] = self.finish(r, acc, &mut stats);
            }
        }
        self.progress.advance(band.len as u64);
        (out, stats)
    }
}

#[cfg(test)]
mod tests;
