//! KTX2 and DDS cube maps: written by the library, read back by the
//! `ktx2` and `ddsfile` crates (not the library's readers), faces checked
//! against CONVENTIONS section 3 written out here; cmft's own DDS read by
//! the library; the `--mip-chain` job and its usage errors; compare's
//! level-by-level pairing.

use glam::DVec3;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_levels, read_map, write_levels, Manifest, ReadOptions, TexelFormat};
use std::path::Path;
use std::process::{Command, Output};

/// CONVENTIONS section 3: the world direction (the table's `d` mirrored
/// in x) of texel `(i, j)` of disk face `k`, side `n`.
fn disk_world_dir(k: usize, i: usize, j: usize, n: usize) -> DVec3 {
    crate::common::cube_disk_dir(k, i, j, n, true)
}

/// A chain of cube maps whose every texel holds its own world direction
/// (as `x + 2, y + 2, z + 2`, all positive) plus `level / 8` in red.
fn direction_chain(n: usize, count: usize) -> Vec<EnvMap> {
    (0..count)
        .map(|m| {
            EnvMap::from_fn(
                Grid::Cube {
                    size: (n >> m).max(1),
                },
                |d| {
                    [
                        (d.x + 2.0 + m as f64 / 8.0) as f32,
                        (d.y + 2.0) as f32,
                        (d.z + 2.0) as f32,
                    ]
                },
            )
        })
        .collect()
}

fn texel_format(half: bool) -> TexelFormat {
    if half {
        TexelFormat::Rgba16F
    } else {
        TexelFormat::Rgba32F
    }
}

fn f32_at(bytes: &[u8], k: usize) -> f32 {
    f32::from_le_bytes(bytes[4 * k..4 * k + 4].try_into().unwrap())
}

fn f16_at(bytes: &[u8], k: usize) -> f32 {
    exr::prelude::f16::from_le_bytes(bytes[2 * k..2 * k + 2].try_into().unwrap()).to_f32()
}

/// Checks one level's six faces (face after face, RGBA texels) against
/// `direction_chain`'s encoding at CONVENTIONS section 3's directions.
fn check_faces(faces: &[&[u8]], n: usize, m: usize, half: bool) {
    let tolerance = if half { 2e-3 } else { 1e-6 };
    for (k, face) in faces.iter().enumerate() {
        for j in 0..n {
            for i in 0..n {
                let t = j * n + i;
                let texel: [f32; 4] = std::array::from_fn(|c| {
                    if half {
                        f16_at(face, 4 * t + c)
                    } else {
                        f32_at(face, 4 * t + c)
                    }
                });
                let w = disk_world_dir(k, i, j, n);
                let want = [w.x + 2.0 + m as f64 / 8.0, w.y + 2.0, w.z + 2.0, 1.0];
                for c in 0..4 {
                    assert!(
                        (texel[c] as f64 - want[c]).abs() < tolerance,
                        "level {m} face {k} texel ({i}, {j}) channel {c}: {} against {}",
                        texel[c],
                        want[c]
                    );
                }
            }
        }
    }
}

