//! `--format env`: Babylon.js's `.env` (version 2), parsed here by the
//! format's rules as Babylon's `EnvironmentTextureTools` reads it
//! (BabylonJS/Babylon.js, `packages/dev/core/src/Misc/environmentTextureTools.pure.ts`:
//! the 8-byte magic, a NUL-terminated JSON manifest, `6 (log2 width +
//! 1)` images at `position` bytes after the NUL), each face decoded by the
//! `image` crate and by `fromRGBD` written out below
//! (`Shaders/ShadersInclude/helperFunctions.fx`), against the float
//! levels of the same run written as KTX2 and read by the `ktx2` crate.

use super::sh_babylon::babylon_polynomial_of;
use crate::common::{prefilter, run_prefilter_ok, s, stderr, tempdir};
use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{write_map, Manifest, WriteOptions};
use std::path::Path;

const MAGIC: [u8; 8] = [0x86, 0x16, 0x87, 0x96, 0xf6, 0xd6, 0x96, 0x36];

/// `fromRGBD`: `toLinearSpace(rgb) / a`, `toLinearSpace` the power 2.2.
fn from_rgbd(p: [u8; 4]) -> [f64; 3] {
    let d = p[3] as f64 / 255.0;
    [0, 1, 2].map(|c| (p[c] as f64 / 255.0).powf(2.2) / d)
}

/// A `.env` file parsed: its manifest and its images, decoded.
struct Env {
    manifest: serde_json::Value,
    /// `[level][face]`: side and RGBA bytes, row 0 first as in the PNG.
    images: Vec<Vec<(usize, Vec<[u8; 4]>)>>,
}

/// Parses `path` as Babylon's reader does, asserting each rule.
fn parse_env(path: &Path) -> Env {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(bytes[..8], MAGIC, "magic");
    let nul = 8 + bytes[8..].iter().position(|&b| b == 0).expect("a NUL");
    let text = &bytes[8..nul];
    assert!(text.iter().all(u8::is_ascii), "an ASCII manifest");
    let manifest: serde_json::Value = serde_json::from_slice(text).unwrap();
    assert_eq!(manifest["version"], 2);
    assert_eq!(manifest["imageType"], "image/png");
    let width = manifest["width"].as_u64().unwrap() as usize;
    assert!(width.is_power_of_two());
    let count = (width as f64).log2().round() as usize + 1;
    let mipmaps = manifest["specular"]["mipmaps"].as_array().unwrap();
    assert_eq!(mipmaps.len(), 6 * count, "6 (log2 width + 1) images");
    let data = nul + 1;
    let mut expected_position = 0;
    let mut images = Vec::new();
    for m in 0..count {
        let mut faces = Vec::new();
        for face in 0..6 {
            let entry = &mipmaps[6 * m + face];
            let position = entry["position"].as_u64().unwrap() as usize;
            let length = entry["length"].as_u64().unwrap() as usize;
            // The writer's layout: one image after the other.
            assert_eq!(position, expected_position, "level {m} face {face}");
            expected_position += length;
            let png = &bytes[data + position..data + position + length];
            let image = image::load_from_memory_with_format(png, image::ImageFormat::Png)
                .unwrap()
                .to_rgba8();
            let n = width >> m;
            assert_eq!((image.width() as usize, image.height() as usize), (n, n));
            let texels = image.pixels().map(|p| p.0).collect();
            faces.push((n, texels));
        }
        images.push(faces);
    }
    assert_eq!(
        data + expected_position,
        bytes.len(),
        "nothing after the images"
    );
    Env { manifest, images }
}

/// A smooth positive field with a different polynomial per channel.
fn field(d: DVec3) -> [f32; 3] {
    let (x, y, z) = (d.x, d.y, d.z);
    [
        2.0 + 0.6 * x - 0.4 * y + 0.3 * z + 0.5 * x * y,
        1.5 - 0.5 * x + 0.7 * y - 0.2 * z + 0.4 * z * z,
        3.0 + 0.2 * x + 0.3 * y + 0.8 * z - 0.5 * x * x,
    ]
    .map(|v| v as f32)
}

