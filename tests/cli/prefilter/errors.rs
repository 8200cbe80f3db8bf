//! `prefilter`'s usage errors (exit 2) and bad inputs (exit 1): one line
//! on stderr that starts `error: ` and names the file or the flag, no
//! panic, nothing written; and the warnings a run gives and goes on.

use crate::common::{
    assert_one_line_error, assert_usage_error, files_in, prefilter, small_probe, stderr,
};
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_map, write_map, Manifest, ReadOptions, WriteOptions};
use std::path::Path;

#[test]
fn usage_errors_exit_2() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let i = input.to_str().unwrap();
    for args in [
        vec![i, "-o", "x", "--shininess", "0"],
        vec![i, "-o", "x", "--shininess", "ten"],
        vec![i, "-o", "x", "--size", "0"],
        vec![i, "-o", "x", "--bounds-tolerance", "2"],
        vec![i, "-o", "x", "--no-bounds", "--bounds-tolerance", "1e-3"],
        vec![i, "-o", "x", "--format", "hdr", "--half"],
        vec![i, "-o", "x", "--no-irradiance", "--shininess", ""],
        vec![i, "-o", "x", "--bogus"],
        vec![i],
    ] {
        let run = prefilter(&args);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {}", stderr(&run));
        // One line, clap's own errors included.
        let err = stderr(&run);
        assert_eq!(err.lines().count(), 1, "{args:?}: {err:?}");
        assert!(err.starts_with("error: "), "{args:?}: {err:?}");
    }
    assert!(!tmp.path().join("x").exists());
}

#[test]
fn negative_values_reach_the_value_checks() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let i = input.to_str().unwrap();
    for (flag, value, message) in [
        ("--shininess", "-3", "-3 is not a shininess above 0"),
        // Forms clap's own negative-number test does not recognise.
        ("--shininess", "-2.5,10", "-2.5 is not a shininess above 0"),
        ("--max-error", "-1", "\"-1\" is not an error target above 0"),
        (
            "--max-error",
            "-1e-3",
            "\"-1e-3\" is not an error target above 0",
        ),
        (
            "--bounds-tolerance",
            "-1",
            "\"-1\" is not a tolerance between 0 and 1",
        ),
    ] {
        let run = prefilter(&[i, "-o", "x", flag, value]);
        assert_usage_error(&run, message);
    }
    assert!(!tmp.path().join("x").exists());

    // A flag after a normal value is still a flag: --no-irradiance, --json
    // and -q are not taken as values.
    let out = tmp.path().join("out");
    let run = prefilter(&[
        i,
        "-o",
        out.to_str().unwrap(),
        "--method",
        "auto",
        "--shininess",
        "10",
        "--no-irradiance",
        "--max-error",
        "0.05",
        "--json",
        "--bounds-tolerance",
        "1e-4",
        "-q",
        "--size",
        "4",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let printed: Manifest = serde_json::from_slice(&run.stdout).expect("stdout is JSON");
    let kinds: Vec<&str> = printed.outputs.iter().map(|o| o.kind.as_str()).collect();
    assert_eq!(kinds, ["reflection"]);
}

#[test]
fn max_error_without_auto_warns_that_it_is_ignored() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let i = input.to_str().unwrap();
    let run_with = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut args = vec![i, "-o", out.to_str().unwrap(), "--shininess", "10"];
        args.extend(["--size", "4", "-q"]);
        args.extend(extra);
        let run = prefilter(&args);
        assert!(run.status.success(), "{extra:?}: {}", stderr(&run));
        stderr(&run)
    };
    // Given, but the method never reads it: one warning line, even with
    // -q (which silences bars and summaries, not warnings).
    for method in ["accurate", "sh", "mipmap"] {
        let err = run_with(method, &["--method", method, "--max-error", "0.05"]);
        assert_eq!(
            err,
            format!(
                "warning: --max-error only applies to --method reduced or auto; ignored with --method {method}\n"
            )
        );
    }
    // Not given: the default is not the user's target, nothing to say.
    assert_eq!(run_with("default", &[]), "");
    // Typed, even at the default value, it is given.
    let err = run_with("typed", &["--max-error", "0.01"]);
    assert!(err.contains("--max-error only applies"), "{err}");
    // Where it applies, nothing to warn about.
    assert_eq!(
        run_with("auto", &["--method", "auto", "--max-error", "0.05"]),
        ""
    );
    assert_eq!(
        run_with("reduced", &["--method", "reduced", "--max-error", "0.05"]),
        ""
    );
    // The same for the SH and bounds flags, each with the methods that
    // read it.
    let err = run_with("bands", &["--method", "mipmap", "--sh-bands", "9"]);
    assert_eq!(
        err,
        "warning: --sh-bands only applies to --method sh or auto; ignored with --method mipmap\n"
    );
    let err = run_with(
        "bounds",
        &["--method", "sh", "--no-bounds", "--sh-window", "hann"],
    );
    assert_eq!(
        err,
        "warning: --no-bounds only applies to --method accurate, reduced or auto; ignored with --method sh\n"
    );
    assert_eq!(
        run_with(
            "auto-sh",
            &["--method", "auto", "--sh-bands", "9", "--no-bounds"]
        ),
        ""
    );
    assert_eq!(run_with("accurate", &["--bounds-tolerance", "1e-4"]), "");
    // --sh-coefficients reads --sh-bands with any method.
    let json = tmp.path().join("c.json");
    let args = ["--method", "mipmap", "--sh-bands", "3", "--sh-coefficients"];
    let mut args = args.to_vec();
    args.push(json.to_str().unwrap());
    assert_eq!(run_with("coefficients", &args), "");
}

