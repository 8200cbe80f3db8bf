//! The SH method against its slow twins (projection and reconstruction
//! written out per texel), closed forms, the white furnace and the
//! prefix rule.

use super::project::sh_project_with;
use super::project_cube::{cube_nodes, CUBE_MIN_NODES};
use super::*;
use crate::prefilter::NoProgress;
use crate::sphere::sh::{sh_count, sh_eval, GaussLegendre, ShPolar, ShPolarIntegral};
use crate::sphere::Face;
use glam::DVec3;
use std::f64::consts::PI;

#[test]
fn truncation_errors_match_theory() {
    // THEORY section 4, 35 bands: s = 1: 0.27 %, s = 10-50: ~0,
    // s = 100: 0.20 %, s = 200: 4.7 %, s = 500: 29 %, s = 1000: 54 %.
    let err = |lobe| sh_truncation_error(lobe, 35);
    let phong = |s| Lobe::Phong { shininess: s };
    assert!((err(Lobe::Irradiance) - 0.0027).abs() < 0.0001);
    assert!((err(phong(1.0)) - err(Lobe::Irradiance)).abs() < 1e-12);
    assert!(err(phong(10.0)) < 1e-6 && err(phong(50.0)) < 1e-4);
    assert!((err(phong(100.0)) - 0.0020).abs() < 0.0001);
    assert!((err(phong(200.0)) - 0.047).abs() < 0.001);
    assert!((err(phong(500.0)) - 0.29).abs() < 0.01);
    assert!((err(phong(1000.0)) - 0.54).abs() < 0.01);
}

#[test]
fn windows_follow_their_formulas() {
    let b = 35;
    assert_eq!(ShWindow::None.factor(20, b), 1.0);
    assert_eq!(ShWindow::Hann.factor(0, b), 1.0);
    assert!((ShWindow::Hann.factor(35, b)).abs() < 1e-16);
    assert!((ShWindow::Hann.factor(10, b) - 0.5 * (1.0 + (PI * 10.0 / 35.0).cos())).abs() < 1e-16);
    assert_eq!(ShWindow::Lanczos.factor(0, b), 1.0);
    let x = PI * 7.0 / 35.0;
    assert!((ShWindow::Lanczos.factor(7, b) - x.sin() / x).abs() < 1e-16);
    let sloan = ShWindow::Sloan { gamma: 1e-4 };
    assert!((sloan.factor(3, b) - 1.0 / (1.0 + 1e-4 * 144.0)).abs() < 1e-16);
}

#[test]
fn windows_apply_only_beyond_the_band_limit() {
    let hann = ShOptions {
        bands: 35,
        window: ShWindow::Hann,
    };
    assert!(!hann.window_applies(Lobe::Irradiance));
    assert!(!hann.window_applies(Lobe::Phong { shininess: 100.0 }));
    assert!(hann.window_applies(Lobe::Phong { shininess: 320.0 }));
    assert!(!ShOptions::default().window_applies(Lobe::Phong { shininess: 320.0 }));
    // Three bands cannot hold irradiance to 1 % (rho_4 = -1/24 is lost).
    let three = ShOptions { bands: 3, ..hann };
    assert!(three.window_applies(Lobe::Irradiance));
    let f = three.band_factors(Lobe::Irradiance);
    assert!((f[1] - 2.0 / 3.0 * 0.5 * (1.0 + (PI / 3.0).cos())).abs() < 1e-16);
}

