//! `Method::Reduced`: the accurate method's own sums over a coarser level
//! of the input's pyramid, for lobes wide enough not to need every input
//! texel, at the coarsest level whose error is *measured* within the
//! target.
//!
//! The rules:
//!
//! - **What is summed.** Level `j >= 1` of the input's box-filtered
//!   pyramid ([`crate::envmap::Pyramid`]: each coarse texel the exact
//!   solid-angle mean of the finer texels it covers, so every level holds
//!   the input's flux) goes through the accurate method unchanged: the
//!   same kernel, bounds and normalisation, onto the output's grid. A
//!   level has `4^-j` of the input's texels, so its sums cost about
//!   `4^-j` of the accurate method's.
//! - **What it costs in accuracy.** A level's texel of width `H` moves the
//!   flux of the finer texels it covers to its centre. For light spread
//!   over the texel that is a midpoint-rule error, `(4^j - 1)` times the
//!   accurate method's own ([`super::midpoint_error`]); for light
//!   concentrated in a few finer texels (a sun) the move is first-order in
//!   `H`, and no bound on the map's spectrum sees where it falls. So the
//!   error is measured, not modelled.
//! - **How it is measured.** On a check lattice ([`check_grid`]): a cube
//!   grid whose texels are about one lobe width `sigma` apart, `n =
//!   ceil((pi / 2) / sigma)` a side, with `sigma = sqrt(2 (1 - c))` at the
//!   cosine `c` where the lobe's cut-off for `e^-1/2` lies (`1 /
//!   sqrt(s)` for Phong). The accurate method and each level are
//!   evaluated there and compared as `compare` compares maps (relative
//!   RMSE, every texel weighted by its solid angle, channels pooled). The
//!   error of a reduced map is a field as smooth as the lobe, which a
//!   lattice one width apart integrates almost exactly: on the bundled
//!   probes, at s = 10.8 to 513 and levels 1 to 3, the lattice's figure
//!   was within 0.7 % of itself of the error over the whole output
//!   (0.761 % and 0.761 %, 12.766 % and 12.782 %, 1.825 % and 1.838 %;
//!   the README has the table).
//! - **Which level.** Levels are tried from `j = 1` on, each measured,
//!   and the last one within `max_error` before the first one over it is
//!   used. The error mostly grows with `j` but not always (a sun can fall
//!   better on a coarser texel: 1.9 %, 12.6 % and 4.4 % at levels 2 to 4
//!   in a test); a coarser level within the target after one over it is
//!   not used. If even `j = 1` is over, or the
//!   lattice is no coarser than the output (the check would cost what the
//!   accurate method costs), the output is the accurate method's, and
//!   says so.
//! - **What it reports.** The level, its grid, the lattice and the
//!   measured error ([`ReducedLevel`]), which the manifest lists.
//!
//! The cost beyond the level's own sums is the accurate method on the
//! lattice, `(n / N)^2` of the output's evaluations (N its side), about
//! 2 % for s = 513 onto a 256 cube but at about a third of the kernel's
//! rate (the lattice's texels are too far apart for tiles to share much),
//! and each level tried on the lattice.

use super::accurate::{self, Source};
use super::{Bounds, Lobe, NoProgress, Progress, Stats};
use crate::envmap::metric::compare_maps;
use crate::envmap::{EnvMap, Grid};
use std::f64::consts::FRAC_PI_2;

/// The level a reduced map was summed from, and how it was checked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReducedLevel {
    /// The pyramid level, `>= 1`.
    pub level: usize,
    /// Its grid (the manifest gives its side: a cube's face size, an
    /// equirect map's rows).
    pub input: Grid,
    /// The check lattice.
    pub check: Grid,
    /// The relative RMSE measured there against the accurate method.
    pub measured_error: f64,
}

/// The lobe's width `sigma` (radians): `sqrt(2 (1 - c))` at the cut-off
/// cosine `c` of `e^-1/2`, `1 / sqrt(s)` for Phong's `c^s`.
pub fn lobe_width(lobe: Lobe) -> f64 {
    (2.0 * (1.0 - lobe.cutoff_cos((-0.5f64).exp()))).sqrt()
}

/// The check lattice of `lobe`: a cube grid about one lobe width a texel,
/// at least 2 a side.
pub fn check_grid(lobe: Lobe) -> Grid {
    let n = (FRAC_PI_2 / lobe_width(lobe)).ceil();
    Grid::Cube {
        size: (n as usize).max(2),
    }
}

