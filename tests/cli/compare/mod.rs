//! The `compare` binary as a user runs it on two maps: reports, gates and
//! exit codes (CONVENTIONS.md section 7), and the warning for cube maps of
//! the old rule. Folders in `folders.rs`, `compare study` in `study.rs`.

mod folders;
mod page;
mod shards;
mod study;

use crate::common::{
    assert_one_line_error, assert_usage_error, compare, run_prefilter_ok, s, stderr, COMPARE,
};
use lightprobe::compare::Report;
use lightprobe::envmap::{EnvMap, Grid};
use lightprobe::io::{write_map, WriteOptions};
use std::path::{Path, PathBuf};
use std::process::Output;

fn json_report(out: &Output) -> Report {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not a report ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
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

#[test]
fn a_face_file_is_read_as_its_cube() {
    // A 1.1 cube written as six faces against a 1.0 equirect map: naming
    // any one face compares the whole cube, 10 % off.
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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

/// compare warns when it pairs a cube map of a folder written before the
/// rule (a manifest without `cube_rule`) with one that follows it.
#[test]
fn compare_warns_about_cube_maps_of_the_old_rule() {
    let tmp = crate::common::tempdir();
    let probe = crate::common::write_small_probe(tmp.path(), 16, 2.0, 0.0);
    let new = tmp.path().join("new");
    let old = tmp.path().join("old");
    for out in [&new, &old] {
        run_prefilter_ok(&[
            probe.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--no-irradiance",
            "--shininess",
            "1",
            "--size",
            "4",
            "--layout",
            "cross",
            "-q",
        ]);
    }
    let compare = |a: &Path, b: &Path| {
        let run = crate::common::run(COMPARE, &[s(a), s(b), "--json"]);
        assert!(run.status.success());
        String::from_utf8_lossy(&run.stderr).into_owned()
    };
    assert_eq!(compare(&old, &new), "");
    let manifest_path = old.join("manifest.json");
    let text = std::fs::read_to_string(&manifest_path).unwrap();
    let stripped = text.replace("  \"cube_rule\": \"lh-mirror-x\",\n", "");
    assert_ne!(stripped, text);
    std::fs::write(&manifest_path, stripped).unwrap();
    for (a, b) in [(&old, &new), (&new, &old)] {
        let err = compare(a, b);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.starts_with("warning: "), "{err}");
        assert!(err.contains(&*manifest_path.to_string_lossy()), "{err}");
        assert!(err.contains("mirrored in x"), "{err}");
    }
    // Both folders of the old rule: consistent, no warning.
    let new_manifest = new.join("manifest.json");
    let text = std::fs::read_to_string(&new_manifest).unwrap();
    std::fs::write(
        &new_manifest,
        text.replace("  \"cube_rule\": \"lh-mirror-x\",\n", ""),
    )
    .unwrap();
    assert_eq!(compare(&old, &new), "");
}
