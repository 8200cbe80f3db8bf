//! The campaign's capture set, through `capture-merge`: a 6-frame 32 x 24
//! capture of the bundled probe, mutated file by file.

use super::*;
use super::{run_bounded, Bounds};
use crate::common::{s, Rng};
use serde_json::{json, Value};
use std::ffi::OsString;
use std::path::Path;

// ---------------------------------------------------------------------------
// Capture sets through `capture-merge`.

/// The frames of the capture.
const FRAMES: usize = 6;

/// Names a capture's paths may hold: empty, absolute, a device, outside
/// the folder, another file of the capture (of the wrong kind), a folder,
/// a missing file, a very long name.
const CAPTURE_PATHS: &[&str] = &[
    "",
    "/dev/zero",
    "/etc/passwd",
    "../imu.csv",
    "frames/../../frames/0000.png",
    "imu.csv",
    "capture.json",
    "response_truth.json",
    "truth.json",
    "frames",
    "frames/0000.png",
    "frames/0005.png",
    "frames/missing.png",
    "frames/0000.png\u{0}",
    "./frames/./0001.png",
];

#[test]
fn capture_mutants_merge_or_fail_in_one_line() {
    let tmp = crate::common::tempdir();
    let made = tmp.path().join("cap");
    let probe = in_repo("samples/venice_sunset_1k.hdr");
    let out = crate::common::run(
        SIMULATE,
        &[
            s(&probe),
            "-o",
            s(&made),
            "--frame-size",
            "32x24",
            "--orientations",
            "6",
            "--quiet",
        ],
    );
    crate::common::ok(&out);
    let mut base: Files = Vec::new();
    let mut doc: Value =
        serde_json::from_slice(&std::fs::read(made.join("capture.json")).unwrap()).unwrap();
    // The capture's own response, so that the run reads that file too
    // (and does not spend its time recovering one).
    doc["response"] = json!("response_truth.json");
    base.push((
        "cap/capture.json".into(),
        serde_json::to_vec_pretty(&doc).unwrap(),
    ));
    for name in ["imu.csv", "response_truth.json"] {
        base.push((
            format!("cap/{name}"),
            std::fs::read(made.join(name)).unwrap(),
        ));
    }
    for k in 0..FRAMES {
        let name = format!("frames/{k:04}.png");
        base.push((
            format!("cap/{name}"),
            std::fs::read(made.join(&name)).unwrap(),
        ));
    }
    let response: Value = serde_json::from_slice(file(&base, "cap/response_truth.json")).unwrap();
    let scratch = tmp.path().join("scratch");
    std::fs::create_dir(&scratch).unwrap();
    let run = move |dir: &Path| {
        let out = dir.join("out");
        std::fs::create_dir_all(&out).unwrap();
        let args: Vec<OsString> = vec![
            dir.join("cap").into(),
            "-o".into(),
            out.join("m.exr").into(),
            "--width".into(),
            "32".into(),
            "--quiet".into(),
        ];
        let bounds = Bounds {
            address_space_kib: ADDRESS_SPACE_KIB,
            timeout: TIMEOUT,
        };
        run_bounded(MERGE, &args, &scratch, &bounds)
    };
    let mutate = move |rng: &mut Rng, base: &Files| -> (String, Files) {
        let one = |name: &str, what: String, v: Vec<u8>| {
            (format!("{name}: {what}"), vec![(format!("cap/{name}"), v)])
        };
        match rng.below(20) {
            0..=5 => {
                let (what, doc) = json_edit(rng, &doc, CAPTURE_PATHS);
                one(
                    "capture.json",
                    what,
                    serde_json::to_vec_pretty(&doc).unwrap(),
                )
            }
            6..=8 => {
                let b = file(base, "cap/capture.json");
                let (what, v) = byte_edit(rng, b, b.len());
                one("capture.json", what, v)
            }
            9..=12 => {
                let text = std::str::from_utf8(file(base, "cap/imu.csv")).unwrap();
                let (what, v) = csv_edit(rng, text);
                one("imu.csv", what, v.into_bytes())
            }
            13 => {
                let (what, doc) = json_edit(rng, &response, CAPTURE_PATHS);
                one(
                    "response_truth.json",
                    what,
                    serde_json::to_vec(&doc).unwrap(),
                )
            }
            _ => {
                // A frame's PNG: the signature and IHDR (33 bytes) and
                // the start of IDAT are where an edit matters most.
                let name = format!("frames/{:04}.png", rng.below(FRAMES));
                let (what, v) = byte_edit(rng, file(base, &format!("cap/{name}")), 64);
                one(&name, what, v)
            }
        }
    };
    sweep(Format {
        name: "capture",
        seed: 0x6361_7074,
        base,
        mutate: Box::new(mutate),
        run: Box::new(run),
    });
}