/// Whether the check lattice of `lobe` is coarser than `output`: only
/// then can the reduced method save anything.
pub fn check_is_coarser(lobe: Lobe, output: Grid) -> bool {
    check_grid(lobe).len() < output.len()
}

/// What the reduced method made of one output.
pub(crate) enum Outcome {
    /// The map from a level, with the work done and the level.
    Reduced(EnvMap, Stats, ReducedLevel),
    /// No level qualified; why, for the output's note (nothing was
    /// filtered onto the output's grid).
    Declined(String),
}

/// The reduced method's map of `lobe` on `grid`: from `levels(j)`, the
/// accurate source of pyramid level `j` (`1 <= j < level_count`), at the
/// coarsest level measured within `max_error` against `full`'s; declined
/// when no level is, or the lattice is not coarser than `grid`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn filter<'s>(
    full: &Source,
    levels: impl Fn(usize) -> &'s Source<'static> + Sync,
    level_count: usize,
    lobe: Lobe,
    grid: Grid,
    bounds: Bounds,
    max_error: f64,
    progress: &dyn Progress,
) -> Outcome {
    let check = check_grid(lobe);
    if !check_is_coarser(lobe, grid) {
        return Outcome::Declined(format!(
            "the check lattice ({} a side) is no coarser than the output",
            check.side()
        ));
    }
    let on_check = |source: &Source| accurate::filter(source, lobe, check, bounds, &NoProgress).0;
    if level_count < 2 {
        return Outcome::Declined("the input has no coarser level".to_string());
    }
    // The reference and the first level side by side: each alone is too
    // small a job to keep both cores busy.
    let (reference, first) = rayon::join(|| on_check(full), || on_check(levels(1)));
    let mut first = Some(first);
    let mut chosen = None;
    let mut first_over = None;
    for j in 1..level_count {
        let source = levels(j);
        let candidate = first.take().unwrap_or_else(|| on_check(source));
        let measured = compare_maps(&reference, &candidate).pooled.rel_rmse;
        if measured.is_nan() || measured > max_error {
            first_over = Some((j, measured));
            break;
        }
        chosen = Some(ReducedLevel {
            level: j,
            input: source.grid(),
            check,
            measured_error: measured,
        });
    }
    let Some(chosen) = chosen else {
        // Level 1 was tried, so the first level over is known.
        let (j, measured) = first_over.expect("level 1 was measured");
        return Outcome::Declined(format!(
            "level {j} measured {} > {} on the {} check lattice",
            percent(measured),
            percent(max_error),
            check.side()
        ));
    };
    let (map, stats) = accurate::filter(levels(chosen.level), lobe, grid, bounds, progress);
    Outcome::Reduced(map, stats, chosen)
}

impl ReducedLevel {
    /// One line for the output's note.
    pub fn note(&self, max_error: f64) -> String {
        format!(
            "reduced: level {} ({} a side), measured {} <= {} on the {} check lattice",
            self.level,
            self.input.side(),
            percent(self.measured_error),
            percent(max_error),
            self.check.side()
        )
    }
}