#[test]
fn ktx2_faces_levels_and_descriptor_as_the_ktx2_crate_reads_them() {
    let tmp = tempfile::tempdir().unwrap();
    let (n, count) = (8, 4);
    let chain = direction_chain(n, count);
    for half in [false, true] {
        let path = tmp.path().join(format!("chain_{half}.ktx2"));
        let keys = [("lightprobe.levels".to_string(), "[1, 2, 3, 4]".to_string())];
        write_levels(&chain, &path, texel_format(half), &keys).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let reader = ktx2::Reader::new(&bytes[..]).expect("the ktx2 crate parses it");
        let header = reader.header();
        let format = if half {
            ktx2::Format::R16G16B16A16_SFLOAT
        } else {
            ktx2::Format::R32G32B32A32_SFLOAT
        };
        assert_eq!(header.format, Some(format));
        assert_eq!(
            (header.pixel_width, header.pixel_height),
            (n as u32, n as u32)
        );
        assert_eq!((header.pixel_depth, header.layer_count), (0, 0));
        assert_eq!((header.face_count, header.level_count), (6, count as u32));
        assert_eq!(header.supercompression_scheme, None);
        // The descriptor and type size the ktx2 crate derives for the format.
        let (basic, type_size) = ktx2::dfd::Basic::from_format(format).unwrap();
        assert_eq!(header.type_size, type_size);
        assert_eq!(reader.basic_dfd(), Some(&basic));
        // The ktx2 crate hands the value over with its terminating NUL.
        let writer = format!("lightprobe {}\0", env!("CARGO_PKG_VERSION"));
        assert_eq!(reader.writer(), Some(&*writer));
        let keys: Vec<(String, Vec<u8>)> = reader
            .key_value_data()
            .map(|(k, v)| (k.to_string(), v.to_vec()))
            .collect();
        assert_eq!(keys[0].0, "KTXwriter");
        assert_eq!(
            keys[1],
            ("lightprobe.levels".to_string(), b"[1, 2, 3, 4]\0".to_vec())
        );
        let texel = if half { 8 } else { 16 };
        for (m, level) in reader.levels().enumerate() {
            let side = (n >> m).max(1);
            let face_len = side * side * texel;
            assert_eq!(level.data.len(), 6 * face_len, "level {m}");
            assert_eq!(level.uncompressed_byte_length, level.data.len() as u64);
            let faces: Vec<&[u8]> = level.data.chunks_exact(face_len).collect();
            check_faces(&faces, side, m, half);
        }
        // The library reads back what it wrote: exactly, or to half precision.
        let back = read_levels(&path, &ReadOptions::default()).unwrap();
        assert_eq!(back.len(), count);
        for (b, c) in back.iter().zip(&chain) {
            assert_eq!(b.grid(), c.grid());
            let worst = b
                .texels()
                .iter()
                .zip(c.texels())
                .flat_map(|(x, y)| (0..3).map(move |k| (x[k] - y[k]).abs()))
                .fold(0.0f32, f32::max);
            assert!(worst <= if half { 2e-3 } else { 0.0 }, "{worst}");
        }
    }
}

/// `--rgb9e5`: the ktx2 crate's descriptor for `E5B9G9R9_UFLOAT_PACK32`,
/// and every texel decoded here by the Vulkan specification's rule
/// (`mantissa 2^(exponent - 15 - 9)`) holds its direction to the format's
/// precision (half a step of `2^(e - 24)`, at most 2^-8 for values of 2-3).
#[test]
fn rgb9e5_ktx2_as_the_ktx2_crate_reads_it() {
    let tmp = tempfile::tempdir().unwrap();
    let (n, count) = (4, 3);
    let chain = direction_chain(n, count);
    let path = tmp.path().join("chain.ktx2");
    write_levels(&chain, &path, TexelFormat::Rgb9e5, &[]).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let reader = ktx2::Reader::new(&bytes[..]).unwrap();
    let format = ktx2::Format::E5B9G9R9_UFLOAT_PACK32;
    assert_eq!(reader.header().format, Some(format));
    let (basic, type_size) = ktx2::dfd::Basic::from_format(format).unwrap();
    assert_eq!(reader.header().type_size, type_size);
    assert_eq!(reader.basic_dfd(), Some(&basic));
    for (m, level) in reader.levels().enumerate() {
        let side = (n >> m).max(1);
        for k in 0..6 {
            for j in 0..side {
                for i in 0..side {
                    let t = (k * side + j) * side + i;
                    let word = u32::from_le_bytes(level.data[4 * t..4 * t + 4].try_into().unwrap());
                    let scale = 2f64.powi((word >> 27) as i32 - 24);
                    let got = [0, 9, 18].map(|shift| ((word >> shift) & 0x1ff) as f64 * scale);
                    let w = disk_world_dir(k, i, j, side);
                    let want = [w.x + 2.0 + m as f64 / 8.0, w.y + 2.0, w.z + 2.0];
                    for c in 0..3 {
                        assert!(
                            (got[c] - want[c]).abs() <= 2f64.powi(-8),
                            "level {m} face {k}: {got:?} {want:?}"
                        );
                    }
                }
            }
        }
    }
    let back = read_levels(&path, &ReadOptions::default()).unwrap();
    assert_eq!(back.len(), count);
}

