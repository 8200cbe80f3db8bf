//! `--sh-export three,filament,babylon,unity`: each engine's file, put through
//! that engine's own reconstruction (written out below from its source or
//! documentation, not from ours), gives the engine's irradiance of a known
//! 3-band field on a set of normals, in the engine's axes (issue 26's
//! table: three.js and Filament `(x, y, z)`, Babylon.js and Unity `(-x, y,
//! z)`); the same
//! file flipped in x or in y does not.
//!
//! The reference is the field's irradiance as the map stores it: the map
//! is piecewise constant, so its band-0..2 part is fixed by its moments
//! `M0 = int L`, `M1 = int L d`, `M2 = int L d d^T`, each texel's integral
//! done here in closed form over its `theta` and `phi` ranges
//! (CONVENTIONS section 2). Writing the band-2 part as `d^T Q d` with `Q`
//! traceless, `int d d^T = (4 pi / 3) 1` and `int (d^T Q d) d d^T = (8 pi /
//! 15) Q` give `L_012(d) = M0 / 4 pi + (3 / 4 pi) M1 . d + (15 / 8 pi) d^T
//! T d`, `T = M2 - tr(M2) / 3`; the clamped cosine over pi scales the
//! bands by 1, 2/3, 1/4, so `I(n) = M0 / 4 pi + M1 . n / 2 pi + (15 / 32
//! pi) n^T T n` (the cosine-weighted mean of radiance, CONVENTIONS
//! section 4).

use super::sh_three::three_irradiance;
use crate::common::{assert_usage_error, prefilter, run_prefilter_ok, s, tempdir};
use glam::{DMat3, DVec3};
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{write_map, Manifest, WriteOptions};
use std::f64::consts::PI;
use std::path::Path;

/// Nine RGB coefficients in an engine's order.
type Coefficients = [[f64; 3]; 9];

/// An engine's reconstruction: its irradiance at a normal in its axes.
type Engine = fn(&Coefficients, DVec3) -> [f64; 3];

/// The 27 numbers of `dir/name`.
fn numbers(dir: &Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join(name)).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let flat: Vec<f64> = json["coefficients"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(flat.len(), 27, "{name}");
    flat
}

/// Nine RGB triples from 27 numbers stored triple after triple (three.js,
/// Filament).
fn triples(flat: &[f64]) -> [[f64; 3]; 9] {
    std::array::from_fn(|i| [flat[3 * i], flat[3 * i + 1], flat[3 * i + 2]])
}

/// Nine RGB triples from `SphericalHarmonicsL2`'s channel-major floats
/// (`sh[rgb, i]` at `9 rgb + i`, the Unity manual's layout).
fn unity_triples(flat: &[f64]) -> [[f64; 3]; 9] {
    std::array::from_fn(|i| [flat[i], flat[9 + i], flat[18 + i]])
}

/// Filament's shader sum `Irradiance_SphericalHarmonics` (and cmgen's
/// `renderPreScaledSH3Bands`, libs/ibl/src/CubemapSH.cpp) on pre-scaled
/// coefficients: `I(n)`, the 1/pi folded in.
fn filament_irradiance(sh: &[[f64; 3]; 9], n: DVec3) -> [f64; 3] {
    let (x, y, z) = (n.x, n.y, n.z);
    let basis = [
        1.0,
        y,
        z,
        x,
        y * x,
        y * z,
        3.0 * z * z - 1.0,
        z * x,
        x * x - y * y,
    ];
    std::array::from_fn(|ch| (0..9).map(|i| sh[i][ch] * basis[i]).sum())
}

/// Sloan's "Stupid Spherical Harmonics (SH) Tricks", Appendix A10 (the
/// reconstruction the Unity manual's "Light Probes: technical
/// information" page names): `I(n)`.
fn unity_irradiance(sh: &[[f64; 3]; 9], n: DVec3) -> [f64; 3] {
    let sqrt_pi = PI.sqrt();
    let c0 = 1.0 / (2.0 * sqrt_pi);
    let c1 = 3f64.sqrt() / (3.0 * sqrt_pi);
    let c2 = 15f64.sqrt() / (8.0 * sqrt_pi);
    let c3 = 5f64.sqrt() / (16.0 * sqrt_pi);
    let c4 = 0.5 * c2;
    let (x, y, z) = (n.x, n.y, n.z);
    std::array::from_fn(|ch| {
        let s = |i: usize| sh[i][ch];
        let a = [-c1 * s(3), -c1 * s(1), c1 * s(2), c0 * s(0) - c3 * s(6)];
        let b = [c2 * s(4), -c2 * s(5), 3.0 * c3 * s(6), -c2 * s(7)];
        let x1 = a[0] * x + a[1] * y + a[2] * z + a[3];
        let x2 = b[0] * x * y + b[1] * y * z + b[2] * z * z + b[3] * z * x;
        let x3 = c4 * s(8) * (x * x - y * y);
        x1 + x2 + x3
    })
}