fn percent(x: f64) -> String {
    format!("{:.3} %", 100.0 * x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envmap::Pyramid;
    use crate::prefilter::{Method, Options, Prepared};
    use glam::DVec3;

    /// A 128 cube with a small hard sun (about 4 x 4 texels) over a sky
    /// gradient: the case where moving light to a coarse texel's centre
    /// is first-order.
    fn sunny() -> EnvMap {
        let sun = DVec3::new(0.3, 0.5, 0.81).normalize();
        EnvMap::from_fn(Grid::Cube { size: 128 }, |d| {
            let s = if d.dot(sun) > 0.9995 { 2000.0 } else { 0.0 };
            [
                (0.5 + 0.4 * d.y + s) as f32,
                (0.4 + 0.2 * d.x + s) as f32,
                (0.3 + s) as f32,
            ]
        })
    }

    /// Relative RMSE over the whole output, written out from CONVENTIONS'
    /// definition (solid-angle weights, channels pooled), not from compare.
    fn whole_error(candidate: &EnvMap, reference: &EnvMap) -> f64 {
        let grid = reference.grid();
        let (mut num, mut den) = (0.0, 0.0);
        for t in 0..grid.len() {
            let dw = grid.texel_solid_angle(t);
            for c in 0..3 {
                let (x, y) = (
                    candidate.texels()[t][c] as f64,
                    reference.texels()[t][c] as f64,
                );
                num += dw * (x - y).powi(2);
                den += dw * y * y;
            }
        }
        (num / den).sqrt()
    }

    #[test]
    fn the_check_lattice_is_a_lobe_width_apart() {
        // sigma = sqrt(2 (1 - e^(-1 / (2 s)))) for c^s, about 1 / sqrt(s):
        // n = ceil((pi / 2) sqrt(s)) = 36 at s = 513, 16 at s = 100 (15.7).
        let n = |s: f64| check_grid(Lobe::Phong { shininess: s }).side();
        assert_eq!((n(513.0), n(100.0), n(22.5)), (36, 16, 8));
        // Irradiance (c): sigma = sqrt(2 (1 - e^-1/2)) = 0.887, n = 2.
        assert_eq!(check_grid(Lobe::Irradiance).side(), 2);
        let w = lobe_width(Lobe::Phong { shininess: 513.0 });
        assert!((w - (2.0 * (1.0 - (-0.5f64 / 513.0).exp())).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn it_takes_the_coarsest_level_within_the_target_over_the_whole_output() {
        let input = sunny();
        let pyramid = Pyramid::new(&input);
        let full = Source::new(&input);
        let bounds = Options::default().bounds;
        let grid = Grid::Cube { size: 32 };
        for (s, target) in [(100.0, 0.01), (100.0, 0.05), (30.0, 0.01), (300.0, 0.02)] {
            let lobe = Lobe::Phong { shininess: s };
            let (reference, _) = accurate::filter(&full, lobe, grid, bounds, &NoProgress);
            // Each level's error over the whole output, by brute force.
            let errors: Vec<f64> = (1..pyramid.level_count())
                .map(|j| {
                    let source = Source::owned(pyramid.level(j));
                    let (map, _) = accurate::filter(&source, lobe, grid, bounds, &NoProgress);
                    whole_error(&map, &reference)
                })
                .collect();
            let options = Options {
                method: Method::Reduced,
                max_error: target,
                ..Options::default()
            };
            let got = Prepared::new(&input, &options).filter(lobe, grid, &NoProgress);
            match got.reduced {
                Some(level) => {
                    let j = level.level;
                    let e = errors[j - 1];
                    eprintln!(
                        "s = {s} within {target}: level {j}, lattice {:.4e}, whole {e:.4e}, all {errors:.3?}",
                        level.measured_error
                    );
                    // The lattice's figure is the whole output's.
                    assert!(
                        (level.measured_error / e - 1.0).abs() < 0.05,
                        "s = {s}: lattice {} vs whole {e}",
                        level.measured_error
                    );
                    assert!(e <= 1.05 * target, "s = {s} level {j}: {e} > {target}");
                    // The next level is over (or there is none).
                    if let Some(&next) = errors.get(j) {
                        assert!(next > 0.95 * target, "s = {s}: level {} is {next}", j + 1);
                    }
                    assert_eq!(got.method, Method::Reduced);
                    assert_eq!(got.map, {
                        let source = Source::owned(pyramid.level(j));
                        accurate::filter(&source, lobe, grid, bounds, &NoProgress).0
                    });
                }
                None => {
                    assert!(
                        errors[0] > 0.95 * target,
                        "s = {s}: level 1 is {}",
                        errors[0]
                    );
                    assert_eq!(got.method, Method::Accurate);
                    assert_eq!(got.map, reference);
                }
            }
        }
    }

    #[test]
    fn it_declines_to_the_accurate_map_and_says_why() {
        let input = sunny();
        let lobe = Lobe::Phong { shininess: 100.0 };
        let grid = Grid::Cube { size: 32 };
        let accurate = Prepared::new(&input, &Options::default()).filter(lobe, grid, &NoProgress);
        // No level is within 1e-6.
        let options = Options {
            method: Method::Reduced,
            max_error: 1e-6,
            ..Options::default()
        };
        let got = Prepared::new(&input, &options).filter(lobe, grid, &NoProgress);
        assert_eq!((got.method, got.reduced), (Method::Accurate, None));
        assert_eq!(got.map, accurate.map);
        let why = got.why.unwrap().to_string();
        assert!(
            why.starts_with("accurate: reduced declined, level 1 measured "),
            "{why}"
        );
        // A lattice as fine as the output: s = 100 needs 16 a side.
        let small = Grid::Cube { size: 16 };
        let got = Prepared::new(&input, &options).filter(lobe, small, &NoProgress);
        assert_eq!(got.method, Method::Accurate);
        assert!(got
            .why
            .unwrap()
            .to_string()
            .contains("no coarser than the output"));
    }
}
