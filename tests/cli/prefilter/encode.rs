//! `--encode f32|f16|rgb9e5|r11g11b10|bc6h` and its aliases `--half` and
//! `--rgb9e5`, and `--bc6h-quality`: the usage errors, the aliases' bytes,
//! the range warnings of R11G11B10 and BC6H counted here from the float32
//! run's own file, the manifest's record of the quality, and `compare`
//! reading an encoding back against float32.

use crate::common::{
    assert_usage_error, files_in, prefilter, run_prefilter_ok, s, small_probe, stderr,
    write_small_probe,
};
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_levels, write_levels, write_map, Bc6hQuality, ReadOptions, TexelFormat};

#[test]
fn encodings_that_do_not_fit_are_one_line_usage_errors() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let out = tmp.path().join("out");
    let cases: [(&[&str], &str); 13] = [
        (
            &["--format", "exr", "--encode", "r11g11b10"],
            "--encode r11g11b10 needs --format ktx2 or dds",
        ),
        (
            &["--format", "hdr", "--encode", "rgb9e5"],
            "--encode rgb9e5 needs --format ktx2 or dds",
        ),
        (
            &["--format", "exr", "--rgb9e5"],
            "--rgb9e5 needs --format ktx2 or dds",
        ),
        (
            &["--format", "hdr", "--encode", "f16"],
            "--encode f16 needs --format exr, ktx2 or dds",
        ),
        (
            &["--format", "ktx2", "--half", "--encode", "r11g11b10"],
            "--half is --encode f16, which contradicts --encode r11g11b10",
        ),
        (
            &["--format", "dds", "--rgb9e5", "--encode", "f32"],
            "--rgb9e5 is --encode rgb9e5, which contradicts --encode f32",
        ),
        (
            &["--format", "exr", "--encode", "bc6h"],
            "--encode bc6h needs --format ktx2 or dds",
        ),
        (
            &[
                "--format",
                "hdr",
                "--encode",
                "bc6h",
                "--bc6h-quality",
                "slow",
            ],
            "--encode bc6h needs --format ktx2 or dds",
        ),
        (
            &["--format", "ktx2", "--bc6h-quality", "slow"],
            "--bc6h-quality applies to --encode bc6h, not --encode f32",
        ),
        (
            &["--format", "dds", "--rgb9e5", "--bc6h-quality", "fast"],
            "--bc6h-quality applies to --encode bc6h, not --rgb9e5",
        ),
        (
            &[
                "--format",
                "ktx2",
                "--encode",
                "bc6h",
                "--bc6h-quality",
                "best",
            ],
            "best",
        ),
        (&["--format", "ktx2", "--encode", "bc7"], "bc7"),
        (&["--format", "ktx2", "--half", "--rgb9e5"], "--half"),
    ];
    for (extra, message) in cases {
        let mut args = vec![s(&input), "-o", s(&out)];
        args.extend_from_slice(extra);
        assert_usage_error(&prefilter(&args), message);
        assert!(!out.exists(), "{extra:?} wrote something");
    }
}

#[test]
fn zstd_outside_ktx2_or_outside_1_to_22_is_a_one_line_usage_error() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let out = tmp.path().join("out");
    let range = "is not a Zstandard level from 1 to 22";
    let cases: [(&[&str], &str); 8] = [
        (&["--zstd", "19"], "--zstd needs --format ktx2"),
        (
            &["--format", "dds", "--zstd", "19"],
            "--zstd needs --format ktx2",
        ),
        (
            &["--format", "hdr", "--zstd", "1"],
            "--zstd needs --format ktx2",
        ),
        (
            &["--format", "ktx2", "--zstd", "0"],
            "0 is not a Zstandard level",
        ),
        (&["--format", "ktx2", "--zstd", "23"], range),
        (&["--format", "ktx2", "--zstd", "-3"], range),
        (
            &["--format", "ktx2", "--zstd", "high"],
            "is not a Zstandard level",
        ),
        (&["--format", "ktx2", "--zstd"], "--zstd"),
    ];
    for (extra, message) in cases {
        let mut args = vec![s(&input), "-o", s(&out)];
        args.extend_from_slice(extra);
        assert_usage_error(&prefilter(&args), message);
        assert!(!out.exists(), "{extra:?} wrote something");
    }
}