/// Babylon.js's default PBR irradiance from the `.env` form of its
/// `SphericalPolynomial` (x, y, z, xx, yy, zz, yz, zx, xy): the PBR
/// material's `SPHERICAL_HARMONICS` path (on by default,
/// `PBRBRDFConfiguration.DEFAULT_USE_SPHERICAL_HARMONICS`) takes
/// `polynomial.preScaledHarmonics`, that is `SphericalHarmonics
/// .FromPolynomial` (its six-digit constants, then times pi), then
/// `preScaleForRendering` (times `SH3ylmBasisConstants`), summed by
/// `computeEnvironmentIrradiance` in `harmonicsFunctions.fx`
/// (BabylonJS/Babylon.js, `packages/dev/core/src/Maths/sphericalPolynomial.pure.ts`
/// and `Shaders/ShadersInclude/harmonicsFunctions.fx`): `I(n)`, Babylon's
/// "Lambertian radiance".
fn babylon_irradiance(p: &[[f64; 3]; 9], n: DVec3) -> [f64; 3] {
    let basis_constants = super::sh_babylon::basis_constants();
    let (nx, ny, nz) = (n.x, n.y, n.z);
    std::array::from_fn(|ch| {
        let [x, y, z, xx, yy, zz, yz, zx, xy] = std::array::from_fn::<f64, 9, _>(|i| p[i][ch]);
        // FromPolynomial, l00 .. l22, with its four sign flips.
        let l = [
            xx * 0.376127 + yy * 0.376127 + zz * 0.376126,
            -(y * 0.977204),
            z * 0.977204,
            -(x * 0.977204),
            xy * 1.16538,
            -(yz * 1.16538),
            zz * 1.34567 - xx * 0.672834 - yy * 0.672834,
            -(zx * 1.16538),
            xx * 1.16538 - yy * 1.16538,
        ];
        let s: [f64; 9] = std::array::from_fn(|i| l[i] * PI * basis_constants[i]);
        s[0] + s[1] * ny
            + s[2] * nz
            + s[3] * nx
            + s[4] * (ny * nx)
            + s[5] * (ny * nz)
            + s[6] * (3.0 * nz * nz - 1.0)
            + s[7] * (nz * nx)
            + s[8] * (nx * nx - ny * ny)
    })
}

/// The test's field: a different polynomial of degree 2 per channel,
/// every term present (so that flips in x and in y change it), positive.
pub(super) fn field(d: DVec3) -> [f32; 3] {
    let (x, y, z) = (d.x, d.y, d.z);
    [
        2.0 + 0.6 * x - 0.4 * y + 0.3 * z + 0.5 * x * y - 0.3 * y * z + 0.4 * z * x + 0.3 * x * x
            - 0.2 * y * y,
        1.5 - 0.5 * x + 0.7 * y - 0.2 * z - 0.4 * x * y + 0.2 * y * z - 0.3 * z * x + 0.4 * z * z,
        3.0 + 0.2 * x + 0.3 * y + 0.8 * z + 0.6 * x * y + 0.5 * y * z + 0.1 * z * x - 0.5 * x * x
            + 0.2 * y * y,
    ]
    .map(|v| v as f32)
}

/// `I(n)` of the stored map, per channel, from its exact moments (module
/// doc).
struct Reference {
    m0: [f64; 3],
    m1: [DVec3; 3],
    t: [DMat3; 3],
}