#[test]
fn infinite_values_are_called_infinite() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let i = input.to_str().unwrap();
    for (flag, value, message) in [
        // 1e400 overflows f64 to infinity: it is not "not above 0".
        ("--shininess", "1e400", "1e400 is not a finite shininess"),
        ("--shininess", "10,inf", "inf is not a finite shininess"),
        ("--shininess", "NaN", "NaN is not a finite shininess"),
        ("--shininess", "-1e400", "-1e400 is not a finite shininess"),
        (
            "--max-error",
            "1e400",
            "\"1e400\" is not a finite error target",
        ),
        (
            "--bounds-tolerance",
            "inf",
            "\"inf\" is not a finite tolerance",
        ),
    ] {
        let run = prefilter(&[i, "-o", "x", flag, value]);
        assert_usage_error(&run, message);
    }
    assert!(!tmp.path().join("x").exists());
}

#[test]
fn one_shininess_typed_two_ways_is_a_usage_error() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    let i = input.to_str().unwrap();
    let out = tmp.path().join("out");
    let o = out.to_str().unwrap();
    let run = prefilter(&[i, "-o", o, "--shininess", "10,10.0,1e1", "--size", "4"]);
    let err = assert_usage_error(&run, "--shininess: 10 and 10.0 are the same shininess");
    assert_eq!(err.lines().count(), 1, "{err:?}");
    // Across repeated flags too.
    let run = prefilter(&[i, "-o", o, "--shininess", "2.5", "--shininess", "2.50"]);
    assert_usage_error(&run, "2.5 and 2.50 are the same shininess");
    assert!(!out.exists());

    // The same text twice is still one output, silently.
    let run = prefilter(&[i, "-o", o, "--shininess", "10,10", "--size", "4", "-q"]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert_eq!(stderr(&run), "");
    assert_eq!(
        files_in(&out),
        ["irradiance.exr", "manifest.json", "reflection_s10.exr"]
    );
}

/// Runs a bad input into a folder that already holds an `irradiance.exr`,
/// and checks it fails cleanly and leaves that file as it was.
fn bad_input(input: &Path, extra: &[&str], file: &str) -> String {
    let out = input.parent().unwrap().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("irradiance.exr"), b"old").unwrap();
    let mut args = vec![input.to_str().unwrap(), "-o", out.to_str().unwrap()];
    args.extend(extra);
    let err = assert_one_line_error(&prefilter(&args), 1, file);
    assert_eq!(files_in(&out), ["irradiance.exr"], "{err}");
    assert_eq!(std::fs::read(out.join("irradiance.exr")).unwrap(), b"old");
    err
}

