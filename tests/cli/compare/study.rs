//! `compare study`: the three reports it writes, its gates, its lobe flags
//! (the usage errors of `prefilter`) and a study of a real probe with GGX.

use super::{constant, json_report, small_probe};
use crate::common::{assert_one_line_error, assert_usage_error, compare, s, stderr};
use lightprobe::compare::Report;

#[test]
fn study_writes_the_three_reports_and_gates() {
    let tmp = crate::common::tempdir();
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
    assert_eq!(report.version, 2);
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
        let run = crate::common::run(crate::common::PREFILTER, &args);
        assert_usage_error(&run, message);
    }
    assert!(!o.exists());
}
