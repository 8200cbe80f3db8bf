//! Every tool's outputs change all at once or not at all: a run that fails
//! leaves the folder (and any folder above it that the run made) exactly
//! as it was, and no temporary behind (prefilter, compare study,
//! capture-merge, capture-simulate).

use crate::common::capture::*;
use crate::common::{prefilter, run, s, COMPARE, MERGE, SIMULATE};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

/// A temporary folder with `probe.exr`, a small probe with a sun, in it.
fn probe_in_tmp() -> (tempfile::TempDir, PathBuf) {
    let tmp = crate::common::tempdir();
    let probe = crate::common::write_small_probe(tmp.path(), 16, 0.97, 50.0);
    (tmp, probe)
}

/// Every file under `dir` (relative path) and its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                let bytes = std::fs::read(&path).unwrap();
                out.insert(path.strip_prefix(root).unwrap().to_path_buf(), bytes);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A first run into `out` (`s = 10`), then a folder named like the
/// `s = 80` map, in the way of the next run; the folder's snapshot.
fn with_a_folder_in_the_way(probe: &Path, out: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    prefilter_ok(probe, out, &["--shininess", "10"]);
    std::fs::create_dir(out.join("reflection_s80.exr")).unwrap();
    snapshot(out)
}

/// Fails naming the files added, removed or changed between two snapshots.
fn assert_unchanged(before: &BTreeMap<PathBuf, Vec<u8>>, after: &BTreeMap<PathBuf, Vec<u8>>) {
    let changed: Vec<&PathBuf> = before
        .keys()
        .chain(after.keys())
        .filter(|k| before.get(*k) != after.get(*k))
        .collect();
    assert!(changed.is_empty(), "the folder changed: {changed:?}");
}

/// A failed run: exit 1 and one `error: ` line naming `file`.
fn assert_failed_naming(out: &Output, file: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err:?}");
    assert!(err.starts_with("error: ") && err.contains(file), "{err:?}");
}

#[test]
fn a_failed_study_leaves_the_previous_study_as_it_was() {
    let (tmp, probe) = probe_in_tmp();
    let out = tmp.path().join("study");
    let compare = COMPARE;
    let base = ["--size", "4", "--shininess", "1,10", "--repeat", "1", "-q"];
    let mut args = vec!["study", s(&probe), "-o", s(&out)];
    args.extend(base);
    let first = run(compare, &args);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let before = snapshot(&out);
    assert!(before.contains_key(Path::new("report.json")));
    assert!(before.keys().any(|k| k.starts_with("errors")));

    // Another probe of the same name, then one cut short: the study fails,
    // and the first study's reports and error images are untouched (the
    // other probe's images, of the same names, would differ).
    let other_dir = tmp.path().join("other");
    std::fs::create_dir(&other_dir).unwrap();
    let other = crate::common::write_small_probe(&other_dir, 16, 0.9, 80.0);
    let bytes = std::fs::read(&probe).unwrap();
    let cut = tmp.path().join("cut.exr");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let mut args = vec!["study", s(&other), s(&cut), "-o", s(&out)];
    args.extend(base);
    assert_failed_naming(&run(compare, &args), "cut.exr");
    assert_unchanged(&before, &snapshot(&out));

    // A new study into a folder that does not exist yet, failing: no
    // folder is left behind, nor the one above it.
    let fresh = tmp.path().join("new/study");
    let mut args = vec!["study", s(&cut), "-o", s(&fresh)];
    args.extend(base);
    assert_failed_naming(&run(compare, &args), "cut.exr");
    assert!(!tmp.path().join("new").exists());
}

#[test]
fn a_failed_prefilter_leaves_no_folders_behind() {
    let (tmp, probe) = probe_in_tmp();
    // The coefficients' folder does not exist: refused before any map is
    // computed, and the output folders the run would have made are not
    // there either.
    let out = tmp.path().join("deep/er/out");
    let json = tmp.path().join("missing/sh.json");
    let run_out = prefilter(&[
        s(&probe),
        "-o",
        s(&out),
        "--size",
        "4",
        "--sh-coefficients",
        s(&json),
        "-q",
    ]);
    assert_failed_naming(&run_out, "sh.json");
    assert!(!tmp.path().join("deep").exists());
    // With the folder there, the same run succeeds and writes both.
    std::fs::create_dir(tmp.path().join("missing")).unwrap();
    let args = [
        s(&probe),
        "-o",
        s(&out),
        "--size",
        "4",
        "--sh-coefficients",
        s(&json),
        "-q",
    ];
    let ok = prefilter(&args);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(json.is_file() && out.join("manifest.json").is_file());
}

