//! The SH method (THEORY section 4) through the public API: white furnace,
//! round trips of known coefficients, the sign convention end to end, and
//! real probes against the accurate method and Probulator's published
//! errors.

use crate::common::{accurate, hdr_map, rel_rmse, shared_data, Rng};
use glam::DVec3;
use lightprobe::envmap::{resample, EnvMap, Grid};
use lightprobe::io::{read_map, ReadOptions};
use lightprobe::prefilter::{
    expected_sh_error, prefilter, sh_project, sh_truncation_error, Bounds, Lobe, Method,
    NoProgress, Options, ShOptions, ShWindow, DEFAULT_SLOAN_GAMMA,
};
use lightprobe::sphere::sh::{sh_count, sh_eval, sh_index};
use std::f64::consts::PI;
use std::path::Path;

pub(crate) fn sh_options(bands: usize, window: ShWindow) -> Options {
    Options {
        method: Method::Sh,
        sh: ShOptions { bands, window },
        ..Options::default()
    }
}

pub(crate) fn sh(input: &EnvMap, lobe: Lobe, grid: Grid, bands: usize, window: ShWindow) -> EnvMap {
    prefilter(input, lobe, grid, &sh_options(bands, window), &NoProgress).map
}

/// RMS over all texels and channels, unweighted (Probulator's metric).
fn plain_rms(x: &EnvMap, y: &EnvMap) -> f64 {
    let sum: f64 = x
        .texels()
        .iter()
        .zip(y.texels())
        .flat_map(|(a, b)| (0..3).map(move |c| (a[c] as f64 - b[c] as f64).powi(2)))
        .sum();
    (sum / (3 * x.texels().len()) as f64).sqrt()
}