impl Reference {
    fn new(map: &EnvMap) -> Reference {
        let Grid::Equirect { width, height } = map.grid() else {
            panic!("an equirect map")
        };
        let mut m0 = [0.0; 3];
        let mut m1 = [DVec3::ZERO; 3];
        let mut m2 = [DMat3::ZERO; 3];
        for j in 0..height {
            let (t0, t1) = (
                PI * j as f64 / height as f64,
                PI * (j + 1) as f64 / height as f64,
            );
            let (u0, u1) = (t0.cos(), t1.cos());
            let (s0, s1) = (t0.sin(), t1.sin());
            // int f sin(theta) dtheta over the row, u = cos(theta).
            let th_1 = u0 - u1;
            let th_cos = (u0 * u0 - u1 * u1) / 2.0;
            let th_cos2 = (u0.powi(3) - u1.powi(3)) / 3.0;
            let th_sin = (t1 - t0) / 2.0 - ((2.0 * t1).sin() - (2.0 * t0).sin()) / 4.0;
            let th_sin2 = th_1 - th_cos2;
            let th_sin_cos = (s1.powi(3) - s0.powi(3)) / 3.0;
            for i in 0..width {
                let p0 = 2.0 * PI * (i as f64 / width as f64 - 0.5);
                let p1 = 2.0 * PI * ((i + 1) as f64 / width as f64 - 0.5);
                let ph_1 = p1 - p0;
                let ph_c = p1.sin() - p0.sin();
                let ph_s = p0.cos() - p1.cos();
                let ph_cc = ph_1 / 2.0 + ((2.0 * p1).sin() - (2.0 * p0).sin()) / 4.0;
                let ph_ss = ph_1 - ph_cc;
                let ph_sc = (p1.sin().powi(2) - p0.sin().powi(2)) / 2.0;
                // d = (sin t cos p, cos t, sin t sin p), dw = sin t dt dp.
                let w = th_1 * ph_1;
                let first = DVec3::new(th_sin * ph_c, th_cos * ph_1, th_sin * ph_s);
                let (xx, yy, zz) = (th_sin2 * ph_cc, th_cos2 * ph_1, th_sin2 * ph_ss);
                let (xy, yz, zx) = (th_sin_cos * ph_c, th_sin_cos * ph_s, th_sin2 * ph_sc);
                let second = DMat3::from_cols(
                    DVec3::new(xx, xy, zx),
                    DVec3::new(xy, yy, yz),
                    DVec3::new(zx, yz, zz),
                );
                let texel = map.texels()[j * width + i];
                for ch in 0..3 {
                    let v = texel[ch] as f64;
                    m0[ch] += v * w;
                    m1[ch] += v * first;
                    m2[ch] += v * second;
                }
            }
        }
        let t = m2.map(|m| {
            let trace = m.x_axis.x + m.y_axis.y + m.z_axis.z;
            m - DMat3::from_diagonal(DVec3::splat(trace / 3.0))
        });
        Reference { m0, m1, t }
    }

    fn irradiance(&self, n: DVec3) -> [f64; 3] {
        std::array::from_fn(|ch| {
            self.m0[ch] / (4.0 * PI)
                + self.m1[ch].dot(n) / (2.0 * PI)
                + 15.0 / (32.0 * PI) * n.dot(self.t[ch] * n)
        })
    }
}

/// Normals spread over the sphere (a Fibonacci lattice).
fn normals() -> Vec<DVec3> {
    let count = 200;
    let golden = PI * (3.0 - 5f64.sqrt());
    (0..count)
        .map(|k| {
            let y = 1.0 - 2.0 * (k as f64 + 0.5) / count as f64;
            let r = (1.0 - y * y).sqrt();
            let a = golden * k as f64;
            DVec3::new(r * a.cos(), y, r * a.sin())
        })
        .collect()
}

/// The worst relative error of `engine(coefficients, axes * n)` against
/// `scale * I(n)` over the normals.
fn worst_error(
    reference: &Reference,
    c: &[[f64; 3]; 9],
    engine: Engine,
    axes: DVec3,
    scale: f64,
) -> f64 {
    let mut worst = 0.0f64;
    for n in normals() {
        let want = reference.irradiance(n);
        let got = engine(c, axes * n);
        for ch in 0..3 {
            let e = (got[ch] - scale * want[ch]).abs() / (scale * want[ch]).abs();
            worst = worst.max(e);
        }
    }
    worst
}

/// The file with the coefficients at `odd` negated: the same light in
/// the engine's axes flipped (the basis functions odd in that axis).
fn flipped(c: &[[f64; 3]; 9], odd: [usize; 3]) -> [[f64; 3]; 9] {
    let mut f = *c;
    for i in odd {
        f[i] = f[i].map(|v| -v);
    }
    f
}

