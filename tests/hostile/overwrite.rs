//! No output may replace an input (issue 21): every output flag of every
//! tool, aimed at every kind of file the run reads, directly, through a
//! symlink and through `..`, is a one-line usage error (exit 2) naming both
//! paths, and the input keeps its bytes.

use crate::common::{run, s, COMPARE, MERGE, PREFILTER, RENDER, SIMULATE};
use std::path::{Path, PathBuf};
use std::process::Output;

const PROBE: &str = "samples/venice_sunset_1k.hdr";

/// The run refused: exit 2, one line naming the output and the input, and
/// `input` unchanged.
fn assert_refused(out: &Output, named_output: &str, input: &Path, before: &[u8], what: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{what}: {err}");
    assert_eq!(err.lines().count(), 1, "{what}: {err}");
    assert!(err.contains("is also an input"), "{what}: {err}");
    assert!(err.contains(named_output), "{what}: {err}");
    let name = input.file_name().unwrap().to_str().unwrap();
    assert!(err.matches(name).count() >= 1, "{what}: {err}");
    assert_eq!(
        std::fs::read(input).unwrap(),
        before,
        "{what}: the input changed"
    );
}

/// A small capture: 2 orientations, a 2-frame bracket, 32 x 24 frames.
fn capture(dir: &Path) -> PathBuf {
    let cap = dir.join("cap");
    let out = run(
        SIMULATE,
        &[
            PROBE,
            "-o",
            s(&cap),
            "--orientations",
            "2",
            "--exposure",
            "bracket:1,0.25",
            "--frame-size",
            "32x24",
            "--quiet",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    cap
}

#[test]
fn capture_merge_refuses_outputs_that_name_its_inputs() {
    let dir = crate::common::tempdir();
    let cap = capture(dir.path());
    let map = dir.path().join("m.exr");
    let response = cap.join("response_truth.json");
    let frame = cap.join("frames/0000.png");
    let link = dir.path().join("link.json");
    std::os::unix::fs::symlink(cap.join("capture.json"), &link).unwrap();
    let climbing = cap.join("frames/../imu.csv");
    let cases: Vec<(&str, PathBuf, Vec<String>)> = vec![
        (
            "--coverage on a frame",
            frame.clone(),
            vec!["--coverage".into(), s(&frame).into()],
        ),
        (
            "--report on capture.json",
            cap.join("capture.json"),
            vec!["--report".into(), s(&cap.join("capture.json")).into()],
        ),
        (
            "--report on the log through ..",
            cap.join("imu.csv"),
            vec!["--report".into(), s(&climbing).into()],
        ),
        (
            "--report on capture.json through a symlink",
            cap.join("capture.json"),
            vec!["--report".into(), s(&link).into()],
        ),
        (
            "--report on --response",
            response.clone(),
            vec![
                "--report".into(),
                s(&response).into(),
                "--response".into(),
                s(&response).into(),
            ],
        ),
    ];
    for (what, input, extra) in cases {
        let before = std::fs::read(&input).unwrap();
        let mut args = vec![s(&cap), "-o", s(&map), "--width", "16", "--quiet"];
        args.extend(extra.iter().map(String::as_str));
        let named = extra[1].clone();
        let out = run(MERGE, &args);
        assert_refused(&out, &named, &input, &before, what);
        assert!(!map.exists(), "{what}: the map was written");
    }
    // The response named by capture.json is an input too.
    let cj = cap.join("capture.json");
    let text = std::fs::read_to_string(&cj).unwrap().replace(
        "\"response\": null",
        "\"response\": \"response_truth.json\"",
    );
    std::fs::write(&cj, text).unwrap();
    let before = std::fs::read(&response).unwrap();
    let out = run(
        MERGE,
        &[
            s(&cap),
            "-o",
            s(&map),
            "--width",
            "16",
            "--report",
            s(&response),
            "--quiet",
        ],
    );
    assert_refused(
        &out,
        "response_truth.json",
        &response,
        &before,
        "--report on capture.json's response",
    );
}

#[test]
fn capture_calibrate_refuses_an_output_that_names_its_inputs() {
    let dir = crate::common::tempdir();
    let cap = capture(dir.path());
    let bracket = dir.path().join("bracket");
    std::fs::create_dir(&bracket).unwrap();
    for k in 0..2 {
        std::fs::copy(
            cap.join(format!("frames/000{k}.png")),
            bracket.join(format!("{k}.png")),
        )
        .unwrap();
    }
    std::fs::write(bracket.join("exposures.txt"), "0.png 0.01\n1.png 0.0025\n").unwrap();
    for name in ["exposures.txt", "1.png"] {
        let input = bracket.join(name);
        let before = std::fs::read(&input).unwrap();
        let out = run(MERGE, &["calibrate", s(&bracket), "-o", s(&input)]);
        assert_refused(&out, name, &input, &before, name);
    }
}

#[test]
fn capture_simulate_refuses_a_capture_that_would_replace_its_probe_or_curve() {
    let dir = crate::common::tempdir();
    let cap = capture(dir.path());
    // The probe is the capture's first frame (a PNG probe is read as sRGB).
    let frame = cap.join("frames/0000.png");
    let before = std::fs::read(&frame).unwrap();
    let out = run(
        SIMULATE,
        &[
            s(&frame),
            "-o",
            s(&cap),
            "--orientations",
            "2",
            "--frame-size",
            "32x24",
            "--quiet",
        ],
    );
    assert_refused(&out, "0000.png", &frame, &before, "probe is a frame");
    // The curve read from the capture's own response_truth.json.
    let response = cap.join("response_truth.json");
    let before = std::fs::read(&response).unwrap();
    let out = run(
        SIMULATE,
        &[
            PROBE,
            "-o",
            s(&cap),
            "--orientations",
            "2",
            "--frame-size",
            "32x24",
            "--response",
            s(&response),
            "--quiet",
        ],
    );
    assert_refused(
        &out,
        "response_truth.json",
        &response,
        &before,
        "--response is an output",
    );
}

#[test]
fn prefilter_refuses_outputs_that_name_its_input() {
    let dir = crate::common::tempdir();
    // An EXR probe: --brdf-lut writes .exr or .png.
    let probe = dir.path().join("probe.exr");
    std::fs::copy("tests/data/park.exr", &probe).unwrap();
    let out_dir = dir.path().join("out");
    let before = std::fs::read(&probe).unwrap();
    for flag in ["--sh-coefficients", "--brdf-lut"] {
        let mut args = vec![
            s(&probe),
            "-o",
            s(&out_dir),
            "--size",
            "4",
            "--shininess",
            "10",
            flag,
            s(&probe),
            "-q",
        ];
        if flag == "--sh-coefficients" {
            args.extend(["--method", "sh"]);
        }
        let out = run(PREFILTER, &args);
        assert_refused(&out, "probe.exr", &probe, &before, flag);
    }
    // The input named like an output in the output folder.
    std::fs::create_dir_all(&out_dir).unwrap();
    let inside = out_dir.join("reflection_s10.hdr");
    std::fs::copy(PROBE, &inside).unwrap();
    let before = std::fs::read(&inside).unwrap();
    let out = run(
        PREFILTER,
        &[
            s(&inside),
            "-o",
            s(&out_dir),
            "--size",
            "4",
            "--shininess",
            "10",
            "--format",
            "hdr",
            "-q",
        ],
    );
    assert_refused(
        &out,
        "reflection_s10.hdr",
        &inside,
        &before,
        "the input is an output's name",
    );
}

#[test]
fn compare_study_refuses_a_folder_that_would_replace_a_probe() {
    let dir = crate::common::tempdir();
    let out_dir = dir.path().join("study");
    std::fs::create_dir(&out_dir).unwrap();
    // A PNG probe named as the study's contact sheet.
    let probe = out_dir.join("contact_sheet.png");
    std::fs::copy("samples/coffee.png", &probe).unwrap();
    let before = std::fs::read(&probe).unwrap();
    let out = run(
        COMPARE,
        &[
            "study",
            s(&probe),
            "-o",
            s(&out_dir),
            "--shininess",
            "10",
            "--size",
            "4",
            "--quiet",
        ],
    );
    assert_refused(&out, "contact_sheet.png", &probe, &before, "study");
}

#[test]
fn render_refuses_outputs_that_name_its_inputs() {
    let dir = crate::common::tempdir();
    let maps = dir.path().join("maps");
    let out = run(
        PREFILTER,
        &[
            PROBE,
            "-o",
            s(&maps),
            "--size",
            "8",
            "--shininess",
            "10",
            "-q",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let background = dir.path().join("bg.png");
    std::fs::copy("samples/coffee.png", &background).unwrap();
    let irradiance = maps.join("irradiance.exr");
    let base = |o: &str, exr: Option<&str>| {
        let mut v = vec![
            "--mesh".to_string(),
            "samples/bunny.obj".into(),
            "--maps".into(),
            s(&maps).into(),
            "--background".into(),
            s(&background).into(),
            "-o".into(),
            o.into(),
            "--width".into(),
            "16".into(),
            "--height".into(),
            "12".into(),
            "-q".into(),
        ];
        if let Some(e) = exr {
            v.extend(["--exr".to_string(), e.to_string()]);
        }
        v
    };
    let cases = [
        (
            "-o on the background",
            background.clone(),
            base(s(&background), None),
        ),
        (
            "--exr on a map of --maps",
            irradiance.clone(),
            base(s(&dir.path().join("o.png")), Some(s(&irradiance))),
        ),
    ];
    for (what, input, args) in cases {
        let before = std::fs::read(&input).unwrap();
        let out = run(RENDER, &args.iter().map(String::as_str).collect::<Vec<_>>());
        let named = input.file_name().unwrap().to_str().unwrap();
        assert_refused(&out, named, &input, &before, what);
    }
}