#[test]
fn windows_parse_and_print() {
    for (text, window) in [
        ("none", ShWindow::None),
        ("hann", ShWindow::Hann),
        ("lanczos", ShWindow::Lanczos),
        (
            "sloan",
            ShWindow::Sloan {
                gamma: DEFAULT_SLOAN_GAMMA,
            },
        ),
        ("sloan:2.5e-5", ShWindow::Sloan { gamma: 2.5e-5 }),
        ("sloan:0.001", ShWindow::Sloan { gamma: 1e-3 }),
    ] {
        let parsed: ShWindow = text.parse().unwrap();
        assert_eq!(parsed, window, "{text}");
        assert_eq!(parsed.to_string().parse::<ShWindow>().unwrap(), window);
    }
    for gamma in [0.0, 1e-300, 3.7e-6, 123.456, f64::MAX] {
        let w = ShWindow::Sloan { gamma };
        assert_eq!(w.to_string().parse::<ShWindow>().unwrap(), w);
    }
    assert_eq!(ShWindow::Hann.to_string(), "hann");
    assert_eq!(
        "hamming".parse::<ShWindow>(),
        Err(ParseShWindowError::Unknown("hamming".into()))
    );
    for bad in ["sloan:", "sloan:x", "sloan:-1", "sloan:inf", "sloan:NaN"] {
        assert_eq!(
            bad.parse::<ShWindow>(),
            Err(ParseShWindowError::BadGamma(bad.into())),
            "{bad}"
        );
    }
    let message = "Hann".parse::<ShWindow>().unwrap_err().to_string();
    assert!(
        message.contains("\"Hann\"") && message.contains("sloan:GAMMA"),
        "{message}"
    );
}

/// Nodes per axis of the twin's texel rule: for 13 bands over a
/// 24-row map's texel (K h = 1.7) or a 9-cube's (K h = 2.9), the
/// Gauss-Legendre bound is below 1e-18.
const TWIN_NODES: usize = 12;

/// The slow, obvious twin of [`sh_project`]: every texel's integral of
/// every basis function by a fixed product rule in the texel's own
/// coordinates, `sh_eval` at every node: `(theta, phi)` with `dw = sin
/// theta dtheta dphi` on equirect texels (CONVENTIONS section 2's
/// bounds), face coordinates `(s, t)` with `dw = ds dt / (1 + s^2 +
/// t^2)^(3/2)` on cube texels (section 3), no weights rescaled.
fn project_slowly(map: &EnvMap, bands: usize) -> Vec<[f64; 3]> {
    let grid = map.grid();
    let rule = GaussLegendre::new(TWIN_NODES);
    let nodes: Vec<(f64, f64)> = rule
        .nodes()
        .iter()
        .zip(rule.weights())
        .map(|(&x, &w)| (0.5 * (1.0 + x), 0.5 * w))
        .collect();
    let mut acc = vec![[0.0; 3]; sh_count(bands)];
    for t in 0..grid.len() {
        // The texel's nodes as (direction, weight).
        let mut points = Vec::new();
        match grid {
            Grid::Equirect { width, height } => {
                let (i, j) = (t % width, t / width);
                let (dt, dp) = (PI / height as f64, 2.0 * PI / width as f64);
                for &(a, wa) in &nodes {
                    for &(b, wb) in &nodes {
                        let theta = (j as f64 + a) * dt;
                        let phi = -PI + (i as f64 + b) * dp;
                        let d = DVec3::new(
                            theta.sin() * phi.cos(),
                            theta.cos(),
                            theta.sin() * phi.sin(),
                        );
                        points.push((d, wa * wb * dt * dp * theta.sin()));
                    }
                }
            }
            Grid::Cube { size } => {
                let face = Face::ALL[t / (size * size)];
                let (i, j) = (t % size, (t / size) % size);
                let h = 2.0 / size as f64;
                for &(a, wa) in &nodes {
                    for &(b, wb) in &nodes {
                        let (u, v) = (-1.0 + (i as f64 + a) * h, -1.0 + (j as f64 + b) * h);
                        let r2: f64 = 1.0 + u * u + v * v;
                        points.push((face.point_dir(u, v), wa * wb * h * h / r2.powf(1.5)));
                    }
                }
            }
        }
        for (d, w) in points {
            let y = sh_eval(bands, d);
            for (a, yi) in acc.iter_mut().zip(&y) {
                for (a, &l) in a.iter_mut().zip(&map.texels()[t]) {
                    *a += l as f64 * yi * w;
                }
            }
        }
    }
    acc
}