#[test]
fn the_aliases_write_the_bytes_of_their_encodings() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let run = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut args = vec![s(&input), "-o", s(&out), "--shininess", "10"];
        args.extend_from_slice(extra);
        run_prefilter_ok(&args);
        out
    };
    let pairs: [(&[&str], &[&str], &str); 4] = [
        (
            &["--format", "dds", "--half"],
            &["--format", "dds", "--encode", "f16"],
            "dds",
        ),
        (
            &["--format", "exr", "--half"],
            &["--format", "exr", "--encode", "f16"],
            "exr",
        ),
        (
            &["--format", "ktx2", "--rgb9e5"],
            &["--format", "ktx2", "--encode", "rgb9e5"],
            "ktx2",
        ),
        (
            &["--format", "ktx2"],
            &["--format", "ktx2", "--encode", "f32"],
            "ktx2",
        ),
    ];
    // What each pair's manifest records as the encoding: the container
    // files name it, EXR's is `half` alone.
    let recorded = [Some("f16"), None, Some("rgb9e5"), Some("f32")];
    for (k, (alias, encode, ext)) in pairs.into_iter().enumerate() {
        let a = run(&format!("alias{k}"), alias);
        let b = run(&format!("encode{k}"), encode);
        for dir in [&a, &b] {
            let manifest: serde_json::Value =
                serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
            let params = &manifest["params"];
            assert_eq!(params["encode"].as_str(), recorded[k], "{alias:?}");
            assert_eq!(
                params["half"].as_bool(),
                Some(recorded[k] == Some("f16") || k == 1)
            );
        }
        for file in ["irradiance", "reflection_s10"] {
            let name = format!("{file}.{ext}");
            assert_eq!(
                std::fs::read(a.join(&name)).unwrap(),
                std::fs::read(b.join(&name)).unwrap(),
                "{alias:?} against {encode:?}: {name}"
            );
        }
    }
    // --half --encode f16 agree, so they are allowed together.
    run("both", &["--format", "ktx2", "--half", "--encode", "f16"]);
}

/// The count of channel values the float32 file holds below 0 (or NaN)
/// and above the maxima `max` (R11G11B10's 65024, 65024, 64512; BC6H's
/// 65504), and the largest of the latter.
fn out_of_range(levels: &[EnvMap], max: [f32; 3]) -> (usize, usize, f32) {
    let (mut neg, mut over, mut largest) = (0, 0, 0.0f32);
    for level in levels {
        for t in level.texels() {
            for c in 0..3 {
                if t[c].is_nan() || t[c] < 0.0 {
                    neg += 1;
                } else if t[c] > max[c] {
                    over += 1;
                    largest = largest.max(t[c]);
                }
            }
        }
    }
    (neg, over, largest)
}

#[test]
fn r11g11b10_and_bc6h_warn_once_per_file_of_clamped_and_negative_values() {
    let tmp = crate::common::tempdir();
    // A sun of 1e6 over a sky of about 1: the sharp lobe's peak is far
    // above 65024.
    let sunny = write_small_probe(tmp.path(), 32, 0.97, 1e6);
    // A map negative where x < 0: its irradiance is negative there.
    let signed = tmp.path().join("signed.exr");
    let map = EnvMap::from_fn(
        Grid::Equirect {
            width: 32,
            height: 16,
        },
        |d| [(10.0 * d.x) as f32, 1.0, 1.0],
    );
    write_map(&map, &signed, &Default::default()).unwrap();
    for (input, extra) in [
        (&sunny, &["--shininess", "200", "--no-irradiance"][..]),
        (&signed, &["--no-irradiance", "--shininess", "1"][..]),
        (
            &sunny,
            &[
                "--mip-chain",
                "--size",
                "16",
                "--mip-count",
                "3",
                "--no-irradiance",
            ][..],
        ),
    ] {
        for (encode, name, max) in [
            ("r11g11b10", "R11G11B10", [65024.0f32, 65024.0, 64512.0]),
            ("bc6h", "BC6H", [65504.0; 3]),
        ] {
            let f32_dir = tmp.path().join("f32");
            let r11_dir = tmp.path().join("r11");
            let base = [s(input), "--format", "ktx2"];
            let mut a: Vec<&str> = base.to_vec();
            a.extend_from_slice(&["-o", s(&f32_dir)]);
            a.extend_from_slice(extra);
            run_prefilter_ok(&a);
            let mut b: Vec<&str> = base.to_vec();
            b.extend_from_slice(&["-o", s(&r11_dir), "--encode", encode]);
            b.extend_from_slice(extra);
            let run = prefilter(&b);
            assert!(run.status.success(), "{}", stderr(&run));
            let err = stderr(&run);
            let files: Vec<String> = files_in(&f32_dir)
                .into_iter()
                .filter(|f| f.ends_with(".ktx2"))
                .collect();
            assert_eq!(files.len(), 1, "{files:?}");
            let levels = read_levels(&f32_dir.join(&files[0]), &ReadOptions::default()).unwrap();
            let (neg, over, largest) = out_of_range(&levels, max);
            assert!(neg > 0 || over > 0, "{extra:?}: the case tests nothing");
            let clamp_lines: Vec<&str> = err.lines().filter(|l| l.contains("clamped")).collect();
            let neg_lines: Vec<&str> = err.lines().filter(|l| l.contains("stored as 0")).collect();
            if over > 0 {
                assert_eq!(clamp_lines.len(), 1, "{err}");
                let line = clamp_lines[0];
                assert!(line.contains(&files[0]), "{line}");
                assert!(
                    line.contains(&format!(" {over} channel values above {name}'s maximum")),
                    "{line} (expected {over})"
                );
                assert!(
                    line.ends_with(&format!("the largest is {largest}")),
                    "{line}"
                );
            } else {
                assert!(clamp_lines.is_empty(), "{err}");
            }
            if neg > 0 {
                assert_eq!(neg_lines.len(), 1, "{err}");
                assert!(
                    neg_lines[0].contains(&format!(" {neg} negative or NaN channel values")),
                    "{} (expected {neg})",
                    neg_lines[0]
                );
            } else {
                assert!(neg_lines.is_empty(), "{err}");
            }
            std::fs::remove_dir_all(&f32_dir).unwrap();
            std::fs::remove_dir_all(&r11_dir).unwrap();
        }
    }
}

