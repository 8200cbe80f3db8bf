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
//! - **The split form, for heavy tails** ([`Form`]). GGX's bounded cone
//!   is a hemisphere at roughness 1/6 (its tail falls as `theta^-4`), so
//!   one level's sums over it still cost `4^-j` of a hemisphere per output
//!   texel, and a level coarse enough to be cheap moves the peak's light
//!   too far (level 1 measured 2.1 % on the bundled probe). Where the
//!   bounded cone has at least [`SPLIT_MIN_CONE_RATIO`] times the solid
//!   angle of the near cone holding `1 - SPLIT_TAIL_SHARE` of the mass
//!   (never for the cosine powers, whose ratio is about 5), the map is
//!   `far_j + rho (near_0 - near_j)`: `far_j` the accurate method on level
//!   `j` with the run's bounds, `near_0` and `near_j` the accurate method
//!   with the near cone as its bounds on the full input and on level `j`,
//!   and `rho` the near cone's share of the bounded cone's mass (the
//!   accurate method divides by its own weight sum, so each near map is a
//!   sum over the cone over that cone's mass). The peak then comes from
//!   the full input; only the tail's light is moved. Its lattice has
//!   [`SPLIT_CHECK_PER_RADIUS`] texels across the near cone's radius (20
//!   a side at roughness 1/6, not 36), and its figure must be within
//!   `max_error / SPLIT_CHECK_MARGIN`: on a sweep of 40 GGX chains the
//!   whole output's error was 0.85 to 1.8 times the lattice's, and once
//!   6.3 times (a hard sun, 0.13 % on the lattice, 0.82 % over the
//!   output): the lattice does not promise the target for the split form,
//!   the sweep does (the README's numbers, docs/methods.md).
//! - **What it reports.** The level, its grid, the lattice and the
//!   measured error ([`ReducedLevel`]), which the manifest lists; a split
//!   map's note says so.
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

/// The share of a heavy-tailed lobe's mass that the split form leaves
/// outside its near cone (the cone of `Bounds::Tolerance` of this share):
/// the near cone holds `1 - SPLIT_TAIL_SHARE` of the lobe's mass.
pub const SPLIT_TAIL_SHARE: f64 = 0.1;

/// A lobe takes the split form when its bounded cone has at least this many
/// times the near cone's solid angle. The cosine powers' ratio is about
/// `ln(eps) / ln(SPLIT_TAIL_SHARE)`, 5 at the default 1e-5 (never split);
/// GGX's at roughness 1/6 is 72 (its cone is a hemisphere), at 1/3 4.4.
pub const SPLIT_MIN_CONE_RATIO: f64 = 16.0;

/// The split form's check lattice has this many texels across the near
/// cone's radius.
pub const SPLIT_CHECK_PER_RADIUS: f64 = 2.0;

/// The split form's lattice figure must be within `max_error` over this:
/// on the 40 GGX chains of the sweep (every probe of samples/ and
/// ../shared/data/probes/, chains at 256 and 128), the whole output's
/// error at the chosen level was 0.85 to 1.82 times the lattice's (1.82
/// and 1.81 on the two sunsets, whose sun sits on the horizon).
pub const SPLIT_CHECK_MARGIN: f64 = 2.0;

/// How the reduced method sums a lobe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Form {
    /// The whole lobe on one pyramid level.
    Plain,
    /// The near cone's peak on the full input, the rest on a pyramid level.
    Split {
        /// The near cone's tolerance (the share of the mass outside it).
        share: f64,
        /// The near cone's mass over the bounded cone's
        /// (`(1 - share_outside(near)) / (1 - share_outside(bounded))`).
        ratio: f64,
        /// The near cone's half-angle, radians.
        radius: f64,
    },
}

impl Form {
    /// The form the reduced method takes for `lobe` under `bounds`.
    pub fn of(lobe: Lobe, bounds: Bounds) -> Form {
        let bounded = match bounds {
            Bounds::Tolerance(eps) if eps < SPLIT_TAIL_SHARE => lobe.cutoff_cos(eps),
            Bounds::Tolerance(_) => return Form::Plain,
            Bounds::Off => 0.0,
        };
        let near = lobe.cutoff_cos(SPLIT_TAIL_SHARE);
        if lobe.is_delta() || 1.0 - bounded < SPLIT_MIN_CONE_RATIO * (1.0 - near) {
            return Form::Plain;
        }
        Form::Split {
            share: SPLIT_TAIL_SHARE,
            ratio: (1.0 - lobe.share_outside(near)) / (1.0 - lobe.share_outside(bounded)),
            radius: near.clamp(-1.0, 1.0).acos(),
        }
    }
}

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
    /// The form: split or plain.
    pub form: Form,
}

