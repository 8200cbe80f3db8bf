//! The sun as a light (issue 25): found, measured and taken out of
//! synthetic probes whose sun is known on paper, and of the real probes.
//!
//! A synthetic probe is a smooth sky `L(d) = (1 + 0.3 d.y, 0.8 + 0.2 d.y,
//! 0.6 + 0.4 d.y)` plus a disc of radiance `Ls` and angular radius `a`
//! around a direction `s`, each texel near the disc averaged over 24 x 24
//! points of it, each weighted by the solid angle it stands for (the
//! disc's partial coverage), so its irradiance at
//! normal incidence is `E = Ls 2 pi (1 - cos a)` on paper, up to that
//! supersampling.

use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::sun::{fill, find, luminance};

const SKY: [[f64; 2]; 3] = [[1.0, 0.3], [0.8, 0.2], [0.6, 0.4]];
const LS: [f64; 3] = [4.0e4, 3.6e4, 3.0e4];

fn sky(d: DVec3) -> [f64; 3] {
    SKY.map(|[a, b]| a + b * d.y)
}

/// The synthetic probe (module doc) on `grid`.
fn probe(grid: Grid, s: DVec3, radius_deg: f64) -> EnvMap {
    let cos_a = radius_deg.to_radians().cos();
    let reach = (radius_deg.to_radians() + 2.0 * grid.texel_angle()).cos();
    const N: usize = 24;
    let texels = (0..grid.len())
        .map(|k| {
            let d = grid.texel_dir(k);
            let mut v = sky(d);
            if d.dot(s) > reach {
                // Each point weighted by the solid angle it stands for:
                // `cos(latitude)` on an equirect grid, `(d . n)^3` on a
                // cube face of normal `n` (the face plane's `1 / |p|^3`).
                let (mut inside, mut all) = (0.0, 0.0);
                for a in 0..N {
                    for b in 0..N {
                        let p = grid.texel_point_dir(
                            k,
                            (a as f64 + 0.5) / N as f64,
                            (b as f64 + 0.5) / N as f64,
                        );
                        let w = match grid {
                            Grid::Equirect { .. } => (1.0 - p.y * p.y).sqrt(),
                            Grid::Cube { .. } => p.abs().max_element().powi(3),
                        };
                        all += w;
                        if p.dot(s) >= cos_a {
                            inside += w;
                        }
                    }
                }
                let c = inside / all;
                for ch in 0..3 {
                    v[ch] += c * LS[ch];
                }
            }
            v.map(|x| x as f32)
        })
        .collect();
    EnvMap::new(grid, texels).unwrap()
}

fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.normalize()
        .dot(b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// `sum L dw` over the map, per channel.
fn energy(map: &EnvMap) -> [f64; 3] {
    let g = map.grid();
    let mut e = [0.0; 3];
    for (k, t) in map.texels().iter().enumerate() {
        let w = g.texel_solid_angle(k);
        for c in 0..3 {
            e[c] += t[c] as f64 * w;
        }
    }
    e
}

#[test]
fn a_disc_sun_is_found_measured_and_taken_out_exactly() {
    let seam = {
        // The equirect seam: u = 0, where azimuth wraps (CONVENTIONS: u = 0
        // at -X... read from the grid itself: the first column's centre).
        let g = Grid::equirect(128);
        let d = g.texel_dir(40 * 256);
        DVec3::new(d.x, 0.3, d.z).normalize()
    };
    let cases = [
        (
            "equirect 256, 2 deg, on the seam",
            Grid::equirect(128),
            seam,
            2.0,
        ),
        (
            "equirect 1024, 0.27 deg, near the zenith",
            Grid::equirect(512),
            DVec3::new(0.05, 1.0, 0.08),
            0.27,
        ),
        (
            "cube 64, 1 deg, on a face corner",
            Grid::Cube { size: 64 },
            DVec3::new(1.0, 1.0, -1.0),
            1.0,
        ),
        (
            "cube 256, 0.5 deg, low",
            Grid::Cube { size: 256 },
            DVec3::new(0.3, 0.2, 1.0),
            0.5,
        ),
        (
            "equirect 4096, 0.5 deg, at 30 deg",
            Grid::equirect(2048),
            DVec3::new(0.7, 0.5, -0.5),
            0.5,
        ),
    ];
    for (name, grid, s, radius) in cases {
        let s = s.normalize();
        let map = probe(grid, s, radius);
        let region = find::find(&map, find::DEFAULT_THRESHOLD)
            .unwrap_or_else(|e| panic!("{name}: {}", e.describe()));
        let removed = fill::remove(map.clone(), &region);
        let sun = removed.sun;
        let texel_deg = grid.texel_angle().to_degrees();
        let omega = 2.0 * std::f64::consts::PI * (1.0 - radius.to_radians().cos());
        let dir_err = angle_deg(sun.dir(), s);
        println!(
            "{name}: direction {dir_err:.4} deg off, radius {:.3} deg (true {radius}), E {:?} (paper {:?}), {} texels",
            sun.angular_radius_deg,
            sun.irradiance,
            LS.map(|l| l * omega),
            sun.texels
        );
        assert!(
            dir_err <= (0.05f64).max(0.1 * texel_deg),
            "{name}: direction {dir_err} deg off"
        );
        for (c, (e, l)) in sun.irradiance.iter().zip(LS).enumerate() {
            let paper = l * omega;
            assert!(
                (e / paper - 1.0).abs() <= 0.005,
                "{name}: E[{c}] {e} against {paper}"
            );
        }
        let r_err = (sun.angular_radius_deg - radius).abs();
        assert!(
            r_err <= (0.1 * radius).max(texel_deg),
            "{name}: radius {}",
            sun.angular_radius_deg
        );
        // Energy: input minus residual is the light, to rounding.
        let (a, b) = (energy(&map), energy(&removed.residual));
        for c in 0..3 {
            let taken = a[c] - b[c];
            assert!(
                (taken - sun.irradiance[c]).abs() <= 1e-6 * sun.irradiance[c],
                "{name}: {taken} against {}",
                sun.irradiance[c]
            );
        }
        // Only the region changes, and the fill is never above the level:
        // a texel the disc covers too little to pass it stays as it was,
        // and the ring it gives the fill is below the level too.
        let inside: std::collections::HashSet<usize> = region.texels.iter().copied().collect();
        for k in 0..grid.len() {
            let (before, after) = (map.texels()[k], removed.residual.texels()[k]);
            if !inside.contains(&k) {
                assert_eq!(
                    before, after,
                    "{name}: texel {k} outside the region changed"
                );
            } else {
                let y = luminance(after.map(f64::from));
                assert!(
                    y <= region.level,
                    "{name}: filled {y} above the level {}",
                    region.level
                );
            }
        }
    }
}

#[test]
fn skies_without_a_sun_have_none() {
    // An overcast sky: smooth, its brightest texel under twice the rest.
    let overcast = EnvMap::from_fn(Grid::equirect(64), |d| sky(d).map(|x| x as f32));
    assert!(matches!(
        find::find(&overcast, 0.5),
        Err(find::NoSun::Dim { .. })
    ));
    // A window: a bright 20-degree patch, far wider than a sun.
    let axis = DVec3::new(0.0, 0.2, -1.0).normalize();
    let window = EnvMap::from_fn(Grid::equirect(128), |d| {
        let v = if d.dot(axis) > 20f64.to_radians().cos() {
            500.0
        } else {
            0.0
        };
        sky(d).map(|x| (x + v) as f32)
    });
    assert!(matches!(
        find::find(&window, 0.5),
        Err(find::NoSun::Wide { .. })
    ));
    assert!(matches!(
        find::find(&EnvMap::constant(Grid::equirect(8), [0.0; 3]), 0.5),
        Err(find::NoSun::Black)
    ));
}

/// The real probes the issue names: a sun in `venice_sunset` (bundled),
/// `rooitou_park`, `esplanade`, `sky` and `park`; none in
/// `potsdamer_platz`, `lebombo`, `pisa`, `uffizi` and `wells`. Where one
/// is found, no residual texel within 5 degrees of it is above the level.
#[test]
fn the_real_probes_suns_are_found_and_only_theirs() {
    let check_found = |name: &str, map: &EnvMap| {
        let region = find::find(map, find::DEFAULT_THRESHOLD)
            .unwrap_or_else(|e| panic!("{name}: {}", e.describe()));
        let removed = fill::remove(map.clone(), &region);
        let d = removed.sun.dir();
        let near = find::luminances(&removed.residual)
            .iter()
            .enumerate()
            .filter(|&(k, &y)| {
                y > region.level && map.grid().texel_dir(k).dot(d) > 5f64.to_radians().cos()
            })
            .count();
        println!(
            "{name}: sun of {} texels, radius {:.2} deg, E {:?}",
            removed.sun.texels, removed.sun.angular_radius_deg, removed.sun.irradiance
        );
        assert_eq!(near, 0, "{name}");
    };
    check_found(
        "venice_sunset_1k",
        &crate::common::read_probe("samples/venice_sunset_1k.hdr"),
    );
    let read = |relative: &str| {
        crate::common::shared_data("the_real_probes_suns_are_found_and_only_theirs", relative)
            .map(|p| lightprobe::io::read_map(&p, &lightprobe::io::ReadOptions::default()).unwrap())
    };
    for name in [
        "probes/polyhaven_1k/rooitou_park_1k.hdr",
        "probes/pmndrs_512/esplanade.exr",
        "probes/pmndrs_512/sky.exr",
        "probes/pmndrs_512/park.exr",
    ] {
        if let Some(map) = read(name) {
            check_found(name, &map);
        }
    }
    for name in [
        "probes/polyhaven_1k/potsdamer_platz_1k.hdr",
        "probes/polyhaven_1k/lebombo_1k.hdr",
        "probes/probulator_256/pisa.hdr",
        "probes/probulator_256/uffizi.hdr",
        "probes/probulator_256/wells.hdr",
    ] {
        if let Some(map) = read(name) {
            let found = find::find(&map, find::DEFAULT_THRESHOLD);
            assert!(
                found.is_err(),
                "{name}: a sun of {} texels",
                found.unwrap().texels.len()
            );
        }
    }
}

/// The split is consistent: the irradiance map of the residual plus the
/// sun's `E max(n . l, 0) / pi` (the map holds irradiance over pi, as
/// CONVENTIONS' irradiance maps do) is the probe's own irradiance map,
/// within 0.5 % relative RMSE (solid-angle weighted, as `compare`
/// computes it): on the bundled probe (a sun on the horizon) and on a
/// synthetic one with a high 1-degree sun. The point light stands for a
/// disc of half a degree or one: `cos` over it varies by under 1e-4.
#[test]
fn the_residual_s_irradiance_plus_the_sun_is_the_probe_s() {
    use lightprobe::prefilter::{Bounds, Lobe};
    let synthetic = probe(
        Grid::equirect(128),
        DVec3::new(0.2, 0.9, 0.3).normalize(),
        1.0,
    );
    let bundled = crate::common::read_probe("samples/venice_sunset_1k.hdr");
    for (name, map) in [
        ("synthetic, high sun", synthetic),
        ("venice_sunset_1k", bundled),
    ] {
        let region = find::find(&map, find::DEFAULT_THRESHOLD).unwrap();
        let removed = fill::remove(map.clone(), &region);
        let grid = Grid::equirect(16);
        let full = crate::common::accurate(&map, Lobe::Irradiance, grid, Bounds::Off);
        let residual =
            crate::common::accurate(&removed.residual, Lobe::Irradiance, grid, Bounds::Off);
        let (l, e) = (removed.sun.dir(), removed.sun.irradiance);
        let split: Vec<[f32; 3]> = (0..grid.len())
            .map(|k| {
                let c = grid.texel_dir(k).dot(l).max(0.0) / std::f64::consts::PI;
                std::array::from_fn(|ch| (residual.texels()[k][ch] as f64 + e[ch] * c) as f32)
            })
            .collect();
        let split = EnvMap::new(grid, split).unwrap();
        let m = lightprobe::envmap::metric::compare_maps(&full, &split);
        println!(
            "{name}: split irradiance rel RMSE {:.2e}",
            m.pooled.rel_rmse
        );
        assert!(m.pooled.rel_rmse < 0.005, "{name}: {}", m.pooled.rel_rmse);
        // Without the sun's term it would be off by the sun's share.
        let m = lightprobe::envmap::metric::compare_maps(&full, &residual);
        assert!(
            m.pooled.rel_rmse > 0.02,
            "{name}: the sun carries {}",
            m.pooled.rel_rmse
        );
    }
}

/// The fill keeps the input's precision (`fill`'s rules): the synthetic
/// probe rounded to halves gives a residual of halves (by the `half`
/// crate's round trip, not the library's test), each filled value at
/// most the input's; nudge one texel far from the sun off the halves and
/// the residual is float32, its fill no longer rounded.
#[test]
fn the_fill_is_rounded_to_halves_only_when_the_input_is_halves() {
    use exr::prelude::f16;
    let is_half = |v: f32| f16::from_f32(v).to_f32().to_bits() == v.to_bits();
    let s = DVec3::new(0.3, 0.8, -0.5).normalize();
    let float = probe(Grid::equirect(128), s, 1.0);
    let halves = EnvMap::new(
        float.grid(),
        float
            .texels()
            .iter()
            .map(|t| t.map(|v| f16::from_f32(v).to_f32()))
            .collect(),
    )
    .unwrap();
    let region = find::find(&halves, find::DEFAULT_THRESHOLD).unwrap();
    let removed = fill::remove(halves.clone(), &region);
    assert!(removed.half);
    let mut filled = 0;
    for (k, (a, b)) in halves
        .texels()
        .iter()
        .zip(removed.residual.texels())
        .enumerate()
    {
        assert!(b.iter().all(|&v| is_half(v)), "texel {k}: {b:?}");
        for c in 0..3 {
            assert!(b[c] <= a[c], "texel {k}: {b:?} above the input's {a:?}");
        }
        filled += usize::from(a != b);
    }
    assert_eq!(filled, region.texels.len());
    // One value that is no half, opposite the sun: the same region, its
    // fill as the f32 harmonic solution leaves it.
    let mut nudged = halves.clone();
    let far = (0..nudged.grid().len())
        .min_by(|&i, &j| {
            let g = nudged.grid();
            g.texel_dir(i).dot(s).total_cmp(&g.texel_dir(j).dot(s))
        })
        .unwrap();
    nudged.texels_mut()[far][1] = f32::from_bits(nudged.texels()[far][1].to_bits() + 1);
    let region = find::find(&nudged, find::DEFAULT_THRESHOLD).unwrap();
    let removed = fill::remove(nudged, &region);
    assert!(!removed.half);
    let not_halves = region
        .texels
        .iter()
        .filter(|&&k| !removed.residual.texels()[k].iter().all(|&v| is_half(v)))
        .count();
    println!(
        "{} filled texels, {not_halves} of them not halves when the input is float32",
        region.texels.len()
    );
    assert!(not_halves > region.texels.len() / 2, "{not_halves}");
}