/// Babylon's roughness for level `m` of a chain of side `n`: its shader's
/// `lod = 0.8 log2(n alphaG)` (pbrBlockReflection.fx, getLodFromAlphaG)
/// solved for `alphaG` at `lod = m`, `roughness = sqrt(alphaG)`, at most
/// 1, and 0 for level 0 (its prefilter's `alpha = 0`).
fn babylon_roughness(m: usize, n: usize) -> f64 {
    if m == 0 {
        return 0.0;
    }
    let alpha = 2f64.powf(m as f64 / 0.8) / n as f64;
    alpha.sqrt().min(1.0)
}

#[test]
fn an_env_file_follows_babylons_format_and_holds_the_levels() {
    let tmp = tempdir();
    let input = tmp.path().join("field.exr");
    write_map(
        &EnvMap::from_fn(Grid::equirect(64), field),
        &input,
        &WriteOptions::default(),
    )
    .unwrap();
    let size = 32;
    let levels = 6;
    let env_out = tmp.path().join("env");
    let common = |out: &Path| -> Vec<String> {
        [
            s(&input),
            "-o",
            s(out),
            "--lobe",
            "ggx",
            "--mip-chain",
            "--size",
            "32",
            "--method",
            "accurate",
            "-q",
        ]
        .map(String::from)
        .to_vec()
    };
    let mut args = common(&env_out);
    args.extend(["--format", "env", "--sh-export", "babylon"].map(String::from));
    run_prefilter_ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let env = parse_env(&env_out.join("reflection_chain.env"));
    assert_eq!(env.manifest["width"], size);
    assert_eq!(env.manifest["specular"]["lodGenerationScale"], 0.8);
    assert_eq!(env.images.len(), levels);
    // The same chain as float KTX2, each level's roughness Babylon's.
    let roughness: Vec<String> = (0..levels)
        .map(|m| format!("{}", babylon_roughness(m, size)))
        .collect();
    let ktx2_out = tmp.path().join("ktx2");
    let mut args = common(&ktx2_out);
    let list = roughness.join(",");
    args.extend(
        [
            "--format",
            "ktx2",
            "--no-irradiance",
            "--mip-count",
            "6",
            "--roughness",
            &list,
        ]
        .map(String::from),
    );
    run_prefilter_ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    // The manifest's levels carry the same roughness.
    let manifest = Manifest::read(&env_out.join("manifest.json")).unwrap();
    let chain = manifest
        .outputs
        .iter()
        .find(|o| o.kind == "reflection_chain")
        .unwrap();
    let recorded: Vec<f64> = chain
        .levels
        .as_ref()
        .unwrap()
        .iter()
        .map(|l| l.roughness.unwrap())
        .collect();
    for (m, r) in recorded.iter().enumerate() {
        assert!(
            (r - babylon_roughness(m, size)).abs() < 1e-12,
            "level {m}: {r}"
        );
    }
    let bytes = std::fs::read(ktx2_out.join("reflection_chain.ktx2")).unwrap();
    let reader = ktx2::Reader::new(&bytes[..]).unwrap();
    let mut worst_step = 0.0f64;
    for (m, level) in reader.levels().enumerate() {
        let n = size >> m;
        for face in 0..6 {
            let (side, rgbd) = &env.images[m][face];
            assert_eq!(*side, n);
            for row in 0..n {
                for col in 0..n {
                    // PNG row `row` is the face's row `n - 1 - row` (bottom first).
                    let t = ((face * n) + (n - 1 - row)) * n + col;
                    let float: [f64; 3] = std::array::from_fn(|c| {
                        let at = 4 * (4 * t + c);
                        f32::from_le_bytes(level.data[at..at + 4].try_into().unwrap()) as f64
                    });
                    let p = rgbd[row * n + col];
                    // toRGBD's divisor from the float texel.
                    let max = float[0].max(float[1]).max(float[2]).max(1e-7);
                    let k = (255.0 / max).max(1.0).floor().min(255.0);
                    assert_eq!(p[3] as f64, k, "level {m} face {face} ({col}, {row})");
                    // Each channel within its RGBD code: the values that
                    // encode to byte b lie between the codes b -+ 1/2.
                    let d = k / 255.0;
                    let decoded = from_rgbd(p);
                    for c in 0..3 {
                        let b = p[c] as f64;
                        let lo = ((b - 0.5).max(0.0) / 255.0).powf(2.2) / d;
                        let hi = ((b + 0.5) / 255.0).powf(2.2) / d;
                        let slack = 1e-6 * float[c];
                        assert!(
                            float[c] >= lo - slack && float[c] <= hi + slack,
                            "level {m} face {face} ({col}, {row}) channel {c}: {} not in [{lo}, {hi}] of byte {b}",
                            float[c]
                        );
                        worst_step = worst_step.max((decoded[c] - float[c]).abs() / float[c]);
                    }
                }
            }
        }
    }
    eprintln!("env: worst fromRGBD error {worst_step:.2e} (relative)");
    // The manifest's irradiance is sh_babylon.json's polynomial...
    let names = ["x", "y", "z", "xx", "yy", "zz", "yz", "zx", "xy"];
    let sh: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(env_out.join("sh_babylon.json")).unwrap())
            .unwrap();
    for name in names {
        assert_eq!(
            env.manifest["irradiance"][name], sh["polynomial"][name],
            "{name}"
        );
    }
    // ... and what Babylon computes from level 0 of the file, decoded
    // (CubeMapToSphericalPolynomialTools on the faces it reads back, row
    // 0 at t = -1: the PNG's rows reversed).
    let level0: Vec<(usize, Vec<[f32; 3]>)> = env.images[0]
        .iter()
        .map(|(n, rgbd)| {
            let texels = (0..*n)
                .rev()
                .flat_map(|row| (0..*n).map(move |col| (row, col)))
                .map(|(row, col)| from_rgbd(rgbd[row * n + col]).map(|v| v as f32))
                .collect();
            (*n, texels)
        })
        .collect();
    let babylon = babylon_polynomial_of(&level0);
    let file: [[f64; 3]; 9] = std::array::from_fn(|i| {
        std::array::from_fn(|c| env.manifest["irradiance"][names[i]][c].as_f64().unwrap())
    });
    let scale = babylon.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    let err = file
        .iter()
        .flatten()
        .zip(babylon.iter().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale;
    eprintln!("env: manifest polynomial against Babylon's of level 0: {err:.2e}");
    // Level 0 is the input resampled onto a 32 cube and RGBD-quantised:
    // measured 3.0e-4.
    assert!(err < 2e-3, "{err:e}");
    // No irradiance map: the file carries it.
    assert!(!env_out.join("irradiance.exr").exists());
}

