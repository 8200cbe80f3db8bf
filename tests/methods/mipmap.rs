//! The mipmap method (THEORY section 5) against numbers derived on paper:
//! its level formula at the corner cases, a pyramid that keeps constants
//! and the mean radiance and shows no seams, the white furnace, and its
//! error against the accurate method on a real probe, printed rather than
//! hidden.

use crate::common::{hdr_map, rel_rmse, sphere_texels};
use glam::DVec3;
use lightprobe::envmap::{resample, EnvMap, Grid, Pyramid, Rgb};
use lightprobe::io::{read_map, ReadOptions};
use lightprobe::prefilter::{
    mipmap_level, prefilter, prefilter_lobes_with_pyramid, prefilter_with_pyramid, Lobe, Method,
    NoProgress, Options, Progress,
};
use lightprobe::sphere::{Face, FaceCoord};
use std::f64::consts::PI;
use std::sync::atomic::{AtomicU64, Ordering};

pub(crate) fn mipmap_options() -> Options {
    Options {
        method: Method::Mipmap,
        ..Options::default()
    }
}

pub(crate) fn mipmap(input: &EnvMap, lobe: Lobe, grid: Grid) -> EnvMap {
    prefilter(input, lobe, grid, &mipmap_options(), &NoProgress).map
}

pub(crate) fn phong(s: f64) -> Lobe {
    Lobe::Phong { shininess: s }
}

fn sides(pyramid: &Pyramid) -> Vec<usize> {
    (0..pyramid.level_count())
        .map(|k| pyramid.grid(k).side())
        .collect()
}

#[test]
fn the_method_is_named_mipmap() {
    assert_eq!(Method::Mipmap.name(), "mipmap");
}