/// The lobe's width `sigma` (radians): `sqrt(2 (1 - c))` at the cut-off
/// cosine `c` of `e^-1/2`, `1 / sqrt(s)` for Phong's `c^s`.
pub fn lobe_width(lobe: Lobe) -> f64 {
    (2.0 * (1.0 - lobe.cutoff_cos((-0.5f64).exp()))).sqrt()
}

/// The check lattice of `lobe` under `bounds`: a cube grid about one lobe
/// width a texel (plain form), or [`SPLIT_CHECK_PER_RADIUS`] texels across
/// the near cone's radius (split form), at least 2 a side.
pub fn check_grid(lobe: Lobe, bounds: Bounds) -> Grid {
    let spacing = match Form::of(lobe, bounds) {
        Form::Plain => lobe_width(lobe),
        Form::Split { radius, .. } => radius / SPLIT_CHECK_PER_RADIUS,
    };
    let n = (FRAC_PI_2 / spacing).ceil();
    Grid::Cube {
        size: (n as usize).max(2),
    }
}

/// Whether the check lattice of `lobe` is coarser than `output`: only
/// then can the reduced method save anything.
pub fn check_is_coarser(lobe: Lobe, bounds: Bounds, output: Grid) -> bool {
    check_grid(lobe, bounds).len() < output.len()
}

/// What the reduced method made of one output.
pub(crate) enum Outcome {
    /// The map from a level, with the work done and the level.
    Reduced(EnvMap, Stats, ReducedLevel),
    /// No level qualified; why, for the output's note (nothing was
    /// filtered onto the output's grid).
    Declined(String),
}

/// The split form's map: `far + ratio (near_fine - near_coarse)`, texel by
/// texel in `f64`, negative sums clamped to 0 (the accurate map is never
/// negative, so the clamp only brings a texel nearer to it).
fn split_map(far: &EnvMap, near_fine: &EnvMap, near_coarse: &EnvMap, ratio: f64) -> EnvMap {
    let texels = far
        .texels()
        .iter()
        .zip(near_fine.texels())
        .zip(near_coarse.texels())
        .map(|((f, n), c)| {
            std::array::from_fn(|k| {
                let v = f[k] as f64 + ratio * (n[k] as f64 - c[k] as f64);
                v.max(0.0) as f32
            })
        })
        .collect();
    EnvMap::new(far.grid(), texels).expect("the three maps share one grid")
}

