//! The `prefilter` binary as a user runs it: exit codes, one-line errors,
//! files written all or nothing (CONVENTIONS.md section 7).

use crate::common::assert_usage_error;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{read_map, write_map, Manifest, ReadOptions, WriteOptions};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn prefilter(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_prefilter"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A failed run: the exit code, one line on stderr that starts `error: `
/// and names `file`, and no panic.
fn assert_one_line_error(out: &Output, code: i32, file: &str) -> String {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "not one line: {err:?}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains(file), "{err:?} does not name {file}");
    err
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

/// A small smooth probe with a bright spot, written as `.exr`.
fn small_probe(dir: &Path) -> PathBuf {
    crate::common::write_small_probe(dir, 32, 0.97, 50.0)
}

#[test]
fn a_run_writes_every_output_and_the_manifest() {
    let tmp = tempfile::tempdir().unwrap();
    let input = small_probe(tmp.path());
    let out = tmp.path().join("out");
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--shininess",
        "10,2.5",
        "--size",
        "8",
        "--quiet",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert_eq!(
        files_in(&out),
        [
            "irradiance.exr",
            "manifest.json",
            "reflection_s10.exr",
            "reflection_s2.5.exr"
        ]
    );
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(manifest.tool, "prefilter");
    assert_eq!(manifest.method, "accurate");
    let kinds: Vec<(&str, Option<f64>, &str, usize, usize)> = manifest
        .outputs
        .iter()
        .map(|o| {
            (
                o.kind.as_str(),
                o.shininess,
                o.path.as_str(),
                o.width,
                o.height,
            )
        })
        .collect();
    assert_eq!(
        kinds,
        [
            ("irradiance", None, "irradiance.exr", 16, 8),
            ("reflection", Some(10.0), "reflection_s10.exr", 16, 8),
            ("reflection", Some(2.5), "reflection_s2.5.exr", 16, 8),
        ]
    );
    let text = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(text.contains("\"shininess\": 10,"), "{text}");
    let map = read_map(&out.join("reflection_s10.exr"), &ReadOptions::default()).unwrap();
    assert_eq!(map.grid(), Grid::equirect(8));
}

#[test]
fn json_summary_on_stdout_is_the_manifest() {
    let tmp = tempfile::tempdir().unwrap();
    let input = small_probe(tmp.path());
    let out = tmp.path().join("out");
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--shininess",
        "4",
        "--size",
        "4",
        "--json",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let printed: Manifest = serde_json::from_slice(&run.stdout).expect("stdout is JSON");
    assert_eq!(printed, Manifest::read(&out.join("manifest.json")).unwrap());
}

#[test]
fn cube_layouts_on_disk() {
    let tmp = tempfile::tempdir().unwrap();
    let input = small_probe(tmp.path());
    let cross = tmp.path().join("cross");
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        cross.to_str().unwrap(),
        "--shininess",
        "10",
        "--size",
        "4",
        "--layout",
        "cross",
        "--format",
        "hdr",
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let manifest = Manifest::read(&cross.join("manifest.json")).unwrap();
    assert_eq!(
        (
            manifest.outputs[1].path.as_str(),
            manifest.outputs[1].width,
            manifest.outputs[1].height
        ),
        ("reflection_s10.hdr", 16, 12)
    );
    let back = read_map(&cross.join("reflection_s10.hdr"), &ReadOptions::default()).unwrap();
    assert_eq!(back.grid(), Grid::Cube { size: 4 });

    let faces = tmp.path().join("faces");
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        faces.to_str().unwrap(),
        "--no-irradiance",
        "--shininess",
        "10",
        "--size",
        "4",
        "--layout",
        "faces",
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let manifest = Manifest::read(&faces.join("manifest.json")).unwrap();
    let out = &manifest.outputs[0];
    let want: Vec<String> = ["px", "nx", "py", "ny", "pz", "nz"]
        .iter()
        .map(|f| format!("reflection_s10_{f}.exr"))
        .collect();
    assert_eq!(out.faces.as_ref(), Some(&want));
    assert_eq!(
        (out.path.as_str(), out.width, out.height),
        ("reflection_s10_px.exr", 4, 4)
    );
    assert_eq!(files_in(&faces).len(), 7);
}

/// Every file `prefilter` wrote into `dir` but the manifest (whose
/// `seconds` are timings), by name, with its bytes.
fn written_files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    files_in(dir)
        .into_iter()
        .filter(|name| name != "manifest.json")
        .map(|name| {
            let bytes = std::fs::read(dir.join(&name)).unwrap();
            (name, bytes)
        })
        .collect()
}

#[test]
fn output_bytes_do_not_depend_on_the_thread_count() {
    // CONVENTIONS section 8: same inputs and flags, same output bytes,
    // whatever the thread count. Every method, every output layout and
    // every format, run with 1 and with 2 threads, must write the same
    // files, byte for byte (irradiance and two reflection maps, one of a
    // fractional shininess; auto picks per output, so its run mixes
    // methods). 36 pairs of runs on a 64 x 32 probe at size 8 (22 s on two
    // cores loaded by other builds).
    let tmp = tempfile::tempdir().unwrap();
    let input = small_probe(tmp.path());
    let mut runs = 0;
    for method in ["accurate", "sh", "mipmap", "auto"] {
        for layout in ["equirect", "cross", "faces"] {
            for format in [
                &["--format", "exr"][..],
                &["--format", "exr", "--half"],
                &["--format", "hdr"],
            ] {
                let mut written = Vec::new();
                for threads in ["1", "2"] {
                    let out = tmp
                        .path()
                        .join(format!("{method}-{layout}-{}-{threads}", format.len()));
                    let mut args = vec![
                        input.to_str().unwrap(),
                        "-o",
                        out.to_str().unwrap(),
                        "--method",
                        method,
                        "--layout",
                        layout,
                        "--shininess",
                        "80,2.5",
                        "--size",
                        "8",
                        "--sh-bands",
                        "12",
                        "--threads",
                        threads,
                        "-q",
                    ];
                    args.extend_from_slice(format);
                    let run = prefilter(&args);
                    assert!(run.status.success(), "{args:?}: {}", stderr(&run));
                    written.push(written_files(&out));
                    runs += 1;
                    if method == "auto" {
                        let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
                        let mut used: Vec<String> =
                            manifest.outputs.iter().map(|o| o.method.clone()).collect();
                        used.sort();
                        used.dedup();
                        assert!(used.len() > 1, "auto used only {used:?}");
                    }
                }
                let what = format!("--method {method} --layout {layout} {format:?}");
                let names = |w: &[(String, Vec<u8>)]| -> Vec<String> {
                    w.iter().map(|(n, _)| n.clone()).collect()
                };
                assert_eq!(names(&written[0]), names(&written[1]), "{what}: file names");
                // Three maps; six files each as faces.
                let per_map = if layout == "faces" { 6 } else { 1 };
                assert_eq!(
                    written[0].len(),
                    3 * per_map,
                    "{what}: {:?}",
                    names(&written[0])
                );
                for ((name, one), (_, two)) in written[0].iter().zip(&written[1]) {
                    assert!(one == two, "{what}: {name} differs between 1 and 2 threads");
                }
            }
        }
    }
    assert_eq!(runs, 72);
}

#[test]
fn container_and_strip_bytes_do_not_depend_on_the_thread_count() {
    // The same rule for the layouts and containers of issue 12: the
    // vertical cross and both strips, KTX2 (float, half, RGB9E5, a mip
    // chain) and DDS (float, half), every method, 1 and 2 threads.
    let tmp = tempfile::tempdir().unwrap();
    let input = small_probe(tmp.path());
    let cases: [&[&str]; 9] = [
        &["--layout", "vcross"],
        &["--layout", "hstrip"],
        &["--layout", "vstrip"],
        &["--format", "ktx2"],
        &["--format", "ktx2", "--half"],
        &["--format", "ktx2", "--rgb9e5"],
        &["--format", "ktx2", "--mip-chain", "--mip-count", "3"],
        &["--format", "dds"],
        &["--format", "dds", "--half"],
    ];
    for method in ["accurate", "sh", "mipmap", "auto"] {
        for (k, extra) in cases.iter().enumerate() {
            let mut written = Vec::new();
            for threads in ["1", "2"] {
                let out = tmp.path().join(format!("{method}-{k}-{threads}"));
                let mut args = vec![
                    input.to_str().unwrap(),
                    "-o",
                    out.to_str().unwrap(),
                    "--method",
                    method,
                    "--size",
                    "8",
                    "--sh-bands",
                    "12",
                    "--threads",
                    threads,
                    "-q",
                ];
                args.extend_from_slice(extra);
                if !extra.contains(&"--mip-chain") {
                    args.extend_from_slice(&["--shininess", "80,2.5"]);
                }
                let run = prefilter(&args);
                assert!(run.status.success(), "{args:?}: {}", stderr(&run));
                written.push(written_files(&out));
            }
            assert_eq!(written[0].len(), if k == 6 { 2 } else { 3 }, "{extra:?}");
            for ((name, one), (_, two)) in written[0].iter().zip(&written[1]) {
                assert!(
                    one == two,
                    "--method {method} {extra:?}: {name} differs between 1 and 2 threads"
                );
            }
        }
    }
}

#[test]
fn help_and_version() {
    let help = prefilter(&["--help"]);
    assert_eq!(help.status.code(), Some(0));
    let text = String::from_utf8_lossy(&help.stdout);
    for flag in [
        "--shininess",
        "--size",
        "--layout",
        "--format",
        "--half",
        "--bounds-tolerance",
        "--no-bounds",
        "--threads",
        "--quiet",
        "--json",
        "--sanitize",
    ] {
        assert!(text.contains(flag), "--help lacks {flag}");
    }
    assert!(
        text.contains("[default: 10,80,320]") && text.contains("[default: 1e-5]")
            || text.contains("[default: 0.00001]"),
        "{text}"
    );
    let version = prefilter(&["--version"]);
    assert_eq!(version.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&version.stdout).contains(env!("CARGO_PKG_VERSION")));
}