#[test]
fn values_above_255_clamp_with_a_warning_and_the_bytes_repeat() {
    let tmp = tempdir();
    let input = tmp.path().join("bright.exr");
    write_map(
        &EnvMap::from_fn(Grid::equirect(16), |_| [300.0, 1.0, 0.5]),
        &input,
        &WriteOptions::default(),
    )
    .unwrap();
    let run = |out: &Path, threads: &str| {
        prefilter(&[
            s(&input),
            "-o",
            s(out),
            "--format",
            "env",
            "--lobe",
            "ggx",
            "--mip-chain",
            "--size",
            "4",
            "--threads",
            threads,
        ])
    };
    let (one, two) = (tmp.path().join("one"), tmp.path().join("two"));
    let first = run(&one, "1");
    assert!(first.status.success(), "{}", stderr(&first));
    // 6 faces of 16 + 4 + 1 texels, red above 255 in each.
    let said = stderr(&first);
    assert!(
        said.contains("126 channel values above RGBD's maximum (255), clamped; the largest is 300"),
        "{said}"
    );
    let second = run(&two, "2");
    assert!(second.status.success(), "{}", stderr(&second));
    let a = std::fs::read(one.join("reflection_chain.env")).unwrap();
    let b = std::fs::read(two.join("reflection_chain.env")).unwrap();
    assert!(a == b, "the same bytes on 1 and 2 threads");
    // Clamped red decodes to 255: byte 255 over a divisor of 1.
    let env = parse_env(&one.join("reflection_chain.env"));
    for level in &env.images {
        for (_, texels) in level {
            for &p in texels {
                assert_eq!((p[0], p[3]), (255, 1));
                assert!((from_rgbd(p)[0] - 255.0).abs() < 1e-9);
            }
        }
    }
}