/// The reduced method's map of `lobe` on `grid` in `form` from `source`,
/// a pyramid level; `near_fine` the full input's near-cone map on `grid`
/// (split form only).
fn level_map(
    source: &Source,
    lobe: Lobe,
    grid: Grid,
    bounds: Bounds,
    form: Form,
    near_fine: Option<&EnvMap>,
    progress: &dyn Progress,
) -> (EnvMap, Stats) {
    let (far, stats) = accurate::filter(source, lobe, grid, bounds, progress);
    match (form, near_fine) {
        (Form::Split { share, ratio, .. }, Some(near_fine)) => {
            let (near, near_stats) =
                accurate::filter(source, lobe, grid, Bounds::Tolerance(share), &NoProgress);
            (
                split_map(&far, near_fine, &near, ratio),
                stats.plus(&near_stats),
            )
        }
        _ => (far, stats),
    }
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
    let form = Form::of(lobe, bounds);
    let check = check_grid(lobe, bounds);
    if !check_is_coarser(lobe, bounds, grid) {
        return Outcome::Declined(format!(
            "the check lattice ({} a side) is no coarser than the output",
            check.side()
        ));
    }
    if level_count < 2 {
        return Outcome::Declined("the input has no coarser level".to_string());
    }
    // The full input's near cone, on a grid (split form only).
    let near_on = |grid: Grid| match form {
        Form::Split { share, .. } => Some(accurate::filter(
            full,
            lobe,
            grid,
            Bounds::Tolerance(share),
            &NoProgress,
        )),
        Form::Plain => None,
    };
    // The reference beside the first level (and the full input's near
    // cone before it): each alone is too small a job to keep both cores
    // busy.
    let (reference, (near_check, first)) = rayon::join(
        || accurate::filter(full, lobe, check, bounds, &NoProgress).0,
        || {
            let near = near_on(check).map(|(map, _)| map);
            let first = level_map(
                levels(1),
                lobe,
                check,
                bounds,
                form,
                near.as_ref(),
                &NoProgress,
            )
            .0;
            (near, first)
        },
    );
    let allowed = match form {
        Form::Plain => max_error,
        Form::Split { .. } => max_error / SPLIT_CHECK_MARGIN,
    };
    let mut first = Some(first);
    let mut chosen = None;
    let mut first_over = None;
    for j in 1..level_count {
        let source = levels(j);
        let candidate = first.take().unwrap_or_else(|| {
            level_map(
                source,
                lobe,
                check,
                bounds,
                form,
                near_check.as_ref(),
                &NoProgress,
            )
            .0
        });
        let measured = compare_maps(&reference, &candidate).pooled.rel_rmse;
        if measured.is_nan() || measured > allowed {
            first_over = Some((j, measured));
            break;
        }
        chosen = Some(ReducedLevel {
            level: j,
            input: source.grid(),
            check,
            measured_error: measured,
            form,
        });
    }
    let Some(chosen) = chosen else {
        // Level 1 was tried, so the first level over is known.
        let (j, measured) = first_over.expect("level 1 was measured");
        return Outcome::Declined(format!(
            "level {j} measured {} > {} on the {} check lattice",
            percent(measured),
            percent(allowed),
            check.side()
        ));
    };
    let (near_out, near_stats) = match near_on(grid) {
        Some((map, stats)) => (Some(map), stats),
        None => (None, Stats::default()),
    };
    let (map, stats) = level_map(
        levels(chosen.level),
        lobe,
        grid,
        bounds,
        form,
        near_out.as_ref(),
        progress,
    );
    Outcome::Reduced(map, stats.plus(&near_stats), chosen)
}