pub(crate) fn read(path: &Path) -> EnvMap {
    read_map(path, &ReadOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The Phong kernel `rho_l` by the Funk-Hecke integral
/// `(s + 1) int_0^1 t^s P_l(t) dt` (Simpson's rule, `P_l` by Bonnet's
/// recurrence): the test's own value, not the library's recurrence.
fn funk_hecke(s: f64, bands: usize) -> Vec<f64> {
    let n = 20_000;
    let h = 1.0 / n as f64;
    (0..bands)
        .map(|l| {
            let f = |t: f64| {
                let (mut p0, mut p1) = (1.0, t);
                for k in 1..l {
                    let k = k as f64;
                    (p0, p1) = (p1, ((2.0 * k + 1.0) * t * p1 - k * p0) / (k + 1.0));
                }
                t.powf(s) * if l == 0 { p0 } else { p1 }
            };
            let mut sum = f(0.0) + f(1.0);
            for k in 1..n {
                sum += f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
            }
            (s + 1.0) * sum * h / 3.0
        })
        .collect()
}

#[test]
fn white_furnace_every_output_is_the_constant() {
    // A constant c projects to L_00 = c sqrt(4 pi) and to 0 elsewhere when
    // each texel's integral of the basis is exact (int Y_lm dw = 0 for
    // l > 0), whatever the input size; filtered, every output is c. Before
    // the exact projection, texel-centre sampling left two faint point
    // lights on the poles of an equirect input (+0.7 % at s = 80, +2.7 %
    // at s = 320 from 128 x 64) and 4e-4 c in L_40 of a 64 cube. From
    // equirect 4 x 2 to 1000 x 500 and cube sides 1 to 64, at the CLI's
    // most bands (100) and the default 35, every output texel must be c
    // to 1e-5 (measured: 0 to f32 rounding, under 1.2e-7).
    let c = 0.8f32;
    let inputs = [
        Grid::equirect(2),
        Grid::equirect(3),
        Grid::equirect(64),
        Grid::equirect(500),
        Grid::Cube { size: 1 },
        Grid::Cube { size: 3 },
        Grid::Cube { size: 16 },
        Grid::Cube { size: 64 },
    ];
    let lobes = [
        Lobe::Irradiance,
        Lobe::Phong { shininess: 80.0 },
        Lobe::Phong { shininess: 320.0 },
    ];
    let mut worst_all = 0.0f64;
    for bands in [35, 100] {
        for input_grid in inputs {
            let input = EnvMap::constant(input_grid, [c; 3]);
            // One projection per input, shared by the lobes and grids.
            let options = sh_options(bands, ShWindow::None);
            let prepared = lightprobe::prefilter::Prepared::new(&input, &options);
            for lobe in lobes {
                for grid in [Grid::equirect(16), Grid::Cube { size: 9 }] {
                    let out = prepared.filter(lobe, grid, &NoProgress).map;
                    let worst = out
                        .texels()
                        .iter()
                        .flatten()
                        .fold(0.0f64, |m, &v| m.max((v as f64 / c as f64 - 1.0).abs()));
                    worst_all = worst_all.max(worst);
                    assert!(
                        worst < 1e-5,
                        "{input_grid:?}, {bands} bands, {lobe:?} -> {grid:?}: {worst:e}"
                    );
                }
            }
        }
    }
    eprintln!("white furnace: worst {worst_all:.2e} of c over every input, lobe and output");
}

/// Closed-form integrals over the texel `[theta0, theta1] x [phi0, phi1]`
/// of the nine functions of bands 0-2 (the table of
/// `lightprobe::sphere::sh`), derived on paper with `c = cos theta`, `u =
/// sin theta`: `int u = -c`, `int c u = u^2 / 2`, `int u^2 = theta / 2 -
/// sin(2 theta) / 4`, `int c u^2 = u^3 / 3`, `int (3c^2 - 1) u = c -
/// c^3`, `int u^3 = c^3 / 3 - c`; and `int cos(m phi) = sin(m phi) / m`,
/// `int sin(m phi) = -cos(m phi) / m`.
fn equirect_texel_integrals(t0: f64, t1: f64, p0: f64, p1: f64) -> [f64; 9] {
    let polar = |f: &dyn Fn(f64) -> f64| f(t1) - f(t0);
    let cos_m = |m: f64| ((m * p1).sin() - (m * p0).sin()) / m;
    let sin_m = |m: f64| ((m * p0).cos() - (m * p1).cos()) / m;
    let k0 = 0.5 / PI.sqrt();
    let k1 = (3.0 / (4.0 * PI)).sqrt();
    let k21 = (15.0 / (4.0 * PI)).sqrt();
    let k20 = (5.0 / (16.0 * PI)).sqrt();
    let k22 = (15.0 / (16.0 * PI)).sqrt();
    let i_u = polar(&|t: f64| -t.cos());
    let i_cu = polar(&|t: f64| t.sin().powi(2) / 2.0);
    let i_uu = polar(&|t: f64| t / 2.0 - (2.0 * t).sin() / 4.0);
    let i_cuu = polar(&|t: f64| t.sin().powi(3) / 3.0);
    let i_20 = polar(&|t: f64| t.cos() - t.cos().powi(3));
    let i_uuu = polar(&|t: f64| t.cos().powi(3) / 3.0 - t.cos());
    let dphi = p1 - p0;
    [
        k0 * i_u * dphi,
        k1 * i_uu * sin_m(1.0),
        k1 * i_cu * dphi,
        k1 * i_uu * cos_m(1.0),
        k22 * i_uuu * sin_m(2.0),
        k21 * i_cuu * sin_m(1.0),
        k20 * i_20 * dphi,
        k21 * i_cuu * cos_m(1.0),
        k22 * i_uuu * cos_m(2.0),
    ]
}

/// Closed-form integrals of `1`, `x`, `y`, `z` over a cube texel (CONVENTIONS
/// section 3's table, `tests/common`): with `d = n + s e_s + t e_t` on the
/// face (`r^2 = 1 + s^2 + t^2`, `dw = ds dt / r^3`), `int d / r dw = n F +
/// e_s G_s + e_t G_t` where, as double differences over the texel's
/// corners, `F` has the antiderivative `(s / a) atan(t / a) / 2 + (t / b)
/// atan(s / b) / 2` (`a = sqrt(1 + s^2)`, `b = sqrt(1 + t^2)`), `G_s`
/// `-atan(t / a) / (2 a)` and `G_t` `-atan(s / b) / (2 b)`; `int dw` is
/// CONVENTIONS' `A(x, y) = atan2(x y, sqrt(x^2 + y^2 + 1))`.
fn cube_texel_integrals(face: usize, i: usize, j: usize, n: usize) -> (f64, DVec3) {
    let edge = |k: usize| 2.0 * k as f64 / n as f64 - 1.0;
    let (s0, s1, t0, t1) = (edge(i), edge(i + 1), edge(j), edge(j + 1));
    let corners = |f: &dyn Fn(f64, f64) -> f64| f(s1, t1) - f(s1, t0) - f(s0, t1) + f(s0, t0);
    let area = corners(&|s, t| (s * t).atan2((s * s + t * t + 1.0).sqrt()));
    let a = |s: f64| (1.0 + s * s).sqrt();
    let f = corners(&|s, t| 0.5 * (s / a(s) * (t / a(s)).atan() + t / a(t) * (s / a(t)).atan()));
    let g_s = corners(&|s, t| -(t / a(s)).atan() / (2.0 * a(s)));
    let g_t = corners(&|s, t| -(s / a(t)).atan() / (2.0 * a(t)));
    let n0 = crate::common::cube_table_dir(face, 0.0, 0.0);
    let e_s = crate::common::cube_table_dir(face, 1.0, 0.0) - n0;
    let e_t = crate::common::cube_table_dir(face, 0.0, 1.0) - n0;
    (area, n0 * f + e_s * g_s + e_t * g_t)
}

#[test]
fn coarse_grids_project_to_their_exact_texel_integrals() {
    // A random map is a piecewise-constant function; its coefficients are
    // sum_t L_t int_t Y_i dw with integrals derived on paper (above), on
    // grids coarse enough that texel-centre sampling is far off (8 x 4:
    // 10 % and more; cube side 2).
    let (w, h) = (8, 4);
    let mut rng = Rng::new(31);
    let mut random = |grid: Grid| {
        let texels = (0..grid.len())
            .map(|_| [0; 3].map(|_| rng.range(0.0, 2.0) as f32))
            .collect();
        EnvMap::new(grid, texels).unwrap()
    };
    let map = random(Grid::equirect(h));
    let got = sh_project(&map, 3);
    let mut want = [[0.0f64; 3]; 9];
    for j in 0..h {
        for i in 0..w {
            let (t0, t1) = (PI * j as f64 / h as f64, PI * (j + 1) as f64 / h as f64);
            let phi = |i: usize| 2.0 * PI * (i as f64 / w as f64 - 0.5);
            let y = equirect_texel_integrals(t0, t1, phi(i), phi(i + 1));
            let l = map.texels()[j * w + i];
            for k in 0..9 {
                for ch in 0..3 {
                    want[k][ch] += l[ch] as f64 * y[k];
                }
            }
        }
    }
    for (k, (got, want)) in got.coefficients.iter().zip(&want).enumerate() {
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-13, "8 x 4, {k}: {g} vs {w}");
        }
    }
    // Cube side 2: Y_00 = 1 / sqrt(4 pi), Y_1^{-1, 0, 1} = sqrt(3 / 4 pi)
    // (z, y, x).
    let n = 2;
    let map = random(Grid::Cube { size: n });
    let got = sh_project(&map, 2);
    let mut want = [[0.0f64; 3]; 4];
    let (k0, k1) = (0.5 / PI.sqrt(), (3.0 / (4.0 * PI)).sqrt());
    for face in 0..6 {
        for j in 0..n {
            for i in 0..n {
                let (area, d) = cube_texel_integrals(face, i, j, n);
                let y = [k0 * area, k1 * d.z, k1 * d.y, k1 * d.x];
                let l = map.texels()[(face * n + j) * n + i];
                for k in 0..4 {
                    for ch in 0..3 {
                        want[k][ch] += l[ch] as f64 * y[k];
                    }
                }
            }
        }
    }
    for (k, (got, want)) in got.coefficients.iter().zip(&want).enumerate() {
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-9, "cube 2, {k}: {g} vs {w}");
        }
    }
}