#[test]
fn a_rerun_replaces_the_previous_outputs_and_lists_its_previews() {
    let (tmp, probe) = probe_in_tmp();
    let out = tmp.path().join("out");
    let first = prefilter(&[
        s(&probe),
        "-o",
        s(&out),
        "--size",
        "4",
        "--shininess",
        "10,80",
        "--preview",
        "-q",
    ]);
    assert!(first.status.success());
    let manifest = lightprobe::io::Manifest::read(&out.join("manifest.json")).unwrap();
    let previews: Vec<_> = manifest.outputs.iter().map(|o| o.preview.clone()).collect();
    assert_eq!(
        previews,
        [
            Some("irradiance.png".to_string()),
            Some("reflection_s10.png".to_string()),
            Some("reflection_s80.png".to_string())
        ]
    );
    // A file the manifest does not list is the user's and stays.
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let second = prefilter(&[
        s(&probe),
        "-o",
        s(&out),
        "--size",
        "4",
        "--shininess",
        "40",
        "-q",
    ]);
    assert!(second.status.success());
    assert_eq!(
        names(&out),
        [
            "irradiance.exr",
            "manifest.json",
            "notes.txt",
            "reflection_s40.exr"
        ]
    );
}

#[test]
fn a_folder_as_input_is_named_as_a_folder() {
    let tmp = crate::common::tempdir();
    let folder = tmp.path().join("probes.exr");
    std::fs::create_dir(&folder).unwrap();
    let out = tmp.path().join("out");
    let run_out = prefilter(&[s(&folder), "-o", s(&out)]);
    assert_failed_naming(&run_out, "probes.exr");
    let err = String::from_utf8_lossy(&run_out.stderr);
    assert!(err.contains("is a folder, not a file"), "{err}");
    assert!(!out.exists());
}

/// Runs `prefilter` on `input` into `out` at size 4 with `extra`; must succeed.
fn prefilter_ok(input: &Path, out: &Path, extra: &[&str]) {
    let mut args = vec![s(input), "-o", s(out), "--size", "4", "-q"];
    args.extend(extra);
    let run_out = prefilter(&args);
    let err = String::from_utf8_lossy(&run_out.stderr);
    assert!(run_out.status.success(), "{args:?}: {err}");
}

#[test]
fn a_rerun_never_removes_its_own_input() {
    // The input of the second run is an output of the first, in the same
    // folder: it is no longer an output, but it is the input, so it stays.
    let (tmp, probe) = probe_in_tmp();
    let out = tmp.path().join("out");
    prefilter_ok(&probe, &out, &["--shininess", "10,80"]);
    let input = out.join("reflection_s10.exr");
    let before = std::fs::read(&input).unwrap();
    prefilter_ok(&input, &out, &["--shininess", "40", "--no-irradiance"]);
    assert_eq!(std::fs::read(&input).unwrap(), before);
    assert!(!out.join("reflection_s80.exr").exists());
    assert!(!out.join("irradiance.exr").exists());
}

#[test]
fn face_previews_are_listed_and_replaced() {
    let (tmp, probe) = probe_in_tmp();
    let out = tmp.path().join("out");
    prefilter_ok(
        &probe,
        &out,
        &["--shininess", "10", "--layout", "faces", "--preview"],
    );
    let manifest = lightprobe::io::Manifest::read(&out.join("manifest.json")).unwrap();
    for output in &manifest.outputs {
        let previews = output.preview_faces.as_ref().expect("six previews");
        assert_eq!(previews.len(), 6);
        assert_eq!(output.preview.as_ref(), Some(&previews[0]));
        for file in output.files() {
            assert!(out.join(file).is_file(), "{file} is listed but missing");
        }
    }
    // Without previews, the old ones go with the old faces.
    prefilter_ok(&probe, &out, &["--shininess", "10"]);
    assert_eq!(
        names(&out),
        ["irradiance.exr", "manifest.json", "reflection_s10.exr"]
    );
}

#[test]
fn coefficients_may_go_into_a_new_output_folder() {
    let (tmp, probe) = probe_in_tmp();
    let out = tmp.path().join("fresh");
    let json = out.join("sh.json");
    prefilter_ok(&probe, &out, &["--sh-coefficients", s(&json)]);
    assert!(json.is_file() && out.join("manifest.json").is_file());
}