/// A map with random values in [0, 1), deterministic (SplitMix64).
fn random_map(grid: Grid, seed: u64) -> EnvMap {
    let mut state = seed;
    let mut next = move || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let texels = (0..grid.len())
        .map(|_| [0; 3].map(|_| next() as f32))
        .collect();
    EnvMap::new(grid, texels).unwrap()
}

#[test]
fn fast_projection_matches_its_slow_twin() {
    for grid in [Grid::equirect(24), Grid::Cube { size: 9 }] {
        let map = random_map(grid, 7);
        let bands = 13;
        let fast = sh_project(&map, bands);
        let slow = project_slowly(&map, bands);
        // The equirect path is exact to rounding; the cube's rule
        // (10 nodes per axis here) to its bound, 1e-10 of a texel.
        let tol = match grid {
            Grid::Equirect { .. } => 1e-12,
            Grid::Cube { .. } => 1e-9,
        };
        for (i, (f, s)) in fast.coefficients.iter().zip(&slow).enumerate() {
            for c in 0..3 {
                assert!((f[c] - s[c]).abs() < tol, "{grid:?} i = {i}: {f:?} {s:?}");
            }
        }
    }
}

#[test]
fn fast_reconstruction_matches_its_slow_twin() {
    let bands = 17;
    let mut state = 3u64;
    let coefficients = (0..sh_count(bands))
        .map(|_| {
            [0; 3].map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
        })
        .collect();
    let c = ShCoefficients {
        bands,
        coefficients,
    };
    // A cube side that is not a multiple of the lanes.
    for grid in [Grid::equirect(20), Grid::Cube { size: 11 }] {
        let fast = reconstruct(&c, grid, &NoProgress);
        for t in 0..grid.len() {
            let y = sh_eval(bands, grid.texel_dir(t));
            for ch in 0..3 {
                let want: f64 = c.coefficients.iter().zip(&y).map(|(a, b)| a[ch] * b).sum();
                let got = fast.texels()[t][ch] as f64;
                assert!(
                    (got - want).abs() < 1e-5 * (1.0 + want.abs()),
                    "{grid:?} {t}: {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn constant_map_projects_to_the_first_coefficient() {
    // White furnace: int c Y_00 dw = c sqrt(4 pi) and int c Y_lm dw = 0
    // for l > 0 (orthogonality to Y_00). The exact texel integrals
    // give both from any grid: on an equirect grid the columns'
    // sinc(m dphi / 2) vanishes for every multiple m of W and the
    // centre sums of cos / sin (m phi) for the others, so m != 0 is 0
    // to rounding; for m = 0 the rows' polar integrals add up to
    // int_0^pi Q_l^0 sin theta dtheta = 0. On cube grids the per-texel
    // rule leaves its tolerance; L_00 is exact there by the weights'
    // scaling. (The centre rule left c pi h^2 K_l / 6 in every even
    // L_l0 of an equirect map, 7.5e-4 c at l = 34 from 256 x 128, and
    // 4.1e-4 c at l = 4 from a 64 cube.)
    let c = 0.7f32 as f64;
    let largest_other = |p: &ShCoefficients| {
        p.coefficients[1..]
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            / c
    };
    for bands in [35, 100] {
        for h_rows in [2, 3, 64, 500] {
            let map = EnvMap::constant(Grid::equirect(h_rows), [c as f32; 3]);
            let p = sh_project(&map, bands);
            let l00 = p.get(0, 0)[0];
            assert!((l00 - c * (4.0 * PI).sqrt()).abs() < 1e-13, "{l00}");
            let other = largest_other(&p);
            eprintln!("equirect {h_rows} rows, {bands} bands: largest other {other:.1e} c");
            assert!(other < 5e-14, "equirect {h_rows}, {bands} bands: {other:e}");
        }
    }
    // Cubes: measured 6e-8 (side 1), 1e-10 (3), 2e-12 (16), 9e-10 (64).
    for size in [1, 3, 16, 64] {
        let map = EnvMap::constant(Grid::Cube { size }, [c as f32; 3]);
        let p = sh_project(&map, 35);
        assert!((p.get(0, 0)[0] - c * (4.0 * PI).sqrt()).abs() < 1e-13);
        let other = largest_other(&p);
        eprintln!("cube {size}, 35 bands: largest other {other:.1e} c");
        assert!(other < 2e-7, "cube {size}: {other:e}");
    }
}

#[test]
fn cube_rule_has_converged() {
    // The chosen nodes against a rule of 4 more per axis, on random
    // maps (a bright texel has no neighbours to cancel its error):
    // the coefficients agree to 1e-6 of the largest, and the centre
    // rule (1 node) would not (it misses by 1e-3 and more).
    for (size, bands) in [(1, 35), (3, 35), (16, 35), (16, 100), (40, 35)] {
        let grid = Grid::Cube { size };
        let map = random_map(grid, 5);
        let n = cube_nodes(grid, bands);
        let chosen = sh_project(&map, bands);
        let finer = sh_project_with(&map, bands, n + 4);
        let centre = sh_project_with(&map, bands, 1);
        let scale = finer
            .coefficients
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = |p: &ShCoefficients| {
            p.coefficients
                .iter()
                .flatten()
                .zip(finer.coefficients.iter().flatten())
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                / scale
        };
        let (got, old) = (diff(&chosen), diff(&centre));
        eprintln!("cube {size}, {bands} bands, {n} nodes: {got:.1e} (centre rule {old:.1e})");
        assert!(got < 1e-6, "cube {size}, {bands} bands, {n} nodes: {got:e}");
        assert!(old > 1e-3, "cube {size}: {old:e}");
    }
}

#[test]
fn fewer_bands_are_a_prefix() {
    // Coefficient i is the map's integral of Y_i, whatever else is
    // projected, and i = l (l + 1) + m orders them by band: the first
    // b^2 coefficients on B > b bands are the projection on b bands.
    // With the same nodes, bit for bit: each coefficient's recurrence
    // (in l for its m), lane sums and block order do not depend on B.
    let largest = |p: &ShCoefficients| {
        p.coefficients
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()))
    };
    let worst = |a: &ShCoefficients, b: &ShCoefficients| {
        assert_eq!(a.coefficients.len(), b.coefficients.len());
        a.coefficients
            .iter()
            .flatten()
            .zip(b.coefficients.iter().flatten())
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / largest(b).max(1e-300)
    };
    let cube = random_map(Grid::Cube { size: 9 }, 11);
    let big = sh_project_with(&cube, 13, 4);
    for b in [0, 1, 2, 5, 12, 13] {
        assert_eq!(
            big.prefix(b),
            sh_project_with(&cube, b, 4),
            "cube, {b} bands"
        );
    }
    // Equirect rows take the polar rule their top band needs (more
    // nodes for more bands, each within 1e-15 of the row's share), so
    // there the prefix agrees to rounding, not bit for bit.
    let equirect = random_map(Grid::equirect(24), 11);
    let big = sh_project(&equirect, 35);
    let row_nodes = |b: usize| ShPolarIntegral::new(ShPolar::new(b), PI / 24.0).nodes();
    for b in [1, 2, 5, 12, 34] {
        let small = sh_project(&equirect, b);
        let got = worst(&big.prefix(b), &small);
        let nodes = (row_nodes(b), row_nodes(35));
        eprintln!("equirect 48 x 24, {b} of 35 bands, row nodes {nodes:?}: {got:.1e}");
        assert!(got < 1e-12, "equirect, {b} bands: {got:e}");
        if nodes.0 == nodes.1 {
            assert_eq!(big.prefix(b), small, "equirect, {b} bands");
        }
    }
    assert_ne!(row_nodes(1), row_nodes(35));
    // Cubes take the nodes their top band needs: a 64 cube 3 per axis
    // on 35 bands and 2 on 12, so the prefix agrees to the rule's
    // tolerance (as in cube_rule_has_converged).
    let cube = random_map(Grid::Cube { size: 64 }, 13);
    let big = sh_project(&cube, 35);
    for b in [1, 5, 12, 30] {
        let nodes = (cube_nodes(cube.grid(), b), cube_nodes(cube.grid(), 35));
        let got = worst(&big.prefix(b), &sh_project(&cube, b));
        eprintln!("cube 64, {b} of 35 bands, nodes {nodes:?}: {got:.1e}");
        assert!(got < 1e-6, "cube 64, {b} bands: {got:e}");
        if nodes.0 == nodes.1 {
            assert_eq!(big.prefix(b), sh_project(&cube, b), "cube 64, {b} bands");
        }
    }
    assert_eq!(cube_nodes(cube.grid(), 30), 3);
    assert_eq!(cube_nodes(cube.grid(), 12), 2);
    assert_eq!(cube_nodes(cube.grid(), 35), 3);
}

#[test]
fn cube_texels_take_at_least_two_nodes() {
    // The Gauss bound alone allows the centre rule for up to 6 bands
    // from a 256 cube (x^2 / 24 <= 1e-4 for x = 2 B / N); its bias
    // left a constant map's L_40 at 2.6e-5 c and the furnace 1.1e-5
    // off. Two nodes keep both at the other sizes' level.
    let grid = Grid::Cube { size: 256 };
    let c = 0.7f32 as f64;
    let map = EnvMap::constant(grid, [c as f32; 3]);
    for bands in [5, 6] {
        assert_eq!(cube_nodes(grid, bands), CUBE_MIN_NODES);
        let p = sh_project(&map, bands);
        let other = p.coefficients[1..]
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            / c;
        assert!(other < 2e-7, "{bands} bands: {other:e}");
        let options = ShOptions {
            bands,
            window: ShWindow::None,
        };
        for lobe in [Lobe::Irradiance, Lobe::Phong { shininess: 20.0 }] {
            let out = filter(&p, lobe, Grid::Cube { size: 8 }, &options, &NoProgress);
            for t in out.texels() {
                assert!((t[0] as f64 / c - 1.0).abs() < 1e-6, "{bands}: {t:?}");
            }
        }
    }
}

#[test]
fn zero_and_one_bands() {
    // No bands: the empty series, a black map. One band: the mean,
    // L_00 Y_00 = (1 / 4 pi) sum_t L_t dw_t, for every lobe.
    let map = random_map(Grid::equirect(16), 2);
    let mean: [f64; 3] = [0, 1, 2].map(|c| {
        (0..map.grid().len())
            .map(|t| map.texels()[t][c] as f64 * map.grid().texel_solid_angle(t))
            .sum::<f64>()
            / (4.0 * PI)
    });
    let lobe = Lobe::Phong { shininess: 3.0 };
    for grid in [Grid::equirect(4), Grid::Cube { size: 3 }] {
        let zero = ShOptions {
            bands: 0,
            window: ShWindow::Hann,
        };
        let black = filter(&sh_project(&map, 0), lobe, grid, &zero, &NoProgress);
        assert!(black.texels().iter().flatten().all(|&v| v == 0.0));
        let one = ShOptions { bands: 1, ..zero };
        let flat = filter(&sh_project(&map, 1), lobe, grid, &one, &NoProgress);
        for texel in flat.texels() {
            for c in 0..3 {
                assert!(
                    (texel[c] as f64 - mean[c]).abs() < 1e-6,
                    "{texel:?} {mean:?}"
                );
            }
        }
    }
}

#[test]
fn the_json_form_names_the_convention() {
    let map = EnvMap::constant(Grid::equirect(8), [1.0, 2.0, 3.0]);
    let v = sh_project(&map, 2).to_json();
    assert_eq!(v["bands"], 2);
    assert_eq!(v["coefficients"].as_array().unwrap().len(), 4);
    assert!((v["coefficients"][0][1].as_f64().unwrap() - 2.0 * (4.0 * PI).sqrt()).abs() < 1e-9);
    assert!(v["basis"]
        .as_str()
        .unwrap()
        .contains("without Condon-Shortley"));
    assert_eq!(v["frame"], "CONVENTIONS.md world axes");
}