/// `bands^2` random coefficients per channel in `[-1, 1)`, `L_00` raised
/// so that the map is mostly positive (it need not be).
fn random_coefficients(bands: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = Rng::new(seed);
    let mut c: Vec<[f64; 3]> = (0..sh_count(bands))
        .map(|_| [0; 3].map(|_| rng.range(-1.0, 1.0)))
        .collect();
    c[0] = [5.0; 3];
    c
}

fn map_from_coefficients(grid: Grid, coefficients: &[[f64; 3]], bands: usize) -> EnvMap {
    EnvMap::from_fn(grid, |d| {
        let y = sh_eval(bands, d);
        [0, 1, 2].map(|ch| {
            coefficients
                .iter()
                .zip(&y)
                .map(|(c, y)| c[ch] * y)
                .sum::<f64>() as f32
        })
    })
}

#[test]
fn band_limited_maps_filter_to_the_scaled_series() {
    // Filtering a band-limited map multiplies band l by rho_l: with the
    // test's own Funk-Hecke kernel, the output must be the series with
    // scaled coefficients, to the input's quadrature error.
    let bands = 6;
    let coefficients = random_coefficients(bands, 5);
    // The map holds the field at texel centres, so its exact projection
    // is the field's to the sampling error, O(h^2) (h = pi / 512 here).
    let input = map_from_coefficients(Grid::equirect(512), &coefficients, bands);
    for s in [1.0, 7.5, 40.0] {
        let rho = funk_hecke(s, bands);
        let mut scaled = coefficients.clone();
        for l in 0..bands {
            for m in -(l as isize)..=l as isize {
                scaled[sh_index(l, m)] = scaled[sh_index(l, m)].map(|v| v * rho[l]);
            }
        }
        let grid = Grid::Cube { size: 6 };
        let want = map_from_coefficients(grid, &scaled, bands);
        let got = sh(
            &input,
            Lobe::Phong { shininess: s },
            grid,
            12,
            ShWindow::None,
        );
        let err = rel_rmse(&got, &want);
        eprintln!("band-limited map, s = {s}: relative RMSE {err:.2e}");
        // Measured 1.2e-6, 5.0e-6, 1.2e-5 (the sampling error grows with
        // the kernel's weight on the higher bands).
        assert!(err < 2e-5, "s = {s}: {err:e}");
    }
}