#[test]
fn levels_follow_the_formula_at_its_corner_cases() {
    // l = l_max - log2(min(max(s / 2, 4), N)), N = 256, l_max = log2 256 = 8,
    // by hand:
    //   s < 8 and irradiance: n = 4, l = 8 - 2 = 6 (the 4-texel level);
    //   s = 8: s / 2 = 4, l = 6;  s = 10: n = 5, l = 8 - 2.3219281 = 5.6780719;
    //   s = 24: n = 12, l = 8 - 3.5849625 = 4.4150375;
    //   s = 300: n = 150, l = 8 - 7.2288187 = 0.7711813;
    //   s = 2N = 512: n = 256, l = 0;  s > 2N: n = N, l = 0.
    let cases = [
        (Lobe::Irradiance, 6.0),
        (phong(1.0), 6.0),
        (phong(4.0), 6.0),
        (phong(7.99), 6.0),
        (phong(8.0), 6.0),
        (phong(10.0), 5.678_071_905_112_638),
        (phong(24.0), 4.415_037_499_278_844),
        (phong(300.0), 0.771_181_309_504_119_6),
        (phong(512.0), 0.0),
        (phong(513.0), 0.0),
        (phong(1e6), 0.0),
    ];
    for (grid, four, one) in [
        (
            Grid::Cube { size: 256 },
            Grid::Cube { size: 4 },
            Grid::Cube { size: 1 },
        ),
        (Grid::equirect(256), Grid::equirect(4), Grid::equirect(1)),
    ] {
        let pyramid = Pyramid::new(&EnvMap::constant(grid, [1.0; 3]));
        // l_max = 8 is the one-texel level (1 x 1 faces, 2 x 1 equirect);
        // level 6 is the 4-texel one (4 x 4 faces, 8 x 4 equirect).
        assert_eq!(pyramid.level_count(), 9, "{grid:?}");
        assert_eq!(pyramid.grid(8), one);
        assert_eq!(pyramid.grid(6), four);
        for (lobe, want) in cases {
            let got = mipmap_level(&pyramid, lobe);
            assert!(
                (got - want).abs() < 1e-12,
                "{grid:?} {lobe:?}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn odd_sides_step_to_a_power_of_two_and_levels_interpolate_in_octaves() {
    // N = 48 halves to 24, 12, 6, 3; 3 is odd, so the next side is the power
    // of two nearest 3 / 2 in octaves, 2, then 1. The level of side n
    // between sides a > n > b is k_a + log2(a / n) / log2(a / b):
    //   s = 10: n = 5, between 6 (level 3) and 3: 3 + log2(6 / 5) = 3.2630344;
    //   irradiance: n = 4: 3 + log2(6 / 4) = 3.5849625;
    //   s = 24: n = 12, level 2;  s = 96 = 2N: level 0.
    for grid in [Grid::Cube { size: 48 }, Grid::equirect(48)] {
        let pyramid = Pyramid::new(&EnvMap::constant(grid, [1.0; 3]));
        assert_eq!(sides(&pyramid), [48, 24, 12, 6, 3, 2, 1], "{grid:?}");
        for (lobe, want) in [
            (phong(10.0), 3.263_034_405_833_794),
            (Lobe::Irradiance, 3.584_962_500_721_156),
            (phong(24.0), 2.0),
            (phong(96.0), 0.0),
        ] {
            let got = mipmap_level(&pyramid, lobe);
            assert!(
                (got - want).abs() < 1e-12,
                "{grid:?} {lobe:?}: {got} vs {want}"
            );
        }
    }
    // A map smaller than the 4-texel level reads level 0 for everything.
    let tiny = Pyramid::new(&EnvMap::constant(Grid::Cube { size: 2 }, [1.0; 3]));
    assert_eq!(mipmap_level(&tiny, Lobe::Irradiance), 0.0);
}

/// Pyramid inputs of both layouts, powers of two and odd sides (48 -> ...
/// 3 -> 2; 20 -> 10 -> 5 -> 2; 7 -> 4).
fn pyramid_grids() -> [Grid; 6] {
    [
        Grid::equirect(64),
        Grid::Cube { size: 32 },
        Grid::equirect(48),
        Grid::Cube { size: 20 },
        Grid::equirect(7),
        Grid::Cube { size: 7 },
    ]
}

#[test]
fn a_constant_stays_exactly_constant_on_every_level() {
    // A level texel is sum(c w) / sum(w) in f64, c (1 + d) with |d| a few
    // 1e-16, which rounds back to the f32 c exactly.
    let value = [0.3f32, 1.0, 7.5];
    for grid in pyramid_grids() {
        let pyramid = Pyramid::new(&EnvMap::constant(grid, value));
        for k in 0..pyramid.level_count() {
            let level = pyramid.level(k);
            assert!(
                level.texels().iter().all(|&t| t == value),
                "{grid:?} level {k}"
            );
        }
    }
}

/// `sum_t L_t dw_t / (4 pi)` per channel, in f64.
fn mean_radiance(map: &EnvMap) -> [f64; 3] {
    let grid = map.grid();
    let mut sum = [0.0f64; 3];
    for (t, texel) in map.texels().iter().enumerate() {
        let dw = grid.texel_solid_angle(t);
        for c in 0..3 {
            sum[c] += texel[c] as f64 * dw;
        }
    }
    sum.map(|s| s / (4.0 * PI))
}

#[test]
fn every_level_keeps_the_mean_radiance() {
    // Why: a coarse texel C averages the finer texels F it covers, each
    // weighted by the solid angle w(F n C) they share (all of F when the
    // side halves), and the w(F n C) of one C add up to w(C). So
    //   sum_C L_C w(C) = sum_C sum_F L_F w(F n C) = sum_F L_F sum_C w(F n C)
    //                  = sum_F L_F w(F),
    // because the coarse texels partition the sphere, and so every fine
    // texel. What is left is rounding: each level's texels are rounded to
    // f32 (2^-24 relative), so level k may be k 2^-24 off (plus f64 sums,
    // ~1e-15). Measured worst below: see the message.
    let mut worst = 0.0f64;
    for (seed, grid) in pyramid_grids().into_iter().enumerate() {
        let input = hdr_map(grid, 100 + seed as u64, 6, 1e3);
        let pyramid = Pyramid::new(&input);
        let want = mean_radiance(&input);
        for k in 0..pyramid.level_count() {
            let got = mean_radiance(&pyramid.level(k));
            let tolerance = k as f64 * f32::EPSILON as f64 / 2.0 + 1e-12;
            for c in 0..3 {
                let rel = (got[c] - want[c]).abs() / want[c];
                worst = worst.max(rel);
                assert!(
                    rel <= tolerance,
                    "{grid:?} level {k} channel {c}: {} vs {} ({rel:e})",
                    got[c],
                    want[c]
                );
            }
        }
    }
    eprintln!("mean radiance: worst relative change over all levels {worst:.1e}");

    // The test can fail: a plain (unweighted) 2 x 2 average of an equirect
    // map moves the mean by far more, since its rows are not equal-area.
    let input = hdr_map(Grid::equirect(64), 7, 6, 1e3);
    let (w, h) = (128, 64);
    let t = input.texels();
    let mut plain_texels = vec![[0.0f32; 3]; (w / 2) * (h / 2)];
    for j in 0..h / 2 {
        for i in 0..w / 2 {
            let quad = [
                t[2 * j * w + 2 * i],
                t[2 * j * w + 2 * i + 1],
                t[(2 * j + 1) * w + 2 * i],
                t[(2 * j + 1) * w + 2 * i + 1],
            ];
            plain_texels[j * (w / 2) + i] =
                std::array::from_fn(|c| quad.iter().map(|q| q[c]).sum::<f32>() / 4.0);
        }
    }
    let plain = EnvMap::new(Grid::equirect(32), plain_texels).unwrap();
    let (a, b) = (mean_radiance(&plain), mean_radiance(&input));
    let moved = (0..3)
        .map(|c| ((a[c] - b[c]) / b[c]).abs())
        .fold(0.0, f64::max);
    eprintln!("mean radiance: an unweighted 2 x 2 average moves it by {moved:.1e}");
    assert!(moved > 1e-4, "{a:?} {b:?}");
}

/// A smooth field with different gradients in every channel and a
/// quadratic term.
fn smooth_field(d: DVec3) -> Rgb {
    [
        (1.0 + d.x) as f32,
        (2.0 + 0.5 * d.y + d.z) as f32,
        (3.0 + d.z * d.x - 0.7 * d.y) as f32,
    ]
}

/// How far either side of an edge the two lookups are taken, along the
/// two faces' normals: the field changes by nothing measurable in f32.
const SEAM_STEP: f64 = 1e-9;

/// Two lookups `SEAM_STEP` apart may differ by the f32 rounding of the
/// bilinear and level blends of values up to 4 (a few roundings of
/// ulp(4) / 2 = 2.4e-7 on either side). A seam is of the order of what the
/// field changes over a texel of the level: 0.05 to 1 here.
const SEAM_TOLERANCE: f32 = 3e-6;

#[test]
fn cube_levels_are_continuous_across_face_edges_and_corners() {
    // Every level is an EnvMap, whose lookups read across face edges and
    // corners. For each face A, each of its edges and points p along it
    // (corners included), look p up from just inside A and just inside
    // every other face whose plane holds p, at whole and fractional levels
    // of a 32-face pyramid (faces 32 down to 1).
    let pyramid = Pyramid::new(&EnvMap::from_fn(Grid::Cube { size: 32 }, smooth_field));
    let (mut worst, mut at) = (0.0f32, String::new());
    for level in [0.0, 1.0, 2.5, 3.0, 4.0, 4.25, 5.0] {
        for face in Face::ALL {
            for k in 0..=64 {
                let along = -1.0 + 2.0 * k as f64 / 64.0;
                for (s, t) in [(1.0, along), (-1.0, along), (along, 1.0), (along, -1.0)] {
                    let p = face.point_dir(s, t);
                    let in_a = p + SEAM_STEP * face.axes().2;
                    assert_eq!(FaceCoord::from_dir(in_a).face, face);
                    let here = pyramid.sample(level, in_a);
                    for other in Face::ALL {
                        let n = other.axes().2;
                        if other == face || (p.dot(n) - 1.0).abs() > 1e-12 {
                            continue;
                        }
                        let in_b = p + SEAM_STEP * n;
                        assert_eq!(FaceCoord::from_dir(in_b).face, other);
                        let there = pyramid.sample(level, in_b);
                        let jump = (0..3)
                            .map(|c| (here[c] - there[c]).abs())
                            .fold(0.0, f32::max);
                        if jump > worst {
                            worst = jump;
                            at = format!("level {level} {face:?} ({s}, {t}) vs {other:?}");
                        }
                    }
                }
            }
        }
    }
    eprintln!("cube pyramid seams: largest jump {worst:.1e} ({at})");
    assert!(worst <= SEAM_TOLERANCE, "seam of {worst} at {at}");
}

#[test]
fn white_furnace_constant_in_constant_out() {
    // Every level of a constant is that constant (above), and a bilinear or
    // level blend of equal values is that value, except next to a cube
    // corner, where the missing texel is the mean of three (c / 3 summed
    // three times, an ulp or so off). So within 2 ulp.
    let value = [0.25f32, 1.0, 4.0];
    for input in [
        Grid::equirect(64),
        Grid::Cube { size: 32 },
        Grid::equirect(48),
    ] {
        let map = EnvMap::constant(input, value);
        for grid in [Grid::equirect(16), Grid::Cube { size: 8 }] {
            for lobe in [
                Lobe::Irradiance,
                phong(1.0),
                phong(8.0),
                phong(24.0),
                phong(80.0),
                phong(1000.0),
            ] {
                let out = mipmap(&map, lobe, grid);
                for texel in out.texels() {
                    for c in 0..3 {
                        let rel = (texel[c] - value[c]).abs() / value[c];
                        assert!(rel <= 2.0 * f32::EPSILON, "{input:?} -> {grid:?} {lobe:?}");
                    }
                }
            }
        }
    }
}

#[test]
fn prefilter_builds_the_pyramid_that_can_be_shared() {
    // `prefilter` with Method::Mipmap is `prefilter_with_pyramid` on a
    // pyramid of its own: the same bits either way.
    let input = hdr_map(Grid::equirect(32), 5, 3, 1e3);
    let pyramid = Pyramid::new(&input);
    for (lobe, grid) in [
        (Lobe::Irradiance, Grid::Cube { size: 8 }),
        (phong(10.0), Grid::equirect(16)),
        (phong(80.0), Grid::Cube { size: 16 }),
    ] {
        let shared = prefilter_with_pyramid(&pyramid, lobe, grid, &NoProgress);
        let own = prefilter(&input, lobe, grid, &mipmap_options(), &NoProgress);
        assert_eq!(shared.map, own.map, "{lobe:?} {grid:?}");
        // It evaluates no lobe.
        assert_eq!(own.stats, Default::default());
    }
}

#[test]
fn each_output_texel_is_one_lookup_at_the_formula_level() {
    // THEORY section 5 as a definition: output texel t is
    // `pyramid.sample(l(s), w_t)`, one trilinear lookup in the direction
    // of its centre at the level of the formula (checked on paper above).
    // The method computes it row by row, with its own texel centres and a
    // polynomial atan2 (9e-10 rad); here w_t comes from the test's own
    // geometry (CONVENTIONS, `common::sphere_texels`) and the lookup is
    // the general one, so the two sides share only the pyramid and its
    // bilinear rule. They agree to rounding: a direction moved by 1e-9 rad
    // moves a lookup on a 64 x 32 level by ~1e-8 texel, times gradients of
    // at most the sun's 1e3 (measured: worst 2.2e-7 relative to the
    // texel's largest channel; allowed 1e-5). A level off by a whole octave
    // or a lookup a texel off moves values by 10 % and more.
    for input in [
        hdr_map(Grid::equirect(32), 5, 3, 1e3),
        hdr_map(Grid::Cube { size: 16 }, 6, 3, 1e3),
    ] {
        let pyramid = Pyramid::new(&input);
        for lobe in [Lobe::Irradiance, phong(10.0), phong(24.0), phong(80.0)] {
            let level = mipmap_level(&pyramid, lobe);
            for grid in [Grid::Cube { size: 8 }, Grid::equirect(16)] {
                let got = mipmap(&input, lobe, grid);
                let mut worst = 0.0f32;
                for (t, &(d, _)) in sphere_texels(grid).iter().enumerate() {
                    let want = pyramid.sample(level, d);
                    let scale = want.iter().fold(0.0f32, |m, &v| m.max(v.abs()));
                    for (g, w) in got.texels()[t].iter().zip(want) {
                        worst = worst.max((g - w).abs() / scale);
                    }
                }
                eprintln!(
                    "{:?} -> {grid:?}, {lobe:?}: one lookup, worst {worst:.1e}",
                    input.grid()
                );
                assert!(
                    worst <= 1e-5,
                    "{:?} -> {grid:?}, {lobe:?}: {worst:e}",
                    input.grid()
                );
            }
        }
    }
}

/// Counts the rows a run reports.
#[derive(Default)]
struct RowCount(AtomicU64);

impl Progress for RowCount {
    fn advance(&self, rows: u64) {
        self.0.fetch_add(rows, Ordering::Relaxed);
    }
}

#[test]
fn several_lobes_in_one_pass_give_the_same_bits() {
    // Locating a texel centre once for all lobes changes nothing in what
    // each lookup computes; progress counts the grid's rows once.
    let lobes = [Lobe::Irradiance, phong(10.0), phong(24.0), phong(320.0)];
    for input in [
        hdr_map(Grid::equirect(32), 41, 3, 1e3),
        hdr_map(Grid::Cube { size: 16 }, 42, 3, 1e3),
    ] {
        let pyramid = Pyramid::new(&input);
        for grid in [Grid::equirect(16), Grid::Cube { size: 8 }] {
            let rows = RowCount::default();
            let all = prefilter_lobes_with_pyramid(&pyramid, &lobes, grid, &rows);
            assert_eq!(rows.0.load(Ordering::Relaxed), grid.rows() as u64);
            assert_eq!(all.len(), lobes.len());
            for (one, &lobe) in all.iter().zip(&lobes) {
                let alone = prefilter_with_pyramid(&pyramid, lobe, grid, &NoProgress);
                assert_eq!(
                    one.map,
                    alone.map,
                    "{:?} -> {grid:?} {lobe:?}",
                    input.grid()
                );
            }
        }
    }
}

/// The columns of the error tables: input and output grids.
const ERROR_CASES: [(&str, Grid, Grid); 4] = [
    (
        "equirect 256x128 -> equirect 128x64",
        Grid::Equirect {
            width: 256,
            height: 128,
        },
        Grid::Equirect {
            width: 128,
            height: 64,
        },
    ),
    (
        "equirect 256x128 -> cube 32",
        Grid::Equirect {
            width: 256,
            height: 128,
        },
        Grid::Cube { size: 32 },
    ),
    (
        "cube 64 -> cube 32",
        Grid::Cube { size: 64 },
        Grid::Cube { size: 32 },
    ),
    (
        "cube 64 -> equirect 128x64",
        Grid::Cube { size: 64 },
        Grid::Equirect {
            width: 128,
            height: 64,
        },
    ),
];

/// The lobes of the error tables.
const ERROR_LOBES: [Lobe; 4] = [
    Lobe::Irradiance,
    Lobe::Phong { shininess: 10.0 },
    Lobe::Phong { shininess: 80.0 },
    Lobe::Phong { shininess: 320.0 },
];

/// One cell of an error table.
#[derive(Clone, Copy, Default)]
struct Error {
    /// Relative RMSE of the mipmap method against the accurate one.
    mipmap: f64,
    /// Relative RMSE of the accurate map turned a quarter turn about +Y
    /// against itself: the error of an answer that is plainly wrong.
    turned: f64,
}

/// The errors of the mipmap method against the accurate one (default
/// bounds) for every lobe (rows) and case (columns) of the error tables,
/// on `probe` resampled to each case's input grid; printed as a Markdown
/// table under `title`.
fn error_table(probe: &EnvMap, title: &str) -> Vec<Vec<Error>> {
    let mut table = vec![vec![Error::default(); ERROR_CASES.len()]; ERROR_LOBES.len()];
    for (c, &(_, input_grid, grid)) in ERROR_CASES.iter().enumerate() {
        let input = resample(probe, input_grid);
        let pyramid = Pyramid::new(&input);
        for (l, &lobe) in ERROR_LOBES.iter().enumerate() {
            let reference = prefilter(&input, lobe, grid, &Options::default(), &NoProgress).map;
            let fast = prefilter_with_pyramid(&pyramid, lobe, grid, &NoProgress).map;
            let turned = EnvMap::from_fn(grid, |d| reference.sample(DVec3::new(d.z, d.y, -d.x)));
            table[l][c] = Error {
                mipmap: rel_rmse(&fast, &reference),
                turned: rel_rmse(&turned, &reference),
            };
        }
    }
    let mut text =
        format!("\n{title}: mipmap vs accurate, relative RMSE (solid-angle weighted)\n\n| lobe |");
    for (name, _, _) in &ERROR_CASES {
        text += &format!(" {name} |");
    }
    text += "\n|---|";
    text += &"---:|".repeat(ERROR_CASES.len());
    for (l, lobe) in ERROR_LOBES.iter().enumerate() {
        let name = match lobe {
            Lobe::Irradiance => "irradiance".to_string(),
            Lobe::Phong { shininess } => format!("s = {shininess}"),
            Lobe::Ggx { roughness } => format!("ggx r = {roughness}"),
        };
        text += &format!("\n| {name} |");
        for err in &table[l] {
            text += &format!(
                " {:.1} % ({:.0} %) |",
                err.mipmap * 100.0,
                err.turned * 100.0
            );
        }
    }
    eprintln!("{text}\n");
    table
}

#[test]
fn error_against_the_accurate_method_on_a_real_probe() {
    // The mipmap method is an approximation (THEORY section 5): a box of
    // the chosen level's texels stands in for the lobe. Its error against
    // the accurate method on the bundled sunset (resampled to 256 x 128 and
    // to 64 x 64 faces) is printed, in brackets the error of the accurate
    // map turned a quarter turn, a plainly wrong answer. Measured:
    //
    //   full probe   irradiance 41-69 %, s = 10 13-32 %, s = 80 67-189 %,
    //                s = 320 82-207 % (turned: 50, 78, 94, 104 %);
    //   clipped at 10  36-56 %, 8-20 %, 11-17 %, 9-10 % (46, 71, 82, 85 %).
    //
    // The error does not improve from s = 10 to s = 320 on the full probe:
    // the level's texels are pi / s wide (cube faces of side s / 2), while
    // a Phong lobe is about 1 / sqrt(s) wide, so the box is the lobe's
    // width near s = 10 and ever narrower above it; from s = 80 on it
    // point-samples the sun (peak 6512) instead of spreading it. Clipping
    // the sun shows the rest of the map is filtered reasonably. Cube
    // pyramids fare worse than equirect ones: at the same side, their
    // texels are half as wide. Irradiance from the 4-texel level is too
    // sharp for a cosine lobe (worse than the turned map on cube inputs).
    //
    // Asserted: every cell within 10 % of its measured value (the tables
    // below, MEASURED_FULL and MEASURED_CLIPPED: a change to the method or
    // the pyramid shows, in either direction, and the tables are then
    // measured again), and on the clipped probe that every reflection map
    // is well closer than the turned map.
    let path = crate::common::in_repo("samples/venice_sunset_1k.hdr");
    let probe = read_map(&path, &ReadOptions::default()).expect("the bundled probe reads");
    let full = error_table(&probe, "venice_sunset_1k");
    let mut clipped = probe.clone();
    for texel in clipped.texels_mut() {
        for v in texel.iter_mut() {
            *v = v.min(CLIP);
        }
    }
    let clipped = error_table(&clipped, "venice_sunset_1k clipped at 10");
    for (c, (name, _, _)) in ERROR_CASES.iter().enumerate() {
        for (l, lobe) in ERROR_LOBES.iter().enumerate() {
            let (f, k) = (full[l][c], clipped[l][c]);
            for (got, want, what) in [
                (f.mipmap, MEASURED_FULL[l][c], "full"),
                (k.mipmap, MEASURED_CLIPPED[l][c], "clipped"),
            ] {
                assert!(
                    (got / want - 1.0).abs() <= 0.1,
                    "{name} {lobe:?} {what}: {got} vs {want} measured"
                );
            }
            if *lobe != Lobe::Irradiance {
                assert!(
                    k.mipmap < 0.5 * k.turned,
                    "{name} {lobe:?} clipped: {} vs turned {}",
                    k.mipmap,
                    k.turned
                );
            }
        }
    }
}

/// Relative RMSE of mipmap against accurate on the bundled sunset, rows
/// [`ERROR_LOBES`], columns [`ERROR_CASES`], as measured (the table the
/// test prints; AVX2, AVX-512 and portable builds give the same bits).
const MEASURED_FULL: [[f64; 4]; 4] = [
    [0.406, 0.407, 0.686, 0.686],
    [0.128, 0.129, 0.315, 0.317],
    [0.778, 0.670, 1.885, 1.319],
    [1.516, 2.072, 1.598, 0.821],
];

/// As [`MEASURED_FULL`], on the probe clipped at [`CLIP`].
const MEASURED_CLIPPED: [[f64; 4]; 4] = [
    [0.359, 0.359, 0.561, 0.562],
    [0.080, 0.080, 0.202, 0.203],
    [0.115, 0.114, 0.168, 0.159],
    [0.094, 0.102, 0.094, 0.097],
];

/// Radiance above which the error test clips the probe (its sun peaks at
/// 6512; the sky and water are below 10).
const CLIP: f32 = 10.0;