#[test]
fn missing_and_empty_files() {
    let tmp = crate::common::tempdir();
    bad_input(&tmp.path().join("missing.hdr"), &[], "missing.hdr");
    std::fs::write(tmp.path().join("empty.hdr"), b"").unwrap();
    let err = bad_input(&tmp.path().join("empty.hdr"), &[], "empty.hdr");
    assert!(err.contains("empty"), "{err}");
}

#[test]
fn truncated_files() {
    let tmp = crate::common::tempdir();
    let root = crate::common::in_repo("");
    for (source, name) in [
        ("samples/venice_sunset_1k.hdr", "cut.hdr"),
        ("tests/data/sunset.exr", "cut.exr"),
    ] {
        let bytes = std::fs::read(root.join(source)).unwrap();
        let path = tmp.path().join(name);
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        bad_input(&path, &[], name);
    }
}

#[test]
fn a_1000_by_512_equirect_is_refused() {
    let tmp = crate::common::tempdir();
    let path = tmp.path().join("probe.hdr");
    let mut bytes = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 512 +X 1000\n".to_vec();
    bytes.extend(std::iter::repeat_n([128u8, 128, 128, 128], 1000 * 512).flatten());
    std::fs::write(&path, bytes).unwrap();
    let err = bad_input(&path, &[], "probe.hdr");
    assert!(err.contains("1000x512 fits no layout"), "{err}");
    let err = bad_input(&path, &["--input-layout", "equirect"], "probe.hdr");
    assert!(
        err.contains("width 1000 and height 512 are not 2N x N (equirect)"),
        "{err}"
    );
}

#[test]
fn an_exr_without_rgb_is_unsupported() {
    use exr::prelude::*;
    let tmp = crate::common::tempdir();
    let path = tmp.path().join("depth.exr");
    let channels = SpecificChannels::build()
        .with_channel("Z")
        .with_pixel_fn(|_: Vec2<usize>| (1.0f32,));
    Image::from_channels((16, 8), channels)
        .write()
        .to_file(&path)
        .unwrap();
    let err = bad_input(&path, &[], "depth.exr");
    assert!(err.contains("unsupported") && err.contains('Z'), "{err}");
}

