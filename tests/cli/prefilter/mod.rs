//! The `prefilter` binary as a user runs it: the files and the manifest a
//! run writes, cube layouts on disk, `--help` and `--version` (usage
//! errors and bad inputs in `errors.rs`, the GGX flags and `--brdf-lut` in
//! `ggx.rs`).

mod encode;
mod errors;
mod ggx;
mod gltf_ibl;
mod sun;

use crate::common::{files_in, prefilter, small_probe, stderr};
use lightprobe::envmap::Grid;
use lightprobe::io::{read_map, Manifest, ReadOptions};

#[test]
fn a_run_writes_every_output_and_the_manifest() {
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
    let tmp = crate::common::tempdir();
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
