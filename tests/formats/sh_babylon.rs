//! `sh_babylon.json` against the polynomial Babylon.js itself computes
//! from our cube faces: its `CubeMapToSphericalPolynomialTools
//! .ConvertCubeMapToSphericalPolynomial` written out below from its
//! source (BabylonJS/Babylon.js, commit 3883d3c6,
//! `packages/dev/core/src/Misc/HighDynamicRange/cubemapToSphericalPolynomial.ts`,
//! with `SphericalHarmonics.addLight`, `convertIncidentRadianceToIrradiance`,
//! `convertIrradianceToLambertianRadiance` and
//! `SphericalPolynomial.updateFromHarmonics` of
//! `packages/dev/core/src/Maths/sphericalPolynomial.pure.ts`, commit
//! 0143a7eb), run on the six face files as they lie on disk, read by the
//! `exr` crate. This pins the frame without the table: Babylon
//! reads face files by its `_FileFaces` orientations (the GL rule), and
//! whatever the faces hold in our world, its polynomial is the file's.
//!
//! The two differ by Babylon's quadrature (the midpoint rule: each
//! texel's basis at its centre times its exact solid angle, where ours
//! integrates the basis over the texel) and by its mistyped `l00`
//! constant (`0.886277` for `sqrt(pi) / 2 = 0.886227`, 5.6e-5): measured
//! below.

use super::sh_engines::field;
use crate::common::{read_exr_rgb, run_prefilter_ok, s, tempdir};
use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{face_paths, write_map, Layout, WriteOptions};
use std::f64::consts::PI;
use std::path::Path;

/// `_FileFaces`: for right, left, up, down, front, back (cube faces 0 to
/// 5, the files `_px` to `_nz`), the world axes of the face's normal, of
/// the file's x (rightwards) and of the file's y (downwards).
const FILE_FACES: [[[f64; 3]; 3]; 6] = [
    [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]],
    [[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]],
    [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]],
    [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]],
    [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]],
];

/// `MAX_HDRI_VALUE`: Babylon clamps each channel to `[0, 4096]`.
const MAX_HDRI_VALUE: f64 = 4096.0;

/// `SH3ylmBasisConstants` (Babylon's `Maths/sphericalPolynomial.pure.ts`),
/// l00 to l22.
pub(crate) fn basis_constants() -> [f64; 9] {
    [
        (1.0 / (4.0 * PI)).sqrt(),
        -(3.0 / (4.0 * PI)).sqrt(),
        (3.0 / (4.0 * PI)).sqrt(),
        -(3.0 / (4.0 * PI)).sqrt(),
        (15.0 / (4.0 * PI)).sqrt(),
        -(15.0 / (4.0 * PI)).sqrt(),
        (5.0 / (16.0 * PI)).sqrt(),
        -(15.0 / (4.0 * PI)).sqrt(),
        (15.0 / (16.0 * PI)).sqrt(),
    ]
}

/// `SH3ylmBasisConstants` times `SH3ylmBasisTrigonometricTerms`, l00 to l22.
pub(crate) fn basis(d: DVec3) -> [f64; 9] {
    let k = basis_constants();
    let (x, y, z) = (d.x, d.y, d.z);
    let t = [
        1.0,
        y,
        z,
        x,
        x * y,
        y * z,
        3.0 * z * z - 1.0,
        x * z,
        x * x - y * y,
    ];
    std::array::from_fn(|i| k[i] * t[i])
}

/// `_AreaElement`.
fn area_element(x: f64, y: f64) -> f64 {
    (x * y).atan2((x * x + y * y + 1.0).sqrt())
}

/// Babylon's polynomial (x, y, z, xx, yy, zz, yz, zx, xy) of the six face
/// files `faces` (`_px` to `_nz`).
fn babylon_polynomial_of_faces(faces: &[std::path::PathBuf]) -> [[f64; 3]; 9] {
    let images: Vec<(usize, Vec<[f32; 3]>)> = faces
        .iter()
        .map(|path| {
            let image = read_exr_rgb(path);
            assert_eq!(image.height, image.width, "{}", path.display());
            (image.width, image.texels)
        })
        .collect();
    babylon_polynomial_of(&images)
}