#[test]
fn dds_faces_levels_and_header_as_the_ddsfile_crate_reads_them() {
    let tmp = tempfile::tempdir().unwrap();
    let (n, count) = (8, 4);
    let chain = direction_chain(n, count);
    for half in [false, true] {
        let path = tmp.path().join(format!("chain_{half}.dds"));
        write_levels(&chain, &path, texel_format(half), &[]).unwrap();
        let dds = ddsfile::Dds::read(std::fs::File::open(&path).unwrap()).unwrap();
        let format = if half {
            ddsfile::DxgiFormat::R16G16B16A16_Float
        } else {
            ddsfile::DxgiFormat::R32G32B32A32_Float
        };
        assert_eq!(dds.get_dxgi_format(), Some(format));
        let h10 = dds.header10.as_ref().expect("a DX10 header");
        assert!(h10.misc_flag.contains(ddsfile::MiscFlag::TEXTURECUBE));
        assert_eq!(h10.array_size, 1);
        assert!(dds.header.caps2.contains(ddsfile::Caps2::CUBEMAP));
        assert!(dds.header.caps2.contains(ddsfile::Caps2::CUBEMAP_ALLFACES));
        assert_eq!((dds.get_width(), dds.get_height()), (n as u32, n as u32));
        assert_eq!(dds.get_num_mipmap_levels(), count as u32);
        assert_eq!(dds.get_num_array_layers(), 6);
        let texel = if half { 8 } else { 16 };
        // Face after face, each face's levels inside it, largest first.
        let layers: Vec<&[u8]> = (0..6).map(|k| dds.get_data(k).unwrap()).collect();
        let mut within = 0;
        for m in 0..count {
            let side = (n >> m).max(1);
            let face_len = side * side * texel;
            let faces: Vec<&[u8]> = layers
                .iter()
                .map(|l| &l[within..within + face_len])
                .collect();
            check_faces(&faces, side, m, half);
            within += face_len;
        }
        assert_eq!(layers[0].len(), within);
        let back = read_levels(&path, &ReadOptions::default()).unwrap();
        assert_eq!(back.len(), count);
        if !half {
            assert_eq!(back, chain);
        }
    }
}

/// cmft's own DDS of the bundled probe (`tests/data/README.md`): a legacy
/// header, FourCC 113, seven box-filtered levels; level 0 read under the
/// face rule is the probe turned 90 degrees about +Y (median 1.1 %).
#[test]
fn cmft_dds_reads_as_the_probe_turned_about_y() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = root.join("tests/data/venice_cmft_cube64.dds");
    let levels = read_levels(&path, &ReadOptions::default()).unwrap();
    let sides: Vec<usize> = levels.iter().map(|l| l.grid().side()).collect();
    assert_eq!(sides, [64, 32, 16, 8, 4, 2, 1]);
    let probe = read_map(
        &root.join("samples/venice_sunset_1k.hdr"),
        &ReadOptions::default(),
    )
    .unwrap();
    let level0 = read_map(&path, &ReadOptions::default()).unwrap();
    assert_eq!(level0, levels[0]);
    let median = |turn: &dyn Fn(DVec3) -> DVec3| {
        let mut diffs = Vec::new();
        for k in 0..6 {
            for j in 0..64 {
                for i in 0..64 {
                    let w = disk_world_dir(k, i, j, 64);
                    let (x, y) = (level0.sample(w), probe.sample(turn(w)));
                    let num: f32 = (0..3).map(|c| (x[c] - y[c]).abs()).sum();
                    let den: f32 = (0..3).map(|c| y[c].abs()).sum();
                    diffs.push(num / den.max(1e-12));
                }
            }
        }
        diffs.sort_by(f32::total_cmp);
        diffs[diffs.len() / 2]
    };
    let rule = median(&|w| DVec3::new(w.z, w.y, -w.x));
    assert!(rule < 0.015, "{rule}");
    let opposite = median(&|w| DVec3::new(-w.z, w.y, w.x));
    assert!(opposite > 0.3, "{opposite}");
    // Each box-filtered level's mean is level 0's (solid angles aside, to
    // a percent): the levels are read in the right places.
    let mean =
        |m: &EnvMap| m.texels().iter().map(|t| t[1] as f64).sum::<f64>() / m.texels().len() as f64;
    for level in &levels[1..] {
        let ratio = mean(level) / mean(&levels[0]);
        assert!(
            (ratio - 1.0).abs() < 0.01,
            "{}: {ratio}",
            level.grid().side()
        );
    }
}