#[test]
fn a_run_that_fails_while_committing_changes_nothing() {
    // A folder named like one of the outputs is in the way: found before
    // anything moves, and the previous run's files stay as they were.
    let (tmp, probe) = probe_in_tmp();
    let out = tmp.path().join("out");
    let before = with_a_folder_in_the_way(&probe, &out);
    let run_out = prefilter(&[
        s(&probe),
        "-o",
        s(&out),
        "--size",
        "8",
        "--shininess",
        "10,80",
        "-q",
    ]);
    assert_failed_naming(&run_out, "reflection_s80.exr");
    assert_unchanged(&before, &snapshot(&out));
    assert!(out.join("reflection_s80.exr").is_dir());
}

#[test]
fn an_edited_manifest_cannot_make_a_rerun_remove_other_files() {
    // The old manifest claims the manifest itself, a file outside the
    // folder and the coefficients file: none of them is removed.
    let (tmp, probe) = probe_in_tmp();
    let out = tmp.path().join("out");
    prefilter_ok(&probe, &out, &["--shininess", "10"]);
    let outside = tmp.path().join("outside.txt");
    std::fs::write(&outside, "keep").unwrap();
    let path = out.join("manifest.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let template = json["outputs"][0].clone();
    for claimed in ["manifest.json", "../outside.txt", "sh.json"] {
        let mut entry = template.clone();
        entry["path"] = claimed.into();
        json["outputs"].as_array_mut().unwrap().push(entry);
    }
    std::fs::write(&path, json.to_string()).unwrap();
    let coefficients = out.join("sh.json");
    prefilter_ok(
        &probe,
        &out,
        &["--shininess", "10", "--sh-coefficients", s(&coefficients)],
    );
    assert!(path.is_file() && outside.is_file() && coefficients.is_file());
}

#[test]
fn an_output_that_would_replace_the_input_is_refused() {
    // The input is named like an output in the output folder.
    let (tmp, probe) = probe_in_tmp();
    let out = tmp.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let input = out.join("reflection_s10.exr");
    std::fs::copy(&probe, &input).unwrap();
    let before = snapshot(&out);
    let run_out = prefilter(&[s(&input), "-o", s(&out), "--size", "4", "--shininess", "10"]);
    // A usage error (issue 21), found before anything is written.
    let err = String::from_utf8_lossy(&run_out.stderr);
    assert_eq!(run_out.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err:?}");
    assert!(
        err.contains("reflection_s10.exr") && err.contains("is also an input"),
        "{err}"
    );
    assert_unchanged(&before, &snapshot(&out));
}

#[test]
fn coefficients_in_the_output_folder_are_all_or_nothing() {
    let (tmp, probe) = probe_in_tmp();
    let out = tmp.path().join("out");
    // A failing run (a folder in the way) leaves no coefficients behind.
    let before = with_a_folder_in_the_way(&probe, &out);
    let json = out.join("sh.json");
    let args = [
        s(&probe),
        "-o",
        s(&out),
        "--size",
        "4",
        "--shininess",
        "10,80",
    ];
    let mut failing = args.to_vec();
    failing.extend(["--sh-coefficients", s(&json), "-q"]);
    assert_failed_naming(&prefilter(&failing), "reflection_s80.exr");
    assert_unchanged(&before, &snapshot(&out));
    // Coefficients that would replace the manifest are refused up front.
    std::fs::remove_dir(out.join("reflection_s80.exr")).unwrap();
    let before = snapshot(&out);
    let manifest = out.join("manifest.json");
    let mut clash = args.to_vec();
    clash.extend(["--sh-coefficients", s(&manifest), "-q"]);
    assert_failed_naming(&prefilter(&clash), "manifest.json");
    assert_unchanged(&before, &snapshot(&out));
}

#[test]
fn an_unreadable_old_manifest_is_reported_and_its_files_kept() {
    let (tmp, probe) = probe_in_tmp();
    let out = tmp.path().join("out");
    prefilter_ok(&probe, &out, &["--shininess", "10,80"]);
    std::fs::write(out.join("manifest.json"), "{ not json").unwrap();
    let args = [
        s(&probe),
        "-o",
        s(&out),
        "--size",
        "4",
        "--shininess",
        "10",
        "-q",
    ];
    let run_out = prefilter(&args);
    assert!(run_out.status.success());
    let err = String::from_utf8_lossy(&run_out.stderr);
    assert!(
        err.starts_with("warning: ") && err.contains("manifest.json"),
        "{err}"
    );
    assert!(out.join("reflection_s80.exr").is_file());
}

/// A failure part way through a merge leaves the outputs of an earlier
/// run byte for byte as they were and no temporary behind: a report path
/// that is a folder (found only when the files are moved into place,
/// after the map and coverage are written), the same with the report in
/// a second folder, and a bad frame found late (the last one).
#[test]
fn capture_merge_a_failure_part_way_leaves_earlier_outputs_untouched() {
    let base = crate::common::tempdir();
    let cap = base.path().join("cap");
    simulate(
        &cap,
        PROBE,
        &[
            "--orientations",
            "2",
            "--exposure",
            "bracket:1,0.25",
            "--frame-size",
            "32x24",
        ],
    );
    let out = base.path().join("out");
    let other = base.path().join("other");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::create_dir_all(&other).unwrap();
    let (map, cov) = (out.join("m.exr"), out.join("cov.png"));
    std::fs::write(&map, b"the old map").unwrap();
    std::fs::write(&cov, b"the old coverage").unwrap();
    let merge_to = |report: &Path| {
        run(
            MERGE,
            &[
                cap.to_str().unwrap(),
                "-o",
                map.to_str().unwrap(),
                "--width",
                "64",
                "--coverage",
                cov.to_str().unwrap(),
                "--report",
                report.to_str().unwrap(),
                "--refine",
                "none",
                "--quiet",
            ],
        )
    };
    let check = |what: &str, o: &Output, names_it: &str, out_names: &[&str]| {
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{what}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{what}: {stderr}");
        assert!(stderr.contains(names_it), "{what}: {stderr}");
        assert_eq!(std::fs::read(&map).unwrap(), b"the old map", "{what}");
        assert_eq!(std::fs::read(&cov).unwrap(), b"the old coverage", "{what}");
        assert_eq!(names(&out), out_names, "{what}");
        assert!(names(&other).is_empty(), "{what}: {:?}", names(&other));
    };
    // The report's name is taken by a folder.
    let in_the_way = out.join("report.json");
    std::fs::create_dir(&in_the_way).unwrap();
    let o = merge_to(&in_the_way);
    check(
        "report is a folder",
        &o,
        "report.json",
        &["cov.png", "m.exr", "report.json"],
    );
    // The report goes to a second folder, where a folder is in its way:
    // the map and coverage, whose folder is committed first, stay old.
    std::fs::remove_dir(&in_the_way).unwrap();
    let elsewhere = other.join("r.json");
    std::fs::create_dir(&elsewhere).unwrap();
    let o = merge_to(&elsewhere);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("r.json"), "{stderr}");
    assert_eq!(std::fs::read(&map).unwrap(), b"the old map");
    assert_eq!(std::fs::read(&cov).unwrap(), b"the old coverage");
    assert_eq!(names(&out), ["cov.png", "m.exr"]);
    assert_eq!(names(&other), ["r.json"]);
    std::fs::remove_dir(&elsewhere).unwrap();
    // The last frame is corrupt.
    std::fs::write(cap.join("frames/0003.png"), b"\x89PNG\r\n\x1a\ntruncated").unwrap();
    let o = merge_to(&out.join("report.json"));
    check("a bad last frame", &o, "0003.png", &["cov.png", "m.exr"]);
}