#[test]
fn nan_pixels_are_an_error_unless_sanitized() {
    let tmp = crate::common::tempdir();
    // A smooth field, so that "the other texels unchanged" means something,
    // with one NaN and one infinite channel.
    let clean = EnvMap::from_fn(Grid::equirect(8), |d| {
        [
            (1.0 + 0.5 * d.x) as f32,
            (1.2 + 0.3 * d.y) as f32,
            (0.8 + 0.4 * d.z) as f32,
        ]
    });
    let mut map = clean.clone();
    map.texels_mut()[19][0] = f32::NAN;
    map.texels_mut()[40][1] = f32::INFINITY;
    let path = tmp.path().join("nan.exr");
    write_map(&map, &path, &WriteOptions::default()).unwrap();
    let err = bad_input(&path, &[], "nan.exr");
    assert!(
        err.contains("2 texels are NaN or infinite") && err.contains("column 3, row 1"),
        "{err}"
    );

    let out = tmp.path().join("clean");
    let run = prefilter(&[
        path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--sanitize",
        "--size",
        "4",
        "--shininess",
        "10",
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(
        stderr(&run).contains("--sanitize set 2 texels"),
        "{}",
        stderr(&run)
    );
    // What the outputs must be: the prefiltered map whose two bad channels
    // are 0 and every other value as written, by the f64 twin
    // (tests/common). The kernel is within 1e-6 + 3e-7 s of it (4e-6 at
    // s = 10); allowed 1e-5. Had the bad channels become 1 instead of 0,
    // or a neighbour been touched, the outputs would move by ~1e-3.
    let mut want = clean.clone();
    want.texels_mut()[19][0] = 0.0;
    want.texels_mut()[40][1] = 0.0;
    let mut wrong = clean;
    wrong.texels_mut()[19][0] = 1.0;
    wrong.texels_mut()[40][1] = 1.0;
    let (twin, wrong_twin) = (
        crate::common::Twin::new(&want),
        crate::common::Twin::new(&wrong),
    );
    for (file, exponent) in [("irradiance.exr", 1.0), ("reflection_s10.exr", 10.0)] {
        let got = read_map(&out.join(file), &ReadOptions::default()).unwrap();
        let mut far = 0.0f64;
        for (t, &(r, _)) in crate::common::sphere_texels(got.grid()).iter().enumerate() {
            let right = twin.value(exponent, Some(1e-5), r).rgb;
            let other = wrong_twin.value(exponent, Some(1e-5), r).rgb;
            for c in 0..3 {
                let g = got.texels()[t][c] as f64;
                assert!(
                    (g - right[c]).abs() <= 1e-5 * right[c],
                    "{file} texel {t} channel {c}: {g} vs {} with the bad values at 0",
                    right[c]
                );
                far = far.max((g - other[c]).abs() / other[c]);
            }
        }
        assert!(far > 1e-4, "{file}: 0 and 1 are not told apart ({far:e})");
    }
}

#[test]
fn negative_values_warn_with_their_count() {
    let root = crate::common::in_repo("");
    let tmp = crate::common::tempdir();
    let out = tmp.path().join("out");
    let input = root.join("tests/data/park.exr");
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--size",
        "4",
        "--shininess",
        "10",
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let err = stderr(&run);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("warning: ") && err.contains("park.exr") && err.contains("negative"),
        "{err}"
    );
}

#[test]
fn an_unwritable_output_folder_fails_cleanly() {
    let tmp = crate::common::tempdir();
    let input = small_probe(tmp.path());
    // A regular file where the folder should be: even root cannot write
    // under it.
    let blocker = tmp.path().join("blocker");
    std::fs::write(&blocker, b"x").unwrap();
    let out = blocker.join("out");
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--size",
        "4",
    ]);
    assert_one_line_error(&run, 1, "blocker");
    assert_eq!(std::fs::read(&blocker).unwrap(), b"x");
}

#[test]
fn mip_chain_and_container_usage_errors() {
    let tmp = crate::common::tempdir();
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
            &["--format", "exr", "--rgb9e5"],
            "--rgb9e5 needs --format ktx2 or dds",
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
fn env_usage_errors() {
    let tmp = crate::common::tempdir();
    let probe = crate::common::write_small_probe(tmp.path(), 16, 2.0, 0.0);
    let out = tmp.path().join("out");
    let p = probe.to_str().unwrap();
    let o = out.to_str().unwrap();
    let chain = ["--format", "env", "--lobe", "ggx", "--mip-chain"];
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        chain.iter().copied().chain(extra.iter().copied()).collect()
    };
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--format", "env"],
            "--format env needs --lobe ggx --mip-chain",
        ),
        (
            vec!["--format", "env", "--lobe", "ggx"],
            "--format env needs --lobe ggx --mip-chain",
        ),
        (
            vec!["--format", "env", "--mip-chain"],
            "--format env needs --lobe ggx --mip-chain",
        ),
        (with(&["--encode", "f16"]), "--encode f16 does not apply"),
        // Even the default encoding, typed: the file fixes it.
        (with(&["--encode", "f32"]), "--encode f32 does not apply"),
        (with(&["--half"]), "--half does not apply"),
        (with(&["--mip-count", "3"]), "--mip-count"),
        (
            with(&["--roughness-ladder", "filament"]),
            "--roughness-ladder",
        ),
        (with(&["--roughness", "0,0.5,1"]), "a --roughness list"),
        (with(&["--size", "24"]), "power of two, not 24"),
        (
            with(&["--layout", "faces"]),
            "--layout faces does not apply",
        ),
    ];
    for (extra, message) in cases {
        let mut args = vec![p, "-o", o];
        args.extend_from_slice(&extra);
        crate::common::assert_usage_error(&prefilter(&args), message);
        assert!(!out.exists(), "{extra:?} wrote something");
    }
}
