//! The `compare` binary as a user runs it: reports, gates and exit codes
//! (CONVENTIONS.md section 7), folders written by the real `prefilter`.

use crate::common::assert_usage_error;
use lightprobe::compare::Report;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{write_map, WriteOptions};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn compare(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_compare"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn json_report(out: &Output) -> Report {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not a report ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// A failed run: the exit code, one `error: ` line naming `file`, no panic.
fn assert_one_line_error(out: &Output, code: i32, file: &str) -> String {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.lines().count(), 1, "not one line: {err:?}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains(file), "{err:?} does not name {file}");
    err
}

fn constant(dir: &Path, name: &str, height: usize, value: f32) -> PathBuf {
    let path = dir.join(name);
    let map = EnvMap::constant(Grid::equirect(height), [value; 3]);
    write_map(&map, &path, &WriteOptions::default()).expect("writes");
    path
}

/// A smooth probe with a bright spot, 32 x 16.
fn small_probe(dir: &Path) -> PathBuf {
    crate::common::write_small_probe(dir, 16, 0.95, 20.0)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_face_file_is_read_as_its_cube() {
    // A 1.1 cube written as six faces against a 1.0 equirect map: naming
    // any one face compares the whole cube, 10 % off.
    let tmp = tempfile::tempdir().unwrap();
    let y = constant(tmp.path(), "ref.exr", 8, 1.0);
    let cube = EnvMap::constant(Grid::Cube { size: 4 }, [1.1; 3]);
    let faces = WriteOptions {
        layout: lightprobe::io::Layout::Faces,
        ..WriteOptions::default()
    };
    write_map(&cube, &tmp.path().join("cube.exr"), &faces).unwrap();
    let run = compare(&[s(&y), s(&tmp.path().join("cube_ny.exr")), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let rel = json_report(&run).rows[0].pooled.rel_rmse;
    assert!((rel - 0.1).abs() < 1e-6, "{rel}");
}

#[test]
fn ten_percent_brighter_map_is_ten_percent_off_in_json() {
    let tmp = tempfile::tempdir().unwrap();
    let y = constant(tmp.path(), "ref.exr", 8, 1.0);
    // Another size: the candidate is resampled onto the reference's grid.
    let x = constant(tmp.path(), "cand.exr", 4, 1.1);
    let run = compare(&[s(&y), s(&x), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let value: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(value["version"], 1);
    let row = &value["rows"][0];
    assert!(row["kind"].is_null() && row["shininess"].is_null(), "{row}");
    assert_eq!(row["reference"], s(&y));
    assert_eq!(row["candidate"], s(&x));
    // 1.1 is not exact in f32: the error is that of 1.1f32.
    let expected = (1.1f32 as f64 - 1.0).abs();
    for r in [&row["rel_rmse"], &row["luminance"]["rel_rmse"]] {
        assert!((r.as_f64().unwrap() - expected).abs() < 1e-9, "{r}");
    }
    assert!((row["bias"].as_f64().unwrap() - expected).abs() < 1e-9);
    assert!(row["psnr_db"].is_number());
}

#[test]
fn identical_maps_have_no_psnr_and_pass_the_gates() {
    let tmp = tempfile::tempdir().unwrap();
    let y = constant(tmp.path(), "a.exr", 4, 2.0);
    let run = compare(&[
        s(&y),
        s(&y),
        "--json",
        "--max-rel-rmse",
        "0",
        "--max-abs",
        "0",
    ]);
    assert_eq!(run.status.code(), Some(0), "{}", stderr(&run));
    let report = json_report(&run);
    assert_eq!(report.rows[0].pooled.rel_rmse, 0.0);
    assert_eq!(report.rows[0].pooled.psnr_db, None);
    let value: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert!(value["rows"][0]["psnr_db"].is_null());
}

#[test]
fn markdown_is_the_default_and_csv_on_request() {
    let tmp = tempfile::tempdir().unwrap();
    let y = constant(tmp.path(), "a.exr", 4, 1.0);
    let x = constant(tmp.path(), "b.exr", 4, 1.5);
    let md = compare(&[s(&y), s(&x)]);
    assert!(md.status.success(), "{}", stderr(&md));
    let text = String::from_utf8(md.stdout).unwrap();
    // Header, separator, then R, G, B, RGB, Y.
    assert_eq!(text.lines().count(), 7, "{text}");
    assert!(text.lines().nth(5).unwrap().contains("| RGB | "), "{text}");
    assert!(text.contains("0.5000"), "{text}");
    let csv = compare(&[s(&y), s(&x), "--csv"]);
    let text = String::from_utf8(csv.stdout).unwrap();
    assert_eq!(text.lines().count(), 6, "{text}");
    let pooled: Vec<&str> = text.lines().nth(4).unwrap().split(',').collect();
    assert_eq!(pooled[4], "RGB");
    assert_eq!(pooled[6], "0.5", "rel_rmse: {text}");
}

#[test]
fn a_gate_exceeded_exits_3_naming_the_output() {
    let tmp = tempfile::tempdir().unwrap();
    let y = constant(tmp.path(), "ref.exr", 4, 1.0);
    let x = constant(tmp.path(), "drifted.exr", 4, 1.5);
    let run = compare(&[s(&y), s(&x), "--max-rel-rmse", "0.1", "--quiet"]);
    assert_eq!(run.status.code(), Some(3), "{}", stderr(&run));
    let err = stderr(&run);
    assert_eq!(err.lines().count(), 1, "{err:?}");
    assert!(err.starts_with("over threshold: "), "{err}");
    assert!(
        err.contains("drifted.exr") && err.contains("rel_rmse 0.5 > 0.1"),
        "{err}"
    );
    assert!(run.stdout.is_empty());
    let run = compare(&[s(&y), s(&x), "--max-abs", "0.6"]);
    assert_eq!(run.status.code(), Some(0), "{}", stderr(&run));
    let run = compare(&[s(&y), s(&x), "--max-abs", "0.4"]);
    assert_eq!(run.status.code(), Some(3));
    assert!(
        stderr(&run).contains("max_abs 0.5 > 0.4"),
        "{}",
        stderr(&run)
    );
}

#[test]
fn negative_gates_reach_the_value_check() {
    let tmp = tempfile::tempdir().unwrap();
    let y = constant(tmp.path(), "ref.exr", 4, 1.0);
    let x = constant(tmp.path(), "drifted.exr", 4, 1.5);
    for flag in ["--max-rel-rmse", "--max-abs"] {
        for value in ["-1", "-1e-3"] {
            let run = compare(&[s(&y), s(&x), flag, value]);
            assert_usage_error(&run, &format!("{value:?} is not a limit of 0 or more"));
        }
        let study = compare(&["study", s(&y), "-o", s(&tmp.path().join("o")), flag, "-1"]);
        assert_usage_error(&study, "\"-1\" is not a limit of 0 or more");
    }
    let study = compare(&[
        "study",
        s(&y),
        "-o",
        s(&tmp.path().join("o")),
        "--shininess",
        "-3",
    ]);
    assert_usage_error(&study, "\"-3\" is not a shininess above 0");
    assert!(!tmp.path().join("o").exists());

    // A flag after a normal value is still a flag.
    let run = compare(&[s(&y), s(&x), "--max-abs", "0.4", "-q"]);
    assert_eq!(run.status.code(), Some(3), "{}", stderr(&run));
    assert!(run.stdout.is_empty());
    let run = compare(&[s(&y), s(&x), "--max-rel-rmse", "0.1", "--json"]);
    assert_eq!(run.status.code(), Some(3), "{}", stderr(&run));
    assert_eq!(json_report(&run).rows.len(), 1);
}

#[test]
fn infinite_gates_and_shininess_are_called_infinite() {
    let tmp = tempfile::tempdir().unwrap();
    let y = constant(tmp.path(), "ref.exr", 4, 1.0);
    for flag in ["--max-rel-rmse", "--max-abs"] {
        for value in ["1e400", "inf"] {
            let run = compare(&[s(&y), s(&y), flag, value]);
            assert_usage_error(&run, &format!("{value:?} is not a finite limit"));
        }
    }
    let o = tmp.path().join("o");
    let run = compare(&["study", s(&y), "-o", s(&o), "--shininess", "10,1e400"]);
    assert_usage_error(&run, "\"1e400\" is not a finite shininess");
    assert!(!o.exists());
}

#[test]
fn help_documents_the_exit_codes() {
    let run = compare(&["--help"]);
    assert!(run.status.success());
    let text = String::from_utf8(run.stdout).unwrap();
    assert!(text.contains("3 a gate"), "{text}");
    assert_eq!(compare(&[]).status.code(), Some(2));
    assert_eq!(compare(&["study", "-o", "x"]).status.code(), Some(2));
}

#[test]
fn missing_and_unreadable_files_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let y = constant(tmp.path(), "a.exr", 4, 1.0);
    let missing = tmp.path().join("missing.exr");
    assert_one_line_error(&compare(&[s(&y), s(&missing)]), 1, "missing.exr");
    let garbage = tmp.path().join("garbage.exr");
    std::fs::write(&garbage, b"not an exr file at all").unwrap();
    assert_one_line_error(&compare(&[s(&garbage), s(&y)]), 1, "garbage.exr");
    // A file against a folder is a usage error.
    let run = compare(&[s(&y), s(tmp.path())]);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
}

fn prefilter(input: &Path, out: &Path, method: &str, shininess: &str) {
    let run = Command::new(env!("CARGO_BIN_EXE_prefilter"))
        .args([
            s(input),
            "-o",
            s(out),
            "--method",
            method,
            "--shininess",
            shininess,
            "--size",
            "4",
            "--quiet",
        ])
        .output()
        .expect("prefilter runs");
    assert!(run.status.success(), "{}", stderr(&run));
}

#[test]
fn folders_pair_by_kind_and_shininess_and_list_the_unmatched() {
    let tmp = tempfile::tempdir().unwrap();
    let probe = small_probe(tmp.path());
    let (reference, candidate) = (tmp.path().join("ref"), tmp.path().join("cand"));
    prefilter(&probe, &reference, "accurate", "10,80");
    // The candidate lacks s=80 and has s=3 instead.
    prefilter(&probe, &candidate, "mipmap", "3,10");
    let run = compare(&[s(&reference), s(&candidate), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    let rows: Vec<(Option<&str>, Option<f64>)> = report
        .rows
        .iter()
        .map(|r| (r.kind.as_deref(), r.shininess))
        .collect();
    assert_eq!(
        rows,
        [(Some("irradiance"), None), (Some("reflection"), Some(10.0))]
    );
    assert!(report.rows[1].candidate.ends_with("reflection_s10.exr"));
    assert!(report.rows.iter().all(|r| r.pooled.rel_rmse > 0.0));
    let unmatched: Vec<(&str, Option<f64>)> = report
        .unmatched
        .iter()
        .map(|u| (u.side.as_str(), u.shininess))
        .collect();
    assert_eq!(
        unmatched,
        [("reference", Some(80.0)), ("candidate", Some(3.0))]
    );
    let err = stderr(&run);
    assert_eq!(err.lines().count(), 2, "{err}");
    assert!(
        err.contains("reflection s=80 only in the reference"),
        "{err}"
    );

    // A folder against itself: every output pairs, errors are 0.
    let same = compare(&[s(&reference), s(&reference), "--json", "--max-abs", "0"]);
    assert_eq!(same.status.code(), Some(0), "{}", stderr(&same));
    assert_eq!(json_report(&same).rows.len(), 3);
}

#[test]
fn empty_or_missing_manifests_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let err = assert_one_line_error(&compare(&[s(&a), s(&b)]), 1, "manifest.json");
    assert!(err.contains("cannot open"), "{err}");
    std::fs::write(a.join("manifest.json"), b"").unwrap();
    let err = assert_one_line_error(&compare(&[s(&a), s(&b)]), 1, "manifest.json");
    assert!(err.contains("empty manifest"), "{err}");
    let none = r#"{"tool": "prefilter", "version": "0.1.0", "input": "p.exr",
        "method": "accurate", "params": {}, "outputs": []}"#;
    std::fs::write(a.join("manifest.json"), none).unwrap();
    let err = assert_one_line_error(&compare(&[s(&a), s(&b)]), 1, "manifest.json");
    assert!(err.contains("lists no outputs"), "{err}");
}

#[test]
fn study_writes_the_three_reports_and_gates() {
    let tmp = tempfile::tempdir().unwrap();
    let probe = small_probe(tmp.path());
    let out = tmp.path().join("study");
    let args = [
        "study",
        s(&probe),
        "-o",
        s(&out),
        "--size",
        "8",
        "--shininess",
        "1,10",
        "--repeat",
        "1",
        "--json",
    ];
    let run = compare(&args);
    assert!(run.status.success(), "{}", stderr(&run));
    let printed = json_report(&run);
    let text = std::fs::read_to_string(out.join("report.json")).unwrap();
    let report: Report = serde_json::from_str(&text).unwrap();
    assert_eq!(report.version, 1);
    assert_eq!(report.rows.len(), printed.rows.len());
    // Default methods mipmap, sh, accurate, for s = 1 and 10.
    let rows: Vec<(&str, f64)> = report
        .rows
        .iter()
        .map(|r| (r.method.as_deref().unwrap(), r.shininess.unwrap()))
        .collect();
    assert_eq!(
        rows,
        [
            ("mipmap", 1.0),
            ("sh", 1.0),
            ("accurate", 1.0),
            ("mipmap", 10.0),
            ("sh", 10.0),
            ("accurate", 10.0)
        ]
    );
    for r in &report.rows {
        assert_eq!(r.probe.as_deref(), Some(s(&probe)));
        assert_eq!(r.kind.as_deref(), Some("reflection"));
        assert!(r.seconds.unwrap() > 0.0);
        match r.method.as_deref() {
            Some("accurate") => {
                assert_eq!(r.pooled.rel_rmse, 0.0);
                assert_eq!(r.speedup, Some(1.0));
            }
            // SH at 35 bands is within 1 % for these broad lobes; the
            // mipmap's box filter is not.
            Some("sh") => assert!(r.pooled.rel_rmse < 0.01, "{r:?}"),
            _ => assert!(r.pooled.rel_rmse > 0.01, "{r:?}"),
        }
    }
    // One error image per method other than accurate: 16 x 8 texels
    // scaled up, the legend below.
    let accurate = report
        .rows
        .iter()
        .find(|r| r.method.as_deref() == Some("accurate"));
    assert_eq!(accurate.unwrap().error_image, None);
    let sh = &report.rows[1];
    assert_eq!(sh.error_image.as_deref(), Some("errors/probe_sh_s1.png"));
    let png = image::open(out.join("errors/probe_mipmap_s10.png"))
        .unwrap()
        .to_rgb8();
    let k = lightprobe::compare::MIN_WIDTH / 16;
    assert_eq!(png.width() as usize, 16 * k);
    assert!(png.height() as usize > 8 * k);
    // Below the map, the bar starts with the colour of no error.
    let bar = png.get_pixel(0, (8 * k + 6) as u32).0;
    assert_eq!(bar, lightprobe::compare::error_colour(0.0));
    assert_eq!(std::fs::read_dir(out.join("errors")).unwrap().count(), 4);
    // The contact sheet: three method rows, two shininess columns.
    let sheet = image::open(out.join("contact_sheet.png")).unwrap();
    let cell = lightprobe::compare::CELL as u32;
    assert!(sheet.width() > 2 * 2 * cell && sheet.width() < 3 * 2 * cell);
    assert!(sheet.height() > 3 * cell && sheet.height() < 4 * cell);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("worker threads") && md.contains("--shininess 1,10"),
        "{md}"
    );
    assert!(md.contains("| probe | method | s | rel. RMSE |"), "{md}");
    assert_eq!(md.lines().filter(|l| l.contains("| mipmap |")).count(), 2);
    let csv = std::fs::read_to_string(out.join("report.csv")).unwrap();
    assert!(csv.starts_with("probe,method,reference,"), "{csv}");
    assert_eq!(csv.lines().count(), 1 + 6 * 5);

    // The mipmap is far off: a 1 % gate fails naming it.
    assert_gate_fails_naming(&args, " mipmap s=");
}

/// The study `args` without their last argument, quiet and gated at 1 %,
/// exits 3 with `needle` (the failing method and lobe) on stderr.
fn assert_gate_fails_naming(args: &[&str], needle: &str) {
    let mut gated = args.to_vec();
    gated.pop();
    gated.extend(["--quiet", "--max-rel-rmse", "0.01"]);
    let run = compare(&gated);
    assert_eq!(run.status.code(), Some(3), "{}", stderr(&run));
    assert!(stderr(&run).contains(needle), "{}", stderr(&run));
}

#[test]
fn study_of_a_missing_probe_is_a_one_line_error() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("nope.exr");
    let out = tmp.path().join("o");
    let run = compare(&["study", s(&missing), "-o", s(&out), "--size", "4"]);
    assert_one_line_error(&run, 1, "nope.exr");
    assert!(!out.exists());
}

/// The rows of a study as (method, roughness), in order.
fn study_rows(report: &Report) -> Vec<(&str, Option<f64>)> {
    report
        .rows
        .iter()
        .map(|r| (r.method.as_deref().unwrap(), r.roughness))
        .collect()
}

#[test]
fn a_ggx_study_names_the_lobe_and_shows_roughness() {
    // A constant map: every lobe's map of it is the constant (CONVENTIONS
    // section 4, and a delta's resampled input is the constant too), so
    // every method is 0 off accurate, whatever the roughness.
    let tmp = tempfile::tempdir().unwrap();
    let probe = constant(tmp.path(), "flat.exr", 16, 2.0);
    let out = tmp.path().join("study");
    let args = [
        "study",
        s(&probe),
        "-o",
        s(&out),
        "--lobe",
        "ggx",
        "--roughness",
        "0,0.5,1,0.50",
        "--size",
        "4",
        "--repeat",
        "1",
        "--json",
    ];
    let run = compare(&args);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    // 0.50 is 0.5 again: one column.
    let mut want = Vec::new();
    for r in [0.0, 0.5, 1.0] {
        for m in ["mipmap", "sh", "accurate"] {
            want.push((m, Some(r)));
        }
    }
    assert_eq!(study_rows(&report), want);
    for r in &report.rows {
        assert_eq!(r.kind.as_deref(), Some("reflection"));
        assert_eq!((r.lobe.as_deref(), r.shininess), (Some("ggx"), None));
        assert!(r.pooled.rel_rmse < 1e-6, "{r:?}");
        assert!(r.seconds.unwrap() >= 0.0);
    }
    let value: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let sh = &value["rows"][4];
    assert_eq!(
        (&sh["lobe"], &sh["roughness"]),
        (&"ggx".into(), &0.5.into())
    );
    assert!(sh["shininess"].is_null(), "{sh}");
    assert_eq!(sh["error_image"], "errors/flat_sh_r0.5.png");
    assert!(out.join("errors/flat_mipmap_r0.png").is_file());
    assert_eq!(std::fs::read_dir(out.join("errors")).unwrap().count(), 6);
    assert!(out.join("contact_sheet.png").is_file());

    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("- lobe: ggx ("), "{md}");
    assert!(
        md.contains("| probe | method | lobe | roughness | rel. RMSE |"),
        "{md}"
    );
    assert!(md.contains("| sh | ggx | 0.5 | "), "{md}");
    let csv = std::fs::read_to_string(out.join("report.csv")).unwrap();
    assert!(
        csv.starts_with(
            "probe,method,reference,candidate,kind,lobe,shininess,roughness,channel,rmse,"
        ),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 1 + 9 * 5);
    // The sh row at 0.5, pooled: no shininess, roughness 0.5.
    let line: Vec<&str> = csv.lines().nth(1 + 4 * 5 + 3).unwrap().split(',').collect();
    assert_eq!(
        (line[1], line[5], line[6], line[7], line[8]),
        ("sh", "ggx", "", "0.5", "RGB")
    );
}

#[test]
fn a_ggx_study_of_a_real_probe_measures_and_gates_with_roughness() {
    let tmp = tempfile::tempdir().unwrap();
    let probe = small_probe(tmp.path());
    let out = tmp.path().join("study");
    let args = [
        "study",
        s(&probe),
        "-o",
        s(&out),
        "--lobe",
        "ggx",
        "--roughness",
        "0,0.6",
        "--size",
        "8",
        "--repeat",
        "1",
        "--json",
    ];
    let run = compare(&args);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    for r in &report.rows {
        match (r.roughness, r.method.as_deref()) {
            // A delta: every method returns the same resampled input.
            (Some(0.0), _) | (_, Some("accurate")) => assert_eq!(r.pooled.rel_rmse, 0.0),
            // SH's 35 bands hold a lobe this wide (docs/GGX.md); the box
            // pyramid does not follow the sun.
            (_, Some("sh")) => assert!(r.pooled.rel_rmse < 0.01, "{r:?}"),
            _ => assert!(r.pooled.rel_rmse > 0.01, "{r:?}"),
        }
    }
    assert_gate_fails_naming(&args, " mipmap r=0.6: ");
}

#[test]
fn study_lobe_flags_are_the_usage_errors_of_prefilter() {
    let tmp = tempfile::tempdir().unwrap();
    let y = constant(tmp.path(), "ref.exr", 4, 1.0);
    let o = tmp.path().join("o");
    let cases: [(&[&str], &str); 6] = [
        (
            &["--lobe", "ggx", "--shininess", "10"],
            "--shininess applies to --lobe phong; --lobe ggx takes --roughness",
        ),
        (&["--roughness", "0.5"], "--roughness applies to --lobe ggx"),
        (
            &["--lobe", "phong", "--roughness", "0.5"],
            "--roughness applies to --lobe ggx",
        ),
        (
            &["--lobe", "ggx", "--roughness", "0.5,1.5"],
            "1.5 is not a roughness in [0, 1]",
        ),
        (
            &["--lobe", "ggx", "--roughness", "-0.1"],
            "-0.1 is not a roughness in [0, 1]",
        ),
        (
            &["--lobe", "ggx", "--roughness", "nan"],
            "nan is not a roughness in [0, 1]",
        ),
    ];
    for (flags, message) in cases {
        let mut args = vec!["study", s(&y), "-o", s(&o)];
        args.extend(flags);
        assert_usage_error(&compare(&args), message);
        // prefilter says the same, from the same code.
        let mut args = vec![s(&y), "-o", s(&o)];
        args.extend(flags);
        let run = Command::new(env!("CARGO_BIN_EXE_prefilter"))
            .args(&args)
            .output()
            .unwrap();
        assert_usage_error(&run, message);
    }
    assert!(!o.exists());
}

/// A prefilter folder made by hand: each output a constant 8 x 4 map of
/// `value`, listed with `key` (`"shininess": 1` or `"roughness": 0.5`,
/// empty for irradiance).
fn hand_folder(dir: &Path, outputs: &[(&str, &str, f32)]) {
    std::fs::create_dir_all(dir).unwrap();
    let mut entries = Vec::new();
    for (n, &(kind, key, value)) in outputs.iter().enumerate() {
        let file = format!("map{n}.exr");
        constant(dir, &file, 4, value);
        let key = match key {
            "" => r#""shininess": null"#.to_string(),
            k if k.starts_with("\"roughness\"") => format!(r#""shininess": null, {k}"#),
            k => k.to_string(),
        };
        entries.push(format!(
            r#"{{"kind": "{kind}", {key}, "path": "{file}", "method": "accurate",
              "layout": "equirect", "width": 8, "height": 4, "seconds": 0.1}}"#
        ));
    }
    let manifest = format!(
        r#"{{"tool": "prefilter", "version": "0.1.0", "input": "p.exr",
            "method": "accurate", "params": {{}}, "outputs": [{}]}}"#,
        entries.join(",\n")
    );
    std::fs::write(dir.join("manifest.json"), manifest).unwrap();
}