impl ReducedLevel {
    /// One line for the output's note.
    pub fn note(&self, max_error: f64) -> String {
        let (split, allowed) = match self.form {
            Form::Plain => (String::new(), max_error),
            Form::Split { share, radius, .. } => (
                format!(
                    ", the peak ({} of the mass, {:.3} rad) from the full input",
                    percent(1.0 - share),
                    radius
                ),
                max_error / SPLIT_CHECK_MARGIN,
            ),
        };
        format!(
            "reduced: level {} ({} a side){split}, measured {} <= {} on the {} check lattice",
            self.level,
            self.input.side(),
            percent(self.measured_error),
            percent(allowed),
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
        let n = |s: f64| check_grid(Lobe::Phong { shininess: s }, Bounds::Tolerance(1e-5)).side();
        assert_eq!((n(513.0), n(100.0), n(22.5)), (36, 16, 8));
        // Irradiance (c): sigma = sqrt(2 (1 - e^-1/2)) = 0.887, n = 2.
        assert_eq!(
            check_grid(Lobe::Irradiance, Bounds::Tolerance(1e-5)).side(),
            2
        );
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

    /// GGX's mass below `c0` over its whole mass, by Simpson's rule on
    /// `w(c) = c / (1 + h (1 - c))^2` (docs/GGX.md), not the closed form.
    fn ggx_share_below(roughness: f64, c0: f64) -> f64 {
        let a2 = roughness.powi(4);
        let h = (1.0 - a2) / (2.0 * a2);
        let w = |c: f64| c / (1.0 + h * (1.0 - c)).powi(2);
        let mass = |b: f64| {
            let n = 200_000;
            let dx = b / n as f64;
            (0..=n)
                .map(|i| {
                    let f = w(i as f64 * dx);
                    f * if i == 0 || i == n {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    }
                })
                .sum::<f64>()
                * dx
                / 3.0
        };
        mass(c0.max(0.0)) / mass(1.0)
    }

    #[test]
    fn heavy_tails_split_and_the_cosine_powers_do_not() {
        let bounds = Bounds::Tolerance(1e-5);
        // c^s: the cones' areas are 1 - eps^(1/s), 5.05 times the near
        // cone's 1 - 0.1^(1/s) at s = 100 (< 16).
        let cone = |eps: f64, s: f64| 1.0 - eps.powf(1.0 / s);
        assert!(cone(1e-5, 100.0) / cone(0.1, 100.0) < SPLIT_MIN_CONE_RATIO);
        for s in [2.0, 100.0, 2048.0] {
            assert_eq!(Form::of(Lobe::Phong { shininess: s }, bounds), Form::Plain);
        }
        assert_eq!(Form::of(Lobe::Irradiance, bounds), Form::Plain);
        // GGX at roughness 1/6: h = 647.5; 10 % of the mass lies beyond
        // 1 - c = (1 / 0.1 - 1) / h = 0.0139 roughly, a cone 1/72 of the
        // hemisphere its 1e-5 cone is.
        let lobe = Lobe::Ggx {
            roughness: 1.0 / 6.0,
        };
        let Form::Split {
            share,
            ratio,
            radius,
        } = Form::of(lobe, bounds)
        else {
            panic!("roughness 1/6 splits");
        };
        assert_eq!(share, SPLIT_TAIL_SHARE);
        let near = radius.cos();
        assert!(
            (ggx_share_below(1.0 / 6.0, near) - 0.1).abs() < 1e-3,
            "{near}"
        );
        // (The estimate drops w's factor c and F's log term: 0.0129 is
        // the cone the Simpson twin above confirms, 7 % under it.)
        assert!(((1.0 - near) / 0.0139 - 1.0).abs() < 0.1, "{near}");
        let bounded = lobe.cutoff_cos(1e-5);
        let twin =
            (1.0 - ggx_share_below(1.0 / 6.0, near)) / (1.0 - ggx_share_below(1.0 / 6.0, bounded));
        assert!((ratio / twin - 1.0).abs() < 1e-4, "{ratio} {twin}");
        // Roughness 1/3 (h = 40): 1 - c = 9 / 40 against 1, no split.
        assert_eq!(
            Form::of(
                Lobe::Ggx {
                    roughness: 1.0 / 3.0
                },
                bounds
            ),
            Form::Plain
        );
        // The split's lattice: two texels across the near cone's radius.
        let n = (FRAC_PI_2 / (radius / 2.0)).ceil() as usize;
        assert_eq!(check_grid(lobe, bounds).side(), n);
    }

    #[test]
    fn a_heavy_tail_is_split_within_the_target_over_the_whole_output() {
        let input = sunny();
        let lobe = Lobe::Ggx {
            roughness: 1.0 / 6.0,
        };
        let grid = Grid::Cube { size: 32 };
        let bounds = Options::default().bounds;
        let full = Source::new(&input);
        let (reference, _) = accurate::filter(&full, lobe, grid, bounds, &NoProgress);
        let options = Options {
            method: Method::Reduced,
            max_error: 0.01,
            ..Options::default()
        };
        let got = Prepared::new(&input, &options).filter(lobe, grid, &NoProgress);
        let level = got.reduced.expect("the split form qualifies");
        let Form::Split { share, ratio, .. } = level.form else {
            panic!("not split: {level:?}");
        };
        let e = whole_error(&got.map, &reference);
        eprintln!(
            "level {}: lattice {} whole {e}",
            level.level, level.measured_error
        );
        assert!(e <= 0.01, "{e}");
        // The map is the far sum plus the near cone's correction, written
        // out from the formula.
        let pyramid = Pyramid::new(&input);
        let coarse = Source::owned(pyramid.level(level.level));
        let near = Bounds::Tolerance(share);
        let (far, _) = accurate::filter(&coarse, lobe, grid, bounds, &NoProgress);
        let (fine, _) = accurate::filter(&full, lobe, grid, near, &NoProgress);
        let (nearj, _) = accurate::filter(&coarse, lobe, grid, near, &NoProgress);
        for t in 0..grid.len() {
            for c in 0..3 {
                let want = (far.texels()[t][c] as f64
                    + ratio * (fine.texels()[t][c] as f64 - nearj.texels()[t][c] as f64))
                    .max(0.0) as f32;
                assert_eq!(got.map.texels()[t][c], want, "texel {t}");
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