/// Babylon's polynomial (x, y, z, xx, yy, zz, yz, zx, xy) of six faces as
/// Babylon reads them (`readPixels`: row 0 at the GL rule's `t = -1`,
/// the top of a face file), `(side, row-major texels)` each, `+X` to `-Z`.
pub(super) fn babylon_polynomial_of(faces: &[(usize, Vec<[f32; 3]>)]) -> [[f64; 3]; 9] {
    let mut h = [[0.0f64; 3]; 9];
    let mut total_solid_angle = 0.0;
    for (face, (size, texels)) in faces.iter().enumerate() {
        let size = *size;
        let du = 2.0 / size as f64;
        let half = 0.5 * du;
        let min_uv = half - 1.0;
        let [normal, file_x, file_y] = FILE_FACES[face].map(DVec3::from);
        for y in 0..size {
            let v = min_uv + y as f64 * du;
            for x in 0..size {
                let u = min_uv + x as f64 * du;
                let direction = (file_x * u + file_y * v + normal).normalize();
                let solid_angle = area_element(u - half, v - half)
                    - area_element(u - half, v + half)
                    - area_element(u + half, v - half)
                    + area_element(u + half, v + half);
                let color = texels[y * size + x].map(|c| (c as f64).clamp(0.0, MAX_HDRI_VALUE));
                let b = basis(direction);
                for i in 0..9 {
                    for ch in 0..3 {
                        h[i][ch] += color[ch] * solid_angle * b[i];
                    }
                }
                total_solid_angle += solid_angle;
            }
        }
    }
    let correction = 4.0 * PI / total_solid_angle;
    // The correction, the cosine kernel (pi, 2pi/3, pi/4) and the
    // Lambertian 1/pi.
    let kernel = [
        PI,
        2.0 * PI / 3.0,
        2.0 * PI / 3.0,
        2.0 * PI / 3.0,
        PI / 4.0,
        PI / 4.0,
        PI / 4.0,
        PI / 4.0,
        PI / 4.0,
    ];
    for i in 0..9 {
        h[i] = h[i].map(|v| v * correction * kernel[i] / PI);
    }
    // updateFromHarmonics, its constants as written, then 1/pi.
    let [l00, l1_1, l10, l11, l2_2, l2_1, l20, l21, l22] = h;
    let p: [[f64; 3]; 9] = [
        l11.map(|v| -1.02333 * v),
        l1_1.map(|v| -1.02333 * v),
        l10.map(|v| 1.02333 * v),
        std::array::from_fn(|c| 0.886277 * l00[c] - 0.247708 * l20[c] + 0.429043 * l22[c]),
        std::array::from_fn(|c| 0.886277 * l00[c] - 0.247708 * l20[c] - 0.429043 * l22[c]),
        std::array::from_fn(|c| 0.886277 * l00[c] + 0.495417 * l20[c]),
        l2_1.map(|v| -0.858086 * v),
        l21.map(|v| -0.858086 * v),
        l2_2.map(|v| 0.858086 * v),
    ];
    p.map(|t| t.map(|v| v / PI))
}

/// The file's `"polynomial"`, term by term in Babylon's order.
fn file_polynomial(path: &Path) -> [[f64; 3]; 9] {
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let names = ["x", "y", "z", "xx", "yy", "zz", "yz", "zx", "xy"];
    std::array::from_fn(|i| {
        let rgb = json["polynomial"][names[i]].as_array().unwrap();
        std::array::from_fn(|c| rgb[c].as_f64().unwrap())
    })
}

/// The largest difference of two polynomials over the largest term of
/// `want`.
fn relative_difference(got: &[[f64; 3]; 9], want: &[[f64; 3]; 9]) -> f64 {
    let scale = want.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    got.iter()
        .flatten()
        .zip(want.iter().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale
}

#[test]
fn the_file_is_the_polynomial_babylon_computes_from_our_cube_faces() {
    let tmp = tempdir();
    // The test's field on a cube of 64, written as six face files.
    let size = 64;
    let map = EnvMap::from_fn(Grid::Cube { size }, field);
    let base = tmp.path().join("field.exr");
    let faces = write_map(
        &map,
        &base,
        &WriteOptions {
            layout: Layout::Faces,
            ..WriteOptions::default()
        },
    )
    .unwrap();
    assert_eq!(faces, face_paths(&base).to_vec());
    let out = tmp.path().join("out");
    run_prefilter_ok(&[
        s(&faces[0]),
        "-o",
        s(&out),
        "--shininess",
        "1",
        "--size",
        "4",
        "--sh-export",
        "babylon",
        "-q",
    ]);
    let file = file_polynomial(&out.join("sh_babylon.json"));
    let babylon = babylon_polynomial_of_faces(&faces);
    let err = relative_difference(&file, &babylon);
    // The same file with x or y flipped in Babylon's frame: the terms odd
    // in x (x, zx, xy) or in y (y, yz, xy) negated.
    let flip = |odd: [usize; 3]| {
        let mut f = file;
        for i in odd {
            f[i] = f[i].map(|v| -v);
        }
        f
    };
    let x = relative_difference(&flip([0, 7, 8]), &babylon);
    let y = relative_difference(&flip([1, 6, 8]), &babylon);
    eprintln!("babylon from faces: {err:.2e}; x-flipped {x:.2e}, y-flipped {y:.2e}");
    // Measured 5.1e-5 at 64 (Babylon's midpoint rule and its l00 typo).
    assert!(err < 2e-4, "{err:e}");
    assert!(x > 1e-2 && y > 1e-2, "flipped passes: x {x:e}, y {y:e}");
}