#[test]
fn sign_convention_holds_end_to_end() {
    // No Condon-Shortley phase: L(d) = x projects to L_1^1 = int x
    // sqrt(3 / (4 pi)) x dw = sqrt(3 / (4 pi)) 4 pi / 3 = sqrt(4 pi / 3)
    // > 0, L(d) = z to L_1^-1 = the same, L(d) = y to L_1^0. In the JSON
    // form (red = x, green = y, blue = z) those are coefficients 3, 2, 1.
    let map = EnvMap::from_fn(Grid::equirect(128), |d| {
        [d.x as f32, d.y as f32, d.z as f32]
    });
    let json = sh_project(&map, 2).to_json();
    let k = (4.0 * PI / 3.0).sqrt();
    let at = |i: usize, ch: usize| json["coefficients"][i][ch].as_f64().unwrap();
    for (i, ch) in [(3, 0), (2, 1), (1, 2)] {
        assert!(
            (at(i, ch) - k).abs() < 1e-3,
            "coefficient {i}, channel {ch}: {}",
            at(i, ch)
        );
    }
    for (i, ch) in [(1, 0), (2, 0), (3, 1), (3, 2), (0, 0)] {
        assert!(
            at(i, ch).abs() < 1e-9,
            "coefficient {i}, channel {ch}: {}",
            at(i, ch)
        );
    }
    assert_eq!(json["bands"], 2);
    assert!(json["basis"]
        .as_str()
        .unwrap()
        .contains("without Condon-Shortley phase"));
}

#[test]
fn three_bands_reproduce_probulators_irradiance_errors() {
    // Probulator's published RMS error of 3-band SH irradiance against its
    // Monte Carlo reference (256 x 128, all pixels and channels,
    // unweighted, E / pi). Ours is against the exact accurate sum; the
    // data's notes measured 0.0952, 0.0130, 0.0050, 0.0372 for the first
    // four; for wells their Monte Carlo noise dominates, so ours may only
    // be lower.
    let Some(data) = shared_data("three_bands_reproduce_probulators_irradiance_errors", "") else {
        return;
    };
    let truth = std::fs::read_to_string(data.join("truth/probulator/sh_l2_irradiance_rms.csv"))
        .expect("the truth file reads");
    let grid = Grid::equirect(128);
    for line in truth
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("probe"))
    {
        let (probe, theirs) = line.split_once(',').expect("probe,value");
        let theirs: f64 = theirs.trim().parse().expect("a number");
        let input = read(&data.join(format!("probes/probulator_256/{probe}.hdr")));
        assert_eq!(input.grid(), grid);
        let reference = accurate(&input, Lobe::Irradiance, grid, Bounds::Off);
        let ours = sh(&input, Lobe::Irradiance, grid, 3, ShWindow::None);
        let rms = plain_rms(&ours, &reference);
        let ratio = rms / theirs;
        eprintln!("Probulator {probe}: ours {rms:.5}, theirs {theirs:.5}, ratio {ratio:.3}");
        if probe == "wells" {
            assert!(ratio <= 1.0, "{probe}: {rms} > {theirs}");
        } else {
            assert!((0.93..=1.05).contains(&ratio), "{probe}: ratio {ratio}");
        }
    }
}

/// A 1k Poly Haven probe box-filtered to 256 x 128.
fn polyhaven_256(data: &Path, name: &str) -> EnvMap {
    let full = read(&data.join(format!("probes/polyhaven_1k/{name}_1k.hdr")));
    resample(&full, Grid::equirect(128))
}

/// The lobes up to s = 100 that 35 bands should hold.
const UP_TO_100: [Lobe; 4] = [
    Lobe::Irradiance,
    Lobe::Phong { shininess: 10.0 },
    Lobe::Phong { shininess: 50.0 },
    Lobe::Phong { shininess: 100.0 },
];

/// 35-band SH against accurate (no bounds) on a 64 x 32 output for each of
/// [`UP_TO_100`]: every relative RMSE must be within 10 % above its
/// `measured` value (in the order of [`UP_TO_100`]).
fn check_35_bands(name: &str, input: &EnvMap, measured: [f64; 4]) -> Vec<f64> {
    let grid = Grid::equirect(32);
    let mut errors = Vec::new();
    for (lobe, want) in UP_TO_100.into_iter().zip(measured) {
        let reference = accurate(input, lobe, grid, Bounds::Off);
        let ours = sh(input, lobe, grid, 35, ShWindow::None);
        let err = rel_rmse(&ours, &reference);
        eprintln!(
            "35 bands, {name}, {lobe:?}: relative RMSE {:.4} % (measured {:.4} %)",
            100.0 * err,
            100.0 * want
        );
        assert!(
            err <= 1.1 * want,
            "{name} {lobe:?}: {err:e} > 1.1 x {want:e}"
        );
        // Auto's expected SH error (truncation plus the accurate method's
        // midpoint term) must stay above what was measured.
        let expected = expected_sh_error(lobe, input.grid(), 35);
        assert!(
            err <= expected,
            "{name} {lobe:?}: measured {err:e} above auto's expected {expected:e}"
        );
        errors.push(err);
    }
    errors
}