#[test]
fn the_manifest_records_the_bc6h_quality_only_for_bc6h() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let cases: [(&[&str], Option<&str>); 4] = [
        (&["--encode", "bc6h"], Some("normal")),
        (
            &["--encode", "bc6h", "--bc6h-quality", "slow"],
            Some("slow"),
        ),
        (
            &["--encode", "bc6h", "--bc6h-quality", "fast"],
            Some("fast"),
        ),
        (&["--encode", "r11g11b10"], None),
    ];
    let mut written = Vec::new();
    for (k, (extra, quality)) in cases.into_iter().enumerate() {
        let out = tmp.path().join(format!("out{k}"));
        let mut args = vec![s(&input), "-o", s(&out), "--format", "dds"];
        args.extend_from_slice(&["--shininess", "10", "--size", "8"]);
        args.extend_from_slice(extra);
        run_prefilter_ok(&args);
        let manifest: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
        assert_eq!(
            manifest["params"]["bc6h_quality"].as_str(),
            quality,
            "{extra:?}"
        );
        written.push(std::fs::read(out.join("reflection_s10.dds")).unwrap());
    }
    // Each quality is its own search: fast differs from normal here.
    assert_ne!(written[0], written[2]);
}

#[test]
fn compare_reads_every_encoding_back_and_reports_its_error() {
    let tmp = crate::common::tempdir();
    // Values from 1 to 3.25 (a direction chain): R11G11B10 rounds each to
    // within 2^-7 (R, G) or 2^-6 (B) of itself, f16 to 2^-11 (the bound 2^-10 leaves room for compare dividing by the mean), RGB9E5's
    // step 2^-7 at these exponents to within 2^-8 / 1; BC6H, lossy, 2.9 %
    // here, where each channel follows its own axis and a block's region
    // holds one line of colour: bounded at 5 % (tests/formats/bc6h.rs).
    let chain: Vec<EnvMap> = (0..3)
        .map(|m| {
            EnvMap::from_fn(Grid::Cube { size: 8 >> m }, |d| {
                [
                    (d.x + 2.0) as f32 + m as f32 / 4.0,
                    (d.y + 2.0) as f32,
                    (d.z + 2.0) as f32,
                ]
            })
        })
        .collect();
    for ext in ["ktx2", "dds"] {
        let reference = tmp.path().join(format!("f32.{ext}"));
        write_levels(&chain, &reference, TexelFormat::Rgba32F, &[]).unwrap();
        for (format, bound) in [
            (TexelFormat::Rgba32F, 0.0),
            (TexelFormat::Rgba16F, 2f64.powi(-10)),
            (TexelFormat::Rgb9e5, 2f64.powi(-8)),
            (TexelFormat::R11g11b10, 2f64.powi(-6)),
            (TexelFormat::Bc6h(Bc6hQuality::Normal), 0.05),
        ] {
            let candidate = tmp.path().join(format!("{format:?}.{ext}"));
            write_levels(&chain, &candidate, format, &[]).unwrap();
            let run = crate::common::compare(&[s(&reference), s(&candidate), "--json"]);
            assert!(run.status.success(), "{}", stderr(&run));
            let value: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
            let rel = value["rows"][0]["rel_rmse"].as_f64().unwrap();
            if bound == 0.0 {
                assert_eq!(rel, 0.0, "{format:?} {ext}");
            } else {
                assert!(
                    rel > 0.0 && rel < bound,
                    "{format:?} {ext}: {rel} (bound {bound})"
                );
            }
        }
    }
}