#[test]
fn folders_pair_ggx_by_roughness_and_never_with_phong() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    // Every map is constant, so a pair's relative RMSE is |x / y - 1| and
    // tells which candidate was paired: 1.1 -> 0.1, 1.2 -> 0.2, 1.5 -> 0.5.
    hand_folder(
        &a,
        &[
            ("irradiance", "", 1.0),
            ("reflection", r#""shininess": 1"#, 1.0),
            ("reflection", r#""roughness": 0.5"#, 1.0),
            ("reflection", r#""roughness": 0.25"#, 1.0),
        ],
    );
    // The candidate lists r=1 first: a pairing blind to roughness would
    // take it for r=0.5 and r=0.25; s=1 and r=1 are the same number.
    hand_folder(
        &b,
        &[
            ("reflection", r#""roughness": 1"#, 9.0),
            ("reflection", r#""shininess": 1"#, 1.2),
            ("irradiance", "", 1.1),
            ("reflection", r#""roughness": 0.5"#, 1.5),
        ],
    );
    let run = compare(&[s(&a), s(&b), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    let f32_off = |v: f32| (v as f64 - 1.0).abs();
    let rows: Vec<String> = report
        .rows
        .iter()
        .map(|r| {
            let file = r.candidate.rsplit('/').next().unwrap();
            format!("{:?} {:?} {:?} {file}", r.lobe, r.shininess, r.roughness)
        })
        .collect();
    assert_eq!(
        rows,
        [
            "None None None map2.exr",
            "Some(\"phong\") Some(1.0) None map1.exr",
            "Some(\"ggx\") None Some(0.5) map3.exr",
        ]
    );
    for (row, value) in report.rows.iter().zip([1.1f32, 1.2, 1.5]) {
        assert!(
            (row.pooled.rel_rmse - f32_off(value)).abs() < 1e-9,
            "{row:?}"
        );
    }
    let unmatched: Vec<(&str, Option<f64>, Option<f64>)> = report
        .unmatched
        .iter()
        .map(|u| (u.side.as_str(), u.shininess, u.roughness))
        .collect();
    assert_eq!(
        unmatched,
        [
            ("reference", None, Some(0.25)),
            ("candidate", None, Some(1.0))
        ]
    );
    let err = stderr(&run);
    assert_eq!(err.lines().count(), 2, "{err}");
    assert!(
        err.contains("unmatched: reflection r=0.25 only in the reference"),
        "{err}"
    );
    assert!(
        err.contains("unmatched: reflection r=1 only in the candidate"),
        "{err}"
    );

    // The tables name the lobe; Phong and GGX rows share the parameter
    // column.
    let md = String::from_utf8(compare(&[s(&a), s(&b), "-q"]).stdout).unwrap();
    assert!(md.is_empty());
    let md = String::from_utf8(compare(&[s(&a), s(&b)]).stdout).unwrap();
    assert!(
        md.starts_with("| reference | candidate | kind | lobe | s / roughness | channel |"),
        "{md}"
    );
    assert!(md.contains("| reflection | ggx | 0.5 | RGB |"), "{md}");
    assert!(md.contains("| reflection | phong | 1 | RGB |"), "{md}");
    let csv = String::from_utf8(compare(&[s(&a), s(&b), "--csv"]).stdout).unwrap();
    assert!(
        csv.starts_with("reference,candidate,kind,lobe,shininess,roughness,channel,"),
        "{csv}"
    );
    // A gate names the GGX output by its roughness.
    let run = compare(&[s(&a), s(&b), "-q", "--max-rel-rmse", "0.3"]);
    assert_eq!(run.status.code(), Some(3));
    assert!(
        stderr(&run).contains("reflection r=0.5 ("),
        "{}",
        stderr(&run)
    );

    // GGX only against Phong only: nothing in common.
    let (g, p) = (tmp.path().join("g"), tmp.path().join("p"));
    hand_folder(&g, &[("reflection", r#""roughness": 1"#, 1.0)]);
    hand_folder(&p, &[("reflection", r#""shininess": 1"#, 1.0)]);
    let err = assert_one_line_error(&compare(&[s(&g), s(&p)]), 1, s(&g));
    assert!(err.contains("no output of one folder"), "{err}");
}

/// `rel_rmse = sqrt(sum dw |x - y|^2 / sum dw |y|^2)` over two cube maps
/// of side `n` (THEORY section 8), with CONVENTIONS section 3's texel
/// solid angle, written out here.
fn cube_rel_rmse(y: &EnvMap, x: &EnvMap, n: usize) -> f64 {
    let area = |a: f64, b: f64| (a * b).atan2((a * a + b * b + 1.0).sqrt());
    let edge = |k: usize| 2.0 * k as f64 / n as f64 - 1.0;
    let (mut num, mut den) = (0.0, 0.0);
    for (t, (y, x)) in y.texels().iter().zip(x.texels()).enumerate() {
        let (i, j) = (t % n, (t / n) % n);
        let (x0, x1, y0, y1) = (edge(i), edge(i + 1), edge(j), edge(j + 1));
        let dw = area(x0, y0) - area(x0, y1) - area(x1, y0) + area(x1, y1);
        for c in 0..3 {
            num += dw * (x[c] as f64 - y[c] as f64).powi(2);
            den += dw * (y[c] as f64).powi(2);
        }
    }
    (num / den).sqrt()
}

#[test]
fn ggx_ktx2_chains_pair_level_by_level_with_roughness() {
    let tmp = tempfile::tempdir().unwrap();
    let probe = small_probe(tmp.path());
    let chain = |name: &str, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut args = vec![
            s(&probe),
            "-o",
            s(&out),
            "--format",
            "ktx2",
            "--mip-chain",
            "--size",
            "16",
            "-q",
        ];
        args.extend(extra);
        let run = Command::new(env!("CARGO_BIN_EXE_prefilter"))
            .args(&args)
            .output()
            .unwrap();
        assert!(run.status.success(), "{}", stderr(&run));
        out
    };
    let reference = chain("accurate", &["--lobe", "ggx"]);
    let candidate = chain("mipmap", &["--lobe", "ggx", "--method", "mipmap"]);
    let run = compare(&[s(&reference), s(&candidate), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    assert!(report.unmatched.is_empty(), "{:?}", report.unmatched);
    // Sides 16, 8, 4: the linear ladder m / (M - 1).
    let levels: Vec<(Option<usize>, Option<&str>, Option<f64>)> = report
        .rows
        .iter()
        .map(|r| (r.level, r.lobe.as_deref(), r.roughness))
        .collect();
    assert_eq!(
        levels,
        [
            (None, None, None),
            (Some(0), Some("ggx"), Some(0.0)),
            (Some(1), Some("ggx"), Some(0.5)),
            (Some(2), Some("ggx"), Some(1.0)),
        ]
    );
    // Level 0 is the input resampled by both; level 1 against a hand
    // computation from the files.
    assert_eq!(report.rows[1].pooled.rel_rmse, 0.0);
    let read = |dir: &Path| {
        lightprobe::io::read_levels(
            &dir.join("reflection_chain.ktx2"),
            &lightprobe::io::ReadOptions::default(),
        )
        .unwrap()
    };
    let (y, x) = (read(&reference), read(&candidate));
    for level in [1, 2] {
        let want = cube_rel_rmse(&y[level], &x[level], 16 >> level);
        let got = report.rows[1 + level].pooled.rel_rmse;
        assert!(want > 0.01, "{want}");
        assert!(
            (got - want).abs() <= 1e-9 * want,
            "level {level}: {got} vs {want}"
        );
    }
    let md = String::from_utf8(compare(&[s(&reference), s(&candidate)]).stdout).unwrap();
    assert!(
        md.contains("| reflection_chain | ggx | 0.5 | RGB |"),
        "{md}"
    );

    // Another ladder: level 1 at roughness 0.3 pairs with nothing.
    let other = chain("ladder", &["--lobe", "ggx", "--roughness", "0,0.3,1"]);
    let run = compare(&[s(&reference), s(&other), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    let levels: Vec<(Option<usize>, Option<f64>)> =
        report.rows.iter().map(|r| (r.level, r.roughness)).collect();
    assert_eq!(
        levels,
        [(None, None), (Some(0), Some(0.0)), (Some(2), Some(1.0))]
    );
    let unmatched: Vec<(&str, Option<f64>)> = report
        .unmatched
        .iter()
        .map(|u| (u.side.as_str(), u.roughness))
        .collect();
    assert_eq!(
        unmatched,
        [("reference", Some(0.5)), ("candidate", Some(0.3))]
    );
    assert!(
        stderr(&run).contains("unmatched: reflection_chain level 1 r=0.3 only in the candidate"),
        "{}",
        stderr(&run)
    );

    // A Phong chain: its levels hold shininess, so none pairs with a GGX
    // level; only the irradiance maps pair.
    let phong = chain("phong", &[]);
    let run = compare(&[s(&reference), s(&phong), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    let kinds: Vec<Option<&str>> = report.rows.iter().map(|r| r.kind.as_deref()).collect();
    assert_eq!(kinds, [Some("irradiance")]);
    let unmatched: Vec<(&str, &str, Option<f64>)> = report
        .unmatched
        .iter()
        .map(|u| (u.side.as_str(), u.kind.as_str(), u.roughness))
        .collect();
    assert_eq!(
        unmatched,
        [
            ("reference", "reflection_chain level 0", Some(0.0)),
            ("reference", "reflection_chain level 1", Some(0.5)),
            ("reference", "reflection_chain level 2", Some(1.0)),
            ("candidate", "reflection_chain level 0", None),
            ("candidate", "reflection_chain level 1", None),
            ("candidate", "reflection_chain level 2", None),
        ]
    );
    assert!(report.unmatched[3..].iter().all(|u| u.shininess.is_some()));
}

#[test]
fn folders_with_brdf_tables_compare_their_maps_and_say_so() {
    // A BRDF table (prefilter --brdf-lut inside the folder) is listed in the
    // manifest as an output, but it is no map on the sphere: the folders'
    // maps pair as before, the tables are left out with a warning each.
    let tmp = tempfile::tempdir().unwrap();
    let probe = small_probe(tmp.path());
    let mut folders = Vec::new();
    for (name, method) in [("ref", "accurate"), ("cand", "sh")] {
        let out = tmp.path().join(name);
        let lut = out.join("lut.exr");
        let run = Command::new(env!("CARGO_BIN_EXE_prefilter"))
            .args([
                s(&probe),
                "-o",
                s(&out),
                "--method",
                method,
                "--lobe",
                "ggx",
                "--roughness",
                "0.5",
                "--size",
                "4",
                "--brdf-lut",
                s(&lut),
                "--brdf-lut-size",
                "8",
                "--quiet",
            ])
            .output()
            .expect("prefilter runs");
        assert!(run.status.success(), "{}", stderr(&run));
        folders.push(out);
    }
    let run = compare(&[s(&folders[0]), s(&folders[1]), "--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let report = json_report(&run);
    let rows: Vec<(Option<&str>, Option<f64>)> = report
        .rows
        .iter()
        .map(|r| (r.kind.as_deref(), r.roughness))
        .collect();
    assert_eq!(
        rows,
        [(Some("irradiance"), None), (Some("reflection"), Some(0.5))]
    );
    assert!(report.unmatched.is_empty());
    assert_eq!(report.warnings.len(), 2, "{:?}", report.warnings);
    assert!(report
        .warnings
        .iter()
        .all(|w| w.contains("lut.exr") && w.contains("not compared")));
}