#[test]
fn thirty_five_bands_match_accurate_up_to_s_100() {
    // THEORY section 4: 35 bands hold lobes up to s ~ 100 (truncation
    // 0.20 % for a point light at s = 100, ~0 at 10-50). What else
    // separates SH from accurate is the accurate method's midpoint rule
    // (texel-centre lobe values) against the exact texel integrals of the
    // SH projection, an O(h^2) term that grows with s and with the map's
    // contrast (the refined-map test below). Measured (irradiance, s = 10,
    // 50, 100), asserted within 10 % above: lebombo 0.0037, 0.0137,
    // 0.0509, 0.0944 %; potsdamer_platz 0.0040, 0.0074, 0.0213, 0.0342 %;
    // rooitou_park (its sun 5.7e5 times the median, the point-light case)
    // 0.2042, 0.0356, 0.1695, 0.3864 %. With texel-centre projection they
    // were lower (lebombo at s = 100 0.013 %, rooitou_park at s = 50
    // 0.0024 %): the two methods shared the midpoint rule's error.
    let Some(data) = shared_data("thirty_five_bands_match_accurate_up_to_s_100", "") else {
        return;
    };
    for (name, measured) in [
        ("lebombo", [3.7e-5, 1.37e-4, 5.09e-4, 9.44e-4]),
        ("potsdamer_platz", [4.0e-5, 7.4e-5, 2.13e-4, 3.42e-4]),
        ("rooitou_park", [2.042e-3, 3.56e-4, 1.695e-3, 3.864e-3]),
    ] {
        check_35_bands(name, &polyhaven_256(&data, name), measured);
    }
}

/// A bundled probe (`samples/` or `tests/data/`) box-filtered to 256 x 128.
fn bundled_256(relative: &str) -> EnvMap {
    let full = read(&crate::common::in_repo(relative));
    resample(&full, Grid::equirect(128))
}

#[test]
fn thirty_five_bands_match_accurate_up_to_s_100_on_the_bundled_probes() {
    // The check above on the files every checkout has. Measured
    // (irradiance, s = 10, 50, 100), asserted within 10 % above: studio
    // 0.0472, 0.0331, 0.1566, 0.2999 %; sunset 0.0155, 0.0129, 0.0476, 0.1217 %. (With texel-centre projection: studio
    // 0.047, 0.0027, 0.0031, 0.073 %, sunset 0.015, 0.0038, 0.0062,
    // 0.057 %.)
    let studio = check_35_bands(
        "studio",
        &bundled_256("tests/data/studio.exr"),
        [4.72e-4, 3.31e-4, 1.566e-3, 2.999e-3],
    );
    // At s = 100 the studio is further from accurate than the series'
    // truncation alone (0.20 %) predicts: auto's expected error needs the
    // midpoint term, which check_35_bands holds it to.
    let truncation = sh_truncation_error(UP_TO_100[3], 35);
    assert!(
        studio[3] > 1.3 * truncation,
        "{} vs {truncation}",
        studio[3]
    );
    check_35_bands(
        "venice_sunset",
        &bundled_256("samples/venice_sunset_1k.hdr"),
        [1.55e-4, 1.29e-4, 4.76e-4, 1.217e-3],
    );
}

/// `map` with every texel split into `k x k` copies of itself: the same
/// piecewise-constant function on the sphere (the finer grid nests in the
/// coarser), on which texel-centre sampling is `k^2` times closer to the
/// exact integral.
fn refined(map: &EnvMap, k: usize) -> EnvMap {
    let Grid::Equirect { width, height } = map.grid() else {
        panic!("an equirect map");
    };
    let texels = (0..height * k)
        .flat_map(|j| (0..width * k).map(move |i| (j / k) * width + i / k))
        .map(|t| map.texels()[t])
        .collect();
    EnvMap::new(Grid::equirect(height * k), texels).unwrap()
}

