//! Unit tests of the pyramid: its grids, the odd-side covers and their
//! weights, lookups against plain lookups on every level, across every
//! cube edge and corner, and levels of sides in octaves.

use super::downsample::{face_area, Cover};
use super::*;
use std::f64::consts::PI;

#[test]
fn level_grids_are_the_built_pyramids_grids() {
    // Even, odd (125 -> 64, 5 -> 2) and equirect sides.
    for grid in [
        Grid::Cube { size: 16 },
        Grid::Cube { size: 5 },
        Grid::equirect(125),
        Grid::equirect(8),
    ] {
        let pyramid = Pyramid::new(&EnvMap::constant(grid, [1.0; 3]));
        let built: Vec<Grid> = (0..pyramid.level_count())
            .map(|k| pyramid.grid(k))
            .collect();
        assert_eq!(Pyramid::level_grids(grid), built, "{grid:?}");
    }
}
use crate::sphere::{cube_texel_solid_angle, equirect_row_solid_angle};

#[test]
fn sides_halve_then_jump_to_a_power_of_two() {
    let sides =
        |n: usize| -> Vec<usize> { std::iter::successors(Some(n), |&n| next_side(n)).collect() };
    assert_eq!(sides(8), [8, 4, 2, 1]);
    assert_eq!(sides(1), [1]);
    assert_eq!(sides(48), [48, 24, 12, 6, 3, 2, 1]);
    assert_eq!(sides(1000), [1000, 500, 250, 125, 64, 32, 16, 8, 4, 2, 1]);
    // log2(5 / 2) = 1.32 -> 2; log2(7 / 2) = 1.81 -> 4; 65 / 2 -> 32.
    assert_eq!(sides(5), [5, 2, 1]);
    assert_eq!(sides(7), [7, 4, 2, 1]);
    assert_eq!(sides(65)[1], 32);
}

#[test]
fn covers_split_cells_at_both_grids_edges() {
    // Halving: every coarse cell is two whole fine cells.
    let c = Cover::new(8, 4);
    assert_eq!(c.edges.len(), 9);
    assert_eq!(c.coarse_segments, [0..2, 2..4, 4..6, 6..8]);
    assert_eq!(c.fine_cell, [0, 1, 2, 3, 4, 5, 6, 7]);
    // 3 -> 2: edges 0, 1/3, 1/2, 2/3, 1; the middle fine cell is split.
    let c = Cover::new(3, 2);
    let e: Vec<f64> = c.edges.iter().map(|e| e.value()).collect();
    assert_eq!(e, [0.0, 1.0 / 3.0, 0.5, 2.0 / 3.0, 1.0]);
    assert_eq!(c.fine_cell, [0, 1, 1, 2]);
    assert_eq!(c.coarse_segments, [0..2, 2..4]);
}

#[test]
fn halving_weights_are_the_finer_texels_solid_angles() {
    // The 2 x 2 path: segment weights equal the finer texels' exact
    // solid angles as `sphere` computes them (to rounding: the same
    // formulas on the same edges).
    let (n, side) = (8, 4);
    let cover = Cover::new(n, side);
    let x: Vec<f64> = cover.edges.iter().map(|e| 2.0 * e.value() - 1.0).collect();
    let area = face_area;
    for j in 0..n {
        for i in 0..n {
            let w = area(x[i + 1], x[j + 1]) - area(x[i], x[j + 1]) - area(x[i + 1], x[j])
                + area(x[i], x[j]);
            assert!((w - cube_texel_solid_angle(i, j, n)).abs() < 1e-15);
        }
    }
    let rows = Cover::new(n, side);
    for (g, e) in rows.edges.windows(2).enumerate() {
        let band = (PI * e[0].value()).cos() - (PI * e[1].value()).cos();
        let w = 2.0 * PI / (2 * n) as f64 * band;
        assert!((w - equirect_row_solid_angle(g, 2 * n, n)).abs() < 1e-15);
    }
}

/// Texel-to-texel noise in `[0, 4)` per channel, so that a wrong
/// border texel (or a seam) shows as an error of order 1.
fn noise(d: DVec3) -> Rgb {
    let h = |k: f64| {
        let x = (d.x * 12.9898 + d.y * 78.233 + d.z * 37.719 + k).sin() * 43758.5453;
        (4.0 * (x - x.floor())) as f32
    };
    [h(0.0), h(1.0), h(2.0)]
}