#[test]
fn bad_container_files_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let chain = direction_chain(4, 2);
    let good = tmp.path().join("good.ktx2");
    write_levels(&chain, &good, TexelFormat::Rgba32F, &[]).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cases: [(&str, Vec<u8>, &str); 4] = [
        (
            "short.ktx2",
            bytes[..bytes.len() - 10].to_vec(),
            "truncated",
        ),
        ("head.ktx2", bytes[..40].to_vec(), "truncated"),
        (
            "magic.ktx2",
            b"not a ktx2 file at all, not at all".to_vec(),
            "identifier",
        ),
        ("empty.dds", Vec::new(), "empty"),
    ];
    for (name, data, says) in cases {
        let path = tmp.path().join(name);
        std::fs::write(&path, data).unwrap();
        let e = read_map(&path, &ReadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(&*path.to_string_lossy()), "{e}");
        assert!(e.contains(says), "{name}: {e}");
        assert_eq!(e.lines().count(), 1);
    }
    // A cube map whose levels do not halve is refused before writing.
    let wrong = vec![chain[0].clone(), chain[0].clone()];
    let e = write_levels(&wrong, &tmp.path().join("w.dds"), TexelFormat::Rgba32F, &[]).unwrap_err();
    assert!(
        e.to_string().contains("level 1 is not a cube of side 2"),
        "{e}"
    );
    assert!(!tmp.path().join("w.dds").exists());
}

fn prefilter(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prefilter"))
        .args(args)
        .output()
        .expect("the binary runs")
}