/// A capture folder is written all at once or not at all: with a folder
/// in the way of the last frame, the run fails naming it, and the old
/// capture.json, the frames folder and everything else are as they were.
#[test]
fn capture_simulate_a_failure_part_way_leaves_the_folder_as_it_was() {
    let base = crate::common::tempdir();
    let out = base.path().join("cap");
    std::fs::create_dir_all(out.join("frames/0003.png")).unwrap();
    std::fs::write(out.join("capture.json"), b"the old capture").unwrap();
    let o = run(
        SIMULATE,
        &[
            PROBE,
            "-o",
            out.to_str().unwrap(),
            "--orientations",
            "2",
            "--exposure",
            "bracket:1,0.25",
            "--frame-size",
            "32x24",
            "--quiet",
        ],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("0003.png"), "{stderr}");
    assert_eq!(names(&out), ["capture.json", "frames"]);
    assert_eq!(names(&out.join("frames")), ["0003.png"]);
    assert_eq!(
        std::fs::read(out.join("capture.json")).unwrap(),
        b"the old capture"
    );
    // A folder that did not exist is not left behind either (the probe
    // is bad, found before anything else).
    let fresh = base.path().join("fresh/cap");
    let bad = base.path().join("bad.hdr");
    std::fs::write(&bad, b"#?RADIANCE\nnot really").unwrap();
    let o = run(
        SIMULATE,
        &[bad.to_str().unwrap(), "-o", fresh.to_str().unwrap()],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(!base.path().join("fresh").exists());
}
