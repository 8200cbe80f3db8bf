//! KTX2 cube maps and chains: written by the library, read back by the
//! `ktx2` crate (not the library's reader), faces checked against
//! CONVENTIONS section 3 written out here; RGB9E5; bad files; the
//! `--mip-chain` job and compare's level-by-level pairing.

use super::{check_faces, direction_chain, disk_world_dir, texel_format};
use crate::common::{prefilter, s};
use lightprobe::io::{read_levels, read_map, write_levels, Manifest, ReadOptions, TexelFormat};

#[test]
fn ktx2_faces_levels_and_descriptor_as_the_ktx2_crate_reads_them() {
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
fn bad_container_files_are_one_line_errors() {
    let tmp = crate::common::tempdir();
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

#[test]
fn a_mip_chain_has_the_documented_levels_and_matches_the_exr_of_each_map() {
    let tmp = crate::common::tempdir();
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
    let run = crate::common::run(crate::common::COMPARE, &[s(&out), s(&out), "--json"]);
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
