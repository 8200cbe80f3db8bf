//! The SH method (THEORY section 4) through the public API: white furnace,
//! round trips of known coefficients, the sign convention end to end, bits
//! that do not depend on the thread count, and real probes against the
//! accurate method and Probulator's published errors.

use crate::common::rel_rmse;
use crate::common::{accurate, hdr_map, Rng};
use glam::DVec3;
use lightprobe::envmap::{resample, EnvMap, Grid};
use lightprobe::io::{read_map, ReadOptions};
use lightprobe::prefilter::{
    prefilter, sh_project, Bounds, Lobe, Method, NoProgress, Options, ShOptions, ShWindow,
    DEFAULT_SLOAN_GAMMA,
};
use lightprobe::sphere::sh::{sh_count, sh_eval, sh_index};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

fn sh_options(bands: usize, window: ShWindow) -> Options {
    Options {
        method: Method::Sh,
        sh: ShOptions { bands, window },
        ..Options::default()
    }
}

fn sh(input: &EnvMap, lobe: Lobe, grid: Grid, bands: usize, window: ShWindow) -> EnvMap {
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

/// The shared data folder, or `None` when this checkout has none, with
/// one line saying so: a test that needs it then passes without having
/// run, so every feature it covers also has a test on `tests/data/` or
/// the bundled probe.
fn shared_data(test: &str) -> Option<PathBuf> {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data"));
    if dir.is_dir() {
        Some(dir.to_path_buf())
    } else {
        eprintln!("{test}: skipped: ../shared/data absent");
        None
    }
}

fn read(path: &Path) -> EnvMap {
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
    // A constant c projects to L_00 = c sqrt(4 pi) and, on an equirect
    // input of H rows (h = pi / H), to L_l0 = c (pi h^2 / 12) (Y_l0(+Y) +
    // Y_l0(-Y)) for l > 0 (the rows' quadrature error, derived in the
    // unit tests of src/prefilter/sh.rs): two faint point lights on the
    // poles. Filtered, they add c (pi h^2 / 12) (k(r.y) + k(-r.y)), with
    // k(t) = sum_{1 <= l < B} (2l + 1) / (4 pi) rho_l P_l(t) the
    // band-limited lobe less its mean: at most c (pi h^2 / 6) k(1) (at s =
    // 320, 0.7 % on the pole; 16 times less from a 1024 x 512 map).
    // Everything else is f32
    // rounding. Every texel must be within 1.1 times that bound, and the
    // texel on the pole must show the predicted bump (measured within
    // 0.2 % for irradiance, 1.2 % at s = 320, where O(h^4) terms grow).
    let c = 0.8f32;
    let bands = 35;
    let input = EnvMap::constant(Grid::equirect(128), [c; 3]);
    let h = PI / 128.0;
    // The +Y face's centre texel of an odd-sized cube looks at the pole.
    let size = 9;
    let pole = (2 * size + size / 2) * size + size / 2;
    assert!((Grid::Cube { size }.texel_dir(pole) - DVec3::Y).length() < 1e-15);
    for (lobe, s) in [
        (Lobe::Irradiance, 1.0),
        (Lobe::Phong { shininess: 10.0 }, 10.0),
        (Lobe::Phong { shininess: 100.0 }, 100.0),
        (Lobe::Phong { shininess: 320.0 }, 320.0),
    ] {
        let rho = funk_hecke(s, bands);
        // sum_{1 <= l < B} (2l + 1) / (4 pi) rho_l P_l(t): k_B without
        // its l = 0 term, which the stray coefficients lack.
        let k_b = |t: f64| -> f64 {
            let (mut p0, mut p1) = (1.0, t);
            let mut sum = 3.0 * rho[1] / (4.0 * PI) * t;
            for l in 1..bands - 1 {
                let n = l as f64;
                (p0, p1) = (p1, ((2.0 * n + 1.0) * t * p1 - n * p0) / (n + 1.0));
                sum += (2 * l + 3) as f64 / (4.0 * PI) * rho[l + 1] * p1;
            }
            sum
        };
        let bump = PI * h * h / 12.0;
        let bound = 1.1 * 2.0 * bump * k_b(1.0) + 1e-6;
        for grid in [Grid::equirect(16), Grid::Cube { size }] {
            let out = sh(&input, lobe, grid, bands, ShWindow::None);
            let worst = out
                .texels()
                .iter()
                .flatten()
                .fold(0.0f64, |m, &v| m.max((v as f64 / c as f64 - 1.0).abs()));
            eprintln!("white furnace {lobe:?} -> {grid:?}: {worst:.2e} (bound {bound:.2e})");
            assert!(worst < bound, "{lobe:?} {grid:?}: {worst:e} > {bound:e}");
            if let Grid::Cube { .. } = grid {
                let got = out.texels()[pole][0] as f64 / c as f64 - 1.0;
                let want = bump * (k_b(1.0) + k_b(-1.0));
                eprintln!("  at the pole: {got:.3e}, predicted {want:.3e}");
                assert!(
                    (got - want).abs() < 0.03 * want + 1e-6,
                    "{lobe:?}: {got:e} vs {want:e}"
                );
            }
        }
    }
    // A cube input has no closed form for its quadrature error; its
    // largest stray coefficient is 4.1e-4 c at N = 64 (l = 4, the unit
    // tests), about 1.6e-3 c at N = 32 if it falls as 1 / N^2. Filtered,
    // the outputs must stay within 0.5 % of c (measured 5.2e-5 for
    // irradiance, 1.7e-3 at s = 100).
    let input = EnvMap::constant(Grid::Cube { size: 32 }, [c; 3]);
    for lobe in [Lobe::Irradiance, Lobe::Phong { shininess: 100.0 }] {
        let out = sh(&input, lobe, Grid::equirect(16), bands, ShWindow::None);
        let worst = out
            .texels()
            .iter()
            .flatten()
            .fold(0.0f64, |m, &v| m.max((v as f64 / c as f64 - 1.0).abs()));
        eprintln!("white furnace, cube 32 input, {lobe:?}: {worst:.2e}");
        assert!(worst < 5e-3, "{lobe:?}: {worst:e}");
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
fn known_coefficients_project_back() {
    // A band-limited map sampled finely enough projects back to its
    // coefficients, and to 0 above its bands, up to the input grid's
    // quadrature error. On an equirect grid of H rows (h = pi / H) the
    // columns sum the azimuth exactly (degrees < W) and the rows, sampling
    // at their centres with exact band areas, give to O(h^4)
    //   sum = exact (1 - h^2 / 24) + (pi h^2 / 12) (F(+Y) + F(-Y))
    // for F = L Y_i (expand f sin(theta) about each row centre and
    // integrate by parts; see the white-furnace unit test). Check the
    // error against that prediction, then bound the cube's (measured).
    let bands = 8;
    let coefficients = random_coefficients(bands, 11);
    let at = |d: DVec3| {
        let y = sh_eval(bands + 2, d);
        let l = [0, 1, 2].map(|ch| {
            coefficients
                .iter()
                .zip(&y)
                .map(|(c, y)| c[ch] * y)
                .sum::<f64>()
        });
        (l, y)
    };
    let ((l_north, y_north), (l_south, y_south)) = (at(DVec3::Y), at(-DVec3::Y));
    let height = 128;
    let h = PI / height as f64;
    let map = map_from_coefficients(Grid::equirect(height), &coefficients, bands);
    let back = sh_project(&map, bands + 2);
    let (mut worst, mut worst_miss) = (0.0f64, 0.0f64);
    for (i, got) in back.coefficients.iter().enumerate() {
        let want = coefficients.get(i).copied().unwrap_or([0.0; 3]);
        for ch in 0..3 {
            let err = got[ch] - want[ch];
            let predicted = -h * h / 24.0 * want[ch]
                + PI * h * h / 12.0 * (l_north[ch] * y_north[i] + l_south[ch] * y_south[i]);
            worst = worst.max(err.abs());
            worst_miss = worst_miss.max((err - predicted).abs());
        }
    }
    eprintln!(
        "round trip, 256 x 128: worst coefficient error {worst:.2e}, \
         {worst_miss:.2e} after the predicted O(h^2) term"
    );
    assert!(worst < 1.5e-3, "{worst:e}");
    // The prediction leaves the O(h^4) remainder and f32 texels: measured
    // 2.2e-6, 0.3 % of the error.
    assert!(worst_miss < 0.02 * worst, "{worst_miss:e} of {worst:e}");

    // Cube faces of 96 (texels as wide as the 256 x 128 map's): measured
    // 3.1e-4.
    let map = map_from_coefficients(Grid::Cube { size: 96 }, &coefficients, bands);
    let back = sh_project(&map, bands + 2);
    let mut worst: f64 = 0.0;
    for (i, got) in back.coefficients.iter().enumerate() {
        let want = coefficients.get(i).copied().unwrap_or([0.0; 3]);
        for ch in 0..3 {
            worst = worst.max((got[ch] - want[ch]).abs());
        }
    }
    eprintln!("round trip, cube 96: worst coefficient error {worst:.2e}");
    assert!(worst < 6e-4, "cube: {worst:e}");
}

#[test]
fn band_limited_maps_filter_to_the_scaled_series() {
    // Filtering a band-limited map multiplies band l by rho_l: with the
    // test's own Funk-Hecke kernel, the output must be the series with
    // scaled coefficients, to the input's quadrature error.
    let bands = 6;
    let coefficients = random_coefficients(bands, 5);
    let input = map_from_coefficients(Grid::equirect(128), &coefficients, bands);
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
        assert!(err < 1e-4, "s = {s}: {err:e}");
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
fn bits_do_not_depend_on_the_thread_count() {
    let inputs = [
        hdr_map(Grid::equirect(32), 3, 4, 1e3),
        hdr_map(Grid::Cube { size: 12 }, 4, 4, 1e3),
    ];
    let run = |threads: usize, input: &EnvMap, grid: Grid| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                sh(
                    input,
                    Lobe::Phong { shininess: 320.0 },
                    grid,
                    20,
                    ShWindow::Hann,
                )
            })
    };
    for input in &inputs {
        for grid in [Grid::equirect(16), Grid::Cube { size: 9 }] {
            let one = run(1, input, grid);
            let many = run(4, input, grid);
            assert!(
                one.texels()
                    .iter()
                    .flatten()
                    .zip(many.texels().iter().flatten())
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{:?} -> {grid:?}",
                input.grid()
            );
        }
    }
}

#[test]
fn three_bands_reproduce_probulators_irradiance_errors() {
    // Probulator's published RMS error of 3-band SH irradiance against its
    // Monte Carlo reference (256 x 128, all pixels and channels,
    // unweighted, E / pi). Ours is against the exact accurate sum; the
    // data's notes measured 0.0952, 0.0130, 0.0050, 0.0372 for the first
    // four; for wells their Monte Carlo noise dominates, so ours may only
    // be lower.
    let Some(data) = shared_data("three_bands_reproduce_probulators_irradiance_errors") else {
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
/// [`UP_TO_100`]: every relative RMSE must be under `limit`.
fn check_35_bands(name: &str, input: &EnvMap, limit: f64) {
    let grid = Grid::equirect(32);
    for lobe in UP_TO_100 {
        let reference = accurate(input, lobe, grid, Bounds::Off);
        let ours = sh(input, lobe, grid, 35, ShWindow::None);
        let err = rel_rmse(&ours, &reference);
        eprintln!(
            "35 bands, {name}, {lobe:?}: relative RMSE {:.4} %",
            100.0 * err
        );
        assert!(err < limit, "{name} {lobe:?}: {err:e}");
    }
}

#[test]
fn thirty_five_bands_match_accurate_up_to_s_100() {
    // THEORY section 4: 35 bands hold lobes up to s ~ 100 (truncation
    // 0.20 % for a point light at s = 100, ~0 at 10-50). On maps without
    // a hard sun the error vs accurate stays under 0.1 %; rooitou_park's
    // sun (5.7e5 times the median) is the point-light case: there we
    // assert the measured error with some margin instead. The bundled
    // probes run the same check below, whatever the checkout holds.
    let Some(data) = shared_data("thirty_five_bands_match_accurate_up_to_s_100") else {
        return;
    };
    for (name, limit) in [
        ("lebombo", 1e-3),
        ("potsdamer_platz", 1e-3),
        ("rooitou_park", 4e-3),
    ] {
        check_35_bands(name, &polyhaven_256(&data, name), limit);
    }
}

/// A bundled probe (`samples/` or `tests/data/`) box-filtered to 256 x 128.
fn bundled_256(relative: &str) -> EnvMap {
    let full = read(&Path::new(env!("CARGO_MANIFEST_DIR")).join(relative));
    resample(&full, Grid::equirect(128))
}

#[test]
fn thirty_five_bands_match_accurate_up_to_s_100_on_the_bundled_probes() {
    // The check above on the files every checkout has, with the limit
    // above for maps without a hard sun, 0.1 %. Measured (irradiance,
    // s = 10, 50, 100): studio 0.047, 0.0027, 0.0031, 0.073 %; sunset
    // 0.015, 0.0038, 0.0062, 0.057 % (its sun, 6512, is small next to
    // rooitou_park's and the lobes at s <= 100 hold it).
    check_35_bands("studio", &bundled_256("tests/data/studio.exr"), 1e-3);
    check_35_bands(
        "venice_sunset",
        &bundled_256("samples/venice_sunset_1k.hdr"),
        1e-3,
    );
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
    // printed), relative RMSE and lowest value / peak: none 14.13 %,
    // -1.5e-2; Hann 49.28 %, -1.3e-5; Lanczos 40.11 %, -2.3e-4; Sloan 1e-6
    // 21.65 %, -5.8e-3; Sloan 1e-7 14.37 %, -1.4e-2; Sloan 1e-5 48.16 %,
    // -6.2e-3. So every window trades accuracy for less ringing. Asserted:
    // each error within 10 % of its measured value, and every window
    // rings less than no window.
    let Some(data) = shared_data("windows_against_ringing_on_a_hard_sun") else {
        return;
    };
    let table = window_table("rooitou_park", &polyhaven_256(&data, "rooitou_park"));
    check_windows(
        &table,
        &[0.14128, 0.49283, 0.40109, 0.21653, 0.14366, 0.48164],
    );
}

#[test]
fn windows_against_ringing_on_the_bundled_sunset() {
    // The same on the bundled sunset, whose sun (6512) rings too, so that
    // the windows are checked in every checkout. Measured: none 6.16 %,
    // -1.2e-3; Hann 21.90 %, +9.9e-4; Lanczos 17.73 %, +7.9e-4; Sloan
    // 1e-6 9.45 %, +2.5e-4; Sloan 1e-7 6.26 %, -7.9e-4; Sloan 1e-5
    // 21.24 %, +2.9e-4 (the windows but the weakest leave no negative
    // value at all).
    let table = window_table(
        "venice_sunset",
        &bundled_256("samples/venice_sunset_1k.hdr"),
    );
    check_windows(
        &table,
        &[0.06158, 0.21901, 0.17732, 0.09448, 0.06261, 0.21235],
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
    // test's own pieces: project L onto the written-out basis with the
    // test's exact solid angles, L_i = sum_t L_t Y_i(w_t) dw_t, scale band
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
        let texels = crate::common::sphere_texels(input.grid());
        let mut coefficients = [[0.0f64; 3]; 16];
        let mut mean = 0.0;
        for (t, &(d, dw)) in texels.iter().enumerate() {
            let y = basis_written_out(d);
            let l = input.texels()[t];
            for i in 0..16 {
                for c in 0..3 {
                    coefficients[i][c] += l[c] as f64 * y[i] * dw;
                }
            }
            mean += (l[0] + l[1] + l[2]) as f64 * dw / (12.0 * PI);
        }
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