#[test]
fn the_exact_projection_is_what_accurate_converges_to_on_refined_maps() {
    // The accurate method evaluates the lobe at texel centres, the
    // midpoint rule of the texel integrals the SH projection now does
    // exactly; their difference is the midpoint rule's O(h^2) term,
    // largest where a bright texel meets a narrow lobe. Splitting every
    // texel 4 x 4 leaves the map (the function) unchanged and cuts the
    // midpoint error 16 times: accurate on the refined map must move
    // towards SH, and the SH-vs-accurate error must be mostly that term.
    // Measured on the bundled studio (256 x 128 -> 64 x 32): at s = 50 SH
    // vs accurate 0.157 %, vs accurate on the refined map 0.0103 %,
    // accurate vs accurate refined 0.147 %; at s = 100 0.300 %, 0.073 %,
    // 0.276 % (the rest at s = 100 is mostly the 35 bands' truncation).
    let input = bundled_256("tests/data/studio.exr");
    let fine = refined(&input, 4);
    let grid = Grid::equirect(32);
    for lobe in [
        Lobe::Phong { shininess: 50.0 },
        Lobe::Phong { shininess: 100.0 },
    ] {
        let ours = sh(&input, lobe, grid, 35, ShWindow::None);
        let coarse = accurate(&input, lobe, grid, Bounds::Tolerance(1e-5));
        let refined = accurate(&fine, lobe, grid, Bounds::Tolerance(1e-5));
        let (to_coarse, to_refined) = (rel_rmse(&ours, &coarse), rel_rmse(&ours, &refined));
        let midpoint = rel_rmse(&coarse, &refined);
        eprintln!(
            "studio {lobe:?}: SH vs accurate {:.4} %, vs accurate on the 4x4-refined map {:.4} %, \
             accurate vs accurate refined {:.4} %",
            100.0 * to_coarse,
            100.0 * to_refined,
            100.0 * midpoint
        );
        assert!(
            to_refined < to_coarse / 3.0,
            "{lobe:?}: {to_refined:e} vs {to_coarse:e}"
        );
        assert!(
            (midpoint / to_coarse - 1.0).abs() < 0.3,
            "{lobe:?}: {midpoint:e} vs {to_coarse:e}"
        );
    }
}

/// The windows the ringing tests compare, `None` first.
const WINDOWS: [ShWindow; 6] = [
    ShWindow::None,
    ShWindow::Hann,
    ShWindow::Lanczos,
    ShWindow::Sloan {
        gamma: DEFAULT_SLOAN_GAMMA,
    },
    ShWindow::Sloan { gamma: 1e-7 },
    ShWindow::Sloan { gamma: 1e-5 },
];

/// For each of [`WINDOWS`], 35-band SH at s = 320 onto a 128 x 64 map:
/// its relative RMSE against accurate, and its lowest value over the
/// accurate map's peak (ringing shows as negative values). Printed as a
/// Markdown table.
fn window_table(name: &str, input: &EnvMap) -> Vec<(f64, f64)> {
    let grid = Grid::equirect(64);
    let lobe = Lobe::Phong { shininess: 320.0 };
    let reference = accurate(input, lobe, grid, Bounds::Off);
    let peak = reference
        .texels()
        .iter()
        .flatten()
        .fold(0.0f32, |m, &v| m.max(v));
    eprintln!("{name} 256 x 128 -> {grid:?}, s = 320, 35 bands:");
    eprintln!("| window | relative RMSE | lowest value / peak |");
    eprintln!("|---|---:|---:|");
    WINDOWS
        .iter()
        .map(|&window| {
            let ours = sh(input, lobe, grid, 35, window);
            let err = rel_rmse(&ours, &reference);
            let lowest = ours
                .texels()
                .iter()
                .flatten()
                .fold(f32::MAX, |m, &v| m.min(v));
            let lowest = (lowest / peak) as f64;
            eprintln!("| {window} | {:.3} % | {lowest:.2e} |", 100.0 * err);
            (err, lowest)
        })
        .collect()
}

#[test]
fn windows_against_ringing_on_a_hard_sun() {
    // At s = 320 the lobe exceeds 35 bands (truncation 4.7 % already at
    // s = 200) and rings around rooitou_park's sun. Measured (the table
    // printed, with the exact texel-integral projection), relative RMSE
    // and lowest value / peak: none 14.16 %, -1.4e-2; Hann 49.51 %,
    // -9.0e-6; Lanczos 40.43 %, -2.2e-4; Sloan 1e-6 22.10 %, -5.4e-3;
    // Sloan 1e-7 14.54 %, -1.3e-2; Sloan 1e-5 48.40 %, -6.1e-3. So every window trades accuracy for less ringing. Asserted:
    // each error within 10 % of its measured value, and every window
    // rings less than no window.
    let Some(data) = shared_data("windows_against_ringing_on_a_hard_sun", "") else {
        return;
    };
    let table = window_table("rooitou_park", &polyhaven_256(&data, "rooitou_park"));
    check_windows(
        &table,
        &[0.14159, 0.49510, 0.40428, 0.22104, 0.14539, 0.48398],
    );
}