#[test]
fn usage_errors_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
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
    let tmp = tempfile::tempdir().unwrap();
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
    let tmp = tempfile::tempdir().unwrap();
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
    let tmp = tempfile::tempdir().unwrap();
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
    let tmp = tempfile::tempdir().unwrap();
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
    let tmp = tempfile::tempdir().unwrap();
    bad_input(&tmp.path().join("missing.hdr"), &[], "missing.hdr");
    std::fs::write(tmp.path().join("empty.hdr"), b"").unwrap();
    let err = bad_input(&tmp.path().join("empty.hdr"), &[], "empty.hdr");
    assert!(err.contains("empty"), "{err}");
}

#[test]
fn truncated_files() {
    let tmp = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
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
    let tmp = tempfile::tempdir().unwrap();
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
    let tmp = tempfile::tempdir().unwrap();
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
    let tmp = tempfile::tempdir().unwrap();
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
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().unwrap();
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
    let tmp = tempfile::tempdir().unwrap();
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
fn sh_and_auto_record_their_method_and_why() {
    let tmp = tempfile::tempdir().unwrap();
    let input = small_probe(tmp.path());
    let out = tmp.path().join("out");
    let coefficients = tmp.path().join("sh.json");
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--method",
        "auto",
        "--shininess",
        "10,1000",
        "--size",
        "8",
        "--sh-bands",
        "9",
        "--max-error",
        "0.05",
        "--sh-coefficients",
        coefficients.to_str().unwrap(),
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(manifest.method, "auto");
    let methods: Vec<&str> = manifest.outputs.iter().map(|o| o.method.as_str()).collect();
    // 9 bands hold the clamped cosine and s = 10 within 5 % (point-light
    // truncation 1.9 % and 1.4 %) but not s = 1000 (96 %).
    assert_eq!(methods, ["sh", "sh", "accurate"], "{manifest:?}");
    assert!(manifest.outputs.iter().all(|o| o.why.is_some()));
    // The coefficients file's projection is on all 9 bands and free; each
    // output reconstructs on the fewest within 5 %. For the clamped cosine
    // (rho = 1, 2/3, 1/4, 0, -1/24; energy 8/3 in all) 5 bands miss
    // sqrt(1 - (1 + 4/3 + 5/16 + 9/576) / (8/3)) = 4.4 %, 3 miss 8.8 %.
    let why = |i: usize| manifest.outputs[i].why.as_deref().unwrap();
    let irradiance = manifest.outputs[0].sh.as_ref().unwrap();
    assert_eq!(irradiance["bands"], 5, "{}", why(0));
    assert_eq!(irradiance["window_applied"], false);
    assert!(why(0).starts_with("sh (5 bands): "), "{}", why(0));
    assert!(
        why(0).contains("the run's own projection (9 bands)"),
        "{}",
        why(0)
    );
    let lobe = lightprobe::prefilter::Lobe::Phong { shininess: 10.0 };
    let grid = read_map(&input, &ReadOptions::default()).unwrap().grid();
    let fewest = (1..=9)
        .find(|&b| lightprobe::prefilter::expected_sh_error(lobe, grid, b) <= 0.05)
        .unwrap();
    assert_eq!(manifest.outputs[1].sh.as_ref().unwrap()["bands"], fewest);
    assert!(
        why(1).starts_with(&format!("sh ({fewest} bands): ")),
        "{}",
        why(1)
    );
    assert!(manifest.outputs[2].sh.is_none());
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&coefficients).unwrap()).unwrap();
    assert_eq!(json["bands"], 9);
    assert_eq!(json["coefficients"].as_array().unwrap().len(), 81);
    assert!(json["basis"]
        .as_str()
        .unwrap()
        .contains("without Condon-Shortley"));

    let bad = prefilter(&[input.to_str().unwrap(), "-o", "x", "--sh-window", "hamming"]);
    assert_eq!(bad.status.code(), Some(2));
    let bad = prefilter(&[input.to_str().unwrap(), "-o", "x", "--sh-bands", "0"]);
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn reduced_records_its_level_and_what_it_measured() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/venice_sunset_1k.hdr");
    let run = prefilter(&[
        sample.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--method",
        "reduced",
        "--shininess",
        "100",
        "--no-irradiance",
        "--size",
        "64",
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    assert_eq!(manifest.method, "reduced");
    let output = &manifest.outputs[0];
    assert_eq!(output.method, "reduced", "{:?}", output.why);
    let reduced = output.reduced.as_ref().expect("the level and the check");
    // s = 100: a check lattice of ceil((pi / 2) 10) = 16 a side; the
    // 1024 x 512 input's level j has 512 >> j rows.
    assert_eq!(reduced["check_size"], 16);
    let level = reduced["level"].as_u64().unwrap();
    assert!(level >= 1);
    assert_eq!(reduced["input_side"], 512 >> level);
    let measured = reduced["measured_error"].as_f64().unwrap();
    assert!(measured > 0.0 && measured <= 0.01, "{measured}");
    let why = output.why.as_deref().unwrap();
    assert!(
        why.starts_with(&format!("reduced: level {level} ")),
        "{why}"
    );
}

#[test]
fn auto_prints_expected_times_that_differ_as_different() {
    // A target of 1.2 (120 %) lets SH hold s = 1000 from this 64 x 32
    // probe on about 31 of the 100 bands allowed (the midpoint term is
    // 57 % here, and 30 bands miss 64 % of the lobe, 35 bands 54 %), whose
    // projection alone is 2048 texels x ~960 coefficients, about 0.2 ms,
    // while accurate's cone covers 0.6 % of the sphere, about a
    // microsecond: accurate wins on time, so the reason is the time
    // comparison. Two decimals of a second printed both as 0.00 s.
    let tmp = tempfile::tempdir().unwrap();
    let input = small_probe(tmp.path());
    let out = tmp.path().join("out");
    let run = prefilter(&[
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--method",
        "auto",
        "--max-error",
        "1.2",
        "--sh-bands",
        "100",
        "--no-irradiance",
        "--shininess",
        "1000",
        "--size",
        "8",
        "--threads",
        "1",
        "-q",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    let why = manifest.outputs[0].why.as_deref().unwrap();
    let times = why
        .strip_prefix("accurate: expected ")
        .and_then(|rest| rest.split_once(", faster than sh's "))
        .and_then(|(accurate, rest)| Some((accurate, rest.strip_suffix(" bands")?)))
        .and_then(|(accurate, rest)| Some((accurate, rest.rsplit_once(" on ")?)));
    let (accurate, (sh, bands)) = times.unwrap_or_else(|| panic!("{why}"));
    let bands: usize = bands.parse().unwrap_or_else(|_| panic!("{why}"));
    assert!(bands > 25 && bands < 40, "{why}");
    assert_ne!(accurate, sh, "{why}");
    // Both in milliseconds with two significant digits, the SH one the
    // larger (the figures themselves follow the measured rates).
    let ms = |t: &str| -> f64 {
        let v = t.strip_suffix(" ms").unwrap_or_else(|| panic!("{why}"));
        v.parse().unwrap_or_else(|_| panic!("{why}"))
    };
    assert!(ms(accurate) < ms(sh), "{why}");
}