#[test]
fn a_mip_chain_has_the_documented_levels_and_matches_the_exr_of_each_map() {
    let tmp = tempfile::tempdir().unwrap();
    let probe = crate::common::write_small_probe(tmp.path(), 32, 0.97, 20.0);
    let out = tmp.path().join("chain");
    let run = prefilter(&[
        probe.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--format",
        "ktx2",
        "--mip-chain",
        "--size",
        "16",
        "-q",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    let kinds: Vec<&str> = manifest.outputs.iter().map(|o| o.kind.as_str()).collect();
    assert_eq!(kinds, ["irradiance", "reflection_chain"]);
    let chain = &manifest.outputs[1];
    assert_eq!(
        (chain.path.as_str(), chain.layout.as_str()),
        ("reflection_chain.ktx2", "cube")
    );
    let levels = chain.levels.as_ref().unwrap();
    // Down to 4x4 from 16: three levels; cmft's ladder with scale 10 and
    // bias 1 over three levels: 2^11, 2^6, 2^1.
    let got: Vec<(usize, usize, f64)> = levels
        .iter()
        .map(|l| (l.level, l.size, l.shininess.unwrap()))
        .collect();
    assert_eq!(got, [(0, 16, 2048.0), (1, 8, 64.0), (2, 4, 2.0)]);
    let maps = read_levels(&out.join("reflection_chain.ktx2"), &ReadOptions::default()).unwrap();
    assert_eq!(maps.len(), 3);
    // Each level equals the EXR cross that prefilter writes for the same
    // shininess and size, texel for texel.
    for l in levels {
        let s = l.shininess.unwrap();
        let single = tmp.path().join(format!("single{}", l.level));
        let run = prefilter(&[
            probe.to_str().unwrap(),
            "-o",
            single.to_str().unwrap(),
            "--no-irradiance",
            "--shininess",
            &s.to_string(),
            "--size",
            &l.size.to_string(),
            "--layout",
            "cross",
            "-q",
        ]);
        assert!(run.status.success());
        let exr = read_map(
            &single.join(format!("reflection_s{s}.exr")),
            &ReadOptions::default(),
        )
        .unwrap();
        assert_eq!(exr, maps[l.level], "level {}", l.level);
    }
    // The irradiance cube beside it is the one a cross run writes at its
    // default size.
    let irradiance = read_map(&out.join("irradiance.ktx2"), &ReadOptions::default()).unwrap();
    let cross = tmp.path().join("cross");
    let run = prefilter(&[
        probe.to_str().unwrap(),
        "-o",
        cross.to_str().unwrap(),
        "--shininess",
        "2",
        "--layout",
        "cross",
        "-q",
    ]);
    assert!(run.status.success());
    let want = read_map(&cross.join("irradiance.exr"), &ReadOptions::default()).unwrap();
    assert_eq!(irradiance, want);

    // compare pairs the chain level by level.
    let run = Command::new(env!("CARGO_BIN_EXE_compare"))
        .args([&out, &out])
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let rows = report["rows"].as_array().unwrap();
    let levels: Vec<(serde_json::Value, serde_json::Value)> = rows
        .iter()
        .map(|r| (r["level"].clone(), r["shininess"].clone()))
        .collect();
    assert_eq!(
        levels,
        [
            (serde_json::Value::Null, serde_json::Value::Null),
            (0.into(), 2048.0.into()),
            (1.into(), 64.0.into()),
            (2.into(), 2.0.into())
        ]
    );
    assert!(rows.iter().all(|r| r["rmse"] == 0.0));
}

#[test]
fn mip_chain_and_container_usage_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let probe = crate::common::write_small_probe(tmp.path(), 16, 2.0, 0.0);
    let out = tmp.path().join("out");
    let p = probe.to_str().unwrap();
    let o = out.to_str().unwrap();
    let cases: [(&[&str], &str); 6] = [
        (&["--mip-chain"], "--mip-chain needs --format ktx2 or dds"),
        (
            &["--format", "ktx2", "--layout", "equirect"],
            "--layout equirect does not apply",
        ),
        (
            &[
                "--format",
                "dds",
                "--mip-chain",
                "--mip-count",
                "3",
                "--shininess",
                "100,10",
            ],
            "--shininess has 2 values but the chain has 3 levels",
        ),
        (
            &[
                "--format",
                "dds",
                "--mip-chain",
                "--mip-count",
                "2",
                "--shininess",
                "10,100",
            ],
            "largest first",
        ),
        (
            &["--format", "hdr", "--half"],
            "--half needs --format exr, ktx2 or dds",
        ),
        (
            &["--format", "dds", "--rgb9e5"],
            "--rgb9e5 needs --format ktx2",
        ),
    ];
    for (extra, message) in cases {
        let mut args = vec![p, "-o", o];
        args.extend_from_slice(extra);
        crate::common::assert_usage_error(&prefilter(&args), message);
        assert!(!out.exists(), "{extra:?} wrote something");
    }
}

#[test]
fn auto_plans_a_chain_with_one_shared_projection() {
    // Under auto the job plans every output at once: the SH outputs (the
    // irradiance map and the chain's broad levels) share one projection,
    // and each one's reason says how many share it; the sharp levels
    // (s = 2048 and 203 from a 32 cube down to 4, beyond 35 bands) stay
    // accurate.
    let tmp = tempfile::tempdir().unwrap();
    let probe = crate::common::write_small_probe(tmp.path(), 128, 0.97, 20.0);
    let out = tmp.path().join("chain");
    let run = prefilter(&[
        probe.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--format",
        "ktx2",
        "--mip-chain",
        "--size",
        "32",
        "--method",
        "auto",
        "-q",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    let levels = manifest.outputs[1].levels.as_ref().unwrap();
    let mut whys: Vec<(&str, &str)> = vec![(
        manifest.outputs[0].method.as_str(),
        manifest.outputs[0].why.as_deref().unwrap(),
    )];
    whys.extend(
        levels
            .iter()
            .map(|l| (l.method.as_str(), l.why.as_deref().unwrap())),
    );
    let methods: Vec<&str> = whys.iter().map(|w| w.0).collect();
    assert_eq!(
        methods,
        ["sh", "accurate", "accurate", "sh", "sh"],
        "{whys:?}"
    );
    for (method, why) in &whys {
        if *method == "sh" {
            assert!(why.contains("shared by 3 outputs"), "{why}");
        }
    }
}