#[test]
fn each_engines_reconstruction_of_its_file_is_its_irradiance() {
    let tmp = tempdir();
    let map = EnvMap::from_fn(Grid::equirect(32), field);
    let input = tmp.path().join("field.exr");
    write_map(&map, &input, &WriteOptions::default()).unwrap();
    let out = tmp.path().join("out");
    run_prefilter_ok(&[
        s(&input),
        "-o",
        s(&out),
        "--shininess",
        "1",
        "--size",
        "4",
        "--sh-export",
        "unity,babylon,filament,three",
        "-q",
    ]);
    let reference = Reference::new(&map);
    // In the SH engines' order (the same for three), the terms odd in x
    // are x, xy, zx (3, 4, 7) and those odd in y are y, xy, yz (1, 4, 5);
    // in Babylon's polynomial (x, y, z, xx, yy, zz, yz, zx, xy) they are
    // x, zx, xy (0, 7, 8) and y, yz, xy (1, 6, 8).
    let sh_odd = ([3, 4, 7], [1, 4, 5]);
    let polynomial_odd = ([0, 7, 8], [1, 6, 8]);
    let same = DVec3::ONE;
    let minus_x = DVec3::new(-1.0, 1.0, 1.0);
    // (file, coefficients, the engine's sum, its axes, its irradiance over
    // I, the terms odd in x and in y)
    type Row = (
        &'static str,
        Coefficients,
        Engine,
        DVec3,
        f64,
        ([usize; 3], [usize; 3]),
    );
    let engines: [Row; 4] = [
        (
            "three",
            triples(&numbers(&out, "sh_three.json")),
            three_irradiance,
            same,
            PI,
            sh_odd,
        ),
        (
            "filament",
            triples(&numbers(&out, "sh_filament.json")),
            filament_irradiance,
            same,
            1.0,
            sh_odd,
        ),
        (
            "babylon",
            triples(&numbers(&out, "sh_babylon.json")),
            babylon_irradiance,
            minus_x,
            1.0,
            polynomial_odd,
        ),
        (
            "unity",
            unity_triples(&numbers(&out, "sh_unity.json")),
            unity_irradiance,
            minus_x,
            1.0,
            sh_odd,
        ),
    ];
    // Every engine measured before any assertion, so that a failure shows
    // them all.
    let mut failures = Vec::new();
    for (name, c, engine, axes, scale, (odd_x, odd_y)) in engines {
        let err = worst_error(&reference, &c, engine, axes, scale);
        let x = worst_error(&reference, &flipped(&c, odd_x), engine, axes, scale);
        let y = worst_error(&reference, &flipped(&c, odd_y), engine, axes, scale);
        eprintln!("{name}: worst relative error {err:.2e}; x-flipped {x:.2e}, y-flipped {y:.2e}");
        // three.js's constants have 6 digits (0.886227 for sqrt(pi) / 2,
        // relative 1.8e-7), as have Babylon's FromPolynomial's (0.376127
        // for 1 / (3 sqrt(pi) / 2), 1.6e-6); the others are exact.
        if err >= 1e-5 {
            failures.push(format!("{name}: error {err:e}"));
        }
        if x <= 1e-2 || y <= 1e-2 {
            failures.push(format!("{name} flipped passes: x {x:e}, y {y:e}"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
    // The manifest lists every export (three.js's first, as the engines
    // are ordered), and a run without them removes all four as stale.
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    let listed: Vec<&str> = manifest.sh_export.as_ref().map_or(Vec::new(), |e| {
        e.names().iter().map(String::as_str).collect()
    });
    assert_eq!(
        listed,
        [
            "sh_three.json",
            "sh_filament.json",
            "sh_babylon.json",
            "sh_unity.json"
        ]
    );
    run_prefilter_ok(&[
        s(&input),
        "-o",
        s(&out),
        "--shininess",
        "1",
        "--size",
        "4",
        "-q",
    ]);
    for f in listed {
        assert!(!out.join(f).exists(), "{f} left behind");
    }
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(manifest.sh_export, None);
}

#[test]
fn an_unknown_engine_is_a_usage_error() {
    let tmp = tempdir();
    let map = EnvMap::from_fn(Grid::equirect(8), field);
    let input = tmp.path().join("field.exr");
    write_map(&map, &input, &WriteOptions::default()).unwrap();
    let out = tmp.path().join("out");
    let run = prefilter(&[
        s(&input),
        "-o",
        s(&out),
        "--sh-export",
        "three,babylonjs",
        "-q",
    ]);
    assert_usage_error(&run, "babylonjs");
    assert!(!out.exists(), "nothing written");
}
