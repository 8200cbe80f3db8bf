//! `prefilter --gltf-ibl NAME.gltf`: the glTF `EXT_lights_image_based`
//! document and its RGBD faces, read back with the extension's and
//! Babylon's rules written out here: the schemas, the faces against the
//! float chain written beside them (Babylon's `toRGBD`, rows bottom
//! first), the coefficients through Babylon's loader against the
//! irradiance of a known 3-band field worked out on paper, the levels'
//! roughness on Babylon's glTF rule, stale files and the usage errors.

use crate::common::{assert_usage_error, prefilter, run_prefilter_ok, s, write_exr_rgb};
use glam::DVec3;
use serde_json::Value;
use std::f64::consts::PI;
use std::path::Path;

/// The test field, three bands: `L(d) = 2 + 0.5 x - 0.3 y + 0.8 z + 0.6
/// x y + 0.4 (z^2 - 1/3)` in red, half of it plus 1 in green, 1.5 in
/// blue.
fn field(d: DVec3) -> [f64; 3] {
    let r =
        2.0 + 0.5 * d.x - 0.3 * d.y + 0.8 * d.z + 0.6 * d.x * d.y + 0.4 * (d.z * d.z - 1.0 / 3.0);
    [r, 0.5 * r + 1.0, 1.5]
}

/// Its irradiance map `I(n) = (1 / pi) int L max(0, n . w) dw`, band by
/// band (the cosine lobe keeps band 0 whole, 2/3 of band 1 and 1/4 of
/// band 2).
fn irradiance(n: DVec3) -> [f64; 3] {
    let r = 2.0
        + 2.0 / 3.0 * (0.5 * n.x - 0.3 * n.y + 0.8 * n.z)
        + 0.25 * (0.6 * n.x * n.y + 0.4 * (n.z * n.z - 1.0 / 3.0));
    [r, 0.5 * r + 1.0, 1.5]
}

/// CONVENTIONS section 2: the direction of texel `(i, j)` of a `2h x h`
/// map.
fn equirect_dir(i: usize, j: usize, h: usize) -> DVec3 {
    let (u, v) = (
        (i as f64 + 0.5) / (2 * h) as f64,
        (j as f64 + 0.5) / h as f64,
    );
    let (theta, phi) = (PI * v, 2.0 * PI * (u - 0.5));
    DVec3::new(
        theta.sin() * phi.cos(),
        theta.cos(),
        theta.sin() * phi.sin(),
    )
}

fn write_field(path: &Path, h: usize) {
    write_exr_rgb(path, 2 * h, h, |i, j| {
        field(equirect_dir(i, j, h)).map(|c| c as f32)
    });
}

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// What Babylon shades a white Lambertian surface of normal `b` (its
/// axes) with, from a light's `irradianceCoefficients` and `intensity`:
/// its glTF loader scales the harmonics by the intensity and by `1 / pi`
/// (`convertIrradianceToLambertianRadiance`), and its default shading
/// sums them against the basis (`FromHarmonics` then `FromPolynomial`
/// hand the same harmonics back, to Babylon's six digits).
fn babylon_shading(coefficients: &[[f64; 3]; 9], intensity: f64, b: DVec3) -> [f64; 3] {
    let y = crate::formats::sh_babylon::basis(b);
    std::array::from_fn(|c| {
        (0..9)
            .map(|i| coefficients[i][c] * intensity / PI * y[i])
            .sum()
    })
}

/// The light's coefficients, row by row.
fn coefficients(light: &Value) -> [[f64; 3]; 9] {
    std::array::from_fn(|i| {
        std::array::from_fn(|c| light["irradianceCoefficients"][i][c].as_f64().unwrap())
    })
}

/// Babylon's `toRGBD` of `want` (`helperFunctions.fx`), checked against
/// the stored bytes: the divisor byte is `floor(255 / max)` (1 to 255),
/// and each channel's byte is `(v D)^(1 / 2.2)` times 255, rounded.
fn check_rgbd(texel: [u8; 4], want: [f32; 3], at: &str) {
    let max = want.iter().copied().fold(1e-7f32, f32::max) as f64;
    let d = (255.0 / max).max(1.0).floor().min(255.0);
    assert!(
        (texel[3] as f64 - d).abs() <= 1.0,
        "{at}: divisor byte {} against {d}",
        texel[3]
    );
    let d = texel[3] as f64 / 255.0;
    for c in 0..3 {
        let code = 255.0 * (want[c] as f64 * d).clamp(0.0, 1.0).powf(1.0 / 2.2);
        assert!(
            (texel[c] as f64 - code).abs() <= 0.5 + 1e-3,
            "{at}: channel {c} byte {} against {code}",
            texel[c]
        );
    }
}