#[test]
fn windows_against_ringing_on_the_bundled_sunset() {
    // The same on the bundled sunset, whose sun (6512) rings too, so that
    // the windows are checked in every checkout. Measured: none 6.17 %,
    // -1.1e-3; Hann 22.01 %, +1.0e-3; Lanczos 17.88 %, +8.0e-4; Sloan
    // 1e-6 9.65 %, +2.6e-4; Sloan 1e-7 6.34 %, -7.0e-4; Sloan 1e-5
    // 21.34 %, +3.0e-4 (the windows but the weakest leave no negative
    // value at all).
    let table = window_table(
        "venice_sunset",
        &bundled_256("samples/venice_sunset_1k.hdr"),
    );
    check_windows(
        &table,
        &[0.06171, 0.22009, 0.17880, 0.09650, 0.06338, 0.21344],
    );
}

/// Each window's error within 10 % of `measured` (in the order of
/// [`WINDOWS`]), and every window's lowest value above (less negative
/// than) that of no window.
fn check_windows(table: &[(f64, f64)], measured: &[f64; 6]) {
    for ((window, &(err, lowest)), &want) in WINDOWS.iter().zip(table).zip(measured) {
        assert!(
            (err / want - 1.0).abs() <= 0.1,
            "{window}: relative RMSE {err} vs {want} measured"
        );
        if *window != ShWindow::None {
            assert!(
                lowest > table[0].1,
                "{window}: lowest {lowest} vs {}",
                table[0].1
            );
        }
    }
}

#[test]
fn cube_and_equirect_outputs_agree() {
    // The two reconstruction paths (row-separable and per texel) evaluate
    // one series: a cube output read back at an equirect grid's centres
    // by bilinear lookup differs only by the lookup's interpolation.
    let input = hdr_map(Grid::equirect(64), 9, 0, 1.0);
    let lobe = Lobe::Phong { shininess: 4.0 };
    let direct = sh(&input, lobe, Grid::equirect(16), 12, ShWindow::None);
    let cube = sh(&input, lobe, Grid::Cube { size: 32 }, 12, ShWindow::None);
    let via_cube = EnvMap::from_fn(Grid::equirect(16), |d: DVec3| cube.sample(d));
    let err = rel_rmse(&via_cube, &direct);
    assert!(err < 1e-3, "{err:e}");
}

/// The real SH basis of degrees 0 to 3 (16 functions, index
/// `l (l + 1) + m`), written out as polynomials from the standard table
/// (e.g. Sloan, "Stupid Spherical Harmonics (SH) Tricks", appendix A2)
/// without the Condon-Shortley phase, with the library's axes (THEORY
/// section 4: +Y is the pole, so the table's z is our y and its y our z).
/// The test's own basis, so that a twin built on it does not share
/// `sh_eval` with the code under test.
fn basis_written_out(d: DVec3) -> [f64; 16] {
    let (x, y, z) = (d.x, d.z, d.y); // the table's axes: z up
    let k0 = 0.5 * (1.0 / PI).sqrt();
    let k1 = (3.0 / (4.0 * PI)).sqrt();
    let k2 = 0.5 * (15.0 / PI).sqrt();
    let k20 = 0.25 * (5.0 / PI).sqrt();
    let k22 = 0.25 * (15.0 / PI).sqrt();
    let k33 = 0.25 * (35.0 / (2.0 * PI)).sqrt();
    let k32 = 0.5 * (105.0 / PI).sqrt();
    let k31 = 0.25 * (21.0 / (2.0 * PI)).sqrt();
    let k30 = 0.25 * (7.0 / PI).sqrt();
    let k32c = 0.25 * (105.0 / PI).sqrt();
    [
        k0,
        k1 * y,
        k1 * z,
        k1 * x,
        k2 * x * y,
        k2 * y * z,
        k20 * (3.0 * z * z - 1.0),
        k2 * x * z,
        k22 * (x * x - y * y),
        k33 * y * (3.0 * x * x - y * y),
        k32 * x * y * z,
        k31 * y * (5.0 * z * z - 1.0),
        k30 * (5.0 * z * z * z - 3.0 * z),
        k31 * x * (5.0 * z * z - 1.0),
        k32c * (x * x - y * y) * z,
        k33 * x * (x * x - 3.0 * y * y),
    ]
}

#[test]
fn the_written_out_basis_is_orthonormal_and_is_the_librarys() {
    // int Y_i Y_j dw = delta_ij, by the quadrature of a 512 x 256 map's
    // exact solid angles (error ~h^2 / 24 = 6e-6 relative, h = pi / 256;
    // allowed 1e-4): a typo in a constant or a sign shows far above that.
    // Then `sh_eval` at random directions must equal it to rounding.
    let texels = crate::common::sphere_texels(Grid::equirect(256));
    let mut gram = [[0.0f64; 16]; 16];
    for &(d, dw) in &texels {
        let y = basis_written_out(d);
        for i in 0..16 {
            for j in 0..16 {
                gram[i][j] += y[i] * y[j] * dw;
            }
        }
    }
    for (i, row) in gram.iter().enumerate() {
        for (j, &g) in row.iter().enumerate() {
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((g - want).abs() < 1e-4, "<Y_{i}, Y_{j}> = {g}");
        }
    }
    let mut rng = Rng::new(77);
    for _ in 0..200 {
        let d = DVec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        )
        .normalize();
        let ours = basis_written_out(d);
        let theirs = sh_eval(4, d);
        for i in 0..16 {
            assert!(
                (ours[i] - theirs[i]).abs() < 1e-13,
                "Y_{i}({d}): written {} vs sh_eval {}",
                ours[i],
                theirs[i]
            );
        }
    }
}