#[test]
fn lookups_match_plain_lookups_in_the_levels() {
    // `sample_row` and `sample` (bordered levels) against the twin
    // without borders: `EnvMap::sample` in copies of the two levels,
    // blended. On every layout pair, whole and fractional levels, odd
    // sides, and on noise, so that every border texel and corner is
    // read and a wrong one is off by ~1. The paths differ only in the
    // texel coordinates (~1e-16, or 9e-10 rad from the polynomial
    // atan2, a 1e-8 texel here), times steps of < 4 between texels:
    // far below the f32 rounding of the blends, ~3 ulp(4) = 1.4e-6.
    for input in [
        Grid::equirect(24),
        Grid::Cube { size: 12 },
        Grid::equirect(7),
        Grid::Cube { size: 1 },
    ] {
        let pyramid = Pyramid::new(&EnvMap::from_fn(input, noise));
        let maps: Vec<EnvMap> = (0..pyramid.level_count())
            .map(|k| pyramid.level(k))
            .collect();
        let last = (maps.len() - 1) as f64;
        let twin = |level: f64, d: DVec3| -> Rgb {
            let level = level.clamp(0.0, last);
            let k = level.floor() as usize;
            let fine = maps[k].sample(d);
            if level == k as f64 {
                return fine;
            }
            let coarse = maps[k + 1].sample(d);
            let f = (level - k as f64) as f32;
            std::array::from_fn(|c| fine[c] + (coarse[c] - fine[c]) * f)
        };
        for grid in [Grid::equirect(9), Grid::Cube { size: 5 }] {
            for level in [0.0, 0.3, 1.0, 1.75, last - 0.5, last] {
                for row in 0..grid.rows() {
                    let mut out = vec![[0.0; 3]; grid.row_len()];
                    pyramid.sample_row(level, grid, row, &mut out);
                    for (x, got) in out.iter().enumerate() {
                        let d = grid.texel_dir(row * grid.row_len() + x);
                        let want = twin(level, d);
                        let plain = pyramid.sample(level, d);
                        for c in 0..3 {
                            assert!(
                                (got[c] - want[c]).abs() < 2e-6
                                    && (plain[c] - want[c]).abs() < 2e-6,
                                "{input:?} -> {grid:?} level {level} row {row} x {x}: \
                                 {got:?} and {plain:?} vs {want:?}"
                            );
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn lookups_read_across_every_cube_edge_and_corner() {
    // Directions near every corner and along every edge of a cube
    // level of side 3, where the border does all the work: the
    // bordered lookup equals the plain one.
    let pyramid = Pyramid::new(&EnvMap::from_fn(Grid::Cube { size: 3 }, noise));
    let level = pyramid.level(0);
    for face in Face::ALL {
        for k in 0..=40 {
            let a = -1.0 + 2.0 * k as f64 / 40.0;
            for (s, t) in [(a, 1.0), (a, -1.0), (1.0, a), (-1.0, a), (a, a), (a, -a)] {
                let d = face.point_dir(0.999 * s, 0.999 * t);
                let (got, want) = (pyramid.sample(0.0, d), level.sample(d));
                for c in 0..3 {
                    assert!(
                        (got[c] - want[c]).abs() < 2e-6,
                        "{face:?} ({s}, {t}): {got:?} vs {want:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn levels_of_sides_interpolate_in_octaves() {
    // Sides 12, 6, 3, 2, 1: whole levels at the sides themselves, and
    // log2(finer / side) / log2(finer / coarser) past the finer one.
    let pyramid = Pyramid::new(&EnvMap::constant(Grid::Cube { size: 12 }, [1.0; 3]));
    let sides: Vec<usize> = (0..pyramid.level_count())
        .map(|k| pyramid.grid(k).side())
        .collect();
    assert_eq!(sides, [12, 6, 3, 2, 1]);
    assert_eq!(pyramid.level_of_side(100.0), 0.0);
    assert_eq!(pyramid.level_of_side(12.0), 0.0);
    assert_eq!(pyramid.level_of_side(3.0), 2.0);
    assert_eq!(pyramid.level_of_side(0.5), 4.0);
    let l = pyramid.level_of_side(9.0);
    assert!((l - (12.0f64 / 9.0).log2()).abs() < 1e-12, "{l}");
    // Between 3 and 2: (3 / 2.5) is 0.45 of the way in octaves.
    let l = pyramid.level_of_side(2.5);
    let want = 2.0 + (3.0f64 / 2.5).log2() / (1.5f64).log2();
    assert!((l - want).abs() < 1e-12, "{l} vs {want}");
}