/// Runs the job into `out` and returns it.
fn run_gltf(dir: &Path, input: &Path, extra: &[&str]) -> std::path::PathBuf {
    let out = dir.join("out");
    let mut args = vec![
        s(input),
        "-o",
        s(&out),
        "--format",
        "ktx2",
        "--mip-chain",
        "--lobe",
        "ggx",
        "--size",
        "16",
        "--mip-count",
        "5",
        "--no-irradiance",
        "--method",
        "accurate",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    run_prefilter_ok(&args);
    out
}

#[test]
fn the_light_holds_babylons_levels_faces_and_irradiance() {
    let tmp = crate::common::tempdir();
    let input = tmp.path().join("field.exr");
    write_field(&input, 128);
    let out = run_gltf(tmp.path(), &input, &["--gltf-ibl", "ibl.gltf"]);
    let doc = json(&out.join("ibl.gltf"));
    let registry = crate::formats::gltf_ibl::registry();
    let errors = crate::formats::gltf_ibl::all_errors(&registry, &doc);
    assert!(errors.is_empty(), "{errors:#?}");

    // Babylon's glTF rule for 5 levels from 16: s = 4 / log2 16 = 1, level
    // m holds alpha = 2^m / 16 (roughness its square root), level 0 the
    // input.
    let manifest = json(&out.join("manifest.json"));
    let chain = &manifest["params"]["mip_chain"];
    let roughness: Vec<f64> = chain["roughness"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let want = [0.0, (1.0f64 / 8.0).sqrt(), 0.5, 0.5f64.sqrt(), 1.0];
    assert_eq!(roughness.len(), 5);
    for (m, (r, w)) in roughness.iter().zip(want).enumerate() {
        assert!((r - w).abs() < 1e-12, "level {m}: {r} against {w}");
    }

    let light = &doc["extensions"]["EXT_lights_image_based"]["lights"][0];
    assert_eq!(light["specularImageSize"], 16);
    assert_eq!(light["intensity"], 1.0);
    let images = doc["images"].as_array().unwrap();
    let listed: Vec<&str> = manifest["gltf_ibl"]["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(manifest["gltf_ibl"]["document"], "ibl.gltf");
    assert_eq!(listed.len(), 30);

    // Every face against the float chain beside it (the ktx2 crate's
    // reading): the same face under the cube files' rule, rows bottom
    // first, as toRGBD stores it.
    let bytes = std::fs::read(out.join("reflection_chain.ktx2")).unwrap();
    let reader = ktx2::Reader::new(&bytes[..]).unwrap();
    for (m, level) in reader.levels().enumerate() {
        let n = 16usize >> m;
        let face_len = n * n * 16;
        for k in 0..6 {
            let index = light["specularImages"][m][k].as_u64().unwrap() as usize;
            let uri = images[index]["uri"].as_str().unwrap();
            assert_eq!(uri, listed[6 * m + k]);
            let png = image::open(out.join(uri)).unwrap();
            assert_eq!(png.color(), image::ColorType::Rgba8, "{uri}");
            let png = png.to_rgba8();
            assert_eq!((png.width(), png.height()), (n as u32, n as u32), "{uri}");
            let face = &level.data[k * face_len..(k + 1) * face_len];
            for row in 0..n {
                for i in 0..n {
                    let t = 4 * ((n - 1 - row) * n + i);
                    let want: [f32; 3] = std::array::from_fn(|c| {
                        f32::from_le_bytes(face[4 * (t + c)..4 * (t + c) + 4].try_into().unwrap())
                    });
                    let texel = png.get_pixel(i as u32, row as u32).0;
                    check_rgbd(texel, want, &format!("{uri} ({i}, {row})"));
                }
            }
        }
    }

    // The coefficients through Babylon's loader give I(n), our normal n
    // read in Babylon's axes (-x, y, z); read in ours they do not.
    let c = coefficients(light);
    let normals = [
        DVec3::X,
        DVec3::NEG_X,
        DVec3::Y,
        DVec3::NEG_Z,
        DVec3::new(0.3, -0.5, 0.8).normalize(),
        DVec3::new(-0.7, 0.2, -0.4).normalize(),
    ];
    let mut unmapped_error = 0.0f64;
    for n in normals {
        let want = irradiance(n);
        let got = babylon_shading(&c, 1.0, DVec3::new(-n.x, n.y, n.z));
        let flipped = babylon_shading(&c, 1.0, n);
        for ch in 0..3 {
            let error = (got[ch] - want[ch]).abs() / want[ch];
            assert!(
                error < 1e-4,
                "n {n}: channel {ch} {} against {}",
                got[ch],
                want[ch]
            );
            unmapped_error = unmapped_error.max((flipped[ch] - want[ch]).abs() / want[ch]);
        }
    }
    // The field's x term, 2/3 0.5 n_x, changes sign under the flip.
    assert!(unmapped_error > 0.1, "{unmapped_error}");

    // A run without --gltf-ibl in the same folder takes the document and
    // its faces away.
    run_gltf(tmp.path(), &input, &[]);
    let left: Vec<String> = crate::common::files_in(&out)
        .into_iter()
        .filter(|f| f.starts_with("ibl"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn gltf_flags_that_do_not_fit_are_one_line_usage_errors() {
    let tmp = crate::common::tempdir();
    let input = crate::common::small_probe(tmp.path());
    let out = tmp.path().join("out");
    let chain = ["--format", "ktx2", "--mip-chain", "--lobe", "ggx"];
    let cases: [(Vec<&str>, &str); 6] = [
        (
            vec!["--format", "ktx2", "--lobe", "ggx", "--gltf-ibl", "a.gltf"],
            "--gltf-ibl needs --mip-chain --lobe ggx",
        ),
        (
            vec!["--format", "ktx2", "--mip-chain", "--gltf-ibl", "a.gltf"],
            "--gltf-ibl needs --mip-chain --lobe ggx",
        ),
        (
            [
                &chain[..],
                &["--roughness-ladder", "filament", "--gltf-ibl", "a.gltf"],
            ]
            .concat(),
            "--roughness-ladder and --roughness do not apply",
        ),
        (
            [&chain[..], &["--size", "24", "--gltf-ibl", "a.gltf"]].concat(),
            "power of two, not 24",
        ),
        (
            [&chain[..], &["--gltf-ibl", "sub/a.gltf"]].concat(),
            "plain file name ending in .gltf",
        ),
        (
            [&chain[..], &["--gltf-ibl", "a.glb"]].concat(),
            "plain file name ending in .gltf",
        ),
    ];
    for (extra, message) in cases {
        let mut args = vec![s(&input), "-o", s(&out)];
        args.extend_from_slice(&extra);
        assert_usage_error(&prefilter(&args), message);
    }
    assert!(!out.exists(), "a refused run wrote {out:?}");
}