#[test]
fn the_sh_method_matches_a_twin_with_its_basis_written_out() {
    // The SH method (THEORY section 4) in a few lines of f64 on the
    // test's own pieces: project L onto the written-out basis,
    // L_i = sum_t L_t int_t Y_i dw (each texel's integral by brute force
    // below), scale band
    // l by the Funk-Hecke kernel rho_l (the test's own Simpson integral),
    // and sum the series at each output texel's centre. Random HDR maps,
    // not band-limited, 3 and 4 bands, no window. The library keeps its
    // sums in f64 and rounds the output to f32, so the two agree to a few
    // f32 roundings of the terms, which are of the order of the map's
    // mean: allowed 1e-5 of the mean (measured: see the message).
    let mut worst = 0.0f64;
    for input in [
        hdr_map(Grid::equirect(32), 21, 3, 1e2),
        hdr_map(Grid::Cube { size: 16 }, 22, 3, 1e2),
    ] {
        // Each texel's integral of the written-out basis by brute force:
        // the midpoint sums over its k x k sub-texels (the grid k times
        // finer nests in it, exact sub-texel solid angles), k = 8 and 16,
        // combined by Richardson's (4 I_16 - I_8) / 3 to cancel their
        // O(h^2 / k^2) error (what is left, O(h^4 / k^4), is under 1e-9).
        let integrals = |k: usize| -> [[f64; 3]; 16] {
            let fine = match input.grid() {
                Grid::Equirect { height, .. } => Grid::equirect(height * k),
                Grid::Cube { size } => Grid::Cube { size: size * k },
            };
            let (w, n) = (input.grid().row_len(), fine.row_len());
            let mut sums = [[0.0f64; 3]; 16];
            for (f, &(d, dw)) in crate::common::sphere_texels(fine).iter().enumerate() {
                // The coarse texel holding fine texel f, row-major (cube
                // faces stacked: rows of faces are rows of the grid).
                let (i, j) = (f % n, f / n);
                let t = (j / k) * w + i / k;
                let y = basis_written_out(d);
                let l = input.texels()[t];
                for i in 0..16 {
                    for c in 0..3 {
                        sums[i][c] += l[c] as f64 * y[i] * dw;
                    }
                }
            }
            sums
        };
        let (coarse, fine) = (integrals(8), integrals(16));
        let coefficients: [[f64; 3]; 16] = std::array::from_fn(|i| {
            std::array::from_fn(|c| (4.0 * fine[i][c] - coarse[i][c]) / 3.0)
        });
        let mean: f64 = crate::common::sphere_texels(input.grid())
            .iter()
            .zip(input.texels())
            .map(|(&(_, dw), l)| (l[0] + l[1] + l[2]) as f64 * dw / (12.0 * PI))
            .sum();
        for bands in [3, 4] {
            for (lobe, s) in [
                (Lobe::Irradiance, 1.0),
                (Lobe::Phong { shininess: 2.5 }, 2.5),
                (Lobe::Phong { shininess: 10.0 }, 10.0),
            ] {
                let rho = funk_hecke(s, bands);
                for grid in [Grid::Cube { size: 5 }, Grid::equirect(8)] {
                    let got = sh(&input, lobe, grid, bands, ShWindow::None);
                    for (t, &(r, _)) in crate::common::sphere_texels(grid).iter().enumerate() {
                        let y = basis_written_out(r);
                        // sum_l rho_l sum_m L_lm Y_lm(r), band l being the
                        // indices l^2 .. (l + 1)^2.
                        let series = |c: usize| -> f64 {
                            (0..bands * bands)
                                .map(|i| rho[i.isqrt()] * coefficients[i][c] * y[i])
                                .sum()
                        };
                        for (c, &g) in got.texels()[t].iter().enumerate() {
                            let want = series(c);
                            let err = (g as f64 - want).abs() / mean;
                            worst = worst.max(err);
                            assert!(
                                err <= 1e-5,
                                "{:?} -> {grid:?}, {lobe:?}, {bands} bands, texel {t}: {} vs \
                                 twin {want}",
                                input.grid(),
                                g
                            );
                        }
                    }
                }
            }
        }
    }
    eprintln!("SH twin: worst difference {worst:.1e} of the mean");
}
